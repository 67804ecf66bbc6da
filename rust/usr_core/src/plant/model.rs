//! Eq. 1: the control-oriented model of an underwater snake robot (Kelasidi et al. 2014, the
//! land model of Liljeback et al. with fluid coefficients), its link geometry, its region of
//! validity and a divergence check.
//!
//! Numbering (Liljeback/Kelasidi): joint `j` joins links `j` and `j + 1`,
//! `phi_j = theta_j - theta_(j+1)`, the last link (index `N - 1` in code) is the head.
//!
//! State layout, `n = N - 1` (see [`StateIndex`]):
//! `[phi (n), theta, px, py, v_phi (n), v_theta, v_t, v_n]`, length `2 N + 4`.
//!
//! ```text
//! phi'     = v_phi
//! theta'   = v_theta
//! px'      = v_t cos(theta) - v_n sin(theta) + U_x
//! py'      = v_t sin(theta) + v_n cos(theta) + U_y
//! v_phi'   = -(c_n/m) v_phi + (c_p/m) v_t (A D^T) phi + (1/m) (D D^T) u + d
//! v_theta' = -lambda_1 v_theta + (lambda_2/(N-1)) v_t e^T phi
//! v_t'     = -(c_t/m) v_t + (2 c_p/(N m)) v_n e^T phi - (c_p/(N m)) phi^T (A Dbar) v_phi
//! v_n'     = -(c_n/m) v_n + (2 c_p/(N m)) v_t e^T phi
//! ```
//!
//! **(reconstruction)** the current `(U_x, U_y)` enters the kinematics only (`v_t`, `v_n` are
//! relative to the water), as the paper's Eq. 1 writes it. All products use the tridiagonal
//! structure of [`crate::plant::linalg`]; no dense matrix is formed outside the tests.
//!
//! The parameters ([`RobotParams`], [`CurrentParams`], [`DivergenceParams`]) and their
//! validation are in the submodule `params`; this module holds the right-hand side, its RK4 step
//! per SIMD path ([`crate::plant::dispatch`]), the link geometry and the checks.

use crate::plant::dispatch::SimdPath;
#[cfg(x86_simd)]
use crate::plant::fastmath;
use crate::plant::linalg::{adt_mul, adt_quad, ddt_mul, DdtSolver};
use crate::plant::simd::{self, as_fused, as_fused_mut, F64x1Fma, Real, MAX_LANES};
use crate::world::disturbance::LinearDisturbance;
use std::ops::Range;

mod params;
pub use params::{CurrentParams, DivergenceParams, RobotParams};

/// `sin_cos(theta + delta)` from `(sin theta, cos theta)` by angle addition, with `sin delta`
/// and `cos delta` by their Taylor series to `delta^5` / `delta^6` (truncation below 3e-25 for
/// `|delta| <= 1e-3`, i.e. far below one ulp). `None` for larger (or non-finite) offsets: the
/// caller then uses libm. Used by `fast_math` for the RK4 stage headings, whose offsets are
/// `dt theta'` (about 1e-4 rad).
#[inline]
fn small_angle_add((s, c): (f64, f64), delta: f64) -> Option<(f64, f64)> {
    if delta.abs() > SMALL_ANGLE || !delta.is_finite() {
        return None;
    }
    let d2 = delta * delta;
    let sd = delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0));
    let cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0));
    Some((s * cd + c * sd, c * cd - s * sd))
}

/// rad, the largest offset [`small_angle_add`] takes.
const SMALL_ANGLE: f64 = 1e-3;

/// [`small_angle_add`] of every lane, all of whose offsets lie in
/// `[-SMALL_ANGLE, SMALL_ANGLE]`: the same operations lane by lane (no fused multiply-add),
/// so the same bits.
#[inline(always)]
fn small_angle_add_lanes<V: Real>((s, c): (V, V), delta: V) -> (V, V) {
    let k = V::splat;
    let d2 = delta * delta;
    let sd = delta * (k(1.0) - d2 / k(6.0) * (k(1.0) - d2 / k(20.0)));
    let cd = k(1.0) - d2 / k(2.0) * (k(1.0) - d2 / k(12.0) * (k(1.0) - d2 / k(30.0)));
    (s * cd + c * sd, c * cd - s * sd)
}

/// `sin_cos` of an RK4 stage heading `theta` (per lane), `delta` past the step's heading whose
/// `sin_cos` is `sc0`: libm, or (`fast`) [`small_angle_add`], for all lanes at once when every
/// lane's offset is small (the common case).
#[inline(always)]
fn stage_sin_cos<V: Real>(fast: bool, sc0: (V, V), theta: V, delta: V) -> (V, V) {
    if fast && delta.all_within(-SMALL_ANGLE, SMALL_ANGLE) {
        return small_angle_add_lanes(sc0, delta);
    }
    let z = V::splat(0.0);
    let mut out = (z, z);
    for l in 0..V::LANES {
        let th = theta.lane(l);
        let (sn, cs) = if fast {
            small_angle_add((sc0.0.lane(l), sc0.1.lane(l)), delta.lane(l))
                .unwrap_or_else(|| libm_sin_cos(th))
        } else {
            libm_sin_cos(th)
        };
        out.0.set_lane(l, sn);
        out.1.set_lane(l, cs);
    }
    out
}

/// libm `sin_cos` of an RK4 stage heading, out of line: inlined, LLVM speculates the pure
/// call of the `fast_math = false` branch and evaluates it at every stage also with
/// `fast_math` (measured with callgrind: 4 calls per RK4 step instead of 1).
#[inline(never)]
fn libm_sin_cos(x: f64) -> (f64, f64) {
    x.sin_cos()
}

/// Positions in the flat state vector, `n = N - 1`:
/// `[phi (0..n), theta, px, py, v_phi (n+3..2n+3), v_theta, v_t, v_n]`, length `2 N + 4`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StateIndex {
    /// Number of joints `n = N - 1`.
    pub n: usize,
}

impl StateIndex {
    /// Joint angles `phi` (rad).
    pub fn phi(&self) -> Range<usize> {
        0..self.n
    }
    /// Mean link angle `theta` (rad).
    pub fn theta(&self) -> usize {
        self.n
    }
    /// Centre of mass x (m).
    pub fn px(&self) -> usize {
        self.n + 1
    }
    /// Centre of mass y (m).
    pub fn py(&self) -> usize {
        self.n + 2
    }
    /// Joint rates `v_phi` (rad/s).
    pub fn v_phi(&self) -> Range<usize> {
        self.n + 3..2 * self.n + 3
    }
    /// Heading rate `v_theta` (rad/s).
    pub fn v_theta(&self) -> usize {
        2 * self.n + 3
    }
    /// Tangential velocity relative to the water `v_t` (m/s).
    pub fn v_t(&self) -> usize {
        2 * self.n + 4
    }
    /// Normal velocity relative to the water `v_n` (m/s).
    pub fn v_n(&self) -> usize {
        2 * self.n + 5
    }
    /// State length `2 n + 6 = 2 N + 4`.
    pub fn len(&self) -> usize {
        2 * self.n + 6
    }
    /// Always false (a state has at least 8 entries); present for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        false
    }
}

/// Buffers used inside one right-hand-side evaluation.
#[derive(Clone, Debug)]
struct RhsScratch<V> {
    /// joint-length temporaries
    a: Vec<V>,
    b: Vec<V>,
    /// link-length temporaries
    links: Vec<V>,
    links2: Vec<V>,
}

/// The right-hand side's joint-length temporaries, borrowed from a [`ModelScratch`].
struct RhsBufs<'a, V> {
    a: &'a mut [V],
    b: &'a mut [V],
}

/// The buffers of one RK4 step, borrowed from a [`ModelScratch`] (of the step's lane type, or
/// of `f64` viewed as [`F64x1Fma`]).
struct Rk4Bufs<'a, V> {
    rhs: RhsBufs<'a, V>,
    k1: &'a mut [V],
    k2: &'a mut [V],
    k3: &'a mut [V],
    k4: &'a mut [V],
    xtmp: &'a mut [V],
    dtmp: &'a mut [V],
    du: &'a mut [V],
}

/// All buffers [`Model::rhs`], [`Model::rk4_step`] and the geometry functions need, allocated
/// once per robot (`V = f64`) or per pack of robots (`V` a pack type, [`Model::rk4_step_pack`]).
#[derive(Clone, Debug)]
pub struct ModelScratch<V = f64> {
    rhs: RhsScratch<V>,
    k1: Vec<V>,
    k2: Vec<V>,
    k3: Vec<V>,
    k4: Vec<V>,
    xtmp: Vec<V>,
    dtmp: Vec<V>,
    /// `(D D^T) u`, computed once per step (u is held over it).
    du: Vec<V>,
}

impl<V: Real> ModelScratch<V> {
    /// Buffers for a robot (or pack) of `n_links` links.
    pub fn new(n_links: usize) -> Self {
        assert!(n_links >= 2, "a snake robot has at least 2 links");
        let n = n_links - 1;
        let len = 2 * n_links + 4;
        let z = V::splat(0.0);
        Self {
            rhs: RhsScratch {
                a: vec![z; n],
                b: vec![z; n],
                links: vec![z; n_links],
                links2: vec![z; n_links],
            },
            k1: vec![z; len],
            k2: vec![z; len],
            k3: vec![z; len],
            k4: vec![z; len],
            xtmp: vec![z; len],
            dtmp: vec![z; n],
            du: vec![z; n],
        }
    }

    fn bufs(&mut self) -> Rk4Bufs<'_, V> {
        Rk4Bufs {
            rhs: RhsBufs {
                a: &mut self.rhs.a,
                b: &mut self.rhs.b,
            },
            k1: &mut self.k1,
            k2: &mut self.k2,
            k3: &mut self.k3,
            k4: &mut self.k4,
            xtmp: &mut self.xtmp,
            dtmp: &mut self.dtmp,
            du: &mut self.du,
        }
    }
}

impl ModelScratch<f64> {
    /// The buffers viewed as one-robot fused values (the FMA paths' step of a robot alone).
    fn bufs_fused(&mut self) -> Rk4Bufs<'_, F64x1Fma> {
        Rk4Bufs {
            rhs: RhsBufs {
                a: as_fused_mut(&mut self.rhs.a),
                b: as_fused_mut(&mut self.rhs.b),
            },
            k1: as_fused_mut(&mut self.k1),
            k2: as_fused_mut(&mut self.k2),
            k3: as_fused_mut(&mut self.k3),
            k4: as_fused_mut(&mut self.k4),
            xtmp: as_fused_mut(&mut self.xtmp),
            dtmp: as_fused_mut(&mut self.dtmp),
            du: as_fused_mut(&mut self.du),
        }
    }
}

/// The coefficients of Eq. 1's right-hand side, per robot (`f64`) or per pack lane,
/// each formed by the same IEEE operations from [`RobotParams`] and [`CurrentParams`].
#[derive(Clone, Copy, Debug)]
struct RhsCoeffs<V> {
    /// `c_n / m`
    cn_m: V,
    /// `c_p / m`
    cp_m: V,
    /// `1 / m`
    inv_m: V,
    /// `2 c_p / (N m)`
    g: V,
    /// `-(c_t / m)`
    neg_ct_m: V,
    /// `c_p / (N m)`
    cp_nm: V,
    /// `-lambda_1`
    neg_lam1: V,
    /// `lambda_2 / (N - 1)`
    lam2_n: V,
    u_x: V,
    u_y: V,
}

impl RhsCoeffs<f64> {
    fn of(p: &RobotParams, current: &CurrentParams) -> Self {
        let nl = p.n_links as f64;
        let cp = p.c_p();
        RhsCoeffs {
            cn_m: p.c_n / p.m,
            cp_m: cp / p.m,
            inv_m: 1.0 / p.m,
            g: 2.0 * cp / (nl * p.m),
            neg_ct_m: -(p.c_t / p.m),
            cp_nm: cp / (nl * p.m),
            neg_lam1: -p.lambda_1,
            lam2_n: p.lambda_2 / (p.n_joints() as f64),
            u_x: current.u_x,
            u_y: current.u_y,
        }
    }
}

impl<V: Real> RhsCoeffs<V> {
    /// Lane `l` from `m[l]` (`m.len() == V::LANES`).
    fn pack(m: &[&Model]) -> Self {
        debug_assert_eq!(m.len(), V::LANES);
        let c: [RhsCoeffs<f64>; MAX_LANES] = std::array::from_fn(|l| {
            let m = m[l.min(m.len() - 1)];
            RhsCoeffs::of(&m.params, &m.current)
        });
        let f = |g: fn(&RhsCoeffs<f64>) -> f64| V::from_fn(|l| g(&c[l]));
        RhsCoeffs {
            cn_m: f(|c| c.cn_m),
            cp_m: f(|c| c.cp_m),
            inv_m: f(|c| c.inv_m),
            g: f(|c| c.g),
            neg_ct_m: f(|c| c.neg_ct_m),
            cp_nm: f(|c| c.cp_nm),
            neg_lam1: f(|c| c.neg_lam1),
            lam2_n: f(|c| c.lam2_n),
            u_x: f(|c| c.u_x),
            u_y: f(|c| c.u_y),
        }
    }
}

/// [`LinearDisturbance`] per robot or per pack lane (its field names).
#[derive(Clone, Copy, Debug)]
#[allow(clippy::struct_field_names)]
struct LinCoeffs<V> {
    k_v: V,
    k_x: V,
    k_a: V,
}

impl From<LinearDisturbance> for LinCoeffs<f64> {
    fn from(l: LinearDisturbance) -> Self {
        LinCoeffs {
            k_v: l.k_v,
            k_x: l.k_x,
            k_a: l.k_a,
        }
    }
}

impl<V: Real> LinCoeffs<V> {
    /// Lane `l` from `l[l]` (`l.len() == V::LANES`).
    fn pack(l: &[LinearDisturbance]) -> Self {
        debug_assert_eq!(l.len(), V::LANES);
        LinCoeffs {
            k_v: V::from_fn(|i| l[i].k_v),
            k_x: V::from_fn(|i| l[i].k_x),
            k_a: V::from_fn(|i| l[i].k_a),
        }
    }
}

/// What every right-hand side of one RK4 step shares, per robot or per pack lane: the model, its coefficients, and the inputs held over the step.
#[derive(Clone, Copy)]
struct StepInputs<'a, V> {
    solver: &'a DdtSolver,
    c: &'a RhsCoeffs<V>,
    ix: StateIndex,
    /// the disturbance of [`crate::world::disturbance`]
    w: &'a [V],
    lin: &'a LinCoeffs<V>,
    /// `fast_math`: the stage headings' sine and cosine by small-angle addition (per lane)
    fast: bool,
    dt: V,
}

/// Eq. 1 right-hand side, written once for one robot and for a pack (see [`crate::plant::simd`]).
/// `du = (D D^T) u`, computed by the caller once per step; `(sn, cs)` = `sin_cos(theta)`.
#[inline(always)]
fn rhs_generic<V: Real>(
    p: &StepInputs<'_, V>,
    du: &[V],
    x: &[V],
    (sn, cs): (V, V),
    dx: &mut [V],
    d: &mut [V],
    s: &mut RhsBufs<'_, V>,
) {
    let StepInputs {
        solver,
        c,
        ix,
        w,
        lin,
        ..
    } = *p;
    let n = ix.n;
    debug_assert_eq!(x.len(), ix.len());
    debug_assert_eq!(dx.len(), ix.len());
    debug_assert_eq!(du.len(), n);
    debug_assert_eq!(w.len(), n);
    debug_assert_eq!(d.len(), n);
    debug_assert_eq!(solver.len(), n);
    let phi = &x[ix.phi()];
    let vphi = &x[ix.v_phi()];
    let vth = x[ix.v_theta()];
    let vt = x[ix.v_t()];
    let vn = x[ix.v_n()];

    // kinematics
    // `phi' = v_phi` value by value: a `copy_from_slice` of nine pack values is a call of
    // `memcpy` that runs twice the instructions of the inline loads and stores
    for (d, &v) in dx[ix.phi()].iter_mut().zip(vphi) {
        simd::lanes_loop_barrier::<V>();
        *d = v;
    }
    dx[ix.theta()] = vth;
    dx[ix.px()] = vt * cs - vn * sn + c.u_x;
    dx[ix.py()] = vt * sn + vn * cs + c.u_y;

    // joint accelerations
    adt_mul(phi, s.a); // (A D^T) phi
    let one = V::splat(1.0);
    let inv_1ka = one / (one - lin.k_a);
    let neg_cn_m = -c.cn_m;
    let cp_m_vt = c.cp_m * vt;
    let acc = &mut dx[ix.v_phi()];
    // equal lengths, so that the loop has no bounds checks
    let (acc, d, w, du, sa) = (&mut acc[..n], &mut d[..n], &w[..n], &du[..n], &s.a[..n]);
    for j in 0..n {
        simd::lanes_loop_barrier::<V>();
        // f = -(c_n/m) v_phi + (c_p/m) v_t (A D^T) phi + (1/m) (D D^T) u, left to right
        let f = c
            .inv_m
            .mul_add(du[j], neg_cn_m.mul_add(vphi[j], cp_m_vt * sa[j]));
        let lin_part = lin.k_x.mul_add(phi[j], lin.k_v.mul_add(vphi[j], w[j]));
        let a = (f + lin_part) * inv_1ka;
        acc[j] = a;
        d[j] = lin.k_a.mul_add(a, lin_part);
    }

    // body velocities
    let esum = simd::sum(phi);
    solver.solve(vphi, s.b); // (D D^T)^-1 v_phi
    let quad = adt_quad(phi, s.b); // phi^T (A D^T)(D D^T)^-1 v_phi = phi^T A Dbar v_phi
    dx[ix.v_theta()] = c.neg_lam1 * vth + c.lam2_n * vt * esum;
    dx[ix.v_t()] = c.neg_ct_m * vt + c.g * vn * esum - c.cp_nm * quad;
    dx[ix.v_n()] = neg_cn_m * vn + c.g * vt * esum;
}

/// [`rhs_generic`] as a function pointer of one dispatch path (the four RK4 stages call one
/// out-of-line copy instead of each inlining their own: for a pack the inlined step was 23 KB
/// of straight-line code, more than a core's decoded-instruction cache holds).
type RhsFn<V> =
    unsafe fn(&StepInputs<'_, V>, &[V], &[V], (V, V), &mut [V], &mut [V], &mut RhsBufs<'_, V>);

/// [`rhs_generic`] out of line, compiled for the baseline target (SSE2 on x86-64) even when the
/// `portable` pack's step runs as AVX2 ([`rk4_avx2_unfused`]): on AMD Zen 1, which splits every
/// 256-bit operation into two 128-bit ones, it is the fastest of the variants for the unfused
/// arithmetic. Same operations, same bits.
///
/// # Safety
/// None beyond the signature's (`unsafe` only to share [`RhsFn`] with the FMA builds).
#[inline(never)]
unsafe fn rhs_base<V: Real>(
    p: &StepInputs<'_, V>,
    du: &[V],
    x: &[V],
    sc: (V, V),
    dx: &mut [V],
    d: &mut [V],
    s: &mut RhsBufs<'_, V>,
) {
    rhs_generic(p, du, x, sc, dx, d, s);
}

/// [`rhs_generic`] out of line, compiled for AVX2 + FMA (`mul_add` is one `vfmadd`).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
unsafe fn rhs_fma<V: Real>(
    p: &StepInputs<'_, V>,
    du: &[V],
    x: &[V],
    sc: (V, V),
    dx: &mut [V],
    d: &mut [V],
    s: &mut RhsBufs<'_, V>,
) {
    rhs_generic(p, du, x, sc, dx, d, s);
}

/// [`rhs_generic`] out of line, compiled for AVX-512F + FMA.
///
/// # Safety
/// The CPU must support AVX-512F, AVX2 and FMA.
#[cfg(x86_simd)]
#[target_feature(enable = "avx512f,avx2,fma")]
#[inline(never)]
unsafe fn rhs_avx512<V: Real>(
    p: &StepInputs<'_, V>,
    du: &[V],
    x: &[V],
    sc: (V, V),
    dx: &mut [V],
    d: &mut [V],
    s: &mut RhsBufs<'_, V>,
) {
    rhs_generic(p, du, x, sc, dx, d, s);
}

/// One classical RK4 step (see [`Model::rk4_step`]), written once for one robot and a pack;
/// the four stages call `rhs`, the right-hand side built for the same path.
///
/// # Safety
/// The CPU must support the target features `rhs` was compiled for.
#[inline(always)]
unsafe fn rk4_generic<V: Real>(
    p: &StepInputs<'_, V>,
    x: &mut [V],
    u: &[V],
    d: &mut [V],
    s: Rk4Bufs<'_, V>,
    rhs_fn: RhsFn<V>,
) {
    let StepInputs { ix, fast, dt, .. } = *p;
    let len = x.len();
    debug_assert_eq!(len, ix.len());
    let Rk4Bufs {
        mut rhs,
        k1,
        k2,
        k3,
        k4,
        xtmp,
        dtmp,
        du,
    } = s;
    ddt_mul(u, du);
    let du = &*du;
    let it = ix.theta();
    let z = V::splat(0.0);
    // sin_cos of the step's heading: with fast_math on the FMA paths (the fused lane types) all
    // lanes at once by the fused kernel, else libm per lane
    let mut sc0 = (z, z);
    if fast && V::FUSED {
        sc0 = crate::plant::fastmath::fused::sin_cos(x[it]);
    } else {
        for l in 0..V::LANES {
            let (sn, cs) = x[it].lane(l).sin_cos();
            sc0.0.set_lane(l, sn);
            sc0.1.set_lane(l, cs);
        }
    }
    // sin_cos of the stage heading (a function, not a closure: it keeps the target features)
    let stage_sc = |xt: &[V], delta: V| stage_sin_cos(fast, sc0, xt[it], delta);
    let half_dt = V::splat(0.5) * dt;
    // SAFETY (the four calls): the caller's CPU runs `rhs_fn`'s features.
    // the stages `x + c dt k` as `(c dt) k + x`: the same bits unfused, one rounding fused
    let (k1, k2, k3, k4, xtmp) = (
        &mut k1[..len],
        &mut k2[..len],
        &mut k3[..len],
        &mut k4[..len],
        &mut xtmp[..len],
    );
    rhs_fn(p, du, x, sc0, k1, d, &mut rhs);
    for i in 0..len {
        xtmp[i] = half_dt.mul_add(k1[i], x[i]);
    }
    let sc = stage_sc(xtmp, half_dt * k1[it]);
    rhs_fn(p, du, xtmp, sc, k2, dtmp, &mut rhs);
    for i in 0..len {
        xtmp[i] = half_dt.mul_add(k2[i], x[i]);
    }
    let sc = stage_sc(xtmp, half_dt * k2[it]);
    rhs_fn(p, du, xtmp, sc, k3, dtmp, &mut rhs);
    for i in 0..len {
        xtmp[i] = dt.mul_add(k3[i], x[i]);
    }
    let sc = stage_sc(xtmp, dt * k3[it]);
    rhs_fn(p, du, xtmp, sc, k4, dtmp, &mut rhs);
    let h6 = dt / V::splat(6.0);
    let two = V::splat(2.0);
    for i in 0..len {
        // x + h/6 (k1 + 2 k2 + 2 k3 + k4), summed left to right
        let k = two.mul_add(k3[i], two.mul_add(k2[i], k1[i])) + k4[i];
        x[i] = h6.mul_add(k, x[i]);
    }
}

/// [`rk4_generic`] compiled for AVX2, unfused (the `portable` path where the CPU has AVX2; the
/// same bits as the baseline build); its right-hand side [`rhs_base`] is not.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2")]
unsafe fn rk4_avx2_unfused<V: Real>(
    p: &StepInputs<'_, V>,
    x: &mut [V],
    u: &[V],
    d: &mut [V],
    s: Rk4Bufs<'_, V>,
) {
    rk4_generic(p, x, u, d, s, rhs_base::<V>);
}

/// [`rk4_generic`] compiled for AVX2 + FMA (the `avx2` and `avx2x8` paths).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(x86_simd)]
#[target_feature(enable = "avx2,fma")]
unsafe fn rk4_fma<V: Real>(
    p: &StepInputs<'_, V>,
    x: &mut [V],
    u: &[V],
    d: &mut [V],
    s: Rk4Bufs<'_, V>,
) {
    rk4_generic(p, x, u, d, s, rhs_fma::<V>);
}

/// [`rk4_generic`] compiled for AVX-512F + FMA (the `avx512` path).
///
/// # Safety
/// The CPU must support AVX-512F, AVX2 and FMA.
#[cfg(x86_simd)]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn rk4_avx512<V: Real>(
    p: &StepInputs<'_, V>,
    x: &mut [V],
    u: &[V],
    d: &mut [V],
    s: Rk4Bufs<'_, V>,
) {
    rk4_generic(p, x, u, d, s, rhs_avx512::<V>);
}

/// One RK4 step on `path`'s build. `V::FUSED` must match `path.fma()`, and `path` must be
/// runnable (both hold for the callers: [`Model::rk4_step`], [`Model::rk4_step_pack`]).
#[inline(always)]
fn rk4_on<V: Real>(
    path: SimdPath,
    p: &StepInputs<'_, V>,
    x: &mut [V],
    u: &[V],
    d: &mut [V],
    s: Rk4Bufs<'_, V>,
) {
    assert_eq!(V::FUSED, path.fma(), "lane type and simd path disagree");
    debug_assert!(path.runnable());
    // SAFETY: each arm runs only where the CPU has its features (`SimdPath::runnable`, checked when
    // the path is chosen; `avx2_available` at run time); the baseline build needs none.
    unsafe {
        match path {
            #[cfg(x86_simd)]
            SimdPath::Portable if fastmath::avx2_available() => rk4_avx2_unfused(p, x, u, d, s),
            #[cfg(x86_simd)]
            SimdPath::Avx2 | SimdPath::Avx2x8 => rk4_fma(p, x, u, d, s),
            #[cfg(x86_simd)]
            SimdPath::Avx512 => rk4_avx512(p, x, u, d, s),
            _ => rk4_generic(p, x, u, d, s, rhs_base::<V>),
        }
    }
}

/// Eq. 1 for one robot: parameters plus the precomputed `D D^T` solver.
#[derive(Clone, Debug)]
pub struct Model {
    /// Physical parameters. Do not change `n_links` directly; use [`Model::set_params`].
    pub params: RobotParams,
    /// Ocean current.
    pub current: CurrentParams,
    solver: DdtSolver,
    /// `fast_math`: closed-form solves, and the heading's sine and cosine at the RK4 stages by
    /// small-angle addition from the step start's (see [`Model::rk4_step`]).
    fast_math: bool,
}

impl Model {
    /// Model for `params` (assumed validated) and `current`.
    pub fn new(params: RobotParams, current: CurrentParams) -> Self {
        assert!(params.n_links >= 2, "a snake robot has at least 2 links");
        let solver = DdtSolver::new(params.n_joints());
        Self {
            params,
            current,
            solver,
            fast_math: false,
        }
    }

    /// Use the closed-form `(D D^T)^-1` (true) or the Thomas sweep (false) in every solve
    /// (see [`DdtSolver::solve`]; the `fast_math` key).
    #[must_use]
    pub fn with_fast_math(mut self, on: bool) -> Self {
        self.solver = self.solver.with_closed_form(on);
        self.fast_math = on;
        self
    }

    /// Replace the parameters (rebuilds the solver if `n_links` changed; allocates then).
    pub fn set_params(&mut self, params: RobotParams) {
        if params.n_links != self.params.n_links {
            let fast = self.solver.is_closed_form();
            self.solver = DdtSolver::new(params.n_joints()).with_closed_form(fast);
        }
        self.params = params;
    }

    /// Layout of the state vector.
    pub fn index(&self) -> StateIndex {
        StateIndex {
            n: self.params.n_joints(),
        }
    }

    /// The `D D^T` solver (size `n`), for controllers that invert the input map.
    pub fn solver(&self) -> &DdtSolver {
        &self.solver
    }

    /// Write a state at rest in its joints (`phi = v_phi = 0`, `v_theta = 0`) with centre of mass
    /// `(px, py)` (m), heading `theta` (rad) and inertial centre-of-mass velocity `(vx, vy)` (m/s,
    /// Table 3's `px'`, `py'`). `(v_t, v_n)` is the water-relative part `(vx - U_x, vy - U_y)`
    /// rotated into the body frame.
    pub fn initial_state(&self, x: &mut [f64], px: f64, py: f64, vx: f64, vy: f64, theta: f64) {
        let ix = self.index();
        assert_eq!(x.len(), ix.len());
        x.fill(0.0);
        x[ix.theta()] = theta;
        x[ix.px()] = px;
        x[ix.py()] = py;
        let (s, c) = theta.sin_cos();
        let (rx, ry) = (vx - self.current.u_x, vy - self.current.u_y);
        x[ix.v_t()] = c * rx + s * ry;
        x[ix.v_n()] = -s * rx + c * ry;
    }

    /// Undisturbed, unforced joint acceleration of Eq. 1 (rad/s^2):
    /// `out = -(c_n/m) v_phi + (c_p/m) v_t (A D^T) phi`.
    pub fn joint_drift(&self, x: &[f64], out: &mut [f64]) {
        let ix = self.index();
        let p = &self.params;
        let phi = &x[ix.phi()];
        let vphi = &x[ix.v_phi()];
        let vt = x[ix.v_t()];
        adt_mul(phi, out);
        let (cn_m, cp_m) = (p.c_n / p.m, p.c_p() / p.m);
        for j in 0..ix.n {
            out[j] = -cn_m * vphi[j] + cp_m * vt * out[j];
        }
    }

    /// Torques that produce the joint acceleration `accel` through the input term of Eq. 1:
    /// `u = m (D D^T)^-1 accel` (N·m).
    pub fn torque_for_accel(&self, accel: &[f64], u: &mut [f64]) {
        self.solver.solve(accel, u);
        for ui in u.iter_mut() {
            *ui *= self.params.m;
        }
    }

    /// Eq. 1 right-hand side. `u`: joint torques (N·m, length n); `w` and `lin`: the
    /// disturbance of [`crate::world::disturbance`]. The `k_a` term is solved algebraically:
    /// `v_phi' = (f + w + k_v v_phi + k_x phi) / (1 - k_a)`, `f` the undisturbed acceleration.
    /// Writes `dx` (length `2 N + 4`) and the realised disturbance
    /// `d = w + k_v v_phi + k_x phi + k_a v_phi'` (length n, rad/s^2).
    pub fn rhs(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        lin: LinearDisturbance,
        dx: &mut [f64],
        d: &mut [f64],
        s: &mut ModelScratch,
    ) {
        ddt_mul(u, &mut s.du);
        let sc = x[self.index().theta()].sin_cos();
        let c = RhsCoeffs::of(&self.params, &self.current);
        let lin = lin.into();
        let p = self.step_inputs(&c, w, &lin, 0.0);
        let mut bufs = RhsBufs {
            a: &mut s.rhs.a,
            b: &mut s.rhs.b,
        };
        rhs_generic(&p, &s.du, x, sc, dx, d, &mut bufs);
    }

    /// The shared inputs of one step of this robot.
    fn step_inputs<'a>(
        &'a self,
        c: &'a RhsCoeffs<f64>,
        w: &'a [f64],
        lin: &'a LinCoeffs<f64>,
        dt: f64,
    ) -> StepInputs<'a, f64> {
        StepInputs {
            solver: &self.solver,
            c,
            ix: self.index(),
            w,
            lin,
            fast: self.fast_math,
            dt,
        }
    }

    /// One classical RK4 step of length `dt` (s) with `u`, `w`, `lin` held constant over the
    /// step (zero-order hold). Writes the disturbance at the step start into `d`. Runs on the
    /// calling thread's SIMD path ([`crate::plant::dispatch::active`]): the unfused arithmetic on
    /// `portable`, the fused one (the bits of a lane of the FMA paths' packs) otherwise.
    pub fn rk4_step(
        &self,
        x: &mut [f64],
        u: &[f64],
        w: &[f64],
        lin: LinearDisturbance,
        dt: f64,
        d: &mut [f64],
        s: &mut ModelScratch,
    ) {
        let path = crate::plant::dispatch::active();
        if path.fma() {
            let c = RhsCoeffs::<F64x1Fma>::pack(&[self]);
            let lin = LinCoeffs::pack(&[lin]);
            let p = StepInputs {
                solver: &self.solver,
                c: &c,
                ix: self.index(),
                w: as_fused(w),
                lin: &lin,
                fast: self.fast_math,
                dt: F64x1Fma(dt),
            };
            rk4_on(
                path,
                &p,
                as_fused_mut(x),
                as_fused(u),
                as_fused_mut(d),
                s.bufs_fused(),
            );
        } else {
            let c = RhsCoeffs::of(&self.params, &self.current);
            let lin = lin.into();
            let p = self.step_inputs(&c, w, &lin, dt);
            // SAFETY: the baseline build needs no CPU feature.
            unsafe { rk4_generic(&p, x, u, d, s.bufs(), rhs_base::<f64>) };
        }
    }

    /// Whether `self` and `other` can share a pack in [`Model::rk4_step_pack`] (same number of
    /// links and the same `fast_math`; every other parameter may differ per lane).
    pub fn packs_with(&self, other: &Model) -> bool {
        self.params.n_links == other.params.n_links && self.fast_math == other.fast_math
    }

    /// [`Model::rk4_step`] for a pack of `V::LANES` robots at once, robot `l` in lane `l` of
    /// every argument (struct-of-arrays: `x[i]` holds state component `i` of the pack's robots),
    /// on `path`'s build (its lane type `V`: [`crate::plant::simd`]). Each lane gets the same bits
    /// as [`Model::rk4_step`] of its model on the same path would (tested). All models must
    /// [`Model::packs_with`] each other; `path` must be runnable.
    pub fn rk4_step_pack<V: Real>(
        path: SimdPath,
        models: &[&Model],
        x: &mut [V],
        u: &[V],
        w: &[V],
        lin: &[LinearDisturbance],
        dt: V,
        d: &mut [V],
        s: &mut ModelScratch<V>,
    ) {
        let m0 = models[0];
        assert!(
            models.len() == V::LANES && models.iter().all(|m| m0.packs_with(m)),
            "pack models differ in number, n_links or fast_math"
        );
        assert!(path.runnable(), "simd path {} is not runnable", path.name());
        let c = RhsCoeffs::pack(models);
        let lin = LinCoeffs::pack(lin);
        let p = StepInputs {
            solver: &m0.solver,
            c: &c,
            ix: m0.index(),
            w,
            lin: &lin,
            fast: m0.fast_math,
            dt,
        };
        rk4_on(path, &p, x, u, d, s.bufs());
    }

    /// Absolute link angles `theta_links = theta + Dbar phi` (rad, length N); their mean is
    /// `theta` and `theta_links[j] - theta_links[j+1] = phi_j`. Index `N - 1` is the head.
    pub fn link_angles(&self, x: &[f64], out: &mut [f64], s: &mut ModelScratch) {
        let ix = self.index();
        debug_assert_eq!(out.len(), self.params.n_links);
        self.solver.dbar_mul(&x[ix.phi()], &mut s.rhs.a, out);
        let theta = x[ix.theta()];
        for o in out.iter_mut() {
            *o += theta;
        }
    }

    /// Angle of the head link (index `N - 1`), the camera's heading (rad). With the closed-form
    /// solve only the last link is computed (same bits as [`Model::link_angles`]).
    pub fn head_angle(&self, x: &[f64], s: &mut ModelScratch) -> f64 {
        let ix = self.index();
        if let Some(w) = self.solver.closed_form_last(&x[ix.phi()]) {
            // (D^T w)_N = 0 - w_(N-1), then + theta, as in `dbar_mul` and `link_angles`
            return (0.0 - w) + x[ix.theta()];
        }
        let mut links = std::mem::take(&mut s.rhs.links2);
        self.link_angles(x, &mut links, s);
        let h = links[self.params.n_links - 1];
        s.rhs.links2 = links;
        h
    }

    /// Link centre positions (m, length N each): `X = -l K^T cos(theta_links) + px`,
    /// `Y = -l K^T sin(theta_links) + py`, `K = A^T (D D^T)^-1 D`, evaluated as
    /// `K^T c = Dbar (A c)`. Consecutive centres satisfy
    /// `X_(j+1) - X_j = l (cos theta_j + cos theta_(j+1))` (likewise Y), so the head (index
    /// `N - 1`) is the front end along the heading.
    pub fn link_positions(&self, x: &[f64], xs: &mut [f64], ys: &mut [f64], s: &mut ModelScratch) {
        let ix = self.index();
        let nl = self.params.n_links;
        let n = ix.n;
        debug_assert_eq!(xs.len(), nl);
        debug_assert_eq!(ys.len(), nl);
        let mut ang = std::mem::take(&mut s.rhs.links2);
        self.link_angles(x, &mut ang, s);
        let l = self.params.l;
        let r = &mut s.rhs;
        for (coord, out, centre) in [(0, &mut *xs, x[ix.px()]), (1, &mut *ys, x[ix.py()])] {
            for (lk, &a) in r.links.iter_mut().zip(ang.iter()) {
                *lk = if coord == 0 { a.cos() } else { a.sin() };
            }
            // (A c)_j = c_j + c_(j+1)
            for j in 0..n {
                r.b[j] = r.links[j] + r.links[j + 1];
            }
            self.solver.dbar_mul(&r.b, &mut r.a, out);
            for o in out.iter_mut() {
                *o = centre - l * *o;
            }
        }
        s.rhs.links2 = ang;
    }

    /// `|e^T phi| / validity_limit` (dimensionless); above 1 the state is outside the model's
    /// region of validity (the `(v_t, v_n)` subsystem is unstable there, RECONSTRUCTION §1).
    pub fn validity_ratio(&self, x: &[f64]) -> f64 {
        let esum: f64 = x[self.index().phi()].iter().sum();
        esum.abs() / self.params.validity_limit()
    }

    /// `None` if the state is fine, else a short static reason: a non-finite entry, or speed,
    /// joint angle, joint (or heading) rate or position beyond `lim`.
    pub fn check_divergence(&self, x: &[f64], lim: &DivergenceParams) -> Option<&'static str> {
        let ix = self.index();
        // one branch-free pass (the common case: nothing is wrong)
        if !crate::plant::simd::all_finite(x) {
            return Some("non-finite state");
        }
        // |(v_t, v_n)| > max_speed, squared (no libm hypot; the state is finite here, and an
        // overflow to inf still compares greater)
        let (vt, vn) = (x[ix.v_t()], x[ix.v_n()]);
        if vt * vt + vn * vn > lim.max_speed * lim.max_speed {
            return Some("speed beyond divergence.max_speed");
        }
        if x[ix.phi()].iter().any(|p| p.abs() > lim.max_joint_angle) {
            return Some("joint angle beyond divergence.max_joint_angle");
        }
        if x[ix.v_phi()].iter().any(|v| v.abs() > lim.max_joint_rate)
            || x[ix.v_theta()].abs() > lim.max_joint_rate
        {
            return Some("joint rate beyond divergence.max_joint_rate");
        }
        if x[ix.px()].abs() > lim.max_position || x[ix.py()].abs() > lim.max_position {
            return Some("position beyond divergence.max_position");
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_3};

    /// A second, plain dense implementation of Eq. 1 (A, D, Dbar formed explicitly).
    fn rhs_dense(
        p: &RobotParams,
        cur: &CurrentParams,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        lin: LinearDisturbance,
    ) -> (Vec<f64>, Vec<f64>) {
        let nl = p.n_links;
        let n = nl - 1;
        let mut a = DMatrix::zeros(n, nl);
        let mut dm = DMatrix::zeros(n, nl);
        for i in 0..n {
            a[(i, i)] = 1.0;
            a[(i, i + 1)] = 1.0;
            dm[(i, i)] = 1.0;
            dm[(i, i + 1)] = -1.0;
        }
        let ddt = &dm * dm.transpose();
        let dbar = dm.transpose() * ddt.clone().try_inverse().unwrap();
        let e = DVector::from_element(n, 1.0);
        let phi = DVector::from_column_slice(&x[0..n]);
        let theta = x[n];
        let vphi = DVector::from_column_slice(&x[n + 3..2 * n + 3]);
        let (vth, vt, vn) = (x[2 * n + 3], x[2 * n + 4], x[2 * n + 5]);
        let uu = DVector::from_column_slice(u);
        let ww = DVector::from_column_slice(w);
        let cp = (p.c_n - p.c_t) / (2.0 * p.l);
        let m = p.m;
        let nf = nl as f64;
        let f = -(p.c_n / m) * &vphi
            + (cp / m) * vt * (&a * dm.transpose() * &phi)
            + (1.0 / m) * (&ddt * &uu);
        // d = w + k_v vphi + k_x phi + k_a acc, acc = f + d
        let acc = (&f + &ww + lin.k_v * &vphi + lin.k_x * &phi) / (1.0 - lin.k_a);
        let d = &acc - &f;
        let ephi = e.dot(&phi);
        let mut dx = vec![0.0; 2 * nl + 4];
        dx[0..n].copy_from_slice(vphi.as_slice());
        dx[n] = vth;
        dx[n + 1] = vt * theta.cos() - vn * theta.sin() + cur.u_x;
        dx[n + 2] = vt * theta.sin() + vn * theta.cos() + cur.u_y;
        dx[n + 3..2 * n + 3].copy_from_slice(acc.as_slice());
        dx[2 * n + 3] = -p.lambda_1 * vth + p.lambda_2 / (nf - 1.0) * vt * ephi;
        let quad = (phi.transpose() * &a * &dbar * &vphi)[(0, 0)];
        dx[2 * n + 4] =
            -(p.c_t / m) * vt + (2.0 * cp / (nf * m)) * vn * ephi - cp / (nf * m) * quad;
        dx[2 * n + 5] = -(p.c_n / m) * vn + (2.0 * cp / (nf * m)) * vt * ephi;
        (dx, d.as_slice().to_vec())
    }

    fn table4() -> Model {
        Model::new(RobotParams::default(), CurrentParams::default())
    }

    fn pseudo(k: usize, seed: u64) -> f64 {
        ((k as f64 + 1.0) * 12.9898 + seed as f64 * 78.233).sin() * 0.5
    }

    #[test]
    fn validity_limits_for_table4() {
        let p = RobotParams::default();
        assert!((p.c_p() - 2.5 / 0.28).abs() < 1e-12);
        assert!(
            (p.validity_limit() - 0.686).abs() < 5e-4,
            "{}",
            p.validity_limit()
        );
        assert!(
            (p.phi0_max_liljeback() - 0.076).abs() < 5e-4,
            "{}",
            p.phi0_max_liljeback()
        );
        // at the limit the (v_t, v_n) matrix is singular: det = c_t c_n/m^2 - g^2 = 0
        let g = 2.0 * p.c_p() / (10.0 * p.m) * p.validity_limit();
        assert!((p.c_t * p.c_n / (p.m * p.m) - g * g).abs() < 1e-12);
    }

    #[test]
    fn validity_ratio_and_instability_beyond_limit() {
        let m = table4();
        let ix = m.index();
        let mut s = ModelScratch::new(10);
        let (u, w, mut d) = (vec![0.0; 9], vec![0.0; 9], vec![0.0; 9]);
        let lin = LinearDisturbance::default();
        // hold phi at a common offset just inside / just outside the limit and watch (v_t, v_n)
        for (phi0, grows) in [(0.9 * 0.686 / 9.0, false), (1.2 * 0.686 / 9.0, true)] {
            let mut x = vec![0.0; ix.len()];
            for j in ix.phi() {
                x[j] = phi0;
            }
            assert!((m.validity_ratio(&x) > 1.0) == grows);
            x[ix.v_t()] = 0.01;
            x[ix.v_n()] = 0.01;
            // freeze phi (and v_phi = 0) after every step, so only the body velocities evolve
            for _ in 0..2000 {
                m.rk4_step(&mut x, &u, &w, lin, 0.01, &mut d, &mut s);
                for j in ix.phi() {
                    x[j] = phi0;
                }
                x[ix.v_phi().start..ix.v_phi().end].fill(0.0);
            }
            let speed = x[ix.v_t()].hypot(x[ix.v_n()]);
            assert_eq!(speed > 0.0141, grows, "phi0 {phi0}: speed {speed}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn rhs_matches_dense(n_links in 2usize..14, seed in 0u64..10_000,
                             k_v in -3.0f64..3.0, k_x in -3.0f64..3.0, k_a in -0.9f64..0.9,
                             ux in -1.0f64..1.0, uy in -1.0f64..1.0) {
            let p = RobotParams { n_links, ..RobotParams::default() };
            let cur = CurrentParams { u_x: ux, u_y: uy };
            let m = Model::new(p.clone(), cur.clone());
            let ix = m.index();
            let n = ix.n;
            let x: Vec<f64> = (0..ix.len()).map(|k| pseudo(k, seed)).collect();
            let u: Vec<f64> = (0..n).map(|k| pseudo(k + 100, seed)).collect();
            let w: Vec<f64> = (0..n).map(|k| pseudo(k + 200, seed)).collect();
            let lin = LinearDisturbance { k_v, k_x, k_a };
            let mut dx = vec![0.0; ix.len()];
            let mut d = vec![0.0; n];
            let mut s = ModelScratch::new(n_links);
            m.rhs(&x, &u, &w, lin, &mut dx, &mut d, &mut s);
            let (dx_ref, d_ref) = rhs_dense(&p, &cur, &x, &u, &w, lin);
            for i in 0..ix.len() {
                prop_assert!((dx[i] - dx_ref[i]).abs() < 1e-10 * (1.0 + dx_ref[i].abs()), "dx[{}] {} vs {}", i, dx[i], dx_ref[i]);
            }
            for j in 0..n {
                prop_assert!((d[j] - d_ref[j]).abs() < 1e-10 * (1.0 + d_ref[j].abs()));
            }
        }

        #[test]
        fn small_angle_addition_matches_libm(theta in -10.0f64..10.0, delta in -2e-3f64..2e-3) {
            match small_angle_add(theta.sin_cos(), delta) {
                Some((sn, cs)) => {
                    // libm's argument theta + delta is itself rounded to ulp(theta) / 2
                    let (ws, wc) = (theta + delta).sin_cos();
                    let tol = f64::EPSILON * (theta.abs() + 2.0);
                    prop_assert!((sn - ws).abs() < tol && (cs - wc).abs() < tol,
                                 "{} {} vs {} {}", sn, cs, ws, wc);
                }
                None => prop_assert!(delta.abs() > 1e-3),
            }
        }

        /// The stage headings of a pack ([`stage_sin_cos`]): every lane has the bits of that lane
        /// computed alone (`small_angle_add`, or libm past its range), whether all lanes take
        /// the small-angle addition at once or one is past its range (`|delta| > 1e-3` or
        /// non-finite) and every lane goes alone.
        #[test]
        fn stage_headings_of_a_pack_are_each_lanes_own(
            theta in proptest::array::uniform8(-10.0f64..10.0),
            delta in proptest::array::uniform8(-1e-3f64..=1e-3),
            odd in 0usize..10,
            big in prop_oneof![Just(2e-3), Just(-1.5e-3), Just(f64::NAN), Just(f64::INFINITY)],
        ) {
            use crate::plant::simd::{F64x1Fma, F64x4, F64x8Fma};
            let mut delta = delta;
            if odd < 8 {
                delta[odd] = big;
            }
            let sc = theta.map(f64::sin_cos);
            let bits = |v: &[(f64, f64)]| v.iter().map(|(s, c)| (s.to_bits(), c.to_bits())).collect::<Vec<_>>();
            // each lane alone, as the scalar step computes it
            let one: [(f64, f64); 8] = std::array::from_fn(|l| {
                small_angle_add(sc[l], delta[l]).unwrap_or_else(|| (theta[l] + delta[l]).sin_cos())
            });
            let (s1, c1) = stage_sin_cos(
                true,
                (F64x1Fma(sc[0].0), F64x1Fma(sc[0].1)),
                F64x1Fma(theta[0] + delta[0]),
                F64x1Fma(delta[0]),
            );
            prop_assert_eq!(bits(&[(s1.0, c1.0)]), bits(&one[..1]));
            let (s8, c8) = stage_sin_cos(
                true,
                (F64x8Fma(sc.map(|v| v.0)), F64x8Fma(sc.map(|v| v.1))),
                F64x8Fma(std::array::from_fn(|l| theta[l] + delta[l])),
                F64x8Fma(delta),
            );
            let eight: Vec<_> = (0..8).map(|l| (s8.0[l], c8.0[l])).collect();
            prop_assert_eq!(bits(&eight), bits(&one));
            let (s4, c4) = stage_sin_cos(
                true,
                (F64x4(std::array::from_fn(|l| sc[l].0)), F64x4(std::array::from_fn(|l| sc[l].1))),
                F64x4(std::array::from_fn(|l| theta[l] + delta[l])),
                F64x4(std::array::from_fn(|l| delta[l])),
            );
            let four: Vec<_> = (0..4).map(|l| (s4.0[l], c4.0[l])).collect();
            prop_assert_eq!(bits(&four), bits(&one[..4]));
        }

        #[test]
        fn link_geometry(n_links in 2usize..14, seed in 0u64..10_000, fast in proptest::bool::ANY) {
            let m = Model::new(RobotParams { n_links, ..RobotParams::default() }, CurrentParams::default())
                .with_fast_math(fast);
            let ix = m.index();
            let n = ix.n;
            let x: Vec<f64> = (0..ix.len()).map(|k| 2.0 * pseudo(k, seed)).collect();
            let mut s = ModelScratch::new(n_links);
            let mut ang = vec![0.0; n_links];
            m.link_angles(&x, &mut ang, &mut s);
            let mean = ang.iter().sum::<f64>() / n_links as f64;
            prop_assert!((mean - x[ix.theta()]).abs() < 1e-12);
            for j in 0..n {
                prop_assert!((ang[j] - ang[j + 1] - x[j]).abs() < 1e-12);
            }
            prop_assert_eq!(m.head_angle(&x, &mut s), ang[n]);
            let (mut xs, mut ys) = (vec![0.0; n_links], vec![0.0; n_links]);
            m.link_positions(&x, &mut xs, &mut ys, &mut s);
            let mx = xs.iter().sum::<f64>() / n_links as f64;
            let my = ys.iter().sum::<f64>() / n_links as f64;
            prop_assert!((mx - x[ix.px()]).abs() < 1e-12 && (my - x[ix.py()]).abs() < 1e-12);
            let l = m.params.l;
            for j in 0..n {
                // consecutive centres are joined by half of link j and half of link j+1
                let dxj = xs[j + 1] - xs[j];
                let dyj = ys[j + 1] - ys[j];
                prop_assert!((dxj - l * (ang[j].cos() + ang[j + 1].cos())).abs() < 1e-12);
                prop_assert!((dyj - l * (ang[j].sin() + ang[j + 1].sin())).abs() < 1e-12);
                let dist = dxj.hypot(dyj);
                prop_assert!((dist - 2.0 * l * (x[j] / 2.0).cos().abs()).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn straight_links_are_2l_apart() {
        let m = table4();
        let ix = m.index();
        let mut x = vec![0.0; ix.len()];
        x[ix.theta()] = 0.4;
        x[ix.px()] = 1.0;
        x[ix.py()] = -2.0;
        let mut s = ModelScratch::new(10);
        let (mut xs, mut ys) = (vec![0.0; 10], vec![0.0; 10]);
        m.link_positions(&x, &mut xs, &mut ys, &mut s);
        for j in 0..9 {
            let dist = (xs[j + 1] - xs[j]).hypot(ys[j + 1] - ys[j]);
            assert!((dist - 0.28).abs() < 1e-12);
            // the head end is forward along theta
            assert!((xs[j + 1] - xs[j]) * 0.4f64.cos() + (ys[j + 1] - ys[j]) * 0.4f64.sin() > 0.0);
        }
    }

    #[test]
    fn rest_state_stays_exactly_at_rest() {
        let m = table4();
        let ix = m.index();
        let mut x = vec![0.0; ix.len()];
        x[ix.theta()] = 0.7;
        x[ix.px()] = -0.5;
        x[ix.py()] = 0.3;
        let x0 = x.clone();
        let (u, w, mut d) = (vec![0.0; 9], vec![0.0; 9], vec![1.0; 9]);
        let mut s = ModelScratch::new(10);
        for _ in 0..5000 {
            m.rk4_step(
                &mut x,
                &u,
                &w,
                LinearDisturbance::default(),
                0.01,
                &mut d,
                &mut s,
            );
        }
        assert_eq!(x, x0);
        assert!(d.iter().all(|&v| v == 0.0));
    }

    fn smooth_run(dt: f64, t_end: f64) -> Vec<f64> {
        let m = Model::new(
            RobotParams::default(),
            CurrentParams {
                u_x: 0.1,
                u_y: -0.05,
            },
        );
        let ix = m.index();
        let mut x: Vec<f64> = (0..ix.len()).map(|k| 0.05 * pseudo(k, 3)).collect();
        x[ix.v_t()] = 0.1;
        let u: Vec<f64> = (0..9).map(|k| 0.2 * pseudo(k + 50, 3)).collect();
        let w: Vec<f64> = (0..9).map(|k| 0.1 * pseudo(k + 80, 3)).collect();
        let lin = LinearDisturbance {
            k_v: 1.2,
            k_x: 0.5,
            k_a: 0.1,
        };
        let mut d = vec![0.0; 9];
        let mut s = ModelScratch::new(10);
        let steps = (t_end / dt).round() as usize;
        for _ in 0..steps {
            m.rk4_step(&mut x, &u, &w, lin, dt, &mut d, &mut s);
        }
        x
    }

    #[test]
    fn rk4_is_fourth_order() {
        let t_end = 2.0;
        let a = smooth_run(0.05, t_end);
        let b = smooth_run(0.025, t_end);
        let c = smooth_run(0.0125, t_end);
        let diff = |p: &[f64], q: &[f64]| {
            p.iter()
                .zip(q)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
        };
        let ratio = diff(&a, &b) / diff(&b, &c);
        // classical RK4: halving dt divides the error by 2^4 = 16
        assert!((14.0..18.5).contains(&ratio), "ratio {ratio}");
    }

    #[test]
    fn disturbance_is_reported_at_step_start() {
        let m = table4();
        let ix = m.index();
        let mut x: Vec<f64> = (0..ix.len()).map(|k| 0.05 * pseudo(k, 9)).collect();
        let u = vec![0.1; 9];
        let w = vec![0.3; 9];
        let lin = LinearDisturbance {
            k_v: 1.2,
            k_x: 0.5,
            k_a: 0.1,
        };
        let mut s = ModelScratch::new(10);
        let (mut dx, mut d0, mut d) = (vec![0.0; ix.len()], vec![0.0; 9], vec![0.0; 9]);
        m.rhs(&x, &u, &w, lin, &mut dx, &mut d0, &mut s);
        // `rhs` is the unfused arithmetic, the `portable` path's
        let mut xp = x.clone();
        crate::plant::dispatch::with_path(crate::plant::dispatch::SimdPath::Portable, || {
            m.rk4_step(&mut xp, &u, &w, lin, 0.01, &mut d, &mut s);
        });
        assert_eq!(d, d0);
        // the FMA paths round the products once: the same to rounding
        m.rk4_step(&mut x, &u, &w, lin, 0.01, &mut d, &mut s);
        for (a, b) in d.iter().zip(&d0) {
            assert!((a - b).abs() <= 1e-15, "{a} vs {b}");
        }
        // and it satisfies d = w + k_v v + k_x phi + k_a v_phi'
        let x0: Vec<f64> = (0..ix.len()).map(|k| 0.05 * pseudo(k, 9)).collect();
        for j in 0..9 {
            let want =
                0.3 + 1.2 * x0[ix.v_phi().start + j] + 0.5 * x0[j] + 0.1 * dx[ix.v_phi().start + j];
            assert!((d0[j] - want).abs() < 1e-14);
        }
    }

    /// Computed-torque tracking of the plain Eq. 2 gait, Table 4 values.
    fn swim(t_end: f64) -> (Model, Vec<f64>, f64, f64, f64) {
        let m = table4();
        let ix = m.index();
        let n = ix.n;
        let mut x = vec![0.0; ix.len()];
        m.initial_state(&mut x, -0.5, 0.3, 0.0, 0.0, 0.0);
        let (alpha, omega, beta) = (0.06, FRAC_PI_2, FRAC_PI_3);
        let (kp, kd) = (100.0, 20.0);
        let dt = 0.01;
        let mut s = ModelScratch::new(10);
        let (mut acc, mut u, w, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut drift = vec![0.0; n];
        let steps = (t_end / dt).round() as usize;
        let (mut vt_sum, mut theta_sum, mut track_err) = (0.0, 0.0, 0.0f64);
        for k in 0..steps {
            let t = k as f64 * dt;
            m.joint_drift(&x, &mut drift);
            for j in 0..n {
                let ph = omega * t + j as f64 * beta;
                let (pd, pdd, pddd) = (
                    alpha * ph.sin(),
                    alpha * omega * ph.cos(),
                    -alpha * omega * omega * ph.sin(),
                );
                let e = pd - x[j];
                let ed = pdd - x[ix.v_phi().start + j];
                if t > 10.0 {
                    track_err = track_err.max(e.abs());
                }
                acc[j] = pddd + kp * e + kd * ed - drift[j];
            }
            m.torque_for_accel(&acc, &mut u);
            m.rk4_step(
                &mut x,
                &u,
                &w,
                LinearDisturbance::default(),
                dt,
                &mut d,
                &mut s,
            );
            if t >= t_end / 2.0 {
                vt_sum += x[ix.v_t()];
                theta_sum += x[ix.theta()];
            }
        }
        let half = (steps - steps / 2) as f64;
        (m, x, vt_sum / half, theta_sum / half, track_err)
    }

    #[test]
    fn gait_swims_head_first() {
        let (m, x, mean_vt, mean_theta, err) = swim(20.0);
        let ix = m.index();
        assert!(err < 1e-3, "tracking error {err}");
        // 0.076 m/s with these values; the reversed wave (beta -> -beta) gives -0.076
        assert!(mean_vt > 0.05, "mean v_t {mean_vt}");
        // moved toward its (mean) heading
        let (dxp, dyp) = (x[ix.px()] + 0.5, x[ix.py()] - 0.3);
        let along = dxp * mean_theta.cos() + dyp * mean_theta.sin();
        assert!(along > 1.0, "displacement along heading {along}");
        assert!(along > 3.0 * (-dxp * mean_theta.sin() + dyp * mean_theta.cos()).abs());
        // the head link is in front
        let mut s = ModelScratch::new(10);
        let (mut xs, mut ys) = (vec![0.0; 10], vec![0.0; 10]);
        m.link_positions(&x, &mut xs, &mut ys, &mut s);
        let th = x[ix.theta()];
        let head = (xs[9] - x[ix.px()]) * th.cos() + (ys[9] - x[ix.py()]) * th.sin();
        assert!(head > 1.0, "head offset along heading {head}");
        assert!(m.validity_ratio(&x) < 1.0);
        assert_eq!(m.check_divergence(&x, &DivergenceParams::default()), None);
    }

    #[test]
    fn divergence_flags() {
        let m = table4();
        let ix = m.index();
        let lim = DivergenceParams::default();
        let x = vec![0.0; ix.len()];
        assert_eq!(m.check_divergence(&x, &lim), None);
        let cases: [(usize, f64, &str); 7] = [
            (ix.px(), f64::NAN, "non-finite"),
            (ix.v_t(), f64::INFINITY, "non-finite"),
            (ix.v_n(), 6.0, "speed"),
            (3, 1.6, "joint angle"),
            (ix.v_phi().start + 2, -101.0, "joint rate"),
            (ix.v_theta(), 101.0, "joint rate"),
            (ix.py(), -2e4, "position"),
        ];
        for (i, v, want) in cases {
            let mut y = x.clone();
            y[i] = v;
            let r = m.check_divergence(&y, &lim).expect("flagged");
            assert!(r.contains(want), "{r} vs {want}");
        }
    }

    #[test]
    fn current_enters_kinematics() {
        let m = Model::new(
            RobotParams::default(),
            CurrentParams {
                u_x: 0.3,
                u_y: -0.1,
            },
        );
        let ix = m.index();
        let mut x = vec![0.0; ix.len()];
        x[ix.theta()] = 1.0;
        let (u, w, mut d) = (vec![0.0; 9], vec![0.0; 9], vec![0.0; 9]);
        let mut dx = vec![0.0; ix.len()];
        let mut s = ModelScratch::new(10);
        m.rhs(
            &x,
            &u,
            &w,
            LinearDisturbance::default(),
            &mut dx,
            &mut d,
            &mut s,
        );
        assert_eq!(dx[ix.px()], 0.3);
        assert_eq!(dx[ix.py()], -0.1);
        assert!(dx[ix.v_phi()].iter().all(|&v| v == 0.0));
        assert_eq!((dx[ix.v_t()], dx[ix.v_n()]), (0.0, 0.0));
        // initial_state converts an inertial velocity into water-relative body velocities
        m.initial_state(&mut x, 0.0, 0.0, 0.3, -0.1, 1.0);
        assert!(x[ix.v_t()].abs() < 1e-15 && x[ix.v_n()].abs() < 1e-15);
        m.initial_state(
            &mut x,
            0.0,
            0.0,
            0.3 + 1.0f64.cos(),
            -0.1 + 1.0f64.sin(),
            1.0,
        );
        assert!((x[ix.v_t()] - 1.0).abs() < 1e-15 && x[ix.v_n()].abs() < 1e-15);
    }

    #[test]
    fn state_index_layout() {
        let ix = StateIndex { n: 9 };
        assert_eq!(ix.len(), 2 * 10 + 4);
        assert_eq!(ix.phi(), 0..9);
        assert_eq!((ix.theta(), ix.px(), ix.py()), (9, 10, 11));
        assert_eq!(ix.v_phi(), 12..21);
        assert_eq!((ix.v_theta(), ix.v_t(), ix.v_n()), (21, 22, 23));
    }

    #[test]
    fn torque_for_accel_inverts_input_map() {
        let m = table4();
        let a: Vec<f64> = (0..9).map(|k| pseudo(k, 1)).collect();
        let mut u = vec![0.0; 9];
        m.torque_for_accel(&a, &mut u);
        let mut back = vec![0.0; 9];
        ddt_mul(&u, &mut back);
        for j in 0..9 {
            assert!((back[j] / m.params.m - a[j]).abs() < 1e-12);
        }
    }

    #[test]
    fn validate_params() {
        assert!(RobotParams::default().validate("robot").is_ok());
        assert!(CurrentParams::default().validate("current").is_ok());
        assert!(DivergenceParams::default().validate("divergence").is_ok());
        let e = RobotParams {
            n_links: 1,
            ..RobotParams::default()
        }
        .validate("robot")
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("robot.n_links:") && e.contains("[2, 64]"),
            "{e}"
        );
        assert!(RobotParams {
            n_links: 65,
            ..RobotParams::default()
        }
        .validate("r")
        .is_err());
        let e = RobotParams {
            c_n: 0.4,
            ..RobotParams::default()
        }
        .validate("robot")
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("robot.c_n:"), "{e}");
        assert!(RobotParams {
            l: 0.0,
            ..RobotParams::default()
        }
        .validate("r")
        .is_err());
        assert!(RobotParams {
            m: f64::NAN,
            ..RobotParams::default()
        }
        .validate("r")
        .is_err());
        let e = CurrentParams { u_x: 1.8, u_y: 1.8 }
            .validate("current")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("current.u_x:"), "{e}");
        assert!(CurrentParams {
            u_x: 0.0,
            u_y: -2.5
        }
        .validate("c")
        .is_err());
        let e = DivergenceParams {
            max_speed: 0.0,
            ..DivergenceParams::default()
        }
        .validate("divergence")
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("divergence.max_speed:"), "{e}");
        let p: RobotParams = serde_json::from_str(r#"{"n_links": 6}"#).unwrap();
        assert_eq!((p.n_links, p.l), (6, 0.14));
        assert!(serde_json::from_str::<RobotParams>(r#"{"N": 6}"#).is_err());
        let dp = DivergenceParams::default();
        assert_eq!(dp.max_joint_angle, FRAC_PI_2);
    }
}
