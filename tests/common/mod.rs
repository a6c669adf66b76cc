//! Helpers for tests that drive the real `cpsbench` binary.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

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
