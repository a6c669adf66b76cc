//! `NativeVecEnv`: many envs of one plant, stepped in Rust with the GIL released.

use std::sync::{Mutex, MutexGuard};

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use cpsbench::vector::{VecEnv, VecEnvError};

/// A batch of envs (see `cpsbench.CpsbenchVectorEnv` for the Gymnasium API on top).
#[pyclass(module = "cpsbench._native")]
pub struct NativeVecEnv {
    /// A mutex makes the class `Sync` (the envs are only `Send`); Python
    /// serialises calls to one object anyway, so it is never contended.
    inner: Mutex<VecEnv>,
}

fn vec_error(e: VecEnvError) -> PyErr {
    match e {
        VecEnvError::NotReset | VecEnvError::Env { .. } => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A row-major `[rows × cols]` buffer as a 2-D NumPy array of `T`.
fn matrix<'py, T: numpy::Element>(
    py: Python<'py>,
    rows: usize,
    data: Vec<T>,
) -> Bound<'py, PyArray2<T>> {
    let cols = data.len().checked_div(rows).unwrap_or(0);
    Array2::from_shape_vec((rows, cols), data)
        .expect("rows × cols equals the buffer length")
        .into_pyarray(py)
}

impl NativeVecEnv {
    fn lock(&self) -> MutexGuard<'_, VecEnv> {
        // A panic inside a step is not recoverable state; the envs are still whole.
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

fn obs<'py>(py: Python<'py>, v: &VecEnv) -> Bound<'py, PyArray2<f32>> {
    let y = v.obs().iter().map(|&v| v as f32).collect();
    matrix(py, v.len(), y)
}

#[pymethods]
impl NativeVecEnv {
    /// `NativeVecEnv(plant, backend, noise_json, num_envs, threads, horizon=None)`
    #[new]
    #[pyo3(signature = (plant, backend, noise_json, num_envs, threads, horizon=None))]
    fn new(
        plant: &str,
        backend: &str,
        noise_json: &str,
        num_envs: usize,
        threads: usize,
        horizon: Option<usize>,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        // Each env owns a rapier world: refuse sizes that cannot be meant.
        if num_envs > 1 << 20 {
            return Err(PyValueError::new_err(format!(
                "num_envs must be at most {}, got {num_envs}",
                1 << 20
            )));
        }
        let spec = crate::resolve(plant)?;
        let backend = crate::backend(backend)?;
        let noise = crate::noise(noise_json)?;
        let envs = (0..num_envs)
            .map(|_| crate::open_env(&spec, backend, &noise, horizon))
            .collect::<PyResult<Vec<_>>>()?;
        let inner = VecEnv::new(envs, threads.max(1)).map_err(vec_error)?;
        Ok(NativeVecEnv {
            inner: Mutex::new(inner),
        })
    }

    /// Worker threads stepping the sub-envs.
    fn threads(&self) -> usize {
        self.lock().threads()
    }

    /// Groups of sub-envs (one per thread) whose plants share one rapier world.
    fn shared_worlds(&self) -> usize {
        self.lock().shared_worlds()
    }

    /// `[low, high]` per observation dimension, as delivered.
    fn observation_bounds(&self) -> Vec<[f64; 2]> {
        self.lock().env(0).observation_bounds().to_vec()
    }

    /// Resets every sub-env (new seedings from `seeds`, or each continues); returns obs `[n, k]` float32.
    #[pyo3(signature = (seeds=None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let mut inner = self.lock();
        let v = &mut *inner;
        py.detach(|| v.reset(seeds.as_deref()).map(|_| ()))
            .map_err(vec_error)?;
        Ok(obs(py, &inner))
    }

    /// Steps every sub-env (autoreset `NEXT_STEP`); returns `(obs, rewards, terminated, truncated)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let actions = actions.as_slice().map_err(|_| {
            PyValueError::new_err("actions must be a contiguous one-dimensional int64 array")
        })?;
        let mut inner = self.lock();
        let v = &mut *inner;
        py.detach(|| v.step(actions)).map_err(vec_error)?;
        Ok((
            obs(py, &inner),
            inner.rewards().to_vec().into_pyarray(py),
            inner.terminated().to_vec().into_pyarray(py),
            inner.truncated().to_vec().into_pyarray(py),
        ))
    }

    /// A continuous plant's step: `commands` is `[n, dims]` float64 (clipped
    /// to the plant's box); returns what [`NativeVecEnv::step`] returns.
    #[allow(clippy::type_complexity)]
    fn step_continuous<'py>(
        &self,
        py: Python<'py>,
        commands: numpy::PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let commands = commands.as_slice().map_err(|_| {
            PyValueError::new_err("commands must be a C-contiguous two-dimensional float64 array")
        })?;
        let mut inner = self.lock();
        let v = &mut *inner;
        py.detach(|| v.step_levels(commands)).map_err(vec_error)?;
        Ok((
            obs(py, &inner),
            inner.rewards().to_vec().into_pyarray(py),
            inner.terminated().to_vec().into_pyarray(py),
            inner.truncated().to_vec().into_pyarray(py),
        ))
    }

    /// True states `[n, state_dim]`, float64.
    fn states<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let inner = self.lock();
        matrix(py, inner.len(), inner.states())
    }

    /// Actions applied at the last step, after actuator faults.
    fn applied_actions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        self.lock()
            .applied_actions()
            .into_iter()
            .map(|a| a as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Which sub-envs diverged (non-finite state) at the last step.
    fn diverged<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.lock().diverged().to_vec().into_pyarray(py)
    }
}
