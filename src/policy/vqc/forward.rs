//! The forward pass: eq. 16's encoding, the circuit's expectation values, the
//! optional readout noise (eq. 10, finite shots) and the logits (eq. 11).

use rand_distr::{Binomial, Distribution};

use super::{Readout, Vqc};
use crate::rng::{self, Rng};

impl Vqc {
    /// [`Inference::logits`](crate::policy::Inference::logits): fills `logits` and
    /// the readout kept for [`Inference::last_readout`](crate::policy::Inference::last_readout).
    pub(super) fn forward(&mut self, obs: &[f64], noise: Option<&mut Rng>, logits: &mut [f64]) {
        assert_eq!(logits.len(), self.num_actions, "logits length");
        self.encode(obs);
        let theta = &self.params[..self.scale_offset];
        match &mut self.mixed {
            Some(m) => m.expectations(&self.angles, theta, &mut self.exact),
            None => self
                .circuit
                .expectations(&self.angles, theta, &mut self.exact),
        }
        self.readout.copy_from_slice(&self.exact);
        if let Some(rng) = noise {
            self.add_readout_noise(rng);
        }
        self.has_readout = true;
        match self.cfg.readout {
            Readout::Z0 | Readout::ZAll => {
                let z = self.readout[0];
                logits[0] = -z;
                logits[1] = z;
            }
            Readout::PerAction => {
                let w = &self.params[self.weight_offset..];
                for ((l, w), z) in logits.iter_mut().zip(w).zip(&self.readout) {
                    *l = w * z;
                }
            }
        }
    }

    /// Eq. 16, then the optional trainable scale: fills `s_tilde` and `angles`.
    pub(super) fn encode(&mut self, obs: &[f64]) {
        assert_eq!(obs.len(), self.obs_dim, "observation length");
        let k = self.cfg.kappa * std::f64::consts::PI;
        for ((t, &s), &m) in self.s_tilde.iter_mut().zip(obs).zip(&self.s_max) {
            *t = s.clamp(-m, m) * (k / m);
        }
        let d = self.obs_dim;
        if self.cfg.input_scaling {
            let scales = &self.params[self.scale_offset..self.weight_offset];
            for (a, (&sc, &t)) in self
                .angles
                .iter_mut()
                .zip(scales.iter().zip(self.s_tilde.iter().cycle()))
            {
                *a = sc * t;
            }
        } else {
            for blk in self.angles.chunks_exact_mut(d) {
                blk.copy_from_slice(&self.s_tilde);
            }
        }
    }

    /// Replaces each exact ⟨O⟩ in `readout` by a finite-shot estimate and/or adds σ_z noise.
    ///
    /// Under gate noise the shots are drawn from the circuit's measured
    /// distribution (readout error included), so every observable is read
    /// from the same shots; noiselessly each ⟨O⟩ is its own binomial draw,
    /// which has the same distribution for each observable alone.
    fn add_readout_noise(&mut self, rng: &mut Rng) {
        let joint = match (&self.mixed, self.cfg.shots) {
            (Some(m), Some(n)) => {
                m.sample_expectations(n, rng, &mut self.readout);
                true
            }
            _ => false,
        };
        for z in &mut self.readout {
            if let (false, Some(n)) = (joint, self.cfg.shots) {
                let p = (0.5 * (1.0 + *z)).clamp(0.0, 1.0);
                let ones = Binomial::new(u64::from(n), p)
                    .expect("p is clamped to [0, 1]")
                    .sample(rng);
                *z = 2.0 * ones as f64 / f64::from(n) - 1.0;
            }
            if self.cfg.shot_noise > 0.0 {
                *z += self.cfg.shot_noise * rng::normal(rng);
            }
        }
    }
}
