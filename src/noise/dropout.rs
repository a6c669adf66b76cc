//! Dropouts: a sensor that repeats its last observation, an actuator that
//! drops the commanded action.

use super::{ActuatorChannel, ActuatorCtx, Command, DropoutFallback, SensorChannel, SensorCtx};
use crate::rng::{self, Rng};

/// With probability `p` per step the previously delivered observation is
/// repeated. Draws from the `faults` stream, one uniform per step.
pub struct SensorDropout {
    p: f64,
    last: Vec<f64>,
    rng: Rng,
}

impl SensorDropout {
    /// Drops a reading with probability `p`.
    pub fn new(p: f64) -> Self {
        SensorDropout {
            p,
            last: Vec::new(),
            rng: rng::stream(0, "faults"),
        }
    }
}

impl SensorChannel for SensorDropout {
    fn reset(&mut self, seed: u64, y0: &mut [f64], _ctx: &SensorCtx<'_>) {
        self.rng = rng::stream(seed, "faults");
        // Replaced, not appended: the buffer outlives episodes.
        self.last.clear();
        self.last.extend_from_slice(y0);
    }

    fn apply(&mut self, y: &mut [f64], _ctx: &SensorCtx<'_>) {
        let dropped = self.p > 0.0 && rng::uniform(&mut self.rng, 0.0, 1.0) < self.p;
        if dropped {
            y.copy_from_slice(&self.last);
        } else {
            self.last.copy_from_slice(y);
        }
    }
}

/// With probability `p` per step the commanded action is replaced by the
/// no-op action or by the last applied one ([`DropoutFallback`]); on a
/// continuous plant (no action list) by zero levels or the levels it let
/// through last. Draws from
/// the `actuator-faults` stream, a stream of its own, so that switching
/// actuator dropout on does not move which observations the sensor drops.
pub struct ActuatorDropout {
    p: f64,
    fallback: DropoutFallback,
    noop: usize,
    action_levels: Vec<Vec<f64>>,
    /// Continuous plants: the levels that left this channel at the last step.
    last: Vec<f64>,
    rng: Rng,
}

impl ActuatorDropout {
    /// Drops with probability `p`; `action_levels` are the plant's levels per action.
    pub fn new(
        p: f64,
        fallback: DropoutFallback,
        noop: usize,
        action_levels: Vec<Vec<f64>>,
    ) -> Self {
        ActuatorDropout {
            p,
            fallback,
            noop,
            action_levels,
            last: Vec::new(),
            rng: rng::stream(0, "actuator-faults"),
        }
    }
}

impl ActuatorChannel for ActuatorDropout {
    fn reset(&mut self, seed: u64) {
        self.rng = rng::stream(seed, "actuator-faults");
        self.last.fill(0.0);
    }

    fn apply(&mut self, cmd: &mut Command<'_>, ctx: &ActuatorCtx) {
        let dropped = self.p > 0.0 && rng::uniform(&mut self.rng, 0.0, 1.0) < self.p;
        if self.action_levels.is_empty() {
            // A continuous command: no action to fall back to, only levels.
            if self.last.len() != cmd.levels.len() {
                self.last = vec![0.0; cmd.levels.len()];
            }
            if dropped {
                match self.fallback {
                    DropoutFallback::Noop => cmd.levels.fill(0.0),
                    DropoutFallback::Last => cmd.levels.copy_from_slice(&self.last),
                }
            }
            self.last.copy_from_slice(cmd.levels);
            return;
        }
        if dropped {
            cmd.action = match self.fallback {
                DropoutFallback::Noop => self.noop,
                DropoutFallback::Last => ctx.last_applied,
            };
            cmd.levels.copy_from_slice(&self.action_levels[cmd.action]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_dropout_repeats_the_last_delivered_reading() {
        let ctx = SensorCtx { t: 0, state: &[] };
        let mut d = SensorDropout::new(0.5);
        let mut y = [0.0];
        d.reset(3, &mut y, &ctx);
        let mut r = rng::stream(3, "faults");
        let mut last = 0.0;
        for t in 1..200 {
            let mut y = [t as f64];
            d.apply(&mut y, &ctx);
            let dropped = rng::uniform(&mut r, 0.0, 1.0) < 0.5;
            let want = if dropped { last } else { t as f64 };
            assert_eq!(y[0], want);
            last = want;
        }
    }

    #[test]
    fn sensor_dropout_survives_many_episodes() {
        // The held reading is replaced at every reset (it once grew by one
        // observation per episode and panicked at the second episode's step).
        let ctx = SensorCtx { t: 0, state: &[] };
        let mut d = SensorDropout::new(1.0);
        for episode in 0..4 {
            let mut y0 = [episode as f64, 1.0];
            d.reset(episode, &mut y0, &ctx);
            let mut y = [9.0, 9.0];
            d.apply(&mut y, &ctx);
            assert_eq!(y, [episode as f64, 1.0]);
        }
    }

    #[test]
    fn actuator_dropout_falls_back_to_noop_or_last() {
        let levels = vec![vec![-1.0], vec![0.0], vec![1.0]];
        for fallback in [DropoutFallback::Noop, DropoutFallback::Last] {
            let mut d = ActuatorDropout::new(1.0, fallback, 1, levels.clone());
            d.reset(0);
            let mut u = [1.0];
            let mut cmd = Command {
                action: 2,
                levels: &mut u,
            };
            d.apply(
                &mut cmd,
                &ActuatorCtx {
                    t: 3,
                    last_applied: 0,
                },
            );
            let want = if fallback == DropoutFallback::Noop {
                1
            } else {
                0
            };
            assert_eq!(cmd.action, want);
            assert_eq!(u, [levels[want][0]]);
        }
    }

    #[test]
    fn actuator_dropout_draws_from_its_own_stream() {
        let mut d = ActuatorDropout::new(0.3, DropoutFallback::Noop, 1, vec![vec![0.0]; 3]);
        d.reset(11);
        let mut r = rng::stream(11, "actuator-faults");
        let ctx = ActuatorCtx {
            t: 0,
            last_applied: 1,
        };
        for _ in 0..100 {
            let mut u = [0.0];
            let mut cmd = Command {
                action: 0,
                levels: &mut u,
            };
            d.apply(&mut cmd, &ctx);
            let dropped = rng::uniform(&mut r, 0.0, 1.0) < 0.3;
            assert_eq!(cmd.action, if dropped { 1 } else { 0 });
        }
    }
}
