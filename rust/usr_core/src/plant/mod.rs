//! The plant: Eq. 1 (the control-oriented USR model), its tridiagonal kernels, the SIMD lanes
//! that step several robots at once, and the fast transcendental functions.
//!
//! - [`model`]: Eq. 1, the control-oriented USR model, link geometry, validity check
//! - [`lane`]: `f64` and `F64x4` (four robots), one arithmetic code path for both
//! - [`linalg`]: the tridiagonal products and solves Eq. 1 needs (`A D^T`, `D D^T`)
//! - [`fastmath`]: vectorised `exp`, `ln`, `sin_cos` with run-time AVX2 dispatch

pub mod fastmath;
pub mod lane;
pub mod linalg;
pub mod model;
