//! `cpsbench report DIR`: the tables and plots of a benchmark-matrix run.
//!
//! Reads a matrix result directory and writes `DIR/report/`:
//!
//! ```text
//! DIR/matrix.json ─┐
//! DIR/summary.csv ─┼─► Study (per plant → per agent → per seed) ─┬─► summary.md  (Tables I, II, efficiency)
//! DIR/cells/*/     ─┘                                            └─► plots: learning_curves, last100,
//!   reward_log.csv, timing.json                                        noise_robustness, efficiency (.png + .svg)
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

pub mod plots;
pub mod stats;
pub mod tables;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::Deserialize;

/// What [`write_report`] wrote, and a short text summary for the terminal.
#[derive(Debug, Clone)]
pub struct ReportSummary {
    /// `DIR/report`.
    pub report_dir: PathBuf,
    /// Every file written: `summary.md` first, then the plots (PNG and SVG).
    pub files: Vec<PathBuf>,
    /// A few lines per plant: σ = 0 return per agent (mean ± std, IQM [CI]).
    pub text: String,
}

/// Reads the matrix result directory `dir` and writes `dir/report/`
/// (`summary.md` and, per plant, the four plots as PNG and SVG).
///
/// Fails with a message naming the file when `matrix.json`, `summary.csv` or a
/// cell's `reward_log.csv` is missing or malformed. A missing `timing.json`
/// is not fatal: its columns read "n/a".
pub fn write_report(dir: &Path) -> anyhow::Result<ReportSummary> {
    let study = Study::load(dir)?;
    let out = dir.join("report");
    crate::io::ensure_writable_dir(&out)?;
    let reference = PaperReference::embedded()?;
    let paper = study.meta.paper.then_some(&reference);

    let mut files = Vec::new();
    let md_path = out.join("summary.md");
    let plot_names = plots::plot_file_stems(&study);
    crate::io::write_text(
        &md_path,
        &tables::summary_markdown(&study, paper, &plot_names),
    )?;
    files.push(md_path);
    for (plant, stems) in study.plants.iter().zip(&plot_names) {
        files.extend(plots::write_plots(&study, plant, paper, &out, stems)?);
    }
    let text = tables::terminal_summary(&study, paper, &out, files.len());
    Ok(ReportSummary {
        report_dir: out,
        files,
        text,
    })
}

/// `DIR/matrix.json`: the matrix as it was run.
#[derive(Debug, Clone, Deserialize)]
pub struct MatrixMeta {
    /// Matrix name.
    pub name: String,
    /// Matrix seed (also seeds the report's bootstrap).
    pub seed: u64,
    /// Plants, in declared order.
    pub plants: Vec<String>,
    /// Agent name → its resolved TrainConfig fields (kept as JSON: the report
    /// only reads `agent`, `episodes`, `hidden`, `layers`, `readout`, …).
    pub agents: BTreeMap<String, serde_json::Value>,
    /// Agent names in declared order.
    pub agent_order: Vec<String>,
    /// Training seeds.
    pub seeds: Vec<u64>,
    /// Training-time observation noise levels.
    pub train_noise: Vec<f64>,
    /// Evaluation noise levels σ.
    pub eval_noise: Vec<f64>,
    /// Evaluation episodes M per (cell, σ).
    pub eval_episodes: usize,
    /// Greedy (argmax) evaluation actions instead of sampled ones.
    pub greedy: bool,
    /// This matrix is the paper's study: print the paper's numbers beside ours.
    #[serde(default)]
    pub paper: bool,
}

/// One row of `DIR/summary.csv` (one cell at one evaluation σ).
#[derive(Debug, Clone, Deserialize)]
pub struct SummaryRow {
    /// Cell key, e.g. `cartpole__mlp-64__s0__n0`.
    pub cell: String,
    /// Plant name.
    pub plant: String,
    /// Agent name (a key of `matrix.json`'s `agents`).
    pub agent: String,
    /// Training seed.
    pub seed: u64,
    /// Training-time observation noise σ.
    pub train_noise: f64,
    /// Evaluation observation noise σ.
    pub sigma: f64,
    /// Evaluation episodes M.
    pub episodes: usize,
    /// Greedy evaluation actions.
    pub greedy: bool,
    /// Mean evaluation return over the M episodes.
    pub mean_return: f64,
    /// Population std of the evaluation return over the M episodes.
    pub std_return: f64,
    /// Fraction of episodes that reached the horizon.
    pub success_rate: f64,
    /// Mean episode length.
    pub mean_length: f64,
    /// Trainable parameters of the policy.
    pub num_params: usize,
    /// Training episodes.
    pub train_episodes: usize,
    /// Environment steps taken in training.
    pub train_env_steps: usize,
    /// Mean training return over the last 100 episodes.
    pub train_last100_mean: f64,
}

/// The header `summary.csv` must carry (column order is not checked, presence is).
pub const SUMMARY_COLUMNS: [&str; 16] = [
    "cell",
    "plant",
    "agent",
    "seed",
    "train_noise",
    "sigma",
    "episodes",
    "greedy",
    "mean_return",
    "std_return",
    "success_rate",
    "mean_length",
    "num_params",
    "train_episodes",
    "train_env_steps",
    "train_last100_mean",
];

/// `DIR/cells/<cell>/timing.json`: wall-clock numbers of one cell.
#[derive(Debug, Clone, Deserialize)]
pub struct Timing {
    /// Training wall-clock seconds.
    pub train_seconds: f64,
    /// Evaluation wall-clock seconds (all σ).
    pub eval_seconds: f64,
    /// Training environment steps.
    pub env_steps: usize,
    /// Training wall-clock µs per environment step.
    pub us_per_step: f64,
    /// Evaluation environment steps.
    #[serde(default)]
    pub eval_env_steps: usize,
}

/// One trained cell: a seed of a series.
#[derive(Debug, Clone)]
pub struct Cell {
    /// Cell key.
    pub key: String,
    /// Training seed.
    pub seed: u64,
    /// Trainable parameters.
    pub num_params: usize,
    /// Environment steps in training.
    pub train_env_steps: usize,
    /// Evaluation rows, sorted by σ.
    pub evals: Vec<SummaryRow>,
    /// Per-episode training return from `reward_log.csv`.
    pub train_returns: Vec<f64>,
    /// Wall clock, if `timing.json` was there.
    pub timing: Option<Timing>,
}

impl Cell {
    /// The evaluation row at σ (within 1e-9), if any.
    pub fn at_sigma(&self, sigma: f64) -> Option<&SummaryRow> {
        self.evals.iter().find(|r| (r.sigma - sigma).abs() < 1e-9)
    }
}

/// One agent (at one training-noise level) on one plant, over its seeds.
#[derive(Debug, Clone)]
pub struct Series {
    /// Label in tables and legends: the agent name, plus the training noise
    /// when the matrix has several levels.
    pub label: String,
    /// Agent name.
    pub agent: String,
    /// `classical`, `quantum`, or `?` when matrix.json does not say.
    pub kind: String,
    /// A short description of the agent's architecture (e.g. `MLP 2×64`).
    pub arch: String,
    /// Training-time observation noise.
    pub train_noise: f64,
    /// One per seed, sorted by seed.
    pub cells: Vec<Cell>,
}

/// All series of one plant.
#[derive(Debug, Clone)]
pub struct PlantResults {
    /// Plant name, as in summary.csv.
    pub name: String,
    /// Series in the matrix's agent order, then training-noise order.
    pub series: Vec<Series>,
}

/// A loaded matrix result directory.
#[derive(Debug, Clone)]
pub struct Study {
    /// The result directory.
    pub dir: PathBuf,
    /// `matrix.json`.
    pub meta: MatrixMeta,
    /// Evaluation σ levels present in summary.csv, ascending.
    pub sigmas: Vec<f64>,
    /// Per plant, in the matrix's plant order.
    pub plants: Vec<PlantResults>,
}

impl Study {
    /// Loads `dir/matrix.json`, `dir/summary.csv` and every cell's
    /// `reward_log.csv` (and `timing.json`, if present).
    pub fn load(dir: &Path) -> anyhow::Result<Study> {
        if !dir.is_dir() {
            bail!("matrix result directory {} does not exist", dir.display());
        }
        let meta_path = dir.join("matrix.json");
        let meta: MatrixMeta = serde_json::from_str(&read(&meta_path)?)
            .with_context(|| format!("{} is not a valid matrix.json", meta_path.display()))?;
        let rows = read_summary(&dir.join("summary.csv"))?;

        let multi_noise = {
            let mut n: Vec<f64> = rows.iter().map(|r| r.train_noise).collect();
            n.sort_by(f64::total_cmp);
            n.dedup();
            n.len() > 1
        };
        let mut sigmas: Vec<f64> = rows.iter().map(|r| r.sigma).collect();
        sigmas.sort_by(f64::total_cmp);
        sigmas.dedup_by(|a, b| (*a - *b).abs() < 1e-9);

        // Group rows by cell, keeping the first-seen order for stability.
        let mut by_cell: BTreeMap<String, Vec<SummaryRow>> = BTreeMap::new();
        for r in rows {
            by_cell.entry(r.cell.clone()).or_default().push(r);
        }
        let mut plant_order = meta.plants.clone();
        let mut agent_order = meta.agent_order.clone();
        let mut noise_order = meta.train_noise.clone();
        for rs in by_cell.values() {
            let r = &rs[0];
            if !plant_order.contains(&r.plant) {
                plant_order.push(r.plant.clone());
            }
            if !agent_order.contains(&r.agent) {
                agent_order.push(r.agent.clone());
            }
            if !noise_order
                .iter()
                .any(|n| (n - r.train_noise).abs() < 1e-12)
            {
                noise_order.push(r.train_noise);
            }
        }

        let mut plants = Vec::new();
        for plant in &plant_order {
            let mut series = Vec::new();
            for agent in &agent_order {
                for &noise in &noise_order {
                    let mut cells = Vec::new();
                    for (key, rs) in &by_cell {
                        let r = &rs[0];
                        if &r.plant == plant
                            && &r.agent == agent
                            && (r.train_noise - noise).abs() < 1e-12
                        {
                            cells.push(load_cell(dir, key, rs.clone())?);
                        }
                    }
                    if cells.is_empty() {
                        continue;
                    }
                    cells.sort_by_key(|c| c.seed);
                    let cfg = meta.agents.get(agent);
                    let label = if multi_noise {
                        format!("{agent} (train σ={})", fmt_sigma(noise))
                    } else {
                        agent.clone()
                    };
                    series.push(Series {
                        label,
                        agent: agent.clone(),
                        kind: agent_kind(cfg),
                        arch: describe_agent(cfg),
                        train_noise: noise,
                        cells,
                    });
                }
            }
            if !series.is_empty() {
                plants.push(PlantResults {
                    name: plant.clone(),
                    series,
                });
            }
        }
        Ok(Study {
            dir: dir.to_path_buf(),
            meta,
            sigmas,
            plants,
        })
    }

    /// `true` if every evaluation row used greedy actions, `false` if every
    /// one sampled, `None` if they are mixed.
    pub fn greedy(&self) -> Option<bool> {
        let mut it = self.rows().map(|r| r.greedy);
        let first = it.next().unwrap_or(self.meta.greedy);
        it.all(|g| g == first).then_some(first)
    }

    /// The evaluation episodes M, if every row has the same.
    pub fn eval_episodes(&self) -> Option<usize> {
        let mut it = self.rows().map(|r| r.episodes);
        let first = it.next().unwrap_or(self.meta.eval_episodes);
        it.all(|m| m == first).then_some(first)
    }

    /// "sampled actions, M = 500": the protocol in a few words, for plots and the terminal.
    pub fn protocol_short(&self) -> String {
        let actions = match self.greedy() {
            Some(true) => "greedy actions",
            Some(false) => "sampled actions",
            None => "mixed greedy/sampled actions",
        };
        match self.eval_episodes() {
            Some(m) => format!("{actions}, M = {m}"),
            None => format!("{actions}, M varies"),
        }
    }

    fn rows(&self) -> impl Iterator<Item = &SummaryRow> {
        self.plants
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| &s.cells)
            .flat_map(|c| &c.evals)
    }

    /// "sampled actions (a ~ π), M = 500 episodes per seed and σ": the
    /// evaluation protocol line every table carries.
    pub fn protocol(&self) -> String {
        let actions = match self.greedy() {
            Some(true) => "**greedy** actions (argmax π)",
            Some(false) => "**sampled** actions (a ~ π(·|s))",
            None => "**mixed** greedy/sampled actions (see summary.csv)",
        };
        let m = match self.eval_episodes() {
            Some(m) => format!("M = {m} episodes"),
            None => "M varies (see summary.csv) episodes".into(),
        };
        format!("{actions}, {m} per seed and σ")
    }
}

fn read(path: &Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

/// Reads and checks `summary.csv`, naming the file, line and column on error.
fn read_summary(path: &Path) -> anyhow::Result<Vec<SummaryRow>> {
    let text = read(path)?;
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let header = rdr
        .headers()
        .with_context(|| format!("{}: cannot read the header", path.display()))?
        .clone();
    let missing: Vec<&str> = SUMMARY_COLUMNS
        .iter()
        .copied()
        .filter(|c| !header.iter().any(|h| h == *c))
        .collect();
    if !missing.is_empty() {
        bail!(
            "{}: missing column(s) {} (expected header: {})",
            path.display(),
            missing.join(", "),
            SUMMARY_COLUMNS.join(",")
        );
    }
    let mut rows = Vec::new();
    for (i, rec) in rdr.deserialize::<SummaryRow>().enumerate() {
        let row = rec.with_context(|| format!("{}: bad row {}", path.display(), i + 1))?;
        rows.push(row);
    }
    if rows.is_empty() {
        bail!("{}: no result rows (has the matrix run?)", path.display());
    }
    Ok(rows)
}

fn load_cell(dir: &Path, key: &str, mut evals: Vec<SummaryRow>) -> anyhow::Result<Cell> {
    evals.sort_by(|a, b| a.sigma.total_cmp(&b.sigma));
    let cdir = dir.join("cells").join(key);
    let log_path = cdir.join("reward_log.csv");
    let text = read(&log_path)?;
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let col = rdr
        .headers()
        .with_context(|| format!("{}: cannot read the header", log_path.display()))?
        .iter()
        .position(|h| h == "return")
        .with_context(|| format!("{}: no `return` column", log_path.display()))?;
    let mut train_returns = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: bad row {}", log_path.display(), i + 1))?;
        let v: f64 = rec.get(col).unwrap_or("").trim().parse().with_context(|| {
            format!(
                "{}: row {}: `return` is not a number",
                log_path.display(),
                i + 1
            )
        })?;
        train_returns.push(v);
    }
    let timing_path = cdir.join("timing.json");
    let timing = if timing_path.exists() {
        Some(
            serde_json::from_str::<Timing>(&read(&timing_path)?)
                .with_context(|| format!("{} is not a valid timing.json", timing_path.display()))?,
        )
    } else {
        None
    };
    let first = &evals[0];
    Ok(Cell {
        key: key.to_string(),
        seed: first.seed,
        num_params: first.num_params,
        train_env_steps: first.train_env_steps,
        train_returns,
        timing,
        evals,
    })
}

fn agent_kind(cfg: Option<&serde_json::Value>) -> String {
    cfg.and_then(|c| c.get("agent"))
        .and_then(|a| a.as_str())
        .unwrap_or("?")
        .to_string()
}

/// `MLP 2×64` / `VQC L=3, z0, re-upload, input scaling`, from the agent's config.
fn describe_agent(cfg: Option<&serde_json::Value>) -> String {
    let Some(c) = cfg else {
        return String::new();
    };
    let u = |k: &str| c.get(k).and_then(|v| v.as_u64());
    let b = |k: &str| c.get(k).and_then(|v| v.as_bool()).unwrap_or(false);
    match c.get("agent").and_then(|a| a.as_str()) {
        Some("classical") => match u("hidden") {
            Some(h) => format!("MLP 2×{h}"),
            None => "MLP".into(),
        },
        Some("quantum") => {
            let mut parts = vec![match u("layers") {
                Some(l) => format!("VQC L={l}"),
                None => "VQC".into(),
            }];
            if let Some(r) = c.get("readout").and_then(|v| v.as_str()) {
                parts.push(r.to_string());
            }
            if b("reupload") {
                parts.push("re-upload".into());
            }
            if b("input_scaling") {
                parts.push("input scaling".into());
            }
            parts.join(", ")
        }
        _ => String::new(),
    }
}

/// σ without trailing zeros: 0, 0.02, 0.1.
pub fn fmt_sigma(s: f64) -> String {
    let t = format!("{s:.4}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    if t.is_empty() || t == "-0" {
        "0".into()
    } else {
        t.into()
    }
}

/// The paper's published numbers (`assets/paper_reference.toml`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperReference {
    /// Plant the paper ran (reference numbers only go beside this plant).
    pub plant: String,
    /// Evaluation episodes behind the paper's Table I.
    pub eval_episodes: usize,
    /// The paper's agents.
    pub agents: Vec<PaperAgent>,
}

/// One of the paper's agents and its published numbers.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperAgent {
    /// Name in the paper (`MLP`, `VQC`).
    pub label: String,
    /// Our agents of this kind (`classical`/`quantum`) map to this one…
    #[serde(default)]
    pub match_kind: Option<String>,
    /// …or only the agent with exactly this name does.
    #[serde(default)]
    pub match_agent: Option<String>,
    /// Table I: mean and std of the return over the evaluation episodes.
    pub table1: MeanStd,
    /// Table II: return vs σ.
    pub table2: Vec<SigmaMeanStd>,
    /// Trainable parameters as printed.
    pub params: f64,
    /// The paper only says "approximately".
    #[serde(default)]
    pub params_approximate: bool,
    /// Wall-clock training seconds.
    pub train_seconds: f64,
}

/// A published `mean ± std`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
}

/// A published `mean ± std` at one noise level.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SigmaMeanStd {
    /// Observation noise σ.
    pub sigma: f64,
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
}

impl PaperReference {
    /// The reference compiled into the binary from `assets/paper_reference.toml`.
    pub fn embedded() -> anyhow::Result<PaperReference> {
        Self::parse(include_str!("../../assets/paper_reference.toml"))
            .context("assets/paper_reference.toml")
    }

    /// Parses a reference TOML.
    pub fn parse(text: &str) -> anyhow::Result<PaperReference> {
        Ok(toml::from_str(text)?)
    }

    /// The paper agent that `series` on `plant` is compared with, if any.
    pub fn for_series(&self, plant: &str, series: &Series) -> Option<&PaperAgent> {
        if plant != self.plant {
            return None;
        }
        self.agents.iter().find(|a| {
            a.match_agent.as_deref() == Some(series.agent.as_str())
                || a.match_kind.as_deref() == Some(series.kind.as_str())
        })
    }
}

impl PaperAgent {
    /// The published Table II value at σ, if the paper has one.
    pub fn at_sigma(&self, sigma: f64) -> Option<MeanStd> {
        self.table2
            .iter()
            .find(|t| (t.sigma - sigma).abs() < 1e-9)
            .map(|t| MeanStd {
                mean: t.mean,
                std: t.std,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_reference_parses() {
        let r = PaperReference::embedded().unwrap();
        assert_eq!(r.plant, "cartpole");
        let mlp = r.agents.iter().find(|a| a.label == "MLP").unwrap();
        assert_eq!(mlp.table1.mean, 498.7);
        assert_eq!(mlp.at_sigma(0.1).unwrap().mean, 440.0);
        let vqc = r.agents.iter().find(|a| a.label == "VQC").unwrap();
        assert_eq!(vqc.params, 36.0);
        assert_eq!(vqc.at_sigma(0.05).unwrap().std, 4.7);
    }

    #[test]
    fn sigma_formatting() {
        assert_eq!(fmt_sigma(0.0), "0");
        assert_eq!(fmt_sigma(0.02), "0.02");
        assert_eq!(fmt_sigma(0.1), "0.1");
        assert_eq!(fmt_sigma(1.0), "1");
    }
}
