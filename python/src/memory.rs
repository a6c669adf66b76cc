//! A memory check before building envs whose size the user chose.
//!
//! An allocation that fails in Rust aborts the process ("memory allocation
//! failed"), taking the user's interpreter with it; Python expects a
//! `MemoryError`. So before building, the extension estimates what the envs
//! will hold and refuses, naming the options, when the machine does not have
//! it available.

use pyo3::exceptions::PyMemoryError;
use pyo3::prelude::*;

use cpsbench::noise::NoiseConfig;
use cpsbench::plant::PlantSpec;

/// What one env holds before its delay lines: measured 64–85 KiB for every
/// built-in plant (one rapier world, the channels, the buffers), with room
/// for user plants with more bodies.
const BASE_BYTES: u64 = 256 * 1024;

/// An upper estimate of the bytes one env of `spec` with `noise` holds: the
/// base plus every delay line, which holds one reading (or command) per step
/// of delay.
pub(crate) fn env_bytes(spec: &PlantSpec, noise: &NoiseConfig) -> u64 {
    let m = spec.model();
    // A level adds its own delays; an unknown level is reported by the env itself.
    let noise = noise.with_level(&m.name, &m.levels).unwrap_or_default();
    let reading = 8 * m.observations.len().max(m.actuators.len()) as u64;
    // Each delayed step is a row of its own (24 bytes of vector header, heap slack).
    let row = reading + 64;
    let delays = std::iter::once(noise.sensor_delay).chain(
        noise
            .faults
            .iter()
            .map(|f| f.max_steps.or(f.steps).unwrap_or(0)),
    );
    delays.fold(BASE_BYTES, |bytes, d| {
        bytes.saturating_add((d as u64).saturating_add(1).saturating_mul(row))
    })
}

/// Memory the kernel says is available (`MemAvailable`), if it says.
fn available() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// Refuses to build `count` envs of `per_env` bytes each when that is more
/// than the machine has available, with a `MemoryError` naming `what`.
pub(crate) fn check(count: usize, per_env: u64, what: &str) -> PyResult<()> {
    let need = per_env.saturating_mul(count as u64);
    match available() {
        Some(avail) if need > avail => Err(PyMemoryError::new_err(format!(
            "{what} would need about {} of memory ({count} env(s) of about {} each, delay lines \
             included); {} is available",
            human(need),
            human(per_env),
            human(avail)
        ))),
        _ => Ok(()),
    }
}

fn human(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{v:.1} {}", UNITS[u])
}
