//! The benchmark matrix: plants × agents × seeds × training noise, each *cell*
//! trained and then evaluated at every evaluation σ.
//!
//! ```text
//! matrix.toml ─► file (schema, validation) ─► cells (presets, layering, seeds)
//!             ─► run (shard, resume, thread pool) ─► cell (train, evaluate, record)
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
//! - **Sharding.** [`Shard`] `i/n` takes every n-th cell (by declared order)
//!   starting at i, so a scheduler's array index maps to a fixed subset;
//!   [`merge`] combines shard directories into one result.
//!
//! The files of a result directory are typed in [`crate::results`].

mod cell;
mod cells;
mod file;
mod merge;
mod run;
pub mod store;
mod summary;

pub use cell::{CellResult, run_cell};
pub use cells::{AGENT_PRESETS, Cell, preset_names};
pub use file::{Matrix, MatrixSection, RecordMode};
pub use merge::merge;
pub use run::{RunOptions, RunSummary, Shard, run};
pub use store::{StoreError, cell_complete, eval_csv};
pub use summary::{text_summary, write_summary};
