//! The exclusive lock on a result directory: one run or merge writes there at
//! a time.
//!
//! The lock is an OS file lock (`flock`, through [`std::fs::File::try_lock`])
//! on `OUT/.lock`, not the file's existence: the kernel drops it when the
//! holder exits, even by `kill -9`, so no stale lock is ever left behind. The
//! file names its holder (pid, host, start time) for the error a second run
//! gets. The holder removes the file when it is done, so a finished run leaves
//! nothing behind; a taker that locked a file already removed (it opened it
//! just before the removal) notices that the path no longer names its file and
//! tries again.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::Context;

use super::store::StoreError;
use crate::results::{self, LockHolder};

/// A held lock on a result directory; released (and its file removed) when
/// dropped, or released when the process ends, however it ends.
#[derive(Debug)]
pub struct OutLock {
    /// The open, locked `.lock` file: closing it releases the lock.
    _file: File,
    /// The lock file.
    pub path: PathBuf,
}

impl Drop for OutLock {
    fn drop(&mut self) {
        // Removed while still locked, so no one can lock this file after it
        // has left the directory without noticing (see `lock_out`).
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether `path` still names the open `file` (same device and inode).
fn names_file(path: &Path, file: &File) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(path), file.metadata()) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// Takes the exclusive lock on `out` (which must exist) for `command`, or
/// fails at once with [`StoreError::Locked`] naming the holder.
pub fn lock_out(out: &Path, command: &str) -> anyhow::Result<OutLock> {
    // A few tries: each failed one means a holder just finished and removed
    // the file we had opened.
    for _ in 0..100 {
        if let Some(lock) = try_lock_out(out, command)? {
            return Ok(lock);
        }
    }
    anyhow::bail!(
        "cannot lock {}: its lock file keeps being replaced",
        out.join(results::LOCK).display()
    )
}

/// One attempt of [`lock_out`]: `None` if the locked file was removed meanwhile.
fn try_lock_out(out: &Path, command: &str) -> anyhow::Result<Option<OutLock>> {
    let path = out.join(results::LOCK);
    // Never truncate on open: until we hold the lock, the text is the holder's.
    // A FIFO or device planted as the lock file would block the holder's read below.
    if let Ok(meta) = std::fs::symlink_metadata(&path)
        && !meta.is_file()
    {
        anyhow::bail!(
            "the lock file {} is not a regular file; remove it (nothing was changed)",
            path.display()
        );
    }
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("cannot open the lock file {}", path.display()))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut text = String::new();
            let _ = (&file).take(64 << 10).read_to_string(&mut text);
            let holder = match serde_json::from_str::<LockHolder>(&text) {
                Ok(h) => format!(
                    "`{}` with pid {} on host {}, started {}",
                    h.command, h.pid, h.host, h.started
                ),
                // The holder has the lock but has not written its name yet.
                Err(_) => "a process that has not named itself yet".to_string(),
            };
            return Err(StoreError::Locked {
                dir: out.to_path_buf(),
                holder,
            }
            .into());
        }
        Err(TryLockError::Error(e)) => {
            return Err(e).with_context(|| format!("cannot lock {}", path.display()));
        }
    }
    if !names_file(&path, &file) {
        return Ok(None);
    }
    let started_unix = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let holder = LockHolder {
        pid: std::process::id(),
        host: hostname(),
        started_unix,
        started: utc_text(started_unix),
        command: command.to_string(),
    };
    let text = serde_json::to_string(&holder)? + "\n";
    file.set_len(0)
        .and_then(|()| file.rewind())
        .and_then(|()| file.write_all(text.as_bytes()))
        .with_context(|| format!("cannot write the lock file {}", path.display()))?;
    Ok(Some(OutLock { _file: file, path }))
}

/// This machine's host name (`?` if it cannot be read).
fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for `buf.len()` bytes; gethostname writes at
    // most that many and we stop at the first NUL (or the end).
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if rc != 0 {
        return "?".into();
    }
    let n = buf.iter().position(|b| *b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..n]).into_owned()
}

/// `YYYY-MM-DD HH:MM:SS UTC` of a Unix time (proleptic Gregorian calendar).
fn utc_text(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Days to civil date (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_text_is_the_calendar_date() {
        assert_eq!(utc_text(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc_text(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc_text(1_781_531_622), "2026-06-15 13:53:42 UTC");
    }

    #[test]
    fn a_second_lock_names_the_holder_and_a_dropped_lock_is_free() {
        let d = tempfile::tempdir().unwrap();
        let held = lock_out(d.path(), "matrix").unwrap();
        let e = lock_out(d.path(), "merge").unwrap_err().to_string();
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        assert!(e.contains("`matrix`"), "{e}");
        drop(held);
        assert!(
            !d.path().join(results::LOCK).exists(),
            "removed when released"
        );
        lock_out(d.path(), "merge").unwrap();
    }
}
