//! PID control from the plant file's `[control.pid]`: one loop, or a cascade
//! of two (the outer loop's output is the inner loop's set point, as a ball
//! and beam is run: ball position → beam angle → motor).
//!
//! ```toml
//! [control.pid]
//! obs = "ball_x"        # the measured observation
//! setpoint = 0.0        # default 0
//! kp = 1.0              # proportional, integral, derivative gains (default 0)
//! ki = 0.0
//! kd = 0.5
//! rate = "ball_vx"      # optional: the derivative from this observation
//! limit = 0.2           # optional: clamp the loop's output to ±limit
//! inner = { obs = "alpha", kp = 20.0, kd = 2.0, rate = "alpha_dot" }
//! ```
//!
//! With e = setpoint − y: u = kp e + ki Σ e dt + kd ė, where ė is −(the
//! `rate` observation) when one is named (derivative on the measurement: no
//! kick when the set point moves) and the backward difference of e over dt
//! otherwise (0 at the first step). The integral is clamped so that
//! |ki Σ e dt| ≤ `limit` (anti-windup) when a limit is set. The integrator and
//! the difference restart with every episode. On a discrete plant the action
//! with the nearest levels is taken; on a continuous one the command is output.

use std::collections::BTreeMap;

use crate::plant::PlantSpec;
use crate::rng::Rng;

/// One loop's settings as written.
#[derive(Debug, Clone, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LoopSettings {
    obs: String,
    #[serde(default)]
    setpoint: f64,
    #[serde(default)]
    kp: f64,
    #[serde(default)]
    ki: f64,
    #[serde(default)]
    kd: f64,
    #[serde(default)]
    rate: Option<String>,
    #[serde(default)]
    limit: Option<f64>,
    #[serde(default)]
    inner: Option<Box<LoopSettings>>,
    /// The actuator the PID drives (needed when the plant has several; the
    /// others are held at 0).
    #[serde(default)]
    actuator: Option<String>,
}

/// Checks `control.pid.actuator` against the plant's actuators (by name),
/// where the plant file is read, so the mistake is named before any run.
pub(crate) fn check_actuator(s: &LoopSettings, actuators: &[&str]) -> Result<(), String> {
    if s.inner.as_ref().is_some_and(|i| i.actuator.is_some()) {
        return Err("`control.pid.inner.actuator`: the actuator is the outer loop's setting (`control.pid.actuator`)".into());
    }
    match &s.actuator {
        Some(a) if !actuators.contains(&a.as_str()) => Err(format!(
            "`control.pid.actuator` names `{a}`, which the plant does not have (actuators: {})",
            actuators.join(", ")
        )),
        None if actuators.len() > 1 => Err(format!(
            "`control.pid`: the plant has {} actuators ({}): set `actuator` to the one the PID drives",
            actuators.len(),
            actuators.join(", ")
        )),
        _ => Ok(()),
    }
}

/// One resolved loop and its state.
#[derive(Debug, Clone)]
struct Loop {
    obs: usize,
    setpoint: f64,
    kp: f64,
    ki: f64,
    kd: f64,
    rate: Option<usize>,
    limit: Option<f64>,
    integral: f64,
    last_error: Option<f64>,
}

impl Loop {
    fn output(&mut self, y: &[f64], setpoint: f64, dt: f64) -> f64 {
        let e = setpoint - y[self.obs];
        let de = match self.rate {
            Some(r) => -y[r],
            None => self.last_error.map_or(0.0, |l| (e - l) / dt),
        };
        self.last_error = Some(e);
        self.integral += e * dt;
        if let Some(l) = self.limit
            && self.ki != 0.0
        {
            let max = l / self.ki.abs();
            self.integral = self.integral.clamp(-max, max);
        }
        let u = self.kp * e + self.ki * self.integral + self.kd * de;
        match self.limit {
            Some(l) => u.clamp(-l, l),
            None => u,
        }
    }
}

/// A PID controller (one loop or a cascade) for one plant.
#[derive(Debug, Clone)]
pub struct Pid {
    outer: Loop,
    inner: Option<Loop>,
    dt: f64,
    obs_dim: usize,
    emit: super::Emit,
    /// Index of the driven actuator; `u` holds every actuator's level.
    actuator: usize,
    u: Vec<f64>,
}

impl Pid {
    /// Reads `[control.pid]` of `spec`.
    pub fn from_plant(spec: &PlantSpec) -> anyhow::Result<Pid> {
        let m = spec.model();
        let src = &spec.source;
        let set: LoopSettings = super::settings(
            spec,
            "pid",
            "PID needs the observation it regulates and its gains",
        )?;
        if m.actuators.is_empty() {
            anyhow::bail!(
                "plant `{}` has no actuators: PID has nothing to drive",
                m.name
            );
        }
        let names: Vec<&str> = m.actuators.iter().map(|a| a.name.as_str()).collect();
        check_actuator(&set, &names).map_err(|e| anyhow::anyhow!("{src}: {e}"))?;
        let actuator = set
            .actuator
            .as_ref()
            .and_then(|a| names.iter().position(|n| n == a))
            .unwrap_or(0);
        let obs = |name: &str, field: &str| {
            m.observations
                .iter()
                .position(|o| o.name == name)
                .ok_or_else(|| {
                    anyhow::anyhow!(
                        "{src}: `control.pid.{field}` names observation `{name}`, which the plant does not have (observations: {})",
                        spec.obs_names().join(", ")
                    )
                })
        };
        let resolve = |s: &LoopSettings, at: &str| -> anyhow::Result<Loop> {
            for (k, v) in [
                ("setpoint", s.setpoint),
                ("kp", s.kp),
                ("ki", s.ki),
                ("kd", s.kd),
            ] {
                if !v.is_finite() {
                    anyhow::bail!("{src}: `control.pid.{at}{k}` must be finite, got {v}");
                }
            }
            if let Some(l) = s.limit
                && !(l.is_finite() && l > 0.0)
            {
                anyhow::bail!("{src}: `control.pid.{at}limit` must be a positive number, got {l}");
            }
            Ok(Loop {
                obs: obs(&s.obs, &format!("{at}obs"))?,
                setpoint: s.setpoint,
                kp: s.kp,
                ki: s.ki,
                kd: s.kd,
                rate: s
                    .rate
                    .as_deref()
                    .map(|r| obs(r, &format!("{at}rate")))
                    .transpose()?,
                limit: s.limit,
                integral: 0.0,
                last_error: None,
            })
        };
        let inner = match &set.inner {
            Some(i) if i.inner.is_some() => {
                anyhow::bail!(
                    "{src}: `control.pid.inner` cannot have its own `inner` (two loops at most)"
                )
            }
            Some(i) => Some(resolve(i, "inner.")?),
            None => None,
        };
        Ok(Pid {
            outer: resolve(&set, "")?,
            inner,
            dt: spec.dt(),
            obs_dim: m.observations.len(),
            emit: super::Emit::new(spec, vec![1.0; m.actuators.len()]),
            actuator,
            u: vec![0.0; m.actuators.len()],
        })
    }

    /// The command for observation `y`.
    pub fn command(&mut self, y: &[f64]) -> f64 {
        let sp = self.outer.setpoint;
        let u = self.outer.output(y, sp, self.dt);
        match &mut self.inner {
            // The outer loop sets the inner loop's target.
            Some(inner) => inner.output(y, u, self.dt),
            None => u,
        }
    }
}

impl crate::policy::Inference for Pid {
    fn kind(&self) -> &'static str {
        "pid"
    }
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    fn num_actions(&self) -> usize {
        self.emit.width()
    }
    fn continuous(&self) -> bool {
        self.emit.continuous()
    }
    fn metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::from([("controller".into(), "pid".into())])
    }
    fn keeps_episode_state(&self) -> bool {
        true
    }
    fn reset_state(&mut self) {
        for l in std::iter::once(&mut self.outer).chain(self.inner.as_mut()) {
            l.integral = 0.0;
            l.last_error = None;
        }
    }
    fn logits(&mut self, obs: &[f64], _noise: Option<&mut Rng>, logits: &mut [f64]) {
        let u = self.command(obs);
        self.u[self.actuator] = u;
        self.emit.write(&self.u, logits);
    }
}
