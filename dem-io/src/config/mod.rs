//! The study configuration: one TOML file that sets every parameter of SPEC, with the
//! paper's values as defaults.
//!
//! - [`Config::default`] is the paper's case; [`default_toml`] is the same as a TOML
//!   file with a comment on every key (unit and SPEC symbol), the text of
//!   `dem config default`.
//! - [`Config::from_toml_str`] parses and validates: TOML syntax errors, unknown keys
//!   (with the closest known key suggested), wrong types and values out of range each
//!   give a [`ConfigError`] naming the dotted key (`material.friction`), the line and
//!   column in the file, the value and what is allowed.
//! - A time step above the stability bound is a [`StabilityWarning`], an error by
//!   default that a caller may downgrade with [`StabilityPolicy::Warn`].
//!
//! ```
//! use dem_io::config::{Config, ConfigError};
//!
//! let config = Config::from_toml_str("[material]\nfriction = 0.3\n").unwrap();
//! assert_eq!(config.material.friction, 0.3);
//! assert_eq!(config.engine.settings.time_step, 1e-5);
//!
//! let err = Config::from_toml_str("[material]\nfrction = 0.3\n").unwrap_err();
//! assert!(matches!(err, ConfigError::UnknownKey { .. }));
//! assert!(err.to_string().contains("material.friction"));
//! ```

mod error;
pub mod resources;
mod scales;
mod schema;
mod spans;
mod template;
mod validate;

pub use dem_analysis::Weighting;
pub use dem_contact::DampingMode;
pub use dem_contact::hertz_mindlin::HERTZ_DURATION_FACTOR;
pub use dem_core::RelaxationMethod;
pub use error::{ConfigError, Location, StabilityWarning, StepKey};
pub use resources::Resources;
pub use scales::Scales;
pub use schema::{
    BoxConfig, Config, DumpFormat, EngineConfig, GrainTypeConfig, MaterialConfig, NeighborKind,
    OutputConfig, PowderConfig, PreparationConfig, SamplingConfig, ShearConfig, StartState,
    SweepConfig, TopWallControl, WallsConfig,
};
pub use template::{KEY_DOCS, default_toml};
pub use validate::{MAX_VOLUME_FRACTION, PREPARATION_STEP_FRACTION, WEIGHT_PERCENT_TOLERANCE};

use dem_core::{EngineSettings, Powder};
use error::collect;
use spans::SpanIndex;
use std::path::Path;

/// Whether a time step above the stability bound is an error or a warning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StabilityPolicy {
    /// Fail with [`ConfigError::Unstable`].
    #[default]
    Enforce,
    /// Return the warning beside the configuration.
    Warn,
}

/// A parsed and validated configuration with the warnings the policy let through.
#[derive(Debug, Clone, PartialEq)]
pub struct Parsed {
    /// The configuration.
    pub config: Config,
    /// Warnings (a stability warning under [`StabilityPolicy::Warn`]).
    pub warnings: Vec<StabilityWarning>,
}

impl Config {
    /// Parses and validates a TOML text (stability enforced).
    pub fn from_toml_str(text: &str) -> Result<Config, ConfigError> {
        Self::parse_with(text, "<config>", StabilityPolicy::Enforce).map(|p| p.config)
    }

    /// Reads, parses and validates a TOML file (stability enforced).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Config, ConfigError> {
        Self::from_file_with(path, StabilityPolicy::Enforce).map(|p| p.config)
    }

    /// Reads, parses and validates a TOML file with the given stability policy.
    pub fn from_file_with(
        path: impl AsRef<Path>,
        policy: StabilityPolicy,
    ) -> Result<Parsed, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::parse_with(&text, &path.display().to_string(), policy)
    }

    /// Parses and validates `text`; `origin` names the file in messages.
    pub fn parse_with(
        text: &str,
        origin: &str,
        policy: StabilityPolicy,
    ) -> Result<Parsed, ConfigError> {
        let spans = SpanIndex::build(text, origin)?;
        let config: Config = toml::from_str(text).map_err(|e| spans.serde_error(&e))?;
        let mut errors = config.check(&spans);
        let mut warnings = Vec::new();
        if errors.is_empty() {
            for mut w in config.stability_warnings() {
                w.location = spans.locate(w.key.as_str());
                match policy {
                    StabilityPolicy::Enforce => errors.push(ConfigError::Unstable(w)),
                    StabilityPolicy::Warn => warnings.push(w),
                }
            }
        }
        collect(errors)?;
        Ok(Parsed { config, warnings })
    }

    /// The configuration as TOML (no comments; see [`default_toml`] for the
    /// commented default file).
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        template::to_toml_in_file_order(self).map_err(|e| ConfigError::Type {
            key: String::new(),
            location: None,
            message: format!("cannot write the configuration as TOML: {e}"),
        })
    }

    /// The engine settings of dem-core (at least one grain per force block, as the
    /// validation requires of a file).
    pub fn engine_settings(&self) -> EngineSettings {
        let settings = self.engine.settings;
        EngineSettings {
            force_block_grains: settings.force_block_grains.max(1),
            ..settings
        }
    }

    /// The powder of dem-core.
    pub fn powder(&self) -> Powder {
        self.powder.to_powder()
    }

    /// Grain counts per type for the box (SPEC's rule).
    pub fn grain_counts(&self) -> Vec<u64> {
        self.powder()
            .counts(self.cell.length, self.powder.volume_fraction)
    }

    /// Collision time `t_col = sqrt(m / (d k_n))` with `m`, `d` the smallest mass and
    /// diameter of the powder (SPEC units: type 1, ≈ 2.4254e-4).
    pub fn t_col(&self) -> f64 {
        let m = self
            .powder
            .types
            .iter()
            .map(|t| t.mass)
            .fold(f64::INFINITY, f64::min);
        (m / (self.smallest_diameter() * self.normal_stiffness())).sqrt()
    }

    /// The smallest diameter of the powder.
    fn smallest_diameter(&self) -> f64 {
        self.powder
            .types
            .iter()
            .map(|t| t.diameter)
            .fold(f64::INFINITY, f64::min)
    }

    /// The normal stiffness `k_n` that sets the study's scales (`t_col`, `P/k_n`, the
    /// time step's bound): `material.kn` for the paper's law, or the chosen contact
    /// model's in the same pressure units
    /// ([`NormalChoice::stiffness_scale`](dem_contact::granular::NormalChoice::stiffness_scale)
    /// at the smallest diameter).
    pub fn normal_stiffness(&self) -> f64 {
        match &self.material.contact {
            None => self.material.kn,
            Some(c) => c.normal.stiffness_scale(self.smallest_diameter()),
        }
    }

    /// The tangential stiffness `k_t` in the same units: `material.kt`, or the chosen
    /// contact model's.
    pub fn tangential_stiffness(&self) -> f64 {
        match &self.material.contact {
            None => self.material.kt,
            Some(c) => c.tangential.stiffness_scale(self.smallest_diameter()),
        }
    }

    /// The friction coefficients `(μ between grains, μ between a grain and a wall)`:
    /// `material.friction` and `material.wall_friction`, or the chosen contact model's
    /// for both.
    pub fn friction_coefficients(&self) -> (f64, f64) {
        match &self.material.contact {
            None => (self.material.friction, self.material.wall_friction),
            Some(c) => (c.friction(), c.friction()),
        }
    }

    /// How much faster than the normal spring the tangential spring of a contact
    /// oscillates, when it does: `max(1, sqrt(7 k_t / (3 k_n)))`.
    ///
    /// A Hertz–Mindlin contact of contact radius `a` has the normal stiffness
    /// `dF_n/dδ = (3/2) k_n a` acting on the reduced mass `m*`, and the tangential
    /// stiffness `k_t a` acting on the contact point of two solid spheres, whose
    /// effective mass is `(2/7) m*` (sliding and rolling together). Their frequencies
    /// stand in the ratio `sqrt(7 k_t / (3 k_n))` at every overlap: 0.944 for the
    /// paper's `k_t = 6.5e6`, `k_n = 17e6` (so `t_col` binds and this is 1), 370 for
    /// `k_t = 1e12`, whose tangential oscillation an explicit step of `t_col / 10`
    /// cannot follow (the preparation's FIRE then never converges).
    pub fn tangential_stiffening(&self) -> f64 {
        let ratio = (7.0 * self.tangential_stiffness() / (3.0 * self.normal_stiffness())).sqrt();
        if ratio > 1.0 { ratio } else { 1.0 }
    }

    /// The oscillation time scale of a contact the time step must resolve: `t_col`
    /// divided by [`Config::tangential_stiffening`] (exactly `t_col` where that is 1).
    pub fn contact_time(&self) -> f64 {
        let factor = self.tangential_stiffening();
        if factor > 1.0 {
            self.t_col() / factor
        } else {
            self.t_col()
        }
    }

    /// Hertz contact duration of the smallest pair (two grains of the smallest type by
    /// diameter) meeting at normal speed `v`, for `F = k_n sqrt(R*) δ^{3/2}` without
    /// damping (dem-contact's [`hertz_contact_time`](dem_contact::hertz_mindlin::hertz_contact_time)).
    pub fn hertz_contact_time(&self, speed: f64) -> f64 {
        let smallest = self
            .powder
            .types
            .iter()
            .copied()
            .min_by(|a, b| a.diameter.total_cmp(&b.diameter));
        let Some(t) = smallest else {
            return f64::INFINITY;
        };
        // two equal grains: R* = d/4, m* = m/2
        dem_contact::hertz_mindlin::hertz_contact_time(
            self.normal_stiffness(),
            0.25 * t.diameter,
            0.5 * t.mass,
            speed,
        )
    }
}

#[cfg(test)]
mod tests;
