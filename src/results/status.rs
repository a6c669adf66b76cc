//! The status files of a matrix result directory: `done.json` (a finished
//! cell, with what its files were), `failed.json` (the cells that failed) and
//! `.lock` (who is writing there now).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// `done.json`: what a finished matrix cell is. Written last, inside the
/// cell's partial directory, before the directory is renamed into place.
/// Fields are in alphabetical order, the order the file has always had; the
/// fields added later are optional, so an older `done.json` still reads (a
/// resumed run then checks that the cell's files parse instead).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Done {
    /// Agent name.
    pub agent: String,
    /// [`crate::BUILD_ID`] of the build that computed the cell.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub build: Option<String>,
    /// Cell key.
    pub cell: String,
    /// FNV-1a (hex) of the cell's resolved training config as JSON: part of the
    /// cell's identity, so a changed config never resumes over the old cell.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_hash: Option<String>,
    /// Every other file of the cell by name, as written.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub files: BTreeMap<String, FileCheck>,
    /// Plant name.
    pub plant: String,
    /// FNV-1a (hex) of the plant file text the cell was computed with: a
    /// plant file edited since then makes a resumed run recompute the cell.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_hash: Option<String>,
    /// Training seed label.
    pub seed: u64,
    /// Training observation-noise σ.
    pub train_noise: f64,
}

/// The size and a cheap hash of one file, to tell a damaged file from the one
/// that was written.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileCheck {
    /// Size in bytes.
    pub size: u64,
    /// FNV-1a of the bytes, as 16 hex digits.
    pub fnv1a: String,
}

impl FileCheck {
    /// The check of `bytes`.
    pub fn of(bytes: &[u8]) -> FileCheck {
        FileCheck {
            size: bytes.len() as u64,
            fnv1a: hex_hash(bytes),
        }
    }
}

/// FNV-1a of `bytes` as 16 hex digits (hex, so JSON readers that hold numbers
/// as doubles do not round it).
pub fn hex_hash(bytes: &[u8]) -> String {
    format!("{:016x}", crate::rng::fnv1a(bytes))
}

/// One failed cell of `failed.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailedCell {
    /// Cell key.
    pub cell: String,
    /// The error (or panic message), with its causes.
    pub error: String,
}

/// `failed.json`: the cells that failed in the last run over a result
/// directory (removed once a run leaves none failed). Failed cells leave no
/// cell directory, so a resumed run retries them.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FailedCells {
    /// In declared cell order.
    pub cells: Vec<FailedCell>,
}

/// The `.lock` file's content: who holds the lock on a result directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LockHolder {
    /// Process id.
    pub pid: u32,
    /// Host name.
    pub host: String,
    /// Start of the holder's run, seconds since the Unix epoch.
    pub started_unix: u64,
    /// The same instant, `YYYY-MM-DD HH:MM:SS UTC`.
    pub started: String,
    /// What holds it (`matrix` or `merge`).
    pub command: String,
}
