//! Plants: the file format ([`spec`]), the rapier2d backend ([`rapier`]), the
//! closed-form references ([`reference`]) and the Gymnasium-style [`Env`] API
//! that wraps a backend with noise, faults, reward, termination and truncation.

pub mod rapier;
pub mod reference;
pub mod spec;

use std::collections::VecDeque;
use std::sync::Arc;

use crate::noise::{DropoutFallback, NoiseConfig, broadcast};
use crate::rng::{self, Rng};
pub use spec::PlantSpec;
use spec::{ObsFn, RewardSpec};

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
}

/// Which dynamics an [`Env`] steps.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
    Default,
)]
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
    /// `step` after the episode ended.
    #[error("the episode is over (terminated or truncated); call reset before stepping again")]
    EpisodeOver,
    /// `step` before the first `reset`.
    #[error("step called before reset")]
    NotReset,
    /// A state vector of the wrong length or with non-finite values.
    #[error("invalid state: {0}")]
    BadState(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Status {
    NotReset,
    Running,
    Done,
}

/// Resolved per-dimension noise and fault settings.
#[derive(Debug, Clone)]
struct Noise {
    process: Vec<f64>,
    obs: Vec<f64>,
    sigma: f64,
    quant: Vec<f64>,
    cfg: NoiseConfig,
}

/// A plant episode runner with Gymnasium's conventions.
pub struct Env {
    spec: Arc<PlantSpec>,
    backend: Backend,
    dynamics: Box<dyn Dynamics>,
    /// A rapier world used only for geometry when the backend is a reference model.
    kinematics: Option<rapier::RapierPlant>,
    noise: Noise,
    state: Vec<f64>,
    scratch: Vec<f64>,
    levels: Vec<f64>,
    obs: Vec<f64>,
    delayed: VecDeque<Vec<f64>>,
    t: usize,
    status: Status,
    last_action: usize,
    noop_action: usize,
    rng_init: Rng,
    rng_obs: Rng,
    rng_process: Rng,
    /// Sensor-dropout draws.
    rng_faults: Rng,
    /// Actuator-dropout draws: a stream of its own, so that switching actuator
    /// dropout on does not move which observations the sensor drops.
    rng_actuator: Rng,
    /// Termination signals resolved to (state index | body point).
    terminations: Vec<(Signal, f64, f64)>,
    poses: Vec<[f64; 3]>,
}

#[derive(Debug, Clone, Copy)]
enum Signal {
    State(usize),
    BodyPoint {
        body: usize,
        point: [f64; 2],
        axis: usize,
    },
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
    pub fn new(
        spec: Arc<PlantSpec>,
        backend: Backend,
        noise: &NoiseConfig,
    ) -> anyhow::Result<Self> {
        noise.validate()?;
        let (dynamics, kinematics): (Box<dyn Dynamics>, _) = match backend {
            Backend::Rapier => (Box::new(rapier::RapierPlant::build(&spec)?), None),
            Backend::Reference => (
                reference::build(&spec)?,
                Some(rapier::RapierPlant::build(&spec)?),
            ),
        };
        let n = spec.state_dim();
        let m = spec.obs_dim();
        let process = match &noise.process_noise {
            Some(v) => broadcast(v, n, "--process-noise")?,
            None => spec.default_process_noise(),
        };
        for (i, s) in spec.file.state.get_ref().iter().enumerate() {
            if process[i] > 0.0 && !s.quantity.get_ref().is_rate() {
                anyhow::bail!(
                    "--process-noise: state `{}` is not a rate; process noise acts on velocities only (give 0 for it)",
                    s.name.get_ref()
                );
            }
        }
        let obs = match &noise.obs_noise {
            Some(v) => broadcast(v, m, "--obs-noise")?,
            None => spec.default_obs_noise(),
        };
        let quant = match &noise.quantization {
            Some(v) => broadcast(v, m, "--quantization")?,
            None => vec![0.0; m],
        };
        let mut terminations = Vec::new();
        for t in &spec.file.termination {
            let sig = if let Some(s) = &t.state {
                Signal::State(spec.state_index(s.get_ref()).expect("validated"))
            } else {
                let b = t.body.as_ref().expect("validated");
                Signal::BodyPoint {
                    body: spec
                        .file
                        .bodies
                        .iter()
                        .position(|x| x.name.get_ref() == b.get_ref())
                        .expect("validated"),
                    point: t.point,
                    axis: usize::from(t.axis.as_deref() == Some("y")),
                }
            };
            let (mut lo, mut hi) = (
                t.min.unwrap_or(f64::NEG_INFINITY),
                t.max.unwrap_or(f64::INFINITY),
            );
            if let Some(a) = t.abs_max {
                lo = lo.max(-a);
                hi = hi.min(a);
            }
            terminations.push((sig, lo, hi));
        }
        let noop_action = spec
            .action_levels
            .iter()
            .position(|l| l.iter().all(|x| *x == 0.0))
            .unwrap_or(0);
        Ok(Env {
            backend,
            dynamics,
            kinematics,
            noise: Noise {
                process,
                obs,
                sigma: noise.sigma,
                quant,
                cfg: noise.clone(),
            },
            state: vec![0.0; n],
            scratch: vec![0.0; n],
            levels: vec![0.0; spec.actuators.len()],
            obs: vec![0.0; m],
            delayed: VecDeque::new(),
            t: 0,
            status: Status::NotReset,
            last_action: noop_action,
            noop_action,
            rng_init: rng::stream(0, "reset"),
            rng_obs: rng::stream(0, "obs-noise"),
            rng_process: rng::stream(0, "process-noise"),
            rng_faults: rng::stream(0, "faults"),
            rng_actuator: rng::stream(0, "actuator-faults"),
            terminations,
            poses: Vec::new(),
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
    /// Actuator levels applied at the last step.
    pub fn last_levels(&self) -> &[f64] {
        &self.levels
    }
    /// Action actually applied at the last step (after actuator dropout).
    pub fn last_applied_action(&self) -> usize {
        self.last_action
    }

    /// Starts an episode: draws x_0 from the plant's start distribution with
    /// streams derived from `seed`, and returns y_0.
    pub fn reset(&mut self, seed: u64) -> Vec<f64> {
        self.seed_streams(seed);
        let mut x0 = vec![0.0; self.state.len()];
        for (i, s) in self.spec.file.state.get_ref().iter().enumerate() {
            x0[i] = if s.init[0] == s.init[1] {
                s.init[0]
            } else {
                rng::uniform(&mut self.rng_init, s.init[0], s.init[1])
            };
        }
        self.start(&x0);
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
        self.seed_streams(seed);
        self.start(state);
        Ok(self.obs.clone())
    }

    fn seed_streams(&mut self, seed: u64) {
        self.rng_init = rng::stream(seed, "reset");
        self.rng_obs = rng::stream(seed, "obs-noise");
        self.rng_process = rng::stream(seed, "process-noise");
        self.rng_faults = rng::stream(seed, "faults");
        self.rng_actuator = rng::stream(seed, "actuator-faults");
    }

    fn start(&mut self, x0: &[f64]) {
        self.dynamics.reset(x0);
        self.dynamics.state(&mut self.state);
        self.t = 0;
        self.status = Status::Running;
        self.last_action = self.noop_action;
        self.levels.iter_mut().for_each(|l| *l = 0.0);
        self.delayed.clear();
        let y = self.measure();
        self.obs.copy_from_slice(&y);
        for _ in 0..self.noise.cfg.sensor_delay {
            self.delayed.push_back(y.clone());
        }
    }

    /// h(x) + v + ε, quantised.
    fn measure(&mut self) -> Vec<f64> {
        let spec = &self.spec;
        let mut y = Vec::with_capacity(self.obs.len());
        for (i, o) in spec.file.observation.get_ref().iter().enumerate() {
            let j = spec.state_index(o.state.get_ref()).expect("validated");
            let x = self.state[j];
            let mut v = match o.func {
                ObsFn::Identity => x,
                ObsFn::Cos => x.cos(),
                ObsFn::Sin => x.sin(),
            };
            if self.noise.obs[i] > 0.0 {
                v += self.noise.obs[i] * rng::normal(&mut self.rng_obs);
            }
            if self.noise.sigma > 0.0 {
                v += self.noise.sigma * rng::normal(&mut self.rng_obs);
            }
            let q = self.noise.quant[i];
            if q > 0.0 {
                v = (v / q).round() * q;
            }
            y.push(v);
        }
        y
    }

    /// Applies `action`, advances the plant by `dt`, and returns y_{t+1}, r_t and the episode flags.
    pub fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        match self.status {
            Status::NotReset => return Err(EnvError::NotReset),
            Status::Done => return Err(EnvError::EpisodeOver),
            Status::Running => {}
        }
        let num_actions = self.spec.num_actions();
        if action >= num_actions {
            return Err(EnvError::ActionOutOfRange {
                action,
                num_actions,
            });
        }
        let cfg = &self.noise.cfg;
        let mut applied = action;
        if cfg.actuator_dropout > 0.0
            && rng::uniform(&mut self.rng_actuator, 0.0, 1.0) < cfg.actuator_dropout
        {
            applied = match cfg.dropout_fallback {
                DropoutFallback::Noop => self.noop_action,
                DropoutFallback::Last => self.last_action,
            };
        }
        self.last_action = applied;
        for (k, a) in self.spec.file.actuators.iter().enumerate() {
            let mut u = self.spec.action_levels[applied][k];
            if let Some(s) = cfg.actuator_saturation {
                u = u.clamp(-s, s);
            }
            u += a.bias;
            if let Some(l) = a.limit {
                u = u.clamp(-l, l);
            }
            self.levels[k] = u;
        }
        // Quadratic reward uses (x_t, u_t), the paper's eq. (2) and Gymnasium's Pendulum.
        let reward = match &self.spec.file.reward {
            RewardSpec::Survival => 1.0,
            RewardSpec::Constant { value, .. } => *value,
            RewardSpec::Quadratic {
                q,
                r,
                target,
                bonus,
            } => {
                let mut c = 0.0;
                for (i, qi) in q.iter().enumerate() {
                    let e = self.state[i] - target.as_ref().map_or(0.0, |t| t[i]);
                    c += qi * e * e;
                }
                for (k, rk) in r.iter().enumerate() {
                    c += rk * self.levels[k] * self.levels[k];
                }
                bonus - c
            }
        };
        self.dynamics.step(&self.levels);
        self.dynamics.state(&mut self.scratch);
        if self.noise.process.iter().any(|s| *s > 0.0) {
            for (i, s) in self.noise.process.iter().enumerate() {
                if *s > 0.0 {
                    self.scratch[i] += s * rng::normal(&mut self.rng_process);
                }
            }
            self.dynamics.set_state(&self.scratch);
            self.dynamics.state(&mut self.scratch);
        }
        self.t += 1;
        let truncated = self.t >= self.spec.horizon();
        if self.scratch.iter().any(|v| !v.is_finite()) {
            // Keep the last finite state and observation; end the episode.
            self.status = Status::Done;
            return Ok(Step {
                obs: self.obs.clone(),
                reward: 0.0,
                terminated: true,
                truncated,
                diverged: true,
            });
        }
        std::mem::swap(&mut self.state, &mut self.scratch);
        let terminated = self.check_termination();
        let reward = match &self.spec.file.reward {
            RewardSpec::Constant {
                terminal: Some(r), ..
            } if terminated => *r,
            _ => reward,
        };
        let fresh = self.measure();
        let delivered = if self.noise.cfg.sensor_delay > 0 {
            self.delayed.push_back(fresh);
            self.delayed.pop_front().expect("delay buffer")
        } else {
            fresh
        };
        let dropped = self.noise.cfg.sensor_dropout > 0.0
            && rng::uniform(&mut self.rng_faults, 0.0, 1.0) < self.noise.cfg.sensor_dropout;
        if !dropped {
            self.obs.copy_from_slice(&delivered);
        }
        if terminated || truncated {
            self.status = Status::Done;
        }
        Ok(Step {
            obs: self.obs.clone(),
            reward,
            terminated,
            truncated,
            diverged: false,
        })
    }

    fn check_termination(&mut self) -> bool {
        let mut need_poses = false;
        for (sig, lo, hi) in &self.terminations {
            match sig {
                Signal::State(i) => {
                    let v = self.state[*i];
                    if v < *lo || v > *hi {
                        return true;
                    }
                }
                Signal::BodyPoint { .. } => need_poses = true,
            }
        }
        if !need_poses {
            return false;
        }
        self.refresh_poses();
        for (sig, lo, hi) in &self.terminations {
            if let Signal::BodyPoint { body, point, axis } = sig {
                let [x, y, a] = self.poses[*body];
                let (s, c) = a.sin_cos();
                let w = [
                    x + c * point[0] - s * point[1],
                    y + s * point[0] + c * point[1],
                ];
                if w[*axis] < *lo || w[*axis] > *hi {
                    return true;
                }
            }
        }
        false
    }

    fn refresh_poses(&mut self) {
        if !self.dynamics.body_poses(&mut self.poses)
            && let Some(k) = &mut self.kinematics
        {
            k.set_state(&self.state);
            k.body_poses(&mut self.poses);
        }
    }

    /// World pose (x, y, angle) of every body at the current state, for drawing.
    pub fn body_poses(&mut self) -> &[[f64; 3]] {
        self.refresh_poses();
        &self.poses
    }
}
