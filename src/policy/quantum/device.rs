//! TEMPORARY SHIM (replaced by the `devices` branch at merge).
use super::GateNoise;

/// A device model.
#[derive(Debug, Clone)]
pub struct Device {
    /// Name.
    pub name: String,
    /// Rates.
    pub noise: GateNoise,
}

/// Parses `{p1 = …}`.
pub fn parse_gate_noise(text: &str) -> anyhow::Result<GateNoise> {
    let t: toml::Table = toml::from_str(&format!("x = {text}"))?;
    Ok(t["x"].clone().try_into()?)
}

/// Resolves a device.
pub fn resolve_device(name_or_path: &str) -> anyhow::Result<Device> {
    if name_or_path == "noiseless" {
        return Ok(Device {
            name: "noiseless".into(),
            noise: GateNoise::NONE,
        });
    }
    anyhow::bail!("unknown device {name_or_path}")
}
