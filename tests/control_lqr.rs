//! LQR from the plant: the linearisation of the reference backend equals the
//! analytic Jacobian of Gymnasium's Euler step; rapier's agrees with it to
//! its integrator's difference; the Riccati solution is right on a problem
//! with a closed form; and `rollout --policy lqr` balances CartPole to the
//! 500-step horizon in every episode on both backends.

mod common;
use common::{cpsbench, stderr, stdout};

use cpsbench::control::lqr::{Lqr, dare_gain};
use cpsbench::plant::{Backend, spec};
use nalgebra::DMatrix;

/// A, B of Gymnasium's CartPole Euler step at the upright equilibrium:
/// I + τ ∂(ẋ, ẍ, θ̇, θ̈)/∂x and τ ∂(…)/∂F.
fn analytic() -> (DMatrix<f64>, DMatrix<f64>) {
    let (g, mc, mp, l, tau) = (9.8, 1.0, 0.1, 0.5, 0.02);
    let mt = mc + mp;
    let den = l * (4.0 / 3.0 - mp / mt);
    let (th_th, th_f) = (g / den, -1.0 / mt / den);
    let (x_th, x_f) = (-mp * l / mt * th_th, 1.0 / mt - mp * l / mt * th_f);
    let mut a = DMatrix::identity(4, 4);
    a[(0, 1)] = tau;
    a[(1, 2)] = tau * x_th;
    a[(2, 3)] = tau;
    a[(3, 2)] = tau * th_th;
    let mut b = DMatrix::zeros(4, 1);
    b[(1, 0)] = tau * x_f;
    b[(3, 0)] = tau * th_f;
    (a, b)
}

#[test]
fn the_linearisation_is_the_plants_jacobian() {
    let s = spec::resolve("cartpole").unwrap();
    let (a, b) = analytic();
    let r = Lqr::from_plant(&s, Backend::Reference).unwrap();
    let err = |x: &DMatrix<f64>, y: &DMatrix<f64>| (x - y).abs().max();
    println!(
        "reference: |ΔA| {:.2e}, |ΔB| {:.2e}",
        err(&r.a, &a),
        err(&r.b, &b)
    );
    assert!(
        err(&r.a, &a) < 1e-6 && err(&r.b, &b) < 1e-8,
        "{}\n{}",
        r.a,
        r.b
    );
    let p = Lqr::from_plant(&s, Backend::Rapier).unwrap();
    println!(
        "rapier:    |ΔA| {:.2e}, |ΔB| {:.2e}; K = {}",
        err(&p.a, &a),
        err(&p.b, &b),
        p.k
    );
    // Rapier integrates semi-implicitly in 2 substeps: the O(τ²) terms differ.
    assert!(
        err(&p.a, &a) < 1e-2 && err(&p.b, &b) < 1e-3,
        "{}\n{}",
        p.a,
        p.b
    );
    // The gains of the two linearisations agree to a few per cent.
    let rel = (&p.k - &r.k).abs().max() / r.k.abs().max();
    assert!(rel < 0.05, "K rapier {} vs reference {}", p.k, r.k);
}

#[test]
fn the_riccati_solution_matches_a_closed_form() {
    // x' = x + u, q = r = 1: P = (1 + √5)/2, K = P / (1 + P) = 1/φ.
    let one = DMatrix::from_element(1, 1, 1.0);
    let k = dare_gain(&one, &one, &[1.0], &[1.0]).unwrap();
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    assert!((k[(0, 0)] - 1.0 / phi).abs() < 1e-10, "{k}");
    // Not stabilisable (an unstable mode no input reaches): no gain.
    let a = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 0.5]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    assert!(dare_gain(&a, &b, &[1.0, 1.0], &[1.0]).is_none());
}

#[test]
fn rollout_lqr_balances_cartpole_in_every_episode_on_both_backends() {
    for backend in ["reference", "rapier"] {
        let o = cpsbench(&[
            "rollout",
            "--plant",
            "cartpole",
            "--policy",
            "lqr",
            "--episodes",
            "100",
            "--backend",
            backend,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let s = stdout(&o);
        assert!(
            s.contains("return 500.000 ± 0.000") && s.contains("100 reached the horizon"),
            "{backend}: {s}"
        );
    }
    // Under the hard level it still runs (and is scored like any policy).
    let o = cpsbench(&[
        "rollout",
        "--plant",
        "cartpole",
        "--policy",
        "lqr",
        "--episodes",
        "5",
        "--level",
        "hard",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn bad_lqr_settings_name_the_field() {
    let base = spec::resolve("cartpole").unwrap().text;
    let err = |from: &str, to: &str| {
        let s = cpsbench::plant::PlantSpec::parse(&base.replace(from, to), "bad.toml").unwrap();
        Lqr::from_plant(&s, Backend::Reference)
            .unwrap_err()
            .to_string()
    };
    let e = err("q = [1.0, 0.1, 10.0, 0.1]", "q = [1.0, 0.1]");
    assert!(e.contains("`control.lqr.q` needs 4 values, got 2"), "{e}");
    let e = err("r = [0.001]", "r = [0.0]");
    assert!(e.contains("r > 0"), "{e}");
    // A misspelt key is refused when the plant file is read, before any LQR.
    let e = cpsbench::plant::PlantSpec::parse(
        &base.replace("r = [0.001]", "r = [0.001]\nweights = 1"),
        "bad.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`control.lqr`: unknown field `weights`"), "{e}");
}

#[test]
fn eval_scores_lqr_like_any_policy() {
    let o = cpsbench(&[
        "eval",
        "--policy",
        "lqr",
        "--plant",
        "cartpole",
        "--backend",
        "reference",
        "--episodes",
        "20",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["mean_return"], 500.0, "{v}");
    assert_eq!(v["success_rate"], 1.0, "{v}");
    let o = cpsbench(&["eval", "--policy", "lqr", "--episodes", "2"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("pass --plant"), "{}", stderr(&o));
}

#[test]
fn matrix_lqr_agents_are_evaluated_not_trained_and_reported() {
    let d = common::tmpdir();
    let out = d.path().join("out");
    let o = common::matrix_cmd(
        &common::manifest("tests/matrices/lqr.toml"),
        &out,
        &["--jobs", "2"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for agent in ["lqr", "lqr-ref"] {
        let cell = out.join(format!("cells/cartpole__{agent}__s0__n0"));
        let log = std::fs::read_to_string(cell.join("reward_log.csv")).unwrap();
        assert_eq!(log.lines().count(), 1, "no training episodes: {log}");
        let cfg = std::fs::read_to_string(cell.join("config.json")).unwrap();
        assert!(cfg.contains("\"controller\": \"lqr\""), "{cfg}");
        let eval = std::fs::read_to_string(cell.join("eval.csv")).unwrap();
        // σ = 0: every episode reaches the horizon.
        assert!(
            eval.lines()
                .nth(1)
                .unwrap()
                .starts_with("0.0,10,false,500.0,0.0,1.0,500.0"),
            "{eval}"
        );
    }
    let o = cpsbench(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("report/summary.md")).unwrap();
    assert!(md.contains("LQR (classical baseline, not trained)"), "{md}");
    // A controller agent takes no training options.
    let bad = std::fs::read_to_string(common::manifest("tests/matrices/lqr.toml"))
        .unwrap()
        .replace(
            "backend = \"reference\"",
            "backend = \"reference\"\nhidden = 8",
        );
    let f = d.path().join("bad.toml");
    std::fs::write(&f, bad).unwrap();
    let o = common::matrix_cmd(&f, &d.path().join("o"), &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("`hidden` does not apply"),
        "{}",
        stderr(&o)
    );
}
