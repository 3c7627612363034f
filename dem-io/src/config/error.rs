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

/// A time step above the stability bound (SPEC: reported, not silently run).
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityWarning {
    /// The configured `δt`.
    pub time_step: f64,
    /// The bound `fraction · min(t_col, t_Hertz)`.
    pub bound: f64,
    /// `t_col = sqrt(m_min / (d_min k_n))`.
    pub t_col: f64,
    /// Hertz contact time of the smallest pair at `speed`.
    pub t_hertz: f64,
    /// The typical speed used for `t_Hertz` (the wall speed `v_aff`).
    pub speed: f64,
    /// `engine.max_step_fraction`.
    pub fraction: f64,
    /// Where `engine.time_step` was set, if in a file.
    pub location: Option<Location>,
}

impl fmt::Display for StabilityWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}`engine.time_step` = {:?} exceeds the stability bound {:.6e} = {} × min(t_col = {:.6e}, t_Hertz = {:.6e} of the smallest pair at v = {:.6e}); lower the time step, or raise `engine.max_step_fraction`, or allow it explicitly",
            at(&self.location),
            self.time_step,
            self.bound,
            self.fraction,
            self.t_col,
            self.t_hertz,
            self.speed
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
            ConfigError::Unstable(_) => Some("engine.time_step"),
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
