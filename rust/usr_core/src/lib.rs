//! # usr_core
//!
//! Pure-Rust batch simulator of underwater snake robots (USRs) running the fixed-time robust
//! path-following controller of Shi, Liu and Han (2026), "Fixed-Time Robust Path-Following Control
//! for Underwater Snake Robots with Extended State Observer and Event-Triggering Mechanism",
//! J. Mar. Sci. Eng. 14(1), 102. Equation numbers in doc comments are the paper's.
//!
//! Module map (one concept each):
//! - [`model`]: Eq. 1, the control-oriented USR model, link geometry, validity check
//! - [`lane`]: `f64` and `F64x4` (four robots), one arithmetic code path for both
//! - [`linalg`]: the tridiagonal products and solves Eq. 1 needs (`A D^T`, `D D^T`)
//! - [`gait`]: Eq. 2, 27, 28, the lateral-undulation gait and the head suppression function
//! - [`path`]: desired paths and the nearest-point virtual particle
//! - [`guidance`]: Eq. 22-26, integral LOS with variable look-ahead and the heading law
//! - [`fixed_time`]: Lemmas 1-4 (Eq. 4-16), `sig`, `xi`, exponent rules, settling-time bounds
//! - [`observer`]: Eq. 17-21, the fixed-time ESO; a linear ESO; a pass-through
//! - [`controller`]: Eq. 29-36 (proposed), 44-45 (reference 1), 46-48 (reference 2), PD
//! - [`trigger`]: Eq. 39-43, time / static / dynamic event triggering
//! - [`disturbance`]: Table 2
//! - [`faults`]: torque saturation and joint failure (the paper's open problems)
//! - [`config`]: the public scenario format with defaults from Tables 3-4 and validation
//! - [`metrics`]: per-robot accumulated metrics
//! - [`pack`]: four robots stepped together, the plant in struct-of-arrays layout
//! - [`robot`]: one robot's full control step composed from the above
//! - [`batch`]: K robots stepped in parallel with per-robot random streams
//! - [`record`]: time series of one robot (`simulate`)
//! - [`observables`]: the named per-robot quantities exported to Python

pub mod batch;
pub mod config;
pub mod controller;
pub mod disturbance;
pub mod error;
pub mod fastmath;
pub mod faults;
pub mod fixed_time;
pub mod gait;
pub mod guidance;
pub mod lane;
pub mod linalg;
pub mod metrics;
pub mod model;
pub mod observables;
pub mod observer;
pub mod pack;
pub mod path;
pub mod record;
pub mod robot;
pub mod trigger;

pub use error::{Error, Result};
