//! The evaluation conditions of a cell, and the `eval.csv` / `eval_episodes.csv`
//! rows they produce.
//!
//! One function ([`conditions`]) decides which conditions a cell is evaluated
//! under; the cell computation runs them and the resume, merge and report
//! checks derive the rows a finished cell must hold from them, so a new axis
//! cannot be evaluated without also being checked.

use std::fmt;

use super::challenge::Challenge;
use super::{Cell, Matrix};
use crate::eval::HardwareLevel;
use crate::train::AgentKind;

/// One evaluation condition of a cell: σ (index `sigma_index` of the sweep),
/// the action mode, the hardware-noise level for a VQC and the challenge.
#[derive(Clone, Debug)]
pub(super) struct Condition {
    pub hardware: Option<HardwareLevel>,
    pub challenge: Option<Challenge>,
    pub sigma_index: usize,
    pub sigma: f64,
    pub greedy: bool,
}

/// What identifies the rows of one condition in a cell's result files: its
/// σ, action mode, hardware-noise label and challenge label, and the number of
/// episodes it is evaluated with.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct RowKey {
    pub sigma: f64,
    pub greedy: bool,
    pub gate_noise: String,
    pub challenge: String,
    pub episodes: usize,
}

impl RowKey {
    /// Whether a result row with these columns is this condition's
    /// (σ compared bit for bit, as written and read back).
    pub fn matches(&self, sigma: f64, greedy: bool, gate_noise: &str, challenge: &str) -> bool {
        self.sigma.to_bits() == sigma.to_bits()
            && self.greedy == greedy
            && self.gate_noise == gate_noise
            && self.challenge == challenge
    }
}

impl fmt::Display for RowKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "(σ = {}, greedy = {}", self.sigma, self.greedy)?;
        if !self.gate_noise.is_empty() {
            write!(f, ", gate noise `{}`", self.gate_noise)?;
        }
        if !self.challenge.is_empty() {
            write!(f, ", challenge `{}`", self.challenge)?;
        }
        write!(f, ")")
    }
}

/// Whether the cell's policy is a VQC of this matrix (not an ONNX model):
/// only those are evaluated under the hardware-noise levels.
pub(super) fn is_quantum(cell: &Cell) -> bool {
    cell.onnx.is_none() && cell.config.agent == AgentKind::Quantum
}

/// The evaluation conditions of `cell`, in result-file order (see [`conditions`]).
pub(super) fn of_cell(m: &Matrix, cell: &Cell) -> Vec<Condition> {
    conditions(m, &cell.plant, &cell.agent, is_quantum(cell))
}

/// The evaluation conditions of a cell of plant `plant` (its name) and agent
/// `agent`, in result-file order: every σ in each of the agent's action modes
/// ([`Matrix::eval_modes_of`]);
/// for a VQC agent (`quantum`) of a matrix with a hardware sweep, those under
/// the sweep's first level, then every further level at the first σ in the
/// primary mode (a level × σ × mode grid would multiply the evaluation cost
/// for little: σ, action mode and gate noise are studied one at a time); then
/// every challenge that applies to the plant, at the first σ in the primary
/// mode.
pub(super) fn conditions(m: &Matrix, plant: &str, agent: &str, quantum: bool) -> Vec<Condition> {
    let first = m.eval_hardware.first().filter(|_| quantum);
    let primary = m.greedy_of(agent);
    let mut out = Vec::new();
    for greedy in m.eval_modes_of(agent) {
        for (j, s) in m.eval_noise.iter().enumerate() {
            out.push(Condition {
                hardware: first.cloned(),
                challenge: None,
                sigma_index: j,
                sigma: *s,
                greedy,
            });
        }
    }
    if first.is_some() {
        for h in &m.eval_hardware[1..] {
            out.push(Condition {
                hardware: Some(h.clone()),
                challenge: None,
                sigma_index: 0,
                sigma: m.eval_noise[0],
                greedy: primary,
            });
        }
    }
    // Challenges run at the first σ in the primary mode, under the VQC's
    // first hardware level (if any), as every other single-σ study does.
    for ch in m.challenges.iter().filter(|c| c.applies_to(plant)) {
        out.push(Condition {
            hardware: first.cloned(),
            challenge: Some(ch.clone()),
            sigma_index: 0,
            sigma: m.eval_noise[0],
            greedy: primary,
        });
    }
    out
}

/// The row keys of `conditions`, in order: what a finished cell's `eval.csv`
/// must hold row by row, and `eval_episodes.csv` episode block by block.
pub(super) fn row_keys(m: &Matrix, agent: &str, conditions: &[Condition]) -> Vec<RowKey> {
    conditions
        .iter()
        .map(|c| RowKey {
            sigma: c.sigma,
            greedy: c.greedy,
            gate_noise: c
                .hardware
                .as_ref()
                .map_or_else(String::new, |h| h.label.clone()),
            challenge: c
                .challenge
                .as_ref()
                .map_or_else(String::new, |ch| ch.label.clone()),
            episodes: m.episodes_for(agent, c.greedy),
        })
        .collect()
}
