//! The suite's evaluation protocol, versioned, and its fixed reference scores.
//!
//! A normalised score `(R − R_random) / (R_classical − R_random)` is only
//! comparable across reports if its anchors never move. Protocol version
//! [`VERSION`] fixes how they are computed — [`EPISODES`] evaluation episodes
//! of evaluation seed 0 at σ = 0 on the rapier backend, uniformly random
//! actions for `R_random`, the best of the classical controllers
//! ([`crate::control::CONTROLLERS`], greedy) for `R_classical` — and the
//! numbers themselves are committed in `assets/protocol.toml`, one row per
//! plant and level, with a digest of the plant file they were computed from.
//! Every normalised score reads them ([`reference`]); a plant that is not in
//! the file, or whose file changed since, falls back to computing its anchors
//! by the same protocol and says so. `cpsbench protocol --write` regenerates
//! the file and `tests/protocol.rs` recomputes every row.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::noise::NoiseConfig;
use crate::plant::{Backend, spec};

/// Version of the protocol: it changes when what is averaged, over which
/// episodes or seeds, or how the anchors are chosen changes.
pub const VERSION: u32 = 1;

/// Evaluation episodes per anchor (evaluation seed 0).
pub const EPISODES: usize = 100;

/// Levels the reference scores cover: `none` (the plant as its file gives
/// it) and the file's `hard` level.
pub const LEVELS: [&str; 2] = ["none", "hard"];

/// Where the committed reference scores live, inside the crate.
pub const FILE: &str = "assets/protocol.toml";

/// The committed file, compiled in so a score needs no path at run time.
const COMMITTED: &str = include_str!("../assets/protocol.toml");

/// The protocol's text for people (printed by `cpsbench protocol`).
pub const TEXT: &str = "\
cpsbench evaluation protocol, version 1
- Episodes: 100 per condition, evaluation seed 0: episode e starts from eval_episode_seed(0, σ-index, e).
- Conditions: observation noise σ ∈ {0, 0.05, 0.1} (the paper's sweep), at no level and at the plant's `hard` level.
- Actions: each agent declares its mode; deterministic (greedy) and sampled scores are reported apart, never mixed.
- Backend: rapier (the rigid-body plant).
- Score of a training seed: (R − R_random) / (R_classical − R_random) on its σ = 0 mean return, where R_random is
  uniformly random actions and R_classical the best classical controller (LQR, energy, PID; greedy) over the same
  100 episodes: 0 is random, 1 the best classical controller. Both are fixed in assets/protocol.toml.
- Across plants: interquartile mean with a 95% stratified-bootstrap interval (plants as strata), training seeds as samples.";

/// One plant and level's anchors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    /// Plant name.
    pub plant: String,
    /// `none` or a level of the plant file.
    pub level: String,
    /// FNV-1a digest (hex) of the plant file's text the scores were computed from.
    pub plant_digest: String,
    /// Mean return of uniformly random actions.
    pub random: f64,
    /// The best classical controller, if the plant has one.
    #[serde(default)]
    pub classical: Option<String>,
    /// Its mean return.
    #[serde(default)]
    pub classical_return: Option<f64>,
}

/// The committed file: the protocol version and every reference row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct References {
    /// Protocol version the rows were computed under.
    pub protocol: u32,
    /// Episodes per anchor.
    pub episodes: usize,
    /// One row per plant and level.
    #[serde(rename = "reference")]
    pub rows: Vec<Reference>,
}

/// The committed reference scores.
pub fn committed() -> anyhow::Result<References> {
    let r: References =
        toml::from_str(COMMITTED).map_err(|e| anyhow::anyhow!("{FILE} (compiled in): {e}"))?;
    if r.protocol != VERSION || r.episodes != EPISODES {
        anyhow::bail!(
            "{FILE} is for protocol {} with {} episodes, this build is protocol {VERSION} with {EPISODES}: regenerate it with `cpsbench protocol --write {FILE}`",
            r.protocol,
            r.episodes
        );
    }
    Ok(r)
}

/// Digest of a plant file's text.
pub fn digest(text: &str) -> String {
    format!("{:016x}", crate::rng::fnv1a(text.as_bytes()))
}

/// The committed reference of `plant` (a name or file) at `level`, if the
/// plant file is the one it was computed from.
pub fn reference(plant: &str, level: &str) -> anyhow::Result<Option<Reference>> {
    let s = spec::resolve(plant)?;
    let d = digest(&s.text);
    Ok(committed()?
        .rows
        .into_iter()
        .find(|r| r.plant == s.model().name && r.level == level && r.plant_digest == d))
}

/// Computes the reference of `plant` at `level` by the protocol.
pub fn compute(plant: &str, level: &str) -> anyhow::Result<Reference> {
    let s = spec::resolve(plant)?;
    let noise = NoiseConfig {
        level: (level != "none").then(|| level.to_string()),
        ..Default::default()
    };
    let a = crate::report::normalized::anchors_under(plant, Backend::Rapier, &noise, EPISODES)?;
    Ok(Reference {
        plant: s.model().name.clone(),
        level: level.to_string(),
        plant_digest: digest(&s.text),
        random: a.random,
        classical: a.classical.as_ref().map(|(n, _)| n.clone()),
        classical_return: a.classical.map(|(_, r)| r),
    })
}

/// Every built-in plant at every level of [`LEVELS`] it has, computed.
pub fn compute_all(mut progress: impl FnMut(&str, &str)) -> anyhow::Result<References> {
    let mut rows = Vec::new();
    for (name, _) in spec::builtin() {
        let name = name.to_string();
        let s = spec::resolve(&name)?;
        for level in LEVELS {
            if level != "none" && !s.model().levels.iter().any(|(l, _)| l == level) {
                continue;
            }
            progress(&name, level);
            rows.push(compute(&name, level)?);
        }
    }
    Ok(References {
        protocol: VERSION,
        episodes: EPISODES,
        rows,
    })
}

/// The file's text: a header saying what it is, then the rows (floats in
/// shortest round-trip form, so the file holds the exact numbers).
pub fn to_text(r: &References) -> anyhow::Result<String> {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Reference scores of cpsbench's evaluation protocol (`cpsbench protocol` prints it).\n\
         # Regenerate: cargo run --release -- protocol --write {FILE}\n\
         # Checked by tests/protocol.rs, which recomputes every row. Do not edit by hand.\n"
    );
    s.push_str(&toml::to_string(r)?);
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The text people read states the numbers the code uses.
    #[test]
    fn the_text_states_the_version_and_episodes() {
        assert!(TEXT.starts_with(&format!(
            "cpsbench evaluation protocol, version {VERSION}\n"
        )));
        assert!(TEXT.contains(&format!("Episodes: {EPISODES} per condition")));
        for level in LEVELS.iter().filter(|l| **l != "none") {
            assert!(TEXT.contains(&format!("`{level}` level")), "{level}");
        }
    }
}
