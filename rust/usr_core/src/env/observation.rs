//! The observation vector of one robot (`21 + 3 n` elements for `n` joint slots), float32.
//!
//! Order: e_s (Eq. 22), e_theta (Eq. 23), speed along the path over the last interval, v_t,
//! v_n, v_theta, path curvature (`path_curvature`), largest absolute curvature ahead
//! (`path_curvature_ahead`), head angle relative to the path, phi_0 (Eq. 26), sin psi, cos psi, the joint angles, the observer's rate and disturbance
//! estimates (Eq. 17-21; zero-padded to `n`), the eight commanded parameters normalised like
//! the actions, and the event rate. Every element is made finite (NaN -> 0, +-inf -> +-1e3) and
//! clipped to its bounds in f64, then cast to f32 (the bounds are f32 values, so this equals
//! casting first and clipping after).

use crate::env::actions::ActionMap;
use crate::sim::robot::Robot;

/// Bound of the unbounded elements.
pub const OBS_LIMIT: f64 = 1e3;

/// Number of elements for `n` joint slots.
pub fn obs_dim(n: usize) -> usize {
    21 + 3 * n
}

/// The `(low, high)` bounds of element `e` for `n` joint slots.
pub fn bounds(e: usize, n: usize) -> (f64, f64) {
    let params = 12 + 3 * n;
    match e {
        _ if e < SCALAR_BOUNDS.len() => SCALAR_BOUNDS[e],
        _ if (params..params + 8).contains(&e) => (-1.0, 1.0),
        _ if e == params + 8 => (0.0, 1.0),
        _ => (-OBS_LIMIT, OBS_LIMIT),
    }
}

/// The bounds of the twelve scalar elements, elements 0 to 11 of [`bounds`] (the order of the
/// module docs: `path_curvature_ahead`, element 7, is nonnegative; `sin psi` and `cos psi`,
/// 10 and 11, lie in [-1, 1]).
const SCALAR_BOUNDS: [(f64, f64); 12] = [
    (-OBS_LIMIT, OBS_LIMIT),
    (-OBS_LIMIT, OBS_LIMIT),
    (-OBS_LIMIT, OBS_LIMIT),
    (-OBS_LIMIT, OBS_LIMIT),
    (-OBS_LIMIT, OBS_LIMIT),
    (-OBS_LIMIT, OBS_LIMIT),
    (-OBS_LIMIT, OBS_LIMIT),
    (0.0, OBS_LIMIT),
    (-OBS_LIMIT, OBS_LIMIT),
    (-OBS_LIMIT, OBS_LIMIT),
    (-1.0, 1.0),
    (-1.0, 1.0),
];

/// `finite(v)` clipped to `[lo, hi]` (`-OBS_LIMIT <= lo <= hi <= OBS_LIMIT`, as every bound
/// is), as f32. Equal to `finite(v).max(lo).min(hi)`: an infinite `v` clips to the same end
/// whether or not it is first mapped to `+-OBS_LIMIT`, so only NaN needs its own branch (one
/// compare and select).
#[inline(always)]
fn clip(v: f64, lo: f64, hi: f64) -> f32 {
    let v = if v.is_nan() { 0.0 } else { v };
    v.max(lo).min(hi) as f32
}

#[cfg(test)]
fn finite(x: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else if x == f64::INFINITY {
        OBS_LIMIT
    } else if x == f64::NEG_INFINITY {
        -OBS_LIMIT
    } else {
        x
    }
}

/// The robot-dependent inputs besides the robot itself.
pub struct ObsInputs {
    /// Speed along the path over the last interval, m/s.
    pub speed: f64,
    /// Events per integration step over the last interval.
    pub event_rate: f64,
    /// The commanded parameters normalised to `[-1, 1]` ([`params_normalised`]).
    pub params: [f32; 8],
    /// Look-ahead of `path_curvature_ahead`, m.
    pub curvature_horizon: f64,
}

/// The observation's elements of the commanded parameters `params` ([`crate::env::actions::PARAMS`]
/// order): each normalised by `amap` and clipped to `[-1, 1]`. `cache` holds the last result
/// with the bits of its `params`, so a step whose parameters did not change (a constant
/// action) takes no `ln` of the log-scaled ones.
pub fn params_normalised(
    amap: &ActionMap,
    params: &[f64; 8],
    cache: &std::cell::Cell<Option<([u64; 8], [f32; 8])>>,
) -> [f32; 8] {
    let bits = params.map(f64::to_bits);
    if let Some((b, v)) = cache.get() {
        if b == bits {
            return v;
        }
    }
    let v = std::array::from_fn(|j| clip(amap.normalise(j, params[j]), -1.0, 1.0));
    cache.set(Some((bits, v)));
    v
}

/// Write the observation of `r` into `out` (length [`obs_dim`]`(n)`).
pub fn write(r: &mut Robot, inp: &ObsInputs, n: usize, out: &mut [f32]) {
    debug_assert_eq!(out.len(), obs_dim(n));
    let head_rel = r.head_relative();
    let path_curvature_ahead = r.curvature_ahead(inp.curvature_horizon);
    let idx = r.index();
    let x = r.state();
    let g = r.guidance_output();
    let psi = r.gait_phase();
    let scalars = [
        g.e_s,
        g.e_theta,
        inp.speed,
        x[idx.v_t()],
        x[idx.v_n()],
        x[idx.v_theta()],
        g.kappa, // path_curvature
        path_curvature_ahead,
        head_rel,
        g.phi_0,
        psi.sin(),
        psi.cos(),
    ];
    // np.clip: max then min; each segment with its bounds (those of [`bounds`])
    for ((o, v), (lo, hi)) in out[..12].iter_mut().zip(scalars).zip(SCALAR_BOUNDS) {
        *o = clip(v, lo, hi);
    }
    let z = r.estimates();
    let phi = &x[idx.phi()];
    for (b, v) in [phi, z.zhat_2, z.zhat_3].into_iter().enumerate() {
        let seg = &mut out[12 + b * n..12 + (b + 1) * n];
        let m = v.len().min(n);
        for (o, &x) in seg[..m].iter_mut().zip(v) {
            *o = clip(x, -OBS_LIMIT, OBS_LIMIT);
        }
        seg[m..].fill(0.0);
    }
    let base = 12 + 3 * n;
    out[base..base + 8].copy_from_slice(&inp.params);
    out[base + 8] = clip(inp.event_rate, 0.0, 1.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_follow_the_layout() {
        let n = 9;
        assert_eq!(obs_dim(n), 48);
        assert_eq!(bounds(0, n), (-1e3, 1e3));
        assert_eq!(bounds(7, n), (0.0, 1e3));
        assert_eq!(bounds(10, n), (-1.0, 1.0));
        assert_eq!(bounds(12 + 3 * n, n), (-1.0, 1.0));
        assert_eq!(bounds(47, n), (0.0, 1.0));
        assert_eq!(finite(f64::NAN), 0.0);
        assert_eq!(finite(f64::NEG_INFINITY), -1e3);
        for (e, &b) in SCALAR_BOUNDS.iter().enumerate() {
            assert_eq!(bounds(e, n), b, "element {e}");
        }
    }

    #[test]
    fn normalised_parameters_are_recomputed_when_a_bit_changes() {
        use crate::env::actions::{test_ranges, ActionMap};
        let amap = ActionMap::new(vec![0, 5, 6], test_ranges()).unwrap();
        let fresh = |p: &[f64; 8]| -> [f32; 8] {
            std::array::from_fn(|j| clip(amap.normalise(j, p[j]), -1.0, 1.0))
        };
        let cache = std::cell::Cell::new(None);
        let mut p = [0.1, 1.0, 1.0, 1.0, 3.0, 0.5, 1e-5, 10.0];
        assert_eq!(params_normalised(&amap, &p, &cache), fresh(&p));
        assert_eq!(cache.get().map(|c| c.1), Some(fresh(&p)));
        // the same bits: the kept values
        assert_eq!(params_normalised(&amap, &p, &cache), fresh(&p));
        // one bit of a log-scaled parameter, then a value outside its range (clipped)
        p[6] = f64::from_bits(p[6].to_bits() + 1);
        assert_eq!(params_normalised(&amap, &p, &cache), fresh(&p));
        p[5] = 50.0;
        let v = params_normalised(&amap, &p, &cache);
        assert_eq!(v, fresh(&p));
        assert_eq!(v[5], 1.0);
    }

    proptest::proptest! {
        /// The one-branch clip equals clipping the finite value (`finite`, then `max`, `min`)
        /// for every bound of the layout, special values included.
        #[test]
        fn clip_equals_clipping_the_finite_value(
            v in proptest::prop_oneof![
                proptest::num::f64::ANY,
                proptest::sample::select(vec![
                    f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, 1e3, -1e3, 1.0, -1.0,
                    1e300, -1e300, f64::MIN_POSITIVE,
                ]),
            ],
            e in 0usize..48,
        ) {
            let (lo, hi) = bounds(e, 9);
            let want = finite(v).max(lo).min(hi) as f32;
            proptest::prop_assert_eq!(clip(v, lo, hi).to_bits(), want.to_bits());
        }
    }
}
