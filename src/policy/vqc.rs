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

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use anyhow::{Context, bail, ensure};
use rand_distr::{Binomial, Distribution};

use super::quantum::{Circuit, GradMethod, MAX_QUBITS, Observable};
use super::{Policy, TensorInfo};
use crate::rng::{self, Rng};

/// Which measurement the logits are built from. The paper's `z0` is kept as
/// the default to reproduce it; the others are the ablations that let the
/// readout see more than qubit 0.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Readout {
    /// ⟨Z_0⟩, logits `[−z, z]` (the paper's). Qubit 0 is only ever a CNOT
    /// control, so this sees little beyond the first observation dimension.
    Z0,
    /// The parity ⟨Z_0 ⊗ … ⊗ Z_{d−1}⟩, logits `[−z, z]`.
    ZAll,
    /// One ⟨Z_{a mod d}⟩ per action, times a trainable weight: any number of actions.
    PerAction,
}

impl Readout {
    /// The serde/CLI name.
    pub fn as_str(&self) -> &'static str {
        match self {
            Readout::Z0 => "z0",
            Readout::ZAll => "z-all",
            Readout::PerAction => "per-action",
        }
    }
}

impl fmt::Display for Readout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Readout {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "z0" => Ok(Readout::Z0),
            "z-all" => Ok(Readout::ZAll),
            "per-action" => Ok(Readout::PerAction),
            _ => Err(format!(
                "unknown readout {s:?} (expected \"z0\", \"z-all\" or \"per-action\")"
            )),
        }
    }
}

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
        }
    }
}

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

    /// Rebuild from the output of [`Policy::metadata`] and a flat parameter vector.
    pub fn from_metadata(
        meta: &BTreeMap<String, String>,
        params: Vec<f64>,
    ) -> anyhow::Result<Self> {
        let get = |k: &str| {
            meta.get(k)
                .with_context(|| format!("VQC metadata has no {k:?} entry"))
        };
        let cfg: VqcConfig =
            serde_json::from_str(get("vqc_config")?).context("parsing vqc_config")?;
        let obs_dim: usize = get("obs_dim")?.parse().context("parsing obs_dim")?;
        let num_actions: usize = get("num_actions")?.parse().context("parsing num_actions")?;
        let s_max: Vec<f64> = serde_json::from_str(get("s_max")?).context("parsing s_max")?;
        Self::from_params(obs_dim, num_actions, &s_max, &cfg, params)
    }

    /// The observables read out, one per entry of [`Policy::last_readout`].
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
        Ok(Vqc {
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
        })
    }

    /// Eq. 16, then the optional trainable scale: fills `s_tilde` and `angles`.
    fn encode(&mut self, obs: &[f64]) {
        assert_eq!(obs.len(), self.obs_dim, "observation length");
        let k = self.cfg.kappa * std::f64::consts::PI;
        for ((t, &s), &m) in self.s_tilde.iter_mut().zip(obs).zip(&self.s_max) {
            *t = s.clamp(-m, m) * (k / m);
        }
        let d = self.obs_dim;
        if self.cfg.input_scaling {
            let scales = &self.params[self.scale_offset..self.weight_offset];
            for (a, (&sc, &t)) in self
                .angles
                .iter_mut()
                .zip(scales.iter().zip(self.s_tilde.iter().cycle()))
            {
                *a = sc * t;
            }
        } else {
            for blk in self.angles.chunks_exact_mut(d) {
                blk.copy_from_slice(&self.s_tilde);
            }
        }
    }

    /// Replaces each exact ⟨O⟩ in `readout` by a finite-shot estimate and/or adds σ_z noise.
    fn add_readout_noise(&mut self, rng: &mut Rng) {
        for z in &mut self.readout {
            if let Some(n) = self.cfg.shots {
                let p = (0.5 * (1.0 + *z)).clamp(0.0, 1.0);
                let ones = Binomial::new(u64::from(n), p)
                    .expect("p is clamped to [0, 1]")
                    .sample(rng);
                *z = 2.0 * ones as f64 / f64::from(n) - 1.0;
            }
            if self.cfg.shot_noise > 0.0 {
                *z += self.cfg.shot_noise * rng::normal(rng);
            }
        }
    }
}

impl Policy for Vqc {
    fn kind(&self) -> &'static str {
        "quantum"
    }

    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn num_actions(&self) -> usize {
        self.num_actions
    }

    fn params(&self) -> &[f64] {
        &self.params
    }

    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    fn layout(&self) -> Vec<TensorInfo> {
        let (d, l) = (self.obs_dim, self.cfg.layers);
        let mut v = vec![TensorInfo {
            name: "theta".into(),
            shape: vec![l, d, 3],
            offset: 0,
        }];
        if self.cfg.input_scaling {
            v.push(TensorInfo {
                name: "input_scale".into(),
                shape: vec![self.circuit.encoding_blocks(), d],
                offset: self.scale_offset,
            });
        }
        if self.cfg.readout == Readout::PerAction {
            v.push(TensorInfo {
                name: "output_weight".into(),
                shape: vec![self.num_actions],
                offset: self.weight_offset,
            });
        }
        v
    }

    fn metadata(&self) -> BTreeMap<String, String> {
        let c = &self.cfg;
        let mut m = BTreeMap::new();
        m.insert("vqc_config".into(), json(c));
        m.insert("obs_dim".into(), self.obs_dim.to_string());
        m.insert("num_actions".into(), self.num_actions.to_string());
        m.insert("s_max".into(), json(&self.s_max));
        m.insert("qubits".into(), self.obs_dim.to_string());
        m.insert("layers".into(), c.layers.to_string());
        m.insert("readout".into(), c.readout.to_string());
        m.insert("reupload".into(), c.reupload.to_string());
        m.insert("input_scaling".into(), c.input_scaling.to_string());
        m.insert("kappa".into(), json(&c.kappa));
        m.insert("shot_noise".into(), json(&c.shot_noise));
        m.insert("shots".into(), json(&c.shots));
        m.insert("grad".into(), c.grad.to_string());
        m
    }

    fn logits(&mut self, obs: &[f64], noise: Option<&mut Rng>, logits: &mut [f64]) {
        assert_eq!(logits.len(), self.num_actions, "logits length");
        self.encode(obs);
        let theta = &self.params[..self.scale_offset];
        self.circuit
            .expectations(&self.angles, theta, &mut self.exact);
        self.readout.copy_from_slice(&self.exact);
        if let Some(rng) = noise {
            self.add_readout_noise(rng);
        }
        self.has_readout = true;
        match self.cfg.readout {
            Readout::Z0 | Readout::ZAll => {
                let z = self.readout[0];
                logits[0] = -z;
                logits[1] = z;
            }
            Readout::PerAction => {
                let w = &self.params[self.weight_offset..];
                for ((l, w), z) in logits.iter_mut().zip(w).zip(&self.readout) {
                    *l = w * z;
                }
            }
        }
    }

    fn backward(&mut self, obs: &[f64], dlogits: &[f64], grad: &mut [f64]) {
        assert_eq!(dlogits.len(), self.num_actions, "dlogits length");
        assert_eq!(grad.len(), self.params.len(), "gradient length");
        self.encode(obs);
        match self.cfg.readout {
            Readout::Z0 | Readout::ZAll => self.obs_weights[0] = dlogits[1] - dlogits[0],
            Readout::PerAction => {
                let w = &self.params[self.weight_offset..];
                for ((o, d), w) in self.obs_weights.iter_mut().zip(dlogits).zip(w) {
                    *o = d * w;
                }
            }
        }
        let theta = &self.params[..self.scale_offset];
        self.circuit.gradient(
            &self.angles,
            theta,
            &self.obs_weights,
            self.cfg.grad,
            &mut self.exact,
            &mut self.grad_theta,
            &mut self.grad_angles,
        );
        let (g_theta, rest) = grad.split_at_mut(self.scale_offset);
        let (g_scale, g_weight) = rest.split_at_mut(self.weight_offset - self.scale_offset);
        for (g, d) in g_theta.iter_mut().zip(&self.grad_theta) {
            *g += d;
        }
        if self.cfg.input_scaling {
            // angle[k, i] = input_scale[k, i] · s̃_i
            for (g, (d, t)) in g_scale
                .iter_mut()
                .zip(self.grad_angles.iter().zip(self.s_tilde.iter().cycle()))
            {
                *g += d * t;
            }
        }
        if self.cfg.readout == Readout::PerAction {
            for ((g, d), z) in g_weight.iter_mut().zip(dlogits).zip(&self.exact) {
                *g += d * z;
            }
        }
    }

    fn last_readout(&self) -> Option<&[f64]> {
        self.has_readout.then_some(&self.readout[..])
    }
}

/// Compact JSON of a plain-data value, for `.safetensors` metadata strings.
fn json<T: serde::Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).expect("plain data always serialises")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(cfg: VqcConfig) -> Vqc {
        Vqc::new(
            4,
            2,
            &[2.4, 3.0, 0.21, 3.0],
            &cfg,
            &mut rng::stream(0, "vqc-test"),
        )
        .unwrap()
    }

    #[test]
    fn paper_circuit_has_36_parameters() {
        let v = paper(VqcConfig::default());
        assert_eq!(v.num_params(), 36);
        assert_eq!(
            v.layout(),
            vec![TensorInfo {
                name: "theta".into(),
                shape: vec![3, 4, 3],
                offset: 0
            }]
        );
        assert!(
            v.params()
                .iter()
                .all(|t| (0.0..std::f64::consts::TAU).contains(t))
        );
        assert_eq!(v.kind(), "quantum");
    }

    #[test]
    fn layout_covers_params_exactly() {
        for (input_scaling, reupload, readout) in [
            (true, true, Readout::PerAction),
            (true, false, Readout::Z0),
            (false, true, Readout::PerAction),
        ] {
            let cfg = VqcConfig {
                input_scaling,
                reupload,
                readout: readout.clone(),
                ..Default::default()
            };
            let k = if readout == Readout::PerAction { 3 } else { 2 };
            let v = Vqc::new(4, k, &[1.0; 4], &cfg, &mut rng::stream(1, "x")).unwrap();
            let mut end = 0;
            for t in v.layout() {
                assert_eq!(t.offset, end);
                end += t.len();
                if t.name != "theta" {
                    assert!(
                        v.params()[t.offset..end].iter().all(|&x| x == 1.0),
                        "{} starts at 1",
                        t.name
                    );
                }
            }
            assert_eq!(end, v.num_params());
            let n_enc = if reupload { 3 } else { 1 };
            let want = 36
                + if input_scaling { 4 * n_enc } else { 0 }
                + if readout == Readout::PerAction { 3 } else { 0 };
            assert_eq!(end, want);
        }
    }

    #[test]
    fn logits_follow_eq_11_and_eq_16() {
        // One qubit, L = 1, θ = 0: z = ⟨Z⟩ = cos(s̃) with s̃ = clip(s)·κπ/s_max.
        let cfg = VqcConfig {
            layers: 1,
            kappa: 0.5,
            ..Default::default()
        };
        let mut v = Vqc::from_params(1, 2, &[2.0], &cfg, vec![0.0; 3]).unwrap();
        let mut l = [0.0; 2];
        for (s, angle) in [
            (1.0, 0.25 * std::f64::consts::PI),
            (5.0, 0.5 * std::f64::consts::PI),
            (-0.4, -0.1 * std::f64::consts::PI),
        ] {
            v.logits(&[s], None, &mut l);
            let z = angle.cos();
            assert!(
                (l[1] - z).abs() < 1e-14 && (l[0] + z).abs() < 1e-14,
                "s = {s}"
            );
            assert_eq!(v.last_readout().unwrap(), &[l[1]]);
            let p = crate::policy::probabilities(&mut v, &[s], None);
            assert!((p[1] - 1.0 / (1.0 + (-2.0 * z).exp())).abs() < 1e-14);
        }
    }

    #[test]
    fn two_logit_readouts_need_two_actions() {
        for readout in [Readout::Z0, Readout::ZAll] {
            let cfg = VqcConfig {
                readout,
                ..Default::default()
            };
            let err = Vqc::new(3, 3, &[1.0; 3], &cfg, &mut rng::stream(0, "x")).unwrap_err();
            assert!(err.to_string().contains("per-action"), "{err}");
        }
        let cfg = VqcConfig {
            readout: Readout::PerAction,
            ..Default::default()
        };
        let v = Vqc::new(3, 5, &[1.0; 3], &cfg, &mut rng::stream(0, "x")).unwrap();
        assert_eq!(
            v.observables(),
            &[
                Observable::Z(0),
                Observable::Z(1),
                Observable::Z(2),
                Observable::Z(0),
                Observable::Z(1)
            ]
        );
    }

    #[test]
    fn rejects_bad_configs() {
        let mut r = rng::stream(0, "x");
        let ok = VqcConfig::default();
        assert!(Vqc::new(2, 2, &[1.0], &ok, &mut r).is_err());
        assert!(Vqc::new(2, 2, &[1.0, 0.0], &ok, &mut r).is_err());
        assert!(Vqc::new(0, 2, &[], &ok, &mut r).is_err());
        assert!(
            Vqc::new(
                2,
                2,
                &[1.0; 2],
                &VqcConfig {
                    layers: 0,
                    ..ok.clone()
                },
                &mut r
            )
            .is_err()
        );
        assert!(
            Vqc::new(
                2,
                2,
                &[1.0; 2],
                &VqcConfig {
                    shots: Some(0),
                    ..ok.clone()
                },
                &mut r
            )
            .is_err()
        );
        assert!(
            Vqc::new(
                2,
                2,
                &[1.0; 2],
                &VqcConfig {
                    kappa: 0.0,
                    ..ok.clone()
                },
                &mut r
            )
            .is_err()
        );
        assert!(Vqc::from_params(2, 2, &[1.0; 2], &ok, vec![0.0; 17]).is_err());
    }

    #[test]
    fn serde_names_and_defaults() {
        assert_eq!(serde_json::to_string(&Readout::Z0).unwrap(), "\"z0\"");
        assert_eq!(serde_json::to_string(&Readout::ZAll).unwrap(), "\"z-all\"");
        assert_eq!(
            serde_json::to_string(&Readout::PerAction).unwrap(),
            "\"per-action\""
        );
        for r in [Readout::Z0, Readout::ZAll, Readout::PerAction] {
            assert_eq!(r.as_str().parse::<Readout>().unwrap(), r);
        }
        let cfg: VqcConfig =
            serde_json::from_str(r#"{"readout": "z-all", "grad": "parameter-shift"}"#).unwrap();
        assert_eq!(
            cfg,
            VqcConfig {
                readout: Readout::ZAll,
                grad: GradMethod::ParameterShift,
                ..Default::default()
            }
        );
    }

    #[test]
    fn metadata_round_trips() {
        let cfg = VqcConfig {
            readout: Readout::PerAction,
            reupload: true,
            input_scaling: true,
            kappa: 0.7,
            shot_noise: 0.05,
            shots: Some(100),
            grad: GradMethod::ParameterShift,
            layers: 2,
        };
        let mut v = Vqc::new(3, 3, &[1.0, 2.0, 0.5], &cfg, &mut rng::stream(4, "m")).unwrap();
        let meta = v.metadata();
        assert_eq!(meta["readout"], "per-action");
        assert_eq!(meta["s_max"], "[1.0,2.0,0.5]");
        assert_eq!(meta["shots"], "100");
        let mut w = Vqc::from_metadata(&meta, v.params().to_vec()).unwrap();
        assert_eq!(w.config(), &cfg);
        let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
        v.logits(&[0.3, -1.0, 0.2], None, &mut a);
        w.logits(&[0.3, -1.0, 0.2], None, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn noise_models() {
        let obs = [0.4, -0.2, 0.05, 0.9];
        let mut exact = paper(VqcConfig::default());
        let mut l = [0.0; 2];
        exact.logits(&obs, None, &mut l);
        let z = l[1];

        // Configured noise is only applied when a stream is given.
        let mut shots = paper(VqcConfig {
            shots: Some(50),
            ..Default::default()
        });
        shots.logits(&obs, None, &mut l);
        assert_eq!(l[1], z);
        let mut r = rng::stream(9, "shots");
        let mut mean = 0.0;
        let draws = 4000;
        for _ in 0..draws {
            shots.logits(&obs, Some(&mut r), &mut l);
            let zt = shots.last_readout().unwrap()[0];
            assert_eq!(l[1], zt);
            let ones = (zt + 1.0) * 25.0;
            assert!(
                (ones - ones.round()).abs() < 1e-9 && (0.0..=50.0).contains(&ones),
                "{zt}"
            );
            mean += zt / draws as f64;
        }
        // Unbiased: std of the mean is ≤ 1/sqrt(50·4000) ≈ 0.0022.
        assert!((mean - z).abs() < 0.01, "{mean} vs {z}");

        let mut gauss = paper(VqcConfig {
            shot_noise: 0.1,
            ..Default::default()
        });
        let (mut m1, mut m2) = (0.0, 0.0);
        for _ in 0..draws {
            gauss.logits(&obs, Some(&mut r), &mut l);
            let e = l[1] - z;
            m1 += e / draws as f64;
            m2 += e * e / draws as f64;
        }
        assert!(
            m1.abs() < 0.01 && (m2.sqrt() - 0.1).abs() < 0.01,
            "{m1} {m2}"
        );

        // Same seed, same draws; backward ignores noise and leaves the readout alone.
        let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
        gauss.logits(&obs, Some(&mut rng::stream(1, "n")), &mut a);
        let before = gauss.last_readout().unwrap().to_vec();
        gauss.logits(&obs, Some(&mut rng::stream(1, "n")), &mut b);
        assert_eq!(a, b);
        let mut g1 = vec![0.0; 36];
        let mut g2 = vec![0.0; 36];
        gauss.backward(&obs, &[0.3, -0.7], &mut g1);
        exact.backward(&obs, &[0.3, -0.7], &mut g2);
        assert_eq!(g1, g2);
        assert_eq!(gauss.last_readout().unwrap(), &before[..]);
    }
}
