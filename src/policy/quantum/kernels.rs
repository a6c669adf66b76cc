//! Statevector kernels: the only code that touches all 2^d amplitudes.
//!
//! Bit order: qubit `q` is bit `q` of the amplitude index (qubit 0 is the least
//! significant bit). Every kernel iterates with `chunks_exact`/`split_at_mut`/`zip`
//! so the optimiser sees no bounds checks in the inner loop.

use super::complex::{C64, Mat2};

/// Applies the single-qubit gate `u` to qubit `q`, in place, as a 2×2 update of
/// every amplitude pair `(j, j | 1<<q)` with bit `q` of `j` clear.
#[inline(always)]
pub(crate) fn apply_1q(state: &mut [C64], q: usize, u: &Mat2) {
    let [u00, u01, u10, u11] = u.m;
    let stride = 1usize << q;
    if stride == 1 {
        for pair in state.chunks_exact_mut(2) {
            let (a, b) = (pair[0], pair[1]);
            pair[0] = u00 * a + u01 * b;
            pair[1] = u10 * a + u11 * b;
        }
    } else {
        // Strides ≥ 2 are even: two independent pairs per step, which the
        // optimiser packs into one 256-bit register each.
        for block in state.chunks_exact_mut(2 * stride) {
            let (lo, hi) = block.split_at_mut(stride);
            for (x, y) in lo.chunks_exact_mut(2).zip(hi.chunks_exact_mut(2)) {
                let (a0, a1, b0, b1) = (x[0], x[1], y[0], y[1]);
                x[0] = u00 * a0 + u01 * b0;
                x[1] = u00 * a1 + u01 * b1;
                y[0] = u10 * a0 + u11 * b0;
                y[1] = u10 * a1 + u11 * b1;
            }
        }
    }
}

/// Writes the product state ⊗_q (c0_q|0⟩ + c1_q|1⟩) into `state` (length 2^d),
/// where `column(q) = (c0_q, c1_q)`. This replaces d single-qubit gates on
/// |0…0⟩ by d doubling steps.
#[inline(always)]
pub(crate) fn product_state(
    state: &mut [C64],
    qubits: usize,
    column: impl Fn(usize) -> (C64, C64),
) {
    state[0] = C64::ONE;
    for q in 0..qubits {
        let (c0, c1) = column(q);
        let half = 1usize << q;
        let (lo, hi) = state[..2 * half].split_at_mut(half);
        for (x, y) in lo.iter_mut().zip(hi.iter_mut()) {
            let a = *x;
            *x = a * c0;
            *y = a * c1;
        }
    }
}

/// `dst[k] = src[table[k]]`: applies a basis permutation (the CNOT ladder).
#[inline(always)]
pub(crate) fn gather(dst: &mut [C64], src: &[C64], table: &[u32]) {
    for (d, &i) in dst.iter_mut().zip(table) {
        *d = src[i as usize];
    }
}

/// Σ_j diag_j |state_j|²: the expectation of a diagonal observable.
#[inline(always)]
pub(crate) fn diag_expectation(state: &[C64], diag: &[f64]) -> f64 {
    state.iter().zip(diag).map(|(a, d)| d * a.norm_sqr()).sum()
}

/// `[Im⟨λ|X_q|φ⟩, Im⟨λ|Y_q|φ⟩, Im⟨λ|Z_q|φ⟩]`. A rotation exp(−iθA/2) whose
/// conjugated generator is A = n·σ (real Bloch vector n) right before φ has
/// derivative `Im⟨λ|A|φ⟩ = n · v`, so one pass yields the gradients of all three
/// rotations acting on qubit `q`.
#[inline(always)]
pub(crate) fn pauli_overlaps(phi: &[C64], lambda: &[C64], q: usize) -> [f64; 3] {
    let stride = 1usize << q;
    // Two interleaved accumulator sets (even and odd pairs) break the add
    // dependency chains and let the two halves share one SIMD register; the
    // summation order is fixed in the source, so results do not depend on the CPU.
    // s = Σ conj(y0)·x1, t = Σ conj(y1)·x0, z = Σ Im(conj(y0)x0) − Im(conj(y1)x1).
    let mut acc = [Overlap::default(); 2];
    if stride == 1 {
        let (pc, pr) = (phi.chunks_exact(4), phi.chunks_exact(4).remainder());
        let lc = lambda.chunks_exact(4);
        let lr = lambda.chunks_exact(4).remainder();
        for (p, l) in pc.zip(lc) {
            acc[0].add(p[0], p[1], l[0], l[1]);
            acc[1].add(p[2], p[3], l[2], l[3]);
        }
        if let ([x0, x1], [y0, y1]) = (pr, lr) {
            acc[0].add(*x0, *x1, *y0, *y1);
        }
    } else {
        for (pb, lb) in phi
            .chunks_exact(2 * stride)
            .zip(lambda.chunks_exact(2 * stride))
        {
            let (p0, p1) = pb.split_at(stride);
            let (l0, l1) = lb.split_at(stride);
            let pairs = p0.chunks_exact(2).zip(p1.chunks_exact(2));
            for ((x0, x1), (y0, y1)) in pairs.zip(l0.chunks_exact(2).zip(l1.chunks_exact(2))) {
                acc[0].add(x0[0], x1[0], y0[0], y1[0]);
                acc[1].add(x0[1], x1[1], y0[1], y1[1]);
            }
        }
    }
    let (s, t, z) = (
        acc[0].s + acc[1].s,
        acc[0].t + acc[1].t,
        acc[0].z + acc[1].z,
    );
    // X = |0⟩⟨1| + |1⟩⟨0|, Y = −i|0⟩⟨1| + i|1⟩⟨0|, Z = |0⟩⟨0| − |1⟩⟨1|.
    [s.im + t.im, t.re - s.re, z]
}

/// Partial sums of [`pauli_overlaps`].
#[derive(Clone, Copy, Default)]
struct Overlap {
    s: C64,
    t: C64,
    z: f64,
}

impl Overlap {
    #[inline(always)]
    fn add(&mut self, x0: C64, x1: C64, y0: C64, y1: C64) {
        self.s += y0.conj_mul(x1);
        self.t += y1.conj_mul(x0);
        self.z += (y0.re * x0.im - y0.im * x0.re) - (y1.re * x1.im - y1.im * x1.re);
    }
}
