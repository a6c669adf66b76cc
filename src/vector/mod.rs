//! A batch of independent [`Env`]s stepped together, across threads.
//!
//! This is the engine behind the Python package's vector env: one call steps
//! every sub-env, so a caller pays one crossing into Rust (and one release of
//! Python's GIL) per batch instead of one per env.
//!
//! Semantics are Gymnasium's `VectorEnv` with autoreset mode `NEXT_STEP`: a
//! sub-env whose episode ended is reset by the *next* `step` call, which
//! ignores that sub-env's action and returns its first observation with reward
//! 0 and both flags false.
//!
//! Seeding follows `cpsbench rollout`: a sub-env given base seed `s` runs
//! episode `e` from [`episode_seed`]`(s, e)`, so sub-env `i` of a vector env
//! reset with seeds `[s₀, s₁, …]` replays `cpsbench rollout --seed sᵢ` episode
//! for episode. Each sub-env owns all of its random streams and the threads
//! only partition the sub-envs, so results never depend on the thread count.

mod autoreset;
mod snapshot;

pub use autoreset::Autoreset;
pub use snapshot::{SNAPSHOT_VERSION, Snapshot, SubSnapshot};

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::episode::episode_seed;
use crate::plant::{Env, EnvError, SharedPhysics, share_world};

/// One sub-env and its bookkeeping.
struct Slot {
    env: Env,
    /// Base seed of the current seeding (see the module docs).
    base_seed: u64,
    /// Episodes started since the last seeding (the current one included).
    episodes: u64,
    /// The last step ended the episode: the next step resets.
    ended: bool,
    /// The actions of the current episode (indices, or commands row by row),
    /// so a [`Snapshot`] can replay it; cleared when an episode starts.
    history: Vec<f64>,
}

/// Errors from using a [`VecEnv`] out of contract.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VecEnvError {
    /// No sub-envs.
    #[error("a vector env needs at least one sub-env")]
    Empty,
    /// A seeds or actions slice whose length is not the number of sub-envs.
    #[error("{what}: expected {expected} values (one per sub-env), got {got}")]
    Length {
        /// `seeds` or `actions`.
        what: &'static str,
        /// The number of sub-envs.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// An action outside `0..num_actions`.
    #[error("actions[{index}] = {action} is out of range: this plant has {num_actions} actions")]
    Action {
        /// The sub-env.
        index: usize,
        /// The action given.
        action: i64,
        /// The number of actions.
        num_actions: usize,
    },
    /// A NaN in the commands of a continuous plant.
    #[error("commands[{index}] is NaN: every command must be a number")]
    Command {
        /// The position in the flat `[len × dims]` commands.
        index: usize,
    },
    /// Sub-envs of different plants or shapes.
    #[error("sub-env {0} has a different observation or action space than sub-env 0")]
    Mismatch(usize),
    /// `step` before the first `reset`.
    #[error("step called before reset")]
    NotReset,
    /// Under [`Autoreset::Disabled`], a step of a sub-env whose episode ended.
    #[error(
        "sub-env {index}'s episode ended and autoreset is disabled: reset it first (reset_mask)"
    )]
    Ended {
        /// The sub-env.
        index: usize,
    },
    /// A snapshot that does not fit the envs it is restored on.
    #[error("cannot restore the vector env from this snapshot: {0}")]
    Snapshot(String),
    /// A sub-env refused a call.
    #[error("sub-env {index}: {source}")]
    Env {
        /// The sub-env.
        index: usize,
        /// Its error.
        source: EnvError,
    },
}

/// A batch of envs of one plant, stepped in lock-step (see the module docs).
pub struct VecEnv {
    slots: Vec<Slot>,
    pool: Option<rayon::ThreadPool>,
    /// Sub-envs per group: consecutive groups of this many are stepped by one
    /// thread, and their plants share one rapier world when they can.
    group: usize,
    /// Per group, its shared world (`None`: each sub-env steps its own).
    worlds: Vec<Option<SharedPhysics>>,
    obs_dim: usize,
    num_actions: usize,
    state_dim: usize,
    reset_done: bool,
    /// Running estimate of one sub-env step's cost on one thread (ns), to
    /// decide whether a batch is worth sharing across threads.
    ns_per_env: f64,
    /// Outputs of the last call, sub-env-major.
    obs: Vec<f64>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    diverged: Vec<bool>,
    /// How ended episodes restart, and (under `SameStep`) their final observations.
    autoreset: Autoreset,
    final_obs: Vec<f64>,
    ended_now: Vec<bool>,
}

/// One thread's share of a call: its first chunk index, its slots, their
/// observation rows and their outputs.
type Share<'a> = (usize, ((&'a mut [Slot], &'a mut [f64]), &'a mut [Out]));

/// What one sub-env produced in one call.
#[derive(Default, Clone, Copy)]
struct Out {
    reward: f64,
    terminated: bool,
    truncated: bool,
    diverged: bool,
    /// Within a call: the sub-env resets after the physics step instead of stepping.
    resets: bool,
}

impl Slot {
    /// Sub-env `index`'s step result as the batch records it.
    fn finish(
        &mut self,
        st: Result<crate::plant::Outcome, EnvError>,
        index: usize,
    ) -> Result<Out, VecEnvError> {
        let st = st.map_err(|source| VecEnvError::Env { index, source })?;
        self.ended = st.terminated || st.truncated;
        Ok(Out {
            reward: st.reward,
            terminated: st.terminated,
            truncated: st.truncated,
            diverged: st.diverged,
            resets: false,
        })
    }
}

impl VecEnv {
    /// Wraps `envs` (all of one plant); `threads` worker threads step them
    /// (1 = the calling thread only; more are capped at the number of envs).
    pub fn new(envs: Vec<Env>, threads: usize) -> Result<Self, VecEnvError> {
        let first = envs.first().ok_or(VecEnvError::Empty)?;
        let (obs_dim, num_actions) = (first.obs_dim(), first.num_actions());
        let state_dim = first.true_state().len();
        let space = first.spec().action_space_label();
        if let Some(i) = envs.iter().position(|e| {
            e.obs_dim() != obs_dim
                || e.num_actions() != num_actions
                || e.spec().action_space_label() != space
                || e.true_state().len() != state_dim
        }) {
            return Err(VecEnvError::Mismatch(i));
        }
        let n = envs.len();
        let threads = threads.clamp(1, n);
        let group = n.div_ceil(threads);
        let mut envs = envs;
        // A world that cannot be shared (or built) only costs speed.
        let worlds = envs
            .chunks_mut(group)
            .map(|g| share_world(g).ok().flatten())
            .collect();
        // A pool that cannot be built (no threads left on the machine) only costs speed.
        // The calling thread steps one chunk itself: `threads - 1` workers.
        let pool = (threads > 1)
            .then(|| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads - 1)
                    .thread_name(|i| format!("cpsbench-vec-{i}"))
                    .build()
                    .ok()
            })
            .flatten();
        Ok(VecEnv {
            slots: envs
                .into_iter()
                .map(|env| Slot {
                    env,
                    base_seed: 0,
                    episodes: 0,
                    ended: false,
                    history: Vec::new(),
                })
                .collect(),
            pool,
            group,
            worlds,
            obs_dim,
            num_actions,
            state_dim,
            reset_done: false,
            ns_per_env: 0.0,
            obs: vec![0.0; n * obs_dim],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            diverged: vec![false; n],
            autoreset: Autoreset::NextStep,
            final_obs: vec![0.0; n * obs_dim],
            ended_now: vec![false; n],
        })
    }

    /// Number of sub-envs.
    pub fn len(&self) -> usize {
        self.slots.len()
    }
    /// Always false: a vector env has at least one sub-env.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }
    /// Worker threads stepping the sub-envs.
    pub fn threads(&self) -> usize {
        self.pool
            .as_ref()
            .map_or(1, |p| p.current_num_threads() + 1)
    }
    /// How many groups of sub-envs step their plants in one shared rapier
    /// world (one group per thread; see [`crate::plant::EnvBatch`]). Sharing
    /// changes only the speed, never a result.
    pub fn shared_worlds(&self) -> usize {
        self.worlds.iter().filter(|w| w.is_some()).count()
    }
    /// Observation dimension of every sub-env.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// Number of discrete actions of every sub-env.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }
    /// Sub-env `i`.
    pub fn env(&self, i: usize) -> &Env {
        &self.slots[i].env
    }

    /// Sub-env `i`, mutably, for the renderer (which refreshes its body
    /// poses); the crate only reads it, so the batch stays in step.
    pub(crate) fn env_mut(&mut self, i: usize) -> &mut Env {
        &mut self.slots[i].env
    }

    /// Resets every sub-env: with `seeds`, sub-env `i` starts a new seeding
    /// from `seeds[i]`; without, each continues its episode sequence.
    pub fn reset(&mut self, seeds: Option<&[u64]>) -> Result<&[f64], VecEnvError> {
        if let Some(s) = seeds {
            self.check_len("seeds", s.len())?;
            for (slot, &seed) in self.slots.iter_mut().zip(s) {
                slot.base_seed = seed;
                slot.episodes = 0;
            }
        }
        self.run(|_, _| Ok(None))?;
        self.ended_now.fill(false);
        self.reset_done = true;
        Ok(&self.obs)
    }

    /// Steps every sub-env with its action (autoreset `NEXT_STEP`: a sub-env
    /// whose episode ended at the previous call is reset instead).
    ///
    /// All actions are checked before any sub-env moves, so a bad action
    /// leaves the batch as it was.
    pub fn step(&mut self, actions: &[i64]) -> Result<(), VecEnvError> {
        if !self.reset_done {
            return Err(VecEnvError::NotReset);
        }
        self.check_len("actions", actions.len())?;
        let spec = self.slots[0].env.spec();
        if spec.is_continuous() {
            return Err(VecEnvError::Env {
                index: 0,
                source: EnvError::ContinuousActions {
                    space: spec.action_space_label(),
                },
            });
        }
        let num_actions = self.num_actions;
        if let Some((index, &action)) = actions
            .iter()
            .enumerate()
            .find(|&(_, &a)| a < 0 || a as u64 >= num_actions as u64)
        {
            return Err(VecEnvError::Action {
                index,
                action,
                num_actions,
            });
        }
        self.check_not_ended()?;
        self.run(|slot, i| {
            if slot.ended {
                return Ok(None);
            }
            slot.history.push(actions[i] as f64);
            let r = slot.env.begin(actions[i] as usize);
            r.map(Some)
                .map_err(|source| VecEnvError::Env { index: i, source })
        })?;
        self.same_step_resets();
        Ok(())
    }

    /// [`VecEnv::step`] for a continuous plant: `commands` is `[len × dims]`
    /// row-major, one command per actuator per sub-env, each clipped to the
    /// plant's box by its env. Checked for length and NaN before any sub-env moves.
    pub fn step_levels(&mut self, commands: &[f64]) -> Result<(), VecEnvError> {
        if !self.reset_done {
            return Err(VecEnvError::NotReset);
        }
        let dims = self.slots[0].env.spec().action_width();
        let n = self.slots.len();
        if commands.len() != n * dims {
            return Err(VecEnvError::Length {
                what: "commands",
                expected: n * dims,
                got: commands.len(),
            });
        }
        if let Some(index) = commands.iter().position(|u| u.is_nan()) {
            return Err(VecEnvError::Command { index });
        }
        self.check_not_ended()?;
        self.run(|slot, i| {
            if slot.ended {
                return Ok(None);
            }
            let u = &commands[i * dims..(i + 1) * dims];
            slot.history.extend_from_slice(u);
            let r = slot.env.begin_levels(u);
            r.map(Some)
                .map_err(|source| VecEnvError::Env { index: i, source })
        })?;
        self.same_step_resets();
        Ok(())
    }

    /// Observations of the last call, `[len × obs_dim]` row-major.
    pub fn obs(&self) -> &[f64] {
        &self.obs
    }
    /// Rewards of the last step (0 for sub-envs that were reset).
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }
    /// Terminated flags of the last step.
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }
    /// Truncated flags of the last step.
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }
    /// Which sub-envs' states became non-finite at the last step.
    pub fn diverged(&self) -> &[bool] {
        &self.diverged
    }
    /// True states of every sub-env, `[len × state_dim]` row-major.
    pub fn states(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.len() * self.state_dim);
        for s in &self.slots {
            out.extend_from_slice(s.env.true_state());
        }
        out
    }
    /// The action each sub-env actually applied at the last step (after actuator faults).
    pub fn applied_actions(&self) -> Vec<usize> {
        self.slots
            .iter()
            .map(|s| s.env.last_applied_action())
            .collect()
    }
    /// Dimension of each sub-env's true state.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }

    fn check_len(&self, what: &'static str, got: usize) -> Result<(), VecEnvError> {
        if got != self.len() {
            return Err(VecEnvError::Length {
                what,
                expected: self.len(),
                got,
            });
        }
        Ok(())
    }

    /// Applies `f` to every slot (with its index), writing each slot's
    /// observation and outputs into its own rows: contiguous chunks, one per
    /// thread, so no two threads touch the same sub-env or row.
    ///
    /// The calling thread steps the first chunk itself and spins until the
    /// workers are done, rather than sleeping on a latch: on a VM, waking a
    /// sleeping thread costs tens of µs, as much as stepping 10 rapier envs.
    /// Batches too cheap to share (the reference backend, few envs) run on the
    /// calling thread alone; which way a batch runs never changes a result.
    fn run<F>(&mut self, begin: F) -> Result<(), VecEnvError>
    where
        F: Fn(&mut Slot, usize) -> Result<Option<f64>, VecEnvError> + Sync,
    {
        let k = self.obs_dim;
        let n = self.slots.len();
        let threads = self.threads();
        let parallel = threads > 1 && self.ns_per_env * n as f64 > PARALLEL_MIN_NS;
        let chunk = self.group;
        let mut outs = vec![Out::default(); n];
        // One group: every sub-env begins its step (or parks, to reset after
        // it), the group's shared world steps once, every sub-env completes
        // its step (or resets). Without a shared world `begin` ran the
        // physics already.
        let work = |((c, ((slots, obs), outs)), world): (Share, &Option<SharedPhysics>)| {
            for (j, (slot, out)) in slots.iter_mut().zip(outs.iter_mut()).enumerate() {
                match begin(slot, c * chunk + j)? {
                    Some(r) => out.reward = r,
                    None => {
                        out.resets = true;
                        if let Some(w) = world {
                            w.park(j);
                        }
                    }
                }
            }
            if let Some(w) = world {
                w.step();
            }
            for (j, ((slot, y), out)) in slots
                .iter_mut()
                .zip(obs.chunks_mut(k))
                .zip(outs.iter_mut())
                .enumerate()
            {
                *out = if out.resets {
                    start(slot);
                    Out::default()
                } else {
                    let st = slot.env.complete(out.reward);
                    slot.finish(Ok(st), c * chunk + j)?
                };
                y.copy_from_slice(slot.env.obs());
            }
            Ok::<(), VecEnvError>(())
        };
        let started = std::time::Instant::now();
        let mut parts = self
            .slots
            .chunks_mut(chunk)
            .zip(self.obs.chunks_mut(chunk * k))
            .zip(outs.chunks_mut(chunk))
            .enumerate()
            .zip(&self.worlds);
        let first = parts.next().expect("at least one sub-env");
        let result = match (&self.pool, parallel) {
            (Some(pool), true) => {
                let pending = AtomicUsize::new(parts.len());
                let errors: Mutex<Vec<(usize, VecEnvError)>> = Mutex::new(Vec::new());
                pool.in_place_scope(|s| {
                    for part in parts {
                        let (pending, errors, work) = (&pending, &errors, &work);
                        s.spawn(move |_| {
                            let _done = Done(pending);
                            let c = (part.0).0;
                            if let Err(e) = work(part) {
                                lock(errors).push((c, e));
                            }
                        });
                    }
                    let mine = work(first);
                    let mut spins = 0u32;
                    while pending.load(Ordering::Acquire) != 0 {
                        spins += 1;
                        if spins < 1 << 14 {
                            std::hint::spin_loop();
                        } else {
                            std::thread::yield_now();
                        }
                    }
                    // The lowest chunk's error, whichever thread finished first.
                    let mut errs = std::mem::take(&mut *lock(&errors));
                    errs.sort_by_key(|(c, _)| *c);
                    mine.and(errs.into_iter().next().map_or(Ok(()), |(_, e)| Err(e)))
                })
            }
            _ => std::iter::once(first).chain(parts).try_for_each(work),
        };
        // Each thread stepped about `chunk` sub-envs in the elapsed time (the
        // calling thread alone: all of them).
        let per_thread = if parallel { chunk } else { n };
        let per_env = started.elapsed().as_nanos() as f64 / per_thread as f64;
        self.ns_per_env = 0.8 * self.ns_per_env + 0.2 * per_env;
        result?;
        for (i, o) in outs.iter().enumerate() {
            self.rewards[i] = o.reward;
            self.terminated[i] = o.terminated;
            self.truncated[i] = o.truncated;
            self.diverged[i] = o.diverged;
        }
        Ok(())
    }
}

/// A batch is shared across threads only if stepping it alone would take
/// longer than this: below it, handing work to another thread costs more than
/// it saves.
const PARALLEL_MIN_NS: f64 = 40_000.0;

/// Counts a worker's chunk as done when dropped, also if the chunk panicked,
/// so the spinning caller never waits for a chunk that will not finish.
struct Done<'a>(&'a AtomicUsize);
impl Drop for Done<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Release);
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Starts the slot's next episode of its current seeding.
fn start(slot: &mut Slot) {
    slot.env.reset(episode_seed(slot.base_seed, slot.episodes));
    slot.episodes += 1;
    slot.ended = false;
    slot.history.clear();
}

#[cfg(test)]
mod tests;
