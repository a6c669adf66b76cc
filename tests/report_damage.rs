//! `cpsbench report` on a result directory with a damaged cell: it refuses,
//! naming the cell and the file and saying how to recompute it, instead of
//! printing `NaN ± NaN` or a mean over missing episodes; `matrix --resume`
//! then recomputes the cell and the report reads again.

mod common;
use std::path::Path;

use common::*;

const CELL: &str = "cartpole__mlp-8__s1__n0";

fn report(dir: &Path) -> std::process::Output {
    cpsbench(&["report", dir.to_str().unwrap()])
}

/// A fresh run of the small challenge matrix (levels, a sweep, a fault set)
/// in a copy of `clean`.
fn copy_of(clean: &Path, to: &Path) {
    let o = std::process::Command::new("cp")
        .args(["-a", clean.to_str().unwrap(), to.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success());
}

fn edit(path: &Path, f: impl FnOnce(String) -> String) {
    let text = std::fs::read_to_string(path).unwrap();
    let new = f(text.clone());
    assert_ne!(new, text, "the edit changed {}", path.display());
    std::fs::write(path, new).unwrap();
}

/// Replaces the `mean_return` (4th column) of data line `line` (1-based, after the header).
fn nan_mean_return(text: String, line: usize, col: usize) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut fields: Vec<String> = lines[line].split(',').map(String::from).collect();
    fields[col] = "NaN".into();
    lines[line] = fields.join(",");
    lines.join("\n") + "\n"
}

#[test]
fn a_damaged_cell_is_refused_by_name_and_resume_repairs_it() {
    let d = tmpdir();
    let file = manifest("tests/matrices/challenges.toml");
    let clean = d.path().join("clean");
    let o = matrix_cmd(&file, &clean, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = report(&clean);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stdout(&o).contains("NaN"), "{}", stdout(&o));

    let summary_col = |name: &str| {
        let text = std::fs::read_to_string(clean.join("summary.csv")).unwrap();
        text.lines()
            .next()
            .unwrap()
            .split(',')
            .position(|c| c == name)
            .unwrap()
    };
    let mean_col = summary_col("mean_return");
    // Each damage, the file the message must name, and a word of the reason.
    type Damage = Box<dyn Fn(&Path)>;
    let cases: Vec<(&str, Damage, &str, &str)> = vec![
        (
            "nan_in_eval_csv",
            Box::new(|out: &Path| {
                edit(&out.join("cells").join(CELL).join("eval.csv"), |t| {
                    nan_mean_return(t, 1, 3)
                })
            }),
            "eval.csv",
            "NaN",
        ),
        (
            "nan_in_summary",
            Box::new(move |out: &Path| {
                let text = std::fs::read_to_string(out.join("summary.csv")).unwrap();
                let line = text.lines().position(|l| l.starts_with(CELL)).unwrap();
                edit(&out.join("summary.csv"), |t| {
                    nan_mean_return(t, line, mean_col)
                })
            }),
            "summary.csv:",
            "`mean_return` is NaN",
        ),
        (
            "truncated_eval_episodes",
            Box::new(|out: &Path| {
                edit(
                    &out.join("cells").join(CELL).join("eval_episodes.csv"),
                    |t| t.lines().take(3).collect::<Vec<_>>().join("\n") + "\n",
                )
            }),
            "eval_episodes.csv",
            "row(s)",
        ),
        (
            "truncated_eval_csv",
            Box::new(|out: &Path| {
                edit(&out.join("cells").join(CELL).join("eval.csv"), |t| {
                    t.lines().take(2).collect::<Vec<_>>().join("\n") + "\n"
                })
            }),
            "eval.csv",
            "condition",
        ),
        (
            "missing_reward_log",
            Box::new(|out: &Path| {
                std::fs::remove_file(out.join("cells").join(CELL).join("reward_log.csv")).unwrap()
            }),
            "reward_log.csv",
            "cannot read",
        ),
        (
            "cell_deleted",
            Box::new(|out: &Path| std::fs::remove_dir_all(out.join("cells").join(CELL)).unwrap()),
            "summary.csv lists it",
            "missing",
        ),
        (
            "summary_out_of_date",
            Box::new(|out: &Path| {
                edit(&out.join("summary.csv"), |t| {
                    t.lines()
                        .filter(|l| !l.starts_with(CELL))
                        .collect::<Vec<_>>()
                        .join("\n")
                        + "\n"
                })
            }),
            "does not list it",
            "out of date",
        ),
    ];
    for (name, damage, file_named, why) in cases {
        let out = d.path().join(name);
        copy_of(&clean, &out);
        damage(&out);
        let o = report(&out);
        let (so, e) = (stdout(&o), stderr(&o));
        assert_eq!(o.status.code(), Some(1), "{name}: refused\n{so}\n{e}");
        assert!(!so.contains("NaN"), "{name}: {so}");
        assert!(
            e.contains(&format!("cell {CELL}: ")) && e.contains(file_named) && e.contains(why),
            "{name}: wanted the cell, `{file_named}` and `{why}` in:\n{e}"
        );
        assert!(e.contains("1 damaged cell(s)"), "{name}: {e}");
        assert!(e.contains("--resume"), "{name}: {e}");
        // The advice works: a resumed run repairs the cell (or the summary) …
        let o = matrix_cmd(&file, &out, &["--resume", "--jobs", "2"]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        // … and the result is the clean run's, byte for byte.
        assert_eq!(
            std::fs::read(out.join("summary.csv")).unwrap(),
            std::fs::read(clean.join("summary.csv")).unwrap(),
            "{name}"
        );
        let o = report(&out);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
    }
}
