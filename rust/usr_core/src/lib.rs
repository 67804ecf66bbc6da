//! # usr_core
//!
//! Pure-Rust batch simulator of underwater snake robots (USRs) running the fixed-time robust
//! path-following controller of Shi, Liu and Han (2026), "Fixed-Time Robust Path-Following Control
//! for Underwater Snake Robots with Extended State Observer and Event-Triggering Mechanism",
//! J. Mar. Sci. Eng. 14(1), 102. Equation numbers in doc comments are the paper's.
//!
//! Modules, grouped by layer (a folder each):
//! - [`plant`]: Eq. 1 (`model`), its tridiagonal kernels (`linalg`), SIMD lanes (`lane`),
//!   fast math (`fastmath`)
//! - [`control`]: the gait (Eq. 2, 27, 28), Lemmas 1-4 (`fixed_time`), the observer
//!   (Eq. 17-21), the joint controllers (Eq. 29-36, 44-48, PD), event triggering (Eq. 39-43)
//! - [`guidance`]: desired paths (`path`) and integral LOS guidance (`los`, Eq. 22-26)
//! - [`world`]: disturbances (Table 2) and faults
//! - [`sim`]: the scenario format (`config`), one robot's step (`robot`), packs (`lockstep`),
//!   batches (`batch`), metrics, records and observables
//! - [`env`]: the vector environment's step (actions, observation, rewards, episodes)
//! - [`error`]: the one error type

pub mod control;
pub mod env;
pub mod error;
pub mod guidance;
pub mod plant;
pub mod sim;
pub mod world;

pub use error::{Error, Result};
