//! Integral line-of-sight guidance with a variable look-ahead distance (Eq. 22-25) and the
//! heading law that turns it into the gait's joint offset `phi_0` (Eq. 26).
//!
//! Per update, at the centre of mass `(px, py)` and mean heading `theta`:
//! ```text
//! S        = nearest path point, warm-started from the last s*             (virtual particle)
//! e_s      = -(px - S_x) sin(gamma) + (py - S_y) cos(gamma)                 (22)
//! Delta    = Delta_max - (Delta_max - Delta_min) tanh(K e_s^2)^p            (25) (reconstruction)
//!            (delta_halved: the whole right-hand side divided by 2)
//! theta_ref= gamma - atan((e_s + sigma_1 y_int) / Delta)
//! e_theta  = wrap(theta - theta_ref)                                        (23)
//! y_int'   = Delta e_s / ((e_s + sigma_1 y_int)^2 + Delta^2)                (24)
//! phi_0    = -phi_0max z / (k_theta + |z|),  z = e_theta + k_s e_s          (26) (reconstruction)
//! ```
//! Units: `e_s`, `Delta` in m; `y_int' ` is dimensionless, so `y_int` is in s and `sigma_1` in
//! m/s (it plays the role of a speed, as in the integral LOS of Borhaug, Pavlov and Pettersen
//! 2008). Sign convention: with the model's `theta' ~ +e^T phi` (a positive joint offset turns
//! the robot toward positive `theta`), a robot left of the path (`e_s > 0`) or heading left of
//! `theta_ref` gets `phi_0 < 0` and turns right, back toward the path.

use crate::error::{check_range, Range, Result};
use crate::guidance::path::{wrap_angle, Path};
use serde::{Deserialize, Serialize};

/// Which look-ahead distance `Delta` the LOS law uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LookaheadKind {
    /// Eq. 25: `Delta` shrinks from `Delta_max` toward `Delta_min` as `|e_s|` grows (default).
    #[default]
    Variable,
    /// Constant `Delta = delta_fixed_factor N l` (the paper's comparison case, twice the body
    /// length).
    Fixed,
}

/// Configuration section `guidance` (Eq. 22-25).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GuidanceParams {
    /// Look-ahead kind (default `variable`, Eq. 25).
    pub lookahead: LookaheadKind,
    /// Dimensionless, fixed look-ahead `Delta = delta_fixed_factor N l` (m). Default 4.0: the
    /// body is `2 N l` long, so this is the paper's "twice the body length" (5.6 m for Table 4).
    /// Allowed [0.01, 100].
    pub delta_fixed_factor: f64,
    /// Dimensionless, `Delta_max = delta_max_factor N l` (paper: 6, 8.4 m for Table 4).
    /// Allowed [0.01, 100].
    pub delta_max_factor: f64,
    /// Dimensionless, `Delta_min = delta_min_factor N l` (paper: 0.8, 1.12 m for Table 4).
    /// Allowed [0.01, delta_max_factor].
    pub delta_min_factor: f64,
    /// 1/m^2, the gain `K` of Eq. 25 (the paper gives no value). Default 200: `Delta` is halfway
    /// between its bounds (tanh = 0.5) at `|e_s| = 0.052 m`, so the short, aggressive look-ahead
    /// acts until the robot is within a few centimetres of the path (chosen by a closed-loop
    /// sweep on the full robot, docs/model.md §3.2). Allowed [0, 1e6].
    pub k_delta: f64,
    /// Dimensionless exponent `p` on the tanh of Eq. 25 (reconstruction). The extracted text
    /// reads `tanh(K e_s^2) 2`; the default 1 takes the trailing 2 as the superscript of `e_s`
    /// already written, 2 reads it as `tanh^2`. Allowed [0.5, 4].
    pub tanh_exponent: f64,
    /// Eq. 25 with the trailing `2` of the printed `tanh(K e_s^2) 2` read as a divisor of the
    /// whole right-hand side (reconstruction): `Delta = (Delta_max - (Delta_max - Delta_min)
    /// tanh(K e_s^2)^p) / 2`, so `Delta` lies in `[Delta_min/2, Delta_max/2]`. Default `false`
    /// (no division).
    pub delta_halved: bool,
    /// m/s, integral gain `sigma_1` of Eq. 23-24 (the paper gives no value). Default 0.01:
    /// linearised on a straight path the `(e_s, y_int)` loop has damping ratio
    /// `sqrt(U / (4 sigma_1))` (1.9 at U = 0.15 m/s), so the integral removes a current-induced
    /// offset without overshooting after the approach; larger values overshoot. Allowed [0, 10].
    pub sigma_1: f64,
    /// s, anti-windup clamp `|y_int| <= y_int_max` (default 500 s, so the largest integral
    /// correction `sigma_1 y_int_max` is 5 m, a 31-degree crab angle at `Delta_max` of Table 4).
    /// Allowed [0, 1e6].
    pub y_int_max: f64,
}

impl Default for GuidanceParams {
    fn default() -> Self {
        Self {
            lookahead: LookaheadKind::Variable,
            delta_fixed_factor: 4.0,
            delta_max_factor: 6.0,
            delta_min_factor: 0.8,
            k_delta: 200.0,
            tanh_exponent: 1.0,
            delta_halved: false,
            sigma_1: 0.01,
            y_int_max: 500.0,
        }
    }
}

impl GuidanceParams {
    /// Check every field's range.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |name: &str| format!("{prefix}.{name}");
        check_range(
            &f("delta_fixed_factor"),
            self.delta_fixed_factor,
            0.01,
            100.0,
        )?;
        check_range(&f("delta_max_factor"), self.delta_max_factor, 0.01, 100.0)?;
        check_range(
            &f("delta_min_factor"),
            self.delta_min_factor,
            0.01,
            self.delta_max_factor,
        )?;
        check_range(&f("k_delta"), self.k_delta, 0.0, 1e6)?;
        check_range(&f("tanh_exponent"), self.tanh_exponent, 0.5, 4.0)?;
        check_range(&f("sigma_1"), self.sigma_1, 0.0, 10.0)?;
        check_range(&f("y_int_max"), self.y_int_max, 0.0, 1e6)?;
        Ok(())
    }
}

/// Which heading law produces the joint offset `phi_0`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum HeadingKind {
    /// Eq. 26 on the LOS heading error (default).
    #[default]
    Los,
    /// No heading control: `phi_0` is the constant [`HeadingParams::phi_0`] (e.g. when an
    /// external policy sets it).
    Off,
}

/// Configuration section `heading` (Eq. 26).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeadingParams {
    /// Heading law (default `los`).
    pub kind: HeadingKind,
    /// rad, the constant offset used when `kind = off` (default 0), allowed [-1, 1].
    pub phi_0: f64,
    /// 1/m, weight `k_s` of the cross-track error in Eq. 26 (the paper gives no value).
    /// Default 1.0: it adds 1 rad of approach angle per metre of offset to the LOS angle
    /// `atan(e_s / Delta)` (0.12 rad/m at `Delta_max`), i.e. it dominates the position feedback
    /// near the path (closed-loop sweep, docs/model.md §3.2). Allowed [0, 100].
    pub k_s: f64,
    /// rad, the saturation scale `k_theta` of Eq. 26 (the paper gives no value): `|phi_0|` is
    /// half of `phi_0max` at `|z| = k_theta`. Default 0.3 rad: linear gain `phi_0max / k_theta`
    /// = 0.25 for Table 4, full turning authority for heading errors above about 1 rad.
    /// Allowed [1e-3, 100].
    pub k_theta: f64,
    /// rad, bound on `|phi_0|` (reconstruction: the paper's Eq. 26 has none and reaches 1 rad).
    /// `None` uses the caller's default, Liljeback's `N/(2(N-1)) sqrt(c_t c_n)/c_p` (0.076 rad
    /// for Table 4). Allowed [0, 1].
    pub phi_0_max: Option<f64>,
}

impl Default for HeadingParams {
    fn default() -> Self {
        Self {
            kind: HeadingKind::Los,
            phi_0: 0.0,
            k_s: 1.0,
            k_theta: 0.3,
            phi_0_max: None,
        }
    }
}

impl HeadingParams {
    /// Allowed `phi_0`, rad.
    pub const PHI_0_RANGE: Range = Range::closed(-1.0, 1.0);
    /// Allowed `k_s`, 1/m.
    pub const K_S_RANGE: Range = Range::closed(0.0, 100.0);
    /// Allowed `k_theta`, rad.
    pub const K_THETA_RANGE: Range = Range::closed(1e-3, 100.0);
    /// Allowed `phi_0_max` (when given), rad.
    pub const PHI_0_MAX_RANGE: Range = Range::closed(0.0, 1.0);

    /// Check every field's range.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |name: &str| format!("{prefix}.{name}");
        Self::PHI_0_RANGE.check(&f("phi_0"), self.phi_0)?;
        Self::K_S_RANGE.check(&f("k_s"), self.k_s)?;
        Self::K_THETA_RANGE.check(&f("k_theta"), self.k_theta)?;
        if let Some(m) = self.phi_0_max {
            Self::PHI_0_MAX_RANGE.check(&f("phi_0_max"), m)?;
        }
        Ok(())
    }
}

/// Everything one guidance update computed (for the controller, observations and logs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GuidanceOutput {
    /// m, arc length `s*` of the virtual particle.
    pub s: f64,
    /// rad, path tangent angle at `s*`, wrapped to (-pi, pi].
    pub gamma: f64,
    /// 1/m, path curvature at `s*`.
    pub kappa: f64,
    /// m, cross-track error (Eq. 22), positive left of the path.
    pub e_s: f64,
    /// m, look-ahead distance used (Eq. 25, or the fixed value).
    pub delta: f64,
    /// rad, LOS reference heading, wrapped to (-pi, pi].
    pub theta_ref: f64,
    /// rad, heading error `theta - theta_ref` (Eq. 23), wrapped to (-pi, pi].
    pub e_theta: f64,
    /// s, the integral state used in this update (before its Euler advance).
    pub y_int: f64,
    /// rad, the joint offset for the gait (Eq. 26, or the fixed offset when heading is off).
    pub phi_0: f64,
    /// m, virtual particle position x.
    pub path_x: f64,
    /// m, virtual particle position y.
    pub path_y: f64,
}

/// The guidance state of one robot: the particle's arc length `s*` and the integral `y_int`.
#[derive(Clone, Debug)]
pub struct Guidance {
    g: GuidanceParams,
    h: HeadingParams,
    /// m, `Delta_max`, `Delta_min`, fixed `Delta`.
    delta_max: f64,
    delta_min: f64,
    delta_fixed: f64,
    phi_0_max_default: f64,
    phi_0_max: f64,
    s_star: f64,
    y_int: f64,
    /// `[gamma, sin gamma, cos gamma]` of the last path point: the tangent angle is the same
    /// from step to step along straight stretches (every step on a line), so its `sin_cos` is
    /// kept and reused when `gamma` has the same bits (a cache: it never changes a result).
    gamma_sc: [f64; 3],
    /// The `tanh` of Eq. 25 and the `atan` of the LOS angle by the fused kernels on the FMA
    /// paths ([`crate::plant::fastmath::fused::tanh_nonneg`], within 4 ulp of libm, and
    /// [`crate::plant::fastmath::fused::atan`], within 1), else libm.
    #[cfg_attr(not(x86_simd), allow(dead_code))] // a build without FMA paths never reads it
    fast_math: bool,
}

impl Guidance {
    /// A guidance law for a robot of `n_links` links of half-length `l` (m). `phi_0_max_default`
    /// (rad) is used when `h.phi_0_max` is `None`. Parameters are assumed validated.
    pub fn new(
        g: &GuidanceParams,
        h: &HeadingParams,
        n_links: usize,
        l: f64,
        phi_0_max_default: f64,
    ) -> Self {
        let nl = n_links as f64 * l;
        let mut out = Self {
            g: g.clone(),
            h: h.clone(),
            delta_max: g.delta_max_factor * nl,
            delta_min: g.delta_min_factor * nl,
            delta_fixed: g.delta_fixed_factor * nl,
            phi_0_max_default,
            phi_0_max: 0.0,
            s_star: 0.0,
            y_int: 0.0,
            gamma_sc: [f64::NAN; 3],
            fast_math: false,
        };
        out.set_heading(h);
        out
    }

    /// The same guidance with `fast_math` set (default off: libm's `tanh` and `atan`).
    #[must_use]
    pub fn with_fast_math(mut self, on: bool) -> Self {
        self.fast_math = on;
        self
    }

    /// Whether the fused kernels run: `fast_math` on an FMA path.
    #[cfg(x86_simd)]
    #[inline]
    fn fused(&self) -> bool {
        self.fast_math && crate::plant::dispatch::active().fma()
    }

    /// `tanh x` for `x = K e_s^2 >= 0`: the fused kernel with `fast_math` on the FMA paths.
    #[inline]
    #[cfg_attr(not(x86_simd), allow(clippy::unused_self))] // only the FMA paths read it
    fn tanh(&self, x: f64) -> f64 {
        #[cfg(x86_simd)]
        if self.fused() {
            // SAFETY: a thread runs an FMA path only where the CPU has AVX2 and FMA
            return unsafe { crate::plant::fastmath::fused::tanh_nonneg_fma(x) };
        }
        x.tanh()
    }

    /// `atan x` of the LOS angle: the fused kernel with `fast_math` on the FMA paths (within
    /// 1 ulp of libm).
    #[inline]
    #[cfg_attr(not(x86_simd), allow(clippy::unused_self))] // only the FMA paths read it
    fn atan(&self, x: f64) -> f64 {
        #[cfg(x86_simd)]
        if self.fused() {
            // SAFETY: as in `tanh`
            return unsafe { crate::plant::fastmath::fused::atan_fma(x) };
        }
        x.atan()
    }

    /// Start a run: the particle at the globally nearest path point, `y_int = 0`.
    pub fn reset(&mut self, path: &Path, px: f64, py: f64) {
        self.s_star = path.nearest_global(px, py).s;
        self.y_int = 0.0;
    }

    /// m, the look-ahead distance for cross-track error `e_s` (m): Eq. 25 (reconstruction) for
    /// the variable kind, halved when `delta_halved`, the fixed value otherwise.
    pub fn delta(&self, e_s: f64) -> f64 {
        match self.g.lookahead {
            LookaheadKind::Fixed => self.delta_fixed,
            LookaheadKind::Variable => {
                let t = self.tanh(self.g.k_delta * e_s * e_s);
                let t = if self.g.tanh_exponent == 1.0 {
                    t
                } else {
                    t.powf(self.g.tanh_exponent)
                };
                let d = self.delta_max - (self.delta_max - self.delta_min) * t;
                if self.g.delta_halved {
                    0.5 * d
                } else {
                    d
                }
            }
        }
    }

    /// Eq. 26 (reconstruction): `phi_0 = -phi_0max z / (k_theta + |z|)`, `z = e_theta + k_s e_s`
    /// (rad); `|phi_0| < phi_0max` always. Returns the fixed offset when heading is off.
    pub fn heading_law(&self, e_theta: f64, e_s: f64) -> f64 {
        match self.h.kind {
            HeadingKind::Off => self.h.phi_0,
            HeadingKind::Los => {
                let z = e_theta + self.h.k_s * e_s;
                -self.phi_0_max * z / (self.h.k_theta + z.abs())
            }
        }
    }

    /// One guidance update at the current state (`theta` = mean heading, rad, need not be
    /// wrapped), advancing `y_int` by explicit Euler over `dt` (s) and clamping it to
    /// `+-y_int_max`.
    pub fn update(&mut self, path: &Path, px: f64, py: f64, theta: f64, dt: f64) -> GuidanceOutput {
        let sp = path.nearest(px, py, self.s_star);
        self.s_star = sp.s;
        // Eq. 22 as `cross_track`, with the kept `sin_cos` of an unchanged `gamma`
        if self.gamma_sc[0].to_bits() != sp.gamma.to_bits() {
            let (sg, cg) = sp.gamma.sin_cos();
            self.gamma_sc = [sp.gamma, sg, cg];
        }
        let (sg, cg) = (self.gamma_sc[1], self.gamma_sc[2]);
        let e_s = -(px - sp.x) * sg + (py - sp.y) * cg;
        let delta = self.delta(e_s);
        let y = self.y_int;
        let lead = e_s + self.g.sigma_1 * y;
        let theta_ref = wrap_angle(sp.gamma - self.atan(lead / delta));
        let e_theta = wrap_angle(theta - theta_ref);
        let phi_0 = self.heading_law(e_theta, e_s);
        let ydot = delta * e_s / (lead * lead + delta * delta); // Eq. 24
        let ym = self.g.y_int_max;
        self.y_int = (y + dt * ydot).clamp(-ym, ym);
        GuidanceOutput {
            s: sp.s,
            gamma: sp.gamma,
            kappa: sp.kappa,
            e_s,
            delta,
            theta_ref,
            e_theta,
            y_int: y,
            phi_0,
            path_x: sp.x,
            path_y: sp.y,
        }
    }

    /// Replace the heading law's parameters (e.g. from a policy); keeps `s*` and `y_int`.
    pub fn set_heading(&mut self, h: &HeadingParams) {
        self.h = h.clone();
        self.phi_0_max = h.phi_0_max.unwrap_or(self.phi_0_max_default);
    }

    /// rad, the bound on `|phi_0|` in force.
    pub fn phi_0_max(&self) -> f64 {
        self.phi_0_max
    }

    /// m, arc length of the virtual particle.
    pub fn s_star(&self) -> f64 {
        self.s_star
    }

    /// s, the integral state of Eq. 24.
    pub fn y_int(&self) -> f64 {
        self.y_int
    }

    /// Restore the virtual particle's arc length (m) and the integral state (save/restore).
    pub fn set_internal(&mut self, s_star: f64, y_int: f64) {
        self.s_star = s_star;
        self.y_int = y_int;
    }

    /// m, the range `(lowest, highest)` of the variable look-ahead of Eq. 25: `(Delta_min,
    /// Delta_max)`, or half of each when `delta_halved`.
    pub fn delta_bounds(&self) -> (f64, f64) {
        if self.g.delta_halved {
            (0.5 * self.delta_min, 0.5 * self.delta_max)
        } else {
            (self.delta_min, self.delta_max)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::guidance::path::{PathKind, PathParams};
    use proptest::prelude::*;

    const N: usize = 10;
    const L: f64 = 0.14;
    /// Liljeback's bound for Table 4: N/(2(N-1)) sqrt(c_t c_n)/c_p.
    fn phi_max_t4() -> f64 {
        let c_p = (3.0 - 0.5) / (2.0 * L);
        N as f64 / (2.0 * (N as f64 - 1.0)) * (0.5f64 * 3.0).sqrt() / c_p
    }

    fn guidance(kind: LookaheadKind) -> Guidance {
        let g = GuidanceParams {
            lookahead: kind,
            ..GuidanceParams::default()
        };
        Guidance::new(&g, &HeadingParams::default(), N, L, phi_max_t4())
    }

    fn line() -> Path {
        Path::new(&PathParams {
            kind: PathKind::Line,
            start: [-5.0, 0.0],
            length: 200.0,
            ..PathParams::default()
        })
        .unwrap()
    }

    proptest! {
        /// The kept `sin_cos` of `gamma` gives the bits of `cross_track` (Eq. 22): on a line
        /// (`gamma` the same every step) and on the default waypoints (arcs between straights).
        #[test]
        fn kept_gamma_sin_cos_gives_the_cross_track_bits(
            x0 in -2.0f64..2.0, y0 in -1.0f64..1.0, vx in 0.0f64..0.3, vy in -0.1f64..0.1,
        ) {
            use crate::guidance::path::cross_track;
            for path in [line(), Path::new(&PathParams::default()).unwrap()] {
                let mut g = guidance(LookaheadKind::Variable);
                g.reset(&path, x0, y0);
                for k in 0..300 {
                    let (px, py) = (x0 + vx * f64::from(k) * 0.1, y0 + vy * f64::from(k) * 0.1);
                    let s = g.s_star;
                    let out = g.update(&path, px, py, 0.0, 1e-3);
                    let want = cross_track(px, py, &path.nearest(px, py, s));
                    prop_assert_eq!(out.e_s.to_bits(), want.to_bits());
                }
            }
        }
    }

    #[test]
    fn defaults_validate_and_bad_values_name_fields() {
        assert!(GuidanceParams::default().validate("guidance").is_ok());
        assert!(HeadingParams::default().validate("heading").is_ok());
        let g = GuidanceParams {
            delta_min_factor: 7.0,
            ..GuidanceParams::default()
        };
        let e = g.validate("guidance").unwrap_err().to_string();
        assert!(e.starts_with("guidance.delta_min_factor:"), "{e}");
        let g = GuidanceParams {
            sigma_1: -1.0,
            ..GuidanceParams::default()
        };
        assert!(g
            .validate("guidance")
            .unwrap_err()
            .to_string()
            .starts_with("guidance.sigma_1:"));
        let h = HeadingParams {
            k_theta: 0.0,
            ..HeadingParams::default()
        };
        assert!(h
            .validate("heading")
            .unwrap_err()
            .to_string()
            .starts_with("heading.k_theta:"));
        let h = HeadingParams {
            phi_0_max: Some(2.0),
            ..HeadingParams::default()
        };
        let e = h.validate("heading").unwrap_err().to_string();
        assert!(e.starts_with("heading.phi_0_max:"), "{e}");
    }

    #[test]
    fn phi_0_max_default_and_override() {
        let g = guidance(LookaheadKind::Variable);
        assert!((g.phi_0_max() - 0.0762).abs() < 1e-3);
        let mut g = g;
        g.set_heading(&HeadingParams {
            phi_0_max: Some(0.05),
            ..HeadingParams::default()
        });
        assert_eq!(g.phi_0_max(), 0.05);
        g.set_heading(&HeadingParams::default());
        assert!((g.phi_0_max() - phi_max_t4()).abs() < 1e-15);
    }

    #[test]
    fn variable_delta_bounds_and_fixed_value() {
        let g = guidance(LookaheadKind::Variable);
        let (dmin, dmax) = g.delta_bounds();
        assert!((dmax - 8.4).abs() < 1e-12 && (dmin - 1.12).abs() < 1e-12);
        assert_eq!(g.delta(0.0), dmax);
        let mut prev = dmax;
        for i in 1..200 {
            let e = f64::from(i) * 0.01;
            for d in [g.delta(e), g.delta(-e)] {
                assert!(d >= dmin && d <= dmax);
            }
            assert!(g.delta(e) <= prev, "monotone in |e_s|");
            prev = g.delta(e);
        }
        assert!((g.delta(10.0) - dmin).abs() < 1e-9);
        let f = guidance(LookaheadKind::Fixed);
        for e in [0.0, 0.3, -2.0] {
            assert!((f.delta(e) - 5.6).abs() < 1e-12, "twice the 2.8 m body");
        }
        // the tanh^2 reading is never shorter than the default reading
        let sq = Guidance::new(
            &GuidanceParams {
                tanh_exponent: 2.0,
                ..GuidanceParams::default()
            },
            &HeadingParams::default(),
            N,
            L,
            phi_max_t4(),
        );
        assert!(sq.delta(0.2) > g.delta(0.2));
    }

    /// The three readings of the printed `tanh(K e_s^2) 2` in Eq. 25: `tanh`, `tanh^2`, and
    /// the whole right-hand side halved.
    fn reading(p: f64, halved: bool) -> Guidance {
        Guidance::new(
            &GuidanceParams {
                tanh_exponent: p,
                delta_halved: halved,
                ..GuidanceParams::default()
            },
            &HeadingParams::default(),
            N,
            L,
            phi_max_t4(),
        )
    }

    #[test]
    fn eq25_readings_bounds_monotone_and_value_at_zero() {
        // Table 4: Delta_max = 6 N l = 8.4 m, Delta_min = 0.8 N l = 1.12 m
        for (p, halved, lo, hi) in [
            (1.0, false, 1.12, 8.4),
            (2.0, false, 1.12, 8.4),
            (1.0, true, 0.56, 4.2),
            (2.0, true, 0.56, 4.2),
        ] {
            let g = reading(p, halved);
            let (dmin, dmax) = g.delta_bounds();
            assert!((dmin - lo).abs() < 1e-12 && (dmax - hi).abs() < 1e-12);
            assert_eq!(g.delta(0.0), dmax, "value at e_s = 0 ({p}, {halved})");
            let mut prev = dmax;
            for i in 1..400 {
                let e = f64::from(i) * 0.0025;
                let (a, b) = (g.delta(e), g.delta(-e));
                assert_eq!(a, b, "even in e_s");
                assert!(a >= dmin && a <= dmax, "bounds ({p}, {halved}) at {e}: {a}");
                assert!(a <= prev, "monotone in |e_s| ({p}, {halved}) at {e}");
                prev = a;
            }
            assert!(
                (g.delta(10.0) - dmin).abs() < 1e-9,
                "Delta_min far from the path"
            );
        }
        // the halved reading is exactly half of the undivided one, for each exponent
        for p in [1.0, 2.0] {
            let (full, half) = (reading(p, false), reading(p, true));
            for e in [0.0, 0.01, 0.05, 0.1, 0.3, -0.7] {
                assert_eq!(half.delta(e), 0.5 * full.delta(e));
            }
        }
        // tanh^2 stays longer than tanh between the bounds (tanh < 1 there)
        let (t1, t2) = (reading(1.0, false), reading(2.0, false));
        for e in [0.02, 0.05, 0.1] {
            assert!(t2.delta(e) > t1.delta(e));
        }
        // the default is the undivided tanh reading, bit for bit
        let d = guidance(LookaheadKind::Variable);
        for e in [0.0, 0.03, 0.052, 0.2, -1.5] {
            assert_eq!(d.delta(e).to_bits(), t1.delta(e).to_bits());
        }
        assert!(!GuidanceParams::default().delta_halved);
    }

    proptest! {
        #[test]
        fn eq25_delta_in_bounds_for_any_gains(e in -5.0f64..5.0, k in 0.0f64..1e6,
                                               p in 0.5f64..4.0, halved in any::<bool>(),
                                               dmax in 0.02f64..100.0, frac in 0.0f64..1.0) {
            let gp = GuidanceParams {
                k_delta: k,
                tanh_exponent: p,
                delta_halved: halved,
                delta_max_factor: dmax,
                delta_min_factor: (frac * dmax).max(0.01),
                ..GuidanceParams::default()
            };
            prop_assert!(gp.validate("guidance").is_ok());
            let g = Guidance::new(&gp, &HeadingParams::default(), N, L, phi_max_t4());
            let (lo, hi) = g.delta_bounds();
            let d = g.delta(e);
            prop_assert!(d >= lo * (1.0 - 1e-12) && d <= hi * (1.0 + 1e-12), "{d} not in [{lo}, {hi}]");
            prop_assert!(g.delta(e.abs() + 0.1) <= d + 1e-12, "monotone in |e_s|");
        }
    }

    #[test]
    fn sign_convention() {
        let path = line();
        let mut g = guidance(LookaheadKind::Variable);
        // left of a +x path, heading along the path: turn right (phi_0 < 0)
        g.reset(&path, 0.0, 0.5);
        let o = g.update(&path, 0.0, 0.5, 0.0, 0.0);
        assert!(o.e_s > 0.0 && o.theta_ref < 0.0 && o.e_theta > 0.0 && o.phi_0 < 0.0);
        // on the path, heading above the path direction: phi_0 < 0
        g.reset(&path, 0.0, 0.0);
        let o = g.update(&path, 0.0, 0.0, 0.2, 0.0);
        assert!(o.e_s.abs() < 1e-12 && o.phi_0 < 0.0);
        // mirrored: right of the path: phi_0 > 0
        g.reset(&path, 0.0, -0.5);
        assert!(g.update(&path, 0.0, -0.5, 0.0, 0.0).phi_0 > 0.0);
        // on the path, aligned: nothing to do
        g.reset(&path, 3.0, 0.0);
        let o = g.update(&path, 3.0, 0.0, 0.0, 0.0);
        assert_eq!(o.phi_0, 0.0);
        // heading wraps: theta = 2 pi is aligned
        let o = g.update(&path, 3.0, 0.0, std::f64::consts::TAU, 0.0);
        assert!(o.e_theta.abs() < 1e-12);
    }

    #[test]
    fn heading_off_returns_fixed_offset() {
        let path = line();
        let mut g = guidance(LookaheadKind::Variable);
        g.set_heading(&HeadingParams {
            kind: HeadingKind::Off,
            phi_0: 0.03,
            ..HeadingParams::default()
        });
        g.reset(&path, 0.0, 1.0);
        let o = g.update(&path, 0.0, 1.0, 1.0, 0.1);
        assert_eq!(o.phi_0, 0.03);
        assert!(o.e_s > 0.9, "errors are still reported");
    }

    #[test]
    fn y_int_integrates_and_clamps() {
        let path = line();
        let mut g = guidance(LookaheadKind::Fixed);
        g.reset(&path, 0.0, 0.2);
        let dt = 0.1;
        let o = g.update(&path, 0.0, 0.2, 0.0, dt);
        assert_eq!(o.y_int, 0.0);
        let want = dt * 5.6 * 0.2 / (0.2f64.powi(2) + 5.6f64.powi(2));
        assert!((g.y_int() - want).abs() < 1e-15);
        let o2 = g.update(&path, 0.0, 0.2, 0.0, dt);
        assert_eq!(o2.y_int, want, "reports the value used, before the advance");
        assert!(g.y_int() > 1.9 * want, "keeps integrating");
        // the integral term moves theta_ref toward the path further
        assert!(o2.theta_ref < o.theta_ref);
        // clamp
        let gp = GuidanceParams {
            lookahead: LookaheadKind::Fixed,
            y_int_max: 0.05,
            ..GuidanceParams::default()
        };
        let mut g = Guidance::new(&gp, &HeadingParams::default(), N, L, phi_max_t4());
        g.reset(&path, 0.0, 1.0);
        for _ in 0..100 {
            g.update(&path, 0.0, 1.0, 0.0, 1.0);
        }
        assert_eq!(g.y_int(), 0.05);
        g.reset(&path, 0.0, 1.0);
        assert_eq!(g.y_int(), 0.0);
    }

    proptest! {
        #[test]
        fn phi_0_bounded(px in -20.0f64..20.0, py in -20.0f64..20.0, th in -20.0f64..20.0,
                         ks in 0.0f64..100.0, kt in 1e-3f64..100.0, pm in 0.0f64..1.0,
                         variable in any::<bool>()) {
            let path = line();
            let kind = if variable { LookaheadKind::Variable } else { LookaheadKind::Fixed };
            let h = HeadingParams { k_s: ks, k_theta: kt, phi_0_max: Some(pm), ..HeadingParams::default() };
            let mut g = Guidance::new(&GuidanceParams { lookahead: kind, ..GuidanceParams::default() }, &h, N, L, 0.07);
            g.reset(&path, px, py);
            for _ in 0..3 {
                let o = g.update(&path, px, py, th, 10.0);
                prop_assert!(o.phi_0.abs() <= pm);
                prop_assert!(o.e_theta > -std::f64::consts::PI && o.e_theta <= std::f64::consts::PI);
                prop_assert!(o.delta >= g.delta_bounds().0 - 1e-12 || !variable);
            }
        }
    }

    /// What [`unicycle`] measures of one run.
    struct UnicycleRun {
        /// s, the last time |e_s| > band.
        settling: f64,
        /// m, final |e_s|.
        last: f64,
        /// m, max |e_s| over the last 20 s.
        tail: f64,
    }

    /// Unicycle: constant speed `u`, `theta' = gain phi_0`.
    fn unicycle(
        path: &Path,
        kind: LookaheadKind,
        start: (f64, f64, f64),
        t_end: f64,
        band: f64,
    ) -> UnicycleRun {
        let (u, gain, dt) = (0.15, 6.0, 0.05);
        let mut g = guidance(kind);
        let (mut x, mut y, mut th) = start;
        g.reset(path, x, y);
        let steps = (t_end / dt) as usize;
        let (mut settle, mut tail, mut last) = (0.0, 0.0_f64, 0.0);
        for k in 0..steps {
            let o = g.update(path, x, y, th, dt);
            let t = k as f64 * dt;
            if o.e_s.abs() > band {
                settle = t;
            }
            if t > t_end - 20.0 {
                tail = tail.max(o.e_s.abs());
            }
            last = o.e_s.abs();
            x += dt * u * th.cos();
            y += dt * u * th.sin();
            th += dt * gain * o.phi_0;
        }
        UnicycleRun {
            settling: settle,
            last,
            tail,
        }
    }

    #[test]
    fn unicycle_converges_to_line_and_variable_is_faster() {
        let path = line();
        let mut settle = [0.0; 2];
        for (i, kind) in [LookaheadKind::Variable, LookaheadKind::Fixed]
            .into_iter()
            .enumerate()
        {
            for start in [(-0.5, 0.3, 0.0), (0.0, -0.5, 0.0), (0.5, 0.3, 0.6)] {
                let UnicycleRun {
                    settling: ts,
                    last,
                    tail,
                } = unicycle(&path, kind, start, 150.0, 0.02);
                assert!(
                    ts < 100.0 && last < 0.02 && tail < 0.02,
                    "{kind:?} {start:?}: {ts} {last}"
                );
            }
            settle[i] = unicycle(&path, kind, (0.0, 0.5, 0.0), 150.0, 0.02).settling;
        }
        println!(
            "line settling to 2 cm from 0.5 m: variable {:.1} s, fixed {:.1} s",
            settle[0], settle[1]
        );
        assert!(
            settle[0] < settle[1],
            "variable {} fixed {}",
            settle[0],
            settle[1]
        );
    }

    #[test]
    fn unicycle_converges_to_circle() {
        let path = Path::new(&PathParams {
            kind: PathKind::Circle,
            radius: 5.0,
            ..PathParams::default()
        })
        .unwrap();
        let mut report = Vec::new();
        for kind in [LookaheadKind::Variable, LookaheadKind::Fixed] {
            // Steady turning needs phi_0 = u / (gain R) = 0.005 rad, i.e. z = 0.021 rad, which
            // without the integral leaves e_s = z / (1/Delta_max + k_s) = 0.066 m (variable) or
            // 0.055 m (fixed); the integral then shrinks it slowly. Bound: 0.07 m.
            // Start 0.5 m outside the circle (centre (0, 5)), heading along it.
            let UnicycleRun {
                settling: ts10,
                last,
                tail,
            } = unicycle(&path, kind, (0.0, -0.5, 0.0), 250.0, 0.1);
            assert!(
                ts10 < 60.0 && last < 0.07 && tail < 0.07,
                "{kind:?}: {ts10} {last} {tail}"
            );
            // without a curvature feed-forward a steady offset remains; the integral shrinks it
            let last100 = unicycle(&path, kind, (0.0, -0.5, 0.0), 100.0, 0.1).last;
            assert!(
                last < last100,
                "{kind:?}: integral reduces the offset {last100} -> {last}"
            );
            let ts5 = unicycle(&path, kind, (0.0, -0.5, 0.0), 250.0, 0.05).settling;
            report.push((ts10, ts5, last));
            // start inside, heading away from the circle
            let UnicycleRun {
                settling: ts, tail, ..
            } = unicycle(&path, kind, (0.0, 0.5, -0.4), 250.0, 0.1);
            assert!(ts < 60.0 && tail < 0.07, "{kind:?} inside: {ts} {tail}");
        }
        println!(
            "circle R 5 m from 0.5 m outside: settling to 10 cm variable {:.1} s, fixed {:.1} s; \
             to 5 cm variable {:.1} s, fixed {:.1} s; |e_s| at 250 s variable {:.3} m, fixed {:.3} m",
            report[0].0, report[1].0, report[0].1, report[1].1, report[0].2, report[1].2
        );
        assert!(report[0].0 < report[1].0, "variable reaches 10 cm first");
    }
}
