//! Per-env episode bookkeeping: counters, the previous interval's values, termination and
//! truncation, the event rate, and the autoreset modes.

/// What happens when an episode ends (Gymnasium's `AutoresetMode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Autoreset {
    /// The next step resets the env, ignores its action, returns its reset observation with
    /// reward 0 and both flags false.
    NextStep,
    /// The env is reset inside the step that ended the episode; the final observation is kept.
    SameStep,
    /// Nothing is reset automatically.
    Disabled,
}

/// Episode limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Truncation at this simulated time, s.
    pub max_episode_time: f64,
    /// Termination when `|e_s|` exceeded this in the interval, m (`inf`: never).
    pub max_cross_track: f64,
    /// Truncation after this many decisions (`u64::MAX`: never).
    pub max_episode_steps: u64,
}

/// One env's episode state.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Episode {
    /// Commanded parameters ([`crate::env::actions::PARAMS`] order).
    pub params: [f64; 8],
    /// The path is open (its end counts as success).
    pub open: bool,
    /// Events at the end of the previous interval.
    pub prev_events: u64,
    /// Time at the end of the previous interval, s.
    pub prev_t: f64,
    /// Speed along the path over the last interval, m/s.
    pub speed: f64,
    /// Events per step over the last interval.
    pub event_rate: f64,
    /// Return so far.
    pub ret: f64,
    /// Decisions so far.
    pub len: u64,
    /// Criteria potentials after the previous decision.
    pub crit_prev: [f64; 4],
    /// The episode ended in the last step (NEXT_STEP: reset on the next one).
    pub pending_reset: bool,
    /// The observation's normalised parameters and the bits of the `params` they are of
    /// ([`crate::env::observation::params_normalised`]): recomputed only when `params` change.
    #[serde(skip)]
    pub params_obs: std::cell::Cell<Option<([u64; 8], [f32; 8])>>,
}

impl Episode {
    /// The state at the start of an episode with parameters `params`.
    pub fn start(params: [f64; 8], open: bool) -> Episode {
        Episode {
            params,
            open,
            ..Episode::default()
        }
    }
}

/// Events per integration step between two readings (`steps = rint((t - t0) / dt)`), in [0, 1].
pub fn event_rate(events: u64, prev_events: u64, t: f64, prev_t: f64, dt: f64) -> f64 {
    let steps = ((t - prev_t) / dt).round_ties_even();
    let r = if steps > 0.0 {
        (events as i64 - prev_events as i64) as f64 / steps.max(1.0)
    } else {
        0.0
    };
    r.clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_rate_counts_per_step() {
        assert_eq!(event_rate(10, 0, 0.5, 0.0, 1e-3), 0.02);
        assert_eq!(event_rate(3, 3, 0.5, 0.5, 1e-3), 0.0);
        assert_eq!(event_rate(5, 0, 0.002, 0.0, 1e-3), 1.0);
    }
}
