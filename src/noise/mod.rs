//! Noise and CPS faults as channels, per the paper's eq. (1):
//!
//! ```text
//! x_{t+1} = f(x_t, u_t) + w_t        w_t ~ N(0, diag(process_std²))   on the rate components
//! y_t     = h(x_t) + v_t + ε_t       v_t ~ N(0, diag(measurement_std²)), ε_t ~ N(0, σ² I)
//! ```
//!
//! [`NoiseConfig`] is the user-facing setting (its serde field names are the
//! `config.json` schema); [`NoiseConfig::channels`] turns it into small
//! composable channels that [`crate::plant::Env`] applies in this order:
//!
//! 1. **actuator chain** on the commanded action u_t ([`ActuatorChannel`]):
//!    [`ActuatorDropout`] (with probability p the action becomes the no-op
//!    action or the last applied one), [`Saturation`] (every level clamped to
//!    ±`actuator_saturation`), the actuator [`fault`]s in list order, then
//!    the plant file's own [`BiasLimit`] (level + `bias`, clamped to ±`limit`);
//! 2. the [`disturbance`]s of the step (forces and torques on named bodies,
//!    applied by the physics engine), the dynamics step, then **process noise** w_t ([`ProcessNoise`]). It is
//!    physics, not a channel: it acts on generalised velocities (joint speeds,
//!    body velocities), never on positions, because a random velocity kick is a
//!    random generalised impulse, which keeps the rigid-body state consistent
//!    (no teleporting through joints or contacts) and integrates into position
//!    noise through the dynamics, as real disturbances do;
//! 3. **sensor chain** on the reading h(x_{t+1}) ([`SensorChannel`]):
//!    [`Measurement`] (v_t and ε_t, then quantisation to the resolution, one
//!    dimension at a time), the sensor [`fault`]s in list order, [`Delay`] (the policy sees the reading from
//!    `sensor_delay` steps ago), then [`SensorDropout`] (with probability p the
//!    previous delivered observation is repeated).
//!
//! At a reset the sensor chain sees y_0 too (measurement noise is drawn, the
//! delay line is filled with it), the actuator chain forgets its history.
//!
//! Every source draws from its own named stream, seeded at every reset with
//! `rng::stream(seed, name)` — `obs-noise`, `process-noise`, `faults` (sensor
//! dropout), `actuator-faults` — so enabling one never changes the draws of
//! another. A new fault is a new channel type (plus its test) added to a chain
//! in [`NoiseConfig::channels`]; `Env::step` does not change.

mod actuation;
mod delay;
pub mod disturbance;
mod dropout;
pub mod fault;
pub mod level;
mod measurement;
pub mod perturbation;
mod process;

use serde::{Deserialize, Serialize};

pub use actuation::{BiasLimit, Saturation};
pub use delay::Delay;
pub use disturbance::{DisturbKind, DisturbSpec, Disturbances};
pub use dropout::{ActuatorDropout, SensorDropout};
pub use fault::{FaultKind, FaultSpec, parse_inline};
pub use measurement::Measurement;
pub use process::ProcessNoise;

/// What replaces a dropped actuator command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DropoutFallback {
    /// The plant's no-op action (all actuator levels zero), or action 0 if none.
    #[default]
    Noop,
    /// The previously applied action.
    Last,
}

/// Noise and fault settings; `None` / empty means "the plant file's default".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Process-noise std per state dimension. Rates only: one value broadcasts
    /// to every rate state and leaves the positions at 0.
    pub process_noise: Option<Vec<f64>>,
    /// Measurement-noise std per observation dimension (one value broadcasts).
    pub obs_noise: Option<Vec<f64>>,
    /// The paper's evaluation noise σ: ε ~ N(0, σ² I) on every observation dimension.
    pub sigma: f64,
    /// Sensor delay in steps.
    pub sensor_delay: usize,
    /// Quantisation resolution per observation dimension (one value broadcasts); 0 = off.
    pub quantization: Option<Vec<f64>>,
    /// Probability that the sensor repeats its previous observation.
    pub sensor_dropout: f64,
    /// Probability that the actuator drops the commanded action.
    pub actuator_dropout: f64,
    /// What a dropped actuator command becomes.
    pub dropout_fallback: DropoutFallback,
    /// Saturation: every actuator level clamped to ±this (in addition to the file's limits).
    pub actuator_saturation: Option<f64>,
    /// Sensor and actuator faults with onsets, durations and intermittency ([`fault`]).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultSpec>,
    /// Forces and torques on named bodies, applied by the physics ([`disturbance`]).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub disturbances: Vec<DisturbSpec>,
    /// Physical parameters changed from the plant file's ([`perturbation`]).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub perturbations: Vec<perturbation::PerturbSpec>,
    /// A difficulty level of the plant file (`easy`, `medium`, `hard`; `none`
    /// or absent: no level) under the settings above ([`level`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub level: Option<String>,
}

/// Longest sensor delay accepted without a plant at hand: the longest horizon
/// a plant file may declare. Against a plant, the bound is its own horizon
/// (the delay line holds that many readings).
pub const MAX_SENSOR_DELAY: usize = crate::plant::spec::MAX_HORIZON;

/// A bad [`NoiseConfig`] value, naming the config field (`sigma`,
/// `sensor_dropout`, `obs_noise`, …). A front end that spells the field
/// differently (the CLI's `--noise`) can downcast to this and use `message`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct FieldError {
    /// The [`NoiseConfig`] field.
    pub field: &'static str,
    /// What is wrong with its value.
    pub message: String,
}

fn field_error(field: &'static str, message: String) -> FieldError {
    FieldError { field, message }
}

/// The largest magnitude a noise std, fault value or level may have: what
/// `f32` holds. Observations reach policies (ONNX, Python) and states reach
/// rapier as `f32`; past this, one draw is `inf` there, and the episode
/// "diverges" from a setting that could only ever mean a typo.
pub const F32_LIMIT: f64 = f32::MAX as f64;

/// A user vector broadcast to `n` dimensions (a single value repeats); every
/// value finite and ≥ 0. The error says what is wrong, without naming the field.
fn spread(v: &[f64], n: usize) -> Result<Vec<f64>, String> {
    for x in v {
        if !(x.is_finite() && *x >= 0.0) {
            return Err(format!("every value must be a finite number ≥ 0, got {x}"));
        }
        if *x > F32_LIMIT {
            return Err(format!(
                "{x:e} is outside the f32 range states and observations are computed in (≤ {F32_LIMIT:e})"
            ));
        }
    }
    match v.len() {
        1 => Ok(vec![v[0]; n]),
        l if l == n => Ok(v.to_vec()),
        l => Err(format!("expected 1 or {n} values, got {l}")),
    }
}

/// Broadcasts a user vector to `n` dimensions (a single value repeats),
/// naming `what` in the error if a value or the length is wrong.
pub fn broadcast(v: &[f64], n: usize, what: &str) -> anyhow::Result<Vec<f64>> {
    spread(v, n).map_err(|m| anyhow::anyhow!("{what}: {m}"))
}

/// Parses a comma-separated list of numbers (`"0.1,0.2"`), naming the flag in errors.
pub fn parse_list(s: &str, flag: &str) -> anyhow::Result<Vec<f64>> {
    s.split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| anyhow::anyhow!("{flag}: `{}` is not a number", t.trim()))
        })
        .collect()
}

/// A per-step context handed to sensor channels.
#[derive(Debug, Clone, Copy)]
pub struct SensorCtx<'a> {
    /// Steps taken in the episode (0 at the reset).
    pub t: usize,
    /// The true state the reading was made from.
    pub state: &'a [f64],
}

/// One stage of the sensor chain: rewrites the reading in place.
pub trait SensorChannel: Send {
    /// Starts an episode: reseeds its stream from `seed` and sees the first
    /// reading `y0` (as left by the channels before it), which it may rewrite.
    fn reset(&mut self, seed: u64, y0: &mut [f64], ctx: &SensorCtx<'_>);
    /// One step: rewrites the reading `y` (as left by the channels before it).
    fn apply(&mut self, y: &mut [f64], ctx: &SensorCtx<'_>);
}

/// What the actuator chain transforms: the discrete action and the actuator
/// levels it stands for (the action's levels from the plant file on entry).
#[derive(Debug)]
pub struct Command<'a> {
    /// The action index (a channel that replaces the action also replaces `levels`).
    pub action: usize,
    /// Actuator levels, in actuator order.
    pub levels: &'a mut [f64],
}

/// A per-step context handed to actuator channels.
#[derive(Debug, Clone, Copy)]
pub struct ActuatorCtx {
    /// Steps taken in the episode before this one.
    pub t: usize,
    /// The action applied at the previous step (the no-op action after a reset).
    pub last_applied: usize,
}

/// One stage of the actuator chain: rewrites the command in place.
pub trait ActuatorChannel: Send {
    /// Starts an episode: reseeds its stream from `seed`, forgets history.
    fn reset(&mut self, seed: u64);
    /// One step: rewrites the command (as left by the channels before it).
    fn apply(&mut self, cmd: &mut Command<'_>, ctx: &ActuatorCtx);
}

/// The facts about a plant its channels depend on, filled by the plant layer
/// (this module does not read plant files).
#[derive(Debug, Clone, Default)]
pub struct PlantPorts {
    /// Per state dimension: (name, is a rate, default process-noise std).
    pub states: Vec<(String, bool, f64)>,
    /// Per observation dimension: default measurement-noise std.
    pub obs_noise: Vec<f64>,
    /// Per action: its actuator levels.
    pub action_levels: Vec<Vec<f64>>,
    /// The no-op action (all levels zero, or 0 if none).
    pub noop_action: usize,
    /// Per actuator: the file's (bias, limit).
    pub actuators: Vec<(f64, Option<f64>)>,
    /// The plant's horizon in steps: the longest useful sensor delay (0 = unknown).
    pub horizon: usize,
    /// Observation names, in observation order (fault targets).
    pub obs_names: Vec<String>,
    /// Actuator names, in actuator order (fault targets).
    pub actuator_names: Vec<String>,
    /// Body names, in `[[bodies]]` order (disturbance targets).
    pub body_names: Vec<String>,
    /// The control step in seconds (periodic disturbances).
    pub dt: f64,
}

/// The noise and faults of one environment, ready to apply.
pub struct Channels {
    /// Applied to every commanded action, in order.
    pub actuator: Vec<Box<dyn ActuatorChannel>>,
    /// Process noise on the state after each dynamics step.
    pub process: ProcessNoise,
    /// Applied to every reading, in order.
    pub sensor: Vec<Box<dyn SensorChannel>>,
    /// Forces and torques the dynamics apply at each step.
    pub disturbances: Disturbances,
}

impl NoiseConfig {
    /// Checks ranges; the error names the offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(self.sigma.is_finite() && self.sigma >= 0.0) {
            return Err(field_error(
                "sigma",
                format!("σ must be a finite number ≥ 0, got {}", self.sigma),
            ));
        }
        if self.sigma > F32_LIMIT {
            return Err(field_error(
                "sigma",
                format!(
                    "σ = {:e} is outside the f32 range observations are computed in (≤ {F32_LIMIT:e})",
                    self.sigma
                ),
            ));
        }
        for (p, name) in [
            (self.sensor_dropout, "sensor_dropout"),
            (self.actuator_dropout, "actuator_dropout"),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(field_error(
                    name,
                    format!("must be a probability in [0, 1], got {p}"),
                ));
            }
        }
        if self.sensor_delay > MAX_SENSOR_DELAY {
            return Err(field_error(
                "sensor_delay",
                format!(
                    "must be at most {MAX_SENSOR_DELAY} steps (the longest plant horizon), got {}",
                    self.sensor_delay
                ),
            ));
        }
        if let Some(s) = self.actuator_saturation
            && (!s.is_finite() || s <= 0.0 || s > F32_LIMIT)
        {
            return Err(field_error(
                "actuator_saturation",
                format!("must be a positive number ≤ {F32_LIMIT:e} (f32), got {s}"),
            ));
        }
        for (i, f) in self.faults.iter().enumerate() {
            f.validate(i)?;
        }
        for (i, d) in self.disturbances.iter().enumerate() {
            d.validate(i)?;
        }
        for (i, p) in self.perturbations.iter().enumerate() {
            p.validate(i)?;
        }
        Ok(())
    }

    /// Validates the settings against `plant` and builds its channels, in
    /// the order the module documentation gives.
    pub fn channels(&self, plant: &PlantPorts) -> Result<Channels, FieldError> {
        self.validate()?;
        let n = plant.states.len();
        let m = plant.obs_noise.len();
        let per_dim = |v: &Option<Vec<f64>>, dims, default: Vec<f64>, field| match v {
            Some(v) => spread(v, dims).map_err(|m| field_error(field, m)),
            None => Ok(default),
        };
        if plant.horizon > 0 && self.sensor_delay > plant.horizon {
            return Err(field_error(
                "sensor_delay",
                format!(
                    "must be at most the plant's horizon of {} steps, got {}",
                    plant.horizon, self.sensor_delay
                ),
            ));
        }
        let default_process = plant.states.iter().map(|s| s.2).collect();
        let process = match &self.process_noise {
            // One value means "this std on every state it can act on": the rates.
            Some(v) if v.len() == 1 && n != 1 => {
                let all = spread(v, n).map_err(|m| field_error("process_noise", m))?;
                all.iter()
                    .zip(&plant.states)
                    .map(|(x, s)| if s.1 { *x } else { 0.0 })
                    .collect()
            }
            _ => per_dim(&self.process_noise, n, default_process, "process_noise")?,
        };
        for ((name, rate, _), std) in plant.states.iter().zip(&process) {
            if *std > 0.0 && !rate {
                return Err(field_error(
                    "process_noise",
                    format!(
                        "state `{name}` is not a rate; process noise acts on velocities only (give 0 for it)"
                    ),
                ));
            }
        }
        let obs = per_dim(&self.obs_noise, m, plant.obs_noise.clone(), "obs_noise")?;
        let quant = per_dim(&self.quantization, m, vec![0.0; m], "quantization")?;

        let mut actuator: Vec<Box<dyn ActuatorChannel>> = Vec::new();
        if self.actuator_dropout > 0.0 {
            actuator.push(Box::new(ActuatorDropout::new(
                self.actuator_dropout,
                self.dropout_fallback,
                plant.noop_action,
                plant.action_levels.clone(),
            )));
        }
        if let Some(s) = self.actuator_saturation {
            actuator.push(Box::new(Saturation::new(s)));
        }
        let mut sensor: Vec<Box<dyn SensorChannel>> = Vec::new();
        let measurement = Measurement::new(obs, self.sigma, quant);
        if measurement.is_active() {
            sensor.push(Box::new(measurement));
        }
        for (i, f) in self.faults.iter().enumerate() {
            match f.build(i, plant)? {
                fault::Built::Sensor(c) => sensor.push(c),
                fault::Built::Actuator(c) => actuator.push(c),
            }
        }
        actuator.push(Box::new(BiasLimit::new(plant.actuators.clone())));
        if self.sensor_delay > 0 {
            sensor.push(Box::new(Delay::new(self.sensor_delay)));
        }
        if self.sensor_dropout > 0.0 {
            sensor.push(Box::new(SensorDropout::new(self.sensor_dropout)));
        }
        Ok(Channels {
            actuator,
            process: ProcessNoise::new(process),
            sensor,
            disturbances: Disturbances::new(&self.disturbances, plant)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ports() -> PlantPorts {
        PlantPorts {
            states: vec![("x".into(), false, 0.0), ("v".into(), true, 0.0)],
            obs_noise: vec![0.0, 0.0],
            action_levels: vec![vec![-1.0], vec![0.0], vec![1.0]],
            noop_action: 1,
            actuators: vec![(0.0, None)],
            horizon: 10,
            obs_names: vec!["x".into(), "v".into()],
            actuator_names: vec!["push".into()],
            body_names: vec!["cart".into()],
            dt: 0.02,
        }
    }

    #[test]
    fn errors_name_config_fields() {
        let bad = |c: NoiseConfig| c.channels(&ports()).err().unwrap();
        let e = bad(NoiseConfig {
            sigma: -0.1,
            ..Default::default()
        });
        assert_eq!(e.field, "sigma");
        assert!(
            e.to_string()
                .starts_with("sigma: σ must be a finite number ≥ 0")
        );
        let e = bad(NoiseConfig {
            sensor_dropout: 2.0,
            ..Default::default()
        });
        assert_eq!(e.field, "sensor_dropout");
        let e = bad(NoiseConfig {
            obs_noise: Some(vec![0.1, 0.2, 0.3]),
            ..Default::default()
        });
        assert_eq!(e.to_string(), "obs_noise: expected 1 or 2 values, got 3");
        let e = bad(NoiseConfig {
            process_noise: Some(vec![0.1, 0.1]),
            ..Default::default()
        });
        assert_eq!(e.field, "process_noise");
        assert!(e.message.contains("`x` is not a rate"), "{e}");
        let e = bad(NoiseConfig {
            actuator_saturation: Some(0.0),
            ..Default::default()
        });
        assert_eq!(e.field, "actuator_saturation");
    }

    #[test]
    fn one_process_noise_value_acts_on_the_rates_only() {
        let c = NoiseConfig {
            process_noise: Some(vec![0.5]),
            ..Default::default()
        };
        assert!(c.channels(&ports()).is_ok());
        let e = NoiseConfig {
            sensor_delay: 11,
            ..Default::default()
        };
        let e = e.channels(&ports()).err().unwrap();
        assert_eq!(e.field, "sensor_delay");
        assert!(e.message.contains("horizon of 10"), "{e}");
    }

    #[test]
    fn a_quiet_config_builds_only_the_file_limits() {
        let c = NoiseConfig::default().channels(&ports()).unwrap();
        assert_eq!(c.actuator.len(), 1);
        assert!(c.sensor.is_empty());
    }
}
