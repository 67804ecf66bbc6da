//! A time-varying ocean current (config section `current_schedule`): the current of Eq. 1's
//! kinematics (`px' = ... + U_x`, `py' = ... + U_y`; docs/model.md §1) switches to new values at
//! given times, each switch a linear ramp. Not in the paper (its current is constant); it makes
//! the conditions change within an episode, where retuning the controller online can pay.
//!
//! With `times = [t_1, ..., t_n]` and targets `(u_x[k], u_y[k])`, the current is the constant
//! `current` section's `(U_x, U_y)` before `t_1`; from `t_k` it moves linearly from the previous
//! target (the `current` section's value for `k = 1`) to target `k` over `ramp` seconds and then
//! stays there until `t_(k+1)`. Switches are at least `ramp` apart, so every ramp completes.
//! An empty schedule (the default) leaves the constant current untouched.

use crate::error::{check_range, config_err, Result};
use crate::plant::model::CurrentParams;
use serde::{Deserialize, Serialize};

/// Most switches in a schedule.
pub const MAX_SWITCHES: usize = 64;

/// Config section `current_schedule` (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct CurrentSchedule {
    /// s, switch times since the reset, strictly increasing, each in [0, 1e6], at most 64.
    /// Default empty (the constant `current`).
    pub times: Vec<f64>,
    /// m/s, target `U_x` of each switch, in [-2, 2] (one per time).
    pub u_x: Vec<f64>,
    /// m/s, target `U_y` of each switch, in [-2, 2] (one per time); `|(u_x, u_y)| <= 2`.
    pub u_y: Vec<f64>,
    /// s, duration of each switch's linear ramp, in [0, 1e3]; 0 = a step. Default 0. Switches
    /// must be at least `ramp` apart.
    pub ramp: f64,
}

impl CurrentSchedule {
    /// The rules of the field docs, with the dotted key of the first violation.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_range(&format!("{prefix}.ramp"), self.ramp, 0.0, 1e3)?;
        let n = self.times.len();
        if n > MAX_SWITCHES {
            return Err(config_err(
                format!("{prefix}.times"),
                format!("at most {MAX_SWITCHES} switches, got {n}"),
            ));
        }
        for (key, len) in [("u_x", self.u_x.len()), ("u_y", self.u_y.len())] {
            if len != n {
                return Err(config_err(
                    format!("{prefix}.{key}"),
                    format!("needs one value per switch time ({n}), got {len}"),
                ));
            }
        }
        for k in 0..n {
            check_range(&format!("{prefix}.times[{k}]"), self.times[k], 0.0, 1e6)?;
            if k > 0 && self.times[k] - self.times[k - 1] < self.ramp.max(f64::MIN_POSITIVE) {
                return Err(config_err(
                    format!("{prefix}.times[{k}]"),
                    format!(
                        "switch times must increase by at least ramp = {} s, got {} after {}",
                        self.ramp,
                        self.times[k],
                        self.times[k - 1]
                    ),
                ));
            }
            let (ux, uy) = (self.u_x[k], self.u_y[k]);
            check_range(&format!("{prefix}.u_x[{k}]"), ux, -2.0, 2.0)?;
            check_range(&format!("{prefix}.u_y[{k}]"), uy, -2.0, 2.0)?;
            if ux.hypot(uy) > 2.0 {
                return Err(config_err(
                    format!("{prefix}.u_x[{k}]"),
                    format!(
                        "current speed |(u_x, u_y)| must be in [0, 2] m/s, got {}",
                        ux.hypot(uy)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Whether the schedule has no switch (the current is then the constant `current`).
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// The current at time `t` (s since the reset), starting from `base` (module docs).
    pub fn at(&self, t: f64, base: &CurrentParams) -> CurrentParams {
        let (mut x, mut y) = (base.u_x, base.u_y);
        for k in 0..self.times.len() {
            let t_k = self.times[k];
            if t < t_k {
                break;
            }
            let w = if self.ramp > 0.0 {
                ((t - t_k) / self.ramp).min(1.0)
            } else {
                1.0
            };
            x += w * (self.u_x[k] - x);
            y += w * (self.u_y[k] - y);
        }
        CurrentParams { u_x: x, u_y: y }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sched(times: &[f64], ux: &[f64], uy: &[f64], ramp: f64) -> CurrentSchedule {
        CurrentSchedule {
            times: times.to_vec(),
            u_x: ux.to_vec(),
            u_y: uy.to_vec(),
            ramp,
        }
    }

    #[test]
    fn steps_and_ramps_follow_the_schedule() {
        let base = CurrentParams { u_x: 0.1, u_y: 0.0 };
        let s = sched(&[10.0, 20.0], &[0.0, -0.2], &[0.3, 0.0], 2.0);
        assert_eq!(s.at(0.0, &base), base);
        assert_eq!(s.at(9.999, &base), base);
        let mid = s.at(11.0, &base); // half-way from (0.1, 0) to (0, 0.3)
        assert!(
            (mid.u_x - 0.05).abs() < 1e-12 && (mid.u_y - 0.15).abs() < 1e-12,
            "{mid:?}"
        );
        let held = s.at(15.0, &base);
        assert_eq!((held.u_x, held.u_y), (0.0, 0.3));
        let last = s.at(100.0, &base);
        assert_eq!((last.u_x, last.u_y), (-0.2, 0.0));
        let step = sched(&[5.0], &[0.4], &[0.0], 0.0);
        assert_eq!(step.at(5.0, &base).u_x, 0.4);
        assert!(CurrentSchedule::default().is_empty());
        assert_eq!(CurrentSchedule::default().at(3.0, &base), base);
    }

    #[test]
    fn bad_schedules_name_their_key() {
        let cases = [
            (sched(&[1.0], &[0.1], &[], 0.0), "current_schedule.u_y"),
            (
                sched(&[2.0, 1.0], &[0.1, 0.1], &[0.0, 0.0], 0.0),
                "current_schedule.times[1]",
            ),
            (
                sched(&[1.0, 2.0], &[0.1, 0.1], &[0.0, 0.0], 5.0),
                "current_schedule.times[1]",
            ),
            (
                sched(&[-1.0], &[0.1], &[0.0], 0.0),
                "current_schedule.times[0]",
            ),
            (
                sched(&[1.0], &[3.0], &[0.0], 0.0),
                "current_schedule.u_x[0]",
            ),
            (
                sched(&[1.0], &[1.9], &[1.9], 0.0),
                "current_schedule.u_x[0]",
            ),
            (sched(&[1.0], &[0.1], &[0.0], -1.0), "current_schedule.ramp"),
        ];
        for (s, key) in cases {
            let e = s.validate("current_schedule").unwrap_err().to_string();
            assert!(e.starts_with(key), "{key}: {e}");
        }
        assert!(sched(&[1.0, 3.0], &[0.1, 0.0], &[0.0, 0.1], 2.0)
            .validate("current_schedule")
            .is_ok());
    }
}
