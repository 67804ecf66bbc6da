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
//!   `phi' - zhat_2` (rad/s), `d - zhat_3` (rad/s^2). 0 for the ideal observer
//!   (`observer.kind = "none"`), whose estimates are the true state the controller reads.
//! - `invalid_fraction`: share of steps with `|e^T phi|` beyond the model's valid region.
//! - `patch_share`: time share, in [0, 1], of the joint torques computed inside the joint law's
//!   singularity patch or guard, averaged over joints: per step the share of joints whose held
//!   torque came from an evaluation with the error inside it ([`crate::control::controller::Controller::guard_share`]:
//!   the proposed law's C^1 patch `|e| < upsilon`, reference 1's `|e| < e_floor` in `g'(e)`;
//!   0 for reference 2 and PD, which have none). Equal to the share of evaluations under
//!   time triggering.
//! - `head_osc_rms`: the head's oscillation about its own slow motion (the swing that head
//!   suppression, Eq. 27, exists to remove), rad: the RMS over the window of
//!   `h(t_c) - mean(h over [t_c - T/2, t_c + T/2])`, with `h` the head angle relative to the path
//!   tangent (unwrapped), `T = metrics.head_osc_window` (default one gait period at Table 4's
//!   `omega = pi/2`, 4 s: the boxcar mean over one period removes the gait's fundamental and
//!   harmonics, and any linear drift such as a steady turn) and `t_c` the window centre,
//!   `T/2` behind the newest sample ([`HeadOscillation`]). Only centres at least
//!   `metrics.head_osc_skip` after the robot's reset count (the approach phase, the initial turn
//!   from the Table 3 headings, is excluded); 0 when no centre qualifies.

use crate::error::{check_positive, check_range, Result};
use crate::guidance::path::wrap_angle;
use serde::{Deserialize, Serialize};

/// Metric definitions (config section `metrics`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricsParams {
    /// m, `|e_s|` threshold that defines the settling time. Default 0.05 m.
    pub settle_threshold: f64,
    /// s, length `T` of the centred moving mean that `head_osc_rms` removes. Default 4 s (one
    /// gait period at Table 4's `omega = pi/2`). Allowed [0.05, 60].
    pub head_osc_window: f64,
    /// s, time after the robot's reset before which no sample counts in `head_osc_rms` (the
    /// approach phase). Default 20 s. Allowed [0, 1e6].
    pub head_osc_skip: f64,
}

impl Default for MetricsParams {
    fn default() -> Self {
        Self {
            settle_threshold: 0.05,
            head_osc_window: 4.0,
            head_osc_skip: 20.0,
        }
    }
}

impl MetricsParams {
    /// `settle_threshold > 0`, `head_osc_window` in [0.05, 60] s, `head_osc_skip` in [0, 1e6] s.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_positive(&format!("{prefix}.settle_threshold"), self.settle_threshold)?;
        check_range(
            &format!("{prefix}.head_osc_window"),
            self.head_osc_window,
            0.05,
            60.0,
        )?;
        check_range(
            &format!("{prefix}.head_osc_skip"),
            self.head_osc_skip,
            0.0,
            1e6,
        )
    }
}

/// Most samples [`HeadOscillation`] keeps per robot: longer windows are sampled every
/// `stride` steps.
const HEAD_OSC_MAX_SAMPLES: usize = 1025;

/// The centred moving mean of the head angle behind `head_osc_rms` (module docs): a ring of the
/// last `m` (odd) unwrapped head angles, sampled every `stride` steps, with their running sum.
/// One per robot, restarted at the robot's reset and kept across metric windows, so windows
/// shorter than `T` (the RL decision intervals) still see a full period.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HeadOscillation {
    stride: u64,
    skip_steps: u64,
    buf: Vec<f64>,
    next: usize,
    filled: usize,
    sum: f64,
    steps: u64,
    prev: f64,
    unwrapped: f64,
}

impl HeadOscillation {
    /// The filter for window `params.head_osc_window` and skip `params.head_osc_skip` at step
    /// `dt` (s). `m = round(T / (dt stride))` rounded up to odd, at least 3, with the smallest
    /// `stride` that keeps `m <= 1025`.
    pub fn new(params: &MetricsParams, dt: f64) -> Self {
        let steps = (params.head_osc_window / dt).round().max(1.0);
        let stride = (steps / (HEAD_OSC_MAX_SAMPLES - 1) as f64).ceil().max(1.0);
        let mut m = ((steps / stride).round() as usize).max(3);
        if m.is_multiple_of(2) {
            m += 1;
        }
        let m = m.min(HEAD_OSC_MAX_SAMPLES);
        Self {
            stride: stride as u64,
            skip_steps: (params.head_osc_skip / dt).round() as u64,
            buf: vec![0.0; m],
            ..Self::default()
        }
    }

    /// Ring length `m` (samples) and sampling stride (steps).
    pub fn shape(&self) -> (usize, u64) {
        (self.buf.len(), self.stride)
    }

    /// Restart (at a robot reset).
    pub fn reset(&mut self) {
        self.buf.iter_mut().for_each(|v| *v = 0.0);
        self.next = 0;
        self.filled = 0;
        self.sum = 0.0;
        self.steps = 0;
        self.prev = 0.0;
        self.unwrapped = 0.0;
    }

    /// Add the head angle relative to the path tangent of one step (rad, wrapped); returns the
    /// deviation of the window centre from the window mean once the ring is full, the centre is
    /// at least the skip after the reset and this step is a sampled one; else `None`.
    pub fn push(&mut self, head_rel: f64) -> Option<f64> {
        if self.steps == 0 {
            self.unwrapped = head_rel;
        } else {
            self.unwrapped += wrap_angle(head_rel - self.prev);
        }
        self.prev = head_rel;
        let k = self.steps;
        self.steps += 1;
        let m = self.buf.len();
        // a power-of-two stride (the default's 4) by a mask: no integer division per step
        let stride = self.stride;
        let sampled = if stride.is_power_of_two() {
            k & (stride - 1) == 0
        } else {
            k.is_multiple_of(stride)
        };
        if m == 0 || !sampled {
            return None;
        }
        if self.filled == m {
            self.sum -= self.buf[self.next];
        } else {
            self.filled += 1;
        }
        self.buf[self.next] = self.unwrapped;
        self.sum += self.unwrapped;
        self.next += 1;
        if self.next == m {
            self.next = 0;
            // once per lap the exact sum, so rounding errors of the running sum do not build up
            self.sum = self.buf.iter().sum();
        }
        if self.filled < m {
            return None;
        }
        let half = (m - 1) / 2;
        let centre_step = k.checked_sub(half as u64 * self.stride)?;
        if centre_step < self.skip_steps {
            return None;
        }
        // (next + half) mod m with next, half < m
        let centre = match self.next + half {
            c if c >= m => c - m,
            c => c,
        };
        Some(self.buf[centre] - self.sum / m as f64)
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
    /// The observer errors' sums over the joints, `sum (obs_phi - zhat_1)^2`,
    /// `sum (obs_vphi - zhat_2)^2` and `sum (d - zhat_3)^2` (rad^2, rad^2/s^2, rad^2/s^4),
    /// where they are already known (an observer pack sums its lanes' at once, in the same
    /// order); then `zhat_*`, `obs_phi` and `obs_vphi` are not read.
    pub obs_err: Option<[f64; 3]>,
    /// Whether `|e^T phi|` was beyond the valid region.
    pub invalid: bool,
    /// Share of joints inside the joint law's singularity patch or guard at the evaluation
    /// whose torque is held over the step, in [0, 1].
    pub guard: f64,
    /// The head oscillation sample of this step ([`HeadOscillation::push`]), rad, if any.
    pub head_osc: Option<f64>,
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
    sum_osc2: f64,
    n_osc: u64,
}

/// The names of [`Metrics::values`], in order.
pub const METRIC_NAMES: [&str; 19] = [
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
    "head_osc_rms",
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

    /// [`Metrics::record`] of the same step into two windows: `s` into `a` with window time
    /// `t_a` and into `b` with `t_b` (the windows start at different times; `s.t` is not
    /// read), with one pass over the joints. Gives the same bits as two `record` calls: both
    /// windows see the same previous torque.
    pub fn record_both(a: &mut Metrics, t_a: f64, b: &mut Metrics, t_b: f64, s: &Sample<'_>) {
        let j = JointSums::new(s, &mut a.prev_u);
        b.prev_u.copy_from_slice(&a.prev_u);
        a.apply_at(s, t_a, &j);
        b.apply_at(s, t_b, &j);
    }

    fn apply(&mut self, s: &Sample<'_>, j: &JointSums) {
        self.apply_at(s, s.t, j);
    }

    /// Add one step with window time `t` (s).
    fn apply_at(&mut self, s: &Sample<'_>, t: f64, j: &JointSums) {
        // `m.max(v)` and `m.min(v)` as one comparison each: the same value while the running
        // extreme `m` is not NaN (it starts at 0 or an infinity and takes only a `v` that
        // compares), NaN samples included; for two zeros of opposite sign `m` is kept, where
        // `f64::max` and `f64::min` may return either
        let max = |m: f64, v: f64| if v > m { v } else { m };
        let min = |m: f64, v: f64| if v < m { v } else { m };
        self.n += 1;
        self.t = t;
        let ae = s.e_s.abs();
        self.sum_e2 += s.e_s * s.e_s;
        self.max_e = max(self.max_e, ae);
        if ae > self.threshold {
            self.last_exceed_t = t;
            self.exceeded_at_end = true;
            self.max_since_exceed = 0.0;
        } else {
            self.exceeded_at_end = false;
            self.max_since_exceed = max(self.max_since_exceed, ae);
        }
        self.progress += s.ds;
        self.sum_vt += s.v_t;
        self.sum_head += s.head_rel;
        self.sum_head2 += s.head_rel * s.head_rel;
        self.min_head = min(self.min_head, s.head_rel);
        self.max_head = max(self.max_head, s.head_rel);
        if self.have_prev_u {
            self.tv_u += j.tv;
        }
        self.have_prev_u = true;
        self.sum_joint_e2 += j.je;
        self.sum_u2 += j.u2;
        self.sum_obs_phi += j.o1;
        self.sum_obs_vphi += j.o2;
        self.sum_obs_d += j.o3;
        if s.invalid {
            self.invalid_steps += 1;
        }
        self.sum_guard += s.guard;
        if let Some(h) = s.head_osc {
            self.sum_osc2 += h * h;
            self.n_osc += 1;
        }
    }

    /// The window's steps and its `head_osc_rms` samples.
    pub fn head_osc_counts(&self) -> (u64, u64) {
        (self.n, self.n_osc)
    }

    /// The metrics in the order of [`METRIC_NAMES`]. All finite (zeros for an empty window): a
    /// value that overflowed (a diverged robot's astronomically large but finite estimates,
    /// squared) saturates at `f64::MAX`.
    pub fn values(&self) -> [f64; 19] {
        std::array::from_fn(|i| self.value(i))
    }

    /// Metric `i` of [`Metrics::values`] (the same bits) without the others; 0 for `i` beyond
    /// [`METRIC_NAMES`].
    #[inline]
    pub fn value(&self, i: usize) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let n = self.n as f64;
        let rms = |s: f64| (s / n).max(0.0).sqrt();
        let settled = !self.exceeded_at_end;
        let v = match i {
            0 => self.t,
            1 => rms(self.sum_e2),
            2 => self.max_e,
            3 => {
                if !settled {
                    self.t
                } else if self.last_exceed_t > 0.0 {
                    self.last_exceed_t
                } else {
                    0.0
                }
            }
            4 => f64::from(u8::from(settled)),
            5 => {
                if settled {
                    self.max_since_exceed
                } else {
                    self.max_e
                }
            }
            6 if self.t > 0.0 => self.progress / self.t,
            7 => self.sum_vt / n,
            8 => {
                let mean_head = self.sum_head / n;
                (self.sum_head2 / n - mean_head * mean_head).max(0.0).sqrt()
            }
            9 => 0.5 * (self.max_head - self.min_head),
            10 => rms(self.sum_joint_e2),
            11 => rms(self.sum_u2),
            12 => self.tv_u,
            13 => rms(self.sum_obs_phi),
            14 => rms(self.sum_obs_vphi),
            15 => rms(self.sum_obs_d),
            16 => self.invalid_steps as f64 / n,
            17 => (self.sum_guard / n).clamp(0.0, 1.0),
            18 if self.n_osc > 0 => (self.sum_osc2 / self.n_osc as f64).max(0.0).sqrt(),
            _ => 0.0,
        };
        if v.is_finite() {
            v
        } else if v < 0.0 {
            -f64::MAX
        } else {
            f64::MAX
        }
    }

    /// `(name, value)` pairs.
    pub fn named(&self) -> Vec<(&'static str, f64)> {
        METRIC_NAMES.iter().copied().zip(self.values()).collect()
    }
}

/// The joint terms of one step's sample (shared by the metric windows): the means over the
/// joints of the squared errors and torques (`je`, `u2`, `o1`-`o3`), and the sum of the torque
/// changes (`tv`). Each mean is the sum divided by the joint count, once per step.
struct JointSums {
    je: f64,
    u2: f64,
    tv: f64,
    o1: f64,
    o2: f64,
    o3: f64,
}

impl JointSums {
    /// The terms of one sample; `prev_u` (the previous step's torques) is read for the total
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
        if let Some([o1, o2, o3]) = s.obs_err {
            for i in 0..n {
                let e = phi[i] - phi_d[i];
                j.je += e * e;
                j.u2 += u[i] * u[i];
                j.tv += (u[i] - prev_u[i]).abs();
            }
            (j.o1, j.o2, j.o3) = (o1, o2, o3);
            prev_u.copy_from_slice(u);
            return j.means(n);
        }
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
        j.means(n)
    }

    /// The sums of `n` joints as means over the joints (`tv` stays a sum).
    #[inline]
    fn means(self, n: usize) -> JointSums {
        let nj = n.max(1) as f64;
        JointSums {
            je: self.je / nj,
            u2: self.u2 / nj,
            tv: self.tv,
            o1: self.o1 / nj,
            o2: self.o2 / nj,
            o3: self.o3 / nj,
        }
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
            obs_err: None,
            invalid: false,
            guard: if e_s > 0.1 { 1.0 } else { 0.5 },
            head_osc: None,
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
        assert_eq!(m.values(), [0.0; 19]);
    }

    fn osc_params(window: f64, skip: f64) -> MetricsParams {
        MetricsParams {
            head_osc_window: window,
            head_osc_skip: skip,
            ..MetricsParams::default()
        }
    }

    /// RMS of the deviations `push` returns for `h(t)` sampled at `dt` over `duration`, and
    /// their count.
    fn osc_rms(p: &MetricsParams, dt: f64, duration: f64, h: impl Fn(f64) -> f64) -> (f64, u64) {
        let mut f = HeadOscillation::new(p, dt);
        let (mut s2, mut n) = (0.0, 0u64);
        let steps = (duration / dt).round() as u64;
        for k in 0..steps {
            if let Some(d) = f.push(wrap_angle(h(k as f64 * dt))) {
                s2 += d * d;
                n += 1;
            }
        }
        ((s2 / n.max(1) as f64).sqrt(), n)
    }

    #[test]
    fn head_osc_of_a_sinusoid_on_a_turn_is_its_rms() {
        // a 4 s sinusoid of amplitude 0.1 rad riding on a linear drift and an offset: the
        // centred one-period mean removes drift and offset, leaving 0.1 / sqrt(2)
        let p = osc_params(4.0, 0.0);
        let w = std::f64::consts::TAU / 4.0;
        let (rms, n) = osc_rms(&p, 1e-3, 40.0, |t| 0.3 + 0.02 * t + 0.1 * (w * t).sin());
        assert!(n > 1000, "{n}");
        assert!((rms - 0.1 / 2f64.sqrt()).abs() < 1e-3, "{rms}");
        // the same drift alone: no oscillation
        let (rms, _) = osc_rms(&p, 1e-3, 40.0, |t| 0.3 + 0.02 * t);
        assert!(rms < 1e-9, "{rms}");
    }

    #[test]
    fn head_osc_unwraps_across_pi() {
        // an oscillation about pi (the wrapped angle jumps between +-pi) is measured as about 0
        let p = osc_params(2.0, 0.0);
        let w = std::f64::consts::TAU / 2.0;
        let pi = std::f64::consts::PI;
        let (a, _) = osc_rms(&p, 1e-2, 30.0, |t| pi + 0.05 * (w * t).sin());
        let (b, _) = osc_rms(&p, 1e-2, 30.0, |t| 0.05 * (w * t).sin());
        assert!((a - b).abs() < 1e-9, "{a} {b}");
    }

    #[test]
    fn head_osc_skips_the_approach_phase() {
        // a large initial turn (1 rad exponential decay, time constant 1 s) before 10 s, a
        // small oscillation after: with a 10 s skip only the oscillation counts
        let w = std::f64::consts::TAU / 4.0;
        let h = |t: f64| (-t).exp() + 0.01 * (w * t).sin();
        let (skipped, n_skip) = osc_rms(&osc_params(4.0, 10.0), 1e-3, 60.0, h);
        let (all, n_all) = osc_rms(&osc_params(4.0, 0.0), 1e-3, 60.0, h);
        assert!(n_skip < n_all);
        assert!((skipped - 0.01 / 2f64.sqrt()).abs() < 1e-4, "{skipped}");
        assert!(all > skipped, "{all} {skipped}");
        // nothing before the ring is full and the centre past the skip
        let mut f = HeadOscillation::new(&osc_params(4.0, 10.0), 1e-3);
        for _ in 0..12_000 {
            assert!(f.push(0.0).is_none());
        }
        assert!(f.push(0.0).is_some());
    }

    #[test]
    fn head_osc_ring_is_bounded_and_resets() {
        let mut f = HeadOscillation::new(&osc_params(60.0, 0.0), 1e-5);
        let (m, stride) = f.shape();
        assert!(m <= HEAD_OSC_MAX_SAMPLES && m % 2 == 1, "{m}");
        assert!(
            (m as f64 * stride as f64 * 1e-5 - 60.0).abs() < 0.1,
            "{m} {stride}"
        );
        let first: Vec<_> = (0..5000)
            .map(|k| f.push((f64::from(k) * 1e-3).sin()))
            .collect();
        f.reset();
        let again: Vec<_> = (0..5000)
            .map(|k| f.push((f64::from(k) * 1e-3).sin()))
            .collect();
        assert_eq!(first, again);
    }

    #[test]
    fn head_osc_params_are_validated() {
        assert!(osc_params(4.0, 20.0).validate("metrics").is_ok());
        let e = osc_params(0.01, 0.0).validate("metrics").unwrap_err();
        assert!(e.to_string().contains("metrics.head_osc_window"), "{e}");
        let e = osc_params(4.0, -1.0).validate("metrics").unwrap_err();
        assert!(e.to_string().contains("metrics.head_osc_skip"), "{e}");
    }

    #[test]
    fn head_osc_rms_accumulates_only_present_samples() {
        let mut m = Metrics::new(2, &MetricsParams::default());
        let z = [0.0; 2];
        for (k, h) in [None, Some(0.3), None, Some(-0.4)].into_iter().enumerate() {
            m.record(&Sample {
                t: k as f64,
                e_s: 0.0,
                ds: 0.0,
                v_t: 0.0,
                head_rel: 0.0,
                phi: &z,
                phi_d: &z,
                u: &z,
                v_phi: &z,
                d: &z,
                zhat_1: &z,
                zhat_2: &z,
                zhat_3: &z,
                obs_phi: &z,
                obs_vphi: &z,
                obs_err: None,
                invalid: false,
                guard: 0.0,
                head_osc: h,
            });
        }
        assert!((m.values()[18] - (0.125f64).sqrt()).abs() < 1e-12);
    }
}
