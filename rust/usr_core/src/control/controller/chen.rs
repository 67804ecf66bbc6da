//! Reference controller 2 (Chen et al., the paper's Eq. 46-48): integral sliding surface.
//!
//! `s_1 = int e` (46), `e_2 = e' + k_7 e + s_1`, `s_2 = e_2 + int( alpha_3 sig^(k_5)(e_2) +
//! beta_3 sig^(k_6)(e_2) )` (47). Control ([`Ref2Form`], key `controller.ref2.form`):
//! - `derived` (default, docs/model.md §6.3), so that
//!   `s_2' = -(k_8/m) s_2 - (eta/m) sgn(s_2) + (d - d_hat)`:
//!   `U = c_n v_phi - c_p v_t (A D^T) phi - m d_hat - k_8 s_2 - eta sgn(s_2)
//!        + m (phi_d'' - k_7 e' - e - alpha_3 sig^(k_5)(e_2) - beta_3 sig^(k_6)(e_2))`.
//! - `printed`: (48) as typeset, `U = (c_n/m) v_phi - (c_p/m) v_t (A D^T) phi - d_hat - k_8 s_2
//!   - eta sgn(s_2) + m (zeta' + alpha_3 sig^(k_5)(e_2) + beta_3 sig^(k_6)(e_2))`: `+ G(e_2)`
//!   where the derivation needs `- G(e_2)`, and `c_n/m`, `c_p/m`, `d_hat` without `m`
//!   (identical to the derived placement for `m = 1`). Then
//!   `s_2' = -(k_8/m) s_2 - (eta/m) sgn(s_2) + 2 G(e_2) + (d - d_hat)` for `m = 1`.
//!
//! Both forms use `zeta' = phi_d'' - k_7 e' - e`: the printed `zeta = k_7 s_1 + phi_d'` has lost
//! its signs, and (47)'s `e_2 = v_phi - zeta` fixes `zeta = phi_d' - k_7 e - s_1`.
//!
//! **Integration** (the control is evaluated only at events): at each evaluation both integrals
//! are advanced by the right-rectangle rule with the current integrand,
//! `s_1 += dt_since_last e`, then `e_2` is formed, then
//! `I += dt_since_last (alpha_3 sig^(k_5)(e_2) + beta_3 sig^(k_6)(e_2))`, `s_2 = e_2 + I`. Pass `dt_since_last = 0` at the first evaluation
//! after a reset (both integrals start at 0).

use super::{cancel_terms, switching, ControlInput, JointModel};
use crate::control::fixed_time::sig;
use crate::error::{check_nonneg, check_positive, config_err, Result};
use serde::{Deserialize, Serialize};

/// Which form of the control (48) reference 2 runs (module docs, docs/model.md §6.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ref2Form {
    /// Derived from the model (1) so that `s_2` obeys the reaching law (default).
    #[default]
    Derived,
    /// (48) as typeset: `+ G(e_2)`, and `c_n/m`, `c_p/m`, `d_hat` without `m`.
    Printed,
}

/// Gains of reference controller 2 (config section `controller.ref2`). Defaults chosen here (the
/// paper gives none): comparable bandwidth to the proposed controller (docs/model.md §6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ref2Params {
    /// `k_5 > 1`: exponent of the fast term of (47), dimensionless. **(reconstruction)** the text's
    /// relation sign is lost ("k_5 0"); `k_5 > 1 > k_6 > 0` is Lemma 1's fixed-time condition.
    pub k_5: f64,
    /// `0 < k_6 < 1`: exponent of the slow term of (47), dimensionless.
    pub k_6: f64,
    /// `k_7 > 0`: gain of `e` in `e_2`, 1/s.
    pub k_7: f64,
    /// `k_8 > 0`: linear reaching gain of (48), N·m·s/rad (`k_8/m` is a rate, 1/s).
    pub k_8: f64,
    /// `alpha_3 > 0`: gain of `sig^(k_5)(e_2)`, (rad/s)^(1-k_5)/s.
    pub alpha_3: f64,
    /// `beta_3 > 0`: gain of `sig^(k_6)(e_2)`, (rad/s)^(1-k_6)/s.
    pub beta_3: f64,
    /// `eta >= 0`: switching gain of (48), N·m.
    pub eta: f64,
    /// Form of the control (48): `"derived"` (default) or `"printed"`.
    pub form: Ref2Form,
}

impl Default for Ref2Params {
    fn default() -> Self {
        Self {
            k_5: 1.5,
            k_6: 0.75,
            k_7: 2.0,
            k_8: 8.0,
            alpha_3: 3.0,
            beta_3: 2.5,
            eta: 0.2,
            form: Ref2Form::Derived,
        }
    }
}

impl Ref2Params {
    /// Constraints: `k_5 > 1`, `0 < k_6 < 1`, `k_7, k_8, alpha_3, beta_3 > 0`, `eta >= 0`.
    /// Errors name `prefix.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |n: &str| format!("{prefix}.{n}");
        if !(self.k_5.is_finite() && self.k_5 > 1.0) {
            return Err(config_err(
                f("k_5"),
                format!("must be a finite number > 1 (Lemma 1), got {}", self.k_5),
            ));
        }
        if !(self.k_6.is_finite() && self.k_6 > 0.0 && self.k_6 < 1.0) {
            return Err(config_err(
                f("k_6"),
                format!("must be a finite number in (0, 1), got {}", self.k_6),
            ));
        }
        check_positive(&f("k_7"), self.k_7)?;
        check_positive(&f("k_8"), self.k_8)?;
        check_positive(&f("alpha_3"), self.alpha_3)?;
        check_positive(&f("beta_3"), self.beta_3)?;
        check_nonneg(&f("eta"), self.eta)?;
        Ok(())
    }

    /// The integrand of (47), `alpha_3 sig^(k_5)(e_2) + beta_3 sig^(k_6)(e_2)`, rad/s^2.
    #[inline]
    pub fn integrand(&self, e_2: f64) -> f64 {
        self.alpha_3 * sig(e_2, self.k_5) + self.beta_3 * sig(e_2, self.k_6)
    }
}

/// Reference 2's law with its integral states `[s_1 (n), I (n)]`.
#[derive(Clone, Debug)]
pub(super) struct Chen {
    pub(super) p: Ref2Params,
    pub(super) boundary_layer: f64,
    /// `state[..n] = s_1 = int e` (rad·s), `state[n..] = I = int(...)` (rad/s).
    pub(super) state: Vec<f64>,
}

impl Chen {
    /// (48) in the configured form: advances the integrals, writes desired `U` and `s = s_2`.
    pub(super) fn desired(
        &mut self,
        inp: &ControlInput,
        adt: &[f64],
        model: &JointModel,
        big_u: &mut [f64],
        s: &mut [f64],
    ) {
        let m = model.m;
        let n = big_u.len();
        let dt = if inp.dt_since_last.is_finite() {
            inp.dt_since_last.max(0.0)
        } else {
            0.0
        };
        let (s1, integ) = self.state.split_at_mut(n);
        for i in 0..n {
            let e = inp.phi[i] - inp.phi_d[i];
            let ed = inp.v_phi[i] - inp.phi_d_dot[i];
            s1[i] += dt * e;
            let e2 = ed + self.p.k_7 * e + s1[i];
            let g = self.p.integrand(e2);
            integ[i] += dt * g;
            let s2 = e2 + integ[i];
            big_u[i] = match self.p.form {
                Ref2Form::Derived => {
                    cancel_terms(model, inp, adt, i)
                        - m * inp.d_hat[i]
                        - self.p.k_8 * s2
                        - self.p.eta * switching(s2, self.boundary_layer)
                        + m * (inp.phi_d_ddot[i] - self.p.k_7 * ed - e - g)
                }
                Ref2Form::Printed => {
                    (model.c_n * inp.v_phi[i] - model.c_p * inp.v_t * adt[i]) / m
                        - inp.d_hat[i]
                        - self.p.k_8 * s2
                        - self.p.eta * switching(s2, self.boundary_layer)
                        + m * (inp.phi_d_ddot[i] - self.p.k_7 * ed - e + g)
                }
            };
            s[i] = s2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_fields() {
        let ok = Ref2Params::default();
        assert!(ok.validate("c.ref2").is_ok());
        let cases = [
            (
                Ref2Params {
                    k_5: 1.0,
                    ..ok.clone()
                },
                "c.ref2.k_5",
            ),
            (
                Ref2Params {
                    k_6: 1.0,
                    ..ok.clone()
                },
                "c.ref2.k_6",
            ),
            (
                Ref2Params {
                    k_6: 0.0,
                    ..ok.clone()
                },
                "c.ref2.k_6",
            ),
            (
                Ref2Params {
                    k_7: 0.0,
                    ..ok.clone()
                },
                "c.ref2.k_7",
            ),
            (
                Ref2Params {
                    k_8: -1.0,
                    ..ok.clone()
                },
                "c.ref2.k_8",
            ),
            (
                Ref2Params {
                    alpha_3: f64::NAN,
                    ..ok.clone()
                },
                "c.ref2.alpha_3",
            ),
            (
                Ref2Params {
                    eta: -0.1,
                    ..ok.clone()
                },
                "c.ref2.eta",
            ),
        ];
        for (p, field) in cases {
            let e = p.validate("c.ref2").unwrap_err().to_string();
            assert!(e.starts_with(&format!("{field}:")), "{e}");
        }
    }

    #[test]
    fn integrals_advance_by_right_rectangles() {
        let n = 2;
        let model = JointModel {
            m: 1.0,
            c_n: 3.0,
            c_p: 0.0,
        };
        let mut c = Chen {
            p: Ref2Params::default(),
            boundary_layer: 0.0,
            state: vec![0.0; 2 * n],
        };
        let phi = [0.1, -0.2];
        let zero = [0.0; 2];
        let mut big_u = [0.0; 2];
        let mut s = [0.0; 2];
        let adt = [0.0; 2];
        let mut inp = ControlInput {
            phi: &phi,
            v_phi: &zero,
            d_hat: &zero,
            phi_d: &zero,
            phi_d_dot: &zero,
            phi_d_ddot: &zero,
            v_t: 0.0,
            dt_since_last: 0.0,
        };
        c.desired(&inp, &adt, &model, &mut big_u, &mut s);
        assert_eq!(c.state, vec![0.0; 4]);
        // s_2 = e_2 = k_7 e at the first evaluation
        assert!((s[0] - 0.2).abs() < 1e-15 && (s[1] + 0.4).abs() < 1e-15);
        inp.dt_since_last = 0.01;
        c.desired(&inp, &adt, &model, &mut big_u, &mut s);
        let p = Ref2Params::default();
        for (i, &e) in phi.iter().enumerate() {
            let s1 = 0.01 * e;
            assert!((c.state[i] - s1).abs() < 1e-15);
            let e2 = p.k_7 * e + s1;
            let integ = 0.01 * p.integrand(e2);
            assert!((c.state[n + i] - integ).abs() < 1e-15);
            assert!((s[i] - (e2 + integ)).abs() < 1e-15);
        }
    }
}
