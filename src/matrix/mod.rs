//! The benchmark matrix: plants × agents × seeds × training noise, each *cell*
//! trained and then evaluated at every evaluation σ.
//!
//! ```text
//! matrix.toml ─► file (schema, validation) ─► cells (presets, layering, seeds)
//!             ─► run (shard, resume, thread pool) ─► cell (train, evaluate under
//!                conditions, record)
//!             ─► store (cells/<key>/, atomic) ─► summary (summary.csv) ◄─ merge (shards)
//! ```
//!
//! Guarantees, and how they are kept:
//! - **Determinism.** A cell's seed is derived from (matrix seed, cell key), never
//!   from run order or thread; results files hold no wall-clock values (those go
//!   to `timing.json`). Merged outputs are bit-identical whatever the number of
//!   jobs, order or sharding.
//! - **Atomic, resumable cells.** A cell is computed in `cells/.<key>.partial/`
//!   and renamed to `cells/<key>/` only when every file is written; a `kill -9`
//!   loses at most the cells in flight, and a resumed run recomputes exactly those.
//! - **One writer.** A run or merge holds an OS lock on `OUT/.lock` ([`lock_out`]);
//!   a second one refuses at once, naming the holder. The kernel drops the lock
//!   when its holder dies, so a killed run never leaves a stale lock.
//! - **Verified resume.** `done.json` records the size and FNV-1a of every file of
//!   the cell, and the hashes of its config and plant file; a resumed run (and
//!   `merge`) keeps a cell only if all of these match, its files parse and hold
//!   one row per evaluation condition the matrix evaluates it under (σ × action
//!   mode, hardware levels, challenges: derived from the very function that
//!   computes them, `conditions.rs`) with finite numbers, and recomputes it
//!   otherwise (a changed plant file, a damaged or missing file).
//! - **Never someone else's folder.** A run or merge refuses an `out` that is
//!   a file, holds another matrix's results (cells or a `summary.csv`), or
//!   holds a file a run writes without a `matrix.json`; nothing there changes.
//! - **Failed cells.** A cell whose training or evaluation fails or panics is
//!   listed (with its error) in `failed.json` and the run's summary; the other
//!   cells go on, and a resumed run retries it.
//! - **Sharding.** [`Shard`] `i/n` takes every n-th cell (by declared order)
//!   starting at i, so a scheduler's array index maps to a fixed subset;
//!   [`merge`] combines shard directories into one result.
//!
//! The files of a result directory are typed in [`crate::results`].

pub mod actions;
mod axes;
mod cell;
mod cells;
pub mod challenge;
mod conditions;
mod file;
mod lock;
mod merge;
mod run;
pub mod store;
mod summary;
mod verify;

pub use actions::ActionMode;
pub use cell::{CellResult, run_cell};
pub use cells::{AGENT_PRESETS, Cell, OnnxAgent, preset_names};
pub use file::{Matrix, MatrixSection, RecordMode};
pub use lock::{OutLock, lock_out};
pub use merge::merge;
pub use run::{RunOptions, RunSummary, Shard, run};
pub use store::{StoreError, cell_complete, eval_csv};
pub use summary::{text_summary, write_summary};
pub use verify::check_cell_files;
