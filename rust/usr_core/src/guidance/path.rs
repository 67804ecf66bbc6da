//! Desired paths and the virtual particle of the guidance law (Eq. 22).
//!
//! A path is a planar curve `P(s)` parameterised by arc length `s` (m). Every kind is sampled
//! once, at construction, into one table of `(x, y, gamma, kappa)` at spacing `ds` (at most
//! [`PathParams::resolution`]): `gamma` is the tangent angle (rad, unwrapped along the table) and
//! `kappa` the signed curvature (1/m, positive when the path turns left). The table values are
//! analytic for lines, circles, rounded polylines and sinusoids (the sinusoid's arc length is
//! integrated with RK4); the random kind integrates its analytic heading with Simpson's rule.
//! Between samples every quantity is interpolated linearly, so [`Path::at`], [`Path::nearest`]
//! and [`Path::curvature_ahead`] share one code path. A [`Path`] is immutable after construction
//! and `Send + Sync`; robots share one through an `Arc`.

use crate::error::{check_positive, check_range, config_err, Result};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Largest number of table samples a path may have (memory bound: 4 tables of `f64`).
pub const MAX_SAMPLES: usize = 2_000_000;

/// Number of random-phase sinusoids summed to make the random kind's curvature.
const RANDOM_MODES: usize = 4;

/// Samples per block of the curvature-maximum index used by [`Path::curvature_ahead`].
const BLOCK: usize = 32;

/// Which curve [`Path::new`] builds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// Straight line from `start` in direction `heading`, `length` long.
    Line,
    /// `eta = amplitude sin(2 pi xi / wavelength)` about the axis through `start` in direction
    /// `heading`; `length` is the arc length of the curve (not of its axis).
    Sinusoid,
    /// Closed circle of signed `radius` through `start`, tangent to `heading` there;
    /// counter-clockwise (turning left) when `radius > 0`.
    Circle,
    /// Polyline through the absolute `waypoints`, each interior corner replaced by a tangent
    /// circular arc of `corner_radius` (default).
    #[default]
    Waypoints,
    /// Smooth random curvature (seeded), heading integrated from `start`, `heading`.
    Random,
}

/// Configuration section `path`. One flat struct; which keys are used depends on `kind`, and all
/// have defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PathParams {
    /// Curve kind (default `waypoints`).
    pub kind: PathKind,
    /// m, first point of the line, sinusoid, circle and random kinds (default `[0, 0]`), allowed
    /// [-1e4, 1e4] per coordinate. Not used by `waypoints` (its waypoints are absolute).
    pub start: [f64; 2],
    /// rad, initial direction of the line, circle and random kinds and the axis direction of the
    /// sinusoid (default 0), allowed [-2 pi, 2 pi]. Not used by `waypoints`.
    pub heading: f64,
    /// m, total arc length of the line, sinusoid and random kinds (default 100), allowed
    /// [0.1, 1e5].
    pub length: f64,
    /// m, sinusoid amplitude (default 1.0), allowed [-1e3, 1e3] (negative mirrors the curve).
    pub amplitude: f64,
    /// m, sinusoid wavelength along its axis (default 10), allowed [0.1, 1e4].
    pub wavelength: f64,
    /// m, signed circle radius (default 5; > 0 turns left), allowed 0.05 <= |radius| <= 1e4.
    pub radius: f64,
    /// m, absolute waypoints of the `waypoints` kind, at least 2, consecutive points distinct,
    /// no 180-degree reversals. Default `[[0,0],[6,0],[10,4],[16,4],[20,0],[30,0]]`: a 6 m
    /// straight, a 45-degree left turn, a 5.7 m diagonal, a 45-degree right turn, a 6 m
    /// straight, the mirror-image pair of turns back, and a 10 m straight (31.6 m in total).
    /// With the default `corner_radius` of 2 m every turn is a 1.57 m arc of radius 2 m (about
    /// 0.7 body lengths of the Table 4 robot, 10 s of travel at 0.15 m/s), and each straight
    /// keeps at least 4 m (1.4 body lengths) between arcs.
    pub waypoints: Vec<[f64; 2]>,
    /// m, radius of the tangent arc that replaces each interior corner (default 2.0), allowed
    /// [0.01, 1e4]; rejected (`path.corner_radius`) when two arcs do not fit in the segment
    /// between them.
    pub corner_radius: f64,
    /// Seed of the random kind (default 0).
    pub seed: u64,
    /// 1/m, largest |curvature| of the random kind (default 0.15, turning radius 6.7 m), allowed
    /// [0, 100]. The random curvature is scaled so its maximum over the path equals this.
    pub curvature_max: f64,
    /// m, correlation length of the random curvature (default 8): the wavelengths of its
    /// sinusoids are drawn uniformly from [0.5, 2] times this. Allowed [0.01, 1e4].
    pub curvature_scale: f64,
    /// m, largest sample spacing of the table (default 0.02), allowed [0.001, 0.5]. The actual
    /// spacing is `length / ceil(length / resolution)`.
    pub resolution: f64,
    /// m, how far (in arc length) [`Path::nearest`] may move the particle from its warm start in
    /// one call (default 2.0), allowed [0.01, 1e4]; on closed paths it is further capped at a
    /// quarter of the length. It bounds the local search so the particle never jumps to another
    /// branch of the path.
    pub search_window: f64,
}

impl Default for PathParams {
    fn default() -> Self {
        Self {
            kind: PathKind::Waypoints,
            start: [0.0, 0.0],
            heading: 0.0,
            length: 100.0,
            amplitude: 1.0,
            wavelength: 10.0,
            radius: 5.0,
            waypoints: vec![
                [0.0, 0.0],
                [6.0, 0.0],
                [10.0, 4.0],
                [16.0, 4.0],
                [20.0, 0.0],
                [30.0, 0.0],
            ],
            corner_radius: 2.0,
            seed: 0,
            curvature_max: 0.15,
            curvature_scale: 8.0,
            resolution: 0.02,
            search_window: 2.0,
        }
    }
}

impl PathParams {
    /// Check every scalar field's range and, for the `waypoints` kind, the corner geometry.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |name: &str| format!("{prefix}.{name}");
        for (i, c) in self.start.iter().enumerate() {
            check_range(&format!("{prefix}.start[{i}]"), *c, -1e4, 1e4)?;
        }
        check_range(&f("heading"), self.heading, -TAU, TAU)?;
        check_range(&f("length"), self.length, 0.1, 1e5)?;
        check_range(&f("amplitude"), self.amplitude, -1e3, 1e3)?;
        check_range(&f("wavelength"), self.wavelength, 0.1, 1e4)?;
        if !(self.radius.is_finite() && self.radius.abs() >= 0.05 && self.radius.abs() <= 1e4) {
            return Err(config_err(
                f("radius"),
                format!(
                    "must be a finite number with 0.05 <= |radius| <= 1e4, got {}",
                    self.radius
                ),
            ));
        }
        check_range(&f("corner_radius"), self.corner_radius, 0.01, 1e4)?;
        check_range(&f("curvature_max"), self.curvature_max, 0.0, 100.0)?;
        check_range(&f("curvature_scale"), self.curvature_scale, 0.01, 1e4)?;
        check_range(&f("resolution"), self.resolution, 0.001, 0.5)?;
        check_range(&f("search_window"), self.search_window, 0.01, 1e4)?;
        let total = match self.kind {
            PathKind::Waypoints => waypoint_segments(self, prefix)?.iter().map(|g| g.len).sum(),
            PathKind::Circle => TAU * self.radius.abs(),
            _ => self.length,
        };
        check_positive(&f("length"), total)?;
        if (total / self.resolution).ceil() + 1.0 > MAX_SAMPLES as f64 {
            return Err(config_err(
                f("resolution"),
                format!(
                    "path of length {total} m at resolution {} m needs more than {MAX_SAMPLES} \
                     samples; allowed resolution >= {}",
                    self.resolution,
                    total / (MAX_SAMPLES - 1) as f64
                ),
            ));
        }
        Ok(())
    }
}

/// One point of the path, as returned by [`Path::at`] and [`Path::nearest`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathPoint {
    /// m, arc length of the point.
    pub s: f64,
    /// m, position x.
    pub x: f64,
    /// m, position y.
    pub y: f64,
    /// rad, tangent angle, wrapped to (-pi, pi].
    pub gamma: f64,
    /// 1/m, signed curvature (positive turning left).
    pub kappa: f64,
}

/// A sampled desired path. See the module docs.
#[derive(Clone, Debug)]
pub struct Path {
    kind: PathKind,
    closed: bool,
    length: f64,
    /// m, sample spacing.
    ds: f64,
    /// Largest number of samples one [`Path::nearest`] call may walk.
    window: usize,
    x: Vec<f64>,
    y: Vec<f64>,
    /// rad, unwrapped tangent angle.
    gamma: Vec<f64>,
    /// 1/m.
    kappa: Vec<f64>,
    /// Sparse table of block maxima of |kappa|: `block_max[k][b]` = max over blocks b..b+2^k.
    block_max: Vec<Vec<f64>>,
}

/// A piece of a line/circle/polyline path, evaluated analytically.
#[derive(Clone, Copy, Debug)]
struct Seg {
    x0: f64,
    y0: f64,
    /// rad, unwrapped heading at the start of the piece.
    h: f64,
    /// m, signed radius; 0 for a straight piece.
    r: f64,
    /// m, arc length of the piece.
    len: f64,
}

impl Seg {
    /// `(x, y, gamma, kappa)` at local arc length `u` in [0, len].
    fn eval(&self, u: f64) -> (f64, f64, f64, f64) {
        if self.r == 0.0 {
            let (sh, ch) = self.h.sin_cos();
            (self.x0 + u * ch, self.y0 + u * sh, self.h, 0.0)
        } else {
            let (sh, ch) = self.h.sin_cos();
            let cx = self.x0 - self.r * sh;
            let cy = self.y0 + self.r * ch;
            let a = self.h + u / self.r;
            let (sa, ca) = a.sin_cos();
            (cx + self.r * sa, cy - self.r * ca, a, 1.0 / self.r)
        }
    }
}

/// The sample table under construction: `x`, `y` (m), unwrapped `gamma` (rad), `kappa` (1/m).
struct Table {
    x: Vec<f64>,
    y: Vec<f64>,
    gamma: Vec<f64>,
    kappa: Vec<f64>,
}

impl Table {
    fn new(len: usize) -> Self {
        Self {
            x: vec![0.0; len],
            y: vec![0.0; len],
            gamma: vec![0.0; len],
            kappa: vec![0.0; len],
        }
    }

    fn put(&mut self, i: usize, (x, y, g, k): (f64, f64, f64, f64)) {
        self.x[i] = x;
        self.y[i] = y;
        self.gamma[i] = g;
        self.kappa[i] = k;
    }

    /// Piecewise analytic kinds (line, circle, rounded polyline).
    fn sample_segments(&mut self, segs: &[Seg], ds: f64) {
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
    fn sample_sinusoid(&mut self, p: &PathParams, ds: f64) {
        let [x0, y0] = p.start;
        let (a, wk, h0) = (p.amplitude, TAU / p.wavelength, p.heading);
        let (sh, ch) = h0.sin_cos();
        let f = |xi: f64| 1.0 / (1.0 + (a * wk * (wk * xi).cos()).powi(2)).sqrt();
        let eval = |xi: f64| {
            let (sk, ck) = (wk * xi).sin_cos();
            let eta = a * sk;
            let d1 = a * wk * ck;
            let d2 = -a * wk * wk * sk;
            (
                x0 + xi * ch - eta * sh,
                y0 + xi * sh + eta * ch,
                h0 + d1.atan(),
                d2 / (1.0 + d1 * d1).powf(1.5),
            )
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
    fn sample_random(&mut self, p: &PathParams, ds: f64) {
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
            self.put(i, (px, py, g(s), c * fk(s)));
        }
    }
}

/// The pieces of the rounded polyline: straights and tangent corner arcs.
fn waypoint_segments(p: &PathParams, prefix: &str) -> Result<Vec<Seg>> {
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

impl Path {
    /// Build and sample the path described by `params` (validated here with prefix `path`).
    pub fn new(params: &PathParams) -> Result<Path> {
        params.validate("path")?;
        let [x0, y0] = params.start;
        let h0 = params.heading;
        // line, circle and rounded polyline are piecewise analytic
        let segs = match params.kind {
            PathKind::Line => Some(vec![Seg {
                x0,
                y0,
                h: h0,
                r: 0.0,
                len: params.length,
            }]),
            PathKind::Circle => Some(vec![Seg {
                x0,
                y0,
                h: h0,
                r: params.radius,
                len: TAU * params.radius.abs(),
            }]),
            PathKind::Waypoints => Some(waypoint_segments(params, "path")?),
            PathKind::Sinusoid | PathKind::Random => None,
        };
        let length = segs
            .as_ref()
            .map_or(params.length, |v| v.iter().map(|g| g.len).sum());
        let closed = params.kind == PathKind::Circle;
        let n = ((length / params.resolution).ceil() as usize).max(1); // intervals
        let ds = length / n as f64;
        let mut t = Table::new(n + 1);
        match segs {
            Some(segs) => t.sample_segments(&segs, ds),
            None if params.kind == PathKind::Sinusoid => t.sample_sinusoid(params, ds),
            None => t.sample_random(params, ds),
        }
        let mut window = (params.search_window / ds).ceil() as usize;
        if closed {
            window = window.min(n / 4);
        }
        let block_max = build_block_max(&t.kappa);
        Ok(Path {
            kind: params.kind,
            closed,
            length,
            ds,
            window: window.max(1),
            x: t.x,
            y: t.y,
            gamma: t.gamma,
            kappa: t.kappa,
            block_max,
        })
    }

    /// The kind this path was built from.
    pub fn kind(&self) -> PathKind {
        self.kind
    }

    /// m, total arc length.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// True for closed paths (the circle): arc length wraps modulo [`Path::length`].
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// m, actual sample spacing of the table.
    pub fn spacing(&self) -> f64 {
        self.ds
    }

    /// Number of table intervals (samples - 1).
    fn intervals(&self) -> usize {
        self.x.len() - 1
    }

    /// Map any `s` into the path's range: clamp to [0, length], or wrap to [0, length) for
    /// closed paths. Non-finite `s` maps to 0 (NaN) or the nearer end (open paths, +-inf).
    fn normalise(&self, s: f64) -> f64 {
        if s.is_nan() {
            return 0.0;
        }
        if self.closed {
            if !s.is_finite() {
                return 0.0;
            }
            let r = rem_euclid_fast(s, self.length);
            if r >= self.length {
                0.0
            } else {
                r
            }
        } else {
            s.clamp(0.0, self.length)
        }
    }

    /// Interval index `k` and fraction `t` in [0, 1] of a normalised `s`.
    fn locate(&self, s: f64) -> (usize, f64) {
        let n = self.intervals();
        let k = ((s / self.ds).floor() as usize).min(n - 1);
        let t = ((s - k as f64 * self.ds) / self.ds).clamp(0.0, 1.0);
        (k, t)
    }

    /// The point at fraction `t` of interval `k` (linear interpolation of the table).
    fn point_in(&self, k: usize, t: f64) -> PathPoint {
        let lerp = |v: &[f64]| v[k] + t * (v[k + 1] - v[k]);
        let mut s = (k as f64 + t) * self.ds;
        if self.closed && s >= self.length {
            s -= self.length;
        }
        PathPoint {
            s,
            x: lerp(&self.x),
            y: lerp(&self.y),
            gamma: wrap_angle(lerp(&self.gamma)),
            kappa: lerp(&self.kappa),
        }
    }

    /// The path point at arc length `s` (clamped to [0, length], wrapped on closed paths).
    pub fn at(&self, s: f64) -> PathPoint {
        let (k, t) = self.locate(self.normalise(s));
        self.point_in(k, t)
    }

    fn dist2(&self, i: usize, px: f64, py: f64) -> f64 {
        (self.x[i] - px).powi(2) + (self.y[i] - py).powi(2)
    }

    /// Project `(px, py)` onto the table segments next to sample `i`; the best projection.
    fn project_around(&self, i: usize, px: f64, py: f64) -> PathPoint {
        let n = self.intervals();
        let mut best: Option<(f64, usize, f64)> = None;
        let mut consider = |k: usize| {
            let (ax, ay) = (self.x[k], self.y[k]);
            let (bx, by) = (self.x[k + 1] - ax, self.y[k + 1] - ay);
            let l2 = bx * bx + by * by;
            let t = if l2 > 0.0 {
                (((px - ax) * bx + (py - ay) * by) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t = if t.is_nan() { 0.0 } else { t }; // non-finite query point
            let d = (ax + t * bx - px).powi(2) + (ay + t * by - py).powi(2);
            if best.is_none_or(|(bd, _, _)| d < bd) {
                best = Some((d, k, t));
            }
        };
        if i < n {
            consider(i);
        }
        if i > 0 {
            consider(i - 1);
        } else if self.closed {
            consider(n - 1);
        }
        let (_, k, t) = best.expect("a path has at least one interval");
        self.point_in(k, t)
    }

    /// Nearest path point to `(px, py)` by a local search warm-started from `s_guess` (the
    /// virtual particle `S` of Eq. 22). Walks the table downhill in distance from the sample
    /// nearest `s_guess`, at most [`PathParams::search_window`] of arc length, then projects
    /// onto the best sample's two adjacent table segments. Because it only follows decreasing
    /// distance from the guess, it never jumps to another branch of the path (the far side of a
    /// circle, another lobe of a sinusoid); if the true nearest point lies further than the
    /// window, successive calls approach it at most one window per call.
    pub fn nearest(&self, px: f64, py: f64, s_guess: f64) -> PathPoint {
        let n = self.intervals();
        let s0 = self.normalise(s_guess);
        let mut i = ((s0 / self.ds).round() as usize).min(n);
        if self.closed && i == n {
            i = 0;
        }
        let step = |i: usize, dir: isize| -> Option<usize> {
            if self.closed {
                Some(if dir > 0 {
                    (i + 1) % n
                } else {
                    (i + n - 1) % n
                })
            } else if dir > 0 {
                (i < n).then_some(i + 1)
            } else {
                i.checked_sub(1)
            }
        };
        let mut best = self.dist2(i, px, py);
        let fwd = step(i, 1).map_or(f64::INFINITY, |j| self.dist2(j, px, py));
        let bwd = step(i, -1).map_or(f64::INFINITY, |j| self.dist2(j, px, py));
        let dir = if fwd < best && fwd <= bwd {
            1
        } else if bwd < best {
            -1
        } else {
            0
        };
        if dir != 0 {
            for _ in 0..self.window {
                match step(i, dir) {
                    Some(j) => {
                        let d = self.dist2(j, px, py);
                        if d < best {
                            best = d;
                            i = j;
                        } else {
                            break;
                        }
                    }
                    None => break,
                }
            }
        }
        self.project_around(i, px, py)
    }

    /// Global nearest path point (full scan of the table), used once at reset.
    pub fn nearest_global(&self, px: f64, py: f64) -> PathPoint {
        let mut bi = 0;
        let mut bd = f64::INFINITY;
        for i in 0..self.x.len() {
            let d = self.dist2(i, px, py);
            if d < bd {
                bd = d;
                bi = i;
            }
        }
        if self.closed && bi == self.intervals() {
            bi = 0;
        }
        self.project_around(bi, px, py)
    }

    /// Max |kappa| over sample indices `a..=b` (using the block index).
    fn max_abs_kappa(&self, a: usize, b: usize) -> f64 {
        let scan = |lo: usize, hi: usize| {
            self.kappa[lo..=hi]
                .iter()
                .fold(0.0_f64, |m, k| m.max(k.abs()))
        };
        let (ba, bb) = (a / BLOCK, b / BLOCK);
        if ba == bb {
            return scan(a, b);
        }
        let mut m = scan(a, (ba + 1) * BLOCK - 1).max(scan(bb * BLOCK, b));
        if ba + 1 < bb {
            let (lo, hi) = (ba + 1, bb - 1);
            let lev = (usize::BITS - 1 - (hi - lo + 1).leading_zeros()) as usize;
            let t = &self.block_max[lev];
            m = m.max(t[lo]).max(t[hi + 1 - (1 << lev)]);
        }
        m
    }

    /// Max |kappa| of the interpolated curvature over normalised `[s0, s1]`, `s0 <= s1`.
    fn max_abs_kappa_range(&self, s0: f64, s1: f64) -> f64 {
        // |kappa| is piecewise linear: its max is at an end or at a sample inside.
        let mut m = self.at(s0).kappa.abs().max(self.at(s1).kappa.abs());
        let a = (s0 / self.ds).floor() as usize + 1;
        let b = ((s1 / self.ds).ceil() as usize)
            .saturating_sub(1)
            .min(self.intervals());
        if a <= b {
            m = m.max(self.max_abs_kappa(a, b));
        }
        m
    }

    /// 1/m, max |kappa| over `[s, s + horizon]` (horizon in m, negative treated as 0; clamped
    /// at the end of open paths, wrapping on closed ones). Cost: O(1) table lookups plus at most
    /// `2 * 32` samples scanned.
    pub fn curvature_ahead(&self, s: f64, horizon: f64) -> f64 {
        let h = if horizon.is_nan() {
            0.0
        } else {
            horizon.max(0.0)
        };
        let s0 = self.normalise(s);
        if self.closed {
            if h >= self.length {
                return self.max_abs_kappa(0, self.intervals());
            }
            let s1 = s0 + h;
            if s1 <= self.length {
                self.max_abs_kappa_range(s0, s1)
            } else {
                self.max_abs_kappa_range(s0, self.length)
                    .max(self.max_abs_kappa_range(0.0, s1 - self.length))
            }
        } else {
            let s1 = (s0 + h).min(self.length);
            self.max_abs_kappa_range(s0, s1)
        }
    }

    /// The x and y tables (m), for plotting. Closed paths repeat the first point at the end.
    pub fn samples(&self) -> (&[f64], &[f64]) {
        (&self.x, &self.y)
    }
}

/// Sparse table over the |kappa| maxima of blocks of [`BLOCK`] samples.
fn build_block_max(kappa: &[f64]) -> Vec<Vec<f64>> {
    let base: Vec<f64> = kappa
        .chunks(BLOCK)
        .map(|c| c.iter().fold(0.0_f64, |m, k| m.max(k.abs())))
        .collect();
    let nb = base.len();
    let mut levels = vec![base];
    let mut w = 1;
    while 2 * w <= nb {
        let prev = levels.last().expect("level 0 exists");
        let next: Vec<f64> = (0..=nb - 2 * w).map(|i| prev[i].max(prev[i + w])).collect();
        levels.push(next);
        w *= 2;
    }
    levels
}

/// Eq. 22: cross-track error `e_s = -(px - S_x) sin(gamma) + (py - S_y) cos(gamma)` (m) of the
/// point `(px, py)` relative to the path point `p`; positive when the point is to the left of
/// the path direction.
#[inline]
pub fn cross_track(px: f64, py: f64, p: &PathPoint) -> f64 {
    let (sg, cg) = p.gamma.sin_cos();
    -(px - p.x) * sg + (py - p.y) * cg
}

/// `x.rem_euclid(m)` (same bits) for `m > 0`, without the software `fmod` when `|x| < m`: there
/// `x % m = x` exactly, so the result is `x` (`x >= 0`) or `x + m` (`x < 0`), the operation
/// `rem_euclid` itself performs.
#[inline]
pub(crate) fn rem_euclid_fast(x: f64, m: f64) -> f64 {
    if x >= 0.0 && x < m {
        x
    } else if x < 0.0 && x > -m {
        x + m
    } else {
        x.rem_euclid(m)
    }
}

/// Wrap an angle (rad) to (-pi, pi]. NaN and infinities give NaN.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let r = rem_euclid_fast(a, TAU);
    if r > PI {
        r - TAU
    } else {
        r
    }
}

#[cfg(test)]
mod rem_tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn rem_euclid_fast_is_rem_euclid(x in -50.0f64..50.0, m in 0.1f64..20.0, tiny in -1e-15f64..1e-15) {
            for v in [x, tiny, -tiny, 0.0, -0.0, m, -m, m - 1e-15, -m + 1e-15, x * 1e6] {
                prop_assert_eq!(rem_euclid_fast(v, m).to_bits(), v.rem_euclid(m).to_bits());
            }
            prop_assert!(rem_euclid_fast(f64::NAN, m).is_nan());
            prop_assert!(rem_euclid_fast(f64::INFINITY, m).is_nan());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn params(kind: PathKind) -> PathParams {
        PathParams {
            kind,
            ..PathParams::default()
        }
    }

    #[test]
    fn wrap_angle_range() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-7.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-9);
        assert_eq!(wrap_angle(0.0), 0.0);
    }

    proptest! {
        #[test]
        fn wrap_angle_in_range_and_equivalent(a in -100.0f64..100.0) {
            let w = wrap_angle(a);
            prop_assert!(w > -PI && w <= PI);
            prop_assert!(((a - w) / TAU - ((a - w) / TAU).round()).abs() < 1e-9);
        }
    }

    #[test]
    fn line_matches_analytic() {
        let mut p = params(PathKind::Line);
        p.start = [1.0, -2.0];
        p.heading = 0.7;
        p.length = 13.0;
        let path = Path::new(&p).unwrap();
        assert_eq!(path.length(), 13.0);
        assert!(!path.is_closed());
        for s in [0.0, 0.013, 5.5, 12.99, 13.0] {
            let q = path.at(s);
            assert!((q.x - (1.0 + s * 0.7f64.cos())).abs() < 1e-12);
            assert!((q.y - (-2.0 + s * 0.7f64.sin())).abs() < 1e-12);
            assert!((q.gamma - 0.7).abs() < 1e-12 && q.kappa == 0.0);
        }
        // clamping
        assert_eq!(path.at(-3.0).s, 0.0);
        assert_eq!(path.at(99.0).s, 13.0);
    }

    #[test]
    fn circle_matches_analytic_and_wraps() {
        for r in [5.0, -3.0] {
            let mut p = params(PathKind::Circle);
            p.radius = r;
            p.heading = 0.3;
            p.start = [2.0, 1.0];
            let path = Path::new(&p).unwrap();
            assert!(path.is_closed());
            assert!((path.length() - TAU * r.abs()).abs() < 1e-12);
            let (cx, cy) = (2.0 - r * 0.3f64.sin(), 1.0 + r * 0.3f64.cos());
            for i in 0..200 {
                let s = path.length() * f64::from(i) / 200.0;
                let q = path.at(s);
                // chord sagitta between samples bounds the interpolation error: ds^2/(8R)
                let rr = (q.x - cx).hypot(q.y - cy);
                assert!((rr - r.abs()).abs() < 2e-5, "radius {rr}");
                assert!((q.kappa - 1.0 / r).abs() < 1e-12);
                assert!(wrap_angle(q.gamma - (0.3 + s / r)).abs() < 1e-9);
            }
            let a = path.at(1.0);
            let b = path.at(1.0 + 3.0 * path.length());
            assert!((a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9);
            let c = path.at(-1.0);
            let d = path.at(path.length() - 1.0);
            assert!((c.x - d.x).abs() < 1e-9 && (c.s - d.s).abs() < 1e-9);
        }
    }

    #[test]
    fn circle_turns_left_for_positive_radius() {
        let path = Path::new(&params(PathKind::Circle)).unwrap();
        let q = path.at(1.0);
        assert!(q.y > 0.0, "ccw from heading 0 goes to +y");
        assert!(q.gamma > 0.0 && q.kappa > 0.0);
    }

    #[test]
    fn sinusoid_matches_analytic() {
        let mut p = params(PathKind::Sinusoid);
        p.length = 40.0;
        let path = Path::new(&p).unwrap();
        let k = TAU / p.wavelength;
        let (xs, ys) = path.samples();
        for i in (0..xs.len()).step_by(37) {
            // on the curve y = A sin(k x)
            assert!((ys[i] - p.amplitude * (k * xs[i]).sin()).abs() < 1e-9);
            let q = path.at(i as f64 * path.spacing());
            let d1 = p.amplitude * k * (k * q.x).cos();
            let d2 = -p.amplitude * k * k * (k * q.x).sin();
            assert!((q.gamma - d1.atan()).abs() < 1e-9);
            assert!((q.kappa - d2 / (1.0 + d1 * d1).powf(1.5)).abs() < 1e-9);
        }
        // arc length: the table spans 40 m of curve; check with a fine independent quadrature
        let xe = *xs.last().unwrap();
        let m = 200_000;
        let h = xe / f64::from(m);
        let arc: f64 = (0..m)
            .map(|j| {
                let x = (f64::from(j) + 0.5) * h;
                (1.0 + (p.amplitude * k * (k * x).cos()).powi(2)).sqrt() * h
            })
            .sum();
        assert!((arc - 40.0).abs() < 1e-6, "arc {arc}");
    }

    #[test]
    fn spacing_is_arc_length() {
        for kind in [
            PathKind::Line,
            PathKind::Sinusoid,
            PathKind::Circle,
            PathKind::Waypoints,
            PathKind::Random,
        ] {
            let mut p = params(kind);
            p.length = 30.0;
            p.resolution = 0.05;
            let path = Path::new(&p).unwrap();
            let ds = path.spacing();
            assert!(ds <= 0.05 && ds > 0.049, "{kind:?} ds {ds}");
            let n = ((path.length() / 0.05).ceil()) as usize;
            let (xs, ys) = path.samples();
            assert_eq!(xs.len(), n + 1);
            for i in 0..n {
                let chord = (xs[i + 1] - xs[i]).hypot(ys[i + 1] - ys[i]);
                // chord = arc (1 - kappa^2 ds^2 / 24 + ...)
                assert!(
                    (chord - ds).abs() < 1e-4 * ds,
                    "{kind:?} i {i} chord {chord}"
                );
            }
        }
    }

    #[test]
    fn nearest_local_equals_global_near_path() {
        for kind in [
            PathKind::Sinusoid,
            PathKind::Circle,
            PathKind::Waypoints,
            PathKind::Random,
        ] {
            let mut p = params(kind);
            p.length = 30.0;
            let path = Path::new(&p).unwrap();
            for i in 1..60 {
                let s = path.length() * f64::from(i) / 60.0;
                let q = path.at(s);
                for off in [-0.3, 0.1, 0.4] {
                    let (px, py) = (q.x - off * q.gamma.sin(), q.y + off * q.gamma.cos());
                    let g = path.nearest_global(px, py);
                    for guess in [s - 0.5, s + 0.7] {
                        let l = path.nearest(px, py, guess);
                        let dl = (l.x - px).hypot(l.y - py);
                        let dg = (g.x - px).hypot(g.y - py);
                        assert!((dl - dg).abs() < 1e-9, "{kind:?} s {s} off {off}");
                        assert!((dl - off.abs()).abs() < 1e-3, "{kind:?} {dl} {off}");
                        assert!((cross_track(px, py, &l) - off).abs() < 1e-3);
                    }
                }
            }
        }
    }

    #[test]
    fn nearest_stays_on_circle_branch_near_centre() {
        let path = Path::new(&params(PathKind::Circle)).unwrap(); // centre (0, 5), R 5
        let near = path.at(0.0); // (0, 0), the bottom of the circle
                                 // a point just past the centre, on the far side: globally nearest is the top
        let (px, py) = (0.0, 5.2);
        let g = path.nearest_global(px, py);
        assert!(g.y > 9.0);
        let l = path.nearest(px, py, near.s);
        // it moved at most one search window (2 m) from its start, not to the top (15.7 m)
        let moved = wrap_angle((l.s - near.s) / 5.0).abs() * 5.0;
        assert!(moved <= 2.0 + 0.05, "moved {moved}");
        assert!(l.y < 1.0, "jumped to the far side: {l:?}");
    }

    #[test]
    fn nearest_stays_on_sinusoid_lobe() {
        let mut p = params(PathKind::Sinusoid);
        p.amplitude = 2.0;
        p.wavelength = 8.0;
        p.length = 40.0;
        let path = Path::new(&p).unwrap();
        // a peak at x = 2 (y = 2); a point below it, between two flanks
        let s_peak = path.nearest_global(2.0, 2.0).s;
        let (px, py) = (2.0, -1.0);
        let l = path.nearest(px, py, s_peak);
        assert!((l.s - s_peak).abs() <= 2.05, "{} vs {s_peak}", l.s);
        // a point near the first flank, warm-started on that flank, stays on it
        let q = path.at(1.0);
        let l2 = path.nearest(q.x + 0.05, q.y - 0.05, 1.0);
        assert!((l2.s - 1.0).abs() < 0.2);
    }

    #[test]
    fn nearest_clamps_at_open_ends() {
        let path = Path::new(&params(PathKind::Line)).unwrap();
        let l = path.nearest(-0.5, 0.3, 0.0);
        assert_eq!(l.s, 0.0);
        assert!((cross_track(-0.5, 0.3, &l) - 0.3).abs() < 1e-12);
        let e = path.nearest(150.0, -1.0, 99.0);
        assert_eq!(e.s, 100.0);
        // a non-finite query point does not panic and keeps the particle on the table
        let q = path.nearest(f64::NAN, 0.0, 3.0);
        assert!(q.s.is_finite() && q.x.is_finite());
        assert!(path.at(f64::NAN).s == 0.0 && path.at(f64::INFINITY).s == 100.0);
    }

    #[test]
    fn cross_track_sign_convention() {
        let p = PathPoint {
            s: 0.0,
            x: 1.0,
            y: 1.0,
            gamma: 0.0,
            kappa: 0.0,
        };
        assert!(
            (cross_track(3.0, 1.5, &p) - 0.5).abs() < 1e-12,
            "left of +x is +"
        );
        assert!((cross_track(3.0, 0.5, &p) + 0.5).abs() < 1e-12);
        let up = PathPoint {
            gamma: PI / 2.0,
            ..p
        };
        assert!(
            (cross_track(0.0, 1.0, &up) - 1.0).abs() < 1e-12,
            "left of +y is -x"
        );
    }

    #[test]
    fn rounded_polyline_is_smooth_and_arcs_have_corner_curvature() {
        let p = params(PathKind::Waypoints);
        let path = Path::new(&p).unwrap();
        let n = path.intervals();
        let ds = path.spacing();
        for i in 0..n {
            let dg = (path.gamma[i + 1] - path.gamma[i]).abs();
            assert!(dg <= ds / p.corner_radius + 1e-9, "gamma jump {dg} at {i}");
        }
        let k = &path.kappa;
        assert!(k.iter().all(|&v| v == 0.0 || (v.abs() - 0.5).abs() < 1e-12));
        // four turns of 45 degrees: arc length with curvature = 4 * R * pi / 4
        let arc = k.iter().filter(|v| **v != 0.0).count() as f64 * ds;
        assert!((arc - 2.0 * PI).abs() < 5.0 * ds, "arc {arc}");
        // total: straights + arcs
        let t = 2.0 * (PI / 8.0).tan();
        let total = 6.0 + 32f64.sqrt() * 2.0 + 6.0 + 10.0 - 8.0 * t + 2.0 * PI;
        assert!((path.length() - total).abs() < 1e-9);
        // ends at the last waypoint, passing the arcs tangentially
        let end = path.at(path.length());
        assert!((end.x - 30.0).abs() < 1e-9 && end.y.abs() < 1e-9 && end.gamma.abs() < 1e-9);
        let mid = path.nearest_global(13.0, 4.0);
        assert!((mid.y - 4.0).abs() < 1e-9 && mid.gamma.abs() < 1e-9);
        assert!(path.curvature_ahead(0.0, 3.0) < 1e-12);
        assert!((path.curvature_ahead(0.0, 6.0) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn corner_that_does_not_fit_is_rejected() {
        let mut p = params(PathKind::Waypoints);
        p.corner_radius = 20.0;
        let e = Path::new(&p).unwrap_err().to_string();
        assert!(e.starts_with("path.corner_radius:"), "{e}");
        p.corner_radius = 2.0;
        p.waypoints = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]];
        let e = p.validate("path").unwrap_err().to_string();
        assert!(e.starts_with("path.waypoints:"), "{e}");
        p.waypoints = vec![[0.0, 0.0]];
        assert!(p
            .validate("path")
            .unwrap_err()
            .to_string()
            .starts_with("path.waypoints:"));
        p.waypoints = vec![[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]];
        assert!(p.validate("path").is_err());
        // collinear interior point: no arc, still valid
        p.waypoints = vec![[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]];
        let path = Path::new(&p).unwrap();
        assert!((path.length() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn validation_names_fields() {
        type Case = (&'static str, Box<dyn Fn(&mut PathParams)>);
        let cases: Vec<Case> = vec![
            ("cfg.resolution", Box::new(|p| p.resolution = 0.0001)),
            ("cfg.resolution", Box::new(|p| p.resolution = 0.9)),
            ("cfg.radius", Box::new(|p| p.radius = 0.0)),
            ("cfg.length", Box::new(|p| p.length = -1.0)),
            ("cfg.wavelength", Box::new(|p| p.wavelength = 0.0)),
            ("cfg.corner_radius", Box::new(|p| p.corner_radius = 0.0)),
            (
                "cfg.curvature_max",
                Box::new(|p| p.curvature_max = f64::NAN),
            ),
            ("cfg.curvature_scale", Box::new(|p| p.curvature_scale = 0.0)),
            ("cfg.heading", Box::new(|p| p.heading = 100.0)),
            ("cfg.start[1]", Box::new(|p| p.start[1] = f64::INFINITY)),
            ("cfg.search_window", Box::new(|p| p.search_window = 0.0)),
            (
                "cfg.resolution",
                Box::new(|p| {
                    p.kind = PathKind::Line;
                    p.length = 1e5;
                    p.resolution = 0.001;
                }),
            ),
        ];
        assert!(PathParams::default().validate("cfg").is_ok());
        for (field, set) in cases {
            let mut p = PathParams::default();
            set(&mut p);
            let e = p.validate("cfg").unwrap_err().to_string();
            assert!(e.starts_with(&format!("{field}:")), "{field}: {e}");
        }
    }

    #[test]
    fn random_path_reproducible_and_bounded() {
        let mut p = params(PathKind::Random);
        p.seed = 7;
        p.length = 60.0;
        let a = Path::new(&p).unwrap();
        let b = Path::new(&p).unwrap();
        assert_eq!(a.samples(), b.samples());
        p.seed = 8;
        let c = Path::new(&p).unwrap();
        assert_ne!(a.samples().0, c.samples().0);
        for path in [&a, &c] {
            let km = path.kappa.iter().fold(0.0_f64, |m, k| m.max(k.abs()));
            assert!((km - 0.15).abs() < 1e-12, "max curvature {km}");
            assert!((path.curvature_ahead(0.0, 1e9) - km).abs() < 1e-15);
            // kappa is the derivative of gamma along the table
            for i in 0..path.intervals() {
                let dg = (path.gamma[i + 1] - path.gamma[i]) / path.spacing();
                let km = 0.5 * (path.kappa[i] + path.kappa[i + 1]);
                assert!((dg - km).abs() < 1e-4);
            }
        }
        assert_eq!(a.at(0.0).x, 0.0);
    }

    #[test]
    fn curvature_ahead_matches_scan() {
        let mut p = params(PathKind::Random);
        p.length = 50.0;
        p.seed = 3;
        let path = Path::new(&p).unwrap();
        let mut circ = params(PathKind::Circle);
        circ.radius = -2.0;
        let cpath = Path::new(&circ).unwrap();
        assert!((cpath.curvature_ahead(12.0, 5.0) - 0.5).abs() < 1e-12);
        for (s, h) in [
            (0.0, 0.3),
            (3.3, 7.1),
            (10.0, 0.0),
            (45.0, 20.0),
            (1.0, 40.0),
        ] {
            let got = path.curvature_ahead(s, h);
            let mut want = 0.0_f64;
            let m = 20_000;
            for j in 0..=m {
                let u = (s + h * f64::from(j) / f64::from(m)).min(path.length());
                want = want.max(path.at(u).kappa.abs());
            }
            assert!(
                got >= want - 1e-12 && got <= want + 1e-6,
                "s {s} h {h}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn path_is_send_sync() {
        fn is<T: Send + Sync>() {}
        is::<Path>();
    }
}
