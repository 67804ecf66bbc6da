//! Robot-steps per second of the inner step (N = 10, dt = 1 ms).
//!
//! `pd`: model + feedback-linearising PD, true state, no disturbance, time triggering, heading
//! control off, a straight path: the Python benchmark's `usr_gym.bench.PD_CONFIG`.
//! `paper`: fixed-time ESO + NTSM + dynamic triggering + composite disturbance (the default).
//! `paper_libm`: the same with `fast_math = false` (libm `powf`/`sin_cos`, the reference path).
//! Run: `cargo bench -p usr_core --bench step`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;
use usr_core::control::controller::ControllerKind;
use usr_core::control::observer::ObserverKind;
use usr_core::control::trigger::TriggerKind;
use usr_core::guidance::los::HeadingKind;
use usr_core::guidance::path::PathKind;
use usr_core::sim::batch::Batch;
use usr_core::sim::config::Config;
use usr_core::world::disturbance::DisturbanceKind;

fn pd_config() -> Config {
    let mut c = Config::default();
    c.controller.kind = ControllerKind::Pd;
    c.observer.kind = ObserverKind::None;
    c.disturbance.kind = DisturbanceKind::None;
    c.trigger.kind = TriggerKind::Time;
    c.heading.kind = HeadingKind::Off;
    c.heading.phi_0 = 0.0;
    c.path.kind = PathKind::Line;
    c
}

fn bench(c: &mut Criterion) {
    let steps = 100;
    let mut g = c.benchmark_group("robot_steps");
    let libm = Config {
        fast_math: false,
        ..Config::default()
    };
    for (name, cfg) in [
        ("pd", pd_config()),
        ("paper", Config::default()),
        ("paper_libm", libm),
    ] {
        for (k, threads) in [(1usize, 1usize), (1024, 1), (1024, 2)] {
            let mut b = Batch::new(cfg.clone(), k, 0, Some(threads)).unwrap();
            g.throughput(Throughput::Elements((k * steps) as u64));
            g.sample_size(10);
            g.bench_function(format!("{name}/K={k}/threads={threads}"), |bch| {
                bch.iter(|| {
                    b.step(black_box(steps));
                });
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
