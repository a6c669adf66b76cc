//! Fig. 2 (learning curves: raw return and MA(10) over every training
//! episode) and Fig. 3 (the last 100 episodes, MA(10)), mean across seeds
//! with a ±1 std band.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::Ctx;
use super::style::{
    GREY, Key, LEGEND_W, SIZE, color, draw_legend, line_chart, pe, plant_title, seeds_label,
    y_range,
};
use crate::report::{PlantResults, stats};

/// One series' training curve across seeds.
pub(super) struct Curve {
    label: String,
    seeds: usize,
    /// Mean across seeds of the raw per-episode return.
    raw_mean: Vec<f64>,
    /// Mean across seeds of each seed's MA(10).
    ma_mean: Vec<f64>,
    /// The ±1 std band of MA(10) across seeds (sample std, 0 with one
    /// seed), clipped to the range the seeds' MA(10) actually span, so the
    /// band never claims returns above the plant's maximum (500 on CartPole).
    band: Vec<(f64, f64)>,
}

/// Every series' training curve: raw mean, MA(10) mean and band across seeds.
pub(super) fn training_curves(plant: &PlantResults) -> Vec<Curve> {
    plant
        .series
        .iter()
        .map(|se| {
            let raws: Vec<&[f64]> = se
                .cells
                .iter()
                .map(|c| c.train_returns.as_slice())
                .collect();
            let mas: Vec<Vec<f64>> = raws.iter().map(|r| stats::moving_average(r, 10)).collect();
            let len = raws.iter().map(|r| r.len()).max().unwrap_or(0);
            let at = |vs: &[&[f64]], e: usize| -> Vec<f64> {
                vs.iter().filter_map(|v| v.get(e).copied()).collect()
            };
            let ma_refs: Vec<&[f64]> = mas.iter().map(|v| v.as_slice()).collect();
            Curve {
                label: se.label.clone(),
                seeds: se.cells.len(),
                raw_mean: (0..len).map(|e| stats::mean(&at(&raws, e))).collect(),
                ma_mean: (0..len).map(|e| stats::mean(&at(&ma_refs, e))).collect(),
                band: (0..len)
                    .map(|e| {
                        let v = at(&ma_refs, e);
                        let (m, sd) = (stats::mean(&v), stats::sample_std(&v).unwrap_or(0.0));
                        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                        ((m - sd).max(lo), (m + sd).min(hi))
                    })
                    .collect(),
            }
        })
        .collect()
}

/// Fig. 2 (`zoom = false`) and Fig. 3 (`zoom = true`).
pub(super) fn draw<DB: DrawingBackend>(
    ctx: &Ctx,
    root: &DrawingArea<DB, Shift>,
    zoom: bool,
) -> anyhow::Result<()> {
    let (main, legend) = root.split_horizontally(SIZE.0 - LEGEND_W);
    let len = ctx
        .curves
        .iter()
        .map(|c| c.ma_mean.len())
        .max()
        .unwrap_or(0)
        .max(1);
    // Fig. 3: the last 100 episodes of the longest run (every agent's
    // last 100 when they all trained equally long). Episodes are 1-based.
    let first = if zoom { len.saturating_sub(100) + 1 } else { 1 };
    let in_range = |e: usize| e + 1 >= first;
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for c in ctx.curves {
        for e in (0..c.ma_mean.len()).filter(|&e| in_range(e)) {
            lo = lo.min(c.band[e].0);
            hi = hi.max(c.band[e].1);
            if !zoom {
                lo = lo.min(c.raw_mean[e]);
                hi = hi.max(c.raw_mean[e]);
            }
        }
    }
    let (ylo, yhi) = y_range(lo, hi);
    let seeds = ctx.curves.iter().map(|c| c.seeds).max().unwrap_or(0);
    let title = if zoom {
        format!(
            "{}: last 100 training episodes, MA(10) (mean ± 1 std over seeds)",
            plant_title(ctx.plant)
        )
    } else {
        format!(
            "{}: training return per episode (mean over {seeds} seed{})",
            plant_title(ctx.plant),
            if seeds == 1 { "" } else { "s" }
        )
    };
    let x_lo = first as f64;
    let x_hi = (len as f64).max(x_lo + 1.0);
    let mut chart = line_chart(
        &main,
        title,
        x_lo..x_hi,
        ylo..yhi,
        ("training episode", "episode return (sum of rewards)"),
        0,
    )?;
    let mut keys = vec![Key::Heading("agent".into())];
    // Agents evaluated but not trained here (ONNX models) have no curve.
    let untrained: Vec<&str> = ctx
        .curves
        .iter()
        .filter(|c| c.ma_mean.is_empty())
        .map(|c| c.label.as_str())
        .collect();
    for (i, c) in ctx.curves.iter().enumerate() {
        let col = color(i);
        let xs = |e: usize| (e + 1) as f64;
        let idx: Vec<usize> = (0..c.ma_mean.len()).filter(|&e| in_range(e)).collect();
        if idx.is_empty() {
            continue;
        }
        let mut band: Vec<(f64, f64)> = idx.iter().map(|&e| (xs(e), c.band[e].1)).collect();
        band.extend(idx.iter().rev().map(|&e| (xs(e), c.band[e].0)));
        chart
            .draw_series(std::iter::once(Polygon::new(band, col.mix(0.18).filled())))
            .map_err(pe)?;
        if !zoom {
            chart
                .draw_series(LineSeries::new(
                    idx.iter().map(|&e| (xs(e), c.raw_mean[e])),
                    col.mix(0.4).stroke_width(1),
                ))
                .map_err(pe)?;
        }
        chart
            .draw_series(LineSeries::new(
                idx.iter().map(|&e| (xs(e), c.ma_mean[e])),
                col.stroke_width(3),
            ))
            .map_err(pe)?;
        keys.push(Key::Line(col, 4, 1.0, seeds_label(&c.label, c.seeds)));
    }
    if !untrained.is_empty() {
        keys.push(Key::Heading(format!(
            "not trained here: {}",
            untrained.join(", ")
        )));
    }
    keys.push(Key::Heading("line style".into()));
    if !zoom {
        keys.push(Key::Line(GREY, 1, 0.6, "raw return, mean".into()));
    }
    keys.push(Key::Line(GREY, 3, 1.0, "MA(10), mean".into()));
    keys.push(Key::Band(GREY, "± 1 std of MA(10)".into()));
    draw_legend(&legend, &keys)
}
