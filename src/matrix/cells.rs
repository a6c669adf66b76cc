//! The matrix's agents and cells, resolved through the one config resolver
//! ([`crate::train::resolve`]), exactly as `cpsbench train` resolves its flags:
//!
//! ```text
//! built-in defaults < plant [defaults.train] < the agent's preset < its [[agents]] table
//!                   < the cell's plant, seed and training σ
//! ```

use std::collections::BTreeMap;

use serde::Serialize;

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
}

/// Each agent resolved without a plant (for the report, and to check every
/// value now), the layers that define it, and the agents' declared order.
pub(super) struct Agents {
    pub configs: BTreeMap<String, TrainConfig>,
    pub layers: BTreeMap<String, Vec<Layer>>,
    pub order: Vec<String>,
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
    };
    let mut add = |name: String, layers: Vec<Layer>| -> anyhow::Result<()> {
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
        let p = resolve::preset_layer(a).map_err(|e| bad(format!("`matrix.agents`: {e:#}")))?;
        add(a.clone(), vec![p])?;
    }
    for t in tables {
        let mut t = t.clone();
        let name = match t.remove("name") {
            Some(toml::Value::String(s)) => s,
            _ => return Err(bad("every [[agents]] table needs `name = \"...\"`".into())),
        };
        let mut layers = Vec::new();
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
                for seed in &self.seeds {
                    for n in &self.train_noise {
                        let key = format!("{}__{a}__s{seed}__n{n}", s.name());
                        let fixed = CellFixed {
                            plant: p,
                            noise: *n,
                            seed: rng::mix(self.seed ^ rng::fnv1a(key.as_bytes())),
                        };
                        let mut layers: Vec<Layer> = plant_layer.iter().cloned().collect();
                        layers.extend(agent_layers.iter().cloned());
                        layers.push(Layer::from_serialize(format!("matrix cell {key}"), &fixed)?);
                        let r = resolve::resolve(&layers)?;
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
                        });
                    }
                }
            }
        }
        Ok(out)
    }
}
