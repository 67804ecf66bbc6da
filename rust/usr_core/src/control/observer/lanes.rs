//! The fixed-time ESO (19)-(20) of a pack of robots stepped at once (struct-of-arrays across
//! robots).
//!
//! [`ObserverPack`] holds the estimates of a pack's robots with component `i` of all lanes in one
//! pack value `V` (the plant pack's lane type, [`crate::plant::simd`]), so that `psi` (20) of
//! joint `j` is one full-width kernel call over the pack's robots (instead of blocks of four
//! joints of one robot, whose last block is partly padding: 9 joints fill 9 of 12 lanes). Lane
//! `l` performs the IEEE operations of [`Observer::step`] of robot `l` on the same dispatch path
//! in the same order (the kernels are lane-wise), so the estimates are the same bits as stepping
//! each observer alone (tested in [`crate::sim::lockstep`]):
//!
//! | lane type | `psi` kernel | the observer alone |
//! |---|---|---|
//! | `F64x4` (`portable`) | [`Scalar`] or its AVX2 build [`Avx2`], unfused | the same kernel on blocks of four joints |
//! | `F64x4Fma`, `F64x8Fma` (the FMA paths) | [`psi_fused`] at 4 or 8 lanes | [`psi_fused`] at 4 lanes ([`Fma4`]) |
//!
//! Only the fast path packs: kind `fixed_time`, `fast_math`, `k_1 = 1`, the `psi` constants
//! (gains, exponents, `xi_1`, `eta`) equal across the pack ([`Observer::packs_with`]) and a
//! correcting ZOH step (`trigger.observer_update = "zoh"`) for every lane; the joint model
//! (`c_n/m`, `c_p/m`, `1/m`), `v_t`, `dt`, the measurements and torques are per lane. Anything
//! else steps each observer alone.

use super::psi::{psi_fused, Fma4, Psi4Consts, PsiKernel};
use super::{Observer, ObserverIntegrator, ObserverKind};
use crate::control::fixed_time::sign;
use crate::plant::fastmath::Scalar;
use crate::plant::linalg::{adt_mul, ddt_mul};
use crate::plant::simd::{
    finite_acc, finite_lanes, pack_loop_barrier, scatter_lanes, F64x4, F64x4Fma, F64x8Fma, Real,
    MAX_LANES,
};
#[cfg(x86_simd)]
use crate::plant::{
    dispatch::{self, SimdPath},
    fastmath::{self, Avx2},
};

/// The lane types an [`ObserverPack`] runs at: how `psi` (20) of two joints' errors is computed
/// at that width, and under which CPU features the pack's step is compiled.
pub(crate) trait PsiLanes: Real {
    /// `psi` of the errors `e` of two joints (`M`: the unfused 4-lane kernel, for `F64x4`).
    fn psi2<M: PsiKernel>(e: [Self; 2], k: &Psi4Consts) -> [[Self; 3]; 2];
    /// `psi` of one joint's errors.
    fn psi1<M: PsiKernel>(e: Self, k: &Psi4Consts) -> [Self; 3];
    /// One step of `pack` (see [`ObserverPack::step`]).
    fn step(pack: &mut ObserverPack<Self>, obs: &[&Observer]) -> [bool; MAX_LANES];
    /// The right-hand side of (19) ([`Lanes::rhs`]) under this lane type's CPU features
    /// (`AVX512`: the fused family's AVX-512F build, else its AVX2 one; chosen once per step).
    fn rhs<M: PsiKernel, const AVX512: bool>(
        lanes: &Lanes<'_, Self>,
        z: &[Self],
        out: &mut [Self],
        adt: &mut [Self],
    );
}

impl PsiLanes for F64x4 {
    #[inline(always)]
    fn psi2<M: PsiKernel>(e: [Self; 2], k: &Psi4Consts) -> [[Self; 3]; 2] {
        M::psi4x2(e[0].0, e[1].0, k).map(|p| p.map(F64x4))
    }
    #[inline(always)]
    fn psi1<M: PsiKernel>(e: Self, k: &Psi4Consts) -> [Self; 3] {
        M::psi4(e.0, k).map(F64x4)
    }
    fn step(pack: &mut ObserverPack<Self>, obs: &[&Observer]) -> [bool; MAX_LANES] {
        #[cfg(x86_simd)]
        if fastmath::avx2_available() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            return unsafe { step_avx2(pack, obs) };
        }
        pack.step_with::<Scalar, false>(obs)
    }
    #[inline(always)]
    fn rhs<M: PsiKernel, const AVX512: bool>(
        lanes: &Lanes<'_, Self>,
        z: &[Self],
        out: &mut [Self],
        adt: &mut [Self],
    ) {
        lanes.rhs::<M>(z, out, adt);
    }
}

/// `psi` of two joints' 4-lane errors as one 8-lane kernel call (lane-wise: the bits of two
/// 4-lane calls): the kernel of `avx2x8`, its two 256-bit halves independent chains.
#[inline(always)]
fn psi2_as_x8(e: [F64x4Fma; 2], k: &Psi4Consts) -> [[F64x4Fma; 3]; 2] {
    let mut wide = F64x8Fma([0.0; 8]);
    wide.0[..4].copy_from_slice(&e[0].0);
    wide.0[4..].copy_from_slice(&e[1].0);
    let p = psi_fused(wide, k);
    let half = |v: &F64x8Fma, h: usize| F64x4Fma(std::array::from_fn(|l| v.0[4 * h + l]));
    [
        [half(&p[0], 0), half(&p[1], 0), half(&p[2], 0)],
        [half(&p[0], 1), half(&p[1], 1), half(&p[2], 1)],
    ]
}

macro_rules! fused_lanes {
    ($t:ident, $psi2:expr) => {
        impl PsiLanes for $t {
            #[inline(always)]
            fn psi2<M: PsiKernel>(e: [Self; 2], k: &Psi4Consts) -> [[Self; 3]; 2] {
                $psi2(e, k)
            }
            #[inline(always)]
            fn psi1<M: PsiKernel>(e: Self, k: &Psi4Consts) -> [Self; 3] {
                psi_fused(e, k)
            }
            fn step(pack: &mut ObserverPack<Self>, obs: &[&Observer]) -> [bool; MAX_LANES] {
                // SAFETY: an FMA path is active only where the CPU runs it (`dispatch`); the
                // fused types are used by the FMA paths only.
                #[cfg(x86_simd)]
                unsafe {
                    if dispatch::active() == SimdPath::Avx512 {
                        step_avx512(pack, obs)
                    } else {
                        step_fma(pack, obs)
                    }
                }
                // no FMA path exists in this build (`dispatch`): the same operations, unreached
                #[cfg(not(x86_simd))]
                pack.step_with::<Fma4, false>(obs)
            }
            #[inline(always)]
            fn rhs<M: PsiKernel, const AVX512: bool>(
                lanes: &Lanes<'_, Self>,
                z: &[Self],
                out: &mut [Self],
                adt: &mut [Self],
            ) {
                // SAFETY: `AVX512` is set by `step_avx512` only, the others run `step_fma`: the
                // features of the step this is called from.
                #[cfg(x86_simd)]
                unsafe {
                    if AVX512 {
                        rhs_avx512(lanes, z, out, adt);
                    } else {
                        rhs_fma(lanes, z, out, adt);
                    }
                }
                #[cfg(not(x86_simd))]
                lanes.rhs::<Fma4>(z, out, adt);
            }
        }
    };
}
/// `psi` of two joints, one kernel call each (8-lane packs take one joint at a time,
/// `Lanes::rhs`, so this is unused); a function, not a closure: a closure that is not inlined
/// loses the target features of its caller.
#[inline(always)]
fn psi2_each<V: Real>(e: [V; 2], k: &Psi4Consts) -> [[V; 3]; 2] {
    [psi_fused(e[0], k), psi_fused(e[1], k)]
}

fused_lanes!(F64x4Fma, psi2_as_x8);
fused_lanes!(F64x8Fma, psi2_each);

/// [`ObserverPack::step_with`] compiled for AVX2 (the unfused kernel's AVX2 build).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2")]
unsafe fn step_avx2(pack: &mut ObserverPack<F64x4>, obs: &[&Observer]) -> [bool; MAX_LANES] {
    pack.step_with::<Avx2, false>(obs)
}

/// The fused family's step ([`ObserverPack::step_with`]) and, out of line, its right-hand side
/// ([`Lanes::rhs`]: one copy for the stages of a step; inlined into each, the step's code
/// outgrows the instruction cache), compiled with `$features`.
macro_rules! fused_build {
    ($step:ident, $rhs:ident, $features:literal, $avx512:literal) => {
        /// [`ObserverPack::step_with`] of the fused family, compiled with the features named in
        /// its `target_feature` attribute.
        ///
        /// # Safety
        /// The CPU must support those features.
        #[cfg(x86_simd)]
        #[target_feature(enable = $features)]
        unsafe fn $step<V: PsiLanes>(
            pack: &mut ObserverPack<V>,
            obs: &[&Observer],
        ) -> [bool; MAX_LANES] {
            pack.step_with::<Fma4, $avx512>(obs)
        }

        /// [`Lanes::rhs`] of the fused family, compiled as the step above.
        ///
        /// # Safety
        /// As the step above.
        #[cfg(x86_simd)]
        #[target_feature(enable = $features)]
        #[inline(never)]
        unsafe fn $rhs<V: PsiLanes>(lanes: &Lanes<'_, V>, z: &[V], out: &mut [V], adt: &mut [V]) {
            lanes.rhs::<Fma4>(z, out, adt);
        }
    };
}
fused_build!(step_fma, rhs_fma, "avx2,fma", false);
fused_build!(step_avx512, rhs_avx512, "avx512f,avx2,fma", true);

/// Struct-of-arrays buffers of a pack of observers (allocated once, reused every step).
#[derive(Clone, Debug)]
pub(crate) struct ObserverPack<V> {
    n: usize,
    x: Vec<V>,
    k: [Vec<V>; 4],
    stage: Vec<V>,
    adt: Vec<V>,
    bu: Vec<V>,
    y: Vec<V>,
    u: Vec<V>,
    v_t: V,
    dt: V,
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

/// What the right-hand side of (19) of a pack needs besides the point and the outputs.
pub(crate) struct Lanes<'a, V> {
    n: usize,
    consts: &'a Psi4Consts,
    eta: f64,
    neg_cn: V,
    cp_vt: V,
    y: &'a [V],
    bu: &'a [V],
}

impl<V: PsiLanes> Lanes<'_, V> {
    /// The right-hand side of (19) at `z` into `out`, the lanes of `psi` being the pack's
    /// robots. A function, not a closure, so that it inherits the target features of the
    /// step it is inlined into.
    #[inline(always)]
    fn rhs<M: PsiKernel>(&self, z: &[V], out: &mut [V], adt: &mut [V]) {
        let Lanes {
            n,
            consts,
            eta,
            neg_cn,
            cp_vt,
            y,
            bu,
        } = *self;
        let (z1, rest) = z.split_at(n);
        let (z2, z3) = rest.split_at(n);
        adt_mul(z1, adt);
        let (o1, rest) = out.split_at_mut(n);
        let (o2, o3) = rest.split_at_mut(n);
        // at 4 lanes two joints at a time (two independent kernel chains), the last one alone
        // if n is odd; at 8 lanes one joint at a time (each value is two 256-bit halves on
        // `avx2x8`, two chains already: two joints spill the 16 vector registers)
        let mut j = 0;
        while j < n {
            let pair = V::LANES == 4 && j + 1 < n;
            let e0 = z1[j] - y[j];
            let (e, ps) = if pair {
                let e = [e0, z1[j + 1] - y[j + 1]];
                (e, V::psi2::<M>(e, consts))
            } else {
                let z = V::splat(0.0);
                ([e0, z], [V::psi1::<M>(e0, consts), [z; 3]])
            };
            let step = if pair { 2 } else { 1 };
            for (jj, (p, e)) in (j..j + step).zip(ps.iter().zip(e)) {
                let model = neg_cn * z2[jj] + cp_vt * adt[jj] + bu[jj];
                o1[jj] = z2[jj] - p[0];
                o2[jj] = z3[jj] + model - p[1];
                o3[jj] = V::from_fn(|l| -(p[2].lane(l) + eta * sign(e.lane(l))));
            }
            j += step;
        }
    }
}

impl<V: PsiLanes> ObserverPack<V> {
    /// Buffers for `V::LANES` observers of `n` joints.
    pub(crate) fn new(n: usize) -> Self {
        let z = V::splat(0.0);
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

    /// Load lane `l`: the step's inputs (as [`Observer::step`]) but the torques
    /// ([`ObserverPack::set_torques`]), with `estimates` the observer's estimates (without: the
    /// pack's copy from the last step, which is the observer's own when nothing else changed it
    /// since) and with `y` the transmitted measurement (without: the pack's copy from the last
    /// `gather` that had one, for a trigger that has not transmitted since).
    pub(crate) fn gather(
        &mut self,
        l: usize,
        obs: &Observer,
        estimates: bool,
        y: Option<&[f64]>,
        v_t: f64,
        dt: f64,
    ) {
        assert_eq!(obs.n, self.n, "observer pack: joint count");
        if estimates {
            for (xi, &v) in self.x.iter_mut().zip(&obs.x) {
                xi.set_lane(l, v);
            }
        }
        if let Some(y) = y {
            assert_eq!(y.len(), self.n, "observer pack: measurement length");
            for (py, &y) in self.y.iter_mut().zip(y) {
                py.set_lane(l, y);
            }
        }
        self.v_t.set_lane(l, v_t);
        self.dt.set_lane(l, dt);
    }

    /// The held torques of every lane (pack values, one per joint: the plant pack's).
    pub(crate) fn set_torques(&mut self, u: &[V]) {
        self.u.copy_from_slice(&u[..self.n]);
    }

    /// One correcting RK4 step of the `V::LANES` lanes; `obs` (one per lane) supply the
    /// constants (all must [`Observer::packs_with`] `obs[0]`). Returns whether each lane's
    /// update is finite (entries past `V::LANES` are `true`); the update stays in the pack until
    /// [`ObserverPack::commit`].
    pub(crate) fn step(&mut self, obs: &[&Observer]) -> [bool; MAX_LANES] {
        assert_eq!(obs.len(), V::LANES);
        // checked once per `step_robots` call by the caller (per step it costs 1 %)
        debug_assert!(obs.iter().all(|o| obs[0].packs_with(o)));
        V::step(self, obs)
    }

    /// Store lane `l`'s update into `obs` and the pack's copy (or, if it was not finite, keep
    /// the old estimates in both and flag the observer, as [`Observer::step`] does).
    pub(crate) fn commit(&mut self, l: usize, obs: &mut Observer, finite: bool) {
        if finite {
            for ((xv, s), xp) in obs.x.iter_mut().zip(&self.stage).zip(&mut self.x) {
                *xv = s.lane(l);
                xp.set_lane(l, s.lane(l));
            }
        } else {
            obs.overflowed = true;
        }
    }

    /// [`ObserverPack::commit`] of every lane into the pack's copy only, all of whose updates
    /// are finite (a swap of buffers: `stage` is written before it is read in every step). The
    /// pack's copy is then newer than the observers' own estimates until
    /// [`ObserverPack::write_back`] or [`ObserverPack::refresh`].
    pub(crate) fn keep_all(&mut self) {
        std::mem::swap(&mut self.x, &mut self.stage);
    }

    /// The pack's copy of the estimates into every lane's observer ([`scatter_lanes`]; `N` is
    /// `V::LANES`).
    pub(crate) fn write_back<const N: usize>(&self, obs: [&mut Observer; N]) {
        scatter_lanes(&self.x, obs.map(|o| &mut o.x[..]));
    }

    /// The pack's copy of lane `l`'s estimates into its observer `obs`.
    pub(crate) fn refresh(&self, l: usize, obs: &mut Observer) {
        for (o, x) in obs.x.iter_mut().zip(&self.x) {
            *o = x.lane(l);
        }
    }

    /// Per lane, the sums over the joints of the squared observer errors of the metrics
    /// ([`crate::sim::metrics`]: `obs_err_phi`, `obs_err_vphi`, `obs_err_d`) against the pack's
    /// copy of the estimates: `phi`, `v_phi` and `d` are the true joint angles, rates and
    /// disturbance of the lanes (struct of arrays, `n` values each). Summed in joint order, as
    /// the metrics sum one robot's, so the same bits.
    pub(crate) fn error_sums(&self, phi: &[V], v_phi: &[V], d: &[V]) -> [V; 3] {
        let n = self.n;
        let (z1, rest) = self.x.split_at(n);
        let (z2, z3) = rest.split_at(n);
        let zero = V::splat(0.0);
        let mut acc = [zero; 3];
        for (truth, (z, a)) in [phi, v_phi, d]
            .into_iter()
            .zip([z1, z2, z3].into_iter().zip(&mut acc))
        {
            for (&t, &z) in truth[..n].iter().zip(z) {
                pack_loop_barrier();
                let e = t - z;
                *a = *a + e * e;
            }
        }
        acc
    }

    #[inline(always)]
    fn step_with<M: PsiKernel, const AVX512: bool>(
        &mut self,
        obs: &[&Observer],
    ) -> [bool; MAX_LANES] {
        let n = self.n;
        let consts = obs[0].psi_consts();
        let eta = obs[0].eta;
        let lanes = |f: fn(&Observer) -> f64| V::from_fn(|l| f(obs[l]));
        let cn = lanes(|o| o.model.c_n_over_m);
        let cp = lanes(|o| o.model.c_p_over_m);
        let inv_m = lanes(|o| o.model.inv_m);
        ddt_mul(&self.u, &mut self.bu);
        for b in &mut self.bu {
            pack_loop_barrier();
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
        let lanes = Lanes {
            n,
            consts: &consts,
            eta,
            neg_cn,
            cp_vt,
            y,
            bu,
        };
        let [k1, k2, k3, k4] = k;
        let half = V::splat(0.5) * dt;
        V::rhs::<M, AVX512>(&lanes, x, k1, adt);
        if obs[0].integrator == ObserverIntegrator::Heun {
            // Heun, as `Observer::rk4_stages`: x + dt/2 (k1 + k2), k2 at x + dt k1
            for (s, (x, d)) in stage.iter_mut().zip(x.iter().zip(k1.iter())) {
                pack_loop_barrier();
                *s = dt.mul_add(*d, *x);
            }
            V::rhs::<M, AVX512>(&lanes, stage, k2, adt);
            for ((s, x), (a, b)) in stage.iter_mut().zip(x.iter()).zip(k1.iter().zip(k2.iter())) {
                pack_loop_barrier();
                *s = half.mul_add(*a + *b, *x);
            }
            return finite_of(stage);
        }
        // each update `x + h d` as `h.mul_add(d, x)`: one rounding on the fused types, the bits
        // of `x + h d` on the unfused
        for (s, (x, d)) in stage.iter_mut().zip(x.iter().zip(k1.iter())) {
            pack_loop_barrier();
            *s = half.mul_add(*d, *x);
        }
        V::rhs::<M, AVX512>(&lanes, stage, k2, adt);
        for (s, (x, d)) in stage.iter_mut().zip(x.iter().zip(k2.iter())) {
            pack_loop_barrier();
            *s = half.mul_add(*d, *x);
        }
        V::rhs::<M, AVX512>(&lanes, stage, k3, adt);
        for (s, (x, d)) in stage.iter_mut().zip(x.iter().zip(k3.iter())) {
            pack_loop_barrier();
            *s = dt.mul_add(*d, *x);
        }
        V::rhs::<M, AVX512>(&lanes, stage, k4, adt);
        let h6 = dt / V::splat(6.0);
        let two = V::splat(2.0);
        let ks = k1.iter().zip(k2.iter()).zip(k3.iter().zip(k4.iter()));
        for ((s, x), ((a, b), (c, d))) in stage.iter_mut().zip(x.iter()).zip(ks) {
            pack_loop_barrier();
            let sum = two.mul_add(*c, two.mul_add(*b, *a)) + *d;
            *s = h6.mul_add(sum, *x);
        }
        finite_of(stage)
    }
}

/// Per lane, whether every value of `x` is finite ([`finite_acc`]). A loop of its own after an
/// update's: inside the update's loop the straight-line vectoriser splits the pack's lanes
/// into misaligned groups, for twice the update's instructions.
#[inline(always)]
fn finite_of<V: Real>(x: &[V]) -> [bool; MAX_LANES] {
    let mut nan = V::splat(0.0);
    for v in x {
        pack_loop_barrier();
        nan = finite_acc(nan, *v);
    }
    finite_lanes(nan)
}
