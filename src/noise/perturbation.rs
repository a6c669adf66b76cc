//! Model mismatch: physical parameters of the plant changed from what its
//! file declares — fixed for the run, or drawn afresh for every episode.
//!
//! One TOML inline table each (`--perturb '{param = "bodies.pole.mass",
//! value = 0.3}'`, the `perturbations` array of `config.json`):
//!
//! - `param`: `bodies.NAME.mass`, `bodies.NAME.scale` (geometric scale
//!   factor of the body: shape, joint anchors and thruster points on it, with
//!   the inertia following), `bodies.NAME.friction`, `joints.NAME.damping`,
//!   `actuators.NAME.strength` (a factor on the force or torque the actuator
//!   produces for a level), or `gravity` (its magnitude, direction kept).
//!   [`crate::plant::perturb`] applies it to the plant model, so both backends
//!   see it (the closed-form references read the same model);
//! - the value: `value` (the parameter's new value), `scale` (a factor on the
//!   declared value), or `dist = "uniform"` (`low`, `high`) / `dist =
//!   "normal"` (`mean`, `std`, clipped to `low`/`high` when given), drawn at
//!   every reset from stream `perturb-i` of the episode seed, so an episode
//!   is still a pure function of its seed.

use serde::{Deserialize, Serialize};

use super::FieldError;
use crate::rng::{self, Rng};

/// How a perturbed value is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Dist {
    /// Uniform in [low, high), per episode.
    Uniform,
    /// Normal(mean, std) per episode, clipped to [low, high] where given.
    Normal,
    /// start + rate × episode.
    Drift,
    /// start + amplitude × sin(2π episode / period).
    Cyclic,
    /// A random walk from start, one N(0, std²) step per episode.
    RandomWalk,
}

/// One perturbation, as written in a perturbation table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerturbSpec {
    /// The parameter path (see the module documentation).
    pub param: String,
    /// A fixed new value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// A fixed factor on the declared value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// A distribution drawn from at every reset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dist: Option<Dist>,
    /// Uniform: lower bound; normal: optional clip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub low: Option<f64>,
    /// Uniform: upper bound; normal: optional clip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub high: Option<f64>,
    /// Normal: mean.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean: Option<f64>,
    /// Normal: standard deviation; random walk: the step's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std: Option<f64>,
    /// Schedules: the value at episode 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    /// Drift: change per episode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
    /// Cyclic: amplitude.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<f64>,
    /// Cyclic: period in episodes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub period: Option<f64>,
}

/// How a sampled number becomes the parameter's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setting {
    /// The parameter's new value.
    Value(f64),
    /// A factor on the declared value.
    Scale(f64),
}

pub(crate) fn bad(i: usize, message: String) -> FieldError {
    FieldError {
        field: "perturbations",
        message: format!("perturbation {}: {message}", i + 1),
    }
}

impl PerturbSpec {
    /// Checks the value fields; the error names perturbation `i` (0-based).
    /// The parameter path is checked against a plant by [`crate::plant::perturb`].
    pub fn validate(&self, i: usize) -> Result<(), FieldError> {
        let err = |m: &str| Err(bad(i, format!("`{}`: {m}", self.param)));
        let given = [
            self.value.is_some(),
            self.scale.is_some(),
            self.dist.is_some(),
        ];
        if given.iter().filter(|g| **g).count() != 1 {
            return err("give exactly one of `value`, `scale` or `dist`");
        }
        let nums = [
            self.value, self.scale, self.low, self.high, self.mean, self.std,
        ];
        if nums.iter().flatten().any(|v| !v.is_finite()) {
            return err("every number must be finite");
        }
        let (lo, hi) = (self.low, self.high);
        let schedule = matches!(
            self.dist,
            Some(Dist::Drift | Dist::Cyclic | Dist::RandomWalk)
        );
        if !schedule
            && (self.start.is_some()
                || self.rate.is_some()
                || self.amplitude.is_some()
                || self.period.is_some())
        {
            return err(
                "`start`, `rate`, `amplitude` and `period` belong to a schedule (`dist = \"drift\"`, `\"cyclic\"`, `\"random-walk\"`)",
            );
        }
        if let (Some(l), Some(h)) = (lo, hi)
            && l > h
        {
            return err("`low` must not exceed `high`");
        }
        match self.dist {
            None => {
                if lo.is_some() || hi.is_some() || self.mean.is_some() || self.std.is_some() {
                    return err("`low`, `high`, `mean` and `std` belong to a `dist`");
                }
            }
            Some(Dist::Uniform) => {
                let (Some(l), Some(h)) = (lo, hi) else {
                    return err("a uniform `dist` needs `low` and `high`");
                };
                if l > h {
                    return err("`low` must not exceed `high`");
                }
                if self.mean.is_some() || self.std.is_some() {
                    return err("`mean` and `std` belong to `dist = \"normal\"`");
                }
            }
            Some(Dist::Normal) => {
                let (Some(_), Some(s)) = (self.mean, self.std) else {
                    return err("a normal `dist` needs `mean` and `std`");
                };
                if s < 0.0 {
                    return err("`std` must be ≥ 0");
                }
            }
            Some(d) => {
                if self.start.is_none() {
                    return err("a schedule needs `start` (the value at episode 0)");
                }
                if self.mean.is_some() {
                    return err("a schedule starts at `start`, not `mean`");
                }
                let needs = match d {
                    Dist::Drift => self.rate.is_some(),
                    Dist::Cyclic => {
                        self.amplitude.is_some() && self.period.is_some_and(|p| p > 0.0)
                    }
                    _ => self.std.is_some_and(|s| s >= 0.0),
                };
                if !needs {
                    return err(match d {
                        Dist::Drift => "a drift needs `rate` (change per episode)",
                        Dist::Cyclic => {
                            "a cyclic schedule needs `amplitude` and a `period` > 0 (episodes)"
                        }
                        _ => "a random walk needs `std` ≥ 0 (the step per episode)",
                    });
                }
                if d != Dist::RandomWalk && self.std.is_some() {
                    return err("`std` belongs to `dist = \"normal\"` or `\"random-walk\"`");
                }
            }
        }
        Ok(())
    }

    /// Whether the value changes from episode to episode (drawn or scheduled).
    pub fn is_random(&self) -> bool {
        self.dist.is_some()
    }

    /// Whether the value follows a schedule across episodes.
    pub fn is_schedule(&self) -> bool {
        matches!(
            self.dist,
            Some(Dist::Drift | Dist::Cyclic | Dist::RandomWalk)
        )
    }

    /// The value of a schedule at episode `e`; `walk` carries a random
    /// walk's (episode, value, stream) from one call to the next.
    pub fn scheduled(&self, e: u64, walk: &mut Option<(u64, f64, Rng)>, i: usize) -> f64 {
        let clip = |v: f64| {
            v.clamp(
                self.low.unwrap_or(f64::NEG_INFINITY),
                self.high.unwrap_or(f64::INFINITY),
            )
        };
        let start = self.start.unwrap_or(0.0);
        match self.dist {
            Some(Dist::Drift) => clip(start + self.rate.unwrap_or(0.0) * e as f64),
            Some(Dist::Cyclic) => {
                let p = self.period.unwrap_or(1.0);
                clip(
                    start
                        + self.amplitude.unwrap_or(0.0)
                            * (std::f64::consts::TAU * e as f64 / p).sin(),
                )
            }
            _ => {
                // Restart the walk if asked for an earlier episode than the last.
                if walk.as_ref().is_none_or(|w| w.0 > e) {
                    *walk = Some((0, clip(start), rng::stream(0, &format!("perturb-walk-{i}"))));
                }
                let w = walk.as_mut().expect("set above");
                while w.0 < e {
                    w.1 = clip(w.1 + self.std.unwrap_or(0.0) * rng::normal(&mut w.2));
                    w.0 += 1;
                }
                w.1
            }
        }
    }

    /// The setting for one episode (`rng`: the episode's `perturb-i` stream).
    /// Schedules are not drawn here (see [`PerturbSpec::scheduled`]).
    pub fn sample(&self, rng: &mut Rng) -> Setting {
        if let Some(v) = self.value {
            return Setting::Value(v);
        }
        if let Some(s) = self.scale {
            return Setting::Scale(s);
        }
        let v = match self.dist {
            Some(Dist::Drift | Dist::Cyclic | Dist::RandomWalk) => self.start.unwrap_or(0.0),
            Some(Dist::Uniform) => {
                rng::uniform(rng, self.low.unwrap_or(0.0), self.high.unwrap_or(0.0))
            }
            _ => {
                let v = self.mean.unwrap_or(0.0) + self.std.unwrap_or(0.0) * rng::normal(rng);
                v.clamp(
                    self.low.unwrap_or(f64::NEG_INFINITY),
                    self.high.unwrap_or(f64::INFINITY),
                )
            }
        };
        Setting::Value(v)
    }
}

/// The stream perturbation `i` draws from at a reset with `seed`.
pub fn stream(seed: u64, i: usize) -> Rng {
    rng::stream(seed, &format!("perturb-{i}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::parse_inline;

    fn p(s: &str) -> PerturbSpec {
        parse_inline(s, "--perturb").unwrap()
    }

    #[test]
    fn values_scales_and_draws() {
        let mut r = stream(1, 0);
        assert_eq!(
            p(r#"{param = "gravity", value = 9.0}"#).sample(&mut r),
            Setting::Value(9.0)
        );
        assert_eq!(
            p(r#"{param = "gravity", scale = 2.0}"#).sample(&mut r),
            Setting::Scale(2.0)
        );
        let u = p(r#"{param = "bodies.pole.mass", dist = "uniform", low = 0.05, high = 0.3}"#);
        assert!(u.validate(0).is_ok() && u.is_random());
        for _ in 0..100 {
            let Setting::Value(v) = u.sample(&mut r) else {
                panic!()
            };
            assert!((0.05..0.3).contains(&v));
        }
        let n = p(r#"{param = "gravity", dist = "normal", mean = 9.8, std = 5.0, low = 9.0}"#);
        for _ in 0..100 {
            let Setting::Value(v) = n.sample(&mut r) else {
                panic!()
            };
            assert!(v >= 9.0);
        }
    }

    #[test]
    fn schedules_follow_the_episode_index() {
        let d = p(r#"{param = "gravity", dist = "drift", start = 9.8, rate = -0.5, low = 8.0}"#);
        assert!(d.validate(0).is_ok());
        let mut w = None;
        let v: Vec<f64> = (0..6).map(|e| d.scheduled(e, &mut w, 0)).collect();
        assert_eq!(v, [9.8, 9.3, 8.8, 8.3, 8.0, 8.0]);
        let c = p(
            r#"{param = "gravity", dist = "cyclic", start = 10.0, amplitude = 1.0, period = 4.0}"#,
        );
        let v: Vec<f64> = (0..5).map(|e| c.scheduled(e, &mut w, 0)).collect();
        assert!(
            (v[1] - 11.0).abs() < 1e-12
                && (v[3] - 9.0).abs() < 1e-12
                && (v[4] - 10.0).abs() < 1e-12
        );
        let r = p(
            r#"{param = "gravity", dist = "random-walk", start = 10.0, std = 0.1, low = 9.0, high = 11.0}"#,
        );
        let mut w = None;
        let a: Vec<f64> = (0..50).map(|e| r.scheduled(e, &mut w, 0)).collect();
        assert_eq!(a[0], 10.0);
        assert!(a.iter().all(|x| (9.0..=11.0).contains(x)));
        assert!(a.windows(2).all(|p| (p[1] - p[0]).abs() < 0.6));
        // Asked again (a new env), the walk is the same path.
        let mut w2 = None;
        assert_eq!(r.scheduled(49, &mut w2, 0), a[49]);
        let e = |s: &str| p(s).validate(0).unwrap_err().to_string();
        assert!(e(r#"{param = "gravity", dist = "drift", rate = 1.0}"#).contains("needs `start`"));
        assert!(e(r#"{param = "gravity", dist = "cyclic", start = 1.0, amplitude = 1.0, period = 0.0}"#).contains("period"));
        assert!(
            e(r#"{param = "gravity", dist = "uniform", low = 1.0, high = 2.0, rate = 1.0}"#)
                .contains("belong to a schedule")
        );
    }

    #[test]
    fn bad_tables_say_what_is_missing() {
        let e = |s: &str| p(s).validate(0).unwrap_err().to_string();
        assert!(e(r#"{param = "gravity"}"#).contains("exactly one of"));
        assert!(e(r#"{param = "gravity", value = 1.0, scale = 2.0}"#).contains("exactly one of"));
        assert!(e(r#"{param = "gravity", value = nan}"#).contains("finite"));
        assert!(
            e(r#"{param = "gravity", dist = "uniform", low = 1.0}"#)
                .contains("needs `low` and `high`")
        );
        assert!(
            e(r#"{param = "gravity", dist = "uniform", low = 2.0, high = 1.0}"#).contains("exceed")
        );
        assert!(
            e(r#"{param = "gravity", dist = "normal", mean = 1.0, std = -1.0}"#).contains("≥ 0")
        );
        assert!(e(r#"{param = "gravity", value = 1.0, low = 0.0}"#).contains("belong to a `dist`"));
    }
}
