//! The agents' user-facing surface through the real binary: the paper's
//! commands as written, config.json reruns, act / eval output, bad options.

mod common;
use common::*;

fn train(dir: &std::path::Path, exp: &str, args: &[&str]) -> std::path::PathBuf {
    let mut a = vec![
        "train",
        "--out",
        dir.to_str().unwrap(),
        "--exp",
        exp,
        "--quiet",
    ];
    a.extend_from_slice(args);
    let o = cpsbench(&a);
    assert!(o.status.success(), "train {args:?}: {}", stderr(&o));
    dir.join(exp)
}

#[test]
fn paper_commands_work_as_written_and_config_json_reruns_bit_identically() {
    let d = tmpdir();
    // The paper's appendix commands, shortened to 30 episodes to keep the test fast.
    let mlp = train(
        d.path(),
        "mlp_stable",
        &[
            "--agent",
            "classical",
            "--episodes",
            "30",
            "--lr",
            "0.005",
            "--hidden",
            "64",
            "--noise",
            "0.0",
        ],
    );
    let vqc = train(
        d.path(),
        "qrl_stable",
        &[
            "--agent",
            "quantum",
            "--episodes",
            "30",
            "--lr",
            "0.005",
            "--hidden",
            "64",
            "--noise",
            "0.0",
        ],
    );
    for (dir, kind, params) in [(&mlp, "classical", 4610), (&vqc, "quantum", 36)] {
        for f in ["config.json", "reward_log.csv", "timing.json"] {
            assert!(dir.join(f).exists(), "{f}");
        }
        assert!(dir.join(format!("policy_{kind}.safetensors")).exists());
        let cfg: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).unwrap())
                .unwrap();
        assert_eq!(cfg["num_params"], params);
        let log = std::fs::read_to_string(dir.join("reward_log.csv")).unwrap();
        assert_eq!(
            log.lines().next().unwrap(),
            "episode,return,length,loss,grad_norm,lr,env_steps"
        );
        assert_eq!(log.lines().count(), 31);
        // Rerun from config.json: byte-identical log and policy.
        let cfg_path = dir.join("config.json");
        let again = train(
            d.path(),
            &format!("{kind}_again"),
            &["--from-config", cfg_path.to_str().unwrap()],
        );
        assert_eq!(
            std::fs::read(dir.join("reward_log.csv")).unwrap(),
            std::fs::read(again.join("reward_log.csv")).unwrap()
        );
        assert_eq!(
            std::fs::read(dir.join(format!("policy_{kind}.safetensors"))).unwrap(),
            std::fs::read(again.join(format!("policy_{kind}.safetensors"))).unwrap()
        );
    }
    // A different seed gives a different run.
    let other = train(
        d.path(),
        "seed1",
        &["--agent", "classical", "--episodes", "30", "--seed", "1"],
    );
    assert_ne!(
        std::fs::read(mlp.join("reward_log.csv")).unwrap(),
        std::fs::read(other.join("reward_log.csv")).unwrap()
    );
    // --from-config fixes the whole configuration.
    let cfg_path = mlp.join("config.json");
    let o = cpsbench(&[
        "train",
        "--from-config",
        cfg_path.to_str().unwrap(),
        "--lr",
        "0.1",
        "--out",
        d.path().to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--lr cannot be combined with --from-config"),
        "{}",
        stderr(&o)
    );

    // act: probabilities (and the VQC's readout) as JSON.
    let o = cpsbench(&[
        "act",
        "--policy",
        vqc.join("policy_quantum.safetensors").to_str().unwrap(),
        "--obs",
        "0.0,0.1,-0.02,0.3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let p: Vec<f64> = j["probs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(p.len(), 2);
    assert!((p[0] + p[1] - 1.0).abs() < 1e-12);
    let z = j["readout"][0].as_f64().unwrap();
    // Paper eq. (11): π(a=1|s) = σ(2z).
    assert!((p[1] - 1.0 / (1.0 + (-2.0 * z).exp())).abs() < 1e-12);

    // eval --json: the documented keys.
    let o = cpsbench(&[
        "eval",
        "--policy",
        mlp.join("policy_classical.safetensors").to_str().unwrap(),
        "--episodes",
        "5",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    for k in [
        "mean_return",
        "std_return",
        "success_rate",
        "mean_length",
        "episodes",
    ] {
        assert!(j.get(k).is_some(), "eval --json lacks {k}: {j}");
    }
    assert_eq!(j["episodes"], 5);
    // The σ sweep gives one object per σ.
    let o = cpsbench(&[
        "eval",
        "--policy",
        mlp.join("policy_classical.safetensors").to_str().unwrap(),
        "--episodes",
        "3",
        "--noise",
        "0,0.1",
        "--json",
    ]);
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(j.as_array().unwrap().len(), 2);
}

#[test]
fn bad_training_options_are_rejected_with_clear_messages() {
    let d = tmpdir();
    let out = d.path().to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--episodes", "0"], "--episodes must be at least 1"),
        (
            &["--lr", "NaN"],
            "--lr must be a positive finite number, got NaN",
        ),
        (&["--lr", "-0.1"], "--lr must be a positive finite number"),
        (&["--gamma", "1.5"], "--gamma must be in (0, 1]"),
        (&["--hidden", "0"], "--hidden must be at least 1"),
        (
            &[
                "--agent",
                "quantum",
                "--readout",
                "z0",
                "--plant",
                "acrobot",
            ],
            "per-action",
        ),
        (&["--plant", "nope"], "unknown plant `nope`"),
        (
            &["--agent", "quantum", "--s-max", "0"],
            "--s-max values must be positive",
        ),
    ];
    for (args, want) in cases {
        let mut a = vec!["train", "--out", out, "--quiet"];
        a.extend_from_slice(args);
        if !args.contains(&"--episodes") {
            a.extend_from_slice(&["--episodes", "2"]);
        }
        let o = cpsbench(&a);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains(want), "{args:?}: wanted `{want}` in:\n{e}");
        assert!(!e.contains("panicked"));
    }
    let o = cpsbench(&["train", "--out", "/proc/nope", "--episodes", "2", "--quiet"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/proc/nope"));
    let o = cpsbench(&["eval", "--policy", "/nonexistent/policy.safetensors"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("cannot read policy file"),
        "{}",
        stderr(&o)
    );
}

/// Every run's config.json says what it trained: the policy's parameters, the
/// baseline's (the value critic of a `+critic` preset; none for the paper's
/// agents, whose baseline is the batch mean), their total, and for a VQC the
/// parameters inside its gates.
#[test]
fn config_json_splits_trained_parameters_into_policy_and_critic() {
    let d = tmpdir();
    // (preset, policy, baseline, circuit): a 4-64-64-2 MLP is 4,610; the
    // 4-64-64-1 critic 4,545; the paper's VQC 36 angles; vqc-reupload 36
    // angles + 12 input scales (in the gates) + 2 output weights (classical).
    for (preset, policy, baseline, circuit) in [
        ("mlp-64", 4610, 0, None),
        ("mlp-64+critic", 4610, 4545, None),
        ("vqc-paper", 36, 0, Some(36)),
        ("vqc-paper+critic", 36, 4545, Some(36)),
        ("vqc-reupload", 50, 0, Some(48)),
        ("vqc-reupload+critic", 50, 4545, Some(48)),
    ] {
        let exp = preset.replace('+', "_");
        let dir = train(d.path(), &exp, &["--preset", preset, "--episodes", "2"]);
        let cfg: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).unwrap())
                .unwrap();
        assert_eq!(cfg["num_params"], policy, "{preset}");
        assert_eq!(cfg["baseline_params"], baseline, "{preset}");
        assert_eq!(cfg["total_params"], policy + baseline, "{preset}");
        match circuit {
            Some(c) => assert_eq!(cfg["circuit_params"], c, "{preset}"),
            None => assert!(cfg.get("circuit_params").is_none(), "{preset}"),
        }
        let want = if baseline == 0 { "mean" } else { "value" };
        assert_eq!(cfg["train"]["baseline"], want, "{preset}");
        assert_eq!(
            preset.ends_with("+critic"),
            baseline > 0,
            "{preset}: the name says it"
        );
    }
}
