//! The robot's surroundings and what goes wrong: disturbances and faults.
//!
//! - [`disturbance`]: Table 2, the joint disturbances and the ocean current
//! - [`faults`]: torque saturation and joint failure (the paper's open problems)
//! - [`current`]: a time-varying ocean current (switches with linear ramps)

pub mod current;
pub mod disturbance;
pub mod faults;
