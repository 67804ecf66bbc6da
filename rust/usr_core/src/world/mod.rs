//! The robot's surroundings and what goes wrong: disturbances and faults.
//!
//! - [`disturbance`]: Table 2, the joint disturbances and the ocean current
//! - [`faults`]: torque saturation and joint failure (the paper's open problems)

pub mod disturbance;
pub mod faults;
