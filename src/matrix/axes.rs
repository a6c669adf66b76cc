//! Every axis of a matrix file lists each value once: plants, agents, seeds,
//! training and evaluation σ, levels, sweep names and values, challenge names
//! and hardware-noise levels. A repeated value would evaluate one condition
//! twice under one label (two conflicting `eval.csv` rows for one σ) or give
//! two cells one key, so it is refused when the file is read, naming the
//! field, the value and its positions.

use super::MatrixSection;
use super::challenge::SweepSpec;
use crate::plant::PlantSpec;

/// The first pair of entries of `xs` that `same` calls equal, as 1-based positions.
fn duplicate<T>(xs: &[T], same: impl Fn(&T, &T) -> bool) -> Option<(usize, usize)> {
    (0..xs.len()).find_map(|j| {
        (0..j)
            .find(|&i| same(&xs[i], &xs[j]))
            .map(|i| (i + 1, j + 1))
    })
}

/// Every axis of a matrix file lists each value once: a repeated value would
/// evaluate the same condition twice under one label (two conflicting rows
/// for one σ) or name two cells alike. The error names the field and the value.
pub(super) fn check_distinct(
    m: &MatrixSection,
    sweeps: &[SweepSpec],
    challenges: &[toml::Table],
    agents: &[toml::Table],
) -> Result<(), String> {
    let twice = |field: &str, value: &dyn std::fmt::Display, (i, j): (usize, usize)| {
        format!(
            "`{field}` lists {value} twice (entries {i} and {j}); each value of an axis must be listed once"
        )
    };
    if let Some(d) = duplicate(&m.plants, |a, b| a == b) {
        return Err(twice(
            "matrix.plants",
            &format!("`{}`", m.plants[d.0 - 1]),
            d,
        ));
    }
    if let Some(d) = duplicate(&m.agents, |a, b| a == b) {
        return Err(twice(
            "matrix.agents",
            &format!("`{}`", m.agents[d.0 - 1]),
            d,
        ));
    }
    if let Some(d) = duplicate(&m.seeds, |a, b| a == b) {
        return Err(twice("matrix.seeds", &m.seeds[d.0 - 1], d));
    }
    // σ compared as numbers: 0.1 and 0.10 (and 0.0 and -0.0) are one level.
    for (field, list) in [
        ("matrix.train_noise", &m.train_noise),
        ("matrix.eval_noise", &m.eval_noise),
    ] {
        if let Some(d) = duplicate(list, |a, b| a == b) {
            return Err(twice(field, &format!("σ = {:?}", list[d.0 - 1]), d));
        }
    }
    if let Some(d) = duplicate(&m.levels, |a, b| a == b) {
        return Err(twice(
            "matrix.levels",
            &format!("`{}`", m.levels[d.0 - 1]),
            d,
        ));
    }
    if let Some(d) = duplicate(&m.eval_gate_noise, |a, b| a == b) {
        return Err(twice(
            "matrix.eval_gate_noise",
            &m.eval_gate_noise[d.0 - 1],
            d,
        ));
    }
    let names: Vec<&str> = sweeps.iter().map(|s| s.name.as_str()).collect();
    if let Some(d) = duplicate(&names, |a, b| a == b) {
        return Err(format!(
            "`sweeps[{}]` and `sweeps[{}]` are both named `{}`; a sweep's name labels its results and its figure",
            d.0 - 1,
            d.1 - 1,
            names[d.0 - 1]
        ));
    }
    for (k, s) in sweeps.iter().enumerate() {
        if let Some((i, j)) = duplicate(&s.plants, |a, b| a == b) {
            return Err(format!(
                "`sweeps[{k}].plants` (`{}`) lists `{}` twice (entries {i} and {j})",
                s.name,
                s.plants[i - 1]
            ));
        }
        if let Some((i, j)) = duplicate(&s.values, |a, b| a == b) {
            return Err(format!(
                "`sweeps[{k}].values` (`{}`) lists {:?} twice (entries {i} and {j}); each value of an axis must be listed once",
                s.name,
                s.values[i - 1]
            ));
        }
    }
    // Names of [[challenges]] (a missing or non-string name is refused
    // where the table is resolved) and of [[agents]] beside `matrix.agents`.
    let named = |tables: &[toml::Table]| -> Vec<Option<String>> {
        tables
            .iter()
            .map(|t| t.get("name").and_then(|v| v.as_str()).map(String::from))
            .collect()
    };
    let challenge_names = named(challenges);
    if let Some(d) = duplicate(&challenge_names, |a, b| a.is_some() && a == b) {
        return Err(format!(
            "`challenges[{}]` and `challenges[{}]` are both named `{}`; each challenge needs its own name (its label in the results)",
            d.0 - 1,
            d.1 - 1,
            challenge_names[d.0 - 1].as_deref().unwrap_or_default()
        ));
    }
    for (k, t) in challenges.iter().enumerate() {
        let Some(plants) = t.get("plants").and_then(|v| v.as_array()) else {
            continue;
        };
        if let Some((i, j)) = duplicate(plants, |a, b| a == b) {
            return Err(format!(
                "`challenges[{k}].plants` lists {} twice (entries {i} and {j})",
                plants[i - 1]
            ));
        }
    }
    let agents: Vec<Option<String>> = m
        .agents
        .iter()
        .cloned()
        .map(Some)
        .chain(named(agents))
        .collect();
    if let Some((i, j)) = duplicate(&agents, |a, b| a.is_some() && a == b) {
        let at = |k: usize| {
            if k <= m.agents.len() {
                format!("`matrix.agents` entry {k}")
            } else {
                format!("`agents[{}]`", k - m.agents.len() - 1)
            }
        };
        return Err(format!(
            "agent `{}` is declared twice ({} and {}); each agent needs its own name",
            agents[i - 1].as_deref().unwrap_or_default(),
            at(i),
            at(j)
        ));
    }
    Ok(())
}

/// Two `matrix.plants` entries spelt differently (a name and a file path) that
/// are the same plant would give two cells one key.
pub(super) fn check_distinct_plants(entries: &[String], specs: &[PlantSpec]) -> Result<(), String> {
    let names: Vec<&str> = specs.iter().map(|s| s.name()).collect();
    match duplicate(&names, |a, b| a == b) {
        Some((i, j)) => Err(format!(
            "`matrix.plants`: entries {i} and {j} (`{}` and `{}`) are both the plant `{}`; list each plant once",
            entries[i - 1],
            entries[j - 1],
            names[i - 1]
        )),
        None => Ok(()),
    }
}
