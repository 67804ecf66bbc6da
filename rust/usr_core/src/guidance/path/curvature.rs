//! Curvature queries: the largest |curvature| over an arc-length window ahead, from a sparse
//! table of block maxima.

use super::{ceil_index, floor_index, Path, BLOCK};

impl Path {
    /// Max |kappa| over sample indices `a..=b` (using the block index).
    fn max_abs_kappa(&self, a: usize, b: usize) -> f64 {
        // `a > m ? a : m`, which is `m.max(a)` here (`m` is never NaN, and a NaN `a` keeps
        // `m` in both) and compiles to vector maxima, where `f64::max`'s NaN rule keeps the
        // loop scalar
        let scan = |lo: usize, hi: usize| {
            self.kappa[lo..=hi].iter().fold(0.0_f64, |m, k| {
                let a = k.abs();
                if a > m {
                    a
                } else {
                    m
                }
            })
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

    /// 1/m, the interpolated curvature at `s`: `self.at(s).kappa` (same bits) without the
    /// other fields.
    #[inline]
    fn kappa_at(&self, s: f64) -> f64 {
        let (k, t) = self.locate(self.normalise(s));
        self.kappa[k] + t * (self.kappa[k + 1] - self.kappa[k])
    }

    /// Max |kappa| of the interpolated curvature over normalised `[s0, s1]`, `s0 <= s1`. The
    /// max over the samples inside is taken from `kept` where it holds the same sample range
    /// (a max over the same samples is the same value), and kept there otherwise.
    fn max_abs_kappa_range(&self, s0: f64, s1: f64, kept: &mut Option<SampleMax>) -> f64 {
        // |kappa| is piecewise linear: its max is at an end or at a sample inside.
        let mut m = self.kappa_at(s0).abs().max(self.kappa_at(s1).abs());
        let a = floor_index(s0 / self.ds) + 1;
        let b = ceil_index(s1 / self.ds)
            .saturating_sub(1)
            .min(self.intervals());
        if a <= b {
            let inside = match *kept {
                Some(k) if (k.a, k.b) == (a, b) => k.max,
                _ => {
                    let max = self.max_abs_kappa(a, b);
                    *kept = Some(SampleMax { a, b, max });
                    max
                }
            };
            m = m.max(inside);
        }
        m
    }

    /// 1/m, max |kappa| over `[s, s + horizon]` (horizon in m, negative treated as 0; clamped
    /// at the end of open paths, wrapping on closed ones). Cost: O(1) table lookups plus at most
    /// `2 * BLOCK` samples scanned.
    pub fn curvature_ahead(&self, s: f64, horizon: f64) -> f64 {
        self.curvature_ahead_kept(s, horizon, &mut AheadKept::default())
    }

    /// [`Path::curvature_ahead`] (the same value) with the sample maxima of the caller's
    /// previous query kept in `kept`, which must only ever be used with this path: a window
    /// that moved less than a sample spacing at both ends scans nothing.
    pub fn curvature_ahead_kept(&self, s: f64, horizon: f64, kept: &mut AheadKept) -> f64 {
        let h = if horizon.is_nan() {
            0.0
        } else {
            horizon.max(0.0)
        };
        let s0 = self.normalise(s);
        let [k0, k1] = &mut kept.0;
        if self.closed {
            if h >= self.length {
                return self.max_abs_kappa(0, self.intervals());
            }
            let s1 = s0 + h;
            if s1 <= self.length {
                self.max_abs_kappa_range(s0, s1, k0)
            } else {
                self.max_abs_kappa_range(s0, self.length, k0)
                    .max(self.max_abs_kappa_range(0.0, s1 - self.length, k1))
            }
        } else {
            let s1 = (s0 + h).min(self.length);
            self.max_abs_kappa_range(s0, s1, k0)
        }
    }
}

/// The max |kappa| over table samples `a..=b` of one path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct SampleMax {
    a: usize,
    b: usize,
    max: f64,
}

/// What [`Path::curvature_ahead_kept`] keeps between the queries of one caller on one path:
/// the sample maxima of its last query (two ranges where a closed path's window wraps).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AheadKept([Option<SampleMax>; 2]);

/// Sparse table over the |kappa| maxima of blocks of [`BLOCK`] samples.
pub(super) fn build_block_max(kappa: &[f64]) -> Vec<Vec<f64>> {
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
