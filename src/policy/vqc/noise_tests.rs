//! The VQC under hardware noise: the density-matrix path must equal the
//! statevector one when noiseless, its policy gradient (both methods) must be
//! the finite difference of its noisy logits, switching noise must be
//! reversible, and shots must be drawn from the noisy distribution.

use super::*;
use crate::policy::quantum::GradMethod;

fn noisy() -> GateNoise {
    GateNoise {
        p1: 0.004,
        p2: 0.03,
        gamma: 0.01,
        lambda: 0.02,
        readout: 0.05,
        ..GateNoise::NONE
    }
}

fn reupload(grad: GradMethod, noise: GateNoise) -> Vqc {
    let cfg = VqcConfig {
        readout: Readout::PerAction,
        reupload: true,
        input_scaling: true,
        grad,
        gate_noise: noise,
        ..Default::default()
    };
    let mut v = Vqc::new(
        4,
        2,
        &[2.4, 3.0, 0.21, 3.0],
        &cfg,
        &mut rng::stream(3, "vqc-noise"),
    )
    .unwrap();
    // Move the scales and weights off 1 so their gradients are tested too.
    let mut r = rng::stream(4, "vqc-noise-params");
    let n_theta = v.circuit.num_theta();
    for p in &mut v.params[n_theta..] {
        *p = rng::uniform(&mut r, 0.5, 1.5);
    }
    v
}

#[test]
fn noisy_policy_gradient_matches_finite_differences() {
    let obs = [0.3, -0.8, 0.05, 1.1];
    let dlogits = [0.7, -0.4];
    for grad in [GradMethod::Adjoint, GradMethod::ParameterShift] {
        let mut v = reupload(grad, noisy());
        let mut g = vec![0.0; v.num_params()];
        v.backward(&obs, &dlogits, &mut g);
        let h = 1e-6;
        let mut worst = 0.0f64;
        for (i, gi) in g.iter().enumerate() {
            let f = |v: &mut Vqc, x: f64| {
                v.params_mut()[i] = x;
                let mut l = [0.0; 2];
                v.logits(&obs, None, &mut l);
                l[0] * dlogits[0] + l[1] * dlogits[1]
            };
            let x0 = v.params()[i];
            let fd = (f(&mut v, x0 + h) - f(&mut v, x0 - h)) / (2.0 * h);
            f(&mut v, x0);
            worst = worst.max((fd - gi).abs());
        }
        assert!(worst < 1e-8, "{grad:?}: worst |grad − FD| = {worst:e}");
    }
}

#[test]
fn noise_changes_the_policy_and_switching_back_restores_it() {
    let obs = [0.3, -0.8, 0.05, 1.1];
    let mut v = reupload(GradMethod::Adjoint, GateNoise::NONE);
    let (mut exact, mut noisy_l, mut back) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    v.logits(&obs, None, &mut exact);
    v.set_gate_noise(noisy()).unwrap();
    assert_eq!(v.config().gate_noise, noisy());
    v.logits(&obs, None, &mut noisy_l);
    assert!(
        (exact[0] - noisy_l[0]).abs() > 1e-4,
        "{exact:?} vs {noisy_l:?}"
    );
    v.set_gate_noise(GateNoise::NONE).unwrap();
    v.logits(&obs, None, &mut back);
    assert_eq!(
        exact, back,
        "noiseless again is the statevector path, bit for bit"
    );
    assert!(v.mixed.is_none());
    // An invalid model is refused and the old one kept.
    let bad = GateNoise {
        p2: 1.5,
        ..GateNoise::NONE
    };
    assert!(v.set_gate_noise(bad).is_err());
    assert!(v.config().gate_noise.is_noiseless());
}

#[test]
fn noiseless_density_path_equals_statevector() {
    // A model whose rates are all 0 but built through the density simulator
    // directly: the two simulators must agree on the policy's logits.
    let obs = [0.3, -0.8, 0.05, 1.1];
    let mut v = reupload(GradMethod::Adjoint, GateNoise::NONE);
    let mut sv = [0.0; 2];
    v.logits(&obs, None, &mut sv);
    v.mixed =
        Some(DensityCircuit::new(4, 3, true, v.circuit.observables(), GateNoise::NONE).unwrap());
    let mut dm = [0.0; 2];
    v.logits(&obs, None, &mut dm);
    for (a, b) in sv.iter().zip(&dm) {
        assert!((a - b).abs() < 1e-12, "{sv:?} vs {dm:?}");
    }
}

#[test]
fn shots_sample_the_noisy_distribution() {
    let obs = [0.3, -0.8, 0.05, 1.1];
    let mut v = reupload(GradMethod::Adjoint, noisy());
    let mut l = [0.0; 2];
    v.logits(&obs, None, &mut l);
    let exact = v.last_readout().unwrap().to_vec();
    v.set_shots(Some(1)).unwrap();
    let n = 20_000;
    let mut r = rng::stream(11, "shots");
    let mut sum = vec![0.0; exact.len()];
    for _ in 0..n {
        v.logits(&obs, Some(&mut r), &mut l);
        for (s, z) in sum.iter_mut().zip(v.last_readout().unwrap()) {
            assert!(*z == 1.0 || *z == -1.0, "one shot reads ±1, got {z}");
            *s += z;
        }
    }
    for (s, z) in sum.iter().zip(&exact) {
        let mean = s / n as f64;
        // 5 standard errors of a ±1 variable.
        let tol = 5.0 * ((1.0 - z * z) / n as f64).sqrt();
        assert!((mean - z).abs() < tol, "shot mean {mean} vs noisy ⟨Z⟩ {z}");
    }
    assert!(v.set_shots(Some(0)).is_err());
}

#[test]
fn metadata_carries_the_noise_model() {
    let v = reupload(GradMethod::Adjoint, noisy());
    let meta = v.metadata();
    assert_eq!(meta["gate_noise"], noisy().to_string());
    let w = Vqc::from_metadata(&meta, v.params().to_vec()).unwrap();
    assert_eq!(w.config().gate_noise, noisy());
    assert!(w.mixed.is_some());
}
