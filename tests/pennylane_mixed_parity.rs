//! Parity with PennyLane under hardware noise: the density-matrix simulator
//! must reproduce `default.mixed`'s expectation values and Jacobians of the
//! same noisy circuit to 1e-10, thermal relaxation (`ThermalRelaxationError`,
//! both of PennyLane's T2 ≤ T1 and T2 > T1 forms) included. The fixture is produced by
//! `tests/fixtures/pennylane_mixed/make_fixtures.py`; a missing fixture is a
//! failure, not a skip.

mod common;

use cpsbench::policy::quantum::{DensityCircuit, GateNoise, GradMethod, Observable};

const TOL: f64 = 1e-10;

#[derive(serde::Deserialize)]
struct Fixture {
    device: String,
    cases: Vec<Case>,
}

#[derive(serde::Deserialize)]
struct Case {
    name: String,
    qubits: usize,
    layers: usize,
    reupload: bool,
    noise: GateNoise,
    angles: Vec<Vec<f64>>,
    theta: Vec<Vec<Vec<f64>>>,
    expval_z: Vec<f64>,
    expval_zall: f64,
    jac_z_theta: Vec<Vec<f64>>,
    jac_z_angles: Vec<Vec<f64>>,
    jac_zall_theta: Vec<f64>,
    jac_zall_angles: Vec<f64>,
}

fn load() -> Fixture {
    common::read_fixture(
        "tests/fixtures/pennylane_mixed/mixed_cases.json",
        "tests/fixtures/pennylane_mixed/make_fixtures.py",
    )
}

/// Asserts elementwise agreement to [`TOL`]; returns the largest difference.
fn assert_close(what: &str, got: &[f64], want: &[f64]) -> f64 {
    common::assert_close_to("PennyLane", TOL, what, got, want)
}

#[test]
fn matches_pennylane_default_mixed() {
    let fixture = load();
    assert_eq!(fixture.device, "default.mixed");
    assert!(fixture.cases.len() >= 45, "fixture has too few cases");
    let (mut paper, mut reupload, mut readout) = (false, false, false);
    let (mut relax_short_t2, mut relax_long_t2, mut relax_paper) = (false, false, false);
    let (mut worst_ev, mut worst_jac) = (0.0f64, 0.0f64);
    for case in &fixture.cases {
        let (d, l) = (case.qubits, case.layers);
        let angles: Vec<f64> = case.angles.iter().flatten().copied().collect();
        let theta: Vec<f64> = case.theta.iter().flatten().flatten().copied().collect();
        let mut observables: Vec<Observable> = (0..d).map(Observable::Z).collect();
        observables.push(Observable::ZAll);
        let k = observables.len();
        let mut circuit =
            DensityCircuit::new(d, l, case.reupload, &observables, case.noise).unwrap();
        assert_eq!(circuit.num_theta(), theta.len(), "{}: theta", case.name);
        assert_eq!(circuit.num_angles(), angles.len(), "{}: angles", case.name);

        let mut want_ev = case.expval_z.clone();
        want_ev.push(case.expval_zall);
        let mut ev = vec![0.0; k];
        circuit.expectations(&angles, &theta, &mut ev);
        worst_ev = worst_ev.max(assert_close(
            &format!("{}: expectations", case.name),
            &ev,
            &want_ev,
        ));

        for (o, obs) in observables.iter().enumerate() {
            let mut weights = vec![0.0; k];
            weights[o] = 1.0;
            let (want_t, want_a) = match obs {
                Observable::Z(i) => (&case.jac_z_theta[*i], &case.jac_z_angles[*i]),
                Observable::ZAll => (&case.jac_zall_theta, &case.jac_zall_angles),
            };
            for method in [GradMethod::ParameterShift, GradMethod::Adjoint] {
                let mut gt = vec![f64::NAN; theta.len()];
                let mut ga = vec![f64::NAN; angles.len()];
                let mut ev2 = vec![0.0; k];
                circuit.gradient(
                    &angles, &theta, &weights, method, &mut ev2, &mut gt, &mut ga,
                );
                assert_eq!(ev, ev2, "{}: gradient's expectations", case.name);
                let what = format!("{} ({method:?})", case.name);
                let dt = assert_close(&format!("{what}: d<{obs:?}>/dtheta"), &gt, want_t);
                let da = assert_close(&format!("{what}: d<{obs:?}>/dangles"), &ga, want_a);
                worst_jac = worst_jac.max(dt).max(da);
            }
        }
        let noisy = !case.noise.is_noiseless();
        paper |= d == 4 && l == 3 && !case.reupload && noisy;
        reupload |= d == 4 && l == 3 && case.reupload && noisy;
        readout |= case.noise.readout > 0.0;
        if let (Some(t1), Some(t2)) = (case.noise.t1_us, case.noise.t2_us) {
            relax_short_t2 |= t2 <= t1;
            relax_long_t2 |= t2 > t1;
            relax_paper |= d == 4 && l == 3;
        }
    }
    eprintln!(
        "{} cases; worst |ours − PennyLane default.mixed|: expectations {worst_ev:.1e}, Jacobians {worst_jac:.1e}",
        fixture.cases.len()
    );
    assert!(
        paper && reupload,
        "the fixture must include the paper and vqc-reupload circuits under noise"
    );
    assert!(readout, "the fixture must include readout error");
    assert!(
        relax_short_t2 && relax_long_t2 && relax_paper,
        "the fixture must include thermal relaxation with T2 ≤ T1 and T2 > T1, on the paper-sized circuit"
    );
}
