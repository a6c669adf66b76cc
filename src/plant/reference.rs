//! Closed-form reference models (`--backend reference`).
//!
//! Each is the textbook equations of a plant, integrated exactly the way
//! Gymnasium integrates them, so that (a) fixtures recorded from Gymnasium can
//! be replayed bit-for-bit-ish (to 1e-6), and (b) the rapier backend can be
//! measured against a model whose error is known. Parameters are read from the
//! same plant file, so a modified `cartpole.toml` changes both backends alike.

use super::Dynamics;
use super::spec::{ActuatorKind, JointKind, PlantSpec};

/// Builds the reference model named in `[plant] reference = "..."`.
pub fn build(spec: &PlantSpec) -> anyhow::Result<Box<dyn Dynamics>> {
    match spec.file.plant.reference.as_deref() {
        Some("cartpole") => Ok(Box::new(CartPole::from_spec(spec)?)),
        Some(other) => anyhow::bail!(
            "{}: unknown reference model `{other}` in field `plant.reference` (known: cartpole)",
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
        let f = &spec.file;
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
            .find(|j| j.kind == JointKind::Prismatic)
            .ok_or_else(|| bad("needs a prismatic joint"))?;
        let hinge = f
            .joints
            .iter()
            .find(|j| j.kind == JointKind::Revolute)
            .ok_or_else(|| bad("needs a revolute joint"))?;
        let mass = |name: &str| {
            f.bodies
                .iter()
                .find(|b| b.name.get_ref() == name)
                .and_then(|b| b.mass.as_ref().map(|m| *m.get_ref()))
                .unwrap_or(0.0)
        };
        let force_actuator = spec
            .actuators
            .iter()
            .position(|a| matches!(a, ActuatorKind::JointForce { joint } if joint == slider.name.get_ref()))
            .ok_or_else(|| bad("needs a joint-force actuator on the prismatic joint"))?;
        // The pivot-to-centre distance: the pole's body origin is its centre of mass.
        let length = hinge.anchor_child[0].hypot(hinge.anchor_child[1]);
        Ok(CartPole {
            gravity: -f.plant.gravity[1],
            masscart: mass(slider.child.get_ref()),
            masspole: mass(hinge.child.get_ref()),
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
