//! What shapes a VQC besides the plant: the readout and the rest of [`VqcConfig`].

use crate::policy::names::named_variants;
use crate::policy::quantum::{GateNoise, GradMethod};

/// Which measurement the logits are built from. The paper's `z0` is kept as
/// the default to reproduce it; the others are the ablations that let the
/// readout see more than qubit 0.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Readout {
    /// ⟨Z_0⟩, logits `[−z, z]` (the paper's). Qubit 0 is only ever a CNOT
    /// control, so this sees little beyond the first observation dimension.
    #[default]
    Z0,
    /// The parity ⟨Z_0 ⊗ … ⊗ Z_{d−1}⟩, logits `[−z, z]`.
    ZAll,
    /// One ⟨Z_{a mod d}⟩ per action, times a trainable weight: any number of actions.
    PerAction,
}

named_variants!(Readout, "readout", {
    Z0 => "z0",
    ZAll => "z-all",
    PerAction => "per-action",
});

/// Everything that shapes a VQC policy besides the plant's observation and
/// action spaces. Missing fields deserialise to their defaults (the paper's setup).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct VqcConfig {
    /// Circuit depth L (paper: 2-4, default 3).
    pub layers: usize,
    /// How logits are read out (default `z0`, the paper's).
    pub readout: Readout,
    /// Repeat the angle embedding before every layer (data re-uploading).
    pub reupload: bool,
    /// A trainable scale per qubit per encoding block, multiplying s̃.
    pub input_scaling: bool,
    /// κ of eq. 16: a clipped observation at ±s_max becomes an angle of ±κπ.
    pub kappa: f64,
    /// σ_z of eq. 10: Gaussian noise added to each noisy readout.
    pub shot_noise: f64,
    /// Estimate each ⟨O⟩ from this many shots (binomial) in noisy readouts.
    pub shots: Option<u32>,
    /// How `backward` differentiates the circuit.
    pub grad: GradMethod,
    /// Hardware noise of the circuit: gate, relaxation and readout errors,
    /// simulated as a density matrix; the noiseless default runs the exact
    /// statevector simulator.
    pub gate_noise: GateNoise,
}

impl Default for VqcConfig {
    fn default() -> Self {
        VqcConfig {
            layers: 3,
            readout: Readout::Z0,
            reupload: false,
            input_scaling: false,
            kappa: 1.0,
            shot_noise: 0.0,
            shots: None,
            grad: GradMethod::Adjoint,
            gate_noise: GateNoise::NONE,
        }
    }
}
