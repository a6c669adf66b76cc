//! Checking a finished cell before a resumed run keeps it, `merge` copies it
//! or `report` reads it: its files are present and parse, hold one row per
//! evaluation condition of the matrix (every σ, action mode, hardware level and
//! challenge, from [`super::conditions`]) with finite numbers, they are the bytes
//! `done.json` recorded, and (for resume and merge) the cell was computed with
//! today's build, plant file and config. A cell that fails a check is
//! recomputed, never trusted.

use std::collections::BTreeMap;
use std::path::Path;

use super::conditions::{self, RowKey};
use super::store::{cell_dir, config_hash};
use super::{Cell, Matrix};
use crate::plant::spec;
use crate::results::{self, Done, EvalEpisodeRow, EvalRow, FileCheck, RewardLogRow};
use crate::train::RunConfig;

/// The plant file text of each plant of the matrix (by its `plants` entry), so
/// cells can be checked against the physics they would be computed with now.
pub(super) fn plant_texts(m: &Matrix) -> anyhow::Result<BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    for p in &m.plants {
        out.insert(p.clone(), spec::resolve(p)?.text);
    }
    Ok(out)
}

/// Why the finished cell `cell` in `out` cannot be kept, or `None` if it can.
/// `plant_text` is the plant file the cell would be computed with now.
pub(super) fn damage(m: &Matrix, cell: &Cell, out: &Path, plant_text: &str) -> Option<String> {
    check(m, cell, out, plant_text).err()
}

fn check(m: &Matrix, cell: &Cell, out: &Path, plant_text: &str) -> Result<(), String> {
    let dir = cell_dir(out, &cell.key);
    let done: Done = results::read_json(&dir.join(results::DONE)).map_err(|e| format!("{e:#}"))?;
    if done.cell != cell.key {
        return Err(format!("done.json names cell `{}`", done.cell));
    }
    if let Some(b) = &done.build
        && b != crate::BUILD_ID
    {
        return Err(format!(
            "it was computed by another build of cpsbench (build {b}; this is build {}), and a code change can change its numbers",
            crate::BUILD_ID
        ));
    }
    if let Some(h) = &done.plant_hash
        && *h != results::hex_hash(plant_text.as_bytes())
    {
        return Err(format!(
            "the plant file ({}) changed since the cell was computed",
            cell.config.plant
        ));
    }
    if let Some(h) = &done.config_hash
        && config_hash(cell).ok().as_ref() != Some(h)
    {
        return Err("its training configuration changed since it was computed".into());
    }
    // The conditions today's matrix evaluates this very cell under.
    check_files(
        m,
        &dir,
        &cell.plant,
        Some(conditions::is_quantum(cell)),
        &done,
    )
}

/// Checks the files of the finished cell `key` of matrix `m` in `out` (its
/// `done.json`, the files it lists and the files the summary and the report
/// read), without asking whether today's build, plant file or config would
/// compute it the same way: what `report` needs to trust a cell. `onnx`: the
/// cell's agent is an ONNX model (never evaluated under hardware noise).
pub fn check_cell_files(m: &Matrix, out: &Path, key: &str, onnx: bool) -> Result<(), String> {
    let dir = cell_dir(out, key);
    let done: Done = results::read_json(&dir.join(results::DONE)).map_err(|e| format!("{e:#}"))?;
    if done.cell != key {
        return Err(format!(
            "{} names cell `{}`",
            dir.join(results::DONE).display(),
            done.cell
        ));
    }
    // An ONNX model is never a VQC of the matrix; another agent is what its
    // config.json says it was trained as.
    check_files(m, &dir, &done.plant, onnx.then_some(false), &done)
}

/// `plant`: the cell's plant (name); `quantum`: whether its policy is a VQC
/// of this matrix (evaluated under the hardware levels), `None`: as its
/// `config.json` says.
fn check_files(
    m: &Matrix,
    dir: &Path,
    plant: &str,
    quantum: Option<bool>,
    done: &Done,
) -> Result<(), String> {
    // First (and also for an older done.json that recorded no files): the
    // files the summary and the report read must be there and parse, whole;
    // a parse error names the file and line, the most useful message.
    let e = |e: anyhow::Error| format!("{e:#}");
    let cfg: RunConfig = results::read_json(&dir.join(results::CONFIG)).map_err(e)?;
    let log_path = dir.join(results::REWARD_LOG);
    let log: Vec<RewardLogRow> = results::read_csv(&log_path).map_err(e)?;
    if log.len() != cfg.train.episodes {
        return Err(format!(
            "{} has {} row(s), the run trained {} episode(s)",
            log_path.display(),
            log.len(),
            cfg.train.episodes
        ));
    }
    if let Some((i, r)) = log.iter().enumerate().find(|(_, r)| !r.ret.is_finite()) {
        return Err(format!(
            "{}:{}: `return` is {}, not a number a finished cell can hold",
            log_path.display(),
            i + 2,
            r.ret
        ));
    }
    // The rows the matrix evaluates this cell under, from the same conditions
    // the cell was computed with (so every axis is checked).
    let quantum = quantum.unwrap_or(cfg.train.agent == crate::train::AgentKind::Quantum);
    let agent = done.agent.as_str();
    let want = conditions::row_keys(m, agent, &conditions::conditions(m, plant, agent, quantum));
    let eval_path = dir.join(results::EVAL);
    let evals: Vec<EvalRow> = results::read_csv(&eval_path).map_err(e)?;
    check_eval_rows(&eval_path, &evals, &want)?;
    let episodes_path = dir.join(results::EVAL_EPISODES);
    let episodes: Vec<EvalEpisodeRow> = results::read_csv(&episodes_path).map_err(e)?;
    check_episode_rows(&episodes_path, &episodes, &want)?;
    for (name, want) in &done.files {
        // The names come from done.json, a file anyone may have edited.
        crate::names::check_component(name).map_err(|e| format!("done.json lists {e:#}"))?;
        let p = dir.join(name);
        let bytes = crate::io::read_capped(&p, "cell file", crate::io::MAX_RESULT_BYTES)
            .map_err(|e| format!("{e:#}"))?;
        let got = FileCheck::of(&bytes);
        if got.size != want.size {
            return Err(format!(
                "{} has {} bytes, done.json recorded {}",
                p.display(),
                got.size,
                want.size
            ));
        }
        if got.fnv1a != want.fnv1a {
            return Err(format!(
                "{} is not the file that was written (its hash differs from done.json)",
                p.display()
            ));
        }
    }
    Ok(())
}

/// `eval.csv` holds one row per condition, in order, each with the
/// condition's episode count and finite numbers.
fn check_eval_rows(path: &Path, rows: &[EvalRow], want: &[RowKey]) -> Result<(), String> {
    if rows.len() != want.len() {
        return Err(format!(
            "{} has {} row(s), the matrix evaluates this cell under {} condition(s): {}",
            path.display(),
            rows.len(),
            want.len(),
            list(want)
        ));
    }
    for (i, (r, k)) in rows.iter().zip(want).enumerate() {
        let at = format!("{}:{}", path.display(), i + 2);
        if !k.matches(r.sigma, r.greedy, &r.gate_noise, &r.challenge) {
            let got = RowKey {
                sigma: r.sigma,
                greedy: r.greedy,
                gate_noise: r.gate_noise.clone(),
                challenge: r.challenge.clone(),
                episodes: r.episodes,
            };
            return Err(format!(
                "{at}: a row for {got}, where the matrix evaluates {k}"
            ));
        }
        if r.episodes != k.episodes {
            return Err(format!(
                "{at}: {} episode(s) for {k}, the matrix evaluates {}",
                r.episodes, k.episodes
            ));
        }
        for (name, v) in [
            ("mean_return", r.mean_return),
            ("std_return", r.std_return),
            ("success_rate", r.success_rate),
            ("mean_length", r.mean_length),
            ("violation_rate", r.violation_rate),
        ] {
            if !v.is_finite() {
                return Err(format!(
                    "{at}: `{name}` is {v}, not a number a finished cell can hold"
                ));
            }
        }
    }
    Ok(())
}

/// `eval_episodes.csv` holds, condition by condition, episodes 0..M of each,
/// with finite returns.
fn check_episode_rows(path: &Path, rows: &[EvalEpisodeRow], want: &[RowKey]) -> Result<(), String> {
    let total: usize = want.iter().map(|k| k.episodes).sum();
    if rows.len() != total {
        return Err(format!(
            "{} has {} row(s), expected {total}: the episodes of {} condition(s)",
            path.display(),
            rows.len(),
            want.len(),
        ));
    }
    let expected = want
        .iter()
        .flat_map(|k| (0..k.episodes).map(move |e| (k, e)));
    for (i, (r, (k, e))) in rows.iter().zip(expected).enumerate() {
        let at = format!("{}:{}", path.display(), i + 2);
        if !k.matches(r.sigma, r.greedy, &r.gate_noise, &r.challenge) || r.episode != e {
            return Err(format!(
                "{at}: expected episode {e} of {k}, found episode {} of σ = {}, greedy = {}, gate noise `{}`, challenge `{}`",
                r.episode, r.sigma, r.greedy, r.gate_noise, r.challenge
            ));
        }
        if !r.ret.is_finite() {
            return Err(format!(
                "{at}: `return` is {}, not a number a finished cell can hold",
                r.ret
            ));
        }
    }
    Ok(())
}

/// The conditions, comma-separated, for a message (the first few: a
/// hardware sweep has dozens).
fn list(keys: &[RowKey]) -> String {
    const SHOWN: usize = 6;
    let mut s = keys
        .iter()
        .take(SHOWN)
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    if keys.len() > SHOWN {
        s.push_str(&format!(", … ({} in all)", keys.len()));
    }
    s
}
