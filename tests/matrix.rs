//! The benchmark matrix through the real binary: bit-identical results
//! whatever --jobs, order or sharding; resume after kill -9; merge; bad files.

mod common;
use std::path::Path;

use common::*;

fn run_matrix(file: &str, out: &Path, extra: &[&str]) {
    let o = matrix_cmd(&manifest(file), out, extra);
    assert!(
        o.status.success(),
        "matrix {file} {extra:?} failed:\n{}",
        stderr(&o)
    );
}

fn assert_same(a: &Path, b: &Path) {
    let (fa, fb) = (deterministic_files(a), deterministic_files(b));
    assert_eq!(fa.len(), fb.len(), "different file sets");
    for ((na, ba), (nb, bb)) in fa.iter().zip(&fb) {
        assert_eq!(na, nb);
        assert!(
            ba == bb,
            "{na} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn results_are_bit_identical_whatever_jobs_and_sharding() {
    let d = tmpdir();
    let one = d.path().join("jobs1");
    let two = d.path().join("jobs2");
    run_matrix("tests/matrices/small.toml", &one, &["--jobs", "1"]);
    run_matrix("tests/matrices/small.toml", &two, &["--jobs", "2"]);
    assert_same(&one, &two);
    let summary = std::fs::read_to_string(one.join("summary.csv")).unwrap();
    assert_eq!(
        summary.lines().count(),
        1 + 6 * 2,
        "6 cells × 2 σ rows:\n{summary}"
    );
    // Three shards, run in reverse order, merged, equal the single run.
    let shards: Vec<_> = (0..3).map(|i| d.path().join(format!("shard{i}"))).collect();
    for i in (0..3).rev() {
        run_matrix(
            "tests/matrices/small.toml",
            &shards[i],
            &["--shard", &format!("{i}/3"), "--jobs", "1"],
        );
        let n = std::fs::read_dir(shards[i].join("cells")).unwrap().count();
        assert_eq!(n, 2, "shard {i} holds 2 of the 6 cells");
    }
    let merged = d.path().join("merged");
    let mut args = vec!["merge".to_string()];
    args.extend(shards.iter().map(|s| s.display().to_string()));
    args.extend([
        "--out".into(),
        merged.display().to_string(),
        "--no-report".into(),
    ]);
    let o = cpsbench(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same(&one, &merged);
}

#[test]
fn resume_after_kill_recomputes_only_the_cells_in_flight() {
    let d = tmpdir();
    let full = d.path().join("full");
    run_matrix("tests/matrices/slow.toml", &full, &["--jobs", "1"]);
    let killed = d.path().join("killed");
    let f = manifest("tests/matrices/slow.toml");
    let mut child = spawn_matrix(&f, &killed);
    // Wait until at least one cell has finished, then kill -9 mid-run.
    let cells = killed.join("cells");
    let start = std::time::Instant::now();
    loop {
        let done = std::fs::read_dir(&cells)
            .map(|r| {
                r.flatten()
                    .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                    .count()
            })
            .unwrap_or(0);
        if done >= 2 || start.elapsed().as_secs() > 120 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert!(
        !status.success(),
        "the run should have been killed before finishing"
    );
    let finished: Vec<String> = std::fs::read_dir(&cells)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .collect();
    assert!(
        !finished.is_empty() && finished.len() < 6,
        "killed after {} cells",
        finished.len()
    );
    for c in &finished {
        // Every visible cell is complete: it only appears by rename once written.
        assert!(
            cells.join(c).join("done.json").exists(),
            "{c} is visible but incomplete"
        );
    }
    // Without --resume the finished cells are protected.
    let o = cpsbench(&[
        "matrix",
        f.to_str().unwrap(),
        "--out",
        killed.to_str().unwrap(),
        "--quiet",
        "--no-report",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    run_matrix(
        "tests/matrices/slow.toml",
        &killed,
        &["--resume", "--jobs", "2"],
    );
    assert_same(&full, &killed);
    assert!(
        std::fs::read_dir(&cells)
            .unwrap()
            .flatten()
            .all(|e| !e.file_name().to_string_lossy().starts_with('.')),
        "no partial cells left"
    );
}

#[test]
fn bad_matrix_files_get_clear_errors() {
    let d = tmpdir();
    let base = std::fs::read_to_string(manifest("tests/matrices/small.toml")).unwrap();
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "unknown_agent",
            base.replace("preset = \"vqc-paper\"", "preset = \"vqc-papr\""),
            "unknown preset `vqc-papr`",
        ),
        (
            "unknown_agent_kind",
            base.replace("agent = \"classical\"", "agent = \"clasical\""),
            "agents.mlp-8",
        ),
        (
            "empty_seeds",
            base.replace("seeds = [0, 1, 2]", "seeds = []"),
            "`matrix.seeds` is empty",
        ),
        (
            "negative_sigma",
            base.replace("eval_noise = [0.0, 0.05]", "eval_noise = [0.0, -0.05]"),
            "σ must be a finite number ≥ 0",
        ),
        (
            "duplicate_cells",
            base.replace("seeds = [0, 1, 2]", "seeds = [0, 1, 1]"),
            "duplicate cell key `cartpole__mlp-8__s1__n0`",
        ),
        (
            "unknown_field",
            base.replace(
                "eval_episodes = 4",
                "eval_episodes = 4\nevaluation_episodes = 4",
            ),
            "unknown field `evaluation_episodes`",
        ),
        (
            "bad_option",
            base.replace("hidden = 8", "hidden = 0"),
            "`hidden` must be at least 1",
        ),
        (
            "unknown_plant",
            base.replace("plants = [\"cartpole\"]", "plants = [\"cartpol\"]"),
            "unknown plant `cartpol`",
        ),
        (
            "also_greedy_with_greedy",
            base.replace(
                "eval_episodes = 4",
                "eval_episodes = 4\ngreedy = true\nalso_greedy = true",
            ),
            "`matrix.also_greedy = true` adds greedy evaluations",
        ),
        (
            "agent_name_with_slash",
            base.replace("name = \"mlp-8\"", "name = \"../mlp-8\""),
            "agent name \"../mlp-8\" contains '/', and it becomes a folder name",
        ),
    ];
    for (name, text, want) in cases {
        let p = d.path().join(format!("{name}.toml"));
        std::fs::write(&p, text).unwrap();
        let out = d.path().join(format!("out-{name}"));
        let o = cpsbench(&[
            "matrix",
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        assert_eq!(o.status.code(), Some(1), "{name}");
        let e = stderr(&o);
        assert!(e.contains(want), "{name}: wanted `{want}` in:\n{e}");
        assert!(
            e.contains(&format!("{name}.toml")),
            "{name}: the error names the file:\n{e}"
        );
        assert!(!e.contains("panicked"));
    }
    // An unwritable --out.
    let o = cpsbench(&[
        "matrix",
        manifest("tests/matrices/small.toml").to_str().unwrap(),
        "--out",
        "/proc/cpsbench-nope",
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/proc/cpsbench-nope"), "{}", stderr(&o));
    // A different matrix never mixes into a directory holding finished cells.
    let out = d.path().join("mixed");
    run_matrix("tests/matrices/small.toml", &out, &["--jobs", "2"]);
    let other = d.path().join("other.toml");
    std::fs::write(
        &other,
        base.replace("eval_episodes = 4", "eval_episodes = 5"),
    )
    .unwrap();
    let o = cpsbench(&[
        "matrix",
        other.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--resume",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("holds results of a different matrix"),
        "{}",
        stderr(&o)
    );
    // A bad shard.
    let o = cpsbench(&[
        "matrix",
        manifest("tests/matrices/small.toml").to_str().unwrap(),
        "--shard",
        "3/3",
    ]);
    assert_ne!(o.status.code(), Some(0));
    assert!(stderr(&o).contains("0 ≤ i < n"), "{}", stderr(&o));
}

/// The typed result files of a run, through the library: `matrix.json` reads
/// back as the `Matrix` that ran; `summary.csv` is rebuilt from the cells byte
/// for byte; a damaged cell file is an error naming the file and line.
#[test]
fn result_files_read_back_and_damage_is_named() {
    use cpsbench::matrix::{self, Matrix};
    use cpsbench::results::{self, EvalRow, RewardLogRow, SummaryRow, Timing};

    let d = tmpdir();
    let out = d.path().join("run");
    run_matrix("tests/matrices/small.toml", &out, &["--jobs", "2"]);
    let m = Matrix::from_path(&manifest("tests/matrices/small.toml")).unwrap();
    assert_eq!(Matrix::read_json(&out.join("matrix.json")).unwrap(), m);

    let summary = std::fs::read(out.join("summary.csv")).unwrap();
    assert_eq!(matrix::write_summary(&m, &out).unwrap(), 6);
    assert_eq!(std::fs::read(out.join("summary.csv")).unwrap(), summary);
    let rows: Vec<SummaryRow> = results::read_csv(&out.join("summary.csv")).unwrap();
    assert_eq!(rows.len(), 12);

    let cell = out.join("cells/cartpole__mlp-8__s0__n0");
    let log: Vec<RewardLogRow> = results::read_csv(&cell.join("reward_log.csv")).unwrap();
    assert_eq!(log.len(), 15);
    let t: Timing = results::read_json(&cell.join("timing.json")).unwrap();
    assert_eq!(t.env_steps, log.last().unwrap().env_steps);
    assert!(t.eval_seconds.is_some() && t.eval_env_steps.is_some());
    let evals: Vec<EvalRow> = results::read_csv(&cell.join("eval.csv")).unwrap();
    assert_eq!(evals.len(), 2);
    assert_eq!(rows[1].eval, evals[1]);

    // A damaged eval.csv: the rebuild fails naming file, line and column.
    let eval_csv = std::fs::read_to_string(cell.join("eval.csv")).unwrap();
    let mut lines: Vec<String> = eval_csv.lines().map(String::from).collect();
    lines[2] = lines[2].replacen(",false,", ",maybe,", 1);
    std::fs::write(cell.join("eval.csv"), lines.join("\n") + "\n").unwrap();
    let e = format!("{:#}", matrix::write_summary(&m, &out).unwrap_err());
    assert!(
        e.contains("cartpole__mlp-8__s0__n0/eval.csv:3") && e.contains("`greedy`"),
        "{e}"
    );
    // The same through `merge`, as a user sees it.
    let o = cpsbench(&[
        "merge",
        out.to_str().unwrap(),
        "--out",
        d.path().join("merged").to_str().unwrap(),
        "--no-report",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("eval.csv:3"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}

/// `also_greedy`: every σ is evaluated with sampled and with greedy actions on
/// the same episode seeds, in eval.csv, eval_episodes.csv and summary.csv; the
/// sampled rows are exactly those of the same matrix without it, and a
/// resumed run keeps the cells.
#[test]
fn also_greedy_adds_greedy_rows_beside_the_sampled_ones() {
    let d = tmpdir();
    let base = std::fs::read_to_string(manifest("tests/matrices/small.toml")).unwrap();
    let both = d.path().join("both.toml");
    std::fs::write(
        &both,
        base.replace("eval_episodes = 4", "eval_episodes = 4\nalso_greedy = true"),
    )
    .unwrap();
    let (one_out, both_out) = (d.path().join("one"), d.path().join("both"));
    run_matrix("tests/matrices/small.toml", &one_out, &["--jobs", "2"]);
    let o = matrix_cmd(&both, &both_out, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cell = "cells/cartpole__mlp-8__s0__n0";
    let eval = std::fs::read_to_string(both_out.join(cell).join("eval.csv")).unwrap();
    let modes: Vec<&str> = eval
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap())
        .collect();
    assert_eq!(modes, ["false", "false", "true", "true"], "{eval}");
    // The sampled half is the single-mode run's eval.csv, byte for byte.
    let single = std::fs::read_to_string(one_out.join(cell).join("eval.csv")).unwrap();
    let sampled: Vec<&str> = eval.lines().take(3).collect();
    assert_eq!(sampled, single.lines().collect::<Vec<_>>());
    let episodes = std::fs::read_to_string(both_out.join(cell).join("eval_episodes.csv")).unwrap();
    assert!(
        episodes
            .starts_with("sigma,greedy,episode,return,length,gate_noise,challenge,violations\n"),
        "{episodes}"
    );
    assert_eq!(episodes.lines().count(), 1 + 2 * 2 * 4);
    let summary = std::fs::read_to_string(both_out.join("summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 1 + 6 * 2 * 2, "{summary}");
    assert!(summary.lines().next().unwrap().contains("baseline_params"));
    // A resume verifies and keeps every cell.
    let o = matrix_cmd(&both, &both_out, &["--jobs", "2", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("computed again"), "{}", stderr(&o));
    // The report puts both side by side.
    let o = cpsbench(&["report", both_out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(both_out.join("report/summary.md")).unwrap();
    assert!(
        md.contains("Greedy return") && md.contains("Probability of improvement"),
        "{md}"
    );
}
