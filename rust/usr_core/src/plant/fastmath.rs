//! Four-lane `exp` and `ln` (and `pow = exp(a ln x)`) with run-time CPU dispatch: AVX2 where
//! the CPU has it, a portable build of the same operations elsewhere.
//!
//! The fixed-time ESO (Eq. 19-20) evaluates `|e|^q`, `|e|^lam` and `exp(-b |e|)` for every
//! joint at every RK4 stage: with libm's scalar `pow` that was 63 % of the paper stack's step
//! time (perf, `examples/profile_step.rs`). The observer computes them four joints at a time
//! through [`Lanes4`]: [`Avx2`] (intrinsics; with the default exponents one `ln` and two `exp`
//! per block of four joints or of four robots, instead of six `powf` and one `exp` per joint) or
//! [`Scalar`] (straight-line code, no branches, shared with the AVX2 path operation for
//! operation).
//!
//! * Algorithms: `exp` by fdlibm's Cody-Waite reduction by `ln 2` (as in `e_exp.c`) and the
//!   degree-13 Taylor polynomial on `|r| <= ln(2)/2` (no division; Estrin's scheme); `ln` as fdlibm's `e_log.c` (reduction to `[sqrt(1/2), sqrt(2))`, the degree-14 odd
//!   Remez polynomial in `s = f / (2 + f)`), the public-domain reference behind most libms.
//!   Error against the correctly rounded result: below 1 ulp for both (tested against the
//!   system libm on wide random inputs: `exp`, `ln` within 1 ulp; `pow = exp(a ln x)` within a
//!   relative `(2 + |a ln x|) 2^-52`, e.g. 5e-15 for `|e| = 1e-6`, `a = 1`; see the tests).
//! * Special values: `exp(x) = 0` for `x < -708` (libm returns a subnormal there: the results
//!   differ by less than `2.3e-308`), `exp(+inf) = inf`, `exp(nan) = nan`; `ln(0) = -inf`,
//!   `ln(x < 0) = nan`, `ln(inf) = inf`, subnormal inputs handled exactly.
//! * **No fused multiply-add**, on purpose: the AVX2 path (selected at run time with
//!   `is_x86_feature_detected!`) and the portable path (SSE2 on any x86-64, or any other
//!   architecture) perform the same IEEE operations in the same order, so they give the same
//!   bits. The observer on the `portable` dispatch path ([`crate::plant::dispatch`]) runs these,
//!   so its results are identical on every machine, whatever its vector units, and for any
//!   batch size or thread count.
//!
//! * [`fused`]: the same algorithms with fused multiply-adds, generic over the lane count, for
//!   the FMA dispatch paths ([`crate::plant::dispatch`]).
//!
//! The `fast_math = false` configuration key switches the simulator back to libm `powf`/`exp`
//! (the straightforward path), against which the tests compare the fast path.

pub mod fused;

const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01;
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
const INV_LN2: f64 = std::f64::consts::LOG2_E;
/// `1.5 * 2^52`: adding and subtracting it rounds a double of magnitude < 2^51 to an integer
/// (round half to even) and leaves that integer in the low mantissa bits.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// `1/k!`, k = 2..13, rounded to double: the Taylor polynomial of `e^r` on the reduced range
/// `|r| <= ln(2)/2` (truncation error `r^14/14! < 4.3e-18`). A polynomial, not fdlibm's
/// rational form: no division, which is slow on the vector units (13+ cycles per `vdivpd`).
const EXP_C: [f64; 12] = [
    0.5,
    0.166_666_666_666_666_66,
    0.041_666_666_666_666_664,
    0.008_333_333_333_333_333,
    0.001_388_888_888_888_889,
    0.000_198_412_698_412_698_4,
    2.480_158_730_158_73e-05,
    2.755_731_922_398_589_3e-06,
    2.755_731_922_398_589e-07,
    2.505_210_838_544_172e-08,
    2.087_675_698_786_81e-09,
    1.605_904_383_682_161_3e-10,
];

const LG1: f64 = 6.666_666_666_666_735_130e-01;
const LG2: f64 = 3.999_999_999_940_941_908e-01;
const LG3: f64 = 2.857_142_874_366_239_149e-01;
const LG4: f64 = 2.222_219_843_214_978_396e-01;
const LG5: f64 = 1.818_357_216_161_805_012e-01;
const LG6: f64 = 1.531_383_769_920_937_332e-01;
const LG7: f64 = 1.479_819_860_511_658_591e-01;

/// `e^x`, below 1 ulp of error; 0 for `x < -708`.
#[inline(always)]
#[must_use]
pub fn exp(x: f64) -> f64 {
    // clamp so that the integer part stays in range; the selects at the end fix the ends
    let xc = x.clamp(-708.0, 709.782_712_893_384);
    let t = xc * INV_LN2 + ROUND_MAGIC;
    let k = t - ROUND_MAGIC;
    #[allow(clippy::cast_possible_wrap)]
    let ki = (t.to_bits() as i64).wrapping_sub(ROUND_MAGIC.to_bits() as i64);
    let r = (xc - k * LN2_HI) - k * LN2_LO;
    // e^r = 1 + r + r^2 q(r), q = 1/2! + r/3! + ... + r^11/13! by Estrin's scheme (a short
    // dependency chain: the step is latency-bound)
    let r2 = r * r;
    let r4 = r2 * r2;
    let a = [0, 2, 4, 6, 8, 10].map(|i| EXP_C[i] + r * EXP_C[i + 1]);
    let b = [a[0] + r2 * a[1], a[2] + r2 * a[3], a[4] + r2 * a[5]];
    let q = (b[0] + r4 * b[1]) + (r4 * r4) * b[2];
    let y = 1.0 + (r + r2 * q);
    // 2^(k-1) * 2 keeps the exponent field in range for k = 1024 (x near ln(MAX))
    #[allow(clippy::cast_sign_loss)]
    let scale = f64::from_bits((ki.wrapping_add(1022) as u64) << 52);
    let v = y * scale * 2.0;
    let v = if x < -708.0 { 0.0 } else { v };
    let v = if x > 709.782_712_893_384 {
        f64::INFINITY
    } else {
        v
    };
    if x.is_nan() {
        x
    } else {
        v
    }
}

/// Natural logarithm, below 1 ulp of error.
#[inline(always)]
#[must_use]
pub fn ln(x: f64) -> f64 {
    // subnormals: scale by 2^54 first
    let sub = x < f64::MIN_POSITIVE;
    let xs = if sub { x * 18_014_398_509_481_984.0 } else { x };
    let bits = xs.to_bits();
    #[allow(clippy::cast_possible_wrap)]
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023 - if sub { 54 } else { 0 };
    // mantissa in [1, 2), then moved to [sqrt(1/2), sqrt(2))
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    let big = m > std::f64::consts::SQRT_2;
    let m = if big { m * 0.5 } else { m };
    e += i64::from(big);
    // exact integer -> double through the magic constant (the same operations as the AVX2 path)
    let ef = f64::from_bits(ROUND_MAGIC.to_bits().wrapping_add(e as u64)) - ROUND_MAGIC;
    let f = m - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let v = ef * LN2_HI - ((hfsq - (s * (hfsq + r) + ef * LN2_LO)) - f);
    let v = if x == 0.0 { f64::NEG_INFINITY } else { v };
    let v = if x == f64::INFINITY { x } else { v };
    if x < 0.0 || x.is_nan() {
        f64::NAN
    } else {
        v
    }
}

/// `x^a` for `x >= 0` as `exp(a ln x)` (`0^a = 0` for `a > 0`). For `x < 0` the result is NaN
/// (the callers pass magnitudes).
#[inline(always)]
#[must_use]
pub fn pow(x: f64, a: f64) -> f64 {
    exp(a * ln(x))
}

/// Four-lane `exp`/`ln`: the portable implementation ([`Scalar`]) and the AVX2 one ([`Avx2`]),
/// bit-identical to each other (tested). Kernels are written generically over this trait and
/// instantiated once per implementation; [`avx2_available`] picks one at run time.
pub trait Lanes4 {
    /// `[exp(x_0), .., exp(x_3)]`.
    fn exp4(x: [f64; 4]) -> [f64; 4];
    /// `[ln(x_0), .., ln(x_3)]`.
    fn ln4(x: [f64; 4]) -> [f64; 4];
}

/// The portable four-lane implementation (scalar code, SSE2 on x86-64).
#[derive(Clone, Copy, Debug)]
pub struct Scalar;

impl Lanes4 for Scalar {
    #[inline(always)]
    fn exp4(x: [f64; 4]) -> [f64; 4] {
        x.map(exp)
    }
    #[inline(always)]
    fn ln4(x: [f64; 4]) -> [f64; 4] {
        x.map(ln)
    }
}

/// The AVX2 four-lane implementation. Only call its methods from code compiled with AVX2
/// enabled, after [`avx2_available`] returned true.
#[derive(Clone, Copy, Debug)]
pub struct Avx2;

#[cfg(x86_simd)]
impl Lanes4 for Avx2 {
    #[inline(always)]
    fn exp4(x: [f64; 4]) -> [f64; 4] {
        // SAFETY: `Avx2` is only used after `avx2_available()` (see the type's docs).
        unsafe { avx2::exp4(x) }
    }
    #[inline(always)]
    fn ln4(x: [f64; 4]) -> [f64; 4] {
        // SAFETY: as above.
        unsafe { avx2::ln4(x) }
    }
}

#[cfg(not(x86_simd))]
impl Lanes4 for Avx2 {
    fn exp4(x: [f64; 4]) -> [f64; 4] {
        Scalar::exp4(x)
    }
    fn ln4(x: [f64; 4]) -> [f64; 4] {
        Scalar::ln4(x)
    }
}

/// [`Avx2::exp4`] for callers that are themselves compiled with AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn avx2_exp4(x: [f64; 4]) -> [f64; 4] {
    avx2::exp4(x)
}

/// [`Avx2::ln4`] for callers that are themselves compiled with AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn avx2_ln4(x: [f64; 4]) -> [f64; 4] {
    avx2::ln4(x)
}

/// AVX2 versions of [`exp`] and [`ln`]: the same IEEE operations in the same order.
#[cfg(x86_simd)]
#[allow(clippy::cast_possible_wrap)]
mod avx2 {
    use super::{EXP_C, INV_LN2, LG1, LG2, LG3, LG4, LG5, LG6, LG7, LN2_HI, LN2_LO, ROUND_MAGIC};
    use std::arch::x86_64::{
        __m256d, _mm256_add_epi64, _mm256_add_pd, _mm256_and_pd, _mm256_and_si256,
        _mm256_blendv_pd, _mm256_castpd_si256, _mm256_castsi256_pd, _mm256_cmp_pd, _mm256_div_pd,
        _mm256_loadu_pd, _mm256_max_pd, _mm256_min_pd, _mm256_mul_pd, _mm256_or_pd,
        _mm256_or_si256, _mm256_set1_epi64x, _mm256_set1_pd, _mm256_setzero_pd, _mm256_slli_epi64,
        _mm256_srli_epi64, _mm256_storeu_pd, _mm256_sub_epi64, _mm256_sub_pd, _CMP_EQ_OQ,
        _CMP_GT_OQ, _CMP_LT_OQ, _CMP_UNORD_Q,
    };

    #[inline(always)]
    fn s(v: f64) -> __m256d {
        // SAFETY: only reached from AVX2-enabled callers.
        unsafe { _mm256_set1_pd(v) }
    }

    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn exp4(x: [f64; 4]) -> [f64; 4] {
        let xv = _mm256_loadu_pd(x.as_ptr());
        let hi_lim = 709.782_712_893_384;
        // clamp (x is not NaN in the lanes whose result is kept)
        let xc = _mm256_min_pd(_mm256_max_pd(xv, s(-708.0)), s(hi_lim));
        let t = _mm256_add_pd(_mm256_mul_pd(xc, s(INV_LN2)), s(ROUND_MAGIC));
        let k = _mm256_sub_pd(t, s(ROUND_MAGIC));
        let ki = _mm256_sub_epi64(
            _mm256_castpd_si256(t),
            _mm256_set1_epi64x(ROUND_MAGIC.to_bits() as i64),
        );
        let r = _mm256_sub_pd(
            _mm256_sub_pd(xc, _mm256_mul_pd(k, s(LN2_HI))),
            _mm256_mul_pd(k, s(LN2_LO)),
        );
        let r2 = _mm256_mul_pd(r, r);
        let r4 = _mm256_mul_pd(r2, r2);
        let a = [0, 2, 4, 6, 8, 10]
            .map(|i| _mm256_add_pd(s(EXP_C[i]), _mm256_mul_pd(r, s(EXP_C[i + 1]))));
        let b = [
            _mm256_add_pd(a[0], _mm256_mul_pd(r2, a[1])),
            _mm256_add_pd(a[2], _mm256_mul_pd(r2, a[3])),
            _mm256_add_pd(a[4], _mm256_mul_pd(r2, a[5])),
        ];
        let q = _mm256_add_pd(
            _mm256_add_pd(b[0], _mm256_mul_pd(r4, b[1])),
            _mm256_mul_pd(_mm256_mul_pd(r4, r4), b[2]),
        );
        let y = _mm256_add_pd(s(1.0), _mm256_add_pd(r, _mm256_mul_pd(r2, q)));
        let scale = _mm256_castsi256_pd(_mm256_slli_epi64::<52>(_mm256_add_epi64(
            ki,
            _mm256_set1_epi64x(1022),
        )));
        let mut v = _mm256_mul_pd(_mm256_mul_pd(y, scale), s(2.0));
        v = _mm256_blendv_pd(
            v,
            _mm256_setzero_pd(),
            _mm256_cmp_pd::<_CMP_LT_OQ>(xv, s(-708.0)),
        );
        v = _mm256_blendv_pd(
            v,
            s(f64::INFINITY),
            _mm256_cmp_pd::<_CMP_GT_OQ>(xv, s(hi_lim)),
        );
        v = _mm256_blendv_pd(v, xv, _mm256_cmp_pd::<_CMP_UNORD_Q>(xv, xv));
        let mut out = [0.0; 4];
        _mm256_storeu_pd(out.as_mut_ptr(), v);
        out
    }

    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn ln4(x: [f64; 4]) -> [f64; 4] {
        let xv = _mm256_loadu_pd(x.as_ptr());
        let sub = _mm256_cmp_pd::<_CMP_LT_OQ>(xv, s(f64::MIN_POSITIVE));
        let xs = _mm256_blendv_pd(xv, _mm256_mul_pd(xv, s(18_014_398_509_481_984.0)), sub);
        let bits = _mm256_castpd_si256(xs);
        let ex = _mm256_and_si256(_mm256_srli_epi64::<52>(bits), _mm256_set1_epi64x(0x7ff));
        // e = ex - 1023 - (sub ? 54 : 0); the sub mask is all ones (-1) in its lanes
        let sub54 = _mm256_and_si256(_mm256_castpd_si256(sub), _mm256_set1_epi64x(54));
        let e = _mm256_sub_epi64(_mm256_sub_epi64(ex, _mm256_set1_epi64x(1023)), sub54);
        let m = _mm256_castsi256_pd(_mm256_or_si256(
            _mm256_and_si256(bits, _mm256_set1_epi64x(0x000f_ffff_ffff_ffff)),
            _mm256_set1_epi64x(0x3ff0_0000_0000_0000),
        ));
        let big = _mm256_cmp_pd::<_CMP_GT_OQ>(m, s(std::f64::consts::SQRT_2));
        let m = _mm256_blendv_pd(m, _mm256_mul_pd(m, s(0.5)), big);
        // e += big (the mask is -1 in its lanes)
        let e = _mm256_sub_epi64(e, _mm256_castpd_si256(big));
        let ef = _mm256_sub_pd(
            _mm256_castsi256_pd(_mm256_add_epi64(
                _mm256_set1_epi64x(ROUND_MAGIC.to_bits() as i64),
                e,
            )),
            s(ROUND_MAGIC),
        );
        let f = _mm256_sub_pd(m, s(1.0));
        let hfsq = _mm256_mul_pd(_mm256_mul_pd(s(0.5), f), f);
        let sv = _mm256_div_pd(f, _mm256_add_pd(s(2.0), f));
        let z = _mm256_mul_pd(sv, sv);
        let w = _mm256_mul_pd(z, z);
        let t1 = _mm256_mul_pd(
            w,
            _mm256_add_pd(
                s(LG2),
                _mm256_mul_pd(w, _mm256_add_pd(s(LG4), _mm256_mul_pd(w, s(LG6)))),
            ),
        );
        let t2 = _mm256_mul_pd(
            z,
            _mm256_add_pd(
                s(LG1),
                _mm256_mul_pd(
                    w,
                    _mm256_add_pd(
                        s(LG3),
                        _mm256_mul_pd(w, _mm256_add_pd(s(LG5), _mm256_mul_pd(w, s(LG7)))),
                    ),
                ),
            ),
        );
        let r = _mm256_add_pd(t2, t1);
        let inner = _mm256_add_pd(
            _mm256_mul_pd(sv, _mm256_add_pd(hfsq, r)),
            _mm256_mul_pd(ef, s(LN2_LO)),
        );
        let mut v = _mm256_sub_pd(
            _mm256_mul_pd(ef, s(LN2_HI)),
            _mm256_sub_pd(_mm256_sub_pd(hfsq, inner), f),
        );
        v = _mm256_blendv_pd(
            v,
            s(f64::NEG_INFINITY),
            _mm256_cmp_pd::<_CMP_EQ_OQ>(xv, s(0.0)),
        );
        v = _mm256_blendv_pd(v, xv, _mm256_cmp_pd::<_CMP_EQ_OQ>(xv, s(f64::INFINITY)));
        let bad = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_LT_OQ>(xv, s(0.0)),
            _mm256_cmp_pd::<_CMP_UNORD_Q>(xv, xv),
        );
        v = _mm256_blendv_pd(v, s(f64::NAN), bad);
        let _ = _mm256_and_pd;
        let mut out = [0.0; 4];
        _mm256_storeu_pd(out.as_mut_ptr(), v);
        out
    }
}

static FORCE_PORTABLE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Force the portable path even where AVX2 exists (`true`), or go back to run-time detection.
/// Both paths give the same bits; this exists so that tests and benchmarks can compare them.
pub fn set_force_portable(on: bool) {
    FORCE_PORTABLE.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// Whether the AVX2 code path is used: the CPU has AVX2 (detected once, at first use), the
/// environment variable `USR_GYM_NO_AVX2` was not set at that time, and
/// [`set_force_portable`] is not on.
#[must_use]
pub fn avx2_available() -> bool {
    #[cfg(x86_simd)]
    {
        use std::sync::OnceLock;
        static AVX2: OnceLock<bool> = OnceLock::new();
        let detected = *AVX2.get_or_init(|| {
            std::env::var_os("USR_GYM_NO_AVX2").is_none()
                && std::arch::is_x86_feature_detected!("avx2")
        });
        detected && !FORCE_PORTABLE.load(std::sync::atomic::Ordering::Relaxed)
    }
    #[cfg(not(x86_simd))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The distance of `a` and `b` in units in the last place (0 when equal).
    pub(super) fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        let (ia, ib) = (a.to_bits() as i64, b.to_bits() as i64);
        (ia - ib).unsigned_abs()
    }

    #[test]
    fn exp_special_values() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(710.0), f64::INFINITY);
        assert_eq!(exp(-709.0), 0.0);
        assert!(exp(f64::NAN).is_nan());
        assert!(exp(709.78).is_finite());
        assert!(ulps(exp(709.78), 709.78f64.exp()) <= 1);
        assert!(ulps(exp(-707.9), (-707.9f64).exp()) <= 1);
        assert!(ulps(exp(1.0), std::f64::consts::E) <= 1);
    }

    #[test]
    fn ln_special_values() {
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert_eq!(ln(f64::INFINITY), f64::INFINITY);
        assert!(ln(-1.0).is_nan());
        assert!(ln(f64::NAN).is_nan());
        assert!(ulps(ln(std::f64::consts::E), 1.0) <= 1);
        for x in [5e-324, 1e-310, 2.2e-308, f64::MIN_POSITIVE, f64::MAX] {
            assert!(ulps(ln(x), x.ln()) <= 1, "{x}: {} vs {}", ln(x), x.ln());
        }
        assert_eq!(pow(0.0, 0.95), 0.0);
    }

    #[test]
    fn exp_and_ln_within_one_ulp_on_a_dense_sweep() {
        let mut worst = (0, 0);
        for i in 0..200_000 {
            let x = -700.0 + 1409.0 * f64::from(i) / 200_000.0;
            worst.0 = worst.0.max(ulps(exp(x), x.exp()));
            let y = 10f64.powf(-300.0 + 600.0 * f64::from(i) / 200_000.0);
            worst.1 = worst.1.max(ulps(ln(y), y.ln()));
        }
        // libm itself is not correctly rounded; the two can differ by 1 ulp each way
        assert!(worst.0 <= 1 && worst.1 <= 1, "worst ulps {worst:?}");
    }

    proptest! {
        #[test]
        fn exp_matches_libm(x in -708.0f64..709.7) {
            prop_assert!(ulps(exp(x), x.exp()) <= 1);
        }

        #[test]
        fn ln_matches_libm(x in 1e-300f64..1e300) {
            prop_assert!(ulps(ln(x), x.ln()) <= 1);
        }

        /// `pow = exp(a ln x)`: the 1-ulp error of `ln x` is scaled by `a ln x`, so the
        /// relative error is below `(2 + |a ln x|) 2^-52` (1.2e-14 at `|a ln x| = 50`).
        #[test]
        fn pow_matches_libm(lx in -12.0f64..3.0, a in 0.1f64..5.0) {
            let x = 10f64.powf(lx);
            let (f, s) = (pow(x, a), x.powf(a));
            let tol = (2.0 + (a * x.ln()).abs()) * f64::EPSILON;
            prop_assert!(((f - s) / s).abs() < tol, "{x}^{a}: {f} vs {s}");
        }

        /// The AVX2 and the portable implementation give the same bits.
        #[test]
        fn avx2_is_bit_identical_to_scalar(
            xs in proptest::array::uniform4(-800.0f64..800.0),
            ys in proptest::array::uniform4(-30.0f64..30.0),
        ) {
            if avx2_available() {
                let ys = ys.map(|v| 10f64.powf(v));
                let bits = |v: [f64; 4]| v.map(f64::to_bits);
                prop_assert_eq!(bits(Avx2::exp4(xs)), bits(Scalar::exp4(xs)));
                prop_assert_eq!(bits(Avx2::ln4(ys)), bits(Scalar::ln4(ys)));
                prop_assert_eq!(bits(Avx2::ln4(xs)).map(|b| f64::from_bits(b).is_nan()),
                                bits(Scalar::ln4(xs)).map(|b| f64::from_bits(b).is_nan()));
            }
        }
    }
}
