//! Per-dimension value faults of a sensor: bias, drift, gain error, extra
//! noise, stuck-at and dropout. Each rewrites the targeted dimensions of the
//! reading while its [`Window`] is active and leaves it untouched otherwise.

use super::{FaultKind, LossFallback, Window};
use crate::noise::{SensorChannel, SensorCtx};
use crate::rng::{self, Rng};

/// One sensor value fault on a set of observation dimensions.
pub struct SensorFault {
    kind: FaultKind,
    dims: Vec<usize>,
    value: Option<f64>,
    fallback: LossFallback,
    window: Window,
    /// Draws of `sensor-noise` (separate from the window's intermittency draws).
    noise: Rng,
    noise_stream: String,
    /// What this channel delivered last, per dimension (dropout's "hold").
    last: Vec<f64>,
    /// The frozen values of `sensor-stuck`, per dimension, while active.
    held: Vec<f64>,
    /// Whether the fault was active at the previous step (stuck-at captures on activation).
    was_active: bool,
}

impl SensorFault {
    /// A fault of `kind` on `dims` of an `m`-dimensional reading.
    pub fn new(
        kind: FaultKind,
        dims: Vec<usize>,
        m: usize,
        value: Option<f64>,
        fallback: LossFallback,
        window: Window,
    ) -> Self {
        let noise_stream = format!("{}-noise", window.stream);
        SensorFault {
            kind,
            dims,
            value,
            fallback,
            noise: rng::stream(0, &noise_stream),
            noise_stream,
            window,
            last: vec![0.0; m],
            held: vec![0.0; m],
            was_active: false,
        }
    }

    fn corrupt(&mut self, y: &mut [f64], t: usize) {
        let active = self.window.active(t);
        if active {
            let v = self.value.unwrap_or(0.0);
            let since = (t - self.window.onset()) as f64;
            for &d in &self.dims {
                y[d] = match self.kind {
                    FaultKind::SensorBias => y[d] + v,
                    FaultKind::SensorDrift => y[d] + v * since,
                    FaultKind::SensorGain => y[d] * v,
                    FaultKind::SensorNoise => y[d] + v * rng::normal(&mut self.noise),
                    FaultKind::SensorStuck => {
                        if !self.was_active {
                            self.held[d] = self.value.unwrap_or(y[d]);
                        }
                        self.held[d]
                    }
                    FaultKind::SensorDropout => match self.fallback {
                        LossFallback::Zero => 0.0,
                        LossFallback::Hold => self.last[d],
                    },
                    _ => unreachable!("not a sensor value fault: {:?}", self.kind),
                };
            }
        }
        self.was_active = active;
        self.last.copy_from_slice(y);
    }
}

impl SensorChannel for SensorFault {
    fn reset(&mut self, seed: u64, y0: &mut [f64], ctx: &SensorCtx<'_>) {
        self.window.reset(seed);
        self.noise = rng::stream(seed, &self.noise_stream);
        self.was_active = false;
        // Nothing was delivered before y_0: a held dropout at t = 0 holds y_0.
        self.last.copy_from_slice(y0);
        self.corrupt(y0, ctx.t);
    }

    fn apply(&mut self, y: &mut [f64], ctx: &SensorCtx<'_>) {
        self.corrupt(y, ctx.t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(kind: FaultKind, value: Option<f64>, fallback: LossFallback) -> Vec<Vec<f64>> {
        let w = Window::new(2, Some(3), 1.0, "fault-0".into());
        let mut f = SensorFault::new(kind, vec![1], 2, value, fallback, w);
        let state = [0.0];
        let mut out = Vec::new();
        for t in 0..6 {
            let mut y = vec![10.0 + t as f64, 20.0 + t as f64];
            let ctx = SensorCtx { t, state: &state };
            if t == 0 {
                f.reset(1, &mut y, &ctx);
            } else {
                f.apply(&mut y, &ctx);
            }
            out.push(y);
        }
        out
    }

    fn dim1(v: &[Vec<f64>]) -> Vec<f64> {
        v.iter().map(|y| y[1]).collect()
    }

    #[test]
    fn each_value_fault_rewrites_only_its_window_and_dimension() {
        let z = LossFallback::Zero;
        let bias = run(FaultKind::SensorBias, Some(0.5), z);
        assert_eq!(dim1(&bias), [20.0, 21.0, 22.5, 23.5, 24.5, 25.0]);
        assert!(
            bias.iter()
                .enumerate()
                .all(|(t, y)| y[0] == 10.0 + t as f64)
        );
        let drift = run(FaultKind::SensorDrift, Some(0.5), z);
        assert_eq!(dim1(&drift), [20.0, 21.0, 22.0, 23.5, 25.0, 25.0]);
        let gain = run(FaultKind::SensorGain, Some(2.0), z);
        assert_eq!(dim1(&gain), [20.0, 21.0, 44.0, 46.0, 48.0, 25.0]);
        let stuck = run(FaultKind::SensorStuck, None, z);
        assert_eq!(dim1(&stuck), [20.0, 21.0, 22.0, 22.0, 22.0, 25.0]);
        let stuck_at = run(FaultKind::SensorStuck, Some(-1.0), z);
        assert_eq!(dim1(&stuck_at), [20.0, 21.0, -1.0, -1.0, -1.0, 25.0]);
        let zero = run(FaultKind::SensorDropout, None, z);
        assert_eq!(dim1(&zero), [20.0, 21.0, 0.0, 0.0, 0.0, 25.0]);
        let hold = run(FaultKind::SensorDropout, None, LossFallback::Hold);
        assert_eq!(dim1(&hold), [20.0, 21.0, 21.0, 21.0, 21.0, 25.0]);
        let noisy = run(FaultKind::SensorNoise, Some(0.1), z);
        let d = dim1(&noisy);
        assert_eq!(&d[..2], [20.0, 21.0]);
        assert_eq!(d[5], 25.0);
        assert!(
            d[2..5]
                .iter()
                .zip(22..25)
                .all(|(y, c)| *y != c as f64 && (y - c as f64).abs() < 1.0)
        );
    }
}
