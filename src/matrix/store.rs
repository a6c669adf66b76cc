//! The on-disk layout of a matrix result directory and its atomic cell I/O.
//!
//! ```text
//! OUT/matrix.json      the resolved Matrix          OUT/matrix.toml  the file as written
//! OUT/summary.csv      one row per cell × σ (rebuilt from the cells)
//! OUT/cells/<key>/     a finished cell: config.json, reward_log.csv, eval.csv,
//!                      eval_episodes.csv, timing.json, policy_*.safetensors, done.json
//! OUT/cells/.<key>.partial/   a cell being computed (never trusted after a crash)
//! ```
//!
//! A cell is written into its partial directory, `done.json` last, and the
//! directory is renamed into place, so a visible cell is always complete.

use std::path::{Path, PathBuf};

use anyhow::Context;

use super::{Cell, Matrix};
use crate::eval::EvalSummary;
use crate::results::{self, Done, EvalEpisodeRow, EvalRow, Timing};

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
        std::fs::remove_dir_all(&partial)?;
    }
    std::fs::create_dir_all(&partial)?;
    Ok(partial)
}

/// Renames a cell's partial directory into place, replacing any old copy.
pub(super) fn finish_cell(out: &Path, key: &str, partial: &Path) -> anyhow::Result<()> {
    let final_dir = cell_dir(out, key);
    if final_dir.exists() {
        std::fs::remove_dir_all(&final_dir)?;
    }
    std::fs::rename(partial, &final_dir).with_context(|| format!("cannot finish cell {key}"))
}

/// Removes the partial directories of cells killed mid-run: they are never trusted.
pub(super) fn clear_partials(out: &Path) -> anyhow::Result<()> {
    for e in std::fs::read_dir(out.join("cells"))?.flatten() {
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
        })
        .collect()
}

/// `eval.csv`: one row per σ.
pub fn eval_csv(evals: &[EvalSummary]) -> String {
    results::csv_text(&eval_rows(evals))
}

/// The `eval_episodes.csv` rows: every evaluation episode, σ by σ.
fn eval_episode_rows(evals: &[EvalSummary]) -> Vec<EvalEpisodeRow> {
    let mut rows = Vec::new();
    for r in evals {
        for (e, (ret, len)) in r.returns.iter().zip(&r.lengths).enumerate() {
            rows.push(EvalEpisodeRow {
                sigma: r.sigma,
                episode: e,
                ret: *ret,
                length: *len,
            });
        }
    }
    rows
}

/// Writes a cell's evaluation files, its full timing and, last, `done.json`.
pub(super) fn write_cell_results(
    dir: &Path,
    cell: &Cell,
    evals: &[EvalSummary],
    timing: &Timing,
) -> anyhow::Result<()> {
    results::write_csv(&dir.join(results::EVAL), &eval_rows(evals))?;
    results::write_csv(&dir.join(results::EVAL_EPISODES), &eval_episode_rows(evals))?;
    results::write_timing(dir, timing)?;
    let done = Done {
        agent: cell.agent.clone(),
        cell: cell.key.clone(),
        plant: cell.plant.clone(),
        seed: cell.seed,
        train_noise: cell.train_noise,
    };
    crate::io::write_json(&dir.join(results::DONE), &done)
}

/// Fails if `out/matrix.json` holds a different matrix whose cells are there
/// too. A different matrix may only replace one that left no finished cells
/// (e.g. a committed summary without its cells): results are never mixed.
pub(super) fn check_same_matrix(m: &Matrix, out: &Path) -> anyhow::Result<()> {
    let path = out.join(results::MATRIX_JSON);
    if !path.exists() {
        return Ok(());
    }
    // An unreadable or older matrix.json (one that cannot name its cells) is
    // still protected: any finished cell in the folder counts.
    let old = Matrix::read_json(&path).ok();
    let has_cells = std::fs::read_dir(out.join("cells"))
        .map(|d| d.flatten().any(|e| e.path().join(results::DONE).exists()))
        .unwrap_or(false);
    if old.as_ref() != Some(m) && has_cells {
        return Err(StoreError::DifferentMatrix {
            dir: out.to_path_buf(),
        }
        .into());
    }
    Ok(())
}

/// Copies a directory tree (a finished cell) file by file.
pub(super) fn copy_dir(from: &Path, to: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)?.flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()))?;
        } else {
            std::fs::copy(&p, to.join(e.file_name()))?;
        }
    }
    Ok(())
}
