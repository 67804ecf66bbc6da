//! One arithmetic code path for one robot and for a pack of robots, at every vector width.
//!
//! The batch steps its robots in packs (struct-of-arrays across robots: component `j` of the
//! plant state of a pack's robots is one pack value, see [`crate::sim::lockstep`]). The model's
//! right-hand side and RK4 step ([`crate::plant::model`]) and the tridiagonal kernels
//! ([`crate::plant::linalg`]) are written once, generic over [`Real`], and instantiated for one
//! robot and for packs of [`Real::LANES`] robots:
//!
//! | type | lanes | `mul_add` | used by the path ([`crate::plant::dispatch`]) |
//! |---|---|---|---|
//! | `f64` | 1 | `a * b + c`, two roundings | `portable` (a robot stepped alone) |
//! | [`F64x4`] | 4 | `a * b + c`, two roundings | `portable` (packs) |
//! | [`F64x1Fma`] | 1 | fused, one rounding | `avx2`, `avx2x8`, `avx512` (a robot alone) |
//! | [`F64x4Fma`] | 4 | fused | `avx2` (packs) |
//! | [`F64x8Fma`] | 8 | fused | `avx2x8`, `avx512` (packs) |
//!
//! Every operation is lane-wise IEEE arithmetic, so lane `l` of a pack step performs exactly
//! the operations, in exactly the order, of the one-robot step of robot `l` of the same family
//! (the unfused or the fused one): a robot's bits are the same whether it is stepped alone or
//! in a pack of any width (tested), hence for any batch size and thread count. The unfused
//! family is the arithmetic of usr_core 0.2.0 (its bits are checked against trajectories
//! recorded from it); the fused family differs from it by rounding only. `f64::mul_add` is
//! correctly rounded wherever it runs (a hardware FMA inside the `fma` kernels, libm's `fma`
//! elsewhere), so the fused family also gives the same bits on every machine.
//!
//! Inside a function compiled with `#[target_feature]` (chosen at run time,
//! [`crate::plant::dispatch`]) LLVM turns the lane loops into 256-bit (AVX2) or 512-bit
//! (AVX-512F) instructions, `mul_add` into `vfmadd`; elsewhere into SSE2 pairs.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Robots per pack of the `portable` and `avx2` paths (the lanes of [`F64x4`]).
pub const PACK: usize = 4;

/// The widest pack of any path (the lanes of [`F64x8Fma`]).
pub const MAX_LANES: usize = 8;

/// The arithmetic the generic kernels need: one robot or a pack.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Number of lanes (robots) in one value.
    const LANES: usize;
    /// Whether [`Real::mul_add`] rounds once (fused) or twice.
    const FUSED: bool;
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// Lane `l` (`l < LANES`).
    fn lane(self, l: usize) -> f64;
    /// Replace lane `l`.
    fn set_lane(&mut self, l: usize, v: f64);
    /// Lane `l` is `f(l)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// `self * a + b`: fused (one rounding) for the `Fma` types, else the product rounded and
    /// then the sum, `b + self * a` bit for bit.
    #[must_use]
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// Whether every lane lies in `[lo, hi]` (false for a NaN lane). The lanes' tests are
    /// combined without branches, so that a pack compiles to two vector compares and one mask
    /// test.
    #[inline(always)]
    #[allow(clippy::needless_bitwise_bool)] // `&`, not `&&`: no branch per lane
    fn all_within(self, lo: f64, hi: f64) -> bool {
        let mut ok = true;
        for l in 0..Self::LANES {
            let v = self.lane(l);
            ok &= (v >= lo) & (v <= hi);
        }
        ok
    }
}

impl Real for f64 {
    const LANES: usize = 1;
    const FUSED: bool = false;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn lane(self, _l: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _l: usize, v: f64) {
        *self = v;
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        self * a + b
    }
}

/// One robot with fused multiply-add ([`Real::mul_add`] is `f64::mul_add`), the one-robot
/// counterpart of [`F64x4Fma`] and [`F64x8Fma`]. `repr(transparent)`: a `[f64]` is viewed as a
/// `[F64x1Fma]` in place ([`as_fused`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(transparent)]
pub struct F64x1Fma(pub f64);

macro_rules! scalar_ops {
    ($t:ident) => {
        scalar_ops!(@op $t, Add, add, +);
        scalar_ops!(@op $t, Sub, sub, -);
        scalar_ops!(@op $t, Mul, mul, *);
        scalar_ops!(@op $t, Div, div, /);
        impl Neg for $t {
            type Output = $t;
            #[inline(always)]
            fn neg(self) -> $t {
                $t(-self.0)
            }
        }
    };
    (@op $t:ident, $tr:ident, $f:ident, $op:tt) => {
        impl $tr for $t {
            type Output = $t;
            #[inline(always)]
            fn $f(self, o: $t) -> $t {
                $t(self.0 $op o.0)
            }
        }
    };
}
scalar_ops!(F64x1Fma);

impl Real for F64x1Fma {
    const LANES: usize = 1;
    const FUSED: bool = true;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        F64x1Fma(v)
    }
    #[inline(always)]
    fn lane(self, _l: usize) -> f64 {
        self.0
    }
    #[inline(always)]
    fn set_lane(&mut self, _l: usize, v: f64) {
        self.0 = v;
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        F64x1Fma(f(0))
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        F64x1Fma(self.0.mul_add(a.0, b.0))
    }
}

/// `x` viewed as one-robot fused values (same memory, no copy).
#[inline(always)]
pub fn as_fused(x: &[f64]) -> &[F64x1Fma] {
    // SAFETY: `F64x1Fma` is `repr(transparent)` over `f64` (same size, alignment, validity).
    unsafe { std::slice::from_raw_parts(x.as_ptr().cast(), x.len()) }
}

/// `x` viewed as one-robot fused values, mutably (same memory, no copy).
#[inline(always)]
pub fn as_fused_mut(x: &mut [f64]) -> &mut [F64x1Fma] {
    // SAFETY: as in `as_fused`; the borrow of `x` is moved into the result.
    unsafe { std::slice::from_raw_parts_mut(x.as_mut_ptr().cast(), x.len()) }
}

macro_rules! pack_type {
    ($(#[$doc:meta])* $t:ident, $n:literal, $align:literal, $fused:literal) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        #[repr(C, align($align))]
        pub struct $t(pub [f64; $n]);

        impl Default for $t {
            #[inline(always)]
            fn default() -> Self {
                $t([0.0; $n])
            }
        }

        pack_type!(@op $t, Add, add, +);
        pack_type!(@op $t, Sub, sub, -);
        pack_type!(@op $t, Mul, mul, *);
        pack_type!(@op $t, Div, div, /);

        impl Neg for $t {
            type Output = $t;
            #[inline(always)]
            fn neg(self) -> $t {
                $t(self.0.map(|v| -v))
            }
        }

        impl Real for $t {
            const LANES: usize = $n;
            const FUSED: bool = $fused;
            #[inline(always)]
            fn splat(v: f64) -> Self {
                $t([v; $n])
            }
            #[inline(always)]
            fn lane(self, l: usize) -> f64 {
                self.0[l]
            }
            #[inline(always)]
            fn set_lane(&mut self, l: usize, v: f64) {
                self.0[l] = v;
            }
            #[inline(always)]
            fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
                $t(std::array::from_fn(f))
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                let (x, a, b) = (self.0, a.0, b.0);
                if $fused {
                    $t(std::array::from_fn(|i| x[i].mul_add(a[i], b[i])))
                } else {
                    $t(std::array::from_fn(|i| x[i] * a[i] + b[i]))
                }
            }
        }
    };
    (@op $t:ident, $tr:ident, $f:ident, $op:tt) => {
        impl $tr for $t {
            type Output = $t;
            #[inline(always)]
            fn $f(self, o: $t) -> $t {
                let (a, b) = (self.0, o.0);
                $t(std::array::from_fn(|i| a[i] $op b[i]))
            }
        }
    };
}

pack_type!(
    /// Four `f64` lanes, one per robot of a pack, unfused (the `portable` path).
    F64x4, 4, 32, false
);
pack_type!(
    /// Four `f64` lanes with fused multiply-add (the `avx2` path).
    F64x4Fma, 4, 32, true
);
pack_type!(
    /// Eight `f64` lanes with fused multiply-add (the `avx2x8` and `avx512` paths).
    F64x8Fma, 8, 64, true
);

/// `out[l][i] = v[i].lane(l)` for every lane `l < N` (`N = V::LANES`) and entry `i`: each pack
/// value loaded once and its lanes stored to the `N` destinations (each at least `v.len()`
/// long), instead of a strided read per entry and lane.
#[inline(always)]
pub fn scatter_lanes<V: Real, const N: usize>(v: &[V], out: [&mut [f64]; N]) {
    debug_assert_eq!(N, V::LANES);
    let mut out = out.map(|o| &mut o[..v.len()]);
    for (i, p) in v.iter().enumerate() {
        for (l, o) in out.iter_mut().enumerate() {
            o[i] = p.lane(l);
        }
    }
}

/// An empty optimisation barrier for the body of a loop over pack values. Without it LLVM's
/// loop vectoriser may widen such a loop across iterations, treating each lane as a scalar
/// and transposing groups of four values through shuffles (about three times the instructions
/// of the pack's own vector operations, which the barrier leaves to the later straight-line
/// vectoriser). Emits no instruction.
#[inline(always)]
pub fn pack_loop_barrier() {
    std::hint::black_box(());
}

/// [`pack_loop_barrier`] for packs of `V` of more than one lane. A loop over single-lane
/// values (one robot's joints) is left to the loop vectoriser, which widens it across the
/// joints: the same lane-wise operations on each value, so the same bits.
#[inline(always)]
pub fn lanes_loop_barrier<V: Real>() {
    if V::LANES > 1 {
        std::hint::black_box(());
    }
}

/// `-0.0 + x_0 + x_1 + ...` left to right: the same bits as `Iterator::sum` of `f64`.
#[inline(always)]
pub fn sum<V: Real>(x: &[V]) -> V {
    let mut acc = V::splat(-0.0);
    for &v in x {
        acc = acc + v;
    }
    acc
}

/// One value into a finiteness test: `acc + v * 0`. `v * 0` is +-0 in a finite lane and NaN
/// in a lane that holds inf or NaN, and a sum keeps a NaN, so after every value has gone in, a
/// lane of `acc` (started at 0) is 0 exactly when all its values were finite
/// ([`finite_lanes`]): vector multiplies and adds instead of a compare per lane and value.
#[inline(always)]
#[must_use]
pub fn finite_acc<V: Real>(acc: V, v: V) -> V {
    acc + v * V::splat(0.0)
}

/// Per lane, whether the values accumulated by [`finite_acc`] into `acc` were all finite
/// (`true` for the lanes beyond `V::LANES`).
#[inline(always)]
#[must_use]
pub fn finite_lanes<V: Real>(acc: V) -> [bool; MAX_LANES] {
    std::array::from_fn(|l| l >= V::LANES || acc.lane(l) == 0.0)
}

/// Whether every entry of `v` is finite: the test of [`finite_acc`] in four independent lanes
/// of plain arrays (which compile to fewer instructions here than the pack type's operations).
#[inline]
#[must_use]
pub fn all_finite(v: &[f64]) -> bool {
    finite4(finite_acc4([0.0; 4], v))
}

/// `acc` with the entries of `v` accumulated as [`finite_acc`] does, in four independent
/// lanes of a plain array ([`finite4`] then tests them); several slices into one accumulator
/// cost one final test instead of one per slice.
#[inline]
#[must_use]
pub fn finite_acc4(mut acc: [f64; 4], v: &[f64]) -> [f64; 4] {
    let (chunks, rest) = v.as_chunks::<4>();
    for c in chunks {
        acc = std::array::from_fn(|k| acc[k] + c[k] * 0.0);
    }
    for (k, x) in rest.iter().enumerate() {
        acc[k] += *x * 0.0;
    }
    acc
}

/// Whether every value accumulated into `acc` by [`finite_acc4`] was finite.
#[inline]
#[must_use]
pub fn finite4(acc: [f64; 4]) -> bool {
    (acc[0] + acc[1]) + (acc[2] + acc[3]) == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Any length, any position of an inf or NaN: the iterator's answer.
        #[test]
        fn all_finite_is_every_entry_finite(
            v in prop::collection::vec(
                prop_oneof![
                    20 => -1e300f64..1e300,
                    1 => Just(f64::NAN),
                    1 => Just(f64::INFINITY),
                    1 => Just(f64::NEG_INFINITY),
                    1 => Just(f64::MAX),
                    1 => Just(-0.0),
                ],
                0..40,
            ),
        ) {
            prop_assert_eq!(all_finite(&v), v.iter().all(|x| x.is_finite()));
        }
    }

    proptest! {
        #[test]
        fn lanes_are_scalar_ops(a in prop::array::uniform4(-1e6f64..1e6),
                                b in prop::array::uniform4(-1e6f64..1e6)) {
            let (va, vb) = (F64x4(a), F64x4(b));
            for l in 0..PACK {
                prop_assert_eq!((va + vb).lane(l).to_bits(), (a[l] + b[l]).to_bits());
                prop_assert_eq!((va - vb).lane(l).to_bits(), (a[l] - b[l]).to_bits());
                prop_assert_eq!((va * vb).lane(l).to_bits(), (a[l] * b[l]).to_bits());
                prop_assert_eq!((va / vb).lane(l).to_bits(), (a[l] / b[l]).to_bits());
                prop_assert_eq!((-va).lane(l).to_bits(), (-a[l]).to_bits());
            }
        }

        #[test]
        fn sum_matches_iterator_sum(x in prop::collection::vec(-1e3f64..1e3, 0..20)) {
            let want: f64 = x.iter().sum();
            prop_assert_eq!(sum(&x).to_bits(), want.to_bits());
            let packed: Vec<F64x4> = x.iter().map(|&v| F64x4::splat(v)).collect();
            prop_assert_eq!(sum(&packed).lane(2).to_bits(), want.to_bits());
        }
    }

    #[test]
    fn empty_sum_is_negative_zero_like_iterator_sum() {
        let want: f64 = std::iter::empty::<f64>().sum();
        assert_eq!(sum::<f64>(&[]).to_bits(), want.to_bits());
    }
}
