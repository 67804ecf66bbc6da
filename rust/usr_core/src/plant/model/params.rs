//! The parameters of Eq. 1 and its divergence check (config sections `robot`, `current`,
//! `divergence`), with their validation.

use crate::error::{check_range, config_err, Range as ValueRange, Result};
use serde::{Deserialize, Serialize};

/// Physical parameters of the robot (config section `robot`), defaults from Table 4.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotParams {
    /// Number of links `N` (dimensionless). Table 4: 10. Allowed 2..=64.
    pub n_links: usize,
    /// Half the link length `l` (m). Table 4: 0.14. Allowed [0.001, 10].
    pub l: f64,
    /// Mass of one link `m` (kg). Table 4: 1. Allowed [0.001, 1000].
    pub m: f64,
    /// Tangential fluid drag coefficient `c_t` (kg/s). Table 4: 0.5. Allowed [1e-6, 1000].
    pub c_t: f64,
    /// Normal fluid drag coefficient `c_n` (kg/s). Table 4: 3. Allowed (c_t, 1000]: `c_n > c_t`
    /// is what makes lateral undulation propel the robot (`c_p > 0`).
    pub c_n: f64,
    /// Rotational damping `lambda_1` (1/s). Table 4: 0.5. Allowed [0, 1000].
    pub lambda_1: f64,
    /// Rotational coupling `lambda_2` (1/(m s)). Table 4: 20. Allowed [0, 1000].
    pub lambda_2: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            n_links: 10,
            l: 0.14,
            m: 1.0,
            c_t: 0.5,
            c_n: 3.0,
            lambda_1: 0.5,
            lambda_2: 20.0,
        }
    }
}

impl RobotParams {
    /// Number of joints `N - 1`.
    pub fn n_joints(&self) -> usize {
        self.n_links - 1
    }

    /// Propulsion coefficient `c_p = (c_n - c_t) / (2 l)` (kg/(m s)).
    pub fn c_p(&self) -> f64 {
        (self.c_n - self.c_t) / (2.0 * self.l)
    }

    /// Largest `|e^T phi|` (rad) for which the `(v_t, v_n)` subsystem of Eq. 1 is stable:
    /// its matrix `[[-c_t/m, g], [g, -c_n/m]]`, `g = (2 c_p/(N m)) e^T phi`, has a positive
    /// eigenvalue iff `g^2 > c_t c_n / m^2`, i.e. `|e^T phi| > N sqrt(c_t c_n) / (2 c_p)`.
    /// 0.686 rad for Table 4.
    pub fn validity_limit(&self) -> f64 {
        self.n_links as f64 * (self.c_t * self.c_n).sqrt() / (2.0 * self.c_p())
    }

    /// The same bound for a common offset `phi_0` on every joint (`e^T phi = (N-1) phi_0`), the
    /// form Liljeback et al. state it in: `N/(2(N-1)) sqrt(c_t c_n)/c_p` (rad). 0.076 for Table 4.
    pub fn phi0_max_liljeback(&self) -> f64 {
        self.validity_limit() / self.n_joints() as f64
    }

    /// Check every field against its allowed range.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |name: &str| format!("{prefix}.{name}");
        if !(2..=64).contains(&self.n_links) {
            return Err(config_err(
                f("n_links"),
                format!("must be an integer in [2, 64], got {}", self.n_links),
            ));
        }
        check_range(&f("l"), self.l, 0.001, 10.0)?;
        check_range(&f("m"), self.m, 0.001, 1000.0)?;
        check_range(&f("c_t"), self.c_t, 1e-6, 1000.0)?;
        check_range(&f("c_n"), self.c_n, 1e-6, 1000.0)?;
        if self.c_n <= self.c_t {
            return Err(config_err(
                f("c_n"),
                format!(
                    "must be > c_t = {} (allowed (c_t, 1000]), got {}",
                    self.c_t, self.c_n
                ),
            ));
        }
        check_range(&f("lambda_1"), self.lambda_1, 0.0, 1000.0)?;
        check_range(&f("lambda_2"), self.lambda_2, 0.0, 1000.0)?;
        Ok(())
    }
}

/// Constant ocean current (config section `current`), default none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct CurrentParams {
    /// Current velocity along the inertial x axis `U_x` (m/s). Default 0.
    pub u_x: f64,
    /// Current velocity along the inertial y axis `U_y` (m/s). Default 0.
    pub u_y: f64,
}

impl CurrentParams {
    /// Allowed `u_x` and `u_y`, m/s (and [`CurrentParams::check_speed`]).
    pub const COMPONENT_RANGE: ValueRange = ValueRange::closed(-2.0, 2.0);
    /// Largest current speed `|U|`, m/s.
    pub const MAX_SPEED: f64 = 2.0;

    /// Components in [-2, 2] m/s and speed `|U| <= 2` m/s.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        Self::COMPONENT_RANGE.check(&format!("{prefix}.u_x"), self.u_x)?;
        Self::COMPONENT_RANGE.check(&format!("{prefix}.u_y"), self.u_y)?;
        self.check_speed(prefix)
    }

    /// The speed `|(u_x, u_y)| <= 2` m/s (the error names `prefix.u_x`).
    pub fn check_speed(&self, prefix: &str) -> Result<()> {
        let speed = self.u_x.hypot(self.u_y);
        if speed > Self::MAX_SPEED {
            return Err(config_err(
                format!("{prefix}.u_x"),
                format!("current speed |(u_x, u_y)| must be in [0, 2] m/s, got {speed}"),
            ));
        }
        Ok(())
    }
}

/// Limits beyond which a state is flagged as diverged (config section `divergence`). They are
/// far outside anything a working controller produces; they exist to stop a run before it
/// produces inf or NaN.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DivergenceParams {
    /// Largest water-relative speed `|(v_t, v_n)|` (m/s). Default 5. Allowed (0, 1e6].
    pub max_speed: f64,
    /// Largest `|phi_j|` (rad). Default pi/2. Allowed (0, 1e3].
    pub max_joint_angle: f64,
    /// Largest `|v_phi_j|` and `|v_theta|` (rad/s). Default 100. Allowed (0, 1e9].
    pub max_joint_rate: f64,
    /// Largest `|px|`, `|py|` (m). Default 1e4. Allowed (0, 1e12].
    pub max_position: f64,
}

impl Default for DivergenceParams {
    fn default() -> Self {
        Self {
            max_speed: 5.0,
            max_joint_angle: std::f64::consts::FRAC_PI_2,
            max_joint_rate: 100.0,
            max_position: 1e4,
        }
    }
}

impl DivergenceParams {
    /// Check every field against its allowed range.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |name: &str| format!("{prefix}.{name}");
        check_pos_range(&f("max_speed"), self.max_speed, 1e6)?;
        check_pos_range(&f("max_joint_angle"), self.max_joint_angle, 1e3)?;
        check_pos_range(&f("max_joint_rate"), self.max_joint_rate, 1e9)?;
        check_pos_range(&f("max_position"), self.max_position, 1e12)?;
        Ok(())
    }
}

fn check_pos_range(field: &str, value: f64, hi: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 && value <= hi {
        Ok(())
    } else {
        Err(config_err(
            field,
            format!("must be a finite number in (0, {hi}], got {value}"),
        ))
    }
}
