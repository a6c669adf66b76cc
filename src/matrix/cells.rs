//! The matrix's agents and cells, resolved through the one config resolver
//! ([`crate::train::resolve`]), exactly as `cpsbench train` resolves its flags:
//!
//! ```text
//! built-in defaults < plant [defaults.train] < the agent's preset < its [[agents]] table
//!                   < the cell's plant, seed and training σ
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::file::{Matrix, MatrixSection};
use crate::plant::spec;
use crate::rng;
use crate::train::TrainConfig;
use crate::train::resolve::{self, Layer};

pub use crate::train::resolve::{AGENT_PRESETS, preset_names};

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
    /// Where each value of `config` came from.
    pub sources: BTreeMap<String, String>,
    /// Seed of the evaluation episodes.
    pub eval_seed: u64,
    /// The ONNX model an agent brought from elsewhere evaluates (no training step).
    pub onnx: Option<PathBuf>,
    /// The classical controller the agent is (no training step).
    pub controller: Option<String>,
}

/// An agent that is an ONNX model (`[[agents]] name = "…" onnx = "model.onnx"`):
/// evaluated under the matrix's protocol, never trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OnnxAgent {
    /// The model file, resolved against the matrix file's folder.
    pub path: PathBuf,
    /// FNV-1a (hex) of the model file when the matrix was read, so a resumed
    /// run never mixes cells of two different models (a template: of all its files).
    pub fnv1a: String,
    /// A templated path (`models/{plant}/ppo_s{seed}.onnx`): the file of each
    /// `plant/seed` (plant name, training seed), resolved when the matrix was read.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub files: BTreeMap<String, PathBuf>,
}

impl OnnxAgent {
    /// The model a cell of `plant` (its name) and training `seed` evaluates.
    pub fn path_for(&self, plant: &str, seed: u64) -> PathBuf {
        self.files
            .get(&format!("{plant}/{seed}"))
            .cloned()
            .unwrap_or_else(|| self.path.clone())
    }

    /// Every model file and the plant name it is for (`None`: every plant).
    pub fn models(&self) -> Vec<(Option<&str>, &Path)> {
        if self.files.is_empty() {
            return vec![(None, self.path.as_path())];
        }
        self.files
            .iter()
            .map(|(k, p)| (k.rsplit_once('/').map(|(plant, _)| plant), p.as_path()))
            .collect()
    }
}

/// The placeholders an ONNX path may hold.
const ONNX_PLACEHOLDERS: [&str; 2] = ["{plant}", "{seed}"];

/// The keys an ONNX agent's table may hold: it has no training options.
const ONNX_AGENT_KEYS: [&str; 1] = ["backend"];

/// The [`OnnxAgent`] of `[[agents]]` table `t` (its `onnx` entry already
/// taken out) in matrix file `source`.
fn onnx_agent(
    name: &str,
    onnx: &str,
    t: &toml::Table,
    source: &str,
    plants: &[String],
    seeds: &[u64],
) -> anyhow::Result<OnnxAgent> {
    if let Some(k) = t.keys().find(|k| !ONNX_AGENT_KEYS.contains(&k.as_str())) {
        anyhow::bail!(
            "agent `{name}` evaluates the ONNX model {onnx} and is not trained: `{k}` does not apply (an ONNX agent may set only {} and `actions`)",
            ONNX_AGENT_KEYS.join(", ")
        );
    }
    let dir = Path::new(source).parent().unwrap_or(Path::new(""));
    let path = dir.join(onnx);
    let stripped = ONNX_PLACEHOLDERS
        .iter()
        .fold(onnx.to_string(), |s, p| s.replace(p, ""));
    if stripped.contains('{') || stripped.contains('}') {
        anyhow::bail!(
            "agent `{name}`: onnx path {onnx:?} has a placeholder other than {}",
            ONNX_PLACEHOLDERS.join(" and ")
        );
    }
    if stripped == onnx {
        let bytes = crate::policy::onnx::read_model(&path)
            .map_err(|e| anyhow::anyhow!("agent `{name}`: {e:#}"))?;
        let path = path.canonicalize().unwrap_or(path);
        return Ok(OnnxAgent {
            path,
            fnv1a: crate::results::hex_hash(&bytes),
            files: BTreeMap::new(),
        });
    }
    // A template: one file per plant and training seed, every one present.
    let mut files = BTreeMap::new();
    let (mut missing, mut hashes) = (Vec::new(), String::new());
    for plant in plants {
        for seed in seeds {
            let f = dir.join(
                onnx.replace("{plant}", plant)
                    .replace("{seed}", &seed.to_string()),
            );
            match crate::policy::onnx::read_model(&f) {
                Ok(bytes) => {
                    hashes.push_str(&crate::results::hex_hash(&bytes));
                    files.insert(format!("{plant}/{seed}"), f.canonicalize().unwrap_or(f));
                }
                Err(e) => missing.push(format!("{} ({e:#})", f.display())),
            }
        }
    }
    if !missing.is_empty() {
        anyhow::bail!(
            "agent `{name}`: onnx template {onnx:?} needs a model per plant and seed; {} of {} cannot be read:\n  {}",
            missing.len(),
            plants.len() * seeds.len(),
            missing.join("\n  ")
        );
    }
    Ok(OnnxAgent {
        path,
        fnv1a: crate::results::hex_hash(hashes.as_bytes()),
        files,
    })
}

/// Each agent resolved without a plant (for the report, and to check every
/// value now), the layers that define it, and the agents' declared order.
pub(super) struct Agents {
    pub configs: BTreeMap<String, TrainConfig>,
    pub layers: BTreeMap<String, Vec<Layer>>,
    pub order: Vec<String>,
    pub onnx: BTreeMap<String, OnnxAgent>,
    /// Agent name → the classical controller it is (`lqr`): evaluated, never trained.
    pub controllers: BTreeMap<String, String>,
    /// Agent name → its declared action mode (`actions = …`).
    pub actions: BTreeMap<String, super::ActionMode>,
}

/// Resolves `matrix.agents` (presets by name) and the `[[agents]]` tables of a
/// matrix file; errors name the file, the agent and the field.
pub(super) fn resolve_agents(
    m: &MatrixSection,
    tables: &[toml::Table],
    source: &str,
) -> anyhow::Result<Agents> {
    let bad = |msg: String| anyhow::anyhow!("{source}: {msg}");
    let mut out = Agents {
        configs: BTreeMap::new(),
        layers: BTreeMap::new(),
        order: Vec::new(),
        onnx: BTreeMap::new(),
        controllers: BTreeMap::new(),
        actions: BTreeMap::new(),
    };
    let mut onnx = BTreeMap::new();
    let mut controllers = BTreeMap::new();
    // Plant names, for `{plant}` in templated ONNX paths (a plant may be given as a file).
    let plant_names: Vec<String> = m
        .plants
        .iter()
        .map(|p| spec::resolve(p).map(|s| s.name().to_string()))
        .collect::<anyhow::Result<_>>()
        .map_err(|e| bad(format!("{e:#}")))?;
    // A controller is not trained: each cell's config records no episodes (below).
    let untrained =
        |name: &str, t: &toml::Table| Layer::from_toml(format!("agents.{name} in {source}"), t);
    let mut add = |name: String, layers: Vec<Layer>| -> anyhow::Result<()> {
        crate::names::check_field(&name, "agent name", source)?;
        for l in &layers {
            for forbidden in ["plant", "seed", "noise"] {
                if l.values.contains_key(forbidden) {
                    return Err(bad(format!(
                        "agent `{name}` sets `{forbidden}` ({}), which each cell sets itself (use matrix.plants / seeds / train_noise)",
                        l.source
                    )));
                }
            }
        }
        let cfg = resolve::resolve(&layers)?.config;
        if out.configs.insert(name.clone(), cfg).is_some() {
            return Err(bad(format!("agent `{name}` is declared twice")));
        }
        out.layers.insert(name.clone(), layers);
        out.order.push(name);
        Ok(())
    };
    for a in &m.agents {
        if crate::control::CONTROLLERS.contains(&a.as_str()) {
            controllers.insert(a.clone(), a.clone());
            add(a.clone(), vec![untrained(a, &toml::Table::new())])?;
            continue;
        }
        let p = resolve::preset_layer(a).map_err(|e| bad(format!("`matrix.agents`: {e:#}")))?;
        add(a.clone(), vec![p])?;
    }
    for t in tables {
        let mut t = t.clone();
        let name = match t.remove("name") {
            Some(toml::Value::String(s)) => s,
            _ => return Err(bad("every [[agents]] table needs `name = \"...\"`".into())),
        };
        // Evaluation, not training: taken out before the table becomes a config layer.
        let actions = match t.remove("actions") {
            Some(v) => Some(
                super::ActionMode::parse(&v).map_err(|e| bad(format!("agent `{name}`: {e}")))?,
            ),
            None => None,
        };
        if let Some(a) = actions {
            out.actions.insert(name.clone(), a);
        }
        let mut layers = Vec::new();
        match t.remove("controller") {
            Some(toml::Value::String(c)) if crate::control::CONTROLLERS.contains(&c.as_str()) => {
                if let Some(k) = t.keys().find(|k| *k != "backend") {
                    return Err(bad(format!(
                        "agent `{name}` is the `{c}` controller and is not trained: `{k}` does not apply (a controller agent may set only `backend` and `actions`)"
                    )));
                }
                if actions == Some(super::ActionMode::Sampled) {
                    return Err(bad(format!(
                        "agent `{name}` is the `{c}` controller, which is deterministic: `actions = \"sampled\"` does not apply"
                    )));
                }
                controllers.insert(name.clone(), c);
                add(name.clone(), vec![untrained(&name, &t)])?;
                continue;
            }
            Some(v) => {
                return Err(bad(format!(
                    "agent `{name}`: `controller` must be one of {:?}, got {v}",
                    crate::control::CONTROLLERS
                )));
            }
            None => {}
        }
        match t.remove("onnx") {
            Some(toml::Value::String(path)) => {
                let a = onnx_agent(&name, &path, &t, source, &plant_names, &m.seeds)
                    .map_err(|e| bad(format!("{e:#}")))?;
                onnx.insert(name.clone(), a);
                layers.push(Layer::from_toml(format!("agents.{name} in {source}"), &t));
                add(name, layers)?;
                continue;
            }
            Some(_) => return Err(bad(format!("agent `{name}`: `onnx` must be a path string"))),
            None => {}
        }
        match t.remove("preset") {
            Some(toml::Value::String(p)) => layers.push(
                resolve::preset_layer(&p).map_err(|e| bad(format!("agent `{name}`: {e:#}")))?,
            ),
            Some(_) => return Err(bad(format!("agent `{name}`: `preset` must be a string"))),
            None => {}
        }
        layers.push(Layer::from_toml(format!("agents.{name} in {source}"), &t));
        add(name, layers)?;
    }
    out.onnx = onnx;
    out.controllers = controllers;
    if out.order.is_empty() {
        return Err(bad(
            "the matrix has no agents: set `matrix.agents` or add [[agents]] tables".into(),
        ));
    }
    Ok(out)
}

/// What a cell fixes itself, as the last layer of its config.
#[derive(Serialize)]
struct CellFixed<'a> {
    plant: &'a str,
    noise: f64,
    seed: u64,
}

impl Matrix {
    /// Every cell, in declared order (plants × agents × seeds × training noise).
    pub fn cells(&self) -> anyhow::Result<Vec<Cell>> {
        let mut out = Vec::new();
        for p in &self.plants {
            let s = spec::resolve(p)?;
            let plant_layer = Layer::plant_defaults(&s);
            for a in &self.agent_order {
                let agent_layers = self
                    .agent_layers
                    .get(a)
                    .ok_or_else(|| anyhow::anyhow!("agent `{a}` has no definition"))?;
                let onnx = self.onnx_agents.get(a);
                let controller = self.controller_agents.get(a).cloned();
                // A controller without settings for this plant has no cells here.
                if self
                    .controller_skips
                    .get(a)
                    .is_some_and(|p| p.iter().any(|p| p == s.name()))
                {
                    continue;
                }
                // A model that is not trained here has no training noise: one level, the first.
                let levels = if onnx.is_some() || controller.is_some() {
                    &self.train_noise[..self.train_noise.len().min(1)]
                } else {
                    &self.train_noise[..]
                };
                for seed in &self.seeds {
                    // A templated model: this plant's and training seed's file.
                    let onnx = onnx.map(|o| o.path_for(s.name(), *seed));
                    for n in levels {
                        let key = format!("{}__{a}__s{seed}__n{n}", s.name());
                        // Built from checked names; checked again because it is a folder.
                        crate::names::check_component(&key)?;
                        let fixed = CellFixed {
                            plant: p,
                            noise: *n,
                            seed: rng::mix(self.seed ^ rng::fnv1a(key.as_bytes())),
                        };
                        let mut layers: Vec<Layer> = plant_layer.iter().cloned().collect();
                        layers.extend(agent_layers.iter().cloned());
                        layers.push(Layer::from_serialize(format!("matrix cell {key}"), &fixed)?);
                        let mut r = resolve::resolve(&layers)?;
                        if let Some(p) = &onnx {
                            // No training: config.json records no episodes, and where the policy came from.
                            r.config.episodes = 0;
                            r.sources.insert("onnx".into(), p.display().to_string());
                        }
                        if let Some(c) = &controller {
                            r.config.episodes = 0;
                            r.sources.insert("controller".into(), c.clone());
                        }
                        let eval_seed = rng::mix(r.config.seed ^ rng::fnv1a(b"eval"));
                        out.push(Cell {
                            key,
                            plant: s.name().to_string(),
                            agent: a.clone(),
                            seed: *seed,
                            train_noise: *n,
                            config: r.config,
                            sources: r.sources,
                            eval_seed,
                            onnx: onnx.clone(),
                            controller: controller.clone(),
                        });
                    }
                }
            }
        }
        Ok(out)
    }
}
