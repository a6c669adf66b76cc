//! Plants: the file format ([`spec`]) validated into a resolved, index-based
//! [`model`], built as a rapier2d world ([`rapier`]) or as a closed-form
//! reference ([`reference`](mod@reference)), and the Gymnasium-style [`Env`] API that wraps
//! a backend with the noise and fault channels of [`crate::noise`], reward,
//! termination and truncation.

mod batch;
mod constraints;
pub mod model;
pub mod perturb;
mod perturbed_env;
mod ports;
mod step;

use ports::observation_bounds;
pub(crate) use ports::ports;
pub mod rapier;
pub mod reference;
pub mod spec;

use std::sync::Arc;

use crate::noise::disturbance::Wrench;
use crate::noise::{
    ActuatorChannel, Disturbances, NoiseConfig, ProcessNoise, SensorChannel, SensorCtx,
};
use crate::rng::{self, Rng};
pub use batch::EnvBatch;
pub(crate) use batch::{SharedPhysics, share_world};
pub use spec::PlantSpec;

/// The dynamics f(x, u) of a plant: something that holds a state and advances it.
pub trait Dynamics: Send {
    /// Overwrites the state x (in `[[state]]` order).
    fn set_state(&mut self, state: &[f64]);
    /// Starts an episode from x_0: like [`Dynamics::set_state`], plus whatever a
    /// backend does only at a reset (the rapier backend sets `rest_on` bodies
    /// down on their surface).
    fn reset(&mut self, state: &[f64]) {
        self.set_state(state);
    }
    /// Reads the state x.
    fn state(&self, out: &mut [f64]);
    /// Advances one control step with the given actuator levels.
    fn step(&mut self, levels: &[f64]);
    /// World pose (x, y, angle) of every body; `false` if this backend has no geometry.
    fn body_poses(&mut self, out: &mut Vec<[f64; 3]>) -> bool;
    /// Adds an external force/torque for the next [`Dynamics::step`] only;
    /// `false` if this backend has no bodies to push (the closed-form references).
    fn push(&mut self, _wrench: &Wrench) -> bool {
        false
    }
    /// The continuous-time derivative ẋ = F(x, levels) where the backend
    /// integrates a known ODE (a closed-form reference), for the model's
    /// continuous-time linearisation; `None` where it does not (rapier).
    fn derivative(&self, _state: &[f64], _levels: &[f64]) -> Option<Vec<f64>> {
        None
    }
}

impl Dynamics for rapier::RapierPlant {
    fn set_state(&mut self, state: &[f64]) {
        rapier::RapierPlant::set_state(self, state)
    }
    fn reset(&mut self, state: &[f64]) {
        rapier::RapierPlant::reset(self, state)
    }
    fn state(&self, out: &mut [f64]) {
        rapier::RapierPlant::state(self, out)
    }
    fn step(&mut self, levels: &[f64]) {
        rapier::RapierPlant::step(self, levels)
    }
    fn body_poses(&mut self, out: &mut Vec<[f64; 3]>) -> bool {
        rapier::RapierPlant::body_poses(self, out);
        true
    }
    fn push(&mut self, wrench: &Wrench) -> bool {
        rapier::RapierPlant::push(self, wrench);
        true
    }
}

/// Which dynamics an [`Env`] steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// The plant built as a rapier2d multibody world (default).
    #[default]
    Rapier,
    /// The closed-form equations, integrated as Gymnasium does.
    Reference,
}

/// The result of one [`Env::step`].
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Observation y_{t+1} (noisy, after faults).
    pub obs: Vec<f64>,
    /// Reward r_t.
    pub reward: f64,
    /// The episode ended by a termination condition (or divergence).
    pub terminated: bool,
    /// The episode reached the horizon.
    pub truncated: bool,
    /// The state became NaN/infinite; the episode was ended instead of propagating it.
    pub diverged: bool,
    /// The step broke a safety constraint of the plant (`[[constraint]]`).
    pub violated: bool,
}

/// What [`Env::advance`] returns: a [`Step`] without the observation, which
/// stays in the env ([`Env::obs`]), so a step allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Reward r_t.
    pub reward: f64,
    /// The episode ended by a termination condition (or divergence).
    pub terminated: bool,
    /// The episode reached the horizon.
    pub truncated: bool,
    /// The state became NaN/infinite; the episode was ended instead of propagating it.
    pub diverged: bool,
    /// The step broke a safety constraint of the plant (`[[constraint]]`).
    pub violated: bool,
}

/// Errors from using an [`Env`] out of contract.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EnvError {
    /// Action index outside `0..num_actions`.
    #[error(
        "action {action} is out of range: this plant has {num_actions} actions (0..{num_actions})"
    )]
    ActionOutOfRange {
        /// The action given.
        action: usize,
        /// The number of actions.
        num_actions: usize,
    },
    /// An action index given to a plant whose actions are continuous commands.
    #[error(
        "this plant's actions are continuous ({space}): step it with one command per actuator, not an action index"
    )]
    ContinuousActions {
        /// The plant's action space.
        space: String,
    },
    /// Actuator commands given to a plant whose actions are discrete.
    #[error(
        "this plant's actions are discrete ({space}): step it with an action index, not actuator commands"
    )]
    DiscreteActions {
        /// The plant's action space.
        space: String,
    },
    /// A continuous command of the wrong length or with NaN in it.
    #[error("invalid action: {0}")]
    BadCommand(String),
    /// `step` after the episode ended.
    #[error("the episode is over (terminated or truncated); call reset before stepping again")]
    EpisodeOver,
    /// `step` before the first `reset`.
    #[error("step called before reset")]
    NotReset,
    /// A state vector of the wrong length or with non-finite values.
    #[error("invalid state: {0}")]
    BadState(String),
    /// A horizon outside `1..=MAX_HORIZON`.
    #[error("horizon must be between 1 and {max} steps, got {0}", max = spec::MAX_HORIZON)]
    BadHorizon(usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Status {
    NotReset,
    Running,
    Done,
}

/// A plant episode runner with Gymnasium's conventions.
pub struct Env {
    spec: Arc<PlantSpec>,
    backend: Backend,
    dynamics: Box<dyn Dynamics>,
    /// A rapier world used only for geometry when the backend is a reference model.
    kinematics: Option<rapier::RapierPlant>,
    /// Actuator chain, in application order (see [`crate::noise`]).
    actuators: Vec<Box<dyn ActuatorChannel>>,
    process: ProcessNoise,
    /// Sensor chain, in application order.
    sensors: Vec<Box<dyn SensorChannel>>,
    disturbances: Disturbances,
    /// The disturbance wrenches applied during the last step.
    wrenches: Vec<Wrench>,
    /// Actuator levels applied at the step before the last (actuator-rate constraints).
    prev_levels: Vec<f64>,
    /// Whether the last step broke a safety constraint.
    violated: bool,
    state: Vec<f64>,
    scratch: Vec<f64>,
    levels: Vec<f64>,
    /// The command of the current step as given (before clipping and the actuator chain).
    command: Vec<f64>,
    obs: Vec<f64>,
    /// The reading being passed down the sensor chain.
    reading: Vec<f64>,
    t: usize,
    status: Status,
    last_action: usize,
    /// Start-state draws.
    rng_init: Rng,
    poses: Vec<[f64; 3]>,
    /// Truncation horizon (the plant's, unless [`Env::set_horizon`] changed it).
    horizon: usize,
    /// Bounds of the delivered observation (see [`Env::observation_bounds`]).
    obs_bounds: Vec<[f64; 2]>,
    /// Model mismatch, if any: the plant the dynamics are built from.
    perturber: Option<perturb::Perturber>,
    /// Per actuator: force per unit level (empty when no strength is perturbed).
    strength: Vec<f64>,
    /// The perturbed plant of the current episode (`None`: the file's).
    episode_spec: Option<Arc<PlantSpec>>,
    /// Episodes started on this environment (perturbation schedules follow it).
    episodes: u64,
    /// Largest observation magnitude a consumer can carry (see
    /// [`Env::set_observation_limit`]); `None`: no check.
    obs_limit: Option<f64>,
}

pub(crate) type Backends = (Box<dyn Dynamics>, Option<rapier::RapierPlant>);

/// The dynamics of `spec` on `backend`, plus the geometry-only rapier world a
/// reference backend needs for drawing and body-point terminations.
pub(crate) fn build_backend(spec: &PlantSpec, backend: Backend) -> anyhow::Result<Backends> {
    Ok(match backend {
        Backend::Rapier => (Box::new(rapier::RapierPlant::build(spec)?), None),
        Backend::Reference => (
            reference::build(spec)?,
            Some(rapier::RapierPlant::build(spec)?),
        ),
    })
}

/// Wraps an angle into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI { PI } else { w }
}

impl Env {
    /// Opens a plant by name or path with default noise.
    pub fn open(plant: &str, backend: Backend) -> anyhow::Result<Self> {
        let spec = Arc::new(spec::resolve(plant)?);
        Env::new(spec, backend, &NoiseConfig::default())
    }

    /// Builds an environment for `spec` on `backend` with `noise` overrides.
    ///
    /// A bad `noise` setting is a [`crate::noise::FieldError`] naming the field.
    pub fn new(
        spec: Arc<PlantSpec>,
        backend: Backend,
        noise: &NoiseConfig,
    ) -> anyhow::Result<Self> {
        let m = spec.model();
        let resolved = noise.with_level(&m.name, &m.levels)?;
        let noise = &resolved;
        let channels = noise.channels(&ports(m))?;
        if backend == Backend::Reference && !channels.disturbances.is_empty() {
            anyhow::bail!(
                "disturbances are forces on bodies, applied by the physics engine; the reference backend integrates closed-form equations with no bodies to push (use --backend rapier)"
            );
        }
        let perturber = perturb::Perturber::new(&spec, &noise.perturbations)?;
        if let Some(p) = &perturber {
            p.check_backend(backend)?;
        }
        let mut perturber = perturber;
        let (built, strength, episode_spec) = match perturber.as_mut() {
            Some(p) => {
                let q = p.plant(0, 0);
                (
                    build_backend(&q.spec, backend)?,
                    q.strength,
                    Some(Arc::new(q.spec)),
                )
            }
            None => (build_backend(&spec, backend)?, Vec::new(), None),
        };
        let (dynamics, kinematics) = built;
        let (n, k) = (m.states.len(), m.observations.len());
        let obs_bounds = observation_bounds(m, noise);
        Ok(Env {
            horizon: m.horizon,
            obs_bounds,
            backend,
            dynamics,
            kinematics,
            actuators: channels.actuator,
            process: channels.process,
            sensors: channels.sensor,
            disturbances: channels.disturbances,
            wrenches: Vec::new(),
            prev_levels: vec![0.0; m.actuators.len()],
            violated: false,
            state: vec![0.0; n],
            scratch: vec![0.0; n],
            levels: vec![0.0; m.actuators.len()],
            command: vec![0.0; m.actuators.len()],
            obs: vec![0.0; k],
            reading: vec![0.0; k],
            t: 0,
            status: Status::NotReset,
            last_action: m.noop_action,
            rng_init: rng::stream(0, "reset"),
            poses: Vec::new(),
            perturber,
            strength,
            episode_spec,
            episodes: 0,
            obs_limit: None,
            spec,
        })
    }

    /// The plant spec.
    pub fn spec(&self) -> &Arc<PlantSpec> {
        &self.spec
    }
    /// The backend in use.
    pub fn backend(&self) -> Backend {
        self.backend
    }
    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs.len()
    }
    /// Number of discrete actions.
    pub fn num_actions(&self) -> usize {
        self.spec.num_actions()
    }
    /// The true state x_t (noise-free, in `[[state]]` order and units).
    pub fn true_state(&self) -> &[f64] {
        &self.state
    }
    /// The last observation y_t delivered to the agent.
    pub fn obs(&self) -> &[f64] {
        &self.obs
    }
    /// Steps taken in the current episode.
    pub fn t(&self) -> usize {
        self.t
    }
    /// Truncation horizon in steps.
    pub fn horizon(&self) -> usize {
        self.horizon
    }
    /// Truncates episodes after `horizon` steps instead of the plant's own
    /// horizon (from the next step on).
    pub fn set_horizon(&mut self, horizon: usize) -> Result<(), EnvError> {
        if !(1..=spec::MAX_HORIZON).contains(&horizon) {
            return Err(EnvError::BadHorizon(horizon));
        }
        self.horizon = horizon;
        Ok(())
    }
    /// Ends an episode as diverged (terminated, `diverged`, reward 0, the
    /// last delivered observation kept) when a step's observation is NaN or
    /// larger in magnitude than `limit`, as a non-finite state does. A
    /// consumer that carries observations in a narrower type than f64 (the
    /// Python package's float32 arrays) sets its largest finite value here,
    /// so a reading it would turn into ±∞ is reported as the divergence it
    /// is instead of being delivered as a number.
    pub fn set_observation_limit(&mut self, limit: f64) {
        self.obs_limit = Some(limit);
    }
    /// Whether `y` is past the limit set by [`Env::set_observation_limit`].
    pub fn beyond_observation_limit(&self, y: &[f64]) -> bool {
        self.obs_limit
            .is_some_and(|limit| y.iter().any(|v| v.is_nan() || v.abs() > limit))
    }
    /// `[low, high]` of every delivered observation dimension: the plant's
    /// bounds on the noise-free reading, widened to ±∞ on each dimension that a
    /// value-changing channel touches (v_t, σ, quantisation, process noise on the
    /// state it reads, a sensor fault that changes values), since those can
    /// carry a reading past any bound. Delay and dropout only repeat
    /// readings, so they keep the bounds.
    pub fn observation_bounds(&self) -> &[[f64; 2]] {
        &self.obs_bounds
    }
    /// Actuator levels applied at the last step.
    pub fn last_levels(&self) -> &[f64] {
        &self.levels
    }
    /// Whether the last step broke a safety constraint of the plant.
    pub fn last_violated(&self) -> bool {
        self.violated
    }
    /// The disturbance forces and torques applied during the last step (for drawing).
    pub fn last_wrenches(&self) -> &[Wrench] {
        &self.wrenches
    }
    /// Action actually applied at the last step (after actuator dropout).
    pub fn last_applied_action(&self) -> usize {
        self.last_action
    }

    /// Starts an episode: draws x_0 from the plant's start distribution with
    /// streams derived from `seed`, and returns y_0.
    pub fn reset(&mut self, seed: u64) -> Vec<f64> {
        self.rng_init = rng::stream(seed, "reset");
        let x0: Vec<f64> = self
            .spec
            .model()
            .states
            .iter()
            .map(|s| {
                if s.init[0] == s.init[1] {
                    s.init[0]
                } else {
                    rng::uniform(&mut self.rng_init, s.init[0], s.init[1])
                }
            })
            .collect();
        self.start(&x0, seed);
        self.obs.clone()
    }

    /// Starts an episode from the given state x_0 (noise streams still from `seed`).
    pub fn reset_to(&mut self, state: &[f64], seed: u64) -> Result<Vec<f64>, EnvError> {
        if state.len() != self.state.len() {
            return Err(EnvError::BadState(format!(
                "expected {} values ({}), got {}",
                self.state.len(),
                self.spec.state_names().join(", "),
                state.len()
            )));
        }
        if state.iter().any(|v| !v.is_finite()) {
            return Err(EnvError::BadState("values must be finite".into()));
        }
        self.rng_init = rng::stream(seed, "reset");
        self.start(state, seed);
        Ok(self.obs.clone())
    }

    /// Writes x_0, reseeds every channel from `seed` and delivers y_0.
    fn start(&mut self, x0: &[f64], seed: u64) {
        self.perturb_for(seed);
        self.dynamics.reset(x0);
        self.dynamics.state(&mut self.state);
        self.t = 0;
        self.status = Status::Running;
        self.last_action = self.spec.model().noop_action;
        self.levels.iter_mut().for_each(|l| *l = 0.0);
        self.prev_levels.iter_mut().for_each(|l| *l = 0.0);
        for a in &mut self.actuators {
            a.reset(seed);
        }
        self.process.reset(seed);
        self.disturbances.reset(seed);
        self.wrenches.clear();
        self.violated = false;
        self.read_sensors();
        let ctx = SensorCtx {
            t: 0,
            state: &self.state,
        };
        for s in &mut self.sensors {
            s.reset(seed, &mut self.reading, &ctx);
        }
        self.obs.copy_from_slice(&self.reading);
    }

    /// h(x): the noise-free reading of the current state, into `self.reading`.
    fn read_sensors(&mut self) {
        for (y, o) in self.reading.iter_mut().zip(&self.spec.model().observations) {
            *y = o.func.apply(self.state[o.state]);
        }
    }

    /// World pose (x, y, angle) of every body at the current state, for drawing.
    pub fn body_poses(&mut self) -> &[[f64; 3]] {
        refresh_poses(
            &mut *self.dynamics,
            self.kinematics.as_mut(),
            &self.state,
            &mut self.poses,
        );
        &self.poses
    }
}

/// Body poses at `state`: from the backend, or from the geometry-only rapier
/// world when the backend (a closed-form reference) has no geometry.
pub(super) fn refresh_poses(
    dynamics: &mut dyn Dynamics,
    kinematics: Option<&mut rapier::RapierPlant>,
    state: &[f64],
    poses: &mut Vec<[f64; 3]>,
) {
    if !dynamics.body_poses(poses)
        && let Some(k) = kinematics
    {
        k.set_state(state);
        k.body_poses(poses);
    }
}
