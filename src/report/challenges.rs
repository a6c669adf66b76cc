//! The challenge study of a matrix with `levels`, `[[sweeps]]` or
//! `[[challenges]]`: per plant, every agent's evaluation return and
//! constraint-violation rate under each challenge (a table), and return vs
//! the swept parameter for each perturbation sweep (the `robustness` figure).

use std::fmt::Write as _;

use super::Study;
use super::hardware::SeedStat;
use crate::results::SummaryRow;

/// One agent under one challenge: return across seeds and mean violation rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChallengeStat {
    /// Mean ± std across seeds of the per-seed mean return.
    pub ret: SeedStat,
    /// Mean across seeds of the violation rate (violating steps / steps).
    pub violation_rate: f64,
    /// Mean across seeds of the fraction of episodes with a violation.
    pub episodes_with_violation: f64,
}

/// One perturbation sweep on one plant.
#[derive(Debug, Clone)]
pub struct SweepCurve {
    /// The sweep's name.
    pub name: String,
    /// The parameter path.
    pub param: String,
    /// Swept values, ascending.
    pub values: Vec<f64>,
    /// Per agent: its statistic at each value.
    pub agents: Vec<(String, Vec<Option<ChallengeStat>>)>,
}

/// One plant's challenge results.
#[derive(Debug, Clone)]
pub struct ChallengePlant {
    /// Plant name.
    pub plant: String,
    /// Challenge labels that are not sweep points, in the matrix's order.
    pub labels: Vec<String>,
    /// Per agent: its statistic under each label.
    pub agents: Vec<(String, Vec<Option<ChallengeStat>>)>,
    /// Its perturbation sweeps.
    pub sweeps: Vec<SweepCurve>,
}

fn stat(rows: &[&SummaryRow], agent: &str, label: &str) -> Option<ChallengeStat> {
    let mine: Vec<&&SummaryRow> = rows
        .iter()
        .filter(|r| r.cell.agent == agent && r.eval.challenge == label)
        .collect();
    let ret = SeedStat::of(&mine.iter().map(|r| r.eval.mean_return).collect::<Vec<_>>())?;
    let n = mine.len() as f64;
    Some(ChallengeStat {
        ret,
        violation_rate: mine.iter().map(|r| r.eval.violation_rate).sum::<f64>() / n,
        episodes_with_violation: mine
            .iter()
            .map(|r| r.eval.episodes_with_violation as f64 / r.eval.episodes.max(1) as f64)
            .sum::<f64>()
            / n,
    })
}

/// The challenge study of every plant that has challenge rows.
pub fn challenge_plants(study: &Study) -> Vec<ChallengePlant> {
    let m = &study.meta;
    let mut out = Vec::new();
    for plant in &study.plants {
        let rows: Vec<&SummaryRow> = study
            .challenges
            .iter()
            .filter(|r| r.cell.plant == plant.name && r.eval.greedy == m.greedy_of(&r.cell.agent))
            .collect();
        if rows.is_empty() {
            continue;
        }
        let mine: Vec<_> = m
            .challenges
            .iter()
            .filter(|c| c.applies_to(&plant.name))
            .collect();
        let labels: Vec<String> = mine
            .iter()
            .filter(|c| c.sweep.is_none())
            .map(|c| c.label.clone())
            .collect();
        let agents_of = |labels: &[String]| -> Vec<(String, Vec<Option<ChallengeStat>>)> {
            m.agent_order
                .iter()
                .map(|a| {
                    (
                        a.clone(),
                        labels.iter().map(|l| stat(&rows, a, l)).collect::<Vec<_>>(),
                    )
                })
                .filter(|(_, v)| v.iter().any(Option::is_some))
                .collect()
        };
        let mut sweeps: Vec<SweepCurve> = Vec::new();
        for c in &mine {
            let Some(sp) = &c.sweep else { continue };
            if sweeps.iter().any(|s| s.name == sp.name) {
                continue;
            }
            let mut points: Vec<(f64, String)> = mine
                .iter()
                .filter_map(|o| {
                    o.sweep
                        .as_ref()
                        .filter(|p| p.name == sp.name)
                        .map(|p| (p.value, o.label.clone()))
                })
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            let point_labels: Vec<String> = points.iter().map(|p| p.1.clone()).collect();
            sweeps.push(SweepCurve {
                name: sp.name.clone(),
                param: sp.param.clone(),
                values: points.iter().map(|p| p.0).collect(),
                agents: agents_of(&point_labels),
            });
        }
        out.push(ChallengePlant {
            plant: plant.name.clone(),
            agents: agents_of(&labels),
            labels,
            sweeps,
        });
    }
    out
}

fn cell_text(s: &Option<ChallengeStat>) -> String {
    match s {
        Some(s) => format!(
            "{:.1} ± {:.1} ({:.1}% / {:.0}%)",
            s.ret.mean,
            s.ret.std,
            100.0 * s.violation_rate,
            100.0 * s.episodes_with_violation
        ),
        None => "—".into(),
    }
}

/// A Markdown table: one row per agent (with its action mode), one column per heading.
fn table(
    s: &mut String,
    study: &Study,
    heads: &[String],
    agents: &[(String, Vec<Option<ChallengeStat>>)],
) {
    let _ = writeln!(s, "| agent | actions | {} |", heads.join(" | "));
    let _ = writeln!(s, "|---|---|{}", "---|".repeat(heads.len()));
    for (a, v) in agents {
        let cells: Vec<String> = v.iter().map(cell_text).collect();
        let mode = study.meta.action_mode(a).label();
        let _ = writeln!(s, "| {a} | {mode} | {} |", cells.join(" | "));
    }
    s.push('\n');
}

/// The declared value of a perturbation parameter of `m` (1 for factors).
pub fn declared(m: &crate::plant::model::PlantModel, param: &str) -> Option<f64> {
    let t = crate::plant::perturb::resolve(m, param, 0).ok()?;
    Some(crate::plant::perturb::nominal(m, t))
}

/// The file stem of the robustness figure of `sweep` on `plant`.
pub fn robustness_stem(plant: &str, sweep: &str) -> String {
    let safe = |t: &str| -> String {
        t.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    };
    format!("robustness_{}_{}", safe(plant), safe(sweep))
}

/// The `summary.md` section (empty without challenge rows).
pub fn section(plants: &[ChallengePlant], study: &Study) -> String {
    if plants.is_empty() {
        return String::new();
    }
    let m = &study.meta;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n## Challenges: difficulty levels, faults, disturbances and model mismatch\n"
    );
    let _ = writeln!(
        s,
        "Each cell's policy evaluated under every challenge at σ = {}, M = {} episodes ({}), on the same episode seeds as the main evaluation. Entries: mean return ± sample std across seeds (constraint-violating steps / episodes with a violation, mean across seeds). `none` is the plant as declared.\n",
        m.eval_noise[0],
        m.eval_episodes,
        match study.actions() {
            Some(a) => format!("{} actions", a.label()),
            None => "actions per agent in the tables".into(),
        }
    );
    for p in plants {
        if !p.labels.is_empty() {
            let _ = writeln!(s, "### {}\n", p.plant);
            table(&mut s, study, &p.labels, &p.agents);
        }
        for sw in &p.sweeps {
            let _ = writeln!(
                s,
                "### {}: return vs `{}` (sweep `{}`)\n",
                p.plant, sw.param, sw.name
            );
            let stem = robustness_stem(&p.plant, &sw.name);
            let _ = writeln!(s, "![robustness]({stem}.png)\n");
            let heads: Vec<String> = sw.values.iter().map(|v| v.to_string()).collect();
            table(&mut s, study, &heads, &sw.agents);
        }
    }
    s
}
