//! `NativeVecEnv`: many envs of one plant, stepped in Rust with the GIL released.

use std::sync::Mutex;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::exceptions::{PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use cpsbench::plant::Env;
use cpsbench::vector::{Autoreset, Snapshot, VecEnv, VecEnvError};

use crate::guard::{guarded, lock_detached};

/// A batch of envs (see `cpsbench.CpsbenchVectorEnv` for the Gymnasium API on top).
///
/// Usable from any Python thread. A step runs with the GIL released, so two
/// threads can be inside calls on one vector env at once; they take turns on
/// the mutex, and every wait for it happens with the GIL released (inside
/// `Python::detach`): the holder never needs the GIL to finish, so no thread
/// can block it. A call returns everything it produced (observations, rewards,
/// flags, states) from one turn, so another thread's step never mixes in.
#[pyclass(module = "cpsbench._native", frozen)]
pub struct NativeVecEnv {
    inner: Mutex<VecEnv>,
}

const WHAT: &str = "this vector env";

fn vec_error(e: VecEnvError) -> PyErr {
    match e {
        VecEnvError::NotReset | VecEnvError::Ended { .. } | VecEnvError::Env { .. } => {
            PyRuntimeError::new_err(e.to_string())
        }
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A row-major `[rows × cols]` buffer as a 2-D NumPy array of `T`.
fn matrix<'py, T: numpy::Element>(
    py: Python<'py>,
    rows: usize,
    data: Vec<T>,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let cols = data.len().checked_div(rows).unwrap_or(0);
    Array2::from_shape_vec((rows, cols), data)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyRuntimeError::new_err(format!("internal error: {e}")))
}

/// Everything one reset or step produced, copied out under the lock.
struct Batch {
    rows: usize,
    obs: Vec<f32>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    diverged: Vec<bool>,
    states: Vec<f64>,
    applied: Vec<i64>,
    violated: Vec<bool>,
    steps: Vec<u64>,
    seeds: Vec<u64>,
    final_obs: Vec<f32>,
    ended_now: Vec<bool>,
}

/// What `step` returns to Python: `(obs, rewards, terminated, truncated,
/// diverged, states, applied_actions, violated, t, episode_seeds, final_obs,
/// ended_now)`; the last two are the final observations of the episodes that
/// a `SAME_STEP` autoreset ended and restarted in this call, and which those are.
type StepResult<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<u64>>,
    Bound<'py, PyArray1<u64>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<bool>>,
);

impl Batch {
    /// Copies out the last call's outputs. An observation float32 cannot carry
    /// can only be a first one (a step past the limit ends as diverged and
    /// keeps its last deliverable observation): that sub-env diverged at its
    /// reset, and no number can stand for it.
    fn of(v: &VecEnv) -> PyResult<Self> {
        let k = v.obs_dim();
        if let Some((j, x)) = crate::env::beyond_f32(v.obs()) {
            let (i, d) = (j / k.max(1), j % k.max(1));
            return Err(crate::env::diverged_at_reset(
                &format!("sub-env {i}"),
                &v.env(0).spec().obs_names(),
                d,
                x,
            ));
        }
        Ok(Batch {
            rows: v.len(),
            obs: v.obs().iter().map(|&y| y as f32).collect(),
            rewards: v.rewards().to_vec(),
            terminated: v.terminated().to_vec(),
            truncated: v.truncated().to_vec(),
            diverged: v.diverged().to_vec(),
            states: v.states(),
            applied: v.applied_actions().into_iter().map(|a| a as i64).collect(),
            violated: v.violated(),
            steps: v.steps().into_iter().map(|t| t as u64).collect(),
            seeds: v.episode_seeds(),
            // Final observations only in a call where an episode ended (SAME_STEP):
            // otherwise an empty [0 × obs_dim] array, not a copy per step.
            final_obs: if v.final_obs().1.iter().any(|e| *e) {
                v.final_obs().0.iter().map(|&y| y as f32).collect()
            } else {
                Vec::new()
            },
            ended_now: v.final_obs().1.to_vec(),
        })
    }

    fn into_py(self, py: Python<'_>) -> PyResult<StepResult<'_>> {
        Ok((
            matrix(py, self.rows, self.obs)?,
            self.rewards.into_pyarray(py),
            self.terminated.into_pyarray(py),
            self.truncated.into_pyarray(py),
            self.diverged.into_pyarray(py),
            matrix(py, self.rows, self.states)?,
            self.applied.into_pyarray(py),
            self.violated.into_pyarray(py),
            self.steps.into_pyarray(py),
            self.seeds.into_pyarray(py),
            matrix(
                py,
                if self.final_obs.is_empty() {
                    0
                } else {
                    self.rows
                },
                self.final_obs,
            )?,
            self.ended_now.into_pyarray(py),
        ))
    }
}

impl NativeVecEnv {
    /// A read of the envs, copied out under the lock. It waits for its turn
    /// with the GIL released, like [`NativeVecEnv::run`], so reading while
    /// another thread steps simply waits for that step.
    fn read<T: Send>(
        &self,
        py: Python<'_>,
        method: &str,
        f: impl FnOnce(&VecEnv) -> T + Send,
    ) -> PyResult<T> {
        guarded(&format!("NativeVecEnv.{method}"), || {
            py.detach(|| Ok(f(&*lock_detached(&self.inner, WHAT)?)))
        })
    }

    /// A change of settings under the lock, with the GIL released.
    pub(crate) fn read_mut<T: Send>(
        &self,
        py: Python<'_>,
        method: &str,
        f: impl FnOnce(&mut VecEnv) -> T + Send,
    ) -> PyResult<T> {
        guarded(&format!("NativeVecEnv.{method}"), || {
            py.detach(|| Ok(f(&mut *lock_detached(&self.inner, WHAT)?)))
        })
    }

    /// A call that moves the envs: waits for its turn and runs with the GIL
    /// released, then converts the outputs with the GIL held.
    fn run<'py>(
        &self,
        py: Python<'py>,
        method: &str,
        f: impl FnOnce(&mut VecEnv) -> Result<(), VecEnvError> + Send,
    ) -> PyResult<StepResult<'py>> {
        guarded(&format!("NativeVecEnv.{method}"), || {
            let batch = py.detach(|| {
                let mut v = lock_detached(&self.inner, WHAT)?;
                f(&mut v).map_err(vec_error)?;
                Batch::of(&v)
            })?;
            batch.into_py(py)
        })
    }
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
        guarded("NativeVecEnv()", || {
            let envs = open_envs(plant, backend, noise_json, num_envs, threads, horizon)?;
            let inner = VecEnv::new(envs, threads).map_err(vec_error)?;
            Ok(NativeVecEnv {
                inner: Mutex::new(inner),
            })
        })
    }

    /// A vector env of the same arguments as `NativeVecEnv(...)` in the state
    /// `snapshot` (from [`NativeVecEnv::snapshot`]) describes: each sub-env's
    /// current episode replayed, so it continues exactly as the original.
    #[staticmethod]
    #[pyo3(signature = (plant, backend, noise_json, num_envs, threads, horizon, snapshot))]
    #[allow(clippy::too_many_arguments)] // the constructor's arguments, and the snapshot
    fn restore(
        py: Python<'_>,
        plant: &str,
        backend: &str,
        noise_json: &str,
        num_envs: usize,
        threads: usize,
        horizon: Option<usize>,
        snapshot: &str,
    ) -> PyResult<Self> {
        guarded("NativeVecEnv.restore", || {
            let snap: Snapshot = serde_json::from_str(snapshot)
                .map_err(|e| PyValueError::new_err(format!("vector env snapshot: {e}")))?;
            let envs = open_envs(plant, backend, noise_json, num_envs, threads, horizon)?;
            let inner = py
                .detach(|| VecEnv::restore(envs, threads, &snap))
                .map_err(vec_error)?;
            Ok(NativeVecEnv {
                inner: Mutex::new(inner),
            })
        })
    }

    /// The batch's state as JSON (seeds, episode indices, the actions of the
    /// current episodes, the last outputs): what `restore` rebuilds it from.
    fn snapshot(&self, py: Python<'_>) -> PyResult<String> {
        let snap = self.read(py, "snapshot", |v| v.snapshot())?;
        serde_json::to_string(&snap).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// Panics while holding the envs with the GIL released, for the tests of
    /// the panic boundary (see `NativeEnv._panic_for_tests`).
    fn _panic_for_tests<'py>(&self, py: Python<'py>) -> PyResult<StepResult<'py>> {
        self.run(py, "_panic_for_tests", |_| panic!("a deliberate panic"))
    }

    /// Worker threads stepping the sub-envs.
    fn threads(&self, py: Python<'_>) -> PyResult<usize> {
        self.read(py, "threads", |v| v.threads())
    }

    /// Groups of sub-envs (one per thread) whose plants share one rapier world.
    fn shared_worlds(&self, py: Python<'_>) -> PyResult<usize> {
        self.read(py, "shared_worlds", |v| v.shared_worlds())
    }

    /// `[low, high]` per observation dimension, as delivered.
    fn observation_bounds(&self, py: Python<'_>) -> PyResult<Vec<[f64; 2]>> {
        self.read(py, "observation_bounds", |v| {
            v.env(0).observation_bounds().to_vec()
        })
    }

    /// Resets every sub-env (new seedings from `seeds`, or each continues);
    /// returns what [`NativeVecEnv::step`] returns (rewards 0, flags false).
    #[pyo3(signature = (seeds=None))]
    fn reset<'py>(&self, py: Python<'py>, seeds: Option<Vec<u64>>) -> PyResult<StepResult<'py>> {
        self.run(py, "reset", |v| v.reset(seeds.as_deref()).map(|_| ()))
    }

    /// Steps every sub-env (autoreset `NEXT_STEP`); returns `(obs, rewards,
    /// terminated, truncated, diverged, states, applied_actions)`.
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<StepResult<'py>> {
        let actions = actions.as_slice().map_err(|_| {
            PyValueError::new_err("actions must be a contiguous one-dimensional int64 array")
        })?;
        self.run(py, "step", |v| v.step(actions))
    }

    /// A continuous plant's step: `commands` is `[n, dims]` float64 (clipped
    /// to the plant's box); returns what [`NativeVecEnv::step`] returns.
    fn step_continuous<'py>(
        &self,
        py: Python<'py>,
        commands: numpy::PyReadonlyArray2<'py, f64>,
    ) -> PyResult<StepResult<'py>> {
        let commands = commands.as_slice().map_err(|_| {
            PyValueError::new_err("commands must be a C-contiguous two-dimensional float64 array")
        })?;
        self.run(py, "step_continuous", |v| v.step_levels(commands))
    }

    /// Chooses the autoreset mode: `next_step` (default), `same_step` or `disabled`.
    fn set_autoreset(&self, py: Python<'_>, mode: &str) -> PyResult<()> {
        let mode = match mode {
            "next_step" => Autoreset::NextStep,
            "same_step" => Autoreset::SameStep,
            "disabled" => Autoreset::Disabled,
            m => {
                return Err(PyValueError::new_err(format!(
                    "autoreset_mode: `{m}` is not a mode; expected NEXT_STEP, SAME_STEP or DISABLED"
                )));
            }
        };
        self.read_mut(py, "set_autoreset", |v| v.set_autoreset(mode))
    }

    /// Resets the sub-envs where `mask` is true (new seedings from `seeds`
    /// where given); returns what [`NativeVecEnv::step`] returns.
    #[pyo3(signature = (mask, seeds=None))]
    fn reset_some<'py>(
        &self,
        py: Python<'py>,
        mask: Vec<bool>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<StepResult<'py>> {
        self.run(py, "reset_some", |v| {
            v.reset_some(&mask, seeds.as_deref()).map(|_| ())
        })
    }

    /// True states `[n, state_dim]`, float64.
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (n, states) = self.read(py, "states", |v| (v.len(), v.states()))?;
        matrix(py, n, states)
    }

    /// Actions applied at the last step, after actuator faults.
    fn applied_actions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let applied = self.read(py, "applied_actions", |v| {
            v.applied_actions()
                .into_iter()
                .map(|a| a as i64)
                .collect::<Vec<_>>()
        })?;
        Ok(applied.into_pyarray(py))
    }

    /// Which sub-envs diverged (non-finite state, or an observation float32
    /// cannot carry) at the last step.
    fn diverged<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let diverged = self.read(py, "diverged", |v| v.diverged().to_vec())?;
        Ok(diverged.into_pyarray(py))
    }
}

/// The checked sub-envs of `NativeVecEnv(plant, backend, noise_json, num_envs, threads, horizon)`.
fn open_envs(
    plant: &str,
    backend: &str,
    noise_json: &str,
    num_envs: usize,
    threads: usize,
    horizon: Option<usize>,
) -> PyResult<Vec<Env>> {
    if num_envs == 0 {
        return Err(PyValueError::new_err("num_envs must be at least 1"));
    }
    if num_envs > crate::MAX_NUM_ENVS {
        return Err(PyValueError::new_err(format!(
            "num_envs must be at most {}, got {num_envs} (each sub-env owns a physics world)",
            crate::MAX_NUM_ENVS
        )));
    }
    if !(1..=crate::MAX_THREADS).contains(&threads) {
        return Err(PyValueError::new_err(format!(
            "threads must be between 1 and {}, got {threads}",
            crate::MAX_THREADS
        )));
    }
    let spec = crate::resolve(plant)?;
    let backend = crate::backend(backend)?;
    let noise = crate::noise(noise_json)?;
    crate::memory::check(
        num_envs,
        crate::memory::env_bytes(&spec, &noise),
        &format!("num_envs={num_envs}"),
    )?;
    let mut envs = Vec::new();
    envs.try_reserve_exact(num_envs).map_err(|_| {
        PyMemoryError::new_err(format!("num_envs: no memory for {num_envs} sub-envs"))
    })?;
    for _ in 0..num_envs {
        envs.push(crate::open_env(&spec, backend, &noise, horizon)?);
    }
    Ok(envs)
}
