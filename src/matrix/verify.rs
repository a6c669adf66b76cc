//! Checking a finished cell before a resumed run keeps it: its files are
//! present and parse, they are the bytes `done.json` recorded, and the cell was
//! computed with today's plant file and config. A cell that fails a check is
//! recomputed, never trusted.

use std::collections::BTreeMap;
use std::path::Path;

use super::store::{cell_dir, config_hash};
use super::{Cell, Matrix};
use crate::plant::spec;
use crate::results::{self, Done, EvalEpisodeRow, EvalRow, FileCheck, RewardLogRow};
use crate::train::RunConfig;

/// The plant file text of each plant of the matrix (by its `plants` entry), so
/// cells can be checked against the physics they would be computed with now.
pub(super) fn plant_texts(m: &Matrix) -> anyhow::Result<BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    for p in &m.plants {
        out.insert(p.clone(), spec::resolve(p)?.text);
    }
    Ok(out)
}

/// Why the finished cell `cell` in `out` cannot be kept, or `None` if it can.
/// `plant_text` is the plant file the cell would be computed with now.
pub(super) fn damage(m: &Matrix, cell: &Cell, out: &Path, plant_text: &str) -> Option<String> {
    check(m, cell, out, plant_text).err()
}

fn check(m: &Matrix, cell: &Cell, out: &Path, plant_text: &str) -> Result<(), String> {
    let dir = cell_dir(out, &cell.key);
    let done: Done = results::read_json(&dir.join(results::DONE)).map_err(|e| format!("{e:#}"))?;
    if done.cell != cell.key {
        return Err(format!("done.json names cell `{}`", done.cell));
    }
    if let Some(b) = &done.build
        && b != crate::BUILD_ID
    {
        return Err(format!(
            "it was computed by another build of cpsbench (build {b}; this is build {}), and a code change can change its numbers",
            crate::BUILD_ID
        ));
    }
    if let Some(h) = &done.plant_hash
        && *h != results::hex_hash(plant_text.as_bytes())
    {
        return Err(format!(
            "the plant file ({}) changed since the cell was computed",
            cell.config.plant
        ));
    }
    if let Some(h) = &done.config_hash
        && config_hash(cell).ok().as_ref() != Some(h)
    {
        return Err("its training configuration changed since it was computed".into());
    }
    // First (and also for an older done.json that recorded no files): the
    // files the summary and the report read must be there and parse, whole;
    // a parse error names the file and line, the most useful message.
    let e = |e: anyhow::Error| format!("{e:#}");
    let cfg: RunConfig = results::read_json(&dir.join(results::CONFIG)).map_err(e)?;
    let log: Vec<RewardLogRow> = results::read_csv(&dir.join(results::REWARD_LOG)).map_err(e)?;
    if log.len() != cfg.train.episodes {
        return Err(format!(
            "{} has {} row(s), the run trained {} episode(s)",
            dir.join(results::REWARD_LOG).display(),
            log.len(),
            cfg.train.episodes
        ));
    }
    let evals: Vec<EvalRow> = results::read_csv(&dir.join(results::EVAL)).map_err(e)?;
    let modes = m.eval_modes();
    let got: Vec<(u64, bool)> = evals
        .iter()
        .map(|r| (r.sigma.to_bits(), r.greedy))
        .collect();
    let want: Vec<(u64, bool)> = modes
        .iter()
        .flat_map(|g| m.eval_noise.iter().map(move |s| (s.to_bits(), *g)))
        .collect();
    if got != want {
        return Err(format!(
            "{} has rows for (σ, greedy) = {:?}, the matrix evaluates σ = {:?} with greedy = {:?}",
            dir.join(results::EVAL).display(),
            evals
                .iter()
                .map(|r| (r.sigma, r.greedy))
                .collect::<Vec<_>>(),
            m.eval_noise,
            modes
        ));
    }
    let episodes: Vec<EvalEpisodeRow> =
        results::read_csv(&dir.join(results::EVAL_EPISODES)).map_err(e)?;
    let per_sigma: usize = modes.iter().map(|g| m.episodes_for(*g)).sum();
    if episodes.len() != m.eval_noise.len() * per_sigma {
        return Err(format!(
            "{} has {} row(s), expected {} σ × {per_sigma} episodes (all modes)",
            dir.join(results::EVAL_EPISODES).display(),
            episodes.len(),
            m.eval_noise.len(),
        ));
    }
    for (name, want) in &done.files {
        // The names come from done.json, a file anyone may have edited.
        crate::names::check_component(name).map_err(|e| format!("done.json lists {e:#}"))?;
        let p = dir.join(name);
        let bytes = crate::io::read_capped(&p, "cell file", crate::io::MAX_RESULT_BYTES)
            .map_err(|e| format!("{e:#}"))?;
        let got = FileCheck::of(&bytes);
        if got.size != want.size {
            return Err(format!(
                "{} has {} bytes, done.json recorded {}",
                p.display(),
                got.size,
                want.size
            ));
        }
        if got.fnv1a != want.fnv1a {
            return Err(format!(
                "{} is not the file that was written (its hash differs from done.json)",
                p.display()
            ));
        }
    }
    Ok(())
}
