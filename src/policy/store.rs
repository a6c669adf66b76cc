//! Saving and loading policies as `.safetensors`.
//!
//! Tensors are stored as F64 (bit-exact round trip) under the names of
//! [`Policy::layout`]; the `__metadata__` header holds the policy's
//! configuration (`kind`, plant, the VQC circuit, …) so the file alone is
//! enough to rebuild the policy. PyTorch users can `load_state_dict` an MLP
//! file directly (PyTorch converts the dtype on copy).
//!
//! The header is written here rather than by `safetensors::serialize`, whose
//! metadata is a `HashMap` serialised in random order: our files must be
//! byte-identical across runs. Reading uses the `safetensors` crate.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;

use super::Policy;
use super::mlp::Mlp;
use super::vqc::{Vqc, VqcConfig};

/// Serialises `policy` with extra metadata entries.
pub fn to_bytes(policy: &dyn Policy, extra: &BTreeMap<String, String>) -> Vec<u8> {
    let mut header = serde_json::Map::new();
    let mut meta: BTreeMap<String, String> = policy.metadata();
    meta.insert("kind".into(), policy.kind().into());
    meta.insert("format".into(), "cpsbench-policy-1".into());
    meta.extend(extra.clone());
    header.insert(
        "__metadata__".into(),
        serde_json::to_value(&meta).expect("strings"),
    );
    let mut data = Vec::new();
    let mut layout = policy.layout();
    layout.sort_by(|a, b| a.name.cmp(&b.name));
    for t in &layout {
        let start = data.len();
        for v in &policy.params()[t.offset..t.offset + t.len()] {
            data.extend_from_slice(&v.to_le_bytes());
        }
        header.insert(
            t.name.clone(),
            serde_json::json!({"dtype": "F64", "shape": t.shape, "data_offsets": [start, data.len()]}),
        );
    }
    // serde_json's Map is a BTreeMap (no preserve_order feature): keys are sorted.
    let mut h = serde_json::to_string(&serde_json::Value::Object(header)).expect("json");
    while !h.len().is_multiple_of(8) {
        h.push(' ');
    }
    let mut out = Vec::with_capacity(8 + h.len() + data.len());
    out.extend_from_slice(&(h.len() as u64).to_le_bytes());
    out.extend_from_slice(h.as_bytes());
    out.extend_from_slice(&data);
    out
}

/// Writes `policy` to `path` atomically.
pub fn save(
    policy: &dyn Policy,
    path: &Path,
    extra: &BTreeMap<String, String>,
) -> anyhow::Result<()> {
    crate::io::write_atomic(path, &to_bytes(policy, extra))
}

/// A loaded policy and its metadata.
pub struct Loaded {
    /// The rebuilt policy.
    pub policy: Box<dyn Policy>,
    /// Every metadata entry of the file.
    pub metadata: BTreeMap<String, String>,
}

/// Loads a policy written by [`save`].
pub fn load(path: &Path) -> anyhow::Result<Loaded> {
    let bytes = crate::io::read_capped(path, "policy file", crate::io::MAX_POLICY_BYTES)?;
    from_bytes(&bytes).with_context(|| format!("{} is not a cpsbench policy file", path.display()))
}

/// Parses policy bytes.
pub fn from_bytes(bytes: &[u8]) -> anyhow::Result<Loaded> {
    let (_, md) =
        safetensors::SafeTensors::read_metadata(bytes).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let metadata: BTreeMap<String, String> = md
        .metadata()
        .clone()
        .unwrap_or_default()
        .into_iter()
        .collect();
    let get = |k: &str| {
        metadata
            .get(k)
            .cloned()
            .ok_or_else(|| anyhow::anyhow!("metadata lacks `{k}`"))
    };
    let num = |k: &str| -> anyhow::Result<usize> { Ok(get(k)?.parse()?) };
    let read = |layout: Vec<super::TensorInfo>, n: usize| -> anyhow::Result<Vec<f64>> {
        let mut params = vec![0.0; n];
        for t in layout {
            let view = st
                .tensor(&t.name)
                .map_err(|e| anyhow::anyhow!("tensor `{}`: {e:?}", t.name))?;
            if view.shape() != t.shape.as_slice() || view.dtype() != safetensors::Dtype::F64 {
                anyhow::bail!(
                    "tensor `{}` has shape {:?} / {:?}, expected {:?} F64",
                    t.name,
                    view.shape(),
                    view.dtype(),
                    t.shape
                );
            }
            for (i, c) in view.data().chunks_exact(8).enumerate() {
                params[t.offset + i] = f64::from_le_bytes(c.try_into().expect("8 bytes"));
            }
        }
        Ok(params)
    };
    let inner: Box<dyn Policy> = match get("kind")?.as_str() {
        "classical" => {
            let (d, h, k) = (num("obs_dim")?, num("hidden")?, num("num_actions")?);
            let shell = Mlp::from_params(d, h, k, vec![0.0; Mlp::param_count(d, h, k)])?;
            let params = read(shell.layout(), shell.num_params())?;
            Box::new(Mlp::from_params(d, h, k, params)?)
        }
        "quantum" => {
            let (d, k) = (num("obs_dim")?, num("num_actions")?);
            let cfg: VqcConfig = serde_json::from_str(&get("vqc_config")?)?;
            let s_max: Vec<f64> = serde_json::from_str(&get("s_max")?)?;
            let mut r = crate::rng::stream(0, "shell");
            let shell = Vqc::new(d, k, &s_max, &cfg, &mut r)?;
            let params = read(shell.layout(), shell.num_params())?;
            Box::new(Vqc::from_params(d, k, &s_max, &cfg, params)?)
        }
        other => anyhow::bail!("unknown policy kind `{other}`"),
    };
    // A continuous plant's policy: the network above under a Gaussian head.
    let policy: Box<dyn Policy> = match metadata.get("head").map(String::as_str) {
        None => inner,
        Some("gaussian") => {
            let vec = |k: &str| -> anyhow::Result<Vec<f64>> {
                serde_json::from_str(&get(k)?).map_err(|e| anyhow::anyhow!("metadata `{k}`: {e}"))
            };
            let k = inner.num_actions();
            let log_std = read(
                vec![super::TensorInfo {
                    name: "log_std".into(),
                    shape: vec![k],
                    offset: 0,
                }],
                k,
            )?;
            Box::new(super::gaussian::Gaussian::new(
                inner,
                vec("action_scale")?,
                vec("action_offset")?,
                log_std,
            )?)
        }
        Some(other) => anyhow::bail!("unknown policy head `{other}` (known: gaussian)"),
    };
    // A diverged or damaged file would act on NaN logits without a word.
    if let Some(i) = policy.params().iter().position(|x| !x.is_finite()) {
        let name = policy
            .layout()
            .into_iter()
            .find(|t| (t.offset..t.offset + t.len()).contains(&i))
            .map_or_else(|| "?".to_string(), |t| t.name);
        anyhow::bail!(
            "parameter {i} (tensor `{name}`) is {}: the policy's weights must be finite",
            policy.params()[i]
        );
    }
    Ok(Loaded { policy, metadata })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mlp_round_trips_bit_exactly_and_deterministically() {
        let m = Mlp::new(4, 8, 2, &mut crate::rng::stream(3, "t"));
        let extra = BTreeMap::from([
            ("plant".to_string(), "cartpole".to_string()),
            ("a".into(), "b".into()),
        ]);
        let a = to_bytes(&m, &extra);
        let b = to_bytes(&m, &extra);
        assert_eq!(a, b);
        let l = from_bytes(&a).unwrap();
        assert_eq!(l.policy.params(), m.params());
        assert_eq!(l.metadata["plant"], "cartpole");
        assert_eq!(l.policy.kind(), "classical");
    }

    #[test]
    fn non_finite_weights_are_refused() {
        let mut m = Mlp::new(4, 8, 2, &mut crate::rng::stream(3, "t"));
        m.params_mut()[5] = f64::NAN;
        let e = from_bytes(&to_bytes(&m, &BTreeMap::new())).err().unwrap();
        assert!(e.to_string().contains("must be finite"), "{e}");
    }
}
