//! The robustness figure of a perturbation sweep: every agent's evaluation
//! return vs the swept physical parameter (±1 std across seeds), with the
//! plant's declared value marked, so model mismatch reads as a curve.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{GREY, Key, LEGEND_W, SIZE, color, draw_legend, line_chart, pe, y_range};
use crate::report::challenges::SweepCurve;

/// Draws `sweep` of `plant` on `root`; `nominal` is the declared value, if known.
pub(super) fn draw<DB: DrawingBackend>(
    plant: &str,
    sweep: &SweepCurve,
    nominal: Option<f64>,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()> {
    let (plot, legend) = root.split_horizontally(SIZE.0 - LEGEND_W);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for st in sweep.agents.iter().flat_map(|(_, v)| v.iter().flatten()) {
        lo = lo.min(st.ret.mean - st.ret.std);
        hi = hi.max(st.ret.mean + st.ret.std);
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let (ylo, yhi) = y_range(lo, hi);
    let x0 = sweep.values.first().copied().unwrap_or(0.0);
    let x1 = sweep.values.last().copied().unwrap_or(1.0);
    let pad = ((x1 - x0) * 0.05).max(1e-9);
    let mut chart = line_chart(
        &plot,
        format!("{plant}: return vs {}", sweep.param),
        (x0 - pad)..(x1 + pad),
        ylo..yhi,
        (&sweep.param, "evaluation return"),
        2,
    )?;
    let mut keys = vec![Key::Heading("agents (mean ± 1 std)".into())];
    for (i, (agent, v)) in sweep.agents.iter().enumerate() {
        let col = color(i);
        let pts: Vec<(f64, f64, f64)> = sweep
            .values
            .iter()
            .zip(v)
            .filter_map(|(x, st)| st.map(|st| (*x, st.ret.mean, st.ret.std)))
            .collect();
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.1)),
                col.stroke_width(3),
            ))
            .map_err(pe)?;
        chart
            .draw_series(pts.iter().map(|&(x, m, sd)| {
                ErrorBar::new_vertical(x, m - sd, m, m + sd, col.stroke_width(2), 12)
            }))
            .map_err(pe)?;
        keys.push(Key::Marker(col, true, agent.clone()));
    }
    if let Some(n) = nominal {
        chart
            .draw_series(DashedLineSeries::new(
                [(n, ylo), (n, yhi)],
                8,
                6,
                GREY.stroke_width(2),
            ))
            .map_err(pe)?;
        keys.push(Key::Heading("reference".into()));
        keys.push(Key::Dashed(GREY, format!("declared value ({n})")));
    }
    draw_legend(&legend, &keys)
}
