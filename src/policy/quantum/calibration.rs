//! From a device's published calibration figures to the error rates the
//! density-matrix simulator applies ([`GateNoise::from_calibration`]).
//!
//! Vendors publish, per gate kind, the *average gate infidelity* r = 1 − F_avg
//! measured by randomized benchmarking, plus readout (SPAM) error, T1, T2 and
//! gate durations. Our simulator applies channels, not infidelities; this
//! module picks the channel rates so that the simulated gates have exactly the
//! published infidelities, with the part T1/T2 already explain taken by
//! thermal relaxation and the rest by depolarizing noise.

use serde::{Deserialize, Serialize};

use super::noise::{Channel, GateNoise};

/// Published calibration figures of a device: the `[calibration]` table of a
/// device file (`assets/devices/*.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Average gate infidelity r₁ = 1 − F_avg of a one-qubit gate, as
    /// measured by randomized benchmarking (e.g. IBM's `sx` gate_error).
    pub one_qubit_gate_error: f64,
    /// Average gate infidelity r₂ of the native two-qubit gate (RB), e.g.
    /// IBM's `cz` gate_error or Quantinuum's two-qubit gate error.
    pub two_qubit_gate_error: f64,
    /// Probability of reading a qubit wrongly (readout or SPAM error).
    pub readout_error: f64,
    /// Energy-relaxation time T1 in µs, if published.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t1_us: Option<f64>,
    /// Dephasing time T2 in µs, if published.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t2_us: Option<f64>,
    /// One-qubit gate duration in ns (required with T1/T2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gate_time_1q_ns: Option<f64>,
    /// Two-qubit gate duration in ns (required with T1/T2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gate_time_2q_ns: Option<f64>,
    /// Where the figures come from (repository, commit and path, or paper).
    pub source: String,
    /// When the device was calibrated (as published, e.g. `2025-02-26`).
    pub date: String,
}

/// A [`Calibration`] the derivation cannot use; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("calibration field `{field}` {message}")]
pub struct CalibrationError {
    /// The offending field of the `[calibration]` table.
    pub field: &'static str,
    /// What is wrong with it.
    pub message: String,
}

impl GateNoise {
    /// The noise model whose gates have the published average infidelities
    /// of `cal`: the one documented derivation behind every `[calibration]`
    /// device file.
    ///
    /// Model (see [`GateNoise`] for the channel order): after every
    /// one-qubit gate, depolarizing `p1` then thermal relaxation for
    /// `gate_time_1q_ns`; after a two-qubit gate, on each of its wires,
    /// depolarizing `p2` then relaxation for `gate_time_2q_ns`; `gamma` and
    /// `lambda` are 0 (relaxation is T1/T2's job); `readout` is the published
    /// readout/SPAM error, as a symmetric bit flip.
    ///
    /// With F_pro the process fidelity (F_pro of a channel E on one qubit is
    /// (1/4)·Σ_k |Tr K_k|²) and the standard relation
    /// r = (d/(d+1))·(1 − F_pro) for dimension d:
    ///
    /// * one-qubit: F_pro(depol(p1) then R₁) = 1 − (3/2)·r₁;
    /// * two-qubit: the two wires' channels are independent, so
    ///   F_pro = f² with f the one-wire fidelity: f = √(1 − (5/4)·r₂).
    ///
    /// For any trace-preserving R of our form, F_pro(depol(p) then R) =
    /// F_R − p·(4F_R − 1)/3 exactly (depolarizing is affine in p), so
    /// p = 3·(F_R − F_target)/(4F_R − 1), solved in closed form. If
    /// relaxation alone already exceeds the published error (F_R < F_target),
    /// p is clamped to 0 and the model's gate is *worse* than published;
    /// [`GateNoise::average_gate_infidelity_1q`]/`_2q` show by how much.
    ///
    /// Modelling choices: every RX, RY, RZ of the circuit (embedding included)
    /// counts as one physical one-qubit gate with the published error and
    /// duration — on IBM hardware RZ is virtual (error-free) and RX/RY take
    /// two `sx` pulses, so this is neither systematically high nor low; the
    /// CNOT of the ansatz gets the error of the native two-qubit gate (CZ or
    /// ZZ), ignoring the one-qubit gates that would compile around it;
    /// idle/memory errors, crosstalk, leakage and coherent errors are not
    /// modelled; published figures are medians or averages over qubits, and
    /// every qubit gets the same rates.
    ///
    /// Errors: a rate outside [0, 1] or non-finite, invalid T1/T2/gate times
    /// (as [`GateNoise::validate`]), an empty `source`, or an error so large
    /// that no depolarizing probability ≤ 1 reaches it.
    pub fn from_calibration(cal: &Calibration) -> Result<GateNoise, CalibrationError> {
        for (field, value) in [
            ("one_qubit_gate_error", cal.one_qubit_gate_error),
            ("two_qubit_gate_error", cal.two_qubit_gate_error),
            ("readout_error", cal.readout_error),
        ] {
            if !(value.is_finite() && (0.0..=1.0).contains(&value)) {
                return Err(CalibrationError {
                    field,
                    message: format!("= {value} must be a finite error rate in [0, 1]"),
                });
            }
        }
        for (field, text) in [("source", &cal.source), ("date", &cal.date)] {
            if text.trim().is_empty() {
                return Err(CalibrationError {
                    field,
                    message: "must not be empty: say where and when the figures were published"
                        .into(),
                });
            }
        }
        let relax = GateNoise {
            t1_us: cal.t1_us,
            t2_us: cal.t2_us,
            gate_time_1q_ns: cal.gate_time_1q_ns,
            gate_time_2q_ns: cal.gate_time_2q_ns,
            ..GateNoise::NONE
        };
        relax.validate().map_err(|e| CalibrationError {
            field: e.field,
            message: e.rule.describe(e.value),
        })?;
        // Work with infidelities 1 − F: the published ones are ~1e-5, and
        // 1 − (1 − x) would keep only ~11 of their digits.
        let e1 = 1.5 * cal.one_qubit_gate_error;
        let f2_squared = 1.0 - 1.25 * cal.two_qubit_gate_error;
        if f2_squared < 0.0 {
            return Err(CalibrationError {
                field: "two_qubit_gate_error",
                message: format!(
                    "= {} exceeds 4/5, the infidelity of a fully depolarizing two-qubit gate",
                    cal.two_qubit_gate_error
                ),
            });
        }
        // 1 − √(1 − x), written without cancellation.
        let e2 = 1.25 * cal.two_qubit_gate_error / (1.0 + f2_squared.sqrt());
        let p1 = depolarizing_for(e1, &relax.after_1q());
        let p2 = depolarizing_for(e2, &relax.after_2q());
        for (field, value, p) in [
            ("one_qubit_gate_error", cal.one_qubit_gate_error, p1),
            ("two_qubit_gate_error", cal.two_qubit_gate_error, p2),
        ] {
            if p.is_nan() || p > 1.0 {
                return Err(CalibrationError {
                    field,
                    message: format!(
                        "= {value} needs a depolarizing probability {p} > 1 in this model"
                    ),
                });
            }
        }
        let noise = GateNoise {
            p1,
            p2,
            readout: cal.readout_error,
            ..relax
        };
        noise.validate().map_err(|e| CalibrationError {
            field: e.field,
            message: e.rule.describe(e.value),
        })?;
        Ok(noise)
    }

    /// The average gate infidelity r₁ = (2/3)·(1 − F_pro) of a simulated
    /// one-qubit gate under this model (gate noise only, not readout).
    pub fn average_gate_infidelity_1q(&self) -> f64 {
        (2.0 / 3.0) * self.after_1q().process_infidelity()
    }

    /// The average gate infidelity r₂ = (4/5)·(1 − F_pro) of a simulated
    /// two-qubit gate: its two wires' channels are independent, so F_pro is
    /// the square of one wire's.
    pub fn average_gate_infidelity_2q(&self) -> f64 {
        let e = self.after_2q().process_infidelity();
        (4.0 / 5.0) * e * (2.0 - e)
    }
}

/// The depolarizing p ≥ 0 for which depol(p) then `rest` has process
/// infidelity `target` = 1 − F_target (closed form; see
/// [`GateNoise::from_calibration`]): with e = 1 − F_rest,
/// p = 3·(target − e)/(3 − 4e).
fn depolarizing_for(target: f64, rest: &Channel) -> f64 {
    let e = rest.process_infidelity();
    (3.0 * (target - e) / (3.0 - 4.0 * e)).max(0.0)
}
