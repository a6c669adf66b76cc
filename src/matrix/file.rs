//! The matrix file: its TOML schema, parsing and validation, and the resolved
//! [`Matrix`] that is written as `matrix.json` and read back by a resumed run,
//! `merge` and `report`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::eval::HardwareLevel;
use crate::plant::spec;
use crate::policy::onnx::OnnxPolicy;
use crate::train::TrainConfig;
use crate::train::resolve::Layer;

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
    /// Agent presets by name (see `assets/agents.toml`), or a classical controller
    /// (`lqr`: evaluated, not trained); `[[agents]]` tables add more
    /// (a table with `onnx = "model.onnx"`, relative to the matrix file, is an ONNX
    /// policy that is evaluated, not trained).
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
    /// Evaluate every σ twice: with sampled actions and with greedy ones, on
    /// the same episode seeds (needs `greedy = false`). The report then shows
    /// both side by side.
    #[serde(default)]
    pub also_greedy: bool,
    /// Rollouts per σ of the `also_greedy` pass (default: `eval_episodes`).
    /// Greedy returns spread little, and a study with a time budget (the
    /// paper's, ≤ 60 s) can afford fewer of them.
    #[serde(default)]
    pub greedy_episodes: Option<usize>,
    /// This matrix is the paper's study: put the published numbers beside ours.
    #[serde(default)]
    pub paper: bool,
    /// Recordings per cell.
    #[serde(default)]
    pub record: RecordMode,
    /// Hardware-noise levels every VQC agent is evaluated at: a device name
    /// or file (`"ibm-fez"`), or a rate table (`{p2 = 0.01, readout = 0.02}`,
    /// optionally with `name = "…"` as its label). The first level is used at
    /// every σ of `eval_noise`, the others at its first σ. Other agents are
    /// evaluated once per σ, as without this list.
    #[serde(default)]
    pub eval_gate_noise: Vec<toml::Value>,
    /// Difficulty levels every cell is also evaluated at (the plants'
    /// `[levels.NAME]`, or `none`), at the first σ (see [`super::challenge`]).
    #[serde(default)]
    pub levels: Vec<String>,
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
    /// Perturbation sweeps (see [`super::challenge`]).
    #[serde(default)]
    sweeps: Vec<super::challenge::SweepSpec>,
    /// Named challenge sets (see [`super::challenge`]).
    #[serde(default)]
    challenges: Vec<toml::Table>,
}

/// A resolved matrix: every agent's full TrainConfig, ready to run.
///
/// This is also the schema of `matrix.json`: the run writes it, and a resumed run,
/// `merge` and `report` read it back with this same type.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Matrix {
    /// Study name.
    pub name: String,
    /// Matrix seed (also seeds the report's bootstrap).
    pub seed: u64,
    /// Plant names, in declared order.
    pub plants: Vec<String>,
    /// Agent name → its options resolved without a plant (before the cell sets
    /// plant, seed and noise, and before a plant's `[defaults.train]` applies).
    pub agents: BTreeMap<String, TrainConfig>,
    /// Agent name → the layers that define it (its preset, its `[[agents]]` table),
    /// which every cell resolves over the plant's `[defaults.train]`.
    #[serde(default)]
    pub agent_layers: BTreeMap<String, Vec<Layer>>,
    /// Agents in declared order.
    pub agent_order: Vec<String>,
    /// Agent name → the ONNX model it evaluates, for agents brought as ONNX
    /// files (evaluated only; their `agents` entry holds the defaults and backend).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub onnx_agents: BTreeMap<String, super::OnnxAgent>,
    /// Agent name → the classical controller (`lqr`) it is: evaluated, never trained.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub controller_agents: BTreeMap<String, String>,
    /// Controller agent → the plants of the matrix it has no settings for
    /// (no `[control.lqr]`, no `[control.energy]`): those cells are not run,
    /// and the report's tables show the agent only where it applies.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub controller_skips: BTreeMap<String, Vec<String>>,
    /// Training seeds.
    pub seeds: Vec<u64>,
    /// Training σ levels.
    pub train_noise: Vec<f64>,
    /// Evaluation σ levels.
    pub eval_noise: Vec<f64>,
    /// Evaluation rollouts M per σ.
    pub eval_episodes: usize,
    /// Greedy (argmax) evaluation actions instead of sampled ones.
    pub greedy: bool,
    /// Agent name → its declared action mode (`actions = …` in its
    /// `[[agents]]` table), overriding `greedy` for that agent (see
    /// [`super::actions`]). Absent in files written before it existed.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub agent_actions: BTreeMap<String, super::actions::ActionMode>,
    /// Also evaluate with greedy actions (beside the sampled ones), on the
    /// same episode seeds. Absent (false) in files written before it existed.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub also_greedy: bool,
    /// Rollouts per σ of the `also_greedy` pass, when it differs from `eval_episodes`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub greedy_episodes: Option<usize>,
    /// This matrix is the paper's study: print the paper's numbers beside ours.
    #[serde(default)]
    pub paper: bool,
    /// Recording mode.
    #[serde(default)]
    pub record: RecordMode,
    /// Hardware-noise levels of the VQC evaluation sweep (empty: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub eval_hardware: Vec<HardwareLevel>,
    /// Challenge conditions: levels, sweep points, named sets (empty: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub challenges: Vec<super::challenge::Challenge>,
}

/// Resolves one entry of `eval_gate_noise` (`what` names it in errors).
fn hardware_level(v: &toml::Value, what: &str) -> anyhow::Result<HardwareLevel> {
    match v {
        toml::Value::String(device) => {
            let d = crate::policy::quantum::resolve_device(device)
                .map_err(|e| anyhow::anyhow!("{what}: device {device:?}: {e:#}"))?;
            Ok(HardwareLevel {
                label: d.name,
                noise: d.noise,
            })
        }
        toml::Value::Table(t) => {
            let mut t = t.clone();
            let name = match t.remove("name") {
                None => None,
                Some(toml::Value::String(n)) if !n.trim().is_empty() => Some(n),
                Some(other) => {
                    anyhow::bail!("{what}: `name` must be a non-empty string, got {other}")
                }
            };
            let noise =
                crate::policy::quantum::parse_gate_noise(&toml::Value::Table(t).to_string())
                    .map_err(|e| anyhow::anyhow!("{what}: {e:#}"))?;
            let mut level = HardwareLevel::from_rates(noise);
            if let Some(n) = name {
                level.label = n;
            }
            Ok(level)
        }
        other => anyhow::bail!(
            "{what}: expected a device name or a table of rates like {{p2 = 0.01}}, got {other}"
        ),
    }
}

impl Matrix {
    /// Whether a result row with hardware-noise label `label` belongs in the
    /// main tables: rows without a level, and the first level of the sweep
    /// (the others are the hardware-noise study's).
    pub fn is_main_level(&self, label: &str) -> bool {
        label.is_empty() || self.eval_hardware.first().is_some_and(|l| l.label == label)
    }

    /// The action modes every σ is evaluated with, in `eval.csv` order:
    /// `[greedy]` alone, or `[false, true]` (sampled, then greedy) with
    /// `also_greedy`.
    pub fn eval_modes(&self) -> Vec<bool> {
        if self.also_greedy && !self.greedy {
            vec![false, true]
        } else {
            vec![self.greedy]
        }
    }

    /// Reads and validates a matrix file.
    pub fn from_path(path: &Path) -> anyhow::Result<Self> {
        // Size-capped and regular files only: `/dev/zero` must not read forever.
        let text = spec::read_text_capped(path, "matrix file")?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Reads a `matrix.json` written by a matrix run, naming the file on error.
    pub fn read_json(path: &Path) -> anyhow::Result<Self> {
        let m: Self = crate::results::read_json(path)?;
        // A `matrix.json` is read back from folders anyone may have edited (a
        // shard to merge): its names become folders as a matrix file's do.
        let source = path.display().to_string();
        crate::names::check_field(&m.name, "`name`", &source)?;
        for a in m.agents.keys() {
            crate::names::check_field(a, "agent name", &source)?;
        }
        Ok(m)
    }

    /// Writes this matrix as `matrix.json` at `path`, atomically.
    pub fn write_json(&self, path: &Path) -> anyhow::Result<()> {
        crate::io::write_json(path, self)
    }

    /// Parses and validates matrix text; `source` names it in errors.
    pub fn parse(text: &str, source: &str) -> anyhow::Result<Self> {
        let f: MatrixFile = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| spec::line_of(text, s.start)).unwrap_or(1);
            anyhow::anyhow!("{source}:{line}: {}", e.message())
        })?;
        let m = &f.matrix;
        let bad = |msg: String| anyhow::anyhow!("{source}: {msg}");
        // `results/<name>/` is the default `--out`.
        crate::names::check_field(&m.name, "`matrix.name`", source)?;
        super::axes::check_distinct(m, &f.sweeps, &f.challenges, &f.agents).map_err(bad)?;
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
        if m.also_greedy && m.greedy {
            return Err(bad(
                "`matrix.also_greedy = true` adds greedy evaluations to sampled ones; with `greedy = true` every evaluation is already greedy (set one of them)".into(),
            ));
        }
        if m.greedy_episodes.is_some() && !m.also_greedy {
            return Err(bad(
                "`matrix.greedy_episodes` sets the rollouts of the `also_greedy` pass; set `also_greedy = true` too (or remove it)".into(),
            ));
        }
        if m.greedy_episodes == Some(0) {
            return Err(bad("`matrix.greedy_episodes` must be at least 1".into()));
        }
        if m.eval_episodes == 0 {
            return Err(bad("`matrix.eval_episodes` must be at least 1".into()));
        }
        let most = crate::eval::MAX_EVAL_EPISODES;
        for (field, n) in [
            ("eval_episodes", Some(m.eval_episodes)),
            ("greedy_episodes", m.greedy_episodes),
        ] {
            if let Some(n) = n.filter(|n| *n > most) {
                return Err(bad(format!(
                    "`matrix.{field}` must be at most {most}, got {n}"
                )));
            }
        }
        let mut eval_hardware: Vec<HardwareLevel> = Vec::new();
        for (i, v) in m.eval_gate_noise.iter().enumerate() {
            let level = hardware_level(v, &format!("`matrix.eval_gate_noise[{i}]`"))
                .map_err(|e| bad(format!("{e:#}")))?;
            if eval_hardware.iter().any(|l| l.label == level.label) {
                return Err(bad(format!(
                    "`matrix.eval_gate_noise[{i}]`: the label `{}` is listed twice (give a table `name`)",
                    level.label
                )));
            }
            eval_hardware.push(level);
        }
        let mut specs = Vec::new();
        for p in &m.plants {
            specs.push(spec::resolve(p).map_err(|e| bad(format!("plant `{p}`: {e:#}")))?);
        }
        super::axes::check_distinct_plants(&m.plants, &specs).map_err(bad)?;
        let agents = super::cells::resolve_agents(m, &f.agents, source)?;
        // An ONNX model that does not fit a plant is refused now, not cell by cell.
        for (name, a) in &agents.onnx {
            for (plant, model) in a.models() {
                for s in specs.iter().filter(|s| plant.is_none_or(|p| p == s.name())) {
                    OnnxPolicy::load_for(model, s)
                        .map_err(|e| bad(format!("agent `{name}`: {e:#}")))?;
                }
            }
        }
        // A controller runs on the plants that declare its settings; one
        // that applies to none of them (a misspelt plant, a wrong backend) is refused.
        let mut controller_skips = BTreeMap::new();
        for (name, c) in &agents.controllers {
            let backend = agents.configs[name].backend;
            let mut skipped = Vec::new();
            let mut first_error = None;
            for s in &specs {
                if let Err(e) = crate::control::build(c, s, backend) {
                    first_error.get_or_insert(format!("plant `{}`: {e:#}", s.name()));
                    skipped.push(s.name().to_string());
                }
            }
            if skipped.len() == specs.len() {
                return Err(bad(format!(
                    "agent `{name}` (the `{c}` controller) applies to none of the matrix's plants; {}",
                    first_error.unwrap_or_default()
                )));
            }
            if !skipped.is_empty() {
                controller_skips.insert(name.clone(), skipped);
            }
        }
        let mut backends: Vec<_> = agents.configs.values().map(|c| c.backend).collect();
        backends.sort_by_key(|b| format!("{b:?}"));
        backends.dedup();
        let challenges =
            super::challenge::resolve(&m.levels, &f.sweeps, &f.challenges, &specs, &backends)
                .map_err(|e| bad(format!("{e:#}")))?;
        let matrix = Matrix {
            challenges,
            name: m.name.clone(),
            seed: m.seed,
            plants: m.plants.clone(),
            agents: agents.configs,
            agent_layers: agents.layers,
            agent_order: agents.order,
            onnx_agents: agents.onnx,
            controller_agents: agents.controllers,
            controller_skips,
            seeds: m.seeds.clone(),
            train_noise: m.train_noise.clone(),
            eval_noise: m.eval_noise.clone(),
            eval_episodes: m.eval_episodes,
            greedy: m.greedy,
            agent_actions: agents.actions,
            also_greedy: m.also_greedy,
            greedy_episodes: m.greedy_episodes,
            paper: m.paper,
            record: m.record,
            eval_hardware,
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
}
