//! `cpsbench score DIR`: outside ONNX models laid out by plant, agent and
//! seed, scored by the protocol without a matrix file.

mod common;
use common::*;

#[test]
fn score_dir_scores_every_model_against_the_references() {
    let d = tmpdir();
    let dir = d.path().join("models");
    let mlp = std::fs::read(manifest("tests/fixtures/onnx/cartpole_mlp.onnx")).unwrap();
    let pend = std::fs::read(manifest("tests/fixtures/onnx/pendulum_continuous.onnx")).unwrap();
    std::fs::create_dir_all(dir.join("cartpole")).unwrap();
    std::fs::create_dir_all(dir.join("pendulum-continuous")).unwrap();
    std::fs::write(dir.join("cartpole/mlp_s0.onnx"), &mlp).unwrap();
    std::fs::write(dir.join("cartpole/mlp_s1.onnx"), &mlp).unwrap();
    std::fs::write(dir.join("pendulum-continuous/mlp_s0.onnx"), &pend).unwrap();
    std::fs::write(dir.join("cartpole/notes.txt"), "ignored").unwrap();
    let csv = d.path().join("scores.csv");
    let o = cpsbench(&[
        "score",
        dir.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("protocol v1") && out.contains("deterministic"),
        "{out}"
    );
    let row = out
        .lines()
        .find(|l| l.starts_with("| mlp |"))
        .expect("a row for the agent");
    assert!(row.contains("2 seeds") && row.contains("1 seeds"), "{row}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 4, "{text}");
    // The same model twice is the same evaluation: both seeds score alike.
    let scores: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("cartpole,"))
        .map(|l| l.rsplit(',').next().unwrap())
        .collect();
    assert_eq!(scores[0], scores[1]);
    // Sampled actions and a level are separate evaluations.
    let o = cpsbench(&[
        "score",
        dir.to_str().unwrap(),
        "--sampled",
        "--level",
        "hard",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("level hard, sampled actions"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn bad_layouts_are_named() {
    let d = tmpdir();
    let o = cpsbench(&["score", d.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("holds no models"), "{}", stderr(&o));
    let mlp = std::fs::read(manifest("tests/fixtures/onnx/cartpole_mlp.onnx")).unwrap();
    std::fs::create_dir_all(d.path().join("cartpole")).unwrap();
    std::fs::write(d.path().join("cartpole/model.onnx"), &mlp).unwrap();
    let o = cpsbench(&["score", d.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("AGENT_sSEED.onnx"), "{}", stderr(&o));
    std::fs::remove_file(d.path().join("cartpole/model.onnx")).unwrap();
    std::fs::create_dir_all(d.path().join("no-such-plant")).unwrap();
    std::fs::write(d.path().join("no-such-plant/a_s0.onnx"), &mlp).unwrap();
    let o = cpsbench(&["score", d.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no-such-plant"), "{}", stderr(&o));
}
