//! Layering of training options and the matrix's cells: agent presets,
//! `[[agents]]` tables, a plant's `[defaults.train]`, and the per-cell plant,
//! seed and noise.
//!
//! This is the matrix's part of config resolution, kept in one file so that it
//! can be replaced as a whole by a shared resolver.

use std::collections::BTreeMap;

use anyhow::Context;

use super::file::{Matrix, MatrixSection};
use crate::plant::{PlantSpec, spec};
use crate::rng;
use crate::train::TrainConfig;

/// The agent presets shipped with cpsbench (`assets/agents.toml`).
pub const AGENT_PRESETS: &str = include_str!("../../assets/agents.toml");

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

/// Resolves `matrix.agents` (presets by name) and the `[[agents]]` tables of
/// a matrix file into each agent's TrainConfig, and the agents' declared order.
pub(super) fn resolve_agents(
    m: &MatrixSection,
    tables: &[toml::Table],
    source: &str,
) -> anyhow::Result<(BTreeMap<String, TrainConfig>, Vec<String>)> {
    let bad = |msg: String| anyhow::anyhow!("{source}: {msg}");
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
    for t in tables {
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
    Ok((agents, order))
}

impl Matrix {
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
