//! A step allocates nothing once the batch has stepped: `Batch::step`, `Batch::step_masked`,
//! `VecEnv::step` and `VecEnv::step_masked` (without episode ends or resets), on every SIMD
//! path this CPU runs, for batch sizes that exercise full packs, the 4-lane leftover pack and
//! robots stepped alone, and for scenarios that take other code paths (the ideal and the
//! linear observer, the observer's Heun integrator, the other controllers and triggers, libm
//! arithmetic, the disturbance kinds).
//!
//! The counting allocator below counts every allocation and reallocation of the thread that
//! runs a step, and, for a batch on two threads, those of its worker threads.
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};
use usr_core::control::controller::ControllerKind;
use usr_core::control::observer::{ObserverIntegrator, ObserverKind};
use usr_core::control::trigger::TriggerKind;
use usr_core::env::actions::{self, ActionMap, ParamRange};
use usr_core::env::episode::{Autoreset, Limits};
use usr_core::env::reward::RewardSpec;
use usr_core::env::{EnvSpec, StepOut, VecEnv, EPISODE_WIDTH, RESET_FIELDS, STEP_FIELDS};
use usr_core::plant::dispatch;
use usr_core::sim::batch::Batch;
use usr_core::sim::config::Config;
use usr_core::sim::params;
use usr_core::world::disturbance::DisturbanceKind;

struct Counting;

thread_local! {
    /// Allocations of this thread while [`THIS_THREAD`] counts.
    static MINE: Cell<u64> = const { Cell::new(0) };
    static THIS_THREAD: Cell<bool> = const { Cell::new(false) };
    /// This thread is left out of [`OTHERS`].
    static EXCLUDED: Cell<bool> = const { Cell::new(false) };
}

/// Whether [`OTHERS`] counts, and the allocations of every thread not excluded while it does.
static OTHERS_ON: AtomicBool = AtomicBool::new(false);
static OTHERS: AtomicU64 = AtomicU64::new(0);

/// The tests of this file run one at a time: the multi-thread test counts every thread.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(PoisonError::into_inner)
}

fn count() {
    // `try_with`: a thread's locals may already be gone while it exits
    let _ = THIS_THREAD.try_with(|on| {
        if on.get() {
            MINE.with(|m| m.set(m.get() + 1));
        }
    });
    if OTHERS_ON.load(Ordering::Relaxed) && !EXCLUDED.try_with(Cell::get).unwrap_or(true) {
        OTHERS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded to `System` unchanged; counting touches no allocation.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout);
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// The allocations `f` makes on the calling thread.
fn allocations_of(f: impl FnOnce()) -> u64 {
    MINE.with(|m| m.set(0));
    THIS_THREAD.with(|on| on.set(true));
    f();
    THIS_THREAD.with(|on| on.set(false));
    MINE.with(Cell::get)
}

/// The scenarios: the default (the paper's full stack) and one change each that takes
/// another code path in the step.
fn scenarios() -> Vec<(&'static str, Config)> {
    let with = |f: fn(&mut Config)| {
        let mut c = Config::default();
        f(&mut c);
        c
    };
    vec![
        ("default", Config::default()),
        (
            "pd workload",
            with(|c| {
                c.controller.kind = ControllerKind::Pd;
                c.observer.kind = ObserverKind::None;
                c.disturbance.kind = DisturbanceKind::None;
                c.trigger.kind = TriggerKind::Time;
            }),
        ),
        (
            "linear observer",
            with(|c| c.observer.kind = ObserverKind::Linear),
        ),
        (
            "heun observer",
            with(|c| c.observer.integrator = ObserverIntegrator::Heun),
        ),
        (
            "ref1 controller",
            with(|c| c.controller.kind = ControllerKind::Ref1),
        ),
        (
            "ref2 controller",
            with(|c| c.controller.kind = ControllerKind::Ref2),
        ),
        (
            "static trigger",
            with(|c| c.trigger.kind = TriggerKind::Static),
        ),
        ("libm", with(|c| c.fast_math = false)),
        (
            "external disturbance",
            with(|c| c.disturbance.kind = DisturbanceKind::External),
        ),
    ]
}

/// Batch sizes: alone, a 4-lane pack and leftovers, an 8-lane pack, packs and leftovers.
const SIZES: [usize; 7] = [1, 3, 4, 5, 8, 13, 20];

#[test]
fn batch_steps_allocate_nothing_after_the_first() {
    let _serial = serial();
    for path in dispatch::runnable() {
        dispatch::with_path(path, || {
            for (name, cfg) in scenarios() {
                for k in SIZES {
                    let mut b = Batch::new(cfg.clone(), k, 3, Some(1)).unwrap();
                    // every other robot, and all but the first
                    let masks: [Vec<bool>; 2] = [
                        (0..k).map(|i| i % 2 == 0).collect(),
                        (0..k).map(|i| i > 0).collect(),
                    ];
                    b.step(2);
                    for m in &masks {
                        b.step_masked(m, 1);
                    }
                    let n = allocations_of(|| {
                        b.step(1);
                        b.step(1);
                        b.step(40);
                        for m in &masks {
                            b.step_masked(m, 1);
                            b.step_masked(m, 40);
                        }
                    });
                    assert_eq!(n, 0, "{path:?}, {name}, K = {k}: {n} allocations");
                    assert!(b.robots().iter().all(|r| r.diverged().is_none()));
                }
            }
        });
    }
}

/// Allocations the worker threads may make in one window of the test below that are rayon's,
/// not the step's: crossbeam-epoch (under rayon's work-stealing deques) moves a thread's full
/// bag of deferred frees to the heap now and then (2072 bytes each time). It measured 1 to 4
/// in about one window in six (20 runs of the test, 1080 windows). A step that allocated
/// would make at least one per step (194 per window), and a worker that made its pack buffers
/// in a step about 25.
const POOL_ALLOCATIONS_MAX: u64 = 8;

/// A batch on two threads: its worker threads make no allocation of their own after the pool's
/// first step (each worker makes the buffers of the batch's pack shapes then, whichever packs
/// it steps later), for batch sizes that split into packs of four and eight and robots alone,
/// on every path. The calling thread hands each call to the pool through rayon's queue, which
/// allocates a block of slots now and then: the pool's, not counted here (the test above
/// counts the code the workers run, on the calling thread).
#[test]
fn worker_threads_make_no_allocation_of_their_own_after_the_first_step() {
    let _serial = serial();
    EXCLUDED.with(|e| e.set(true));
    for path in dispatch::runnable() {
        dispatch::with_path(path, || {
            for (name, cfg) in scenarios().into_iter().take(3) {
                for k in [5, 8, 12, 16, 40, 100] {
                    let mut b = Batch::new(cfg.clone(), k, 3, Some(2)).unwrap();
                    b.step(40);
                    OTHERS.store(0, Ordering::SeqCst);
                    OTHERS_ON.store(true, Ordering::SeqCst);
                    for n in [40, 1, 33, 40, 40, 40] {
                        b.step(n);
                    }
                    OTHERS_ON.store(false, Ordering::SeqCst);
                    let n = OTHERS.load(Ordering::SeqCst);
                    assert!(
                        n <= POOL_ALLOCATIONS_MAX,
                        "{path:?}, {name}, K = {k}: {n} allocations"
                    );
                }
            }
        });
    }
    EXCLUDED.with(|e| e.set(false));
}

/// The default env's action ranges: those of the core's parameter table (`PARAMS`), in the
/// action map's order.
fn default_ranges() -> [ParamRange; 8] {
    actions::PARAMS.map(|key| {
        let spec = params::PARAMS.iter().find(|s| s.key == key).unwrap();
        let a = spec.action.unwrap();
        ParamRange {
            lo: a.lo,
            hi: a.hi,
            log: a.scale == params::Scale::Log,
        }
    })
}

fn env_spec(n_inner_steps: usize) -> EnvSpec {
    let ranges = default_ranges();
    EnvSpec {
        actions: ActionMap::new(vec![0, 1, 2, 5], ranges).unwrap(),
        reward: RewardSpec::Weighted {
            weights: [10.0, 1.0, 1.0, 0.1, 0.01],
        },
        n_inner_steps,
        limits: Limits {
            max_episode_time: 1e6,
            max_cross_track: f64::INFINITY,
            max_episode_steps: u64::MAX,
        },
        curvature_horizon: 3.0,
        n_max: 9,
        autoreset: Autoreset::NextStep,
    }
}

#[test]
fn env_steps_without_resets_allocate_nothing() {
    let _serial = serial();
    for path in dispatch::runnable() {
        dispatch::with_path(path, || {
            for k in [1, 5, 16] {
                let cfg = Config::default();
                let mut batch = Batch::new(cfg.clone(), k, 0, Some(1)).unwrap();
                let mut env = VecEnv::new(env_spec(20), k, &cfg).unwrap();
                let d = env.obs_dim();
                let mut obs = vec![0.0f32; k * d];
                let mut final_obs = vec![0.0f32; k * d];
                let mut reward = vec![0.0; k];
                let (mut terminated, mut truncated, mut reset) =
                    (vec![false; k], vec![false; k], vec![false; k]);
                let mut record = vec![0.0; k * STEP_FIELDS.len()];
                let mut episode = vec![0.0; k * EPISODE_WIDTH];
                let mut reset_info = vec![0.0; k * RESET_FIELDS.len()];
                for i in 0..k {
                    env.queue(i, cfg.clone(), 10 + i as u64).unwrap();
                }
                env.reset(&mut batch, &vec![true; k], &mut obs, &mut reset_info)
                    .unwrap();
                // the next episodes, as the Python layer queues them after a reset
                for i in 0..k {
                    env.queue(i, cfg.clone(), 100 + i as u64).unwrap();
                }
                let acts: Vec<f64> = (0..k * 4).map(|j| (j % 7) as f64 / 3.0 - 1.0).collect();
                let active: Vec<bool> = (0..k).map(|i| i % 3 != 1).collect();
                let mut step = |env: &mut VecEnv, batch: &mut Batch, masked: bool| {
                    let mut out = StepOut {
                        obs: &mut obs,
                        final_obs: &mut final_obs,
                        reward: &mut reward,
                        terminated: &mut terminated,
                        truncated: &mut truncated,
                        record: &mut record,
                        episode: &mut episode,
                        reset: &mut reset,
                        reset_info: &mut reset_info,
                    };
                    if masked {
                        env.step_masked(batch, &acts, &active, &mut out).unwrap()
                    } else {
                        env.step(batch, &acts, &mut out).unwrap()
                    }
                };
                step(&mut env, &mut batch, false);
                step(&mut env, &mut batch, true);
                let mut summaries = Vec::with_capacity(6);
                let n = allocations_of(|| {
                    for t in 0..6 {
                        summaries.push(step(&mut env, &mut batch, t % 2 == 1));
                    }
                });
                assert!(
                    summaries.iter().all(|s| !s.any_done && !s.any_reset),
                    "{summaries:?}"
                );
                assert_eq!(n, 0, "{path:?}, K = {k}: {n} allocations");
            }
        });
    }
}

/// The counter counts: a `Vec` made inside `allocations_of` is seen.
#[test]
fn the_counter_sees_an_allocation() {
    let _serial = serial();
    let n = allocations_of(|| {
        let v: Vec<u64> = std::hint::black_box(vec![1, 2, 3]);
        assert_eq!(v.len(), 3);
    });
    assert_eq!(n, 1);
}
