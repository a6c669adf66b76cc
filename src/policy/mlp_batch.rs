//! The MLP's backward pass over a whole episode at once.
//!
//! REINFORCE holds the parameters fixed for an episode, so the T per-step
//! backward passes can run as matrix–matrix products over the stored
//! activations: ∂W₂ += G₂ᵀH₁ and G₁ = G₂W₂ (h × T × h each), where the per-step
//! path does 2T matrix–vector passes that reload every weight once per step.
//!
//! The result is **bit-identical** to T calls of the per-step backward, not
//! merely close: every output element is summed in the per-step path's order
//! (over steps t ascending onto its old value, or over units j ascending from
//! zero), with a multiply then an add (no FMA), and only the loops around
//! those sums are reordered and register-blocked. So switching paths moves no
//! committed result.

use super::Mlp;

/// Rows of a register tile (steps t, or output units j) and its columns (units i).
const TR: usize = 4;
const TC: usize = 8;

impl Mlp {
    /// Σₜ of the per-step backward over the T = `dlogits.len() / k` steps
    /// whose observations are `obs` (T × d) and activation caches `cache`
    /// (T × [`super::super::Policy::cache_len`], from `logits_cached`).
    pub(super) fn backward_episode(
        &mut self,
        obs: &[f64],
        cache: &[f64],
        dlogits: &[f64],
        grad: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        {
            if super::has_avx2() {
                // SAFETY: the CPU supports AVX2 (checked at run time).
                return unsafe { self.backward_episode_avx2(obs, cache, dlogits, grad) };
            }
        }
        self.backward_episode_body(obs, cache, dlogits, grad)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn backward_episode_avx2(
        &mut self,
        obs: &[f64],
        cache: &[f64],
        dlogits: &[f64],
        grad: &mut [f64],
    ) {
        self.backward_episode_body(obs, cache, dlogits, grad)
    }

    #[inline(always)]
    fn backward_episode_body(
        &mut self,
        obs: &[f64],
        cache: &[f64],
        dlogits: &[f64],
        grad: &mut [f64],
    ) {
        let (d, h, k) = (self.d, self.h, self.k);
        let t_len = dlogits.len() / k;
        let [w1, b1, w2, b2, w3, b3] = self.offsets();
        let cl = 2 * h;
        let h1 = |t: usize| &cache[t * cl..t * cl + h];
        let h2 = |t: usize| &cache[t * cl + h..(t + 1) * cl];
        // Output layer, per step (k × h is small): ∂W₃, ∂b₃ and G₂ = W₃ᵀδ ⊙ (1 − h₂²).
        let mut g2 = std::mem::take(&mut self.batch_g2);
        g2.clear();
        g2.resize(t_len * h, 0.0);
        for t in 0..t_len {
            let row = &mut g2[t * h..(t + 1) * h];
            super::dense_backward(
                grad,
                &self.params,
                w3,
                b3,
                &dlogits[t * k..(t + 1) * k],
                h2(t),
                row,
            );
            super::tanh_backward(row, h2(t));
        }
        // ∂b₂ += Σₜ G₂[t], in step order.
        for t in 0..t_len {
            for (g, x) in grad[b2..b2 + h].iter_mut().zip(&g2[t * h..(t + 1) * h]) {
                *g += x;
            }
        }
        // ∂W₂[j][i] += Σₜ G₂[t][j] · H₁[t][i], tiles of TR j's × TC i's held
        // in registers across all t.
        let mut j = 0;
        while j < h {
            let jr = TR.min(h - j);
            let mut i = 0;
            while i < h {
                let ic = TC.min(h - i);
                if jr == TR && ic == TC {
                    let mut acc = [[0.0f64; TC]; TR];
                    for (r, a) in acc.iter_mut().enumerate() {
                        let base = w2 + (j + r) * h + i;
                        a.copy_from_slice(&grad[base..base + TC]);
                    }
                    for t in 0..t_len {
                        let x: &[f64; TC] = h1(t)[i..i + TC].try_into().expect("tile");
                        for (r, a) in acc.iter_mut().enumerate() {
                            let g = g2[t * h + j + r];
                            for c in 0..TC {
                                a[c] += g * x[c];
                            }
                        }
                    }
                    for (r, a) in acc.iter().enumerate() {
                        let base = w2 + (j + r) * h + i;
                        grad[base..base + TC].copy_from_slice(a);
                    }
                } else {
                    for r in 0..jr {
                        for c in 0..ic {
                            let idx = w2 + (j + r) * h + i + c;
                            let mut a = grad[idx];
                            for t in 0..t_len {
                                a += g2[t * h + j + r] * h1(t)[i + c];
                            }
                            grad[idx] = a;
                        }
                    }
                }
                i += ic;
            }
            j += jr;
        }
        // G₁[t][i] = Σⱼ G₂[t][j] · W₂[j][i] (j ascending from 0), tiles of
        // TR steps × TC units, then ⊙ (1 − h₁²).
        let mut g1 = std::mem::take(&mut self.batch_g1);
        g1.clear();
        g1.resize(t_len * h, 0.0);
        let p = &self.params;
        let mut t0 = 0;
        while t0 < t_len {
            let tr = TR.min(t_len - t0);
            let mut i = 0;
            while i < h {
                let ic = TC.min(h - i);
                if tr == TR && ic == TC {
                    let mut acc = [[0.0f64; TC]; TR];
                    for jj in 0..h {
                        let w: &[f64; TC] = p[w2 + jj * h + i..w2 + jj * h + i + TC]
                            .try_into()
                            .expect("tile");
                        for (r, a) in acc.iter_mut().enumerate() {
                            let g = g2[(t0 + r) * h + jj];
                            for c in 0..TC {
                                a[c] += g * w[c];
                            }
                        }
                    }
                    for (r, a) in acc.iter().enumerate() {
                        let base = (t0 + r) * h + i;
                        g1[base..base + TC].copy_from_slice(a);
                    }
                } else {
                    for r in 0..tr {
                        for c in 0..ic {
                            let mut a = 0.0;
                            for jj in 0..h {
                                a += g2[(t0 + r) * h + jj] * p[w2 + jj * h + i + c];
                            }
                            g1[(t0 + r) * h + i + c] = a;
                        }
                    }
                }
                i += ic;
            }
            t0 += tr;
        }
        // First layer, per step (h × d is small), as the per-step path does it.
        for t in 0..t_len {
            let row = &mut g1[t * h..(t + 1) * h];
            super::tanh_backward(row, h1(t));
            let s = &obs[t * d..(t + 1) * d];
            for (ii, &gi) in row.iter().enumerate() {
                grad[b1 + ii] += gi;
                let base = w1 + ii * d;
                for (c, x) in s.iter().enumerate() {
                    grad[base + c] += gi * x;
                }
            }
        }
        self.batch_g1 = g1;
        self.batch_g2 = g2;
    }
}

#[cfg(test)]
mod tests {
    use crate::policy::Policy;
    use crate::policy::mlp::Mlp;
    use crate::rng;

    /// The episode backward equals T per-step backwards bit for bit, for
    /// widths and lengths that are and are not multiples of the tiles.
    #[test]
    fn episode_backward_is_bit_identical_to_per_step() {
        let mut r = rng::stream(11, "mlp-batch");
        for (d, h, k, t_len) in [
            (4, 64, 2, 37),
            (4, 64, 1, 8),
            (6, 13, 3, 5),
            (3, 8, 4, 1),
            (5, 5, 2, 3),
            (4, 128, 2, 9),
        ] {
            let mut m = Mlp::new(d, h, k, &mut r);
            let obs: Vec<f64> = (0..t_len * d)
                .map(|_| rng::uniform(&mut r, -2.0, 2.0))
                .collect();
            let dl: Vec<f64> = (0..t_len * k)
                .map(|_| rng::uniform(&mut r, -1.0, 1.0))
                .collect();
            let cl = m.cache_len();
            let mut cache = vec![0.0; t_len * cl];
            let mut logits = vec![0.0; k];
            for t in 0..t_len {
                m.logits_cached(
                    &obs[t * d..(t + 1) * d],
                    None,
                    &mut logits,
                    &mut cache[t * cl..(t + 1) * cl],
                );
            }
            // A gradient that already holds something, as across the episodes of a batch.
            let start: Vec<f64> = (0..m.num_params())
                .map(|i| (i as f64 * 0.37).sin())
                .collect();
            let mut per_step = start.clone();
            for t in 0..t_len {
                m.backward_cached(
                    &obs[t * d..(t + 1) * d],
                    &cache[t * cl..(t + 1) * cl],
                    &dl[t * k..(t + 1) * k],
                    &mut per_step,
                );
            }
            let mut batched = start.clone();
            m.backward_episode(&obs, &cache, &dl, &mut batched);
            let same = per_step
                .iter()
                .zip(&batched)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(
                same,
                "d{d} h{h} k{k} T{t_len}: episode backward differs from per-step"
            );
        }
    }
}
