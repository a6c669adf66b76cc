//! Faults of when a reading arrives: a sensor delay with jitter on some
//! dimensions, and packet loss of the whole observation.

use super::Window;
use crate::noise::{SensorChannel, SensorCtx};
use crate::rng::{self, Rng};

/// While active, the targeted dimensions show the reading of `d` steps ago,
/// with `d` drawn uniformly in `lo..=hi` every step (fixed if `lo == hi`).
/// Before the episode's first reading there is nothing older: the line
/// starts filled with y_0. Jitter can deliver readings out of order, as a
/// real network does.
pub struct JitterDelay {
    dims: Vec<usize>,
    lo: usize,
    hi: usize,
    window: Window,
    jitter: Rng,
    jitter_stream: String,
    /// The last `hi + 1` readings, newest at `head`.
    ring: Vec<Vec<f64>>,
    head: usize,
}

impl JitterDelay {
    /// A delay of `lo..=hi` steps on `dims` of an `m`-dimensional reading.
    pub fn new(dims: Vec<usize>, m: usize, (lo, hi): (usize, usize), window: Window) -> Self {
        let jitter_stream = format!("{}-jitter", window.stream);
        JitterDelay {
            dims,
            lo,
            hi,
            jitter: rng::stream(0, &jitter_stream),
            jitter_stream,
            window,
            ring: vec![vec![0.0; m]; hi + 1],
            head: 0,
        }
    }

    fn delay(&mut self, y: &mut [f64], t: usize) {
        self.head = (self.head + 1) % self.ring.len();
        self.ring[self.head].copy_from_slice(y);
        if !self.window.active(t) {
            return;
        }
        let d = super::draw_delay(&mut self.jitter, self.lo, self.hi);
        let n = self.ring.len();
        let old = &self.ring[(self.head + n - d) % n];
        for &i in &self.dims {
            y[i] = old[i];
        }
    }
}

impl SensorChannel for JitterDelay {
    fn reset(&mut self, seed: u64, y0: &mut [f64], ctx: &SensorCtx<'_>) {
        self.window.reset(seed);
        self.jitter = rng::stream(seed, &self.jitter_stream);
        for r in &mut self.ring {
            r.copy_from_slice(y0);
        }
        // y_0 goes through the normal path too (its draws stay step-aligned).
        self.head = 0;
        self.delay(y0, ctx.t);
    }

    fn apply(&mut self, y: &mut [f64], ctx: &SensorCtx<'_>) {
        self.delay(y, ctx.t);
    }
}

/// While active, the observation is not delivered: every dimension keeps the
/// value last delivered (y_0 at the reset holds itself).
pub struct PacketLoss {
    window: Window,
    last: Vec<f64>,
}

impl PacketLoss {
    /// Packet loss on an `m`-dimensional observation.
    pub fn new(m: usize, window: Window) -> Self {
        PacketLoss {
            window,
            last: vec![0.0; m],
        }
    }
}

impl SensorChannel for PacketLoss {
    fn reset(&mut self, seed: u64, y0: &mut [f64], ctx: &SensorCtx<'_>) {
        self.window.reset(seed);
        // Draw for t = 0 so the stream stays aligned with the steps.
        let _ = self.window.active(ctx.t);
        self.last.copy_from_slice(y0);
    }

    fn apply(&mut self, y: &mut [f64], ctx: &SensorCtx<'_>) {
        if self.window.active(ctx.t) {
            y.copy_from_slice(&self.last);
        } else {
            self.last.copy_from_slice(y);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive(ch: &mut dyn SensorChannel, steps: usize) -> Vec<Vec<f64>> {
        let state = [0.0];
        (0..steps)
            .map(|t| {
                let mut y = vec![t as f64, 100.0 + t as f64];
                let ctx = SensorCtx { t, state: &state };
                if t == 0 {
                    ch.reset(3, &mut y, &ctx);
                } else {
                    ch.apply(&mut y, &ctx);
                }
                y
            })
            .collect()
    }

    #[test]
    fn a_fixed_delay_from_the_onset_shows_older_readings_of_its_dimension() {
        let w = Window::new(3, None, 1.0, "fault-0".into());
        let mut d = JitterDelay::new(vec![0], 2, (2, 2), w);
        let out = drive(&mut d, 7);
        let d0: Vec<f64> = out.iter().map(|y| y[0]).collect();
        assert_eq!(d0, [0.0, 1.0, 2.0, 1.0, 2.0, 3.0, 4.0]);
        assert!(
            out.iter()
                .enumerate()
                .all(|(t, y)| y[1] == 100.0 + t as f64)
        );
    }

    #[test]
    fn jitter_stays_within_its_bounds_and_varies() {
        let w = Window::new(0, None, 1.0, "fault-0".into());
        let mut d = JitterDelay::new(vec![0, 1], 2, (1, 4), w);
        let out = drive(&mut d, 300);
        let mut seen = std::collections::BTreeSet::new();
        for (t, y) in out.iter().enumerate().skip(5) {
            let lag = t - y[0] as usize;
            assert!((1..=4).contains(&lag), "lag {lag} at {t}");
            seen.insert(lag);
        }
        assert_eq!(seen.len(), 4, "every delay in 1..=4 occurs: {seen:?}");
    }

    #[test]
    fn packet_loss_holds_the_whole_last_observation() {
        let w = Window::new(2, Some(2), 1.0, "fault-0".into());
        let mut p = PacketLoss::new(2, w);
        let out = drive(&mut p, 6);
        assert_eq!(out[2], [1.0, 101.0]);
        assert_eq!(out[3], [1.0, 101.0]);
        assert_eq!(out[4], [4.0, 104.0]);
    }
}
