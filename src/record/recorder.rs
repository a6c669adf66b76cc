//! The [`Recorder`]: buffers frames while episodes run and turns them into
//! one in-memory Rerun recording, encoded once at the end.

use std::path::Path;
use std::sync::Arc;

use rerun::archetypes::{LineStrips2D, Points2D, Scalars, SeriesLines, TextLog, Transform3D};
use rerun::components::{Color, InterpolationMode, Text, TextLogLevel, Timestamp};
use rerun::datatypes::{Angle, RotationAxisAngle};
use rerun::log::{LogMsg, TimeColumn};
use rerun::time::{Duration, TimePoint, Timeline};
use rerun::{AnyValues, EntityPath, RecordingInfo, StoreKind};

use super::scene::{Bounds, Scene};
use super::store::Store;
use super::{EpisodeStart, RecordMeta, layout, path};
use crate::plant::spec::ObsFn;
use crate::plant::{Backend, Env, PlantSpec};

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
    /// One readout vector per step (empty when the policy has none).
    readout: Vec<Vec<f64>>,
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

/// Rows of one set of time columns.
#[derive(Debug, Default)]
struct Rows {
    steps: Vec<i64>,
    episodes: Vec<i64>,
}

impl Rows {
    fn push(&mut self, step: i64, episode: i64) {
        self.steps.push(step);
        self.episodes.push(episode);
    }
    fn len(&self) -> usize {
        self.steps.len()
    }
    fn columns(&self, dt: f64) -> [TimeColumn; 3] {
        [
            TimeColumn::new_sequence("step", self.steps.iter().copied()),
            TimeColumn::new_duration_secs("sim_time", self.steps.iter().map(|s| *s as f64 * dt)),
            TimeColumn::new_sequence("episode", self.episodes.iter().copied()),
        ]
    }
}

/// Frames of every ended episode, in `step` order, waiting for [`Recorder::finish`].
///
/// Time series get one extra NaN row after each episode, which the viewer draws
/// as a gap, so consecutive episodes are not joined by a line.
#[derive(Debug, Default)]
struct Queued {
    /// Plant frames.
    frames: Rows,
    /// frames × bodies.
    poses: Vec<[f64; 3]>,
    /// Frames plus one break row per episode.
    series: Rows,
    state: Vec<f64>,
    obs: Vec<f64>,
    /// Frames after a step, plus one break row per episode.
    acted: Rows,
    actions: Vec<f64>,
    rewards: Vec<f64>,
    returns: Vec<f64>,
    probs: Vec<f64>,
    readout: Vec<Vec<f64>>,
    /// One summary per episode, for the `episodes` property.
    summaries: Vec<[String; 9]>,
    /// Text log lines: (time, text, level).
    log: Vec<(TimePoint, String, &'static str)>,
}

/// Writes episodes of a plant into an in-memory Rerun recording, then to a file.
///
/// Use it directly for custom loops: [`Recorder::begin_episode`], one
/// [`Recorder::step`] after the reset and after every env step, then
/// [`Recorder::end_episode`]; finally [`Recorder::save`].
pub struct Recorder {
    store: Store,
    app_id: &'static str,
    training: bool,
    spec: Arc<PlantSpec>,
    scene: Scene,
    dt: f64,
    /// Per state dimension: (`state/<s>/true`, `state/<s>/observed`).
    state_paths: Vec<(EntityPath, EntityPath)>,
    /// Per observation dimension: where it is logged.
    obs_paths: Vec<EntityPath>,
    /// Per observation dimension: logged under `obs/` rather than as a state's observation.
    obs_extra: Vec<bool>,
    n_bodies: usize,
    n_actions: usize,
    has_probs: bool,
    readout_dim: Option<usize>,
    current: Option<Frames>,
    next_step: i64,
    bounds: Bounds,
    episodes_done: usize,
    queued: Queued,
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
        let mut store = Store::new(StoreKind::Recording, app_id);
        store.log_static(
            EntityPath::properties(),
            &RecordingInfo::new()
                .with_name(title)
                .with_start_time(Timestamp::now()),
        )?;

        let states = spec.state_names();
        let state_paths: Vec<(EntityPath, EntityPath)> = states
            .iter()
            .map(|s| (path(&["state", s, "true"]), path(&["state", s, "observed"])))
            .collect();
        let mut claimed = vec![false; states.len()];
        let (obs_paths, obs_extra) = spec
            .file
            .observation
            .get_ref()
            .iter()
            .map(|o| match spec.state_index(o.state.get_ref()) {
                Some(j) if o.func == ObsFn::Identity && !claimed[j] => {
                    claimed[j] = true;
                    (state_paths[j].1.clone(), false)
                }
                _ => (path(&["obs", &o.name]), true),
            })
            .unzip();

        let scene = Scene::new(spec);
        scene.log_static(&mut store)?;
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
        store.property("cpsbench", &props)?;

        Ok(Recorder {
            store,
            app_id,
            training,
            n_bodies: scene.bodies.len(),
            scene,
            dt: spec.dt(),
            state_paths,
            obs_paths,
            obs_extra,
            n_actions: spec.num_actions(),
            has_probs: false,
            readout_dim: None,
            current: None,
            next_step: 0,
            bounds,
            episodes_done: 0,
            queued: Queued::default(),
            spec: spec.clone(),
        })
    }

    /// Starts buffering a new episode (an unfinished previous one is ended first).
    pub fn begin_episode(&mut self, start: EpisodeStart) {
        if self.current.is_some() {
            // The caller never ended it: flags unknown.
            self.end_episode(false, false);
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
            self.readout_dim.get_or_insert(r.len());
        }
        f.readout
            .push(readout.map(<[f64]>::to_vec).unwrap_or_default());
    }

    /// Ends the current episode and queues its frames after the previous ones.
    pub fn end_episode(&mut self, terminated: bool, truncated: bool) {
        if let Some(f) = self.current.take() {
            let base = self.next_step;
            // One step value per frame, plus one for the gap row.
            self.next_step += f.frames as i64 + 1;
            self.queue(&f, base, terminated, truncated);
        }
    }

    /// Takes the episode being buffered without queueing it (training queues
    /// it once its place on the `step` timeline is known).
    pub(crate) fn take_current(&mut self) -> Option<Frames> {
        self.current.take()
    }

    pub(super) fn store_mut(&mut self) -> &mut Store {
        &mut self.store
    }

    pub(crate) fn spec(&self) -> &Arc<PlantSpec> {
        &self.spec
    }

    /// Queues one episode's frames at `step = base, base + 1, …` and its gap
    /// row at `base + frames`.
    ///
    /// Frames of all episodes are sent together by [`Recorder::finish`]: one
    /// chunk per entity for the whole file instead of one per episode, which
    /// keeps recordings of many episodes small.
    pub(crate) fn queue(&mut self, f: &Frames, base: i64, terminated: bool, truncated: bool) {
        self.episodes_done += 1;
        if f.frames == 0 {
            return;
        }
        let e = f.start.index as i64;
        let nb = self.n_bodies;
        let (n, m, k) = (self.state_paths.len(), self.obs_paths.len(), self.n_actions);
        let q = &mut self.queued;
        let gap = base + f.frames as i64;
        for t in 0..f.frames {
            q.frames.push(base + t as i64, e);
            q.series.push(base + t as i64, e);
            self.scene
                .extend_bounds(&f.poses[t * nb..(t + 1) * nb], &mut self.bounds);
        }
        q.poses.extend_from_slice(&f.poses);
        q.state.extend_from_slice(&f.state);
        q.obs.extend_from_slice(&f.obs);
        q.series.push(gap, e);
        q.state.extend(std::iter::repeat_n(f64::NAN, n));
        q.obs.extend(std::iter::repeat_n(f64::NAN, m));
        let steps = f.actions.len();
        for t in 1..=steps {
            q.acted.push(base + t as i64, e);
        }
        q.actions.extend_from_slice(&f.actions);
        q.rewards.extend_from_slice(&f.rewards);
        q.returns.extend_from_slice(&f.returns);
        q.probs.extend_from_slice(&f.probs);
        q.readout.extend(f.readout.iter().cloned());
        q.acted.push(gap, e);
        q.actions.push(f64::NAN);
        q.rewards.push(f64::NAN);
        q.returns.push(f64::NAN);
        q.probs.extend(std::iter::repeat_n(f64::NAN, k));
        q.readout.push(Vec::new());

        let s = &f.start;
        let outcome = if terminated {
            "terminated"
        } else if truncated {
            "truncated"
        } else {
            "stopped"
        };
        q.summaries.push([
            s.index.to_string(),
            s.label.clone(),
            s.seed.to_string(),
            s.sigma.to_string(),
            f.ret.to_string(),
            steps.to_string(),
            terminated.to_string(),
            truncated.to_string(),
            base.to_string(),
        ]);
        let label = if s.label.is_empty() {
            String::new()
        } else {
            format!(" [{}]", s.label)
        };
        self.text(
            base,
            e,
            format!(
                "episode {}{label} starts: seed {}, sigma {}",
                s.index, s.seed, s.sigma
            ),
            TextLogLevel::INFO,
        );
        self.text(
            gap - 1,
            e,
            format!(
                "episode {}{label} ends: {outcome} after {steps} steps, return {:.3}",
                s.index, f.ret
            ),
            if terminated {
                TextLogLevel::WARN
            } else {
                TextLogLevel::INFO
            },
        );
    }

    fn text(&mut self, step: i64, episode: i64, text: String, level: &'static str) {
        let t = TimePoint::default()
            .with(Timeline::new_sequence("step"), step)
            .with(
                Timeline::new_duration("sim_time"),
                Duration::from_secs(step as f64 * self.dt),
            )
            .with(Timeline::new_sequence("episode"), episode);
        self.queued.log.push((t, text, level));
    }

    /// Sends every queued frame: poses, joints and time series, one chunk per entity.
    fn send_queued(&mut self) -> anyhow::Result<()> {
        let q = &self.queued;
        let frames = q.frames.len();
        if frames == 0 {
            return Ok(());
        }
        let rec = &mut self.store;
        let nb = self.n_bodies;
        let plant_t = q.frames.columns(self.dt);
        let pose = |t: usize, i: usize| q.poses[t * nb + i];

        for (i, body) in self.scene.bodies.iter().enumerate() {
            if body.fixed {
                continue;
            }
            let tf = Transform3D::update_fields()
                .with_many_translation((0..frames).map(|t| {
                    let p = pose(t, i);
                    [p[0] as f32, p[1] as f32, 0.0]
                }))
                .with_many_rotation_axis_angle((0..frames).map(|t| {
                    let a = Angle::from_radians(pose(t, i)[2] as f32);
                    RotationAxisAngle::new([0.0, 0.0, 1.0], a)
                }));
            rec.columns(
                path(&["plant", &body.name]),
                plant_t.clone(),
                tf.columns_of_unit_batches()?,
            )?;
        }
        let f32p = |q: [f64; 2]| [q[0] as f32, q[1] as f32];
        for j in &self.scene.joints {
            let anchors: Vec<([f64; 2], [f64; 2])> = (0..frames)
                .map(|t| self.scene.joint_anchors(j, &q.poses[t * nb..(t + 1) * nb]))
                .collect();
            let p = path(&["plant", "joints", &j.name]);
            let dots = Points2D::update_fields()
                .with_positions(anchors.iter().map(|(_, c)| f32p(*c)))
                .columns_of_unit_batches()?;
            if j.has_line() {
                let lines = LineStrips2D::update_fields()
                    .with_strips(anchors.iter().map(|(a, c)| vec![f32p(*a), f32p(*c)]))
                    .columns_of_unit_batches()?;
                rec.columns(p, plant_t.clone(), dots.chain(lines))?;
            } else {
                rec.columns(p, plant_t.clone(), dots)?;
            }
        }

        let scalars = |rec: &mut Store, p: EntityPath, times: &[TimeColumn; 3], v: Vec<f64>| {
            rec.columns(p, times.clone(), Scalars::new(v).columns_of_unit_batches()?)
        };
        let series_t = q.series.columns(self.dt);
        let rows = q.series.len();
        let n = self.state_paths.len();
        for (i, (p_true, _)) in self.state_paths.iter().enumerate() {
            scalars(
                rec,
                p_true.clone(),
                &series_t,
                (0..rows).map(|t| q.state[t * n + i]).collect(),
            )?;
        }
        let m = self.obs_paths.len();
        for (i, p) in self.obs_paths.iter().enumerate() {
            scalars(
                rec,
                p.clone(),
                &series_t,
                (0..rows).map(|t| q.obs[t * m + i]).collect(),
            )?;
        }
        let acted_t = q.acted.columns(self.dt);
        let rows = q.acted.len();
        scalars(rec, path(&["action"]), &acted_t, q.actions.clone())?;
        scalars(rec, path(&["reward"]), &acted_t, q.rewards.clone())?;
        scalars(rec, path(&["return"]), &acted_t, q.returns.clone())?;
        if self.has_probs {
            let k = self.n_actions;
            for a in 0..k {
                scalars(
                    rec,
                    path(&["action_prob", &a.to_string()]),
                    &acted_t,
                    (0..rows).map(|t| q.probs[t * k + a]).collect(),
                )?;
            }
        }
        if let Some(d) = self.readout_dim {
            for i in 0..d {
                scalars(
                    rec,
                    path(&["readout", &i.to_string()]),
                    &acted_t,
                    q.readout
                        .iter()
                        .map(|r| r.get(i).copied().unwrap_or(f64::NAN))
                        .collect(),
                )?;
            }
        }

        // Every episode's summary in one property (one chunk).
        let fields = [
            "index",
            "label",
            "seed",
            "sigma",
            "return",
            "length",
            "terminated",
            "truncated",
            "first_step",
        ];
        let mut props = AnyValues::default();
        for (c, name) in fields.iter().enumerate() {
            props = props.with_component::<Text>(
                *name,
                q.summaries.iter().map(|s| s[c].clone()).collect::<Vec<_>>(),
            );
        }
        rec.property("episodes", &props)?;
        let lines: Vec<(TimePoint, TextLog)> = q
            .log
            .iter()
            .map(|(t, text, level)| {
                (
                    t.clone(),
                    TextLog::new(text.as_str()).with_level(TextLogLevel::from(*level)),
                )
            })
            .collect();
        rec.rows(
            "log",
            lines
                .iter()
                .map(|(t, l)| (t.clone(), l as &dyn rerun::AsComponents)),
        )?;
        Ok(())
    }

    /// Names and colours of the series (the viewer would otherwise pick
    /// colours from a hash of the path): true state blue, observation orange.
    fn log_series_styles(&mut self) -> anyhow::Result<()> {
        let mut styles: Vec<(EntityPath, String, [u8; 3])> = Vec::new();
        let (blue, orange) = ([90, 170, 255], [255, 150, 60]);
        for (name, (t, _)) in self.spec.state_names().iter().zip(&self.state_paths) {
            styles.push((t.clone(), format!("{name} (true)"), blue));
        }
        for (i, o) in self.spec.file.observation.get_ref().iter().enumerate() {
            let name = if self.obs_extra[i] {
                o.name.clone()
            } else {
                format!("{} (observed)", o.name)
            };
            styles.push((self.obs_paths[i].clone(), name, orange));
        }
        let palette = [
            [120, 200, 120],
            [200, 120, 200],
            [220, 200, 90],
            [90, 200, 220],
        ];
        if self.has_probs {
            for (a, act) in self.spec.file.actions.get_ref().iter().enumerate() {
                styles.push((
                    path(&["action_prob", &a.to_string()]),
                    format!("π({})", act.name),
                    palette[a % palette.len()],
                ));
            }
        }
        styles.push((path(&["reward"]), "reward".into(), [200, 200, 120]));
        styles.push((path(&["return"]), "return".into(), [120, 220, 160]));
        for i in 0..self.readout_dim.unwrap_or(0) {
            styles.push((
                path(&["readout", &i.to_string()]),
                format!("readout {i}"),
                palette[i % palette.len()],
            ));
        }
        for (p, name, c) in styles {
            self.store.log_static(
                p,
                &SeriesLines::new()
                    .with_names([name])
                    .with_colors([Color::from_rgb(c[0], c[1], c[2])]),
            )?;
        }
        self.store.log_static(
            "action",
            &SeriesLines::new()
                .with_names(["action"])
                .with_colors([Color::from_rgb(230, 230, 230)])
                .with_interpolation_mode(InterpolationMode::StepAfter),
        )?;
        Ok(())
    }

    /// Ends any open episode and encodes the recording (blueprint first) as `.rrd` bytes.
    pub fn finish(mut self) -> anyhow::Result<Vec<u8>> {
        if self.current.is_some() {
            self.end_episode(false, false);
        }
        self.send_queued()?;
        self.log_series_styles()?;
        let states = self
            .spec
            .file
            .state
            .get_ref()
            .iter()
            .map(|s| {
                let unit = if s.unit.is_empty() {
                    String::new()
                } else {
                    format!(" [{}]", s.unit)
                };
                (
                    format!("{}{unit}", s.name.get_ref()),
                    path(&["state", s.name.get_ref()]),
                )
            })
            .collect();
        let layout = layout::Layout {
            training: self.training,
            states,
            has_obs: self.obs_extra.iter().any(|x| *x),
            has_probs: self.has_probs,
            has_readout: self.readout_dim.is_some(),
            bounds: self.bounds.padded(0.05),
            dt: self.dt,
        };
        let mut msgs: Vec<LogMsg> = layout::messages(self.app_id, &layout)?;
        msgs.extend(self.store.into_messages(false));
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
