//! Helpers for tests that drive the real `cpsbench` binary.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs `cpsbench ARGS` and returns its output.
pub fn cpsbench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cpsbench"))
        .args(args)
        .env_remove("CPSBENCH_ENVS")
        .output()
        .expect("run cpsbench")
}

/// Stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh temporary directory.
pub fn tmpdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("tempdir")
}

/// Path inside the crate.
pub fn manifest(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// A committed Gymnasium fixture (`tests/fixtures/gymnasium/NAME`), parsed.
pub fn gym_fixture(name: &str) -> serde_json::Value {
    let p = manifest(&format!("tests/fixtures/gymnasium/{name}"));
    let text = std::fs::read_to_string(&p)
        .unwrap_or_else(|e| panic!("missing fixture {}: {e}", p.display()));
    serde_json::from_str(&text).expect("fixture is JSON")
}

/// A JSON array of numbers.
pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Every deterministic file of a result directory, as (relative path, bytes).
pub fn deterministic_files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut out = vec![(
        "summary.csv".to_string(),
        std::fs::read(dir.join("summary.csv")).unwrap(),
    )];
    let mut cells: Vec<_> = std::fs::read_dir(dir.join("cells"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    cells.sort();
    for c in cells {
        for f in [
            "reward_log.csv",
            "eval.csv",
            "eval_episodes.csv",
            "config.json",
            "policy_classical.safetensors",
            "policy_quantum.safetensors",
        ] {
            let p = c.join(f);
            if p.exists() {
                out.push((
                    format!("{}/{f}", c.file_name().unwrap().to_string_lossy()),
                    std::fs::read(p).unwrap(),
                ));
            }
        }
    }
    out
}

/// Runs `cpsbench matrix FILE --out OUT --quiet --no-report EXTRA…`.
pub fn matrix_cmd(file: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "matrix",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--no-report",
    ];
    args.extend_from_slice(extra);
    cpsbench(&args)
}

/// Starts `cpsbench matrix FILE --out OUT --quiet --no-report --jobs 1` in the
/// background (for kill and concurrency tests).
pub fn spawn_matrix(file: &std::path::Path, out: &std::path::Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_cpsbench"))
        .args([
            "matrix",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--quiet", "--no-report", "--jobs", "1"])
        .env_remove("CPSBENCH_ENVS")
        .spawn()
        .expect("start cpsbench")
}

/// Reads and parses a committed JSON fixture (`rel` from the crate root);
/// a missing or malformed one fails, naming the script that regenerates it.
pub fn read_fixture<T: serde::de::DeserializeOwned>(rel: &str, generator: &str) -> T {
    let path = manifest(rel);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "cannot read the fixture {} ({e}); regenerate it with {generator}",
            path.display()
        )
    });
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Asserts elementwise agreement with a peer's values to `tol`; returns the largest difference.
pub fn assert_close_to(peer: &str, tol: f64, what: &str, got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let mut worst = 0.0f64;
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let diff = (g - w).abs();
        assert!(
            diff < tol,
            "{what}[{i}]: ours {g}, {peer} {w} (diff {diff:.1e})"
        );
        worst = worst.max(diff);
    }
    worst
}

// Helpers of the issue-26 tests (names, capped reads, unrepresentable values).

/// Runs `cpsbench ARGS` in `cwd`, killed after `secs` (a hang fails the test
/// instead of blocking it).
pub fn run_in(cwd: &Path, args: &[&str], secs: u64) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_cpsbench"))
        .args(args)
        .current_dir(cwd)
        .env_remove("CPSBENCH_ENVS")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start cpsbench");
    let start = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if start.elapsed() > Duration::from_secs(secs) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("cpsbench {args:?} still ran after {secs} s (a hang)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

/// Expects exit code 1, no panic, and every one of `want` in stderr.
pub fn refused(o: &Output, what: &str, want: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{what}: {e}");
    assert!(!e.contains("panicked"), "{what} panicked: {e}");
    for w in want {
        assert!(e.contains(w), "{what}: wanted `{w}` in:\n{e}");
    }
}

/// Every file under `dir` (relative path, bytes), sorted.
pub fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_path_buf();
                out.push((rel, std::fs::read(&p).unwrap_or_default()));
            }
        }
    }
    out.sort();
    out
}

/// Makes a FIFO at `p`; false where `mkfifo` is missing.
pub fn mkfifo(p: &Path) -> bool {
    Command::new("mkfifo")
        .arg(p)
        .status()
        .is_ok_and(|s| s.success())
}

/// A sparse file of `len` bytes (no disk used).
pub fn sparse(p: &Path, len: u64) {
    std::fs::File::create(p).unwrap().set_len(len).unwrap();
}

/// A one-cell matrix (`NAME`, `PLANT` to fill in): two training episodes.
pub const TINY_MATRIX: &str = r#"[matrix]
name = "NAME"
plants = ["PLANT"]
seeds = [0]
eval_noise = [0.0]
eval_episodes = 2

[[agents]]
name = "mlp-8"
agent = "classical"
hidden = 8
episodes = 2
"#;
