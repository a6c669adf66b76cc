//! `cpsbench train`: one training run into `<out>/<exp>/`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use super::FaultArgs;
use crate::plant::spec;
use crate::train::{self, EpisodeLog, Observer, RunConfig, TrainConfig, save_run};

/// Flags of `cpsbench train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Training options.
    #[command(flatten)]
    pub config: TrainConfig,
    /// Experiment name: the run is written to `<out>/<exp>/`.
    #[arg(long, default_value = "run")]
    pub exp: String,
    /// Output folder for runs.
    #[arg(long, default_value = "results/runs")]
    pub out: PathBuf,
    /// Rerun the configuration stored in a run's config.json (gives a bit-identical reward_log.csv).
    /// Only --exp, --out and --quiet may be combined with it.
    #[arg(long, value_name = "config.json")]
    pub from_config: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Write a Rerun recording of the run to `<out>/<exp>/train.rrd`: return (and MA(10)), loss,
    /// gradient norm and learning rate per episode, and the plant step by step for the episodes
    /// chosen by --record-every. Does not change any result.
    #[arg(long)]
    pub record: bool,
    /// With --record: record the plant for the first and the last episode and every K-th one.
    #[arg(long, value_name = "K", default_value_t = 50, requires = "record")]
    pub record_every: usize,
    /// Noise and fault settings during training (besides --noise).
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// Runs `cpsbench train`.
pub fn run(a: TrainArgs, given: &[String]) -> anyhow::Result<()> {
    let (cfg, noise) = match &a.from_config {
        Some(p) => {
            let allowed = [
                "from_config",
                "exp",
                "out",
                "quiet",
                "record",
                "record_every",
            ];
            if let Some(bad) = given.iter().find(|g| !allowed.contains(&g.as_str())) {
                anyhow::bail!(
                    "--{} cannot be combined with --from-config (the file fixes the whole configuration)",
                    bad.replace('_', "-")
                );
            }
            let text = std::fs::read_to_string(p)
                .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", p.display()))?;
            let rc: RunConfig =
                serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            (rc.train, rc.noise)
        }
        None => (
            with_plant_defaults(&a.config, given)?,
            a.faults.to_config()?,
        ),
    };
    cfg.validate()?;
    let spec = Arc::new(spec::resolve(&cfg.plant)?);
    let dir = train::run_dir(&a.out, &a.exp);
    crate::io::ensure_writable_dir(&dir)?;
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(cfg.episodes as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} {prefix} [{bar:30}] {pos}/{len} episodes  {msg}  ({elapsed}, ETA {eta})",
        )
        .expect("template")
        .progress_chars("=> "),
    );
    bar.set_prefix(format!("{} {:?}", spec.name(), cfg.agent).to_lowercase());
    let mut prog = Progress {
        bar: bar.clone(),
        recent: Vec::new(),
    };
    if a.record_every == 0 {
        anyhow::bail!("--record-every must be at least 1");
    }
    let mut recorder = if a.record {
        Some(crate::record::TrainRecorder::new(
            &spec,
            cfg.backend,
            &crate::record::RecordMeta {
                agent: format!("{:?}", cfg.agent).to_lowercase(),
                seed: cfg.seed,
                title: format!(
                    "{} {:?} training `{}`, seed {}",
                    spec.name(),
                    cfg.agent,
                    a.exp,
                    cfg.seed
                ),
                ..Default::default()
            },
            cfg.episodes,
            cfg.noise,
            crate::record::RecordEvery(a.record_every),
        )?)
    } else {
        None
    };
    let outcome = match recorder.as_mut() {
        Some(r) => train::train(&cfg, spec.clone(), &noise, &mut Both(&mut prog, r))?,
        None => train::train(&cfg, spec.clone(), &noise, &mut prog)?,
    };
    bar.finish_and_clear();
    let rc = RunConfig {
        cpsbench_version: env!("CARGO_PKG_VERSION").into(),
        exp: a.exp.clone(),
        train: cfg.clone(),
        noise,
        plant_source: spec.source.clone(),
        num_params: outcome.policy.num_params(),
    };
    save_run(&dir, &rc, &outcome)?;
    print_summary(&dir, &rc, &outcome.log, outcome.seconds, outcome.env_steps);
    if let Some(r) = recorder {
        let p = dir.join("train.rrd");
        let bytes = r.save(&p)?;
        println!(
            "wrote {} ({bytes} bytes); open it with: cpsbench replay {}",
            p.display(),
            p.display()
        );
    }
    Ok(())
}

/// Forwards every hook to two observers (the progress bar and the recorder).
struct Both<'a>(&'a mut dyn Observer, &'a mut dyn Observer);

impl Observer for Both<'_> {
    fn episode_done(&mut self, row: &EpisodeLog) {
        self.0.episode_done(row);
        self.1.episode_done(row);
    }
    fn wants_steps(&self, e: usize) -> bool {
        self.0.wants_steps(e) || self.1.wants_steps(e)
    }
    fn step(
        &mut self,
        e: usize,
        env: &mut crate::plant::Env,
        action: Option<usize>,
        probs: &[f64],
        readout: Option<&[f64]>,
        reward: f64,
    ) {
        for o in [&mut *self.0, &mut *self.1] {
            if o.wants_steps(e) {
                o.step(e, env, action, probs, readout, reward);
            }
        }
    }
}

fn print_summary(dir: &Path, rc: &RunConfig, log: &[EpisodeLog], seconds: f64, steps: usize) {
    let n = log.len();
    let last: Vec<f64> = log[n.saturating_sub(100)..].iter().map(|r| r.ret).collect();
    let ma10: f64 = log[n.saturating_sub(10)..]
        .iter()
        .map(|r| r.ret)
        .sum::<f64>()
        / log[n.saturating_sub(10)..].len() as f64;
    let (m, s) = crate::rollout::mean_std(&last);
    println!(
        "trained {:?} ({} parameters) on {} for {} episodes in {:.2} s ({} env steps, {:.2} µs/step)",
        rc.train.agent,
        rc.num_params,
        rc.train.plant,
        n,
        seconds,
        steps,
        seconds * 1e6 / steps.max(1) as f64
    );
    println!(
        "training return: last-{} mean {m:.1} ± {s:.1}, final MA(10) {ma10:.1}",
        last.len()
    );
    println!(
        "wrote {}/{{config.json, reward_log.csv, timing.json, policy_*.safetensors}}",
        dir.display()
    );
    println!(
        "evaluate with: cpsbench eval --policy {}/policy_{}.safetensors",
        dir.display(),
        if rc.train.agent == crate::train::AgentKind::Classical {
            "classical"
        } else {
            "quantum"
        }
    );
}

struct Progress {
    bar: ProgressBar,
    recent: Vec<f64>,
}

impl Observer for Progress {
    fn episode_done(&mut self, row: &EpisodeLog) {
        self.recent.push(row.ret);
        let k = self.recent.len().saturating_sub(10);
        let ma = self.recent[k..].iter().sum::<f64>() / (self.recent.len() - k) as f64;
        self.bar
            .set_message(format!("return {:.0}, MA(10) {ma:.1}", row.ret));
        self.bar.inc(1);
    }
}

/// Applies the plant file's `[defaults.train]` to every option not given on the command line.
fn with_plant_defaults(cfg: &TrainConfig, given: &[String]) -> anyhow::Result<TrainConfig> {
    let spec = spec::resolve(&cfg.plant)?;
    let Some(defaults) = crate::matrix::plant_train_defaults(&spec) else {
        return Ok(cfg.clone());
    };
    let over: toml::Table = defaults
        .into_iter()
        .filter(|(k, _)| !given.contains(k))
        .collect();
    crate::matrix::apply_overrides(cfg, &over, &format!("{} [defaults.train]", spec.source))
}
