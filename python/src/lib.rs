//! `cpsbench._native`: the Rust half of the Python package.
//!
//! Thin bindings over the library: [`cpsbench::plant::Env`] as `NativeEnv`,
//! [`cpsbench::vector::VecEnv`] as `NativeVecEnv`, and plant metadata. The
//! Gymnasium classes, option handling and seeding rules live in Python
//! (`cpsbench/env.py`, `cpsbench/vector.py`); everything that touches the
//! physics, the noise channels or a recording stays here, so a Python episode
//! is the same computation as a `cpsbench rollout` episode.

mod env;
mod guard;
mod memory;
mod render;
mod score;
mod vector;

use std::sync::Arc;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use cpsbench::noise::NoiseConfig;
use cpsbench::plant::{Backend, Env, PlantSpec, spec};

/// mimalloc for every Rust allocation of the extension, as in the CLI: rapier
/// allocates small buffers every substep, and the vector env steps on several threads.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Any library error as a Python `ValueError`, with its whole cause chain, in
/// the Python API's words (see [`guard::user_words`]).
pub(crate) fn value_error(e: impl Into<anyhow::Error>) -> PyErr {
    PyValueError::new_err(guard::user_words(&format!("{:#}", e.into())))
}

/// Largest number of sub-envs of a vector env. Each owns a physics world of
/// some kilobytes to a few hundred (a plant with contacts); past this a
/// request is a typo, and building it would exhaust memory and abort the
/// process rather than raise.
pub const MAX_NUM_ENVS: usize = 1 << 16;

/// Largest number of worker threads of a vector env (an OS thread each).
pub const MAX_THREADS: usize = 1024;

/// The largest magnitude a float32 holds: observations are delivered as
/// float32 arrays, and the rapier backend holds its state in float32.
pub const F32_MAX: f64 = f32::MAX as f64;

/// Parses a backend name as the CLI does (`rapier`, `reference`).
pub(crate) fn backend(name: &str) -> PyResult<Backend> {
    serde_json::from_value(serde_json::Value::String(name.to_string())).map_err(|_| {
        PyValueError::new_err(format!(
            "backend: `{name}` is not a backend; expected `rapier` or `reference`"
        ))
    })
}

/// Noise settings from the JSON object the Python side builds from keyword
/// options (`cpsbench/_options.py`, which has checked every value by name).
///
/// Read from a JSON value rather than text, so no error quotes a line and
/// column of JSON the user never wrote, and each fault, disturbance and
/// perturbation table on its own, so an error names it (`faults[1]: …`).
pub(crate) fn noise(json: &str) -> PyResult<NoiseConfig> {
    use serde::de::DeserializeOwned;
    use serde_json::Value;
    fn table<T: DeserializeOwned>(option: &str, items: Option<Value>) -> PyResult<Vec<T>> {
        let items = match items {
            None => return Ok(Vec::new()),
            Some(Value::Array(items)) => items,
            Some(v) => vec![v],
        };
        items
            .into_iter()
            .enumerate()
            .map(|(i, t)| {
                serde_json::from_value(t)
                    .map_err(|e| PyValueError::new_err(format!("{option}[{i}]: {e}")))
            })
            .collect()
    }
    let bad = |e: serde_json::Error| PyValueError::new_err(format!("noise options: {e}"));
    let mut v: Value = serde_json::from_str(json).map_err(bad)?;
    let Some(obj) = v.as_object_mut() else {
        return Err(PyValueError::new_err(
            "noise options: expected a JSON object",
        ));
    };
    let (faults, disturbances, perturbations) = (
        obj.remove("faults"),
        obj.remove("disturbances"),
        obj.remove("perturbations"),
    );
    let mut noise: NoiseConfig = serde_json::from_value(v).map_err(bad)?;
    noise.faults = table("faults", faults)?;
    noise.disturbances = table("disturbances", disturbances)?;
    noise.perturbations = table("perturbations", perturbations)?;
    Ok(noise)
}

/// Builds one env: plant name or path, backend, noise, optional horizon.
pub(crate) fn open_env(
    spec: &Arc<PlantSpec>,
    backend: Backend,
    noise: &NoiseConfig,
    horizon: Option<usize>,
) -> PyResult<Env> {
    if backend == Backend::Reference && spec.model().reference.is_none() {
        return Err(PyValueError::new_err(format!(
            "backend: plant `{}` has no reference model; use backend=\"rapier\"",
            spec.name()
        )));
    }
    let mut env = Env::new(spec.clone(), backend, noise).map_err(value_error)?;
    // Python sees observations as float32: one that float32 turns into ±∞
    // ends the episode as diverged, as a non-finite state does.
    env.set_observation_limit(F32_MAX);
    if let Some(h) = horizon {
        env.set_horizon(h)
            .map_err(|e| PyValueError::new_err(format!("horizon: {e}")))?;
    }
    Ok(env)
}

/// Resolves a plant name (built-in or in `$CPSBENCH_ENVS`) or a `.toml` path.
pub(crate) fn resolve(plant: &str) -> PyResult<Arc<PlantSpec>> {
    spec::resolve(plant).map(Arc::new).map_err(value_error)
}

/// Names of the plants built into the package.
#[pyfunction]
fn builtin_plants() -> PyResult<Vec<String>> {
    guard::guarded("builtin_plants", || {
        Ok(spec::builtin().iter().map(|(n, _)| n.to_string()).collect())
    })
}

/// Everything a Gymnasium wrapper needs to know about a plant, as a dict.
#[pyfunction]
fn plant_info<'py>(py: Python<'py>, plant: &str) -> PyResult<Bound<'py, PyDict>> {
    guard::guarded("plant_info", || plant_dict(py, plant))
}

fn plant_dict<'py>(py: Python<'py>, plant: &str) -> PyResult<Bound<'py, PyDict>> {
    let spec = resolve(plant)?;
    let m = spec.model();
    let d = PyDict::new(py);
    d.set_item("name", &m.name)?;
    d.set_item("id", &m.id)?;
    d.set_item("summary", &m.summary)?;
    d.set_item("source", &spec.source)?;
    d.set_item("card", spec.card())?;
    d.set_item("dt", m.dt)?;
    d.set_item("horizon", m.horizon)?;
    d.set_item("reward_threshold", m.reward_threshold)?;
    d.set_item("has_reference", m.reference.is_some())?;
    d.set_item("state_names", spec.state_names())?;
    d.set_item("obs_names", spec.obs_names())?;
    d.set_item(
        "action_names",
        m.actions.iter().map(|a| a.name.clone()).collect::<Vec<_>>(),
    )?;
    // A continuous plant's Box: (low, high) per actuator; None for a discrete one.
    d.set_item(
        "action_box",
        spec.action_box().map(|b| (b.low.clone(), b.high.clone())),
    )?;
    d.set_item(
        "actuator_names",
        m.actuators
            .iter()
            .map(|a| a.name.clone())
            .collect::<Vec<_>>(),
    )?;
    d.set_item(
        "obs_bounds",
        m.observations.iter().map(|o| o.bounds).collect::<Vec<_>>(),
    )?;
    Ok(d)
}

/// The seed of episode `episode` of a run seeded with `seed`, as `cpsbench rollout` uses it.
#[pyfunction]
fn episode_seed(seed: u64, episode: u64) -> PyResult<u64> {
    guard::guarded("episode_seed", || {
        Ok(cpsbench::episode::episode_seed(seed, episode))
    })
}

/// `cpsbench linearize` as JSON: the plant linearised at an operating point
/// (default: its `[control.lqr]` equilibrium), with ranks, eigenvalues and
/// the LQR design when weights are declared or given.
#[pyfunction]
#[pyo3(signature = (plant, backend="rapier", state=None, input=None, q=None, r=None))]
fn linearize(
    plant: &str,
    backend: &str,
    state: Option<Vec<f64>>,
    input: Option<Vec<f64>>,
    q: Option<Vec<f64>>,
    r: Option<Vec<f64>>,
) -> PyResult<String> {
    guard::guarded("linearize", || {
        let spec = resolve(plant)?;
        let backend = self::backend(backend)?;
        let (lin, design) = cpsbench::control::linear::analyse(&spec, backend, state, input, q, r)
            .map_err(value_error)?;
        Ok(lin.to_json(design.as_ref()).to_string())
    })
}

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The limits of every option sized by a number, so the Python side can
    // refuse a value by name before it reaches a Rust integer.
    m.add("MAX_HORIZON", spec::MAX_HORIZON)?;
    m.add("MAX_SENSOR_DELAY", cpsbench::noise::MAX_SENSOR_DELAY)?;
    m.add("MAX_NUM_ENVS", MAX_NUM_ENVS)?;
    m.add("MAX_RENDER_SIDE", cpsbench::render::MAX_SIDE)?;
    m.add("MAX_THREADS", MAX_THREADS)?;
    m.add("F32_MAX", F32_MAX)?;
    m.add_function(wrap_pyfunction!(builtin_plants, m)?)?;
    m.add_function(wrap_pyfunction!(plant_info, m)?)?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(linearize, m)?)?;
    m.add_class::<env::NativeEnv>()?;
    m.add_class::<vector::NativeVecEnv>()?;
    m.add_class::<render::NativeRenderer>()?;
    m.add_function(wrap_pyfunction!(score::evaluate_protocol, m)?)?;
    m.add_function(wrap_pyfunction!(score::reference, m)?)?;
    m.add_function(wrap_pyfunction!(score::matrix_eval_seed, m)?)?;
    m.add("PROTOCOL_VERSION", cpsbench::protocol::VERSION)?;
    m.add("PROTOCOL_EPISODES", cpsbench::protocol::EPISODES)?;
    Ok(())
}
