//! Reliability of the matrix through the real binary: a failing cell among
//! good ones, the lock on `--out` against a second process, verified resume of
//! damaged cells, and resume after the plant file changed.

mod common;
use std::path::Path;
use std::process::Output;

use common::*;

fn matrix(file: &Path, out: &Path, extra: &[&str]) -> Output {
    matrix_cmd(file, out, extra)
}

fn ok(o: Output) -> Output {
    assert!(
        o.status.success(),
        "failed:\n{}\n{}",
        stdout(&o),
        stderr(&o)
    );
    o
}

fn assert_same(a: &Path, b: &Path) {
    let (fa, fb) = (deterministic_files(a), deterministic_files(b));
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|x| x.0.clone()).collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "different file sets");
    for ((na, ba), (_, bb)) in fa.iter().zip(&fb) {
        assert!(
            ba == bb,
            "{na} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

/// A z0-readout VQC needs exactly two actions: its Acrobot cell (three
/// actions) fails when the policy is built, its CartPole cell trains.
const FAILING: &str = r#"
[matrix]
name = "failing"
seed = 7
plants = ["cartpole", "acrobot"]
seeds = [0, 1]
eval_noise = [0.0]
eval_episodes = 2

[[agents]]
name = "vqc"
preset = "vqc-paper"
episodes = 2
layers = 1
readout = "z0"
"#;

#[test]
fn a_failing_cell_is_listed_and_the_others_finish() {
    let d = tmpdir();
    let f = d.path().join("failing.toml");
    std::fs::write(&f, FAILING).unwrap();
    let out = d.path().join("out");
    let o = matrix(&f, &out, &["--jobs", "2"]);
    let (so, se) = (stdout(&o), stderr(&o));
    assert_eq!(o.status.code(), Some(1), "{so}\n{se}");
    for key in ["acrobot__vqc__s0__n0", "acrobot__vqc__s1__n0"] {
        assert!(se.contains(key), "failed cell {key} named:\n{se}");
        assert!(!out.join("cells").join(key).exists(), "{key} left no cell");
    }
    assert!(
        se.contains("2 cell(s) failed") && se.contains("needs exactly 2 actions"),
        "{se}"
    );
    assert!(se.contains("--resume"), "{se}");
    assert!(!se.contains("scoped thread panicked"), "{se}");
    assert!(
        so.contains("2 cell(s) computed") && so.contains("2 failed"),
        "{so}"
    );
    // The good cells are there and summarised; the failed ones are typed in failed.json.
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 1 + 2, "{summary}");
    assert!(summary.contains("cartpole__vqc__s0__n0") && summary.contains("cartpole__vqc__s1__n0"));
    let failed: cpsbench::results::FailedCells =
        cpsbench::results::read_json(&out.join("failed.json")).unwrap();
    let keys: Vec<&str> = failed.cells.iter().map(|c| c.cell.as_str()).collect();
    assert_eq!(keys, ["acrobot__vqc__s0__n0", "acrobot__vqc__s1__n0"]);
    assert!(so.contains("cartpole: mean evaluation return"), "{so}");
    // The report says which cells are missing, and why.
    ok(cpsbench(&["report", out.to_str().unwrap()]));
    let md = std::fs::read_to_string(out.join("report/summary.md")).unwrap();
    assert!(
        md.contains("**2 cell(s) failed**")
            && md.contains("`acrobot__vqc__s1__n0`: ")
            && md.contains("needs exactly 2 actions"),
        "{md}"
    );
    // A merge of the run keeps the failure record.
    let merged = d.path().join("merged");
    ok(cpsbench(&[
        "merge",
        out.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]));
    let failed2: cpsbench::results::FailedCells =
        cpsbench::results::read_json(&merged.join("failed.json")).unwrap();
    assert_eq!(failed2, failed);
    // A resume keeps the good cells and retries the failed ones.
    let o = matrix(&f, &out, &["--resume"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stdout(&o).contains("0 cell(s) computed, 2 kept from before, 2 failed"),
        "{}",
        stdout(&o)
    );
    assert!(stderr(&o).contains("acrobot__vqc__s1__n0"));
}

#[test]
fn a_second_run_on_the_same_out_refuses_and_names_the_holder() {
    let d = tmpdir();
    let out = d.path().join("out");
    let f = manifest("tests/matrices/slow.toml");
    let mut child = spawn_matrix(&f, &out);
    let lock = out.join(".lock");
    let start = std::time::Instant::now();
    while !std::fs::read_to_string(&lock).is_ok_and(|t| t.contains("\"pid\"")) {
        assert!(start.elapsed().as_secs() < 60, "the first run never locked");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let pid = format!("pid {}", child.id());
    let o = matrix(&f, &out, &["--resume"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("is in use by") && e.contains(&pid) && e.contains("host"),
        "{e}"
    );
    assert!(e.contains("--out") && e.contains("UTC"), "{e}");
    let o = cpsbench(&[
        "merge",
        out.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains(&pid), "{}", stderr(&o));
    // kill -9 leaves no stale lock: the kernel drops it with the process.
    child.kill().unwrap();
    child.wait().unwrap();
    ok(matrix(&f, &out, &["--resume", "--jobs", "2"]));
    let cells = std::fs::read_dir(out.join("cells")).unwrap().count();
    assert_eq!(cells, 6);
}

#[test]
fn damaged_cells_are_recomputed_on_resume() {
    let d = tmpdir();
    let f = manifest("tests/matrices/small.toml");
    let clean = d.path().join("clean");
    ok(matrix(&f, &clean, &["--jobs", "2"]));
    let out = d.path().join("out");
    ok(matrix(&f, &out, &["--jobs", "2"]));
    let cells = out.join("cells");
    // Truncate one cell's eval.csv to its header and first row; delete another's config.json.
    let eval = cells.join("cartpole__mlp-8__s1__n0/eval.csv");
    let text = std::fs::read_to_string(&eval).unwrap();
    let two: Vec<&str> = text.lines().take(2).collect();
    std::fs::write(&eval, two.join("\n") + "\n").unwrap();
    std::fs::remove_file(cells.join("cartpole__vqc__s2__n0/config.json")).unwrap();
    // An older done.json (no hashes) is still accepted when its files parse.
    let old_done = cells.join("cartpole__mlp-8__s0__n0/done.json");
    let mut done: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&old_done).unwrap()).unwrap();
    let o = done.as_object_mut().unwrap();
    for k in ["files", "plant_hash", "config_hash"] {
        assert!(o.remove(k).is_some(), "done.json records `{k}`");
    }
    std::fs::write(&old_done, serde_json::to_string(&done).unwrap()).unwrap();

    // merge refuses a damaged cell, naming it.
    let merged = d.path().join("merged");
    let o = cpsbench(&[
        "merge",
        out.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
        "--no-report",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("cell cartpole__mlp-8__s1__n0 in") && e.contains("cannot be merged"),
        "{e}"
    );

    let o = ok(matrix(&f, &out, &["--resume", "--jobs", "2"]));
    let e = stderr(&o);
    assert!(
        e.contains("recomputed damaged cell cartpole__mlp-8__s1__n0") && e.contains("eval.csv has"),
        "{e}"
    );
    assert!(
        e.contains("recomputed damaged cell cartpole__vqc__s2__n0") && e.contains("config.json"),
        "{e}"
    );
    assert!(
        !e.contains("cartpole__mlp-8__s0__n0"),
        "the old-style cell is kept:\n{e}"
    );
    assert!(
        stdout(&o).contains("2 cell(s) computed, 4 kept from before"),
        "{}",
        stdout(&o)
    );
    assert_same(&clean, &out);
}

#[test]
fn a_changed_plant_file_recomputes_its_cells() {
    let d = tmpdir();
    let plant = d.path().join("cartpole.toml");
    let original = std::fs::read_to_string(manifest("envs/cartpole.toml")).unwrap();
    std::fs::write(&plant, &original).unwrap();
    let f = d.path().join("m.toml");
    std::fs::write(
        &f,
        format!(
            "[matrix]\nname = \"edited\"\nplants = [{:?}]\nseeds = [0, 1]\neval_noise = [0.0]\neval_episodes = 3\n\n[[agents]]\nname = \"mlp\"\nagent = \"classical\"\nhidden = 8\nepisodes = 10\n",
            plant.display().to_string()
        ),
    )
    .unwrap();
    let out = d.path().join("out");
    ok(matrix(&f, &out, &[]));
    let before = std::fs::read(out.join("summary.csv")).unwrap();
    // Unchanged: everything is kept.
    let o = ok(matrix(&f, &out, &["--resume"]));
    assert!(
        stdout(&o).contains("0 cell(s) computed, 2 kept"),
        "{}",
        stdout(&o)
    );
    // Stronger gravity: both cells are computed again with the new physics.
    let edited = original.replace("gravity = [0.0, -9.8]", "gravity = [0.0, -12.0]");
    assert_ne!(edited, original);
    std::fs::write(&plant, edited).unwrap();
    let o = ok(matrix(&f, &out, &["--resume"]));
    let e = stderr(&o);
    assert!(e.contains("the plant file") && e.contains("changed"), "{e}");
    assert!(
        stdout(&o).contains("2 cell(s) computed, 0 kept"),
        "{}",
        stdout(&o)
    );
    assert_ne!(std::fs::read(out.join("summary.csv")).unwrap(), before);
}

#[test]
fn a_cell_from_another_build_is_recomputed_and_refused_by_merge() {
    let d = tmpdir();
    let f = d.path().join("m.toml");
    std::fs::write(
        &f,
        "[matrix]\nname = \"builds\"\nplants = [\"cartpole\"]\nseeds = [0, 1]\neval_noise = [0.0]\neval_episodes = 3\n\n[[agents]]\nname = \"mlp\"\nagent = \"classical\"\nhidden = 8\nepisodes = 10\n",
    )
    .unwrap();
    let out = d.path().join("out");
    ok(matrix(&f, &out, &[]));
    let clean = d.path().join("clean");
    std::fs::create_dir_all(&clean).unwrap();
    std::fs::copy(out.join("summary.csv"), clean.join("summary.csv")).unwrap();
    // Pretend cell s1 was computed by an older cpsbench (e.g. before a physics fix).
    let cells: Vec<_> = std::fs::read_dir(out.join("cells"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.to_string_lossy().contains("__s1__"))
        .collect();
    assert_eq!(cells.len(), 1);
    let done = cells[0].join("done.json");
    let text = std::fs::read_to_string(&done).unwrap();
    assert!(
        text.contains(&format!("\"build\": \"{}\"", cpsbench::BUILD_ID)),
        "{text}"
    );
    std::fs::write(&done, text.replace(cpsbench::BUILD_ID, "0123456789abcdef")).unwrap();
    // merge refuses to mix builds …
    let merged = d.path().join("merged");
    let o = cpsbench(&[
        "merge",
        out.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("another build of cpsbench"),
        "{}",
        stderr(&o)
    );
    // … and resume computes the cell again, with the same numbers as before.
    let o = ok(matrix(&f, &out, &["--resume"]));
    assert!(
        stderr(&o).contains("another build of cpsbench"),
        "{}",
        stderr(&o)
    );
    assert!(
        stdout(&o).contains("1 cell(s) computed, 1 kept"),
        "{}",
        stdout(&o)
    );
    assert_eq!(
        std::fs::read(out.join("summary.csv")).unwrap(),
        std::fs::read(clean.join("summary.csv")).unwrap()
    );
}
