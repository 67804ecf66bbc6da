//! Per-robot metrics accumulated over a window (from a reset or a [`Metrics::clear`]).
//!
//! Definitions (also in `docs/model.md`, "Metrics"):
//! - `rmse_e_s` / `max_e_s`: RMS and maximum of the cross-track error (22) over the window, m.
//! - `settling_time`: the time from the window start after which `|e_s|` stays at or below
//!   `settle_threshold` until the end of the window, s. If `|e_s|` is above the threshold at the
//!   window's last sample, `settled = 0` and `settling_time` is the window length.
//! - `max_steady_e_s`: the maximum `|e_s|` after the settling time (the paper's "max
//!   steady-state error", Table 5), m.
//! - `speed_along_path`: progress of the nearest path point per unit time, m/s; `mean_v_t`: the
//!   mean tangential body velocity (Table 6's "velocity"), m/s.
//! - `head_swing_rms` / `head_swing_amp`: standard deviation and half peak-to-peak of the head
//!   link's angle relative to the path tangent, `wrap(theta_N - gamma)`, rad.
//! - `joint_rmse`: RMS of `phi - phi_d` over joints and samples, rad.
//! - `torque_rms`: RMS joint torque, N·m; `torque_tv`: total variation `sum |u_k - u_(k-1)|`
//!   over joints and steps, N·m.
//! - `obs_err_phi`, `obs_err_vphi`, `obs_err_d`: RMS observer errors `phi - zhat_1` (rad),
//!   (estimates and true state both at the end of each step; `d` is the disturbance of the step)
//!   `phi' - zhat_2` (rad/s), `d - zhat_3` (rad/s^2).
//! - `invalid_fraction`: share of steps with `|e^T phi|` beyond the model's valid region.
//! - `patch_share`: time share, in [0, 1], of the joint torques computed inside the joint law's
//!   singularity patch or guard, averaged over joints: per step the share of joints whose held
//!   torque came from an evaluation with the error inside it ([`crate::control::controller::Controller::guard_share`]:
//!   the proposed law's C^1 patch `|e| < upsilon`, reference 1's `|e| < e_floor` in `g'(e)`;
//!   0 for reference 2 and PD, which have none). Equal to the share of evaluations under
//!   time triggering.

use crate::error::{check_positive, Result};
use serde::{Deserialize, Serialize};

/// Metric definitions (config section `metrics`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricsParams {
    /// m, `|e_s|` threshold that defines the settling time. Default 0.05 m.
    pub settle_threshold: f64,
}

impl Default for MetricsParams {
    fn default() -> Self {
        Self {
            settle_threshold: 0.05,
        }
    }
}

impl MetricsParams {
    /// `settle_threshold > 0`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}.settle_threshold"), self.settle_threshold)
    }
}

/// One step's values, as the robot hands them to [`Metrics::record`].
#[derive(Clone, Copy, Debug)]
pub struct Sample<'a> {
    /// Time since the window start, s (after the step).
    pub t: f64,
    /// Cross-track error, m.
    pub e_s: f64,
    /// Path progress since the previous sample, m (wrap-corrected on closed paths).
    pub ds: f64,
    /// Tangential velocity, m/s.
    pub v_t: f64,
    /// Head link angle relative to the path tangent, rad.
    pub head_rel: f64,
    /// Joint angles, reference, torques, true rate, true disturbance and the estimates.
    pub phi: &'a [f64],
    pub phi_d: &'a [f64],
    pub u: &'a [f64],
    pub v_phi: &'a [f64],
    pub d: &'a [f64],
    pub zhat_1: &'a [f64],
    pub zhat_2: &'a [f64],
    pub zhat_3: &'a [f64],
    /// True joint angles and rates at the time of the estimates (the end of the step), for the
    /// observer errors.
    pub obs_phi: &'a [f64],
    pub obs_vphi: &'a [f64],
    /// Whether `|e^T phi|` was beyond the valid region.
    pub invalid: bool,
    /// Share of joints inside the joint law's singularity patch or guard at the evaluation
    /// whose torque is held over the step, in [0, 1].
    pub guard: f64,
}

/// Running sums for one robot.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    threshold: f64,
    n: u64,
    t: f64,
    sum_e2: f64,
    max_e: f64,
    last_exceed_t: f64,
    exceeded_at_end: bool,
    max_since_exceed: f64,
    progress: f64,
    sum_vt: f64,
    sum_head: f64,
    sum_head2: f64,
    min_head: f64,
    max_head: f64,
    sum_joint_e2: f64,
    sum_u2: f64,
    tv_u: f64,
    prev_u: Vec<f64>,
    have_prev_u: bool,
    sum_obs_phi: f64,
    sum_obs_vphi: f64,
    sum_obs_d: f64,
    invalid_steps: u64,
    sum_guard: f64,
}

/// The names of [`Metrics::values`], in order.
pub const METRIC_NAMES: [&str; 18] = [
    "duration",
    "rmse_e_s",
    "max_e_s",
    "settling_time",
    "settled",
    "max_steady_e_s",
    "speed_along_path",
    "mean_v_t",
    "head_swing_rms",
    "head_swing_amp",
    "joint_rmse",
    "torque_rms",
    "torque_tv",
    "obs_err_phi",
    "obs_err_vphi",
    "obs_err_d",
    "invalid_fraction",
    "patch_share",
];

impl Metrics {
    /// A cleared accumulator for `n` joints.
    pub fn new(n: usize, params: &MetricsParams) -> Self {
        let mut m = Self {
            threshold: params.settle_threshold,
            prev_u: vec![0.0; n],
            ..Self::default()
        };
        m.clear();
        m
    }

    /// Start a new window.
    pub fn clear(&mut self) {
        let threshold = self.threshold;
        let prev = std::mem::take(&mut self.prev_u);
        *self = Self {
            threshold,
            prev_u: prev,
            min_head: f64::INFINITY,
            max_head: f64::NEG_INFINITY,
            ..Self::default()
        };
    }

    /// Number of samples in the window.
    pub fn samples(&self) -> u64 {
        self.n
    }

    /// Add one step.
    pub fn record(&mut self, s: &Sample<'_>) {
        let j = JointSums::new(s, &mut self.prev_u);
        self.apply(s, &j);
    }

    /// [`Metrics::record`] of the same step into two windows (`sa` into `a`, `sb` into `b`: the
    /// samples differ only in their window time `t`), with one pass over the joints. Gives the
    /// same bits as two `record` calls: both windows see the same previous torque.
    pub fn record_both(a: &mut Metrics, sa: &Sample<'_>, b: &mut Metrics, sb: &Sample<'_>) {
        let j = JointSums::new(sa, &mut a.prev_u);
        b.prev_u.copy_from_slice(&a.prev_u);
        a.apply(sa, &j);
        b.apply(sb, &j);
    }

    fn apply(&mut self, s: &Sample<'_>, j: &JointSums) {
        self.n += 1;
        self.t = s.t;
        let ae = s.e_s.abs();
        self.sum_e2 += s.e_s * s.e_s;
        self.max_e = self.max_e.max(ae);
        if ae > self.threshold {
            self.last_exceed_t = s.t;
            self.exceeded_at_end = true;
            self.max_since_exceed = 0.0;
        } else {
            self.exceeded_at_end = false;
            self.max_since_exceed = self.max_since_exceed.max(ae);
        }
        self.progress += s.ds;
        self.sum_vt += s.v_t;
        self.sum_head += s.head_rel;
        self.sum_head2 += s.head_rel * s.head_rel;
        self.min_head = self.min_head.min(s.head_rel);
        self.max_head = self.max_head.max(s.head_rel);
        if self.have_prev_u {
            self.tv_u += j.tv;
        }
        self.have_prev_u = true;
        let nj = s.phi.len().max(1) as f64;
        self.sum_joint_e2 += j.je / nj;
        self.sum_u2 += j.u2 / nj;
        self.sum_obs_phi += j.o1 / nj;
        self.sum_obs_vphi += j.o2 / nj;
        self.sum_obs_d += j.o3 / nj;
        if s.invalid {
            self.invalid_steps += 1;
        }
        self.sum_guard += s.guard;
    }

    /// The metrics in the order of [`METRIC_NAMES`]. All finite (zeros for an empty window): a
    /// value that overflowed (a diverged robot's astronomically large but finite estimates,
    /// squared) saturates at `f64::MAX`.
    pub fn values(&self) -> [f64; 18] {
        if self.n == 0 {
            return [0.0; 18];
        }
        let n = self.n as f64;
        let rms = |s: f64| (s / n).max(0.0).sqrt();
        let mean_head = self.sum_head / n;
        let var_head = (self.sum_head2 / n - mean_head * mean_head).max(0.0);
        let settled = !self.exceeded_at_end;
        let settling = if settled {
            if self.last_exceed_t > 0.0 {
                self.last_exceed_t
            } else {
                0.0
            }
        } else {
            self.t
        };
        let speed = if self.t > 0.0 {
            self.progress / self.t
        } else {
            0.0
        };
        [
            self.t,
            rms(self.sum_e2),
            self.max_e,
            settling,
            if settled { 1.0 } else { 0.0 },
            if settled {
                self.max_since_exceed
            } else {
                self.max_e
            },
            speed,
            self.sum_vt / n,
            var_head.sqrt(),
            0.5 * (self.max_head - self.min_head),
            rms(self.sum_joint_e2),
            rms(self.sum_u2),
            self.tv_u,
            rms(self.sum_obs_phi),
            rms(self.sum_obs_vphi),
            rms(self.sum_obs_d),
            self.invalid_steps as f64 / n,
            (self.sum_guard / n).clamp(0.0, 1.0),
        ]
        .map(|v| {
            if v.is_finite() {
                v
            } else if v < 0.0 {
                -f64::MAX
            } else {
                f64::MAX
            }
        })
    }

    /// `(name, value)` pairs.
    pub fn named(&self) -> Vec<(&'static str, f64)> {
        METRIC_NAMES.iter().copied().zip(self.values()).collect()
    }
}

/// The per-joint sums of one step's sample (shared by the metric windows).
struct JointSums {
    je: f64,
    u2: f64,
    tv: f64,
    o1: f64,
    o2: f64,
    o3: f64,
}

impl JointSums {
    /// Sums over the joints; `prev_u` (the previous step's torques) is read for the total
    /// variation and then set to this step's torques.
    #[inline]
    #[allow(clippy::needless_range_loop)] // eight slices indexed together
    fn new(s: &Sample<'_>, prev_u: &mut [f64]) -> JointSums {
        let mut j = JointSums {
            je: 0.0,
            u2: 0.0,
            tv: 0.0,
            o1: 0.0,
            o2: 0.0,
            o3: 0.0,
        };
        // every slice cut to the joint count: no bounds checks in the loop
        let n = s.phi.len();
        let (phi, phi_d, u, prev_u) = (&s.phi[..n], &s.phi_d[..n], &s.u[..n], &mut prev_u[..n]);
        let (obs_phi, obs_vphi, d) = (&s.obs_phi[..n], &s.obs_vphi[..n], &s.d[..n]);
        let (z1, z2, z3) = (&s.zhat_1[..n], &s.zhat_2[..n], &s.zhat_3[..n]);
        for i in 0..n {
            let e = phi[i] - phi_d[i];
            j.je += e * e;
            j.u2 += u[i] * u[i];
            j.tv += (u[i] - prev_u[i]).abs();
            let a = obs_phi[i] - z1[i];
            let b = obs_vphi[i] - z2[i];
            let c = d[i] - z3[i];
            j.o1 += a * a;
            j.o2 += b * b;
            j.o3 += c * c;
        }
        prev_u.copy_from_slice(u);
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(m: &mut Metrics, t: f64, e_s: f64, u: f64) {
        let z = [0.0; 2];
        let uu = [u, u];
        m.record(&Sample {
            t,
            e_s,
            ds: 0.1,
            v_t: 0.2,
            head_rel: e_s,
            phi: &z,
            phi_d: &z,
            u: &uu,
            v_phi: &z,
            d: &z,
            zhat_1: &z,
            zhat_2: &z,
            zhat_3: &z,
            obs_phi: &z,
            obs_vphi: &z,
            invalid: false,
            guard: if e_s > 0.1 { 1.0 } else { 0.5 },
        });
    }

    #[test]
    fn settling_time_is_last_exceedance() {
        let mut m = Metrics::new(2, &MetricsParams::default());
        // error 0.3 until t = 2, then 0.01
        for k in 1..=100 {
            let t = f64::from(k) * 0.1;
            rec(&mut m, t, if t <= 2.0 { 0.3 } else { 0.01 }, 0.0);
        }
        let v = m.values();
        assert!((v[3] - 2.0).abs() < 1e-9, "settling {}", v[3]);
        assert_eq!(v[4], 1.0);
        assert!((v[5] - 0.01).abs() < 1e-12);
        assert!((v[2] - 0.3).abs() < 1e-12);
        assert!((v[6] - 1.0).abs() < 1e-9, "speed {}", v[6]);
        assert!((v[7] - 0.2).abs() < 1e-12);
    }

    #[test]
    fn unsettled_window_reports_its_length() {
        let mut m = Metrics::new(2, &MetricsParams::default());
        for k in 1..=10 {
            rec(&mut m, f64::from(k), 1.0, 0.0);
        }
        let v = m.values();
        assert_eq!(v[4], 0.0);
        assert_eq!(v[3], 10.0);
        assert_eq!(v[17], 1.0); // guard share 1 in every sample
    }

    #[test]
    fn torque_rms_and_total_variation() {
        let mut m = Metrics::new(2, &MetricsParams::default());
        rec(&mut m, 1.0, 0.0, 1.0);
        rec(&mut m, 2.0, 0.0, -1.0);
        let v = m.values();
        assert!((v[11] - 1.0).abs() < 1e-12);
        assert!((v[12] - 4.0).abs() < 1e-12); // two joints, each |(-1) - 1| = 2
        assert_eq!(v[17], 0.5); // guard share 0.5 in both samples
        m.clear();
        assert_eq!(m.values(), [0.0; 18]);
    }
}
