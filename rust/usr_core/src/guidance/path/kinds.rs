//! The path kinds, sampled into the table of `(x, y, gamma, kappa)`: lines, circles and
//! rounded polylines as analytic pieces ([`Seg`]), the sinusoid (RK4 over its arc length) and the
//! seeded random path (Simpson's rule over its analytic heading).

use super::{wrap_angle, PathParams, RANDOM_MODES};
use crate::error::{check_range, config_err, Result};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

/// A piece of a line/circle/polyline path, evaluated analytically.
#[derive(Clone, Copy, Debug)]
pub(super) struct Seg {
    pub(super) x0: f64,
    pub(super) y0: f64,
    /// rad, unwrapped heading at the start of the piece.
    pub(super) h: f64,
    /// m, signed radius; 0 for a straight piece.
    pub(super) r: f64,
    /// m, arc length of the piece.
    pub(super) len: f64,
}

/// One row of the sample table.
#[derive(Clone, Copy, Debug)]
pub(super) struct Sample {
    /// m, position x.
    pub(super) x: f64,
    /// m, position y.
    pub(super) y: f64,
    /// rad, unwrapped tangent angle.
    pub(super) gamma: f64,
    /// 1/m, signed curvature.
    pub(super) kappa: f64,
}

impl Seg {
    /// The sample at local arc length `u` in [0, len].
    pub(super) fn eval(&self, u: f64) -> Sample {
        if self.r == 0.0 {
            let (sh, ch) = self.h.sin_cos();
            Sample {
                x: self.x0 + u * ch,
                y: self.y0 + u * sh,
                gamma: self.h,
                kappa: 0.0,
            }
        } else {
            let (sh, ch) = self.h.sin_cos();
            let cx = self.x0 - self.r * sh;
            let cy = self.y0 + self.r * ch;
            let a = self.h + u / self.r;
            let (sa, ca) = a.sin_cos();
            Sample {
                x: cx + self.r * sa,
                y: cy - self.r * ca,
                gamma: a,
                kappa: 1.0 / self.r,
            }
        }
    }
}

/// The sample table under construction: `x`, `y` (m), unwrapped `gamma` (rad), `kappa` (1/m).
pub(super) struct Table {
    pub(super) x: Vec<f64>,
    pub(super) y: Vec<f64>,
    pub(super) gamma: Vec<f64>,
    pub(super) kappa: Vec<f64>,
}

impl Table {
    pub(super) fn new(len: usize) -> Self {
        Self {
            x: vec![0.0; len],
            y: vec![0.0; len],
            gamma: vec![0.0; len],
            kappa: vec![0.0; len],
        }
    }

    pub(super) fn put(&mut self, i: usize, p: Sample) {
        self.x[i] = p.x;
        self.y[i] = p.y;
        self.gamma[i] = p.gamma;
        self.kappa[i] = p.kappa;
    }

    /// Piecewise analytic kinds (line, circle, rounded polyline).
    pub(super) fn sample_segments(&mut self, segs: &[Seg], ds: f64) {
        let mut k = 0;
        let mut s0 = 0.0; // arc length at the start of segs[k]
        for i in 0..self.x.len() {
            let s = i as f64 * ds;
            while k + 1 < segs.len() && s > s0 + segs[k].len {
                s0 += segs[k].len;
                k += 1;
            }
            self.put(i, segs[k].eval((s - s0).clamp(0.0, segs[k].len)));
        }
    }

    /// `eta = A sin(k xi)` about the axis through `start` along `heading`. The axis coordinate
    /// `xi(s)` solves `d xi / ds = 1 / sqrt(1 + eta'(xi)^2)` (RK4, 4 substeps per sample);
    /// position, tangent angle and curvature are then analytic in `xi`.
    pub(super) fn sample_sinusoid(&mut self, p: &PathParams, ds: f64) {
        let [x0, y0] = p.start;
        let (a, wk, h0) = (p.amplitude, TAU / p.wavelength, p.heading);
        let (sh, ch) = h0.sin_cos();
        let f = |xi: f64| 1.0 / (1.0 + (a * wk * (wk * xi).cos()).powi(2)).sqrt();
        let eval = |xi: f64| {
            let (sk, ck) = (wk * xi).sin_cos();
            let eta = a * sk;
            let d1 = a * wk * ck;
            let d2 = -a * wk * wk * sk;
            Sample {
                x: x0 + xi * ch - eta * sh,
                y: y0 + xi * sh + eta * ch,
                gamma: h0 + d1.atan(),
                kappa: d2 / (1.0 + d1 * d1).powf(1.5),
            }
        };
        let sub = 4;
        let hstep = ds / f64::from(sub);
        let mut xi = 0.0;
        self.put(0, eval(xi));
        for i in 1..self.x.len() {
            for _ in 0..sub {
                let k1 = f(xi);
                let k2 = f(xi + 0.5 * hstep * k1);
                let k3 = f(xi + 0.5 * hstep * k2);
                let k4 = f(xi + hstep * k3);
                xi += hstep / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            }
            self.put(i, eval(xi));
        }
    }

    /// Random kind: `kappa(s) = c sum_m a_m sin(w_m s + p_m)` with 4 modes, `a_m` uniform in
    /// [0.5, 1], wavelengths `2 pi / w_m` uniform in [0.5, 2] `curvature_scale`, phases uniform,
    /// drawn from `ChaCha8Rng::seed_from_u64(seed)`; `c` scales the sampled max |kappa| to
    /// `curvature_max`. `gamma` is its exact integral; position by Simpson's rule per interval.
    pub(super) fn sample_random(&mut self, p: &PathParams, ds: f64) {
        let [x0, y0] = p.start;
        let h0 = p.heading;
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        let mut modes = [(0.0, 0.0, 0.0); RANDOM_MODES]; // (amplitude, omega, phase)
        for md in &mut modes {
            let amp = rng.random_range(0.5..1.0);
            let wl = p.curvature_scale * rng.random_range(0.5..2.0);
            let ph = rng.random_range(0.0..TAU);
            *md = (amp, TAU / wl, ph);
        }
        let fk = |s: f64| -> f64 { modes.iter().map(|&(a, w, p)| a * (w * s + p).sin()).sum() };
        let fint = |s: f64| -> f64 {
            modes
                .iter()
                .map(|&(a, w, p)| a * (p.cos() - (w * s + p).cos()) / w)
                .sum()
        };
        let n = self.x.len();
        let fmax = (0..n)
            .map(|i| fk(i as f64 * ds).abs())
            .fold(0.0_f64, f64::max);
        let c = if fmax > 0.0 {
            p.curvature_max / fmax
        } else {
            0.0
        };
        let g = |s: f64| h0 + c * fint(s);
        let (mut px, mut py) = (x0, y0);
        for i in 0..n {
            let s = i as f64 * ds;
            if i > 0 {
                let (g0, gm, g1) = (g(s - ds), g(s - 0.5 * ds), g(s));
                px += ds / 6.0 * (g0.cos() + 4.0 * gm.cos() + g1.cos());
                py += ds / 6.0 * (g0.sin() + 4.0 * gm.sin() + g1.sin());
            }
            self.put(
                i,
                Sample {
                    x: px,
                    y: py,
                    gamma: g(s),
                    kappa: c * fk(s),
                },
            );
        }
    }
}

/// The pieces of the rounded polyline: straights and tangent corner arcs.
pub(super) fn waypoint_segments(p: &PathParams, prefix: &str) -> Result<Vec<Seg>> {
    let w = &p.waypoints;
    let field = format!("{prefix}.waypoints");
    if w.len() < 2 {
        return Err(config_err(
            field,
            format!("needs at least 2 points, got {}", w.len()),
        ));
    }
    for (i, q) in w.iter().enumerate() {
        for (k, c) in q.iter().enumerate() {
            check_range(&format!("{field}[{i}][{k}]"), *c, -1e4, 1e4)?;
        }
    }
    let m = w.len() - 1; // number of straight segments
    let mut dir = Vec::with_capacity(m);
    let mut len = Vec::with_capacity(m);
    for i in 0..m {
        let (dx, dy) = (w[i + 1][0] - w[i][0], w[i + 1][1] - w[i][1]);
        let d = dx.hypot(dy);
        if d < 1e-6 {
            return Err(config_err(
                field,
                format!(
                    "points {i} and {} coincide (segments must be > 1e-6 m)",
                    i + 1
                ),
            ));
        }
        dir.push(dy.atan2(dx));
        len.push(d);
    }
    // turn[i] at waypoint i (interior: 1..m-1), tangent length t[i] = R tan(|turn|/2)
    let mut turn = vec![0.0; m + 1];
    let mut tlen = vec![0.0; m + 1];
    for i in 1..m {
        let phi = wrap_angle(dir[i] - dir[i - 1]);
        if phi.abs() > PI - 1e-6 {
            return Err(config_err(
                field,
                format!("the path reverses (180-degree turn) at point {i}"),
            ));
        }
        turn[i] = phi;
        tlen[i] = p.corner_radius * (phi.abs() / 2.0).tan();
    }
    for k in 0..m {
        let need = tlen[k] + tlen[k + 1];
        if need > len[k] * (1.0 + 1e-12) {
            // largest radius for which both arcs fit in this segment
            let per_r = (turn[k].abs() / 2.0).tan() + (turn[k + 1].abs() / 2.0).tan();
            return Err(config_err(
                format!("{prefix}.corner_radius"),
                format!(
                    "the corner arcs at points {k} and {} need {need:.4} m but segment {k} is \
                     {:.4} m long; allowed corner_radius <= {:.4} for these waypoints",
                    k + 1,
                    len[k],
                    len[k] / per_r
                ),
            ));
        }
    }
    let mut segs = Vec::with_capacity(2 * m);
    let mut h = dir[0]; // unwrapped heading
    for k in 0..m {
        let (sd, cd) = dir[k].sin_cos();
        let straight = len[k] - tlen[k] - tlen[k + 1];
        if straight > 0.0 {
            segs.push(Seg {
                x0: w[k][0] + tlen[k] * cd,
                y0: w[k][1] + tlen[k] * sd,
                h,
                r: 0.0,
                len: straight,
            });
        }
        if k + 1 < m && turn[k + 1] != 0.0 {
            let phi = turn[k + 1];
            let r = p.corner_radius.copysign(phi);
            segs.push(Seg {
                x0: w[k + 1][0] - tlen[k + 1] * cd,
                y0: w[k + 1][1] - tlen[k + 1] * sd,
                h,
                r,
                len: p.corner_radius * phi.abs(),
            });
            h += phi;
        }
    }
    Ok(segs)
}
