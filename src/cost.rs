//! What an environment step costs, by itself and inside training: the
//! measurements behind `cpsbench bench`.
//!
//! The plant's own step is timed with uniformly random actions through
//! [`Env::advance`] (resets included, as in training). A training run is timed
//! whole, through [`crate::train::train`], and divided by its environment
//! steps; the difference between the two is what the learner (policy forward
//! and backward, the critic, sampling, the update) adds per step. Both run in
//! this process, one after the other, so their ratio is meaningful even on a
//! noisy machine where absolute figures are not. [`batched_plant_step`] is
//! the plant's step with envs in lock-step, as batched evaluation and the
//! vector env run it.

use std::sync::Arc;
use std::time::Instant;

use crate::episode::{Actor, NoObserver, RandomActor, Start, run_episode};
use crate::noise::NoiseConfig;
use crate::plant::{Backend, Env, EnvBatch, PlantSpec};
use crate::rng;
use crate::train::{self, TrainConfig, resolve};

/// The cost of a plant's own step.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StepCost {
    /// Microseconds per environment step (random actions, resets included).
    pub us_per_step: f64,
    /// Steps timed.
    pub steps: usize,
}

/// Times at least `min_steps` steps of uniformly random actions on `spec`
/// (whole episodes, seeds 0, 1, …).
pub fn plant_step(
    spec: &Arc<PlantSpec>,
    backend: Backend,
    min_steps: usize,
) -> anyhow::Result<StepCost> {
    let mut env = Env::new(spec.clone(), backend, &NoiseConfig::default())?;
    // One warm-up episode: first-touch allocations and caches.
    let mut actor = RandomActor::for_plant(rng::stream(0, "bench-actions"), spec);
    run_episode(&mut env, &mut actor, Start::Seed(0), &mut NoObserver)?;
    let t0 = Instant::now();
    let mut steps = 0;
    let mut seed = 1;
    while steps < min_steps.max(1) {
        steps += run_episode(&mut env, &mut actor, Start::Seed(seed), &mut NoObserver)?.length;
        seed += 1;
    }
    Ok(StepCost {
        us_per_step: t0.elapsed().as_secs_f64() * 1e6 / steps as f64,
        steps,
    })
}

/// Envs per batch in [`batched_plant_step`]: [`crate::eval::EVAL_BATCH`], what evaluation runs.
pub const BATCH: usize = crate::eval::EVAL_BATCH;

/// Like [`plant_step`], with `batch` envs stepped in lock-step (their plants
/// in one shared rapier world when the plant allows it; see
/// [`crate::plant::EnvBatch`]): the cost per env step that batched evaluation
/// and the vector env pay. Each env resets (seeds 1, 2, …) when its episode
/// ends; at least `min_steps` env steps are timed, after one warm-up episode per env.
pub fn batched_plant_step(
    spec: &Arc<PlantSpec>,
    backend: Backend,
    min_steps: usize,
    batch: usize,
) -> anyhow::Result<StepCost> {
    let n = batch.max(1);
    let mut envs = EnvBatch::new(spec.clone(), backend, &NoiseConfig::default(), n)?;
    let mut actors: Vec<RandomActor> = (0..n)
        .map(|k| RandomActor::for_plant(rng::stream(k as u64, "bench-actions"), spec))
        .collect();
    let width = spec.action_box().map_or(0, |b| b.low.len());
    let mut command = vec![0.0; width];
    let mut rewards = vec![0.0; n];
    let mut obs = vec![Vec::new(); n];
    let mut seed = 0;
    for (k, o) in obs.iter_mut().enumerate() {
        *o = envs.env_mut(k).reset(seed);
        seed += 1;
    }
    let mut ended = 0;
    let mut steps = 0;
    let mut t0 = Instant::now();
    // The first `n` episode ends are the warm-up; the clock restarts after them.
    while ended < n || steps < min_steps.max(1) {
        for (k, (a, r)) in actors.iter_mut().zip(&mut rewards).enumerate() {
            let t = envs.env(k).t();
            *r = if width > 0 {
                a.act_levels(&obs[k], t, &mut command)?;
                envs.begin_levels(k, &command)?
            } else {
                let action = a.act(&obs[k], t)?;
                envs.begin(k, action)?
            };
        }
        envs.step_physics();
        for (k, r) in rewards.iter().enumerate() {
            let o = envs.complete(k, *r);
            if ended >= n {
                steps += 1;
            }
            if o.terminated || o.truncated {
                ended += 1;
                if ended == n {
                    t0 = Instant::now();
                    steps = 0;
                }
                obs[k] = envs.env_mut(k).reset(seed);
                seed += 1;
            } else {
                obs[k].copy_from_slice(envs.env(k).obs());
            }
        }
    }
    Ok(StepCost {
        us_per_step: t0.elapsed().as_secs_f64() * 1e6 / steps as f64,
        steps,
    })
}

/// The cost of a step inside a training run of one agent.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainCost {
    /// Agent preset.
    pub agent: String,
    /// Microseconds per environment step of the whole training run.
    pub us_per_step: f64,
    /// Environment steps the run took.
    pub env_steps: usize,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
}

/// The training configuration of preset `agent` on `spec`, resolved as a
/// matrix cell resolves it (built-in defaults < the plant's `[defaults.train]`
/// < the preset), with `episodes`, `backend` and seed 0.
pub fn preset_config(
    spec: &PlantSpec,
    agent: &str,
    episodes: usize,
    backend: Backend,
) -> anyhow::Result<TrainConfig> {
    let mut layers: Vec<resolve::Layer> =
        resolve::Layer::plant_defaults(spec).into_iter().collect();
    layers.push(resolve::preset_layer(agent)?);
    let mut cfg = resolve::resolve(&layers)?.config;
    cfg.episodes = episodes;
    cfg.backend = backend;
    cfg.seed = 0;
    cfg.validate()?;
    // What only the plant can refuse (a readout that needs 2 actions, say).
    train::build_policy(&cfg, spec, &mut rng::stream(0, "bench-check"))?;
    Ok(cfg)
}

/// Trains preset `agent` on `spec` for `episodes` episodes and times it.
pub fn train_step(
    spec: &Arc<PlantSpec>,
    backend: Backend,
    agent: &str,
    episodes: usize,
) -> anyhow::Result<TrainCost> {
    let cfg = preset_config(spec, agent, episodes, backend)?;
    let out = train::train(
        &cfg,
        spec.clone(),
        &NoiseConfig::default(),
        &mut train::Quiet,
    )?;
    Ok(TrainCost {
        agent: agent.to_string(),
        us_per_step: out.seconds * 1e6 / out.env_steps.max(1) as f64,
        env_steps: out.env_steps,
        seconds: out.seconds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn costs_are_positive_and_count_real_steps() {
        let spec = Arc::new(crate::plant::spec::resolve("cartpole").unwrap());
        let s = plant_step(&spec, Backend::Reference, 200).unwrap();
        assert!(s.steps >= 200 && s.us_per_step > 0.0, "{s:?}");
        let t = train_step(&spec, Backend::Reference, "mlp-64", 3).unwrap();
        assert!(t.env_steps >= 3 && t.us_per_step > 0.0, "{t:?}");
        // The preset's own options survive the resolution.
        let c = preset_config(&spec, "vqc-paper", 7, Backend::Rapier).unwrap();
        assert_eq!((c.episodes, c.layers), (7, 3));
        assert!(preset_config(&spec, "no-such-agent", 1, Backend::Rapier).is_err());
    }
}
