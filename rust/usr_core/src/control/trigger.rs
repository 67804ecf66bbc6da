//! Event triggering (Eq. 39-43): time-triggered, static and dynamic event rules.
//!
//! The sensor checks a rule once per simulation step. On an *event* it transmits the current
//! measurement `y(t)` (joint angles, rad), which becomes the held value `y(t_k)`; the observer's
//! correction and the control law use it (how the observer uses it between events:
//! [`ObserverUpdate`]).
//!
//! ```text
//! e_m(t)   = y(t_k) - y(t),  t in [t_k, t_(k+1))                                  (39)
//! sigma(t) = sigma_0 + sigma_1 exp(-lambda_e t)                                    (42)
//! time:     an event every step
//! static:   event when ||e_m||^2 >= eps sigma(t)
//! dynamic:  event when ||e_m||^2 >= eps sigma(t) + k_1 eta(t)                      (41)
//! eta'    = -gamma eta + mu_2 eps sigma(t) - mu_1 ||e_m||^2   (43), eta_sign = "girard"
//! eta'    = -gamma eta + mu_1 ||e_m||^2 - mu_2 eps sigma(t)   (43), eta_sign = "literal"
//!           eta(0) = eta_0 >= 0, eta kept >= 0
//! ```
//!
//! **(reconstruction)** The signs of (43) are lost in the paper's text, which prints
//! `eta' = gamma eta + mu_1 e(t)^2 mu_2 sigma(t)`. Two readings ([`EtaSign`]):
//! - `girard` (default): Girard's dynamic triggering (IEEE TAC 2015). `eta` banks the slack
//!   between the threshold and the measurement error, so the dynamic rule fires less often than
//!   the static rule with the same `sigma` (what Table 7 shows).
//! - `literal`: the printed `+ mu_1 e(t)^2` kept and the lost sign before `mu_2 sigma(t)` read
//!   as `-` (the extraction keeps "+" and drops "-"). `eta` grows with the measurement error,
//!   which raises the threshold of (41) during fast joint motion (Section 3.4's "relax the
//!   triggering condition during highly dynamic responses"), and decays towards 0 when the
//!   error is small.
//!
//! The paper's text has `mu_2 sigma(t)` without `eps`; in both readings the factor `eps` is kept
//! so that the slack term has the same scale as the static threshold (with `eps` fixed this only
//! rescales `mu_2`). `eta` is clamped at 0 after every Euler step in both readings, so `k_1 eta`
//! in (41) only ever raises the static threshold (unclamped, the literal reading drives `eta`
//! towards `-mu_2 eps sigma / gamma` while the error is small, and (41) would then fall below
//! the static threshold, to an event every step once `k_1 mu_2 >= gamma`).
//!
//! **Order of operations in [`Trigger::check`]** (one call per simulation step, at time `t`):
//! 1. `e_m = y(t_k) - y(t)` with the held value from before this step; `E = ||e_m||^2` is stored
//!    ([`Trigger::last_error_sq`]).
//! 2. The rule is evaluated with `sigma(t)` and the current `eta(t)`. The first check after
//!    [`Trigger::reset`] is always an event; so is a check at which `max_interval` has passed.
//! 3. On an event the held value becomes `y(t)`, so `e_m(t+) = 0`.
//! 4. `eta` advances over `dt` by explicit Euler of (43) in the configured reading with
//!    `sigma(t)` and the *post-event* error
//!    (`0` on an event step, `E` otherwise: on `[t, t + dt)` the held value is what was just
//!    decided), then is clamped at `>= 0`.
//!
//! `eta` is advanced for every kind (it is used only by the dynamic rule), so switching the kind
//! with [`Trigger::set_params`] continues from a meaningful `eta`.

use crate::error::{config_err, Error, Range, Result};
use serde::{Deserialize, Serialize};

/// Which event rule decides when the measurement is transmitted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TriggerKind {
    /// Time-triggered: an event every simulation step (the periodic baseline of Table 7).
    Time,
    /// Static event rule: `||e_m||^2 >= eps sigma(t)`.
    Static,
    /// Dynamic event rule (41) with the internal variable `eta` of (43) (the paper's choice).
    #[default]
    Dynamic,
}

/// The sign reading of Eq. 43 (config key `trigger.eta_sign`); see the module docs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EtaSign {
    /// `eta' = -gamma eta + mu_2 eps sigma(t) - mu_1 ||e_m||^2` (Girard 2015). Default.
    #[default]
    Girard,
    /// `eta' = -gamma eta + mu_1 ||e_m||^2 - mu_2 eps sigma(t)` (the printed `+ mu_1 e^2`).
    Literal,
}

/// How the observer (Eq. 19 or 18) uses the transmitted measurement between events (config
/// key `trigger.observer_update`). Consumed by the robot step, not by [`Trigger`]. Both readings
/// are the same bits under time triggering (an event every step).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObserverUpdate {
    /// The observer is integrated every step with the last transmitted measurement `y(t_k)`
    /// in place of `y(t)` (zero-order hold of the measurement). Default.
    #[default]
    Zoh,
    /// The correction terms are driven by `zhat_1 - w`, where the output prediction `w` is reset
    /// to the measurement at each event and follows the model's `w' = zhat_2` in between
    /// ([`crate::control::observer::Observer::step_output_predictor`]).
    OutputPredictor,
}

/// Parameters of the trigger (config section `trigger`).
///
/// The paper gives no numeric values. The defaults are chosen (docs/model.md §7) so that on
/// the steady gait `phi_j = 0.06 sin(pi/2 t + j pi/3)`, 9 joints, `dt = 1 ms`, the static rule
/// fires about every 11 ms (8.9 % of steps) and the dynamic rule about every 21.5 ms (4.6 %),
/// close to Table 7's event shares (11.7 % and 4.7 %).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TriggerParams {
    /// Which rule is used.
    pub kind: TriggerKind,
    /// `eps > 0`, the trigger gain of (41) (dimensionless).
    pub eps: f64,
    /// `sigma_0` (rad^2), the static part of the threshold function (42); `> 0` for the static
    /// and dynamic rules (`>= 0` allowed for the time-triggered kind, where it is unused).
    pub sigma_0: f64,
    /// `sigma_1 >= 0` (rad^2), the initial extra of `sigma(t)` (42), decaying with `lambda_e`.
    pub sigma_1: f64,
    /// `lambda_e >= 0` (1/s), the decay rate of `sigma(t)` (42).
    pub lambda_e: f64,
    /// `k_1 >= 0` (dimensionless), the weight of `eta` in (41); `k_1 = 0` makes the dynamic rule
    /// the static one.
    pub k_1: f64,
    /// `gamma > 0` (1/s), the decay rate of `eta` in (43).
    pub gamma: f64,
    /// `mu_1 > 0` (1/s), the weight of `||e_m||^2` in (43) (`-` in the `girard` reading, `+` in
    /// the `literal` one).
    pub mu_1: f64,
    /// `mu_2 > 0` (1/s), the weight of `eps sigma(t)` in (43) (`+` in the `girard` reading, `-`
    /// in the `literal` one).
    pub mu_2: f64,
    /// The sign reading of (43). Default `girard`.
    pub eta_sign: EtaSign,
    /// `eta_0 >= 0` (rad^2), the value of `eta` after a reset.
    pub eta_0: f64,
    /// `max_interval >= 0` (s): a safety heartbeat; an event is forced at the first check at which
    /// at least this long has passed since the last event. `0` = no heartbeat (default; the
    /// paper has none).
    pub max_interval: f64,
    /// How the observer runs between events (used by the robot step).
    pub observer_update: ObserverUpdate,
}

impl Default for TriggerParams {
    fn default() -> Self {
        Self {
            kind: TriggerKind::Dynamic,
            eps: 0.5,
            sigma_0: 8e-6,
            sigma_1: 8e-6,
            lambda_e: 0.5,
            k_1: 10.0,
            gamma: 10.0,
            mu_1: 5.0,
            mu_2: 10.0,
            eta_sign: EtaSign::Girard,
            eta_0: 1e-6,
            max_interval: 0.0,
            observer_update: ObserverUpdate::Zoh,
        }
    }
}

impl TriggerParams {
    /// Allowed `eps`.
    pub const EPS_RANGE: Range = Range::POSITIVE;
    /// Allowed `sigma_0`, rad^2, for the static and dynamic rules (the time-triggered kind also
    /// accepts 0: [`TriggerParams::check_sigma_0`]).
    pub const SIGMA_0_RANGE: Range = Range::POSITIVE;
    /// Allowed `sigma_1`, rad^2.
    pub const SIGMA_1_RANGE: Range = Range::NON_NEGATIVE;
    /// Allowed `lambda_e`, 1/s.
    pub const LAMBDA_E_RANGE: Range = Range::NON_NEGATIVE;
    /// Allowed `k_1`.
    pub const K_1_RANGE: Range = Range::NON_NEGATIVE;
    /// Allowed `gamma`, 1/s.
    pub const GAMMA_RANGE: Range = Range::POSITIVE;
    /// Allowed `mu_1`, 1/s.
    pub const MU_1_RANGE: Range = Range::POSITIVE;
    /// Allowed `mu_2`, 1/s.
    pub const MU_2_RANGE: Range = Range::POSITIVE;
    /// Allowed `eta_0`, rad^2.
    pub const ETA_0_RANGE: Range = Range::NON_NEGATIVE;
    /// Allowed `max_interval`, s.
    pub const MAX_INTERVAL_RANGE: Range = Range::NON_NEGATIVE;

    /// Check every field; errors name `prefix.field` and the allowed range. All fields are
    /// checked whatever the kind, so that the kind can be switched at run time.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |name: &str| {
            if prefix.is_empty() {
                name.to_string()
            } else {
                format!("{prefix}.{name}")
            }
        };
        Self::EPS_RANGE.check(&f("eps"), self.eps)?;
        Self::check_sigma_0(&f("sigma_0"), self.kind, self.sigma_0)?;
        Self::SIGMA_1_RANGE.check(&f("sigma_1"), self.sigma_1)?;
        Self::LAMBDA_E_RANGE.check(&f("lambda_e"), self.lambda_e)?;
        Self::K_1_RANGE.check(&f("k_1"), self.k_1)?;
        Self::GAMMA_RANGE.check(&f("gamma"), self.gamma)?;
        Self::MU_1_RANGE.check(&f("mu_1"), self.mu_1)?;
        Self::MU_2_RANGE.check(&f("mu_2"), self.mu_2)?;
        Self::ETA_0_RANGE.check(&f("eta_0"), self.eta_0)?;
        Self::MAX_INTERVAL_RANGE.check(&f("max_interval"), self.max_interval)?;
        Ok(())
    }

    /// Check `sigma_0` (named `field`) for the rule `kind`: [`TriggerParams::SIGMA_0_RANGE`]
    /// (`> 0`) for the static and dynamic rules, `>= 0` for the time-triggered kind (where it is
    /// unused).
    pub fn check_sigma_0(field: &str, kind: TriggerKind, sigma_0: f64) -> Result<()> {
        if kind == TriggerKind::Time {
            Range::NON_NEGATIVE.check(field, sigma_0)
        } else if Self::SIGMA_0_RANGE.contains(sigma_0) {
            Ok(())
        } else {
            Err(config_err(
                field,
                format!(
                    "must be a finite number {} for the static and dynamic rules, got {sigma_0}",
                    Self::SIGMA_0_RANGE
                ),
            ))
        }
    }

    /// `sigma(t) = sigma_0 + sigma_1 exp(-lambda_e t)` (42), rad^2.
    #[inline]
    pub fn sigma(&self, t: f64) -> f64 {
        self.sigma_0 + self.sigma_1 * (-self.lambda_e * t).exp()
    }
}

/// Event counters over a metrics window (since [`Trigger::reset`] or [`Trigger::reset_stats`]).
/// Intervals are counted in steps (checks) between consecutive events; an interval is recorded in
/// the window in which it ends (the first event after `reset_stats` records the interval from the
/// last event before it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TriggerStats {
    /// Checks (simulation steps) in the window.
    pub steps: u64,
    /// Events in the window (including the first, unconditional event after a reset).
    pub events: u64,
    /// Smallest inter-event interval (steps); `u64::MAX` when no interval was recorded
    /// (after a reset: fewer than 2 events).
    pub min_interval_steps: u64,
    /// Largest inter-event interval (steps); 0 when none was recorded.
    pub max_interval_steps: u64,
    /// Sum of the recorded inter-event intervals (steps), for the mean.
    pub sum_interval_steps: u64,
    /// Absolute index (0-based, counted from the last [`Trigger::reset`], not cleared by
    /// `reset_stats`) of the step of the most recent event.
    pub last_event_step: u64,
    /// Number of recorded intervals (the divisor of the mean).
    pub intervals: u64,
    /// Events forced by `max_interval` (the rule alone would not have fired).
    pub forced_events: u64,
}

impl Default for TriggerStats {
    /// Empty window: all counts 0, `min_interval_steps = u64::MAX`.
    fn default() -> Self {
        Self {
            steps: 0,
            events: 0,
            min_interval_steps: u64::MAX,
            max_interval_steps: 0,
            sum_interval_steps: 0,
            last_event_step: 0,
            intervals: 0,
            forced_events: 0,
        }
    }
}

impl TriggerStats {
    /// Mean inter-event interval in steps, `None` when no interval was recorded.
    pub fn mean_interval_steps(&self) -> Option<f64> {
        if self.intervals == 0 {
            None
        } else {
            Some(self.sum_interval_steps as f64 / self.intervals as f64)
        }
    }

    /// Events per check (1 for the time-triggered kind), `0` for an empty window.
    pub fn event_ratio(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.events as f64 / self.steps as f64
        }
    }
}

/// A full snapshot of a [`Trigger`]'s mutable state (not its parameters), for save/restore.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TriggerState {
    /// `eta` (rad^2).
    pub eta: f64,
    /// The held (last transmitted) measurement `y(t_k)` (rad), length n.
    pub held: Vec<f64>,
    /// `||e_m||^2` at the last check (rad^2).
    pub last_error_sq: f64,
    /// Time of the last event (s).
    pub t_last_event: f64,
    /// Whether the next check is the unconditional first check after a reset.
    pub fresh: bool,
    /// Checks since the last reset.
    pub abs_step: u64,
    /// Window counters.
    pub stats: TriggerStats,
}

/// The event trigger of one robot: held measurement, `eta`, and counters. See the module docs.
#[derive(Clone, Debug)]
pub struct Trigger {
    params: TriggerParams,
    held: Vec<f64>,
    eta: f64,
    last_error_sq: f64,
    t_last_event: f64,
    fresh: bool,
    abs_step: u64,
    stats: TriggerStats,
    /// The `exp` of (42) by the fused kernel on the FMA paths
    /// ([`crate::plant::fastmath::fused::exp`], within 1 ulp of libm), else libm.
    #[cfg_attr(not(x86_simd), allow(dead_code))] // a build without FMA paths never reads it
    fast_math: bool,
}

/// Relative tolerance on the `max_interval` comparison, against accumulated rounding of `t`.
const HEARTBEAT_TOL: f64 = 1e-9;

impl Trigger {
    /// A trigger for `n` measured joints (n >= 1), in the reset state.
    pub fn new(n: usize, params: &TriggerParams) -> Result<Trigger> {
        if n == 0 {
            return Err(Error::Invalid(
                "trigger: the measurement needs at least one joint (n >= 1)".into(),
            ));
        }
        params.validate("trigger")?;
        let mut tr = Trigger {
            params: params.clone(),
            held: vec![0.0; n],
            eta: params.eta_0,
            last_error_sq: 0.0,
            t_last_event: 0.0,
            fresh: true,
            abs_step: 0,
            stats: TriggerStats::default(),
            fast_math: false,
        };
        tr.reset();
        Ok(tr)
    }

    /// The same trigger with `fast_math` set (default off: libm's `exp` in (42)).
    #[must_use]
    pub fn with_fast_math(mut self, on: bool) -> Self {
        self.fast_math = on;
        self
    }

    /// Number of measured joints.
    pub fn n(&self) -> usize {
        self.held.len()
    }

    /// Counters to 0, `eta = eta_0`, held value 0, last event time 0. The first check after a
    /// reset is always an event.
    pub fn reset(&mut self) {
        self.held.fill(0.0);
        self.eta = self.params.eta_0;
        self.last_error_sq = 0.0;
        self.t_last_event = 0.0;
        self.fresh = true;
        self.abs_step = 0;
        self.stats = TriggerStats::default();
    }

    /// Replace the parameters between steps (RL agents do this). Keeps `eta`, the held value
    /// and the counters; a new `eta_0` takes effect at the next reset.
    pub fn set_params(&mut self, params: &TriggerParams) -> Result<()> {
        params.validate("trigger")?;
        self.params.clone_from(params);
        Ok(())
    }

    /// [`Trigger::set_params`] for parameters already validated (a robot's run-time change,
    /// checked against the parameter table by `Robot::prepare_typed`).
    pub(crate) fn set_validated_params(&mut self, params: &TriggerParams) {
        debug_assert!(params.validate("trigger").is_ok(), "{params:?}");
        self.params.clone_from(params);
    }

    /// The current parameters.
    pub fn params(&self) -> &TriggerParams {
        &self.params
    }

    /// One check per simulation step with the current measurement `y` (rad, length n) at time
    /// `t` (s) and step `dt` (s). Returns `true` on an event, in which case `y` becomes the
    /// transmitted value. Advances `eta` over `dt` (explicit Euler of (43) in the configured
    /// [`EtaSign`] reading, clamped `>= 0`).
    /// Order of operations: module docs. No allocation.
    pub fn check(&mut self, y: &[f64], t: f64, dt: f64) -> bool {
        assert_eq!(y.len(), self.held.len(), "trigger: measurement length");
        debug_assert!(dt >= 0.0 && dt.is_finite(), "trigger: dt = {dt}");
        let p = &self.params;

        // 1. measurement error (39) against the held value
        let err_sq: f64 = self
            .held
            .iter()
            .zip(y)
            .map(|(h, v)| (h - v) * (h - v))
            .sum();
        self.last_error_sq = err_sq;

        // 2. the rule
        let sigma = self.sigma(t);
        let rule = match p.kind {
            TriggerKind::Time => true,
            TriggerKind::Static => err_sq >= p.eps * sigma,
            TriggerKind::Dynamic => err_sq >= p.eps * sigma + p.k_1 * self.eta,
        };
        let forced = !self.fresh
            && !rule
            && p.max_interval > 0.0
            && t - self.t_last_event >= p.max_interval * (1.0 - HEARTBEAT_TOL);
        let event = self.fresh || rule || forced;

        // 3. transmit
        let step = self.abs_step;
        if event {
            self.held.copy_from_slice(y);
            if !self.fresh {
                let iv = step - self.stats.last_event_step;
                let s = &mut self.stats;
                s.intervals += 1;
                s.sum_interval_steps += iv;
                s.min_interval_steps = s.min_interval_steps.min(iv);
                s.max_interval_steps = s.max_interval_steps.max(iv);
            }
            self.stats.events += 1;
            if forced {
                self.stats.forced_events += 1;
            }
            self.stats.last_event_step = step;
            self.t_last_event = t;
            self.fresh = false;
        }

        // 4. eta over [t, t + dt) with the post-event error (43)
        let e_post = if event { 0.0 } else { err_sq };
        let deta = match p.eta_sign {
            EtaSign::Girard => -p.gamma * self.eta + p.mu_2 * p.eps * sigma - p.mu_1 * e_post,
            EtaSign::Literal => -p.gamma * self.eta + p.mu_1 * e_post - p.mu_2 * p.eps * sigma,
        };
        self.eta = (self.eta + dt * deta).max(0.0);

        self.stats.steps += 1;
        self.abs_step += 1;
        event
    }

    /// The last transmitted measurement `y(t_k)` (rad); zeros before the first check.
    pub fn transmitted(&self) -> &[f64] {
        &self.held
    }

    /// The dynamic variable `eta` (rad^2).
    pub fn eta(&self) -> f64 {
        self.eta
    }

    /// `sigma(t)` (42), rad^2: [`TriggerParams::sigma`], with the fused `exp` where
    /// `fast_math` is set on an FMA path (the value the rule compares with).
    #[inline]
    pub fn sigma(&self, t: f64) -> f64 {
        #[cfg(x86_simd)]
        if self.fast_math && crate::plant::dispatch::active().fma() {
            let p = &self.params;
            // SAFETY: a thread runs an FMA path only where the CPU has AVX2 and FMA
            let e = unsafe { crate::plant::fastmath::fused::exp_fma(-p.lambda_e * t) };
            return p.sigma_0 + p.sigma_1 * e;
        }
        self.params.sigma(t)
    }

    /// The current event threshold on `||e_m||^2` (rad^2) at time `t`: `0` for the time kind,
    /// `eps sigma(t)` for static, `eps sigma(t) + k_1 eta` for dynamic.
    pub fn threshold(&self, t: f64) -> f64 {
        let p = &self.params;
        match p.kind {
            TriggerKind::Time => 0.0,
            TriggerKind::Static => p.eps * self.sigma(t),
            TriggerKind::Dynamic => p.eps * self.sigma(t) + p.k_1 * self.eta,
        }
    }

    /// `||e_m||^2` (rad^2) at the last check, before that check's event (if any) reset it.
    pub fn last_error_sq(&self) -> f64 {
        self.last_error_sq
    }

    /// Time (s) of the last event (0 before the first).
    pub fn t_last_event(&self) -> f64 {
        self.t_last_event
    }

    /// Checks since the last event (0 right after an event step; equals the checks since reset
    /// before the first event).
    pub fn steps_since_event(&self) -> u64 {
        if self.fresh {
            self.abs_step
        } else {
            self.abs_step - 1 - self.stats.last_event_step
        }
    }

    /// The counters of the current metrics window.
    pub fn stats(&self) -> TriggerStats {
        self.stats
    }

    /// Start a new metrics window: counts to 0; the held value, `eta` and the time of the last
    /// event are kept (the next interval is measured from the last event before the window).
    pub fn reset_stats(&mut self) {
        let last = self.stats.last_event_step;
        self.stats = TriggerStats {
            last_event_step: last,
            ..TriggerStats::default()
        };
    }

    /// Snapshot of the mutable state (allocates the held vector; not for per-step use).
    pub fn state(&self) -> TriggerState {
        TriggerState {
            eta: self.eta,
            held: self.held.clone(),
            last_error_sq: self.last_error_sq,
            t_last_event: self.t_last_event,
            fresh: self.fresh,
            abs_step: self.abs_step,
            stats: self.stats,
        }
    }

    /// Restore a snapshot taken with [`Trigger::state`] (no allocation). Errors if the held
    /// vector has the wrong length or `eta` is negative or not finite.
    pub fn set_state(&mut self, s: &TriggerState) -> Result<()> {
        if s.held.len() != self.held.len() {
            return Err(Error::Invalid(format!(
                "trigger state: held has length {}, expected {}",
                s.held.len(),
                self.held.len()
            )));
        }
        if !(s.eta.is_finite() && s.eta >= 0.0) {
            return Err(Error::Invalid(format!(
                "trigger state: eta must be finite and >= 0, got {}",
                s.eta
            )));
        }
        self.eta = s.eta;
        self.held.copy_from_slice(&s.held);
        self.last_error_sq = s.last_error_sq;
        self.t_last_event = s.t_last_event;
        self.fresh = s.fresh;
        self.abs_step = s.abs_step;
        self.stats = s.stats;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn params(kind: TriggerKind) -> TriggerParams {
        TriggerParams {
            kind,
            ..TriggerParams::default()
        }
    }

    /// A synthetic gait, `0.06 sin(pi/2 t + j pi/3)` (Eq. 2's form), model numbering j = 1..=9.
    fn gait(t: f64, y: &mut [f64]) {
        for (i, v) in y.iter_mut().enumerate() {
            let j = (i + 1) as f64;
            *v = 0.06 * (PI / 2.0 * t + j * PI / 3.0).sin();
        }
    }

    fn run_gait(p: &TriggerParams, secs: f64) -> TriggerStats {
        let dt = 1e-3;
        let mut tr = Trigger::new(9, p).unwrap();
        let mut y = [0.0; 9];
        let steps = (secs / dt).round() as u64;
        for k in 0..steps {
            let t = k as f64 * dt;
            gait(t, &mut y);
            tr.check(&y, t, dt);
            assert!(tr.eta() >= 0.0);
        }
        tr.stats()
    }

    #[test]
    fn time_triggers_every_step() {
        let mut tr = Trigger::new(3, &params(TriggerKind::Time)).unwrap();
        let mut y = [0.0; 3];
        for k in 0..100 {
            let t = f64::from(k) * 1e-3;
            y.fill(0.01 * (t * 3.0).sin()); // includes repeated values, e_m = 0
            assert!(tr.check(&y, t, 1e-3), "step {k}");
            assert_eq!(tr.transmitted(), &y);
        }
        let s = tr.stats();
        assert_eq!((s.steps, s.events, s.intervals), (100, 100, 99));
        assert_eq!((s.min_interval_steps, s.max_interval_steps), (1, 1));
        assert_eq!(s.sum_interval_steps, 99);
        assert_eq!(s.last_event_step, 99);
    }

    #[test]
    fn static_fires_exactly_at_threshold() {
        let p = TriggerParams {
            kind: TriggerKind::Static,
            eps: 1.0,
            sigma_0: 1.0,
            sigma_1: 0.0,
            ..TriggerParams::default()
        };
        let mut tr = Trigger::new(1, &p).unwrap();
        // first check: always an event, even with e_m = 0 against the zero-initialised hold
        assert!(tr.check(&[0.0], 0.0, 0.01));
        assert_eq!(tr.stats().min_interval_steps, u64::MAX);
        assert!(!tr.check(&[0.9], 0.01, 0.01)); // 0.81 < 1
        assert_eq!(tr.last_error_sq(), 0.81);
        assert_eq!(tr.transmitted(), &[0.0]);
        assert!(tr.check(&[-1.0], 0.02, 0.01)); // 1 >= 1: the boundary fires
        assert_eq!(tr.last_error_sq(), 1.0);
        assert_eq!(tr.transmitted(), &[-1.0]);
        assert!(!tr.check(&[-0.5], 0.03, 0.01)); // 0.25
        assert!(!tr.check(&[-0.0001], 0.04, 0.01)); // 0.9998
        assert!(tr.check(&[0.5], 0.05, 0.01)); // 2.25
        let s = tr.stats();
        assert_eq!((s.steps, s.events, s.intervals), (6, 3, 2));
        assert_eq!((s.min_interval_steps, s.max_interval_steps), (2, 3));
        assert_eq!(s.last_event_step, 5);
        assert_eq!(s.mean_interval_steps(), Some(2.5));
    }

    #[test]
    fn static_threshold_follows_sigma_of_t() {
        // sigma(t) = 1 + 3 exp(-t): eps sigma(0) = 4, eps sigma(10) ~ 1.0001
        let p = TriggerParams {
            kind: TriggerKind::Static,
            eps: 1.0,
            sigma_0: 1.0,
            sigma_1: 3.0,
            lambda_e: 1.0,
            ..TriggerParams::default()
        };
        let mut tr = Trigger::new(2, &p).unwrap();
        assert!((tr.sigma(0.0) - 4.0).abs() < 1e-15);
        assert!(tr.check(&[0.0, 0.0], 0.0, 0.1));
        assert!(!tr.check(&[1.0, 1.0], 0.0, 0.1)); // 2 < 4
        assert!(tr.check(&[1.0, 1.0], 10.0, 0.1)); // 2 >= 1.0001
    }

    #[test]
    fn dynamic_rule_and_eta_euler_by_hand() {
        let p = TriggerParams {
            kind: TriggerKind::Dynamic,
            eps: 1.0,
            sigma_0: 1.0,
            sigma_1: 0.0,
            k_1: 1.0,
            gamma: 2.0,
            mu_1: 1.0,
            mu_2: 1.0,
            eta_0: 0.5,
            ..TriggerParams::default()
        };
        let dt = 0.1;
        let mut tr = Trigger::new(1, &p).unwrap();
        assert_eq!(tr.eta(), 0.5);
        // event at the first check; eta integrates with e_m(t+) = 0
        assert!(tr.check(&[0.0], 0.0, dt));
        let eta1 = 0.5 + dt * (-2.0 * 0.5 + 1.0);
        assert!((tr.eta() - eta1).abs() < 1e-15);
        assert!((tr.threshold(0.1) - (1.0 + eta1)).abs() < 1e-15);
        // e^2 = 1.21 >= static threshold 1, but < 1 + eta1 = 1.5: no dynamic event
        assert!(!tr.check(&[1.1], 0.1, dt));
        let eta2 = eta1 + dt * (-2.0 * eta1 + 1.0 - 1.21);
        assert!((tr.eta() - eta2).abs() < 1e-15);
        // e^2 = 1.3225 < 1 + eta2 = 1.379: still none
        assert!(!tr.check(&[1.15], 0.2, dt));
        let eta3 = eta2 + dt * (-2.0 * eta2 + 1.0 - 1.15 * 1.15);
        assert!((tr.eta() - eta3).abs() < 1e-15);
        // e^2 = 1.69 >= 1 + eta3 ~ 1.271: event
        assert!(tr.check(&[1.3], 0.3, dt));
        let eta4 = eta3 + dt * (-2.0 * eta3 + 1.0);
        assert!((tr.eta() - eta4).abs() < 1e-15);
        assert_eq!(tr.last_error_sq(), 1.3 * 1.3);
        assert_eq!(tr.transmitted(), &[1.3]);
        let s = tr.stats();
        assert_eq!(
            (s.events, s.min_interval_steps, s.last_event_step),
            (2, 3, 3)
        );
    }

    #[test]
    fn eta_is_clamped_at_zero() {
        let p = TriggerParams {
            kind: TriggerKind::Dynamic,
            eps: 1.0,
            sigma_0: 1.0,
            sigma_1: 0.0,
            k_1: 1.0,
            gamma: 1.0,
            mu_1: 100.0,
            mu_2: 1.0,
            eta_0: 0.0,
            ..TriggerParams::default()
        };
        let mut tr = Trigger::new(1, &p).unwrap();
        tr.check(&[0.0], 0.0, 0.1);
        // e^2 = 0.81 just under the threshold; mu_1 e^2 dominates -> eta would go negative
        tr.check(&[0.9], 0.1, 0.1);
        assert_eq!(tr.eta(), 0.0);
    }

    #[test]
    fn literal_eta_euler_by_hand() {
        let p = TriggerParams {
            kind: TriggerKind::Dynamic,
            eta_sign: EtaSign::Literal,
            eps: 1.0,
            sigma_0: 1.0,
            sigma_1: 0.0,
            k_1: 1.0,
            gamma: 2.0,
            mu_1: 3.0,
            mu_2: 0.5,
            eta_0: 0.5,
            ..TriggerParams::default()
        };
        let dt = 0.1;
        let mut tr = Trigger::new(1, &p).unwrap();
        // event: e_m(t+) = 0, eta' = -gamma eta - mu_2 eps sigma
        assert!(tr.check(&[0.0], 0.0, dt));
        let eta1 = 0.5 + dt * (-2.0 * 0.5 - 0.5);
        assert!((tr.eta() - eta1).abs() < 1e-15);
        // e^2 = 1.21 < 1 + eta1 = 1.35: no event; the error raises eta (the printed + mu_1 e^2)
        assert!(!tr.check(&[1.1], 0.1, dt));
        let eta2 = eta1 + dt * (-2.0 * eta1 + 3.0 * 1.21 - 0.5);
        assert!((tr.eta() - eta2).abs() < 1e-15);
        assert!(eta2 > eta1);
        // the same error fires the Girard reading's rule, whose eta the error lowers
        let mut g = Trigger::new(
            1,
            &TriggerParams {
                eta_sign: EtaSign::Girard,
                ..p.clone()
            },
        )
        .unwrap();
        g.check(&[0.0], 0.0, dt);
        g.check(&[1.1], 0.1, dt);
        assert!(g.eta() < tr.eta());
        // small errors drive the literal eta down to the clamp
        let mut tr = Trigger::new(1, &p).unwrap();
        for k in 0..50 {
            tr.check(&[0.0], f64::from(k) * dt, dt);
        }
        assert_eq!(tr.eta(), 0.0);
    }

    /// The two readings of (43) on the 20 s gait (docs/model.md §7): Girard's halves the static
    /// events; the literal one equals the static rule with the default gains (its `eta` stays
    /// at the clamp), halves them only with `mu_1 > 3 mu_2` and `k_1 mu_1 < 3 gamma`, and past
    /// that the threshold grows with the error and transmissions almost stop.
    #[test]
    fn eta_sign_readings_order_dynamic_against_static_on_the_gait() {
        let stat = run_gait(&params(TriggerKind::Static), 20.0);
        let girard = run_gait(&params(TriggerKind::Dynamic), 20.0);
        let lit = |mu_1: f64, mu_2: f64, k_1: f64| {
            run_gait(
                &TriggerParams {
                    kind: TriggerKind::Dynamic,
                    eta_sign: EtaSign::Literal,
                    mu_1,
                    mu_2,
                    k_1,
                    ..TriggerParams::default()
                },
                20.0,
            )
        };
        let d = TriggerParams::default();
        let lit_default = lit(d.mu_1, d.mu_2, d.k_1);
        assert_eq!(stat.events, 1780);
        assert!(
            2 * girard.events < stat.events + stat.events / 5,
            "{girard:?}"
        );
        // default gains: literal dynamic == static, exactly
        assert_eq!(lit_default.events, stat.events);
        assert_eq!(lit_default.sum_interval_steps, stat.sum_interval_steps);
        assert_ne!(lit_default.events, girard.events);
        // measured 848 (static 1780, Girard 928)
        let tuned = lit(23.25, 1.0, 1.0);
        assert!((780..920).contains(&tuned.events), "{tuned:?}");
        // measured 46: the threshold runs away with the error
        let runaway = lit(28.0, 1.0, 1.0);
        assert!(runaway.events < 100, "{runaway:?}");
        assert!(runaway.max_interval_steps > 60, "{runaway:?}");
        // measured 1 (the first event only): k_1 mu_1 >= 3 gamma
        let stalled = lit(20.0, d.mu_2, d.k_1);
        assert!(stalled.events <= 2, "{stalled:?}");
    }

    #[test]
    fn gait_counts_are_ordered_time_static_dynamic() {
        let t = run_gait(&params(TriggerKind::Time), 20.0);
        let s = run_gait(&params(TriggerKind::Static), 20.0);
        let d = run_gait(&params(TriggerKind::Dynamic), 20.0);
        assert_eq!(t.events, 20_000);
        assert!(
            t.events > s.events && s.events > d.events,
            "{t:?} {s:?} {d:?}"
        );
        // clearly ordered: the documented values (docs/model.md §7) within a margin
        assert!((1500..2100).contains(&s.events), "static {s:?}");
        assert!((750..1100).contains(&d.events), "dynamic {d:?}");
        assert!(2 * d.events < s.events + s.events / 5, "{s:?} {d:?}");
        for st in [t, s, d] {
            assert!(st.min_interval_steps >= 1);
            assert_eq!(st.intervals, st.events - 1);
            assert_eq!(st.forced_events, 0);
        }
        // sensible inter-event intervals for a 4 s gait period
        assert!(
            s.min_interval_steps >= 5 && s.max_interval_steps <= 50,
            "{s:?}"
        );
        assert!(
            d.min_interval_steps >= 5 && d.max_interval_steps <= 50,
            "{d:?}"
        );
    }

    #[test]
    fn heartbeat_forces_events() {
        let p = TriggerParams {
            kind: TriggerKind::Static,
            max_interval: 0.05,
            ..TriggerParams::default()
        };
        let mut tr = Trigger::new(2, &p).unwrap();
        let y = [0.1, -0.2];
        let dt = 1e-3;
        let mut events = 0;
        for k in 0..1000 {
            if tr.check(&y, f64::from(k) * dt, dt) {
                events += 1;
            }
        }
        // constant signal: only the first event and then one every 50 steps
        let s = tr.stats();
        assert_eq!(events, 20);
        assert_eq!((s.events, s.forced_events), (20, 19));
        assert_eq!((s.min_interval_steps, s.max_interval_steps), (50, 50));
        // without the heartbeat: only the first event
        let mut tr = Trigger::new(2, &params(TriggerKind::Static)).unwrap();
        for k in 0..1000 {
            tr.check(&y, f64::from(k) * dt, dt);
        }
        assert_eq!(tr.stats().events, 1);
    }

    #[test]
    fn set_params_changes_behaviour_without_resetting() {
        let loose = TriggerParams {
            kind: TriggerKind::Static,
            eps: 1.0,
            sigma_0: 1.0,
            sigma_1: 0.0,
            ..TriggerParams::default()
        };
        let mut tr = Trigger::new(1, &loose).unwrap();
        assert!(tr.check(&[0.0], 0.0, 0.01));
        assert!(!tr.check(&[0.5], 0.01, 0.01));
        let eta_before = tr.eta();
        let tight = TriggerParams {
            sigma_0: 0.1,
            ..loose.clone()
        };
        tr.set_params(&tight).unwrap();
        assert_eq!(tr.params(), &tight);
        assert_eq!(tr.eta(), eta_before);
        assert_eq!(tr.transmitted(), &[0.0]);
        let s = tr.stats();
        assert_eq!((s.steps, s.events), (2, 1));
        assert!(tr.check(&[0.5], 0.02, 0.01)); // 0.25 >= 0.1 now
        let s = tr.stats();
        assert_eq!((s.steps, s.events, s.min_interval_steps), (3, 2, 2));
        // invalid params are rejected and the old ones kept
        let bad = TriggerParams {
            gamma: 0.0,
            ..tight.clone()
        };
        assert!(tr.set_params(&bad).is_err());
        assert_eq!(tr.params(), &tight);
        // switching the kind at run time
        tr.set_params(&TriggerParams {
            kind: TriggerKind::Time,
            ..tight
        })
        .unwrap();
        assert!(tr.check(&[0.5], 0.03, 0.01));
    }

    #[test]
    fn validation_names_the_field() {
        let cases: Vec<(&str, TriggerParams)> = vec![
            (
                "trigger.eps",
                TriggerParams {
                    eps: 0.0,
                    ..TriggerParams::default()
                },
            ),
            (
                "trigger.sigma_0",
                TriggerParams {
                    sigma_0: 0.0,
                    ..params(TriggerKind::Static)
                },
            ),
            (
                "trigger.sigma_0",
                TriggerParams {
                    sigma_0: 0.0,
                    ..params(TriggerKind::Dynamic)
                },
            ),
            (
                "trigger.sigma_1",
                TriggerParams {
                    sigma_1: -1.0,
                    ..TriggerParams::default()
                },
            ),
            (
                "trigger.lambda_e",
                TriggerParams {
                    lambda_e: f64::NAN,
                    ..TriggerParams::default()
                },
            ),
            (
                "trigger.k_1",
                TriggerParams {
                    k_1: -0.1,
                    ..TriggerParams::default()
                },
            ),
            (
                "trigger.gamma",
                TriggerParams {
                    gamma: 0.0,
                    ..TriggerParams::default()
                },
            ),
            (
                "trigger.mu_1",
                TriggerParams {
                    mu_1: 0.0,
                    ..TriggerParams::default()
                },
            ),
            (
                "trigger.mu_2",
                TriggerParams {
                    mu_2: -1.0,
                    ..TriggerParams::default()
                },
            ),
            (
                "trigger.eta_0",
                TriggerParams {
                    eta_0: -1e-9,
                    ..TriggerParams::default()
                },
            ),
            (
                "trigger.max_interval",
                TriggerParams {
                    max_interval: f64::INFINITY,
                    ..TriggerParams::default()
                },
            ),
        ];
        for (field, p) in cases {
            let msg = p.validate("trigger").unwrap_err().to_string();
            assert!(msg.starts_with(&format!("{field}:")), "{msg}");
            assert!(msg.contains('>'), "range missing: {msg}");
            assert!(Trigger::new(3, &p).is_err());
        }
        assert!(TriggerParams::default().validate("trigger").is_ok());
        // sigma_0 = 0 is allowed for the time-triggered kind (unused there)
        let time0 = TriggerParams {
            sigma_0: 0.0,
            ..params(TriggerKind::Time)
        };
        assert!(time0.validate("trigger").is_ok());
        assert!(Trigger::new(0, &TriggerParams::default()).is_err());
    }

    #[test]
    fn reset_stats_keeps_held_value_and_eta() {
        let mut tr = Trigger::new(9, &params(TriggerKind::Dynamic)).unwrap();
        let mut y = [0.0; 9];
        let dt = 1e-3;
        for k in 0..500 {
            let t = f64::from(k) * dt;
            gait(t, &mut y);
            tr.check(&y, t, dt);
        }
        let held: Vec<f64> = tr.transmitted().to_vec();
        let eta = tr.eta();
        let last = tr.stats().last_event_step;
        assert!(tr.stats().events > 1);
        tr.reset_stats();
        let s = tr.stats();
        assert_eq!(
            (s.steps, s.events, s.intervals, s.sum_interval_steps),
            (0, 0, 0, 0)
        );
        assert_eq!((s.min_interval_steps, s.max_interval_steps), (u64::MAX, 0));
        assert_eq!(s.last_event_step, last);
        assert_eq!(tr.transmitted(), &held[..]);
        assert_eq!(tr.eta(), eta);
        // the next check is NOT an unconditional event (only reset() does that)
        assert!(!tr.check(&held, 0.5, dt));
        // continue: the first interval of the window is measured from the event before it
        let mut k = 501;
        loop {
            let t = k as f64 * dt;
            gait(t, &mut y);
            if tr.check(&y, t, dt) {
                break;
            }
            k += 1;
        }
        let s = tr.stats();
        assert_eq!((s.events, s.intervals), (1, 1));
        assert_eq!(s.min_interval_steps, k - last);
        // full reset: counters 0, eta = eta_0, first check is an event
        tr.reset();
        assert_eq!(tr.stats(), TriggerStats::default());
        assert_eq!(tr.eta(), tr.params().eta_0);
        assert!(tr.check(&held, 0.0, dt));
    }

    #[test]
    fn state_round_trip_reproduces_the_run() {
        let mut a = Trigger::new(9, &params(TriggerKind::Dynamic)).unwrap();
        let mut y = [0.0; 9];
        let dt = 1e-3;
        for k in 0..300 {
            gait(f64::from(k) * dt, &mut y);
            a.check(&y, f64::from(k) * dt, dt);
        }
        let snap = a.state();
        let mut b = Trigger::new(9, &params(TriggerKind::Dynamic)).unwrap();
        b.set_state(&snap).unwrap();
        assert_eq!(b.state(), snap);
        for k in 300..800 {
            let t = f64::from(k) * dt;
            gait(t, &mut y);
            assert_eq!(a.check(&y, t, dt), b.check(&y, t, dt), "step {k}");
            assert_eq!(a.eta(), b.eta());
        }
        assert_eq!(a.stats(), b.stats());
        // the snapshot serialises (serde_json's default float parsing may differ in the last bit)
        let json = serde_json::to_string(&snap).unwrap();
        let back: TriggerState = serde_json::from_str(&json).unwrap();
        assert_eq!(
            (back.stats, back.abs_step, back.fresh),
            (snap.stats, snap.abs_step, snap.fresh)
        );
        for (u, v) in back.held.iter().zip(&snap.held) {
            assert!((u - v).abs() <= 1e-15);
        }
        let mut short = snap.clone();
        short.held.pop();
        assert!(b.set_state(&short).is_err());
    }

    #[test]
    fn config_serde_names() {
        let p: TriggerParams =
            serde_json::from_str(r#"{"kind":"static","observer_update":"zoh","eps":0.2}"#).unwrap();
        assert_eq!(p.kind, TriggerKind::Static);
        assert_eq!(p.observer_update, ObserverUpdate::Zoh);
        // the correction-on-the-event-step-only reading is not offered
        assert!(serde_json::from_str::<TriggerParams>(r#"{"observer_update":"predict"}"#).is_err());
        assert_eq!(p.eta_sign, EtaSign::Girard);
        let q: TriggerParams =
            serde_json::from_str(r#"{"eta_sign":"literal","observer_update":"output_predictor"}"#)
                .unwrap();
        assert_eq!(
            (q.eta_sign, q.observer_update),
            (EtaSign::Literal, ObserverUpdate::OutputPredictor)
        );
        assert!(serde_json::from_str::<TriggerParams>(r#"{"eta_sign":"minus"}"#).is_err());
        assert_eq!(p.eps, 0.2);
        assert_eq!(p.sigma_0, TriggerParams::default().sigma_0);
        assert!(serde_json::from_str::<TriggerParams>(r#"{"sigma":1}"#).is_err());
        assert_eq!(
            serde_json::to_string(&TriggerKind::Time).unwrap(),
            "\"time\""
        );
        let d = TriggerParams::default();
        assert_eq!(
            (d.kind, d.observer_update, d.max_interval),
            (TriggerKind::Dynamic, ObserverUpdate::Zoh, 0.0)
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn eta_nonneg_and_min_interval_at_least_one(
            eps in 1e-3f64..10.0,
            sigma_0 in 1e-8f64..1e-2,
            sigma_1 in 0.0f64..1e-2,
            lambda_e in 0.0f64..5.0,
            k_1 in 0.0f64..100.0,
            gamma in 1e-2f64..100.0,
            mu_1 in 1e-2f64..100.0,
            mu_2 in 1e-2f64..100.0,
            eta_0 in 0.0f64..1e-2,
            amp in 0.0f64..1.0,
            freq in 0.0f64..20.0,
            noise in prop::collection::vec(-0.05f64..0.05, 64),
            dt in 1e-4f64..1e-2,
            literal in any::<bool>(),
        ) {
            let eta_sign = if literal { EtaSign::Literal } else { EtaSign::Girard };
            let p = TriggerParams {
                kind: TriggerKind::Dynamic,
                eps, sigma_0, sigma_1, lambda_e, k_1, gamma, mu_1, mu_2, eta_0, eta_sign,
                ..TriggerParams::default()
            };
            let mut tr = Trigger::new(4, &p).unwrap();
            let mut y = [0.0; 4];
            for k in 0..400usize {
                let t = k as f64 * dt;
                for (j, v) in y.iter_mut().enumerate() {
                    *v = amp * (freq * t + j as f64).sin() + noise[(k * 7 + j) % 64];
                }
                let threshold = tr.threshold(t); // with eta before this check
                let ev = tr.check(&y, t, dt);
                prop_assert!(tr.eta() >= 0.0 && tr.eta().is_finite());
                // an event exactly when the rule (41) says (the first check is unconditional)
                prop_assert_eq!(ev, k == 0 || tr.last_error_sq() >= threshold);
                if ev {
                    prop_assert_eq!(tr.transmitted(), &y[..]);
                }
            }
            let s = tr.stats();
            prop_assert!(s.events >= 1);
            prop_assert!(s.min_interval_steps >= 1);
            prop_assert_eq!(s.intervals, s.events - 1);
            prop_assert_eq!(s.steps, 400);
        }
    }
}
