//! The whole `summary.md` (the study, the statistics note, per plant its
//! tables and figures, the across-plant aggregate) and the terminal summary.

use std::fmt::Write as _;
use std::path::Path;

use super::format::{fmt_iqm, fmt_pm, fmt_sigma};
use super::plots::PlotStems;
use super::study::{agent_config, describe_agent};
use super::tables::{aggregate, efficiency, per_seed, summarize_one, table1, table1_sigma, table2};
use super::{PaperReference, Study};

fn list<T: ToString>(v: &[T]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The cells of `failed.json` with their errors: the tables below cover only
/// the cells that finished, and a reader must see what is missing.
fn failed_cells(study: &Study) -> String {
    let path = study.dir.join(crate::results::FAILED);
    let Ok(f) = crate::results::read_json::<crate::results::FailedCells>(&path) else {
        return String::new();
    };
    if f.cells.is_empty() {
        return String::new();
    }
    let mut s = format!(
        "\n**{} cell(s) failed** (`failed.json`); the tables and plots cover only the cells that \
         finished. `cpsbench matrix … --resume` retries them.\n\n",
        f.cells.len()
    );
    for c in &f.cells {
        let first = c.error.lines().next().unwrap_or("");
        let _ = writeln!(s, "- `{}`: {}", c.cell, first);
    }
    s
}

/// The whole `summary.md`.
pub fn summary_markdown(
    study: &Study,
    paper: Option<&PaperReference>,
    plots: &[PlotStems],
) -> String {
    let m = &study.meta;
    let mut s = String::new();
    let _ = writeln!(s, "# Benchmark report — `{}`\n", m.name);
    let agents: Vec<String> = m
        .agent_order
        .iter()
        .map(|a| {
            let arch = describe_agent(agent_config(m, a).as_ref());
            if arch.is_empty() {
                format!("`{a}`")
            } else {
                format!("`{a}` ({arch})")
            }
        })
        .collect();
    let _ = writeln!(s, "- Matrix `{}`, matrix seed {}", m.name, m.seed);
    let _ = writeln!(s, "- Plants: {}", list(&m.plants));
    let _ = writeln!(s, "- Agents: {}", agents.join(", "));
    let _ = writeln!(s, "- Training seeds: {}", list(&m.seeds));
    let tn: Vec<String> = m.train_noise.iter().map(|&x| fmt_sigma(x)).collect();
    let _ = writeln!(s, "- Training observation noise σ: {}", tn.join(", "));
    let en: Vec<String> = study.sigmas.iter().map(|&x| fmt_sigma(x)).collect();
    let _ = writeln!(s, "- Evaluation observation noise σ: {}", en.join(", "));
    let _ = writeln!(s, "- Evaluation: {}", study.protocol());
    if let Some(p) = paper {
        let map: Vec<String> = p
            .agents
            .iter()
            .map(|a| match (&a.match_agent, &a.match_kind) {
                (Some(name), _) => format!("`{name}` ↔ the paper's {}", a.label),
                (None, Some(kind)) => format!("{kind} agents ↔ the paper's {}", a.label),
                (None, None) => format!("the paper's {} (unmapped)", a.label),
            })
            .collect();
        let _ = writeln!(
            s,
            "- This is the paper's study: on plant `{}` the paper's published numbers stand \
             beside ours ({}).",
            p.plant,
            map.join(", ")
        );
    }
    s.push_str(&failed_cells(study));
    s.push_str(
        "\n**Statistics.** *mean ± std across seeds* is the mean over training seeds of each \
         seed's mean evaluation return, ± the sample standard deviation (n − 1) of those per-seed \
         means. *IQM [95% CI]* is the interquartile mean over seeds (scipy.stats.trim_mean(x, \
         0.25): with 5 seeds, the mean of the middle 3) and its 95% percentile confidence \
         interval from 2,000 bootstrap resamples of the seeds, stratified by plant (rliable; \
         Agarwal et al., NeurIPS 2021), seeded by the matrix seed so the report is reproducible. \
         *all n·M episodes* pools every evaluation episode of every seed: its ± is the \
         episode-level std, the quantity the paper's \"mean ± std over 500 episodes\" reports.\n\n",
    );
    for (plant, stems) in study.plants.iter().zip(plots) {
        let _ = writeln!(s, "## Plant `{}`\n", plant.name);
        s.push_str(&table1(study, plant, paper));
        s.push('\n');
        s.push_str(&table2(study, plant, paper));
        s.push('\n');
        s.push_str(&efficiency(study, plant, paper));
        s.push('\n');
        s.push_str(&super::work::table(plant, paper));
        s.push('\n');
        s.push_str(&super::compare::probability_of_improvement(study, plant));
        s.push('\n');
        s.push_str(&super::compare::performance_profiles(study, plant));
        s.push('\n');
        s.push_str("### Figures\n\n");
        for (title, stem) in [
            (
                "Fig. 2 — learning curves: raw return and MA(10), mean across seeds, band ± 1 std (clipped to the seeds’ range)",
                &stems.learning_curves,
            ),
            (
                "Fig. 3 — last 100 training episodes, MA(10)",
                &stems.last100,
            ),
            (
                "Fig. 4 — evaluation return vs observation noise σ",
                &stems.noise_robustness,
            ),
            (
                "Fig. 5 — trained parameters (policy + critic), training time, cost per 1,000 env steps, circuit executions and the hardware estimate",
                &stems.efficiency,
            ),
            (
                "Performance profile — fraction of evaluation episodes (or runs) with return ≥ τ",
                &stems.profile,
            ),
        ] {
            let _ = writeln!(s, "![{title}]({stem}.png)\n");
            let _ = writeln!(s, "*{title}* ([SVG]({stem}.svg))\n");
        }
    }
    if let Some(a) = aggregate(study) {
        s.push_str(&a);
    }
    s
}

/// A few lines for the terminal: σ = 0 return per agent per plant.
pub fn terminal_summary(
    study: &Study,
    paper: Option<&PaperReference>,
    out: &Path,
    files: usize,
) -> String {
    let sigma = table1_sigma(study);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "report: {} ({files} files: summary.md and plots)",
        out.display()
    );
    let width = study
        .plants
        .iter()
        .flat_map(|p| &p.series)
        .map(|se| se.label.chars().count())
        .max()
        .unwrap_or(0);
    for plant in &study.plants {
        let _ = writeln!(
            s,
            "{}, return at σ = {} ({}):",
            plant.name,
            fmt_sigma(sigma),
            study.protocol_short()
        );
        for se in &plant.series {
            let key = format!("table1/{}/{}/{}", plant.name, se.label, fmt_sigma(sigma));
            let sm = summarize_one(study, &per_seed(se, sigma, |r| r.mean_return), &key);
            let mut line = format!(
                "  {:<width$}  {:>16}  IQM {:<26} ({} seeds)",
                se.label,
                fmt_pm(sm.mean, sm.std, 1),
                fmt_iqm(sm.iqm, sm.iqm_ci, 1),
                sm.n
            );
            if let Some(a) = paper.and_then(|p| p.for_series(&plant.name, se)) {
                let _ = write!(
                    line,
                    "  paper {}: {}",
                    a.label,
                    fmt_pm(a.table1.mean, Some(a.table1.std), 1)
                );
            }
            s.push_str(line.trim_end());
            s.push('\n');
        }
    }
    s
}
