//! MLP policy cost per environment step: forward (`logits`) and forward +
//! backward (`backward`, which recomputes the forward) for hidden widths
//! 32 / 64 / 128 on CartPole's 4 inputs and 2 actions. Goal: MLP-64
//! forward+backward ≤ 1 µs.
//!
//! `cargo bench --bench policy_mlp`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

use cpsbench::policy::mlp::Mlp;
use cpsbench::policy::{Inference, Policy};
use cpsbench::rng;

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
}

criterion_group!(benches, bench);
criterion_main!(benches);
