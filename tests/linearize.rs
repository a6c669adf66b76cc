//! `cpsbench linearize` through the real binary: the reference CartPole's
//! A, B equal the analytic Jacobians of Gymnasium's equations, rapier's agree
//! with them, the LQR gain is the one the `lqr` controller acts with, the
//! ranks and eigenvalues say what the plants are, and bad input is refused.

mod common;
use std::sync::Arc;

use common::*;
use cpsbench::control::lqr::Lqr;
use cpsbench::plant::{Backend, spec};

fn json(args: &[&str]) -> serde_json::Value {
    let d = tmpdir();
    let out = d.path().join("lin.json");
    let mut all = vec!["linearize"];
    all.extend(args);
    all.extend(["--json", out.to_str().unwrap()]);
    let o = cpsbench(&all);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap()
}

fn matrix(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

/// Gymnasium's CartPole-v1 (masscart 1, masspole 0.1, half-length 0.5,
/// g 9.8, force on the cart, explicit Euler with τ = 0.02), linearised by hand
/// at the upright equilibrium: x' = x + τẋ, ẋ' = ẋ + τẍ, θ' = θ + τθ̇, θ̇' = θ̇ + τθ̈.
fn cartpole_analytic() -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let (mc, mp, l, g, tau) = (1.0, 0.1, 0.5, 9.8, 0.02);
    let m = mc + mp;
    let den = l * (4.0 / 3.0 - mp / m);
    let (th_th, th_f) = (g / den, -1.0 / (m * den));
    let (x_th, x_f) = (-mp * l / m * th_th, 1.0 / m - mp * l / m * th_f);
    let a = vec![
        vec![1.0, tau, 0.0, 0.0],
        vec![0.0, 1.0, tau * x_th, 0.0],
        vec![0.0, 0.0, 1.0, tau],
        vec![0.0, 0.0, tau * th_th, 1.0],
    ];
    let b = vec![vec![0.0], vec![tau * x_f], vec![0.0], vec![tau * th_f]];
    (a, b)
}

fn assert_close(what: &str, got: &[Vec<f64>], want: &[Vec<f64>], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what} rows");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        for (j, (g, w)) in g.iter().zip(w).enumerate() {
            assert!(
                (g - w).abs() <= tol,
                "{what}[{i}][{j}] = {g}, analytic {w} (tol {tol})"
            );
        }
    }
}

#[test]
fn cartpole_jacobians_equal_the_analytic_ones_on_both_backends() {
    let (a, b) = cartpole_analytic();
    let r = json(&["--plant", "cartpole", "--backend", "reference"]);
    assert_close("A (reference)", &matrix(&r["A"]), &a, 1e-10);
    assert_close("B (reference)", &matrix(&r["B"]), &b, 1e-10);
    let eye: Vec<Vec<f64>> = (0..4)
        .map(|i| (0..4).map(|j| f64::from(u8::from(i == j))).collect())
        .collect();
    assert_close("C", &matrix(&r["C"]), &eye, 0.0);
    assert_eq!(matrix(&r["D"]), vec![vec![0.0]; 4]);
    // Continuous time, from the reference's ODE: A_c, B_c of the linearised
    // equations, and the Euler step's A = I + τ A_c, B = τ B_c.
    let (ac, bc) = (matrix(&r["continuous"]["A"]), matrix(&r["continuous"]["B"]));
    let tau = 0.02;
    let want_ac: Vec<Vec<f64>> = (0..4)
        .map(|i| {
            (0..4)
                .map(|j| (a[i][j] - f64::from(u8::from(i == j))) / tau)
                .collect()
        })
        .collect();
    let want_bc: Vec<Vec<f64>> = b.iter().map(|r| vec![r[0] / tau]).collect();
    assert_close("A_c", &ac, &want_ac, 1e-8);
    assert_close("B_c", &bc, &want_bc, 1e-8);
    assert_eq!(ac[0][1], 1.0);
    assert!(
        json(&["--plant", "cartpole"])["continuous"].is_null(),
        "rapier has no ODE"
    );
    assert_eq!(r["controllability_rank"], 4);
    assert_eq!(r["observability_rank"], 4);
    assert_eq!(r["time"], "discrete");
    assert_eq!(r["dt"], 0.02);
    // Rapier integrates the same plant as rigid bodies (f32, semi-implicit
    // Euler in 2 substeps): the same Jacobians up to the integrators'
    // O(τ²·∂θ̈/∂θ) ≈ 0.006 difference (θ' uses the new θ̇).
    let p = json(&["--plant", "cartpole"]);
    assert_close("A (rapier)", &matrix(&p["A"]), &a, 1e-2);
    assert_close("B (rapier)", &matrix(&p["B"]), &b, 1e-2);
    // The upright pole is unstable: one open-loop eigenvalue outside the unit
    // circle; LQR puts every closed-loop one inside.
    let mag = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|z| z[0].as_f64().unwrap().hypot(z[1].as_f64().unwrap()))
            .collect()
    };
    assert!(mag(&r["open_loop_eigenvalues"])[0] > 1.05);
    assert!(
        mag(&r["lqr"]["closed_loop_eigenvalues"])
            .iter()
            .all(|m| *m < 1.0)
    );
}

#[test]
fn the_gain_is_the_one_the_lqr_controller_acts_with() {
    for plant in [
        "cartpole",
        "pendulum",
        "quadrotor-2d-continuous",
        "double-cartpole",
    ] {
        let r = json(&["--plant", plant]);
        let s = Arc::new(spec::resolve(plant).unwrap());
        let c = Lqr::from_plant(&s, Backend::Rapier).unwrap();
        let k = matrix(&r["lqr"]["K"]);
        for (i, row) in k.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                // Equal up to JSON's float parsing (serde_json may round the last bit).
                let w = c.k[(i, j)];
                assert!(
                    (v - w).abs() <= 1e-14 * w.abs().max(1.0),
                    "{plant} K[{i}][{j}]: {v} vs {w}"
                );
            }
        }
        assert_eq!(matrix(&r["A"]).len(), c.a.nrows(), "{plant}");
    }
}

#[test]
fn operating_points_weights_and_plants_without_lqr() {
    // The pendulum hanging down (θ = π) is stable: no eigenvalue outside the circle.
    let r = json(&[
        "--plant",
        "pendulum",
        "--backend",
        "reference",
        "--state",
        "3.141592653589793,0",
    ]);
    let outside = r["open_loop_eigenvalues"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|z| z[0].as_f64().unwrap().hypot(z[1].as_f64().unwrap()) > 1.0 + 1e-9)
        .count();
    assert_eq!(outside, 0, "{r}");
    // No [control.lqr]: the model without a design, unless weights are given.
    let r = json(&["--plant", "acrobot"]);
    assert!(r["lqr"].is_null());
    let r = json(&["--plant", "acrobot", "--q", "1,1,1,1", "--r", "1"]);
    assert_eq!(matrix(&r["lqr"]["K"]).len(), 1);
    let o = cpsbench(&["linearize", "--plant", "acrobot"]);
    assert!(stdout(&o).contains("no LQR design"), "{}", stdout(&o));
}

#[test]
fn bad_operating_points_and_weights_are_refused() {
    let d = tmpdir();
    let out = d.path().join("x.json");
    let outs = out.to_str().unwrap();
    for (args, want) in [
        (
            vec!["--state", "0,0"],
            vec!["cartpole", "has 4 states", "gives 2"],
        ),
        (vec!["--state", "0,0,nan,0"], vec!["finite"]),
        (
            vec!["--state", "0,0,x,0"],
            vec!["--state", "`x` is not a number"],
        ),
        (vec!["--input", "1,2"], vec!["1 actuators", "give 2"]),
        (vec!["--r", "0"], vec!["R must be invertible"]),
        (vec!["--q", "1,1"], vec!["q: needs 4 values"]),
        (vec!["--q", "1,1,-1,1"], vec!["not a weight"]),
    ] {
        let mut all = vec!["linearize", "--plant", "cartpole", "--json", outs];
        all.extend(&args);
        refused(&cpsbench(&all), &format!("{args:?}"), &want);
        assert!(!out.exists(), "{args:?} wrote {outs}");
    }
    refused(
        &cpsbench(&["linearize", "--plant", "no-such-plant"]),
        "unknown plant",
        &["no-such-plant"],
    );
    refused(
        &cpsbench(&["linearize", "--plant", "mountain-car", "--q", "1,1"]),
        "q without r",
        &["needs both q and r"],
    );
}

/// `act --policy lqr` (and the other controllers) answers for one observation:
/// on a continuous plant its command is u* − K x of the gain `linearize` prints.
#[test]
fn act_answers_for_controllers_with_the_linearised_gain() {
    let x = [0.1, -0.2, 0.05, 0.3];
    let r = json(&["--plant", "cartpole-continuous"]);
    let k = matrix(&r["lqr"]["K"]);
    let want: f64 = -k[0].iter().zip(x).map(|(k, x)| k * x).sum::<f64>();
    let obs = x.map(|v| v.to_string()).join(",");
    let o = cpsbench(&[
        "act",
        "--policy",
        "lqr",
        "--plant",
        "cartpole-continuous",
        "--obs",
        &obs,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let got = j["mean"][0].as_f64().unwrap();
    assert!(
        (got - want).abs() < 1e-9 * want.abs().max(1.0),
        "{got} vs −Kx = {want}"
    );
    for (policy, plant, obs) in [
        ("energy", "pendulum", "1,0,0"),
        ("pid", "cartpole", "0,0,0.05,0"),
    ] {
        let o = cpsbench(&["act", "--policy", policy, "--plant", plant, "--obs", obs]);
        assert!(o.status.success(), "{policy}: {}", stderr(&o));
        assert!(
            stdout(&o).contains(&format!("\"kind\": \"{policy}\"")),
            "{}",
            stdout(&o)
        );
    }
    refused(
        &cpsbench(&["act", "--policy", "lqr", "--obs", &obs]),
        "lqr without a plant",
        &["pass --plant"],
    );
    refused(
        &cpsbench(&[
            "act", "--policy", "energy", "--plant", "cartpole", "--obs", &obs,
        ]),
        "a controller the plant has no table for",
        &["control.energy"],
    );
}

/// `[control.pid]` on a plant with several actuators names the one it drives:
/// without `actuator` the plant file is refused where it is read (naming the
/// actuators), a wrong name is refused, and with it the PID runs.
#[test]
fn pid_on_a_two_actuator_plant_names_its_actuator() {
    let d = tmpdir();
    let base = std::fs::read_to_string(manifest("envs/quadrotor-2d.toml")).unwrap();
    let write = |name: &str, pid: &str| {
        let p = d.path().join(name);
        std::fs::write(&p, format!("{base}\n[control.pid]\nobs = \"y\"\nrate = \"y_dot\"\nsetpoint = 0.5\nkp = 2.0\nkd = 1.0\n{pid}")).unwrap();
        p.to_str().unwrap().to_string()
    };
    let missing = write("missing.toml", "");
    refused(
        &cpsbench(&["plants", &missing]),
        "pid without actuator",
        &[
            "missing.toml",
            "2 actuators (left_rotor, right_rotor)",
            "set `actuator`",
        ],
    );
    let wrong = write("wrong.toml", "actuator = \"tail\"\n");
    refused(
        &cpsbench(&["plants", &wrong]),
        "pid with an unknown actuator",
        &["wrong.toml", "`tail`", "left_rotor, right_rotor"],
    );
    let ok = write("ok.toml", "actuator = \"left_rotor\"\n");
    let o = cpsbench(&[
        "rollout",
        "--plant",
        &ok,
        "--policy",
        "pid",
        "--episodes",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `cpsbench plants NAME` prints the whole model under the card: states with
/// their process noise, observations with their functions and noise, reward,
/// terminations, controllers and the protocol's reference scores.
#[test]
fn the_plant_card_prints_the_whole_model() {
    let o = cpsbench(&["plants", "pendulum"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t = stdout(&o);
    for want in [
        "States x (unit, initial range, process noise w_t std per step):",
        "Observation y = h(x) + v",
        "cos theta",
        "sin theta",
        "Reward: quadratic",
        "Controllers ([control.*], --policy): ",
        "Reference scores (protocol v1",
        "  hard   random ",
    ] {
        assert!(t.contains(want), "missing {want:?} in:\n{t}");
    }
    let d = tmpdir();
    let own = d.path().join("mine.toml");
    let text = std::fs::read_to_string(manifest("envs/pendulum.toml")).unwrap();
    std::fs::write(&own, text.replace("\n[", "\n# edited\n[")).unwrap();
    let o = cpsbench(&["plants", own.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("Reference scores: none for this file"),
        "{}",
        stdout(&o)
    );
}
