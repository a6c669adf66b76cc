//! ONNX agents at matrix scale: one `onnx` path templated by plant and
//! training seed covers several plants and seeds in one matrix, a missing
//! file is named, and an unknown placeholder is refused.

mod common;
use common::*;

use std::path::Path;

fn write_models(dir: &Path, plants: &[&str], seeds: &[u64]) {
    let model = std::fs::read(manifest("tests/fixtures/onnx/cartpole_mlp.onnx")).unwrap();
    for p in plants {
        std::fs::create_dir_all(dir.join("models").join(p)).unwrap();
        for s in seeds {
            std::fs::write(dir.join(format!("models/{p}/ppo_s{s}.onnx")), &model).unwrap();
        }
    }
}

/// A second plant with CartPole's spaces (the fixture model fits it), by another name.
fn cartpole_twin(dir: &Path) -> String {
    let text = std::fs::read_to_string(manifest("envs/cartpole.toml")).unwrap();
    let p = dir.join("cartpole-long.toml");
    std::fs::write(
        &p,
        text.replace("name = \"cartpole\"", "name = \"cartpole-long\"")
            .replace("id = \"CartPole-v1\"", "id = \"CartPoleLong-v1\"")
            .replace("horizon = 500", "horizon = 600"),
    )
    .unwrap();
    p.to_str().unwrap().to_string()
}

fn matrix(dir: &Path, onnx: &str) -> std::path::PathBuf {
    let twin = cartpole_twin(dir);
    let f = dir.join("m.toml");
    std::fs::write(
        &f,
        format!(
            "[matrix]\nname = \"t\"\nplants = [\"cartpole\", {twin:?}]\nseeds = [0, 1]\n\
             eval_noise = [0.0]\neval_episodes = 3\n\n[[agents]]\nname = \"ppo\"\nonnx = {onnx:?}\n"
        ),
    )
    .unwrap();
    f
}

#[test]
fn a_templated_onnx_agent_covers_plants_and_seeds() {
    let d = tmpdir();
    write_models(d.path(), &["cartpole", "cartpole-long"], &[0, 1]);
    let f = matrix(d.path(), "models/{plant}/ppo_s{seed}.onnx");
    let out = d.path().join("out");
    let o = matrix_cmd(&f, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    for cell in [
        "cartpole__ppo__s0__n0",
        "cartpole__ppo__s1__n0",
        "cartpole-long__ppo__s0__n0",
        "cartpole-long__ppo__s1__n0",
    ] {
        let config =
            std::fs::read_to_string(out.join("cells").join(cell).join("config.json")).unwrap();
        let plant = cell.split("__").next().unwrap();
        let seed = &cell[cell.find("__s").unwrap() + 3..cell.rfind("__n").unwrap()];
        assert!(
            config.contains(&format!("models/{plant}/ppo_s{seed}.onnx")),
            "{cell} evaluated its own model: {config}"
        );
    }
    // Resume keeps every cell, as for any agent.
    let o = matrix_cmd(&f, &out, &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stdout(&o).contains("recomputing"), "{}", stdout(&o));
}

#[test]
fn missing_models_and_unknown_placeholders_are_named() {
    let d = tmpdir();
    write_models(d.path(), &["cartpole"], &[0, 1]);
    write_models(d.path(), &["cartpole-long"], &[0]);
    let f = matrix(d.path(), "models/{plant}/ppo_s{seed}.onnx");
    let o = matrix_cmd(&f, &d.path().join("out"), &[]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("1 of 4 cannot be read") && e.contains("cartpole-long/ppo_s1.onnx"),
        "{e}"
    );
    assert!(!d.path().join("out").exists(), "nothing written");
    let f = matrix(d.path(), "models/{plant}/ppo_{run}.onnx");
    let o = matrix_cmd(&f, &d.path().join("out"), &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("placeholder"), "{}", stderr(&o));
}

#[test]
fn a_continuous_onnx_agent_runs_in_a_matrix_as_eval_runs_it() {
    // Its output is the plant's command (one per actuator), not logits.
    let d = tmpdir();
    let model = manifest("tests/fixtures/onnx/pendulum_continuous.onnx");
    let f = d.path().join("m.toml");
    std::fs::write(
        &f,
        format!(
            "[matrix]\nname = \"c\"\nplants = [\"pendulum-continuous\"]\nseeds = [0]\neval_noise = [0.0]\n\
             eval_episodes = 3\ngreedy = true\n\n[[agents]]\nname = \"torch\"\nonnx = {:?}\n",
            model.to_str().unwrap()
        ),
    )
    .unwrap();
    let out = d.path().join("out");
    let o = matrix_cmd(&f, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = std::fs::read_to_string(
        out.join("cells/pendulum-continuous__torch__s0__n0/eval_episodes.csv"),
    )
    .unwrap();
    assert_eq!(rows.lines().count(), 4, "{rows}");
    // `cpsbench eval` of the same model runs too.
    let o = cpsbench(&[
        "eval",
        "--policy",
        model.to_str().unwrap(),
        "--plant",
        "pendulum-continuous",
        "--episodes",
        "3",
        "--noise",
        "0",
        "--greedy",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}
