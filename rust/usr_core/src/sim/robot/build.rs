//! Construction, reset and reconfiguration of a robot.

use super::{Bookkeeping, Clock, MetricWindows, PlantState, Reference, Robot};
use crate::control::controller::{self, Controller};
use crate::control::gait::Gait;
use crate::control::observer::{self, Observer};
use crate::control::trigger::Trigger;
use crate::error::Result;
use crate::guidance::los::{Guidance, GuidanceOutput};
use crate::guidance::path::{AheadKept, Path};
use crate::plant::model::{Model, ModelScratch};
use crate::sim::config::{Config, InitialState};
use crate::sim::metrics::{HeadOscillation, Metrics};
use crate::world::disturbance::{Disturbance, LinearDisturbance};
use crate::world::faults::Fault;
use std::sync::Arc;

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
        let trigger = Trigger::new(n, &c.trigger)?.with_fast_math(c.fast_math);
        let guidance = Guidance::new(
            &c.guidance,
            &c.heading,
            c.robot.n_links,
            c.robot.l,
            c.robot.phi0_max_liljeback(),
        )
        .with_fast_math(c.fast_math);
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
            plant: PlantState {
                x: vec![0.0; idx.len()],
                x_prev: vec![0.0; idx.len()],
                u: vec![0.0; n],
                w: vec![0.0; n],
                lin: LinearDisturbance::default(),
                d: vec![0.0; n],
            },
            clock: Clock::default(),
            reference: Reference {
                guid: GuidanceOutput::default(),
                phi_d: vec![0.0; n],
                phi_d_dot: vec![0.0; n],
                phi_d_ddot: vec![0.0; n],
            },
            windows: MetricWindows {
                metrics: Metrics::new(n, &c.metrics),
                metrics_t0: 0.0,
                interval: Metrics::new(n, &c.metrics),
                head_osc: HeadOscillation::new(&c.metrics, c.dt),
                interval_t0: 0.0,
                interval_events0: 0,
                evaluations: 0,
                events_total: 0,
                last_event: false,
            },
            book: Bookkeeping::default(),
            ahead: AheadKept::default(),
            model,
            idx,
            path,
            cfg,
        };
        r.reset_state();
        Ok(r)
    }

    /// Return to the configured initial state (Table 3 / `initial`). With `seed`, the noise
    /// stream restarts at `(seed, index)`; without, it continues (so successive episodes differ
    /// but stay reproducible). Per-robot parameters set with [`Robot::set_param`] are kept.
    pub fn reset(&mut self, seed: Option<u64>, index: u64) {
        if let Some(s) = seed {
            self.disturbance.reseed(s, index);
            self.fault.reseed(s, index);
        }
        self.book.episodes += 1;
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
        let p = &mut self.plant;
        // Table 3's velocities are world-frame; v_t, v_n are relative to the water
        self.model.initial_state(&mut p.x, px, py, vx, vy, theta);
        p.x_prev.copy_from_slice(&p.x);
        p.u.iter_mut().for_each(|v| *v = 0.0);
        p.d.iter_mut().for_each(|v| *v = 0.0);
        p.w.iter_mut().for_each(|v| *v = 0.0);
        p.lin = LinearDisturbance::default();
        self.clock = Clock::default();
        let n = p.u.len();
        let zeros = vec![0.0; n];
        self.observer.reset(&zeros, &zeros, &zeros);
        self.controller.reset();
        self.trigger.reset();
        self.guidance.reset(&self.path, px, py);
        // guidance at the initial state (dt = 0 leaves the integral state untouched), so the
        // first recorded sample already has its cross-track error
        self.reference.guid = self.guidance.update(&self.path, px, py, theta, 0.0);
        self.book.prev_s = self.reference.guid.s;
        self.book.diverged = None;
        self.book.progress = 0.0;
        let w = &mut self.windows;
        w.last_event = false;
        w.evaluations = 0;
        w.events_total = 0;
        w.metrics.clear();
        w.metrics_t0 = 0.0;
        w.interval.clear();
        w.head_osc.reset();
        w.interval_t0 = 0.0;
        w.interval_events0 = 0;
        self.gait.snap();
        self.fault.draw(n);
        // the reference at t = 0 (for observers of the state before the first step)
        let rf = &mut self.reference;
        self.gait.reference(
            self.clock.psi,
            rf.guid.phi_0,
            &mut rf.phi_d,
            &mut rf.phi_d_dot,
            &mut rf.phi_d_ddot,
        );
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
        fresh.book.episodes = self.book.episodes + 1;
        fresh.reset_state();
        *self = fresh;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::run;
    use super::*;

    #[test]
    fn diverged_robot_resets_cleanly() {
        let mut cfg = Config::default();
        cfg.divergence.max_speed = 0.05;
        let mut r = run(cfg, 5.0);
        assert!(r.book.diverged.is_some());
        let t = r.clock.t;
        r.step_n(100);
        assert_eq!(r.clock.t, t, "a diverged robot does not move");
        r.reset(None, 0);
        assert!(r.book.diverged.is_none() && r.clock.t == 0.0);
        r.step_n(10);
        assert!(r.clock.t > 0.0);
    }
}
