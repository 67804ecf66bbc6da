//! How far apart the SIMD paths' trajectories end: `cargo run -p usr_core --release --example
//! simd_paths -- 10 64` (seconds of closed loop, robots). For each workload (the default paper
//! stack, the PD workload, `fast_math = false`) and each runnable FMA path it prints the largest
//! relative state difference from the `portable` path over the robots,
//! `max_k |x_k - x_k'|_inf / |x_k|_inf`, and how many trigger events differ.
use usr_core::control::controller::ControllerKind;
use usr_core::control::observer::ObserverKind;
use usr_core::control::trigger::TriggerKind;
use usr_core::plant::dispatch::{self, SimdPath};
use usr_core::sim::batch::Batch;
use usr_core::sim::config::Config;
use usr_core::world::disturbance::DisturbanceKind;

fn run(c: &Config, k: usize, steps: usize, p: SimdPath) -> Batch {
    dispatch::with_path(p, || {
        let mut b = Batch::new(c.clone(), k, 11, Some(1)).unwrap();
        b.step(steps);
        b
    })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let secs: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let k: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(64);
    for name in ["paper", "pd", "paper_libm"] {
        let mut c = Config::default();
        if name == "pd" {
            c.controller.kind = ControllerKind::Pd;
            c.observer.kind = ObserverKind::None;
            c.disturbance.kind = DisturbanceKind::None;
            c.trigger.kind = TriggerKind::Time;
        }
        if name == "paper_libm" {
            c.fast_math = false;
        }
        let steps = (secs / c.dt).round() as usize;
        let base = run(&c, k, steps, SimdPath::Portable);
        for p in dispatch::runnable().into_iter().filter(|p| p.fma()) {
            let b = run(&c, k, steps, p);
            let mut worst = 0.0f64;
            let mut events = 0u64;
            for (ra, rb) in base.robots().iter().zip(b.robots()) {
                let scale = ra.state().iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let diff = ra
                    .state()
                    .iter()
                    .zip(rb.state())
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                worst = worst.max(diff / scale);
                events += ra.events_total().abs_diff(rb.events_total());
            }
            println!(
                "{name:>10} {:>7}: {secs} s, {k} robots: max relative state difference {worst:.3e}, event counts differ by {events}",
                p.name()
            );
        }
    }
}
