//! Nothing escapes `--out` (issue 26): every name that becomes a path
//! (plant, matrix, agent, sweep, challenge names, `--exp`) follows one rule,
//! checked at load, and a matrix run changes no file outside its `--out`.

mod common;
use common::*;

use std::path::Path;

#[test]
fn plant_and_matrix_names_cannot_leave_out() {
    let t = tmpdir();
    let root = t.path();
    let cwd = root.join("cwd");
    let out = root.join("sandbox/out");
    std::fs::create_dir_all(&cwd).unwrap();
    let cartpole = std::fs::read_to_string(manifest("envs/cartpole.toml")).unwrap();
    let victim = root.join("victim");
    std::fs::create_dir_all(&victim).unwrap();
    std::fs::write(victim.join("keep.txt"), "precious").unwrap();
    let abs = format!("{}/x", victim.display());
    for bad in [
        "../../x",
        "a/b",
        "..",
        ".hidden",
        "a__b",
        "a b",
        abs.as_str(),
        "",
    ] {
        let plant = root.join("p.toml");
        std::fs::write(
            &plant,
            cartpole.replacen("name = \"cartpole\"", &format!("name = {bad:?}"), 1),
        )
        .unwrap();
        let before = snapshot(root);
        // The plant file alone, and inside a matrix.
        let o = run_in(&cwd, &["plants", plant.to_str().unwrap()], 30);
        refused(
            &o,
            bad,
            &["p.toml:", "field `plant.name`", "becomes a folder name"],
        );
        let m = root.join("m.toml");
        std::fs::write(
            &m,
            TINY_MATRIX
                .replace("NAME", "ok")
                .replace("PLANT", plant.to_str().unwrap()),
        )
        .unwrap();
        let o = run_in(
            &cwd,
            &[
                "matrix",
                m.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--quiet",
            ],
            60,
        );
        refused(&o, bad, &["field `plant.name`"]);
        // The matrix's own name becomes the default `--out` (results/<name>).
        std::fs::write(
            &m,
            TINY_MATRIX
                .replace("NAME", bad)
                .replace("PLANT", "cartpole"),
        )
        .unwrap();
        let o = run_in(&cwd, &["matrix", m.to_str().unwrap(), "--quiet"], 60);
        refused(
            &o,
            bad,
            &["m.toml", "`matrix.name`", "becomes a folder name"],
        );
        // Nothing was created, changed or removed anywhere.
        std::fs::remove_file(&m).unwrap();
        let mut after = snapshot(root);
        after.retain(|(p, _)| p != Path::new("m.toml"));
        let mut was = before.clone();
        was.retain(|(p, _)| p != Path::new("m.toml"));
        assert_eq!(was, after, "{bad:?}: files changed outside a refused run");
    }
    assert_eq!(
        std::fs::read_to_string(victim.join("keep.txt")).unwrap(),
        "precious"
    );
}

#[test]
fn a_matrix_writes_only_under_its_out() {
    let t = tmpdir();
    let root = t.path();
    let cwd = root.join("cwd");
    std::fs::create_dir_all(&cwd).unwrap();
    let m = root.join("m.toml");
    std::fs::write(
        &m,
        TINY_MATRIX
            .replace("NAME", "tiny")
            .replace("PLANT", "cartpole"),
    )
    .unwrap();
    let out = root.join("out");
    let before = snapshot(root);
    for extra in [&[][..], &["--resume"][..]] {
        let mut args = vec![
            "matrix",
            m.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ];
        args.extend_from_slice(extra);
        let o = run_in(&cwd, &args, 300);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let after: Vec<_> = snapshot(root)
        .into_iter()
        .filter(|(p, _)| !p.starts_with("out"))
        .collect();
    assert_eq!(before, after, "the matrix wrote outside --out");
    assert!(out.join("summary.csv").is_file());
}

#[test]
fn sweep_challenge_agent_and_exp_names_follow_the_rule() {
    let t = tmpdir();
    let m = t.path().join("m.toml");
    let base = TINY_MATRIX
        .replace("NAME", "ok")
        .replace("PLANT", "cartpole");
    let cases = [
        (
            base.replace("name = \"mlp-8\"", "name = \"/tmp/mlp\""),
            "agent name \"/tmp/mlp\" contains '/'",
        ),
        (
            format!(
                "{base}\n[[sweeps]]\nname = \"../m\"\nparam = \"bodies.pole.mass\"\nvalues = [0.1]\n"
            ),
            "`sweeps[0].name` \"../m\" contains '/'",
        ),
        (
            format!("{base}\n[[challenges]]\nname = \"a/b\"\nsigma = 0.1\n"),
            "`challenges[0].name` \"a/b\" contains '/'",
        ),
    ];
    for (text, want) in cases {
        std::fs::write(&m, text).unwrap();
        let out = t.path().join("out");
        let o = run_in(
            t.path(),
            &[
                "matrix",
                m.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            60,
        );
        refused(&o, want, &[want, "becomes"]);
        assert!(!out.join("cells").exists(), "{want}: cells were written");
    }
    let out = t.path().join("train-out");
    for bad in ["../x", "/abs", "a b", "x__y"] {
        let o = run_in(
            t.path(),
            &[
                "train",
                "--out",
                out.to_str().unwrap(),
                "--exp",
                bad,
                "--episodes",
                "1",
                "--quiet",
            ],
            60,
        );
        refused(&o, bad, &[&format!("--exp {bad:?}")]);
    }
}
