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
//! Gradients use the parameter-shift rule. It stays exact under noise because
//! every channel is independent of the parameters: ⟨H⟩ is still a
//! trigonometric polynomial of degree one in each rotation angle. The shifted
//! circuits resume from ρ at the start of the shifted gate's layer, kept from
//! the forward pass.
//!
//! [`Circuit`]: super::Circuit

use std::f64::consts::FRAC_PI_2;

use super::complex::{C64, Mat2};
use super::noise::{Channel, GateNoise, NoiseError};
use super::{CircuitError, Observable};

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
enum Param {
    Angle(usize),
    Theta(usize),
}

/// One gate of the circuit, in time order.
#[derive(Debug, Clone, Copy)]
enum Op {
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
    /// `theta` and `angles` by the parameter-shift rule, plus every noisy
    /// ⟨O_k⟩ into `expvals`; outputs overwritten, as
    /// [`super::Circuit::gradient`].
    ///
    /// Unlike the noiseless circuit, the derivative by an encoding angle is no
    /// longer the one by the RX angle that follows it: a channel separates them.
    pub fn gradient(
        &mut self,
        angles: &[f64],
        theta: &[f64],
        weights: &[f64],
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
        let r = self.noise.readout;
        if r > 0.0 {
            for q in 0..self.qubits {
                let bit = 1usize << q;
                for j in (0..dim).filter(|j| j & bit == 0) {
                    let (p0, p1) = (self.probs[j], self.probs[j | bit]);
                    self.probs[j] = (1.0 - r) * p0 + r * p1;
                    self.probs[j | bit] = r * p0 + (1.0 - r) * p1;
                }
            }
        }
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

/// A one-qubit superoperator: the linear map on a 2×2 block of ρ, with the
/// block's entries ordered (ρ00, ρ01, ρ10, ρ11) — index 2·row + column.
#[derive(Debug, Clone, Copy)]
struct Super([[C64; 4]; 4]);

impl Super {
    const IDENTITY: Super = {
        let (o, z) = (C64::ONE, C64::ZERO);
        Super([[o, z, z, z], [z, o, z, z], [z, z, o, z], [z, z, z, o]])
    };

    /// B ↦ U B U†: entry ((i, j), (k, l)) is U_ik · conj(U_jl).
    fn unitary(u: &Mat2) -> Super {
        let mut s = Super::IDENTITY;
        for (r, row) in s.0.iter_mut().enumerate() {
            let (i, j) = (r >> 1, r & 1);
            for (c, e) in row.iter_mut().enumerate() {
                let (k, l) = (c >> 1, c & 1);
                *e = u.m[2 * i + k] * u.m[2 * j + l].conj();
            }
        }
        s
    }

    /// `self · o`: first `o`, then `self`.
    fn mul(&self, o: &Super) -> Super {
        let mut out = Super([[C64::ZERO; 4]; 4]);
        for (r, row) in out.0.iter_mut().enumerate() {
            for (c, e) in row.iter_mut().enumerate() {
                for k in 0..4 {
                    *e += self.0[r][k] * o.0[k][c];
                }
            }
        }
        out
    }

    /// `self`, then the channel `ch` (see [`Channel`]).
    fn then_channel(&self, ch: &Channel) -> Super {
        let [a, b, c, d] = self.0;
        let mix =
            |x: f64, y: f64| -> [C64; 4] { std::array::from_fn(|k| a[k].scale(x) + d[k].scale(y)) };
        let off = |row: [C64; 4]| row.map(|e| e.scale(ch.off));
        Super([mix(ch.aa, ch.ad), off(b), off(c), mix(ch.da, ch.dd)])
    }
}

/// Indices of ρ with bits q (column) and q + d (row) clear, in order: every
/// 2×2 block of wire q starts at one.
fn block_starts(len: usize, d: usize, q: usize) -> impl Iterator<Item = usize> {
    let insert = |t: usize, bit: usize| ((t >> bit) << (bit + 1)) | (t & ((1 << bit) - 1));
    (0..len / 4).map(move |t| insert(insert(t, q), q + d))
}

/// Applies a one-qubit superoperator on wire `q` to every 2×2 block of ρ.
fn apply_super(rho: &mut [C64], d: usize, q: usize, s: &Super) {
    let (cb, rb) = (1usize << q, 1usize << (q + d));
    for j in block_starts(rho.len(), d, q) {
        let idx = [j, j | cb, j | rb, j | cb | rb];
        let v = idx.map(|i| rho[i]);
        for (row, &i) in s.0.iter().zip(&idx) {
            rho[i] = row[0] * v[0] + row[1] * v[1] + row[2] * v[2] + row[3] * v[3];
        }
    }
}

/// Applies a fused one-qubit [`Channel`] on wire `q` to every 2×2 block of ρ.
fn apply_channel(rho: &mut [C64], d: usize, q: usize, ch: &Channel) {
    if *ch == Channel::IDENTITY {
        return;
    }
    let (cb, rb) = (1usize << q, 1usize << (q + d));
    for j in block_starts(rho.len(), d, q) {
        let (a, z) = (rho[j], rho[j | cb | rb]);
        rho[j] = a.scale(ch.aa) + z.scale(ch.ad);
        rho[j | cb | rb] = a.scale(ch.da) + z.scale(ch.dd);
        rho[j | cb] = rho[j | cb].scale(ch.off);
        rho[j | rb] = rho[j | rb].scale(ch.off);
    }
}

/// ρ ↦ CρC† for CNOT(control, target): the same basis permutation on rows
/// and columns, an involution, so it is a set of swaps.
fn apply_cnot(rho: &mut [C64], d: usize, control: usize, target: usize) {
    let flip = |j: usize| {
        let mut k = j;
        if j >> (control + d) & 1 == 1 {
            k ^= 1 << (target + d);
        }
        if j >> control & 1 == 1 {
            k ^= 1 << target;
        }
        k
    };
    for j in 0..rho.len() {
        let k = flip(j);
        if k > j {
            rho.swap(j, k);
        }
    }
}
