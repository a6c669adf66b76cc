//! `--fault`, `--disturb`, `--perturb` and `--level` through the real binary:
//! rollout (with its CSV dump as the witness of the exact effect), train (the
//! settings land in config.json) and eval (`--json` carries the challenge and
//! the constraint-violation counts); bad tables are clear errors with exit 1.

mod common;
use common::{cpsbench, stderr, stdout, tmpdir};

fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn rollout_fault_shows_its_exact_effect_in_the_dump() {
    let d = tmpdir();
    let dump = d.path().join("steps.csv");
    let o = cpsbench(&[
        "rollout",
        "--plant",
        "cartpole",
        "--backend",
        "reference",
        "--episodes",
        "1",
        "--seed",
        "2",
        "--fault",
        r#"{kind = "sensor-bias", obs = "theta", value = 0.02, onset = 5}"#,
        "--dump",
        dump.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(&dump).unwrap();
    let (truth, seen) = (column(&csv, "true_theta"), column(&csv, "obs_theta"));
    let steps = column(&csv, "step");
    assert!(truth.len() > 5);
    for ((t, x), y) in steps.iter().zip(&truth).zip(&seen) {
        let want = if *t >= 5.0 { x + 0.02 } else { *x };
        assert_eq!(*y, want, "step {t}");
    }
    assert_eq!(column(&csv, "obs_x"), column(&csv, "true_x"));
}

#[test]
fn rollout_takes_disturbances_perturbations_and_levels() {
    for args in [
        vec![
            "--disturb",
            r#"{kind = "impulse", body = "pole", at = 3, impulse = [0.5, 0.0]}"#,
        ],
        vec![
            "--perturb",
            r#"{param = "bodies.pole.mass", dist = "uniform", low = 0.05, high = 0.3}"#,
        ],
        vec!["--level", "hard"],
        vec![
            "--level",
            "easy",
            "--fault",
            r#"{kind = "packet-loss", probability = 0.2}"#,
        ],
    ] {
        let mut a = vec!["rollout", "--plant", "cartpole", "--episodes", "3"];
        a.extend(args.iter().copied());
        let o = cpsbench(&a);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        assert!(
            stdout(&o).contains("safety constraints: "),
            "{args:?}: {}",
            stdout(&o)
        );
    }
    // A strong kick ends the balancing episode sooner than none.
    let len = |extra: &[&str]| {
        let mut a = vec![
            "rollout",
            "--plant",
            "cartpole",
            "--backend",
            "rapier",
            "--policy",
            "zero",
            "--init",
            "0,0,0,0",
        ];
        a.extend_from_slice(extra);
        let d = tmpdir();
        let p = d.path().join("s.csv");
        a.extend_from_slice(&["--dump", p.to_str().unwrap()]);
        let o = cpsbench(&a);
        assert!(o.status.success(), "{}", stderr(&o));
        column(&std::fs::read_to_string(&p).unwrap(), "step").len()
    };
    let calm = len(&[]);
    let kicked = len(&[
        "--disturb",
        r#"{kind = "impulse", body = "pole", at = 2, impulse = [0.3, 0.0]}"#,
    ]);
    assert!(kicked < calm, "kicked {kicked} vs calm {calm}");
}

#[test]
fn bad_challenge_tables_are_clear_errors() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["--fault", r#"{kind = "sensor-bais", value = 1.0}"#],
            "--fault `{kind = \"sensor-bais\"",
        ),
        (
            &[
                "--fault",
                r#"{kind = "sensor-bias", obs = "angle", value = 1.0}"#,
            ],
            "unknown observation `angle` (valid: x, x_dot, theta, theta_dot)",
        ),
        (
            &[
                "--fault",
                r#"{kind = "sensor-delay", steps = 2, probability = 1.5}"#,
            ],
            "`probability` must be in [0, 1]",
        ),
        (
            &[
                "--fault",
                r#"{kind = "sensor-bias", value = 1.0, onset = 900}"#,
            ],
            "past the plant's horizon of 500",
        ),
        (&["--fault", "kind = 1"], "expected a TOML inline table"),
        (
            &[
                "--disturb",
                r#"{kind = "impulse", body = "wheel", impulse = [1.0, 0.0]}"#,
            ],
            "unknown body `wheel` (valid: rail, cart, pole)",
        ),
        (
            &[
                "--disturb",
                r#"{kind = "step", body = "cart", force = [1.0, 0.0]}"#,
                "--backend",
                "reference",
            ],
            "reference backend",
        ),
        (
            &[
                "--perturb",
                r#"{param = "bodies.pole.length", value = 1.0}"#,
            ],
            "valid for plant `cartpole`",
        ),
        (
            &["--perturb", r#"{param = "bodies.pole.mass", value = -0.1}"#],
            "must be > 0",
        ),
        (
            &["--level", "brutal"],
            "--level: unknown level `brutal` for plant `cartpole` (valid: none, easy, medium, hard)",
        ),
        (
            &["--fault", r#"{kind = "sensor-delay", steps = 501}"#],
            "longer than the plant's horizon of 500",
        ),
        // A fault can overflow a reading to inf: a policy refuses to act on it, and says why.
        (
            &[
                "--policy",
                "lqr",
                "--fault",
                r#"{kind = "sensor-gain", value = 1e308}"#,
            ],
            "`value` = 1e308 is outside the f32 range",
        ),
    ];
    for (args, want) in cases {
        let mut a = vec!["rollout", "--plant", "cartpole"];
        a.extend_from_slice(args);
        let o = cpsbench(&a);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let e = stderr(&o);
        assert!(e.contains(want), "{args:?}: wanted `{want}` in:\n{e}");
    }
}

#[test]
fn train_records_the_challenge_and_eval_reports_violations() {
    let d = tmpdir();
    let out = d.path().to_str().unwrap();
    let o = cpsbench(&[
        "train",
        "--out",
        out,
        "--exp",
        "c",
        "--episodes",
        "3",
        "--quiet",
        "--level",
        "easy",
        "--fault",
        r#"{kind = "sensor-stuck", obs = "x", onset = 10}"#,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let run = d.path().join("c");
    let cfg = std::fs::read_to_string(run.join("config.json")).unwrap();
    assert!(
        cfg.contains("\"level\": \"easy\"") && cfg.contains("sensor-stuck"),
        "{cfg}"
    );
    let policy = std::fs::read_dir(&run)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "safetensors"))
        .unwrap();
    let o = cpsbench(&[
        "eval",
        "--policy",
        policy.to_str().unwrap(),
        "--episodes",
        "20",
        "--json",
        "--level",
        "hard",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["challenge"], "hard");
    let rate = v["violation_rate"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&rate), "{v}");
    assert!(v["episodes_with_violation"].as_u64().unwrap() <= 20);
    // Violations are counted, never a termination: a random policy drifts the
    // cart past ±2 m only sometimes, but the count is consistent with the rate.
    if rate == 0.0 {
        assert_eq!(v["episodes_with_violation"], 0);
    }
}

#[test]
fn plants_card_lists_levels_constraints_and_bodies() {
    let o = cpsbench(&["plants", "cartpole"]);
    assert!(o.status.success());
    let s = stdout(&o);
    for want in [
        "Difficulty levels (--level):",
        "  easy",
        "  hard",
        "Safety constraints",
        "cart within ±2 m",
        "Bodies (--disturb, --perturb): rail, cart, pole",
    ] {
        assert!(s.contains(want), "missing `{want}` in:\n{s}");
    }
}
