//! `atan` of the fused family, for one value: fdlibm's `s_atan.c` (the reduction to
//! `[0, 7/16)` by four breakpoints with `atan` of each breakpoint in two parts, then the odd
//! polynomial of degree 21 in two interleaved halves), with its Horner steps as fused
//! multiply-adds. Error: within 1 ulp of libm (tested). The kernel itself is plain `f64` code
//! with `f64::mul_add`; only call it from code compiled with FMA ([`atan_fma`]), where
//! `mul_add` is one instruction.

/// `atan` of the breakpoints 0.5, 1, 1.5 and infinity, high parts.
const ATAN_HI: [f64; 4] = [
    4.636_476_090_008_060_935_15e-01,
    std::f64::consts::FRAC_PI_4,
    9.827_937_232_473_290_540_82e-01,
    std::f64::consts::FRAC_PI_2,
];
/// The low parts (`atan = hi + lo`).
const ATAN_LO: [f64; 4] = [
    2.269_877_745_296_168_709_24e-17,
    3.061_616_997_868_383_017_93e-17,
    1.390_331_103_123_099_845_16e-17,
    6.123_233_995_736_766_035_87e-17,
];
/// fdlibm's `aT`.
const AT: [f64; 11] = [
    3.333_333_333_333_293_180_27e-01,
    -1.999_999_999_987_648_324_76e-01,
    1.428_571_427_250_346_637_11e-01,
    -1.111_111_040_546_235_578_80e-01,
    9.090_887_133_436_506_561_96e-02,
    -7.691_876_205_044_829_994_95e-02,
    6.661_073_137_387_531_206_69e-02,
    -5.833_570_133_790_573_486_45e-02,
    4.976_877_994_615_932_360_17e-02,
    -3.653_157_274_421_691_552_70e-02,
    1.628_582_011_536_578_236_23e-02,
];

/// `atan x` (rad, in `[-pi/2, pi/2]`), NaN kept: fdlibm's algorithm with fused Horner steps.
#[inline(always)]
#[must_use]
pub fn atan(x: f64) -> f64 {
    let ax = x.abs();
    if x.is_nan() {
        return x;
    }
    if ax >= 7.378_697_629_483_821e19 {
        // |x| >= 2^66: atan rounds to +-pi/2
        return (ATAN_HI[3] + ATAN_LO[3]).copysign(x);
    }
    let (id, r) = if ax < 0.4375 {
        if ax < 7.450_580_596_923_828e-9 {
            // |x| < 2^-27: atan x = x to the last bit
            return x;
        }
        (None, x)
    } else if ax < 1.1875 {
        if ax < 0.6875 {
            (Some(0), (2.0 * ax - 1.0) / (2.0 + ax))
        } else {
            (Some(1), (ax - 1.0) / (ax + 1.0))
        }
    } else if ax < 2.4375 {
        (Some(2), (ax - 1.5) / 1.5f64.mul_add(ax, 1.0))
    } else {
        (Some(3), -1.0 / ax)
    };
    let z = r * r;
    let w = z * z;
    let h = |a: f64, c: f64| w.mul_add(a, c);
    let s1 = z * h(h(h(h(h(AT[10], AT[8]), AT[6]), AT[4]), AT[2]), AT[0]);
    let s2 = w * h(h(h(h(AT[9], AT[7]), AT[5]), AT[3]), AT[1]);
    match id {
        None => r - r * (s1 + s2),
        Some(i) => (ATAN_HI[i] - (r.mul_add(s1 + s2, -ATAN_LO[i]) - r)).copysign(x),
    }
}

/// [`atan`] compiled for AVX2 + FMA: for scalar code on the FMA paths.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2,fma")]
#[must_use]
pub unsafe fn atan_fma(x: f64) -> f64 {
    atan(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::fastmath::tests::ulps;
    use proptest::prelude::*;

    #[test]
    fn special_values_and_breakpoints() {
        assert!(atan(f64::NAN).is_nan());
        assert_eq!(atan(f64::INFINITY), std::f64::consts::FRAC_PI_2);
        assert_eq!(atan(f64::NEG_INFINITY), -std::f64::consts::FRAC_PI_2);
        assert_eq!(atan(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(atan(-0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(atan(1e-300), 1e-300);
        for x in [0.4375, 0.6875, 1.0, 1.1875, 1.5, 2.4375, 1e10, 1e20, 1e300] {
            for v in [x, -x, f64::next_down(x), f64::next_up(x)] {
                assert!(
                    ulps(atan(v), v.atan()) <= 1,
                    "atan({v}) = {} vs {}",
                    atan(v),
                    v.atan()
                );
            }
        }
    }

    proptest! {
        #[test]
        fn within_one_ulp_of_libm(e in -12.0f64..12.0, neg in proptest::bool::ANY) {
            let x = if neg { -(10f64.powf(e)) } else { 10f64.powf(e) };
            prop_assert!(ulps(atan(x), x.atan()) <= 1, "atan({}) = {} vs {}", x, atan(x), x.atan());
        }
    }
}
