//! The lateral-undulation gait (Eq. 2) and the head suppression function (Eq. 27), combined into
//! the desired joint angles of Eq. 28.
//!
//! Numbering: joint vectors use the MODEL's numbering (0-based index `j` here, joint `j` joins
//! links `j` and `j + 1`, the head is the last link). The gait phase of joint `j` is `j beta`
//! (Eq. 2's `(j - 1) beta` with 1-based `j`): a crest at `psi + j beta = const` moves to smaller
//! `j` as `psi` grows, i.e. from the head toward the tail, which makes the model swim head-first.
//! The suppression function counts joints from the head (paper index `i = 1..N-1`, `i = 1` the
//! head joint), so model joint `j` (0-based) gets the weight `Omega(n - j)`, `n = N - 1`.

use crate::error::{Range, Result};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, TAU};

/// Parameters of the sinusoidal gait of Eq. 2 (config section `gait`), defaults from Table 4.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaitParams {
    /// Amplitude `alpha` (rad). Table 4: 0.06. Allowed [0, 0.5].
    pub alpha: f64,
    /// Angular frequency `omega` (rad/s). Table 4: pi/2. Allowed (0, 20].
    pub omega: f64,
    /// Phase shift between neighbouring joints `beta` (rad). Table 4: pi/3. Allowed [0, 2 pi].
    pub beta: f64,
    /// Time constant (s) with which the reference moves to new `alpha`, `beta` and suppression
    /// weights after a parameter change between steps (first-order: the effective value `x_e`
    /// follows `x_e' = (x - x_e) / smoothing_tau`), so an agent's decisions never make the joint
    /// references jump. 0 applies changes at once. The gait phase is integrated (`psi' = omega`),
    /// so `omega` needs no smoothing. Not in the paper (its parameters are constant, and after a
    /// reset the effective values equal the configured ones). Default 0.25 s, allowed [0, 10].
    pub smoothing_tau: f64,
}

impl Default for GaitParams {
    fn default() -> Self {
        Self {
            alpha: 0.06,
            omega: FRAC_PI_2,
            beta: FRAC_PI_3,
            smoothing_tau: 0.25,
        }
    }
}

impl GaitParams {
    /// Allowed `alpha`, rad.
    pub const ALPHA_RANGE: Range = Range::closed(0.0, 0.5);
    /// Allowed `omega`, rad/s.
    pub const OMEGA_RANGE: Range = Range::open_closed(0.0, 20.0);
    /// Allowed `beta`, rad.
    pub const BETA_RANGE: Range = Range::closed(0.0, TAU);
    /// Allowed `smoothing_tau`, s.
    pub const SMOOTHING_TAU_RANGE: Range = Range::closed(0.0, 10.0);

    /// Check every field against its allowed range.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        Self::ALPHA_RANGE.check(&format!("{prefix}.alpha"), self.alpha)?;
        Self::OMEGA_RANGE.check(&format!("{prefix}.omega"), self.omega)?;
        Self::BETA_RANGE.check(&format!("{prefix}.beta"), self.beta)?;
        Self::SMOOTHING_TAU_RANGE.check(&format!("{prefix}.smoothing_tau"), self.smoothing_tau)?;
        Ok(())
    }
}

/// Parameters of the head suppression function of Eq. 27 (config section `suppression`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SuppressionParams {
    /// Apply Eq. 27 (`true`) or use weight 1 on every joint (plain Eq. 2 gait). Default `true`.
    pub enabled: bool,
    /// Sharpness `varsigma` (dimensionless, per joint). Default 2.0, the paper's Webots value.
    /// Allowed (0, 50].
    pub varsigma: f64,
    /// Position `kappa` of the transition, in joints counted from the head (dimensionless).
    /// Default 2.0, the paper's Webots value. Allowed [0, 64].
    pub kappa: f64,
    /// **(reconstruction)** Whether the heading offset `phi_0` is inside the weighted bracket of
    /// Eq. 28 (`true`, the paper's text: `Omega (alpha sin(.) + phi_0)`) or added after the
    /// weight (`false`: `Omega alpha sin(.) + phi_0`, the head joints still steer). Default `true`.
    pub suppress_offset: bool,
}

impl Default for SuppressionParams {
    fn default() -> Self {
        Self {
            enabled: true,
            varsigma: 2.0,
            kappa: 2.0,
            suppress_offset: true,
        }
    }
}

impl SuppressionParams {
    /// Allowed `varsigma`.
    pub const VARSIGMA_RANGE: Range = Range::open_closed(0.0, 50.0);
    /// Allowed `kappa`, joints.
    pub const KAPPA_RANGE: Range = Range::closed(0.0, 64.0);

    /// Check every field against its allowed range.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        Self::VARSIGMA_RANGE.check(&format!("{prefix}.varsigma"), self.varsigma)?;
        Self::KAPPA_RANGE.check(&format!("{prefix}.kappa"), self.kappa)?;
        Ok(())
    }
}

/// Eq. 27: `Omega(i) = 1 - exp(-exp(varsigma (i - kappa)))`, `i` counted from the head
/// (`i = 1` is the head joint, `i = N - 1` the tail joint). About 0 for `i` well below `kappa`,
/// `1 - 1/e` at `i = kappa`, about 1 above it. Dimensionless, in (0, 1].
#[inline]
pub fn suppression(i_from_head: f64, varsigma: f64, kappa: f64) -> f64 {
    1.0 - (-(varsigma * (i_from_head - kappa)).exp()).exp()
}

/// The smoothing state of a [`Gait`] ([`Gait::smoothing_state`]): where the effective gait
/// parameters are on their way to the targets ([`GaitParams::smoothing_tau`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaitSmoothing {
    /// Effective amplitude `alpha`, rad.
    pub alpha_eff: f64,
    /// Effective phase shift `beta`, rad.
    pub beta_eff: f64,
    /// Effective suppression weights `Omega` (Eq. 27), one per joint, dimensionless.
    pub weights_eff: Vec<f64>,
    /// Whether the effective values equal the targets.
    pub settled: bool,
}

/// The desired joint angles of Eq. 28 for one robot: gait parameters plus precomputed
/// per-joint suppression weights.
#[derive(Clone, Debug)]
pub struct Gait {
    params: GaitParams,
    sup: SuppressionParams,
    /// `Omega(n - j)` for model joint `j` (0-based), or 1 when suppression is disabled.
    weights: Vec<f64>,
    /// Effective (smoothed) weights, amplitude and phase shift used by [`Gait::reference`].
    weights_eff: Vec<f64>,
    alpha_eff: f64,
    beta_eff: f64,
    /// Whether the effective values equal the targets (no smoothing work to do).
    settled: bool,
    /// Sines of `psi + j beta` by angle addition from one `sin_cos` of each (true, default), or
    /// one libm `sin_cos` per joint (false, the reference path). See [`Gait::reference`].
    fast_math: bool,
    /// `[beta, sin beta, cos beta]` for the fast path: `beta_eff` changes only while the gait
    /// is smoothing, so its `sin_cos` is kept; [`Gait::reference`] uses it only when its first
    /// entry is `beta_eff` (bit for bit), and otherwise computes `sin_cos` itself.
    beta_sc: [f64; 3],
    /// `[dt, tau, a]`: the smoothing factor `a = 1 - exp(-dt / tau)` of the last
    /// [`Gait::advance`], reused while `dt` and `tau` are unchanged (bit for bit).
    smooth_a: [f64; 3],
    /// Per joint `[W_j alpha, W_j alpha omega, -(W_j alpha omega) omega]` of the effective
    /// values: the products of Eq. 28 that do not depend on the phase, refreshed by every
    /// method that changes `weights_eff`, `alpha_eff` or `omega` ([`Gait::refresh_coefs`]).
    /// [`Gait::reference`] multiplies them by the sines and cosines, which gives the bits of
    /// the products written out (`w * alpha * omega * c` associates as `((w alpha) omega) c`,
    /// and negation commutes with rounding).
    coefs: Vec<[f64; 3]>,
}

impl Gait {
    /// Choose the angle-addition sines (default) or one libm `sin_cos` per joint.
    #[must_use]
    pub fn with_fast_math(mut self, on: bool) -> Self {
        self.fast_math = on;
        self
    }

    /// Gait for `n_joints = N - 1` joints.
    pub fn new(n_joints: usize, gait: &GaitParams, sup: &SuppressionParams) -> Self {
        let mut g = Self {
            params: gait.clone(),
            sup: sup.clone(),
            weights: vec![1.0; n_joints],
            weights_eff: vec![1.0; n_joints],
            alpha_eff: gait.alpha,
            beta_eff: gait.beta,
            fast_math: true,
            settled: true,
            beta_sc: [f64::NAN; 3],
            smooth_a: [f64::NAN; 3],
            coefs: vec![[0.0; 3]; n_joints],
        };
        g.compute_weights();
        g.snap();
        g
    }

    /// Refresh [`Gait::beta_sc`] for the current `beta_eff`.
    fn cache_beta(&mut self) {
        if self.beta_sc[0].to_bits() != self.beta_eff.to_bits() {
            let (s, c) = self.beta_eff.sin_cos();
            self.beta_sc = [self.beta_eff, s, c];
        }
    }

    /// Refresh [`Gait::coefs`] for the current effective weights, amplitude and `omega`.
    fn refresh_coefs(&mut self) {
        let (alpha, omega) = (self.alpha_eff, self.params.omega);
        for (k, &w) in self.coefs.iter_mut().zip(&self.weights_eff) {
            let wa = w * alpha;
            let wao = wa * omega;
            *k = [wa, wao, -(wao * omega)];
        }
    }

    /// Make the effective values equal the targets at once (used at a reset).
    pub fn snap(&mut self) {
        self.weights_eff.copy_from_slice(&self.weights);
        self.alpha_eff = self.params.alpha;
        self.beta_eff = self.params.beta;
        self.settled = true;
        self.cache_beta();
        self.refresh_coefs();
    }

    /// Move the effective amplitude, phase shift and weights towards their targets over `dt` s
    /// (see [`GaitParams::smoothing_tau`]). No allocation.
    pub fn advance(&mut self, dt: f64) {
        // each value one step of the filter, then snapped to its target within 1e-12; `settled`
        // when every gap was below 1e-12 (a NaN gap is ignored, as `f64::max` ignores it)
        #[inline(always)]
        fn blend(a: f64, eff: &mut f64, target: f64, max_gap: &mut f64) {
            *eff += a * (target - *eff);
            let gap = (target - *eff).abs();
            if gap < 1e-12 {
                *eff = target;
            }
            if gap > *max_gap {
                *max_gap = gap;
            }
        }
        if self.settled {
            return;
        }
        let tau = self.params.smoothing_tau;
        let a = if tau <= 0.0 {
            1.0
        } else if self.smooth_a[0].to_bits() == dt.to_bits()
            && self.smooth_a[1].to_bits() == tau.to_bits()
        {
            self.smooth_a[2]
        } else {
            let a = -(-dt / tau).exp_m1();
            self.smooth_a = [dt, tau, a];
            a
        };
        let mut max_gap: f64 = 0.0;
        blend(a, &mut self.alpha_eff, self.params.alpha, &mut max_gap);
        blend(a, &mut self.beta_eff, self.params.beta, &mut max_gap);
        let n = self.weights_eff.len();
        let (eff, target) = (&mut self.weights_eff[..n], &self.weights[..n]);
        for j in 0..n {
            blend(a, &mut eff[j], target[j], &mut max_gap);
        }
        self.settled = max_gap < 1e-12;
        self.cache_beta();
        self.refresh_coefs();
    }

    /// The smoothing state (save/restore).
    pub fn smoothing_state(&self) -> GaitSmoothing {
        GaitSmoothing {
            alpha_eff: self.alpha_eff,
            beta_eff: self.beta_eff,
            weights_eff: self.weights_eff.clone(),
            settled: self.settled,
        }
    }

    /// Restore a smoothing state from [`Gait::smoothing_state`] (`weights_eff` of the same
    /// length).
    pub fn set_smoothing_state(&mut self, s: &GaitSmoothing) {
        self.alpha_eff = s.alpha_eff;
        self.beta_eff = s.beta_eff;
        self.weights_eff.copy_from_slice(&s.weights_eff);
        self.settled = s.settled;
        self.cache_beta();
        self.refresh_coefs();
    }

    /// The effective (smoothed) amplitude, rad.
    pub fn effective_alpha(&self) -> f64 {
        self.alpha_eff
    }

    /// Replace the parameters and the target weights (no allocation); the reference moves to
    /// them with [`GaitParams::smoothing_tau`] as [`Gait::advance`] is called. The target weights are a function of `enabled`, `varsigma` and `kappa` alone: they are
    /// recomputed (Eq. 27) only when one of these changes (bits compared), so setting the same
    /// suppression again costs nothing and gives the same bits.
    pub fn set_params(&mut self, gait: &GaitParams, sup: &SuppressionParams) {
        self.settled = false;
        self.params.clone_from(gait);
        let same = self.sup.enabled == sup.enabled
            && self.sup.varsigma.to_bits() == sup.varsigma.to_bits()
            && self.sup.kappa.to_bits() == sup.kappa.to_bits();
        self.sup.clone_from(sup);
        if !same {
            self.compute_weights();
        }
        self.refresh_coefs();
    }

    /// The target weights of Eq. 27 for the current suppression parameters.
    fn compute_weights(&mut self) {
        let sup = &self.sup;
        let n = self.weights.len();
        for (j, w) in self.weights.iter_mut().enumerate() {
            *w = if sup.enabled {
                suppression((n - j) as f64, sup.varsigma, sup.kappa)
            } else {
                1.0
            };
        }
    }

    /// Current parameters.
    pub fn params(&self) -> (&GaitParams, &SuppressionParams) {
        (&self.params, &self.sup)
    }

    /// Suppression weight `Omega(N - j)` of model joint `j` (0-based index `jj` => paper index
    /// `i = n - jj`), 1.0 when disabled. Dimensionless. These are the targets; the reference uses
    /// their smoothed values (equal to these except shortly after a parameter change).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// `sin_cos(psi)` of the reference: with `fast_math` on the FMA paths the fused kernel
    /// ([`crate::plant::fastmath::fused::sin_cos`], within 2 ulp of libm), else libm.
    #[inline]
    #[cfg_attr(not(x86_simd), allow(clippy::unused_self))] // only the FMA paths read it
    fn phase_sin_cos(&self, psi: f64) -> (f64, f64) {
        #[cfg(x86_simd)]
        if self.fast_math && crate::plant::dispatch::active().fma() {
            // SAFETY: a thread runs an FMA path only where the CPU has AVX2 and FMA
            return unsafe { crate::plant::fastmath::fused::sin_cos_fma(psi) };
        }
        psi.sin_cos()
    }

    /// Eq. 28 with the integrated gait phase `psi` (rad; the robot integrates `psi' = omega`, so
    /// `omega` may change without a jump in the reference):
    ///
    /// `phi_d,j = W_j (alpha sin(psi + j beta) + phi_0)` (0-based `j`; with
    /// `suppress_offset = false`: `W_j alpha sin(psi + j beta) + phi_0`),
    /// `phi_d,j' = W_j alpha omega cos(psi + j beta)`,
    /// `phi_d,j'' = -W_j alpha omega^2 sin(psi + j beta)`.
    ///
    /// `phi_0` (rad, the heading offset of Eq. 26) is treated as constant over the step: its
    /// derivatives are taken as zero, and so is `omega'`. All outputs have length n, in rad,
    /// rad/s and rad/s^2.
    ///
    /// With `fast_math` the sines come from one `sin_cos(psi)` (the fused kernel on the FMA
    /// paths) and one `sin_cos(beta)` by the
    /// angle-addition recurrence `s_(j+1) = s_j cos beta + c_j sin beta`,
    /// `c_(j+1) = c_j cos beta - s_j sin beta`: its rounding error grows by about 1e-15 per
    /// joint (tested against libm, whose own argument `psi + j beta` is rounded to the same
    /// order).
    pub fn reference(
        &self,
        psi: f64,
        phi_0: f64,
        pd: &mut [f64],
        pd_dot: &mut [f64],
        pd_ddot: &mut [f64],
    ) {
        let n = self.coefs.len();
        let (pd, pd_dot, pd_ddot) = (&mut pd[..n], &mut pd_dot[..n], &mut pd_ddot[..n]);
        let (coefs, weights) = (&self.coefs[..], &self.weights_eff[..n]);
        let (alpha, beta) = (self.alpha_eff, self.beta_eff);
        let (sb, cb) = if !self.fast_math {
            (0.0, 0.0)
        } else if self.beta_sc[0].to_bits() == beta.to_bits() {
            (self.beta_sc[1], self.beta_sc[2])
        } else {
            beta.sin_cos()
        };
        let (mut sj, mut cj) = self.phase_sin_cos(psi);
        for j in 0..n {
            let (s, c) = if self.fast_math {
                let sc = (sj, cj);
                (sj, cj) = (sj * cb + cj * sb, cj * cb - sj * sb);
                sc
            } else {
                (psi + j as f64 * beta).sin_cos()
            };
            let [wa, wao, wao2] = coefs[j];
            // phi_d,j = W (alpha s + phi_0) with the offset suppressed, else (W alpha) s + phi_0
            pd[j] = if self.sup.suppress_offset {
                weights[j] * (alpha * s + phi_0)
            } else {
                wa * s + phi_0
            };
            pd_dot[j] = wao * c;
            pd_ddot[j] = wao2 * s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn refs(g: &Gait, psi: f64, phi_0: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = g.weights().len();
        let (mut a, mut b, mut c) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        g.reference(psi, phi_0, &mut a, &mut b, &mut c);
        (a, b, c)
    }

    proptest! {
        #[test]
        fn set_params_weights_equal_a_fresh_gait(
            v1 in 0.01f64..50.0, k1 in 0.0f64..64.0,
            v2 in 0.01f64..50.0, k2 in 0.0f64..64.0,
            en in proptest::bool::ANY, same in proptest::bool::ANY,
        ) {
            let g0 = GaitParams::default();
            let s1 = SuppressionParams { varsigma: v1, kappa: k1, ..Default::default() };
            let s2 = if same {
                s1.clone()
            } else {
                SuppressionParams { varsigma: v2, kappa: k2, enabled: en, ..Default::default() }
            };
            let mut g = Gait::new(9, &g0, &s1);
            g.set_params(&g0, &s2);
            let fresh = Gait::new(9, &g0, &s2);
            let bits = |w: &[f64]| w.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(g.weights()), bits(fresh.weights()));
            // and back again
            g.set_params(&g0, &s1);
            prop_assert_eq!(bits(g.weights()), bits(Gait::new(9, &g0, &s1).weights()));
        }
    }

    /// The kept per-joint products follow every change: right after `set_params` (the
    /// effective amplitude still the old one, `omega` the new) and after the smoothing has
    /// settled, the reference has the bits of a fresh gait in the same effective state.
    #[test]
    fn kept_products_follow_parameter_changes() {
        let bits = |r: (Vec<f64>, Vec<f64>, Vec<f64>)| {
            [r.0, r.1, r.2].map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        };
        let sup = SuppressionParams::default();
        let g0 = GaitParams::default();
        let g1 = GaitParams {
            omega: 2.5,
            alpha: 0.2,
            smoothing_tau: 0.5,
            ..g0.clone()
        };
        let mut g = Gait::new(9, &g0, &sup);
        g.set_params(&g1, &sup);
        // before any advance: alpha is still g0's, omega is g1's
        let same_state = Gait::new(
            9,
            &GaitParams {
                alpha: g0.alpha,
                ..g1.clone()
            },
            &sup,
        );
        assert_eq!(
            bits(refs(&g, 0.7, 0.01)),
            bits(refs(&same_state, 0.7, 0.01))
        );
        // midway through the smoothing the amplitude differs from both ends
        g.advance(0.1);
        assert_ne!(
            bits(refs(&g, 0.7, 0.01)),
            bits(refs(&same_state, 0.7, 0.01))
        );
        for _ in 0..20_000 {
            g.advance(0.01);
        }
        assert_eq!(
            bits(refs(&g, 0.7, 0.01)),
            bits(refs(&Gait::new(9, &g1, &sup), 0.7, 0.01))
        );
    }

    #[test]
    fn suppression_shape() {
        // well before kappa ~ 0, well after ~ 1, exactly 1 - 1/e at kappa
        assert!(suppression(1.0, 5.0, 4.0) < 1e-6);
        assert!(suppression(8.0, 5.0, 4.0) > 1.0 - 1e-6);
        assert!((suppression(4.0, 5.0, 4.0) - (1.0 - (-1.0f64).exp())).abs() < 1e-15);
        // monotone in i
        let mut prev = 0.0;
        for k in 0..100u32 {
            let v = suppression(f64::from(k) * 0.1, 2.0, 2.0);
            assert!(v >= prev && v <= 1.0);
            prev = v;
        }
        // paper's Webots values: the first two joints counted from the head are suppressed
        assert!(suppression(1.0, 2.0, 2.0) < 0.15);
        assert!(suppression(2.0, 2.0, 2.0) < 0.7);
        assert!(suppression(3.0, 2.0, 2.0) > 0.99);
    }

    #[test]
    fn head_joint_has_smallest_weight() {
        let g = Gait::new(9, &GaitParams::default(), &SuppressionParams::default());
        let w = g.weights();
        let head = w[8];
        assert!(w.iter().all(|&x| x >= head));
        assert!(w.windows(2).all(|p| p[0] >= p[1]), "{w:?}");
        assert!((head - suppression(1.0, 2.0, 2.0)).abs() < 1e-15);
        assert!((w[0] - suppression(9.0, 2.0, 2.0)).abs() < 1e-15);
        // the head joint's reference amplitude is the smallest
        let amp: Vec<f64> = (0..200u32)
            .map(|k| refs(&g, f64::from(k) * 0.05, 0.0).0)
            .fold(vec![0.0f64; 9], |acc, p| {
                acc.iter().zip(&p).map(|(a, b)| a.max(b.abs())).collect()
            });
        assert!(amp[8] < 0.2 * amp[0], "{amp:?}");
    }

    #[test]
    fn head_amplitude_falls_with_varsigma() {
        let gp = GaitParams::default();
        let mut last = f64::INFINITY;
        for vs in [0.5, 1.0, 2.0, 4.0, 8.0] {
            let sup = SuppressionParams {
                varsigma: vs,
                kappa: 3.0,
                ..SuppressionParams::default()
            };
            let g = Gait::new(9, &gp, &sup);
            let head = g.weights()[8] * gp.alpha;
            assert!(head < last, "varsigma {vs}: {head} !< {last}");
            last = head;
        }
    }

    #[test]
    fn suppressed_count_grows_with_kappa() {
        let gp = GaitParams::default();
        let count = |kappa: f64| {
            let sup = SuppressionParams {
                kappa,
                ..SuppressionParams::default()
            };
            Gait::new(9, &gp, &sup)
                .weights()
                .iter()
                .filter(|&&w| w < 0.5)
                .count()
        };
        let counts: Vec<usize> = [0.0, 1.5, 2.5, 3.5, 5.5, 9.5]
            .iter()
            .map(|&k| count(k))
            .collect();
        assert_eq!(counts, vec![0, 1, 2, 3, 5, 9]);
    }

    #[test]
    fn disabled_weights_are_one() {
        let sup = SuppressionParams {
            enabled: false,
            ..SuppressionParams::default()
        };
        let mut g = Gait::new(9, &GaitParams::default(), &sup);
        assert!(g.weights().iter().all(|&w| w == 1.0));
        let (pd, _, _) = refs(&g, 0.7, 0.01);
        for (j, &p) in pd.iter().enumerate() {
            let want = 0.06 * (0.7 + j as f64 * FRAC_PI_3).sin() + 0.01;
            assert!((p - want).abs() < 1e-15);
        }
        // set_params switches it back on without reallocating
        let ptr = g.weights().as_ptr();
        g.set_params(&GaitParams::default(), &SuppressionParams::default());
        assert_eq!(ptr, g.weights().as_ptr());
        assert!(g.weights()[8] < 0.2);
    }

    #[test]
    fn offset_inside_or_outside_weight() {
        let inside = Gait::new(9, &GaitParams::default(), &SuppressionParams::default());
        let outside = Gait::new(
            9,
            &GaitParams::default(),
            &SuppressionParams {
                suppress_offset: false,
                ..SuppressionParams::default()
            },
        );
        let phi_0 = 0.05;
        let (a, _, _) = refs(&inside, 0.0, phi_0);
        let (b, _, _) = refs(&outside, 0.0, phi_0);
        let w = inside.weights();
        // psi = 0: joint 0 has sin(0) = 0
        assert!((a[0] - w[0] * phi_0).abs() < 1e-15);
        assert!((b[0] - phi_0).abs() < 1e-15);
        assert!((a[8] - w[8] * (0.06 * (8.0 * FRAC_PI_3).sin() + phi_0)).abs() < 1e-15);
        assert!((b[8] - (w[8] * 0.06 * (8.0 * FRAC_PI_3).sin() + phi_0)).abs() < 1e-15);
    }

    #[test]
    fn phase_of_joint_j_is_j_beta_and_wave_runs_head_to_tail() {
        let sup = SuppressionParams {
            enabled: false,
            ..SuppressionParams::default()
        };
        let gp = GaitParams::default();
        let g = Gait::new(9, &gp, &sup);
        // zero crossing (upward) of joint j happens at psi = -j beta (mod 2 pi):
        for j in 0..9 {
            let psi = -(j as f64) * gp.beta;
            let (pd, pdd, _) = refs(&g, psi, 0.0);
            assert!(pd[j].abs() < 1e-14);
            assert!(pdd[j] > 0.0);
        }
        // the head-side joint j+1 reaches each phase beta/omega seconds before joint j, so a
        // crest travels from the head (high j) to the tail (j = 0).
        let dt = gp.beta / gp.omega;
        let t = 0.3;
        let (now, _, _) = refs(&g, gp.omega * t, 0.0);
        let (later, _, _) = refs(&g, gp.omega * (t + dt), 0.0);
        for j in 0..8 {
            assert!((later[j] - now[j + 1]).abs() < 1e-14);
        }
    }

    /// The kept `sin_cos(beta)` and smoothing factor give the bits of computing them in every
    /// call, through a smoothed change of `alpha` and `beta`, a change of `dt` and a restored
    /// smoothing state.
    #[test]
    fn kept_sin_cos_and_smoothing_factor_change_no_bit() {
        let gp = GaitParams::default();
        let sup = SuppressionParams::default();
        let mut g = Gait::new(9, &gp, &sup);
        let uncached = |g: &Gait| {
            let mut f = g.clone();
            f.beta_sc = [f64::NAN; 3];
            f
        };
        let bits = |r: (Vec<f64>, Vec<f64>, Vec<f64>)| {
            [r.0, r.1, r.2]
                .concat()
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        let state = |g: &Gait| {
            let s = g.smoothing_state();
            let mut v = vec![
                s.alpha_eff.to_bits(),
                s.beta_eff.to_bits(),
                u64::from(s.settled),
            ];
            v.extend(s.weights_eff.iter().map(|x| x.to_bits()));
            v
        };
        g.set_params(
            &GaitParams {
                alpha: 0.5,
                beta: 0.7,
                ..gp.clone()
            },
            &sup,
        );
        let mut h = g.clone();
        for k in 0..400 {
            let psi = 0.01 * f64::from(k);
            assert_eq!(
                bits(refs(&g, psi, 0.02)),
                bits(refs(&uncached(&g), psi, 0.02))
            );
            // the kept smoothing factor against computing it at every step
            let dt = if k < 200 { 0.001 } else { 0.002 };
            g.advance(dt);
            h.smooth_a = [f64::NAN; 3];
            h.advance(dt);
            assert_eq!(state(&g), state(&h));
        }
        let mut s = g.smoothing_state();
        s.beta_eff += 0.1;
        g.set_smoothing_state(&s);
        assert_eq!(
            bits(refs(&g, 1.0, 0.0)),
            bits(refs(&uncached(&g), 1.0, 0.0))
        );
    }

    proptest! {
        /// The angle-addition sines against one libm `sin_cos` per joint.
        #[test]
        fn recurrence_matches_libm(n in 1usize..64, psi in 0.0f64..6.3, beta in 0.0f64..6.3,
                                   phi_0 in -0.1f64..0.1) {
            let gp = GaitParams { beta, alpha: 0.3, omega: 2.0, ..GaitParams::default() };
            let sup = SuppressionParams::default();
            let fast = Gait::new(n, &gp, &sup);
            let libm = Gait::new(n, &gp, &sup).with_fast_math(false);
            let (a, b) = (refs(&fast, psi, phi_0), refs(&libm, psi, phi_0));
            // libm's own argument psi + j beta is rounded to ulp(j beta) ~ 1.1e-16 j beta, and the
            // recurrence adds a few ulp per joint: the bound grows with n and with beta (a case
            // n = 49, beta = 6.18 differs by 1.7e-14 at amplitude 0.3; regression file)
            let tol = 1e-15 * (n as f64 + 4.0) * (1.0 + beta);
            for (x, y, scale) in [(&a.0, &b.0, 0.3), (&a.1, &b.1, 0.6), (&a.2, &b.2, 1.2)] {
                for (u, v) in x.iter().zip(y.iter()) {
                    prop_assert!((u - v).abs() < tol * scale, "{} vs {}", u, v);
                }
            }
        }
    }

    proptest! {
        #[test]
        fn derivatives_match_finite_differences(
            psi0 in -10.0f64..10.0, phi_0 in -0.1f64..0.1,
            alpha in 0.0f64..0.5, omega in 0.1f64..5.0, beta in 0.0f64..TAU,
            varsigma in 0.1f64..5.0, kappa in 0.0f64..9.0, inside in any::<bool>(),
        ) {
            let gp = GaitParams { alpha, omega, beta, smoothing_tau: 0.25 };
            let sup = SuppressionParams { varsigma, kappa, suppress_offset: inside, ..SuppressionParams::default() };
            let g = Gait::new(9, &gp, &sup);
            // psi = omega t, differentiate in t
            let t = psi0 / omega;
            let h = 1e-4;
            let (p0, d0, dd0) = refs(&g, omega * t, phi_0);
            let (pp, dp, _) = refs(&g, omega * (t + h), phi_0);
            let (pm, dm, _) = refs(&g, omega * (t - h), phi_0);
            for j in 0..9 {
                let fd1 = (pp[j] - pm[j]) / (2.0 * h);
                let fd2 = (pp[j] - 2.0 * p0[j] + pm[j]) / (h * h);
                let fd2b = (dp[j] - dm[j]) / (2.0 * h);
                prop_assert!((fd1 - d0[j]).abs() < 1e-6, "d {} vs {}", fd1, d0[j]);
                prop_assert!((fd2b - dd0[j]).abs() < 1e-6, "dd {} vs {}", fd2b, dd0[j]);
                prop_assert!((fd2 - dd0[j]).abs() < 1e-3, "dd2 {} vs {}", fd2, dd0[j]);
            }
        }
    }

    #[test]
    fn parameter_changes_are_smoothed_not_jumps() {
        let gp = GaitParams::default();
        let sp = SuppressionParams::default();
        let mut g = Gait::new(9, &gp, &sp);
        let (before, _, _) = refs(&g, 0.3, 0.0);
        let new = GaitParams {
            alpha: 0.2,
            beta: 1.4,
            ..gp.clone()
        };
        let sp2 = SuppressionParams {
            varsigma: 0.3,
            ..sp.clone()
        };
        g.set_params(&new, &sp2);
        let (same, _, _) = refs(&g, 0.3, 0.0);
        assert_eq!(before, same, "nothing moves before time passes");
        g.advance(1e-3);
        let (after, _, _) = refs(&g, 0.3, 0.0);
        let jump = before
            .iter()
            .zip(&after)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(jump < 2e-3, "{jump}");
        for _ in 0..20000 {
            g.advance(1e-3);
        }
        assert_eq!(g.effective_alpha(), 0.2);
        let mut direct = Gait::new(9, &new, &sp2);
        direct.snap();
        assert_eq!(refs(&g, 0.3, 0.0), refs(&direct, 0.3, 0.0));
        // tau = 0: immediate
        let mut imm = Gait::new(
            9,
            &GaitParams {
                smoothing_tau: 0.0,
                ..gp
            },
            &sp,
        );
        imm.set_params(
            &GaitParams {
                smoothing_tau: 0.0,
                ..new
            },
            &sp2,
        );
        imm.advance(1e-3);
        assert_eq!(imm.effective_alpha(), 0.2);
    }

    #[test]
    fn validate_ranges() {
        assert!(GaitParams::default().validate("gait").is_ok());
        assert!(SuppressionParams::default().validate("suppression").is_ok());
        let e = GaitParams {
            alpha: 0.6,
            ..GaitParams::default()
        }
        .validate("gait")
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("gait.alpha:") && e.contains("[0, 0.5]"),
            "{e}"
        );
        let e = GaitParams {
            omega: 0.0,
            ..GaitParams::default()
        }
        .validate("gait")
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("gait.omega:") && e.contains("(0, 20]"), "{e}");
        assert!(GaitParams {
            omega: 21.0,
            ..GaitParams::default()
        }
        .validate("gait")
        .is_err());
        assert!(GaitParams {
            beta: 7.0,
            ..GaitParams::default()
        }
        .validate("gait")
        .is_err());
        let e = SuppressionParams {
            varsigma: 0.0,
            ..SuppressionParams::default()
        }
        .validate("suppression")
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("suppression.varsigma:"), "{e}");
        assert!(SuppressionParams {
            kappa: -1.0,
            ..SuppressionParams::default()
        }
        .validate("s")
        .is_err());
        assert!(serde_json::from_str::<GaitParams>(r#"{"alpha": 0.1, "x": 1}"#).is_err());
        let g: GaitParams = serde_json::from_str(r#"{"alpha": 0.1}"#).unwrap();
        assert_eq!(g.beta, FRAC_PI_3);
    }
}
