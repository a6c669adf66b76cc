//! Envs of one plant stepped in lock-step: every env's actuator chain and
//! reward, then one physics step for all of them, then every env's process
//! noise, flags and sensors.
//!
//! On the rapier backend the envs' plants are copies in one
//! [`SharedWorld`], so the pipeline's fixed per-step cost is paid once per
//! batch step instead of once per env. Each env keeps its own noise, faults
//! and streams, and every copy's dynamics are its own, so an env in a batch
//! runs exactly the episodes it would run alone. Plants whose copies could
//! touch (contact bodies), plants with model mismatch (rebuilt per episode)
//! and the reference backend keep one world per env: the batch then steps
//! each env's own dynamics.

use std::sync::{Arc, Mutex, MutexGuard};

use super::rapier::SharedWorld;
use super::{Backend, Dynamics, Env, EnvError, Outcome, PlantSpec};
use crate::noise::NoiseConfig;
use crate::noise::disturbance::Wrench;

/// One env's plant: copy `k` of a shared world.
struct SharedCopy {
    world: Arc<Mutex<SharedWorld>>,
    k: usize,
}

impl SharedCopy {
    fn world(&self) -> MutexGuard<'_, SharedWorld> {
        // Only the batch's own thread ever holds the lock, so it cannot be
        // poisoned by another thread's panic.
        self.world.lock().expect("shared world lock")
    }
}

impl Dynamics for SharedCopy {
    fn set_state(&mut self, state: &[f64]) {
        self.world().set_state(self.k, state);
    }
    fn reset(&mut self, state: &[f64]) {
        self.world().reset(self.k, state);
    }
    fn state(&self, out: &mut [f64]) {
        self.world().state(self.k, out);
    }
    /// Stages the forces only: [`EnvBatch::step_physics`] steps the world.
    fn step(&mut self, levels: &[f64]) {
        self.world().stage(self.k, levels);
    }
    fn body_poses(&mut self, out: &mut Vec<[f64; 3]>) -> bool {
        self.world().body_poses(self.k, out);
        true
    }
    fn push(&mut self, wrench: &Wrench) -> bool {
        self.world().push(self.k, wrench);
        true
    }
}

/// The one rapier world that a group of envs' plants share: stepped once
/// for all of them, after each has begun its step.
pub(crate) struct SharedPhysics {
    world: Arc<Mutex<SharedWorld>>,
    /// Zero actuator levels, to park a copy that sits a step out.
    idle: Vec<f64>,
}

impl SharedPhysics {
    fn world(&self) -> MutexGuard<'_, SharedWorld> {
        self.world.lock().expect("shared world lock")
    }

    /// Leaves copy `k` unactuated in the coming physics steps (its env has no
    /// episode to run, or resets after the step).
    pub(crate) fn park(&self, k: usize) {
        self.world().stage(k, &self.idle);
    }

    /// The physics step of every copy.
    pub(crate) fn step(&self) {
        self.world().step();
    }
}

/// Moves the plants of `envs` into one shared rapier world, if they can
/// share one: at least two envs, none reset yet, all of one plant (the same
/// file text) on the rapier backend, no model mismatch, no contact bodies.
/// Returns the world to step, or `None` (the envs are left as they were).
pub(crate) fn share_world(envs: &mut [Env]) -> anyhow::Result<Option<SharedPhysics>> {
    let Some(first) = envs.first() else {
        return Ok(None);
    };
    let spec = first.spec.clone();
    let can = envs.len() > 1
        && SharedWorld::supports(&spec)
        && envs.iter().all(|e| {
            e.backend == Backend::Rapier
                && e.perturber.is_none()
                && e.status == super::Status::NotReset
                && e.spec.text == spec.text
        });
    if !can {
        return Ok(None);
    }
    let world = Arc::new(Mutex::new(SharedWorld::build(&spec, envs.len())?));
    for (k, e) in envs.iter_mut().enumerate() {
        e.dynamics = Box::new(SharedCopy {
            world: world.clone(),
            k,
        });
    }
    Ok(Some(SharedPhysics {
        world,
        idle: vec![0.0; spec.model().actuators.len()],
    }))
}

/// `n` envs of one plant, stepped in lock-step.
pub struct EnvBatch {
    envs: Vec<Env>,
    shared: Option<SharedPhysics>,
}

impl EnvBatch {
    /// `n` (≥ 1) envs as [`Env::new`] builds them, sharing one rapier world
    /// when the plant allows it (see the module docs).
    pub fn new(
        spec: Arc<PlantSpec>,
        backend: Backend,
        noise: &NoiseConfig,
        n: usize,
    ) -> anyhow::Result<Self> {
        if n == 0 {
            anyhow::bail!("a batch of envs needs at least 1 env");
        }
        let mut envs = (0..n)
            .map(|_| Env::new(spec.clone(), backend, noise))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let shared = share_world(&mut envs)?;
        Ok(EnvBatch { envs, shared })
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether the batch is empty (never: [`EnvBatch::new`] refuses 0).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Whether the envs' plants share one rapier world.
    pub fn is_shared(&self) -> bool {
        self.shared.is_some()
    }

    /// Env `k`.
    pub fn env(&self, k: usize) -> &Env {
        &self.envs[k]
    }

    /// Env `k`, to reset it or read it.
    pub fn env_mut(&mut self, k: usize) -> &mut Env {
        &mut self.envs[k]
    }

    /// First half of env `k`'s step with a discrete action (see [`Env::begin`]);
    /// returns the reward to hand to [`EnvBatch::complete`].
    pub fn begin(&mut self, k: usize, action: usize) -> Result<f64, EnvError> {
        self.envs[k].begin(action)
    }

    /// First half of env `k`'s step with a continuous command.
    pub fn begin_levels(&mut self, k: usize, command: &[f64]) -> Result<f64, EnvError> {
        self.envs[k].begin_levels(command)
    }

    /// Leaves env `k`'s plant unactuated in the coming physics steps (an env
    /// with no episode left to run still moves with the shared world).
    pub fn park(&mut self, k: usize) {
        if let Some(w) = &self.shared {
            w.park(k);
        }
    }

    /// The physics step of every env begun since the last call (a no-op
    /// when each env steps its own world in [`EnvBatch::begin`]).
    pub fn step_physics(&mut self) {
        if let Some(w) = &self.shared {
            w.step();
        }
    }

    /// Second half of env `k`'s step, after [`EnvBatch::step_physics`].
    pub fn complete(&mut self, k: usize, reward: f64) -> Outcome {
        self.envs[k].complete(reward)
    }
}
