//! Every file the program reads is a capped regular file (issue 26): a FIFO,
//! `/dev/zero` and an oversize (sparse) file are refused within seconds on
//! every reading path, naming the file and the limit — never a hang or a
//! read until memory runs out.

mod common;
use common::*;

/// Bad files of one kind: (path, what the error must say).
type BadFiles = Vec<(String, &'static str)>;
/// A reading path: (args with FILE where the bad file goes, what the message calls it, the bad files).
type Case<'a> = (Vec<&'a str>, &'a str, &'a BadFiles);

/// Every reading path: a FIFO, `/dev/zero` and an oversize sparse file are
/// refused within seconds, naming the file and the limit.
#[test]
fn every_read_is_a_capped_regular_file() {
    let t = tmpdir();
    let d = t.path();
    let have_fifo = mkfifo(&d.join("probe.fifo"));
    // The three bad files of one extension: /dev/zero (through a symlink, as
    // some flags look at the extension), a FIFO, and a sparse file one byte over `limit`.
    let bad_files = |ext: &str, limit: u64| -> BadFiles {
        let zero = d.join(format!("zero.{ext}"));
        let _ = std::os::unix::fs::symlink("/dev/zero", &zero);
        let big = d.join(format!("big.{ext}"));
        sparse(&big, limit + 1);
        let mut v = vec![
            (zero.display().to_string(), "not a regular file"),
            (big.display().to_string(), "larger than the limit"),
        ];
        let fifo = d.join(format!("fifo.{ext}"));
        if have_fifo && mkfifo(&fifo) {
            v.push((fifo.display().to_string(), "not a regular file"));
        }
        v
    };
    let out = d.join("out");
    let toml = bad_files("toml", 1 << 20);
    let policy = bad_files("safetensors", 256 << 20);
    let onnx = bad_files("onnx", 1 << 30);
    let script = bad_files("txt", 1 << 20);
    let scripted: BadFiles = script
        .iter()
        .map(|(f, w)| (format!("scripted:{f}"), *w))
        .collect();
    // (args with FILE where the bad file goes, what the message calls it, the bad files)
    let cases: Vec<Case> = vec![
        (vec!["plants", "FILE"], "plant file", &toml),
        (vec!["devices", "FILE"], "device file", &toml),
        (vec!["rollout", "--plant", "FILE"], "plant file", &toml),
        (
            vec!["rollout", "--policy", "FILE"],
            "action script",
            &scripted,
        ),
        (
            vec!["train", "--from-config", "FILE", "--quiet"],
            "run config",
            &toml,
        ),
        (
            vec![
                "train",
                "--plant",
                "FILE",
                "--quiet",
                "--out",
                out.to_str().unwrap(),
            ],
            "plant file",
            &toml,
        ),
        (
            vec!["eval", "--policy", "FILE", "--episodes", "1"],
            "policy file",
            &policy,
        ),
        (
            vec!["act", "--policy", "FILE", "--obs", "0,0,0,0"],
            "policy file",
            &policy,
        ),
        (vec!["rollout", "--policy", "FILE"], "policy file", &policy),
        (
            vec![
                "eval",
                "--policy",
                "FILE",
                "--plant",
                "cartpole",
                "--episodes",
                "1",
            ],
            "ONNX model",
            &onnx,
        ),
        (
            vec![
                "act", "--policy", "FILE", "--plant", "cartpole", "--obs", "0,0,0,0",
            ],
            "ONNX model",
            &onnx,
        ),
        (
            vec!["matrix", "FILE", "--out", out.to_str().unwrap(), "--quiet"],
            "matrix file",
            &toml,
        ),
    ];
    let mut tried = 0;
    for (args, kind, files) in &cases {
        for (file, want) in files.iter() {
            let a: Vec<&str> = args
                .iter()
                .map(|x| if *x == "FILE" { file.as_str() } else { x })
                .collect();
            let o = run_in(d, &a, 30);
            let shown = file.trim_start_matches("scripted:");
            refused(&o, &format!("{a:?}"), &[want, kind, shown]);
            tried += 1;
        }
    }
    // A device file for a VQC policy.
    let o = run_in(
        d,
        &[
            "train",
            "--out",
            out.to_str().unwrap(),
            "--exp",
            "q",
            "--agent",
            "quantum",
            "--episodes",
            "1",
            "--quiet",
        ],
        60,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let vqc = out.join("q/policy_quantum.safetensors");
    for (file, want) in &toml {
        let o = run_in(
            d,
            &[
                "eval",
                "--policy",
                vqc.to_str().unwrap(),
                "--device",
                file,
                "--episodes",
                "1",
            ],
            30,
        );
        refused(&o, "eval --device", &["device file", want, file]);
        tried += 1;
    }
    // ONNX models named by a matrix.
    for (file, want) in &onnx {
        let m = d.join("onnx.toml");
        std::fs::write(
            &m,
            format!(
                "{}\n[[agents]]\nname = \"byo\"\nonnx = {file:?}\n",
                TINY_MATRIX
                    .replace("NAME", "o")
                    .replace("PLANT", "cartpole")
            ),
        )
        .unwrap();
        let o = run_in(
            d,
            &[
                "matrix",
                m.to_str().unwrap(),
                "--out",
                d.join("o").to_str().unwrap(),
            ],
            30,
        );
        refused(&o, file, &["agent `byo`", "ONNX model", want]);
        tried += 1;
    }
    // A recording to replay: only its header is read (a recording may be
    // gigabytes, the viewer's to read), but a FIFO would block even that.
    for (file, want) in bad_files("rrd", 0)
        .iter()
        .filter(|(_, w)| *w == "not a regular file")
    {
        let o = run_in(d, &["replay", file, "--viewer", "/bin/true"], 30);
        refused(&o, "replay", &[want, file]);
        tried += 1;
    }
    assert!(tried >= 40, "only {tried} bad reads were tried");
}

/// Result files read back by `report`, `merge` and `--resume` are capped too.
#[test]
fn result_files_that_are_fifos_or_huge_are_refused() {
    let t = tmpdir();
    let m = t.path().join("m.toml");
    std::fs::write(
        &m,
        TINY_MATRIX
            .replace("NAME", "r")
            .replace("PLANT", "cartpole"),
    )
    .unwrap();
    let out = t.path().join("out");
    let o = run_in(
        t.path(),
        &[
            "matrix",
            m.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
        300,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let json = out.join("matrix.json");
    std::fs::remove_file(&json).unwrap();
    sparse(&json, (256 << 20) + 1);
    for args in [
        vec!["report", out.to_str().unwrap()],
        vec![
            "merge",
            out.to_str().unwrap(),
            "--out",
            t.path().join("merged").to_str().unwrap(),
        ],
    ] {
        let o = run_in(t.path(), &args, 30);
        refused(
            &o,
            &format!("{args:?}"),
            &["matrix.json", "larger than the limit of 256 MiB"],
        );
    }
    std::fs::remove_file(&json).unwrap();
    if mkfifo(&json) {
        let o = run_in(t.path(), &["report", out.to_str().unwrap()], 30);
        refused(
            &o,
            "report with a FIFO matrix.json",
            &["matrix.json", "not a regular file"],
        );
    }
}
