//! MLP policy cost per environment step: forward (`logits`) and forward +
//! backward (`backward`, which recomputes the forward) for hidden widths
//! 32 / 64 / 128 on CartPole's 4 inputs and 2 actions. Goal: MLP-64
//! forward+backward ≤ 1 µs.
//!
//! `mlp_episode_backward/{per_step,episode}/h` is the update's backward over
//! a 200-step episode from stored activations, per step: T calls of
//! `backward_cached` against one `backward_cached_steps` (the MLP's
//! register-blocked episode backward, bit-identical to the loop). The value
//! critic (k = 1) takes the same path.
//!
//! `mlp_rows/h` is lock-step evaluation's policy call: the 16 observations
//! of a round in one `logits_rows`, reported per observation (compare with
//! `mlp/forward/h`).
//!
//! `adam/step/n` is one Adam update of n parameters (the paper MLP's 4,610 and
//! its critic's 4,545 are updated once per batch of episodes).
//!
//! `cargo bench --bench policy_mlp`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

use cpsbench::policy::mlp::Mlp;
use cpsbench::policy::{Inference, Policy};
use cpsbench::rng;
use cpsbench::train::Adam;

fn bench(c: &mut Criterion) {
    let mut r = rng::stream(7, "bench-obs");
    let obs: Vec<Vec<f64>> = (0..64)
        .map(|_| (0..4).map(|_| rng::uniform(&mut r, -1.0, 1.0)).collect())
        .collect();
    let mut g = c.benchmark_group("mlp");
    g.measurement_time(Duration::from_millis(800))
        .warm_up_time(Duration::from_millis(200))
        .sample_size(30);
    for h in [32usize, 64, 128] {
        let mut p = Mlp::new(4, h, 2, &mut rng::stream(0, "bench-init"));
        let mut logits = [0.0; 2];
        let mut grad = vec![0.0; p.num_params()];
        let mut i = 0;
        g.bench_function(BenchmarkId::new("forward", h), |b| {
            b.iter(|| {
                i = (i + 1) % obs.len();
                p.logits(black_box(&obs[i]), None, &mut logits);
                black_box(logits[1])
            })
        });
        g.bench_function(BenchmarkId::new("forward_backward", h), |b| {
            b.iter(|| {
                i = (i + 1) % obs.len();
                p.backward(black_box(&obs[i]), &[0.3, -0.3], &mut grad);
                black_box(grad[0])
            })
        });
        let mut cache = vec![0.0; p.cache_len()];
        g.bench_function(BenchmarkId::new("forward_cached+backward_cached", h), |b| {
            b.iter(|| {
                i = (i + 1) % obs.len();
                p.logits_cached(black_box(&obs[i]), None, &mut logits, &mut cache);
                p.backward_cached(&obs[i], &cache, &[0.3, -0.3], &mut grad);
                black_box(grad[0])
            })
        });
    }
    g.finish();

    // Lock-step evaluation's round: 16 observations in one call, per observation.
    const ROWS: usize = 16;
    let mut g = c.benchmark_group("mlp_rows");
    g.measurement_time(Duration::from_millis(800))
        .warm_up_time(Duration::from_millis(200))
        .sample_size(30)
        .throughput(criterion::Throughput::Elements(ROWS as u64));
    for h in [32usize, 64, 128] {
        let mut p = Mlp::new(4, h, 2, &mut rng::stream(0, "bench-init"));
        let rounds: Vec<Vec<f64>> = (0..obs.len() / ROWS)
            .map(|r| obs[r * ROWS..(r + 1) * ROWS].concat())
            .collect();
        let mut logits = vec![0.0; ROWS * 2];
        let mut i = 0;
        g.bench_function(BenchmarkId::from_parameter(h), |b| {
            b.iter(|| {
                i = (i + 1) % rounds.len();
                assert!(p.logits_rows(black_box(&rounds[i]), &mut logits));
                black_box(logits[1])
            })
        });
    }
    g.finish();

    // The update's backward over one episode, reported per step.
    const T: usize = 200;
    let mut g = c.benchmark_group("mlp_episode_backward");
    g.measurement_time(Duration::from_millis(800))
        .warm_up_time(Duration::from_millis(200))
        .sample_size(30)
        .throughput(criterion::Throughput::Elements(T as u64));
    for h in [32usize, 64, 128] {
        let mut p = Mlp::new(4, h, 2, &mut rng::stream(0, "bench-init"));
        let cl = p.cache_len();
        let flat: Vec<f64> = (0..T).flat_map(|t| obs[t % obs.len()].clone()).collect();
        let mut cache = vec![0.0; T * cl];
        let mut logits = [0.0; 2];
        for t in 0..T {
            p.logits_cached(
                &flat[t * 4..(t + 1) * 4],
                None,
                &mut logits,
                &mut cache[t * cl..(t + 1) * cl],
            );
        }
        let dl: Vec<f64> = (0..2 * T)
            .map(|i| if i % 2 == 0 { 0.3 } else { -0.3 })
            .collect();
        let mut grad = vec![0.0; p.num_params()];
        g.bench_function(BenchmarkId::new("per_step", h), |b| {
            b.iter(|| {
                for t in 0..T {
                    p.backward_cached(
                        &flat[t * 4..(t + 1) * 4],
                        &cache[t * cl..(t + 1) * cl],
                        &dl[2 * t..2 * t + 2],
                        &mut grad,
                    );
                }
                black_box(grad[0])
            })
        });
        g.bench_function(BenchmarkId::new("episode", h), |b| {
            b.iter(|| {
                p.backward_cached_steps(black_box(&flat), &cache, &dl, &mut grad);
                black_box(grad[0])
            })
        });
    }
    g.finish();
}

fn bench_adam(c: &mut Criterion) {
    let mut g = c.benchmark_group("adam");
    g.measurement_time(Duration::from_millis(800))
        .warm_up_time(Duration::from_millis(200))
        .sample_size(30);
    for n in [4_545usize, 4_610] {
        let mut r = rng::stream(1, "bench-adam");
        let mut params: Vec<f64> = (0..n).map(|_| rng::uniform(&mut r, -0.5, 0.5)).collect();
        let grad: Vec<f64> = (0..n).map(|_| rng::uniform(&mut r, -1.0, 1.0)).collect();
        let mut adam = Adam::new(n);
        g.throughput(criterion::Throughput::Elements(n as u64));
        g.bench_function(BenchmarkId::new("step", n), |b| {
            b.iter(|| {
                adam.step(&mut params, black_box(&grad), 1e-3);
                black_box(params[0])
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench, bench_adam);
criterion_main!(benches);
