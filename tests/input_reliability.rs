//! Bad inputs through the real binary: each gives a clean error (exit code 1,
//! a message naming the field or flag and the limit), never a panic, a hang or
//! a huge allocation; and negative numbers are accepted as flag values.

mod common;
use common::*;

use std::path::Path;

/// Runs `cpsbench ARGS`, expects exit code 1 and `want` in stderr.
fn fails_with(args: &[&str], want: &str) {
    let o = cpsbench(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
    assert!(!e.contains("panicked"), "{args:?} panicked: {e}");
    assert!(e.contains(want), "{args:?}: wanted `{want}` in:\n{e}");
}

/// Runs `cpsbench ARGS` and expects success.
fn succeeds(args: &[&str]) -> String {
    let o = cpsbench(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    stdout(&o)
}

/// The cartpole file with `from` replaced by `to`, written into `dir`.
fn cartpole_with(dir: &Path, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(manifest("envs/cartpole.toml")).unwrap();
    assert!(text.contains(from), "cartpole.toml lacks `{from}`");
    let p = dir.join("bad.toml");
    std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
    p.display().to_string()
}

#[test]
fn absurd_sizes_give_the_limit() {
    let t = tmpdir();
    let out = t.path().to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["--episodes", "18446744073709551615"],
            "--episodes must be at most 10000000",
        ),
        (&["--hidden", "100000"], "--hidden must be at most 4096"),
        (
            &["--agent", "quantum", "--layers", "1000000000"],
            "--layers must be at most 64",
        ),
        (
            &["--batch-episodes", "100000000"],
            "--batch-episodes must be at most 10000000",
        ),
        (&["--sensor-delay", "1000000000000"], "--sensor-delay"),
        (&["--sensor-delay", "501"], "horizon of 500 steps"),
    ];
    for (args, want) in cases {
        let mut a = vec!["train", "--out", out, "--quiet"];
        a.extend_from_slice(args);
        fails_with(&a, want);
    }
    fails_with(
        &["rollout", "--sensor-delay", "1000000000000"],
        "at most 10000000 steps",
    );
}

#[test]
fn non_finite_and_out_of_range_plant_values_name_field_and_line() {
    let t = tmpdir();
    let d = t.path();
    let cases = [
        (
            "gravity = [0.0, -9.8]",
            "gravity = [0.0, nan]",
            "plant.gravity[1]",
        ),
        ("axis = [1.0, 0.0]", "axis = [inf, 0.0]", ".axis[0]"),
        ("mass = 1.0", "mass = 1e39", "f32 range"),
        ("mass = 0.1", "mass = 1e-300", "f32 range"),
        ("abs_max = 2.4", "abs_max = -inf", "finite"),
        ("dt = 0.02", "dt = nan", "plant.dt"),
        (
            "substeps = 2",
            "substeps = 1000000000",
            "between 1 and 10000",
        ),
        ("horizon = 500", "horizon = 100000000000", "plant.horizon"),
        ("abs_max = 2.4", "", "has no bound"),
    ];
    for (from, to, want) in cases {
        let p = cartpole_with(d, from, to);
        let o = cpsbench(&["rollout", "--plant", &p]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{to}: {e}");
        assert!(e.contains(want), "{to}: wanted `{want}` in {e}");
        // file:line: every plant error points into the file.
        assert!(e.contains(&format!("{p}:")), "{to}: no file:line in {e}");
    }
}

#[test]
fn plant_files_that_are_not_small_regular_files_are_refused_before_reading() {
    fails_with(&["rollout", "--plant", "/dev/zero"], "not a regular file");
    fails_with(
        &["rollout", "--policy", "scripted:/dev/zero"],
        "cannot read action script /dev/zero: not a regular file",
    );
    fails_with(
        &["train", "--from-config", "/dev/zero"],
        "cannot read run config /dev/zero: not a regular file",
    );
    let t = tmpdir();
    let big = t.path().join("big.toml");
    std::fs::write(&big, vec![b'#'; (1 << 20) + 1]).unwrap();
    fails_with(
        &["rollout", "--plant", big.to_str().unwrap()],
        "larger than the limit of 1 MiB",
    );
    let fifo = t.path().join("fifo.toml");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if made.is_ok_and(|s| s.success()) {
        fails_with(
            &["rollout", "--plant", fifo.to_str().unwrap()],
            "not a regular file",
        );
    }
}

#[test]
fn negative_numbers_are_flag_values() {
    for init in [
        &["--init", "-0.03,0.01,0.02,-0.01"][..],
        &["--init=-0.03,0.01,0.02,-0.01"][..],
    ] {
        let mut a = vec!["rollout"];
        a.extend_from_slice(init);
        succeeds(&a);
    }
    // Our own range check, not the argument parser's "unexpected argument".
    fails_with(&["rollout", "--noise", "-0.1"], "--noise σ must be");
    fails_with(&["rollout", "--obs-noise", "-0.1"], "--obs-noise");
    fails_with(
        &["rollout", "--process-noise", "-0.5,0,0,0"],
        "--process-noise",
    );
    // One process-noise value means every rate state.
    succeeds(&["rollout", "--process-noise", "0.5"]);
    // A list that puts noise on a position still says why.
    fails_with(
        &["rollout", "--process-noise", "0.5,0.5,0.5,0.5"],
        "is not a rate",
    );
}

#[test]
fn train_never_overwrites_silently_and_exp_stays_inside_out() {
    let t = tmpdir();
    let out = t.path().to_str().unwrap();
    let run = |extra: &[&str]| {
        let mut a = vec!["train", "--out", out, "--quiet", "--episodes", "2"];
        a.extend_from_slice(extra);
        cpsbench(&a)
    };
    for bad in ["../../x", "a/b", "", ".", ".."] {
        let o = run(&["--exp", bad]);
        assert_eq!(o.status.code(), Some(1), "{bad}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains(&format!("--exp {bad:?} ")), "{bad}: {e}");
        assert!(e.contains("becomes the run's folder"), "{bad}: {e}");
    }
    assert!(run(&["--exp", "same"]).status.success());
    let dir = t.path().join("same");
    assert!(dir.join("policy_classical.safetensors").exists());
    let o = run(&["--exp", "same", "--agent", "quantum"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("already holds a run"), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force"));
    let o = run(&["--exp", "same", "--agent", "quantum", "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join("policy_quantum.safetensors").exists());
    assert!(
        !dir.join("policy_classical.safetensors").exists(),
        "a stale policy file stayed beside the new config"
    );
}

#[test]
fn divergence_and_non_finite_inputs_are_loud() {
    let t = tmpdir();
    let out = t.path().to_str().unwrap();
    // A step of lr = 1e300 sends the parameters to ~1e300: the L2 term of the
    // next update overflows to inf. Training must stop there, naming the episode.
    let o = cpsbench(&[
        "train",
        "--out",
        out,
        "--quiet",
        "--episodes",
        "20",
        "--lr",
        "1e300",
        "--l2",
        "0.001",
        "--exp",
        "div",
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "a diverging run succeeded: {e}");
    assert!(e.contains("training diverged at episode 1"), "{e}");
    assert!(e.contains("loss is inf"), "{e}");
    assert!(!t.path().join("div/config.json").exists());

    // act: a non-finite observation is refused.
    succeeds(&[
        "train",
        "--out",
        out,
        "--quiet",
        "--episodes",
        "2",
        "--exp",
        "ok",
    ]);
    let pol = t.path().join("ok/policy_classical.safetensors");
    let pol = pol.to_str().unwrap();
    fails_with(&["act", "--policy", pol, "--obs", "nan,0,0,0"], "finite");
    fails_with(&["act", "--policy", pol, "--obs", "0,inf,0,0"], "finite");
    succeeds(&["act", "--policy", pol, "--obs", "-0.1,0,0,0"]);

    // A policy file whose weights are not finite is refused at load.
    let mut bytes = std::fs::read(pol).unwrap();
    let n = bytes.len();
    bytes[n - 8..].copy_from_slice(&f64::NAN.to_le_bytes());
    let broken = t.path().join("nan.safetensors");
    std::fs::write(&broken, bytes).unwrap();
    let b = broken.to_str().unwrap();
    fails_with(
        &["act", "--policy", b, "--obs", "0,0,0,0"],
        "must be finite",
    );
    fails_with(
        &["eval", "--policy", b, "--episodes", "1"],
        "must be finite",
    );
}
