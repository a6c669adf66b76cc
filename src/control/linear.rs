//! The plant as a model: its noise-free one-step map, linearised.
//!
//! ```text
//! x_{t+1} = f(x_t, u_t)      (one control step of the chosen backend: dt, substeps and all)
//! y_t     = h(x_t)           (the [[observation]] functions, noise-free)
//!
//! A = ∂f/∂x, B = ∂f/∂u at (x*, u*)   central differences, from a fresh reset each time
//! C = ∂h/∂x (exact: 1, −sin, cos),  D = 0
//! ```
//!
//! The step is ε = 1e-6 on the closed-form references (f64) and 1e-3 on
//! rapier (f32 forces), as the LQR has always used; wrapped angles are
//! differenced on the circle. u is the actuator levels before the plant
//! file's bias (what `[control.lqr] levels` and the actions' `levels` give).
//! [`Linearization`] adds controllability and observability ranks, the
//! open-loop eigenvalues and an LQR design (gain and closed-loop eigenvalues)
//! for the analysis a control engineer starts from.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::plant::model::ObsFn;
use crate::plant::{Backend, PlantSpec, build_backend, wrap_angle};

/// A plant linearised at an operating point.
#[derive(Debug, Clone)]
pub struct Linearization {
    /// Plant name.
    pub plant: String,
    /// The backend whose one-step map was differenced.
    pub backend: Backend,
    /// The control period (s): A and B are discrete-time at it.
    pub dt: f64,
    /// State names, in order.
    pub states: Vec<String>,
    /// Actuator names (the inputs), in order.
    pub inputs: Vec<String>,
    /// Observation names (the outputs), in order.
    pub outputs: Vec<String>,
    /// The operating point x*.
    pub x: Vec<f64>,
    /// The operating levels u* (before bias).
    pub u: Vec<f64>,
    /// Finite-difference step.
    pub eps: f64,
    /// ∂f/∂x (states × states).
    pub a: DMatrix<f64>,
    /// ∂f/∂u (states × inputs).
    pub b: DMatrix<f64>,
    /// ∂h/∂x (outputs × states).
    pub c: DMatrix<f64>,
    /// ∂h/∂u (outputs × inputs): zero, no observation reads an input.
    pub d: DMatrix<f64>,
    /// Continuous-time (A_c, B_c) = (∂F/∂x, ∂F/∂u) of ẋ = F(x, u), where the
    /// backend integrates a known ODE (the reference CartPole); `None` elsewhere.
    pub continuous: Option<(DMatrix<f64>, DMatrix<f64>)>,
}

/// x*, u*, diag Q, diag R.
type Declared = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// The operating point and LQR weights `[control.lqr]` declares (see
/// [`super::lqr`]); `None` when the plant has no such table.
fn declared_design(spec: &PlantSpec) -> anyhow::Result<Option<Declared>> {
    let has = spec
        .model()
        .control
        .as_ref()
        .is_some_and(|c| c.contains_key("lqr"));
    if !has {
        return Ok(None);
    }
    let d = super::lqr::design(spec)?;
    Ok(Some((d.x_eq, d.u_eq, d.q, d.r)))
}

/// The analysis `cpsbench linearize` and `cpsbench.model` give: the
/// linearisation at `x`/`u` (default: `[control.lqr]`'s equilibrium and
/// levels, else zeros) and, when weights are given or declared, the LQR
/// design with `q`/`r` (default `[control.lqr]`'s). Bad values are named.
pub fn analyse(
    spec: &PlantSpec,
    backend: Backend,
    x: Option<Vec<f64>>,
    u: Option<Vec<f64>>,
    q: Option<Vec<f64>>,
    r: Option<Vec<f64>>,
) -> anyhow::Result<(Linearization, Option<LqrDesign>)> {
    let declared = declared_design(spec)?;
    let m = spec.model();
    let (n, na) = (m.states.len(), m.actuators.len());
    let (x0, u0, q0, r0) = match declared {
        Some((x, u, q, r)) => (x, u, Some(q), Some(r)),
        None => (vec![0.0; n], vec![0.0; na], None, None),
    };
    let lin = linearize(spec, backend, &x.unwrap_or(x0), &u.unwrap_or(u0))?;
    let check = |what: &str, v: &[f64], len: usize, positive: bool| -> anyhow::Result<()> {
        if v.len() != len {
            anyhow::bail!(
                "{what}: needs {len} values (one per {}), got {}",
                if positive { "actuator" } else { "state" },
                v.len()
            );
        }
        if let Some(w) = v
            .iter()
            .find(|w| !w.is_finite() || **w < 0.0 || (positive && **w == 0.0))
        {
            anyhow::bail!(
                "{what}: {w} is not a weight (finite, {})",
                if positive {
                    "> 0: R must be invertible"
                } else {
                    "≥ 0"
                }
            );
        }
        Ok(())
    };
    let (q, r) = (q.or(q0), r.or(r0));
    let design = match (q, r) {
        (Some(q), Some(r)) => {
            check("q", &q, n, false)?;
            check("r", &r, na, true)?;
            Some(lin.lqr(&q, &r).ok_or_else(|| {
                anyhow::anyhow!(
                    "plant `{}`: the Riccati iteration did not converge (is it stabilisable from its actuators at this point?)",
                    m.name
                )
            })?)
        }
        (None, None) => None,
        _ => anyhow::bail!(
            "an LQR design needs both q and r (the plant has no [control.lqr] to default them)"
        ),
    };
    Ok((lin, design))
}

/// Linearises `spec` on `backend` at state `x` and levels `u`.
pub fn linearize(
    spec: &PlantSpec,
    backend: Backend,
    x: &[f64],
    u: &[f64],
) -> anyhow::Result<Linearization> {
    let m = spec.model();
    let (n, na) = (m.states.len(), m.actuators.len());
    if x.len() != n {
        anyhow::bail!(
            "plant `{}` has {n} states ({}); the operating point gives {}",
            m.name,
            spec.state_names().join(", "),
            x.len()
        );
    }
    if u.len() != na {
        anyhow::bail!(
            "plant `{}` has {na} actuators; the operating levels give {}",
            m.name,
            u.len()
        );
    }
    if let Some(v) = x.iter().chain(u).find(|v| !v.is_finite()) {
        anyhow::bail!("the operating point has {v}; every value must be finite");
    }
    let wrap: Vec<bool> = m.states.iter().map(|s| s.wrap).collect();
    let bias: Vec<f64> = m.actuators.iter().map(|a| a.bias).collect();
    let (mut dynamics, _) = build_backend(spec, backend)?;
    let eps = match backend {
        Backend::Reference => 1e-6,
        Backend::Rapier => 1e-3,
    };
    let mut f = |x: &[f64], u: &[f64]| -> Vec<f64> {
        dynamics.reset(x);
        let levels: Vec<f64> = u.iter().zip(&bias).map(|(u, b)| u + b).collect();
        dynamics.step(&levels);
        let mut out = vec![0.0; n];
        dynamics.state(&mut out);
        out
    };
    let diff = |p: &[f64], q: &[f64], j: usize| {
        let d = p[j] - q[j];
        if wrap[j] { wrap_angle(d) } else { d }
    };
    let (a, b) = jacobians(&mut f, x, u, eps, &diff);
    if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        anyhow::bail!(
            "plant `{}`: the linearisation at the operating point is not finite",
            m.name
        );
    }
    // The continuous-time model, where the backend knows its ODE.
    let levels = |u: &[f64]| -> Vec<f64> { u.iter().zip(&bias).map(|(u, b)| u + b).collect() };
    let continuous = match dynamics.derivative(x, &levels(u)) {
        None => None,
        Some(_) => {
            let mut d =
                |x: &[f64], u: &[f64]| dynamics.derivative(x, &levels(u)).unwrap_or_default();
            let plain = |p: &[f64], q: &[f64], j: usize| p[j] - q[j];
            Some(jacobians(&mut d, x, u, eps, &plain))
        }
    };
    let mut c = DMatrix::zeros(m.observations.len(), n);
    for (k, o) in m.observations.iter().enumerate() {
        let s = x[o.state];
        c[(k, o.state)] = match o.func {
            ObsFn::Identity => 1.0,
            ObsFn::Cos => -s.sin(),
            ObsFn::Sin => s.cos(),
        };
    }
    Ok(Linearization {
        plant: m.name.clone(),
        backend,
        dt: spec.dt(),
        states: spec.state_names(),
        inputs: m.actuators.iter().map(|a| a.name.clone()).collect(),
        outputs: m.observations.iter().map(|o| o.name.clone()).collect(),
        x: x.to_vec(),
        u: u.to_vec(),
        eps,
        d: DMatrix::zeros(m.observations.len(), na),
        continuous,
        a,
        b,
        c,
    })
}

/// A map (x, u) ↦ x' or ẋ.
type OneStep<'a> = dyn FnMut(&[f64], &[f64]) -> Vec<f64> + 'a;
/// Component j of the difference of two outputs.
type Diff<'a> = dyn Fn(&[f64], &[f64], usize) -> f64 + 'a;

/// (∂f/∂x, ∂f/∂u) of `f` at (`x`, `u`) by central differences: step `eps`
/// in each state, and a step in each level big enough to be seen through f32
/// forces (ε·max(10, |uᵢ|)); `diff` subtracts two outputs' component j (on
/// the circle for wrapped angles).
fn jacobians(
    f: &mut OneStep<'_>,
    x: &[f64],
    u: &[f64],
    eps: f64,
    diff: &Diff<'_>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, na) = (x.len(), u.len());
    let mut a = DMatrix::zeros(n, n);
    for i in 0..n {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[i] += eps;
        xm[i] -= eps;
        let (fp, fm) = (f(&xp, u), f(&xm, u));
        for j in 0..n {
            a[(j, i)] = diff(&fp, &fm, j) / (2.0 * eps);
        }
    }
    let mut b = DMatrix::zeros(n, na);
    for i in 0..na {
        let du = eps * 10.0f64.max(u[i].abs());
        let (mut up, mut um) = (u.to_vec(), u.to_vec());
        up[i] += du;
        um[i] -= du;
        let (fp, fm) = (f(x, &up), f(x, &um));
        for j in 0..n {
            b[(j, i)] = diff(&fp, &fm, j) / (2.0 * du);
        }
    }
    (a, b)
}

/// Rank of `m` (singular values above `tol` × the largest).
fn rank(m: DMatrix<f64>, tol: f64) -> usize {
    let sv = m.singular_values();
    let top = sv.iter().copied().fold(0.0, f64::max);
    sv.iter().filter(|s| **s > tol * top.max(1e-300)).count()
}

/// Eigenvalues of a square matrix as (re, im), sorted by magnitude, largest first.
pub fn eigenvalues(m: &DMatrix<f64>) -> Vec<(f64, f64)> {
    let mut e: Vec<(f64, f64)> = m
        .clone()
        .complex_eigenvalues()
        .iter()
        .map(|z| (z.re, z.im))
        .collect();
    e.sort_by(|p, q| q.0.hypot(q.1).total_cmp(&p.0.hypot(p.1)));
    e
}

/// An LQR design on a [`Linearization`].
#[derive(Debug, Clone, Serialize)]
pub struct LqrDesign {
    /// Diagonal of Q.
    pub q: Vec<f64>,
    /// Diagonal of R.
    pub r: Vec<f64>,
    /// K (inputs × states), row by row: u = u* − K (x − x*).
    pub k: Vec<Vec<f64>>,
    /// Eigenvalues of A − BK (re, im), largest magnitude first.
    pub closed_loop: Vec<(f64, f64)>,
}

/// Relative tolerance of the rank tests (f32 physics leaves ~1e-7 noise in A, B).
pub const RANK_TOL: f64 = 1e-9;

impl Linearization {
    /// Rank of [B, AB, …, Aⁿ⁻¹B]: `states.len()` when every state can be steered.
    pub fn controllability_rank(&self) -> usize {
        let n = self.a.nrows();
        let mut blocks = Vec::new();
        let mut ab = self.b.clone();
        for _ in 0..n {
            blocks.push(ab.clone());
            ab = &self.a * ab;
        }
        let cols = blocks.iter().map(|b| b.ncols()).sum();
        let mut m = DMatrix::zeros(n, cols);
        let mut at = 0;
        for b in blocks {
            m.columns_mut(at, b.ncols()).copy_from(&b);
            at += b.ncols();
        }
        rank(m, RANK_TOL)
    }

    /// Rank of [C; CA; …; CAⁿ⁻¹]: `states.len()` when the outputs reveal every state.
    pub fn observability_rank(&self) -> usize {
        let n = self.a.nrows();
        let p = self.c.nrows();
        let mut m = DMatrix::zeros(n * p, n);
        let mut ca = self.c.clone();
        for i in 0..n {
            m.rows_mut(i * p, p).copy_from(&ca);
            ca *= &self.a;
        }
        rank(m, RANK_TOL)
    }

    /// The discrete-time LQR design with diagonal weights `q` (per state)
    /// and `r` (per input); `None` if the Riccati iteration does not settle.
    pub fn lqr(&self, q: &[f64], r: &[f64]) -> Option<LqrDesign> {
        let k = super::lqr::dare_gain(&self.a, &self.b, q, r)?;
        let closed = &self.a - &self.b * &k;
        Some(LqrDesign {
            q: q.to_vec(),
            r: r.to_vec(),
            k: rows(&k),
            closed_loop: eigenvalues(&closed),
        })
    }

    /// Everything as JSON (matrices row by row, eigenvalues as [re, im]).
    pub fn to_json(&self, lqr: Option<&LqrDesign>) -> serde_json::Value {
        let eig =
            |e: Vec<(f64, f64)>| -> Vec<[f64; 2]> { e.into_iter().map(|(a, b)| [a, b]).collect() };
        serde_json::json!({
            "plant": self.plant,
            "backend": format!("{:?}", self.backend).to_lowercase(),
            "dt": self.dt,
            "time": "discrete",
            "states": self.states,
            "inputs": self.inputs,
            "outputs": self.outputs,
            "x": self.x,
            "u": self.u,
            "eps": self.eps,
            "A": rows(&self.a),
            "B": rows(&self.b),
            "C": rows(&self.c),
            "D": rows(&self.d),
            "continuous": self.continuous.as_ref().map(|(ac, bc)| serde_json::json!({
                "A": rows(ac),
                "B": rows(bc),
            })),
            "controllability_rank": self.controllability_rank(),
            "observability_rank": self.observability_rank(),
            "open_loop_eigenvalues": eig(eigenvalues(&self.a)),
            "lqr": lqr.map(|l| serde_json::json!({
                "q": l.q,
                "r": l.r,
                "K": l.k,
                "closed_loop_eigenvalues": eig(l.closed_loop.clone()),
            })),
        })
    }
}

/// A matrix row by row.
pub fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}
