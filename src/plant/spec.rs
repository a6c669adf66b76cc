//! The plant file format: `envs/<name>.toml`, deserialised with serde and
//! validated into a [`PlantSpec`].
//!
//! A plant file is data, not code: bodies (a parry2d shape, mass, inertia,
//! pose), joints between them (prismatic / revolute, built as rapier
//! multibody joints), actuators, the discrete action set, the state vector
//! (which joint or body coordinates, with what sign), the observation (functions
//! of the state), termination bounds, reward and noise defaults. The leading
//! comment block of the file is the plant's *card*, printed by
//! `cpsbench plants NAME`.
//!
//! Every validation error names the file, the line and the field, because the
//! person reading it is editing that file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use toml::Spanned;

/// A validation failure with its location in the plant file.
#[derive(Debug, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct SpecError {
    /// The plant file (or `<builtin:NAME>`).
    pub file: String,
    /// 1-based line of the offending field.
    pub line: usize,
    /// What is wrong and with which field.
    pub message: String,
}

/// Top-level `[plant]` table.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// Short name, used on the command line (`--plant NAME`).
    pub name: String,
    /// One-line summary shown by `cpsbench plants`.
    pub summary: String,
    /// Gravity vector in m/s² (world frame, y up).
    pub gravity: [f64; 2],
    /// Control period in seconds: one `step` advances the plant by `dt`.
    pub dt: Spanned<f64>,
    /// Physics substeps per control step (rapier solver substeps).
    #[serde(default = "default_substeps")]
    pub substeps: Spanned<usize>,
    /// Truncation horizon in steps.
    pub horizon: Spanned<usize>,
    /// Name of a closed-form reference model of the same plant (`--backend reference`).
    #[serde(default)]
    pub reference: Option<String>,
    /// What counts as a successful episode in evaluation: `survive` (reach the
    /// horizon without terminating: balancing tasks) or `reach` (terminate by
    /// reaching the goal: Acrobot, MountainCar).
    #[serde(default)]
    pub success: SuccessRule,
}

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

fn spanned_default<T: Default>() -> Spanned<T> {
    Spanned::new(0..0, T::default())
}

fn default_substeps() -> Spanned<usize> {
    Spanned::new(0..0, 1)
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

/// Joint types, built as rapier multibody (reduced-coordinate) joints.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum JointKind {
    /// One translational DOF along `axis`.
    Prismatic,
    /// One rotational DOF about the out-of-plane axis.
    Revolute,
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

/// A resolved actuator target, built from an [`ActuatorSpec`] during validation.
#[derive(Debug, Clone, PartialEq)]
pub enum ActuatorKind {
    /// Generalised force on the named joint.
    JointForce {
        /// Joint name.
        joint: String,
    },
    /// Body-frame force at a body-frame point.
    Thruster {
        /// Body name.
        body: String,
        /// Application point (body frame).
        point: [f64; 2],
        /// Unit direction (body frame).
        direction: [f64; 2],
    },
    /// Pure torque on a body.
    BodyTorque {
        /// Body name.
        body: String,
    },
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
    /// … or a point on a body: `body` + `point` (body frame) + `axis` ("x" or "y").
    #[serde(default)]
    pub body: Option<Spanned<String>>,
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
    },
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
    /// State vector.
    #[serde(default = "spanned_default")]
    pub state: Spanned<Vec<StateSpec>>,
    /// Observation vector.
    #[serde(default = "spanned_default")]
    pub observation: Spanned<Vec<ObservationSpec>>,
    /// Termination conditions (any one ends the episode).
    #[serde(default)]
    pub termination: Vec<TerminationSpec>,
    /// Reward.
    pub reward: RewardSpec,
    /// Defaults for `cpsbench train` on this plant (`[defaults.train]`).
    #[serde(default)]
    pub defaults: Option<toml::Table>,
}

/// A validated plant: the file plus resolved indices, ready to build.
#[derive(Debug, Clone)]
pub struct PlantSpec {
    /// The parsed file.
    pub file: PlantFile,
    /// Where it came from (path or `<builtin:NAME>`).
    pub source: String,
    /// Full file text, for cards and config.json.
    pub text: String,
    /// Per action, the actuator level vector (actuator order).
    pub action_levels: Vec<Vec<f64>>,
    /// Resolved actuator targets, in `[[actuators]]` order.
    pub actuators: Vec<ActuatorKind>,
}

impl PlantSpec {
    /// Parses and validates plant text; `source` names it in error messages.
    pub fn parse(text: &str, source: &str) -> Result<Self, SpecError> {
        let file: PlantFile = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
            SpecError {
                file: source.to_string(),
                line,
                message: e.message().to_string(),
            }
        })?;
        let mut spec = PlantSpec {
            file,
            source: source.to_string(),
            text: text.to_string(),
            action_levels: vec![],
            actuators: vec![],
        };
        spec.validate()?;
        Ok(spec)
    }

    /// Reads and validates a plant file from disk.
    pub fn from_path(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("cannot read plant file {}: {e}", path.display()))?;
        Ok(Self::parse(&text, &path.display().to_string())?)
    }

    fn err(&self, span: std::ops::Range<usize>, message: impl Into<String>) -> SpecError {
        SpecError {
            file: self.source.clone(),
            line: line_of(&self.text, span.start),
            message: message.into(),
        }
    }

    fn validate(&mut self) -> Result<(), SpecError> {
        let f = &self.file;
        let p = &f.plant;
        if !(*p.dt.get_ref() > 0.0 && p.dt.get_ref().is_finite()) {
            return Err(self.err(
                p.dt.span(),
                format!(
                    "field `plant.dt` must be a positive number of seconds, got {}",
                    p.dt.get_ref()
                ),
            ));
        }
        if *p.substeps.get_ref() == 0 {
            return Err(self.err(
                p.substeps.span(),
                "field `plant.substeps` must be at least 1",
            ));
        }
        if *p.horizon.get_ref() == 0 {
            return Err(self.err(
                p.horizon.span(),
                "field `plant.horizon` must be at least 1 step",
            ));
        }
        if f.bodies.is_empty() {
            return Err(SpecError {
                file: self.source.clone(),
                line: 1,
                message: "the plant has no `[[bodies]]`".into(),
            });
        }
        let mut names = BTreeMap::new();
        for b in &f.bodies {
            if names.insert(b.name.get_ref().clone(), b.kind).is_some() {
                return Err(self.err(
                    b.name.span(),
                    format!("duplicate body name `{}`", b.name.get_ref()),
                ));
            }
            if b.kind == BodyKind::Dynamic {
                match &b.mass {
                    None => {
                        return Err(self.err(
                            b.name.span(),
                            format!(
                                "dynamic body `{}` is missing field `mass`",
                                b.name.get_ref()
                            ),
                        ));
                    }
                    Some(m) if !(*m.get_ref() > 0.0 && m.get_ref().is_finite()) => {
                        return Err(self.err(
                            m.span(),
                            format!(
                                "field `mass` of body `{}` must be positive, got {}",
                                b.name.get_ref(),
                                m.get_ref()
                            ),
                        ));
                    }
                    _ => {}
                }
            }
            if let Some(i) = &b.inertia
                && !(*i.get_ref() > 0.0 && i.get_ref().is_finite())
            {
                return Err(self.err(
                    i.span(),
                    format!(
                        "field `inertia` of body `{}` must be positive, got {}",
                        b.name.get_ref(),
                        i.get_ref()
                    ),
                ));
            }
            if let Err(m) = check_shape(&b.shape) {
                return Err(self.err(
                    b.name.span(),
                    format!("shape of body `{}`: {m}", b.name.get_ref()),
                ));
            }
        }
        for b in &f.bodies {
            let Some(t) = &b.rest_on else { continue };
            let bn = b.name.get_ref();
            let Some(tb) = f.bodies.iter().find(|x| x.name.get_ref() == t.get_ref()) else {
                return Err(self.err(
                    t.span(),
                    format!(
                        "field `rest_on` of body `{bn}` refers to body `{}`, which is not declared",
                        t.get_ref()
                    ),
                ));
            };
            if t.get_ref() == bn {
                return Err(self.err(t.span(), format!("body `{bn}` cannot rest on itself")));
            }
            if b.kind != BodyKind::Dynamic || !b.contact || !tb.contact {
                return Err(self.err(
                    t.span(),
                    format!(
                        "field `rest_on` of body `{bn}`: the body must be dynamic and both `{bn}` and `{}` need `contact = true`",
                        t.get_ref()
                    ),
                ));
            }
            if f.plant.gravity[0].hypot(f.plant.gravity[1]) == 0.0 {
                return Err(self.err(
                    t.span(),
                    format!("field `rest_on` of body `{bn}` needs a non-zero `plant.gravity` (it sets the body down along gravity)"),
                ));
            }
        }
        let body_exists = |n: &Spanned<String>| -> Result<(), SpecError> {
            if names.contains_key(n.get_ref()) {
                Ok(())
            } else {
                Err(self.err(
                    n.span(),
                    format!(
                        "refers to body `{}`, which is not declared in `[[bodies]]` (bodies: {})",
                        n.get_ref(),
                        names.keys().cloned().collect::<Vec<_>>().join(", ")
                    ),
                ))
            }
        };
        let mut joint_names = BTreeMap::new();
        let mut child_of = BTreeMap::new();
        for j in &f.joints {
            body_exists(&j.parent).map_err(|e| SpecError {
                message: format!(
                    "field `parent` of joint `{}` {}",
                    j.name.get_ref(),
                    e.message
                ),
                ..e
            })?;
            body_exists(&j.child).map_err(|e| SpecError {
                message: format!(
                    "field `child` of joint `{}` {}",
                    j.name.get_ref(),
                    e.message
                ),
                ..e
            })?;
            if joint_names
                .insert(j.name.get_ref().clone(), j.kind)
                .is_some()
            {
                return Err(self.err(
                    j.name.span(),
                    format!("duplicate joint name `{}`", j.name.get_ref()),
                ));
            }
            if names[j.child.get_ref()] != BodyKind::Dynamic {
                return Err(self.err(
                    j.child.span(),
                    format!(
                        "field `child` of joint `{}`: body `{}` must be dynamic",
                        j.name.get_ref(),
                        j.child.get_ref()
                    ),
                ));
            }
            if child_of
                .insert(j.child.get_ref().clone(), j.name.get_ref().clone())
                .is_some()
            {
                return Err(self.err(
                    j.child.span(),
                    format!(
                        "body `{}` is the child of two joints; joints must form a tree",
                        j.child.get_ref()
                    ),
                ));
            }
            if j.parent.get_ref() == j.child.get_ref() {
                return Err(self.err(
                    j.child.span(),
                    format!(
                        "joint `{}` connects body `{}` to itself",
                        j.name.get_ref(),
                        j.child.get_ref()
                    ),
                ));
            }
            if j.kind == JointKind::Prismatic {
                match j.axis {
                    None => {
                        return Err(self.err(
                            j.name.span(),
                            format!(
                                "prismatic joint `{}` is missing field `axis`",
                                j.name.get_ref()
                            ),
                        ));
                    }
                    Some(a) if a[0].hypot(a[1]) < 1e-9 => {
                        return Err(self.err(
                            j.name.span(),
                            format!(
                                "field `axis` of joint `{}` must be non-zero",
                                j.name.get_ref()
                            ),
                        ));
                    }
                    _ => {}
                }
            }
            if let Some([lo, hi]) = j.limits
                && lo >= hi
            {
                return Err(self.err(
                    j.name.span(),
                    format!(
                        "field `limits` of joint `{}` must satisfy min < max, got [{lo}, {hi}]",
                        j.name.get_ref()
                    ),
                ));
            }
            if j.damping < 0.0 {
                return Err(self.err(
                    j.name.span(),
                    format!(
                        "field `damping` of joint `{}` must be ≥ 0",
                        j.name.get_ref()
                    ),
                ));
            }
        }
        let mut act_names = Vec::new();
        let mut act_kinds = Vec::new();
        for a in &f.actuators {
            let an = a.name.get_ref();
            let kind = match a.kind {
                ActuatorType::JointForce => {
                    let Some(joint) = &a.joint else {
                        return Err(self.err(
                            a.name.span(),
                            format!("joint-force actuator `{an}` is missing field `joint`"),
                        ));
                    };
                    if !joint_names.contains_key(joint) {
                        return Err(self.err(a.name.span(), format!("field `joint` of actuator `{an}` refers to joint `{joint}`, which is not declared")));
                    }
                    ActuatorKind::JointForce {
                        joint: joint.clone(),
                    }
                }
                ActuatorType::Thruster | ActuatorType::BodyTorque => {
                    let Some(body) = &a.body else {
                        return Err(self.err(
                            a.name.span(),
                            format!("actuator `{an}` is missing field `body`"),
                        ));
                    };
                    if !names.contains_key(body) {
                        return Err(self.err(a.name.span(), format!("field `body` of actuator `{an}` refers to body `{body}`, which is not declared")));
                    }
                    if a.kind == ActuatorType::BodyTorque {
                        ActuatorKind::BodyTorque { body: body.clone() }
                    } else {
                        let Some(d) = a.direction.filter(|d| d[0].hypot(d[1]) > 1e-9) else {
                            return Err(self.err(
                                a.name.span(),
                                format!("thruster `{an}` needs a non-zero field `direction`"),
                            ));
                        };
                        let n = d[0].hypot(d[1]);
                        ActuatorKind::Thruster {
                            body: body.clone(),
                            point: a.point,
                            direction: [d[0] / n, d[1] / n],
                        }
                    }
                }
            };
            if a.limit.is_some_and(|l| l.is_nan() || l <= 0.0) {
                return Err(self.err(
                    a.name.span(),
                    format!("field `limit` of actuator `{an}` must be positive"),
                ));
            }
            if act_names.contains(an) {
                return Err(self.err(a.name.span(), format!("duplicate actuator name `{an}`")));
            }
            act_names.push(an.clone());
            act_kinds.push(kind);
        }
        if f.actions.get_ref().is_empty() {
            return Err(self.err(
                f.actions.span(),
                "the action set is empty: declare at least one `[[actions]]`",
            ));
        }
        let mut levels = Vec::new();
        for a in f.actions.get_ref() {
            let mut v = vec![0.0; act_names.len()];
            for (k, val) in a.levels.get_ref() {
                match act_names.iter().position(|n| n == k) {
                    Some(i) => v[i] = *val,
                    None => {
                        return Err(self.err(
                            a.levels.span(),
                            format!(
                                "action `{}` sets level of unknown actuator `{k}` (actuators: {})",
                                a.name,
                                act_names.join(", ")
                            ),
                        ));
                    }
                }
            }
            levels.push(v);
        }
        if f.state.get_ref().is_empty() {
            return Err(self.err(
                f.state.span(),
                "the state vector is empty: declare at least one `[[state]]`",
            ));
        }
        let mut state_names: Vec<String> = Vec::new();
        for s in f.state.get_ref() {
            let q = *s.quantity.get_ref();
            match (&s.joint, &s.body) {
                (Some(j), None) => {
                    if !joint_names.contains_key(j.get_ref()) {
                        return Err(self.err(j.span(), format!("field `joint` of state `{}` refers to joint `{}`, which is not declared", s.name.get_ref(), j.get_ref())));
                    }
                    if !matches!(q, Quantity::Position | Quantity::Velocity) {
                        return Err(self.err(
                            s.quantity.span(),
                            format!(
                                "state `{}`: a joint has quantities `position` and `velocity`",
                                s.name.get_ref()
                            ),
                        ));
                    }
                }
                (None, Some(b)) => {
                    body_exists(b).map_err(|e| SpecError {
                        message: format!(
                            "field `body` of state `{}` {}",
                            s.name.get_ref(),
                            e.message
                        ),
                        ..e
                    })?;
                    if matches!(q, Quantity::Position | Quantity::Velocity) {
                        return Err(self.err(
                            s.quantity.span(),
                            format!(
                                "state `{}`: a body has quantities x, y, angle, vx, vy, omega",
                                s.name.get_ref()
                            ),
                        ));
                    }
                }
                _ => {
                    return Err(self.err(
                        s.name.span(),
                        format!(
                            "state `{}` needs exactly one of `joint` or `body`",
                            s.name.get_ref()
                        ),
                    ));
                }
            }
            if s.init[0] > s.init[1] {
                return Err(self.err(
                    s.name.span(),
                    format!(
                        "field `init` of state `{}` must be [low, high] with low ≤ high",
                        s.name.get_ref()
                    ),
                ));
            }
            if s.process_noise < 0.0 {
                return Err(self.err(
                    s.name.span(),
                    format!(
                        "field `process_noise` of state `{}` must be ≥ 0",
                        s.name.get_ref()
                    ),
                ));
            }
            if s.process_noise > 0.0 && !q.is_rate() {
                return Err(self.err(
                    s.name.span(),
                    format!(
                        "state `{}`: process noise acts on rates (velocities) only",
                        s.name.get_ref()
                    ),
                ));
            }
            if state_names.contains(s.name.get_ref()) {
                return Err(self.err(
                    s.name.span(),
                    format!("duplicate state name `{}`", s.name.get_ref()),
                ));
            }
            state_names.push(s.name.get_ref().clone());
        }
        if f.observation.get_ref().is_empty() {
            return Err(self.err(
                f.observation.span(),
                "the observation is empty: declare at least one `[[observation]]`",
            ));
        }
        for o in f.observation.get_ref() {
            if !state_names.contains(o.state.get_ref()) {
                return Err(self.err(
                    o.state.span(),
                    format!(
                        "observation `{}` refers to state `{}`, which is not declared (states: {})",
                        o.name,
                        o.state.get_ref(),
                        state_names.join(", ")
                    ),
                ));
            }
            if o.noise < 0.0 {
                return Err(self.err(
                    o.state.span(),
                    format!("field `noise` of observation `{}` must be ≥ 0", o.name),
                ));
            }
        }
        for t in &f.termination {
            match (&t.state, &t.body) {
                (Some(s), None) => {
                    if !state_names.contains(s.get_ref()) {
                        return Err(self.err(
                            s.span(),
                            format!(
                                "termination refers to state `{}`, which is not declared",
                                s.get_ref()
                            ),
                        ));
                    }
                }
                (None, Some(b)) => {
                    body_exists(b)?;
                    if !matches!(t.axis.as_deref(), Some("x") | Some("y")) {
                        return Err(self.err(
                            b.span(),
                            "a body termination needs `axis = \"x\"` or `\"y\"`",
                        ));
                    }
                }
                _ => {
                    return Err(SpecError {
                        file: self.source.clone(),
                        line: 1,
                        message: format!(
                            "termination `{}` needs exactly one of `state` or `body`",
                            t.name
                        ),
                    });
                }
            }
        }
        if let RewardSpec::Quadratic {
            q,
            r,
            target,
            bonus,
            ..
        } = &f.reward
        {
            if !bonus.is_finite() {
                return Err(SpecError {
                    file: self.source.clone(),
                    line: line_of(&self.text, self.text.find("[reward]").unwrap_or(0)),
                    message: format!("quadratic reward: `bonus` must be finite, got {bonus}"),
                });
            }
            let n = state_names.len();
            if q.len() != n
                || r.len() != act_names.len()
                || target.as_ref().is_some_and(|t| t.len() != n)
            {
                return Err(SpecError {
                    file: self.source.clone(),
                    line: line_of(&self.text, self.text.find("[reward]").unwrap_or(0)),
                    message: format!(
                        "quadratic reward: `q` needs {n} entries (one per state), `r` {} (one per actuator), `target` {n}",
                        act_names.len()
                    ),
                });
            }
        }
        self.action_levels = levels;
        self.actuators = act_kinds;
        Ok(())
    }

    /// Plant name.
    pub fn name(&self) -> &str {
        &self.file.plant.name
    }
    /// Number of discrete actions.
    pub fn num_actions(&self) -> usize {
        self.action_levels.len()
    }
    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.file.observation.get_ref().len()
    }
    /// State dimension.
    pub fn state_dim(&self) -> usize {
        self.file.state.get_ref().len()
    }
    /// Control period.
    pub fn dt(&self) -> f64 {
        *self.file.plant.dt.get_ref()
    }
    /// Truncation horizon.
    pub fn horizon(&self) -> usize {
        *self.file.plant.horizon.get_ref()
    }
    /// State variable names.
    pub fn state_names(&self) -> Vec<String> {
        self.file
            .state
            .get_ref()
            .iter()
            .map(|s| s.name.get_ref().clone())
            .collect()
    }
    /// Observation names.
    pub fn obs_names(&self) -> Vec<String> {
        self.file
            .observation
            .get_ref()
            .iter()
            .map(|o| o.name.clone())
            .collect()
    }
    /// Index of a state by name.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.file
            .state
            .get_ref()
            .iter()
            .position(|s| s.name.get_ref() == name)
    }
    /// Natural magnitude of each observation dimension (VQC input normalisation s_max).
    pub fn obs_scales(&self) -> Vec<f64> {
        self.file
            .observation
            .get_ref()
            .iter()
            .map(|o| {
                o.scale.unwrap_or_else(|| match o.func {
                    ObsFn::Cos | ObsFn::Sin => 1.0,
                    ObsFn::Identity => self
                        .state_index(o.state.get_ref())
                        .and_then(|i| self.file.state.get_ref()[i].scale)
                        .unwrap_or(1.0),
                })
            })
            .collect()
    }
    /// Default measurement-noise std per observation dimension.
    pub fn default_obs_noise(&self) -> Vec<f64> {
        self.file
            .observation
            .get_ref()
            .iter()
            .map(|o| o.noise)
            .collect()
    }
    /// Default process-noise std per state dimension.
    pub fn default_process_noise(&self) -> Vec<f64> {
        self.file
            .state
            .get_ref()
            .iter()
            .map(|s| s.process_noise)
            .collect()
    }
    /// The leading comment block of the file: the plant's card.
    pub fn card(&self) -> String {
        let mut out = String::new();
        for line in self.text.lines() {
            let t = line.trim_start();
            if let Some(rest) = t.strip_prefix('#') {
                out.push_str(rest.strip_prefix(' ').unwrap_or(rest));
                out.push('\n');
            } else if t.is_empty() {
                out.push('\n');
            } else {
                break;
            }
        }
        out.trim_end().to_string()
    }
}

fn check_shape(s: &ShapeSpec) -> Result<(), String> {
    let pos = |v: f64, what: &str| {
        if v > 0.0 && v.is_finite() {
            Ok(())
        } else {
            Err(format!("`{what}` must be positive, got {v}"))
        }
    };
    match s {
        ShapeSpec::Cuboid { half_extents } => {
            pos(half_extents[0], "half_extents")?;
            pos(half_extents[1], "half_extents")
        }
        ShapeSpec::Ball { radius } => pos(*radius, "radius"),
        ShapeSpec::Capsule {
            half_height,
            radius,
        } => {
            pos(*radius, "radius")?;
            if *half_height < 0.0 {
                return Err("`half_height` must be ≥ 0".into());
            }
            Ok(())
        }
        ShapeSpec::Polyline { points } => {
            if points.len() < 2 {
                Err("a polyline needs at least 2 points".into())
            } else {
                Ok(())
            }
        }
    }
}

/// 1-based line number of a byte offset.
pub fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The plant files compiled into the binary (every `envs/*.toml` at build time).
pub fn builtin() -> &'static [(&'static str, &'static str)] {
    include!(concat!(env!("OUT_DIR"), "/builtin_plants.rs"))
}

/// Resolves `--plant`: a path to a `.toml` file, or the name of a plant in
/// `$CPSBENCH_ENVS` (if set) or the built-in set.
pub fn resolve(name_or_path: &str) -> anyhow::Result<PlantSpec> {
    let as_path = PathBuf::from(name_or_path);
    if name_or_path.ends_with(".toml") || name_or_path.contains('/') {
        if !as_path.exists() {
            anyhow::bail!("plant file {} does not exist", as_path.display());
        }
        return PlantSpec::from_path(&as_path);
    }
    if let Ok(dir) = std::env::var("CPSBENCH_ENVS") {
        let p = Path::new(&dir).join(format!("{name_or_path}.toml"));
        if p.exists() {
            return PlantSpec::from_path(&p);
        }
    }
    if let Some((_, text)) = builtin().iter().find(|(n, _)| *n == name_or_path) {
        return Ok(PlantSpec::parse(
            text,
            &format!("envs/{name_or_path}.toml"),
        )?);
    }
    anyhow::bail!(
        "unknown plant `{name_or_path}`; available plants: {} (or pass a path to a .toml file)",
        available().join(", ")
    )
}

/// Names of every plant that `--plant NAME` accepts.
pub fn available() -> Vec<String> {
    let mut v: Vec<String> = builtin().iter().map(|(n, _)| n.to_string()).collect();
    if let Ok(dir) = std::env::var("CPSBENCH_ENVS")
        && let Ok(rd) = std::fs::read_dir(dir)
    {
        for e in rd.flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "toml")
                && let Some(s) = p.file_stem()
            {
                v.push(s.to_string_lossy().into_owned());
            }
        }
    }
    v.sort();
    v.dedup();
    v
}
