//! The hot loop allocates nothing of ours: an environment step and a policy's
//! action, counted by a global allocator that counts. On the reference
//! backend the whole step (actuators, reward, dynamics, sensors, the MLP's
//! and the VQC's forward pass, sampling) must make zero allocations; on rapier
//! the count is rapier's own pipeline (its multibody solver allocates), so
//! it is bounded, not zero, and the bound says when that changes.
//!
//! One test in this binary, so no other test's thread allocates while it counts.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use cpsbench::episode::{Actor, PolicyActor, ReadoutStream};
use cpsbench::plant::{Backend, Env, spec};
use cpsbench::rng;

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations per step over up to 200 steps of `actor` on `env` (after one
/// warm-up step), and the steps taken.
fn per_step(env: &mut Env, actor: &mut dyn Actor) -> (f64, usize) {
    let mut obs = env.reset(3);
    let a = actor.act(&obs, 0).unwrap();
    env.advance(a).unwrap();
    obs.copy_from_slice(env.obs());
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let mut steps = 0;
    for t in 1..200 {
        let a = actor.act(&obs, t).unwrap();
        let o = env.advance(a).unwrap();
        obs.copy_from_slice(env.obs());
        steps += 1;
        if o.terminated || o.truncated {
            break;
        }
    }
    let n = ALLOCATIONS.load(Ordering::Relaxed) - before;
    (n as f64 / steps as f64, steps)
}

#[test]
fn a_step_and_an_action_allocate_nothing_of_ours() {
    let s = std::sync::Arc::new(spec::resolve("cartpole").unwrap());
    use cpsbench::train::AgentKind;
    for agent in [AgentKind::Classical, AgentKind::Quantum] {
        let cfg = cpsbench::train::TrainConfig {
            agent,
            ..Default::default()
        };
        let mut policy = cpsbench::train::build_policy(&cfg, &s, &mut rng::stream(1, "p")).unwrap();
        let mut actor = PolicyActor::new(
            policy.as_mut(),
            rng::stream(2, "a"),
            ReadoutStream::SharedWithActions,
            false,
        );
        let mut env = Env::new(s.clone(), Backend::Reference, &Default::default()).unwrap();
        let (n, steps) = per_step(&mut env, &mut actor);
        assert!(steps >= 5, "{agent:?}: only {steps} steps");
        assert_eq!(
            n, 0.0,
            "{agent:?} on the reference backend: {n} allocations per step"
        );

        let mut env = Env::new(s.clone(), Backend::Rapier, &Default::default()).unwrap();
        let (n, _) = per_step(&mut env, &mut actor);
        // Measured: 30 per step, all inside rapier's PhysicsPipeline::step.
        assert!(
            n <= 40.0,
            "{agent:?} on rapier: {n} allocations per step (was 30)"
        );

        // Every fault kind at once, a perturbation drawn per episode, and
        // constraints checked: still nothing of ours per step.
        let faults = [
            r#"{kind = "sensor-bias", obs = "theta", value = 0.01}"#,
            r#"{kind = "sensor-drift", value = 0.001}"#,
            r#"{kind = "sensor-gain", value = 1.1, probability = 0.5}"#,
            r#"{kind = "sensor-noise", value = 0.01}"#,
            r#"{kind = "sensor-stuck", obs = "x", onset = 5, duration = 3}"#,
            r#"{kind = "sensor-dropout", fallback = "hold", probability = 0.1}"#,
            r#"{kind = "sensor-delay", steps = 1, max_steps = 3}"#,
            r#"{kind = "packet-loss", probability = 0.1}"#,
            r#"{kind = "loss-of-effectiveness", value = 0.9}"#,
            r#"{kind = "lock-in-place", onset = 3, duration = 2}"#,
            r#"{kind = "hard-over", value = 10.0, onset = 7, duration = 1}"#,
            r#"{kind = "actuator-float", probability = 0.05}"#,
            r#"{kind = "actuator-dropout", fallback = "hold", probability = 0.1}"#,
            r#"{kind = "actuator-saturation", value = 9.0}"#,
            r#"{kind = "rate-limit", value = 15.0}"#,
            r#"{kind = "actuator-delay", steps = 1, max_steps = 2}"#,
        ];
        let mut noise = cpsbench::noise::NoiseConfig {
            faults: faults
                .iter()
                .map(|f| cpsbench::noise::parse_inline(f, "fault").unwrap())
                .collect(),
            perturbations: vec![
                cpsbench::noise::parse_inline(
                    r#"{param = "bodies.pole.mass", dist = "uniform", low = 0.05, high = 0.2}"#,
                    "perturb",
                )
                .unwrap(),
            ],
            ..Default::default()
        };
        let mut env = Env::new(s.clone(), Backend::Reference, &noise).unwrap();
        let (n, steps) = per_step(&mut env, &mut actor);
        assert!(steps >= 5, "{agent:?} with faults: only {steps} steps");
        assert_eq!(
            n, 0.0,
            "{agent:?} with every fault: {n} allocations per step"
        );
        // And on rapier with the hardest level's forces on the bodies too.
        noise.level = Some("hard".into());
        let mut env = Env::new(s.clone(), Backend::Rapier, &noise).unwrap();
        let (n, _) = per_step(&mut env, &mut actor);
        assert!(
            n <= 40.0,
            "{agent:?} on rapier, hard level: {n} allocations per step"
        );
    }
}
