//! The SIMD paths against each other and against usr_core 0.2.0.
//!
//! `portable` keeps the arithmetic of 0.2.0 bit for bit: the hashes below were recorded from
//! 0.2.0 (`Batch::new(cfg, 9, 7, Some(1))`, 3000 steps; state, torques, estimates and metrics of
//! all nine robots; the ideal observer's observer errors, 0 since, not hashed). Every FMA path
//! this CPU runs stays within [`CROSS_PATH_TOL`] of `portable` after 10 s of closed loop (the
//! measured worst case is in docs/model.md; measure it with
//! `cargo run -p usr_core --release --example simd_paths -- 10 64`).
use usr_core::control::controller::ControllerKind;
use usr_core::control::observer::ObserverKind;
use usr_core::control::trigger::TriggerKind;
use usr_core::plant::dispatch::{self, SimdPath};
use usr_core::sim::batch::Batch;
use usr_core::sim::config::Config;
use usr_core::sim::metrics::METRIC_NAMES;
use usr_core::world::disturbance::DisturbanceKind;

/// Largest relative state difference (`|x - x'|_inf / |x|_inf` per robot) allowed between two
/// paths after 10 s of closed loop.
const CROSS_PATH_TOL: f64 = 1e-8;

/// Metrics the core reports beyond 0.2.0's.
const ADDED_METRICS: [&str; 1] = ["head_osc_rms"];

/// Metrics defined differently since 0.2.0 for the ideal observer (`observer.kind = "none"`,
/// case 1): 0, where 0.2.0 compared the true state at the step's start with it at its end.
const IDEAL_OBSERVER_METRICS: [&str; 3] = ["obs_err_phi", "obs_err_vphi", "obs_err_d"];

fn fnv(h: &mut u64, v: f64) {
    for b in v.to_bits().to_le_bytes() {
        *h ^= u64::from(b);
        *h = h.wrapping_mul(0x100_0000_01b3);
    }
}

fn case(i: usize) -> Config {
    let mut c = Config::default();
    if i == 1 {
        c.controller.kind = ControllerKind::Pd;
        c.observer.kind = ObserverKind::None;
        c.disturbance.kind = DisturbanceKind::None;
        c.trigger.kind = TriggerKind::Time;
    }
    if i == 2 {
        c.fast_math = false;
        c.disturbance.kind = DisturbanceKind::External;
    }
    c
}

fn hash(b: &Batch, ideal: bool) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for r in b.robots() {
        for &v in r.state() {
            fnv(&mut h, v);
        }
        for &v in r.torques() {
            fnv(&mut h, v);
        }
        let z = r.estimates();
        for &v in z.zhat_1.iter().chain(z.zhat_2).chain(z.zhat_3) {
            fnv(&mut h, v);
        }
        // the metrics of 0.2.0 (metrics added since are not in the recorded hashes)
        for (name, v) in METRIC_NAMES.iter().zip(r.metrics().values()) {
            if ideal && IDEAL_OBSERVER_METRICS.contains(name) {
                assert_eq!(v, 0.0, "{name} of the ideal observer");
            } else if !ADDED_METRICS.contains(name) {
                fnv(&mut h, v);
            }
        }
    }
    h
}

#[test]
fn portable_path_gives_the_bits_of_0_2_0() {
    let want = [
        0x4a7b_e13b_02aa_e569_u64,
        // without the ideal observer's errors (the code that gave 0.2.0's 0xfb08_766f_672b_82a3
        // with them gives this without them)
        0xaf43_b3c8_524c_06f5,
        0x2083_8e1b_688a_1e23,
    ];
    for (i, &w) in want.iter().enumerate() {
        for threads in [1, 2] {
            let h = dispatch::with_path(SimdPath::Portable, || {
                let mut b = Batch::new(case(i), 9, 7, Some(threads)).unwrap();
                b.step(3000);
                hash(&b, i == 1)
            });
            assert_eq!(h, w, "case {i}, {threads} threads: {h:#018x}");
        }
    }
}

#[test]
fn every_path_is_deterministic_across_batch_size_and_threads() {
    for p in SimdPath::ALL {
        if !p.runnable() {
            eprintln!(
                "skipped the {} path: this CPU lacks {}",
                p.name(),
                p.needs()
            );
            continue;
        }
        dispatch::with_path(p, || {
            let run = |k: usize, threads: usize| {
                let mut b = Batch::new(case(0), k, 3, Some(threads)).unwrap();
                b.step(700);
                b.robots()
                    .iter()
                    .map(|r| r.state().iter().map(|v| v.to_bits()).collect::<Vec<_>>())
                    .collect::<Vec<_>>()
            };
            let big = run(21, 1);
            for (k, t) in [(21, 2), (21, 3), (5, 1), (13, 2)] {
                assert_eq!(
                    run(k, t)[..],
                    big[..k],
                    "{}: k = {k}, {t} threads",
                    p.name()
                );
            }
        });
    }
}

#[test]
fn fma_paths_stay_within_the_tolerance_of_portable_after_10_s() {
    let steps = 10_000; // 10 s at dt = 1 ms
    let run = |i: usize, p: SimdPath| {
        dispatch::with_path(p, || {
            let mut b = Batch::new(case(i), 16, 11, Some(2)).unwrap();
            b.step(steps);
            b
        })
    };
    for i in 0..3 {
        let base = run(i, SimdPath::Portable);
        for p in dispatch::runnable().into_iter().filter(|p| p.fma()) {
            let b = run(i, p);
            let mut worst = 0.0f64;
            let mut differs = false;
            for (ra, rb) in base.robots().iter().zip(b.robots()) {
                let scale = ra.state().iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for (x, y) in ra.state().iter().zip(rb.state()) {
                    worst = worst.max((x - y).abs() / scale);
                    differs |= x.to_bits() != y.to_bits();
                }
            }
            assert!(worst <= CROSS_PATH_TOL, "case {i}, {}: {worst:e}", p.name());
            // the paths are distinct arithmetic: FMA changes rounding somewhere
            assert!(differs, "case {i}, {}: identical to portable", p.name());
        }
    }
}
