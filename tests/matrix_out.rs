//! `--out` of `matrix` and `merge` at places that must not receive results: a
//! regular file, a read-only directory, a directory holding another matrix's
//! results or someone else's files. Each is refused with a message naming it,
//! and nothing there is changed or deleted.

mod common;
use std::collections::BTreeMap;
use std::path::Path;

use common::*;

/// Every file under `dir` (relative path → bytes), to show nothing changed.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap().display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn refused(o: &std::process::Output, wants: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    for w in wants {
        assert!(e.contains(w), "wanted `{w}` in:\n{e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

fn merge(dirs: &[&Path], out: &Path) -> std::process::Output {
    let mut args = vec!["merge".to_string()];
    args.extend(dirs.iter().map(|d| d.display().to_string()));
    args.extend([
        "--out".into(),
        out.display().to_string(),
        "--no-report".into(),
    ]);
    cpsbench(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

#[test]
fn out_at_a_file_or_a_read_only_directory_is_refused() {
    let d = tmpdir();
    let small = manifest("tests/matrices/small.toml");
    let file = d.path().join("notes.txt");
    std::fs::write(&file, "mine").unwrap();
    refused(
        &matrix_cmd(&small, &file, &[]),
        &["--out", "notes.txt", "is not a directory"],
    );
    let shard = d.path().join("shard");
    assert!(
        matrix_cmd(&small, &shard, &["--shard", "0/3"])
            .status
            .success()
    );
    refused(
        &merge(&[&shard], &file),
        &["notes.txt", "is not a directory"],
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");

    // A read-only directory. Root writes into one anyway: then the kernel's
    // /proc stands in (nothing can be created there, whoever asks).
    use std::os::unix::fs::PermissionsExt as _;
    let ro = d.path().join("read-only");
    std::fs::create_dir(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    let probe = ro.join("probe");
    let target = if std::fs::write(&probe, b"x").is_ok() {
        let _ = std::fs::remove_file(&probe);
        eprintln!("running as root: a 0555 directory is writable, testing /proc instead");
        Path::new("/proc/cpsbench-read-only").to_path_buf()
    } else {
        ro.join("out")
    };
    let o = matrix_cmd(&small, &target, &[]);
    refused(&o, &[&target.display().to_string(), "cannot be created"]);
    refused(&merge(&[&shard], &target), &[&target.display().to_string()]);
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
}

#[test]
fn another_matrixs_results_or_foreign_files_are_never_overwritten() {
    let d = tmpdir();
    let small = manifest("tests/matrices/small.toml");
    let other_text = std::fs::read_to_string(&small)
        .unwrap()
        .replace("eval_episodes = 4", "eval_episodes = 3");
    let other = d.path().join("other.toml");
    std::fs::write(&other, other_text).unwrap();

    // A result of another matrix, with its cells: refused by run and merge,
    // with --resume or without.
    let theirs = d.path().join("theirs");
    assert!(
        matrix_cmd(&other, &theirs, &["--jobs", "2"])
            .status
            .success()
    );
    let before = snapshot(&theirs);
    for extra in [&[][..], &["--resume"][..]] {
        refused(
            &matrix_cmd(&small, &theirs, extra),
            &["holds results of a different matrix", "--out"],
        );
    }
    let mine = d.path().join("mine");
    assert!(
        matrix_cmd(&small, &mine, &["--shard", "0/3"])
            .status
            .success()
    );
    refused(
        &merge(&[&mine], &theirs),
        &["holds results of a different matrix"],
    );
    assert_eq!(snapshot(&theirs), before, "nothing changed");

    // The same without its cells (a committed summary, say): still results.
    let summary_only = d.path().join("summary-only");
    std::fs::create_dir(&summary_only).unwrap();
    for f in ["matrix.json", "matrix.toml", "summary.csv"] {
        std::fs::copy(theirs.join(f), summary_only.join(f)).unwrap();
    }
    let before = snapshot(&summary_only);
    refused(
        &matrix_cmd(&small, &summary_only, &["--resume"]),
        &["holds results of a different matrix"],
    );
    refused(
        &merge(&[&mine], &summary_only),
        &["holds results of a different matrix"],
    );
    assert_eq!(snapshot(&summary_only), before, "nothing changed");

    // Files a run would write, without a matrix.json: someone else's.
    for entry in ["summary.csv", "report/summary.md", "cells/x/eval.csv"] {
        let foreign = d
            .path()
            .join(format!("foreign-{}", entry.replace('/', "-")));
        let p = foreign.join(entry);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, "someone else's").unwrap();
        let before = snapshot(&foreign);
        let top = entry.split('/').next().unwrap();
        refused(
            &matrix_cmd(&small, &foreign, &[]),
            &[&format!("holds {top} but no matrix.json"), "--out"],
        );
        refused(
            &merge(&[&mine], &foreign),
            &[&format!("holds {top} but no matrix.json")],
        );
        assert_eq!(snapshot(&foreign), before, "{entry}: nothing changed");
    }

    // Unrelated files are left alone beside a run's results.
    let shared = d.path().join("shared");
    std::fs::create_dir(&shared).unwrap();
    std::fs::write(shared.join("README"), "notes").unwrap();
    assert!(
        matrix_cmd(&small, &shared, &["--shard", "1/3"])
            .status
            .success()
    );
    assert_eq!(
        std::fs::read_to_string(shared.join("README")).unwrap(),
        "notes"
    );
}
