//! The hardware-noise figure: left, every VQC agent's evaluation return at
//! each level of the matrix's `eval_gate_noise` sweep (levels in declared
//! order, ±1 std across seeds); right, the classical agents' return vs
//! observation noise σ; both with the solved threshold and a random policy.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::style::{FONT, GREY, Key, LEGEND_W, SIZE, color, draw_legend, line_chart, pe, y_range};
use crate::report::hardware::{HardwarePlant, SOLVED};

/// Draws the figure of one plant on `root`.
pub(super) fn draw<DB: DrawingBackend>(
    p: &HardwarePlant,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()> {
    let (plots, legend) = root.split_horizontally(SIZE.0 - LEGEND_W);
    let (left, right) = plots.split_horizontally((SIZE.0 - LEGEND_W) * 6 / 10);
    let mut lo = p.random.min(SOLVED);
    let mut hi = p.random.max(SOLVED);
    for st in p.vqc.iter().flat_map(|(_, v)| v.iter().flatten()) {
        lo = lo.min(st.mean - st.std);
        hi = hi.max(st.mean + st.std);
    }
    for (_, st) in p.classical.iter().flat_map(|(_, v)| v) {
        lo = lo.min(st.mean - st.std);
        hi = hi.max(st.mean + st.std);
    }
    let (ylo, yhi) = y_range(lo, hi);
    let n = p.levels.len().max(1);
    let mut keys = vec![Key::Heading("VQC (left; mean ± 1 std)".into())];

    let levels = p.levels.clone();
    let mut chart = ChartBuilder::on(&left)
        .caption(
            format!("{}: VQC return vs hardware noise", p.plant),
            (FONT, 26),
        )
        .margin(18)
        .x_label_area_size(130)
        .y_label_area_size(92)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), ylo..yhi)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                // plotters centres a rotated label on its tick whatever its
                // anchor; blank padding as long as the name puts the name
                // itself below the axis.
                levels.get(i as usize).map_or_else(String::new, |l| {
                    format!("{}{l}", " ".repeat(l.chars().count() * 3 / 2 + 1))
                })
            } else {
                String::new()
            }
        })
        .y_desc(format!("evaluation return (σ = {})", p.sigma))
        .axis_desc_style((FONT, 20))
        .label_style((FONT, 16))
        // After label_style, which sets both axes: level names stand upright.
        .x_label_style((FONT, 15).into_font().transform(FontTransform::Rotate90))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(pe)?;
    reference_lines(&mut chart, -0.5, n as f64 - 0.5, p.random)?;
    let k = p.vqc.len();
    for (i, (agent, v)) in p.vqc.iter().enumerate() {
        let col = color(i);
        // Agents side by side within each level's slot, so their bars do not hide each other.
        let dx = if k > 1 {
            0.5 * (i as f64 / (k - 1) as f64 - 0.5)
        } else {
            0.0
        };
        let pts: Vec<(f64, f64, f64)> = v
            .iter()
            .enumerate()
            .filter_map(|(x, st)| st.map(|st| (x as f64 + dx, st.mean, st.std)))
            .collect();
        // Levels are categories (a p2 sweep, a readout sweep, devices), so
        // points are not joined by lines.
        chart
            .draw_series(pts.iter().map(|&(x, m, sd)| {
                ErrorBar::new_vertical(x, m - sd, m, m + sd, col.stroke_width(2), 12)
            }))
            .map_err(pe)?;
        chart
            .draw_series(
                pts.iter()
                    .map(|&(x, m, _)| Circle::new((x, m), 6, col.filled())),
            )
            .map_err(pe)?;
        keys.push(Key::Marker(col, true, agent.clone()));
    }

    let smax = p
        .classical
        .iter()
        .flat_map(|(_, v)| v.iter().map(|(s, _)| *s))
        .fold(0.0f64, f64::max);
    let pad = if smax > 0.0 { 0.06 * smax } else { 0.01 };
    let mut chart = line_chart(
        &right,
        "classical agents vs σ".into(),
        -pad..smax + pad,
        ylo..yhi,
        ("observation noise σ", "evaluation return"),
        2,
    )?;
    reference_lines(&mut chart, -pad, smax + pad, p.random)?;
    if !p.classical.is_empty() {
        keys.push(Key::Heading("classical (right)".into()));
    }
    for (i, (label, v)) in p.classical.iter().enumerate() {
        let col = color(p.vqc.len() + i);
        chart
            .draw_series(LineSeries::new(
                v.iter().map(|(s, st)| (*s, st.mean)),
                col.stroke_width(3),
            ))
            .map_err(pe)?;
        chart
            .draw_series(v.iter().map(|(s, st)| {
                ErrorBar::new_vertical(
                    *s,
                    st.mean - st.std,
                    st.mean,
                    st.mean + st.std,
                    col.stroke_width(2),
                    12,
                )
            }))
            .map_err(pe)?;
        keys.push(Key::Marker(col, true, label.clone()));
    }
    keys.push(Key::Heading("references".into()));
    keys.push(Key::Dashed(BLACK, format!("solved ({SOLVED:.0})")));
    keys.push(Key::Dashed(GREY, format!("random ({:.1})", p.random)));
    draw_legend(&legend, &keys)
}

/// Dashed horizontal lines at the solved threshold and the random policy.
fn reference_lines<DB: DrawingBackend>(
    chart: &mut ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    x0: f64,
    x1: f64,
    random: f64,
) -> anyhow::Result<()> {
    for (y, col) in [(SOLVED, BLACK), (random, GREY)] {
        chart
            .draw_series(DashedLineSeries::new(
                [(x0, y), (x1, y)],
                8,
                6,
                col.stroke_width(2),
            ))
            .map_err(pe)?;
    }
    Ok(())
}
