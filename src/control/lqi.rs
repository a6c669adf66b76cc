//! LQI: LQR with integral action on chosen outputs, so a constant offset (a
//! sensor bias, a load, a model error) leaves no steady-state error there.
//!
//! The plant's linearisation at its `[control.lqr]` equilibrium
//! ([`super::linear`]) is augmented with one integrator per chosen output
//! yᵢ (an observation): z_{t+1} = z_t + dt (rᵢ − yᵢ), so
//!
//! ```text
//! [x; z]' = [A 0; −dt·Cᵢ I] [x; z] + [B; 0] u,   K = [K_x K_z] from the DARE with diag(q, qi), R
//! u = u* − K_x (x̂ − x*) − K_z z
//! ```
//!
//! With a θ sensor bias b on CartPole, LQR holds the cart at ≈ −6.2·b (the
//! bias reads as a lean to correct); LQI on `x` drives the cart back to its
//! set point, the integrator absorbing the bias.
//!
//! `[control.lqi]` fields: `outputs` (observation names), `qi` (integrator
//! weights, default 1 each), `setpoint` (per output, default the reading at
//! the equilibrium), `limit` (anti-windup bound on each |zᵢ|, default none).
//! The equilibrium, levels, `q`, `r` and `state_map` are `[control.lqr]`'s.

use std::collections::BTreeMap;

use nalgebra::DMatrix;

use super::StateEstimate;
use crate::plant::{Backend, PlantSpec, wrap_angle};
use crate::rng::Rng;

/// The `[control.lqi]` settings as written.
#[derive(Debug, Clone, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Settings {
    outputs: Vec<String>,
    #[serde(default)]
    qi: Option<Vec<f64>>,
    #[serde(default)]
    setpoint: Option<Vec<f64>>,
    #[serde(default)]
    limit: Option<f64>,
}

/// An LQI controller for one plant.
#[derive(Debug, Clone)]
pub struct Lqi {
    /// The gain on the state (actuators × states).
    pub k_x: DMatrix<f64>,
    /// The gain on the integrators (actuators × outputs).
    pub k_z: DMatrix<f64>,
    x_eq: Vec<f64>,
    u_eq: Vec<f64>,
    wrap: Vec<bool>,
    outputs: Vec<usize>,
    setpoint: Vec<f64>,
    limit: Option<f64>,
    dt: f64,
    z: Vec<f64>,
    emit: super::Emit,
    estimate: StateEstimate,
    x: Vec<f64>,
    u: Vec<f64>,
    obs_dim: usize,
}

impl Lqi {
    /// The LQI of `spec` on `backend` (its `[control.lqr]` and `[control.lqi]`).
    pub fn from_plant(spec: &PlantSpec, backend: Backend) -> anyhow::Result<Lqi> {
        let m = spec.model();
        let src = &spec.source;
        let set: Settings = super::settings(
            spec,
            "lqi",
            "LQI needs the outputs to integrate (`outputs = [\"x\"]`) beside [control.lqr]",
        )?;
        let design = super::lqr::design(spec)?;
        let (n, na, ni) = (m.states.len(), m.actuators.len(), set.outputs.len());
        if ni == 0 {
            anyhow::bail!("{src}: `control.lqi.outputs` names no output to integrate");
        }
        let outputs = set
            .outputs
            .iter()
            .map(|name| {
                m.observations.iter().position(|o| &o.name == name).ok_or_else(|| {
                    anyhow::anyhow!(
                        "{src}: `control.lqi.outputs` names `{name}`, which the plant does not observe (observations: {})",
                        spec.obs_names().join(", ")
                    )
                })
            })
            .collect::<anyhow::Result<Vec<usize>>>()?;
        let list = |v: Option<Vec<f64>>,
                    default: Vec<f64>,
                    field: &str|
         -> anyhow::Result<Vec<f64>> {
            let v = v.unwrap_or(default);
            if v.len() != ni || v.iter().any(|x| !x.is_finite()) {
                anyhow::bail!(
                    "{src}: `control.lqi.{field}` needs {ni} finite values (one per output), got {v:?}"
                );
            }
            Ok(v)
        };
        let qi = list(set.qi, vec![1.0; ni], "qi")?;
        if qi.iter().any(|w| *w < 0.0) {
            anyhow::bail!("{src}: `control.lqi.qi` must be ≥ 0");
        }
        let at_eq: Vec<f64> = outputs
            .iter()
            .map(|&i| {
                let o = &m.observations[i];
                o.func.apply(design.x_eq[o.state])
            })
            .collect();
        let setpoint = list(set.setpoint, at_eq, "setpoint")?;
        if let Some(l) = set.limit
            && !(l.is_finite() && l > 0.0)
        {
            anyhow::bail!("{src}: `control.lqi.limit` must be a positive number, got {l}");
        }
        let lin = super::linear::linearize(spec, backend, &design.x_eq, &design.u_eq)?;
        let dt = spec.dt();
        let mut a = DMatrix::zeros(n + ni, n + ni);
        a.view_mut((0, 0), (n, n)).copy_from(&lin.a);
        for (r, &o) in outputs.iter().enumerate() {
            for j in 0..n {
                a[(n + r, j)] = -dt * lin.c[(o, j)];
            }
            a[(n + r, n + r)] = 1.0;
        }
        let mut b = DMatrix::zeros(n + ni, na);
        b.view_mut((0, 0), (n, na)).copy_from(&lin.b);
        let q: Vec<f64> = design.q.iter().chain(&qi).copied().collect();
        let k = super::lqr::dare_gain(&a, &b, &q, &design.r).ok_or_else(|| {
            anyhow::anyhow!(
                "plant `{}`: the LQI Riccati iteration did not converge (can the actuators hold the integrated outputs at their set points?)",
                m.name
            )
        })?;
        Ok(Lqi {
            k_x: k.columns(0, n).into_owned(),
            k_z: k.columns(n, ni).into_owned(),
            wrap: m.states.iter().map(|s| s.wrap).collect(),
            outputs,
            setpoint,
            limit: set.limit,
            dt,
            z: vec![0.0; ni],
            emit: super::Emit::new(spec, design.r.clone()),
            estimate: design.state_estimate(spec)?,
            x: vec![0.0; n],
            u: vec![0.0; na],
            obs_dim: m.observations.len(),
            x_eq: design.x_eq,
            u_eq: design.u_eq,
        })
    }
}

impl crate::policy::Inference for Lqi {
    fn kind(&self) -> &'static str {
        "lqi"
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
        BTreeMap::from([
            ("controller".into(), "lqi".into()),
            ("k_x".into(), format!("{:?}", self.k_x.as_slice())),
            ("k_z".into(), format!("{:?}", self.k_z.as_slice())),
        ])
    }
    fn keeps_episode_state(&self) -> bool {
        true
    }
    fn reset_state(&mut self) {
        self.z.fill(0.0);
    }
    fn logits(&mut self, obs: &[f64], _noise: Option<&mut Rng>, logits: &mut [f64]) {
        self.estimate.estimate(obs, &self.x_eq, &mut self.x);
        for (r, &o) in self.outputs.iter().enumerate() {
            let z = self.z[r] + self.dt * (self.setpoint[r] - obs[o]);
            self.z[r] = self.limit.map_or(z, |l| z.clamp(-l, l));
        }
        for (i, ui) in self.u.iter_mut().enumerate() {
            let mut s = self.u_eq[i];
            for (j, xj) in self.x.iter().enumerate() {
                let d = xj - self.x_eq[j];
                let d = if self.wrap[j] { wrap_angle(d) } else { d };
                s -= self.k_x[(i, j)] * d;
            }
            for (r, z) in self.z.iter().enumerate() {
                s -= self.k_z[(i, r)] * z;
            }
            *ui = s;
        }
        self.emit.write(&self.u, logits);
    }
}
