//! The on-disk layout of a matrix result directory and its atomic cell I/O.
//!
//! ```text
//! OUT/matrix.json      the resolved Matrix          OUT/matrix.toml  the file as written
//! OUT/summary.csv      one row per cell × σ (rebuilt from the cells)
//! OUT/cells/<key>/     a finished cell: config.json, reward_log.csv, eval.csv,
//!                      eval_episodes.csv, timing.json, policy_*.safetensors, done.json
//! OUT/cells/.<key>.partial/   a cell being computed (never trusted after a crash)
//! OUT/failed.json      the cells that failed in the last run, with their errors
//! OUT/.lock            locked while a run or merge writes here; names its holder
//! ```
//!
//! A cell is written into its partial directory, `done.json` last, and the
//! directory is renamed into place, so a visible cell is always complete.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;

use super::{Cell, Matrix};
use crate::eval::EvalSummary;
use crate::results::{self, Done, EvalEpisodeRow, EvalRow, FileCheck, Timing};

/// Errors about the state of an output directory. The command line maps them
/// to its own wording (flag names); the library names [`super::RunOptions`] fields.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// `out` holds finished cells of another matrix.
    #[error(
        "{} holds results of a different matrix; choose another output directory (nothing was changed)",
        .dir.display()
    )]
    DifferentMatrix {
        /// The output directory.
        dir: PathBuf,
    },
    /// `out` holds finished cells of this matrix and `resume` is not set.
    #[error(
        "{} already holds finished cells of this matrix; set `resume` to keep them and run the rest",
        .dir.display()
    )]
    FinishedCells {
        /// The output directory.
        dir: PathBuf,
    },
    /// Some cells failed; the finished ones are kept.
    #[error(
        "{} cell(s) failed (finished cells are kept; fix and rerun with `resume` set):\n  {}",
        .errors.len(),
        .errors.join("\n  ")
    )]
    CellsFailed {
        /// `key: error` per failed cell.
        errors: Vec<String>,
    },
    /// `out` has no `matrix.json` but holds a file or folder a matrix run
    /// writes (`summary.csv`, `cells/`, `report/`…): someone else's, never overwritten.
    #[error(
        "{} holds {file} but no matrix.json: it is not a matrix result, and a matrix run would overwrite it; choose another output directory (nothing was changed)",
        .dir.display()
    )]
    ForeignFiles {
        /// The output directory.
        dir: PathBuf,
        /// The first such entry.
        file: String,
    },
    /// `out` exists and is not a directory.
    #[error("{} is not a directory; choose an output directory (nothing was changed)", .dir.display())]
    NotADirectory {
        /// The output path.
        dir: PathBuf,
    },
    /// Another run or merge holds the lock on `out`.
    #[error(
        "{} is in use by {holder}; wait for it to finish or choose another output directory (nothing was changed)",
        .dir.display()
    )]
    Locked {
        /// The output directory.
        dir: PathBuf,
        /// Who holds the lock (command, pid, host, start time).
        holder: String,
    },
}

/// `out/cells/<key>`.
pub fn cell_dir(out: &Path, key: &str) -> PathBuf {
    out.join("cells").join(key)
}

/// `out/cells/.<key>.partial`: where a cell is computed or copied before it is renamed.
pub fn partial_dir(out: &Path, key: &str) -> PathBuf {
    out.join("cells").join(format!(".{key}.partial"))
}

/// True if the cell's directory exists (it only appears, by rename, once complete).
pub fn cell_complete(out: &Path, key: &str) -> bool {
    cell_dir(out, key).join(results::DONE).exists()
}

/// A fresh, empty partial directory for `key`.
pub(super) fn fresh_partial(out: &Path, key: &str) -> anyhow::Result<PathBuf> {
    let partial = partial_dir(out, key);
    if partial.exists() {
        std::fs::remove_dir_all(&partial)
            .with_context(|| format!("cannot remove {}", partial.display()))?;
    }
    std::fs::create_dir_all(&partial)
        .with_context(|| format!("cannot create {}", partial.display()))?;
    Ok(partial)
}

/// Renames a cell's partial directory into place, replacing any old copy.
pub(super) fn finish_cell(out: &Path, key: &str, partial: &Path) -> anyhow::Result<()> {
    let final_dir = cell_dir(out, key);
    if final_dir.exists() {
        std::fs::remove_dir_all(&final_dir)
            .with_context(|| format!("cannot replace {}", final_dir.display()))?;
    }
    std::fs::rename(partial, &final_dir).with_context(|| format!("cannot finish cell {key}"))
}

/// Removes the partial directories of cells killed mid-run: they are never trusted.
pub(super) fn clear_partials(out: &Path) -> anyhow::Result<()> {
    let cells = out.join("cells");
    let entries =
        std::fs::read_dir(&cells).with_context(|| format!("cannot list {}", cells.display()))?;
    for e in entries.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        if n.starts_with('.') && n.ends_with(".partial") {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
    Ok(())
}

/// The `eval.csv` rows of a cell's evaluations.
pub fn eval_rows(evals: &[EvalSummary]) -> Vec<EvalRow> {
    evals
        .iter()
        .map(|r| EvalRow {
            sigma: r.sigma,
            episodes: r.episodes,
            greedy: r.greedy,
            mean_return: r.mean_return,
            std_return: r.std_return,
            success_rate: r.success_rate,
            mean_length: r.mean_length,
            gate_noise: r.gate_noise.clone(),
            challenge: r.challenge.clone(),
            violation_rate: r.violation_rate,
            episodes_with_violation: r.episodes_with_violation,
        })
        .collect()
}

/// `eval.csv`: one row per σ.
pub fn eval_csv(evals: &[EvalSummary]) -> String {
    results::csv_text(&eval_rows(evals))
}

/// The `eval_episodes.csv` rows: every evaluation episode, σ by σ (and, when
/// a cell evaluates both action modes, sampled first, then greedy).
fn eval_episode_rows(evals: &[EvalSummary]) -> Vec<EvalEpisodeRow> {
    let mut rows = Vec::new();
    for r in evals {
        for (e, (ret, len)) in r.returns.iter().zip(&r.lengths).enumerate() {
            rows.push(EvalEpisodeRow {
                sigma: r.sigma,
                greedy: r.greedy,
                episode: e,
                ret: *ret,
                length: *len,
                gate_noise: r.gate_noise.clone(),
                challenge: r.challenge.clone(),
                violations: r.violations.get(e).copied().unwrap_or(0),
            });
        }
    }
    rows
}

/// FNV-1a (hex) of a cell's resolved training config, as stored in `done.json`.
pub(super) fn config_hash(cell: &Cell) -> anyhow::Result<String> {
    Ok(results::hex_hash(
        serde_json::to_string(&cell.config)?.as_bytes(),
    ))
}

/// Writes a cell's evaluation files, its full timing and, last, `done.json`
/// with the size and hash of every other file in `dir` and the cell's
/// identity (`plant_text`: the plant file it was computed with).
pub(super) fn write_cell_results(
    dir: &Path,
    cell: &Cell,
    evals: &[EvalSummary],
    timing: &Timing,
    plant_text: &str,
) -> anyhow::Result<()> {
    results::write_csv(&dir.join(results::EVAL), &eval_rows(evals))?;
    results::write_csv(&dir.join(results::EVAL_EPISODES), &eval_episode_rows(evals))?;
    results::write_timing(dir, timing)?;
    let mut files = BTreeMap::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))? {
        let p = e?.path();
        let name = p
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        if name == results::DONE || !p.is_file() {
            continue;
        }
        let bytes = std::fs::read(&p).with_context(|| format!("cannot read {}", p.display()))?;
        files.insert(name, FileCheck::of(&bytes));
    }
    let done = Done {
        agent: cell.agent.clone(),
        build: Some(crate::BUILD_ID.to_string()),
        cell: cell.key.clone(),
        config_hash: Some(config_hash(cell)?),
        files,
        plant: cell.plant.clone(),
        plant_hash: Some(results::hex_hash(plant_text.as_bytes())),
        seed: cell.seed,
        train_noise: cell.train_noise,
    };
    crate::io::write_json(&dir.join(results::DONE), &done)
}

/// Whether `a` and `b` are the same matrix: equal but for where things were
/// found, not what they are — each agent layer's source names the matrix
/// file as it was spelt on the command line (`m.toml`, `./m.toml`, an
/// absolute path), and an ONNX agent's model is identified by its hash, not by
/// the folder it sits in. Resuming or merging a run started from another
/// directory, or on another machine, is the same study.
pub(super) fn same_matrix(a: &Matrix, b: &Matrix) -> bool {
    let unsourced = |m: &Matrix| {
        let mut m = m.clone();
        for layers in m.agent_layers.values_mut() {
            for l in layers {
                l.source.clear();
            }
        }
        for o in m.onnx_agents.values_mut() {
            o.path = PathBuf::new();
            for f in o.files.values_mut() {
                *f = PathBuf::new();
            }
        }
        m
    };
    a == b || unsourced(a) == unsourced(b)
}

/// The entries of an output directory a matrix run or merge writes (beside
/// `matrix.json` and the lock): a folder without `matrix.json` that holds one
/// of them is not ours to overwrite.
const RESULT_ENTRIES: [&str; 5] = [
    results::SUMMARY,
    "matrix.toml",
    "cells",
    "report",
    results::FAILED,
];

/// Fails if `out` exists and is not a directory: before anything is created
/// in it (a lock file, a probe), so the error says what is wrong.
pub(super) fn check_out_is_dir(out: &Path) -> anyhow::Result<()> {
    match std::fs::metadata(out) {
        Ok(md) if !md.is_dir() => Err(StoreError::NotADirectory {
            dir: out.to_path_buf(),
        }
        .into()),
        _ => Ok(()),
    }
}

/// Fails unless `out` may receive matrix `m`'s results: it holds no results
/// of another matrix (a different `matrix.json` with finished cells or a
/// `summary.csv` with rows), and, without a `matrix.json`, none of the files
/// a run writes (someone else's `summary.csv` or `report/`). A different
/// matrix may replace only a `matrix.json` that left no results beside it:
/// results are never mixed, overwritten or deleted.
pub(super) fn check_same_matrix(m: &Matrix, out: &Path) -> anyhow::Result<()> {
    let path = out.join(results::MATRIX_JSON);
    if !path.exists() {
        if let Some(file) = RESULT_ENTRIES
            .iter()
            .find(|e| out.join(e).symlink_metadata().is_ok())
        {
            // An empty `cells/` is what a run killed at once leaves behind.
            let empty_cells = *file == "cells"
                && std::fs::read_dir(out.join(file)).is_ok_and(|mut d| d.next().is_none());
            if !empty_cells {
                return Err(StoreError::ForeignFiles {
                    dir: out.to_path_buf(),
                    file: (*file).to_string(),
                }
                .into());
            }
        }
        return Ok(());
    }
    // An unreadable or older matrix.json (one that cannot name its cells) is
    // still protected: any finished cell in the folder counts.
    let old = Matrix::read_json(&path).ok();
    if old.as_ref().is_some_and(|old| same_matrix(old, m)) {
        return Ok(());
    }
    let has_cells = std::fs::read_dir(out.join("cells"))
        .map(|d| d.flatten().any(|e| e.path().join(results::DONE).exists()))
        .unwrap_or(false);
    let has_summary = summary_has_rows(&out.join(results::SUMMARY));
    if has_cells || has_summary {
        return Err(StoreError::DifferentMatrix {
            dir: out.to_path_buf(),
        }
        .into());
    }
    Ok(())
}

/// Whether the file at `path` is a `summary.csv` with at least one row (only
/// its beginning is read; anything there that is not a regular file counts as
/// results, so a FIFO never blocks and is never replaced).
fn summary_has_rows(path: &Path) -> bool {
    use std::io::Read as _;
    match std::fs::metadata(path) {
        Err(_) => false,
        Ok(md) if !md.is_file() => true,
        Ok(_) => {
            let mut head = Vec::new();
            let read = std::fs::File::open(path)
                .and_then(|f| f.take(64 * 1024).read_to_end(&mut head))
                .is_ok();
            !read
                || String::from_utf8_lossy(&head)
                    .lines()
                    .skip(1)
                    .any(|l| !l.trim().is_empty())
        }
    }
}

/// Creates `out/cells` (naming it when something else is in the way).
pub(super) fn create_cells_dir(out: &Path) -> anyhow::Result<()> {
    let cells = out.join("cells");
    std::fs::create_dir_all(&cells).with_context(|| format!("cannot create {}", cells.display()))
}

/// Copies a directory tree (a finished cell) file by file.
pub(super) fn copy_dir(from: &Path, to: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(to).with_context(|| format!("cannot create {}", to.display()))?;
    let entries =
        std::fs::read_dir(from).with_context(|| format!("cannot list {}", from.display()))?;
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()))?;
        } else {
            std::fs::copy(&p, to.join(e.file_name()))
                .with_context(|| format!("cannot copy {} to {}", p.display(), to.display()))?;
        }
    }
    Ok(())
}
