//! The two metric windows of a robot (the episode window and the interval window) and their
//! event counters; the definitions of the metrics are in [`crate::sim::metrics`].

use super::Robot;
use crate::control::trigger::TriggerStats;
use crate::guidance::path::wrap_angle;
use crate::sim::metrics::{Metrics, Sample};

/// Event counts of one metric window ([`Robot::window_counts`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WindowCounts {
    /// Trigger events (Eq. 39-43).
    pub events: u64,
    /// Control-law evaluations.
    pub evaluations: u64,
    /// Integration steps.
    pub steps: u64,
    /// Smallest inter-event interval (steps); 0 when fewer than two events happened.
    pub min_interval_steps: u64,
}

impl Robot {
    /// Step 7 of [`Robot::step`]: both windows record the state at the start of the step (time
    /// `t - dt`), and the path progress advances. `obs_err`: the observer errors' sums of the
    /// step where a pack computed them ([`Sample::obs_err`]).
    #[inline]
    pub(super) fn record_step(&mut self, v_t: f64, obs_err: Option<[f64; 3]>) {
        let i = self.idx;
        let guid = &self.reference.guid;
        let mut ds = guid.s - self.book.prev_s;
        if self.path.is_closed() {
            let len = self.path.length();
            ds -= len * (ds / len).round();
        }
        self.book.prev_s = guid.s;
        self.book.progress += ds;
        let p = &self.plant;
        let head = self.model.head_angle(&p.x_prev, &mut self.scratch);
        let head_rel = wrap_angle(head - guid.gamma);
        let invalid = self.model.validity_ratio(&p.x_prev) > 1.0;
        let xp = &p.x_prev;
        let w = &mut self.windows;
        let head_osc = w.head_osc.push(head_rel);
        let sample = Sample {
            t: self.clock.t - w.metrics_t0,
            e_s: guid.e_s,
            ds,
            v_t,
            head_rel,
            phi: &xp[i.phi()],
            phi_d: &self.reference.phi_d,
            u: &p.u,
            v_phi: &xp[i.v_phi()],
            d: &p.d,
            zhat_1: self.observer.zhat_1(),
            zhat_2: self.observer.zhat_2(),
            zhat_3: self.observer.zhat_3(),
            obs_phi: &p.x[i.phi()],
            obs_vphi: &p.x[i.v_phi()],
            obs_err,
            invalid,
            guard: self.controller.guard_share(),
            head_osc,
        };
        let (t_a, t_b) = (sample.t, self.clock.t - w.interval_t0);
        Metrics::record_both(&mut w.metrics, t_a, &mut w.interval, t_b, &sample);
    }

    /// Start a new metrics window (also clears the trigger's event statistics).
    pub fn clear_metrics(&mut self) {
        let w = &mut self.windows;
        w.metrics.clear();
        w.metrics_t0 = self.clock.t;
        self.trigger.reset_stats();
        w.evaluations = 0;
    }

    /// Start a new interval window (the second metrics window; the episode window is kept).
    pub fn clear_interval_metrics(&mut self) {
        let w = &mut self.windows;
        w.interval.clear();
        w.interval_t0 = self.clock.t;
        w.interval_events0 = w.events_total;
    }

    /// Metrics of the current window.
    pub fn metrics(&self) -> &Metrics {
        &self.windows.metrics
    }

    /// The share, in [0, 1], of the current window's steps that enter its `head_osc_rms`: its
    /// samples (one every sampling stride of [`HeadOscillation`]) times the stride over the
    /// window's steps; 0 before the first centre past the approach phase.
    ///
    /// [`HeadOscillation`]: crate::sim::metrics::HeadOscillation
    pub fn head_osc_share(&self) -> f64 {
        let (n, n_osc) = self.windows.metrics.head_osc_counts();
        if n == 0 {
            return 0.0;
        }
        let stride = self.windows.head_osc.shape().1;
        ((n_osc * stride) as f64 / n as f64).clamp(0.0, 1.0)
    }

    /// Metrics of the current interval window ([`Robot::clear_interval_metrics`]).
    pub fn interval_metrics(&self) -> &Metrics {
        &self.windows.interval
    }

    /// The event counts of the episode window, or of the interval window when `interval` (its
    /// minimum interval is the episode window's: the trigger keeps one).
    pub fn window_counts(&self, interval: bool) -> WindowCounts {
        let st = self.trigger.stats();
        let min = if st.min_interval_steps == u64::MAX {
            0
        } else {
            st.min_interval_steps
        };
        let w = &self.windows;
        if interval {
            let ev = w.events_total - w.interval_events0;
            WindowCounts {
                events: ev,
                evaluations: ev,
                steps: w.interval.samples(),
                min_interval_steps: min,
            }
        } else {
            WindowCounts {
                events: st.events,
                evaluations: w.evaluations,
                steps: st.steps,
                min_interval_steps: min,
            }
        }
    }

    /// Events since the last reset.
    pub fn events_total(&self) -> u64 {
        self.windows.events_total
    }

    /// Trigger statistics of the current window.
    pub fn trigger_stats(&self) -> TriggerStats {
        self.trigger.stats()
    }

    /// Control-law evaluations in the current window.
    pub fn evaluations(&self) -> u64 {
        self.windows.evaluations
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::robot;
    use crate::sim::config::Config;

    #[test]
    fn the_windows_count_their_own_steps_and_events() {
        let mut r = robot(Config::default());
        r.step_n(400);
        r.clear_interval_metrics();
        r.step_n(100);
        let episode = r.window_counts(false);
        let interval = r.window_counts(true);
        assert_eq!(episode.steps, 500);
        assert_eq!(interval.steps, 100);
        assert_eq!(r.metrics().samples(), 500);
        assert!(interval.events <= episode.events && episode.events == r.events_total());
        assert_eq!(episode.evaluations, r.evaluations());
        r.clear_metrics();
        r.step_n(10);
        assert_eq!(r.window_counts(false).steps, 10);
        assert_eq!(r.window_counts(true).steps, 110);
        assert_eq!(r.metrics().samples(), 10);
    }
}
