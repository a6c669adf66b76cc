//! Recordings: episodes and training runs as Rerun `.rrd` files that open
//! offline in the Rerun viewer (`rerun FILE.rrd`, or `cpsbench replay FILE.rrd`).
//!
//! A recording holds:
//! - `plant/<body>`: every body's shape (logged once, in its own frame) and its
//!   pose per frame; `plant/joints/<joint>`: each joint's anchors. A blueprint
//!   inside the file pins the plant view to bounds that hold every frame.
//! - `state/<name>/true` and `state/<name>/observed`: the true state x_t and
//!   the observation y_t the agent got (observations that are not a plain
//!   state dimension go to `obs/<name>`), so measurement noise, delay and
//!   dropouts show as the gap between the two curves.
//! - `action`, `action_prob/<a>`, `reward`, `return` (cumulative within the
//!   episode) and, for a VQC, `readout/<i>` (the raw ⟨O⟩).
//! - `log`: a text line when each episode starts and ends (seed, σ, return,
//!   terminated/truncated), and recording properties with the same metadata.
//! - For training recordings, `train/{return, return_ma10, loss, grad_norm, lr}`.
//!
//! ## Timelines
//! A *frame* is the reset state of an episode or the state after one step.
//! `step` numbers frames across the whole file, so several episodes in one
//! recording play one after another instead of on top of each other;
//! `sim_time` is `step · dt`; `episode` is the episode index. In a training
//! recording `step` counts the frames of every training episode, recorded or
//! not, so the learning curve and the recorded episodes share one axis.
//!
//! ## Cost
//! Per step the recorder only copies numbers into buffers; each episode is sent
//! as a handful of columnar chunks when it ends, and the file is encoded once
//! at the end and written atomically. Recording reads the environment and never
//! draws from a random stream, so results are bit-identical with and without it.

mod layout;
mod scene;
mod train;

pub use train::{RecordEvery, TrainRecorder};

use std::path::Path;
use std::sync::Arc;

use rerun::archetypes::{LineStrips2D, Points2D, Scalars, SeriesLines, TextLog, Transform3D};
use rerun::components::{AggregationPolicy, Color, InterpolationMode, Text, TextLogLevel};
use rerun::datatypes::{Angle, RotationAxisAngle};
use rerun::log::{LogMsg, TimeColumn};
use rerun::sink::MemorySinkStorage;
use rerun::{AnyValues, EntityPath, EntityPathPart, RecordingStream, RecordingStreamBuilder};

use crate::noise::NoiseConfig;
use crate::plant::spec::ObsFn;
use crate::plant::{Backend, Env, PlantSpec};
use crate::policy::Policy;
use scene::{Bounds, Scene};

/// The Rerun version this build writes; the viewer should match it.
pub fn rerun_version() -> String {
    rerun::external::re_build_info::CrateVersion::LOCAL.to_string()
}

/// An entity path from unescaped parts (names from plant files may hold any character).
pub(crate) fn path(parts: &[&str]) -> EntityPath {
    parts.iter().map(|p| EntityPathPart::from(*p)).collect()
}

/// Who and what a recording is about; it becomes the recording's name and properties.
#[derive(Debug, Clone, Default)]
pub struct RecordMeta {
    /// Who acted: `classical`, `quantum`, `random`, `zero`, `scripted:…`, or a policy file.
    pub agent: String,
    /// The seed of the run (training seed, evaluation seed or rollout seed).
    pub seed: u64,
    /// One line saying what this is (e.g. `eval of runs/x/policy_classical.safetensors`);
    /// the recording's name in the viewer. Empty: derived from plant and agent.
    pub title: String,
    /// Labels for the recorded episodes, in recording order (e.g. `best`, `worst`, `median`).
    pub episode_labels: Vec<String>,
    /// Extra key/value metadata (matrix cell, policy file, …) stored as recording properties.
    pub extra: Vec<(String, String)>,
}

/// Where an episode comes from, for its text log line and properties.
#[derive(Debug, Clone, Default)]
pub struct EpisodeStart {
    /// Episode index in its run (evaluation index, training episode, rollout episode).
    pub index: usize,
    /// The seed its streams were derived from.
    pub seed: u64,
    /// Observation-noise σ it ran at.
    pub sigma: f64,
    /// Why it was recorded (`best`, `worst`, `median`, …); may be empty.
    pub label: String,
}

/// Picks the best, worst and median episode (in that order, duplicates removed)
/// from a list of returns: a bounded, representative sample of M rollouts.
pub fn best_worst_median(returns: &[f64]) -> Vec<usize> {
    best_worst_median_labeled(returns)
        .into_iter()
        .map(|(i, _)| i)
        .collect()
}

/// [`best_worst_median`] with a label per index (`best`, `worst`, `median`,
/// joined with `+` when one episode is several of them).
///
/// Ties go to the lowest index; the median is the lower median of the sorted returns.
pub fn best_worst_median_labeled(returns: &[f64]) -> Vec<(usize, String)> {
    if returns.is_empty() {
        return Vec::new();
    }
    let mut order: Vec<usize> = (0..returns.len()).collect();
    // Descending return, ties by index; NaN counts as the worst.
    let key = |i: usize| {
        if returns[i].is_nan() {
            f64::NEG_INFINITY
        } else {
            returns[i]
        }
    };
    order.sort_by(|&a, &b| key(b).total_cmp(&key(a)).then(a.cmp(&b)));
    let best = order[0];
    // Among the lowest returns (the end of `order`), the lowest index.
    let lowest = key(order[order.len() - 1]);
    let worst = *order
        .iter()
        .find(|&&i| key(i) == lowest)
        .expect("non-empty");
    let median = order[order.len() / 2];
    let mut out: Vec<(usize, String)> = Vec::new();
    for (i, name) in [(best, "best"), (worst, "worst"), (median, "median")] {
        match out.iter_mut().find(|(j, _)| *j == i) {
            Some((_, l)) => {
                l.push('+');
                l.push_str(name);
            }
            None => out.push((i, name.to_string())),
        }
    }
    out
}

/// Records the chosen evaluation episodes (indices into the M rollouts at this σ) into one .rrd; returns bytes written.
///
/// Each episode is re-run with [`crate::eval::evaluate_episode`], which derives
/// every draw from the episode's seed, so the recording shows exactly the
/// episode that [`crate::eval::evaluate`] scored at that index.
#[allow(clippy::too_many_arguments)]
pub fn record_eval_episodes(
    path: &Path,
    policy: &mut dyn Policy,
    spec: &Arc<PlantSpec>,
    backend: Backend,
    base_noise: &NoiseConfig,
    sigma: f64,
    sigma_index: usize,
    seed: u64,
    greedy: bool,
    episodes: &[usize],
    meta: &RecordMeta,
) -> anyhow::Result<u64> {
    let noise = NoiseConfig {
        sigma,
        ..base_noise.clone()
    };
    let mut env = Env::new(spec.clone(), backend, &noise)?;
    let mut meta = meta.clone();
    if meta.title.is_empty() {
        meta.title = format!(
            "{} {} eval, σ = {sigma}, seed {seed}{}",
            spec.name(),
            meta.agent,
            if greedy { ", greedy" } else { "" }
        );
    }
    meta.extra.push(("sigma".into(), sigma.to_string()));
    meta.extra.push(("greedy".into(), greedy.to_string()));
    let mut rec = Recorder::new(spec, backend, &meta)?;
    for (k, &e) in episodes.iter().enumerate() {
        rec.begin_episode(EpisodeStart {
            index: e,
            seed: crate::eval::eval_episode_seed(seed, sigma_index, e),
            sigma,
            label: meta.episode_labels.get(k).cloned().unwrap_or_default(),
        });
        let mut hook = |_: usize,
                        env: &mut Env,
                        a: Option<usize>,
                        p: &[f64],
                        r: Option<&[f64]>,
                        reward: f64| rec.step(env, a, p, r, reward);
        let res = crate::eval::evaluate_episode(
            policy,
            &mut env,
            seed,
            sigma_index,
            e,
            greedy,
            Some(&mut hook),
        )?;
        rec.end_episode(res.terminated, res.truncated)?;
    }
    rec.save(path)
}

/// One episode's frames, buffered until the episode ends.
#[derive(Debug, Clone, Default)]
pub(crate) struct Frames {
    start: EpisodeStart,
    frames: usize,
    /// frames × bodies.
    poses: Vec<[f64; 3]>,
    /// frames × state dim.
    state: Vec<f64>,
    /// frames × observation dim.
    obs: Vec<f64>,
    /// One per step (frames 1..).
    actions: Vec<f64>,
    /// steps × actions (NaN where a step had none).
    probs: Vec<f64>,
    /// steps × readout dim.
    readout: Vec<f64>,
    rewards: Vec<f64>,
    returns: Vec<f64>,
    ret: f64,
}

impl Frames {
    /// Number of frames (reset frame included).
    pub(crate) fn len(&self) -> usize {
        self.frames
    }
    /// Episode index.
    pub(crate) fn index(&self) -> usize {
        self.start.index
    }
}

/// Writes episodes of a plant into an in-memory Rerun recording, then to a file.
///
/// Use it directly for custom loops: [`Recorder::begin_episode`], one
/// [`Recorder::step`] after the reset and after every env step, then
/// [`Recorder::end_episode`]; finally [`Recorder::save`].
pub struct Recorder {
    rec: RecordingStream,
    storage: MemorySinkStorage,
    app_id: &'static str,
    training: bool,
    spec: Arc<PlantSpec>,
    scene: Scene,
    dt: f64,
    /// Per state dimension: (`state/<s>/true`, `state/<s>/observed`).
    state_paths: Vec<(EntityPath, EntityPath)>,
    /// Per observation dimension: where it is logged.
    obs_paths: Vec<EntityPath>,
    has_obs_extra: bool,
    n_bodies: usize,
    n_actions: usize,
    has_probs: bool,
    readout_dim: Option<usize>,
    current: Option<Frames>,
    next_step: i64,
    bounds: Bounds,
    episodes_done: usize,
}

impl Recorder {
    /// A recorder for episodes of `spec` (rollouts, evaluations).
    pub fn new(spec: &Arc<PlantSpec>, backend: Backend, meta: &RecordMeta) -> anyhow::Result<Self> {
        Self::build(spec, backend, meta, false)
    }

    pub(crate) fn build(
        spec: &Arc<PlantSpec>,
        backend: Backend,
        meta: &RecordMeta,
        training: bool,
    ) -> anyhow::Result<Self> {
        let app_id = if training {
            "cpsbench_train"
        } else {
            "cpsbench"
        };
        let title = if meta.title.is_empty() {
            format!("{} {}", spec.name(), meta.agent)
        } else {
            meta.title.clone()
        };
        let (rec, storage) = RecordingStreamBuilder::new(app_id)
            .recording_name(title.clone())
            .memory()?;
        // Only the timelines set here: no wall-clock `log_time` / `log_tick`.
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);

        let states = spec.state_names();
        let state_paths: Vec<(EntityPath, EntityPath)> = states
            .iter()
            .map(|s| (path(&["state", s, "true"]), path(&["state", s, "observed"])))
            .collect();
        let mut claimed = vec![false; states.len()];
        let mut has_obs_extra = false;
        let obs_paths = spec
            .file
            .observation
            .get_ref()
            .iter()
            .map(|o| {
                let j = spec.state_index(o.state.get_ref());
                match j {
                    Some(j) if o.func == ObsFn::Identity && !claimed[j] => {
                        claimed[j] = true;
                        state_paths[j].1.clone()
                    }
                    _ => {
                        has_obs_extra = true;
                        path(&["obs", &o.name])
                    }
                }
            })
            .collect();

        let scene = Scene::new(spec);
        scene.log_static(&rec)?;
        let mut bounds = Bounds::empty();
        scene.extend_bounds_fixed(&mut bounds);

        let mut props = AnyValues::default()
            .with_component::<Text>("plant", [spec.name()])
            .with_component::<Text>("plant_source", [spec.source.as_str()])
            .with_component::<Text>("agent", [meta.agent.as_str()])
            .with_component::<Text>("seed", [meta.seed.to_string()])
            .with_component::<Text>(
                "backend",
                [match backend {
                    Backend::Rapier => "rapier",
                    Backend::Reference => "reference",
                }],
            )
            .with_component::<Text>("dt", [spec.dt().to_string()])
            .with_component::<Text>("cpsbench_version", [env!("CARGO_PKG_VERSION")]);
        for (k, v) in &meta.extra {
            if let Ok(id) = rerun::ComponentIdentifier::try_new(k) {
                props = props.with_component::<Text>(id, [v.as_str()]);
            }
        }
        rec.send_property("cpsbench", &props)?;

        Ok(Recorder {
            rec,
            storage,
            app_id,
            training,
            n_bodies: scene.bodies.len(),
            scene,
            dt: spec.dt(),
            state_paths,
            obs_paths,
            has_obs_extra,
            n_actions: spec.num_actions(),
            has_probs: false,
            readout_dim: None,
            current: None,
            next_step: 0,
            bounds,
            episodes_done: 0,
            spec: spec.clone(),
        })
    }

    /// Starts buffering a new episode (an unfinished previous one is ended first).
    pub fn begin_episode(&mut self, start: EpisodeStart) {
        if self.current.is_some() {
            // Flags unknown: the caller never ended it.
            let _ = self.end_episode(false, false);
        }
        self.current = Some(Frames {
            start,
            ..Frames::default()
        });
    }

    /// Records one frame: call once after the reset (`action = None`) and once after every step.
    pub fn step(
        &mut self,
        env: &mut Env,
        action: Option<usize>,
        probs: &[f64],
        readout: Option<&[f64]>,
        reward: f64,
    ) {
        if self.current.is_none() {
            let index = self.episodes_done;
            self.begin_episode(EpisodeStart {
                index,
                ..EpisodeStart::default()
            });
        }
        let f = self.current.as_mut().expect("begun above");
        f.frames += 1;
        f.state.extend_from_slice(env.true_state());
        f.obs.extend_from_slice(env.obs());
        let poses = env.body_poses();
        debug_assert_eq!(poses.len(), self.n_bodies);
        f.poses.extend_from_slice(poses);
        let Some(a) = action else {
            return;
        };
        f.actions.push(a as f64);
        f.rewards.push(reward);
        f.ret += reward;
        f.returns.push(f.ret);
        if probs.len() == self.n_actions {
            f.probs.extend_from_slice(probs);
            self.has_probs = true;
        } else {
            f.probs
                .extend(std::iter::repeat_n(f64::NAN, self.n_actions));
        }
        if let Some(r) = readout {
            let d = *self.readout_dim.get_or_insert(r.len());
            f.readout
                .extend((0..d).map(|i| r.get(i).copied().unwrap_or(f64::NAN)));
        } else if let Some(d) = self.readout_dim {
            f.readout.extend(std::iter::repeat_n(f64::NAN, d));
        }
    }

    /// Ends the current episode and sends its frames after the previous ones.
    pub fn end_episode(&mut self, terminated: bool, truncated: bool) -> anyhow::Result<()> {
        let Some(f) = self.current.take() else {
            return Ok(());
        };
        let base = self.next_step;
        self.next_step += f.frames as i64;
        self.send_frames(&f, base, terminated, truncated)
    }

    /// Takes the episode being buffered without sending it (training sends it once its place on `step` is known).
    pub(crate) fn take_current(&mut self) -> Option<Frames> {
        self.current.take()
    }

    pub(crate) fn rec(&self) -> &RecordingStream {
        &self.rec
    }

    pub(crate) fn spec(&self) -> &Arc<PlantSpec> {
        &self.spec
    }

    /// Sends one episode's frames at `step = base, base + 1, …`.
    pub(crate) fn send_frames(
        &mut self,
        f: &Frames,
        base: i64,
        terminated: bool,
        truncated: bool,
    ) -> anyhow::Result<()> {
        self.episodes_done += 1;
        if f.frames == 0 {
            return Ok(());
        }
        let rec = &self.rec;
        let dt = self.dt;
        let e = f.start.index as i64;
        let times = |from: usize| {
            let steps: Vec<i64> = (from..f.frames).map(|t| base + t as i64).collect();
            [
                TimeColumn::new_duration_secs("sim_time", steps.iter().map(|s| *s as f64 * dt)),
                TimeColumn::new_sequence("episode", std::iter::repeat_n(e, steps.len())),
                TimeColumn::new_sequence("step", steps),
            ]
        };
        let all = times(0);
        let acted = times(1);
        let nb = self.n_bodies;

        // The plant.
        for (i, body) in self.scene.bodies.iter().enumerate() {
            if body.fixed {
                continue;
            }
            let poses = (0..f.frames).map(|t| f.poses[t * nb + i]);
            let tf = Transform3D::update_fields()
                .with_many_translation(poses.clone().map(|p| [p[0] as f32, p[1] as f32, 0.0]))
                .with_many_rotation_axis_angle(poses.map(|p| {
                    RotationAxisAngle::new([0.0, 0.0, 1.0], Angle::from_radians(p[2] as f32))
                }));
            rec.send_columns(
                path(&["plant", &body.name]),
                all.clone(),
                tf.columns_of_unit_batches()?,
            )?;
        }
        for t in 0..f.frames {
            self.scene
                .extend_bounds(&f.poses[t * nb..(t + 1) * nb], &mut self.bounds);
        }
        for j in &self.scene.joints {
            let anchors: Vec<([f64; 2], [f64; 2])> = (0..f.frames)
                .map(|t| self.scene.joint_anchors(j, &f.poses[t * nb..(t + 1) * nb]))
                .collect();
            let p = path(&["plant", "joints", &j.name]);
            let f32p = |q: [f64; 2]| [q[0] as f32, q[1] as f32];
            rec.send_columns(
                p.clone(),
                all.clone(),
                Points2D::update_fields()
                    .with_positions(anchors.iter().map(|(_, c)| f32p(*c)))
                    .columns_of_unit_batches()?,
            )?;
            rec.send_columns(
                p,
                all.clone(),
                LineStrips2D::update_fields()
                    .with_strips(anchors.iter().map(|(a, c)| vec![f32p(*a), f32p(*c)]))
                    .columns_of_unit_batches()?,
            )?;
        }

        // Time series.
        let scalars = |p: EntityPath, times: &[TimeColumn; 3], v: Vec<f64>| {
            rec.send_columns(p, times.clone(), Scalars::new(v).columns_of_unit_batches()?)
        };
        let n = self.state_paths.len();
        for (i, (p_true, _)) in self.state_paths.iter().enumerate() {
            scalars(
                p_true.clone(),
                &all,
                (0..f.frames).map(|t| f.state[t * n + i]).collect(),
            )?;
        }
        let m = self.obs_paths.len();
        for (i, p) in self.obs_paths.iter().enumerate() {
            scalars(
                p.clone(),
                &all,
                (0..f.frames).map(|t| f.obs[t * m + i]).collect(),
            )?;
        }
        let steps = f.actions.len();
        if steps > 0 {
            scalars(path(&["action"]), &acted, f.actions.clone())?;
            scalars(path(&["reward"]), &acted, f.rewards.clone())?;
            scalars(path(&["return"]), &acted, f.returns.clone())?;
            if self.has_probs {
                let k = self.n_actions;
                for a in 0..k {
                    scalars(
                        path(&["action_prob", &a.to_string()]),
                        &acted,
                        (0..steps).map(|t| f.probs[t * k + a]).collect(),
                    )?;
                }
            }
            if let Some(d) = self.readout_dim
                && f.readout.len() == steps * d
            {
                for i in 0..d {
                    scalars(
                        path(&["readout", &i.to_string()]),
                        &acted,
                        (0..steps).map(|t| f.readout[t * d + i]).collect(),
                    )?;
                }
            }
        }

        // Episode boundaries.
        let s = &f.start;
        let label = if s.label.is_empty() {
            String::new()
        } else {
            format!(" [{}]", s.label)
        };
        let outcome = if terminated {
            "terminated"
        } else if truncated {
            "truncated: reached the horizon"
        } else {
            "stopped"
        };
        let last = base + f.frames as i64 - 1;
        self.text(
            base,
            e,
            format!(
                "episode {}{label} starts: seed {}, σ = {}",
                s.index, s.seed, s.sigma
            ),
            TextLogLevel::INFO,
        )?;
        self.text(
            last,
            e,
            format!(
                "episode {}{label} ends after {} steps: return {:.3} ({outcome})",
                s.index, steps, f.ret
            ),
            if terminated {
                TextLogLevel::WARN
            } else {
                TextLogLevel::INFO
            },
        )?;
        self.rec.send_property(
            format!("episode_{}", s.index),
            &AnyValues::default()
                .with_component::<Text>("label", [s.label.as_str()])
                .with_component::<Text>("seed", [s.seed.to_string()])
                .with_component::<Text>("sigma", [s.sigma.to_string()])
                .with_component::<Text>("return", [f.ret.to_string()])
                .with_component::<Text>("length", [steps.to_string()])
                .with_component::<Text>("terminated", [terminated.to_string()])
                .with_component::<Text>("truncated", [truncated.to_string()])
                .with_component::<Text>("first_step", [base.to_string()]),
        )?;
        Ok(())
    }

    fn text(&self, step: i64, episode: i64, text: String, level: &str) -> anyhow::Result<()> {
        self.rec.set_time_sequence("step", step);
        self.rec
            .set_duration_secs("sim_time", step as f64 * self.dt);
        self.rec.set_time_sequence("episode", episode);
        self.rec.log(
            "log",
            &TextLog::new(text).with_level(TextLogLevel::from(level)),
        )?;
        Ok(())
    }

    /// Static styling of every series: names, colours, step interpolation for actions.
    fn log_series_styles(&self) -> anyhow::Result<()> {
        let style = |p: EntityPath, name: &str, c: [u8; 3]| {
            self.rec.log_static(
                p,
                &SeriesLines::new()
                    .with_names([name])
                    .with_colors([Color::from_rgb(c[0], c[1], c[2])])
                    .with_aggregation_policy(AggregationPolicy::Off),
            )
        };
        for (i, (t, o)) in self.state_paths.iter().enumerate() {
            let name = &self.spec.state_names()[i];
            style(t.clone(), &format!("{name} (true)"), [90, 170, 255])?;
            if self.obs_paths.contains(o) {
                style(o.clone(), &format!("{name} (observed)"), [255, 150, 60])?;
            }
        }
        for (o, p) in self
            .spec
            .file
            .observation
            .get_ref()
            .iter()
            .zip(&self.obs_paths)
        {
            if p.to_string().starts_with("/obs") {
                style(p.clone(), &o.name, [255, 150, 60])?;
            }
        }
        self.rec.log_static(
            "action",
            &SeriesLines::new()
                .with_names(["action"])
                .with_colors([Color::from_rgb(230, 230, 230)])
                .with_interpolation_mode(InterpolationMode::StepAfter),
        )?;
        let palette = [
            [120, 200, 120],
            [200, 120, 200],
            [220, 200, 90],
            [90, 200, 220],
        ];
        for (a, act) in self.spec.file.actions.get_ref().iter().enumerate() {
            style(
                path(&["action_prob", &a.to_string()]),
                &format!("π({})", act.name),
                palette[a % palette.len()],
            )?;
        }
        style(path(&["reward"]), "reward", [200, 200, 120])?;
        style(path(&["return"]), "return", [120, 220, 160])?;
        if let Some(d) = self.readout_dim {
            for i in 0..d {
                style(
                    path(&["readout", &i.to_string()]),
                    &format!("⟨O⟩{i}"),
                    palette[i % palette.len()],
                )?;
            }
        }
        Ok(())
    }

    /// Ends any open episode and encodes the recording (blueprint first) as `.rrd` bytes.
    pub fn finish(mut self) -> anyhow::Result<Vec<u8>> {
        if self.current.is_some() {
            self.end_episode(false, false)?;
        }
        self.log_series_styles()?;
        let layout = layout::Layout {
            training: self.training,
            states: self
                .spec
                .file
                .state
                .get_ref()
                .iter()
                .zip(&self.state_paths)
                .map(|(s, (t, _))| {
                    let unit = if s.unit.is_empty() {
                        String::new()
                    } else {
                        format!(" [{}]", s.unit)
                    };
                    let prefix: EntityPath = t.iter().take(2).cloned().collect();
                    (format!("{}{unit}", s.name.get_ref()), prefix)
                })
                .collect(),
            has_obs: self.has_obs_extra,
            has_probs: self.has_probs,
            has_readout: self.readout_dim.is_some(),
            bounds: self.bounds.padded(0.05),
        };
        let mut msgs: Vec<LogMsg> = layout::messages(self.app_id, &layout)?;
        msgs.extend(self.storage.take());
        let bytes = rerun::external::re_log_encoding::Encoder::encode(
            msgs.iter().map(Ok::<_, rerun::log::ChunkError>),
        )?;
        Ok(bytes)
    }

    /// [`Recorder::finish`], then writes the file atomically; returns its size in bytes.
    pub fn save(self, path: &Path) -> anyhow::Result<u64> {
        let bytes = self.finish()?;
        crate::io::write_atomic(path, &bytes)?;
        Ok(bytes.len() as u64)
    }
}

/// Fails early, before any work, if a recording cannot be written at `path`.
pub fn check_writable(path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        anyhow::bail!(
            "--record: {} is a folder; give a file name ending in .rrd",
            path.display()
        );
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    crate::io::ensure_writable_dir(dir)
        .map_err(|e| anyhow::anyhow!("--record: cannot write {}: {e:#}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_worst_median_picks_and_labels() {
        let r = [3.0, 10.0, 1.0, 5.0, 7.0];
        // sorted descending: 10 (1), 7 (4), 5 (3), 3 (0), 1 (2)
        assert_eq!(best_worst_median(&r), vec![1, 2, 3]);
        let l = best_worst_median_labeled(&[2.0]);
        assert_eq!(l, vec![(0, "best+worst+median".to_string())]);
        assert!(best_worst_median(&[]).is_empty());
        // Ties: lowest index wins for best and worst.
        assert_eq!(best_worst_median(&[5.0, 5.0, 5.0]), vec![0, 1]);
        let l = best_worst_median_labeled(&[1.0, 9.0]);
        assert_eq!(
            l,
            vec![(1, "best".to_string()), (0, "worst+median".to_string())]
        );
    }
}
