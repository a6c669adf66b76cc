//! Disturbances and model mismatch through the physics:
//!
//! - an impulse J on the pole changes the pole's generalised momentum p_θ by
//!   J's moment about the hinge, and the cart-pole's p_x by J_x, within the
//!   (f32) solver's tolerance; a step force on the cart is exactly an
//!   actuator force of the same size; every kind's time profile is exact;
//! - every perturbation kind on the rapier backend is exactly the plant file
//!   edited by hand the same way, and on the reference backend it replays
//!   Gymnasium's CartPole-v1 with the same parameters to 1e-6 (fixture from
//!   `tests/fixtures/gymnasium/generate_perturbed.py`).

mod common;
use common::{floats, gym_fixture};

use std::sync::Arc;

use cpsbench::noise::perturbation::PerturbSpec;
use cpsbench::noise::{DisturbSpec, NoiseConfig, parse_inline};
use cpsbench::plant::spec::{self, PlantSpec};
use cpsbench::plant::{Backend, Env};

fn cartpole() -> Arc<PlantSpec> {
    Arc::new(spec::resolve("cartpole").unwrap())
}

fn disturbed(tables: &[&str]) -> NoiseConfig {
    NoiseConfig {
        disturbances: tables
            .iter()
            .map(|t| parse_inline::<DisturbSpec>(t, "d").unwrap())
            .collect(),
        ..Default::default()
    }
}

fn perturbed(tables: &[&str]) -> NoiseConfig {
    NoiseConfig {
        perturbations: tables
            .iter()
            .map(|t| parse_inline::<PerturbSpec>(t, "p").unwrap())
            .collect(),
        ..Default::default()
    }
}

/// State after one step from rest, pushing right, with gravity switched off
/// (a perturbation) so that only the impulse and the cart force act.
fn one_step(cfg: &NoiseConfig) -> Vec<f64> {
    let mut cfg = cfg.clone();
    cfg.perturbations = perturbed(&[r#"{param = "gravity", value = 0.0}"#]).perturbations;
    let mut env = Env::new(cartpole(), Backend::Rapier, &cfg).unwrap();
    env.reset_to(&[0.0, 0.0, 0.0, 0.0], 0).unwrap();
    env.step(1).unwrap();
    env.true_state().to_vec()
}

/// (p_x, p_θ) of the cart-pole at state s = (x, ẋ, θ, θ̇), θ clockwise:
/// p_x = (M + m) ẋ + m l cos θ θ̇,  p_θ = m l cos θ ẋ + (I + m l²) θ̇.
fn momenta(s: &[f64]) -> (f64, f64) {
    let (big_m, m, l, i) = (1.0, 0.1, 0.5, 0.008333333333333333);
    let c = s[2].cos();
    (
        (big_m + m) * s[1] + m * l * c * s[3],
        m * l * c * s[1] + (i + m * l * l) * s[3],
    )
}

#[test]
fn an_impulse_on_the_pole_changes_its_generalised_momentum_by_its_moment_about_the_hinge() {
    let clean = momenta(&one_step(&NoiseConfig::default()));
    // (point on the pole in its frame, distance above the hinge)
    for (point, arm) in [
        (None, 0.5),
        (Some([0.0, 0.5]), 1.0),
        (Some([0.0, -0.25]), 0.25),
    ] {
        let j = 0.05;
        let table = match point {
            None => format!(r#"{{kind = "impulse", body = "pole", at = 0, impulse = [{j}, 0.0]}}"#),
            Some(p) => format!(
                r#"{{kind = "impulse", body = "pole", at = 0, impulse = [{j}, 0.0], point = [{}, {}]}}"#,
                p[0], p[1]
            ),
        };
        let hit = momenta(&one_step(&disturbed(&[&table])));
        // A push towards +x above the hinge turns the pole clockwise: +θ.
        let (want_px, want_pt) = (j, arm * j);
        let (dpx, dpt) = (hit.0 - clean.0, hit.1 - clean.1);
        println!(
            "impulse {j} N·s at {arm} m above the hinge: Δp_x {dpx:.6} (want {want_px}), Δp_θ {dpt:.6} (want {want_pt})"
        );
        assert!(
            (dpx - want_px).abs() < 1e-3 * want_px,
            "Δp_x {dpx} vs {want_px}"
        );
        assert!(
            (dpt - want_pt).abs() < 1e-3 * want_pt,
            "Δp_θ {dpt} vs {want_pt}"
        );
    }
}

#[test]
fn a_step_force_on_the_cart_is_exactly_an_actuator_force_of_that_size() {
    let run = |spec: Arc<PlantSpec>, cfg: &NoiseConfig| {
        let mut env = Env::new(spec, Backend::Rapier, cfg).unwrap();
        env.reset_to(&[0.0, 0.0, 0.01, 0.0], 0).unwrap();
        let mut out = Vec::new();
        for t in 0..40 {
            let st = env.step((t / 2) % 2).unwrap();
            out.push(env.true_state().to_vec());
            if st.terminated {
                break;
            }
        }
        out
    };
    let pushed = run(
        cartpole(),
        &disturbed(&[r#"{kind = "step", body = "cart", force = [2.5, 0.0]}"#]),
    );
    assert!(pushed.len() >= 10, "{} steps", pushed.len());
    // The same 2.5 N folded into the file's two pushes.
    let shifted = edited(&[
        (
            "levels = { cart_force = -10.0 }",
            "levels = { cart_force = -7.5 }",
        ),
        (
            "levels = { cart_force = 10.0 }",
            "levels = { cart_force = 12.5 }",
        ),
    ]);
    assert_eq!(pushed, run(shifted, &NoiseConfig::default()));
}

#[test]
fn each_disturbance_kind_has_its_exact_time_profile() {
    // The pendulum never terminates: every step of a long run is seen.
    let pendulum = Arc::new(spec::resolve("pendulum").unwrap());
    let wrenches = |table: &str, steps: usize| {
        let mut env = Env::new(pendulum.clone(), Backend::Rapier, &disturbed(&[table])).unwrap();
        env.set_horizon(steps).unwrap();
        env.reset(4);
        let mut out = Vec::new();
        for _ in 0..steps {
            env.step(0).unwrap();
            out.push(env.last_wrenches().to_vec());
        }
        out
    };
    let imp = wrenches(
        r#"{kind = "impulse", body = "rod", at = 3, angular_impulse = 0.01}"#,
        6,
    );
    for (t, w) in imp.iter().enumerate() {
        assert_eq!(w.len(), usize::from(t == 3), "t {t}");
    }
    assert_eq!(imp[3][0].torque, 0.01 / 0.05);
    let per = wrenches(
        r#"{kind = "periodic", body = "rod", force = [1.0, 0.0], frequency = 2.0, phase = 0.5, onset = 2}"#,
        10,
    );
    for (t, w) in per.iter().enumerate().skip(2) {
        let want = (2.0 * std::f64::consts::PI * 2.0 * t as f64 * 0.05 + 0.5).sin();
        assert!((w[0].force[0] - want).abs() < 1e-12, "t {t}");
    }
    let wn = wrenches(
        r#"{kind = "white-noise", body = "rod", torque = 0.3}"#,
        2000,
    );
    let tq: Vec<f64> = wn.iter().map(|w| w[0].torque).collect();
    let sd = (tq.iter().map(|x| x * x).sum::<f64>() / tq.len() as f64).sqrt();
    assert!((sd - 0.3).abs() < 0.02, "white-noise std {sd}");
    assert_eq!(
        tq,
        wrenches(
            r#"{kind = "white-noise", body = "rod", torque = 0.3}"#,
            2000
        )
        .iter()
        .map(|w| w[0].torque)
        .collect::<Vec<_>>(),
        "reproducible per seed"
    );
    let e = Env::new(
        cartpole(),
        Backend::Reference,
        &disturbed(&[r#"{kind = "step", body = "cart", force = [1.0, 0.0]}"#]),
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("reference backend"), "{e}");
}

/// A 200-step scripted rapier run of `spec` under `cfg`.
fn trajectory(spec: Arc<PlantSpec>, cfg: &NoiseConfig, seed: u64) -> Vec<Vec<f64>> {
    let mut env = Env::new(spec, Backend::Rapier, cfg).unwrap();
    env.reset(seed);
    let mut out = vec![env.true_state().to_vec()];
    for t in 0..200 {
        let st = env.step((t / 7) % 2).unwrap();
        out.push(env.true_state().to_vec());
        if st.terminated || st.truncated {
            break;
        }
    }
    out
}

/// The cartpole file with `edits` (from, to) applied to its text.
fn edited(edits: &[(&str, &str)]) -> Arc<PlantSpec> {
    let mut text = cartpole().text.clone();
    for (from, to) in edits {
        assert!(text.contains(from), "cartpole.toml has no `{from}`");
        text = text.replacen(from, to, 1);
    }
    Arc::new(PlantSpec::parse(&text, "edited cartpole.toml").unwrap())
}

#[test]
fn every_perturbation_kind_is_the_plant_file_edited_the_same_way() {
    let none = NoiseConfig::default();
    let cases: Vec<(&str, Vec<(&str, &str)>)> = vec![
        (
            r#"{param = "bodies.pole.mass", value = 0.3}"#,
            vec![(
                "mass = 0.1\ninertia = 0.008333333333333333",
                "mass = 0.3\ninertia = 0.025",
            )],
        ),
        (
            r#"{param = "bodies.pole.scale", value = 1.5}"#,
            vec![
                ("inertia = 0.008333333333333333", "inertia = 0.01875"),
                (
                    "half_height = 0.5, radius = 0.025",
                    "half_height = 0.75, radius = 0.037500000000000006",
                ),
                ("anchor_child = [0.0, -0.5]", "anchor_child = [0.0, -0.75]"),
            ],
        ),
        (
            r#"{param = "gravity", value = 5.0}"#,
            vec![("gravity = [0.0, -9.8]", "gravity = [0.0, -5.0]")],
        ),
        (
            r#"{param = "joints.hinge.damping", value = 0.02}"#,
            vec![(
                "anchor_child = [0.0, -0.5]",
                "anchor_child = [0.0, -0.5]\ndamping = 0.02",
            )],
        ),
        (
            r#"{param = "actuators.cart_force.strength", value = 0.5}"#,
            vec![
                (
                    "levels = { cart_force = -10.0 }",
                    "levels = { cart_force = -5.0 }",
                ),
                (
                    "levels = { cart_force = 10.0 }",
                    "levels = { cart_force = 5.0 }",
                ),
            ],
        ),
    ];
    for (table, edits) in cases {
        let p = trajectory(cartpole(), &perturbed(&[table]), 9);
        let base = trajectory(cartpole(), &none, 9);
        let e = trajectory(edited(&edits), &none, 9);
        assert_ne!(p, base, "{table} changed nothing");
        let worst = p
            .iter()
            .flatten()
            .zip(e.iter().flatten())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert_eq!(p.len(), e.len(), "{table}");
        assert!(
            worst < 1e-6,
            "{table}: differs from the edited file by {worst}"
        );
    }
}

#[test]
fn a_per_episode_draw_is_a_function_of_the_seed_and_stays_in_bounds() {
    let cfg =
        perturbed(&[r#"{param = "bodies.pole.mass", dist = "uniform", low = 0.05, high = 0.3}"#]);
    let mut env = Env::new(cartpole(), Backend::Rapier, &cfg).unwrap();
    let mut masses = Vec::new();
    for seed in 0..20 {
        env.reset(seed);
        let m = env.episode_model().bodies[2].mass;
        assert!((0.05..0.3).contains(&m), "{m}");
        masses.push(m);
    }
    env.reset(3);
    assert_eq!(env.episode_model().bodies[2].mass, masses[3]);
    masses.sort_by(f64::total_cmp);
    masses.dedup();
    assert_eq!(masses.len(), 20);
    // The episode equals a fixed perturbation with the drawn value.
    env.reset(5);
    let m5 = env.episode_model().bodies[2].mass;
    let drawn = trajectory(cartpole(), &cfg, 5);
    let fixed = trajectory(
        cartpole(),
        &perturbed(&[&format!(
            r#"{{param = "bodies.pole.mass", value = {m5:?}}}"#
        )]),
        5,
    );
    assert_eq!(drawn, fixed);
}

#[test]
fn bad_perturbations_name_the_valid_parameters() {
    let e = |t: &str, b: Backend| {
        Env::new(cartpole(), b, &perturbed(&[t]))
            .err()
            .unwrap()
            .to_string()
    };
    let m = e(
        r#"{param = "bodies.pole.length", value = 1.0}"#,
        Backend::Rapier,
    );
    assert!(
        m.contains("unknown parameter `bodies.pole.length`") && m.contains("bodies.pole.scale"),
        "{m}"
    );
    assert!(
        e(
            r#"{param = "bodies.rail.mass", value = 1.0}"#,
            Backend::Rapier
        )
        .contains("fixed")
    );
    assert!(
        e(
            r#"{param = "bodies.pole.mass", value = -1.0}"#,
            Backend::Rapier
        )
        .contains("> 0")
    );
    assert!(e(r#"{param = "gravity", value = -1.0}"#, Backend::Rapier).contains("≥ 0"));
    assert!(
        e(
            r#"{param = "joints.hinge.damping", value = 0.1}"#,
            Backend::Reference
        )
        .contains("reference backend")
    );
}

/// Gymnasium's CartPole-v1 with changed parameters, replayed by the
/// reference backend under the equivalent perturbations. Two checks: every
/// recorded transition, restarted from Gymnasium's own state, lands on
/// Gymnasium's next state (the one-step map, to 1e-12) with the same flags;
/// and the short (random-action) episodes replay whole to 1e-6. A 500-step
/// balancing episode is chaotic: a last-bit difference of `cos` between libm
/// and numpy grows ~8% per step there, so its whole-trajectory error is
/// reported, not bounded.
#[test]
fn perturbed_reference_backend_replays_gymnasium_with_the_same_parameters() {
    let fx = gym_fixture("cartpole_v1_perturbed.json");
    let cases = fx["cases"].as_array().unwrap();
    assert!(cases.len() >= 20);
    let (mut one_step, mut whole, mut long_whole): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut steps = 0;
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let tables: Vec<&str> = case["perturb"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_str().unwrap())
            .collect();
        let cfg = perturbed(&tables);
        let actions: Vec<usize> = case["actions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_u64().unwrap() as usize)
            .collect();
        let recs = case["steps"].as_array().unwrap();
        // One-step map from Gymnasium's own states.
        let mut env = Env::new(cartpole(), Backend::Reference, &cfg).unwrap();
        let mut prev = floats(&case["init_state"]);
        for (a, want) in actions.iter().zip(recs) {
            env.reset_to(&prev, 0).unwrap();
            let st = env.step(*a).unwrap();
            let next = floats(&want["state"]);
            for (g, w) in env.true_state().iter().zip(&next) {
                one_step = one_step.max((g - w).abs());
            }
            assert_eq!(
                st.terminated,
                want["terminated"].as_bool().unwrap(),
                "{name}"
            );
            prev = next;
            steps += 1;
        }
        // The whole episode from the start.
        let mut env = Env::new(cartpole(), Backend::Reference, &cfg).unwrap();
        env.reset_to(&floats(&case["init_state"]), 0).unwrap();
        let mut worst: f64 = 0.0;
        for (a, want) in actions.iter().zip(recs) {
            let st = env.step(*a).unwrap();
            for (g, w) in env.true_state().iter().zip(floats(&want["state"])) {
                worst = worst.max((g - w).abs());
            }
            if st.terminated || st.truncated {
                break;
            }
        }
        if recs.len() >= 500 {
            long_whole = long_whole.max(worst);
        } else {
            whole = whole.max(worst);
        }
    }
    println!(
        "perturbed CartPole-v1: {} cases, {steps} transitions; one-step worst |Δstate| {one_step:.3e}; \
         whole short episodes {whole:.3e}; whole 500-step balancing episodes {long_whole:.3e}",
        cases.len()
    );
    assert!(one_step < 1e-12, "one-step {one_step}");
    assert!(whole < 1e-6, "whole episodes {whole}");
}

#[test]
fn schedules_move_the_parameter_from_episode_to_episode_of_one_env() {
    let cfg =
        perturbed(&[r#"{param = "gravity", dist = "drift", start = 9.8, rate = -0.2, low = 9.0}"#]);
    let mut env = Env::new(cartpole(), Backend::Reference, &cfg).unwrap();
    let mut g = Vec::new();
    for e in 0..6 {
        // Whatever the episode seeds, the schedule follows the episode count.
        env.reset(100 + 7 * e);
        g.push(-env.episode_model().gravity[1]);
    }
    let want = [9.8, 9.6, 9.4, 9.2, 9.0, 9.0];
    for (a, b) in g.iter().zip(want) {
        assert!((a - b).abs() < 1e-12, "{g:?}");
    }
    // The reference backend integrates with the scheduled gravity: a pole
    // released from rest at the same tilt falls faster under more gravity.
    let fall = |e: usize| {
        let mut env = Env::new(cartpole(), Backend::Reference, &cfg).unwrap();
        for _ in 0..e {
            env.reset(0);
        }
        env.reset_to(&[0.0, 0.0, 0.1, 0.0], 0).unwrap();
        env.step(0).unwrap();
        env.step(1).unwrap();
        env.true_state()[3]
    };
    assert!(fall(0) > fall(3), "θ̇ {} vs {}", fall(0), fall(3));
}

#[test]
fn a_friction_perturbation_is_the_ball_beam_file_edited() {
    let bb = Arc::new(spec::resolve("ball-beam").unwrap());
    let text = bb.text.clone();
    let (head, tail) = text.split_once("name = \"ball\"").unwrap();
    let edited = format!(
        "{head}name = \"ball\"{}",
        tail.replacen("friction = 1.0", "friction = 0.05", 1)
    );
    let edited = Arc::new(PlantSpec::parse(&edited, "ball-beam, slippery ball").unwrap());
    let cfg = perturbed(&[r#"{param = "bodies.ball.friction", value = 0.05}"#]);
    let p = trajectory(bb.clone(), &cfg, 4);
    let e = trajectory(edited, &NoiseConfig::default(), 4);
    let base = trajectory(bb, &NoiseConfig::default(), 4);
    assert_eq!(p, e);
    assert_ne!(p, base, "a slippery ball rolls differently");
}
