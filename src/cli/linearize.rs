//! `cpsbench linearize`: the plant as a linear model at an operating point
//! (see [`cpsbench::control::linear`]).

use std::path::PathBuf;

use clap::Args;

use cpsbench::control::linear::{self, Linearization, LqrDesign};
use cpsbench::noise::parse_list;
use cpsbench::plant::{Backend, spec};

use super::values;

/// Flags of `cpsbench linearize`.
#[derive(Debug, Args)]
#[command(after_help = "\
Differences the noise-free one-step map x' = f(x, u) of the plant (one control step of the backend, dt and
substeps included) at the operating point: A = ∂f/∂x and B = ∂f/∂u are discrete-time at the plant's dt;
C = ∂h/∂x of the [[observation]] functions (exact), D = 0. u is the actuator levels before the plant file's
bias. Prints A, B, C, D, the controllability and observability ranks, the open-loop eigenvalues and, for a
plant with a [control.lqr] table (or with --q and --r), the LQR gain K and the closed-loop eigenvalues of
A − BK. The operating point defaults to [control.lqr]'s equilibrium and levels (else zeros).

  cpsbench linearize --plant cartpole
  cpsbench linearize --plant pendulum --state 0,0 --backend reference --json pendulum.json")]
pub struct LinearizeArgs {
    /// Built-in plant name or plant file.
    #[arg(long, value_name = "PLANT")]
    pub plant: String,
    /// Dynamics backend whose one-step map is differenced.
    #[arg(long, value_parser = values::backend(), default_value = "rapier")]
    pub backend: Backend,
    /// The operating state x*, one value per state (comma-separated, in the plant's state order).
    #[arg(long, value_name = "X1,X2,...", allow_hyphen_values = true)]
    pub state: Option<String>,
    /// The operating levels u*, one per actuator (before bias).
    #[arg(long, value_name = "U1,...", allow_hyphen_values = true)]
    pub input: Option<String>,
    /// LQR state weights (diagonal of Q), one per state; default [control.lqr] q, else the reward's.
    #[arg(long, value_name = "Q1,...")]
    pub q: Option<String>,
    /// LQR input weights (diagonal of R), one per actuator.
    #[arg(long, value_name = "R1,...")]
    pub r: Option<String>,
    /// Also write everything as JSON to this file (matrices row by row).
    #[arg(long, value_name = "FILE.json")]
    pub json: Option<PathBuf>,
}

/// Runs `cpsbench linearize`.
pub fn run(a: LinearizeArgs) -> anyhow::Result<()> {
    let s = spec::resolve(&a.plant)?;
    let list =
        |t: &Option<String>, flag: &str| t.as_deref().map(|t| parse_list(t, flag)).transpose();
    let (lin, design) = linear::analyse(
        &s,
        a.backend,
        list(&a.state, "--state")?,
        list(&a.input, "--input")?,
        list(&a.q, "--q")?,
        list(&a.r, "--r")?,
    )?;
    print!("{}", text(&lin, design.as_ref()));
    if let Some(p) = &a.json {
        let mut j = serde_json::to_string_pretty(&lin.to_json(design.as_ref()))?;
        j.push('\n');
        cpsbench::io::write_atomic(p, j.as_bytes())?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

fn matrix(name: &str, rows: &[Vec<f64>], row_names: &[String], col_names: &[String]) -> String {
    let mut s = format!("{name} ({} × {}):\n", rows.len(), col_names.len());
    s.push_str(&format!("  {:>12}", ""));
    for c in col_names {
        s.push_str(&format!(" {c:>12}"));
    }
    s.push('\n');
    for (r, row) in row_names.iter().zip(rows) {
        s.push_str(&format!("  {r:>12}"));
        for v in row {
            s.push_str(&format!(" {v:>12.6}"));
        }
        s.push('\n');
    }
    s
}

fn eigs(e: &[(f64, f64)]) -> String {
    e.iter()
        .map(|(re, im)| {
            let mag = re.hypot(*im);
            if *im == 0.0 {
                format!("{re:.6} (|λ| {mag:.6})")
            } else {
                format!("{re:.6}{im:+.6}i (|λ| {mag:.6})")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The terminal report.
fn text(l: &Linearization, design: Option<&LqrDesign>) -> String {
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut s = format!(
        "plant `{}` on {:?}, discrete time at dt = {} s, linearised at x* = [{}], u* = [{}] (ε = {})\n",
        l.plant,
        l.backend,
        l.dt,
        fmt(&l.x),
        fmt(&l.u),
        l.eps
    );
    let rows = linear::rows;
    s.push_str(&matrix("A = ∂f/∂x", &rows(&l.a), &l.states, &l.states));
    s.push_str(&matrix("B = ∂f/∂u", &rows(&l.b), &l.states, &l.inputs));
    s.push_str(&matrix("C = ∂h/∂x", &rows(&l.c), &l.outputs, &l.states));
    s.push_str(&format!(
        "D = 0 ({} × {})\n",
        l.outputs.len(),
        l.inputs.len()
    ));
    match &l.continuous {
        Some((ac, bc)) => {
            s.push_str("continuous time, ẋ = A_c x + B_c u (the backend's ODE):\n");
            s.push_str(&matrix("A_c = ∂F/∂x", &rows(ac), &l.states, &l.states));
            s.push_str(&matrix("B_c = ∂F/∂u", &rows(bc), &l.states, &l.inputs));
        }
        None => s.push_str(
            "continuous time: not available (this backend integrates no closed-form ODE; --backend reference where the plant has one)\n",
        ),
    }
    let n = l.states.len();
    s.push_str(&format!(
        "controllability rank {} of {n}, observability rank {} of {n}\n",
        l.controllability_rank(),
        l.observability_rank()
    ));
    let open = linear::eigenvalues(&l.a);
    // f32 physics leaves ~1e-7 on an integrator's eigenvalue 1: "on" the circle within 1e-6.
    let outside = open
        .iter()
        .filter(|(a, b)| a.hypot(*b) > 1.0 + 1e-6)
        .count();
    let on = open
        .iter()
        .filter(|(a, b)| (a.hypot(*b) - 1.0).abs() <= 1e-6)
        .count();
    s.push_str(&format!(
        "open-loop eigenvalues ({outside} outside the unit circle, {on} on it): {}\n",
        eigs(&open)
    ));
    match design {
        Some(d) => {
            s.push_str(&format!(
                "LQR (Q = diag[{}], R = diag[{}]): u = u* − K (x − x*)\n",
                fmt(&d.q),
                fmt(&d.r)
            ));
            s.push_str(&matrix("K", &d.k, &l.inputs, &l.states));
            s.push_str(&format!(
                "closed-loop eigenvalues of A − BK: {}\n",
                eigs(&d.closed_loop)
            ));
        }
        None => {
            s.push_str("no LQR design: the plant has no [control.lqr] table (give --q and --r)\n")
        }
    }
    s
}
