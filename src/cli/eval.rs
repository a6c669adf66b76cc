//! `cpsbench eval` and `cpsbench act`: inspecting and evaluating a saved policy.

use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;

use super::{FaultArgs, errors, values};
use cpsbench::eval::{self, EvalSummary};
use cpsbench::plant::{Backend, PlantSpec, spec};
use cpsbench::policy::quantum::{self, GateNoise};
use cpsbench::policy::{Inference, onnx, store};
use cpsbench::train::TrainConfig;

/// Flags of `cpsbench eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A policy file written by `cpsbench train` (policy_*.safetensors), a classical controller
    /// of the plant (`lqr` from its linearisation, `lqi` with integral action, `energy`
    /// swing-up/pumping, `pid` cascade;
    /// needs --plant and the plant file's [control.*] table), or an ONNX model
    /// (FILE.onnx: input float32 [batch, obs_dim], output logits [batch, num_actions], or
    /// probabilities when the output's name contains `prob`; see docs/src/tutorials/onnx-agent.md).
    #[arg(long)]
    pub policy: PathBuf,
    /// Plant to evaluate on; default: the plant the policy was trained on (required for ONNX).
    #[arg(long)]
    pub plant: Option<String>,
    /// Dynamics backend; default: the one the policy was trained on.
    #[arg(long, value_parser = values::backend())]
    pub backend: Option<Backend>,
    /// Evaluation rollouts M per σ and seed.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Episodes run in lock-step (their plants share one rapier world when the
    /// plant has no contact bodies). Only speed changes: every episode draws
    /// from its own seed, so the results are identical for every value.
    #[arg(long, default_value_t = eval::EVAL_BATCH, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=4096))]
    pub batch: usize,
    /// Observation-noise levels σ to evaluate at (comma list).
    #[arg(long, default_value = "0", allow_hyphen_values = true)]
    pub noise: String,
    /// Evaluation seeds (comma list); each gives M fresh episodes, disjoint from training episodes.
    #[arg(long, default_value = "0", allow_hyphen_values = true)]
    pub seeds: String,
    /// Take the most probable action instead of sampling from π.
    #[arg(long)]
    pub greedy: bool,
    /// Print JSON (one object for one σ and seed, else an array) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write Rerun recordings of the best, worst and median episode at each σ into this folder,
    /// one `eval_seed<S>_sigma<σ>.rrd` per seed and σ. Open one with `cpsbench replay FILE.rrd`.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Quantum hardware noise for a VQC policy.
    #[command(flatten)]
    pub quantum: QuantumArgs,
    /// Other noise and fault settings applied during evaluation.
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// Hardware-noise flags of `eval` and `act`: they replace, for this run, the
/// noise model and shots a VQC policy was trained with.
#[derive(Debug, Args)]
pub struct QuantumArgs {
    /// Run the VQC's circuit under this hardware noise, a TOML inline table:
    /// `{p1 = 0.001, p2 = 0.01, gamma = 0, lambda = 0, readout = 0.02}` (depolarizing after
    /// one-/two-qubit gates, amplitude and phase damping after every gate, readout bit flip;
    /// missing rates are 0; `{}` is noiseless). Default: the noise the policy was trained with.
    #[arg(long, value_name = "TABLE", value_parser = values::gate_noise)]
    pub gate_noise: Option<GateNoise>,
    /// Run the VQC's circuit under a device model: a name from `cpsbench devices` or a device
    /// .toml file (instead of --gate-noise).
    #[arg(long, value_name = "NAME|FILE", conflicts_with = "gate_noise")]
    pub device: Option<String>,
    /// Estimate each VQC readout from N shots, sampled from the (noisy) measured distribution.
    /// Default: the policy's own setting (exact expectations unless trained with shots).
    #[arg(long, value_name = "N")]
    pub shots: Option<u32>,
}

impl QuantumArgs {
    /// Applies the flags that are given to `policy`; returns a description of
    /// the noise for the run's header, if any flag changed it.
    pub fn apply(&self, policy: &mut dyn Inference) -> anyhow::Result<Option<String>> {
        let noise = match (&self.gate_noise, &self.device) {
            (Some(n), _) => Some((*n, n.to_string())),
            (None, Some(d)) => {
                let dev =
                    quantum::resolve_device(d).map_err(|e| anyhow::anyhow!("--device: {e:#}"))?;
                Some((dev.noise, format!("device {} {}", dev.name, dev.noise)))
            }
            (None, None) => None,
        };
        let mut what = Vec::new();
        if let Some((n, label)) = noise {
            let flag = if self.device.is_some() {
                "--device"
            } else {
                "--gate-noise"
            };
            policy
                .set_gate_noise(n)
                .map_err(|e| anyhow::anyhow!("{flag}: {e:#}"))?;
            what.push(format!("gate noise {label}"));
        }
        if let Some(s) = self.shots {
            policy
                .set_shots(Some(s))
                .map_err(|e| anyhow::anyhow!("--shots: {e:#}"))?;
            what.push(format!("{s} shots"));
        }
        Ok((!what.is_empty()).then(|| what.join(", ")))
    }
}

/// An opened policy file: the policy, its plant, and the training options it was made with.
pub struct Opened {
    /// The policy (one of ours, or an ONNX model).
    pub policy: Box<dyn Inference>,
    /// The plant it acts on.
    pub spec: Arc<PlantSpec>,
    /// How it was trained (our own files only).
    pub train: Option<TrainConfig>,
}

/// Loads a policy file (ours, or an ONNX model by its `.onnx` extension) and
/// works out the plant and backend it belongs to.
pub fn open_policy(path: &std::path::Path, plant: Option<&str>) -> anyhow::Result<Opened> {
    if onnx::is_onnx_path(path) {
        let plant = plant.ok_or_else(|| {
            anyhow::anyhow!(
                "{} is an ONNX model, which does not say which plant it acts on; pass --plant",
                path.display()
            )
        })?;
        let spec = Arc::new(spec::resolve(plant)?);
        let policy = onnx::OnnxPolicy::load_for(path, &spec)?;
        return Ok(Opened {
            policy: Box::new(policy),
            spec,
            train: None,
        });
    }
    let loaded = store::load(path)?;
    let tc: Option<TrainConfig> = loaded
        .metadata
        .get("train_config")
        .and_then(|s| serde_json::from_str(s).ok());
    let plant_name = plant
        .map(str::to_string)
        .or_else(|| tc.as_ref().map(|t| t.plant.clone()))
        .or_else(|| loaded.metadata.get("plant").cloned())
        .ok_or_else(|| {
            anyhow::anyhow!(
                "{} does not say which plant it was trained on; pass --plant",
                path.display()
            )
        })?;
    let spec = Arc::new(spec::resolve(&plant_name)?);
    cpsbench::policy::check_fits(
        loaded.policy.as_ref(),
        &spec,
        &format!("policy {}", path.display()),
    )?;
    Ok(Opened {
        policy: loaded.policy,
        spec,
        train: tc,
    })
}

/// `--policy lqr|energy`: a classical controller of the plant, computed on `backend`.
fn open_controller(name: &str, plant: Option<&str>, backend: Backend) -> anyhow::Result<Opened> {
    let plant = plant.ok_or_else(|| {
        anyhow::anyhow!("--policy {name} is computed from a plant: pass --plant NAME")
    })?;
    let spec = Arc::new(spec::resolve(plant)?);
    let c = cpsbench::control::build(name, &spec, backend)?;
    Ok(Opened {
        policy: c,
        spec,
        train: None,
    })
}

/// Runs `cpsbench eval`.
pub fn run(a: EvalArgs) -> anyhow::Result<()> {
    let Opened {
        mut policy,
        spec,
        train: tc,
    } = if let Some(c) = a
        .policy
        .to_str()
        .filter(|p| cpsbench::control::CONTROLLERS.contains(p))
    {
        open_controller(c, a.plant.as_deref(), a.backend.unwrap_or_default())?
    } else {
        open_policy(&a.policy, a.plant.as_deref())?
    };
    let hardware = a.quantum.apply(policy.as_mut())?;
    let backend = a
        .backend
        .or(tc.as_ref().map(|t| t.backend))
        .unwrap_or_default();
    let sigmas = eval::parse_sigmas(&a.noise).map_err(|e| errors::flag(e, "sigma", "--noise"))?;
    let seeds: Vec<u64> = a
        .seeds
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<u64>()
                .map_err(|_| anyhow::anyhow!("--seeds: `{s}` is not a seed (non-negative integer)"))
        })
        .collect::<Result<_, _>>()?;
    if a.episodes == 0 {
        anyhow::bail!("--episodes must be at least 1");
    }
    if a.episodes > eval::MAX_EVAL_EPISODES {
        anyhow::bail!(
            "--episodes must be at most {}, got {}",
            eval::MAX_EVAL_EPISODES,
            a.episodes
        );
    }
    let base = a.faults.to_config()?;
    if let Some(d) = &a.record {
        cpsbench::io::ensure_writable_dir(d).map_err(|e| anyhow::anyhow!("--record: {e:#}"))?;
    }
    let mut rows: Vec<(u64, EvalSummary)> = Vec::new();
    let mut recorded = Vec::new();
    for seed in &seeds {
        for (j, s) in sigmas.iter().enumerate() {
            let setup = eval::EvalSetup {
                spec: spec.clone(),
                backend,
                base_noise: base.clone(),
                sigma: *s,
                sigma_index: j,
                seed: *seed,
                greedy: a.greedy,
                hardware: None,
                challenge: base.level.clone().unwrap_or_default(),
            };
            let r = eval::evaluate_batched(policy.as_mut(), &setup, a.episodes, a.batch)
                .map_err(errors::noise_flags)?;
            if let Some(dir) = &a.record {
                let picks = cpsbench::record::best_worst_median_labeled(&r.returns);
                let file = dir.join(format!("eval_seed{seed}_sigma{s}.rrd"));
                let meta = cpsbench::record::RecordMeta {
                    agent: policy.kind().to_string(),
                    seed: *seed,
                    title: format!(
                        "{} eval of {}, σ = {s}, seed {seed}",
                        spec.name(),
                        a.policy.display()
                    ),
                    episode_labels: picks.iter().map(|(_, l)| l.clone()).collect(),
                    extra: vec![("policy_file".into(), a.policy.display().to_string())],
                };
                let episodes: Vec<usize> = picks.iter().map(|(i, _)| *i).collect();
                let bytes = cpsbench::record::record_eval_episodes(
                    &file,
                    policy.as_mut(),
                    &setup,
                    &episodes,
                    &meta,
                )?;
                let what: Vec<String> = picks
                    .iter()
                    .map(|(i, l)| format!("{l} #{i} ({:.1})", r.returns[*i]))
                    .collect();
                recorded.push(format!(
                    "wrote {} ({bytes} bytes): {}",
                    file.display(),
                    what.join(", ")
                ));
            }
            rows.push((*seed, r));
        }
    }
    if a.json {
        let objs: Vec<serde_json::Value> = rows
            .iter()
            .map(|(seed, r)| {
                serde_json::json!({
                    "sigma": r.sigma, "seed": seed, "episodes": r.episodes,
                    "mean_return": r.mean_return, "std_return": r.std_return,
                    "success_rate": r.success_rate, "mean_length": r.mean_length,
                    "greedy": r.greedy, "hardware": hardware,
                    "challenge": r.challenge, "violation_rate": r.violation_rate,
                    "episodes_with_violation": r.episodes_with_violation,
                    "diverged": r.diverged,
                })
            })
            .collect();
        if objs.len() == 1 {
            println!("{}", serde_json::to_string_pretty(&objs[0])?);
        } else {
            println!("{}", serde_json::to_string_pretty(&objs)?);
        }
    } else {
        println!(
            "{} on {} ({:?} backend), {} actions, M = {} episodes per σ and seed",
            a.policy.display(),
            spec.name(),
            backend,
            if a.greedy {
                "greedy (argmax)"
            } else {
                "sampled"
            },
            a.episodes
        );
        if let Some(h) = &hardware {
            println!("VQC circuit: {h}");
        }
        if !base.level.as_deref().unwrap_or("").is_empty() {
            println!("difficulty level: {}", base.level.as_deref().unwrap_or(""));
        }
        println!(
            "| seed | σ | mean return ± std | success rate | mean length | violation rate | episodes with a violation | diverged |"
        );
        println!("|---|---|---|---|---|---|---|---|");
        for (seed, r) in &rows {
            println!(
                "| {seed} | {} | {:.1} ± {:.1} | {:.3} | {:.1} | {:.4} | {} | {} |",
                r.sigma,
                r.mean_return,
                r.std_return,
                r.success_rate,
                r.mean_length,
                r.violation_rate,
                r.episodes_with_violation,
                r.diverged
            );
        }
    }
    // As `rollout` does: a diverged episode ended on a non-finite state, and
    // its return is not a score. Said on stderr in both formats.
    let diverged: usize = rows.iter().map(|(_, r)| r.diverged).sum();
    if diverged > 0 {
        let total: usize = rows.iter().map(|(_, r)| r.episodes).sum();
        eprintln!(
            "warning: {diverged} of {total} episode(s) diverged (the state or an observation stopped being a finite number: \
             check the noise, faults and perturbations); their returns stop at the last finite step"
        );
    }
    for line in &recorded {
        eprintln!("{line}");
    }
    Ok(())
}

/// Flags of `cpsbench act`.
#[derive(Debug, Args)]
pub struct ActArgs {
    /// A policy file written by `cpsbench train`, an ONNX model (FILE.onnx, needs --plant), or a
    /// classical controller (`lqr`, `lqi`, `energy`, `pid`; needs --plant): its command for --obs.
    #[arg(long)]
    pub policy: PathBuf,
    /// Plant the ONNX model acts on (checks its shapes); our own files know their plant.
    #[arg(long)]
    pub plant: Option<String>,
    /// The observation, as a comma list in the plant's observation order.
    #[arg(long, allow_hyphen_values = true)]
    pub obs: String,
    /// Quantum hardware noise for a VQC policy.
    #[command(flatten)]
    pub quantum: QuantumArgs,
    /// Seed of the shot sampling (with --shots); without --shots the output is exact.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs `cpsbench act`: prints π(·|obs) (and a VQC's raw readout) as JSON.
pub fn run_act(a: ActArgs) -> anyhow::Result<()> {
    let controller = a
        .policy
        .to_str()
        .filter(|p| cpsbench::control::CONTROLLERS.contains(p));
    let mut policy = if let Some(c) = controller {
        open_controller(c, a.plant.as_deref(), Backend::default())?.policy
    } else if onnx::is_onnx_path(&a.policy) || a.plant.is_some() {
        open_policy(&a.policy, a.plant.as_deref())?.policy
    } else {
        store::load(&a.policy)?.policy
    };
    let obs: Vec<f64> = a
        .obs
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| anyhow::anyhow!("--obs: `{}` is not a number", t.trim()))
        })
        .collect::<Result<_, _>>()?;
    if let Some(x) = obs.iter().find(|x| !x.is_finite()) {
        anyhow::bail!("--obs values must be finite numbers, got {x}");
    }
    let hardware = a.quantum.apply(policy.as_mut())?;
    let p = policy.as_mut();
    if obs.len() != p.obs_dim() {
        anyhow::bail!(
            "--obs needs {} values for this policy, got {}",
            p.obs_dim(),
            obs.len()
        );
    }
    let mut logits = vec![0.0; p.num_actions()];
    // Shots are sampled only from a readout stream; without one the readout is exact.
    let mut shots_rng = cpsbench::rng::stream(a.seed, "act-readout");
    let noise = a.quantum.shots.is_some().then_some(&mut shots_rng);
    p.logits(&obs, noise, &mut logits);
    // JSON has no NaN or infinity (serde_json would print `null`): a policy
    // whose output is not finite is reported as what it is, with exit 1.
    let finite = |what: &str, v: &[f64]| -> anyhow::Result<()> {
        if v.iter().any(|x| !x.is_finite()) {
            anyhow::bail!(
                "the policy {} gave non-finite {what} {v:?} for --obs {obs:?} (a damaged or diverged policy)",
                a.policy.display()
            );
        }
        Ok(())
    };
    finite(
        if p.continuous() {
            "mean command"
        } else {
            "logits"
        },
        &logits,
    )?;
    let mut out = if p.continuous() {
        // A continuous policy: the mean command, and σ per dimension (none for a controller).
        let std: Option<Vec<f64>> = p.log_std().map(|l| l.iter().map(|x| x.exp()).collect());
        finite("standard deviations", std.as_deref().unwrap_or(&[]))?;
        serde_json::json!({
            "kind": p.kind(),
            "obs": obs,
            "mean": logits,
            "std": std,
            "greedy_command": logits,
        })
    } else {
        let mut probs = vec![0.0; logits.len()];
        cpsbench::policy::softmax(&logits, &mut probs);
        finite("probabilities", &probs)?;
        serde_json::json!({
            "kind": p.kind(),
            "obs": obs,
            "logits": logits,
            "probs": probs,
            "greedy_action": cpsbench::policy::argmax(&probs),
        })
    };
    if let Some(r) = p.last_readout() {
        out["readout"] = serde_json::json!(r);
    }
    if let Some(h) = hardware {
        out["hardware"] = serde_json::json!(h);
    }
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
