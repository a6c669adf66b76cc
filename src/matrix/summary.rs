//! `summary.csv` (rebuilt from the finished cells) and the compact text table
//! printed at the end of a run.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use super::Matrix;
use super::store::{cell_complete, cell_dir};
use crate::io::fmt_f64;
use crate::plant::spec;
use crate::results::{self, EvalRow, RewardLogRow, SummaryCell, SummaryRow, TrainTotals};
use crate::train::RunConfig;

/// Rebuilds `summary.csv` (one row per cell × σ, declared cell order) from the
/// cells present in `out`. Returns the number of cells it found.
pub fn write_summary(m: &Matrix, out: &Path) -> anyhow::Result<usize> {
    let mut rows = Vec::new();
    let mut n = 0;
    for c in m.cells()? {
        if !cell_complete(out, &c.key) {
            continue;
        }
        n += 1;
        let dir = cell_dir(out, &c.key);
        let cfg: RunConfig = results::read_json(&dir.join(results::CONFIG))?;
        let log: Vec<RewardLogRow> = results::read_csv(&dir.join(results::REWARD_LOG))?;
        let returns: Vec<f64> = log.iter().map(|r| r.ret).collect();
        let tail = &returns[returns.len().saturating_sub(100)..];
        let last100 = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
        let evals: Vec<EvalRow> = results::read_csv(&dir.join(results::EVAL))?;
        let train = TrainTotals {
            num_params: cfg.num_params,
            baseline_params: cfg.baseline_params,
            train_episodes: log.len(),
            train_env_steps: log.last().map_or(0, |r| r.env_steps),
            train_last100_mean: last100,
        };
        for eval in evals {
            rows.push(SummaryRow {
                cell: SummaryCell {
                    key: c.key.clone(),
                    plant: c.plant.clone(),
                    agent: c.agent.clone(),
                    seed: c.seed,
                    train_noise: c.train_noise,
                },
                eval,
                train: train.clone(),
            });
        }
    }
    results::write_csv(&out.join(results::SUMMARY), &rows)?;
    Ok(n)
}

/// A compact human-readable table of mean evaluation return per agent × σ (mean ± std across seeds).
pub fn text_summary(m: &Matrix, out: &Path) -> anyhow::Result<String> {
    let rows: Vec<SummaryRow> = results::read_csv(&out.join(results::SUMMARY))?;
    // Keyed by σ as written, so the lookup below matches exactly what is in the file.
    let mut by: BTreeMap<(String, String, String), Vec<f64>> = BTreeMap::new();
    // Each agent's primary action mode and the main hardware level;
    // `also_greedy` rows and the other levels are in the report.
    for r in rows.into_iter().filter(|r| {
        r.eval.greedy == m.greedy_of(&r.cell.agent)
            && m.is_main_level(&r.eval.gate_noise)
            && r.eval.challenge.is_empty()
    }) {
        by.entry((r.cell.plant, r.cell.agent, fmt_f64(r.eval.sigma)))
            .or_default()
            .push(r.eval.mean_return);
    }
    let mut s = String::new();
    for p in &m.plants {
        let pname = spec::resolve(p)?.name().to_string();
        let _ = writeln!(
            s,
            "{pname}: mean evaluation return ± sample std across seeds (M = {}; actions per agent)",
            m.eval_episodes
        );
        // The agent column fits the longest name, so columns line up.
        let w = m
            .agent_order
            .iter()
            .map(|a| a.chars().count())
            .max()
            .unwrap_or(0)
            .max(18);
        let _ = write!(s, "  {:<w$} {:<13}", "agent", "actions");
        for sg in &m.eval_noise {
            let _ = write!(s, " {:>16}", format!("σ={sg}"));
        }
        s.push('\n');
        for a in &m.agent_order {
            let _ = write!(s, "  {a:<w$} {:<13}", m.action_mode(a).label());
            for sg in &m.eval_noise {
                match by.get(&(pname.clone(), a.clone(), fmt_f64(*sg))) {
                    Some(v) => {
                        let (mu, sd) = (
                            crate::report::stats::mean(v),
                            crate::report::stats::sample_std(v).unwrap_or(0.0),
                        );
                        let _ = write!(s, " {:>16}", format!("{mu:.1} ± {sd:.1}"));
                    }
                    None => {
                        let _ = write!(s, " {:>16}", "—");
                    }
                }
            }
            s.push('\n');
        }
    }
    Ok(s)
}
