//! The built-in rewards and their terms (see `usr_gym.envs.rewards` for the definitions).
//!
//! - weighted: `w_p speed - w_c rmse(e_s) - w_h head_swing_rms - w_e event_rate - w_f torque^2`
//!   over the decision interval;
//! - criteria: `w_p speed / ref_speed` and, for each constrained episode metric `M`, the
//!   difference of the potential `G = phi(N (q(M) - 1))` (`q = (M / ref)^2` for rmse_e_s,
//!   the head metric and torque_rms; `M / ref` for the event rate; `phi` identity or hinge).
//!   The head metric is head_swing_rms ([`CriteriaHead::Swing`]) or head_osc_rms
//!   ([`CriteriaHead::Osc`], whose `N` counts only the share of the episode's samples that enter
//!   head_osc_rms, so the potential grows from 0 once the approach phase is over).
//!
//! Terms are summed in the fixed order progress, cross_track, head, events, effort, starting
//! from 0.0 (the Python reference's order, so the bits agree).

/// Names of the signed terms, in summation order.
pub const TERMS: [&str; 5] = ["progress", "cross_track", "head", "events", "effort"];

/// The head metric of the criteria reward.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CriteriaHead {
    /// `head_swing_rms`: the spread of the head angle over the episode, the initial turn included.
    Swing,
    /// `head_osc_rms`: the head's oscillation about its moving mean after the approach phase.
    Osc,
}

/// Which reward and its constants.
#[derive(Clone, Debug, PartialEq)]
pub enum RewardSpec {
    /// The weighted sum of interval metrics; weights in [`TERMS`] order.
    Weighted {
        /// Weights.
        weights: [f64; 5],
    },
    /// The criteria reward.
    Criteria {
        /// Weights in [`TERMS`] order.
        weights: [f64; 5],
        /// References: speed_along_path, rmse_e_s, the head metric, event_rate, torque_rms.
        reference: [f64; 5],
        /// `max(0, .)` of the potential instead of the identity.
        hinge: bool,
        /// Which head metric is constrained.
        head: CriteriaHead,
    },
}

/// Interval quantities of the weighted reward.
pub struct IntervalValues {
    /// m/s.
    pub speed: f64,
    /// m.
    pub rmse_e_s: f64,
    /// rad.
    pub head_swing_rms: f64,
    /// Events per step.
    pub event_rate: f64,
    /// N m.
    pub torque_rms: f64,
}

/// The weighted terms.
pub fn weighted_terms(w: &[f64; 5], v: &IntervalValues) -> [f64; 5] {
    [
        w[0] * v.speed,
        -w[1] * v.rmse_e_s,
        -w[2] * v.head_swing_rms,
        -w[3] * v.event_rate,
        -w[4] * v.torque_rms * v.torque_rms,
    ]
}

/// Potentials `G` of cross_track, head, events, effort for episode metrics `[rmse_e_s, head
/// metric, event_rate, torque_rms]`, each after its count `n[j]` of decisions (all the episode's
/// decisions, or their share that enters the metric).
pub fn potentials(reference: &[f64; 5], hinge: bool, n: &[f64; 4], episode: &[f64; 4]) -> [f64; 4] {
    let mut out = [0.0; 4];
    for (j, o) in out.iter_mut().enumerate() {
        let q = episode[j] / reference[j + 1];
        let squared = j != 2;
        let g = n[j] * (if squared { q * q } else { q } - 1.0);
        // np.maximum(g, 0.0): g unless g < 0 (NaN stays)
        *o = if hinge && g < 0.0 { 0.0 } else { g };
    }
    out
}

/// The criteria terms from the potentials now and before.
pub fn criteria_terms(
    w: &[f64; 5],
    reference: &[f64; 5],
    speed: f64,
    g: &[f64; 4],
    prev: &[f64; 4],
) -> [f64; 5] {
    let mut out = [w[0] * speed / reference[0], 0.0, 0.0, 0.0, 0.0];
    for j in 0..4 {
        out[j + 1] = -w[j + 1] * (g[j] - prev[j]);
    }
    out
}

/// Sum of the terms in order, from 0.0.
pub fn total(terms: &[f64; 5]) -> f64 {
    terms.iter().fold(0.0, |acc, t| acc + t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weighted_and_total() {
        let v = IntervalValues {
            speed: 0.1,
            rmse_e_s: 0.2,
            head_swing_rms: 0.3,
            event_rate: 0.5,
            torque_rms: 2.0,
        };
        let t = weighted_terms(&[10.0, 1.0, 1.0, 0.1, 0.01], &v);
        assert_eq!(t, [1.0, -0.2, -0.3, -0.05, -0.04]);
        assert!((total(&t) - 0.41).abs() < 1e-12);
        assert_eq!(total(&[-0.0; 5]).to_bits(), 0.0f64.to_bits());
    }

    #[test]
    fn criteria_telescope_and_hinge() {
        let r = [0.05, 0.1, 0.5, 0.04, 1.0];
        let g1 = potentials(&r, false, &[1.0; 4], &[0.2, 0.5, 0.02, 1.0]);
        assert_eq!(g1, [3.0, 0.0, -0.5, 0.0]);
        let h = potentials(&r, true, &[1.0; 4], &[0.2, 0.5, 0.02, 1.0]);
        assert_eq!(h, [3.0, 0.0, 0.0, 0.0]);
        let t = criteria_terms(&[1.0; 5], &r, 0.1, &g1, &[1.0, 0.0, 0.0, 0.0]);
        assert_eq!(t, [2.0, -2.0, -0.0, 0.5, -0.0]);
    }

    #[test]
    fn each_metric_has_its_own_count() {
        let r = [0.05, 0.1, 0.5, 0.04, 1.0];
        // the head metric counted over half the decisions; before it counts, its potential is 0
        let g = potentials(&r, false, &[4.0, 2.0, 4.0, 4.0], &[0.2, 1.0, 0.04, 1.0]);
        assert_eq!(g, [12.0, 6.0, 0.0, 0.0]);
        let g0 = potentials(&r, false, &[4.0, 0.0, 4.0, 4.0], &[0.2, 0.0, 0.04, 1.0]);
        assert_eq!(g0[1], 0.0);
    }
}
