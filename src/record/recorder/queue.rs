//! Queueing ended episodes: their frames appended to one set of columns per
//! entity (with a NaN gap row after each episode), their summaries and log lines.

use rerun::components::TextLogLevel;
use rerun::log::TimeColumn;
use rerun::time::{Duration, TimePoint, Timeline};

use super::{Frames, Recorder};

/// Rows of one set of time columns.
#[derive(Debug, Default)]
pub(super) struct Rows {
    pub(super) steps: Vec<i64>,
    pub(super) episodes: Vec<i64>,
}

impl Rows {
    pub(super) fn push(&mut self, step: i64, episode: i64) {
        self.steps.push(step);
        self.episodes.push(episode);
    }
    pub(super) fn len(&self) -> usize {
        self.steps.len()
    }
    pub(super) fn columns(&self, dt: f64) -> [TimeColumn; 3] {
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
pub(super) struct Queued {
    /// Plant frames.
    pub(super) frames: Rows,
    /// frames × bodies.
    pub(super) poses: Vec<[f64; 3]>,
    /// Frames plus one break row per episode.
    pub(super) series: Rows,
    pub(super) state: Vec<f64>,
    pub(super) obs: Vec<f64>,
    /// Frames after a step, plus one break row per episode.
    pub(super) acted: Rows,
    pub(super) actions: Vec<f64>,
    pub(super) rewards: Vec<f64>,
    pub(super) returns: Vec<f64>,
    pub(super) probs: Vec<f64>,
    pub(super) readout: Vec<Vec<f64>>,
    /// (acted rows) × actuators.
    pub(super) levels: Vec<f64>,
    /// One per acted row.
    pub(super) violated: Vec<f64>,
    /// One list per plant frame.
    pub(super) arrows: Vec<Vec<([f64; 2], [f64; 2])>>,
    /// One summary per episode, for the `episodes` property.
    pub(super) summaries: Vec<[String; 9]>,
    /// Text log lines: (time, text, level).
    pub(super) log: Vec<(TimePoint, String, &'static str)>,
}

impl Recorder {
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
        q.levels.extend_from_slice(&f.levels);
        q.violated.extend_from_slice(&f.violated);
        q.arrows.extend(f.arrows.iter().cloned());
        let na = self.spec.model().actuators.len();
        q.levels.extend(std::iter::repeat_n(f64::NAN, na));
        q.violated.push(f64::NAN);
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
}
