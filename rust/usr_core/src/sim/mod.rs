//! The simulation: the scenario format, one robot's closed-loop step, packs and batches of
//! robots, metrics and records.
//!
//! - [`config`]: the public scenario format with defaults from Tables 3-4 and validation
//! - [`robot`]: one robot's full control step composed from the layers above
//! - [`lockstep`]: packs of four robots stepped together, the plant in struct-of-arrays layout
//! - [`batch`]: K robots stepped in parallel with per-robot random streams
//! - [`metrics`]: per-robot accumulated metrics
//! - [`params`]: the table of the parameters settable per robot at run time (typed access)
//! - [`record`]: time series of one robot (`simulate`)
//! - [`observables`]: the named per-robot quantities exported to Python

pub mod batch;
pub mod config;
pub mod lockstep;
pub mod metrics;
pub mod observables;
pub mod params;
pub mod record;
pub mod robot;
