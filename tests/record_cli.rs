//! Recordings through the real binary: `--record` never changes a result,
//! bad destinations fail before any work, and `replay` either launches the
//! viewer or says exactly how to install the matching one.

mod common;
use common::*;

use std::path::Path;
use std::process::Command;

fn ok(o: &std::process::Output) {
    assert!(o.status.success(), "stderr:\n{}", stderr(o));
}

/// An `.rrd` file starts with Rerun's stream header.
fn looks_like_rrd(p: &Path) {
    let bytes = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert!(
        bytes.len() > 1000,
        "{} is only {} bytes",
        p.display(),
        bytes.len()
    );
    assert_eq!(
        &bytes[..4],
        b"RRF2",
        "{} is not an .rrd stream",
        p.display()
    );
}

#[test]
fn train_with_record_gives_the_same_reward_log() {
    let d = tmpdir();
    let out = d.path().to_str().unwrap();
    let args = |exp: &'static str| {
        vec![
            "train",
            "--plant",
            "cartpole",
            "--episodes",
            "12",
            "--hidden",
            "8",
            "--seed",
            "4",
            "--batch-episodes",
            "3",
            "--quiet",
            "--out",
            out,
            "--exp",
            exp,
        ]
    };
    ok(&cpsbench(&args("plain")));
    let mut with = args("recorded");
    with.extend(["--record", "--record-every", "5"]);
    let o = cpsbench(&with);
    ok(&o);
    assert!(stdout(&o).contains("train.rrd"), "{}", stdout(&o));
    let a = std::fs::read(d.path().join("plain/reward_log.csv")).unwrap();
    let b = std::fs::read(d.path().join("recorded/reward_log.csv")).unwrap();
    assert_eq!(a, b, "--record changed reward_log.csv");
    let pa = std::fs::read(d.path().join("plain/policy_classical.safetensors")).unwrap();
    let pb = std::fs::read(d.path().join("recorded/policy_classical.safetensors")).unwrap();
    assert_eq!(pa, pb, "--record changed the trained policy");
    assert!(!d.path().join("plain/train.rrd").exists());
    looks_like_rrd(&d.path().join("recorded/train.rrd"));
}

#[test]
fn rollout_with_record_gives_the_same_dump_and_summary() {
    let d = tmpdir();
    let dump = |n: &str| d.path().join(n).to_str().unwrap().to_string();
    let base = [
        "rollout",
        "--plant",
        "cartpole",
        "--policy",
        "random",
        "--episodes",
        "3",
        "--seed",
        "9",
        "--noise",
        "0.02",
        "--process-noise",
        "0,0.01,0,0.01",
    ];
    let (a, b, rrd) = (dump("a.csv"), dump("b.csv"), dump("out.rrd"));
    let mut plain = base.to_vec();
    plain.extend(["--dump", &a]);
    let mut with = base.to_vec();
    with.extend(["--dump", &b, "--record", &rrd]);
    let (oa, ob) = (cpsbench(&plain), cpsbench(&with));
    ok(&oa);
    ok(&ob);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let summary = |o: &std::process::Output| {
        stdout(o)
            .lines()
            .filter(|l| !l.starts_with("wrote"))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    assert_eq!(summary(&oa), summary(&ob));
    looks_like_rrd(Path::new(&rrd));
    // Same on the reference backend, which draws through a kinematic rapier world.
    let rrd2 = dump("ref.rrd");
    let o = cpsbench(&[
        "rollout",
        "--backend",
        "reference",
        "--episodes",
        "2",
        "--record",
        &rrd2,
    ]);
    ok(&o);
    looks_like_rrd(Path::new(&rrd2));
}

#[test]
fn eval_record_writes_one_file_per_sigma_and_keeps_the_numbers() {
    let d = tmpdir();
    let out = d.path().to_str().unwrap();
    ok(&cpsbench(&[
        "train",
        "--episodes",
        "4",
        "--hidden",
        "8",
        "--quiet",
        "--out",
        out,
        "--exp",
        "p",
    ]));
    let policy = d.path().join("p/policy_classical.safetensors");
    let policy = policy.to_str().unwrap();
    let rec = d.path().join("recs");
    let args = [
        "eval",
        "--policy",
        policy,
        "--episodes",
        "6",
        "--noise",
        "0,0.1",
        "--json",
    ];
    let plain = cpsbench(&args);
    ok(&plain);
    let mut with = args.to_vec();
    with.extend(["--record", rec.to_str().unwrap()]);
    let o = cpsbench(&with);
    ok(&o);
    assert_eq!(
        stdout(&plain),
        stdout(&o),
        "--record changed the evaluation"
    );
    for s in ["0", "0.1"] {
        looks_like_rrd(&rec.join(format!("eval_seed0_sigma{s}.rrd")));
    }
    assert!(stderr(&o).contains("best #"), "{}", stderr(&o));
}

#[test]
fn record_to_an_unwritable_place_fails_before_running() {
    let d = tmpdir();
    let file = d.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    // A path below a regular file can never be created (even as root).
    let below = file.join("sub/out.rrd");
    let o = cpsbench(&[
        "rollout",
        "--episodes",
        "2",
        "--record",
        below.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("--record") && e.contains("cannot"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(stdout(&o).is_empty(), "ran before failing: {}", stdout(&o));

    let o = cpsbench(&["rollout", "--record", d.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("is a folder"), "{}", stderr(&o));

    ok(&cpsbench(&[
        "train",
        "--episodes",
        "2",
        "--hidden",
        "4",
        "--quiet",
        "--out",
        d.path().to_str().unwrap(),
        "--exp",
        "p",
    ]));
    let policy = d.path().join("p/policy_classical.safetensors");
    let o = cpsbench(&[
        "eval",
        "--policy",
        policy.to_str().unwrap(),
        "--episodes",
        "2",
        "--record",
        below.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--record"), "{}", stderr(&o));

    let o = cpsbench(&["train", "--episodes", "2", "--record-every", "3"]);
    assert_ne!(o.status.code(), Some(0), "--record-every without --record");
    let o = cpsbench(&[
        "train",
        "--episodes",
        "2",
        "--quiet",
        "--out",
        d.path().to_str().unwrap(),
        "--record",
        "--record-every",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--record-every"), "{}", stderr(&o));
}

fn replay(file: &str, path_env: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cpsbench"))
        .args(["replay", file])
        .env("PATH", path_env)
        .output()
        .unwrap()
}

#[test]
fn replay_without_a_viewer_says_how_to_install_it() {
    let d = tmpdir();
    let rrd = d.path().join("r.rrd");
    ok(&cpsbench(&["rollout", "--record", rrd.to_str().unwrap()]));
    let empty = d.path().join("empty-bin");
    std::fs::create_dir(&empty).unwrap();
    let o = replay(rrd.to_str().unwrap(), &empty);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    for want in [
        "not on PATH",
        "pip install rerun-sdk==0.36.3",
        "cargo install rerun-cli@0.36.3 --locked",
    ] {
        assert!(e.contains(want), "missing `{want}` in:\n{e}");
    }

    // A missing file and a file that is not a recording are named as such.
    let o = replay("/nonexistent/x.rrd", &empty);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("cannot open recording"),
        "{}",
        stderr(&o)
    );
    let bogus = d.path().join("bogus.rrd");
    std::fs::write(&bogus, "not a recording").unwrap();
    let o = replay(bogus.to_str().unwrap(), &empty);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("not a Rerun recording"),
        "{}",
        stderr(&o)
    );
}

#[cfg(unix)]
#[test]
fn replay_launches_the_viewer_on_path() {
    use std::os::unix::fs::PermissionsExt;
    let d = tmpdir();
    let rrd = d.path().join("r.rrd");
    ok(&cpsbench(&["rollout", "--record", rrd.to_str().unwrap()]));
    let bin = d.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    let log = d.path().join("viewer-args.txt");
    let viewer = bin.join("rerun");
    std::fs::write(
        &viewer,
        format!(
            "#!/bin/sh\nif [ \"$1\" = --version ]; then echo 'rerun-cli 0.36.3'; exit 0; fi\necho \"$@\" > '{}'\n",
            log.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&viewer, std::fs::Permissions::from_mode(0o755)).unwrap();
    let o = replay(rrd.to_str().unwrap(), &bin);
    ok(&o);
    let args = std::fs::read_to_string(&log).unwrap();
    assert_eq!(args.trim(), rrd.to_str().unwrap());
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
}
