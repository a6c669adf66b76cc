//! Every matrix file shipped in `assets/matrices/`, shrunk to a few episodes
//! but with every axis it has (plants, agents, seeds, σ, action modes, levels,
//! sweeps, challenges, hardware-noise levels, ONNX and controller agents), run
//! through the real binary: to completion, then `--resume` keeps every cell
//! and computes none, and two shards merged give the single run's files byte
//! for byte. The report of each reads without refusing a cell.

mod common;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::*;

/// Training episodes of every trained agent, and evaluation rollouts per condition.
const EPISODES: i64 = 2;
const EVAL_EPISODES: i64 = 2;

/// Runs the binary from the crate root (so plants named by a relative path
/// resolve as they do for a user running the shipped files from there).
fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cpsbench"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env_remove("CPSBENCH_ENVS")
        .output()
        .expect("run cpsbench")
}

fn ok(what: &str, o: Output) -> Output {
    assert!(
        o.status.success(),
        "{what} failed:\n{}\n{}",
        stdout(&o),
        stderr(&o)
    );
    o
}

/// `file`, shrunk into `dir`: the first two seeds, two evaluation rollouts
/// per condition (every σ kept), two training episodes per trained agent (every
/// `matrix.agents` entry becomes an `[[agents]]` table in the same order to
/// carry them), and the ONNX models' paths made absolute. Every other key,
/// and so every axis, is kept.
fn shrink(file: &Path, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(file).unwrap();
    let mut doc: toml::Table = text.parse().unwrap();
    let matrix = doc["matrix"].as_table_mut().unwrap();
    matrix["seeds"].as_array_mut().unwrap().truncate(2);
    matrix.insert("eval_episodes".into(), EVAL_EPISODES.into());
    if matrix.contains_key("greedy_episodes") {
        matrix.insert("greedy_episodes".into(), 1.into());
    }
    let listed = matrix
        .remove("agents")
        .map(|v| v.as_array().unwrap().clone())
        .unwrap_or_default();
    let controllers = ["lqr", "energy", "pid"];
    let mut agents: Vec<toml::Value> = listed
        .iter()
        .map(|a| {
            let name = a.as_str().unwrap();
            let mut t = toml::Table::new();
            t.insert("name".into(), name.into());
            let kind = if controllers.contains(&name) {
                "controller"
            } else {
                "preset"
            };
            t.insert(kind.into(), name.into());
            toml::Value::Table(t)
        })
        .collect();
    if let Some(tables) = doc.remove("agents") {
        agents.extend(tables.as_array().unwrap().iter().cloned());
    }
    let base = file.parent().unwrap();
    for a in &mut agents {
        let t = a.as_table_mut().unwrap();
        if let Some(onnx) = t.get("onnx").and_then(|v| v.as_str()) {
            let abs = base.join(onnx).canonicalize().unwrap();
            t.insert("onnx".into(), abs.display().to_string().into());
        } else if !t.contains_key("controller") {
            t.insert("episodes".into(), EPISODES.into());
        }
    }
    doc.insert("agents".into(), toml::Value::Array(agents));
    let out = dir.join(file.file_name().unwrap());
    std::fs::write(&out, toml::to_string(&doc).unwrap()).unwrap();
    out
}

fn matrix(file: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "matrix",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--no-report",
        "--jobs",
        "2",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

/// Every file of `a` equals `b`'s, by relative path (cells with their files,
/// the summary), except the wall-clock `timing.json` and the lock.
fn assert_same_results(a: &Path, b: &Path) {
    let (fa, fb) = (deterministic_files(a), deterministic_files(b));
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "different file sets");
    for ((name, x), (_, y)) in fa.iter().zip(&fb) {
        assert!(
            x == y,
            "{name} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

/// The matrix file `name` of `assets/matrices/`, shrunk: run whole, resumed,
/// run as two shards and merged.
fn check_shipped(name: &str) {
    let d = tmpdir();
    let file = shrink(&manifest(&format!("assets/matrices/{name}")), d.path());
    let single = d.path().join("single");
    let o = ok("the run", matrix(&file, &single, &[]));
    let cells = std::fs::read_dir(single.join("cells"))
        .unwrap()
        .flatten()
        .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
        .count();
    assert!(cells >= 2, "{name}: {cells} cell(s)");
    assert!(
        stdout(&o).contains(&format!(
            "{cells} cell(s) computed, 0 kept from before, 0 failed"
        )),
        "{name}: {}",
        stdout(&o)
    );
    let summary = std::fs::read(single.join("summary.csv")).unwrap();

    // A resumed run checks every cell and keeps all of them, even with the
    // file named by another path (a job started from another directory).
    let respelt = file
        .parent()
        .unwrap()
        .join(".")
        .join(file.file_name().unwrap());
    let o = ok("the resumed run", matrix(&respelt, &single, &["--resume"]));
    assert!(
        stdout(&o).contains(&format!(
            "0 cell(s) computed, {cells} kept from before, 0 failed"
        )),
        "{name}: {}\n{}",
        stdout(&o),
        stderr(&o)
    );
    assert!(!stderr(&o).contains("damaged"), "{name}: {}", stderr(&o));
    assert_eq!(
        std::fs::read(single.join("summary.csv")).unwrap(),
        summary,
        "{name}: summary.csv changed on resume"
    );

    // Two shards, merged, are the single run.
    let shards: Vec<PathBuf> = (0..2).map(|i| d.path().join(format!("shard{i}"))).collect();
    for (i, s) in shards.iter().enumerate() {
        ok("a shard", matrix(&file, s, &["--shard", &format!("{i}/2")]));
    }
    let merged = d.path().join("merged");
    let o = ok(
        "merge",
        run(&[
            "merge",
            shards[0].to_str().unwrap(),
            shards[1].to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
            "--no-report",
        ]),
    );
    assert!(
        stdout(&o).contains(&format!("{cells} cell(s) copied")),
        "{name}: {}",
        stdout(&o)
    );
    assert_eq!(
        std::fs::read(merged.join("summary.csv")).unwrap(),
        summary,
        "{name}: the merged summary.csv differs from the single run's"
    );
    assert_same_results(&single, &merged);

    // The report reads every cell of it.
    ok("the report", run(&["report", merged.to_str().unwrap()]));
}

/// Shards started with the matrix file named by different paths (relative,
/// with `./`, absolute) are one matrix: they merge into the single run's summary.
#[test]
fn shards_of_one_file_named_by_different_paths_merge() {
    let d = tmpdir();
    let file = shrink(&manifest("assets/matrices/challenges.toml"), d.path());
    let single = d.path().join("single");
    ok("the run", matrix(&file, &single, &[]));
    let spellings = [
        file.clone(),
        file.parent()
            .unwrap()
            .join(".")
            .join(file.file_name().unwrap()),
    ];
    let shards: Vec<PathBuf> = (0..2).map(|i| d.path().join(format!("shard{i}"))).collect();
    for (i, (s, f)) in shards.iter().zip(&spellings).enumerate() {
        ok("a shard", matrix(f, s, &["--shard", &format!("{i}/2")]));
    }
    let merged = d.path().join("merged");
    ok(
        "merge",
        run(&[
            "merge",
            shards[0].to_str().unwrap(),
            shards[1].to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
            "--no-report",
        ]),
    );
    assert_eq!(
        std::fs::read(merged.join("summary.csv")).unwrap(),
        std::fs::read(single.join("summary.csv")).unwrap()
    );
}

/// An ONNX agent is its model, not the folder it sits in: the same model
/// copied elsewhere (another checkout, another machine) resumes every cell.
#[test]
fn an_onnx_model_moved_elsewhere_resumes() {
    let d = tmpdir();
    let file = shrink(&manifest("assets/matrices/onnx-demo.toml"), d.path());
    let out = d.path().join("out");
    ok("the run", matrix(&file, &out, &[]));
    let cells = std::fs::read_dir(out.join("cells")).unwrap().count();
    let model = manifest("examples/python/cartpole_reinforce.onnx");
    let moved = d.path().join("elsewhere/model.onnx");
    std::fs::create_dir_all(moved.parent().unwrap()).unwrap();
    std::fs::copy(&model, &moved).unwrap();
    let text = std::fs::read_to_string(&file).unwrap();
    let old = model.canonicalize().unwrap().display().to_string();
    assert!(text.contains(&old), "{text}");
    std::fs::write(&file, text.replace(&old, &moved.display().to_string())).unwrap();
    let o = ok("the resumed run", matrix(&file, &out, &["--resume"]));
    assert!(
        stdout(&o).contains(&format!("0 cell(s) computed, {cells} kept from before")),
        "{}\n{}",
        stdout(&o),
        stderr(&o)
    );
}

/// The shipped matrix files this test covers: a new file must be added here
/// (and gets its test below).
const SHIPPED: [&str; 10] = [
    "baselines.toml",
    "challenges.toml",
    "nisq.toml",
    "onnx-demo.toml",
    "paper-reference.toml",
    "paper-sweeps.toml",
    "paper.toml",
    "plants.toml",
    "vqc-ablation.toml",
    "vqc-reupload-long.toml",
];

#[test]
fn every_shipped_matrix_file_has_a_test_here() {
    let mut files: Vec<String> = std::fs::read_dir(manifest("assets/matrices"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    files.sort();
    assert_eq!(
        files, SHIPPED,
        "add the new matrix file to SHIPPED and give it a test"
    );
}

macro_rules! shipped {
    ($($test:ident => $file:literal),* $(,)?) => {
        $(
            #[test]
            fn $test() {
                check_shipped($file);
            }
        )*
    };
}

shipped! {
    baselines_resumes_and_merges => "baselines.toml",
    challenges_resumes_and_merges => "challenges.toml",
    nisq_resumes_and_merges => "nisq.toml",
    onnx_demo_resumes_and_merges => "onnx-demo.toml",
    paper_reference_resumes_and_merges => "paper-reference.toml",
    paper_sweeps_resumes_and_merges => "paper-sweeps.toml",
    paper_resumes_and_merges => "paper.toml",
    plants_resumes_and_merges => "plants.toml",
    vqc_ablation_resumes_and_merges => "vqc-ablation.toml",
    vqc_reupload_long_resumes_and_merges => "vqc-reupload-long.toml",
}
