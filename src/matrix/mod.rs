//! The benchmark matrix: plants × agents × seeds × training noise, each *cell*
//! trained and then evaluated at every evaluation σ.
//!
//! Guarantees, and how they are kept:
//! - **Determinism.** A cell's seed is derived from (matrix seed, cell key), never
//!   from run order or thread; results files hold no wall-clock values (those go
//!   to `timing.json`). Merged outputs are bit-identical whatever `--jobs`,
//!   order or sharding.
//! - **Atomic, resumable cells.** A cell is computed in `cells/.<key>.partial/`
//!   and renamed to `cells/<key>/` only when every file is written; a `kill -9`
//!   loses at most the cells in flight, and `--resume` recomputes exactly those.
//! - **Sharding.** `--shard i/n` takes every n-th cell (by declared order)
//!   starting at i, so a scheduler's array index maps to a fixed subset;
//!   [`merge`] combines shard directories into one result.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::eval;
use crate::io::{fmt_f64, write_json, write_text};
use crate::noise::NoiseConfig;
use crate::plant::{PlantSpec, spec};
use crate::rng;
use crate::train::{self, TrainConfig};

/// The agent presets shipped with cpsbench (`assets/agents.toml`).
pub const AGENT_PRESETS: &str = include_str!("../assets/agents.toml");

/// `record = ...` in a matrix file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RecordMode {
    /// No recordings.
    #[default]
    None,
    /// Per cell and σ, one `.rrd` with the best, worst and median evaluation episode.
    BestWorst,
}

/// The `[matrix]` table.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MatrixSection {
    /// Name of the study.
    pub name: String,
    /// Matrix seed: every cell's seed is derived from it and the cell key.
    #[serde(default)]
    pub seed: u64,
    /// Plants (names from `cpsbench plants` or paths to .toml files).
    pub plants: Vec<String>,
    /// Agent presets by name (see `assets/agents.toml`); `[[agents]]` tables add more.
    #[serde(default)]
    pub agents: Vec<String>,
    /// Training seeds (labels of the cells; the actual seed is derived).
    pub seeds: Vec<u64>,
    /// Training-time observation-noise σ levels.
    #[serde(default = "zero_list")]
    pub train_noise: Vec<f64>,
    /// Evaluation σ levels.
    pub eval_noise: Vec<f64>,
    /// Evaluation rollouts M per σ.
    pub eval_episodes: usize,
    /// Argmax actions at evaluation instead of sampling.
    #[serde(default)]
    pub greedy: bool,
    /// This matrix is the paper's study: put the published numbers beside ours.
    #[serde(default)]
    pub paper: bool,
    /// Recordings per cell.
    #[serde(default)]
    pub record: RecordMode,
}

fn zero_list() -> Vec<f64> {
    vec![0.0]
}

/// A matrix file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct MatrixFile {
    matrix: MatrixSection,
    #[serde(default)]
    agents: Vec<toml::Table>,
}

/// A resolved matrix: every agent's full TrainConfig, ready to run. Written as `matrix.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Matrix {
    /// Study name.
    pub name: String,
    /// Matrix seed.
    pub seed: u64,
    /// Plant names.
    pub plants: Vec<String>,
    /// Agent name → its options (before the cell sets plant, seed and noise).
    pub agents: BTreeMap<String, TrainConfig>,
    /// Agents in declared order.
    pub agent_order: Vec<String>,
    /// Training seeds.
    pub seeds: Vec<u64>,
    /// Training σ levels.
    pub train_noise: Vec<f64>,
    /// Evaluation σ levels.
    pub eval_noise: Vec<f64>,
    /// Evaluation rollouts M per σ.
    pub eval_episodes: usize,
    /// Greedy evaluation.
    pub greedy: bool,
    /// Paper comparison.
    pub paper: bool,
    /// Recording mode.
    pub record: RecordMode,
}

/// One cell of the matrix.
#[derive(Debug, Clone)]
pub struct Cell {
    /// `plant__agent__s<seed>__n<noise>`.
    pub key: String,
    /// Plant name.
    pub plant: String,
    /// Agent name.
    pub agent: String,
    /// Seed label.
    pub seed: u64,
    /// Training noise σ.
    pub train_noise: f64,
    /// The full training config (seed already derived).
    pub config: TrainConfig,
    /// Seed of the evaluation episodes.
    pub eval_seed: u64,
}

fn presets() -> BTreeMap<String, toml::Table> {
    let t: toml::Table = toml::from_str(AGENT_PRESETS).expect("assets/agents.toml parses");
    t.into_iter()
        .filter_map(|(k, v)| v.as_table().map(|t| (k, t.clone())))
        .collect()
}

/// Names of the built-in agent presets.
pub fn preset_names() -> Vec<String> {
    presets().into_keys().collect()
}

/// Applies TOML overrides onto a TrainConfig, naming `what` and the field on error.
pub fn apply_overrides(
    base: &TrainConfig,
    over: &toml::Table,
    what: &str,
) -> anyhow::Result<TrainConfig> {
    let mut v = toml::Table::try_from(base).context("serialise config")?;
    for (k, val) in over {
        v.insert(k.clone(), val.clone());
    }
    let cfg: TrainConfig = toml::Value::Table(v)
        .try_into()
        .map_err(|e: toml::de::Error| anyhow::anyhow!("{what}: {}", e.message()))?;
    cfg.validate().map_err(|e| anyhow::anyhow!("{what}: {e}"))?;
    Ok(cfg)
}

impl Matrix {
    /// Reads and validates a matrix file.
    pub fn from_path(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("cannot read matrix file {}: {e}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and validates matrix text; `source` names it in errors.
    pub fn parse(text: &str, source: &str) -> anyhow::Result<Self> {
        let f: MatrixFile = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| spec::line_of(text, s.start)).unwrap_or(1);
            anyhow::anyhow!("{source}:{line}: {}", e.message())
        })?;
        let m = &f.matrix;
        let bad = |msg: String| anyhow::anyhow!("{source}: {msg}");
        if m.plants.is_empty() {
            return Err(bad(
                "`matrix.plants` is empty: list at least one plant".into()
            ));
        }
        if m.seeds.is_empty() {
            return Err(bad(
                "`matrix.seeds` is empty: list at least one training seed".into(),
            ));
        }
        if m.train_noise.is_empty() {
            return Err(bad("`matrix.train_noise` is empty".into()));
        }
        if m.eval_noise.is_empty() {
            return Err(bad(
                "`matrix.eval_noise` is empty: list at least one evaluation σ".into(),
            ));
        }
        for (name, list) in [
            ("train_noise", &m.train_noise),
            ("eval_noise", &m.eval_noise),
        ] {
            if let Some(x) = list.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                return Err(bad(format!(
                    "`matrix.{name}` has σ = {x}; σ must be a finite number ≥ 0"
                )));
            }
        }
        if m.eval_episodes == 0 {
            return Err(bad("`matrix.eval_episodes` must be at least 1".into()));
        }
        for p in &m.plants {
            spec::resolve(p).map_err(|e| bad(format!("plant `{p}`: {e:#}")))?;
        }
        let presets = presets();
        let mut agents = BTreeMap::new();
        let mut order = Vec::new();
        let mut add = |name: String, over: toml::Table| -> anyhow::Result<()> {
            for forbidden in ["plant", "seed", "noise"] {
                if over.contains_key(forbidden) {
                    return Err(bad(format!(
                        "agent `{name}` sets `{forbidden}`, which each cell sets itself (use matrix.plants / seeds / train_noise)"
                    )));
                }
            }
            let cfg = apply_overrides(
                &TrainConfig::default(),
                &over,
                &format!("{source}: agent `{name}`"),
            )?;
            if agents.insert(name.clone(), cfg).is_some() {
                return Err(bad(format!("agent `{name}` is declared twice")));
            }
            order.push(name);
            Ok(())
        };
        for a in &m.agents {
            let p = presets.get(a).ok_or_else(|| {
                bad(format!(
                    "unknown agent `{a}` in `matrix.agents`; presets: {}",
                    preset_names().join(", ")
                ))
            })?;
            add(a.clone(), p.clone())?;
        }
        for t in &f.agents {
            let mut t = t.clone();
            let name = match t.remove("name") {
                Some(toml::Value::String(s)) => s,
                _ => return Err(bad("every [[agents]] table needs `name = \"...\"`".into())),
            };
            let mut over = match t.remove("preset") {
                Some(toml::Value::String(p)) => presets.get(&p).cloned().ok_or_else(|| {
                    bad(format!(
                        "agent `{name}`: unknown preset `{p}`; presets: {}",
                        preset_names().join(", ")
                    ))
                })?,
                Some(_) => return Err(bad(format!("agent `{name}`: `preset` must be a string"))),
                None => toml::Table::new(),
            };
            over.extend(t);
            add(name, over)?;
        }
        if order.is_empty() {
            return Err(bad(
                "the matrix has no agents: set `matrix.agents` or add [[agents]] tables".into(),
            ));
        }
        let matrix = Matrix {
            name: m.name.clone(),
            seed: m.seed,
            plants: m.plants.clone(),
            agents,
            agent_order: order,
            seeds: m.seeds.clone(),
            train_noise: m.train_noise.clone(),
            eval_noise: m.eval_noise.clone(),
            eval_episodes: m.eval_episodes,
            greedy: m.greedy,
            paper: m.paper,
            record: m.record,
        };
        let cells = matrix.cells()?;
        let mut seen = BTreeMap::new();
        for c in &cells {
            if seen.insert(c.key.clone(), ()).is_some() {
                return Err(bad(format!(
                    "duplicate cell key `{}`: a plant, agent, seed or training σ is listed twice",
                    c.key
                )));
            }
        }
        Ok(matrix)
    }

    /// Every cell, in declared order (plants × agents × seeds × training noise).
    pub fn cells(&self) -> anyhow::Result<Vec<Cell>> {
        let mut out = Vec::new();
        for p in &self.plants {
            let s = spec::resolve(p)?;
            let plant_defaults = plant_train_defaults(&s);
            for a in &self.agent_order {
                for seed in &self.seeds {
                    for n in &self.train_noise {
                        let key = format!("{}__{a}__s{seed}__n{n}", s.name());
                        let base = &self.agents[a];
                        // Plant defaults apply under the agent's explicit options.
                        let mut cfg = match &plant_defaults {
                            Some(d) => {
                                let explicit = toml::Table::try_from(base)?;
                                let defaults_cfg = apply_overrides(
                                    &TrainConfig::default(),
                                    d,
                                    &format!("plant `{}` [defaults.train]", s.name()),
                                )?;
                                let mut merged = toml::Table::try_from(&defaults_cfg)?;
                                let default_tbl = toml::Table::try_from(TrainConfig::default())?;
                                for (k, v) in explicit {
                                    if default_tbl.get(&k) != Some(&v) {
                                        merged.insert(k, v);
                                    }
                                }
                                toml::Value::Table(merged).try_into::<TrainConfig>()?
                            }
                            None => base.clone(),
                        };
                        cfg.plant = p.clone();
                        cfg.noise = *n;
                        cfg.seed = rng::mix(self.seed ^ rng::fnv1a(key.as_bytes()));
                        let eval_seed = rng::mix(cfg.seed ^ rng::fnv1a(b"eval"));
                        out.push(Cell {
                            key,
                            plant: s.name().to_string(),
                            agent: a.clone(),
                            seed: *seed,
                            train_noise: *n,
                            config: cfg,
                            eval_seed,
                        });
                    }
                }
            }
        }
        Ok(out)
    }
}

/// The `[defaults.train]` table of a plant file, if any.
pub fn plant_train_defaults(s: &PlantSpec) -> Option<toml::Table> {
    s.file.defaults.as_ref()?.get("train")?.as_table().cloned()
}

/// `--shard i/n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based shard index.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}` is not i/n (e.g. 0/4)"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("shard index `{i}` is not a number"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("shard count `{n}` is not a number"))?;
        if count == 0 || index >= count {
            return Err(format!(
                "shard {index}/{count}: need 0 ≤ i < n (shards are 0-based)"
            ));
        }
        Ok(Shard { index, count })
    }
}

/// Options of a matrix run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Worker threads.
    pub jobs: usize,
    /// Skip complete cells already in `out`.
    pub resume: bool,
    /// Run only this shard.
    pub shard: Option<Shard>,
    /// Show a progress bar.
    pub progress: bool,
    /// The matrix file's text (copied into `out/matrix.toml`).
    pub source_text: String,
}

/// Outcome of one cell.
#[derive(Debug, Clone)]
pub struct CellResult {
    /// The cell.
    pub key: String,
    /// Evaluation at each σ.
    pub evals: Vec<eval::EvalSummary>,
}

/// What a matrix run did.
#[derive(Debug)]
pub struct RunSummary {
    /// Cells in this shard.
    pub cells_total: usize,
    /// Cells computed now.
    pub computed: usize,
    /// Cells skipped because complete.
    pub skipped: usize,
    /// Wall seconds.
    pub seconds: f64,
    /// Sum over computed cells of training seconds.
    pub train_seconds: f64,
    /// Sum over computed cells of evaluation seconds.
    pub eval_seconds: f64,
    /// Whether every cell of the whole matrix is now in `out`.
    pub complete: bool,
}

fn cell_dir(out: &Path, key: &str) -> PathBuf {
    out.join("cells").join(key)
}

/// True if the cell's directory exists (it only appears, by rename, once complete).
pub fn cell_complete(out: &Path, key: &str) -> bool {
    cell_dir(out, key).join("done.json").exists()
}

/// Runs (this shard of) a matrix into `opts.out`.
pub fn run(m: &Matrix, opts: &RunOptions) -> anyhow::Result<RunSummary> {
    crate::io::ensure_writable_dir(&opts.out)?;
    let matrix_json = opts.out.join("matrix.json");
    if matrix_json.exists() {
        let old: Matrix = serde_json::from_str(&std::fs::read_to_string(&matrix_json)?)
            .with_context(|| format!("{} is not a matrix.json", matrix_json.display()))?;
        // A different matrix may only replace one that left no finished cells
        // (e.g. a committed summary without its cells): results are never mixed.
        let has_cells = old
            .cells()
            .map(|cs| cs.iter().any(|c| cell_complete(&opts.out, &c.key)))
            .unwrap_or(true);
        if &old != m && has_cells {
            anyhow::bail!(
                "{} holds results of a different matrix; choose another --out (nothing was changed)",
                opts.out.display()
            );
        }
    }
    let all = m.cells()?;
    let mine: Vec<Cell> = all
        .iter()
        .enumerate()
        .filter(|(i, _)| opts.shard.is_none_or(|s| i % s.count == s.index))
        .map(|(_, c)| c.clone())
        .collect();
    let done_before: Vec<bool> = mine
        .iter()
        .map(|c| cell_complete(&opts.out, &c.key))
        .collect();
    if !opts.resume && done_before.iter().any(|d| *d) {
        anyhow::bail!(
            "{} already holds finished cells of this matrix; pass --resume to keep them and run the rest",
            opts.out.display()
        );
    }
    write_json(&matrix_json, m)?;
    write_text(&opts.out.join("matrix.toml"), &opts.source_text)?;
    std::fs::create_dir_all(opts.out.join("cells"))?;
    // Leftovers of cells killed mid-run are never trusted.
    for e in std::fs::read_dir(opts.out.join("cells"))?.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        if n.starts_with('.') && n.ends_with(".partial") {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
    let todo: Vec<&Cell> = mine
        .iter()
        .zip(&done_before)
        .filter(|(_, d)| !**d)
        .map(|(c, _)| c)
        .collect();
    let skipped = mine.len() - todo.len();
    let bar = if opts.progress {
        indicatif::ProgressBar::new(todo.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} cells [{bar:30}] {pos}/{len}  {elapsed} (ETA {eta})  {msg}",
        )
        .expect("template")
        .progress_chars("=> "),
    );
    if skipped > 0 {
        bar.println(format!("resuming: {skipped} finished cell(s) kept"));
    }
    let start = Instant::now();
    let best = std::sync::Mutex::new((f64::NEG_INFINITY, String::new()));
    let errors = std::sync::Mutex::new(Vec::<String>::new());
    let times = std::sync::Mutex::new((0.0f64, 0.0f64));
    let finished = AtomicUsize::new(0);
    // A shared queue instead of a recursive split: each worker takes the next
    // cell as soon as it is free, so uneven cells (a 500-step MLP evaluation vs
    // a 10-step VQC one) balance out. Order never affects results.
    let next = AtomicUsize::new(0);
    let run_one = |cell: &Cell| match run_cell(m, cell, &opts.out) {
        Ok((res, tsec, esec)) => {
            let r0 = &res.evals[0];
            {
                let mut b = best.lock().expect("lock");
                if r0.mean_return > b.0 {
                    *b = (
                        r0.mean_return,
                        format!("best {} {:.1} (σ={})", cell.key, r0.mean_return, r0.sigma),
                    );
                }
                bar.set_message(b.1.clone());
            }
            let mut t = times.lock().expect("lock");
            t.0 += tsec;
            t.1 += esec;
            finished.fetch_add(1, Ordering::Relaxed);
            bar.inc(1);
        }
        Err(e) => {
            bar.println(format!("cell {} failed: {e:#}", cell.key));
            errors
                .lock()
                .expect("lock")
                .push(format!("{}: {e:#}", cell.key));
            bar.inc(1);
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..opts.jobs.max(1).min(todo.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(cell) = todo.get(i) else { break };
                    run_one(cell);
                }
            });
        }
    });
    bar.finish_and_clear();
    let errors = errors.into_inner().expect("lock");
    if !errors.is_empty() {
        anyhow::bail!(
            "{} cell(s) failed (finished cells are kept; fix and rerun with --resume):\n  {}",
            errors.len(),
            errors.join("\n  ")
        );
    }
    let complete = all.iter().all(|c| cell_complete(&opts.out, &c.key));
    write_summary(m, &opts.out)?;
    let (train_seconds, eval_seconds) = times.into_inner().expect("lock");
    Ok(RunSummary {
        cells_total: mine.len(),
        computed: finished.into_inner(),
        skipped,
        seconds: start.elapsed().as_secs_f64(),
        train_seconds,
        eval_seconds,
        complete,
    })
}

/// Trains and evaluates one cell into `cells/<key>/` atomically. Returns its
/// results and the (train, eval) wall seconds.
pub fn run_cell(m: &Matrix, cell: &Cell, out: &Path) -> anyhow::Result<(CellResult, f64, f64)> {
    let spec = Arc::new(spec::resolve(&cell.config.plant)?);
    let partial = out.join("cells").join(format!(".{}.partial", cell.key));
    if partial.exists() {
        std::fs::remove_dir_all(&partial)?;
    }
    std::fs::create_dir_all(&partial)?;
    let noise = NoiseConfig::default();
    let mut outcome = train::train(&cell.config, spec.clone(), &noise, &mut train::Quiet)?;
    let t_eval = Instant::now();
    let mut evals = Vec::new();
    let mut eval_steps = 0usize;
    for (j, s) in m.eval_noise.iter().enumerate() {
        let r = eval::evaluate(
            outcome.policy.as_mut(),
            &spec,
            cell.config.backend,
            &noise,
            *s,
            j,
            m.eval_episodes,
            cell.eval_seed,
            m.greedy,
            None,
        )?;
        eval_steps += r.lengths.iter().sum::<usize>();
        evals.push(r);
    }
    if m.record == RecordMode::BestWorst {
        record_cell(m, cell, &spec, outcome.policy.as_mut(), &evals, &partial)?;
    }
    let eval_seconds = t_eval.elapsed().as_secs_f64();
    let rc = crate::train::RunConfig {
        cpsbench_version: env!("CARGO_PKG_VERSION").into(),
        exp: cell.key.clone(),
        train: cell.config.clone(),
        noise: noise.clone(),
        plant_source: spec.source.clone(),
        num_params: outcome.policy.num_params(),
    };
    crate::train::save_run(&partial, &rc, &outcome)?;
    write_text(&partial.join("eval.csv"), &eval_csv(&evals))?;
    write_text(
        &partial.join("eval_episodes.csv"),
        &eval_episodes_csv(&evals),
    )?;
    write_json(
        &partial.join("timing.json"),
        &serde_json::json!({
            "train_seconds": outcome.seconds,
            "eval_seconds": eval_seconds,
            "env_steps": outcome.env_steps,
            "us_per_step": outcome.seconds * 1e6 / outcome.env_steps.max(1) as f64,
            "eval_env_steps": eval_steps,
        }),
    )?;
    write_json(
        &partial.join("done.json"),
        &serde_json::json!({"cell": cell.key, "plant": cell.plant, "agent": cell.agent, "seed": cell.seed, "train_noise": cell.train_noise}),
    )?;
    let final_dir = cell_dir(out, &cell.key);
    if final_dir.exists() {
        std::fs::remove_dir_all(&final_dir)?;
    }
    std::fs::rename(&partial, &final_dir)
        .with_context(|| format!("cannot finish cell {}", cell.key))?;
    outcome.log.clear();
    Ok((
        CellResult {
            key: cell.key.clone(),
            evals,
        },
        outcome.seconds,
        eval_seconds,
    ))
}

/// Records, per σ, the best, worst and median evaluation episode of a cell into
/// `eval_sigma<σ>.rrd` (re-running those episodes from their seeds), so a big
/// matrix stays at a few hundred kB of recordings per cell and σ.
fn record_cell(
    m: &Matrix,
    cell: &Cell,
    spec: &Arc<PlantSpec>,
    policy: &mut dyn crate::policy::Policy,
    evals: &[eval::EvalSummary],
    dir: &Path,
) -> anyhow::Result<()> {
    for (j, r) in evals.iter().enumerate() {
        let picks = crate::record::best_worst_median_labeled(&r.returns);
        let meta = crate::record::RecordMeta {
            agent: cell.agent.clone(),
            seed: cell.seed,
            title: format!(
                "{} at σ = {} (best, worst, median of {})",
                cell.key, r.sigma, r.episodes
            ),
            episode_labels: picks.iter().map(|(_, l)| l.clone()).collect(),
            extra: vec![
                ("cell".into(), cell.key.clone()),
                ("matrix".into(), m.name.clone()),
            ],
        };
        let episodes: Vec<usize> = picks.iter().map(|(i, _)| *i).collect();
        let path = dir.join(format!("eval_sigma{}.rrd", r.sigma));
        crate::record::record_eval_episodes(
            &path,
            policy,
            spec,
            cell.config.backend,
            &NoiseConfig::default(),
            r.sigma,
            j,
            cell.eval_seed,
            m.greedy,
            &episodes,
            &meta,
        )?;
    }
    Ok(())
}

/// `eval.csv`: one row per σ.
pub fn eval_csv(evals: &[eval::EvalSummary]) -> String {
    let mut s =
        String::from("sigma,episodes,greedy,mean_return,std_return,success_rate,mean_length\n");
    for r in evals {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            fmt_f64(r.sigma),
            r.episodes,
            r.greedy,
            fmt_f64(r.mean_return),
            fmt_f64(r.std_return),
            fmt_f64(r.success_rate),
            fmt_f64(r.mean_length)
        );
    }
    s
}

fn eval_episodes_csv(evals: &[eval::EvalSummary]) -> String {
    let mut s = String::from("sigma,episode,return,length\n");
    for r in evals {
        for (e, (ret, len)) in r.returns.iter().zip(&r.lengths).enumerate() {
            let _ = writeln!(s, "{},{e},{},{len}", fmt_f64(r.sigma), fmt_f64(*ret));
        }
    }
    s
}

/// Rebuilds `summary.csv` (one row per cell × σ, declared cell order) from the cells present in `out`.
pub fn write_summary(m: &Matrix, out: &Path) -> anyhow::Result<usize> {
    let mut s = String::from(
        "cell,plant,agent,seed,train_noise,sigma,episodes,greedy,mean_return,std_return,success_rate,mean_length,num_params,train_episodes,train_env_steps,train_last100_mean\n",
    );
    let mut n = 0;
    for c in m.cells()? {
        let dir = cell_dir(out, &c.key);
        if !cell_complete(out, &c.key) {
            continue;
        }
        n += 1;
        let cfg: crate::train::RunConfig =
            serde_json::from_str(&std::fs::read_to_string(dir.join("config.json"))?)
                .with_context(|| format!("{}/config.json", dir.display()))?;
        let log = std::fs::read_to_string(dir.join("reward_log.csv"))?;
        let rows: Vec<Vec<&str>> = log
            .lines()
            .skip(1)
            .map(|l| l.split(',').collect())
            .collect();
        let returns: Vec<f64> = rows
            .iter()
            .map(|r| r[1].parse().unwrap_or(f64::NAN))
            .collect();
        let steps = rows.last().map(|r| r[6]).unwrap_or("0");
        let tail = &returns[returns.len().saturating_sub(100)..];
        let last100 = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
        let ev = std::fs::read_to_string(dir.join("eval.csv"))?;
        for line in ev.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                c.key,
                c.plant,
                c.agent,
                c.seed,
                fmt_f64(c.train_noise),
                f[0],
                f[1],
                f[2],
                f[3],
                f[4],
                f[5],
                f[6],
                cfg.num_params,
                returns.len(),
                steps,
                fmt_f64(last100)
            );
        }
    }
    write_text(&out.join("summary.csv"), &s)?;
    Ok(n)
}

/// Combines shard directories into `out`: checks they ran the same matrix,
/// copies their cells (identical cells may appear in several), and rebuilds
/// `summary.csv`. Returns the matrix and whether it is now complete.
pub fn merge(dirs: &[PathBuf], out: &Path) -> anyhow::Result<(Matrix, usize, bool)> {
    if dirs.is_empty() {
        anyhow::bail!("merge needs at least one shard directory");
    }
    let mut matrix: Option<(Matrix, String, PathBuf)> = None;
    for d in dirs {
        let p = d.join("matrix.json");
        let text = std::fs::read_to_string(&p)
            .with_context(|| format!("{} is not a matrix result (no matrix.json)", d.display()))?;
        let m: Matrix = serde_json::from_str(&text).with_context(|| format!("{}", p.display()))?;
        match &matrix {
            None => {
                let src = std::fs::read_to_string(d.join("matrix.toml")).unwrap_or_default();
                matrix = Some((m, src, d.clone()));
            }
            Some((m0, _, d0)) => {
                if &m != m0 {
                    anyhow::bail!(
                        "{} and {} ran different matrices; only shards of one matrix can be merged",
                        d0.display(),
                        d.display()
                    );
                }
            }
        }
    }
    let (m, src, _) = matrix.expect("at least one");
    crate::io::ensure_writable_dir(out)?;
    let out_matrix = out.join("matrix.json");
    if out_matrix.exists() {
        let old: Matrix = serde_json::from_str(&std::fs::read_to_string(&out_matrix)?)?;
        if old != m {
            anyhow::bail!(
                "{} holds a different matrix; choose another --out",
                out.display()
            );
        }
    }
    write_json(&out_matrix, &m)?;
    write_text(&out.join("matrix.toml"), &src)?;
    std::fs::create_dir_all(out.join("cells"))?;
    let mut copied = 0;
    for c in m.cells()? {
        for d in dirs {
            if !cell_complete(d, &c.key) {
                continue;
            }
            let target = cell_dir(out, &c.key);
            if cell_complete(out, &c.key) {
                let a = std::fs::read(cell_dir(d, &c.key).join("eval.csv"))?;
                let b = std::fs::read(target.join("eval.csv"))?;
                if a != b && d.canonicalize().ok() != out.canonicalize().ok() {
                    anyhow::bail!(
                        "cell {} differs between shards ({}): results are not reproducible",
                        c.key,
                        d.display()
                    );
                }
                continue;
            }
            let tmp = out.join("cells").join(format!(".{}.partial", c.key));
            let _ = std::fs::remove_dir_all(&tmp);
            copy_dir(&cell_dir(d, &c.key), &tmp)?;
            std::fs::rename(&tmp, &target)?;
            copied += 1;
        }
    }
    write_summary(&m, out)?;
    let complete = m.cells()?.iter().all(|c| cell_complete(out, &c.key));
    Ok((m, copied, complete))
}

fn copy_dir(from: &Path, to: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)?.flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()))?;
        } else {
            std::fs::copy(&p, to.join(e.file_name()))?;
        }
    }
    Ok(())
}

/// A compact human-readable table of mean evaluation return per agent × σ (mean ± std across seeds).
pub fn text_summary(m: &Matrix, out: &Path) -> anyhow::Result<String> {
    let csv = std::fs::read_to_string(out.join("summary.csv"))?;
    let mut by: BTreeMap<(String, String, String), Vec<f64>> = BTreeMap::new();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        by.entry((f[1].to_string(), f[2].to_string(), f[5].to_string()))
            .or_default()
            .push(f[8].parse().unwrap_or(f64::NAN));
    }
    let mut s = String::new();
    for p in &m.plants {
        let pname = spec::resolve(p)?.name().to_string();
        let _ = writeln!(
            s,
            "{pname}: mean evaluation return ± sample std across seeds ({} actions, M = {})",
            if m.greedy { "greedy" } else { "sampled" },
            m.eval_episodes
        );
        let _ = write!(s, "  {:<18}", "agent");
        for sg in &m.eval_noise {
            let _ = write!(s, " {:>16}", format!("σ={sg}"));
        }
        s.push('\n');
        for a in &m.agent_order {
            let _ = write!(s, "  {a:<18}");
            for sg in &m.eval_noise {
                match by.get(&(pname.clone(), a.clone(), fmt_f64(*sg))) {
                    Some(v) => {
                        let (mu, sd) = (
                            crate::report::stats::mean(v),
                            crate::report::stats::sample_std(v).unwrap_or(0.0),
                        );
                        let _ = write!(s, " {:>16}", format!("{mu:.1} ± {sd:.1}"));
                    }
                    None => {
                        let _ = write!(s, " {:>16}", "—");
                    }
                }
            }
            s.push('\n');
        }
    }
    Ok(s)
}
