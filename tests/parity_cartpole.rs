//! CartPole-v1 parity.
//!
//! (a) The reference backend replays Gymnasium's own trajectories (fixtures
//!     written by `tests/fixtures/gymnasium/generate.py`) to 1e-6.
//! (b) The rapier backend tracks the exact cart-pole ODE (RK4 at a fine step)
//!     at least as closely as Gymnasium's explicit Euler does.

mod common;
use common::{floats, gym_fixture};

use std::sync::Arc;

use cpsbench::plant::rapier::RapierPlant;
use cpsbench::plant::reference::CartPole;
use cpsbench::plant::{Backend, Dynamics, Env, spec};
use cpsbench::rng;

#[test]
fn reference_backend_reproduces_gymnasium_trajectories() {
    let fx = gym_fixture("cartpole_v1.json");
    let spec = Arc::new(spec::resolve("cartpole").unwrap());
    let mut env = Env::new(spec, Backend::Reference, &Default::default()).unwrap();
    let cases = fx["cases"].as_array().unwrap();
    assert!(cases.len() >= 12, "fixture has {} cases", cases.len());
    let mut worst: f64 = 0.0;
    let mut steps_checked = 0;
    let mut truncated_cases = 0;
    for case in cases {
        let init = floats(&case["init_state"]);
        env.reset_to(&init, 0).unwrap();
        let actions: Vec<usize> = case["actions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_u64().unwrap() as usize)
            .collect();
        let steps = case["steps"].as_array().unwrap();
        assert_eq!(actions.len(), steps.len());
        for (t, (a, want)) in actions.iter().zip(steps).enumerate() {
            let st = env.step(*a).unwrap();
            for (i, (got, exp)) in env
                .true_state()
                .iter()
                .zip(floats(&want["state"]))
                .enumerate()
            {
                let e = (got - exp).abs();
                worst = worst.max(e);
                assert!(
                    e < 1e-6,
                    "{} step {t} state {i}: {got} vs gymnasium {exp}",
                    case["name"]
                );
            }
            for (got, exp) in st.obs.iter().zip(floats(&want["obs"])) {
                // Gymnasium returns float32 observations.
                assert!((got - exp).abs() < 1e-6 + 1e-6 * exp.abs());
            }
            assert_eq!(st.reward, want["reward"].as_f64().unwrap());
            assert_eq!(
                st.terminated,
                want["terminated"].as_bool().unwrap(),
                "{} step {t}",
                case["name"]
            );
            assert_eq!(
                st.truncated,
                want["truncated"].as_bool().unwrap(),
                "{} step {t}",
                case["name"]
            );
            steps_checked += 1;
            if st.truncated {
                truncated_cases += 1;
            }
        }
    }
    assert!(
        truncated_cases >= 1,
        "fixture should include a case reaching the 500-step horizon"
    );
    println!(
        "reference vs Gymnasium: {} cases, {steps_checked} steps, max |state error| = {worst:.3e}",
        cases.len()
    );
}

/// RK4 of the exact cart-pole ODE over one control step with `n` substeps.
fn rk4_step(m: &CartPole, s: [f64; 4], force: f64, dt: f64, n: usize) -> [f64; 4] {
    let h = dt / n as f64;
    let mut s = s;
    let add = |a: [f64; 4], b: [f64; 4], k: f64| {
        [
            a[0] + k * b[0],
            a[1] + k * b[1],
            a[2] + k * b[2],
            a[3] + k * b[3],
        ]
    };
    for _ in 0..n {
        let k1 = m.derivative(s, force);
        let k2 = m.derivative(add(s, k1, h / 2.0), force);
        let k3 = m.derivative(add(s, k2, h / 2.0), force);
        let k4 = m.derivative(add(s, k3, h), force);
        for i in 0..4 {
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    s
}

#[test]
fn rapier_backend_tracks_the_ode_at_least_as_well_as_gymnasium_euler() {
    let spec = spec::resolve("cartpole").unwrap();
    let exact_model = CartPole::from_spec(&spec).unwrap();
    let dt = spec.dt();
    let mut euler = CartPole::from_spec(&spec).unwrap();
    let mut rapier = RapierPlant::build(&spec).unwrap();
    let mut r = rng::stream(2024, "parity-ode");
    let (mut err_euler, mut err_rapier) = ([0.0f64; 4], [0.0f64; 4]);
    let (mut sq_euler, mut sq_rapier, mut count) = (0.0, 0.0, 0usize);
    for _case in 0..12 {
        let s0: [f64; 4] = std::array::from_fn(|_| rng::uniform(&mut r, -0.05, 0.05));
        let mut exact = s0;
        euler.set_state(&s0);
        Dynamics::set_state(&mut rapier, &s0);
        for _t in 0..50 {
            let a = (r.next_u64_below(2)) as usize;
            let levels = [spec.model().actions[a].levels[0]];
            exact = rk4_step(&exact_model, exact, levels[0], dt, 200);
            euler.step(&levels);
            Dynamics::step(&mut rapier, &levels);
            let (mut se, mut sr) = ([0.0; 4], [0.0; 4]);
            euler.state(&mut se);
            Dynamics::state(&rapier, &mut sr);
            for i in 0..4 {
                err_euler[i] = err_euler[i].max((se[i] - exact[i]).abs());
                err_rapier[i] = err_rapier[i].max((sr[i] - exact[i]).abs());
                sq_euler += (se[i] - exact[i]).powi(2);
                sq_rapier += (sr[i] - exact[i]).powi(2);
                count += 1;
            }
        }
    }
    let rms_e = (sq_euler / count as f64).sqrt();
    let rms_r = (sq_rapier / count as f64).sqrt();
    println!(
        "max |error| vs RK4 ODE over 12 starts x 50 steps, per state (x, x_dot, theta, theta_dot):"
    );
    println!(
        "  Gymnasium Euler: {:?}  rms {rms_e:.3e}",
        err_euler.map(|e| format!("{e:.3e}"))
    );
    println!(
        "  rapier backend:  {:?}  rms {rms_r:.3e}",
        err_rapier.map(|e| format!("{e:.3e}"))
    );
    for i in 0..4 {
        assert!(
            err_rapier[i] <= err_euler[i],
            "state {i}: rapier {} > euler {}",
            err_rapier[i],
            err_euler[i]
        );
    }
    assert!(rms_r <= rms_e);
}

trait Below {
    fn next_u64_below(&mut self, n: u64) -> u64;
}
impl Below for rng::Rng {
    fn next_u64_below(&mut self, n: u64) -> u64 {
        use rand::Rng as _;
        self.next_u64() % n
    }
}
