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

use crate::noise::NoiseConfig;
use crate::plant::spec::SuccessRule;
use crate::plant::{Backend, Env, PlantSpec};
use crate::policy::{self, Policy};
use crate::rng;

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
    /// Per-episode returns, in episode order.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub returns: Vec<f64>,
    /// Per-episode lengths.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub lengths: Vec<usize>,
}

/// Seed of evaluation episode `e` at noise index `j` for evaluation seed `seed`.
pub fn eval_episode_seed(seed: u64, sigma_index: usize, e: usize) -> u64 {
    rng::mix(
        rng::fnv1a(b"eval")
            ^ rng::mix(seed.wrapping_add(rng::mix(sigma_index as u64 + 1)))
            ^ e as u64,
    )
}

/// Per-step hook for recordings: (episode, env, action, probs, readout, reward).
pub type StepHook<'a> =
    &'a mut dyn FnMut(usize, &mut Env, Option<usize>, &[f64], Option<&[f64]>, f64);

/// Outcome of one evaluation episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalEpisode {
    /// Undiscounted return.
    pub ret: f64,
    /// Steps taken.
    pub length: usize,
    /// Ended by a termination condition (a failure, for the success rate).
    pub terminated: bool,
    /// Ended by the horizon.
    pub truncated: bool,
    /// Ended because the state diverged (NaN/inf).
    pub diverged: bool,
}

/// Runs evaluation episode `e` of (`seed`, `sigma_index`) on `env`.
///
/// Every random draw comes from streams derived from the episode's seed, so
/// running one episode alone reproduces exactly the episode [`evaluate`] ran
/// at that index: recordings re-run the best, worst and median episode this way.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_episode(
    policy: &mut dyn Policy,
    env: &mut Env,
    seed: u64,
    sigma_index: usize,
    e: usize,
    greedy: bool,
    mut hook: Option<StepHook>,
) -> anyhow::Result<EvalEpisode> {
    let k = env.num_actions();
    let mut logits = vec![0.0; k];
    let mut probs = vec![0.0; k];
    let s = eval_episode_seed(seed, sigma_index, e);
    let mut act_rng = rng::stream(s, "eval-actions");
    let mut readout_rng = rng::stream(s, "eval-readout");
    let mut o = env.reset(s);
    if let Some(h) = hook.as_mut() {
        h(e, env, None, &[], None, 0.0);
    }
    let (mut ret, mut length) = (0.0, 0usize);
    loop {
        policy.logits(&o, Some(&mut readout_rng), &mut logits);
        policy::softmax(&logits, &mut probs);
        let a = if greedy {
            policy::argmax(&probs)
        } else {
            rng::categorical(&mut act_rng, &probs)
        };
        let st = env.step(a)?;
        ret += st.reward;
        length += 1;
        if let Some(h) = hook.as_mut() {
            h(e, env, Some(a), &probs, policy.last_readout(), st.reward);
        }
        o = st.obs;
        if st.terminated || st.truncated {
            return Ok(EvalEpisode {
                ret,
                length,
                terminated: st.terminated,
                truncated: st.truncated,
                diverged: st.diverged,
            });
        }
    }
}

/// Runs M rollouts of `policy` at one σ.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    policy: &mut dyn Policy,
    spec: &Arc<PlantSpec>,
    backend: Backend,
    base_noise: &NoiseConfig,
    sigma: f64,
    sigma_index: usize,
    episodes: usize,
    seed: u64,
    greedy: bool,
    mut hook: Option<StepHook>,
) -> anyhow::Result<EvalSummary> {
    if episodes == 0 {
        anyhow::bail!("evaluation needs at least 1 episode");
    }
    let noise = NoiseConfig {
        sigma,
        ..base_noise.clone()
    };
    let mut env = Env::new(spec.clone(), backend, &noise)?;
    let mut returns = Vec::with_capacity(episodes);
    let mut lengths = Vec::with_capacity(episodes);
    let mut successes = 0usize;
    for e in 0..episodes {
        let h: Option<StepHook> = match hook.as_mut() {
            Some(h) => Some(&mut **h),
            None => None,
        };
        let r = evaluate_episode(policy, &mut env, seed, sigma_index, e, greedy, h)?;
        let ok = match spec.model().success {
            SuccessRule::Survive => !r.terminated,
            SuccessRule::Reach => r.terminated && !r.diverged,
        };
        if ok {
            successes += 1;
        }
        returns.push(r.ret);
        lengths.push(r.length);
    }
    let (mean_return, std_return) = crate::rollout::mean_std(&returns);
    let mean_length = lengths.iter().sum::<usize>() as f64 / episodes as f64;
    Ok(EvalSummary {
        sigma,
        episodes,
        mean_return,
        std_return,
        success_rate: successes as f64 / episodes as f64,
        mean_length,
        greedy,
        returns,
        lengths,
    })
}

/// Parses a σ list like `0,0.02,0.05,0.1`, rejecting negative or non-finite values.
pub fn parse_sigmas(s: &str) -> anyhow::Result<Vec<f64>> {
    let v = crate::noise::parse_list(s, "--noise")?;
    for x in &v {
        if !(x.is_finite() && *x >= 0.0) {
            anyhow::bail!("--noise: σ must be finite and ≥ 0, got {x}");
        }
    }
    Ok(v)
}
