//! The hardware-noise model of the density-matrix simulator ([`GateNoise`])
//! and the one-qubit channel it turns into after every gate.
//!
//! All three gate channels (depolarizing, amplitude damping, phase damping)
//! map a one-qubit block `[[a, b], [c, d]]` of ρ to
//! `[[αa + βd, s·b], [s·c, γa + δd]]` with real coefficients, and such maps are
//! closed under composition. So the three channels of one wire fuse exactly
//! (up to rounding) into one [`Channel`], and the simulator makes a single pass
//! over ρ per wire instead of three Kraus sums of 4 + 2 + 2 operators.

use std::fmt;

/// Error rates of a noisy quantum device, applied by
/// [`DensityCircuit`](super::DensityCircuit).
///
/// After every gate, on each wire the gate acts on, in this order:
/// depolarizing with probability `p1` (one-qubit gates) or `p2` (each wire of
/// a two-qubit gate), amplitude damping with probability `gamma`, phase
/// damping with probability `lambda` — PennyLane's `DepolarizingChannel`,
/// `AmplitudeDamping` and `PhaseDamping` Kraus conventions. Before
/// measurement each qubit is read wrongly (a bit flip) with probability
/// `readout`. Missing fields are 0, so `{}` is the noiseless device; unknown
/// fields are rejected so a misspelt rate cannot silently read as 0.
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
        };
        n.validate()?;
        Ok(n)
    }
}

/// A [`GateNoise`] rate that is not a probability.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("gate noise field `{field}` = {value} must be a finite probability in [0, 1]")]
pub struct NoiseError {
    /// The field's name as written in a noise-model table (`p1`, `p2`, `gamma`, `lambda`, `readout`).
    pub field: &'static str,
    /// The rejected value.
    pub value: f64,
}

impl GateNoise {
    /// The noiseless device: every rate 0.
    pub const NONE: GateNoise = GateNoise {
        p1: 0.0,
        p2: 0.0,
        gamma: 0.0,
        lambda: 0.0,
        readout: 0.0,
    };

    /// Checks that every rate is finite and in [0, 1]; the error names the
    /// first field that is not (fields are public, so code can build an
    /// invalid model; the simulator calls this before using one).
    pub fn validate(&self) -> Result<(), NoiseError> {
        for (field, value) in [
            ("p1", self.p1),
            ("p2", self.p2),
            ("gamma", self.gamma),
            ("lambda", self.lambda),
            ("readout", self.readout),
        ] {
            if !(value.is_finite() && (0.0..=1.0).contains(&value)) {
                return Err(NoiseError { field, value });
            }
        }
        Ok(())
    }

    /// Whether every rate is 0 (the density-matrix simulation then equals the
    /// statevector one).
    pub fn is_noiseless(&self) -> bool {
        *self == GateNoise::NONE
    }
}

impl fmt::Display for GateNoise {
    /// The TOML inline-table form a noise model is written in.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{{p1 = {}, p2 = {}, gamma = {}, lambda = {}, readout = {}}}",
            self.p1, self.p2, self.gamma, self.lambda, self.readout
        )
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

    /// Depolarizing(p), then amplitude damping, then phase damping: what
    /// follows a gate on each of its wires.
    pub fn after_gate(p: f64, noise: &GateNoise) -> Channel {
        Channel::depolarizing(p)
            .then(&Channel::amplitude_damping(noise.gamma))
            .then(&Channel::phase_damping(noise.lambda))
    }
}
