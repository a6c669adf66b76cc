//! Atomic file output and small CSV helpers.
//!
//! Every file cpsbench writes goes through [`write_atomic`]: the bytes go to a
//! temporary file in the same directory, are flushed to disk, and the file is
//! renamed over the target. A run killed at any moment therefore leaves either
//! the old file or the complete new one, never a half file that looks whole.

use std::io::Write;
use std::path::Path;

use anyhow::Context;

/// Writes `bytes` to `path` atomically (temp file + fsync + rename); paths
/// that exist but are not plain regular files (symlinks, devices) are written through.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    // Standard output goes through this process's stdout handle, so it interleaves
    // correctly with printed text whatever fd 1 is (terminal, pipe or file).
    if path == Path::new("-") || path == Path::new("/dev/stdout") {
        let mut out = std::io::stdout().lock();
        out.write_all(bytes)?;
        out.flush()?;
        return Ok(());
    }
    // A symlink, device, FIFO or anything else that is not a plain regular file
    // (`--dump /dev/stdout`) is written through: renaming over it would replace it.
    if let Ok(meta) = std::fs::symlink_metadata(path)
        && !meta.file_type().is_file()
    {
        return std::fs::write(path, bytes)
            .with_context(|| format!("cannot write {}", path.display()));
    }
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output folder {}", dir.display()))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp.{}", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write {}", path.display()))
}

/// Writes a string atomically.
pub fn write_text(path: &Path, text: &str) -> anyhow::Result<()> {
    write_atomic(path, text.as_bytes())
}

/// Serialises `value` as pretty JSON, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let mut s = serde_json::to_string_pretty(value)?;
    s.push('\n');
    write_text(path, &s)
}

/// Checks that `dir` can be created and written, before hours of work are spent.
pub fn ensure_writable_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("output folder {} cannot be created", dir.display()))?;
    let probe = dir.join(format!(".cpsbench-write-test.{}", std::process::id()));
    std::fs::write(&probe, b"ok")
        .with_context(|| format!("output folder {} is not writable", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Formats a float for CSV with full round-trip precision (shortest repr).
pub fn fmt_f64(v: f64) -> String {
    format!("{v:?}")
}
