//! The `psi` terms (20) of the fixed-time ESO, a block of values at a time: the unfused portable
//! kernel and its AVX2 build (the same IEEE operations in the same order, identical bits; tested
//! in the parent module), the `portable` dispatch path's; and [`psi_fused`], the same algorithm
//! with fused multiply-adds at any lane count, the FMA paths'. With the default exponents one
//! `ln |e|` and two `exp` per block
//! (`xi_1` and channel 1; channels 2 and 3 from channel 1's power by the homogeneous-weight
//! chain, `|e|^lam` from `|e|^q`): docs/model.md, fast numerics.

use super::Channel;
#[cfg(x86_simd)]
use crate::plant::fastmath;
use crate::plant::fastmath::{fused, Avx2, Lanes4, Scalar};
use crate::plant::simd::{F64x4Fma, F64x8Fma, Real};

/// Constants of `psi` (20) for the 4-lane kernel.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Psi4Consts {
    /// `c_1 == 1` (then `|e|^c_1 = |e|` exactly, no `exp`).
    pub(super) xi_c1: bool,
    pub(super) xa: f64,
    pub(super) xb: f64,
    pub(super) xc: f64,
    pub(super) channels: [Channel; 3],
    /// How `|e|^lam_i` follows from `t = |e|^q_i` for `|e| < 1` (the `lam_in_rule` with `k_1 = 1`).
    pub(super) lam: LamShortcut,
    /// The exponents follow the homogeneous-weight rule ([`homogeneous`]): `|e|^(q_i)` and
    /// `|e|^(p_i k)` of channels 2 and 3 from channel 1's by multiplication, no `exp`.
    pub(super) chain: bool,
    /// [`psi_fused`] may take its inner shortcut ([`inner_fast`]).
    pub(super) inner_fast: bool,
}

/// The smallest `|e|` of [`psi_fused`]'s inner shortcut: below it the `lam` term vanishes
/// ([`LamShortcut::FiveQMinusTwo`]).
const INNER_LO: f64 = 1e-100;
/// The largest `|e|` of the inner shortcut (the largest double below 1).
const INNER_HI: f64 = 1.0 - f64::EPSILON / 2.0;

/// Whether every argument of `exp` in [`psi_fused`] lies in [`fused::exp_in_range`]'s range
/// when `1e-100 <= |e| < 1` (`ln |e|` in `[-230.3, 0)`): `|b_1| <= 708` for `xi_1`'s
/// `exp(-b_1 |e|)`, and `|a| <= 3` for every exponent `a` of an `exp(a ln |e|)` (`q_i`; `lam_i`
/// without a shortcut); and `a_1 >= 0`, `l_(1,i), l_(2,i) >= 0` (the validated gains are), so
/// that `xi_1 > 0` and each channel's bracket is `>= 0`. Then that shortcut skips the clamps
/// and special values of `exp` and `ln`, the outer branch of (20) and the zero tests, and signs
/// `xi_1` once instead of each channel (same bits).
pub(super) fn inner_fast(
    xa: f64,
    xb: f64,
    channels: &[Channel; 3],
    chain: bool,
    lam: LamShortcut,
) -> bool {
    let ok = |a: f64| a.abs() <= 3.0;
    let used = if chain { 1 } else { 3 };
    xa >= 0.0
        && channels.iter().all(|c| c.l_1 >= 0.0 && c.l_2 >= 0.0)
        && xb.abs() <= 708.0
        && channels[..used].iter().all(|c| ok(c.q))
        && (lam != LamShortcut::None || channels.iter().all(|c| ok(c.lam)))
}

/// Whether the channels' exponents are the homogeneous weights `q_i = i q_1 - (i - 1)` and
/// `p_i k = i p_1 k - (i - 1)` (to 1e-12; the defaults `q = [0.95, 0.9, 0.85]`,
/// `p = [1.1, 1.2, 1.3]` with `k_1 = 1` are). Then `|e|^(a_i) = |e|^(a_(i-1)) g` with
/// `g = |e|^(a_1) / |e| = |e|^(a_1 - 1)`: one `exp` for the three channels instead of three.
/// The exponents used differ from the configured ones by at most 1e-12 (for the defaults by
/// 1.1e-16, from `2 * 0.95 - 1 != 0.9` in binary), i.e. a relative change of `1e-12 |ln |e||`.
pub(super) fn homogeneous(ch: &[Channel; 3]) -> bool {
    let rule = |a: [f64; 3]| {
        (a[1] - (2.0 * a[0] - 1.0)).abs() <= 1e-12 && (a[2] - (3.0 * a[0] - 2.0)).abs() <= 1e-12
    };
    rule(ch.each_ref().map(|c| c.q)) && rule(ch.each_ref().map(|c| c.pk))
}

/// `|e|^lam` from `t = |e|^q` without another `exp`, where the rule allows it (`k_1 = 1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum LamShortcut {
    /// `lam = 5 q - 2` (rule `5q-2/k`): `|e|^lam = t^5 / e^2`; 0 below `|e| = 1e-100`, where
    /// the term is below 1e-225 and vanishes against `l_1 t` in double precision anyway.
    FiveQMinusTwo,
    /// `lam = q` (rule `q`): `|e|^lam = t`.
    Same,
    /// Any other rule: `exp(lam ln |e|)`.
    None,
}

/// `(psi_1, psi_2, psi_3)` of (20) for four joint errors at once (`k_1 = 1`): one `ln |e|`, one
/// `exp` for `xi_1` (two if `c_1 != 1`) and one per channel, `|e|^a = exp(a ln |e|)` (only
/// channel 1's for homogeneous exponents, [`homogeneous`]), with
/// `|e|^lam` from `|e|^q` where the `lam_in_rule` allows it ([`LamShortcut`]; else one more
/// `exp` per channel). The
/// portable ([`Scalar`]) and the AVX2 ([`Avx2`]) implementation perform the same IEEE
/// operations in the same order (identical bits, tested).
pub(crate) trait PsiKernel: Lanes4 {
    /// The kernel is compiled with FMA, and the observer's RK4 updates fuse their
    /// multiply-adds with it (the bits of the pack's fused lane types).
    const FUSED: bool = false;
    fn psi4(e: [f64; 4], k: &Psi4Consts) -> [[f64; 4]; 3];
    /// Two independent blocks (same bits as two [`PsiKernel::psi4`] calls).
    #[inline(always)]
    fn psi4x2(a: [f64; 4], b: [f64; 4], k: &Psi4Consts) -> [[[f64; 4]; 3]; 2] {
        [Self::psi4(a, k), Self::psi4(b, k)]
    }
}

impl PsiKernel for Scalar {
    #[inline(always)]
    fn psi4(e: [f64; 4], k: &Psi4Consts) -> [[f64; 4]; 3] {
        let r = e.map(f64::abs);
        let outer = r.map(|v| v >= 1.0);
        let lr = Self::ln4(r);
        let rc = if k.xi_c1 {
            r
        } else {
            Self::exp4(lr.map(|v| k.xc * v))
        };
        let mut arg = [0.0; 4];
        for l in 0..4 {
            arg[l] = -k.xb * if outer[l] { rc[l] } else { r[l] };
        }
        let ex = Self::exp4(arg);
        let xi = ex.map(|v| k.xa + (1.0 - k.xa) * v);
        // 1 / e and 1 / e^2, only where the lam shortcut or the exponent chain needs them
        let rinv = if k.lam == LamShortcut::FiveQMinusTwo || k.chain {
            r.map(|v| 1.0 / v)
        } else {
            [0.0; 4]
        };
        let rinv2 = if k.lam == LamShortcut::FiveQMinusTwo {
            rinv.map(|ri| ri * ri)
        } else {
            [0.0; 4]
        };
        let mut p = [[0.0; 4]; 3];
        // the chain's factor |e|^(a_1 - 1) and the previous channel's power
        let mut g = [0.0; 4];
        let mut prev = [0.0; 4];
        for (i, (c, pc)) in k.channels.iter().zip(p.iter_mut()).enumerate() {
            let t1 = if k.chain && i > 0 {
                let mut t = [0.0; 4];
                for l in 0..4 {
                    t[l] = if r[l] < 1e-300 { 0.0 } else { prev[l] * g[l] };
                }
                t
            } else {
                let mut a1 = [0.0; 4];
                for l in 0..4 {
                    a1[l] = if outer[l] { c.pk } else { c.q } * lr[l];
                }
                let t = Self::exp4(a1);
                for l in 0..4 {
                    g[l] = t[l] * rinv[l];
                }
                t
            };
            prev = t1;
            let t2 = match k.lam {
                LamShortcut::FiveQMinusTwo => {
                    let mut t2 = [0.0; 4];
                    for l in 0..4 {
                        let t12 = t1[l] * t1[l];
                        let t15 = (t12 * t12) * t1[l];
                        t2[l] = if r[l] < 1e-100 { 0.0 } else { t15 * rinv2[l] };
                    }
                    t2
                }
                LamShortcut::Same => t1,
                LamShortcut::None => Self::exp4(lr.map(|v| c.lam * v)),
            };
            for l in 0..4 {
                let mag = if outer[l] {
                    xi[l] * c.outer_gain * t1[l]
                } else {
                    xi[l] * (c.l_1 * t1[l] + c.l_2 * t2[l])
                };
                pc[l] = if e[l] == 0.0 { 0.0 } else { mag.copysign(e[l]) };
            }
        }
        p
    }
}

/// `(psi_1, psi_2, psi_3)` of (20) for the lanes of `e` (`k_1 = 1`) in the fused family: the
/// algorithm of [`Scalar`]'s `psi4` (the same shortcuts) with [`fused::exp`], [`fused::ln`] and
/// fused multiply-adds, written once for every lane count (lane `l` has the same bits at every
/// width). Only for code compiled with FMA (the FMA dispatch paths).
#[inline(always)]
pub(super) fn psi_fused<V: Real>(e: V, k: &Psi4Consts) -> [V; 3] {
    let r = V::from_fn(|l| e.lane(l).abs());
    if k.inner_fast && r.all_within(INNER_LO, INNER_HI) {
        return psi_fused_inner(e, r, k);
    }
    psi_fused_general(e, r, k)
}

/// [`psi_fused`] where `1e-100 <= |e| < 1` in every lane and [`inner_fast`] holds: the inner
/// branch of (20) alone, with the unclamped `exp` and `ln` ([`fused::exp_in_range`],
/// [`fused::ln_normal`]). The same operations as [`psi_fused_general`] performs on such lanes
/// (the selects and clamps it skips pass their lanes through), so the same bits (tested).
#[inline(always)]
fn psi_fused_inner<V: Real>(e: V, r: V, k: &Psi4Consts) -> [V; 3] {
    let s = V::splat;
    let lr = fused::ln_normal(r);
    let arg = s(-k.xb) * r;
    // near the estimate (`b_1 |e| <= 0.34` in every lane) `exp` needs no reduction, same bits
    let ex = if arg.all_within(-fused::EXP_NEAR_ZERO, fused::EXP_NEAR_ZERO) {
        fused::exp_near_zero(arg)
    } else {
        fused::exp_in_range(arg)
    };
    let xi = ex.mul_add(s(1.0 - k.xa), s(k.xa));
    // `xi > 0` and each channel's bracket `l_1 t1 + l_2 t2 >= 0` ([`inner_fast`]), so the sign
    // of `e` on `xi` once is the sign on each product: `(-x) y = -(x y)` exactly
    let sxi = V::from_fn(|l| xi.lane(l).copysign(e.lane(l)));
    let (rinv, rinv2) = inverses(r, k);
    let mut p = [s(0.0); 3];
    let (mut g, mut prev) = (s(0.0), s(0.0));
    for (i, (c, pc)) in k.channels.iter().zip(p.iter_mut()).enumerate() {
        let t1 = if k.chain && i > 0 {
            prev * g
        } else {
            let t = fused::exp_in_range(s(c.q) * lr);
            g = t * rinv;
            t
        };
        prev = t1;
        let t2 = match k.lam {
            LamShortcut::FiveQMinusTwo => {
                let t12 = t1 * t1;
                (t12 * t12) * t1 * rinv2
            }
            LamShortcut::Same => t1,
            LamShortcut::None => fused::exp_in_range(s(c.lam) * lr),
        };
        *pc = sxi * t1.mul_add(s(c.l_1), s(c.l_2) * t2);
    }
    p
}

/// `1 / |e|` and `1 / e^2` of the fused kernels, only where the `lam` shortcut or the exponent
/// chain needs them (else zeros).
#[inline(always)]
fn inverses<V: Real>(r: V, k: &Psi4Consts) -> (V, V) {
    let rinv = if k.lam == LamShortcut::FiveQMinusTwo || k.chain {
        V::splat(1.0) / r
    } else {
        V::splat(0.0)
    };
    (rinv, rinv * rinv)
}

/// [`psi_fused`] for any lanes.
#[inline(always)]
fn psi_fused_general<V: Real>(e: V, r: V, k: &Psi4Consts) -> [V; 3] {
    let s = V::splat;
    // lane-wise selects, each one compare and one blend: `a` where `r >= 1` (the outer branch
    // of (20)), and `0` where `r < tiny`
    let outer = |r: V, a: V, b: V| {
        V::from_fn(|l| {
            if r.lane(l) >= 1.0 {
                a.lane(l)
            } else {
                b.lane(l)
            }
        })
    };
    let zero_below =
        |r: V, tiny: f64, b: V| V::from_fn(|l| if r.lane(l) < tiny { 0.0 } else { b.lane(l) });
    let lr = fused::ln(r);
    let rc = if k.xi_c1 { r } else { fused::exp(s(k.xc) * lr) };
    let ex = fused::exp(s(-k.xb) * outer(r, rc, r));
    let xi = ex.mul_add(s(1.0 - k.xa), s(k.xa));
    let (rinv, rinv2) = inverses(r, k);
    let mut p = [s(0.0); 3];
    // the chain's factor |e|^(a_1 - 1) and the previous channel's power
    let (mut g, mut prev) = (s(0.0), s(0.0));
    for (i, (c, pc)) in k.channels.iter().zip(p.iter_mut()).enumerate() {
        let t1 = if k.chain && i > 0 {
            zero_below(r, 1e-300, prev * g)
        } else {
            let t = fused::exp(outer(r, s(c.pk), s(c.q)) * lr);
            g = t * rinv;
            t
        };
        prev = t1;
        let t2 = match k.lam {
            LamShortcut::FiveQMinusTwo => {
                let t12 = t1 * t1;
                zero_below(r, 1e-100, (t12 * t12) * t1 * rinv2)
            }
            LamShortcut::Same => t1,
            LamShortcut::None => fused::exp(s(c.lam) * lr),
        };
        let mag = outer(
            r,
            xi * s(c.outer_gain) * t1,
            xi * t1.mul_add(s(c.l_1), s(c.l_2) * t2),
        );
        let signed = V::from_fn(|l| mag.lane(l).copysign(e.lane(l)));
        *pc = V::from_fn(|l| {
            if e.lane(l) == 0.0 {
                0.0
            } else {
                signed.lane(l)
            }
        });
    }
    p
}

/// The fused 4-lane kernel ([`psi_fused`] at four lanes) for the observer of one robot on the
/// FMA paths (blocks of four joints). Only call it from code compiled with FMA.
#[derive(Clone, Copy, Debug)]
pub(super) struct Fma4;

impl Lanes4 for Fma4 {
    #[inline(always)]
    fn exp4(x: [f64; 4]) -> [f64; 4] {
        fused::exp(F64x4Fma(x)).0
    }
    #[inline(always)]
    fn ln4(x: [f64; 4]) -> [f64; 4] {
        fused::ln(F64x4Fma(x)).0
    }
}

impl PsiKernel for Fma4 {
    const FUSED: bool = true;
    #[inline(always)]
    fn psi4(e: [f64; 4], k: &Psi4Consts) -> [[f64; 4]; 3] {
        psi_fused(F64x4Fma(e), k).map(|v| v.0)
    }
    /// The two blocks as one 8-lane kernel call: lane-wise, so the bits of two 4-lane calls
    /// (whichever branch each block would have taken: the inner and the general branch agree
    /// on inner lanes), with the two 256-bit halves as independent chains.
    #[inline(always)]
    fn psi4x2(a: [f64; 4], b: [f64; 4], k: &Psi4Consts) -> [[[f64; 4]; 3]; 2] {
        let mut wide = F64x8Fma([0.0; 8]);
        wide.0[..4].copy_from_slice(&a);
        wide.0[4..].copy_from_slice(&b);
        let p = psi_fused(wide, k);
        let half = |v: &F64x8Fma, h: usize| -> [f64; 4] { std::array::from_fn(|l| v.0[4 * h + l]) };
        [
            [half(&p[0], 0), half(&p[1], 0), half(&p[2], 0)],
            [half(&p[0], 1), half(&p[1], 1), half(&p[2], 1)],
        ]
    }
}

#[cfg(not(x86_simd))]
impl PsiKernel for Avx2 {
    fn psi4(e: [f64; 4], k: &Psi4Consts) -> [[f64; 4]; 3] {
        Scalar::psi4(e, k)
    }
}

#[cfg(x86_simd)]
impl PsiKernel for Avx2 {
    #[inline(always)]
    fn psi4(e: [f64; 4], k: &Psi4Consts) -> [[f64; 4]; 3] {
        // SAFETY: `Avx2` is only used after `fastmath::avx2_available()`.
        unsafe { psi4_avx2(e, k) }
    }
    #[inline(always)]
    fn psi4x2(a: [f64; 4], b: [f64; 4], k: &Psi4Consts) -> [[[f64; 4]; 3]; 2] {
        // SAFETY: as above.
        unsafe { psi_avx2_streams::<2>([a, b], k) }
    }
}

/// The AVX2 build of [`Scalar`]'s `psi4`, operation for operation.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn psi4_avx2(e: [f64; 4], k: &Psi4Consts) -> [[f64; 4]; 3] {
    psi_avx2_streams::<1>([e], k)[0]
}

/// [`psi4_avx2`] of `S` independent blocks at once, every operation issued for all `S` before
/// the next: the kernel is a long dependency chain (`ln`, then `exp`), and `S = 2` lets the
/// out-of-order core overlap two chains. Each block gets the bits `psi4_avx2` gives it.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn psi_avx2_streams<const S: usize>(e: [[f64; 4]; S], k: &Psi4Consts) -> [[[f64; 4]; 3]; S] {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_and_pd, _mm256_andnot_pd, _mm256_blendv_pd, _mm256_cmp_pd,
        _mm256_div_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_or_pd, _mm256_set1_pd,
        _mm256_setzero_pd, _mm256_storeu_pd, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_LT_OQ,
    };
    // `each!(s => expr)`: `[expr(0), .., expr(S - 1)]`
    macro_rules! each {
        ($s:ident => $e:expr) => {
            std::array::from_fn::<_, S, _>(|$s| $e)
        };
    }
    let ld = |v: [f64; 4]| -> __m256d { _mm256_loadu_pd(v.as_ptr()) };
    let st = |v: __m256d| -> [f64; 4] {
        let mut o = [0.0; 4];
        _mm256_storeu_pd(o.as_mut_ptr(), v);
        o
    };
    let ev: [__m256d; S] = each!(s => ld(e[s]));
    let sign = _mm256_set1_pd(-0.0);
    let r: [__m256d; S] = each!(s => _mm256_andnot_pd(sign, ev[s]));
    let outer: [__m256d; S] = each!(s => _mm256_cmp_pd::<_CMP_GE_OQ>(r[s], _mm256_set1_pd(1.0)));
    let zero_e: [__m256d; S] = each!(s => _mm256_cmp_pd::<_CMP_EQ_OQ>(ev[s], _mm256_setzero_pd()));
    let lr: [__m256d; S] = each!(s => ld(fastmath::avx2_ln4(st(r[s]))));
    let rc: [__m256d; S] = if k.xi_c1 {
        r
    } else {
        each!(s => ld(fastmath::avx2_exp4(st(_mm256_mul_pd(_mm256_set1_pd(k.xc), lr[s])))))
    };
    let arg: [__m256d; S] = each!(s => _mm256_mul_pd(
        _mm256_set1_pd(-k.xb),
        _mm256_blendv_pd(r[s], rc[s], outer[s])
    ));
    let ex: [__m256d; S] = each!(s => ld(fastmath::avx2_exp4(st(arg[s]))));
    let xi: [__m256d; S] = each!(s => _mm256_add_pd(
        _mm256_set1_pd(k.xa),
        _mm256_mul_pd(_mm256_set1_pd(1.0 - k.xa), ex[s])
    ));
    let esign: [__m256d; S] = each!(s => _mm256_and_pd(sign, ev[s]));
    // 1 / e and 1 / e^2, only where the lam shortcut or the exponent chain needs them
    let rinv: [__m256d; S] = if k.lam == LamShortcut::FiveQMinusTwo || k.chain {
        each!(s => _mm256_div_pd(_mm256_set1_pd(1.0), r[s]))
    } else {
        [_mm256_setzero_pd(); S]
    };
    let rinv2: [__m256d; S] = if k.lam == LamShortcut::FiveQMinusTwo {
        each!(s => _mm256_mul_pd(rinv[s], rinv[s]))
    } else {
        [_mm256_setzero_pd(); S]
    };
    let tiny: [__m256d; S] = each!(s => _mm256_cmp_pd::<_CMP_LT_OQ>(r[s], _mm256_set1_pd(1e-100)));
    let tiny_chain: [__m256d; S] =
        each!(s => _mm256_cmp_pd::<_CMP_LT_OQ>(r[s], _mm256_set1_pd(1e-300)));
    let mut p = [[[0.0; 4]; 3]; S];
    let mut g = [_mm256_setzero_pd(); S];
    let mut prev = [_mm256_setzero_pd(); S];
    for (i, c) in k.channels.iter().enumerate() {
        let t1: [__m256d; S] = if k.chain && i > 0 {
            each!(s => _mm256_blendv_pd(
                _mm256_mul_pd(prev[s], g[s]),
                _mm256_setzero_pd(),
                tiny_chain[s]
            ))
        } else {
            let a1: [__m256d; S] = each!(s => _mm256_mul_pd(
                _mm256_blendv_pd(_mm256_set1_pd(c.q), _mm256_set1_pd(c.pk), outer[s]),
                lr[s]
            ));
            let t: [__m256d; S] = each!(s => ld(fastmath::avx2_exp4(st(a1[s]))));
            g = each!(s => _mm256_mul_pd(t[s], rinv[s]));
            t
        };
        prev = t1;
        let t2: [__m256d; S] = match k.lam {
            LamShortcut::FiveQMinusTwo => each!(s => {
                let t12 = _mm256_mul_pd(t1[s], t1[s]);
                let t15 = _mm256_mul_pd(_mm256_mul_pd(t12, t12), t1[s]);
                _mm256_blendv_pd(_mm256_mul_pd(t15, rinv2[s]), _mm256_setzero_pd(), tiny[s])
            }),
            LamShortcut::Same => t1,
            LamShortcut::None => {
                each!(s => ld(fastmath::avx2_exp4(st(_mm256_mul_pd(_mm256_set1_pd(c.lam), lr[s])))))
            }
        };
        for (s, ps) in p.iter_mut().enumerate() {
            let mag_out = _mm256_mul_pd(_mm256_mul_pd(xi[s], _mm256_set1_pd(c.outer_gain)), t1[s]);
            let mag_in = _mm256_mul_pd(
                xi[s],
                _mm256_add_pd(
                    _mm256_mul_pd(_mm256_set1_pd(c.l_1), t1[s]),
                    _mm256_mul_pd(_mm256_set1_pd(c.l_2), t2[s]),
                ),
            );
            let mag = _mm256_blendv_pd(mag_in, mag_out, outer[s]);
            let signed = _mm256_or_pd(_mm256_andnot_pd(sign, mag), esign[s]);
            ps[i] = st(_mm256_blendv_pd(signed, _mm256_setzero_pd(), zero_e[s]));
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::fixed_time::LamInRule;
    use crate::control::observer::{JointModel, Observer, ObserverParams};
    use crate::plant::simd::F64x8Fma;
    use proptest::prelude::*;

    proptest! {
        /// The inner shortcut has the bits of the general kernel wherever it is taken, for the
        /// three `lam` rules, with and without the exponent chain and for `c_1 != 1`; a lane
        /// outside `[1e-100, 1)` sends the block to the general kernel.
        #[test]
        fn inner_shortcut_has_the_bits_of_the_general_kernel(
            log_e in prop::array::uniform8(-99.9f64..-1e-9),
            signs in prop::array::uniform8(proptest::bool::ANY),
            rule in 0usize..3,
            homogeneous_exponents in proptest::bool::ANY,
            c_1 in proptest::sample::select(vec![1.0, 0.7]),
        ) {
            let lam_in_rule = [LamInRule::FiveQMinusTwoOverK, LamInRule::Q, LamInRule::Explicit][rule];
            let (q, p) = if homogeneous_exponents {
                ([0.95, 0.9, 0.85], [1.1, 1.2, 1.3])
            } else {
                ([0.95, 0.8, 0.9], [1.1, 1.5, 1.3])
            };
            let params = ObserverParams { c_1, lam_in_rule, lam_in: [1.5, 1.4, 1.3], q, p, ..ObserverParams::default() };
            let obs = Observer::new(9, &params, JointModel::from_physical(1.0, 0.14, 0.5, 3.0)).unwrap();
            let k = obs.psi_consts();
            prop_assert!(k.inner_fast);
            let e = F64x8Fma(std::array::from_fn(|l| {
                let v = 10f64.powf(log_e[l]);
                if signs[l] { v } else { -v }
            }));
            let r = F64x8Fma(e.0.map(f64::abs));
            prop_assert!(r.all_within(INNER_LO, INNER_HI));
            let bits = |p: [F64x8Fma; 3]| p.map(|v| v.0.map(f64::to_bits));
            let general = bits(psi_fused_general(e, r, &k));
            prop_assert_eq!(bits(psi_fused_inner(e, r, &k)), general);
            prop_assert_eq!(bits(psi_fused(e, &k)), general);
            // both ways of xi_1's exp: every lane near 0 (no reduction), or one at 0.5
            for v in [1e-3, 0.5] {
                let mut e2 = e.0.map(|x| x.clamp(-1e-3, 1e-3));
                e2[5] = if signs[5] { v } else { -v };
                let (e2, r2) = (F64x8Fma(e2), F64x8Fma(e2.map(f64::abs)));
                prop_assert_eq!(bits(psi_fused_inner(e2, r2, &k)), bits(psi_fused_general(e2, r2, &k)));
            }
            // one lane at |e| >= 1 (or 0): the block takes the general kernel
            for v in [1.0, 2.5, 0.0, 1e-101] {
                let mut e2 = e;
                e2.0[3] = v;
                let r2 = F64x8Fma(e2.0.map(f64::abs));
                prop_assert!(!r2.all_within(INNER_LO, INNER_HI));
                prop_assert_eq!(bits(psi_fused(e2, &k)), bits(psi_fused_general(e2, r2, &k)));
            }
        }
    }

    #[test]
    fn inner_shortcut_only_where_every_exp_argument_is_in_range() {
        let ch = |q: f64, lam: f64| Channel {
            l_1: 1.0,
            l_2: 1.0,
            outer_gain: 1.0,
            pk: 1.1,
            q,
            lam,
        };
        let chs = [ch(0.95, 1.0), ch(0.9, 1.0), ch(0.85, 1.0)];
        assert!(inner_fast(1.5, 5.0, &chs, true, LamShortcut::FiveQMinusTwo));
        assert!(!inner_fast(
            1.5,
            709.0,
            &chs,
            true,
            LamShortcut::FiveQMinusTwo
        ));
        let big_q = [ch(3.5, 1.0), ch(0.9, 1.0), ch(0.85, 1.0)];
        assert!(!inner_fast(1.5, 5.0, &big_q, true, LamShortcut::Same));
        // without the chain every channel's q counts; without a lam shortcut every lam
        let big_q3 = [ch(0.95, 1.0), ch(0.9, 1.0), ch(-3.5, 1.0)];
        assert!(inner_fast(1.5, 5.0, &big_q3, true, LamShortcut::Same));
        assert!(!inner_fast(1.5, 5.0, &big_q3, false, LamShortcut::Same));
        let big_lam = [ch(0.95, 1.0), ch(0.9, 4.0), ch(0.85, 1.0)];
        assert!(inner_fast(1.5, 5.0, &big_lam, true, LamShortcut::Same));
        assert!(!inner_fast(1.5, 5.0, &big_lam, true, LamShortcut::None));
        // a negative a_1 or gain could make xi_1 or a bracket negative: no shortcut
        assert!(!inner_fast(
            -0.5,
            5.0,
            &chs,
            true,
            LamShortcut::FiveQMinusTwo
        ));
        let neg_l2 = [
            ch(0.95, 1.0),
            Channel {
                l_2: -1.0,
                ..ch(0.9, 1.0)
            },
            ch(0.85, 1.0),
        ];
        assert!(!inner_fast(
            1.5,
            5.0,
            &neg_l2,
            true,
            LamShortcut::FiveQMinusTwo
        ));
    }
}
