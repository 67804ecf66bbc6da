//! The vector environment's step in the core: K robots of a [`Batch`] driven by normalised
//! actions, with the observation, the built-in rewards, termination and truncation, the three
//! autoreset modes and the episode statistics computed here, written into caller-owned buffers.
//!
//! One decision is [`VecEnv::step`]: validate and map the actions onto the controller's
//! parameters ([`actions`]), step every robot one decision interval, then per robot compute the
//! interval's event rate, reward terms ([`reward`]), flags and observation ([`observation`]),
//! and reset finished robots from their queued scenario ([`VecEnv::queue`]) as the autoreset
//! mode says. Scenarios are drawn outside (the Python layer's per-env generators define what a
//! seed means); the queue holds each env's next episode, parsed and validated in advance.

pub mod actions;
pub mod episode;
pub mod observation;
pub mod reward;

use crate::error::{Error, Result};
use crate::guidance::path::{Path, PathKind};
use crate::sim::batch::Batch;
use crate::sim::config::Config;
use crate::sim::metrics::METRIC_NAMES;
use actions::ActionMap;
use episode::{Autoreset, Episode, Limits};
use observation::ObsInputs;
use reward::RewardSpec;
use std::sync::Arc;

/// Names of the per-step record (one row per env), in order. Flags are 0.0 or 1.0.
pub const STEP_FIELDS: [&str; 15] = [
    "reward_progress",
    "reward_cross_track",
    "reward_head",
    "reward_events",
    "reward_effort",
    "e_s",
    "speed_along_path",
    "head_swing_rms",
    "event_rate",
    "torque_rms",
    "diverged",
    "off_track",
    "success",
    "action_clipped",
    "t",
];

/// The columns of [`STEP_FIELDS`] that hold flags (1.0 or 0.0): `diverged`, `off_track`,
/// `success` and `action_clipped`.
pub const STEP_FLAGS: std::ops::Range<usize> = 10..14;

/// Counters appended to the episode metrics ([`METRIC_NAMES`]) in the episode record.
pub const EPISODE_COUNTS: [&str; 4] = ["events", "evaluations", "steps", "min_interval_steps"];

/// Width of the episode record: the metrics, the counters, then return, decisions, time.
pub const EPISODE_WIDTH: usize = METRIC_NAMES.len() + EPISODE_COUNTS.len() + 3;

/// Fields of the reset record: time, cross-track error and failed joint after the last reset.
pub const RESET_FIELDS: [&str; 3] = ["t", "e_s", "failed_joint"];

/// The constants of an environment.
#[derive(Clone, Debug)]
pub struct EnvSpec {
    /// The action map.
    pub actions: ActionMap,
    /// The reward.
    pub reward: RewardSpec,
    /// Integration steps per decision.
    pub n_inner_steps: usize,
    /// Episode limits.
    pub limits: Limits,
    /// Look-ahead of the curvature observation, m.
    pub curvature_horizon: f64,
    /// Joint slots of the observation.
    pub n_max: usize,
    /// Autoreset mode.
    pub autoreset: Autoreset,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct EnvSnapshot {
    episodes: Vec<Episode>,
    queue: Vec<Option<(Config, u64)>>,
    live: Vec<bool>,
}

/// An env's next episode, ready to start.
#[derive(Clone)]
pub struct Queued {
    cfg: Arc<Config>,
    path: Arc<Path>,
    seed: u64,
}

/// Buffers one step writes (each `K` rows; the caller allocates them once).
pub struct StepOut<'a> {
    /// Observations, `K * obs_dim`.
    pub obs: &'a mut [f32],
    /// SAME_STEP: the observation before the reset of envs reset in this step.
    pub final_obs: &'a mut [f32],
    /// Rewards.
    pub reward: &'a mut [f64],
    /// Terminated flags.
    pub terminated: &'a mut [bool],
    /// Truncated flags.
    pub truncated: &'a mut [bool],
    /// The per-step record, `K * STEP_FIELDS.len()`.
    pub record: &'a mut [f64],
    /// The episode record, `K * EPISODE_WIDTH`, written for every env when any episode ended.
    pub episode: &'a mut [f64],
    /// Envs reset (from their queue) in this call.
    pub reset: &'a mut [bool],
    /// The reset record, `K * RESET_FIELDS.len()` (every env's current values).
    pub reset_info: &'a mut [f64],
}

/// What a step did, beyond the buffers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepSummary {
    /// Some episode ended (the episode record is fresh).
    pub any_done: bool,
    /// Some env was reset.
    pub any_reset: bool,
}

/// One env's prepared step: new parameters, live, the changes to apply (none where the
/// parameters stay, [`actions::prepare`]).
type PreparedRow = ([f64; 8], bool, [Option<crate::sim::robot::ParamChange>; 3]);

/// The environment state over a batch.
pub struct VecEnv {
    spec: EnvSpec,
    episodes: Vec<Episode>,
    queue: Vec<Option<Queued>>,
    live: Vec<bool>,
    clipped: Vec<bool>,
    changes: Vec<PreparedRow>,
    active: Vec<bool>,
    /// Every env (the mask of an unmasked step).
    all: Vec<bool>,
    dt: f64,
}

impl VecEnv {
    /// An environment over `k` robots of configuration `base` (the action ranges are checked
    /// against it; each episode's scenario comes with [`VecEnv::queue`]).
    pub fn new(spec: EnvSpec, k: usize, base: &Config) -> Result<VecEnv> {
        spec.actions.check_ends(base)?;
        let dt = base.dt;
        let l = spec.limits;
        if !(l.max_episode_time > 0.0 && l.max_cross_track > 0.0 && l.max_episode_steps >= 1) {
            return Err(Error::Invalid(
                "env limits must be positive (max_episode_time, max_cross_track, max_episode_steps)".into(),
            ));
        }
        if spec.n_inner_steps == 0
            || spec.curvature_horizon.is_nan()
            || spec.curvature_horizon < 0.0
        {
            return Err(Error::Invalid(
                "n_inner_steps must be >= 1 and curvature_horizon >= 0".into(),
            ));
        }
        Ok(VecEnv {
            spec,
            episodes: vec![Episode::default(); k],
            queue: vec![None; k],
            live: vec![true; k],
            clipped: vec![false; k],
            changes: vec![([0.0; 8], true, [None, None, None]); k],
            active: vec![true; k],
            all: vec![true; k],
            dt,
        })
    }

    /// The constants.
    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    /// Whether there are no envs (never).
    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    /// Observation length.
    pub fn obs_dim(&self) -> usize {
        observation::obs_dim(self.spec.n_max)
    }

    /// The episode state of env `i`.
    pub fn episode(&self, i: usize) -> &Episode {
        &self.episodes[i]
    }

    /// Set env `i`'s next episode: its config (validated now, its path built now) and the seed
    /// its streams restart from (stream 0).
    pub fn queue(&mut self, i: usize, cfg: Config, seed: u64) -> Result<()> {
        if i >= self.len() {
            return Err(Error::Invalid(format!(
                "env index must be in [0, {}), got {i}",
                self.len()
            )));
        }
        cfg.validate()?;
        if cfg.robot.n_links - 1 > self.spec.n_max {
            return Err(Error::Invalid(format!(
                "robot.n_links = {} exceeds the observation's joint slots + 1 = {}",
                cfg.robot.n_links,
                self.spec.n_max + 1
            )));
        }
        let path = Arc::new(Path::new(&cfg.path)?);
        self.queue[i] = Some(Queued {
            cfg: Arc::new(cfg),
            path,
            seed,
        });
        Ok(())
    }

    /// The episode states and queues as bytes (the batch saves its robots itself);
    /// [`VecEnv::load_state`] restores them.
    pub fn save_state(&self) -> Vec<u8> {
        let snap = EnvSnapshot {
            episodes: self.episodes.clone(),
            queue: self
                .queue
                .iter()
                .map(|q| q.as_ref().map(|q| ((*q.cfg).clone(), q.seed)))
                .collect(),
            live: self.live.clone(),
        };
        postcard::to_allocvec(&snap).expect("env state encodes")
    }

    /// Restore [`VecEnv::save_state`] bytes of an env with as many envs (an error, never a
    /// panic, for corrupt bytes; nothing changes then).
    pub fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let snap: EnvSnapshot = postcard::from_bytes(bytes)
            .map_err(|e| Error::Invalid(format!("env state could not be decoded: {e}")))?;
        let k = self.len();
        if snap.episodes.len() != k || snap.queue.len() != k || snap.live.len() != k {
            return Err(Error::Invalid(format!(
                "env state holds {} envs, this env has {k}",
                snap.episodes.len()
            )));
        }
        let mut queue = Vec::with_capacity(k);
        for q in snap.queue {
            queue.push(match q {
                Some((cfg, seed)) => {
                    cfg.validate()?;
                    let path = Arc::new(Path::new(&cfg.path)?);
                    Some(Queued {
                        cfg: Arc::new(cfg),
                        path,
                        seed,
                    })
                }
                None => None,
            });
        }
        self.episodes = snap.episodes;
        self.queue = queue;
        self.live = snap.live;
        Ok(())
    }

    /// Whether env `i` has a queued episode.
    pub fn is_queued(&self, i: usize) -> bool {
        self.queue[i].is_some()
    }

    fn start_episode(&mut self, batch: &mut Batch, i: usize) -> Result<()> {
        let q = self.queue[i]
            .take()
            .ok_or_else(|| Error::Invalid(format!("env {i} has no queued scenario to reset to")))?;
        let open = q.cfg.path.kind != PathKind::Circle;
        batch.reconfigure_prepared(i, q.cfg, q.path, Some(q.seed), Some(0))?;
        let params = actions::read_params(&batch.robots()[i]);
        self.episodes[i] = Episode::start(params, open);
        Ok(())
    }

    fn observe(&self, batch: &mut Batch, i: usize, out: &mut [f32]) {
        let e = &self.episodes[i];
        let inp = ObsInputs {
            speed: e.speed,
            event_rate: e.event_rate,
            params: observation::params_normalised(&self.spec.actions, &e.params, &e.params_obs),
            curvature_horizon: self.spec.curvature_horizon,
        };
        let d = self.obs_dim();
        observation::write(
            &mut batch.robots_mut()[i],
            &inp,
            self.spec.n_max,
            &mut out[i * d..(i + 1) * d],
        );
    }

    fn write_reset_info(batch: &Batch, out: &mut [f64]) {
        for (i, r) in batch.robots().iter().enumerate() {
            let row = &mut out[i * 3..i * 3 + 3];
            row[0] = r.time();
            row[1] = r.guidance_output().e_s;
            row[2] = r.failure().1 as f64;
        }
    }

    /// Reset the envs in `mask` from their queues (every env must be queued) and write every
    /// env's observation and the reset record. Clears their pending NEXT_STEP resets.
    pub fn reset(
        &mut self,
        batch: &mut Batch,
        mask: &[bool],
        obs: &mut [f32],
        reset_info: &mut [f64],
    ) -> Result<()> {
        self.check_sizes(batch, mask.len())?;
        for (i, &m) in mask.iter().enumerate() {
            if m && self.queue[i].is_none() {
                return Err(Error::Invalid(format!("env {i} has no queued scenario")));
            }
        }
        for (i, &m) in mask.iter().enumerate() {
            if m {
                self.start_episode(batch, i)?;
            }
        }
        for i in 0..self.len() {
            self.observe(batch, i, obs);
        }
        Self::write_reset_info(batch, reset_info);
        Ok(())
    }

    fn check_sizes(&self, batch: &Batch, n: usize) -> Result<()> {
        if batch.len() != self.len() || n != self.len() {
            return Err(Error::Invalid(format!(
                "env has {} envs, batch {} robots, input {n} rows",
                self.len(),
                batch.len()
            )));
        }
        Ok(())
    }

    /// The first part of a step: validate the actions (`K * dim`, row-major; finite), map them
    /// onto the parameters of the live envs (clipped to [-1, 1]), set them on every robot, and
    /// start the robots' interval metrics. `clipped` receives which rows were clipped. Nothing
    /// changes on error.
    pub fn begin(&mut self, batch: &mut Batch, acts: &[f64], clipped: &mut [bool]) -> Result<()> {
        let all = std::mem::take(&mut self.all);
        let r = self.begin_masked(batch, acts, &all, clipped);
        self.all = all;
        r
    }

    /// [`VecEnv::begin`] for the envs where `active` is true (the rows of the others are
    /// ignored; those envs keep their state until a step that includes them).
    pub fn begin_masked(
        &mut self,
        batch: &mut Batch,
        acts: &[f64],
        active: &[bool],
        clipped: &mut [bool],
    ) -> Result<()> {
        let (k, a) = (self.len(), self.spec.actions.dim());
        self.check_sizes(batch, clipped.len())?;
        self.check_sizes(batch, active.len())?;
        if acts.len() != k * a {
            return Err(Error::Invalid(format!(
                "actions must have shape ({k}, {a}), got {} values",
                acts.len()
            )));
        }
        let bad: Vec<usize> = (0..k)
            .filter(|&i| active[i] && acts[i * a..(i + 1) * a].iter().any(|v| !v.is_finite()))
            .collect();
        if !bad.is_empty() {
            return Err(Error::Invalid(format!(
                "actions must be finite, got NaN or inf (env {bad:?})"
            )));
        }
        if self.spec.autoreset != Autoreset::Disabled {
            for (i, (&m, q)) in active.iter().zip(&self.queue).enumerate() {
                if m && q.is_none() {
                    return Err(Error::Invalid(format!(
                        "env {i} has no queued scenario (autoreset needs one)"
                    )));
                }
            }
        }
        let next_step = self.spec.autoreset == Autoreset::NextStep;
        let amap = &self.spec.actions;
        // every active env's row is written before the second pass reads it
        let mut changes = std::mem::take(&mut self.changes);
        for i in 0..k {
            if !active[i] {
                clipped[i] = false;
                continue;
            }
            let row = &acts[i * a..(i + 1) * a];
            clipped[i] = row.iter().any(|v| v.abs() > 1.0);
            let live = !(next_step && self.episodes[i].pending_reset);
            let mut p = self.episodes[i].params;
            if live {
                for (&c, &v) in amap.columns.iter().zip(row) {
                    p[c] = amap.to_physical(c, v);
                }
            }
            match actions::prepare(&batch.robots()[i], amap, &p) {
                Ok(ch) => changes[i] = (p, live, ch),
                Err(e) => {
                    self.changes = changes;
                    return Err(e);
                }
            }
        }
        for (i, (row, r)) in changes.iter_mut().zip(batch.robots_mut()).enumerate() {
            if !active[i] {
                continue;
            }
            let ch = &mut row.2;
            if ch.iter().any(Option::is_some) {
                actions::apply(r, std::mem::take(ch));
            }
            self.episodes[i].params = row.0;
            self.live[i] = row.1;
        }
        self.changes = changes;
        for (r, &m) in batch.robots_mut().iter_mut().zip(active) {
            if m {
                r.clear_interval_metrics();
            }
        }
        self.active.copy_from_slice(active);
        Ok(())
    }

    /// The last part of a step (after the robots were stepped one decision interval): rewards,
    /// flags, observations, records and autoresets.
    pub fn finish(&mut self, batch: &mut Batch, out: &mut StepOut<'_>) -> Result<StepSummary> {
        let k = self.len();
        self.check_sizes(batch, out.reward.len())?;
        let d = self.obs_dim();
        let nf = STEP_FIELDS.len();
        let spec = &self.spec;
        let dt = self.dt;
        // NaN -> 0, +-inf -> +-1e3 (the metrics are finite already; a guard)
        let fin = |x: f64| {
            if x.is_nan() {
                0.0
            } else if x.is_infinite() {
                observation::OBS_LIMIT.copysign(x)
            } else {
                x
            }
        };
        let mut any_done = false;
        for i in 0..k {
            out.reset[i] = false;
            if !self.active[i] {
                out.reward[i] = 0.0;
                out.terminated[i] = false;
                out.truncated[i] = false;
                continue;
            }
            let r = &batch.robots()[i];
            let e = &mut self.episodes[i];
            let live = self.live[i];
            let t = r.time();
            let events = r.events_total();
            let er = episode::event_rate(events, e.prev_events, t, e.prev_t, dt);
            let m = r.interval_metrics();
            let [speed, rmse, head, max_e, torque] = [6, 1, 8, 2, 11].map(|j| fin(m.value(j)));
            if live {
                e.len += 1;
            }
            let terms = match &spec.reward {
                RewardSpec::Weighted { weights } => reward::weighted_terms(
                    weights,
                    &reward::IntervalValues {
                        speed,
                        rmse_e_s: rmse,
                        head_swing_rms: head,
                        event_rate: er,
                        torque_rms: torque,
                    },
                ),
                RewardSpec::Criteria {
                    weights,
                    reference,
                    hinge,
                    head,
                } => {
                    let em = r.metrics().values();
                    let samples = (t / dt).round_ties_even().max(1.0);
                    let ep_rate = (events as f64 / samples).clamp(0.0, 1.0);
                    let n = e.len as f64;
                    let (head_m, head_n) = match head {
                        reward::CriteriaHead::Swing => (fin(em[8]), n),
                        reward::CriteriaHead::Osc => (fin(em[18]), n * r.head_osc_share()),
                    };
                    let g = reward::potentials(
                        reference,
                        *hinge,
                        &[n, head_n, n, n],
                        &[fin(em[1]), head_m, ep_rate, fin(em[11])],
                    );
                    let terms = reward::criteria_terms(weights, reference, speed, &g, &e.crit_prev);
                    if live {
                        e.crit_prev = g;
                    }
                    terms
                }
            };
            let mut rew = reward::total(&terms);
            let g = r.guidance_output();
            let diverged = r.diverged().is_some();
            let off_track = max_e.max(g.e_s.abs()) > spec.limits.max_cross_track;
            let success = e.open && g.s >= r.path().length() - 1e-9;
            let mut terminated = diverged || off_track || success;
            let mut truncated = t >= spec.limits.max_episode_time - 0.5 * dt
                || e.len >= spec.limits.max_episode_steps;
            if !live {
                rew = 0.0;
                terminated = false;
                truncated = false;
            }
            e.speed = speed;
            e.event_rate = er;
            e.prev_events = events;
            e.prev_t = t;
            e.ret += rew;
            out.reward[i] = rew;
            out.terminated[i] = terminated;
            out.truncated[i] = truncated;
            any_done |= terminated || truncated;
            let flag = |b: bool| if b { 1.0 } else { 0.0 };
            let row = &mut out.record[i * nf..(i + 1) * nf];
            let clipped = row[13];
            row[..5].copy_from_slice(&terms);
            row[5..].copy_from_slice(&[
                g.e_s,
                speed,
                head,
                er,
                torque,
                flag(diverged),
                flag(off_track),
                flag(success),
                clipped,
                t,
            ]);
            // the observation in the same pass, while the robot is in cache
            self.observe(batch, i, out.obs);
        }
        if any_done {
            let w = EPISODE_WIDTH;
            for (i, r) in batch.robots().iter().enumerate() {
                if !self.active[i] {
                    continue;
                }
                let row = &mut out.episode[i * w..(i + 1) * w];
                let nm = METRIC_NAMES.len();
                row[..nm].copy_from_slice(&r.metrics().values());
                let c = r.window_counts(false);
                let e = &self.episodes[i];
                row[nm..].copy_from_slice(&[
                    c.events as f64,
                    c.evaluations as f64,
                    c.steps as f64,
                    c.min_interval_steps as f64,
                    e.ret,
                    e.len as f64,
                    r.time(),
                ]);
            }
        }
        let mut any_reset = false;
        for i in 0..k {
            if !self.active[i] {
                continue;
            }
            let done = out.terminated[i] || out.truncated[i];
            let reset_now = match self.spec.autoreset {
                Autoreset::SameStep => done,
                Autoreset::NextStep => !self.live[i],
                Autoreset::Disabled => false,
            };
            if reset_now {
                if self.spec.autoreset == Autoreset::SameStep {
                    out.final_obs[i * d..(i + 1) * d].copy_from_slice(&out.obs[i * d..(i + 1) * d]);
                }
                self.start_episode(batch, i)?;
                self.observe(batch, i, out.obs);
                out.reset[i] = true;
                any_reset = true;
            }
            if self.spec.autoreset == Autoreset::NextStep {
                self.episodes[i].pending_reset = done;
            }
        }
        if any_reset {
            Self::write_reset_info(batch, out.reset_info);
        }
        Ok(StepSummary {
            any_done,
            any_reset,
        })
    }

    /// One decision: [`VecEnv::begin`], the robots stepped `n_inner_steps`, [`VecEnv::finish`].
    /// The action-clipped flags go to the record's `action_clipped` column.
    pub fn step(
        &mut self,
        batch: &mut Batch,
        acts: &[f64],
        out: &mut StepOut<'_>,
    ) -> Result<StepSummary> {
        let mut clipped = std::mem::take(&mut self.clipped);
        let r = self.begin(batch, acts, &mut clipped);
        if r.is_ok() {
            self.set_clipped(&clipped, out.record);
        }
        self.clipped = clipped;
        r?;
        batch.step(self.spec.n_inner_steps);
        self.finish(batch, out)
    }

    /// One decision for the envs where `active` is true; the others keep their state and their
    /// buffer rows (their reward, flags and reset flag read 0 / false).
    pub fn step_masked(
        &mut self,
        batch: &mut Batch,
        acts: &[f64],
        active: &[bool],
        out: &mut StepOut<'_>,
    ) -> Result<StepSummary> {
        let mut clipped = std::mem::take(&mut self.clipped);
        let r = self.begin_masked(batch, acts, active, &mut clipped);
        if r.is_ok() {
            self.set_clipped(&clipped, out.record);
        }
        self.clipped = clipped;
        r?;
        batch.step_masked(active, self.spec.n_inner_steps);
        self.finish(batch, out)
    }

    /// Write the action-clipped flags into the record (column `action_clipped`).
    pub fn set_clipped(&self, clipped: &[bool], record: &mut [f64]) {
        let nf = STEP_FIELDS.len();
        for (i, &c) in clipped.iter().enumerate() {
            record[i * nf + 13] = if c { 1.0 } else { 0.0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(autoreset: Autoreset, max_steps: u64) -> EnvSpec {
        EnvSpec {
            actions: ActionMap::new(vec![0, 1, 2, 3, 4], actions::test_ranges()).unwrap(),
            reward: RewardSpec::Weighted {
                weights: [10.0, 1.0, 1.0, 0.1, 0.01],
            },
            n_inner_steps: 20,
            limits: Limits {
                max_episode_time: 1e6,
                max_cross_track: f64::INFINITY,
                max_episode_steps: if max_steps == 0 { u64::MAX } else { max_steps },
            },
            curvature_horizon: 3.0,
            n_max: 9,
            autoreset,
        }
    }

    struct Bufs {
        obs: Vec<f32>,
        final_obs: Vec<f32>,
        reward: Vec<f64>,
        terminated: Vec<bool>,
        truncated: Vec<bool>,
        record: Vec<f64>,
        episode: Vec<f64>,
        reset: Vec<bool>,
        reset_info: Vec<f64>,
    }

    impl Bufs {
        fn new(k: usize, d: usize) -> Bufs {
            Bufs {
                obs: vec![0.0; k * d],
                final_obs: vec![0.0; k * d],
                reward: vec![0.0; k],
                terminated: vec![false; k],
                truncated: vec![false; k],
                record: vec![0.0; k * STEP_FIELDS.len()],
                episode: vec![0.0; k * EPISODE_WIDTH],
                reset: vec![false; k],
                reset_info: vec![0.0; k * 3],
            }
        }
        fn out(&mut self) -> StepOut<'_> {
            StepOut {
                obs: &mut self.obs,
                final_obs: &mut self.final_obs,
                reward: &mut self.reward,
                terminated: &mut self.terminated,
                truncated: &mut self.truncated,
                record: &mut self.record,
                episode: &mut self.episode,
                reset: &mut self.reset,
                reset_info: &mut self.reset_info,
            }
        }
    }

    fn make(
        k: usize,
        threads: usize,
        autoreset: Autoreset,
        max_steps: u64,
    ) -> (VecEnv, Batch, Bufs) {
        let cfg = Config::default();
        let mut batch = Batch::new(cfg.clone(), k, 0, Some(threads)).unwrap();
        let mut env = VecEnv::new(spec(autoreset, max_steps), k, &cfg).unwrap();
        let mut b = Bufs::new(k, env.obs_dim());
        for i in 0..k {
            env.queue(i, cfg.clone(), 10 + i as u64).unwrap();
        }
        env.reset(&mut batch, &vec![true; k], &mut b.obs, &mut b.reset_info)
            .unwrap();
        for i in 0..k {
            env.queue(i, cfg.clone(), 100 + i as u64).unwrap();
        }
        (env, batch, b)
    }

    fn actions(k: usize, t: usize) -> Vec<f64> {
        (0..k * 5)
            .map(|j| ((j * 7 + t * 3) % 11) as f64 / 4.0 - 1.2)
            .collect()
    }

    #[test]
    fn the_flag_columns_hold_the_flags() {
        assert_eq!(
            STEP_FIELDS[STEP_FLAGS],
            ["diverged", "off_track", "success", "action_clipped"]
        );
    }

    #[test]
    fn steps_are_bounded_and_identical_for_any_thread_count() {
        let (mut e1, mut b1, mut o1) = make(5, 1, Autoreset::SameStep, 3);
        let (mut e2, mut b2, mut o2) = make(5, 2, Autoreset::SameStep, 3);
        let d = e1.obs_dim();
        for t in 0..4 {
            let a = actions(5, t);
            let s1 = e1.step(&mut b1, &a, &mut o1.out()).unwrap();
            let s2 = e2.step(&mut b2, &a, &mut o2.out()).unwrap();
            assert_eq!(s1, s2);
            for i in 0..5 {
                if !e1.is_queued(i) {
                    e1.queue(i, Config::default(), 7).unwrap();
                    e2.queue(i, Config::default(), 7).unwrap();
                }
            }
            assert_eq!(o1.obs, o2.obs);
            assert_eq!(o1.record, o2.record);
            assert_eq!(s1.any_done, t == 2, "step {t}");
            for i in 0..5 * d {
                let (lo, hi) = observation::bounds(i % d, 9);
                let v = f64::from(o1.obs[i]);
                assert!(v.is_finite() && (lo..=hi).contains(&v));
            }
        }
        // the clipped flags follow |a| > 1
        let a = actions(5, 3);
        for i in 0..5 {
            let clipped = a[i * 5..i * 5 + 5].iter().any(|v| v.abs() > 1.0);
            assert_eq!(o1.record[i * STEP_FIELDS.len() + 13] == 1.0, clipped);
        }
    }

    #[test]
    fn next_step_autoreset_ignores_the_action_and_pays_nothing() {
        let (mut env, mut batch, mut o) = make(2, 1, Autoreset::NextStep, 2);
        for t in 0..2 {
            env.step(&mut batch, &actions(2, t), &mut o.out()).unwrap();
        }
        assert!(o.truncated.iter().all(|&x| x));
        let before = env.episode(0).params;
        let s = env.step(&mut batch, &actions(2, 5), &mut o.out()).unwrap();
        assert!(s.any_reset && o.reset.iter().all(|&x| x));
        assert_eq!(o.reward, vec![0.0; 2]);
        assert!(!o.truncated[0] && !o.terminated[0]);
        assert_eq!(env.episode(0).len, 0);
        assert_ne!(env.episode(0).params, before); // the queued scenario's parameters
        assert_eq!(batch.robots()[0].time(), 0.0);
    }

    #[test]
    fn bad_actions_change_nothing() {
        let (mut env, mut batch, mut o) = make(3, 1, Autoreset::SameStep, 0);
        let state = batch.save_state();
        let env_state = env.save_state();
        let mut a = actions(3, 0);
        a[7] = f64::NAN;
        let e = env.step(&mut batch, &a, &mut o.out()).unwrap_err();
        assert!(e.to_string().contains("env [1]"), "{e}");
        assert!(env.step(&mut batch, &a[..4], &mut o.out()).is_err());
        assert_eq!(batch.save_state(), state);
        assert_eq!(env.save_state(), env_state);
        assert!(env.load_state(b"junk").is_err());
    }
}
