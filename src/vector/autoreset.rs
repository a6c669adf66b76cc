//! Gymnasium 1.x's autoreset modes for [`VecEnv`], and the per-sub-env facts
//! a caller's infos carry (episode seeds, step counts, constraint flags).
//!
//! - [`Autoreset::NextStep`] (the default): the next `step` resets a sub-env
//!   whose episode ended, ignoring its action.
//! - [`Autoreset::SameStep`]: the step that ends an episode resets the sub-env
//!   at once and returns the new episode's first observation; the final one
//!   is kept in [`VecEnv::final_obs`] (Stable-Baselines3's `VecEnv` contract,
//!   where it is `terminal_observation`).
//! - [`Autoreset::Disabled`]: nothing resets by itself; stepping a sub-env
//!   whose episode ended is an error until [`VecEnv::reset_some`] resets it.

use super::{Slot, VecEnv, VecEnvError, start};
use crate::episode::episode_seed;

/// How a sub-env whose episode ended starts its next one (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Autoreset {
    /// Reset by the next step, which ignores the sub-env's action.
    #[default]
    NextStep,
    /// Reset within the step that ended the episode.
    SameStep,
    /// Reset only when asked ([`VecEnv::reset_some`]).
    Disabled,
}

impl VecEnv {
    /// Chooses the autoreset mode (takes effect at the next step).
    pub fn set_autoreset(&mut self, mode: Autoreset) {
        self.autoreset = mode;
    }

    /// The autoreset mode.
    pub fn autoreset(&self) -> Autoreset {
        self.autoreset
    }

    /// Under [`Autoreset::SameStep`]: the final observation of every sub-env
    /// whose episode ended at the last step (`[len × obs_dim]` row-major; rows
    /// of the others are stale), and which sub-envs those are.
    pub fn final_obs(&self) -> (&[f64], &[bool]) {
        (&self.final_obs, &self.ended_now)
    }

    /// Resets the sub-envs where `mask` is true (each starts its next episode
    /// of its seeding, or a new seeding from `seeds[i]` when given); the others
    /// keep their state and observation. Gymnasium's `reset(options={"reset_mask": …})`.
    pub fn reset_some(
        &mut self,
        mask: &[bool],
        seeds: Option<&[u64]>,
    ) -> Result<&[f64], VecEnvError> {
        self.check_len("reset_mask", mask.len())?;
        if let Some(s) = seeds {
            self.check_len("seeds", s.len())?;
        }
        if !self.reset_done && !mask.iter().all(|m| *m) {
            return Err(VecEnvError::NotReset);
        }
        let k = self.obs_dim;
        for (i, slot) in self.slots.iter_mut().enumerate() {
            if !mask[i] {
                continue;
            }
            if let Some(s) = seeds {
                slot.base_seed = s[i];
                slot.episodes = 0;
            }
            start(slot);
            self.obs[i * k..(i + 1) * k].copy_from_slice(slot.env.obs());
            self.rewards[i] = 0.0;
            self.terminated[i] = false;
            self.truncated[i] = false;
            self.diverged[i] = false;
        }
        self.reset_done = true;
        Ok(&self.obs)
    }

    /// Before a step under [`Autoreset::Disabled`]: no sub-env may be past
    /// the end of its episode.
    pub(super) fn check_not_ended(&self) -> Result<(), VecEnvError> {
        match (self.autoreset, self.slots.iter().position(|s| s.ended)) {
            (Autoreset::Disabled, Some(index)) => Err(VecEnvError::Ended { index }),
            _ => Ok(()),
        }
    }

    /// After a step under [`Autoreset::SameStep`]: keeps the final observation
    /// of every sub-env whose episode just ended, and resets it.
    pub(super) fn same_step_resets(&mut self) {
        let k = self.obs_dim;
        for (i, slot) in self.slots.iter_mut().enumerate() {
            let ended = self.autoreset == Autoreset::SameStep && slot.ended;
            self.ended_now[i] = ended;
            if ended {
                let row = i * k..(i + 1) * k;
                self.final_obs[row.clone()].copy_from_slice(&self.obs[row.clone()]);
                start(slot);
                self.obs[row].copy_from_slice(slot.env.obs());
            }
        }
    }

    /// The seed of each sub-env's current episode (what `cpsbench rollout`
    /// would use for it).
    pub fn episode_seeds(&self) -> Vec<u64> {
        self.slots.iter().map(Slot::episode_seed).collect()
    }

    /// Steps taken in each sub-env's current episode.
    pub fn steps(&self) -> Vec<usize> {
        self.slots.iter().map(|s| s.env.t()).collect()
    }

    /// Whether each sub-env's last step broke a safety constraint.
    pub fn violated(&self) -> Vec<bool> {
        self.slots.iter().map(|s| s.env.last_violated()).collect()
    }
}

impl Slot {
    fn episode_seed(&self) -> u64 {
        episode_seed(self.base_seed, self.episodes.saturating_sub(1))
    }
}
