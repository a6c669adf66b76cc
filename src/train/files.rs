//! The files of a training run: `config.json`, `reward_log.csv`, `timing.json`
//! and the policy as `.safetensors`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{EpisodeLog, TrainConfig, TrainOutcome};
use crate::noise::NoiseConfig;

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
pub fn run_dir(out: &Path, exp: &str) -> PathBuf {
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
    /// Where each `train` value came from (a [`super::resolve::Layer`] label or `default`).
    /// Absent in files written before provenance was recorded.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub sources: BTreeMap<String, String>,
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
