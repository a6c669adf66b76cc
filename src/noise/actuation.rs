//! Level shaping on the actuator side: saturation, and the plant file's own
//! bias and limit (always the last stage, since they are the hardware).

use super::{ActuatorChannel, ActuatorCtx, Command};

/// Every actuator level clamped to ±`limit` (`actuator_saturation`), before
/// the file's bias is added.
pub struct Saturation {
    limit: f64,
}

impl Saturation {
    /// Clamps to ±`limit`.
    pub fn new(limit: f64) -> Self {
        Saturation { limit }
    }
}

impl ActuatorChannel for Saturation {
    fn reset(&mut self, _seed: u64) {}

    fn apply(&mut self, cmd: &mut Command<'_>, _ctx: &ActuatorCtx) {
        for u in cmd.levels.iter_mut() {
            *u = u.clamp(-self.limit, self.limit);
        }
    }
}

/// The plant file's `bias` (e.g. a quadrotor's hover thrust) added to each
/// level, then its `limit` clamp.
pub struct BiasLimit {
    per_actuator: Vec<(f64, Option<f64>)>,
}

impl BiasLimit {
    /// One (bias, limit) per actuator.
    pub fn new(per_actuator: Vec<(f64, Option<f64>)>) -> Self {
        BiasLimit { per_actuator }
    }
}

impl ActuatorChannel for BiasLimit {
    fn reset(&mut self, _seed: u64) {}

    fn apply(&mut self, cmd: &mut Command<'_>, _ctx: &ActuatorCtx) {
        for (u, (bias, limit)) in cmd.levels.iter_mut().zip(&self.per_actuator) {
            *u += bias;
            if let Some(l) = limit {
                *u = u.clamp(-l, *l);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CTX: ActuatorCtx = ActuatorCtx {
        t: 0,
        last_applied: 0,
    };

    #[test]
    fn saturation_clamps_every_level() {
        let mut u = [-3.0, 0.5, 2.0];
        let mut cmd = Command {
            action: 0,
            levels: &mut u,
        };
        Saturation::new(1.0).apply(&mut cmd, &CTX);
        assert_eq!(u, [-1.0, 0.5, 1.0]);
    }

    #[test]
    fn bias_is_added_before_the_limit() {
        let mut u = [0.5, 0.5];
        let mut cmd = Command {
            action: 0,
            levels: &mut u,
        };
        BiasLimit::new(vec![(1.0, Some(1.2)), (-0.25, None)]).apply(&mut cmd, &CTX);
        assert_eq!(u, [1.2, 0.25]);
    }
}
