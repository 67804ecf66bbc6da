//! Actuator faults: the two open problems the paper's conclusion names (Section 5).
//!
//! - Torque saturation: `controller.torque_limit` (N·m per joint) clips every joint torque.
//! - Joint failure (section `faults`): from a failure time on, one joint either **locks** (its
//!   angle is held at the value it had at the failure time and its rate is zero: after each RK4
//!   step the joint's state is projected back, as a brake would hold it) or goes **limp** (its
//!   actuator delivers no torque: `u_j = 0`, the joint moves passively under the coupling of
//!   Eq. 1). `limp_damping = c > 0` gives the limp joint a passive viscous torque
//!   `u_j = -c phi_j'` instead (a back-driven gearbox), held over the step like any torque and
//!   not clipped by the torque limit; `c = 0` (the default) is the free joint. Joint and time
//!   may be fixed or drawn per episode from the robot's own fault stream (seeded from
//!   `(seed, robot index)`, independent of the disturbance noise).

use crate::error::{check_range, config_err, Result};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Kind of joint failure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum JointFailure {
    /// No failure (default).
    #[default]
    None,
    /// The joint locks at its angle at the failure time.
    Lock,
    /// The joint's actuator delivers no torque.
    Limp,
}

/// Section `faults` of the configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultParams {
    /// Kind of joint failure.
    pub joint_failure: JointFailure,
    /// Model joint index (0-based, 0..N-2; N-2 is next to the head) of the failing joint;
    /// -1 draws it uniformly per episode.
    pub joint: i64,
    /// s, failure time; -1 draws it uniformly in `[time_min, time_max]` per episode.
    pub time: f64,
    /// s, lower end of the random failure time.
    pub time_min: f64,
    /// s, upper end of the random failure time.
    pub time_max: f64,
    /// N·m·s/rad, viscous damping `c` of a limp joint (`u_j = -c phi_j'`); 0 = a free joint.
    /// Allowed [0, 1e3].
    pub limp_damping: f64,
}

impl Default for FaultParams {
    fn default() -> Self {
        Self {
            joint_failure: JointFailure::None,
            joint: -1,
            time: -1.0,
            time_min: 5.0,
            time_max: 60.0,
            limp_damping: 0.0,
        }
    }
}

impl FaultParams {
    /// Check the ranges; `n_joints` bounds `joint`.
    pub fn validate(&self, prefix: &str, n_joints: usize) -> Result<()> {
        if self.joint < -1 || self.joint >= n_joints as i64 {
            return Err(config_err(
                format!("{prefix}.joint"),
                format!(
                    "must be -1 (random) or a joint index in [0, {}], got {}",
                    n_joints - 1,
                    self.joint
                ),
            ));
        }
        if self.time != -1.0 {
            check_range(&format!("{prefix}.time"), self.time, 0.0, 1e6)?;
        }
        check_range(&format!("{prefix}.time_min"), self.time_min, 0.0, 1e6)?;
        check_range(
            &format!("{prefix}.time_max"),
            self.time_max,
            self.time_min,
            1e6,
        )?;
        check_range(
            &format!("{prefix}.limp_damping"),
            self.limp_damping,
            0.0,
            1e3,
        )?;
        Ok(())
    }
}

/// The fault of one episode of one robot.
#[derive(Clone, Debug)]
pub struct Fault {
    params: FaultParams,
    rng: ChaCha8Rng,
    /// Failing joint of this episode.
    pub joint: usize,
    /// Failure time of this episode, s (infinite when no failure).
    pub time: f64,
    /// Angle the locked joint is held at (set at the failure time).
    pub lock_angle: Option<f64>,
}

impl Fault {
    /// Fault generator of robot `stream` with seed `seed`.
    pub fn new(params: &FaultParams, seed: u64, stream: u64) -> Self {
        let mut f = Self {
            params: params.clone(),
            rng: Self::make_rng(seed, stream),
            joint: 0,
            time: f64::INFINITY,
            lock_angle: None,
        };
        f.time = f64::INFINITY;
        f
    }

    /// The random stream (save/restore).
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }

    /// Restore a random stream from [`Fault::rng`].
    pub fn set_rng(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// Exchange random streams with `other` (keeps a robot's stream across a reconfiguration).
    pub fn swap_stream(&mut self, other: &mut Fault) {
        std::mem::swap(&mut self.rng, &mut other.rng);
    }

    fn make_rng(seed: u64, stream: u64) -> ChaCha8Rng {
        // a different key than the disturbance stream, so faults never shift the noise
        let mut r = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_fa17_0000_0001);
        r.set_stream(stream);
        r
    }

    /// Restart the fault stream.
    pub fn reseed(&mut self, seed: u64, stream: u64) {
        self.rng = Self::make_rng(seed, stream);
    }

    /// Draw this episode's joint and time (`n_joints` joints).
    pub fn draw(&mut self, n_joints: usize) {
        self.lock_angle = None;
        if self.params.joint_failure == JointFailure::None {
            self.time = f64::INFINITY;
            return;
        }
        self.joint = if self.params.joint < 0 {
            self.rng.random_range(0..n_joints.max(1))
        } else {
            self.params.joint as usize
        };
        self.time = if self.params.time < 0.0 {
            self.rng
                .random_range(self.params.time_min..=self.params.time_max)
        } else {
            self.params.time
        };
    }

    /// The failure kind active at time `t` (None before the failure time).
    #[inline]
    pub fn active(&self, t: f64) -> JointFailure {
        if t >= self.time {
            self.params.joint_failure
        } else {
            JointFailure::None
        }
    }

    /// The parameters.
    pub fn params(&self) -> &FaultParams {
        &self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_reproducible_and_in_range() {
        let p = FaultParams {
            joint_failure: JointFailure::Lock,
            ..FaultParams::default()
        };
        let mut a = Fault::new(&p, 3, 1);
        let mut b = Fault::new(&p, 3, 1);
        assert_eq!(
            a.active(1e9),
            JointFailure::None,
            "nothing is drawn before the first draw"
        );
        for _ in 0..50 {
            a.draw(9);
            b.draw(9);
            assert_eq!((a.joint, a.time), (b.joint, b.time));
            assert!(a.joint < 9 && (5.0..=60.0).contains(&a.time));
        }
        let (mut c, mut d) = (Fault::new(&p, 3, 1), Fault::new(&p, 3, 2));
        c.draw(9);
        d.draw(9);
        assert_ne!(c.time, d.time, "streams of different robots differ");
    }

    #[test]
    fn fixed_fault_and_none() {
        let p = FaultParams {
            joint_failure: JointFailure::Limp,
            joint: 4,
            time: 2.0,
            ..FaultParams::default()
        };
        let mut f = Fault::new(&p, 0, 0);
        f.draw(9);
        assert_eq!(f.joint, 4);
        assert_eq!(f.active(1.9), JointFailure::None);
        assert_eq!(f.active(2.0), JointFailure::Limp);
        let none = Fault::new(&FaultParams::default(), 0, 0);
        assert_eq!(none.active(1e9), JointFailure::None);
    }

    #[test]
    fn validation_names_fields() {
        let p = FaultParams {
            joint: 9,
            ..FaultParams::default()
        };
        assert!(p
            .validate("faults", 9)
            .unwrap_err()
            .to_string()
            .starts_with("faults.joint"));
        let p = FaultParams {
            time_max: 1.0,
            ..FaultParams::default()
        };
        assert!(p
            .validate("faults", 9)
            .unwrap_err()
            .to_string()
            .starts_with("faults.time_max"));
    }
}
