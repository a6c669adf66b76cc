//! `rgb_array` frames of a plant: the scene the recorder draws (every body's
//! shape at its pose, joints, disturbance arrows), rasterised in software by
//! plotters' bitmap backend into an `H × W × 3` RGB buffer — no GPU, no
//! display, and no crate beyond those the report already builds.
//!
//! The view is fixed for a renderer, so a video does not zoom: it covers the
//! fixed bodies (rails, ground) and everywhere the plant went in a few seeded
//! random-action episodes, padded; a body that leaves it anyway grows it.
//!
//! ```
//! use std::sync::Arc;
//! use cpsbench::plant::{Backend, Env, spec};
//! use cpsbench::render::Renderer;
//!
//! let spec = Arc::new(spec::resolve("cartpole").unwrap());
//! let mut env = Env::new(spec.clone(), Backend::Rapier, &Default::default()).unwrap();
//! env.reset(0);
//! let mut r = Renderer::new(&spec, Backend::Rapier, 600, 400).unwrap();
//! let frame = r.draw(&mut env).unwrap();
//! assert_eq!(frame.len(), 600 * 400 * 3);
//! ```

mod video;

pub use video::{GifRecorder, MAX_FRAMES};

use std::sync::Arc;

use plotters::prelude::*;

use crate::noise::NoiseConfig;
use crate::plant::model::ShapeSpec;
use crate::plant::{Backend, Env, PlantSpec};
use crate::record::scene::{Bounds, Scene, to_world};
use crate::rng;

/// Largest frame side in pixels: a frame is `w·h·3` bytes, and 8192² is
/// already 200 MB.
pub const MAX_SIDE: u32 = 8192;

/// Random-action episodes run to find the view, and their longest length.
const VIEW_EPISODES: u64 = 3;
const VIEW_STEPS: usize = 300;

/// Draws frames of one plant.
pub struct Renderer {
    scene: Scene,
    view: Bounds,
    width: u32,
    height: u32,
    buf: Vec<u8>,
}

/// Colours of the frame.
const BACKGROUND: RGBColor = RGBColor(250, 250, 250);
const JOINT: RGBColor = RGBColor(40, 40, 40);
const ARROW: RGBColor = RGBColor(214, 39, 40);

impl Renderer {
    /// A renderer of `spec` on `backend`, `width × height` pixels.
    pub fn new(
        spec: &Arc<PlantSpec>,
        backend: Backend,
        width: u32,
        height: u32,
    ) -> anyhow::Result<Self> {
        if !(16..=MAX_SIDE).contains(&width) || !(16..=MAX_SIDE).contains(&height) {
            anyhow::bail!(
                "a frame's width and height must be between 16 and {MAX_SIDE} pixels, got {width} × {height}"
            );
        }
        let scene = Scene::new(spec);
        let mut b = Bounds::empty();
        scene.extend_bounds_fixed(&mut b);
        // Where the plant goes: a few seeded random-action episodes.
        let mut env = Env::new(spec.clone(), backend, &NoiseConfig::default())?;
        let mut rng = rng::stream(0, "render-view");
        for seed in 0..VIEW_EPISODES {
            env.reset(seed);
            scene.extend_bounds(env.body_poses(), &mut b);
            for _ in 0..VIEW_STEPS {
                let done = match spec.action_box() {
                    Some(bx) => {
                        let cmd: Vec<f64> = bx
                            .low
                            .iter()
                            .zip(&bx.high)
                            .map(|(l, h)| rng::uniform(&mut rng, *l, *h))
                            .collect();
                        env.advance_levels(&cmd)
                    }
                    None => {
                        let n = spec.num_actions().max(1);
                        let a = (rng::uniform(&mut rng, 0.0, n as f64) as usize).min(n - 1);
                        env.advance(a)
                    }
                };
                scene.extend_bounds(env.body_poses(), &mut b);
                match done {
                    Ok(o) if !(o.terminated || o.truncated) => {}
                    _ => break,
                }
            }
        }
        let mut r = Renderer {
            scene,
            view: b,
            width,
            height,
            buf: vec![0; width as usize * height as usize * 3],
        };
        r.fit_view();
        Ok(r)
    }

    /// Frame width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Frame height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Pads the view and widens it to the frame's aspect ratio, centred.
    fn fit_view(&mut self) {
        let mut v = self.view.padded(0.06);
        let (w, h) = (v.max[0] - v.min[0], v.max[1] - v.min[1]);
        let aspect = f64::from(self.width) / f64::from(self.height);
        if w / h < aspect {
            let grow = 0.5 * (h * aspect - w);
            v.min[0] -= grow;
            v.max[0] += grow;
        } else {
            let grow = 0.5 * (w / aspect - h);
            v.min[1] -= grow;
            v.max[1] += grow;
        }
        self.view = v;
    }

    /// The frame of sub-env `i` of `v` (as [`Renderer::draw`] of that env);
    /// `None` when `v` has no sub-env `i`.
    pub fn draw_sub(
        &mut self,
        v: &mut crate::vector::VecEnv,
        i: usize,
    ) -> Option<anyhow::Result<&[u8]>> {
        (i < v.len()).then(|| self.draw(v.env_mut(i)))
    }

    /// The frame of `env`'s current state, `height × width × 3` bytes (RGB,
    /// row-major from the top-left corner).
    pub fn draw(&mut self, env: &mut Env) -> anyhow::Result<&[u8]> {
        let poses = env.body_poses().to_vec();
        let arrows: Vec<([f64; 2], [f64; 2])> = env
            .last_wrenches()
            .iter()
            .map(|w| {
                (
                    to_world(poses[w.body], w.point.unwrap_or([0.0, 0.0])),
                    w.force,
                )
            })
            .collect();
        // A body that left the view grows it (the next frames keep the new view).
        let mut seen = Bounds::empty();
        self.scene.extend_bounds(&poses, &mut seen);
        if !seen.is_empty()
            && (seen.min[0] < self.view.min[0]
                || seen.min[1] < self.view.min[1]
                || seen.max[0] > self.view.max[0]
                || seen.max[1] > self.view.max[1])
        {
            self.scene.extend_bounds(&poses, &mut self.view);
            self.fit_view();
        }
        let px = Pixels::new(&self.view, self.width, self.height);
        let scale = self.scene.scale;
        let root = BitMapBackend::with_buffer(&mut self.buf, (self.width, self.height))
            .into_drawing_area();
        let e = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("drawing a frame: {e:?}");
        root.fill(&BACKGROUND).map_err(e)?;
        for (body, pose) in self.scene.bodies.iter().zip(&poses) {
            let [r, g, b] = body.color;
            let fill = RGBColor(r, g, b);
            let edge = RGBColor(
                (f64::from(r) * 0.6) as u8,
                (f64::from(g) * 0.6) as u8,
                (f64::from(b) * 0.6) as u8,
            );
            match &body.shape {
                ShapeSpec::Cuboid { half_extents: h } => {
                    let corners: Vec<(i32, i32)> =
                        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                            .iter()
                            .map(|(sx, sy)| px.at(to_world(*pose, [sx * h[0], sy * h[1]])))
                            .collect();
                    root.draw(&Polygon::new(corners.clone(), fill.filled()))
                        .map_err(e)?;
                    let mut outline = corners;
                    outline.push(outline[0]);
                    root.draw(&PathElement::new(outline, edge.stroke_width(1)))
                        .map_err(e)?;
                }
                ShapeSpec::Capsule {
                    half_height,
                    radius,
                } => {
                    let a = px.at(to_world(*pose, [0.0, -half_height]));
                    let b = px.at(to_world(*pose, [0.0, *half_height]));
                    let w = px.len(2.0 * radius).max(1);
                    root.draw(&PathElement::new(vec![a, b], fill.stroke_width(w as u32)))
                        .map_err(e)?;
                    for end in [a, b] {
                        root.draw(&Circle::new(end, w / 2, fill.filled()))
                            .map_err(e)?;
                    }
                }
                ShapeSpec::Ball { radius } => {
                    let c = px.at([pose[0], pose[1]]);
                    let rp = px.len(*radius).max(1);
                    root.draw(&Circle::new(c, rp, fill.filled())).map_err(e)?;
                    // A spoke, so rotation is visible.
                    let s = px.at(to_world(*pose, [0.85 * radius, 0.0]));
                    root.draw(&PathElement::new(vec![c, s], edge.stroke_width(2)))
                        .map_err(e)?;
                }
                ShapeSpec::Polyline { points } => {
                    let pts: Vec<(i32, i32)> =
                        points.iter().map(|p| px.at(to_world(*pose, *p))).collect();
                    let w = px.len(0.008 * scale).max(2) as u32;
                    root.draw(&PathElement::new(pts, fill.stroke_width(w)))
                        .map_err(e)?;
                }
            }
        }
        let dot = px.len(0.008 * scale).max(2);
        for j in &self.scene.joints {
            let (a, b) = self.scene.joint_anchors(j, &poses);
            let (a, b) = (px.at(a), px.at(b));
            if j.has_line() {
                root.draw(&PathElement::new(
                    vec![a, b],
                    RGBColor(170, 170, 170).stroke_width(2),
                ))
                .map_err(e)?;
            }
            root.draw(&Circle::new(b, dot, JOINT.filled())).map_err(e)?;
        }
        // Disturbance forces: an arrow from the point of application, 0.1 m per N
        // relative to the plant's size, capped at half the view.
        for (at, f) in arrows {
            let n = f[0].hypot(f[1]);
            if n <= 0.0 || !n.is_finite() {
                continue;
            }
            let len = (0.1 * scale * n.sqrt()).min(0.5 * scale);
            let tip = [at[0] + f[0] / n * len, at[1] + f[1] / n * len];
            let (a, t) = (px.at(at), px.at(tip));
            root.draw(&PathElement::new(vec![a, t], ARROW.stroke_width(3)))
                .map_err(e)?;
            root.draw(&Circle::new(t, 4, ARROW.filled())).map_err(e)?;
        }
        root.present().map_err(e)?;
        drop(root);
        Ok(&self.buf)
    }
}

/// World (m, y up) to pixel (y down) coordinates of a view.
struct Pixels {
    x0: f64,
    y1: f64,
    k: f64,
}

impl Pixels {
    fn new(v: &Bounds, width: u32, _height: u32) -> Self {
        Pixels {
            x0: v.min[0],
            y1: v.max[1],
            k: f64::from(width) / (v.max[0] - v.min[0]),
        }
    }
    fn at(&self, p: [f64; 2]) -> (i32, i32) {
        let c = |v: f64| v.clamp(-1e6, 1e6).round() as i32;
        (c((p[0] - self.x0) * self.k), c((self.y1 - p[1]) * self.k))
    }
    fn len(&self, l: f64) -> i32 {
        (l * self.k).clamp(0.0, 1e6).round() as i32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(plant: &str, steps: usize) -> Vec<u8> {
        let spec = Arc::new(crate::plant::spec::resolve(plant).unwrap());
        let mut env = Env::new(spec.clone(), Backend::Rapier, &Default::default()).unwrap();
        env.reset(3);
        for _ in 0..steps {
            let _ = match spec.action_box() {
                Some(b) => env.advance_levels(&b.high.clone()),
                None => env.advance(0),
            };
        }
        let mut r = Renderer::new(&spec, Backend::Rapier, 120, 80).unwrap();
        r.draw(&mut env).unwrap().to_vec()
    }

    #[test]
    fn every_plant_draws_something_and_frames_change_as_it_moves() {
        for (name, _) in crate::plant::spec::builtin() {
            let a = frame(name, 0);
            assert_eq!(a.len(), 120 * 80 * 3);
            let background = a.chunks(3).filter(|p| *p == [250, 250, 250]).count();
            assert!(background < 120 * 80, "{name}: an empty frame");
            assert!(
                background > 120 * 80 / 4,
                "{name}: the plant fills the frame"
            );
            let b = frame(name, 40);
            assert!(a != b, "{name}: the frame did not change after 40 steps");
        }
    }

    #[test]
    fn sizes_are_checked() {
        let spec = Arc::new(crate::plant::spec::resolve("cartpole").unwrap());
        for (w, h) in [(0, 10), (10, 400), (MAX_SIDE + 1, 400)] {
            assert!(Renderer::new(&spec, Backend::Rapier, w, h).is_err());
        }
    }
}
