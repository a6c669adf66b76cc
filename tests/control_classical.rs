//! The classical controllers beyond LQR, in the library: the PID loop's
//! output by hand (proportional, integral with anti-windup, derivative by
//! difference or on a measured rate, a cascade), its memory restarting with
//! every episode, the energy swing-up's energy, the state map that rebuilds
//! double-cartpole's relative angle, and the settings errors.

use std::sync::Arc;

use cpsbench::control::energy::Energy;
use cpsbench::control::pid::Pid;
use cpsbench::control::{StateEstimate, lqr::Lqr};
use cpsbench::episode::{NoObserver, PolicyActor, ReadoutStream, Start, run_episode};
use cpsbench::plant::{Backend, Env, PlantSpec, spec};
use cpsbench::policy::Inference;
use cpsbench::rng;

/// cartpole-continuous with its `[control.pid]` replaced by `table`.
fn with_pid(table: &str) -> PlantSpec {
    let text = spec::builtin()
        .iter()
        .find(|e| e.0 == "cartpole-continuous")
        .unwrap()
        .1;
    let cut = text.find("[control.pid]").unwrap();
    PlantSpec::parse(
        &format!("{}[control.pid]\n{table}\n", &text[..cut]),
        "test.toml",
    )
    .unwrap()
}

#[test]
fn a_pid_loop_computes_what_the_formula_says() {
    // dt = 0.02; e = 0.1 − x (x is observation 0); no rate: ė by difference.
    let s = with_pid("obs = \"x\"\nsetpoint = 0.1\nkp = 2.0\nki = 0.5\nkd = 0.1\nlimit = 1.0");
    let mut p = Pid::from_plant(&s).unwrap();
    let y = |x: f64| [x, 0.0, 0.0, 0.0];
    let (e1, e2) = (0.1 - 0.3, 0.1 - 0.2);
    let u1 = 2.0 * e1 + 0.5 * (e1 * 0.02) + 0.0;
    assert!((p.command(&y(0.3)) - u1).abs() < 1e-15);
    let u2 = 2.0 * e2 + 0.5 * ((e1 + e2) * 0.02) + 0.1 * (e2 - e1) / 0.02;
    assert!((p.command(&y(0.2)) - u2).abs() < 1e-12);
    // The output is clamped to ±limit, and so is the integral term (anti-windup).
    for _ in 0..10_000 {
        assert!(p.command(&y(-100.0)).abs() <= 1.0);
    }
    p.reset_state();
    let first = p.command(&y(0.1 - 0.05));
    assert!(
        (first - (2.0 * 0.05 + 0.5 * 0.05 * 0.02)).abs() < 1e-12,
        "{first}"
    );
    // A named rate is the derivative on the measurement: ė = −ẋ.
    let s = with_pid("obs = \"x\"\nrate = \"x_dot\"\nkd = 3.0");
    let mut p = Pid::from_plant(&s).unwrap();
    assert_eq!(p.command(&[0.0, 0.25, 0.0, 0.0]), -0.75);
    // A cascade: the outer output is the inner loop's set point.
    let s = with_pid("obs = \"x\"\nkp = 0.5\ninner = { obs = \"theta\", kp = -10.0 }");
    let mut p = Pid::from_plant(&s).unwrap();
    let u = p.command(&[0.2, 0.0, 0.03, 0.0]);
    assert!((u - (-10.0 * (0.5 * -0.2 - 0.03))).abs() < 1e-12, "{u}");
}

#[test]
fn a_pid_forgets_its_integrator_between_episodes() {
    let s = Arc::new(with_pid(
        "obs = \"x\"\nrate = \"x_dot\"\nkp = 0.1\nki = 0.05\nkd = 0.2\nlimit = 0.1\ninner = { obs = \"theta\", rate = \"theta_dot\", kp = -30.0, kd = -5.0 }",
    ));
    let mut env = Env::new(s.clone(), Backend::Reference, &Default::default()).unwrap();
    let mut pid = Pid::from_plant(&s).unwrap();
    let ret = |seed: u64, pid: &mut Pid, env: &mut Env| {
        let mut a = PolicyActor::new(
            pid,
            rng::stream(0, "a"),
            ReadoutStream::SharedWithActions,
            true,
        );
        run_episode(env, &mut a, Start::Seed(seed), &mut NoObserver).unwrap()
    };
    let a = ret(1, &mut pid, &mut env);
    ret(2, &mut pid, &mut env);
    let again = ret(1, &mut pid, &mut env);
    assert_eq!(a, again, "the same episode after another one");
    assert_eq!(a.length, 500);
}

#[test]
fn pid_settings_errors_name_the_field() {
    let text = |t: &str| {
        let s = with_pid(t);
        Pid::from_plant(&s).unwrap_err().to_string()
    };
    let e = text("obs = \"height\"");
    assert!(
        e.contains("`control.pid.obs` names observation `height`") && e.contains("x_dot"),
        "{e}"
    );
    let e = text("obs = \"x\"\nlimit = -1.0");
    assert!(
        e.contains("`control.pid.limit` must be a positive number"),
        "{e}"
    );
    let e = text("obs = \"x\"\ninner = { obs = \"theta\", inner = { obs = \"x\" } }");
    assert!(e.contains("two loops at most"), "{e}");
    // A misspelt key is refused when the plant file is read, before any PID.
    let text_of = spec::builtin()
        .iter()
        .find(|e| e.0 == "cartpole-continuous")
        .unwrap()
        .1;
    let cut = text_of.find("[control.pid]").unwrap();
    let e = PlantSpec::parse(
        &format!(
            "{}[control.pid]\nobs = \"x\"\ngain = 2.0\n",
            &text_of[..cut]
        ),
        "test.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`control.pid`: unknown field `gain`"), "{e}");
    let e = text("obs = \"x\"\ninner = { obs = \"theta\", rate = \"omega\" }");
    assert!(e.contains("`control.pid.inner.rate`"), "{e}");
}

#[test]
fn the_swing_up_pumps_the_pendulum_to_the_upright_energy() {
    // From hanging at rest, Ẽ = ½θ̇² + a(cos θ − 1) rises from −2a to 0, and the LQR catches.
    let s = Arc::new(spec::resolve("pendulum-continuous").unwrap());
    let mut env = Env::new(s.clone(), Backend::Reference, &Default::default()).unwrap();
    let mut c = Energy::from_plant(&s, Backend::Reference).unwrap();
    let a = cpsbench::plant::reference::Pendulum::from_spec(&s)
        .unwrap()
        .gravity_coeff;
    env.reset_to(&[std::f64::consts::PI, 0.0], 0).unwrap();
    let mut mean = [0.0];
    let mut energies = Vec::new();
    for _ in 0..200 {
        c.logits(env.obs(), None, &mut mean);
        let x = env.true_state();
        energies.push(0.5 * x[1] * x[1] + a * (x[0].cos() - 1.0));
        env.step_levels(&mean).unwrap();
    }
    let x = env.true_state();
    println!(
        "energy from {:.2} (hanging) to {:.3}; caught after {} of 200 steps held; final θ {:.4}",
        energies[0], energies[199], c.caught_steps, x[0]
    );
    assert!((energies[0] + 2.0 * a).abs() < 1e-9);
    assert!(x[0].abs() < 0.05 && x[1].abs() < 0.1, "held upright: {x:?}");
    assert!(c.caught_steps > 50);
}

#[test]
fn the_state_map_rebuilds_the_relative_angle() {
    let s = spec::resolve("double-cartpole").unwrap();
    let m = s.model();
    let plain = StateEstimate::new(m);
    let lqr = Lqr::from_plant(&s, Backend::Rapier).unwrap();
    let mut env = Env::new(Arc::new(s.clone()), Backend::Rapier, &Default::default()).unwrap();
    env.reset_to(&[0.1, 0.0, 0.05, 0.2, -0.03, 0.1, 0.02, 0.3], 0)
        .unwrap();
    let truth = env.true_state().to_vec();
    let (mut a, mut b) = (vec![0.0; 8], vec![0.0; 8]);
    plain.estimate(env.obs(), &lqr.x_eq, &mut a);
    let map = std::collections::BTreeMap::from([(
        "theta2".to_string(),
        std::collections::BTreeMap::from([("phi2".to_string(), 1.0), ("phi1".to_string(), -1.0)]),
    )]);
    StateEstimate::with_map(m, &map, "test")
        .unwrap()
        .estimate(env.obs(), &lqr.x_eq, &mut b);
    let i = s.state_index("theta2").unwrap();
    assert_eq!(a[i], 0.0, "unobserved: held at the equilibrium");
    assert!((b[i] - truth[i]).abs() < 1e-5, "{} vs {}", b[i], truth[i]);
    // Mapping an observed state, or from an unobserved one, is refused.
    let bad = std::collections::BTreeMap::from([(
        "phi1".to_string(),
        std::collections::BTreeMap::from([("phi2".to_string(), 1.0)]),
    )]);
    let e = StateEstimate::with_map(m, &bad, "t")
        .unwrap_err()
        .to_string();
    assert!(e.contains("is observed"), "{e}");
}
