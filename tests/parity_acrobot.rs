//! Acrobot-v1 parity.
//!
//! (a) The reference backend (Gymnasium's "book" dynamics, one RK4 step of
//!     0.2 s, wrap and clip) replays Gymnasium's own trajectories
//!     (`tests/fixtures/gymnasium/acrobot_v1.json`) to 1e-6, rewards and flags
//!     included.
//! (b) The rapier backend tracks the exact ODE (RK4 at a 1 ms step) at least
//!     as closely as Gymnasium's own RK4 at dt = 0.2 does; both are printed.

mod common;
use common::{floats, gym_fixture};

use std::sync::Arc;

use cpsbench::plant::rapier::RapierPlant;
use cpsbench::plant::reference::Acrobot;
use cpsbench::plant::{Backend, Dynamics, Env, spec, wrap_angle};
use cpsbench::rng;

#[test]
fn reference_backend_reproduces_gymnasium_trajectories() {
    let fx = gym_fixture("acrobot_v1.json");
    let spec = Arc::new(spec::resolve("acrobot").unwrap());
    let mut env = Env::new(spec, Backend::Reference, &Default::default()).unwrap();
    let cases = fx["cases"].as_array().unwrap();
    assert!(cases.len() >= 12, "fixture has {} cases", cases.len());
    let (mut worst, mut worst_obs): (f64, f64) = (0.0, 0.0);
    let (mut steps_checked, mut terminated_cases, mut truncated_cases) = (0, 0, 0);
    for case in cases {
        let name = case["name"].as_str().unwrap();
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
                    "{name} step {t} state {i}: {got} vs gymnasium {exp}"
                );
            }
            for (i, (got, exp)) in st.obs.iter().zip(floats(&want["obs"])).enumerate() {
                // Gymnasium returns float32 observations.
                let e = (*got as f32 - exp as f32).abs() as f64;
                worst_obs = worst_obs.max(e);
                assert!(
                    e <= 1e-6 + 1e-6 * exp.abs(),
                    "{name} step {t} obs {i}: {got} vs gymnasium {exp}"
                );
            }
            assert_eq!(
                st.reward,
                want["reward"].as_f64().unwrap(),
                "{name} step {t}"
            );
            assert_eq!(
                st.terminated,
                want["terminated"].as_bool().unwrap(),
                "{name} step {t}"
            );
            assert_eq!(
                st.truncated,
                want["truncated"].as_bool().unwrap(),
                "{name} step {t}"
            );
            steps_checked += 1;
            terminated_cases += usize::from(st.terminated);
            truncated_cases += usize::from(st.truncated);
        }
    }
    assert!(terminated_cases >= 2, "fixture should include terminations");
    assert!(
        truncated_cases >= 1,
        "fixture should include a case reaching the 500-step horizon"
    );
    println!(
        "reference vs Gymnasium: {} cases, {steps_checked} steps ({terminated_cases} terminations, {truncated_cases} truncations), max |state error| = {worst:.3e}, max |obs error| (f32) = {worst_obs:.3e}",
        cases.len()
    );
}

/// The error of an angle or a rate: angles are compared modulo 2π.
fn diff(i: usize, a: f64, b: f64) -> f64 {
    if i < 2 {
        wrap_angle(a - b).abs()
    } else {
        (a - b).abs()
    }
}

#[test]
fn rapier_backend_tracks_the_ode() {
    let spec = spec::resolve("acrobot").unwrap();
    let model = Acrobot::from_spec(&spec).unwrap();
    let dt = spec.dt();
    let mut gym = Acrobot::from_spec(&spec).unwrap();
    let mut rapier = RapierPlant::build(&spec).unwrap();
    let mut r = rng::stream(2024, "parity-ode");
    let (mut err_gym, mut err_rapier) = ([0.0f64; 4], [0.0f64; 4]);
    let (mut sq_gym, mut sq_rapier, mut count) = (0.0, 0.0, 0usize);
    for _case in 0..12 {
        let s0: [f64; 4] = std::array::from_fn(|_| rng::uniform(&mut r, -0.1, 0.1));
        let mut exact = s0;
        gym.set_state(&s0);
        Dynamics::set_state(&mut rapier, &s0);
        for _t in 0..50 {
            let a = (rng::uniform(&mut r, 0.0, 3.0) as usize).min(2);
            let levels = [spec.model().actions[a].levels[0]];
            // The exact flow over one control step: RK4 at 1 ms, then the same
            // velocity clip both backends apply after their step.
            for _ in 0..200 {
                exact = model.rk4(exact, levels[0], dt / 200.0);
            }
            exact[2] = exact[2].clamp(-model.max_vel[0], model.max_vel[0]);
            exact[3] = exact[3].clamp(-model.max_vel[1], model.max_vel[1]);
            gym.step(&levels);
            Dynamics::step(&mut rapier, &levels);
            let (mut sg, mut sr) = ([0.0; 4], [0.0; 4]);
            gym.state(&mut sg);
            Dynamics::state(&rapier, &mut sr);
            for i in 0..4 {
                let (eg, er) = (diff(i, sg[i], exact[i]), diff(i, sr[i], exact[i]));
                err_gym[i] = err_gym[i].max(eg);
                err_rapier[i] = err_rapier[i].max(er);
                sq_gym += eg * eg;
                sq_rapier += er * er;
                count += 1;
            }
        }
    }
    let rms_g = (sq_gym / count as f64).sqrt();
    let rms_r = (sq_rapier / count as f64).sqrt();
    println!(
        "max |error| vs the exact ODE over 12 starts x 50 steps, per state (theta1, theta2, theta1_dot, theta2_dot):"
    );
    println!(
        "  Gymnasium RK4 at dt 0.2:            {:?}  rms {rms_g:.3e}",
        err_gym.map(|e| format!("{e:.3e}"))
    );
    println!(
        "  rapier backend ({:>2} substeps, f32): {:?}  rms {rms_r:.3e}",
        spec.model().substeps,
        err_rapier.map(|e| format!("{e:.3e}"))
    );
    // Semi-implicit Euler is first order: at 40 substeps (h = 5 ms) it beats
    // Gymnasium's single fourth-order step of 0.2 s on every state.
    for i in 0..4 {
        assert!(
            err_rapier[i] <= err_gym[i],
            "state {i}: rapier {} > Gymnasium RK4 {}",
            err_rapier[i],
            err_gym[i]
        );
    }
    assert!(rms_r <= rms_g);
}
