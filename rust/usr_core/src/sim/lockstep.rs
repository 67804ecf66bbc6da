//! Packs of four robots: the plant of Eq. 1 integrated in struct-of-arrays layout.
//!
//! [`step_robots`] is how a batch advances a run of consecutive robots: every aligned group of
//! [`PACK`] robots whose models [`Model::packs_with`] each other (same number of links, same
//! `fast_math`; every other parameter, the current, the disturbance and the time step may differ)
//! is stepped as one pack. Per step, each robot runs its own guidance, trigger, controller and
//! disturbance (`Robot::step_begin`); the pack then gathers the four plant states into
//! struct-of-arrays buffers (`x[i]` = component `i` of the four robots, one [`F64x4`]),
//! integrates all four with one vectorised RK4 step ([`Model::rk4_step_pack`], AVX2 where the CPU
//! has it) and scatters the result back before each robot's observer, divergence check and
//! metrics (`Robot::step_end`). Robots left over (fewer than four, or of another shape) step
//! alone. Lane `l` performs the same IEEE operations as the scalar step of robot `l`
//! ([`crate::plant::lane`]), so a robot's trajectory is bit-identical whether it is packed or not
//! (tested), which keeps results independent of batch size and thread count.

use crate::control::observer::ObserverPack;
use crate::control::trigger::ObserverUpdate;
use crate::plant::lane::{F64x4, PACK};
use crate::plant::model::{Model, ModelScratch};
use crate::sim::robot::Robot;
use crate::world::faults::JointFailure;

/// Advance every robot of `robots` by `n_steps` (diverged robots stay where they are), in packs
/// of [`PACK`] where the models allow it.
pub fn step_robots(robots: &mut [Robot], n_steps: usize) {
    let mut groups = robots.chunks_exact_mut(PACK);
    for g in &mut groups {
        let packable = g.iter().all(|r| r.diverged().is_none())
            && g.iter().all(|r| g[0].model.packs_with(&r.model));
        if packable {
            step_pack(g, n_steps);
        } else {
            for r in g.iter_mut() {
                r.step_n(n_steps);
            }
        }
    }
    for r in groups.into_remainder() {
        r.step_n(n_steps);
    }
}

/// The struct-of-arrays buffers of one pack, allocated once per [`step_robots`] call.
struct PackBuffers {
    x: Vec<F64x4>,
    u: Vec<F64x4>,
    w: Vec<F64x4>,
    d: Vec<F64x4>,
    scratch: ModelScratch<F64x4>,
    /// The observers' pack, built at the first step that packs them.
    obs: Option<ObserverPack>,
}

/// `n_steps` steps of exactly [`PACK`] robots whose models pack together.
fn step_pack(robots: &mut [Robot], n_steps: usize) {
    debug_assert_eq!(robots.len(), PACK);
    let n_links = robots[0].model.params.n_links;
    let len = robots[0].x.len();
    let nj = robots[0].u.len();
    let z = F64x4::default();
    let mut b = PackBuffers {
        x: vec![z; len],
        u: vec![z; nj],
        w: vec![z; nj],
        d: vec![z; nj],
        scratch: ModelScratch::new(n_links),
        obs: None,
    };
    // observer parameters change only between calls (`set_param`, `reconfigure`)
    let obs_packable = robots
        .iter()
        .all(|r| robots[0].observer.packs_with(&r.observer));
    // whether lane l of `b.x` holds robot l's plant state (scattered and not changed since)
    let mut fresh = [false; PACK];
    // whether the last step packed the observers (their pack copy is then current)
    let mut obs_was_packed = false;
    for _ in 0..n_steps {
        let ctx: [_; PACK] = std::array::from_fn(|l| robots[l].step_begin());
        if ctx.iter().all(Option::is_none) {
            return; // all four diverged
        }
        // gather (a diverged robot's lane integrates its frozen, finite state and is dropped);
        // the plant state only where the pack's copy is not the robot's already
        let mut dt = z;
        for (l, r) in robots.iter().enumerate() {
            if !fresh[l] {
                for (xi, &v) in b.x.iter_mut().zip(&r.x) {
                    xi.0[l] = v;
                }
            }
            for j in 0..nj {
                b.u[j].0[l] = r.u[j];
                b.w[j].0[l] = r.w[j];
            }
            dt.0[l] = r.cfg.dt;
        }
        let lin = std::array::from_fn(|l| robots[l].lin);
        let models: [&Model; PACK] = std::array::from_fn(|l| &robots[l].model);
        Model::rk4_step_pack(
            models,
            &mut b.x,
            &b.u,
            &b.w,
            lin,
            dt,
            &mut b.d,
            &mut b.scratch,
        );
        // scatter, then each robot's fault handling
        let mut obs_due = [false; PACK];
        for (l, (r, c)) in robots.iter_mut().zip(ctx).enumerate() {
            let Some(c) = c else {
                fresh[l] = false;
                continue;
            };
            for (xv, xi) in r.x.iter_mut().zip(&b.x) {
                *xv = xi.0[l];
            }
            for (dv, di) in r.d.iter_mut().zip(&b.d) {
                *dv = di.0[l];
            }
            // a locked joint is written into the robot's state after the plant step
            fresh[l] = c.failure != JointFailure::Lock;
            obs_due[l] = r.step_fault(c);
        }
        // the observers: as one pack when all four take a ZOH step on the fast path, else alone
        let pack_obs = obs_packable
            && obs_due.iter().all(|&o| o)
            && robots
                .iter()
                .all(|r| r.trigger.params().observer_update == ObserverUpdate::Zoh);
        // the pack's estimates are the observers' own after a packed step (nothing else writes
        // a fixed-time observer's estimates inside this loop)
        let obs_fresh = std::mem::replace(&mut obs_was_packed, pack_obs);
        if pack_obs {
            let obs = b.obs.get_or_insert_with(|| ObserverPack::new(nj));
            for (l, (r, c)) in robots.iter().zip(&ctx).enumerate() {
                let v_t = c.as_ref().map_or(0.0, |c| c.v_t);
                let (y, dt) = (r.trigger.transmitted(), r.cfg.dt);
                obs.gather(l, &r.observer, !obs_fresh, y, &r.u, v_t, dt);
            }
            let finite = obs.step(std::array::from_fn(|l| &robots[l].observer));
            for (l, r) in robots.iter_mut().enumerate() {
                obs.commit(l, &mut r.observer, finite[l]);
            }
        } else {
            for (r, (c, due)) in robots.iter_mut().zip(ctx.iter().zip(obs_due)) {
                if let (Some(c), true) = (c, due) {
                    r.step_observer(*c);
                }
            }
        }
        for (l, (r, c)) in robots.iter_mut().zip(ctx).enumerate() {
            if let Some(c) = c {
                r.step_finish(c);
                // divergence restores the state of the step's start
                fresh[l] &= r.diverged().is_none();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::controller::ControllerKind;
    use crate::control::observer::ObserverKind;
    use crate::control::trigger::TriggerKind;
    use crate::guidance::path::Path;
    use crate::sim::config::Config;
    use crate::sim::robot::ParamChange;
    use crate::world::disturbance::DisturbanceKind;
    use proptest::prelude::*;
    use std::sync::Arc;

    fn robots(cfgs: &[Config], seed: u64) -> Vec<Robot> {
        cfgs.iter()
            .enumerate()
            .map(|(i, c)| {
                let path = Arc::new(Path::new(&c.path).unwrap());
                Robot::new(Arc::new(c.clone()), path, seed, i as u64).unwrap()
            })
            .collect()
    }

    fn assert_same(a: &[Robot], b: &[Robot]) {
        for (ra, rb) in a.iter().zip(b) {
            let bits = |r: &Robot| r.state().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(ra), bits(rb));
            assert_eq!(ra.torques(), rb.torques());
            assert_eq!(ra.events_total(), rb.events_total());
            assert_eq!(ra.diverged(), rb.diverged());
            let m = |r: &Robot| r.metrics().values().map(f64::to_bits);
            assert_eq!(m(ra), m(rb));
        }
    }

    fn variant(i: usize, fast: bool) -> Config {
        let mut c = Config {
            fast_math: fast,
            ..Config::default()
        };
        match i % 4 {
            0 => {}
            1 => {
                c.controller.kind = ControllerKind::Pd;
                c.observer.kind = ObserverKind::None;
                c.disturbance.kind = DisturbanceKind::None;
                c.trigger.kind = TriggerKind::Time;
            }
            2 => {
                c.current.u_x = 0.05;
                c.current.u_y = -0.02;
                c.robot.m = 0.7;
                c.disturbance.kind = DisturbanceKind::External;
            }
            _ => {
                c.observer.kind = ObserverKind::Linear;
                c.controller.kind = ControllerKind::Ref2;
                c.dt = 5e-4;
            }
        }
        c
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(8))]
        /// Packed and alone, every robot follows the same bits, with per-lane parameters,
        /// controllers, observers, disturbances and time steps that differ across the pack.
        #[test]
        fn packed_robots_match_scalar_robots(k in 1usize..11, rot in 0usize..4,
                                             seed in 0u64..1000, fast in proptest::bool::ANY) {
            let cfgs: Vec<Config> = (0..k).map(|i| variant(i + rot, fast)).collect();
            let mut alone = robots(&cfgs, seed);
            let mut packed = robots(&cfgs, seed);
            for r in &mut alone {
                r.step_n(300);
            }
            step_robots(&mut packed, 150);
            step_robots(&mut packed, 150);
            assert_same(&alone, &packed);
        }
    }

    /// Four fixed-time observers that pack (per-lane masses, currents, disturbances, time
    /// steps, trigger thresholds), so the observer pack runs, against each robot alone.
    fn observer_variant(i: usize) -> Config {
        let mut c = Config::default();
        match i % 4 {
            0 => {}
            1 => {
                c.robot.m = 0.7;
                c.disturbance.kind = DisturbanceKind::External;
            }
            2 => {
                c.current.u_x = -0.04;
                c.trigger.kind = TriggerKind::Static;
            }
            _ => c.dt = 5e-4,
        }
        c
    }

    /// A joint that locks (or goes limp) mid-run in one lane of a pack: the lock writes the
    /// robot's state after the plant step, which the pack must pick up.
    #[test]
    fn joint_faults_in_a_pack_match_alone() {
        use crate::world::faults::JointFailure;
        for kind in [JointFailure::Lock, JointFailure::Limp] {
            let mut cfgs: Vec<Config> = (0..PACK).map(observer_variant).collect();
            cfgs[1].faults.joint_failure = kind;
            cfgs[1].faults.joint = 4;
            cfgs[1].faults.time = 0.2;
            let mut alone = robots(&cfgs, 4);
            let mut packed = robots(&cfgs, 4);
            for r in &mut alone {
                r.step_n(600);
            }
            step_robots(&mut packed, 600);
            assert_eq!(packed[1].failure(), (kind, 4));
            assert_same(&alone, &packed);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(6))]
        #[test]
        fn packed_observers_match_scalar_observers(k in 4usize..10, rot in 0usize..4,
                                                   seed in 0u64..1000) {
            let cfgs: Vec<Config> = (0..k).map(|i| observer_variant(i + rot)).collect();
            let mut alone = robots(&cfgs, seed);
            let mut packed = robots(&cfgs, seed);
            for r in &mut alone {
                r.step_n(400);
            }
            step_robots(&mut packed, 400);
            assert_same(&alone, &packed);
            for (a, b) in alone.iter().zip(&packed) {
                let (a1, a2, a3) = a.estimates();
                let (b1, b2, b3) = b.estimates();
                prop_assert_eq!([a1, a2, a3].concat(), [b1, b2, b3].concat());
            }
        }
    }

    /// One robot switched to the output predictor and back at run time: the four pack while
    /// all use ZOH and step alone otherwise, so the pack's copy of the estimates must be
    /// refreshed after the steps alone.
    #[test]
    fn observers_switching_between_packed_and_alone_match() {
        let mut cfgs: Vec<Config> = (0..PACK).map(observer_variant).collect();
        for (i, c) in cfgs.iter_mut().enumerate() {
            c.trigger.kind = if i == 2 {
                TriggerKind::Dynamic
            } else {
                TriggerKind::Time
            };
        }
        let mut alone = robots(&cfgs, 8);
        let mut packed = robots(&cfgs, 8);
        for (k, upd) in [
            ObserverUpdate::Zoh,
            ObserverUpdate::OutputPredictor,
            ObserverUpdate::Zoh,
        ]
        .into_iter()
        .enumerate()
        {
            for rs in [&mut alone, &mut packed] {
                let mut p = rs[2].trigger.params().clone();
                p.observer_update = upd;
                rs[2].apply_param(ParamChange::Trigger(p));
            }
            for r in &mut alone {
                r.step_n(500);
            }
            step_robots(&mut packed, 500);
            let events = packed[2].events_total();
            assert!(
                events > 10 && events < 450 * (k as u64 + 1),
                "{events} events"
            );
        }
        assert_same(&alone, &packed);
        for (a, b) in alone.iter().zip(&packed) {
            let (a1, a2, a3) = a.estimates();
            let (b1, b2, b3) = b.estimates();
            assert_eq!([a1, a2, a3].concat(), [b1, b2, b3].concat());
        }
    }

    #[test]
    fn observer_pack_step_matches_observer_step_bit_for_bit() {
        let cfgs: Vec<Config> = (0..PACK).map(observer_variant).collect();
        let mut rs = robots(&cfgs, 2);
        for r in &mut rs {
            r.step_n(250); // distinct, nonzero estimates and measurements
        }
        let n = rs[0].n_joints();
        let mut pack = ObserverPack::new(n);
        let mut solo: Vec<_> = rs.iter().map(|r| r.observer.clone()).collect();
        for (l, r) in rs.iter().enumerate() {
            let v_t = r.state()[r.index().v_t()];
            pack.gather(
                l,
                &r.observer,
                true,
                r.trigger.transmitted(),
                r.torques(),
                v_t,
                r.cfg.dt,
            );
            solo[l].step(r.trigger.transmitted(), r.torques(), v_t, r.cfg.dt, true);
        }
        let finite = pack.step(std::array::from_fn(|l| &rs[l].observer));
        assert_eq!(finite, [true; PACK]);
        for (l, r) in rs.iter_mut().enumerate() {
            pack.commit(l, &mut r.observer, finite[l]);
            assert_eq!(r.observer.zhat_1(), solo[l].zhat_1());
            assert_eq!(r.observer.zhat_2(), solo[l].zhat_2());
            assert_eq!(r.observer.zhat_3(), solo[l].zhat_3());
        }
        // an observer of another kind does not pack
        let mut lin = Config::default();
        lin.observer.kind = ObserverKind::Linear;
        let other = robots(&[lin], 0);
        assert!(!rs[0].observer.packs_with(&other[0].observer));
    }

    /// Robots of other sizes in one batch: a group with mixed link counts steps alone, groups
    /// of one size pack; everything matches stepping each robot alone.
    #[test]
    fn mixed_link_counts_match_alone() {
        let cfgs: Vec<Config> = [10, 10, 10, 10, 6, 10, 10, 10, 12, 12, 12, 12]
            .iter()
            .enumerate()
            .map(|(i, &n)| {
                let mut c = observer_variant(i);
                c.robot.n_links = n;
                c
            })
            .collect();
        let mut alone = robots(&cfgs, 3);
        let mut packed = robots(&cfgs, 3);
        for r in &mut alone {
            r.step_n(300);
        }
        step_robots(&mut packed, 300);
        assert_same(&alone, &packed);
    }

    #[test]
    fn portable_pack_matches_avx2_pack() {
        let cfgs: Vec<Config> = (0..4)
            .map(|i| variant(i, true))
            .chain((0..4).map(observer_variant))
            .collect();
        let mut a = robots(&cfgs, 5);
        let mut b = robots(&cfgs, 5);
        step_robots(&mut a, 400);
        crate::plant::fastmath::set_force_portable(true);
        step_robots(&mut b, 400);
        crate::plant::fastmath::set_force_portable(false);
        assert_same(&a, &b);
    }

    #[test]
    fn a_diverging_lane_leaves_the_others_untouched() {
        // beta = 0 puts every joint in phase, far beyond the valid region (robot.rs's test)
        let mut bad = Config::default();
        bad.gait.alpha = 0.5;
        bad.gait.beta = 0.0;
        bad.suppression.enabled = false;
        let cfgs = vec![Config::default(), bad, Config::default(), Config::default()];
        let mut packed = robots(&cfgs, 1);
        let mut alone = robots(&cfgs, 1);
        step_robots(&mut packed, 60_000);
        for r in &mut alone {
            r.step_n(60_000);
        }
        assert!(packed[1].diverged().is_some());
        assert!(packed[0].diverged().is_none());
        assert!(packed
            .iter()
            .all(|r| r.state().iter().all(|v| v.is_finite())));
        assert_same(&alone, &packed);
    }
}
