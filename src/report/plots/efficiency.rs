//! Fig. 5: model size and training cost, ours beside the paper's where the
//! paper reports the agent — four panels: trained parameters (policy, and
//! the critic on top of it), training time (with the paper's 38.7 s / 51.4 s
//! bars), cost per 1,000 environment steps, and, for VQCs, circuit executions
//! under adjoint and under parameter shift with the hardware estimate.

use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Ctx;
use super::style::{
    FONT, GREY, Key, LEGEND_W, SIZE, color, draw_legend, fmt_seconds, fmt_thousands, pe,
    plant_title, seeds_label, tick_decimals,
};
use crate::report::format::sig_decimals;
use crate::report::work::{circuit_work, fmt_count, fmt_duration, hardware_seconds, updates};
use crate::report::{paper_agents, stats};

/// Fig. 5: four bar panels (see the module doc).
pub(super) fn draw<DB: DrawingBackend>(
    ctx: &Ctx,
    root: &DrawingArea<DB, Shift>,
) -> anyhow::Result<()> {
    let (main, legend) = root.split_horizontally(SIZE.0 - LEGEND_W);
    let main = main
        .margin(8, 0, 0, 0)
        .titled(
            &format!("{}: model size and training cost", plant_title(ctx.plant)),
            (FONT, 26),
        )
        .map_err(pe)?;
    let series = &ctx.plant.series;
    let refs = paper_agents(ctx.paper, ctx.plant);
    let with_paper = refs.iter().any(|r| r.is_some());
    let (w, shift) = if with_paper { (0.36, 0.2) } else { (0.6, 0.0) };
    let labels: Vec<String> = series.iter().map(|s| s.label.clone()).collect();

    let mut params = Vec::new();
    let mut times = Vec::new();
    let mut per_1k = Vec::new();
    let mut circuits = Vec::new();
    for (i, (se, r)) in series.iter().zip(&refs).enumerate() {
        let x = i as f64 - if r.is_some() { shift } else { 0.0 };
        let mean_of = |f: &dyn Fn(&crate::report::Cell) -> f64| {
            stats::mean(&se.cells.iter().map(f).collect::<Vec<_>>())
        };
        let policy = mean_of(&|c| c.num_params as f64);
        let total = mean_of(&|c| c.total_params() as f64);
        if total > policy {
            // The critic's share, lighter, above the policy's.
            params.push(Bar::light(
                x,
                w,
                total,
                color(i),
                format!(
                    "{} + {}",
                    fmt_thousands(policy),
                    fmt_thousands(total - policy)
                ),
            ));
            params.push(Bar::ours(x, w, policy, None, color(i), String::new()));
        } else {
            params.push(Bar::ours(
                x,
                w,
                policy,
                None,
                color(i),
                fmt_thousands(policy),
            ));
        }
        let t: Vec<f64> = se
            .cells
            .iter()
            .filter_map(|c| c.timing.as_ref())
            .map(|t| t.train_seconds)
            .collect();
        if !t.is_empty() {
            let (m, sd) = (stats::mean(&t), stats::sample_std(&t).unwrap_or(0.0));
            times.push(Bar::ours(x, w, m, Some(sd), color(i), fmt_seconds(m)));
        }
        let k: Vec<f64> = se
            .cells
            .iter()
            .filter_map(|c| c.timing.as_ref())
            .map(|t| t.us_per_step)
            .collect();
        if !k.is_empty() {
            // µs per step = ms per 1,000 steps.
            let (m, sd) = (stats::mean(&k), stats::sample_std(&k).unwrap_or(0.0));
            per_1k.push(Bar::ours(
                i as f64,
                0.6,
                m,
                Some(sd),
                color(i),
                format!("{m:.*} ms", sig_decimals(m)),
            ));
        }
        if !se.cells.is_empty() && se.cells.iter().all(|c| c.circuit_params.is_some()) {
            let works: Vec<_> = se
                .cells
                .iter()
                .map(|c| {
                    let w = circuit_work(c.train_env_steps, c.circuit_params.unwrap_or(0));
                    (w, hardware_seconds(&w, c.train_env_steps, updates(c)))
                })
                .collect();
            let adj = stats::mean(&works.iter().map(|w| w.0.adjoint).collect::<Vec<_>>());
            let sh = stats::mean(&works.iter().map(|w| w.0.shift).collect::<Vec<_>>());
            let hw = stats::mean(&works.iter().map(|w| w.1).collect::<Vec<_>>());
            circuits.push(Bar::ours(
                i as f64 - 0.2,
                0.36,
                adj,
                None,
                color(i),
                fmt_count(adj),
            ));
            circuits.push(Bar::light(
                i as f64 + 0.2,
                0.36,
                sh,
                color(i),
                format!("{} (≈ {})", fmt_count(sh), fmt_duration(hw)),
            ));
        }
        if let Some(a) = r {
            let x = i as f64 + shift;
            let approx = if a.params_approximate { "≈" } else { "" };
            params.push(Bar::light(
                x,
                w,
                a.params,
                color(i),
                format!("{approx}{}", fmt_thousands(a.params)),
            ));
            times.push(Bar::light(
                x,
                w,
                a.train_seconds,
                color(i),
                fmt_seconds(a.train_seconds),
            ));
        }
    }
    // Without a VQC there is no circuit panel: three panels in a row, not an empty fourth.
    let panels = if circuits.is_empty() {
        main.split_evenly((1, 3))
    } else {
        main.split_evenly((2, 2))
    };
    bar_panel(
        &panels[0],
        "trained parameters (policy + critic)",
        "count (log)",
        &labels,
        &params,
        true,
    )?;
    // Training times can differ by orders of magnitude (ours vs the
    // paper's Python stack): switch to a log axis when they do.
    let positive: Vec<f64> = times.iter().map(|b| b.value).filter(|v| *v > 0.0).collect();
    let (tmin, tmax) = positive
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let log_time = positive.len() == times.len() && !times.is_empty() && tmax / tmin > 30.0;
    bar_panel(
        &panels[1],
        "wall-clock training time",
        if log_time { "seconds (log)" } else { "seconds" },
        &labels,
        &times,
        log_time,
    )?;
    bar_panel(
        &panels[2],
        "training cost per 1,000 env steps",
        "ms",
        &labels,
        &per_1k,
        false,
    )?;
    if !circuits.is_empty() {
        bar_panel(
            &panels[3],
            "VQC circuit executions in training",
            "executions (log)",
            &labels,
            &circuits,
            true,
        )?;
    }

    let mut keys = vec![Key::Heading("agent".into())];
    for (i, se) in series.iter().enumerate() {
        keys.push(Key::Bar(
            color(i),
            1.0,
            seeds_label(&se.label, se.cells.len()),
        ));
    }
    keys.push(Key::Heading("bars".into()));
    keys.push(Key::Bar(GREY, 1.0, "ours (mean ± 1 std)".into()));
    if with_paper {
        keys.push(Key::Bar(GREY, 0.3, "light: the paper's (published)".into()));
    }
    keys.push(Key::Bar(GREY, 0.3, "light above solid: critic".into()));
    if !circuits.is_empty() {
        keys.push(Key::Heading("circuit panel".into()));
        keys.push(Key::Bar(GREY, 1.0, "adjoint (simulator)".into()));
        keys.push(Key::Bar(GREY, 0.3, "parameter shift".into()));
        keys.push(Key::Heading("(≈ hardware estimate,".into()));
        keys.push(Key::Heading(" see summary.md)".into()));
    }
    if series
        .iter()
        .any(|se| se.cells.iter().any(|c| c.timing.is_none()))
    {
        keys.push(Key::Heading("some cells lack timing.json".into()));
    }
    draw_legend(&legend, &keys)
}

/// One bar of a Fig. 5 panel.
struct Bar {
    x: f64,
    width: f64,
    value: f64,
    std: Option<f64>,
    color: RGBColor,
    /// Ours: solid. Light fill with an outline: the paper's, a critic's
    /// share, or the parameter-shift count.
    paper: bool,
    text: String,
}

impl Bar {
    fn ours(
        x: f64,
        width: f64,
        value: f64,
        std: Option<f64>,
        color: RGBColor,
        text: String,
    ) -> Bar {
        Bar {
            x,
            width,
            value,
            std,
            color,
            paper: false,
            text,
        }
    }
    fn light(x: f64, width: f64, value: f64, color: RGBColor, text: String) -> Bar {
        Bar {
            x,
            width,
            value,
            std: None,
            color,
            paper: true,
            text,
        }
    }
}

/// A bar chart over categories 0..labels.len() on a linear or log y axis.
fn bar_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    labels: &[String],
    bars: &[Bar],
    log: bool,
) -> anyhow::Result<()> {
    let top = bars
        .iter()
        .map(|b| b.value + b.std.unwrap_or(0.0))
        .fold(0.0f64, f64::max);
    let n = labels.len().max(1);
    let x_fmt = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
            labels[i as usize].clone()
        } else {
            String::new()
        }
    };
    let xr = -0.5..n as f64 - 0.5;
    if log {
        let bottom = bars
            .iter()
            .map(|b| b.value)
            .filter(|v| *v > 0.0)
            .fold(f64::INFINITY, f64::min);
        // Whole decades below the smallest bar, so every bar has visible height.
        let bottom = if bottom.is_finite() {
            10f64.powf((bottom.log10() - 0.3).floor())
        } else {
            1.0
        };
        let bottom = if bottom >= 1.0 { 1.0 } else { bottom };
        let top = (top.max(bottom * 10.0)) * 6.0;
        let mut chart = bar_builder(area, caption)
            .build_cartesian_2d(xr, (bottom..top).log_scale())
            .map_err(pe)?;
        let y_fmt = |y: &f64| {
            if *y >= 1.0 {
                fmt_thousands(*y)
            } else {
                format!("{y:.*}", sig_decimals(*y).saturating_sub(2))
            }
        };
        bar_mesh(&mut chart, n, &x_fmt, y_desc, &y_fmt)?;
        // Bars and whiskers stop at the axis floor; labels sit a factor above.
        draw_bars(&mut chart, bars, Some(bottom), |b, v, sd| {
            if sd > 0.0 {
                (b.value + sd) * 1.15
            } else {
                v * 1.15
            }
        })
    } else {
        let top = if top > 0.0 { top * 1.2 } else { 1.0 };
        let mut chart = bar_builder(area, caption)
            .build_cartesian_2d(xr, 0.0..top)
            .map_err(pe)?;
        // As many decimals as ~10 ticks over [0, top] need to stay distinct.
        let decimals = tick_decimals(top);
        let y_fmt = |y: &f64| format!("{y:.decimals$}");
        bar_mesh(&mut chart, n, &x_fmt, y_desc, &y_fmt)?;
        draw_bars(&mut chart, bars, None, |b, _, sd| {
            b.value + sd + 0.015 * top
        })
    }
}

/// The axes of a bar panel: category labels below, no vertical grid.
fn bar_mesh<DB: DrawingBackend, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, Y>>,
    n: usize,
    x_fmt: &dyn Fn(&f64) -> String,
    y_desc: &str,
    y_fmt: &dyn Fn(&f64) -> String,
) -> anyhow::Result<()>
where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(x_fmt)
        .y_desc(y_desc)
        .y_label_formatter(y_fmt)
        .axis_desc_style((FONT, 17))
        .label_style((FONT, 13))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(pe)
}

/// Draws every bar, its ±1 std whisker (when it has a positive std) and its
/// value label at `label_y(bar, drawn height, std)`. With a `floor` (a log
/// axis), bars and whiskers are clipped to it.
fn draw_bars<DB: DrawingBackend, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, Y>>,
    bars: &[Bar],
    floor: Option<f64>,
    label_y: impl Fn(&Bar, f64, f64) -> f64,
) -> anyhow::Result<()>
where
    Y: Ranged<ValueType = f64>,
{
    for b in bars {
        let (lo, hi) = (b.x - b.width / 2.0, b.x + b.width / 2.0);
        let (base, v) = match floor {
            Some(f) => (f, b.value.max(f)),
            None => (0.0, b.value),
        };
        chart
            .draw_series(bar_shapes(lo, hi, base, v, b))
            .map_err(pe)?;
        let sd = b.std.unwrap_or(0.0);
        if sd > 0.0 {
            let wlo = match floor {
                Some(f) => (b.value - sd).max(f),
                None => b.value - sd,
            };
            chart
                .draw_series(whisker(b.x, wlo, b.value + sd, 0.08, BLACK.stroke_width(2)))
                .map_err(pe)?;
        }
        chart
            .draw_series(std::iter::once(Text::new(
                b.text.clone(),
                (b.x, label_y(b, v, sd)),
                value_style(),
            )))
            .map_err(pe)?;
    }
    Ok(())
}

fn bar_builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &'b str,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.caption(caption, (FONT, 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80);
    b
}

fn value_style() -> TextStyle<'static> {
    TextStyle::from((FONT, 13).into_font()).pos(Pos::new(HPos::Center, VPos::Bottom))
}

fn bar_shapes(x0: f64, x1: f64, y0: f64, y1: f64, b: &Bar) -> Vec<Rectangle<(f64, f64)>> {
    if b.paper {
        vec![
            Rectangle::new([(x0, y0), (x1, y1)], b.color.mix(0.3).filled()),
            Rectangle::new([(x0, y0), (x1, y1)], b.color.stroke_width(2)),
        ]
    } else {
        vec![Rectangle::new([(x0, y0), (x1, y1)], b.color.filled())]
    }
}

/// A vertical ±1 std whisker with caps of half-width `cap` (data units);
/// plotters' ErrorBar also draws a mean marker, unwanted on a bar.
fn whisker(x: f64, lo: f64, hi: f64, cap: f64, style: ShapeStyle) -> [PathElement<(f64, f64)>; 3] {
    [
        PathElement::new(vec![(x, lo), (x, hi)], style),
        PathElement::new(vec![(x - cap, lo), (x + cap, lo)], style),
        PathElement::new(vec![(x - cap, hi), (x + cap, hi)], style),
    ]
}
