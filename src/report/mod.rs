//! `cpsbench report DIR`: the tables and plots of a benchmark-matrix run.
//!
//! Reads a matrix result directory and writes `DIR/report/`:
//!
//! ```text
//! DIR/matrix.json ─┐
//! DIR/summary.csv ─┼─► Study (per plant → per agent → per seed) ─┬─► summary.md  (Tables I, II, efficiency,
//! DIR/cells/*/     ─┘                                            │    equal work, P(X > Y), profiles)
//!   reward_log.csv, timing.json, config.json, eval_episodes.csv  └─► plots: learning_curves, last100,
//!                                                                      noise_robustness, efficiency, profile (.png + .svg)
//! ```
//!
//! Every number across seeds is given two ways: mean ± sample std of the
//! per-seed means, and the interquartile mean (IQM) with a 95% stratified
//! bootstrap confidence interval ([`stats`]), as rliable recommends for
//! few-seed RL. When the matrix is the paper's study (`"paper": true`), the
//! paper's published numbers (`assets/paper_reference.toml`, embedded in the
//! binary) stand beside ours. The report is a pure function of the result
//! files: the bootstrap is seeded by the matrix seed, so rerunning it gives
//! byte-identical Markdown.
//!
//! The modules, in the order the data flows: `study.rs` loads the directory
//! (through the typed rows of [`crate::results`], after `damage.rs` has
//! checked every cell), [`stats`] summarises seeds,
//! [`tables`], [`work`] (efficiency at equal work), `compare.rs` (probability of
//! improvement, performance profiles) and `markdown.rs` write `summary.md`, [`plots`] draws one file per
//! figure, `paper.rs` holds the paper's numbers and `format.rs` the number formats.

pub mod challenges;
mod compare;
mod damage;
mod format;
pub mod hardware;
pub mod leaderboard;
mod markdown;
pub mod normalized;
mod paper;
pub mod plots;
pub mod stats;
mod study;
pub mod tables;
pub mod work;

use std::path::{Path, PathBuf};

/// `DIR/matrix.json`, as the report reads it: the very type the matrix run writes.
pub use crate::matrix::Matrix as MatrixMeta;
pub use crate::results::{SUMMARY_COLUMNS, SummaryRow, Timing};
pub use format::fmt_sigma;
pub use paper::{MeanStd, PaperAgent, PaperReference, SigmaMeanStd, paper_agents};
pub use study::{Cell, PlantResults, Series, Study};

/// File stem of the normalised performance profile across plants.
pub const NORMALIZED_STEM: &str = "normalized_profile";

/// What [`write_report`] wrote, and a short text summary for the terminal.
#[derive(Debug, Clone)]
pub struct ReportSummary {
    /// `DIR/report`.
    pub report_dir: PathBuf,
    /// Every file written: `summary.md` first, then the plots (PNG and SVG).
    pub files: Vec<PathBuf>,
    /// A few lines per plant: σ = 0 return per agent (mean ± std, IQM with its 95% CI).
    pub text: String,
}

/// Reads the matrix result directory `dir` and writes `dir/report/`
/// (`summary.md` and, per plant, the four plots as PNG and SVG).
///
/// Fails with a message naming the file when `matrix.json`, `summary.csv` or a
/// cell's `reward_log.csv` is missing or malformed, and naming every damaged
/// cell (a file missing, truncated or edited, a non-finite number, a summary
/// out of date with its cells) with how to recompute it: a report never shows
/// `NaN ± NaN`. A missing `timing.json` is not fatal: its columns read "n/a".
pub fn write_report(dir: &Path) -> anyhow::Result<ReportSummary> {
    let study = Study::load(dir)?;
    let out = dir.join("report");
    crate::io::ensure_writable_dir(&out)?;
    let reference = PaperReference::embedded()?;
    let paper = study.meta.paper.then_some(&reference);

    let mut files = Vec::new();
    let md_path = out.join("summary.md");
    let plot_names = plots::plot_file_stems(&study);
    let hw = hardware::hardware_plants(&study)?;
    // The same per-plant suffix as the other figures' stems.
    let hw_stems: std::collections::BTreeMap<String, String> = study
        .plants
        .iter()
        .zip(&plot_names)
        .filter(|(p, _)| hw.iter().any(|h| h.plant == p.name))
        .map(|(p, st)| {
            let suffix = st.efficiency.trim_start_matches("efficiency");
            (p.name.clone(), format!("hardware_noise{suffix}"))
        })
        .collect();
    let mut md = markdown::summary_markdown(&study, paper, &plot_names);
    md.push_str(&hardware::section(&hw, &hw_stems));
    let ch = challenges::challenge_plants(&study);
    md.push_str(&challenges::section(&ch, &study));
    let norm = normalized::normalized(&study)?;
    let has_scores = !norm.agents.is_empty();
    if has_scores {
        md.push_str(&normalized::section(&norm, &study, NORMALIZED_STEM));
    }
    crate::io::write_text(&md_path, &md)?;
    files.push(md_path);
    for (plant, stems) in study.plants.iter().zip(&plot_names) {
        files.extend(plots::write_plots(&study, plant, paper, &out, stems)?);
    }
    for h in &hw {
        files.extend(plots::write_hardware_plot(h, &out, &hw_stems[&h.plant])?);
    }
    if has_scores {
        files.extend(plots::write_normalized_plot(&norm, &out, NORMALIZED_STEM)?);
    }
    for p in &ch {
        for sw in &p.sweeps {
            let nominal = crate::plant::spec::resolve(&p.plant)
                .ok()
                .and_then(|s| challenges::declared(s.model(), &sw.param));
            let stem = challenges::robustness_stem(&p.plant, &sw.name);
            files.extend(plots::write_robustness_plot(
                &p.plant, sw, nominal, &out, &stem,
            )?);
        }
    }
    let text = markdown::terminal_summary(&study, paper, &out, files.len());
    Ok(ReportSummary {
        report_dir: out,
        files,
        text,
    })
}
