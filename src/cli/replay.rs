//! `cpsbench replay`: opens a recording in the Rerun viewer.
//!
//! The viewer is a separate program (it is large and needs a GPU stack), so it
//! is not built into cpsbench: this finds `rerun` on PATH and hands it the
//! file, or says exactly how to install the version that reads it.

use std::path::{Path, PathBuf};
use std::process::Command;

use clap::Args;

/// Flags of `cpsbench replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// A recording written by `rollout --record`, `eval --record` or `train --record`.
    #[arg(value_name = "FILE.rrd")]
    pub file: PathBuf,
    /// The viewer executable to run instead of `rerun` from PATH.
    #[arg(long, value_name = "PATH")]
    pub viewer: Option<PathBuf>,
}

/// The install instructions for the viewer matching this build.
pub fn install_hint() -> String {
    let v = cpsbench::record::rerun_version();
    format!(
        "install the Rerun viewer matching this build (Rerun {v}), then run this command again:\n  \
         pip install rerun-sdk=={v}\n  \
         or: cargo install rerun-cli@{v} --locked\n\
         (or open the file directly with `rerun FILE.rrd`)"
    )
}

fn find_on_path(name: &str) -> Option<PathBuf> {
    let paths = std::env::var_os("PATH")?;
    std::env::split_paths(&paths)
        .map(|d| d.join(name))
        .find(|p| is_executable(p))
}

fn is_executable(p: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        p.metadata()
            .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    }
    #[cfg(not(unix))]
    {
        p.is_file()
    }
}

/// Checks that `file` starts like an `.rrd` stream, so a wrong file fails here
/// with a clear message instead of inside the viewer.
fn check_recording(file: &Path) -> anyhow::Result<()> {
    // Only the stream header is read here (a recording may be gigabytes and is
    // the viewer's to read), but a FIFO or device would block even that read.
    let meta = std::fs::metadata(file)
        .map_err(|e| anyhow::anyhow!("cannot open recording {}: {e}", file.display()))?;
    if !meta.is_file() {
        anyhow::bail!(
            "cannot open recording {}: not a regular file (give an .rrd file)",
            file.display()
        );
    }
    let f = std::fs::File::open(file)
        .map_err(|e| anyhow::anyhow!("cannot open recording {}: {e}", file.display()))?;
    rerun::external::re_log_encoding::DecoderApp::decode_eager(std::io::BufReader::new(f))
        .map_err(|e| anyhow::anyhow!("{} is not a Rerun recording (.rrd): {e}", file.display()))?;
    Ok(())
}

/// Runs `cpsbench replay`.
pub fn run(a: ReplayArgs) -> anyhow::Result<()> {
    check_recording(&a.file)?;
    let viewer = match &a.viewer {
        Some(v) => {
            if !is_executable(v) {
                anyhow::bail!("--viewer {} is not an executable file", v.display());
            }
            v.clone()
        }
        None => {
            let exe = if cfg!(windows) { "rerun.exe" } else { "rerun" };
            find_on_path(exe).ok_or_else(|| {
                anyhow::anyhow!(
                    "the Rerun viewer (`rerun`) is not on PATH; {}",
                    install_hint()
                )
            })?
        }
    };
    if let Ok(out) = Command::new(&viewer).arg("--version").output() {
        let text = String::from_utf8_lossy(&out.stdout);
        let want = cpsbench::record::rerun_version();
        if let Some(found) = text.split_whitespace().nth(1)
            && found != want
        {
            eprintln!(
                "warning: {} is Rerun {found}; this recording was written by Rerun {want} and may not open. \
                 {}",
                viewer.display(),
                install_hint()
            );
        }
    }
    eprintln!("opening {} in {}", a.file.display(), viewer.display());
    let status = Command::new(&viewer)
        .arg(&a.file)
        .status()
        .map_err(|e| anyhow::anyhow!("cannot start {}: {e}", viewer.display()))?;
    if !status.success() {
        anyhow::bail!("the viewer {} exited with {status}", viewer.display());
    }
    Ok(())
}
