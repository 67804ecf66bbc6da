//! The lumped joint disturbance `d(t)` of Eq. 1, in the three forms of the paper's Table 2.
//!
//! `d` enters the joint acceleration `v_phi'` of Eq. 1 directly, so it is in rad/s^2, one value
//! per joint (model numbering, length `n = N - 1`). Every kind is written as
//!
//! `d = w(t) + k_v v_phi + k_x phi + k_a v_phi'`
//!
//! with a time-varying part `w` (sampled here once per step) and a part linear in the state
//! ([`LinearDisturbance`]) that [`crate::plant::model::Model::rhs`] evaluates at every RK4 stage. The
//! `k_a v_phi'` term is the composite kind's model error `dM phi''`; the model solves it
//! algebraically, which needs `|k_a| < 1`.
//!
//! | Table 2 kind | `w` | `k_v` | `k_x` | `k_a` |
//! |---|---|---|---|---|
//! | external  | `0.5 sin(0.00314 t) + 0.2 cos(0.00628 t) + w_k` | 0 | 0 | 0 |
//! | state     | 0 | `2` (`2 phi'`) | 0 | 0 |
//! | composite | `0.5 sin(0.00314 t)` | `1 + dC` | `dG` | `dM` |
//!
//! `w_k` is Gaussian white noise, drawn per joint once per control step and held over the step
//! (zero-order hold), from a per-robot ChaCha8 stream.

use crate::error::{Range, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Linear-in-state part of the lumped joint disturbance `d(t)` (applied per joint, rad/s^2):
/// `d = w + k_v * v_phi + k_x * phi + k_a * v_phi'`.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct LinearDisturbance {
    /// Coefficient of the joint rate `v_phi` (1/s).
    pub k_v: f64,
    /// Coefficient of the joint angle `phi` (1/s^2).
    pub k_x: f64,
    /// Coefficient of the joint acceleration `v_phi'` (dimensionless, the composite kind's
    /// `dM`; `|k_a| < 1` so that the model can solve for `v_phi'`).
    pub k_a: f64,
}

/// Which row of Table 2 is applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceKind {
    /// No disturbance: `d = 0`.
    None,
    /// Table 2 row 1: `a_1 sin(f_1 t) + a_2 cos(f_2 t) + w_k`.
    External,
    /// Table 2 row 2: `g phi'` (joint friction).
    State,
    /// Table 2 row 3: `phi' + dM phi'' + dC phi' + dG phi + a sin(f t)` (default).
    #[default]
    Composite,
}

/// Parameters of the disturbance (config section `disturbance`). Defaults are Table 2's numbers;
/// where Table 2 gives no number (`w_k`'s deviation, `dM`, `dC`, `dG`) the default is this
/// project's choice, documented in docs/model.md (disturbance).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DisturbanceParams {
    /// Which row of Table 2 (default `composite`).
    pub kind: DisturbanceKind,
    /// Standard deviation of the external kind's Gaussian noise `w_k` (rad/s^2), drawn once per
    /// step and joint and held over the step. Default 0.01 (not given by the paper), allowed
    /// [0, 10].
    pub noise_std: f64,
    /// Amplitude of the external kind's sine (rad/s^2), Table 2: 0.5. Allowed [-10, 10].
    pub ext_amp_1: f64,
    /// Angular frequency of the external kind's sine (rad/s), Table 2: 0.00314. Allowed [0, 1000].
    pub ext_freq_1: f64,
    /// Amplitude of the external kind's cosine (rad/s^2), Table 2: 0.2. Allowed [-10, 10].
    pub ext_amp_2: f64,
    /// Angular frequency of the external kind's cosine (rad/s), Table 2: 0.00628. Allowed [0, 1000].
    pub ext_freq_2: f64,
    /// Gain of the state kind, `d = state_gain * phi'` (1/s), Table 2: 2. Allowed [-10, 10].
    pub state_gain: f64,
    /// Composite kind's inertia error `dM` multiplying `phi''` (dimensionless). Default 0.1 (not
    /// given by the paper). Allowed [-0.9, 0.9] so that `1 / (1 - dM) <= 10`.
    pub comp_dm: f64,
    /// Composite kind's damping error `dC` multiplying `phi'` in addition to Table 2's own
    /// `phi'` term (1/s). Default 0.2 (not given by the paper). Allowed [-10, 10].
    pub comp_dc: f64,
    /// Composite kind's stiffness error `dG` multiplying `phi` (1/s^2). Default 0.5 (not given
    /// by the paper). Allowed [-100, 100].
    pub comp_dg: f64,
    /// Amplitude of the composite kind's sine (rad/s^2), Table 2: 0.5. Allowed [-10, 10].
    pub comp_amp: f64,
    /// Angular frequency of the composite kind's sine (rad/s), Table 2: 0.00314. Allowed [0, 1000].
    pub comp_freq: f64,
}

impl Default for DisturbanceParams {
    fn default() -> Self {
        Self {
            kind: DisturbanceKind::Composite,
            noise_std: 0.01,
            ext_amp_1: 0.5,
            ext_freq_1: 0.00314,
            ext_amp_2: 0.2,
            ext_freq_2: 0.00628,
            state_gain: 2.0,
            comp_dm: 0.1,
            comp_dc: 0.2,
            comp_dg: 0.5,
            comp_amp: 0.5,
            comp_freq: 0.00314,
        }
    }
}

impl DisturbanceParams {
    /// Allowed `noise_std`, rad/s^2.
    pub const NOISE_STD_RANGE: Range = Range::closed(0.0, 10.0);
    /// Allowed sine and cosine amplitudes (`ext_amp_1`, `ext_amp_2`, `comp_amp`), rad/s^2.
    pub const AMP_RANGE: Range = Range::closed(-10.0, 10.0);
    /// Allowed angular frequencies (`ext_freq_1`, `ext_freq_2`, `comp_freq`), rad/s.
    pub const FREQ_RANGE: Range = Range::closed(0.0, 1000.0);
    /// Allowed `state_gain`, 1/s.
    pub const STATE_GAIN_RANGE: Range = Range::closed(-10.0, 10.0);
    /// Allowed `comp_dm` (so that `1 / (1 - dM) <= 10`).
    pub const COMP_DM_RANGE: Range = Range::closed(-0.9, 0.9);
    /// Allowed `comp_dc`, 1/s.
    pub const COMP_DC_RANGE: Range = Range::closed(-10.0, 10.0);
    /// Allowed `comp_dg`, 1/s^2.
    pub const COMP_DG_RANGE: Range = Range::closed(-100.0, 100.0);

    /// Check every field against its allowed range (all fields, whatever the kind).
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |name: &str| format!("{prefix}.{name}");
        Self::NOISE_STD_RANGE.check(&f("noise_std"), self.noise_std)?;
        Self::AMP_RANGE.check(&f("ext_amp_1"), self.ext_amp_1)?;
        Self::FREQ_RANGE.check(&f("ext_freq_1"), self.ext_freq_1)?;
        Self::AMP_RANGE.check(&f("ext_amp_2"), self.ext_amp_2)?;
        Self::FREQ_RANGE.check(&f("ext_freq_2"), self.ext_freq_2)?;
        Self::STATE_GAIN_RANGE.check(&f("state_gain"), self.state_gain)?;
        Self::COMP_DM_RANGE.check(&f("comp_dm"), self.comp_dm)?;
        Self::COMP_DC_RANGE.check(&f("comp_dc"), self.comp_dc)?;
        Self::COMP_DG_RANGE.check(&f("comp_dg"), self.comp_dg)?;
        Self::AMP_RANGE.check(&f("comp_amp"), self.comp_amp)?;
        Self::FREQ_RANGE.check(&f("comp_freq"), self.comp_freq)?;
        Ok(())
    }

    /// The state-linear coefficients of the configured kind (independent of time and noise).
    pub fn linear(&self) -> LinearDisturbance {
        match self.kind {
            DisturbanceKind::None | DisturbanceKind::External => LinearDisturbance::default(),
            DisturbanceKind::State => LinearDisturbance {
                k_v: self.state_gain,
                k_x: 0.0,
                k_a: 0.0,
            },
            DisturbanceKind::Composite => LinearDisturbance {
                k_v: 1.0 + self.comp_dc,
                k_x: self.comp_dg,
                k_a: self.comp_dm,
            },
        }
    }

    /// The deterministic time-varying part of `w` at time `t` (s), the same for every joint.
    pub fn deterministic(&self, t: f64) -> f64 {
        match self.kind {
            DisturbanceKind::None | DisturbanceKind::State => 0.0,
            DisturbanceKind::External => {
                self.ext_amp_1 * (self.ext_freq_1 * t).sin()
                    + self.ext_amp_2 * (self.ext_freq_2 * t).cos()
            }
            DisturbanceKind::Composite => self.comp_amp * (self.comp_freq * t).sin(),
        }
    }
}

/// One robot's disturbance generator: parameters plus its own random stream.
#[derive(Clone, Debug)]
pub struct Disturbance {
    params: DisturbanceParams,
    n_joints: usize,
    rng: ChaCha8Rng,
}

impl Disturbance {
    /// Generator for `n_joints` joints. The random stream is
    /// `ChaCha8Rng::seed_from_u64(seed)` followed by `set_stream(stream)`; pass the robot's index
    /// as `stream`, so robot `i`'s noise depends only on `(seed, i)`.
    pub fn new(params: &DisturbanceParams, n_joints: usize, seed: u64, stream: u64) -> Self {
        Self {
            params: params.clone(),
            n_joints,
            rng: Self::make_rng(seed, stream),
        }
    }

    fn make_rng(seed: u64, stream: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        rng
    }

    /// Restart the random stream from `(seed, stream)`, as [`Disturbance::new`] does.
    pub fn reseed(&mut self, seed: u64, stream: u64) {
        self.rng = Self::make_rng(seed, stream);
    }

    /// The random stream (save/restore).
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }

    /// Restore a random stream from [`Disturbance::rng`].
    pub fn set_rng(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// Exchange random streams with `other` (keeps a robot's stream across a reconfiguration).
    pub fn swap_stream(&mut self, other: &mut Disturbance) {
        std::mem::swap(&mut self.rng, &mut other.rng);
    }

    /// Replace the parameters (the random stream continues).
    pub fn set_params(&mut self, params: &DisturbanceParams) {
        self.params.clone_from(params);
    }

    /// Current parameters.
    pub fn params(&self) -> &DisturbanceParams {
        &self.params
    }

    /// Number of joints this generator was built for.
    pub fn n_joints(&self) -> usize {
        self.n_joints
    }

    /// Sample the time-varying part `w` (length n, rad/s^2) at time `t` (s) for one step; the
    /// noise is drawn once per step and held over the step. Returns the linear coefficients.
    /// No random numbers are drawn unless the kind is `external` and `noise_std > 0`.
    pub fn sample(&mut self, t: f64, w: &mut [f64]) -> LinearDisturbance {
        debug_assert_eq!(w.len(), self.n_joints);
        let base = self.params.deterministic(t);
        let std = self.params.noise_std;
        if self.params.kind == DisturbanceKind::External && std > 0.0 {
            for wi in w.iter_mut() {
                let z: f64 = StandardNormal.sample(&mut self.rng);
                *wi = base + std * z;
            }
        } else {
            w.fill(base);
        }
        self.params.linear()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(kind: DisturbanceKind) -> DisturbanceParams {
        DisturbanceParams {
            kind,
            ..DisturbanceParams::default()
        }
    }

    fn run(d: &mut Disturbance, steps: usize) -> Vec<f64> {
        let n = d.n_joints();
        let mut w = vec![0.0; n];
        let mut all = Vec::with_capacity(n * steps);
        for k in 0..steps {
            d.sample(k as f64 * 0.01, &mut w);
            all.extend_from_slice(&w);
        }
        all
    }

    #[test]
    fn deterministic_per_seed_and_stream() {
        let p = params(DisturbanceKind::External);
        let mut a = Disturbance::new(&p, 9, 42, 3);
        let mut b = Disturbance::new(&p, 9, 42, 3);
        assert_eq!(run(&mut a, 50), run(&mut b, 50));
        // reseed restarts the same stream
        let first = run(&mut a, 10);
        a.reseed(42, 3);
        let mut c = Disturbance::new(&p, 9, 42, 3);
        assert_eq!(run(&mut a, 10), run(&mut c, 10));
        assert_ne!(first, run(&mut a, 10));
    }

    #[test]
    fn different_streams_and_seeds_differ() {
        let p = params(DisturbanceKind::External);
        let s0 = run(&mut Disturbance::new(&p, 9, 42, 0), 20);
        let s1 = run(&mut Disturbance::new(&p, 9, 42, 1), 20);
        let t0 = run(&mut Disturbance::new(&p, 9, 43, 0), 20);
        assert_ne!(s0, s1);
        assert_ne!(s0, t0);
        // stream i does not depend on how many other robots exist or were sampled
        let mut other = Disturbance::new(&p, 9, 42, 0);
        run(&mut other, 100);
        assert_eq!(s1, run(&mut Disturbance::new(&p, 9, 42, 1), 20));
    }

    #[test]
    fn kinds_give_documented_coefficients() {
        let mut w = vec![0.0; 4];
        let t = 123.0;

        let mut d = Disturbance::new(&params(DisturbanceKind::None), 4, 1, 0);
        assert_eq!(d.sample(t, &mut w), LinearDisturbance::default());
        assert!(w.iter().all(|&v| v == 0.0));

        let mut d = Disturbance::new(&params(DisturbanceKind::State), 4, 1, 0);
        let lin = d.sample(t, &mut w);
        assert_eq!(
            lin,
            LinearDisturbance {
                k_v: 2.0,
                k_x: 0.0,
                k_a: 0.0
            }
        );
        assert!(w.iter().all(|&v| v == 0.0));

        let p = params(DisturbanceKind::Composite);
        let mut d = Disturbance::new(&p, 4, 1, 0);
        let lin = d.sample(t, &mut w);
        assert_eq!(lin.k_v, 1.0 + p.comp_dc);
        assert_eq!(lin.k_x, p.comp_dg);
        assert_eq!(lin.k_a, p.comp_dm);
        let want = 0.5 * (0.00314 * t).sin();
        assert!(w.iter().all(|&v| (v - want).abs() < 1e-15));

        let p = DisturbanceParams {
            noise_std: 0.0,
            ..params(DisturbanceKind::External)
        };
        let mut d = Disturbance::new(&p, 4, 1, 0);
        let lin = d.sample(t, &mut w);
        assert_eq!(lin, LinearDisturbance::default());
        let want = 0.5 * (0.00314 * t).sin() + 0.2 * (0.00628 * t).cos();
        assert!(w.iter().all(|&v| (v - want).abs() < 1e-15));
    }

    #[test]
    fn no_draws_unless_external_with_noise() {
        // a generator that sampled the composite kind (or noiseless external) for a while must
        // still produce the same noise as a fresh one once switched to noisy external
        let ext = params(DisturbanceKind::External);
        for p in [
            params(DisturbanceKind::Composite),
            params(DisturbanceKind::State),
            params(DisturbanceKind::None),
            DisturbanceParams {
                noise_std: 0.0,
                ..ext.clone()
            },
        ] {
            let mut d = Disturbance::new(&p, 3, 7, 2);
            run(&mut d, 30);
            d.set_params(&ext);
            let mut fresh = Disturbance::new(&ext, 3, 7, 2);
            assert_eq!(run(&mut d, 10), run(&mut fresh, 10));
        }
    }

    #[test]
    fn noise_std_statistically_right() {
        let std = 0.3;
        let p = DisturbanceParams {
            noise_std: std,
            ext_amp_1: 0.0,
            ext_amp_2: 0.0,
            ..params(DisturbanceKind::External)
        };
        let n = 5;
        let steps = 4000;
        let samples = run(&mut Disturbance::new(&p, n, 11, 4), steps);
        let count = samples.len() as f64;
        let mean = samples.iter().sum::<f64>() / count;
        let var = samples.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (count - 1.0);
        // 20000 samples: std error of the mean ~ 0.3/141 = 0.0021, of the std ~ 0.0015
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var.sqrt() - std).abs() < 0.01, "std {}", var.sqrt());
        // joints are independent: lag-0 correlation between joint 0 and joint 1 is small
        let c01: f64 = samples.chunks(n).map(|w| w[0] * w[1]).sum::<f64>() / steps as f64;
        assert!(c01.abs() / (std * std) < 0.06, "corr {c01}");
    }

    #[test]
    fn validate_rejects_out_of_range() {
        assert!(DisturbanceParams::default().validate("disturbance").is_ok());
        let bad = DisturbanceParams {
            comp_dm: 1.0,
            ..DisturbanceParams::default()
        };
        let e = bad.validate("disturbance").unwrap_err().to_string();
        assert!(e.starts_with("disturbance.comp_dm:"), "{e}");
        let bad = DisturbanceParams {
            noise_std: -0.1,
            ..DisturbanceParams::default()
        };
        let e = bad.validate("disturbance").unwrap_err().to_string();
        assert!(e.starts_with("disturbance.noise_std:"), "{e}");
        let bad = DisturbanceParams {
            ext_freq_1: f64::NAN,
            ..DisturbanceParams::default()
        };
        assert!(bad.validate("d").is_err());
    }

    #[test]
    fn serde_kind_names() {
        let p: DisturbanceParams =
            serde_json::from_str(r#"{"kind": "external", "noise_std": 0.2}"#).unwrap();
        assert_eq!(p.kind, DisturbanceKind::External);
        assert_eq!(p.noise_std, 0.2);
        assert_eq!(p.ext_amp_1, 0.5);
        assert!(serde_json::from_str::<DisturbanceParams>(r#"{"bogus": 1}"#).is_err());
        assert_eq!(
            serde_json::to_string(&DisturbanceKind::Composite).unwrap(),
            "\"composite\""
        );
    }
}
