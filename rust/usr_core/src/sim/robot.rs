//! One robot's full closed loop, composed from the modules of the crate (the paper's Fig. 2).
//!
//! One call of [`Robot::step`] advances simulated time by `dt` (`robot/step.rs`):
//! 1. guidance (Eq. 22-26) at the current state gives the joint offset `phi_0`;
//! 2. the gait with head suppression (Eq. 27-28) gives `phi_d, phi_d', phi_d''` at the
//!    integrated gait phase `psi` (`psi' = omega`, so a change of `omega` never makes the
//!    reference jump);
//! 3. the sensor's trigger rule (Eq. 39-43) decides whether the joint angles `y = phi` are
//!    transmitted;
//! 4. on an event the joint controller (Eq. 36, 45, 48 or PD) is evaluated from the observer's
//!    estimates and its torque is held until the next event;
//! 5. the disturbance (Table 2) is sampled, the model (Eq. 1) is advanced by one RK4 step with the
//!    torque and the disturbance held, and the observer (Eq. 19) is advanced with the last
//!    transmitted measurement (held, or through an output predictor: `trigger.observer_update`);
//! 6. divergence is checked: a diverged robot keeps its last valid state, is flagged, and stops
//!    until it is reset — it never produces NaN;
//! 7. the metrics windows record the step (`robot/windows.rs`).
//!
//! The robot's state is grouped by concern: the components of the loop (model, gait, guidance,
//! observer, controller, trigger, disturbance, fault), the plant state with its held inputs
//! ([`PlantState`]), the clocks ([`Clock`]), the reference of the last step ([`Reference`]), the
//! metric windows and their counters ([`MetricWindows`]) and the episode bookkeeping
//! ([`Bookkeeping`]). Construction and reset are in `robot/build.rs`, the run-time parameters
//! in `robot/runtime_params.rs`, save and restore in `robot/snapshot.rs`.

use crate::control::controller::Controller;
use crate::control::gait::Gait;
use crate::control::observer::Observer;
use crate::control::trigger::Trigger;
use crate::guidance::los::{Guidance, GuidanceOutput, HeadingParams};
use crate::guidance::path::{wrap_angle, AheadKept, Path};
use crate::plant::model::{Model, ModelScratch, StateIndex};
use crate::sim::config::Config;
use crate::sim::metrics::{HeadOscillation, Metrics};
use crate::world::disturbance::{Disturbance, LinearDisturbance};
use crate::world::faults::{Fault, JointFailure};
use std::sync::Arc;

mod build;
mod runtime_params;
mod snapshot;
mod step;
pub(crate) use step::PackChecks;
mod windows;
pub use runtime_params::{ParamChange, SETTABLE_SECTIONS};
pub use snapshot::RobotSnapshot;
pub use windows::WindowCounts;

/// The plant of Eq. 1 and the inputs held over one integration step.
#[derive(Clone, Debug)]
pub(crate) struct PlantState {
    /// State of Eq. 1 in the layout of [`StateIndex`].
    pub(crate) x: Vec<f64>,
    /// The state at the start of the last step (the metrics record it; divergence restores it).
    pub(crate) x_prev: Vec<f64>,
    /// Held joint torques, N·m.
    pub(crate) u: Vec<f64>,
    /// Disturbance inputs held over the step (Table 2).
    pub(crate) w: Vec<f64>,
    /// The state-linear part of the disturbance held over the step (Table 2).
    pub(crate) lin: LinearDisturbance,
    /// True disturbance at the start of the last step, rad/s^2.
    pub(crate) d: Vec<f64>,
}

/// The clocks of the loop.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Clock {
    /// Simulated time since the last reset, s.
    pub(crate) t: f64,
    /// Gait phase, rad, kept in [0, 2 pi) (`psi' = omega`, Eq. 28).
    pub(crate) psi: f64,
    /// Time of the last control-law evaluation, s.
    pub(crate) last_eval_t: f64,
}

/// The reference of the last step.
#[derive(Clone, Debug)]
pub(crate) struct Reference {
    /// Guidance output of the last step (Eq. 22-26).
    pub(crate) guid: GuidanceOutput,
    /// Joint reference `phi_d` (Eq. 28), rad.
    pub(crate) phi_d: Vec<f64>,
    /// Its time derivative `phi_d'`, rad/s.
    pub(crate) phi_d_dot: Vec<f64>,
    /// Its second time derivative `phi_d''`, rad/s^2.
    pub(crate) phi_d_ddot: Vec<f64>,
}

/// The two metric windows and the event counters (`robot/windows.rs`).
#[derive(Clone, Debug)]
pub(crate) struct MetricWindows {
    /// The episode window: cleared by reset and [`Robot::clear_metrics`].
    pub(crate) metrics: Metrics,
    /// Start time of the episode window, s.
    pub(crate) metrics_t0: f64,
    /// The interval window, cleared by [`Robot::clear_interval_metrics`] (RL decision
    /// intervals).
    pub(crate) interval: Metrics,
    /// The head-oscillation filter behind `head_osc_rms` (restarted at resets only).
    pub(crate) head_osc: HeadOscillation,
    /// Start time of the interval window, s.
    pub(crate) interval_t0: f64,
    /// `events_total` at the start of the interval window.
    pub(crate) interval_events0: u64,
    /// Control-law evaluations in the episode window.
    pub(crate) evaluations: u64,
    /// Events since the last reset (not cleared by the windows).
    pub(crate) events_total: u64,
    /// Whether the last step was an event.
    pub(crate) last_event: bool,
}

/// What an episode keeps besides the loop's state.
#[derive(Clone, Debug, Default)]
pub(crate) struct Bookkeeping {
    /// Why the robot was flagged as diverged, if it was.
    pub(crate) diverged: Option<&'static str>,
    /// Arc length `s*` of the virtual particle at the last recorded step, m.
    pub(crate) prev_s: f64,
    /// Path progress since the reset, m (wrap-corrected on closed paths).
    pub(crate) progress: f64,
    /// Completed episodes (resets).
    pub(crate) episodes: u64,
}

/// The observer's estimates ([`Robot::estimates`]), each of length `N - 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimates<'a> {
    /// `zhat_1`, the estimate of the joint angles `phi` (Eq. 19), rad.
    pub zhat_1: &'a [f64],
    /// `zhat_2`, the estimate of the joint rates `v_phi`, rad/s.
    pub zhat_2: &'a [f64],
    /// `zhat_3`, the estimate of the lumped disturbance, rad/s^2.
    pub zhat_3: &'a [f64],
}

/// The joint reference of the last step ([`Robot::reference`], Eq. 28), each of length `N - 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointReference<'a> {
    /// `phi_d`, rad.
    pub phi_d: &'a [f64],
    /// `phi_d'`, rad/s.
    pub phi_d_dot: &'a [f64],
    /// `phi_d''`, rad/s^2.
    pub phi_d_ddot: &'a [f64],
}

/// The complete simulated system of one robot.
pub struct Robot {
    pub(crate) cfg: Arc<Config>,
    pub(crate) path: Arc<Path>,
    pub(crate) model: Model,
    pub(crate) idx: StateIndex,
    scratch: ModelScratch,
    pub(crate) gait: Gait,
    pub(crate) guidance: Guidance,
    /// The heading-law parameters in force (Eq. 26).
    heading: HeadingParams,
    pub(crate) observer: Observer,
    pub(crate) controller: Controller,
    pub(crate) trigger: Trigger,
    disturbance: Disturbance,
    fault: Fault,
    pub(crate) plant: PlantState,
    pub(crate) clock: Clock,
    pub(crate) reference: Reference,
    pub(crate) windows: MetricWindows,
    pub(crate) book: Bookkeeping,
    /// The sample maxima of the last [`Robot::curvature_ahead`] (of this robot's path, which
    /// never changes: a new path is a new robot).
    ahead: AheadKept,
}

impl Robot {
    /// Number of joints `N - 1`.
    pub fn n_joints(&self) -> usize {
        self.plant.u.len()
    }

    /// Path progress since the last reset, m.
    pub fn progress(&self) -> f64 {
        self.book.progress
    }

    /// The active joint failure at the current time and the failing joint.
    pub fn failure(&self) -> (JointFailure, usize) {
        (self.fault.active(self.clock.t), self.fault.joint)
    }

    /// Guidance output of the last step.
    pub fn guidance_output(&self) -> &GuidanceOutput {
        &self.reference.guid
    }

    /// The path this robot follows.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// 1/m, the largest |curvature| of the path over `horizon` m ahead of the virtual particle
    /// of the last step ([`Path::curvature_ahead`] at the guidance output's `s`; the same value,
    /// with the sample maxima of the previous call kept).
    pub fn curvature_ahead(&mut self, horizon: f64) -> f64 {
        self.path
            .curvature_ahead_kept(self.reference.guid.s, horizon, &mut self.ahead)
    }

    /// The shared handle of the path.
    pub fn path_arc(&self) -> Arc<Path> {
        self.path.clone()
    }

    /// Link angles (rad, length N; the head is the last).
    pub fn link_angles(&mut self, out: &mut [f64]) {
        self.model
            .link_angles(&self.plant.x, out, &mut self.scratch);
    }

    /// Link centre positions (m, length N each).
    pub fn link_positions(&mut self, xs: &mut [f64], ys: &mut [f64]) {
        self.model
            .link_positions(&self.plant.x, xs, ys, &mut self.scratch);
    }

    /// Head link angle relative to the path tangent at the nearest point, rad.
    pub fn head_relative(&mut self) -> f64 {
        let h = self.model.head_angle(&self.plant.x, &mut self.scratch);
        wrap_angle(h - self.reference.guid.gamma)
    }

    /// The observer's estimates `zhat_1, zhat_2, zhat_3` (Eq. 19).
    pub fn estimates(&self) -> Estimates<'_> {
        Estimates {
            zhat_1: self.observer.zhat_1(),
            zhat_2: self.observer.zhat_2(),
            zhat_3: self.observer.zhat_3(),
        }
    }

    /// Joint reference of the last step `phi_d, phi_d', phi_d''` (Eq. 28).
    pub fn reference(&self) -> JointReference<'_> {
        JointReference {
            phi_d: &self.reference.phi_d,
            phi_d_dot: &self.reference.phi_d_dot,
            phi_d_ddot: &self.reference.phi_d_ddot,
        }
    }

    /// Held joint torques, N·m.
    pub fn torques(&self) -> &[f64] {
        &self.plant.u
    }

    /// True disturbance at the start of the last step, rad/s^2.
    pub fn disturbance(&self) -> &[f64] {
        &self.plant.d
    }

    /// Whether the last step was an event.
    pub fn last_event(&self) -> bool {
        self.windows.last_event
    }

    /// The sliding variable of the last controller evaluation.
    pub fn sliding(&self) -> &[f64] {
        self.controller.sliding()
    }

    /// The state index helper.
    pub fn index(&self) -> StateIndex {
        self.idx
    }

    /// The configuration this robot was built from.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The state vector of Eq. 1 (layout of [`StateIndex`]).
    pub fn state(&self) -> &[f64] {
        &self.plant.x
    }

    /// The dynamic trigger variable `eta` (rad^2, Eq. 43).
    pub fn trigger_eta(&self) -> f64 {
        self.trigger.eta()
    }

    /// Gait phase `psi` (rad, in [0, 2 pi)).
    pub fn gait_phase(&self) -> f64 {
        self.clock.psi
    }

    /// Simulated time since the last reset, s.
    pub fn time(&self) -> f64 {
        self.clock.t
    }

    /// Why the robot was flagged as diverged, if it was.
    pub fn diverged(&self) -> Option<&'static str> {
        self.book.diverged
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Robot 0 of seed 0 on `cfg`'s path.
    pub(crate) fn robot(cfg: Config) -> Robot {
        let path = Arc::new(Path::new(&cfg.path).unwrap());
        Robot::new(Arc::new(cfg), path, 0, 0).unwrap()
    }

    /// [`robot`] after `seconds` of simulated time.
    pub(crate) fn run(cfg: Config, seconds: f64) -> Robot {
        let mut r = robot(cfg);
        let steps = (seconds / r.cfg.dt).round() as usize;
        r.step_n(steps);
        r
    }

    #[test]
    fn the_views_name_the_state_they_show() {
        let mut r = robot(Config::default());
        r.step_n(500);
        let e = r.estimates();
        assert_eq!(e.zhat_1, r.observer.zhat_1());
        assert_eq!(e.zhat_2, r.observer.zhat_2());
        assert_eq!(e.zhat_3, r.observer.zhat_3());
        let j = r.reference();
        assert_eq!(j.phi_d, &r.reference.phi_d[..]);
        assert_eq!(j.phi_d_dot, &r.reference.phi_d_dot[..]);
        assert_eq!(j.phi_d_ddot, &r.reference.phi_d_ddot[..]);
        // the reference moves with the gait: its derivative is not the angle
        assert_ne!(j.phi_d, j.phi_d_dot);
        assert_eq!(r.n_joints(), j.phi_d.len());
    }
}
