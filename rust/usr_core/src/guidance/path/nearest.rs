//! The nearest point of the path to a robot (the virtual particle of Eq. 22) and the
//! cross-track error.

use super::{Path, PathPoint};

impl Path {
    fn dist2(&self, i: usize, px: f64, py: f64) -> f64 {
        (self.x[i] - px).powi(2) + (self.y[i] - py).powi(2)
    }

    /// Project `(px, py)` onto the table segments next to sample `i`; the best projection.
    fn project_around(&self, i: usize, px: f64, py: f64) -> PathPoint {
        let n = self.intervals();
        let mut best: Option<(f64, usize, f64)> = None;
        let mut consider = |k: usize| {
            // one bounds check per table
            let (x, y) = (&self.x[k..k + 2], &self.y[k..k + 2]);
            let (ax, ay) = (x[0], y[0]);
            let (bx, by) = (x[1] - ax, y[1] - ay);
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
    /// nearest `s_guess`, at most [`super::PathParams::search_window`] of arc length, then projects
    /// onto the best sample's two adjacent table segments. Because it only follows decreasing
    /// distance from the guess, it never jumps to another branch of the path (the far side of a
    /// circle, another lobe of a sinusoid); if the true nearest point lies further than the
    /// window, successive calls approach it at most one window per call.
    pub fn nearest(&self, px: f64, py: f64, s_guess: f64) -> PathPoint {
        let n = self.intervals();
        let s0 = self.normalise(s_guess);
        let mut i = round_index(s0 / self.ds).min(n);
        if self.closed && i == n {
            i = 0;
        }
        let step = |i: usize, dir: isize| -> Option<usize> {
            if self.closed {
                // (i +- 1) mod n for i < n, without an integer division
                Some(if dir > 0 {
                    if i + 1 == n {
                        0
                    } else {
                        i + 1
                    }
                } else if i == 0 {
                    n - 1
                } else {
                    i - 1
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
}

/// `q.round() as usize` for `0 <= q <= n` (`n` a table's interval count, far below 2^52), without
/// libm's `round`: the truncation `t` and the fraction `q - t` are exact there, and `round`
/// rounds half away from zero, so it is `t + 1` exactly when the fraction is at least 1/2.
#[inline]
fn round_index(q: f64) -> usize {
    debug_assert!((0.0..4.0e15).contains(&q), "{q}");
    let t = q as usize;
    t + usize::from(q - t as f64 >= 0.5)
}

/// Eq. 22: cross-track error `e_s = -(px - S_x) sin(gamma) + (py - S_y) cos(gamma)` (m) of the
/// point `(px, py)` relative to the path point `p`; positive when the point is to the left of
/// the path direction.
#[inline]
pub fn cross_track(px: f64, py: f64, p: &PathPoint) -> f64 {
    let (sg, cg) = p.gamma.sin_cos();
    -(px - p.x) * sg + (py - p.y) * cg
}

#[cfg(test)]
mod tests {
    use super::round_index;
    use proptest::prelude::*;

    #[test]
    fn round_index_at_the_halves() {
        for (q, i) in [
            (0.0, 0),
            (0.49999999999999994, 0),
            (0.5, 1),
            (1.5, 2),
            (2.5, 3),
        ] {
            assert_eq!(round_index(q), i, "{q}");
        }
    }

    proptest! {
        #[test]
        fn round_index_is_round(q in 0.0f64..1e7, k in 0usize..100_000) {
            prop_assert_eq!(round_index(q), q.round() as usize);
            // the halves and their neighbours
            let h = k as f64 + 0.5;
            for v in [h, h.next_down(), h.next_up()] {
                prop_assert_eq!(round_index(v), v.round() as usize, "{}", v);
            }
        }
    }
}
