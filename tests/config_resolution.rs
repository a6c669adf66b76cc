//! One config resolver: `cpsbench train` and a matrix cell resolve the same
//! options through the same layers (defaults < plant [defaults.train] < preset
//! < matrix agent table < command line), an explicit value beats a default even
//! when it equals it, and config.json says where every value came from.

mod common;
use common::*;

use cpsbench::matrix::Matrix;
use cpsbench::train::resolve::DEFAULT_SOURCE;

fn print_config(args: &[&str]) -> serde_json::Value {
    let mut a = vec!["train", "--print-config"];
    a.extend_from_slice(args);
    let o = cpsbench(&a);
    assert!(o.status.success(), "train {args:?}: {}", stderr(&o));
    serde_json::from_str(&stdout(&o)).expect("--print-config prints JSON")
}

const ACROBOT_MATRIX: &str = r#"
[matrix]
name = "acro"
plants = ["acrobot"]
agents = ["mlp-64"]
seeds = [0]
eval_noise = [0.0]
eval_episodes = 1
"#;

#[test]
fn the_mlp_64_preset_keeps_its_learning_rate_on_acrobot_in_a_matrix_and_in_train() {
    let m = Matrix::parse(ACROBOT_MATRIX, "acro.toml").unwrap();
    let cells = m.cells().unwrap();
    let cell = &cells[0];
    // The preset's lr = 0.005 equals the built-in default, and still beats the plant's 0.01.
    assert_eq!(cell.config.lr, 0.005);
    assert_eq!(cell.sources["lr"], "preset mlp-64");
    // What the preset does not set comes from the plant file.
    assert_eq!(cell.config.episodes, 600);
    assert_eq!(cell.config.batch_episodes, 4);
    assert!(cell.sources["episodes"].starts_with("plant acrobot [defaults.train]"));
    assert_eq!(cell.sources["entropy"], DEFAULT_SOURCE);

    // The same options through `cpsbench train` resolve to the same configuration.
    let seed = cell.config.seed.to_string();
    let j = print_config(&["--plant", "acrobot", "--preset", "mlp-64", "--seed", &seed]);
    let train: cpsbench::train::TrainConfig = serde_json::from_value(j["train"].clone()).unwrap();
    assert_eq!(train, cell.config);
    assert_eq!(j["sources"]["lr"], "preset mlp-64");
    assert_eq!(j["sources"]["seed"], "command line");
    assert!(
        j["sources"]["episodes"]
            .as_str()
            .unwrap()
            .starts_with("plant acrobot [defaults.train]")
    );

    // The paper's classical command as flags: --lr 0.005 is given, so it wins too.
    let j = print_config(&[
        "--plant",
        "acrobot",
        "--agent",
        "classical",
        "--hidden",
        "64",
        "--lr",
        "0.005",
    ]);
    assert_eq!(j["train"]["lr"], 0.005);
    assert_eq!(j["sources"]["lr"], "command line");
    // Without --lr the plant's value applies.
    let j = print_config(&["--plant", "acrobot"]);
    assert_eq!(j["train"]["lr"], 0.01);
}

#[test]
fn a_matrix_agent_table_overrides_its_preset_and_errors_name_the_agent() {
    let text = r#"
[matrix]
name = "t"
plants = ["cartpole"]
seeds = [0]
eval_noise = [0.0]
eval_episodes = 1

[[agents]]
name = "wide"
preset = "mlp-64"
hidden = 128
"#;
    let m = Matrix::parse(text, "t.toml").unwrap();
    let c = &m.cells().unwrap()[0];
    assert_eq!(c.config.hidden, 128);
    assert_eq!(c.config.lr, 0.005);
    assert_eq!(c.sources["lr"], "preset mlp-64");
    assert!(
        c.sources["hidden"].contains("agents.wide"),
        "{:?}",
        c.sources
    );
    assert_eq!(c.sources["plant"], c.sources["seed"]);

    let bad = text.replace("hidden = 128", "hidden = 0");
    let e = format!("{:#}", Matrix::parse(&bad, "t.toml").unwrap_err());
    assert!(e.contains("t.toml"), "{e}");
    assert!(e.contains("agents.wide"), "{e}");
    assert!(e.contains("`hidden` must be at least 1, got 0"), "{e}");
    assert!(!e.contains("--hidden"), "a matrix error names no flag: {e}");
    let bad = text.replace("hidden = 128", "lrr = 1.0");
    let e = format!("{:#}", Matrix::parse(&bad, "t.toml").unwrap_err());
    assert!(
        e.contains("unknown option `lrr`") && e.contains("agents.wide"),
        "{e}"
    );
}

#[test]
fn config_json_records_the_source_of_every_value() {
    let d = tmpdir();
    let out = d.path().to_str().unwrap();
    let o = cpsbench(&[
        "train",
        "--out",
        out,
        "--exp",
        "r",
        "--quiet",
        "--episodes",
        "2",
        "--preset",
        "vqc-paper",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("r/config.json")).unwrap())
            .unwrap();
    let sources = cfg["sources"].as_object().unwrap();
    let fields = cfg["train"].as_object().unwrap();
    let set = |m: &serde_json::Map<String, serde_json::Value>| {
        m.keys().cloned().collect::<std::collections::BTreeSet<_>>()
    };
    assert_eq!(set(sources), set(fields));
    assert_eq!(sources["episodes"], "command line");
    assert_eq!(sources["agent"], "preset vqc-paper");
    assert_eq!(sources["gamma"], DEFAULT_SOURCE);
    // A rerun from the file keeps the recorded sources.
    let o = cpsbench(&[
        "train",
        "--from-config",
        d.path().join("r/config.json").to_str().unwrap(),
        "--print-config",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(j["sources"]["agent"], "preset vqc-paper");
    assert_eq!(j["train"], cfg["train"]);
}

#[test]
fn bad_presets_and_flags_name_what_is_wrong() {
    let o = cpsbench(&["train", "--preset", "nope", "--print-config"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("unknown preset `nope`"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("mlp-64"));
    let o = cpsbench(&["train", "--lr", "inf", "--print-config"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--lr must be a positive finite number, got inf"),
        "{}",
        stderr(&o)
    );
    // Library enums are parsed by their serde names, listed in the error.
    let o = cpsbench(&["train", "--readout", "zz", "--print-config"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("per-action"), "{}", stderr(&o));
    let h = stdout(&cpsbench(&["train", "--help"]));
    assert!(h.contains("[default: 0.005]"), "{h}");
    assert!(h.contains("[default: cartpole]"), "{h}");
}
