//! A small statevector simulator for the VQC policy, with exact gradients.
//!
//! It simulates exactly one circuit family — the paper's layered ansatz (§III-B,
//! eq. 8) — so it can be specialised until a forward pass plus a full gradient of
//! the paper's 4-qubit, 3-layer circuit costs about a microsecond, and a policy
//! evaluation per environment step is no longer the bottleneck.
//!
//! # The circuit
//!
//! d qubits (wires `0..d`), L ≥ 1 layers, `n_enc = if reupload { L } else { 1 }`
//! encoding blocks. Two flat inputs:
//!
//! * `angles[k*d + i]` — encoding angle of wire i in block k (shape `[n_enc, d]`);
//! * `theta[(l*d + i)*3 + g]` — rotation g ∈ {0: RX, 1: RY, 2: RZ} of wire i in
//!   layer l (shape `[L, d, 3]`, row-major).
//!
//! Every rotation is R_P(θ) = exp(−iθP/2). In time order, starting from |0…0⟩:
//!
//! ```text
//! for l in 0..L:
//!     if reupload or l == 0:                      # k = l if reupload else 0
//!         for i in 0..d: RX(angles[k*d + i]) on wire i
//!     for i in 0..d: RX(theta[l,i,0]), then RY(theta[l,i,1]), then RZ(theta[l,i,2]) on wire i
//!     for i in 0..d-1: CNOT(control = i, target = i+1)   # linear ladder, none for d = 1
//! measure ⟨Z_i⟩ or ⟨Z_0 ⊗ Z_1 ⊗ … ⊗ Z_{d−1}⟩
//! ```
//!
//! The same circuit in PennyLane (this is what `tests/fixtures/pennylane/` is
//! generated from and `tests/pennylane_parity.rs` checks to 1e-10):
//!
//! ```python
//! @qml.qnode(qml.device("default.qubit", wires=d))
//! def circuit(theta, angles):          # theta: [L][d][3], angles: [n_enc][d]
//!     for l in range(L):
//!         if reupload or l == 0:
//!             qml.AngleEmbedding(angles[l if reupload else 0], wires=range(d), rotation="X")
//!         for i in range(d):
//!             qml.RX(theta[l][i][0], wires=i)
//!             qml.RY(theta[l][i][1], wires=i)
//!             qml.RZ(theta[l][i][2], wires=i)
//!         for i in range(d - 1):
//!             qml.CNOT(wires=[i, i + 1])
//!     return qml.expval(qml.Z(0))   # or qml.Z(0) @ qml.Z(1) @ ... for ZAll
//! ```
//!
//! Expectation values do not depend on a bit order; internally wire i is bit i of
//! the amplitude index. [`Circuit::final_state`] converts to PennyLane's order
//! (wire 0 most significant) when amplitudes are compared.
//!
//! # Gradients
//!
//! [`Circuit::gradient`] returns one vector–Jacobian product: the gradient of
//! ⟨H⟩ for H = Σ_k w_k O_k, with respect to every `theta` and every `angles`
//! entry — what a policy needs for Σ_k (∂loss/∂z_k)·∂z_k/∂θ. Two exact methods
//! ([`GradMethod`]) give the same numbers to rounding: adjoint differentiation
//! (Jones & Gacon 2020; one forward and one backward sweep) and the paper's
//! parameter-shift rule (eq. 15; two shifted circuits per parameter).
//!
//! # Hardware noise
//!
//! [`DensityCircuit`] simulates the same circuit as a density matrix, with the
//! gate and readout errors of a [`GateNoise`] after every gate (2–10 qubits);
//! `tests/pennylane_mixed_parity.rs` checks it against PennyLane's
//! `default.mixed`. With every rate 0 it reproduces [`Circuit`] to rounding.
//! Noise models are data: [`parse_gate_noise`] reads the inline-table form,
//! [`resolve_device`] a device model (`assets/devices/*.toml`), whose
//! published calibration [`GateNoise::from_calibration`] turns into rates.

mod calibration;
mod circuit;
mod complex;
mod density;
mod density_ops;
#[cfg(test)]
mod density_tests;
mod device;
#[cfg(test)]
mod device_tests;
mod kernels;
mod noise;
#[cfg(test)]
mod tests;

pub use calibration::{Calibration, CalibrationError};
pub use circuit::Circuit;
pub use density::{DENSITY_MAX_QUBITS, DensityCircuit, DensityError};
pub use device::{
    Device, builtin_device_names, builtin_devices, parse_device, parse_gate_noise, resolve_device,
};
pub use noise::{GateNoise, NoiseError, NoiseRule};

use super::names::named_variants;

/// Largest supported register. The simulator keeps L statevectors of 2^d
/// amplitudes; beyond this a step costs milliseconds and the policy stops
/// being a fair benchmark subject anyway.
pub const MAX_QUBITS: usize = 16;

/// How [`Circuit::gradient`] differentiates. Both are exact; they differ in
/// cost and in what they model on hardware.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum GradMethod {
    /// Adjoint differentiation: cost of ~3 forward passes for all parameters.
    /// Only possible on a simulator, which is why it is the fast default.
    #[default]
    Adjoint,
    /// Parameter-shift rule (paper eq. 15): 2 circuit evaluations per
    /// parameter, as on real hardware; kept to reproduce the paper's cost.
    ParameterShift,
}

named_variants!(GradMethod, "gradient method", {
    Adjoint => "adjoint",
    ParameterShift => "parameter-shift",
});

/// A measured observable. Only products of Pauli Z are supported: they are
/// diagonal, so a readout is a weighted sum of probabilities and H·ψ is a
/// pointwise product.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Observable {
    /// Pauli Z on one wire.
    Z(usize),
    /// Z_0 ⊗ Z_1 ⊗ … ⊗ Z_{d−1}: the parity of all wires.
    ZAll,
}

/// Why a [`Circuit`] could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CircuitError {
    /// The register must have at least one qubit.
    #[error("a circuit needs at least one qubit")]
    NoQubits,
    /// The register is larger than [`MAX_QUBITS`].
    #[error("{qubits} qubits requested, the simulator supports at most {max}")]
    TooManyQubits {
        /// Requested size.
        qubits: usize,
        /// [`MAX_QUBITS`].
        max: usize,
    },
    /// The ansatz must have at least one layer.
    #[error("a circuit needs at least one layer")]
    NoLayers,
    /// An observable names a wire outside the register.
    #[error("observable Z({qubit}) is outside a {qubits}-qubit register")]
    ObservableOutOfRange {
        /// The wire named.
        qubit: usize,
        /// Register size.
        qubits: usize,
    },
}
