//! `cpsbench leaderboard` through the real binary: the committed leaderboard
//! and the README's block are what `scripts/leaderboard` regenerates from the
//! committed results; adding a source moves no other agent's numbers; bad
//! sources are refused by file, line and field with nothing written.

mod common;
use std::path::Path;
use std::process::Command;

use common::*;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_cpsbench")
}

#[test]
fn the_committed_leaderboard_and_readme_block_regenerate_from_committed_results() {
    let d = tmpdir();
    let o = Command::new(manifest("scripts/leaderboard"))
        .env("CPSBENCH_BIN", bin())
        .env("LEADERBOARD_OUT", d.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for level in ["none", "hard"] {
        for f in ["leaderboard.md", "leaderboard.csv"] {
            let got = std::fs::read_to_string(d.path().join(level).join(f)).unwrap();
            let want =
                std::fs::read_to_string(manifest(&format!("results/leaderboard/{level}/{f}")))
                    .unwrap();
            assert!(
                got == want,
                "results/leaderboard/{level}/{f} is not what scripts/leaderboard writes today: run it"
            );
        }
        assert!(d.path().join(level).join("profile.png").exists());
    }
    let md = std::fs::read_to_string(manifest("results/leaderboard/none/leaderboard.md")).unwrap();
    let table: Vec<&str> = md
        .lines()
        .skip_while(|l| !l.starts_with("| rank "))
        .take_while(|l| !l.is_empty())
        .collect();
    assert!(table.len() > 5, "{md}");
    let readme = std::fs::read_to_string(manifest("README.md")).unwrap();
    let block: Vec<&str> = readme
        .lines()
        .skip_while(|l| !l.contains("<!-- leaderboard:begin -->"))
        .skip(1)
        .take_while(|l| !l.contains("<!-- leaderboard:end -->"))
        .collect();
    assert_eq!(
        block, table,
        "README's leaderboard block is stale: run scripts/leaderboard"
    );
    // Every kind of agent the leaderboard promises is on it.
    for agent in ["random", "lqr", "mlp-64", "vqc-reupload", "ppo"] {
        assert!(
            table.iter().any(|l| l.contains(&format!("| {agent} |"))),
            "{agent} missing:\n{md}"
        );
    }
}

/// The rows of `agent` in a leaderboard: its rank-table row without the rank,
/// and its per-plant row.
fn rows_of(md: &str, agent: &str) -> Vec<String> {
    md.lines()
        .filter(|l| l.contains(&format!("| {agent} |")))
        .map(|l| {
            let l = l.trim_start_matches('|');
            match l.split_once(&format!(" {agent} |")) {
                Some((_, rest)) => rest.to_string(),
                None => l.to_string(),
            }
        })
        .collect()
}

#[test]
fn adding_a_source_moves_no_other_agents_numbers() {
    let d = tmpdir();
    let root = manifest("");
    let run = |sources: &[&str], out: &Path| {
        let mut args = vec!["leaderboard"];
        args.extend(sources);
        args.extend(["--out", out.to_str().unwrap()]);
        let o = run_in(&root, &args, 120);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read_to_string(out.join("leaderboard.md")).unwrap()
    };
    let alone = run(&["results/baselines"], &d.path().join("a"));
    let with = run(
        &["results/baselines", "results/sb3/scores_none.csv"],
        &d.path().join("b"),
    );
    assert!(with.contains("| ppo |") && !alone.contains("| ppo |"));
    for agent in ["mlp-64", "mlp-64+critic", "vqc-reupload", "lqr", "random"] {
        let (a, b) = (rows_of(&alone, agent), rows_of(&with, agent));
        assert_eq!(a.len(), 2, "{agent}:\n{alone}");
        assert_eq!(a, b, "{agent}'s numbers moved when SB3 was added");
    }
}

#[test]
fn bad_sources_are_refused_by_file_and_line() {
    let d = tmpdir();
    let good = "plant,agent,seed,level,mode,mean_return,score\ncartpole,x,0,none,deterministic,100.0,0.3\n";
    let write = |name: &str, text: &str| {
        let p = d.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let ok = write("ok.csv", good);
    let out = d.path().join("out");
    let outs = out.to_str().unwrap();
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            vec![d.path().join("missing").display().to_string()],
            vec!["missing", "does not exist"],
        ),
        (
            vec![write("bad.csv", &good.replace("100.0", "lots"))],
            vec!["bad.csv:2", "cpsbench score --csv"],
        ),
        (
            vec![write("nan.csv", &good.replace("100.0", "NaN"))],
            vec!["nan.csv:2", "finite"],
        ),
        (
            vec![write("cols.csv", "plant,agent\ncartpole,x\n")],
            vec!["cols.csv:2"],
        ),
        (vec![ok.clone(), ok.clone()], vec!["given twice"]),
        (
            vec![ok.clone(), write("dup.csv", good)],
            vec!["agent `x` is in both", "ok.csv", "dup.csv"],
        ),
        (vec![write("empty.csv", "")], vec!["empty.csv", "no rows"]),
    ];
    for (sources, want) in cases {
        let mut args = vec!["leaderboard".to_string()];
        args.extend(sources.clone());
        args.extend(["--out".into(), outs.into()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = cpsbench(&args);
        refused(&o, &format!("{sources:?}"), &want);
        assert!(
            !out.exists(),
            "{sources:?}: a refused leaderboard wrote {outs}"
        );
    }
    // A level the file does not hold is named with the ones it does.
    let o = cpsbench(&["leaderboard", &ok, "--level", "hard", "--out", outs]);
    refused(&o, "level", &["no rows at level `hard`", "levels none"]);
    // --out at a file is refused and the file kept.
    let file = d.path().join("file");
    std::fs::write(&file, "keep").unwrap();
    let o = cpsbench(&["leaderboard", &ok, "--out", file.to_str().unwrap()]);
    refused(&o, "--out file", &["is a file"]);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep");
    // The good file ranks its agent above the random anchor.
    let o = cpsbench(&["leaderboard", &ok, "--out", outs]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("leaderboard.md")).unwrap();
    assert!(
        md.contains("| 1 | x | deterministic | 1 | 1 | 0.300"),
        "{md}"
    );
}
