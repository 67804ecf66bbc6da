//! `sin_cos` of the fused family: Cody-Waite reduction by `pi/2` in three parts with fused
//! multiply-adds, then fdlibm's kernel polynomials (`k_sin.c`, `k_cos.c`: degree 13 and 14 on
//! `[-pi/4, pi/4]`, error below `2^-58`) and the quadrant's swap and signs, all lane-wise.
//! Lanes whose `|x|` is above `SIN_COS_MAX` or below the smallest normal (zeros, subnormals),
//! and non-finite lanes, take libm's `sin_cos`, so a lane's bits never depend on the other
//! lanes. Error: within 2 ulp of libm (tested). Only call it from code compiled with FMA (see
//! the parent module).

use super::map;
use crate::plant::simd::Real;

/// rad, the largest `|x|` the kernel reduces (larger lanes take libm): `|k| < 2^16`, so the
/// reduction's first product `k pi/2_hi` and difference are exact.
pub const SIN_COS_MAX: f64 = 1.0e5;

/// `pi/2` in three parts (`hi + mid + lo`, each the rounding of what the previous leave).
const PIO2_HI: f64 = f64::from_bits(0x3FF9_21FB_5444_2D18);
const PIO2_MID: f64 = f64::from_bits(0x3C91_A626_3314_5C07);
const PIO2_LO: f64 = f64::from_bits(0xB91F_1976_B7ED_8FBC);

/// `1.5 * 2^52`: adding it rounds to an integer kept in the low mantissa bits.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// fdlibm `k_sin.c`.
const S: [f64; 6] = [
    -1.666_666_666_666_663_243_48e-01,
    8.333_333_333_322_489_461_24e-03,
    -1.984_126_982_985_794_931_34e-04,
    2.755_731_370_707_006_767_89e-06,
    -2.505_076_025_340_686_341_95e-08,
    1.589_690_995_211_550_102_21e-10,
];
/// fdlibm `k_cos.c`.
const C: [f64; 6] = [
    4.166_666_666_666_660_190_37e-02,
    -1.388_888_888_887_410_957_49e-03,
    2.480_158_728_947_672_941_78e-05,
    -2.755_731_435_139_066_330_35e-07,
    2.087_572_321_298_174_827_90e-09,
    -1.135_964_755_778_819_482_65e-11,
];

/// `(sin x, cos x)` per lane.
#[inline(always)]
#[must_use]
pub fn sin_cos<V: Real>(x: V) -> (V, V) {
    let s = V::splat;
    // k = round(x 2/pi), r = x - k pi/2 (the first step exact: |k| < 2^16)
    let t = x.mul_add(s(std::f64::consts::FRAC_2_PI), s(ROUND_MAGIC));
    let k = t - s(ROUND_MAGIC);
    let r = k.mul_add(s(-PIO2_HI), x);
    let r = k.mul_add(s(-PIO2_MID), r);
    let r = k.mul_add(s(-PIO2_LO), r);
    let z = r * r;
    let w = z * z;
    // sin r = r + r^3 (S1 + z (S2 + z S3 + z^2 S4 + ...)), as fdlibm groups it
    let rs = (z * w).mul_add(
        z.mul_add(s(S[5]), s(S[4])),
        z.mul_add(z.mul_add(s(S[3]), s(S[2])), s(S[1])),
    );
    let sin_r = (z * r).mul_add(z.mul_add(rs, s(S[0])), r);
    // cos r = 1 - z/2 + z^2 (C1 + ...), with the rounding of 1 - z/2 added back
    let rc = (w * w).mul_add(
        z.mul_add(z.mul_add(s(C[5]), s(C[4])), s(C[3])),
        z * z.mul_add(z.mul_add(s(C[2]), s(C[1])), s(C[0])),
    );
    let hz = s(0.5) * z;
    let one_hz = s(1.0) - hz;
    let cos_r = one_hz + z.mul_add(rc, (s(1.0) - one_hz) - hz);
    // quadrant k mod 4 (two's complement: negative k too): odd swaps sin and cos, bit 1 of
    // k is the sign of sin, bit 1 of k + 1 that of cos; lane-wise selects and xors
    #[allow(clippy::cast_possible_wrap, clippy::cast_sign_loss)]
    let quadrant = |t: f64| (t.to_bits() as i64).wrapping_sub(ROUND_MAGIC.to_bits() as i64) as u64;
    let signed = |a: f64, b: f64, q: u64, shift: u64| {
        let v = if q & 1 == 0 { a } else { b };
        f64::from_bits(v.to_bits() ^ ((q.wrapping_add(shift) & 2) << 62))
    };
    let mut sv = V::from_fn(|l| signed(sin_r.lane(l), cos_r.lane(l), quadrant(t.lane(l)), 0));
    let mut cv = V::from_fn(|l| signed(cos_r.lane(l), sin_r.lane(l), quadrant(t.lane(l)), 1));
    // zeros keep their sign, subnormals, non-finite and large lanes: libm, lane by lane
    let tiny = f64::MIN_POSITIVE;
    if !map(x, f64::abs).all_within(tiny, SIN_COS_MAX) {
        for l in 0..V::LANES {
            let v = x.lane(l);
            if !(tiny..=SIN_COS_MAX).contains(&v.abs()) {
                let (a, b) = v.sin_cos();
                sv.set_lane(l, a);
                cv.set_lane(l, b);
            }
        }
    }
    (sv, cv)
}

/// [`sin_cos`] of one value, compiled for AVX2 + FMA: for scalar code on the FMA paths.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2,fma")]
#[must_use]
pub unsafe fn sin_cos_fma(x: f64) -> (f64, f64) {
    let (s, c) = sin_cos(crate::plant::simd::F64x1Fma(x));
    (s.0, c.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::fastmath::tests::ulps;
    use crate::plant::simd::{F64x1Fma, F64x4Fma, F64x8Fma};
    use proptest::prelude::*;

    /// The kernel at 1, 4 and 8 lanes: every lane the 1-lane bits.
    fn at_every_width(x: [f64; 8]) -> [(f64, f64); 8] {
        let one = x.map(|v| {
            let (s, c) = sin_cos(F64x1Fma(v));
            (s.0, c.0)
        });
        let (s8, c8) = sin_cos(F64x8Fma(x));
        let halves = [
            sin_cos(F64x4Fma(x[..4].try_into().unwrap())),
            sin_cos(F64x4Fma(x[4..].try_into().unwrap())),
        ];
        let bits = |(s, c): (f64, f64)| (s.to_bits(), c.to_bits());
        for l in 0..8 {
            assert_eq!(bits(one[l]), bits((s8.0[l], c8.0[l])), "8 lanes, lane {l}");
            let (s4, c4) = halves[l / 4];
            assert_eq!(bits(one[l]), bits((s4.0[l % 4], c4.0[l % 4])), "4 lanes");
        }
        one
    }

    #[test]
    fn the_parts_of_half_pi() {
        assert_eq!(PIO2_HI, std::f64::consts::FRAC_PI_2);
        // hi + mid is pi/2 to about 2^-106: the double-double of FRAC_PI_2 and its residual
        assert!((PIO2_MID - 6.123_233_995_736_766e-17).abs() < 1e-32);
        assert!((PIO2_LO + 1.497_384_904_859_169_8e-33).abs() < 1e-48);
    }

    #[test]
    fn special_and_out_of_range_lanes_take_libm() {
        let x = [0.0, -0.0, f64::NAN, f64::INFINITY, 2e5, -1e300, 5e-324, 1.0];
        let r = at_every_width(x);
        for (l, v) in x.iter().enumerate().take(7) {
            let (s, c) = v.sin_cos();
            assert_eq!(r[l].0.to_bits(), s.to_bits(), "sin({v})");
            assert_eq!(r[l].1.to_bits(), c.to_bits(), "cos({v})");
        }
        assert!(ulps(r[7].0, 1f64.sin()) <= 2 && ulps(r[7].1, 1f64.cos()) <= 2);
    }

    proptest! {
        #[test]
        fn within_two_ulp_of_libm(
            x in prop::array::uniform8(-SIN_COS_MAX..SIN_COS_MAX),
            small in prop::array::uniform8(-7.0f64..7.0),
        ) {
            for x in [x, small] {
                for (v, x) in at_every_width(x).iter().zip(x) {
                    let (s, c) = x.sin_cos();
                    prop_assert!(ulps(v.0, s) <= 2, "sin({x}) = {} vs {s}", v.0);
                    prop_assert!(ulps(v.1, c) <= 2, "cos({x}) = {} vs {c}", v.1);
                }
            }
        }
    }
}
