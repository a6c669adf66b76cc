//! Running episodes with a fixed (non-learning) controller, and dumping them.
//!
//! Used by `cpsbench rollout`: random, zero and scripted controllers, or a
//! trained policy; per-step CSV dumps with true state and observation side by
//! side, so measurement noise is visible as the gap between them.

use std::fmt::Write as _;

use crate::io::fmt_f64;
use crate::plant::Env;
use crate::rng::{self, Rng};

/// A controller that picks an action from the observation.
pub enum Controller {
    /// Uniformly random actions from a seeded stream.
    Random(Rng),
    /// Always the plant's no-op action (all actuator levels zero), or action 0 if it has none.
    Zero(usize),
    /// Replays a fixed action sequence, one per line of a file; the last action repeats if it runs out.
    Scripted(Vec<usize>),
    /// A trained policy, with its own action-sampling stream (`greedy` takes the argmax).
    Policy {
        /// The policy.
        policy: Box<dyn crate::policy::Policy>,
        /// Sampling stream.
        rng: Rng,
        /// Argmax instead of sampling.
        greedy: bool,
        /// π(·|s) of the last action, for recordings.
        last_probs: Vec<f64>,
    },
}

impl Controller {
    /// Picks the action for step `t` given observation `obs`.
    pub fn act(&mut self, t: usize, obs: &[f64], num_actions: usize) -> usize {
        match self {
            Controller::Random(r) => (r.next_u64_mod(num_actions as u64)) as usize,
            Controller::Zero(a) => *a,
            Controller::Scripted(v) => *v.get(t).or(v.last()).unwrap_or(&0),
            Controller::Policy {
                policy,
                rng,
                greedy,
                last_probs,
            } => {
                *last_probs = crate::policy::probabilities(policy.as_mut(), obs, Some(rng));
                if *greedy {
                    crate::policy::argmax(last_probs)
                } else {
                    rng::categorical(rng, last_probs)
                }
            }
        }
    }

    /// π(·|s) behind the last action (empty for controllers without a distribution).
    pub fn last_probs(&self) -> &[f64] {
        match self {
            Controller::Policy { last_probs, .. } => last_probs,
            _ => &[],
        }
    }

    /// The raw readout ⟨O⟩ behind the last action, for a VQC policy.
    pub fn last_readout(&self) -> Option<&[f64]> {
        match self {
            Controller::Policy { policy, .. } => policy.last_readout(),
            _ => None,
        }
    }
}

trait NextMod {
    fn next_u64_mod(&mut self, n: u64) -> u64;
}
impl NextMod for Rng {
    fn next_u64_mod(&mut self, n: u64) -> u64 {
        use rand::Rng as _;
        // Lemire-free simple rejection keeps the draw exactly uniform.
        let zone = u64::MAX - (u64::MAX % n);
        loop {
            let v = self.next_u64();
            if v < zone {
                return v % n;
            }
        }
    }
}

/// Reads a scripted action file: one action index per line; blank lines and `#` comments ignored.
pub fn read_script(path: &str, num_actions: usize) -> anyhow::Result<Vec<usize>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("cannot read action script {path}: {e}"))?;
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
    Ok(out)
}

/// The seed of episode `episode` of a run seeded with `seed`.
pub fn episode_seed(seed: u64, episode: u64) -> u64 {
    rng::mix(rng::mix(seed) ^ episode)
}

/// Outcome of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeResult {
    /// Sum of rewards.
    pub ret: f64,
    /// Steps taken.
    pub length: usize,
    /// Ended by termination.
    pub terminated: bool,
    /// Ended by the horizon.
    pub truncated: bool,
    /// Ended by divergence.
    pub diverged: bool,
}

/// A CSV dump being built: one row per step (step 0 is the reset state, with no action).
pub struct Dump {
    /// CSV text.
    pub text: String,
}

impl Dump {
    /// Starts a dump with the header for `env`'s state and observation names.
    pub fn new(env: &Env) -> Self {
        let mut h = String::from("episode,step");
        for n in env.spec().state_names() {
            let _ = write!(h, ",true_{n}");
        }
        for n in env.spec().obs_names() {
            let _ = write!(h, ",obs_{n}");
        }
        h.push_str(",action,reward,terminated,truncated\n");
        Dump { text: h }
    }
    #[allow(clippy::too_many_arguments)]
    fn row(
        &mut self,
        ep: usize,
        t: usize,
        env: &Env,
        action: Option<usize>,
        reward: f64,
        term: bool,
        trunc: bool,
    ) {
        let _ = write!(self.text, "{ep},{t}");
        for v in env.true_state() {
            let _ = write!(self.text, ",{}", fmt_f64(*v));
        }
        for v in env.obs() {
            let _ = write!(self.text, ",{}", fmt_f64(*v));
        }
        match action {
            Some(a) => {
                let _ = writeln!(self.text, ",{a},{},{term},{trunc}", fmt_f64(reward));
            }
            None => self.text.push_str(",,,false,false\n"),
        }
    }
}

/// Runs one episode of `ctrl` on `env`, from `init` if given, optionally dumping
/// rows and calling `on_step(env, action, probs, readout, reward)` after the
/// reset and every step (recordings hook in here).
pub fn run_episode(
    env: &mut Env,
    ctrl: &mut Controller,
    seed: u64,
    init: Option<&[f64]>,
    episode: usize,
    mut dump: Option<&mut Dump>,
    mut on_step: impl FnMut(&mut Env, Option<usize>, &[f64], Option<&[f64]>, f64),
) -> anyhow::Result<EpisodeResult> {
    let mut obs = match init {
        Some(s) => env.reset_to(s, seed)?,
        None => env.reset(seed),
    };
    if let Some(d) = dump.as_deref_mut() {
        d.row(episode, 0, env, None, 0.0, false, false);
    }
    on_step(env, None, &[], None, 0.0);
    let n = env.num_actions();
    let mut res = EpisodeResult {
        ret: 0.0,
        length: 0,
        terminated: false,
        truncated: false,
        diverged: false,
    };
    loop {
        let a = ctrl.act(res.length, &obs, n);
        let st = env.step(a)?;
        res.ret += st.reward;
        res.length += 1;
        if let Some(d) = dump.as_deref_mut() {
            d.row(
                episode,
                res.length,
                env,
                Some(a),
                st.reward,
                st.terminated,
                st.truncated,
            );
        }
        on_step(
            env,
            Some(a),
            ctrl.last_probs(),
            ctrl.last_readout(),
            st.reward,
        );
        obs = st.obs;
        if st.terminated || st.truncated {
            res.terminated = st.terminated;
            res.truncated = st.truncated;
            res.diverged = st.diverged;
            return Ok(res);
        }
    }
}

/// Mean and (population) standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}
