//! The closed-loop step in the order of the paper's Fig. 2 (see the module docs of
//! [`crate::sim::robot`]): guidance (Eq. 22-26), the gait reference (Eq. 27-28), the trigger
//! (Eq. 39-43), the controller (Eq. 36, 45, 48 or PD), the disturbance (Table 2), the plant
//! (Eq. 1), the observer (Eq. 19 or 18), divergence and the metrics.

use super::Robot;
use crate::control::controller::ControlInput;
use crate::control::observer::{Observer, ObserverKind};
use crate::control::trigger::ObserverUpdate;
use crate::guidance::path::rem_euclid_fast;
use crate::plant::simd::{finite4, finite_acc4};
use crate::world::faults::JointFailure;
use std::f64::consts::TAU;

/// What the two halves of [`Robot::step`] share.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepCtx {
    pub(crate) v_t: f64,
    pub(crate) event: bool,
    ideal: bool,
    pub(crate) failure: JointFailure,
}

/// What a pack already knows of a robot's step when it finishes it
/// ([`Robot::step_finish_checked`]).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PackChecks {
    /// The plant state passes [`crate::plant::model::Model::check_divergence`].
    pub(crate) plant_fine: bool,
    /// The observer's estimates are finite and not flagged (an observer pack tests its lanes'
    /// updates).
    pub(crate) observer_fine: bool,
    /// The observer errors' sums of the metrics ([`crate::sim::metrics::Sample::obs_err`]).
    pub(crate) obs_err: Option<[f64; 3]>,
}

impl Robot {
    /// Advance `n` steps (stops early once diverged).
    pub fn step_n(&mut self, n: usize) {
        for _ in 0..n {
            if self.book.diverged.is_some() {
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
            let p = &mut self.plant;
            p.x_prev.copy_from_slice(&p.x);
            self.model.rk4_step(
                &mut p.x,
                &p.u,
                &p.w,
                p.lin,
                self.cfg.dt,
                &mut p.d,
                &mut self.scratch,
            );
            self.step_end(ctx);
        }
    }

    /// Everything of [`Robot::step`] before the plant's RK4 step; `None` (and nothing done)
    /// for a diverged robot. Leaves the held torques `u`, the disturbance `w` and `lin` ready
    /// for the plant; the caller keeps the step's start in `x_prev` (a copy before the plant
    /// step, or, in a pack, which overwrites all of `x`, a swap of the two buffers).
    #[inline]
    pub(crate) fn step_begin(&mut self) -> Option<StepCtx> {
        self.step_begin_with(|_| {})
    }

    /// [`Robot::step_begin`]; at an event, `before_control` gets the observer before the
    /// controller reads its estimates (a pack that holds newer ones writes them back there).
    #[inline(always)]
    pub(crate) fn step_begin_with(
        &mut self,
        before_control: impl FnOnce(&mut Observer),
    ) -> Option<StepCtx> {
        if self.book.diverged.is_some() {
            return None;
        }
        let dt = self.cfg.dt;
        let i = self.idx;
        let t = self.clock.t;
        let x = &self.plant.x;
        let (px, py, theta) = (x[i.px()], x[i.py()], x[i.theta()]);
        let v_t = x[i.v_t()];
        if !self.cfg.current_schedule.is_empty() {
            // the current of this step (world::current); it overrides `current.*` set_param
            self.model.current = self.cfg.current_schedule.at(t, &self.cfg.current);
        }

        // 1-2: guidance (Eq. 22-26) and the gait reference (Eq. 27-28)
        let rf = &mut self.reference;
        rf.guid = self.guidance.update(&self.path, px, py, theta, dt);
        self.gait.reference(
            self.clock.psi,
            rf.guid.phi_0,
            &mut rf.phi_d,
            &mut rf.phi_d_dot,
            &mut rf.phi_d_ddot,
        );

        // 3: the sensor's trigger rule on y = phi (Eq. 39-43)
        let event = self.trigger.check(&self.plant.x[i.phi()], t, dt);
        self.windows.last_event = event;
        self.windows.events_total += u64::from(event);
        if event {
            before_control(&mut self.observer);
        }

        // 4: control evaluation on events only (Eq. 36, 45, 48 or PD)
        let ideal = self.observer.kind() == ObserverKind::None;
        if ideal {
            // the observer ablation: the controller sees the true state and disturbance
            let (phi, rest) = self.plant.x.split_at(i.phi().end);
            let v_phi = &rest[i.v_phi().start - i.phi().end..i.v_phi().end - i.phi().end];
            self.observer.set_truth(phi, v_phi, &self.plant.d);
        }
        if event {
            let rf = &self.reference;
            let inp = ControlInput {
                phi: self.observer.zhat_1(),
                v_phi: self.observer.zhat_2(),
                d_hat: self.observer.zhat_3(),
                phi_d: &rf.phi_d,
                phi_d_dot: &rf.phi_d_dot,
                phi_d_ddot: &rf.phi_d_ddot,
                v_t,
                dt_since_last: t - self.clock.last_eval_t,
            };
            self.controller.compute(&inp, &mut self.plant.u);
            self.clock.last_eval_t = t;
            self.windows.evaluations += 1;
        }
        let failure = self.fault.active(t);
        if failure == JointFailure::Limp {
            let j = self.fault.joint;
            let c = self.fault.params().limp_damping;
            self.plant.u[j] = if c > 0.0 {
                -c * self.plant.x[i.v_phi().start + j]
            } else {
                0.0
            };
        }

        // 5: disturbance (Table 2; the plant follows, then the observer in `step_end`)
        let p = &mut self.plant;
        p.lin = self.disturbance.sample(t, &mut p.w);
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
        let u = &self.plant.u;
        match self.trigger.params().observer_update {
            ObserverUpdate::Zoh => self.observer.step(y, u, ctx.v_t, self.cfg.dt, true),
            ObserverUpdate::OutputPredictor => {
                let y = ctx.event.then_some(y);
                self.observer
                    .step_output_predictor(y, u, ctx.v_t, self.cfg.dt);
            }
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
            let p = &mut self.plant;
            let angle = *self
                .fault
                .lock_angle
                .get_or_insert(p.x_prev[i.phi().start + j]);
            p.x[i.phi().start + j] = angle;
            p.x[i.v_phi().start + j] = 0.0;
        }
        !ideal
    }

    /// The last part of [`Robot::step_end`], after the observer's step: clocks, divergence,
    /// metrics.
    #[inline]
    pub(crate) fn step_finish(&mut self, ctx: StepCtx) {
        self.step_finish_checked(ctx, PackChecks::default());
    }

    /// [`Robot::step_finish`] with what a pack already knows of the step ([`PackChecks`]): the
    /// tests and sums it names are not repeated. With `observer_fine` or `obs_err` the
    /// observer's own estimates are not read (a pack may hold newer ones).
    #[inline]
    pub(crate) fn step_finish_checked(&mut self, ctx: StepCtx, checks: PackChecks) {
        let PackChecks {
            plant_fine,
            observer_fine,
            obs_err,
        } = checks;
        let StepCtx { v_t, .. } = ctx;
        let dt = self.cfg.dt;
        self.clock.t += dt;
        self.clock.psi = rem_euclid_fast(self.clock.psi + self.gait.params().0.omega * dt, TAU);
        self.gait.advance(dt);

        // 6: divergence
        let plant = if plant_fine {
            None
        } else {
            self.model
                .check_divergence(&self.plant.x, &self.cfg.divergence)
        };
        let reason = plant.or_else(|| {
            // branch-free passes (the common case: everything is finite)
            let o = &self.observer;
            let mut acc = finite_acc4([0.0; 4], &self.plant.u);
            let mut flagged = false;
            if !observer_fine {
                acc = finite_acc4(acc, o.estimates());
                flagged = !o.is_finite();
            }
            let finite = !flagged && finite4(acc);
            (!finite).then_some("non-finite controller or observer state")
        });
        if let Some(r) = reason {
            // frozen at the last finite state: the plant at the start of the step, the
            // observer's last finite estimates; a torque that overflowed is reported as 0
            let p = &mut self.plant;
            p.x.copy_from_slice(&p.x_prev);
            for u in &mut p.u {
                if !u.is_finite() {
                    *u = 0.0;
                }
            }
            self.book.diverged = Some(r);
            return;
        }

        // 7: metrics of the state at the start of the step (time t - dt); the ideal observer's
        // estimates are the true state the controller read, so its errors are 0 by definition
        let obs_err = if ctx.ideal { Some([0.0; 3]) } else { obs_err };
        self.record_step(v_t, obs_err);
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{robot, run};
    use super::*;
    use crate::control::controller::ControllerKind;
    use crate::control::trigger::TriggerKind;
    use crate::sim::config::Config;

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
            assert_eq!(a.plant.x, b.plant.x);
            if c.clock.t <= 1.0 + 1e-3 {
                assert_eq!(
                    c.plant.x, d.plant.x,
                    "before the switch at t = {}",
                    c.clock.t
                );
            }
        }
        let py = c.idx.py();
        // after 1 s in a 0.1 m/s current along +y, the robot has drifted about 0.1 m more in y
        let drift = c.plant.x[py] - d.plant.x[py];
        assert!((drift - 0.1).abs() < 0.05, "drift {drift}");
        // and a reset starts again from the schedule's value at t = 0
        c.reset(None, 0);
        assert_eq!(
            c.model.current,
            crate::plant::model::CurrentParams::default()
        );
    }

    /// The optimised numerics against the straightforward path on the default scenario
    /// (FTESO + NTSM, dynamic trigger, composite disturbance): `fast_math = false` runs libm
    /// everywhere; the two stay within a documented tolerance over 10 s of closed loop on every
    /// SIMD path the CPU runs, and on the `portable` path the AVX2 and the portable build of the
    /// unfused kernels agree to the last bit.
    #[test]
    fn fast_math_matches_libm_path_and_avx2_matches_portable() {
        use crate::plant::dispatch::{runnable, with_path, SimdPath};
        let steps = 10_000;
        let run = |fast_math: bool| {
            let mut r = robot(Config {
                fast_math,
                ..Config::default()
            });
            r.step_n(steps);
            r
        };
        // on every path the CPU runs: the portable one's unfused kernels, the FMA paths' fused
        for path in runnable() {
            let (fast, libm) = with_path(path, || (run(true), run(false)));
            assert!(fast.book.diverged.is_none() && libm.book.diverged.is_none());
            let worst = fast
                .state()
                .iter()
                .zip(libm.state())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-9,
                "{path:?}: fast vs libm state differ by {worst}"
            );
            assert_eq!(fast.windows.events_total, libm.windows.events_total);
        }
        let avx2 = with_path(SimdPath::Portable, || run(true));
        crate::plant::fastmath::set_force_portable(true);
        let portable = with_path(SimdPath::Portable, || run(true));
        crate::plant::fastmath::set_force_portable(false);
        let bits = |r: &Robot| r.state().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&avx2), bits(&portable));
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
                late_max = late_max.max(r.reference.guid.e_s.abs());
            }
        }
        assert!(r.book.diverged.is_none(), "{:?}", r.book.diverged);
        assert!(
            late_max < 0.1,
            "cross-track error after 30 s up to {late_max}"
        );
        let m = r.windows.metrics.values();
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
            let m = r.windows.metrics.values();
            let bound = if kind == ControllerKind::Pd {
                0.03
            } else {
                0.01
            };
            assert!(m[10] < bound, "{kind:?}: joint rmse {}", m[10]);
            assert!(r.book.diverged.is_none());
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
            assert_eq!(r.windows.evaluations, st.events);
            counts.push(st.events);
        }
        assert_eq!(counts[0], 20000);
        assert!(counts[0] > counts[1] && counts[1] > counts[2], "{counts:?}");
    }

    /// The ideal observer (`observer.kind = "none"`) reports observer errors of 0 (its estimates
    /// are the true state the controller reads), with the default disturbance and without;
    /// a real observer's errors stay positive.
    #[test]
    fn the_ideal_observer_has_no_observer_error() {
        use crate::sim::metrics::METRIC_NAMES;
        use crate::world::disturbance::DisturbanceKind;
        let errs = |r: &Robot| {
            let m = r.windows.metrics.values();
            ["obs_err_phi", "obs_err_vphi", "obs_err_d"]
                .map(|n| m[METRIC_NAMES.iter().position(|k| *k == n).unwrap()])
        };
        for dist in [DisturbanceKind::None, DisturbanceKind::Composite] {
            let mut c = Config::default();
            c.observer.kind = ObserverKind::None;
            c.disturbance.kind = dist;
            let r = run(c, 2.0);
            assert!(r.book.diverged.is_none());
            assert_eq!(errs(&r), [0.0; 3], "{dist:?}");
            assert!(r.windows.metrics.values().iter().all(|v| v.is_finite()));
        }
        let r = run(Config::default(), 2.0);
        assert!(errs(&r).iter().all(|&e| e > 0.0), "{:?}", errs(&r));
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
            assert_eq!(a.plant.x, b.plant.x);
            assert_eq!(a.windows.metrics.values(), b.windows.metrics.values());
            let zoh = run(cfg(obs, TriggerKind::Dynamic, ObserverUpdate::Zoh), 20.0);
            let pred = run(
                cfg(obs, TriggerKind::Dynamic, ObserverUpdate::OutputPredictor),
                20.0,
            );
            let (mz, mp) = (zoh.windows.metrics.values(), pred.windows.metrics.values());
            assert!(pred.book.diverged.is_none());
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
        assert!(r.book.diverged.is_some(), "expected divergence");
        assert!(r.plant.x.iter().all(|v| v.is_finite()));
        assert!(r.windows.metrics.values().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn gait_phase_is_integrated_so_omega_changes_do_not_jump() {
        let mut r = robot(Config::default());
        r.step_n(1000);
        let before = r.reference.phi_d.clone();
        r.set_param("gait.omega", 2.5).unwrap();
        r.step();
        let jump = before
            .iter()
            .zip(&r.reference.phi_d)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(jump < 1e-3, "reference jumped by {jump}");
    }

    #[test]
    fn joint_failures_lock_or_free_the_joint() {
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
                    assert_eq!(r.plant.x[i.phi().start + 4], held);
                    assert_eq!(r.plant.x[i.v_phi().start + 4], 0.0);
                }
                _ => assert_eq!(r.plant.u[4], 0.0),
            }
            assert!(r.book.diverged.is_none());
        }
    }

    #[test]
    fn a_damped_limp_joint_gets_the_passive_torque() {
        let mut cfg = Config::default();
        cfg.faults.joint_failure = JointFailure::Limp;
        cfg.faults.joint = 4;
        cfg.faults.time = 1.0;
        cfg.faults.limp_damping = 0.5;
        let mut r = robot(cfg.clone());
        r.step_n(1500);
        let i = r.idx;
        let v = r.plant.x[i.v_phi().start + 4];
        assert!(v != 0.0);
        let _ = r.step_begin().unwrap();
        assert_eq!(r.plant.u[4], -0.5 * v);
        // the same robot with a free joint differs from the failure time on, not before
        let mut damped = robot(cfg.clone());
        cfg.faults.limp_damping = 0.0;
        let mut free = robot(cfg);
        damped.step_n(999);
        free.step_n(999);
        assert_eq!(free.plant.x, damped.plant.x);
        damped.step_n(200);
        free.step_n(200);
        assert_ne!(free.plant.x, damped.plant.x);
        let e = {
            let mut c = Config::default();
            c.faults.limp_damping = -1.0;
            c.validate().unwrap_err().to_string()
        };
        assert!(e.contains("faults.limp_damping"), "{e}");
    }
}
