//! The VQC policy's gradients against central finite differences of its own
//! logits, the two exact gradient methods against each other, and the
//! simulator against expectation values worked out by hand.

use std::f64::consts::{FRAC_PI_2, PI};

use cpsbench::policy::quantum::{Circuit, GradMethod, Observable};
use cpsbench::policy::vqc::{Readout, Vqc, VqcConfig};
use cpsbench::policy::{Inference, Policy};
use cpsbench::rng::{self, Rng};

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Σ_j dlogits_j · logits_j(params), exact readout.
fn objective(p: &mut Vqc, obs: &[f64], dlogits: &[f64]) -> f64 {
    let mut l = vec![0.0; p.num_actions()];
    p.logits(obs, None, &mut l);
    dot(&l, dlogits)
}

#[test]
fn gradients_match_finite_differences_and_each_other() {
    let mut rng = rng::stream(2024, "vqc-gradients");
    let h = 1e-5;
    let mut cases = 0;
    let mut worst_fd = 0.0f64;
    let mut worst_methods = 0.0f64;
    for d in 1..=8 {
        for layers in 1..=4 {
            for readout in [Readout::Z0, Readout::ZAll, Readout::PerAction] {
                for reupload in [false, true] {
                    for input_scaling in [false, true] {
                        let k = match readout {
                            Readout::PerAction => {
                                1 + rng::uniform(&mut rng, 0.0, (2 * d + 1) as f64) as usize
                            }
                            _ => 2,
                        };
                        let cfg = VqcConfig {
                            layers,
                            readout,
                            reupload,
                            input_scaling,
                            kappa: rng::uniform(&mut rng, 0.3, 1.5),
                            ..Default::default()
                        };
                        let s_max: Vec<f64> =
                            (0..d).map(|_| rng::uniform(&mut rng, 0.2, 3.0)).collect();
                        let mut adj = Vqc::new(d, k, &s_max, &cfg, &mut rng).unwrap();
                        // Move scales and output weights away from their initial 1.0.
                        let n_theta = layers * d * 3;
                        for p in &mut adj.params_mut()[n_theta..] {
                            *p = rng::uniform(&mut rng, -2.0, 2.0);
                        }
                        let shift_cfg = VqcConfig {
                            grad: GradMethod::ParameterShift,
                            ..cfg.clone()
                        };
                        let mut shift =
                            Vqc::from_params(d, k, &s_max, &shift_cfg, adj.params().to_vec())
                                .unwrap();
                        // Some components beyond the clipping bound (they still differentiate: θ does not clip).
                        let obs: Vec<f64> = s_max
                            .iter()
                            .map(|m| rng::uniform(&mut rng, -1.3 * m, 1.3 * m))
                            .collect();
                        let dlogits: Vec<f64> =
                            (0..k).map(|_| rng::uniform(&mut rng, -1.0, 1.0)).collect();

                        // backward accumulates into whatever is already there.
                        let offset: Vec<f64> = (0..adj.num_params()).map(|i| i as f64).collect();
                        let mut g_adj = offset.clone();
                        let mut g_shift = offset.clone();
                        adj.backward(&obs, &dlogits, &mut g_adj);
                        shift.backward(&obs, &dlogits, &mut g_shift);
                        for ((a, s), o) in g_adj.iter_mut().zip(&mut g_shift).zip(&offset) {
                            *a -= o;
                            *s -= o;
                        }

                        let name = format!(
                            "d{d} L{layers} {readout} reupload={reupload} scaling={input_scaling} k={k}"
                        );
                        for i in 0..adj.num_params() {
                            let p0 = adj.params()[i];
                            adj.params_mut()[i] = p0 + h;
                            let fp = objective(&mut adj, &obs, &dlogits);
                            adj.params_mut()[i] = p0 - h;
                            let fm = objective(&mut adj, &obs, &dlogits);
                            adj.params_mut()[i] = p0;
                            let fd = (fp - fm) / (2.0 * h);
                            let e_fd = (g_adj[i] - fd).abs();
                            let e_m = (g_adj[i] - g_shift[i]).abs() / g_adj[i].abs().max(1.0);
                            worst_fd = worst_fd.max(e_fd);
                            worst_methods = worst_methods.max(e_m);
                            assert!(
                                e_fd < 1e-7,
                                "{name}: param {i}: adjoint {} vs finite difference {fd}",
                                g_adj[i]
                            );
                            assert!(
                                e_m < 1e-10,
                                "{name}: param {i}: adjoint {} vs parameter shift {}",
                                g_adj[i],
                                g_shift[i]
                            );
                        }
                        cases += 1;
                    }
                }
            }
        }
    }
    assert_eq!(cases, 8 * 4 * 3 * 2 * 2);
    eprintln!(
        "{cases} configurations; worst |adjoint − FD| = {worst_fd:.1e}, worst |adjoint − shift| = {worst_methods:.1e}"
    );
}

#[test]
fn paper_circuit_has_36_parameters() {
    let s_max = [2.4, 3.0, 0.21, 3.0];
    let v = Vqc::new(
        4,
        2,
        &s_max,
        &VqcConfig::default(),
        &mut rng::stream(0, "policy-init"),
    )
    .unwrap();
    assert_eq!(v.num_params(), 36);
    assert_eq!(v.layout().len(), 1);
    assert_eq!(v.layout()[0].shape, vec![3, 4, 3]);
}

// ---------------------------------------------------------------- hand-computed values

fn expvals(d: usize, layers: usize, angles: &[f64], theta: &[f64], obs: &[Observable]) -> Vec<f64> {
    let mut c = Circuit::new(d, layers, false, obs).unwrap();
    let mut out = vec![0.0; obs.len()];
    c.expectations(angles, theta, &mut out);
    out
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-14
}

#[test]
fn one_qubit_rotations() {
    let mut r: Rng = rng::stream(5, "hand");
    for _ in 0..50 {
        let (e, a, b, c) = (
            rng::uniform(&mut r, -PI, PI),
            rng::uniform(&mut r, -PI, PI),
            rng::uniform(&mut r, -PI, PI),
            rng::uniform(&mut r, -PI, PI),
        );
        // RX(e)|0⟩: ⟨Z⟩ = cos e.
        let z = expvals(
            1,
            1,
            &[e],
            &[0.0, 0.0, 0.0],
            &[Observable::Z(0), Observable::ZAll],
        );
        assert!(close(z[0], e.cos()) && close(z[1], e.cos()));
        // RZ(c)·RY(b)·RX(e + a)|0⟩: Bloch vector (0, −sin, cos) rotated about Y, then Z: ⟨Z⟩ = cos(e + a)·cos b.
        let z = expvals(1, 1, &[e], &[a, b, c], &[Observable::Z(0)]);
        assert!(
            close(z[0], (e + a).cos() * b.cos()),
            "{} vs {}",
            z[0],
            (e + a).cos() * b.cos()
        );
        // Two layers without re-uploading on one qubit: RY(b)·RX(a) twice, the encoding only once.
        let z = expvals(
            1,
            2,
            &[e],
            &[0.0, b, 0.0, 0.0, 0.0, 0.0],
            &[Observable::Z(0)],
        );
        assert!(close(z[0], e.cos() * b.cos()));
    }
}

#[test]
fn cnot_ladder_cases() {
    let zero = [0.0; 6];
    // RY(π/2) on wire 0 then CNOT(0,1): the Bell state (|00⟩ + |11⟩)/√2.
    let mut theta = zero;
    theta[1] = FRAC_PI_2;
    let obs = [Observable::Z(0), Observable::Z(1), Observable::ZAll];
    let mut c = Circuit::new(2, 1, false, &obs).unwrap();
    let mut z = [0.0; 3];
    c.expectations(&[0.0, 0.0], &theta, &mut z);
    assert!(
        close(z[0], 0.0) && close(z[1], 0.0) && close(z[2], 1.0),
        "{z:?}"
    );
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let psi = c.final_state(); // PennyLane order: |00⟩, |01⟩, |10⟩, |11⟩
    let want = [(s, 0.0), (0.0, 0.0), (0.0, 0.0), (s, 0.0)];
    for (a, w) in psi.iter().zip(want) {
        assert!(close(a.0, w.0) && close(a.1, w.1), "{psi:?}");
    }

    // RX(a) on wire 0, CNOT(0,1): cos(a/2)|00⟩ − i sin(a/2)|11⟩. Both wires read cos a, their parity 1.
    let a = 0.83;
    let z = expvals(2, 1, &[a, 0.0], &zero, &obs);
    assert!(
        close(z[0], a.cos()) && close(z[1], a.cos()) && close(z[2], 1.0),
        "{z:?}"
    );

    // RX(b) on wire 1 only: the CNOT does nothing (control |0⟩), ⟨Z_1⟩ = cos b, ⟨Z_0⟩ = 1.
    let b = 2.1;
    let z = expvals(2, 1, &[0.0, b], &zero, &obs);
    assert!(
        close(z[0], 1.0) && close(z[1], b.cos()) && close(z[2], b.cos()),
        "{z:?}"
    );

    // RX(π) on wire 0 of three: |100⟩ → ladder → |111⟩. Every Z reads −1, the parity −1.
    let obs3 = [
        Observable::Z(0),
        Observable::Z(1),
        Observable::Z(2),
        Observable::ZAll,
    ];
    let z = expvals(3, 1, &[PI, 0.0, 0.0], &[0.0; 9], &obs3);
    for v in z {
        assert!(close(v, -1.0), "{v}");
    }
    // Product of RX(a_i) on three wires, then the ladder: Z_k after the ladder is
    // Z_0⋯Z_k before it, so ⟨Z_k⟩ = Π_{i≤k} cos a_i and ⟨Z_0Z_1Z_2⟩ = cos a_0 · cos a_2.
    let a = [0.4, 1.3, -2.2];
    let z = expvals(3, 1, &a, &[0.0; 9], &obs3);
    let c: Vec<f64> = a.iter().map(|x| x.cos()).collect();
    let want = [c[0], c[0] * c[1], c[0] * c[1] * c[2], c[0] * c[2]];
    for (v, w) in z.iter().zip(want) {
        assert!(close(*v, w), "{z:?} vs {want:?}");
    }
}

#[test]
fn hand_computed_gradient() {
    // ⟨Z⟩ = cos(e + a)·cos b on one qubit: every partial derivative in closed form.
    let (e, a, b, c) = (0.7, -0.3, 1.1, 0.4);
    let mut circ = Circuit::new(1, 1, false, &[Observable::Z(0)]).unwrap();
    for method in [GradMethod::Adjoint, GradMethod::ParameterShift] {
        let (mut ev, mut gt, mut ga) = ([0.0], [0.0; 3], [0.0]);
        circ.gradient(&[e], &[a, b, c], &[2.0], method, &mut ev, &mut gt, &mut ga);
        assert!(close(ev[0], (e + a).cos() * b.cos()));
        let want = [
            -2.0 * (e + a).sin() * b.cos(),
            -2.0 * (e + a).cos() * b.sin(),
            0.0,
        ];
        for (g, w) in gt.iter().zip(want) {
            assert!(close(*g, w), "{method}: {gt:?} vs {want:?}");
        }
        assert!(close(ga[0], want[0]));
    }
}
