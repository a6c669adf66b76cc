//! The one episode engine: observers see every step with the env's real flags,
//! never change a result, and the actors reproduce what they always did.

use std::sync::Arc;

use cpsbench::episode::{
    self, Actor, ConstantActor, Dump, Episode, NoObserver, Observer, PolicyActor, RandomActor,
    ReadoutStream, ScriptedActor, Start, StepView,
};
use cpsbench::noise::NoiseConfig;
use cpsbench::plant::{Backend, Env, spec};

/// Counts what it sees.
#[derive(Default)]
struct Tally {
    resets: usize,
    steps: Vec<(usize, usize, bool, bool)>,
    ends: Vec<Episode>,
}

impl Observer for Tally {
    fn on_reset(&mut self, env: &mut Env) {
        assert_eq!(env.t(), 0);
        self.resets += 1;
    }
    fn on_step(&mut self, env: &mut Env, s: &StepView) {
        assert_eq!(env.t(), s.t);
        self.steps.push((s.t, s.action, s.terminated, s.truncated));
    }
    fn on_end(&mut self, _env: &mut Env, ep: &Episode) {
        self.ends.push(*ep);
    }
}

fn env(sigma: f64) -> Env {
    let spec = Arc::new(spec::resolve("cartpole").unwrap());
    let noise = NoiseConfig {
        sigma,
        ..Default::default()
    };
    Env::new(spec, Backend::Rapier, &noise).unwrap()
}

#[test]
fn observers_see_every_step_and_the_real_end_flags() {
    let mut e = env(0.0);
    let mut t = Tally::default();
    // Always pushing one way fails quickly: terminated, not truncated.
    let ep = episode::run_episode(&mut e, &mut ConstantActor(1), Start::Seed(3), &mut t).unwrap();
    assert!(ep.terminated && !ep.truncated && !ep.diverged);
    assert_eq!(t.resets, 1);
    assert_eq!(t.steps.len(), ep.length);
    assert_eq!(t.ends, vec![ep]);
    let last = t.steps.last().unwrap();
    assert!(last.2 && !last.3);
    assert!(t.steps[..ep.length - 1].iter().all(|s| !s.2 && !s.3));
    assert!(
        t.steps
            .iter()
            .enumerate()
            .all(|(i, s)| s.0 == i + 1 && s.1 == 1)
    );
}

#[test]
fn a_horizon_ends_an_episode_as_truncated() {
    // A constant push never brings the mountain car up to its goal, so the
    // episode runs into its 200-step horizon.
    let spec = Arc::new(spec::resolve("mountain-car").unwrap());
    let mut e = Env::new(spec, Backend::Rapier, &NoiseConfig::default()).unwrap();
    let mut t = Tally::default();
    let ep = episode::run_episode(&mut e, &mut ConstantActor(1), Start::Seed(0), &mut t).unwrap();
    assert!(ep.truncated && !ep.terminated, "{ep:?}");
    assert_eq!(ep.length, e.spec().horizon());
    assert!(t.steps.last().unwrap().3);
}

#[test]
fn observers_never_change_results() {
    let run = |watch: bool| {
        let mut e = env(0.05);
        let mut actor = RandomActor::new(cpsbench::rng::stream(9, "random-policy"), 2);
        let mut dump = Dump::new(&e);
        let mut out = Vec::new();
        for k in 0..5u64 {
            let seed = episode::episode_seed(1, k);
            let ep = if watch {
                episode::run_episode(&mut e, &mut actor, Start::Seed(seed), &mut dump).unwrap()
            } else {
                episode::run_episode(&mut e, &mut actor, Start::Seed(seed), &mut NoObserver)
                    .unwrap()
            };
            out.push((ep, e.obs().to_vec()));
        }
        (out, dump.text)
    };
    let (a, text) = run(true);
    let (b, _) = run(false);
    assert_eq!(a, b);
    let frames: usize = a.iter().map(|(ep, _)| ep.length + 1).sum();
    assert_eq!(
        text.lines().count(),
        frames + 1,
        "one row per frame plus the header"
    );
}

#[test]
fn a_scripted_actor_repeats_its_last_action_and_rejects_an_empty_script() {
    let mut s = ScriptedActor::new(vec![0, 1]).unwrap();
    let acts: Vec<usize> = (0..4).map(|t| s.act(&[], t).unwrap()).collect();
    assert_eq!(acts, vec![0, 1, 1, 1]);
    assert!(ScriptedActor::new(vec![]).is_err());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.txt");
    std::fs::write(&p, "# comment\n0\n\n1 # push right\n").unwrap();
    let s = ScriptedActor::from_file(p.to_str().unwrap(), 2).unwrap();
    drop(s);
    std::fs::write(&p, "2\n").unwrap();
    let e = ScriptedActor::from_file(p.to_str().unwrap(), 2)
        .err()
        .unwrap();
    assert!(
        e.to_string().contains(":1: action 2 is out of range"),
        "{e}"
    );
}

#[test]
fn a_policy_actor_is_reproducible_and_greedy_takes_the_argmax() {
    let spec = Arc::new(spec::resolve("cartpole").unwrap());
    let cfg = cpsbench::train::TrainConfig {
        hidden: 8,
        ..Default::default()
    };
    let mut policy =
        cpsbench::train::build_policy(&cfg, &spec, &mut cpsbench::rng::stream(2, "init")).unwrap();
    let mut run = |greedy: bool| {
        let mut e = env(0.0);
        let mut actor = PolicyActor::new(
            policy.as_mut(),
            cpsbench::rng::stream(4, "a"),
            ReadoutStream::Own(cpsbench::rng::stream(4, "r")),
            greedy,
        );
        let mut t = Tally::default();
        let ep = episode::run_episode(&mut e, &mut actor, Start::Seed(5), &mut t).unwrap();
        let probs = actor.probs().to_vec();
        (ep, t.steps, probs)
    };
    let a = run(false);
    assert_eq!(a, run(false));
    let g = run(true);
    assert_eq!(g.2.len(), 2);
    assert!((g.2.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let last_action = g.1.last().unwrap().1;
    assert_eq!(last_action, cpsbench::policy::argmax(&g.2));
}

#[test]
fn an_out_of_range_action_is_an_error_not_a_panic() {
    let mut e = env(0.0);
    let err = episode::run_episode(
        &mut e,
        &mut ConstantActor(7),
        Start::Seed(0),
        &mut NoObserver,
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("action 7 is out of range"),
        "{err}"
    );
    let err = episode::run_episode(
        &mut e,
        &mut ConstantActor(0),
        Start::State(&[0.0, 0.0], 0),
        &mut NoObserver,
    )
    .unwrap_err();
    assert!(err.to_string().contains("expected 4 values"), "{err}");
}
