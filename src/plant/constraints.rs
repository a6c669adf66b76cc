//! Terminations and safety constraints: the same signals (a state, a body
//! point, and for constraints an actuator's rate of change) tested against
//! bounds after every step. A termination ends the episode; a constraint is
//! only counted ([`Outcome::violated`](super::Outcome::violated)), as
//! safe-control-gym and realworldrl_suite report constraint violations.
//!
//! Both read the *episode's* model, so a perturbed body size moves the body
//! points they test with it.

use super::model::{Signal, Termination};
use super::{Env, refresh_poses};

impl Env {
    /// Whether the step just taken broke any `[[constraint]]` of the plant.
    pub(super) fn violates(&mut self) -> bool {
        self.any_outside(true)
    }

    /// Whether any termination (`constraints = false`) or constraint has its
    /// signal outside its bounds at the current state and applied levels.
    pub(super) fn any_outside(&mut self, constraints: bool) -> bool {
        // An Arc clone (no allocation) so the model can be read while poses update.
        let spec = self
            .episode_spec
            .clone()
            .unwrap_or_else(|| self.spec.clone());
        let m = spec.model();
        let list = if constraints {
            &m.constraints
        } else {
            &m.terminations
        };
        let outside = |v: f64, t: &Termination| v < t.low || v > t.high;
        let mut points = false;
        for t in list {
            let v = match t.signal {
                Signal::State(i) => self.state[i],
                Signal::ActuatorRate(a) => self.levels[a] - self.prev_levels[a],
                Signal::BodyPoint { .. } => {
                    points = true;
                    continue;
                }
            };
            if outside(v, t) {
                return true;
            }
        }
        if !points {
            return false;
        }
        refresh_poses(
            &mut *self.dynamics,
            self.kinematics.as_mut(),
            &self.state,
            &mut self.poses,
        );
        for t in list {
            if let Signal::BodyPoint { body, point, axis } = t.signal {
                let [x, y, a] = self.poses[body];
                let (s, c) = a.sin_cos();
                let w = [
                    x + c * point[0] - s * point[1],
                    y + s * point[0] + c * point[1],
                ];
                if outside(w[axis], t) {
                    return true;
                }
            }
        }
        false
    }
}
