//! What the figures share: the embedded font, the palette, the canvas size,
//! the axes of a line chart, the hand-drawn legend, and number formats.

use std::ops::Range;
use std::sync::OnceLock;

use anyhow::bail;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::PlantResults;

pub(super) const FONT: &str = "sans-serif";
static DEJAVU_SANS: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded DejaVu Sans under every family name plotters may ask for.
pub(super) fn ensure_font() -> anyhow::Result<()> {
    static OK: OnceLock<bool> = OnceLock::new();
    let ok = *OK.get_or_init(|| {
        ["sans-serif", "serif", "monospace"].iter().all(|family| {
            [FontStyle::Normal, FontStyle::Bold]
                .into_iter()
                .all(|style| plotters::style::register_font(family, style, DEJAVU_SANS).is_ok())
        })
    });
    if !ok {
        bail!("the embedded font assets/fonts/DejaVuSans.ttf could not be loaded");
    }
    Ok(())
}

/// matplotlib's tab10: distinct, colour-blind-friendlier than pure RGB.
pub(super) const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];
pub(super) const GREY: RGBColor = RGBColor(90, 90, 90);

pub(super) fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

pub(super) fn pe<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plotting failed: {e}")
}

pub(super) const SIZE: (u32, u32) = (1400, 760);
pub(super) const LEGEND_W: u32 = 340;

/// A y range covering `lo..hi` with 5% padding; starts at 0 for non-negative data.
pub(super) fn y_range(lo: f64, hi: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let span = (hi - lo).max(1e-9);
    let lo = if lo >= 0.0 && lo <= 0.5 * hi {
        0.0
    } else {
        lo - 0.05 * span
    };
    let hi = hi + 0.05 * span;
    if hi - lo < 1e-9 {
        (lo - 1.0, hi + 1.0)
    } else {
        (lo, hi)
    }
}

/// One entry of a hand-drawn legend (so the legend never hides data).
pub(super) enum Key {
    Line(RGBColor, u32, f64, String),
    Dashed(RGBColor, String),
    Band(RGBColor, String),
    Marker(RGBColor, bool, String),
    Bar(RGBColor, f64, String),
    Heading(String),
}

pub(super) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    keys: &[Key],
) -> anyhow::Result<()> {
    let text = TextStyle::from((FONT, 19).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    let head = TextStyle::from((FONT, 20).into_font().style(FontStyle::Bold))
        .pos(Pos::new(HPos::Left, VPos::Center));
    let mut y = 90;
    let x0 = 14;
    for k in keys {
        let label_pos = (x0 + 48, y);
        match k {
            Key::Heading(t) => {
                area.draw(&Text::new(t.clone(), (x0, y), head.clone()))
                    .map_err(pe)?;
                y += 34;
                continue;
            }
            Key::Line(c, w, alpha, _) => {
                area.draw(&PathElement::new(
                    vec![(x0, y), (x0 + 38, y)],
                    c.mix(*alpha).stroke_width(*w),
                ))
                .map_err(pe)?;
            }
            Key::Dashed(c, _) => {
                for i in 0..3 {
                    let a = x0 + i * 14;
                    area.draw(&PathElement::new(
                        vec![(a, y), (a + 8, y)],
                        c.stroke_width(3),
                    ))
                    .map_err(pe)?;
                }
            }
            Key::Band(c, _) => {
                area.draw(&Rectangle::new(
                    [(x0, y - 9), (x0 + 38, y + 9)],
                    c.mix(0.2).filled(),
                ))
                .map_err(pe)?;
            }
            Key::Marker(c, filled, _) => {
                let style = if *filled {
                    c.filled()
                } else {
                    c.stroke_width(2)
                };
                area.draw(&Circle::new((x0 + 19, y), 7, style))
                    .map_err(pe)?;
            }
            Key::Bar(c, alpha, _) => {
                area.draw(&Rectangle::new(
                    [(x0 + 6, y - 10), (x0 + 32, y + 10)],
                    c.mix(*alpha).filled(),
                ))
                .map_err(pe)?;
                area.draw(&Rectangle::new(
                    [(x0 + 6, y - 10), (x0 + 32, y + 10)],
                    BLACK.stroke_width(1),
                ))
                .map_err(pe)?;
            }
        }
        let label = match k {
            Key::Line(.., l)
            | Key::Dashed(_, l)
            | Key::Band(_, l)
            | Key::Marker(.., l)
            | Key::Bar(.., l) => l,
            Key::Heading(_) => unreachable!(),
        };
        area.draw(&Text::new(label.clone(), label_pos, text.clone()))
            .map_err(pe)?;
        y += 32;
    }
    Ok(())
}

pub(super) fn plant_title(plant: &PlantResults) -> String {
    plant.name.clone()
}

/// A legend entry: the series label and how many training seeds it averages.
pub(super) fn seeds_label(label: &str, seeds: usize) -> String {
    let s = if seeds == 1 { "" } else { "s" };
    format!("{label} ({seeds} seed{s})")
}

/// Decimals that keep ~10 tick labels over `span` distinct (0 for returns,
/// 1 for fractions in [0, 1]): a step of span/10 needs ⌈−log₁₀ step⌉ of them.
pub(super) fn tick_decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 0;
    }
    (-(span / 10.0).log10()).ceil().clamp(0.0, 6.0) as usize
}

/// A line chart's drawing context: f64 × f64 axes.
pub(super) type LineChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A line chart of Figs. 2–4 on `area`, titled, with its axes, labels and a
/// light grid drawn: x labels with at least `x_decimals` decimals, and both
/// axes with as many as their range needs to stay distinct ([`tick_decimals`]).
pub(super) fn line_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: String,
    x: Range<f64>,
    y: Range<f64>,
    (x_desc, y_desc): (&str, &str),
    x_decimals: usize,
) -> anyhow::Result<LineChart<'a, DB>> {
    // At most one x label per ~90 px, so a narrow panel's labels do not collide.
    let x_labels = (area.dim_in_pixel().0 / 90).clamp(2, 10) as usize;
    let y_decimals = tick_decimals(y.end - y.start);
    // A narrow x range (one σ, padded to ±0.01) needs more than the caller's decimals.
    let x_decimals = x_decimals.max(tick_decimals(x.end - x.start));
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 28))
        .margin(18)
        .x_label_area_size(64)
        .y_label_area_size(92)
        .build_cartesian_2d(x, y)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style((FONT, 22))
        .label_style((FONT, 18))
        .x_labels(x_labels)
        .x_label_formatter(&|x| format!("{x:.x_decimals$}"))
        .y_label_formatter(&|y| format!("{y:.y_decimals$}"))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(pe)?;
    Ok(chart)
}

/// `4,610`.
pub(super) fn fmt_thousands(v: f64) -> String {
    crate::report::format::fmt_thousands(v)
}

/// `38.7 s`, `0.0349 s`: three significant digits.
pub(super) fn fmt_seconds(v: f64) -> String {
    format!("{v:.*} s", crate::report::format::sig_decimals(v))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn y_range_pads_and_anchors_at_zero() {
        assert_eq!(y_range(10.0, 500.0).0, 0.0);
        let (lo, hi) = y_range(-200.0, -100.0);
        assert!(lo < -200.0 && hi > -100.0);
        let (lo, hi) = y_range(5.0, 5.0);
        assert!(hi > lo);
    }
}
