//! # cpsbench
//!
//! A physics-backed benchmark suite for adaptive control of cyber-physical systems.
//!
//! The pipeline, one module per stage:
//!
//! ```text
//! envs/*.toml ──► plant (rapier2d world) ──► noise (w_t, v_t, faults) ──► observation y_t
//!                      ▲                                                     │
//!                      └──── action u_t ◄── policy (MLP | VQC) ◄─────────────┘
//! episodes ──► train (REINFORCE) ──► eval (M rollouts × σ sweep) ──► matrix ──► report, record
//! ```
//!
//! ```no_run
//! use cpsbench::plant::{Backend, Env};
//! let mut env = Env::open("cartpole", Backend::Rapier).unwrap();
//! let obs = env.reset(0);
//! let step = env.step(1).unwrap();
//! println!("{obs:?} -> {:?} reward {}", step.obs, step.reward);
//! ```

pub mod cli;
pub mod eval;
pub mod io;
pub mod matrix;
pub mod noise;
pub mod plant;
pub mod policy;
pub mod record;
pub mod report;
pub mod results;
pub mod rng;
pub mod rollout;
pub mod train;
