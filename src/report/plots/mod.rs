//! The report's figures, each as PNG and SVG, drawn with `plotters`:
//!
//! | file stem          | paper  | what                                                         |
//! |--------------------|--------|--------------------------------------------------------------|
//! | `learning_curves`  | Fig. 2 | raw per-episode training return (thin) and MA(10) (bold), mean across seeds, ±1 std band |
//! | `last100`          | Fig. 3 | the last 100 training episodes, MA(10), ±1 std band          |
//! | `noise_robustness` | Fig. 4 | evaluation return vs σ, error bars ±1 std across seeds       |
//! | `efficiency`       | Fig. 5 | bars: trainable parameters (log scale) and training time     |
//!
//! With several plants every stem gets a `_<plant>` suffix. Text is drawn with
//! DejaVu Sans embedded in the binary (`assets/fonts/`), so PNGs render the
//! same on a machine without any system font.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::stats;
use super::{PaperReference, PlantResults, Study};

/// File stems (no extension) of one plant's four figures.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotStems {
    /// Fig. 2.
    pub learning_curves: String,
    /// Fig. 3.
    pub last100: String,
    /// Fig. 4.
    pub noise_robustness: String,
    /// Fig. 5.
    pub efficiency: String,
}

/// The stems of every plant's figures: `learning_curves`, … for a one-plant
/// study, `learning_curves_<plant>`, … with several plants.
pub fn plot_file_stems(study: &Study) -> Vec<PlotStems> {
    let multi = study.plants.len() > 1;
    study
        .plants
        .iter()
        .map(|p| {
            let suffix = if multi {
                format!("_{}", file_safe(&p.name))
            } else {
                String::new()
            };
            PlotStems {
                learning_curves: format!("learning_curves{suffix}"),
                last100: format!("last100{suffix}"),
                noise_robustness: format!("noise_robustness{suffix}"),
                efficiency: format!("efficiency{suffix}"),
            }
        })
        .collect()
}

/// A plant name (possibly a path to a .toml) as a file-name fragment.
fn file_safe(name: &str) -> String {
    let stem = Path::new(name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| name.to_string());
    stem.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

const FONT: &str = "sans-serif";
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded DejaVu Sans under every family name plotters may ask for.
fn ensure_font() -> anyhow::Result<()> {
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
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];
const GREY: RGBColor = RGBColor(90, 90, 90);

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn pe<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plotting failed: {e}")
}

const SIZE: (u32, u32) = (1400, 760);
const LEGEND_W: u32 = 340;

/// Writes one plant's four figures (PNG and SVG) into `out`; returns the paths.
pub fn write_plots(
    study: &Study,
    plant: &PlantResults,
    paper: Option<&PaperReference>,
    out: &Path,
    stems: &PlotStems,
) -> anyhow::Result<Vec<PathBuf>> {
    ensure_font()?;
    let curves = training_curves(plant);
    let ctx = Ctx {
        study,
        plant,
        paper,
        curves: &curves,
    };
    let mut files = Vec::new();
    files.extend(render(
        &ctx,
        Figure::LearningCurves,
        out,
        &stems.learning_curves,
    )?);
    files.extend(render(&ctx, Figure::Last100, out, &stems.last100)?);
    files.extend(render(
        &ctx,
        Figure::NoiseRobustness,
        out,
        &stems.noise_robustness,
    )?);
    files.extend(render(&ctx, Figure::Efficiency, out, &stems.efficiency)?);
    Ok(files)
}

#[derive(Clone, Copy)]
enum Figure {
    LearningCurves,
    Last100,
    NoiseRobustness,
    Efficiency,
}

struct Ctx<'a> {
    study: &'a Study,
    plant: &'a PlantResults,
    paper: Option<&'a PaperReference>,
    curves: &'a [Curve],
}

impl Ctx<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        fig: Figure,
        root: &DrawingArea<DB, Shift>,
    ) -> anyhow::Result<()> {
        root.fill(&WHITE).map_err(pe)?;
        match fig {
            Figure::LearningCurves => self.learning_curves(root, false),
            Figure::Last100 => self.learning_curves(root, true),
            Figure::NoiseRobustness => self.noise_robustness(root),
            Figure::Efficiency => self.efficiency(root),
        }
    }
}

/// Draws `fig` to `out/stem.png` and `out/stem.svg`, each written atomically.
fn render(ctx: &Ctx, fig: Figure, out: &Path, stem: &str) -> anyhow::Result<[PathBuf; 2]> {
    let png = out.join(format!("{stem}.png"));
    // The bitmap encoder picks the format from the extension, so the temp
    // file must end in .png too.
    let tmp = out.join(format!(".{stem}.tmp{}.png", std::process::id()));
    {
        let root = BitMapBackend::new(&tmp, SIZE).into_drawing_area();
        ctx.draw(fig, &root)?;
        root.present()
            .map_err(pe)
            .with_context(|| format!("cannot write {}", png.display()))?;
    }
    std::fs::rename(&tmp, &png).with_context(|| format!("cannot write {}", png.display()))?;

    let svg_path = out.join(format!("{stem}.svg"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        ctx.draw(fig, &root)?;
        root.present().map_err(pe)?;
    }
    crate::io::write_text(&svg_path, &svg)?;
    Ok([png, svg_path])
}

/// (σ, mean return, std across seeds) of one point of Fig. 4.
type SigmaPoint = (f64, f64, f64);

/// One series' training curve across seeds.
struct Curve {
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

fn training_curves(plant: &PlantResults) -> Vec<Curve> {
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

/// A y range covering `lo..hi` with 5% padding; starts at 0 for non-negative data.
fn y_range(lo: f64, hi: f64) -> (f64, f64) {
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
enum Key {
    Line(RGBColor, u32, f64, String),
    Dashed(RGBColor, String),
    Band(RGBColor, String),
    Marker(RGBColor, bool, String),
    Bar(RGBColor, f64, String),
    Heading(String),
}

fn draw_legend<DB: DrawingBackend>(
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

/// A vertical ±1 std whisker with caps of half-width `cap` (data units);
/// plotters' ErrorBar also draws a mean marker, unwanted on a bar.
fn whisker(x: f64, lo: f64, hi: f64, cap: f64, style: ShapeStyle) -> [PathElement<(f64, f64)>; 3] {
    [
        PathElement::new(vec![(x, lo), (x, hi)], style),
        PathElement::new(vec![(x - cap, lo), (x + cap, lo)], style),
        PathElement::new(vec![(x - cap, hi), (x + cap, hi)], style),
    ]
}

fn plant_title(plant: &PlantResults) -> String {
    plant.name.clone()
}

impl Ctx<'_> {
    /// Fig. 2 (`zoom = false`) and Fig. 3 (`zoom = true`).
    fn learning_curves<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        zoom: bool,
    ) -> anyhow::Result<()> {
        let (main, legend) = root.split_horizontally(SIZE.0 - LEGEND_W);
        let len = self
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
        for c in self.curves {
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
        let seeds = self.curves.iter().map(|c| c.seeds).max().unwrap_or(0);
        let title = if zoom {
            format!(
                "{}: last 100 training episodes, MA(10) (mean ± 1 std over seeds)",
                plant_title(self.plant)
            )
        } else {
            format!(
                "{}: training return per episode (mean over {seeds} seed{})",
                plant_title(self.plant),
                if seeds == 1 { "" } else { "s" }
            )
        };
        let x_lo = first as f64;
        let x_hi = (len as f64).max(x_lo + 1.0);
        let mut chart = ChartBuilder::on(&main)
            .caption(title, (FONT, 28))
            .margin(18)
            .x_label_area_size(64)
            .y_label_area_size(92)
            .build_cartesian_2d(x_lo..x_hi, ylo..yhi)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .x_desc("training episode")
            .y_desc("episode return (sum of rewards)")
            .axis_desc_style((FONT, 22))
            .label_style((FONT, 18))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()
            .map_err(pe)?;
        let mut keys = vec![Key::Heading("agent".into())];
        for (i, c) in self.curves.iter().enumerate() {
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
            keys.push(Key::Line(
                col,
                4,
                1.0,
                format!("{} (n={})", c.label, c.seeds),
            ));
        }
        keys.push(Key::Heading("line style".into()));
        if !zoom {
            keys.push(Key::Line(GREY, 1, 0.6, "raw return, mean".into()));
        }
        keys.push(Key::Line(GREY, 3, 1.0, "MA(10), mean".into()));
        keys.push(Key::Band(GREY, "± 1 std of MA(10)".into()));
        draw_legend(&legend, &keys)
    }

    /// Fig. 4: evaluation return vs σ with ±1 std (across seeds) error bars.
    fn noise_robustness<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> anyhow::Result<()> {
        let (main, legend) = root.split_horizontally(SIZE.0 - LEGEND_W);
        let sigmas = &self.study.sigmas;
        let smax = sigmas.iter().copied().fold(0.0f64, f64::max);
        let smin = sigmas.iter().copied().fold(f64::INFINITY, f64::min);
        let pad = if smax > 0.0 { 0.06 * smax } else { 0.01 };
        // Per series: (σ, mean, std) across seeds.
        let pts: Vec<Vec<SigmaPoint>> = self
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
        if let Some(p) = self.paper {
            for (i, se) in self.plant.series.iter().enumerate() {
                if let Some(a) = p.for_series(&self.plant.name, se)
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
            plant_title(self.plant)
        );
        let mut chart = ChartBuilder::on(&main)
            .caption(title, (FONT, 28))
            .margin(18)
            .x_label_area_size(64)
            .y_label_area_size(92)
            .build_cartesian_2d(-pad..smax + pad, ylo..yhi)
            .map_err(pe)?;
        let protocol = self.study.protocol_short();
        chart
            .configure_mesh()
            .x_desc("observation noise σ (ε ~ N(0, σ²I), observation units)")
            .y_desc(format!("evaluation return ({protocol})"))
            .axis_desc_style((FONT, 22))
            .label_style((FONT, 18))
            .x_label_formatter(&|x| format!("{x:.2}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()
            .map_err(pe)?;
        let n = self.plant.series.len() as f64;
        // Small horizontal offsets keep overlapping error bars apart.
        let dx = if smax > 0.0 { 0.006 * smax } else { 0.001 };
        let mut keys = vec![Key::Heading("agent (mean ± 1 std over seeds)".into())];
        for (i, (se, p)) in self.plant.series.iter().zip(&pts).enumerate() {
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
                format!("{} (n={})", se.label, se.cells.len()),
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

    /// Fig. 5: parameter count (log scale) and training time bars, ours
    /// beside the paper's where the paper reports the agent.
    fn efficiency<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (main, legend) = root.split_horizontally(SIZE.0 - LEGEND_W);
        let main = main
            .margin(12, 0, 0, 0)
            .titled(
                &format!("{}: model size and training cost", plant_title(self.plant)),
                (FONT, 28),
            )
            .map_err(pe)?;
        let panels = main.split_evenly((1, 2));
        let series = &self.plant.series;
        let refs: Vec<_> = series
            .iter()
            .map(|se| self.paper.and_then(|p| p.for_series(&self.plant.name, se)))
            .collect();
        let with_paper = refs.iter().any(|r| r.is_some());
        let (w, shift) = if with_paper { (0.36, 0.2) } else { (0.6, 0.0) };
        let labels: Vec<String> = series.iter().map(|s| s.label.clone()).collect();

        let mut params = Vec::new();
        let mut times = Vec::new();
        for (i, (se, r)) in series.iter().zip(&refs).enumerate() {
            let x = i as f64 - if r.is_some() { shift } else { 0.0 };
            let p: Vec<f64> = se.cells.iter().map(|c| c.num_params as f64).collect();
            let p = stats::mean(&p);
            params.push(Bar::ours(x, w, p, None, color(i), fmt_thousands(p)));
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
            if let Some(a) = r {
                let x = i as f64 + shift;
                let approx = if a.params_approximate { "≈" } else { "" };
                params.push(Bar::paper(
                    x,
                    w,
                    a.params,
                    color(i),
                    format!("{approx}{}", fmt_thousands(a.params)),
                ));
                times.push(Bar::paper(
                    x,
                    w,
                    a.train_seconds,
                    color(i),
                    fmt_seconds(a.train_seconds),
                ));
            }
        }
        bar_panel(
            &panels[0],
            "trainable parameters",
            "parameters (count, log scale)",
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
            if log_time {
                "training time (s, log scale)"
            } else {
                "training time (s)"
            },
            &labels,
            &times,
            log_time,
        )?;

        let mut keys = vec![Key::Heading("agent".into())];
        for (i, se) in series.iter().enumerate() {
            keys.push(Key::Bar(
                color(i),
                1.0,
                format!("{} (n={})", se.label, se.cells.len()),
            ));
        }
        keys.push(Key::Heading("bars".into()));
        keys.push(Key::Bar(GREY, 1.0, "ours (time: mean ± 1 std)".into()));
        if with_paper {
            keys.push(Key::Bar(GREY, 0.3, "paper (published)".into()));
        }
        if series
            .iter()
            .any(|se| se.cells.iter().any(|c| c.timing.is_none()))
        {
            keys.push(Key::Heading("some cells lack timing.json".into()));
        }
        draw_legend(&legend, &keys)
    }
}

/// One bar of a Fig. 5 panel.
struct Bar {
    x: f64,
    width: f64,
    value: f64,
    std: Option<f64>,
    color: RGBColor,
    /// Ours: solid. The paper's: light fill with an outline.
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
    fn paper(x: f64, width: f64, value: f64, color: RGBColor, text: String) -> Bar {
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

fn fmt_thousands(v: f64) -> String {
    super::tables::fmt_thousands(v)
}

/// `38.7 s`, `0.0349 s`: three significant digits.
fn fmt_seconds(v: f64) -> String {
    format!("{v:.*} s", super::tables::sig_decimals(v))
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
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&x_fmt)
            .y_desc(y_desc)
            .y_label_formatter(&|y| {
                if *y >= 1.0 {
                    fmt_thousands(*y)
                } else {
                    format!("{y:.*}", super::tables::sig_decimals(*y).saturating_sub(2))
                }
            })
            .axis_desc_style((FONT, 22))
            .label_style((FONT, 18))
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()
            .map_err(pe)?;
        for b in bars {
            let (lo, hi) = (b.x - b.width / 2.0, b.x + b.width / 2.0);
            let v = b.value.max(bottom);
            chart
                .draw_series(bar_shapes(lo, hi, bottom, v, b))
                .map_err(pe)?;
            let mut label_y = v * 1.15;
            if let Some(sd) = b.std.filter(|sd| *sd > 0.0) {
                let wlo = (b.value - sd).max(bottom);
                chart
                    .draw_series(whisker(b.x, wlo, b.value + sd, 0.08, BLACK.stroke_width(2)))
                    .map_err(pe)?;
                label_y = (b.value + sd) * 1.15;
            }
            chart
                .draw_series(std::iter::once(Text::new(
                    b.text.clone(),
                    (b.x, label_y),
                    value_style(),
                )))
                .map_err(pe)?;
        }
    } else {
        let top = if top > 0.0 { top * 1.2 } else { 1.0 };
        let mut chart = bar_builder(area, caption)
            .build_cartesian_2d(xr, 0.0..top)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&x_fmt)
            .y_desc(y_desc)
            .y_label_formatter(&|y| {
                format!("{y:.*}", super::tables::sig_decimals(top).saturating_sub(1))
            })
            .axis_desc_style((FONT, 22))
            .label_style((FONT, 18))
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()
            .map_err(pe)?;
        for b in bars {
            let (lo, hi) = (b.x - b.width / 2.0, b.x + b.width / 2.0);
            chart
                .draw_series(bar_shapes(lo, hi, 0.0, b.value, b))
                .map_err(pe)?;
            let sd = b.std.unwrap_or(0.0);
            if sd > 0.0 {
                chart
                    .draw_series(whisker(
                        b.x,
                        b.value - sd,
                        b.value + sd,
                        0.08,
                        BLACK.stroke_width(2),
                    ))
                    .map_err(pe)?;
            }
            chart
                .draw_series(std::iter::once(Text::new(
                    b.text.clone(),
                    (b.x, b.value + sd + 0.015 * top),
                    value_style(),
                )))
                .map_err(pe)?;
        }
    }
    Ok(())
}

fn bar_builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &'b str,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.caption(caption, (FONT, 24))
        .margin(18)
        .x_label_area_size(56)
        .y_label_area_size(92);
    b
}

fn value_style() -> TextStyle<'static> {
    TextStyle::from((FONT, 16).into_font()).pos(Pos::new(HPos::Center, VPos::Bottom))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_safe_names() {
        assert_eq!(file_safe("cartpole"), "cartpole");
        assert_eq!(file_safe("envs/my plant.toml"), "my_plant");
        assert_eq!(file_safe("acrobot-v1"), "acrobot-v1");
    }

    #[test]
    fn y_range_pads_and_anchors_at_zero() {
        assert_eq!(y_range(10.0, 500.0).0, 0.0);
        let (lo, hi) = y_range(-200.0, -100.0);
        assert!(lo < -200.0 && hi > -100.0);
        let (lo, hi) = y_range(5.0, 5.0);
        assert!(hi > lo);
    }
}
