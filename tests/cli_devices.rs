//! `cpsbench devices`, driven through the real binary: the listing, one
//! device's calibration and derived noise model, and clear errors for an
//! unknown name or a malformed device file.

mod common;
use common::*;

use cpsbench::policy::quantum::{builtin_device_names, parse_gate_noise, resolve_device};

#[test]
fn devices_lists_every_builtin_with_its_noise_model() {
    let o = cpsbench(&["devices"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    for name in builtin_device_names() {
        let d = resolve_device(name).unwrap();
        assert!(s.contains(name) && s.contains(&d.description), "{s}");
        assert!(s.contains(&d.noise.to_string()), "{name}: {s}");
    }
    assert!(s.contains("ibm_fez") && s.contains("quantinuum_h1_1"));
}

#[test]
fn one_device_prints_calibration_derived_noise_and_source() {
    let o = cpsbench(&["devices", "ibm_fez"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    for want in [
        "published calibration (2025-02-26)",
        "2.287e-4",
        "3.815e-3",
        "144.9 µs, 87.95 µs",
        "24 ns, 84 ns",
        "Qiskit/qiskit-ibm-runtime@73514f06603854cae92573c28c8462d4027efcb9",
        "GateNoise::from_calibration",
        "simulated average gate infidelity: one-qubit 2.2870e-4, two-qubit 3.8150e-3",
        "of which thermal relaxation",
    ] {
        assert!(s.contains(want), "missing {want:?}:\n{s}");
    }
    // The printed inline table is the model the library resolves, exactly.
    let table = s
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("{p1 = "))
        .expect("inline table");
    assert_eq!(
        parse_gate_noise(table).unwrap(),
        resolve_device("ibm_fez").unwrap().noise
    );

    let o = cpsbench(&["devices", "quantinuum_h1_1"]);
    assert!(o.status.success());
    let s = stdout(&o);
    assert!(s.contains("2.1e-5") && s.contains("CQCL/quantinuum-hardware-specifications"));
    assert!(
        !s.contains("t1_us"),
        "no relaxation without published T1:\n{s}"
    );

    let o = cpsbench(&["devices", "--help"]);
    assert!(o.status.success());
    let h = stdout(&o);
    assert!(
        h.contains("[calibration]") && h.contains("NAME|FILE"),
        "{h}"
    );
}

#[test]
fn device_files_of_ones_own_are_checked() {
    let dir = tmpdir();
    let good = dir.path().join("lab.toml");
    std::fs::write(
        &good,
        "name = \"lab\"\ndescription = \"our rig\"\n[noise]\np2 = 0.02\nreadout = 0.05\n",
    )
    .unwrap();
    let o = cpsbench(&["devices", good.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(
        s.contains("given directly") && s.contains("p2 = 0.02"),
        "{s}"
    );
}

#[test]
fn bad_device_input_fails_with_a_clear_message() {
    let o = cpsbench(&["devices", "ibm_nowhere"]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("unknown device `ibm_nowhere`") && e.contains("noiseless, ibm_fez"),
        "{e}"
    );

    let dir = tmpdir();
    let bad = dir.path().join("bad.toml");
    let cases = [
        (
            "name = \"b\"\ndescription = \"d\"\n[calibration]\none_qubit_gate_error = 1e-4\ntwo_qubit_gate_error = 1e-3\nreadout_error = 0.01\nsource = \"s\"\ndate = \"d\"\nt1 = 100\n",
            "unknown field `t1`",
        ),
        (
            "name = \"b\"\ndescription = \"d\"\n[noise]\nreadout = 1.5\n",
            "`readout` = 1.5",
        ),
        (
            "name = \"b\"\ndescription = \"d\"\n[calibration]\none_qubit_gate_error = 1e-4\ntwo_qubit_gate_error = 1e-3\nreadout_error = 0.01\nt1_us = 50\nt2_us = 150\ngate_time_1q_ns = 20\ngate_time_2q_ns = 60\nsource = \"s\"\ndate = \"d\"\n",
            ":8: calibration field `t2_us` = 150 must be at most 2·t1_us = 100",
        ),
    ];
    for (text, says) in cases {
        std::fs::write(&bad, text).unwrap();
        let o = cpsbench(&["devices", bad.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{text}");
        let e = stderr(&o);
        assert!(
            e.contains(bad.to_str().unwrap()) && e.contains(says),
            "{says}: {e}"
        );
        assert!(!e.contains("panicked"), "{e}");
    }
    let o = cpsbench(&["devices", dir.path().join("none.toml").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("none.toml"));
}
