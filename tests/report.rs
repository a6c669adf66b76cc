//! `cpsbench report`: builds a small synthetic matrix result directory with
//! known numbers, runs `write_report`, and checks the tables and plots.

use std::fmt::Write as _;
use std::path::Path;

use cpsbench::report::write_report;

/// Per-seed σ = 0 mean returns. MLP: mean 492.8, sample std √66.7 = 8.167,
/// IQM = mean(490, 495, 499) = 494.667. VQC: an outlier seed (100) pulls the
/// mean to 30.4 while the IQM stays at mean(12, 14, 16) = 14.0.
const MLP_RET: [f64; 5] = [480.0, 490.0, 495.0, 499.0, 500.0];
const VQC_RET: [f64; 5] = [10.0, 12.0, 14.0, 16.0, 100.0];
const SIGMAS: [f64; 4] = [0.0, 0.02, 0.05, 0.1];
const M: usize = 10;
const EPISODES: usize = 150;

struct Opts {
    plants: Vec<&'static str>,
    greedy: bool,
    paper: bool,
    /// Today's layout: greedy rows beside the sampled ones (`also_greedy`),
    /// the `baseline_params` column (the MLP as a `+critic` hybrid),
    /// `circuit_params` in config.json and every cell's eval_episodes.csv.
    /// Without it, the files of an older run (which must still report).
    also_greedy: bool,
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// Writes DIR/{matrix.json, summary.csv, cells/*/{reward_log.csv, timing.json, config.json}}.
fn synthetic_dir(dir: &Path, o: &Opts) {
    let agents = serde_json::json!({
        "mlp-64": {"agent": "classical", "episodes": EPISODES, "lr": 0.005, "hidden": 64,
                    "layers": 3, "readout": "z0", "reupload": false, "input_scaling": false},
        "vqc-paper": {"agent": "quantum", "episodes": EPISODES, "lr": 0.005, "hidden": 64,
                       "layers": 3, "readout": "z0", "reupload": false, "input_scaling": false},
    });
    let meta = serde_json::json!({
        "name": "synthetic", "seed": 7, "plants": o.plants, "agents": agents,
        "agent_order": ["mlp-64", "vqc-paper"], "seeds": [0, 1, 2, 3, 4],
        "train_noise": [0.0], "eval_noise": SIGMAS, "eval_episodes": M,
        "greedy": o.greedy, "paper": o.paper, "also_greedy": o.also_greedy,
    });
    write(
        &dir.join("matrix.json"),
        &serde_json::to_string_pretty(&meta).unwrap(),
    );
    let mut csv = String::from(
        "cell,plant,agent,seed,train_noise,sigma,episodes,greedy,mean_return,std_return,\
         success_rate,mean_length,num_params,train_episodes,train_env_steps,train_last100_mean",
    );
    csv.push_str(if o.also_greedy {
        ",baseline_params\n"
    } else {
        "\n"
    });
    for plant in &o.plants {
        for (agent, base, params, secs) in [
            ("mlp-64", MLP_RET, 4610, [10.0, 11.0, 12.0, 13.0, 14.0]),
            ("vqc-paper", VQC_RET, 36, [20.0; 5]),
        ] {
            for seed in 0..5u64 {
                let cell = format!("{plant}__{agent}__s{seed}__n0");
                let steps = 1000 * (seed as usize + 1);
                let baseline = if agent == "mlp-64" { 4545 } else { 0 };
                let mut episodes = String::from("sigma,greedy,episode,return,length\n");
                let modes: &[bool] = if o.also_greedy {
                    &[false, true]
                } else {
                    &[o.greedy]
                };
                for &greedy in modes {
                    for &sigma in &SIGMAS {
                        // Return falls by 200·σ; within-seed episode std is 5;
                        // greedy actions add 5 (capped at 500).
                        let sampled = base[seed as usize] - 200.0 * sigma;
                        let ret = if greedy && o.also_greedy {
                            (sampled + 5.0).min(500.0)
                        } else {
                            sampled
                        };
                        let succ = if agent == "mlp-64" { 0.9 } else { 0.0 };
                        let _ = write!(
                            csv,
                            "{cell},{plant},{agent},{seed},0.0,{sigma:?},{M},{greedy},{ret:?},5.0,{succ},{ret:?},{params},{EPISODES},{steps},{:?}",
                            ret - 1.0
                        );
                        if o.also_greedy {
                            let _ = write!(csv, ",{baseline}");
                        }
                        csv.push('\n');
                        // M episodes around `ret`: ret − 4.5 … ret + 4.5, capped at 500.
                        for e in 0..M {
                            let r = (ret + e as f64 - 4.5).min(500.0);
                            let _ =
                                writeln!(episodes, "{sigma:?},{greedy},{e},{r:?},{}", r as usize);
                        }
                    }
                }
                let cdir = dir.join("cells").join(&cell);
                if o.also_greedy {
                    write(&cdir.join("eval_episodes.csv"), &episodes);
                }
                let mut log = String::from("episode,return,length,loss,grad_norm,lr,env_steps\n");
                for e in 0..EPISODES {
                    let r = if agent == "mlp-64" {
                        (10.0
                            + (2.5 + 0.5 * seed as f64) * e as f64
                            + 7.0 * ((e * 7 + seed as usize * 3) % 11) as f64)
                            .min(500.0)
                    } else {
                        9.0 + ((e + seed as usize) % 13) as f64
                    };
                    let _ = writeln!(log, "{e},{r:?},{r},0.1,0.5,0.005,{}", e * 20);
                }
                write(&cdir.join("reward_log.csv"), &log);
                let timing = serde_json::json!({
                    "train_seconds": secs[seed as usize], "eval_seconds": 1.5,
                    "env_steps": steps, "us_per_step": 2.5, "eval_env_steps": 4000,
                });
                write(&cdir.join("timing.json"), &timing.to_string());
                let config = if o.also_greedy {
                    let circuit = (agent == "vqc-paper").then_some(36);
                    serde_json::json!({"train": agents[agent], "num_params": params,
                        "baseline_params": baseline, "total_params": params + baseline,
                        "circuit_params": circuit})
                } else {
                    serde_json::json!({"train": agents[agent], "num_params": params})
                };
                write(&cdir.join("config.json"), &config.to_string());
            }
        }
    }
    write(&dir.join("summary.csv"), &csv);
}

fn paper_opts() -> Opts {
    Opts {
        plants: vec!["cartpole"],
        greedy: false,
        paper: true,
        also_greedy: false,
    }
}

/// The `[lo, hi]` that follows `prefix` in `text`.
fn ci_after(text: &str, prefix: &str) -> (f64, f64) {
    let at = text
        .find(prefix)
        .unwrap_or_else(|| panic!("`{prefix}` not in:\n{text}"));
    let rest = &text[at + prefix.len()..];
    let close = rest.find(']').unwrap();
    let mut it = rest[..close]
        .split(',')
        .map(|v| v.trim().parse::<f64>().unwrap());
    (it.next().unwrap(), it.next().unwrap())
}

fn table<'a>(md: &'a str, title: &str) -> &'a str {
    let start = md.find(title).unwrap_or_else(|| panic!("no `{title}`"));
    let rest = &md[start..];
    let end = rest[3..].find("\n### ").map_or(rest.len(), |e| e + 3);
    &rest[..end]
}

#[test]
fn report_tables_hold_the_expected_numbers() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    synthetic_dir(dir, &paper_opts());
    let summary = write_report(dir).unwrap();
    assert_eq!(summary.report_dir, dir.join("report"));
    let md = std::fs::read_to_string(dir.join("report/summary.md")).unwrap();

    let t1 = table(&md, "### Table I");
    assert!(t1.contains("**sampled** actions"), "{t1}");
    assert!(t1.contains("M = 10 episodes"), "{t1}");
    let mlp = t1.lines().find(|l| l.starts_with("| `mlp-64`")).unwrap();
    // mean ± sample std across seeds, IQM, pooled episodes (√(25 + 266.8/5) = 8.852).
    assert!(mlp.contains("| 492.8 ± 8.2 |"), "{mlp}");
    assert!(mlp.contains("| 494.7 ["), "{mlp}");
    assert!(mlp.contains("| 492.8 ± 8.9 |"), "{mlp}");
    assert!(mlp.contains("| 90.0 ± 0.0 |"), "{mlp}");
    assert!(mlp.contains("MLP 2×64"), "{mlp}");
    assert!(mlp.contains("MLP: 498.7 ± 3.2"), "{mlp}");
    let (lo, hi) = ci_after(mlp, "| 494.7 [");
    assert!(
        (480.0..=494.7).contains(&lo) && (494.7..=500.0).contains(&hi),
        "{mlp}"
    );
    let vqc = t1.lines().find(|l| l.starts_with("| `vqc-paper`")).unwrap();
    assert!(vqc.contains("| 30.4 ± "), "{vqc}");
    assert!(vqc.contains("| 14.0 ["), "{vqc}");
    assert!(vqc.contains("VQC: 14.6 ± 4.8"), "{vqc}");

    let t2 = table(&md, "### Table II");
    assert!(
        t2.contains("**sampled** actions") && t2.contains("M = 10"),
        "{t2}"
    );
    // σ = 0.10: every seed loses 20 → MLP 472.8 ± 8.2, IQM 474.7; paper 440.0 ± 10.6.
    let row = t2.lines().find(|l| l.starts_with("| 0.10 |")).unwrap();
    assert!(row.contains("| 472.8 ± 8.2 | 474.7 ["), "{row}");
    assert!(row.contains("| 440.0 ± 10.6 |"), "{row}");
    assert!(row.contains("| 12.8 ± 5.2 |"), "{row}");
    assert_eq!(t2.lines().filter(|l| l.starts_with("| 0.")).count(), 4);

    let eff = table(&md, "### Efficiency");
    assert!(
        eff.contains("**sampled** actions") && eff.contains("M = 10"),
        "{eff}"
    );
    let mlp = eff.lines().find(|l| l.starts_with("| `mlp-64`")).unwrap();
    assert!(mlp.contains("| 4,610 |"), "{mlp}");
    assert!(mlp.contains("| 12.0 ± 1.6 |"), "{mlp}");
    assert!(mlp.contains("| 3,000 ± 1,581 |"), "{mlp}");
    assert!(mlp.contains("| 2.50 ± 0.00 |"), "{mlp}");
    assert!(mlp.contains("| ≈ 4,600 | 38.7 |"), "{mlp}");
    let vqc = eff
        .lines()
        .find(|l| l.starts_with("| `vqc-paper`"))
        .unwrap();
    assert!(
        vqc.contains("| 36 |") && vqc.contains("| 20.0 ± 0.0 |"),
        "{vqc}"
    );
    assert!(vqc.contains("| 36 | 51.4 |"), "{vqc}");

    // The terminal text gives the same numbers.
    assert!(summary.text.contains("492.8 ± 8.2"), "{}", summary.text);
    assert!(
        summary.text.contains("paper MLP: 498.7 ± 3.2"),
        "{}",
        summary.text
    );
}

fn check_png(path: &Path) {
    let b = std::fs::read(path).unwrap();
    assert!(
        b.starts_with(b"\x89PNG\r\n\x1a\n"),
        "{} is not a PNG",
        path.display()
    );
    assert_eq!(&b[12..16], b"IHDR");
    let w = u32::from_be_bytes(b[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(b[20..24].try_into().unwrap());
    assert!(w >= 800 && h >= 400, "{}: {w}×{h}", path.display());
    assert!(b.len() > 10_000, "{} looks empty", path.display());
}

fn check_svg(path: &Path) {
    let s = std::fs::read_to_string(path).unwrap();
    assert!(
        s.trim_start().starts_with("<svg"),
        "{} is not an SVG",
        path.display()
    );
    assert!(
        s.trim_end().ends_with("</svg>"),
        "{} is truncated",
        path.display()
    );
    assert!(s.contains("<text"), "{} has no text", path.display());
}

#[test]
fn report_writes_every_plot() {
    // Kept under target/tmp (not a tempdir) so the last sample report can be
    // opened and looked at: target/tmp/report_sample/report/.
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report_sample");
    let _ = std::fs::remove_dir_all(&dir);
    let dir = dir.as_path();
    synthetic_dir(dir, &paper_opts());
    let summary = write_report(dir).unwrap();
    // summary.md + 6 figures × 2 formats (the last: normalised scores across plants).
    assert_eq!(summary.files.len(), 13, "{:?}", summary.files);
    for stem in [
        "learning_curves",
        "last100",
        "noise_robustness",
        "efficiency",
        "profile",
        "normalized_profile",
    ] {
        let png = dir.join("report").join(format!("{stem}.png"));
        let svg = dir.join("report").join(format!("{stem}.svg"));
        assert!(summary.files.contains(&png) && summary.files.contains(&svg));
        check_png(&png);
        check_svg(&svg);
    }
    let svg = std::fs::read_to_string(dir.join("report/learning_curves.svg")).unwrap();
    assert!(svg.contains("training episode") && svg.contains("mlp-64"));
    let svg = std::fs::read_to_string(dir.join("report/noise_robustness.svg")).unwrap();
    assert!(svg.contains("paper MLP") && svg.contains("sampled actions, M = 10"));
    // No temp files are left behind.
    for e in std::fs::read_dir(dir.join("report")).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "left over: {name}");
    }
}

#[test]
fn report_is_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    synthetic_dir(dir, &paper_opts());
    write_report(dir).unwrap();
    let a = std::fs::read(dir.join("report/summary.md")).unwrap();
    let a_svg = std::fs::read(dir.join("report/noise_robustness.svg")).unwrap();
    write_report(dir).unwrap();
    assert_eq!(a, std::fs::read(dir.join("report/summary.md")).unwrap());
    assert_eq!(
        a_svg,
        std::fs::read(dir.join("report/noise_robustness.svg")).unwrap()
    );
}

#[test]
fn greedy_non_paper_multi_plant_report() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    synthetic_dir(
        dir,
        &Opts {
            plants: vec!["cartpole", "acrobot"],
            greedy: true,
            paper: false,
            also_greedy: false,
        },
    );
    let summary = write_report(dir).unwrap();
    // summary.md + 2 plants × 5 figures × 2 formats + the normalised profile × 2.
    assert_eq!(summary.files.len(), 23, "{:?}", summary.files);
    check_png(&dir.join("report/normalized_profile.png"));
    for plant in ["cartpole", "acrobot"] {
        check_png(&dir.join(format!("report/learning_curves_{plant}.png")));
        check_svg(&dir.join(format!("report/efficiency_{plant}.svg")));
    }
    let md = std::fs::read_to_string(dir.join("report/summary.md")).unwrap();
    assert!(md.contains("## Plant `cartpole`") && md.contains("## Plant `acrobot`"));
    assert!(!md.contains("**sampled**") && md.contains("**deterministic** actions"));
    assert!(
        !md.contains("Paper"),
        "no paper columns outside the paper's study"
    );
    // Across plants: 2 plants × 5 seeds of success rate; MLP is 90% everywhere.
    let agg = &md[md.find("## Across plants").unwrap()..];
    let mlp = agg.lines().find(|l| l.starts_with("| `mlp-64`")).unwrap();
    assert!(
        mlp.contains("| 2 | 10 | 90.0 ± 0.0 | 90.0 [90.0, 90.0] |"),
        "{mlp}"
    );
}

#[test]
fn missing_summary_csv_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    synthetic_dir(dir, &paper_opts());
    std::fs::remove_file(dir.join("summary.csv")).unwrap();
    let err = format!("{:#}", write_report(dir).unwrap_err());
    assert!(err.contains("summary.csv"), "{err}");
    assert!(err.contains(&dir.display().to_string()), "{err}");
}

#[test]
fn other_bad_inputs_name_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let err = format!("{:#}", write_report(&dir.join("nope")).unwrap_err());
    assert!(
        err.contains("nope") && err.contains("does not exist"),
        "{err}"
    );

    synthetic_dir(dir, &paper_opts());
    std::fs::remove_file(dir.join("cells/cartpole__vqc-paper__s3__n0/reward_log.csv")).unwrap();
    let err = format!("{:#}", write_report(dir).unwrap_err());
    assert!(
        err.contains("cartpole__vqc-paper__s3__n0/reward_log.csv"),
        "{err}"
    );

    let csv = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    let csv = csv.replacen("success_rate", "succ", 1);
    std::fs::write(dir.join("summary.csv"), csv).unwrap();
    let err = format!("{:#}", write_report(dir).unwrap_err());
    assert!(
        err.contains("summary.csv") && err.contains("success_rate"),
        "{err}"
    );

    std::fs::write(dir.join("matrix.json"), "{").unwrap();
    let err = format!("{:#}", write_report(dir).unwrap_err());
    assert!(err.contains("matrix.json"), "{err}");
}

#[test]
fn damaged_rows_name_the_file_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    synthetic_dir(dir, &paper_opts());
    let csv = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    let mut lines: Vec<&str> = csv.lines().collect();
    let bad = lines[3].replacen(",false,", ",false,n/a-", 1);
    lines[3] = &bad;
    std::fs::write(dir.join("summary.csv"), lines.join("\n") + "\n").unwrap();
    let err = format!("{:#}", write_report(dir).unwrap_err());
    assert!(
        err.contains("summary.csv:4") && err.contains("`mean_return`"),
        "{err}"
    );

    synthetic_dir(dir, &paper_opts());
    let log = dir.join("cells/cartpole__mlp-64__s2__n0/reward_log.csv");
    let text = std::fs::read_to_string(&log).unwrap();
    std::fs::write(&log, text.replacen("\n1,", "\n1,oops", 1)).unwrap();
    let err = format!("{:#}", write_report(dir).unwrap_err());
    assert!(
        err.contains("cartpole__mlp-64__s2__n0/reward_log.csv:3") && err.contains("`return`"),
        "{err}"
    );
}

#[test]
fn missing_timing_is_not_fatal() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    synthetic_dir(dir, &paper_opts());
    for s in 0..5 {
        std::fs::remove_file(dir.join(format!("cells/cartpole__vqc-paper__s{s}__n0/timing.json")))
            .unwrap();
    }
    write_report(dir).unwrap();
    let md = std::fs::read_to_string(dir.join("report/summary.md")).unwrap();
    let eff = table(&md, "### Efficiency");
    let vqc = eff
        .lines()
        .find(|l| l.starts_with("| `vqc-paper`"))
        .unwrap();
    assert!(vqc.contains("| n/a |"), "{vqc}");
}

/// Today's files: greedy beside sampled, the parameter split, efficiency at
/// equal work, the probability of improvement and the performance profiles,
/// each with numbers worked out by hand from the synthetic data.
#[test]
fn report_compares_agents_and_splits_parameters() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    synthetic_dir(
        dir,
        &Opts {
            also_greedy: true,
            ..paper_opts()
        },
    );
    write_report(dir).unwrap();
    let md = std::fs::read_to_string(dir.join("report/summary.md")).unwrap();

    // Table I: sampled as before, greedy beside it (+5, capped at 500:
    // 485, 495, 500, 500, 500 → 496.0 ± 6.5).
    let t1 = table(&md, "### Table I");
    assert!(t1.contains("Greedy return"), "{t1}");
    let mlp = t1.lines().find(|l| l.starts_with("| `mlp-64`")).unwrap();
    assert!(mlp.contains("| 492.8 ± 8.2 |"), "{mlp}");
    assert!(mlp.contains("| 496.0 ± 6.5 |"), "{mlp}");
    let t2 = table(&md, "### Table II");
    assert!(t2.contains("`vqc-paper` greedy"), "{t2}");

    // Parameters: policy | critic | total.
    let eff = table(&md, "### Efficiency — parameters");
    let mlp = eff.lines().find(|l| l.starts_with("| `mlp-64`")).unwrap();
    assert!(mlp.contains("| 4,610 | 4,545 | 9,155 |"), "{mlp}");
    let vqc = eff
        .lines()
        .find(|l| l.starts_with("| `vqc-paper`"))
        .unwrap();
    assert!(vqc.contains("| 36 | 0 | 36 |"), "{vqc}");

    // Equal work: 2.5 µs/step = 2.50 ms per 1,000 steps; ms per update =
    // train seconds (10…14) / 150 updates → 80.0 ± 10.5; the VQC's returns
    // (9…21) never reach 195; its hardware estimate is, per seed with
    // steps = 1000·(seed+1): steps·73 executions × 1,000 shots × 250 µs
    // + (steps + 150) × 0.1 s, mean 55,065 s = 15.3 h.
    let work = table(&md, "### Efficiency at equal work");
    assert!(work.contains("estimate, not a measurement"), "{work}");
    let mlp = work.lines().find(|l| l.starts_with("| `mlp-64`")).unwrap();
    assert!(mlp.contains("| 2.50 ± 0.00 | 80.0 ± 10.5 |"), "{mlp}");
    assert!(mlp.contains("(5/5 seeds)"), "{mlp}");
    let vqc = work
        .lines()
        .find(|l| l.starts_with("| `vqc-paper`"))
        .unwrap();
    assert!(vqc.contains("| never | never |"), "{vqc}");
    assert!(vqc.contains("| 36 | 3,000 | 219,000 | ≈ 15.3 h |"), "{vqc}");

    // Every MLP seed beats every VQC seed: P = 1 with a point interval.
    let poi = table(&md, "### Probability of improvement");
    let row = poi
        .lines()
        .find(|l| l.starts_with("| `mlp-64` | `vqc-paper`"))
        .unwrap();
    assert!(row.contains("| 1.00 | [1.00, 1.00] |"), "{row}");

    // Profiles (CartPole's τ grid, the last two 475 and 500): every MLP run
    // (480…500) and episode (ret − 4.5 … ret + 4.5, capped at 500; seed 0's
    // lowest is 475.5) is ≥ 475; ≥ 500: one run of five, and 9 of the 50
    // episodes (seed 3's e = 6…9, seed 4's e = 5…9) → 0.20 / 0.18.
    let prof = table(&md, "### Performance profiles");
    assert!(
        prof.contains("τ = 195") && prof.contains("τ = 475"),
        "{prof}"
    );
    let mlp = prof.lines().find(|l| l.starts_with("| `mlp-64`")).unwrap();
    assert!(mlp.ends_with("| 1.00 / 1.00 | 0.20 / 0.18 |"), "{mlp}");
    let vqc = prof
        .lines()
        .find(|l| l.starts_with("| `vqc-paper`"))
        .unwrap();
    assert!(vqc.ends_with("| 0.00 / 0.00 |"), "{vqc}");
}
