//! Joint controllers: the proposed fixed-time NTSM (Eq. 29-36), reference 1 (Tian et al.,
//! Eq. 44-45), reference 2 (Chen et al., Eq. 46-48) and the feedback-linearising PD.
//!
//! All act on the joint part of the model (1),
//! `v_phi' = -(c_n/m) v_phi + (c_p/m) v_t (A D^T) phi + (1/m) (D D^T) u + d`,
//! compute a desired `U = (D D^T) u` per joint and recover the joint torques by the tridiagonal
//! solve `u = (D D^T)^-1 U`, optionally clipped to `torque_limit`. Derivations, sign checks and the
//! chosen gains: docs/model.md §6.
//!
//! The discontinuous `sgn(s)` of (36), (45), (48) is [`switching`]: `sign(s)` (the paper) or, with
//! `boundary_layer > 0`, `sat(s / boundary_layer)` for all three sliding-mode laws alike.

pub mod chen;
pub mod ntsm;
#[cfg(x86_simd)]
mod ntsm_lanes;
pub mod pd;
pub mod tian;

pub use chen::{Ref2Form, Ref2Params};
pub use ntsm::PatchedSurface;
pub use tian::{Ref1Form, Ref1Params};

pub use crate::control::fixed_time::ExponentForm;
use crate::control::fixed_time::{sign, FtGains};
use crate::error::{check_nonneg, check_positive, Error, Result};
use crate::plant::linalg::{adt_mul, DdtSolver};
use serde::{Deserialize, Serialize};

/// Which joint control law to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// The paper's fixed-time nonsingular terminal sliding mode controller, Eq. 29-36.
    #[default]
    FixedTime,
    /// Reference 1, Tian et al., Eq. 44-45 (form `ref1.form`, default derived).
    Ref1,
    /// Reference 2, Chen et al., Eq. 46-48 (form `ref2.form`, default derived).
    Ref2,
    /// Feedback-linearising PD (no disturbance compensation).
    Pd,
}

/// Joint controller parameters (config section `controller`). The paper gives no gains; the
/// defaults are chosen in docs/model.md §6 (comparable bandwidth for every law).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerParams {
    /// Which law to run.
    pub kind: ControllerKind,
    /// Surface gains of (30): fields `a, b, c, l_1, l_2, p, q, k` are the paper's
    /// `a_2, b_2, c_2, l_3, l_4, p_2, q_2, k_2`; `h(e)` has units rad/s for `e` in rad.
    pub surface: FtGains,
    /// Reaching-law gains of (34): `a_3, b_3, c_3, l_5, l_6, p_3, q_3, k_3`; `R(s)` in rad/s^2.
    pub reaching: FtGains,
    /// Exponent form of the surface (30) and the reaching law (34), (36): `"lemma4"` (the
    /// system (15) itself, default) or `"printed"` (`xi^(1/k) l sig^(2 eps - 1/k)` per term,
    /// as typeset). See [`ExponentForm`] and docs/model.md §6.1.
    pub exponent_form: ExponentForm,
    /// rad, in (0, 1): below `|e| = upsilon` the C^1 patch `Xi sin|e| + Psi |e|^iota` replaces
    /// `h` **(reconstruction of the switch (29)-(31))**. Default 3e-5: where the default
    /// (Lemma 4 form) surface's slope `F_2'` reaches the observer bandwidth 30 rad/s
    /// (docs/model.md §6.1).
    pub upsilon: f64,
    /// Exponent of the patch, dimensionless, in (1, 2).
    pub iota: f64,
    /// N·m, `>= 0`: switching gain `eta_tilde` of (36) (the paper asks `eta > |d - zhat_3|` bound).
    pub eta_tilde: f64,
    /// rad/s, `>= 0`: 0 = pure `sign(s)` (the paper); `> 0` uses `sat(s / boundary_layer)` in
    /// the proposed law and both references.
    pub boundary_layer: f64,
    /// Reference 1 gains (section `controller.ref1`).
    pub ref1: Ref1Params,
    /// Reference 2 gains (section `controller.ref2`).
    pub ref2: Ref2Params,
    /// PD proportional gain, 1/s^2 (literature value 20).
    pub kp: f64,
    /// PD derivative gain, 1/s (literature value 5).
    pub kd: f64,
    /// N·m per joint, `>= 0`: clip every `u_j` to `[-torque_limit, torque_limit]`; 0 = no limit
    /// (actuator-saturation fault option).
    pub torque_limit: f64,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            kind: ControllerKind::FixedTime,
            surface: FtGains::default(),
            reaching: FtGains::default(),
            exponent_form: ExponentForm::Lemma4,
            upsilon: 3e-5,
            iota: 1.5,
            eta_tilde: 0.2,
            boundary_layer: 0.0,
            ref1: Ref1Params::default(),
            ref2: Ref2Params::default(),
            kp: 20.0,
            kd: 5.0,
            torque_limit: 0.0,
        }
    }
}

impl ControllerParams {
    /// Validate every section (whatever `kind` is): the fixed-time constraints of Lemma 4 for
    /// `surface` and `reaching` (with `exponent_form = "printed"` also `2 q k > 1` and
    /// `2 lam_in - 1/k > 0`, [`FtGains::validate_form`]), `upsilon` in (0, 1) with a patch slope `Xi > 0`, `iota` in
    /// (1, 2), Lemma 3 constraints for `ref1`, the constraints of (47) for `ref2`, positive PD
    /// gains and non-negative `eta_tilde`, `boundary_layer`, `torque_limit`.
    /// Errors name `prefix.field`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |n: &str| format!("{prefix}.{n}");
        self.surface
            .validate_form(&f("surface"), self.exponent_form)?;
        self.reaching
            .validate_form(&f("reaching"), self.exponent_form)?;
        PatchedSurface::new(
            self.surface,
            self.exponent_form,
            self.upsilon,
            self.iota,
            &format!("{prefix}."),
        )?;
        check_nonneg(&f("eta_tilde"), self.eta_tilde)?;
        check_nonneg(&f("boundary_layer"), self.boundary_layer)?;
        self.ref1.validate(&f("ref1"))?;
        self.ref2.validate(&f("ref2"))?;
        check_positive(&f("kp"), self.kp)?;
        check_positive(&f("kd"), self.kd)?;
        check_nonneg(&f("torque_limit"), self.torque_limit)?;
        Ok(())
    }
}

/// The joint-level model constants of (1).
#[derive(Clone, Copy, Debug)]
pub struct JointModel {
    /// Link mass, kg.
    pub m: f64,
    /// Normal drag coefficient `c_n`, N·s/m.
    pub c_n: f64,
    /// `c_p = (c_n - c_t) / (2 l)`, N·s/m^2.
    pub c_p: f64,
}

impl JointModel {
    /// From the hydrodynamic coefficients: `c_p = (c_n - c_t) / (2 l)` (l = half link length, m).
    pub fn from_coefficients(m: f64, c_n: f64, c_t: f64, l: f64) -> Self {
        Self {
            m,
            c_n,
            c_p: (c_n - c_t) / (2.0 * l),
        }
    }
}

/// One evaluation's inputs (all slices of length n = N - 1, model numbering).
#[derive(Clone, Copy, Debug)]
pub struct ControlInput<'a> {
    /// Joint angle estimates (observer's `zhat_1`), rad.
    pub phi: &'a [f64],
    /// Joint rate estimates (observer's `zhat_2`), rad/s.
    pub v_phi: &'a [f64],
    /// Disturbance estimate `zhat_3`, rad/s^2 (zeros if none). Ignored by the PD law.
    pub d_hat: &'a [f64],
    /// Desired joint angles, rad.
    pub phi_d: &'a [f64],
    /// Desired joint rates, rad/s.
    pub phi_d_dot: &'a [f64],
    /// Desired joint accelerations, rad/s^2.
    pub phi_d_ddot: &'a [f64],
    /// Tangential velocity, m/s.
    pub v_t: f64,
    /// Time since the previous evaluation, s (0 at the first evaluation after a reset); used
    /// only by the integral states of reference 2.
    pub dt_since_last: f64,
}

/// `sgn(s)` of the sliding-mode laws: `sign(s)` if `boundary_layer == 0`, else
/// `sat(s / boundary_layer)` (boundary layer, rad/s).
#[inline]
pub fn switching(s: f64, boundary_layer: f64) -> f64 {
    if boundary_layer > 0.0 {
        (s / boundary_layer).clamp(-1.0, 1.0)
    } else {
        sign(s)
    }
}

/// The model terms every law cancels: `c_n v_phi - c_p v_t (A D^T) phi` (joint `i`).
#[inline]
fn cancel_terms(model: &JointModel, inp: &ControlInput, adt: &[f64], i: usize) -> f64 {
    model.c_n * inp.v_phi[i] - model.c_p * inp.v_t * adt[i]
}

#[derive(Clone, Debug)]
enum Law {
    Ntsm(ntsm::Ntsm),
    Tian(tian::Tian),
    Chen(chen::Chen),
    Pd(pd::Pd),
}

/// A joint controller for one robot: holds its buffers, the `D D^T` solver and (reference 2)
/// its integral states. Evaluate with [`Controller::compute`] at events only.
#[derive(Clone, Debug)]
pub struct Controller {
    kind: ControllerKind,
    model: JointModel,
    law: Law,
    solver: DdtSolver,
    torque_limit: f64,
    adt: Vec<f64>,
    big_u: Vec<f64>,
    s: Vec<f64>,
    /// Joints whose error lay inside the law's singularity patch or guard at the last
    /// evaluation ([`Controller::guard_share`]).
    guarded: usize,
    /// `fast_math`: the proposed law four joints at a time with the fused kernels on the FMA
    /// dispatch paths (`ntsm_lanes`); libm `powf` per joint otherwise.
    fast_math: bool,
}

impl Controller {
    /// Build for `n >= 1` joints; validates `params` (errors name `controller.*`) and `model`.
    /// Use the closed-form `(D D^T)^-1` (true) or the Thomas sweep (false) to map the desired
    /// joint accelerations to torques (the `fast_math` key; see [`DdtSolver::solve`]).
    #[must_use]
    pub fn with_fast_math(mut self, on: bool) -> Self {
        self.solver = self.solver.with_closed_form(on);
        self.fast_math = on;
        self
    }

    pub fn new(n: usize, params: &ControllerParams, model: JointModel) -> Result<Controller> {
        if n == 0 {
            return Err(Error::Invalid(
                "controller needs at least one joint".to_string(),
            ));
        }
        if !(model.m.is_finite() && model.m > 0.0 && model.c_n.is_finite() && model.c_p.is_finite())
        {
            return Err(Error::Invalid(format!(
                "controller joint model must have finite m > 0, c_n, c_p; got {model:?}"
            )));
        }
        params.validate("controller")?;
        let bl = params.boundary_layer;
        let law = match params.kind {
            ControllerKind::FixedTime => Law::Ntsm(ntsm::Ntsm {
                surface: PatchedSurface::new(
                    params.surface,
                    params.exponent_form,
                    params.upsilon,
                    params.iota,
                    "controller.",
                )?,
                reaching: params.reaching,
                form: params.exponent_form,
                eta: params.eta_tilde,
                boundary_layer: bl,
            }),
            ControllerKind::Ref1 => Law::Tian(tian::Tian {
                p: params.ref1.clone(),
                boundary_layer: bl,
                adt_d: vec![0.0; n],
            }),
            ControllerKind::Ref2 => Law::Chen(chen::Chen {
                p: params.ref2.clone(),
                boundary_layer: bl,
                state: vec![0.0; 2 * n],
            }),
            ControllerKind::Pd => Law::Pd(pd::Pd {
                kp: params.kp,
                kd: params.kd,
            }),
        };
        Ok(Controller {
            kind: params.kind,
            model,
            law,
            solver: DdtSolver::new(n),
            torque_limit: params.torque_limit,
            adt: vec![0.0; n],
            big_u: vec![0.0; n],
            s: vec![0.0; n],
            guarded: 0,
            fast_math: true,
        })
    }

    /// The law this controller runs.
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.s.len()
    }

    /// Always false (`n >= 1`); present for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        self.s.is_empty()
    }

    /// Zero the integral states (reference 2) and the stored sliding variable.
    pub fn reset(&mut self) {
        if let Law::Chen(c) = &mut self.law {
            c.state.fill(0.0);
        }
        self.s.fill(0.0);
        self.guarded = 0;
    }

    /// Evaluate the control law once (called only at events; the caller holds `u` in between).
    /// Writes joint torques `u` (N·m, length n). No allocation.
    pub fn compute(&mut self, inp: &ControlInput, u: &mut [f64]) {
        let n = self.s.len();
        debug_assert!(
            inp.phi.len() == n
                && inp.v_phi.len() == n
                && inp.d_hat.len() == n
                && inp.phi_d.len() == n
                && inp.phi_d_dot.len() == n
                && inp.phi_d_ddot.len() == n
                && u.len() == n
        );
        adt_mul(inp.phi, &mut self.adt);
        self.guarded = match &mut self.law {
            Law::Ntsm(l) => {
                let (adt, model) = (&self.adt, &self.model);
                #[cfg(x86_simd)]
                if self.fast_math && crate::plant::dispatch::active().fma() {
                    // SAFETY: a thread runs an FMA path only where the CPU has AVX2 and FMA
                    unsafe {
                        ntsm_lanes::desired_fma(l, inp, adt, model, &mut self.big_u, &mut self.s)
                    }
                } else {
                    l.desired(inp, adt, model, &mut self.big_u, &mut self.s)
                }
                #[cfg(not(x86_simd))]
                l.desired(inp, adt, model, &mut self.big_u, &mut self.s)
            }
            Law::Tian(l) => l.desired(inp, &self.adt, &self.model, &mut self.big_u, &mut self.s),
            Law::Chen(l) => {
                l.desired(inp, &self.adt, &self.model, &mut self.big_u, &mut self.s);
                0
            }
            Law::Pd(l) => {
                l.desired(inp, &self.adt, &self.model, &mut self.big_u, &mut self.s);
                0
            }
        };
        self.solver.solve(&self.big_u, u);
        if self.torque_limit > 0.0 {
            let lim = self.torque_limit;
            for x in u.iter_mut() {
                *x = x.clamp(-lim, lim);
            }
        }
    }

    /// The desired `U = (D D^T) u` of the last evaluation (before clipping), N·m.
    pub fn desired_big_u(&self) -> &[f64] {
        &self.big_u
    }

    /// The sliding variable of the last evaluation (length n, rad/s): `s` of (31) for the
    /// proposed law, `s` of (44) for reference 1, `s_2` of (47) for reference 2, and the
    /// composite error `e' + (k_p/k_d) e` for the PD law. Zeros after `new`/`reset`.
    pub fn sliding(&self) -> &[f64] {
        &self.s
    }

    /// Restore the sliding variable of the last evaluation (save/restore; same length).
    pub fn set_sliding(&mut self, s: &[f64]) {
        self.s.copy_from_slice(s);
    }

    /// Share of joints, in [0, 1], whose error lay inside the law's singularity patch or guard
    /// at the last evaluation: the proposed law's C^1 patch (`|e| < upsilon`), reference 1's
    /// floor in `g'(e)` (`|e| < e_floor`, derived form only: the printed (45) has no `g'`).
    /// Always 0 for reference 2 (no singular term: `G(e_2)` of (47) is integrated, never
    /// differentiated) and the PD law. 0 after `new`/`reset`.
    pub fn guard_share(&self) -> f64 {
        self.guarded as f64 / self.s.len() as f64
    }

    /// The number of guarded joints of the last evaluation (save/restore).
    pub fn guarded(&self) -> usize {
        self.guarded
    }

    /// Restore [`Controller::guarded`]; values above the joint count are an error.
    pub fn set_guarded(&mut self, guarded: usize) -> Result<()> {
        if guarded > self.s.len() {
            return Err(Error::Invalid(format!(
                "controller guarded-joint count must be <= {}, got {guarded}",
                self.s.len()
            )));
        }
        self.guarded = guarded;
        Ok(())
    }

    /// The dynamic state for save/restore: reference 2's `[s_1 (n, rad·s), I (n, rad/s)]`;
    /// empty for the other laws.
    pub fn state(&self) -> &[f64] {
        match &self.law {
            Law::Chen(c) => &c.state,
            _ => &[],
        }
    }

    /// Restore a state obtained from [`Controller::state`] (same length, finite values).
    pub fn set_state(&mut self, state: &[f64]) -> Result<()> {
        let want = self.state().len();
        if state.len() != want || state.iter().any(|x| !x.is_finite()) {
            return Err(Error::Invalid(format!(
                "controller state must have {want} finite values, got {} values",
                state.len()
            )));
        }
        if let Law::Chen(c) = &mut self.law {
            c.state.copy_from_slice(state);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::linalg::ddt_mul;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    const N_J: usize = 9;
    const ALPHA: f64 = 0.06;
    const OMEGA: f64 = PI / 2.0;
    const BETA: f64 = PI / 3.0;
    const V_T: f64 = 0.1;

    fn model() -> JointModel {
        JointModel::from_coefficients(1.0, 3.0, 0.5, 0.14)
    }

    fn dist(t: f64) -> f64 {
        0.5 * (0.5 * t).sin() + 0.1
    }

    fn reference(t: f64, pd: &mut [f64], pdd: &mut [f64], pddd: &mut [f64]) {
        for j in 0..pd.len() {
            let a = OMEGA * t + j as f64 * BETA;
            pd[j] = ALPHA * a.sin();
            pdd[j] = ALPHA * OMEGA * a.cos();
            pddd[j] = -ALPHA * OMEGA * OMEGA * a.sin();
        }
    }

    /// Joint dynamics of (1) with constant v_t: x = [phi, v_phi].
    fn plant(t: f64, x: &[f64], u: &[f64], with_d: bool, out: &mut [f64]) {
        let n = u.len();
        let jm = model();
        let mut adt = vec![0.0; n];
        let mut du = vec![0.0; n];
        adt_mul(&x[..n], &mut adt);
        ddt_mul(u, &mut du);
        let d = if with_d { dist(t) } else { 0.0 };
        for i in 0..n {
            out[i] = x[n + i];
            out[n + i] =
                -(jm.c_n / jm.m) * x[n + i] + (jm.c_p / jm.m) * V_T * adt[i] + du[i] / jm.m + d;
        }
    }

    struct Run {
        rms_e: f64,
        max_e_late: f64,
        max_u: f64,
        rms_u_late: f64,
        t_settle: f64,
    }

    #[derive(Clone, Copy, PartialEq)]
    enum DHat {
        True,
        Zero,
    }

    /// RK4 at dt = 1 ms with u held over each step, control evaluated every step, 10 s.
    fn simulate(params: &ControllerParams, with_d: bool, dhat: DHat) -> Run {
        let n = N_J;
        let dt = 1e-3;
        let steps = 10_000_u32;
        let mut c = Controller::new(n, params, model()).unwrap();
        let mut x = vec![0.0; 2 * n]; // start at rest, phi = 0
        let (mut pd, mut pdd, mut pddd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut u = vec![0.0; n];
        let mut d_hat = vec![0.0; n];
        let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
            vec![0.0; 2 * n],
            vec![0.0; 2 * n],
            vec![0.0; 2 * n],
            vec![0.0; 2 * n],
            vec![0.0; 2 * n],
        );
        let (mut se, mut cnt, mut max_e, mut max_u, mut su) = (0.0, 0usize, 0.0f64, 0.0f64, 0.0);
        let mut t_settle = 0.0;
        for k in 0..steps {
            let t = f64::from(k) * dt;
            reference(t, &mut pd, &mut pdd, &mut pddd);
            let dh = if with_d && dhat == DHat::True {
                dist(t)
            } else {
                0.0
            };
            d_hat.fill(dh);
            let inp = ControlInput {
                phi: &x[..n],
                v_phi: &x[n..],
                d_hat: &d_hat,
                phi_d: &pd,
                phi_d_dot: &pdd,
                phi_d_ddot: &pddd,
                v_t: V_T,
                dt_since_last: if k == 0 { 0.0 } else { dt },
            };
            c.compute(&inp, &mut u);
            assert!(u.iter().all(|v| v.is_finite()));
            if t >= 5.0 {
                for i in 0..n {
                    let e = x[i] - pd[i];
                    se += e * e;
                    su += u[i] * u[i];
                    cnt += 1;
                    max_e = max_e.max(e.abs());
                }
            }
            max_u = u.iter().fold(max_u, |a, v| a.max(v.abs()));
            if (0..n).any(|i| (x[i] - pd[i]).abs() > 0.1 * ALPHA) {
                t_settle = t + dt;
            }
            plant(t, &x, &u, with_d, &mut k1);
            for i in 0..2 * n {
                tmp[i] = x[i] + 0.5 * dt * k1[i];
            }
            plant(t + 0.5 * dt, &tmp, &u, with_d, &mut k2);
            for i in 0..2 * n {
                tmp[i] = x[i] + 0.5 * dt * k2[i];
            }
            plant(t + 0.5 * dt, &tmp, &u, with_d, &mut k3);
            for i in 0..2 * n {
                tmp[i] = x[i] + dt * k3[i];
            }
            plant(t + dt, &tmp, &u, with_d, &mut k4);
            for i in 0..2 * n {
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        Run {
            rms_e: (se / cnt as f64).sqrt(),
            max_e_late: max_e,
            max_u,
            rms_u_late: (su / cnt as f64).sqrt(),
            t_settle,
        }
    }

    fn params(kind: ControllerKind) -> ControllerParams {
        ControllerParams {
            kind,
            ..ControllerParams::default()
        }
    }

    // (min, max) of the closed-loop RMS error of the printed forms in
    // `printed_forms_run_and_differ_from_the_default_forms` (measured in the comments)
    const PRINTED_FT_RMS: (f64, f64) = (0.0, 2e-8); // 4.1e-9
    const PRINTED_REF1_RMS: (f64, f64) = (3e-3, 1e-2); // 5.8e-3: + d_hat doubles d
    const PRINTED_REF1M_RMS: (f64, f64) = (0.0, 2e-4); // 3.8e-5
    const PRINTED_REF2_RMS: (f64, f64) = (0.0, 8e-4); // 4.0e-4

    const SMC: [ControllerKind; 3] = [
        ControllerKind::FixedTime,
        ControllerKind::Ref1,
        ControllerKind::Ref2,
    ];

    /// Print the comparison table of docs/model.md §6 (about 2 s in debug builds):
    /// `cargo test --lib controller::tests::comparison_table -- --ignored --nocapture`.
    #[test]
    #[ignore = "prints the documentation table; slow in debug builds"]
    fn comparison_table() {
        for kind in [
            ControllerKind::FixedTime,
            ControllerKind::Ref1,
            ControllerKind::Ref2,
            ControllerKind::Pd,
        ] {
            for (wd, dh, eta, bl) in [
                (false, DHat::Zero, 0.2, 0.0),
                (true, DHat::True, 0.2, 0.0),
                (true, DHat::Zero, 0.2, 0.0),
                (true, DHat::Zero, 0.7, 0.0),
                (true, DHat::Zero, 0.7, 0.01),
            ] {
                let mut p = params(kind);
                p.eta_tilde = eta;
                p.ref1.eta = eta;
                p.ref2.eta = eta;
                p.boundary_layer = bl;
                let r = simulate(&p, wd, dh);
                assert!(r.rms_e < 0.03 && r.max_u < 20.0);
                eprintln!(
                    "| {kind:?} | d={wd} | d_hat=d: {} | eta {eta} | bl {bl} | rms_e {:.2e} | \
                     max_e {:.2e} | t10% {:.2} s | max_u {:.2} | rms_u {:.2} |",
                    dh == DHat::True,
                    r.rms_e,
                    r.max_e_late,
                    r.t_settle,
                    r.max_u,
                    r.rms_u_late
                );
            }
        }
    }

    #[test]
    fn proposed_tracks_with_ideal_and_without_disturbance_estimate() {
        let p = params(ControllerKind::FixedTime);
        let ideal = simulate(&p, true, DHat::True);
        assert!(ideal.rms_e < 1e-6, "rms {}", ideal.rms_e); // measured 1.05e-7
        assert!(ideal.t_settle < 1.0, "settle {}", ideal.t_settle); // measured 0.43 s
        assert!(ideal.max_u < 12.0 && ideal.rms_u_late < 4.0); // measured 8.7, 2.85
        let blind = simulate(&p, true, DHat::Zero);
        assert!(blind.rms_e < 2e-3, "rms {}", blind.rms_e); // measured 7.6e-4
    }

    #[test]
    fn ref1_tracks_with_ideal_and_without_disturbance_estimate() {
        let p = params(ControllerKind::Ref1);
        let ideal = simulate(&p, true, DHat::True);
        assert!(ideal.rms_e < 1e-5, "rms {}", ideal.rms_e);
        assert!(ideal.t_settle < 1.0, "settle {}", ideal.t_settle);
        assert!(ideal.max_u < 12.0 && ideal.rms_u_late < 4.0);
        let blind = simulate(&p, true, DHat::Zero);
        assert!(blind.rms_e < 3e-3, "rms {}", blind.rms_e);
    }

    #[test]
    fn ref2_tracks_with_ideal_and_without_disturbance_estimate() {
        let p = params(ControllerKind::Ref2);
        let ideal = simulate(&p, true, DHat::True);
        // the integral mode of (47) decays at 1/s at best (k_7 = 2): slower than the others
        assert!(ideal.rms_e < 1e-3, "rms {}", ideal.rms_e);
        assert!(ideal.t_settle < 4.0, "settle {}", ideal.t_settle);
        assert!(ideal.max_u < 12.0 && ideal.rms_u_late < 4.0);
        let blind = simulate(&p, true, DHat::Zero);
        assert!(blind.rms_e < 3e-3, "rms {}", blind.rms_e);
    }

    #[test]
    fn pd_tracks_without_disturbance_and_leaves_d_over_kp_error_with_it() {
        let p = params(ControllerKind::Pd);
        let clean = simulate(&p, false, DHat::Zero);
        assert!(clean.rms_e < 1e-4, "rms {}", clean.rms_e); // measured 7.2e-6
        assert!(clean.t_settle < 2.0, "settle {}", clean.t_settle);
        let dist = simulate(&p, true, DHat::True);
        // no compensation: e ~ d / k_p (d up to 0.6) -> measured rms 1.45e-2
        assert!(dist.rms_e > 5e-3 && dist.rms_e < 2e-2, "rms {}", dist.rms_e);
    }

    #[test]
    fn boundary_layer_option_tracks() {
        let mut p = params(ControllerKind::FixedTime);
        p.boundary_layer = 0.01;
        p.eta_tilde = 0.7;
        let r = simulate(&p, true, DHat::Zero);
        assert!(r.rms_e < 1e-3, "rms {}", r.rms_e);
        assert_eq!(switching(0.003, 0.01), 0.3);
        assert_eq!(switching(-0.5, 0.01), -1.0);
        assert_eq!(switching(-0.5, 0.0), -1.0);
        assert_eq!(switching(0.0, 0.0), 0.0);
    }

    /// Random admissible state for the reaching-law checks: per joint an error `e` with
    /// `|e|` in [2e-3, 0.3] (outside ref1's e_floor) and a rate error.
    fn state_from(seed: &[f64], t: f64) -> (Vec<f64>, Vec<f64>) {
        let n = N_J;
        let (mut pd, mut pdd, mut pddd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        reference(t, &mut pd, &mut pdd, &mut pddd);
        let mut phi = vec![0.0; n];
        let mut v = vec![0.0; n];
        for i in 0..n {
            let r = seed[2 * i];
            let mag = 2e-3 + 0.298 * r.abs();
            phi[i] = pd[i] + mag.copysign(r);
            v[i] = pdd[i] + seed[2 * i + 1];
        }
        (phi, v)
    }

    /// s' from a forward difference along the true model (1) with the computed u, and the
    /// value the law's reaching law predicts. Returns (fd, predicted, s) per joint.
    fn reaching_check(
        p: &ControllerParams,
        seed: &[f64],
        t: f64,
        dh_off: f64,
    ) -> Vec<(f64, f64, f64)> {
        let n = N_J;
        let jm = model();
        let mut c = Controller::new(n, p, jm).unwrap();
        let (phi, v) = state_from(seed, t);
        let (mut pd, mut pdd, mut pddd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        reference(t, &mut pd, &mut pdd, &mut pddd);
        let d_hat = vec![dist(t) - dh_off; n];
        let mut u = vec![0.0; n];
        // give ref2 non-zero integrals first
        if p.kind == ControllerKind::Ref2 {
            let st: Vec<f64> = (0..2 * n)
                .map(|i| 0.05 * seed[(7 * i) % seed.len()])
                .collect();
            c.set_state(&st).unwrap();
        }
        let inp = ControlInput {
            phi: &phi,
            v_phi: &v,
            d_hat: &d_hat,
            phi_d: &pd,
            phi_d_dot: &pdd,
            phi_d_ddot: &pddd,
            v_t: V_T,
            dt_since_last: 0.0,
        };
        c.compute(&inp, &mut u);
        let s0 = c.sliding().to_vec();
        let mut x = phi.clone();
        x.extend_from_slice(&v);
        let mut xd = vec![0.0; 2 * n];
        plant(t, &x, &u, true, &mut xd);
        let delta = 1e-7;
        let x1: Vec<f64> = x.iter().zip(&xd).map(|(a, b)| a + delta * b).collect();
        let (mut pd1, mut pdd1, mut pddd1) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        reference(t + delta, &mut pd1, &mut pdd1, &mut pddd1);
        let mut c1 = c.clone();
        let inp1 = ControlInput {
            phi: &x1[..n],
            v_phi: &x1[n..],
            d_hat: &d_hat,
            phi_d: &pd1,
            phi_d_dot: &pdd1,
            phi_d_ddot: &pddd1,
            v_t: V_T,
            dt_since_last: delta,
        };
        c1.compute(&inp1, &mut u);
        let s1 = c1.sliding();
        let sw = |s: f64| switching(s, p.boundary_layer);
        (0..n)
            .map(|i| {
                let s = s0[i];
                let fd = (s1[i] - s) / delta;
                let pred = match p.kind {
                    ControllerKind::FixedTime => {
                        -p.reaching.form_apply(s, p.exponent_form)
                            - p.eta_tilde / jm.m * sw(s)
                            - jm.c_n / jm.m * s
                            + dh_off
                    }
                    ControllerKind::Ref1 => {
                        let e = phi[i] - inp.phi_d[i];
                        -p.ref1.reaching(s, e) - p.ref1.eta / jm.m * sw(s) - jm.c_n / jm.m * s
                            + dh_off
                    }
                    ControllerKind::Ref2 => {
                        -p.ref2.k_8 / jm.m * s - p.ref2.eta / jm.m * sw(s) + dh_off
                    }
                    // PD: s = e' + (kp/kd) e obeys s' = -kd e' - kp e + (kp/kd) e' + d
                    ControllerKind::Pd => {
                        let e = phi[i] - inp.phi_d[i];
                        let ed = v[i] - inp.phi_d_dot[i];
                        -p.kd * ed - p.kp * e + p.kp / p.kd * ed + dist(t)
                    }
                };
                (fd, pred, s)
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// In the ideal case (exact model and states) each sliding variable obeys its reaching
        /// law plus the estimation error `d - d_hat`: the sign check of the derivations.
        #[test]
        fn sliding_variables_obey_their_reaching_laws(
            seed in proptest::collection::vec(-1.0f64..1.0, 2 * N_J),
            t in 0.0f64..10.0,
            dh_off in -0.3f64..0.3,
            kind_i in 0usize..4,
            bl in prop_oneof![Just(0.0), Just(0.05)],
            printed in any::<bool>(),
        ) {
            let kind = [
                ControllerKind::FixedTime,
                ControllerKind::Ref1,
                ControllerKind::Ref2,
                ControllerKind::Pd,
            ][kind_i];
            let mut p = params(kind);
            p.boundary_layer = bl;
            if printed {
                p.exponent_form = ExponentForm::Printed;
            }
            for (fd, pred, s) in reaching_check(&p, &seed, t, dh_off) {
                if bl == 0.0 && s.abs() < 1e-4 {
                    continue; // sign(s) may flip within the difference step
                }
                let tol = 1e-4 * pred.abs().max(1.0);
                prop_assert!((fd - pred).abs() < tol, "{kind:?}: fd {fd} vs law {pred} (s = {s})");
            }
        }
    }

    /// The printed forms of (36), (45), (48) run in closed loop (10 s, `d` on, `d_hat = d`)
    /// and differ from the default forms; the RMS error after 5 s lies in the measured band
    /// (`cargo test --release -p usr_core printed_forms -- --nocapture` prints it). Measured:
    /// proposed printed 4.1e-9 rad (max `u` 190 N·m: `h'(e) e'` with `Xi` = 1600 1/s when `e`
    /// crosses 0 in the transient), ref1 printed 5.8e-3 (never within 10 % of the amplitude:
    /// `+ d_hat` doubles the disturbance), ref1 printed with `- d_hat` 3.8e-5, ref2 printed
    /// 4.0e-4 (derived 4.1e-4).
    #[test]
    fn printed_forms_run_and_differ_from_the_default_forms() {
        let variants: [(&str, ControllerParams, (f64, f64)); 4] = [
            (
                "fixed_time printed",
                ControllerParams {
                    exponent_form: ExponentForm::Printed,
                    ..params(ControllerKind::FixedTime)
                },
                PRINTED_FT_RMS,
            ),
            (
                "ref1 printed",
                {
                    let mut p = params(ControllerKind::Ref1);
                    p.ref1.form = Ref1Form::Printed;
                    p
                },
                PRINTED_REF1_RMS,
            ),
            (
                "ref1 printed_minus_dhat",
                {
                    let mut p = params(ControllerKind::Ref1);
                    p.ref1.form = Ref1Form::PrintedMinusDhat;
                    p
                },
                PRINTED_REF1M_RMS,
            ),
            (
                "ref2 printed",
                {
                    let mut p = params(ControllerKind::Ref2);
                    p.ref2.form = Ref2Form::Printed;
                    p
                },
                PRINTED_REF2_RMS,
            ),
        ];
        for (name, p, (rms_min, rms_max)) in variants {
            let r = simulate(&p, true, DHat::True);
            let base = simulate(&params(p.kind), true, DHat::True);
            eprintln!(
                "{name}: rms_e {:.3e} (default form {:.3e}), max_e {:.3e}, t10% {:.2}, max_u {:.2}",
                r.rms_e, base.rms_e, r.max_e_late, r.t_settle, r.max_u
            );
            assert!(
                r.rms_e.is_finite() && r.rms_e >= rms_min && r.rms_e < rms_max,
                "{name}: {}",
                r.rms_e
            );
            assert!(r.rms_e != base.rms_e, "{name}: same as the default form");
            assert_ne!(one_eval(&p), one_eval(&params(p.kind)), "{name}");
        }
    }

    #[test]
    fn guard_share_counts_joints_inside_the_patch_or_floor() {
        let n = N_J;
        let (mut pd, mut pdd, mut pddd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        reference(0.3, &mut pd, &mut pdd, &mut pddd);
        // errors: joints 0-2 at 1e-5 rad, the rest at 0.02 rad
        let phi: Vec<f64> = (0..n)
            .map(|i| pd[i] + if i < 3 { 1e-5 } else { 0.02 })
            .collect();
        let zero = vec![0.0; n];
        let inp = ControlInput {
            phi: &phi,
            v_phi: &pdd,
            d_hat: &zero,
            phi_d: &pd,
            phi_d_dot: &pdd,
            phi_d_ddot: &pddd,
            v_t: V_T,
            dt_since_last: 0.0,
        };
        let mut u = vec![0.0; n];
        let share = |p: &ControllerParams| {
            let mut c = Controller::new(n, p, model()).unwrap();
            assert_eq!(c.guard_share(), 0.0);
            c.compute(&inp, &mut u.clone());
            let s = c.guard_share();
            c.reset();
            assert_eq!(c.guard_share(), 0.0);
            s
        };
        let mut ft = params(ControllerKind::FixedTime);
        ft.upsilon = 1e-4;
        assert_eq!(share(&ft), 3.0 / n as f64);
        ft.upsilon = 0.05;
        assert_eq!(share(&ft), 1.0);
        let mut r1 = params(ControllerKind::Ref1);
        assert_eq!(share(&r1), 3.0 / n as f64); // e_floor = 1e-3
        r1.ref1.form = Ref1Form::Printed; // no g'(e): no guard
        assert_eq!(share(&r1), 0.0);
        assert_eq!(share(&params(ControllerKind::Ref2)), 0.0);
        assert_eq!(share(&params(ControllerKind::Pd)), 0.0);
        let mut c = Controller::new(n, &params(ControllerKind::FixedTime), model()).unwrap();
        c.compute(&inp, &mut u);
        assert!(c.set_guarded(n + 1).is_err());
        c.set_guarded(2).unwrap();
        assert_eq!(c.guarded(), 2);
    }

    #[test]
    fn validation_names_the_field() {
        assert!(ControllerParams::default().validate("controller").is_ok());
        let d = ControllerParams::default;
        let mut cases: Vec<(ControllerParams, &str)> = Vec::new();
        let mut p = d();
        p.surface.q = 0.95;
        cases.push((p, "controller.surface.q"));
        let mut p = d();
        p.reaching.p = 0.5;
        cases.push((p, "controller.reaching.p"));
        cases.push((
            ControllerParams {
                upsilon: 1.0,
                ..d()
            },
            "controller.upsilon",
        ));
        cases.push((ControllerParams { iota: 2.5, ..d() }, "controller.iota"));
        cases.push((
            ControllerParams {
                eta_tilde: -0.1,
                ..d()
            },
            "controller.eta_tilde",
        ));
        cases.push((
            ControllerParams {
                boundary_layer: f64::NAN,
                ..d()
            },
            "controller.boundary_layer",
        ));
        let mut p = d();
        p.ref1.a_2 = 1.2;
        cases.push((p, "controller.ref1.a_2"));
        let mut p = d();
        p.ref2.k_6 = 1.5;
        cases.push((p, "controller.ref2.k_6"));
        // the printed exponent form needs 2 q k > 1 (q k = 0.48 is admissible for Lemma 4)
        let mut p = d();
        p.exponent_form = ExponentForm::Printed;
        p.reaching.q = 0.4;
        cases.push((p, "controller.reaching.q"));
        let mut p = d();
        p.exponent_form = ExponentForm::Printed;
        p.surface.lam_in_rule = crate::control::fixed_time::LamInRule::Explicit;
        p.surface.lam_in = 0.2;
        cases.push((p, "controller.surface.lam_in"));
        cases.push((ControllerParams { kp: 0.0, ..d() }, "controller.kp"));
        cases.push((ControllerParams { kd: -5.0, ..d() }, "controller.kd"));
        cases.push((
            ControllerParams {
                torque_limit: -1.0,
                ..d()
            },
            "controller.torque_limit",
        ));
        for (p, field) in cases {
            let e = p.validate("controller").unwrap_err().to_string();
            assert!(e.starts_with(&format!("{field}:")), "{e}");
            // and construction reports the same error
            let e2 = Controller::new(3, &p, model()).unwrap_err().to_string();
            assert_eq!(e, e2);
        }
        assert!(Controller::new(0, &d(), model()).is_err());
        let bad = JointModel { m: 0.0, ..model() };
        assert!(Controller::new(3, &d(), bad).is_err());
    }

    #[test]
    fn config_section_round_trips_and_rejects_unknown_keys() {
        let p: ControllerParams = serde_json::from_str(
            r#"{"kind": "ref2", "upsilon": 0.02, "ref2": {"k_8": 5.0}, "surface": {"l_1": 3.0}}"#,
        )
        .unwrap();
        assert_eq!(p.kind, ControllerKind::Ref2);
        assert_eq!(p.ref2.k_8, 5.0);
        assert_eq!(p.ref2.k_7, Ref2Params::default().k_7);
        assert_eq!(p.surface.l_1, 3.0);
        let back: ControllerParams =
            serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        for k in ["fixed_time", "ref1", "pd"] {
            let q: ControllerParams =
                serde_json::from_str(&format!(r#"{{"kind": "{k}"}}"#)).unwrap();
            assert_eq!(serde_json::to_value(q.kind).unwrap(), k);
        }
        let p: ControllerParams = serde_json::from_str(
            r#"{"exponent_form": "printed", "ref1": {"form": "printed_minus_dhat"},
                "ref2": {"form": "printed"}}"#,
        )
        .unwrap();
        assert_eq!(p.exponent_form, ExponentForm::Printed);
        assert_eq!(p.ref1.form, Ref1Form::PrintedMinusDhat);
        assert_eq!(p.ref2.form, Ref2Form::Printed);
        let d = ControllerParams::default();
        assert_eq!(d.exponent_form, ExponentForm::Lemma4);
        assert_eq!(d.ref1.form, Ref1Form::Derived);
        assert_eq!(d.ref2.form, Ref2Form::Derived);
        for bad in [
            r#"{"exponent_form": "paper"}"#,
            r#"{"ref1": {"form": "typeset"}}"#,
            r#"{"ref2": {"form": "printed_minus_dhat"}}"#,
        ] {
            assert!(
                serde_json::from_str::<ControllerParams>(bad).is_err(),
                "{bad}"
            );
        }
        assert!(serde_json::from_str::<ControllerParams>(r#"{"eta": 1.0}"#).is_err());
        assert!(serde_json::from_str::<ControllerParams>(r#"{"ref1": {"k_8": 1.0}}"#).is_err());
    }

    fn one_eval(p: &ControllerParams) -> Vec<f64> {
        let n = N_J;
        let mut c = Controller::new(n, p, model()).unwrap();
        let (mut pd, mut pdd, mut pddd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        reference(0.0, &mut pd, &mut pdd, &mut pddd);
        let zero = vec![0.0; n];
        let d_hat = vec![0.6; n];
        let inp = ControlInput {
            phi: &zero,
            v_phi: &zero,
            d_hat: &d_hat,
            phi_d: &pd,
            phi_d_dot: &pdd,
            phi_d_ddot: &pddd,
            v_t: V_T,
            dt_since_last: 0.0,
        };
        let mut u = vec![0.0; n];
        c.compute(&inp, &mut u);
        u
    }

    #[test]
    fn torque_limit_clips_each_joint() {
        for kind in [SMC[0], SMC[1], SMC[2], ControllerKind::Pd] {
            let free = one_eval(&params(kind));
            let lim = 1.0;
            assert!(free.iter().any(|x| x.abs() > lim), "{kind:?}: {free:?}");
            let clipped = one_eval(&ControllerParams {
                torque_limit: lim,
                ..params(kind)
            });
            for (a, b) in free.iter().zip(&clipped) {
                assert_eq!(*b, a.clamp(-lim, lim));
            }
        }
    }

    #[test]
    fn ref2_state_save_restore_and_reset() {
        let n = N_J;
        let p = params(ControllerKind::Ref2);
        let mut c = Controller::new(n, &p, model()).unwrap();
        assert_eq!(c.kind(), ControllerKind::Ref2);
        assert_eq!(c.len(), n);
        let (mut pd, mut pdd, mut pddd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let zero = vec![0.0; n];
        let mut u = vec![0.0; n];
        let mut run = |c: &mut Controller, t0: usize, steps: usize| -> Vec<f64> {
            for k in t0..t0 + steps {
                reference(k as f64 * 0.01, &mut pd, &mut pdd, &mut pddd);
                let inp = ControlInput {
                    phi: &zero,
                    v_phi: &zero,
                    d_hat: &zero,
                    phi_d: &pd,
                    phi_d_dot: &pdd,
                    phi_d_ddot: &pddd,
                    v_t: V_T,
                    dt_since_last: 0.01,
                };
                c.compute(&inp, &mut u);
            }
            u.clone()
        };
        run(&mut c, 0, 10);
        let saved = c.state().to_vec();
        assert_eq!(saved.len(), 2 * n);
        assert!(saved.iter().any(|x| *x != 0.0));
        let a = run(&mut c, 10, 5);
        c.set_state(&saved).unwrap();
        let b = run(&mut c, 10, 5);
        assert_eq!(a, b);
        assert!(c.set_state(&saved[1..]).is_err());
        c.reset();
        assert!(c.state().iter().all(|x| *x == 0.0));
        assert!(c.sliding().iter().all(|x| *x == 0.0));
        // algebraic laws have no state
        let mut f = Controller::new(n, &params(ControllerKind::FixedTime), model()).unwrap();
        assert!(f.state().is_empty());
        assert!(f.set_state(&[]).is_ok());
        assert!(f.set_state(&[1.0]).is_err());
    }
}
