//! The MLP's forward pass over many observations at once (lock-step
//! evaluation's batch), bit-identical per row to [`Mlp::forward`].
//!
//! Each output element is computed by exactly the expression the one-row
//! forward uses (the same dot product, the same bias add, tanh over the same
//! row slices); only the loop over observations moves inside the loop over a
//! layer's units, so a weight row is read once per batch instead of once per
//! observation. Between two policy calls of an evaluation the rapier step
//! runs and pushes the 32 KB hidden-layer matrix out of L1.

use super::{Mlp, dot, tanh_slice};

impl Mlp {
    /// Forward pass of the n = `s.len() / d` observations `s` (n × d) into
    /// `out` (n × k); row r is bit-for-bit `forward(&s[r·d..], ..)`.
    pub(super) fn forward_rows(&mut self, s: &[f64], out: &mut [f64]) {
        let (d, h, k) = (self.d, self.h, self.k);
        let n = s.len() / d.max(1);
        assert_eq!(s.len(), n * d, "observations length");
        assert_eq!(out.len(), n * k, "logits length");
        let [w1, b1, w2, b2, w3, b3] = self.offsets();
        let p = &self.params;
        let (a1, a2) = (&mut self.rows1, &mut self.rows2);
        a1.resize(n * h, 0.0);
        a2.resize(n * h, 0.0);
        for i in 0..h {
            let row = &p[w1 + i * d..w1 + (i + 1) * d];
            for (r, x) in s.chunks_exact(d).enumerate() {
                a1[r * h + i] = p[b1 + i] + row.iter().zip(x).map(|(w, x)| w * x).sum::<f64>();
            }
        }
        for z in a1.chunks_exact_mut(h) {
            tanh_slice(z);
        }
        for i in 0..h {
            let row = &p[w2 + i * h..w2 + (i + 1) * h];
            for (r, x) in a1.chunks_exact(h).enumerate() {
                a2[r * h + i] = p[b2 + i] + dot(row, x);
            }
        }
        for z in a2.chunks_exact_mut(h) {
            tanh_slice(z);
        }
        for j in 0..k {
            let row = &p[w3 + j * h..w3 + (j + 1) * h];
            for (r, x) in a2.chunks_exact(h).enumerate() {
                out[r * k + j] = p[b3 + j] + dot(row, x);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Mlp;
    use crate::rng;

    /// Every row bit-for-bit the one-observation forward, for widths that do
    /// and do not fill the 16-lane dot product, and for 1 … 17 rows.
    #[test]
    fn rows_equal_the_one_row_forward_bit_for_bit() {
        for (d, h, k) in [(4, 64, 2), (6, 20, 3), (1, 16, 1), (5, 33, 4)] {
            let mut r = rng::stream(9, "rows-test");
            let mut m = Mlp::new(d, h, k, &mut r);
            for n in [1usize, 2, 7, 17] {
                let s: Vec<f64> = (0..n * d)
                    .map(|_| rng::uniform(&mut r, -3.0, 3.0))
                    .collect();
                let mut rows = vec![f64::NAN; n * k];
                m.forward_rows(&s, &mut rows);
                for (x, want) in s.chunks_exact(d).zip(rows.chunks_exact(k)) {
                    let mut one = vec![0.0; k];
                    m.forward(x, &mut one);
                    assert_eq!(
                        one.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        want.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        "d {d} h {h} k {k} n {n}"
                    );
                }
            }
        }
    }
}
