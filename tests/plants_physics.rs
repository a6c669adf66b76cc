//! The physics of every plant beyond CartPole, each checked against what the
//! textbook says it must do (acrobot parity is in `parity_acrobot.rs`):
//!
//! * pendulum — the reference replays Gymnasium's Pendulum-v1 fixture; the
//!   rapier rod conserves energy with zero torque;
//! * double-cartpole — the rapier multibody tracks the Lagrangian equations
//!   (RK4), conserves energy and horizontal momentum with zero force;
//! * ball-beam — on a beam held at a fixed tilt the ball rolls down at
//!   (5/7) g sin α (a solid sphere rolling without slipping);
//! * quadrotor-2d — hover thrust holds it still; one rotor gives τ / I;
//! * mountain-car — the car rests at the valley bottom; released from a
//!   height it never climbs above it and its energy never increases.
//!
//! Every test prints its figure next to the tolerance it asserts.

mod common;
use common::{floats, gym_fixture};

use std::f64::consts::PI;
use std::sync::Arc;

use cpsbench::plant::model::Body;
use cpsbench::plant::rapier::RapierPlant;
use cpsbench::plant::reference::Pendulum;
use cpsbench::plant::spec::{self, PlantSpec};
use cpsbench::plant::{Backend, Dynamics, Env, wrap_angle};
use cpsbench::rng;

fn body<'a>(spec: &'a PlantSpec, name: &str) -> &'a Body {
    spec.model().bodies.iter().find(|b| b.name == name).unwrap()
}

fn mass(spec: &PlantSpec, name: &str) -> f64 {
    body(spec, name).mass
}

fn inertia(spec: &PlantSpec, name: &str) -> f64 {
    body(spec, name).inertia.unwrap()
}

fn random_action(r: &mut rng::Rng, n: usize) -> usize {
    (rng::uniform(r, 0.0, n as f64) as usize).min(n - 1)
}

#[test]
fn all_seven_plants_are_built_in_and_run() {
    let names = spec::available();
    assert!(names.iter().any(|n| n == "cartpole"));
    for p in [
        "acrobot",
        "pendulum",
        "double-cartpole",
        "ball-beam",
        "quadrotor-2d",
        "mountain-car",
    ] {
        assert!(names.iter().any(|n| n == p), "{p} missing from {names:?}");
        let spec = Arc::new(spec::resolve(p).unwrap());
        assert!(spec.card().lines().count() > 20, "{p} has a short card");
        assert!(
            spec.train_defaults().is_some(),
            "{p} has no [defaults.train]"
        );
        let mut backends = vec![Backend::Rapier];
        if spec.model().reference.is_some() {
            backends.push(Backend::Reference);
        }
        for b in backends {
            let mut env = Env::new(spec.clone(), b, &Default::default()).unwrap();
            let mut r = rng::stream(1, "actions");
            for ep in 0..3 {
                let obs = env.reset(ep);
                assert_eq!(obs.len(), spec.obs_dim());
                loop {
                    let st = env.step(random_action(&mut r, spec.num_actions())).unwrap();
                    assert!(!st.diverged, "{p} diverged on {b:?}");
                    assert!(st.obs.iter().all(|v| v.is_finite()));
                    if st.terminated || st.truncated {
                        break;
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------- pendulum

#[test]
fn pendulum_reference_reproduces_gymnasium_trajectories() {
    let fx = gym_fixture("pendulum_v1.json");
    let spec = Arc::new(spec::resolve("pendulum").unwrap());
    // The file's rod is Gymnasium's: θ̈ = 3g/(2l) sin θ + 3u/(ml²) = 15 sin θ + 3u.
    let model = Pendulum::from_spec(&spec).unwrap();
    assert!(
        (model.gravity_coeff - 15.0).abs() < 1e-12,
        "{}",
        model.gravity_coeff
    );
    assert!(
        (model.torque_coeff - 3.0).abs() < 1e-12,
        "{}",
        model.torque_coeff
    );
    let mut env = Env::new(spec.clone(), Backend::Reference, &Default::default()).unwrap();
    let cases = fx["cases"].as_array().unwrap();
    let (mut worst, mut worst_r): (f64, f64) = (0.0, 0.0);
    let (mut steps, mut truncations) = (0, 0);
    for case in cases {
        let name = case["name"].as_str().unwrap();
        env.reset_to(&floats(&case["init_state"]), 0).unwrap();
        let actions = case["actions"].as_array().unwrap();
        for (t, (a, want)) in actions
            .iter()
            .zip(case["steps"].as_array().unwrap())
            .enumerate()
        {
            let a = a.as_u64().unwrap() as usize;
            assert_eq!(
                spec.model().actions[a].levels[0],
                want["torque"].as_f64().unwrap()
            );
            let st = env.step(a).unwrap();
            let exp = floats(&want["state"]);
            // Gymnasium never wraps θ; this plant's θ state is wrapped.
            let e = wrap_angle(env.true_state()[0] - exp[0])
                .abs()
                .max((env.true_state()[1] - exp[1]).abs());
            worst = worst.max(e);
            assert!(
                e < 1e-6,
                "{name} step {t}: {:?} vs {exp:?}",
                env.true_state()
            );
            for (got, exp) in st.obs.iter().zip(floats(&want["obs"])) {
                assert!((*got as f32 - exp as f32).abs() <= 1e-6, "{name} step {t}");
            }
            // Gymnasium computes 0.001 u² in float32 (f32(0.004) = 0.004000000189989805).
            let er = (st.reward - want["reward"].as_f64().unwrap()).abs();
            worst_r = worst_r.max(er);
            assert!(er < 1e-9, "{name} step {t}: reward {}", st.reward);
            assert!(!st.terminated);
            assert_eq!(st.truncated, want["truncated"].as_bool().unwrap());
            truncations += usize::from(st.truncated);
            steps += 1;
        }
    }
    assert!(truncations >= 10, "every case runs to the 200-step limit");
    println!(
        "pendulum reference vs Gymnasium: {} cases, {steps} steps, max |state error| {worst:.2e}, max |reward error| {worst_r:.2e}",
        cases.len()
    );
}

#[test]
fn pendulum_conserves_energy_with_zero_torque() {
    let spec = spec::resolve("pendulum").unwrap();
    // E = ½ I_pivot θ̇² + m g l_c cos θ (θ from upright), from the file's own parameters.
    let (m, i) = (mass(&spec, "rod"), inertia(&spec, "rod"));
    let lc = 0.5;
    let g = -spec.model().gravity[1];
    let i_pivot = i + m * lc * lc;
    let energy = |s: &[f64]| 0.5 * i_pivot * s[1] * s[1] + m * g * lc * s[0].cos();
    // Tolerance: 1% of the swing's energy range 2 m g l_c (10 J).
    let tol = 0.01 * 2.0 * m * g * lc;
    let mut p = RapierPlant::build(&spec).unwrap();
    let none = spec.model().actions[1].levels.clone();
    assert!(none.iter().all(|u| *u == 0.0));
    let mut worst: f64 = 0.0;
    for theta0 in [0.3, 1.5, 2.5, 3.1] {
        Dynamics::reset(&mut p, &[theta0, 0.0]);
        let mut s = [0.0; 2];
        p.state(&mut s);
        let e0 = energy(&s);
        let (mut max_dev, mut first, mut last) = (0.0f64, 0.0, 0.0);
        for t in 0..1000 {
            Dynamics::step(&mut p, &none);
            p.state(&mut s);
            assert!(s[1].abs() < 8.0, "the speed clip must not act in this test");
            let d = energy(&s) - e0;
            max_dev = max_dev.max(d.abs());
            // Drift: mean deviation over the first and last 100 steps.
            if t < 100 {
                first += d / 100.0;
            } else if t >= 900 {
                last += d / 100.0;
            }
        }
        println!(
            "pendulum theta0 = {theta0}: E0 = {e0:.3} J, max |E - E0| over 1000 steps = {max_dev:.3e} J, drift (mean dE last 100 - first 100) = {:.1e} J (tolerance {tol:.2} J)",
            last - first
        );
        assert!(max_dev < tol, "theta0 {theta0}: {max_dev} J");
        assert!((last - first).abs() < 0.1 * tol, "secular drift");
        worst = worst.max(max_dev);
    }
    println!("pendulum worst |E - E0| = {worst:.3e} J");
}

// ---------------------------------------------------------- double-cartpole

/// The cart with two uniform rods in series, from Lagrange's equations, in
/// absolute counter-clockwise angles from upright: y = [x, φ1, φ2, ẋ, φ̇1, φ̇2].
struct DoubleCartPole {
    mc: f64,
    m1: f64,
    m2: f64,
    /// Pivot to centre of each pole, and the lower pole's full length.
    l1: f64,
    l2: f64,
    len1: f64,
    i1: f64,
    i2: f64,
    g: f64,
}

impl DoubleCartPole {
    fn from_spec(spec: &PlantSpec) -> Self {
        DoubleCartPole {
            mc: mass(spec, "cart"),
            m1: mass(spec, "pole1"),
            m2: mass(spec, "pole2"),
            l1: 0.5,
            l2: 0.5,
            len1: 1.0,
            i1: inertia(spec, "pole1"),
            i2: inertia(spec, "pole2"),
            g: -spec.model().gravity[1],
        }
    }

    fn mass_matrix(&self, y: &[f64; 6]) -> [[f64; 3]; 3] {
        let (p1, p2) = (y[1], y[2]);
        let a = self.m1 * self.l1 + self.m2 * self.len1;
        let c12 = self.m2 * self.len1 * self.l2 * (p1 - p2).cos();
        [
            [
                self.mc + self.m1 + self.m2,
                -a * p1.cos(),
                -self.m2 * self.l2 * p2.cos(),
            ],
            [
                -a * p1.cos(),
                self.m1 * self.l1 * self.l1 + self.i1 + self.m2 * self.len1 * self.len1,
                c12,
            ],
            [
                -self.m2 * self.l2 * p2.cos(),
                c12,
                self.m2 * self.l2 * self.l2 + self.i2,
            ],
        ]
    }

    fn derivative(&self, y: [f64; 6], force: f64) -> [f64; 6] {
        let (p1, p2, w1, w2) = (y[1], y[2], y[4], y[5]);
        let a = self.m1 * self.l1 + self.m2 * self.len1;
        let b = self.m2 * self.len1 * self.l2 * (p1 - p2).sin();
        // Coriolis/centrifugal terms and the generalised forces (gravity, cart force).
        let c = [
            a * p1.sin() * w1 * w1 + self.m2 * self.l2 * p2.sin() * w2 * w2,
            b * w2 * w2,
            -b * w1 * w1,
        ];
        let q = [
            force,
            a * self.g * p1.sin(),
            self.m2 * self.l2 * self.g * p2.sin(),
        ];
        let acc = solve3(
            self.mass_matrix(&y),
            [q[0] - c[0], q[1] - c[1], q[2] - c[2]],
        );
        [y[3], y[4], y[5], acc[0], acc[1], acc[2]]
    }

    fn rk4(&self, y: [f64; 6], force: f64, h: f64) -> [f64; 6] {
        let add = |a: [f64; 6], k: [f64; 6], c: f64| std::array::from_fn(|i| a[i] + c * k[i]);
        let k1 = self.derivative(y, force);
        let k2 = self.derivative(add(y, k1, h / 2.0), force);
        let k3 = self.derivative(add(y, k2, h / 2.0), force);
        let k4 = self.derivative(add(y, k3, h), force);
        std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }

    /// (total energy, horizontal momentum).
    fn invariants(&self, y: &[f64; 6]) -> (f64, f64) {
        let m = self.mass_matrix(y);
        let v = [y[3], y[4], y[5]];
        let mut t = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                t += 0.5 * v[i] * m[i][j] * v[j];
            }
        }
        let pot = self.g
            * ((self.m1 * self.l1 + self.m2 * self.len1) * y[1].cos()
                + self.m2 * self.l2 * y[2].cos());
        let px = m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2];
        (t + pot, px)
    }
}

fn solve3(m: [[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(m);
    std::array::from_fn(|k| {
        let mut mk = m;
        for (r, row) in mk.iter_mut().enumerate() {
            row[k] = b[r];
        }
        det(mk) / d
    })
}

/// The plant's state (angles clockwise, θ2 relative) from the ODE's coordinates.
fn dcp_state(y: [f64; 6]) -> Vec<f64> {
    vec![
        y[0],
        y[3],
        -y[1],
        -y[4],
        -(y[2] - y[1]),
        -(y[5] - y[4]),
        -y[2],
        -y[5],
    ]
}

/// The ODE's coordinates from the plant's state (using the joint coordinates).
fn dcp_coords(s: &[f64]) -> [f64; 6] {
    [s[0], -s[2], -(s[2] + s[4]), s[1], -s[3], -(s[3] + s[5])]
}

#[test]
fn double_cartpole_tracks_the_lagrangian_dynamics() {
    let spec = spec::resolve("double-cartpole").unwrap();
    let model = DoubleCartPole::from_spec(&spec);
    let dt = spec.dt();
    let mut p = RapierPlant::build(&spec).unwrap();
    let mut r = rng::stream(7, "double-cartpole-ode");
    let (mut err, mut scale) = ([0.0f64; 6], [0.0f64; 6]);
    let mut s = vec![0.0; spec.state_dim()];
    for _ in 0..12 {
        // The plant's own start distribution: every generalised coordinate in ±0.05.
        let mut y: [f64; 6] = std::array::from_fn(|_| rng::uniform(&mut r, -0.05, 0.05));
        y[2] += y[1];
        y[5] += y[4];
        Dynamics::reset(&mut p, &dcp_state(y));
        // 25 steps (0.5 s): the upright equilibrium is unstable, so any error
        // grows exponentially; by then the poles are near the 12° bound.
        for _ in 0..25 {
            let a = random_action(&mut r, spec.num_actions());
            let f = spec.model().actions[a].levels[0];
            for _ in 0..100 {
                y = model.rk4(y, f, dt / 100.0);
            }
            Dynamics::step(&mut p, &[f]);
            p.state(&mut s);
            // The derived body states agree with the joint coordinates.
            assert!(wrap_angle(s[6] - (s[2] + s[4])).abs() < 1e-5);
            assert!((s[7] - (s[3] + s[5])).abs() < 1e-4);
            let ys = dcp_coords(&s);
            for i in 0..6 {
                err[i] = err[i].max((ys[i] - y[i]).abs());
                scale[i] = scale[i].max(y[i].abs());
            }
        }
    }
    let rel: Vec<f64> = (0..6).map(|i| err[i] / scale[i]).collect();
    println!(
        "double-cartpole rapier ({} substeps) vs Lagrangian RK4, 12 starts x 25 steps, max |error| (x, phi1, phi2, x_dot, phi1_dot, phi2_dot): {:?}",
        spec.model().substeps,
        err.map(|e| format!("{e:.2e}"))
    );
    println!(
        "  relative to the largest |value| reached: {:?}",
        rel.iter().map(|e| format!("{e:.2e}")).collect::<Vec<_>>()
    );
    // Semi-implicit Euler at dt/4 is first order: errors of a few per cent of
    // the motion after 0.5 s of exponential divergence from upright.
    for (i, e) in rel.iter().enumerate() {
        assert!(*e < 0.05, "coordinate {i}: relative error {e}");
    }
}

#[test]
fn double_cartpole_conserves_energy_and_momentum_with_zero_force() {
    let spec = spec::resolve("double-cartpole").unwrap();
    let model = DoubleCartPole::from_spec(&spec);
    let mut p = RapierPlant::build(&spec).unwrap();
    let none = spec.model().actions[1].levels.clone();
    assert!(none.iter().all(|u| *u == 0.0));
    let mut s = vec![0.0; spec.state_dim()];
    // (name, start, steps): the poles hanging and swinging (a regular
    // motion, 20 s), and released near upright until the lower pole passes
    // 45° (the fall the episode's 12° bound cuts short).
    for (name, y0, steps) in [
        (
            "hanging swing",
            [0.0, PI + 0.5, PI - 0.3, 0.0, 0.0, 0.0],
            1000,
        ),
        ("fall from upright", [0.0, 0.1, 0.05, 0.0, 0.0, 0.0], 1000),
    ] {
        Dynamics::reset(&mut p, &dcp_state(y0));
        p.state(&mut s);
        let (e0, p0) = model.invariants(&dcp_coords(&s));
        let (mut de, mut dp, mut n) = (0.0f64, 0.0f64, 0);
        for _ in 0..steps {
            Dynamics::step(&mut p, &none);
            p.state(&mut s);
            let y = dcp_coords(&s);
            if name == "fall from upright" && y[1].abs() > PI / 4.0 {
                break;
            }
            let (e, px) = model.invariants(&y);
            de = de.max((e - e0).abs());
            dp = dp.max((px - p0).abs());
            n += 1;
        }
        // Energy scale: the potential energy range of the poles, 2 g (m1 l1 + m2 (L1 + l2)).
        let range = 2.0 * model.g * (model.m1 * model.l1 + model.m2 * (model.len1 + model.l2));
        println!(
            "double-cartpole {name}: {n} steps, max |E - E0| = {de:.3e} J ({:.2}% of the 2 m g h range {range:.2} J), max |p_x - p_x0| = {dp:.2e} kg m/s",
            100.0 * de / range
        );
        assert!(de < 0.05 * range, "{name}: energy error {de}");
        assert!(dp < 5e-3, "{name}: momentum error {dp}");
    }
}

// ---------------------------------------------------------------- ball-beam

/// The ball-beam plant with the beam fixed at tilt `alpha` (no joint, no
/// motor): same bodies, shapes, masses and friction, ball states only.
fn fixed_beam(alpha: f64) -> PlantSpec {
    let base = spec::resolve("ball-beam").unwrap();
    let mut v: toml::Table = toml::from_str(&base.text).unwrap();
    for b in v["bodies"].as_array_mut().unwrap() {
        let b = b.as_table_mut().unwrap();
        if b["name"].as_str() == Some("beam") {
            b.insert("kind".into(), "fixed".into());
            b.insert("angle".into(), alpha.into());
            b.remove("mass");
        }
    }
    v.remove("joints");
    v.remove("actuators");
    v.remove("defaults");
    // Keep the entries about the ball: states of body "ball", observations of states "ball_*".
    let ball_only = |key: &str, field: &str| -> toml::Value {
        toml::Value::Array(
            v[key]
                .as_array()
                .unwrap()
                .iter()
                .filter(|e| {
                    e.get(field)
                        .and_then(|s| s.as_str())
                        .is_some_and(|s| s == "ball" || s.starts_with("ball_"))
                })
                .cloned()
                .collect(),
        )
    };
    let states = ball_only("state", "body");
    let obs = ball_only("observation", "state");
    v.insert("state".into(), states);
    v.insert("observation".into(), obs);
    v.insert(
        "actions".into(),
        toml::Value::Array(vec![toml::Value::Table(toml::toml! { name = "none" })]),
    );
    v.insert("termination".into(), toml::Value::Array(vec![]));
    // The shipped constraints and levels name states and bodies this variant drops.
    v.remove("constraint");
    v.remove("levels");
    v.insert(
        "reward".into(),
        toml::Value::Table(toml::toml! { kind = "survival" }),
    );
    PlantSpec::parse(&toml::to_string(&v).unwrap(), "<ball-beam, beam fixed>").unwrap()
}

#[test]
fn ball_rolls_down_a_fixed_beam_at_five_sevenths_g_sin_alpha() {
    let spec = spec::resolve("ball-beam").unwrap();
    let g = -spec.model().gravity[1];
    let dt = spec.dt();
    for alpha in [0.05, 0.1, 0.2] {
        let fixed = fixed_beam(alpha);
        assert_eq!(
            fixed.state_names(),
            ["ball_x", "ball_y", "ball_vx", "ball_vy", "ball_omega"]
        );
        let mut p = RapierPlant::build(&fixed).unwrap();
        // Start at rest above the pivot; `rest_on` sets it down on the tilted beam.
        Dynamics::reset(&mut p, &[0.0, 0.3, 0.0, 0.0, 0.0]);
        let mut s = [0.0; 5];
        p.state(&mut s);
        let (c, sn) = (alpha.cos(), alpha.sin());
        let along = |s: &[f64; 5]| s[0] * c + s[1] * sn;
        let normal = |s: &[f64; 5]| -s[0] * sn + s[1] * c;
        // Resting on the beam's top face: ball radius + beam half thickness.
        assert!(
            (normal(&s) - 0.06).abs() < 1e-4,
            "set down at {}",
            normal(&s)
        );
        let s0 = along(&s);
        // Least-squares fit of the distance rolled down-slope, d = ½ a t², over 0.5 s.
        let (mut sff, mut sfd) = (0.0, 0.0);
        for k in 1..=25 {
            Dynamics::step(&mut p, &[]);
            p.state(&mut s);
            let t = k as f64 * dt;
            let f = 0.5 * t * t;
            sff += f * f;
            sfd += f * (s0 - along(&s));
        }
        let a = sfd / sff;
        let expected = 5.0 / 7.0 * g * alpha.sin();
        let rolling = (s[4] * 0.04).abs() / (s[2] * c + s[3] * sn).abs();
        println!(
            "ball-beam alpha = {alpha}: measured a = {a:.4} m/s^2, expected (5/7) g sin(alpha) = {expected:.4} ({:+.2}%, tolerance 2%); omega r / v = {rolling:.3}",
            100.0 * (a / expected - 1.0)
        );
        assert!((a / expected - 1.0).abs() < 0.02);
        // Rolling, not sliding (a sliding ball would accelerate at g sin α, 40% faster).
        assert!((rolling - 1.0).abs() < 0.02);
    }
}

#[test]
fn ball_beam_resets_put_the_ball_on_the_tilted_beam() {
    let spec = Arc::new(spec::resolve("ball-beam").unwrap());
    let mut env = Env::new(spec.clone(), Backend::Rapier, &Default::default()).unwrap();
    for seed in 0..20 {
        env.reset(seed);
        let s = env.true_state();
        let (x, y, alpha) = (s[0], s[1], s[5]);
        let normal = -x * alpha.sin() + y * alpha.cos();
        assert!((normal - 0.06).abs() < 1e-4, "seed {seed}: {s:?}");
        // One step later it is still on the beam, and barely moved.
        env.step(1).unwrap();
        let s2 = env.true_state();
        assert!((s2[1] - y).abs() < 5e-3, "seed {seed}: dropped {s2:?}");
    }
}

// ------------------------------------------------------------ quadrotor-2d

#[test]
fn quadrotor_hovers_and_one_rotor_gives_torque_over_inertia() {
    let spec = spec::resolve("quadrotor-2d").unwrap();
    let (m, i) = (mass(&spec, "quad"), inertia(&spec, "quad"));
    let g = -spec.model().gravity[1];
    let dt = spec.dt();
    let hover = m * g / 2.0;
    let arm = 0.25;
    // The file's bias and levels are symmetric around hover.
    let bias = spec.model().actuators[0].bias;
    let high = bias + spec.model().actions[3].levels[0];
    assert!(((bias + high) / 2.0 - hover).abs() < 1e-12);
    let mut p = RapierPlant::build(&spec).unwrap();
    let mut s = [0.0; 6];
    Dynamics::reset(&mut p, &[0.3, -0.2, 0.0, 0.0, 0.0, 0.0]);
    for _ in 0..500 {
        Dynamics::step(&mut p, &[hover, hover]);
    }
    p.state(&mut s);
    let drift = ((s[0] - 0.3).powi(2) + (s[1] + 0.2).powi(2)).sqrt();
    println!(
        "quadrotor hover thrust for 500 steps (10 s): drift {drift:.2e} m, |v| {:.2e} m/s, |theta| {:.2e} (tolerance 1e-3 m)",
        s[3].hypot(s[4]),
        s[2].abs()
    );
    assert!(drift < 1e-3 && s[2].abs() < 1e-6);
    // One rotor 1 N above hover, the other at hover, from rest: over one step
    // the angular acceleration is τ / I (clockwise for the left rotor) and the
    // vertical one ΔF / m.
    let extra = 1.0;
    for (levels, sign) in [
        ([hover + extra, hover], -1.0),
        ([hover, hover + extra], 1.0),
    ] {
        Dynamics::reset(&mut p, &[0.0; 6]);
        Dynamics::step(&mut p, &levels);
        p.state(&mut s);
        let alpha = s[5] / dt;
        let expected = sign * extra * arm / i;
        let ay = s[4] / dt;
        println!(
            "quadrotor one rotor +{extra} N: angular acceleration {alpha:.4} rad/s^2, expected tau/I = {expected:.4}; vertical {ay:.4} m/s^2, expected {:.4}",
            extra / m
        );
        assert!((alpha / expected - 1.0).abs() < 1e-3);
        assert!((ay - extra / m).abs() < 1e-3 * extra / m);
    }
}

// ------------------------------------------------------------- mountain-car

/// E = m g y + ½ m |v|² + ½ I ω² of the wheel (a disc, I = m r² / 2).
fn car_energy(spec: &PlantSpec, s: &[f64]) -> f64 {
    let m = mass(spec, "car");
    let r = 0.05;
    let g = -spec.model().gravity[1];
    m * g * s[1] + 0.5 * m * (s[2] * s[2] + s[3] * s[3]) + 0.25 * m * r * r * s[4] * s[4]
}

#[test]
fn mountain_car_rests_at_the_valley_bottom() {
    let spec = Arc::new(spec::resolve("mountain-car").unwrap());
    let mut env = Env::new(spec.clone(), Backend::Rapier, &Default::default()).unwrap();
    let bottom = -PI / 6.0;
    env.reset_to(&[bottom, 1.0, 0.0, 0.0, 0.0], 0).unwrap();
    let y0 = env.true_state()[1];
    // Set down on the terrain: its floor is at y = 0.1, the wheel's radius 0.05.
    assert!((y0 - 0.15).abs() < 1e-3, "y0 {y0}");
    let (mut dx, mut v): (f64, f64) = (0.0, 0.0);
    for _ in 0..spec.horizon() {
        env.step(1).unwrap();
        let s = env.true_state();
        dx = dx.max((s[0] - bottom).abs());
        v = v.max(s[2].hypot(s[3]));
    }
    println!(
        "mountain-car at rest at the valley bottom, no push, 200 steps: max |x - x0| = {dx:.2e} m, max speed {v:.2e} m/s (tolerance 5e-3 m, 3e-2 m/s)"
    );
    // The wheel settles into the contact and rocks by about a millimetre
    // around the polyline's bottom vertex; it does not roll away.
    assert!(dx < 5e-3 && v < 3e-2);
}

#[test]
fn mountain_car_released_from_a_height_never_gains_energy() {
    let spec = Arc::new(spec::resolve("mountain-car").unwrap());
    let mut env = Env::new(spec.clone(), Backend::Rapier, &Default::default()).unwrap();
    env.reset_to(&[-1.0, 1.0, 0.0, 0.0, 0.0], 0).unwrap();
    let s0 = env.true_state().to_vec();
    let (y0, e0) = (s0[1], car_energy(&spec, &s0));
    let e_floor = car_energy(&spec, &[0.0, 0.15, 0.0, 0.0, 0.0]);
    let (mut ymax, mut de_max, mut swings) = (f64::MIN, f64::MIN, vec![]);
    let mut prev_vx = 0.0;
    for _ in 0..spec.horizon() {
        env.step(1).unwrap();
        let s = env.true_state();
        ymax = ymax.max(s[1]);
        de_max = de_max.max(car_energy(&spec, s) - e0);
        // A turning point (vx changes sign): record the height reached.
        if prev_vx != 0.0 && s[2].signum() != f64::signum(prev_vx) {
            swings.push(s[1]);
        }
        prev_vx = s[2];
    }
    let e_end = car_energy(&spec, env.true_state());
    println!(
        "mountain-car released at rest from x = -1.0 (y0 = {y0:.4}): highest y afterwards {ymax:.4}, max (E - E0) = {de_max:.2e} J, energy above the floor {:.3} J -> {:.3} J after 200 steps; turning-point heights {:?}",
        e0 - e_floor,
        e_end - e_floor,
        swings.iter().map(|y| format!("{y:.3}")).collect::<Vec<_>>()
    );
    assert!(ymax <= y0 + 1e-3, "climbed above its start: {ymax} > {y0}");
    assert!(de_max <= 0.01 * (e0 - e_floor), "gained energy: {de_max}");
    // It does oscillate: several turning points, each lower than the last.
    assert!(swings.len() >= 4, "turning points {swings:?}");
    for k in 2..swings.len() {
        assert!(
            swings[k] <= swings[k - 2] + 1e-3,
            "swing {k} higher: {swings:?}"
        );
    }
}

// ------------------------------------------------------- format extensions

#[test]
fn rest_on_is_validated_with_the_field_named() {
    let base = spec::resolve("ball-beam").unwrap().text;
    for (bad, needle) in [
        (
            base.replace("rest_on = \"beam\"", "rest_on = \"bem\""),
            "field `rest_on` of body `ball` refers to body `bem`",
        ),
        (
            base.replace("rest_on = \"beam\"", "rest_on = \"ball\""),
            "cannot rest on itself",
        ),
        (
            base.replace(
                "shape = { type = \"cuboid\", half_extents = [0.5, 0.02] }\ncontact = true",
                "shape = { type = \"cuboid\", half_extents = [0.5, 0.02] }",
            ),
            "need `contact = true`",
        ),
    ] {
        assert_ne!(bad, base, "the edit must apply");
        let err = PlantSpec::parse(&bad, "envs/ball-beam.toml").unwrap_err();
        let line = bad.lines().position(|l| l.starts_with("rest_on")).unwrap() + 1;
        assert!(err.to_string().contains(needle), "{err}");
        assert_eq!(err.line, line, "{err}");
    }
    // A jointed body cannot be set down: refused when the world is built.
    let jointed = base.replace("rest_on = \"beam\"\n", "").replace(
        "contact = true\nfriction = 1.0\ncolor = [60, 120, 216]",
        "contact = true\nfriction = 1.0\ncolor = [60, 120, 216]\nrest_on = \"ball\"",
    );
    let spec = PlantSpec::parse(&jointed, "jointed").unwrap();
    let err = RapierPlant::build(&spec).err().unwrap().to_string();
    assert!(err.contains("moved by a joint"), "{err}");
}

#[test]
fn quadratic_bonus_and_terminal_rewards() {
    // ball-beam: r = bonus - (x'Qx + u'Ru) on the state before the step.
    let spec = Arc::new(spec::resolve("ball-beam").unwrap());
    let spec::RewardSpec::Quadratic { q, r, bonus, .. } = &spec.model().reward else {
        panic!("ball-beam has a quadratic reward")
    };
    assert_eq!(*bonus, 1.0);
    let mut env = Env::new(spec.clone(), Backend::Rapier, &Default::default()).unwrap();
    env.reset(3);
    let x = env.true_state().to_vec();
    let st = env.step(2).unwrap();
    let u = env.last_levels()[0];
    let cost: f64 = q.iter().zip(&x).map(|(q, x)| q * x * x).sum::<f64>() + r[0] * u * u;
    assert!((st.reward - (1.0 - cost)).abs() < 1e-12);
    // acrobot: -1 per step, 0 on the terminating step (from a state about to swing up).
    let spec = Arc::new(spec::resolve("acrobot").unwrap());
    let mut env = Env::new(spec, Backend::Reference, &Default::default()).unwrap();
    env.reset_to(&[2.5, 0.0, 0.0, 0.0], 0).unwrap();
    let st = env.step(1).unwrap();
    assert!(st.terminated);
    assert_eq!(st.reward, 0.0);
    env.reset_to(&[0.0, 0.0, 0.0, 0.0], 0).unwrap();
    let st = env.step(1).unwrap();
    assert!(!st.terminated);
    assert_eq!(st.reward, -1.0);
}
