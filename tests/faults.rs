//! CPS faults: each test runs a scripted trajectory (actions fixed in advance,
//! so the true trajectory cannot depend on what the sensors report) with one
//! fault switched on, and checks that its effect is exactly its definition in
//! `src/noise.rs` (sensor side, in order: measurement noise v_t and ε_t,
//! quantisation, delay, dropout; actuator side: dropout, then saturation).
//!
//! The plants run on their closed-form reference backends, so trajectories are
//! exact f64 and "the same trajectory" means bit-for-bit equal.

use std::sync::Arc;

use cpsbench::noise::{DropoutFallback, NoiseConfig};
use cpsbench::plant::spec::{self, PlantSpec};
use cpsbench::plant::{Backend, Env};
use cpsbench::rng;

/// One run: observations y_0..y_T (y_0 from reset), true states x_0..x_T,
/// applied actions and actuator levels per step.
#[derive(Debug, Clone, PartialEq)]
struct Run {
    obs: Vec<Vec<f64>>,
    states: Vec<Vec<f64>>,
    applied: Vec<usize>,
    levels: Vec<Vec<f64>>,
}

fn plant(name: &str) -> Arc<PlantSpec> {
    Arc::new(spec::resolve(name).unwrap())
}

/// Runs `actions` from x0 (or the seeded start when `x0` is None) until they
/// run out or the episode ends.
fn run(
    spec: &Arc<PlantSpec>,
    cfg: &NoiseConfig,
    x0: Option<&[f64]>,
    seed: u64,
    actions: &[usize],
) -> Run {
    let mut env = Env::new(spec.clone(), Backend::Reference, cfg).unwrap();
    let y0 = match x0 {
        Some(x) => env.reset_to(x, seed).unwrap(),
        None => env.reset(seed),
    };
    let mut r = Run {
        obs: vec![y0],
        states: vec![env.true_state().to_vec()],
        applied: vec![],
        levels: vec![],
    };
    for &a in actions {
        let st = env.step(a).unwrap();
        r.obs.push(st.obs);
        r.states.push(env.true_state().to_vec());
        r.applied.push(env.last_applied_action());
        r.levels.push(env.last_levels().to_vec());
        if st.terminated || st.truncated {
            break;
        }
    }
    r
}

/// A fixed pseudo-random action script.
fn script(seed: u64, n: usize, choices: &[usize]) -> Vec<usize> {
    let mut r = rng::stream(seed, "fault-script");
    (0..n)
        .map(|_| {
            choices
                [(rng::uniform(&mut r, 0.0, choices.len() as f64) as usize).min(choices.len() - 1)]
        })
        .collect()
}

/// Pendulum (never terminates, 200 steps): x0 swinging, so every observation changes every step.
const PENDULUM_X0: [f64; 2] = [2.0, 0.5];

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, var.sqrt())
}

#[test]
fn sensor_delay_delivers_the_observation_from_k_steps_ago() {
    let spec = plant("pendulum");
    let actions = script(1, 200, &[0, 1, 2]);
    let clean = run(
        &spec,
        &NoiseConfig::default(),
        Some(&PENDULUM_X0),
        0,
        &actions,
    );
    for k in [1, 3, 10] {
        let cfg = NoiseConfig {
            sensor_delay: k,
            ..Default::default()
        };
        let delayed = run(&spec, &cfg, Some(&PENDULUM_X0), 0, &actions);
        // The plant itself is untouched.
        assert_eq!(delayed.states, clean.states);
        assert_eq!(delayed.obs.len(), clean.obs.len());
        for t in 0..delayed.obs.len() {
            // y'_t = y_{t-k}; before k steps have passed, the sensor repeats y_0.
            let want = &clean.obs[t.saturating_sub(k)];
            assert_eq!(&delayed.obs[t], want, "delay {k}, step {t}");
        }
        println!(
            "sensor delay {k}: {} observations, each equal to the noise-free one {k} steps earlier (y_0 for t <= {k})",
            delayed.obs.len()
        );
    }
}

#[test]
fn quantization_rounds_each_dimension_to_its_resolution() {
    let spec = plant("pendulum");
    let actions = script(2, 200, &[0, 1, 2]);
    let clean = run(
        &spec,
        &NoiseConfig::default(),
        Some(&PENDULUM_X0),
        0,
        &actions,
    );
    let res = [0.05, 0.1, 0.25];
    let cfg = NoiseConfig {
        quantization: Some(res.to_vec()),
        ..Default::default()
    };
    let q = run(&spec, &cfg, Some(&PENDULUM_X0), 0, &actions);
    assert_eq!(q.states, clean.states);
    let mut worst = [0.0f64; 3];
    for (t, (yq, y)) in q.obs.iter().zip(&clean.obs).enumerate() {
        for i in 0..3 {
            let k = yq[i] / res[i];
            assert!(
                (k - k.round()).abs() < 1e-9,
                "step {t} dim {i}: {} is not a multiple of {}",
                yq[i],
                res[i]
            );
            let e = (yq[i] - y[i]).abs();
            assert!(e <= res[i] / 2.0 + 1e-12, "step {t} dim {i}: error {e}");
            // And it is the nearest multiple.
            assert_eq!(yq[i], (y[i] / res[i]).round() * res[i]);
            worst[i] = worst[i].max(e);
        }
    }
    println!(
        "quantization {res:?}: every observation a multiple of its resolution, max |y_q - y| = {worst:?} (bound res/2)"
    );
    // One value broadcasts to every dimension.
    let cfg1 = NoiseConfig {
        quantization: Some(vec![0.1]),
        ..Default::default()
    };
    let q1 = run(&spec, &cfg1, Some(&PENDULUM_X0), 0, &actions);
    assert!(
        q1.obs
            .iter()
            .flatten()
            .all(|v| ((v / 0.1) - (v / 0.1).round()).abs() < 1e-9)
    );
}

#[test]
fn sensor_dropout_repeats_the_previous_observation() {
    let spec = plant("pendulum");
    let actions = script(3, 200, &[0, 1, 2]);
    let clean = run(
        &spec,
        &NoiseConfig::default(),
        Some(&PENDULUM_X0),
        0,
        &actions,
    );
    // p = 1: the observation never changes after reset.
    let cfg = NoiseConfig {
        sensor_dropout: 1.0,
        ..Default::default()
    };
    let frozen = run(&spec, &cfg, Some(&PENDULUM_X0), 0, &actions);
    assert_eq!(frozen.states, clean.states);
    assert!(frozen.obs.iter().all(|y| *y == clean.obs[0]));
    // p = 0.3: about 30% of the observations are repeats of the previous
    // delivered one; every other one is the fresh (noise-free) observation.
    let cfg = NoiseConfig {
        sensor_dropout: 0.3,
        ..Default::default()
    };
    let (mut repeats, mut total) = (0usize, 0usize);
    for seed in 0..20 {
        let clean = run(
            &spec,
            &NoiseConfig::default(),
            Some(&PENDULUM_X0),
            seed,
            &actions,
        );
        let d = run(&spec, &cfg, Some(&PENDULUM_X0), seed, &actions);
        assert_eq!(d.states, clean.states);
        assert_eq!(d.obs[0], clean.obs[0]);
        for t in 1..d.obs.len() {
            // The swinging pendulum's fresh observation changes every step.
            assert_ne!(clean.obs[t], clean.obs[t - 1]);
            if d.obs[t] == d.obs[t - 1] {
                repeats += 1;
            } else {
                assert_eq!(d.obs[t], clean.obs[t], "seed {seed} step {t}");
            }
            total += 1;
        }
    }
    let frac = repeats as f64 / total as f64;
    // Binomial std at n = 4000: 0.007.
    println!(
        "sensor dropout p = 0.3: {repeats}/{total} observations repeated = {frac:.3} (p = 1: all {} repeated)",
        frozen.obs.len() - 1
    );
    assert!((frac - 0.3).abs() < 0.03, "fraction {frac}");
}

#[test]
fn actuator_dropout_replaces_the_command_with_the_noop_or_the_last_action() {
    let spec = plant("pendulum");
    let noop = 1;
    assert!(spec.model().actions[noop].levels.iter().all(|u| *u == 0.0));
    // Commands that are never the no-op, so every replacement is visible.
    let actions = script(4, 200, &[0, 2]);
    // p = 1, noop: exactly the zero-action trajectory.
    let cfg = NoiseConfig {
        actuator_dropout: 1.0,
        dropout_fallback: DropoutFallback::Noop,
        ..Default::default()
    };
    let dropped = run(&spec, &cfg, Some(&PENDULUM_X0), 0, &actions);
    let zero = run(
        &spec,
        &NoiseConfig::default(),
        Some(&PENDULUM_X0),
        0,
        &vec![noop; actions.len()],
    );
    assert_eq!(dropped.states, zero.states);
    assert_eq!(dropped.obs, zero.obs);
    assert!(dropped.applied.iter().all(|a| *a == noop));
    // p = 0.3, noop: about 30% of the commands become the no-op, and the
    // trajectory is the one of the applied actions.
    let count = |fallback: DropoutFallback| {
        let cfg = NoiseConfig {
            actuator_dropout: 0.3,
            dropout_fallback: fallback,
            ..Default::default()
        };
        let (mut drops, mut total) = (0usize, 0usize);
        for seed in 0..20 {
            let r = run(&spec, &cfg, Some(&PENDULUM_X0), seed, &actions);
            let mut prev = noop;
            for (t, (&cmd, &app)) in actions.iter().zip(&r.applied).enumerate() {
                if app != cmd {
                    drops += 1;
                    let want = match fallback {
                        DropoutFallback::Noop => noop,
                        // The previously applied action (the no-op before the first step).
                        DropoutFallback::Last => prev,
                    };
                    assert_eq!(app, want, "{fallback:?} seed {seed} step {t}");
                }
                prev = app;
                total += 1;
            }
            // Replaying the applied actions without faults gives the same plant trajectory.
            let replay = run(
                &spec,
                &NoiseConfig::default(),
                Some(&PENDULUM_X0),
                seed,
                &r.applied,
            );
            assert_eq!(r.states, replay.states);
        }
        drops as f64 / total as f64
    };
    let f_noop = count(DropoutFallback::Noop);
    // With `last`, a drop is only visible when the last action differs from
    // the command; the script alternates at random between two actions, so
    // half of the drops are visible.
    let f_last = count(DropoutFallback::Last);
    println!(
        "actuator dropout p = 1 (noop): trajectory == zero-action trajectory; p = 0.3: noop fraction {f_noop:.3}, last: visible fraction {f_last:.3} (expected 0.3 and ~0.15)"
    );
    assert!((f_noop - 0.3).abs() < 0.03, "noop fraction {f_noop}");
    assert!((f_last - 0.15).abs() < 0.03, "last fraction {f_last}");
    // With `last` and p = 1 the first command is replaced by the no-op and
    // every later one by the previous applied action: the no-op forever.
    let cfg = NoiseConfig {
        actuator_dropout: 1.0,
        dropout_fallback: DropoutFallback::Last,
        ..Default::default()
    };
    let held = run(&spec, &cfg, Some(&PENDULUM_X0), 0, &actions);
    assert_eq!(held.states, zero.states);
}

#[test]
fn actuator_dropout_last_holds_the_previous_action() {
    // A script that switches action every step: a dropped command repeats the
    // previous applied action, so runs of equal applied actions appear.
    let spec = plant("pendulum");
    let actions: Vec<usize> = (0..200).map(|t| if t % 2 == 0 { 0 } else { 2 }).collect();
    let cfg = NoiseConfig {
        actuator_dropout: 0.3,
        dropout_fallback: DropoutFallback::Last,
        ..Default::default()
    };
    let r = run(&spec, &cfg, Some(&PENDULUM_X0), 5, &actions);
    let mut held = 0;
    for (t, (w, cmd)) in r.applied.windows(2).zip(&actions[1..]).enumerate() {
        if w[1] != *cmd {
            assert_eq!(w[1], w[0], "step {}", t + 1);
            held += 1;
        }
    }
    println!(
        "actuator dropout (last) p = 0.3 on an alternating script: {held}/200 commands held the previous action"
    );
    assert!((held as f64 / 200.0 - 0.3).abs() < 0.08);
}

#[test]
fn actuator_saturation_clamps_the_levels() {
    let spec = plant("pendulum");
    let actions = script(6, 200, &[0, 1, 2]);
    let cfg = NoiseConfig {
        actuator_saturation: Some(1.0),
        ..Default::default()
    };
    let sat = run(&spec, &cfg, Some(&PENDULUM_X0), 0, &actions);
    // The same plant whose actions are ±1 N m instead of ±2 N m.
    let text = spec
        .text
        .replace("torque = -2.0", "torque = -1.0")
        .replace("torque = 2.0", "torque = 1.0");
    let clamped = Arc::new(PlantSpec::parse(&text, "<pendulum, ±1 N m>").unwrap());
    let levels: Vec<Vec<f64>> = clamped
        .model()
        .actions
        .iter()
        .map(|a| a.levels.clone())
        .collect();
    assert_eq!(levels, [[-1.0], [0.0], [1.0]]);
    let want = run(
        &clamped,
        &NoiseConfig::default(),
        Some(&PENDULUM_X0),
        0,
        &actions,
    );
    assert_eq!(sat.states, want.states);
    assert_eq!(sat.obs, want.obs);
    for (a, l) in actions.iter().zip(&sat.levels) {
        assert_eq!(l[0], spec.model().actions[*a].levels[0].clamp(-1.0, 1.0));
    }
    // A saturation above every level changes nothing.
    let loose = NoiseConfig {
        actuator_saturation: Some(5.0),
        ..Default::default()
    };
    assert_eq!(
        run(&spec, &loose, Some(&PENDULUM_X0), 0, &actions),
        run(
            &spec,
            &NoiseConfig::default(),
            Some(&PENDULUM_X0),
            0,
            &actions
        )
    );
    println!(
        "actuator saturation 1.0: trajectory == the plant with levels clamped to ±1 ({} steps)",
        sat.levels.len()
    );
}

#[test]
fn process_noise_kicks_only_the_rates() {
    // CartPole: state (x, x_dot, theta, theta_dot); process noise on the two rates.
    let spec = plant("cartpole");
    let x0 = [0.01, -0.02, 0.03, 0.04];
    let std = [0.0, 0.05, 0.0, 0.1];
    let cfg = NoiseConfig {
        process_noise: Some(std.to_vec()),
        ..Default::default()
    };
    let clean = run(&spec, &NoiseConfig::default(), Some(&x0), 0, &[1]);
    let mut kicks = [vec![], vec![], vec![], vec![]];
    for seed in 0..4000 {
        let noisy = run(&spec, &cfg, Some(&x0), seed, &[1]);
        assert_eq!(noisy.states[0], clean.states[0]);
        for (i, k) in kicks.iter_mut().enumerate() {
            k.push(noisy.states[1][i] - clean.states[1][i]);
        }
    }
    // Positions are untouched at step 1 (the kick is a velocity impulse).
    assert!(kicks[0].iter().chain(&kicks[2]).all(|d| *d == 0.0));
    for i in [1, 3] {
        let (m, s) = mean_std(&kicks[i]);
        println!(
            "process noise on {}: mean {m:+.4}, std {s:.4} (stated {}) over 4000 seeds",
            spec.state_names()[i],
            std[i]
        );
        // Standard error of the std at n = 4000: 1.1%.
        assert!((s / std[i] - 1.0).abs() < 0.05);
        assert!(m.abs() < 4.0 * std[i] / (4000f64).sqrt());
    }
    // A position component with process noise is refused, naming the state.
    let bad = NoiseConfig {
        process_noise: Some(vec![0.1, 0.0, 0.0, 0.0]),
        ..Default::default()
    };
    let err = Env::new(spec.clone(), Backend::Reference, &bad)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("`x`") && err.contains("not a rate"), "{err}");
}

#[test]
fn measurement_noise_has_the_stated_std_and_leaves_the_state_alone() {
    let spec = plant("cartpole");
    let x0 = [0.0, 0.0, 0.01, 0.0];
    let obs_std = [0.1, 0.2, 0.05, 0.3];
    let sigma = 0.04;
    let actions = script(7, 200, &[0, 1]);
    for (label, cfg, expect) in [
        (
            "per-dimension v_t",
            NoiseConfig {
                obs_noise: Some(obs_std.to_vec()),
                ..Default::default()
            },
            obs_std,
        ),
        (
            "v_t plus the paper's sigma",
            NoiseConfig {
                obs_noise: Some(obs_std.to_vec()),
                sigma,
                ..Default::default()
            },
            obs_std.map(|s: f64| s.hypot(sigma)),
        ),
    ] {
        let mut err = [vec![], vec![], vec![], vec![]];
        for seed in 0..100 {
            let clean = run(&spec, &NoiseConfig::default(), Some(&x0), seed, &actions);
            let noisy = run(&spec, &cfg, Some(&x0), seed, &actions);
            // The plant never sees the sensor noise.
            assert_eq!(noisy.states, clean.states);
            for (y, x) in noisy.obs.iter().zip(&noisy.states) {
                for i in 0..4 {
                    err[i].push(y[i] - x[i]);
                }
            }
        }
        for i in 0..4 {
            let (m, s) = mean_std(&err[i]);
            let n = err[i].len() as f64;
            println!(
                "measurement noise ({label}) on {}: mean {m:+.4}, std {s:.4} (stated {:.4}), n = {n}",
                spec.obs_names()[i],
                expect[i]
            );
            assert!((s / expect[i] - 1.0).abs() < 0.05);
            assert!(m.abs() < 4.0 * expect[i] / n.sqrt());
        }
    }
}

#[test]
fn noise_sources_are_independent_seeded_streams() {
    let spec = plant("cartpole");
    let x0 = [0.0, 0.0, 0.01, 0.0];
    let actions = script(8, 100, &[0, 1]);
    let process = NoiseConfig {
        process_noise: Some(vec![0.0, 0.02, 0.0, 0.02]),
        ..Default::default()
    };
    let both = NoiseConfig {
        obs_noise: Some(vec![0.1]),
        sensor_dropout: 0.2,
        ..process.clone()
    };
    let a = run(&spec, &process, Some(&x0), 3, &actions);
    let b = run(&spec, &both, Some(&x0), 3, &actions);
    // Adding sensor faults does not change the process-noise draws.
    assert_eq!(a.states, b.states);
    // Switching actuator dropout on does not move which observations the
    // sensor drops (the trajectory changes, the repeat pattern does not).
    let repeats = |r: &Run| -> Vec<bool> { r.obs.windows(2).map(|w| w[0] == w[1]).collect() };
    let pendulum = plant("pendulum");
    let swing = script(8, 200, &[0, 2]);
    let sensor = NoiseConfig {
        sensor_dropout: 0.3,
        ..Default::default()
    };
    let sensor_actuator = NoiseConfig {
        actuator_dropout: 0.5,
        ..sensor.clone()
    };
    let s1 = run(&pendulum, &sensor, Some(&PENDULUM_X0), 3, &swing);
    let s2 = run(&pendulum, &sensor_actuator, Some(&PENDULUM_X0), 3, &swing);
    assert_ne!(s1.states, s2.states);
    assert_eq!(repeats(&s1), repeats(&s2));
    // Same seed, same run; another seed, another run.
    assert_eq!(run(&spec, &both, Some(&x0), 3, &actions), b);
    assert_ne!(run(&spec, &both, Some(&x0), 4, &actions).states, b.states);
}

#[test]
fn faults_compose_in_the_documented_order() {
    // Quantisation, then delay, then dropout: a delayed, dropped-out
    // observation is still on the quantisation grid and is always one of the
    // quantised observations of an earlier step.
    let spec = plant("pendulum");
    let actions = script(9, 200, &[0, 1, 2]);
    let quant = NoiseConfig {
        quantization: Some(vec![0.1]),
        ..Default::default()
    };
    let all = NoiseConfig {
        sensor_delay: 2,
        sensor_dropout: 0.3,
        ..quant.clone()
    };
    let q = run(&spec, &quant, Some(&PENDULUM_X0), 0, &actions);
    let f = run(&spec, &all, Some(&PENDULUM_X0), 0, &actions);
    for t in 0..f.obs.len() {
        // Delivered at t: the quantised observation of some step s <= t - 2 (or y_0).
        let found = (0..=t.saturating_sub(2)).any(|s| f.obs[t] == q.obs[s]);
        assert!(found, "step {t}");
    }
}
