//! The MLP's inner kernels: dense layers two units at a time, the paired and
//! single dot products (portable and AVX2 intrinsics, the same bits on every
//! path), and the vectorised tanh. Every sum runs in one fixed order, so a
//! seeded run does not depend on the CPU it ran on.

/// `y = W x + b` for the dense layer whose weights (row-major, one row per
/// entry of `y`) start at `w` and biases at `b` in `p`: rows two at a time.
#[inline(always)]
pub(super) fn dense_pairs<const AVX2: bool>(
    p: &[f64],
    w: usize,
    b: usize,
    x: &[f64],
    y: &mut [f64],
) {
    let n = x.len();
    let row = |j: usize| &p[w + j * n..w + (j + 1) * n];
    let mut j = 0;
    while j + 2 <= y.len() {
        let (u, v) = dot2::<AVX2>(row(j), row(j + 1), x);
        y[j] = p[b + j] + u;
        y[j + 1] = p[b + j + 1] + v;
        j += 2;
    }
    if j < y.len() {
        y[j] = p[b + j] + dot_body(row(j), x);
    }
}

/// [`dot2_body`], by AVX2 intrinsics when `AVX2` (the caller runs on a CPU
/// with AVX2: it was dispatched on [`has_avx2`]).
#[inline(always)]
pub(super) fn dot2<const AVX2: bool>(a: &[f64], b: &[f64], x: &[f64]) -> (f64, f64) {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: AVX2 callers are only reached after `has_avx2()`.
        return unsafe { dot2_avx2(a, b, x) };
    }
    dot2_body(a, b, x)
}

/// [`dot2_body`] written in AVX2 intrinsics: the 16 lanes of each sum are
/// four 4-wide accumulators, updated by a multiply then an add (no FMA) and
/// combined in `dot_body`'s pairwise order, so the bits are the same. The
/// compiler's own vectorisation of `dot2_body` mixed 2- and 4-wide registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(super) fn dot2_avx2(a: &[f64], b: &[f64], x: &[f64]) -> (f64, f64) {
    use std::arch::x86_64::*;
    let n = x.len();
    assert!(a.len() == n && b.len() == n, "dot2 lengths");
    let full = n - n % 16;
    let z = _mm256_setzero_pd();
    let (mut a0, mut a1, mut a2, mut a3) = (z, z, z, z);
    let (mut b0, mut b1, mut b2, mut b3) = (z, z, z, z);
    let mut o = 0;
    while o < full {
        // SAFETY: o + 16 ≤ n = len of a, b and x.
        unsafe {
            let (pa, pb, px) = (a.as_ptr().add(o), b.as_ptr().add(o), x.as_ptr().add(o));
            let x0 = _mm256_loadu_pd(px);
            let x1 = _mm256_loadu_pd(px.add(4));
            let x2 = _mm256_loadu_pd(px.add(8));
            let x3 = _mm256_loadu_pd(px.add(12));
            a0 = _mm256_add_pd(a0, _mm256_mul_pd(_mm256_loadu_pd(pa), x0));
            b0 = _mm256_add_pd(b0, _mm256_mul_pd(_mm256_loadu_pd(pb), x0));
            a1 = _mm256_add_pd(a1, _mm256_mul_pd(_mm256_loadu_pd(pa.add(4)), x1));
            b1 = _mm256_add_pd(b1, _mm256_mul_pd(_mm256_loadu_pd(pb.add(4)), x1));
            a2 = _mm256_add_pd(a2, _mm256_mul_pd(_mm256_loadu_pd(pa.add(8)), x2));
            b2 = _mm256_add_pd(b2, _mm256_mul_pd(_mm256_loadu_pd(pb.add(8)), x2));
            a3 = _mm256_add_pd(a3, _mm256_mul_pd(_mm256_loadu_pd(pa.add(12)), x3));
            b3 = _mm256_add_pd(b3, _mm256_mul_pd(_mm256_loadu_pd(pb.add(12)), x3));
        }
        o += 16;
    }
    // Lanes 0..8 += 8..16, then 0..4 += 4..8, then 0..2 += 2..4, then 0 += 1.
    let reduce = |v0, v1, v2, v3| {
        let v = _mm256_add_pd(_mm256_add_pd(v0, v2), _mm256_add_pd(v1, v3));
        let h = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd::<1>(v));
        _mm_cvtsd_f64(h) + _mm_cvtsd_f64(_mm_unpackhi_pd(h, h))
    };
    let (mut u, mut v) = (reduce(a0, a1, a2, a3), reduce(b0, b1, b2, b3));
    for j in full..n {
        u += a[j] * x[j];
        v += b[j] * x[j];
    }
    (u, v)
}

/// `(dot_body(a, x), dot_body(b, x))`, bit-for-bit, in one pass over `x`.
#[inline(always)]
pub(super) fn dot2_body(a: &[f64], b: &[f64], x: &[f64]) -> (f64, f64) {
    let (mut acc_a, mut acc_b) = ([0.0f64; 16], [0.0f64; 16]);
    let (ca, cb, cx) = (a.chunks_exact(16), b.chunks_exact(16), x.chunks_exact(16));
    let (ra, rb, rx) = (ca.remainder(), cb.remainder(), cx.remainder());
    for ((p, q), y) in ca.zip(cb).zip(cx) {
        for l in 0..16 {
            acc_a[l] += p[l] * y[l];
            acc_b[l] += q[l] * y[l];
        }
    }
    for w in [8, 4, 2, 1] {
        for l in 0..w {
            acc_a[l] += acc_a[l + w];
            acc_b[l] += acc_b[l + w];
        }
    }
    let (mut u, mut v) = (acc_a[0], acc_b[0]);
    for ((p, q), y) in ra.iter().zip(rb).zip(rx) {
        u += p * y;
        v += q * y;
    }
    (u, v)
}

/// Dot product with 16 independent accumulators.
///
/// One accumulator per lane keeps the sum order fixed (so results are the same
/// on every CPU and code path) while giving the FPU 16 independent chains: the
/// loop is throughput-bound, not add-latency-bound. The order is: lane
/// `j mod 16` accumulates element j, lanes are combined pairwise, then the
/// remainder is added.
#[inline(always)]
pub(super) fn dot_body(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 16];
    let (ca, cb) = (a.chunks_exact(16), b.chunks_exact(16));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..16 {
            acc[l] += x[l] * y[l];
        }
    }
    for w in [8, 4, 2, 1] {
        for l in 0..w {
            acc[l] += acc[l + w];
        }
    }
    let mut s = acc[0];
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

// The stand-alone dot product and tanh below are the passes' building blocks
// compiled on their own: the tests hold the inlined passes to them.
#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
pub(super) fn dot_avx2(a: &[f64], b: &[f64]) -> f64 {
    // Same code, compiled with 4-wide vectors; no FMA, so bit-identical to the portable path.
    dot_body(a, b)
}

#[cfg(test)]
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { dot_avx2(a, b) };
        }
    }
    dot_body(a, b)
}

/// Whether this CPU has AVX2 (checked once): the vector paths of the MLP and
/// of the trainer's Adam step dispatch on it.
#[cfg(target_arch = "x86_64")]
pub(crate) fn has_avx2() -> bool {
    use std::sync::OnceLock;
    static AVX2: OnceLock<bool> = OnceLock::new();
    *AVX2.get_or_init(|| std::arch::is_x86_feature_detected!("avx2"))
}

/// In-place tanh of a slice, vectorisable.
///
/// libm's `tanh`, then `exp` + a division per element, were over half of an MLP
/// forward pass: scalar calls with long latencies. This evaluates
/// tanh|x| = (1 − e^{−2|x|}) / (1 + e^{−2|x|}) with an inline exp (Cody–Waite
/// reduction e^a = 2^k·e^r, |r| ≤ ln2/2, degree-12 Taylor polynomial, 2^k built
/// from the exponent bits), so the whole loop compiles to vector instructions.
/// Error ≤ ~3e-16 against libm (tested). Backward uses the stored activations,
/// so gradients are exact for this forward.
#[inline(always)]
pub(super) fn tanh_slice_body(z: &mut [f64]) {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5·2^52: adding it rounds to an integer held in the low mantissa bits.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    const MASK: u64 = (1 << 52) - 1;
    for v in z.iter_mut() {
        let x = *v;
        // e^{-40} ≈ 4e-18: beyond this tanh is ±1 to the last bit anyway.
        // A comparison, not `f64::max`: `max` would turn NaN into -40 and so
        // tanh(NaN) into ±1, hiding an overflow inside the network (NaN must
        // reach the logits, where it is refused).
        let a = -2.0 * x.abs();
        let a = if a < -40.0 { -40.0 } else { a };
        let kf = a * LOG2E + SHIFT;
        let kbits = kf.to_bits();
        let k = kf - SHIFT;
        let r = (a - k * LN2_HI) - k * LN2_LO;
        let mut p = 1.0 / 479_001_600.0;
        for c in [
            1.0 / 39_916_800.0,
            1.0 / 3_628_800.0,
            1.0 / 362_880.0,
            1.0 / 40_320.0,
            1.0 / 5_040.0,
            1.0 / 720.0,
            1.0 / 120.0,
            1.0 / 24.0,
            1.0 / 6.0,
            0.5,
            1.0,
            1.0,
        ] {
            p = p * r + c;
        }
        // 2^k from the integer in kbits' low bits (offset by 2^51).
        let scale = f64::from_bits(((kbits & MASK).wrapping_sub(1 << 51).wrapping_add(1023)) << 52);
        let t = p * scale;
        *v = ((1.0 - t) / (1.0 + t)).copysign(x);
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
pub(super) fn tanh_slice_avx2(z: &mut [f64]) {
    tanh_slice_body(z)
}

/// tanh of every element of `z`, on the widest vector unit available (same results on all paths).
#[cfg(test)]
pub(super) fn tanh_slice(z: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { tanh_slice_avx2(z) };
        }
    }
    tanh_slice_body(z)
}
