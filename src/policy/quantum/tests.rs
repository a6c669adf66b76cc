//! Checks the fused, folded simulator against a deliberately naive one: every
//! gate applied separately to a dense state in PennyLane's bit order (wire 0 =
//! most significant bit), CNOTs as explicit swaps, no caching, and gradients by
//! re-simulating the shifted circuits from scratch.

use super::*;
use crate::rng::{self, Rng};

#[derive(Clone, Copy)]
struct Cx {
    re: f64,
    im: f64,
}

fn cmul(a: Cx, b: Cx) -> Cx {
    Cx {
        re: a.re * b.re - a.im * b.im,
        im: a.re * b.im + a.im * b.re,
    }
}

fn cadd(a: Cx, b: Cx) -> Cx {
    Cx {
        re: a.re + b.re,
        im: a.im + b.im,
    }
}

fn rot(axis: usize, t: f64) -> [[Cx; 2]; 2] {
    let (c, s) = ((t / 2.0).cos(), (t / 2.0).sin());
    let r = |re, im| Cx { re, im };
    match axis {
        0 => [[r(c, 0.0), r(0.0, -s)], [r(0.0, -s), r(c, 0.0)]],
        1 => [[r(c, 0.0), r(-s, 0.0)], [r(s, 0.0), r(c, 0.0)]],
        _ => [[r(c, -s), r(0.0, 0.0)], [r(0.0, 0.0), r(c, s)]],
    }
}

struct Naive {
    d: usize,
    psi: Vec<Cx>,
}

impl Naive {
    fn bit(&self, j: usize, wire: usize) -> usize {
        (j >> (self.d - 1 - wire)) & 1
    }
    fn gate(&mut self, wire: usize, u: [[Cx; 2]; 2]) {
        let old = self.psi.clone();
        let m = 1 << (self.d - 1 - wire);
        for (j, out) in self.psi.iter_mut().enumerate() {
            let b = usize::from(j & m != 0);
            let (j0, j1) = (j & !m, j | m);
            *out = cadd(cmul(u[b][0], old[j0]), cmul(u[b][1], old[j1]));
        }
    }
    fn cnot(&mut self, c: usize, t: usize) {
        let old = self.psi.clone();
        let (mc, mt) = (1 << (self.d - 1 - c), 1 << (self.d - 1 - t));
        for (j, out) in self.psi.iter_mut().enumerate() {
            *out = old[if j & mc != 0 { j ^ mt } else { j }];
        }
    }
}

fn naive_run(d: usize, layers: usize, reupload: bool, angles: &[f64], theta: &[f64]) -> Naive {
    let mut s = Naive {
        d,
        psi: vec![Cx { re: 0.0, im: 0.0 }; 1 << d],
    };
    s.psi[0] = Cx { re: 1.0, im: 0.0 };
    for l in 0..layers {
        if reupload || l == 0 {
            let k = if reupload { l } else { 0 };
            for i in 0..d {
                s.gate(i, rot(0, angles[k * d + i]));
            }
        }
        for i in 0..d {
            for g in 0..3 {
                s.gate(i, rot(g, theta[(l * d + i) * 3 + g]));
            }
        }
        for i in 0..d.saturating_sub(1) {
            s.cnot(i, i + 1);
        }
    }
    s
}

fn naive_expval(s: &Naive, o: Observable) -> f64 {
    let mut e = 0.0;
    for (j, a) in s.psi.iter().enumerate() {
        let parity = match o {
            Observable::Z(w) => s.bit(j, w),
            Observable::ZAll => (0..s.d).map(|w| s.bit(j, w)).sum::<usize>() & 1,
        };
        let sign = if parity == 1 { -1.0 } else { 1.0 };
        e += sign * (a.re * a.re + a.im * a.im);
    }
    e
}

fn naive_h(
    d: usize,
    l: usize,
    r: bool,
    a: &[f64],
    t: &[f64],
    obs: &[Observable],
    w: &[f64],
) -> f64 {
    let s = naive_run(d, l, r, a, t);
    obs.iter()
        .zip(w)
        .map(|(o, w)| w * naive_expval(&s, *o))
        .sum()
}

fn random_vec(rng: &mut Rng, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..n).map(|_| rng::uniform(rng, lo, hi)).collect()
}

/// ∂f/∂x_i for every i by the parameter-shift rule (exact for these gates):
/// ½·(f(x + π/2·e_i) − f(x − π/2·e_i)).
fn shift_rule(x: &[f64], f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
    let shift = std::f64::consts::FRAC_PI_2;
    (0..x.len())
        .map(|i| {
            let (mut p, mut m) = (x.to_vec(), x.to_vec());
            p[i] += shift;
            m[i] -= shift;
            0.5 * (f(&p) - f(&m))
        })
        .collect()
}

fn all_observables(d: usize) -> Vec<Observable> {
    let mut v: Vec<_> = (0..d).map(Observable::Z).collect();
    v.push(Observable::ZAll);
    v.push(Observable::Z(0)); // a duplicate must read the same value
    v
}

#[test]
fn matches_naive_simulator_values_and_gradients() {
    let mut rng = rng::stream(11, "quantum-naive");
    for d in 1..=6 {
        for layers in 1..=4 {
            for reupload in [false, true] {
                let obs = all_observables(d);
                let mut c = Circuit::new(d, layers, reupload, &obs).unwrap();
                let angles = random_vec(&mut rng, c.num_angles(), -4.0, 4.0);
                let theta = random_vec(&mut rng, c.num_theta(), 0.0, std::f64::consts::TAU);
                let mut ev = vec![0.0; obs.len()];
                c.expectations(&angles, &theta, &mut ev);
                let reference = naive_run(d, layers, reupload, &angles, &theta);
                for (o, e) in obs.iter().zip(&ev) {
                    let want = naive_expval(&reference, *o);
                    assert!(
                        (e - want).abs() < 1e-12,
                        "d{d} L{layers} {o:?}: {e} vs {want}"
                    );
                }
                for ((re, im), a) in c.final_state().iter().zip(&reference.psi) {
                    assert!((re - a.re).abs() < 1e-12 && (im - a.im).abs() < 1e-12);
                }

                let w = random_vec(&mut rng, obs.len(), -1.0, 1.0);
                let h = |a: &[f64], t: &[f64]| naive_h(d, layers, reupload, a, t, &obs, &w);
                let want_t = shift_rule(&theta, |t| h(&angles, t));
                let want_a = shift_rule(&angles, |a| h(a, &theta));
                for method in [GradMethod::Adjoint, GradMethod::ParameterShift] {
                    let mut gt = vec![f64::NAN; theta.len()];
                    let mut ga = vec![f64::NAN; angles.len()];
                    let mut ev2 = vec![0.0; obs.len()];
                    c.gradient(&angles, &theta, &w, method, &mut ev2, &mut gt, &mut ga);
                    assert_eq!(ev, ev2);
                    for (i, (g, want)) in gt.iter().zip(&want_t).enumerate() {
                        assert!(
                            (g - want).abs() < 1e-12,
                            "{method} d{d} L{layers} theta[{i}]: {g} vs {want}"
                        );
                    }
                    for (i, (g, want)) in ga.iter().zip(&want_a).enumerate() {
                        assert!(
                            (g - want).abs() < 1e-12,
                            "{method} d{d} L{layers} angles[{i}]: {g} vs {want}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn cache_follows_theta_and_angles() {
    let obs = [Observable::Z(0), Observable::ZAll];
    let mut c = Circuit::new(3, 2, false, &obs).unwrap();
    let mut rng = rng::stream(3, "cache");
    let mut out = [0.0; 2];
    for _ in 0..20 {
        let angles = random_vec(&mut rng, 3, -3.0, 3.0);
        let mut theta = random_vec(&mut rng, 18, 0.0, 6.0);
        for _ in 0..3 {
            c.expectations(&angles, &theta, &mut out);
            let s = naive_run(3, 2, false, &angles, &theta);
            assert!((out[0] - naive_expval(&s, obs[0])).abs() < 1e-12);
            assert!((out[1] - naive_expval(&s, obs[1])).abs() < 1e-12);
            theta[7] += 0.1; // in-place optimiser step on one entry
        }
    }
}

#[test]
fn rejects_bad_shapes() {
    assert_eq!(
        Circuit::new(0, 1, false, &[]).unwrap_err(),
        CircuitError::NoQubits
    );
    assert_eq!(
        Circuit::new(2, 0, false, &[]).unwrap_err(),
        CircuitError::NoLayers
    );
    assert!(matches!(
        Circuit::new(2, 1, false, &[Observable::Z(2)]),
        Err(CircuitError::ObservableOutOfRange {
            qubit: 2,
            qubits: 2
        })
    ));
    assert!(Circuit::new(MAX_QUBITS + 1, 1, false, &[]).is_err());
}

#[test]
fn grad_method_names() {
    for m in [GradMethod::Adjoint, GradMethod::ParameterShift] {
        let json = serde_json::to_string(&m).unwrap();
        assert_eq!(json, format!("\"{m}\""));
        assert_eq!(m.as_str().parse::<GradMethod>().unwrap(), m);
    }
    assert_eq!(GradMethod::default(), GradMethod::Adjoint);
    assert!("shift".parse::<GradMethod>().is_err());
}

#[test]
fn simd_and_portable_kernels_agree_bit_for_bit() {
    let mut rng = rng::stream(12, "simd");
    for d in [1, 3, 4, 7, 9] {
        let obs = all_observables(d);
        let mut fast = Circuit::new(d, 3, true, &obs).unwrap();
        let mut portable = fast.clone();
        portable.force_portable();
        let angles = random_vec(&mut rng, fast.num_angles(), -3.0, 3.0);
        let theta = random_vec(&mut rng, fast.num_theta(), 0.0, 6.3);
        let w = random_vec(&mut rng, obs.len(), -1.0, 1.0);
        for method in [GradMethod::Adjoint, GradMethod::ParameterShift] {
            let mut out = Vec::new();
            for c in [&mut fast, &mut portable] {
                let (mut ev, mut gt, mut ga) = (
                    vec![0.0; obs.len()],
                    vec![0.0; theta.len()],
                    vec![0.0; angles.len()],
                );
                c.gradient(&angles, &theta, &w, method, &mut ev, &mut gt, &mut ga);
                out.push((ev, gt, ga));
            }
            assert_eq!(out[0], out[1], "d{d} {method}");
        }
    }
}
