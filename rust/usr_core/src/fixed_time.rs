//! Fixed-time convergent systems: Lemmas 1-3 (Eq. 4-9) and the paper's Lemma 4 (Eq. 15-16).
//!
//! Notation: `sig^a(x) = |x|^a sign(x)`. The paper's family (15) is
//! `z' = -xi(z) sig^k( l_1 sig^eps(z) + l_2 sig^lam(z) )` with
//! `xi(z) = a + (1 - a) exp(-b |z|^c)` for `|z| >= 1` and `a + (1 - a) exp(-b |z|)` for `|z| < 1`,
//! `eps = lam = p` for `|z| >= 1`, and `eps = q`, `lam = lam_in` for `|z| < 1`.
//! Because every term is odd in `z`, the right-hand side is `-F(|z|) sign(z)` with a scalar
//! profile `F(r)`, `r = |z|`; [`FtGains::value`] and [`FtGains::deriv`] evaluate `F` and `F'`.
//!
//! **Reconstruction** (docs/model.md §4): the exponent inside the unit ball, `lam_in`, reads
//! `5q - 4k` in Lemma 4 and `5q - 2/k` in the observer (20) and surface (30). The first is
//! negative for any admissible `k >= 1`, so the default is `5q - 2/k` ([`LamInRule`]); parameter
//! sets with `lam_in <= 0` are rejected.

use crate::error::{check_positive, config_err, Result};
use serde::{Deserialize, Serialize};

/// `sig^a(x) = |x|^a sign(x)`, with `sig^a(0) = 0`.
#[inline]
pub fn sig(x: f64, a: f64) -> f64 {
    if x == 0.0 {
        0.0
    } else {
        x.abs().powf(a).copysign(x)
    }
}

/// `sign(x)` with `sign(0) = 0` (Filippov convention used by the sliding-mode terms).
#[inline]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Which reading of the inner exponent `lam` (for `|z| < 1`) to use. See the module docs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum LamInRule {
    /// `lam_in = 5 q - 2 / k`, the reading of Eq. 20 and Eq. 30 (default).
    #[default]
    #[serde(rename = "5q-2/k")]
    FiveQMinusTwoOverK,
    /// `lam_in = 5 q - 4 k`, the literal reading of Lemma 4 (negative for k >= 1: rejected).
    #[serde(rename = "5q-4k")]
    FiveQMinusFourK,
    /// `lam_in = q`: both inner exponents equal (the reading under which (16) held numerically).
    #[serde(rename = "q")]
    Q,
    /// `lam_in` given explicitly by the `lam_in` field.
    #[serde(rename = "explicit")]
    Explicit,
}

/// Parameters of one instance of the Lemma 4 family (Eq. 15). Dimensionless unless the state it
/// acts on has units; then `l_1`, `l_2` carry `[state]^(1 - exponent) / s` as needed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FtGains {
    /// `a >= 1`: asymptotic value of the gain shaping `xi` (far from the origin `xi -> a`).
    pub a: f64,
    /// `b > 0`: decay rate of `xi`.
    pub b: f64,
    /// `c > 0`: exponent of `|z|` in `xi` for `|z| >= 1`.
    pub c: f64,
    /// `l_1 > 0`: gain of the `sig^eps` term.
    pub l_1: f64,
    /// `l_2 > 0`: gain of the `sig^lam` term.
    pub l_2: f64,
    /// `p > 0` with `p k > 1`: exponent outside the unit ball.
    pub p: f64,
    /// `q > 0` with `q k < 1`: exponent inside the unit ball.
    pub q: f64,
    /// `k > 0`: outer exponent.
    pub k: f64,
    /// Reading of the inner `lam` exponent.
    pub lam_in_rule: LamInRule,
    /// Used only when `lam_in_rule = "explicit"`.
    pub lam_in: f64,
}

impl Default for FtGains {
    /// The numeric example of RECONSTRUCTION §4: `a = 1.5, b = c = 1, l_1 = 2, l_2 = 1,
    /// p = 1.2, q = 0.6, k = 1.2`.
    fn default() -> Self {
        Self {
            a: 1.5,
            b: 1.0,
            c: 1.0,
            l_1: 2.0,
            l_2: 1.0,
            p: 1.2,
            q: 0.6,
            k: 1.2,
            lam_in_rule: LamInRule::FiveQMinusTwoOverK,
            lam_in: 1.0,
        }
    }
}

impl FtGains {
    /// Construct with the default `lam_in` rule.
    pub fn new(a: f64, b: f64, c: f64, l_1: f64, l_2: f64, p: f64, q: f64, k: f64) -> Self {
        Self {
            a,
            b,
            c,
            l_1,
            l_2,
            p,
            q,
            k,
            ..Self::default()
        }
    }

    /// The inner exponent `lam` used for `|z| < 1`.
    pub fn lam_in(&self) -> f64 {
        match self.lam_in_rule {
            LamInRule::FiveQMinusTwoOverK => 5.0 * self.q - 2.0 / self.k,
            LamInRule::FiveQMinusFourK => 5.0 * self.q - 4.0 * self.k,
            LamInRule::Q => self.q,
            LamInRule::Explicit => self.lam_in,
        }
    }

    /// Check the constraints of Lemma 4: `a >= 1`, `b, c, l_1, l_2, p, q, k > 0`, `q k < 1`,
    /// `p k > 1`, `lam_in > 0`. Errors name `prefix.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |name: &str| {
            if prefix.is_empty() {
                name.to_string()
            } else {
                format!("{prefix}.{name}")
            }
        };
        if !(self.a.is_finite() && self.a >= 1.0) {
            return Err(config_err(
                f("a"),
                format!(
                    "must be a finite number >= 1 (so that 1 <= xi <= a), got {}",
                    self.a
                ),
            ));
        }
        for (name, v) in [
            ("b", self.b),
            ("c", self.c),
            ("l_1", self.l_1),
            ("l_2", self.l_2),
            ("p", self.p),
            ("q", self.q),
            ("k", self.k),
        ] {
            check_positive(&f(name), v)?;
        }
        if self.q * self.k >= 1.0 {
            return Err(config_err(
                f("q"),
                format!(
                    "fixed-time constraint q*k < 1 violated: q = {}, k = {}, q*k = {}",
                    self.q,
                    self.k,
                    self.q * self.k
                ),
            ));
        }
        if self.p * self.k <= 1.0 {
            return Err(config_err(
                f("p"),
                format!(
                    "fixed-time constraint p*k > 1 violated: p = {}, k = {}, p*k = {}",
                    self.p,
                    self.k,
                    self.p * self.k
                ),
            ));
        }
        let lam = self.lam_in();
        if !(lam.is_finite() && lam > 0.0) {
            return Err(config_err(
                f("lam_in"),
                format!(
                    "inner exponent lam_in must be > 0, got {lam} (rule {:?}, q = {}, k = {})",
                    self.lam_in_rule, self.q, self.k
                ),
            ));
        }
        Ok(())
    }

    /// `xi(r)` and `d xi / d r` at `r = |z| >= 0`.
    #[inline]
    pub fn xi(&self, r: f64) -> (f64, f64) {
        if r >= 1.0 {
            let rc = r.powf(self.c);
            let e = (-self.b * rc).exp();
            (
                self.a + (1.0 - self.a) * e,
                (1.0 - self.a) * e * (-self.b * self.c * rc / r),
            )
        } else {
            let e = (-self.b * r).exp();
            (self.a + (1.0 - self.a) * e, (1.0 - self.a) * e * (-self.b))
        }
    }

    /// The profile `F(r)`, `r = |z|`: the right-hand side of (15) is `-F(|z|) sign(z)`.
    #[inline]
    pub fn value(&self, r: f64) -> f64 {
        if r <= 0.0 {
            return 0.0;
        }
        let (xi, _) = self.xi(r);
        if r >= 1.0 {
            xi * (self.l_1 + self.l_2).powf(self.k) * r.powf(self.p * self.k)
        } else {
            let inner = self.l_1 * r.powf(self.q) + self.l_2 * r.powf(self.lam_in());
            xi * inner.powf(self.k)
        }
    }

    /// `F'(r)` for `r > 0` (unbounded as `r -> 0` because `q k < 1`).
    #[inline]
    pub fn deriv(&self, r: f64) -> f64 {
        let (xi, dxi) = self.xi(r);
        if r >= 1.0 {
            let g = (self.l_1 + self.l_2).powf(self.k);
            let pk = self.p * self.k;
            dxi * g * r.powf(pk) + xi * g * pk * r.powf(pk - 1.0)
        } else {
            let lam = self.lam_in();
            let rq = r.powf(self.q);
            let rl = r.powf(lam);
            let inner = self.l_1 * rq + self.l_2 * rl;
            let dinner = self.l_1 * self.q * rq / r + self.l_2 * lam * rl / r;
            dxi * inner.powf(self.k) + xi * self.k * inner.powf(self.k - 1.0) * dinner
        }
    }

    /// The odd function `phi(z) = F(|z|) sign(z)`, so that (15) reads `z' = -phi(z)`.
    #[inline]
    pub fn apply(&self, z: f64) -> f64 {
        self.value(z.abs()).copysign(z) * if z == 0.0 { 0.0 } else { 1.0 }
    }

    /// Eq. 16, the paper's settling-time bound for (15):
    /// `1/((l_1+l_2)^k (p k - 1)) + (1 - (l_2/l_1)^k ln(1 + (l_1/l_2)^k)) / (l_1^k (1 - q k))`.
    pub fn t_max_16(&self) -> f64 {
        let k = self.k;
        let outer = 1.0 / ((self.l_1 + self.l_2).powf(k) * (self.p * k - 1.0));
        let r = (self.l_2 / self.l_1).powf(k);
        let inner = (1.0 - r * (1.0 + 1.0 / r).ln()) / (self.l_1.powf(k) * (1.0 - self.q * k));
        outer + inner
    }

    /// The bound that holds whatever the reading of the exponents, since `xi >= 1` and both
    /// terms are non-negative: `1/((l_1+l_2)^k (p k - 1)) + 1/(l_1^k (1 - q k))`.
    pub fn t_max_provable(&self) -> f64 {
        let k = self.k;
        1.0 / ((self.l_1 + self.l_2).powf(k) * (self.p * k - 1.0))
            + 1.0 / (self.l_1.powf(k) * (1.0 - self.q * k))
    }

    /// Time for (15) to reach 0 from `|z0|`: `T(z0) = integral_0^|z0| dr / F(r)`, exact for this
    /// scalar monotone system. Computed by composite Simpson quadrature in `u = ln r` with the
    /// analytic tail `r^(1-qk) / (xi(0) l_1^k (1-qk))` below `r = 1e-12` (where the `l_1 r^q`
    /// term dominates).
    pub fn settling_time(&self, z0: f64) -> f64 {
        let r0 = z0.abs();
        if r0 == 0.0 {
            return 0.0;
        }
        let r_min: f64 = 1e-12_f64.min(r0);
        let qk = self.q * self.k;
        let tail = r_min.powf(1.0 - qk) / (self.l_1.powf(self.k) * (1.0 - qk));
        if r0 <= r_min {
            return tail;
        }
        let (u0, u1) = (r_min.ln(), r0.ln());
        // split at r = 1 where the profile changes form
        let mut t = tail;
        let integrate = |a: f64, b: f64| {
            if b <= a {
                return 0.0;
            }
            let n = 4000usize; // even
            let h = (b - a) / n as f64;
            let g = |u: f64| {
                let r = u.exp();
                r / self.value(r)
            };
            let mut s = g(a) + g(b);
            for i in 1..n {
                let w = if i % 2 == 1 { 4.0 } else { 2.0 };
                s += w * g(a + h * i as f64);
            }
            s * h / 3.0
        };
        t += integrate(u0, u1.min(0.0));
        t += integrate(u0.max(0.0), u1);
        t
    }
}

/// Eq. 5 (Lemma 1, Zuo 2014): bound for `y' = -p_1 sig^(q_1)(y) - p_2 sig^(q_2)(y)`,
/// `q_1 > 1 > q_2 > 0`: `1/(p_1 (q_1 - 1)) + 1/(p_2 (1 - q_2))`.
pub fn t_max_lemma1(p_1: f64, p_2: f64, q_1: f64, q_2: f64) -> f64 {
    1.0 / (p_1 * (q_1 - 1.0)) + 1.0 / (p_2 * (1.0 - q_2))
}

/// Eq. 7 (Lemma 2, Pan et al. 2020): bound for `y' = -(p_1 sig^eps(y) + p_2 sig^lam(y))^k`
/// with `q_1 k < 1 < q_2 k`:
/// `1/((p_1+p_2)^k (q_2 k - 1)) + ln(1 + (p_2/p_1)^k) / (p_2^k (1 - q_1 k))`.
pub fn t_max_lemma2(p_1: f64, p_2: f64, q_1: f64, q_2: f64, k: f64) -> f64 {
    1.0 / ((p_1 + p_2).powf(k) * (q_2 * k - 1.0))
        + (1.0 + (p_2 / p_1).powf(k)).ln() / (p_2.powf(k) * (1.0 - q_1 * k))
}

/// Eq. 9 (Lemma 3, Tian et al. 2020): bound for `y' = -p_1 sig^(k_1)(y) - p_2 sig^(k_2)(y)` with
/// switching exponents (`q_1 > 1`, `0.5 < q_2 < 1`):
/// `ln((p_1+p_2)/p_1) / (p_2 (q_1 - 1)) + ln((p_1+p_2)/p_2) / (p_1 (1 - q_2))`.
pub fn t_max_lemma3(p_1: f64, p_2: f64, q_1: f64, q_2: f64) -> f64 {
    ((p_1 + p_2) / p_1).ln() / (p_2 * (q_1 - 1.0)) + ((p_1 + p_2) / p_2).ln() / (p_1 * (1.0 - q_2))
}

/// Lemma 3's switching exponents: `(k_1, k_2) = (q_1, 1)` for `|y| >= 1`, `(1, q_2)` otherwise.
#[inline]
pub fn lemma3_exponents(y: f64, q_1: f64, q_2: f64) -> (f64, f64) {
    if y.abs() >= 1.0 {
        (q_1, 1.0)
    } else {
        (1.0, q_2)
    }
}

/// Lemma 3's right-hand side magnitude `p_1 sig^(k_1)(y) + p_2 sig^(k_2)(y)` (so `y' = -this`).
#[inline]
pub fn lemma3_apply(y: f64, p_1: f64, p_2: f64, q_1: f64, q_2: f64) -> f64 {
    let (k1, k2) = lemma3_exponents(y, q_1, q_2);
    p_1 * sig(y, k1) + p_2 * sig(y, k2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sig_is_odd_and_zero_at_zero() {
        assert_eq!(sig(0.0, 0.5), 0.0);
        assert!((sig(-4.0, 0.5) + 2.0).abs() < 1e-15);
        assert!((sig(4.0, 0.5) - 2.0).abs() < 1e-15);
    }

    #[test]
    fn profile_is_continuous_at_one_and_xi_in_range() {
        let g = FtGains::default();
        let lo = g.value(1.0 - 1e-12);
        let hi = g.value(1.0);
        assert!((lo - hi).abs() < 1e-9, "{lo} vs {hi}");
        for r in [0.0, 0.1, 0.9, 1.0, 3.0, 100.0] {
            let (xi, _) = g.xi(r);
            assert!((1.0..=g.a).contains(&xi));
        }
    }

    #[test]
    fn derivative_matches_finite_difference() {
        let g = FtGains::default();
        for r in [0.05, 0.3, 0.7, 1.5, 4.0] {
            let h = 1e-6 * r;
            let fd = (g.value(r + h) - g.value(r - h)) / (2.0 * h);
            let an = g.deriv(r);
            assert!(
                (fd - an).abs() < 1e-5 * an.abs().max(1.0),
                "r={r}: {fd} vs {an}"
            );
        }
    }

    #[test]
    fn validation_rejects_each_constraint() {
        let ok = FtGains::default();
        assert!(ok.validate("x").is_ok());
        let cases: [(FtGains, &str); 5] = [
            (FtGains { a: 0.5, ..ok }, "x.a"),
            (FtGains { q: 0.9, ..ok }, "x.q"),
            (FtGains { p: 0.8, ..ok }, "x.p"),
            (
                FtGains {
                    lam_in_rule: LamInRule::FiveQMinusFourK,
                    ..ok
                },
                "x.lam_in",
            ),
            (FtGains { l_2: -1.0, ..ok }, "x.l_2"),
        ];
        for (g, field) in cases {
            let e = g.validate("x").unwrap_err().to_string();
            assert!(e.starts_with(field), "{e}");
        }
    }

    #[test]
    fn settling_time_quadrature_matches_closed_form_power_law() {
        // With a = 1 (xi = 1), lam_in = q and l_2 -> tiny, inside the unit ball F ~ l_1^k r^(qk):
        // T(1) = 1 / (l_1^k (1 - qk)) (plus the negligible l_2 effect).
        let g = FtGains {
            a: 1.0,
            l_2: 1e-9,
            lam_in_rule: LamInRule::Q,
            ..FtGains::default()
        };
        let t = g.settling_time(1.0);
        let want = 1.0 / (g.l_1.powf(g.k) * (1.0 - g.q * g.k));
        assert!((t - want).abs() < 1e-6 * want, "{t} vs {want}");
    }
}
