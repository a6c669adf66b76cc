//! Evaluation episodes in lock-step: `batch` envs of one [`EnvBatch`], each
//! running one episode at a time. Every round, each env in an episode asks
//! the policy for its action and begins its step; one physics step moves
//! them all; each completes its step, and an env whose episode ended starts
//! the next episode not yet run. Episode `e` draws only from the streams of
//! its own seed, exactly as [`super::evaluate_episode`] draws them, so
//! which env runs it and when changes nothing.

use crate::episode::{Episode, PolicyDraws, ReadoutStream, check_obs};
use crate::noise::NoiseConfig;
use crate::plant::EnvBatch;
use crate::policy::Inference;
use crate::rng;

use super::EvalSetup;

/// An episode in flight on one env of the batch.
struct Flight {
    /// Episode index (its seed and its place in the results).
    e: usize,
    draws: PolicyDraws,
    ep: Episode,
    obs: Vec<f64>,
    reward: f64,
}

/// `batch` envs of `setup`'s condition.
pub(super) fn envs(setup: &EvalSetup, batch: usize) -> anyhow::Result<EnvBatch> {
    let noise = NoiseConfig {
        sigma: setup.sigma,
        ..setup.base_noise.clone()
    };
    EnvBatch::new(setup.spec.clone(), setup.backend, &noise, batch)
}

/// Runs episodes `0..episodes` of `setup` on the envs of `envs` in lock-step;
/// the results in episode order.
pub(super) fn run(
    policy: &mut dyn Inference,
    setup: &EvalSetup,
    episodes: usize,
    mut envs: EnvBatch,
) -> anyhow::Result<Vec<Episode>> {
    if let Some(h) = &setup.hardware {
        policy.set_gate_noise(h.noise)?;
    }
    let batch = envs.len();
    let width = setup.spec.action_box().map_or(0, |b| b.low.len());
    let mut command = vec![0.0; width];
    let mut done: Vec<Option<Episode>> = vec![None; episodes];
    let mut next = 0;
    let mut flights: Vec<Option<Flight>> = Vec::with_capacity(batch);
    for k in 0..batch {
        flights.push(launch(policy, setup, &mut envs, k, &mut next, episodes));
    }
    // One policy call for every episode in flight, where the policy batches
    // (asked once; a policy that answers `false` is asked row by row after).
    let k_out = policy.num_actions();
    let (mut rows, mut logits) = (Vec::new(), Vec::new());
    let mut try_rows = width == 0;
    while flights.iter().any(Option::is_some) {
        if try_rows {
            rows.clear();
            for f in flights.iter().flatten() {
                check_obs(&f.obs, f.ep.length)?;
                rows.extend_from_slice(&f.obs);
            }
            logits.resize(rows.len() / setup.spec.obs_dim() * k_out, 0.0);
            try_rows = policy.logits_rows(&rows, &mut logits);
        }
        let mut rows_out = logits.chunks_exact(k_out.max(1));
        for (k, slot) in flights.iter_mut().enumerate() {
            let Some(f) = slot else { continue };
            let t = f.ep.length;
            f.reward = if try_rows {
                let l = rows_out.next().expect("one row per flight");
                let action = f.draws.act_with(policy, l, t)?;
                envs.begin(k, action)?
            } else if width > 0 {
                f.draws.act_levels(policy, &f.obs, t, &mut command)?;
                envs.begin_levels(k, &command)?
            } else {
                let action = f.draws.act(policy, &f.obs, t)?;
                envs.begin(k, action)?
            };
        }
        envs.step_physics();
        complete_round(
            policy,
            setup,
            &mut envs,
            &mut flights,
            &mut done,
            &mut next,
            episodes,
        );
    }
    Ok(done
        .into_iter()
        .map(|d| d.expect("every episode ran"))
        .collect())
}

/// The second half of a round: every env in flight completes its step; an
/// ended episode is filed and its env starts the next one.
fn complete_round(
    policy: &mut dyn Inference,
    setup: &EvalSetup,
    envs: &mut EnvBatch,
    flights: &mut [Option<Flight>],
    done: &mut [Option<Episode>],
    next: &mut usize,
    episodes: usize,
) {
    for (k, slot) in flights.iter_mut().enumerate() {
        let Some(f) = slot.as_mut() else {
            continue;
        };
        let st = envs.complete(k, f.reward);
        f.ep.ret += st.reward;
        f.ep.length += 1;
        f.ep.violations += usize::from(st.violated);
        f.obs.copy_from_slice(envs.env(k).obs());
        if st.terminated || st.truncated {
            f.ep.terminated = st.terminated;
            f.ep.truncated = st.truncated;
            f.ep.diverged = st.diverged;
            done[f.e] = Some(f.ep);
            *slot = launch(policy, setup, envs, k, next, episodes);
        }
    }
}

/// Starts the next episode not yet run on env `k`, or parks the env when none is left.
fn launch(
    policy: &mut dyn Inference,
    setup: &EvalSetup,
    envs: &mut EnvBatch,
    k: usize,
    next: &mut usize,
    episodes: usize,
) -> Option<Flight> {
    if *next == episodes {
        envs.park(k);
        return None;
    }
    let e = *next;
    *next += 1;
    let s = setup.episode_seed(e);
    let obs = envs.env_mut(k).reset(s);
    policy.reset_state();
    Some(Flight {
        e,
        draws: PolicyDraws::new(
            policy.num_actions(),
            rng::stream(s, "eval-actions"),
            ReadoutStream::Own(rng::stream(s, "eval-readout")),
            setup.greedy,
        ),
        ep: Episode::default(),
        obs,
        reward: 0.0,
    })
}
