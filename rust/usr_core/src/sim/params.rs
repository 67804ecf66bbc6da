//! The run-time parameters: one table of every parameter an agent or a user can set on a robot
//! between steps ([`crate::sim::robot::Robot::set_typed`], [`crate::sim::batch::Batch::set_param`],
//! Python's `BatchSimulator.set_params`).
//!
//! Each row ([`ParamSpec`]) gives the config's dotted key, a short name, the unit, the allowed
//! range (the constants the sections' `validate` functions check, so the table states what
//! validation accepts), the action range and scale of the parameters an RL agent controls, the
//! paper's value with its table or equation where the paper gives one, and a one-line
//! description; the default is read from [`Config::default`] ([`ParamSpec::default_value`]).
//! A parameter is addressed by the typed [`Param`] (no string handling on the hot path) or by
//! its key ([`Param::from_key`]). The Python package builds its action table, the paper's
//! parameter values and the documentation's parameter tables from this table
//! (`usr_gym.param_specs()`).

use crate::control::gait::{GaitParams, SuppressionParams};
use crate::control::trigger::TriggerParams;
use crate::error::{config_err, Error, Range, Result};
use crate::guidance::los::HeadingParams;
use crate::plant::model::CurrentParams;
use crate::sim::config::Config;
use crate::world::disturbance::DisturbanceParams;
use std::f64::consts::PI;
use std::sync::OnceLock;

/// The config sections whose parameters can be set per robot at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Section {
    /// `gait` (Eq. 2).
    Gait,
    /// `suppression` (Eq. 27).
    Suppression,
    /// `trigger` (Eq. 39-43).
    Trigger,
    /// `heading` (Eq. 26).
    Heading,
    /// `current` (Eq. 1).
    Current,
    /// `disturbance` (Table 2).
    Disturbance,
}

impl Section {
    /// Every settable section, in table order.
    pub const ALL: [Section; 6] = [
        Section::Gait,
        Section::Suppression,
        Section::Trigger,
        Section::Heading,
        Section::Current,
        Section::Disturbance,
    ];

    /// The config section's name.
    pub const fn name(self) -> &'static str {
        match self {
            Section::Gait => "gait",
            Section::Suppression => "suppression",
            Section::Trigger => "trigger",
            Section::Heading => "heading",
            Section::Current => "current",
            Section::Disturbance => "disturbance",
        }
    }

    /// The section named `name`.
    pub fn from_name(name: &str) -> Option<Section> {
        Section::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// Fields of section `gait` that can be set at run time.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GaitField {
    Alpha,
    Omega,
    Beta,
    SmoothingTau,
}

/// Fields of section `suppression` that can be set at run time.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SuppressionField {
    Enabled,
    Varsigma,
    Kappa,
    SuppressOffset,
}

/// Fields of section `trigger` that can be set at run time.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TriggerField {
    Eps,
    Sigma0,
    Sigma1,
    LambdaE,
    K1,
    Gamma,
    Mu1,
    Mu2,
    Eta0,
    MaxInterval,
}

/// Fields of section `heading` that can be set at run time.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HeadingField {
    Phi0,
    KS,
    KTheta,
    Phi0Max,
}

/// Fields of section `current` that can be set at run time.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CurrentField {
    UX,
    UY,
}

/// Fields of section `disturbance` that can be set at run time.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DisturbanceField {
    NoiseStd,
    ExtAmp1,
    ExtFreq1,
    ExtAmp2,
    ExtFreq2,
    StateGain,
    CompDm,
    CompDc,
    CompDg,
    CompAmp,
    CompFreq,
}

/// One run-time parameter: a section and one of its fields.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Param {
    Gait(GaitField),
    Suppression(SuppressionField),
    Trigger(TriggerField),
    Heading(HeadingField),
    Current(CurrentField),
    Disturbance(DisturbanceField),
}

/// Whether a parameter is a real number or a switch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ValueKind {
    /// A real number in [`ParamSpec::range`].
    Real,
    /// A switch, set and read as 0 (false) or 1 (true).
    Bool,
}

impl ValueKind {
    /// `"real"` or `"bool"`.
    pub const fn name(self) -> &'static str {
        match self {
            ValueKind::Real => "real",
            ValueKind::Bool => "bool",
        }
    }
}

/// How an action in `[-1, 1]` maps onto a parameter's action range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    /// `p = lo + (a + 1) / 2 (hi - lo)`.
    Linear,
    /// The same in `log p` (needs `lo > 0`).
    Log,
}

impl Scale {
    /// `"linear"` or `"log"`.
    pub const fn name(self) -> &'static str {
        match self {
            Scale::Linear => "linear",
            Scale::Log => "log",
        }
    }
}

/// The range an RL action maps onto (the environment's default `action_ranges`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionRange {
    /// Value at action -1.
    pub lo: f64,
    /// Value at action +1.
    pub hi: f64,
    /// Linear or logarithmic mapping.
    pub scale: Scale,
}

/// A value the paper gives, with where it gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperValue {
    /// The value, in the parameter's unit.
    pub value: f64,
    /// Where in the paper: a table, an equation or a section.
    pub source: &'static str,
}

/// One row of the run-time parameter table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    /// The typed address.
    pub param: Param,
    /// The config's dotted key, `section.field`.
    pub key: &'static str,
    /// Short name (the action parameter's name where there is one), unique in the table.
    pub name: &'static str,
    /// Unit (`1` for dimensionless, `^` for powers: `rad^2`).
    pub unit: &'static str,
    /// Real number or switch.
    pub kind: ValueKind,
    /// What validation accepts (a switch: 0 or 1).
    pub range: Range,
    /// The action range and scale for the parameters an RL agent sets.
    pub action: Option<ActionRange>,
    /// The paper's value, where the paper gives one.
    pub paper: Option<PaperValue>,
    /// What the parameter does, in one line.
    pub description: &'static str,
}

impl ParamSpec {
    /// The config section.
    pub fn section(&self) -> Section {
        self.param.section()
    }

    /// The key's field part (after the dot).
    pub fn field(&self) -> &'static str {
        let (_, f) = self.key.split_once('.').expect("keys are section.field");
        f
    }

    /// The default (the value in [`Config::default`]); `None` where the default is derived from
    /// the robot (`heading.phi_0_max`).
    pub fn default_value(&self) -> Option<f64> {
        static DEFAULTS: OnceLock<Vec<Option<f64>>> = OnceLock::new();
        DEFAULTS.get_or_init(|| {
            let cfg = Config::default();
            PARAMS.iter().map(|s| config_value(&cfg, s.param)).collect()
        })[self.param.index()]
    }

    /// Check `value` against the table (finite and inside [`ParamSpec::range`]; a switch 0 or 1),
    /// with an error naming the key and what is allowed. The range of `trigger.sigma_0` depends
    /// on `trigger.kind` ([`TriggerParams::check_sigma_0`]); this checks the table's (the static
    /// and dynamic rules').
    pub fn check(&self, value: f64) -> Result<()> {
        match self.kind {
            ValueKind::Real => self.range.check(self.key, value),
            ValueKind::Bool if value == 0.0 || value == 1.0 => Ok(()),
            ValueKind::Bool => Err(config_err(
                self.key,
                format!("must be 0 (false) or 1 (true), got {value}"),
            )),
        }
    }
}

impl Param {
    /// The row of this parameter in [`PARAMS`].
    pub fn index(self) -> usize {
        match self {
            Param::Gait(f) => f as usize,
            Param::Suppression(f) => 4 + f as usize,
            Param::Trigger(f) => 8 + f as usize,
            Param::Heading(f) => 18 + f as usize,
            Param::Current(f) => 22 + f as usize,
            Param::Disturbance(f) => 24 + f as usize,
        }
    }

    /// The table row.
    pub fn spec(self) -> &'static ParamSpec {
        &PARAMS[self.index()]
    }

    /// The config section.
    pub fn section(self) -> Section {
        match self {
            Param::Gait(_) => Section::Gait,
            Param::Suppression(_) => Section::Suppression,
            Param::Trigger(_) => Section::Trigger,
            Param::Heading(_) => Section::Heading,
            Param::Current(_) => Section::Current,
            Param::Disturbance(_) => Section::Disturbance,
        }
    }

    /// The dotted key.
    pub fn key(self) -> &'static str {
        self.spec().key
    }

    /// The parameter with dotted key `key`. Errors say what is wrong: not `section.field`, a
    /// section that cannot be set per robot, a field that is not numeric (set it in the
    /// config), or an unknown field (listing the section's settable fields).
    pub fn from_key(key: &str) -> Result<Param> {
        if let Some(s) = PARAMS.iter().find(|s| s.key == key) {
            return Ok(s.param);
        }
        let names: Vec<&str> = Section::ALL.iter().map(|s| s.name()).collect();
        let (section, _) = key.split_once('.').ok_or_else(|| {
            Error::Invalid(format!(
                "parameter name must be 'section.key' with section one of {names:?}, got '{key}'"
            ))
        })?;
        let Some(sec) = Section::from_name(section) else {
            return Err(Error::Invalid(format!(
                "parameter section '{section}' cannot be set per robot; settable sections: {names:?}"
            )));
        };
        if NOT_NUMERIC.contains(&key) {
            return Err(Error::Invalid(format!(
                "parameter '{key}' is not numeric and cannot be set per robot (set it in the config)"
            )));
        }
        let fields: Vec<&str> = PARAMS
            .iter()
            .filter(|s| s.section() == sec)
            .map(ParamSpec::field)
            .collect();
        Err(Error::Invalid(format!(
            "unknown parameter '{key}'; settable keys of this section: {fields:?}"
        )))
    }
}

/// The keys of the settable sections that are not numbers (kinds and readings): set in the
/// config, not per robot.
pub const NOT_NUMERIC: [&str; 5] = [
    "trigger.kind",
    "trigger.eta_sign",
    "trigger.observer_update",
    "heading.kind",
    "disturbance.kind",
];

/// `get` and `set` of a field enum whose fields are all reals of one params struct.
macro_rules! real_fields {
    ($field:ident, $params:ty, { $($variant:ident => $name:ident),* $(,)? }) => {
        impl $field {
            /// The field's value in `p`.
            pub fn get(self, p: &$params) -> f64 {
                match self {
                    $(Self::$variant => p.$name,)*
                }
            }

            /// Set the field of `p` to `v` (unchecked: see [`ParamSpec::check`]).
            pub fn set(self, p: &mut $params, v: f64) {
                match self {
                    $(Self::$variant => p.$name = v,)*
                }
            }
        }
    };
}

real_fields!(GaitField, GaitParams, {
    Alpha => alpha,
    Omega => omega,
    Beta => beta,
    SmoothingTau => smoothing_tau,
});

real_fields!(TriggerField, TriggerParams, {
    Eps => eps,
    Sigma0 => sigma_0,
    Sigma1 => sigma_1,
    LambdaE => lambda_e,
    K1 => k_1,
    Gamma => gamma,
    Mu1 => mu_1,
    Mu2 => mu_2,
    Eta0 => eta_0,
    MaxInterval => max_interval,
});

real_fields!(CurrentField, CurrentParams, { UX => u_x, UY => u_y });

real_fields!(DisturbanceField, DisturbanceParams, {
    NoiseStd => noise_std,
    ExtAmp1 => ext_amp_1,
    ExtFreq1 => ext_freq_1,
    ExtAmp2 => ext_amp_2,
    ExtFreq2 => ext_freq_2,
    StateGain => state_gain,
    CompDm => comp_dm,
    CompDc => comp_dc,
    CompDg => comp_dg,
    CompAmp => comp_amp,
    CompFreq => comp_freq,
});

impl SuppressionField {
    /// The field's value in `p` (a switch as 0 or 1).
    pub fn get(self, p: &SuppressionParams) -> f64 {
        match self {
            SuppressionField::Enabled => bool_value(p.enabled),
            SuppressionField::Varsigma => p.varsigma,
            SuppressionField::Kappa => p.kappa,
            SuppressionField::SuppressOffset => bool_value(p.suppress_offset),
        }
    }

    /// Set the field of `p` to `v` (a switch: `v != 0`; unchecked: see [`ParamSpec::check`]).
    pub fn set(self, p: &mut SuppressionParams, v: f64) {
        match self {
            SuppressionField::Enabled => p.enabled = v != 0.0,
            SuppressionField::Varsigma => p.varsigma = v,
            SuppressionField::Kappa => p.kappa = v,
            SuppressionField::SuppressOffset => p.suppress_offset = v != 0.0,
        }
    }
}

impl HeadingField {
    /// The field's value in `p`; `None` for an unset `phi_0_max` (the robot's default bound).
    pub fn get(self, p: &HeadingParams) -> Option<f64> {
        match self {
            HeadingField::Phi0 => Some(p.phi_0),
            HeadingField::KS => Some(p.k_s),
            HeadingField::KTheta => Some(p.k_theta),
            HeadingField::Phi0Max => p.phi_0_max,
        }
    }

    /// Set the field of `p` to `v` (unchecked: see [`ParamSpec::check`]).
    pub fn set(self, p: &mut HeadingParams, v: f64) {
        match self {
            HeadingField::Phi0 => p.phi_0 = v,
            HeadingField::KS => p.k_s = v,
            HeadingField::KTheta => p.k_theta = v,
            HeadingField::Phi0Max => p.phi_0_max = Some(v),
        }
    }
}

fn bool_value(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// The value of `p` in the configuration `cfg`; `None` for an unset `heading.phi_0_max`.
pub fn config_value(cfg: &Config, p: Param) -> Option<f64> {
    match p {
        Param::Gait(f) => Some(f.get(&cfg.gait)),
        Param::Suppression(f) => Some(f.get(&cfg.suppression)),
        Param::Trigger(f) => Some(f.get(&cfg.trigger)),
        Param::Heading(f) => f.get(&cfg.heading),
        Param::Current(f) => Some(f.get(&cfg.current)),
        Param::Disturbance(f) => Some(f.get(&cfg.disturbance)),
    }
}

const SWITCH: Range = Range::closed(0.0, 1.0);

const fn real(
    param: Param,
    key: &'static str,
    name: &'static str,
    unit: &'static str,
    range: Range,
    description: &'static str,
) -> ParamSpec {
    ParamSpec {
        param,
        key,
        name,
        unit,
        kind: ValueKind::Real,
        range,
        action: None,
        paper: None,
        description,
    }
}

const fn switch(
    param: Param,
    key: &'static str,
    name: &'static str,
    description: &'static str,
) -> ParamSpec {
    ParamSpec {
        param,
        key,
        name,
        unit: "1",
        kind: ValueKind::Bool,
        range: SWITCH,
        action: None,
        paper: None,
        description,
    }
}

impl ParamSpec {
    const fn action(mut self, lo: f64, hi: f64, scale: Scale) -> ParamSpec {
        self.action = Some(ActionRange { lo, hi, scale });
        self
    }

    const fn paper(mut self, value: f64, source: &'static str) -> ParamSpec {
        self.paper = Some(PaperValue { value, source });
        self
    }
}

use DisturbanceField as D;
use GaitField as G;
use HeadingField as H;
use Param as P;
use SuppressionField as S;
use TriggerField as T;

/// Number of run-time parameters.
pub const N_PARAMS: usize = 35;

/// The table, ordered by section (gait, suppression, trigger, heading, current, disturbance) and
/// within a section by the config's field order; row `i` is `Param` with `index() == i`. The
/// eight rows with an action range are the RL action parameters, in the order of the
/// observation's `param_*` elements.
pub static PARAMS: [ParamSpec; N_PARAMS] = [
    real(P::Gait(G::Alpha), "gait.alpha", "alpha", "rad", GaitParams::ALPHA_RANGE,
        "gait amplitude (Eq. 2, 28)")
        .action(0.02, 0.15, Scale::Linear)
        .paper(0.06, "Table 4"),
    real(P::Gait(G::Omega), "gait.omega", "omega", "rad/s", GaitParams::OMEGA_RANGE,
        "gait angular frequency; the phase is integrated, psi' = omega (Eq. 2)")
        .action(0.5, 3.0, Scale::Linear)
        .paper(PI / 2.0, "Table 4"),
    real(P::Gait(G::Beta), "gait.beta", "beta", "rad", GaitParams::BETA_RANGE,
        "phase shift between neighbouring joints (Eq. 2)")
        .action(0.6, 1.6, Scale::Linear)
        .paper(PI / 3.0, "Table 4"),
    real(P::Gait(G::SmoothingTau), "gait.smoothing_tau", "smoothing_tau", "s",
        GaitParams::SMOOTHING_TAU_RANGE,
        "time constant with which alpha, beta and the suppression weights follow a change (not in the paper)"),
    switch(P::Suppression(S::Enabled), "suppression.enabled", "enabled",
        "1: the head suppression weight of Eq. 27 in Eq. 28; 0: weight 1 on every joint (Eq. 2)")
        .paper(1.0, "Eq. 28"),
    real(P::Suppression(S::Varsigma), "suppression.varsigma", "varsigma", "1",
        SuppressionParams::VARSIGMA_RANGE, "sharpness of the suppression function (Eq. 27)")
        .action(0.1, 5.0, Scale::Linear)
        .paper(2.0, "Sec. 4.3.5, Webots"),
    real(P::Suppression(S::Kappa), "suppression.kappa", "kappa", "joints",
        SuppressionParams::KAPPA_RANGE,
        "position of the suppression transition, joints counted from the head (Eq. 27)")
        .action(0.0, 6.0, Scale::Linear)
        .paper(2.0, "Sec. 4.3.5, Webots"),
    switch(P::Suppression(S::SuppressOffset), "suppression.suppress_offset", "suppress_offset",
        "1: the heading offset phi_0 inside the suppression weight (Eq. 28 as printed); 0: added after it")
        .paper(1.0, "Eq. 28"),
    real(P::Trigger(T::Eps), "trigger.eps", "eps", "1", TriggerParams::EPS_RANGE,
        "trigger gain of the event rule (Eq. 41)")
        .action(0.05, 5.0, Scale::Log),
    real(P::Trigger(T::Sigma0), "trigger.sigma_0", "sigma_0", "rad^2",
        TriggerParams::SIGMA_0_RANGE,
        "static part of the threshold sigma(t) (Eq. 42); trigger.kind = time also accepts 0")
        .action(1e-6, 1e-4, Scale::Log),
    real(P::Trigger(T::Sigma1), "trigger.sigma_1", "sigma_1", "rad^2",
        TriggerParams::SIGMA_1_RANGE,
        "initial extra of sigma(t), decaying with lambda_e (Eq. 42)"),
    real(P::Trigger(T::LambdaE), "trigger.lambda_e", "lambda_e", "1/s",
        TriggerParams::LAMBDA_E_RANGE, "decay rate of sigma(t) (Eq. 42)"),
    real(P::Trigger(T::K1), "trigger.k_1", "k_1", "1", TriggerParams::K_1_RANGE,
        "weight of the dynamic variable eta in the event rule (Eq. 41); 0 gives the static rule")
        .action(0.0, 30.0, Scale::Linear),
    real(P::Trigger(T::Gamma), "trigger.gamma", "gamma", "1/s", TriggerParams::GAMMA_RANGE,
        "decay rate of eta (Eq. 43)"),
    real(P::Trigger(T::Mu1), "trigger.mu_1", "mu_1", "1/s", TriggerParams::MU_1_RANGE,
        "weight of the measurement error norm(e_m)^2 in Eq. 43"),
    real(P::Trigger(T::Mu2), "trigger.mu_2", "mu_2", "1/s", TriggerParams::MU_2_RANGE,
        "weight of eps sigma(t) in Eq. 43"),
    real(P::Trigger(T::Eta0), "trigger.eta_0", "eta_0", "rad^2", TriggerParams::ETA_0_RANGE,
        "value of eta after a reset (Eq. 43)"),
    real(P::Trigger(T::MaxInterval), "trigger.max_interval", "max_interval", "s",
        TriggerParams::MAX_INTERVAL_RANGE,
        "longest time without an event before one is forced; 0: none (not in the paper)"),
    real(P::Heading(H::Phi0), "heading.phi_0", "phi_0", "rad", HeadingParams::PHI_0_RANGE,
        "constant joint offset used when heading.kind = off (Eq. 28)"),
    real(P::Heading(H::KS), "heading.k_s", "k_s", "1/m", HeadingParams::K_S_RANGE,
        "weight of the cross-track error in the heading law (Eq. 26)"),
    real(P::Heading(H::KTheta), "heading.k_theta", "k_theta", "rad",
        HeadingParams::K_THETA_RANGE, "saturation scale of the heading law (Eq. 26)"),
    real(P::Heading(H::Phi0Max), "heading.phi_0_max", "phi_0_max", "rad",
        HeadingParams::PHI_0_MAX_RANGE,
        "bound on abs(phi_0) added to Eq. 26; unset: Liljeback's bound (0.076 rad for Table 4)"),
    real(P::Current(CurrentField::UX), "current.u_x", "u_x", "m/s",
        CurrentParams::COMPONENT_RANGE,
        "ocean current along the inertial x axis (Eq. 1); the speed norm(u_x, u_y) is at most 2"),
    real(P::Current(CurrentField::UY), "current.u_y", "u_y", "m/s",
        CurrentParams::COMPONENT_RANGE,
        "ocean current along the inertial y axis (Eq. 1); the speed norm(u_x, u_y) is at most 2"),
    real(P::Disturbance(D::NoiseStd), "disturbance.noise_std", "noise_std", "rad/s^2",
        DisturbanceParams::NOISE_STD_RANGE,
        "standard deviation of the external kind's white noise w_k (Table 2)"),
    real(P::Disturbance(D::ExtAmp1), "disturbance.ext_amp_1", "ext_amp_1", "rad/s^2",
        DisturbanceParams::AMP_RANGE, "amplitude of the external kind's sine (Table 2)")
        .paper(0.5, "Table 2"),
    real(P::Disturbance(D::ExtFreq1), "disturbance.ext_freq_1", "ext_freq_1", "rad/s",
        DisturbanceParams::FREQ_RANGE, "angular frequency of the external kind's sine (Table 2)")
        .paper(0.00314, "Table 2"),
    real(P::Disturbance(D::ExtAmp2), "disturbance.ext_amp_2", "ext_amp_2", "rad/s^2",
        DisturbanceParams::AMP_RANGE, "amplitude of the external kind's cosine (Table 2)")
        .paper(0.2, "Table 2"),
    real(P::Disturbance(D::ExtFreq2), "disturbance.ext_freq_2", "ext_freq_2", "rad/s",
        DisturbanceParams::FREQ_RANGE, "angular frequency of the external kind's cosine (Table 2)")
        .paper(0.00628, "Table 2"),
    real(P::Disturbance(D::StateGain), "disturbance.state_gain", "state_gain", "1/s",
        DisturbanceParams::STATE_GAIN_RANGE, "gain of the state kind, d = state_gain phi' (Table 2)")
        .paper(2.0, "Table 2"),
    real(P::Disturbance(D::CompDm), "disturbance.comp_dm", "comp_dm", "1",
        DisturbanceParams::COMP_DM_RANGE,
        "composite kind's inertia error dM multiplying phi'' (Table 2)"),
    real(P::Disturbance(D::CompDc), "disturbance.comp_dc", "comp_dc", "1/s",
        DisturbanceParams::COMP_DC_RANGE,
        "composite kind's damping error dC multiplying phi' (Table 2)"),
    real(P::Disturbance(D::CompDg), "disturbance.comp_dg", "comp_dg", "1/s^2",
        DisturbanceParams::COMP_DG_RANGE,
        "composite kind's stiffness error dG multiplying phi (Table 2)"),
    real(P::Disturbance(D::CompAmp), "disturbance.comp_amp", "comp_amp", "rad/s^2",
        DisturbanceParams::AMP_RANGE, "amplitude of the composite kind's sine (Table 2)")
        .paper(0.5, "Table 2"),
    real(P::Disturbance(D::CompFreq), "disturbance.comp_freq", "comp_freq", "rad/s",
        DisturbanceParams::FREQ_RANGE, "angular frequency of the composite kind's sine (Table 2)")
        .paper(0.00314, "Table 2"),
];

/// The rows with an action range (the RL action parameters), in table order.
pub fn action_params() -> impl Iterator<Item = &'static ParamSpec> {
    PARAMS.iter().filter(|s| s.action.is_some())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::robot::Robot;
    use std::collections::HashSet;
    use std::sync::Arc;

    fn robot() -> Robot {
        let cfg = Config::default();
        let path = Arc::new(crate::guidance::path::Path::new(&cfg.path).unwrap());
        Robot::new(Arc::new(cfg), path, 0, 0).unwrap()
    }

    /// A finite value strictly inside `r` (its middle, or `lo + 1` for a half-line).
    fn inside(r: &Range) -> f64 {
        if r.hi.is_infinite() {
            r.lo + 1.0
        } else {
            0.5 * (r.lo + r.hi)
        }
    }

    #[test]
    fn rows_are_indexed_by_their_param_and_keys_and_names_are_unique() {
        let mut keys = HashSet::new();
        let mut names = HashSet::new();
        for (i, s) in PARAMS.iter().enumerate() {
            assert_eq!(s.param.index(), i, "{}", s.key);
            assert_eq!(Param::from_key(s.key).unwrap(), s.param);
            assert_eq!(s.param.key(), s.key);
            assert_eq!(s.key, format!("{}.{}", s.section().name(), s.field()));
            assert!(keys.insert(s.key), "duplicate key {}", s.key);
            assert!(names.insert(s.name), "duplicate name {}", s.name);
            assert!(!s.unit.is_empty() && !s.description.is_empty(), "{}", s.key);
        }
        // the action parameters, in the observation's order
        let actions: Vec<&str> = action_params().map(|s| s.name).collect();
        assert_eq!(
            actions,
            ["alpha", "omega", "beta", "varsigma", "kappa", "eps", "sigma_0", "k_1"]
        );
    }

    #[test]
    fn every_numeric_field_of_the_settable_sections_is_in_the_table() {
        // the config's JSON form lists every field; each is a table row or a non-numeric key
        let cfg = serde_json::to_value(Config::default()).unwrap();
        let mut seen = 0;
        for sec in Section::ALL {
            for (field, v) in cfg[sec.name()].as_object().unwrap() {
                let key = format!("{}.{field}", sec.name());
                if v.is_string() {
                    assert!(NOT_NUMERIC.contains(&key.as_str()), "{key}");
                    assert!(Param::from_key(&key).is_err());
                } else {
                    let p = Param::from_key(&key).unwrap_or_else(|e| panic!("{key}: {e}"));
                    assert_eq!(p.section(), sec);
                    seen += 1;
                }
            }
        }
        assert_eq!(seen, N_PARAMS);
    }

    #[test]
    fn defaults_and_paper_values_and_action_ranges_are_allowed() {
        for s in &PARAMS {
            if let Some(d) = s.default_value() {
                assert!(s.check(d).is_ok(), "{} default {d}", s.key);
            } else {
                assert_eq!(s.key, "heading.phi_0_max");
            }
            if let Some(p) = s.paper {
                assert!(s.check(p.value).is_ok(), "{} paper {}", s.key, p.value);
                assert!(!p.source.is_empty());
            }
            if let Some(a) = s.action {
                assert!(a.lo < a.hi, "{}", s.key);
                assert!(s.check(a.lo).is_ok() && s.check(a.hi).is_ok(), "{}", s.key);
                if a.scale == Scale::Log {
                    assert!(a.lo > 0.0, "{}", s.key);
                }
                if let Some(p) = s.paper {
                    assert!(a.lo <= p.value && p.value <= a.hi, "{}", s.key);
                }
                let d = s.default_value().unwrap();
                assert!(
                    a.lo <= d && d <= a.hi,
                    "{} default outside its action range",
                    s.key
                );
            }
        }
        // the defaults equal the paper's values where the paper gives them (the last bit of
        // pi/3 aside: the config uses FRAC_PI_3, the table pi / 3 as Python computes it)
        for s in &PARAMS {
            if let (Some(p), Some(d)) = (s.paper, s.default_value()) {
                assert!((p.value - d).abs() <= 1e-15 * d.abs(), "{}", s.key);
            }
        }
        assert_eq!(Param::Gait(G::Alpha).spec().default_value(), Some(0.06));
    }

    #[test]
    fn the_table_ranges_are_what_config_validation_accepts() {
        // probe each range's ends (and just beyond them) through Config::validate
        for s in &PARAMS {
            if s.kind == ValueKind::Bool {
                continue;
            }
            let r = s.range;
            let mut probes = vec![inside(&r), f64::NAN, f64::INFINITY, -f64::INFINITY];
            probes.push(r.lo);
            probes.push(r.lo - 1e-9 * r.lo.abs().max(1.0));
            if r.hi.is_finite() {
                probes.push(r.hi);
                probes.push(r.hi + 1e-9 * r.hi.abs().max(1.0));
            } else {
                probes.push(1e300);
            }
            for v in probes {
                let mut cfg = serde_json::to_value(Config::default()).unwrap();
                cfg[s.section().name()][s.field()] = serde_json::json!(v);
                let ok = if v.is_finite() {
                    Config::from_json(&cfg.to_string()).is_ok()
                } else {
                    false // JSON has no NaN or inf: the table must reject them too
                };
                // the current's speed bound is checked after the component's range
                assert_eq!(s.check(v).is_ok(), ok, "{} = {v}", s.key);
            }
        }
    }

    #[test]
    fn every_key_is_settable_and_reads_back() {
        let mut r = robot();
        for s in &PARAMS {
            let v = match s.kind {
                ValueKind::Bool => 0.0,
                ValueKind::Real => s.action.map_or_else(|| inside(&s.range), |a| a.hi),
            };
            let v = if s.section() == Section::Current {
                0.5
            } else {
                v
            };
            r.set_param(s.key, v)
                .unwrap_or_else(|e| panic!("{}: {e}", s.key));
            assert_eq!(r.get_param(s.key).unwrap(), v, "{}", s.key);
            assert_eq!(r.get_typed(s.param), v, "{}", s.key);
        }
    }

    #[test]
    fn bad_values_name_the_key_and_the_range() {
        let mut r = robot();
        let e = r.set_param("gait.alpha", 0.7).unwrap_err().to_string();
        assert_eq!(
            e,
            "gait.alpha: must be a finite number in [0, 0.5], got 0.7"
        );
        let e = r.set_param("trigger.eps", 0.0).unwrap_err().to_string();
        assert_eq!(e, "trigger.eps: must be a finite number > 0, got 0");
        let e = r
            .set_param("suppression.enabled", 0.5)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "suppression.enabled: must be 0 (false) or 1 (true), got 0.5"
        );
        assert!(r.set_param("suppression.enabled", f64::NAN).is_err());
        let e = r.set_param("trigger.sigma_0", 0.0).unwrap_err().to_string();
        assert!(e.contains("> 0 for the static and dynamic rules"), "{e}");
        r.set_param("current.u_x", 1.8).unwrap();
        let e = r.set_param("current.u_y", 1.8).unwrap_err().to_string();
        assert!(e.starts_with("current.u_x: current speed"), "{e}");
        assert_eq!(r.get_param("current.u_y").unwrap(), 0.0);
        // unknown and non-numeric keys
        for (key, want) in [
            ("gait", "must be 'section.key'"),
            ("robot.m", "cannot be set per robot; settable sections"),
            ("gait.nope", "settable keys of this section: [\"alpha\""),
            ("heading.kind", "is not numeric"),
            ("gait.alpha.x", "unknown parameter"),
        ] {
            let e = r.set_param(key, 1.0).unwrap_err().to_string();
            assert!(e.contains(want), "{key}: {e}");
            assert!(r.get_param(key).is_err());
        }
    }

    #[test]
    fn sigma_0_accepts_zero_under_the_time_triggered_kind() {
        let mut cfg = Config::default();
        cfg.trigger.kind = crate::control::trigger::TriggerKind::Time;
        let path = Arc::new(crate::guidance::path::Path::new(&cfg.path).unwrap());
        let mut r = Robot::new(Arc::new(cfg), path, 0, 0).unwrap();
        r.set_param("trigger.sigma_0", 0.0).unwrap();
        assert!(r.set_param("trigger.sigma_0", -1.0).is_err());
    }

    #[test]
    fn phi_0_max_reads_the_bound_in_force_and_sets_it() {
        let mut r = robot();
        let liljeback = r.get_param("heading.phi_0_max").unwrap();
        assert!((liljeback - 0.0762).abs() < 1e-3, "{liljeback}");
        r.set_param("heading.phi_0_max", 0.2).unwrap();
        assert_eq!(r.get_param("heading.phi_0_max").unwrap(), 0.2);
    }
}
