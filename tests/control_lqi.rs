//! LQI through the real binary: under a constant θ sensor bias the LQR holds
//! the cart off centre (≈ −6.2·b) and LQI brings it back; it runs as
//! `--policy lqi`, in `act` and as a matrix agent; bad tables are named.

mod common;
use std::path::Path;

use common::*;

const LQI: &str = "\n[control.lqi]\noutputs = [\"x\"]\nqi = [1.0]\n";
const BIAS: &str = "{kind = \"sensor-bias\", obs = \"theta\", value = 0.05, onset = 0}";

fn plant_with(dir: &Path, base: &str, extra: &str) -> String {
    let text = std::fs::read_to_string(manifest(&format!("envs/{base}.toml"))).unwrap();
    let p = dir.join(format!("{base}-lqi.toml"));
    std::fs::write(&p, format!("{text}{extra}")).unwrap();
    p.to_str().unwrap().to_string()
}

/// Mean true cart position over the last 100 steps of episode 0.
fn final_offset(plant: &str, policy: &str, dir: &Path) -> f64 {
    let dump = dir.join(format!("{policy}.csv"));
    let o = cpsbench(&[
        "rollout",
        "--plant",
        plant,
        "--policy",
        policy,
        "--episodes",
        "1",
        "--fault",
        BIAS,
        "--dump",
        dump.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{policy}: {}", stderr(&o));
    let text = std::fs::read_to_string(dump).unwrap();
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = head.iter().position(|h| *h == "true_x").unwrap();
    let xs: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    assert_eq!(xs.len(), 501, "{policy} fell");
    xs[xs.len() - 100..].iter().sum::<f64>() / 100.0
}

#[test]
fn integral_action_removes_the_sensor_bias_offset() {
    let d = tmpdir();
    for base in ["cartpole-continuous", "cartpole"] {
        let plant = plant_with(d.path(), base, LQI);
        let lqr = final_offset(&plant, "lqr", d.path());
        let lqi = final_offset(&plant, "lqi", d.path());
        assert!(
            (-0.36..-0.27).contains(&lqr),
            "{base}: LQR offset {lqr} (theory ≈ −6.2·0.05)"
        );
        assert!(lqi.abs() < 0.02, "{base}: LQI left an offset of {lqi}");
    }
}

#[test]
fn lqi_acts_and_runs_as_a_matrix_agent() {
    let d = tmpdir();
    let plant = plant_with(d.path(), "cartpole-continuous", LQI);
    let o = cpsbench(&[
        "act",
        "--policy",
        "lqi",
        "--plant",
        &plant,
        "--obs",
        "0.1,0,0.02,0",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("\"kind\": \"lqi\""), "{}", stdout(&o));
    let m = d.path().join("m.toml");
    std::fs::write(
        &m,
        format!(
            "[matrix]\nname = \"lqi\"\nseed = 1\nplants = [{plant:?}, \"cartpole\"]\nagents = [\"lqr\", \"lqi\"]\nseeds = [0]\ntrain_noise = [0.0]\neval_noise = [0.0]\neval_episodes = 3\n"
        ),
    )
    .unwrap();
    let out = d.path().join("out");
    let o = matrix_cmd(&m, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert!(
        summary.contains("cartpole-continuous__lqi__s0"),
        "{summary}"
    );
    // cartpole's file declares no [control.lqi]: the agent has no cell there.
    assert!(!summary.contains("\ncartpole__lqi__"), "{summary}");
}

#[test]
fn bad_lqi_tables_are_named() {
    let d = tmpdir();
    for (extra, want) in [
        (
            "\n[control.lqi]\noutputs = [\"z\"]\n",
            "names `z`, which the plant does not observe",
        ),
        (
            "\n[control.lqi]\noutputs = [\"x\"]\nqi = [1.0, 2.0]\n",
            "`control.lqi.qi` needs 1 finite values",
        ),
        ("\n[control.lqi]\noutputs = []\n", "names no output"),
        (
            "\n[control.lqi]\noutputs = [\"x\"]\nlimit = -1.0\n",
            "`control.lqi.limit` must be a positive number",
        ),
    ] {
        let plant = plant_with(d.path(), "cartpole", extra);
        refused(
            &cpsbench(&[
                "act", "--policy", "lqi", "--plant", &plant, "--obs", "0,0,0,0",
            ]),
            extra,
            &[want],
        );
    }
    let plant = plant_with(d.path(), "cartpole", "\n[control.lqi]\nouts = [\"x\"]\n");
    refused(
        &cpsbench(&["plants", &plant]),
        "misspelt key",
        &["control.lqi", "outs"],
    );
    refused(
        &cpsbench(&[
            "act", "--policy", "lqi", "--plant", "cartpole", "--obs", "0,0,0,0",
        ]),
        "no table",
        &["no `[control.lqi]` table"],
    );
}
