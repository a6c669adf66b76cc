//! The files of a training run: `config.json`, `reward_log.csv`, `timing.json`
//! and the policy as `.safetensors`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{EpisodeLog, TrainConfig, TrainOutcome};
use crate::noise::NoiseConfig;
use crate::results;

/// `reward_log.csv` text (deterministic: no wall-clock column).
pub fn reward_log_csv(log: &[EpisodeLog]) -> String {
    results::csv_text(log)
}

/// Where `cpsbench train` writes: `<out>/<exp>/`.
pub fn run_dir(out: &Path, exp: &str) -> PathBuf {
    out.join(exp)
}

/// Checks that an experiment name can be the run's folder, so `<out>/<exp>/`
/// stays inside `out`: the rule of [`crate::names`], as for every name that
/// becomes a path.
pub fn check_exp_name(exp: &str) -> anyhow::Result<()> {
    crate::names::check(exp).map_err(|why| {
        anyhow::anyhow!(
            "`exp` {exp:?} {why}, and it becomes the run's folder; use {}",
            crate::names::RULE
        )
    })
}

/// The files of an earlier run in `dir` that a new run would replace or leave
/// stale beside its own: `config.json`, every `policy_*.safetensors`, `train.rrd`,
/// `reward_log.csv`, `timing.json`. Empty when `dir` holds no run.
pub fn previous_run_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => anyhow::bail!("cannot list {}: {e}", dir.display()),
    };
    let mut found = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|e| anyhow::anyhow!("cannot list {}: {e}", dir.display()))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let ours = matches!(
            name.as_str(),
            "config.json" | "train.rrd" | "reward_log.csv" | "timing.json"
        ) || (name.starts_with("policy_") && name.ends_with(".safetensors"));
        if ours {
            found.push(entry.path());
        }
    }
    found.sort();
    Ok(found)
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
    /// Trained parameters of the policy (what acts; for a VQC, its angles,
    /// input scales and output weights).
    pub num_params: usize,
    /// Trained parameters of the baseline/critic (the value MLP of
    /// `baseline = "value"`; 0 for `none` and `mean`). 0 in files written
    /// before it was recorded.
    #[serde(default)]
    pub baseline_params: usize,
    /// Every trained parameter of the run: policy + baseline.
    #[serde(default)]
    pub total_params: usize,
    /// VQC only: the parameters that enter the circuit's gates (angles and
    /// input scales, not the classical output weights) — what a
    /// parameter-shift gradient shifts, two circuit executions each.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub circuit_params: Option<usize>,
    /// Where each `train` value came from (a [`super::resolve::Layer`] label or `default`).
    /// Absent in files written before provenance was recorded.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub sources: BTreeMap<String, String>,
}

/// The parameter counts of a run, as `config.json` records them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamCounts {
    /// The policy's trained parameters.
    pub policy: usize,
    /// The baseline's (critic's) trained parameters.
    pub baseline: usize,
    /// VQC only: the parameters inside the circuit's gates.
    pub circuit: Option<usize>,
}

impl ParamCounts {
    /// The counts of `policy` trained beside a baseline of `baseline` parameters.
    pub fn of(policy: &dyn crate::policy::Policy, baseline: usize) -> ParamCounts {
        let circuit = (policy.kind() == "quantum").then(|| {
            policy
                .layout()
                .iter()
                .filter(|t| t.name != "output_weight" && t.name != "log_std")
                .map(|t| t.shape.iter().product::<usize>())
                .sum()
        });
        ParamCounts {
            policy: policy.num_params(),
            baseline,
            circuit,
        }
    }

    /// Policy + baseline.
    pub fn total(&self) -> usize {
        self.policy + self.baseline
    }
}

impl RunConfig {
    /// Sets the parameter fields (`num_params`, `baseline_params`,
    /// `total_params`, `circuit_params`) from `p`.
    pub fn with_params(self, p: ParamCounts) -> RunConfig {
        RunConfig {
            num_params: p.policy,
            baseline_params: p.baseline,
            total_params: p.total(),
            circuit_params: p.circuit,
            ..self
        }
    }
}

/// Writes config.json, reward_log.csv, timing.json and the policy into `dir`.
pub fn save_run(dir: &Path, rc: &RunConfig, outcome: &TrainOutcome) -> anyhow::Result<()> {
    results::write_config(dir, rc)?;
    results::write_reward_log(dir, &outcome.log)?;
    let mut meta = BTreeMap::new();
    meta.insert("plant".into(), rc.train.plant.clone());
    meta.insert("train_config".into(), serde_json::to_string(&rc.train)?);
    let name = format!("policy_{}.safetensors", outcome.policy.kind());
    crate::policy::store::save(outcome.policy.as_ref(), &dir.join(name), &meta)?;
    results::write_timing(
        dir,
        &results::Timing::train(outcome.seconds, outcome.env_steps),
    )?;
    Ok(())
}
