//! Actuator faults: loss of effectiveness, lock-in-place, hard-over, float,
//! dropout, saturation, rate limit and delay, on the actuator *levels* (the
//! forces and torques) of one actuator or all of them. The discrete action
//! index is left alone: it is what the agent commanded.

use super::{FaultKind, LossFallback, Window};
use crate::noise::{ActuatorChannel, ActuatorCtx, Command};
use crate::rng::{self, Rng};

/// One actuator fault on a set of actuators.
pub struct ActuatorFault {
    kind: FaultKind,
    dims: Vec<usize>,
    value: f64,
    fallback: LossFallback,
    window: Window,
    /// This stage's output at the previous step, per actuator (0 after a reset).
    last: Vec<f64>,
    /// The level a lock-in-place froze, per actuator.
    held: Vec<f64>,
    was_active: bool,
    /// Delay: the last `hi + 1` commands, newest at `head`; bounds `lo..=hi`.
    ring: Vec<Vec<f64>>,
    head: usize,
    delay: (usize, usize),
    jitter: Rng,
    jitter_stream: String,
}

impl ActuatorFault {
    /// A fault of `kind` on `dims` of `n` actuators.
    pub fn new(
        kind: FaultKind,
        dims: Vec<usize>,
        n: usize,
        value: Option<f64>,
        fallback: LossFallback,
        delay: (usize, usize),
        window: Window,
    ) -> Self {
        let jitter_stream = format!("{}-jitter", window.stream);
        let depth = if kind == FaultKind::ActuatorDelay {
            delay.1 + 1
        } else {
            1
        };
        ActuatorFault {
            kind,
            dims,
            value: value.unwrap_or(0.0),
            fallback,
            window,
            last: vec![0.0; n],
            held: vec![0.0; n],
            was_active: false,
            ring: vec![vec![0.0; n]; depth],
            head: 0,
            delay,
            jitter: rng::stream(0, &jitter_stream),
            jitter_stream,
        }
    }

    /// The delayed command for this step (after recording the current one).
    fn delayed(&mut self, levels: &[f64]) -> usize {
        let n = self.ring.len();
        self.head = (self.head + 1) % n;
        self.ring[self.head].copy_from_slice(levels);
        let d = super::draw_delay(&mut self.jitter, self.delay.0, self.delay.1);
        (self.head + n - d) % n
    }
}

impl ActuatorChannel for ActuatorFault {
    fn reset(&mut self, seed: u64) {
        self.window.reset(seed);
        self.jitter = rng::stream(seed, &self.jitter_stream);
        self.last.iter_mut().for_each(|v| *v = 0.0);
        self.held.iter_mut().for_each(|v| *v = 0.0);
        // Before the first command the actuators were at rest.
        self.ring
            .iter_mut()
            .for_each(|r| r.iter_mut().for_each(|v| *v = 0.0));
        self.head = 0;
        self.was_active = false;
    }

    fn apply(&mut self, cmd: &mut Command<'_>, ctx: &ActuatorCtx) {
        let slot = if self.kind == FaultKind::ActuatorDelay {
            Some(self.delayed(cmd.levels))
        } else {
            None
        };
        let active = self.window.active(ctx.t);
        if active {
            let v = self.value;
            for &d in &self.dims {
                let u = cmd.levels[d];
                cmd.levels[d] = match self.kind {
                    FaultKind::LossOfEffectiveness => u * v,
                    FaultKind::LockInPlace => {
                        if !self.was_active {
                            self.held[d] = self.last[d];
                        }
                        self.held[d]
                    }
                    FaultKind::HardOver => v,
                    FaultKind::ActuatorFloat => 0.0,
                    FaultKind::ActuatorDropout => match self.fallback {
                        LossFallback::Zero => 0.0,
                        LossFallback::Hold => self.last[d],
                    },
                    FaultKind::ActuatorSaturation => u.clamp(-v, v),
                    FaultKind::RateLimit => u.clamp(self.last[d] - v, self.last[d] + v),
                    FaultKind::ActuatorDelay => self.ring[slot.expect("delay slot")][d],
                    _ => unreachable!("not an actuator fault: {:?}", self.kind),
                };
            }
        }
        self.was_active = active;
        self.last.copy_from_slice(cmd.levels);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Levels out of the fault for commands 1, 2, 3, … on actuator 0 of 2,
    /// with the fault active at steps 2..5.
    fn run(
        kind: FaultKind,
        value: Option<f64>,
        fallback: LossFallback,
        delay: (usize, usize),
    ) -> Vec<f64> {
        let w = Window::new(2, Some(3), 1.0, "fault-0".into());
        let mut f = ActuatorFault::new(kind, vec![0], 2, value, fallback, delay, w);
        f.reset(5);
        (0..6)
            .map(|t| {
                let mut u = [1.0 + t as f64, -7.0];
                let mut cmd = Command {
                    action: 0,
                    levels: &mut u,
                };
                f.apply(&mut cmd, &ActuatorCtx { t, last_applied: 0 });
                assert_eq!(u[1], -7.0, "the other actuator is untouched");
                u[0]
            })
            .collect()
    }

    #[test]
    fn each_actuator_fault_rewrites_only_its_window_and_actuator() {
        let (z, h, nd) = (LossFallback::Zero, LossFallback::Hold, (0, 0));
        use FaultKind::*;
        assert_eq!(
            run(LossOfEffectiveness, Some(0.5), z, nd),
            [1.0, 2.0, 1.5, 2.0, 2.5, 6.0]
        );
        assert_eq!(
            run(LockInPlace, None, z, nd),
            [1.0, 2.0, 2.0, 2.0, 2.0, 6.0]
        );
        assert_eq!(
            run(HardOver, Some(-9.0), z, nd),
            [1.0, 2.0, -9.0, -9.0, -9.0, 6.0]
        );
        assert_eq!(
            run(ActuatorFloat, None, z, nd),
            [1.0, 2.0, 0.0, 0.0, 0.0, 6.0]
        );
        assert_eq!(
            run(ActuatorDropout, None, z, nd),
            [1.0, 2.0, 0.0, 0.0, 0.0, 6.0]
        );
        assert_eq!(
            run(ActuatorDropout, None, h, nd),
            [1.0, 2.0, 2.0, 2.0, 2.0, 6.0]
        );
        assert_eq!(
            run(ActuatorSaturation, Some(2.5), z, nd),
            [1.0, 2.0, 2.5, 2.5, 2.5, 6.0]
        );
        assert_eq!(
            run(RateLimit, Some(0.25), z, nd),
            [1.0, 2.0, 2.25, 2.5, 2.75, 6.0]
        );
        assert_eq!(
            run(ActuatorDelay, None, z, (2, 2)),
            [1.0, 2.0, 1.0, 2.0, 3.0, 6.0]
        );
    }
}
