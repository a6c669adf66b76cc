//! Lock-step evaluation and shared rapier worlds change nothing but speed:
//! every plant's evaluation summary is bit-for-bit the same at every batch
//! size, and a copy of a plant in a shared world runs bit-for-bit the
//! trajectory the plant runs in its own world.

use std::sync::Arc;

use cpsbench::eval::{EvalSetup, evaluate_batched};
use cpsbench::noise::NoiseConfig;
use cpsbench::plant::rapier::SharedWorld;
use cpsbench::plant::spec;
use cpsbench::plant::{Backend, Env, EnvBatch, PlantSpec};
use cpsbench::rng;
use cpsbench::train::{AgentKind, TrainConfig, build_policy};

/// The plant's hardest level without model mismatch (which rebuilds the plant
/// every episode, so it never shares a world), plus σ: faults, process noise,
/// dropouts and (on rapier) disturbances all act.
fn hard_noise(spec: &PlantSpec, backend: Backend) -> NoiseConfig {
    let mut n = spec
        .model()
        .levels
        .iter()
        .find(|(name, _)| name == "hard")
        .map(|(_, n)| n.clone())
        .unwrap_or_default();
    n.perturbations.clear();
    if backend == Backend::Reference {
        n.disturbances.clear();
    }
    n.sigma = 0.05;
    n
}

fn setup(spec: &Arc<PlantSpec>, backend: Backend, noise: NoiseConfig) -> EvalSetup {
    EvalSetup {
        spec: spec.clone(),
        backend,
        base_noise: noise,
        sigma: 0.05,
        sigma_index: 2,
        seed: 11,
        greedy: false,
        hardware: None,
        challenge: String::new(),
    }
}

/// `n` envs of `spec` in one shared world, and `n` envs with a world each.
fn shared_and_alone(spec: &Arc<PlantSpec>, noise: &NoiseConfig, n: usize) -> (EnvBatch, Vec<Env>) {
    let batch = EnvBatch::new(spec.clone(), Backend::Rapier, noise, n).unwrap();
    assert!(batch.is_shared(), "{}", spec.name());
    let alone = (0..n)
        .map(|_| Env::new(spec.clone(), Backend::Rapier, noise).unwrap())
        .collect();
    (batch, alone)
}

fn builtin_specs() -> Vec<Arc<PlantSpec>> {
    spec::builtin()
        .iter()
        .map(|(name, _)| Arc::new(spec::resolve(name).unwrap()))
        .collect()
}

#[test]
fn every_plant_evaluates_identically_at_every_batch_size() {
    let mut shared = 0;
    for spec in builtin_specs() {
        for backend in [Backend::Rapier, Backend::Reference] {
            let noise = hard_noise(&spec, backend);
            if Env::new(spec.clone(), backend, &noise).is_err() {
                continue; // no reference model for this plant
            }
            let cfg = TrainConfig {
                hidden: 8,
                ..Default::default()
            };
            let mut policy = build_policy(&cfg, &spec, &mut rng::stream(3, "policy-init")).unwrap();
            let s = setup(&spec, backend, noise.clone());
            let alone = evaluate_batched(policy.as_mut(), &s, 21, 1).unwrap();
            for batch in [2, 7, 16, 40] {
                let b = evaluate_batched(policy.as_mut(), &s, 21, batch).unwrap();
                assert_eq!(
                    alone,
                    b,
                    "{} on {backend:?}: batch {batch} differs from one episode at a time",
                    spec.name()
                );
            }
            let envs = EnvBatch::new(spec.clone(), backend, &noise, 4).unwrap();
            let expect_shared = backend == Backend::Rapier && SharedWorld::supports(&spec);
            assert_eq!(envs.is_shared(), expect_shared, "{}", spec.name());
            shared += usize::from(envs.is_shared());
        }
    }
    assert!(
        shared >= 8,
        "only {shared} built-in plants share a world in a batch"
    );
}

#[test]
fn vqc_and_model_mismatch_evaluate_identically_in_a_batch() {
    let spec = Arc::new(spec::resolve("cartpole").unwrap());
    let cfg = TrainConfig {
        agent: AgentKind::Quantum,
        ..Default::default()
    };
    let mut vqc = build_policy(&cfg, &spec, &mut rng::stream(4, "policy-init")).unwrap();
    let s = setup(&spec, Backend::Rapier, hard_noise(&spec, Backend::Rapier));
    assert_eq!(
        evaluate_batched(vqc.as_mut(), &s, 9, 1).unwrap(),
        evaluate_batched(vqc.as_mut(), &s, 9, 4).unwrap()
    );
    // The full hard level draws a new plant every episode: no shared world,
    // still lock-step, still identical.
    let noise = NoiseConfig {
        level: Some("hard".into()),
        ..Default::default()
    };
    assert!(
        !EnvBatch::new(spec.clone(), Backend::Rapier, &noise, 3)
            .unwrap()
            .is_shared()
    );
    let s = setup(&spec, Backend::Rapier, noise);
    let cfg = TrainConfig {
        hidden: 8,
        ..Default::default()
    };
    let mut mlp = build_policy(&cfg, &spec, &mut rng::stream(4, "policy-init")).unwrap();
    assert_eq!(
        evaluate_batched(mlp.as_mut(), &s, 13, 1).unwrap(),
        evaluate_batched(mlp.as_mut(), &s, 13, 5).unwrap()
    );
}

/// Random actions from per-env streams, each env in a batch against the
/// same seed alone; true states compared bit-for-bit at every step, across
/// several episodes per env (so resets of one copy amid running ones count).
#[test]
fn a_copy_in_a_shared_world_runs_the_trajectory_it_runs_alone() {
    for spec in builtin_specs() {
        if !SharedWorld::supports(&spec) {
            continue;
        }
        let noise = hard_noise(&spec, Backend::Rapier);
        let n = 3;
        let (mut batch, mut alone) = shared_and_alone(&spec, &noise, n);
        let width = spec.action_box().map_or(0, |b| b.low.len());
        let mut rngs: Vec<_> = (0..n).map(|k| rng::stream(k as u64, "acts")).collect();
        let mut episode = vec![0u64; n];
        for (k, env) in alone.iter_mut().enumerate() {
            batch.env_mut(k).reset(100 * k as u64);
            env.reset(100 * k as u64);
        }
        for step in 0..400 {
            let mut rewards = vec![0.0; n];
            let mut acts = Vec::new();
            // Env 0 sits out every 50th step (parked: its copy moves on
            // unactuated) and is then reset: the others must not notice, and
            // the reset must wipe what the parked copy did.
            let parked = step % 50 == 25;
            for k in 0..n {
                let u: Vec<f64> = (0..width.max(1))
                    .map(|_| rng::uniform(&mut rngs[k], -1.0, 1.0))
                    .collect();
                let a = (u[0] > 0.0) as usize % spec.num_actions().max(1);
                if parked && k == 0 {
                    batch.park(0);
                } else if width > 0 {
                    rewards[k] = batch.begin_levels(k, &u).unwrap();
                } else {
                    rewards[k] = batch.begin(k, a).unwrap();
                }
                acts.push((a, u));
            }
            batch.step_physics();
            for k in 0..n {
                if parked && k == 0 {
                    episode[0] += 1;
                    batch.env_mut(0).reset(episode[0]);
                    alone[0].reset(episode[0]);
                    continue;
                }
                let o = batch.complete(k, rewards[k]);
                let (a, u) = &acts[k];
                let p = if width > 0 {
                    alone[k].advance_levels(u).unwrap()
                } else {
                    alone[k].advance(*a).unwrap()
                };
                assert_eq!(o, p, "{} env {k} step {step}", spec.name());
                assert_eq!(
                    batch.env(k).true_state(),
                    alone[k].true_state(),
                    "{} env {k} step {step}",
                    spec.name()
                );
                assert_eq!(batch.env(k).obs(), alone[k].obs());
                if o.terminated || o.truncated || step % (37 + 11 * k) == 0 {
                    episode[k] += 1;
                    let seed = 100 * k as u64 + episode[k];
                    batch.env_mut(k).reset(seed);
                    alone[k].reset(seed);
                }
            }
        }
    }
}

mod common;

/// `cpsbench eval --batch`: the same JSON summary (means and spreads to the last bit)
/// one episode at a time and in batches, on a plant with a shared world
/// (cartpole) and one without (ball-beam, contacts); `--batch 0` refused.
#[test]
fn eval_batch_flag_changes_nothing_but_speed() {
    use common::{cpsbench, stderr, stdout, tmpdir};
    let d = tmpdir();
    let out = d.path().to_str().unwrap();
    for plant in ["cartpole", "ball-beam"] {
        let o = cpsbench(&[
            "train",
            "--plant",
            plant,
            "--episodes",
            "20",
            "--hidden",
            "16",
            "--out",
            out,
            "--exp",
            plant,
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let policy = d.path().join(plant).join("policy_classical.safetensors");
        let run = |batch: &str| {
            let o = cpsbench(&[
                "eval",
                "--policy",
                policy.to_str().unwrap(),
                "--episodes",
                "37",
                "--noise",
                "0,0.1",
                "--batch",
                batch,
                "--json",
            ]);
            assert!(o.status.success(), "{}", stderr(&o));
            stdout(&o)
        };
        let one = run("1");
        assert!(one.contains("\"std_return\""), "{one}");
        for b in ["5", "16", "4096"] {
            assert_eq!(one, run(b), "{plant}: --batch {b} changed the results");
        }
    }
    let o = cpsbench(&[
        "eval", "--policy", "lqr", "--plant", "cartpole", "--batch", "0",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--batch"), "{}", stderr(&o));
}

/// A copy driven to non-finite numbers (x₀ beyond f32's range: rapier sees
/// inf) diverges exactly as a plant alone does, the copies beside it do not
/// notice, and its next reset brings it back to the trajectory it runs alone.
#[test]
fn a_diverging_copy_leaves_the_shared_world_intact() {
    let spec = Arc::new(spec::resolve("double-cartpole").unwrap());
    let noise = NoiseConfig::default();
    let n = 3;
    let (mut batch, mut alone) = shared_and_alone(&spec, &noise, n);
    let mut huge = vec![0.0; spec.model().states.len()];
    huge[0] = 1e300;
    let mut diverged = 0;
    for round in 0..3u64 {
        for (k, env) in alone.iter_mut().enumerate() {
            if k == 1 && round == 0 {
                batch.env_mut(k).reset_to(&huge, 5).unwrap();
                env.reset_to(&huge, 5).unwrap();
            } else {
                batch.env_mut(k).reset(round * 10 + k as u64);
                env.reset(round * 10 + k as u64);
            }
        }
        let mut live = vec![true; n];
        for t in 0..200 {
            let mut rewards = vec![0.0; n];
            for k in 0..n {
                if live[k] {
                    rewards[k] = batch.begin(k, t % 2).unwrap();
                } else {
                    batch.park(k);
                }
            }
            batch.step_physics();
            for (k, env) in alone.iter_mut().enumerate() {
                if !live[k] {
                    continue;
                }
                let o = batch.complete(k, rewards[k]);
                let p = env.advance(t % 2).unwrap();
                assert_eq!(o, p, "round {round} env {k} step {t}");
                assert_eq!(
                    batch.env(k).true_state(),
                    env.true_state(),
                    "round {round} env {k} step {t}"
                );
                diverged += usize::from(o.diverged);
                live[k] = !(o.terminated || o.truncated);
            }
            if !live.iter().any(|l| *l) {
                break;
            }
        }
    }
    assert_eq!(diverged, 1, "the huge start should diverge once");
}

/// The README's `EnvBatch` example, as written there.
#[test]
fn readme_env_batch_example_runs() -> anyhow::Result<()> {
    let spec = std::sync::Arc::new(spec::resolve("cartpole")?);
    let mut envs = EnvBatch::new(spec, Backend::Rapier, &Default::default(), 16)?;
    for k in 0..envs.len() {
        envs.env_mut(k).reset(k as u64);
    }
    let rewards: Vec<f64> = (0..envs.len())
        .map(|k| envs.begin(k, k % 2))
        .collect::<Result<_, _>>()?;
    envs.step_physics(); // one pipeline step for all 16
    let outcomes: Vec<_> = rewards
        .iter()
        .enumerate()
        .map(|(k, r)| envs.complete(k, *r))
        .collect();
    assert!(envs.is_shared());
    assert_eq!(outcomes.len(), 16);
    assert!(outcomes.iter().all(|o| o.reward == 1.0 && !o.terminated));
    Ok(())
}
