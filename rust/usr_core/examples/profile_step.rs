//! Step a batch for profiling: `cargo run -p usr_core --release --example profile_step -- paper 64 5000`
//! (`pd` instead of `paper`: the benchmark's PD workload; a fourth argument `libm`: `fast_math = false`;
//! the SIMD path from `USR_GYM_SIMD`, e.g. `USR_GYM_SIMD=portable`).
use usr_core::control::controller::ControllerKind;
use usr_core::control::observer::ObserverKind;
use usr_core::control::trigger::TriggerKind;
use usr_core::guidance::los::HeadingKind;
use usr_core::guidance::path::PathKind;
use usr_core::sim::batch::Batch;
use usr_core::sim::config::Config;
use usr_core::world::disturbance::DisturbanceKind;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut c = Config::default();
    if args.get(1).map(String::as_str) == Some("pd") {
        c.controller.kind = ControllerKind::Pd;
        c.observer.kind = ObserverKind::None;
        c.disturbance.kind = DisturbanceKind::None;
        c.trigger.kind = TriggerKind::Time;
        // as `usr_gym.bench.PD_CONFIG`
        c.heading.kind = HeadingKind::Off;
        c.heading.phi_0 = 0.0;
        c.path.kind = PathKind::Line;
    }
    if args.get(4).map(String::as_str) == Some("libm") {
        c.fast_math = false;
    }
    let k: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(64);
    let n: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let mut b = Batch::new(c, k, 0, Some(1)).unwrap();
    let t0 = std::time::Instant::now();
    b.step(n);
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "{:.3} M robot-steps/s ({} path)",
        (k * n) as f64 / dt / 1e6,
        usr_core::plant::dispatch::active().name()
    );
}
