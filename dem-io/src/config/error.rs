//! What a study file can get wrong, and where: [`ConfigError`] with the [`Location`] of
//! the key, and the [`StabilityWarning`] of a time step above the stability bound.

use std::fmt;
use thiserror::Error;

/// A place in a configuration file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// File name (or `<config>` for a string).
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column (in characters).
    pub column: usize,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file, self.line, self.column)
    }
}

/// Formats an optional location as `"file:line:col: "` or `""`.
fn at(location: &Option<Location>) -> String {
    match location {
        Some(l) => format!("{l}: "),
        None => String::new(),
    }
}

fn suggestion_text(s: &Option<String>) -> String {
    match s {
        Some(k) => format!("; did you mean `{k}`?"),
        None => String::new(),
    }
}

/// Which time step a [`StabilityWarning`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepKey {
    /// `engine.time_step`, of the shear and relaxation.
    Engine,
    /// `preparation.time_step`.
    Preparation,
}

impl StepKey {
    /// The dotted key.
    pub fn as_str(self) -> &'static str {
        match self {
            StepKey::Engine => "engine.time_step",
            StepKey::Preparation => "preparation.time_step",
        }
    }
}

/// A time step above the stability bound (SPEC: reported, not silently run).
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityWarning {
    /// The key of the time step: `engine.time_step`, or `preparation.time_step` (whose
    /// largest step, FIRE's, is `time_step` × `preparation.fire_max_time_step_factor`).
    pub key: StepKey,
    /// The configured time step.
    pub time_step: f64,
    /// The factor from it to the largest step taken: 1, or FIRE's
    /// `preparation.fire_max_time_step_factor` for `preparation.time_step`.
    pub factor: f64,
    /// The bound `fraction · min(t_col / tangential_factor, t_Hertz)`.
    pub bound: f64,
    /// `t_col = sqrt(m_min / (d_min k_n))`.
    pub t_col: f64,
    /// Hertz contact time of the smallest pair at `speed` (infinite for the
    /// preparation, whose grains are nearly at rest).
    pub t_hertz: f64,
    /// The typical speed used for `t_Hertz` (the wall speed `v_aff`).
    pub speed: f64,
    /// `engine.max_step_fraction`, or the preparation's fixed fraction.
    pub fraction: f64,
    /// `material.kt` and `material.kn`: when the tangential spring binds, it shortens
    /// `t_col` by [`Config::tangential_stiffening`](super::Config::tangential_stiffening)
    /// (named in the message).
    pub stiffness: (f64, f64),
    /// Whether those stiffnesses are the chosen contact model's (`material.contact`)
    /// rather than `material.kt` and `material.kn`, for the message.
    pub contact_model: bool,
    /// Where the time step was set, if in a file.
    pub location: Option<Location>,
}

impl StabilityWarning {
    /// How much the tangential spring shortens `t_col`: `max(1, sqrt(7 k_t / (3 k_n)))`
    /// (the formula of [`Config::tangential_stiffening`](super::Config::tangential_stiffening)).
    pub fn tangential_factor(&self) -> f64 {
        let (kt, kn) = self.stiffness;
        let ratio = (7.0 * kt / (3.0 * kn)).sqrt();
        if ratio > 1.0 { ratio } else { 1.0 }
    }
}

impl fmt::Display for StabilityWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (kt, kn) = self.stiffness;
        let (kt_key, kn_key) = if self.contact_model {
            (
                "the tangential stiffness of material.contact",
                "the normal stiffness of material.contact (as 4/3 E*, or stiffness / d for hooke)",
            )
        } else {
            ("material.kt", "material.kn")
        };
        let factor = self.tangential_factor();
        let contact = if factor > 1.0 {
            format!(
                "t_col / {:.4} = {:.6e}, shortened by the tangential spring: sqrt(7 k_t / (3 k_n)) = {:.4} for {kt_key} = {kt:e}, {kn_key} = {kn:e}",
                factor,
                self.t_col / factor,
                factor
            )
        } else {
            format!("t_col = {:.6e}", self.t_col)
        };
        let hertz = if self.t_hertz.is_finite() {
            format!(
                ", t_Hertz = {:.6e} of the smallest pair at v = {:.6e}",
                self.t_hertz, self.speed
            )
        } else {
            String::new()
        };
        let step = if self.factor != 1.0 {
            format!(
                "`{}` = {:?}, times preparation.fire_max_time_step_factor = {:?} (FIRE grows its step up to that) = {:?},",
                self.key.as_str(),
                self.time_step,
                self.factor,
                self.time_step * self.factor
            )
        } else {
            format!("`{}` = {:?}", self.key.as_str(), self.time_step)
        };
        if !(self.bound > 0.0 && self.bound.is_finite()) {
            // a bound of 0 (an underflow) or NaN allows no step: say why instead of
            // comparing with it
            return write!(
                f,
                "{}{step}: the stability bound is {:e} = {} × min({contact}{hertz}), which allows no time step; check {kn_key}, the masses and shear.strain_rate_tcol",
                at(&self.location),
                self.bound,
                self.fraction
            );
        }
        let remedy = if factor > 1.0 {
            format!(
                "lower the time step below the bound, or {kt_key} to at most 3 k_n / 7 = {:e} (where t_col binds again)",
                3.0 * kn / 7.0
            )
        } else if self.key == StepKey::Preparation {
            "lower preparation.time_step or preparation.fire_max_time_step_factor".to_string()
        } else {
            "lower the time step, or raise `engine.max_step_fraction`".to_string()
        };
        write!(
            f,
            "{}{step} exceeds the stability bound {:.6e} = {} × min({contact}{hertz}); {remedy}, or allow it explicitly",
            at(&self.location),
            self.bound,
            self.fraction,
        )
    }
}

/// What can be wrong with a configuration.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read configuration {path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// The system's message.
        message: String,
    },
    /// The text is not valid TOML.
    #[error("{location}: TOML syntax error: {message}")]
    Syntax {
        /// Where.
        location: Location,
        /// The parser's message.
        message: String,
    },
    /// A key that no section has.
    #[error("{}unknown key `{key}`{}", at(.location), suggestion_text(.suggestion))]
    UnknownKey {
        /// Dotted path of the unknown key.
        key: String,
        /// Where.
        location: Option<Location>,
        /// The closest known key, if one is close.
        suggestion: Option<String>,
    },
    /// A value of the wrong type, a missing required field or an unknown variant.
    #[error("{}`{key}`: {message}", at(.location))]
    Type {
        /// Dotted path of the key (empty if unknown).
        key: String,
        /// Where.
        location: Option<Location>,
        /// What was wrong and what is allowed.
        message: String,
    },
    /// A value out of its allowed range.
    #[error("{}`{key}` = {value} is not allowed: {allowed}{}", at(.location), if .location.is_none() { " (default or derived value)" } else { "" })]
    Invalid {
        /// Dotted path of the key.
        key: String,
        /// Where it was set (None: it was not in the file).
        location: Option<Location>,
        /// The value, as written.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The time step exceeds the stability bound.
    #[error("{0}")]
    Unstable(StabilityWarning),
    /// More than one problem, each on its own line.
    #[error("{} problems in the configuration:\n{}", .0.len(), .0.iter().map(|e| format!("  {e}")).collect::<Vec<_>>().join("\n"))]
    Several(Vec<ConfigError>),
}

impl ConfigError {
    /// The dotted key the error is about, if any.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::UnknownKey { key, .. }
            | ConfigError::Type { key, .. }
            | ConfigError::Invalid { key, .. } => Some(key),
            ConfigError::Unstable(w) => Some(w.key.as_str()),
            _ => None,
        }
    }

    /// The individual errors (one, or the list of [`ConfigError::Several`]).
    pub fn all(&self) -> Vec<&ConfigError> {
        match self {
            ConfigError::Several(v) => v.iter().collect(),
            e => vec![e],
        }
    }
}

/// `Ok` for no errors, the error itself for one, [`ConfigError::Several`] for more.
pub(super) fn collect(mut errors: Vec<ConfigError>) -> Result<(), ConfigError> {
    match errors.len() {
        0 => Ok(()),
        1 => Err(errors.remove(0)),
        _ => Err(ConfigError::Several(errors)),
    }
}
