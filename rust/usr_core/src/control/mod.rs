//! The control stack: the gait, the fixed-time toolbox, the observer, the joint controllers and
//! the event trigger.
//!
//! - [`gait`]: Eq. 2, 27, 28, the lateral-undulation gait and the head suppression function
//! - [`fixed_time`]: Lemmas 1-4 (Eq. 4-16), `sig`, `xi`, exponent rules, settling-time bounds
//! - [`observer`]: Eq. 17-21, the fixed-time ESO; a linear ESO; a pass-through
//! - [`controller`]: Eq. 29-36 (proposed), 44-45 (reference 1), 46-48 (reference 2), PD
//! - [`trigger`]: Eq. 39-43, time / static / dynamic event triggering

pub mod controller;
pub mod fixed_time;
pub mod gait;
pub mod observer;
pub mod trigger;
