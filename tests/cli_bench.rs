//! `cpsbench bench`, driven through the real binary: the JSON figures count
//! real steps, the table marks agents that do not fit a plant, and bad input
//! is refused before anything is measured.

mod common;
use common::*;

#[test]
fn bench_reports_plant_and_training_cost_per_step() {
    let o = cpsbench(&[
        "bench",
        "--plants",
        "cartpole",
        "--agents",
        "mlp-64,vqc-paper",
        "--episodes",
        "2",
        "--steps",
        "200",
        "--repeat",
        "1",
        "--backend",
        "reference",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let row = &v[0];
    assert_eq!(row["plant"], "cartpole");
    assert!(row["plant_step"]["steps"].as_u64().unwrap() >= 200);
    assert!(row["plant_step"]["us_per_step"].as_f64().unwrap() > 0.0);
    let batched = &row["batched_plant_step"];
    assert_eq!(batched["batch"], 16, "{row}");
    assert!(batched["steps"].as_u64().unwrap() >= 200, "{row}");
    assert!(batched["us_per_step"].as_f64().unwrap() > 0.0, "{row}");
    let training = row["training"].as_array().unwrap();
    assert_eq!(training.len(), 2);
    for (t, agent) in training.iter().zip(["mlp-64", "vqc-paper"]) {
        assert_eq!(t["agent"], agent, "{t}");
        assert!(t["env_steps"].as_u64().unwrap() >= 2, "{t}");
        let us = t["us_per_step"].as_f64().unwrap();
        assert!(us > 0.0, "{t}");
        let learner = t["learner_us_per_step"].as_f64().unwrap();
        let plant = row["plant_step"]["us_per_step"].as_f64().unwrap();
        assert!((us - plant - learner).abs() < 1e-9, "{t}");
    }
    // A preset that does not fit the plant is skipped with the reason.
    let o = cpsbench(&[
        "bench",
        "--plants",
        "acrobot",
        "--agents",
        "vqc-paper",
        "--episodes",
        "1",
        "--steps",
        "10",
        "--repeat",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(
        v[0]["training"][0]["skipped"]
            .as_str()
            .unwrap()
            .contains("needs exactly 2 actions"),
        "{v}"
    );
}

#[test]
fn bench_table_marks_agents_that_do_not_fit_a_plant() {
    let o = cpsbench(&[
        "bench",
        "--plants",
        "acrobot",
        "--agents",
        "vqc-paper,mlp-64",
        "--episodes",
        "1",
        "--steps",
        "50",
        "--repeat",
        "1",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("plant step") && s.contains("acrobot"), "{s}");
    assert!(s.contains("batch of 16"), "{s}");
    assert!(s.contains("n/a: vqc-paper on acrobot: readout z0"), "{s}");
}

#[test]
fn bench_refuses_bad_input_before_measuring() {
    for (args, code, want) in [
        (vec!["--plants", "cartpol"], 1, "unknown plant `cartpol`"),
        (vec!["--agents", "mlp-65"], 1, "--agents"),
        (vec!["--episodes", "0"], 2, "--episodes"),
        (vec!["--repeat", "0"], 2, "--repeat"),
        (vec!["--steps", "1e3"], 2, "--steps"),
        (vec!["--backend", "bullet"], 2, "--backend"),
    ] {
        let mut a = vec!["bench", "--quiet"];
        a.extend(&args);
        let o = cpsbench(&a);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{args:?}: {}", stderr(&o));
        assert!(stdout(&o).is_empty(), "{args:?}: nothing measured");
    }
}
