//! Bring-your-own policies as ONNX files: the fixtures in tests/fixtures/onnx
//! (made by PyTorch with make_fixtures.py) act through the library, `act`,
//! `eval`, `rollout` and a matrix, and bad files are refused by name.

mod common;

use std::path::{Path, PathBuf};

use common::{cpsbench, manifest, stderr, stdout, tmpdir};
use cpsbench::policy::onnx::{OnnxPolicy, OutputMode};
use cpsbench::policy::{Inference, probabilities};

fn fixture(name: &str) -> PathBuf {
    manifest(&format!("tests/fixtures/onnx/{name}"))
}

fn expected() -> serde_json::Value {
    let text = std::fs::read_to_string(fixture("expected.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn rows(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(common::floats).collect()
}

fn load(name: &str) -> anyhow::Result<OnnxPolicy> {
    OnnxPolicy::load(&fixture(name), "cartpole", 4, 2)
}

fn assert_close(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() <= 1e-6, "{what}: {got:?} vs {want:?}");
    }
}

fn fails_naming(o: &std::process::Output, needles: &[&str]) {
    assert!(!o.status.success(), "should fail: {}", stdout(o));
    let e = stderr(o);
    for n in needles {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn library_probabilities_equal_pytorch_to_1e_6() {
    let exp = expected();
    let mut p = load("cartpole_mlp.onnx").unwrap();
    assert_eq!(p.kind(), "onnx");
    assert_eq!(p.output_mode(), OutputMode::Logits);
    assert_eq!(p.num_weights(), 4 * 32 + 32 + 32 * 2 + 2);
    let mut probs_model = load("cartpole_probs.onnx").unwrap();
    assert_eq!(probs_model.output_mode(), OutputMode::Probs);
    let obs = rows(&exp["obs"]);
    assert_eq!(obs.len(), 20);
    for (o, (want, logits)) in obs
        .iter()
        .zip(rows(&exp["probs"]).iter().zip(rows(&exp["logits"])))
    {
        assert_close(&probabilities(&mut p, o, None), want, "logits model");
        let mut l = vec![0.0; 2];
        p.logits(o, None, &mut l);
        assert_close(&l, &logits, "raw logits");
        // The same network ending in a softmax, read as probabilities by its output's name.
        assert_close(
            &probabilities(&mut probs_model, o, None),
            want,
            "probs model",
        );
    }
}

#[test]
fn act_prints_the_frameworks_probabilities() {
    let exp = expected();
    let model = fixture("cartpole_mlp.onnx");
    for (o, want) in rows(&exp["obs"]).iter().zip(rows(&exp["probs"])).take(5) {
        let obs: Vec<String> = o.iter().map(|x| format!("{x:?}")).collect();
        let out = cpsbench(&[
            "act",
            "--policy",
            model.to_str().unwrap(),
            "--plant",
            "cartpole",
            "--obs",
            &obs.join(","),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
        assert_eq!(v["kind"], "onnx");
        assert_close(&common::floats(&v["probs"]), &want, "act");
    }
}

#[test]
fn eval_and_rollout_run_an_onnx_policy() {
    let dir = tmpdir();
    let model = fixture("cartpole_mlp.onnx");
    let rec = dir.path().join("rec");
    let out = cpsbench(&[
        "eval",
        "--policy",
        model.to_str().unwrap(),
        "--plant",
        "cartpole",
        "--episodes",
        "5",
        "--noise",
        "0,0.1",
        "--seeds",
        "0,1",
        "--json",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 4);
    for r in rows {
        assert_eq!(r["episodes"], 5);
        assert_eq!(r["greedy"], false);
        assert!(r["mean_return"].as_f64().unwrap() >= 1.0);
    }
    for f in [
        "eval_seed0_sigma0.rrd",
        "eval_seed1_sigma0.1.rrd",
        "eval_seed0_sigma0.1.rrd",
    ] {
        assert!(rec.join(f).metadata().unwrap().len() > 1000, "{f}");
    }
    // Greedy and deterministic: the same command twice gives the same numbers.
    let greedy = |seed: &str| {
        let o = cpsbench(&[
            "eval",
            "--policy",
            model.to_str().unwrap(),
            "--plant",
            "cartpole",
            "--episodes",
            "3",
            "--greedy",
            "--seeds",
            seed,
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        stdout(&o)
    };
    assert_eq!(greedy("3"), greedy("3"));
    assert!(greedy("3").contains("\"greedy\": true"));

    let out = cpsbench(&[
        "rollout",
        "--policy",
        model.to_str().unwrap(),
        "--plant",
        "cartpole",
        "--episodes",
        "2",
        "--record",
        dir.path().join("r.rrd").to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).contains("2 episode(s)"), "{}", stdout(&out));
    assert!(dir.path().join("r.rrd").exists());
}

#[test]
fn bad_models_are_refused_naming_the_file() {
    let dir = tmpdir();
    let eval = |model: &Path, plant: Option<&str>| {
        let mut args = vec![
            "eval",
            "--policy",
            model.to_str().unwrap(),
            "--episodes",
            "1",
        ];
        if let Some(p) = plant {
            args.extend(["--plant", p]);
        }
        cpsbench(&args)
    };
    // Three actions for a two-action plant: both shapes in the message.
    let three = fixture("cartpole_3actions.onnx");
    fails_naming(
        &eval(&three, Some("cartpole")),
        &[
            "cartpole_3actions.onnx",
            "[batch, 3]",
            "[batch, 2]",
            "`cartpole`",
        ],
    );
    let e = format!("{:#}", load("cartpole_3actions.onnx").unwrap_err());
    assert!(e.contains("[batch, 3]") && e.contains("[batch, 2]"), "{e}");
    // Four observations for a plant with six (acrobot): the input is named.
    fails_naming(
        &eval(&fixture("cartpole_mlp.onnx"), Some("acrobot")),
        &["cartpole_mlp.onnx", "[batch, 4]", "float32 [batch, 6]"],
    );
    // An ONNX file does not name its plant.
    fails_naming(
        &eval(&fixture("cartpole_mlp.onnx"), None),
        &["cartpole_mlp.onnx", "--plant"],
    );
    let missing = dir.path().join("missing.onnx");
    fails_naming(&eval(&missing, Some("cartpole")), &["missing.onnx"]);
    let bytes = std::fs::read(fixture("cartpole_mlp.onnx")).unwrap();
    let truncated = dir.path().join("truncated.onnx");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    fails_naming(
        &eval(&truncated, Some("cartpole")),
        &["truncated.onnx", "not an ONNX model"],
    );
    let text = dir.path().join("notes.onnx");
    std::fs::write(&text, "this is not a model\n").unwrap();
    fails_naming(
        &eval(&text, Some("cartpole")),
        &["notes.onnx", "not an ONNX model"],
    );
    let act = cpsbench(&[
        "act",
        "--policy",
        truncated.to_str().unwrap(),
        "--plant",
        "cartpole",
        "--obs",
        "0,0,0,0",
    ]);
    fails_naming(&act, &["truncated.onnx"]);
    let roll = cpsbench(&["rollout", "--policy", three.to_str().unwrap()]);
    fails_naming(&roll, &["cartpole_3actions.onnx", "[batch, 3]"]);
}

#[test]
fn a_matrix_evaluates_an_onnx_agent_beside_a_trained_one() {
    let dir = tmpdir();
    let model = fixture("cartpole_mlp.onnx");
    std::fs::copy(&model, dir.path().join("my.onnx")).unwrap();
    let file = dir.path().join("m.toml");
    std::fs::write(
        &file,
        r#"[matrix]
name = "byo"
seed = 3
plants = ["cartpole"]
seeds = [0, 1]
train_noise = [0.0, 0.1]
eval_noise = [0.0, 0.05]
eval_episodes = 3
record = "best-worst"

[[agents]]
name = "mlp-64"
preset = "mlp-64"
episodes = 5

[[agents]]
name = "my-ppo"
onnx = "my.onnx"
"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = cpsbench(&[
        "matrix",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}\n{}", stdout(&o), stderr(&o));
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    // mlp-64: 2 seeds × 2 training σ × 2 eval σ; my-ppo: 2 seeds × 1 × 2 (no training noise).
    assert_eq!(summary.lines().count(), 1 + 8 + 4, "{summary}");
    assert_eq!(summary.matches("__my-ppo__").count(), 4, "{summary}");
    let cell = out.join("cells/cartpole__my-ppo__s0__n0");
    for f in [
        "config.json",
        "reward_log.csv",
        "eval.csv",
        "eval_episodes.csv",
        "policy_onnx.onnx",
        "eval_sigma0.rrd",
        "done.json",
    ] {
        assert!(cell.join(f).exists(), "{f}");
    }
    let md = std::fs::read_to_string(out.join("report/summary.md")).unwrap();
    assert!(md.contains("`my-ppo` (ONNX my.onnx)"), "{md}");
    assert!(md.contains("`mlp-64` (MLP 2×64)"), "{md}");
    // A resumed run keeps every cell; a rerun elsewhere gives the same bytes.
    let again = cpsbench(&[
        "matrix",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--resume",
        "--no-report",
    ]);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(
        !stderr(&again).contains("computed again"),
        "{}",
        stderr(&again)
    );
    let out2 = dir.path().join("out2");
    let o2 = common::matrix_cmd(&file, &out2, &["--jobs", "1"]);
    assert!(o2.status.success(), "{}", stderr(&o2));
    assert_eq!(
        std::fs::read(out.join("summary.csv")).unwrap(),
        std::fs::read(out2.join("summary.csv")).unwrap()
    );
}

#[test]
fn a_matrix_refuses_an_onnx_agent_that_does_not_fit() {
    let dir = tmpdir();
    std::fs::copy(
        fixture("cartpole_3actions.onnx"),
        dir.path().join("three.onnx"),
    )
    .unwrap();
    let write = |agent: &str| {
        let file = dir.path().join("m.toml");
        std::fs::write(
            &file,
            format!(
                "[matrix]\nname = \"x\"\nplants = [\"cartpole\"]\nseeds = [0]\neval_noise = [0.0]\neval_episodes = 2\n\n[[agents]]\n{agent}\n"
            ),
        )
        .unwrap();
        common::matrix_cmd(&file, &dir.path().join("out"), &[])
    };
    fails_naming(
        &write("name = \"p\"\nonnx = \"three.onnx\""),
        &["m.toml", "agent `p`", "three.onnx", "[batch, 3]"],
    );
    fails_naming(
        &write("name = \"p\"\nonnx = \"nowhere.onnx\""),
        &["m.toml", "agent `p`", "nowhere.onnx"],
    );
    fails_naming(
        &write("name = \"p\"\nonnx = \"three.onnx\"\nlr = 0.1"),
        &["m.toml", "agent `p`", "`lr` does not apply"],
    );
}
