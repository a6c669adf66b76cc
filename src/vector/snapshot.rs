//! Snapshots of a [`VecEnv`]: what it takes to rebuild one that continues
//! exactly as the original would (pickle and deepcopy in Python).
//!
//! A sub-env is a pure function of its seeding and the actions of its current
//! episode, so a snapshot holds, per sub-env, the base seed, the episode index
//! and those actions, plus the batch's last outputs; [`VecEnv::restore`]
//! replays each sub-env's episode on a fresh env. Every random stream (noise,
//! faults, disturbances) is drawn again in the same order, so the copy's next
//! observations, rewards and flags equal the original's bit for bit. Floats
//! are stored as their bit patterns, so non-finite values survive JSON.
//!
//! The restored batch steps each sub-env in its own rapier world (sharing
//! needs plants that have not started): the same results, a little slower.

use serde::{Deserialize, Serialize};

use super::{Autoreset, Slot, VecEnv, VecEnvError};
use crate::episode::episode_seed;
use crate::plant::Env;

/// Format version of [`Snapshot`].
pub const SNAPSHOT_VERSION: u32 = 1;

/// One sub-env's place in its runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubSnapshot {
    /// Base seed of the current seeding.
    pub base_seed: u64,
    /// Episodes started since that seeding (the current one included).
    pub episodes: u64,
    /// The last step ended the episode.
    pub ended: bool,
    /// The actions of the current episode: action indices, or the commands
    /// `[steps × dims]` of a continuous plant, as f64 bit patterns.
    pub history: Vec<u64>,
}

/// Everything [`VecEnv::restore`] needs besides the envs themselves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// [`SNAPSHOT_VERSION`].
    pub version: u32,
    /// `next_step`, `same_step` or `disabled`.
    pub autoreset: String,
    /// Whether the batch has been reset.
    pub reset_done: bool,
    /// Per sub-env.
    pub subs: Vec<SubSnapshot>,
    /// The last call's rewards (bit patterns).
    pub rewards: Vec<u64>,
    /// The last call's flags.
    pub terminated: Vec<bool>,
    /// The last call's flags.
    pub truncated: Vec<bool>,
    /// The last call's flags.
    pub diverged: Vec<bool>,
    /// Which sub-envs ended at the last call (`SameStep`).
    pub ended_now: Vec<bool>,
    /// Their final observations (bit patterns, `[len × obs_dim]`).
    pub final_obs: Vec<u64>,
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn floats(v: &[u64]) -> Vec<f64> {
    v.iter().map(|b| f64::from_bits(*b)).collect()
}

fn mode_name(m: Autoreset) -> &'static str {
    match m {
        Autoreset::NextStep => "next_step",
        Autoreset::SameStep => "same_step",
        Autoreset::Disabled => "disabled",
    }
}

fn bad(why: String) -> VecEnvError {
    VecEnvError::Snapshot(why)
}

impl VecEnv {
    /// The snapshot [`VecEnv::restore`] rebuilds this batch from.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            version: SNAPSHOT_VERSION,
            autoreset: mode_name(self.autoreset).into(),
            reset_done: self.reset_done,
            subs: self
                .slots
                .iter()
                .map(|s| SubSnapshot {
                    base_seed: s.base_seed,
                    episodes: s.episodes,
                    ended: s.ended,
                    history: bits(&s.history),
                })
                .collect(),
            rewards: bits(&self.rewards),
            terminated: self.terminated.clone(),
            truncated: self.truncated.clone(),
            diverged: self.diverged.clone(),
            ended_now: self.ended_now.clone(),
            final_obs: bits(&self.final_obs),
        }
    }

    /// A batch of `envs` (fresh, of the plant and options the snapshot's
    /// batch had) in the state of `snap`: each sub-env's current episode
    /// replayed from its seed. A snapshot that does not fit the envs (wrong
    /// counts, lengths, actions out of range, an episode longer than the
    /// plant allows) is refused, naming what.
    pub fn restore(
        mut envs: Vec<Env>,
        threads: usize,
        snap: &Snapshot,
    ) -> Result<VecEnv, VecEnvError> {
        if snap.version != SNAPSHOT_VERSION {
            return Err(bad(format!(
                "version {} (this build reads {SNAPSHOT_VERSION})",
                snap.version
            )));
        }
        let n = envs.len();
        let obs_dim = envs.first().ok_or(VecEnvError::Empty)?.obs_dim();
        for (what, len, want) in [
            ("subs", snap.subs.len(), n),
            ("rewards", snap.rewards.len(), n),
            ("terminated", snap.terminated.len(), n),
            ("truncated", snap.truncated.len(), n),
            ("diverged", snap.diverged.len(), n),
            ("ended_now", snap.ended_now.len(), n),
            ("final_obs", snap.final_obs.len(), n * obs_dim),
        ] {
            if len != want {
                return Err(bad(format!("{what} has {len} values, expected {want}")));
            }
        }
        let autoreset = match snap.autoreset.as_str() {
            "next_step" => Autoreset::NextStep,
            "same_step" => Autoreset::SameStep,
            "disabled" => Autoreset::Disabled,
            other => return Err(bad(format!("autoreset mode {other:?}"))),
        };
        if snap.reset_done {
            for (i, (env, sub)) in envs.iter_mut().zip(&snap.subs).enumerate() {
                replay(env, sub).map_err(|why| bad(format!("sub-env {i}: {why}")))?;
            }
        } else if snap
            .subs
            .iter()
            .any(|s| s.episodes > 0 || !s.history.is_empty())
        {
            return Err(bad("episodes recorded before the first reset".into()));
        }
        let mut v = VecEnv::new(envs, threads)?;
        let k = v.obs_dim;
        for (i, (slot, sub)) in v.slots.iter_mut().zip(&snap.subs).enumerate() {
            let Slot {
                base_seed,
                episodes,
                ended,
                history,
                env,
            } = slot;
            (*base_seed, *episodes, *ended) = (sub.base_seed, sub.episodes, sub.ended);
            *history = floats(&sub.history);
            v.obs[i * k..(i + 1) * k].copy_from_slice(env.obs());
        }
        v.reset_done = snap.reset_done;
        v.autoreset = autoreset;
        v.rewards = floats(&snap.rewards);
        v.terminated.clone_from(&snap.terminated);
        v.truncated.clone_from(&snap.truncated);
        v.diverged.clone_from(&snap.diverged);
        v.ended_now.clone_from(&snap.ended_now);
        v.final_obs = floats(&snap.final_obs);
        Ok(v)
    }
}

/// Replays `sub`'s current episode on `env`.
fn replay(env: &mut Env, sub: &SubSnapshot) -> Result<(), String> {
    if sub.episodes == 0 {
        return Err("no episode started after the reset".into());
    }
    env.reset(episode_seed(sub.base_seed, sub.episodes - 1));
    let history = floats(&sub.history);
    let spec = env.spec().clone();
    if spec.is_continuous() {
        let dims = spec.action_width();
        if !history.len().is_multiple_of(dims) {
            return Err(format!(
                "{} command values is not a whole number of {dims}-wide commands",
                history.len()
            ));
        }
        for (t, u) in history.chunks(dims).enumerate() {
            env.advance_levels(u)
                .map_err(|e| format!("step {t} of the replay: {e}"))?;
        }
    } else {
        let n = env.num_actions();
        for (t, &a) in history.iter().enumerate() {
            if !(a >= 0.0 && a < n as f64 && a.fract() == 0.0) {
                return Err(format!(
                    "action {a} at step {t} is not one of 0 to {}",
                    n - 1
                ));
            }
            env.advance(a as usize)
                .map_err(|e| format!("step {t} of the replay: {e}"))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::noise::NoiseConfig;
    use crate::plant::{Backend, spec};

    fn envs(plant: &str, noise: &NoiseConfig, n: usize) -> Vec<Env> {
        let s = Arc::new(spec::resolve(plant).unwrap());
        (0..n)
            .map(|_| Env::new(s.clone(), Backend::Rapier, noise).unwrap())
            .collect()
    }

    /// One step of a fixed schedule (discrete indices or commands in the box).
    fn step(v: &mut VecEnv, t: usize) {
        let n = v.len();
        if v.env(0).spec().is_continuous() {
            let dims = v.env(0).spec().action_width();
            let u: Vec<f64> = (0..n * dims)
                .map(|i| ((t * 5 + i * 7) % 11) as f64 / 5.0 - 1.0)
                .collect();
            v.step_levels(&u).unwrap();
        } else {
            let k = v.num_actions();
            let a: Vec<i64> = (0..n).map(|i| ((t * 7 + i * 3) % 5 % k) as i64).collect();
            v.step(&a).unwrap();
        }
    }

    /// Everything a caller sees after a call, as bit patterns.
    fn seen(v: &VecEnv) -> Vec<u64> {
        let mut out = bits(v.obs());
        out.extend(bits(v.rewards()));
        for f in [v.terminated(), v.truncated(), v.diverged()] {
            out.extend(f.iter().map(|&b| b as u64));
        }
        let (fin, ended) = v.final_obs();
        out.extend(ended.iter().map(|&b| b as u64));
        for (i, e) in ended.iter().enumerate() {
            if *e {
                out.extend(bits(&fin[i * v.obs_dim()..(i + 1) * v.obs_dim()]));
            }
        }
        out.extend(v.episode_seeds());
        out.extend(v.steps().iter().map(|&s| s as u64));
        out
    }

    /// A copy taken at any step (through JSON) continues exactly as the
    /// original: shared worlds, a world per sub-env, continuous commands,
    /// noise streams, every autoreset mode, episodes of different lengths.
    #[test]
    fn a_restored_batch_continues_exactly_as_the_original() {
        let noisy = NoiseConfig {
            sigma: 0.05,
            process_noise: Some(vec![0.001]),
            sensor_dropout: 0.1,
            ..Default::default()
        };
        for (plant, noise) in [
            ("cartpole", NoiseConfig::default()),
            ("cartpole", noisy.clone()),
            ("pendulum-continuous", noisy),
            ("ball-beam", NoiseConfig::default()),
        ] {
            for mode in [Autoreset::NextStep, Autoreset::SameStep] {
                let mut a = VecEnv::new(envs(plant, &noise, 5), 2).unwrap();
                a.set_autoreset(mode);
                a.reset(Some(&[3, 4, 5, 6, 7])).unwrap();
                for t in 0..90 {
                    step(&mut a, t);
                    if t % 29 != 7 {
                        continue;
                    }
                    let json = serde_json::to_string(&a.snapshot()).unwrap();
                    let snap: Snapshot = serde_json::from_str(&json).unwrap();
                    let mut b = VecEnv::restore(envs(plant, &noise, 5), 2, &snap).unwrap();
                    assert_eq!(seen(&a), seen(&b), "{plant} {mode:?} at {t}: restored");
                    let mut a2 = VecEnv::restore(envs(plant, &noise, 5), 2, &a.snapshot()).unwrap();
                    for u in t + 1..t + 120 {
                        step(&mut a2, u);
                        step(&mut b, u);
                        assert_eq!(seen(&a2), seen(&b), "{plant} {mode:?}: from {t}, step {u}");
                    }
                }
                // The original itself goes on as its copies did.
                let snap = a.snapshot();
                let mut b = VecEnv::restore(envs(plant, &noise, 5), 1, &snap).unwrap();
                for u in 90..200 {
                    step(&mut a, u);
                    step(&mut b, u);
                    assert_eq!(seen(&a), seen(&b), "{plant} {mode:?}: step {u}");
                }
            }
        }
    }

    #[test]
    fn disabled_autoreset_and_unreset_batches_restore() {
        let mut a = VecEnv::new(envs("cartpole", &NoiseConfig::default(), 3), 1).unwrap();
        let fresh = VecEnv::restore(
            envs("cartpole", &NoiseConfig::default(), 3),
            1,
            &a.snapshot(),
        )
        .unwrap();
        assert_eq!(fresh.snapshot(), a.snapshot());
        a.set_autoreset(Autoreset::Disabled);
        a.reset(Some(&[1, 2, 3])).unwrap();
        for t in 0..40 {
            if let Some(i) = a.slots.iter().position(|s| s.ended) {
                let mut mask = vec![false; 3];
                mask[i] = true;
                a.reset_some(&mask, None).unwrap();
            }
            step(&mut a, t);
        }
        let b = VecEnv::restore(
            envs("cartpole", &NoiseConfig::default(), 3),
            1,
            &a.snapshot(),
        )
        .unwrap();
        assert_eq!(seen(&a), seen(&b));
        assert_eq!(a.snapshot(), b.snapshot());
    }

    #[test]
    fn snapshots_that_do_not_fit_are_refused_by_field() {
        let mut a = VecEnv::new(envs("cartpole", &NoiseConfig::default(), 2), 1).unwrap();
        a.reset(Some(&[1, 2])).unwrap();
        step(&mut a, 0);
        let fresh = || envs("cartpole", &NoiseConfig::default(), 2);
        let err = |s: &Snapshot| match VecEnv::restore(fresh(), 1, s) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("restored {s:?}"),
        };
        let good = a.snapshot();
        let mut s = good.clone();
        s.subs.pop();
        assert!(
            err(&s).contains("subs has 1 values, expected 2"),
            "{}",
            err(&s)
        );
        let mut s = good.clone();
        s.subs[1].history[0] = 7.0f64.to_bits();
        assert!(
            err(&s).contains("sub-env 1: action 7 at step 0"),
            "{}",
            err(&s)
        );
        let mut s = good.clone();
        s.subs[0].history = vec![0.0f64.to_bits(); 100_000];
        assert!(err(&s).contains("sub-env 0: step"), "{}", err(&s));
        let mut s = good.clone();
        s.autoreset = "sometimes".into();
        assert!(err(&s).contains("autoreset mode"), "{}", err(&s));
        let mut s = good;
        s.version = 99;
        assert!(err(&s).contains("version 99"), "{}", err(&s));
    }
}
