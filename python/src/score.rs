//! The protocol's evaluation from Python: the very [`cpsbench::eval::evaluate`]
//! a matrix cell runs (same episode seeds, lock-step batches, greedy or
//! sampled action choice), with the policy an ONNX file, a policy file, a
//! classical controller, or a Python callable from observations to logits.

use std::collections::BTreeMap;
use std::sync::Arc;

use numpy::{PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use cpsbench::eval::{EvalSetup, evaluate};
use cpsbench::noise::NoiseConfig;
use cpsbench::plant::PlantSpec;
use cpsbench::policy::Inference;
use cpsbench::rng::Rng;

use crate::guard::guarded;

/// A Python callable as a policy: `f(obs)` with `obs` a float32 array
/// `[batch, obs_dim]` returns `[batch, num_actions]` logits (on a continuous
/// plant, `[batch, dims]` mean commands). Its first error stops the
/// evaluation (the rest of the episodes see zeros) and is raised after it.
struct PyPolicy {
    f: Py<PyAny>,
    obs_dim: usize,
    width: usize,
    continuous: bool,
    error: Option<PyErr>,
}

impl PyPolicy {
    fn call(&mut self, obs: &[f64], out: &mut [f64]) {
        if self.error.is_some() {
            out.fill(0.0);
            return;
        }
        let rows = obs.len() / self.obs_dim.max(1);
        let r = Python::attach(|py| -> PyResult<()> {
            let x: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
            let x = numpy::PyArray1::from_vec(py, x).reshape([rows, self.obs_dim])?;
            let y = self.f.call1(py, (x,))?;
            let y = y.bind(py);
            let y = py
                .import("numpy")?
                .call_method1("asarray", (y, "float64"))?
                .cast_into::<PyArray2<f64>>()
                .map_err(|_| {
                    PyValueError::new_err(format!(
                        "policy: expected an array of shape ({rows}, {}) from the callable",
                        self.width
                    ))
                })?;
            if y.shape() != [rows, self.width] {
                return Err(PyValueError::new_err(format!(
                    "policy: the callable returned shape {:?} for {rows} observations; expected ({rows}, {}) {}",
                    y.shape(),
                    self.width,
                    if self.continuous {
                        "mean commands"
                    } else {
                        "logits"
                    }
                )));
            }
            let y = y.readonly();
            let v = y.as_slice()?;
            if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "policy: the callable returned {bad}; logits and commands must be finite"
                )));
            }
            out.copy_from_slice(v);
            Ok(())
        });
        if let Err(e) = r {
            out.fill(0.0);
            self.error = Some(e);
        }
    }
}

impl Inference for PyPolicy {
    fn kind(&self) -> &'static str {
        "python"
    }
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    fn num_actions(&self) -> usize {
        self.width
    }
    fn metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::new()
    }
    fn logits(&mut self, obs: &[f64], _noise: Option<&mut Rng>, logits: &mut [f64]) {
        self.call(obs, logits);
    }
    fn continuous(&self) -> bool {
        self.continuous
    }
    fn logits_rows(&mut self, obs: &[f64], logits: &mut [f64]) -> bool {
        self.call(obs, logits);
        true
    }
}

/// The policy named by `policy`: a callable, an `.onnx` file, a policy
/// `.safetensors` file, or a classical controller's name.
fn open(
    policy: &Bound<'_, PyAny>,
    spec: &Arc<PlantSpec>,
    backend: cpsbench::plant::Backend,
) -> PyResult<Box<dyn Inference>> {
    let s: String = policy.str()?.extract()?;
    if cpsbench::control::CONTROLLERS.contains(&s.as_str()) {
        return cpsbench::control::build(&s, spec, backend).map_err(crate::value_error);
    }
    let path = std::path::Path::new(&s);
    if cpsbench::policy::onnx::is_onnx_path(path) {
        let p =
            cpsbench::policy::onnx::OnnxPolicy::load_for(path, spec).map_err(crate::value_error)?;
        return Ok(Box::new(p));
    }
    if s.ends_with(".safetensors") {
        let loaded = cpsbench::policy::store::load(path).map_err(crate::value_error)?;
        cpsbench::policy::check_fits(loaded.policy.as_ref(), spec, &format!("policy {s}"))
            .map_err(crate::value_error)?;
        return Ok(loaded.policy);
    }
    Err(PyValueError::new_err(format!(
        "policy: expected a callable, an .onnx or .safetensors file, or a controller ({}); got {s:?}",
        cpsbench::control::CONTROLLERS.join(", ")
    )))
}

/// `evaluate(policy, plant, backend, level, sigma, sigma_index, seed, episodes, greedy)`:
/// the protocol's episodes; returns a dict of per-episode results and summaries.
#[pyfunction]
#[pyo3(signature = (policy, plant, backend, level, sigma, sigma_index, seed, episodes, greedy))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate_protocol<'py>(
    py: Python<'py>,
    policy: &Bound<'py, PyAny>,
    plant: &str,
    backend: &str,
    level: Option<String>,
    sigma: f64,
    sigma_index: usize,
    seed: u64,
    episodes: usize,
    greedy: bool,
) -> PyResult<Bound<'py, PyDict>> {
    guarded("evaluate", || {
        let spec = crate::resolve(plant)?;
        let backend = crate::backend(backend)?;
        let setup = EvalSetup {
            spec: spec.clone(),
            backend,
            base_noise: NoiseConfig {
                level,
                ..Default::default()
            },
            sigma,
            sigma_index,
            seed,
            greedy,
            hardware: None,
            challenge: String::new(),
        };
        let summary = if policy.is_callable() {
            let mut p = PyPolicy {
                f: policy.clone().unbind(),
                obs_dim: spec.obs_dim(),
                width: spec.action_width(),
                continuous: spec.is_continuous(),
                error: None,
            };
            let s = evaluate(&mut p, &setup, episodes);
            // The callable's own error is the one to raise, not what followed it.
            if let Some(e) = p.error.take() {
                return Err(e);
            }
            s
        } else {
            let mut p = open(policy, &spec, backend)?;
            evaluate(p.as_mut(), &setup, episodes)
        };
        let summary = summary.map_err(crate::value_error);
        let s = summary?;
        let d = PyDict::new(py);
        d.set_item("returns", s.returns)?;
        d.set_item("lengths", s.lengths)?;
        d.set_item("violations", s.violations)?;
        d.set_item("mean_return", s.mean_return)?;
        d.set_item("std_return", s.std_return)?;
        d.set_item("success_rate", s.success_rate)?;
        d.set_item("mean_length", s.mean_length)?;
        d.set_item("violation_rate", s.violation_rate)?;
        d.set_item("diverged", s.diverged)?;
        Ok(d)
    })
}

/// The reference scores of `plant` at `level` (committed, or computed by the
/// protocol for a plant the file does not hold): `(random, classical,
/// classical_return, fixed)`.
#[pyfunction]
pub fn reference(plant: &str, level: &str) -> PyResult<(f64, Option<String>, Option<f64>, bool)> {
    guarded("reference", || {
        let a = cpsbench::report::normalized::protocol_anchors_at(
            plant,
            cpsbench::plant::Backend::Rapier,
            level,
        )
        .map_err(crate::value_error)?;
        let (name, ret) = a.classical.unzip();
        Ok((a.random, name, ret, a.fixed))
    })
}

/// The evaluation seed a matrix cell uses, from its training seed (`seed` in the cell's config.json).
#[pyfunction]
pub fn matrix_eval_seed(config_seed: u64) -> u64 {
    cpsbench::rng::mix(config_seed ^ cpsbench::rng::fnv1a(b"eval"))
}
