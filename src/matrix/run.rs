//! Running (a shard of) a matrix: which cells, resuming, a thread pool over a
//! shared queue, and the progress bar.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use super::store::{self, StoreError, cell_complete};
use super::summary::write_summary;
use super::{Cell, Matrix, lock, run_cell, verify};
use crate::io::write_text;
use crate::results::{self, FailedCell, FailedCells};

/// Shard `i/n` of a matrix: every n-th cell by declared order, starting at i.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based shard index.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}` is not i/n (e.g. 0/4)"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("shard index `{i}` is not a number"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("shard count `{n}` is not a number"))?;
        if count == 0 || index >= count {
            return Err(format!(
                "shard {index}/{count}: need 0 ≤ i < n (shards are 0-based)"
            ));
        }
        Ok(Shard { index, count })
    }
}

/// Options of a matrix run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Worker threads.
    pub jobs: usize,
    /// Skip complete cells already in `out`.
    pub resume: bool,
    /// Run only this shard.
    pub shard: Option<Shard>,
    /// Show a progress bar.
    pub progress: bool,
    /// The matrix file's text (copied into `out/matrix.toml`).
    pub source_text: String,
}

/// What a matrix run did.
#[derive(Debug)]
pub struct RunSummary {
    /// Cells in this shard.
    pub cells_total: usize,
    /// Cells computed now.
    pub computed: usize,
    /// Cells skipped because complete (and, on resume, verified).
    pub skipped: usize,
    /// Finished cells that failed verification on resume and were recomputed:
    /// (key, why).
    pub recomputed: Vec<(String, String)>,
    /// Cells that failed (an error or a panic), in declared order; also written
    /// to `failed.json`. The run goes on without them, and a resumed run
    /// retries them.
    pub failed: Vec<FailedCell>,
    /// Wall seconds.
    pub seconds: f64,
    /// Sum over computed cells of training seconds.
    pub train_seconds: f64,
    /// Sum over computed cells of evaluation seconds.
    pub eval_seconds: f64,
    /// Whether every cell of the whole matrix is now in `out`.
    pub complete: bool,
}

/// The message of a panic payload.
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}

fn progress_bar(len: usize, visible: bool) -> indicatif::ProgressBar {
    let bar = if visible {
        indicatif::ProgressBar::new(len as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} cells [{bar:30}] {pos}/{len}  {elapsed} (ETA {eta})  {msg}",
        )
        .expect("template")
        .progress_chars("=> "),
    );
    bar
}

/// Runs (this shard of) a matrix into `opts.out`.
///
/// Fails with a [`StoreError`] when another run or merge holds `out`, when
/// `out` is not a directory, holds another matrix's results or files a run
/// writes without a `matrix.json` ([`store::check_same_matrix`]), or holds
/// this matrix's finished cells without `resume`. A cell that fails (an error or a panic) does not stop the
/// others: it is listed in [`RunSummary::failed`] and `failed.json`, and
/// `summary.csv` holds the cells that finished.
pub fn run(m: &Matrix, opts: &RunOptions) -> anyhow::Result<RunSummary> {
    store::check_out_is_dir(&opts.out)?;
    crate::io::ensure_writable_dir(&opts.out)?;
    let _lock = lock::lock_out(&opts.out, "matrix")?;
    store::check_same_matrix(m, &opts.out)?;
    let all = m.cells()?;
    let mine: Vec<Cell> = all
        .iter()
        .enumerate()
        .filter(|(i, _)| opts.shard.is_none_or(|s| i % s.count == s.index))
        .map(|(_, c)| c.clone())
        .collect();
    let mut done_before: Vec<bool> = mine
        .iter()
        .map(|c| cell_complete(&opts.out, &c.key))
        .collect();
    if !opts.resume && done_before.iter().any(|d| *d) {
        return Err(StoreError::FinishedCells {
            dir: opts.out.clone(),
        }
        .into());
    }
    // A finished cell is kept only if it checks out; a damaged one is removed
    // now (so no summary ever reads it) and computed again below.
    let mut recomputed = Vec::new();
    if done_before.iter().any(|d| *d) {
        let plants = verify::plant_texts(m)?;
        for (c, done) in mine.iter().zip(done_before.iter_mut()) {
            let text = plants.get(&c.config.plant).map_or("", String::as_str);
            if !*done {
                continue;
            }
            if let Some(why) = verify::damage(m, c, &opts.out, text) {
                let dir = store::cell_dir(&opts.out, &c.key);
                std::fs::remove_dir_all(&dir)
                    .map_err(|e| anyhow::anyhow!("cannot remove {}: {e}", dir.display()))?;
                recomputed.push((c.key.clone(), why));
                *done = false;
            }
        }
    }
    m.write_json(&opts.out.join(results::MATRIX_JSON))?;
    write_text(&opts.out.join("matrix.toml"), &opts.source_text)?;
    store::create_cells_dir(&opts.out)?;
    store::clear_partials(&opts.out)?;
    let todo: Vec<&Cell> = mine
        .iter()
        .zip(&done_before)
        .filter(|(_, d)| !**d)
        .map(|(c, _)| c)
        .collect();
    let skipped = mine.len() - todo.len();
    let bar = progress_bar(todo.len(), opts.progress);
    if skipped > 0 {
        bar.println(format!("resuming: {skipped} finished cell(s) kept"));
    }
    for (key, why) in &recomputed {
        bar.println(format!(
            "cell {key} is damaged and is computed again: {why}"
        ));
    }
    let start = Instant::now();
    let best = std::sync::Mutex::new((f64::NEG_INFINITY, String::new()));
    let errors = std::sync::Mutex::new(Vec::<FailedCell>::new());
    let times = std::sync::Mutex::new((0.0f64, 0.0f64));
    let finished = AtomicUsize::new(0);
    // A shared queue instead of a recursive split: each worker takes the next
    // cell as soon as it is free, so uneven cells (a 500-step MLP evaluation vs
    // a 10-step VQC one) balance out. Order never affects results.
    let next = AtomicUsize::new(0);
    // A panicking cell is a failed cell, not a dead run: catch it here, in the
    // worker, so the scope never sees it and the other cells go on.
    let caught = |cell: &Cell| {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            run_cell(m, cell, &opts.out)
        }))
        .unwrap_or_else(|p| Err(anyhow::anyhow!("panicked: {}", panic_text(p.as_ref()))))
    };
    let run_one = |cell: &Cell| match caught(cell) {
        Ok((res, tsec, esec)) => {
            let r0 = &res.evals[0];
            {
                let mut b = best.lock().expect("lock");
                if r0.mean_return > b.0 {
                    *b = (
                        r0.mean_return,
                        format!("best {} {:.1} (σ={})", cell.key, r0.mean_return, r0.sigma),
                    );
                }
                bar.set_message(b.1.clone());
            }
            let mut t = times.lock().expect("lock");
            t.0 += tsec;
            t.1 += esec;
            finished.fetch_add(1, Ordering::Relaxed);
            bar.inc(1);
        }
        Err(e) => {
            bar.println(format!("cell {} failed: {e:#}", cell.key));
            // What the failed cell left is never trusted; a resume retries it.
            let _ = std::fs::remove_dir_all(store::partial_dir(&opts.out, &cell.key));
            errors
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .push(FailedCell {
                    cell: cell.key.clone(),
                    error: format!("{e:#}"),
                });
            bar.inc(1);
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..opts.jobs.max(1).min(todo.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(cell) = todo.get(i) else { break };
                    run_one(cell);
                }
            });
        }
    });
    bar.finish_and_clear();
    let mut failed = errors.into_inner().unwrap_or_else(|p| p.into_inner());
    let order: std::collections::HashMap<&str, usize> = mine
        .iter()
        .enumerate()
        .map(|(i, c)| (c.key.as_str(), i))
        .collect();
    failed.sort_by_key(|f| order.get(f.cell.as_str()).copied());
    let failed_path = opts.out.join(results::FAILED);
    if failed.is_empty() {
        if failed_path.exists() {
            std::fs::remove_file(&failed_path)
                .map_err(|e| anyhow::anyhow!("cannot remove {}: {e}", failed_path.display()))?;
        }
    } else {
        crate::io::write_json(
            &failed_path,
            &FailedCells {
                cells: failed.clone(),
            },
        )?;
    }
    let complete = all.iter().all(|c| cell_complete(&opts.out, &c.key));
    write_summary(m, &opts.out)?;
    let (train_seconds, eval_seconds) = times.into_inner().expect("lock");
    Ok(RunSummary {
        cells_total: mine.len(),
        computed: finished.into_inner(),
        skipped,
        recomputed,
        failed,
        seconds: start.elapsed().as_secs_f64(),
        train_seconds,
        eval_seconds,
        complete,
    })
}
