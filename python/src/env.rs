//! `NativeEnv`: one plant env, stepped from Python, optionally recorded.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use cpsbench::episode::{Observer, StepView};
use cpsbench::plant::Env;
use cpsbench::record::{EpisodeStart, RecordMeta, Recorder};

use crate::guard::{guarded, try_lock, user_words};

/// A recording in progress and where it goes on `close`.
struct Recording {
    recorder: Recorder,
    path: PathBuf,
    episodes: usize,
    /// An episode was begun and has not been ended yet.
    open: bool,
}

/// One env of a plant (see `cpsbench.CpsbenchEnv` for the Gymnasium API on top).
///
/// Usable from any Python thread: the env sits behind a mutex that a call
/// only ever tries to take (calls hold the GIL and never release it, so two
/// calls overlap only under a free-threaded interpreter, and then the second
/// gets a `RuntimeError` instead of racing).
#[pyclass(module = "cpsbench._native", frozen)]
pub struct NativeEnv {
    inner: Mutex<Inner>,
}

/// The env and its episode bookkeeping.
struct Inner {
    env: Env,
    recording: Option<Recording>,
    sigma: f64,
    ret: f64,
    /// A reset has delivered a first observation (a step may follow).
    started: bool,
    /// Why the env refuses episodes after `close()` (`None`: open).
    closed: Option<String>,
}

fn obs32<'py>(py: Python<'py>, y: &[f64]) -> Bound<'py, PyArray1<f32>> {
    y.iter()
        .map(|&v| v as f32)
        .collect::<Vec<f32>>()
        .into_pyarray(py)
}

/// The first value of `y` that float32 cannot carry (NaN, ±∞ or past ±f32::MAX).
pub(crate) fn beyond_f32(y: &[f64]) -> Option<(usize, f64)> {
    y.iter()
        .copied()
        .enumerate()
        .find(|(_, v)| v.is_nan() || v.abs() > crate::F32_MAX)
}

/// Everything about `record=` that can be checked before any episode, so a
/// recording is never lost at `close()` after the run: a path, to a regular
/// file, in a writable folder, whose name the atomic write's temporary file
/// can carry (not too long, no NUL byte).
fn check_record(path: &std::path::Path) -> Result<(), String> {
    if path.as_os_str().is_empty() {
        return Err("record: the path is empty; give a path to a .rrd file".into());
    }
    regular_target(path)?;
    cpsbench::record::check_writable(path).map_err(|e| {
        let msg = user_words(&format!("{e:#}"));
        if msg.starts_with("record:") {
            msg
        } else {
            format!("record: {msg}")
        }
    })?;
    // The write goes to `.NAME.tmp.PID` beside the target, then is renamed
    // (`cpsbench::io::write_atomic`): make (and remove) a file with a name
    // at least that long.
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let Some(name) = name else {
        return Err(format!(
            "record: {} names no file; give a path to a .rrd file",
            path.display()
        ));
    };
    let probe = dir.join(format!(".{name}.tmp.{}.check", std::process::id()));
    std::fs::File::create(&probe)
        .map(|_| {
            let _ = std::fs::remove_file(&probe);
        })
        .map_err(|e| format!("record: cannot write {}: {e}", path.display()))
}

/// A recording goes to a regular file (new or existing). The library writes
/// through anything else, as the command line wants for `/dev/stdout`; from
/// Python, a FIFO without a reader would block `close()` forever.
fn regular_target(path: &std::path::Path) -> Result<(), String> {
    match std::fs::metadata(path) {
        Ok(meta) if !meta.is_file() && !meta.is_dir() => Err(format!(
            "record: {} is not a regular file (a FIFO, a device or a socket); give a path to a .rrd file",
            path.display()
        )),
        _ => Ok(()),
    }
}

/// The error of a reset whose first observation float32 cannot carry: the
/// episode diverged before its first step, and no number can stand for it.
pub(crate) fn diverged_at_reset(what: &str, names: &[String], i: usize, v: f64) -> PyErr {
    let name = names.get(i).map_or(String::new(), |n| format!(" ({n})"));
    PyRuntimeError::new_err(format!(
        "{what}: the episode diverged at the reset: observation {i}{name} is {v:e}, beyond \
         float32's range (±{:e}) in which observations are delivered; a noise or fault option \
         (sigma, obs_noise, a sensor gain or bias, a start state) is too large",
        f32::MAX
    ))
}

impl Inner {
    /// Refuses episodes on a closed env.
    fn check_open(&self) -> PyResult<()> {
        match &self.closed {
            None => Ok(()),
            Some(why) => Err(PyRuntimeError::new_err(format!(
                "this env is closed ({why}); create a new env to run more episodes"
            ))),
        }
    }
}

#[pymethods]
impl NativeEnv {
    /// `NativeEnv(plant, backend, noise_json, horizon=None, record=None, agent="python")`
    #[new]
    #[pyo3(signature = (plant, backend, noise_json, horizon=None, record=None, agent="python".to_string()))]
    fn new(
        plant: &str,
        backend: &str,
        noise_json: &str,
        horizon: Option<usize>,
        record: Option<PathBuf>,
        agent: String,
    ) -> PyResult<Self> {
        guarded("NativeEnv()", || {
            Self::open(plant, backend, noise_json, horizon, record, agent)
        })
    }

    /// `[low, high]` per observation dimension, as delivered (noise widens them).
    fn observation_bounds(&self) -> PyResult<Vec<[f64; 2]>> {
        self.with("observation_bounds", |i| {
            Ok(i.env.observation_bounds().to_vec())
        })
    }

    /// Number of discrete actions.
    fn num_actions(&self) -> PyResult<usize> {
        self.with("num_actions", |i| Ok(i.env.num_actions()))
    }

    /// Truncation horizon in steps.
    fn horizon(&self) -> PyResult<usize> {
        self.with("horizon", |i| Ok(i.env.horizon()))
    }

    /// Sets the truncation horizon (what `gymnasium.make(..., max_episode_steps=N)` asks for).
    fn set_horizon(&self, horizon: usize) -> PyResult<()> {
        self.with("set_horizon", |i| {
            i.env.set_horizon(horizon).map_err(crate::value_error)
        })
    }

    /// Starts an episode whose every stream derives from `seed`; returns y₀ as float32.
    /// With `state`, x₀ is that state instead of a draw from the start distribution.
    #[pyo3(signature = (seed, state=None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
        state: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.with("reset", |i| i.reset(py, seed, state.as_deref()))
    }

    /// Applies `action`; returns `(obs, reward, terminated, truncated, diverged)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: i64,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, bool)> {
        self.with("step", |i| i.step(py, action))
    }

    /// A continuous plant's step: one command per actuator (clipped to its
    /// box); returns `(obs, reward, terminated, truncated, diverged)`.
    #[allow(clippy::type_complexity)]
    fn step_continuous<'py>(
        &self,
        py: Python<'py>,
        command: Vec<f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, bool)> {
        self.with("step_continuous", |i| i.step_continuous(py, &command))
    }

    /// What `info` reports after a reset or step, read in one call (so no
    /// other thread's step can come between its parts): `(state,
    /// applied_action, levels, t, violated)`.
    #[allow(clippy::type_complexity)]
    fn info<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        usize,
        Bound<'py, PyArray1<f64>>,
        usize,
        bool,
    )> {
        self.with("info", |i| {
            let e = &i.env;
            Ok((
                e.true_state().to_vec().into_pyarray(py),
                e.last_applied_action(),
                e.last_levels().to_vec().into_pyarray(py),
                e.t(),
                e.last_violated(),
            ))
        })
    }

    /// The true (noise-free) state x_t, float64.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.with("state", |i| {
            Ok(i.env.true_state().to_vec().into_pyarray(py))
        })
    }

    /// The action applied at the last step, after actuator faults.
    fn applied_action(&self) -> PyResult<usize> {
        self.with("applied_action", |i| Ok(i.env.last_applied_action()))
    }

    /// Actuator levels applied at the last step.
    fn levels<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.with("levels", |i| {
            Ok(i.env.last_levels().to_vec().into_pyarray(py))
        })
    }

    /// Whether the last step broke a safety constraint of the plant.
    fn violated(&self) -> PyResult<bool> {
        self.with("violated", |i| Ok(i.env.last_violated()))
    }

    /// Steps taken in the current episode.
    fn t(&self) -> PyResult<usize> {
        self.with("t", |i| Ok(i.env.t()))
    }

    /// Panics while holding the env, for the tests of the panic boundary (a
    /// bug cannot be summoned on demand): the call must raise `RuntimeError`,
    /// and every later call must say the env is unusable.
    fn _panic_for_tests(&self) -> PyResult<()> {
        self.with("_panic_for_tests", |_| panic!("a deliberate panic"))
    }

    /// Writes the recording (if any); returns its size in bytes. Idempotent;
    /// afterwards `reset` and `step` are errors (an episode after `close`
    /// would silently go unrecorded).
    fn close(&self) -> PyResult<Option<u64>> {
        self.with("close", |i| i.close())
    }
}

impl NativeEnv {
    /// Runs `f` on the env, locked, with panics caught (see [`crate::guard`]).
    /// Runs `f` on the env (for the renderer), under the same lock as every call.
    pub(crate) fn with_env<T>(
        &self,
        method: &str,
        f: impl FnOnce(&mut Env) -> PyResult<T>,
    ) -> PyResult<T> {
        self.with(method, |i| f(&mut i.env))
    }

    fn with<T>(&self, method: &str, f: impl FnOnce(&mut Inner) -> PyResult<T>) -> PyResult<T> {
        guarded(&format!("NativeEnv.{method}"), || {
            let mut inner = try_lock(&self.inner, "this env")?;
            f(&mut inner)
        })
    }

    fn open(
        plant: &str,
        backend: &str,
        noise_json: &str,
        horizon: Option<usize>,
        record: Option<PathBuf>,
        agent: String,
    ) -> PyResult<Self> {
        let spec = crate::resolve(plant)?;
        let backend = crate::backend(backend)?;
        let noise = crate::noise(noise_json)?;
        crate::memory::check(1, crate::memory::env_bytes(&spec, &noise), "this env")?;
        let env = crate::open_env(&spec, backend, &noise, horizon)?;
        let recording = match record {
            None => None,
            Some(path) => {
                check_record(&path).map_err(PyValueError::new_err)?;
                let recorder = Recorder::new(
                    &spec,
                    backend,
                    &RecordMeta {
                        title: format!("{} from Python, agent {agent}", spec.name()),
                        agent,
                        ..Default::default()
                    },
                )
                .map_err(crate::value_error)?;
                Some(Recording {
                    recorder,
                    path,
                    episodes: 0,
                    open: false,
                })
            }
        };
        Ok(NativeEnv {
            inner: Mutex::new(Inner {
                env,
                recording,
                sigma: noise.sigma,
                ret: 0.0,
                started: false,
                closed: None,
            }),
        })
    }
}

impl Inner {
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        state: Option<&[f64]>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.check_open()?;
        self.started = false;
        match state {
            Some(x0) => {
                // Finite but past float32: the rapier world would hold ±∞,
                // and the observation of it could not be delivered.
                if let Some((i, v)) = beyond_f32(x0).filter(|(_, v)| v.is_finite()) {
                    return Err(PyValueError::new_err(format!(
                        "options[\"state\"][{i}] = {v:e} is beyond float32's range (±{:e}): \
                         the rapier backend holds the state in float32 and observations are float32",
                        f32::MAX
                    )));
                }
                self.env
                    .reset_to(x0, seed)
                    .map_err(|e| PyValueError::new_err(format!("options[\"state\"]: {e}")))?;
            }
            None => {
                self.env.reset(seed);
            }
        }
        if let Some((i, v)) = beyond_f32(self.env.obs()) {
            return Err(diverged_at_reset(
                "reset",
                &self.env.spec().obs_names(),
                i,
                v,
            ));
        }
        self.started = true;
        self.ret = 0.0;
        if let Some(r) = self.recording.as_mut() {
            if r.open {
                // The caller reset mid-episode: the recorded episode ends unfinished.
                r.recorder.end_episode(false, false);
            }
            r.recorder.begin_episode(EpisodeStart {
                index: r.episodes,
                seed,
                sigma: self.sigma,
                label: String::new(),
            });
            r.episodes += 1;
            r.open = true;
            r.recorder.on_reset(&mut self.env);
        }
        Ok(obs32(py, self.env.obs()))
    }

    fn check_started(&self) -> PyResult<()> {
        self.check_open()?;
        if !self.started {
            return Err(PyRuntimeError::new_err(
                "step called before a successful reset",
            ));
        }
        Ok(())
    }

    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: i64,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, bool)> {
        self.check_started()?;
        let n = self.env.num_actions();
        if self.env.spec().is_continuous() {
            return Err(PyValueError::new_err(format!(
                "this plant's actions are continuous ({}): pass one float per actuator",
                self.env.spec().action_space_label()
            )));
        }
        if action < 0 || action as u64 >= n as u64 {
            return Err(PyValueError::new_err(format!(
                "action {action} is out of range: this plant has {n} actions (0..{n})"
            )));
        }
        let st = self
            .env
            .step(action as usize)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(self.after_step(py, st, action as usize, &[]))
    }

    #[allow(clippy::type_complexity)]
    fn step_continuous<'py>(
        &mut self,
        py: Python<'py>,
        command: &[f64],
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, bool)> {
        self.check_started()?;
        let st = self.env.step_levels(command).map_err(|e| match e {
            cpsbench::plant::EnvError::BadCommand(_)
            | cpsbench::plant::EnvError::DiscreteActions { .. } => {
                PyValueError::new_err(e.to_string())
            }
            e => PyRuntimeError::new_err(e.to_string()),
        })?;
        Ok(self.after_step(py, st, 0, command))
    }

    fn close(&mut self) -> PyResult<Option<u64>> {
        let Some(mut r) = self.recording.take() else {
            self.closed
                .get_or_insert_with(|| "close() was called".into());
            return Ok(None);
        };
        if r.open {
            r.recorder.end_episode(false, false);
        }
        let path = r.path.clone();
        self.closed = Some(format!("close() wrote its recording to {}", path.display()));
        // Checked again: a FIFO made at the path since the env was created
        // would block the write (and, with the GIL held, every Python thread).
        regular_target(&path).map_err(PyRuntimeError::new_err)?;
        r.recorder
            .save(&path)
            .map(Some)
            .map_err(|e| PyRuntimeError::new_err(format!("record: {}: {e:#}", path.display())))
    }
}

impl Inner {
    /// The recording and return bookkeeping shared by both steps.
    fn after_step<'py>(
        &mut self,
        py: Python<'py>,
        st: cpsbench::plant::Step,
        action: usize,
        command: &[f64],
    ) -> (Bound<'py, PyArray1<f32>>, f64, bool, bool, bool) {
        self.ret += st.reward;
        let t = self.env.t();
        if let Some(r) = self.recording.as_mut() {
            r.recorder.on_step(
                &mut self.env,
                &StepView {
                    t,
                    action,
                    command,
                    probs: &[],
                    readout: None,
                    reward: st.reward,
                    terminated: st.terminated,
                    truncated: st.truncated,
                    diverged: st.diverged,
                    violated: st.violated,
                },
            );
            if st.terminated || st.truncated {
                r.recorder.end_episode(st.terminated, st.truncated);
                r.open = false;
            }
        }
        (
            obs32(py, &st.obs),
            st.reward,
            st.terminated,
            st.truncated,
            st.diverged,
        )
    }
}
