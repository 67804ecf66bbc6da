//! Reference controller 1 (Tian et al., the paper's Eq. 44-45).
//!
//! Surface (44): `s = e' + g(e)`, `g(e) = alpha_1 sig^(k_1)(e) + beta_1 sig^(k_2)(e)` with Lemma 3's
//! switching exponents `(k_1, k_2) = (a_1, 1)` for `|e| >= 1` and `(1, a_2)` for `|e| < 1`,
//! `a_1 > 1`, `0.5 < a_2 < 1` (the text's "0.5 < a_2 > 1" read as `0.5 < a_2 < 1`).
//! Reaching law of Lemma 3's form: `L(s) = alpha_2 sig^(k_3)(s) + beta_2 sig^(k_4)(s)`,
//! `(k_3, k_4) = (a_3, 1)` for `|s| >= 1` and `(1, a_4)` otherwise, `a_3 > 1`, `0.5 < a_4 < 1`.
//!
//! Control ([`Ref1Form`], key `controller.ref1.form`):
//! - `derived` (default, docs/model.md §6.2), so that
//!   `s' = -L(s) - (eta/m) sgn(s) - (c_n/m) s + (d - d_hat)`:
//!   `U = m (phi_d'' - g'(e) e') + c_n v_phi - c_p v_t (A D^T) phi - m d_hat - m L(s) - eta sgn(s) - c_n s`.
//! - `printed`: (45) term by term as typeset,
//!   `U = m phi_d'' + c_n (v_phi - phi_d') - c_p v_t (A D^T)(phi - phi_d) + d_hat - L(s) - eta sgn(s) - c_n s`:
//!   no `-m g'(e) e'` term, the model terms at the error instead of at the state, `+ d_hat`
//!   (the sign the extraction keeps), `d_hat` and `L(s)` without `m`.
//! - `printed_minus_dhat`: the same with `- d_hat`, the compensating sign of (36) and (48).
//!
//! With either printed form the stated reaching law does not follow from the model (1): `s'`
//! gains `g'(e) e' - (c_n/m) phi_d' + (c_p/m) v_t (A D^T) phi_d` (and `2 d` instead of
//! `d - d_hat` with `+ d_hat`).
//!
//! `g'(e) = alpha_1 + beta_1 a_2 |e|^(a_2 - 1)` for `|e| < 1` is unbounded at `e = 0`; the
//! derivative uses `max(|e|, e_floor)` in place of `|e|` (**named parameter** `e_floor`, rad).

use super::{cancel_terms, switching, ControlInput, JointModel};
use crate::control::fixed_time::{lemma3_apply, lemma3_exponents, sig};
use crate::error::{check_nonneg, check_positive, config_err, Result};
use crate::plant::linalg::adt_mul;
use serde::{Deserialize, Serialize};

/// Which form of the control (45) reference 1 runs (module docs, docs/model.md §6.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ref1Form {
    /// Derived from the model (1) so that `s` obeys the reaching law (default).
    #[default]
    Derived,
    /// (45) as typeset, `+ d_hat` included.
    Printed,
    /// (45) as typeset but with `- d_hat`.
    PrintedMinusDhat,
}

/// Gains of reference controller 1 (config section `controller.ref1`). Defaults chosen here (the
/// paper gives none) to give the same bandwidth as the proposed controller's defaults at the
/// gait's error scale (docs/model.md §6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ref1Params {
    /// `alpha_1 > 0`: gain of `sig^(k_1)(e)` in (44), 1/s (rad^(1-k_1)/s).
    pub alpha_1: f64,
    /// `beta_1 > 0`: gain of `sig^(k_2)(e)` in (44), rad^(1-k_2)/s.
    pub beta_1: f64,
    /// `a_1 > 1`: exponent `k_1` for `|e| >= 1`, dimensionless.
    pub a_1: f64,
    /// `0.5 < a_2 < 1`: exponent `k_2` for `|e| < 1`, dimensionless.
    pub a_2: f64,
    /// `alpha_2 > 0`: gain of `sig^(k_3)(s)` in the reaching law, 1/s ((rad/s)^(1-k_3)/s).
    pub alpha_2: f64,
    /// `beta_2 > 0`: gain of `sig^(k_4)(s)` in the reaching law, (rad/s)^(1-k_4)/s.
    pub beta_2: f64,
    /// `a_3 > 1`: exponent `k_3` for `|s| >= 1`, dimensionless.
    pub a_3: f64,
    /// `0.5 < a_4 < 1`: exponent `k_4` for `|s| < 1`, dimensionless.
    pub a_4: f64,
    /// `eta >= 0`: switching gain of (45), N·m (the paper asks `eta > |d - d_hat|` bound).
    pub eta: f64,
    /// `e_floor > 0`, rad: floor on `|e|` in the derivative `g'(e)` only (singularity guard).
    pub e_floor: f64,
    /// **(reconstruction)** The text switches `k_3, k_4` on `sign(|e| - 1)`; Lemma 3's form
    /// switches on the reaching law's own argument `|s|`. `false` (default): switch on `|s|`;
    /// `true`: switch on `|e|` as printed. Identical while `|s|, |e| < 1`.
    pub reaching_switch_on_e: bool,
    /// Form of the control (45): `"derived"` (default), `"printed"`, `"printed_minus_dhat"`.
    pub form: Ref1Form,
}

impl Default for Ref1Params {
    fn default() -> Self {
        Self {
            alpha_1: 3.0,
            beta_1: 1.5,
            a_1: 1.5,
            a_2: 0.75,
            alpha_2: 3.0,
            beta_2: 1.5,
            a_3: 1.5,
            a_4: 0.75,
            eta: 0.2,
            e_floor: 1e-3,
            reaching_switch_on_e: false,
            form: Ref1Form::Derived,
        }
    }
}

fn open_unit_half(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.5 && v < 1.0 {
        Ok(())
    } else {
        Err(config_err(
            field,
            format!("must be a finite number in (0.5, 1) (Lemma 3), got {v}"),
        ))
    }
}

fn above_one(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 1.0 {
        Ok(())
    } else {
        Err(config_err(
            field,
            format!("must be a finite number > 1 (Lemma 3), got {v}"),
        ))
    }
}

impl Ref1Params {
    /// Lemma 3 constraints: `alpha_i, beta_i > 0`, `a_1, a_3 > 1`, `0.5 < a_2, a_4 < 1`,
    /// `eta >= 0`, `0 < e_floor <= 1`. Errors name `prefix.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |n: &str| format!("{prefix}.{n}");
        check_positive(&f("alpha_1"), self.alpha_1)?;
        check_positive(&f("beta_1"), self.beta_1)?;
        above_one(&f("a_1"), self.a_1)?;
        open_unit_half(&f("a_2"), self.a_2)?;
        check_positive(&f("alpha_2"), self.alpha_2)?;
        check_positive(&f("beta_2"), self.beta_2)?;
        above_one(&f("a_3"), self.a_3)?;
        open_unit_half(&f("a_4"), self.a_4)?;
        check_nonneg(&f("eta"), self.eta)?;
        if !(self.e_floor.is_finite() && self.e_floor > 0.0 && self.e_floor <= 1.0) {
            return Err(config_err(
                f("e_floor"),
                format!(
                    "must be a finite number in (0, 1] rad, got {}",
                    self.e_floor
                ),
            ));
        }
        Ok(())
    }

    /// `g(e)` of (44) (rad/s) and its derivative with the `e_floor` guard (1/s).
    #[inline]
    pub fn surface(&self, e: f64) -> (f64, f64) {
        let g = lemma3_apply(e, self.alpha_1, self.beta_1, self.a_1, self.a_2);
        let r = e.abs();
        let gp = if r >= 1.0 {
            self.alpha_1 * self.a_1 * r.powf(self.a_1 - 1.0) + self.beta_1
        } else {
            self.alpha_1 + self.beta_1 * self.a_2 * r.max(self.e_floor).powf(self.a_2 - 1.0)
        };
        (g, gp)
    }

    /// The reaching law `L(s)` (rad/s^2); `e` selects the exponents if `reaching_switch_on_e`.
    #[inline]
    pub fn reaching(&self, s: f64, e: f64) -> f64 {
        let sel = if self.reaching_switch_on_e { e } else { s };
        let (k3, k4) = lemma3_exponents(sel, self.a_3, self.a_4);
        self.alpha_2 * sig(s, k3) + self.beta_2 * sig(s, k4)
    }
}

/// Reference 1's law (algebraic surface, no dynamic state).
#[derive(Clone, Debug)]
pub(super) struct Tian {
    pub(super) p: Ref1Params,
    pub(super) boundary_layer: f64,
    /// Scratch `(A D^T) phi_d` for the printed forms.
    pub(super) adt_d: Vec<f64>,
}

impl Tian {
    /// (45) in the configured form: desired `U` per joint and the sliding variable `s` (44).
    /// Returns the number of joints whose `g'(e)` used the floor (`|e| < e_floor`; derived
    /// form only, the printed forms have no `g'`).
    pub(super) fn desired(
        &mut self,
        inp: &ControlInput,
        adt: &[f64],
        model: &JointModel,
        big_u: &mut [f64],
        s: &mut [f64],
    ) -> usize {
        let m = model.m;
        let mut floored = 0;
        if self.p.form == Ref1Form::Derived {
            for i in 0..big_u.len() {
                let e = inp.phi[i] - inp.phi_d[i];
                let ed = inp.v_phi[i] - inp.phi_d_dot[i];
                let (g, gp) = self.p.surface(e);
                floored += usize::from(e.abs() < self.p.e_floor);
                let si = ed + g;
                big_u[i] = m * (inp.phi_d_ddot[i] - gp * ed) + cancel_terms(model, inp, adt, i)
                    - m * inp.d_hat[i]
                    - m * self.p.reaching(si, e)
                    - self.p.eta * switching(si, self.boundary_layer)
                    - model.c_n * si;
                s[i] = si;
            }
            return floored;
        }
        let dhat_sign = if self.p.form == Ref1Form::Printed {
            1.0
        } else {
            -1.0
        };
        adt_mul(inp.phi_d, &mut self.adt_d);
        for i in 0..big_u.len() {
            let e = inp.phi[i] - inp.phi_d[i];
            let ed = inp.v_phi[i] - inp.phi_d_dot[i];
            let (g, _) = self.p.surface(e);
            let si = ed + g;
            big_u[i] = m * inp.phi_d_ddot[i] + model.c_n * ed
                - model.c_p * inp.v_t * (adt[i] - self.adt_d[i])
                + dhat_sign * inp.d_hat[i]
                - self.p.reaching(si, e)
                - self.p.eta * switching(si, self.boundary_layer)
                - model.c_n * si;
            s[i] = si;
        }
        floored
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn surface_derivative_matches_fd_away_from_floor_and_is_capped_inside() {
        let p = Ref1Params::default();
        for e in [-1.7, -0.3, 0.02, 0.5, 1.4] {
            let h = 1e-7;
            let fd = (p.surface(e + h).0 - p.surface(e - h).0) / (2.0 * h);
            let an = p.surface(e).1;
            assert!((fd - an).abs() < 1e-5 * an.abs(), "e={e}: {fd} vs {an}");
        }
        let cap = p.alpha_1 + p.beta_1 * p.a_2 * p.e_floor.powf(p.a_2 - 1.0);
        for e in [0.0, 1e-9, -1e-5, 1e-3] {
            assert!((p.surface(e).1 - cap).abs() < 1e-12);
        }
        // value continuous at |e| = 1 where the exponents switch
        let lo = p.surface(1.0 - 1e-12).0;
        let hi = p.surface(1.0).0;
        assert!((lo - hi).abs() < 1e-9);
    }

    #[test]
    fn reaching_switch_option_selects_exponents() {
        let p = Ref1Params::default();
        let q = Ref1Params {
            reaching_switch_on_e: true,
            ..p.clone()
        };
        // |s| < 1, |e| >= 1: the printed reading uses (a_3, 1)
        let s = 0.5;
        let want_s = p.alpha_2 * s + p.beta_2 * s.powf(p.a_4);
        let want_e = p.alpha_2 * s.powf(p.a_3) + p.beta_2 * s;
        assert!((p.reaching(s, 2.0) - want_s).abs() < 1e-15);
        assert!((q.reaching(s, 2.0) - want_e).abs() < 1e-15);
        assert_eq!(p.reaching(s, 0.1), q.reaching(s, 0.1));
    }

    #[test]
    fn validation_names_fields() {
        let ok = Ref1Params::default();
        assert!(ok.validate("c.ref1").is_ok());
        let cases = [
            (
                Ref1Params {
                    a_1: 1.0,
                    ..ok.clone()
                },
                "c.ref1.a_1",
            ),
            (
                Ref1Params {
                    a_2: 0.5,
                    ..ok.clone()
                },
                "c.ref1.a_2",
            ),
            (
                Ref1Params {
                    a_4: 1.0,
                    ..ok.clone()
                },
                "c.ref1.a_4",
            ),
            (
                Ref1Params {
                    beta_2: 0.0,
                    ..ok.clone()
                },
                "c.ref1.beta_2",
            ),
            (
                Ref1Params {
                    eta: -1.0,
                    ..ok.clone()
                },
                "c.ref1.eta",
            ),
            (
                Ref1Params {
                    e_floor: 0.0,
                    ..ok.clone()
                },
                "c.ref1.e_floor",
            ),
        ];
        for (p, field) in cases {
            let e = p.validate("c.ref1").unwrap_err().to_string();
            assert!(e.starts_with(&format!("{field}:")), "{e}");
        }
    }
}
