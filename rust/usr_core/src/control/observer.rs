//! Extended state observers for the joint dynamics (Eq. 17-21).
//!
//! With `z_1 = phi`, `z_2 = phi'` and the lumped disturbance `z_3 = d` the joint dynamics (17) are
//! `z_1' = z_2`, `z_2' = -(c_n/m) z_2 + (c_p/m) v_t (A D^T) z_1 + (1/m)(D D^T) u + z_3`,
//! `z_3' = l(t)` (unknown, `|l| <= L`), measured output `y = z_1` (joint encoders only).
//!
//! Three kinds ([`ObserverKind`]):
//! - `fixed_time`: the paper's FTESO (19)-(20). Per joint, with `e_1 = zhat_1 - y`,
//!   `zhat_1' = zhat_2 - psi_1(e_1)`,
//!   `zhat_2' = zhat_3 - (c_n/m) zhat_2 + (c_p/m) v_t (A D^T) zhat_1 + (1/m)(D D^T) u - psi_2(e_1)`,
//!   `zhat_3' = -eta sign(e_1) - psi_3(e_1)`, where
//!   `psi_i(e) = xi_1(e) sig^(k_1)( l_(1,i) sig^(eps_(1,i))(e) + l_(2,i) sig^(lam_(1,i))(e) )` is
//!   Lemma 4's right-hand side (15) with per-channel gains, i.e. exactly
//!   [`FtGains::apply`] with `a = a_1, b = b_1, c = c_1, l_1 = l_1[i], l_2 = l_2[i], p = p[i],
//!   q = q[i], k = k_1`.
//! - `linear`: the conventional ESO (18) with bandwidth gains `3 w_o, 3 w_o^2, w_o^3` (the
//!   reference controllers' observer and the paper's comparison).
//! - `none`: pass-through; the caller copies the true state and disturbance in with
//!   [`Observer::set_truth`] (ablations).
//!
//! [`analyse`] is the setup-time analysis of Appendix A.2 (A.7)-(A.18): the matrices `H_1`, `H_2`,
//! their Lyapunov solutions and the settling-time estimate (21) (reconstruction, see its docs).
//! Default gains and their justification: docs/model.md (observer section).
//!
//! The module holds the ESO dynamics (parameters, [`Observer`], its RK4 or Heun step); the
//! submodules hold the `psi` kernels of (20) (`psi`: portable and AVX2, four values at a
//! time), the pack of four observers stepped at once (`lanes`, [`crate::sim::lockstep`]) and
//! the offline analysis (A.7)-(A.18) (`analysis`, [`analyse`]).

use crate::control::fixed_time::{sign, FtGains, LamInRule};
use crate::error::{check_nonneg, check_positive, config_err, Error, Result};
use crate::plant::fastmath::Scalar;
use crate::plant::linalg::{adt_mul, ddt_mul};
use crate::plant::simd::all_finite;
#[cfg(x86_simd)]
use crate::plant::{
    dispatch,
    fastmath::{self, Avx2},
};
use serde::{Deserialize, Serialize};

mod analysis;
mod lanes;
mod psi;
pub use analysis::{analyse, h_matrix, lyapunov, ObserverAnalysis};
pub(crate) use lanes::{ObserverPack, PsiLanes};
use psi::{homogeneous, LamShortcut, Psi4Consts, PsiKernel};
#[cfg(test)]
use {analysis::max_real_eig, nalgebra::Matrix3};

/// Which observer estimates `phi`, `phi'` and `d` (config key `observer.kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObserverKind {
    /// The paper's fixed-time ESO (19)-(20) (default).
    #[default]
    FixedTime,
    /// Linear ESO (18) with bandwidth gains `3 w_o, 3 w_o^2, w_o^3`.
    Linear,
    /// No observer: the estimates are the true values (set with [`Observer::set_truth`]).
    None,
}

/// How the observer's ODE (18)/(19) is integrated over one step (config key
/// `observer.integrator`). The plant keeps its own RK4 either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObserverIntegrator {
    /// Classical RK4: four right-hand sides per step (default).
    #[default]
    Rk4,
    /// Heun's method (explicit trapezoidal rule, second order): `k_1 = f(x)`,
    /// `k_2 = f(x + dt k_1)`, `x += dt (k_1 + k_2) / 2`. Two right-hand sides (and two `psi`
    /// evaluations) per step instead of four; its difference from RK4 is measured in
    /// docs/config.md.
    Heun,
}

/// Design bandwidth (rad/s) behind the default fixed-time gains: `l_(1,i) = l_(2,i) =
/// (3 w, 3 w^2, w^3)` with `w = 30`, the same as the default linear ESO bandwidth `omega_o`.
pub const DEFAULT_DESIGN_BANDWIDTH: f64 = 30.0;

/// Parameters of the observer (config section `observer`).
///
/// Units: the estimation error `e_1` is in rad; channel `i` of `psi` has units of
/// `rad/s^i` (`psi_1` rad/s, `psi_2` rad/s^2, `psi_3` rad/s^3), so `l_(j,i)` carry
/// `rad^(1 - exponent)/s^i`; with the default `k_1 = 1` and `e_1` near 1 rad they act like the
/// linear gains `3 w, 3 w^2, w^3` (1/s, 1/s^2, 1/s^3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObserverParams {
    /// Which observer runs. Default `fixed_time`.
    pub kind: ObserverKind,
    /// `a_1 >= 1` (dimensionless): asymptotic value of `xi_1` (20). Default 1.5.
    pub a_1: f64,
    /// `b_1 > 0` (1/rad^c_1): decay rate of `xi_1` (20). Default 1.
    pub b_1: f64,
    /// `c_1 > 0` (dimensionless): exponent of `|e_1|` in `xi_1` for `|e_1| >= 1` (20). Default 1.
    pub c_1: f64,
    /// `k_1 > 0` (dimensionless): outer exponent of `psi_i` (20). Default 1 (then the gains enter
    /// `psi_i` linearly, as in the matrices `H_1`, `H_2` of (A.7), (A.11)).
    pub k_1: f64,
    /// `l_(1,i) > 0`, i = 1, 2, 3: gains of the `sig^eps` terms (the matrix `H_1`, (A.7)).
    /// Default `(3 w, 3 w^2, w^3)` with `w = 30 rad/s`: `[90, 2700, 27000]`.
    pub l_1: [f64; 3],
    /// `l_(2,i) > 0`: gains of the `sig^lam` terms (the matrix `H_2`, (A.11)). Default as `l_1`.
    pub l_2: [f64; 3],
    /// `p_(1,i) > 0` with `p_(1,i) k_1 > 1` (dimensionless): exponents for `|e_1| >= 1`.
    /// Default `[1.1, 1.2, 1.3]` (homogeneous weights `i beta - (i - 1)`, `beta = 1.1`).
    pub p: [f64; 3],
    /// `q_(1,i) > 0` with `q_(1,i) k_1 < 1` (dimensionless): exponents for `|e_1| < 1`.
    /// Default `[0.95, 0.9, 0.85]` (homogeneous weights `i alpha - (i - 1)`, `alpha = 0.95`).
    pub q: [f64; 3],
    /// Reading of the inner exponent `lam_(1,i)` (reconstruction, see [`LamInRule`]).
    /// Default `5q-2/k`, giving `lam = [2.75, 2.5, 2.25]` with the default `q`, `k_1`.
    pub lam_in_rule: LamInRule,
    /// `lam_(1,i)` (dimensionless), used only when `lam_in_rule = "explicit"`. Default `[1, 1, 1]`.
    pub lam_in: [f64; 3],
    /// `eta >= 0` (rad/s^3): gain of the `-eta sign(e_1)` term in `zhat_3'` (19). It is a switching
    /// term: it makes `zhat_3` chatter (about 1.5e-2 rad/s^2 at `eta = 1`, 2e-5 at 0.1 with the
    /// default gains, dt = 1 ms), so it is kept small; (21) needs `eta > l_bound`. Default 0.1.
    pub eta: f64,
    /// `w_o > 0` (rad/s): bandwidth of the linear ESO (gains `3 w_o, 3 w_o^2, w_o^3`). Default 30.
    pub omega_o: f64,
    /// `chi > 0` (rad/s^2): radius of the region that `e_3` reaches in the last phase of (21)
    /// (A.17). Default 0.01.
    pub chi: f64,
    /// `L >= 0` (rad/s^3): assumed bound on `|l(t)| = |d'(t)|` in (18), used only by the bound
    /// (21). Default 0.05: the deterministic part of Table 2's external disturbance has
    /// `|d'| <= 0.0028`; the state disturbance `2 phi'` (`|d'| = 2 |phi''| ~ 0.3` for the gait of
    /// Table 4) exceeds it, and with `L >= eta` the bound (21) is infinite.
    pub l_bound: f64,
    /// `Gamma / lambda_min(Q_2)` in `(0, 1)` (dimensionless): the share of the decay rate of `V_2`
    /// left after the disturbance term (the paper requires `Gamma < lambda_min(Q_2)`). Default 0.5.
    pub gamma_factor: f64,
    /// The integrator of the observer's ODE over one step ([`ObserverIntegrator`]). Default
    /// `rk4`.
    pub integrator: ObserverIntegrator,
}

impl Default for ObserverParams {
    /// The paper gives no observer gains (Table 4 only starts the estimates at 0); these are
    /// chosen so that every constraint of (20) and (A.7)/(A.11) holds and RK4 at dt = 1 ms is
    /// stable and accurate (docs/model.md, observer section).
    fn default() -> Self {
        let w = DEFAULT_DESIGN_BANDWIDTH;
        let bw = [3.0 * w, 3.0 * w * w, w * w * w];
        Self {
            kind: ObserverKind::FixedTime,
            a_1: 1.5,
            b_1: 1.0,
            c_1: 1.0,
            k_1: 1.0,
            l_1: bw,
            l_2: bw,
            p: [1.1, 1.2, 1.3],
            q: [0.95, 0.9, 0.85],
            lam_in_rule: LamInRule::FiveQMinusTwoOverK,
            lam_in: [1.0; 3],
            eta: 0.1,
            omega_o: w,
            chi: 0.01,
            l_bound: 0.05,
            gamma_factor: 0.5,
            integrator: ObserverIntegrator::Rk4,
        }
    }
}

fn field(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

impl ObserverParams {
    /// The Lemma 4 gains (15) of channel `i` (0-based: 0, 1, 2 for `psi_1`, `psi_2`, `psi_3`).
    pub fn channel(&self, i: usize) -> FtGains {
        FtGains {
            a: self.a_1,
            b: self.b_1,
            c: self.c_1,
            l_1: self.l_1[i],
            l_2: self.l_2[i],
            p: self.p[i],
            q: self.q[i],
            k: self.k_1,
            lam_in_rule: self.lam_in_rule,
            lam_in: self.lam_in[i],
        }
    }

    /// Check every constraint; errors name the offending key (`prefix.l_1[2]`, `prefix.a_1`, ...).
    ///
    /// - per channel, the fixed-time constraints of (20) via [`FtGains::validate`]
    ///   (`a_1 >= 1`, `b_1, c_1, k_1, l_(j,i), p_i, q_i > 0`, `q_i k_1 < 1`, `p_i k_1 > 1`,
    ///   `lam_(1,i) > 0`);
    /// - `H_1`, `H_2` of (A.7), (A.11) Hurwitz for every `xi` in `[1, a_1]`: the characteristic
    ///   polynomial of `H_j(xi)` is `s^3 + xi g_1 s^2 + xi g_2 s + xi g_3` with
    ///   `g_i = l_(j,i)^k_1`; by Routh-Hurwitz (gains positive) it is Hurwitz iff
    ///   `xi g_1 g_2 > g_3`, hardest at `xi = 1`: `l_(j,1) l_(j,2) > l_(j,3)`;
    /// - `eta >= 0`, `omega_o > 0`, `chi > 0`, `l_bound >= 0`, `0 < gamma_factor < 1`.
    ///
    /// All fields are checked whatever `kind` is, so switching kinds never exposes an invalid set.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        for i in 0..3 {
            if let Err(Error::Config {
                field: f,
                message: m,
            }) = self.channel(i).validate("")
            {
                let name = match f.as_str() {
                    "a" => "a_1".to_string(),
                    "b" => "b_1".to_string(),
                    "c" => "c_1".to_string(),
                    "k" => "k_1".to_string(),
                    "lam_in" if self.lam_in_rule == LamInRule::Explicit => format!("lam_in[{i}]"),
                    "lam_in" => format!("q[{i}]"),
                    other => format!("{other}[{i}]"),
                };
                return Err(config_err(
                    field(prefix, &name),
                    format!("channel psi_{} (index {i}): {m}", i + 1),
                ));
            }
        }
        for (name, l) in [("l_1", &self.l_1), ("l_2", &self.l_2)] {
            let g = l.map(|x| x.powf(self.k_1));
            if g[0] * g[1] <= g[2] {
                let h = if name == "l_1" {
                    "H_1 (A.7)"
                } else {
                    "H_2 (A.11)"
                };
                return Err(config_err(
                    field(prefix, name),
                    format!(
                        "{h} is not Hurwitz for xi = 1 (xi ranges over [1, a_1]): need \
                         {name}[0]^k_1 * {name}[1]^k_1 > {name}[2]^k_1, got {} * {} <= {} \
                         ({name} = {l:?}, k_1 = {})",
                        g[0], g[1], g[2], self.k_1
                    ),
                ));
            }
        }
        check_nonneg(&field(prefix, "eta"), self.eta)?;
        check_positive(&field(prefix, "omega_o"), self.omega_o)?;
        check_positive(&field(prefix, "chi"), self.chi)?;
        check_nonneg(&field(prefix, "l_bound"), self.l_bound)?;
        if !(self.gamma_factor.is_finite() && self.gamma_factor > 0.0 && self.gamma_factor < 1.0) {
            return Err(config_err(
                field(prefix, "gamma_factor"),
                format!(
                    "must be a finite number in the open interval (0, 1), got {}",
                    self.gamma_factor
                ),
            ));
        }
        Ok(())
    }
}

/// Constants of the joint dynamics the observer uses (17):
/// `z_2' = -(c_n/m) z_2 + (c_p/m) v_t (A D^T) z_1 + (1/m)(D D^T) u + d`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointModel {
    /// `c_n / m` (1/s).
    pub c_n_over_m: f64,
    /// `c_p / m` (1/(m s)), `c_p = (c_n - c_t) / (2 l)`.
    pub c_p_over_m: f64,
    /// `1 / m` (1/kg; torques in N·m act as rad/s^2 per unit of the model's inertia).
    pub inv_m: f64,
}

impl JointModel {
    /// From the link mass `m` (kg), half link length `l` (m) and drag coefficients `c_t`, `c_n`.
    pub fn from_physical(m: f64, l: f64, c_t: f64, c_n: f64) -> Self {
        let c_p = (c_n - c_t) / (2.0 * l);
        Self {
            c_n_over_m: c_n / m,
            c_p_over_m: c_p / m,
            inv_m: 1.0 / m,
        }
    }
}

/// Precomputed per-channel constants of `psi_i` (20) (same values as [`FtGains`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Channel {
    l_1: f64,
    l_2: f64,
    /// `(l_1 + l_2)^k`
    outer_gain: f64,
    /// `p k`
    pk: f64,
    q: f64,
    lam: f64,
}

/// The observer for one robot's `n` joints. Allocates at construction only.
#[derive(Clone, Debug)]
pub struct Observer {
    kind: ObserverKind,
    n: usize,
    model: JointModel,
    /// Shared `xi_1` shape (channel 0's gains; `a_1, b_1, c_1` are common to all channels).
    xi: FtGains,
    k_1: f64,
    channels: [Channel; 3],
    eta: f64,
    /// Linear gains `(3 w_o, 3 w_o^2, w_o^3)`.
    lin: [f64; 3],
    /// RK4 or Heun over one step.
    pub(crate) integrator: ObserverIntegrator,
    /// Stacked estimates `[zhat_1 | zhat_2 | zhat_3]`, each of length `n`.
    x: Vec<f64>,
    /// RK4 stage derivatives and the stage state (each `3 n`).
    k: [Vec<f64>; 4],
    stage: Vec<f64>,
    /// `(1/m)(D D^T) u`, held over a step.
    bu: Vec<f64>,
    /// Scratch for `(A D^T) zhat_1`.
    adt: Vec<f64>,
    /// The inter-sample output prediction `w` of [`Observer::step_output_predictor`] (rad):
    /// `w(t_k) = y(t_k)` at an event, `w' = zhat_2` in between.
    y_pred: Vec<f64>,
    /// Scratch: `zhat_2` at the start of a predictor step.
    z2_prev: Vec<f64>,
    /// Set when a step's update was not finite (the estimates then keep their last finite
    /// values); cleared by [`Observer::set_state`] / [`Observer::reset`].
    overflowed: bool,
    /// Evaluate `psi` (20) with the vectorised [`crate::plant::fastmath`] functions (true) or with
    /// libm `powf`/`exp` (false, the straightforward reference path).
    fast_math: bool,
    /// The constants of the `psi` kernels, made from `xi` and `channels` at construction.
    consts: Psi4Consts,
}

/// Inputs held over one step.
#[derive(Clone, Copy)]
struct Held<'a> {
    y: &'a [f64],
    bu: &'a [f64],
    v_t: f64,
    correct: bool,
}

/// The buffers of one step of [`Observer::rk4_stages`]: the stage slopes, the stage point (then
/// the update) and the `A D^T` product.
struct StageBufs<'a> {
    k: [&'a mut [f64]; 4],
    stage: &'a mut [f64],
    adt: &'a mut [f64],
}

/// [`Observer::rk4_stages`] with kernel `$kernel`, compiled with `$features`.
macro_rules! rk4_stages_build {
    ($(#[$doc:meta])* $name:ident, $features:literal, $kernel:ty) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// The CPU must support the features named in the `target_feature` attribute.
        #[cfg(x86_simd)]
        #[target_feature(enable = $features)]
        unsafe fn $name(&self, held: &Held, dt: f64, bufs: StageBufs) -> bool {
            self.rk4_stages::<$kernel>(held, dt, bufs)
        }
    };
}

impl Observer {
    /// An observer for `n` joints with the given parameters (validated) and model constants.
    pub fn new(n: usize, params: &ObserverParams, model: JointModel) -> Result<Observer> {
        params.validate("observer")?;
        if n == 0 {
            return Err(Error::Invalid("observer needs at least one joint".into()));
        }
        let channels = [0, 1, 2].map(|i| {
            let g = params.channel(i);
            Channel {
                l_1: g.l_1,
                l_2: g.l_2,
                outer_gain: (g.l_1 + g.l_2).powf(g.k),
                pk: g.p * g.k,
                q: g.q,
                lam: g.lam_in(),
            }
        });
        let w = params.omega_o;
        let xi = params.channel(0);
        Ok(Observer {
            consts: Self::make_psi_consts(&xi, &channels),
            kind: params.kind,
            n,
            model,
            xi,
            k_1: params.k_1,
            channels,
            eta: params.eta,
            lin: [3.0 * w, 3.0 * w * w, w * w * w],
            integrator: params.integrator,
            x: vec![0.0; 3 * n],
            k: [
                vec![0.0; 3 * n],
                vec![0.0; 3 * n],
                vec![0.0; 3 * n],
                vec![0.0; 3 * n],
            ],
            stage: vec![0.0; 3 * n],
            bu: vec![0.0; n],
            adt: vec![0.0; n],
            y_pred: vec![0.0; n],
            z2_prev: vec![0.0; n],
            overflowed: false,
            fast_math: true,
        })
    }

    /// Choose the vectorised `psi` (default) or the libm reference path (see
    /// [`crate::plant::fastmath`]).
    #[must_use]
    pub fn with_fast_math(mut self, on: bool) -> Self {
        self.fast_math = on;
        self
    }

    /// Which observer this is.
    pub fn kind(&self) -> ObserverKind {
        self.kind
    }

    /// Number of joints.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Set the estimates to `phi` (rad), `v_phi` (rad/s), `d` (rad/s^2). Table 4 starts all
    /// estimates at 0 (the caller passes zeros); for kind `none` these are the truth.
    /// The output prediction of [`Observer::step_output_predictor`] is set to 0 (the first
    /// check of the trigger after a reset is an event, which sets it to the measurement).
    pub fn reset(&mut self, phi: &[f64], v_phi: &[f64], d: &[f64]) {
        self.set_state(phi, v_phi, d);
        self.y_pred.fill(0.0);
    }

    /// For kind `none`: copy the true `phi`, `v_phi`, `d` in as the estimates (any kind accepts it).
    pub fn set_truth(&mut self, phi: &[f64], v_phi: &[f64], d: &[f64]) {
        self.set_state(phi, v_phi, d);
    }

    /// Overwrite the estimates (state save/restore).
    pub fn set_state(&mut self, z1: &[f64], z2: &[f64], z3: &[f64]) {
        let n = self.n;
        assert!(z1.len() == n && z2.len() == n && z3.len() == n);
        self.x[..n].copy_from_slice(z1);
        self.x[n..2 * n].copy_from_slice(z2);
        self.x[2 * n..].copy_from_slice(z3);
        self.overflowed = false;
    }

    /// False once a step's update overflowed to a non-finite value; the estimates then keep
    /// their last finite values (the robot flags itself as diverged).
    pub fn is_finite(&self) -> bool {
        !self.overflowed
    }

    /// The inter-sample output prediction `w` (rad) of [`Observer::step_output_predictor`].
    pub fn y_pred(&self) -> &[f64] {
        &self.y_pred
    }

    /// Overwrite the output prediction `w` (state save/restore; `reset` of the robot sets 0).
    pub fn set_y_pred(&mut self, w: &[f64]) {
        self.y_pred.copy_from_slice(w);
    }

    /// `zhat_1`, `zhat_2` and `zhat_3` one after the other (rad, rad/s, rad/s^2).
    pub(crate) fn estimates(&self) -> &[f64] {
        &self.x
    }

    /// `zhat_1`, the joint-angle estimate (rad).
    pub fn zhat_1(&self) -> &[f64] {
        &self.x[..self.n]
    }

    /// `zhat_2`, the joint-velocity estimate (rad/s).
    pub fn zhat_2(&self) -> &[f64] {
        &self.x[self.n..2 * self.n]
    }

    /// `zhat_3`, the lumped-disturbance estimate (rad/s^2).
    pub fn zhat_3(&self) -> &[f64] {
        &self.x[2 * self.n..]
    }

    /// `(psi_1, psi_2, psi_3)(e)` of (20); equal to `FtGains::apply` of each channel (tested).
    #[inline]
    fn psi(&self, e: f64) -> [f64; 3] {
        if e == 0.0 {
            return [0.0; 3];
        }
        let r = e.abs();
        let (xi, _) = self.xi.xi(r);
        let k = self.k_1;
        self.channels.map(|c| {
            let mag = if r >= 1.0 {
                xi * c.outer_gain * r.powf(c.pk)
            } else {
                let inner = c.l_1 * r.powf(c.q) + c.l_2 * r.powf(c.lam);
                // pow(x, 1) == x exactly: skipping it changes no bit
                xi * if k == 1.0 { inner } else { inner.powf(k) }
            };
            mag.copysign(e)
        })
    }

    /// The constants of the 4-lane `psi` kernel (fast path, `k_1 = 1`).
    #[inline(always)]
    fn psi_consts(&self) -> Psi4Consts {
        self.consts
    }

    /// [`Observer::psi_consts`] of the `xi_1` shape `xi` and the channels `ch`.
    fn make_psi_consts(xi: &FtGains, ch: &[Channel; 3]) -> Psi4Consts {
        let chain = homogeneous(ch);
        let lam = match xi.lam_in_rule {
            LamInRule::FiveQMinusTwoOverK => LamShortcut::FiveQMinusTwo,
            LamInRule::Q => LamShortcut::Same,
            _ => LamShortcut::None,
        };
        Psi4Consts {
            xi_c1: xi.c == 1.0,
            xa: xi.a,
            xb: xi.b,
            xc: xi.c,
            channels: *ch,
            chain,
            lam,
            inner_fast: psi::inner_fast(xi.a, xi.b, ch, chain, lam),
        }
    }

    /// Right-hand side of (19) (or (18) for `linear`) at the stacked estimate `x`, into `out`.
    #[inline(always)]
    fn rhs<M: PsiKernel>(&self, x: &[f64], h: &Held, out: &mut [f64], adt: &mut [f64]) {
        let n = self.n;
        let (z1, rest) = x.split_at(n);
        let (z2, z3) = rest.split_at(n);
        adt_mul(z1, adt);
        let m = self.model;
        let cp_vt = m.c_p_over_m * h.v_t;
        let (o1, rest) = out.split_at_mut(n);
        let (o2, o3) = rest.split_at_mut(n);
        let fast = self.fast_math && self.k_1 == 1.0;
        if h.correct && self.kind == ObserverKind::FixedTime && fast {
            // blocks of 4 joints through the 4-lane kernel `M`; padding lanes carry the block's
            // first error and are not stored (the kernels are lane-wise, so a padding lane
            // changes no other lane's bits, and a copy of a real error keeps the block on the
            // fused kernel's inner shortcut wherever the real errors are, where an error of 0
            // would send the whole block through the general branch)
            let y = &h.y[..n];
            let consts = &self.consts;
            // the psi values into the outputs first, two blocks per kernel call where there
            // are two (independent chains overlap); then one loop over the joints, which the
            // compiler vectorises
            let mut base = 0;
            while base < n {
                let end = n.min(base + 8);
                let mut e = [[z1[base] - y[base]; 4]; 2];
                for (l, ej) in (base..end).enumerate() {
                    e[l / 4][l % 4] = z1[ej] - y[ej];
                }
                let ps = if n - base > 4 {
                    M::psi4x2(e[0], e[1], consts)
                } else {
                    [M::psi4(e[0], consts), [[0.0; 4]; 3]]
                };
                for (l, j) in (base..end).enumerate() {
                    let p = &ps[l / 4];
                    o1[j] = p[0][l % 4];
                    o2[j] = p[1][l % 4];
                    o3[j] = p[2][l % 4];
                }
                base = end;
            }
            let (z1, z2, z3, bu, adt) = (&z1[..n], &z2[..n], &z3[..n], &h.bu[..n], &adt[..n]);
            let (o1, o2, o3) = (&mut o1[..n], &mut o2[..n], &mut o3[..n]);
            let neg_cn = -m.c_n_over_m;
            for j in 0..n {
                let model = neg_cn * z2[j] + cp_vt * adt[j] + bu[j];
                o1[j] = z2[j] - o1[j];
                o2[j] = z3[j] + model - o2[j];
                o3[j] = -(o3[j] + self.eta * sign(z1[j] - y[j]));
            }
            return;
        }
        for j in 0..n {
            let model = -m.c_n_over_m * z2[j] + cp_vt * adt[j] + h.bu[j];
            let (c1, c2, c3) = if h.correct {
                let e = z1[j] - h.y[j];
                match self.kind {
                    ObserverKind::FixedTime => {
                        let [p1, p2, p3] = self.psi(e);
                        (p1, p2, p3 + self.eta * sign(e))
                    }
                    ObserverKind::Linear => (self.lin[0] * e, self.lin[1] * e, self.lin[2] * e),
                    ObserverKind::None => (0.0, 0.0, 0.0),
                }
            } else {
                (0.0, 0.0, 0.0)
            };
            o1[j] = z2[j] - c1;
            o2[j] = z3[j] + model - c2;
            o3[j] = -c3;
        }
    }

    /// Advance the estimates over one step `dt` (s) by classical RK4 with `y` (the measured joint
    /// angles as last transmitted by the sensor, rad), `u` (held joint torques, N·m) and `v_t`
    /// (m/s) held over the step. `correct = false` integrates the prediction only (no `psi` terms,
    /// no `eta sign` term: `zhat_1' = zhat_2`, `zhat_2' = zhat_3 + model`, `zhat_3' = 0`); the
    /// robot always corrects (`trigger.observer_update = "zoh"` with `y = y(t_k)`, or
    /// [`Observer::step_output_predictor`]). For kind `none` this does nothing (the caller
    /// sets the truth with [`Observer::set_truth`]). No allocation.
    pub fn step(&mut self, y: &[f64], u: &[f64], v_t: f64, dt: f64, correct: bool) {
        if self.kind == ObserverKind::None {
            return;
        }
        let n = self.n;
        assert!(y.len() == n && u.len() == n);
        // Take the buffers out so that `rhs(&self, ..)` can borrow self immutably.
        let mut k = std::mem::take(&mut self.k);
        let mut stage = std::mem::take(&mut self.stage);
        let mut adt = std::mem::take(&mut self.adt);
        let mut bu = std::mem::take(&mut self.bu);
        ddt_mul(u, &mut bu);
        for b in &mut bu {
            *b *= self.model.inv_m;
        }
        let held = Held {
            y,
            bu: &bu,
            v_t,
            correct,
        };
        let bufs = StageBufs {
            k: k.each_mut().map(|v| &mut v[..]),
            stage: &mut stage,
            adt: &mut adt,
        };
        #[cfg(x86_simd)]
        let finite = if dispatch::active().fma() {
            // SAFETY: an FMA path is active only where the CPU has AVX2 and FMA (`dispatch`).
            unsafe { self.rk4_stages_fma(&held, dt, bufs) }
        } else if fastmath::avx2_available() {
            // SAFETY: the CPU supports AVX2 (checked at run time).
            unsafe { self.rk4_stages_avx2(&held, dt, bufs) }
        } else {
            self.rk4_stages::<Scalar>(&held, dt, bufs)
        };
        // only the portable path exists in this build (`dispatch`)
        #[cfg(not(x86_simd))]
        let finite = self.rk4_stages::<Scalar>(&held, dt, bufs);
        if finite {
            self.x.copy_from_slice(&stage);
        } else {
            self.overflowed = true;
        }
        self.k = k;
        self.stage = stage;
        self.adt = adt;
        self.bu = bu;
    }

    /// One step of the observer with an inter-sample output predictor (Karafyllis and Kravaris,
    /// IEEE TAC 2009), the `trigger.observer_update = "output_predictor"` reading of (19) under
    /// event triggering. The correction terms `psi_i` are driven by `e_1 = zhat_1 - w` instead of
    /// `zhat_1 - y(t_k)`, where `w` predicts the output between events:
    ///
    /// ```text
    /// w(t_k) = y(t_k)           at an event (y_event = Some(y(t_k)))
    /// w'     = zhat_2           between events (the model's prediction of y' = z_2)
    /// ```
    ///
    /// The measurement enters only at events (through the reset of `w`); between events the
    /// observer runs its model with the correction that the last event's innovation left in
    /// `e_1`, which then decays as `e_1' = -psi_1(e_1)`. `w` is held over the step (as `y` is in
    /// [`Observer::step`]) and advanced after it by the trapezoidal rule
    /// `w += dt (zhat_2(t) + zhat_2(t + dt)) / 2`. With an event every step this is
    /// [`Observer::step`] with `correct = true` (the same bits). For kind `none` this does nothing.
    pub fn step_output_predictor(&mut self, y_event: Option<&[f64]>, u: &[f64], v_t: f64, dt: f64) {
        if self.kind == ObserverKind::None {
            return;
        }
        let n = self.n;
        if let Some(y) = y_event {
            assert_eq!(y.len(), n);
            self.y_pred.copy_from_slice(y);
        }
        let w = std::mem::take(&mut self.y_pred);
        self.z2_prev.copy_from_slice(&self.x[n..2 * n]);
        let ok = self.is_finite();
        self.step(&w, u, v_t, dt, true);
        self.y_pred = w;
        if ok && self.is_finite() {
            let half = 0.5 * dt;
            for ((wj, a), b) in self
                .y_pred
                .iter_mut()
                .zip(&self.z2_prev)
                .zip(&self.x[n..2 * n])
            {
                *wj += half * (a + b);
            }
        }
    }

    rk4_stages_build!(
        /// [`Observer::rk4_stages`] compiled for AVX2 (same bits, see [`crate::plant::fastmath`]).
        rk4_stages_avx2, "avx2", Avx2
    );
    rk4_stages_build!(
        /// [`Observer::rk4_stages`] with the fused kernel ([`psi::Fma4`]): the bits of every
        /// lane of the observer packs of the FMA paths ([`lanes`]).
        rk4_stages_fma, "avx2,fma", psi::Fma4
    );

    /// The stages of [`Observer::step`] (RK4's four, or Heun's two with
    /// [`ObserverIntegrator::Heun`]); writes the update into `stage` and returns whether it is
    /// finite.
    #[inline(always)]
    fn rk4_stages<M: PsiKernel>(&self, held: &Held, dt: f64, bufs: StageBufs) -> bool {
        let StageBufs {
            k: [k1, k2, k3, k4],
            stage,
            adt,
        } = bufs;
        let n = self.n;
        // `a b + c`, one rounding with a fused kernel (the pack's `Real::mul_add`); unfused the
        // product then the sum, the bits of `c + a b`
        let ma = |a: f64, b: f64, c: f64| if M::FUSED { a.mul_add(b, c) } else { a * b + c };
        let half = 0.5 * dt;
        self.rhs::<M>(&self.x, held, k1, adt);
        if self.integrator == ObserverIntegrator::Heun {
            for (s, (x, d)) in stage.iter_mut().zip(self.x.iter().zip(k1.iter())) {
                *s = ma(dt, *d, *x);
            }
            self.rhs::<M>(stage, held, k2, adt);
            for (s, (x, (a, b))) in stage
                .iter_mut()
                .zip(self.x.iter().zip(k1.iter().zip(k2.iter())))
            {
                *s = ma(half, *a + *b, *x);
            }
            return all_finite(&stage[..3 * n]);
        }
        for (s, (x, d)) in stage.iter_mut().zip(self.x.iter().zip(k1.iter())) {
            *s = ma(half, *d, *x);
        }
        self.rhs::<M>(stage, held, k2, adt);
        for (s, (x, d)) in stage.iter_mut().zip(self.x.iter().zip(k2.iter())) {
            *s = ma(half, *d, *x);
        }
        self.rhs::<M>(stage, held, k3, adt);
        for (s, (x, d)) in stage.iter_mut().zip(self.x.iter().zip(k3.iter())) {
            *s = ma(dt, *d, *x);
        }
        self.rhs::<M>(stage, held, k4, adt);
        // commit only a finite update: an overflow leaves the last finite estimates in place
        let h6 = dt / 6.0;
        let ks = k1.iter().zip(k2.iter()).zip(k3.iter().zip(k4.iter()));
        for ((s, x), ((a, b), (c, d))) in stage.iter_mut().zip(self.x.iter()).zip(ks) {
            // (k1 + 2 k2 + 2 k3 + k4) left to right, each doubled term a multiply-add
            let sum = ma(2.0, *c, ma(2.0, *b, *a)) + *d;
            *s = ma(h6, sum, *x);
        }
        all_finite(&stage[..3 * n])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::dispatch;

    /// The test plant (17) with `v_t = 0.1`, `m = 1`, `c_n = 3`, `c_t = 0.5`, `l = 0.14`.
    fn model() -> JointModel {
        JointModel::from_physical(1.0, 0.14, 0.5, 3.0)
    }
    const V_T: f64 = 0.1;

    /// Known joint torques (N·m).
    fn input(t: f64, j: usize) -> f64 {
        0.3 * (1.5 * t + j as f64).sin() + 0.1
    }

    /// Plant state `(z1, z2)` and its own RK4 with the disturbance `d(t, j)` evaluated at the
    /// stage times and the torque held over the step (as the observer sees it).
    struct Plant {
        z1: Vec<f64>,
        z2: Vec<f64>,
    }

    fn plant_rhs(z1: &[f64], z2: &[f64], u: &[f64], d: &[f64], o1: &mut [f64], o2: &mut [f64]) {
        let m = model();
        let n = z1.len();
        let mut adt = vec![0.0; n];
        let mut bu = vec![0.0; n];
        adt_mul(z1, &mut adt);
        ddt_mul(u, &mut bu);
        for j in 0..n {
            o1[j] = z2[j];
            o2[j] = -m.c_n_over_m * z2[j] + m.c_p_over_m * V_T * adt[j] + m.inv_m * bu[j] + d[j];
        }
    }

    impl Plant {
        fn step(&mut self, t: f64, dt: f64, u: &[f64], dist: &dyn Fn(f64, usize) -> f64) {
            let n = self.z1.len();
            let dv = |tt: f64| (0..n).map(|j| dist(tt, j)).collect::<Vec<_>>();
            let mut k1 = (vec![0.0; n], vec![0.0; n]);
            let mut k2 = k1.clone();
            let mut k3 = k1.clone();
            let mut k4 = k1.clone();
            plant_rhs(&self.z1, &self.z2, u, &dv(t), &mut k1.0, &mut k1.1);
            let s = |a: &[f64], k: &[f64], h: f64| {
                a.iter().zip(k).map(|(x, d)| x + h * d).collect::<Vec<_>>()
            };
            plant_rhs(
                &s(&self.z1, &k1.0, 0.5 * dt),
                &s(&self.z2, &k1.1, 0.5 * dt),
                u,
                &dv(t + 0.5 * dt),
                &mut k2.0,
                &mut k2.1,
            );
            plant_rhs(
                &s(&self.z1, &k2.0, 0.5 * dt),
                &s(&self.z2, &k2.1, 0.5 * dt),
                u,
                &dv(t + 0.5 * dt),
                &mut k3.0,
                &mut k3.1,
            );
            plant_rhs(
                &s(&self.z1, &k3.0, dt),
                &s(&self.z2, &k3.1, dt),
                u,
                &dv(t + dt),
                &mut k4.0,
                &mut k4.1,
            );
            for j in 0..n {
                self.z1[j] += dt / 6.0 * (k1.0[j] + 2.0 * k2.0[j] + 2.0 * k3.0[j] + k4.0[j]);
                self.z2[j] += dt / 6.0 * (k1.1[j] + 2.0 * k2.1[j] + 2.0 * k3.1[j] + k4.1[j]);
            }
        }
    }

    /// Per-run record: max errors (phi, phi', d) over `t >= t_settle`, and the first time after
    /// which all three stay below `tol` (relative to the run length if never).
    struct Run {
        max_err: [f64; 3],
        settle: f64,
    }

    /// Simulate `n` joints for `t_end` s at `dt = 1 ms` from plant state `phi0` (observer at 0).
    fn run(
        params: &ObserverParams,
        n: usize,
        phi0: f64,
        dist: &dyn Fn(f64, usize) -> f64,
        t_end: f64,
        t_settle: f64,
        tol: [f64; 3],
    ) -> Run {
        let dt = 1e-3;
        let mut obs = Observer::new(n, params, model()).unwrap();
        obs.reset(&vec![0.0; n], &vec![0.0; n], &vec![0.0; n]);
        let mut plant = Plant {
            z1: (0..n).map(|j| phi0 * (1.0 - 0.3 * j as f64)).collect(),
            z2: vec![0.0; n],
        };
        let steps = (t_end / dt).round() as usize;
        let mut u = vec![0.0; n];
        let mut max_err = [0.0f64; 3];
        let mut last_bad = 0.0;
        for s in 0..steps {
            let t = s as f64 * dt;
            for (j, uj) in u.iter_mut().enumerate() {
                *uj = input(t, j);
            }
            obs.step(&plant.z1.clone(), &u, V_T, dt, true);
            plant.step(t, dt, &u, dist);
            let t1 = t + dt;
            let mut bad = false;
            for j in 0..n {
                let e = [
                    (obs.zhat_1()[j] - plant.z1[j]).abs(),
                    (obs.zhat_2()[j] - plant.z2[j]).abs(),
                    (obs.zhat_3()[j] - dist(t1, j)).abs(),
                ];
                for c in 0..3 {
                    assert!(e[c].is_finite(), "non-finite estimate at t = {t1}");
                    if t1 >= t_settle {
                        max_err[c] = max_err[c].max(e[c]);
                    }
                    bad |= e[c] > tol[c];
                }
            }
            if bad {
                last_bad = t1;
            }
        }
        Run {
            max_err,
            settle: last_bad,
        }
    }

    const TOL: [f64; 3] = [1e-3, 1e-2, 5e-2];

    fn constant_d(_t: f64, j: usize) -> f64 {
        0.4 - 0.2 * j as f64
    }

    fn sine_d(t: f64, _j: usize) -> f64 {
        0.5 * (2.0 * t).sin()
    }

    fn linear() -> ObserverParams {
        ObserverParams {
            kind: ObserverKind::Linear,
            ..ObserverParams::default()
        }
    }

    fn assert_below(r: &Run, bound: [f64; 3], what: &str) {
        for c in 0..3 {
            assert!(
                r.max_err[c] < bound[c],
                "{what}: error of {} = {:e} >= {:e} (all: {:?})",
                ["phi", "phi'", "d"][c],
                r.max_err[c],
                bound[c],
                r.max_err
            );
        }
    }

    /// Heun's method (`observer.integrator = "heun"`) estimates a constant disturbance to the
    /// bounds of the RK4 test and settles from errors up to 10 rad.
    #[test]
    fn heun_estimates_constant_disturbance_and_settles() {
        let p = ObserverParams {
            integrator: ObserverIntegrator::Heun,
            ..ObserverParams::default()
        };
        for phi0 in [0.0, 0.5, 1.0] {
            let r = run(&p, 3, phi0, &constant_d, 3.0, 1.5, TOL);
            assert_below(&r, [1e-3, 3e-3, 2e-2], "FTESO (Heun) constant d");
            assert!(r.settle < 1.0, "settled only at {}", r.settle);
        }
        for e0 in [0.1, 1.0, 10.0] {
            let t = error_settle(&p, e0);
            assert!(t < 3.9, "e0 = {e0}: settled only at {t}");
        }
    }

    #[test]
    fn ftseo_estimates_constant_disturbance() {
        let p = ObserverParams::default();
        for phi0 in [0.0, 0.5, 1.0] {
            let r = run(&p, 3, phi0, &constant_d, 3.0, 1.5, TOL);
            println!("FTESO constant d, phi0 = {phi0}: max errors after 1.5 s {:?}, settled (tol {TOL:?}) at {:.3} s", r.max_err, r.settle);
            assert_below(&r, [1e-3, 3e-3, 2e-2], "FTESO constant d");
            assert!(r.settle < 1.0, "settled only at {}", r.settle);
        }
    }

    #[test]
    fn ftseo_estimates_sinusoidal_disturbance() {
        let p = ObserverParams::default();
        for phi0 in [0.0, 1.0] {
            let r = run(&p, 3, phi0, &sine_d, 3.0, 1.5, [1e-3, 1e-2, 0.1]);
            println!("FTESO d = 0.5 sin 2t, phi0 = {phi0}: max errors after 1.5 s {:?}, settled at {:.3} s", r.max_err, r.settle);
            assert_below(&r, [1e-3, 5e-3, 0.1], "FTESO sinusoidal d");
            assert!(r.settle < 1.0, "settled only at {}", r.settle);
        }
    }

    #[test]
    fn linear_eso_estimates_constant_and_sinusoidal_disturbance() {
        let p = linear();
        for phi0 in [0.0, 1.0] {
            let r = run(&p, 3, phi0, &constant_d, 3.0, 1.5, TOL);
            println!(
                "linear ESO constant d, phi0 = {phi0}: {:?}, settled at {:.3} s",
                r.max_err, r.settle
            );
            assert_below(&r, [1e-3, 1e-3, 4e-3], "linear constant d");
            let r = run(&p, 3, phi0, &sine_d, 3.0, 1.5, [1e-3, 1e-2, 0.15]);
            println!(
                "linear ESO d = 0.5 sin 2t, phi0 = {phi0}: {:?}, settled at {:.3} s",
                r.max_err, r.settle
            );
            // the bandwidth-limited lag: |e_3| ~ 3 |d'| / w_o = 3 * 1 / 30 = 0.1
            assert_below(&r, [1e-3, 8e-3, 0.13], "linear sinusoidal d");
            assert!(
                r.max_err[2] > 0.08,
                "linear ESO lag smaller than theory: {:?}",
                r.max_err
            );
        }
    }

    #[test]
    fn ftseo_converges_faster_than_linear_eso_from_large_error() {
        for phi0 in [1.0, 2.0] {
            for d in [constant_d as fn(f64, usize) -> f64, sine_d] {
                let tol = [1e-3, 1e-2, 0.12];
                let ft = run(&ObserverParams::default(), 3, phi0, &d, 3.0, 2.0, tol);
                let lin = run(&linear(), 3, phi0, &d, 3.0, 2.0, tol);
                println!(
                    "phi0 = {phi0}: settle FTESO {:.3} s, linear {:.3} s",
                    ft.settle, lin.settle
                );
                assert!(
                    ft.settle < 0.8 * lin.settle,
                    "FTESO {} s vs linear {} s",
                    ft.settle,
                    lin.settle
                );
            }
        }
    }

    /// Pure error dynamics (no model terms, constant measurement `y = e0`): time until
    /// `|e_1| < 1e-6`, `|e_2| < 1e-4`, `|e_3| < 1e-2` for good (absolute tolerances).
    fn error_settle(p: &ObserverParams, e0: f64) -> f64 {
        let m = JointModel {
            c_n_over_m: 0.0,
            c_p_over_m: 0.0,
            inv_m: 1.0,
        };
        let mut obs = Observer::new(1, p, m).unwrap();
        let dt = 1e-3;
        let mut last_bad = 0.0;
        for s in 0..4000usize {
            obs.step(&[e0], &[0.0], 0.0, dt, true);
            let e = [obs.zhat_1()[0] - e0, obs.zhat_2()[0], obs.zhat_3()[0]];
            assert!(e.iter().all(|v| v.is_finite()), "e0 = {e0}: blew up");
            if e[0].abs() >= 1e-6 || e[1].abs() >= 1e-4 || e[2].abs() >= 1e-2 {
                last_bad = (s + 1) as f64 * dt;
            }
        }
        last_bad
    }

    #[test]
    fn rk4_stable_and_fixed_time_like_for_large_errors() {
        let ft = ObserverParams::default();
        let lin = linear();
        let mut t_ft = Vec::new();
        let mut t_lin = Vec::new();
        for e0 in [0.1, 1.0, 10.0, 1e3, 1e5, 1e7, 1e9] {
            t_ft.push(error_settle(&ft, e0));
            t_lin.push(error_settle(&lin, e0));
        }
        println!(
            "settle from e0 in [0.1, 1, 10, 1e3, 1e5, 1e7, 1e9]: FTESO {t_ft:?}, linear {t_lin:?}"
        );
        // every run converged inside the 4 s window
        assert!(
            t_ft.iter().chain(&t_lin).all(|&t| t < 3.9),
            "{t_ft:?} {t_lin:?}"
        );
        // fixed-time-like: from 1e5 to 1e9 the FTESO time grows much less than the linear one
        // (whose time grows like ln(e0) / w_o)
        let grow_ft = t_ft[6] - t_ft[4];
        let grow_lin = t_lin[6] - t_lin[4];
        assert!(
            grow_lin > 0.25 && grow_ft < 0.6 * grow_lin,
            "{t_ft:?} {t_lin:?}"
        );
        // and it is faster than the linear ESO from every initial error
        for (f, l) in t_ft.iter().zip(&t_lin) {
            assert!(f < l, "{t_ft:?} {t_lin:?}");
        }
    }

    #[test]
    fn prediction_only_equals_open_loop_model() {
        let n = 4;
        let z1: Vec<f64> = (0..n).map(|j| 0.1 * j as f64 - 0.2).collect();
        let z2: Vec<f64> = (0..n).map(|j| 0.05 * (j as f64).cos()).collect();
        let z3: Vec<f64> = (0..n).map(|j| 0.3 - 0.1 * j as f64).collect();
        for p in [ObserverParams::default(), linear()] {
            let mut obs = Observer::new(n, &p, model()).unwrap();
            obs.set_state(&z1, &z2, &z3);
            let mut plant = Plant {
                z1: z1.clone(),
                z2: z2.clone(),
            };
            let d = z3.clone();
            let dist = move |_t: f64, j: usize| d[j];
            let dt = 1e-3;
            for s in 0..500usize {
                let t = s as f64 * dt;
                let u: Vec<f64> = (0..n).map(|j| input(t, j)).collect();
                // a wildly wrong measurement must have no effect
                obs.step(&[5.0; 4], &u, V_T, dt, false);
                plant.step(t, dt, &u, &dist);
            }
            for (j, z3j) in z3.iter().enumerate() {
                assert!((obs.zhat_1()[j] - plant.z1[j]).abs() < 1e-12);
                assert!((obs.zhat_2()[j] - plant.z2[j]).abs() < 1e-12);
                assert_eq!(obs.zhat_3()[j], *z3j);
            }
        }
    }

    /// RMS errors `(phi', d)` after 1.5 s of a 3 s plant run with the measurement transmitted
    /// every `every` steps, the observer between transmissions in ZOH (`predictor = false`) or
    /// with the output predictor; the torque is held between transmissions, as in the robot.
    fn sampled_run(p: &ObserverParams, every: usize, predictor: bool) -> [f64; 2] {
        let (n, dt) = (3, 1e-3);
        let mut obs = Observer::new(n, p, model()).unwrap();
        obs.reset(&[0.0; 3], &[0.0; 3], &[0.0; 3]);
        let mut plant = Plant {
            z1: vec![0.1, 0.0, -0.1],
            z2: vec![0.0; n],
        };
        let (mut held, mut u) = (plant.z1.clone(), vec![0.0; n]);
        let (mut sum, mut count) = ([0.0; 2], 0.0);
        for s in 0..3000usize {
            let t = s as f64 * dt;
            let event = s % every == 0;
            if event {
                held.clone_from(&plant.z1);
                for (j, uj) in u.iter_mut().enumerate() {
                    *uj = input(t, j);
                }
            }
            if predictor {
                obs.step_output_predictor(event.then_some(&held[..]), &u, V_T, dt);
            } else {
                obs.step(&held, &u, V_T, dt, true);
            }
            plant.step(t, dt, &u, &sine_d);
            if t + dt >= 1.5 {
                for j in 0..n {
                    sum[0] += (obs.zhat_2()[j] - plant.z2[j]).powi(2);
                    sum[1] += (obs.zhat_3()[j] - sine_d(t + dt, j)).powi(2);
                    count += 1.0;
                }
            }
        }
        sum.map(|v| (v / count).sqrt())
    }

    #[test]
    fn output_predictor_with_an_event_every_step_is_the_zoh_step() {
        for p in [ObserverParams::default(), linear()] {
            let mut a = Observer::new(3, &p, model()).unwrap();
            let mut b = a.clone();
            for s in 0..400usize {
                let t = s as f64 * 1e-3;
                let y: Vec<f64> = (0..3).map(|j| 0.05 * (t + f64::from(j)).sin()).collect();
                let u: Vec<f64> = (0..3).map(|j| input(t, j)).collect();
                a.step(&y, &u, V_T, 1e-3, true);
                b.step_output_predictor(Some(&y), &u, V_T, 1e-3);
                assert_eq!(a.x, b.x, "step {s}");
            }
            // the prediction follows zhat_2 between events
            let w0 = b.y_pred().to_vec();
            let z2 = b.zhat_2().to_vec();
            b.step_output_predictor(None, &[0.0; 3], V_T, 1e-3);
            for j in 0..3 {
                let w = w0[j] + 0.5e-3 * (z2[j] + b.zhat_2()[j]);
                assert_eq!(b.y_pred()[j], w);
            }
            // a reset clears it
            b.reset(&[0.0; 3], &[0.0; 3], &[0.0; 3]);
            assert_eq!(b.y_pred(), &[0.0; 3]);
        }
    }

    /// Measurement every 20 ms (the dynamic rule's typical interval), `d = 0.5 sin 2t`. RMS
    /// `(phi', d)` errors measured: FTESO every step (8.1e-4, 0.0388), ZOH (1.7e-2, 0.242),
    /// predictor (8.6e-4, 0.0405); linear every step (2.40e-3, 0.0760), ZOH (1.0e-2, 0.120),
    /// predictor (2.41e-3, 0.0759).
    #[test]
    fn output_predictor_beats_zoh_with_a_sampled_measurement() {
        for (p, name) in [(ObserverParams::default(), "FTESO"), (linear(), "linear")] {
            let every = sampled_run(&p, 1, false);
            let zoh = sampled_run(&p, 20, false);
            let pred = sampled_run(&p, 20, true);
            assert_eq!(sampled_run(&p, 1, true), every);
            // measured: predictor within 6 % of the every-step errors; ZOH's phi' error 4-21x,
            // its d error 1.6-6x the predictor's
            for c in 0..2 {
                assert!(
                    pred[c] < 1.15 * every[c],
                    "{name}: {pred:?} vs every step {every:?}"
                );
            }
            assert!(zoh[0] > 3.0 * pred[0], "{name}: phi' {zoh:?} vs {pred:?}");
            assert!(zoh[1] > 1.4 * pred[1], "{name}: d {zoh:?} vs {pred:?}");
        }
    }

    #[test]
    fn kind_none_passes_truth_through_and_state_round_trips() {
        let p = ObserverParams {
            kind: ObserverKind::None,
            ..ObserverParams::default()
        };
        let mut obs = Observer::new(2, &p, model()).unwrap();
        assert_eq!(obs.kind(), ObserverKind::None);
        obs.set_truth(&[0.1, 0.2], &[0.3, 0.4], &[0.5, 0.6]);
        obs.step(&[9.0, 9.0], &[1.0, 1.0], V_T, 1e-3, true);
        assert_eq!(obs.zhat_1(), &[0.1, 0.2]);
        assert_eq!(obs.zhat_2(), &[0.3, 0.4]);
        assert_eq!(obs.zhat_3(), &[0.5, 0.6]);
        let mut ft = Observer::new(2, &ObserverParams::default(), model()).unwrap();
        ft.reset(&[0.0; 2], &[0.0; 2], &[0.0; 2]);
        ft.step(&[0.3, -0.1], &[0.2, 0.0], V_T, 1e-3, true);
        let saved = (
            ft.zhat_1().to_vec(),
            ft.zhat_2().to_vec(),
            ft.zhat_3().to_vec(),
        );
        let mut a = ft.clone();
        a.step(&[0.3, -0.1], &[0.2, 0.0], V_T, 1e-3, true);
        ft.set_state(&saved.0, &saved.1, &saved.2);
        ft.step(&[0.3, -0.1], &[0.2, 0.0], V_T, 1e-3, true);
        assert_eq!(a.zhat_1(), ft.zhat_1());
        assert_eq!(a.zhat_3(), ft.zhat_3());
        assert!(Observer::new(0, &ObserverParams::default(), model()).is_err());
    }

    proptest::proptest! {
        #[test]
        fn psi_equals_lemma4_apply(e in -50.0f64..50.0, rule in 0usize..2) {
            let p = ObserverParams {
                lam_in_rule: [LamInRule::FiveQMinusTwoOverK, LamInRule::Q][rule],
                k_1: 1.02,
                ..ObserverParams::default()
            };
            let obs = Observer::new(1, &p, model()).unwrap();
            let psi = obs.psi(e);
            for (i, v) in psi.iter().enumerate() {
                let want = p.channel(i).apply(e);
                proptest::prop_assert!((v - want).abs() <= 1e-12 * want.abs().max(1e-300), "{} vs {}", v, want);
            }
        }

        /// The vectorised `psi` (fast_math) against the libm path, over one RK4 step from
        /// random estimates and measurements, for joint counts that fill and do not fill the
        /// 4-lane blocks, errors on both sides of |e| = 1 and exactly 0, on the unfused kernel
        /// and the fused one of every FMA path the CPU runs; and the AVX2 and the portable
        /// build of the unfused kernel agree to the last bit.
        #[test]
        fn fast_psi_matches_libm_and_avx2_matches_portable(
            n in 1usize..12,
            seed in 0u64..1_000_000,
            scale in -6.0f64..1.5,
            c_1 in proptest::sample::select(vec![1.0, 0.7]),
            rule in 0usize..3,
            homogeneous_exponents in proptest::bool::ANY,
        ) {
            // the three `lam` paths of the kernel: 5q-2 from |e|^q, lam = q, and a plain exp;
            // the exponent chain (default exponents) and one exp per channel (other exponents)
            let lam_in_rule = [LamInRule::FiveQMinusTwoOverK, LamInRule::Q, LamInRule::Explicit][rule];
            let (q, pe) = if homogeneous_exponents {
                ([0.95, 0.9, 0.85], [1.1, 1.2, 1.3])
            } else {
                ([0.95, 0.8, 0.9], [1.1, 1.5, 1.3])
            };
            let p = ObserverParams { c_1, lam_in_rule, lam_in: [1.5, 1.4, 1.3], q, p: pe, ..ObserverParams::default() };
            let fast = Observer::new(n, &p, model()).unwrap();
            let libm = fast.clone().with_fast_math(false);
            let mut rng = seed;
            let mut next = || {
                rng = rng.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            };
            let z: Vec<f64> = (0..3 * n).map(|_| next()).collect();
            let y: Vec<f64> = (0..n)
                .map(|j| if j == 0 { z[0] } else { z[j] + next() * 10f64.powf(scale) })
                .collect();
            let u: Vec<f64> = (0..n).map(|_| next()).collect();
            let run = |o: &Observer| {
                let mut o = o.clone();
                o.set_state(&z[..n], &z[n..2 * n], &z[2 * n..]);
                o.step(&y, &u, V_T, 1e-3, true);
                [o.zhat_1().to_vec(), o.zhat_2().to_vec(), o.zhat_3().to_vec()].concat()
            };
            let b = run(&libm);
            // the unfused kernel (`portable`) and, where the CPU runs them, the fused one (the
            // FMA paths) against libm
            for path in [dispatch::SimdPath::Portable, dispatch::SimdPath::Avx2, dispatch::SimdPath::Avx512] {
                if !path.runnable() {
                    continue;
                }
                let a = dispatch::with_path(path, || run(&fast));
                for (x, w) in a.iter().zip(&b) {
                    proptest::prop_assert!((x - w).abs() <= 1e-12 * w.abs().max(1.0), "{:?}: {} vs {}", path, x, w);
                }
            }
            crate::plant::fastmath::set_force_portable(true);
            let c = dispatch::with_path(dispatch::SimdPath::Portable, || run(&fast));
            crate::plant::fastmath::set_force_portable(false);
            let d = dispatch::with_path(dispatch::SimdPath::Portable, || run(&fast));
            proptest::prop_assert_eq!(
                c.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                d.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }

        #[test]
        fn routh_check_in_validate_agrees_with_eigenvalues(
            g in proptest::array::uniform3(0.1f64..50.0), a_1 in 1.0f64..4.0
        ) {
            let p = ObserverParams { l_1: g, a_1, ..ObserverParams::default() };
            let valid = p.validate("observer").is_ok();
            let an = analyse(&p).unwrap();
            // skip the measure-zero boundary where rounding decides
            if (g[0] * g[1] - g[2]).abs() > 1e-9 * g[2] {
                proptest::prop_assert_eq!(valid, an.hurwitz_1);
            }
        }
    }

    #[test]
    fn validation_rejects_each_violated_constraint() {
        let ok = ObserverParams::default();
        ok.validate("observer").unwrap();
        let cases: Vec<(ObserverParams, &str, &str)> = vec![
            (
                ObserverParams {
                    a_1: 0.5,
                    ..ok.clone()
                },
                "observer.a_1",
                ">= 1",
            ),
            (
                ObserverParams {
                    b_1: 0.0,
                    ..ok.clone()
                },
                "observer.b_1",
                "> 0",
            ),
            (
                ObserverParams {
                    c_1: -1.0,
                    ..ok.clone()
                },
                "observer.c_1",
                "> 0",
            ),
            (
                ObserverParams {
                    k_1: 0.0,
                    ..ok.clone()
                },
                "observer.k_1",
                "> 0",
            ),
            (
                ObserverParams {
                    k_1: 1.1,
                    ..ok.clone()
                },
                "observer.q[0]",
                "q*k < 1",
            ),
            (
                ObserverParams {
                    q: [0.95, 1.0, 0.85],
                    ..ok.clone()
                },
                "observer.q[1]",
                "q*k < 1",
            ),
            (
                ObserverParams {
                    p: [1.05, 0.9, 1.15],
                    ..ok.clone()
                },
                "observer.p[1]",
                "p*k > 1",
            ),
            (
                ObserverParams {
                    q: [0.95, 0.9, 0.3],
                    ..ok.clone()
                },
                "observer.q[2]",
                "lam_in",
            ),
            (
                ObserverParams {
                    lam_in_rule: LamInRule::Explicit,
                    lam_in: [1.0, -1.0, 1.0],
                    ..ok.clone()
                },
                "observer.lam_in[1]",
                "lam_in",
            ),
            (
                ObserverParams {
                    l_1: [90.0, -1.0, 27000.0],
                    ..ok.clone()
                },
                "observer.l_1[1]",
                "> 0",
            ),
            (
                ObserverParams {
                    l_2: [f64::NAN, 2700.0, 27000.0],
                    ..ok.clone()
                },
                "observer.l_2[0]",
                "> 0",
            ),
            (
                ObserverParams {
                    l_1: [1.0, 1.0, 2.0],
                    ..ok.clone()
                },
                "observer.l_1",
                "Hurwitz",
            ),
            (
                ObserverParams {
                    l_2: [3.0, 1.0, 5.0],
                    ..ok.clone()
                },
                "observer.l_2",
                "Hurwitz",
            ),
            (
                ObserverParams {
                    eta: -1.0,
                    ..ok.clone()
                },
                "observer.eta",
                ">= 0",
            ),
            (
                ObserverParams {
                    omega_o: 0.0,
                    ..ok.clone()
                },
                "observer.omega_o",
                "> 0",
            ),
            (
                ObserverParams {
                    chi: 0.0,
                    ..ok.clone()
                },
                "observer.chi",
                "> 0",
            ),
            (
                ObserverParams {
                    l_bound: -0.1,
                    ..ok.clone()
                },
                "observer.l_bound",
                ">= 0",
            ),
            (
                ObserverParams {
                    gamma_factor: 1.0,
                    ..ok.clone()
                },
                "observer.gamma_factor",
                "(0, 1)",
            ),
        ];
        for (p, field, msg) in cases {
            let e = p.validate("observer").unwrap_err().to_string();
            assert!(e.starts_with(&format!("{field}:")), "want {field}, got {e}");
            assert!(e.contains(msg), "want '{msg}' in {e}");
        }
        // the Hurwitz message names the gains
        let e = ObserverParams {
            l_1: [1.0, 1.0, 2.0],
            ..ok.clone()
        }
        .validate("observer")
        .unwrap_err()
        .to_string();
        assert!(e.contains("l_1[0]") && e.contains("l_1[2]"), "{e}");
        // the linear ESO still validates the fixed-time gains (switching kinds is always safe)
        assert!(ObserverParams {
            kind: ObserverKind::Linear,
            a_1: 0.5,
            ..ok
        }
        .validate("observer")
        .is_err());
    }

    #[test]
    fn analyse_gives_positive_definite_lyapunov_solutions_and_finite_bound() {
        let p = ObserverParams::default();
        let an = analyse(&p).unwrap();
        println!("{an:?}");
        assert!(an.hurwitz_1 && an.hurwitz_2);
        assert!(an.eig_h1_max_real < 0.0 && an.eig_h2_max_real < 0.0);
        assert!(an.m1_eig.0 > 0.0 && an.m1_eig.1 >= an.m1_eig.0);
        assert!(an.m2_eig.0 > 0.0 && an.m2_eig.1 >= an.m2_eig.0);
        assert!(an.t_bound_21.is_finite() && an.t_bound_21 > 0.0);
        // residual of the Lyapunov equation at both ends of xi, for both gain sets and a few others
        for (g, xi) in [
            (p.l_1, 1.0),
            (p.l_2, p.a_1),
            ([3.0, 3.0, 1.0], 1.0),
            ([6.0, 11.0, 6.0], 2.5),
        ] {
            let h = h_matrix(g, xi);
            let m = lyapunov(&h, &Matrix3::identity()).unwrap();
            let res = m * h + h.transpose() * m + Matrix3::identity();
            let scale = m.norm() * h.norm();
            assert!(
                res.norm() < 1e-9 * scale.max(1.0),
                "residual {res} (scale {scale})"
            );
            assert!(m.symmetric_eigenvalues().min() > 0.0, "{m}");
            assert!((m - m.transpose()).norm() == 0.0);
        }
        // known case: H = [[-1, 1], ...] style check with a diagonalisable example:
        // for g = (6, 11, 6) (poles -1, -2, -3) the max real eigenvalue at xi = 1 is -1
        let re = max_real_eig(&h_matrix([6.0, 11.0, 6.0], 1.0));
        assert!((re + 1.0).abs() < 1e-9, "{re}");
        // not Hurwitz -> flagged, bound infinite; eta <= L -> bound infinite
        let bad = analyse(&ObserverParams {
            l_1: [1.0, 1.0, 2.0],
            ..p.clone()
        })
        .unwrap();
        assert!(!bad.hurwitz_1 && bad.hurwitz_2 && bad.t_bound_21.is_infinite());
        let no_eta = analyse(&ObserverParams { eta: 0.0, ..p }).unwrap();
        assert!(no_eta.t_bound_21.is_infinite());
    }

    /// MEASUREMENT: the reconstructed bound (21) against the simulated settling of the error
    /// dynamics from large initial errors (printed; asserts only that the estimate is not
    /// violated, which it is not by orders of magnitude).
    #[test]
    fn measure_bound_21_against_simulated_settling() {
        let p = ObserverParams::default();
        let an = analyse(&p).unwrap();
        let worst = [1.0, 1e3, 1e5, 1e9]
            .iter()
            .map(|&e0| error_settle(&p, e0))
            .fold(0.0, f64::max);
        println!(
            "bound (21) reconstruction = {:.4e} s; simulated worst settling from e0 <= 1e9: {worst:.3} s",
            an.t_bound_21
        );
        assert!(worst < an.t_bound_21);
    }

    #[test]
    fn params_serde_round_trip_and_names() {
        let p = ObserverParams::default();
        let js = serde_json::to_string(&p).unwrap();
        assert!(
            js.contains("\"kind\":\"fixed_time\"") && js.contains("\"lam_in_rule\":\"5q-2/k\""),
            "{js}"
        );
        let back: ObserverParams = serde_json::from_str(&js).unwrap();
        assert_eq!(back, p);
        let lin: ObserverParams =
            serde_json::from_str(r#"{"kind": "linear", "omega_o": 40}"#).unwrap();
        assert_eq!(lin.kind, ObserverKind::Linear);
        assert_eq!(lin.omega_o, 40.0);
        let none: ObserverParams = serde_json::from_str(r#"{"kind": "none"}"#).unwrap();
        assert_eq!(none.kind, ObserverKind::None);
        assert!(serde_json::from_str::<ObserverParams>(r#"{"bandwidth": 3}"#).is_err());
    }
}
