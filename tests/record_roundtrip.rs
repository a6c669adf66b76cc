//! Recordings read back with Rerun's own decoder: the entities are there, the
//! `step` timeline has one value per frame, and what was logged is exactly the
//! trajectory the simulation produced (as dumped to CSV by the library).

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::Path;
use std::sync::Arc;

use cpsbench::episode::{Dump, RandomActor, Start, run_episode};
use cpsbench::noise::NoiseConfig;
use cpsbench::plant::{Backend, Env, spec};
use cpsbench::record::{self, EpisodeStart, RecordMeta, Recorder};
use rerun::StoreKind;
use rerun::components::{RotationAxisAngle, Scalar, Translation3D};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};

/// Every chunk in an `.rrd` file, with the kind of store it belongs to.
fn decode(path: &Path) -> Vec<(StoreKind, Chunk)> {
    let f = std::fs::File::open(path).unwrap();
    let mut out = Vec::new();
    for msg in DecoderApp::decode_eager(BufReader::new(f)).expect("an .rrd stream") {
        if let LogMsg::ArrowMsg(store, arrow) = msg.expect("decodable message") {
            out.push((store.kind(), Chunk::from_arrow_msg(&arrow).unwrap()));
        }
    }
    out
}

/// (step, value) of a scalar series, over all its chunks.
fn series(chunks: &[(StoreKind, Chunk)], entity: &str) -> BTreeMap<i64, f64> {
    let mut out = BTreeMap::new();
    for (_, c) in chunks.iter().filter(|(k, c)| {
        *k == StoreKind::Recording && c.entity_path().to_string() == entity && !c.is_static()
    }) {
        let steps = c.timelines().get(&"step".into()).unwrap().times_raw();
        let id = rerun::archetypes::Scalars::descriptor_scalars().component;
        for (t, v) in steps.iter().zip(c.iter_component::<Scalar>(id)) {
            out.insert(*t, v[0].0.0);
        }
    }
    out
}

fn csv_rows(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

#[test]
fn a_cartpole_episode_round_trips_through_rerun() {
    let spec = Arc::new(spec::resolve("cartpole").unwrap());
    let noise = NoiseConfig {
        sigma: 0.05,
        ..Default::default()
    };
    let mut env = Env::new(spec.clone(), Backend::Rapier, &noise).unwrap();
    let mut actor = RandomActor::new(cpsbench::rng::stream(3, "random-policy"), 2);
    let mut dump = Dump::new(&env);
    let mut rec = Recorder::new(
        &spec,
        Backend::Rapier,
        &RecordMeta {
            agent: "random".into(),
            seed: 3,
            ..Default::default()
        },
    )
    .unwrap();
    rec.begin_episode(EpisodeStart {
        index: 0,
        seed: 11,
        sigma: 0.05,
        label: "test".into(),
    });
    let init = [0.1, 0.0, 0.05, 0.0];
    let res = run_episode(
        &mut env,
        &mut actor,
        Start::State(&init, 11),
        &mut (&mut dump, &mut rec),
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cartpole.rrd");
    let bytes = rec.save(&file).unwrap();
    assert_eq!(bytes, std::fs::metadata(&file).unwrap().len());

    let (header, rows) = csv_rows(&dump.text);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let frames = res.length + 1;
    assert_eq!(rows.len(), frames);
    assert!(res.length > 3, "the episode should last a few steps");

    let chunks = decode(&file);
    let entities: BTreeSet<String> = chunks
        .iter()
        .filter(|(k, _)| *k == StoreKind::Recording)
        .map(|(_, c)| c.entity_path().to_string())
        .collect();
    for e in [
        "/plant",
        "/plant/rail",
        "/plant/cart",
        "/plant/pole",
        "/plant/joints/slider",
        "/plant/joints/hinge",
        "/state/x/true",
        "/state/x/observed",
        "/state/theta/true",
        "/state/theta_dot/observed",
        "/action",
        "/reward",
        "/return",
        "/log",
    ] {
        assert!(
            entities.contains(e),
            "missing entity {e}; have {entities:?}"
        );
    }
    // The blueprint travels in the same file, with the plant view's bounds.
    assert!(
        chunks.iter().any(|(k, c)| *k == StoreKind::Blueprint
            && c.entity_path().to_string().ends_with("/VisualBounds2D")),
        "no VisualBounds2D in the blueprint"
    );

    // Poses: one row per frame on `step` 0..frames, equal to the dumped state
    // (the cart's x is the slider coordinate, the pole's angle is −θ).
    let mut cart: BTreeMap<i64, f32> = BTreeMap::new();
    let mut pole: BTreeMap<i64, f32> = BTreeMap::new();
    let tr = rerun::archetypes::Transform3D::descriptor_translation().component;
    let rot = rerun::archetypes::Transform3D::descriptor_rotation_axis_angle().component;
    for (_, c) in chunks.iter().filter(|(k, c)| {
        *k == StoreKind::Recording && !c.is_static() && c.entity_path().to_string() == "/plant/cart"
    }) {
        let steps = c.timelines().get(&"step".into()).unwrap().times_raw();
        for (t, v) in steps.iter().zip(c.iter_component::<Translation3D>(tr)) {
            cart.insert(*t, v[0].0.0[0]);
        }
    }
    for (_, c) in chunks.iter().filter(|(k, c)| {
        *k == StoreKind::Recording && !c.is_static() && c.entity_path().to_string() == "/plant/pole"
    }) {
        let steps = c.timelines().get(&"step".into()).unwrap().times_raw();
        for (t, v) in steps.iter().zip(c.iter_component::<RotationAxisAngle>(rot)) {
            pole.insert(*t, v[0].0.angle.radians());
        }
    }
    let distinct: Vec<i64> = cart.keys().copied().collect();
    assert_eq!(distinct, (0..frames as i64).collect::<Vec<_>>());
    assert_eq!(pole.len(), frames);
    for (t, row) in rows.iter().enumerate() {
        let x: f64 = row[col("true_x")].parse().unwrap();
        let theta: f64 = row[col("true_theta")].parse().unwrap();
        let c = f64::from(cart[&(t as i64)]);
        let p = f64::from(pole[&(t as i64)]);
        assert!(
            (c - x).abs() < 1e-5,
            "step {t}: cart at {c}, dump says x = {x}"
        );
        assert!(
            (p + theta).abs() < 1e-5,
            "step {t}: pole at {p}, dump says θ = {theta}"
        );
    }

    // Time series: exactly the dumped values (f64, no rounding), plus the NaN
    // row after the episode that the viewer draws as a gap.
    for (entity, column) in [
        ("/state/x/true", "true_x"),
        ("/state/theta_dot/true", "true_theta_dot"),
        ("/state/x/observed", "obs_x"),
        ("/state/theta/observed", "obs_theta"),
    ] {
        let s = series(&chunks, entity);
        assert_eq!(s.len(), frames + 1, "{entity}");
        for (t, row) in rows.iter().enumerate() {
            let want: f64 = row[col(column)].parse().unwrap();
            assert_eq!(s[&(t as i64)], want, "{entity} at step {t}");
        }
        assert!(s[&(frames as i64)].is_nan(), "{entity}: no gap row");
    }
    // Measurement noise is the gap between true and observed.
    let (xt, xo) = (
        series(&chunks, "/state/x/true"),
        series(&chunks, "/state/x/observed"),
    );
    assert!(xt[&1] != xo[&1]);
    let ret = series(&chunks, "/return");
    assert_eq!(ret[&(res.length as i64)], res.ret);
    let actions = series(&chunks, "/action");
    for (t, row) in rows.iter().enumerate().skip(1) {
        let a: f64 = row[col("action")].parse().unwrap();
        assert_eq!(actions[&(t as i64)], a, "action at step {t}");
    }
    // Every timeline value on `step` across the recording: the frames and the gap.
    let all_steps: BTreeSet<i64> = chunks
        .iter()
        .filter(|(k, c)| *k == StoreKind::Recording && !c.is_static())
        .filter_map(|(_, c)| c.timelines().get(&"step".into()))
        .flat_map(|t| t.times_raw().iter().copied())
        .collect();
    assert_eq!(all_steps.len(), frames + 1);
}

#[test]
fn eval_recordings_replay_exactly_the_scored_episodes() {
    let spec = Arc::new(spec::resolve("cartpole").unwrap());
    let cfg = cpsbench::train::TrainConfig {
        hidden: 8,
        ..Default::default()
    };
    let mut policy =
        cpsbench::train::build_policy(&cfg, &spec, &mut cpsbench::rng::stream(5, "policy-init"))
            .unwrap();
    let seed = 7;
    let setup = cpsbench::eval::EvalSetup {
        spec: spec.clone(),
        backend: Backend::Reference,
        base_noise: NoiseConfig::default(),
        sigma: 0.1,
        sigma_index: 1,
        seed,
        greedy: false,
        hardware: None,
        challenge: String::new(),
    };
    let summary = cpsbench::eval::evaluate(policy.as_mut(), &setup, 12).unwrap();
    let picks = record::best_worst_median(&summary.returns);
    assert!(!picks.is_empty() && picks.len() <= 3);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("eval.rrd");
    let bytes = record::record_eval_episodes(
        &file,
        policy.as_mut(),
        &setup,
        &picks,
        &RecordMeta {
            agent: "classical".into(),
            seed,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(bytes > 0);
    let chunks = decode(&file);
    // The cumulative return just before each gap is that episode's return in the evaluation.
    let ret = series(&chunks, "/return");
    let finals: Vec<f64> = ret
        .iter()
        .zip(ret.iter().skip(1))
        .filter(|(_, (_, next))| next.is_nan())
        .map(|((_, v), _)| *v)
        .collect();
    let want: Vec<f64> = picks.iter().map(|&i| summary.returns[i]).collect();
    assert_eq!(finals, want);
    // Action probabilities are logged for a policy.
    let p0 = series(&chunks, "/action_prob/0");
    let p1 = series(&chunks, "/action_prob/1");
    let (t, v) = p0.iter().next().unwrap();
    assert!((v + p1[t] - 1.0).abs() < 1e-12);
    // The reference backend still draws the plant (through its kinematic world).
    assert!(
        chunks
            .iter()
            .any(|(_, c)| c.entity_path().to_string() == "/plant/pole" && !c.is_static())
    );
}

/// Faults and disturbances show in a recording: the applied actuator level
/// (`actuator/<name>`, here halved by a loss of effectiveness from step 10),
/// the constraint flag, and one disturbance arrow per active force.
#[test]
fn faults_disturbances_and_violations_are_recorded() {
    use cpsbench::noise::parse_inline;
    let spec = Arc::new(spec::resolve("cartpole").unwrap());
    let noise = NoiseConfig {
        faults: vec![
            parse_inline(
                r#"{kind = "loss-of-effectiveness", value = 0.5, onset = 10}"#,
                "f",
            )
            .unwrap(),
        ],
        disturbances: vec![
            parse_inline(
                r#"{kind = "white-noise", body = "pole", force = [0.3, 0.0]}"#,
                "d",
            )
            .unwrap(),
            parse_inline(
                r#"{kind = "step", body = "cart", onset = 5, force = [1.0, 0.0]}"#,
                "d",
            )
            .unwrap(),
        ],
        ..Default::default()
    };
    let mut env = Env::new(spec.clone(), Backend::Rapier, &noise).unwrap();
    let mut actor = RandomActor::new(cpsbench::rng::stream(5, "random-policy"), 2);
    let mut rec = Recorder::new(&spec, Backend::Rapier, &RecordMeta::default()).unwrap();
    let res = run_episode(
        &mut env,
        &mut actor,
        Start::State(&[0.0, 0.0, 0.01, 0.0], 2),
        &mut rec,
    )
    .unwrap();
    assert!(res.length > 12, "{} steps", res.length);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("faults.rrd");
    rec.save(&file).unwrap();
    let chunks = decode(&file);
    let levels = series(&chunks, "/actuator/cart_force");
    for t in 1..=res.length {
        // Row t is the command of step t - 1.
        let want = if t > 10 { 5.0 } else { 10.0 };
        assert_eq!(levels[&(t as i64)].abs(), want, "step {t}");
    }
    let violated = series(&chunks, "/constraint/violated");
    assert_eq!(violated.len(), res.length + 1);
    assert!(
        violated
            .values()
            .all(|v| v.is_nan() || *v == 0.0 || *v == 1.0)
    );
    let arrows: Vec<&Chunk> = chunks
        .iter()
        .filter(|(k, c)| {
            *k == StoreKind::Recording && c.entity_path().to_string() == "/plant/disturbances"
        })
        .map(|(_, c)| c)
        .collect();
    assert!(!arrows.is_empty(), "no disturbance arrows");
    let id = rerun::archetypes::Arrows2D::descriptor_vectors().component;
    let per_frame: Vec<usize> = arrows
        .iter()
        .flat_map(|c| {
            c.iter_component::<rerun::components::Vector2D>(id)
                .map(|v| v.len())
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(per_frame.len(), res.length + 1);
    // Frame 0 is the reset; frames 1..=5 follow steps 0..4 (white noise only), then both.
    assert_eq!(per_frame[0], 0);
    assert!(per_frame[1..=5].iter().all(|n| *n == 1), "{per_frame:?}");
    assert!(per_frame[6..].iter().all(|n| *n == 2), "{per_frame:?}");
}
