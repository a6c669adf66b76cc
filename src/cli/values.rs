//! Value parsers for library enums: the names are the enums' serde names, so the
//! command line, config files and `config.json` spell every choice the same way
//! and the library needs no clap types.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use serde::de::DeserializeOwned;

use cpsbench::noise::DropoutFallback;
use cpsbench::plant::Backend;
use cpsbench::policy::quantum::GradMethod;
use cpsbench::policy::vqc::Readout;
use cpsbench::train::{AgentKind, Baseline};

/// A parser accepting exactly `choices` (serde name, help) and deserialising the name into `T`.
fn serde_enum<T>(
    choices: &'static [(&'static str, &'static str)],
) -> impl TypedValueParser<Value = T>
where
    T: DeserializeOwned + Clone + Send + Sync + 'static,
{
    PossibleValuesParser::new(choices.iter().map(|(n, h)| PossibleValue::new(*n).help(*h))).map(
        |name: String| {
            serde_json::from_value::<T>(serde_json::Value::String(name))
                .expect("every listed choice is a serde name of the enum (tested)")
        },
    )
}

/// `rapier` | `reference`.
pub const BACKENDS: &[(&str, &str)] = &[
    ("rapier", "the plant built as a rapier2d multibody world"),
    (
        "reference",
        "the closed-form equations, integrated as Gymnasium does",
    ),
];
/// `classical` | `quantum`.
pub const AGENTS: &[(&str, &str)] = &[
    ("classical", "the MLP policy (paper eq. 6-7)"),
    (
        "quantum",
        "the variational quantum circuit (paper eq. 8-11)",
    ),
];
/// `none` | `mean` | `value`.
pub const BASELINES: &[(&str, &str)] = &[
    ("none", "b = 0"),
    ("mean", "the mean of the batch's returns"),
    ("value", "a learned value MLP V(s)"),
];
/// `z0` | `z-all` | `per-action`.
pub const READOUTS: &[(&str, &str)] = &[
    (
        "z0",
        "<Z0> on the first qubit, logits [-z, z] (the paper's)",
    ),
    ("z-all", "<Z0 Z1 ... Z(d-1)>, logits [-z, z]"),
    (
        "per-action",
        "one <Z(a mod d)> per action times a trainable weight",
    ),
];
/// `adjoint` | `parameter-shift`.
pub const GRADS: &[(&str, &str)] = &[
    ("adjoint", "adjoint differentiation: one backward sweep"),
    ("parameter-shift", "the parameter-shift rule (paper eq. 15)"),
];
/// `noop` | `last`.
pub const FALLBACKS: &[(&str, &str)] = &[
    ("noop", "the plant's no-op action"),
    ("last", "the previously applied action"),
];

/// Parser for [`Backend`].
pub fn backend() -> impl TypedValueParser<Value = Backend> {
    serde_enum(BACKENDS)
}
/// Parser for [`AgentKind`].
pub fn agent() -> impl TypedValueParser<Value = AgentKind> {
    serde_enum(AGENTS)
}
/// Parser for [`Baseline`].
pub fn baseline() -> impl TypedValueParser<Value = Baseline> {
    serde_enum(BASELINES)
}
/// Parser for [`Readout`].
pub fn readout() -> impl TypedValueParser<Value = Readout> {
    serde_enum(READOUTS)
}
/// Parser for [`GradMethod`].
pub fn grad() -> impl TypedValueParser<Value = GradMethod> {
    serde_enum(GRADS)
}
/// Parser for [`DropoutFallback`].
/// A VQC hardware-noise model as a TOML inline table, e.g.
/// `{p1 = 0.001, p2 = 0.01, readout = 0.02}`.
pub fn gate_noise(text: &str) -> Result<cpsbench::policy::quantum::GateNoise, String> {
    cpsbench::policy::quantum::parse_gate_noise(text).map_err(|e| format!("{e:#}"))
}

pub fn dropout_fallback() -> impl TypedValueParser<Value = DropoutFallback> {
    serde_enum(FALLBACKS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all_parse<T: DeserializeOwned>(choices: &[(&str, &str)]) {
        for (name, _) in choices {
            serde_json::from_value::<T>(serde_json::Value::String(name.to_string()))
                .unwrap_or_else(|e| panic!("`{name}` is not a serde name: {e}"));
        }
    }

    #[test]
    fn every_choice_is_a_serde_name() {
        all_parse::<Backend>(BACKENDS);
        all_parse::<AgentKind>(AGENTS);
        all_parse::<Baseline>(BASELINES);
        all_parse::<Readout>(READOUTS);
        all_parse::<GradMethod>(GRADS);
        all_parse::<DropoutFallback>(FALLBACKS);
    }
}
