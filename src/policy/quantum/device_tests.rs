//! Checks the noise-model data layer: the inline-table parser, the
//! calibration → rates derivation (re-derived numerically from the channels
//! the simulator applies) and the device files.

use super::complex::{C64, Mat2};
use super::noise::Channel;
use super::*;

/// `ch` applied to a 2×2 block (the simulator's fused form).
fn apply(ch: &Channel, b: &Mat2) -> Mat2 {
    let [a, x, y, z] = b.m;
    Mat2 {
        m: [
            a.scale(ch.aa) + z.scale(ch.ad),
            x.scale(ch.off),
            y.scale(ch.off),
            a.scale(ch.da) + z.scale(ch.dd),
        ],
    }
}

/// Average gate fidelity of a one-qubit channel, ∫dψ ⟨ψ|E(ψ)|ψ⟩, computed
/// exactly as the mean over the six Pauli eigenstates (a 2-design).
fn average_fidelity_1q(ch: &Channel) -> f64 {
    let mut total = 0.0;
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            let mut n = [0.0; 3];
            n[axis] = sign;
            let sigma = Mat2::from_bloch(n);
            let rho = Mat2 {
                m: std::array::from_fn(|k| (Mat2::IDENTITY.m[k] + sigma.m[k]).scale(0.5)),
            };
            let out = apply(ch, &rho);
            // ⟨ψ|σ|ψ⟩ = Tr(ρ σ) for the pure ρ = |ψ⟩⟨ψ|.
            let tr = (0..2)
                .flat_map(|i| (0..2).map(move |j| (i, j)))
                .map(|(i, j)| rho.m[2 * i + j] * out.m[2 * j + i])
                .fold(C64::ZERO, |a, b| a + b);
            total += tr.re;
        }
    }
    total / 6.0
}

/// Process fidelity of `ch` on each of two wires: ⟨Φ|J|Φ⟩ for the Choi
/// state J = (1/4)Σ_IJ |I⟩⟨J| ⊗ (E⊗E)(|I⟩⟨J|), with E⊗E applied to a 4×4
/// matrix one wire after the other, as the simulator does.
fn process_fidelity_2q(ch: &Channel) -> f64 {
    let on_wire = |m: &[[f64; 4]; 4], wire: usize| -> [[f64; 4]; 4] {
        let mut out = [[0.0; 4]; 4];
        let bit = 1 << wire;
        for r in 0..4 {
            for c in 0..4 {
                let (rb, cb) = (r & bit != 0, c & bit != 0);
                out[r][c] = match (rb, cb) {
                    (false, false) => ch.aa * m[r][c] + ch.ad * m[r | bit][c | bit],
                    (true, true) => ch.da * m[r & !bit][c & !bit] + ch.dd * m[r][c],
                    _ => ch.off * m[r][c],
                };
            }
        }
        out
    };
    let mut f = 0.0;
    for i in 0..4 {
        for j in 0..4 {
            let mut e = [[0.0; 4]; 4];
            e[i][j] = 1.0;
            let out = on_wire(&on_wire(&e, 0), 1);
            f += out[i][j];
        }
    }
    f / 16.0
}

fn cal(r1: f64, r2: f64, thermal: Option<(f64, f64, f64, f64)>) -> Calibration {
    Calibration {
        one_qubit_gate_error: r1,
        two_qubit_gate_error: r2,
        readout_error: 0.01,
        t1_us: thermal.map(|t| t.0),
        t2_us: thermal.map(|t| t.1),
        gate_time_1q_ns: thermal.map(|t| t.2),
        gate_time_2q_ns: thermal.map(|t| t.3),
        source: "test".into(),
        date: "today".into(),
    }
}

#[test]
fn depolarizing_infidelities_are_2p_over_3_and_the_two_qubit_form() {
    for p in [0.0, 1e-4, 0.01, 0.3, 1.0] {
        let ch = Channel::depolarizing(p);
        let r = 1.0 - average_fidelity_1q(&ch);
        assert!((r - 2.0 * p / 3.0).abs() < 1e-15, "p = {p}: r = {r}");
        assert!((ch.process_infidelity() - p).abs() < 1e-15);
        // Two wires each depolarized: F_pro = (1 − p)², r = (4/5)(1 − F_pro).
        let f2 = process_fidelity_2q(&ch);
        assert!((f2 - (1.0 - p).powi(2)).abs() < 1e-15);
        let n = GateNoise {
            p1: p,
            p2: p,
            ..GateNoise::NONE
        };
        assert!((n.average_gate_infidelity_1q() - 2.0 * p / 3.0).abs() < 1e-15);
        let r2 = 0.8 * (1.0 - (1.0 - p).powi(2));
        assert!((n.average_gate_infidelity_2q() - r2).abs() < 1e-15);
    }
    // The relation r = (2/3)(1 − F_pro) holds for any channel of our form.
    let ch = Channel::depolarizing(0.07)
        .then(&Channel::amplitude_damping(0.2))
        .then(&Channel::thermal_relaxation(300.0, 10.0, 12.0));
    let r = 1.0 - average_fidelity_1q(&ch);
    assert!((r - (2.0 / 3.0) * ch.process_infidelity()).abs() < 1e-15);
}

#[test]
fn calibration_rederives_to_the_published_infidelities() {
    let thermal = [
        None,
        Some((144.9, 87.95, 24.0, 84.0)),
        Some((20.0, 35.0, 50.0, 300.0)),
        Some((300.0, 20.0, 1000.0, 1000.0)),
    ];
    for th in thermal {
        for (r1, r2) in [(2.1e-5, 8.8e-4), (2.287e-4, 3.815e-3), (0.05, 0.2)] {
            let c = cal(r1, r2, th);
            let n = GateNoise::from_calibration(&c).unwrap();
            assert_eq!(n.readout, c.readout_error);
            assert_eq!((n.gamma, n.lambda), (0.0, 0.0));
            assert_eq!(n.t1_us, c.t1_us);
            // Re-derive the infidelities numerically from the applied channels.
            let got1 = 1.0 - average_fidelity_1q(&n.after_1q());
            let got2 = 0.8 * (1.0 - process_fidelity_2q(&n.after_2q()));
            let clamped1 = n.p1 == 0.0;
            let clamped2 = n.p2 == 0.0;
            if clamped1 {
                assert!(
                    got1 >= r1,
                    "{th:?} r1 {r1}: clamped only when relaxation exceeds"
                );
            } else {
                assert!((got1 - r1).abs() < 1e-14, "{th:?}: {got1} vs {r1}");
            }
            if clamped2 {
                assert!(got2 >= r2);
            } else {
                assert!((got2 - r2).abs() < 1e-14, "{th:?}: {got2} vs {r2}");
            }
            assert!((n.average_gate_infidelity_1q() - got1).abs() < 1e-15);
            assert!((n.average_gate_infidelity_2q() - got2).abs() < 1e-15);
        }
    }
    // Without T1/T2 everything is depolarizing: p1 = (3/2)r₁, (1 − p2)² = 1 − (5/4)r₂.
    let n = GateNoise::from_calibration(&cal(2.1e-5, 8.8e-4, None)).unwrap();
    assert!((n.p1 - 1.5 * 2.1e-5).abs() < 1e-15);
    assert!(((1.0 - n.p2).powi(2) - (1.0 - 1.25 * 8.8e-4)).abs() < 1e-15);
    assert!(n.t1_us.is_none() && n.gate_time_1q_ns.is_none());
    // T1 = 300 µs, T2 = 20 µs, 1 µs gates: dephasing alone exceeds r = 2.1e-5.
    let n = GateNoise::from_calibration(&cal(2.1e-5, 8.8e-4, Some((300.0, 20.0, 1000.0, 1000.0))))
        .unwrap();
    assert_eq!((n.p1, n.p2), (0.0, 0.0));
    assert!(n.average_gate_infidelity_1q() > 2.1e-5);
}

#[test]
fn calibration_errors_name_the_field() {
    let bad = [
        (cal(f64::NAN, 1e-3, None), "one_qubit_gate_error"),
        (cal(1e-4, 1.5, None), "two_qubit_gate_error"),
        (cal(1e-4, 0.9, None), "two_qubit_gate_error"),
        (cal(0.7, 1e-3, None), "one_qubit_gate_error"),
        (
            Calibration {
                readout_error: -0.1,
                ..cal(1e-4, 1e-3, None)
            },
            "readout_error",
        ),
        (cal(1e-4, 1e-3, Some((50.0, 120.0, 20.0, 80.0))), "t2_us"),
        (cal(1e-4, 1e-3, Some((-5.0, 1.0, 20.0, 80.0))), "t1_us"),
        (
            Calibration {
                gate_time_2q_ns: None,
                ..cal(1e-4, 1e-3, Some((50.0, 40.0, 20.0, 80.0)))
            },
            "gate_time_2q_ns",
        ),
        (
            Calibration {
                source: " ".into(),
                ..cal(1e-4, 1e-3, None)
            },
            "source",
        ),
    ];
    for (c, field) in bad {
        let e = GateNoise::from_calibration(&c).unwrap_err();
        assert_eq!(e.field, field, "{e}");
        assert!(e.to_string().contains(&format!("`{field}`")), "{e}");
    }
}

#[test]
fn inline_tables_parse_and_bad_ones_name_the_problem() {
    assert_eq!(parse_gate_noise("{}").unwrap(), GateNoise::NONE);
    assert!(parse_gate_noise(" {} ").unwrap().is_noiseless());
    let n = parse_gate_noise("{p1 = 0.001, p2 = 0.01, readout = 0.02}").unwrap();
    assert_eq!((n.p1, n.p2, n.readout, n.gamma), (0.001, 0.01, 0.02, 0.0));
    let n = parse_gate_noise(
        "{p2 = 1, t1_us = 100, t2_us = 80, gate_time_1q_ns = 30, gate_time_2q_ns = 80}",
    )
    .unwrap();
    assert_eq!(
        (n.p2, n.t2_us, n.gate_time_2q_ns),
        (1.0, Some(80.0), Some(80.0))
    );
    for (text, says) in [
        ("0.1", "not a TOML inline table"),
        ("p1 = 0.1", "not a TOML inline table"),
        ("[0.1, 0.2]", "not a TOML inline table"),
        ("{p1 = 0.1", "not a TOML inline table"),
        ("{p1 = 0.1}\nextra = 1", "not a TOML inline table"),
        ("{p1 = }", "not a TOML inline table"),
        ("{p3 = 0.1}", "p3"),
        ("{p1 = nan}", "`p1` = NaN"),
        ("{readout = inf}", "`readout` = inf"),
        ("{p2 = 1.5}", "`p2` = 1.5"),
        ("{gamma = -0.01}", "`gamma` = -0.01"),
        ("{p1 = \"0.1\"}", "p1"),
        ("{t1_us = 100}", "`t2_us` is required"),
    ] {
        let e = format!("{:#}", parse_gate_noise(text).unwrap_err());
        assert!(e.contains(says), "{text:?}: {e}");
    }
}

#[test]
fn builtin_devices_are_valid_and_derived_from_their_calibration() {
    let devices = builtin_devices();
    let names: Vec<_> = devices.iter().map(|d| d.name.as_str()).collect();
    assert_eq!(names, builtin_device_names());
    assert_eq!(names[0], "noiseless");
    assert!(devices[0].noise.is_noiseless() && devices[0].calibration.is_none());
    for want in ["ibm_fez", "quantinuum_h1_1"] {
        assert!(names.contains(&want), "{want} is built in");
    }
    for d in &devices[1..] {
        let c = d
            .calibration
            .as_ref()
            .expect("published devices carry calibration");
        assert_eq!(
            d.noise,
            GateNoise::from_calibration(c).unwrap(),
            "{}",
            d.name
        );
        assert!(
            c.source.contains("github.com/"),
            "{}: cite the source",
            d.name
        );
        assert!(!d.noise.is_noiseless());
        assert_eq!(resolve_device(&d.name).unwrap(), *d);
        assert!(
            d.origin
                .ends_with(&format!("assets/devices/{}.toml", d.name))
        );
        let r1 = d.noise.average_gate_infidelity_1q();
        let r2 = d.noise.average_gate_infidelity_2q();
        assert!((r1 - c.one_qubit_gate_error).abs() < 1e-12, "{}", d.name);
        assert!((r2 - c.two_qubit_gate_error).abs() < 1e-12, "{}", d.name);
        assert!(
            d.noise.p1 > 0.0 && d.noise.p2 > 0.0,
            "{}: nothing clamped",
            d.name
        );
    }
    let fez = resolve_device("ibm_fez").unwrap();
    assert_eq!(fez.noise.t1_us, Some(144.9));
    assert_eq!(fez.noise.gate_time_2q_ns, Some(84.0));
    // Relaxation takes part of the published error, depolarizing the rest.
    assert!(fez.noise.p1 < 1.5 * 2.287e-4 && fez.noise.p1 > 0.5 * 2.287e-4);
}

#[test]
fn device_files_resolve_and_bad_ones_name_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let ok = write(
        "mine.toml",
        "name = \"mine\"\ndescription = \"rates given directly\"\n[noise]\np2 = 0.02\nreadout = 0.01\n",
    );
    let d = resolve_device(&ok).unwrap();
    assert_eq!(
        (d.name.as_str(), d.noise.p2, d.origin.as_str()),
        ("mine", 0.02, ok.as_str())
    );
    assert!(d.calibration.is_none());

    let e = resolve_device("ibm_nowhere").unwrap_err().to_string();
    assert!(
        e.contains("unknown device `ibm_nowhere`") && e.contains("ibm_fez, "),
        "{e}"
    );
    let missing = dir.path().join("absent.toml").display().to_string();
    let e = resolve_device(&missing).unwrap_err().to_string();
    assert!(e.contains(&missing), "{e}");

    let head = "name = \"x\"\ndescription = \"d\"\n";
    let cal = "[calibration]\none_qubit_gate_error = 1e-4\ntwo_qubit_gate_error = 1e-3\nreadout_error = 0.01\nsource = \"s\"\ndate = \"d\"\n";
    for (text, says) in [
        (
            format!("{head}[noise]\np1 = 0.1\nbogus = 1\n"),
            ":5: unknown field `bogus`",
        ),
        (format!("{head}[noise]\np1 = 2.0\n"), "`p1` = 2"),
        (
            format!("{head}colour = \"red\"\n[noise]\n"),
            "unknown field `colour`",
        ),
        (format!("{head}{cal}[noise]\n"), "not both"),
        (head.to_string(), "missing [calibration]"),
        (format!("{head}{cal}t1_us = 10\n"), "`t2_us` is required"),
        (
            format!("{head}{}", cal.replace("1e-3", "0.95")),
            ":5: calibration field `two_qubit_gate_error`",
        ),
        (format!("{head}{cal}t2 = 3\n"), "unknown field `t2`"),
        (
            format!("description = \"d\"\n{cal}"),
            "missing field `name`",
        ),
        (
            format!("name = \"two words\"\ndescription = \"d\"\n{cal}"),
            "`name`",
        ),
    ] {
        let path = write("bad.toml", &text);
        let e = format!("{:#}", resolve_device(&path).unwrap_err());
        assert!(e.contains(&path) && e.contains(says), "{text:?}: {e}");
    }
}
