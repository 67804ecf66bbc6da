//! The proposed law's desired torques (36) four joints at a time, on the FMA dispatch paths
//! ([`crate::plant::dispatch`]) with `fast_math`: the powers of the surface (29)-(31) and of the
//! reaching law (34) as `exp(y ln x)` through the fused kernels ([`fused::exp`], [`fused::ln`],
//! below 1 ulp each), the joints in the lanes of one [`F64x4Fma`] value, where the scalar law
//! ([`Ntsm::desired`]) makes seven libm `powf` and two `exp` calls per joint.
//!
//! The lanes take the common case: the error outside the patch and inside the unit ball
//! (`upsilon <= |e| < 1`) and the sliding variable inside it (`0 < |s| < 1`). A joint outside
//! it (or with a non-finite result) is evaluated by the scalar law instead. The result agrees
//! with the scalar law to rounding (tested to 1e-12 relative); lanes are independent, so the
//! bits of a joint do not depend on the other joints of its block or on the pack. x86-64 builds
//! only (`cfg(x86_simd)`), like the FMA paths.

use super::ntsm::Ntsm;
use super::{ControlInput, JointModel};
use crate::control::fixed_time::{ExponentForm, FtGains};
use crate::plant::fastmath::fused;
use crate::plant::simd::{F64x4Fma, Real};

type V = F64x4Fma;

/// The constants of one profile `F` ([`FtGains`] in one [`ExponentForm`]) inside the unit
/// ball: `F(r) = xi(r) (l_1 r^e_1 + l_2 r^e_2)^k`, `xi(r) = a + (1 - a) exp(-b r)`, with
/// `(e_1, e_2) = (q, lam_in)` (Lemma 4) or the printed exponents.
#[derive(Clone, Copy, Debug)]
struct Inner {
    a: f64,
    one_minus_a: f64,
    neg_b: f64,
    l_1: f64,
    l_2: f64,
    e_1: f64,
    e_2: f64,
    /// `l_1 e_1`, `l_2 e_2` of `F'`.
    l_1e_1: f64,
    l_2e_2: f64,
    k: f64,
    printed: bool,
}

impl Inner {
    fn of(g: &FtGains, form: ExponentForm) -> Self {
        let (e_1, e_2) = match form {
            ExponentForm::Lemma4 => (g.q, g.lam_in()),
            ExponentForm::Printed => g.printed_inner_exponents(),
        };
        Self {
            a: g.a,
            one_minus_a: 1.0 - g.a,
            neg_b: -g.b,
            l_1: g.l_1,
            l_2: g.l_2,
            e_1,
            e_2,
            l_1e_1: g.l_1 * e_1,
            l_2e_2: g.l_2 * e_2,
            k: g.k,
            printed: form == ExponentForm::Printed,
        }
    }

    /// `F(r)` per lane (`0 < r < 1`), and `F'(r)` when `deriv` (else 0).
    #[inline(always)]
    fn value_deriv(&self, r: V, deriv: bool) -> (V, V) {
        let s = V::splat;
        let ex = fused::exp(s(self.neg_b) * r);
        let xi = s(self.a) + s(self.one_minus_a) * ex;
        let lr = fused::ln(r);
        let ra = fused::exp(s(self.e_1) * lr);
        let rb = fused::exp(s(self.e_2) * lr);
        let inner = s(self.l_1) * ra + s(self.l_2) * rb;
        let li = fused::ln(inner);
        let ik = fused::exp(s(self.k) * li);
        let value = xi * ik;
        if !deriv {
            return (value, s(0.0));
        }
        let dxi = s(self.one_minus_a) * ex * s(self.neg_b);
        let dinner = if self.printed {
            (s(self.l_1e_1) * ra + s(self.l_2e_2) * rb) / r
        } else {
            s(self.l_1e_1) * ra / r + s(self.l_2e_2) * rb / r
        };
        let ik1 = fused::exp(s(self.k - 1.0) * li);
        (value, dxi * ik + xi * s(self.k) * ik1 * dinner)
    }
}

/// Lane-wise `|x|`.
#[inline(always)]
fn abs(x: V) -> V {
    V::from_fn(|l| x.lane(l).abs())
}

/// Lane-wise `|x| sign(y)`.
#[inline(always)]
fn copysign(x: V, y: V) -> V {
    V::from_fn(|l| x.lane(l).copysign(y.lane(l)))
}

/// Lanes `i0..i0 + 4` of `a` (the last entry repeated past its end).
#[inline(always)]
fn block(a: &[f64], i0: usize) -> V {
    let last = a.len() - 1;
    V::from_fn(|l| a[(i0 + l).min(last)])
}

/// [`Ntsm::desired`] four joints at a time (module docs).
///
/// # Safety
/// Only from code compiled with FMA enabled, i.e. [`desired_fma`] (the fused kernels'
/// `mul_add` is libm's software `fma` elsewhere).
#[inline(always)]
unsafe fn desired_lanes(
    law: &Ntsm,
    inp: &ControlInput,
    adt: &[f64],
    model: &JointModel,
    big_u: &mut [f64],
    s_out: &mut [f64],
) -> usize {
    let n = big_u.len();
    let s = V::splat;
    let surface = Inner::of(&law.surface.gains(), law.surface.form());
    let reaching = Inner::of(&law.reaching, law.form);
    let upsilon = law.surface.upsilon();
    let (m, c_n, bl) = (model.m, model.c_n, law.boundary_layer);
    let c_p_v_t = model.c_p * inp.v_t;
    let mut inside = 0;
    for i0 in (0..n).step_by(V::LANES) {
        let e = block(inp.phi, i0) - block(inp.phi_d, i0);
        let ed = block(inp.v_phi, i0) - block(inp.phi_d_dot, i0);
        let r = abs(e);
        let (h, hp) = surface.value_deriv(r, true);
        let si = ed + copysign(h, e);
        // (35): v = phi_d'' - h'(e) e'
        let v = block(inp.phi_d_ddot, i0) - hp * ed;
        let rs = abs(si);
        let big_r = copysign(reaching.value_deriv(rs, false).0, si);
        // sgn(s) with s != 0 in the lanes that are kept
        let sw = if bl > 0.0 {
            V::from_fn(|l| (si.lane(l) / bl).clamp(-1.0, 1.0))
        } else {
            copysign(s(1.0), si)
        };
        let cancel = s(c_n) * block(inp.v_phi, i0) - s(c_p_v_t) * block(adt, i0);
        let bu = s(m) * v + cancel
            - s(m) * block(inp.d_hat, i0)
            - s(m) * big_r
            - s(law.eta) * sw
            - s(c_n) * si;
        for l in 0..V::LANES.min(n - i0) {
            let i = i0 + l;
            let (rl, rsl, bul) = (r.lane(l), rs.lane(l), bu.lane(l));
            let common = rl >= upsilon && rl < 1.0 && rsl > 0.0 && rsl < 1.0 && bul.is_finite();
            if common {
                big_u[i] = bul;
                s_out[i] = si.lane(l);
            } else {
                let (b, sv, ins) = law.joint(inp, adt, model, i);
                big_u[i] = b;
                s_out[i] = sv;
                inside += usize::from(ins);
            }
        }
    }
    inside
}

/// [`desired_lanes`] compiled for AVX2 + FMA (the `avx2`, `avx2x8` and `avx512` paths).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn desired_fma(
    law: &Ntsm,
    inp: &ControlInput,
    adt: &[f64],
    model: &JointModel,
    big_u: &mut [f64],
    s: &mut [f64],
) -> usize {
    desired_lanes(law, inp, adt, model, big_u, s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::controller::ntsm::PatchedSurface;
    use crate::control::controller::{ControllerKind, ControllerParams};
    use crate::control::fixed_time::FtGains;
    use proptest::prelude::*;

    fn fma() -> bool {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }

    fn law(form: ExponentForm, bl: f64, upsilon: f64) -> Ntsm {
        let p = ControllerParams {
            kind: ControllerKind::FixedTime,
            ..ControllerParams::default()
        };
        Ntsm {
            surface: PatchedSurface::new(p.surface, form, upsilon, 1.5, "c.").unwrap(),
            reaching: p.reaching,
            form,
            eta: 0.7,
            boundary_layer: bl,
        }
    }

    fn model() -> JointModel {
        JointModel {
            m: 0.6597,
            c_n: 3.0,
            c_p: 8.93,
        }
    }

    /// Both evaluations of `n` joints: (lanes, scalar).
    #[allow(clippy::type_complexity)]
    fn both(
        law: &Ntsm,
        vals: &[[f64; 7]],
        v_t: f64,
    ) -> ((Vec<f64>, Vec<f64>, usize), (Vec<f64>, Vec<f64>, usize)) {
        let col = |k: usize| vals.iter().map(|v| v[k]).collect::<Vec<f64>>();
        let (phi, v_phi, d_hat) = (col(0), col(1), col(2));
        let (phi_d, phi_d_dot, phi_d_ddot, adt) = (col(3), col(4), col(5), col(6));
        let inp = ControlInput {
            phi: &phi,
            v_phi: &v_phi,
            d_hat: &d_hat,
            phi_d: &phi_d,
            phi_d_dot: &phi_d_dot,
            phi_d_ddot: &phi_d_ddot,
            v_t,
            dt_since_last: 0.001,
        };
        let n = vals.len();
        let (mut u1, mut s1, mut u2, mut s2) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        // SAFETY: only called where `fma()` holds
        let in1 = unsafe { desired_fma(law, &inp, &adt, &model(), &mut u1, &mut s1) };
        let in2 = law.desired(&inp, &adt, &model(), &mut u2, &mut s2);
        ((u1, s1, in1), (u2, s2, in2))
    }

    fn close(a: &[f64], b: &[f64], what: &str) -> std::result::Result<(), TestCaseError> {
        for (x, y) in a.iter().zip(b) {
            let tol = 1e-12 * (1.0 + y.abs());
            prop_assert!((x - y).abs() <= tol, "{}: {} vs {}", what, x, y);
        }
        Ok(())
    }

    proptest! {
        /// Any joint count, errors from the patch to beyond the unit ball, both forms, with and
        /// without a boundary layer: the lanes agree with the scalar law to rounding, and count
        /// the same joints inside the patch.
        #[test]
        fn lanes_agree_with_the_scalar_law(
            vals in prop::collection::vec(
                prop_oneof![
                    8 => [-0.3f64..0.3, -2.0f64..2.0, -5.0f64..5.0, -0.3f64..0.3,
                          -1.0f64..1.0, -3.0f64..3.0, -0.5f64..0.5],
                    1 => [-1e-4f64..1e-4, -1e-3f64..1e-3, -5.0f64..5.0, -1e-4f64..1e-4,
                          -1e-3f64..1e-3, -3.0f64..3.0, -0.5f64..0.5],
                    1 => [-3.0f64..3.0, -8.0f64..8.0, -5.0f64..5.0, -3.0f64..3.0,
                          -1.0f64..1.0, -3.0f64..3.0, -0.5f64..0.5],
                ],
                1..20,
            ),
            printed in proptest::bool::ANY,
            bl in prop_oneof![Just(0.0), 0.01f64..1.0],
            v_t in -0.2f64..0.2,
        ) {
            prop_assume!(fma());
            let form = if printed { ExponentForm::Printed } else { ExponentForm::Lemma4 };
            let mut g = FtGains::default();
            if printed {
                // the printed form needs 2 q k > 1 (FtGains::validate_form)
                g.q = 0.7;
            }
            let mut l = law(form, bl, 3e-5);
            l.reaching = g;
            l.surface = PatchedSurface::new(g, form, 3e-5, 1.5, "c.").unwrap();
            let ((u1, s1, in1), (u2, s2, in2)) = both(&l, &vals, v_t);
            close(&u1, &u2, "U")?;
            close(&s1, &s2, "s")?;
            prop_assert_eq!(in1, in2);
        }
    }

    #[test]
    fn exact_zeros_and_the_patch_take_the_scalar_law() {
        if !fma() {
            return;
        }
        let l = law(ExponentForm::Lemma4, 0.0, 0.01);
        // e = 0, e inside the patch, |e| >= 1, and s = 0 (e' = -h(e) exactly is not
        // constructible, but e = e' = 0 gives s = 0)
        let vals = [
            [0.0, 0.0, 1.0, 0.0, 0.0, 0.5, 0.1],
            [0.105, 0.3, 1.0, 0.1, 0.2, 0.5, 0.1],
            [2.0, 0.3, 1.0, 0.5, 0.2, 0.5, 0.1],
            [0.3, 0.3, 1.0, 0.1, 0.2, 0.5, 0.1],
            [0.3, 0.3, 1.0, 0.1, 0.2, 0.5, 0.1],
        ];
        let ((u1, s1, in1), (u2, s2, in2)) = both(&l, &vals, 0.05);
        // the joints that fall back have the scalar law's bits
        for i in [0, 1, 2] {
            assert_eq!(u1[i].to_bits(), u2[i].to_bits(), "joint {i}");
            assert_eq!(s1[i].to_bits(), s2[i].to_bits(), "joint {i}");
        }
        assert_eq!((in1, in2), (2, 2));
        for i in [3, 4] {
            assert!((u1[i] - u2[i]).abs() <= 1e-12 * (1.0 + u2[i].abs()));
        }
    }
}
