//! The layered ansatz as an allocation-free simulator with exact gradients.
//!
//! Three exact rewrites make it fast; none changes a result beyond rounding:
//!
//! * **Fusion.** On each qubit, a layer applies RX(enc)·RX(a)·RY(b)·RZ(c) with no
//!   other gate on that qubit in between, so they fuse to one 2×2 unitary
//!   `U = RZ(c)·RY(b)·RX(a + enc)`. The rotations of one layer act on different
//!   qubits and commute, so their order inside a layer is free.
//! * **Product start.** Layer 0 acts on |0…0⟩ with single-qubit gates only, so its
//!   output is a product state built in d doubling steps.
//! * **Folded readout.** The CNOT ladder is the basis permutation
//!   `C(j)_k = j_0 ⊕ … ⊕ j_k` (prefix XOR). The last ladder is never simulated:
//!   a diagonal observable O after it is the diagonal observable `O∘C` before it.
//!
//! Gradients use the stored post-rotation state φ_l of every layer. For the
//! adjoint method, λ_l = (everything after layer l's rotations)† H ψ is swept
//! backwards; the derivative of a gate exp(−iθP/2) that sits right before φ_l is
//! `2 Re⟨λ_l|(−i/2) P̃ |φ_l⟩ = Im⟨λ_l|P̃|φ_l⟩`, where P̃ is P conjugated by the
//! fused gate's later factors (Z for RZ, RZ·Y·RZ† for RY, W·X·W† with W = RZ·RY
//! for RX). With P̃ = n·σ, that is n · (Im⟨λ|X|φ⟩, Im⟨λ|Y|φ⟩, Im⟨λ|Z|φ⟩), so one
//! pass over the state per qubit gives all three rotation gradients.
//! Parameter shift evaluates the ±π/2-shifted circuits exactly, restarting each
//! from the stored φ_l: a shift of θ by ±π/2 is the extra gate exp(∓iπ/4·P̃)
//! applied to φ_l.
//!
//! Everything that depends on θ alone (the trigonometry of L·d·3 angles, the
//! fused gates without encoding, the conjugated generators) is cached and only
//! rebuilt when θ changes, so a rollout with fixed parameters pays for d sines
//! and cosines of the encoding per step. On x86-64 CPUs with AVX2 the same
//! kernels run compiled for AVX2 (chosen at run time, bit-identical results).

use super::complex::{C64, Mat2};
use super::kernels::{apply_1q, diag_expectation, gather, pauli_overlaps, product_state};
use super::{CircuitError, GradMethod, MAX_QUBITS, Observable};

/// Calls `$body(d)` with `d` a literal for small registers, so that every loop
/// over amplitudes gets a compile-time trip count and unrolls; larger
/// registers take the generic path, where the loops are long anyway.
macro_rules! specialise {
    ($d:expr, $body:expr) => {
        match $d {
            1 => $body(1),
            2 => $body(2),
            3 => $body(3),
            4 => $body(4),
            5 => $body(5),
            6 => $body(6),
            d => $body(d),
        }
    };
}

/// A fixed-shape ansatz (qubits, layers, re-uploading, observables) with every
/// buffer it needs, so [`Circuit::expectations`] and [`Circuit::gradient`] never
/// allocate and can be called once per environment step.
#[derive(Debug, Clone)]
pub struct Circuit {
    qubits: usize,
    layers: usize,
    reupload: bool,
    dim: usize,
    observables: Vec<Observable>,
    /// Observable index → row of `signs` (duplicate observables share a row).
    obs_row: Vec<usize>,
    /// `[rows][dim]`: ±1 eigenvalue of each distinct observable, folded through the last ladder.
    signs: Vec<f64>,
    row_values: Vec<f64>,
    /// `forward_gather[k] = C⁻¹(k)`; `backward_gather[j] = C(j)`.
    forward_gather: Vec<u32>,
    backward_gather: Vec<u32>,
    /// θ the trigonometric cache below was built for.
    cached_theta: Vec<f64>,
    cache_valid: bool,
    /// `[L][d]`: RZ(c)·RY(b)·RX(a), without the encoding angle.
    base: Vec<Mat2>,
    /// `[L][d]`: Bloch vectors of the conjugated generators of RX and RY (that of RZ is Z itself).
    gen_x: Vec<[f64; 3]>,
    gen_y: Vec<[f64; 3]>,
    /// `[L][d]`: the fused gates of the current call, encoding included.
    gates: Vec<Mat2>,
    /// `[L][dim]`: φ_l, the state after layer l's rotations (before its ladder).
    states: Vec<C64>,
    work: Vec<C64>,
    scratch: Vec<C64>,
    /// Diagonal of the folded weighted observable H = Σ_k w_k O_k.
    hdiag: Vec<f64>,
    /// Run the kernels compiled for AVX2 (wider registers, three-operand
    /// instructions). No FMA: the results are bit-identical to the portable
    /// path, so a seeded run does not depend on the CPU it ran on.
    avx2: bool,
}

impl Circuit {
    /// Builds the simulator for `qubits` qubits, `layers` layers, encoding once
    /// (`reupload = false`) or before every layer, reading out `observables`.
    pub fn new(
        qubits: usize,
        layers: usize,
        reupload: bool,
        observables: &[Observable],
    ) -> Result<Self, CircuitError> {
        if qubits == 0 {
            return Err(CircuitError::NoQubits);
        }
        if qubits > MAX_QUBITS {
            return Err(CircuitError::TooManyQubits {
                qubits,
                max: MAX_QUBITS,
            });
        }
        if layers == 0 {
            return Err(CircuitError::NoLayers);
        }
        let dim = 1usize << qubits;
        let ladder = |j: usize| {
            let (mut acc, mut out) = (0, 0);
            for k in 0..qubits {
                acc ^= (j >> k) & 1;
                out |= acc << k;
            }
            out
        };
        let backward_gather: Vec<u32> = (0..dim).map(|j| ladder(j) as u32).collect();
        let mut forward_gather = vec![0u32; dim];
        for (j, &c) in backward_gather.iter().enumerate() {
            forward_gather[c as usize] = j as u32;
        }

        let mut masks: Vec<usize> = Vec::new();
        let mut obs_row = Vec::with_capacity(observables.len());
        for o in observables {
            let mask = match *o {
                Observable::Z(q) if q < qubits => 1usize << q,
                Observable::Z(q) => {
                    return Err(CircuitError::ObservableOutOfRange { qubit: q, qubits });
                }
                Observable::ZAll => dim - 1,
            };
            let row = masks.iter().position(|&m| m == mask).unwrap_or_else(|| {
                masks.push(mask);
                masks.len() - 1
            });
            obs_row.push(row);
        }
        let mut signs = Vec::with_capacity(masks.len() * dim);
        for &mask in &masks {
            for &c in &backward_gather {
                let odd = (c as usize & mask).count_ones() & 1;
                signs.push(if odd == 1 { -1.0 } else { 1.0 });
            }
        }

        let gates = layers * qubits;
        Ok(Circuit {
            qubits,
            layers,
            reupload,
            dim,
            observables: observables.to_vec(),
            obs_row,
            row_values: vec![0.0; masks.len()],
            signs,
            forward_gather,
            backward_gather,
            cached_theta: vec![0.0; gates * 3],
            cache_valid: false,
            base: vec![Mat2::IDENTITY; gates],
            gen_x: vec![[0.0; 3]; gates],
            gen_y: vec![[0.0; 3]; gates],
            gates: vec![Mat2::IDENTITY; gates],
            states: vec![C64::ZERO; layers * dim],
            work: vec![C64::ZERO; dim],
            scratch: vec![C64::ZERO; dim],
            hdiag: vec![0.0; dim],
            avx2: detect_avx2(),
        })
    }

    /// Number of qubits d.
    pub fn qubits(&self) -> usize {
        self.qubits
    }
    /// Number of layers L.
    pub fn layers(&self) -> usize {
        self.layers
    }
    /// Whether the encoding is repeated before every layer.
    pub fn reupload(&self) -> bool {
        self.reupload
    }
    /// The observables, in the order of every expectation/weight slice.
    pub fn observables(&self) -> &[Observable] {
        &self.observables
    }
    /// Number of encoding blocks: L with re-uploading, else 1.
    pub fn encoding_blocks(&self) -> usize {
        if self.reupload { self.layers } else { 1 }
    }
    /// Length of `theta`: L·d·3.
    pub fn num_theta(&self) -> usize {
        self.layers * self.qubits * 3
    }
    /// Length of `angles`: n_enc·d.
    pub fn num_angles(&self) -> usize {
        self.encoding_blocks() * self.qubits
    }

    /// Writes ⟨O_k⟩ for every observable into `out`.
    ///
    /// `angles[k*d + i]` is the encoding angle of qubit i in block k;
    /// `theta[(l*d + i)*3 + g]` the RX/RY/RZ (g = 0/1/2) angle of qubit i in layer l.
    pub fn expectations(&mut self, angles: &[f64], theta: &[f64], out: &mut [f64]) {
        assert_eq!(
            out.len(),
            self.observables.len(),
            "expectation buffer length"
        );
        self.prepare(angles, theta);
        self.forward();
        self.write_expectations(out);
    }

    /// Gradient of ⟨H⟩, H = Σ_k `weights[k]`·O_k, with respect to `theta` and
    /// `angles` (one vector–Jacobian product), plus every ⟨O_k⟩ into `expvals`.
    ///
    /// All outputs are overwritten, not accumulated. One-hot `weights` give one
    /// row of the Jacobian.
    #[allow(clippy::too_many_arguments)]
    pub fn gradient(
        &mut self,
        angles: &[f64],
        theta: &[f64],
        weights: &[f64],
        method: GradMethod,
        expvals: &mut [f64],
        grad_theta: &mut [f64],
        grad_angles: &mut [f64],
    ) {
        self.gradient_from(
            None,
            angles,
            theta,
            weights,
            method,
            expvals,
            grad_theta,
            grad_angles,
        )
    }

    /// Floats [`Circuit::save_states`] writes: φ_0 … φ_{L−1}, re and im of each amplitude.
    pub fn states_len(&self) -> usize {
        2 * self.layers * self.dim
    }

    /// Copies the states φ_0 … φ_{L−1} of the last forward pass (by
    /// [`Circuit::expectations`] or [`Circuit::gradient`]) into `out`
    /// ([`Circuit::states_len`] floats), for [`Circuit::gradient_from`].
    pub fn save_states(&self, out: &mut [f64]) {
        assert_eq!(out.len(), self.states_len(), "states buffer length");
        for (c, o) in self.states.iter().zip(out.chunks_exact_mut(2)) {
            o[0] = c.re;
            o[1] = c.im;
        }
    }

    /// [`Circuit::gradient`], resuming from `states` saved by
    /// [`Circuit::save_states`] after a forward pass at these same `angles`
    /// and `theta` instead of running the forward pass again (`None` runs
    /// it). The states are what that forward pass would compute, so the
    /// outputs are bit-for-bit those of [`Circuit::gradient`].
    #[allow(clippy::too_many_arguments)]
    pub fn gradient_from(
        &mut self,
        states: Option<&[f64]>,
        angles: &[f64],
        theta: &[f64],
        weights: &[f64],
        method: GradMethod,
        expvals: &mut [f64],
        grad_theta: &mut [f64],
        grad_angles: &mut [f64],
    ) {
        let k = self.observables.len();
        assert_eq!(weights.len(), k, "weights length");
        assert_eq!(expvals.len(), k, "expectation buffer length");
        assert_eq!(grad_theta.len(), self.num_theta(), "grad_theta length");
        assert_eq!(grad_angles.len(), self.num_angles(), "grad_angles length");
        self.prepare(angles, theta);
        match states {
            Some(saved) => {
                assert_eq!(saved.len(), self.states_len(), "states buffer length");
                for (c, v) in self.states.iter_mut().zip(saved.chunks_exact(2)) {
                    *c = C64::new(v[0], v[1]);
                }
            }
            None => self.forward(),
        }
        self.write_expectations(expvals);
        self.build_hdiag(weights);
        match method {
            GradMethod::Adjoint => self.adjoint(grad_theta),
            GradMethod::ParameterShift => self.parameter_shift(grad_theta),
        }
        // RX(enc) and RX(θ_{l,i,0}) are adjacent on the same qubit and fuse to
        // RX(enc + θ), so both derivatives are the same number (for parameter
        // shift, the two shifted circuits are literally identical).
        let d = self.qubits;
        for (blk, g) in grad_angles.chunks_exact_mut(d).enumerate() {
            let l = if self.reupload { blk } else { 0 };
            for (q, out) in g.iter_mut().enumerate() {
                *out = grad_theta[(l * d + q) * 3];
            }
        }
    }

    /// Refreshes the θ-only cache if θ changed, then folds this call's encoding
    /// angles into the gates of the encoding layers.
    fn prepare(&mut self, angles: &[f64], theta: &[f64]) {
        assert_eq!(theta.len(), self.num_theta(), "theta length");
        assert_eq!(angles.len(), self.num_angles(), "angles length");
        if !self.cache_valid || self.cached_theta != theta {
            self.rebuild_cache(theta);
        }
        let d = self.qubits;
        for (blk, enc) in angles.chunks_exact(d).enumerate() {
            let l = if self.reupload { blk } else { 0 };
            let base = &self.base[l * d..(l + 1) * d];
            let gates = &mut self.gates[l * d..(l + 1) * d];
            for ((g, b), &a) in gates.iter_mut().zip(base).zip(enc) {
                let (s, c) = (0.5 * a).sin_cos();
                *g = b.mul(&Mat2::rx(c, s));
            }
        }
    }

    fn rebuild_cache(&mut self, theta: &[f64]) {
        for (i, t) in theta.chunks_exact(3).enumerate() {
            let (sa, ca) = (0.5 * t[0]).sin_cos();
            let (sb, cb) = (0.5 * t[1]).sin_cos();
            let (sc, cc) = (0.5 * t[2]).sin_cos();
            let rz = Mat2::rz(cc, sc);
            let w = rz.mul(&Mat2::ry(cb, sb));
            self.base[i] = w.mul(&Mat2::rx(ca, sa));
            self.gen_x[i] = w.mul(&Mat2::PAULI_X).mul(&w.adjoint()).bloch();
            self.gen_y[i] = rz.mul(&Mat2::PAULI_Y).mul(&rz.adjoint()).bloch();
        }
        // Layers without encoding keep these gates until θ changes.
        self.gates.copy_from_slice(&self.base);
        self.cached_theta.copy_from_slice(theta);
        self.cache_valid = true;
    }

    /// Fills `states` with φ_0 … φ_{L−1}.
    fn forward(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is only set when the running CPU supports AVX2 (see `new`).
            return unsafe { self.forward_avx2() };
        }
        specialise!(self.qubits, |d| self.forward_impl(d))
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn forward_avx2(&mut self) {
        specialise!(self.qubits, |d| self.forward_impl(d))
    }

    #[inline(always)]
    fn forward_impl(&mut self, d: usize) {
        let n = 1usize << d;
        let gates = &self.gates;
        product_state(&mut self.states[..n], d, |q| (gates[q].m[0], gates[q].m[2]));
        for l in 1..self.layers {
            let (prev, cur) = self.states.split_at_mut(l * n);
            let cur = &mut cur[..n];
            gather(cur, &prev[(l - 1) * n..l * n], &self.forward_gather[..n]);
            let layer = &gates[l * d..(l + 1) * d];
            // Indexing by a constant-trip-count `q` (not `enumerate`) lets the
            // compiler unroll and turn every stride 1 << q into a constant.
            #[allow(clippy::needless_range_loop)]
            for q in 0..d {
                apply_1q(cur, q, &layer[q]);
            }
        }
    }

    fn last_state(&self) -> &[C64] {
        &self.states[(self.layers - 1) * self.dim..]
    }

    fn write_expectations(&mut self, out: &mut [f64]) {
        let n = self.dim;
        let last = &self.states[(self.layers - 1) * n..];
        for (v, signs) in self.row_values.iter_mut().zip(self.signs.chunks_exact(n)) {
            *v = diag_expectation(last, signs);
        }
        for (o, &row) in out.iter_mut().zip(&self.obs_row) {
            *o = self.row_values[row];
        }
    }

    fn build_hdiag(&mut self, weights: &[f64]) {
        let n = self.dim;
        self.hdiag.fill(0.0);
        for (&w, &row) in weights.iter().zip(&self.obs_row) {
            let signs = &self.signs[row * n..(row + 1) * n];
            for (h, s) in self.hdiag.iter_mut().zip(signs) {
                *h += w * s;
            }
        }
    }

    fn adjoint(&mut self, grad_theta: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is only set when the running CPU supports AVX2 (see `new`).
            return unsafe { self.adjoint_avx2(grad_theta) };
        }
        specialise!(self.qubits, |d| self.adjoint_impl(d, grad_theta))
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn adjoint_avx2(&mut self, grad_theta: &mut [f64]) {
        specialise!(self.qubits, |d| self.adjoint_impl(d, grad_theta))
    }

    #[inline(always)]
    fn adjoint_impl(&mut self, d: usize, grad_theta: &mut [f64]) {
        let n = 1usize << d;
        let work = &mut self.work[..n];
        let scratch = &mut self.scratch[..n];
        let last = &self.states[(self.layers - 1) * n..self.layers * n];
        for ((lam, phi), h) in work.iter_mut().zip(last).zip(&self.hdiag[..n]) {
            *lam = phi.scale(*h);
        }
        for l in (0..self.layers).rev() {
            let phi = &self.states[l * n..(l + 1) * n];
            for q in 0..d {
                let v = pauli_overlaps(phi, work, q);
                let i = l * d + q;
                let dot = |n: &[f64; 3]| n[0] * v[0] + n[1] * v[1] + n[2] * v[2];
                let g = &mut grad_theta[i * 3..i * 3 + 3];
                g[0] = dot(&self.gen_x[i]);
                g[1] = dot(&self.gen_y[i]);
                g[2] = v[2];
            }
            if l > 0 {
                let layer = &self.gates[l * d..(l + 1) * d];
                #[allow(clippy::needless_range_loop)]
                for q in 0..d {
                    apply_1q(work, q, &layer[q].adjoint());
                }
                gather(scratch, work, &self.backward_gather[..n]);
                work.copy_from_slice(scratch);
            }
        }
    }

    fn parameter_shift(&mut self, grad_theta: &mut [f64]) {
        let d = self.qubits;
        for l in 0..self.layers {
            for q in 0..d {
                let i = l * d + q;
                let generators = [
                    Mat2::from_bloch(self.gen_x[i]),
                    Mat2::from_bloch(self.gen_y[i]),
                    Mat2::PAULI_Z,
                ];
                for (g, p) in generators.iter().enumerate() {
                    let plus = self.shifted_value(l, q, &Mat2::quarter_turn(p, 1.0));
                    let minus = self.shifted_value(l, q, &Mat2::quarter_turn(p, -1.0));
                    grad_theta[i * 3 + g] = 0.5 * (plus - minus);
                }
            }
        }
    }

    /// ⟨H⟩ of the circuit with `extra` inserted on qubit `q` right after layer
    /// `l`'s rotations, resuming from the stored φ_l.
    fn shifted_value(&mut self, l: usize, q: usize, extra: &Mat2) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is only set when the running CPU supports AVX2 (see `new`).
            return unsafe { self.shifted_value_avx2(l, q, extra) };
        }
        specialise!(self.qubits, |d| self.shifted_value_impl(d, l, q, extra))
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn shifted_value_avx2(&mut self, l: usize, q: usize, extra: &Mat2) -> f64 {
        specialise!(self.qubits, |d| self.shifted_value_impl(d, l, q, extra))
    }

    #[inline(always)]
    fn shifted_value_impl(&mut self, d: usize, l: usize, q: usize, extra: &Mat2) -> f64 {
        let n = 1usize << d;
        let work = &mut self.work[..n];
        let scratch = &mut self.scratch[..n];
        work.copy_from_slice(&self.states[l * n..(l + 1) * n]);
        apply_1q(work, q, extra);
        for later in l + 1..self.layers {
            gather(scratch, work, &self.forward_gather[..n]);
            let layer = &self.gates[later * d..(later + 1) * d];
            #[allow(clippy::needless_range_loop)]
            for qq in 0..d {
                apply_1q(scratch, qq, &layer[qq]);
            }
            work.copy_from_slice(scratch);
        }
        diag_expectation(work, &self.hdiag[..n])
    }

    /// Use only the portable kernels (to check they agree with the AVX2 ones).
    #[cfg(test)]
    pub(crate) fn force_portable(&mut self) {
        self.avx2 = false;
    }

    /// The final statevector (after the last CNOT ladder) of the last
    /// evaluation, in PennyLane's convention — wire 0 is the most significant bit — for inspection and tests.
    pub fn final_state(&self) -> Vec<(f64, f64)> {
        let d = self.qubits;
        let last = self.last_state();
        let mut out = vec![(0.0, 0.0); self.dim];
        for (j, a) in last.iter().enumerate() {
            let k = self.backward_gather[j] as usize;
            let pl = (0..d).fold(0, |acc, q| acc | (((k >> q) & 1) << (d - 1 - q)));
            out[pl] = (a.re, a.im);
        }
        out
    }
}

fn detect_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
