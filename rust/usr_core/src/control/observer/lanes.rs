//! The fixed-time ESO (19)-(20) of four robots stepped at once (struct-of-arrays across robots).
//!
//! [`ObserverPack`] holds the estimates of a pack's four robots with component `i` of the four
//! in one [`F64x4`], so that `psi` (20) of joint `j` is one full 4-lane kernel call over the four
//! robots (instead of blocks of four joints of one robot, whose last block is partly padding:
//! 9 joints fill 9 of 12 lanes). Lane `l` performs the IEEE operations of [`Observer::step`] of
//! robot `l` in the same order (the kernel is lane-wise), so the estimates are the same bits as
//! stepping each observer alone (tested in [`crate::sim::lockstep`]).
//!
//! Only the fast path packs: kind `fixed_time`, `fast_math`, `k_1 = 1`, the `psi` constants
//! (gains, exponents, `xi_1`, `eta`) equal across the four ([`Observer::packs_with`]) and a
//! correcting ZOH step (`trigger.observer_update = "zoh"`) for every lane; the joint model (`c_n/m`, `c_p/m`, `1/m`), `v_t`, `dt`, the
//! measurements and torques are per lane. Anything else steps each observer alone.

use super::psi::PsiKernel;
use super::{Observer, ObserverIntegrator, ObserverKind};
use crate::control::fixed_time::sign;
use crate::plant::fastmath::{self, Avx2, Scalar};
use crate::plant::linalg::{adt_mul, ddt_mul};
use crate::plant::simd::{F64x4, PACK};

/// Struct-of-arrays buffers of four observers (allocated once, reused every step).
#[derive(Clone, Debug)]
pub(crate) struct ObserverPack {
    n: usize,
    x: Vec<F64x4>,
    k: [Vec<F64x4>; 4],
    stage: Vec<F64x4>,
    adt: Vec<F64x4>,
    bu: Vec<F64x4>,
    y: Vec<F64x4>,
    u: Vec<F64x4>,
    v_t: F64x4,
    dt: F64x4,
}

impl Observer {
    /// Whether this observer takes the packed fast path at all.
    pub(crate) fn packable(&self) -> bool {
        self.kind == ObserverKind::FixedTime && self.fast_math && self.k_1 == 1.0
    }

    /// Whether `self` and `other` can be stepped in one observer pack (`ObserverPack`, [`crate::sim::lockstep`]).
    pub fn packs_with(&self, other: &Observer) -> bool {
        self.packable()
            && other.packable()
            && self.n == other.n
            && self.channels == other.channels
            && self.xi == other.xi
            && self.eta == other.eta
            && self.integrator == other.integrator
    }
}

impl ObserverPack {
    /// Buffers for four observers of `n` joints.
    pub(crate) fn new(n: usize) -> Self {
        let z = F64x4::default();
        ObserverPack {
            n,
            x: vec![z; 3 * n],
            k: std::array::from_fn(|_| vec![z; 3 * n]),
            stage: vec![z; 3 * n],
            adt: vec![z; n],
            bu: vec![z; n],
            y: vec![z; n],
            u: vec![z; n],
            v_t: z,
            dt: z,
        }
    }

    /// Load lane `l`: the step's inputs (as [`Observer::step`]) and, with `estimates`, the
    /// observer's estimates (without: the pack's copy from the last [`ObserverPack::commit`],
    /// which is the observer's own when nothing else changed it since).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn gather(
        &mut self,
        l: usize,
        obs: &Observer,
        estimates: bool,
        y: &[f64],
        u: &[f64],
        v_t: f64,
        dt: f64,
    ) {
        assert!(obs.n == self.n && y.len() == self.n && u.len() == self.n);
        if estimates {
            for (xi, &v) in self.x.iter_mut().zip(&obs.x) {
                xi.0[l] = v;
            }
        }
        for j in 0..self.n {
            self.y[j].0[l] = y[j];
            self.u[j].0[l] = u[j];
        }
        self.v_t.0[l] = v_t;
        self.dt.0[l] = dt;
    }

    /// One correcting RK4 step of the four lanes; `obs` supply the constants (all must
    /// [`Observer::packs_with`] `obs[0]`). Returns whether each lane's update is finite; the
    /// update stays in the pack until [`ObserverPack::commit`].
    pub(crate) fn step(&mut self, obs: [&Observer; PACK]) -> [bool; PACK] {
        // checked once per `step_robots` call by the caller (per step it costs 1 %)
        debug_assert!(obs.iter().all(|o| obs[0].packs_with(o)));
        #[cfg(target_arch = "x86_64")]
        if fastmath::avx2_available() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { self.step_avx2(obs) };
        }
        self.step_with::<Scalar>(obs)
    }

    /// Store lane `l`'s update into `obs` and the pack's copy (or, if it was not finite, keep
    /// the old estimates in both and flag the observer, as [`Observer::step`] does).
    pub(crate) fn commit(&mut self, l: usize, obs: &mut Observer, finite: bool) {
        if finite {
            for ((xv, s), xp) in obs.x.iter_mut().zip(&self.stage).zip(&mut self.x) {
                *xv = s.0[l];
                xp.0[l] = s.0[l];
            }
        } else {
            obs.overflowed = true;
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn step_avx2(&mut self, obs: [&Observer; PACK]) -> [bool; PACK] {
        self.step_with::<Avx2>(obs)
    }

    #[inline(always)]
    fn step_with<M: PsiKernel>(&mut self, obs: [&Observer; PACK]) -> [bool; PACK] {
        let n = self.n;
        let consts = obs[0].psi_consts();
        let eta = obs[0].eta;
        let lanes = |f: fn(&Observer) -> f64| F64x4(obs.map(f));
        let cn = lanes(|o| o.model.c_n_over_m);
        let cp = lanes(|o| o.model.c_p_over_m);
        let inv_m = lanes(|o| o.model.inv_m);
        ddt_mul(&self.u, &mut self.bu);
        for b in &mut self.bu {
            *b = *b * inv_m;
        }
        let neg_cn = -cn;
        let cp_vt = cp * self.v_t;
        let ObserverPack {
            x,
            k,
            stage,
            adt,
            bu,
            y,
            dt,
            ..
        } = self;
        let dt = *dt;
        // right-hand side of (19) at `z`, the lanes of `psi` being the four robots
        let mut rhs = |z: &[F64x4], out: &mut [F64x4]| {
            let (z1, rest) = z.split_at(n);
            let (z2, z3) = rest.split_at(n);
            adt_mul(z1, adt);
            let (o1, rest) = out.split_at_mut(n);
            let (o2, o3) = rest.split_at_mut(n);
            // joints two at a time (two independent kernel chains), the last one alone if n is odd
            let mut j = 0;
            while j < n {
                let pair = j + 1 < n;
                let e = [
                    z1[j] - y[j],
                    if pair {
                        z1[j + 1] - y[j + 1]
                    } else {
                        F64x4::default()
                    },
                ];
                let ps = if pair {
                    M::psi4x2(e[0].0, e[1].0, &consts)
                } else {
                    [M::psi4(e[0].0, &consts), [[0.0; PACK]; 3]]
                };
                for (jj, (p, e)) in (j..n.min(j + 2)).zip(ps.iter().zip(e)) {
                    let model = neg_cn * z2[jj] + cp_vt * adt[jj] + bu[jj];
                    o1[jj] = z2[jj] - F64x4(p[0]);
                    o2[jj] = z3[jj] + model - F64x4(p[1]);
                    let mut s = F64x4::default();
                    for ((sl, &pl), &el) in s.0.iter_mut().zip(&p[2]).zip(&e.0) {
                        *sl = -(pl + eta * sign(el));
                    }
                    o3[jj] = s;
                }
                j += 2;
            }
        };
        let [k1, k2, k3, k4] = k;
        let half = F64x4([0.5; PACK]) * dt;
        rhs(x, k1);
        if obs[0].integrator == ObserverIntegrator::Heun {
            // Heun, as `Observer::rk4_stages`: x + dt/2 (k1 + k2), k2 at x + dt k1
            for (s, (x, d)) in stage.iter_mut().zip(x.iter().zip(k1.iter())) {
                *s = *x + dt * *d;
            }
            rhs(stage, k2);
            let mut finite = [true; PACK];
            for i in 0..3 * n {
                let v = x[i] + half * (k1[i] + k2[i]);
                for (f, vl) in finite.iter_mut().zip(v.0) {
                    *f &= vl.is_finite();
                }
                stage[i] = v;
            }
            return finite;
        }
        for (s, (x, d)) in stage.iter_mut().zip(x.iter().zip(k1.iter())) {
            *s = *x + half * *d;
        }
        rhs(stage, k2);
        for (s, (x, d)) in stage.iter_mut().zip(x.iter().zip(k2.iter())) {
            *s = *x + half * *d;
        }
        rhs(stage, k3);
        for (s, (x, d)) in stage.iter_mut().zip(x.iter().zip(k3.iter())) {
            *s = *x + dt * *d;
        }
        rhs(stage, k4);
        let h6 = dt / F64x4([6.0; PACK]);
        let two = F64x4([2.0; PACK]);
        let mut finite = [true; PACK];
        for i in 0..3 * n {
            let v = x[i] + h6 * (k1[i] + two * k2[i] + two * k3[i] + k4[i]);
            for (f, vl) in finite.iter_mut().zip(v.0) {
                *f &= vl.is_finite();
            }
            stage[i] = v;
        }
        finite
    }
}
