//! Parity with PennyLane: the simulator must reproduce `default.qubit`'s
//! expectation values and Jacobians for the same circuit to 1e-10, with both
//! gradient methods. The fixture is produced by
//! `tests/fixtures/pennylane/generate.py`; a missing fixture is a failure, not a skip.

mod common;

use cpsbench::policy::quantum::{Circuit, GradMethod, Observable};

const TOL: f64 = 1e-10;

#[derive(serde::Deserialize)]
struct Fixture {
    cases: Vec<Case>,
}

#[derive(serde::Deserialize)]
struct Case {
    name: String,
    qubits: usize,
    layers: usize,
    reupload: bool,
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
        "tests/fixtures/pennylane/vqc_cases.json",
        "tests/fixtures/pennylane/generate.py",
    )
}

/// Asserts elementwise agreement to [`TOL`]; returns the largest difference.
fn assert_close(what: &str, got: &[f64], want: &[f64]) -> f64 {
    common::assert_close_to("PennyLane", TOL, what, got, want)
}

#[test]
fn matches_pennylane_default_qubit() {
    let fixture = load();
    assert!(!fixture.cases.is_empty(), "fixture has no cases");
    let mut checked_paper = false;
    let (mut worst_ev, mut worst_jac) = (0.0f64, 0.0f64);
    for case in &fixture.cases {
        let (d, l) = (case.qubits, case.layers);
        let n_enc = if case.reupload { l } else { 1 };
        assert_eq!(case.angles.len(), n_enc, "{}: angles blocks", case.name);
        assert_eq!(case.theta.len(), l, "{}: theta layers", case.name);
        let angles: Vec<f64> = case.angles.iter().flatten().copied().collect();
        let theta: Vec<f64> = case.theta.iter().flatten().flatten().copied().collect();
        assert_eq!(angles.len(), n_enc * d, "{}: angles", case.name);
        assert_eq!(theta.len(), l * d * 3, "{}: theta", case.name);

        let mut observables: Vec<Observable> = (0..d).map(Observable::Z).collect();
        observables.push(Observable::ZAll);
        let k = observables.len();
        let mut circuit = Circuit::new(d, l, case.reupload, &observables).unwrap();
        assert_eq!(circuit.num_theta(), theta.len());
        assert_eq!(circuit.num_angles(), angles.len());

        let mut want_ev = case.expval_z.clone();
        want_ev.push(case.expval_zall);
        let mut ev = vec![0.0; k];
        circuit.expectations(&angles, &theta, &mut ev);
        worst_ev = worst_ev.max(assert_close(
            &format!("{}: expectations", case.name),
            &ev,
            &want_ev,
        ));

        for method in [GradMethod::Adjoint, GradMethod::ParameterShift] {
            for (o, obs) in observables.iter().enumerate() {
                let mut weights = vec![0.0; k];
                weights[o] = 1.0;
                let mut gt = vec![f64::NAN; theta.len()];
                let mut ga = vec![f64::NAN; angles.len()];
                let mut ev2 = vec![0.0; k];
                circuit.gradient(
                    &angles, &theta, &weights, method, &mut ev2, &mut gt, &mut ga,
                );
                worst_ev = worst_ev.max(assert_close(
                    &format!("{} {method}: expectations", case.name),
                    &ev2,
                    &want_ev,
                ));
                let (want_t, want_a) = match obs {
                    Observable::Z(i) => (&case.jac_z_theta[*i], &case.jac_z_angles[*i]),
                    Observable::ZAll => (&case.jac_zall_theta, &case.jac_zall_angles),
                };
                let dt = assert_close(
                    &format!("{} {method}: d<{obs:?}>/dtheta", case.name),
                    &gt,
                    want_t,
                );
                let da = assert_close(
                    &format!("{} {method}: d<{obs:?}>/dangles", case.name),
                    &ga,
                    want_a,
                );
                worst_jac = worst_jac.max(dt).max(da);
            }
        }
        checked_paper |= d == 4 && l == 3 && !case.reupload;
    }
    eprintln!(
        "{} cases; worst |ours − PennyLane|: expectations {worst_ev:.1e}, Jacobians {worst_jac:.1e}",
        fixture.cases.len()
    );
    assert!(
        checked_paper,
        "the fixture must include the paper's circuit (4 qubits, 3 layers)"
    );
}
