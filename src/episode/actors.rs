//! The actors cpsbench ships: a trained policy (sampled or greedy), uniform
//! random actions, a constant action and a scripted action sequence. Each
//! acts on discrete plants (an action index) and on continuous ones (a
//! command per actuator).

use crate::policy::{self, Inference};
use crate::rng::{self, Rng};

use super::Actor;

/// Where a policy's stochastic readout (a VQC's shot noise) draws from.
// One per actor, built once per episode: boxing the generator would only add an allocation.
#[allow(clippy::large_enum_variant)]
pub enum ReadoutStream {
    /// Its own stream, separate from action sampling (training and evaluation).
    Own(Rng),
    /// The action-sampling stream itself (`rollout --policy FILE`, as it always has).
    SharedWithActions,
}

/// A trained policy acting by π(·|s): sampled from its own stream, or greedy (argmax).
pub struct PolicyActor<'a> {
    policy: &'a mut dyn Inference,
    draws: PolicyDraws,
}

impl<'a> PolicyActor<'a> {
    /// `policy` acting with action draws from `actions`; `greedy` takes the argmax instead.
    pub fn new(
        policy: &'a mut dyn Inference,
        actions: Rng,
        readout: ReadoutStream,
        greedy: bool,
    ) -> Self {
        let draws = PolicyDraws::new(policy.num_actions(), actions, readout, greedy);
        PolicyActor { policy, draws }
    }
}

/// Everything of a [`PolicyActor`] but the policy: its random streams and its
/// last output. Lock-step evaluation keeps one per episode in flight and
/// lends them all the same policy, which is stateless between calls.
pub struct PolicyDraws {
    actions: Rng,
    readout: ReadoutStream,
    greedy: bool,
    logits: Vec<f64>,
    probs: Vec<f64>,
}

impl PolicyDraws {
    /// Draws for a policy with `num_actions` outputs (see [`PolicyActor::new`]).
    pub fn new(num_actions: usize, actions: Rng, readout: ReadoutStream, greedy: bool) -> Self {
        PolicyDraws {
            actions,
            readout,
            greedy,
            logits: vec![0.0; num_actions],
            probs: vec![0.0; num_actions],
        }
    }

    /// The policy's output for `obs` at step `t` into `self.logits`, after
    /// refusing a non-finite observation.
    fn forward(&mut self, policy: &mut dyn Inference, obs: &[f64], t: usize) -> anyhow::Result<()> {
        check_obs(obs, t)?;
        let noise = match &mut self.readout {
            ReadoutStream::Own(r) => r,
            ReadoutStream::SharedWithActions => &mut self.actions,
        };
        policy.logits(obs, Some(noise), &mut self.logits);
        Ok(())
    }

    /// [`Actor::act`] with `policy`.
    pub fn act(
        &mut self,
        policy: &mut dyn Inference,
        obs: &[f64],
        t: usize,
    ) -> anyhow::Result<usize> {
        self.forward(policy, obs, t)?;
        self.choose(policy, t)
    }

    /// [`PolicyDraws::act`] with the policy's `logits` for this step already
    /// computed (by [`Inference::logits_rows`], after [`check_obs`]).
    pub fn act_with(
        &mut self,
        policy: &dyn Inference,
        logits: &[f64],
        t: usize,
    ) -> anyhow::Result<usize> {
        self.logits.copy_from_slice(logits);
        self.choose(policy, t)
    }

    /// The action from `self.logits`: refused if not numbers, else π = softmax,
    /// then its argmax or a draw from the action stream.
    fn choose(&mut self, policy: &dyn Inference, t: usize) -> anyhow::Result<usize> {
        // A model brought from elsewhere can answer NaN (or fail to run): refuse, as for NaN input.
        if self
            .logits
            .iter()
            .any(|l| l.is_nan() || *l == f64::INFINITY)
        {
            anyhow::bail!(
                "the {} policy returned logits {:?} at step {t}: refusing to act on them",
                policy.kind(),
                self.logits
            );
        }
        policy::softmax(&self.logits, &mut self.probs);
        Ok(if self.greedy {
            policy::argmax(&self.probs)
        } else {
            rng::categorical(&mut self.actions, &self.probs)
        })
    }

    /// [`Actor::act_levels`] with `policy`.
    pub fn act_levels(
        &mut self,
        policy: &mut dyn Inference,
        obs: &[f64],
        t: usize,
        command: &mut [f64],
    ) -> anyhow::Result<()> {
        if !policy.continuous() {
            anyhow::bail!(
                "the {} policy chooses among discrete actions, but the plant's actions are continuous commands",
                policy.kind()
            );
        }
        // For a continuous policy the output is the mean command.
        self.forward(policy, obs, t)?;
        if self.logits.iter().any(|l| !l.is_finite()) {
            anyhow::bail!(
                "the {} policy returned the command {:?} at step {t}: refusing to act on it",
                policy.kind(),
                self.logits
            );
        }
        command.copy_from_slice(&self.logits);
        if !self.greedy
            && let Some(log_std) = policy.log_std()
        {
            // u = μ + σ ε, ε ~ N(0, 1), one draw per dimension in order.
            for (u, ls) in command.iter_mut().zip(log_std) {
                *u += ls.exp() * rng::normal(&mut self.actions);
            }
        }
        Ok(())
    }
}

/// Refuses a non-finite observation: a policy fed NaN still returns
/// confident-looking outputs.
pub fn check_obs(obs: &[f64], t: usize) -> anyhow::Result<()> {
    if let Some(i) = obs.iter().position(|x| !x.is_finite()) {
        anyhow::bail!(
            "observation {i} at step {t} is {}: not a number a policy can act on (a sensor fault or noise overflowed it, or the plant diverged); refusing to act on it",
            obs[i]
        );
    }
    Ok(())
}

impl Actor for PolicyActor<'_> {
    fn act(&mut self, obs: &[f64], t: usize) -> anyhow::Result<usize> {
        self.draws.act(self.policy, obs, t)
    }
    fn act_levels(&mut self, obs: &[f64], t: usize, command: &mut [f64]) -> anyhow::Result<()> {
        self.draws.act_levels(self.policy, obs, t, command)
    }
    fn begin_episode(&mut self) {
        self.policy.reset_state();
    }
    fn probs(&self) -> &[f64] {
        &self.draws.probs
    }
    fn readout(&self) -> Option<&[f64]> {
        self.policy.last_readout()
    }
}

/// Uniformly random actions from a seeded stream.
pub struct RandomActor {
    rng: Rng,
    num_actions: u64,
    /// A continuous plant's box: commands uniform in `[low, high]` per actuator.
    bounds: Option<crate::plant::model::ActionBox>,
}

impl RandomActor {
    /// Uniform over `0..num_actions`, drawing from `rng`.
    pub fn new(rng: Rng, num_actions: usize) -> Self {
        RandomActor {
            rng,
            num_actions: num_actions as u64,
            bounds: None,
        }
    }

    /// Uniform over `spec`'s actions: its discrete actions, or commands
    /// uniform in its `[action_space]` box (Gymnasium's `action_space.sample()`).
    pub fn for_plant(rng: Rng, spec: &crate::plant::PlantSpec) -> Self {
        RandomActor {
            bounds: spec.action_box().cloned(),
            ..RandomActor::new(rng, spec.num_actions())
        }
    }
}

impl Actor for RandomActor {
    fn act_levels(&mut self, _obs: &[f64], _t: usize, command: &mut [f64]) -> anyhow::Result<()> {
        let Some(b) = &self.bounds else {
            anyhow::bail!(
                "this random controller was built for a discrete action set; build it with RandomActor::for_plant"
            );
        };
        for ((u, lo), hi) in command.iter_mut().zip(&b.low).zip(&b.high) {
            *u = rng::uniform(&mut self.rng, *lo, *hi);
        }
        Ok(())
    }
    fn act(&mut self, _obs: &[f64], _t: usize) -> anyhow::Result<usize> {
        use rand::Rng as _;
        // Plain rejection keeps the draw exactly uniform.
        let n = self.num_actions.max(1);
        let zone = u64::MAX - (u64::MAX % n);
        loop {
            let v = self.rng.next_u64();
            if v < zone {
                return Ok((v % n) as usize);
            }
        }
    }
}

/// Always the same action (`rollout --policy zero` uses the plant's no-op
/// action); on a continuous plant, the zero command.
pub struct ConstantActor(pub usize);

impl Actor for ConstantActor {
    fn act(&mut self, _obs: &[f64], _t: usize) -> anyhow::Result<usize> {
        Ok(self.0)
    }
    fn act_levels(&mut self, _obs: &[f64], _t: usize, command: &mut [f64]) -> anyhow::Result<()> {
        command.fill(0.0);
        Ok(())
    }
}

/// Replays a fixed action sequence (indices, or continuous commands); the
/// last action repeats when it runs out.
pub struct ScriptedActor {
    actions: Vec<usize>,
    commands: Vec<Vec<f64>>,
}

impl ScriptedActor {
    /// A script of action indices (must not be empty).
    pub fn new(actions: Vec<usize>) -> anyhow::Result<Self> {
        if actions.is_empty() {
            anyhow::bail!("an action script needs at least one action");
        }
        Ok(ScriptedActor {
            actions,
            commands: Vec::new(),
        })
    }

    /// A script of continuous commands, one per step (must not be empty).
    pub fn commands(commands: Vec<Vec<f64>>) -> anyhow::Result<Self> {
        if commands.is_empty() {
            anyhow::bail!("an action script needs at least one command");
        }
        Ok(ScriptedActor {
            actions: Vec::new(),
            commands,
        })
    }

    /// Reads a script for `spec`: action indices ([`ScriptedActor::from_file`])
    /// on a discrete plant, commands ([`ScriptedActor::from_file_commands`]) on
    /// a continuous one.
    pub fn for_plant(path: &str, spec: &crate::plant::PlantSpec) -> anyhow::Result<Self> {
        match spec.action_box() {
            Some(b) => Self::from_file_commands(path, b.low.len()),
            None => Self::from_file(path, spec.num_actions()),
        }
    }

    /// Reads a continuous script: one line of `dims` comma-separated numbers
    /// per step; blank lines and `#` comments ignored. Values outside the
    /// plant's bounds are allowed (the env clips them); NaN is not.
    pub fn from_file_commands(path: &str, dims: usize) -> anyhow::Result<Self> {
        let text =
            crate::plant::spec::read_text_capped(std::path::Path::new(path), "action script")?;
        let mut out = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let t = line.split('#').next().unwrap_or("").trim();
            if t.is_empty() {
                continue;
            }
            let row = t
                .split(',')
                .map(|v| {
                    let v = v.trim();
                    v.parse::<f64>()
                        .ok()
                        .filter(|x| !x.is_nan())
                        .ok_or_else(|| anyhow::anyhow!("{path}:{}: `{v}` is not a number", i + 1))
                })
                .collect::<anyhow::Result<Vec<f64>>>()?;
            if row.len() != dims {
                anyhow::bail!(
                    "{path}:{}: {} value(s), but the plant takes {dims} command(s) per step (one per actuator, comma-separated)",
                    i + 1,
                    row.len()
                );
            }
            out.push(row);
        }
        if out.is_empty() {
            anyhow::bail!("{path}: the action script is empty");
        }
        Self::commands(out)
    }

    /// Reads a script file: one action index per line; blank lines and `#` comments ignored.
    pub fn from_file(path: &str, num_actions: usize) -> anyhow::Result<Self> {
        // Capped like plant files: `/dev/zero` or a huge file is refused, not read.
        let text =
            crate::plant::spec::read_text_capped(std::path::Path::new(path), "action script")?;
        let mut out = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let t = line.split('#').next().unwrap_or("").trim();
            if t.is_empty() {
                continue;
            }
            let a: usize = t
                .parse()
                .map_err(|_| anyhow::anyhow!("{path}:{}: `{t}` is not an action index", i + 1))?;
            if a >= num_actions {
                anyhow::bail!(
                    "{path}:{}: action {a} is out of range (the plant has {num_actions} actions)",
                    i + 1
                );
            }
            out.push(a);
        }
        if out.is_empty() {
            anyhow::bail!("{path}: the action script is empty");
        }
        Self::new(out)
    }
}

impl Actor for ScriptedActor {
    fn act(&mut self, _obs: &[f64], t: usize) -> anyhow::Result<usize> {
        let Some(last) = self.actions.last() else {
            anyhow::bail!(
                "this script holds continuous commands, but the plant's actions are discrete"
            );
        };
        Ok(*self.actions.get(t).unwrap_or(last))
    }
    fn act_levels(&mut self, _obs: &[f64], t: usize, command: &mut [f64]) -> anyhow::Result<()> {
        let Some(last) = self.commands.last() else {
            anyhow::bail!(
                "this script holds action indices, but the plant's actions are continuous commands"
            );
        };
        command.copy_from_slice(self.commands.get(t).unwrap_or(last));
        Ok(())
    }
}
