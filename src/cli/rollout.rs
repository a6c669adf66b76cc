//! `cpsbench rollout`.

use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;

use super::{NoiseArgs, errors, values};
use cpsbench::episode::{
    Actor, ConstantActor, Dump, PolicyActor, RandomActor, ReadoutStream, ScriptedActor, Start,
    episode_seed, mean_std, run_episode,
};
use cpsbench::noise::parse_list;
use cpsbench::plant::{Backend, Env, spec};
use cpsbench::policy::{Inference, onnx};

/// Flags of `cpsbench render`: a rollout drawn into an animated GIF.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The GIF to write.
    #[arg(long, value_name = "FILE.gif")]
    pub out: PathBuf,
    /// The rollout to draw (plant, policy, episodes, seed, noise; `--gif-size`, `--gif-fps`).
    #[command(flatten)]
    pub rollout: RolloutArgs,
}

/// Runs `cpsbench render`: `rollout --gif OUT`.
pub fn run_render(mut a: RenderArgs) -> anyhow::Result<()> {
    a.rollout.gif = Some(a.out);
    run(a.rollout)
}

/// Flags of `cpsbench rollout`.
#[derive(Debug, Args)]
pub struct RolloutArgs {
    /// Plant: a name from `cpsbench plants` or a path to a plant .toml file.
    #[arg(long, default_value = "cartpole")]
    pub plant: String,
    /// Dynamics: the rapier2d multibody world, or the closed-form reference equations.
    #[arg(long, default_value = "rapier", value_parser = values::backend())]
    pub backend: Backend,
    /// Controller: `random` (uniform actions; on a continuous plant, commands uniform in its
    /// box), `zero` (the no-op action, or action 0; the zero command), `lqr`
    /// (LQR from the plant's linearisation at its `[control.lqr]` equilibrium, the action
    /// nearest to its command on a discrete plant), `energy` (swing-up / pumping from the
    /// plant's `[control.energy]`), `pid` (the `[control.pid]` cascade), `lqi` (LQR with
    /// integral action on `[control.lqi]`'s outputs),
    /// `scripted:FILE` (one action index per line; on a continuous plant one line of
    /// comma-separated commands per step, one per actuator), a trained `policy_*.safetensors` file,
    /// or an ONNX model `FILE.onnx` (input float32 [batch, obs_dim], output logits
    /// [batch, num_actions]; see docs/src/tutorials/onnx-agent.md).
    #[arg(long, default_value = "random")]
    pub policy: String,
    /// Take the most probable action of a trained (or ONNX) policy instead of sampling.
    #[arg(long)]
    pub greedy: bool,
    /// Initial state x_0 as a comma list in the plant's state order (see `cpsbench plants NAME`),
    /// instead of drawing it from the start distribution.
    #[arg(long, value_name = "X0,X1,...", allow_hyphen_values = true)]
    pub init: Option<String>,
    /// Number of episodes.
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// Seed; episode e uses a stream derived from (seed, e).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write every step (true state, observation, action, reward, flags) to this CSV file.
    #[arg(long, value_name = "FILE.csv")]
    pub dump: Option<PathBuf>,
    /// Write a Rerun recording of every episode to this file: the plant drawn at every step,
    /// true vs observed state, actions and rewards. Open it with `cpsbench replay FILE.rrd`.
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
    /// Also draw every step of the episodes into an animated GIF (software
    /// rendering, the scene the recordings show; `cpsbench render` is this flag).
    #[arg(long, value_name = "FILE.gif")]
    pub gif: Option<PathBuf>,
    /// GIF frame size in pixels, WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", default_value = "600x400")]
    pub gif_size: String,
    /// GIF frames per second (default: the plant's real time, 1/dt, at most 50).
    #[arg(long, value_name = "FPS")]
    pub gif_fps: Option<f64>,
    /// Noise and fault settings.
    #[command(flatten)]
    pub noise: NoiseArgs,
}

/// Runs the episodes and prints a summary.
pub fn run(a: RolloutArgs) -> anyhow::Result<()> {
    if a.episodes > cpsbench::eval::MAX_EVAL_EPISODES {
        anyhow::bail!(
            "--episodes must be at most {}, got {}",
            cpsbench::eval::MAX_EVAL_EPISODES,
            a.episodes
        );
    }
    if a.episodes == 0 {
        anyhow::bail!("--episodes must be at least 1");
    }
    let spec = Arc::new(spec::resolve(&a.plant)?);
    let noise = a.noise.to_config()?;
    let mut env = Env::new(spec.clone(), a.backend, &noise).map_err(errors::noise_flags)?;
    let init = a
        .init
        .as_deref()
        .map(|s| parse_list_signed(s, "--init"))
        .transpose()?;
    if let Some(i) = &init
        && i.len() != spec.state_dim()
    {
        anyhow::bail!(
            "--init needs {} values ({}), got {}",
            spec.state_dim(),
            spec.state_names().join(", "),
            i.len()
        );
    }
    let mut loaded = load_policy(&a.policy, &env)?;
    let mut actor = make_actor(&a.policy, loaded.as_deref_mut(), &env, a.seed, a.greedy)?;
    if let Some(p) = &a.dump {
        cpsbench::io::ensure_writable_dir(
            p.parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(std::path::Path::new(".")),
        )?;
    }
    if let Some(p) = &a.record {
        cpsbench::record::check_writable(p)?;
    }
    let mut recorder = match &a.record {
        Some(_) => Some(cpsbench::record::Recorder::new(
            &spec,
            a.backend,
            &cpsbench::record::RecordMeta {
                agent: a.policy.clone(),
                seed: a.seed,
                title: format!(
                    "{} rollout, policy {}, seed {}",
                    spec.name(),
                    a.policy,
                    a.seed
                ),
                ..Default::default()
            },
        )?),
        None => None,
    };
    let mut gif = match &a.gif {
        Some(p) => {
            // Refused before any episode runs, so no work is drawn for nothing.
            if p.is_dir() {
                anyhow::bail!(
                    "--gif: {} is a directory; give a file name like run.gif",
                    p.display()
                );
            }
            cpsbench::io::ensure_writable_dir(
                p.parent()
                    .filter(|d| !d.as_os_str().is_empty())
                    .unwrap_or(std::path::Path::new(".")),
            )
            .map_err(|e| anyhow::anyhow!("--gif: {e:#}"))?;
            let (w, h) = parse_size(&a.gif_size)?;
            let r = cpsbench::render::Renderer::new(&spec, a.backend, w, h)
                .map_err(|e| anyhow::anyhow!("--gif-size: {e:#}"))?;
            let fps = a.gif_fps.unwrap_or((1.0 / spec.model().dt).min(50.0));
            Some(
                cpsbench::render::GifRecorder::new(r, fps)
                    .map_err(|e| anyhow::anyhow!("--gif-fps: {e:#}"))?,
            )
        }
        None => None,
    };
    let mut dump = a.dump.as_ref().map(|_| Dump::new(&env));
    let mut results = Vec::new();
    for e in 0..a.episodes {
        let seed = episode_seed(a.seed, e as u64);
        if let Some(r) = recorder.as_mut() {
            r.begin_episode(cpsbench::record::EpisodeStart {
                index: e,
                seed,
                sigma: noise.sigma,
                label: String::new(),
            });
        }
        if let Some(d) = dump.as_mut() {
            d.episode = e;
        }
        let start = match init.as_deref() {
            Some(x0) => Start::State(x0, seed),
            None => Start::Seed(seed),
        };
        let mut watchers = ((dump.as_mut(), recorder.as_mut()), gif.as_mut());
        let r = run_episode(&mut env, actor.as_mut(), start, &mut watchers)?;
        results.push(r);
    }
    if let (Some(p), Some(d)) = (&a.dump, &dump) {
        cpsbench::io::write_text(p, &d.text)?;
    }
    let drawn = match (&a.gif, gif) {
        (Some(p), Some(g)) => {
            let frames = g.frames();
            Some((p, frames, g.save(p)?))
        }
        _ => None,
    };
    let recorded = match (&a.record, recorder) {
        (Some(p), Some(r)) => Some((p, r.save(p)?)),
        _ => None,
    };
    let returns: Vec<f64> = results.iter().map(|r| r.ret).collect();
    let lengths: Vec<f64> = results.iter().map(|r| r.length as f64).collect();
    let (m, s) = mean_std(&returns);
    let (ml, _) = mean_std(&lengths);
    let term = results.iter().filter(|r| r.terminated).count();
    let trunc = results
        .iter()
        .filter(|r| r.truncated && !r.terminated)
        .count();
    let div = results.iter().filter(|r| r.diverged).count();
    println!(
        "{} on {} ({:?} backend), policy {}, {} episode(s), seed {}",
        spec.name(),
        spec.source,
        a.backend,
        a.policy,
        a.episodes,
        a.seed
    );
    if a.episodes <= 10 {
        for (i, r) in results.iter().enumerate() {
            println!(
                "  episode {i}: return {:.3}, length {}{}",
                r.ret,
                r.length,
                if r.diverged {
                    " (diverged)"
                } else if r.terminated {
                    " (terminated)"
                } else {
                    " (truncated)"
                }
            );
        }
    }
    println!(
        "return {m:.3} ± {s:.3} (min {:.3}, max {:.3}); mean length {ml:.1}; {term} terminated, {trunc} reached the horizon{}",
        returns.iter().cloned().fold(f64::INFINITY, f64::min),
        returns.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        if div > 0 {
            format!(", {div} diverged")
        } else {
            String::new()
        }
    );
    if !env.spec().model().constraints.is_empty() {
        let steps: usize = results.iter().map(|r| r.length).sum();
        let bad: usize = results.iter().map(|r| r.violations).sum();
        println!(
            "safety constraints: {bad} of {steps} steps violated one (rate {:.4}); {} of {} episodes had a violation",
            bad as f64 / steps.max(1) as f64,
            results.iter().filter(|r| r.violations > 0).count(),
            results.len()
        );
    }
    if let Some(p) = &a.dump {
        println!("wrote {}", p.display());
    }
    if let Some((p, frames, bytes)) = drawn {
        println!("wrote {} ({frames} frames, {bytes} bytes)", p.display());
    }
    if let Some((p, bytes)) = recorded {
        println!(
            "wrote {} ({bytes} bytes); open it with: cpsbench replay {}",
            p.display(),
            p.display()
        );
    }
    Ok(())
}

/// `WIDTHxHEIGHT` of `--gif-size`.
fn parse_size(s: &str) -> anyhow::Result<(u32, u32)> {
    let bad =
        || anyhow::anyhow!("--gif-size: expected WIDTHxHEIGHT in pixels like 600x400, got `{s}`");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    Ok((
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    ))
}

/// Like [`parse_list`] but allows negative values (states, not standard deviations).
fn parse_list_signed(s: &str, flag: &str) -> anyhow::Result<Vec<f64>> {
    let v = parse_list(s, flag)?;
    if v.iter().any(|x| !x.is_finite()) {
        anyhow::bail!("{flag}: values must be finite");
    }
    Ok(v)
}

/// Loads the policy named by `--policy FILE.safetensors` or `FILE.onnx`, checking it fits the plant.
fn load_policy(name: &str, env: &Env) -> anyhow::Result<Option<Box<dyn Inference>>> {
    if cpsbench::control::CONTROLLERS.contains(&name) {
        // Computed on the backend the rollout runs (an LQR's linearisation).
        return Ok(Some(cpsbench::control::build(
            name,
            env.spec(),
            env.backend(),
        )?));
    }
    let path = std::path::Path::new(name);
    if onnx::is_onnx_path(path) {
        return Ok(Some(Box::new(onnx::OnnxPolicy::load_for(
            path,
            env.spec(),
        )?)));
    }
    if !name.ends_with(".safetensors") {
        return Ok(None);
    }
    let p = cpsbench::policy::store::load(path)?.policy;
    cpsbench::policy::check_fits(p.as_ref(), env.spec(), &format!("policy {name}"))?;
    Ok(Some(p))
}

/// Builds the actor named by `--policy` (`policy` is the loaded file, if it names one).
fn make_actor<'a>(
    name: &str,
    policy: Option<&'a mut (dyn Inference + 'static)>,
    env: &Env,
    seed: u64,
    greedy: bool,
) -> anyhow::Result<Box<dyn Actor + 'a>> {
    if let Some(p) = policy {
        return Ok(Box::new(PolicyActor::new(
            p,
            cpsbench::rng::stream(seed, "policy-actions"),
            ReadoutStream::SharedWithActions,
            greedy,
        )));
    }
    if name == "random" {
        Ok(Box::new(RandomActor::for_plant(
            cpsbench::rng::stream(seed, "random-policy"),
            env.spec(),
        )))
    } else if name == "zero" {
        Ok(Box::new(ConstantActor(env.spec().model().noop_action)))
    } else if let Some(f) = name.strip_prefix("scripted:") {
        Ok(Box::new(ScriptedActor::for_plant(f, env.spec())?))
    } else {
        anyhow::bail!(
            "unknown --policy `{name}`: expected random, zero, lqr, scripted:FILE, a policy .safetensors file or an ONNX model .onnx"
        )
    }
}
