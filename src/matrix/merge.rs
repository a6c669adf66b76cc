//! Combining shard directories of one matrix into one result directory.

use std::path::{Path, PathBuf};

use super::Matrix;
use super::store::{self, StoreError, cell_complete, cell_dir};
use super::summary::write_summary;
use crate::io::write_text;
use crate::results;

/// Combines shard directories into `out`: checks they ran the same matrix,
/// copies their cells (identical cells may appear in several), and rebuilds
/// `summary.csv`, holding the lock on `out` ([`super::lock_out`]) meanwhile.
/// Every cell is verified first (files present, parsing, matching `done.json`
/// and today's plant file): a damaged cell is an error naming it. Returns the matrix, the number of cells copied and whether
/// the matrix is now complete.
pub fn merge(dirs: &[PathBuf], out: &Path) -> anyhow::Result<(Matrix, usize, bool)> {
    if dirs.is_empty() {
        anyhow::bail!("merge needs at least one shard directory");
    }
    let mut matrix: Option<(Matrix, String, PathBuf)> = None;
    for d in dirs {
        let p = d.join(results::MATRIX_JSON);
        if !p.exists() {
            anyhow::bail!("{} is not a matrix result (no matrix.json)", d.display());
        }
        let m = Matrix::read_json(&p)?;
        match &matrix {
            None => {
                let toml = d.join("matrix.toml");
                let src = if toml.exists() {
                    crate::io::read_text_capped(&toml, "matrix file")?
                } else {
                    String::new()
                };
                matrix = Some((m, src, d.clone()));
            }
            Some((m0, _, d0)) => {
                if &m != m0 {
                    anyhow::bail!(
                        "{} and {} ran different matrices; only shards of one matrix can be merged",
                        d0.display(),
                        d.display()
                    );
                }
            }
        }
    }
    let (m, src, _) = matrix.expect("at least one");
    crate::io::ensure_writable_dir(out)?;
    let _lock = super::lock::lock_out(out, "merge")?;
    let out_matrix = out.join(results::MATRIX_JSON);
    if out_matrix.exists() && Matrix::read_json(&out_matrix)? != m {
        return Err(StoreError::DifferentMatrix {
            dir: out.to_path_buf(),
        }
        .into());
    }
    m.write_json(&out_matrix)?;
    write_text(&out.join("matrix.toml"), &src)?;
    std::fs::create_dir_all(out.join("cells"))?;
    let mut copied = 0;
    let plants = super::verify::plant_texts(&m)?;
    for c in m.cells()? {
        let plant_text = plants.get(&c.config.plant).map_or("", String::as_str);
        for d in dirs {
            if !cell_complete(d, &c.key) {
                continue;
            }
            // A damaged cell, or one computed with another plant file, is
            // never merged as if it were a result.
            if let Some(why) = super::verify::damage(&m, &c, d, plant_text) {
                anyhow::bail!(
                    "cell {} in {} cannot be merged: {why} (resume that shard's run to recompute it)",
                    c.key,
                    d.display()
                );
            }
            let target = cell_dir(out, &c.key);
            if cell_complete(out, &c.key) {
                let read = |p: &std::path::Path| {
                    crate::io::read_capped(p, "result file", crate::io::MAX_RESULT_BYTES)
                };
                let a = read(&cell_dir(d, &c.key).join(results::EVAL))?;
                let b = read(&target.join(results::EVAL))?;
                if a != b && d.canonicalize().ok() != out.canonicalize().ok() {
                    anyhow::bail!(
                        "cell {} differs between shards ({}): results are not reproducible",
                        c.key,
                        d.display()
                    );
                }
                continue;
            }
            let tmp = store::partial_dir(out, &c.key);
            let _ = std::fs::remove_dir_all(&tmp);
            store::copy_dir(&cell_dir(d, &c.key), &tmp)?;
            std::fs::rename(&tmp, &target)?;
            copied += 1;
        }
    }
    write_summary(&m, out)?;
    merge_failed(dirs, out)?;
    let complete = m.cells()?.iter().all(|c| cell_complete(out, &c.key));
    Ok((m, copied, complete))
}

/// `out/failed.json`: every shard's failed cells that no shard finished (first
/// error per cell), so a merged result still says which cells are missing and
/// why; removed when there are none.
fn merge_failed(dirs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let mut cells: Vec<results::FailedCell> = Vec::new();
    for d in dirs {
        let p = d.join(results::FAILED);
        if !p.exists() {
            continue;
        }
        let f: results::FailedCells = results::read_json(&p)?;
        for c in f.cells {
            if !cell_complete(out, &c.cell) && !cells.iter().any(|x| x.cell == c.cell) {
                cells.push(c);
            }
        }
    }
    let path = out.join(results::FAILED);
    if cells.is_empty() {
        if path.exists() {
            std::fs::remove_file(&path)
                .map_err(|e| anyhow::anyhow!("cannot remove {}: {e}", path.display()))?;
        }
        return Ok(());
    }
    crate::io::write_json(&path, &results::FailedCells { cells })
}
