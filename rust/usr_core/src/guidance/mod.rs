//! Guidance: the desired paths and the LOS law that turns the path into a heading reference.
//!
//! - [`path`]: desired paths and the nearest-point virtual particle
//! - [`los`]: Eq. 22-26, integral LOS with variable look-ahead and the heading law

pub mod los;
pub mod path;
