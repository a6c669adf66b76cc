//! Recordings: episodes and training runs as Rerun `.rrd` files that open
//! offline in the Rerun viewer (`rerun FILE.rrd`, or `cpsbench replay FILE.rrd`).
//!
//! A recording holds:
//! - `plant/<body>`: every body's shape (logged once, in its own frame) and its
//!   pose per frame; `plant/joints/<joint>`: each joint's anchors. A blueprint
//!   inside the file pins the plant view to bounds that hold every frame.
//! - `state/<name>/true` and `state/<name>/observed`: the true state x_t and
//!   the observation y_t the agent got (observations that are not a plain
//!   state dimension go to `obs/<name>`), so measurement noise, delay and
//!   dropouts show as the gap between the two curves.
//! - `action`, `action_prob/<a>`, `reward`, `return` (cumulative within the
//!   episode) and, for a VQC, `readout/<i>` (the raw ⟨O⟩).
//! - `log`: a text line when each episode starts and ends (seed, σ, return,
//!   terminated/truncated), and recording properties with the same metadata.
//! - For training recordings, `train/{return, return_ma10, loss, grad_norm, lr}`.
//!
//! ## Timelines
//! A *frame* is the reset state of an episode or the state after one step.
//! `step` numbers frames across the whole file, so several episodes in one
//! recording play one after another instead of on top of each other;
//! `sim_time` is `step · dt`; `episode` is the episode index. In a training
//! recording `step` counts the frames of every training episode, recorded or
//! not, so the learning curve and the recorded episodes share one axis.
//!
//! ## Cost
//! Per step the recorder only copies numbers into buffers. When the file is
//! finished, every entity becomes one columnar chunk holding all its frames,
//! built on the calling thread (no `RecordingStream`, no batcher threads), and
//! the file is encoded once and written atomically. Recording reads the
//! environment and never draws from a random stream, so results are
//! bit-identical with and without it.

mod layout;
mod recorder;
pub(crate) mod scene;
mod store;
mod train;

pub use recorder::Recorder;
pub use train::{RecordEvery, TrainRecorder};

use std::path::Path;

use rerun::{EntityPath, EntityPathPart};

use crate::eval::EvalSetup;
use crate::plant::Env;
use crate::policy::Inference;

/// The Rerun version this build writes; the viewer should match it.
pub fn rerun_version() -> String {
    rerun::external::re_build_info::CrateVersion::LOCAL.to_string()
}

/// An entity path from unescaped parts (names from plant files may hold any character).
pub(crate) fn path(parts: &[&str]) -> EntityPath {
    parts.iter().map(|p| EntityPathPart::from(*p)).collect()
}

/// Who and what a recording is about; it becomes the recording's name and properties.
#[derive(Debug, Clone, Default)]
pub struct RecordMeta {
    /// Who acted: `classical`, `quantum`, `random`, `zero`, `scripted:…`, or a policy file.
    pub agent: String,
    /// The seed of the run (training seed, evaluation seed or rollout seed).
    pub seed: u64,
    /// One line saying what this is (e.g. `eval of runs/x/policy_classical.safetensors`);
    /// the recording's name in the viewer. Empty: derived from plant and agent.
    pub title: String,
    /// Labels for the recorded episodes, in recording order (e.g. `best`, `worst`, `median`).
    pub episode_labels: Vec<String>,
    /// Extra key/value metadata (matrix cell, policy file, …) stored as recording properties.
    pub extra: Vec<(String, String)>,
}

/// Where an episode comes from, for its text log line and properties.
#[derive(Debug, Clone, Default)]
pub struct EpisodeStart {
    /// Episode index in its run (evaluation index, training episode, rollout episode).
    pub index: usize,
    /// The seed its streams were derived from.
    pub seed: u64,
    /// Observation-noise σ it ran at.
    pub sigma: f64,
    /// Why it was recorded (`best`, `worst`, `median`, …); may be empty.
    pub label: String,
}

/// Picks the best, worst and median episode (in that order, duplicates removed)
/// from a list of returns: a bounded, representative sample of M rollouts.
pub fn best_worst_median(returns: &[f64]) -> Vec<usize> {
    best_worst_median_labeled(returns)
        .into_iter()
        .map(|(i, _)| i)
        .collect()
}

/// [`best_worst_median`] with a label per index (`best`, `worst`, `median`,
/// joined with `+` when one episode is several of them).
///
/// Ties go to the lowest index; the median is the lower median of the sorted returns.
pub fn best_worst_median_labeled(returns: &[f64]) -> Vec<(usize, String)> {
    if returns.is_empty() {
        return Vec::new();
    }
    let mut order: Vec<usize> = (0..returns.len()).collect();
    // Descending return, ties by index; NaN counts as the worst.
    let key = |i: usize| {
        if returns[i].is_nan() {
            f64::NEG_INFINITY
        } else {
            returns[i]
        }
    };
    order.sort_by(|&a, &b| key(b).total_cmp(&key(a)).then(a.cmp(&b)));
    let best = order[0];
    // Among the lowest returns (the end of `order`), the lowest index.
    let lowest = key(order[order.len() - 1]);
    let worst = *order
        .iter()
        .find(|&&i| key(i) == lowest)
        .expect("non-empty");
    let median = order[order.len() / 2];
    let mut out: Vec<(usize, String)> = Vec::new();
    for (i, name) in [(best, "best"), (worst, "worst"), (median, "median")] {
        match out.iter_mut().find(|(j, _)| *j == i) {
            Some((_, l)) => {
                l.push('+');
                l.push_str(name);
            }
            None => out.push((i, name.to_string())),
        }
    }
    out
}

/// Records the chosen evaluation episodes (indices into the M rollouts of
/// `setup`) into one .rrd; returns bytes written.
///
/// Each episode is re-run with [`crate::eval::evaluate_episode`], which derives
/// every draw from the episode's seed, so the recording shows exactly the
/// episode that [`crate::eval::evaluate`] scored at that index.
pub fn record_eval_episodes(
    path: &Path,
    policy: &mut dyn Inference,
    setup: &EvalSetup,
    episodes: &[usize],
    meta: &RecordMeta,
) -> anyhow::Result<u64> {
    let mut env = setup.env()?;
    let mut meta = meta.clone();
    let sigma = setup.sigma;
    if meta.title.is_empty() {
        meta.title = format!(
            "{} {} eval, σ = {sigma}, seed {}{}",
            setup.spec.name(),
            meta.agent,
            setup.seed,
            if setup.greedy { ", greedy" } else { "" }
        );
    }
    meta.extra.push(("sigma".into(), sigma.to_string()));
    meta.extra.push(("greedy".into(), setup.greedy.to_string()));
    let mut rec = Recorder::new(&setup.spec, setup.backend, &meta)?;
    for (k, &e) in episodes.iter().enumerate() {
        rec.begin_episode(EpisodeStart {
            index: e,
            seed: setup.episode_seed(e),
            sigma,
            label: meta.episode_labels.get(k).cloned().unwrap_or_default(),
        });
        crate::eval::evaluate_episode(policy, &mut env, setup, e, &mut rec)?;
    }
    rec.save(path)
}

/// A recorder is an episode observer: the reset frame, every step, and the
/// episode's end with its real terminated/truncated flags.
impl crate::episode::Observer for Recorder {
    fn on_reset(&mut self, env: &mut Env) {
        self.step(env, None, &[], None, 0.0);
    }
    fn on_step(&mut self, env: &mut Env, s: &crate::episode::StepView) {
        self.step(env, Some(s.action_value()), s.probs, s.readout, s.reward);
    }
    fn on_end(&mut self, _env: &mut Env, ep: &crate::episode::Episode) {
        self.end_episode(ep.terminated, ep.truncated);
    }
}

/// Fails early, before any work, if a recording cannot be written at `path`.
pub fn check_writable(path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        anyhow::bail!(
            "--record: {} is a folder; give a file name ending in .rrd",
            path.display()
        );
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    crate::io::ensure_writable_dir(dir)
        .map_err(|e| anyhow::anyhow!("--record: cannot write {}: {e:#}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_worst_median_picks_and_labels() {
        let r = [3.0, 10.0, 1.0, 5.0, 7.0];
        // sorted descending: 10 (1), 7 (4), 5 (3), 3 (0), 1 (2)
        assert_eq!(best_worst_median(&r), vec![1, 2, 3]);
        let l = best_worst_median_labeled(&[2.0]);
        assert_eq!(l, vec![(0, "best+worst+median".to_string())]);
        assert!(best_worst_median(&[]).is_empty());
        // Ties: lowest index wins for best and worst.
        assert_eq!(best_worst_median(&[5.0, 5.0, 5.0]), vec![0, 1]);
        let l = best_worst_median_labeled(&[1.0, 9.0]);
        assert_eq!(
            l,
            vec![(1, "best".to_string()), (0, "worst+median".to_string())]
        );
    }
}
