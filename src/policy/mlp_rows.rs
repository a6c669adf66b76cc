//! The MLP's forward pass over many observations at once (lock-step
//! evaluation's batch), bit-identical per row to [`Mlp::forward`].
//!
//! Each output element is computed by exactly the expression the one-row
//! forward uses (the same dot product, the same bias add, tanh over the same
//! row slices); only the loop over observations moves inside the loop over a
//! layer's units, so a weight row is read once per batch instead of once per
//! observation. Between two policy calls of an evaluation the rapier step
//! runs and pushes the 32 KB hidden-layer matrix out of L1.

#[cfg(target_arch = "x86_64")]
use super::has_avx2;
use super::{Mlp, dot_body, dot2_body, tanh_slice_body};

impl Mlp {
    /// Forward pass of the n = `s.len() / d` observations `s` (n × d) into
    /// `out` (n × k); row r is bit-for-bit `forward(&s[r·d..], ..)`.
    pub(super) fn forward_rows(&mut self, s: &[f64], out: &mut [f64]) {
        let n = s.len() / self.d.max(1);
        assert_eq!(s.len(), n * self.d, "observations length");
        assert_eq!(out.len(), n * self.k, "logits length");
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2() {
                // SAFETY: the CPU supports AVX2 (checked at run time).
                return unsafe { self.forward_rows_avx2(s, out, n) };
            }
        }
        self.forward_rows_body(s, out, n)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn forward_rows_avx2(&mut self, s: &[f64], out: &mut [f64], n: usize) {
        self.forward_rows_body(s, out, n)
    }

    #[inline(always)]
    fn forward_rows_body(&mut self, s: &[f64], out: &mut [f64], n: usize) {
        let (d, h, k) = (self.d, self.h, self.k);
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
            tanh_slice_body(z);
        }
        dense_rows(p, w2, b2, a1, h, a2, h);
        for z in a2.chunks_exact_mut(h) {
            tanh_slice_body(z);
        }
        dense_rows(p, w3, b3, a2, h, out, k);
    }
}

/// `y_r = W x_r + b` for every row r of `x` (rows of `n` inputs) into `y`
/// (rows of `m` outputs), weights row-major at `w`, biases at `b` in `p`:
/// weight rows two at a time, each pair read once for all rows, each unit's
/// sum [`dot_body`]'s.
#[inline(always)]
fn dense_rows(p: &[f64], w: usize, b: usize, x: &[f64], n: usize, y: &mut [f64], m: usize) {
    let row = |j: usize| &p[w + j * n..w + (j + 1) * n];
    let mut j = 0;
    while j + 2 <= m {
        let (wa, wb) = (row(j), row(j + 1));
        for (r, xr) in x.chunks_exact(n).enumerate() {
            let (u, v) = dot2_body(wa, wb, xr);
            y[r * m + j] = p[b + j] + u;
            y[r * m + j + 1] = p[b + j + 1] + v;
        }
        j += 2;
    }
    if j < m {
        for (r, xr) in x.chunks_exact(n).enumerate() {
            y[r * m + j] = p[b + j] + dot_body(row(j), xr);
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
