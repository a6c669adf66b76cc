//! Drawing a plant: each body's shape logged once in its own frame, its pose
//! per frame as a transform, joints as world-space points and lines, and the
//! visual bounds that keep the whole plant in view.
//!
//! Shapes are logged *static* in the body frame and only the pose (x, y, angle)
//! changes per frame. That keeps a 500-step episode to a few bytes per body per
//! step, and the logged translation is exactly the pose rapier reports, which
//! is what the round-trip test checks.
//!
//! Rerun's 2D views draw +y downwards (image convention); the `plant` entity
//! carries a static mirror transform (scale y by −1) so every child is logged
//! in world coordinates with y up, as in the plant file.

use rerun::AsComponents;
use rerun::archetypes::{Boxes2D, LineStrips2D, Points2D, Transform3D};
use rerun::components::{Color, DrawOrder, Radius};
use rerun::datatypes::{Angle, RotationAxisAngle};

use crate::plant::PlantSpec;
use crate::plant::model::{BodyKind, JointKind, ShapeSpec};

use super::path;
use super::store::Store;

/// Colours for bodies without a `color` in the plant file.
const PALETTE: [[u8; 3]; 8] = [
    [76, 114, 176],
    [221, 132, 82],
    [85, 168, 104],
    [196, 78, 82],
    [129, 114, 179],
    [147, 120, 96],
    [218, 139, 195],
    [204, 185, 116],
];

/// Colour of joint markers.
const JOINT_COLOR: [u8; 3] = [235, 235, 235];

/// One body, as drawn.
#[derive(Debug, Clone)]
pub(crate) struct BodyDraw {
    pub name: String,
    pub fixed: bool,
    pub shape: ShapeSpec,
    pub color: [u8; 3],
    /// Pose of a fixed body (never changes).
    pub fixed_pose: [f64; 3],
}

/// One joint, as drawn: a line from the parent anchor to the child anchor
/// (the joint displacement of a slider) and a dot at the child anchor (a hinge).
#[derive(Debug, Clone)]
pub(crate) struct JointDraw {
    pub name: String,
    pub parent: usize,
    pub child: usize,
    pub anchor_parent: [f64; 2],
    pub anchor_child: [f64; 2],
    pub prismatic: bool,
}

impl JointDraw {
    /// Whether the joint gets a parent-to-child line: only when its anchors
    /// can separate (a slider); a hinge's anchors coincide, so it is a dot.
    pub fn has_line(&self) -> bool {
        self.prismatic
    }
}

/// The drawable description of a plant.
#[derive(Debug, Clone)]
pub(crate) struct Scene {
    pub bodies: Vec<BodyDraw>,
    pub joints: Vec<JointDraw>,
    /// Characteristic size of the plant (m), for line widths and marker sizes.
    pub scale: f64,
}

/// An axis-aligned box in world coordinates (y up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bounds {
    pub min: [f64; 2],
    pub max: [f64; 2],
}

impl Bounds {
    pub fn empty() -> Self {
        Bounds {
            min: [f64::INFINITY; 2],
            max: [f64::NEG_INFINITY; 2],
        }
    }
    fn add(&mut self, p: [f64; 2], pad: f64) {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return;
        }
        for (k, v) in p.into_iter().enumerate() {
            self.min[k] = self.min[k].min(v - pad);
            self.max[k] = self.max[k].max(v + pad);
        }
    }
    pub fn is_empty(&self) -> bool {
        !(self.min[0] <= self.max[0] && self.min[1] <= self.max[1])
    }
    /// The box grown by `frac` of its larger side on every edge, with a
    /// minimum height of 30 % of the width so flat plants are not a sliver.
    pub fn padded(&self, frac: f64) -> Bounds {
        if self.is_empty() {
            return Bounds {
                min: [-1.0, -1.0],
                max: [1.0, 1.0],
            };
        }
        let (w, h) = (self.max[0] - self.min[0], self.max[1] - self.min[1]);
        let side = w.max(h).max(1e-3);
        let pad = frac * side;
        let mut b = Bounds {
            min: [self.min[0] - pad, self.min[1] - pad],
            max: [self.max[0] + pad, self.max[1] + pad],
        };
        let (w, h) = (b.max[0] - b.min[0], b.max[1] - b.min[1]);
        if h < 0.3 * w {
            let grow = 0.5 * (0.3 * w - h);
            b.min[1] -= grow;
            b.max[1] += grow;
        }
        b
    }
}

fn rotate(p: [f64; 2], a: f64) -> [f64; 2] {
    let (s, c) = a.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

/// A body-frame point in world coordinates.
pub(crate) fn to_world(pose: [f64; 3], p: [f64; 2]) -> [f64; 2] {
    let r = rotate(p, pose[2]);
    [pose[0] + r[0], pose[1] + r[1]]
}

fn darker(c: [u8; 3]) -> [u8; 3] {
    c.map(|v| (f64::from(v) * 0.6) as u8)
}

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

impl Scene {
    pub fn new(spec: &PlantSpec) -> Self {
        let m = spec.model();
        let bodies: Vec<BodyDraw> = m
            .bodies
            .iter()
            .enumerate()
            .map(|(i, b)| BodyDraw {
                name: b.name.clone(),
                fixed: b.kind == BodyKind::Fixed,
                shape: b.shape.clone(),
                color: b.color.unwrap_or(PALETTE[i % PALETTE.len()]),
                fixed_pose: [b.position[0], b.position[1], b.angle],
            })
            .collect();
        let joints = m
            .joints
            .iter()
            .map(|j| JointDraw {
                name: j.name.clone(),
                parent: j.parent,
                child: j.child,
                anchor_parent: j.anchor_parent,
                anchor_child: j.anchor_child,
                prismatic: j.kind == JointKind::Prismatic,
            })
            .collect();
        let mut scene = Scene {
            bodies,
            joints,
            scale: 1.0,
        };
        let initial: Vec<[f64; 3]> = scene.bodies.iter().map(|b| b.fixed_pose).collect();
        let mut b = Bounds::empty();
        scene.extend_bounds(&initial, &mut b);
        if !b.is_empty() {
            scene.scale = (b.max[0] - b.min[0])
                .max(b.max[1] - b.min[1])
                .clamp(1e-2, 1e4);
        }
        scene
    }

    /// Grows `b` by every body's shape at `poses` (one pose per body).
    pub fn extend_bounds(&self, poses: &[[f64; 3]], b: &mut Bounds) {
        for (body, pose) in self.bodies.iter().zip(poses) {
            shape_bounds(&body.shape, *pose, b);
        }
    }

    /// Grows `b` by the fixed bodies (rails, ground), which bound the view even
    /// before anything moves.
    pub fn extend_bounds_fixed(&self, b: &mut Bounds) {
        for body in self.bodies.iter().filter(|b| b.fixed) {
            shape_bounds(&body.shape, body.fixed_pose, b);
        }
    }

    /// World positions of joint `j`'s parent and child anchors.
    pub fn joint_anchors(&self, j: &JointDraw, poses: &[[f64; 3]]) -> ([f64; 2], [f64; 2]) {
        (
            to_world(poses[j.parent], j.anchor_parent),
            to_world(poses[j.child], j.anchor_child),
        )
    }

    /// Logs everything that never changes: the y-up mirror, every shape in its
    /// body frame, the poses of fixed bodies and the joint markers' style.
    /// Each entity gets one call, hence one chunk: files stay small.
    pub(super) fn log_static(&self, rec: &mut Store) -> anyhow::Result<()> {
        rec.log_static("plant", &Transform3D::from_scale([1.0, -1.0, 1.0]))?;
        for (i, body) in self.bodies.iter().enumerate() {
            let mut parts = self.shape(body, 10.0 + 3.0 * i as f32);
            if body.fixed {
                parts.push(Box::new(pose_transform(body.fixed_pose)));
            }
            rec.log_static(path(&["plant", &body.name]), &parts)?;
        }
        let dot = (0.008 * self.scale) as f32;
        let line = (0.0025 * self.scale) as f32;
        for j in &self.joints {
            let mut parts: Vec<Box<dyn AsComponents>> = vec![Box::new(
                Points2D::update_fields()
                    .with_colors([rgb(JOINT_COLOR)])
                    .with_radii([Radius::new_scene_units(dot)])
                    .with_draw_order(DrawOrder::from(100.0_f32)),
            )];
            if j.has_line() {
                parts.push(Box::new(
                    LineStrips2D::update_fields()
                        .with_colors([rgb([170, 170, 170])])
                        .with_radii([Radius::new_scene_units(line)])
                        .with_draw_order(DrawOrder::from(99.0_f32)),
                ));
            }
            rec.log_static(path(&["plant", "joints", &j.name]), &parts)?;
        }
        Ok(())
    }

    /// The archetypes that draw `body` in its own frame.
    fn shape(&self, body: &BodyDraw, order: f32) -> Vec<Box<dyn AsComponents>> {
        let c = body.color;
        match &body.shape {
            ShapeSpec::Cuboid { half_extents: h } => {
                // Rerun's 2D boxes are outlines: fill the box with strokes along
                // its long axis (each overlapping the next by half), then draw a
                // darker outline.
                let (hx, hy) = (h[0], h[1]);
                let short = hx.min(hy);
                let r = short / 4.0;
                let n = (2.0 * (short - r) / r).ceil().max(0.0) as usize + 1;
                let strips: Vec<Vec<[f32; 2]>> = (0..n)
                    .map(|i| {
                        let u = if n == 1 {
                            0.0
                        } else {
                            -short + r + i as f64 * (2.0 * short - 2.0 * r) / (n - 1) as f64
                        };
                        let seg = if hx >= hy {
                            [[-hx + r, u], [hx - r, u]]
                        } else {
                            [[u, -hy + r], [u, hy - r]]
                        };
                        seg.map(|q| [q[0] as f32, q[1] as f32]).to_vec()
                    })
                    .collect();
                vec![
                    Box::new(
                        LineStrips2D::new(strips)
                            .with_colors([rgb(c)])
                            .with_radii([Radius::new_scene_units(r as f32)])
                            .with_draw_order(DrawOrder::from(order)),
                    ),
                    Box::new(
                        Boxes2D::from_half_sizes([(hx as f32, hy as f32)])
                            .with_colors([rgb(darker(c))])
                            .with_radii([Radius::new_scene_units((short / 10.0) as f32)])
                            .with_draw_order(DrawOrder::from(order + 1.0)),
                    ),
                ]
            }
            ShapeSpec::Capsule {
                half_height,
                radius,
            } => {
                // A stroke with round caps is exactly a capsule.
                let (hh, r) = (*half_height as f32, *radius as f32);
                vec![Box::new(
                    LineStrips2D::new([vec![[0.0, -hh], [0.0, hh]]])
                        .with_colors([rgb(c)])
                        .with_radii([Radius::new_scene_units(r)])
                        .with_draw_order(DrawOrder::from(order)),
                )]
            }
            ShapeSpec::Ball { radius } => {
                let r = *radius as f32;
                vec![
                    Box::new(
                        Points2D::new([[0.0, 0.0]])
                            .with_colors([rgb(c)])
                            .with_radii([Radius::new_scene_units(r)])
                            .with_draw_order(DrawOrder::from(order)),
                    ),
                    // A spoke, so rotation is visible.
                    Box::new(
                        LineStrips2D::new([vec![[0.0, 0.0], [0.85 * r, 0.0]]])
                            .with_colors([rgb(darker(c))])
                            .with_radii([Radius::new_scene_units(r / 8.0)])
                            .with_draw_order(DrawOrder::from(order + 1.0)),
                    ),
                ]
            }
            ShapeSpec::Polyline { points } => {
                let pts: Vec<[f32; 2]> =
                    points.iter().map(|q| [q[0] as f32, q[1] as f32]).collect();
                vec![Box::new(
                    LineStrips2D::new([pts])
                        .with_colors([rgb(c)])
                        .with_radii([Radius::new_scene_units((0.004 * self.scale) as f32)])
                        .with_draw_order(DrawOrder::from(order)),
                )]
            }
        }
    }
}

fn shape_bounds(shape: &ShapeSpec, pose: [f64; 3], b: &mut Bounds) {
    match shape {
        ShapeSpec::Cuboid { half_extents: h } => {
            for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                b.add(to_world(pose, [sx * h[0], sy * h[1]]), 0.0);
            }
        }
        ShapeSpec::Ball { radius } => b.add([pose[0], pose[1]], *radius),
        ShapeSpec::Capsule {
            half_height,
            radius,
        } => {
            b.add(to_world(pose, [0.0, -half_height]), *radius);
            b.add(to_world(pose, [0.0, *half_height]), *radius);
        }
        ShapeSpec::Polyline { points } => {
            for p in points {
                b.add(to_world(pose, *p), 0.0);
            }
        }
    }
}

/// The transform that places a body at `pose` (x, y, counter-clockwise angle).
pub(super) fn pose_transform(pose: [f64; 3]) -> Transform3D {
    Transform3D::update_fields()
        .with_translation([pose[0] as f32, pose[1] as f32, 0.0])
        .with_rotation_axis_angle(RotationAxisAngle::new(
            [0.0, 0.0, 1.0],
            Angle::from_radians(pose[2] as f32),
        ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cartpole_scene_has_every_body_and_joint() {
        let spec = crate::plant::spec::resolve("cartpole").unwrap();
        let s = Scene::new(&spec);
        let names: Vec<&str> = s.bodies.iter().map(|b| b.name.as_str()).collect();
        assert_eq!(names, ["rail", "cart", "pole"]);
        assert!(s.bodies[0].fixed && !s.bodies[1].fixed);
        assert_eq!(s.bodies[1].color, [60, 120, 216]);
        assert_eq!(s.joints.len(), 2);
        // The hinge is at the cart centre, the pole's bottom end.
        let poses = [[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.3, 0.5, 0.0]];
        let (a, b) = s.joint_anchors(&s.joints[1], &poses);
        assert!((a[0] - 0.3).abs() < 1e-12 && a[1].abs() < 1e-12);
        assert!((b[0] - 0.3).abs() < 1e-12 && b[1].abs() < 1e-12);
    }

    #[test]
    fn bounds_cover_the_rail_and_an_upright_pole() {
        let spec = crate::plant::spec::resolve("cartpole").unwrap();
        let s = Scene::new(&spec);
        let mut b = Bounds::empty();
        s.extend_bounds(&[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.5, 0.0]], &mut b);
        assert_eq!(b.min[0], -2.4);
        assert_eq!(b.max[0], 2.4);
        assert!((b.max[1] - 1.025).abs() < 1e-12);
        assert!((b.min[1] + 0.15).abs() < 1e-12);
        let p = b.padded(0.05);
        assert!(p.min[0] < -2.4 && p.max[1] > 1.025);
    }

    #[test]
    fn rotation_is_counter_clockwise() {
        let w = to_world([1.0, 2.0, std::f64::consts::FRAC_PI_2], [1.0, 0.0]);
        assert!((w[0] - 1.0).abs() < 1e-12 && (w[1] - 3.0).abs() < 1e-12);
    }
}
