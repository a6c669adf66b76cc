//! The CPS side of a recording: the actuator levels the plant received, the
//! steps that broke a safety constraint, and the disturbance forces drawn as
//! arrows on the bodies they push.

use rerun::archetypes::{Arrows2D, Scalars, SeriesLines};
use rerun::components::Color;
use rerun::log::TimeColumn;

use super::Recorder;
use crate::record::path;

/// The longest disturbance arrow drawn, in metres (the largest force of the recording).
const ARROW_LENGTH: f64 = 0.4;

impl Recorder {
    /// Sends `actuator/<name>`, `constraint/violated` and `plant/disturbances`.
    pub(super) fn send_cps(
        &mut self,
        plant_t: &[TimeColumn; 3],
        acted_t: &[TimeColumn; 3],
    ) -> anyhow::Result<()> {
        let q = &self.queued;
        let rec = &mut self.store;
        let names: Vec<String> = self
            .spec
            .model()
            .actuators
            .iter()
            .map(|a| a.name.clone())
            .collect();
        let na = names.len();
        let rows = q.acted.len();
        if na > 0 && q.levels.len() == rows * na {
            for (i, n) in names.iter().enumerate() {
                let v: Vec<f64> = (0..rows).map(|t| q.levels[t * na + i]).collect();
                rec.columns(
                    path(&["actuator", n]),
                    acted_t.clone(),
                    Scalars::new(v).columns_of_unit_batches()?,
                )?;
                rec.log_static(
                    path(&["actuator", n]),
                    &SeriesLines::new()
                        .with_names([format!("{n} (applied level)")])
                        .with_colors([Color::from_rgb(230, 120, 90)]),
                )?;
            }
        }
        if !self.spec.model().constraints.is_empty() && q.violated.len() == rows {
            rec.columns(
                path(&["constraint", "violated"]),
                acted_t.clone(),
                Scalars::new(q.violated.clone()).columns_of_unit_batches()?,
            )?;
        }
        let frames = q.frames.len();
        if q.arrows.len() == frames && q.arrows.iter().any(|a| !a.is_empty()) {
            let fmax = q
                .arrows
                .iter()
                .flatten()
                .map(|(_, f)| f[0].hypot(f[1]))
                .fold(0.0f64, f64::max);
            let k = if fmax > 0.0 { ARROW_LENGTH / fmax } else { 0.0 };
            let flat: Vec<&([f64; 2], [f64; 2])> = q.arrows.iter().flatten().collect();
            let arrows = Arrows2D::update_fields()
                .with_origins(flat.iter().map(|(o, _)| [o[0] as f32, o[1] as f32]))
                .with_vectors(
                    flat.iter()
                        .map(|(_, f)| [(f[0] * k) as f32, (f[1] * k) as f32]),
                )
                .with_colors(flat.iter().map(|_| Color::from_rgb(230, 40, 40)))
                .columns(q.arrows.iter().map(Vec::len))?;
            rec.columns(path(&["plant", "disturbances"]), plant_t.clone(), arrows)?;
        }
        Ok(())
    }
}
