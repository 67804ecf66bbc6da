//! K robots stepped in parallel.
//!
//! Each robot owns its closed loop ([`Robot`]) with its state contiguous in memory, and the
//! robots are independent between calls, so one [`Batch::step`] call runs every robot through all
//! `n_steps` on one worker thread (one chunk of robots per task): no synchronisation inside the
//! loop, and cache-resident state. Within a chunk, robots go in packs of the SIMD path's width
//! (4 or 8 lanes; on the 8-lane paths also packs of four) through [`crate::sim::lockstep`]: the
//! plant of Eq. 1 of a pack is integrated in struct-of-arrays layout with one vectorised RK4
//! step (same bits as alone). A batch of at most one 8-lane pack is split into packs of four
//! across the threads on calls of at least `SPLIT_MIN_STEPS` steps. Results are
//! bit-identical for any thread count and batch size: robot `i`'s random stream depends only
//! on `(seed, i)`, and no reduction crosses robots.
//!
//! The worker pool is the batch's own (not rayon's global pool), with `num_threads` threads.
//! A process forked after the pool was built (SB3's `SubprocVecEnv`, Ray) has no worker threads;
//! the batch notices the changed process id and builds a fresh pool in the child.

use crate::error::{Error, Result};
use crate::guidance::path::Path;
use crate::plant::dispatch;
use crate::plant::simd::MAX_LANES;
use crate::sim::config::Config;
use crate::sim::lockstep;
use crate::sim::params::Param;
use crate::sim::robot::{ParamChange, Robot, RobotSnapshot};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Largest number of robots per rayon task (a multiple of every path's pack width,
/// [`MAX_LANES`]): small enough to balance
/// 2-16 threads, large enough to amortise the task overhead (a robot's step of 500 inner steps
/// takes milliseconds).
const CHUNK: usize = 2 * MAX_LANES;

/// Fewest steps per call for which a batch of at most one 8-lane pack is split into packs of
/// four across the threads. Waking the pool costs about 10 us per call: on the 2-core Zen 2
/// machine of docs/bench.md, 8 robots of the full stack on 2 threads ran at 0.44 M robot-steps/s
/// split against 0.96 M on one thread at 1 step per call, 1.19 M against 1.13 M at 16 steps and
/// 1.48 M against 1.15 M at 500.
const SPLIT_MIN_STEPS: usize = 32;

/// The saved state of a whole batch (see [`Batch::save_state`]).
#[derive(Serialize, Deserialize)]
struct BatchSnapshot {
    version: u32,
    cfg: Config,
    seed: u64,
    robots: Vec<RobotSnapshot>,
}

const SNAPSHOT_VERSION: u32 = 1;

/// A batch of robots sharing one configuration (per-robot parameters may then differ).
pub struct Batch {
    cfg: Arc<Config>,
    robots: Vec<Robot>,
    seed: u64,
    num_threads: usize,
    pool: Option<rayon::ThreadPool>,
    pool_pid: u32,
    /// The SIMD path for which every worker thread has made the buffers of the robots' pack
    /// shapes at the pool's first multi-thread step ([`lockstep::prepare_buffers`]); `None`
    /// before it. Robots of another shape later (a reset to another scenario) make theirs at
    /// their first step on each thread.
    prepared: Option<dispatch::SimdPath>,
    /// The stepped and the held robots of [`Batch::step_masked`], empty between its calls
    /// (kept for their capacity, so that a masked step allocates nothing after the first).
    masked: (Vec<Robot>, Vec<Robot>),
}

impl Batch {
    /// `k` robots (`k >= 1`) of configuration `cfg`, noise streams `(seed, i)`,
    /// `num_threads` workers (`None`: all cores).
    pub fn new(cfg: Config, k: usize, seed: u64, num_threads: Option<usize>) -> Result<Batch> {
        cfg.validate()?;
        if k == 0 || k > 1 << 20 {
            return Err(Error::Invalid(format!(
                "num_envs must be in [1, {}], got {k}",
                1 << 20
            )));
        }
        let num_threads = match num_threads {
            Some(0) | None => std::thread::available_parallelism().map_or(1, usize::from),
            Some(t) if t > 1024 => {
                return Err(Error::Invalid(format!(
                    "num_threads must be in [1, 1024], got {t}"
                )))
            }
            Some(t) => t,
        };
        let path = Arc::new(Path::new(&cfg.path)?);
        let cfg = Arc::new(cfg);
        let robots = (0..k)
            .map(|i| Robot::new(cfg.clone(), path.clone(), seed, i as u64))
            .collect::<Result<Vec<_>>>()?;
        Ok(Batch {
            cfg,
            robots,
            seed,
            num_threads,
            pool: None,
            pool_pid: 0,
            prepared: None,
            masked: (Vec::new(), Vec::new()),
        })
    }

    /// The complete state of every robot (configuration, parameters, dynamic state, random
    /// streams) as bytes; [`Batch::load_state`] rebuilds a batch that continues bit-identically.
    pub fn save_state(&self) -> Vec<u8> {
        let snap = BatchSnapshot {
            version: SNAPSHOT_VERSION,
            cfg: (*self.cfg).clone(),
            seed: self.seed,
            robots: self.robots.iter().map(Robot::snapshot).collect(),
        };
        postcard::to_allocvec(&snap).expect("snapshot encodes")
    }

    /// Rebuild a batch from [`Batch::save_state`] bytes with `num_threads` workers. Corrupt or
    /// incompatible bytes are an error (never a panic).
    pub fn load_state(bytes: &[u8], num_threads: Option<usize>) -> Result<Batch> {
        let snap: BatchSnapshot = postcard::from_bytes(bytes)
            .map_err(|e| Error::Invalid(format!("batch state could not be decoded: {e}")))?;
        if snap.version != SNAPSHOT_VERSION {
            return Err(Error::Invalid(format!(
                "batch state has version {}, this build reads version {SNAPSHOT_VERSION}",
                snap.version
            )));
        }
        if snap.robots.is_empty() {
            return Err(Error::Invalid("batch state holds no robots".into()));
        }
        let mut b = Batch::new(snap.cfg, 1, snap.seed, num_threads)?;
        let shared = b.robots[0].path_arc();
        b.robots = snap
            .robots
            .iter()
            .enumerate()
            .map(|(i, rs)| {
                let path = (rs.config().path == b.cfg.path).then(|| shared.clone());
                Robot::restore(rs, path, i as u64)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(b)
    }

    /// Number of robots.
    pub fn len(&self) -> usize {
        self.robots.len()
    }

    /// Whether the batch is empty (never: `k >= 1`).
    pub fn is_empty(&self) -> bool {
        self.robots.is_empty()
    }

    /// Worker threads used by [`Batch::step`].
    pub fn num_threads(&self) -> usize {
        self.num_threads
    }

    /// The seed of the current streams.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The shared configuration.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The robots.
    pub fn robots(&self) -> &[Robot] {
        &self.robots
    }

    /// Mutable access to the robots (rendering helpers need scratch space).
    pub fn robots_mut(&mut self) -> &mut [Robot] {
        &mut self.robots
    }

    /// The worker pool, built at the first call (and again in a forked child), whose workers
    /// have made the buffers of the pack shapes of `robots` (the batch's) on the SIMD path
    /// `path`: each makes them at the pool's first step on that path
    /// ([`lockstep::prepare_buffers`]), so that no later step allocates, whichever packs the
    /// work stealing gives each worker.
    fn pool(&mut self, path: dispatch::SimdPath, robots: &[Robot]) -> &rayon::ThreadPool {
        let pid = std::process::id();
        if self.pool.is_none() || self.pool_pid != pid {
            // a forked child inherits the struct but not the worker threads: rebuild
            if let Some(old) = self.pool.take() {
                if self.pool_pid != pid {
                    std::mem::forget(old); // its threads do not exist in this process
                }
            }
            self.prepared = None;
            self.pool = Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(self.num_threads)
                    .build()
                    .expect("thread pool"),
            );
            self.pool_pid = pid;
        }
        let pool = self.pool.as_ref().expect("pool built");
        if self.prepared != Some(path) {
            let shapes = lockstep::PackShapes::of(robots);
            pool.broadcast(|_| lockstep::prepare_buffers(path, &shapes));
            self.prepared = Some(path);
        }
        pool
    }

    /// Advance every robot by `n_steps` steps of `dt` (diverged robots stay where they are).
    pub fn step(&mut self, n_steps: usize) {
        let k = self.robots.len();
        // the calling thread's SIMD path, also in the worker threads
        let path = dispatch::active();
        let lanes = path.lanes();
        // the 8-lane paths step packs of four too (`lockstep`): a batch of one 8-lane pack or
        // less goes to the threads in packs of four where the call repays waking them
        let grain = if lanes == 8 && k <= lanes && n_steps >= SPLIT_MIN_STEPS {
            4
        } else {
            lanes
        };
        if self.num_threads <= 1 || k <= grain {
            lockstep::step_robots(&mut self.robots, n_steps);
            return;
        }
        // small batches still use every thread: at most CHUNK robots per task, whole packs
        let chunk = k
            .div_ceil(self.num_threads)
            .next_multiple_of(grain)
            .min(CHUNK);
        let mut robots = std::mem::take(&mut self.robots);
        self.pool(path, &robots).install(|| {
            robots.par_chunks_mut(chunk).for_each(|chunk| {
                dispatch::with_path(path, || lockstep::step_robots(chunk, n_steps));
            });
        });
        self.robots = robots;
    }

    /// Advance the robots where `mask` is true by `n_steps` (the others keep their state). The
    /// results are those of [`Batch::step`]: a robot's step does not depend on the others.
    pub fn step_masked(&mut self, mask: &[bool], n_steps: usize) {
        assert_eq!(mask.len(), self.robots.len(), "step mask length");
        if mask.iter().all(|&m| m) {
            self.step(n_steps);
            return;
        }
        let (mut sel, mut held) = std::mem::take(&mut self.masked);
        let k = self.robots.len();
        sel.reserve(k);
        held.reserve(k);
        for (r, &m) in self.robots.drain(..).zip(mask) {
            if m {
                sel.push(r);
            } else {
                held.push(r);
            }
        }
        if !sel.is_empty() {
            // `self.robots` (empty, its capacity kept) and `sel` trade places for the step
            std::mem::swap(&mut self.robots, &mut sel);
            self.step(n_steps);
            std::mem::swap(&mut self.robots, &mut sel);
        }
        {
            let (mut s, mut h) = (sel.drain(..), held.drain(..));
            for &m in mask {
                let r = if m { s.next() } else { h.next() };
                self.robots.push(r.expect("counts match"));
            }
        }
        self.masked = (sel, held);
    }

    /// Reset the robots where `mask` is true (all when `None`). With `seed`, those robots'
    /// streams restart at `(seed, i)`; without, their streams continue.
    pub fn reset(&mut self, mask: Option<&[bool]>, seed: Option<u64>) -> Result<()> {
        if let Some(m) = mask {
            if m.len() != self.robots.len() {
                return Err(Error::Invalid(format!(
                    "reset mask must have length {} (num_envs), got {}",
                    self.robots.len(),
                    m.len()
                )));
            }
        }
        if let Some(s) = seed {
            if mask.is_none() {
                self.seed = s;
            }
        }
        for (i, r) in self.robots.iter_mut().enumerate() {
            if mask.is_none_or(|m| m[i]) {
                r.reset(seed, i as u64);
            }
        }
        Ok(())
    }

    /// Give robot `i` a new scenario (validated; any `n_links` allowed) and reset it. Its random
    /// streams continue unless `seed` restarts them at `(seed, stream)`, where `stream` defaults
    /// to `i` (environments pass 0 so that env `i` seeded with `s + i` equals a lone env seeded
    /// with `s + i`). Nothing changes on error.
    pub fn reconfigure(
        &mut self,
        i: usize,
        cfg: Config,
        seed: Option<u64>,
        stream: Option<u64>,
    ) -> Result<()> {
        if i >= self.robots.len() {
            return Err(Error::Invalid(format!(
                "robot index must be in [0, {}), got {i}",
                self.robots.len()
            )));
        }
        cfg.validate()?;
        let path = Arc::new(Path::new(&cfg.path)?);
        self.robots[i].reconfigure(Arc::new(cfg), path, seed, stream.unwrap_or(i as u64))
    }

    /// [`Batch::reconfigure`] with a configuration validated and a path built beforehand
    /// (environments prepare the next episode's scenario in advance).
    pub fn reconfigure_prepared(
        &mut self,
        i: usize,
        cfg: Arc<Config>,
        path: Arc<Path>,
        seed: Option<u64>,
        stream: Option<u64>,
    ) -> Result<()> {
        if i >= self.robots.len() {
            return Err(Error::Invalid(format!(
                "robot index must be in [0, {}), got {i}",
                self.robots.len()
            )));
        }
        self.robots[i].reconfigure(cfg, path, seed, stream.unwrap_or(i as u64))
    }

    /// Largest joint count over the robots (arrays of joint values are padded to it).
    pub fn max_joints(&self) -> usize {
        self.robots.iter().map(Robot::n_joints).max().unwrap_or(0)
    }

    /// Set `section.key` per robot: `values` has length `len()` or 1 (broadcast). Every value
    /// is validated before any is applied, so a bad value changes nothing.
    pub fn set_param(&mut self, name: &str, values: &[f64]) -> Result<()> {
        self.check_len(name, values)?;
        self.set_checked(Param::from_key(name)?, values)
    }

    fn check_len(&self, name: &str, values: &[f64]) -> Result<()> {
        let k = self.robots.len();
        if values.len() != k && values.len() != 1 {
            return Err(Error::Invalid(format!(
                "set_params('{name}'): expected {k} values (num_envs) or 1, got {}",
                values.len()
            )));
        }
        Ok(())
    }

    /// [`Batch::set_param`] for the typed parameter `p`.
    pub fn set_typed(&mut self, p: Param, values: &[f64]) -> Result<()> {
        self.check_len(p.key(), values)?;
        self.set_checked(p, values)
    }

    fn set_checked(&mut self, p: Param, values: &[f64]) -> Result<()> {
        let changes = self
            .robots
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let v = if values.len() == 1 {
                    values[0]
                } else {
                    values[i]
                };
                r.prepare_typed(p, v).map_err(|e| match e {
                    Error::Config { field, message } if values.len() > 1 => Error::Config {
                        field,
                        message: format!("{message} (robot {i})"),
                    },
                    other => other,
                })
            })
            .collect::<Result<Vec<ParamChange>>>()?;
        for (r, c) in self.robots.iter_mut().zip(changes) {
            r.apply_param(c);
        }
        Ok(())
    }

    /// The current value of `section.key` for every robot.
    pub fn get_param(&self, name: &str) -> Result<Vec<f64>> {
        Ok(self.get_typed(Param::from_key(name)?))
    }

    /// The current value of `p` for every robot.
    pub fn get_typed(&self, p: Param) -> Vec<f64> {
        self.robots.iter().map(|r| r.get_typed(p)).collect()
    }

    /// Start a new metrics window for every robot.
    pub fn clear_metrics(&mut self) {
        for r in &mut self.robots {
            r.clear_metrics();
        }
    }

    /// Start a new interval window for every robot (the episode window is kept).
    pub fn clear_interval_metrics(&mut self) {
        for r in &mut self.robots {
            r.clear_interval_metrics();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::dispatch::SimdPath;

    fn short_cfg() -> Config {
        Config {
            dt: 2e-3,
            ..Config::default()
        }
    }

    fn cfg_ext() -> Config {
        let mut c = short_cfg();
        c.disturbance.kind = crate::world::disturbance::DisturbanceKind::External;
        c
    }

    fn snapshot(b: &Batch) -> Vec<Vec<f64>> {
        b.robots().iter().map(|r| r.state().to_vec()).collect()
    }

    #[test]
    fn bit_identical_across_thread_counts_and_batch_sizes() {
        // external disturbance: the kind with per-robot Gaussian noise
        let mut cfg = short_cfg();
        cfg.disturbance.kind = crate::world::disturbance::DisturbanceKind::External;
        let mut b1 = Batch::new(cfg.clone(), 20, 7, Some(1)).unwrap();
        let mut b2 = Batch::new(cfg.clone(), 20, 7, Some(2)).unwrap();
        let mut small = Batch::new(cfg, 3, 7, Some(2)).unwrap();
        b1.step(300);
        b2.step(300);
        small.step(300);
        let (s1, s2, s3) = (snapshot(&b1), snapshot(&b2), snapshot(&small));
        assert_eq!(s1, s2);
        assert_eq!(&s1[..3], &s3[..]);
        // the noise streams differ between robots, so the states do too
        assert_ne!(s1[0], s1[1]);
    }

    /// Batches of one 8-lane pack or less, split into packs of four across threads on long
    /// calls and not on short ones, give the bits of one thread on every path.
    #[test]
    fn small_batches_split_across_threads_keep_their_bits() {
        let mut cfg = short_cfg();
        cfg.disturbance.kind = crate::world::disturbance::DisturbanceKind::External;
        for p in SimdPath::ALL.into_iter().filter(|p| p.runnable()) {
            dispatch::with_path(p, || {
                for k in [5, 8] {
                    let mut one = Batch::new(cfg.clone(), k, 3, Some(1)).unwrap();
                    let mut two = Batch::new(cfg.clone(), k, 3, Some(2)).unwrap();
                    for n in [SPLIT_MIN_STEPS, 1, SPLIT_MIN_STEPS + 7] {
                        one.step(n);
                        two.step(n);
                    }
                    assert_eq!(snapshot(&one), snapshot(&two), "{} K={k}", p.name());
                }
            });
        }
    }

    #[test]
    fn reset_with_seed_reproduces_and_mask_is_respected() {
        let mut cfg = short_cfg();
        cfg.disturbance.kind = crate::world::disturbance::DisturbanceKind::External;
        let mut b = Batch::new(cfg, 4, 1, Some(2)).unwrap();
        b.step(200);
        let first = snapshot(&b);
        b.reset(None, Some(1)).unwrap();
        b.step(200);
        assert_eq!(snapshot(&b), first);
        b.reset(Some(&[true, false, false, false]), None).unwrap();
        let after = snapshot(&b);
        assert_ne!(after[0], first[0]);
        assert_eq!(after[1], first[1]);
        assert!(b.reset(Some(&[true]), None).is_err());
    }

    #[test]
    fn set_param_validates_everything_before_applying() {
        let mut b = Batch::new(short_cfg(), 3, 0, Some(1)).unwrap();
        b.set_param("gait.alpha", &[0.05, 0.04, 0.03]).unwrap();
        assert_eq!(b.get_param("gait.alpha").unwrap(), vec![0.05, 0.04, 0.03]);
        let e = b.set_param("gait.alpha", &[0.05, 9.0, 0.03]).unwrap_err();
        assert!(e.to_string().contains("gait.alpha"), "{e}");
        assert_eq!(b.get_param("gait.alpha").unwrap(), vec![0.05, 0.04, 0.03]);
        assert!(b.set_param("gait.alpha", &[0.1, 0.2]).is_err());
        assert!(b.set_param("robot.m", &[2.0]).is_err());
        assert!(b.set_param("gait.nope", &[2.0]).is_err());
        b.set_param("suppression.enabled", &[0.0]).unwrap();
        assert_eq!(b.get_param("suppression.enabled").unwrap(), vec![0.0; 3]);
    }

    #[test]
    fn reconfigure_keeps_streams_and_allows_other_sizes() {
        let mut cfg = short_cfg();
        cfg.disturbance.kind = crate::world::disturbance::DisturbanceKind::External;
        let mut a = Batch::new(cfg.clone(), 2, 5, Some(1)).unwrap();
        let mut b = Batch::new(cfg.clone(), 2, 5, Some(1)).unwrap();
        a.step(100);
        b.step(100);
        // reconfiguring with the same scenario equals a plain reset: the stream continues
        a.reconfigure(1, cfg.clone(), None, None).unwrap();
        b.reset(Some(&[false, true]), None).unwrap();
        a.step(100);
        b.step(100);
        assert_eq!(snapshot(&a), snapshot(&b));
        let mut big = cfg.clone();
        big.robot.n_links = 14;
        a.reconfigure(0, big, Some(3), None).unwrap();
        assert_eq!(a.max_joints(), 13);
        a.step(10);
        let mut bad = cfg;
        bad.gait.alpha = -1.0;
        let before = snapshot(&a);
        assert!(a.reconfigure(0, bad, None, None).is_err());
        assert_eq!(snapshot(&a), before);
        assert!(a.reconfigure(7, Config::default(), None, None).is_err());
        // stream override: robot 1 of a batch with stream 0 equals robot 0 of a lone batch
        let mut lone = Batch::new(cfg_ext(), 1, 9, Some(1)).unwrap();
        let mut pair = Batch::new(cfg_ext(), 2, 0, Some(1)).unwrap();
        pair.reconfigure(1, cfg_ext(), Some(9), Some(0)).unwrap();
        lone.step(200);
        pair.step(200);
        assert_eq!(snapshot(&lone)[0], snapshot(&pair)[1]);
    }

    #[test]
    fn saved_state_restores_bit_identically() {
        let mut cfg = short_cfg();
        cfg.disturbance.kind = crate::world::disturbance::DisturbanceKind::External;
        let mut a = Batch::new(cfg.clone(), 5, 3, Some(2)).unwrap();
        a.step(200);
        let mut other = cfg;
        other.path.kind = crate::guidance::path::PathKind::Circle;
        a.reconfigure(2, other, None, None).unwrap();
        a.set_param("gait.alpha", &[0.05]).unwrap();
        a.step(100);
        let bytes = a.save_state();
        let mut b = Batch::load_state(&bytes, Some(1)).unwrap();
        assert_eq!(snapshot(&a), snapshot(&b));
        a.step(300);
        b.step(300);
        assert_eq!(snapshot(&a), snapshot(&b));
        assert_eq!(a.save_state(), b.save_state());
        assert!(Batch::load_state(&bytes[..bytes.len() / 2], None).is_err());
        assert!(Batch::load_state(b"garbage", None).is_err());
    }

    proptest::proptest! {
        #[test]
        fn corrupt_state_bytes_never_panic(bytes in proptest::collection::vec(0u8..=255, 0..300)) {
            let _ = Batch::load_state(&bytes, Some(1));
        }
    }

    #[test]
    fn masked_step_advances_only_the_selected_robots() {
        let mut all = Batch::new(cfg_ext(), 6, 4, Some(2)).unwrap();
        let mut some = Batch::new(cfg_ext(), 6, 4, Some(2)).unwrap();
        let mask = [true, false, true, true, false, true];
        let before = snapshot(&some);
        all.step(150);
        some.step_masked(&mask, 150);
        let (a, s) = (snapshot(&all), snapshot(&some));
        for i in 0..6 {
            assert_eq!(
                s[i],
                if mask[i] {
                    a[i].clone()
                } else {
                    before[i].clone()
                }
            );
        }
        some.step_masked(&[false; 6], 10);
        assert_eq!(snapshot(&some), s);
    }

    #[test]
    fn bad_sizes_are_rejected() {
        assert!(Batch::new(short_cfg(), 0, 0, None).is_err());
        assert!(Batch::new(short_cfg(), 1, 0, Some(5000)).is_err());
    }
}
