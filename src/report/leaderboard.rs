//! One leaderboard across result sources: matrix result directories (the
//! suite's own agents and classical controllers) and score files of outside
//! methods (`cpsbench score --csv`, e.g. the SB3 baselines), every run scored
//! against the protocol's fixed reference anchors, so entries from different
//! sources sit on one scale.
//!
//! ```text
//! DIR/matrix.json + DIR/summary.csv ─┐
//! scores.csv (cpsbench score --csv) ─┼─► entries (agent, plant, seed, return, score) ─► table + CSV + profile
//! the protocol's random anchor ──────┘
//! ```
//!
//! Only result files are read (a matrix's `cells/` need not be there), so the
//! committed results regenerate it. An agent's IQM is over the plants it was
//! run on, with a 95% stratified-bootstrap interval (plants as strata); the
//! Plants column says how many, since IQMs over different plant sets are not
//! directly comparable.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::normalized::{self, Anchors, Normalized, protocol_anchors_at};
use crate::matrix::Matrix;
use crate::plant::{Backend, spec};
use crate::results::{self, SummaryRow};

/// One scored run: a training seed of an agent on a plant.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Agent name.
    pub agent: String,
    /// Where it came from (a result directory or a score file, as given).
    pub source: String,
    /// `sampled` or `deterministic`.
    pub actions: String,
    /// Plant name.
    pub plant: String,
    /// Training seed (`None`: the random anchor, which has no training).
    pub seed: Option<u64>,
    /// Mean evaluation return of the run.
    pub mean_return: f64,
    /// Its normalised score (`None`: the plant has no scale).
    pub score: Option<f64>,
}

/// A row of `cpsbench score --csv`.
#[derive(Debug, Clone, Deserialize)]
struct ScoreRow {
    plant: String,
    agent: String,
    seed: u64,
    level: String,
    mode: String,
    mean_return: f64,
    score: Option<f64>,
}

/// The protocol anchors of each plant at `level`, computed once.
#[derive(Default)]
struct AnchorCache(BTreeMap<(String, String, String), Anchors>);

impl AnchorCache {
    fn get(&mut self, plant: &str, backend: Backend, level: &str) -> anyhow::Result<&Anchors> {
        let key = (plant.to_string(), format!("{backend:?}"), level.to_string());
        if !self.0.contains_key(&key) {
            let a = protocol_anchors_at(plant, backend, level)?;
            self.0.insert(key.clone(), a);
        }
        Ok(&self.0[&key])
    }
}

/// The entries of one source: a matrix result directory or a score CSV.
/// `level`: `none` (a matrix's main rows at its first σ), or a difficulty
/// level (a matrix's rows of that level's challenge; a score file's rows of
/// that level).
pub fn entries(source: &Path, level: &str) -> anyhow::Result<Vec<Entry>> {
    let mut cache = AnchorCache::default();
    if source.is_dir() {
        from_matrix(source, level, &mut cache)
    } else {
        from_scores(source, level)
    }
}

fn from_matrix(dir: &Path, level: &str, cache: &mut AnchorCache) -> anyhow::Result<Vec<Entry>> {
    let meta = Matrix::read_json(&dir.join(results::MATRIX_JSON))?;
    let rows: Vec<SummaryRow> = results::read_csv(&dir.join(results::SUMMARY))?;
    let sigma = meta.eval_noise.first().copied().unwrap_or(0.0);
    // Plant name → what the matrix named it by (a file path, for a plant file).
    let mut sources = BTreeMap::new();
    for p in &meta.plants {
        sources.insert(spec::resolve(p)?.name().to_string(), p.clone());
    }
    let want_challenge = if level == "none" { "" } else { level };
    let mut out = Vec::new();
    for r in &rows {
        let (c, e) = (&r.cell, &r.eval);
        if e.challenge != want_challenge
            || !meta.is_main_level(&e.gate_noise)
            || e.greedy != meta.greedy_of(&c.agent)
            || e.sigma.to_bits() != sigma.to_bits()
        {
            continue;
        }
        let backend = meta
            .agents
            .get(&c.agent)
            .map_or(Backend::default(), |a| a.backend);
        let plant_source = sources.get(&c.plant).unwrap_or(&c.plant);
        let anchors = cache.get(plant_source, backend, level)?;
        out.push(Entry {
            agent: c.agent.clone(),
            source: dir.display().to_string(),
            actions: meta.action_mode(&c.agent).label().to_string(),
            plant: c.plant.clone(),
            seed: Some(c.seed),
            mean_return: e.mean_return,
            score: anchors.normalise(e.mean_return),
        });
    }
    if out.is_empty() {
        anyhow::bail!(
            "{}: no evaluation rows at σ = {sigma}{}",
            dir.display(),
            if level == "none" {
                String::new()
            } else {
                format!(" under level `{level}` (the matrix's `levels` do not include it)")
            }
        );
    }
    Ok(out)
}

fn from_scores(path: &Path, level: &str) -> anyhow::Result<Vec<Entry>> {
    let text = crate::io::read_text_limited(path, "score file", crate::io::MAX_RESULT_BYTES)?;
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let mut out = Vec::new();
    let mut levels = Vec::new();
    for (i, r) in rd.deserialize::<ScoreRow>().enumerate() {
        let r = r.map_err(|e| {
            anyhow::anyhow!(
                "{}:{}: {e} (a score file is what `cpsbench score --csv` writes)",
                path.display(),
                i + 2
            )
        })?;
        if !r.mean_return.is_finite() || r.score.is_some_and(|s| !s.is_finite()) {
            anyhow::bail!(
                "{}:{}: mean_return and score must be finite numbers",
                path.display(),
                i + 2
            );
        }
        if !levels.contains(&r.level) {
            levels.push(r.level.clone());
        }
        if r.level != level {
            continue;
        }
        out.push(Entry {
            agent: r.agent,
            source: path.display().to_string(),
            actions: r.mode,
            plant: r.plant,
            seed: Some(r.seed),
            mean_return: r.mean_return,
            score: r.score,
        });
    }
    if out.is_empty() {
        anyhow::bail!(
            "{}: no rows at level `{level}` (it holds {})",
            path.display(),
            if levels.is_empty() {
                "no rows".to_string()
            } else {
                format!("levels {}", levels.join(", "))
            }
        );
    }
    Ok(out)
}

/// The random policy's entry on each plant of `entries`: the protocol's
/// anchor, so its score is 0 by the definition of the scale.
pub fn random_entries(entries: &[Entry], level: &str) -> anyhow::Result<Vec<Entry>> {
    let mut cache = AnchorCache::default();
    let mut plants: Vec<&str> = entries.iter().map(|e| e.plant.as_str()).collect();
    plants.sort_unstable();
    plants.dedup();
    plants
        .into_iter()
        .map(|p| {
            let a = cache.get(p, Backend::Rapier, level)?;
            Ok(Entry {
                agent: "random".into(),
                source: format!("protocol v{} anchor", crate::protocol::VERSION),
                actions: "uniform".into(),
                plant: p.to_string(),
                seed: None,
                mean_return: a.random,
                score: a.normalise(a.random),
            })
        })
        .collect()
}

/// A built leaderboard.
#[derive(Debug, Clone)]
pub struct Leaderboard {
    /// `leaderboard.md`.
    pub markdown: String,
    /// `leaderboard.csv`: one row per entry.
    pub csv: String,
    /// The scores for the performance-profile figure, in rank order.
    pub normalized: Normalized,
}

/// One agent's line of the table.
struct Ranked {
    agent: String,
    source: String,
    actions: String,
    per_plant: Vec<(String, Vec<f64>)>,
    returns: BTreeMap<String, Vec<f64>>,
    iqm: f64,
    ci: Option<super::stats::Interval>,
    runs: usize,
}

/// The leaderboard of `entries` at `level`; an agent named by two sources is refused.
pub fn build(entries: &[Entry], level: &str) -> anyhow::Result<Leaderboard> {
    let mut agents: Vec<Ranked> = Vec::new();
    for e in entries {
        let i = match agents.iter().position(|a| a.agent == e.agent) {
            Some(i) => i,
            None => {
                agents.push(Ranked {
                    agent: e.agent.clone(),
                    source: e.source.clone(),
                    actions: e.actions.clone(),
                    per_plant: Vec::new(),
                    returns: BTreeMap::new(),
                    iqm: f64::NAN,
                    ci: None,
                    runs: 0,
                });
                agents.len() - 1
            }
        };
        let a = &mut agents[i];
        if a.source != e.source {
            anyhow::bail!(
                "agent `{}` is in both {} and {}: give one of them, or rename the agent in one",
                e.agent,
                a.source,
                e.source
            );
        }
        a.returns
            .entry(e.plant.clone())
            .or_default()
            .push(e.mean_return);
        if let Some(s) = e.score {
            match a.per_plant.iter_mut().find(|(p, _)| *p == e.plant) {
                Some((_, v)) => v.push(s),
                None => a.per_plant.push((e.plant.clone(), vec![s])),
            }
        }
    }
    for a in &mut agents {
        a.per_plant.sort_by(|x, y| x.0.cmp(&y.0));
        a.runs = a.per_plant.iter().map(|(_, v)| v.len()).sum();
        if a.runs > 0 {
            (a.iqm, a.ci) =
                normalized::aggregate(&a.per_plant, 0, &format!("leaderboard/{}", a.agent));
        }
    }
    let mut plants: Vec<&str> = entries.iter().map(|e| e.plant.as_str()).collect();
    plants.sort_unstable();
    plants.dedup();
    // Agents run on every scored plant first (their IQMs compare), then the
    // rest (a controller runs only where its settings exist), each by IQM.
    let scored = |a: &Ranked| a.per_plant.len();
    let full = agents.iter().map(scored).max().unwrap_or(0);
    agents.sort_by(|x, y| {
        (scored(y) == full)
            .cmp(&(scored(x) == full))
            .then_with(|| y.iqm.total_cmp(&x.iqm))
            .then_with(|| x.agent.cmp(&y.agent))
    });
    Ok(Leaderboard {
        markdown: markdown(&agents, &plants, entries, level),
        csv: csv_text(entries),
        normalized: Normalized {
            anchors: Vec::new(),
            agents: agents
                .iter()
                .filter(|a| a.runs > 0)
                .map(|a| (a.agent.clone(), a.per_plant.clone()))
                .collect(),
        },
    })
}

fn markdown(agents: &[Ranked], plants: &[&str], entries: &[Entry], level: &str) -> String {
    let mut s = String::new();
    let mut sources: Vec<&str> = entries.iter().map(|e| e.source.as_str()).collect();
    sources.dedup();
    sources.sort_unstable();
    sources.dedup();
    let _ = writeln!(
        s,
        "Normalised score (0 = uniformly random, 1 = best classical controller; fixed reference anchors of protocol v{}) at level `{level}`, IQM over each agent's (plant, training seed) runs with a 95% stratified-bootstrap interval (plants as strata). Agents scored on every plant come first; the others (a classical controller runs only on the plants whose file declares its settings, and the best of them is the scale's 1 on each plant) follow, as their IQMs are over fewer plants. Sources: {}.\n",
        crate::protocol::VERSION,
        sources
            .iter()
            .map(|x| format!("`{x}`"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        s,
        "| rank | agent | actions | plants | runs | IQM [95% CI] | mean | source |"
    );
    let _ = writeln!(s, "|--:|:--|:--|--:|--:|--:|--:|:--|");
    for (i, a) in agents.iter().enumerate() {
        let all: Vec<f64> = a.per_plant.iter().flat_map(|(_, v)| v.clone()).collect();
        let (iqm, mean) = if a.runs == 0 {
            ("—".to_string(), "—".to_string())
        } else {
            let ci =
                a.ci.map_or_else(|| "n/a".into(), |c| format!("[{:.3}, {:.3}]", c.lo, c.hi));
            (
                format!("{:.3} {ci}", a.iqm),
                format!("{:.3}", super::stats::mean(&all)),
            )
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {iqm} | {mean} | `{}` |",
            i + 1,
            a.agent,
            a.actions,
            a.per_plant.len(),
            a.runs,
            a.source
        );
    }
    let _ = writeln!(
        s,
        "\nPer plant: mean normalised score across training seeds (mean return in brackets; — not run, n/s no scale).\n"
    );
    let _ = write!(s, "| agent |");
    for p in plants {
        let _ = write!(s, " {p} |");
    }
    let _ = write!(s, "\n|:--|");
    for _ in plants {
        let _ = write!(s, "--:|");
    }
    let _ = writeln!(s);
    for a in agents {
        let _ = write!(s, "| {} |", a.agent);
        for p in plants {
            let r = a.returns.get(*p);
            let sc = a.per_plant.iter().find(|(q, _)| q == p);
            match (sc, r) {
                (Some((_, v)), Some(r)) => {
                    let _ = write!(
                        s,
                        " {:.3} ({:.1}) |",
                        super::stats::mean(v),
                        super::stats::mean(r)
                    );
                }
                (None, Some(r)) => {
                    let _ = write!(s, " n/s ({:.1}) |", super::stats::mean(r));
                }
                _ => {
                    let _ = write!(s, " — |");
                }
            }
        }
        let _ = writeln!(s);
    }
    s
}

/// `leaderboard.csv`; a field that needs it (a source path with a comma) is quoted.
fn csv_text(entries: &[Entry]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    let header = [
        "agent",
        "source",
        "actions",
        "plant",
        "seed",
        "mean_return",
        "score",
    ];
    // Writing to memory cannot fail.
    let _ = w.write_record(header);
    for e in entries {
        let _ = w.write_record([
            e.agent.clone(),
            e.source.clone(),
            e.actions.clone(),
            e.plant.clone(),
            e.seed.map_or(String::new(), |v| v.to_string()),
            format!("{:?}", e.mean_return),
            e.score.map_or(String::new(), |v| format!("{v:?}")),
        ]);
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

/// The files [`write`] puts in its folder.
pub const FILES: [&str; 4] = [
    "leaderboard.md",
    "leaderboard.csv",
    "profile.png",
    "profile.svg",
];

/// Writes `leaderboard.md`, `leaderboard.csv` and the profile figure
/// (`profile.{png,svg}`) into `out`, each atomically; returns their paths.
pub fn write(board: &Leaderboard, out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let md = out.join(FILES[0]);
    crate::io::write_atomic(&md, board.markdown.as_bytes())?;
    let csv = out.join(FILES[1]);
    crate::io::write_atomic(&csv, board.csv.as_bytes())?;
    let mut files = vec![md, csv];
    files.extend(super::plots::write_normalized_plot(
        &board.normalized,
        out,
        "profile",
    )?);
    Ok(files)
}
