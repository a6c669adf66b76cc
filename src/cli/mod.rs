//! The command line: clap definitions and dispatch into the library. This is
//! a module of the `cpsbench` binary, not of the library: the library knows no
//! flags, and its errors name config fields, which this layer maps to flags.
//!
//! Each subcommand's flags live in one struct whose doc comments are its
//! `--help`; the work itself is done by library functions so tests and other
//! tools can call them without the binary.

mod bench;
mod devices;
mod errors;
mod eval;
mod leaderboard;
mod linearize;
mod matrix;
mod plants;
mod protocol;
mod replay;
mod rollout;
mod score;
mod train;
mod values;

use clap::{Args, Parser, Subcommand};

use cpsbench::noise::{DropoutFallback, NoiseConfig, parse_inline, parse_list};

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
    /// List the quantum-device noise models, or print one device's calibration, derived noise and source.
    Devices(devices::DevicesArgs),
    /// Print the evaluation protocol and its fixed reference scores (random, best classical), or recompute them.
    Protocol(protocol::ProtocolArgs),
    /// Score a folder of outside ONNX models (DIR/<plant>/<agent>_s<seed>.onnx) by the protocol.
    Score(score::ScoreArgs),
    /// Linearise a plant at an operating point: A, B, C, D, ranks, eigenvalues and the LQR gain.
    Linearize(linearize::LinearizeArgs),
    /// Rank matrix results and score files on one table of normalised scores (IQM with 95% CI).
    Leaderboard(leaderboard::LeaderboardArgs),
    /// Run episodes of a fixed controller on a plant and summarise (optionally dump every step to CSV).
    Rollout(rollout::RolloutArgs),
    /// Draw episodes of a controller or policy on a plant as an animated GIF (`rollout --gif`).
    Render(rollout::RenderArgs),
    /// Train an MLP or VQC policy with REINFORCE; writes config.json, reward_log.csv and the policy.
    Train(Box<train::TrainArgs>),
    /// Evaluate a saved policy: M rollouts per observation-noise level σ and seed.
    Eval(eval::EvalArgs),
    /// Print a saved policy's action probabilities for one observation (on a continuous plant:
    /// its mean command and σ), as JSON.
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
    /// Time each plant's own step and a training run of each agent on it, per environment step.
    Bench(bench::BenchArgs),
}

/// Noise and fault flags shared by every command that runs a plant. Unset
/// flags keep `NoiseConfig::default()` (off) or the plant file's default.
#[derive(Debug, Clone, Args, Default)]
pub struct NoiseArgs {
    /// The paper's observation noise σ: ε ~ N(0, σ²I) added to every observation dimension
    /// [default: 0].
    #[arg(long, value_name = "SIGMA", allow_negative_numbers = true)]
    pub noise: Option<f64>,
    /// Process/measurement noise and CPS faults.
    #[command(flatten)]
    pub faults: FaultArgs,
}

/// Process/measurement noise and CPS fault flags (everything but σ).
#[derive(Debug, Clone, Args, Default)]
pub struct FaultArgs {
    /// Process-noise std w_t per state dimension. Acts on rates (velocities) only: a comma
    /// list gives 0 for every position state; one value applies to every rate state and
    /// leaves the positions at 0. Default: the plant file's.
    #[arg(long, value_name = "STD[,STD...]", allow_hyphen_values = true)]
    pub process_noise: Option<String>,
    /// Measurement-noise std v_t per observation dimension (comma list, or one value for all).
    /// Default: the plant file's.
    #[arg(long, value_name = "STD[,STD...]", allow_hyphen_values = true)]
    pub obs_noise: Option<String>,
    /// Sensor delay: the observation the agent gets is this many steps old [default: 0].
    #[arg(long, value_name = "STEPS")]
    pub sensor_delay: Option<usize>,
    /// Sensor quantisation resolution per observation dimension (comma list or one value; 0 = off).
    #[arg(long, value_name = "RES[,RES...]", allow_hyphen_values = true)]
    pub quantization: Option<String>,
    /// Probability that the sensor repeats its previous observation [default: 0].
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    pub sensor_dropout: Option<f64>,
    /// Probability that a commanded action is dropped [default: 0].
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    pub actuator_dropout: Option<f64>,
    /// What a dropped action becomes: the no-op action, or the last applied action
    /// [default: noop].
    #[arg(long, value_name = "WHAT", value_parser = values::dropout_fallback())]
    pub dropout_fallback: Option<DropoutFallback>,
    /// Clamp every actuator level to ±this value (actuator saturation).
    #[arg(long, value_name = "LEVEL", allow_negative_numbers = true)]
    pub actuator_saturation: Option<f64>,
    /// A sensor or actuator fault, as a TOML inline table; repeat for several. Fields: kind,
    /// obs or actuator (by name; all if absent), value, steps/max_steps (delays), fallback
    /// ("zero"|"hold", dropouts), onset (step), duration (steps), probability (per step).
    /// Kinds: sensor-bias, sensor-drift, sensor-gain, sensor-noise, sensor-stuck,
    /// sensor-dropout, sensor-delay, packet-loss, loss-of-effectiveness, lock-in-place,
    /// hard-over, actuator-float, actuator-dropout, actuator-saturation, rate-limit,
    /// actuator-delay. E.g. '{kind = "sensor-bias", obs = "theta", value = 0.02, onset = 100}'.
    #[arg(long = "fault", value_name = "TABLE")]
    pub fault: Vec<String>,
    /// A force or torque on a named body, applied by the physics engine (rapier backend), as a
    /// TOML inline table; repeat for several. Kinds: impulse (at, impulse = [jx, jy],
    /// angular_impulse), step, periodic (frequency, phase) and white-noise (force = [fx, fy],
    /// torque; std for white noise), each with body, optional point (body frame), onset,
    /// duration. E.g. '{kind = "impulse", body = "pole", at = 50, impulse = [0.5, 0.0]}'.
    #[arg(long = "disturb", value_name = "TABLE")]
    pub disturb: Vec<String>,
    /// Model mismatch: a physical parameter changed from the plant file's, as a TOML inline
    /// table; repeat for several. param: bodies.NAME.mass, bodies.NAME.scale (size factor),
    /// bodies.NAME.friction, joints.NAME.damping, actuators.NAME.strength (force factor) or
    /// gravity; then value = V (fixed), scale = K (factor on the declared value), or
    /// dist = "uniform" (low, high) / "normal" (mean, std; clipped to low/high) drawn per
    /// episode, or a schedule across episodes: dist = "drift" (start, rate), "cyclic" (start,
    /// amplitude, period) or "random-walk" (start, std), clipped to low/high.
    /// E.g. '{param = "bodies.pole.mass", dist = "uniform", low = 0.05, high = 0.3}'.
    #[arg(long = "perturb", value_name = "TABLE")]
    pub perturb: Vec<String>,
    /// A difficulty level declared by the plant file (`[levels.NAME]`: easy, medium, hard; see
    /// `cpsbench plants NAME`), or `none`. The other noise and fault flags go on top of it:
    /// a value given replaces the level's, --fault/--disturb/--perturb add to its lists.
    #[arg(long, value_name = "NAME")]
    pub level: Option<String>,
}

impl NoiseArgs {
    /// Converts the flags into a validated [`NoiseConfig`].
    pub fn to_config(&self) -> anyhow::Result<NoiseConfig> {
        let mut cfg = self.faults.unvalidated()?;
        if let Some(s) = self.noise {
            cfg.sigma = s;
        }
        cfg.validate().map_err(|e| errors::noise_flags(e.into()))?;
        Ok(cfg)
    }
}

impl FaultArgs {
    /// Converts the flags into a validated [`NoiseConfig`] with σ = 0.
    pub fn to_config(&self) -> anyhow::Result<NoiseConfig> {
        let cfg = self.unvalidated()?;
        cfg.validate().map_err(|e| errors::noise_flags(e.into()))?;
        Ok(cfg)
    }

    /// The flags given, over [`NoiseConfig::default`].
    fn unvalidated(&self) -> anyhow::Result<NoiseConfig> {
        let list =
            |v: &Option<String>, flag: &str| v.as_deref().map(|s| parse_list(s, flag)).transpose();
        let mut cfg = NoiseConfig::default();
        if self.process_noise.is_some() {
            cfg.process_noise = list(&self.process_noise, "--process-noise")?;
        }
        if self.obs_noise.is_some() {
            cfg.obs_noise = list(&self.obs_noise, "--obs-noise")?;
        }
        if self.quantization.is_some() {
            cfg.quantization = list(&self.quantization, "--quantization")?;
        }
        if let Some(v) = self.sensor_delay {
            cfg.sensor_delay = v;
        }
        if let Some(v) = self.sensor_dropout {
            cfg.sensor_dropout = v;
        }
        if let Some(v) = self.actuator_dropout {
            cfg.actuator_dropout = v;
        }
        if let Some(v) = self.dropout_fallback {
            cfg.dropout_fallback = v;
        }
        if self.actuator_saturation.is_some() {
            cfg.actuator_saturation = self.actuator_saturation;
        }
        for f in &self.fault {
            cfg.faults.push(parse_inline(f, "--fault")?);
        }
        for d in &self.disturb {
            cfg.disturbances.push(parse_inline(d, "--disturb")?);
        }
        for p in &self.perturb {
            cfg.perturbations.push(parse_inline(p, "--perturb")?);
        }
        cfg.level = self.level.clone();
        Ok(cfg)
    }
}

/// Parses the process's command line and runs it; returns the exit code.
pub fn main() -> i32 {
    use clap::{CommandFactory, FromArgMatches};
    let matches = train::show_defaults(Cli::command()).get_matches();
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
fn run(cli: Cli, given: &[String]) -> i32 {
    let result = match cli.command {
        Command::Plants(a) => plants::run(a),
        Command::Devices(a) => devices::run(a),
        Command::Protocol(a) => protocol::run(a),
        Command::Score(a) => score::run(a),
        Command::Leaderboard(a) => leaderboard::run(a),
        Command::Linearize(a) => linearize::run(a),
        Command::Rollout(a) => rollout::run(a),
        Command::Render(a) => rollout::run_render(a),
        Command::Train(a) => train::run(*a, given),
        Command::Eval(a) => eval::run(a),
        Command::Act(a) => eval::run_act(a),
        Command::Replay(a) => replay::run(a),
        Command::Matrix(a) => matrix::run(a),
        Command::Merge(a) => matrix::run_merge(a),
        Command::Report(a) => matrix::run_report(a),
        Command::Reproduce(a) => matrix::run_reproduce(a),
        Command::Bench(a) => bench::run(a),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {}", errors::for_humans(&e));
            1
        }
    }
}
