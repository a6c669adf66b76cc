//! Sensor delay: the policy sees the reading from `steps` steps ago.

use std::collections::VecDeque;

use super::{SensorChannel, SensorCtx};

/// A delay line of `steps` readings, filled with y_0 at every reset, so the
/// first `steps` observations after a reset repeat y_0.
pub struct Delay {
    steps: usize,
    line: VecDeque<Vec<f64>>,
}

impl Delay {
    /// A delay of `steps` control steps.
    pub fn new(steps: usize) -> Self {
        Delay {
            steps,
            line: VecDeque::with_capacity(steps),
        }
    }
}

impl SensorChannel for Delay {
    fn reset(&mut self, _seed: u64, y0: &mut [f64], _ctx: &SensorCtx<'_>) {
        self.line.clear();
        for _ in 0..self.steps {
            self.line.push_back(y0.to_vec());
        }
    }

    fn apply(&mut self, y: &mut [f64], _ctx: &SensorCtx<'_>) {
        let Some(mut oldest) = self.line.pop_front() else {
            return;
        };
        // The fresh reading goes in at the back, the oldest comes out: the
        // two buffers swap contents, so the line never allocates after a reset.
        for (a, b) in oldest.iter_mut().zip(y.iter_mut()) {
            std::mem::swap(a, b);
        }
        self.line.push_back(oldest);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delivers_the_reading_from_steps_ago_starting_with_y0() {
        let ctx = SensorCtx { t: 0, state: &[] };
        let mut d = Delay::new(2);
        let mut y = [0.0];
        d.reset(0, &mut y, &ctx);
        assert_eq!(y, [0.0]);
        let mut seen = Vec::new();
        for t in 1..=5 {
            let mut y = [t as f64];
            d.apply(&mut y, &ctx);
            seen.push(y[0]);
        }
        assert_eq!(seen, [0.0, 0.0, 1.0, 2.0, 3.0]);
        // A reset refills the line with the new y_0.
        let mut y = [9.0];
        d.reset(0, &mut y, &ctx);
        let mut y = [10.0];
        d.apply(&mut y, &ctx);
        assert_eq!(y, [9.0]);
    }
}
