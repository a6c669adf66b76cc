//! Building a [`RapierPlant`] from a resolved [`PlantModel`]: bodies with
//! their mass properties, multibody joints with the file's damping, state
//! slots, joint ends for joint-force actuators and `rest_on` pairs.

use rapier2d::prelude::*;

use super::{Instance, JointEnds, JointSlot, RapierPlant, Slot, World};
use crate::plant::PlantSpec;
use crate::plant::model::{BodyKind, JointKind, PlantModel, Quantity, ShapeSpec, StateSource};

pub(super) fn v2(a: [f64; 2]) -> Vector {
    Vector::new(a[0] as f32, a[1] as f32)
}

/// The parry2d shape of a body.
pub fn shared_shape(s: &ShapeSpec) -> SharedShape {
    match s {
        ShapeSpec::Cuboid { half_extents } => {
            SharedShape::cuboid(half_extents[0] as f32, half_extents[1] as f32)
        }
        ShapeSpec::Ball { radius } => SharedShape::ball(*radius as f32),
        ShapeSpec::Capsule {
            half_height,
            radius,
        } => SharedShape::capsule_y(*half_height as f32, *radius as f32),
        ShapeSpec::Polyline { points } => {
            // One-sided (parry's ORIENTED flag): a double-sided polyline gives
            // a rolling ball a small collision at every vertex, even between
            // collinear segments (measured: ~12% of its speed per vertex), so a
            // car on a sampled terrain would brake itself. parry wants the
            // outward side on the right of travel; the file lists it with the
            // outward side on the left (a terrain left to right), so reverse.
            let pts = points.iter().rev().map(|p| v2(*p)).collect();
            SharedShape::new(rapier2d::parry::shape::Polyline::with_flags(
                pts,
                None,
                rapier2d::parry::shape::PolylineFlags::ORIENTED,
            ))
        }
    }
}

/// Rigid bodies (and colliders for contact bodies) in `[[bodies]]` order.
fn insert_bodies(
    spec: &PlantSpec,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> anyhow::Result<(Vec<RigidBodyHandle>, Vec<SharedShape>)> {
    let mut handles = Vec::new();
    let mut shapes = Vec::new();
    for b in &spec.model().bodies {
        let shape = shared_shape(&b.shape);
        shapes.push(shape.clone());
        let builder = match b.kind {
            BodyKind::Fixed => RigidBodyBuilder::fixed(),
            BodyKind::Dynamic => {
                let mass = b.mass;
                let unit = shape.mass_properties(1.0);
                let inertia = match (b.inertia, unit.mass() > 0.0) {
                    (Some(i), _) => i,
                    (None, true) => {
                        f64::from(unit.principal_inertia()) * mass / f64::from(unit.mass())
                    }
                    (None, false) => anyhow::bail!(
                        "{}: body `{}` has a shape without area; give its `inertia` explicitly",
                        spec.source,
                        b.name
                    ),
                };
                let com = if unit.mass() > 0.0 {
                    unit.local_com
                } else {
                    Vector::ZERO
                };
                RigidBodyBuilder::dynamic()
                    .additional_mass_properties(MassProperties::new(
                        com,
                        mass as f32,
                        inertia as f32,
                    ))
                    .can_sleep(false)
                    // Root cause 4: rapier caps every body's angular speed
                    // at π/4 per step (39 rad/s at dt 0.02), a CCD
                    // safeguard that silently speed-limits rolling balls.
                    .allow_fast_rotation(true)
                    .linear_damping(0.0)
                    .angular_damping(0.0)
            }
        };
        let rb = builder
            .translation(v2(b.position))
            .rotation(b.angle as f32)
            .build();
        let h = bodies.insert(rb);
        if b.contact {
            let col = ColliderBuilder::new(shape)
                .density(0.0)
                .friction(b.friction as f32)
                .restitution(b.restitution as f32)
                .build();
            colliders.insert_with_parent(col, h, bodies);
        }
        handles.push(h);
    }
    Ok((handles, shapes))
}

/// Every joint as a multibody joint; returns the (multibody, link) of each
/// joint's child, in `[[joints]]` order.
fn insert_joints(
    spec: &PlantSpec,
    handles: &[RigidBodyHandle],
    mbj: &mut MultibodyJointSet,
) -> anyhow::Result<Vec<(MultibodyIndex, usize)>> {
    let m = spec.model();
    for j in &m.joints {
        let (p, c) = (handles[j.parent], handles[j.child]);
        let inserted = match j.kind {
            JointKind::Prismatic => {
                let mut jb = PrismaticJointBuilder::new(v2(j.axis))
                    .local_anchor1(v2(j.anchor_parent))
                    .local_anchor2(v2(j.anchor_child));
                if let Some(l) = j.limits {
                    jb = jb.limits([l[0] as f32, l[1] as f32]);
                }
                mbj.insert(p, c, jb.build(), true)
            }
            JointKind::Revolute => {
                let mut jb = RevoluteJointBuilder::new()
                    .local_anchor1(v2(j.anchor_parent))
                    .local_anchor2(v2(j.anchor_child));
                if let Some(l) = j.limits {
                    jb = jb.limits([l[0] as f32, l[1] as f32]);
                }
                mbj.insert(p, c, jb.build(), true)
            }
        };
        if inserted.is_none() {
            anyhow::bail!(
                "{}: joint `{}` could not be added as a multibody joint (joints must form a tree)",
                spec.source,
                j.name
            );
        }
    }
    Ok(m.joints
        .iter()
        .map(|j| {
            let id = mbj
                .rigid_body_link(handles[j.child])
                .expect("joint inserted");
            (id.multibody, id.id)
        })
        .collect())
}

/// Where each state variable lives in the world.
fn state_slots(
    spec: &PlantSpec,
    handles: &[RigidBodyHandle],
    links: &[(MultibodyIndex, usize)],
    mbj: &MultibodyJointSet,
) -> anyhow::Result<Vec<Slot>> {
    let m: &PlantModel = spec.model();
    let mut slots = Vec::new();
    for s in &m.states {
        let q = s.quantity;
        let slot = match s.source {
            StateSource::Joint(j) => {
                let (mb, link) = links[j];
                Slot::Joint(JointSlot {
                    multibody: mb,
                    link,
                    coord: if m.joints[j].kind == JointKind::Prismatic {
                        0
                    } else {
                        2
                    },
                    velocity: q == Quantity::Velocity,
                })
            }
            StateSource::Body(b) => {
                let h = handles[b];
                let link = mbj.rigid_body_link(h).map(|id| (id.multibody, id.id));
                let free = link.is_none();
                if !free && (s.init != [0.0, 0.0] || s.process_noise > 0.0) {
                    anyhow::bail!(
                        "{}: state `{}` reads a body that is moved by joints; set its joint's state instead (init must be [0, 0])",
                        spec.source,
                        s.name
                    );
                }
                Slot::Body {
                    handle: h,
                    q,
                    free,
                    link,
                }
            }
        };
        slots.push(slot);
    }
    Ok(slots)
}

impl Instance {
    /// Builds one copy of `spec`'s bodies and joints into `w`.
    pub(super) fn build(spec: &PlantSpec, w: &mut World) -> anyhow::Result<Self> {
        let m = spec.model();
        let (body_handles, shapes) = insert_bodies(spec, &mut w.bodies, &mut w.colliders)?;
        let links = insert_joints(spec, &body_handles, &mut w.multibody_joints)?;
        let multibody_joints = &mut w.multibody_joints;
        // Root cause 1: replace rapier's default joint damping with the file's.
        let mut multibodies = Vec::new();
        let mut speed_limits = Vec::new();
        for (j, &(mb, link)) in m.joints.iter().zip(&links) {
            let mbm = multibody_joints.get_multibody_mut(mb).expect("multibody");
            let dof = mbm.link(link).expect("link").assembly_id();
            // `dof` counts the 3 free-root DOFs rapier assumes until the first
            // step; when it drops them it keeps the tail of the damping vector,
            // so the value lands on the right DOF.
            mbm.damping_mut()[dof] = j.damping as f32;
            if let Some(s) = j.max_speed {
                speed_limits.push((mb, link, s));
            }
            if !multibodies.contains(&mb) {
                multibodies.push(mb);
            }
        }
        let slots = state_slots(spec, &body_handles, &links, multibody_joints)?;
        let gains = m
            .states
            .iter()
            .map(|s| (s.gain, s.offset, s.wrap))
            .collect();
        let joint_ends = m
            .joints
            .iter()
            .map(|j| JointEnds {
                parent: body_handles[j.parent],
                child: body_handles[j.child],
                prismatic: j.kind == JointKind::Prismatic,
                axis: v2(j.axis),
            })
            .collect();
        let mut rest_on = Vec::new();
        for (i, b) in m.bodies.iter().enumerate() {
            if let Some(t) = b.rest_on {
                if multibody_joints.rigid_body_link(body_handles[i]).is_some() {
                    anyhow::bail!(
                        "{}: body `{}` has `rest_on` but is moved by a joint; only free bodies can be set down on a surface",
                        spec.source,
                        b.name
                    );
                }
                rest_on.push((i, t));
            }
        }
        let inst = Instance {
            body_handles,
            slots,
            gains,
            actuators: m.actuators.iter().map(|a| a.target).collect(),
            joint_ends,
            speed_limits,
            multibodies,
            shapes,
            rest_on,
            pending: Vec::new(),
        };
        inst.sync_kinematics(w);
        Ok(inst)
    }
}

impl World {
    /// An empty world with `spec`'s gravity, control step and solver substeps.
    pub(super) fn for_plant(spec: &PlantSpec) -> Self {
        let m = spec.model();
        World::new(v2(m.gravity), m.dt, m.substeps)
    }
}

impl RapierPlant {
    /// Builds the world described by `spec`.
    pub fn build(spec: &PlantSpec) -> anyhow::Result<Self> {
        let mut world = World::for_plant(spec);
        let inst = Instance::build(spec, &mut world)?;
        let pristine = Some(Box::new(world.snapshot()));
        Ok(RapierPlant {
            world,
            inst,
            pristine,
        })
    }
}
