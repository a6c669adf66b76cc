//! `cpsbench bench`: per-step training cost beside the plant's own step cost,
//! for every plant (or the ones named).

use std::sync::Arc;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use cpsbench::cost;
use cpsbench::plant::{Backend, spec};

/// Flags of `cpsbench bench`.
#[derive(Debug, Args)]
#[command(after_help = "\
For each plant, in one process and one after the other: the plant's own step (uniformly random
actions through the full Env step, resets included), the same step with 16 envs in lock-step
(\"batch of 16\": their plants share one rapier world unless the plant has contact bodies, as in
batched evaluation and the vector env), then a whole training run of each agent
preset, divided by its environment steps. \"learner\" is the difference: what the policy's
forward and backward passes, the critic, sampling and the update add per step. Absolute figures
move with the machine's load; the ratios within one run are what to compare. On plants with
contacts (ball-beam, mountain-car) a step's cost depends on the state, and random actions visit
other states than a learning policy, so the learner column is approximate there. A short run
measures early training, whose episodes are short, so the once-per-episode update (Adam over
every parameter) weighs more per step; --episodes 300 gives CartPole's steadier per-step cost.

Example:
  cpsbench bench --plants cartpole,acrobot --agents mlp-64+critic,vqc-paper --episodes 50")]
pub struct BenchArgs {
    /// Comma-separated plant names or files [default: every built-in plant].
    #[arg(long, value_name = "P1,P2", value_delimiter = ',')]
    pub plants: Vec<String>,
    /// Comma-separated agent presets to train (see `cpsbench train --help` for the names).
    #[arg(
        long,
        value_name = "A1,A2",
        value_delimiter = ',',
        default_value = "mlp-64,mlp-64+critic,vqc-paper,vqc-reupload"
    )]
    pub agents: Vec<String>,
    /// Training episodes per agent and plant.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub episodes: u64,
    /// Plant steps timed for the plant's own step cost (at least; whole episodes).
    #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    pub steps: u64,
    /// Physics backend: rapier or reference.
    #[arg(long, value_enum, default_value = "rapier")]
    pub backend: BackendArg,
    /// Times each measurement this many times, interleaved (plant, agents, plant, agents, …),
    /// and reports the medians: a shared machine's load comes and goes.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=100))]
    pub repeat: u64,
    /// Print the figures as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `--backend` values.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum BackendArg {
    /// The rapier2d multibody world.
    Rapier,
    /// The closed-form equations.
    Reference,
}

/// One plant's figures.
#[derive(Debug)]
struct Row {
    plant: String,
    plant_step: cost::StepCost,
    /// The plant's step with [`cost::BATCH`] envs in lock-step.
    batched: cost::StepCost,
    /// Per agent, in `--agents` order: its cost, or why it does not apply here.
    training: Vec<Result<cost::TrainCost, String>>,
}

/// Measures and prints.
pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    let backend = match a.backend {
        BackendArg::Rapier => Backend::Rapier,
        BackendArg::Reference => Backend::Reference,
    };
    let plants: Vec<String> = if a.plants.is_empty() {
        spec::builtin().iter().map(|(n, _)| n.to_string()).collect()
    } else {
        a.plants.clone()
    };
    // Check every name before the first measurement, so a typo costs nothing.
    // An unknown preset is an error; a preset that does not fit a plant (a
    // two-action readout on a three-action plant) is skipped and said so.
    for ag in &a.agents {
        cpsbench::train::resolve::preset_layer(ag)
            .map_err(|e| anyhow::anyhow!("--agents: {e:#}"))?;
    }
    let mut specs = Vec::new();
    for p in &plants {
        let s = Arc::new(spec::resolve(p).map_err(|e| anyhow::anyhow!("--plants: {e:#}"))?);
        let fits: Vec<Result<(), String>> = a
            .agents
            .iter()
            .map(|ag| {
                cost::preset_config(&s, ag, a.episodes as usize, backend)
                    .map(|_| ())
                    .map_err(|e| format!("{e:#}"))
            })
            .collect();
        specs.push((s, fits));
    }
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new((specs.len() * (2 + a.agents.len())) as u64 * a.repeat)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} [{elapsed_precise}]")
            .expect("static template"),
    );
    let mut rows = Vec::new();
    for (s, fits) in &specs {
        let mut plant_runs = Vec::new();
        let mut batched_runs = Vec::new();
        let mut train_runs: Vec<Vec<cost::TrainCost>> = vec![Vec::new(); a.agents.len()];
        for _ in 0..a.repeat {
            bar.set_message(format!("{}: plant step", s.name()));
            plant_runs.push(cost::plant_step(s, backend, a.steps as usize)?);
            bar.inc(1);
            bar.set_message(format!(
                "{}: plant step, batch of {}",
                s.name(),
                cost::BATCH
            ));
            batched_runs.push(cost::batched_plant_step(
                s,
                backend,
                a.steps as usize,
                cost::BATCH,
            )?);
            bar.inc(1);
            for ((ag, fit), runs) in a.agents.iter().zip(fits).zip(&mut train_runs) {
                bar.set_message(format!("{}: training {ag}", s.name()));
                if fit.is_ok() {
                    runs.push(cost::train_step(s, backend, ag, a.episodes as usize)?);
                }
                bar.inc(1);
            }
        }
        let training = fits
            .iter()
            .zip(train_runs)
            .map(|(fit, runs)| match fit {
                Ok(()) => Ok(median_by(runs, |t| t.us_per_step)),
                Err(why) => Err(why.clone()),
            })
            .collect();
        rows.push(Row {
            plant: s.name().to_string(),
            plant_step: median_by(plant_runs, |c| c.us_per_step),
            batched: median_by(batched_runs, |c| c.us_per_step),
            training,
        });
    }
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&json(&rows, &a.agents))?);
    } else {
        print!("{}", table(&rows, &a.agents, a.episodes, a.repeat));
    }
    Ok(())
}

/// The figures as JSON: per plant, its step cost and per agent either the
/// training cost or `skipped` with the reason.
fn json(rows: &[Row], agents: &[String]) -> serde_json::Value {
    let plants: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            let training: Vec<serde_json::Value> = agents
                .iter()
                .zip(&r.training)
                .map(|(ag, t)| match t {
                    Ok(t) => serde_json::json!({
                        "agent": ag,
                        "us_per_step": t.us_per_step,
                        "learner_us_per_step": t.us_per_step - r.plant_step.us_per_step,
                        "env_steps": t.env_steps,
                        "seconds": t.seconds,
                    }),
                    Err(why) => serde_json::json!({"agent": ag, "skipped": why}),
                })
                .collect();
            serde_json::json!({
                "plant": r.plant,
                "plant_step": r.plant_step,
                "batched_plant_step": {
                    "batch": cost::BATCH,
                    "us_per_step": r.batched.us_per_step,
                    "steps": r.batched.steps,
                },
                "training": training,
            })
        })
        .collect();
    serde_json::Value::Array(plants)
}

/// The run whose `key` is the median (the upper one of an even count).
fn median_by<T>(mut runs: Vec<T>, key: impl Fn(&T) -> f64) -> T {
    runs.sort_by(|x, y| key(x).total_cmp(&key(y)));
    let mid = runs.len() / 2;
    runs.swap_remove(mid)
}

/// The human-readable table: µs per step of the plant, then per agent the
/// whole training step and the learner's share.
fn table(rows: &[Row], agents: &[String], episodes: u64, repeat: u64) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "µs per environment step (medians of {repeat} interleaved runs): the plant alone, the plant with {} envs in lock-step, then training ({episodes} episodes) = plant + learner",
        cost::BATCH
    );
    let w = rows.iter().map(|r| r.plant.len()).max().unwrap_or(5).max(5);
    let batch = format!("batch of {}", cost::BATCH);
    let _ = write!(s, "{:w$}  {:>10}  {batch:>11}", "plant", "plant step");
    for ag in agents {
        let _ = write!(s, "  {:>28}", format!("{ag}: train (learner)"));
    }
    s.push('\n');
    for r in rows {
        let _ = write!(
            s,
            "{:w$}  {:>10.2}  {:>11.2}",
            r.plant, r.plant_step.us_per_step, r.batched.us_per_step
        );
        for t in &r.training {
            let cell = match t {
                Ok(t) => {
                    let learner = t.us_per_step - r.plant_step.us_per_step;
                    format!("{:.2} ({learner:+.2})", t.us_per_step)
                }
                Err(_) => "n/a".to_string(),
            };
            let _ = write!(s, "  {cell:>28}");
        }
        s.push('\n');
    }
    for r in rows {
        for (ag, t) in agents.iter().zip(&r.training) {
            if let Err(why) = t {
                let _ = writeln!(s, "n/a: {ag} on {}: {why}", r.plant);
            }
        }
    }
    s
}
