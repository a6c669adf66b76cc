//! The classical policy (paper eq. 6-7): two tanh hidden layers of equal
//! width and a linear output,
//!
//! ```text
//! h1 = tanh(W1 s + b1),  h2 = tanh(W2 h1 + b2),  logits = W3 h2 + b3.
//! ```
//!
//! Parameters are laid out as a PyTorch `nn.Sequential(Linear, Tanh, Linear,
//! Tanh, Linear)` state_dict — `0.weight` `[h, d]`, `0.bias` `[h]`, `2.weight`
//! `[h, h]`, `2.bias` `[h]`, `4.weight` `[k, h]`, `4.bias` `[k]`, row-major — so an
//! exported `.safetensors` file loads straight into PyTorch. With d = 4,
//! h = 64, k = 2 that is 4,610 parameters. Initialisation matches
//! `nn.Linear`: weights and biases uniform in ±1/√fan_in.
//!
//! The same type with k = 1 is the learned value baseline b_t ≈ V(s_t).

use std::collections::BTreeMap;

use super::{Inference, Policy, TensorInfo};
use crate::rng::{self, Rng};

/// A 2-hidden-layer tanh MLP.
#[derive(Debug, Clone)]
pub struct Mlp {
    d: usize,
    h: usize,
    k: usize,
    params: Vec<f64>,
    h1: Vec<f64>,
    h2: Vec<f64>,
    g2: Vec<f64>,
    g1: Vec<f64>,
    /// Scratch of the episode backward (T × h each), kept between updates.
    batch_g2: Vec<f64>,
    batch_g1: Vec<f64>,
    /// Scratch of the many-observation forward (n × h each).
    rows1: Vec<f64>,
    rows2: Vec<f64>,
}

#[path = "mlp_batch.rs"]
mod batch;
#[path = "mlp_kernels.rs"]
mod kernels;
#[path = "mlp_rows.rs"]
mod rows;

#[cfg(all(test, target_arch = "x86_64"))]
use kernels::dot2_avx2;
#[cfg(target_arch = "x86_64")]
pub(crate) use kernels::has_avx2;
use kernels::{dense_pairs, tanh_slice_body};
#[cfg(test)]
use kernels::{dot, dot_body, dot2_body, tanh_slice};

impl Mlp {
    /// Parameter count for input `d`, width `h`, outputs `k`.
    pub fn param_count(d: usize, h: usize, k: usize) -> usize {
        h * d + h + h * h + h + k * h + k
    }

    /// A freshly initialised network (PyTorch `nn.Linear` initialisation).
    pub fn new(d: usize, h: usize, k: usize, rng: &mut Rng) -> Self {
        let mut params = Vec::with_capacity(Self::param_count(d, h, k));
        for (fan_in, n) in [(d, h * d + h), (h, h * h + h), (h, k * h + k)] {
            let bound = 1.0 / (fan_in as f64).sqrt();
            for _ in 0..n {
                params.push(rng::uniform(rng, -bound, bound));
            }
        }
        Self::from_params(d, h, k, params).expect("sizes match")
    }

    /// Rebuilds a network from its flat parameters (e.g. loaded from `.safetensors`).
    pub fn from_params(d: usize, h: usize, k: usize, params: Vec<f64>) -> anyhow::Result<Self> {
        let want = Self::param_count(d, h, k);
        if params.len() != want {
            anyhow::bail!(
                "MLP {d}→{h}→{h}→{k} needs {want} parameters, got {}",
                params.len()
            );
        }
        Ok(Mlp {
            d,
            h,
            k,
            params,
            h1: vec![0.0; h],
            h2: vec![0.0; h],
            g2: vec![0.0; h],
            g1: vec![0.0; h],
            batch_g2: Vec::new(),
            batch_g1: Vec::new(),
            rows1: Vec::new(),
            rows2: Vec::new(),
        })
    }

    /// Hidden width.
    pub fn hidden(&self) -> usize {
        self.h
    }

    fn offsets(&self) -> [usize; 6] {
        let (d, h, k) = (self.d, self.h, self.k);
        let w1 = 0;
        let b1 = w1 + h * d;
        let w2 = b1 + h;
        let b2 = w2 + h * h;
        let w3 = b2 + h;
        let b3 = w3 + k * h;
        [w1, b1, w2, b2, w3, b3]
    }

    /// One observation's forward pass, on the widest vector unit available.
    fn forward(&mut self, s: &[f64], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2() {
                // SAFETY: the CPU supports AVX2 (checked at run time).
                return unsafe { self.forward_avx2(s, out) };
            }
        }
        self.forward_body::<false>(s, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn forward_avx2(&mut self, s: &[f64], out: &mut [f64]) {
        self.forward_body::<true>(s, out)
    }

    /// The forward pass, compiled whole on each path so the dot products and
    /// tanh inline instead of being called once per unit (together with the
    /// pairing: `mlp/forward/64` 1.52 → 1.18 µs). Units are computed two at a
    /// time (`dot2`: each unit's sum in `dot_body`'s order, the hidden
    /// activations loaded once for both), so every path gives the same bits
    /// as a dot product per unit.
    #[inline(always)]
    fn forward_body<const AVX2: bool>(&mut self, s: &[f64], out: &mut [f64]) {
        let (d, h, k) = (self.d, self.h, self.k);
        let [w1, b1, w2, b2, w3, b3] = self.offsets();
        let Mlp {
            params: p, h1, h2, ..
        } = self;
        for i in 0..h {
            let row = &p[w1 + i * d..w1 + (i + 1) * d];
            h1[i] = p[b1 + i] + row.iter().zip(s).map(|(w, x)| w * x).sum::<f64>();
        }
        tanh_slice_body(h1);
        dense_pairs::<AVX2>(p, w2, b2, h1, h2);
        tanh_slice_body(h2);
        dense_pairs::<AVX2>(p, w3, b3, h2, &mut out[..k]);
    }
}

impl Inference for Mlp {
    fn kind(&self) -> &'static str {
        "classical"
    }
    fn obs_dim(&self) -> usize {
        self.d
    }
    fn num_actions(&self) -> usize {
        self.k
    }
    fn metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            (
                "architecture".into(),
                "nn.Sequential(Linear, Tanh, Linear, Tanh, Linear)".into(),
            ),
            ("obs_dim".into(), self.d.to_string()),
            ("hidden".into(), self.h.to_string()),
            ("num_actions".into(), self.k.to_string()),
        ])
    }
    fn logits(&mut self, obs: &[f64], _noise: Option<&mut Rng>, logits: &mut [f64]) {
        self.forward(obs, logits);
    }
    fn logits_rows(&mut self, obs: &[f64], logits: &mut [f64]) -> bool {
        self.forward_rows(obs, logits);
        true
    }
}

impl Policy for Mlp {
    fn params(&self) -> &[f64] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }
    fn layout(&self) -> Vec<TensorInfo> {
        let (d, h, k) = (self.d, self.h, self.k);
        let o = self.offsets();
        let t = |name: &str, shape: Vec<usize>, offset| TensorInfo {
            name: name.into(),
            shape,
            offset,
        };
        vec![
            t("0.weight", vec![h, d], o[0]),
            t("0.bias", vec![h], o[1]),
            t("2.weight", vec![h, h], o[2]),
            t("2.bias", vec![h], o[3]),
            t("4.weight", vec![k, h], o[4]),
            t("4.bias", vec![k], o[5]),
        ]
    }
    fn backward(&mut self, obs: &[f64], dlogits: &[f64], grad: &mut [f64]) {
        let mut out = [0.0; 16];
        if self.k <= 16 {
            self.forward(obs, &mut out[..self.k]);
        } else {
            let mut v = vec![0.0; self.k];
            self.forward(obs, &mut v);
        }
        self.backprop(obs, dlogits, grad);
    }
    fn cache_len(&self) -> usize {
        2 * self.h
    }
    fn logits_cached(
        &mut self,
        obs: &[f64],
        _noise: Option<&mut Rng>,
        logits: &mut [f64],
        cache: &mut [f64],
    ) {
        self.forward(obs, logits);
        cache[..self.h].copy_from_slice(&self.h1);
        cache[self.h..2 * self.h].copy_from_slice(&self.h2);
    }
    fn backward_cached(&mut self, obs: &[f64], cache: &[f64], dlogits: &[f64], grad: &mut [f64]) {
        self.h1.copy_from_slice(&cache[..self.h]);
        self.h2.copy_from_slice(&cache[self.h..2 * self.h]);
        self.backprop(obs, dlogits, grad);
    }
    fn backward_cached_steps(
        &mut self,
        obs: &[f64],
        cache: &[f64],
        dlogits: &[f64],
        grad: &mut [f64],
    ) {
        self.backward_episode(obs, cache, dlogits, grad);
    }
}

impl Mlp {
    /// Backpropagation from the activations currently in `h1`, `h2`, on the
    /// widest vector unit available (same results on every path: no FMA, same order).
    fn backprop(&mut self, obs: &[f64], dlogits: &[f64], grad: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if has_avx2() {
                // SAFETY: the CPU supports AVX2 (checked at run time).
                return unsafe { self.backprop_avx2(obs, dlogits, grad) };
            }
        }
        self.backprop_body(obs, dlogits, grad)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn backprop_avx2(&mut self, obs: &[f64], dlogits: &[f64], grad: &mut [f64]) {
        self.backprop_body(obs, dlogits, grad)
    }

    #[inline(always)]
    fn backprop_body(&mut self, obs: &[f64], dlogits: &[f64], grad: &mut [f64]) {
        let (d, h, k) = (self.d, self.h, self.k);
        let [w1, b1, w2, b2, w3, b3] = self.offsets();
        let p = &self.params;
        // Output layer, then the second hidden layer.
        dense_backward(grad, p, w3, b3, &dlogits[..k], &self.h2, &mut self.g2);
        tanh_backward(&mut self.g2, &self.h2);
        dense_backward(grad, p, w2, b2, &self.g2, &self.h1, &mut self.g1);
        tanh_backward(&mut self.g1, &self.h1);
        // First hidden layer.
        for i in 0..h {
            let gi = self.g1[i];
            grad[b1 + i] += gi;
            let row = w1 + i * d;
            for (c, x) in obs.iter().enumerate().take(d) {
                grad[row + c] += gi * x;
            }
        }
    }
}

/// Backward pass of one dense layer `y = W x + b` (W row-major at `w`, b at
/// `b` in the flat vector `p`/`grad`, one row per entry of `delta` = ∂/∂y):
/// adds δ_j to ∂b_j and δ_j·x to row j of ∂W, and writes Wᵀδ into `g_in`.
/// One pass over each row updates both, so every weight is read once.
#[inline(always)]
fn dense_backward(
    grad: &mut [f64],
    p: &[f64],
    w: usize,
    b: usize,
    delta: &[f64],
    x: &[f64],
    g_in: &mut [f64],
) {
    let n = x.len();
    g_in.iter_mut().for_each(|g| *g = 0.0);
    for (j, &dj) in delta.iter().enumerate() {
        grad[b + j] += dj;
        let row = w + j * n;
        for ((g, w), (gi, xi)) in grad[row..row + n]
            .iter_mut()
            .zip(&p[row..row + n])
            .zip(g_in.iter_mut().zip(x))
        {
            *g += dj * xi;
            *gi += dj * w;
        }
    }
}

/// Through `h = tanh(a)`: turns ∂/∂h into ∂/∂a = ∂/∂h · (1 − h²), in place.
#[inline(always)]
fn tanh_backward(g: &mut [f64], h: &[f64]) {
    for (g, h) in g.iter_mut().zip(h) {
        *g *= 1.0 - h * h;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_mlp_has_4610_parameters() {
        let m = Mlp::new(4, 64, 2, &mut rng::stream(0, "t"));
        assert_eq!(m.num_params(), 4610);
        let total: usize = m.layout().iter().map(|t| t.len()).sum();
        assert_eq!(total, 4610);
    }

    #[test]
    fn dot_paths_agree_bit_for_bit() {
        let mut r = rng::stream(5, "dot");
        for n in [1usize, 4, 15, 16, 17, 64, 100, 128] {
            let a: Vec<f64> = (0..n).map(|_| rng::uniform(&mut r, -1.0, 1.0)).collect();
            let b: Vec<f64> = (0..n).map(|_| rng::uniform(&mut r, -1.0, 1.0)).collect();
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - naive).abs() < 1e-12);
            assert_eq!(dot(&a, &b).to_bits(), dot_body(&a, &b).to_bits());
        }
    }

    /// The paired dot product and the forward built on it give exactly the
    /// bits of one [`dot`] per unit (the forward as it was before pairing),
    /// for widths that fill, miss and straddle the 16 lanes and odd outputs.
    #[test]
    fn paired_units_equal_a_dot_per_unit_bit_for_bit() {
        let mut r = rng::stream(6, "dot2");
        for n in [1usize, 3, 16, 17, 33, 64] {
            let v =
                |r: &mut Rng| -> Vec<f64> { (0..n).map(|_| rng::uniform(r, -2.0, 2.0)).collect() };
            let (a, b, x) = (v(&mut r), v(&mut r), v(&mut r));
            let (u, w) = dot2_body(&a, &b, &x);
            assert_eq!(u.to_bits(), dot(&a, &x).to_bits(), "n {n}");
            assert_eq!(w.to_bits(), dot(&b, &x).to_bits(), "n {n}");
            #[cfg(target_arch = "x86_64")]
            if has_avx2() {
                // SAFETY: the CPU supports AVX2.
                let (ui, wi) = unsafe { dot2_avx2(&a, &b, &x) };
                assert_eq!(
                    (ui.to_bits(), wi.to_bits()),
                    (u.to_bits(), w.to_bits()),
                    "n {n}"
                );
            }
        }
        for (d, h, k) in [(4, 64, 2), (3, 33, 3), (2, 17, 1)] {
            let mut m = Mlp::new(d, h, k, &mut r);
            let s: Vec<f64> = (0..d).map(|_| rng::uniform(&mut r, -3.0, 3.0)).collect();
            let [w1, b1, w2, b2, w3, b3] = m.offsets();
            let p = m.params.clone();
            let mut h1: Vec<f64> = (0..h)
                .map(|i| {
                    p[b1 + i]
                        + p[w1 + i * d..][..d]
                            .iter()
                            .zip(&s)
                            .map(|(w, x)| w * x)
                            .sum::<f64>()
                })
                .collect();
            tanh_slice(&mut h1);
            let mut h2: Vec<f64> = (0..h)
                .map(|i| p[b2 + i] + dot(&p[w2 + i * h..][..h], &h1))
                .collect();
            tanh_slice(&mut h2);
            let want: Vec<u64> = (0..k)
                .map(|j| (p[b3 + j] + dot(&p[w3 + j * h..][..h], &h2)).to_bits())
                .collect();
            let (mut fast, mut portable) = (vec![0.0; k], vec![0.0; k]);
            m.forward(&s, &mut fast);
            m.forward_body::<false>(&s, &mut portable);
            assert_eq!(
                fast.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want,
                "d {d} h {h} k {k}"
            );
            assert_eq!(
                portable.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want
            );
        }
    }

    #[test]
    fn vector_tanh_matches_libm_on_every_path() {
        let xs: Vec<f64> = (-40_000..=40_000)
            .map(|i| i as f64 * 0.0005)
            .chain([1e3, -1e3, 1e-300, -0.0, 0.0, 25.0])
            .collect();
        let mut a = xs.clone();
        tanh_slice(&mut a);
        let mut b = xs.clone();
        tanh_slice_body(&mut b);
        let mut worst: f64 = 0.0;
        for ((x, ya), yb) in xs.iter().zip(&a).zip(&b) {
            assert_eq!(ya.to_bits(), yb.to_bits(), "paths differ at {x}");
            worst = worst.max((ya - x.tanh()).abs());
        }
        assert!(worst < 5e-16, "max |error| vs libm = {worst:e}");
        assert_eq!(a[a.len() - 6], 1.0);
        assert_eq!(a[a.len() - 5], -1.0);
        // NaN stays NaN on every path (an overflow must reach the logits),
        // and ±inf saturate.
        let mut z = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        tanh_slice(&mut z);
        assert!(z[0].is_nan(), "tanh(NaN) = {}", z[0]);
        assert_eq!(&z[1..], &[1.0, -1.0]);
        let mut z = [f64::NAN];
        tanh_slice_body(&mut z);
        assert!(z[0].is_nan());
    }

    #[test]
    fn init_bounds_follow_pytorch() {
        let m = Mlp::new(4, 64, 2, &mut rng::stream(1, "t"));
        let l = m.layout();
        let w1 = &m.params()[l[0].offset..l[0].offset + l[0].len()];
        assert!(w1.iter().all(|w| w.abs() <= 0.5));
        let w3 = &m.params()[l[4].offset..l[4].offset + l[4].len()];
        assert!(w3.iter().all(|w| w.abs() <= 0.125));
        assert!(w3.iter().any(|w| w.abs() > 0.1), "uses the full range");
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn backward_matches_finite_differences() {
        for (d, h, k) in [(4, 8, 2), (6, 5, 3), (2, 3, 1)] {
            let mut m = Mlp::new(d, h, k, &mut rng::stream(d as u64, "fd"));
            let mut r = rng::stream(9, "x");
            let s: Vec<f64> = (0..d).map(|_| rng::uniform(&mut r, -1.0, 1.0)).collect();
            let dl: Vec<f64> = (0..k).map(|_| rng::uniform(&mut r, -1.0, 1.0)).collect();
            let mut g = vec![0.0; m.num_params()];
            m.backward(&s, &dl, &mut g);
            for i in 0..m.num_params() {
                let eps = 1e-6;
                let orig = m.params[i];
                let f = |m: &mut Mlp| {
                    let mut o = vec![0.0; k];
                    m.logits(&s, None, &mut o);
                    o.iter().zip(&dl).map(|(a, b)| a * b).sum::<f64>()
                };
                m.params[i] = orig + eps;
                let fp = f(&mut m);
                m.params[i] = orig - eps;
                let fm = f(&mut m);
                m.params[i] = orig;
                let fd = (fp - fm) / (2.0 * eps);
                assert!((fd - g[i]).abs() < 1e-8, "param {i}: fd {fd} vs {}", g[i]);
            }
        }
    }
}
