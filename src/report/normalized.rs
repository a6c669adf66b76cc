//! Normalised scores across plants: one number per agent for the suite.
//!
//! Each plant gets two anchors computed by the report itself (a pure function
//! of the plant and the code, like the random baseline of the hardware
//! section): the uniformly random policy, and the best classical controller
//! of [`crate::control::CONTROLLERS`] that the plant supports (its greedy
//! return), both over the matrix's evaluation episodes (evaluation seed 0,
//! σ = 0) on the backend the plant's first agent ran. A training seed's
//! normalised score is
//!
//! ```text
//! (R − R_random) / (R_classical − R_random)
//! ```
//!
//! on its σ-level-zero (Table I) mean return: 0 is random, 1 is the best
//! classical controller, above 1 beats it. Across plants, per agent: the
//! interquartile mean with a 95% stratified-bootstrap interval (plants as
//! strata, rliable's recipe for Atari-style human-normalised scores) and a
//! performance profile (the fraction of (plant, seed) runs scoring ≥ τ).
//! Plants without a classical controller, or whose controller does not beat
//! random, have no scale and are listed as left out.

use std::fmt::Write as _;
use std::sync::Arc;

use super::Study;
use super::stats::{self, Bootstrap, Interval};
use super::tables::{per_seed, table1_sigma};
use crate::episode::{NoObserver, RandomActor, Start, run_episode};
use crate::eval::{self, EvalSetup, eval_episode_seed};
use crate::noise::NoiseConfig;
use crate::plant::{Backend, Env, PlantSpec, spec};
use crate::rng;

/// The two anchors of one plant.
#[derive(Debug, Clone)]
pub struct Anchors {
    /// Plant name.
    pub plant: String,
    /// Mean return of uniformly random actions.
    pub random: f64,
    /// Mean return of the best classical controller (`None`: the plant has none).
    pub classical: Option<(String, f64)>,
    /// The anchors are the committed reference scores of the protocol
    /// ([`crate::protocol`]); false: computed by the same protocol, for a
    /// plant (or plant file version, or backend) the file does not hold.
    pub fixed: bool,
}

impl Anchors {
    /// The normalised score of return `r`, if this plant has a scale.
    pub fn normalise(&self, r: f64) -> Option<f64> {
        let (_, c) = self.classical.as_ref()?;
        let span = c - self.random;
        (span > 1e-9).then(|| (r - self.random) / span)
    }
}

/// One agent's per-seed normalised scores, per plant: (plant, scores).
pub type AgentScores = Vec<(String, Vec<f64>)>;

/// Every agent's normalised scores, per plant.
#[derive(Debug, Clone)]
pub struct Normalized {
    /// Per plant of the study, in order.
    pub anchors: Vec<Anchors>,
    /// Per agent label: (plant, per-seed scores) for the plants with a scale.
    pub agents: Vec<(String, AgentScores)>,
}

/// The anchors of `plant` (a name or plant file) on `backend` over `episodes` episodes.
///
/// The random policy and each controller run on a thread of their own, and a
/// controller's episodes run through [`eval::evaluate`] (in lock-step where the
/// plant's copies share a rapier world; a PID one at a time): each anchor's
/// episodes and their sum are those of running them one after another, so
/// the anchors do not depend on either (`cpsbench report` spent ~70% of its
/// time here one episode at a time).
pub fn anchors(plant: &str, backend: Backend, episodes: usize) -> anyhow::Result<Anchors> {
    anchors_under(plant, backend, &NoiseConfig::default(), episodes)
}

/// [`anchors`] under `noise` (a difficulty level, say) instead of the plant as
/// its file gives it.
pub fn anchors_under(
    plant: &str,
    backend: Backend,
    noise: &NoiseConfig,
    episodes: usize,
) -> anyhow::Result<Anchors> {
    let spec = Arc::new(spec::resolve(plant)?);
    let name = spec.model().name.clone();
    let (random, controllers) = std::thread::scope(|scope| {
        let random = scope.spawn(|| random_return(&spec, backend, noise, episodes));
        let controllers: Vec<_> = crate::control::CONTROLLERS
            .iter()
            .map(|&c| scope.spawn(|| controller_return(c, &spec, backend, noise, episodes)))
            .collect();
        let controllers: Vec<anyhow::Result<Option<f64>>> =
            controllers.into_iter().map(join).collect();
        (join(random), controllers)
    });
    let random = random?;
    let mut classical: Option<(String, f64)> = None;
    for (name, r) in crate::control::CONTROLLERS.iter().zip(controllers) {
        // A controller the plant has no settings for is simply not an anchor.
        let Some(r) = r? else { continue };
        if classical.as_ref().is_none_or(|(_, best)| r > *best) {
            classical = Some((name.to_string(), r));
        }
    }
    Ok(Anchors {
        plant: name,
        random,
        classical,
        fixed: false,
    })
}

/// The anchors every normalised score of `plant` uses: the protocol's
/// committed reference scores when they are for this plant file and
/// `backend` is rapier, else computed by the protocol (same episodes, seeds
/// and controllers), so a score never depends on the matrix it came from.
pub fn protocol_anchors(plant: &str, backend: Backend) -> anyhow::Result<Anchors> {
    protocol_anchors_at(plant, backend, "none")
}

/// [`protocol_anchors`] at difficulty `level` of the plant file (`none`: no level).
pub fn protocol_anchors_at(plant: &str, backend: Backend, level: &str) -> anyhow::Result<Anchors> {
    if backend == Backend::Rapier
        && let Some(r) = crate::protocol::reference(plant, level)?
    {
        return Ok(Anchors {
            plant: r.plant,
            random: r.random,
            classical: r.classical.zip(r.classical_return),
            fixed: true,
        });
    }
    let noise = NoiseConfig {
        level: (level != "none").then(|| level.to_string()),
        ..Default::default()
    };
    anchors_under(plant, backend, &noise, crate::protocol::EPISODES)
}

/// The thread's result; its panic, if it panicked, goes on in the caller.
fn join<T>(h: std::thread::ScopedJoinHandle<'_, T>) -> T {
    h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))
}

/// Mean return of uniformly random actions over the evaluation episode seeds.
fn random_return(
    spec: &Arc<PlantSpec>,
    backend: Backend,
    noise: &NoiseConfig,
    episodes: usize,
) -> anyhow::Result<f64> {
    let mut env = Env::new(spec.clone(), backend, noise)?;
    let mut total = 0.0;
    for e in 0..episodes {
        let s = eval_episode_seed(0, 0, e);
        let mut actor = RandomActor::for_plant(rng::stream(s, "random-actions"), spec);
        total += run_episode(&mut env, &mut actor, Start::Seed(s), &mut NoObserver)?.ret;
    }
    Ok(total / episodes.max(1) as f64)
}

/// Greedy mean return of controller `name` over the evaluation episode seeds
/// (evaluation seed 0, σ = 0); `None` if the plant has no settings for it.
fn controller_return(
    name: &str,
    spec: &Arc<PlantSpec>,
    backend: Backend,
    noise: &NoiseConfig,
    episodes: usize,
) -> anyhow::Result<Option<f64>> {
    let Ok(mut c) = crate::control::build(name, spec, backend) else {
        return Ok(None);
    };
    let setup = EvalSetup {
        spec: spec.clone(),
        backend,
        base_noise: noise.clone(),
        sigma: 0.0,
        sigma_index: 0,
        seed: 0,
        greedy: true,
        hardware: None,
        challenge: String::new(),
    };
    Ok(Some(
        eval::evaluate(c.as_mut(), &setup, episodes.max(1))?.mean_return,
    ))
}

/// The normalised scores of every agent of `study`.
pub fn normalized(study: &Study) -> anyhow::Result<Normalized> {
    let sigma = table1_sigma(study);
    let mut anchors_all = Vec::new();
    let mut agents: Vec<(String, AgentScores)> = Vec::new();
    for plant in &study.plants {
        let backend = plant
            .series
            .first()
            .and_then(|s| study.meta.agents.get(&s.agent))
            .map_or(Backend::default(), |c| c.backend);
        let a = protocol_anchors(&plant.source, backend)?;
        for se in &plant.series {
            let scores: Vec<f64> = per_seed(se, sigma, |r| r.mean_return)
                .into_iter()
                .filter_map(|r| a.normalise(r))
                .collect();
            if scores.is_empty() {
                continue;
            }
            match agents.iter_mut().find(|(l, _)| *l == se.label) {
                Some((_, v)) => v.push((plant.name.clone(), scores)),
                None => agents.push((se.label.clone(), vec![(plant.name.clone(), scores)])),
            }
        }
        anchors_all.push(a);
    }
    Ok(Normalized {
        anchors: anchors_all,
        agents,
    })
}

/// τ grid of the normalised performance profile.
pub fn profile_taus() -> Vec<f64> {
    (0..=150).map(|i| i as f64 / 100.0).collect()
}

/// IQM and its stratified-bootstrap interval of one agent's scores.
pub fn aggregate(
    scores: &[(String, Vec<f64>)],
    seed: u64,
    stream: &str,
) -> (f64, Option<Interval>) {
    let strata: Vec<&[f64]> = scores.iter().map(|(_, v)| v.as_slice()).collect();
    let s = stats::summarize(
        &strata,
        &Bootstrap {
            seed,
            ..Bootstrap::default()
        },
        stream,
    );
    (s.iqm, s.iqm_ci)
}

/// The `summary.md` section; `stem` names the profile figure.
pub fn section(n: &Normalized, study: &Study, stem: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\n## Normalised scores across plants\n");
    let _ = writeln!(
        s,
        "Score = (R − R_random) / (R_classical − R_random) on each training seed's σ = {} mean return: 0 is the uniformly random policy, 1 the best classical controller of the plant (greedy). The anchors are the fixed reference scores of evaluation protocol v{} (`cpsbench protocol`; {} episodes, evaluation seed 0, σ = 0, `{}`), so a score does not depend on which agents or how many evaluation episodes this matrix has. Across plants: IQM with a 95% stratified-bootstrap interval (plants as strata).\n",
        super::fmt_sigma(table1_sigma(study)),
        crate::protocol::VERSION,
        crate::protocol::EPISODES,
        crate::protocol::FILE,
    );
    let _ = writeln!(s, "| plant | random | best classical | scale | anchors |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for a in &n.anchors {
        let (cls, scale) = match &a.classical {
            Some((name, r)) if a.normalise(*r).is_some() => (format!("{r:.2} ({name})"), "yes"),
            Some((name, r)) => (format!("{r:.2} ({name})"), "no: not above random"),
            None => ("—".to_string(), "no classical controller"),
        };
        let source = if a.fixed {
            "reference"
        } else {
            "computed (not in the reference file)"
        };
        let _ = writeln!(
            s,
            "| {} | {:.2} | {cls} | {scale} | {source} |",
            a.plant, a.random
        );
    }
    let plants: Vec<&str> = n
        .anchors
        .iter()
        .filter(|a| {
            a.classical
                .as_ref()
                .is_some_and(|(_, r)| a.normalise(*r).is_some())
        })
        .map(|a| a.plant.as_str())
        .collect();
    if plants.is_empty() || n.agents.is_empty() {
        let _ = writeln!(s, "\nNo plant has a scale: no normalised scores.");
        return s;
    }
    let _ = write!(s, "\n| agent | actions | IQM [95% CI] | mean |");
    for p in &plants {
        let _ = write!(s, " {p} |");
    }
    let _ = write!(s, "\n|---|---|---|---|");
    for _ in &plants {
        let _ = write!(s, "---|");
    }
    let _ = writeln!(s);
    for (label, scores) in &n.agents {
        let (iqm, ci) = aggregate(scores, study.meta.seed, &format!("normalised/{label}"));
        let all: Vec<f64> = scores.iter().flat_map(|(_, v)| v.iter().copied()).collect();
        let ci = ci.map_or_else(|| "n/a".into(), |c| format!("[{:.3}, {:.3}]", c.lo, c.hi));
        let _ = write!(
            s,
            "| {label} | {} | {iqm:.3} {ci} | {:.3} |",
            study.actions_of(label),
            stats::mean(&all)
        );
        for p in &plants {
            match scores.iter().find(|(q, _)| q == p) {
                Some((_, v)) => {
                    let _ = write!(s, " {:.3} |", stats::mean(v));
                }
                None => {
                    let _ = write!(s, " — |");
                }
            }
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(
        s,
        "\n![normalised performance profile]({stem}.png)\n\nThe profile: for each agent, the fraction of its (plant, seed) runs with a normalised score ≥ τ."
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{PolicyActor, ReadoutStream};

    /// Each anchor equals, bit for bit, its episodes run one after another on
    /// one env (the way they were computed before threads and lock-step):
    /// CartPole (LQR and PID: one runs in lock-step, one alone), a swing-up
    /// plant with the energy controller, and a contact plant (no sharing).
    #[test]
    fn anchors_equal_their_episodes_run_one_by_one() {
        let episodes = 24;
        for plant in ["cartpole", "pendulum", "ball-beam"] {
            let spec = Arc::new(spec::resolve(plant).unwrap());
            let a = anchors(plant, Backend::Rapier, episodes).unwrap();
            let mut best: Option<(String, f64)> = None;
            for name in crate::control::CONTROLLERS {
                let Ok(mut c) = crate::control::build(name, &spec, Backend::Rapier) else {
                    continue;
                };
                let mut env = Env::new(spec.clone(), Backend::Rapier, &Default::default()).unwrap();
                let mut total = 0.0;
                for e in 0..episodes {
                    let s = eval_episode_seed(0, 0, e);
                    let mut actor = PolicyActor::new(
                        c.as_mut(),
                        rng::stream(s, "controller-actions"),
                        ReadoutStream::SharedWithActions,
                        true,
                    );
                    total += run_episode(&mut env, &mut actor, Start::Seed(s), &mut NoObserver)
                        .unwrap()
                        .ret;
                }
                let r = total / episodes as f64;
                if best.as_ref().is_none_or(|(_, b)| r > *b) {
                    best = Some((name.to_string(), r));
                }
            }
            let want = best.map(|(n, r)| (n, r.to_bits()));
            let got = a.classical.map(|(n, r)| (n, r.to_bits()));
            assert_eq!(got, want, "{plant}");
            assert!(want.is_some(), "{plant} has a controller anchor");
            let random =
                random_return(&spec, Backend::Rapier, &NoiseConfig::default(), episodes).unwrap();
            assert_eq!(a.random.to_bits(), random.to_bits(), "{plant}");
        }
    }
}
