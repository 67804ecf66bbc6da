//! The parameters agents may change between steps: validation ([`Robot::prepare_typed`]),
//! application ([`Robot::apply_param`]) and reading ([`Robot::get_typed`]); the table of
//! settable keys and their ranges is [`crate::sim::params::PARAMS`].

use super::Robot;
use crate::control::gait::{GaitParams, SuppressionParams};
use crate::control::trigger::{ObserverUpdate, TriggerParams};
use crate::error::Result;
use crate::guidance::los::HeadingParams;
use crate::plant::model::CurrentParams;
use crate::sim::params::{HeadingField, Param, TriggerField};
use crate::world::disturbance::DisturbanceParams;

/// Names accepted by [`Robot::set_param`]: `section.key` for the sections agents may change
/// between steps; the keys are the rows of [`crate::sim::params::PARAMS`].
pub const SETTABLE_SECTIONS: [&str; 6] = [
    "gait",
    "suppression",
    "trigger",
    "heading",
    "current",
    "disturbance",
];

/// A validated parameter change, ready to apply (see [`Robot::prepare_typed`]).
#[derive(Clone, Debug)]
pub enum ParamChange {
    /// New gait parameters.
    Gait(GaitParams),
    /// New suppression parameters.
    Suppression(SuppressionParams),
    /// New trigger parameters.
    Trigger(TriggerParams),
    /// New heading-law parameters.
    Heading(HeadingParams),
    /// New ocean current.
    Current(CurrentParams),
    /// New disturbance parameters.
    Disturbance(DisturbanceParams),
}

impl Robot {
    /// Validate a change of `section.key` to `value` without applying it (the key is looked up
    /// in [`crate::sim::params::PARAMS`]; then as [`Robot::prepare_typed`]).
    pub fn prepare_param(&self, name: &str, value: f64) -> Result<ParamChange> {
        self.prepare_typed(Param::from_key(name)?, value)
    }

    /// Validate a change of `p` to `value` without applying it: the value is checked against
    /// the table's range ([`crate::sim::params::ParamSpec::check`]; `trigger.sigma_0` against
    /// the range of the configured `trigger.kind`, the current's speed after the component),
    /// and the result is the section's parameters with that one field changed.
    pub fn prepare_typed(&self, p: Param, value: f64) -> Result<ParamChange> {
        let spec = p.spec();
        match p {
            Param::Trigger(TriggerField::Sigma0) => {
                TriggerParams::check_sigma_0(spec.key, self.trigger.params().kind, value)?;
            }
            _ => spec.check(value)?,
        }
        Ok(match p {
            Param::Gait(f) => {
                let mut g = self.gait.params().0.clone();
                f.set(&mut g, value);
                ParamChange::Gait(g)
            }
            Param::Suppression(f) => {
                let mut s = self.gait.params().1.clone();
                f.set(&mut s, value);
                ParamChange::Suppression(s)
            }
            Param::Trigger(f) => {
                let mut t = self.trigger.params().clone();
                f.set(&mut t, value);
                ParamChange::Trigger(t)
            }
            Param::Heading(f) => {
                let mut h = self.heading.clone();
                f.set(&mut h, value);
                ParamChange::Heading(h)
            }
            Param::Current(f) => {
                let mut c = self.model.current.clone();
                f.set(&mut c, value);
                c.check_speed("current")?;
                ParamChange::Current(c)
            }
            Param::Disturbance(f) => {
                let mut d = self.disturbance.params().clone();
                f.set(&mut d, value);
                ParamChange::Disturbance(d)
            }
        })
    }

    /// Apply a change produced by [`Robot::prepare_typed`] or [`Robot::prepare_param`].
    pub fn apply_param(&mut self, change: ParamChange) {
        match change {
            ParamChange::Gait(p) => {
                let sup = self.gait.params().1.clone();
                self.gait.set_params(&p, &sup);
            }
            ParamChange::Suppression(p) => {
                let g = self.gait.params().0.clone();
                self.gait.set_params(&g, &p);
            }
            ParamChange::Trigger(p) => {
                let was = self.trigger.params().observer_update;
                self.trigger.set_validated_params(&p);
                if was != p.observer_update && p.observer_update == ObserverUpdate::OutputPredictor
                {
                    // the output prediction starts from the held measurement, as ZOH used it
                    self.observer.set_y_pred(self.trigger.transmitted());
                }
            }
            ParamChange::Heading(p) => {
                self.guidance.set_heading(&p);
                self.heading = p;
            }
            ParamChange::Current(p) => self.model.current = p,
            ParamChange::Disturbance(p) => self.disturbance.set_params(&p),
        }
    }

    /// Validate and apply `section.key = value`.
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<()> {
        self.set_typed(Param::from_key(name)?, value)
    }

    /// Validate and apply `p = value`.
    pub fn set_typed(&mut self, p: Param, value: f64) -> Result<()> {
        let change = self.prepare_typed(p, value)?;
        self.apply_param(change);
        Ok(())
    }

    /// The current value of a settable parameter `section.key`.
    pub fn get_param(&self, name: &str) -> Result<f64> {
        Ok(self.get_typed(Param::from_key(name)?))
    }

    /// The current value of `p` (a switch as 0 or 1; `heading.phi_0_max` the bound in force).
    pub fn get_typed(&self, p: Param) -> f64 {
        match p {
            Param::Gait(f) => f.get(self.gait.params().0),
            Param::Suppression(f) => f.get(self.gait.params().1),
            Param::Trigger(f) => f.get(self.trigger.params()),
            Param::Heading(HeadingField::Phi0Max) => self.guidance.phi_0_max(),
            Param::Heading(f) => f.get(&self.heading).unwrap_or(f64::NAN),
            Param::Current(f) => f.get(&self.model.current),
            Param::Disturbance(f) => f.get(self.disturbance.params()),
        }
    }

    /// The current gait and suppression parameters (Eq. 2, 27).
    pub fn gait_params(&self) -> (&GaitParams, &SuppressionParams) {
        self.gait.params()
    }

    /// Set the gait and suppression parameters at once (equal to applying
    /// [`ParamChange::Gait`] then [`ParamChange::Suppression`], with one weight update).
    pub fn set_gait_params(&mut self, gait: &GaitParams, sup: &SuppressionParams) {
        self.gait.set_params(gait, sup);
    }

    /// The current trigger parameters (Eq. 39-43).
    pub fn trigger_params(&self) -> &TriggerParams {
        self.trigger.params()
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::robot;
    use super::*;
    use crate::sim::config::Config;

    #[test]
    fn set_param_rejects_bad_values_and_keeps_old() {
        let mut r = robot(Config::default());
        assert!(r.set_param("gait.alpha", 3.0).is_err());
        assert_eq!(r.get_param("gait.alpha").unwrap(), 0.06);
        assert!(r.set_param("gait.alpha", f64::NAN).is_err());
        assert!(r.set_param("nope", 1.0).is_err());
        r.set_param("trigger.eps", 2.0).unwrap();
        assert_eq!(r.get_param("trigger.eps").unwrap(), 2.0);
    }

    proptest::proptest! {
        /// The typed setter gives the parameters the JSON round trip of the section (its
        /// previous implementation) gives, bit for bit, and accepts exactly what the section's
        /// validation accepts.
        #[test]
        fn typed_setter_equals_the_json_patch_of_the_section(
            i in 0..crate::sim::params::N_PARAMS,
            v in proptest::prop_oneof![
                proptest::num::f64::NORMAL,
                -3.0..70.0f64,
                0.0..1e-3f64,
                proptest::sample::select(vec![0.0, 1.0, -0.0, 0.5, 2.0, 1e-300]),
            ],
        ) {
            let r = robot(Config::default());
            let spec = &crate::sim::params::PARAMS[i];
            let (section, field) = spec.key.split_once('.').unwrap();
            let json = |c: &ParamChange| match c {
                ParamChange::Gait(p) => serde_json::to_value(p),
                ParamChange::Suppression(p) => serde_json::to_value(p),
                ParamChange::Trigger(p) => serde_json::to_value(p),
                ParamChange::Heading(p) => serde_json::to_value(p),
                ParamChange::Current(p) => serde_json::to_value(p),
                ParamChange::Disturbance(p) => serde_json::to_value(p),
            }
            .unwrap();
            // the reference: the section as JSON with the field replaced, validated whole
            let mut cfg = serde_json::to_value(r.config()).unwrap();
            let old = cfg[section][field].clone();
            cfg[section][field] = if old.is_boolean() {
                serde_json::json!(v != 0.0)
            } else {
                serde_json::json!(v)
            };
            let reference = Config::from_json(&cfg.to_string());
            match r.prepare_param(spec.key, v) {
                Ok(change) => {
                    let want = reference.expect("the section's validation accepts it");
                    let want = serde_json::to_value(&want).unwrap();
                    proptest::prop_assert_eq!(&json(&change), &want[section]);
                    if let Some(x) = json(&change)[field].as_f64() {
                        proptest::prop_assert_eq!(x.to_bits(), v.to_bits());
                    }
                }
                Err(e) => {
                    // switches take only 0 and 1 (the JSON patch read any number as a switch)
                    let switch = old.is_boolean() && v != 0.0 && v != 1.0;
                    proptest::prop_assert!(switch || reference.is_err(), "{}: {}", spec.key, e);
                    proptest::prop_assert!(e.to_string().starts_with(spec.key), "{}", e);
                }
            }
        }
    }
}
