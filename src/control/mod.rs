//! Classical controllers, the baselines a control engineer compares RL
//! against. Each is one file implementing [`crate::policy::Inference`], so a
//! controller runs wherever a policy does (rollout, eval, recordings): it
//! puts all the probability on the action it chooses (logit 0 against −∞ for
//! the others), so sampled and greedy actions agree.
//!
//! Controllers read their settings from the plant file's `[control]` table
//! and see only the observation y_t (never the true state), so noise and
//! faults act on them exactly as on a learned policy.
//!
//! - [`lqr`]: LQR from the plant itself — numerical linearisation of either
//!   backend at the declared equilibrium, a discrete-time algebraic Riccati
//!   equation solved with nalgebra, and the action nearest to the command.
//! - [`energy`]: energy-based swing-up with an LQR catch (pendulums) and
//!   energy pumping (mountain car).
//! - [`pid`]: a PID loop, or a cascade of two, on named observations.
//!
//! On a continuous plant a controller outputs its command
//! ([`crate::policy::Inference::continuous`]); on a discrete one it puts
//! all the probability on the nearest action.

pub mod energy;
pub mod linear;
pub mod lqi;
pub mod lqr;
pub mod pid;

use crate::plant::model::{ObsFn, PlantModel};

/// Controller names `--policy` and matrix agents accept.
pub const CONTROLLERS: &[&str] = &["lqr", "energy", "pid", "lqi"];

/// How reports name controller `name`.
pub fn label(name: &str) -> String {
    match name {
        "lqr" => "LQR".into(),
        "pid" => "PID".into(),
        "energy" => "energy swing-up / pumping".into(),
        "lqi" => "LQI (LQR + integral action)".into(),
        other => other.to_string(),
    }
}

/// Builds controller `name` for `spec` on `backend`.
pub fn build(
    name: &str,
    spec: &crate::plant::PlantSpec,
    backend: crate::plant::Backend,
) -> anyhow::Result<Box<dyn crate::policy::Inference>> {
    match name {
        "lqr" => Ok(Box::new(lqr::Lqr::from_plant(spec, backend)?)),
        "energy" => Ok(Box::new(energy::Energy::from_plant(spec, backend)?)),
        "pid" => Ok(Box::new(pid::Pid::from_plant(spec)?)),
        "lqi" => Ok(Box::new(lqi::Lqi::from_plant(spec, backend)?)),
        _ => anyhow::bail!(
            "unknown controller `{name}` (known: {})",
            CONTROLLERS.join(", ")
        ),
    }
}

/// Checks a plant file's `[control]` table when the file is read: every
/// `[control.NAME]` names a controller and holds only that controller's keys,
/// so a misspelt table or key is an error at load, not settings silently
/// ignored until (or even when) the controller runs.
pub fn check_tables(control: &toml::Table, actuators: &[&str]) -> Result<(), String> {
    for (name, v) in control {
        let checked = match name.as_str() {
            "lqr" => v.clone().try_into::<lqr::Settings>().map(drop),
            "energy" => v.clone().try_into::<energy::Settings>().map(drop),
            "lqi" => v.clone().try_into::<lqi::Settings>().map(drop),
            "pid" => match v.clone().try_into::<pid::LoopSettings>() {
                Ok(s) => {
                    pid::check_actuator(&s, actuators)?;
                    Ok(())
                }
                Err(e) => Err(e),
            },
            _ => {
                return Err(format!(
                    "`[control.{name}]` is not a controller's table (known: {})",
                    CONTROLLERS.join(", ")
                ));
            }
        };
        checked.map_err(|e| format!("`control.{name}`: {}", e.message()))?;
    }
    Ok(())
}

/// The `[control.NAME]` table of `spec` read as `T`; `needs` says what the
/// controller would lack without it (the error when the table is missing).
pub(crate) fn settings<T: serde::de::DeserializeOwned>(
    spec: &crate::plant::PlantSpec,
    name: &str,
    needs: &str,
) -> anyhow::Result<T> {
    let m = spec.model();
    let Some(table) = m.control.as_ref().and_then(|c| c.get(name)).cloned() else {
        anyhow::bail!(
            "plant `{}` has no `[control.{name}]` table: {needs}",
            m.name
        );
    };
    table.try_into().map_err(|e: toml::de::Error| {
        anyhow::anyhow!("{}: `control.{name}`: {}", spec.source, e.message())
    })
}

/// Refuses a plant whose actuators are not exactly one (`who` drives one).
pub(crate) fn one_actuator(spec: &crate::plant::PlantSpec, who: &str) -> anyhow::Result<()> {
    let m = spec.model();
    if m.actuators.len() != 1 {
        anyhow::bail!(
            "plant `{}`: {who} drives one actuator, this plant has {}",
            m.name,
            m.actuators.len()
        );
    }
    Ok(())
}

/// How a controller's command reaches the plant: as the command itself on a
/// continuous plant, or as all the probability on the nearest discrete
/// action (logit 0 against −10⁹), so sampled and greedy actions agree.
#[derive(Debug, Clone)]
pub struct Emit {
    actions: Vec<Vec<f64>>,
    /// Weights of the nearest-action norm (an LQR's R; 1 otherwise).
    r: Vec<f64>,
    continuous: bool,
    dims: usize,
}

impl Emit {
    /// For `spec`'s action space, with nearest-action weights `r` (one per actuator).
    pub fn new(spec: &crate::plant::PlantSpec, r: Vec<f64>) -> Self {
        let m = spec.model();
        Emit {
            actions: m.actions.iter().map(|a| a.levels.clone()).collect(),
            r,
            continuous: spec.is_continuous(),
            dims: m.actuators.len(),
        }
    }
    /// The controller's [`crate::policy::Inference::num_actions`].
    pub fn width(&self) -> usize {
        if self.continuous {
            self.dims
        } else {
            self.actions.len()
        }
    }
    /// The controller's [`crate::policy::Inference::continuous`].
    pub fn continuous(&self) -> bool {
        self.continuous
    }
    /// The discrete action nearest to `u`.
    pub fn nearest(&self, u: &[f64]) -> usize {
        nearest_action(&self.actions, u, &self.r)
    }
    /// Writes command `u` into `out` as the plant takes it.
    pub fn write(&self, u: &[f64], out: &mut [f64]) {
        if self.continuous {
            out.copy_from_slice(u);
            return;
        }
        let best = self.nearest(u);
        for (i, l) in out.iter_mut().enumerate() {
            *l = if i == best { 0.0 } else { -1e9 };
        }
    }
}

/// The index of the action whose levels are nearest to command `u` in the
/// `r`-weighted norm (0 for an empty action set).
pub fn nearest_action(actions: &[Vec<f64>], u: &[f64], r: &[f64]) -> usize {
    let cost = |l: &[f64]| -> f64 {
        l.iter()
            .zip(u)
            .zip(r)
            .map(|((l, u), r)| r * (l - u) * (l - u))
            .sum()
    };
    (0..actions.len())
        .min_by(|&i, &j| cost(&actions[i]).total_cmp(&cost(&actions[j])))
        .unwrap_or(0)
}

/// How a controller reads the state from an observation: each state from
/// an identity observation of it, else from atan2 of its sin and cos
/// observations, else from a declared linear map of other states (a
/// relative angle as the difference of two absolute ones, see
/// [`StateEstimate::with_map`]); a state none of these gives stays at its
/// equilibrium value. Built once, so estimating allocates nothing.
#[derive(Debug, Clone)]
pub struct StateEstimate {
    /// Per state: where it comes from.
    from: Vec<Source>,
}

#[derive(Debug, Clone)]
enum Source {
    Obs(usize),
    Angle {
        sin: usize,
        cos: usize,
    },
    /// Σ wᵢ xᵢ over other states (which are read directly).
    Linear(Vec<(usize, f64)>),
    Fixed,
}

impl StateEstimate {
    /// The estimate for plant `m`.
    pub fn new(m: &PlantModel) -> Self {
        let from = (0..m.states.len())
            .map(|j| {
                let find = |f: ObsFn| {
                    m.observations
                        .iter()
                        .position(|o| o.state == j && o.func == f)
                };
                match (find(ObsFn::Identity), find(ObsFn::Sin), find(ObsFn::Cos)) {
                    (Some(i), _, _) => Source::Obs(i),
                    (None, Some(sin), Some(cos)) => Source::Angle { sin, cos },
                    _ => Source::Fixed,
                }
            })
            .collect();
        StateEstimate { from }
    }

    /// [`StateEstimate::new`] plus a state map: state name → {state name →
    /// weight}, for states no observation carries (a controller table's
    /// `state_map`, e.g. `theta2 = { phi2 = 1.0, phi1 = -1.0 }`). A mapped
    /// state must be unobserved and built only from observed states.
    pub fn with_map(
        m: &PlantModel,
        map: &std::collections::BTreeMap<String, std::collections::BTreeMap<String, f64>>,
        what: &str,
    ) -> anyhow::Result<Self> {
        let mut est = Self::new(m);
        let index = |n: &str| {
            m.state_index(n).ok_or_else(|| {
                anyhow::anyhow!(
                    "{what}: `{n}` is not a state of plant `{}` (states: {})",
                    m.name,
                    m.states
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
        };
        let mut linear = Vec::new();
        for (name, terms) in map {
            let j = index(name)?;
            if !matches!(est.from[j], Source::Fixed) {
                anyhow::bail!(
                    "{what}: state `{name}` is observed; only unobserved states can be mapped"
                );
            }
            let mut t = Vec::new();
            for (other, w) in terms {
                let i = index(other)?;
                if matches!(est.from[i], Source::Fixed) || !w.is_finite() {
                    anyhow::bail!(
                        "{what}: `{name}` can only be built from observed states with finite weights (`{other}` = {w})"
                    );
                }
                t.push((i, *w));
            }
            linear.push((j, t));
        }
        for (j, t) in linear {
            est.from[j] = Source::Linear(t);
        }
        Ok(est)
    }

    /// Writes the estimate from `y` into `x`; unobserved states take `fallback`.
    pub fn estimate(&self, y: &[f64], fallback: &[f64], x: &mut [f64]) {
        for (j, src) in self.from.iter().enumerate() {
            x[j] = match *src {
                Source::Obs(i) => y[i],
                Source::Angle { sin, cos } => y[sin].atan2(y[cos]),
                Source::Linear(_) | Source::Fixed => fallback[j],
            };
        }
        // Mapped states read the directly estimated ones, after them.
        for (j, src) in self.from.iter().enumerate() {
            if let Source::Linear(t) = src {
                x[j] = t.iter().map(|(i, w)| w * x[*i]).sum();
            }
        }
    }
}
