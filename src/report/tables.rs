//! The Markdown tables of `summary.md`: the paper's Table I (return at σ = 0),
//! Table II (return vs σ), the efficiency table, and — with several plants —
//! an across-plant aggregate.
//!
//! Every across-seed number is "mean ± std" (sample std of the per-seed means)
//! and "IQM [95% CI]" (see [`super::stats`]). Every table states the
//! evaluation protocol: sampled or greedy actions, and M.

use std::fmt::Write as _;

use super::format::fmt_sigma;
pub use super::format::{fmt_iqm, fmt_pm, fmt_thousands, sig_decimals};
pub use super::markdown::{summary_markdown, terminal_summary};
use super::stats::{self, Bootstrap, SeedSummary};
use super::{PaperReference, PlantResults, Series, Study, Timing, paper_agents};
use crate::results::EvalRow;

/// Bootstrap settings of every table: 2,000 resamples, 95%, the matrix seed.
fn bootstrap(study: &Study) -> Bootstrap {
    Bootstrap {
        resamples: 2000,
        confidence: 0.95,
        seed: study.meta.seed,
    }
}

/// The per-seed values of `f` over a series' cells that have a row at σ.
pub(super) fn per_seed(series: &Series, sigma: f64, f: impl Fn(&EvalRow) -> f64) -> Vec<f64> {
    series
        .cells
        .iter()
        .filter_map(|c| c.at_sigma(sigma).map(&f))
        .collect()
}

pub(super) fn summarize_one(study: &Study, values: &[f64], stream: &str) -> SeedSummary {
    stats::summarize(&[values], &bootstrap(study), stream)
}

/// The σ Table I uses: 0 if evaluated, else the smallest σ.
pub(super) fn table1_sigma(study: &Study) -> f64 {
    study
        .sigmas
        .iter()
        .copied()
        .find(|s| s.abs() < 1e-9)
        .or_else(|| study.sigmas.first().copied())
        .unwrap_or(0.0)
}

fn seeds_text(series: &Series) -> String {
    let seeds: Vec<u64> = series.cells.iter().map(|c| c.seed).collect();
    let contiguous = seeds.windows(2).all(|w| w[1] == w[0] + 1);
    if seeds.len() > 2 && contiguous {
        format!("{} ({}–{})", seeds.len(), seeds[0], seeds[seeds.len() - 1])
    } else {
        let list: Vec<String> = seeds.iter().map(|s| s.to_string()).collect();
        format!("{} ({})", seeds.len(), list.join(", "))
    }
}

pub(super) fn row(cells: &[String]) -> String {
    format!("| {} |\n", cells.join(" | "))
}

/// A header row and its rule: the first `text_cols` columns left-aligned, numbers right-aligned.
pub(super) fn header(cols: &[String], text_cols: usize) -> String {
    let mut s = row(cols);
    let rule: Vec<String> = (0..cols.len())
        .map(|i| {
            if i < text_cols {
                ":--".into()
            } else {
                "--:".into()
            }
        })
        .collect();
    s.push_str(&row(&rule));
    s
}

fn protocol_line(study: &Study, plant: &PlantResults) -> String {
    let n: Vec<usize> = plant.series.iter().map(|s| s.cells.len()).collect();
    let seeds = if n.iter().all(|&k| k == n[0]) {
        format!("n = {} training seeds per agent", n[0])
    } else {
        "seeds per agent in the Seeds column".into()
    };
    format!("*Evaluation: {}; {seeds}.*\n", study.protocol())
}

/// Table I: evaluation return at σ = 0 per agent.
pub(super) fn table1(
    study: &Study,
    plant: &PlantResults,
    paper: Option<&PaperReference>,
) -> String {
    let sigma = table1_sigma(study);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### Table I — evaluation return at σ = {} (paper Table I)\n",
        fmt_sigma(sigma)
    );
    s.push_str(&protocol_line(study, plant));
    s.push_str(&format!(
        "*Terminal variance: the std of each seed's last {TERMINAL_EPISODES} training returns, mean ± std across seeds (the paper's smoothness-of-convergence measure).*\n"
    ));
    s.push('\n');
    let refs = paper_agents(paper, plant);
    let mut cols: Vec<String> = [
        "Agent",
        "Architecture",
        "Actions",
        "Seeds",
        "Return, mean ± std across seeds",
        "Return, IQM [95% CI]",
        "Return, all n·M episodes (mean ± std)",
        "Success rate, %",
        "Episode length",
        "Terminal variance",
    ]
    .map(String::from)
    .to_vec();
    let greedy = study.has_greedy_column();
    if greedy {
        cols.push("Greedy return, mean ± std across seeds".into());
        cols.push("Greedy success rate, %".into());
    }
    if let Some(p) = paper.filter(|_| refs.iter().any(|r| r.is_some())) {
        cols.push(format!("Paper ({} episodes)", p.eval_episodes));
    }
    s.push_str(&header(&cols, 4));
    for (se, pref) in plant.series.iter().zip(&refs) {
        let key = format!("table1/{}/{}/{}", plant.name, se.label, fmt_sigma(sigma));
        let ret = summarize_one(study, &per_seed(se, sigma, |r| r.mean_return), &key);
        let succ = per_seed(se, sigma, |r| 100.0 * r.success_rate);
        let len = per_seed(se, sigma, |r| r.mean_length);
        let pooled: Vec<(usize, f64, f64)> = se
            .cells
            .iter()
            .filter_map(|c| c.at_sigma(sigma))
            .map(|r| (r.episodes, r.mean_return, r.std_return))
            .collect();
        let (pm, ps) = stats::pooled_mean_std(&pooled);
        let mut cells = vec![
            format!("`{}`", se.label),
            se.arch.clone(),
            se.actions.label().to_string(),
            seeds_text(se),
            fmt_pm(ret.mean, ret.std, 1),
            fmt_iqm(ret.iqm, ret.iqm_ci, 1),
            fmt_pm(pm, Some(ps), 1),
            fmt_pm(stats::mean(&succ), stats::sample_std(&succ), 1),
            fmt_pm(stats::mean(&len), stats::sample_std(&len), 1),
            terminal_variance(se),
        ];
        if greedy {
            let g = greedy_per_seed(se, sigma, |r| r.mean_return);
            let gs = greedy_per_seed(se, sigma, |r| 100.0 * r.success_rate);
            cells.push(fmt_pm_or_dash(&g));
            cells.push(fmt_pm_or_dash(&gs));
        }
        if cols.len() > cells.len() {
            cells.push(match pref {
                Some(a) => format!(
                    "{}: {}",
                    a.label,
                    fmt_pm(a.table1.mean, Some(a.table1.std), 1)
                ),
                None => "–".into(),
            });
        }
        s.push_str(&row(&cells));
    }
    s
}

/// The per-seed values of `f` over a series' `also_greedy` rows at σ.
pub(super) fn greedy_per_seed(
    series: &Series,
    sigma: f64,
    f: impl Fn(&EvalRow) -> f64,
) -> Vec<f64> {
    series
        .cells
        .iter()
        .filter_map(|c| c.greedy_at_sigma(sigma).map(&f))
        .collect()
}

/// mean ± sample std to one decimal, `–` without values.
fn fmt_pm_or_dash(v: &[f64]) -> String {
    if v.is_empty() {
        "–".into()
    } else {
        fmt_pm(stats::mean(v), stats::sample_std(v), 1)
    }
}

/// Episodes at the end of training whose spread is the paper's "terminal
/// variance" (its smoothness-of-convergence measure).
pub const TERMINAL_EPISODES: usize = 100;

/// Terminal variance: per seed, the std of the last [`TERMINAL_EPISODES`]
/// training returns (all of them if fewer), then mean ± std across seeds;
/// `–` for an agent that was not trained here.
fn terminal_variance(se: &Series) -> String {
    let per_seed: Vec<f64> = se
        .cells
        .iter()
        .filter(|c| c.train_returns.len() >= 2)
        .map(|c| {
            let tail = &c.train_returns[c.train_returns.len().saturating_sub(TERMINAL_EPISODES)..];
            stats::sample_std(tail).unwrap_or(0.0)
        })
        .collect();
    if per_seed.is_empty() {
        return "–".into();
    }
    fmt_pm(stats::mean(&per_seed), stats::sample_std(&per_seed), 1)
}

/// Table II: return vs σ, rows σ, columns agents.
pub(super) fn table2(
    study: &Study,
    plant: &PlantResults,
    paper: Option<&PaperReference>,
) -> String {
    let mut s = String::new();
    s.push_str("### Table II — evaluation return vs observation noise σ (paper Table II)\n\n");
    s.push_str(&protocol_line(study, plant));
    s.push_str(
        "*Each agent: mean ± std across seeds of the per-seed mean return, then IQM [95% CI].*\n\n",
    );
    let refs = paper_agents(paper, plant);
    let greedy = study.has_greedy_column();
    let mut cols = vec!["σ".to_string()];
    for (se, r) in plant.series.iter().zip(&refs) {
        cols.push(format!("`{}` mean ± std", se.label));
        cols.push(format!("`{}` IQM [95% CI]", se.label));
        if greedy {
            cols.push(format!("`{}` greedy", se.label));
        }
        if let Some(a) = r {
            cols.push(format!("Paper {}", a.label));
        }
    }
    s.push_str(&header(&cols, 1));
    for &sigma in &study.sigmas {
        let mut cells = vec![format!("{sigma:.2}")];
        for (se, r) in plant.series.iter().zip(&refs) {
            let vals = per_seed(se, sigma, |r| r.mean_return);
            if vals.is_empty() {
                cells.push("–".into());
                cells.push("–".into());
            } else {
                let key = format!("table2/{}/{}/{}", plant.name, se.label, fmt_sigma(sigma));
                let sm = summarize_one(study, &vals, &key);
                cells.push(fmt_pm(sm.mean, sm.std, 1));
                cells.push(fmt_iqm(sm.iqm, sm.iqm_ci, 1));
            }
            if greedy {
                cells.push(fmt_pm_or_dash(&greedy_per_seed(se, sigma, |r| {
                    r.mean_return
                })));
            }
            if let Some(a) = r {
                cells.push(match a.at_sigma(sigma) {
                    Some(p) => fmt_pm(p.mean, Some(p.std), 1),
                    None => "–".into(),
                });
            }
        }
        s.push_str(&row(&cells));
    }
    s
}

fn timing_values(se: &Series, f: impl Fn(&Timing) -> Option<f64>) -> Vec<f64> {
    se.cells
        .iter()
        .filter_map(|c| c.timing.as_ref().and_then(&f))
        .collect()
}

/// Wall-clock values across seeds, mean ± std to 3 significant digits; `n/a` without timing.json.
fn fmt_timing(v: &[f64]) -> String {
    if v.is_empty() {
        "n/a".into()
    } else {
        let m = stats::mean(v);
        fmt_pm(m, stats::sample_std(v), sig_decimals(m))
    }
}

/// `4,610`, or `4,547–4,868` when seeds differ (plants of several sizes).
fn count_range(mut v: Vec<usize>) -> String {
    v.sort_unstable();
    v.dedup();
    match v.as_slice() {
        [p] => fmt_thousands(*p as f64),
        [lo, .., hi] => format!(
            "{}–{}",
            fmt_thousands(*lo as f64),
            fmt_thousands(*hi as f64)
        ),
        [] => "–".into(),
    }
}

/// The efficiency table (paper Fig. 5 in numbers).
pub(super) fn efficiency(
    study: &Study,
    plant: &PlantResults,
    paper: Option<&PaperReference>,
) -> String {
    let mut s = String::new();
    s.push_str("### Efficiency — parameters, training cost (paper Fig. 5)\n\n");
    s.push_str(&protocol_line(study, plant));
    s.push_str(
        "*Trained parameters: the policy's (what acts), the baseline's (a learned value critic \
         V(s) for `baseline = \"value\"`, named `+critic`; 0 for the batch-mean baseline, which \
         trains nothing) and their total — everything the run's optimisers update. The paper \
         counts the policy only. Wall-clock times come from each cell's timing.json (this \
         machine; cells may share cores when the matrix runs with --jobs > 1) and include the \
         environment, the sampling and any critic; training steps vary with episode length, \
         so an agent that balances longer takes more steps.*\n\n",
    );
    let refs = paper_agents(paper, plant);
    let mut cols: Vec<String> = [
        "Agent",
        "Architecture",
        "Trained parameters: policy",
        "baseline/critic",
        "total",
        "Training episodes",
        "Training time, s (mean ± std)",
        "Training env steps (mean ± std)",
        "µs per env step (mean ± std)",
        "Evaluation time, s (mean ± std)",
    ]
    .map(String::from)
    .to_vec();
    let with_paper = refs.iter().any(|r| r.is_some());
    if with_paper {
        cols.push("Paper parameters".into());
        cols.push("Paper training time, s".into());
    }
    s.push_str(&header(&cols, 2));
    for (se, r) in plant.series.iter().zip(&refs) {
        let params = count_range(se.cells.iter().map(|c| c.num_params).collect());
        let baseline = count_range(se.cells.iter().map(|c| c.baseline_params).collect());
        let total = count_range(se.cells.iter().map(|c| c.total_params()).collect());
        let mut eps: Vec<usize> = se.cells.iter().map(|c| c.train_episodes).collect();
        eps.sort_unstable();
        eps.dedup();
        let eps: Vec<String> = eps.iter().map(|e| e.to_string()).collect();
        let steps: Vec<f64> = se.cells.iter().map(|c| c.train_env_steps as f64).collect();
        let mut cells = vec![
            format!("`{}`", se.label),
            se.arch.clone(),
            params,
            baseline,
            total,
            eps.join(", "),
            fmt_timing(&timing_values(se, |t| Some(t.train_seconds))),
            format!(
                "{} ± {}",
                fmt_thousands(stats::mean(&steps)),
                stats::sample_std(&steps).map_or("–".into(), fmt_thousands)
            ),
            fmt_timing(&timing_values(se, |t| Some(t.us_per_step))),
            fmt_timing(&timing_values(se, |t| t.eval_seconds)),
        ];
        if with_paper {
            match r {
                Some(a) => {
                    let approx = if a.params_approximate { "≈ " } else { "" };
                    cells.push(format!("{approx}{}", fmt_thousands(a.params)));
                    cells.push(format!("{:.1}", a.train_seconds));
                }
                None => {
                    cells.push("–".into());
                    cells.push("–".into());
                }
            }
        }
        s.push_str(&row(&cells));
    }
    s
}

/// With several plants: success rate at σ = 0 aggregated across plants (a
/// scale-free score, so plants with different reward scales can be pooled),
/// IQM with a bootstrap stratified by plant.
pub(super) fn aggregate(study: &Study) -> Option<String> {
    if study.plants.len() < 2 {
        return None;
    }
    let sigma = table1_sigma(study);
    let mut labels: Vec<&str> = Vec::new();
    for p in &study.plants {
        for se in &p.series {
            if !labels.contains(&se.label.as_str()) {
                labels.push(&se.label);
            }
        }
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## Across plants — success rate at σ = {}\n",
        fmt_sigma(sigma)
    );
    let _ = writeln!(
        s,
        "*Evaluation: {}. Success rate (%) pools plants with different reward scales; the \
         bootstrap resamples seeds within each plant (strata = plants).*\n",
        study.protocol()
    );
    s.push_str(&header(
        &[
            "Agent",
            "Actions",
            "Plants",
            "Scores (plants × seeds)",
            "Success rate, mean ± std",
            "Success rate, IQM [95% CI]",
        ]
        .map(String::from),
        2,
    ));
    for label in labels {
        let strata: Vec<Vec<f64>> = study
            .plants
            .iter()
            .filter_map(|p| p.series.iter().find(|se| se.label == label))
            .map(|se| per_seed(se, sigma, |r| 100.0 * r.success_rate))
            .filter(|v| !v.is_empty())
            .collect();
        let refs: Vec<&[f64]> = strata.iter().map(|v| v.as_slice()).collect();
        let sm = stats::summarize(&refs, &bootstrap(study), &format!("aggregate/{label}"));
        s.push_str(&row(&[
            format!("`{label}`"),
            study.actions_of(label),
            strata.len().to_string(),
            sm.n.to_string(),
            fmt_pm(sm.mean, sm.std, 1),
            fmt_iqm(sm.iqm, sm.iqm_ci, 1),
        ]));
    }
    Some(s)
}
