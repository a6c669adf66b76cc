//! Fig. 4: evaluation return vs observation noise σ, ±1 std across seeds,
//! with the paper's Table II beside ours in the paper's study.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::Ctx;
use super::style::{
    Key, LEGEND_W, SIZE, color, draw_legend, line_chart, pe, plant_title, seeds_label, y_range,
};
use crate::report::stats;

/// (σ, mean return, std across seeds) of one point of Fig. 4.
type SigmaPoint = (f64, f64, f64);

/// Fig. 4: evaluation return vs σ with ±1 std (across seeds) error bars.
pub(super) fn draw<DB: DrawingBackend>(
    ctx: &Ctx,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()> {
    let (main, legend) = root.split_horizontally(SIZE.0 - LEGEND_W);
    let sigmas = &ctx.study.sigmas;
    let smax = sigmas.iter().copied().fold(0.0f64, f64::max);
    let smin = sigmas.iter().copied().fold(f64::INFINITY, f64::min);
    let pad = if smax > 0.0 { 0.06 * smax } else { 0.01 };
    // Per series: (σ, mean, std) across seeds.
    let pts: Vec<Vec<SigmaPoint>> = ctx
        .plant
        .series
        .iter()
        .map(|se| {
            sigmas
                .iter()
                .filter_map(|&s| {
                    let v: Vec<f64> = se
                        .cells
                        .iter()
                        .filter_map(|c| c.at_sigma(s))
                        .map(|r| r.mean_return)
                        .collect();
                    (!v.is_empty())
                        .then(|| (s, stats::mean(&v), stats::sample_std(&v).unwrap_or(0.0)))
                })
                .collect()
        })
        .collect();
    // The paper's Table II, once per paper agent, coloured like the first
    // of our agents mapped to it.
    let mut paper_lines: Vec<(String, RGBColor, Vec<SigmaPoint>)> = Vec::new();
    if let Some(p) = ctx.paper {
        for (i, se) in ctx.plant.series.iter().enumerate() {
            if let Some(a) = p.for_series(&ctx.plant.name, se)
                && !paper_lines.iter().any(|(l, ..)| *l == a.label)
            {
                // Only the σ range we evaluated; no error bars (the
                // paper's ± is over episodes, ours over seeds).
                let v = a
                    .table2
                    .iter()
                    .filter(|t| t.sigma >= smin - 1e-9 && t.sigma <= smax + 1e-9)
                    .map(|t| (t.sigma, t.mean, 0.0))
                    .collect();
                paper_lines.push((a.label.clone(), color(i), v));
            }
        }
    }
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for &(_, m, s) in pts
        .iter()
        .flatten()
        .chain(paper_lines.iter().flat_map(|(.., v)| v))
    {
        lo = lo.min(m - s);
        hi = hi.max(m + s);
    }
    let (ylo, yhi) = y_range(lo, hi);
    let title = format!(
        "{}: evaluation return vs observation noise",
        plant_title(ctx.plant)
    );
    let protocol = ctx.study.protocol_short();
    let y_desc = format!("evaluation return ({protocol})");
    let mut chart = line_chart(
        &main,
        title,
        -pad..smax + pad,
        ylo..yhi,
        (
            "observation noise σ (ε ~ N(0, σ²I), observation units)",
            &y_desc,
        ),
        2,
    )?;
    let n = ctx.plant.series.len() as f64;
    // Small horizontal offsets keep overlapping error bars apart.
    let dx = if smax > 0.0 { 0.006 * smax } else { 0.001 };
    let mut keys = vec![Key::Heading("agent (mean ± 1 std over seeds)".into())];
    for (i, (se, p)) in ctx.plant.series.iter().zip(&pts).enumerate() {
        let col = color(i);
        let off = (i as f64 - (n - 1.0) / 2.0) * dx;
        chart
            .draw_series(LineSeries::new(
                p.iter().map(|&(s, m, _)| (s + off, m)),
                col.stroke_width(3),
            ))
            .map_err(pe)?;
        chart
            .draw_series(p.iter().map(|&(s, m, sd)| {
                ErrorBar::new_vertical(s + off, m - sd, m, m + sd, col.stroke_width(2), 14)
            }))
            .map_err(pe)?;
        chart
            .draw_series(
                p.iter()
                    .map(|&(s, m, _)| Circle::new((s + off, m), 6, col.filled())),
            )
            .map_err(pe)?;
        keys.push(Key::Marker(
            col,
            true,
            seeds_label(&se.label, se.cells.len()),
        ));
    }
    if !paper_lines.is_empty() {
        keys.push(Key::Heading("paper, Table II (mean)".into()));
    }
    for (label, col, v) in &paper_lines {
        chart
            .draw_series(DashedLineSeries::new(
                v.iter().map(|&(s, m, _)| (s, m)),
                8,
                6,
                col.mix(0.8).stroke_width(2),
            ))
            .map_err(pe)?;
        chart
            .draw_series(v.iter().flat_map(|&(s, m, _)| {
                [
                    Circle::new((s, m), 6, WHITE.filled()),
                    Circle::new((s, m), 6, col.stroke_width(2)),
                ]
            }))
            .map_err(pe)?;
        keys.push(Key::Dashed(*col, format!("paper {label}")));
    }
    draw_legend(&legend, &keys)
}
