//! The command line: clap definitions and dispatch into the library.
//!
//! Each subcommand's flags live in one struct whose doc comments are its
//! `--help`; the work itself is done by library functions so tests and other
//! tools can call them without the binary.

mod eval;
mod matrix;
mod plants;
mod replay;
mod rollout;
mod train;

use clap::{Args, Parser, Subcommand};

use crate::noise::{DropoutFallback, NoiseConfig, parse_list};

/// cpsbench — a physics-backed benchmark suite for adaptive control of cyber-physical systems.
///
/// Plants are rigid-body systems in rapier2d declared in envs/*.toml; agents are an MLP and a
/// variational quantum circuit trained by REINFORCE.
#[derive(Debug, Parser)]
#[command(name = "cpsbench", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// List the plants, or print one plant's card.
    Plants(plants::PlantsArgs),
    /// Run episodes of a fixed controller on a plant and summarise (optionally dump every step to CSV).
    Rollout(rollout::RolloutArgs),
    /// Train an MLP or VQC policy with REINFORCE; writes config.json, reward_log.csv and the policy.
    Train(Box<train::TrainArgs>),
    /// Evaluate a saved policy: M rollouts per observation-noise level σ and seed.
    Eval(eval::EvalArgs),
    /// Print a saved policy's action probabilities for one observation, as JSON.
    Act(eval::ActArgs),
    /// Open a recording (.rrd) in the Rerun viewer, or say how to install the matching viewer.
    Replay(replay::ReplayArgs),
    /// Run a benchmark matrix (plants × agents × seeds × noise) in parallel, resumable and shardable.
    Matrix(matrix::MatrixArgs),
    /// Combine the output directories of matrix shards into one result.
    Merge(matrix::MergeArgs),
    /// Write the tables and plots of a matrix result into DIR/report/.
    Report(matrix::ReportArgs),
    /// Regenerate the paper's whole study (assets/matrices/paper.toml) into results/paper/.
    Reproduce(matrix::ReproduceArgs),
}

/// Noise and fault flags shared by every command that runs a plant.
#[derive(Debug, Clone, Args, Default)]
pub struct NoiseArgs {
    /// The paper's observation noise σ: ε ~ N(0, σ²I) added to every observation dimension.
    #[arg(
        long,
        value_name = "SIGMA",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub noise: f64,
    /// Process/measurement noise and CPS faults.
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// Process/measurement noise and CPS fault flags (everything but σ).
#[derive(Debug, Clone, Args, Default)]
pub struct FaultArgs {
    /// Process-noise std w_t per state dimension (comma list, or one value for all).
    /// Acts on rates (velocities) only; give 0 for position states. Default: the plant file's.
    #[arg(long, value_name = "STD[,STD...]")]
    pub process_noise: Option<String>,
    /// Measurement-noise std v_t per observation dimension (comma list, or one value for all).
    /// Default: the plant file's.
    #[arg(long, value_name = "STD[,STD...]")]
    pub obs_noise: Option<String>,
    /// Sensor delay: the observation the agent gets is this many steps old.
    #[arg(long, value_name = "STEPS", default_value_t = 0)]
    pub sensor_delay: usize,
    /// Sensor quantisation resolution per observation dimension (comma list or one value; 0 = off).
    #[arg(long, value_name = "RES[,RES...]")]
    pub quantization: Option<String>,
    /// Probability that the sensor repeats its previous observation.
    #[arg(
        long,
        value_name = "P",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub sensor_dropout: f64,
    /// Probability that a commanded action is dropped.
    #[arg(
        long,
        value_name = "P",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub actuator_dropout: f64,
    /// What a dropped action becomes: the no-op action, or the last applied action.
    #[arg(long, value_enum, default_value_t = FallbackArg::Noop)]
    pub dropout_fallback: FallbackArg,
    /// Clamp every actuator level to ±this value (actuator saturation).
    #[arg(long, value_name = "LEVEL", allow_negative_numbers = true)]
    pub actuator_saturation: Option<f64>,
}

/// CLI spelling of [`DropoutFallback`].
#[derive(Debug, Clone, Copy, clap::ValueEnum, Default)]
pub enum FallbackArg {
    /// The plant's no-op action.
    #[default]
    Noop,
    /// The previously applied action.
    Last,
}

impl NoiseArgs {
    /// Converts the flags into a validated [`NoiseConfig`].
    pub fn to_config(&self) -> anyhow::Result<NoiseConfig> {
        let cfg = NoiseConfig {
            sigma: self.noise,
            ..self.faults.to_config()?
        };
        cfg.validate().map_err(|e| noise_flag_error(e.into()))?;
        Ok(cfg)
    }
}

impl FaultArgs {
    /// Converts the flags into a validated [`NoiseConfig`] with σ = 0.
    pub fn to_config(&self) -> anyhow::Result<NoiseConfig> {
        let cfg = NoiseConfig {
            process_noise: self
                .process_noise
                .as_deref()
                .map(|s| parse_list(s, "--process-noise"))
                .transpose()?,
            obs_noise: self
                .obs_noise
                .as_deref()
                .map(|s| parse_list(s, "--obs-noise"))
                .transpose()?,
            sigma: 0.0,
            sensor_delay: self.sensor_delay,
            quantization: self
                .quantization
                .as_deref()
                .map(|s| parse_list(s, "--quantization"))
                .transpose()?,
            sensor_dropout: self.sensor_dropout,
            actuator_dropout: self.actuator_dropout,
            dropout_fallback: match self.dropout_fallback {
                FallbackArg::Noop => DropoutFallback::Noop,
                FallbackArg::Last => DropoutFallback::Last,
            },
            actuator_saturation: self.actuator_saturation,
        };
        cfg.validate().map_err(|e| noise_flag_error(e.into()))?;
        Ok(cfg)
    }
}

/// Spells a [`crate::noise::FieldError`] of a flag-built [`NoiseConfig`] with
/// the flag's name (`sigma` is `--noise`, `obs_noise` is `--obs-noise`, …).
pub(crate) fn noise_flag_error(e: anyhow::Error) -> anyhow::Error {
    match e.downcast_ref::<crate::noise::FieldError>() {
        Some(f) if f.field == "sigma" => anyhow::anyhow!("--noise {}", f.message),
        Some(f) => anyhow::anyhow!("--{}: {}", f.field.replace('_', "-"), f.message),
        None => e,
    }
}

/// Parses the process's command line and runs it; returns the exit code.
pub fn main() -> i32 {
    use clap::{CommandFactory, FromArgMatches};
    let matches = Cli::command().get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    // Flags given explicitly on the command line (not defaults), per subcommand.
    let given: Vec<String> = matches
        .subcommand()
        .map(|(_, m)| {
            m.ids()
                .filter(|id| {
                    m.value_source(id.as_str()) == Some(clap::parser::ValueSource::CommandLine)
                })
                .map(|id| id.as_str().to_string())
                .collect()
        })
        .unwrap_or_default();
    run(cli, &given)
}

/// Runs a parsed command line; `given` lists the flags set explicitly. Returns the exit code.
pub fn run(cli: Cli, given: &[String]) -> i32 {
    let result = match cli.command {
        Command::Plants(a) => plants::run(a),
        Command::Rollout(a) => rollout::run(a),
        Command::Train(a) => train::run(*a, given),
        Command::Eval(a) => eval::run(a),
        Command::Act(a) => eval::run_act(a),
        Command::Replay(a) => replay::run(a),
        Command::Matrix(a) => matrix::run(a),
        Command::Merge(a) => matrix::run_merge(a),
        Command::Report(a) => matrix::run_report(a),
        Command::Reproduce(a) => matrix::run_reproduce(a),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            1
        }
    }
}
