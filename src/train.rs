//! REINFORCE with baseline, entropy bonus, L2, gradient clipping, Adam and an
//! exponentially decaying learning rate (paper eq. 12-15, Algorithm 1).
//!
//! One update, read top to bottom:
//! 1. collect `batch_episodes` episodes with aₜ ~ π(·|sₜ) (observation noise σ applied);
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

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::noise::NoiseConfig;
use crate::plant::{Backend, Env, PlantSpec};
use crate::policy::mlp::Mlp;
use crate::policy::quantum::GradMethod;
use crate::policy::vqc::{Readout, Vqc, VqcConfig};
use crate::policy::{self, Policy};
use crate::rng::{self, Rng};

/// Which agent to train.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "kebab-case")]
pub enum AgentKind {
    /// The MLP policy (paper eq. 6-7).
    #[default]
    Classical,
    /// The variational quantum circuit policy (paper eq. 8-11).
    Quantum,
}

/// The baseline bₜ subtracted from the returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Baseline {
    /// bₜ = 0.
    None,
    /// bₜ = mean of all returns Gₜ in the update's batch (per-episode mean when batch = 1).
    Mean,
    /// bₜ = V(sₜ), a learned value MLP fitted to the returns by MSE (the paper's bₜ ≈ V^π(sₜ)).
    #[default]
    Value,
}

/// CLI spelling of the VQC readout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ReadoutArg {
    /// ⟨Z₀⟩ on the first qubit, logits [−z, z] — the paper's.
    Z0,
    /// ⟨Z₀Z₁…Z_{d−1}⟩, logits [−z, z].
    ZAll,
    /// One ⟨Z_{a mod d}⟩ per action times a trainable weight (works for any number of actions).
    PerAction,
}

/// CLI spelling of the gradient method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum GradArg {
    /// Adjoint differentiation: one backward sweep through the circuit.
    Adjoint,
    /// The parameter-shift rule (paper eq. 15): two circuit runs per parameter.
    ParameterShift,
}

/// Every option of a training run. The doc comments are the `--help` text and
/// the `config.json` schema; the defaults are the values `cpsbench train` uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Plant: a name from `cpsbench plants` or a path to a plant .toml file.
    #[arg(long, default_value = "cartpole")]
    pub plant: String,
    /// Dynamics backend.
    #[arg(long, value_enum, default_value_t = Backend::Rapier)]
    pub backend: Backend,
    /// Agent: `classical` (MLP) or `quantum` (VQC).
    #[arg(long, value_enum, default_value_t = AgentKind::Classical)]
    pub agent: AgentKind,
    /// Training episodes.
    #[arg(long, default_value_t = 400)]
    pub episodes: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 0.005, allow_negative_numbers = true)]
    pub lr: f64,
    /// Exponential learning-rate decay per episode: lr_e = lr · decay^e.
    #[arg(long, default_value_t = 0.993, allow_negative_numbers = true)]
    pub lr_decay: f64,
    /// Discount factor γ.
    #[arg(long, default_value_t = 0.99, allow_negative_numbers = true)]
    pub gamma: f64,
    /// Baseline bₜ: none, mean (of the batch's returns), or value (learned V(s)).
    #[arg(long, value_enum, default_value_t = Baseline::Value)]
    pub baseline: Baseline,
    /// Normalise advantages to zero mean and unit std over each batch.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set, value_name = "BOOL")]
    pub normalize_advantages: bool,
    /// Entropy bonus weight β.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub entropy: f64,
    /// L2 penalty λ on all policy parameters.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub l2: f64,
    /// Global gradient-norm clipping threshold τ.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub clip: f64,
    /// Episodes per policy update (N in eq. 13).
    #[arg(long, default_value_t = 1)]
    pub batch_episodes: usize,
    /// MLP hidden width (both layers).
    #[arg(long, default_value_t = 64)]
    pub hidden: usize,
    /// Learning rate of the value baseline.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub value_lr: f64,
    /// VQC depth L.
    #[arg(long, default_value_t = 3)]
    pub layers: usize,
    /// VQC readout observable.
    #[arg(long, value_enum, default_value_t = ReadoutArg::Z0)]
    #[serde(with = "readout_serde")]
    pub readout: ReadoutArg,
    /// VQC data re-uploading: repeat the encoding before every layer.
    #[arg(long)]
    pub reupload: bool,
    /// VQC trainable input scaling: one weight per qubit per encoding block.
    #[arg(long)]
    pub input_scaling: bool,
    /// VQC encoding scale κ (eq. 16: s̃ = clip(s, ±s_max)·κπ/s_max).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub kappa: f64,
    /// VQC clipping bound s_max of eq. 16: one value for every dimension (the paper's scalar),
    /// a comma list per dimension, or `plant` for each observation's natural scale from the plant
    /// file. Default: one scalar, the largest of the plant's observation scales.
    #[arg(long, value_name = "S[,S...]|plant")]
    pub s_max: Option<String>,
    /// VQC readout noise σ_z (eq. 10) added to ⟨O⟩ while acting.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub shot_noise: f64,
    /// VQC finite-shot estimate of ⟨O⟩ with this many shots while acting.
    #[arg(long)]
    pub shots: Option<u32>,
    /// VQC gradient method.
    #[arg(long, value_enum, default_value_t = GradArg::Adjoint)]
    #[serde(with = "grad_serde")]
    pub grad: GradArg,
    /// Training-time observation noise σ (ε ~ N(0, σ²I)).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub noise: f64,
    /// Seed of the run (policy init, episode starts, action sampling, noise).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            plant: "cartpole".into(),
            backend: Backend::Rapier,
            agent: AgentKind::Classical,
            episodes: 400,
            lr: 0.005,
            lr_decay: 0.993,
            gamma: 0.99,
            baseline: Baseline::Value,
            normalize_advantages: true,
            entropy: 0.01,
            l2: 0.0,
            clip: 1.0,
            batch_episodes: 1,
            hidden: 64,
            value_lr: 0.01,
            layers: 3,
            readout: ReadoutArg::Z0,
            reupload: false,
            input_scaling: false,
            kappa: 1.0,
            s_max: None,
            shot_noise: 0.0,
            shots: None,
            grad: GradArg::Adjoint,
            noise: 0.0,
            seed: 0,
        }
    }
}

mod readout_serde {
    use super::ReadoutArg;
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(r: &ReadoutArg, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(match r {
            ReadoutArg::Z0 => "z0",
            ReadoutArg::ZAll => "z-all",
            ReadoutArg::PerAction => "per-action",
        })
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<ReadoutArg, D::Error> {
        match String::deserialize(d)?.as_str() {
            "z0" => Ok(ReadoutArg::Z0),
            "z-all" => Ok(ReadoutArg::ZAll),
            "per-action" => Ok(ReadoutArg::PerAction),
            o => Err(serde::de::Error::custom(format!(
                "unknown readout `{o}` (z0, z-all, per-action)"
            ))),
        }
    }
}

mod grad_serde {
    use super::GradArg;
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(g: &GradArg, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(match g {
            GradArg::Adjoint => "adjoint",
            GradArg::ParameterShift => "parameter-shift",
        })
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<GradArg, D::Error> {
        match String::deserialize(d)?.as_str() {
            "adjoint" => Ok(GradArg::Adjoint),
            "parameter-shift" => Ok(GradArg::ParameterShift),
            o => Err(serde::de::Error::custom(format!(
                "unknown grad `{o}` (adjoint, parameter-shift)"
            ))),
        }
    }
}

impl TrainConfig {
    /// Rejects values that would make training meaningless, naming the flag.
    pub fn validate(&self) -> anyhow::Result<()> {
        let pos = |v: f64, f: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(anyhow::anyhow!(
                    "{f} must be a positive finite number, got {v}"
                ))
            }
        };
        let nonneg = |v: f64, f: &str| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(anyhow::anyhow!("{f} must be a finite number ≥ 0, got {v}"))
            }
        };
        if self.episodes == 0 {
            anyhow::bail!("--episodes must be at least 1");
        }
        pos(self.lr, "--lr")?;
        pos(self.lr_decay, "--lr-decay")?;
        if self.lr_decay > 1.0 {
            anyhow::bail!("--lr-decay must be in (0, 1], got {}", self.lr_decay);
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            anyhow::bail!("--gamma must be in (0, 1], got {}", self.gamma);
        }
        nonneg(self.entropy, "--entropy")?;
        nonneg(self.l2, "--l2")?;
        pos(self.clip, "--clip")?;
        pos(self.value_lr, "--value-lr")?;
        nonneg(self.noise, "--noise")?;
        nonneg(self.shot_noise, "--shot-noise")?;
        pos(self.kappa, "--kappa")?;
        if self.batch_episodes == 0 {
            anyhow::bail!("--batch-episodes must be at least 1");
        }
        if self.hidden == 0 {
            anyhow::bail!("--hidden must be at least 1");
        }
        if self.layers == 0 {
            anyhow::bail!("--layers must be at least 1");
        }
        if self.shots == Some(0) {
            anyhow::bail!("--shots must be at least 1");
        }
        Ok(())
    }

    /// The VQC configuration these options describe.
    pub fn vqc_config(&self) -> VqcConfig {
        VqcConfig {
            layers: self.layers,
            readout: match self.readout {
                ReadoutArg::Z0 => Readout::Z0,
                ReadoutArg::ZAll => Readout::ZAll,
                ReadoutArg::PerAction => Readout::PerAction,
            },
            reupload: self.reupload,
            input_scaling: self.input_scaling,
            kappa: self.kappa,
            shot_noise: self.shot_noise,
            shots: self.shots,
            grad: match self.grad {
                GradArg::Adjoint => GradMethod::Adjoint,
                GradArg::ParameterShift => GradMethod::ParameterShift,
            },
        }
    }

    /// VQC s_max per observation dimension.
    pub fn s_max(&self, spec: &PlantSpec) -> anyhow::Result<Vec<f64>> {
        let v = match self.s_max.as_deref() {
            None => {
                let m = spec.obs_scales().into_iter().fold(0.0, f64::max);
                vec![m; spec.obs_dim()]
            }
            Some("plant") => spec.obs_scales(),
            Some(s) => crate::noise::broadcast(
                &crate::noise::parse_list(s, "--s-max")?,
                spec.obs_dim(),
                "--s-max",
            )?,
        };
        if v.iter().any(|x| *x <= 0.0) {
            anyhow::bail!("--s-max values must be positive");
        }
        Ok(v)
    }
}

/// Builds a freshly initialised policy for `cfg` on `spec`.
pub fn build_policy(
    cfg: &TrainConfig,
    spec: &PlantSpec,
    rng: &mut Rng,
) -> anyhow::Result<Box<dyn Policy>> {
    let (d, k) = (spec.obs_dim(), spec.num_actions());
    Ok(match cfg.agent {
        AgentKind::Classical => Box::new(Mlp::new(d, cfg.hidden, k, rng)),
        AgentKind::Quantum => Box::new(Vqc::new(d, k, &cfg.s_max(spec)?, &cfg.vqc_config(), rng)?),
    })
}

/// Adam (Kingma & Ba) with bias correction.
#[derive(Debug, Clone)]
pub struct Adam {
    m: Vec<f64>,
    v: Vec<f64>,
    t: i32,
}

impl Adam {
    /// Zero moments for `n` parameters.
    pub fn new(n: usize) -> Self {
        Adam {
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }
    /// One descent step on `params` along `grad`.
    pub fn step(&mut self, params: &mut [f64], grad: &[f64], lr: f64) {
        let (b1, b2, eps): (f64, f64, f64) = (0.9, 0.999, 1e-8);
        self.t += 1;
        let c1 = 1.0 - b1.powi(self.t);
        let c2 = 1.0 - b2.powi(self.t);
        for i in 0..params.len() {
            self.m[i] = b1 * self.m[i] + (1.0 - b1) * grad[i];
            self.v[i] = b2 * self.v[i] + (1.0 - b2) * grad[i] * grad[i];
            params[i] -= lr * (self.m[i] / c1) / ((self.v[i] / c2).sqrt() + eps);
        }
    }
}

/// One row of `reward_log.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeLog {
    /// Episode index (0-based).
    pub episode: usize,
    /// Undiscounted return.
    #[serde(rename = "return")]
    pub ret: f64,
    /// Steps.
    pub length: usize,
    /// Loss of the update this episode belonged to.
    pub loss: f64,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
    /// Learning rate used by that update.
    pub lr: f64,
    /// Cumulative environment steps so far.
    pub env_steps: usize,
}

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
}

/// Per-episode hooks (progress bars, recordings).
pub trait Observer {
    /// Called after every episode with its log row.
    fn episode_done(&mut self, _row: &EpisodeLog) {}
    /// Whether episode `e` should be recorded step by step.
    fn wants_steps(&self, _e: usize) -> bool {
        false
    }
    /// A step of a recorded episode.
    fn step(
        &mut self,
        _e: usize,
        _env: &mut Env,
        _action: Option<usize>,
        _probs: &[f64],
        _readout: Option<&[f64]>,
        _reward: f64,
    ) {
    }
}

/// An observer that does nothing.
pub struct Quiet;
impl Observer for Quiet {}

struct Trajectory {
    obs: Vec<f64>,
    /// π(·|sₜ) as sampled from (including any readout noise), flattened.
    probs: Vec<f64>,
    /// The policy's per-step activation cache, flattened.
    cache: Vec<f64>,
    actions: Vec<usize>,
    rewards: Vec<f64>,
}

/// Seed of training episode `e` (disjoint streams from evaluation, which uses "eval").
pub fn train_episode_seed(seed: u64, e: usize) -> u64 {
    rng::mix(rng::fnv1a(b"train-episode") ^ crate::rollout::episode_seed(seed, e as u64))
}

/// Trains a policy with REINFORCE according to `cfg`, and returns it with its log.
pub fn train(
    cfg: &TrainConfig,
    spec: Arc<PlantSpec>,
    extra_noise: &NoiseConfig,
    obs: &mut dyn Observer,
) -> anyhow::Result<TrainOutcome> {
    cfg.validate()?;
    let noise = NoiseConfig {
        sigma: cfg.noise,
        ..extra_noise.clone()
    };
    let mut env = Env::new(spec.clone(), cfg.backend, &noise)?;
    let mut init_rng = rng::stream(cfg.seed, "policy-init");
    let mut policy = build_policy(cfg, &spec, &mut init_rng)?;
    let mut value =
        (cfg.baseline == Baseline::Value).then(|| Mlp::new(spec.obs_dim(), 64, 1, &mut init_rng));
    let mut act_rng = rng::stream(cfg.seed, "actions");
    let mut readout_rng = rng::stream(cfg.seed, "readout-noise");
    let n_params = policy.num_params();
    let mut adam = Adam::new(n_params);
    let mut value_adam = value.as_ref().map(|v| Adam::new(v.num_params()));
    let (d, k) = (spec.obs_dim(), spec.num_actions());
    let mut logits = vec![0.0; k];
    let mut probs = vec![0.0; k];
    let mut dl = vec![0.0; k];
    let mut grad = vec![0.0; n_params];
    let cache_len = policy.cache_len();
    // Value-baseline predictions and activations of the current batch.
    let (mut value_pred, mut value_cache): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    let mut log = Vec::with_capacity(cfg.episodes);
    let start = Instant::now();
    let mut env_steps = 0usize;
    let mut e = 0usize;
    while e < cfg.episodes {
        let n = cfg.batch_episodes.min(cfg.episodes - e);
        let lr = cfg.lr * cfg.lr_decay.powi(e as i32);
        let mut batch = Vec::with_capacity(n);
        for b in 0..n {
            let ep = e + b;
            let record = obs.wants_steps(ep);
            let mut o = env.reset(train_episode_seed(cfg.seed, ep));
            let mut tr = Trajectory {
                obs: Vec::new(),
                probs: Vec::new(),
                cache: Vec::new(),
                actions: Vec::new(),
                rewards: Vec::new(),
            };
            if record {
                obs.step(ep, &mut env, None, &[], None, 0.0);
            }
            loop {
                let c0 = tr.cache.len();
                tr.cache.resize(c0 + cache_len, 0.0);
                policy.logits_cached(&o, Some(&mut readout_rng), &mut logits, &mut tr.cache[c0..]);
                policy::softmax(&logits, &mut probs);
                let a = rng::categorical(&mut act_rng, &probs);
                let st = env.step(a)?;
                tr.obs.extend_from_slice(&o);
                tr.probs.extend_from_slice(&probs);
                tr.actions.push(a);
                tr.rewards.push(st.reward);
                if record {
                    obs.step(
                        ep,
                        &mut env,
                        Some(a),
                        &probs,
                        policy.last_readout(),
                        st.reward,
                    );
                }
                o = st.obs;
                if st.terminated || st.truncated {
                    break;
                }
            }
            env_steps += tr.actions.len();
            batch.push(tr);
        }
        // Returns.
        let returns: Vec<Vec<f64>> = batch
            .iter()
            .map(|tr| {
                let mut g = vec![0.0; tr.rewards.len()];
                let mut acc = 0.0;
                for t in (0..tr.rewards.len()).rev() {
                    acc = tr.rewards[t] + cfg.gamma * acc;
                    g[t] = acc;
                }
                g
            })
            .collect();
        // Advantages.
        let mut adv: Vec<Vec<f64>> = match cfg.baseline {
            Baseline::None => returns.clone(),
            Baseline::Mean => {
                let all: Vec<f64> = returns.iter().flatten().cloned().collect();
                let m = all.iter().sum::<f64>() / all.len() as f64;
                returns
                    .iter()
                    .map(|g| g.iter().map(|x| x - m).collect())
                    .collect()
            }
            Baseline::Value => {
                // V(sₜ) once per step, keeping the activations: the value update
                // below (same parameters) backpropagates from them.
                let v = value.as_mut().expect("value net");
                let vc = v.cache_len();
                value_pred.clear();
                value_cache.clear();
                let mut out = [0.0];
                let mut adv = Vec::with_capacity(batch.len());
                for (tr, g) in batch.iter().zip(&returns) {
                    let mut a = Vec::with_capacity(g.len());
                    for (t, gt) in g.iter().enumerate() {
                        let c0 = value_cache.len();
                        value_cache.resize(c0 + vc, 0.0);
                        v.logits_cached(
                            &tr.obs[t * d..(t + 1) * d],
                            None,
                            &mut out,
                            &mut value_cache[c0..],
                        );
                        value_pred.push(out[0]);
                        a.push(gt - out[0]);
                    }
                    adv.push(a);
                }
                adv
            }
        };
        if cfg.normalize_advantages {
            let all: Vec<f64> = adv.iter().flatten().cloned().collect();
            let m = all.iter().sum::<f64>() / all.len() as f64;
            let sd = (all.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / all.len() as f64).sqrt();
            for a in adv.iter_mut().flatten() {
                *a = (*a - m) / (sd + 1e-8);
            }
        }
        // Policy gradient of the loss.
        grad.iter_mut().for_each(|g| *g = 0.0);
        let mut loss = 0.0;
        let inv_n = 1.0 / n as f64;
        for (tr, a_t) in batch.iter().zip(&adv) {
            #[allow(clippy::needless_range_loop)] // t indexes five parallel per-step arrays
            for t in 0..tr.actions.len() {
                let s = &tr.obs[t * d..(t + 1) * d];
                // The parameters have not changed since the rollout: reuse its π(·|sₜ).
                probs.copy_from_slice(&tr.probs[t * k..(t + 1) * k]);
                let a = tr.actions[t];
                loss += inv_n
                    * (-a_t[t] * probs[a].max(1e-300).ln() - cfg.entropy * policy::entropy(&probs));
                // ∂L/∂logits = −A (onehot − π) − β ∂H/∂logits, scaled by 1/N.
                policy::dlogprob_dlogits(&probs, a, &mut dl);
                for x in dl.iter_mut() {
                    *x *= -a_t[t] * inv_n;
                }
                policy::add_dentropy_dlogits(&probs, -cfg.entropy * inv_n, &mut dl);
                policy.backward_cached(
                    s,
                    &tr.cache[t * cache_len..(t + 1) * cache_len],
                    &dl,
                    &mut grad,
                );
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
        if norm.is_finite() {
            adam.step(policy.params_mut(), &grad, lr);
        }
        // Value baseline: one MSE step on this batch's returns.
        if let (Some(v), Some(va)) = (value.as_mut(), value_adam.as_mut()) {
            let mut vg = vec![0.0; v.num_params()];
            let vc = v.cache_len();
            let count: usize = batch.iter().map(|t| t.actions.len()).sum();
            let mut i = 0;
            for (tr, g) in batch.iter().zip(&returns) {
                for (t, gt) in g.iter().enumerate() {
                    let s = &tr.obs[t * d..(t + 1) * d];
                    let cache = &value_cache[i * vc..(i + 1) * vc];
                    v.backward_cached(
                        s,
                        cache,
                        &[2.0 * (value_pred[i] - gt) / count as f64],
                        &mut vg,
                    );
                    i += 1;
                }
            }
            let vn = vg.iter().map(|x| x * x).sum::<f64>().sqrt();
            if vn > cfg.clip {
                vg.iter_mut().for_each(|x| *x *= cfg.clip / vn);
            }
            va.step(v.params_mut(), &vg, cfg.value_lr);
        }
        let mut steps_so_far = env_steps - batch.iter().map(|t| t.actions.len()).sum::<usize>();
        for (b, tr) in batch.iter().enumerate() {
            steps_so_far += tr.actions.len();
            let row = EpisodeLog {
                episode: e + b,
                ret: tr.rewards.iter().sum(),
                length: tr.actions.len(),
                loss,
                grad_norm: norm,
                lr,
                env_steps: steps_so_far,
            };
            obs.episode_done(&row);
            log.push(row);
        }
        e += n;
    }
    Ok(TrainOutcome {
        policy,
        log,
        seconds: start.elapsed().as_secs_f64(),
        env_steps,
    })
}

/// `reward_log.csv` text (deterministic: no wall-clock column).
pub fn reward_log_csv(log: &[EpisodeLog]) -> String {
    let mut s = String::from("episode,return,length,loss,grad_norm,lr,env_steps\n");
    for r in log {
        s.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r.episode,
            crate::io::fmt_f64(r.ret),
            r.length,
            crate::io::fmt_f64(r.loss),
            crate::io::fmt_f64(r.grad_norm),
            crate::io::fmt_f64(r.lr),
            r.env_steps
        ));
    }
    s
}

/// Where `cpsbench train` writes: `<out>/<exp>/`.
pub fn run_dir(out: &std::path::Path, exp: &str) -> PathBuf {
    out.join(exp)
}

/// The full resolved configuration of a run, written as `config.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Version of cpsbench that wrote it.
    pub cpsbench_version: String,
    /// Experiment name.
    pub exp: String,
    /// Training options.
    pub train: TrainConfig,
    /// Noise and faults (σ is `train.noise`).
    pub noise: NoiseConfig,
    /// Where the plant came from.
    pub plant_source: String,
    /// Trainable parameter count.
    pub num_params: usize,
}

/// Writes config.json, reward_log.csv, timing.json and the policy into `dir`.
pub fn save_run(dir: &Path, rc: &RunConfig, outcome: &TrainOutcome) -> anyhow::Result<()> {
    crate::io::write_json(&dir.join("config.json"), rc)?;
    crate::io::write_text(&dir.join("reward_log.csv"), &reward_log_csv(&outcome.log))?;
    let mut meta = BTreeMap::new();
    meta.insert("plant".into(), rc.train.plant.clone());
    meta.insert("train_config".into(), serde_json::to_string(&rc.train)?);
    let name = format!("policy_{}.safetensors", outcome.policy.kind());
    crate::policy::store::save(outcome.policy.as_ref(), &dir.join(name), &meta)?;
    crate::io::write_json(
        &dir.join("timing.json"),
        &serde_json::json!({
            "train_seconds": outcome.seconds,
            "env_steps": outcome.env_steps,
            "us_per_step": outcome.seconds * 1e6 / outcome.env_steps.max(1) as f64,
        }),
    )?;
    Ok(())
}
