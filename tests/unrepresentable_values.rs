//! Values a plant cannot represent are refused at load (issue 26): beyond
//! rapier's f32, arrays of the wrong length, unknown tables and keys; and
//! non-finite results are never printed as results (`act`, `eval`).

mod common;
use common::*;

/// Values the physics cannot represent, wrong-length arrays, and unknown
/// tables are refused at load, naming the field and the limit.
#[test]
fn unrepresentable_values_and_unknown_tables_are_refused() {
    let t = tmpdir();
    let rollout = |extra: &[&str]| {
        let mut a = vec!["rollout", "--plant", "cartpole", "--episodes", "1"];
        a.extend_from_slice(extra);
        run_in(t.path(), &a, 60)
    };
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["--perturb", r#"{param = "bodies.pole.mass", value = 1e39}"#],
            vec![
                "bodies.pole.mass",
                "outside what the physics engine's f32 can hold",
            ],
        ),
        (
            vec![
                "--perturb",
                r#"{param = "bodies.pole.mass", scale = 1e300}"#,
            ],
            vec!["bodies.pole.mass", "f32"],
        ),
        (
            vec![
                "--perturb",
                r#"{param = "bodies.pole.mass", value = 1e-300}"#,
            ],
            vec!["bodies.pole.mass", "f32"],
        ),
        (
            vec![
                "--perturb",
                r#"{param = "bodies.pole.mass", dist = "uniform", low = 0.1, high = 1e39}"#,
            ],
            vec!["`high`", "f32"],
        ),
        (
            vec![
                "--disturb",
                r#"{kind = "impulse", body = "pole", impulse = [1e300, 0]}"#,
            ],
            vec!["disturbance 1", "f32 range"],
        ),
        (
            vec![
                "--disturb",
                r#"{kind = "impulse", body = "pole", impulse = [1, 0, 0]}"#,
            ],
            vec!["--disturb", "invalid length 3"],
        ),
        (
            vec![
                "--disturb",
                r#"{kind = "step", body = "pole", force = [1, 0], point = [0, 0, 0]}"#,
            ],
            vec!["--disturb", "invalid length 3"],
        ),
        (
            vec!["--process-noise", "0,1e300,0,0"],
            vec!["--process-noise", "f32"],
        ),
        (vec!["--noise", "1e300"], vec!["f32"]),
        (
            vec![
                "--fault",
                r#"{kind = "sensor-gain", obs = "theta", value = 1e300}"#,
            ],
            vec!["`value`", "f32 range"],
        ),
    ];
    for (extra, want) in &cases {
        let o = rollout(extra);
        refused(&o, &format!("{extra:?}"), want);
    }
    let o = run_in(
        t.path(),
        &[
            "eval",
            "--policy",
            "lqr",
            "--plant",
            "cartpole",
            "--episodes",
            "1",
            "--process-noise",
            "0,1e300,0,0",
        ],
        60,
    );
    refused(&o, "eval --process-noise 1e300", &["f32"]);

    // Plant files: a longer fixed-length array, an unknown [defaults.X] or [control.X].
    let cartpole = std::fs::read_to_string(manifest("envs/cartpole.toml")).unwrap();
    let p = t.path().join("p.toml");
    let plant_cases = [
        (
            "gravity = [",
            "gravity = [0.0, ",
            "field `plant.gravity` takes 2 value(s), got 3",
        ),
        (
            "[plant]",
            "[defaults.trian]\nepisodes = 3\n\n[plant]",
            "unknown field `trian`",
        ),
        (
            "[plant]",
            "[control.lqrr]\nq = [1, 1, 1, 1]\n\n[plant]",
            "`[control.lqrr]` is not a controller's table",
        ),
        (
            "[control.lqr]",
            "[control.lqr]\nwieghts = 1",
            "`control.lqr`: unknown field `wieghts`",
        ),
    ];
    for (from, to, want) in plant_cases {
        assert!(cartpole.contains(from), "{from}");
        std::fs::write(&p, cartpole.replacen(from, to, 1)).unwrap();
        let o = run_in(t.path(), &["plants", p.to_str().unwrap()], 30);
        refused(&o, want, &["p.toml:", want]);
    }
}

/// Every built-in plant's fixed-length arrays are checked (the check works
/// by serialising the parsed file back, which must succeed for every plant).
#[test]
fn every_builtin_plant_refuses_a_longer_gravity() {
    let t = tmpdir();
    let p = t.path().join("p.toml");
    for e in std::fs::read_dir(manifest("envs")).unwrap().flatten() {
        let text = std::fs::read_to_string(e.path()).unwrap();
        assert!(text.contains("gravity = ["), "{}", e.path().display());
        std::fs::write(&p, text.replacen("gravity = [", "gravity = [1.0, ", 1)).unwrap();
        let o = run_in(t.path(), &["plants", p.to_str().unwrap()], 30);
        refused(
            &o,
            &e.path().display().to_string(),
            &["`plant.gravity` takes 2 value(s), got 3"],
        );
    }
}

/// `act` never prints a non-finite output as `null`, and `eval` says when
/// episodes diverged.
#[test]
fn non_finite_outputs_and_divergence_are_loud() {
    let t = tmpdir();
    let out = t.path().to_str().unwrap();
    let o = run_in(
        t.path(),
        &[
            "train",
            "--out",
            out,
            "--exp",
            "p",
            "--episodes",
            "2",
            "--hidden",
            "8",
            "--quiet",
        ],
        120,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let policy = t.path().join("p/policy_classical.safetensors");
    assert!(policy.is_file(), "{}", policy.display());
    // Finite but huge first-layer weights of both signs: with a large
    // observation each row sums +inf and -inf, NaN, inside the network.
    let huge = t.path().join("huge.safetensors");
    std::fs::write(
        &huge,
        with_huge_first_layer(&std::fs::read(&policy).unwrap()),
    )
    .unwrap();
    let o = run_in(
        t.path(),
        &[
            "act",
            "--policy",
            huge.to_str().unwrap(),
            "--obs",
            "1e10,1e10,1e10,1e10",
        ],
        30,
    );
    refused(
        &o,
        "act with overflowing weights",
        &["non-finite", "logits"],
    );
    assert!(!stdout(&o).contains("null"), "{}", stdout(&o));
    let o = run_in(
        t.path(),
        &[
            "act",
            "--policy",
            policy.to_str().unwrap(),
            "--obs",
            "1e308,-1e308,1e308,-1e308",
        ],
        30,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // A finite observation still works.
    let o = run_in(
        t.path(),
        &[
            "act",
            "--policy",
            policy.to_str().unwrap(),
            "--obs",
            "0,0,0.01,0",
        ],
        30,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // Process noise as large as f32 allows, on a cart-pole without
    // terminations: its rates random-walk past f32 and the state becomes inf
    // within a few steps. eval says so, as rollout does.
    let cartpole = std::fs::read_to_string(manifest("envs/cartpole.toml")).unwrap();
    let (a, b) = (
        cartpole.find("[[termination]]").unwrap(),
        cartpole.find("[reward]").unwrap(),
    );
    let free = t.path().join("free.toml");
    std::fs::write(&free, format!("{}{}", &cartpole[..a], &cartpole[b..])).unwrap();
    let o = run_in(
        t.path(),
        &[
            "eval",
            "--policy",
            policy.to_str().unwrap(),
            "--plant",
            free.to_str().unwrap(),
            "--episodes",
            "3",
            "--json",
            "--process-noise",
            "0,3e38,0,3e38",
        ],
        60,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["diverged"].as_u64().unwrap() > 0, "{v}");
    assert!(stderr(&o).contains("diverged"), "{}", stderr(&o));
}

/// A policy file whose `0.weight` (F64, [hidden, 4]) is ±1e300 by column.
fn with_huge_first_layer(bytes: &[u8]) -> Vec<u8> {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let w = &header["0.weight"];
    assert_eq!(w["dtype"], "F64");
    let cols = w["shape"][1].as_u64().unwrap() as usize;
    let off = &w["data_offsets"];
    let (a, b) = (
        off[0].as_u64().unwrap() as usize,
        off[1].as_u64().unwrap() as usize,
    );
    let mut out = bytes.to_vec();
    for (k, chunk) in out[8 + n + a..8 + n + b].chunks_mut(8).enumerate() {
        let v = if (k % cols).is_multiple_of(2) {
            1e300
        } else {
            -1e300
        };
        chunk.copy_from_slice(&f64::to_le_bytes(v));
    }
    out
}
