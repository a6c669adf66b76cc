//! Atomic file output, capped file input and small CSV helpers.
//!
//! Every file cpsbench reads goes through [`read_capped`] (or
//! [`read_text_capped`]): regular files only, so a FIFO or a device such as
//! `/dev/zero` is refused before any read instead of blocking or filling
//! memory, and at most a limit of bytes per kind of file, named in the error.
//!
//! Every file cpsbench writes goes through [`write_atomic`]: the bytes go to a
//! temporary file in the same directory, are flushed to disk, and the file is
//! renamed over the target. A run killed at any moment therefore leaves either
//! the old file or the complete new one, never a half file that looks whole.

use std::io::Write;
use std::path::Path;

use anyhow::Context;

/// Largest text input (plant, matrix, preset, device, run config): the
/// shipped ones are < 10 KiB.
pub const MAX_TEXT_BYTES: u64 = 1 << 20;
/// Largest policy file (`.safetensors`): the largest shipped agent has
/// ~10k parameters (40 KB); this allows networks ~6,000× larger.
pub const MAX_POLICY_BYTES: u64 = 256 << 20;
/// Largest ONNX model.
pub const MAX_MODEL_BYTES: u64 = 1 << 30;
/// Largest result file read back (`eval.csv`, `reward_log.csv`, JSON): a
/// cell's largest, `eval_episodes.csv`, is ~100 KB in the shipped studies.
pub const MAX_RESULT_BYTES: u64 = 256 << 20;
/// Largest action script (one action per line; long horizons are long files).
pub const MAX_SCRIPT_BYTES: u64 = 64 << 20;

/// `n` bytes in words: `1 MiB`, `256 MiB`, `1 GiB`, or bytes.
pub fn human_bytes(n: u64) -> String {
    match n {
        n if n >= 1 << 30 && n % (1 << 30) == 0 => format!("{} GiB", n >> 30),
        n if n >= 1 << 20 && n % (1 << 20) == 0 => format!("{} MiB", n >> 20),
        n if n >= 1 << 10 && n % (1 << 10) == 0 => format!("{} KiB", n >> 10),
        n => format!("{n} bytes"),
    }
}

/// Reads the file at `path`, at most `limit` bytes, naming `what` (`policy
/// file`, `ONNX model`) and the path in every error. The metadata is checked
/// first, so a FIFO, a device or a directory is refused before any read (no
/// hang, no endless `/dev/zero`), and so is a file already over the limit; the
/// read then goes through `Read::take`, so a file that grows while being read
/// cannot exhaust memory either.
pub fn read_capped(path: &Path, what: &str, limit: u64) -> anyhow::Result<Vec<u8>> {
    use std::io::Read;
    let p = path.display();
    let cannot = |e: &dyn std::fmt::Display| anyhow::anyhow!("cannot read {what} {p}: {e}");
    let meta = std::fs::metadata(path).map_err(|e| cannot(&e))?;
    if meta.is_dir() {
        return Err(cannot(&"it is a folder, not a file"));
    }
    if !meta.is_file() {
        return Err(cannot(
            &"not a regular file (a FIFO, socket or device cannot be read as one)",
        ));
    }
    let too_big = || {
        anyhow::anyhow!(
            "{what} {p} is larger than the limit of {} for a {what}",
            human_bytes(limit)
        )
    };
    if meta.len() > limit {
        return Err(too_big());
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(limit + 1).read_to_end(&mut bytes))
        .map_err(|e| cannot(&e))?;
    if bytes.len() as u64 > limit {
        return Err(too_big());
    }
    Ok(bytes)
}

/// [`read_capped`] of a UTF-8 text file of at most [`MAX_TEXT_BYTES`].
pub fn read_text_capped(path: &Path, what: &str) -> anyhow::Result<String> {
    read_text_limited(path, what, MAX_TEXT_BYTES)
}

/// [`read_capped`] of a UTF-8 text file of at most `limit` bytes.
pub fn read_text_limited(path: &Path, what: &str, limit: u64) -> anyhow::Result<String> {
    let bytes = read_capped(path, what, limit)?;
    String::from_utf8(bytes)
        .map_err(|e| anyhow::anyhow!("{what} {} is not UTF-8 text: {e}", path.display()))
}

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
