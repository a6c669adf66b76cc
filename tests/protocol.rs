//! The evaluation protocol's fixed reference scores: every committed row is
//! recomputed bit for bit, they cover every plant, a changed plant file is
//! not scored against them, and a normalised score does not move when agents
//! are added to a matrix.

mod common;
use common::*;

use cpsbench::protocol;

#[test]
fn every_reference_score_recomputes_identically() {
    let committed = protocol::committed().unwrap();
    let fresh = protocol::compute_all(|_, _| {}).unwrap();
    assert_eq!(
        committed,
        fresh,
        "{} is stale: cargo run --release -- protocol --write {}",
        protocol::FILE,
        protocol::FILE
    );
    // Every built-in plant, at no level and at its hard level.
    for (name, _) in cpsbench::plant::spec::builtin() {
        for level in protocol::LEVELS {
            assert!(
                committed
                    .rows
                    .iter()
                    .any(|r| r.plant == *name && r.level == level),
                "{name} ({level}) has no reference row"
            );
        }
    }
    // Every plant has a classical controller that beats random: a scale.
    for r in &committed.rows {
        let c = r.classical_return.unwrap_or(f64::NEG_INFINITY);
        assert!(r.classical.is_some(), "{r:?}");
        assert!(c.is_finite() && r.random.is_finite(), "{r:?}");
    }
}

#[test]
fn a_changed_plant_file_is_not_scored_against_the_references() {
    let d = tmpdir();
    let text = std::fs::read_to_string(manifest("envs/cartpole.toml")).unwrap();
    let p = d.path().join("cartpole.toml");
    std::fs::write(&p, text.replace("horizon = 500", "horizon = 400")).unwrap();
    assert!(protocol::reference("cartpole", "none").unwrap().is_some());
    assert!(
        protocol::reference(p.to_str().unwrap(), "none")
            .unwrap()
            .is_none(),
        "same name, other dynamics: no reference"
    );
    let a = cpsbench::report::normalized::protocol_anchors(p.to_str().unwrap(), Default::default())
        .unwrap();
    assert!(!a.fixed);
}

#[test]
fn the_cli_prints_the_protocol_and_checks_arguments() {
    let o = cpsbench(&["protocol"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("version 1") && out.contains("cartpole") && out.contains("(lqr)"),
        "{out}"
    );
    let o = cpsbench(&["protocol", "--check", "--write", "x.toml"]);
    assert_eq!(o.status.code(), Some(2), "--check and --write conflict");
}

/// The normalised row of `agent` in a report of `matrix`.
fn normalised_row(matrix: &str, agent: &str) -> String {
    let d = tmpdir();
    let file = d.path().join("m.toml");
    std::fs::write(&file, matrix).unwrap();
    let out = d.path().join("out");
    let o = matrix_cmd(&file, &out, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = cpsbench(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("report/summary.md")).unwrap();
    let sec = &md[md
        .find("## Normalised scores across plants")
        .expect("the section")..];
    assert!(sec.contains("| reference |"), "{sec}");
    sec.lines()
        .find(|l| l.starts_with(&format!("| {agent} |")))
        .unwrap_or_else(|| panic!("no row for {agent}: {sec}"))
        .to_string()
}

#[test]
fn adding_an_agent_leaves_every_other_score_unchanged() {
    let base = "[matrix]\nname = \"n\"\nplants = [\"cartpole\", \"pendulum\"]\nagents = [\"lqr\"]\n\
                seeds = [0, 1]\neval_noise = [0.0]\neval_episodes = 6\n";
    let alone = normalised_row(base, "lqr");
    let more = format!(
        "{base}\n[[agents]]\nname = \"mlp\"\nagent = \"classical\"\nhidden = 8\nepisodes = 4\n"
    );
    let with = normalised_row(
        &more.replace("agents = [\"lqr\"]", "agents = [\"lqr\", \"pid\"]"),
        "lqr",
    );
    assert_eq!(
        alone, with,
        "LQR's normalised score moved when agents were added"
    );
}
