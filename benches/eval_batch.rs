//! Batched evaluation: what lock-step episodes and shared rapier worlds save.
//!
//! `lockstep/{plant}/n=N` steps N envs of the plant in lock-step with random
//! actions (resetting each when its episode ends), throughput in env steps:
//! at N = 1 every env pays the rapier pipeline's fixed per-step cost, at
//! N > 1 the envs' plants share one world and pay it once per batch step.
//! `evaluate/cartpole/mlp-64/batch=B` is the whole evaluation protocol (32
//! sampled episodes of a freshly initialised MLP-64 at σ = 0.05) with B
//! episodes in lock-step; its summary is the same for every B.
//!
//! Allocations go through mimalloc, as in the `cpsbench` binary.

use std::sync::Arc;
use std::time::Duration;

use cpsbench::eval::{EvalSetup, evaluate_batched};
use cpsbench::noise::NoiseConfig;
use cpsbench::plant::{Backend, EnvBatch, spec};
use cpsbench::rng;
use cpsbench::train::{TrainConfig, build_policy};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn bench_lockstep(c: &mut Criterion) {
    for plant in ["cartpole", "acrobot", "double-cartpole"] {
        let spec = Arc::new(spec::resolve(plant).unwrap());
        let mut g = c.benchmark_group(format!("lockstep/{plant}"));
        g.measurement_time(Duration::from_secs(2))
            .warm_up_time(Duration::from_millis(300));
        for n in [1usize, 4, 16] {
            let mut envs =
                EnvBatch::new(spec.clone(), Backend::Rapier, &NoiseConfig::default(), n).unwrap();
            for k in 0..n {
                envs.env_mut(k).reset(k as u64);
            }
            let mut r = rng::stream(1, "bench-actions");
            let actions = spec.num_actions() as u64;
            let mut rewards = vec![0.0; n];
            let mut episodes = n as u64;
            g.throughput(Throughput::Elements(n as u64));
            g.bench_function(format!("n={n}"), |b| {
                b.iter(|| {
                    for (k, rw) in rewards.iter_mut().enumerate() {
                        let a = (rand::Rng::next_u64(&mut r) % actions) as usize;
                        *rw = envs.begin(k, a).unwrap();
                    }
                    envs.step_physics();
                    for (k, rw) in rewards.iter().enumerate() {
                        let o = envs.complete(k, *rw);
                        if o.terminated || o.truncated {
                            episodes += 1;
                            envs.env_mut(k).reset(episodes);
                        }
                    }
                })
            });
        }
        g.finish();
    }
}

fn bench_evaluate(c: &mut Criterion) {
    let spec = Arc::new(spec::resolve("cartpole").unwrap());
    let cfg = TrainConfig {
        hidden: 64,
        ..Default::default()
    };
    let mut policy = build_policy(&cfg, &spec, &mut rng::stream(2, "policy-init")).unwrap();
    let setup = EvalSetup {
        spec: spec.clone(),
        backend: Backend::Rapier,
        base_noise: NoiseConfig::default(),
        sigma: 0.05,
        sigma_index: 2,
        seed: 0,
        greedy: false,
        hardware: None,
        challenge: String::new(),
    };
    let episodes = 32;
    let steps = evaluate_batched(policy.as_mut(), &setup, episodes, 1)
        .unwrap()
        .lengths
        .iter()
        .sum::<usize>();
    let mut g = c.benchmark_group("evaluate/cartpole/mlp-64");
    g.measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(300))
        .sample_size(20);
    g.throughput(Throughput::Elements(steps as u64));
    for batch in [1usize, 16] {
        g.bench_function(format!("batch={batch}"), |b| {
            b.iter(|| evaluate_batched(policy.as_mut(), &setup, episodes, batch).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench_lockstep, bench_evaluate);
criterion_main!(benches);
