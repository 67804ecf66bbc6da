//! The public scenario format: one nested structure with a section per concept.
//!
//! Every key has a default equal to the paper's value where the paper gives one (Table 4 for the
//! robot and gait, Table 2 for the disturbances, Table 3 case 1 for the initial state); the gains
//! the paper omits are documented where their section is defined. The format is the same as a
//! Python dict or a TOML file (`usr_gym` converts either to JSON and calls [`Config::from_json`]).
//! Unknown keys, wrong types and out-of-range values are rejected with the dotted key in the
//! message, e.g. `robot.n_links: must be an integer in [2, 64], got 1`.

use crate::control::controller::ControllerParams;
use crate::control::gait::{GaitParams, SuppressionParams};
use crate::control::observer::ObserverParams;
use crate::control::trigger::TriggerParams;
use crate::error::{check_range, config_err, Error, Result};
use crate::guidance::los::{GuidanceParams, HeadingParams};
use crate::guidance::path::PathParams;
use crate::plant::model::{CurrentParams, DivergenceParams, RobotParams};
use crate::sim::metrics::MetricsParams;
use crate::world::current::CurrentSchedule;
use crate::world::disturbance::DisturbanceParams;
use crate::world::faults::FaultParams;
use serde::{Deserialize, Serialize};

/// The initial state of the centre of mass and the heading (Table 3): [`InitialParams::values`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitialState {
    /// m, position x.
    pub px: f64,
    /// m, position y.
    pub py: f64,
    /// m/s, velocity x (`px'`).
    pub vx: f64,
    /// m/s, velocity y (`py'`).
    pub vy: f64,
    /// rad, heading.
    pub theta: f64,
}

/// Initial state (section `initial`): one of Table 3's three cases, or explicit values.
///
/// Table 3 gives `(px, py, px', py', theta)`; the world-frame velocity is converted to the body
/// frame, `v_t = px' cos(theta) + py' sin(theta)`, `v_n = -px' sin(theta) + py' cos(theta)`.
/// Joint angles and rates, the heading rate and the observer's estimates start at zero (Table 4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialParams {
    /// Table 3 case 1, 2 or 3; 0 uses the explicit fields below. Default 1.
    pub case: u8,
    /// m, centre-of-mass x (explicit case only).
    pub px: f64,
    /// m, centre-of-mass y (explicit case only).
    pub py: f64,
    /// rad, mean heading (explicit case only).
    pub theta: f64,
    /// m/s, world-frame velocity x (explicit case only).
    pub vx: f64,
    /// m/s, world-frame velocity y (explicit case only).
    pub vy: f64,
}

impl Default for InitialParams {
    fn default() -> Self {
        Self {
            case: 1,
            px: -0.5,
            py: 0.3,
            theta: 0.0,
            vx: 0.0,
            vy: 0.0,
        }
    }
}

impl InitialParams {
    /// The initial state of Table 3's case, or the explicit values when `case = 0`.
    pub fn values(&self) -> InitialState {
        use std::f64::consts::{FRAC_PI_4, PI};
        let (px, py, vx, vy, theta) = match self.case {
            1 => (-0.5, 0.3, 0.1, -0.1, 0.0),
            2 => (0.5, 0.3, -0.1, -0.1, PI),
            3 => (-0.5, -0.3, 0.1, 0.1, FRAC_PI_4),
            _ => (self.px, self.py, self.vx, self.vy, self.theta),
        };
        InitialState {
            px,
            py,
            vx,
            vy,
            theta,
        }
    }

    /// Check the case number and the explicit values.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        if self.case > 3 {
            return Err(config_err(
                format!("{prefix}.case"),
                format!(
                    "must be 0 (explicit) or a Table 3 case 1, 2 or 3, got {}",
                    self.case
                ),
            ));
        }
        check_range(&format!("{prefix}.px"), self.px, -1e4, 1e4)?;
        check_range(&format!("{prefix}.py"), self.py, -1e4, 1e4)?;
        check_range(&format!("{prefix}.theta"), self.theta, -10.0, 10.0)?;
        check_range(&format!("{prefix}.vx"), self.vx, -2.0, 2.0)?;
        check_range(&format!("{prefix}.vy"), self.vy, -2.0, 2.0)?;
        Ok(())
    }
}

/// A whole scenario. See the module docs and `docs/config.md` for every key.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// s, integration step of the fixed-step RK4 (default 1 ms), allowed [1e-5, 0.01].
    pub dt: f64,
    /// Vectorised math (default true): the fixed-time ESO's `psi` (20) through
    /// [`crate::plant::fastmath`]'s `exp`/`ln` (below 1 ulp each; `pow` within about 1e-14 relative of
    /// libm), the closed-form `(D D^T)^-1` solve, and the gait's sines by angle addition (within
    /// about 1e-15 per joint of libm). `false` runs the straightforward path everywhere (libm,
    /// Thomas sweep): the reference the tests compare against.
    pub fast_math: bool,
    /// Robot geometry and hydrodynamics (Table 4).
    pub robot: RobotParams,
    /// Constant ocean current (m/s); with a `current_schedule`, the current before its first
    /// switch.
    pub current: CurrentParams,
    /// Time-varying ocean current: switches with linear ramps (default none).
    pub current_schedule: CurrentSchedule,
    /// Lateral undulation gait (Eq. 2, Table 4).
    pub gait: GaitParams,
    /// Head suppression (Eq. 27-28).
    pub suppression: SuppressionParams,
    /// Desired path.
    pub path: PathParams,
    /// LOS guidance (Eq. 22-25).
    pub guidance: GuidanceParams,
    /// Heading law (Eq. 26).
    pub heading: HeadingParams,
    /// Extended state observer (Eq. 19-20).
    pub observer: ObserverParams,
    /// Joint controller (Eq. 29-36, 44-48, PD).
    pub controller: ControllerParams,
    /// Event triggering (Eq. 39-43).
    pub trigger: TriggerParams,
    /// Joint disturbances (Table 2).
    pub disturbance: DisturbanceParams,
    /// Initial state (Table 3).
    pub initial: InitialParams,
    /// Limits beyond which a robot is flagged as diverged.
    pub divergence: DivergenceParams,
    /// Metric definitions (settling threshold, ...).
    pub metrics: MetricsParams,
    /// Joint failure (torque saturation is `controller.torque_limit`).
    pub faults: FaultParams,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            fast_math: true,
            robot: RobotParams::default(),
            current: CurrentParams::default(),
            current_schedule: CurrentSchedule::default(),
            gait: GaitParams::default(),
            suppression: SuppressionParams::default(),
            path: PathParams::default(),
            guidance: GuidanceParams::default(),
            heading: HeadingParams::default(),
            observer: ObserverParams::default(),
            controller: ControllerParams::default(),
            trigger: TriggerParams::default(),
            disturbance: DisturbanceParams::default(),
            initial: InitialParams::default(),
            divergence: DivergenceParams::default(),
            metrics: MetricsParams::default(),
            faults: FaultParams::default(),
        }
    }
}

impl Config {
    /// Parse a JSON document (a nested object; missing keys take their defaults) and validate it.
    pub fn from_json(text: &str) -> Result<Config> {
        // A first pass over the untyped document: serde alone would read a section given as a
        // list positionally (`"robot": [5]` -> `n_links = 5`) and reports a non-string where a
        // named choice belongs only as "expected value".
        if let Ok(doc) = serde_json::from_str::<serde_json::Value>(text) {
            let defaults = serde_json::to_value(Config::default()).expect("config serialises");
            check_shape(&doc, &defaults, "")?;
        }
        let de = &mut serde_json::Deserializer::from_str(text);
        let cfg: Config = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let msg = inner.to_string();
            // serde's messages end with " at line L column C": drop that, the path says where.
            let msg = match msg.rfind(" at line ") {
                Some(i) => msg[..i].to_string(),
                None => msg,
            };
            let field = if path == "." || path.is_empty() {
                "config".to_string()
            } else {
                path
            };
            if msg.starts_with("invalid type") {
                Error::Type {
                    field,
                    message: msg,
                }
            } else if msg == "trailing characters" {
                // serde_json's message for a fixed-length array given too many elements
                let n = default_at(&field).and_then(|d| d.as_array().map(Vec::len));
                config_err(
                    field,
                    match n {
                        Some(n) => format!(
                            "invalid length: too many elements, expected an array of length {n}"
                        ),
                        None => msg,
                    },
                )
            } else {
                // unknown keys: name the offending key itself, not only its section
                let field = match (msg.strip_prefix("unknown field `"), msg.find('`')) {
                    (Some(rest), Some(_)) => {
                        let key = rest.split('`').next().unwrap_or("");
                        if field == "config" {
                            key.to_string()
                        } else if field.ends_with(key) {
                            field
                        } else {
                            format!("{field}.{key}")
                        }
                    }
                    _ => field,
                };
                config_err(field, msg)
            }
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The configuration as JSON (every key, defaults filled in): the exact record of a run.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("config serialises")
    }

    /// Check every section; the first violation is returned with its dotted key.
    pub fn validate(&self) -> Result<()> {
        check_range("dt", self.dt, 1e-5, 0.01)?;
        self.robot.validate("robot")?;
        self.current.validate("current")?;
        self.current_schedule.validate("current_schedule")?;
        self.gait.validate("gait")?;
        self.suppression.validate("suppression")?;
        self.path.validate("path")?;
        self.guidance.validate("guidance")?;
        self.heading.validate("heading")?;
        self.observer.validate("observer")?;
        self.controller.validate("controller")?;
        self.trigger.validate("trigger")?;
        self.disturbance.validate("disturbance")?;
        self.initial.validate("initial")?;
        self.divergence.validate("divergence")?;
        self.metrics.validate("metrics")?;
        self.faults.validate("faults", self.robot.n_joints())?;
        Ok(())
    }
}

/// The default value at a dotted key such as `path.waypoints[0]`, if there is one.
fn default_at(field: &str) -> Option<serde_json::Value> {
    let mut pointer = String::new();
    for seg in field.split('.').flat_map(|part| part.split('[')) {
        pointer.push('/');
        pointer.push_str(seg.trim_end_matches(']'));
    }
    let defaults = serde_json::to_value(Config::default()).ok()?;
    defaults.pointer(&pointer).cloned()
}

/// serde's wording for the kind of a JSON value (integer `3`, sequence, ...).
fn describe(v: &serde_json::Value) -> String {
    use serde_json::Value;
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("boolean `{b}`"),
        Value::Number(n) if n.is_f64() => format!("floating point `{n}`"),
        Value::Number(n) => format!("integer `{n}`"),
        Value::String(s) => format!("string {s:?}"),
        Value::Array(_) => "sequence".into(),
        Value::Object(_) => "map".into(),
    }
}

/// The allowed names of the named-choice key `field`, as serde lists them
/// (one of `line`, `circle` / `zoh` or `output_predictor`).
fn choices(field: &str) -> String {
    let mut doc = serde_json::Value::String("\u{1}".into());
    for key in field.rsplit('.') {
        let mut m = serde_json::Map::new();
        m.insert(key.to_string(), doc);
        doc = serde_json::Value::Object(m);
    }
    match serde_json::from_value::<Config>(doc) {
        Err(e) => {
            let msg = e.to_string();
            match msg.split_once("expected ") {
                Some((_, rest)) => rest.to_string(),
                None => "a string (see docs/config.md)".into(),
            }
        }
        Ok(_) => "a string (see docs/config.md)".into(),
    }
}

/// Walk `doc` along the default configuration `defaults`: every section (an object in the
/// defaults) must be an object, and every named choice (a string in the defaults) a string.
/// Keys the defaults do not have are left to the typed pass, which names them.
fn check_shape(doc: &serde_json::Value, defaults: &serde_json::Value, path: &str) -> Result<()> {
    use serde_json::Value;
    let name = || {
        if path.is_empty() {
            "config".to_string()
        } else {
            path.to_string()
        }
    };
    match (defaults, doc) {
        (Value::Object(dm), Value::Object(vm)) => {
            for (k, v) in vm {
                if let Some(d) = dm.get(k) {
                    let sub = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    check_shape(v, d, &sub)?;
                }
            }
            Ok(())
        }
        (Value::Object(_), other) => Err(Error::Type {
            field: name(),
            message: format!(
                "invalid type: {}, expected a section: a table of keys (a dict)",
                describe(other)
            ),
        }),
        (Value::String(_), other) if !other.is_string() => Err(Error::Type {
            field: name(),
            message: format!(
                "invalid type: {}, expected a string, {}",
                describe(other),
                choices(path)
            ),
        }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_table_4() {
        let c = Config::default();
        c.validate().unwrap();
        assert_eq!(c.robot.n_links, 10);
        assert_eq!(c.robot.l, 0.14);
        assert_eq!(c.robot.c_t, 0.5);
        assert_eq!(c.robot.c_n, 3.0);
        assert_eq!(c.gait.alpha, 0.06);
        assert_eq!(c.dt, 1e-3);
        assert_eq!(c.initial.values().px, -0.5);
    }

    #[test]
    fn empty_json_is_the_default_and_round_trips() {
        let c = Config::from_json("{}").unwrap();
        assert_eq!(c, Config::default());
        let back = Config::from_json(&c.to_json()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = Config::from_json(r#"{"robot": {"n_linkz": 5}}"#).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("robot.n_linkz"), "{msg}");
        let e = Config::from_json(r#"{"bogus": 1}"#).unwrap_err();
        assert!(e.to_string().starts_with("bogus"), "{e}");
    }

    #[test]
    fn wrong_types_are_type_errors_naming_the_key() {
        let e = Config::from_json(r#"{"gait": {"alpha": "big"}}"#).unwrap_err();
        assert!(matches!(e, Error::Type { .. }), "{e:?}");
        assert!(e.to_string().starts_with("gait.alpha"), "{e}");
    }

    #[test]
    fn out_of_range_values_are_named() {
        let e = Config::from_json(r#"{"dt": 1.0}"#).unwrap_err();
        assert!(e.to_string().starts_with("dt:"), "{e}");
        let e = Config::from_json(r#"{"initial": {"case": 7}}"#).unwrap_err();
        assert!(e.to_string().starts_with("initial.case"), "{e}");
        let e = Config::from_json(r#"{"controller": {"surface": {"q": 0.95}}}"#).unwrap_err();
        assert!(e.to_string().starts_with("controller.surface.q"), "{e}");
    }

    #[test]
    fn sections_must_be_tables_and_choices_strings() {
        for doc in [
            r#"{"robot": [5]}"#,
            r#"{"robot": []}"#,
            r#"{"controller": {"surface": [2.0]}}"#,
        ] {
            let e = Config::from_json(doc).unwrap_err();
            assert!(matches!(e, Error::Type { .. }), "{doc}: {e:?}");
            assert!(e.to_string().contains("expected a section"), "{e}");
        }
        let e = Config::from_json(r#"{"controller": {"kind": 3}}"#).unwrap_err();
        assert!(matches!(e, Error::Type { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(
            msg.starts_with("controller.kind: invalid type: integer `3`"),
            "{msg}"
        );
        assert!(
            msg.contains("`fixed_time`") && msg.contains("`pd`"),
            "{msg}"
        );
        let e = Config::from_json(r#"{"heading": {"kind": null}}"#).unwrap_err();
        assert!(e.to_string().contains("`los` or `off`"), "{e}");
        let e = Config::from_json(r#"{"path": {"waypoints": [[0, 0, 1], [1, 1]]}}"#).unwrap_err();
        assert_eq!(
            e.to_string(),
            "path.waypoints[0]: invalid length: too many elements, expected an array of length 2"
        );
        // a null optional value and a number where null is the default stay valid
        Config::from_json(r#"{"heading": {"phi_0_max": 0.5}}"#).unwrap();
    }

    #[test]
    fn table_3_cases() {
        let mut p = InitialParams::default();
        for (case, theta) in [
            (1u8, 0.0),
            (2, std::f64::consts::PI),
            (3, std::f64::consts::FRAC_PI_4),
        ] {
            p.case = case;
            assert_eq!(p.values().theta, theta);
        }
    }
}
