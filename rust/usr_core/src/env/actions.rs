//! The action map: normalised actions in `[-1, 1]` to controller parameters and back.
//!
//! Each of the eight action parameters ([`PARAMS`]) has a physical range `[lo, hi]` and a scale:
//! `linear` maps `a` affinely onto `[lo, hi]`, `log` affinely onto `[ln lo, ln hi]` and then
//! exponentiates. The formulas are evaluated in the same order as `usr_gym.envs.actions`
//! (so both give the same bits): `t = t_lo + ((a + 1) * 0.5) * (t_hi - t_lo)`, the ends exactly.

use crate::control::gait::{GaitParams, SuppressionParams};
use crate::control::trigger::TriggerParams;
use crate::error::{Error, Result};
use crate::sim::robot::{ParamChange, Robot};

/// The eight action parameters in canonical order (the observation's order too): config key.
pub const PARAMS: [&str; 8] = [
    "gait.alpha",
    "gait.omega",
    "gait.beta",
    "suppression.varsigma",
    "suppression.kappa",
    "trigger.eps",
    "trigger.sigma_0",
    "trigger.k_1",
];

/// Range and scale of one parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamRange {
    /// Lower end (physical unit of the parameter).
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Log scale (`lo > 0`) instead of linear.
    pub log: bool,
}

/// The mapping for one action mode: the controlled columns and all eight ranges.
#[derive(Clone, Debug)]
pub struct ActionMap {
    /// Index into [`PARAMS`] of each action element, in action order.
    pub columns: Vec<usize>,
    ranges: [ParamRange; 8],
    t_lo: [f64; 8],
    t_hi: [f64; 8],
}

impl ActionMap {
    /// Validate and build; `ranges` covers all eight parameters in [`PARAMS`] order.
    pub fn new(columns: Vec<usize>, ranges: [ParamRange; 8]) -> Result<ActionMap> {
        if columns.is_empty() {
            return Err(Error::Invalid("action map: no controlled parameter".into()));
        }
        for (j, &c) in columns.iter().enumerate() {
            if c >= PARAMS.len() || columns[..j].contains(&c) {
                return Err(Error::Invalid(format!(
                    "action map: column {c} is out of range [0, 8) or repeated"
                )));
            }
        }
        let mut t_lo = [0.0; 8];
        let mut t_hi = [0.0; 8];
        for (j, r) in ranges.iter().enumerate() {
            if !(r.lo.is_finite() && r.hi.is_finite() && r.lo < r.hi) || (r.log && r.lo <= 0.0) {
                return Err(Error::Invalid(format!(
                    "action map: range of {} must be finite with lo < hi (lo > 0 when log), got ({}, {})",
                    PARAMS[j], r.lo, r.hi
                )));
            }
            (t_lo[j], t_hi[j]) = if r.log {
                (r.lo.ln(), r.hi.ln())
            } else {
                (r.lo, r.hi)
            };
        }
        Ok(ActionMap {
            columns,
            ranges,
            t_lo,
            t_hi,
        })
    }

    /// Number of action elements.
    pub fn dim(&self) -> usize {
        self.columns.len()
    }

    /// The physical value of parameter `j` for the normalised `a` (clipped to `[-1, 1]`).
    pub fn to_physical(&self, j: usize, a: f64) -> f64 {
        let a = a.clamp(-1.0, 1.0);
        let r = self.ranges[j];
        if a <= -1.0 {
            return r.lo;
        }
        if a >= 1.0 {
            return r.hi;
        }
        let t = self.t_lo[j] + (a + 1.0) * 0.5 * (self.t_hi[j] - self.t_lo[j]);
        if r.log {
            t.exp()
        } else {
            t
        }
    }

    /// The normalised value in `[-1, 1]` of parameter `j` at physical value `p` (saturating).
    pub fn normalise(&self, j: usize, p: f64) -> f64 {
        let t = if self.ranges[j].log {
            p.max(1e-300).ln()
        } else {
            p
        };
        let a = 2.0 * (t - self.t_lo[j]) / (self.t_hi[j] - self.t_lo[j]) - 1.0;
        a.clamp(-1.0, 1.0)
    }
}

impl ActionMap {
    /// Whether `v` lies in the range of parameter `j` (whose ends [`ActionMap::check_ends`]
    /// validated, so `v` is a value the core accepts: every constraint on these keys is an
    /// interval).
    pub fn in_range(&self, j: usize, v: f64) -> bool {
        let r = self.ranges[j];
        v >= r.lo && v <= r.hi
    }

    /// Both ends of every controlled parameter's range must be values the core accepts in
    /// configuration `cfg` (so that no action fails mid-episode).
    pub fn check_ends(&self, cfg: &crate::sim::config::Config) -> Result<()> {
        for &c in &self.columns {
            let r = self.ranges[c];
            for end in [r.lo, r.hi] {
                let mut g = cfg.gait.clone();
                let mut s = cfg.suppression.clone();
                let mut t = cfg.trigger.clone();
                set_field(&mut g, &mut s, &mut t, c, end);
                let res = match c {
                    0..=2 => g.validate("gait"),
                    3 | 4 => s.validate("suppression"),
                    _ => t.validate("trigger"),
                };
                res.map_err(|e| {
                    Error::Invalid(format!(
                        "action range of {} = ({}, {}) goes beyond the values the core accepts: {e}",
                        PARAMS[c], r.lo, r.hi
                    ))
                })?;
            }
        }
        Ok(())
    }
}

fn set_field(
    g: &mut GaitParams,
    s: &mut SuppressionParams,
    t: &mut TriggerParams,
    c: usize,
    v: f64,
) {
    match c {
        0 => g.alpha = v,
        1 => g.omega = v,
        2 => g.beta = v,
        3 => s.varsigma = v,
        4 => s.kappa = v,
        5 => t.eps = v,
        6 => t.sigma_0 = v,
        _ => t.k_1 = v,
    }
}

/// The current values of the eight parameters of robot `r`, [`PARAMS`] order.
pub fn read_params(r: &Robot) -> [f64; 8] {
    let (g, s) = r.gait_params();
    let t = r.trigger_params();
    [
        g.alpha, g.omega, g.beta, s.varsigma, s.kappa, t.eps, t.sigma_0, t.k_1,
    ]
}

/// The parameter changes that set the `columns` of robot `r` to `values` (the sections
/// touched, each once, so that applying them equals setting the keys one by one). A section
/// whose controlled values all equal the robot's current ones (bit for bit) is left out:
/// setting a parameter to its own value changes nothing (the gait's smoothing moves nothing
/// towards an unchanged target and recomputes the same coefficients; the trigger copies its
/// parameters). Each touched section is validated unless every value lies in `amap`'s
/// (construction-checked) ranges.
pub fn prepare(r: &Robot, amap: &ActionMap, values: &[f64; 8]) -> Result<[Option<ParamChange>; 3]> {
    let (g0, s0) = r.gait_params();
    let t0 = r.trigger_params();
    let (mut g, mut s, mut t): (
        Option<GaitParams>,
        Option<SuppressionParams>,
        Option<TriggerParams>,
    ) = (None, None, None);
    let current = read_params(r);
    let mut checked = true;
    for &c in &amap.columns {
        let v = values[c];
        if !v.is_finite() {
            return Err(crate::error::config_err(
                PARAMS[c],
                format!("must be a finite number, got {v}"),
            ));
        }
        if v.to_bits() == current[c].to_bits() {
            // the robot's own (valid) value: nothing to set
            continue;
        }
        checked &= amap.in_range(c, v);
        match c {
            0 => g.get_or_insert_with(|| g0.clone()).alpha = v,
            1 => g.get_or_insert_with(|| g0.clone()).omega = v,
            2 => g.get_or_insert_with(|| g0.clone()).beta = v,
            3 => s.get_or_insert_with(|| s0.clone()).varsigma = v,
            4 => s.get_or_insert_with(|| s0.clone()).kappa = v,
            5 => t.get_or_insert_with(|| t0.clone()).eps = v,
            6 => t.get_or_insert_with(|| t0.clone()).sigma_0 = v,
            _ => t.get_or_insert_with(|| t0.clone()).k_1 = v,
        }
    }
    if !checked {
        if let Some(p) = &g {
            p.validate("gait")?;
        }
        if let Some(p) = &s {
            p.validate("suppression")?;
        }
        if let Some(p) = &t {
            p.validate("trigger")?;
        }
    }
    Ok([
        g.map(ParamChange::Gait),
        s.map(ParamChange::Suppression),
        t.map(ParamChange::Trigger),
    ])
}

/// Apply changes from [`prepare`].
pub fn apply(r: &mut Robot, changes: [Option<ParamChange>; 3]) {
    match changes {
        [Some(ParamChange::Gait(g)), Some(ParamChange::Suppression(s)), t] => {
            r.set_gait_params(&g, &s);
            if let Some(t) = t {
                r.apply_param(t);
            }
        }
        other => {
            for c in other.into_iter().flatten() {
                r.apply_param(c);
            }
        }
    }
}

/// The ranges of the eight parameters the env tests use (those of the default env; 5 and 6
/// log-scaled).
#[cfg(test)]
pub(crate) fn test_ranges() -> [ParamRange; 8] {
    let lin = |lo, hi| ParamRange { lo, hi, log: false };
    let log = |lo, hi| ParamRange { lo, hi, log: true };
    [
        lin(0.02, 0.15),
        lin(0.5, 3.0),
        lin(0.6, 1.6),
        lin(0.1, 5.0),
        lin(0.0, 6.0),
        log(0.05, 5.0),
        log(1e-6, 1e-4),
        lin(0.0, 30.0),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> ActionMap {
        ActionMap::new(vec![0, 5], test_ranges()).unwrap()
    }

    #[test]
    fn ends_are_exact_and_clipped() {
        let m = map();
        assert_eq!(m.to_physical(5, -1.0), 0.05);
        assert_eq!(m.to_physical(5, 7.0), 5.0);
        assert_eq!(m.to_physical(0, -3.0), 0.02);
        assert!((m.to_physical(5, 0.0) - 0.5).abs() < 1e-12);
        assert_eq!(m.normalise(0, 1.0), 1.0);
        assert_eq!(m.normalise(6, 0.0), -1.0);
    }

    proptest::proptest! {
        #[test]
        fn normalise_inverts_to_physical(a in -1.0f64..1.0, j in 0usize..8) {
            let m = map();
            let back = m.normalise(j, m.to_physical(j, a));
            proptest::prop_assert!((back - a).abs() < 1e-9);
        }
    }

    fn robot() -> Robot {
        use crate::guidance::path::Path;
        use crate::sim::config::Config;
        use std::sync::Arc;
        let mut cfg = Config::default();
        // a gait still smoothing towards its targets: the case where a skipped set would show
        cfg.gait.smoothing_tau = 0.5;
        let path = Arc::new(Path::new(&cfg.path).unwrap());
        Robot::new(Arc::new(cfg), path, 3, 0).unwrap()
    }

    /// A section left out by [`prepare`] (its values the robot's own) changes nothing: a robot
    /// whose every section is set to its own values at every step, another whose unchanged
    /// sections are skipped, the same bits, while a changed section still applies.
    #[test]
    fn unchanged_sections_are_left_out_with_the_same_bits() {
        let m = ActionMap::new(vec![0, 1, 2, 3, 4, 5, 6, 7], map().ranges).unwrap();
        let (mut set, mut skipped) = (robot(), robot());
        let mut values = read_params(&set);
        // one change first (alpha, inside its range): the gait smooths towards it
        values[0] = 0.1;
        for step in 0..400 {
            let ch = prepare(&skipped, &m, &values).unwrap();
            if step > 0 {
                assert!(ch.iter().all(Option::is_none), "step {step}: {ch:?}");
            } else {
                assert!(matches!(ch, [Some(ParamChange::Gait(_)), None, None]));
            }
            apply(&mut skipped, ch);
            let (g, s) = set.gait_params();
            let all = [
                Some(ParamChange::Gait(GaitParams {
                    alpha: values[0],
                    ..g.clone()
                })),
                Some(ParamChange::Suppression(s.clone())),
                Some(ParamChange::Trigger(set.trigger_params().clone())),
            ];
            apply(&mut set, all);
            set.step();
            skipped.step();
        }
        let bits = |r: &Robot| r.state().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&set), bits(&skipped));
        assert_eq!(set.torques(), skipped.torques());
        let m = |r: &Robot| r.metrics().values().map(f64::to_bits);
        assert_eq!(m(&set), m(&skipped));
        assert_eq!(read_params(&skipped)[0], 0.1);
    }

    #[test]
    fn bad_maps_are_rejected() {
        let r = ParamRange {
            lo: 0.0,
            hi: 1.0,
            log: false,
        };
        assert!(ActionMap::new(vec![], [r; 8]).is_err());
        assert!(ActionMap::new(vec![1, 1], [r; 8]).is_err());
        assert!(ActionMap::new(vec![9], [r; 8]).is_err());
        let mut rs = [r; 8];
        rs[5].log = true;
        assert!(ActionMap::new(vec![0], rs).is_err());
    }
}
