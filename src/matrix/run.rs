//! Running (a shard of) a matrix: which cells, resuming, a thread pool over a
//! shared queue, and the progress bar.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use super::store::{self, StoreError, cell_complete};
use super::summary::write_summary;
use super::{Cell, Matrix, run_cell};
use crate::io::write_text;
use crate::results;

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
    /// Cells skipped because complete.
    pub skipped: usize,
    /// Wall seconds.
    pub seconds: f64,
    /// Sum over computed cells of training seconds.
    pub train_seconds: f64,
    /// Sum over computed cells of evaluation seconds.
    pub eval_seconds: f64,
    /// Whether every cell of the whole matrix is now in `out`.
    pub complete: bool,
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
/// Fails with a [`StoreError`] when `out` holds another matrix's cells, holds
/// this matrix's finished cells without `resume`, or when cells fail.
pub fn run(m: &Matrix, opts: &RunOptions) -> anyhow::Result<RunSummary> {
    crate::io::ensure_writable_dir(&opts.out)?;
    store::check_same_matrix(m, &opts.out)?;
    let all = m.cells()?;
    let mine: Vec<Cell> = all
        .iter()
        .enumerate()
        .filter(|(i, _)| opts.shard.is_none_or(|s| i % s.count == s.index))
        .map(|(_, c)| c.clone())
        .collect();
    let done_before: Vec<bool> = mine
        .iter()
        .map(|c| cell_complete(&opts.out, &c.key))
        .collect();
    if !opts.resume && done_before.iter().any(|d| *d) {
        return Err(StoreError::FinishedCells {
            dir: opts.out.clone(),
        }
        .into());
    }
    m.write_json(&opts.out.join(results::MATRIX_JSON))?;
    write_text(&opts.out.join("matrix.toml"), &opts.source_text)?;
    std::fs::create_dir_all(opts.out.join("cells"))?;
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
    let start = Instant::now();
    let best = std::sync::Mutex::new((f64::NEG_INFINITY, String::new()));
    let errors = std::sync::Mutex::new(Vec::<String>::new());
    let times = std::sync::Mutex::new((0.0f64, 0.0f64));
    let finished = AtomicUsize::new(0);
    // A shared queue instead of a recursive split: each worker takes the next
    // cell as soon as it is free, so uneven cells (a 500-step MLP evaluation vs
    // a 10-step VQC one) balance out. Order never affects results.
    let next = AtomicUsize::new(0);
    let run_one = |cell: &Cell| match run_cell(m, cell, &opts.out) {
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
            errors
                .lock()
                .expect("lock")
                .push(format!("{}: {e:#}", cell.key));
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
    let errors = errors.into_inner().expect("lock");
    if !errors.is_empty() {
        return Err(StoreError::CellsFailed { errors }.into());
    }
    let complete = all.iter().all(|c| cell_complete(&opts.out, &c.key));
    write_summary(m, &opts.out)?;
    let (train_seconds, eval_seconds) = times.into_inner().expect("lock");
    Ok(RunSummary {
        cells_total: mine.len(),
        computed: finished.into_inner(),
        skipped,
        seconds: start.elapsed().as_secs_f64(),
        train_seconds,
        eval_seconds,
        complete,
    })
}
