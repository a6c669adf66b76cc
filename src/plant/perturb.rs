//! Model mismatch applied to a plant: the parameter paths of
//! [`crate::noise::perturbation`] resolved against a [`PlantModel`], and the
//! perturbed model both backends are built from.
//!
//! A mass change keeps the body's shape (denser material): a declared
//! inertia scales by the same factor, one computed from the shape follows by
//! itself. A `scale` change is a bigger or smaller body of the same mass:
//! its shape, the joint anchors and thruster points on it and the body points
//! terminations test scale by the factor, a declared inertia by its square.

use std::sync::Arc;

use super::PlantSpec;
use super::model::{ActuatorTarget, PlantModel, ShapeSpec, Signal};
use crate::noise::FieldError;
use crate::noise::perturbation::{self, PerturbSpec, Setting, bad};

/// What a parameter path names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// `bodies.NAME.mass`.
    Mass(usize),
    /// `bodies.NAME.scale`.
    Scale(usize),
    /// `bodies.NAME.friction`.
    Friction(usize),
    /// `joints.NAME.damping`.
    Damping(usize),
    /// `actuators.NAME.strength`.
    Strength(usize),
    /// `gravity`.
    Gravity,
}

/// Every parameter path `m` accepts.
pub fn valid_params(m: &PlantModel) -> Vec<String> {
    let mut v = Vec::new();
    for b in &m.bodies {
        for f in ["mass", "scale", "friction"] {
            v.push(format!("bodies.{}.{f}", b.name));
        }
    }
    v.extend(
        m.joints
            .iter()
            .map(|j| format!("joints.{}.damping", j.name)),
    );
    v.extend(
        m.actuators
            .iter()
            .map(|a| format!("actuators.{}.strength", a.name)),
    );
    v.push("gravity".into());
    v
}

/// Resolves a parameter path of perturbation `i` against `m`.
pub fn resolve(m: &PlantModel, param: &str, i: usize) -> Result<Target, FieldError> {
    let unknown = || {
        bad(
            i,
            format!(
                "unknown parameter `{param}` (valid for plant `{}`: {})",
                m.name,
                valid_params(m).join(", ")
            ),
        )
    };
    let parts: Vec<&str> = param.split('.').collect();
    let find = |names: Vec<&str>, name: &str| names.iter().position(|n| *n == name);
    let t = match parts.as_slice() {
        ["gravity"] => Target::Gravity,
        ["bodies", name, field] => {
            let b = find(m.bodies.iter().map(|b| b.name.as_str()).collect(), name)
                .ok_or_else(unknown)?;
            match *field {
                "mass" => Target::Mass(b),
                "scale" => Target::Scale(b),
                "friction" => Target::Friction(b),
                _ => return Err(unknown()),
            }
        }
        ["joints", name, "damping"] => Target::Damping(
            find(m.joints.iter().map(|j| j.name.as_str()).collect(), name).ok_or_else(unknown)?,
        ),
        ["actuators", name, "strength"] => Target::Strength(
            find(m.actuators.iter().map(|a| a.name.as_str()).collect(), name)
                .ok_or_else(unknown)?,
        ),
        _ => return Err(unknown()),
    };
    if let Target::Mass(b) = t
        && m.bodies[b].kind == super::model::BodyKind::Fixed
    {
        return Err(bad(
            i,
            format!(
                "`{param}`: body `{}` is fixed; it has no mass to change",
                m.bodies[b].name
            ),
        ));
    }
    Ok(t)
}

/// The declared value of a target (the nominal a `scale` multiplies).
pub fn nominal(m: &PlantModel, t: Target) -> f64 {
    match t {
        Target::Mass(b) => m.bodies[b].mass,
        Target::Scale(_) | Target::Strength(_) => 1.0,
        Target::Friction(b) => m.bodies[b].friction,
        Target::Damping(j) => m.joints[j].damping,
        Target::Gravity => m.gravity[0].hypot(m.gravity[1]),
    }
}

/// The smallest value a target accepts, and whether it must exceed it.
fn domain(t: Target) -> (f64, bool) {
    match t {
        Target::Mass(_) | Target::Scale(_) => (0.0, true),
        _ => (0.0, false),
    }
}

/// The largest value a target accepts: what rapier's `f32` holds. A scale
/// also multiplies inertia by its square, so its bound is √`f32::MAX`. Past
/// these, a body's mass or size becomes `inf` in `f32` and the physics
/// silently freezes instead of failing.
fn upper(t: Target) -> f64 {
    match t {
        Target::Scale(_) => (f32::MAX as f64).sqrt(),
        _ => f32::MAX as f64,
    }
}

/// The smallest positive value of a target that must exceed 0: below
/// `f32::MIN_POSITIVE` a mass or a size rounds to 0 in rapier.
const F32_SMALLEST: f64 = f32::MIN_POSITIVE as f64;

fn scale_point(p: &mut [f64; 2], s: f64) {
    p[0] *= s;
    p[1] *= s;
}

/// Sets target `t` of `m` to `v` (already in its domain); strengths go to `strength`.
fn set(m: &mut PlantModel, t: Target, v: f64, strength: &mut [f64]) {
    match t {
        Target::Mass(b) => {
            let body = &mut m.bodies[b];
            if let Some(i) = body.inertia.as_mut() {
                *i *= v / body.mass;
            }
            body.mass = v;
        }
        Target::Scale(b) => {
            let body = &mut m.bodies[b];
            match &mut body.shape {
                ShapeSpec::Cuboid { half_extents } => scale_point(half_extents, v),
                ShapeSpec::Ball { radius } => *radius *= v,
                ShapeSpec::Capsule {
                    half_height,
                    radius,
                } => {
                    *half_height *= v;
                    *radius *= v;
                }
                ShapeSpec::Polyline { points } => points.iter_mut().for_each(|p| scale_point(p, v)),
            }
            if let Some(i) = body.inertia.as_mut() {
                *i *= v * v;
            }
            for j in &mut m.joints {
                if j.child == b {
                    scale_point(&mut j.anchor_child, v);
                }
                if j.parent == b {
                    scale_point(&mut j.anchor_parent, v);
                }
            }
            for a in &mut m.actuators {
                if let ActuatorTarget::Thruster { body, point, .. } = &mut a.target
                    && *body == b
                {
                    scale_point(point, v);
                }
            }
            for term in m.terminations.iter_mut().chain(&mut m.constraints) {
                if let Signal::BodyPoint { body, point, .. } = &mut term.signal
                    && *body == b
                {
                    scale_point(point, v);
                }
            }
        }
        Target::Friction(b) => m.bodies[b].friction = v,
        Target::Damping(j) => m.joints[j].damping = v,
        Target::Strength(a) => strength[a] = v,
        Target::Gravity => {
            let g = m.gravity[0].hypot(m.gravity[1]);
            m.gravity = if g > 0.0 {
                [m.gravity[0] / g * v, m.gravity[1] / g * v]
            } else {
                [0.0, -v]
            };
        }
    }
}

/// The perturbations of one environment, resolved against its plant.
pub struct Perturber {
    base: Arc<PlantSpec>,
    items: Vec<(PerturbSpec, Target)>,
    /// Per item: a random walk's state (see [`PerturbSpec::scheduled`]).
    walks: Vec<Option<(u64, f64, crate::rng::Rng)>>,
}

/// A perturbed plant: the spec both backends build from, and the factor on
/// each actuator's output.
pub struct Perturbed {
    /// The plant with the perturbed model.
    pub spec: PlantSpec,
    /// Per actuator: force or torque per unit level; empty when no strength
    /// is perturbed (the step then skips the multiplication).
    pub strength: Vec<f64>,
}

impl Perturber {
    /// Resolves `specs` against `base`; `None` if there are none. Fixed
    /// values and uniform bounds outside a parameter's domain are errors here.
    pub fn new(base: &Arc<PlantSpec>, specs: &[PerturbSpec]) -> Result<Option<Self>, FieldError> {
        if specs.is_empty() {
            return Ok(None);
        }
        let m = base.model();
        let mut items = Vec::new();
        for (i, s) in specs.iter().enumerate() {
            s.validate(i)?;
            let t = resolve(m, &s.param, i)?;
            let (lo, strict) = domain(t);
            let hi = upper(t);
            let check = |v: f64, what: &str| {
                let ok = if strict { v > lo } else { v >= lo };
                if !ok {
                    let rel = if strict { ">" } else { "≥" };
                    return Err(bad(
                        i,
                        format!("`{}`: {what} must be {rel} {lo}, got {v}", s.param),
                    ));
                }
                if v > hi || (strict && v < F32_SMALLEST) {
                    let (a, b) = (if strict { F32_SMALLEST } else { lo }, hi);
                    return Err(bad(
                        i,
                        format!(
                            "`{}`: {what} = {v:e} is outside what the physics engine's f32 can hold for it ({a:e} to {b:e})",
                            s.param
                        ),
                    ));
                }
                Ok(())
            };
            if let Some(v) = s.value {
                check(v, "`value`")?;
            }
            if let Some(v) = s.scale {
                check(
                    v * nominal(m, t).max(1e-300),
                    "`scale` × the declared value",
                )?;
            }
            if let Some(v) = s.low {
                check(v, "`low`")?;
            }
            if let Some(v) = s.high {
                check(v, "`high`")?;
            }
            if let Some(v) = s.start {
                check(v, "`start`")?;
            }
            items.push((s.clone(), t));
        }
        Ok(Some(Perturber {
            base: base.clone(),
            walks: vec![None; items.len()],
            items,
        }))
    }

    /// The parameter paths and their targets.
    pub fn params(&self) -> impl Iterator<Item = (&str, Target)> {
        self.items.iter().map(|(s, t)| (s.param.as_str(), *t))
    }

    /// Whether any value is drawn per episode (the plant is rebuilt at every reset).
    pub fn is_random(&self) -> bool {
        self.items.iter().any(|(s, _)| s.is_random())
    }

    /// The plant for episode `episode` (counted by the environment) started with `seed`.
    pub fn plant(&mut self, seed: u64, episode: u64) -> Perturbed {
        let mut m = self.base.model().clone();
        let mut strength = vec![1.0; m.actuators.len()];
        for (i, (s, t)) in self.items.iter().enumerate() {
            let mut rng = perturbation::stream(seed, i);
            let v = match (s.is_schedule(), s.sample(&mut rng)) {
                (true, _) => s.scheduled(episode, &mut self.walks[i], i),
                (false, Setting::Value(v)) => v,
                (false, Setting::Scale(k)) => k * nominal(&m, *t),
            };
            // A normal draw can leave the domain: keep it physical.
            let (lo, strict) = domain(*t);
            // … or past what f32 holds (a drift grows without end): keep it at the bound.
            let v = if strict && v <= lo {
                F32_SMALLEST.max(nominal(&m, *t) * 1e-3)
            } else {
                v.max(lo)
            }
            .min(upper(*t));
            set(&mut m, *t, v, &mut strength);
        }
        if strength.iter().all(|s| *s == 1.0) {
            strength.clear();
        }
        Perturbed {
            spec: self.base.with_model(m),
            strength,
        }
    }
}
