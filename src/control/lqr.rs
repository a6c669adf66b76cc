//! LQR computed from the plant itself.
//!
//! 1. **Linearise** the discrete-time map x_{t+1} = f(x_t, u_t) of the chosen
//!    backend at the equilibrium (x*, u*) of the plant file's `[control.lqr]`
//!    by central differences: A = ∂f/∂x, B = ∂f/∂u, one control step (dt,
//!    substeps and all) per evaluation, from a fresh reset each time. The step
//!    is ε = 1e-6 on the closed-form references (f64) and 1e-3 on rapier (f32).
//! 2. **Solve** the discrete algebraic Riccati equation
//!    P = Q + AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA by fixed-point iteration (to a
//!    relative change below 1e-12), and K = (R + BᵀPB)⁻¹ BᵀPA.
//! 3. **Act**: u = u* − K (x̂ − x*) on the state estimated from the
//!    observation ([`super::StateEstimate`]); on a continuous plant that
//!    command itself (the env clips it to the box), on a discrete one the
//!    action whose levels are nearest to u in the R-weighted norm (bang-bang
//!    on CartPole's ±10 N).
//!
//! `[control.lqr]` fields: `equilibrium` (one value per state, default 0),
//! `levels` (actuator levels at the equilibrium, before the file's bias;
//! default 0), `q` and `r` (diagonals; default the quadratic reward's, else
//! 1), and `state_map` (unobserved states as linear maps of observed ones:
//! double-cartpole's relative angle θ₂ = φ₂ − φ₁).

use std::collections::BTreeMap;

use nalgebra::DMatrix;

use super::StateEstimate;
use crate::plant::model::RewardSpec;
use crate::plant::{Backend, PlantSpec, wrap_angle};
use crate::rng::Rng;

/// An LQR controller for one plant.
#[derive(Debug, Clone)]
pub struct Lqr {
    /// The gain K (actuators × states).
    pub k: DMatrix<f64>,
    /// The equilibrium state x*.
    pub x_eq: Vec<f64>,
    /// The equilibrium levels u*.
    pub u_eq: Vec<f64>,
    /// Linearised A and B, kept for inspection.
    pub a: DMatrix<f64>,
    /// See `a`.
    pub b: DMatrix<f64>,
    wrap: Vec<bool>,
    emit: super::Emit,
    estimate: StateEstimate,
    x: Vec<f64>,
    u: Vec<f64>,
    obs_dim: usize,
}

/// The `[control.lqr]` settings as written.
#[derive(Debug, Clone, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Settings {
    #[serde(default)]
    equilibrium: Option<Vec<f64>>,
    #[serde(default)]
    levels: Option<Vec<f64>>,
    #[serde(default)]
    q: Option<Vec<f64>>,
    #[serde(default)]
    r: Option<Vec<f64>>,
    /// Unobserved states as linear maps of observed ones (see [`StateEstimate::with_map`]).
    #[serde(default)]
    state_map: std::collections::BTreeMap<String, std::collections::BTreeMap<String, f64>>,
}

fn vector(
    v: Option<Vec<f64>>,
    n: usize,
    default: Vec<f64>,
    field: &str,
    src: &str,
) -> anyhow::Result<Vec<f64>> {
    let v = v.unwrap_or(default);
    if v.len() != n {
        anyhow::bail!(
            "{src}: `control.lqr.{field}` needs {n} values, got {}",
            v.len()
        );
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        anyhow::bail!("{src}: `control.lqr.{field}` has {x}; every value must be finite");
    }
    Ok(v)
}

/// The resolved `[control.lqr]` of a plant: operating point and weights.
pub(crate) struct Design {
    pub x_eq: Vec<f64>,
    pub u_eq: Vec<f64>,
    pub q: Vec<f64>,
    pub r: Vec<f64>,
    settings: Settings,
}

impl Design {
    /// The state estimate `[control.lqr]`'s `state_map` describes.
    pub(crate) fn state_estimate(&self, spec: &PlantSpec) -> anyhow::Result<StateEstimate> {
        StateEstimate::with_map(
            spec.model(),
            &self.settings.state_map,
            &format!("{}: `control.lqr.state_map`", spec.source),
        )
    }
}

/// Reads and checks `[control.lqr]` (defaults: x* = 0, u* = 0, Q and R from
/// the quadratic reward, else 1).
pub(crate) fn design(spec: &PlantSpec) -> anyhow::Result<Design> {
    let m = spec.model();
    let src = &spec.source;
    // Without the table there is no equilibrium to hold: x = 0 is a
    // meaningless set point on most plants (a car on a slope, a hanging chain).
    let mut set: Settings = super::settings(
        spec,
        "lqr",
        "LQR needs the equilibrium to hold (`equilibrium`, and optionally `levels`, `q`, `r`)",
    )?;
    let (n, na) = (m.states.len(), m.actuators.len());
    if na == 0 {
        anyhow::bail!(
            "plant `{}` has no actuators: LQR has nothing to command",
            m.name
        );
    }
    let (q0, r0) = match &m.reward {
        RewardSpec::Quadratic { q, r, .. } => (q.clone(), r.clone()),
        _ => (vec![1.0; n], vec![1.0; na]),
    };
    let x_eq = vector(set.equilibrium.take(), n, vec![0.0; n], "equilibrium", src)?;
    let u_eq = vector(set.levels.take(), na, vec![0.0; na], "levels", src)?;
    let q = vector(set.q.take(), n, q0, "q", src)?;
    let r = vector(set.r.take(), na, r0, "r", src)?;
    if q.iter().any(|x| *x < 0.0) || r.iter().any(|x| *x <= 0.0) {
        anyhow::bail!("{src}: `control.lqr`: q must be ≥ 0 and r > 0 (R must be invertible)");
    }
    Ok(Design {
        x_eq,
        u_eq,
        q,
        r,
        settings: set,
    })
}

impl Lqr {
    /// Linearises `spec` on `backend` at its `[control.lqr]` equilibrium
    /// ([`super::linear::linearize`]) and solves for K.
    pub fn from_plant(spec: &PlantSpec, backend: Backend) -> anyhow::Result<Lqr> {
        let m = spec.model();
        let src = &spec.source;
        let Design {
            x_eq,
            u_eq,
            q,
            r,
            settings: set,
        } = design(spec)?;
        let (n, na) = (m.states.len(), m.actuators.len());
        let wrap: Vec<bool> = m.states.iter().map(|s| s.wrap).collect();
        let lin = super::linear::linearize(spec, backend, &x_eq, &u_eq)?;
        let (a, b) = (lin.a, lin.b);
        let k = dare_gain(&a, &b, &q, &r)
            .ok_or_else(|| anyhow::anyhow!("plant `{}`: the Riccati iteration did not converge (is the linearised plant stabilisable from its actuators?)", m.name))?;
        Ok(Lqr {
            k,
            x: vec![0.0; n],
            u: vec![0.0; na],
            obs_dim: m.observations.len(),
            estimate: StateEstimate::with_map(
                m,
                &set.state_map,
                &format!("{src}: `control.lqr.state_map`"),
            )?,
            emit: super::Emit::new(spec, r),
            x_eq,
            u_eq,
            a,
            b,
            wrap,
        })
    }

    /// The command u = u* − K (x − x*) for state `x`, into `u`.
    pub fn command(&self, x: &[f64], u: &mut [f64]) {
        for (i, ui) in u.iter_mut().enumerate() {
            let mut s = self.u_eq[i];
            for (j, xj) in x.iter().enumerate() {
                let d = xj - self.x_eq[j];
                let d = if self.wrap[j] { wrap_angle(d) } else { d };
                s -= self.k[(i, j)] * d;
            }
            *ui = s;
        }
    }

    /// The discrete action nearest to command `u` (R-weighted).
    pub fn nearest_action(&self, u: &[f64]) -> usize {
        self.emit.nearest(u)
    }
}

/// K of the discrete-time LQR problem (A, B, diag Q, diag R), or `None` if
/// the Riccati iteration diverges or does not settle.
pub fn dare_gain(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &[f64], r: &[f64]) -> Option<DMatrix<f64>> {
    let qm = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(q));
    let rm = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(r));
    let mut p = qm.clone();
    for _ in 0..100_000 {
        let s = &rm + b.transpose() * &p * b;
        let s_inv = s.try_inverse()?;
        let k = &s_inv * b.transpose() * &p * a;
        let next = &qm + a.transpose() * &p * a - a.transpose() * &p * b * &k;
        let change = (&next - &p).norm() / next.norm().max(1e-300);
        if !change.is_finite() {
            return None;
        }
        p = next;
        if change < 1e-12 {
            let s = &rm + b.transpose() * &p * b;
            return Some(s.try_inverse()? * b.transpose() * &p * a);
        }
    }
    None
}

impl crate::policy::Inference for Lqr {
    fn kind(&self) -> &'static str {
        "lqr"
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
        let mut m = BTreeMap::new();
        m.insert("controller".into(), "lqr".into());
        m.insert("k".into(), format!("{:?}", self.k.as_slice()));
        m
    }
    fn logits(&mut self, obs: &[f64], _noise: Option<&mut Rng>, logits: &mut [f64]) {
        // Taken out and put back so `command` can borrow self: no allocation.
        let (mut x, mut u) = (std::mem::take(&mut self.x), std::mem::take(&mut self.u));
        self.estimate.estimate(obs, &self.x_eq, &mut x);
        self.command(&x, &mut u);
        self.emit.write(&u, logits);
        (self.x, self.u) = (x, u);
    }
}
