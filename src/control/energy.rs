//! Energy-based controllers: a pendulum swing-up with an LQR catch
//! (Åström & Furuta, 2000) and energy pumping for the mountain car.
//!
//! `[control.energy]` fields:
//!
//! - `mode = "swing-up"` (pendulums): with θ from upright, the energy per
//!   unit pivot inertia is Ẽ = ½ θ̇² + a (cos θ − 1), zero at the upright
//!   rest, and dẼ/dt = b u θ̇ (a = m g l_c / I, b = 1 / I, read from the
//!   plant through its closed-form pendulum model). The swing-up command is
//!   u = sat(k (0 − Ẽ) θ̇) at the actuator bound (k = `gain`, default 10),
//!   which pumps energy in until Ẽ = 0, the homoclinic orbit through the top;
//!   within `catch` radians of upright (default 0.5) the plant's LQR
//!   (`[control.lqr]`) takes over and holds it.
//! - `mode = "pump"` (mountain cars, acrobot): u = `push` · sign(ẋ) on the observation
//!   named `velocity` (default `x_dot`): full throttle along the motion adds
//!   energy every step until the car clears the hill. At rest it pushes
//!   towards `push`'s sign.
//!
//! On a continuous plant the command is output as is (the env clips it); on
//! a discrete one the action with the nearest levels is taken.

use std::collections::BTreeMap;

use super::StateEstimate;
use super::lqr::Lqr;
use crate::plant::{Backend, PlantSpec, wrap_angle};
use crate::rng::Rng;

/// The `[control.energy]` settings as written.
#[derive(Debug, Clone, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Settings {
    mode: String,
    #[serde(default)]
    gain: Option<f64>,
    #[serde(default)]
    catch: Option<f64>,
    #[serde(default)]
    velocity: Option<String>,
    #[serde(default)]
    push: Option<f64>,
}

#[derive(Debug, Clone)]
enum Mode {
    SwingUp {
        /// m g l_c / I.
        a: f64,
        /// Gain on the energy error.
        k: f64,
        /// Largest |u| the actuator delivers.
        u_max: f64,
        /// cos of the catch angle.
        cos_catch: f64,
        lqr: Box<Lqr>,
    },
    Pump {
        velocity: usize,
        push: f64,
    },
}

/// An energy-based controller for one plant.
#[derive(Debug, Clone)]
pub struct Energy {
    mode: Mode,
    estimate: StateEstimate,
    x: Vec<f64>,
    fallback: Vec<f64>,
    u: Vec<f64>,
    obs_dim: usize,
    emit: super::Emit,
    /// Steps the LQR held the plant (for inspection).
    pub caught_steps: u64,
}

fn positive(v: Option<f64>, default: f64, field: &str, src: &str) -> anyhow::Result<f64> {
    let v = v.unwrap_or(default);
    if !(v.is_finite() && v > 0.0) {
        anyhow::bail!("{src}: `control.energy.{field}` must be a positive number, got {v}");
    }
    Ok(v)
}

impl Energy {
    /// Reads `[control.energy]` of `spec`; the swing-up's LQR catch is linearised on `backend`.
    pub fn from_plant(spec: &PlantSpec, backend: Backend) -> anyhow::Result<Energy> {
        let m = spec.model();
        let src = &spec.source;
        let set: Settings = super::settings(
            spec,
            "energy",
            "the energy controller needs its mode (`swing-up` for a pendulum, `pump` for a mountain car)",
        )?;
        super::one_actuator(spec, "the energy controller")?;
        // The largest |level| the plant accepts: the box, or the discrete levels.
        let u_max = match spec.action_box() {
            Some(b) => b.low[0].abs().min(b.high[0].abs()),
            None => m
                .actions
                .iter()
                .map(|a| a.levels[0].abs())
                .fold(0.0, f64::max),
        };
        let mode = match set.mode.as_str() {
            "swing-up" => {
                let p = crate::plant::reference::Pendulum::from_spec(spec).map_err(|e| {
                    anyhow::anyhow!("the swing-up reads the plant as a pendulum: {e:#}")
                })?;
                let catch = positive(set.catch, 0.5, "catch", src)?;
                Mode::SwingUp {
                    a: p.gravity_coeff,
                    k: positive(set.gain, 10.0, "gain", src)?,
                    u_max,
                    cos_catch: catch.min(std::f64::consts::PI).cos(),
                    lqr: Box::new(Lqr::from_plant(spec, backend)?),
                }
            }
            "pump" => {
                let name = set.velocity.unwrap_or_else(|| "x_dot".into());
                let velocity = m
                    .observations
                    .iter()
                    .position(|o| o.name == name)
                    .ok_or_else(|| {
                        anyhow::anyhow!(
                            "{src}: `control.energy.velocity` names observation `{name}`, which the plant does not have (observations: {})",
                            spec.obs_names().join(", ")
                        )
                    })?;
                let push = set.push.unwrap_or(u_max);
                if !push.is_finite() || push == 0.0 {
                    anyhow::bail!(
                        "{src}: `control.energy.push` must be a non-zero number, got {push}"
                    );
                }
                Mode::Pump { velocity, push }
            }
            other => anyhow::bail!(
                "{src}: `control.energy.mode` is `{other}`; expected `swing-up` or `pump`"
            ),
        };
        let n = m.states.len();
        Ok(Energy {
            mode,
            estimate: StateEstimate::new(m),
            x: vec![0.0; n],
            fallback: vec![0.0; n],
            u: vec![0.0; 1],
            obs_dim: m.observations.len(),
            emit: super::Emit::new(spec, vec![1.0]),
            caught_steps: 0,
        })
    }

    /// The command for observation `obs`.
    pub fn command(&mut self, obs: &[f64]) -> f64 {
        match &mut self.mode {
            Mode::Pump { velocity, push } => {
                let v = obs[*velocity];
                if v < 0.0 { -*push } else { *push }
            }
            Mode::SwingUp {
                a,
                k,
                u_max,
                cos_catch,
                lqr,
            } => {
                self.estimate.estimate(obs, &self.fallback, &mut self.x);
                let (th, thdot) = (wrap_angle(self.x[0]), self.x[1]);
                if th.cos() > *cos_catch {
                    self.caught_steps += 1;
                    lqr.command(&self.x, &mut self.u);
                    return self.u[0];
                }
                let e = 0.5 * thdot * thdot + *a * (th.cos() - 1.0);
                // At rest at the bottom θ̇ = 0 pumps nothing: start with a push.
                let drive = if thdot.abs() < 1e-9 { 1.0 } else { thdot };
                (*k * (0.0 - e) * drive).clamp(-*u_max, *u_max)
            }
        }
    }
}

impl crate::policy::Inference for Energy {
    fn kind(&self) -> &'static str {
        "energy"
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
        let mode = match self.mode {
            Mode::SwingUp { .. } => "swing-up",
            Mode::Pump { .. } => "pump",
        };
        BTreeMap::from([
            ("controller".into(), "energy".into()),
            ("mode".into(), mode.into()),
        ])
    }
    fn logits(&mut self, obs: &[f64], _noise: Option<&mut Rng>, logits: &mut [f64]) {
        let u = self.command(obs);
        self.emit.write(&[u], logits);
    }
}
