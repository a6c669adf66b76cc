//! The one episode engine: an [`Env`], an [`Actor`] and an [`Observer`].
//!
//! ```text
//! reset(seed | x₀) ──► y₀ ──► actor.act(y, t) ──► env.step(a) ──► observer.on_step(…) ──► y ─┐
//!                        ▲                                                                   │
//!                        └───────────────────── until terminated or truncated ◄──────────────┘
//! ```
//!
//! Training, evaluation, `rollout` and recordings all run episodes through
//! [`run_episode`] (evaluation, for speed, runs the same steps for many
//! episodes in lock-step: `eval::evaluate_batched`, tested to give exactly
//! what this engine gives); what differs between them is only who acts (a sampling
//! policy that keeps its activations for the update, a greedy policy, a random
//! or scripted controller) and who watches (the trainer's reward buffer, the
//! recorder, the CSV dump). A new kind of agent is one [`Actor`]; a new kind of
//! output is one [`Observer`].
//!
//! The engine draws no random numbers itself: every draw belongs to the env's
//! streams (seeded by the start) or to the actor's, so an episode is a pure
//! function of its start, its actor's state and the plant.

mod actors;
mod dump;

pub use actors::{
    ConstantActor, PolicyActor, PolicyDraws, RandomActor, ReadoutStream, ScriptedActor, check_obs,
};
pub use dump::Dump;

use crate::plant::Env;
use crate::rng;

/// Anything that maps an observation to an action: a trained policy, a fixed
/// controller, a script.
///
/// On a plant with discrete actions the engine calls [`Actor::act`]; on a
/// continuous one (`[action_space]`) it calls [`Actor::act_levels`].
pub trait Actor {
    /// The action index for observation `obs` at step `t` of the episode (t = 0 after reset).
    fn act(&mut self, obs: &[f64], t: usize) -> anyhow::Result<usize>;
    /// The continuous command (one value per actuator, before the env clips it
    /// to the plant's bounds) for `obs` at step `t`, into `command`. Actors
    /// that only choose among discrete actions refuse.
    fn act_levels(&mut self, obs: &[f64], t: usize, command: &mut [f64]) -> anyhow::Result<()> {
        let _ = (obs, t, command);
        anyhow::bail!(
            "this controller chooses among discrete actions, but the plant's actions are continuous commands (an [action_space] box)"
        )
    }
    /// Called once at the start of every episode, before the first action:
    /// an actor with memory (a PID's integrator) starts afresh.
    fn begin_episode(&mut self) {}
    /// π(·|s) behind the last action, for actors that have a distribution (else empty).
    fn probs(&self) -> &[f64] {
        &[]
    }
    /// The raw readout ⟨O⟩ behind the last action, for a VQC policy.
    fn readout(&self) -> Option<&[f64]> {
        None
    }
}

/// What an observer sees after every step.
#[derive(Debug, Clone, Copy)]
pub struct StepView<'a> {
    /// Steps taken so far in the episode (1 after the first step).
    pub t: usize,
    /// The action the actor chose (0 on a continuous plant; see `command`).
    pub action: usize,
    /// The continuous command the actor chose, before clipping (empty on a discrete plant).
    pub command: &'a [f64],
    /// π(·|s) behind it (empty for actors without a distribution).
    pub probs: &'a [f64],
    /// A VQC's raw readout behind it.
    pub readout: Option<&'a [f64]>,
    /// Reward r_t.
    pub reward: f64,
    /// The episode ended by a termination condition (or divergence).
    pub terminated: bool,
    /// The episode reached the horizon.
    pub truncated: bool,
    /// The state became non-finite and the env ended the episode.
    pub diverged: bool,
    /// The step broke a safety constraint of the plant.
    pub violated: bool,
}

impl StepView<'_> {
    /// The action as one number for plots: the index on a discrete plant,
    /// the command on a one-actuator continuous plant, NaN on a
    /// multi-actuator one (its commands are the `actuator/<name>` series).
    pub fn action_value(&self) -> f64 {
        match self.command {
            [] => self.action as f64,
            [u] => *u,
            _ => f64::NAN,
        }
    }
}

/// Sees every episode's reset, steps and end (the trainer's buffer, a recorder,
/// a CSV dump, statistics). Observers only read; they never draw random numbers,
/// so adding one never changes a result.
pub trait Observer {
    /// After the reset: `env.obs()` is y₀.
    fn on_reset(&mut self, _env: &mut Env) {}
    /// After every step: `env.obs()` is the new observation, `env.true_state()` the new state.
    fn on_step(&mut self, _env: &mut Env, _step: &StepView) {}
    /// When the episode has ended.
    fn on_end(&mut self, _env: &mut Env, _episode: &Episode) {}
}

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {}

impl<O: Observer + ?Sized> Observer for &mut O {
    fn on_reset(&mut self, env: &mut Env) {
        (**self).on_reset(env)
    }
    fn on_step(&mut self, env: &mut Env, step: &StepView) {
        (**self).on_step(env, step)
    }
    fn on_end(&mut self, env: &mut Env, episode: &Episode) {
        (**self).on_end(env, episode)
    }
}

impl<O: Observer> Observer for Option<O> {
    fn on_reset(&mut self, env: &mut Env) {
        if let Some(o) = self {
            o.on_reset(env)
        }
    }
    fn on_step(&mut self, env: &mut Env, step: &StepView) {
        if let Some(o) = self {
            o.on_step(env, step)
        }
    }
    fn on_end(&mut self, env: &mut Env, episode: &Episode) {
        if let Some(o) = self {
            o.on_end(env, episode)
        }
    }
}

/// Two observers, called in order.
impl<A: Observer, B: Observer> Observer for (A, B) {
    fn on_reset(&mut self, env: &mut Env) {
        self.0.on_reset(env);
        self.1.on_reset(env);
    }
    fn on_step(&mut self, env: &mut Env, step: &StepView) {
        self.0.on_step(env, step);
        self.1.on_step(env, step);
    }
    fn on_end(&mut self, env: &mut Env, episode: &Episode) {
        self.0.on_end(env, episode);
        self.1.on_end(env, episode);
    }
}

/// How an episode starts.
#[derive(Debug, Clone, Copy)]
pub enum Start<'a> {
    /// x₀ drawn from the plant's start distribution; every env stream derived from the seed.
    Seed(u64),
    /// x₀ given; the env's noise streams still derived from the seed.
    State(&'a [f64], u64),
}

/// The outcome of one episode (`Default`: an episode not yet stepped).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Episode {
    /// Undiscounted return Σ r_t.
    pub ret: f64,
    /// Steps taken.
    pub length: usize,
    /// Ended by a termination condition (or divergence).
    pub terminated: bool,
    /// Ended by the horizon.
    pub truncated: bool,
    /// Ended because the state became non-finite.
    pub diverged: bool,
    /// Steps that broke a safety constraint of the plant.
    pub violations: usize,
}

/// Runs one episode of `actor` on `env` from `start`, showing every step to `observer`.
pub fn run_episode(
    env: &mut Env,
    actor: &mut dyn Actor,
    start: Start,
    observer: &mut dyn Observer,
) -> anyhow::Result<Episode> {
    let mut obs = match start {
        Start::Seed(seed) => env.reset(seed),
        Start::State(x0, seed) => env.reset_to(x0, seed)?,
    };
    observer.on_reset(env);
    actor.begin_episode();
    let mut ep = Episode::default();
    // Allocated per episode, not per step; empty on a discrete plant.
    let mut command = vec![0.0; env.spec().action_box().map_or(0, |b| b.low.len())];
    let continuous = !command.is_empty();
    loop {
        let (action, st) = if continuous {
            actor.act_levels(&obs, ep.length, &mut command)?;
            (0, env.advance_levels(&command)?)
        } else {
            let action = actor.act(&obs, ep.length)?;
            (action, env.advance(action)?)
        };
        ep.ret += st.reward;
        ep.length += 1;
        ep.violations += usize::from(st.violated);
        observer.on_step(
            env,
            &StepView {
                t: ep.length,
                action,
                command: &command,
                probs: actor.probs(),
                readout: actor.readout(),
                reward: st.reward,
                terminated: st.terminated,
                truncated: st.truncated,
                diverged: st.diverged,
                violated: st.violated,
            },
        );
        obs.copy_from_slice(env.obs());
        if st.terminated || st.truncated {
            ep.terminated = st.terminated;
            ep.truncated = st.truncated;
            ep.diverged = st.diverged;
            observer.on_end(env, &ep);
            return Ok(ep);
        }
    }
}

/// The seed of episode `episode` of a run seeded with `seed` (rollouts; training
/// and evaluation derive theirs from it with their own stream names).
pub fn episode_seed(seed: u64, episode: u64) -> u64 {
    rng::mix(rng::mix(seed) ^ episode)
}

/// Mean and (population) standard deviation; NaN for an empty list.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}
