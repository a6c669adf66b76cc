//! A density-matrix simulator of the same layered ansatz as [`Circuit`], with
//! the hardware noise of a [`GateNoise`] after every gate.
//!
//! The statevector simulator fuses each wire's rotations into one gate and
//! never simulates the last CNOT ladder; under noise neither rewrite is exact
//! (a channel sits between every two gates), so this one simulates every gate
//! of the listing in [`crate::policy::quantum`], in the same order, each
//! followed by its channels:
//!
//! ```text
//! for l in 0..L:
//!     if reupload or l == 0:  for i in 0..d: RX(angles[k*d + i]) on wire i;        N1(i)
//!     for i in 0..d:  RX(θ[l,i,0]); N1(i); RY(θ[l,i,1]); N1(i); RZ(θ[l,i,2]); N1(i)
//!     for i in 0..d-1: CNOT(i, i+1); N2(i); N2(i+1)
//! bit flip (readout) on every wire, then measure
//! ```
//!
//! N1 = depolarizing(p1), N2 = depolarizing(p2), each followed by amplitude
//! damping(γ), phase damping(λ) and, when the model has T1/T2, thermal
//! relaxation for the gate's duration on the same wire. Operations on different
//! wires commute, so the order of wires inside an embedding or a rotation
//! layer does not matter (PennyLane's `AngleEmbedding` applies wire 0 first).
//!
//! ρ is stored as one vector of 4^d entries, `ρ[r][c]` at `(r << d) | c`, wire
//! q being bit q of r and c. Every gate and channel on one wire is a linear
//! map of the 2×2 blocks of ρ on that wire (a 4×4 superoperator); the
//! rotations of one wire in one layer, with the channels after each, compose
//! exactly into one such map, applied in one pass. CNOTs permute rows and
//! columns alike.
//!
//! Gradients come two ways ([`GradMethod`]), both exact under noise because
//! every channel is independent of the parameters:
//!
//! * **Parameter shift** (the paper's eq. 15): ⟨H⟩ is still a trigonometric
//!   polynomial of degree one in each rotation angle, so two shifted circuits
//!   per rotation give its derivative. The shifted circuits resume from ρ at
//!   the start of the shifted gate's layer, kept from the forward pass.
//! * **Adjoint** (Heisenberg picture): the observable, as an operator E, is
//!   swept back through the adjoint of every channel and gate, so that at any
//!   point ⟨H⟩ = Tr(E·ρ). A wire's fused map S = C·R_m ⋯ C·R_1 enters as
//!   Tr(E·S(σ)) = Re Σᵢⱼ Sᵢⱼ tᵢⱼ with tᵢⱼ = Σ conj(E)·σ over the wire's 2×2
//!   blocks; replacing R_k by dR_k/dθ in S gives every rotation's derivative
//!   from one such 4×4 sensitivity t per wire and layer. It costs about three
//!   forward passes whatever the number of parameters, and keeps d copies of
//!   ρ (one per wire of the current layer).
//!
//! [`Circuit`]: super::Circuit

use std::f64::consts::FRAC_PI_2;

use super::complex::{C64, Mat2};
use super::density_ops::{
    Super, WireMaps, apply_channel, apply_channel_adjoint, apply_cnot, apply_super, flip_bits,
    sensitivity,
};
use super::noise::{Channel, GateNoise, NoiseError};
use super::{CircuitError, GradMethod, Observable};

/// Largest register of the density-matrix simulator: ρ has 4^d entries
/// (16 MiB at d = 10) and every gate touches all of them.
pub const DENSITY_MAX_QUBITS: usize = 10;

/// Why a [`DensityCircuit`] could not be built or given a noise model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DensityError {
    /// The circuit shape is invalid (same rules as [`super::Circuit`], at most
    /// [`DENSITY_MAX_QUBITS`] qubits).
    #[error(transparent)]
    Circuit(#[from] CircuitError),
    /// A noise rate is not a probability.
    #[error(transparent)]
    Noise(#[from] NoiseError),
}

/// Which input a rotation reads.
#[derive(Debug, Clone, Copy)]
pub(super) enum Param {
    Angle(usize),
    Theta(usize),
}

/// One gate of the circuit, in time order.
#[derive(Debug, Clone, Copy)]
pub(super) enum Op {
    /// R_axis(param) on `wire`; axis 0/1/2 = X/Y/Z.
    Rot {
        wire: usize,
        axis: usize,
        param: Param,
    },
    Cnot {
        control: usize,
        target: usize,
    },
}

/// The layered ansatz of [`super::Circuit`] (same shapes, inputs and
/// observables) simulated as a density matrix under a [`GateNoise`].
///
/// A separate type rather than a method of `Circuit`: it owns 4^d-sized
/// buffers and precomputed channels, and keeping it apart leaves the
/// statevector path (and every result computed with it) untouched.
#[derive(Debug, Clone)]
pub struct DensityCircuit {
    qubits: usize,
    layers: usize,
    reupload: bool,
    observables: Vec<Observable>,
    noise: GateNoise,
    /// Channel after each one-qubit gate / on each wire of a CNOT.
    after_1q: Channel,
    after_2q: Channel,
    ops: Vec<Op>,
    /// `ops[layer_start[l]..layer_start[l + 1]]` are layer l's gates.
    layer_start: Vec<usize>,
    /// `[k][2^d]`: ±1 eigenvalue of observable k on each basis state.
    signs: Vec<f64>,
    /// `[L][4^d]`: ρ at the start of every layer, from the last forward pass.
    snapshots: Vec<C64>,
    rho: Vec<C64>,
    /// Adjoint sweep: the observable swept back (4^d) and ρ before each wire's
    /// map in the current layer (d·4^d); allocated on the first adjoint gradient.
    adjoint_e: Vec<C64>,
    adjoint_sigma: Vec<C64>,
    /// Measured distribution (readout error included) of the last run.
    probs: Vec<f64>,
    values: Vec<f64>,
}

impl DensityCircuit {
    /// Builds the simulator for the same shape as [`super::Circuit::new`],
    /// under `noise` (validated).
    pub fn new(
        qubits: usize,
        layers: usize,
        reupload: bool,
        observables: &[Observable],
        noise: GateNoise,
    ) -> Result<Self, DensityError> {
        if qubits == 0 {
            return Err(CircuitError::NoQubits.into());
        }
        if qubits > DENSITY_MAX_QUBITS {
            return Err(CircuitError::TooManyQubits {
                qubits,
                max: DENSITY_MAX_QUBITS,
            }
            .into());
        }
        if layers == 0 {
            return Err(CircuitError::NoLayers.into());
        }
        let dim = 1usize << qubits;
        let mut signs = Vec::with_capacity(observables.len() * dim);
        for o in observables {
            let mask = match *o {
                Observable::Z(q) if q < qubits => 1usize << q,
                Observable::Z(q) => {
                    return Err(CircuitError::ObservableOutOfRange { qubit: q, qubits }.into());
                }
                Observable::ZAll => dim - 1,
            };
            signs.extend((0..dim).map(|j| {
                if (j & mask).count_ones() & 1 == 1 {
                    -1.0
                } else {
                    1.0
                }
            }));
        }
        let (ops, layer_start) = gate_list(qubits, layers, reupload);
        let mut c = DensityCircuit {
            qubits,
            layers,
            reupload,
            observables: observables.to_vec(),
            noise: GateNoise::NONE,
            after_1q: Channel::IDENTITY,
            after_2q: Channel::IDENTITY,
            ops,
            layer_start,
            signs,
            snapshots: vec![C64::ZERO; layers * dim * dim],
            rho: vec![C64::ZERO; dim * dim],
            adjoint_e: Vec::new(),
            adjoint_sigma: Vec::new(),
            probs: vec![0.0; dim],
            values: vec![0.0; observables.len()],
        };
        c.set_noise(noise)?;
        Ok(c)
    }

    /// Replaces the noise model (validated; on error the old one is kept).
    pub fn set_noise(&mut self, noise: GateNoise) -> Result<(), NoiseError> {
        noise.validate()?;
        self.noise = noise;
        self.after_1q = noise.after_1q();
        self.after_2q = noise.after_2q();
        Ok(())
    }

    /// The noise model in use.
    pub fn noise(&self) -> &GateNoise {
        &self.noise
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
    /// Length of `theta`: L·d·3 (as [`super::Circuit::num_theta`]).
    pub fn num_theta(&self) -> usize {
        self.layers * self.qubits * 3
    }
    /// Length of `angles`: n_enc·d (as [`super::Circuit::num_angles`]).
    pub fn num_angles(&self) -> usize {
        (if self.reupload { self.layers } else { 1 }) * self.qubits
    }

    /// Writes the noisy ⟨O_k⟩ of every observable into `out`; inputs as in
    /// [`super::Circuit::expectations`].
    pub fn expectations(&mut self, angles: &[f64], theta: &[f64], out: &mut [f64]) {
        assert_eq!(
            out.len(),
            self.observables.len(),
            "expectation buffer length"
        );
        self.check_inputs(angles, theta);
        self.run(0, angles, theta, None, true);
        out.copy_from_slice(&self.values);
    }

    /// Gradient of the noisy ⟨H⟩, H = Σ_k `weights[k]`·O_k, with respect to
    /// `theta` and `angles` by `method` (see the module docs), plus every
    /// noisy ⟨O_k⟩ into `expvals`; outputs overwritten, as
    /// [`super::Circuit::gradient`].
    ///
    /// Unlike the noiseless circuit, the derivative by an encoding angle is no
    /// longer the one by the RX angle that follows it: a channel separates them.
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
        let k = self.observables.len();
        assert_eq!(weights.len(), k, "weights length");
        assert_eq!(expvals.len(), k, "expectation buffer length");
        assert_eq!(grad_theta.len(), self.num_theta(), "grad_theta length");
        assert_eq!(grad_angles.len(), self.num_angles(), "grad_angles length");
        self.check_inputs(angles, theta);
        self.run(0, angles, theta, None, true);
        expvals.copy_from_slice(&self.values);
        match method {
            GradMethod::ParameterShift => {
                self.shift_gradient(angles, theta, weights, grad_theta, grad_angles)
            }
            GradMethod::Adjoint => {
                self.adjoint_gradient(angles, theta, weights, grad_theta, grad_angles)
            }
        }
    }

    /// Parameter shift after a recorded forward pass.
    fn shift_gradient(
        &mut self,
        angles: &[f64],
        theta: &[f64],
        weights: &[f64],
        grad_theta: &mut [f64],
        grad_angles: &mut [f64],
    ) {
        for l in 0..self.layers {
            for i in self.layer_start[l]..self.layer_start[l + 1] {
                let Op::Rot { param, .. } = self.ops[i] else {
                    continue;
                };
                let mut h = [0.0; 2];
                for (h, shift) in h.iter_mut().zip([FRAC_PI_2, -FRAC_PI_2]) {
                    self.run(l, angles, theta, Some((i, shift)), false);
                    *h = self.values.iter().zip(weights).map(|(v, w)| v * w).sum();
                }
                let g = 0.5 * (h[0] - h[1]);
                match param {
                    Param::Angle(j) => grad_angles[j] = g,
                    Param::Theta(j) => grad_theta[j] = g,
                }
            }
        }
        // Leave `probs`/`values` describing the unshifted circuit.
        self.run(self.layers - 1, angles, theta, None, false);
    }

    /// The adjoint sweep after a recorded forward pass (module docs). Leaves
    /// `probs`/`values` of the forward pass untouched.
    fn adjoint_gradient(
        &mut self,
        angles: &[f64],
        theta: &[f64],
        weights: &[f64],
        grad_theta: &mut [f64],
        grad_angles: &mut [f64],
    ) {
        let d = self.qubits;
        let dim = 1usize << d;
        let n = dim * dim;
        if self.adjoint_e.len() != n {
            self.adjoint_e = vec![C64::ZERO; n];
            self.adjoint_sigma = vec![C64::ZERO; d * n];
        }
        // E after the readout: probabilities are F·diag(ρ) with F the
        // (symmetric) bit-flip matrix, so ⟨H⟩ = (F·h)ᵀ diag(ρ), h = Σ wₖ sₖ.
        let mut h = vec![0.0; dim];
        for (w, signs) in weights.iter().zip(self.signs.chunks_exact(dim)) {
            for (h, s) in h.iter_mut().zip(signs) {
                *h += w * s;
            }
        }
        flip_bits(&mut h, d, self.noise.readout);
        let e = &mut self.adjoint_e;
        e.fill(C64::ZERO);
        for (j, hj) in h.iter().enumerate() {
            e[j * (dim + 1)] = C64::new(*hj, 0.0);
        }
        for l in (0..self.layers).rev() {
            let (start, end) = (self.layer_start[l], self.layer_start[l + 1]);
            for i in (start..end).rev() {
                if let Op::Cnot { control, target } = self.ops[i] {
                    apply_channel_adjoint(&mut self.adjoint_e, d, target, &self.after_2q);
                    apply_channel_adjoint(&mut self.adjoint_e, d, control, &self.after_2q);
                    apply_cnot(&mut self.adjoint_e, d, control, target);
                }
            }
            // ρ before each wire's map, replayed from the layer's snapshot.
            self.rho
                .copy_from_slice(&self.snapshots[l * n..(l + 1) * n]);
            let mut maps = Vec::with_capacity(d);
            for w in 0..d {
                self.adjoint_sigma[w * n..(w + 1) * n].copy_from_slice(&self.rho);
                let m = WireMaps::new(&self.ops[start..end], w, angles, theta, &self.after_1q);
                apply_super(&mut self.rho, d, w, &m.total);
                maps.push(m);
            }
            for (w, m) in maps.iter().enumerate().rev() {
                let sigma = &self.adjoint_sigma[w * n..(w + 1) * n];
                let t = sensitivity(&self.adjoint_e, sigma, d, w);
                for (g, param) in m.derivatives().zip(&m.params) {
                    let v = 0.5 * g.contract(&t);
                    match *param {
                        Param::Angle(j) => grad_angles[j] = v,
                        Param::Theta(j) => grad_theta[j] = v,
                    }
                }
                apply_super(&mut self.adjoint_e, d, w, &m.total.adjoint());
            }
        }
    }

    /// The measured distribution of the last evaluation (readout error
    /// included), in PennyLane's order — wire 0 is the most significant bit —
    /// for sampling shots and for tests.
    pub fn probabilities(&self) -> Vec<f64> {
        let d = self.qubits;
        let mut out = vec![0.0; self.probs.len()];
        for (j, &p) in self.probs.iter().enumerate() {
            let pl = (0..d).fold(0, |acc, q| acc | (((j >> q) & 1) << (d - 1 - q)));
            out[pl] = p;
        }
        out
    }

    /// Estimates every ⟨O_k⟩ of the last evaluation from `shots` measurements
    /// drawn from its distribution (readout error included) into `out`: one
    /// multinomial draw of the counts, as sequential binomials over the basis
    /// states, then each observable's mean eigenvalue over the same shots.
    pub fn sample_expectations(&self, shots: u32, rng: &mut crate::rng::Rng, out: &mut [f64]) {
        use rand_distr::{Binomial, Distribution};
        assert_eq!(
            out.len(),
            self.observables.len(),
            "expectation buffer length"
        );
        assert!(shots >= 1, "at least one shot");
        out.fill(0.0);
        let dim = self.probs.len();
        let (mut left, mut mass) = (u64::from(shots), 1.0f64);
        for (j, &p) in self.probs.iter().enumerate() {
            if left == 0 {
                break;
            }
            let count = if j + 1 == dim || mass <= p {
                left
            } else {
                let q = (p / mass).clamp(0.0, 1.0);
                Binomial::new(left, q)
                    .expect("q is clamped to [0, 1]")
                    .sample(rng)
            };
            left -= count;
            mass -= p;
            if count > 0 {
                for (o, signs) in out.iter_mut().zip(self.signs.chunks_exact(dim)) {
                    *o += signs[j] * count as f64;
                }
            }
        }
        for o in out.iter_mut() {
            *o /= f64::from(shots);
        }
    }

    fn check_inputs(&self, angles: &[f64], theta: &[f64]) {
        assert_eq!(theta.len(), self.num_theta(), "theta length");
        assert_eq!(angles.len(), self.num_angles(), "angles length");
    }

    /// Simulates layers `from..L` starting from `snapshots[from]` (or |0…0⟩
    /// for `from == 0`), with `shift = (op, δ)` adding δ to one rotation;
    /// `record` refreshes the snapshots. Leaves ⟨O_k⟩ in `values`.
    fn run(
        &mut self,
        from: usize,
        angles: &[f64],
        theta: &[f64],
        shift: Option<(usize, f64)>,
        record: bool,
    ) {
        let d = self.qubits;
        let n = 1usize << (2 * d);
        if from == 0 {
            self.rho.fill(C64::ZERO);
            self.rho[0] = C64::ONE;
        } else {
            self.rho
                .copy_from_slice(&self.snapshots[from * n..(from + 1) * n]);
        }
        for l in from..self.layers {
            if record {
                self.snapshots[l * n..(l + 1) * n].copy_from_slice(&self.rho);
            }
            let (start, end) = (self.layer_start[l], self.layer_start[l + 1]);
            // A wire's rotations and their channels act on that wire alone
            // and commute with everything on other wires, so they compose
            // exactly into one superoperator and one pass over ρ per wire.
            for w in 0..d {
                let mut sup = Super::IDENTITY;
                for i in start..end {
                    let Op::Rot { wire, axis, param } = self.ops[i] else {
                        continue;
                    };
                    if wire != w {
                        continue;
                    }
                    let mut a = match param {
                        Param::Angle(j) => angles[j],
                        Param::Theta(j) => theta[j],
                    };
                    if let Some((_, delta)) = shift.filter(|s| s.0 == i) {
                        a += delta;
                    }
                    let (s, c) = (0.5 * a).sin_cos();
                    let u = match axis {
                        0 => Mat2::rx(c, s),
                        1 => Mat2::ry(c, s),
                        _ => Mat2::rz(c, s),
                    };
                    sup = Super::unitary(&u).mul(&sup).then_channel(&self.after_1q);
                }
                apply_super(&mut self.rho, d, w, &sup);
            }
            for i in start..end {
                if let Op::Cnot { control, target } = self.ops[i] {
                    apply_cnot(&mut self.rho, d, control, target);
                    apply_channel(&mut self.rho, d, control, &self.after_2q);
                    apply_channel(&mut self.rho, d, target, &self.after_2q);
                }
            }
        }
        self.measure();
    }

    /// Diagonal of ρ, then the readout bit flip on every wire, then ⟨O_k⟩.
    /// A flip on a wire outside an observable's support leaves it unchanged,
    /// so flipping all wires is the same as flipping the measured ones.
    fn measure(&mut self) {
        let dim = self.probs.len();
        for (j, p) in self.probs.iter_mut().enumerate() {
            *p = self.rho[j * (dim + 1)].re;
        }
        flip_bits(&mut self.probs, self.qubits, self.noise.readout);
        for (v, signs) in self.values.iter_mut().zip(self.signs.chunks_exact(dim)) {
            *v = signs.iter().zip(&self.probs).map(|(s, p)| s * p).sum();
        }
    }
}

/// The gates of the listing in the module docs, and where each layer starts.
fn gate_list(d: usize, layers: usize, reupload: bool) -> (Vec<Op>, Vec<usize>) {
    let mut ops = Vec::new();
    let mut starts = Vec::with_capacity(layers + 1);
    for l in 0..layers {
        starts.push(ops.len());
        if reupload || l == 0 {
            let k = if reupload { l } else { 0 };
            ops.extend((0..d).map(|wire| Op::Rot {
                wire,
                axis: 0,
                param: Param::Angle(k * d + wire),
            }));
        }
        for wire in 0..d {
            ops.extend((0..3).map(|axis| Op::Rot {
                wire,
                axis,
                param: Param::Theta((l * d + wire) * 3 + axis),
            }));
        }
        ops.extend((0..d.saturating_sub(1)).map(|i| Op::Cnot {
            control: i,
            target: i + 1,
        }));
    }
    starts.push(ops.len());
    (ops, starts)
}
