//! One robot's full closed loop, composed from the modules of the crate (the paper's Fig. 2).
//!
//! One call of [`Robot::step`] advances simulated time by `dt`:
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
//! 7. the metrics window records the step.

use crate::control::controller::{self, ControlInput, Controller};
use crate::control::gait::{Gait, GaitParams, SuppressionParams};
use crate::control::observer::{self, Observer, ObserverKind};
use crate::control::trigger::{ObserverUpdate, Trigger, TriggerParams};
use crate::error::Result;
use crate::guidance::los::{Guidance, GuidanceOutput, HeadingParams};
use crate::guidance::path::{rem_euclid_fast, wrap_angle, Path};
use crate::plant::model::{CurrentParams, Model, ModelScratch, StateIndex};
use crate::sim::config::{Config, InitialState};
use crate::sim::metrics::{HeadOscillation, Metrics, Sample};
use crate::sim::params::{HeadingField, Param, TriggerField};
use crate::world::disturbance::{Disturbance, DisturbanceParams, LinearDisturbance};
use crate::world::faults::{Fault, JointFailure};
use std::f64::consts::TAU;
use std::sync::Arc;

mod snapshot;
pub use snapshot::RobotSnapshot;

/// Names accepted by [`Robot::set_param`]: `section.key` for the sections agents may change
/// between steps; the keys are the rows of [`crate::sim::params::PARAMS`].
pub const SETTABLE_SECTIONS: [&str; 6] = [
    "gait",
    "suppression",
    "trigger",
    "heading",
    "current",
    "disturbance",
];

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

/// A validated parameter change, ready to apply (see [`Robot::prepare_typed`]).
#[derive(Clone, Debug)]
pub enum ParamChange {
    /// New gait parameters.
    Gait(GaitParams),
    /// New suppression parameters.
    Suppression(SuppressionParams),
    /// New trigger parameters.
    Trigger(TriggerParams),
    /// New heading-law parameters.
    Heading(HeadingParams),
    /// New ocean current.
    Current(CurrentParams),
    /// New disturbance parameters.
    Disturbance(DisturbanceParams),
}

/// What the two halves of [`Robot::step`] share.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepCtx {
    pub(crate) v_t: f64,
    event: bool,
    ideal: bool,
    pub(crate) failure: JointFailure,
}

/// The complete simulated system of one robot.
pub struct Robot {
    pub(crate) cfg: Arc<Config>,
    pub(crate) model: Model,
    pub(crate) idx: StateIndex,
    scratch: ModelScratch,
    pub(crate) gait: Gait,
    pub(crate) path: Arc<Path>,
    pub(crate) guidance: Guidance,
    pub(crate) observer: Observer,
    pub(crate) controller: Controller,
    pub(crate) trigger: Trigger,
    disturbance: Disturbance,
    fault: Fault,
    heading: HeadingParams,
    /// State of Eq. 1 in the layout of [`StateIndex`].
    pub(crate) x: Vec<f64>,
    x_prev: Vec<f64>,
    /// Simulated time since the last reset, s.
    pub(crate) t: f64,
    /// Gait phase, rad, kept in [0, 2 pi).
    pub(crate) psi: f64,
    /// Held joint torques, N·m.
    pub(crate) u: Vec<f64>,
    /// Disturbance inputs held over the step (Table 2).
    pub(crate) w: Vec<f64>,
    pub(crate) lin: LinearDisturbance,
    /// True disturbance at the start of the last step, rad/s^2.
    pub(crate) d: Vec<f64>,
    pub(crate) pd: Vec<f64>,
    pub(crate) pd_dot: Vec<f64>,
    pub(crate) pd_ddot: Vec<f64>,
    last_eval_t: f64,
    /// Guidance output of the last step.
    pub(crate) guid: GuidanceOutput,
    /// Whether the last step was an event.
    pub(crate) last_event: bool,
    /// Control-law evaluations in the current metrics window.
    pub(crate) evaluations: u64,
    /// Events since the last reset (not cleared by metrics windows).
    pub(crate) events_total: u64,
    pub(crate) diverged: Option<&'static str>,
    pub(crate) metrics: Metrics,
    metrics_t0: f64,
    /// A second window, cleared by [`Robot::clear_interval_metrics`] (RL decision intervals).
    pub(crate) interval_metrics: Metrics,
    /// The head-oscillation filter behind `head_osc_rms` (restarted at resets only).
    pub(crate) head_osc: HeadOscillation,
    interval_t0: f64,
    interval_events0: u64,
    prev_s: f64,
    /// Path progress since the reset, m (wrap-corrected on closed paths).
    pub(crate) progress: f64,
    /// Completed episodes (resets), for bookkeeping.
    pub(crate) episodes: u64,
}

impl Robot {
    /// Build robot `index` of a batch with noise stream `(seed, index)`, at its initial state.
    pub fn new(cfg: Arc<Config>, path: Arc<Path>, seed: u64, index: u64) -> Result<Robot> {
        let c = &*cfg;
        let n = c.robot.n_joints();
        let model = Model::new(c.robot.clone(), c.current.clone()).with_fast_math(c.fast_math);
        let idx = model.index();
        let m = c.robot.m;
        let c_p = c.robot.c_p();
        let observer = Observer::new(
            n,
            &c.observer,
            observer::JointModel {
                c_n_over_m: c.robot.c_n / m,
                c_p_over_m: c_p / m,
                inv_m: 1.0 / m,
            },
        )?
        .with_fast_math(c.fast_math);
        let controller = Controller::new(
            n,
            &c.controller,
            controller::JointModel {
                m,
                c_n: c.robot.c_n,
                c_p,
            },
        )?
        .with_fast_math(c.fast_math);
        let trigger = Trigger::new(n, &c.trigger)?;
        let guidance = Guidance::new(
            &c.guidance,
            &c.heading,
            c.robot.n_links,
            c.robot.l,
            c.robot.phi0_max_liljeback(),
        );
        let mut r = Robot {
            scratch: ModelScratch::new(c.robot.n_links),
            gait: Gait::new(n, &c.gait, &c.suppression).with_fast_math(c.fast_math),
            guidance,
            observer,
            controller,
            trigger,
            disturbance: Disturbance::new(&c.disturbance, n, seed, index),
            fault: Fault::new(&c.faults, seed, index),
            heading: c.heading.clone(),
            x: vec![0.0; idx.len()],
            x_prev: vec![0.0; idx.len()],
            t: 0.0,
            psi: 0.0,
            u: vec![0.0; n],
            w: vec![0.0; n],
            lin: LinearDisturbance::default(),
            d: vec![0.0; n],
            pd: vec![0.0; n],
            pd_dot: vec![0.0; n],
            pd_ddot: vec![0.0; n],
            last_eval_t: 0.0,
            guid: GuidanceOutput::default(),
            last_event: false,
            evaluations: 0,
            events_total: 0,
            diverged: None,
            metrics: Metrics::new(n, &c.metrics),
            metrics_t0: 0.0,
            interval_metrics: Metrics::new(n, &c.metrics),
            head_osc: HeadOscillation::new(&c.metrics, c.dt),
            interval_t0: 0.0,
            interval_events0: 0,
            prev_s: 0.0,
            progress: 0.0,
            episodes: 0,
            model,
            idx,
            path,
            cfg,
        };
        r.reset_state();
        Ok(r)
    }

    /// Number of joints `N - 1`.
    pub fn n_joints(&self) -> usize {
        self.u.len()
    }

    /// Return to the configured initial state (Table 3 / `initial`). With `seed`, the noise
    /// stream restarts at `(seed, index)`; without, it continues (so successive episodes differ
    /// but stay reproducible). Per-robot parameters set with [`Robot::set_param`] are kept.
    pub fn reset(&mut self, seed: Option<u64>, index: u64) {
        if let Some(s) = seed {
            self.disturbance.reseed(s, index);
            self.fault.reseed(s, index);
        }
        self.episodes += 1;
        self.reset_state();
    }

    fn reset_state(&mut self) {
        let InitialState {
            px,
            py,
            vx,
            vy,
            theta,
        } = self.cfg.initial.values();
        if !self.cfg.current_schedule.is_empty() {
            self.model.current = self.cfg.current_schedule.at(0.0, &self.cfg.current);
        }
        // Table 3's velocities are world-frame; v_t, v_n are relative to the water
        self.model.initial_state(&mut self.x, px, py, vx, vy, theta);
        self.x_prev.copy_from_slice(&self.x);
        self.t = 0.0;
        self.psi = 0.0;
        self.u.iter_mut().for_each(|v| *v = 0.0);
        self.d.iter_mut().for_each(|v| *v = 0.0);
        self.w.iter_mut().for_each(|v| *v = 0.0);
        self.lin = LinearDisturbance::default();
        let n = self.u.len();
        let zeros = vec![0.0; n];
        self.observer.reset(&zeros, &zeros, &zeros);
        self.controller.reset();
        self.trigger.reset();
        self.guidance.reset(&self.path, px, py);
        // guidance at the initial state (dt = 0 leaves the integral state untouched), so the
        // first recorded sample already has its cross-track error
        self.guid = self.guidance.update(&self.path, px, py, theta, 0.0);
        self.prev_s = self.guid.s;
        self.last_eval_t = 0.0;
        self.last_event = false;
        self.evaluations = 0;
        self.events_total = 0;
        self.diverged = None;
        self.gait.snap();
        self.metrics.clear();
        self.metrics_t0 = 0.0;
        self.interval_metrics.clear();
        self.head_osc.reset();
        self.interval_t0 = 0.0;
        self.interval_events0 = 0;
        self.progress = 0.0;
        self.fault.draw(self.u.len());
        // the reference at t = 0 (for observers of the state before the first step)
        self.gait.reference(
            self.psi,
            self.guid.phi_0,
            &mut self.pd,
            &mut self.pd_dot,
            &mut self.pd_ddot,
        );
    }

    /// Start a new metrics window (also clears the trigger's event statistics).
    pub fn clear_metrics(&mut self) {
        self.metrics.clear();
        self.metrics_t0 = self.t;
        self.trigger.reset_stats();
        self.evaluations = 0;
    }

    /// Start a new interval window (the second metrics window; the episode window is kept).
    pub fn clear_interval_metrics(&mut self) {
        self.interval_metrics.clear();
        self.interval_t0 = self.t;
        self.interval_events0 = self.events_total;
    }

    /// Rebuild this robot for a new scenario `cfg` (same robot index), keeping its random
    /// streams where they are (unless `seed` restarts them), and reset it. Per-robot
    /// parameters set with [`Robot::set_param`] are replaced by the new configuration's.
    pub fn reconfigure(
        &mut self,
        cfg: Arc<Config>,
        path: Arc<Path>,
        seed: Option<u64>,
        index: u64,
    ) -> Result<()> {
        let mut fresh = Robot::new(cfg, path, seed.unwrap_or(0), index)?;
        if seed.is_none() {
            fresh.disturbance.swap_stream(&mut self.disturbance);
            fresh.fault.swap_stream(&mut self.fault);
        }
        fresh.episodes = self.episodes + 1;
        fresh.reset_state();
        *self = fresh;
        Ok(())
    }

    /// Advance `n` steps (stops early once diverged).
    pub fn step_n(&mut self, n: usize) {
        for _ in 0..n {
            if self.diverged.is_some() {
                return;
            }
            self.step();
        }
    }

    /// Advance one step of `dt`. A diverged robot does not move.
    ///
    /// The step is three parts: `Robot::step_begin` (guidance, reference, trigger, control,
    /// disturbance), the plant's RK4 step (alone here, or for four robots at once in a pack,
    /// [`crate::sim::lockstep`]: same bits) and `Robot::step_end` (observer, clocks, divergence,
    /// metrics).
    pub fn step(&mut self) {
        if let Some(ctx) = self.step_begin() {
            self.model.rk4_step(
                &mut self.x,
                &self.u,
                &self.w,
                self.lin,
                self.cfg.dt,
                &mut self.d,
                &mut self.scratch,
            );
            self.step_end(ctx);
        }
    }

    /// Everything of [`Robot::step`] before the plant's RK4 step; `None` (and nothing done)
    /// for a diverged robot. Leaves the held torques `u`, the disturbance `w`, `lin` and
    /// `x_prev = x` ready for the plant.
    #[inline]
    pub(crate) fn step_begin(&mut self) -> Option<StepCtx> {
        if self.diverged.is_some() {
            return None;
        }
        let dt = self.cfg.dt;
        let i = self.idx;
        let (px, py, theta) = (self.x[i.px()], self.x[i.py()], self.x[i.theta()]);
        let v_t = self.x[i.v_t()];
        if !self.cfg.current_schedule.is_empty() {
            // the current of this step (world::current); it overrides `current.*` set_param
            self.model.current = self.cfg.current_schedule.at(self.t, &self.cfg.current);
        }

        // 1-2: guidance and reference
        self.guid = self.guidance.update(&self.path, px, py, theta, dt);
        self.gait.reference(
            self.psi,
            self.guid.phi_0,
            &mut self.pd,
            &mut self.pd_dot,
            &mut self.pd_ddot,
        );

        // 3: the sensor's trigger rule on y = phi
        let event = self.trigger.check(&self.x[i.phi()], self.t, dt);
        self.last_event = event;
        self.events_total += u64::from(event);

        // 4: control evaluation on events only
        let ideal = self.observer.kind() == ObserverKind::None;
        if ideal {
            // the observer ablation: the controller sees the true state and disturbance
            let (phi, rest) = self.x.split_at(i.phi().end);
            let v_phi = &rest[i.v_phi().start - i.phi().end..i.v_phi().end - i.phi().end];
            self.observer.set_truth(phi, v_phi, &self.d);
        }
        if event {
            let inp = ControlInput {
                phi: self.observer.zhat_1(),
                v_phi: self.observer.zhat_2(),
                d_hat: self.observer.zhat_3(),
                phi_d: &self.pd,
                phi_d_dot: &self.pd_dot,
                phi_d_ddot: &self.pd_ddot,
                v_t,
                dt_since_last: self.t - self.last_eval_t,
            };
            self.controller.compute(&inp, &mut self.u);
            self.last_eval_t = self.t;
            self.evaluations += 1;
        }
        let failure = self.fault.active(self.t);
        if failure == JointFailure::Limp {
            self.u[self.fault.joint] = 0.0;
        }

        // 5: disturbance (the plant follows, then the observer in `step_end`)
        self.lin = self.disturbance.sample(self.t, &mut self.w);
        self.x_prev.copy_from_slice(&self.x);
        Some(StepCtx {
            v_t,
            event,
            ideal,
            failure,
        })
    }

    /// Everything of [`Robot::step`] after the plant's RK4 step (which wrote `x` and `d`).
    #[inline]
    pub(crate) fn step_end(&mut self, ctx: StepCtx) {
        if self.step_fault(ctx) {
            self.step_observer(ctx);
        }
        self.step_finish(ctx);
    }

    /// The observer's step (Eq. 19 or 18) with the transmitted measurement, in the configured
    /// `trigger.observer_update` reading (docs/model.md §5).
    #[inline]
    pub(crate) fn step_observer(&mut self, ctx: StepCtx) {
        let y = self.trigger.transmitted();
        match self.trigger.params().observer_update {
            ObserverUpdate::Zoh => self.observer.step(y, &self.u, ctx.v_t, self.cfg.dt, true),
            ObserverUpdate::OutputPredictor => self.observer.step_output_predictor(
                ctx.event.then_some(y),
                &self.u,
                ctx.v_t,
                self.cfg.dt,
            ),
        }
    }

    /// The first part of [`Robot::step_end`]: the joint-lock fault. Returns whether the observer
    /// steps next (false for the ideal observer).
    #[inline]
    pub(crate) fn step_fault(&mut self, ctx: StepCtx) -> bool {
        let StepCtx { ideal, failure, .. } = ctx;
        let i = self.idx;
        if failure == JointFailure::Lock {
            // the brake holds the joint where it was at the failure time
            let j = self.fault.joint;
            let angle = *self
                .fault
                .lock_angle
                .get_or_insert(self.x_prev[i.phi().start + j]);
            self.x[i.phi().start + j] = angle;
            self.x[i.v_phi().start + j] = 0.0;
        }
        !ideal
    }

    /// The last part of [`Robot::step_end`], after the observer's step: clocks, divergence,
    /// metrics.
    #[inline]
    pub(crate) fn step_finish(&mut self, ctx: StepCtx) {
        let StepCtx { v_t, .. } = ctx;
        let dt = self.cfg.dt;
        let i = self.idx;
        self.t += dt;
        self.psi = rem_euclid_fast(self.psi + self.gait.params().0.omega * dt, TAU);
        self.gait.advance(dt);

        // 6: divergence
        let reason = self
            .model
            .check_divergence(&self.x, &self.cfg.divergence)
            .or_else(|| {
                let finite = self.u.iter().all(|v| v.is_finite())
                    && self.observer.is_finite()
                    && self.observer.zhat_1().iter().all(|v| v.is_finite())
                    && self.observer.zhat_2().iter().all(|v| v.is_finite())
                    && self.observer.zhat_3().iter().all(|v| v.is_finite());
                (!finite).then_some("non-finite controller or observer state")
            });
        if let Some(r) = reason {
            // frozen at the last finite state: the plant at the start of the step, the
            // observer's last finite estimates; a torque that overflowed is reported as 0
            self.x.copy_from_slice(&self.x_prev);
            for u in &mut self.u {
                if !u.is_finite() {
                    *u = 0.0;
                }
            }
            self.diverged = Some(r);
            return;
        }

        // 7: metrics of the state at the start of the step (time t - dt)
        let mut ds = self.guid.s - self.prev_s;
        if self.path.is_closed() {
            let len = self.path.length();
            ds -= len * (ds / len).round();
        }
        self.prev_s = self.guid.s;
        self.progress += ds;
        let head = self.model.head_angle(&self.x_prev, &mut self.scratch);
        let head_rel = wrap_angle(head - self.guid.gamma);
        let invalid = self.model.validity_ratio(&self.x_prev) > 1.0;
        let head_osc = self.head_osc.push(head_rel);
        let xp = &self.x_prev;
        let sample = Sample {
            t: self.t - self.metrics_t0,
            e_s: self.guid.e_s,
            ds,
            v_t,
            head_rel,
            phi: &xp[i.phi()],
            phi_d: &self.pd,
            u: &self.u,
            v_phi: &xp[i.v_phi()],
            d: &self.d,
            zhat_1: self.observer.zhat_1(),
            zhat_2: self.observer.zhat_2(),
            zhat_3: self.observer.zhat_3(),
            obs_phi: &self.x[i.phi()],
            obs_vphi: &self.x[i.v_phi()],
            invalid,
            guard: self.controller.guard_share(),
            head_osc,
        };
        let interval = Sample {
            t: self.t - self.interval_t0,
            ..sample
        };
        Metrics::record_both(
            &mut self.metrics,
            &sample,
            &mut self.interval_metrics,
            &interval,
        );
    }

    /// Validate a change of `section.key` to `value` without applying it (the key is looked up
    /// in [`crate::sim::params::PARAMS`]; then as [`Robot::prepare_typed`]).
    pub fn prepare_param(&self, name: &str, value: f64) -> Result<ParamChange> {
        self.prepare_typed(Param::from_key(name)?, value)
    }

    /// Validate a change of `p` to `value` without applying it: the value is checked against
    /// the table's range ([`crate::sim::params::ParamSpec::check`]; `trigger.sigma_0` against
    /// the range of the configured `trigger.kind`, the current's speed after the component),
    /// and the result is the section's parameters with that one field changed.
    pub fn prepare_typed(&self, p: Param, value: f64) -> Result<ParamChange> {
        let spec = p.spec();
        match p {
            Param::Trigger(TriggerField::Sigma0) => {
                TriggerParams::check_sigma_0(spec.key, self.trigger.params().kind, value)?;
            }
            _ => spec.check(value)?,
        }
        Ok(match p {
            Param::Gait(f) => {
                let mut g = self.gait.params().0.clone();
                f.set(&mut g, value);
                ParamChange::Gait(g)
            }
            Param::Suppression(f) => {
                let mut s = self.gait.params().1.clone();
                f.set(&mut s, value);
                ParamChange::Suppression(s)
            }
            Param::Trigger(f) => {
                let mut t = self.trigger.params().clone();
                f.set(&mut t, value);
                ParamChange::Trigger(t)
            }
            Param::Heading(f) => {
                let mut h = self.heading.clone();
                f.set(&mut h, value);
                ParamChange::Heading(h)
            }
            Param::Current(f) => {
                let mut c = self.model.current.clone();
                f.set(&mut c, value);
                c.check_speed("current")?;
                ParamChange::Current(c)
            }
            Param::Disturbance(f) => {
                let mut d = self.disturbance.params().clone();
                f.set(&mut d, value);
                ParamChange::Disturbance(d)
            }
        })
    }

    /// Apply a change produced by [`Robot::prepare_typed`] or [`Robot::prepare_param`].
    pub fn apply_param(&mut self, change: ParamChange) {
        match change {
            ParamChange::Gait(p) => {
                let sup = self.gait.params().1.clone();
                self.gait.set_params(&p, &sup);
            }
            ParamChange::Suppression(p) => {
                let g = self.gait.params().0.clone();
                self.gait.set_params(&g, &p);
            }
            ParamChange::Trigger(p) => {
                let was = self.trigger.params().observer_update;
                self.trigger.set_validated_params(&p);
                if was != p.observer_update && p.observer_update == ObserverUpdate::OutputPredictor
                {
                    // the output prediction starts from the held measurement, as ZOH used it
                    self.observer.set_y_pred(self.trigger.transmitted());
                }
            }
            ParamChange::Heading(p) => {
                self.guidance.set_heading(&p);
                self.heading = p;
            }
            ParamChange::Current(p) => self.model.current = p,
            ParamChange::Disturbance(p) => self.disturbance.set_params(&p),
        }
    }

    /// Validate and apply `section.key = value`.
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<()> {
        self.set_typed(Param::from_key(name)?, value)
    }

    /// Validate and apply `p = value`.
    pub fn set_typed(&mut self, p: Param, value: f64) -> Result<()> {
        let change = self.prepare_typed(p, value)?;
        self.apply_param(change);
        Ok(())
    }

    /// The current value of a settable parameter `section.key`.
    pub fn get_param(&self, name: &str) -> Result<f64> {
        Ok(self.get_typed(Param::from_key(name)?))
    }

    /// The current value of `p` (a switch as 0 or 1; `heading.phi_0_max` the bound in force).
    pub fn get_typed(&self, p: Param) -> f64 {
        match p {
            Param::Gait(f) => f.get(self.gait.params().0),
            Param::Suppression(f) => f.get(self.gait.params().1),
            Param::Trigger(f) => f.get(self.trigger.params()),
            Param::Heading(HeadingField::Phi0Max) => self.guidance.phi_0_max(),
            Param::Heading(f) => f.get(&self.heading).unwrap_or(f64::NAN),
            Param::Current(f) => f.get(&self.model.current),
            Param::Disturbance(f) => f.get(self.disturbance.params()),
        }
    }

    /// The current gait and suppression parameters (Eq. 2, 27).
    pub fn gait_params(&self) -> (&GaitParams, &SuppressionParams) {
        self.gait.params()
    }

    /// Set the gait and suppression parameters at once (equal to applying
    /// [`ParamChange::Gait`] then [`ParamChange::Suppression`], with one weight update).
    pub fn set_gait_params(&mut self, gait: &GaitParams, sup: &SuppressionParams) {
        self.gait.set_params(gait, sup);
    }

    /// The current trigger parameters (Eq. 39-43).
    pub fn trigger_params(&self) -> &TriggerParams {
        self.trigger.params()
    }

    /// The state vector of Eq. 1 (layout of [`StateIndex`]).
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// The dynamic trigger variable `eta` (rad^2, Eq. 43).
    pub fn trigger_eta(&self) -> f64 {
        self.trigger.eta()
    }

    /// Gait phase `psi` (rad, in [0, 2 pi)).
    pub fn gait_phase(&self) -> f64 {
        self.psi
    }

    /// Simulated time since the last reset, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Why the robot was flagged as diverged, if it was.
    pub fn diverged(&self) -> Option<&'static str> {
        self.diverged
    }

    /// Metrics of the current window.
    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }

    /// Metrics of the current interval window ([`Robot::clear_interval_metrics`]).
    pub fn interval_metrics(&self) -> &Metrics {
        &self.interval_metrics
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
        if interval {
            let ev = self.events_total - self.interval_events0;
            WindowCounts {
                events: ev,
                evaluations: ev,
                steps: self.interval_metrics.samples(),
                min_interval_steps: min,
            }
        } else {
            WindowCounts {
                events: st.events,
                evaluations: self.evaluations,
                steps: st.steps,
                min_interval_steps: min,
            }
        }
    }

    /// Events since the last reset.
    pub fn events_total(&self) -> u64 {
        self.events_total
    }

    /// Path progress since the last reset, m.
    pub fn progress(&self) -> f64 {
        self.progress
    }

    /// The active joint failure at the current time and the failing joint.
    pub fn failure(&self) -> (JointFailure, usize) {
        (self.fault.active(self.t), self.fault.joint)
    }

    /// Trigger statistics of the current window.
    pub fn trigger_stats(&self) -> crate::control::trigger::TriggerStats {
        self.trigger.stats()
    }

    /// Control-law evaluations in the current window.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// Guidance output of the last step.
    pub fn guidance_output(&self) -> &GuidanceOutput {
        &self.guid
    }

    /// The path this robot follows.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The shared handle of the path.
    pub fn path_arc(&self) -> Arc<Path> {
        self.path.clone()
    }

    /// Link angles (rad, length N; the head is the last).
    pub fn link_angles(&mut self, out: &mut [f64]) {
        self.model.link_angles(&self.x, out, &mut self.scratch);
    }

    /// Link centre positions (m, length N each).
    pub fn link_positions(&mut self, xs: &mut [f64], ys: &mut [f64]) {
        self.model
            .link_positions(&self.x, xs, ys, &mut self.scratch);
    }

    /// Head link angle relative to the path tangent at the nearest point, rad.
    pub fn head_relative(&mut self) -> f64 {
        let h = self.model.head_angle(&self.x, &mut self.scratch);
        wrap_angle(h - self.guid.gamma)
    }

    /// Observer estimates `(zhat_1, zhat_2, zhat_3)`.
    pub fn estimates(&self) -> (&[f64], &[f64], &[f64]) {
        (
            self.observer.zhat_1(),
            self.observer.zhat_2(),
            self.observer.zhat_3(),
        )
    }

    /// Joint reference of the last step `(phi_d, phi_d', phi_d'')`.
    pub fn reference(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.pd, &self.pd_dot, &self.pd_ddot)
    }

    /// Held joint torques, N·m.
    pub fn torques(&self) -> &[f64] {
        &self.u
    }

    /// True disturbance at the start of the last step, rad/s^2.
    pub fn disturbance(&self) -> &[f64] {
        &self.d
    }

    /// Whether the last step was an event.
    pub fn last_event(&self) -> bool {
        self.last_event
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::controller::ControllerKind;
    use crate::control::trigger::TriggerKind;

    fn robot(cfg: Config) -> Robot {
        let path = Arc::new(Path::new(&cfg.path).unwrap());
        Robot::new(Arc::new(cfg), path, 0, 0).unwrap()
    }

    fn run(cfg: Config, seconds: f64) -> Robot {
        let mut r = robot(cfg);
        let steps = (seconds / r.cfg.dt).round() as usize;
        r.step_n(steps);
        r
    }

    /// The optimised numerics against the straightforward path on the default scenario
    /// (FTESO + NTSM, dynamic trigger, composite disturbance): `fast_math = false` runs libm
    /// everywhere; the two stay within a documented tolerance over 10 s of closed loop, and the
    /// AVX2 and the portable build of the fast path agree to the last bit.
    #[test]
    fn fast_math_matches_libm_path_and_avx2_matches_portable() {
        let steps = 10_000;
        let fast = {
            let mut r = robot(Config::default());
            r.step_n(steps);
            r
        };
        let libm = {
            let mut r = robot(Config {
                fast_math: false,
                ..Config::default()
            });
            r.step_n(steps);
            r
        };
        assert!(fast.diverged.is_none() && libm.diverged.is_none());
        let worst = fast
            .state()
            .iter()
            .zip(libm.state())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "fast vs libm state differ by {worst}");
        assert_eq!(fast.events_total, libm.events_total);
        crate::plant::fastmath::set_force_portable(true);
        let portable = {
            let mut r = robot(Config::default());
            r.step_n(steps);
            r
        };
        crate::plant::fastmath::set_force_portable(false);
        let bits = |r: &Robot| r.state().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fast), bits(&portable));
    }

    #[test]
    fn current_schedule_switches_the_current_of_the_kinematics() {
        use crate::world::current::CurrentSchedule;
        let mut constant = Config::default();
        constant.current.u_x = 0.05;
        // a switch at t = 0 to (0.05, 0): the same bits as that constant current
        let at_zero = Config {
            current_schedule: CurrentSchedule {
                times: vec![0.0],
                u_x: vec![0.05],
                u_y: vec![0.0],
                ramp: 0.0,
            },
            ..Config::default()
        };
        // no current until a step to (0, 0.1) m/s at 1 s
        let later = Config {
            current_schedule: CurrentSchedule {
                times: vec![1.0],
                u_x: vec![0.0],
                u_y: vec![0.1],
                ramp: 0.0,
            },
            ..Config::default()
        };
        let (mut a, mut b) = (robot(constant), robot(at_zero));
        let (mut c, mut d) = (robot(later), robot(Config::default()));
        for _ in 0..2000 {
            for r in [&mut a, &mut b, &mut c, &mut d] {
                r.step();
            }
            assert_eq!(a.x, b.x);
            if c.t <= 1.0 + 1e-3 {
                assert_eq!(c.x, d.x, "before the switch at t = {}", c.t);
            }
        }
        let py = c.idx.py();
        // after 1 s in a 0.1 m/s current along +y, the robot has drifted about 0.1 m more in y
        let drift = c.x[py] - d.x[py];
        assert!((drift - 0.1).abs() < 0.05, "drift {drift}");
        // and a reset starts again from the schedule's value at t = 0
        c.reset(None, 0);
        assert_eq!(
            c.model.current,
            crate::plant::model::CurrentParams::default()
        );
    }

    #[test]
    fn default_scenario_follows_the_path() {
        // Table 4 robot, FTESO + NTSM, dynamic trigger, composite disturbance, default path
        let mut r = robot(Config::default());
        let dt = r.cfg.dt;
        let mut late_max: f64 = 0.0;
        for k in 0..(60.0 / dt) as usize {
            r.step();
            if k as f64 * dt > 30.0 {
                late_max = late_max.max(r.guid.e_s.abs());
            }
        }
        assert!(r.diverged.is_none(), "{:?}", r.diverged);
        assert!(
            late_max < 0.1,
            "cross-track error after 30 s up to {late_max}"
        );
        let m = r.metrics.values();
        assert!(m[6] > 0.03, "speed along path {}", m[6]);
        // the joints track their references
        assert!(m[10] < 0.01, "joint rmse {}", m[10]);
    }

    #[test]
    fn every_controller_tracks_the_gait_in_closed_loop() {
        for kind in [
            ControllerKind::FixedTime,
            ControllerKind::Ref1,
            ControllerKind::Ref2,
            ControllerKind::Pd,
        ] {
            let mut cfg = Config::default();
            cfg.controller.kind = kind;
            let mut r = robot(cfg);
            r.step_n(5000);
            r.clear_metrics();
            r.step_n(10000);
            let m = r.metrics.values();
            let bound = if kind == ControllerKind::Pd {
                0.03
            } else {
                0.01
            };
            assert!(m[10] < bound, "{kind:?}: joint rmse {}", m[10]);
            assert!(r.diverged.is_none());
        }
    }

    #[test]
    fn event_counts_time_static_dynamic() {
        let mut counts = vec![];
        for kind in [TriggerKind::Time, TriggerKind::Static, TriggerKind::Dynamic] {
            let mut cfg = Config::default();
            cfg.trigger.kind = kind;
            let r = run(cfg, 20.0);
            let st = r.trigger_stats();
            assert!(st.min_interval_steps >= 1);
            assert_eq!(r.evaluations, st.events);
            counts.push(st.events);
        }
        assert_eq!(counts[0], 20000);
        assert!(counts[0] > counts[1] && counts[1] > counts[2], "{counts:?}");
    }

    /// `trigger.observer_update` in closed loop (default scenario, composite disturbance, 20 s):
    /// the same bits under time triggering; under dynamic triggering the output predictor's
    /// disturbance-estimate RMSE (`obs_err_d`) measured 0.036 (FTESO) and 0.036 (linear) against
    /// ZOH's 0.121 and 0.057 (docs/model.md §5).
    #[test]
    fn observer_update_readings_in_closed_loop() {
        use crate::sim::metrics::METRIC_NAMES;
        let at = |name: &str| METRIC_NAMES.iter().position(|n| *n == name).unwrap();
        let (err_d, err_v) = (at("obs_err_d"), at("obs_err_vphi"));
        let cfg = |obs: ObserverKind, kind: TriggerKind, upd: ObserverUpdate| {
            let mut c = Config::default();
            c.observer.kind = obs;
            c.trigger.kind = kind;
            c.trigger.observer_update = upd;
            c
        };
        for obs in [ObserverKind::FixedTime, ObserverKind::Linear] {
            let a = run(cfg(obs, TriggerKind::Time, ObserverUpdate::Zoh), 3.0);
            let b = run(
                cfg(obs, TriggerKind::Time, ObserverUpdate::OutputPredictor),
                3.0,
            );
            assert_eq!(a.x, b.x);
            assert_eq!(a.metrics.values(), b.metrics.values());
            let zoh = run(cfg(obs, TriggerKind::Dynamic, ObserverUpdate::Zoh), 20.0);
            let pred = run(
                cfg(obs, TriggerKind::Dynamic, ObserverUpdate::OutputPredictor),
                20.0,
            );
            let (mz, mp) = (zoh.metrics.values(), pred.metrics.values());
            assert!(pred.diverged.is_none());
            assert!(mp[err_d] < 0.05, "{obs:?}: d error {}", mp[err_d]);
            assert!(mz[err_d] > 0.05, "{obs:?}: ZOH d error {}", mz[err_d]);
            assert!(
                mp[err_v] < 0.5 * mz[err_v],
                "{obs:?}: {} {}",
                mp[err_v],
                mz[err_v]
            );
            assert_ne!(zoh.events_total(), pred.events_total());
        }
    }

    #[test]
    fn divergence_is_flagged_and_state_stays_finite() {
        // beta = 0 puts every joint in phase: |e^T phi| = 9 alpha far beyond the valid region
        let mut cfg = Config::default();
        cfg.gait.alpha = 0.5;
        cfg.gait.beta = 0.0;
        cfg.suppression.enabled = false;
        let r = run(cfg, 60.0);
        assert!(r.diverged.is_some(), "expected divergence");
        assert!(r.x.iter().all(|v| v.is_finite()));
        assert!(r.metrics.values().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn diverged_robot_resets_cleanly() {
        let mut cfg = Config::default();
        cfg.divergence.max_speed = 0.05;
        let mut r = run(cfg, 5.0);
        assert!(r.diverged.is_some());
        let t = r.t;
        r.step_n(100);
        assert_eq!(r.t, t, "a diverged robot does not move");
        r.reset(None, 0);
        assert!(r.diverged.is_none() && r.t == 0.0);
        r.step_n(10);
        assert!(r.t > 0.0);
    }

    #[test]
    fn gait_phase_is_integrated_so_omega_changes_do_not_jump() {
        let mut r = robot(Config::default());
        r.step_n(1000);
        let before = r.pd.clone();
        r.set_param("gait.omega", 2.5).unwrap();
        r.step();
        let jump = before
            .iter()
            .zip(&r.pd)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(jump < 1e-3, "reference jumped by {jump}");
    }

    #[test]
    fn joint_failures_lock_or_free_the_joint() {
        use crate::world::faults::JointFailure;
        for kind in [JointFailure::Lock, JointFailure::Limp] {
            let mut cfg = Config::default();
            cfg.faults.joint_failure = kind;
            cfg.faults.joint = 4;
            cfg.faults.time = 2.0;
            let mut r = robot(cfg);
            r.step_n(2000);
            assert_eq!(r.failure().0, JointFailure::None);
            // shortly after the failure (a limp joint can destabilise the loop later: the
            // paper's controller is not designed for it, and that is flagged as divergence)
            r.step_n(300);
            assert_eq!(r.failure(), (kind, 4));
            let i = r.idx;
            match kind {
                JointFailure::Lock => {
                    let held = r.fault.lock_angle.unwrap();
                    assert_eq!(r.x[i.phi().start + 4], held);
                    assert_eq!(r.x[i.v_phi().start + 4], 0.0);
                }
                _ => assert_eq!(r.u[4], 0.0),
            }
            assert!(r.diverged.is_none());
        }
    }

    #[test]
    fn set_param_rejects_bad_values_and_keeps_old() {
        let mut r = robot(Config::default());
        assert!(r.set_param("gait.alpha", 3.0).is_err());
        assert_eq!(r.get_param("gait.alpha").unwrap(), 0.06);
        assert!(r.set_param("gait.alpha", f64::NAN).is_err());
        assert!(r.set_param("nope", 1.0).is_err());
        r.set_param("trigger.eps", 2.0).unwrap();
        assert_eq!(r.get_param("trigger.eps").unwrap(), 2.0);
    }

    proptest::proptest! {
        /// The typed setter gives the parameters the JSON round trip of the section (its
        /// previous implementation) gives, bit for bit, and accepts exactly what the section's
        /// validation accepts.
        #[test]
        fn typed_setter_equals_the_json_patch_of_the_section(
            i in 0..crate::sim::params::N_PARAMS,
            v in proptest::prop_oneof![
                proptest::num::f64::NORMAL,
                -3.0..70.0f64,
                0.0..1e-3f64,
                proptest::sample::select(vec![0.0, 1.0, -0.0, 0.5, 2.0, 1e-300]),
            ],
        ) {
            let r = robot(Config::default());
            let spec = &crate::sim::params::PARAMS[i];
            let (section, field) = spec.key.split_once('.').unwrap();
            let json = |c: &ParamChange| match c {
                ParamChange::Gait(p) => serde_json::to_value(p),
                ParamChange::Suppression(p) => serde_json::to_value(p),
                ParamChange::Trigger(p) => serde_json::to_value(p),
                ParamChange::Heading(p) => serde_json::to_value(p),
                ParamChange::Current(p) => serde_json::to_value(p),
                ParamChange::Disturbance(p) => serde_json::to_value(p),
            }
            .unwrap();
            // the reference: the section as JSON with the field replaced, validated whole
            let mut cfg = serde_json::to_value(r.config()).unwrap();
            let old = cfg[section][field].clone();
            cfg[section][field] = if old.is_boolean() {
                serde_json::json!(v != 0.0)
            } else {
                serde_json::json!(v)
            };
            let reference = Config::from_json(&cfg.to_string());
            match r.prepare_param(spec.key, v) {
                Ok(change) => {
                    let want = reference.expect("the section's validation accepts it");
                    let want = serde_json::to_value(&want).unwrap();
                    proptest::prop_assert_eq!(&json(&change), &want[section]);
                    if let Some(x) = json(&change)[field].as_f64() {
                        proptest::prop_assert_eq!(x.to_bits(), v.to_bits());
                    }
                }
                Err(e) => {
                    // switches take only 0 and 1 (the JSON patch read any number as a switch)
                    let switch = old.is_boolean() && v != 0.0 && v != 1.0;
                    proptest::prop_assert!(switch || reference.is_err(), "{}: {}", spec.key, e);
                    proptest::prop_assert!(e.to_string().starts_with(spec.key), "{}", e);
                }
            }
        }
    }
}
