//! The physics backend: a [`PlantSpec`](crate::plant::PlantSpec) built into a rapier2d world.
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

mod build;
mod shared;

pub use build::shared_shape;
use build::v2;
pub use shared::SharedWorld;

use super::model::{ActuatorTarget, Quantity};

/// A generalised coordinate or velocity of a multibody joint.
#[derive(Debug, Clone, Copy)]
struct JointSlot {
    multibody: MultibodyIndex,
    link: usize,
    /// Index into the joint's spatial coordinate vector (0 = x, 2 = angle).
    coord: usize,
    velocity: bool,
}

impl JointSlot {
    /// The raw coordinate or speed.
    fn read(&self, mbj: &MultibodyJointSet) -> f32 {
        let m = mbj.get_multibody(self.multibody).expect("multibody");
        let l = m.link(self.link).expect("link");
        if self.velocity {
            m.generalized_velocity()[l.assembly_id()]
        } else {
            l.joint().coords()[self.coord]
        }
    }

    /// Writes the raw coordinate (as a displacement of the generalised
    /// coordinates, root cause 2) or speed.
    fn write(&self, mbj: &mut MultibodyJointSet, raw: f32) {
        let m = mbj.get_multibody_mut(self.multibody).expect("multibody");
        let l = m.link(self.link).expect("link");
        let dof = l.assembly_id();
        if self.velocity {
            m.generalized_velocity_mut()[dof] = raw;
        } else {
            let cur = l.joint().coords()[self.coord];
            let mut disp = vec![0.0; m.ndofs()];
            disp[dof] = raw - cur;
            m.apply_displacements(&disp);
        }
    }
}

/// Where a state variable lives in the rapier world.
#[derive(Debug, Clone, Copy)]
enum Slot {
    /// Generalised coordinate / velocity of a multibody joint.
    Joint(JointSlot),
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

/// The two ends of a joint, for joint-force actuators: the force acts on
/// the child along the slide axis (or as a torque), its reaction on the parent.
#[derive(Debug, Clone, Copy)]
struct JointEnds {
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    prismatic: bool,
    /// Unit slide axis in the parent frame.
    axis: Vector,
}

/// A rapier world: the pipeline, every body and joint set, gravity and the
/// integration parameters. It holds one plant ([`RapierPlant`]) or many
/// copies of one plant stepped together ([`SharedWorld`]).
pub(crate) struct World {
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
}

impl World {
    /// An empty world with `gravity`, stepping `dt` with `substeps` solver iterations.
    fn new(gravity: Vector, dt: f64, substeps: usize) -> Self {
        World {
            gravity,
            params: IntegrationParameters {
                dt: dt as f32,
                num_solver_iterations: substeps,
                ..IntegrationParameters::default()
            },
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::default(),
            narrow_phase: NarrowPhase::new(),
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
        }
    }

    /// One pipeline step of everything in the world.
    fn step(&mut self) {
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
    }
}

/// One plant inside a [`World`]: where its bodies, joints, states and
/// actuators live. Every method takes the world it was built into.
pub(crate) struct Instance {
    body_handles: Vec<RigidBodyHandle>,
    slots: Vec<Slot>,
    gains: Vec<(f64, f64, bool)>,
    /// What each actuator drives (indices into `body_handles` / `joint_ends`).
    actuators: Vec<ActuatorTarget>,
    /// Per joint, in `[[joints]]` order.
    joint_ends: Vec<JointEnds>,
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
    /// External disturbance wrenches for the next step only.
    pending: Vec<crate::noise::disturbance::Wrench>,
}

/// A plant built into its own rapier2d world, stepped by rapier's physics pipeline.
pub struct RapierPlant {
    world: World,
    inst: Instance,
    /// The world as built, before any step: every reset starts from it.
    pristine: Option<Box<Snapshot>>,
}

/// Everything in a rapier world that a step reads and writes besides the
/// pipeline's scratch space: bodies, joints, contact and island caches.
#[derive(Clone)]
struct Snapshot {
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
}

impl World {
    fn snapshot(&self) -> Snapshot {
        Snapshot {
            islands: self.islands.clone(),
            broad_phase: self.broad_phase.clone(),
            narrow_phase: self.narrow_phase.clone(),
            bodies: self.bodies.clone(),
            colliders: self.colliders.clone(),
            impulse_joints: self.impulse_joints.clone(),
            multibody_joints: self.multibody_joints.clone(),
            soft_bodies: self.soft_bodies.clone(),
            ccd: self.ccd.clone(),
        }
    }

    fn restore(&mut self, s: &Snapshot) {
        self.islands.clone_from(&s.islands);
        self.broad_phase.clone_from(&s.broad_phase);
        self.narrow_phase.clone_from(&s.narrow_phase);
        self.bodies.clone_from(&s.bodies);
        self.colliders.clone_from(&s.colliders);
        self.impulse_joints.clone_from(&s.impulse_joints);
        self.multibody_joints.clone_from(&s.multibody_joints);
        self.soft_bodies.clone_from(&s.soft_bodies);
        self.ccd.clone_from(&s.ccd);
        self.pipeline = PhysicsPipeline::new();
    }
}

impl Instance {
    fn sync_kinematics(&self, w: &mut World) {
        for mb in &self.multibodies {
            let m = w
                .multibody_joints
                .get_multibody_mut(*mb)
                .expect("multibody");
            // `true`: take the root's pose from its rigid body, as rapier's own
            // step does. With `false` the root sits at the origin until the
            // first step, so a plant whose fixed root is not at (0, 0) (the
            // ball-beam's base) had its links misplaced right after a reset.
            m.forward_kinematics(&w.bodies, true);
            m.update_rigid_bodies(&mut w.bodies, true);
        }
    }

    /// Writes the state vector x (in `[[state]]` order and units) into the world.
    fn set_state(&self, w: &mut World, state: &[f64]) {
        for (i, slot) in self.slots.iter().enumerate() {
            let (gain, offset, _) = self.gains[i];
            let raw = ((state[i] - offset) / gain) as f32;
            match *slot {
                Slot::Joint(j) => j.write(&mut w.multibody_joints, raw),
                Slot::Body {
                    handle,
                    q,
                    free: true,
                    ..
                } => {
                    let rb = &mut w.bodies[handle];
                    let mut pos = *rb.position();
                    let mut lv = rb.linvel();
                    match q {
                        Quantity::X => pos.translation.x = raw,
                        Quantity::Y => pos.translation.y = raw,
                        Quantity::Angle => pos.rotation = Rotation::new(raw),
                        Quantity::Vx => lv.x = raw,
                        Quantity::Vy => lv.y = raw,
                        Quantity::Omega => rb.set_angvel(raw, true),
                        Quantity::Position | Quantity::Velocity => {
                            unreachable!("body slots hold body quantities")
                        }
                    }
                    rb.set_position(pos, true);
                    rb.set_linvel(lv, true);
                }
                Slot::Body { free: false, .. } => {}
            }
        }
        self.sync_kinematics(w);
    }

    /// Sets every `rest_on` body down on its surface (see [`RapierPlant::reset`]).
    fn rest_bodies(&self, w: &mut World) {
        if self.rest_on.is_empty() {
            return;
        }
        let down = w.gravity.normalize();
        for &(b, t) in &self.rest_on {
            let (hb, ht) = (self.body_handles[b], self.body_handles[t]);
            let surface_pose = *w.bodies[ht].position();
            let aabb = self.shapes[t].compute_aabb(&surface_pose);
            let mut pose = *w.bodies[hb].position();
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
                w.bodies[hb].set_position(pose, true);
            }
        }
    }

    /// Reads the state vector x.
    fn state(&self, w: &World, out: &mut [f64]) {
        for (i, slot) in self.slots.iter().enumerate() {
            let raw = match *slot {
                Slot::Joint(j) => j.read(&w.multibody_joints),
                Slot::Body {
                    link: Some((mb, link)),
                    q,
                    ..
                } if q.is_rate() => {
                    // A jointed body's rigid-body velocity is only written by
                    // the solver during a step, so it is stale right after
                    // `set_state` and misses the `max_speed` clamp; the link's
                    // Jacobian times the generalised velocities is always current.
                    let m = w.multibody_joints.get_multibody(mb).expect("multibody");
                    let v = m.body_jacobian(link) * m.generalized_velocity();
                    match q {
                        Quantity::Vx => v[0],
                        Quantity::Vy => v[1],
                        _ => v[2],
                    }
                }
                Slot::Body { handle, q, .. } => {
                    let rb = &w.bodies[handle];
                    match q {
                        Quantity::X => rb.translation().x,
                        Quantity::Y => rb.translation().y,
                        Quantity::Angle => rb.rotation().angle(),
                        Quantity::Vx => rb.linvel().x,
                        Quantity::Vy => rb.linvel().y,
                        Quantity::Omega => rb.angvel(),
                        Quantity::Position | Quantity::Velocity => {
                            unreachable!("body slots hold body quantities")
                        }
                    }
                }
            };
            let (gain, offset, wrap) = self.gains[i];
            let v = gain * f64::from(raw) + offset;
            out[i] = if wrap { super::wrap_angle(v) } else { v };
        }
    }

    /// Applies actuator `levels` (already biased and saturated) and the
    /// pending disturbances as forces and torques for the next world step.
    fn stage(&mut self, w: &mut World, levels: &[f64]) {
        for h in &self.body_handles {
            // rapier keeps user forces *and torques* until cleared, and
            // `reset_forces` clears only the forces: without `reset_torques`
            // every joint torque, body torque and off-centre thrust would
            // accumulate from step to step.
            let rb = &mut w.bodies[*h];
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
        for wr in self.pending.drain(..) {
            let rb = &mut w.bodies[self.body_handles[wr.body]];
            let f = Vector::new(wr.force[0] as f32, wr.force[1] as f32);
            match wr.point {
                Some(p) => {
                    let at = rb.position().transform_point(v2(p));
                    rb.add_force_at_point(f, at, true);
                }
                None => rb.add_force(f, true),
            }
            rb.add_torque(wr.torque as f32, true);
        }
        for (target, level) in self.actuators.iter().zip(levels) {
            let u = *level as f32;
            match *target {
                ActuatorTarget::JointForce { joint } => {
                    let JointEnds {
                        parent,
                        child,
                        prismatic,
                        axis,
                    } = self.joint_ends[joint];
                    if prismatic {
                        let world_axis = w.bodies[parent].rotation().transform_vector(axis);
                        w.bodies[child].add_force(world_axis * u, true);
                        if w.bodies[parent].is_dynamic() {
                            w.bodies[parent].add_force(-world_axis * u, true);
                        }
                    } else {
                        w.bodies[child].add_torque(u, true);
                        if w.bodies[parent].is_dynamic() {
                            w.bodies[parent].add_torque(-u, true);
                        }
                    }
                }
                ActuatorTarget::Thruster {
                    body,
                    point,
                    direction,
                } => {
                    let rb = &mut w.bodies[self.body_handles[body]];
                    let pose = *rb.position();
                    let f = pose.rotation.transform_vector(v2(direction)) * u;
                    let p = pose.transform_point(v2(point));
                    rb.add_force_at_point(f, p, true);
                }
                ActuatorTarget::BodyTorque { body } => {
                    w.bodies[self.body_handles[body]].add_torque(u, true)
                }
            }
        }
    }

    /// The joints' `max_speed` clamps, after a world step.
    fn clamp_speeds(&self, w: &mut World) {
        for (mb, link, max) in &self.speed_limits {
            let m = w
                .multibody_joints
                .get_multibody_mut(*mb)
                .expect("multibody");
            let dof = m.link(*link).expect("link").assembly_id();
            let v = &mut m.generalized_velocity_mut()[dof];
            *v = v.clamp(-*max as f32, *max as f32);
        }
    }

    /// World pose `(x, y, angle)` of every body, in `[[bodies]]` order.
    fn body_poses(&self, w: &World, out: &mut Vec<[f64; 3]>) {
        out.clear();
        for h in &self.body_handles {
            let p = w.bodies[*h].position();
            out.push([
                f64::from(p.translation.x),
                f64::from(p.translation.y),
                f64::from(p.rotation.angle()),
            ]);
        }
    }
}

impl RapierPlant {
    /// Writes the state vector x (in `[[state]]` order and units) into the world.
    pub fn set_state(&mut self, state: &[f64]) {
        self.inst.set_state(&mut self.world, state);
    }

    /// Starts an episode from x_0: writes it with [`RapierPlant::set_state`],
    /// then sets every `rest_on` body down on its surface. The body is lifted
    /// against gravity clear of the surface's bounding box and its shape is
    /// cast back along gravity onto the surface's shape; it is left touching it.
    /// A body with nothing under it stays where the state put it.
    ///
    /// The world is first restored to its state as built: rapier keeps
    /// warm-start impulses, contact manifolds, sleep counters and the
    /// multibodies' solver data from step to step, so without the restore an
    /// episode would depend (by up to 1e-3 on ball-beam) on the episodes run
    /// before it, and `reset(seed)` would not reproduce an episode.
    pub fn reset(&mut self, state: &[f64]) {
        self.inst.pending.clear();
        if let Some(p) = self.pristine.take() {
            self.world.restore(&p);
            self.pristine = Some(p);
        }
        self.inst.set_state(&mut self.world, state);
        self.inst.rest_bodies(&mut self.world);
    }

    /// Reads the state vector x.
    pub fn state(&self, out: &mut [f64]) {
        self.inst.state(&self.world, out);
    }

    /// Applies actuator `levels` (already biased and saturated) and advances one control step.
    pub fn step(&mut self, levels: &[f64]) {
        self.inst.stage(&mut self.world, levels);
        self.world.step();
        self.inst.clamp_speeds(&mut self.world);
    }

    /// Queues an external force/torque (a disturbance) for the next [`RapierPlant::step`].
    pub fn push(&mut self, wrench: &crate::noise::disturbance::Wrench) {
        self.inst.pending.push(*wrench);
    }

    /// World pose `(x, y, angle)` of every body, in `[[bodies]]` order.
    pub fn body_poses(&self, out: &mut Vec<[f64; 3]>) {
        self.inst.body_poses(&self.world, out);
    }
}
