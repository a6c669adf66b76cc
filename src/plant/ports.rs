//! What the plant tells the noise and fault channels ([`ports`]), and the
//! observation space's bounds under a noise setting ([`observation_bounds`]).

use super::model::PlantModel;
use crate::noise::{NoiseConfig, PlantPorts};

/// See [`Env::observation_bounds`]. Called after the channels were built, so
/// the noise vectors are known to broadcast.
pub(super) fn observation_bounds(m: &PlantModel, noise: &NoiseConfig) -> Vec<[f64; 2]> {
    let k = m.observations.len();
    let per_dim = |v: &Option<Vec<f64>>| -> Option<Vec<f64>> {
        v.as_ref()
            .and_then(|v| crate::noise::broadcast(v, k, "").ok())
    };
    let obs_noise = per_dim(&noise.obs_noise)
        .unwrap_or_else(|| m.observations.iter().map(|o| o.noise).collect());
    let quant = per_dim(&noise.quantization).unwrap_or_else(|| vec![0.0; k]);
    // Process noise kicks rates after the dynamics (and after a joint's speed
    // clip): a reading of a kicked state is unbounded too.
    let kicked: Vec<bool> = match &noise.process_noise {
        Some(v) if v.len() == 1 => m
            .states
            .iter()
            .map(|s| s.quantity.is_rate() && v[0] > 0.0)
            .collect(),
        Some(v) => m.states.iter().zip(v).map(|(_, x)| *x > 0.0).collect(),
        None => m.states.iter().map(|s| s.process_noise > 0.0).collect(),
    };
    // Sensor faults that change values (not only repeat them) can carry a
    // reading past its bound too; delays, packet loss and held dropouts repeat.
    let mut faulted = vec![false; k];
    for f in &noise.faults {
        use crate::noise::FaultKind::*;
        use crate::noise::fault::LossFallback;
        let changes = match f.kind {
            SensorBias | SensorDrift | SensorGain | SensorNoise => true,
            SensorStuck => f.value.is_some(),
            SensorDropout => f.fallback != Some(LossFallback::Hold),
            _ => false,
        };
        if changes {
            for (i, o) in m.observations.iter().enumerate() {
                if f.obs.as_ref().is_none_or(|n| *n == o.name) {
                    faulted[i] = true;
                }
            }
        }
    }
    m.observations
        .iter()
        .enumerate()
        .map(|(i, o)| {
            if noise.sigma > 0.0
                || obs_noise[i] > 0.0
                || quant[i] > 0.0
                || kicked[o.state]
                || faulted[i]
            {
                [f64::NEG_INFINITY, f64::INFINITY]
            } else {
                o.bounds
            }
        })
        .collect()
}

/// What the noise and fault channels need to know about a plant.
pub(crate) fn ports(m: &PlantModel) -> PlantPorts {
    PlantPorts {
        states: m
            .states
            .iter()
            .map(|s| (s.name.clone(), s.quantity.is_rate(), s.process_noise))
            .collect(),
        obs_noise: m.observations.iter().map(|o| o.noise).collect(),
        action_levels: m.actions.iter().map(|a| a.levels.clone()).collect(),
        noop_action: m.noop_action,
        actuators: m.actuators.iter().map(|a| (a.bias, a.limit)).collect(),
        horizon: m.horizon,
        obs_names: m.observations.iter().map(|o| o.name.clone()).collect(),
        actuator_names: m.actuators.iter().map(|a| a.name.clone()).collect(),
        body_names: m.bodies.iter().map(|b| b.name.clone()).collect(),
        dt: m.dt,
    }
}
