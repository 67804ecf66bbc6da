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
//! positive only when `q > 0.8 k`, which with `q k < 1` needs `k < 1.118` (it is singular for
//! most admissible sets), so the default is `5q - 2/k` ([`LamInRule`]); parameter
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
    /// `lam_in = 5 q - 4 k`, the literal reading of Lemma 4 (<= 0, and rejected, unless
    /// `q > 0.8 k`, which `q k < 1` allows only for `k < 1.118`).
    #[serde(rename = "5q-4k")]
    FiveQMinusFourK,
    /// `lam_in = q`: both inner exponents equal (the reading under which (16) held numerically).
    #[serde(rename = "q")]
    Q,
    /// `lam_in` given explicitly by the `lam_in` field.
    #[serde(rename = "explicit")]
    Explicit,
}

/// Which exponent form the proposed law's surface (30) and reaching law (34), (36) use. Both
/// are odd profiles `F(|z|) sign(z)` built from the same gains and the same `eps`, `lam`
/// switching rules; they differ in the exponents and in where `xi` sits.
///
/// - `Lemma4`: the system (15) itself, `F(r) = xi(r) (l_1 r^eps + l_2 r^lam)^k`.
/// - `Printed`: the form typeset in (30), (34), (36),
///   `xi^(1/k) l_1 sig^(2 eps - 1/k)(z) + xi^(1/k) l_2 sig^(2 lam - 1/k)(z)` raised to `k`, i.e.
///   `F(r) = xi(r) (l_1 r^(2 eps - 1/k) + l_2 r^(2 lam - 1/k))^k`. It is the form for which
///   `z F(|z|) sign(z) = xi(z) (l_1 |z|^(2 eps) + l_2 |z|^(2 lam))^k`, the Lemma 4 system in
///   `V = z^2 / 2` of (A.20)-(A.21) and (A.23). Near 0 it behaves as `r^(2 q k - 1)` (needs
///   `2 q k > 1`), outside the unit ball as `r^(2 p k - 1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ExponentForm {
    /// `F(r) = xi (l_1 r^eps + l_2 r^lam)^k` (Lemma 4, Eq. 15; default).
    #[default]
    #[serde(rename = "lemma4")]
    Lemma4,
    /// `F(r) = xi (l_1 r^(2 eps - 1/k) + l_2 r^(2 lam - 1/k))^k` (Eq. 30, 34, 36 as printed).
    #[serde(rename = "printed")]
    Printed,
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
        self.value_deriv(r).1
    }

    /// `(F(r), F'(r))` for `r > 0`, the profile with the bits of [`FtGains::value`]: their
    /// shared `xi`, powers and inner sum are evaluated once (the NTSM surface needs both at
    /// every control evaluation: 4 `powf` and 1 `exp` instead of 7 and 2).
    #[inline]
    pub fn value_deriv(&self, r: f64) -> (f64, f64) {
        let (xi, dxi) = self.xi(r);
        if r >= 1.0 {
            let g = (self.l_1 + self.l_2).powf(self.k);
            let pk = self.p * self.k;
            let rpk = r.powf(pk);
            (xi * g * rpk, dxi * g * rpk + xi * g * pk * r.powf(pk - 1.0))
        } else {
            let lam = self.lam_in();
            let rq = r.powf(self.q);
            let rl = r.powf(lam);
            let inner = self.l_1 * rq + self.l_2 * rl;
            let dinner = self.l_1 * self.q * rq / r + self.l_2 * lam * rl / r;
            let ik = inner.powf(self.k);
            (
                xi * ik,
                dxi * ik + xi * self.k * inner.powf(self.k - 1.0) * dinner,
            )
        }
    }

    /// The exponents `(2 eps - 1/k, 2 lam - 1/k)` of the printed form inside the unit ball
    /// (`r < 1`: `eps = q`, `lam = lam_in`); outside both are `2 p - 1/k`.
    #[inline]
    pub fn printed_inner_exponents(&self) -> (f64, f64) {
        let ik = 1.0 / self.k;
        (2.0 * self.q - ik, 2.0 * self.lam_in() - ik)
    }

    /// The printed-form profile `(F(r), F'(r))` for `r > 0` ([`ExponentForm::Printed`]):
    /// `xi (l_1 + l_2)^k r^(2 p k - 1)` for `r >= 1`, `xi (l_1 r^a + l_2 r^b)^k` with
    /// `(a, b)` = [`FtGains::printed_inner_exponents`] for `r < 1`. Continuous at `r = 1`.
    #[inline]
    pub fn printed_value_deriv(&self, r: f64) -> (f64, f64) {
        let (xi, dxi) = self.xi(r);
        if r >= 1.0 {
            let g = (self.l_1 + self.l_2).powf(self.k);
            let e = 2.0 * self.p * self.k - 1.0;
            let re = r.powf(e);
            (xi * g * re, dxi * g * re + xi * g * e * re / r)
        } else {
            let (ea, eb) = self.printed_inner_exponents();
            let ra = r.powf(ea);
            let rb = r.powf(eb);
            let inner = self.l_1 * ra + self.l_2 * rb;
            let dinner = (self.l_1 * ea * ra + self.l_2 * eb * rb) / r;
            let ik = inner.powf(self.k);
            (
                xi * ik,
                dxi * ik + xi * self.k * inner.powf(self.k - 1.0) * dinner,
            )
        }
    }

    /// `(F(r), F'(r))` for `r > 0` in the given form (`Lemma4` is [`FtGains::value_deriv`],
    /// bit for bit).
    #[inline]
    pub fn form_value_deriv(&self, r: f64, form: ExponentForm) -> (f64, f64) {
        match form {
            ExponentForm::Lemma4 => self.value_deriv(r),
            ExponentForm::Printed => self.printed_value_deriv(r),
        }
    }

    /// `F(|z|) sign(z)` in the given form (`Lemma4` is [`FtGains::apply`], bit for bit).
    #[inline]
    pub fn form_apply(&self, z: f64, form: ExponentForm) -> f64 {
        match form {
            ExponentForm::Lemma4 => self.apply(z),
            ExponentForm::Printed => {
                if z == 0.0 {
                    0.0
                } else {
                    self.printed_value_deriv(z.abs()).0.copysign(z)
                }
            }
        }
    }

    /// [`FtGains::validate`] plus, for the printed form, the conditions that its profile
    /// vanishes at 0 and is finite: `2 q - 1/k > 0` (i.e. `2 q k > 1`; error names
    /// `prefix.q`) and `2 lam_in - 1/k > 0` (error names `prefix.lam_in`).
    pub fn validate_form(&self, prefix: &str, form: ExponentForm) -> Result<()> {
        self.validate(prefix)?;
        if form == ExponentForm::Printed {
            let f = |name: &str| {
                if prefix.is_empty() {
                    name.to_string()
                } else {
                    format!("{prefix}.{name}")
                }
            };
            let (ea, eb) = self.printed_inner_exponents();
            if !(ea.is_finite() && ea > 0.0) {
                return Err(config_err(
                    f("q"),
                    format!(
                        "the printed exponent form needs 2 q - 1/k > 0 (2 q k > 1): q = {}, \
                         k = {}, 2 q - 1/k = {ea}",
                        self.q, self.k
                    ),
                ));
            }
            if !(eb.is_finite() && eb > 0.0) {
                return Err(config_err(
                    f("lam_in"),
                    format!(
                        "the printed exponent form needs 2 lam_in - 1/k > 0: lam_in = {}, \
                         k = {}, 2 lam_in - 1/k = {eb}",
                        self.lam_in(),
                        self.k
                    ),
                ));
            }
        }
        Ok(())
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
    /// analytic tail `r^(1-ek) / (l^k (1-ek))` below `r = 1e-12`, where `e` is the smaller inner
    /// exponent and `l` its gain (that term dominates there).
    pub fn settling_time(&self, z0: f64) -> f64 {
        let r0 = z0.abs();
        if r0 == 0.0 {
            return 0.0;
        }
        let r_min: f64 = 1e-12_f64.min(r0);
        // below r_min the term with the smaller exponent dominates: F ~ xi(0) (l r^e)^k, xi(0) = 1
        let lam = self.lam_in();
        let (e, l) = if (self.q - lam).abs() < 1e-12 {
            (self.q, self.l_1 + self.l_2)
        } else if self.q < lam {
            (self.q, self.l_1)
        } else {
            (lam, self.l_2)
        };
        let ek = e * self.k;
        let tail = r_min.powf(1.0 - ek) / (l.powf(self.k) * (1.0 - ek));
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

/// Measured settling times of Lemma 4's system (15): for each `z0` in `z0s` (any order, any sign),
/// the pair `(z0, T(z0))` with `T(z0) = integral_0^|z0| dr / F(r)` (the exact settling time of the
/// scalar system), in the order given.
///
/// One cumulative pass: the `|z0|` are sorted and the integral is accumulated segment by segment
/// (composite Simpson in `u = ln r`, about 64 intervals per unit of `u`, split at `r = 1`). Below
/// `r = 1e-12` the tail is integrated numerically too (the integrand behaves like `r^(1 - m k)`
/// with `m = min(q, lam_in)`; 48 intervals per e-fold of it, down to where it has fallen by
/// `e^-40`), so the result is right whichever inner term dominates near 0. It agrees with
/// [`FtGains::settling_time`] when `lam_in > q` (tested); for `lam_in <= q` that function's analytic
/// tail (which keeps only the `l_1 r^q` term) overstates `T` slightly, this one does not.
/// Cost is about that of one quadrature over the whole range, so grids of parameter sets stay
/// cheap. Reproduction scripts call this to tabulate `T(z0)` against the bounds (16), (7), (9)
/// and [`FtGains::t_max_provable`].
pub fn lemma4_settling_report(g: &FtGains, z0s: &[f64]) -> Vec<(f64, f64)> {
    const R_MIN: f64 = 1e-12;
    let simpson = |a: f64, b: f64, per_unit: f64| {
        if b <= a {
            return 0.0;
        }
        let mut n = ((b - a) * per_unit).ceil() as usize;
        n = n.max(8);
        n += n % 2;
        let h = (b - a) / n as f64;
        let f = |u: f64| {
            let r = u.exp();
            let v = g.value(r);
            if v > 0.0 {
                r / v
            } else {
                0.0
            }
        };
        let mut s = f(a) + f(b);
        for i in 1..n {
            let w = if i % 2 == 1 { 4.0 } else { 2.0 };
            s += w * f(a + h * i as f64);
        }
        s * h / 3.0
    };
    // tail: integral_0^r of dr / F(r) for r <= R_MIN
    let mk = g.q.min(g.lam_in()) * g.k;
    let tail = |r: f64| {
        let u1 = r.ln();
        // 40 e-folds of the tail integrand r^(1 - mk), but never below the smallest normal f64
        // (for mk near 1 the tail is long; what lies below e^-700 is < e^(-700 (1 - mk)) of it)
        let u0 = (u1 - 40.0 / (1.0 - mk)).max(-700.0);
        // Simpson's relative error ~ (h (1 - mk))^4 / 180: 48 intervals per e-fold, ~1e-9
        simpson(u0, u1, 48.0 * (1.0 - mk))
    };
    let mut order: Vec<usize> = (0..z0s.len()).collect();
    order.sort_by(|&i, &j| z0s[i].abs().total_cmp(&z0s[j].abs()));
    let mut out = vec![(0.0, 0.0); z0s.len()];
    let mut r_prev = R_MIN;
    let mut t_prev = tail(R_MIN);
    for &i in &order {
        let r = z0s[i].abs();
        let t = if r == 0.0 {
            0.0
        } else if r <= R_MIN {
            tail(r)
        } else {
            let (u0, u1) = (r_prev.ln(), r.ln());
            // split at u = 0 (r = 1) where the profile changes form
            t_prev += simpson(u0, u1.min(0.0), 64.0) + simpson(u0.max(0.0), u1, 64.0);
            r_prev = r;
            t_prev
        };
        out[i] = (z0s[i], t);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The combined call's profile is the bits of [`FtGains::value`], inside and outside
        /// the unit ball, for random admissible gains (its slope is [`FtGains::deriv`], tested
        /// against finite differences of the profile below).
        #[test]
        fn value_deriv_is_value_and_deriv(
            a in 1.0f64..3.0, b in 0.1f64..5.0, c in 0.5f64..2.0, l_1 in 0.1f64..20.0,
            l_2 in 0.1f64..20.0, p in 1.01f64..2.0, q in 0.3f64..0.99, k in 0.8f64..1.5,
            log_r in -12.0f64..4.0,
        ) {
            let g = FtGains { a, b, c, l_1, l_2, p, q, k, ..FtGains::default() };
            prop_assume!(g.validate("g").is_ok());
            let r = 10f64.powf(log_r);
            let (v, d) = g.value_deriv(r);
            prop_assert_eq!(v.to_bits(), g.value(r).to_bits());
            prop_assert!(d.is_finite() && d > 0.0);
        }
    }

    proptest! {
        /// The printed form's slope is the derivative of its value (central differences,
        /// inside and outside the unit ball), it is positive, and `r F(r)` is the Lemma 4
        /// system in `V = r^2 / 2` of (A.20)-(A.23): `xi (l_1 r^(2 eps) + l_2 r^(2 lam))^k`.
        #[test]
        fn printed_form_slope_is_its_derivative_and_gives_the_lemma4_system_in_v(
            a in 1.0f64..3.0, b in 0.1f64..5.0, c in 0.5f64..2.0, l_1 in 0.1f64..20.0,
            l_2 in 0.1f64..20.0, p in 1.01f64..2.0, q in 0.3f64..0.99, k in 0.8f64..1.5,
            log_r in -6.0f64..1.0,
        ) {
            let g = FtGains { a, b, c, l_1, l_2, p, q, k, ..FtGains::default() };
            prop_assume!(g.validate_form("g", ExponentForm::Printed).is_ok());
            let r = 10f64.powf(log_r);
            prop_assume!((r - 1.0).abs() > 1e-4); // the exponents switch at r = 1
            let (v, d) = g.printed_value_deriv(r);
            prop_assert!(v > 0.0 && d > 0.0 && d.is_finite());
            let h = 1e-6 * r;
            let fd = (g.printed_value_deriv(r + h).0 - g.printed_value_deriv(r - h).0) / (2.0 * h);
            prop_assert!((fd - d).abs() <= 1e-5 * d.abs().max(1e-6), "fd {} vs {}", fd, d);
            let (eps, lam) = if r >= 1.0 { (p, p) } else { (q, g.lam_in()) };
            let want = g.xi(r).0 * (l_1 * r.powf(2.0 * eps) + l_2 * r.powf(2.0 * lam)).powf(k);
            prop_assert!((r * v - want).abs() <= 1e-12 * want, "{} vs {}", r * v, want);
            // the printed profile is odd through form_apply
            prop_assert_eq!(g.form_apply(-r, ExponentForm::Printed), -v);
        }
    }

    #[test]
    fn lemma4_form_is_the_bits_of_value_deriv_and_apply() {
        let g = FtGains::default();
        for r in [1e-9, 0.003, 0.5, 1.0, 7.0] {
            let (v, d) = g.form_value_deriv(r, ExponentForm::Lemma4);
            assert_eq!(v.to_bits(), g.value_deriv(r).0.to_bits());
            assert_eq!(d.to_bits(), g.value_deriv(r).1.to_bits());
            for z in [r, -r] {
                assert_eq!(
                    g.form_apply(z, ExponentForm::Lemma4).to_bits(),
                    g.apply(z).to_bits()
                );
            }
            // the two forms differ away from r = 1
            if (r - 1.0).abs() > 1e-9 {
                assert_ne!(g.printed_value_deriv(r).0, v);
            }
        }
        assert_eq!(g.form_apply(0.0, ExponentForm::Printed), 0.0);
        // continuous at r = 1 where the exponents switch
        let lo = g.printed_value_deriv(1.0 - 1e-12).0;
        let hi = g.printed_value_deriv(1.0).0;
        assert!((lo - hi).abs() < 1e-9, "{lo} vs {hi}");
    }

    #[test]
    fn printed_form_validation_names_q_and_lam_in() {
        let ok = FtGains::default();
        assert!(ok.validate_form("x", ExponentForm::Printed).is_ok());
        // 2 q k = 0.96 <= 1: admissible for Lemma 4, not for the printed form
        let g = FtGains { q: 0.4, ..ok };
        assert!(g.validate_form("x", ExponentForm::Lemma4).is_ok());
        let e = g
            .validate_form("x", ExponentForm::Printed)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.q:") && e.contains("2 q k > 1"), "{e}");
        // 2 lam_in - 1/k <= 0 with an explicit small lam_in
        let g = FtGains {
            lam_in_rule: LamInRule::Explicit,
            lam_in: 0.3,
            ..ok
        };
        assert!(g.validate_form("x", ExponentForm::Lemma4).is_ok());
        let e = g
            .validate_form("x", ExponentForm::Printed)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.lam_in:"), "{e}");
        // the Lemma 4 constraints still come first
        let g = FtGains { q: 0.9, ..ok };
        let e = g
            .validate_form("x", ExponentForm::Printed)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.q:") && e.contains("q*k < 1"), "{e}");
    }

    #[test]
    fn settling_report_is_finite_for_qk_near_one() {
        let g = FtGains {
            q: 0.95 / 1.2 * 0.999,
            ..FtGains::default()
        };
        g.validate("g").unwrap();
        for (_, t) in lemma4_settling_report(&g, &[1e-6, 1.0, 1e6]) {
            assert!(t.is_finite() && t > 0.0 && t < g.t_max_provable(), "{t}");
        }
    }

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

    // ---- Lemma 4 settling-time measurements (h3) ----

    /// The (p, q, k) triples of the grid: all satisfy q k < 1 < p k and 5q - 2/k > 0.
    /// The first is the RECONSTRUCTION §4 example.
    const PQK: [(f64, f64, f64); 4] = [
        (1.2, 0.6, 1.2),
        (1.5, 0.5, 1.0),
        (2.0, 0.8, 1.0),
        (0.8, 0.3, 2.0),
    ];

    /// 40 log-spaced initial conditions from 1e-6 to 1e6.
    fn z0_grid() -> Vec<f64> {
        (0..40)
            .map(|i| 10f64.powf(-6.0 + 12.0 * f64::from(i) / 39.0))
            .collect()
    }

    /// a in {1, 1.5, 3}; b, c, l_1, l_2 in {0.5, 1, 2}; (p, q, k) from [`PQK`]; one lam_in rule.
    fn grid(rule: LamInRule) -> Vec<FtGains> {
        let mut out = Vec::new();
        for a in [1.0, 1.5, 3.0] {
            for b in [0.5, 1.0, 2.0] {
                for c in [0.5, 1.0, 2.0] {
                    for l_1 in [0.5, 1.0, 2.0] {
                        for l_2 in [0.5, 1.0, 2.0] {
                            for (p, q, k) in PQK {
                                out.push(FtGains {
                                    lam_in_rule: rule,
                                    ..FtGains::new(a, b, c, l_1, l_2, p, q, k)
                                });
                            }
                        }
                    }
                }
            }
        }
        out
    }

    fn worst_settling(g: &FtGains) -> f64 {
        lemma4_settling_report(g, &z0_grid())
            .iter()
            .map(|&(_, t)| t)
            .fold(0.0, f64::max)
    }

    #[test]
    fn lemma4_worst_settling_below_provable_bound_on_grid() {
        let z0s = z0_grid();
        for rule in [LamInRule::FiveQMinusTwoOverK, LamInRule::Q] {
            for g in grid(rule) {
                g.validate("g").unwrap();
                let rep = lemma4_settling_report(&g, &z0s);
                // T(z0) is increasing in |z0| (integral of a positive function)
                for w in rep.windows(2) {
                    assert!(w[1].1 > w[0].1, "{g:?}: not increasing {w:?}");
                }
                let worst = rep.iter().map(|&(_, t)| t).fold(0.0, f64::max);
                let bound = g.t_max_provable();
                assert!(
                    worst.is_finite() && worst > 0.0 && worst < bound,
                    "{g:?}: worst settling {worst} >= provable bound {bound}"
                );
            }
        }
    }

    #[test]
    fn settling_report_matches_settling_time() {
        // where lam_in > q (l_1 r^q dominates near 0, the regime of settling_time's tail; its
        // relative error there is about (l_2/l_1) k 1e-12^(lam_in - q))
        let z0s = [-3.0, 1e-13, 1e-6, 0.37, 1.0, 2.5, 1e3, 1e6, 0.0];
        for (p, q, k, tol) in [
            (1.2, 0.6, 1.2, 1e-7),
            (2.0, 0.8, 1.0, 1e-7),
            (0.8, 0.3, 2.0, 1e-5),
        ] {
            for (a, c) in [(1.0, 0.5), (3.0, 2.0)] {
                let g = FtGains::new(a, 0.5, c, 2.0, 0.5, p, q, k);
                let rep = lemma4_settling_report(&g, &z0s);
                for (i, &(z0, t)) in rep.iter().enumerate() {
                    assert_eq!(z0, z0s[i]);
                    if z0.abs() < 1e-12 && tol > 1e-7 {
                        continue; // pure tail: settling_time's analytic form is the approximation
                    }
                    let want = g.settling_time(z0);
                    assert!(
                        (t - want).abs() <= tol * want.max(1e-300),
                        "{g:?} z0={z0}: report {t} vs settling_time {want}"
                    );
                }
            }
        }
    }

    /// Time for RK4 on `z' = -apply(z)` to bring `|z|` below `z_end`; the step is
    /// `min(dt_max, h |z| / |z'|)` so that every step moves `ln |z|` by at most about `h`.
    fn rk4_time_to(g: &FtGains, z0: f64, z_end: f64) -> f64 {
        let f = |z: f64| -g.apply(z);
        let (mut z, mut t) = (z0, 0.0);
        let (h, dt_max): (f64, f64) = (2e-3, 1e-3);
        let mut steps = 0usize;
        while z.abs() >= z_end {
            let fz = f(z);
            let dt = dt_max.min(h * z.abs() / fz.abs());
            let k1 = fz;
            let k2 = f(z + 0.5 * dt * k1);
            let k3 = f(z + 0.5 * dt * k2);
            let k4 = f(z + dt * k3);
            let z_new = z + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            if z_new.abs() < z_end {
                // linear interpolation of ln|z| for the crossing time inside the step
                let frac = (z.abs().ln() - z_end.ln()) / (z.abs().ln() - z_new.abs().ln());
                return t + frac * dt;
            }
            z = z_new;
            t += dt;
            steps += 1;
            assert!(steps < 2_000_000, "RK4 did not converge");
        }
        t
    }

    #[test]
    fn settling_time_matches_direct_rk4_integration() {
        let z_end = 1e-9;
        let sets = [
            FtGains::default(),
            FtGains {
                lam_in_rule: LamInRule::Q,
                ..FtGains::default()
            },
            FtGains::new(3.0, 0.5, 2.0, 0.5, 2.0, 2.0, 0.8, 1.0),
            FtGains::new(1.0, 2.0, 0.5, 1.0, 0.5, 0.8, 0.3, 2.0),
        ];
        for g in sets {
            for z0 in [-0.5, 3.0, 1e4] {
                let t_rk4 = rk4_time_to(&g, z0, z_end);
                let t_quad = g.settling_time(z0) - g.settling_time(z_end);
                assert!(
                    (t_rk4 - t_quad).abs() < 0.02 * t_quad,
                    "{g:?} z0={z0}: RK4 {t_rk4} vs quadrature {t_quad}"
                );
            }
        }
    }

    /// MEASUREMENT, not an assertion of the paper's claim: how often the worst measured settling
    /// time over z0 in [1e-6, 1e6] exceeds the paper's bound (16) and the bounds (7), (9) of
    /// Lemmas 2-3 evaluated with the same parameters (mapping: Lemma 2 with p_1 = l_1, p_2 = l_2,
    /// q_1 = q, q_2 = p, k; Lemma 3 with p_1 = l_1, p_2 = l_2, q_1 = p k, q_2 = q k). Run with
    /// `cargo test measure_lemma4 -- --nocapture`. Asserts only the structural facts the printout
    /// relies on.
    #[test]
    fn measure_lemma4_against_bounds_16_7_9() {
        for rule in [LamInRule::FiveQMinusTwoOverK, LamInRule::Q] {
            let sets = grid(rule);
            let (mut n16, mut n7, mut n9) = (0usize, 0usize, 0usize);
            let (mut r16, mut r7, mut r9) = (0.0f64, 0.0f64, 0.0f64);
            let mut r_prov = 0.0f64;
            let mut n16_by_pqk = [0usize; 4];
            let mut n16_by_a = [0usize; 3];
            let (mut b16_lt_7, mut b16_lt_9) = (0usize, 0usize);
            for (idx, g) in sets.iter().enumerate() {
                let w = worst_settling(g);
                let t16 = g.t_max_16();
                let t7 = t_max_lemma2(g.l_1, g.l_2, g.q, g.p, g.k);
                let t9 = t_max_lemma3(g.l_1, g.l_2, g.p * g.k, g.q * g.k);
                if w > t16 {
                    n16 += 1;
                    n16_by_pqk[idx % 4] += 1;
                    n16_by_a[idx / (sets.len() / 3)] += 1;
                }
                b16_lt_7 += usize::from(t16 < t7);
                b16_lt_9 += usize::from(t16 < t9);
                n7 += usize::from(w > t7);
                n9 += usize::from(w > t9);
                r16 = r16.max(w / t16);
                r7 = r7.max(w / t7);
                r9 = r9.max(w / t9);
                r_prov = r_prov.max(w / g.t_max_provable());
            }
            let n = sets.len();
            println!(
                "lam_in rule {rule:?}: {n} sets; worst T > (16) in {n16} ({:.1}%), > (7) in {n7} ({:.1}%), \
                 > (9) in {n9} ({:.1}%); max ratio T/(16) = {r16:.3}, T/(7) = {r7:.3}, T/(9) = {r9:.3}, \
                 T/provable = {r_prov:.3}; (16) exceeded by (p,q,k) {n16_by_pqk:?} of {} each, \
                 by a in [1, 1.5, 3] {n16_by_a:?} of {} each; formula (16) < (7) in {b16_lt_7}, \
                 (16) < (9) in {b16_lt_9}",
                100.0 * n16 as f64 / n as f64,
                100.0 * n7 as f64 / n as f64,
                100.0 * n9 as f64 / n as f64,
                n / 4,
                n / 3,
            );
            assert!(r_prov < 1.0);
        }
        let g = FtGains::default();
        let w = worst_settling(&g);
        println!(
            "example a=1.5,b=c=1,l1=2,l2=1,p=1.2,q=0.6,k=1.2, lam_in=5q-2/k: worst T = {w:.4} s, \
             (16) = {:.4}, (7) = {:.4}, (9) = {:.4}, provable = {:.4}",
            g.t_max_16(),
            t_max_lemma2(g.l_1, g.l_2, g.q, g.p, g.k),
            t_max_lemma3(g.l_1, g.l_2, g.p * g.k, g.q * g.k),
            g.t_max_provable()
        );
        let gq = FtGains {
            lam_in_rule: LamInRule::Q,
            ..g
        };
        println!(
            "same with lam_in = q: worst T = {:.4} s",
            worst_settling(&gq)
        );
        // RECONSTRUCTION §4 reports 1.69 s for the example under 5q - 2/k: same quadrature.
        assert!((w - 1.69).abs() < 0.01, "{w}");
    }

    /// Analytic counterexample to (16): with `a = 1` (`xi = 1`), `k = 1` and `lam_in = q` the
    /// profile is `(l_1 + l_2) r^q` inside the unit ball, so `T(1) = 1/((l_1 + l_2)(1 - q))`
    /// exactly, while the inner term of (16) is `(1 - s ln(1 + 1/s)) / (l_1 (1 - q))` with
    /// `s = l_2/l_1`, which is smaller because `s ln(1 + 1/s) > s/(1 + s)`. The outer terms agree
    /// (both `1/((l_1 + l_2)(p - 1))`), so the measured settling time exceeds (16).
    #[test]
    fn bound_16_fails_whenever_xi_is_one_and_k_is_one() {
        for l_1 in [0.5, 1.0, 2.0] {
            for l_2 in [0.5, 1.0, 2.0] {
                for (p, q) in [(1.5, 0.5), (2.0, 0.8), (3.0, 0.2)] {
                    let g = FtGains {
                        lam_in_rule: LamInRule::Q,
                        ..FtGains::new(1.0, 1.0, 1.0, l_1, l_2, p, q, 1.0)
                    };
                    let rep = lemma4_settling_report(&g, &[1e-13, 0.3, 1.0, 1e6]);
                    // exact inside the unit ball: T(z0) = z0^(1-q) / ((l_1 + l_2)(1 - q))
                    for &(z0, t) in &rep[..3] {
                        let want = z0.powf(1.0 - q) / ((l_1 + l_2) * (1.0 - q));
                        assert!((t - want).abs() < 1e-8 * want, "z0={z0}: {t} vs {want}");
                    }
                    let s = l_2 / l_1;
                    let inner_16 = (1.0 - s * (1.0 + 1.0 / s).ln()) / (l_1 * (1.0 - q));
                    assert!(rep[2].1 > inner_16);
                    assert!(rep[3].1 > g.t_max_16(), "{g:?}");
                }
            }
        }
    }
}
