//! Sending the queued frames to the store: body poses, joint markers, time
//! series, episode summaries, the text log and the series styles.

use rerun::archetypes::{LineStrips2D, Points2D, Scalars, SeriesLines, TextLog, Transform3D};
use rerun::components::{Color, InterpolationMode, Text, TextLogLevel};
use rerun::datatypes::{Angle, RotationAxisAngle};
use rerun::log::TimeColumn;
use rerun::time::TimePoint;
use rerun::{AnyValues, EntityPath};

use super::Recorder;
use crate::record::path;
use crate::record::store::Store;

impl Recorder {
    /// Sends every queued frame: poses, joints and time series, one chunk per entity.
    pub(super) fn send_queued(&mut self) -> anyhow::Result<()> {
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

        self.send_cps(&plant_t, &acted_t)?;
        let (q, rec) = (&self.queued, &mut self.store);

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
    pub(super) fn log_series_styles(&mut self) -> anyhow::Result<()> {
        let mut styles: Vec<(EntityPath, String, [u8; 3])> = Vec::new();
        let (blue, orange) = ([90, 170, 255], [255, 150, 60]);
        for (name, (t, _)) in self.spec.state_names().iter().zip(&self.state_paths) {
            styles.push((t.clone(), format!("{name} (true)"), blue));
        }
        for (i, o) in self.spec.model().observations.iter().enumerate() {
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
            for (a, act) in self.spec.model().actions.iter().enumerate() {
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
}
