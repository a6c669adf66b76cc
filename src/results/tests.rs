//! Unit tests of the result-file schemas.
use super::*;

/// The header each row type writes through serde is its `COLUMNS`.
fn serde_header<R: Serialize>(row: &R) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(row).unwrap();
    let s = String::from_utf8(w.into_inner().unwrap()).unwrap();
    s.lines().next().unwrap().to_string()
}

fn summary_row() -> SummaryRow {
    SummaryRow {
        cell: SummaryCell {
            key: "cartpole__mlp-64__s0__n0".into(),
            plant: "cartpole".into(),
            agent: "mlp-64".into(),
            seed: 0,
            train_noise: 0.0,
        },
        eval: EvalRow {
            sigma: 0.02,
            episodes: 500,
            greedy: false,
            mean_return: 460.456,
            std_return: 99.65231589882885,
            success_rate: 0.81,
            mean_length: 460.456,
            gate_noise: String::new(),
            challenge: String::new(),
            violation_rate: 0.0,
            episodes_with_violation: 0,
        },
        train: TrainTotals {
            num_params: 4610,
            baseline_params: 4545,
            train_episodes: 400,
            train_env_steps: 164218,
            train_last100_mean: 479.3,
        },
    }
}

/// Reads `sample` under `R::COLUMNS` and checks serde writes the same header.
fn check_columns<R: CsvRow>(sample: &str) {
    let text = format!("{}\n{sample}\n", R::COLUMNS.join(","));
    let rows: Vec<R> = parse_csv(&text, "sample").unwrap();
    assert_eq!(serde_header(&rows[0]), R::COLUMNS.join(","));
}

#[test]
fn columns_are_the_serde_field_names() {
    check_columns::<RewardLogRow>("0,1.0,1,0.0,0.0,0.0,1");
    check_columns::<EvalRow>("0.0,1,true,1.0,0.0,1.0,1.0,p2=0.01,hard,0.25,1");
    check_columns::<EvalEpisodeRow>("0.0,false,0,1.0,1,,easy,2");
    let row = summary_row();
    let parts = [
        serde_header(&row.cell),
        serde_header(&row.eval),
        serde_header(&row.train),
    ];
    assert_eq!(parts.join(","), SUMMARY_COLUMNS.join(","));
}

#[test]
fn floats_are_written_as_shortest_repr_and_round_trip() {
    let line = "cartpole__mlp-64__s0__n0,cartpole,mlp-64,0,0.0,0.02,500,false,460.456,99.65231589882885,0.81,460.456,,,0.0,0,4610,4545,400,164218,479.3";
    let text = format!("{}\n{line}\n", SUMMARY_COLUMNS.join(","));
    assert_eq!(csv_text(&[summary_row()]), text);
    let back: Vec<SummaryRow> = parse_csv(&text, "summary.csv").unwrap();
    assert_eq!(csv_text(&back), text);
    // Where the csv crate's own float format would differ.
    let row = EvalEpisodeRow {
        sigma: 1e15,
        greedy: false,
        episode: 3,
        ret: f64::NAN,
        length: 2,
        gate_noise: String::new(),
        challenge: String::new(),
        violations: 1,
    };
    assert_eq!(
        csv_text(&[row]),
        "sigma,greedy,episode,return,length,gate_noise,challenge,violations\n1000000000000000.0,false,3,NaN,2,,,1\n"
    );
}

/// Files written before a column was added still read: summary.csv
/// without `gate_noise` or `baseline_params` (committed results),
/// eval_episodes.csv without `greedy` or `gate_noise`, reward_log.csv
/// without `env_steps`; any other missing column is an error.
#[test]
fn older_files_without_the_newer_columns_still_read() {
    let old: Vec<&str> = SUMMARY_COLUMNS
        .iter()
        .copied()
        .filter(|c| {
            !matches!(
                *c,
                "gate_noise"
                    | "baseline_params"
                    | "challenge"
                    | "violation_rate"
                    | "episodes_with_violation"
            )
        })
        .collect();
    let line = "cartpole__mlp-64__s0__n0,cartpole,mlp-64,0,0.0,0.02,500,false,460.456,99.65231589882885,0.81,460.456,4610,400,164218,479.3";
    let rows: Vec<SummaryRow> = parse_csv(&format!("{}\n{line}\n", old.join(",")), "old").unwrap();
    let mut want = summary_row();
    want.train.baseline_params = 0;
    assert_eq!(rows, vec![want]);
    let eps: Vec<EvalEpisodeRow> =
        parse_csv("sigma,episode,return,length\n0.1,0,12.0,12\n", "old").unwrap();
    assert_eq!(eps[0].gate_noise, "");
    assert!(!eps[0].greedy);
    let log: Vec<RewardLogProgress> = parse_csv("return\n9.0\n", "r.csv").unwrap();
    assert_eq!(log[0].env_steps, None);
    let log: Vec<RewardLogProgress> =
        parse_csv("episode,return,env_steps\n0,9.0,9\n", "r.csv").unwrap();
    assert_eq!(log[0].env_steps, Some(9));
    let e = parse_csv::<EvalRow>("sigma,episodes\n0.1,3\n", "old").unwrap_err();
    assert!(format!("{e:#}").contains("greedy"), "{e:#}");
}

/// What training writes today reads back into [`RewardLogRow`] and is
/// written again byte for byte.
#[test]
fn reward_log_matches_the_training_writer() {
    let rows = [
        (0, 9.0, 9, -0.25, 1.5, 0.005, 9),
        (1, 501.0, 500, 1e-7, 0.1 + 0.2, 0.005 * 0.993, 509),
    ];
    let theirs: Vec<crate::train::EpisodeLog> = rows
        .iter()
        .map(
            |&(episode, ret, length, loss, grad_norm, lr, env_steps)| crate::train::EpisodeLog {
                episode,
                ret,
                length,
                loss,
                grad_norm,
                lr,
                env_steps,
            },
        )
        .collect();
    let text = crate::train::reward_log_csv(&theirs);
    let ours: Vec<RewardLogRow> = parse_csv(&text, "reward_log.csv").unwrap();
    assert_eq!(ours.len(), 2);
    assert_eq!(ours[1].grad_norm, 0.1 + 0.2);
    assert_eq!(csv_text(&ours), text);
    assert_eq!(
        csv_text::<RewardLogRow>(&[]),
        crate::train::reward_log_csv(&[])
    );
}

#[test]
fn json_files_keep_their_key_order() {
    let t = Timing::train(2.0, 4);
    assert_eq!(
        serde_json::to_string(&t).unwrap(),
        r#"{"env_steps":4,"train_seconds":2.0,"us_per_step":500000.0}"#
    );
    let t = t.with_eval(0.5, 10);
    assert_eq!(
        serde_json::to_string(&t).unwrap(),
        r#"{"env_steps":4,"eval_env_steps":10,"eval_seconds":0.5,"train_seconds":2.0,"us_per_step":500000.0}"#
    );
    let d = Done {
        agent: "mlp".into(),
        cell: "c".into(),
        plant: "cartpole".into(),
        seed: 1,
        train_noise: 0.0,
        ..Done::default()
    };
    assert_eq!(
        serde_json::to_string(&d).unwrap(),
        r#"{"agent":"mlp","cell":"c","plant":"cartpole","seed":1,"train_noise":0.0}"#
    );
}

#[test]
fn damaged_rows_name_the_file_line_and_column() {
    let text = "sigma,episodes,greedy,mean_return,std_return,success_rate,mean_length\n\
                0.0,4,false,9.0,1.0,0.0,9.0\n\
                0.05,4,false,oops,1.0,0.0,9.0\n";
    let e = parse_csv::<EvalRow>(text, "cells/x/eval.csv")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("cells/x/eval.csv:3:"), "{e}");
    assert!(e.contains("mean_return"), "{e}");
    let e = parse_csv::<EvalRow>("sigma,episodes\n0.0,4\n", "eval.csv")
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing column(s) greedy"), "{e}");
    let e = parse_csv::<EvalRow>(
        "sigma,episodes,greedy,mean_return,std_return,success_rate,mean_length\n0.0,4\n",
        "eval.csv",
    )
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("eval.csv:2:"), "{e}");
}
