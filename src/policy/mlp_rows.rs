//! The MLP's forward pass over many observations at once (lock-step
//! evaluation's batch), bit-identical per row to [`Mlp::forward`].
//!
//! Each output element is computed by exactly the expression the one-row
//! forward uses (the same dot product, the same bias add, tanh over the same
//! row slices); only the loop over observations moves inside the loop over a
//! layer's units, so a weight row is read once per batch instead of once per
//! observation. Between two policy calls of an evaluation the rapier step
//! runs and pushes the 32 KB hidden-layer matrix out of L1.

use super::Mlp;
#[cfg(target_arch = "x86_64")]
use super::has_avx2;
use super::kernels::{dot_body, dot2, tanh_slice_body};

/// Rows per block of [`Mlp::forward_rows_cached`]: 16 rows of two 64-wide
/// hidden layers are 16 KB, beside the 32 KB hidden-layer matrix.
const ROW_BLOCK: usize = 16;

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
        self.forward_rows_body::<false>(s, out, n)
    }

    /// [`forward_rows`](Self::forward_rows) of every observation in `s` that
    /// also writes each row's activation cache (`cache_len` floats per row,
    /// laid out as `logits_cached` lays them), so a value baseline evaluated
    /// over a whole episode backpropagates from the same activations. Rows go
    /// through in blocks of [`ROW_BLOCK`] to keep the hidden activations in L1.
    pub(crate) fn forward_rows_cached(&mut self, s: &[f64], out: &mut [f64], cache: &mut [f64]) {
        let (d, h, k) = (self.d, self.h, self.k);
        let n = s.len() / d.max(1);
        assert_eq!(cache.len(), n * 2 * h, "cache length");
        for (b, rows) in s.chunks(ROW_BLOCK * d).enumerate() {
            let r0 = b * ROW_BLOCK;
            let m = rows.len() / d.max(1);
            self.forward_rows(rows, &mut out[r0 * k..(r0 + m) * k]);
            for r in 0..m {
                let c = &mut cache[(r0 + r) * 2 * h..(r0 + r + 1) * 2 * h];
                c[..h].copy_from_slice(&self.rows1[r * h..(r + 1) * h]);
                c[h..].copy_from_slice(&self.rows2[r * h..(r + 1) * h]);
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn forward_rows_avx2(&mut self, s: &[f64], out: &mut [f64], n: usize) {
        self.forward_rows_body::<true>(s, out, n)
    }

    #[inline(always)]
    fn forward_rows_body<const AVX2: bool>(&mut self, s: &[f64], out: &mut [f64], n: usize) {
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
        dense_rows::<AVX2>(p, w2, b2, a1, h, a2, h);
        for z in a2.chunks_exact_mut(h) {
            tanh_slice_body(z);
        }
        dense_rows::<AVX2>(p, w3, b3, a2, h, out, k);
    }
}

/// `y_r = W x_r + b` for every row r of `x` (rows of `n` inputs) into `y`
/// (rows of `m` outputs), weights row-major at `w`, biases at `b` in `p`:
/// weight rows two at a time, each pair read once for all rows, each unit's
/// sum [`dot_body`]'s.
#[inline(always)]
fn dense_rows<const AVX2: bool>(
    p: &[f64],
    w: usize,
    b: usize,
    x: &[f64],
    n: usize,
    y: &mut [f64],
    m: usize,
) {
    let row = |j: usize| &p[w + j * n..w + (j + 1) * n];
    let mut j = 0;
    while j + 2 <= m {
        let (wa, wb) = (row(j), row(j + 1));
        for (r, xr) in x.chunks_exact(n).enumerate() {
            let (u, v) = dot2::<AVX2>(wa, wb, xr);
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

    /// The cached rows give the one-row `logits_cached` output and cache
    /// bit-for-bit, across block boundaries (1 … 40 rows).
    #[test]
    fn cached_rows_equal_logits_cached_bit_for_bit() {
        use crate::policy::Policy;
        let mut r = rng::stream(10, "rows-cache");
        let mut m = Mlp::new(4, 64, 1, &mut r);
        let cl = m.cache_len();
        for n in [1usize, 15, 16, 17, 40] {
            let s: Vec<f64> = (0..n * 4)
                .map(|_| rng::uniform(&mut r, -3.0, 3.0))
                .collect();
            let (mut out, mut cache) = (vec![f64::NAN; n], vec![f64::NAN; n * cl]);
            m.forward_rows_cached(&s, &mut out, &mut cache);
            for (t, x) in s.chunks_exact(4).enumerate() {
                let (mut one, mut c) = ([0.0], vec![0.0; cl]);
                m.logits_cached(x, None, &mut one, &mut c);
                assert_eq!(one[0].to_bits(), out[t].to_bits(), "n {n} row {t}");
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&c),
                    bits(&cache[t * cl..(t + 1) * cl]),
                    "n {n} row {t}"
                );
            }
        }
    }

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
                // The portable path (no AVX2) gives the same bits.
                let mut portable = vec![f64::NAN; n * k];
                m.forward_rows_body::<false>(&s, &mut portable, n);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&portable), bits(&rows), "d {d} h {h} k {k} n {n}");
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
