//! The paper's published numbers (`assets/paper_reference.toml`, embedded in
//! the binary), and which of our series each is compared with.

use anyhow::Context;
use serde::Deserialize;

use super::{PlantResults, Series};

/// The paper's published numbers (`assets/paper_reference.toml`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperReference {
    /// Plant the paper ran (reference numbers only go beside this plant).
    pub plant: String,
    /// Evaluation episodes behind the paper's Table I.
    pub eval_episodes: usize,
    /// The paper's agents.
    pub agents: Vec<PaperAgent>,
}

/// One of the paper's agents and its published numbers.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperAgent {
    /// Name in the paper (`MLP`, `VQC`).
    pub label: String,
    /// Our agents of this kind (`classical`/`quantum`) map to this one…
    #[serde(default)]
    pub match_kind: Option<String>,
    /// …or only the agent with exactly this name does.
    #[serde(default)]
    pub match_agent: Option<String>,
    /// Table I: mean and std of the return over the evaluation episodes.
    pub table1: MeanStd,
    /// Table II: return vs σ.
    pub table2: Vec<SigmaMeanStd>,
    /// Trainable parameters as printed.
    pub params: f64,
    /// The paper only says "approximately".
    #[serde(default)]
    pub params_approximate: bool,
    /// Wall-clock training seconds.
    pub train_seconds: f64,
}

/// A published `mean ± std`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
}

/// A published `mean ± std` at one noise level.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SigmaMeanStd {
    /// Observation noise σ.
    pub sigma: f64,
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
}

impl PaperReference {
    /// The reference compiled into the binary from `assets/paper_reference.toml`.
    pub fn embedded() -> anyhow::Result<PaperReference> {
        Self::parse(include_str!("../../assets/paper_reference.toml"))
            .context("assets/paper_reference.toml")
    }

    /// Parses a reference TOML.
    pub fn parse(text: &str) -> anyhow::Result<PaperReference> {
        Ok(toml::from_str(text)?)
    }

    /// The paper agent that `series` on `plant` is compared with, if any.
    pub fn for_series(&self, plant: &str, series: &Series) -> Option<&PaperAgent> {
        if plant != self.plant {
            return None;
        }
        self.agents.iter().find(|a| {
            a.match_agent.as_deref() == Some(series.agent.as_str())
                || a.match_kind.as_deref() == Some(series.kind.as_str())
        })
    }
}

impl PaperAgent {
    /// The published Table II value at σ, if the paper has one.
    pub fn at_sigma(&self, sigma: f64) -> Option<MeanStd> {
        self.table2
            .iter()
            .find(|t| (t.sigma - sigma).abs() < 1e-9)
            .map(|t| MeanStd {
                mean: t.mean,
                std: t.std,
            })
    }
}

/// Per series of `plant`, the paper agent it is compared with; all `None`
/// without a reference (outside the paper's study).
pub fn paper_agents<'a>(
    paper: Option<&'a PaperReference>,
    plant: &PlantResults,
) -> Vec<Option<&'a PaperAgent>> {
    plant
        .series
        .iter()
        .map(|se| paper.and_then(|p| p.for_series(&plant.name, se)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_reference_parses() {
        let r = PaperReference::embedded().unwrap();
        assert_eq!(r.plant, "cartpole");
        let mlp = r.agents.iter().find(|a| a.label == "MLP").unwrap();
        assert_eq!(mlp.table1.mean, 498.7);
        assert_eq!(mlp.at_sigma(0.1).unwrap().mean, 440.0);
        let vqc = r.agents.iter().find(|a| a.label == "VQC").unwrap();
        assert_eq!(vqc.params, 36.0);
        assert_eq!(vqc.at_sigma(0.05).unwrap().std, 4.7);
    }
}
