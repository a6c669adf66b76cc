//! The fault taxonomy through a real `Env`: one test per fault kind, each
//! checking the kind's exact definition (`src/noise/fault/`) against the same
//! scripted run without the fault. Sensor faults run on the pendulum (never
//! terminates, every reading changes every step); actuator faults on the
//! quadrotor's two thrusters (one targeted, one not). The reference backend
//! makes trajectories exact f64, so "unchanged" means bit-for-bit.

use std::sync::Arc;

use cpsbench::noise::{FaultSpec, NoiseConfig, parse_inline};
use cpsbench::plant::spec::{self, PlantSpec};
use cpsbench::plant::{Backend, Env};
use cpsbench::rng;

struct Run {
    obs: Vec<Vec<f64>>,
    states: Vec<Vec<f64>>,
    levels: Vec<Vec<f64>>,
}

fn plant(name: &str) -> Arc<PlantSpec> {
    Arc::new(spec::resolve(name).unwrap())
}

fn faults(tables: &[&str]) -> NoiseConfig {
    NoiseConfig {
        faults: tables
            .iter()
            .map(|t| parse_inline::<FaultSpec>(t, "fault").unwrap())
            .collect(),
        ..Default::default()
    }
}

fn run(name: &str, backend: Backend, cfg: &NoiseConfig, steps: usize) -> Run {
    let spec = plant(name);
    let mut env = Env::new(spec.clone(), backend, cfg).unwrap();
    let mut r = Run {
        obs: vec![env.reset(3)],
        states: vec![env.true_state().to_vec()],
        levels: vec![],
    };
    let mut s = rng::stream(11, "challenge-script");
    let n = env.num_actions();
    for _ in 0..steps {
        let a = (rng::uniform(&mut s, 0.0, n as f64) as usize).min(n - 1);
        let st = env.step(a).unwrap();
        r.obs.push(st.obs);
        r.states.push(env.true_state().to_vec());
        r.levels.push(env.last_levels().to_vec());
        if st.terminated || st.truncated {
            break;
        }
    }
    r
}

const PENDULUM_STEPS: usize = 60;

/// Pendulum runs with and without `table`; the sensor side never changes the plant.
fn sensor_pair(table: &str) -> (Run, Run) {
    let clean = run(
        "pendulum",
        Backend::Reference,
        &NoiseConfig::default(),
        PENDULUM_STEPS,
    );
    let f = run(
        "pendulum",
        Backend::Reference,
        &faults(&[table]),
        PENDULUM_STEPS,
    );
    assert_eq!(
        f.states, clean.states,
        "{table}: a sensor fault moved the plant"
    );
    (clean, f)
}

/// Index of observation `name` on the pendulum.
fn obs_index(name: &str) -> usize {
    plant("pendulum")
        .obs_names()
        .iter()
        .position(|n| n == name)
        .unwrap()
}

#[test]
fn sensor_bias_adds_b_exactly_from_the_onset_on_its_dimension_only() {
    let d = obs_index("theta_dot");
    let (clean, f) =
        sensor_pair(r#"{kind = "sensor-bias", obs = "theta_dot", value = 0.25, onset = 20}"#);
    for (t, (y, c)) in f.obs.iter().zip(&clean.obs).enumerate() {
        for i in 0..y.len() {
            let want = if i == d && t >= 20 { c[i] + 0.25 } else { c[i] };
            assert_eq!(y[i], want, "t {t}, dim {i}");
        }
    }
}

#[test]
fn sensor_drift_is_a_ramp_from_zero_at_the_onset() {
    let (clean, f) =
        sensor_pair(r#"{kind = "sensor-drift", value = 0.01, onset = 10, duration = 30}"#);
    for (t, (y, c)) in f.obs.iter().zip(&clean.obs).enumerate() {
        let off = if (10..40).contains(&t) {
            0.01 * (t - 10) as f64
        } else {
            0.0
        };
        for i in 0..y.len() {
            assert_eq!(y[i], c[i] + off, "t {t}, dim {i}");
        }
    }
}

#[test]
fn sensor_gain_multiplies_the_reading() {
    let (clean, f) =
        sensor_pair(r#"{kind = "sensor-gain", obs = "theta_dot", value = 1.5, onset = 5}"#);
    let d = obs_index("theta_dot");
    for (t, (y, c)) in f.obs.iter().zip(&clean.obs).enumerate() {
        assert_eq!(y[d], if t >= 5 { c[d] * 1.5 } else { c[d] }, "t {t}");
    }
}

#[test]
fn sensor_noise_has_the_given_std_only_inside_its_window() {
    let (clean, f) = sensor_pair(r#"{kind = "sensor-noise", value = 0.2, onset = 0}"#);
    let mut e = Vec::new();
    for (y, c) in f.obs.iter().zip(&clean.obs) {
        e.extend(y.iter().zip(c).map(|(a, b)| a - b));
    }
    let var = e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64;
    assert!((var.sqrt() - 0.2).abs() < 0.03, "std {}", var.sqrt());
    let (clean, f) = sensor_pair(r#"{kind = "sensor-noise", value = 0.2, onset = 30}"#);
    assert_eq!(f.obs[..30], clean.obs[..30]);
}

#[test]
fn sensor_stuck_holds_the_reading_at_the_onset() {
    let (clean, f) =
        sensor_pair(r#"{kind = "sensor-stuck", obs = "theta_dot", onset = 12, duration = 20}"#);
    let d = obs_index("theta_dot");
    for (t, (y, c)) in f.obs.iter().zip(&clean.obs).enumerate() {
        let want = if (12..32).contains(&t) {
            clean.obs[12][d]
        } else {
            c[d]
        };
        assert_eq!(y[d], want, "t {t}");
    }
    let (_, f) =
        sensor_pair(r#"{kind = "sensor-stuck", obs = "theta_dot", value = 7.0, onset = 12}"#);
    assert!(f.obs[12..].iter().all(|y| y[d] == 7.0));
}

#[test]
fn sensor_dropout_zeroes_or_holds() {
    let (clean, f) =
        sensor_pair(r#"{kind = "sensor-dropout", obs = "theta_dot", onset = 8, duration = 4}"#);
    let d = obs_index("theta_dot");
    for (t, (y, c)) in f.obs.iter().zip(&clean.obs).enumerate() {
        assert_eq!(y[d], if (8..12).contains(&t) { 0.0 } else { c[d] }, "t {t}");
    }
    let (clean, f) = sensor_pair(
        r#"{kind = "sensor-dropout", obs = "theta_dot", onset = 8, duration = 4, fallback = "hold"}"#,
    );
    for (t, (y, c)) in f.obs.iter().zip(&clean.obs).enumerate() {
        assert_eq!(
            y[d],
            if (8..12).contains(&t) {
                clean.obs[7][d]
            } else {
                c[d]
            },
            "t {t}"
        );
    }
}

#[test]
fn intermittent_faults_are_active_on_about_p_of_the_steps_and_reproducible() {
    let table = r#"{kind = "sensor-dropout", obs = "theta_dot", probability = 0.3}"#;
    let (clean, f) = sensor_pair(table);
    let (_, again) = sensor_pair(table);
    assert_eq!(
        f.obs, again.obs,
        "the same seed gives the same intermittency"
    );
    let d = obs_index("theta_dot");
    let hit = f
        .obs
        .iter()
        .zip(&clean.obs)
        .filter(|(y, c)| y[d] == 0.0 && c[d] != 0.0)
        .count();
    let frac = hit as f64 / f.obs.len() as f64;
    assert!(
        (0.15..0.45).contains(&frac),
        "active on {frac} of the steps"
    );
}

#[test]
fn sensor_delay_with_jitter_shows_a_reading_between_its_bounds() {
    let (clean, f) =
        sensor_pair(r#"{kind = "sensor-delay", steps = 2, max_steps = 5, onset = 10}"#);
    assert_eq!(f.obs[..10], clean.obs[..10]);
    let mut lags = std::collections::BTreeSet::new();
    for t in 10..f.obs.len() {
        let lag = (2..=5)
            .find(|k| f.obs[t] == clean.obs[t - k])
            .unwrap_or_else(|| panic!("t {t}: not a reading 2..=5 steps old"));
        lags.insert(lag);
    }
    assert!(lags.len() >= 3, "jitter varies the delay: {lags:?}");
}

#[test]
fn packet_loss_holds_the_whole_last_delivered_observation() {
    let (clean, f) = sensor_pair(r#"{kind = "packet-loss", onset = 15, duration = 5}"#);
    for (t, (y, c)) in f.obs.iter().zip(&clean.obs).enumerate() {
        let want = if (15..20).contains(&t) {
            &clean.obs[14]
        } else {
            c
        };
        assert_eq!(y, want, "t {t}");
    }
}

/// Quadrotor-2d runs (rapier; two thrusters) with and without `table`: the
/// levels reaching the plant, per step.
fn actuator_pair(table: &str) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let clean = run("quadrotor-2d", Backend::Rapier, &NoiseConfig::default(), 40);
    let f = run("quadrotor-2d", Backend::Rapier, &faults(&[table]), 40);
    let n = clean.levels.len().min(f.levels.len());
    (clean.levels[..n].to_vec(), f.levels[..n].to_vec())
}

/// The quadrotor's actuator names and its file's bias per actuator.
fn quad_actuators() -> (Vec<String>, Vec<f64>) {
    let p = plant("quadrotor-2d");
    let m = p.model();
    (
        m.actuators.iter().map(|a| a.name.clone()).collect(),
        m.actuators.iter().map(|a| a.bias).collect(),
    )
}

/// The commanded level before the file's bias: the faults act on it.
fn commanded(levels: &[Vec<f64>], bias: &[f64]) -> Vec<Vec<f64>> {
    levels
        .iter()
        .map(|l| l.iter().zip(bias).map(|(u, b)| u - b).collect())
        .collect()
}

fn check_actuator(table: &str, want: impl Fn(usize, f64, &[Vec<f64>]) -> f64) {
    let (names, bias) = quad_actuators();
    let table = table.replace("ACT", &names[0]);
    let (clean, f) = actuator_pair(&table);
    let (c, g) = (commanded(&clean, &bias), commanded(&f, &bias));
    // Up to the first step the fault changes, both runs saw the same states and
    // so the same scripted commands; compare the targeted actuator there, and
    // the untouched one too.
    for t in 0..c.len().min(30) {
        let w = want(t, c[t][0], &g);
        assert!(
            (g[t][0] - w).abs() < 1e-9,
            "{table}: t {t}: got {}, want {w}",
            g[t][0]
        );
        assert_eq!(g[t][1], c[t][1], "{table}: t {t}: other actuator changed");
    }
}

#[test]
fn each_actuator_fault_has_its_exact_effect_on_the_applied_level() {
    let win = |t: usize| (10..20).contains(&t);
    check_actuator(
        r#"{kind = "loss-of-effectiveness", actuator = "ACT", value = 0.4, onset = 10, duration = 10}"#,
        |t, u, _| if win(t) { u * 0.4 } else { u },
    );
    check_actuator(
        r#"{kind = "lock-in-place", actuator = "ACT", onset = 10, duration = 10}"#,
        |t, u, g| if win(t) { g[9][0] } else { u },
    );
    check_actuator(
        r#"{kind = "hard-over", actuator = "ACT", value = 1.5, onset = 10, duration = 10}"#,
        |t, u, _| if win(t) { 1.5 } else { u },
    );
    check_actuator(
        r#"{kind = "actuator-float", actuator = "ACT", onset = 10, duration = 10}"#,
        |t, u, _| if win(t) { 0.0 } else { u },
    );
    check_actuator(
        r#"{kind = "actuator-dropout", actuator = "ACT", fallback = "hold", onset = 10, duration = 10}"#,
        |t, u, g| if win(t) { g[9][0] } else { u },
    );
    check_actuator(
        r#"{kind = "actuator-saturation", actuator = "ACT", value = 0.1, onset = 10, duration = 10}"#,
        |t, u, _| if win(t) { u.clamp(-0.1, 0.1) } else { u },
    );
    check_actuator(
        r#"{kind = "rate-limit", actuator = "ACT", value = 0.05, onset = 10, duration = 10}"#,
        |t, u, g| {
            if win(t) {
                u.clamp(g[t - 1][0] - 0.05, g[t - 1][0] + 0.05)
            } else {
                u
            }
        },
    );
}

#[test]
fn actuator_delay_applies_the_command_of_k_steps_ago() {
    let (names, bias) = quad_actuators();
    let t = format!(
        r#"{{kind = "actuator-delay", actuator = "{}", steps = 3}}"#,
        names[0]
    );
    let (clean, f) = actuator_pair(&t);
    let (c, g) = (commanded(&clean, &bias), commanded(&f, &bias));
    // The delayed plant drifts from the clean one, but its commands are the
    // script's (the script does not look at the state): compare to the clean
    // commands three steps back, and rest (0) before the first.
    for t in 0..g.len() {
        let want = if t >= 3 { c[t - 3][0] } else { 0.0 };
        assert!((g[t][0] - want).abs() < 1e-9, "t {t}");
    }
}

#[test]
fn unknown_targets_and_late_onsets_are_errors_naming_the_valid_names() {
    let e = |table: &str| {
        Env::new(plant("pendulum"), Backend::Reference, &faults(&[table]))
            .err()
            .unwrap()
            .to_string()
    };
    let m = e(r#"{kind = "sensor-bias", obs = "omega", value = 1.0}"#);
    assert!(m.contains("unknown observation `omega` (valid: "), "{m}");
    let m = e(r#"{kind = "hard-over", actuator = "motor", value = 1.0}"#);
    assert!(m.contains("unknown actuator `motor`"), "{m}");
    let m = e(r#"{kind = "sensor-bias", value = 1.0, onset = 200}"#);
    assert!(m.contains("past the plant's horizon of 200"), "{m}");
    // A delay line longer than an episode would only waste memory.
    let m = e(r#"{kind = "sensor-delay", steps = 1, max_steps = 10000000}"#);
    assert!(m.contains("longer than the plant's horizon of 200"), "{m}");
    let m = e(r#"{kind = "actuator-delay", steps = 201}"#);
    assert!(m.contains("longer than the plant's horizon"), "{m}");
}
