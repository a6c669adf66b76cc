//! The performance profile (rliable): for each agent, the fraction of its
//! evaluation episodes (all seeds pooled) whose return is ≥ τ, as τ sweeps
//! the range of returns; from the per-seed mean returns (runs) when the cells
//! carry no `eval_episodes.csv`.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::Ctx;
use super::style::{
    Key, LEGEND_W, SIZE, color, draw_legend, line_chart, pe, plant_title, seeds_label,
};
use crate::report::compare::pooled_episodes;
use crate::report::stats;
use crate::report::tables::{per_seed, table1_sigma};

/// Points of the τ sweep.
const STEPS: usize = 200;

/// Draws the profile at the Table I σ.
pub(super) fn draw<DB: DrawingBackend>(
    ctx: &Ctx,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()> {
    let (main, legend) = root.split_horizontally(SIZE.0 - LEGEND_W);
    let sigma = table1_sigma(ctx.study);
    // Episodes when every series has them, else runs: one kind per figure.
    let episodes: Vec<Vec<f64>> = ctx
        .plant
        .series
        .iter()
        .map(|se| pooled_episodes(se, sigma))
        .collect();
    let use_episodes = episodes.iter().all(|v| !v.is_empty());
    let scores: Vec<Vec<f64>> = if use_episodes {
        episodes
    } else {
        ctx.plant
            .series
            .iter()
            .map(|se| per_seed(se, sigma, |r| r.mean_return))
            .collect()
    };
    let (lo, hi) = scores
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo.min(0.0), hi)
    } else if lo.is_finite() {
        (lo - 1.0, lo + 1.0)
    } else {
        (0.0, 1.0)
    };
    let taus: Vec<f64> = (0..=STEPS)
        .map(|i| lo + (hi - lo) * i as f64 / STEPS as f64)
        .collect();
    let what = if use_episodes {
        "episodes"
    } else {
        "runs (seeds)"
    };
    let mut chart = line_chart(
        &main,
        format!(
            "{}: performance profile at σ = {}",
            plant_title(ctx.plant),
            crate::report::fmt_sigma(sigma)
        ),
        lo..hi,
        0.0..1.05,
        (
            &format!("return threshold τ ({})", ctx.study.protocol_short()),
            &format!("fraction of {what} with return ≥ τ"),
        ),
        0,
    )?;
    let mut keys = vec![Key::Heading("agent".into())];
    for (i, (se, v)) in ctx.plant.series.iter().zip(&scores).enumerate() {
        if v.is_empty() {
            continue;
        }
        let f = stats::performance_profile(v, &taus);
        chart
            .draw_series(LineSeries::new(
                taus.iter().copied().zip(f),
                color(i).stroke_width(3),
            ))
            .map_err(pe)?;
        keys.push(Key::Line(
            color(i),
            3,
            1.0,
            seeds_label(&se.label, se.cells.len()),
        ));
    }
    draw_legend(&legend, &keys)
}
