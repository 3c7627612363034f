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
//! assert_eq!(config.engine.time_step, 1e-5);
//!
//! let err = Config::from_toml_str("[material]\nfrction = 0.3\n").unwrap_err();
//! assert!(matches!(err, ConfigError::UnknownKey { .. }));
//! assert!(err.to_string().contains("material.friction"));
//! ```

use dem_core::{EngineSettings, GrainType, Powder};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::ops::Range;
use std::path::Path;
use thiserror::Error;
use toml::de::{DeTable, DeValue};

/// The whole study: every parameter of SPEC. `Default` is the paper's case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Contact law parameters (`[material]`).
    pub material: MaterialConfig,
    /// The powder: grain types and volume fraction (`[powder]`).
    pub powder: PowderConfig,
    /// The shear cell (`[box]`).
    #[serde(rename = "box")]
    pub cell: BoxConfig,
    /// Integration and neighbor search (`[engine]`).
    pub engine: EngineConfig,
    /// Preparation protocol (`[preparation]`).
    pub preparation: PreparationConfig,
    /// The shear run (`[shear]`).
    pub shear: ShearConfig,
    /// Sampling of observables (`[sampling]`).
    pub sampling: SamplingConfig,
    /// Files written (`[output]`).
    pub output: OutputConfig,
    /// Optional parameter sweeps (`[sweep]`).
    pub sweep: SweepConfig,
}

/// How the Tsuji damping coefficient `α` is obtained from the restitution `e`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DampingMode {
    /// The paper's polynomial `α(e)` (SPEC; 0.34074 at e = 0.5, which rebounds with
    /// e ≈ 0.616 for this Hertz form).
    #[default]
    PaperPolynomial,
    /// `α` found numerically so that a binary collision rebounds with exactly `e`.
    Exact,
}

/// Contact law parameters (SPEC "Pair contact", "Wall contact").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaterialConfig {
    /// Normal stiffness `k_n` (pressure units, force/d²). Paper: 17e6.
    pub kn: f64,
    /// Tangential stiffness `k_t` (pressure units). Paper: 6.5e6.
    pub kt: f64,
    /// Restitution coefficient `e` of the Tsuji damping, in (0, 1]. Paper: 0.5.
    pub restitution: f64,
    /// How `α(e)` is computed. Default: the paper's polynomial.
    pub damping_mode: DampingMode,
    /// Tangential damping ratio `η_t/η_n`. Paper: 0.9.
    pub tangential_damping_ratio: f64,
    /// Friction coefficient `μ` between grains. Paper: 0.5.
    pub friction: f64,
    /// Friction coefficient `μ` between a grain and a wall. Paper: 0.5.
    pub wall_friction: f64,
    /// Wall normal damping `γ_w` (force term `−γ_w m_i v_n`, 1/time). Paper: 50.
    pub wall_normal_damping: f64,
}

impl Default for MaterialConfig {
    fn default() -> Self {
        Self {
            kn: 17e6,
            kt: 6.5e6,
            restitution: 0.5,
            damping_mode: DampingMode::PaperPolynomial,
            tangential_damping_ratio: 0.9,
            friction: 0.5,
            wall_friction: 0.5,
            wall_normal_damping: 50.0,
        }
    }
}

/// One grain type of the powder table (SPEC Table I); the type number is the position
/// in the list, starting at 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrainTypeConfig {
    /// Diameter `d_s` (length unit d = diameter of type 1).
    pub diameter: f64,
    /// Mass `m_s` (mass unit m = mass of type 1); given, not derived from a density.
    pub mass: f64,
    /// Weight percent `100 w_s`; the list must sum to 100.
    pub weight_percent: f64,
}

/// The powder (`[powder]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PowderConfig {
    /// Grain types, type 1 first. Default: the paper's Table I.
    pub types: Vec<GrainTypeConfig>,
    /// Solid volume fraction `φ`, in (0, 0.74]. Paper: 0.6.
    pub volume_fraction: f64,
}

impl Default for PowderConfig {
    fn default() -> Self {
        let types = Powder::paper()
            .types
            .iter()
            .map(|t| GrainTypeConfig {
                diameter: t.diameter,
                mass: t.mass,
                weight_percent: PAPER_WEIGHT_PERCENT[(t.id - 1) as usize],
            })
            .collect();
        Self {
            types,
            volume_fraction: 0.6,
        }
    }
}

/// Table I's weight percents as written in the paper (kept exact, not `100 w_s`).
const PAPER_WEIGHT_PERCENT: [f64; 7] = [0.3, 1.5, 4.7, 55.4, 27.0, 10.8, 0.2];

impl PowderConfig {
    /// The powder as dem-core's [`Powder`] (weight fractions `w_s = percent / 100`).
    pub fn to_powder(&self) -> Powder {
        Powder {
            types: self
                .types
                .iter()
                .enumerate()
                .map(|(k, t)| GrainType {
                    id: k as u32 + 1,
                    diameter: t.diameter,
                    mass: t.mass,
                    weight_fraction: t.weight_percent / 100.0,
                })
                .collect(),
        }
    }

    /// Largest diameter of the table (0 for an empty table).
    pub fn max_diameter(&self) -> f64 {
        self.types.iter().map(|t| t.diameter).fold(0.0, f64::max)
    }
}

/// The shear cell (`[box]`): `[0,L)² × [0,L]`, periodic in x and y, walls in z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoxConfig {
    /// Cube side `L` (length unit d). Paper: 54.241 (N = 13147).
    pub length: f64,
}

impl Default for BoxConfig {
    fn default() -> Self {
        Self { length: 54.241 }
    }
}

/// Which neighbor structure the engine uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum NeighborKind {
    /// Hierarchical multi-level grid (for broad size distributions).
    #[default]
    Hierarchical,
    /// Uniform cell list sized by the largest grain.
    Cells,
    /// Every pair (the test oracle; small systems only).
    Brute,
}

/// Integration and neighbor search (`[engine]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EngineConfig {
    /// Time step `δt` (time unit of the LJ-style units). Paper: 1e-5.
    pub time_step: f64,
    /// Global viscous damping `c` (force `−c v_i`, mass/time). Paper: 0.01.
    pub global_damping: f64,
    /// Verlet skin (length unit d): candidates within `R_i + R_j + skin`. LAMMPS: 0.4.
    pub skin: f64,
    /// Neighbor structure.
    pub neighbor: NeighborKind,
    /// Re-order grains along a space-filling curve every this many rebuilds (0: never).
    pub reorder_every: u32,
    /// Target grains per force block (dem-core `force_block_size`): fewer, larger
    /// blocks have fewer cross-block pairs, more blocks share out among more threads.
    /// Results are bitwise the same for every thread count at a given value.
    pub force_block_grains: u32,
    /// Inner skin of the screened list (length unit d; dem-core
    /// `EngineSettings::inner_skin`): between rebuilds only the candidates within
    /// `R_i + R_j + inner_skin` are evaluated until the grains could have closed that
    /// gap. Results are bitwise the same at any value; 0 (or a value at or above the
    /// skin) turns it off.
    pub inner_skin: f64,
    /// Worker threads (0: all cores).
    pub threads: u32,
    /// Stability bound: `δt` must not exceed this fraction of
    /// `min(t_col, t_Hertz)` (see [`Config::time_step_bound`]).
    pub max_step_fraction: f64,
    /// Blow-up guard: a run stops when a pair overlap exceeds this fraction of its
    /// reduced radius `R*` (or a value turns non-finite).
    pub max_overlap_ratio: f64,
}

impl Default for EngineConfig {
    fn default() -> Self {
        let core = EngineSettings::default();
        Self {
            time_step: core.time_step,
            global_damping: core.global_damping,
            skin: core.skin,
            neighbor: NeighborKind::Hierarchical,
            reorder_every: core.reorder_every,
            force_block_grains: core.force_block_grains as u32,
            inner_skin: core.inner_skin,
            threads: 0,
            max_step_fraction: 0.1,
            max_overlap_ratio: core.max_overlap_ratio,
        }
    }
}

/// How the preparation starts (SPEC "Preparation protocol").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum StartState {
    /// Types stacked in slabs along x, in `type_order`.
    #[default]
    Unmixed,
    /// Grains placed at random.
    Mixed,
}

/// How mechanical equilibrium is reached after the shrink.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RelaxationMethod {
    /// Damped dynamics: velocities scaled by `exp(−ζ δt)` each step,
    /// `ζ = preparation.shrink_damping_rate`.
    Damped,
    /// The FIRE minimizer (the default).
    #[default]
    Fire,
}

/// Preparation protocol (`[preparation]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PreparationConfig {
    /// Start state: slabs of one type each (`unmixed`) or random (`mixed`).
    pub start: StartState,
    /// Order of the type slabs along x (a permutation of 1..=number of types).
    pub type_order: Vec<u32>,
    /// Initial box length along x as a multiple of `L` (≥ 1; y and z stay `L`), for the
    /// mixed start; the unmixed slabs set their own length (one lattice per type).
    pub elongation: f64,
    /// Steps over which x is shrunk from `elongation·L` to `L`.
    pub shrink_steps: u64,
    /// Seed of the random generator (placement).
    pub seed: u64,
    /// Relaxation method to mechanical equilibrium.
    pub method: RelaxationMethod,
    /// Equilibrium: `max_i |F_i| / ⟨|F_contact|⟩` must fall below this (dimensionless).
    pub max_force_ratio: f64,
    /// Equilibrium: kinetic energy per grain must fall below this (energy unit m d²/τ²).
    pub kinetic_energy_per_grain: f64,
    /// Give up relaxing after this many steps (an error, not a silent result).
    pub max_steps: u64,
    /// Check the equilibrium criteria every this many steps.
    pub check_every: u64,
    /// Time step of the preparation (softer than the shear's: contacts are barely
    /// loaded while packing). dem-core's default: 5e-5.
    pub time_step: f64,
    /// Damping rate `ζ` of the shrink: velocities and spins scaled by `exp(−ζ δt)` each
    /// step (1/time). dem-core's default: 50.
    pub shrink_damping_rate: f64,
    /// Largest FIRE time step, as a multiple of `preparation.time_step`. Default 2.
    pub fire_max_time_step_factor: f64,
    /// Start from a prepared state instead of preparing: a checkpoint (`.dem`) or a
    /// LAMMPS data file (`.data`, `.lmp`), relative to the study file's folder. Empty:
    /// prepare.
    pub from: String,
}

impl Default for PreparationConfig {
    fn default() -> Self {
        Self {
            start: StartState::Unmixed,
            type_order: (1..=7).collect(),
            elongation: 2.0,
            shrink_steps: 20_000,
            seed: 1,
            method: RelaxationMethod::Fire,
            max_force_ratio: 1e-3,
            kinetic_energy_per_grain: 1e-8,
            max_steps: 5_000_000,
            check_every: 1000,
            time_step: 5e-5,
            shrink_damping_rate: 50.0,
            fire_max_time_step_factor: 2.0,
            from: String::new(),
        }
    }
}

/// The shear run (`[shear]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShearConfig {
    /// Dimensionless strain rate `γ̇ t_col`; the top wall moves at `v_aff = γ̇ L`.
    /// Default 2.4e-3 (the paper's size study uses 2.4e-5, ~100× more steps).
    pub strain_rate_tcol: f64,
    /// Total shear strain `γ` to run.
    pub strain: f64,
    /// After the shear, switch it off and record the pressure relaxation.
    pub relax: bool,
    /// Steps of the relaxation run (when `relax`).
    pub relax_steps: u64,
}

impl Default for ShearConfig {
    fn default() -> Self {
        Self {
            strain_rate_tcol: 2.4e-3,
            strain: 20.0,
            relax: false,
            relax_steps: 100_000,
        }
    }
}

/// Densities used in the mixing index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Weighting {
    /// Densities by mass (the powder is specified by weight).
    #[default]
    Mass,
    /// Densities by number of grains.
    Number,
}

/// Sampling of observables (`[sampling]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SamplingConfig {
    /// Sample every this many steps; 0: use `interval_strain` instead.
    pub interval_steps: u64,
    /// Sample every this much strain `γ` (used when `interval_steps` = 0).
    pub interval_strain: f64,
    /// Mixing cube side `a` (length unit d). Paper: 27.
    pub cube: f64,
    /// Densities of the mixing index `δΘ`: by `mass` or by `number`.
    pub weighting: Weighting,
    /// Number of equal z-layers of the velocity profile `v_x/v_aff` against `z/L`.
    pub profile_layers: u32,
    /// Number of z-layers for the streaming velocity `v̄_x(z)` removed from `T`.
    pub temperature_layers: u32,
    /// Steady state: average over the last this much strain (paper: 300 of 6000).
    pub steady_window_strain: f64,
    /// Blocks for the block-averaging error of steady-state means (≥ 2).
    pub error_blocks: u32,
}

impl Default for SamplingConfig {
    fn default() -> Self {
        Self {
            interval_steps: 0,
            interval_strain: 0.1,
            cube: 27.0,
            weighting: Weighting::Mass,
            profile_layers: 20,
            temperature_layers: 20,
            steady_window_strain: 10.0,
            error_blocks: 10,
        }
    }
}

/// Dump file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum DumpFormat {
    /// LAMMPS `dump custom` text (OVITO).
    Lammps,
    /// VTK XML unstructured grid plus a `.pvd` series (ParaView).
    Vtu,
}

/// Files written (`[output]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Output directory (created if missing).
    pub dir: String,
    /// Dump every this many steps (0: no dumps).
    pub dump_interval: u64,
    /// Dump formats: any of `lammps`, `vtu`.
    pub dump_format: Vec<DumpFormat>,
    /// Checkpoint every this many steps (0: not by steps).
    pub checkpoint_interval_steps: u64,
    /// Checkpoint every this many minutes of wall-clock time (0: not by time).
    pub checkpoint_interval_minutes: f64,
    /// Checkpoints kept (older ones are deleted), ≥ 1.
    pub keep_checkpoints: u32,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            dir: "out".into(),
            dump_interval: 100_000,
            dump_format: vec![DumpFormat::Lammps, DumpFormat::Vtu],
            checkpoint_interval_steps: 0,
            checkpoint_interval_minutes: 30.0,
            keep_checkpoints: 3,
        }
    }
}

/// Optional sweeps (`[sweep]`): each listed value makes one run; empty lists: no sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct SweepConfig {
    /// Values of `γ̇ t_col` (the paper sweeps four decades on N = 13147).
    pub strain_rates_tcol: Vec<f64>,
    /// Values of the box side `L` (paper: 54.241, 114.94, 247.26).
    pub box_lengths: Vec<f64>,
}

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

/// Largest volume fraction accepted (close packing of equal spheres, ≈ 0.7405).
pub const MAX_VOLUME_FRACTION: f64 = 0.74;

/// Allowed deviation of the weight percents' sum from 100, in percentage points.
///
/// The paper's Table I sums to 99.9 (rounding), so the check cannot be tight. The
/// percents are used as given: SPEC's count rule is invariant under a common scale of
/// the weight fractions.
pub const WEIGHT_PERCENT_TOLERANCE: f64 = 0.5;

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
        if errors.is_empty()
            && let Err(mut w) = config.check_stability()
        {
            w.location = spans.locate("engine.time_step");
            match policy {
                StabilityPolicy::Enforce => errors.push(ConfigError::Unstable(w)),
                StabilityPolicy::Warn => warnings.push(w),
            }
        }
        collect(errors)?;
        Ok(Parsed { config, warnings })
    }

    /// Validates a configuration built in code (no file locations; stability not
    /// checked: see [`Config::check_stability`]).
    pub fn validate(&self) -> Result<(), ConfigError> {
        collect(self.check(&SpanIndex::empty()))
    }

    /// The configuration as TOML (no comments; see [`default_toml`] for the
    /// commented default file).
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::Type {
            key: String::new(),
            location: None,
            message: format!("cannot write the configuration as TOML: {e}"),
        })
    }

    /// The engine settings of dem-core.
    pub fn engine_settings(&self) -> EngineSettings {
        EngineSettings {
            time_step: self.engine.time_step,
            global_damping: self.engine.global_damping,
            skin: self.engine.skin,
            reorder_every: self.engine.reorder_every,
            force_block_grains: self.engine.force_block_grains.max(1) as usize,
            inner_skin: self.engine.inner_skin,
            max_overlap_ratio: self.engine.max_overlap_ratio,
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
        let d = self
            .powder
            .types
            .iter()
            .map(|t| t.diameter)
            .fold(f64::INFINITY, f64::min);
        (m / (d * self.material.kn)).sqrt()
    }

    /// Strain rate `γ̇ = (γ̇ t_col) / t_col`.
    pub fn strain_rate(&self) -> f64 {
        self.shear.strain_rate_tcol / self.t_col()
    }

    /// Top wall speed `v_aff = γ̇ L`.
    pub fn wall_speed(&self) -> f64 {
        self.strain_rate() * self.cell.length
    }

    /// Steps to reach strain `gamma` at the configured rate: `ceil(γ / (γ̇ δt))`.
    pub fn steps_for_strain(&self, gamma: f64) -> u64 {
        let per_step = self.strain_rate() * self.engine.time_step;
        if per_step > 0.0 && gamma.is_finite() && gamma > 0.0 {
            (gamma / per_step).ceil() as u64
        } else {
            0
        }
    }

    /// Hertz contact duration of the smallest pair (two grains of the smallest type by
    /// diameter) meeting at normal speed `v`, for `F = k_n sqrt(R*) δ^{3/2}` without
    /// damping: `t = 2.943 δ_max / v`, `δ_max = (5 m* v² / (4 k_n sqrt(R*)))^{2/5}`.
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
        let r_star = 0.25 * t.diameter;
        let m_star = 0.5 * t.mass;
        let k = self.material.kn * r_star.sqrt();
        let delta_max = (1.25 * m_star * speed * speed / k).powf(0.4);
        // Integral of the Hertz half-oscillation: t = 2 (δ_max / v) ∫_0^1 dx/sqrt(1−x^{5/2}).
        HERTZ_DURATION_FACTOR * delta_max / speed
    }

    /// The time-step bound `fraction · min(t_col, t_Hertz(v_aff))` and its parts
    /// `(bound, t_col, t_Hertz, v_aff)`.
    pub fn time_step_bound(&self) -> (f64, f64, f64, f64) {
        let t_col = self.t_col();
        let speed = self.wall_speed();
        let t_hertz = if speed > 0.0 {
            self.hertz_contact_time(speed)
        } else {
            f64::INFINITY
        };
        (
            self.engine.max_step_fraction * t_col.min(t_hertz),
            t_col,
            t_hertz,
            speed,
        )
    }

    /// Checks `δt` against [`Config::time_step_bound`].
    pub fn check_stability(&self) -> Result<(), StabilityWarning> {
        let (bound, t_col, t_hertz, speed) = self.time_step_bound();
        if self.engine.time_step <= bound {
            Ok(())
        } else {
            Err(StabilityWarning {
                time_step: self.engine.time_step,
                bound,
                t_col,
                t_hertz,
                speed,
                fraction: self.engine.max_step_fraction,
                location: None,
            })
        }
    }

    /// Every range check; the errors carry locations from `spans`.
    fn check(&self, spans: &SpanIndex) -> Vec<ConfigError> {
        let mut c = Checker {
            spans,
            errors: Vec::new(),
        };
        const POS: &str = "must be a finite number > 0";
        const NONNEG: &str = "must be a finite number >= 0";
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;

        let m = &self.material;
        c.check("material.kn", pos(m.kn), m.kn, POS);
        c.check("material.kt", pos(m.kt), m.kt, POS);
        c.check(
            "material.restitution",
            m.restitution.is_finite() && m.restitution > 0.0 && m.restitution <= 1.0,
            m.restitution,
            "must lie in (0, 1]",
        );
        if m.damping_mode == DampingMode::Exact {
            c.check(
                "material.restitution",
                m.restitution < 1.0,
                m.restitution,
                "must be < 1 with damping_mode = \"exact\"",
            );
        }
        c.check(
            "material.tangential_damping_ratio",
            nonneg(m.tangential_damping_ratio),
            m.tangential_damping_ratio,
            NONNEG,
        );
        c.check("material.friction", nonneg(m.friction), m.friction, NONNEG);
        c.check(
            "material.wall_friction",
            nonneg(m.wall_friction),
            m.wall_friction,
            NONNEG,
        );
        c.check(
            "material.wall_normal_damping",
            nonneg(m.wall_normal_damping),
            m.wall_normal_damping,
            NONNEG,
        );

        let p = &self.powder;
        if p.types.is_empty() {
            c.invalid("powder.types", "[]", "must list at least one grain type");
        }
        let mut table_ok = true;
        for (k, t) in p.types.iter().enumerate() {
            let key = |f: &str| format!("powder.types[{k}].{f}");
            table_ok &= c.check(&key("diameter"), pos(t.diameter), t.diameter, POS);
            table_ok &= c.check(&key("mass"), pos(t.mass), t.mass, POS);
            table_ok &= c.check(
                &key("weight_percent"),
                nonneg(t.weight_percent) && t.weight_percent <= 100.0,
                t.weight_percent,
                "must lie in [0, 100]",
            );
        }
        if table_ok && !p.types.is_empty() {
            let sum: f64 = p.types.iter().map(|t| t.weight_percent).sum();
            c.check(
                "powder.types",
                (sum - 100.0).abs() <= WEIGHT_PERCENT_TOLERANCE,
                format!("weight percents summing to {sum}"),
                format!("the weight percents must sum to 100 (±{WEIGHT_PERCENT_TOLERANCE})"),
            );
        }
        c.check(
            "powder.volume_fraction",
            p.volume_fraction.is_finite()
                && p.volume_fraction > 0.0
                && p.volume_fraction <= MAX_VOLUME_FRACTION,
            p.volume_fraction,
            format!("must lie in (0, {MAX_VOLUME_FRACTION}]"),
        );

        let e = &self.engine;
        c.check("engine.time_step", pos(e.time_step), e.time_step, POS);
        c.check(
            "engine.global_damping",
            nonneg(e.global_damping),
            e.global_damping,
            NONNEG,
        );
        c.check("engine.skin", nonneg(e.skin), e.skin, NONNEG);
        c.check(
            "engine.force_block_grains",
            e.force_block_grains >= 1,
            e.force_block_grains,
            "must be an integer >= 1",
        );
        c.check(
            "engine.inner_skin",
            nonneg(e.inner_skin),
            e.inner_skin,
            "must be a finite number >= 0 (0, or at least engine.skin, turns the inner list off)",
        );
        c.check(
            "engine.max_step_fraction",
            pos(e.max_step_fraction),
            e.max_step_fraction,
            POS,
        );
        c.check(
            "engine.max_overlap_ratio",
            e.max_overlap_ratio > 0.0,
            e.max_overlap_ratio,
            POS,
        );

        let d_max = p.max_diameter();
        let min_length = |c: &mut Checker<'_>, key: &str, l: f64| {
            if c.check(key, pos(l), l, POS) && table_ok && d_max > 0.0 {
                let ok = c.check(
                    key,
                    l > d_max,
                    l,
                    format!("must exceed the largest diameter {d_max}"),
                );
                if ok && e.skin.is_finite() {
                    let search = d_max + e.skin.max(0.0);
                    c.check(
                        key,
                        l > 2.0 * search,
                        l,
                        format!(
                            "must exceed 2 × (largest diameter + skin) = {} so that the minimum image along x and y is unique",
                            2.0 * search
                        ),
                    );
                }
            }
        };
        min_length(&mut c, "box.length", self.cell.length);

        let pr = &self.preparation;
        let n_types = p.types.len() as u32;
        let mut sorted = pr.type_order.clone();
        sorted.sort_unstable();
        let expected: Vec<u32> = (1..=n_types).collect();
        c.check(
            "preparation.type_order",
            sorted == expected || n_types == 0,
            format!("{:?}", pr.type_order),
            format!("must be a permutation of 1..={n_types} (each type once)"),
        );
        c.check(
            "preparation.elongation",
            pr.elongation.is_finite() && pr.elongation >= 1.0,
            pr.elongation,
            "must be a finite number >= 1",
        );
        c.check(
            "preparation.shrink_steps",
            pr.shrink_steps > 0,
            pr.shrink_steps,
            "must be > 0",
        );
        c.check(
            "preparation.max_force_ratio",
            pos(pr.max_force_ratio),
            pr.max_force_ratio,
            POS,
        );
        c.check(
            "preparation.kinetic_energy_per_grain",
            pos(pr.kinetic_energy_per_grain),
            pr.kinetic_energy_per_grain,
            POS,
        );
        c.check(
            "preparation.max_steps",
            pr.max_steps > 0,
            pr.max_steps,
            "must be > 0",
        );
        c.check(
            "preparation.time_step",
            pos(pr.time_step),
            pr.time_step,
            POS,
        );
        c.check(
            "preparation.shrink_damping_rate",
            nonneg(pr.shrink_damping_rate),
            pr.shrink_damping_rate,
            NONNEG,
        );
        c.check(
            "preparation.fire_max_time_step_factor",
            pos(pr.fire_max_time_step_factor),
            pr.fire_max_time_step_factor,
            POS,
        );
        c.check(
            "preparation.check_every",
            pr.check_every > 0 && pr.check_every <= pr.max_steps.max(1),
            pr.check_every,
            "must be > 0 and <= preparation.max_steps",
        );

        let s = &self.shear;
        c.check(
            "shear.strain_rate_tcol",
            pos(s.strain_rate_tcol),
            s.strain_rate_tcol,
            POS,
        );
        c.check("shear.strain", pos(s.strain), s.strain, POS);
        if s.relax {
            c.check(
                "shear.relax_steps",
                s.relax_steps > 0,
                s.relax_steps,
                "must be > 0 when shear.relax = true",
            );
        }

        let sa = &self.sampling;
        if sa.interval_steps == 0 {
            c.check(
                "sampling.interval_strain",
                pos(sa.interval_strain),
                sa.interval_strain,
                "must be a finite number > 0 (or set sampling.interval_steps > 0)",
            );
            if pos(sa.interval_strain) && pos(s.strain) {
                c.check(
                    "sampling.interval_strain",
                    sa.interval_strain <= s.strain,
                    sa.interval_strain,
                    format!("must not exceed shear.strain = {}", s.strain),
                );
            }
        }
        if c.check("sampling.cube", pos(sa.cube), sa.cube, POS) && pos(self.cell.length) {
            c.check(
                "sampling.cube",
                sa.cube <= self.cell.length,
                sa.cube,
                format!(
                    "must not exceed box.length = {} (only whole cubes are sampled)",
                    self.cell.length
                ),
            );
        }
        c.check(
            "sampling.profile_layers",
            sa.profile_layers > 0,
            sa.profile_layers,
            "must be > 0",
        );
        c.check(
            "sampling.temperature_layers",
            sa.temperature_layers > 0,
            sa.temperature_layers,
            "must be > 0",
        );
        if c.check(
            "sampling.steady_window_strain",
            pos(sa.steady_window_strain),
            sa.steady_window_strain,
            POS,
        ) && pos(s.strain)
        {
            c.check(
                "sampling.steady_window_strain",
                sa.steady_window_strain <= s.strain,
                sa.steady_window_strain,
                format!("must not exceed shear.strain = {}", s.strain),
            );
        }
        c.check(
            "sampling.error_blocks",
            sa.error_blocks >= 2,
            sa.error_blocks,
            "must be >= 2",
        );

        let o = &self.output;
        c.check(
            "output.dir",
            !o.dir.trim().is_empty(),
            format!("{:?}", o.dir),
            "must be a non-empty path",
        );
        let mut formats = o.dump_format.clone();
        formats.sort_unstable();
        formats.dedup();
        c.check(
            "output.dump_format",
            formats.len() == o.dump_format.len(),
            format!("{:?}", o.dump_format),
            "must list each format at most once",
        );
        c.check(
            "output.checkpoint_interval_minutes",
            nonneg(o.checkpoint_interval_minutes),
            o.checkpoint_interval_minutes,
            NONNEG,
        );
        c.check(
            "output.keep_checkpoints",
            o.keep_checkpoints >= 1,
            o.keep_checkpoints,
            "must be >= 1",
        );

        let sw = &self.sweep;
        for (k, &r) in sw.strain_rates_tcol.iter().enumerate() {
            c.check(&format!("sweep.strain_rates_tcol[{k}]"), pos(r), r, POS);
        }
        for (k, &l) in sw.box_lengths.iter().enumerate() {
            min_length(&mut c, &format!("sweep.box_lengths[{k}]"), l);
        }
        c.errors
    }
}

/// Duration factor of a Hertz half-oscillation: `2 ∫_0^1 dx / sqrt(1 − x^{5/2})`.
pub const HERTZ_DURATION_FACTOR: f64 = 2.943_2;

fn collect(mut errors: Vec<ConfigError>) -> Result<(), ConfigError> {
    match errors.len() {
        0 => Ok(()),
        1 => Err(errors.remove(0)),
        _ => Err(ConfigError::Several(errors)),
    }
}

struct Checker<'a> {
    spans: &'a SpanIndex,
    errors: Vec<ConfigError>,
}

impl Checker<'_> {
    /// Records an error for `key` unless `ok`; returns `ok`.
    fn check(
        &mut self,
        key: &str,
        ok: bool,
        value: impl fmt::Debug,
        allowed: impl Into<String>,
    ) -> bool {
        if !ok {
            let value = format!("{value:?}");
            let value = value.trim_matches('"').to_string();
            self.invalid(key, &value, allowed);
        }
        ok
    }

    fn invalid(&mut self, key: &str, value: &str, allowed: impl Into<String>) {
        self.errors.push(ConfigError::Invalid {
            key: key.to_string(),
            location: self.spans.locate(key),
            value: value.to_string(),
            allowed: allowed.into(),
        });
    }
}

/// Dotted paths of the keys of a file with the spans of key and value.
struct SpanIndex {
    origin: String,
    line_starts: Vec<usize>,
    text_len: usize,
    text: String,
    entries: Vec<(String, Range<usize>, Range<usize>)>,
}

impl SpanIndex {
    fn empty() -> Self {
        Self {
            origin: String::new(),
            line_starts: vec![0],
            text_len: 0,
            text: String::new(),
            entries: Vec::new(),
        }
    }

    /// Parses `text` for spans and rejects unknown keys.
    fn build(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        let mut index = Self {
            origin: origin.to_string(),
            line_starts,
            text_len: text.len(),
            text: text.to_string(),
            entries: Vec::new(),
        };
        let table = DeTable::parse(text).map_err(|e| ConfigError::Syntax {
            location: index.location(e.span().map(|s| s.start).unwrap_or(0)),
            message: e.message().trim().to_string(),
        })?;
        let schema = schema();
        let mut errors = Vec::new();
        index.walk(table.get_ref(), Some(&schema), "", &mut errors);
        collect(errors)?;
        Ok(index)
    }

    fn walk(
        &mut self,
        table: &DeTable<'_>,
        schema: Option<&toml::Table>,
        prefix: &str,
        errors: &mut Vec<ConfigError>,
    ) {
        for (key, value) in table.iter() {
            let name: &str = key.get_ref();
            let path = if prefix.is_empty() {
                name.to_string()
            } else {
                format!("{prefix}.{name}")
            };
            let known = schema.and_then(|s| s.get(name));
            if let Some(schema) = schema
                && known.is_none()
            {
                errors.push(ConfigError::UnknownKey {
                    key: path.clone(),
                    location: Some(self.location(key.span().start)),
                    suggestion: suggest(name, prefix, schema),
                });
                continue;
            }
            self.entries.push((path.clone(), key.span(), value.span()));
            self.walk_value(value.get_ref(), known, &path, errors);
        }
    }

    fn walk_value(
        &mut self,
        value: &DeValue<'_>,
        schema: Option<&toml::Value>,
        path: &str,
        errors: &mut Vec<ConfigError>,
    ) {
        match value {
            DeValue::Table(t) => {
                let s = schema.and_then(|s| s.as_table());
                // Only check keys where the schema knows the table's keys.
                if s.is_some() {
                    self.walk(t, s, path, errors);
                }
            }
            DeValue::Array(items) => {
                let element = schema.and_then(|s| s.as_array()).and_then(|a| a.first());
                for (k, item) in items.iter().enumerate() {
                    let p = format!("{path}[{k}]");
                    self.entries.push((p.clone(), item.span(), item.span()));
                    self.walk_value(item.get_ref(), element, &p, errors);
                }
            }
            _ => {}
        }
    }

    fn location(&self, offset: usize) -> Location {
        let offset = offset.min(self.text_len);
        let line = match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        };
        let start = self.line_starts.get(line).copied().unwrap_or(0);
        let column = self
            .text
            .get(start..offset)
            .map(|s| s.chars().count())
            .unwrap_or(0)
            + 1;
        Location {
            file: self.origin.clone(),
            line: line + 1,
            column,
        }
    }

    /// Location of the key `path` in the file, if it was written there.
    fn locate(&self, path: &str) -> Option<Location> {
        self.entries
            .iter()
            .find(|(p, _, _)| p == path)
            .map(|(_, k, _)| self.location(k.start))
    }

    /// The innermost key whose value holds byte `offset`.
    fn key_at(&self, offset: usize) -> Option<&(String, Range<usize>, Range<usize>)> {
        self.entries
            .iter()
            .filter(|(_, k, v)| v.contains(&offset) || k.contains(&offset))
            .min_by_key(|(_, _, v)| v.len())
    }

    /// Maps a deserialization error to the key it is about.
    fn serde_error(&self, e: &toml::de::Error) -> ConfigError {
        let message = e.message().trim().to_string();
        let span = e.span();
        let entry = span.as_ref().and_then(|s| self.key_at(s.start));
        let (key, location) = match (entry, span) {
            (Some((p, k, _)), _) => (p.clone(), Some(self.location(k.start))),
            (None, Some(s)) => (String::new(), Some(self.location(s.start))),
            (None, None) => (String::new(), None),
        };
        let message = match variant_suggestion(&message) {
            Some(s) => format!("{message}; did you mean `{s}`?"),
            None => message,
        };
        ConfigError::Type {
            key,
            location,
            message,
        }
    }
}

/// The default configuration as a TOML table: the schema of known keys.
fn schema() -> toml::Table {
    match toml::Value::try_from(Config::default()) {
        Ok(toml::Value::Table(t)) => t,
        _ => toml::Table::new(),
    }
}

/// The closest known key to `name`: in the same table by edit distance, or the same
/// name in another section.
fn suggest(name: &str, prefix: &str, table: &toml::Table) -> Option<String> {
    let join = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    let best = table
        .keys()
        .map(|k| (strsim::levenshtein(name, k), k))
        .min();
    if let Some((d, k)) = best
        && d <= (name.chars().count() / 2).max(2)
    {
        return Some(join(k));
    }
    // The key may belong to another section.
    let root = schema();
    for (section, value) in &root {
        if let Some(t) = value.as_table()
            && t.contains_key(name)
        {
            return Some(format!("{section}.{name}"));
        }
    }
    None
}

/// For "unknown variant `x`, expected one of `a`, `b`": the closest of a, b.
fn variant_suggestion(message: &str) -> Option<String> {
    if !message.contains("unknown variant") {
        return None;
    }
    let quoted: Vec<&str> = message.split('`').skip(1).step_by(2).collect();
    let (given, options) = quoted.split_first()?;
    options
        .iter()
        .map(|o| (strsim::levenshtein(given, o), *o))
        .min()
        .filter(|(d, o)| *d <= (o.len() / 2).max(2))
        .map(|(_, o)| o.to_string())
}

/// Documentation of every key, in file order: `(section, key, comment)`.
pub const KEY_DOCS: &[(&str, &str, &str)] = &[
    (
        "material",
        "kn",
        "normal stiffness k_n, pressure units (force / d^2); Hertz F_ne = k_n sqrt(R* delta) delta",
    ),
    (
        "material",
        "kt",
        "tangential stiffness k_t, pressure units; Mindlin F_t = -k_t a xi - eta_t v_t",
    ),
    (
        "material",
        "restitution",
        "restitution coefficient e of the Tsuji damping, in (0, 1]",
    ),
    (
        "material",
        "damping_mode",
        "Tsuji alpha(e): \"paper-polynomial\" (the paper's fit, alpha(0.5) = 0.34074, rebounds with e ~ 0.616) or \"exact\" (solved numerically for e)",
    ),
    (
        "material",
        "tangential_damping_ratio",
        "eta_t / eta_n, dimensionless",
    ),
    (
        "material",
        "friction",
        "Coulomb friction mu between grains, dimensionless, >= 0",
    ),
    (
        "material",
        "wall_friction",
        "Coulomb friction mu between grains and walls, dimensionless, >= 0",
    ),
    (
        "material",
        "wall_normal_damping",
        "wall normal damping gamma_w, 1/time: force term -gamma_w m_i v_n",
    ),
    (
        "powder",
        "types",
        "grain types, type 1 first: diameter d_s (unit d), mass m_s (unit m, given, not derived), weight_percent 100 w_s (sum 100 +- 0.5; Table I sums to 99.9)",
    ),
    (
        "powder",
        "volume_fraction",
        "solid volume fraction phi, in (0, 0.74]",
    ),
    (
        "box",
        "length",
        "cube side L (unit d); box [0,L)^2 x [0,L], periodic in x and y, walls at z = 0 and z = L; must exceed 2 (largest diameter + skin)",
    ),
    (
        "engine",
        "time_step",
        "time step delta_t (time unit; t_col = sqrt(m/(d k_n)) ~ 2.4254e-4)",
    ),
    (
        "engine",
        "global_damping",
        "global viscous damping c (mass/time): force -c v_i",
    ),
    (
        "engine",
        "skin",
        "Verlet skin (unit d): candidate pairs within R_i + R_j + skin",
    ),
    (
        "engine",
        "neighbor",
        "neighbor structure: \"hierarchical\", \"cells\" or \"brute\"",
    ),
    (
        "engine",
        "reorder_every",
        "re-order grains along a space-filling curve every this many neighbor rebuilds (0: never)",
    ),
    (
        "engine",
        "force_block_grains",
        "target grains per force block: larger blocks have fewer cross-block pairs (faster on few cores), more blocks share out among more threads; results are bitwise the same for any thread count at one value",
    ),
    (
        "engine",
        "inner_skin",
        "inner skin (unit d) of the screened list: between rebuilds only candidates within R_i + R_j + inner_skin are evaluated until grains could have closed that gap; bitwise the same results at any value; 0 or >= skin: off",
    ),
    ("engine", "threads", "worker threads (0: all cores)"),
    (
        "engine",
        "max_step_fraction",
        "stability bound: delta_t <= this fraction of min(t_col, Hertz contact time of the smallest pair at v_aff)",
    ),
    (
        "engine",
        "max_overlap_ratio",
        "blow-up guard: stop when an overlap exceeds this fraction of R* (or a value turns non-finite)",
    ),
    (
        "preparation",
        "start",
        "start state: \"unmixed\" (one slab per type along x) or \"mixed\" (random placement)",
    ),
    (
        "preparation",
        "type_order",
        "order of the type slabs along x (permutation of 1..=number of types)",
    ),
    (
        "preparation",
        "elongation",
        "initial x length as a multiple of L (>= 1) for the mixed start; y and z stay L (unmixed slabs set their own length)",
    ),
    (
        "preparation",
        "shrink_steps",
        "steps over which x shrinks from elongation * L to L",
    ),
    ("preparation", "seed", "seed of the random generator"),
    (
        "preparation",
        "method",
        "relaxation to equilibrium: \"fire\" (FIRE minimizer) or \"damped\" (velocities scaled by exp(-shrink_damping_rate dt) each step)",
    ),
    (
        "preparation",
        "max_force_ratio",
        "equilibrium when max_i |F_i| / <|F_contact|> falls below this (dimensionless) ...",
    ),
    (
        "preparation",
        "kinetic_energy_per_grain",
        "... and the kinetic energy per grain below this (energy unit m d^2 / tau^2)",
    ),
    (
        "preparation",
        "max_steps",
        "give up relaxing after this many steps (an error)",
    ),
    (
        "preparation",
        "check_every",
        "check the equilibrium criteria every this many steps",
    ),
    (
        "preparation",
        "time_step",
        "time step of the preparation (time unit; softer than the shear's)",
    ),
    (
        "preparation",
        "shrink_damping_rate",
        "damping rate zeta of the shrink (1/time): v and omega scaled by exp(-zeta dt) each step",
    ),
    (
        "preparation",
        "fire_max_time_step_factor",
        "largest FIRE time step as a multiple of preparation.time_step",
    ),
    (
        "preparation",
        "from",
        "start from a prepared state instead: a checkpoint (.dem) or LAMMPS data file (.data), relative to the study file (\"\": prepare)",
    ),
    (
        "shear",
        "strain_rate_tcol",
        "dimensionless strain rate gamma_dot t_col; the top wall moves at v_aff = gamma_dot L along +x (the paper's size study: 2.4e-5)",
    ),
    (
        "shear",
        "strain",
        "total shear strain gamma = v_aff t / L to run",
    ),
    (
        "shear",
        "relax",
        "after the shear, switch it off and record the pressure relaxation P(t) ~ exp(-t/tau_r)",
    ),
    ("shear", "relax_steps", "steps of the relaxation run"),
    (
        "sampling",
        "interval_steps",
        "sample observables every this many steps (0: use interval_strain)",
    ),
    (
        "sampling",
        "interval_strain",
        "sample every this much strain gamma (when interval_steps = 0)",
    ),
    (
        "sampling",
        "cube",
        "mixing cube side a (unit d); whole cubes tile the box from the origin",
    ),
    (
        "sampling",
        "weighting",
        "densities of the mixing index delta_Theta: \"mass\" or \"number\"",
    ),
    (
        "sampling",
        "profile_layers",
        "equal z-layers of the velocity profile v_x / v_aff against z / L",
    ),
    (
        "sampling",
        "temperature_layers",
        "z-layers of the streaming velocity v_x(z) removed from the temperature T",
    ),
    (
        "sampling",
        "steady_window_strain",
        "steady state: time averages over the last this much strain (the paper: 300)",
    ),
    (
        "sampling",
        "error_blocks",
        "blocks of the block-averaging error of steady means (>= 2)",
    ),
    ("output", "dir", "output directory (created if missing)"),
    (
        "output",
        "dump_interval",
        "dump the grains every this many steps (0: never)",
    ),
    (
        "output",
        "dump_format",
        "dump formats: \"lammps\" (dump custom, OVITO) and/or \"vtu\" (ParaView, with a .pvd series)",
    ),
    (
        "output",
        "checkpoint_interval_steps",
        "checkpoint every this many steps (0: not by steps)",
    ),
    (
        "output",
        "checkpoint_interval_minutes",
        "checkpoint every this many wall-clock minutes (0: not by time)",
    ),
    (
        "output",
        "keep_checkpoints",
        "checkpoints kept; older ones are deleted (>= 1)",
    ),
    (
        "sweep",
        "strain_rates_tcol",
        "one run per value of gamma_dot t_col (empty: no sweep)",
    ),
    (
        "sweep",
        "box_lengths",
        "one run per box side L (empty: no sweep; the paper: 54.241, 114.94, 247.26)",
    ),
];

/// Section comments of the default file.
const SECTION_DOCS: &[(&str, &str)] = &[
    (
        "material",
        "Contact law (SPEC \"Pair contact\", \"Wall contact\")",
    ),
    (
        "powder",
        "The powder (SPEC Table I) and its volume fraction",
    ),
    ("box", "The shear cell"),
    (
        "engine",
        "Integration (velocity Verlet) and neighbor search",
    ),
    (
        "preparation",
        "Preparation protocol: place, shrink x to L, relax to equilibrium",
    ),
    ("shear", "The shear run"),
    ("sampling", "Observables"),
    ("output", "Files written"),
    ("sweep", "Optional sweeps"),
];

/// The default configuration (the paper's case) as a TOML file with a comment on every
/// key: the output of `dem config default`. Parsing it gives [`Config::default`].
pub fn default_toml() -> String {
    let root = schema();
    let mut out = String::from(
        "# dem study configuration. Every key is optional; the values below are the defaults\n\
         # (the paper's case). Units: mass m = mass of type 1, length d = diameter of type 1,\n\
         # pressure in units of the force per d^2 (so P/k_n is dimensionless).\n",
    );
    for &(section, section_doc) in SECTION_DOCS {
        out.push_str(&format!("\n# {section_doc}\n[{section}]\n"));
        let table = root.get(section).and_then(|v| v.as_table());
        for &(s, key, doc) in KEY_DOCS.iter().filter(|(s, _, _)| *s == section) {
            let value = table.and_then(|t| t.get(key));
            out.push_str(&format!("# {doc}\n"));
            match value {
                Some(toml::Value::Array(items)) if items.first().is_some_and(|v| v.is_table()) => {
                    out.push_str(&format!("{key} = [\n"));
                    for (k, item) in items.iter().enumerate() {
                        out.push_str(&format!("    {item}, # type {}\n", k + 1));
                    }
                    out.push_str("]\n");
                }
                Some(v) => out.push_str(&format!("{key} = {v}\n")),
                None => out.push_str(&format!("# {s}.{key}: no default\n")),
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    fn err(text: &str) -> ConfigError {
        match Config::from_toml_str(text) {
            Ok(_) => panic!("expected an error for:\n{text}"),
            Err(e) => e,
        }
    }

    /// The single error names `key` and, if `line` is given, that line.
    fn assert_names(e: &ConfigError, key: &str, line: Option<usize>) {
        let text = e.to_string();
        assert!(text.contains(key), "`{key}` not named in: {text}");
        assert_eq!(e.key(), Some(key), "{text}");
        if let Some(line) = line {
            assert!(
                text.contains(&format!("<config>:{line}:")),
                "line {line} not named in: {text}"
            );
        }
    }

    #[test]
    fn default_text_parses_to_default() {
        let text = default_toml();
        let parsed = Config::from_toml_str(&text).unwrap();
        assert_eq!(parsed, Config::default());
    }

    #[test]
    fn default_text_documents_every_key() {
        let root = schema();
        let mut in_schema = BTreeSet::new();
        for (section, value) in &root {
            for key in value.as_table().unwrap().keys() {
                in_schema.insert(format!("{section}.{key}"));
            }
        }
        let documented: BTreeSet<String> = KEY_DOCS
            .iter()
            .map(|(s, k, _)| format!("{s}.{k}"))
            .collect();
        assert_eq!(in_schema, documented);
        let sections: BTreeSet<&str> = SECTION_DOCS.iter().map(|(s, _)| *s).collect();
        assert_eq!(sections, root.keys().map(|k| k.as_str()).collect());
        // every key appears as an assignment in the text
        let text = default_toml();
        for (_, k, _) in KEY_DOCS {
            assert!(text.contains(&format!("\n{k} = ")), "{k} missing");
        }
    }

    #[test]
    fn default_is_paper_case() {
        let c = Config::default();
        assert_eq!(c.material.kn, 17e6);
        assert_eq!(c.powder.types.len(), 7);
        assert_eq!(c.powder.types[6].mass, 13157.0);
        assert_eq!(c.grain_counts().iter().sum::<u64>(), 13147);
        approx::assert_relative_eq!(c.t_col(), 2.4254e-4, max_relative = 1e-4);
        assert!(c.validate().is_ok());
        assert!(c.check_stability().is_ok());
        assert_eq!(c.engine_settings(), EngineSettings::default());
        assert_eq!(c.powder(), Powder::paper());
    }

    #[test]
    fn partial_file_keeps_defaults() {
        let c = Config::from_toml_str(
            "[material]\nfriction = 0.3\n[engine]\nneighbor = \"cells\"\n[box]\nlength = 114.94\n",
        )
        .unwrap();
        assert_eq!(c.material.friction, 0.3);
        assert_eq!(c.material.kn, 17e6);
        assert_eq!(c.engine.neighbor, NeighborKind::Cells);
        assert_eq!(c.cell.length, 114.94);
        // integers are accepted for floats
        let c = Config::from_toml_str("[material]\nkn = 17000000\n").unwrap();
        assert_eq!(c.material.kn, 17e6);
        // dotted keys
        let c = Config::from_toml_str("material.friction = 0.25\n").unwrap();
        assert_eq!(c.material.friction, 0.25);
    }

    #[test]
    fn syntax_error_has_line_and_column() {
        let e = err("[material]\nkn = = 3\n");
        match &e {
            ConfigError::Syntax { location, .. } => assert_eq!(location.line, 2),
            other => panic!("{other:?}"),
        }
        assert!(e.to_string().contains("<config>:2:"));
    }

    #[test]
    fn unknown_key_suggests_closest() {
        let e = err("[material]\nkn = 1e7\nfrction = 0.3\n");
        assert!(
            matches!(&e, ConfigError::UnknownKey { suggestion: Some(s), .. } if s == "material.friction"),
            "{e}"
        );
        assert!(e.to_string().contains("<config>:3:1"), "{e}");
        assert!(e.to_string().contains("material.frction"), "{e}");
        // unknown section
        let e = err("[materal]\nkn = 1e7\n");
        assert!(
            matches!(&e, ConfigError::UnknownKey { suggestion: Some(s), .. } if s == "material"),
            "{e}"
        );
        // right key, wrong section
        let e = err("[material]\ntime_step = 1e-6\n");
        assert!(
            matches!(&e, ConfigError::UnknownKey { suggestion: Some(s), .. } if s == "engine.time_step"),
            "{e}"
        );
        // far from anything: no suggestion
        let e = err("[shear]\nxyzzy_plugh = 1\n");
        assert!(
            matches!(
                &e,
                ConfigError::UnknownKey {
                    suggestion: None,
                    ..
                }
            ),
            "{e}"
        );
        // inside an array of tables
        let e = err("[powder]\ntypes = [{diameter = 1.0, mass = 1.0, weight_pct = 100.0}]\n");
        assert!(
            matches!(&e, ConfigError::UnknownKey { key, suggestion: Some(s), .. }
            if key == "powder.types[0].weight_pct" && s == "powder.types[0].weight_percent"),
            "{e}"
        );
    }

    #[test]
    fn type_errors_name_the_key() {
        let e = err("[material]\nfriction = \"high\"\n");
        assert!(matches!(e, ConfigError::Type { .. }), "{e}");
        assert_names(&e, "material.friction", Some(2));
        let e = err("\n[engine]\nneighbor = \"celss\"\n");
        assert_names(&e, "engine.neighbor", Some(3));
        assert!(e.to_string().contains("did you mean `cells`"), "{e}");
        let e = err("[powder]\ntypes = [{diameter = 1.0, weight_percent = 100.0}]\n");
        assert!(e.to_string().contains("mass"), "{e}");
        assert_eq!(e.key(), Some("powder.types[0]"));
        let e = err("[output]\nkeep_checkpoints = -1\n");
        assert_names(&e, "output.keep_checkpoints", Some(2));
        let e = err("[material]\nkn = 1e7\n[engine]\nskin = [1]\n");
        assert_names(&e, "engine.skin", Some(4));
    }

    /// Each range check, with the key it must name.
    #[test]
    fn every_range_check_names_its_key() {
        let cases: &[(&str, &str)] = &[
            ("[material]\nkn = 0.0", "material.kn"),
            ("[material]\nkt = -1.0", "material.kt"),
            ("[material]\nrestitution = 1.5", "material.restitution"),
            (
                "[material]\nrestitution = 1.0\ndamping_mode = \"exact\"",
                "material.restitution",
            ),
            (
                "[material]\ntangential_damping_ratio = -0.1",
                "material.tangential_damping_ratio",
            ),
            ("[material]\nfriction = -0.5", "material.friction"),
            ("[material]\nfriction = nan", "material.friction"),
            ("[material]\nwall_friction = -1", "material.wall_friction"),
            (
                "[material]\nwall_normal_damping = inf",
                "material.wall_normal_damping",
            ),
            ("[powder]\nvolume_fraction = 0.8", "powder.volume_fraction"),
            ("[powder]\nvolume_fraction = 0", "powder.volume_fraction"),
            ("[powder]\ntypes = []", "powder.types"),
            (
                "[powder]\ntypes = [{diameter = 1.0, mass = 1.0, weight_percent = 99.0}]\n[preparation]\ntype_order = [1]",
                "powder.types",
            ),
            (
                "[powder]\ntypes = [{diameter = -1.0, mass = 1.0, weight_percent = 100.0}]\n[preparation]\ntype_order = [1]",
                "powder.types[0].diameter",
            ),
            (
                "[powder]\ntypes = [{diameter = 1.0, mass = 0.0, weight_percent = 100.0}]\n[preparation]\ntype_order = [1]",
                "powder.types[0].mass",
            ),
            (
                "[powder]\ntypes = [{diameter = 1.0, mass = 1.0, weight_percent = 101.0}]\n[preparation]\ntype_order = [1]",
                "powder.types[0].weight_percent",
            ),
            ("[box]\nlength = 20.0", "box.length"),
            ("[box]\nlength = 28.728", "box.length"),
            ("[box]\nlength = -3", "box.length"),
            ("[engine]\ntime_step = 0.0", "engine.time_step"),
            ("[engine]\nglobal_damping = -0.01", "engine.global_damping"),
            ("[engine]\nskin = -0.4", "engine.skin"),
            ("[engine]\ninner_skin = -0.1", "engine.inner_skin"),
            (
                "[engine]\nmax_step_fraction = 0",
                "engine.max_step_fraction",
            ),
            (
                "[preparation]\ntype_order = [1, 2, 3]",
                "preparation.type_order",
            ),
            (
                "[preparation]\ntype_order = [1, 1, 2, 3, 4, 5, 6]",
                "preparation.type_order",
            ),
            ("[preparation]\nelongation = 0.5", "preparation.elongation"),
            (
                "[preparation]\nshrink_steps = 0",
                "preparation.shrink_steps",
            ),
            (
                "[preparation]\nmax_force_ratio = 0.0",
                "preparation.max_force_ratio",
            ),
            (
                "[preparation]\nkinetic_energy_per_grain = -1.0",
                "preparation.kinetic_energy_per_grain",
            ),
            ("[preparation]\nmax_steps = 0", "preparation.max_steps"),
            ("[preparation]\ncheck_every = 0", "preparation.check_every"),
            ("[preparation]\ntime_step = 0.0", "preparation.time_step"),
            (
                "[preparation]\nshrink_damping_rate = -1.0",
                "preparation.shrink_damping_rate",
            ),
            (
                "[preparation]\nfire_max_time_step_factor = 0.0",
                "preparation.fire_max_time_step_factor",
            ),
            ("[shear]\nstrain_rate_tcol = 0.0", "shear.strain_rate_tcol"),
            ("[shear]\nstrain = -1.0", "shear.strain"),
            (
                "[shear]\nrelax_steps = 0\nrelax = true",
                "shear.relax_steps",
            ),
            (
                "[sampling]\ninterval_strain = 0.0",
                "sampling.interval_strain",
            ),
            (
                "[sampling]\ninterval_strain = 50.0",
                "sampling.interval_strain",
            ),
            ("[sampling]\ncube = 0.0", "sampling.cube"),
            ("[sampling]\ncube = 60.0", "sampling.cube"),
            ("[sampling]\nprofile_layers = 0", "sampling.profile_layers"),
            (
                "[sampling]\ntemperature_layers = 0",
                "sampling.temperature_layers",
            ),
            (
                "[sampling]\nsteady_window_strain = 0.0",
                "sampling.steady_window_strain",
            ),
            (
                "[sampling]\nsteady_window_strain = 30.0",
                "sampling.steady_window_strain",
            ),
            ("[sampling]\nerror_blocks = 1", "sampling.error_blocks"),
            ("[output]\ndir = \" \"", "output.dir"),
            (
                "[output]\ndump_format = [\"vtu\", \"vtu\"]",
                "output.dump_format",
            ),
            (
                "[output]\ncheckpoint_interval_minutes = -5.0",
                "output.checkpoint_interval_minutes",
            ),
            ("[output]\nkeep_checkpoints = 0", "output.keep_checkpoints"),
            (
                "[sweep]\nstrain_rates_tcol = [1e-3, 0.0]",
                "sweep.strain_rates_tcol[1]",
            ),
            (
                "[sweep]\nbox_lengths = [54.241, 10.0]",
                "sweep.box_lengths[1]",
            ),
        ];
        for (text, key) in cases {
            // a value may break a second rule elsewhere (a short box also fails the
            // default cube); the first error is the one about the key
            let e = err(text).all()[0].clone();
            assert!(matches!(e, ConfigError::Invalid { .. }), "{text}: {e}");
            assert_names(&e, key, Some(2));
            let msg = e.to_string();
            assert!(msg.contains("is not allowed"), "{msg}");
        }
    }

    #[test]
    fn derived_check_without_location_says_default() {
        // the default steady window (10) exceeds the strain set on line 2: the window's
        // error has no line
        let e = err("[shear]\nstrain = 5.0\n");
        assert_names(&e, "sampling.steady_window_strain", None);
        assert!(e.to_string().contains("default or derived"), "{e}");
    }

    #[test]
    fn several_errors_are_all_reported() {
        let e = err("[material]\nkn = -1.0\nfriction = -1.0\n");
        let all = e.all();
        assert_eq!(all.len(), 2);
        assert_names(all[0], "material.kn", Some(2));
        assert_names(all[1], "material.friction", Some(3));
        assert!(e.to_string().starts_with("2 problems"));
    }

    #[test]
    fn unstable_time_step_is_an_overridable_error() {
        let text = "[engine]\ntime_step = 1e-4\n";
        let e = err(text);
        assert!(matches!(e, ConfigError::Unstable(_)), "{e}");
        assert_names(&e, "engine.time_step", Some(2));
        let parsed = Config::parse_with(text, "<config>", StabilityPolicy::Warn).unwrap();
        assert_eq!(parsed.warnings.len(), 1);
        assert_eq!(parsed.config.engine.time_step, 1e-4);
        // raising the fraction accepts it
        assert!(
            Config::from_toml_str("[engine]\ntime_step = 1e-4\nmax_step_fraction = 0.5\n").is_ok()
        );
        // at a high wall speed the Hertz time limits
        let c = Config {
            shear: ShearConfig {
                strain_rate_tcol: 10.0,
                ..Default::default()
            },
            ..Default::default()
        };
        let (_, t_col, t_hertz, _) = c.time_step_bound();
        assert!(t_hertz < t_col);
    }

    #[test]
    fn hertz_time_matches_integration() {
        // integrate m* x'' = -k x^{3/2} with tiny steps
        let c = Config::default();
        let v = 1.0;
        let (m, k) = (0.5, 17e6 * 0.25f64.sqrt());
        let (mut x, mut u, mut t, dt) = (0.0f64, v, 0.0, 1e-8);
        while x >= 0.0 {
            let a = -k * x.max(0.0).powf(1.5) / m;
            u += a * dt;
            x += u * dt;
            t += dt;
        }
        approx::assert_relative_eq!(c.hertz_contact_time(v), t, max_relative = 1e-3);
    }

    #[test]
    fn io_error_names_the_path() {
        let e = Config::from_file("/nonexistent/dir/study.toml").unwrap_err();
        assert!(e.to_string().contains("/nonexistent/dir/study.toml"));
    }

    #[test]
    fn to_toml_round_trips() {
        let mut c = Config::default();
        c.sweep.box_lengths = vec![54.241, 114.94];
        c.output.dump_format = vec![DumpFormat::Vtu];
        let text = c.to_toml_string().unwrap();
        assert_eq!(Config::from_toml_str(&text).unwrap(), c);
    }
}
