//! Unit tests of the VQC policy: parameter layout, eq. 11 and 16, config
//! validation, serde names, metadata round trip and the readout noise models.

use super::*;
use crate::policy::quantum::GradMethod;

fn paper(cfg: VqcConfig) -> Vqc {
    Vqc::new(
        4,
        2,
        &[2.4, 3.0, 0.21, 3.0],
        &cfg,
        &mut rng::stream(0, "vqc-test"),
    )
    .unwrap()
}

#[test]
fn paper_circuit_has_36_parameters() {
    let v = paper(VqcConfig::default());
    assert_eq!(v.num_params(), 36);
    assert_eq!(
        v.layout(),
        vec![TensorInfo {
            name: "theta".into(),
            shape: vec![3, 4, 3],
            offset: 0
        }]
    );
    assert!(
        v.params()
            .iter()
            .all(|t| (0.0..std::f64::consts::TAU).contains(t))
    );
    assert_eq!(v.kind(), "quantum");
}

#[test]
fn layout_covers_params_exactly() {
    for (input_scaling, reupload, readout) in [
        (true, true, Readout::PerAction),
        (true, false, Readout::Z0),
        (false, true, Readout::PerAction),
    ] {
        let cfg = VqcConfig {
            input_scaling,
            reupload,
            readout,
            ..Default::default()
        };
        let k = if readout == Readout::PerAction { 3 } else { 2 };
        let v = Vqc::new(4, k, &[1.0; 4], &cfg, &mut rng::stream(1, "x")).unwrap();
        let mut end = 0;
        for t in v.layout() {
            assert_eq!(t.offset, end);
            end += t.len();
            if t.name != "theta" {
                assert!(
                    v.params()[t.offset..end].iter().all(|&x| x == 1.0),
                    "{} starts at 1",
                    t.name
                );
            }
        }
        assert_eq!(end, v.num_params());
        let n_enc = if reupload { 3 } else { 1 };
        let want = 36
            + if input_scaling { 4 * n_enc } else { 0 }
            + if readout == Readout::PerAction { 3 } else { 0 };
        assert_eq!(end, want);
    }
}

#[test]
fn logits_follow_eq_11_and_eq_16() {
    // One qubit, L = 1, θ = 0: z = ⟨Z⟩ = cos(s̃) with s̃ = clip(s)·κπ/s_max.
    let cfg = VqcConfig {
        layers: 1,
        kappa: 0.5,
        ..Default::default()
    };
    let mut v = Vqc::from_params(1, 2, &[2.0], &cfg, vec![0.0; 3]).unwrap();
    let mut l = [0.0; 2];
    for (s, angle) in [
        (1.0, 0.25 * std::f64::consts::PI),
        (5.0, 0.5 * std::f64::consts::PI),
        (-0.4, -0.1 * std::f64::consts::PI),
    ] {
        v.logits(&[s], None, &mut l);
        let z = angle.cos();
        assert!(
            (l[1] - z).abs() < 1e-14 && (l[0] + z).abs() < 1e-14,
            "s = {s}"
        );
        assert_eq!(v.last_readout().unwrap(), &[l[1]]);
        let p = crate::policy::probabilities(&mut v, &[s], None);
        assert!((p[1] - 1.0 / (1.0 + (-2.0 * z).exp())).abs() < 1e-14);
    }
}

#[test]
fn two_logit_readouts_need_two_actions() {
    for readout in [Readout::Z0, Readout::ZAll] {
        let cfg = VqcConfig {
            readout,
            ..Default::default()
        };
        let err = Vqc::new(3, 3, &[1.0; 3], &cfg, &mut rng::stream(0, "x")).unwrap_err();
        assert!(err.to_string().contains("per-action"), "{err}");
    }
    let cfg = VqcConfig {
        readout: Readout::PerAction,
        ..Default::default()
    };
    let v = Vqc::new(3, 5, &[1.0; 3], &cfg, &mut rng::stream(0, "x")).unwrap();
    assert_eq!(
        v.observables(),
        &[
            Observable::Z(0),
            Observable::Z(1),
            Observable::Z(2),
            Observable::Z(0),
            Observable::Z(1)
        ]
    );
}

#[test]
fn rejects_bad_configs() {
    let mut r = rng::stream(0, "x");
    let ok = VqcConfig::default();
    assert!(Vqc::new(2, 2, &[1.0], &ok, &mut r).is_err());
    assert!(Vqc::new(2, 2, &[1.0, 0.0], &ok, &mut r).is_err());
    assert!(Vqc::new(0, 2, &[], &ok, &mut r).is_err());
    for bad in [
        VqcConfig {
            layers: 0,
            ..ok.clone()
        },
        VqcConfig {
            shots: Some(0),
            ..ok.clone()
        },
        VqcConfig {
            kappa: 0.0,
            ..ok.clone()
        },
    ] {
        assert!(Vqc::new(2, 2, &[1.0; 2], &bad, &mut r).is_err(), "{bad:?}");
    }
    assert!(Vqc::from_params(2, 2, &[1.0; 2], &ok, vec![0.0; 17]).is_err());
}

#[test]
fn serde_names_and_defaults() {
    assert_eq!(serde_json::to_string(&Readout::Z0).unwrap(), "\"z0\"");
    assert_eq!(serde_json::to_string(&Readout::ZAll).unwrap(), "\"z-all\"");
    assert_eq!(
        serde_json::to_string(&Readout::PerAction).unwrap(),
        "\"per-action\""
    );
    for r in [Readout::Z0, Readout::ZAll, Readout::PerAction] {
        assert_eq!(r.as_str().parse::<Readout>().unwrap(), r);
    }
    let cfg: VqcConfig =
        serde_json::from_str(r#"{"readout": "z-all", "grad": "parameter-shift"}"#).unwrap();
    assert_eq!(
        cfg,
        VqcConfig {
            readout: Readout::ZAll,
            grad: GradMethod::ParameterShift,
            ..Default::default()
        }
    );
}

#[test]
fn metadata_round_trips() {
    let cfg = VqcConfig {
        readout: Readout::PerAction,
        reupload: true,
        input_scaling: true,
        kappa: 0.7,
        shot_noise: 0.05,
        shots: Some(100),
        grad: GradMethod::ParameterShift,
        layers: 2,
        gate_noise: Default::default(),
    };
    let mut v = Vqc::new(3, 3, &[1.0, 2.0, 0.5], &cfg, &mut rng::stream(4, "m")).unwrap();
    let meta = v.metadata();
    assert_eq!(meta["readout"], "per-action");
    assert_eq!(meta["s_max"], "[1.0,2.0,0.5]");
    assert_eq!(meta["shots"], "100");
    let mut w = Vqc::from_metadata(&meta, v.params().to_vec()).unwrap();
    assert_eq!(w.config(), &cfg);
    let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
    v.logits(&[0.3, -1.0, 0.2], None, &mut a);
    w.logits(&[0.3, -1.0, 0.2], None, &mut b);
    assert_eq!(a, b);
}

#[test]
fn noise_models() {
    let obs = [0.4, -0.2, 0.05, 0.9];
    let mut exact = paper(VqcConfig::default());
    let mut l = [0.0; 2];
    exact.logits(&obs, None, &mut l);
    let z = l[1];

    // Configured noise is only applied when a stream is given.
    let mut shots = paper(VqcConfig {
        shots: Some(50),
        ..Default::default()
    });
    shots.logits(&obs, None, &mut l);
    assert_eq!(l[1], z);
    let mut r = rng::stream(9, "shots");
    let mut mean = 0.0;
    let draws = 4000;
    for _ in 0..draws {
        shots.logits(&obs, Some(&mut r), &mut l);
        let zt = shots.last_readout().unwrap()[0];
        assert_eq!(l[1], zt);
        let ones = (zt + 1.0) * 25.0;
        assert!(
            (ones - ones.round()).abs() < 1e-9 && (0.0..=50.0).contains(&ones),
            "{zt}"
        );
        mean += zt / draws as f64;
    }
    // Unbiased: std of the mean is ≤ 1/sqrt(50·4000) ≈ 0.0022.
    assert!((mean - z).abs() < 0.01, "{mean} vs {z}");

    let mut gauss = paper(VqcConfig {
        shot_noise: 0.1,
        ..Default::default()
    });
    let (mut m1, mut m2) = (0.0, 0.0);
    for _ in 0..draws {
        gauss.logits(&obs, Some(&mut r), &mut l);
        let e = l[1] - z;
        m1 += e / draws as f64;
        m2 += e * e / draws as f64;
    }
    assert!(
        m1.abs() < 0.01 && (m2.sqrt() - 0.1).abs() < 0.01,
        "{m1} {m2}"
    );

    // Same seed, same draws; backward ignores noise and leaves the readout alone.
    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
    gauss.logits(&obs, Some(&mut rng::stream(1, "n")), &mut a);
    let before = gauss.last_readout().unwrap().to_vec();
    gauss.logits(&obs, Some(&mut rng::stream(1, "n")), &mut b);
    assert_eq!(a, b);
    let mut g1 = vec![0.0; 36];
    let mut g2 = vec![0.0; 36];
    gauss.backward(&obs, &[0.3, -0.7], &mut g1);
    exact.backward(&obs, &[0.3, -0.7], &mut g2);
    assert_eq!(g1, g2);
    assert_eq!(gauss.last_readout().unwrap(), &before[..]);
}

/// The update's gradient resumed from the states the acting forward saved is
/// bit-for-bit the gradient that reruns the forward pass, for both gradient
/// methods, with and without re-uploading and input scaling, with readout
/// noise drawn while acting; under gate noise nothing is cached.
#[test]
fn cached_states_give_the_recomputed_gradient_bit_for_bit() {
    let mut r = rng::stream(4, "vqc-cache");
    for grad in [GradMethod::Adjoint, GradMethod::ParameterShift] {
        for (reupload, input_scaling, readout, k) in [
            (false, false, Readout::Z0, 2),
            (true, true, Readout::PerAction, 3),
        ] {
            let cfg = VqcConfig {
                reupload,
                input_scaling,
                readout,
                grad,
                shot_noise: 0.05,
                ..Default::default()
            };
            let mut v = Vqc::new(4, k, &[2.4, 3.0, 0.21, 3.0], &cfg, &mut r).unwrap();
            assert_eq!(v.cache_len(), 2 * 3 * 16);
            for _ in 0..5 {
                let obs: Vec<f64> = (0..4).map(|_| rng::uniform(&mut r, -2.0, 2.0)).collect();
                let dl: Vec<f64> = (0..k).map(|_| rng::uniform(&mut r, -1.0, 1.0)).collect();
                let (mut logits, mut cache) = (vec![0.0; k], vec![f64::NAN; v.cache_len()]);
                let mut noise = rng::stream(1, "readout");
                v.logits_cached(&obs, Some(&mut noise), &mut logits, &mut cache);
                // Another observation in between, as the next step of an episode.
                v.logits(&[0.3, -0.1, 0.05, 1.0], None, &mut logits);
                let (mut cached, mut fresh) =
                    (vec![0.0; v.num_params()], vec![0.0; v.num_params()]);
                v.backward_cached(&obs, &cache, &dl, &mut cached);
                v.backward(&obs, &dl, &mut fresh);
                let bits = |g: &[f64]| g.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&cached), bits(&fresh), "{grad:?} reupload {reupload}");
            }
        }
    }
    let noisy = VqcConfig {
        gate_noise: GateNoise {
            p1: 0.01,
            ..GateNoise::NONE
        },
        ..Default::default()
    };
    assert_eq!(paper(noisy).cache_len(), 0);
}
