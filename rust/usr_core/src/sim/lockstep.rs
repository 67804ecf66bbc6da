//! Packs of robots: the plant of Eq. 1 integrated in struct-of-arrays layout.
//!
//! [`step_robots`] is how a batch advances a run of consecutive robots: every aligned group of
//! `L` robots (`L` = the lanes of the SIMD path, 4 or 8: [`crate::plant::dispatch`]) whose models
//! [`Model::packs_with`] each other (same number of links, same `fast_math`; every other
//! parameter, the current, the disturbance and the time step may differ) is stepped as one
//! pack. Per step, each robot runs its own guidance, trigger, controller and disturbance
//! (`Robot::step_begin`); the pack then gathers the plant states into struct-of-arrays buffers
//! (`x[i]` = component `i` of the pack's robots, one pack value), integrates them with one
//! vectorised RK4 step ([`Model::rk4_step_pack`]) and scatters the result back before each
//! robot's observer, divergence check and metrics (`Robot::step_end`). The fixed-time observers
//! of the pack's robots step as one observer pack of the same width ([`ObserverPack`]) where they
//! allow it.
//! Robots left over (fewer than `L`, or of another shape) step alone on the same path; on the
//! 8-lane paths four or more left over first step as one 4-lane pack. Lane `l`
//! performs the same IEEE operations as the one-robot step of robot `l` on the same path
//! ([`crate::plant::simd`]), so a robot's trajectory is bit-identical whether it is packed or
//! not (tested for every path this CPU runs), which keeps results independent of batch size and
//! thread count.

use crate::control::observer::{ObserverPack, PsiLanes};
use crate::control::trigger::ObserverUpdate;
use crate::plant::dispatch::{self, SimdPath};
use crate::plant::model::{DivergenceParams, Model, ModelScratch, StateIndex};
use crate::plant::simd::{
    finite_acc, finite_lanes, scatter_lanes, F64x4, F64x4Fma, F64x8Fma, Real, MAX_LANES,
};
use crate::sim::robot::{PackChecks, Robot};
use crate::world::faults::JointFailure;
use std::any::Any;
use std::cell::RefCell;

/// Advance every robot of `robots` by `n_steps` (diverged robots stay where they are), in packs
/// of the calling thread's SIMD path ([`dispatch::active`]) where the models allow it.
pub fn step_robots(robots: &mut [Robot], n_steps: usize) {
    let path = dispatch::active();
    // robots stepped alone use the same path (`Model::rk4_step` reads it)
    dispatch::with_path(path, || match path {
        SimdPath::Portable => step_robots_with::<F64x4>(path, robots, n_steps),
        SimdPath::Avx2 => step_robots_fma::<F64x4Fma>(path, robots, n_steps),
        SimdPath::Avx2x8 | SimdPath::Avx512 => step_robots_fma::<F64x8Fma>(path, robots, n_steps),
    });
}

/// [`step_robots_with`] on an FMA path, with the pack driver ([`step_pack_with`] and what is
/// inlined into it: the gathers, the divergence and finiteness tests of the pack, the
/// observer-error sums) compiled for AVX2 and FMA, so that its pack values take 256-bit
/// registers instead of SSE2's 128-bit ones. The same IEEE operations (Rust does not contract
/// `a * b + c`, and `mul_add` is exact everywhere), so the same bits.
fn step_robots_fma<V: PsiLanes + 'static>(path: SimdPath, robots: &mut [Robot], n_steps: usize) {
    #[cfg(x86_simd)]
    {
        // SAFETY: an FMA path is active only where the CPU runs AVX2 and FMA (`dispatch`).
        unsafe { step_robots_avx2_fma::<V>(path, robots, n_steps) }
    }
    #[cfg(not(x86_simd))]
    step_robots_with::<V>(path, robots, n_steps);
}

/// [`step_robots_with`] compiled for AVX2 and FMA.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
unsafe fn step_robots_avx2_fma<V: PsiLanes + 'static>(
    path: SimdPath,
    robots: &mut [Robot],
    n_steps: usize,
) {
    step_robots_with::<V>(path, robots, n_steps);
}

#[inline(always)]
fn step_robots_with<V: PsiLanes + 'static>(path: SimdPath, robots: &mut [Robot], n_steps: usize) {
    let mut groups = robots.chunks_exact_mut(V::LANES);
    for g in &mut groups {
        step_group::<V>(path, g, n_steps);
    }
    let mut rest = groups.into_remainder();
    // on the 8-lane paths four or more robots left over step as one 4-lane pack: a lane of the
    // FMA paths has the same bits in a pack of four, in a pack of eight and alone
    // (through the 4-lane driver, so that its pack step has one caller and stays inlined there)
    if V::LANES == 8 && rest.len() >= 4 {
        let (four, tail) = rest.split_at_mut(4);
        step_robots_fma::<F64x4Fma>(path, four, n_steps);
        rest = tail;
    }
    for r in rest {
        r.step_n(n_steps);
    }
}

/// `n_steps` steps of `V::LANES` robots: as one pack where their models pack together and
/// none has diverged, else each alone.
#[inline(always)]
fn step_group<V: PsiLanes + 'static>(path: SimdPath, g: &mut [Robot], n_steps: usize) {
    let packable = g.iter().all(|r| r.diverged().is_none())
        && g.iter().all(|r| g[0].model.packs_with(&r.model));
    if packable {
        step_pack::<V>(path, g, n_steps);
    } else {
        for r in g.iter_mut() {
            r.step_n(n_steps);
        }
    }
}

/// The struct-of-arrays buffers of one pack of robots of `n_links` links. Each thread keeps
/// the buffers of its last packs ([`take_buffers`]), so a step allocates nothing once a thread
/// has stepped a pack of that shape; every buffer is written before it is read in a step, and
/// the observer packs are gathered in full at the first packed step of each call, so reused
/// buffers give the bits of fresh ones.
struct PackBuffers<V> {
    n_links: usize,
    x: Vec<V>,
    u: Vec<V>,
    w: Vec<V>,
    d: Vec<V>,
    scratch: ModelScratch<V>,
    /// The observer pack, built at the first step that packs the observers.
    obs: Option<ObserverPack<V>>,
}

impl<V: PsiLanes> PackBuffers<V> {
    fn new(n_links: usize, len: usize, nj: usize) -> Self {
        let z = V::splat(0.0);
        Self {
            n_links,
            x: vec![z; len],
            u: vec![z; nj],
            w: vec![z; nj],
            d: vec![z; nj],
            scratch: ModelScratch::new(n_links),
            obs: None,
        }
    }
}

/// How many pack shapes (lane type and link count) a thread keeps buffers for.
const KEPT_SHAPES: usize = 4;

thread_local! {
    /// The calling thread's [`PackBuffers`], one per pack shape it stepped last.
    static BUFFERS: RefCell<Vec<Box<dyn Any>>> = const { RefCell::new(Vec::new()) };
}

/// The calling thread's buffers for packs of `n_links` links (allocated at the first call of
/// that shape on this thread); [`keep_buffers`] returns them. Not a function taking the step as
/// a closure: a closure the inliner leaves out of line loses the target features of the FMA
/// paths' driver ([`step_robots_fma`]).
fn take_buffers<V: PsiLanes + 'static>(n_links: usize, len: usize, nj: usize) -> Box<dyn Any> {
    let fits = |b: &Box<dyn Any>| {
        b.downcast_ref::<PackBuffers<V>>()
            .is_some_and(|b| b.n_links == n_links)
    };
    let kept = BUFFERS.with_borrow_mut(|v| v.iter().position(fits).map(|i| v.swap_remove(i)));
    kept.unwrap_or_else(|| Box::new(PackBuffers::<V>::new(n_links, len, nj)))
}

/// Keep `b` ([`take_buffers`]) for the calling thread's next packs (the last [`KEPT_SHAPES`]
/// shapes).
fn keep_buffers(b: Box<dyn Any>) {
    BUFFERS.with_borrow_mut(|v| {
        if v.len() >= KEPT_SHAPES {
            v.remove(0);
        }
        v.push(b);
    });
}

/// The pack shapes of a batch's robots, for [`prepare_buffers`]: the distinct link counts
/// (at most [`KEPT_SHAPES`], the first ones in robot order) with their state and joint
/// counts, and whether any robot's observer takes the observer pack.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PackShapes {
    /// `(n_links, state length, joints)` of each shape.
    shapes: [(usize, usize, usize); KEPT_SHAPES],
    count: usize,
    observers: bool,
}

impl PackShapes {
    /// The shapes of `robots`.
    pub(crate) fn of(robots: &[Robot]) -> PackShapes {
        let mut s = PackShapes {
            shapes: [(0, 0, 0); KEPT_SHAPES],
            count: 0,
            observers: false,
        };
        for r in robots {
            let n = r.model.params.n_links;
            if s.count < KEPT_SHAPES && s.shapes[..s.count].iter().all(|sh| sh.0 != n) {
                s.shapes[s.count] = (n, r.plant.x.len(), r.plant.u.len());
                s.count += 1;
            }
            s.observers |= r.observer.packable();
        }
        s
    }
}

/// Make the calling thread's pack buffers for `shapes` on the SIMD path `path`, as its first
/// packed step of each shape would: the packs of the path's width and, on the 8-lane paths,
/// the 4-lane packs of leftover robots, each with its observer pack where `shapes.observers`
/// (as many shapes as the thread keeps: [`KEPT_SHAPES`], half of them on the 8-lane paths).
/// A batch runs this on every worker thread before its pool's first step, so that no worker
/// allocates in a later step, whichever packs the pool's scheduling gives it.
pub(crate) fn prepare_buffers(path: SimdPath, shapes: &PackShapes) {
    // the shapes the thread keeps: on the 8-lane paths two lane types per link count
    fn prepare<V: PsiLanes + 'static>(shapes: &PackShapes, kept: usize) {
        for &(n_links, len, nj) in &shapes.shapes[..shapes.count.min(kept)] {
            let mut b = take_buffers::<V>(n_links, len, nj);
            if shapes.observers {
                let buffers = b
                    .downcast_mut::<PackBuffers<V>>()
                    .expect("take_buffers gives this shape");
                buffers.obs.get_or_insert_with(|| ObserverPack::new(nj));
            }
            keep_buffers(b);
        }
    }
    match path {
        SimdPath::Portable => prepare::<F64x4>(shapes, KEPT_SHAPES),
        SimdPath::Avx2 => prepare::<F64x4Fma>(shapes, KEPT_SHAPES),
        SimdPath::Avx2x8 | SimdPath::Avx512 => {
            prepare::<F64x4Fma>(shapes, KEPT_SHAPES / 2);
            prepare::<F64x8Fma>(shapes, KEPT_SHAPES / 2);
        }
    }
}

/// Per lane, whether the plant state `x` (struct of arrays in the layout `ix`) passes
/// [`Model::check_divergence`] with lane `l`'s limits `lims[l]`: the same comparisons on the
/// same values (the joint and rate tests as maxima of `|.|`, equal to the tests of each
/// entry once every entry is finite), in one branch-free pass over the pack. `true` means that
/// check returns `None` for the robot of lane `l`; on `false` the robot's own check names the
/// reason.
fn plant_fine<V: Real>(x: &[V], ix: StateIndex, lims: &[DivergenceParams]) -> [bool; MAX_LANES] {
    let zero = V::splat(0.0);
    let finite = finite_lanes(x.iter().fold(zero, |acc, &v| finite_acc(acc, v)));
    // max |.| over the entries (0 for none: every limit is positive); `a > m ? a : m` per
    // lane is one vector max (a NaN lane is caught by `finite`)
    let max_abs = |r: &[V]| {
        r.iter().fold(zero, |m, v| {
            V::from_fn(|l| {
                let (a, m) = (v.lane(l).abs(), m.lane(l));
                if a > m {
                    a
                } else {
                    m
                }
            })
        })
    };
    let phi = max_abs(&x[ix.phi()]);
    let rate = max_abs(&x[ix.v_phi()]);
    let mut fine = [false; MAX_LANES];
    for (l, (f, lim)) in fine.iter_mut().zip(lims).enumerate() {
        let (vt, vn) = (x[ix.v_t()].lane(l), x[ix.v_n()].lane(l));
        let v_theta = x[ix.v_theta()].lane(l).abs();
        *f = finite[l]
            && vt * vt + vn * vn <= lim.max_speed * lim.max_speed
            && phi.lane(l) <= lim.max_joint_angle
            && rate.lane(l) <= lim.max_joint_rate
            && v_theta <= lim.max_joint_rate
            && x[ix.px()].lane(l).abs() <= lim.max_position
            && x[ix.py()].lane(l).abs() <= lim.max_position;
    }
    fine
}

/// Lane `l` of the pack's plant state `x` and disturbance estimate `d` into robot `l`, for
/// every lane ([`scatter_lanes`]), the robot's state before it into its `x_prev`.
fn scatter_all<V: Real>(robots: &mut [Robot], x: &[V], d: &[V]) {
    fn with_n<V: Real, const N: usize>(robots: &mut [Robot], x: &[V], d: &[V]) {
        let mut rs = pack_robots::<N>(robots);
        // the step's start into `x_prev` (`Robot::step_begin`) by a swap: all of `x` is
        // written next
        for r in &mut rs {
            std::mem::swap(&mut r.plant.x, &mut r.plant.x_prev);
        }
        scatter_lanes(x, rs.each_mut().map(|r| &mut r.plant.x[..]));
        scatter_lanes(d, rs.each_mut().map(|r| &mut r.plant.d[..]));
    }
    match V::LANES {
        4 => with_n::<V, 4>(robots, x, d),
        8 => with_n::<V, 8>(robots, x, d),
        _ => unreachable!("packs have 4 or 8 lanes"),
    }
}

/// The observer pack's estimates into every lane's robot ([`ObserverPack::write_back`]).
fn write_back<V: PsiLanes>(pack: &ObserverPack<V>, robots: &mut [Robot]) {
    fn with_n<V: PsiLanes, const N: usize>(pack: &ObserverPack<V>, robots: &mut [Robot]) {
        pack.write_back(pack_robots::<N>(robots).map(|r| &mut r.observer));
    }
    match V::LANES {
        4 => with_n::<V, 4>(pack, robots),
        8 => with_n::<V, 8>(pack, robots),
        _ => unreachable!("packs have 4 or 8 lanes"),
    }
}

/// [`write_back`] where the pack's estimates are newer than the robots' own (`held`), which
/// then no longer holds.
fn write_back_held<V: PsiLanes>(
    held: &mut bool,
    pack: Option<&ObserverPack<V>>,
    robots: &mut [Robot],
) {
    if std::mem::take(held) {
        if let Some(pack) = pack {
            write_back(pack, robots);
        }
    }
}

/// The `N` robots of a pack, each by itself.
fn pack_robots<const N: usize>(robots: &mut [Robot]) -> [&mut Robot; N] {
    robots
        .get_disjoint_mut(std::array::from_fn(|i| i))
        .expect("a pack holds V::LANES robots")
}

/// `n_steps` steps of exactly `V::LANES` robots whose models pack together.
#[inline(always)]
fn step_pack<V: PsiLanes + 'static>(path: SimdPath, robots: &mut [Robot], n_steps: usize) {
    let lanes = V::LANES;
    assert_eq!(robots.len(), lanes);
    let n_links = robots[0].model.params.n_links;
    let len = robots[0].plant.x.len();
    let nj = robots[0].plant.u.len();
    let mut b = take_buffers::<V>(n_links, len, nj);
    let buffers = b
        .downcast_mut::<PackBuffers<V>>()
        .expect("take_buffers gives this shape");
    step_pack_with(path, robots, n_steps, buffers);
    keep_buffers(b);
}

/// [`step_pack`] with the pack's buffers.
///
/// While the observers step as one pack, their estimates stay in it (`obs_held`): a robot's
/// observer gets its lane's estimates back only where the robot reads them within the call (a
/// control evaluation at an event, the metrics of a lane whose plant state the pack does not
/// hold), and every lane's at the end of the call or before a step that does not pack the
/// observers. The metrics' observer errors are summed in the pack
/// ([`ObserverPack::error_sums`]), and the divergence test of the estimates is the pack's.
#[inline(always)]
fn step_pack_with<V: PsiLanes>(
    path: SimdPath,
    robots: &mut [Robot],
    n_steps: usize,
    b: &mut PackBuffers<V>,
) {
    let lanes = V::LANES;
    let nj = robots[0].plant.u.len();
    let ix = robots[0].model.index();
    // the limits change only between calls (`set_param`, `reconfigure`)
    let lims: [DivergenceParams; MAX_LANES] =
        std::array::from_fn(|l| robots[l.min(lanes - 1)].cfg.divergence.clone());
    let z = V::splat(0.0);
    // the observers pack when all lanes' do; observer parameters change only between calls
    // (`set_param`, `reconfigure`)
    let obs_packable = robots
        .iter()
        .all(|r| robots[0].observer.packs_with(&r.observer));
    // whether lane l of `b.x` holds robot l's plant state (scattered and not changed since)
    let mut fresh = [false; MAX_LANES];
    // whether the last step packed the observers (the pack's copy is then current)
    let mut obs_was_packed = false;
    // whether the observer pack's estimates are newer than the robots' own
    let mut obs_held = false;
    for _ in 0..n_steps {
        let mut ctx = [None; MAX_LANES];
        let held = if obs_held { b.obs.as_ref() } else { None };
        for (l, (c, r)) in ctx.iter_mut().zip(robots.iter_mut()).enumerate() {
            // the controller reads the estimates at an event
            *c = r.step_begin_with(|o| {
                if let Some(obs) = held {
                    obs.refresh(l, o);
                }
            });
        }
        let ctx = &ctx[..lanes];
        if ctx.iter().all(Option::is_none) {
            break; // all diverged
        }
        // gather (a diverged robot's lane integrates its frozen, finite state and is dropped);
        // the plant state only where the pack's copy is not the robot's already
        let mut dt = z;
        for (l, r) in robots.iter().enumerate() {
            if !fresh[l] {
                for (xi, &v) in b.x.iter_mut().zip(&r.plant.x) {
                    xi.set_lane(l, v);
                }
            }
            let (u, w) = (&r.plant.u[..nj], &r.plant.w[..nj]);
            for ((bu, bw), (&u, &w)) in b.u.iter_mut().zip(&mut b.w).zip(u.iter().zip(w)) {
                bu.set_lane(l, u);
                bw.set_lane(l, w);
            }
            dt.set_lane(l, r.cfg.dt);
        }
        let lin: [_; MAX_LANES] = std::array::from_fn(|l| robots[l.min(lanes - 1)].plant.lin);
        let models: [&Model; MAX_LANES] = std::array::from_fn(|l| &robots[l.min(lanes - 1)].model);
        Model::rk4_step_pack(
            path,
            &models[..lanes],
            &mut b.x,
            &b.u,
            &b.w,
            &lin[..lanes],
            dt,
            &mut b.d,
            &mut b.scratch,
        );
        // the divergence test of the plant state, for the whole pack at once
        let mut fine = plant_fine(&b.x, ix, &lims[..lanes]);
        // scatter, then each robot's fault handling
        let all_live = ctx.iter().all(Option::is_some);
        if all_live {
            scatter_all(robots, &b.x, &b.d);
        }
        let mut obs_due = [false; MAX_LANES];
        for (l, (r, c)) in robots.iter_mut().zip(ctx).enumerate() {
            let Some(c) = *c else {
                fresh[l] = false;
                continue;
            };
            if !all_live {
                std::mem::swap(&mut r.plant.x, &mut r.plant.x_prev);
                for (xv, xi) in r.plant.x.iter_mut().zip(&b.x) {
                    *xv = xi.lane(l);
                }
                for (dv, di) in r.plant.d.iter_mut().zip(&b.d) {
                    *dv = di.lane(l);
                }
            }
            // a locked joint is written into the robot's state after the plant step
            fresh[l] = c.failure != JointFailure::Lock;
            fine[l] &= fresh[l];
            obs_due[l] = r.step_fault(c);
        }
        // the observers: as one pack when all take a ZOH step on the fast path, else alone
        let pack_obs = obs_packable
            && obs_due[..lanes].iter().all(|&o| o)
            && robots
                .iter()
                .all(|r| r.trigger.params().observer_update == ObserverUpdate::Zoh);
        // the pack's estimates are the observers' own after a packed step (nothing else writes
        // a fixed-time observer's estimates inside this loop)
        let obs_fresh = std::mem::replace(&mut obs_was_packed, pack_obs);
        // the metrics' observer errors of every lane, where the pack summed them
        let mut obs_err: Option<[V; 3]> = None;
        if pack_obs {
            let obs = b.obs.get_or_insert_with(|| ObserverPack::new(nj));
            for (l, (r, c)) in robots.iter().zip(ctx).enumerate() {
                let (v_t, event) = c.as_ref().map_or((0.0, true), |c| (c.v_t, c.event));
                // the measurement where the trigger transmitted (or the last step did not
                // pack the observers); with `obs_held` the last step packed them too, and the
                // pack's estimates are current
                let y = (event || !obs_fresh).then(|| r.trigger.transmitted());
                obs.gather(l, &r.observer, !obs_fresh, y, v_t, r.cfg.dt);
            }
            // the torques the plant pack gathered this step (no step since changed them)
            obs.set_torques(&b.u);
            let refs: [&_; MAX_LANES] = std::array::from_fn(|l| &robots[l.min(lanes - 1)].observer);
            let finite = obs.step(&refs[..lanes]);
            if finite[..lanes].iter().all(|&f| f) {
                // the update stays in the pack; the metrics' observer errors from it where
                // the pack holds the robot's plant state
                obs.keep_all();
                obs_held = true;
                obs_err = Some(obs.error_sums(&b.x[ix.phi()], &b.x[ix.v_phi()], &b.d));
                for (l, r) in robots.iter_mut().enumerate() {
                    if !fresh[l] {
                        // the robot's plant state is not the pack's: its own metrics
                        obs.refresh(l, &mut r.observer);
                    }
                }
            } else {
                write_back_held(&mut obs_held, Some(obs), robots);
                for (l, r) in robots.iter_mut().enumerate() {
                    obs.commit(l, &mut r.observer, finite[l]);
                }
            }
        } else {
            write_back_held(&mut obs_held, b.obs.as_ref(), robots);
            for (r, (c, &due)) in robots.iter_mut().zip(ctx.iter().zip(&obs_due)) {
                if let (Some(c), true) = (c, due) {
                    r.step_observer(*c);
                }
            }
        }
        for (l, (r, c)) in robots.iter_mut().zip(ctx).enumerate() {
            if let Some(c) = *c {
                // a kept update is finite, and a live robot's observer is not flagged (a
                // flagged one has diverged its robot)
                let checks = PackChecks {
                    plant_fine: fine[l],
                    observer_fine: obs_err.is_some(),
                    obs_err: obs_err.filter(|_| fresh[l]).map(|e| e.map(|v| v.lane(l))),
                };
                r.step_finish_checked(c, checks);
                // divergence restores the state of the step's start
                fresh[l] &= r.diverged().is_none();
            }
        }
    }
    write_back_held(&mut obs_held, b.obs.as_ref(), robots);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::controller::ControllerKind;
    use crate::control::observer::ObserverKind;
    use crate::control::trigger::TriggerKind;
    use crate::guidance::path::Path;
    use crate::plant::simd::PACK;
    use crate::sim::config::Config;
    use crate::sim::robot::ParamChange;
    use crate::world::disturbance::DisturbanceKind;
    use proptest::prelude::*;
    use std::sync::Arc;

    /// Run `f` on every SIMD path this CPU runs (saying which it skips).
    fn each_path(mut f: impl FnMut(SimdPath)) {
        for p in SimdPath::ALL {
            if p.runnable() {
                dispatch::with_path(p, || f(p));
            } else {
                eprintln!(
                    "skipped the {} path: this CPU lacks {}",
                    p.name(),
                    p.needs()
                );
            }
        }
    }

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

    /// `cfgs`' robots stepped `steps` steps each alone and through [`step_robots`] on the
    /// calling thread's path: the same bits, the observers' estimates included.
    fn assert_packed_matches_alone(cfgs: &[Config], seed: u64, steps: usize) {
        let mut alone = robots(cfgs, seed);
        let mut packed = robots(cfgs, seed);
        for r in &mut alone {
            r.step_n(steps);
        }
        step_robots(&mut packed, steps);
        assert_same(&alone, &packed);
        for (a, b) in alone.iter().zip(&packed) {
            assert_eq!(a.estimates(), b.estimates());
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
            each_path(|_| {
                let mut alone = robots(&cfgs, seed);
                let mut packed = robots(&cfgs, seed);
                for r in &mut alone {
                    r.step_n(300);
                }
                step_robots(&mut packed, 150);
                step_robots(&mut packed, 150);
                assert_same(&alone, &packed);
            });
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
        each_path(|_| {
            for kind in [JointFailure::Lock, JointFailure::Limp] {
                let mut cfgs: Vec<Config> = (0..MAX_LANES).map(observer_variant).collect();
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
        });
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(6))]
        #[test]
        fn packed_observers_match_scalar_observers(k in 4usize..18, rot in 0usize..4,
                                                   seed in 0u64..1000) {
            let cfgs: Vec<Config> = (0..k).map(|i| observer_variant(i + rot)).collect();
            each_path(|_| assert_packed_matches_alone(&cfgs, seed, 400));
        }
    }

    /// Robots left over from the packs of the 8-lane paths (here 4 to 7 after none or one
    /// full pack) step as a 4-lane pack, observers included, with the bits of each alone.
    #[test]
    fn leftover_robots_in_a_four_lane_pack_match_alone() {
        for k in [4, 5, 7, 12, 15] {
            for cfg in [observer_variant, |i| variant(i, true)] {
                let cfgs: Vec<Config> = (0..k).map(cfg).collect();
                each_path(|_| assert_packed_matches_alone(&cfgs, 11, 300));
            }
        }
    }

    /// Observers integrated by Heun's method pack too, with the bits of each alone.
    #[test]
    fn heun_observers_packed_match_alone() {
        use crate::control::observer::ObserverIntegrator;
        let cfgs: Vec<Config> = (0..MAX_LANES + 3)
            .map(|i| {
                let mut c = observer_variant(i);
                c.observer.integrator = ObserverIntegrator::Heun;
                c
            })
            .collect();
        each_path(|_| assert_packed_matches_alone(&cfgs, 9, 400));
    }

    /// One robot switched to the output predictor and back at run time: the four pack while
    /// all use ZOH and step alone otherwise, so the pack's copy of the estimates must be
    /// refreshed after the steps alone.
    #[test]
    fn observers_switching_between_packed_and_alone_match() {
        let mut cfgs: Vec<Config> = (0..MAX_LANES).map(observer_variant).collect();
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
            assert_eq!(a.estimates(), b.estimates());
        }
    }

    /// One step of an observer pack of lane type `V` against each observer stepped alone on
    /// the active path.
    fn observer_pack_matches_alone<V: PsiLanes>() -> Vec<Robot> {
        let cfgs: Vec<Config> = (0..V::LANES).map(observer_variant).collect();
        let mut rs = robots(&cfgs, 2);
        for r in &mut rs {
            r.step_n(250); // distinct, nonzero estimates and measurements
        }
        let n = rs[0].n_joints();
        let mut pack = ObserverPack::<V>::new(n);
        let mut solo: Vec<_> = rs.iter().map(|r| r.observer.clone()).collect();
        for (l, r) in rs.iter().enumerate() {
            let v_t = r.state()[r.index().v_t()];
            pack.gather(
                l,
                &r.observer,
                true,
                Some(r.trigger.transmitted()),
                v_t,
                r.cfg.dt,
            );
            solo[l].step(r.trigger.transmitted(), r.torques(), v_t, r.cfg.dt, true);
        }
        let u: Vec<V> = (0..n).map(|j| V::from_fn(|l| rs[l].torques()[j])).collect();
        pack.set_torques(&u);
        let refs: Vec<_> = rs.iter().map(|r| &r.observer).collect();
        let finite = pack.step(&refs);
        assert_eq!(finite, [true; MAX_LANES]);
        for (l, r) in rs.iter_mut().enumerate() {
            pack.commit(l, &mut r.observer, finite[l]);
            assert_eq!(r.observer.zhat_1(), solo[l].zhat_1());
            assert_eq!(r.observer.zhat_2(), solo[l].zhat_2());
            assert_eq!(r.observer.zhat_3(), solo[l].zhat_3());
        }
        rs
    }

    #[test]
    fn observer_pack_step_matches_observer_step_bit_for_bit() {
        let mut rs = Vec::new();
        each_path(|p| {
            rs = match p {
                SimdPath::Portable => observer_pack_matches_alone::<F64x4>(),
                SimdPath::Avx2 => observer_pack_matches_alone::<F64x4Fma>(),
                SimdPath::Avx2x8 | SimdPath::Avx512 => observer_pack_matches_alone::<F64x8Fma>(),
            };
        });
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
        let cfgs: Vec<Config> = [
            10, 10, 10, 10, 6, 10, 10, 10, 12, 12, 12, 12, 12, 12, 12, 12,
        ]
        .iter()
        .enumerate()
        .map(|(i, &n)| {
            let mut c = observer_variant(i);
            c.robot.n_links = n;
            c
        })
        .collect();
        each_path(|_| {
            let mut alone = robots(&cfgs, 3);
            let mut packed = robots(&cfgs, 3);
            for r in &mut alone {
                r.step_n(300);
            }
            step_robots(&mut packed, 300);
            assert_same(&alone, &packed);
        });
    }

    proptest! {
        /// The pack's divergence test of the plant state agrees with each robot's own
        /// `check_divergence`, for states on both sides of every limit and non-finite entries.
        #[test]
        fn plant_fine_agrees_with_check_divergence(
            vals in prop::collection::vec(
                prop_oneof![
                    100 => -1.0f64..1.0,
                    2 => -300.0f64..300.0,
                    1 => Just(f64::NAN),
                    1 => Just(f64::NEG_INFINITY),
                ],
                24 * PACK,
            ),
            scale in 0.01f64..2.0,
        ) {
            let rs = robots(&[Config::default()], 0);
            let model = &rs[0].model;
            let ix = model.index();
            let x: Vec<F64x4> = (0..24).map(|i| F64x4::from_fn(|l| vals[l * 24 + i])).collect();
            let lims: Vec<DivergenceParams> = (0..PACK)
                .map(|l| {
                    let d = DivergenceParams::default();
                    let f = if l % 2 == 0 { 1.0 } else { scale };
                    DivergenceParams {
                        max_speed: d.max_speed * f,
                        max_joint_angle: d.max_joint_angle * f,
                        max_joint_rate: d.max_joint_rate * f,
                        max_position: 100.0 * f,
                    }
                })
                .collect();
            let fine = plant_fine(&x, ix, &lims);
            for l in 0..PACK {
                let xl: Vec<f64> = x.iter().map(|v| v.lane(l)).collect();
                prop_assert_eq!(fine[l], model.check_divergence(&xl, &lims[l]).is_none());
            }
        }
    }

    /// A thread keeps its pack buffers (plant and observer packs) from one call to the next:
    /// the second call allocates none.
    #[test]
    fn pack_buffers_are_kept_between_calls() {
        let cfgs: Vec<Config> = (0..PACK).map(observer_variant).collect();
        let mut rs = robots(&cfgs, 1);
        let kept = || {
            BUFFERS.with_borrow(|v| {
                v.iter()
                    .filter_map(|b| b.downcast_ref::<PackBuffers<F64x4>>())
                    .map(|b| (b.x.as_ptr(), b.obs.as_ref().map(std::ptr::from_ref)))
                    .collect::<Vec<_>>()
            })
        };
        dispatch::with_path(SimdPath::Portable, || {
            step_robots(&mut rs, 5);
            let first = kept();
            assert_eq!(first.len(), 1);
            assert!(first[0].1.is_some(), "the observers packed");
            step_robots(&mut rs, 5);
            assert_eq!(kept(), first);
        });
    }

    #[test]
    fn portable_pack_matches_avx2_pack() {
        let cfgs: Vec<Config> = (0..4)
            .map(|i| variant(i, true))
            .chain((0..4).map(observer_variant))
            .collect();
        dispatch::with_path(SimdPath::Portable, || {
            let mut a = robots(&cfgs, 5);
            let mut b = robots(&cfgs, 5);
            step_robots(&mut a, 400);
            crate::plant::fastmath::set_force_portable(true);
            step_robots(&mut b, 400);
            crate::plant::fastmath::set_force_portable(false);
            assert_same(&a, &b);
        });
    }

    /// The three FMA paths perform the same operations lane for lane: the same bits.
    #[test]
    fn fma_paths_agree_bit_for_bit() {
        let cfgs: Vec<Config> = (0..11)
            .map(|i| variant(i, i % 3 != 0))
            .chain((0..9).map(observer_variant))
            .collect();
        let mut want: Option<Vec<Robot>> = None;
        each_path(|p| {
            if !p.fma() {
                return;
            }
            let mut rs = robots(&cfgs, 6);
            step_robots(&mut rs, 500);
            match &want {
                None => want = Some(rs),
                Some(w) => assert_same(w, &rs),
            }
        });
    }

    /// A lane whose torques overflow (PD gain 1e300; the observers still pack) makes its
    /// observer's update non-finite inside the observer pack: that lane is frozen and flagged
    /// as its robot alone would be, the other lanes step on, the same bits as alone.
    #[test]
    fn an_overflowing_observer_lane_is_caught_in_the_pack() {
        let mut bad = Config::default();
        bad.controller.kind = ControllerKind::Pd;
        bad.controller.kp = 1e300;
        let mut cfgs = vec![Config::default(); MAX_LANES];
        cfgs[2] = bad;
        each_path(|_| {
            let mut packed = robots(&cfgs, 4);
            let mut alone = robots(&cfgs, 4);
            step_robots(&mut packed, 200);
            for r in &mut alone {
                r.step_n(200);
            }
            assert!(packed[2].diverged().is_some());
            assert!(packed
                .iter()
                .enumerate()
                .all(|(l, r)| l == 2 || r.diverged().is_none()));
            for r in &packed {
                let z = r.estimates();
                assert!(z
                    .zhat_1
                    .iter()
                    .chain(z.zhat_2)
                    .chain(z.zhat_3)
                    .all(|v| v.is_finite()));
            }
            assert_same(&alone, &packed);
        });
    }

    #[test]
    fn a_diverging_lane_leaves_the_others_untouched() {
        // beta = 0 puts every joint in phase, far beyond the valid region (the test `divergence_is_flagged_and_state_stays_finite`)
        let mut bad = Config::default();
        bad.gait.alpha = 0.5;
        bad.gait.beta = 0.0;
        bad.suppression.enabled = false;
        let cfgs = [Config::default(), bad, Config::default(), Config::default()];
        let cfgs: Vec<Config> = cfgs.iter().cycle().take(MAX_LANES).cloned().collect();
        each_path(|_| {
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
        });
    }
}
