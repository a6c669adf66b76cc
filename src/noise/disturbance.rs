//! Physical disturbances: forces and torques on a named body, applied by the
//! physics engine at each control step — never added to the state by hand.
//!
//! One TOML inline table each (`--disturb '{kind = "impulse", body = "pole",
//! at = 50, impulse = [0.0, 0.5]}'`, the `disturbances` array of
//! `config.json`). Forces are in the world frame (N), torques in N·m, the
//! point of application in the body's own frame (its centre of mass, the
//! body origin, if absent). Kinds:
//!
//! - `impulse`: at step `at`, the linear impulse `impulse` (N·s) and/or
//!   `angular_impulse` (N·m·s), delivered as a constant force J/dt over that
//!   one control step (rapier's multibody links take forces, not velocity
//!   writes, so this is how an impulse enters the reduced coordinates);
//! - `step`: the constant `force` / `torque` from `onset` on (for `duration` steps);
//! - `periodic`: `force`, `torque` × sin(2π·`frequency`·t·dt + `phase`);
//! - `white-noise`: each step an independent N(0, `force`²) per component
//!   (and N(0, `torque`²)), from stream `disturb-i`.

use serde::{Deserialize, Serialize};

use super::{FieldError, PlantPorts};
use crate::rng::{self, Rng};

/// Which disturbance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbKind {
    /// A linear and/or angular impulse at one step.
    Impulse,
    /// A constant force/torque from the onset.
    Step,
    /// A sinusoidal force/torque.
    Periodic,
    /// A Gaussian white-noise force/torque.
    WhiteNoise,
}

/// One disturbance, as written in a disturbance table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbSpec {
    /// Which disturbance.
    pub kind: DisturbKind,
    /// The body it acts on, by `[[bodies]]` name.
    pub body: String,
    /// Point of application in the body frame (the centre of mass if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<[f64; 2]>,
    /// First step (`at` for an impulse).
    #[serde(default, alias = "at")]
    pub onset: usize,
    /// Steps it lasts (to the end of the episode if absent; an impulse lasts one step).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<usize>,
    /// Impulse: linear impulse (N·s), world frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impulse: Option<[f64; 2]>,
    /// Impulse: angular impulse (N·m·s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angular_impulse: Option<f64>,
    /// Step, periodic, white noise: the force (N; amplitude, or std per component).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force: Option<[f64; 2]>,
    /// Step, periodic, white noise: the torque (N·m; amplitude, or std).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque: Option<f64>,
    /// Periodic: frequency in Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency: Option<f64>,
    /// Periodic: phase in radians.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<f64>,
}

/// A force and torque on one body for one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    /// Index into `[[bodies]]`.
    pub body: usize,
    /// Force in the world frame (N).
    pub force: [f64; 2],
    /// Torque (N·m).
    pub torque: f64,
    /// Point of application in the body frame (`None`: the centre of mass).
    pub point: Option<[f64; 2]>,
}

fn bad(i: usize, kind: DisturbKind, message: String) -> FieldError {
    let name = serde_json::to_value(kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default();
    FieldError {
        field: "disturbances",
        message: format!("disturbance {} (`{name}`): {message}", i + 1),
    }
}

impl DisturbSpec {
    /// Checks the fields that need no plant; the error names disturbance `i` (0-based).
    pub fn validate(&self, i: usize) -> Result<(), FieldError> {
        let k = self.kind;
        let err = |m: &str| Err(bad(i, k, m.to_string()));
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let mut numbers: Vec<f64> = Vec::new();
        numbers.extend(self.point.iter().flatten());
        numbers.extend(self.impulse.iter().flatten());
        numbers.extend(self.angular_impulse);
        numbers.extend(self.force.iter().flatten());
        numbers.extend(self.torque);
        numbers.extend(self.frequency);
        numbers.extend(self.phase);
        if !finite(&numbers) {
            return err("every number must be finite");
        }
        // rapier computes in f32: a larger force becomes inf there and the
        // body is quarantined, so the disturbance would silently do nothing.
        if let Some(x) = numbers.iter().find(|x| x.abs() > f32::MAX as f64) {
            return Err(bad(
                i,
                k,
                format!(
                    "{x:e} is outside the f32 range the physics engine computes in (|x| ≤ {:e})",
                    f32::MAX
                ),
            ));
        }
        if self.duration == Some(0) {
            return err("`duration` must be at least 1 step (leave it out for no end)");
        }
        let linear_or_angular = |a: bool, b: bool, what: &str| {
            if a || b { Ok(()) } else { err(what) }
        };
        match k {
            DisturbKind::Impulse => {
                if self.force.is_some() || self.torque.is_some() {
                    return err(
                        "an impulse takes `impulse` / `angular_impulse`, not `force` / `torque`",
                    );
                }
                if self.duration.is_some() {
                    return err("an impulse lasts one step; it takes no `duration`");
                }
                linear_or_angular(
                    self.impulse.is_some(),
                    self.angular_impulse.is_some(),
                    "needs `impulse = [jx, jy]` and/or `angular_impulse`",
                )?;
            }
            _ => {
                if self.impulse.is_some() || self.angular_impulse.is_some() {
                    return err("`impulse` / `angular_impulse` belong to `kind = \"impulse\"`");
                }
                linear_or_angular(
                    self.force.is_some(),
                    self.torque.is_some(),
                    "needs `force = [fx, fy]` and/or `torque`",
                )?;
            }
        }
        if k == DisturbKind::WhiteNoise
            && (self.force.iter().flatten().any(|x| *x < 0.0)
                || self.torque.is_some_and(|t| t < 0.0))
        {
            return err("white-noise `force` / `torque` are standard deviations, ≥ 0");
        }
        match (k, self.frequency) {
            (DisturbKind::Periodic, None) => return err("needs `frequency` (Hz)"),
            (DisturbKind::Periodic, Some(f)) if f < 0.0 => return err("`frequency` must be ≥ 0"),
            (DisturbKind::Periodic, _) => {}
            (_, Some(_)) => return err("`frequency` belongs to `kind = \"periodic\"`"),
            _ => {}
        }
        if k != DisturbKind::Periodic && self.phase.is_some() {
            return err("`phase` belongs to `kind = \"periodic\"`");
        }
        Ok(())
    }
}

struct Item {
    spec: DisturbSpec,
    body: usize,
    rng: Rng,
    stream: String,
}

/// The disturbances of one environment, ready to apply.
#[derive(Default)]
pub struct Disturbances {
    items: Vec<Item>,
    dt: f64,
}

impl Disturbances {
    /// Validates `specs` against `plant` (body names, onsets within the horizon).
    pub fn new(specs: &[DisturbSpec], plant: &PlantPorts) -> Result<Self, FieldError> {
        let mut items = Vec::new();
        for (i, s) in specs.iter().enumerate() {
            s.validate(i)?;
            let body = plant
                .body_names
                .iter()
                .position(|b| *b == s.body)
                .ok_or_else(|| {
                    bad(
                        i,
                        s.kind,
                        format!(
                            "unknown body `{}` (valid: {})",
                            s.body,
                            plant.body_names.join(", ")
                        ),
                    )
                })?;
            if plant.horizon > 0 && s.onset >= plant.horizon {
                return Err(bad(
                    i,
                    s.kind,
                    format!(
                        "onset {} is past the plant's horizon of {} steps",
                        s.onset, plant.horizon
                    ),
                ));
            }
            let stream = format!("disturb-{i}");
            items.push(Item {
                spec: s.clone(),
                body,
                rng: rng::stream(0, &stream),
                stream,
            });
        }
        Ok(Disturbances {
            items,
            dt: plant.dt,
        })
    }

    /// Whether there is nothing to apply.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Reseeds the white-noise streams for an episode.
    pub fn reset(&mut self, seed: u64) {
        for it in &mut self.items {
            it.rng = rng::stream(seed, &it.stream);
        }
    }

    /// The wrenches to apply during step `t` (the step from x_t to x_{t+1}), into `out`.
    pub fn wrenches(&mut self, t: usize, out: &mut Vec<Wrench>) {
        out.clear();
        for it in &mut self.items {
            let s = &it.spec;
            let end = s.duration.map(|d| s.onset.saturating_add(d));
            let active = match s.kind {
                DisturbKind::Impulse => t == s.onset,
                _ => t >= s.onset && end.is_none_or(|e| t < e),
            };
            if !active {
                continue;
            }
            let f = s.force.unwrap_or([0.0; 2]);
            let tau = s.torque.unwrap_or(0.0);
            let (force, torque) = match s.kind {
                DisturbKind::Impulse => {
                    let j = s.impulse.unwrap_or([0.0; 2]);
                    let l = s.angular_impulse.unwrap_or(0.0);
                    ([j[0] / self.dt, j[1] / self.dt], l / self.dt)
                }
                DisturbKind::Step => (f, tau),
                DisturbKind::Periodic => {
                    let arg = 2.0
                        * std::f64::consts::PI
                        * s.frequency.unwrap_or(0.0)
                        * t as f64
                        * self.dt
                        + s.phase.unwrap_or(0.0);
                    let a = arg.sin();
                    ([f[0] * a, f[1] * a], tau * a)
                }
                DisturbKind::WhiteNoise => {
                    let mut draw = |std: f64| {
                        if std > 0.0 {
                            std * rng::normal(&mut it.rng)
                        } else {
                            0.0
                        }
                    };
                    ([draw(f[0]), draw(f[1])], draw(tau))
                }
            };
            out.push(Wrench {
                body: it.body,
                force,
                torque,
                point: s.point,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::parse_inline;

    fn ports() -> PlantPorts {
        PlantPorts {
            body_names: vec!["cart".into(), "pole".into()],
            horizon: 100,
            dt: 0.02,
            ..Default::default()
        }
    }

    fn build(s: &str) -> Result<Disturbances, FieldError> {
        let d: DisturbSpec = parse_inline(s, "--disturb").unwrap();
        Disturbances::new(&[d], &ports())
    }

    fn series(s: &str, steps: usize) -> Vec<Option<Wrench>> {
        let mut d = build(s).unwrap();
        d.reset(1);
        let mut out = Vec::new();
        (0..steps)
            .map(|t| {
                d.wrenches(t, &mut out);
                out.first().copied()
            })
            .collect()
    }

    #[test]
    fn each_kind_yields_its_force_in_its_window() {
        let imp = series(
            r#"{kind = "impulse", body = "pole", at = 2, impulse = [0.0, 0.5]}"#,
            4,
        );
        assert_eq!(imp.iter().filter(|w| w.is_some()).count(), 1);
        let w = imp[2].unwrap();
        assert_eq!((w.body, w.force, w.torque), (1, [0.0, 0.5 / 0.02], 0.0));
        let st = series(
            r#"{kind = "step", body = "cart", onset = 1, duration = 2, force = [3.0, 0.0]}"#,
            4,
        );
        assert!(st[0].is_none() && st[3].is_none());
        assert_eq!(st[1].unwrap().force, [3.0, 0.0]);
        let per = series(
            r#"{kind = "periodic", body = "cart", torque = 2.0, frequency = 12.5}"#,
            3,
        );
        // 12.5 Hz at dt 0.02: a quarter period per step.
        assert!((per[1].unwrap().torque - 2.0).abs() < 1e-12);
        assert!(per[2].unwrap().torque.abs() < 1e-12);
        let wn = series(
            r#"{kind = "white-noise", body = "cart", force = [1.0, 0.0]}"#,
            2000,
        );
        let xs: Vec<f64> = wn.iter().map(|w| w.unwrap().force[0]).collect();
        let var = xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64;
        assert!((var - 1.0).abs() < 0.1, "{var}");
        assert!(wn.iter().all(|w| w.unwrap().force[1] == 0.0));
    }

    #[test]
    fn bad_tables_name_the_disturbance_and_the_valid_bodies() {
        let e = |s: &str| build(s).err().unwrap().to_string();
        let m = e(r#"{kind = "step", body = "wheel", force = [1.0, 0.0]}"#);
        assert!(
            m.contains("unknown body `wheel` (valid: cart, pole)"),
            "{m}"
        );
        assert!(e(r#"{kind = "impulse", body = "pole"}"#).contains("needs `impulse"));
        assert!(e(r#"{kind = "step", body = "pole", force = [inf, 0.0]}"#).contains("finite"));
        assert!(e(r#"{kind = "periodic", body = "pole", torque = 1.0}"#).contains("frequency"));
        assert!(
            e(r#"{kind = "step", body = "pole", torque = 1.0, onset = 100}"#).contains("horizon")
        );
        assert!(e(r#"{kind = "white-noise", body = "pole", torque = -1.0}"#).contains("≥ 0"));
    }
}
