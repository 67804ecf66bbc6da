//! Save and restore one robot exactly: every piece of mutable state, with its configuration.
//!
//! A snapshot holds the robot's own configuration (robots of a batch may have been
//! reconfigured), the per-robot parameters set since (gait, suppression, trigger, heading,
//! current, disturbance), and the dynamic state of every component including the random streams.
//! Everything derived from the configuration (model constants, solver coefficients, the path
//! table) is rebuilt on restore, so a restored robot continues bit-identically.

use super::Robot;
use crate::control::gait::{GaitParams, GaitSmoothing, SuppressionParams};
use crate::control::trigger::{TriggerParams, TriggerState};
use crate::error::{Error, Result};
use crate::guidance::los::{GuidanceOutput, HeadingParams};
use crate::guidance::path::Path;
use crate::plant::model::CurrentParams;
use crate::sim::config::Config;
use crate::sim::metrics::{HeadOscillation, Metrics};
use crate::world::disturbance::{DisturbanceParams, LinearDisturbance};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Divergence reasons the core produces (a restored reason maps back to one of these).
const REASONS: [&str; 6] = [
    "non-finite state",
    "speed beyond divergence.max_speed",
    "joint angle beyond divergence.max_joint_angle",
    "joint rate beyond divergence.max_joint_rate",
    "position beyond divergence.max_position",
    "non-finite controller or observer state",
];

/// The complete state of one robot (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotSnapshot {
    cfg: Config,
    gait: GaitParams,
    suppression: SuppressionParams,
    trigger_params: TriggerParams,
    heading: HeadingParams,
    current: CurrentParams,
    disturbance_params: DisturbanceParams,
    x: Vec<f64>,
    x_prev: Vec<f64>,
    t: f64,
    psi: f64,
    u: Vec<f64>,
    w: Vec<f64>,
    lin: LinearDisturbance,
    d: Vec<f64>,
    pd: Vec<f64>,
    pd_dot: Vec<f64>,
    pd_ddot: Vec<f64>,
    last_eval_t: f64,
    guid: GuidanceOutput,
    last_event: bool,
    evaluations: u64,
    events_total: u64,
    diverged: Option<String>,
    metrics: Metrics,
    metrics_t0: f64,
    interval_metrics: Metrics,
    /// `None` in a snapshot written before the filter existed: restored as freshly reset.
    #[serde(default)]
    head_osc: Option<HeadOscillation>,
    interval_t0: f64,
    interval_events0: u64,
    prev_s: f64,
    progress: f64,
    episodes: u64,
    /// A named struct encodes as the tuple `(alpha_eff, beta_eff, weights_eff, settled)` did.
    gait_smoothing: GaitSmoothing,
    guidance_internal: (f64, f64),
    observer: (Vec<f64>, Vec<f64>, Vec<f64>),
    /// The observer's inter-sample output prediction (`trigger.observer_update =
    /// "output_predictor"`).
    observer_y_pred: Vec<f64>,
    controller: Vec<f64>,
    sliding: Vec<f64>,
    controller_guarded: usize,
    trigger: TriggerState,
    disturbance_rng: ChaCha8Rng,
    fault_rng: ChaCha8Rng,
    fault: (usize, f64, Option<f64>),
}

impl RobotSnapshot {
    /// The robot's configuration.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// Compact binary encoding (postcard; exact for every f64, infinities included).
    pub fn to_bytes(&self) -> Vec<u8> {
        postcard::to_allocvec(self).expect("snapshot encodes")
    }

    /// Decode [`RobotSnapshot::to_bytes`]; corrupt input is an error, never a panic.
    pub fn from_bytes(bytes: &[u8]) -> Result<RobotSnapshot> {
        postcard::from_bytes(bytes)
            .map_err(|e| Error::Invalid(format!("robot snapshot could not be decoded: {e}")))
    }
}

impl Robot {
    /// Everything needed to rebuild this robot exactly.
    pub fn snapshot(&self) -> RobotSnapshot {
        let (gp, sp) = self.gait.params();
        RobotSnapshot {
            cfg: (*self.cfg).clone(),
            gait: gp.clone(),
            suppression: sp.clone(),
            trigger_params: self.trigger.params().clone(),
            heading: self.heading.clone(),
            current: self.model.current.clone(),
            disturbance_params: self.disturbance.params().clone(),
            x: self.plant.x.clone(),
            x_prev: self.plant.x_prev.clone(),
            t: self.clock.t,
            psi: self.clock.psi,
            u: self.plant.u.clone(),
            w: self.plant.w.clone(),
            lin: self.plant.lin,
            d: self.plant.d.clone(),
            pd: self.reference.phi_d.clone(),
            pd_dot: self.reference.phi_d_dot.clone(),
            pd_ddot: self.reference.phi_d_ddot.clone(),
            last_eval_t: self.clock.last_eval_t,
            guid: self.reference.guid,
            last_event: self.windows.last_event,
            evaluations: self.windows.evaluations,
            events_total: self.windows.events_total,
            diverged: self.book.diverged.map(str::to_string),
            metrics: self.windows.metrics.clone(),
            metrics_t0: self.windows.metrics_t0,
            interval_metrics: self.windows.interval.clone(),
            head_osc: Some(self.windows.head_osc.clone()),
            interval_t0: self.windows.interval_t0,
            interval_events0: self.windows.interval_events0,
            prev_s: self.book.prev_s,
            progress: self.book.progress,
            episodes: self.book.episodes,
            gait_smoothing: self.gait.smoothing_state(),
            guidance_internal: (self.guidance.s_star(), self.guidance.y_int()),
            observer: (
                self.observer.zhat_1().to_vec(),
                self.observer.zhat_2().to_vec(),
                self.observer.zhat_3().to_vec(),
            ),
            observer_y_pred: self.observer.y_pred().to_vec(),
            controller: self.controller.state().to_vec(),
            sliding: self.controller.sliding().to_vec(),
            controller_guarded: self.controller.guarded(),
            trigger: self.trigger.state(),
            disturbance_rng: self.disturbance.rng().clone(),
            fault_rng: self.fault.rng().clone(),
            fault: (self.fault.joint, self.fault.time, self.fault.lock_angle),
        }
    }

    /// Rebuild a robot from a snapshot. `path` may be passed when it is known to be the one of
    /// `snap`'s configuration (a batch shares it); otherwise it is rebuilt.
    pub fn restore(snap: &RobotSnapshot, path: Option<Arc<Path>>, index: u64) -> Result<Robot> {
        snap.cfg.validate()?;
        let path = match path {
            Some(p) => p,
            None => Arc::new(Path::new(&snap.cfg.path)?),
        };
        let mut r = Robot::new(Arc::new(snap.cfg.clone()), path, 0, index)?;
        let n = r.n_joints();
        let bad = |what: &str| Error::Invalid(format!("robot snapshot: {what} has the wrong size"));
        let lens_ok = [
            snap.u.len(),
            snap.w.len(),
            snap.d.len(),
            snap.pd.len(),
            snap.pd_dot.len(),
            snap.pd_ddot.len(),
            snap.gait_smoothing.weights_eff.len(),
            snap.observer.0.len(),
            snap.observer.1.len(),
            snap.observer.2.len(),
            snap.observer_y_pred.len(),
            snap.sliding.len(),
        ]
        .iter()
        .all(|&l| l == n);
        let len = r.plant.x.len();
        if !lens_ok || snap.x.len() != len || snap.x_prev.len() != len {
            return Err(bad("a joint or state vector"));
        }
        snap.gait.validate("gait")?;
        snap.suppression.validate("suppression")?;
        snap.trigger_params.validate("trigger")?;
        snap.heading.validate("heading")?;
        snap.current.validate("current")?;
        snap.disturbance_params.validate("disturbance")?;
        r.gait.set_params(&snap.gait, &snap.suppression);
        r.gait.set_smoothing_state(&snap.gait_smoothing);
        r.trigger.set_params(&snap.trigger_params)?;
        r.trigger.set_state(&snap.trigger)?;
        r.guidance.set_heading(&snap.heading);
        r.heading = snap.heading.clone();
        r.guidance
            .set_internal(snap.guidance_internal.0, snap.guidance_internal.1);
        r.model.current = snap.current.clone();
        r.disturbance.set_params(&snap.disturbance_params);
        r.disturbance.set_rng(snap.disturbance_rng.clone());
        r.fault.set_rng(snap.fault_rng.clone());
        (r.fault.joint, r.fault.time, r.fault.lock_angle) = snap.fault;
        if r.fault.joint >= n.max(1) {
            return Err(bad("the failed joint index"));
        }
        r.observer
            .set_state(&snap.observer.0, &snap.observer.1, &snap.observer.2);
        r.observer.set_y_pred(&snap.observer_y_pred);
        r.controller.set_state(&snap.controller)?;
        r.controller.set_sliding(&snap.sliding);
        r.controller.set_guarded(snap.controller_guarded)?;
        let p = &mut r.plant;
        p.x.clone_from(&snap.x);
        p.x_prev.clone_from(&snap.x_prev);
        p.u.clone_from(&snap.u);
        p.w.clone_from(&snap.w);
        p.lin = snap.lin;
        p.d.clone_from(&snap.d);
        r.clock.t = snap.t;
        r.clock.psi = snap.psi;
        r.clock.last_eval_t = snap.last_eval_t;
        let rf = &mut r.reference;
        rf.phi_d.clone_from(&snap.pd);
        rf.phi_d_dot.clone_from(&snap.pd_dot);
        rf.phi_d_ddot.clone_from(&snap.pd_ddot);
        rf.guid = snap.guid;
        let w = &mut r.windows;
        w.last_event = snap.last_event;
        w.evaluations = snap.evaluations;
        w.events_total = snap.events_total;
        w.metrics = snap.metrics.clone();
        w.metrics_t0 = snap.metrics_t0;
        w.interval = snap.interval_metrics.clone();
        if let Some(h) = &snap.head_osc {
            if h.shape() != w.head_osc.shape() {
                return Err(bad("the head-oscillation ring"));
            }
            w.head_osc = h.clone();
        }
        w.interval_t0 = snap.interval_t0;
        w.interval_events0 = snap.interval_events0;
        r.book.diverged = snap.diverged.as_deref().map(|s| {
            REASONS
                .iter()
                .copied()
                .find(|&k| k == s)
                .unwrap_or("diverged (restored from a snapshot)")
        });
        r.book.prev_s = snap.prev_s;
        r.book.progress = snap.progress;
        r.book.episodes = snap.episodes;
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::controller::ControllerKind;
    use crate::world::disturbance::DisturbanceKind;
    use crate::world::faults::JointFailure;

    fn run_pair(cfg: Config) {
        let path = Arc::new(Path::new(&cfg.path).unwrap());
        let mut a = Robot::new(Arc::new(cfg), path, 3, 2).unwrap();
        a.step_n(1500);
        a.set_param("gait.alpha", 0.1).unwrap();
        a.step_n(10);
        let bytes = a.snapshot().to_bytes();
        let snap = RobotSnapshot::from_bytes(&bytes).unwrap();
        let mut b = Robot::restore(&snap, None, 2).unwrap();
        assert_eq!(
            a.snapshot(),
            b.snapshot(),
            "restore reproduces the snapshot"
        );
        a.step_n(1500);
        b.step_n(1500);
        assert_eq!(a.plant.x, b.plant.x);
        assert_eq!(a.windows.metrics.values(), b.windows.metrics.values());
        assert_eq!(a.snapshot(), b.snapshot(), "and continues bit-identically");
    }

    #[test]
    fn restored_robot_continues_bit_identically() {
        run_pair(Config::default());
        let mut c = Config::default();
        c.disturbance.kind = DisturbanceKind::External;
        c.controller.kind = ControllerKind::Ref2;
        c.faults.joint_failure = JointFailure::Lock;
        c.faults.time = 1.0;
        run_pair(c);
        // the observer's output prediction is part of the state
        let mut c = Config::default();
        c.trigger.observer_update = crate::control::trigger::ObserverUpdate::OutputPredictor;
        run_pair(c);
    }

    /// The gait's smoothing state encodes as the tuple `(alpha_eff, beta_eff, weights_eff,
    /// settled)` of earlier snapshots, so their bytes still decode.
    #[test]
    fn gait_smoothing_encodes_as_its_tuple() {
        let s = GaitSmoothing {
            alpha_eff: 0.06,
            beta_eff: -1.5,
            weights_eff: vec![0.25, 1.0, f64::MIN_POSITIVE],
            settled: true,
        };
        let tuple = (s.alpha_eff, s.beta_eff, s.weights_eff.clone(), s.settled);
        let bytes = postcard::to_allocvec(&tuple).unwrap();
        assert_eq!(postcard::to_allocvec(&s).unwrap(), bytes);
        assert_eq!(postcard::from_bytes::<GaitSmoothing>(&bytes).unwrap(), s);
    }

    #[test]
    fn bad_snapshots_are_rejected() {
        let cfg = Config::default();
        let path = Arc::new(Path::new(&cfg.path).unwrap());
        let r = Robot::new(Arc::new(cfg), path, 0, 0).unwrap();
        let mut s = r.snapshot();
        s.u.pop();
        assert!(Robot::restore(&s, None, 0).is_err());
        let mut s = r.snapshot();
        s.observer_y_pred.pop();
        assert!(Robot::restore(&s, None, 0).is_err());
        let mut s = r.snapshot();
        s.gait.alpha = 9.0;
        assert!(Robot::restore(&s, None, 0).is_err());
    }
}
