//! One arithmetic code path for one robot and for a pack of four robots.
//!
//! The batch stores its robots in packs of [`PACK`] (struct-of-arrays across robots: component
//! `j` of the plant state of the pack's four robots is one [`F64x4`], see
//! [`crate::sim::batch`]). The model's right-hand side and RK4 step ([`crate::plant::model`]) and the
//! tridiagonal kernels ([`crate::plant::linalg`]) are written once, generic over [`Real`], and
//! instantiated for `f64` (one robot) and for [`F64x4`] (four robots, one per lane). `F64x4`'s
//! operations are lane-wise IEEE operations with no fused multiply-add, so lane `l` of a pack
//! step performs exactly the operations, in exactly the order, of the scalar step of robot
//! `l`: the results are the same bits whether a robot is stepped alone or in a pack (tested),
//! hence for any batch size and thread count.
//!
//! Inside a function compiled with `#[target_feature(enable = "avx2")]` (chosen at run time,
//! [`crate::plant::fastmath::avx2_available`]) LLVM turns `F64x4`'s lane loops into 256-bit
//! instructions; elsewhere into SSE2 pairs. Either way the bits are the same.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Robots per pack (the lanes of [`F64x4`]).
pub const PACK: usize = 4;

/// The arithmetic the generic kernels need: `f64` or [`F64x4`].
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
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// Lane `l` (`l < LANES`).
    fn lane(self, l: usize) -> f64;
    /// Replace lane `l`.
    fn set_lane(&mut self, l: usize, v: f64);
}

impl Real for f64 {
    const LANES: usize = 1;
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
}

/// Four `f64` lanes, one per robot of a pack.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct F64x4(pub [f64; PACK]);

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $f(self, o: F64x4) -> F64x4 {
                let (a, b) = (self.0, o.0);
                F64x4([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for F64x4 {
    type Output = F64x4;
    #[inline(always)]
    fn neg(self) -> F64x4 {
        F64x4(self.0.map(|v| -v))
    }
}

impl Real for F64x4 {
    const LANES: usize = PACK;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        F64x4([v; PACK])
    }
    #[inline(always)]
    fn lane(self, l: usize) -> f64 {
        self.0[l]
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, v: f64) {
        self.0[l] = v;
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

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
