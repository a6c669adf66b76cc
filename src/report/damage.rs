//! The cells a report refuses to read: a report of a damaged cell would print
//! `NaN ± NaN` or a mean over missing episodes as if it were a result, so the
//! report names every damaged cell and its file instead, and says how to
//! recompute it.
//!
//! A cell of today's layout (with `done.json`) gets the matrix's own check
//! ([`crate::matrix::check_cell_files`]: every file present, parsing, the rows of
//! every evaluation condition, finite numbers, the bytes `done.json` recorded),
//! and its `summary.csv` rows must be its `eval.csv`. A cell written before
//! `done.json` existed is read as it is, with finite numbers required.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::Path;

use crate::matrix::{self, Matrix};
use crate::results::{self, EvalEpisodeRow, EvalRow, RewardLogProgress, SummaryRow};

/// Fails naming every damaged cell of the result directory `dir` (matrix
/// `meta`, `summary.csv` rows `rows`) and the file that is wrong.
pub(super) fn refuse_damaged(dir: &Path, meta: &Matrix, rows: &[SummaryRow]) -> anyhow::Result<()> {
    let summary = dir.join(results::SUMMARY);
    let mut problems: Vec<(String, String)> = Vec::new();
    let mut keys: Vec<&str> = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        if !keys.contains(&r.cell.key.as_str()) {
            keys.push(&r.cell.key);
        }
        if let Some((name, v)) = non_finite_summary(r) {
            problems.push((
                r.cell.key.clone(),
                format!(
                    "{}:{}: `{name}` is {v}, not a number a result can hold",
                    summary.display(),
                    i + 2
                ),
            ));
        }
    }
    for key in &keys {
        if problems.iter().any(|(k, _)| k == key) {
            continue;
        }
        if let Err(why) = check_cell(dir, meta, key, rows) {
            problems.push(((*key).to_string(), why));
        }
    }
    // A finished cell the summary does not list (a run killed before it
    // rebuilt summary.csv) would silently be missing from every table.
    let listed: BTreeSet<&str> = keys.iter().copied().collect();
    if let Ok(entries) = std::fs::read_dir(dir.join("cells")) {
        let mut finished: Vec<String> = entries
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| !n.starts_with('.') && matrix::cell_complete(dir, n))
            .collect();
        finished.sort();
        for key in finished {
            if !listed.contains(key.as_str()) {
                problems.push((
                    key.clone(),
                    format!(
                        "it is finished in {}, but {} does not list it (the summary is out of date)",
                        dir.join("cells").join(&key).display(),
                        summary.display()
                    ),
                ));
            }
        }
    }
    if problems.is_empty() {
        return Ok(());
    }
    let mut msg = format!(
        "{}: {} damaged cell(s); a report would show wrong or missing numbers for them:",
        dir.display(),
        problems.len()
    );
    for (key, why) in &problems {
        let _ = write!(msg, "\n  cell {key}: {why}");
    }
    let _ = write!(
        msg,
        "\nrecompute them with `cpsbench matrix FILE --out {} --resume` (FILE: the matrix file that ran, copied to {}): it checks every cell, computes the damaged ones again and rebuilds summary.csv",
        dir.display(),
        dir.join("matrix.toml").display()
    );
    anyhow::bail!(msg)
}

/// The first non-finite number of a `summary.csv` row, with its column.
fn non_finite_summary(r: &SummaryRow) -> Option<(&'static str, f64)> {
    [
        ("mean_return", r.eval.mean_return),
        ("std_return", r.eval.std_return),
        ("success_rate", r.eval.success_rate),
        ("mean_length", r.eval.mean_length),
        ("violation_rate", r.eval.violation_rate),
        ("train_last100_mean", r.train.train_last100_mean),
    ]
    .into_iter()
    .find(|(_, v)| !v.is_finite())
}

/// Why the cell `key` listed in `summary.csv` cannot be reported, if it cannot.
fn check_cell(dir: &Path, meta: &Matrix, key: &str, rows: &[SummaryRow]) -> Result<(), String> {
    let cdir = dir.join("cells").join(key);
    if !cdir.is_dir() {
        return Err(format!(
            "{} lists it, but {} is missing",
            dir.join(results::SUMMARY).display(),
            cdir.display()
        ));
    }
    let e = |e: anyhow::Error| format!("{e:#}");
    if !cdir.join(results::DONE).exists() {
        // An older layout: no record of what was written; the numbers the
        // report reads must at least be numbers.
        let log: Vec<RewardLogProgress> =
            results::read_csv(&cdir.join(results::REWARD_LOG)).map_err(e)?;
        finite(&cdir.join(results::REWARD_LOG), log.iter().map(|r| r.ret))?;
        let episodes = cdir.join(results::EVAL_EPISODES);
        if episodes.exists() {
            let eps: Vec<EvalEpisodeRow> = results::read_csv(&episodes).map_err(e)?;
            finite(&episodes, eps.iter().map(|r| r.ret))?;
        }
        return Ok(());
    }
    let onnx = rows
        .iter()
        .find(|r| r.cell.key == key)
        .is_some_and(|r| meta.onnx_agents.contains_key(&r.cell.agent));
    matrix::check_cell_files(meta, dir, key, onnx)?;
    let evals: Vec<EvalRow> = results::read_csv(&cdir.join(results::EVAL)).map_err(e)?;
    let listed: Vec<&EvalRow> = rows
        .iter()
        .filter(|r| r.cell.key == key)
        .map(|r| &r.eval)
        .collect();
    if listed.len() != evals.len() || listed.iter().zip(&evals).any(|(a, b)| *a != b) {
        return Err(format!(
            "its rows in {} are not those of {} (the summary is out of date or was edited)",
            dir.join(results::SUMMARY).display(),
            cdir.join(results::EVAL).display()
        ));
    }
    Ok(())
}

/// Fails naming the file and line of the first non-finite return.
fn finite(path: &Path, values: impl Iterator<Item = f64>) -> Result<(), String> {
    for (i, v) in values.enumerate() {
        if !v.is_finite() {
            return Err(format!(
                "{}:{}: `return` is {v}, not a number a result can hold",
                path.display(),
                i + 2
            ));
        }
    }
    Ok(())
}
