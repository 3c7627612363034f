//! The outputs of a stage, each registered with its own schedule: the series files
//! ([`Series`] of a [`Measure`]: thermo, mixing, velocity profiles), LAMMPS dump
//! frames and VTU frames ([`Frames`]). A stage calls [`Output::setup`] once, [`Output::write`] at every step its [`Schedule`]
//! makes due (all outputs due at one step share one snapshot, measured once) and
//! [`Output::finish`] at its end. Checkpoints are written by the stage at sync steps
//! (they need the engine, not a snapshot; see [`crate::stage`]).

use crate::rundir::RunDir;
use crate::scales::Scales;
use crate::summary::ProfileSample;
use anyhow::Context;
use dem_analysis::{
    CubeSettings, MixingRow, Observable, ThermoRow, ThermoSettings, VelocityProfile, Weighting,
    plane_averages,
};
use dem_core::{Snapshot, WallSide};
use dem_io::config::{Config, DumpFormat};
use dem_io::{DumpWriter, PvdWriter, SeriesWriter, vtu};
use std::fs::File;

/// When an output writes: every `every` steps counted from step `origin` (0: never),
/// and at the stage's last step when `at_end`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    /// Steps between writes (0: never on a schedule).
    pub every: u64,
    /// The step the schedule counts from.
    pub origin: u64,
    /// Also at the stage's last step.
    pub at_end: bool,
}

impl Schedule {
    /// Whether step `k` of a stage ending at `end` is due.
    pub fn due(&self, k: u64, end: u64) -> bool {
        let on_schedule = self.every > 0 && k >= self.origin && (k - self.origin) % self.every == 0;
        on_schedule || (self.at_end && k == end)
    }

    /// The first step after `k` on the schedule (`u64::MAX`: none).
    pub fn next_after(&self, k: u64) -> u64 {
        match self.every {
            0 => u64::MAX,
            m => self.origin + (k.saturating_sub(self.origin) / m + 1) * m,
        }
    }
}

/// What an output is given to write: the snapshot of the engine and the strain.
#[derive(Clone, Copy)]
pub struct Sample<'a> {
    /// The engine's state (with its contacts when an output due needs them).
    pub snapshot: &'a Snapshot<'a>,
    /// The shear strain `γ` of the sample.
    pub strain: f64,
    /// The energy balance, while the engine tallies it.
    pub energy: Option<&'a dem_core::EnergyBook>,
}

/// One output of a stage.
pub trait Output {
    /// When it writes.
    fn schedule(&self) -> Schedule;
    /// Whether [`write`](Self::write) reads the contacts of the snapshot.
    fn needs_contacts(&self) -> bool;
    /// Opens its files in the run folder (appending to those a resumed run left).
    fn setup(&mut self, dir: &RunDir) -> crate::Result<()>;
    /// Writes one sample.
    fn write(&mut self, sample: &Sample<'_>) -> crate::Result<()>;
    /// Ends the stage's output.
    fn finish(&mut self) -> crate::Result<()> {
        Ok(())
    }
}

/// The analysis crate's weighting for the configured one.
pub fn weighting(config: &Config) -> Weighting {
    config.sampling.weighting
}

/// The preamble of a thermo series (`thermo.csv`, `relax.csv`).
fn thermo_preamble(config: &Config, scales: &Scales) -> Vec<String> {
    let w = weighting(config).name();
    let t_col = scales.t_col;
    vec![
        "dem thermo series: pressures and stresses over k_n (dimensionless), time in units m = d = 1".to_string(),
        format!("t_col = {t_col:e}; strain gamma = v_aff t / L counted from the shear start"),
        "sxz_kn is sigma_xz/k_n with SPEC's sign (negative under shear); the shear stress is tau = -sigma_xz".to_string(),
        format!(
            "temperature with the streaming profile of {} z-layers removed; mixing weighting: {w}",
            config.sampling.temperature_layers
        ),
    ]
}

/// A measurement written as rows of a series file ([`Series`]).
pub trait Measure {
    /// One row of the series.
    type Row: serde::Serialize;
    /// Whether [`measure`](Self::measure) reads the contacts of the snapshot.
    fn needs_contacts(&self) -> bool;
    /// The rows of one sample (none: nothing to write at this sample).
    fn measure(&self, sample: &Sample<'_>) -> crate::Result<Vec<Self::Row>>;
}

/// A series file of the run folder, appended to (with its preamble when new) at every
/// sample of its schedule.
pub struct Series<M> {
    measure: M,
    name: &'static str,
    preamble: Vec<String>,
    schedule: Schedule,
    writer: Option<SeriesWriter<File>>,
}

impl<M: Measure> Series<M> {
    /// The series `name` of `measure`'s rows, on `schedule`.
    pub fn new(measure: M, name: &'static str, preamble: Vec<String>, schedule: Schedule) -> Self {
        Self {
            measure,
            name,
            preamble,
            schedule,
            writer: None,
        }
    }
}

impl<M: Measure> Output for Series<M> {
    fn schedule(&self) -> Schedule {
        self.schedule
    }
    fn needs_contacts(&self) -> bool {
        self.measure.needs_contacts()
    }
    fn setup(&mut self, dir: &RunDir) -> crate::Result<()> {
        let refs: Vec<&str> = self.preamble.iter().map(String::as_str).collect();
        let writer =
            SeriesWriter::append(dir.path(self.name), &refs).map_err(anyhow::Error::from)?;
        self.writer = Some(writer);
        Ok(())
    }
    fn write(&mut self, sample: &Sample<'_>) -> crate::Result<()> {
        let rows = self.measure.measure(sample)?;
        if let Some(w) = self.writer.as_mut() {
            for row in &rows {
                w.write(row).map_err(anyhow::Error::from)?;
            }
        }
        Ok(())
    }
}

/// The thermo series: pressure, stresses, contacts and energies (`thermo.csv` of the
/// shear, `relax.csv` of the relaxation).
pub struct Thermo {
    settings: ThermoSettings,
}

impl Thermo {
    /// The shear's `thermo.csv`.
    pub fn shear(config: &Config, scales: &Scales, schedule: Schedule) -> Series<Self> {
        let preamble = thermo_preamble(config, scales);
        Series::new(Self::new(config), "thermo.csv", preamble, schedule)
    }

    /// The relaxation's `relax.csv`.
    pub fn relaxation(config: &Config, scales: &Scales, schedule: Schedule) -> Series<Self> {
        let mut preamble = thermo_preamble(config, scales);
        preamble.insert(
            0,
            "relaxation after the shear: top wall stopped, P(t) ~ exp(-t/tau_r)".into(),
        );
        Series::new(Self::new(config), "relax.csv", preamble, schedule)
    }

    fn new(config: &Config) -> Self {
        Self {
            settings: ThermoSettings {
                normal_stiffness: config.normal_stiffness(),
                layers: config.sampling.temperature_layers as usize,
            },
        }
    }
}

impl Measure for Thermo {
    type Row = ThermoRow;
    fn needs_contacts(&self) -> bool {
        true
    }
    fn measure(&self, sample: &Sample<'_>) -> crate::Result<Vec<ThermoRow>> {
        let row = ThermoRow::measure(sample.snapshot, &self.settings, sample.strain)
            .context("cannot measure the thermo row")?;
        Ok(vec![row])
    }
}

/// The mixing series `mixing.csv`: per z-plane `⟨δΘ⟩`, `⟨γ̇_loc⟩`, `⟨n_c⟩`.
pub struct Mixing {
    cube: CubeSettings,
}

impl Mixing {
    /// The mixing series of `config`'s `[sampling]`.
    pub fn series(config: &Config, scales: &Scales, schedule: Schedule) -> Series<Self> {
        let w = weighting(config).name();
        let t_col = scales.t_col;
        let preamble = vec![
            format!(
                "dem mixing series: z-plane averages over whole cubes of side a = {}",
                config.sampling.cube
            ),
            format!(
                "delta_theta weighting: {w} (densities by {w}); plane_z is the plane's lower z"
            ),
            format!(
                "local_strain_rate in 1/time (multiply by t_col = {t_col:e} for gamma_dot_loc t_col); coordination = mean pair contacts per grain"
            ),
        ];
        let cube = CubeSettings {
            side: config.sampling.cube,
            weighting: weighting(config),
            with_coordination: true,
        };
        Series::new(Self { cube }, "mixing.csv", preamble, schedule)
    }
}

impl Measure for Mixing {
    type Row = MixingRow;
    fn needs_contacts(&self) -> bool {
        true
    }
    fn measure(&self, sample: &Sample<'_>) -> crate::Result<Vec<MixingRow>> {
        let s = sample.snapshot;
        let planes = plane_averages(s, &self.cube).context("cannot measure the mixing cubes")?;
        Ok(MixingRow::from_planes(s.step, sample.strain, &planes))
    }
}

/// The velocity profiles `profiles.csv`: `v_x / v_aff` in equal z-layers, one profile
/// per sample while the top wall moves.
pub struct Profiles {
    profile: VelocityProfile,
}

impl Profiles {
    /// The profiles of `config`'s `[sampling]`.
    pub fn series(config: &Config, schedule: Schedule) -> Series<Self> {
        let preamble = vec![
            "dem velocity profiles, one per sample: v_x / v_aff in equal z-layers against z / L"
                .into(),
        ];
        let profile = VelocityProfile {
            layers: config.sampling.profile_layers as usize,
        };
        Series::new(Self { profile }, "profiles.csv", preamble, schedule)
    }
}

impl Measure for Profiles {
    type Row = ProfileSample;
    fn needs_contacts(&self) -> bool {
        false
    }
    fn measure(&self, sample: &Sample<'_>) -> crate::Result<Vec<ProfileSample>> {
        let s = sample.snapshot;
        // the profile is scaled by v_aff: none while the wall stands still
        let moving = s
            .domain
            .wall(WallSide::Top)
            .is_some_and(|w| w.velocity.x != 0.0);
        if !moving {
            return Ok(Vec::new());
        }
        let rows = self
            .profile
            .measure(s)
            .context("cannot measure the velocity profile")?;
        Ok(rows
            .into_iter()
            .map(|r| ProfileSample {
                step: s.step,
                strain: sample.strain,
                z_over_l: r.z_over_l,
                vx_over_vaff: r.vx_over_vaff,
                samples: r.samples,
            })
            .collect())
    }
}

/// One wall at one sample (a row of `walls.csv`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallSample {
    /// Step of the sample.
    pub step: u64,
    /// Shear strain `γ` of the sample.
    pub strain: f64,
    /// `bottom` or `top`.
    pub wall: WallName,
    /// Height `z_w` of the wall plane.
    pub z: f64,
    /// Wall velocity, x component.
    pub vx: f64,
    /// Wall velocity, y component.
    pub vy: f64,
    /// Wall velocity, z component.
    pub vz: f64,
    /// Force the grains exert on the wall, x component (mass × length / time²).
    pub fx: f64,
    /// Force the grains exert on the wall, y component.
    pub fy: f64,
    /// Force the grains exert on the wall, z component.
    pub fz: f64,
    /// Normal load per area over `k_n`, positive in compression (at rest it is `σ_zz/k_n`).
    pub normal_kn: f64,
    /// Tangential load per area along x over `k_n`: `f_x / (A k_n)` on the wall.
    pub shear_x_kn: f64,
    /// Tangential load per area along y over `k_n`.
    pub shear_y_kn: f64,
    /// Grains touching the wall.
    pub contacts: usize,
}

/// The name of a wall in `walls.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WallName {
    /// The wall at the lower z bound.
    Bottom,
    /// The wall at the upper z bound.
    Top,
}

impl From<WallSide> for WallName {
    fn from(side: WallSide) -> Self {
        match side {
            WallSide::Bottom => Self::Bottom,
            WallSide::Top => Self::Top,
        }
    }
}

/// The walls series `walls.csv`: per wall and sample, its position, its velocity and
/// the force the grains exert on it (from the wall contacts, Newton's third law).
pub struct Walls {
    normal_stiffness: f64,
}

impl Walls {
    /// The walls series of a stage, written on `schedule`.
    pub fn series(config: &Config, schedule: Schedule) -> Series<Self> {
        let preamble = vec![
            "dem wall series: per wall and sample, the wall plane's height z and velocity, and the force the grains exert on it (f = -sum of the wall contacts' forces on the grains)".into(),
            "normal_kn = load per area along the wall's normal into the box over k_n (positive in compression); shear_x_kn, shear_y_kn = f_x/(A k_n), f_y/(A k_n) with A = Lx Ly".into(),
        ];
        let walls = Self {
            normal_stiffness: config.normal_stiffness(),
        };
        Series::new(walls, "walls.csv", preamble, schedule)
    }
}

impl Measure for Walls {
    type Row = WallSample;
    fn needs_contacts(&self) -> bool {
        true
    }
    fn measure(&self, sample: &Sample<'_>) -> crate::Result<Vec<WallSample>> {
        let s = sample.snapshot;
        let loads = dem_analysis::wall_loads(s).context("cannot measure the wall loads")?;
        let kn = self.normal_stiffness;
        Ok(loads
            .into_iter()
            .filter_map(|load| {
                let wall = s.domain.wall(load.side)?;
                Some(WallSample {
                    step: s.step,
                    strain: sample.strain,
                    wall: load.side.into(),
                    z: wall.z,
                    vx: wall.velocity.x,
                    vy: wall.velocity.y,
                    vz: wall.velocity.z,
                    fx: load.force.x,
                    fy: load.force.y,
                    fz: load.force.z,
                    normal_kn: load.normal_stress / kn,
                    shear_x_kn: load.traction.x / kn,
                    shear_y_kn: load.traction.y / kn,
                    contacts: load.contacts,
                })
            })
            .collect())
    }
}

/// One row of `energy.csv`: energies now and the works and dissipations since the
/// shear's start (simulation units, `m d² / time²`; see [`dem_core::EnergyBook`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnergyRow {
    /// Step of the sample.
    pub step: u64,
    /// Shear strain `γ`.
    pub strain: f64,
    /// Translational kinetic energy `Σ ½ m v²`.
    pub kinetic_translational: f64,
    /// Rotational kinetic energy `Σ ½ I ω²`.
    pub kinetic_rotational: f64,
    /// Energy of the normal springs (pairs and walls).
    pub elastic_normal: f64,
    /// Energy of the tangential springs (pairs and walls).
    pub elastic_tangential: f64,
    /// Work the walls' motion did on the grains since the start.
    pub wall_work: f64,
    /// Dissipated by the normal dashpots since the start.
    pub dissipated_normal_damping: f64,
    /// Dissipated by the tangential dashpots since the start.
    pub dissipated_tangential_damping: f64,
    /// Dissipated by friction since the start (what the tangential springs do not give
    /// back: Coulomb slip, springs erased when contacts break).
    pub dissipated_friction: f64,
    /// Lost by the normal springs since the start (the integrator's O(δt²) for an
    /// elastic spring).
    pub dissipated_normal_spring: f64,
    /// Dissipated by the global damping since the start.
    pub dissipated_global_damping: f64,
    /// The tangential forces' work at contacts that slid, taken from the grains (the
    /// part of the friction and tangential damping done while sliding).
    pub sliding_work: f64,
    /// `ΔK − ΣW`: the kinetic energy's change less the work of every force.
    pub residual: f64,
    /// The residual over the energy dissipated so far (0 before anything is).
    pub residual_fraction: f64,
}

/// The energy balance `energy.csv` (`sampling.energy_every`).
pub struct Energy;

/// Name of the energy balance series in the run folder.
pub const ENERGY_FILE: &str = "energy.csv";

impl Energy {
    /// The energy series every `energy_every` samples of `samples` (none when it is 0).
    pub fn configured(config: &Config, samples: Schedule) -> Option<Series<Self>> {
        let every = config.sampling.energy_every;
        if every == 0 || samples.every == 0 {
            return None;
        }
        let preamble = vec![
            "dem energy balance: energies now, works and dissipations since the shear's start, in m d^2 / time^2 (m = d = 1)".into(),
            "works use the step's forces at the full-step velocities, summed by the trapezoid rule: velocity Verlet's kinetic energy changes by exactly that, up to O(dt^2)".into(),
            "dissipated_normal_damping, _tangential_damping = -W of the dashpots; dissipated_friction = -(W_t - W_td) - dE_t (Coulomb slip, springs erased at breaking); dissipated_normal_spring = -(W_n - W_nd) - dE_n (0 up to O(dt^2) for an elastic spring); sliding_work = -W_t at contacts that slid".into(),
            "balance: dK + dE_n + dE_t = wall_work - (sum of the dissipated_ columns) + residual".into(),
        ];
        let schedule = Schedule {
            every: samples.every.saturating_mul(every),
            ..samples
        };
        Some(Series::new(Self, ENERGY_FILE, preamble, schedule))
    }
}

impl Measure for Energy {
    type Row = EnergyRow;
    fn needs_contacts(&self) -> bool {
        false
    }
    fn measure(&self, sample: &Sample<'_>) -> crate::Result<Vec<EnergyRow>> {
        let Some(book) = sample.energy else {
            return Ok(Vec::new());
        };
        let nan = f64::NAN;
        // (+ 0.0: a dissipation of nothing yet is −0 as a negated work, written as 0)
        let d = book.dissipation();
        let of = |f: fn(&dem_core::Dissipation) -> f64| d.as_ref().map_or(nan, |d| f(d) + 0.0);
        let residual = book.residual();
        let dissipated = of(|d| d.total());
        Ok(vec![EnergyRow {
            step: sample.snapshot.step,
            strain: sample.strain,
            kinetic_translational: book.now.kinetic_translational,
            kinetic_rotational: book.now.kinetic_rotational,
            elastic_normal: book.now.stored.map_or(nan, |s| s.normal),
            elastic_tangential: book.now.stored.map_or(nan, |s| s.tangential),
            wall_work: book.work.wall_drive,
            dissipated_normal_damping: of(|d| d.normal_damping),
            dissipated_tangential_damping: of(|d| d.tangential_damping),
            dissipated_friction: of(|d| d.friction),
            dissipated_normal_spring: of(|d| d.normal_spring),
            dissipated_global_damping: of(|d| d.global_damping),
            sliding_work: -book.work.sliding + 0.0,
            residual,
            residual_fraction: if dissipated > 0.0 {
                residual / dissipated
            } else {
                0.0
            },
        }])
    }
}

/// The coarse-grained fields `fields.csv`: one profile along z per sample of its
/// schedule, with dem-analysis's [`fields()`](dem_analysis::fields()) columns (stresses
/// over `k_n`), each row led by the sample's step and strain.
pub struct FieldSeries {
    settings: dem_analysis::FieldSettings,
    normal_stiffness: f64,
    schedule: Schedule,
    preamble: Vec<String>,
    path: Option<std::path::PathBuf>,
}

/// Name of the coarse-grained field series in the run folder.
pub const FIELDS_FILE: &str = "fields.csv";

impl FieldSeries {
    /// The field series of `config`'s `[sampling]` every `fields_every` samples of
    /// `samples` (none when it is 0), on the grid of the wall gap `gap`.
    pub fn configured(config: &Config, samples: Schedule, gap: f64) -> Option<Self> {
        let every = config.sampling.fields_every;
        if every == 0 || samples.every == 0 {
            return None;
        }
        let settings = config.sampling.field_settings(gap);
        let preamble = vec![
            format!(
                "dem coarse-grained fields along z: {} grid points (cell centres over the wall gap), kernel {:?}; one profile per {every} samples",
                settings.points, settings.kernel
            ),
            "volume_fraction: solid volume per volume; number_density, mass_density per volume; vx, vy, vz: mass-weighted mean velocity; shear_rate = d vx / dz (1/time); temperature = tr(kinetic stress) / (3 n)".into(),
            "contact_s<ab>_kn, kinetic_s<ab>_kn: the contact (branch a, force b) and kinetic parts of the stress tensor over k_n; their integrals over z equal the global stress times the gap".into(),
            "concentration_type<s>: type s's share of the local solid volume".into(),
            "grains are smeared from their centres with the kernel (point coarse-graining): a grain much wider than the kernel shows as a local peak of volume_fraction, above 1 where its volume falls into a few d".into(),
        ];
        Some(Self {
            settings,
            normal_stiffness: config.normal_stiffness(),
            schedule: Schedule {
                every: samples.every.saturating_mul(every),
                origin: samples.origin,
                at_end: samples.at_end,
            },
            preamble,
            path: None,
        })
    }

    fn header(profile: &dem_analysis::FieldProfile) -> String {
        let mut columns = vec!["step".to_string(), "strain".to_string()];
        for c in profile.columns() {
            let stress = c.starts_with("contact_s") || c.starts_with("kinetic_s");
            columns.push(if stress { format!("{c}_kn") } else { c });
        }
        columns.join(",")
    }
}

impl Output for FieldSeries {
    fn schedule(&self) -> Schedule {
        self.schedule
    }
    fn needs_contacts(&self) -> bool {
        true
    }
    fn setup(&mut self, dir: &RunDir) -> crate::Result<()> {
        self.path = Some(dir.path(FIELDS_FILE));
        Ok(())
    }
    fn write(&mut self, sample: &Sample<'_>) -> crate::Result<()> {
        use std::io::Write as _;
        let Some(path) = &self.path else {
            return Ok(());
        };
        let s = sample.snapshot;
        let profile = dem_analysis::fields(s, &self.settings)
            .context("cannot measure the coarse-grained fields")?;
        let fresh = std::fs::metadata(path).map_or(true, |m| m.len() == 0);
        let mut text = String::new();
        if fresh {
            for line in &self.preamble {
                text.push_str(&format!("# {line}\n"));
            }
            text.push_str(&Self::header(&profile));
            text.push('\n');
        }
        let columns = profile.columns();
        let kn = self.normal_stiffness;
        for row in &profile.rows {
            text.push_str(&format!("{},{:?}", s.step, sample.strain));
            for (value, name) in row.values().into_iter().zip(&columns) {
                let stress = name.starts_with("contact_s") || name.starts_with("kinetic_s");
                match value {
                    Some(v) if stress => text.push_str(&format!(",{:?}", v / kn)),
                    Some(v) => text.push_str(&format!(",{v:?}")),
                    None => text.push(','),
                }
            }
            text.push('\n');
        }
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        file.write_all(text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(())
    }
}

/// Frames of the grains in `dumps/`: LAMMPS dumps (`dump.<step>.lammpstrj`, OVITO),
/// VTU files listed in `grains.pvd` (ParaView), or the contacts in LAMMPS's `dump
/// local` form (`contacts.<step>.dump`, OVITO; a contact slides when its tangential
/// force reaches `μ` times its normal force).
pub struct Frames {
    format: DumpFormat,
    schedule: Schedule,
    dir: Option<std::path::PathBuf>,
    sliding: dem_io::SlidingRule,
}

impl Frames {
    /// Frames in `format` every `output.dump_interval` steps (none when it is 0).
    pub fn new(config: &Config, format: DumpFormat) -> Self {
        Self {
            format,
            schedule: Schedule {
                every: config.output.dump_interval,
                origin: 0,
                at_end: false,
            },
            dir: None,
            sliding: {
                let (pair, wall) = config.friction_coefficients();
                dem_io::SlidingRule::new(pair, wall)
            },
        }
    }

    /// The frame outputs `output.dump_format` asks for.
    pub fn configured(config: &Config) -> Vec<Self> {
        [DumpFormat::Lammps, DumpFormat::Vtu, DumpFormat::Contacts]
            .into_iter()
            .filter(|f| config.output.dump_format.contains(f))
            .map(|f| Self::new(config, f))
            .collect()
    }
}

impl Output for Frames {
    fn schedule(&self) -> Schedule {
        self.schedule
    }
    fn needs_contacts(&self) -> bool {
        self.format == DumpFormat::Contacts
    }
    fn setup(&mut self, dir: &RunDir) -> crate::Result<()> {
        self.dir = Some(dir.dumps());
        Ok(())
    }
    fn write(&mut self, sample: &Sample<'_>) -> crate::Result<()> {
        let Some(dir) = &self.dir else {
            return Ok(());
        };
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let s = sample.snapshot;
        let k = s.step;
        match self.format {
            DumpFormat::Lammps => {
                let path = dir.join(format!("dump.{k:012}.lammpstrj"));
                DumpWriter::create(&path)
                    .map_err(anyhow::Error::from)?
                    .with_torque(true)
                    .write_frame(k, s.time, s.grains, s.domain)
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            DumpFormat::Vtu => {
                let name = format!("grains.{k:012}.vtu");
                vtu::write_vtu_file(dir.join(&name), s.grains).map_err(anyhow::Error::from)?;
                let mut pvd =
                    PvdWriter::resume(dir.join("grains.pvd")).map_err(anyhow::Error::from)?;
                pvd.add(s.time, name).map_err(anyhow::Error::from)?;
            }
            DumpFormat::Contacts => {
                let path = dir.join(format!("contacts.{k:012}.dump"));
                dem_io::ContactDumpWriter::create(&path)
                    .map_err(anyhow::Error::from)?
                    .with_time(true)
                    .write_frame(k, s.time, s.contacts, s.grains, s.domain, &self.sliding)
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::Schedule;

    #[test]
    fn a_schedule_counts_from_its_origin_and_may_end_the_stage() {
        let s = Schedule {
            every: 100,
            origin: 250,
            at_end: true,
        };
        assert!(s.due(250, 1000) && s.due(350, 1000) && !s.due(300, 1000));
        assert!(!s.due(150, 1000), "before the origin");
        assert!(s.due(1000, 1000) && s.due(999, 999), "the end");
        assert_eq!(s.next_after(250), 350);
        assert_eq!(s.next_after(0), 350);
        let never = Schedule {
            every: 0,
            origin: 0,
            at_end: false,
        };
        assert_eq!(never.next_after(7), u64::MAX);
        assert!(!never.due(0, 10));
    }
}
