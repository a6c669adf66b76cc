//! Quantum hardware noise from the command line and in matrices: `train`,
//! `eval` and `act` take `--gate-noise` / `--device` / `--shots`, a matrix
//! takes `eval_gate_noise`, and bad input names the field and exits 1.

mod common;

use common::{cpsbench, matrix_cmd, stderr, stdout, tmpdir};
use std::path::{Path, PathBuf};

fn train(dir: &Path, exp: &str, args: &[&str]) -> PathBuf {
    let mut a = vec![
        "train",
        "--out",
        dir.to_str().unwrap(),
        "--exp",
        exp,
        "--quiet",
        "--episodes",
        "3",
    ];
    a.extend_from_slice(args);
    let o = cpsbench(&a);
    assert!(o.status.success(), "train {args:?}: {}", stderr(&o));
    dir.join(exp)
}

fn act(policy: &Path, extra: &[&str]) -> std::process::Output {
    let mut a = vec![
        "act",
        "--policy",
        policy.to_str().unwrap(),
        "--obs",
        "0.02,0.3,-0.05,0.4",
    ];
    a.extend_from_slice(extra);
    cpsbench(&a)
}

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    serde_json::from_str(&stdout(o)).unwrap()
}

/// A refused input: exit 1 (our error) or 2 (clap's usage error), every
/// needle in the message, no panic.
fn fails_with(o: &std::process::Output, needles: &[&str]) {
    assert!(
        matches!(o.status.code(), Some(1 | 2)),
        "should fail with 1 or 2: {:?} {}",
        o.status.code(),
        stdout(o)
    );
    let e = stderr(o);
    for n in needles {
        assert!(e.contains(n), "stderr lacks {n:?}: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn act_and_eval_run_the_circuit_under_gate_noise() {
    let d = tmpdir();
    let vqc =
        train(d.path(), "vqc", &["--preset", "vqc-reupload"]).join("policy_quantum.safetensors");
    let mlp =
        train(d.path(), "mlp", &["--agent", "classical"]).join("policy_classical.safetensors");

    let exact = json(&act(&vqc, &[]));
    let noisy = json(&act(
        &vqc,
        &["--gate-noise", "{p1 = 0.01, p2 = 0.05, readout = 0.05}"],
    ));
    let zs = |j: &serde_json::Value| -> Vec<f64> {
        j["readout"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let (ze, zn) = (zs(&exact), zs(&noisy));
    // Depolarizing and readout flips contract every ⟨Z⟩ towards 0.
    for (e, n) in ze.iter().zip(&zn) {
        assert!(n.abs() < e.abs(), "noisy {zn:?} vs exact {ze:?}");
    }
    assert!(noisy["hardware"].as_str().unwrap().contains("p2 = 0.05"));
    assert!(exact.get("hardware").is_none());
    // The noiseless device is the exact simulation.
    let same = json(&act(&vqc, &["--device", "noiseless"]));
    assert_eq!(same["probs"], exact["probs"]);
    // Shots: each readout is a multiple of 2/N, reproducible by seed.
    let shots = json(&act(
        &vqc,
        &[
            "--gate-noise",
            "{p2 = 0.02}",
            "--shots",
            "64",
            "--seed",
            "3",
        ],
    ));
    for z in zs(&shots) {
        let k = (z + 1.0) * 32.0;
        assert!(
            (k - k.round()).abs() < 1e-9,
            "{z} is not a 64-shot estimate"
        );
    }
    let again = json(&act(
        &vqc,
        &[
            "--gate-noise",
            "{p2 = 0.02}",
            "--shots",
            "64",
            "--seed",
            "3",
        ],
    ));
    assert_eq!(shots["readout"], again["readout"]);

    // eval: a header line says which noise ran; the noiseless device changes nothing.
    let eval = |extra: &[&str]| {
        let mut a = vec![
            "eval",
            "--policy",
            vqc.to_str().unwrap(),
            "--episodes",
            "4",
            "--json",
        ];
        a.extend_from_slice(extra);
        json(&cpsbench(&a))
    };
    let plain = eval(&[]);
    let dev = eval(&["--device", "noiseless"]);
    assert_eq!(plain["mean_return"], dev["mean_return"]);
    let hw = eval(&["--gate-noise", "{p2 = 0.3, readout = 0.3}"]);
    assert!(hw["hardware"].as_str().unwrap().contains("readout = 0.3"));
    let o = cpsbench(&[
        "eval",
        "--policy",
        vqc.to_str().unwrap(),
        "--episodes",
        "2",
        "--gate-noise",
        "{p2 = 0.01}",
    ]);
    assert!(
        stdout(&o).contains("VQC circuit: gate noise"),
        "{}",
        stdout(&o)
    );

    // Bad input names the flag and the field.
    fails_with(
        &act(&vqc, &["--gate-noise", "{p2 = 1.5}"]),
        &["--gate-noise", "p2"],
    );
    fails_with(&act(&vqc, &["--gate-noise", "{p2 = nan}"]), &["p2"]);
    fails_with(&act(&vqc, &["--gate-noise", "{p9 = 0.1}"]), &["p9"]);
    fails_with(&act(&vqc, &["--gate-noise", "0.1"]), &["--gate-noise"]);
    fails_with(
        &act(&vqc, &["--device", "no-such-device"]),
        &["--device", "no-such-device"],
    );
    fails_with(&act(&vqc, &["--shots", "0"]), &["--shots"]);
    fails_with(
        &act(&mlp, &["--gate-noise", "{p2 = 0.01}"]),
        &["quantum (VQC) policies only"],
    );
    fails_with(
        &act(&mlp, &["--shots", "10"]),
        &["quantum (VQC) policies only"],
    );
}

#[test]
fn train_under_gate_noise_records_the_model() {
    let d = tmpdir();
    let dir = train(
        d.path(),
        "noisy",
        &[
            "--agent",
            "quantum",
            "--gate-noise",
            "{p1 = 0.002, p2 = 0.02}",
            "--grad",
            "parameter-shift",
        ],
    );
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).unwrap()).unwrap();
    assert_eq!(cfg["train"]["gate_noise"]["p2"], 0.02, "{cfg}");
    assert_eq!(cfg["sources"]["gate_noise"], "command line");
    // The policy file carries the rates, so eval and act run it under them by default.
    let p = dir.join("policy_quantum.safetensors");
    let own = json(&act(&p, &[]));
    let exact = json(&act(&p, &["--gate-noise", "{}"]));
    assert_ne!(own["probs"], exact["probs"]);

    let base = [
        "train",
        "--out",
        d.path().to_str().unwrap(),
        "--quiet",
        "--episodes",
        "2",
    ];
    let with = |extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        cpsbench(&a)
    };
    fails_with(
        &with(&["--agent", "classical", "--gate-noise", "{p2 = 0.01}"]),
        &["--gate-noise", "quantum agents only"],
    );
    fails_with(
        &with(&["--agent", "classical", "--device", "noiseless"]),
        &["--device", "quantum agents only"],
    );
    fails_with(
        &with(&[
            "--agent",
            "quantum",
            "--device",
            "noiseless",
            "--gate-noise",
            "{p2 = 0.01}",
        ]),
        &["give one of them"],
    );
    fails_with(
        &with(&["--agent", "quantum", "--gate-noise", "{gamma = -0.1}"]),
        &["gamma"],
    );
}

#[test]
fn a_matrix_sweeps_hardware_noise_for_vqc_agents_only() {
    let d = tmpdir();
    let file = d.path().join("nisq.toml");
    std::fs::write(
        &file,
        r#"
[matrix]
name = "nisq-test"
plants = ["cartpole"]
seeds = [0]
eval_noise = [0.0, 0.1]
eval_episodes = 3
also_greedy = true
eval_gate_noise = ["noiseless", {p2 = 0.05}, {name = "bad readout", readout = 0.2}]

[[agents]]
name = "mlp"
preset = "mlp-64"
episodes = 2

[[agents]]
name = "vqc"
preset = "vqc-paper"
episodes = 2
"#,
    )
    .unwrap();
    let out = d.path().join("out");
    let o = matrix_cmd(&file, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let header: Vec<&str> = summary.lines().next().unwrap().split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "gate_noise")
        .expect("gate_noise column");
    let rows: Vec<Vec<String>> = summary
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let greedy = header.iter().position(|h| *h == "greedy").unwrap();
    let labels = |agent: &str| -> Vec<String> {
        rows.iter()
            .filter(|r| r[2] == agent)
            .map(|r| format!("{}/{}", r[col], r[greedy]))
            .collect()
    };
    assert_eq!(
        labels("mlp"),
        ["/false", "/false", "/true", "/true"],
        "classical agents: once per σ and action mode"
    );
    assert_eq!(
        labels("vqc"),
        [
            "noiseless/false",
            "noiseless/false",
            "noiseless/true",
            "noiseless/true",
            "p2=0.05/false",
            "bad readout/false"
        ],
        "VQC: every σ in both modes noiseless, then each level at the first σ, sampled"
    );
    let o = cpsbench(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("report/summary.md")).unwrap();
    assert!(md.contains("## Quantum hardware noise"), "{md}");
    assert!(md.contains("| bad readout |"), "{md}");
    assert!(md.contains("- `vqc` seed 0: "), "per-seed thresholds: {md}");
    assert!(out.join("report/hardware_noise.png").exists());

    // Bad levels name the entry and the field.
    for (list, needles) in [
        ("[{p2 = 1.5}]", vec!["eval_gate_noise[0]", "p2"]),
        (
            "[\"noiseless\", 3]",
            vec!["eval_gate_noise[1]", "device name or a table"],
        ),
        (
            "[{p2 = 0.1}, {p2 = 0.1}]",
            vec!["eval_gate_noise", "twice (entries 1 and 2)"],
        ),
        ("[\"nope\"]", vec!["eval_gate_noise[0]", "nope"]),
        ("[{name = 4, p2 = 0.1}]", vec!["eval_gate_noise[0]", "name"]),
    ] {
        let bad = d.path().join("bad.toml");
        std::fs::write(
            &bad,
            format!(
                "[matrix]\nname = \"b\"\nplants = [\"cartpole\"]\nseeds = [0]\neval_noise = [0.0]\n\
                 eval_episodes = 1\nagents = [\"vqc-paper\"]\neval_gate_noise = {list}\n"
            ),
        )
        .unwrap();
        let o = matrix_cmd(&bad, &d.path().join("bad_out"), &[]);
        fails_with(&o, &needles);
    }
}
