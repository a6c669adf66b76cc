//! Noise and CPS faults, per the paper's eq. (1):
//!
//! ```text
//! x_{t+1} = f(x_t, u_t) + w_t        w_t ~ N(0, diag(process_std²))   on the rate components
//! y_t     = h(x_t) + v_t + ε_t       v_t ~ N(0, diag(measurement_std²)), ε_t ~ N(0, σ² I)
//! ```
//!
//! **Process noise acts on generalised velocities** (joint speeds, body
//! velocities), never on positions: a random velocity kick is a random
//! generalised impulse, which keeps the rigid-body state physically consistent
//! (no teleporting through joints or contacts) and integrates into position
//! noise through the dynamics, as real disturbances do.
//!
//! Then the "cyber" faults, applied in this order after v_t and ε_t:
//! quantisation (round each dimension to its resolution), delay (the policy
//! sees the observation from `sensor_delay` steps ago), sensor dropout (with
//! probability p the previous delivered observation is repeated). On the
//! actuation side: actuator dropout (with probability p the commanded action
//! is replaced by the no-op action, or by the last applied action) and
//! saturation (levels clamped to ±limit).
//!
//! Every source has its own seeded stream, so enabling one never changes the
//! draws of another.

use serde::{Deserialize, Serialize};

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
    /// Process-noise std per state dimension (one value broadcasts). Rates only.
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
}

/// Broadcasts a user vector to `n` dimensions (a single value repeats),
/// naming `what` in the error if the length is wrong.
pub fn broadcast(v: &[f64], n: usize, what: &str) -> anyhow::Result<Vec<f64>> {
    for x in v {
        if !(x.is_finite() && *x >= 0.0) {
            anyhow::bail!("{what}: every value must be a finite number ≥ 0, got {x}");
        }
    }
    match v.len() {
        1 => Ok(vec![v[0]; n]),
        l if l == n => Ok(v.to_vec()),
        l => anyhow::bail!("{what}: expected 1 or {n} values, got {l}"),
    }
}

impl NoiseConfig {
    /// Checks ranges; names the offending setting.
    pub fn validate(&self) -> anyhow::Result<()> {
        if !(self.sigma.is_finite() && self.sigma >= 0.0) {
            anyhow::bail!("--noise σ must be a finite number ≥ 0, got {}", self.sigma);
        }
        for (p, name) in [
            (self.sensor_dropout, "--sensor-dropout"),
            (self.actuator_dropout, "--actuator-dropout"),
        ] {
            if !(0.0..=1.0).contains(&p) {
                anyhow::bail!("{name} is a probability in [0, 1], got {p}");
            }
        }
        if let Some(s) = self.actuator_saturation
            && (s.is_nan() || s <= 0.0)
        {
            anyhow::bail!("--actuator-saturation must be positive, got {s}");
        }
        Ok(())
    }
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
