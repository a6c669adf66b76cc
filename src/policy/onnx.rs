//! Policies brought from elsewhere as ONNX files, inference only.
//!
//! A model exported by PyTorch, JAX, Keras, Stable-Baselines3… acts on our
//! plants through the same evaluation, rollouts and recordings as our own
//! policies. The model is read and run by `tract` (a kept Rust ONNX runtime);
//! nothing here parses ONNX by hand.
//!
//! **Contract.**
//! - Exactly one graph input: `float32 [batch, obs_dim]` (any name; the batch
//!   axis dynamic or 1), observations in the plant's order (`cpsbench plants NAME`).
//! - The first graph output: `[batch, num_actions]` (or `[num_actions]`), float.
//!   It holds **logits** (softmax gives π) unless the output's name contains
//!   `prob` (e.g. `probs`, `action_probabilities`), or the model's metadata sets
//!   `cpsbench.output = "probs"`; then it holds probabilities and π is the
//!   output renormalised (its log is taken as the logits). Metadata
//!   `cpsbench.output = "logits"` overrides a name containing `prob`.
//! - Actions are sampled from π, or the argmax with `greedy`, exactly as for
//!   the MLP and VQC.
//!
//! A model whose shapes do not fit the plant is refused when it is loaded, with
//! a message naming the file, the model's shape and the plant's.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context;
use tract_onnx::pb;
use tract_onnx::pb::tensor_shape_proto::dimension::Value as Dim;
use tract_onnx::prelude::*;

use super::Inference;
use crate::rng::Rng;

/// The largest model file read (a policy for a small plant is kilobytes; this
/// keeps `/dev/zero` or a mistaken data file from being read forever).
use crate::io::MAX_MODEL_BYTES;

/// ONNX's `TensorProto.DataType` code for float32.
const ONNX_FLOAT: i32 = 1;

/// What the model's output holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputMode {
    /// Unnormalised log-probabilities: π = softmax(output).
    Logits,
    /// Probabilities: π = output / Σ output.
    Probs,
    /// A continuous plant's command, one value per actuator (deterministic).
    Actions,
}

impl OutputMode {
    /// `logits` or `probs`, as in the metadata key `cpsbench.output`.
    pub fn as_str(self) -> &'static str {
        match self {
            OutputMode::Logits => "logits",
            OutputMode::Probs => "probs",
            OutputMode::Actions => "actions",
        }
    }
}

/// True when `path` names an ONNX model (by its `.onnx` extension, any case).
pub fn is_onnx_path(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("onnx"))
}

/// An ONNX model acting as a policy on a plant with `obs_dim` observations and
/// `num_actions` actions.
pub struct OnnxPolicy {
    path: PathBuf,
    plan: Arc<TypedRunnableModel>,
    obs_dim: usize,
    num_actions: usize,
    input_name: String,
    output_name: String,
    mode: OutputMode,
    producer: String,
    weights: usize,
    input: Vec<f32>,
}

impl std::fmt::Debug for OnnxPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxPolicy")
            .field("path", &self.path)
            .field("obs_dim", &self.obs_dim)
            .field("num_actions", &self.num_actions)
            .field("mode", &self.mode)
            .finish_non_exhaustive()
    }
}

/// `[batch, 4]`: a declared ONNX shape as a user would write it (`?` for an
/// unnamed dynamic axis).
fn shape_text(shape: Option<&pb::TensorShapeProto>) -> String {
    let Some(s) = shape else {
        return "(undeclared)".into();
    };
    let dims: Vec<String> = s
        .dim
        .iter()
        .map(|d| match &d.value {
            Some(Dim::DimValue(v)) => v.to_string(),
            Some(Dim::DimParam(p)) if !p.is_empty() => p.clone(),
            _ => "?".into(),
        })
        .collect();
    format!("[{}]", dims.join(", "))
}

/// The element type and shape a graph input or output declares.
fn tensor_type(v: &pb::ValueInfoProto) -> Option<&pb::type_proto::Tensor> {
    let pb::type_proto::Value::TensorType(t) = v.r#type.as_ref()?.value.as_ref()?;
    Some(t)
}

/// ONNX's name of a `TensorProto.DataType` code, for messages.
fn elem_type_name(code: i32) -> String {
    pb::tensor_proto::DataType::try_from(code)
        .map(|t| format!("{t:?}").to_lowercase())
        .unwrap_or_else(|_| format!("type {code}"))
}

impl OnnxPolicy {
    /// Loads `path` and checks it fits a plant with `obs_dim` observations and
    /// `num_actions` actions (`plant` names the plant in messages).
    pub fn load(
        path: &Path,
        plant: &str,
        obs_dim: usize,
        num_actions: usize,
    ) -> anyhow::Result<Self> {
        let bytes = read_model(path)?;
        Self::from_bytes(&bytes, path, plant, obs_dim, num_actions)
    }

    /// [`OnnxPolicy::load`] for plant `spec`: on a continuous plant the
    /// output is its command, one value per actuator (metadata
    /// `cpsbench.output = "actions"`, or no entry); on a discrete one, logits
    /// or probabilities.
    pub fn load_for(path: &Path, spec: &crate::plant::PlantSpec) -> anyhow::Result<Self> {
        let bytes = read_model(path)?;
        Self::from_bytes_for(&bytes, path, spec)
    }

    /// [`OnnxPolicy::load_for`] from the file's bytes; `path` names it in messages.
    pub fn from_bytes_for(
        bytes: &[u8],
        path: &Path,
        spec: &crate::plant::PlantSpec,
    ) -> anyhow::Result<Self> {
        let mut p = Self::from_bytes(
            bytes,
            path,
            spec.name(),
            spec.obs_dim(),
            spec.action_width(),
        )?;
        match (spec.is_continuous(), p.mode) {
            (true, OutputMode::Probs) => anyhow::bail!(
                "ONNX model {}: its output is marked as probabilities, but plant `{}` takes continuous commands ({}); mark it `cpsbench.output = \"actions\"`",
                path.display(),
                spec.name(),
                spec.action_space_label()
            ),
            (true, _) => p.mode = OutputMode::Actions,
            (false, OutputMode::Actions) => anyhow::bail!(
                "ONNX model {}: its output is marked as continuous actions, but plant `{}` has discrete actions ({})",
                path.display(),
                spec.name(),
                spec.action_space_label()
            ),
            (false, _) => {}
        }
        Ok(p)
    }

    /// [`OnnxPolicy::load`] from the file's bytes; `path` names it in messages.
    pub fn from_bytes(
        bytes: &[u8],
        path: &Path,
        plant: &str,
        obs_dim: usize,
        num_actions: usize,
    ) -> anyhow::Result<Self> {
        let file = path.display();
        let onnx = tract_onnx::onnx();
        let proto = onnx.proto_model_for_read(&mut &bytes[..]).map_err(|e| {
            anyhow::anyhow!("{file} is not an ONNX model (truncated or another format): {e}")
        })?;
        let graph = proto.graph.as_ref().ok_or_else(|| {
            anyhow::anyhow!(
                "{file} is not an ONNX model (truncated or another format): it holds no graph"
            )
        })?;
        let initialisers: Vec<&str> = graph.initializer.iter().map(|t| t.name.as_str()).collect();
        let inputs: Vec<&pb::ValueInfoProto> = graph
            .input
            .iter()
            .filter(|i| !initialisers.contains(&i.name.as_str()))
            .collect();
        let [input] = inputs[..] else {
            let names: Vec<&str> = inputs.iter().map(|i| i.name.as_str()).collect();
            anyhow::bail!(
                "{file}: the model has {} inputs ({}); a policy takes exactly one, float32 [batch, {obs_dim}]",
                inputs.len(),
                names.join(", ")
            );
        };
        let output = graph.output.first().ok_or_else(|| {
            anyhow::anyhow!(
                "{file}: the model has no output; a policy gives [batch, {num_actions}]"
            )
        })?;
        let want_in = format!("float32 [batch, {obs_dim}]");
        let want_out = format!("[batch, {num_actions}]");
        let plant_has =
            format!("plant `{plant}` has {obs_dim} observations and {num_actions} actions");
        if let Some(t) = tensor_type(input) {
            if t.elem_type != ONNX_FLOAT {
                anyhow::bail!(
                    "{file}: input `{}` is {} {}, but cpsbench feeds {want_in} ({plant_has})",
                    input.name,
                    elem_type_name(t.elem_type),
                    shape_text(t.shape.as_ref())
                );
            }
            if let Some(s) = &t.shape {
                let fits = s.dim.len() == 2
                    && match &s.dim[0].value {
                        Some(Dim::DimValue(b)) => *b == 1,
                        _ => true,
                    }
                    && !matches!(&s.dim[1].value, Some(Dim::DimValue(d)) if *d != obs_dim as i64);
                if !fits {
                    anyhow::bail!(
                        "{file}: input `{}` has shape {}, but {plant_has}: expected {want_in} (batch dynamic or 1)",
                        input.name,
                        shape_text(Some(s))
                    );
                }
            }
        }
        let declared_out = tensor_type(output).map(|t| shape_text(t.shape.as_ref()));
        let mode = output_mode(&proto, &output.name).with_context(|| file.to_string())?;
        let model = onnx
            .model_for_proto_model(&proto)
            .and_then(|m| m.with_input_fact(0, f32::fact([1, obs_dim]).into()))
            .and_then(|m| m.into_optimized())
            .map_err(|e| anyhow::anyhow!("{file}: tract cannot prepare the model: {e:#}"))?;
        let fact = model
            .output_fact(0)
            .map_err(|e| anyhow::anyhow!("{file}: {e:#}"))?;
        let got: Option<Vec<usize>> = fact.shape.as_concrete().map(|s| s.to_vec());
        let fits = matches!(got.as_deref(), Some([1, k]) | Some([k]) if *k == num_actions);
        if !fits || !fact.datum_type.is_float() {
            let one = got.map_or_else(|| format!("{:?}", fact.shape), |g| format!("{g:?}"));
            let shown = declared_out.unwrap_or_else(|| one.clone());
            anyhow::bail!(
                "{file}: output `{}` has shape {shown} ({one} {:?} for one observation), but {plant_has}: expected {want_out} floats",
                output.name,
                fact.datum_type
            );
        }
        let plan = model
            .into_runnable()
            .map_err(|e| anyhow::anyhow!("{file}: tract cannot run the model: {e:#}"))?;
        let mut p = OnnxPolicy {
            path: path.to_path_buf(),
            plan,
            obs_dim,
            num_actions,
            input_name: input.name.clone(),
            output_name: output.name.clone(),
            mode,
            producer: [
                proto.producer_name.as_str(),
                proto.producer_version.as_str(),
            ]
            .join(" ")
            .trim()
            .to_string(),
            weights: graph
                .initializer
                .iter()
                .map(|t| {
                    t.dims
                        .iter()
                        .map(|d| (*d).max(0) as usize)
                        .product::<usize>()
                })
                .sum(),
            input: vec![0.0; obs_dim],
        };
        // One forward pass now, so a model that cannot run fails here, naming
        // its file, and never mid-episode.
        let mut out = vec![0.0; num_actions];
        p.run(&vec![0.0; obs_dim], &mut out)
            .with_context(|| format!("{file}: a test inference on a zero observation failed"))?;
        Ok(p)
    }

    /// The model file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of stored weights (elements of the model's initialisers): the
    /// parameter count the report shows beside our own policies'.
    pub fn num_weights(&self) -> usize {
        self.weights
    }

    /// Whether the output is read as logits or probabilities.
    pub fn output_mode(&self) -> OutputMode {
        self.mode
    }

    /// One forward pass: the raw output for `obs`, converted to logits.
    fn run(&mut self, obs: &[f64], logits: &mut [f64]) -> anyhow::Result<()> {
        for (i, o) in self.input.iter_mut().zip(obs) {
            *i = *o as f32;
        }
        let x = Tensor::from_shape(&[1, self.obs_dim], &self.input)?;
        let out = self.plan.run(tvec!(x.into()))?;
        let y = out[0].cast_to::<f64>()?;
        let y = y.to_plain_array_view::<f64>()?;
        let y = y
            .as_slice()
            .ok_or_else(|| anyhow::anyhow!("the output is not contiguous"))?;
        anyhow::ensure!(
            y.len() == self.num_actions,
            "the output has {} values, expected {}",
            y.len(),
            self.num_actions
        );
        match self.mode {
            OutputMode::Logits | OutputMode::Actions => logits.copy_from_slice(y),
            // A probability of 0 stays (almost) impossible instead of giving −∞;
            // a negative or NaN one stays NaN and is refused by the actor.
            OutputMode::Probs => {
                for (l, p) in logits.iter_mut().zip(y) {
                    *l = if *p == 0.0 {
                        f64::MIN_POSITIVE.ln()
                    } else {
                        p.ln()
                    };
                }
            }
        }
        Ok(())
    }
}

/// The bytes of a model file: a regular file of at most [`MAX_MODEL_BYTES`].
pub fn read_model(path: &Path) -> anyhow::Result<Vec<u8>> {
    crate::io::read_capped(path, "ONNX model", MAX_MODEL_BYTES)
}

/// Logits or probabilities: the `cpsbench.output` metadata entry if present,
/// else `probs` when the output's name contains `prob`.
fn output_mode(proto: &pb::ModelProto, output_name: &str) -> anyhow::Result<OutputMode> {
    match proto
        .metadata_props
        .iter()
        .find(|e| e.key == "cpsbench.output")
    {
        Some(e) => match e.value.as_str() {
            "logits" => Ok(OutputMode::Logits),
            "probs" => Ok(OutputMode::Probs),
            "actions" => Ok(OutputMode::Actions),
            v => anyhow::bail!(
                "metadata `cpsbench.output` is `{v}`; expected `logits`, `probs` or `actions`"
            ),
        },
        None if output_name.to_lowercase().contains("prob") => Ok(OutputMode::Probs),
        None => Ok(OutputMode::Logits),
    }
}

impl Inference for OnnxPolicy {
    fn kind(&self) -> &'static str {
        "onnx"
    }
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    fn num_actions(&self) -> usize {
        self.num_actions
    }
    fn continuous(&self) -> bool {
        self.mode == OutputMode::Actions
    }
    fn metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("file".into(), self.path.display().to_string()),
            ("input".into(), self.input_name.clone()),
            ("output".into(), self.output_name.clone()),
            ("output_mode".into(), self.mode.as_str().into()),
            ("producer".into(), self.producer.clone()),
        ])
    }
    fn logits(&mut self, obs: &[f64], _noise: Option<&mut Rng>, logits: &mut [f64]) {
        // The model ran once at load time with this input shape, so this only
        // fails if the runtime does; NaN logits make the actor refuse to act.
        if self.run(obs, logits).is_err() {
            logits.fill(f64::NAN);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_metadata(entries: &[(&str, &str)]) -> pb::ModelProto {
        pb::ModelProto {
            metadata_props: entries
                .iter()
                .map(|(k, v)| pb::StringStringEntryProto {
                    key: k.to_string(),
                    value: v.to_string(),
                })
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn output_mode_follows_metadata_then_the_name() {
        let none = with_metadata(&[]);
        assert_eq!(output_mode(&none, "logits").unwrap(), OutputMode::Logits);
        assert_eq!(
            output_mode(&none, "action_Probs").unwrap(),
            OutputMode::Probs
        );
        let logits = with_metadata(&[("cpsbench.output", "logits")]);
        assert_eq!(output_mode(&logits, "probs").unwrap(), OutputMode::Logits);
        let probs = with_metadata(&[("cpsbench.output", "probs")]);
        assert_eq!(output_mode(&probs, "out").unwrap(), OutputMode::Probs);
        let bad = with_metadata(&[("cpsbench.output", "softmax")]);
        let e = output_mode(&bad, "out").unwrap_err().to_string();
        assert!(
            e.contains("`softmax`") && e.contains("cpsbench.output"),
            "{e}"
        );
    }

    #[test]
    fn only_the_onnx_extension_names_a_model() {
        assert!(is_onnx_path(Path::new("a/model.onnx")));
        assert!(is_onnx_path(Path::new("MODEL.ONNX")));
        assert!(!is_onnx_path(Path::new("policy_classical.safetensors")));
        assert!(!is_onnx_path(Path::new("onnx")));
    }
}
