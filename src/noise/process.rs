//! Process noise w_t: a random velocity kick after each dynamics step.

use crate::rng::{self, Rng};

/// x_i ← x_i + std_i·n on every dimension with std_i > 0 (rates only; the
/// config layer refuses others), drawn from the `process-noise` stream in
/// dimension order. It is part of the physics step, not of a channel chain:
/// the backend must take the kicked state back (`Dynamics::set_state`).
pub struct ProcessNoise {
    std: Vec<f64>,
    active: bool,
    rng: Rng,
}

impl ProcessNoise {
    /// Per-dimension std.
    pub fn new(std: Vec<f64>) -> Self {
        ProcessNoise {
            active: std.iter().any(|s| *s > 0.0),
            std,
            rng: rng::stream(0, "process-noise"),
        }
    }

    /// Reseeds the stream for an episode.
    pub fn reset(&mut self, seed: u64) {
        self.rng = rng::stream(seed, "process-noise");
    }

    /// Kicks `x`; returns whether it changed (false when every std is 0).
    pub fn apply(&mut self, x: &mut [f64]) -> bool {
        if !self.active {
            return false;
        }
        for (v, s) in x.iter_mut().zip(&self.std) {
            if *s > 0.0 {
                *v += s * rng::normal(&mut self.rng);
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kicks_only_noisy_dimensions_from_its_stream() {
        let mut p = ProcessNoise::new(vec![0.0, 0.5]);
        p.reset(5);
        let mut x = [1.0, 2.0];
        assert!(p.apply(&mut x));
        let mut r = rng::stream(5, "process-noise");
        assert_eq!(x, [1.0, 2.0 + 0.5 * rng::normal(&mut r)]);
        let mut quiet = ProcessNoise::new(vec![0.0; 2]);
        assert!(!quiet.apply(&mut x));
    }
}
