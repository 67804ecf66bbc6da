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

/// The environment state over a batch.
pub struct VecEnv {
    spec: EnvSpec,
    episodes: Vec<Episode>,
    queue: Vec<Option<Queued>>,
    live: Vec<bool>,
    clipped: Vec<bool>,
    dt: f64,
}

impl VecEnv {
    /// An environment over `k` robots (their scenarios come with [`VecEnv::queue`]).
    pub fn new(spec: EnvSpec, k: usize, dt: f64) -> Result<VecEnv> {
        let l = spec.limits;
        if !(l.max_episode_time > 0.0 && l.max_cross_track > 0.0 && l.max_episode_steps >= 1) {
            return Err(Error::Invalid(
                "env limits must be positive (max_episode_time, max_cross_track, max_episode_steps)".into(),
            ));
        }
        if spec.n_inner_steps == 0 || !(spec.curvature_horizon >= 0.0) {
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
            params: &e.params,
            curvature_horizon: self.spec.curvature_horizon,
        };
        let d = self.obs_dim();
        observation::write(
            &mut batch.robots_mut()[i],
            &inp,
            &self.spec.actions,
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
        let (k, a) = (self.len(), self.spec.actions.dim());
        self.check_sizes(batch, clipped.len())?;
        if acts.len() != k * a {
            return Err(Error::Invalid(format!(
                "actions must have shape ({k}, {a}), got {} values",
                acts.len()
            )));
        }
        let bad: Vec<usize> = (0..k)
            .filter(|&i| acts[i * a..(i + 1) * a].iter().any(|v| !v.is_finite()))
            .collect();
        if !bad.is_empty() {
            return Err(Error::Invalid(format!(
                "actions must be finite, got NaN or inf (env {bad:?})"
            )));
        }
        if self.spec.autoreset != Autoreset::Disabled {
            for i in 0..k {
                if self.queue[i].is_none() {
                    return Err(Error::Invalid(format!(
                        "env {i} has no queued scenario (autoreset needs one)"
                    )));
                }
            }
        }
        let next_step = self.spec.autoreset == Autoreset::NextStep;
        let cols = self.spec.actions.columns.clone();
        let mut new = Vec::with_capacity(k);
        for i in 0..k {
            let row = &acts[i * a..(i + 1) * a];
            clipped[i] = row.iter().any(|v| v.abs() > 1.0);
            let live = !(next_step && self.episodes[i].pending_reset);
            self.live[i] = live;
            let mut p = self.episodes[i].params;
            if live {
                for (&c, &v) in cols.iter().zip(row) {
                    p[c] = self.spec.actions.to_physical(c, v);
                }
            }
            actions::prepare(&batch.robots()[i], &cols, &p)?;
            new.push(p);
        }
        for (i, p) in new.into_iter().enumerate() {
            let ch = actions::prepare(&batch.robots()[i], &cols, &p)?;
            actions::apply(&mut batch.robots_mut()[i], ch);
            self.episodes[i].params = p;
        }
        batch.clear_interval_metrics();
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
            let r = &batch.robots()[i];
            let e = &mut self.episodes[i];
            let live = self.live[i];
            let t = r.time();
            let events = r.events_total();
            let er = episode::event_rate(events, e.prev_events, t, e.prev_t, dt);
            let m = r.interval_metrics().values();
            let (speed, rmse, head, max_e, torque) =
                (fin(m[6]), fin(m[1]), fin(m[8]), fin(m[2]), fin(m[11]));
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
                } => {
                    let em = r.metrics().values();
                    let samples = (t / dt).round_ties_even().max(1.0);
                    let ep_rate = (events as f64 / samples).clamp(0.0, 1.0);
                    let g = reward::potentials(
                        reference,
                        *hinge,
                        e.len as f64,
                        &[fin(em[1]), fin(em[8]), ep_rate, fin(em[11])],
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
            out.reset[i] = false;
        }
        for i in 0..k {
            self.observe(batch, i, out.obs);
        }
        if any_done {
            let w = EPISODE_WIDTH;
            for (i, r) in batch.robots().iter().enumerate() {
                let row = &mut out.episode[i * w..(i + 1) * w];
                let nm = METRIC_NAMES.len();
                row[..nm].copy_from_slice(&r.metrics().values());
                let (ev, evl, st, mi) = r.window_counts(false);
                let e = &self.episodes[i];
                row[nm..].copy_from_slice(&[
                    ev as f64,
                    evl as f64,
                    st as f64,
                    mi as f64,
                    e.ret,
                    e.len as f64,
                    r.time(),
                ]);
            }
        }
        let mut any_reset = false;
        for i in 0..k {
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

    /// Write the action-clipped flags into the record (column `action_clipped`).
    pub fn set_clipped(&self, clipped: &[bool], record: &mut [f64]) {
        let nf = STEP_FIELDS.len();
        for (i, &c) in clipped.iter().enumerate() {
            record[i * nf + 13] = if c { 1.0 } else { 0.0 };
        }
    }
}
