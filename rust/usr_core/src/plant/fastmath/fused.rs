//! The kernels of the fused family ([`crate::plant::simd`]): `exp`, `ln` and `tanh` here,
//! `sin_cos` in `fused/sin_cos.rs` and a scalar `atan` in `fused/atan.rs`. `exp` and `ln` are
//! the algorithms of the parent module ([`super::exp`], [`super::ln`]) with every multiply-add
//! of the reduction and the polynomials fused ([`Real::mul_add`]), written once over [`Real`]
//! so that one source gives one robot ([`F64x1Fma`](crate::plant::simd::F64x1Fma)), four lanes
//! ([`F64x4Fma`](crate::plant::simd::F64x4Fma)) and eight
//! ([`F64x8Fma`](crate::plant::simd::F64x8Fma)). Every operation is lane-wise, so lane `l` has
//! the same bits at every width. Error against libm (tested): below 1 ulp for `exp` and `ln`,
//! with the same special values as the parent module; within 4 ulp for `tanh`.
//!
//! Only call these from code compiled with FMA enabled (the FMA dispatch paths,
//! [`crate::plant::dispatch`]): elsewhere `f64::mul_add` is libm's software `fma`.

use super::{EXP_C, INV_LN2, LG1, LG2, LG3, LG4, LG5, LG6, LG7, LN2_HI, LN2_LO, ROUND_MAGIC};
use crate::plant::simd::Real;

mod atan;
mod sin_cos;
pub use atan::atan;
#[cfg(x86_simd)]
pub use atan::atan_fma;
#[cfg(x86_simd)]
pub use sin_cos::sin_cos_fma;
pub use sin_cos::{sin_cos, SIN_COS_MAX};

/// `exp` overflows to `inf` above this.
const EXP_HI: f64 = 709.782_712_893_384;

/// Lane-wise `f` of one value.
#[inline(always)]
fn map<V: Real>(a: V, f: impl Fn(f64) -> f64) -> V {
    V::from_fn(|l| f(a.lane(l)))
}

/// Lane-wise `f` of two values.
#[inline(always)]
fn map2<V: Real>(a: V, b: V, f: impl Fn(f64, f64) -> f64) -> V {
    V::from_fn(|l| f(a.lane(l), b.lane(l)))
}

/// The largest argument [`exp_in_range`] takes.
pub const EXP_IN_RANGE_HI: f64 = EXP_HI;
/// The smallest argument [`exp_in_range`] takes.
pub const EXP_IN_RANGE_LO: f64 = -708.0;

/// `[e^x]` per lane, below 1 ulp of error; 0 for `x < -708`, `inf` above `ln(MAX)`, NaN kept.
#[inline(always)]
#[must_use]
pub fn exp<V: Real>(x: V) -> V {
    // each lane map below is one compare and one select (or plain bit arithmetic), so that it
    // compiles to vector blends; NaN lanes pass through the clamp and are restored at the end
    let xc = map(x, |v| if v < -708.0 { -708.0 } else { v });
    let xc = map(xc, |v| if v > EXP_HI { EXP_HI } else { v });
    let v = exp_in_range(xc);
    let v = map2(v, x, |v, x| if x < -708.0 { 0.0 } else { v });
    let v = map2(v, x, |v, x| if x > EXP_HI { f64::INFINITY } else { v });
    map2(v, x, |v, x| if x.is_nan() { x } else { v })
}

/// [`exp`] of lanes in `[EXP_IN_RANGE_LO, EXP_IN_RANGE_HI]` (no clamp and no special values):
/// there the bits of [`exp`], which is this on its clamped argument.
#[inline(always)]
#[must_use]
pub fn exp_in_range<V: Real>(xc: V) -> V {
    let (p, half_scale) = exp_parts(xc);
    // `2^(k-1)` times 2 keeps the exponent field in range for k = 1024 (x near ln(MAX))
    (V::splat(1.0) + p) * half_scale * V::splat(2.0)
}

/// The factors of [`exp_in_range`]: `e^xc = (1 + p) 2^(k-1) 2`, with `k = round(xc / ln 2)`,
/// `p = e^r - 1` of the reduced argument `r = xc - k ln 2` (`|r| <= ln(2) / 2`) and the exact
/// `2^(k-1)`.
#[inline(always)]
fn exp_parts<V: Real>(xc: V) -> (V, V) {
    let s = V::splat;
    let t = xc.mul_add(s(INV_LN2), s(ROUND_MAGIC));
    let k = t - s(ROUND_MAGIC);
    // Cody-Waite: xc - k ln2_hi is exact (ln2_hi has 32 trailing zero bits), then - k ln2_lo
    // (`k (-c)` is `(-k) c` exactly: no negation of `k`)
    let r = k.mul_add(s(-LN2_HI), xc);
    let r = k.mul_add(s(-LN2_LO), r);
    let p = expm1_reduced(r);
    #[allow(clippy::cast_possible_wrap, clippy::cast_sign_loss)]
    let half_scale = map(t, |t| {
        let ki = (t.to_bits() as i64).wrapping_sub(ROUND_MAGIC.to_bits() as i64);
        f64::from_bits((ki.wrapping_add(1022) as u64) << 52)
    });
    (p, half_scale)
}

/// The largest `|x|` of [`exp_near_zero`]: `|x| / ln 2 <= 0.4906`, so that [`exp_in_range`]'s
/// `k = round(x / ln 2)` is 0.
pub const EXP_NEAR_ZERO: f64 = 0.34;

/// [`exp_in_range`] of lanes with `|x| <= EXP_NEAR_ZERO`, with the same bits: there `k = 0`, so
/// the reduced argument is `x` itself (`x - 0 ln2_hi - 0 ln2_lo` is exact) and the scale
/// `2^(k-1) 2` is 1 (exact). Skips the reduction and the scaling: nine vector operations and
/// their constants.
#[inline(always)]
#[must_use]
pub fn exp_near_zero<V: Real>(x: V) -> V {
    V::splat(1.0) + expm1_reduced(x)
}

/// `e^r - 1` of a reduced argument (`|r| <= ln(2) / 2`): the polynomial of [`exp_in_range`].
#[inline(always)]
fn expm1_reduced<V: Real>(r: V) -> V {
    let s = V::splat;
    let r2 = r * r;
    let r4 = r2 * r2;
    // written out, not `[..].map(..)`: a closure that is not inlined loses the target features
    // of its caller (and `mul_add` becomes libm's software `fma`)
    let c = |i: usize| r.mul_add(s(EXP_C[i + 1]), s(EXP_C[i]));
    let a = [c(0), c(2), c(4), c(6), c(8), c(10)];
    let b = [
        r2.mul_add(a[1], a[0]),
        r2.mul_add(a[3], a[2]),
        r2.mul_add(a[5], a[4]),
    ];
    let q = (r4 * r4).mul_add(b[2], r4.mul_add(b[1], b[0]));
    r2.mul_add(q, r)
}

/// `tanh x` per lane for `x >= 0` (NaN kept; a negative lane is not supported): `m / (m + 2)`
/// with `m = e^(2x) - 1` from the factors of [`exp_in_range`] (`m = scale p + (scale - 1)`,
/// one rounding, so no cancellation for small `x`), `x` itself below `2^-27` (where
/// `tanh x = x` to the last bit) and 1 above 20 (where `tanh x` rounds to 1). Error: within
/// 4 ulp of libm (tested; a log-spaced sweep of 2.3e7 points on `[1e-10, 25]` finds 4 at
/// most).
#[inline(always)]
#[must_use]
pub fn tanh_nonneg<V: Real>(x: V) -> V {
    const TINY: f64 = 7.450_580_596_923_828e-9; // 2^-27
    let s = V::splat;
    let xc = map(x, |v| if v > 20.0 { 20.0 } else { v });
    let (p, half_scale) = exp_parts(s(2.0) * xc);
    // 2^k exact (k <= 58 here)
    let scale = half_scale * s(2.0);
    let m = scale.mul_add(p, scale - s(1.0));
    let t = m / (m + s(2.0));
    let t = map2(t, x, |t, x| if x > 20.0 { 1.0 } else { t });
    map2(t, x, |t, x| if x < TINY { x } else { t })
}

/// `e^x` of one value, compiled for AVX2 + FMA, for scalar code on the FMA paths:
/// [`exp_in_range`] inside its range (below 1 ulp of libm), libm's `exp` outside it (NaN, the
/// subnormal results below -708, overflow).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2,fma")]
#[must_use]
pub unsafe fn exp_fma(x: f64) -> f64 {
    if (EXP_IN_RANGE_LO..=EXP_IN_RANGE_HI).contains(&x) {
        exp_in_range(crate::plant::simd::F64x1Fma(x)).0
    } else {
        x.exp()
    }
}

/// [`tanh_nonneg`] of one value, compiled for AVX2 + FMA: for scalar code on the FMA paths.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2,fma")]
#[must_use]
pub unsafe fn tanh_nonneg_fma(x: f64) -> f64 {
    tanh_nonneg(crate::plant::simd::F64x1Fma(x)).0
}

/// `[ln x]` per lane, below 1 ulp of error; `-inf` at 0, NaN below 0, subnormals exact.
#[inline(always)]
#[must_use]
pub fn ln<V: Real>(x: V) -> V {
    // subnormals: scale by 2^54 first; every lane map is one compare and one select or plain
    // bit arithmetic, so that it compiles to vector blends and integer lanes
    let xs = map(x, |v| {
        if v < f64::MIN_POSITIVE {
            v * 18_014_398_509_481_984.0
        } else {
            v
        }
    });
    let m1 = mantissa(xs);
    let sub = map(x, |v| {
        if v < f64::MIN_POSITIVE {
            1077.0
        } else {
            1023.0
        }
    });
    let v = ln_core(xs, m1, sub);
    let v = map2(v, x, |v, x| if x == 0.0 { f64::NEG_INFINITY } else { v });
    let v = map2(v, x, |v, x| if x == f64::INFINITY { x } else { v });
    map2(
        v,
        x,
        |v, x| if x < 0.0 || x.is_nan() { f64::NAN } else { v },
    )
}

/// [`ln`] of normal, positive, finite lanes (`MIN_POSITIVE <= x < inf`; no subnormal scaling
/// and no special values): there the bits of [`ln`].
#[inline(always)]
#[must_use]
pub fn ln_normal<V: Real>(x: V) -> V {
    ln_core(x, mantissa(x), V::splat(1023.0))
}

/// The mantissa of `x` in `[1, 2)`.
#[inline(always)]
fn mantissa<V: Real>(x: V) -> V {
    map(x, |v| {
        f64::from_bits((v.to_bits() & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000)
    })
}

/// [`ln`] of the normal `xs` (the input, scaled by `2^54` if it was subnormal) with mantissa
/// `m1` ([`mantissa`]) and exponent bias `sub` (1023, or 1077 for a scaled lane).
#[inline(always)]
fn ln_core<V: Real>(xs: V, m1: V, sub: V) -> V {
    let s = V::splat;
    // the mantissa in [sqrt(1/2), sqrt(2))
    let m = map(m1, |m| {
        if m > std::f64::consts::SQRT_2 {
            m * 0.5
        } else {
            m
        }
    });
    // the biased exponent field as an exact double, then the exponent: every term is a small
    // integer, so the sums are exact and equal the integer arithmetic of the scalar `ln`
    let ex = map(xs, |v| {
        f64::from_bits(
            ROUND_MAGIC
                .to_bits()
                .wrapping_add((v.to_bits() >> 52) & 0x7ff),
        ) - ROUND_MAGIC
    });
    let big = map(m1, |m| {
        if m > std::f64::consts::SQRT_2 {
            1.0
        } else {
            0.0
        }
    });
    let ef = (ex - sub) + big;
    let f = m - s(1.0);
    let hfsq = s(0.5) * f * f;
    let sv = f / (s(2.0) + f);
    let z = sv * sv;
    let w = z * z;
    let t1 = w * w.mul_add(w.mul_add(s(LG6), s(LG4)), s(LG2));
    let t2 = z * w.mul_add(w.mul_add(w.mul_add(s(LG7), s(LG5)), s(LG3)), s(LG1));
    let r = t2 + t1;
    let inner = sv.mul_add(hfsq + r, ef * s(LN2_LO));
    ef.mul_add(s(LN2_HI), -((hfsq - inner) - f))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::fastmath::tests::ulps;
    use crate::plant::simd::{F64x1Fma, F64x4Fma, F64x8Fma};
    use proptest::prelude::*;

    /// One value at every width: the lanes of the 4- and 8-lane builds are the 1-lane bits.
    fn same_at_every_width(x: [f64; 8], f1: fn(F64x1Fma) -> F64x1Fma) -> [f64; 8] {
        let one = x.map(|v| f1(F64x1Fma(v)).0);
        let four = [
            F64x4Fma(x[..4].try_into().unwrap()),
            F64x4Fma(x[4..].try_into().unwrap()),
        ];
        let eight = F64x8Fma(x);
        let (e4, e8) = if f1(F64x1Fma(0.5)).0 == exp(F64x1Fma(0.5)).0 {
            (four.map(exp), exp(eight))
        } else {
            (four.map(ln), ln(eight))
        };
        for l in 0..8 {
            assert_eq!(one[l].to_bits(), e8.0[l].to_bits(), "8 lanes, lane {l}");
            assert_eq!(one[l].to_bits(), e4[l / 4].0[l % 4].to_bits(), "4 lanes");
        }
        one
    }

    #[test]
    fn in_range_kernels_at_the_ends_of_their_ranges() {
        let x = F64x4Fma([EXP_IN_RANGE_LO, EXP_IN_RANGE_HI, 0.0, -0.0]);
        assert_eq!(exp_in_range(x), exp(x));
        let y = F64x4Fma([f64::MIN_POSITIVE, f64::MAX, 1.0, 0.5]);
        assert_eq!(ln_normal(y), ln(y));
    }

    #[test]
    fn all_within_is_every_lane_and_rejects_nan() {
        let v = F64x4Fma([0.5, 0.25, 1.0, 0.0]);
        assert!(v.all_within(0.0, 1.0));
        assert!(!v.all_within(0.1, 1.0));
        assert!(!v.all_within(0.0, 0.75));
        assert!(!F64x4Fma([0.5, f64::NAN, 0.5, 0.5]).all_within(0.0, 1.0));
        assert!(F64x8Fma([2.0; 8]).all_within(2.0, 2.0));
    }

    #[test]
    fn special_values() {
        let x = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -708.5,
            709.9,
            0.0,
            -0.0,
            1.0,
        ];
        let e = same_at_every_width(x, exp);
        assert!(e[0].is_nan());
        assert_eq!(
            &e[1..7],
            &[f64::INFINITY, 0.0, 0.0, f64::INFINITY, 1.0, 1.0]
        );
        assert!(ulps(e[7], 1f64.exp()) <= 1);
        let y = [
            0.0,
            -1.0,
            f64::INFINITY,
            f64::NAN,
            1.0,
            5e-324,
            f64::MIN_POSITIVE,
            2.0,
        ];
        let l = same_at_every_width(y, ln);
        assert_eq!(l[0], f64::NEG_INFINITY);
        assert!(l[1].is_nan() && l[3].is_nan());
        assert_eq!(l[2], f64::INFINITY);
        assert_eq!(l[4], 0.0);
        for (i, want) in [
            (5, 5e-324f64.ln()),
            (6, f64::MIN_POSITIVE.ln()),
            (7, 2f64.ln()),
        ] {
            assert!(ulps(l[i], want) <= 1, "ln({}) = {} vs {want}", y[i], l[i]);
        }
    }

    /// The scalar entry points compiled with FMA give the bits of the generic kernels (whose
    /// `mul_add` is libm's exact software `fma` here), and `exp_fma` is libm outside the range.
    #[cfg(x86_simd)]
    #[test]
    fn scalar_fma_builds_have_the_generic_bits() {
        if !crate::plant::dispatch::SimdPath::Avx2.runnable() {
            eprintln!("skipped: this CPU lacks AVX2 + FMA");
            return;
        }
        let mut x = -800.0f64;
        while x < 800.0 {
            for v in [x, x * 1e-9, -x * 1e-9] {
                // SAFETY: the CPU has AVX2 and FMA (checked above)
                let (e, t, a) =
                    unsafe { (exp_fma(v), tanh_nonneg_fma(v.abs()), atan::atan_fma(v)) };
                let e_want = if (EXP_IN_RANGE_LO..=EXP_IN_RANGE_HI).contains(&v) {
                    exp_in_range(F64x1Fma(v)).0
                } else {
                    v.exp()
                };
                assert_eq!(e.to_bits(), e_want.to_bits(), "exp({v})");
                assert_eq!(
                    t.to_bits(),
                    tanh_nonneg(F64x1Fma(v.abs())).0.to_bits(),
                    "tanh({v})"
                );
                assert_eq!(a.to_bits(), atan(v).to_bits(), "atan({v})");
            }
            x += 0.37;
        }
    }

    #[test]
    fn tanh_special_values_and_ends() {
        let t = |x: f64| tanh_nonneg(F64x1Fma(x)).0;
        assert_eq!(t(0.0).to_bits(), 0.0f64.to_bits());
        assert!(t(f64::NAN).is_nan());
        assert_eq!(t(f64::INFINITY), 1.0);
        assert_eq!(t(1e-300), 1e-300);
        assert_eq!(t(5e-324), 5e-324);
        for x in [7.4e-9, 7.5e-9, 19.0, 20.0, 20.5, 1e300] {
            assert!(
                ulps(t(x), x.tanh()) <= 4,
                "tanh({x}) = {} vs {}",
                t(x),
                x.tanh()
            );
        }
    }

    proptest! {
        #[test]
        fn tanh_within_four_ulp_of_libm_at_every_width(e in prop::array::uniform8(-12.0f64..1.4)) {
            // 1e-12 to 25, log-uniform: every branch and the whole range of `K e_s^2`
            let x = e.map(|v| 10f64.powf(v));
            let eight = tanh_nonneg(F64x8Fma(x)).0;
            for (l, x) in x.iter().enumerate() {
                let one = tanh_nonneg(F64x1Fma(*x)).0;
                prop_assert_eq!(one.to_bits(), eight[l].to_bits());
                prop_assert!(ulps(one, x.tanh()) <= 4, "tanh({}) = {} vs {}", x, one, x.tanh());
            }
        }

        #[test]
        fn exp_within_one_ulp_of_libm(x in prop::array::uniform8(-708.0f64..709.7)) {
            let e = same_at_every_width(x, exp);
            for (v, x) in e.iter().zip(x) {
                prop_assert!(ulps(*v, x.exp()) <= 1, "exp({x}) = {v} vs {}", x.exp());
            }
        }

        #[test]
        fn ln_within_one_ulp_of_libm(x in prop::array::uniform8(1e-300f64..1e300)) {
            let l = same_at_every_width(x, ln);
            for (v, x) in l.iter().zip(x) {
                prop_assert!(ulps(*v, x.ln()) <= 1, "ln({x}) = {v} vs {}", x.ln());
            }
        }

        #[test]
        fn in_range_kernels_have_the_bits_of_the_general_ones(
            x in prop::array::uniform8(-708.0f64..709.78),
            y in prop::array::uniform8(-300.0f64..300.0),
        ) {
            let y = y.map(|v| 10f64.powf(v));
            for (a, b) in exp_in_range(F64x8Fma(x)).0.iter().zip(exp(F64x8Fma(x)).0) {
                prop_assert_eq!(a.to_bits(), b.to_bits());
            }
            for (a, b) in ln_normal(F64x8Fma(y)).0.iter().zip(ln(F64x8Fma(y)).0) {
                prop_assert_eq!(a.to_bits(), b.to_bits());
            }
        }

        #[test]
        fn exp_near_zero_has_the_bits_of_exp_in_range(
            x in prop::array::uniform8(-EXP_NEAR_ZERO..=EXP_NEAR_ZERO),
        ) {
            let x8 = F64x8Fma(x);
            for (a, b) in exp_near_zero(x8).0.iter().zip(exp_in_range(x8).0) {
                prop_assert_eq!(a.to_bits(), b.to_bits());
            }
            // and the ends, zeros and the smallest magnitudes
            let ends = F64x8Fma([
                EXP_NEAR_ZERO, -EXP_NEAR_ZERO, 0.0, -0.0, 5e-324, -5e-324, 1e-300, -1e-17,
            ]);
            prop_assert_eq!(exp_near_zero(ends).0.map(f64::to_bits), exp_in_range(ends).0.map(f64::to_bits));
        }

        #[test]
        fn ln_near_one_within_one_ulp(x in prop::array::uniform8(0.5f64..2.0)) {
            let l = same_at_every_width(x, ln);
            for (v, x) in l.iter().zip(x) {
                prop_assert!(ulps(*v, x.ln()) <= 1, "ln({x}) = {v} vs {}", x.ln());
            }
        }
    }
}
