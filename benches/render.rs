//! Cost of one `rgb_array` frame: the software rasteriser drawing a plant's
//! scene into a 600 × 400 RGB buffer (what `render()` and `cpsbench render`
//! pay per step), beside one plant step for scale.
//!
//! The goal is at most 1 ms per 600 × 400 frame. `cargo bench --bench render`;
//! the frame/step ratio of each plant is printed at the end.

use std::hint::black_box;
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};

use cpsbench::plant::{Backend, Env, spec};
use cpsbench::render::Renderer;

const PLANTS: [&str; 3] = ["cartpole", "double-cartpole", "quadrotor-2d-continuous"];

fn plant(name: &str) -> (Arc<cpsbench::plant::PlantSpec>, Env) {
    let s = Arc::new(spec::resolve(name).unwrap());
    let mut env = Env::new(s.clone(), Backend::Rapier, &Default::default()).unwrap();
    env.reset(1);
    (s, env)
}

fn step(env: &mut Env, s: &cpsbench::plant::PlantSpec) {
    let done = match s.action_box() {
        Some(b) => env.advance_levels(&b.low.clone()),
        None => env.advance(0),
    };
    if !matches!(done, Ok(o) if !(o.terminated || o.truncated)) {
        env.reset(1);
    }
}

fn bench(c: &mut Criterion) {
    let mut ratios = Vec::new();
    for name in PLANTS {
        let (s, mut env) = plant(name);
        let mut r = Renderer::new(&s, Backend::Rapier, 600, 400).unwrap();
        c.bench_function(&format!("render/{name}/frame_600x400"), |b| {
            b.iter(|| black_box(r.draw(&mut env).unwrap().len()))
        });
        c.bench_function(&format!("render/{name}/step"), |b| {
            b.iter(|| step(&mut env, &s))
        });
        // One side-by-side measurement for the printed ratio.
        let t = Instant::now();
        for _ in 0..200 {
            black_box(r.draw(&mut env).unwrap().len());
        }
        let frame = t.elapsed() / 200;
        let t = Instant::now();
        for _ in 0..2000 {
            step(&mut env, &s);
        }
        let st = t.elapsed() / 2000;
        ratios.push((name, frame, st));
    }
    for (name, frame, st) in ratios {
        println!(
            "{name}: frame {:.3} ms (goal ≤ 1 ms), step {:.1} µs, frame/step {:.1}×",
            frame.as_secs_f64() * 1e3,
            st.as_secs_f64() * 1e6,
            frame.as_secs_f64() / st.as_secs_f64().max(1e-12)
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(3)).sample_size(30);
    targets = bench
}
criterion_main!(benches);
