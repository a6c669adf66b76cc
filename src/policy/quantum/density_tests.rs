//! Checks the density-matrix simulator: noiseless it must be the statevector
//! simulator; its fused channels must be the Kraus sums they replace; its
//! parameter-shift gradients must be the finite differences of its noisy
//! expectations; and noise models must be validated field by field.

use super::complex::{C64, Mat2};
use super::noise::Channel;
use super::*;
use crate::rng::{self, Rng};

fn random_vec(rng: &mut Rng, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..n).map(|_| rng::uniform(rng, lo, hi)).collect()
}

fn all_observables(d: usize) -> Vec<Observable> {
    let mut v: Vec<_> = (0..d).map(Observable::Z).collect();
    v.push(Observable::ZAll);
    v.push(Observable::Z(0));
    v
}

fn noise(p1: f64, p2: f64, gamma: f64, lambda: f64, readout: f64) -> GateNoise {
    GateNoise {
        p1,
        p2,
        gamma,
        lambda,
        readout,
        ..GateNoise::NONE
    }
}

#[test]
fn noiseless_density_matrix_equals_statevector() {
    let mut rng = rng::stream(21, "density-noiseless");
    let (mut worst_ev, mut worst_grad) = (0.0f64, 0.0f64);
    for d in 1..=6 {
        for layers in 1..=3 {
            for reupload in [false, true] {
                let obs = all_observables(d);
                let mut sv = Circuit::new(d, layers, reupload, &obs).unwrap();
                let mut dm =
                    DensityCircuit::new(d, layers, reupload, &obs, GateNoise::NONE).unwrap();
                for _ in 0..2 {
                    let angles = random_vec(&mut rng, sv.num_angles(), -4.0, 4.0);
                    let theta = random_vec(&mut rng, sv.num_theta(), 0.0, std::f64::consts::TAU);
                    let w = random_vec(&mut rng, obs.len(), -1.0, 1.0);
                    let k = obs.len();
                    let (mut e1, mut e2) = (vec![0.0; k], vec![0.0; k]);
                    let (mut gt1, mut ga1) = (vec![0.0; theta.len()], vec![0.0; angles.len()]);
                    let (mut gt2, mut ga2) = (gt1.clone(), ga1.clone());
                    sv.gradient(
                        &angles,
                        &theta,
                        &w,
                        GradMethod::Adjoint,
                        &mut e1,
                        &mut gt1,
                        &mut ga1,
                    );
                    dm.gradient(
                        &angles,
                        &theta,
                        &w,
                        GradMethod::ParameterShift,
                        &mut e2,
                        &mut gt2,
                        &mut ga2,
                    );
                    let (mut e4, mut gt4, mut ga4) = (e2.clone(), gt2.clone(), ga2.clone());
                    dm.gradient(
                        &angles,
                        &theta,
                        &w,
                        GradMethod::Adjoint,
                        &mut e4,
                        &mut gt4,
                        &mut ga4,
                    );
                    assert_eq!(e2, e4, "both methods report the same ⟨O⟩");
                    for (a, b) in gt1.iter().chain(&ga1).zip(gt4.iter().chain(&ga4)) {
                        worst_grad = worst_grad.max((a - b).abs());
                    }
                    let mut e3 = vec![0.0; k];
                    dm.expectations(&angles, &theta, &mut e3);
                    assert_eq!(e2, e3, "gradient and expectations agree on ⟨O⟩");
                    for (a, b) in e1.iter().zip(&e2) {
                        worst_ev = worst_ev.max((a - b).abs());
                    }
                    for (a, b) in gt1.iter().chain(&ga1).zip(gt2.iter().chain(&ga2)) {
                        worst_grad = worst_grad.max((a - b).abs());
                    }
                    assert!(
                        worst_ev < 1e-12,
                        "d{d} L{layers} r{reupload}: {e1:?} vs {e2:?}"
                    );
                    assert!(worst_grad < 1e-12, "d{d} L{layers} r{reupload}: gradient");
                    let p: f64 = dm.probabilities().iter().sum();
                    assert!((p - 1.0).abs() < 1e-12);
                }
            }
        }
    }
    eprintln!(
        "noiseless density vs statevector: worst ⟨O⟩ {worst_ev:.1e}, worst gradient {worst_grad:.1e}"
    );
}

#[test]
fn largest_register_runs_and_matches_statevector() {
    let mut rng = rng::stream(25, "density-d10");
    let d = DENSITY_MAX_QUBITS;
    let obs = all_observables(d);
    let mut sv = Circuit::new(d, 2, true, &obs).unwrap();
    let mut dm = DensityCircuit::new(d, 2, true, &obs, GateNoise::NONE).unwrap();
    let angles = random_vec(&mut rng, sv.num_angles(), -3.0, 3.0);
    let theta = random_vec(&mut rng, sv.num_theta(), 0.0, 6.3);
    let (mut a, mut b) = (vec![0.0; obs.len()], vec![0.0; obs.len()]);
    sv.expectations(&angles, &theta, &mut a);
    dm.expectations(&angles, &theta, &mut b);
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-12, "{x} vs {y}");
    }
}

/// Σ_i K_i B K_i† for a 2×2 block B, written out from the Kraus operators.
fn kraus(ks: &[Mat2], b: &Mat2) -> Mat2 {
    let mut out = Mat2 { m: [C64::ZERO; 4] };
    for k in ks {
        let t = k.mul(b).mul(&k.adjoint());
        for (o, x) in out.m.iter_mut().zip(t.m) {
            *o += x;
        }
    }
    out
}

fn fused(ch: &Channel, b: &Mat2) -> Mat2 {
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

fn diag(a: f64, b: f64) -> Mat2 {
    Mat2 {
        m: [C64::new(a, 0.0), C64::ZERO, C64::ZERO, C64::new(b, 0.0)],
    }
}

fn scaled(m: &Mat2, s: f64) -> Mat2 {
    Mat2 {
        m: m.m.map(|x| x.scale(s)),
    }
}

#[test]
fn fused_channels_equal_pennylane_kraus_sums() {
    let mut rng = rng::stream(22, "density-kraus");
    for _ in 0..50 {
        let v = random_vec(&mut rng, 8, -1.0, 1.0);
        let b = Mat2 {
            m: [0, 2, 4, 6].map(|i| C64::new(v[i], v[i + 1])),
        };
        let [p, g, l] = [0, 1, 2].map(|_| rng::uniform(&mut rng, 0.0, 1.0));
        let depol = [
            scaled(&Mat2::IDENTITY, (1.0 - p).sqrt()),
            scaled(&Mat2::PAULI_X, (p / 3.0).sqrt()),
            scaled(&Mat2::PAULI_Y, (p / 3.0).sqrt()),
            scaled(&Mat2::PAULI_Z, (p / 3.0).sqrt()),
        ];
        let mut k1 = Mat2 { m: [C64::ZERO; 4] };
        k1.m[1] = C64::new(g.sqrt(), 0.0);
        let amp = [diag(1.0, (1.0 - g).sqrt()), k1];
        let phase = [diag(1.0, (1.0 - l).sqrt()), diag(0.0, l.sqrt())];
        let want = kraus(&phase, &kraus(&amp, &kraus(&depol, &b)));
        let n = noise(p, 0.0, g, l, 0.0);
        let got = fused(&n.after_1q(), &b);
        for (x, y) in got.m.iter().zip(want.m) {
            assert!((x.re - y.re).abs() < 1e-14 && (x.im - y.im).abs() < 1e-14);
        }
    }
}

#[test]
fn readout_error_scales_z_products() {
    let mut rng = rng::stream(23, "density-readout");
    let d = 4;
    let obs = all_observables(d);
    let mut clean = DensityCircuit::new(d, 2, true, &obs, GateNoise::NONE).unwrap();
    let r = 0.07;
    let mut noisy = clean.clone();
    noisy.set_noise(noise(0.0, 0.0, 0.0, 0.0, r)).unwrap();
    let angles = random_vec(&mut rng, clean.num_angles(), -3.0, 3.0);
    let theta = random_vec(&mut rng, clean.num_theta(), 0.0, 6.3);
    let (mut a, mut b) = (vec![0.0; obs.len()], vec![0.0; obs.len()]);
    clean.expectations(&angles, &theta, &mut a);
    noisy.expectations(&angles, &theta, &mut b);
    for ((o, a), b) in obs.iter().zip(&a).zip(&b) {
        let support = if *o == Observable::ZAll { d as i32 } else { 1 };
        assert!(
            (b - a * (1.0 - 2.0 * r).powi(support)).abs() < 1e-14,
            "{o:?}"
        );
    }
}

#[test]
fn full_amplitude_damping_resets_every_wire() {
    let obs = all_observables(3);
    let mut c = DensityCircuit::new(3, 2, false, &obs, noise(0.3, 0.2, 1.0, 0.1, 0.0)).unwrap();
    let mut out = vec![0.0; obs.len()];
    c.expectations(&[0.4, -1.0, 2.0], &[0.7; 18], &mut out);
    for v in out {
        assert!((v - 1.0).abs() < 1e-14);
    }
}

#[test]
fn both_gradients_match_finite_differences_under_noise() {
    let mut rng = rng::stream(24, "density-fd");
    let settings = [
        noise(0.01, 0.03, 0.0, 0.0, 0.0),
        noise(0.0, 0.0, 0.05, 0.08, 0.0),
        noise(0.002, 0.02, 0.01, 0.02, 0.03),
        noise(0.2, 0.3, 0.15, 0.25, 0.1),
    ];
    let h = 1e-5;
    let mut worst = 0.0f64;
    for (n, method) in settings
        .iter()
        .flat_map(|n| [(*n, GradMethod::ParameterShift), (*n, GradMethod::Adjoint)])
    {
        for d in 2..=4 {
            for layers in 1..=3 {
                for reupload in [false, true] {
                    let obs = all_observables(d);
                    let mut c = DensityCircuit::new(d, layers, reupload, &obs, n).unwrap();
                    let angles = random_vec(&mut rng, c.num_angles(), -3.0, 3.0);
                    let theta = random_vec(&mut rng, c.num_theta(), 0.0, 6.3);
                    let w = random_vec(&mut rng, obs.len(), -1.0, 1.0);
                    let k = obs.len();
                    let mut ev = vec![0.0; k];
                    let mut gt = vec![f64::NAN; theta.len()];
                    let mut ga = vec![f64::NAN; angles.len()];
                    c.gradient(&angles, &theta, &w, method, &mut ev, &mut gt, &mut ga);
                    let mut hval = |a: &[f64], t: &[f64]| {
                        let mut out = vec![0.0; k];
                        c.expectations(a, t, &mut out);
                        out.iter().zip(&w).map(|(o, w)| o * w).sum::<f64>()
                    };
                    for (x, g, is_theta) in gt
                        .iter()
                        .enumerate()
                        .map(|(i, g)| (i, g, true))
                        .chain(ga.iter().enumerate().map(|(i, g)| (i, g, false)))
                    {
                        let (mut ap, mut tp) = (angles.clone(), theta.clone());
                        let (mut am, mut tm) = (angles.clone(), theta.clone());
                        if is_theta {
                            tp[x] += h;
                            tm[x] -= h;
                        } else {
                            ap[x] += h;
                            am[x] -= h;
                        }
                        let fd = (hval(&ap, &tp) - hval(&am, &tm)) / (2.0 * h);
                        let err = (g - fd).abs();
                        worst = worst.max(err);
                        assert!(
                            err < 1e-8,
                            "{method:?} {n} d{d} L{layers} r{reupload} {x}: {g} vs {fd}"
                        );
                    }
                }
            }
        }
    }
    eprintln!("noisy parameter shift and adjoint vs central FD (h = 1e-5): worst {worst:.1e}");
}

#[test]
fn noise_models_are_validated_by_field() {
    let n: GateNoise = toml::from_str("p2 = 0.01\nreadout = 0.02").unwrap();
    assert_eq!(n, noise(0.0, 0.01, 0.0, 0.0, 0.02));
    let n: GateNoise = toml::from_str("").unwrap();
    assert!(n.is_noiseless());
    let back: GateNoise = toml::from_str(&toml::to_string(&n).unwrap()).unwrap();
    assert_eq!(back, n);
    let e = toml::from_str::<GateNoise>("p3 = 0.1")
        .unwrap_err()
        .to_string();
    assert!(e.contains("p3"), "{e}");
    let e = toml::from_str::<GateNoise>("lambda = 1.5")
        .unwrap_err()
        .to_string();
    assert!(e.contains("`lambda` = 1.5"), "{e}");
    for (field, bad) in [
        ("p1", f64::NAN),
        ("gamma", -0.1),
        ("readout", f64::INFINITY),
    ] {
        let mut n = GateNoise::NONE;
        match field {
            "p1" => n.p1 = bad,
            "gamma" => n.gamma = bad,
            _ => n.readout = bad,
        }
        assert_eq!(n.validate().unwrap_err().field, field);
        let err = DensityCircuit::new(2, 1, false, &[Observable::Z(0)], n).unwrap_err();
        assert!(matches!(err, DensityError::Noise(NoiseError { field: f, .. }) if f == field));
    }
    assert!(matches!(
        DensityCircuit::new(DENSITY_MAX_QUBITS + 1, 1, false, &[], GateNoise::NONE),
        Err(DensityError::Circuit(CircuitError::TooManyQubits { .. }))
    ));
    let mut c = DensityCircuit::new(2, 1, false, &[], GateNoise::NONE).unwrap();
    assert!(c.set_noise(noise(2.0, 0.0, 0.0, 0.0, 0.0)).is_err());
    assert!(
        c.noise().is_noiseless(),
        "a rejected model is not installed"
    );
}

fn thermal(t1_us: f64, t2_us: f64, tg1: f64, tg2: f64) -> GateNoise {
    GateNoise {
        t1_us: Some(t1_us),
        t2_us: Some(t2_us),
        gate_time_1q_ns: Some(tg1),
        gate_time_2q_ns: Some(tg2),
        ..GateNoise::NONE
    }
}

#[test]
fn thermal_relaxation_equals_pennylane_kraus_sums() {
    // PennyLane's ThermalRelaxationError(pe = 0) for T2 ≤ T1: K0 = √pid·I,
    // K1 = √pz·Z, K2 = √pr0·|0⟩⟨0|, K3 = √pr0·|0⟩⟨1|; for T2 > T1 (up to
    // 2·T1) the same map, reached as amplitude then phase damping.
    let mut rng = rng::stream(26, "density-thermal");
    for _ in 0..50 {
        let v = random_vec(&mut rng, 8, -1.0, 1.0);
        let b = Mat2 {
            m: [0, 2, 4, 6].map(|i| C64::new(v[i], v[i + 1])),
        };
        let t1 = rng::uniform(&mut rng, 1.0, 200.0);
        let t2 = rng::uniform(&mut rng, 0.05, 2.0) * t1;
        let tg = rng::uniform(&mut rng, 0.0, 5000.0);
        let (e1, e2) = ((-tg * 1e-3 / t1).exp(), (-tg * 1e-3 / t2).exp());
        let want = if t2 <= t1 {
            let pr0 = 1.0 - e1;
            let pz = e1 * (1.0 - e2 / e1) / 2.0;
            let mut k3 = Mat2 { m: [C64::ZERO; 4] };
            k3.m[1] = C64::new(pr0.sqrt(), 0.0);
            let ks = [
                scaled(&Mat2::IDENTITY, (1.0 - pz - pr0).sqrt()),
                scaled(&Mat2::PAULI_Z, pz.sqrt()),
                diag(pr0.sqrt(), 0.0),
                k3,
            ];
            kraus(&ks, &b)
        } else {
            let g = 1.0 - e1;
            let l = 1.0 - e2 * e2 / e1;
            let mut k1 = Mat2 { m: [C64::ZERO; 4] };
            k1.m[1] = C64::new(g.sqrt(), 0.0);
            let amp = [diag(1.0, (1.0 - g).sqrt()), k1];
            let phase = [diag(1.0, (1.0 - l).sqrt()), diag(0.0, l.sqrt())];
            kraus(&phase, &kraus(&amp, &b))
        };
        let n = thermal(t1, t2, tg, 0.0);
        let got = fused(&n.after_1q(), &b);
        for (x, y) in got.m.iter().zip(want.m) {
            assert!((x.re - y.re).abs() < 1e-14 && (x.im - y.im).abs() < 1e-14);
        }
        // Relaxation comes last, after the other channels of the same gate.
        let mut n2 = n;
        n2.p2 = 0.1;
        n2.gamma = 0.05;
        let want2 =
            Channel::after_gate(0.1, None, &n2).then(&Channel::thermal_relaxation(0.0, t1, t2));
        assert_eq!(n2.after_2q(), want2, "gate time 0: identity relaxation");
    }
}

#[test]
fn thermal_fields_are_validated_by_name() {
    let ok = thermal(100.0, 150.0, 30.0, 80.0);
    assert!(ok.validate().is_ok());
    assert!(!ok.is_noiseless());
    assert!(
        thermal(100.0, 150.0, 0.0, 0.0).is_noiseless(),
        "zero-duration gates do not relax"
    );
    let cases: [(GateNoise, &str, &str); 9] = [
        (thermal(0.0, 1.0, 1.0, 1.0), "t1_us", "> 0"),
        (thermal(f64::NAN, 1.0, 1.0, 1.0), "t1_us", "> 0"),
        (thermal(10.0, f64::INFINITY, 1.0, 1.0), "t2_us", "> 0"),
        (thermal(10.0, 20.5, 1.0, 1.0), "t2_us", "2·t1_us = 20"),
        (thermal(10.0, 5.0, -1.0, 1.0), "gate_time_1q_ns", "≥ 0"),
        (
            GateNoise {
                t2_us: None,
                ..thermal(10.0, 5.0, 1.0, 1.0)
            },
            "t2_us",
            "required when `t1_us`",
        ),
        (
            GateNoise {
                t1_us: None,
                ..thermal(10.0, 5.0, 1.0, 1.0)
            },
            "t1_us",
            "required when `t2_us`",
        ),
        (
            GateNoise {
                gate_time_2q_ns: None,
                ..thermal(10.0, 5.0, 1.0, 1.0)
            },
            "gate_time_2q_ns",
            "required when `t1_us`",
        ),
        (
            GateNoise {
                gate_time_1q_ns: Some(30.0),
                ..GateNoise::NONE
            },
            "gate_time_1q_ns",
            "no effect without `t1_us`",
        ),
    ];
    for (n, field, says) in cases {
        let e = n.validate().unwrap_err();
        assert_eq!(e.field, field, "{n}");
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("`{field}`")) && msg.contains(says),
            "{msg}"
        );
        assert!(DensityCircuit::new(2, 1, false, &[], n).is_err());
    }
    let e = toml::from_str::<GateNoise>(
        "t1_us = 50\nt2_us = 120\ngate_time_1q_ns = 1\ngate_time_2q_ns = 2",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`t2_us` = 120"), "{e}");
}

#[test]
fn thermal_fields_print_and_serialise_only_when_set() {
    let plain = noise(0.001, 0.01, 0.0, 0.0, 0.02);
    assert_eq!(
        plain.to_string(),
        "{p1 = 0.001, p2 = 0.01, gamma = 0, lambda = 0, readout = 0.02}"
    );
    assert!(!toml::to_string(&plain).unwrap().contains("t1_us"));
    let th = GateNoise {
        p1: 0.001,
        ..thermal(144.9, 87.95, 24.0, 84.0)
    };
    assert_eq!(
        th.to_string(),
        "{p1 = 0.001, p2 = 0, gamma = 0, lambda = 0, readout = 0, t1_us = 144.9, t2_us = 87.95, gate_time_1q_ns = 24, gate_time_2q_ns = 84}"
    );
    for n in [plain, th] {
        let back: GateNoise = toml::from_str(&toml::to_string(&n).unwrap()).unwrap();
        assert_eq!(back, n);
        assert_eq!(parse_gate_noise(&n.to_string()).unwrap(), n);
        let json: GateNoise = serde_json::from_str(&serde_json::to_string(&n).unwrap()).unwrap();
        assert_eq!(json, n);
    }
}

#[test]
fn parameter_shift_matches_finite_differences_under_relaxation() {
    let mut rng = rng::stream(27, "density-fd-thermal");
    let n = GateNoise {
        p1: 0.01,
        p2: 0.02,
        readout: 0.03,
        ..thermal(20.0, 30.0, 400.0, 1500.0)
    };
    let h = 1e-5;
    for (d, layers, reupload) in [(2, 2, true), (3, 2, false)] {
        let obs = all_observables(d);
        let mut c = DensityCircuit::new(d, layers, reupload, &obs, n).unwrap();
        let angles = random_vec(&mut rng, c.num_angles(), -3.0, 3.0);
        let theta = random_vec(&mut rng, c.num_theta(), 0.0, 6.3);
        let w = random_vec(&mut rng, obs.len(), -1.0, 1.0);
        let k = obs.len();
        let (mut ev, mut gt, mut ga) = (
            vec![0.0; k],
            vec![0.0; theta.len()],
            vec![0.0; angles.len()],
        );
        c.gradient(
            &angles,
            &theta,
            &w,
            GradMethod::ParameterShift,
            &mut ev,
            &mut gt,
            &mut ga,
        );
        for x in 0..theta.len() {
            let (mut tp, mut tm) = (theta.clone(), theta.clone());
            tp[x] += h;
            tm[x] -= h;
            let mut hv = |t: &[f64]| {
                let mut out = vec![0.0; k];
                c.expectations(&angles, t, &mut out);
                out.iter().zip(&w).map(|(o, w)| o * w).sum::<f64>()
            };
            let fd = (hv(&tp) - hv(&tm)) / (2.0 * h);
            assert!((gt[x] - fd).abs() < 1e-8, "d{d} {x}: {} vs {fd}", gt[x]);
        }
    }
}
