//! The fault taxonomy: sensor and actuator faults with an onset, an optional
//! duration and optional intermittency, written as one TOML inline table each
//! (`--fault '{kind = "sensor-bias", obs = "theta", value = 0.02, onset = 100}'`,
//! the `faults` array of `config.json`, a matrix file's fault axis).
//!
//! Every fault becomes one channel of the chains in [`crate::noise`]:
//! sensor faults run after the measurement noise (they corrupt the reading a
//! sensor makes), actuator faults after the shorthand dropout and saturation
//! and before the plant file's own bias and limit (the hardware stage).
//!
//! **When a fault is active.** Step `t` counts control steps in the episode:
//! the reading y_t (y_0 at the reset) and the command u_t. A fault is active
//! at `t` when `onset ≤ t`, `t < onset + duration` (if a duration is given),
//! and a draw from the fault's own stream falls below `probability`
//! (intermittency; 1 = always). Fault `i` of the list draws from stream
//! `fault-i`, so adding a fault never shifts another's draws.
//!
//! The kinds, grouped by mechanism:
//! - [`sensor`]: per-dimension value faults — bias, drift, gain, extra noise,
//!   stuck-at, dropout;
//! - [`timing`]: a sensor delay with jitter, and packet loss (the whole
//!   observation is not delivered);
//! - [`actuator`]: loss of effectiveness, lock-in-place, hard-over, float,
//!   dropout, saturation, rate limit and delay.

pub mod actuator;
pub mod sensor;
pub mod timing;

use serde::{Deserialize, Serialize};

use super::{ActuatorChannel, FieldError, PlantPorts, SensorChannel};
use crate::rng::{self, Rng};

/// Every fault kind, in the spelling of the `kind` field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// y += value.
    SensorBias,
    /// y += value · (t − onset): a ramp that starts from 0 at the onset.
    SensorDrift,
    /// y ·= value (a calibration/gain error).
    SensorGain,
    /// y += value · N(0, 1): extra white noise of std `value`.
    SensorNoise,
    /// y is frozen at its value when the fault became active (or at `value`).
    SensorStuck,
    /// The reading is lost: 0 (`fallback = "zero"`) or the last delivered value (`"hold"`).
    SensorDropout,
    /// The reading is `steps` old, or a uniform draw in `steps..=max_steps` each step (jitter).
    SensorDelay,
    /// The whole observation is not delivered: every dimension holds its last delivered value.
    PacketLoss,
    /// u ·= value, value in [0, 1].
    LossOfEffectiveness,
    /// u stays at the level applied just before the fault became active.
    LockInPlace,
    /// u = value (stuck at an extreme).
    HardOver,
    /// u = 0: the actuator floats and produces no force.
    ActuatorFloat,
    /// The command is lost: 0 (`fallback = "zero"`) or the last applied level (`"hold"`).
    ActuatorDropout,
    /// u clamped to ±value.
    ActuatorSaturation,
    /// |u_t − u_{t−1}| ≤ value per step.
    RateLimit,
    /// u_t is the command of `steps` steps ago (or a jittered delay in `steps..=max_steps`).
    ActuatorDelay,
}

impl FaultKind {
    /// The kind's spelling in a fault table.
    pub fn name(self) -> String {
        serde_json::to_value(self)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    }

    /// Whether the fault acts on the actuator side.
    pub fn is_actuator(self) -> bool {
        use FaultKind::*;
        matches!(
            self,
            LossOfEffectiveness
                | LockInPlace
                | HardOver
                | ActuatorFloat
                | ActuatorDropout
                | ActuatorSaturation
                | RateLimit
                | ActuatorDelay
        )
    }

    /// What `value` means for this kind, or `None` if the kind takes no value.
    fn value_rule(self) -> Option<ValueRule> {
        use FaultKind::*;
        Some(match self {
            SensorBias | SensorDrift | SensorGain | HardOver => ValueRule::Finite,
            SensorStuck => ValueRule::Optional,
            SensorNoise => ValueRule::NonNegative,
            LossOfEffectiveness => ValueRule::UnitInterval,
            ActuatorSaturation | RateLimit => ValueRule::Positive,
            SensorDropout | SensorDelay | PacketLoss | LockInPlace | ActuatorFloat
            | ActuatorDropout | ActuatorDelay => return None,
        })
    }
}

#[derive(Debug, Clone, Copy)]
enum ValueRule {
    Finite,
    Optional,
    NonNegative,
    UnitInterval,
    Positive,
}

/// What a lost reading or command becomes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LossFallback {
    /// Zero.
    #[default]
    Zero,
    /// The last delivered reading / applied level.
    Hold,
}

/// One fault, as written in a fault table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Which fault.
    pub kind: FaultKind,
    /// Sensor faults: the observation dimension by name (all dimensions if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs: Option<String>,
    /// Actuator faults: the actuator by name (all actuators if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuator: Option<String>,
    /// The kind's magnitude (see [`FaultKind`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// Delays: the delay in steps (the shortest, with `max_steps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<usize>,
    /// Delays: the longest delay in steps; each step draws a delay uniformly in `steps..=max_steps`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<usize>,
    /// Dropouts: what a lost value becomes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fallback: Option<LossFallback>,
    /// First step at which the fault can be active.
    #[serde(default)]
    pub onset: usize,
    /// Number of steps the fault lasts from the onset (to the end of the episode if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<usize>,
    /// Probability per step of being active inside its window (intermittency).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub probability: f64,
}

fn one() -> f64 {
    1.0
}

fn is_one(p: &f64) -> bool {
    *p == 1.0
}

/// When a fault is active: its window and its intermittency draws.
#[derive(Debug, Clone)]
pub struct Window {
    onset: usize,
    end: Option<usize>,
    probability: f64,
    stream: String,
    rng: Rng,
}

impl Window {
    /// Active from `onset` for `duration` steps (forever if `None`), each
    /// step with `probability`, drawing from stream `stream`.
    pub fn new(onset: usize, duration: Option<usize>, probability: f64, stream: String) -> Self {
        Window {
            onset,
            end: duration.map(|d| onset.saturating_add(d)),
            probability,
            rng: rng::stream(0, &stream),
            stream,
        }
    }

    /// Reseeds the intermittency stream for an episode.
    pub fn reset(&mut self, seed: u64) {
        self.rng = rng::stream(seed, &self.stream);
    }

    /// Whether the fault is active at step `t` (draws once per step inside the window).
    pub fn active(&mut self, t: usize) -> bool {
        if t < self.onset || self.end.is_some_and(|e| t >= e) {
            return false;
        }
        self.probability >= 1.0 || rng::uniform(&mut self.rng, 0.0, 1.0) < self.probability
    }

    /// The onset step.
    pub fn onset(&self) -> usize {
        self.onset
    }
}

/// A delay in steps drawn uniformly in `lo..=hi` (`lo` when they are equal).
pub(crate) fn draw_delay(rng: &mut Rng, lo: usize, hi: usize) -> usize {
    if hi > lo {
        (lo + (rng::uniform(rng, 0.0, 1.0) * (hi - lo + 1) as f64) as usize).min(hi)
    } else {
        lo
    }
}

/// The channel a fault becomes.
pub enum Built {
    /// A sensor-chain stage.
    Sensor(Box<dyn SensorChannel>),
    /// An actuator-chain stage.
    Actuator(Box<dyn ActuatorChannel>),
}

fn bad(i: usize, kind: FaultKind, message: String) -> FieldError {
    FieldError {
        field: "faults",
        message: format!("fault {} (`{}`): {message}", i + 1, kind.name()),
    }
}

/// Index of `name` in `names`, or an error listing the valid names.
fn find(
    names: &[String],
    name: &str,
    what: &str,
    i: usize,
    kind: FaultKind,
) -> Result<usize, FieldError> {
    names.iter().position(|n| n == name).ok_or_else(|| {
        bad(
            i,
            kind,
            format!("unknown {what} `{name}` (valid: {})", names.join(", ")),
        )
    })
}

impl FaultSpec {
    /// Checks the fields that need no plant; the error names fault `i` (0-based).
    pub fn validate(&self, i: usize) -> Result<(), FieldError> {
        let k = self.kind;
        let err = |m: String| Err(bad(i, k, m));
        if !(0.0..=1.0).contains(&self.probability) {
            return err(format!(
                "`probability` must be in [0, 1], got {}",
                self.probability
            ));
        }
        if self.duration == Some(0) {
            return err("`duration` must be at least 1 step (leave it out for no end)".into());
        }
        if k.is_actuator() && self.obs.is_some() {
            return err("`obs` names an observation; an actuator fault takes `actuator`".into());
        }
        if !k.is_actuator() && self.actuator.is_some() {
            return err("`actuator` names an actuator; a sensor fault takes `obs`".into());
        }
        if k == FaultKind::PacketLoss && self.obs.is_some() {
            return err("packet loss drops the whole observation; it takes no `obs`".into());
        }
        match (k.value_rule(), self.value) {
            (None, Some(_)) => return err("takes no `value`".into()),
            (Some(ValueRule::Optional), None) | (None, None) => {}
            (Some(_), None) => return err("needs a `value`".into()),
            (Some(rule), Some(v)) => {
                let ok = v.is_finite()
                    && match rule {
                        ValueRule::Finite | ValueRule::Optional => true,
                        ValueRule::NonNegative => v >= 0.0,
                        ValueRule::UnitInterval => (0.0..=1.0).contains(&v),
                        ValueRule::Positive => v > 0.0,
                    };
                if !ok {
                    let want = match rule {
                        ValueRule::Finite | ValueRule::Optional => "a finite number",
                        ValueRule::NonNegative => "a finite number ≥ 0",
                        ValueRule::UnitInterval => "a number in [0, 1]",
                        ValueRule::Positive => "a finite number > 0",
                    };
                    return err(format!("`value` must be {want}, got {v}"));
                }
                if v.abs() > super::F32_LIMIT {
                    return err(format!(
                        "`value` = {v:e} is outside the f32 range observations and actuator levels are computed in (|x| ≤ {:e})",
                        super::F32_LIMIT
                    ));
                }
            }
        }
        let delay = matches!(k, FaultKind::SensorDelay | FaultKind::ActuatorDelay);
        if delay {
            let lo = self
                .steps
                .ok_or_else(|| bad(i, k, "needs `steps`".into()))?;
            if let Some(hi) = self.max_steps
                && hi < lo
            {
                return err(format!(
                    "`max_steps` ({hi}) must be at least `steps` ({lo})"
                ));
            }
            if self.max_steps.unwrap_or(lo) > super::MAX_SENSOR_DELAY {
                return err(format!(
                    "delays are at most {} steps",
                    super::MAX_SENSOR_DELAY
                ));
            }
        } else if self.steps.is_some() || self.max_steps.is_some() {
            return err("`steps`/`max_steps` belong to the delay faults".into());
        }
        let dropout = matches!(k, FaultKind::SensorDropout | FaultKind::ActuatorDropout);
        if !dropout && self.fallback.is_some() {
            return err("`fallback` belongs to the dropout faults".into());
        }
        Ok(())
    }

    /// Validates against `plant` and builds the channel; fault `i` of the list.
    pub fn build(&self, i: usize, plant: &PlantPorts) -> Result<Built, FieldError> {
        self.validate(i)?;
        let k = self.kind;
        if plant.horizon > 0 && self.onset >= plant.horizon {
            return Err(bad(
                i,
                k,
                format!(
                    "`onset` {} is past the plant's horizon of {} steps",
                    self.onset, plant.horizon
                ),
            ));
        }
        let longest = self.max_steps.or(self.steps).unwrap_or(0);
        if plant.horizon > 0 && longest > plant.horizon {
            return Err(bad(
                i,
                k,
                format!(
                    "a delay of {longest} steps is longer than the plant's horizon of {} steps",
                    plant.horizon
                ),
            ));
        }
        let window = Window::new(
            self.onset,
            self.duration,
            self.probability,
            format!("fault-{i}"),
        );
        let fallback = self.fallback.unwrap_or_default();
        let delay = (
            self.steps.unwrap_or(0),
            self.max_steps.or(self.steps).unwrap_or(0),
        );
        if k.is_actuator() {
            let n = plant.actuators.len();
            let dims = match &self.actuator {
                Some(a) => vec![find(&plant.actuator_names, a, "actuator", i, k)?],
                None => (0..n).collect(),
            };
            let a = actuator::ActuatorFault::new(k, dims, n, self.value, fallback, delay, window);
            return Ok(Built::Actuator(Box::new(a)));
        }
        let m = plant.obs_noise.len();
        let dims = match &self.obs {
            Some(o) => vec![find(&plant.obs_names, o, "observation", i, k)?],
            None => (0..m).collect(),
        };
        Ok(Built::Sensor(match k {
            FaultKind::SensorDelay => Box::new(timing::JitterDelay::new(dims, m, delay, window)),
            FaultKind::PacketLoss => Box::new(timing::PacketLoss::new(m, window)),
            _ => Box::new(sensor::SensorFault::new(
                k, dims, m, self.value, fallback, window,
            )),
        }))
    }
}

/// Parses a fault, disturbance or perturbation table written inline
/// (`{kind = "sensor-bias", value = 0.1}`); `what` names it in errors.
pub fn parse_inline<T: serde::de::DeserializeOwned>(text: &str, what: &str) -> anyhow::Result<T> {
    #[derive(Deserialize)]
    struct Wrap<T> {
        v: T,
    }
    let t = text.trim();
    if !t.starts_with('{') {
        anyhow::bail!("{what}: expected a TOML inline table like `{{kind = \"…\", …}}`, got `{t}`");
    }
    // Through `toml::Value`: its deserialiser refuses an array longer than a
    // fixed-length field (`impulse = [1, 0, 0]`), where `toml::from_str` into
    // `[f64; 2]` silently drops the extra values.
    let v = toml::from_str::<Wrap<toml::Value>>(&format!("v = {t}"))
        .map_err(|e| anyhow::anyhow!("{what} `{t}`: {}", e.message()))?
        .v;
    v.try_into::<T>()
        .map_err(|e| anyhow::anyhow!("{what} `{t}`: {}", e.message()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> FaultSpec {
        parse_inline(s, "--fault").unwrap()
    }

    #[test]
    fn inline_tables_parse_with_defaults() {
        let f = parse(r#"{kind = "sensor-bias", obs = "theta", value = 0.02, onset = 100}"#);
        assert_eq!(f.kind, FaultKind::SensorBias);
        assert_eq!(f.probability, 1.0);
        assert_eq!(f.duration, None);
        assert!(f.validate(0).is_ok());
        let e = parse_inline::<FaultSpec>(r#"{kind = "sensor-bais"}"#, "--fault").unwrap_err();
        let m = e.to_string();
        assert!(m.contains("unknown variant `sensor-bais`"), "{m}");
        assert!(m.contains("sensor-bias"), "lists the valid kinds: {m}");
        let e = parse_inline::<FaultSpec>(r#"{kind = "sensor-bias", vale = 1}"#, "--fault");
        assert!(e.unwrap_err().to_string().contains("unknown field `vale`"));
        let e = parse_inline::<FaultSpec>("kind = 1", "--fault").unwrap_err();
        assert!(e.to_string().contains("inline table"), "{e}");
    }

    #[test]
    fn bad_values_name_the_fault_and_field() {
        let e = |s: &str| parse(s).validate(1).unwrap_err().to_string();
        assert!(
            e(r#"{kind = "sensor-bias"}"#).contains("fault 2 (`sensor-bias`): needs a `value`")
        );
        assert!(e(r#"{kind = "sensor-bias", value = nan}"#).contains("finite"));
        assert!(e(r#"{kind = "sensor-noise", value = -1.0}"#).contains("≥ 0"));
        assert!(e(r#"{kind = "loss-of-effectiveness", value = 1.5}"#).contains("[0, 1]"));
        assert!(e(r#"{kind = "rate-limit", value = 0.0}"#).contains("> 0"));
        assert!(
            e(r#"{kind = "sensor-bias", value = 1.0, probability = 1.5}"#).contains("probability")
        );
        assert!(e(r#"{kind = "sensor-delay"}"#).contains("needs `steps`"));
        assert!(e(r#"{kind = "sensor-delay", steps = 3, max_steps = 2}"#).contains("max_steps"));
        assert!(e(r#"{kind = "sensor-dropout", value = 1.0}"#).contains("takes no `value`"));
        assert!(e(r#"{kind = "hard-over", value = 1.0, obs = "x"}"#).contains("takes `actuator`"));
        assert!(e(r#"{kind = "packet-loss", obs = "x"}"#).contains("whole observation"));
        assert!(e(r#"{kind = "sensor-bias", value = 1.0, duration = 0}"#).contains("duration"));
    }

    #[test]
    fn windows_open_at_the_onset_and_close_after_the_duration() {
        let mut w = Window::new(3, Some(2), 1.0, "fault-0".into());
        let on: Vec<bool> = (0..7).map(|t| w.active(t)).collect();
        assert_eq!(on, [false, false, false, true, true, false, false]);
        let mut w = Window::new(0, None, 0.25, "fault-0".into());
        w.reset(7);
        let n = (0..20_000).filter(|t| w.active(*t)).count();
        assert!((n as f64 / 20_000.0 - 0.25).abs() < 0.02, "{n}");
    }
}
