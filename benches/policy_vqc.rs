//! VQC policy cost per environment step: the forward pass (`logits`) and the
//! forward pass plus one gradient (`backward`, which recomputes the forward
//! itself) with adjoint differentiation and with the parameter-shift rule,
//! over d = 4..10 qubits and L = 1..5 layers.
//!
//! `vqc_update/d{d}_L3/{recompute,cached}` is the trainer's update-time
//! gradient alone: `backward` (forward again, then adjoint) against
//! `backward_cached` resuming from the states the acting forward saved.
//!
//! The `density_*` groups time the noisy density-matrix simulator alone (the
//! paper-sized circuit, re-uploading, a device-like noise model): one
//! forward pass at 4 and 8 qubits, and forward plus a full parameter-shift
//! gradient at 4 qubits (at 8 qubits one gradient takes seconds).
//!
//! `cargo bench --bench policy_vqc`; filter e.g. with `-- d4_L3`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

use cpsbench::policy::quantum::{DensityCircuit, GateNoise, GradMethod, Observable};
use cpsbench::policy::vqc::{Vqc, VqcConfig};
use cpsbench::policy::{Inference, Policy};
use cpsbench::rng;

/// A handful of observations cycled through, so every call re-encodes.
fn observations(d: usize) -> Vec<Vec<f64>> {
    let mut r = rng::stream(7, "bench-obs");
    (0..64)
        .map(|_| (0..d).map(|_| rng::uniform(&mut r, -1.0, 1.0)).collect())
        .collect()
}

fn policy(d: usize, layers: usize, grad: GradMethod) -> Vqc {
    let cfg = VqcConfig {
        layers,
        grad,
        ..Default::default()
    };
    Vqc::new(d, 2, &vec![1.0; d], &cfg, &mut rng::stream(0, "bench-init")).unwrap()
}

fn bench(c: &mut Criterion) {
    let cases: Vec<(usize, usize)> = (4..=10)
        .flat_map(|d| (1..=5).map(move |l| (d, l)))
        .collect();

    let mut g = c.benchmark_group("vqc_forward");
    for &(d, l) in &cases {
        let mut p = policy(d, l, GradMethod::Adjoint);
        let obs = observations(d);
        let mut logits = [0.0; 2];
        let mut i = 0;
        g.bench_function(BenchmarkId::from_parameter(format!("d{d}_L{l}")), |b| {
            b.iter(|| {
                i = (i + 1) % obs.len();
                p.logits(black_box(&obs[i]), None, &mut logits);
                black_box(logits[1])
            })
        });
    }
    g.finish();

    for (name, method) in [
        ("vqc_forward_adjoint", GradMethod::Adjoint),
        ("vqc_forward_shift", GradMethod::ParameterShift),
    ] {
        let mut g = c.benchmark_group(name);
        for &(d, l) in &cases {
            let mut p = policy(d, l, method);
            let obs = observations(d);
            let mut grad = vec![0.0; p.num_params()];
            let dlogits = [0.4, -0.4];
            let mut i = 0;
            g.bench_function(BenchmarkId::from_parameter(format!("d{d}_L{l}")), |b| {
                b.iter(|| {
                    i = (i + 1) % obs.len();
                    p.backward(black_box(&obs[i]), &dlogits, &mut grad);
                    black_box(grad[0])
                })
            });
        }
        g.finish();
    }

    let mut g = c.benchmark_group("vqc_update");
    for d in [4usize, 6] {
        let mut p = policy(d, 3, GradMethod::Adjoint);
        let obs = observations(d);
        let mut logits = [0.0; 2];
        let caches: Vec<Vec<f64>> = obs
            .iter()
            .map(|o| {
                let mut c = vec![0.0; p.cache_len()];
                p.logits_cached(o, None, &mut logits, &mut c);
                c
            })
            .collect();
        let mut grad = vec![0.0; p.num_params()];
        let dlogits = [0.4, -0.4];
        let mut i = 0;
        g.bench_function(BenchmarkId::new(format!("d{d}_L3"), "recompute"), |b| {
            b.iter(|| {
                i = (i + 1) % obs.len();
                p.backward(black_box(&obs[i]), &dlogits, &mut grad);
                black_box(grad[0])
            })
        });
        g.bench_function(BenchmarkId::new(format!("d{d}_L3"), "cached"), |b| {
            b.iter(|| {
                i = (i + 1) % obs.len();
                p.backward_cached(black_box(&obs[i]), &caches[i], &dlogits, &mut grad);
                black_box(grad[0])
            })
        });
    }
    g.finish();
}

fn bench_density(c: &mut Criterion) {
    let noise = GateNoise {
        p1: 0.001,
        p2: 0.01,
        gamma: 0.002,
        lambda: 0.003,
        readout: 0.02,
        ..GateNoise::NONE
    };
    let circuit = |d: usize| {
        let obs: Vec<Observable> = (0..d).map(Observable::Z).collect();
        let c = DensityCircuit::new(d, 3, true, &obs, noise).unwrap();
        let mut r = rng::stream(8, "bench-density");
        let theta: Vec<f64> = (0..c.num_theta())
            .map(|_| rng::uniform(&mut r, 0.0, std::f64::consts::TAU))
            .collect();
        (c, theta, observations(d))
    };
    let mut g = c.benchmark_group("density_forward");
    for d in [4, 8] {
        let (mut dm, theta, obs) = circuit(d);
        let mut out = vec![0.0; d];
        let mut i = 0;
        g.bench_function(BenchmarkId::from_parameter(format!("d{d}_L3")), |b| {
            b.iter(|| {
                i = (i + 1) % obs.len();
                let angles = obs[i].repeat(3);
                dm.expectations(black_box(&angles), &theta, &mut out);
                black_box(out[0])
            })
        });
    }
    g.finish();
    for (name, method) in [
        ("density_gradient_shift", GradMethod::ParameterShift),
        ("density_gradient_adjoint", GradMethod::Adjoint),
    ] {
        let mut g = c.benchmark_group(name);
        for d in [4, 8] {
            let (mut dm, theta, obs) = circuit(d);
            let (mut ev, mut gt) = (vec![0.0; d], vec![0.0; theta.len()]);
            let mut ga = vec![0.0; dm.num_angles()];
            let weights: Vec<f64> = (0..d).map(|i| 0.4 - 0.1 * i as f64).collect();
            let mut i = 0;
            g.bench_function(BenchmarkId::from_parameter(format!("d{d}_L3")), |b| {
                b.iter(|| {
                    i = (i + 1) % obs.len();
                    let angles = obs[i].repeat(3);
                    dm.gradient(
                        black_box(&angles),
                        &theta,
                        &weights,
                        method,
                        &mut ev,
                        &mut gt,
                        &mut ga,
                    );
                    black_box(gt[0])
                })
            });
        }
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(100))
        .measurement_time(Duration::from_millis(300));
    targets = bench, bench_density
}
criterion_main!(benches);
