//! Typed result files: one serde row type per file a run or a matrix writes,
//! shared by the writers (training, the matrix) and the readers (`summary.csv`,
//! `merge`, `report`).
//!
//! | file                | type                | written by                    |
//! |---------------------|---------------------|-------------------------------|
//! | `reward_log.csv`    | [`RewardLogRow`] ([`RewardLogReturn`]: its `return` column) | training (one row per episode) |
//! | `eval.csv`          | [`EvalRow`]         | a matrix cell (one row per σ)  |
//! | `eval_episodes.csv` | [`EvalEpisodeRow`]  | a matrix cell (one row per σ × episode) |
//! | `summary.csv`       | [`SummaryRow`]      | the matrix (one row per cell × σ) |
//! | `timing.json`       | [`Timing`]          | training; a matrix cell adds its evaluation |
//! | `done.json`         | [`Done`]            | a matrix cell, last, to mark it complete (with [`FileCheck`]s) |
//! | `failed.json`       | [`FailedCells`]     | a matrix run whose cells failed |
//! | `.lock`             | [`LockHolder`]      | a matrix run or merge, while it writes |
//! | `matrix.json`       | [`crate::matrix::Matrix`] | the matrix run and `merge` |
//! | `config.json`       | [`crate::train::RunConfig`] | training               |
//!
//! Floats are written as Rust's shortest round-trip representation
//! ([`crate::io::fmt_f64`], `{:?}`), not the csv crate's own float format, so
//! a value read back and written again gives the same bytes: `summary.csv` is
//! rebuilt from the cells' files byte for byte. Readers match columns by name,
//! so a column added later does not break an older reader; a damaged row is an
//! error that names the file and line.

use std::path::Path;

use anyhow::{Context, bail};
use csv::StringRecord;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::io::fmt_f64;

/// Per-episode training log of a run directory or matrix cell.
pub const REWARD_LOG: &str = "reward_log.csv";
/// Evaluation summary per σ of a matrix cell.
pub const EVAL: &str = "eval.csv";
/// Every evaluation episode of a matrix cell.
pub const EVAL_EPISODES: &str = "eval_episodes.csv";
/// One row per cell × σ of a matrix result directory.
pub const SUMMARY: &str = "summary.csv";
/// Wall-clock numbers of a run (never part of a deterministic file).
pub const TIMING: &str = "timing.json";
/// Written last into a matrix cell: its presence marks the cell complete.
pub const DONE: &str = "done.json";
/// The resolved configuration of a run.
pub const CONFIG: &str = "config.json";
/// The resolved matrix of a matrix result directory.
pub const MATRIX_JSON: &str = "matrix.json";
/// The cells of a matrix result directory that failed in its last run.
pub const FAILED: &str = "failed.json";
/// The lock file of a matrix result directory: held (`flock`) while a run or
/// a merge writes there; it names its holder.
pub const LOCK: &str = ".lock";

mod status;
pub use status::{Done, FailedCell, FailedCells, FileCheck, LockHolder, hex_hash};

/// A row type of a CSV result file: its columns in file order, and how a
/// record is read back.
///
/// `COLUMNS` are the serde field names in declaration order (a test checks
/// this); they are written as the header even when there are no rows.
pub trait CsvRow: Serialize + Sized {
    /// Header of the file, in column order.
    const COLUMNS: &'static [&'static str];
    /// Columns of [`CsvRow::COLUMNS`] that files written before them lack:
    /// readers accept their absence (the field then takes its serde default).
    const OPTIONAL: &'static [&'static str] = &[];
    /// Reads one record, matching its columns by name against `header`.
    fn from_record(rec: &StringRecord, header: &StringRecord) -> csv::Result<Self>;
}

/// Implements [`CsvRow`] for a flat row type: its columns, read back by serde
/// field name.
macro_rules! flat_csv_row {
    ($t:ty, $columns:expr) => {
        flat_csv_row!($t, $columns, &[]);
    };
    ($t:ty, $columns:expr, $optional:expr) => {
        impl CsvRow for $t {
            const COLUMNS: &'static [&'static str] = $columns;
            const OPTIONAL: &'static [&'static str] = $optional;
            fn from_record(rec: &StringRecord, header: &StringRecord) -> csv::Result<Self> {
                rec.deserialize(Some(header))
            }
        }
    };
}

/// Serialises an `f64` field as [`fmt_f64`] (shortest round-trip repr), the
/// format every cpsbench CSV uses.
fn ser_f64<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&fmt_f64(*v))
}

/// One row of `reward_log.csv`: one training episode (deterministic: no
/// wall-clock column).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardLogRow {
    /// Episode index (0-based).
    pub episode: usize,
    /// Undiscounted return.
    #[serde(rename = "return", serialize_with = "ser_f64")]
    pub ret: f64,
    /// Steps.
    pub length: usize,
    /// Loss of the update this episode belonged to.
    #[serde(serialize_with = "ser_f64")]
    pub loss: f64,
    /// Gradient norm before clipping.
    #[serde(serialize_with = "ser_f64")]
    pub grad_norm: f64,
    /// Learning rate used by that update.
    #[serde(serialize_with = "ser_f64")]
    pub lr: f64,
    /// Cumulative environment steps so far.
    pub env_steps: usize,
}

flat_csv_row!(
    RewardLogRow,
    &[
        "episode",
        "return",
        "length",
        "loss",
        "grad_norm",
        "lr",
        "env_steps"
    ]
);

/// The `return` column of `reward_log.csv` alone: what the report reads, so a
/// log whose other columns differ (older or newer writers) still reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardLogReturn {
    /// Undiscounted return of the episode.
    #[serde(rename = "return", serialize_with = "ser_f64")]
    pub ret: f64,
}

flat_csv_row!(RewardLogReturn, &["return"]);

/// The `return` and (if present) `env_steps` columns of `reward_log.csv`:
/// what the report's efficiency tables read (steps to reach a return).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardLogProgress {
    /// Undiscounted return of the episode.
    #[serde(rename = "return", serialize_with = "ser_f64")]
    pub ret: f64,
    /// Cumulative environment steps after this episode (`None` when the
    /// file has no such column).
    #[serde(default)]
    pub env_steps: Option<usize>,
}

flat_csv_row!(RewardLogProgress, &["return", "env_steps"], &["env_steps"]);

/// The columns of `eval.csv` (also the middle columns of `summary.csv`).
const EVAL_COLUMNS: [&str; 11] = [
    "sigma",
    "episodes",
    "greedy",
    "mean_return",
    "std_return",
    "success_rate",
    "mean_length",
    "gate_noise",
    "challenge",
    "violation_rate",
    "episodes_with_violation",
];

/// Columns added after the first result files were written.
const GATE_NOISE_OPTIONAL: &[&str] = &[
    "gate_noise",
    "challenge",
    "violation_rate",
    "episodes_with_violation",
];

/// One row of `eval.csv`: the M evaluation episodes of a cell at one σ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalRow {
    /// Evaluation observation-noise σ.
    #[serde(serialize_with = "ser_f64")]
    pub sigma: f64,
    /// Evaluation episodes M.
    pub episodes: usize,
    /// Greedy (argmax) actions instead of sampled ones.
    pub greedy: bool,
    /// Mean return over the M episodes.
    #[serde(serialize_with = "ser_f64")]
    pub mean_return: f64,
    /// Population std of the return over the M episodes.
    #[serde(serialize_with = "ser_f64")]
    pub std_return: f64,
    /// Fraction of successful episodes.
    #[serde(serialize_with = "ser_f64")]
    pub success_rate: f64,
    /// Mean episode length.
    #[serde(serialize_with = "ser_f64")]
    pub mean_length: f64,
    /// The VQC's hardware-noise level of a matrix's `eval_gate_noise` sweep
    /// (its label); empty when the matrix has no such sweep or the agent is
    /// not a VQC.
    #[serde(default)]
    pub gate_noise: String,
    /// The challenge of a matrix's `eval_challenges` (its label); empty: none.
    #[serde(default)]
    pub challenge: String,
    /// Fraction of the evaluation steps that broke a safety constraint.
    #[serde(default, serialize_with = "ser_f64")]
    pub violation_rate: f64,
    /// Evaluation episodes with at least one constraint violation.
    #[serde(default)]
    pub episodes_with_violation: usize,
}

flat_csv_row!(EvalRow, &EVAL_COLUMNS, GATE_NOISE_OPTIONAL);

/// One row of `eval_episodes.csv`: one evaluation episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalEpisodeRow {
    /// Evaluation observation-noise σ.
    #[serde(serialize_with = "ser_f64")]
    pub sigma: f64,
    /// Greedy (argmax) actions instead of sampled ones (absent, i.e. false,
    /// in files written before a cell could evaluate both).
    #[serde(default)]
    pub greedy: bool,
    /// Episode index at this σ (0-based).
    pub episode: usize,
    /// Undiscounted return.
    #[serde(rename = "return", serialize_with = "ser_f64")]
    pub ret: f64,
    /// Steps.
    pub length: usize,
    /// Hardware-noise level label, as in [`EvalRow::gate_noise`].
    #[serde(default)]
    pub gate_noise: String,
    /// Challenge label, as in [`EvalRow::challenge`].
    #[serde(default)]
    pub challenge: String,
    /// Steps of the episode that broke a safety constraint.
    #[serde(default)]
    pub violations: usize,
}

flat_csv_row!(
    EvalEpisodeRow,
    &[
        "sigma",
        "greedy",
        "episode",
        "return",
        "length",
        "gate_noise",
        "challenge",
        "violations"
    ],
    &["greedy", "gate_noise", "challenge", "violations"]
);

/// The header `summary.csv` carries: [`SummaryCell`], [`EvalRow`] and
/// [`TrainTotals`] columns; readers check that every column is present.
pub const SUMMARY_COLUMNS: [&str; 21] = concat([
    &["cell", "plant", "agent", "seed", "train_noise"],
    &EVAL_COLUMNS,
    &[
        "num_params",
        "baseline_params",
        "train_episodes",
        "train_env_steps",
        "train_last100_mean",
    ],
]);

/// The `N` column names of `parts`, one after another (a const fn, so that a
/// header built from parts is still a constant).
const fn concat<const N: usize>(parts: [&[&'static str]; 3]) -> [&'static str; N] {
    let mut out = [""; N];
    let (mut k, mut p) = (0, 0);
    while p < parts.len() {
        let mut i = 0;
        while i < parts[p].len() {
            out[k] = parts[p][i];
            k += 1;
            i += 1;
        }
        p += 1;
    }
    assert!(k == N, "SUMMARY_COLUMNS: wrong column count");
    out
}

/// The columns of `summary.csv` that name its cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryCell {
    /// Cell key, e.g. `cartpole__mlp-64__s0__n0`.
    #[serde(rename = "cell")]
    pub key: String,
    /// Plant name.
    pub plant: String,
    /// Agent name (a key of `matrix.json`'s `agents`).
    pub agent: String,
    /// Training seed.
    pub seed: u64,
    /// Training-time observation noise σ.
    #[serde(serialize_with = "ser_f64")]
    pub train_noise: f64,
}

/// The columns of `summary.csv` that total the cell's training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainTotals {
    /// Trained parameters of the policy.
    pub num_params: usize,
    /// Trained parameters of the baseline/critic (0 in files written before
    /// the column existed, which had no way to say).
    #[serde(default)]
    pub baseline_params: usize,
    /// Training episodes.
    pub train_episodes: usize,
    /// Environment steps taken in training.
    pub train_env_steps: usize,
    /// Mean training return over the last 100 episodes.
    #[serde(serialize_with = "ser_f64")]
    pub train_last100_mean: f64,
}

/// One row of `summary.csv`: one cell at one evaluation σ — the cell, its
/// `eval.csv` row at that σ, and its training totals, as flat columns
/// ([`SUMMARY_COLUMNS`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryRow {
    /// Which cell.
    pub cell: SummaryCell,
    /// The evaluation at this σ.
    pub eval: EvalRow,
    /// The cell's training.
    pub train: TrainTotals,
}

impl CsvRow for SummaryRow {
    const COLUMNS: &'static [&'static str] = &SUMMARY_COLUMNS;
    const OPTIONAL: &'static [&'static str] = &[
        "baseline_params",
        "gate_noise",
        "challenge",
        "violation_rate",
        "episodes_with_violation",
    ];

    fn from_record(rec: &StringRecord, header: &StringRecord) -> csv::Result<Self> {
        // Each part picks its own columns by name from the same record.
        Ok(SummaryRow {
            cell: rec.deserialize(Some(header))?,
            eval: rec.deserialize(Some(header))?,
            train: rec.deserialize(Some(header))?,
        })
    }
}

/// `timing.json`: wall-clock numbers of one run or cell.
///
/// Training writes the training fields; a matrix cell rewrites the file with
/// its evaluation too. Fields are declared in alphabetical order, the order
/// the file has always had.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Training environment steps.
    pub env_steps: usize,
    /// Evaluation environment steps (matrix cells only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_env_steps: Option<usize>,
    /// Evaluation wall-clock seconds, all σ (matrix cells only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_seconds: Option<f64>,
    /// Training wall-clock seconds.
    pub train_seconds: f64,
    /// Training wall-clock µs per environment step.
    pub us_per_step: f64,
}

impl Timing {
    /// The timing of a training run of `env_steps` steps in `seconds`.
    pub fn train(seconds: f64, env_steps: usize) -> Timing {
        Timing {
            env_steps,
            eval_env_steps: None,
            eval_seconds: None,
            train_seconds: seconds,
            us_per_step: seconds * 1e6 / env_steps.max(1) as f64,
        }
    }

    /// This timing with an evaluation of `env_steps` steps in `seconds`.
    pub fn with_eval(self, seconds: f64, env_steps: usize) -> Timing {
        Timing {
            eval_env_steps: Some(env_steps),
            eval_seconds: Some(seconds),
            ..self
        }
    }
}

/// The CSV text of `rows`, header first (also with no rows).
pub fn csv_text<R: CsvRow>(rows: &[R]) -> String {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    // Serialising into memory cannot fail for these flat rows of numbers and
    // strings; a failure would be a bug in a row type.
    w.write_record(R::COLUMNS).expect("csv header");
    for r in rows {
        w.serialize(r).expect("csv row");
    }
    let bytes = w.into_inner().expect("csv buffer");
    String::from_utf8(bytes).expect("csv is UTF-8")
}

/// Writes `rows` to `path` as CSV, atomically.
pub fn write_csv<R: CsvRow>(path: &Path, rows: &[R]) -> anyhow::Result<()> {
    crate::io::write_text(path, &csv_text(rows))
}

/// Reads a CSV result file. Columns are matched by name (order is free, extra
/// columns are ignored); a missing column or a damaged row is an error that
/// names the file, and the line for a row.
pub fn read_csv<R: CsvRow>(path: &Path) -> anyhow::Result<Vec<R>> {
    let text = crate::io::read_text_limited(path, "result file", crate::io::MAX_RESULT_BYTES)?;
    parse_csv(&text, &path.display().to_string())
}

/// Parses CSV text of a result file; `source` names it in errors.
pub fn parse_csv<R: CsvRow>(text: &str, source: &str) -> anyhow::Result<Vec<R>> {
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let header = rdr
        .headers()
        .with_context(|| format!("{source}: cannot read the header"))?
        .clone();
    let missing: Vec<&str> = R::COLUMNS
        .iter()
        .copied()
        .filter(|c| !R::OPTIONAL.contains(c) && !header.iter().any(|h| h == *c))
        .collect();
    if !missing.is_empty() {
        bail!(
            "{source}: missing column(s) {} (expected header: {})",
            missing.join(", "),
            R::COLUMNS.join(",")
        );
    }
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let row = rec
            .and_then(|rec| R::from_record(&rec, &header))
            .map_err(|e| row_error(&e, &header, source))?;
        rows.push(row);
    }
    Ok(rows)
}

/// `FILE:LINE: bad row: column `x`: why`, from a csv read or deserialise error.
fn row_error(e: &csv::Error, header: &StringRecord, source: &str) -> anyhow::Error {
    let line = e.position().map_or(0, |p| p.line());
    let what = match e.kind() {
        csv::ErrorKind::Deserialize { err, .. } => match err.field() {
            Some(i) => format!(
                "column `{}`: {}",
                header.get(i as usize).unwrap_or("?"),
                err.kind()
            ),
            None => err.kind().to_string(),
        },
        _ => e.to_string(),
    };
    anyhow::anyhow!("{source}:{line}: bad row: {what}")
}

/// Reads a JSON result file (`timing.json`, `done.json`, `matrix.json`,
/// `config.json`), naming the file on error.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let text = crate::io::read_text_limited(path, "result file", crate::io::MAX_RESULT_BYTES)?;
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    serde_json::from_str(&text).with_context(|| format!("{} is not a valid {name}", path.display()))
}

/// Writes `reward_log.csv` of a run into `dir`.
pub fn write_reward_log(dir: &Path, rows: &[RewardLogRow]) -> anyhow::Result<()> {
    write_csv(&dir.join(REWARD_LOG), rows)
}

/// Writes `timing.json` into `dir`.
pub fn write_timing(dir: &Path, timing: &Timing) -> anyhow::Result<()> {
    crate::io::write_json(&dir.join(TIMING), timing)
}

/// Writes `config.json` (any serialisable run config) into `dir`.
pub fn write_config<C: Serialize>(dir: &Path, config: &C) -> anyhow::Result<()> {
    crate::io::write_json(&dir.join(CONFIG), config)
}

#[cfg(test)]
mod tests;
