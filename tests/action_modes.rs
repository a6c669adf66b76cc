//! Per-agent action modes (`actions = "sampled" | "deterministic"` in an
//! `[[agents]]` table) through the real binary: the declared agent is
//! evaluated in its own mode only, its rows equal those of a matrix that is
//! greedy throughout, every table prints each agent's mode (a controller is
//! deterministic), resume keeps the cells, and bad values are refused by field.

mod common;
use std::path::Path;

use common::*;

const BASE: &str = r#"
[matrix]
name = "modes"
seed = 7
plants = ["cartpole"]
seeds = [0, 1]
train_noise = [0.0]
eval_noise = [0.0, 0.05]
eval_episodes = 4
greedy = false

[[agents]]
name = "mlp-s"
agent = "classical"
hidden = 8
episodes = 10

[[agents]]
name = "mlp-d"
agent = "classical"
hidden = 8
episodes = 10
actions = "deterministic"

[[agents]]
name = "lqr"
controller = "lqr"
"#;

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The `greedy` column of a cell's eval.csv, row by row.
fn modes(out: &Path, cell: &str) -> Vec<String> {
    let eval = std::fs::read_to_string(out.join("cells").join(cell).join("eval.csv")).unwrap();
    let head: Vec<&str> = eval.lines().next().unwrap().split(',').collect();
    let g = head.iter().position(|h| *h == "greedy").unwrap();
    eval.lines()
        .skip(1)
        .map(|l| l.split(',').nth(g).unwrap().to_string())
        .collect()
}

#[test]
fn a_declared_mode_is_evaluated_alone_and_printed_in_every_table() {
    let d = tmpdir();
    let file = write(d.path(), "modes.toml", BASE);
    let out = d.path().join("out");
    let o = matrix_cmd(&file, &out, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(modes(&out, "cartpole__mlp-s__s0__n0"), ["false", "false"]);
    assert_eq!(modes(&out, "cartpole__mlp-d__s0__n0"), ["true", "true"]);

    // The declared agent's rows are those of the same agent in a greedy matrix.
    let greedy = write(
        d.path(),
        "greedy.toml",
        &BASE
            .replace("greedy = false", "greedy = true")
            .replace("actions = \"deterministic\"\n", ""),
    );
    let gout = d.path().join("greedy");
    let o = matrix_cmd(&greedy, &gout, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["eval.csv", "eval_episodes.csv"] {
        let a = std::fs::read(out.join("cells/cartpole__mlp-d__s1__n0").join(f)).unwrap();
        let b = std::fs::read(gout.join("cells/cartpole__mlp-d__s1__n0").join(f)).unwrap();
        assert!(a == b, "{f} differs from the greedy matrix's");
    }

    // The terminal summary and every table of the report name each agent's mode.
    let text = stdout(&o);
    assert!(text.contains("actions"), "{text}");
    let o = cpsbench(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("report/summary.md")).unwrap();
    assert!(md.contains("actions per agent"), "{md}");
    let row = |agent: &str| -> String {
        md.lines()
            .find(|l| l.starts_with(&format!("| `{agent}` |")))
            .unwrap_or_else(|| panic!("no Table I row for {agent}:\n{md}"))
            .to_string()
    };
    assert!(row("mlp-s").contains("| sampled |"), "{}", row("mlp-s"));
    assert!(
        row("mlp-d").contains("| deterministic |"),
        "{}",
        row("mlp-d")
    );
    // A controller in a sampled matrix is still deterministic.
    assert!(row("lqr").contains("| deterministic |"), "{}", row("lqr"));
    assert!(
        md.lines()
            .any(|l| l.starts_with("| mlp-d | deterministic |")),
        "normalised-score table without the mode:\n{md}"
    );

    // A resume verifies the declared agent's rows and keeps every cell.
    let o = matrix_cmd(&file, &out, &["--jobs", "2", "--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("computed again"), "{}", stderr(&o));
    // Changing the declaration is a different matrix: refused, not mixed.
    let flipped = write(
        d.path(),
        "modes.toml",
        &BASE.replace("actions = \"deterministic\"", "actions = \"sampled\""),
    );
    let o = matrix_cmd(&flipped, &out, &["--resume"]);
    assert!(!o.status.success(), "a changed mode resumed over old cells");
}

#[test]
fn bad_action_modes_are_refused_by_agent_and_field() {
    let d = tmpdir();
    for (from, to, want) in [
        (
            "actions = \"deterministic\"",
            "actions = \"greedy\"",
            "agent `mlp-d`: `actions` must be \"sampled\" or \"deterministic\", got \"greedy\"",
        ),
        (
            "actions = \"deterministic\"",
            "actions = true",
            "`actions` must be \"sampled\" or \"deterministic\", got true",
        ),
        (
            "controller = \"lqr\"",
            "controller = \"lqr\"\nactions = \"sampled\"",
            "agent `lqr` is the `lqr` controller, which is deterministic",
        ),
    ] {
        let file = write(d.path(), "bad.toml", &BASE.replace(from, to));
        let out = d.path().join("bad-out");
        let o = matrix_cmd(&file, &out, &[]);
        assert_eq!(o.status.code(), Some(1), "{to}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{to}: {}", stderr(&o));
        assert!(stderr(&o).contains("bad.toml"), "{}", stderr(&o));
        assert!(
            !out.exists(),
            "{to}: a refused matrix wrote {}",
            out.display()
        );
    }
}
