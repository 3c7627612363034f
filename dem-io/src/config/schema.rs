//! The sections of a study file and their defaults (the paper's case). The enums and
//! settings that a library of the workspace defines are that library's own types, so
//! each has one definition: [`DampingMode`] (dem-contact), [`RelaxationMethod`]
//! (dem-core), [`Weighting`] (dem-analysis) and [`EngineSettings`] (dem-core, the
//! `[engine]` keys it has).

use dem_analysis::{CgKernel, Weighting};
use dem_contact::DampingMode;
use dem_contact::granular::ContactModel;
use dem_core::{EngineSettings, GrainType, Powder, RelaxationMethod, Summation, WallExtent};
use serde::de::value::StringDeserializer;
use serde::de::{DeserializeSeed, Error as _, IntoDeserializer, MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;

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
    /// How the top wall moves along z (`[walls]`).
    pub walls: WallsConfig,
    /// Sampling of observables (`[sampling]`).
    pub sampling: SamplingConfig,
    /// Files written (`[output]`).
    pub output: OutputConfig,
    /// Optional parameter sweeps (`[sweep]`).
    pub sweep: SweepConfig,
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
    /// A granular contact model chosen by name ([`ContactModel`]: normal, damping,
    /// tangential, rolling and twisting parts, LAMMPS `pair granular`'s) in place of
    /// the paper's Hertz–Mindlin law and wall; `None` (the default) keeps the paper's.
    /// With it, the keys above other than these do not apply, and a study that sets
    /// them is refused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact: Option<ContactModel>,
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
            contact: None,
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

/// Integration and neighbor search (`[engine]`): dem-core's [`EngineSettings`], whose
/// fields are keys of this section with `EngineSettings::default()` as defaults, and the
/// keys that only a study has.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EngineConfig {
    /// The stepping engine's settings (`time_step`, `global_damping`, `skin`,
    /// `reorder_every`, `force_block_grains`, `inner_skin`, `max_overlap_ratio`).
    #[serde(flatten)]
    pub settings: EngineSettings,
    /// Neighbor structure.
    pub neighbor: NeighborKind,
    /// Worker threads (0: all cores).
    pub threads: u32,
    /// Stability bound: `δt` must not exceed this fraction of
    /// `min(t_col, t_Hertz)` (see [`Scales::time_step_bound`](super::Scales::time_step_bound)).
    pub max_step_fraction: f64,
    /// The process grid `[px, py, pz]` of a run split over MPI ranks (their product
    /// must be the rank count); absent: chosen for the rank count, the bricks' inner
    /// faces as small as can be.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ranks: Option<[usize; 3]>,
    /// The order of each grain's sum over its pairs: `"by_block"` (the fastest) or
    /// `"by_partner"` (bitwise the same on any number of ranks and threads); absent:
    /// by block on one process, by partner when split over ranks
    /// ([`summation_for`](Self::summation_for)). Written only when set, so that the
    /// text of a study (kept in its checkpoints) stays as it was without it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub summation: Option<Summation>,
}

impl EngineConfig {
    /// The order of summation of a run on one process (`split: false`) or split over
    /// ranks: the one set, else by block on one process and by partner when split.
    pub fn summation_for(&self, split: bool) -> Summation {
        self.summation.unwrap_or(if split {
            Summation::ByPartner
        } else {
            Summation::ByBlock
        })
    }
}

impl Default for EngineConfig {
    fn default() -> Self {
        Self {
            settings: EngineSettings::default(),
            neighbor: NeighborKind::default(),
            threads: 0,
            max_step_fraction: 0.1,
            ranks: None,
            summation: None,
        }
    }
}

impl<'de> Deserialize<'de> for EngineConfig {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_map(EngineVisitor)
    }
}

/// Reads the `[engine]` table: `EngineSettings`' own `Deserialize` reads its keys from
/// the file's map (so a wrong value is reported at its key, as for any other), while
/// [`StudyKeys`] takes the study's keys out on the way.
struct EngineVisitor;

impl<'de> Visitor<'de> for EngineVisitor {
    type Value = EngineConfig;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("struct EngineConfig")
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<EngineConfig, A::Error> {
        let mut keys = StudyKeys {
            map,
            study: EngineConfig::default(),
            settings_fields: &[],
        };
        let settings = EngineSettings::deserialize(&mut keys)?;
        Ok(EngineConfig {
            settings,
            ..keys.study
        })
    }
}

/// The `[engine]` map as `EngineSettings` sees it: the keys of [`EngineConfig`]'s own
/// fields are read into `study` and skipped, the others passed on.
struct StudyKeys<A> {
    map: A,
    study: EngineConfig,
    /// The field names `EngineSettings` asked for.
    settings_fields: &'static [&'static str],
}

impl<'de, A: MapAccess<'de>> Deserializer<'de> for &mut StudyKeys<A> {
    type Error = A::Error;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, A::Error> {
        visitor.visit_map(self)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, A::Error> {
        self.settings_fields = fields;
        visitor.visit_map(self)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
        byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map enum
        identifier ignored_any
    }
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for StudyKeys<A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, A::Error> {
        while let Some(key) = self.map.next_key::<String>()? {
            match key.as_str() {
                "neighbor" => self.study.neighbor = self.map.next_value()?,
                "threads" => self.study.threads = self.map.next_value()?,
                "max_step_fraction" => self.study.max_step_fraction = self.map.next_value()?,
                "ranks" => self.study.ranks = Some(self.map.next_value()?),
                "summation" => self.study.summation = Some(self.map.next_value()?),
                k if self.settings_fields.contains(&k) => {
                    let key: StringDeserializer<A::Error> = key.into_deserializer();
                    return seed.deserialize(key).map(Some);
                }
                _ => return Err(A::Error::unknown_field(&key, self.settings_fields)),
            }
        }
        Ok(None)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, A::Error> {
        self.map.next_value_seed(seed)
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

/// How the top wall moves along its normal during the shear and the relaxation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TopWallControl {
    /// It holds its height `L` (the paper: constant volume).
    #[default]
    Height,
    /// It moves with the velocity `v_z(t)` of `walls.velocity_table`.
    Velocity,
    /// It holds the normal pressure `walls.pressure_kn` (a massive wall).
    Pressure,
}

/// The walls (`[walls]`): the bottom wall is fixed; the top wall shears along x and,
/// along z, holds its height, follows a velocity table or holds a pressure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct WallsConfig {
    /// How the top wall moves along z. Default: it holds its height (the paper).
    pub top: TopWallControl,
    /// Pressure control: target normal pressure on the top wall over `k_n` (> 0).
    pub pressure_kn: f64,
    /// Pressure control: the wall's mass in units of `m` (0: the grains' total mass).
    pub mass: f64,
    /// Pressure control: damping rate `γ` of the wall's normal velocity (1/time; a
    /// dashpot `−γ M v_z`; 0: none).
    pub damping_rate: f64,
    /// Velocity control: `[t, v_z]` points of a piecewise-linear `v_z(t)` (time from
    /// the shear's start, in the time unit; `v_z` in d per time unit; constant beyond
    /// the ends; times strictly increasing).
    pub velocity_table: Vec<[f64; 2]>,
    /// What a grain pressed past a wall's plane touches: `"plane"` (the paper's and
    /// LAMMPS's wall law, which loses it) or `"half-space"` (a solid wall that pushes
    /// it back in). Written only when set, so that a study's text stays as it was.
    #[serde(skip_serializing_if = "is_plane")]
    pub extent: WallExtent,
}

/// Whether `e` is the paper's plane wall (not written).
fn is_plane(e: &WallExtent) -> bool {
    *e == WallExtent::Plane
}

impl SamplingConfig {
    /// The coarse-grained fields' grid and kernel for a wall gap `gap`.
    pub fn field_settings(&self, gap: f64) -> dem_analysis::FieldSettings {
        let cells = (gap / self.field_spacing).round();
        dem_analysis::FieldSettings {
            points: if cells.is_finite() && cells >= 1.0 {
                (cells as usize).min(dem_analysis::MAX_FIELD_POINTS)
            } else {
                1
            },
            kernel: self.field_kernel,
        }
    }
}

impl WallsConfig {
    /// Whether this is the paper's fixed walls with nothing else set.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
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
    /// Coarse-grained fields (`fields.csv`) every this many samples (0: none).
    pub fields_every: u64,
    /// Grid spacing of the coarse-grained fields along z, in d: the gap is cut into
    /// `round(gap / field_spacing)` equal cells (at least one, at most
    /// [`dem_analysis::MAX_FIELD_POINTS`]).
    pub field_spacing: f64,
    /// The coarse-graining kernel along z: `"bins"`, `{ gauss = { width, cutoff_widths } }`
    /// or `{ lucy = { cutoff } }` (lengths in d). Default: a Gaussian of width 1 cut at
    /// 4 widths.
    pub field_kernel: CgKernel,
    /// The energy balance (`energy.csv`) every this many samples (0: none). While it
    /// is on, the engine tallies the work of every force at every step, which costs
    /// speed (see [`dem_core::Simulation::start_energy_tally`]).
    pub energy_every: u64,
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
            fields_every: 10,
            field_spacing: 0.5,
            // a Gaussian one smallest-grain diameter wide: bins narrower than the grains
            // would put each grain's whole volume into one thin cell
            field_kernel: CgKernel::Gauss {
                width: 1.0,
                cutoff_widths: 4.0,
            },
            energy_every: 0,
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
    /// Contacts in LAMMPS's `dump local` form (OVITO): ids, branch vector, normal,
    /// normal and tangential force, overlap, sliding flag, the wall for wall contacts.
    Contacts,
}

/// Files written (`[output]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Output directory (created if missing).
    pub dir: String,
    /// Dump every this many steps (0: no dumps).
    pub dump_interval: u64,
    /// Dump formats: any of `lammps`, `vtu`, `contacts`.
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
