//! Closed-form reference models (`--backend reference`).
//!
//! Each is the textbook equations of a plant, integrated exactly the way
//! Gymnasium integrates them, so that (a) fixtures recorded from Gymnasium can
//! be replayed bit-for-bit-ish (to 1e-6), and (b) the rapier backend can be
//! measured against a model whose error is known. Parameters are read from the
//! same plant file, so a modified `cartpole.toml` changes both backends alike.

use std::f64::consts::PI;

#[path = "reference_mountain_car.rs"]
mod mountain_car;
pub use mountain_car::MountainCar;

use super::Dynamics;
use super::PlantSpec;
use super::model::{ActuatorTarget, BodyKind, Joint, JointKind};

/// Builds the reference model named in `[plant] reference = "..."`.
pub fn build(spec: &PlantSpec) -> anyhow::Result<Box<dyn Dynamics>> {
    match spec.model().reference.as_deref() {
        Some("cartpole") => Ok(Box::new(CartPole::from_spec(spec)?)),
        Some("acrobot") => Ok(Box::new(Acrobot::from_spec(spec)?)),
        Some("pendulum") => Ok(Box::new(Pendulum::from_spec(spec)?)),
        Some("mountain-car") => Ok(Box::new(MountainCar::from_spec(spec)?)),
        Some(other) => anyhow::bail!(
            "{}: unknown reference model `{other}` in field `plant.reference` (known: cartpole, acrobot, pendulum, mountain-car)",
            spec.source
        ),
        None => anyhow::bail!(
            "plant `{}` has no closed-form reference model (no `reference` in its [plant] table); use --backend rapier",
            spec.name()
        ),
    }
}

/// Gymnasium's CartPole-v1 dynamics (Barto, Sutton & Anderson 1983, with the
/// corrected equations of Florian 2007), explicit Euler with `tau = dt`.
///
/// State order: (x, ẋ, θ, θ̇), θ positive clockwise (pole leaning towards +x).
#[derive(Debug, Clone)]
pub struct CartPole {
    /// Gravity magnitude (m/s²).
    pub gravity: f64,
    /// Cart mass.
    pub masscart: f64,
    /// Pole mass.
    pub masspole: f64,
    /// Half the pole length: pivot to centre of mass.
    pub length: f64,
    /// Integration step.
    pub tau: f64,
    /// Index of the cart-force actuator in the actuator vector.
    force_actuator: usize,
    state: [f64; 4],
}

impl CartPole {
    /// Reads masses, pole half-length, gravity and dt from a cart-pole plant file.
    pub fn from_spec(spec: &PlantSpec) -> anyhow::Result<Self> {
        let f = spec.model();
        let bad = |m: &str| anyhow::anyhow!("{}: reference model `cartpole`: {m}", spec.source);
        let names = spec.state_names();
        if names != ["x", "x_dot", "theta", "theta_dot"] {
            return Err(bad(
                "needs states named x, x_dot, theta, theta_dot in that order",
            ));
        }
        let slider = f
            .joints
            .iter()
            .position(|j| j.kind == JointKind::Prismatic)
            .ok_or_else(|| bad("needs a prismatic joint"))?;
        let hinge = f
            .joints
            .iter()
            .find(|j| j.kind == JointKind::Revolute)
            .ok_or_else(|| bad("needs a revolute joint"))?;
        let force_actuator = f
            .actuators
            .iter()
            .position(|a| a.target == ActuatorTarget::JointForce { joint: slider })
            .ok_or_else(|| bad("needs a joint-force actuator on the prismatic joint"))?;
        let slider = &f.joints[slider];
        // The pivot-to-centre distance: the pole's body origin is its centre of mass.
        let length = hinge.anchor_child[0].hypot(hinge.anchor_child[1]);
        // The equations divide by it: a hinge at the pole's centre (e.g. a
        // missing `anchor_child`) would turn the first step into NaN.
        if length <= 0.0 {
            return Err(bad(
                "the revolute joint's `anchor_child` must be away from the pole's centre of mass (the pole half-length is its distance), got [0, 0]",
            ));
        }
        Ok(CartPole {
            gravity: -f.gravity[1],
            masscart: f.bodies[slider.child].mass,
            masspole: f.bodies[hinge.child].mass,
            length,
            tau: spec.dt(),
            force_actuator,
            state: [0.0; 4],
        })
    }

    /// Continuous-time derivative (ẋ, ẍ, θ̇, θ̈) under cart force `force` — the exact ODE.
    pub fn derivative(&self, s: [f64; 4], force: f64) -> [f64; 4] {
        let (xacc, thetaacc) = self.accelerations(s, force);
        [s[1], xacc, s[3], thetaacc]
    }

    fn accelerations(&self, s: [f64; 4], force: f64) -> (f64, f64) {
        // Written in Gymnasium's exact operation order so float64 results match.
        let total_mass = self.masspole + self.masscart;
        let polemass_length = self.masspole * self.length;
        let (theta, theta_dot) = (s[2], s[3]);
        let costheta = theta.cos();
        let sintheta = theta.sin();
        let temp = (force + polemass_length * (theta_dot * theta_dot) * sintheta) / total_mass;
        let thetaacc = (self.gravity * sintheta - costheta * temp)
            / (self.length * (4.0 / 3.0 - self.masspole * (costheta * costheta) / total_mass));
        let xacc = temp - polemass_length * thetaacc * costheta / total_mass;
        (xacc, thetaacc)
    }
}

impl Dynamics for CartPole {
    fn set_state(&mut self, state: &[f64]) {
        self.state.copy_from_slice(&state[..4]);
    }
    fn derivative(&self, state: &[f64], levels: &[f64]) -> Option<Vec<f64>> {
        let s = [state[0], state[1], state[2], state[3]];
        Some(CartPole::derivative(self, s, levels[self.force_actuator]).to_vec())
    }
    fn state(&self, out: &mut [f64]) {
        out[..4].copy_from_slice(&self.state);
    }
    fn step(&mut self, levels: &[f64]) {
        let force = levels[self.force_actuator];
        let (xacc, thetaacc) = self.accelerations(self.state, force);
        let [x, x_dot, theta, theta_dot] = self.state;
        self.state = [
            x + self.tau * x_dot,
            x_dot + self.tau * xacc,
            theta + self.tau * theta_dot,
            theta_dot + self.tau * thetaacc,
        ];
    }
    fn body_poses(&mut self, _out: &mut Vec<[f64; 3]>) -> bool {
        false
    }
}

/// The pieces of a plant the pendulum-like references read: a chain of
/// revolute joints from a fixed body, with masses, inertias and anchors.
struct Chain<'a> {
    spec: &'a PlantSpec,
    model: &'static str,
}

impl<'a> Chain<'a> {
    fn bad(&self, m: &str) -> anyhow::Error {
        anyhow::anyhow!(
            "{}: reference model `{}`: {m}",
            self.spec.source,
            self.model
        )
    }

    /// Checks the state names and that every state is the raw joint coordinate
    /// (gain 1, offset 0), since the reference integrates those coordinates.
    fn states(&self, want: &[&str]) -> anyhow::Result<()> {
        if self.spec.state_names() != want {
            return Err(self.bad(&format!(
                "needs states named {} in that order",
                want.join(", ")
            )));
        }
        for s in &self.spec.model().states {
            if s.gain != 1.0 || s.offset != 0.0 {
                return Err(self.bad(&format!(
                    "state `{}` must have gain 1 and offset 0 (the reference integrates raw joint coordinates)",
                    s.name
                )));
            }
        }
        Ok(())
    }

    /// The first revolute joint whose parent is a fixed body, as an index.
    fn joint_from_fixed(&self) -> anyhow::Result<usize> {
        let m = self.spec.model();
        m.joints
            .iter()
            .position(|j| {
                j.kind == JointKind::Revolute && m.bodies[j.parent].kind == BodyKind::Fixed
            })
            .ok_or_else(|| self.bad("needs a revolute joint from a fixed body"))
    }

    /// The first revolute joint whose parent is body `parent`, as an index.
    fn joint_from(&self, parent: usize) -> anyhow::Result<usize> {
        let m = self.spec.model();
        m.joints
            .iter()
            .position(|j| j.kind == JointKind::Revolute && j.parent == parent)
            .ok_or_else(|| {
                self.bad(&format!(
                    "needs a revolute joint on body `{}`",
                    m.bodies[parent].name
                ))
            })
    }

    fn joint(&self, j: usize) -> &'a Joint {
        &self.spec.model().joints[j]
    }

    /// (mass, inertia about the centre of mass) of a body; the inertia must be explicit.
    fn mass_inertia(&self, body: usize) -> anyhow::Result<(f64, f64)> {
        let b = &self.spec.model().bodies[body];
        match b.inertia {
            Some(i) => Ok((b.mass, i)),
            None => Err(self.bad(&format!(
                "body `{}` needs explicit `mass` and `inertia`",
                b.name
            ))),
        }
    }

    fn torque_actuator(&self, joint: usize) -> anyhow::Result<usize> {
        self.spec
            .model()
            .actuators
            .iter()
            .position(|a| a.target == ActuatorTarget::JointForce { joint })
            .ok_or_else(|| {
                self.bad(&format!(
                    "needs a joint-force actuator on joint `{}`",
                    self.joint(joint).name
                ))
            })
    }
}

fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// Gymnasium's `wrap(x, m, M)`: shifts by the period until x ∈ [m, M].
fn gym_wrap(mut x: f64, m: f64, big_m: f64) -> f64 {
    let diff = big_m - m;
    while x > big_m {
        x -= diff;
    }
    while x < m {
        x += diff;
    }
    x
}

/// Gymnasium's Acrobot-v1 with the "book" dynamics (Sutton & Barto), one RK4
/// step of `dt` per control step, then θ wrapped into [−π, π] and θ̇ clipped.
///
/// State order: (θ1, θ2, θ̇1, θ̇2), θ1 = 0 hanging straight down, θ2 relative
/// to link 1, both counter-clockwise. The torque acts on joint 2 only.
#[derive(Debug, Clone)]
pub struct Acrobot {
    /// Link masses.
    pub m1: f64,
    /// Mass of link 2.
    pub m2: f64,
    /// Length of link 1 (shoulder to elbow).
    pub l1: f64,
    /// Shoulder to link 1's centre of mass.
    pub lc1: f64,
    /// Elbow to link 2's centre of mass.
    pub lc2: f64,
    /// Link 1's moment of inertia about its centre of mass.
    pub i1: f64,
    /// Link 2's moment of inertia about its centre of mass.
    pub i2: f64,
    /// Gravity magnitude.
    pub g: f64,
    /// Control step (one RK4 step).
    pub dt: f64,
    /// Velocity bounds (θ̇1, θ̇2), applied after each step.
    pub max_vel: [f64; 2],
    torque_actuator: usize,
    state: [f64; 4],
}

impl Acrobot {
    /// Reads link masses, inertias, lengths, gravity, dt and the velocity bounds from an acrobot plant file.
    pub fn from_spec(spec: &PlantSpec) -> anyhow::Result<Self> {
        let c = Chain {
            spec,
            model: "acrobot",
        };
        c.states(&["theta1", "theta2", "theta1_dot", "theta2_dot"])?;
        let shoulder = c.joint(c.joint_from_fixed()?);
        let elbow_i = c.joint_from(shoulder.child)?;
        let elbow = c.joint(elbow_i);
        let (m1, i1) = c.mass_inertia(shoulder.child)?;
        let (m2, i2) = c.mass_inertia(elbow.child)?;
        let a = shoulder.anchor_child;
        let b = elbow.anchor_parent;
        Ok(Acrobot {
            m1,
            m2,
            l1: norm([b[0] - a[0], b[1] - a[1]]),
            lc1: norm(a),
            lc2: norm(elbow.anchor_child),
            i1,
            i2,
            g: -spec.model().gravity[1],
            dt: spec.dt(),
            max_vel: [
                shoulder.max_speed.unwrap_or(f64::INFINITY),
                elbow.max_speed.unwrap_or(f64::INFINITY),
            ],
            torque_actuator: c.torque_actuator(elbow_i)?,
            state: [0.0; 4],
        })
    }

    /// Continuous-time derivative (θ̇1, θ̇2, θ̈1, θ̈2) under elbow torque `a` — the exact ODE,
    /// written in Gymnasium's operation order (`_dsdt`, book variant) so float64 results match.
    pub fn derivative(&self, s: [f64; 4], a: f64) -> [f64; 4] {
        let (m1, m2, l1, lc1, lc2, i1, i2, g) = (
            self.m1, self.m2, self.l1, self.lc1, self.lc2, self.i1, self.i2, self.g,
        );
        let [theta1, theta2, dtheta1, dtheta2] = s;
        let d1 =
            m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * theta2.cos()) + i1 + i2;
        let d2 = m2 * (lc2 * lc2 + l1 * lc2 * theta2.cos()) + i2;
        let phi2 = m2 * lc2 * g * (theta1 + theta2 - PI / 2.0).cos();
        let phi1 = -m2 * l1 * lc2 * (dtheta2 * dtheta2) * theta2.sin()
            - 2.0 * m2 * l1 * lc2 * dtheta2 * dtheta1 * theta2.sin()
            + (m1 * lc1 + m2 * l1) * g * (theta1 - PI / 2.0).cos()
            + phi2;
        let ddtheta2 =
            (a + d2 / d1 * phi1 - m2 * l1 * lc2 * (dtheta1 * dtheta1) * theta2.sin() - phi2)
                / (m2 * lc2 * lc2 + i2 - d2 * d2 / d1);
        let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
        [dtheta1, dtheta2, ddtheta1, ddtheta2]
    }

    /// One classical RK4 step of length `h` (Gymnasium's `rk4` over `[0, h]`).
    pub fn rk4(&self, y0: [f64; 4], a: f64, h: f64) -> [f64; 4] {
        let dt2 = h / 2.0;
        let add = |y: [f64; 4], k: [f64; 4], c: f64| std::array::from_fn(|i| y[i] + c * k[i]);
        let k1 = self.derivative(y0, a);
        let k2 = self.derivative(add(y0, k1, dt2), a);
        let k3 = self.derivative(add(y0, k2, dt2), a);
        let k4 = self.derivative(add(y0, k3, h), a);
        std::array::from_fn(|i| y0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }
}

impl Dynamics for Acrobot {
    fn set_state(&mut self, state: &[f64]) {
        self.state.copy_from_slice(&state[..4]);
    }
    fn state(&self, out: &mut [f64]) {
        out[..4].copy_from_slice(&self.state);
    }
    fn step(&mut self, levels: &[f64]) {
        let mut ns = self.rk4(self.state, levels[self.torque_actuator], self.dt);
        ns[0] = gym_wrap(ns[0], -PI, PI);
        ns[1] = gym_wrap(ns[1], -PI, PI);
        ns[2] = ns[2].max(-self.max_vel[0]).min(self.max_vel[0]);
        ns[3] = ns[3].max(-self.max_vel[1]).min(self.max_vel[1]);
        self.state = ns;
    }
    fn body_poses(&mut self, _out: &mut Vec<[f64; 3]>) -> bool {
        false
    }
}

/// Gymnasium's Pendulum-v1: a uniform rod on a pivot, θ = 0 upright,
/// θ̈ = (m g l_c sin θ + u) / I_pivot with I_pivot = I + m l_c² (for Gymnasium's
/// m = l = 1 rod: 3g/(2l) sin θ + 3u/(ml²)), semi-implicit Euler:
/// θ̇' = clip(θ̇ + θ̈ dt, ±max), θ' = θ + θ̇' dt.
///
/// State order (θ, θ̇). θ is integrated unwrapped (as Gymnasium does) and
/// reported wrapped if the plant file's `theta` state has `wrap = true`.
#[derive(Debug, Clone)]
pub struct Pendulum {
    /// Angular acceleration per unit sin θ: m g l_c / I_pivot.
    pub gravity_coeff: f64,
    /// Angular acceleration per unit torque: 1 / I_pivot.
    pub torque_coeff: f64,
    /// Control step.
    pub dt: f64,
    /// Speed bound.
    pub max_speed: f64,
    wrap: bool,
    torque_actuator: usize,
    state: [f64; 2],
}

impl Pendulum {
    /// Reads mass, inertia, pivot distance, gravity, dt and the speed bound from a pendulum plant file.
    pub fn from_spec(spec: &PlantSpec) -> anyhow::Result<Self> {
        let c = Chain {
            spec,
            model: "pendulum",
        };
        c.states(&["theta", "theta_dot"])?;
        let pivot_i = c.joint_from_fixed()?;
        let pivot = c.joint(pivot_i);
        let (m, i) = c.mass_inertia(pivot.child)?;
        let lc = norm(pivot.anchor_child);
        let g = -spec.model().gravity[1];
        let i_pivot = i + m * lc * lc;
        Ok(Pendulum {
            gravity_coeff: m * g * lc / i_pivot,
            torque_coeff: 1.0 / i_pivot,
            dt: spec.dt(),
            max_speed: pivot.max_speed.unwrap_or(f64::INFINITY),
            wrap: spec.model().states[0].wrap,
            torque_actuator: c.torque_actuator(pivot_i)?,
            state: [0.0; 2],
        })
    }
}

impl Dynamics for Pendulum {
    fn set_state(&mut self, state: &[f64]) {
        self.state.copy_from_slice(&state[..2]);
    }
    fn state(&self, out: &mut [f64]) {
        out[0] = if self.wrap {
            super::wrap_angle(self.state[0])
        } else {
            self.state[0]
        };
        out[1] = self.state[1];
    }
    fn step(&mut self, levels: &[f64]) {
        let u = levels[self.torque_actuator];
        let [th, thdot] = self.state;
        // Gymnasium's action is a float32 array and NumPy keeps `3.0 / (m l²) * u`
        // in float32: round the torque term as it does (exact for ±2, 0).
        let torque = (self.torque_coeff as f32 * u as f32) as f64;
        let newthdot = (thdot + (self.gravity_coeff * th.sin() + torque) * self.dt)
            .clamp(-self.max_speed, self.max_speed);
        self.state = [th + newthdot * self.dt, newthdot];
    }
    fn body_poses(&mut self, _out: &mut Vec<[f64; 3]>) -> bool {
        false
    }
}
