//! One batch step of the vector env (the Python package's `make_vec`), per
//! sub-env: CartPole with random actions (so episodes end and autoreset as in
//! `benches/python_vec.py`), for both backends, 1 and 2 worker threads.
//!
//! On rapier the sub-envs of each thread's group share one rapier world;
//! `.../own-worlds` is the same batch with a world per sub-env (envs reset
//! before the vector env takes them are not moved into a shared world), the
//! cost before worlds were shared.
//!
//! `cargo bench --bench vec_env`; throughput is sub-env steps per second.

use std::time::Duration;

use cpsbench::plant::{Backend, Env};
use cpsbench::vector::VecEnv;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

/// The allocator of the CLI and the Python extension: rapier allocates on
/// every step, and the system allocator serialises threads on it.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn bench_vec(c: &mut Criterion) {
    let mut g = c.benchmark_group("vec_env_step");
    g.measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(300));
    for backend in [Backend::Rapier, Backend::Reference] {
        for n in [1usize, 64, 256] {
            for (threads, own) in [(1usize, false), (2, false), (1, true), (2, true)] {
                if (n == 1 && threads > 1) || (own && (n == 1 || backend == Backend::Reference)) {
                    continue;
                }
                let envs = (0..n)
                    .map(|_| {
                        let mut e = Env::open("cartpole", backend).unwrap();
                        if own {
                            e.reset(0);
                        }
                        e
                    })
                    .collect();
                let mut v = VecEnv::new(envs, threads).unwrap();
                assert_eq!(
                    v.shared_worlds() > 0,
                    backend == Backend::Rapier && n > 1 && !own
                );
                let seeds: Vec<u64> = (0..n as u64).collect();
                v.reset(Some(&seeds)).unwrap();
                let mut rng = cpsbench::rng::stream(0, "bench-actions");
                let actions: Vec<Vec<i64>> = (0..64)
                    .map(|_| {
                        (0..n)
                            .map(|_| (cpsbench::rng::uniform(&mut rng, 0.0, 2.0) as i64).min(1))
                            .collect()
                    })
                    .collect();
                let mut k = 0;
                g.throughput(Throughput::Elements(n as u64));
                let tag = if own { "/own-worlds" } else { "" };
                g.bench_function(format!("{backend:?}/n={n}/threads={threads}{tag}"), |b| {
                    b.iter(|| {
                        v.step(&actions[k % 64]).unwrap();
                        k += 1;
                    })
                });
            }
        }
    }
    g.finish();
}

criterion_group!(benches, bench_vec);
criterion_main!(benches);
