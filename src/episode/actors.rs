//! The actors cpsbench ships: a trained policy (sampled or greedy), uniform
//! random actions, a constant action and a scripted action sequence.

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
    actions: Rng,
    readout: ReadoutStream,
    greedy: bool,
    logits: Vec<f64>,
    probs: Vec<f64>,
}

impl<'a> PolicyActor<'a> {
    /// `policy` acting with action draws from `actions`; `greedy` takes the argmax instead.
    pub fn new(
        policy: &'a mut dyn Inference,
        actions: Rng,
        readout: ReadoutStream,
        greedy: bool,
    ) -> Self {
        let k = policy.num_actions();
        PolicyActor {
            policy,
            actions,
            readout,
            greedy,
            logits: vec![0.0; k],
            probs: vec![0.0; k],
        }
    }
}

impl Actor for PolicyActor<'_> {
    fn act(&mut self, obs: &[f64], t: usize) -> anyhow::Result<usize> {
        // A policy fed NaN still returns confident-looking probabilities: refuse.
        if let Some(i) = obs.iter().position(|x| !x.is_finite()) {
            anyhow::bail!(
                "observation {i} at step {t} is {}: not a number a policy can act on (a sensor fault or noise overflowed it, or the plant diverged); refusing to act on it",
                obs[i]
            );
        }
        let noise = match &mut self.readout {
            ReadoutStream::Own(r) => r,
            ReadoutStream::SharedWithActions => &mut self.actions,
        };
        self.policy.logits(obs, Some(noise), &mut self.logits);
        // A model brought from elsewhere can answer NaN (or fail to run): refuse, as for NaN input.
        if self
            .logits
            .iter()
            .any(|l| l.is_nan() || *l == f64::INFINITY)
        {
            anyhow::bail!(
                "the {} policy returned logits {:?} at step {t}: refusing to act on them",
                self.policy.kind(),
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
    fn probs(&self) -> &[f64] {
        &self.probs
    }
    fn readout(&self) -> Option<&[f64]> {
        self.policy.last_readout()
    }
}

/// Uniformly random actions from a seeded stream.
pub struct RandomActor {
    rng: Rng,
    num_actions: u64,
}

impl RandomActor {
    /// Uniform over `0..num_actions`, drawing from `rng`.
    pub fn new(rng: Rng, num_actions: usize) -> Self {
        RandomActor {
            rng,
            num_actions: num_actions as u64,
        }
    }
}

impl Actor for RandomActor {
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

/// Always the same action (`rollout --policy zero` uses the plant's no-op action).
pub struct ConstantActor(pub usize);

impl Actor for ConstantActor {
    fn act(&mut self, _obs: &[f64], _t: usize) -> anyhow::Result<usize> {
        Ok(self.0)
    }
}

/// Replays a fixed action sequence; the last action repeats when it runs out.
pub struct ScriptedActor(Vec<usize>);

impl ScriptedActor {
    /// A script of action indices (must not be empty).
    pub fn new(actions: Vec<usize>) -> anyhow::Result<Self> {
        if actions.is_empty() {
            anyhow::bail!("an action script needs at least one action");
        }
        Ok(ScriptedActor(actions))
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
        Ok(ScriptedActor(out))
    }
}

impl Actor for ScriptedActor {
    fn act(&mut self, _obs: &[f64], t: usize) -> anyhow::Result<usize> {
        Ok(*self.0.get(t).unwrap_or(&self.0[self.0.len() - 1]))
    }
}
