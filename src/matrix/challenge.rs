//! The challenge axes of a matrix: difficulty levels, perturbation sweeps and
//! named fault/disturbance/perturbation sets, each an extra evaluation
//! condition of every cell it applies to.
//!
//! ```toml
//! [matrix]
//! levels = ["none", "easy", "medium", "hard"]   # the plants' [levels.NAME]
//!
//! [[sweeps]]                                      # one condition per value
//! name = "pole-mass"
//! plants = ["cartpole"]                           # default: every plant
//! param = "bodies.pole.mass"
//! values = [0.05, 0.1, 0.2, 0.4, 0.8]
//!
//! [[challenges]]                                  # any noise-schema table
//! name = "theta-bias"
//! plants = ["cartpole"]
//! faults = [{ kind = "sensor-bias", obs = "theta", value = 0.05 }]
//! ```
//!
//! Each challenge is evaluated at the first evaluation σ in the matrix's
//! primary action mode, on the same episode seeds as every other condition
//! (common random numbers), and labelled in `eval.csv`'s `challenge` column:
//! the level name, `NAME=VALUE` for a sweep point, or the challenge's name.
//! Every challenge is checked against every plant it applies to when the
//! matrix is read (names of observations, bodies and parameters, ranges).

use serde::{Deserialize, Serialize};

use crate::noise::NoiseConfig;
use crate::noise::perturbation::PerturbSpec;
use crate::plant::{Backend, Env, PlantSpec};

/// One extra evaluation condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Challenge {
    /// The `challenge` column's label.
    pub label: String,
    /// Plant names it applies to (empty: every plant).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub plants: Vec<String>,
    /// The noise, faults, disturbances, perturbations or level it evaluates under.
    pub noise: NoiseConfig,
    /// For a sweep point: the sweep's name and the value (for the robustness plot).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepPoint>,
}

/// Where a challenge sits on a perturbation sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPoint {
    /// The sweep's name.
    pub name: String,
    /// The parameter path.
    pub param: String,
    /// The parameter's value.
    pub value: f64,
}

/// A `[[sweeps]]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SweepSpec {
    name: String,
    #[serde(default)]
    plants: Vec<String>,
    param: String,
    values: Vec<f64>,
}

impl Challenge {
    /// Whether the challenge applies to plant `name`.
    pub fn applies_to(&self, plant: &str) -> bool {
        self.plants.is_empty() || self.plants.iter().any(|p| p == plant)
    }
}

/// Resolves the `levels` axis, `[[sweeps]]` and `[[challenges]]` of a matrix
/// file and checks each against every plant it applies to (by building its
/// environment on the backend every agent of the matrix uses).
pub(super) fn resolve(
    levels: &[String],
    sweeps: &[SweepSpec],
    tables: &[toml::Table],
    specs: &[PlantSpec],
    backends: &[Backend],
) -> anyhow::Result<Vec<Challenge>> {
    let mut out: Vec<Challenge> = Vec::new();
    for l in levels {
        out.push(Challenge {
            label: l.clone(),
            plants: Vec::new(),
            noise: NoiseConfig {
                level: Some(l.clone()),
                ..Default::default()
            },
            sweep: None,
        });
    }
    for (i, s) in sweeps.iter().enumerate() {
        let what = format!("`sweeps[{i}]` (`{}`)", s.name);
        // Sweep names label plots and recordings' file names.
        crate::names::check(&s.name).map_err(|why| {
            anyhow::anyhow!(
                "`sweeps[{i}].name` {:?} {why}, and it becomes part of file names; use {}",
                s.name,
                crate::names::RULE
            )
        })?;
        if s.values.is_empty() {
            anyhow::bail!("{what}: `values` is empty");
        }
        for v in &s.values {
            let p = PerturbSpec {
                param: s.param.clone(),
                value: Some(*v),
                scale: None,
                dist: None,
                low: None,
                high: None,
                mean: None,
                std: None,
                start: None,
                rate: None,
                amplitude: None,
                period: None,
            };
            out.push(Challenge {
                label: format!("{}={v}", s.name),
                plants: s.plants.clone(),
                noise: NoiseConfig {
                    perturbations: vec![p],
                    ..Default::default()
                },
                sweep: Some(SweepPoint {
                    name: s.name.clone(),
                    param: s.param.clone(),
                    value: *v,
                }),
            });
        }
    }
    for (i, t) in tables.iter().enumerate() {
        let mut t = t.clone();
        let name = match t.remove("name") {
            Some(toml::Value::String(n)) => n,
            _ => anyhow::bail!("`challenges[{i}]` needs a `name` (its label in the results)"),
        };
        // Challenge names label recordings' file names.
        crate::names::check(&name).map_err(|why| {
            anyhow::anyhow!(
                "`challenges[{i}].name` {name:?} {why}, and it becomes part of file names; use {}",
                crate::names::RULE
            )
        })?;
        let plants: Vec<String> = match t.remove("plants") {
            None => Vec::new(),
            Some(v) => v.try_into().map_err(|e: toml::de::Error| {
                anyhow::anyhow!("`challenges[{i}].plants`: {}", e.message())
            })?,
        };
        let noise: NoiseConfig =
            toml::Value::Table(t)
                .try_into()
                .map_err(|e: toml::de::Error| {
                    anyhow::anyhow!("`challenges[{i}]` (`{name}`): {}", e.message())
                })?;
        out.push(Challenge {
            label: name,
            plants,
            noise,
            sweep: None,
        });
    }
    for (i, c) in out.iter().enumerate() {
        if out[..i].iter().any(|o| o.label == c.label) {
            anyhow::bail!("challenge `{}` is listed twice", c.label);
        }
        for p in &c.plants {
            if !specs.iter().any(|s| s.name() == p) {
                let names: Vec<&str> = specs.iter().map(|s| s.name()).collect();
                anyhow::bail!(
                    "challenge `{}`: plant `{p}` is not in `matrix.plants` ({})",
                    c.label,
                    names.join(", ")
                );
            }
        }
        for s in specs.iter().filter(|s| c.applies_to(s.name())) {
            for b in backends {
                Env::new(std::sync::Arc::new(s.clone()), *b, &c.noise).map_err(|e| {
                    anyhow::anyhow!("challenge `{}` on plant `{}`: {e:#}", c.label, s.name())
                })?;
            }
        }
    }
    Ok(out)
}
