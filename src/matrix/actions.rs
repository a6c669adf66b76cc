//! How each agent of a matrix chooses its evaluation actions.
//!
//! A matrix has one default (`matrix.greedy`, with `also_greedy` for a second,
//! greedy pass); an `[[agents]]` table may declare its own with
//! `actions = "sampled"` or `actions = "deterministic"`, so an outside method
//! that is scored greedily (an SB3 policy with `deterministic=True`) sits in the
//! same matrix as REINFORCE agents scored on sampled actions, and every table
//! says which is which. A classical controller is deterministic whatever the
//! matrix says: its result rows carry the matrix's mode flag (its actions do
//! not depend on it), and its label is always `deterministic`.

use serde::{Deserialize, Serialize};

use super::Matrix;

/// An agent's declared evaluation action mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionMode {
    /// Actions drawn from the policy's distribution, a ~ π(·|s).
    Sampled,
    /// The most likely action (argmax of the logits) or the Gaussian mean.
    Deterministic,
}

impl ActionMode {
    /// The mode an `[[agents]]` table's `actions` value names; the error lists
    /// the valid values.
    pub fn parse(v: &toml::Value) -> Result<Self, String> {
        match v.as_str() {
            Some("sampled") => Ok(Self::Sampled),
            Some("deterministic") => Ok(Self::Deterministic),
            _ => Err(format!(
                "`actions` must be \"sampled\" or \"deterministic\", got {v}"
            )),
        }
    }

    /// `sampled` / `deterministic`, as tables print it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Sampled => "sampled",
            Self::Deterministic => "deterministic",
        }
    }

    /// The mode of a `greedy` flag.
    pub fn of_greedy(greedy: bool) -> Self {
        if greedy {
            Self::Deterministic
        } else {
            Self::Sampled
        }
    }
}

impl Matrix {
    /// The greedy flag of `agent`'s primary evaluation: its declared mode,
    /// else the matrix's `greedy`.
    pub fn greedy_of(&self, agent: &str) -> bool {
        match self.agent_actions.get(agent) {
            Some(m) => *m == ActionMode::Deterministic,
            None => self.greedy,
        }
    }

    /// The action modes `agent` is evaluated with at every σ, in `eval.csv`
    /// order: its declared mode alone, or the matrix's ([`Matrix::eval_modes`]).
    pub fn eval_modes_of(&self, agent: &str) -> Vec<bool> {
        if self.agent_actions.contains_key(agent) {
            vec![self.greedy_of(agent)]
        } else {
            self.eval_modes()
        }
    }

    /// Rollouts per σ of `agent` in mode `greedy`: `eval_episodes` in its
    /// primary mode, `greedy_episodes` (if set) in the `also_greedy` pass.
    pub fn episodes_for(&self, agent: &str, greedy: bool) -> usize {
        if greedy == self.greedy_of(agent) {
            self.eval_episodes
        } else {
            self.greedy_episodes.unwrap_or(self.eval_episodes)
        }
    }

    /// How `agent`'s primary evaluation chose its actions, as tables print it:
    /// a controller is always deterministic.
    pub fn action_mode(&self, agent: &str) -> ActionMode {
        if self.controller_agents.contains_key(agent) {
            ActionMode::Deterministic
        } else {
            ActionMode::of_greedy(self.greedy_of(agent))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_names_the_valid_values() {
        let ok = |s: &str| ActionMode::parse(&toml::Value::String(s.into()));
        assert_eq!(ok("sampled"), Ok(ActionMode::Sampled));
        assert_eq!(ok("deterministic"), Ok(ActionMode::Deterministic));
        let e = ok("greedy").unwrap_err();
        assert!(e.contains("\"sampled\" or \"deterministic\""), "{e}");
        assert!(ActionMode::parse(&toml::Value::Boolean(true)).is_err());
    }
}
