//! The evaluation protocol (paper III-E): for each observation-noise level σ,
//! M rollouts of a fixed policy with ε ~ N(0, σ²I) on the observations; mean
//! ± std of the episodic return, success rate (fraction of episodes reaching
//! the horizon without termination) and mean episode length.
//!
//! Actions are sampled from π by default (`greedy` takes the argmax); every
//! table says which. Evaluation episodes use seeds from the `eval` stream,
//! disjoint from the training episodes' `train-episode` stream.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::episode::{
    Episode, NoObserver, Observer, PolicyActor, ReadoutStream, Start, mean_std, run_episode,
};
use crate::noise::NoiseConfig;
use crate::plant::spec::SuccessRule;
use crate::plant::{Backend, Env, EnvBatch, PlantSpec};
use crate::policy::Inference;
use crate::policy::quantum::GateNoise;
use crate::rng;

mod lockstep;

/// Aggregate of M evaluation rollouts at one σ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// Observation-noise σ.
    pub sigma: f64,
    /// Number of rollouts M.
    pub episodes: usize,
    /// Mean episodic return.
    pub mean_return: f64,
    /// Standard deviation of the episodic return (population).
    pub std_return: f64,
    /// Fraction of successful episodes: reached the horizon without terminating,
    /// or, for plants with `success = "reach"`, reached the goal.
    pub success_rate: f64,
    /// Mean episode length in steps.
    pub mean_length: f64,
    /// Whether actions were the argmax (true) or sampled (false).
    pub greedy: bool,
    /// Label of the hardware-noise level the VQC ran under (empty: the
    /// policy's own setting; see [`EvalSetup::hardware`]).
    #[serde(skip_serializing_if = "String::is_empty", default)]
    pub gate_noise: String,
    /// Label of the challenge evaluated under (a difficulty level, a fault or
    /// perturbation set of a matrix's `eval_challenges`); empty: none.
    #[serde(skip_serializing_if = "String::is_empty", default)]
    pub challenge: String,
    /// Fraction of all evaluation steps that broke a safety constraint of the plant.
    #[serde(default)]
    pub violation_rate: f64,
    /// Episodes with at least one step that broke a constraint.
    #[serde(default)]
    pub episodes_with_violation: usize,
    /// Episodes that diverged: the state or an observation stopped being a
    /// finite number (the physics or a noise or fault overflowed), which ends
    /// the episode with the return it had. Not a result to trust.
    #[serde(skip_serializing_if = "is_zero", default)]
    pub diverged: usize,
    /// Per-episode returns, in episode order.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub returns: Vec<f64>,
    /// Per-episode lengths.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub lengths: Vec<usize>,
    /// Per-episode steps that broke a constraint.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub violations: Vec<usize>,
}

/// Seed of evaluation episode `e` at noise index `j` for evaluation seed `seed`.
pub fn eval_episode_seed(seed: u64, sigma_index: usize, e: usize) -> u64 {
    rng::mix(
        rng::fnv1a(b"eval")
            ^ rng::mix(seed.wrapping_add(rng::mix(sigma_index as u64 + 1)))
            ^ e as u64,
    )
}

/// One evaluation condition: a plant and backend, the noise and faults at σ
/// (index `sigma_index` of the sweep), the evaluation seed and the action mode.
#[derive(Debug, Clone)]
pub struct EvalSetup {
    /// The plant.
    pub spec: Arc<PlantSpec>,
    /// The dynamics backend.
    pub backend: Backend,
    /// Process/measurement noise and faults besides σ.
    pub base_noise: NoiseConfig,
    /// Observation-noise σ.
    pub sigma: f64,
    /// Index of σ in its sweep (part of every episode's seed).
    pub sigma_index: usize,
    /// The evaluation seed.
    pub seed: u64,
    /// Argmax actions instead of sampled ones.
    pub greedy: bool,
    /// Hardware noise to run a VQC policy under (`None`: as it is).
    pub hardware: Option<HardwareLevel>,
    /// The label of the challenge in `base_noise` (result files name it); empty: none.
    pub challenge: String,
}

/// One level of a hardware-noise sweep: the rates a VQC's circuit runs under
/// and the label that names them in result files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HardwareLevel {
    /// How result files and tables name this level (a device name, or the
    /// non-zero rates, e.g. `p2=0.01 readout=0.02`).
    pub label: String,
    /// The rates.
    pub noise: GateNoise,
}

impl HardwareLevel {
    /// A level named by its non-zero rates (`noiseless` when there are none).
    pub fn from_rates(noise: GateNoise) -> Self {
        HardwareLevel {
            label: compact_label(&noise),
            noise,
        }
    }
}

/// `p2=0.01 readout=0.02`: the non-zero fields of a noise model in its
/// inline-table order, or `noiseless`.
pub fn compact_label(noise: &GateNoise) -> String {
    let text = noise.to_string();
    let parts: Vec<String> = text
        .trim_matches(|c| c == '{' || c == '}')
        .split(',')
        .filter_map(|kv| {
            let (k, v) = kv.split_once('=')?;
            let v = v.trim();
            (v.parse::<f64>().ok() != Some(0.0)).then(|| format!("{}={v}", k.trim()))
        })
        .collect();
    if parts.is_empty() {
        "noiseless".into()
    } else {
        parts.join(" ")
    }
}

impl EvalSetup {
    /// The env of this condition: `base_noise` with σ set.
    pub fn env(&self) -> anyhow::Result<Env> {
        let noise = NoiseConfig {
            sigma: self.sigma,
            ..self.base_noise.clone()
        };
        Env::new(self.spec.clone(), self.backend, &noise)
    }

    /// Seed of evaluation episode `e`.
    pub fn episode_seed(&self, e: usize) -> u64 {
        eval_episode_seed(self.seed, self.sigma_index, e)
    }
}

/// Runs evaluation episode `e` of `setup` on `env` (made by [`EvalSetup::env`]),
/// showing its steps to `observer`.
///
/// Every random draw comes from streams derived from the episode's seed, so
/// running one episode alone reproduces exactly the episode [`evaluate`] ran
/// at that index: recordings re-run the best, worst and median episode this way.
pub fn evaluate_episode(
    policy: &mut dyn Inference,
    env: &mut Env,
    setup: &EvalSetup,
    e: usize,
    observer: &mut dyn Observer,
) -> anyhow::Result<Episode> {
    if let Some(h) = &setup.hardware {
        policy.set_gate_noise(h.noise)?;
    }
    let s = setup.episode_seed(e);
    let mut actor = PolicyActor::new(
        policy,
        rng::stream(s, "eval-actions"),
        ReadoutStream::Own(rng::stream(s, "eval-readout")),
        setup.greedy,
    );
    run_episode(env, &mut actor, Start::Seed(s), observer)
}

/// Whether an episode counts as a success under the plant's rule.
pub fn is_success(rule: SuccessRule, ep: &Episode) -> bool {
    match rule {
        SuccessRule::Survive => !ep.terminated,
        SuccessRule::Reach => ep.terminated && !ep.diverged,
    }
}

/// How many evaluation episodes [`evaluate`] runs in lock-step: enough that
/// a shared rapier world's fixed per-step cost is spread thin (CartPole: 3.8 µs
/// per plant-step alone, 2.1 µs at 16), few enough that the last, shorter
/// round of an evaluation wastes little.
pub const EVAL_BATCH: usize = 16;

/// Most evaluation episodes per condition: per-episode results are kept (for
/// the IQM, profiles and recordings), so the count sizes allocations. The
/// shipped studies use ≤ 500; ten million is already days of compute.
pub const MAX_EVAL_EPISODES: usize = 10_000_000;

/// Runs M = `episodes` rollouts of `policy` under `setup`, [`EVAL_BATCH`] at a time in lock-step.
pub fn evaluate(
    policy: &mut dyn Inference,
    setup: &EvalSetup,
    episodes: usize,
) -> anyhow::Result<EvalSummary> {
    evaluate_batched(policy, setup, episodes, EVAL_BATCH)
}

/// [`evaluate`] with `batch` episodes in lock-step (1: one after another).
///
/// Every episode draws from its own seeded streams and runs on its own copy
/// of the plant, so the summary is bit-for-bit the same for every `batch`.
/// A policy that keeps state within an episode (a PID) runs one episode at a
/// time, and so does every plant whose copies cannot share a rapier world.
pub fn evaluate_batched(
    policy: &mut dyn Inference,
    setup: &EvalSetup,
    episodes: usize,
    batch: usize,
) -> anyhow::Result<EvalSummary> {
    if episodes == 0 {
        anyhow::bail!("evaluation needs at least 1 episode (`episodes` = 0)");
    }
    if episodes > MAX_EVAL_EPISODES {
        anyhow::bail!("evaluation episodes must be at most {MAX_EVAL_EPISODES}, got {episodes}");
    }
    let batch = if policy.keeps_episode_state() {
        1
    } else {
        batch.clamp(1, episodes)
    };
    // Lock-step pays only where the plants share a world: elsewhere (contact
    // plants, model mismatch, the reference backend) it measured ~5% slower
    // than one episode at a time, with the same results.
    let shared = if batch > 1 {
        Some(lockstep::envs(setup, batch)?).filter(EnvBatch::is_shared)
    } else {
        None
    };
    let runs = match shared {
        Some(envs) => lockstep::run(policy, setup, episodes, envs)?,
        None => {
            let mut env = setup.env()?;
            (0..episodes)
                .map(|e| evaluate_episode(policy, &mut env, setup, e, &mut NoObserver))
                .collect::<anyhow::Result<Vec<_>>>()?
        }
    };
    let mut returns = Vec::with_capacity(episodes);
    let mut lengths = Vec::with_capacity(episodes);
    let mut violations = Vec::with_capacity(episodes);
    let mut successes = 0usize;
    let diverged = runs.iter().filter(|r| r.diverged).count();
    for r in &runs {
        if is_success(setup.spec.model().success, r) {
            successes += 1;
        }
        returns.push(r.ret);
        lengths.push(r.length);
        violations.push(r.violations);
    }
    let (mean_return, std_return) = mean_std(&returns);
    let steps = lengths.iter().sum::<usize>();
    let mean_length = steps as f64 / episodes as f64;
    let violation_rate = violations.iter().sum::<usize>() as f64 / steps.max(1) as f64;
    Ok(EvalSummary {
        diverged,
        sigma: setup.sigma,
        episodes,
        mean_return,
        std_return,
        success_rate: successes as f64 / episodes as f64,
        mean_length,
        greedy: setup.greedy,
        gate_noise: setup
            .hardware
            .as_ref()
            .map_or_else(String::new, |h| h.label.clone()),
        challenge: setup.challenge.clone(),
        violation_rate,
        episodes_with_violation: violations.iter().filter(|v| **v > 0).count(),
        returns,
        lengths,
        violations,
    })
}

/// Parses a σ list like `0,0.02,0.05,0.1`, rejecting negative or non-finite values.
pub fn parse_sigmas(s: &str) -> anyhow::Result<Vec<f64>> {
    let v = crate::noise::parse_list(s, "sigma")?;
    for x in &v {
        if !(x.is_finite() && *x >= 0.0) {
            anyhow::bail!("sigma: σ must be finite and ≥ 0, got {x}");
        }
    }
    Ok(v)
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}
