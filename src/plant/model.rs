//! The resolved plant model: what a validated plant file means, with every
//! cross-reference turned into an index.
//!
//! [`crate::plant::spec`] parses a plant file (names, `toml::Spanned` fields
//! for error locations) and validation turns it into a [`PlantModel`]. Everything
//! downstream — the rapier builder, the closed-form references, [`crate::plant::Env`],
//! the recorder — reads only this model: no spans, no name lookups, no
//! "validated" assumptions. A body, joint, state or actuator is referred to by
//! its position in the corresponding `Vec` here, which is also its position in
//! the plant file.
//!
//! The small enums below are shared with the file schema (they carry no spans),
//! so their serde spelling is the plant-file spelling.

use serde::{Deserialize, Serialize};

/// How evaluation decides that an episode succeeded.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SuccessRule {
    /// Reached the horizon without a termination.
    #[default]
    Survive,
    /// Terminated (the goal condition) before the horizon, without diverging.
    Reach,
}

/// A parry2d shape, as written in a plant file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// Axis-aligned box in the body frame.
    Cuboid {
        /// Half width and half height in metres.
        half_extents: [f64; 2],
    },
    /// Disc.
    Ball {
        /// Radius in metres.
        radius: f64,
    },
    /// Capsule along the body's local y axis.
    Capsule {
        /// Half length of the segment between the two cap centres.
        half_height: f64,
        /// Cap radius.
        radius: f64,
    },
    /// Open polyline (terrain, rails), in body-frame coordinates. It is
    /// one-sided: the free side is on the *left* of the direction of travel from
    /// the first point to the last, so a terrain listed left to right is solid
    /// below and open above (contacts always push towards the free side).
    Polyline {
        /// Vertices in order.
        points: Vec<[f64; 2]>,
    },
}

/// `dynamic` bodies move; `fixed` bodies are the world (rails, ground, pivots).
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum BodyKind {
    /// Moved by forces and joints.
    Dynamic,
    /// Immovable.
    Fixed,
}

/// Joint types, built as rapier multibody (reduced-coordinate) joints.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum JointKind {
    /// One translational DOF along `axis`.
    Prismatic,
    /// One rotational DOF about the out-of-plane axis.
    Revolute,
}

/// Which physical quantity a state variable reads.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Quantity {
    /// Joint coordinate (m or rad).
    Position,
    /// Joint speed (m/s or rad/s).
    Velocity,
    /// Body x of its origin (m).
    X,
    /// Body y of its origin (m).
    Y,
    /// Body angle (rad).
    Angle,
    /// Body x velocity (m/s).
    Vx,
    /// Body y velocity (m/s).
    Vy,
    /// Body angular velocity (rad/s).
    Omega,
}

impl Quantity {
    /// True for rates (the components process noise w_t is applied to).
    pub fn is_rate(self) -> bool {
        matches!(
            self,
            Quantity::Velocity | Quantity::Vx | Quantity::Vy | Quantity::Omega
        )
    }
}

/// A function applied to a state variable to make an observation.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ObsFn {
    /// The state variable itself.
    #[default]
    Identity,
    /// cos of the state variable.
    Cos,
    /// sin of the state variable.
    Sin,
}

impl ObsFn {
    /// f(x).
    pub fn apply(self, x: f64) -> f64 {
        match self {
            ObsFn::Identity => x,
            ObsFn::Cos => x.cos(),
            ObsFn::Sin => x.sin(),
        }
    }
}

/// The reward r_t.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RewardSpec {
    /// +1 every step, including the terminating one (Gymnasium CartPole).
    Survival,
    /// A constant every step (e.g. −1 for Acrobot and MountainCar).
    Constant {
        /// Reward per step.
        value: f64,
        /// Reward on the step that terminates the episode, instead of `value`
        /// (Gymnasium's Acrobot-v1 gives 0 there). Truncation is not termination:
        /// the last step of a truncated episode still earns `value`.
        #[serde(default)]
        terminal: Option<f64>,
    },
    /// The paper's eq. (2): r = −((x−x*)ᵀQ(x−x*) + uᵀRu) with diagonal Q over
    /// the state vector (wrapped angles) and R over the actuator levels.
    Quadratic {
        /// Diagonal of Q, one per state variable.
        q: Vec<f64>,
        /// Diagonal of R, one per actuator.
        r: Vec<f64>,
        /// Set point x*, defaults to 0.
        #[serde(default)]
        target: Option<Vec<f64>>,
        /// Constant added every step (an "alive bonus"), so r = bonus − cost.
        /// With terminations a purely negative reward pays the agent for ending
        /// the episode early; a bonus at least the largest cost inside the
        /// termination bounds makes surviving always worth more. Default 0
        /// (the paper's eq. 2).
        #[serde(default)]
        bonus: f64,
        /// Added on the step that terminates the episode (a goal reward:
        /// MountainCarContinuous pays 100 for reaching the flag). Default 0.
        #[serde(default)]
        goal: f64,
        /// Which levels R weighs: `applied` (after clipping and the actuator
        /// chain, as Gymnasium's Pendulum) or `command` (the policy's command
        /// as given, as Gymnasium's MountainCarContinuous, which charges
        /// 0.1 u² on the unclipped action). Default `applied`.
        #[serde(default)]
        cost_on: CostOn,
    },
}

/// What a quadratic reward's control cost uR u is computed on.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CostOn {
    /// The levels applied (clipped to the box, after the actuator chain).
    #[default]
    Applied,
    /// The command as the actor gave it (on a discrete plant, the action's levels).
    Command,
}

impl RewardSpec {
    /// r_t for the state x_t before the step, the applied actuator levels
    /// u_t (the paper's eq. (2) and Gymnasium's Pendulum use (x_t, u_t)) and
    /// the command as given (see [`CostOn`]).
    pub fn step_reward(&self, x: &[f64], applied: &[f64], command: &[f64]) -> f64 {
        match self {
            RewardSpec::Survival => 1.0,
            RewardSpec::Constant { value, .. } => *value,
            RewardSpec::Quadratic {
                q,
                r,
                target,
                bonus,
                cost_on,
                ..
            } => {
                let u = match cost_on {
                    CostOn::Applied => applied,
                    CostOn::Command => command,
                };
                let mut c = 0.0;
                for (i, qi) in q.iter().enumerate() {
                    let e = x[i] - target.as_ref().map_or(0.0, |t| t[i]);
                    c += qi * e * e;
                }
                for (k, rk) in r.iter().enumerate() {
                    c += rk * u[k] * u[k];
                }
                bonus - c
            }
        }
    }

    /// The reward actually paid: [`RewardSpec::step_reward`], replaced by a
    /// constant reward's `terminal` value on a terminating step, or plus a
    /// quadratic reward's `goal`.
    pub fn settle(&self, reward: f64, terminated: bool) -> f64 {
        match self {
            RewardSpec::Constant {
                terminal: Some(r), ..
            } if terminated => *r,
            RewardSpec::Quadratic { goal, .. } if terminated => reward + goal,
            _ => reward,
        }
    }
}

/// One rigid body.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Unique name; recordings log it as `plant/<name>`.
    pub name: String,
    /// Dynamic or fixed.
    pub kind: BodyKind,
    /// Collision / drawing shape.
    pub shape: ShapeSpec,
    /// Mass in kg (validation requires it of dynamic bodies; 0 for a fixed
    /// body without one).
    pub mass: f64,
    /// Explicit moment of inertia about the centre of mass, if the file gives one.
    pub inertia: Option<f64>,
    /// Initial position of the body origin with every joint at zero.
    pub position: [f64; 2],
    /// Initial angle (rad, counter-clockwise).
    pub angle: f64,
    /// Takes part in contacts.
    pub contact: bool,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Restitution.
    pub restitution: f64,
    /// Display colour, if the file gives one.
    pub color: Option<[u8; 3]>,
    /// Index of the body this one is set down on at every reset.
    pub rest_on: Option<usize>,
}

/// One multibody joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Unique name.
    pub name: String,
    /// Prismatic or revolute.
    pub kind: JointKind,
    /// Index of the parent body.
    pub parent: usize,
    /// Index of the child body (always dynamic).
    pub child: usize,
    /// Unit slide axis in the parent frame (validation requires it of
    /// prismatic joints; `[0, 0]` for a revolute joint without one).
    pub axis: [f64; 2],
    /// Anchor in the parent's frame.
    pub anchor_parent: [f64; 2],
    /// Anchor in the child's frame.
    pub anchor_child: [f64; 2],
    /// Limits `[min, max]` on the coordinate.
    pub limits: Option<[f64; 2]>,
    /// Viscous damping on the coordinate.
    pub damping: f64,
    /// Clamp on the joint speed applied after every step.
    pub max_speed: Option<f64>,
}

/// What an actuator drives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActuatorTarget {
    /// Generalised force on a joint (index into [`PlantModel::joints`]).
    JointForce {
        /// Joint index.
        joint: usize,
    },
    /// Body-frame force at a body-frame point.
    Thruster {
        /// Body index.
        body: usize,
        /// Application point (body frame).
        point: [f64; 2],
        /// Unit direction (body frame).
        direction: [f64; 2],
    },
    /// Pure torque on a body.
    BodyTorque {
        /// Body index.
        body: usize,
    },
}

/// One actuator.
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    /// Unique name (a key of action levels in the file).
    pub name: String,
    /// What it drives.
    pub target: ActuatorTarget,
    /// Level always added to the commanded one.
    pub bias: f64,
    /// The applied level is clamped to `[-limit, limit]`.
    pub limit: Option<f64>,
}

/// One discrete action.
#[derive(Debug, Clone, PartialEq)]
pub struct Action {
    /// Human name.
    pub name: String,
    /// Commanded level per actuator, in actuator order (unlisted ones are 0).
    pub levels: Vec<f64>,
}

/// A continuous action space: one command per actuator, clipped to
/// `[low, high]` before the actuator chain (as Gymnasium's continuous
/// environments clip their actions).
#[derive(Debug, Clone, PartialEq)]
pub struct ActionBox {
    /// Lower bound per actuator.
    pub low: Vec<f64>,
    /// Upper bound per actuator.
    pub high: Vec<f64>,
}

/// Where a state variable is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateSource {
    /// A joint coordinate or speed (index into [`PlantModel::joints`]).
    Joint(usize),
    /// A body quantity (index into [`PlantModel::bodies`]).
    Body(usize),
}

/// One component of the state vector x_t.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Name.
    pub name: String,
    /// Unit, for cards and plots.
    pub unit: String,
    /// Joint or body it reads.
    pub source: StateSource,
    /// Which quantity (joint: position/velocity; body: the rest).
    pub quantity: Quantity,
    /// Multiplier from the physics coordinate.
    pub gain: f64,
    /// Offset added after the gain.
    pub offset: f64,
    /// Wrap into (−π, π].
    pub wrap: bool,
    /// Start distribution: uniform on `[low, high]` (`low == high`: fixed).
    pub init: [f64; 2],
    /// Natural magnitude, if the file gives one.
    pub scale: Option<f64>,
    /// Default process-noise std (rates only).
    pub process_noise: f64,
}

/// One component of the observation y_t = f(x_j) + noise.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Name.
    pub name: String,
    /// Index of the state variable it reads.
    pub state: usize,
    /// The function f.
    pub func: ObsFn,
    /// Default measurement-noise std v_t.
    pub noise: f64,
    /// Natural magnitude (VQC input normalisation), resolved: the file's
    /// `scale`, else 1 for cos/sin, else the state's scale, else 1.
    pub scale: f64,
    /// `[low, high]` of the noise-free reading (±∞ where unbounded).
    pub bounds: [f64; 2],
}

/// The signal a termination condition tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Signal {
    /// A state variable (index into [`PlantModel::states`]).
    State(usize),
    /// One world coordinate of a body-frame point.
    BodyPoint {
        /// Body index.
        body: usize,
        /// Point in the body frame.
        point: [f64; 2],
        /// World axis: 0 = x, 1 = y.
        axis: usize,
    },
    /// How much an actuator's applied level changed in the last step (constraints only).
    ActuatorRate(usize),
}

/// One termination condition: the episode ends when `signal` leaves `[low, high]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Termination {
    /// Human description.
    pub name: String,
    /// What is tested.
    pub signal: Signal,
    /// Lower bound (−∞ when absent; `min` and `-abs_max` combined).
    pub low: f64,
    /// Upper bound (+∞ when absent; `max` and `abs_max` combined).
    pub high: f64,
}

/// A validated plant, index-based.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantModel {
    /// Short name (`--plant NAME`).
    pub name: String,
    /// One-line summary.
    pub summary: String,
    /// Gymnasium-style id (`CartPole-v1`), registered by the Python package as `cpsbench/<id>`.
    pub id: String,
    /// Gravity (m/s², world frame, y up).
    pub gravity: [f64; 2],
    /// Control period (s).
    pub dt: f64,
    /// Physics substeps per control step.
    pub substeps: usize,
    /// Truncation horizon in steps.
    pub horizon: usize,
    /// The return at which the task counts as solved, if it has one (`plant.reward_threshold`).
    pub reward_threshold: Option<f64>,
    /// Name of the closed-form reference model, if any.
    pub reference: Option<String>,
    /// What counts as success in evaluation.
    pub success: SuccessRule,
    /// Rigid bodies, in file order.
    pub bodies: Vec<Body>,
    /// Joints, in file order.
    pub joints: Vec<Joint>,
    /// Actuators, in file order.
    pub actuators: Vec<Actuator>,
    /// Discrete actions, in file order (empty when the action space is continuous).
    pub actions: Vec<Action>,
    /// The continuous action space (`[action_space]`), if the plant has one.
    pub action_box: Option<ActionBox>,
    /// The first action whose levels are all zero (action 0 if none): what a
    /// dropped actuator command falls back to.
    pub noop_action: usize,
    /// State vector x.
    pub states: Vec<State>,
    /// Observation vector y.
    pub observations: Vec<Observation>,
    /// Termination conditions (any one ends the episode).
    pub terminations: Vec<Termination>,
    /// Reward.
    pub reward: RewardSpec,
    /// The file's `[defaults.train]` table, if any.
    pub train_defaults: Option<toml::Table>,
    /// Safety constraints (`[[constraint]]`): violations are counted, the episode goes on.
    pub constraints: Vec<Termination>,
    /// The file's `[control]` table (classical controllers' settings), if any.
    pub control: Option<toml::Table>,
    /// Difficulty levels (`[levels.NAME]`), easiest first.
    pub levels: Vec<(String, crate::noise::NoiseConfig)>,
}

impl PlantModel {
    /// Index of a state by name.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|s| s.name == name)
    }
}
