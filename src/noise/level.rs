//! Difficulty levels: named combinations of noise, faults, disturbances and
//! perturbations that a plant file declares (`[levels.easy]`, `[levels.medium]`,
//! `[levels.hard]`, modelled on realworldrl_suite's levels and scaled to each
//! plant), selected with `--level NAME` or a matrix file's `levels` axis.
//!
//! A level is a [`NoiseConfig`] without a level of its own. Settings given
//! beside it (flags, a matrix cell) go on top: a scalar that is set replaces
//! the level's, and fault, disturbance and perturbation lists are appended to
//! the level's lists.

use super::{DropoutFallback, FieldError, NoiseConfig};

/// The level name that means "no level".
pub const NONE: &str = "none";

impl NoiseConfig {
    /// `self` on top of `base` (a level): set scalars win, lists append.
    pub fn over(&self, base: &NoiseConfig) -> NoiseConfig {
        let pick = |a: f64, b: f64| if a != 0.0 { a } else { b };
        NoiseConfig {
            process_noise: self
                .process_noise
                .clone()
                .or_else(|| base.process_noise.clone()),
            obs_noise: self.obs_noise.clone().or_else(|| base.obs_noise.clone()),
            sigma: pick(self.sigma, base.sigma),
            sensor_delay: if self.sensor_delay != 0 {
                self.sensor_delay
            } else {
                base.sensor_delay
            },
            quantization: self
                .quantization
                .clone()
                .or_else(|| base.quantization.clone()),
            sensor_dropout: pick(self.sensor_dropout, base.sensor_dropout),
            actuator_dropout: pick(self.actuator_dropout, base.actuator_dropout),
            dropout_fallback: if self.dropout_fallback != DropoutFallback::default() {
                self.dropout_fallback
            } else {
                base.dropout_fallback
            },
            actuator_saturation: self.actuator_saturation.or(base.actuator_saturation),
            faults: [base.faults.clone(), self.faults.clone()].concat(),
            disturbances: [base.disturbances.clone(), self.disturbances.clone()].concat(),
            perturbations: [base.perturbations.clone(), self.perturbations.clone()].concat(),
            level: None,
        }
    }

    /// The settings with the named level (if any) resolved from `levels`
    /// (the plant's, in file order); an unknown name lists the valid ones.
    pub fn with_level(
        &self,
        plant: &str,
        levels: &[(String, NoiseConfig)],
    ) -> Result<NoiseConfig, FieldError> {
        let Some(name) = self.level.as_deref().filter(|n| *n != NONE) else {
            return Ok(NoiseConfig {
                level: None,
                ..self.clone()
            });
        };
        let Some((_, base)) = levels.iter().find(|(n, _)| n == name) else {
            let mut valid = vec![NONE.to_string()];
            valid.extend(levels.iter().map(|(n, _)| n.clone()));
            return Err(FieldError {
                field: "level",
                message: format!(
                    "unknown level `{name}` for plant `{plant}` (valid: {})",
                    valid.join(", ")
                ),
            });
        };
        Ok(self.over(base))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::parse_inline;

    #[test]
    fn flags_go_on_top_of_a_level() {
        let level = NoiseConfig {
            sigma: 0.1,
            sensor_delay: 2,
            faults: vec![parse_inline(r#"{kind = "sensor-bias", value = 1.0}"#, "f").unwrap()],
            ..Default::default()
        };
        let flags = NoiseConfig {
            sensor_delay: 5,
            faults: vec![parse_inline(r#"{kind = "packet-loss"}"#, "f").unwrap()],
            level: Some("easy".into()),
            ..Default::default()
        };
        let levels = vec![("easy".to_string(), level)];
        let r = flags.with_level("p", &levels).unwrap();
        assert_eq!((r.sigma, r.sensor_delay, r.faults.len()), (0.1, 5, 2));
        assert_eq!(r.level, None);
        let e = NoiseConfig {
            level: Some("brutal".into()),
            ..Default::default()
        }
        .with_level("p", &levels)
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "level: unknown level `brutal` for plant `p` (valid: none, easy)"
        );
        let none = NoiseConfig {
            level: Some("none".into()),
            ..Default::default()
        };
        assert_eq!(
            none.with_level("p", &levels).unwrap(),
            NoiseConfig::default()
        );
    }
}
