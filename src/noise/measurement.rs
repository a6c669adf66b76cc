//! Measurement noise v_t, the evaluation noise ε_t ~ N(0, σ²) and quantisation.

use super::{SensorChannel, SensorCtx};
use crate::rng::{self, Rng};

/// y_i ← round((y_i + std_i·n + σ·n) / q_i)·q_i, one dimension at a time.
///
/// v_t and ε_t share the `obs-noise` stream and are drawn interleaved per
/// dimension (v for dimension i, then ε for dimension i, then dimension i is
/// quantised): that is the order every published result was drawn in, so it is
/// one channel rather than three. A zero std, σ or resolution skips its draw
/// or rounding.
pub struct Measurement {
    std: Vec<f64>,
    sigma: f64,
    resolution: Vec<f64>,
    rng: Rng,
}

impl Measurement {
    /// Per-dimension std, σ on every dimension, per-dimension resolution (0 = off).
    pub fn new(std: Vec<f64>, sigma: f64, resolution: Vec<f64>) -> Self {
        Measurement {
            std,
            sigma,
            resolution,
            rng: rng::stream(0, "obs-noise"),
        }
    }

    /// Whether it changes anything at all (otherwise it need not be in the chain).
    pub fn is_active(&self) -> bool {
        self.sigma > 0.0
            || self.std.iter().any(|s| *s > 0.0)
            || self.resolution.iter().any(|q| *q > 0.0)
    }
}

impl SensorChannel for Measurement {
    fn reset(&mut self, seed: u64, y0: &mut [f64], ctx: &SensorCtx<'_>) {
        self.rng = rng::stream(seed, "obs-noise");
        self.apply(y0, ctx);
    }

    fn apply(&mut self, y: &mut [f64], _ctx: &SensorCtx<'_>) {
        for (i, v) in y.iter_mut().enumerate() {
            if self.std[i] > 0.0 {
                *v += self.std[i] * rng::normal(&mut self.rng);
            }
            if self.sigma > 0.0 {
                *v += self.sigma * rng::normal(&mut self.rng);
            }
            let q = self.resolution[i];
            if q > 0.0 {
                *v = (*v / q).round() * q;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CTX: SensorCtx<'static> = SensorCtx { t: 0, state: &[] };

    #[test]
    fn draws_v_then_sigma_per_dimension_then_quantises() {
        let mut m = Measurement::new(vec![0.1, 0.0], 0.2, vec![0.0, 0.5]);
        let mut y = [1.0, 2.0];
        m.reset(7, &mut y, &CTX);
        let mut r = rng::stream(7, "obs-noise");
        let a = 1.0 + 0.1 * rng::normal(&mut r) + 0.2 * rng::normal(&mut r);
        let b = ((2.0 + 0.2 * rng::normal(&mut r)) / 0.5).round() * 0.5;
        assert_eq!(y, [a, b]);
        // The next step continues the same stream.
        let mut y = [0.0, 0.0];
        m.apply(&mut y, &CTX);
        let a = 0.1 * rng::normal(&mut r) + 0.2 * rng::normal(&mut r);
        assert_eq!(y[0], 0.0 + a);
    }

    #[test]
    fn quiet_settings_are_inactive() {
        assert!(!Measurement::new(vec![0.0; 3], 0.0, vec![0.0; 3]).is_active());
        assert!(Measurement::new(vec![0.0; 3], 0.0, vec![0.0, 0.1, 0.0]).is_active());
    }
}
