//! How a VQC is stored: the names and shapes of its parameter tensors (the
//! `.safetensors` layout documented in the module doc of [`super`]) and the
//! metadata strings it is rebuilt from.

use std::collections::BTreeMap;

use anyhow::Context;

use super::{Readout, Vqc, VqcConfig};
use crate::policy::TensorInfo;

impl Vqc {
    /// Rebuild from the output of [`Inference::metadata`](crate::policy::Inference::metadata)
    /// and a flat parameter vector.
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

    /// [`Policy::layout`](crate::policy::Policy::layout): `theta`, then the optional tensors.
    pub(super) fn tensor_layout(&self) -> Vec<TensorInfo> {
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

    /// [`Inference::metadata`](crate::policy::Inference::metadata): what
    /// [`Vqc::from_metadata`] reads (`vqc_config`, `obs_dim`, `num_actions`,
    /// `s_max`), plus each setting on its own for readers of the file.
    pub(super) fn metadata_entries(&self) -> BTreeMap<String, String> {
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
        m.insert("gate_noise".into(), c.gate_noise.to_string());
        m
    }
}

/// Compact JSON of a plain-data value, for `.safetensors` metadata strings.
fn json<T: serde::Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).expect("plain data always serialises")
}
