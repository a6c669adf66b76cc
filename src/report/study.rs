//! A matrix result directory loaded for the report: per plant → per agent
//! (and training σ) → per seed, from `matrix.json`, `summary.csv` and each
//! cell's `reward_log.csv` and `timing.json`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::bail;

use super::fmt_sigma;
use crate::matrix::{ActionMode, Matrix};
use crate::results::{self, EvalEpisodeRow, EvalRow, RewardLogProgress, SummaryRow, Timing};

/// One cell: a seed of a series (an ONNX agent's cell has no training returns).
#[derive(Debug, Clone)]
pub struct Cell {
    /// Cell key.
    pub key: String,
    /// Training seed.
    pub seed: u64,
    /// Trained parameters of the policy.
    pub num_params: usize,
    /// Trained parameters of the baseline/critic (0 when it trains none, and
    /// for files written before the split was recorded).
    pub baseline_params: usize,
    /// VQC only: the parameters inside the circuit's gates (from `config.json`).
    pub circuit_params: Option<usize>,
    /// Episodes per policy update (from `config.json`; 1 if it does not say).
    pub batch_episodes: usize,
    /// Training episodes.
    pub train_episodes: usize,
    /// Environment steps in training.
    pub train_env_steps: usize,
    /// Evaluation rows in the matrix's primary action mode (`greedy`), sorted by σ.
    pub evals: Vec<EvalRow>,
    /// The `also_greedy` evaluation rows (greedy actions beside sampled
    /// ones), sorted by σ; empty when the matrix evaluated one mode.
    pub greedy_evals: Vec<EvalRow>,
    /// Every evaluation episode's return, `(σ, greedy, returns)`, from
    /// `eval_episodes.csv`; empty when the file is absent.
    pub eval_returns: Vec<(f64, bool, Vec<f64>)>,
    /// Per-episode training return from `reward_log.csv`.
    pub train_returns: Vec<f64>,
    /// Cumulative environment steps after each training episode (empty when
    /// `reward_log.csv` has no `env_steps` column).
    pub train_steps: Vec<usize>,
    /// Wall clock, if `timing.json` was there.
    pub timing: Option<Timing>,
}

impl Cell {
    /// The evaluation row at σ (within 1e-9) in the primary mode, if any.
    pub fn at_sigma(&self, sigma: f64) -> Option<&EvalRow> {
        self.evals.iter().find(|r| (r.sigma - sigma).abs() < 1e-9)
    }

    /// The `also_greedy` evaluation row at σ, if any.
    pub fn greedy_at_sigma(&self, sigma: f64) -> Option<&EvalRow> {
        self.greedy_evals
            .iter()
            .find(|r| (r.sigma - sigma).abs() < 1e-9)
    }

    /// Every evaluation episode's return at σ in mode `greedy` (empty without
    /// `eval_episodes.csv`).
    pub fn episode_returns(&self, sigma: f64, greedy: bool) -> &[f64] {
        self.eval_returns
            .iter()
            .find(|(s, g, _)| (s - sigma).abs() < 1e-9 && *g == greedy)
            .map_or(&[], |(_, _, v)| v.as_slice())
    }

    /// Policy + baseline parameters.
    pub fn total_params(&self) -> usize {
        self.num_params + self.baseline_params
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
    /// `classical`, `quantum`, `onnx`, or `?` when matrix.json does not say.
    pub kind: String,
    /// A short description of the agent's architecture (e.g. `MLP 2×64`).
    pub arch: String,
    /// How its primary evaluation chose actions (a controller: deterministic).
    pub actions: ActionMode,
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
    /// What the matrix named it by: the built-in name, or the plant file's
    /// path (what [`crate::plant::spec::resolve`] takes to rebuild it).
    pub source: String,
    /// Series in the matrix's agent order, then training-noise order.
    pub series: Vec<Series>,
}

/// A loaded matrix result directory.
#[derive(Debug, Clone)]
pub struct Study {
    /// The result directory.
    pub dir: PathBuf,
    /// `matrix.json`.
    pub meta: Matrix,
    /// Evaluation σ levels present in summary.csv, ascending.
    pub sigmas: Vec<f64>,
    /// Per plant, in the matrix's plant order.
    pub plants: Vec<PlantResults>,
    /// Every `summary.csv` row of the VQC hardware-noise sweep (all levels,
    /// the first included); empty without `eval_gate_noise`.
    pub hardware: Vec<SummaryRow>,
    /// Every `summary.csv` row of a challenge condition (levels, sweeps,
    /// named sets); empty without them.
    pub challenges: Vec<SummaryRow>,
}

impl Study {
    /// Loads `dir/matrix.json`, `dir/summary.csv` and every cell's
    /// `reward_log.csv` (and `timing.json`, if present). Fails naming every
    /// damaged cell (a file missing, truncated or edited, a non-finite number,
    /// a summary out of date with its cells) rather than report it.
    pub fn load(dir: &Path) -> anyhow::Result<Study> {
        if !dir.is_dir() {
            bail!("matrix result directory {} does not exist", dir.display());
        }
        let meta = Matrix::read_json(&dir.join(results::MATRIX_JSON))?;
        let all_rows = read_summary(&dir.join(results::SUMMARY))?;
        super::damage::refuse_damaged(dir, &meta, &all_rows)?;
        // The challenge conditions (levels, sweeps, fault sets) have their own section.
        let (challenges, all_rows): (Vec<SummaryRow>, Vec<SummaryRow>) = all_rows
            .into_iter()
            .partition(|r| !r.eval.challenge.is_empty());
        // The hardware-noise sweep's other levels have their own section.
        let (rows, hardware): (Vec<SummaryRow>, Vec<SummaryRow>) = all_rows
            .into_iter()
            .partition(|r| meta.is_main_level(&r.eval.gate_noise));
        // The sweep runs in each agent's primary action mode only.
        let hardware: Vec<SummaryRow> = hardware
            .into_iter()
            .chain(
                rows.iter()
                    .filter(|r| {
                        !r.eval.gate_noise.is_empty()
                            && r.eval.greedy == meta.greedy_of(&r.cell.agent)
                    })
                    .cloned(),
            )
            .collect();

        let multi_noise = {
            let mut n: Vec<f64> = rows.iter().map(|r| r.cell.train_noise).collect();
            n.sort_by(f64::total_cmp);
            n.dedup();
            n.len() > 1
        };
        let mut sigmas: Vec<f64> = rows.iter().map(|r| r.eval.sigma).collect();
        sigmas.sort_by(f64::total_cmp);
        sigmas.dedup_by(|a, b| (*a - *b).abs() < 1e-9);

        // Group rows by cell, keeping the first-seen order for stability.
        let mut by_cell: BTreeMap<String, Vec<SummaryRow>> = BTreeMap::new();
        for r in rows {
            by_cell.entry(r.cell.key.clone()).or_default().push(r);
        }
        // A plant given as a file is listed by its path in matrix.json and by
        // its name in summary.csv: order by name, remember the path.
        let mut sources: BTreeMap<String, String> = BTreeMap::new();
        let mut plant_order: Vec<String> = Vec::new();
        for p in &meta.plants {
            let name = crate::plant::spec::resolve(p)
                .map_or_else(|_| p.clone(), |s| s.model().name.clone());
            sources.entry(name.clone()).or_insert_with(|| p.clone());
            if !plant_order.contains(&name) {
                plant_order.push(name);
            }
        }
        let mut agent_order = meta.agent_order.clone();
        let mut noise_order = meta.train_noise.clone();
        for rs in by_cell.values() {
            let r = &rs[0].cell;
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
                        let r = &rs[0].cell;
                        if &r.plant == plant
                            && &r.agent == agent
                            && (r.train_noise - noise).abs() < 1e-12
                        {
                            cells.push(load_cell(dir, key, rs.clone(), &meta)?);
                        }
                    }
                    if cells.is_empty() {
                        continue;
                    }
                    cells.sort_by_key(|c| c.seed);
                    let cfg = agent_config(&meta, agent);
                    let cfg = cfg.as_ref();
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
                        actions: meta.action_mode(agent),
                        train_noise: noise,
                        cells,
                    });
                }
            }
            if !series.is_empty() {
                plants.push(PlantResults {
                    name: plant.clone(),
                    source: sources.get(plant).unwrap_or(plant).clone(),
                    series,
                });
            }
        }
        Ok(Study {
            dir: dir.to_path_buf(),
            meta,
            sigmas,
            plants,
            hardware,
            challenges,
        })
    }

    /// Whether any cell also has greedy evaluations beside the primary mode
    /// (a matrix run with `also_greedy`).
    pub fn has_greedy_column(&self) -> bool {
        self.plants
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| &s.cells)
            .any(|c| !c.greedy_evals.is_empty())
    }

    /// The action mode of every series, if they share one (`None`: each
    /// table's Actions column says it per agent).
    pub fn actions(&self) -> Option<ActionMode> {
        let mut it = self
            .plants
            .iter()
            .flat_map(|p| &p.series)
            .map(|s| s.actions);
        let first = it.next()?;
        it.all(|a| a == first).then_some(first)
    }

    /// The action mode of the series labelled `label` (on any plant), as the
    /// tables' Actions column prints it.
    pub fn actions_of(&self, label: &str) -> String {
        self.plants
            .iter()
            .flat_map(|p| &p.series)
            .find(|s| s.label == label)
            .map_or_else(|| "?".into(), |s| s.actions.label().to_string())
    }

    /// The evaluation episodes M, if every row has the same.
    pub fn eval_episodes(&self) -> Option<usize> {
        let mut it = self.rows().map(|r| r.episodes);
        let first = it.next().unwrap_or(self.meta.eval_episodes);
        it.all(|m| m == first).then_some(first)
    }

    /// "sampled actions, M = 500": the protocol in a few words, for plots and the terminal.
    pub fn protocol_short(&self) -> String {
        let actions = match self.actions() {
            Some(ActionMode::Deterministic) => "deterministic actions",
            Some(ActionMode::Sampled) => "sampled actions",
            None => "actions per agent",
        };
        match self.eval_episodes() {
            Some(m) => format!("{actions}, M = {m}"),
            None => format!("{actions}, M varies"),
        }
    }

    fn rows(&self) -> impl Iterator<Item = &EvalRow> {
        self.plants
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| &s.cells)
            .flat_map(|c| &c.evals)
    }

    /// "sampled actions (a ~ π), M = 500 episodes per seed and σ": the
    /// evaluation protocol line every table carries.
    pub fn protocol(&self) -> String {
        let actions = match self.actions() {
            Some(ActionMode::Deterministic) => {
                "**deterministic** actions (argmax π, the mean command, or a controller)"
            }
            Some(ActionMode::Sampled) => "**sampled** actions (a ~ π(·|s))",
            None => {
                "actions per agent (column *Actions*: **sampled** a ~ π(·|s), or **deterministic** argmax π, the mean command, or a controller)"
            }
        };
        let m = match self.eval_episodes() {
            Some(m) => format!("M = {m} episodes"),
            None => "M varies (see summary.csv) episodes".into(),
        };
        let also = if self.has_greedy_column() {
            let mg = self
                .plants
                .iter()
                .flat_map(|p| &p.series)
                .flat_map(|s| &s.cells)
                .flat_map(|c| &c.greedy_evals)
                .map(|r| r.episodes)
                .next()
                .unwrap_or(0);
            format!(
                "; the *greedy* columns evaluate the same policies with argmax actions on the first {mg} of the same episode seeds per seed and σ"
            )
        } else {
            String::new()
        };
        format!("{actions}, {m} per seed and σ{also}")
    }
}

/// Reads `summary.csv`; a matrix that has not run yet has no rows, which is an error here.
fn read_summary(path: &Path) -> anyhow::Result<Vec<SummaryRow>> {
    let rows: Vec<SummaryRow> = results::read_csv(path)?;
    if rows.is_empty() {
        bail!("{}: no result rows (has the matrix run?)", path.display());
    }
    Ok(rows)
}

fn load_cell(
    dir: &Path,
    key: &str,
    mut rows: Vec<SummaryRow>,
    meta: &Matrix,
) -> anyhow::Result<Cell> {
    let primary_greedy = meta.greedy_of(&rows[0].cell.agent);
    rows.sort_by(|a, b| a.eval.sigma.total_cmp(&b.eval.sigma));
    let cdir = dir.join("cells").join(key);
    let log: Vec<RewardLogProgress> = results::read_csv(&cdir.join(results::REWARD_LOG))?;
    let train_returns = log.iter().map(|r| r.ret).collect();
    let train_steps = log.iter().map(|r| r.env_steps).collect::<Option<Vec<_>>>();
    // config.json is read loosely (as JSON): only the counts the efficiency
    // tables need, so a config from another version still reports.
    let cfg: Option<serde_json::Value> = results::read_json(&cdir.join(results::CONFIG)).ok();
    let circuit_params = cfg
        .as_ref()
        .and_then(|c| c.get("circuit_params"))
        .and_then(|v| v.as_u64())
        .map(|v| v as usize);
    let batch_episodes = cfg
        .as_ref()
        .and_then(|c| c.pointer("/train/batch_episodes"))
        .and_then(|v| v.as_u64())
        .map_or(1, |v| v.max(1) as usize);
    let episodes_path = cdir.join(results::EVAL_EPISODES);
    let mut eval_returns: Vec<(f64, bool, Vec<f64>)> = Vec::new();
    if episodes_path.exists() {
        let eps: Vec<EvalEpisodeRow> = results::read_csv(&episodes_path)?;
        // The hardware sweep's other levels share σ and mode with the main
        // level; their episodes belong to the hardware section.
        for e in eps
            .into_iter()
            .filter(|e| meta.is_main_level(&e.gate_noise) && e.challenge.is_empty())
        {
            match eval_returns
                .iter_mut()
                .find(|(s, g, _)| s.to_bits() == e.sigma.to_bits() && *g == e.greedy)
            {
                Some((_, _, v)) => v.push(e.ret),
                None => eval_returns.push((e.sigma, e.greedy, vec![e.ret])),
            }
        }
    }
    let timing_path = cdir.join(results::TIMING);
    let timing = if timing_path.exists() {
        Some(results::read_json::<Timing>(&timing_path)?)
    } else {
        None
    };
    // The cell's columns repeat on every σ row; the lowest σ's row speaks for them.
    let (seed, train) = (rows[0].cell.seed, rows[0].train.clone());
    let (evals, greedy_evals): (Vec<EvalRow>, Vec<EvalRow>) = rows
        .into_iter()
        .map(|r| r.eval)
        .partition(|e| e.greedy == primary_greedy);
    Ok(Cell {
        key: key.to_string(),
        seed,
        num_params: train.num_params,
        baseline_params: train.baseline_params,
        circuit_params,
        batch_episodes,
        train_episodes: train.train_episodes,
        train_env_steps: train.train_env_steps,
        train_returns,
        train_steps: train_steps.unwrap_or_default(),
        timing,
        evals,
        greedy_evals,
        eval_returns,
    })
}

/// An agent's options as their `config.json` names and values: the report
/// describes agents by the file schema, not by how the Rust types spell them.
/// An ONNX agent is described by its model file instead.
pub(super) fn agent_config(m: &Matrix, agent: &str) -> Option<serde_json::Value> {
    if let Some(c) = m.controller_agents.get(agent) {
        return Some(serde_json::json!({"agent": "controller", "controller": c}));
    }
    if let Some(o) = m.onnx_agents.get(agent) {
        let file = o.path.file_name().map(|f| f.to_string_lossy().into_owned());
        return Some(serde_json::json!({"agent": "onnx", "onnx": file}));
    }
    m.agents
        .get(agent)
        .and_then(|c| serde_json::to_value(c).ok())
}

fn agent_kind(cfg: Option<&serde_json::Value>) -> String {
    cfg.and_then(|c| c.get("agent"))
        .and_then(|a| a.as_str())
        .unwrap_or("?")
        .to_string()
}

/// `MLP 2×64` / `VQC L=3, z0, re-upload, input scaling`, from the agent's config.
pub(super) fn describe_agent(cfg: Option<&serde_json::Value>) -> String {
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
            // Trained under hardware noise: a device model, or explicit rates.
            if let Some(d) = c.get("device").and_then(|v| v.as_str()) {
                parts.push(format!("trained under {d}"));
            } else if c
                .get("gate_noise")
                .and_then(|v| v.as_object())
                .is_some_and(|o| o.values().any(|x| x.as_f64().is_some_and(|x| x > 0.0)))
            {
                parts.push("trained under gate noise".into());
            }
            parts.join(", ")
        }
        Some("controller") => format!(
            "{} (classical baseline, not trained)",
            crate::control::label(c.get("controller").and_then(|v| v.as_str()).unwrap_or("?"))
        ),
        Some("onnx") => match c.get("onnx").and_then(|v| v.as_str()) {
            Some(f) => format!("ONNX {f}"),
            None => "ONNX".into(),
        },
        _ => String::new(),
    }
}
