//! The proposed joint controller: fixed-time nonsingular terminal sliding mode, Eq. 29-36.
//!
//! Surface (29)-(31) **(reconstruction)**: `s = e' + h(e)` with `h(e) = F_2(|e|) sign(e)` (a
//! profile of [`FtGains`] with the surface gains `a_2, b_2, c_2, l_3, l_4, p_2, q_2, k_2`, in the
//! exponent form [`ExponentForm`]: Lemma 4's (15) or the printed (30)) for `|e| >= upsilon`, and
//! the patch `h(e) = (Xi sin|e| + Psi |e|^iota) sign(e)` for `|e| < upsilon`, `1 < iota < 2`.
//! `Xi, Psi` solve the two conditions that the patch matches `F_2` in value and slope at
//! `|e| = upsilon`, so `h` is C^1 there and `h'` is bounded at `e = 0` (`h'(0) = Xi`), which
//! removes the singularity of `F_2'(r)` (`~ r^(q_2 k_2 - 1)` in the Lemma 4 form,
//! `~ r^(2 q_2 k_2 - 2)` in the printed form).
//!
//! Reaching law (34) plus the robust terms of (36): `s' = -R(s) - (eta_tilde/m) sgn(s) -
//! (c_n/m) s + (d - zhat_3)` with `R(s) = F_3(|s|) sign(s)` (reaching gains, same form).
//! Control (35)-(36): `v = phi_d'' - h'(e) e'`,
//! `U = m v + c_n v_phi - c_p v_t (A D^T) phi - m zhat_3 - m R(s) - eta_tilde sgn(s) - c_n s`.

use super::{cancel_terms, switching, ControlInput, JointModel};
use crate::control::fixed_time::{ExponentForm, FtGains};
use crate::error::{config_err, Result};

/// The patched surface function `h(e)` of (29)-(31) **(reconstruction)**.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PatchedSurface {
    gains: FtGains,
    form: ExponentForm,
    upsilon: f64,
    iota: f64,
    xi: f64,
    psi: f64,
}

impl PatchedSurface {
    /// Solve the 2x2 value-and-slope matching system at `|e| = upsilon`:
    /// `Xi sin(Y) + Psi Y^iota = F(Y)`, `Xi cos(Y) + Psi iota Y^(iota-1) = F'(Y)`, with `F` the
    /// profile of `gains` in `form` (the same system for either form: only `F(Y)`, `F'(Y)`
    /// differ).
    /// Its determinant `Y^(iota-1) (iota sin Y - Y cos Y)` is positive for `0 < Y < 1 < iota`.
    /// Requires `Xi > 0` (slope of `h` at 0), which with `F' > 0` makes `h` strictly increasing,
    /// so that the surface `e' = -h(e)` still drives `e` to 0. Errors name `prefix.upsilon` /
    /// `prefix.iota`.
    pub fn new(
        gains: FtGains,
        form: ExponentForm,
        upsilon: f64,
        iota: f64,
        prefix: &str,
    ) -> Result<Self> {
        if !(upsilon.is_finite() && upsilon > 0.0 && upsilon < 1.0) {
            return Err(config_err(
                format!("{prefix}upsilon"),
                format!("must be a finite number in (0, 1) rad, got {upsilon}"),
            ));
        }
        if !(iota.is_finite() && iota > 1.0 && iota < 2.0) {
            return Err(config_err(
                format!("{prefix}iota"),
                format!("must be a finite number in (1, 2), got {iota}"),
            ));
        }
        let y = upsilon;
        let (f, fp) = match form {
            // the bits of the profile's own value and slope functions
            ExponentForm::Lemma4 => (gains.value(y), gains.deriv(y)),
            ExponentForm::Printed => gains.printed_value_deriv(y),
        };
        let yi1 = y.powf(iota - 1.0);
        let yi = yi1 * y;
        let det = iota * yi1 * y.sin() - yi * y.cos();
        let xi = (f * iota * yi1 - yi * fp) / det;
        let psi = (y.sin() * fp - y.cos() * f) / det;
        if !(det > 0.0 && xi.is_finite() && psi.is_finite() && xi > 0.0) {
            return Err(config_err(
                format!("{prefix}upsilon"),
                format!(
                    "the C^1 patch at upsilon = {upsilon}, iota = {iota} has slope Xi = {xi} at \
                     e = 0; it must be > 0 (choose a smaller upsilon or a larger iota)"
                ),
            ));
        }
        Ok(Self {
            gains,
            form,
            upsilon,
            iota,
            xi,
            psi,
        })
    }

    /// The patch coefficients `(Xi, Psi)` (`Xi` in rad/s per rad, `Psi` in rad^(1-iota)/s).
    pub fn coefficients(&self) -> (f64, f64) {
        (self.xi, self.psi)
    }

    /// The gains of the profile `F_2` outside the patch.
    pub fn gains(&self) -> FtGains {
        self.gains
    }

    /// The patch radius `upsilon`, rad.
    pub fn upsilon(&self) -> f64 {
        self.upsilon
    }

    /// The exponent form of the profile outside the patch.
    pub fn form(&self) -> ExponentForm {
        self.form
    }

    /// Whether `e` lies inside the patch (`|e| < upsilon`).
    #[inline]
    pub fn in_patch(&self, e: f64) -> bool {
        e.abs() < self.upsilon
    }

    /// `h(e)` (rad/s) and `h'(e)` (1/s).
    #[inline]
    pub fn value_slope(&self, e: f64) -> (f64, f64) {
        let r = e.abs();
        if r >= self.upsilon {
            let (v, d) = self.gains.form_value_deriv(r, self.form);
            (v.copysign(e), d)
        } else if r == 0.0 {
            (0.0, self.xi)
        } else {
            let ri1 = r.powf(self.iota - 1.0);
            let v = self.xi * r.sin() + self.psi * ri1 * r;
            let d = self.xi * r.cos() + self.psi * self.iota * ri1;
            (v.copysign(e), d)
        }
    }
}

/// State of the proposed law (no dynamic state: the surface is algebraic).
#[derive(Clone, Debug)]
pub(super) struct Ntsm {
    pub(super) surface: PatchedSurface,
    pub(super) reaching: FtGains,
    pub(super) form: ExponentForm,
    pub(super) eta: f64,
    pub(super) boundary_layer: f64,
}

impl Ntsm {
    /// Eq. 36: desired `U = (D D^T) u` per joint and the sliding variable `s` (31). Returns
    /// the number of joints whose error lies inside the patch (`|e| < upsilon`).
    pub(super) fn desired(
        &self,
        inp: &ControlInput,
        adt: &[f64],
        model: &JointModel,
        big_u: &mut [f64],
        s: &mut [f64],
    ) -> usize {
        let mut inside = 0;
        for i in 0..big_u.len() {
            let (b, si, ins) = self.joint(inp, adt, model, i);
            big_u[i] = b;
            s[i] = si;
            inside += usize::from(ins);
        }
        inside
    }

    /// Joint `i` of [`Ntsm::desired`]: `(U_i, s_i, |e_i| < upsilon)`.
    #[inline]
    pub(super) fn joint(
        &self,
        inp: &ControlInput,
        adt: &[f64],
        model: &JointModel,
        i: usize,
    ) -> (f64, f64, bool) {
        let m = model.m;
        let e = inp.phi[i] - inp.phi_d[i];
        let ed = inp.v_phi[i] - inp.phi_d_dot[i];
        let (h, hp) = self.surface.value_slope(e);
        let si = ed + h;
        // (35): v = phi_d'' - d/dt h(e) = phi_d'' - h'(e) e'
        let v = inp.phi_d_ddot[i] - hp * ed;
        let big_u = m * v + cancel_terms(model, inp, adt, i)
            - m * inp.d_hat[i]
            - m * self.reaching.form_apply(si, self.form)
            - self.eta * switching(si, self.boundary_layer)
            - model.c_n * si;
        (big_u, si, self.surface.in_patch(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn surf(upsilon: f64, iota: f64) -> Result<PatchedSurface> {
        PatchedSurface::new(
            FtGains::default(),
            ExponentForm::Lemma4,
            upsilon,
            iota,
            "c.",
        )
    }

    #[test]
    fn patch_matches_value_and_slope_and_is_odd() {
        let p = surf(0.01, 1.5).unwrap();
        let g = FtGains::default();
        let (xi, psi) = p.coefficients();
        assert!(xi > 0.0);
        let y = 0.01_f64;
        // the patch formula evaluated exactly at upsilon equals F and F'
        let v = xi * y.sin() + psi * y.powf(1.5);
        let d = xi * y.cos() + psi * 1.5 * y.powf(0.5);
        assert!((v - g.value(y)).abs() < 1e-12, "{v} vs {}", g.value(y));
        assert!((d - g.deriv(y)).abs() < 1e-9, "{d} vs {}", g.deriv(y));
        for e in [0.003, 0.02, 0.4] {
            let (a, sa) = p.value_slope(e);
            let (b, sb) = p.value_slope(-e);
            assert_eq!(a, -b);
            assert_eq!(sa, sb);
        }
        assert_eq!(p.value_slope(0.0), (0.0, xi));
    }

    #[test]
    fn patch_rejects_bad_ranges_and_negative_origin_slope() {
        for (u, i, field) in [
            (0.0, 1.5, "c.upsilon"),
            (1.0, 1.5, "c.upsilon"),
            (0.1, 1.0, "c.iota"),
            (0.1, 2.0, "c.iota"),
            (0.1, f64::NAN, "c.iota"),
        ] {
            let e = surf(u, i).unwrap_err().to_string();
            assert!(e.starts_with(field), "{e}");
        }
        // a surface whose local log-slope at upsilon exceeds iota gives Xi < 0: rejected
        let steep = FtGains {
            q: 0.8,
            k: 1.2,
            l_1: 0.01,
            l_2: 5.0,
            ..FtGains::default()
        };
        let e = PatchedSurface::new(steep, ExponentForm::Lemma4, 0.9, 1.05, "c.")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("c.upsilon"), "{e}");
    }

    #[test]
    fn printed_patch_matches_the_printed_profile_and_differs_from_lemma4() {
        let g = FtGains::default();
        let y = 1e-3;
        let p = PatchedSurface::new(g, ExponentForm::Printed, y, 1.5, "c.").unwrap();
        let q = PatchedSurface::new(g, ExponentForm::Lemma4, y, 1.5, "c.").unwrap();
        assert_eq!(p.form(), ExponentForm::Printed);
        assert_eq!(p.upsilon(), y);
        let (xi, psi) = p.coefficients();
        let (f, fp) = g.printed_value_deriv(y);
        assert!((xi * y.sin() + psi * y.powf(1.5) - f).abs() < 1e-12 * f);
        assert!((xi * y.cos() + psi * 1.5 * y.sqrt() - fp).abs() < 1e-9 * fp);
        // the printed surface is much steeper near 0 (r^(2qk-1) against r^(qk))
        assert!(
            xi > 5.0 * q.coefficients().0,
            "{xi} vs {:?}",
            q.coefficients()
        );
        assert!(p.in_patch(-0.5 * y) && !p.in_patch(y) && !p.in_patch(2.0 * y));
        for e in [-0.3, 0.5 * y, 0.02] {
            assert_ne!(p.value_slope(e), q.value_slope(e));
        }
    }

    proptest! {
        /// `h'(e)` of either form is the derivative of `h(e)` (central differences away from
        /// `|e| = upsilon` and `|e| = 1`), so (35)'s `h'(e) e'` is `d/dt h(e)`.
        #[test]
        fn surface_slope_is_the_derivative_of_the_surface(
            log_u in -5.0f64..-0.5, iota in 1.05f64..1.95, printed in any::<bool>(),
            log_e in -6.0f64..0.5, neg in any::<bool>(),
        ) {
            let form = if printed { ExponentForm::Printed } else { ExponentForm::Lemma4 };
            let upsilon = 10f64.powf(log_u);
            let p = PatchedSurface::new(FtGains::default(), form, upsilon, iota, "c.");
            prop_assume!(p.is_ok());
            let p = p.unwrap();
            let r = 10f64.powf(log_e);
            prop_assume!((r / upsilon - 1.0).abs() > 1e-3 && (r - 1.0).abs() > 1e-3);
            let e = if neg { -r } else { r };
            let h = 1e-7 * r;
            let fd = (p.value_slope(e + h).0 - p.value_slope(e - h).0) / (2.0 * h);
            let (_, sl) = p.value_slope(e);
            prop_assert!(sl > 0.0);
            prop_assert!((fd - sl).abs() <= 1e-5 * sl, "e={} fd {} vs {}", e, fd, sl);
        }

        /// C^1 at |e| = upsilon: one-sided finite differences just inside (patch) and just
        /// outside (F_2) agree, and the value does not jump; either exponent form.
        #[test]
        fn patched_surface_is_c1(
            upsilon in 0.001f64..0.9, iota in 1.05f64..1.95, neg in any::<bool>(),
            printed in any::<bool>(),
        ) {
            let form = if printed { ExponentForm::Printed } else { ExponentForm::Lemma4 };
            let p = PatchedSurface::new(FtGains::default(), form, upsilon, iota, "c.");
            prop_assume!(p.is_ok());
            let p = p.unwrap();
            let sgn = if neg { -1.0 } else { 1.0 };
            let y = sgn * upsilon;
            let dlt = 1e-6 * upsilon;
            let inside = sgn * (upsilon - dlt);
            let outside = sgn * (upsilon + dlt);
            let (h_in, _) = p.value_slope(inside);
            let (h_y, sl_y) = p.value_slope(y);
            let (h_out, _) = p.value_slope(outside);
            let scale = h_y.abs().max(1e-12);
            prop_assert!((h_in - h_y).abs() < 1e-4 * scale, "value jump {h_in} {h_y}");
            let fd_in = (h_y - h_in) / (y - inside);
            let fd_out = (h_out - h_y) / (outside - y);
            let tol = 1e-3 * sl_y.abs().max(1.0);
            prop_assert!((fd_in - fd_out).abs() < tol, "slopes {fd_in} vs {fd_out}");
            prop_assert!((fd_in - sl_y).abs() < tol, "slope {fd_in} vs analytic {sl_y}");
            // and h is increasing across the whole patch
            let mut prev = 0.0;
            for k in 1..=20 {
                let (h, sl) = p.value_slope(upsilon * f64::from(k) / 20.0);
                prop_assert!(h > prev && sl > 0.0);
                prev = h;
            }
        }
    }
}
