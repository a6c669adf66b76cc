//! The plant file schema: the serde types `envs/<name>.toml` deserialises into.
//!
//! Fields that validation must point at keep their `toml::Spanned` location;
//! nothing outside [`crate::plant::spec`] sees these types' spans: validation
//! turns them into a [`crate::plant::model::PlantModel`]. The span-free enums
//! (shapes, kinds, quantities, reward) live in the model and are reused here.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::plant::model::{
    BodyKind, JointKind, ObsFn, Quantity, RewardSpec, ShapeSpec, SuccessRule,
};

/// Top-level `[plant]` table.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// Short name, used on the command line (`--plant NAME`) and in the names
    /// of result folders, so it follows [`crate::names`]' rule.
    pub name: Spanned<String>,
    /// One-line summary shown by `cpsbench plants`.
    pub summary: String,
    /// Gymnasium-style id (`CartPole-v1`): the Python package registers the
    /// plant as `cpsbench/<id>`. Default: the name in CamelCase with `-v0`.
    #[serde(default)]
    pub id: Option<Spanned<String>>,
    /// Gravity vector in m/s² (world frame, y up).
    pub gravity: [f64; 2],
    /// Control period in seconds: one `step` advances the plant by `dt`.
    pub dt: Spanned<f64>,
    /// Physics substeps per control step (rapier solver substeps).
    #[serde(default = "default_substeps")]
    pub substeps: Spanned<usize>,
    /// Truncation horizon in steps.
    pub horizon: Spanned<usize>,
    /// The return at which the task counts as solved (Gymnasium's
    /// `reward_threshold`: 475 for CartPole-v1), if the task has one.
    #[serde(default)]
    pub reward_threshold: Option<Spanned<f64>>,
    /// Name of a closed-form reference model of the same plant (`--backend reference`).
    #[serde(default)]
    pub reference: Option<String>,
    /// What counts as a successful episode in evaluation: `survive` (reach the
    /// horizon without terminating: balancing tasks) or `reach` (terminate by
    /// reaching the goal: Acrobot, MountainCar).
    #[serde(default)]
    pub success: SuccessRule,
}

fn spanned_default<T: Default>() -> Spanned<T> {
    Spanned::new(0..0, T::default())
}

fn default_substeps() -> Spanned<usize> {
    Spanned::new(0..0, 1)
}

/// One `[[bodies]]` entry.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// Unique body name; recordings log it as `plant/<name>`.
    pub name: Spanned<String>,
    /// Dynamic or fixed.
    #[serde(default = "default_body_kind")]
    pub kind: BodyKind,
    /// Collision / drawing shape.
    pub shape: ShapeSpec,
    /// Mass in kg (required for dynamic bodies).
    #[serde(default)]
    pub mass: Option<Spanned<f64>>,
    /// Moment of inertia about the centre of mass in kg·m²; computed from the
    /// shape at uniform density when absent.
    #[serde(default)]
    pub inertia: Option<Spanned<f64>>,
    /// Initial position of the body origin (world frame, metres) with every joint at zero.
    #[serde(default)]
    pub position: [f64; 2],
    /// Initial angle in radians (counter-clockwise).
    #[serde(default)]
    pub angle: f64,
    /// Whether the body takes part in contacts (ball on beam, car on terrain).
    /// Bodies without contacts skip collision detection entirely.
    #[serde(default)]
    pub contact: bool,
    /// Coulomb friction coefficient for contacts.
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Restitution for contacts.
    #[serde(default)]
    pub restitution: f64,
    /// Display colour `[r, g, b]` (0-255) for recordings.
    #[serde(default)]
    pub color: Option<[u8; 3]>,
    /// Name of a body this one is set down on at every reset: after the start
    /// state is written, the body is moved along gravity until its shape
    /// touches that body's shape (a parry2d shape cast from above). So a start
    /// state need not know the height of the surface under it (a car on a
    /// terrain, a ball on a tilted beam): its position along gravity comes from
    /// the contact. Only for free bodies (not moved by joints); both bodies need
    /// `contact = true`. Not applied when process noise rewrites the state.
    #[serde(default)]
    pub rest_on: Option<Spanned<String>>,
}

fn default_body_kind() -> BodyKind {
    BodyKind::Dynamic
}
fn default_friction() -> f64 {
    0.5
}

/// One `[[joints]]` entry.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// Unique joint name.
    pub name: Spanned<String>,
    /// Prismatic or revolute.
    pub kind: JointKind,
    /// Parent body name.
    pub parent: Spanned<String>,
    /// Child body name.
    pub child: Spanned<String>,
    /// Slide axis (prismatic only), parent frame.
    #[serde(default)]
    pub axis: Option<[f64; 2]>,
    /// Joint anchor in the parent's frame.
    #[serde(default)]
    pub anchor_parent: [f64; 2],
    /// Joint anchor in the child's frame.
    #[serde(default)]
    pub anchor_child: [f64; 2],
    /// Joint limits `[min, max]` on the coordinate.
    #[serde(default)]
    pub limits: Option<[f64; 2]>,
    /// Viscous damping on the joint coordinate (N·s/m or N·m·s/rad). Zero by
    /// default: rapier's multibody default (0.1 on angular DOFs) is an
    /// unphysical energy sink that breaks parity with the ODE.
    #[serde(default)]
    pub damping: f64,
    /// Clamp on the joint speed applied after every step (e.g. Pendulum-v1's |θ̇| ≤ 8).
    #[serde(default)]
    pub max_speed: Option<f64>,
}

/// Actuator types.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ActuatorType {
    /// A generalised force on a joint (`joint = ...`): N along a prismatic axis,
    /// N·m about a revolute axis; the reaction acts on the parent body.
    JointForce,
    /// A force of the commanded magnitude along `direction` at `point`, both in
    /// the frame of `body` (quadrotor rotors).
    Thruster,
    /// A pure torque on `body`.
    BodyTorque,
}

/// One `[[actuators]]` entry.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    /// Unique actuator name, used as a key in `[[actions]]` levels.
    pub name: Spanned<String>,
    /// What kind of actuator.
    #[serde(rename = "type")]
    pub kind: ActuatorType,
    /// Joint driven by a `joint-force` actuator.
    #[serde(default)]
    pub joint: Option<String>,
    /// Body driven by a `thruster` or `body-torque` actuator.
    #[serde(default)]
    pub body: Option<String>,
    /// Thruster application point in the body frame.
    #[serde(default)]
    pub point: [f64; 2],
    /// Thruster direction in the body frame.
    #[serde(default)]
    pub direction: Option<[f64; 2]>,
    /// Level always added to the commanded one (e.g. a quadrotor's hover thrust).
    #[serde(default)]
    pub bias: f64,
    /// Saturation: the applied level is clamped to `[-limit, limit]`.
    #[serde(default)]
    pub limit: Option<f64>,
}

/// One `[[actions]]` entry: a discrete action is a set of actuator levels.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ActionSpec {
    /// Human name shown in cards and recordings.
    pub name: String,
    /// Actuator name → commanded level. Actuators not listed are at 0.
    #[serde(default = "spanned_default")]
    pub levels: Spanned<BTreeMap<String, f64>>,
}

/// `[action_space]`: a continuous action (Gymnasium's `Box(low, high)`), one
/// dimension per actuator in `[[actuators]]` order, instead of `[[actions]]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ActionSpaceSpec {
    /// Only `"box"` for now (the field keeps room for other spaces).
    #[serde(rename = "type")]
    pub kind: Spanned<String>,
    /// Lower bound per actuator: commands below it are clipped to it.
    pub low: Spanned<Vec<f64>>,
    /// Upper bound per actuator: commands above it are clipped to it.
    pub high: Spanned<Vec<f64>>,
}

/// One `[[state]]` entry: a component of the plant state x_t.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StateSpec {
    /// Name (column name in dumps, label in recordings).
    pub name: Spanned<String>,
    /// Unit, for cards and plots.
    #[serde(default)]
    pub unit: String,
    /// Joint it reads (with `position` / `velocity`).
    #[serde(default)]
    pub joint: Option<Spanned<String>>,
    /// Body it reads (with `x`, `y`, `angle`, `vx`, `vy`, `omega`).
    #[serde(default)]
    pub body: Option<Spanned<String>>,
    /// Which quantity.
    pub quantity: Spanned<Quantity>,
    /// Multiplier from the physics coordinate to this state variable, e.g. −1
    /// so that CartPole's θ is positive clockwise as in Gymnasium.
    #[serde(default = "one")]
    pub gain: f64,
    /// Offset added after the gain (e.g. π to measure a pendulum from upright).
    #[serde(default)]
    pub offset: f64,
    /// Wrap into (−π, π] (angles).
    #[serde(default)]
    pub wrap: bool,
    /// Starting-state distribution: uniform on `[low, high]`.
    #[serde(default)]
    pub init: [f64; 2],
    /// Natural magnitude of this variable, used to normalise inputs (VQC s_max).
    #[serde(default)]
    pub scale: Option<f64>,
    /// Default process-noise std w_t on this component (rates only).
    #[serde(default)]
    pub process_noise: f64,
}

fn one() -> f64 {
    1.0
}

/// One `[[observation]]` entry: y_t,i = f(x_t,j) + v_t,i.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationSpec {
    /// Name of the observation component.
    pub name: String,
    /// State variable it is computed from.
    pub state: Spanned<String>,
    /// Function of that variable.
    #[serde(default, rename = "fn")]
    pub func: ObsFn,
    /// Default measurement-noise std v_t.
    #[serde(default)]
    pub noise: f64,
    /// Natural magnitude (VQC input normalisation); defaults to the state's scale, or 1 for cos/sin.
    #[serde(default)]
    pub scale: Option<f64>,
    /// `[low, high]` of the noise-free reading: the observation space's box
    /// (Gymnasium's bounds). Default: `[-1, 1]` for cos/sin, else unbounded.
    #[serde(default)]
    pub bounds: Option<Spanned<[f64; 2]>>,
}

/// Where a termination signal is read.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TerminationSpec {
    /// Human description (e.g. "pole angle beyond ±12°").
    #[serde(default)]
    pub name: String,
    /// A state variable …
    #[serde(default)]
    pub state: Option<Spanned<String>>,
    /// … or a point on a body: `body` + `point` (body frame) + `axis` ("x" or "y") …
    #[serde(default)]
    pub body: Option<Spanned<String>>,
    /// … or (constraints only) an actuator's rate of change: |u_t − u_{t−1}| per step.
    #[serde(default)]
    pub actuator_rate: Option<Spanned<String>>,
    /// Point in the body frame.
    #[serde(default)]
    pub point: [f64; 2],
    /// World axis of the point to test.
    #[serde(default)]
    pub axis: Option<String>,
    /// Terminate when the signal is below this.
    #[serde(default)]
    pub min: Option<f64>,
    /// Terminate when the signal is above this.
    #[serde(default)]
    pub max: Option<f64>,
    /// Terminate when |signal| exceeds this.
    #[serde(default)]
    pub abs_max: Option<f64>,
}

/// The raw plant file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlantFile {
    /// Name, timing, horizon.
    pub plant: PlantSection,
    /// Rigid bodies.
    #[serde(default)]
    pub bodies: Vec<BodySpec>,
    /// Multibody joints.
    #[serde(default)]
    pub joints: Vec<JointSpec>,
    /// Actuators.
    #[serde(default)]
    pub actuators: Vec<ActuatorSpec>,
    /// Discrete action set.
    #[serde(default = "spanned_default")]
    pub actions: Spanned<Vec<ActionSpec>>,
    /// Continuous action space (instead of `[[actions]]`).
    #[serde(default)]
    pub action_space: Option<ActionSpaceSpec>,
    /// State vector.
    #[serde(default = "spanned_default")]
    pub state: Spanned<Vec<StateSpec>>,
    /// Observation vector.
    #[serde(default = "spanned_default")]
    pub observation: Spanned<Vec<ObservationSpec>>,
    /// Termination conditions (any one ends the episode).
    #[serde(default)]
    pub termination: Vec<TerminationSpec>,
    /// Safety constraints g(x) ≤ 0 (`[[constraint]]`): the same signals and
    /// bounds as a termination (plus actuator rates), counted at every step
    /// in evaluation without ending the episode.
    #[serde(default)]
    pub constraint: Vec<TerminationSpec>,
    /// Reward.
    pub reward: RewardSpec,
    /// Defaults for the plant's runs (`[defaults.train]`).
    #[serde(default)]
    pub defaults: Option<DefaultsSpec>,
    /// Difficulty levels (`[levels.easy]`, …): noise, faults, disturbances and
    /// perturbations in `config.json`'s noise schema.
    #[serde(default)]
    pub levels: toml::Table,
    /// Classical controllers' settings (`[control.lqr]`: equilibrium, weights),
    /// read by [`crate::control`].
    #[serde(default)]
    pub control: Option<toml::Table>,
}

/// The `[defaults]` table: only `[defaults.train]` today, so a misspelt
/// `[defaults.trian]` is an error instead of settings silently ignored.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DefaultsSpec {
    /// Defaults for `cpsbench train` on this plant, in the training config's
    /// field names (checked when a run resolves its config).
    #[serde(default)]
    pub train: Option<toml::Table>,
}
