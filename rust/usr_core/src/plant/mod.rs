//! The plant: Eq. 1 (the control-oriented USR model), its tridiagonal kernels, the SIMD lane
//! types that step several robots at once, the run-time choice among them, and the fast
//! transcendental functions.
//!
//! - [`model`]: Eq. 1, the control-oriented USR model, link geometry, validity check
//! - [`simd`]: the lane types (one robot, packs of 4 and 8; unfused or fused multiply-add), one
//!   arithmetic code path for all
//! - [`dispatch`]: the SIMD paths (`portable`, `avx2`, `avx2x8`, `avx512`), their detection and
//!   pinning (`USR_GYM_SIMD`)
//! - [`linalg`]: the tridiagonal products and solves Eq. 1 needs (`A D^T`, `D D^T`)
//! - [`fastmath`]: vectorised `exp`, `ln`, `sin_cos` with run-time AVX2 dispatch

pub mod dispatch;
pub mod fastmath;
pub mod linalg;
pub mod model;
pub mod simd;
