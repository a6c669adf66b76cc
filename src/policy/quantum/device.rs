//! Noise models as data: the inline-table form of a [`GateNoise`] used on
//! command lines and in matrix files ([`parse_gate_noise`]), and device
//! models — `assets/devices/*.toml`, built into the binary, or a user's file
//! ([`resolve_device`]).
//!
//! A device file holds a name, a description and exactly one of
//! `[calibration]` (published figures, turned into rates by
//! [`GateNoise::from_calibration`]) or `[noise]` (the rates themselves, the
//! fields of [`GateNoise`]). Unknown fields are errors.

use std::path::Path;

use serde::Deserialize;

use super::calibration::Calibration;
use super::noise::GateNoise;
use crate::plant::spec::{line_of, read_text_capped};

/// A device model: where its noise comes from and the [`GateNoise`] the
/// simulator applies.
#[derive(Debug, Clone, PartialEq)]
pub struct Device {
    /// Short name (`ibm_fez`); a built-in device's name is its file stem.
    pub name: String,
    /// One line: what hardware, which calibration.
    pub description: String,
    /// The noise model the simulator applies: derived from `calibration`
    /// when the file has one, else the file's `[noise]` table.
    pub noise: GateNoise,
    /// The published figures `noise` was derived from, if any.
    pub calibration: Option<Calibration>,
    /// Where the device came from: `assets/devices/NAME.toml` or the path given.
    pub origin: String,
}

/// The schema of a device file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DeviceFile {
    name: String,
    description: String,
    calibration: Option<Calibration>,
    noise: Option<GateNoise>,
}

/// The built-in devices, `(name, file text)`, in listing order.
const BUILTIN: &[(&str, &str)] = &[
    (
        "noiseless",
        include_str!("../../../assets/devices/noiseless.toml"),
    ),
    (
        "ibm_fez",
        include_str!("../../../assets/devices/ibm_fez.toml"),
    ),
    (
        "ibm_torino",
        include_str!("../../../assets/devices/ibm_torino.toml"),
    ),
    (
        "quantinuum_h1_1",
        include_str!("../../../assets/devices/quantinuum_h1_1.toml"),
    ),
    (
        "quantinuum_h2_1",
        include_str!("../../../assets/devices/quantinuum_h2_1.toml"),
    ),
];

/// Parses a noise model written as a TOML inline table, e.g.
/// `{p1 = 0.001, p2 = 0.01, readout = 0.02}` or, with thermal relaxation,
/// `{t1_us = 100, t2_us = 80, gate_time_1q_ns = 30, gate_time_2q_ns = 80}`.
/// `{}` is the noiseless model. Errors name the bad field and value: unknown
/// fields, non-numbers, NaN/inf and rates outside [0, 1] are rejected, as is
/// anything that is not one inline table.
pub fn parse_gate_noise(text: &str) -> anyhow::Result<GateNoise> {
    let shown = text.trim();
    let example = "a TOML inline table such as `{p1 = 0.001, p2 = 0.01, readout = 0.02}`";
    if !shown.starts_with('{') || !shown.ends_with('}') {
        anyhow::bail!("gate noise `{shown}` is not {example}");
    }
    // Parse as the value of one key, so the text cannot add keys of its own.
    let doc: toml::Table = format!("noise = {shown}")
        .parse()
        .map_err(|e: toml::de::Error| {
            anyhow::anyhow!("gate noise `{shown}` is not {example}: {}", e.message())
        })?;
    let [(key, value)]: [(String, toml::Value); 1] = doc
        .into_iter()
        .collect::<Vec<_>>()
        .try_into()
        .map_err(|_| anyhow::anyhow!("gate noise `{shown}` is not {example}"))?;
    anyhow::ensure!(
        key == "noise" && value.is_table(),
        "gate noise `{shown}` is not {example}"
    );
    value
        .try_into::<GateNoise>()
        .map_err(|e| anyhow::anyhow!("gate noise `{shown}`: {}", e.message().trim()))
}

/// Parses and checks a device file's text; `origin` names it in errors
/// (`origin:line: message`).
pub fn parse_device(text: &str, origin: &str) -> anyhow::Result<Device> {
    let file: DeviceFile = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
        anyhow::anyhow!("device file {origin}:{line}: {}", e.message().trim())
    })?;
    let at = |key: &str| field_line(text, key);
    if file.name.trim().is_empty() || file.name.chars().any(char::is_whitespace) {
        anyhow::bail!(
            "device file {origin}:{}: field `name` = {:?} must be one word",
            at("name"),
            file.name
        );
    }
    let noise = match (&file.calibration, file.noise) {
        (Some(cal), None) => GateNoise::from_calibration(cal)
            .map_err(|e| anyhow::anyhow!("device file {origin}:{}: {e}", at(e.field)))?,
        (None, Some(noise)) => noise,
        (Some(_), Some(_)) => anyhow::bail!(
            "device file {origin}:{}: give either [calibration] (published figures) or [noise] (rates), not both",
            at("[noise]")
        ),
        (None, None) => anyhow::bail!(
            "device file {origin}: missing [calibration] (published figures) or [noise] (rates)"
        ),
    };
    Ok(Device {
        name: file.name,
        description: file.description,
        noise,
        calibration: file.calibration,
        origin: origin.to_string(),
    })
}

/// 1-based line where `key` is first written at the start of a line (1 if
/// nowhere): for errors found after parsing, which carry no span.
fn field_line(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| {
            let l = l.trim_start();
            l.strip_prefix(key)
                .is_some_and(|rest| key.starts_with('[') || rest.trim_start().starts_with('='))
        })
        .map_or(1, |i| i + 1)
}

/// The devices built into the binary (`assets/devices/*.toml`), in listing
/// order: `noiseless` first, then superconducting and trapped-ion models.
pub fn builtin_devices() -> Vec<Device> {
    BUILTIN
        .iter()
        .map(|(name, text)| {
            // The built-in files are checked by tests; an error here is a bug
            // in a committed asset, not bad input.
            parse_device(text, &format!("assets/devices/{name}.toml"))
                .unwrap_or_else(|e| panic!("built-in device {name}: {e:#}"))
        })
        .collect()
}

/// Names of the built-in devices, in listing order.
pub fn builtin_device_names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// A built-in device by name, or a device file by path (anything ending in
/// `.toml` or containing a path separator). Files are read with the same
/// 1 MiB cap as plant files; errors name the file and field, and an unknown
/// name lists the built-in devices.
pub fn resolve_device(name_or_path: &str) -> anyhow::Result<Device> {
    if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
        return parse_device(text, &format!("assets/devices/{name}.toml"));
    }
    let looks_like_path = name_or_path.ends_with(".toml")
        || name_or_path.contains('/')
        || name_or_path.contains(std::path::MAIN_SEPARATOR);
    if !looks_like_path {
        anyhow::bail!(
            "unknown device `{name_or_path}`; built-in devices: {} (or give the path of a device .toml file)",
            builtin_device_names().join(", ")
        );
    }
    let path = Path::new(name_or_path);
    let text = read_text_capped(path, "device file")?;
    parse_device(&text, &path.display().to_string())
}
