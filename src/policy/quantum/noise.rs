//! The hardware-noise model of the density-matrix simulator ([`GateNoise`])
//! and the one-qubit channel it turns into after every gate.
//!
//! All four gate channels (depolarizing, amplitude damping, phase damping,
//! thermal relaxation) map a one-qubit block `[[a, b], [c, d]]` of ρ to
//! `[[αa + βd, s·b], [s·c, γa + δd]]` with real coefficients, and such maps are
//! closed under composition. So the channels of one wire fuse exactly (up to
//! rounding) into one [`Channel`], and the simulator makes a single pass over
//! ρ per wire instead of Kraus sums of 4 + 2 + 2 (+ 4) operators.

use std::fmt;

/// Error rates of a noisy quantum device, applied by
/// [`DensityCircuit`](super::DensityCircuit).
///
/// After every gate, on each wire the gate acts on, in this order:
/// depolarizing with probability `p1` (one-qubit gates) or `p2` (each wire of
/// a two-qubit gate), amplitude damping with probability `gamma`, phase
/// damping with probability `lambda` — PennyLane's `DepolarizingChannel`,
/// `AmplitudeDamping` and `PhaseDamping` Kraus conventions — and, when `t1_us`
/// is set, thermal relaxation towards |0⟩ for the gate's duration
/// (`gate_time_1q_ns` or `gate_time_2q_ns`): populations relax as e^(−t/T1)
/// and coherences decay as e^(−t/T2), PennyLane's
/// `ThermalRelaxationError(pe = 0, t1, t2, tg)`. Before measurement each
/// qubit is read wrongly (a bit flip) with probability `readout`.
///
/// Missing rates are 0 and missing times mean "no thermal relaxation", so
/// `{}` is the noiseless device; unknown fields are rejected so a misspelt
/// rate cannot silently read as 0.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "RawGateNoise")]
pub struct GateNoise {
    /// Depolarizing probability after every one-qubit gate (rotations, embedding included).
    pub p1: f64,
    /// Depolarizing probability on each wire of every two-qubit gate (CNOT).
    pub p2: f64,
    /// Amplitude-damping probability γ (energy relaxation |1⟩ → |0⟩) after every gate, per wire.
    pub gamma: f64,
    /// Phase-damping probability λ (loss of coherence, no energy change) after every gate, per wire.
    pub lambda: f64,
    /// Probability that a measured qubit reads the wrong bit.
    pub readout: f64,
    /// Energy-relaxation time T1 in µs; `None` = no thermal relaxation.
    /// Given together with `t2_us` and both gate times.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t1_us: Option<f64>,
    /// Dephasing time T2 in µs (at most 2·T1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t2_us: Option<f64>,
    /// Duration of a one-qubit gate in ns: how long each wire relaxes after one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gate_time_1q_ns: Option<f64>,
    /// Duration of a two-qubit gate in ns: how long each of its wires relaxes after one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gate_time_2q_ns: Option<f64>,
}

/// The same fields, deserialised before [`GateNoise::validate`] runs, so a
/// `GateNoise` read from a file or a command line is always valid.
#[derive(Default, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawGateNoise {
    p1: f64,
    p2: f64,
    gamma: f64,
    lambda: f64,
    readout: f64,
    t1_us: Option<f64>,
    t2_us: Option<f64>,
    gate_time_1q_ns: Option<f64>,
    gate_time_2q_ns: Option<f64>,
}

impl TryFrom<RawGateNoise> for GateNoise {
    type Error = NoiseError;
    fn try_from(r: RawGateNoise) -> Result<Self, NoiseError> {
        let n = GateNoise {
            p1: r.p1,
            p2: r.p2,
            gamma: r.gamma,
            lambda: r.lambda,
            readout: r.readout,
            t1_us: r.t1_us,
            t2_us: r.t2_us,
            gate_time_1q_ns: r.gate_time_1q_ns,
            gate_time_2q_ns: r.gate_time_2q_ns,
        };
        n.validate()?;
        Ok(n)
    }
}

/// A [`GateNoise`] field that breaks a rule; the message names the field.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseError {
    /// The field's name as written in a noise-model table (`p1`, …, `t1_us`, `gate_time_2q_ns`).
    pub field: &'static str,
    /// The rejected value (NaN when the field is missing).
    pub value: f64,
    /// Which rule it breaks.
    pub rule: NoiseRule,
}

impl fmt::Display for NoiseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let rule = self.rule.describe(self.value);
        write!(f, "gate noise field `{}` {rule}", self.field)
    }
}

impl std::error::Error for NoiseError {}

/// The rule a [`NoiseError`] field breaks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoiseRule {
    /// A rate must be a finite probability in [0, 1].
    Probability,
    /// T1 and T2 must be finite and > 0.
    PositiveTime,
    /// A gate time must be finite and ≥ 0.
    NonNegativeTime,
    /// T2 must be at most 2·T1 (no physical qubit dephases slower).
    AtMostTwiceT1 {
        /// The model's T1 in µs.
        t1_us: f64,
    },
    /// The field is missing but required because the named field is set.
    RequiredBy(&'static str),
    /// The field is set but means nothing without the named field.
    NeedsField(&'static str),
}

impl NoiseRule {
    pub(crate) fn describe(&self, value: f64) -> String {
        match self {
            NoiseRule::Probability => format!("= {value} must be a finite probability in [0, 1]"),
            NoiseRule::PositiveTime => format!("= {value} must be a finite time > 0 (µs)"),
            NoiseRule::NonNegativeTime => format!("= {value} must be a finite duration ≥ 0 (ns)"),
            NoiseRule::AtMostTwiceT1 { t1_us } => {
                format!("= {value} must be at most 2·t1_us = {}", 2.0 * t1_us)
            }
            NoiseRule::RequiredBy(other) => format!("is required when `{other}` is set"),
            NoiseRule::NeedsField(other) => {
                format!("= {value} has no effect without `{other}` (thermal relaxation)")
            }
        }
    }
}

impl GateNoise {
    /// The noiseless device: every rate 0, no thermal relaxation.
    pub const NONE: GateNoise = GateNoise {
        p1: 0.0,
        p2: 0.0,
        gamma: 0.0,
        lambda: 0.0,
        readout: 0.0,
        t1_us: None,
        t2_us: None,
        gate_time_1q_ns: None,
        gate_time_2q_ns: None,
    };

    /// Checks every field; the error names the first one that breaks a rule
    /// (fields are public, so code can build an invalid model; the simulator
    /// calls this before using one). Rates are finite probabilities in
    /// [0, 1]; T1 and T2 are finite and > 0, given together, with T2 ≤ 2·T1
    /// (PennyLane's and physics' bound); gate times are finite and ≥ 0,
    /// required when T1 is set and rejected without it.
    pub fn validate(&self) -> Result<(), NoiseError> {
        let err = |field, value, rule| Err(NoiseError { field, value, rule });
        for (field, value) in [
            ("p1", self.p1),
            ("p2", self.p2),
            ("gamma", self.gamma),
            ("lambda", self.lambda),
            ("readout", self.readout),
        ] {
            if !(value.is_finite() && (0.0..=1.0).contains(&value)) {
                return err(field, value, NoiseRule::Probability);
            }
        }
        for (field, value) in [("t1_us", self.t1_us), ("t2_us", self.t2_us)] {
            if let Some(v) = value
                && !(v.is_finite() && v > 0.0)
            {
                return err(field, v, NoiseRule::PositiveTime);
            }
        }
        for (field, value) in [
            ("gate_time_1q_ns", self.gate_time_1q_ns),
            ("gate_time_2q_ns", self.gate_time_2q_ns),
        ] {
            if let Some(v) = value
                && !(v.is_finite() && v >= 0.0)
            {
                return err(field, v, NoiseRule::NonNegativeTime);
            }
        }
        match (self.t1_us, self.t2_us) {
            (Some(_), None) => return err("t2_us", f64::NAN, NoiseRule::RequiredBy("t1_us")),
            (None, Some(_)) => return err("t1_us", f64::NAN, NoiseRule::RequiredBy("t2_us")),
            (Some(t1), Some(t2)) if t2 > 2.0 * t1 => {
                return err("t2_us", t2, NoiseRule::AtMostTwiceT1 { t1_us: t1 });
            }
            _ => {}
        }
        for (field, value) in [
            ("gate_time_1q_ns", self.gate_time_1q_ns),
            ("gate_time_2q_ns", self.gate_time_2q_ns),
        ] {
            match (self.t1_us, value) {
                (Some(_), None) => return err(field, f64::NAN, NoiseRule::RequiredBy("t1_us")),
                (None, Some(v)) => return err(field, v, NoiseRule::NeedsField("t1_us")),
                _ => {}
            }
        }
        Ok(())
    }

    /// Whether the model leaves every state unchanged: every rate 0 and no
    /// thermal relaxation over a gate of non-zero duration (the
    /// density-matrix simulation then equals the statevector one).
    pub fn is_noiseless(&self) -> bool {
        let rates = GateNoise {
            t1_us: None,
            t2_us: None,
            gate_time_1q_ns: None,
            gate_time_2q_ns: None,
            ..*self
        };
        let relaxes = self.t1_us.is_some()
            && (self.gate_time_1q_ns.unwrap_or(0.0) != 0.0
                || self.gate_time_2q_ns.unwrap_or(0.0) != 0.0);
        rates == GateNoise::NONE && !relaxes
    }

    /// The fused channel on a wire after a one-qubit gate.
    pub(crate) fn after_1q(&self) -> Channel {
        Channel::after_gate(self.p1, self.gate_time_1q_ns, self)
    }

    /// The fused channel on each wire after a two-qubit gate.
    pub(crate) fn after_2q(&self) -> Channel {
        Channel::after_gate(self.p2, self.gate_time_2q_ns, self)
    }
}

impl fmt::Display for GateNoise {
    /// The TOML inline-table form a noise model is written in; the thermal
    /// fields appear only when set.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{{p1 = {}, p2 = {}, gamma = {}, lambda = {}, readout = {}",
            self.p1, self.p2, self.gamma, self.lambda, self.readout
        )?;
        for (field, value) in [
            ("t1_us", self.t1_us),
            ("t2_us", self.t2_us),
            ("gate_time_1q_ns", self.gate_time_1q_ns),
            ("gate_time_2q_ns", self.gate_time_2q_ns),
        ] {
            if let Some(v) = value {
                write!(f, ", {field} = {v}")?;
            }
        }
        write!(f, "}}")
    }
}

/// A fused one-qubit channel `[[a, b], [c, d]] ↦ [[aa·a + ad·d, off·b],
/// [off·c, da·a + dd·d]]` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Channel {
    pub aa: f64,
    pub ad: f64,
    pub da: f64,
    pub dd: f64,
    pub off: f64,
}

impl Channel {
    /// The identity map.
    pub const IDENTITY: Channel = Channel {
        aa: 1.0,
        ad: 0.0,
        da: 0.0,
        dd: 1.0,
        off: 1.0,
    };

    /// Depolarizing(p): (1−p)ρ + p/3 (XρX + YρY + ZρZ). The Pauli sum is
    /// `[[a + 2d, −b], [−c, 2a + d]]`.
    pub fn depolarizing(p: f64) -> Channel {
        let t = 2.0 * p / 3.0;
        Channel {
            aa: 1.0 - t,
            ad: t,
            da: t,
            dd: 1.0 - t,
            off: 1.0 - 4.0 * p / 3.0,
        }
    }

    /// AmplitudeDamping(γ): K0 = diag(1, √(1−γ)), K1 = √γ |0⟩⟨1|.
    pub fn amplitude_damping(g: f64) -> Channel {
        Channel {
            aa: 1.0,
            ad: g,
            da: 0.0,
            dd: 1.0 - g,
            off: (1.0 - g).sqrt(),
        }
    }

    /// PhaseDamping(λ): K0 = diag(1, √(1−λ)), K1 = √λ |1⟩⟨1|.
    pub fn phase_damping(l: f64) -> Channel {
        Channel {
            off: (1.0 - l).sqrt(),
            ..Channel::IDENTITY
        }
    }

    /// `later ∘ self`: first `self`, then `later`.
    pub fn then(&self, later: &Channel) -> Channel {
        Channel {
            aa: later.aa * self.aa + later.ad * self.da,
            ad: later.aa * self.ad + later.ad * self.dd,
            da: later.da * self.aa + later.dd * self.da,
            dd: later.da * self.ad + later.dd * self.dd,
            off: later.off * self.off,
        }
    }

    /// ThermalRelaxationError(pe = 0, T1, T2, t): |1⟩ decays to |0⟩ with
    /// probability 1 − e^(−t/T1) and coherences shrink by e^(−t/T2). This is
    /// amplitude damping γ = 1 − e^(−t/T1) followed by phase damping with
    /// √(1−λ) = e^(−t/T2)/e^(−t/2T1), written directly (needs T2 ≤ 2·T1).
    pub fn thermal_relaxation(t_ns: f64, t1_us: f64, t2_us: f64) -> Channel {
        let t_us = t_ns * 1e-3;
        let decayed = -(-t_us / t1_us).exp_m1();
        Channel {
            aa: 1.0,
            ad: decayed,
            da: 0.0,
            dd: 1.0 - decayed,
            off: (-t_us / t2_us).exp(),
        }
    }

    /// Depolarizing(p), then amplitude damping, then phase damping, then (if
    /// the model has T1/T2) thermal relaxation for `gate_time_ns`: what
    /// follows a gate on each of its wires.
    pub fn after_gate(p: f64, gate_time_ns: Option<f64>, noise: &GateNoise) -> Channel {
        let ch = Channel::depolarizing(p)
            .then(&Channel::amplitude_damping(noise.gamma))
            .then(&Channel::phase_damping(noise.lambda));
        match (noise.t1_us, noise.t2_us, gate_time_ns) {
            (Some(t1), Some(t2), Some(t)) => ch.then(&Channel::thermal_relaxation(t, t1, t2)),
            _ => ch,
        }
    }

    /// Process infidelity 1 − F_pro, where F_pro = (1/4)·Σ_k |Tr K_k|² =
    /// (1/4)·Tr S for the superoperator S, whose diagonal is (aa, off, off,
    /// dd); summed from the deviations from the identity so that small
    /// infidelities keep their digits.
    pub fn process_infidelity(&self) -> f64 {
        0.25 * ((1.0 - self.aa) + (1.0 - self.dd) + 2.0 * (1.0 - self.off))
    }
}
