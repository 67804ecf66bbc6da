//! The observer's integrators against each other: `cargo run -p usr_core --release --example
//! observer_integrators -- 10 32` (seconds of closed loop, robots; the default paper stack).
//! Prints, per integrator, the estimation errors against the truth (`max |zhat_1 - phi|`,
//! `max |zhat_3 - d|` over robots and joints at the end) and the largest difference of the
//! estimates and of the plant state from the `rk4` run.
use usr_core::control::observer::ObserverIntegrator;
use usr_core::sim::batch::Batch;
use usr_core::sim::config::Config;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let secs: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let k: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(32);
    let run = |integ: ObserverIntegrator| {
        let mut c = Config::default();
        c.observer.integrator = integ;
        let steps = (secs / c.dt).round() as usize;
        let mut b = Batch::new(c, k, 5, Some(1)).unwrap();
        let t0 = std::time::Instant::now();
        b.step(steps);
        let rate = (k * steps) as f64 / t0.elapsed().as_secs_f64() / 1e6;
        (b, rate)
    };
    let (base, base_rate) = run(ObserverIntegrator::Rk4);
    let heun = run(ObserverIntegrator::Heun);
    for (integ, (b, rate)) in [
        (ObserverIntegrator::Rk4, (&base, base_rate)),
        (ObserverIntegrator::Heun, (&heun.0, heun.1)),
    ] {
        let (mut e1, mut e3, mut dz3, mut dz1, mut dx) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for (r, r0) in b.robots().iter().zip(base.robots()) {
            let ix = r.index();
            let (z, y) = (r.estimates(), r0.estimates());
            let (z1, z3, y1, y3) = (z.zhat_1, z.zhat_3, y.zhat_1, y.zhat_3);
            let x = r.state();
            for j in 0..r.n_joints() {
                e1 = e1.max((z1[j] - x[ix.phi().start + j]).abs());
                e3 = e3.max((z3[j] - r.disturbance()[j]).abs());
                dz1 = dz1.max((z1[j] - y1[j]).abs());
                dz3 = dz3.max((z3[j] - y3[j]).abs());
            }
            let scale = r0.state().iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (a, c) in x.iter().zip(r0.state()) {
                dx = dx.max((a - c).abs() / scale);
            }
        }
        println!(
            "{integ:?}: {secs} s, {k} robots: |zhat_1 - phi| <= {e1:.2e} rad, |zhat_3 - d| <= {e3:.2e} rad/s^2; \
             from rk4: zhat_1 {dz1:.2e} rad, zhat_3 {dz3:.2e} rad/s^2, state (relative) {dx:.2e}; {rate:.3} M robot-steps/s"
        );
    }
}
