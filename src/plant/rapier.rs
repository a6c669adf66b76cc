//! The physics backend: a [`PlantSpec`] built into a rapier2d world.
//!
//! Bodies become rapier rigid bodies with mass properties from their parry2d
//! shape (or the file's explicit mass/inertia); joints become **multibody**
//! (reduced-coordinate) joints, so a cart-pole is exactly two generalised
//! coordinates with no constraint drift; actuators become forces and torques
//! applied before every step.
//!
//! Four rapier defaults break parity with the plant's ODE, and are overridden
//! here at the root rather than compensated for downstream:
//! 1. multibody joints get a default damping of 0.1 on every angular DOF — an
//!    energy sink the real plant does not have. We set the damping from the
//!    plant file (0 unless declared).
//! 2. the initial state must be written into the multibody's *generalised
//!    coordinates* (`apply_displacements` + forward kinematics); writing rigid
//!    body poses is silently overwritten by the multibody on the next step.
//! 3. `IntegrationParameters::dt` defaults to 1/60 s; a control step of
//!    `plant.dt` with `plant.substeps` solver substeps is set explicitly.
//! 4. every body's angular speed is clamped to π/4 per step (a CCD guard):
//!    a ball of radius 5 cm rolling at 2 m/s already exceeds it at dt 0.02.
//!    Dynamic bodies are built with `allow_fast_rotation`.
//!
//! Also: rapier keeps user torques across steps (`reset_forces` clears only
//! forces), so `step` clears both; polylines are built one-sided (see
//! [`shared_shape`]); `rest_on` bodies are set down on their surface at reset
//! ([`RapierPlant::reset`]).
//!
//! Gravity also comes from the file (CartPole-v1 uses 9.8, not 9.81).

use rapier2d::prelude::*;

use super::spec::{ActuatorKind, BodyKind, JointKind, PlantSpec, Quantity, ShapeSpec};

/// Where a state variable lives in the rapier world.
#[derive(Debug, Clone, Copy)]
enum Slot {
    /// Generalised coordinate / velocity of a multibody joint.
    Joint {
        multibody: MultibodyIndex,
        link: usize,
        /// Index into the joint's spatial coordinate vector (0 = x, 2 = angle).
        coord: usize,
        velocity: bool,
    },
    /// A body quantity; `free` bodies (not in a multibody) can be written.
    /// `link` is the body's multibody link when it is moved by joints: its
    /// velocities are then computed from the generalised velocities (see `state`).
    Body {
        handle: RigidBodyHandle,
        q: Quantity,
        free: bool,
        link: Option<(MultibodyIndex, usize)>,
    },
}

/// An actuator resolved to rapier handles.
#[derive(Debug, Clone, Copy)]
enum Drive {
    /// Along `axis` (parent frame) on a prismatic joint, or a torque on a revolute joint.
    Joint {
        parent: RigidBodyHandle,
        child: RigidBodyHandle,
        prismatic: bool,
        axis: [f32; 2],
    },
    Thruster {
        body: RigidBodyHandle,
        point: [f32; 2],
        dir: [f32; 2],
    },
    Torque {
        body: RigidBodyHandle,
    },
}

/// A plant built into a rapier2d world, stepped by rapier's physics pipeline.
pub struct RapierPlant {
    gravity: Vector,
    params: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    body_handles: Vec<RigidBodyHandle>,
    slots: Vec<Slot>,
    gains: Vec<(f64, f64, bool)>,
    drives: Vec<Drive>,
    /// (multibody, link, max speed) clamps applied after each step. The link's
    /// velocity index is looked up at clamp time: rapier renumbers the DOFs
    /// when it first sees that a multibody's root is fixed (its 3 free-root
    /// DOFs are dropped), so an index taken at build time is stale.
    speed_limits: Vec<(MultibodyIndex, usize, f64)>,
    multibodies: Vec<MultibodyIndex>,
    /// Shape of every body, in `[[bodies]]` order (for `rest_on` shape casts).
    shapes: Vec<SharedShape>,
    /// (body, surface) index pairs of `rest_on` bodies, set down at every reset.
    rest_on: Vec<(usize, usize)>,
}

fn v2(a: [f64; 2]) -> Vector {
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

impl RapierPlant {
    /// Builds the world described by `spec`.
    pub fn build(spec: &PlantSpec) -> anyhow::Result<Self> {
        let f = &spec.file;
        let params = IntegrationParameters {
            dt: spec.dt() as f32,
            num_solver_iterations: *f.plant.substeps.get_ref(),
            ..IntegrationParameters::default()
        };
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut body_handles = Vec::new();
        let mut shapes = Vec::new();
        for b in &f.bodies {
            let shape = shared_shape(&b.shape);
            shapes.push(shape.clone());
            let builder = match b.kind {
                BodyKind::Fixed => RigidBodyBuilder::fixed(),
                BodyKind::Dynamic => {
                    let mass = *b.mass.as_ref().expect("validated").get_ref();
                    let unit = shape.mass_properties(1.0);
                    let inertia = match (&b.inertia, unit.mass() > 0.0) {
                        (Some(i), _) => *i.get_ref(),
                        (None, true) => {
                            f64::from(unit.principal_inertia()) * mass / f64::from(unit.mass())
                        }
                        (None, false) => anyhow::bail!(
                            "{}: body `{}` has a shape without area; give its `inertia` explicitly",
                            spec.source,
                            b.name.get_ref()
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
                colliders.insert_with_parent(col, h, &mut bodies);
            }
            body_handles.push(h);
        }
        let body = |name: &str| {
            let i = f
                .bodies
                .iter()
                .position(|b| b.name.get_ref() == name)
                .expect("validated");
            body_handles[i]
        };
        let mut multibody_joints = MultibodyJointSet::new();
        for j in &f.joints {
            let (p, c) = (body(j.parent.get_ref()), body(j.child.get_ref()));
            let inserted = match j.kind {
                JointKind::Prismatic => {
                    let a = j.axis.expect("validated");
                    let n = a[0].hypot(a[1]);
                    let mut jb = PrismaticJointBuilder::new(Vector::new(
                        (a[0] / n) as f32,
                        (a[1] / n) as f32,
                    ))
                    .local_anchor1(v2(j.anchor_parent))
                    .local_anchor2(v2(j.anchor_child));
                    if let Some(l) = j.limits {
                        jb = jb.limits([l[0] as f32, l[1] as f32]);
                    }
                    multibody_joints.insert(p, c, jb.build(), true)
                }
                JointKind::Revolute => {
                    let mut jb = RevoluteJointBuilder::new()
                        .local_anchor1(v2(j.anchor_parent))
                        .local_anchor2(v2(j.anchor_child));
                    if let Some(l) = j.limits {
                        jb = jb.limits([l[0] as f32, l[1] as f32]);
                    }
                    multibody_joints.insert(p, c, jb.build(), true)
                }
            };
            if inserted.is_none() {
                anyhow::bail!(
                    "{}: joint `{}` could not be added as a multibody joint (joints must form a tree)",
                    spec.source,
                    j.name.get_ref()
                );
            }
        }
        let joint_link = |name: &str, mbj: &MultibodyJointSet| {
            let j = f
                .joints
                .iter()
                .find(|j| j.name.get_ref() == name)
                .expect("validated");
            let id = mbj
                .rigid_body_link(body(j.child.get_ref()))
                .expect("joint inserted");
            (id.multibody, id.id, j.kind)
        };
        // Root cause 1: replace rapier's default joint damping with the file's.
        let mut multibodies = Vec::new();
        let mut speed_limits = Vec::new();
        for j in &f.joints {
            let (mb, link, _) = joint_link(j.name.get_ref(), &multibody_joints);
            let m = multibody_joints.get_multibody_mut(mb).expect("multibody");
            let dof = m.link(link).expect("link").assembly_id();
            // `dof` counts the 3 free-root DOFs rapier assumes until the first
            // step; when it drops them it keeps the tail of the damping vector,
            // so the value lands on the right DOF.
            m.damping_mut()[dof] = j.damping as f32;
            if let Some(s) = j.max_speed {
                speed_limits.push((mb, link, s));
            }
            if !multibodies.contains(&mb) {
                multibodies.push(mb);
            }
        }
        let mut slots = Vec::new();
        let mut gains = Vec::new();
        for s in f.state.get_ref() {
            let q = *s.quantity.get_ref();
            let slot = if let Some(j) = &s.joint {
                let (mb, link, kind) = joint_link(j.get_ref(), &multibody_joints);
                Slot::Joint {
                    multibody: mb,
                    link,
                    coord: if kind == JointKind::Prismatic { 0 } else { 2 },
                    velocity: q == Quantity::Velocity,
                }
            } else {
                let h = body(s.body.as_ref().expect("validated").get_ref());
                let link = multibody_joints
                    .rigid_body_link(h)
                    .map(|id| (id.multibody, id.id));
                let free = link.is_none();
                if !free && (s.init != [0.0, 0.0] || s.process_noise > 0.0) {
                    anyhow::bail!(
                        "{}: state `{}` reads a body that is moved by joints; set its joint's state instead (init must be [0, 0])",
                        spec.source,
                        s.name.get_ref()
                    );
                }
                Slot::Body {
                    handle: h,
                    q,
                    free,
                    link,
                }
            };
            slots.push(slot);
            gains.push((s.gain, s.offset, s.wrap));
        }
        let mut drives = Vec::new();
        for a in &spec.actuators {
            drives.push(match a {
                ActuatorKind::JointForce { joint } => {
                    let j = f
                        .joints
                        .iter()
                        .find(|x| x.name.get_ref() == joint)
                        .expect("validated");
                    let ax = j.axis.map(|a| {
                        let n = a[0].hypot(a[1]);
                        [(a[0] / n) as f32, (a[1] / n) as f32]
                    });
                    Drive::Joint {
                        parent: body(j.parent.get_ref()),
                        child: body(j.child.get_ref()),
                        prismatic: j.kind == JointKind::Prismatic,
                        axis: ax.unwrap_or([0.0, 0.0]),
                    }
                }
                ActuatorKind::Thruster {
                    body: b,
                    point,
                    direction,
                } => Drive::Thruster {
                    body: body(b),
                    point: [point[0] as f32, point[1] as f32],
                    dir: [direction[0] as f32, direction[1] as f32],
                },
                ActuatorKind::BodyTorque { body: b } => Drive::Torque { body: body(b) },
            });
        }
        let mut rest_on = Vec::new();
        for (i, b) in f.bodies.iter().enumerate() {
            if let Some(t) = &b.rest_on {
                if multibody_joints.rigid_body_link(body_handles[i]).is_some() {
                    anyhow::bail!(
                        "{}: body `{}` has `rest_on` but is moved by a joint; only free bodies can be set down on a surface",
                        spec.source,
                        b.name.get_ref()
                    );
                }
                let j = f
                    .bodies
                    .iter()
                    .position(|x| x.name.get_ref() == t.get_ref())
                    .expect("validated");
                rest_on.push((i, j));
            }
        }
        let mut plant = RapierPlant {
            gravity: v2(f.plant.gravity),
            params,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::default(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints,
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            body_handles,
            slots,
            gains,
            drives,
            speed_limits,
            multibodies,
            shapes,
            rest_on,
        };
        plant.sync_kinematics();
        Ok(plant)
    }

    fn sync_kinematics(&mut self) {
        for mb in &self.multibodies {
            let m = self
                .multibody_joints
                .get_multibody_mut(*mb)
                .expect("multibody");
            // `true`: take the root's pose from its rigid body, as rapier's own
            // step does. With `false` the root sits at the origin until the
            // first step, so a plant whose fixed root is not at (0, 0) (the
            // ball-beam's base) had its links misplaced right after a reset.
            m.forward_kinematics(&self.bodies, true);
            m.update_rigid_bodies(&mut self.bodies, true);
        }
    }

    /// Writes the state vector x (in `[[state]]` order and units) into the world.
    pub fn set_state(&mut self, state: &[f64]) {
        for (i, slot) in self.slots.iter().enumerate() {
            let (gain, offset, _) = self.gains[i];
            let raw = ((state[i] - offset) / gain) as f32;
            match *slot {
                Slot::Joint {
                    multibody,
                    link,
                    coord,
                    velocity,
                } => {
                    let m = self
                        .multibody_joints
                        .get_multibody_mut(multibody)
                        .expect("mb");
                    let l = m.link(link).expect("link");
                    let dof = l.assembly_id();
                    if velocity {
                        m.generalized_velocity_mut()[dof] = raw;
                    } else {
                        let cur = l.joint().coords()[coord];
                        let mut disp = vec![0.0; m.ndofs()];
                        disp[dof] = raw - cur;
                        m.apply_displacements(&disp);
                    }
                }
                Slot::Body {
                    handle,
                    q,
                    free: true,
                    ..
                } => {
                    let rb = &mut self.bodies[handle];
                    let mut pos = *rb.position();
                    let mut lv = rb.linvel();
                    match q {
                        Quantity::X => pos.translation.x = raw,
                        Quantity::Y => pos.translation.y = raw,
                        Quantity::Angle => pos.rotation = Rotation::new(raw),
                        Quantity::Vx => lv.x = raw,
                        Quantity::Vy => lv.y = raw,
                        Quantity::Omega => rb.set_angvel(raw, true),
                        Quantity::Position | Quantity::Velocity => unreachable!("validated"),
                    }
                    rb.set_position(pos, true);
                    rb.set_linvel(lv, true);
                }
                Slot::Body { free: false, .. } => {}
            }
        }
        self.sync_kinematics();
    }

    /// Starts an episode from x_0: writes it with [`RapierPlant::set_state`],
    /// then sets every `rest_on` body down on its surface. The body is lifted
    /// against gravity clear of the surface's bounding box and its shape is
    /// cast back along gravity onto the surface's shape; it is left touching it.
    /// A body with nothing under it stays where the state put it.
    pub fn reset(&mut self, state: &[f64]) {
        self.set_state(state);
        if self.rest_on.is_empty() {
            return;
        }
        let down = self.gravity.normalize();
        for &(b, t) in &self.rest_on {
            let (hb, ht) = (self.body_handles[b], self.body_handles[t]);
            let surface_pose = *self.bodies[ht].position();
            let aabb = self.shapes[t].compute_aabb(&surface_pose);
            let mut pose = *self.bodies[hb].position();
            // Far enough up that the lifted body clears the surface entirely.
            let lift = (pose.translation - aabb.center()).length()
                + aabb.half_extents().length()
                + self.shapes[b].compute_local_bounding_sphere().radius
                + 1.0;
            pose.translation -= down * lift;
            let hit = rapier2d::parry::query::cast_shapes(
                &pose,
                down,
                self.shapes[b].as_ref(),
                &surface_pose,
                Vector::ZERO,
                self.shapes[t].as_ref(),
                rapier2d::parry::query::ShapeCastOptions::with_max_time_of_impact(2.0 * lift),
            );
            if let Ok(Some(hit)) = hit {
                pose.translation += down * hit.time_of_impact;
                self.bodies[hb].set_position(pose, true);
            }
        }
    }

    /// Reads the state vector x.
    pub fn state(&self, out: &mut [f64]) {
        for (i, slot) in self.slots.iter().enumerate() {
            let raw = match *slot {
                Slot::Joint {
                    multibody,
                    link,
                    coord,
                    velocity,
                } => {
                    let m = self.multibody_joints.get_multibody(multibody).expect("mb");
                    let l = m.link(link).expect("link");
                    if velocity {
                        m.generalized_velocity()[l.assembly_id()]
                    } else {
                        l.joint().coords()[coord]
                    }
                }
                Slot::Body {
                    link: Some((mb, link)),
                    q,
                    ..
                } if q.is_rate() => {
                    // A jointed body's rigid-body velocity is only written by
                    // the solver during a step, so it is stale right after
                    // `set_state` and misses the `max_speed` clamp; the link's
                    // Jacobian times the generalised velocities is always current.
                    let m = self.multibody_joints.get_multibody(mb).expect("mb");
                    let v = m.body_jacobian(link) * m.generalized_velocity();
                    match q {
                        Quantity::Vx => v[0],
                        Quantity::Vy => v[1],
                        _ => v[2],
                    }
                }
                Slot::Body { handle, q, .. } => {
                    let rb = &self.bodies[handle];
                    match q {
                        Quantity::X => rb.translation().x,
                        Quantity::Y => rb.translation().y,
                        Quantity::Angle => rb.rotation().angle(),
                        Quantity::Vx => rb.linvel().x,
                        Quantity::Vy => rb.linvel().y,
                        Quantity::Omega => rb.angvel(),
                        Quantity::Position | Quantity::Velocity => unreachable!("validated"),
                    }
                }
            };
            let (gain, offset, wrap) = self.gains[i];
            let v = gain * f64::from(raw) + offset;
            out[i] = if wrap { super::wrap_angle(v) } else { v };
        }
    }

    /// Applies actuator `levels` (already biased and saturated) and advances one control step.
    pub fn step(&mut self, levels: &[f64]) {
        for h in &self.body_handles {
            // rapier keeps user forces *and torques* until cleared, and
            // `reset_forces` clears only the forces: without `reset_torques`
            // every joint torque, body torque and off-centre thrust would
            // accumulate from step to step.
            let rb = &mut self.bodies[*h];
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
        for (d, level) in self.drives.iter().zip(levels) {
            let u = *level as f32;
            match *d {
                Drive::Joint {
                    parent,
                    child,
                    prismatic,
                    axis,
                } => {
                    if prismatic {
                        let world_axis = self.bodies[parent]
                            .rotation()
                            .transform_vector(Vector::new(axis[0], axis[1]));
                        self.bodies[child].add_force(world_axis * u, true);
                        if self.bodies[parent].is_dynamic() {
                            self.bodies[parent].add_force(-world_axis * u, true);
                        }
                    } else {
                        self.bodies[child].add_torque(u, true);
                        if self.bodies[parent].is_dynamic() {
                            self.bodies[parent].add_torque(-u, true);
                        }
                    }
                }
                Drive::Thruster { body, point, dir } => {
                    let rb = &mut self.bodies[body];
                    let pose = *rb.position();
                    let f = pose.rotation.transform_vector(Vector::new(dir[0], dir[1])) * u;
                    let p = pose.transform_point(Vector::new(point[0], point[1]));
                    rb.add_force_at_point(f, p, true);
                }
                Drive::Torque { body } => self.bodies[body].add_torque(u, true),
            }
        }
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
        for (mb, link, max) in &self.speed_limits {
            let m = self.multibody_joints.get_multibody_mut(*mb).expect("mb");
            let dof = m.link(*link).expect("link").assembly_id();
            let v = &mut m.generalized_velocity_mut()[dof];
            *v = v.clamp(-*max as f32, *max as f32);
        }
    }

    /// World pose `(x, y, angle)` of every body, in `[[bodies]]` order.
    pub fn body_poses(&self, out: &mut Vec<[f64; 3]>) {
        out.clear();
        for h in &self.body_handles {
            let p = self.bodies[*h].position();
            out.push([
                f64::from(p.translation.x),
                f64::from(p.translation.y),
                f64::from(p.rotation.angle()),
            ]);
        }
    }
}
