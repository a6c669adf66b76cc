//! One control step of an [`Env`]: the action (an index, or a continuous
//! command clipped to the plant's box) through the actuator chain, the
//! reward, the dynamics with disturbances and process noise, the episode
//! flags and the sensor chain.

use super::{Env, EnvError, Outcome, Status, Step};
use crate::noise::{ActuatorCtx, Command, SensorCtx};

impl Env {
    /// Applies `action`, advances the plant by `dt`, and returns y_{t+1}, r_t and the episode flags.
    ///
    /// Order: actuator chain → reward r(x_t, u_t) → dynamics step and process
    /// noise → divergence, termination and truncation → sensor chain.
    pub fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        let o = self.advance(action)?;
        Ok(self.with_obs(o))
    }

    /// [`Env::step`] for a continuous plant: see [`Env::advance_levels`].
    pub fn step_levels(&mut self, command: &[f64]) -> Result<Step, EnvError> {
        let o = self.advance_levels(command)?;
        Ok(self.with_obs(o))
    }

    /// An [`Outcome`] with a copy of the observation it left.
    fn with_obs(&self, o: Outcome) -> Step {
        Step {
            obs: self.obs.clone(),
            reward: o.reward,
            terminated: o.terminated,
            truncated: o.truncated,
            diverged: o.diverged,
            violated: o.violated,
        }
    }

    /// [`Env::step`] without copying the observation out: y_{t+1} is
    /// [`Env::obs`] afterwards. The hot loops (training, evaluation, the
    /// vector env) use this, so a step allocates nothing.
    pub fn advance(&mut self, action: usize) -> Result<Outcome, EnvError> {
        let reward = self.begin(action)?;
        Ok(self.complete(reward))
    }

    /// The first half of [`Env::advance`]: the actuator chain, the reward and
    /// the dynamics step, which on a plant in a shared world only stages the
    /// forces; [`Env::complete`] after the world step does the rest.
    pub(crate) fn begin(&mut self, action: usize) -> Result<f64, EnvError> {
        self.check_running()?;
        if self.spec.is_continuous() {
            return Err(EnvError::ContinuousActions {
                space: self.spec.action_space_label(),
            });
        }
        let num_actions = self.spec.num_actions();
        if action >= num_actions {
            return Err(EnvError::ActionOutOfRange {
                action,
                num_actions,
            });
        }
        self.prev_levels.copy_from_slice(&self.levels);
        self.levels
            .copy_from_slice(&self.spec.model().actions[action].levels);
        self.command.copy_from_slice(&self.levels);
        self.actuate(action);
        Ok(self.stage())
    }

    /// [`Env::advance`] for a continuous plant: one command per actuator,
    /// clipped to the plant's `[action_space]` bounds (as Gymnasium's
    /// continuous environments clip), then the actuator chain. A NaN command
    /// is refused; ±∞ clips to the bound.
    pub fn advance_levels(&mut self, command: &[f64]) -> Result<Outcome, EnvError> {
        let reward = self.begin_levels(command)?;
        Ok(self.complete(reward))
    }

    /// [`Env::begin`] for a continuous plant.
    pub(crate) fn begin_levels(&mut self, command: &[f64]) -> Result<f64, EnvError> {
        self.check_running()?;
        let Some(bx) = self.spec.model().action_box.as_ref() else {
            return Err(EnvError::DiscreteActions {
                space: self.spec.action_space_label(),
            });
        };
        if command.len() != bx.low.len() {
            return Err(EnvError::BadCommand(format!(
                "expected {} values (one per actuator: {}), got {}",
                bx.low.len(),
                self.spec
                    .model()
                    .actuators
                    .iter()
                    .map(|a| a.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                command.len()
            )));
        }
        if let Some(i) = command.iter().position(|u| u.is_nan()) {
            return Err(EnvError::BadCommand(format!(
                "command {i} is NaN; every command must be a number"
            )));
        }
        self.prev_levels.copy_from_slice(&self.levels);
        self.command.copy_from_slice(command);
        for (((l, u), lo), hi) in self
            .levels
            .iter_mut()
            .zip(command)
            .zip(&bx.low)
            .zip(&bx.high)
        {
            *l = u.clamp(*lo, *hi);
        }
        self.actuate(0);
        Ok(self.stage())
    }

    fn check_running(&self) -> Result<(), EnvError> {
        match self.status {
            Status::NotReset => Err(EnvError::NotReset),
            Status::Done => Err(EnvError::EpisodeOver),
            Status::Running => Ok(()),
        }
    }

    /// After the actuator chain: the reward r(x_t, u_t), disturbances and the
    /// dynamics step (staged only, for a plant in a shared world).
    fn stage(&mut self) -> f64 {
        let reward = self
            .spec
            .model()
            .reward
            .step_reward(&self.state, &self.levels, &self.command);

        if !self.disturbances.is_empty() {
            self.disturbances.wrenches(self.t, &mut self.wrenches);
            for w in &self.wrenches {
                self.dynamics.push(w);
            }
        }
        // Actuator strength is the plant's (a weaker motor), after the reward
        // has seen the commanded levels.
        for (l, s) in self.levels.iter_mut().zip(&self.strength) {
            *l *= s;
        }
        self.dynamics.step(&self.levels);
        reward
    }

    /// After the dynamics step: process noise, the episode flags and the
    /// sensor chain, given the reward [`Env::begin`] returned.
    pub(crate) fn complete(&mut self, reward: f64) -> Outcome {
        self.dynamics.state(&mut self.scratch);
        if self.process.apply(&mut self.scratch) {
            self.dynamics.set_state(&self.scratch);
            self.dynamics.state(&mut self.scratch);
        }
        self.t += 1;
        let truncated = self.t >= self.horizon;
        if self.scratch.iter().any(|v| !v.is_finite()) {
            // Keep the last finite state and observation; end the episode.
            self.status = Status::Done;
            return Outcome {
                reward: 0.0,
                terminated: true,
                truncated,
                diverged: true,
                violated: false,
            };
        }
        std::mem::swap(&mut self.state, &mut self.scratch);
        let terminated = self.check_termination();
        let violated = self.violates();
        self.violated = violated;
        let reward = self.spec.model().reward.settle(reward, terminated);

        self.read_sensors();
        let ctx = SensorCtx {
            t: self.t,
            state: &self.state,
        };
        for s in &mut self.sensors {
            s.apply(&mut self.reading, &ctx);
        }
        if self.beyond_observation_limit(&self.reading) {
            // A reading the consumer cannot carry: the episode diverged, as
            // above, and the last deliverable observation stays.
            self.status = Status::Done;
            return Outcome {
                reward: 0.0,
                terminated: true,
                truncated,
                diverged: true,
                violated,
            };
        }
        self.obs.copy_from_slice(&self.reading);
        if terminated || truncated {
            self.status = Status::Done;
        }
        Outcome {
            reward,
            terminated,
            truncated,
            diverged: false,
            violated,
        }
    }

    /// Runs the command in `self.levels` (action `action`'s levels, or a
    /// clipped continuous command with action 0) through the actuator chain.
    fn actuate(&mut self, action: usize) {
        let mut cmd = Command {
            action,
            levels: &mut self.levels,
        };
        let ctx = ActuatorCtx {
            t: self.t,
            last_applied: self.last_action,
        };
        for a in &mut self.actuators {
            a.apply(&mut cmd, &ctx);
        }
        self.last_action = cmd.action;
    }

    fn check_termination(&mut self) -> bool {
        self.any_outside(false)
    }
}
