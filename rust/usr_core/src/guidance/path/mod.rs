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
//!
//! The code by concern: [`kinds`] samples each path kind into the table, [`nearest`] projects
//! a point onto the path (the virtual particle, Eq. 22), [`curvature`] answers the curvature
//! queries of the observation and the look-ahead.

use crate::error::{check_positive, check_range, config_err, Result};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

mod curvature;
mod kinds;
mod nearest;
#[cfg(test)]
mod tests;

use curvature::build_block_max;
pub use curvature::AheadKept;
use kinds::{waypoint_segments, Seg, Table};
pub use nearest::cross_track;

/// Largest number of table samples a path may have (memory bound: 4 tables of `f64`).
pub const MAX_SAMPLES: usize = 2_000_000;

/// Number of random-phase sinusoids summed to make the random kind's curvature.
const RANDOM_MODES: usize = 4;

/// Samples per block of the curvature-maximum index used by [`Path::curvature_ahead`].
const BLOCK: usize = 16;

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
        let k = floor_index(s / self.ds).min(n - 1);
        let t = ((s - k as f64 * self.ds) / self.ds).clamp(0.0, 1.0);
        (k, t)
    }

    /// The point at fraction `t` of interval `k` (linear interpolation of the table).
    fn point_in(&self, k: usize, t: f64) -> PathPoint {
        // one bounds check per table
        let lerp = |v: &[f64]| {
            let v = &v[k..k + 2];
            v[0] + t * (v[1] - v[0])
        };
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

    /// The x and y tables (m), for plotting. Closed paths repeat the first point at the end.
    pub fn samples(&self) -> (&[f64], &[f64]) {
        (&self.x, &self.y)
    }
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

/// `q.floor() as usize` for every `q` without libm's `floor` (a call on the baseline x86-64
/// target, which has no rounding instruction): the cast truncates towards zero and saturates,
/// which is the floor for `q >= 0` and 0 (the saturated floor) for every negative `q`, NaN
/// included.
#[inline]
pub(super) fn floor_index(q: f64) -> usize {
    q as usize
}

/// `q.ceil() as usize` for every `q` without libm's `ceil`: the truncation `t`, plus one where
/// `t` lies below `q` (`t as f64` is exact wherever it can lie below `q`: below 2^53 every
/// integer is a double, and above it `q` is an integer itself; saturating at `usize::MAX`).
#[inline]
pub(super) fn ceil_index(q: f64) -> usize {
    let t = q as usize;
    if (t as f64) < q {
        t.saturating_add(1)
    } else {
        t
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

        #[test]
        fn floor_and_ceil_index_are_floor_and_ceil(
            q in prop_oneof![proptest::num::f64::ANY, -1e7f64..1e7, -2.0f64..2.0],
            k in 0u64..100_000,
        ) {
            let int = k as f64;
            for v in [q, int, int.next_down(), int.next_up(), -int, 9.007_199_254_740_993e15] {
                prop_assert_eq!(floor_index(v), v.floor() as usize, "{}", v);
                prop_assert_eq!(ceil_index(v), v.ceil() as usize, "{}", v);
            }
        }
    }

    #[test]
    fn floor_and_ceil_index_at_the_special_values() {
        for v in [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            -0.5,
            f64::MIN_POSITIVE,
            1.8446744073709552e19,
            1e300,
        ] {
            assert_eq!(floor_index(v), v.floor() as usize, "{v}");
            assert_eq!(ceil_index(v), v.ceil() as usize, "{v}");
        }
    }
}
