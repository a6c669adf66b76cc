//! # cpsbench
//!
//! A physics-backed benchmark suite for adaptive control of cyber-physical systems.
//!
//! The pipeline, one module per stage:
//!
//! ```text
//! envs/*.toml ──► plant::spec (schema, validation) ──► resolved plant model
//!                     ──► plant (rapier2d world | closed-form reference), process noise w_t
//! actuator channel (dropout, saturation) ◄── action u_t ◄── episode::Actor (MLP | VQC | controller)
//! sensor channel (v_t, σ, quantisation, delay, dropout) ──► observation y_t ──► episode::Actor
//! episode::run_episode: env + actor + observers (trainer buffer, recorder, CSV dump)
//! train (REINFORCE; config resolved with provenance) ──► eval (M rollouts × σ) ──► matrix ──► report, record
//! ```
//!
//! - [`plant`]: plant files, the backends and the Gymnasium-style [`plant::Env`];
//! - [`noise`]: the paper's eq. (1) noise and the CPS faults, as sensor and actuator channels;
//! - [`episode`]: the one episode loop, [`episode::Actor`] and [`episode::Observer`];
//! - [`policy`]: the [`policy::Policy`] trait, the MLP and the VQC on our statevector simulator;
//! - [`train`]: REINFORCE, its [`train::TrainConfig`] and the layered config resolver;
//! - [`vector`]: a batch of envs stepped in lock-step across threads (the Python vector env);
//! - [`control`]: classical controllers (LQR) that run wherever a policy does;
//! - [`eval`]: the evaluation protocol; [`matrix`]: benchmark matrices; [`report`]: tables
//!   and plots; [`record`]: Rerun recordings.
//!
//! The command line is not part of the library: the `cpsbench` binary maps its
//! flags onto these types, and library errors name config fields (`lr`, `sigma`).
//!
//! ```no_run
//! use cpsbench::episode::{NoObserver, RandomActor, Start, run_episode};
//! use cpsbench::plant::{Backend, Env};
//!
//! let mut env = Env::open("cartpole", Backend::Rapier).unwrap();
//! let mut actor = RandomActor::new(cpsbench::rng::stream(0, "random-policy"), env.num_actions());
//! let ep = run_episode(&mut env, &mut actor, Start::Seed(0), &mut NoObserver).unwrap();
//! println!("return {} after {} steps", ep.ret, ep.length);
//! ```

/// A hash of the sources that compute results (`src/`, `envs/`, `Cargo.lock`)
/// at build time. A matrix cell records it in `done.json`; a cell computed by
/// another build is recomputed on resume and refused by `merge`, since a code
/// change can change every number while the matrix file stays the same.
pub const BUILD_ID: &str = env!("CPSBENCH_BUILD_ID");

pub mod control;
pub mod cost;
pub mod episode;
pub mod eval;
pub mod io;
pub mod matrix;
pub mod names;
pub mod noise;
pub mod plant;
pub mod policy;
pub mod protocol;
pub mod record;
pub mod render;
pub mod report;
pub mod results;
pub mod rng;
pub mod train;
pub mod vector;
