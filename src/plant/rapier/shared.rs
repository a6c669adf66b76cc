//! Many copies of one plant in one rapier world, advanced by one pipeline step.
//!
//! A pipeline step has a fixed cost beside the per-body work (user changes,
//! island and solver-graph upkeep, collision-detection bookkeeping, scratch
//! allocations): measured on CartPole, one plant per world costs 3.8 µs a
//! step, 16 plants in one world 2.1 µs a plant-step. Batched evaluation runs
//! its episodes in lock-step in one [`SharedWorld`] to stop paying it per plant.
//!
//! Copies never interact: only plants without contact bodies are shared (so
//! no collider of one copy can touch another's), and a multibody's dynamics
//! read only its own links. Each copy is reset on its own, by restoring its
//! multibodies and free bodies as built, so an episode in a shared world is
//! bit-for-bit the episode a plant in its own world runs (tested per plant in
//! `tests/batched_eval.rs`), also after a copy diverged: rapier quarantines
//! a non-finite body (disables it) without touching the others, and the
//! copy's reset enables it again.

use rapier2d::prelude::*;

use super::{Instance, World};
use crate::noise::disturbance::Wrench;
use crate::plant::PlantSpec;
use crate::plant::model::BodyKind;

/// A copy's bodies and multibodies as built, restored at each of its resets.
struct Pristine {
    multibodies: Vec<(MultibodyIndex, Multibody)>,
    /// (handle, pose, linear velocity, angular velocity) of every dynamic body.
    bodies: Vec<(RigidBodyHandle, Pose, Vector, f32)>,
}

/// `n` copies of one plant in one rapier world.
pub struct SharedWorld {
    world: World,
    copies: Vec<Instance>,
    pristine: Vec<Pristine>,
}

impl SharedWorld {
    /// Whether `spec`'s copies can share a world without touching each other:
    /// no body takes part in contacts (and so none rests on another).
    pub fn supports(spec: &PlantSpec) -> bool {
        spec.model()
            .bodies
            .iter()
            .all(|b| !b.contact && b.rest_on.is_none())
    }

    /// `n` copies of `spec` (which must pass [`SharedWorld::supports`]) in one world.
    pub fn build(spec: &PlantSpec, n: usize) -> anyhow::Result<Self> {
        if !Self::supports(spec) {
            anyhow::bail!(
                "{}: a plant with contact bodies cannot share its world with copies of itself",
                spec.source
            );
        }
        let mut world = World::for_plant(spec);
        let mut copies = Vec::with_capacity(n);
        let mut pristine = Vec::with_capacity(n);
        for _ in 0..n {
            let inst = Instance::build(spec, &mut world)?;
            let multibodies = inst
                .multibodies
                .iter()
                .map(|mb| {
                    let m = world
                        .multibody_joints
                        .get_multibody(*mb)
                        .expect("multibody");
                    (*mb, m.clone())
                })
                .collect();
            let bodies = inst
                .body_handles
                .iter()
                .zip(&spec.model().bodies)
                .filter(|(_, b)| b.kind == BodyKind::Dynamic)
                .map(|(h, _)| {
                    let rb = &world.bodies[*h];
                    (*h, *rb.position(), rb.linvel(), rb.angvel())
                })
                .collect();
            pristine.push(Pristine {
                multibodies,
                bodies,
            });
            copies.push(inst);
        }
        Ok(SharedWorld {
            world,
            copies,
            pristine,
        })
    }

    /// Number of copies.
    pub fn len(&self) -> usize {
        self.copies.len()
    }

    /// Whether the world holds no copy.
    pub fn is_empty(&self) -> bool {
        self.copies.is_empty()
    }

    /// Copy `k`: restores its bodies and multibodies as built, then writes x_0.
    pub fn reset(&mut self, k: usize, state: &[f64]) {
        let w = &mut self.world;
        // rapier disables (quarantines) a body whose pose or velocity went
        // non-finite; its own world would be restored whole at a reset, so
        // bring the copy's bodies back here.
        for h in &self.copies[k].body_handles {
            let rb = &mut w.bodies[*h];
            if !rb.is_enabled() {
                rb.set_enabled(true);
            }
        }
        for (h, pose, lv, av) in &self.pristine[k].bodies {
            let rb = &mut w.bodies[*h];
            rb.set_position(*pose, true);
            rb.set_linvel(*lv, true);
            rb.set_angvel(*av, true);
        }
        for (mb, m) in &self.pristine[k].multibodies {
            *w.multibody_joints
                .get_multibody_mut(*mb)
                .expect("multibody") = m.clone();
        }
        self.copies[k].pending.clear();
        self.copies[k].set_state(w, state);
    }

    /// Overwrites copy `k`'s state.
    pub fn set_state(&mut self, k: usize, state: &[f64]) {
        self.copies[k].set_state(&mut self.world, state);
    }

    /// Reads copy `k`'s state.
    pub fn state(&self, k: usize, out: &mut [f64]) {
        self.copies[k].state(&self.world, out);
    }

    /// Applies copy `k`'s actuator levels (and its pending disturbances) for the next [`SharedWorld::step`].
    pub fn stage(&mut self, k: usize, levels: &[f64]) {
        self.copies[k].stage(&mut self.world, levels);
    }

    /// Queues a disturbance on copy `k` for the next step.
    pub fn push(&mut self, k: usize, wrench: &Wrench) {
        self.copies[k].pending.push(*wrench);
    }

    /// Body poses of copy `k`.
    pub fn body_poses(&self, k: usize, out: &mut Vec<[f64; 3]>) {
        self.copies[k].body_poses(&self.world, out);
    }

    /// Advances every copy one control step with the levels staged for it
    /// (a copy nobody staged keeps moving with no actuation).
    pub fn step(&mut self) {
        self.world.step();
        for c in &self.copies {
            c.clamp_speeds(&mut self.world);
        }
    }
}
