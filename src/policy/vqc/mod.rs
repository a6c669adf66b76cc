//! The variational-quantum-circuit policy of the paper (§III-B, eq. 8-11, 16).
//!
//! An observation s ∈ ℝ^d is clipped and scaled to angles (eq. 16)
//! `s̃_i = clip(s_i, −s_max_i, s_max_i) · κπ / s_max_i`, angle-embedded on d
//! qubits, passed through the layered ansatz of [`crate::policy::quantum`], and
//! read out as expectation values that become logits:
//!
//! | readout      | observables                         | logits                     |
//! |--------------|-------------------------------------|----------------------------|
//! | `z0`         | z = ⟨Z_0⟩                           | `[−z, z]` (2 actions)      |
//! | `z-all`      | z = ⟨Z_0 ⊗ … ⊗ Z_{d−1}⟩             | `[−z, z]` (2 actions)      |
//! | `per-action` | z_a = ⟨Z_{a mod d}⟩, a = 0..k       | `w_a · z_a` (any k)        |
//!
//! `[−z, z]` is eq. 11 read literally: π(a=1|s) = e^z/(e^z + e^{−z}) = σ(2z), so
//! action 1 has logit z and action 0 has logit −z.
//!
//! # Parameters
//!
//! One flat vector, in this order (names as in [`Policy::layout`] and the
//! exported `.safetensors`):
//!
//! 1. `theta` `[L, d, 3]` — RX, RY, RZ angle of qubit i in layer l at
//!    `(l*d + i)*3 + g`; initialised uniform in [0, 2π).
//! 2. `input_scale` `[n_enc, d]` — only with `input_scaling`: the encoding angle
//!    of qubit i in block k is `input_scale[k, i] · s̃_i`; initialised to 1.
//! 3. `output_weight` `[k]` — only with `per-action`; initialised to 1.
//!
//! The paper's circuit (d = 4, L = 3, `z0`) has exactly the 36 `theta` entries.
//!
//! # Gate order
//!
//! Per layer l = 0..L, on wires i = 0..d (the full listing, and the same
//! circuit in PennyLane, is in [`crate::policy::quantum`]):
//!
//! 1. if `reupload` or l = 0: RX(encoding angle of wire i, block k = l or 0)
//!    on every wire — the angle is s̃_i, times `input_scale[k, i]` with
//!    `input_scaling`;
//! 2. RX(`theta[l, i, 0]`), then RY(`theta[l, i, 1]`), then RZ(`theta[l, i, 2]`)
//!    on every wire i;
//! 3. CNOT(i → i+1) for i = 0, …, d−2 (a linear ladder; none for d = 1);
//!
//! then the observables of the readout are measured on the final state.
//!
//! # Code layout
//!
//! `config.rs` ([`Readout`], [`VqcConfig`]), `forward.rs` (encoding, circuit,
//! readout noise, logits), `gradient.rs` (the backward pass), `export.rs`
//! (tensor layout, `.safetensors` metadata); this file holds the type, its
//! validation and the [`Policy`] impl that ties them together.

mod config;
mod export;
mod forward;
mod gradient;
#[cfg(test)]
mod noise_tests;
#[cfg(test)]
mod tests;

pub use config::{Readout, VqcConfig};

use std::collections::BTreeMap;

use anyhow::{bail, ensure};

use super::quantum::{
    Circuit, DENSITY_MAX_QUBITS, DensityCircuit, GateNoise, MAX_QUBITS, Observable,
};
use super::{Inference, Policy, TensorInfo};
use crate::rng::{self, Rng};

/// The VQC policy: owns its parameters, its simulator and every scratch buffer,
/// so `logits` and `backward` do not allocate.
#[derive(Debug, Clone)]
pub struct Vqc {
    cfg: VqcConfig,
    obs_dim: usize,
    num_actions: usize,
    s_max: Vec<f64>,
    params: Vec<f64>,
    circuit: Circuit,
    /// The same circuit as a density matrix, present while
    /// `cfg.gate_noise` is not noiseless: it then replaces `circuit`.
    mixed: Option<DensityCircuit>,
    /// Start of `input_scale` / `output_weight` in `params` (== end of the previous tensor if absent).
    scale_offset: usize,
    weight_offset: usize,
    s_tilde: Vec<f64>,
    angles: Vec<f64>,
    exact: Vec<f64>,
    readout: Vec<f64>,
    has_readout: bool,
    obs_weights: Vec<f64>,
    grad_theta: Vec<f64>,
    grad_angles: Vec<f64>,
}

impl Vqc {
    /// `s_max[i]`: clipping bound of observation dim i (eq. 16); `num_actions` k.
    /// `theta` is drawn uniform in [0, 2π) from `rng`; scales and weights start at 1.
    pub fn new(
        obs_dim: usize,
        num_actions: usize,
        s_max: &[f64],
        cfg: &VqcConfig,
        rng: &mut Rng,
    ) -> anyhow::Result<Self> {
        let mut v = Self::build(obs_dim, num_actions, s_max, cfg)?;
        let n_theta = v.circuit.num_theta();
        for p in &mut v.params[..n_theta] {
            *p = rng::uniform(rng, 0.0, std::f64::consts::TAU);
        }
        Ok(v)
    }

    /// The configuration this policy was built with.
    pub fn config(&self) -> &VqcConfig {
        &self.cfg
    }

    /// Rebuild from a flat parameter vector (used when loading a .safetensors file).
    pub fn from_params(
        obs_dim: usize,
        num_actions: usize,
        s_max: &[f64],
        cfg: &VqcConfig,
        params: Vec<f64>,
    ) -> anyhow::Result<Self> {
        let mut v = Self::build(obs_dim, num_actions, s_max, cfg)?;
        ensure!(
            params.len() == v.params.len(),
            "VQC ({obs_dim} qubits, {} layers, readout {}, reupload {}, input scaling {}) has {} parameters, got {}",
            cfg.layers,
            cfg.readout,
            cfg.reupload,
            cfg.input_scaling,
            v.params.len(),
            params.len()
        );
        v.params = params;
        Ok(v)
    }

    /// The observables read out, one per entry of [`Inference::last_readout`].
    pub fn observables(&self) -> &[Observable] {
        self.circuit.observables()
    }

    fn build(
        obs_dim: usize,
        num_actions: usize,
        s_max: &[f64],
        cfg: &VqcConfig,
    ) -> anyhow::Result<Self> {
        ensure!(
            obs_dim >= 1,
            "a VQC needs at least one observation dimension (one qubit each)"
        );
        ensure!(
            obs_dim <= MAX_QUBITS,
            "a VQC uses one qubit per observation dimension; {obs_dim} exceeds the simulator's {MAX_QUBITS}"
        );
        ensure!(num_actions >= 1, "a policy needs at least one action");
        ensure!(
            cfg.layers >= 1,
            "a VQC needs at least one layer (layers = 0)"
        );
        ensure!(
            s_max.len() == obs_dim,
            "s_max has {} entries, the observation has {obs_dim}",
            s_max.len()
        );
        if let Some((i, s)) = s_max
            .iter()
            .enumerate()
            .find(|(_, s)| !(s.is_finite() && **s > 0.0))
        {
            bail!("s_max[{i}] = {s}: clipping bounds must be finite and positive");
        }
        ensure!(
            cfg.kappa.is_finite() && cfg.kappa > 0.0,
            "kappa must be finite and positive, got {}",
            cfg.kappa
        );
        ensure!(
            cfg.shot_noise.is_finite() && cfg.shot_noise >= 0.0,
            "shot_noise must be finite and non-negative, got {}",
            cfg.shot_noise
        );
        ensure!(
            cfg.shots != Some(0),
            "shots must be at least 1 (or none for exact readout)"
        );
        let observables: Vec<Observable> = match cfg.readout {
            Readout::Z0 | Readout::ZAll if num_actions != 2 => bail!(
                "readout {} gives the two logits [-z, z] and needs exactly 2 actions, this plant has {num_actions}; use readout per-action",
                cfg.readout
            ),
            Readout::Z0 => vec![Observable::Z(0)],
            Readout::ZAll => vec![Observable::ZAll],
            Readout::PerAction => (0..num_actions)
                .map(|a| Observable::Z(a % obs_dim))
                .collect(),
        };
        let circuit = Circuit::new(obs_dim, cfg.layers, cfg.reupload, &observables)?;
        let n_theta = circuit.num_theta();
        let n_scale = if cfg.input_scaling {
            circuit.num_angles()
        } else {
            0
        };
        let n_weight = if cfg.readout == Readout::PerAction {
            num_actions
        } else {
            0
        };
        let mut params = vec![0.0; n_theta + n_scale + n_weight];
        params[n_theta..].fill(1.0);
        let k = observables.len();
        let mut v = Vqc {
            cfg: cfg.clone(),
            obs_dim,
            num_actions,
            s_max: s_max.to_vec(),
            params,
            scale_offset: n_theta,
            weight_offset: n_theta + n_scale,
            s_tilde: vec![0.0; obs_dim],
            angles: vec![0.0; circuit.num_angles()],
            exact: vec![0.0; k],
            readout: vec![0.0; k],
            has_readout: false,
            obs_weights: vec![0.0; k],
            grad_theta: vec![0.0; n_theta],
            grad_angles: vec![0.0; circuit.num_angles()],
            circuit,
            mixed: None,
        };
        v.use_gate_noise(cfg.gate_noise)?;
        Ok(v)
    }

    /// Switches the simulator to `noise`: a [`DensityCircuit`] under it, or
    /// the statevector circuit when it is noiseless.
    fn use_gate_noise(&mut self, noise: GateNoise) -> anyhow::Result<()> {
        noise.validate()?;
        if noise.is_noiseless() {
            self.mixed = None;
        } else {
            ensure!(
                self.obs_dim <= DENSITY_MAX_QUBITS,
                "gate noise needs the density-matrix simulator, which holds at most {DENSITY_MAX_QUBITS} qubits; this VQC has {}",
                self.obs_dim
            );
            match &mut self.mixed {
                Some(m) => m.set_noise(noise)?,
                None => {
                    self.mixed = Some(DensityCircuit::new(
                        self.obs_dim,
                        self.cfg.layers,
                        self.cfg.reupload,
                        self.circuit.observables(),
                        noise,
                    )?)
                }
            }
        }
        self.cfg.gate_noise = noise;
        Ok(())
    }
}

impl Inference for Vqc {
    fn kind(&self) -> &'static str {
        "quantum"
    }

    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn num_actions(&self) -> usize {
        self.num_actions
    }

    fn metadata(&self) -> BTreeMap<String, String> {
        self.metadata_entries()
    }

    fn logits(&mut self, obs: &[f64], noise: Option<&mut Rng>, logits: &mut [f64]) {
        self.forward(obs, noise, logits);
    }

    fn last_readout(&self) -> Option<&[f64]> {
        self.has_readout.then_some(&self.readout[..])
    }

    fn set_gate_noise(&mut self, noise: GateNoise) -> anyhow::Result<()> {
        self.use_gate_noise(noise)
    }

    fn set_shots(&mut self, shots: Option<u32>) -> anyhow::Result<()> {
        ensure!(
            shots != Some(0),
            "shots must be at least 1 (or none for exact readout)"
        );
        self.cfg.shots = shots;
        Ok(())
    }
}

impl Policy for Vqc {
    fn params(&self) -> &[f64] {
        &self.params
    }

    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    fn layout(&self) -> Vec<TensorInfo> {
        self.tensor_layout()
    }

    fn backward(&mut self, obs: &[f64], dlogits: &[f64], grad: &mut [f64]) {
        self.vjp(obs, dlogits, grad);
    }

    /// The statevector circuit's states φ_0 … φ_{L−1} per step, so the
    /// update's adjoint resumes from them; none under gate noise (the
    /// density matrix recomputes) or past [`STATES_CACHE_MAX`] floats.
    fn cache_len(&self) -> usize {
        let n = self.circuit.states_len();
        if self.mixed.is_none() && n <= STATES_CACHE_MAX {
            n
        } else {
            0
        }
    }

    fn logits_cached(
        &mut self,
        obs: &[f64],
        noise: Option<&mut Rng>,
        logits: &mut [f64],
        cache: &mut [f64],
    ) {
        self.forward(obs, noise, logits);
        if !cache.is_empty() {
            self.circuit.save_states(cache);
        }
    }

    fn backward_cached(&mut self, obs: &[f64], cache: &[f64], dlogits: &[f64], grad: &mut [f64]) {
        let states = (!cache.is_empty()).then_some(cache);
        self.vjp_from(obs, states, dlogits, grad);
    }
}

/// Largest per-step states cache, in floats (32 KB: 7 qubits at 4 layers,
/// 9 qubits at 1): a 500-step episode then keeps at most 16 MB; wider
/// circuits recompute their forward pass in the update instead.
const STATES_CACHE_MAX: usize = 4096;
