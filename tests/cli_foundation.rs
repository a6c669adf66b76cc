//! The foundation's user-facing surface, driven through the real binary:
//! plant listing and cards, rollouts on both backends, dumps, determinism and
//! clear errors for bad input.

mod common;
use common::*;

#[test]
fn plants_lists_cartpole_and_prints_its_card() {
    let o = cpsbench(&["plants"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("cartpole") && s.contains("CartPole-v1"), "{s}");
    let o = cpsbench(&["plants", "cartpole"]);
    assert!(o.status.success());
    let card = stdout(&o);
    for section in [
        "## Description",
        "## Action space",
        "## Observation space",
        "## Rewards",
        "## Starting state",
        "## Episode end",
        "push left",
    ] {
        assert!(card.contains(section), "card lacks {section}:\n{card}");
    }
}

#[test]
fn unknown_plant_lists_the_available_ones() {
    let o = cpsbench(&["rollout", "--plant", "cartpol"]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("unknown plant `cartpol`") && e.contains("cartpole"),
        "{e}"
    );
    assert!(!e.contains("panicked"));
}

fn random_mean(backend: &str) -> f64 {
    let o = cpsbench(&[
        "rollout",
        "--plant",
        "cartpole",
        "--backend",
        backend,
        "--policy",
        "random",
        "--episodes",
        "100",
        "--seed",
        "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    let line = s.lines().find(|l| l.starts_with("return ")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn random_policy_scores_about_22_on_both_backends() {
    for b in ["rapier", "reference"] {
        let m = random_mean(b);
        println!("{b}: random-policy mean return over 100 episodes = {m:.2}");
        assert!((17.0..28.0).contains(&m), "{b}: {m}");
    }
}

#[test]
fn dumps_are_bit_identical_across_runs_and_differ_across_seeds() {
    let d = tmpdir();
    let run = |name: &str, seed: &str, extra: &[&str]| {
        let p = d.path().join(name);
        let mut args = vec![
            "rollout",
            "--plant",
            "cartpole",
            "--episodes",
            "3",
            "--seed",
            seed,
            "--dump",
            p.to_str().unwrap(),
            "--obs-noise",
            "0.01",
            "--process-noise",
            "0,0.01,0,0.01",
        ];
        args.extend_from_slice(extra);
        let o = cpsbench(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(p).unwrap()
    };
    for backend in ["rapier", "reference"] {
        let a = run(&format!("a-{backend}.csv"), "5", &["--backend", backend]);
        let b = run(&format!("b-{backend}.csv"), "5", &["--backend", backend]);
        let c = run(&format!("c-{backend}.csv"), "6", &["--backend", backend]);
        assert_eq!(a, b, "{backend}: same seed must give identical bytes");
        assert_ne!(a, c);
        let text = String::from_utf8(a).unwrap();
        let header = text.lines().next().unwrap();
        assert_eq!(
            header,
            "episode,step,true_x,true_x_dot,true_theta,true_theta_dot,obs_x,obs_x_dot,obs_theta,obs_theta_dot,action,reward,terminated,truncated"
        );
        // Measurement noise shows as a gap between true and observed state.
        let row: Vec<&str> = text.lines().nth(2).unwrap().split(',').collect();
        assert_ne!(row[2], row[6]);
    }
}

#[test]
fn scripted_policy_and_init_are_replayed_exactly() {
    let d = tmpdir();
    let script = d.path().join("actions.txt");
    std::fs::write(&script, "# push right twice, then left\n1\n1\n0\n").unwrap();
    let dump = d.path().join("t.csv");
    let o = cpsbench(&[
        "rollout",
        "--backend",
        "reference",
        "--policy",
        &format!("scripted:{}", script.display()),
        "--init",
        "0,0,0.01,0",
        "--dump",
        dump.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dump).unwrap();
    let rows: Vec<Vec<String>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows[0][2..6], ["0.0", "0.0", "0.01", "0.0"]);
    assert_eq!(rows[1][10], "1");
    assert_eq!(rows[2][10], "1");
    assert_eq!(rows[3][10], "0");
    // Explicit Euler: after one step x is unchanged and x_dot = tau * xacc > 0 (pushed right).
    assert_eq!(rows[1][2], "0.0");
    assert!(rows[1][3].parse::<f64>().unwrap() > 0.0);
}

#[test]
fn bad_flags_are_rejected_with_clear_messages() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["rollout", "--episodes", "0"],
            "--episodes must be at least 1",
        ),
        (&["rollout", "--init", "1,2"], "--init needs 4 values"),
        (
            &["rollout", "--noise", "-0.1"],
            "--noise σ must be a finite number ≥ 0",
        ),
        (
            &["rollout", "--obs-noise", "0.1,0.2"],
            "--obs-noise: expected 1 or 4 values, got 2",
        ),
        (
            // One value now means every rate state (issue 15); a list that puts
            // noise on a position state is still refused.
            &["rollout", "--process-noise", "0.1,0.1,0.1,0.1"],
            "process noise acts on velocities only",
        ),
        (
            &["rollout", "--policy", "scripted:/nonexistent/a.txt"],
            "cannot read action script",
        ),
        (
            &["rollout", "--policy", "bogus"],
            "unknown --policy `bogus`",
        ),
        (
            &["rollout", "--dump", "/proc/nope/x.csv"],
            "cannot be created",
        ),
    ];
    for (args, want) in cases {
        let o = cpsbench(args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let e = stderr(&o);
        assert!(e.contains(want), "{args:?}: wanted `{want}` in:\n{e}");
        assert!(!e.contains("panicked"), "{e}");
    }
}

/// Every broken plant file gets an error naming the file, the line and the field.
#[test]
fn broken_plant_files_name_file_line_and_field() {
    let cases = [
        ("missing_mass.toml", ":19:", "missing field `mass`"),
        ("unknown_field.toml", ":9:", "unknown field `frobnicate`"),
        (
            "negative_mass.toml",
            ":20:",
            "field `mass` of body `cart` must be positive, got -1",
        ),
        (
            "missing_body.toml",
            ":43:",
            "field `child` of joint `hinge` refers to body `pol`",
        ),
        ("empty_actions.toml", ":", "the action set is empty"),
        (
            "nan_reward_threshold.toml",
            ":60:",
            "field `plant.reward_threshold` must be a finite number, got nan",
        ),
        ("syntax_error.toml", ":13:", ""),
    ];
    for (file, line, msg) in cases {
        let path = manifest(&format!("tests/bad_plants/{file}"));
        let o = cpsbench(&["rollout", "--plant", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{file}");
        let e = stderr(&o);
        assert!(
            e.contains(&format!("{file}{line}")),
            "{file}: wanted location `{file}{line}` in:\n{e}"
        );
        assert!(e.contains(msg), "{file}: wanted `{msg}` in:\n{e}");
        assert!(!e.contains("panicked"), "{e}");
    }
}

#[test]
fn every_subcommand_has_help() {
    let o = cpsbench(&["--help"]);
    assert!(o.status.success());
    let o = cpsbench(&["rollout", "--help"]);
    let h = stdout(&o);
    for flag in [
        "--plant",
        "--backend",
        "--policy",
        "--init",
        "--episodes",
        "--seed",
        "--dump",
        "--process-noise",
        "--obs-noise",
        "--noise",
    ] {
        assert!(h.contains(flag), "rollout --help lacks {flag}");
    }
}

#[test]
fn a_closed_pipe_ends_the_process_quietly() {
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_cpsbench"))
        .args(["plants", "cartpole"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away, like `| head`
    let out = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn dumping_to_a_device_writes_through_it() {
    // --dump /dev/stdout must stream to stdout, never replace the device node.
    let o = cpsbench(&["rollout", "--episodes", "1", "--dump", "/dev/stdout"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).starts_with("episode,step,true_x"),
        "{}",
        stdout(&o)
    );
    // The node itself (not what it points to: the test's own stdout may be a file).
    let node = std::fs::symlink_metadata("/dev/stdout").unwrap();
    assert!(
        !node.file_type().is_file(),
        "/dev/stdout was replaced by a regular file"
    );
}
