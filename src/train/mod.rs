//! REINFORCE with baseline, entropy bonus, L2, gradient clipping, Adam and an
//! exponentially decaying learning rate (paper eq. 12-15, Algorithm 1).
//!
//! One update, read top to bottom in [`train`]:
//! 1. collect `batch_episodes` episodes with aₜ ~ π(·|sₜ) (observation noise σ applied),
//!    each run by the one episode engine ([`crate::episode::run_episode`]) with a
//!    [`SamplingActor`] that keeps the policy's activations for step 4;
//! 2. returns Gₜ = Σₖ γ^{k−t} rₖ;
//! 3. advantages Aₜ = Gₜ − bₜ with bₜ = 0 (`none`), the mean of every Gₜ in the
//!    batch (`mean`, a scalar per update; with one episode per update this is the
//!    per-episode mean), or a learned value V(sₜ) (`value`); optionally
//!    normalised to zero mean / unit std over the batch;
//! 4. loss L = (1/N) Σₙ Σₜ [−Aₜ log π(aₜ|sₜ) − β H(π(·|sₜ))] + λ‖θ‖²;
//! 5. clip ‖∇L‖ to τ, take an Adam step at lr·decay^episode.
//!
//! Everything is a pure function of the [`TrainConfig`] and its seed: every
//! random draw comes from a named stream derived from the seed.
//!
//! Submodules: [`config`] (the options and their defaults), [`resolve`] (layering
//! them with provenance), [`files`] (what a run writes).

mod adam;
pub mod config;
pub mod files;
pub mod resolve;

pub use adam::Adam;
pub use config::{AgentKind, Baseline, ConfigError, TrainConfig, build_policy};
pub use files::{ParamCounts, RunConfig, reward_log_csv, run_dir, save_run};

use std::sync::Arc;
use std::time::Instant;

use crate::episode::{self, Actor, Episode, Start, StepView};
use crate::noise::NoiseConfig;
use crate::plant::{Env, PlantSpec};
use crate::policy::mlp::Mlp;
use crate::policy::{self, Inference, Policy};
use crate::rng::{self, Rng};

/// One row of `reward_log.csv`: episode, return, length, the loss, gradient
/// norm and learning rate of its update, and the cumulative env steps.
pub use crate::results::RewardLogRow as EpisodeLog;

/// What a training run produced.
pub struct TrainOutcome {
    /// The trained policy.
    pub policy: Box<dyn Policy>,
    /// One row per episode.
    pub log: Vec<EpisodeLog>,
    /// Wall-clock seconds spent training (not part of any deterministic file).
    pub seconds: f64,
    /// Total environment steps.
    pub env_steps: usize,
    /// Trained parameters of the baseline (the value MLP of `baseline = "value"`;
    /// 0 for `none` and `mean`, which train nothing).
    pub baseline_params: usize,
}

/// Width of the value baseline's hidden layers (a d-64-64-1 MLP).
pub const VALUE_HIDDEN: usize = 64;

/// Trained parameters of the baseline `cfg` asks for on a plant with `obs_dim`
/// observations: the d-64-64-1 value MLP of `value`, nothing for `none`/`mean`.
pub fn baseline_params(baseline: Baseline, obs_dim: usize) -> usize {
    match baseline {
        Baseline::Value => {
            let (d, h) = (obs_dim, VALUE_HIDDEN);
            d * h + h + h * h + h + h + 1
        }
        Baseline::None | Baseline::Mean => 0,
    }
}

/// What a training run shows the outside: progress bars, recordings.
pub trait TrainObserver {
    /// Called after every episode's update with its log row.
    fn episode_done(&mut self, _row: &EpisodeLog) {}
    /// A step observer for training episode `e`, if this observer wants to see
    /// its steps (a recorder picks a few episodes); `None` skips them cheaply.
    fn episode_observer(&mut self, _e: usize) -> Option<&mut dyn episode::Observer> {
        None
    }
}

/// A training observer that does nothing.
pub struct Quiet;
impl TrainObserver for Quiet {}

/// What the sampling actor keeps of an episode for the update.
#[derive(Default)]
struct Trajectory {
    obs: Vec<f64>,
    /// π(·|sₜ) as sampled from (including any readout noise), flattened.
    probs: Vec<f64>,
    /// The policy's per-step activation cache, flattened.
    cache: Vec<f64>,
    /// The action index per step (0 on a continuous plant: see `commands`).
    actions: Vec<usize>,
    /// Continuous plants: the sampled command uₜ per step, flattened (`probs`
    /// then holds the mean μ(sₜ) it was drawn around).
    commands: Vec<f64>,
}

impl Trajectory {
    /// Empties every buffer, keeping its capacity.
    fn clear(&mut self) {
        self.obs.clear();
        self.probs.clear();
        self.cache.clear();
        self.actions.clear();
        self.commands.clear();
    }
}

/// The training actor: aₜ ~ π(·|sₜ), keeping sₜ, π(·|sₜ), aₜ and the policy's
/// activations, so the update needs no second forward pass.
pub struct SamplingActor<'a> {
    policy: &'a mut dyn Policy,
    actions: &'a mut Rng,
    readout: &'a mut Rng,
    logits: Vec<f64>,
    probs: Vec<f64>,
    tr: Trajectory,
}

impl SamplingActor<'_> {
    /// The policy's output for `obs` into `self.logits`, keeping its activations.
    fn forward(&mut self, obs: &[f64]) {
        let c0 = self.tr.cache.len();
        self.tr.cache.resize(c0 + self.policy.cache_len(), 0.0);
        self.policy.logits_cached(
            obs,
            Some(&mut *self.readout),
            &mut self.logits,
            &mut self.tr.cache[c0..],
        );
    }
}

impl Actor for SamplingActor<'_> {
    fn act(&mut self, obs: &[f64], _t: usize) -> anyhow::Result<usize> {
        self.forward(obs);
        policy::softmax(&self.logits, &mut self.probs);
        let a = rng::categorical(self.actions, &self.probs);
        self.tr.obs.extend_from_slice(obs);
        self.tr.probs.extend_from_slice(&self.probs);
        self.tr.actions.push(a);
        Ok(a)
    }
    fn act_levels(&mut self, obs: &[f64], _t: usize, command: &mut [f64]) -> anyhow::Result<()> {
        // For a Gaussian policy the output is the mean μ(s).
        self.forward(obs);
        let log_std = self.policy.log_std().unwrap_or(&[]);
        for (i, u) in command.iter_mut().enumerate() {
            let sigma = log_std.get(i).map_or(0.0, |l| l.exp());
            *u = self.logits[i] + sigma * rng::normal(self.actions);
        }
        self.tr.obs.extend_from_slice(obs);
        self.tr.probs.extend_from_slice(&self.logits);
        self.tr.commands.extend_from_slice(command);
        self.tr.actions.push(0);
        Ok(())
    }
    fn probs(&self) -> &[f64] {
        &self.probs
    }
    fn readout(&self) -> Option<&[f64]> {
        self.policy.last_readout()
    }
}

/// The rewards of an episode, collected as it runs.
#[derive(Default)]
struct Rewards(Vec<f64>);

impl episode::Observer for Rewards {
    fn on_step(&mut self, _env: &mut Env, s: &StepView) {
        self.0.push(s.reward);
    }
}

/// One episode of a batch: what the actor kept and what the env paid.
#[derive(Default)]
struct Collected {
    tr: Trajectory,
    rewards: Vec<f64>,
}

/// Seed of training episode `e` (disjoint streams from evaluation, which uses "eval").
pub fn train_episode_seed(seed: u64, e: usize) -> u64 {
    rng::mix(rng::fnv1a(b"train-episode") ^ episode::episode_seed(seed, e as u64))
}

/// The learned value baseline V(s) and its optimiser, with the predictions and
/// activations of the current batch (the value update backpropagates from them).
struct ValueBaseline {
    net: Mlp,
    adam: Adam,
    pred: Vec<f64>,
    cache: Vec<f64>,
}

/// Trains a policy with REINFORCE according to `cfg`, and returns it with its log.
pub fn train(
    cfg: &TrainConfig,
    spec: Arc<PlantSpec>,
    extra_noise: &NoiseConfig,
    observer: &mut dyn TrainObserver,
) -> anyhow::Result<TrainOutcome> {
    cfg.validate()?;
    let noise = NoiseConfig {
        sigma: cfg.noise,
        ..extra_noise.clone()
    };
    let mut env = Env::new(spec.clone(), cfg.backend, &noise)?;
    let mut init_rng = rng::stream(cfg.seed, "policy-init");
    let mut policy = build_policy(cfg, &spec, &mut init_rng)?;
    let mut value = (cfg.baseline == Baseline::Value).then(|| {
        let net = Mlp::new(spec.obs_dim(), VALUE_HIDDEN, 1, &mut init_rng);
        let adam = Adam::new(net.num_params());
        ValueBaseline {
            net,
            adam,
            pred: Vec::new(),
            cache: Vec::new(),
        }
    });
    let mut act_rng = rng::stream(cfg.seed, "actions");
    let mut readout_rng = rng::stream(cfg.seed, "readout-noise");
    let mut adam = Adam::new(policy.num_params());
    let mut log = Vec::with_capacity(cfg.episodes);
    let start = Instant::now();
    let mut env_steps = 0usize;
    let mut e = 0usize;
    // Buffers of the last batch, refilled by the next: an episode's activation
    // cache is T × 2h floats (½ MB for a 500-step MLP-64 episode), and growing
    // it afresh every episode spent ~8% of a training step in page faults and copies.
    let mut spare: Vec<Collected> = Vec::new();
    while e < cfg.episodes {
        let n = cfg.batch_episodes.min(cfg.episodes - e);
        let lr = cfg.lr * cfg.lr_decay.powi(e as i32);
        // 1. Collect the batch.
        let mut batch = Vec::with_capacity(n);
        for ep in e..e + n {
            let Collected {
                mut tr,
                rewards: mut paid,
            } = spare.pop().unwrap_or_default();
            tr.clear();
            paid.clear();
            let mut actor = SamplingActor {
                logits: vec![0.0; policy.num_actions()],
                probs: vec![0.0; policy.num_actions()],
                policy: policy.as_mut(),
                actions: &mut act_rng,
                readout: &mut readout_rng,
                tr,
            };
            let mut rewards = Rewards(paid);
            let from = Start::Seed(train_episode_seed(cfg.seed, ep));
            let _: Episode = match observer.episode_observer(ep) {
                Some(o) => {
                    episode::run_episode(&mut env, &mut actor, from, &mut (&mut rewards, o))?
                }
                None => episode::run_episode(&mut env, &mut actor, from, &mut rewards)?,
            };
            env_steps += actor.tr.actions.len();
            batch.push(Collected {
                tr: actor.tr,
                rewards: rewards.0,
            });
        }
        // 2-3. Returns and advantages.
        let returns: Vec<Vec<f64>> = batch
            .iter()
            .map(|c| discounted_returns(&c.rewards, cfg.gamma))
            .collect();
        let mut adv = advantages(cfg, &batch, &returns, value.as_mut());
        if cfg.normalize_advantages {
            normalize(&mut adv);
        }
        // 4-5. The policy step, then the value baseline's.
        let (loss, norm) = policy_step(cfg, policy.as_mut(), &mut adam, &batch, &adv, lr);
        diverged(&batch, e, loss, norm)?;
        if let Some(v) = value.as_mut() {
            value_step(cfg, v, &batch, &returns);
        }
        let mut steps_so_far = env_steps - batch.iter().map(|c| c.tr.actions.len()).sum::<usize>();
        for (b, c) in batch.iter().enumerate() {
            steps_so_far += c.tr.actions.len();
            let row = EpisodeLog {
                episode: e + b,
                ret: c.rewards.iter().sum(),
                length: c.tr.actions.len(),
                loss,
                grad_norm: norm,
                lr,
                env_steps: steps_so_far,
            };
            observer.episode_done(&row);
            log.push(row);
        }
        spare.extend(batch);
        e += n;
    }
    let baseline_params = value.as_ref().map_or(0, |v| v.net.num_params());
    debug_assert_eq!(
        baseline_params,
        self::baseline_params(cfg.baseline, spec.obs_dim())
    );
    Ok(TrainOutcome {
        policy,
        log,
        seconds: start.elapsed().as_secs_f64(),
        env_steps,
        baseline_params,
    })
}

/// Gₜ = Σₖ γ^{k−t} rₖ.
fn discounted_returns(rewards: &[f64], gamma: f64) -> Vec<f64> {
    let mut g = vec![0.0; rewards.len()];
    let mut acc = 0.0;
    for t in (0..rewards.len()).rev() {
        acc = rewards[t] + gamma * acc;
        g[t] = acc;
    }
    g
}

/// Aₜ = Gₜ − bₜ for the configured baseline.
fn advantages(
    cfg: &TrainConfig,
    batch: &[Collected],
    returns: &[Vec<f64>],
    value: Option<&mut ValueBaseline>,
) -> Vec<Vec<f64>> {
    match (cfg.baseline, value) {
        (Baseline::Mean, _) => {
            let all: Vec<f64> = returns.iter().flatten().cloned().collect();
            let m = all.iter().sum::<f64>() / all.len() as f64;
            returns
                .iter()
                .map(|g| g.iter().map(|x| x - m).collect())
                .collect()
        }
        (Baseline::Value, Some(v)) => {
            // V(sₜ) for a whole episode at once (bit-for-bit the one-step
            // forward), keeping the activations: the value update (same
            // parameters) backpropagates from them.
            let d = v.net.obs_dim();
            let vc = v.net.cache_len();
            v.pred.clear();
            v.cache.clear();
            let mut adv = Vec::with_capacity(batch.len());
            for (c, g) in batch.iter().zip(returns) {
                let (p0, c0, steps) = (v.pred.len(), v.cache.len(), g.len());
                v.pred.resize(p0 + steps, 0.0);
                v.cache.resize(c0 + steps * vc, 0.0);
                v.net.forward_rows_cached(
                    &c.tr.obs[..steps * d],
                    &mut v.pred[p0..],
                    &mut v.cache[c0..],
                );
                let a: Vec<f64> = g.iter().zip(&v.pred[p0..]).map(|(gt, p)| gt - p).collect();
                adv.push(a);
            }
            adv
        }
        _ => returns.to_vec(),
    }
}

/// Zero mean, unit std over the whole batch.
fn normalize(adv: &mut [Vec<f64>]) {
    let all: Vec<f64> = adv.iter().flatten().cloned().collect();
    let m = all.iter().sum::<f64>() / all.len() as f64;
    let sd = (all.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / all.len() as f64).sqrt();
    for a in adv.iter_mut().flatten() {
        *a = (*a - m) / (sd + 1e-8);
    }
}

/// The policy-gradient loss, its gradient (L2 added, norm clipped) and one Adam
/// step; returns (loss, gradient norm before clipping). A non-finite gradient
/// skips the step, and the caller then stops the run.
fn policy_step(
    cfg: &TrainConfig,
    policy: &mut dyn Policy,
    adam: &mut Adam,
    batch: &[Collected],
    adv: &[Vec<f64>],
    lr: f64,
) -> (f64, f64) {
    let (d, k, cache_len) = (policy.obs_dim(), policy.num_actions(), policy.cache_len());
    let mut grad = vec![0.0; policy.num_params()];
    // A Gaussian policy: its log σ (fixed during the update) and their gradient.
    let log_std: Option<Vec<f64>> = policy.log_std().map(<[f64]>::to_vec);
    let mut dlog_std = vec![0.0; k];
    let mut dl_all: Vec<f64> = Vec::new();
    let mut loss = 0.0;
    let inv_n = 1.0 / batch.len() as f64;
    for (c, a_t) in batch.iter().zip(adv) {
        let tr = &c.tr;
        let steps = tr.actions.len();
        dl_all.clear();
        dl_all.resize(steps * k, 0.0);
        loss += match &log_std {
            Some(ls) => gaussian_dlogits(
                cfg,
                tr,
                &a_t[..steps],
                ls,
                inv_n,
                &mut dl_all,
                &mut dlog_std,
            ),
            None => categorical_dlogits(cfg, tr, &a_t[..steps], inv_n, &mut dl_all),
        };
        // The whole episode's backward at once (matrix-matrix for the MLP,
        // bit-identical to the per-step loop).
        policy.backward_cached_steps(
            &tr.obs[..steps * d],
            &tr.cache[..steps * cache_len],
            &dl_all,
            &mut grad,
        );
    }
    if let Some(off) = policy.log_std_offset() {
        for (g, d) in grad[off..off + k].iter_mut().zip(&dlog_std) {
            *g += d;
        }
    }
    if cfg.l2 > 0.0 {
        let p = policy.params();
        loss += cfg.l2 * p.iter().map(|x| x * x).sum::<f64>();
        for (g, x) in grad.iter_mut().zip(p) {
            *g += 2.0 * cfg.l2 * x;
        }
    }
    let norm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
    if norm > cfg.clip {
        let s = cfg.clip / norm;
        grad.iter_mut().for_each(|g| *g *= s);
    }
    // A non-finite norm ends the run (see [`diverged`]) before these parameters are used.
    if norm.is_finite() {
        adam.step(policy.params_mut(), &grad, lr);
    }
    (loss, norm)
}

/// ∂L/∂logits of every step of one episode into `dl` (T × k), for a
/// categorical policy; returns the episode's share of the loss.
fn categorical_dlogits(
    cfg: &TrainConfig,
    tr: &Trajectory,
    adv: &[f64],
    inv_n: f64,
    dl: &mut [f64],
) -> f64 {
    let k = dl.len() / adv.len().max(1);
    let mut loss = 0.0;
    for (t, &a) in tr.actions.iter().enumerate() {
        // The parameters have not changed since the rollout: reuse its π(·|sₜ).
        let probs = &tr.probs[t * k..(t + 1) * k];
        loss +=
            inv_n * (-adv[t] * probs[a].max(1e-300).ln() - cfg.entropy * policy::entropy(probs));
        // ∂L/∂logits = −A (onehot − π) − β ∂H/∂logits, scaled by 1/N.
        let d = &mut dl[t * k..(t + 1) * k];
        policy::dlogprob_dlogits(probs, a, d);
        for x in d.iter_mut() {
            *x *= -adv[t] * inv_n;
        }
        policy::add_dentropy_dlogits(probs, -cfg.entropy * inv_n, d);
    }
    loss
}

/// ∂L/∂μ of every step of one episode into `dl` (T × k) and ∂L/∂log σ added
/// to `dlog_std`, for a Gaussian policy with log σ `log_std`; returns the
/// episode's share of the loss.
fn gaussian_dlogits(
    cfg: &TrainConfig,
    tr: &Trajectory,
    adv: &[f64],
    log_std: &[f64],
    inv_n: f64,
    dl: &mut [f64],
    dlog_std: &mut [f64],
) -> f64 {
    let k = log_std.len();
    let mut step = vec![0.0; k];
    let mut loss = 0.0;
    for (t, a) in adv.iter().enumerate() {
        // The mean the command was drawn around, kept by the rollout.
        let (mean, u) = (
            &tr.probs[t * k..(t + 1) * k],
            &tr.commands[t * k..(t + 1) * k],
        );
        let d = &mut dl[t * k..(t + 1) * k];
        let lp = policy::gaussian::dlogprob(mean, log_std, u, d, &mut step);
        loss += inv_n * (-a * lp - cfg.entropy * policy::gaussian::entropy(log_std));
        // ∂L/∂μ = −A ∂log π/∂μ; ∂L/∂log σ = −A (z² − 1) − β; both scaled by 1/N.
        for x in d.iter_mut() {
            *x *= -a * inv_n;
        }
        for (g, s) in dlog_std.iter_mut().zip(&step) {
            *g += inv_n * (-a * s - cfg.entropy);
        }
    }
    loss
}

/// Divergence is an error, not a silently skipped update: a non-finite return,
/// loss or gradient norm in the update starting at episode `e` ends training,
/// naming the episode, so no policy or log is written from a broken run.
fn diverged(batch: &[Collected], e: usize, loss: f64, norm: f64) -> anyhow::Result<()> {
    for (b, c) in batch.iter().enumerate() {
        let ret: f64 = c.rewards.iter().sum();
        if !ret.is_finite() {
            anyhow::bail!(
                "training diverged at episode {}: its return is {ret} (a reward was not finite)",
                e + b
            );
        }
    }
    let what = if !loss.is_finite() {
        Some(("loss", loss))
    } else if !norm.is_finite() {
        Some(("gradient norm", norm))
    } else {
        None
    };
    if let Some((what, v)) = what {
        let episodes = match batch.len() {
            1 => format!("at episode {e}"),
            n => format!("in the update of episodes {e}..={}", e + n - 1),
        };
        anyhow::bail!(
            "training diverged {episodes}: the {what} is {v}; \
             try a smaller `lr` or `clip`, or a bounded reward"
        );
    }
    Ok(())
}

/// One MSE step of the value baseline on this batch's returns.
fn value_step(cfg: &TrainConfig, v: &mut ValueBaseline, batch: &[Collected], returns: &[Vec<f64>]) {
    let d = v.net.obs_dim();
    let mut vg = vec![0.0; v.net.num_params()];
    let vc = v.net.cache_len();
    let count: usize = batch.iter().map(|c| c.tr.actions.len()).sum();
    let mut i = 0;
    let mut dl = Vec::new();
    for (c, g) in batch.iter().zip(returns) {
        let steps = g.len();
        dl.clear();
        dl.extend(
            g.iter()
                .zip(&v.pred[i..i + steps])
                .map(|(gt, p)| 2.0 * (p - gt) / count as f64),
        );
        v.net.backward_cached_steps(
            &c.tr.obs[..steps * d],
            &v.cache[i * vc..(i + steps) * vc],
            &dl,
            &mut vg,
        );
        i += steps;
    }
    let vn = vg.iter().map(|x| x * x).sum::<f64>().sqrt();
    if vn > cfg.clip {
        vg.iter_mut().for_each(|x| *x *= cfg.clip / vn);
    }
    v.adam.step(v.net.params_mut(), &vg, cfg.value_lr);
}
