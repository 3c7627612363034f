//! The run loop: a study folder from preparation to analysis, resumable at every
//! checkpoint, and sweeps of runs.
//!
//! Folder layout of one run (`DIR`):
//! - `study.toml` (the study as given), `run.json` (status, scale, speed), `README.txt`;
//! - `prepared.dem`, `prepared.data`, `prepare.json`, `prepare.txt`: the prepared state;
//! - `thermo.csv`, `mixing.csv`, `profiles.csv` (one profile per sample), `relax.csv`;
//! - `profile.csv` (steady window), `summary.json`, `plots/*.png`;
//! - `dumps/` (LAMMPS dump frames, VTU frames with `grains.pvd`), `checkpoints/`;
//! - `blowup.txt` when a step blew up ([`crate::blowup`]: exit status 3, the last good
//!   checkpoint kept, none of the broken state written).
//!
//! Before any computation the output folder is checked ([`preflight_output_dir`]).
//! A process killed at any moment leaves a folder `dem resume` continues bitwise:
//! checkpoints, `run.json` and rewritten series are replaced atomically, series rows
//! after the checkpoint (or cut by the kill) are dropped, and `prepared.dem` is
//! written last. A preparation checkpoints into `checkpoints/preparation/` on the
//! same schedule (removed once `prepared.dem` is written), so a preparation killed
//! half-way continues from its newest checkpoint.
//!
//! Exact resume: the shear starts from `prepared.dem` (also right after preparing in
//! the same process); re-ordering is done by the loop on its own schedule and at every
//! sync step ([`sync_every`]), where the grain order and neighbor list become those an
//! engine restored from a checkpoint has; checkpoints and stops (Ctrl-C,
//! `--stop-after`) happen only there. So a run stopped and resumed in a new process is
//! bitwise the run that never stopped.

use crate::assemble::{self, Engine, EngineCheckpoint};
use crate::blowup::BlowUp;
use crate::post;
use crate::prep;
use crate::progress::Progress;
use anyhow::{Context, Result, bail};
use dem_analysis::{
    CubeSettings, MixingRow, Observable, ThermoRow, ThermoSettings, VelocityProfile, plane_averages,
};
use dem_core::{SpatialOrder, Vec3, WallSide};
use dem_io::checkpoint::CheckpointError;
use dem_io::config::{Config, DumpFormat};
use dem_io::{CheckpointStore, DumpWriter, PvdWriter, SeriesWriter, vtu};
use dem_neighbor::MortonOrder;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// Options of a run that are not part of the study.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Stop (with a checkpoint, as on Ctrl-C) after this many steps in this process
    /// (preparation, shear and relaxation steps together).
    pub stop_after: Option<u64>,
    /// No shear: only the relaxation of the given state (`dem relax`).
    pub relax_only: bool,
    /// Run even when `engine.time_step` exceeds the stability bound
    /// (`--allow-unstable`: the bound is then a warning).
    pub allow_unstable: bool,
    /// `dem resume`: say so when the run has to start over.
    pub resuming: bool,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every stage done and analysed.
    Finished,
    /// Stopped at a checkpoint (Ctrl-C or `--stop-after`); `dem resume` continues.
    Stopped,
}

/// `run.json`: what a run folder holds and how far it got.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RunInfo {
    /// `running`, `stopped` or `finished`.
    pub status: String,
    /// Stage of the last checkpoint (`preparation`, `shear`, `relax`).
    pub stage: String,
    /// Last step reached.
    pub step: u64,
    /// Number of grains.
    pub grains: usize,
    /// Box height `L` (d).
    pub box_length: f64,
    /// Imposed `γ̇ t_col`.
    pub strain_rate_tcol: f64,
    /// Collision time `t_col`.
    pub t_col: f64,
    /// Top wall speed `v_aff = γ̇ L`.
    pub wall_speed: f64,
    /// Shear strain `γ` of the run.
    pub strain: f64,
    /// Steps of the shear.
    pub shear_steps: u64,
    /// Steps of the relaxation (0: none).
    pub relax_steps: u64,
    /// Time step.
    pub time_step: f64,
    /// Steps between samples.
    pub sample_every: u64,
    /// Worker threads.
    pub threads: usize,
    /// Measured speed of the last shear or relax stage, steps per second.
    pub steps_per_second: Option<f64>,
    /// The same, grain-steps per second.
    pub grain_steps_per_second: Option<f64>,
    /// Steps the paper's longest run takes (γ = 6000 at γ̇ t_col = 2.4e-5).
    pub paper_steps: f64,
    /// Which scale this run is, and why (the paper's strains are out of reach).
    pub scale: String,
    /// A relaxation-only run (`dem relax`): no shear stage.
    #[serde(default)]
    pub relax_only: bool,
}

/// The paper's longest shear strain (SPEC: γ up to 6000 at γ̇ t_col = 2.4e-5).
pub const PAPER_STRAIN: f64 = 6000.0;
/// The paper's strain rate of its size study.
pub const PAPER_RATE_TCOL: f64 = 2.4e-5;

impl RunInfo {
    pub(crate) fn load(dir: &Path) -> Option<RunInfo> {
        let text = std::fs::read_to_string(dir.join("run.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let path = dir.join("run.json");
        let text = serde_json::to_string_pretty(self)? + "\n";
        dem_io::atomic::write_atomically(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }

    /// Fills the scale statement from the plan and the measured speed.
    pub fn describe_scale(&mut self) {
        let paper_steps = PAPER_STRAIN / (PAPER_RATE_TCOL / self.t_col * self.time_step);
        self.paper_steps = paper_steps;
        let speed = self.steps_per_second.unwrap_or(0.0);
        let years = if speed > 0.0 {
            let seconds = paper_steps / speed;
            let (value, unit) = if seconds >= 3.156e7 {
                (seconds / 3.156e7, "years")
            } else if seconds >= 86400.0 {
                (seconds / 86400.0, "days")
            } else {
                (seconds / 3600.0, "hours")
            };
            format!(
                "{value:.1} {unit} at the {speed:.0} steps/s measured here on {} grains",
                self.grains
            )
        } else {
            "months on one machine for N = 13147 (at ~500 steps/s: ~140 days)".to_string()
        };
        self.scale = format!(
            "This run: {} grains, gamma_dot t_col = {:.3e}, shear strain gamma = {} ({} steps of dt = {:e}). \
             The paper shears to gamma ~ {PAPER_STRAIN} at gamma_dot t_col = {PAPER_RATE_TCOL:e}, about {:.1e} steps \
             (SPEC: 1e9-1e10), which would take {years}; so this run covers a much shorter strain at a higher \
             rate. Its steady values belong to the high-rate end of the paper's rate sweep, and the mixing \
             curves show only the start of the paper's.",
            self.grains,
            self.strain_rate_tcol,
            self.strain,
            self.shear_steps,
            self.time_step,
            paper_steps,
        );
    }
}

/// The files of one run folder.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// The folder.
    pub root: PathBuf,
}

impl RunDir {
    /// A path inside the folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }
    fn checkpoints(&self) -> PathBuf {
        self.root.join("checkpoints")
    }
    fn dumps(&self) -> PathBuf {
        self.root.join("dumps")
    }
}

/// Re-orders grains along the Morton curve every `every` neighbor rebuilds, counted
/// from its own baseline (restartable, unlike the engine's internal counter).
pub struct Reorderer {
    every: u32,
    baseline: u64,
}

impl Reorderer {
    /// A schedule starting now.
    pub fn new(every: u32, sim: &Engine) -> Self {
        Self {
            every,
            baseline: sim.counters().rebuilds,
        }
    }

    /// The neighbor rebuild count at which a re-ordering falls due (`u64::MAX` when
    /// re-ordering is off): the engine may run until then
    /// ([`Simulation::run_until_rebuilds`](dem_core::Simulation::run_until_rebuilds)).
    pub fn due_at(&self) -> u64 {
        match self.every {
            0 => u64::MAX,
            n => self.baseline + u64::from(n),
        }
    }

    /// Re-orders when due (call after each step, or after each run of steps that
    /// stopped at [`due_at`](Self::due_at)).
    pub fn after_step(&mut self, sim: &mut Engine) -> Result<()> {
        if self.every > 0 && sim.counters().rebuilds - self.baseline >= u64::from(self.every) {
            self.now(sim)?;
        }
        Ok(())
    }

    /// Re-orders now (or, with re-ordering off, rebuilds the neighbor list now), so
    /// that the engine's state equals that of an engine restored from a checkpoint.
    pub fn now(&mut self, sim: &mut Engine) -> Result<()> {
        if self.every > 0 {
            let order = MortonOrder.order(&sim.grains().position, sim.domain());
            sim.reorder(&order).context("re-ordering failed")?;
        } else {
            sim.rebuild().context("neighbor rebuild failed")?;
        }
        self.baseline = sim.counters().rebuilds;
        Ok(())
    }
}

/// Engine steps of every stage (preparation included) run by this process, for
/// `--stop-after`.
static STEPS_THIS_PROCESS: AtomicU64 = AtomicU64::new(0);

/// Counts `n` engine steps of this process.
pub fn count_steps(n: u64) {
    STEPS_THIS_PROCESS.fetch_add(n, Ordering::Relaxed);
}

/// Steps between progress reports of the stages' loops.
const PROGRESS_EVERY: u64 = 64;

/// Engine steps this process has run, over all stages.
pub fn steps_this_process() -> u64 {
    STEPS_THIS_PROCESS.load(Ordering::Relaxed)
}

/// Steps between sync points: multiples of this (and the ends of the stages) are where
/// the loop re-orders the grains and rebuilds the neighbor list in every run, and the
/// only steps where it checkpoints or stops. A run that stops there and resumes in a
/// new process is then bitwise the run that never stopped. `min(1000,
/// output.checkpoint_interval_steps)` (1000 without step checkpoints): Ctrl-C takes
/// effect within that many steps.
pub fn sync_every(config: &Config) -> u64 {
    match config.output.checkpoint_interval_steps {
        0 => 1000,
        n => n.min(1000),
    }
}

/// Steps between samples: `sampling.interval_steps`, or `interval_strain` in steps.
pub fn sample_every(config: &Config) -> u64 {
    if config.sampling.interval_steps > 0 {
        config.sampling.interval_steps
    } else {
        let per_step = config.strain_rate() * config.engine.settings.time_step;
        ((config.sampling.interval_strain / per_step).round() as u64).max(1)
    }
}

/// Runs a study (a single run or a sweep) into `dir`; `base` is the folder relative
/// paths of the study (`preparation.from`) are taken from. A folder that already
/// holds this study is continued; one holding another study is an error.
pub fn run_study(text: &str, base: &Path, dir: &Path, options: &RunOptions) -> Result<Outcome> {
    let config = parse_quiet(text, "study", options.allow_unstable)?;
    preflight_output_dir(dir)?;
    let study = dir.join("study.toml");
    if study.exists() {
        let existing = std::fs::read_to_string(&study)
            .with_context(|| format!("cannot read {}", study.display()))?;
        if existing != text {
            bail!(
                "{} holds another study (its study.toml differs); give another --out folder, or `dem resume {}` to continue that one",
                dir.display(),
                dir.display()
            );
        }
        println!("continuing the run in {}", dir.display());
    } else {
        std::fs::write(&study, text)
            .with_context(|| format!("cannot write {}", study.display()))?;
    }
    if config.sweep.strain_rates_tcol.is_empty() && config.sweep.box_lengths.is_empty() {
        run_single(&config, text, base, dir, options)
    } else {
        run_sweep(&config, base, dir, options)
    }
}

/// Parses a study text. The stability bound of `engine.time_step` is enforced unless
/// `allow_unstable` (`--allow-unstable`), which prints it as a warning instead.
pub fn parse(text: &str, origin: &str, allow_unstable: bool) -> Result<Config> {
    parse_inner(text, origin, allow_unstable, true)
}

/// [`parse`] without printing the warning again (the study was parsed before).
fn parse_quiet(text: &str, origin: &str, allow_unstable: bool) -> Result<Config> {
    parse_inner(text, origin, allow_unstable, false)
}

fn parse_inner(text: &str, origin: &str, allow_unstable: bool, warn: bool) -> Result<Config> {
    let policy = if allow_unstable {
        dem_io::StabilityPolicy::Warn
    } else {
        dem_io::StabilityPolicy::Enforce
    };
    let parsed = Config::parse_with(text, origin, policy).map_err(|e| {
        let hint = if matches!(e, dem_io::config::ConfigError::Unstable(_)) {
            " (to run it anyway, as a test of the blow-up guard, pass --allow-unstable)"
        } else {
            ""
        };
        anyhow::anyhow!("{e}{hint}")
    });
    let parsed = parsed.with_context(|| format!("invalid study {origin}"))?;
    if warn {
        for w in &parsed.warnings {
            eprintln!("warning: {w}; running anyway (--allow-unstable)");
        }
    }
    Ok(parsed.config)
}

/// Pre-flight checks of an output folder before any computation: creates it when
/// missing, and fails with a clear message when a file stands where it (or one of its
/// sub-folders) should be, when a parent is a regular file, or when it is not
/// writable.
pub fn preflight_output_dir(dir: &Path) -> Result<()> {
    if dir.as_os_str().is_empty() {
        bail!("the output folder is an empty path; give --out DIR");
    }
    if dir.exists() && !dir.is_dir() {
        bail!(
            "the output folder {} is a file, not a folder; give another --out folder or move the file",
            dir.display()
        );
    }
    // a regular file among the parents: name it
    for parent in dir.ancestors().skip(1) {
        if parent.as_os_str().is_empty() {
            break;
        }
        if parent.exists() {
            if !parent.is_dir() {
                bail!(
                    "cannot create the output folder {}: {} is a file, not a folder",
                    dir.display(),
                    parent.display()
                );
            }
            break;
        }
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    for sub in ["checkpoints", "dumps", "plots"] {
        let p = dir.join(sub);
        if p.exists() && !p.is_dir() {
            bail!(
                "{} is a file, but the run writes a folder there; move it away",
                p.display()
            );
        }
    }
    let probe = dir.join(format!(".dem-write-test.{}", std::process::id()));
    std::fs::write(&probe, b"dem: pre-flight write test\n").with_context(|| {
        format!(
            "the output folder {} is not writable (a test file could not be written)",
            dir.display()
        )
    })?;
    std::fs::remove_file(&probe)
        .with_context(|| format!("cannot remove the test file {}", probe.display()))?;
    Ok(())
}

fn run_sweep(config: &Config, base: &Path, dir: &Path, options: &RunOptions) -> Result<Outcome> {
    let lengths = if config.sweep.box_lengths.is_empty() {
        vec![config.cell.length]
    } else {
        config.sweep.box_lengths.clone()
    };
    let rates = if config.sweep.strain_rates_tcol.is_empty() {
        vec![config.shear.strain_rate_tcol]
    } else {
        config.sweep.strain_rates_tcol.clone()
    };
    println!(
        "sweep: {} box size(s) x {} strain rate(s) into {}",
        lengths.len(),
        rates.len(),
        dir.display()
    );
    let mut runs = Vec::new();
    for &l in &lengths {
        let mut prepared_config = config.clone();
        prepared_config.sweep = Default::default();
        prepared_config.cell.length = l;
        let from = if config.preparation.from.is_empty() {
            let prep_dir = dir.join(format!("prepared-L{l}"));
            let path = prep_dir.join("prepared.dem");
            if !path.exists() {
                println!("sweep: preparing L = {l} in {}", prep_dir.display());
                let text = prepared_config.to_toml_string()?;
                if prepare_into(&prepared_config, &text, &prep_dir, options.stop_after)?.is_none() {
                    println!("continue with: dem resume {}", dir.display());
                    return Ok(Outcome::Stopped);
                }
            }
            absolute(&path)?
        } else {
            absolute(&base.join(&config.preparation.from))?
        };
        for &rate in &rates {
            let mut sub = prepared_config.clone();
            sub.shear.strain_rate_tcol = rate;
            sub.preparation.from = from.display().to_string();
            let text = sub
                .to_toml_string()
                .context("cannot write the sweep point's study")?;
            let sub_dir = dir.join(format!("L{l}-rate{rate:e}"));
            if RunInfo::load(&sub_dir).is_some_and(|i| i.status == "finished") {
                println!("sweep: {} finished before, skipped", sub_dir.display());
            } else {
                println!(
                    "sweep: run L = {l}, gamma_dot t_col = {rate:e} in {}",
                    sub_dir.display()
                );
                if run_study(&text, base, &sub_dir, options)? == Outcome::Stopped {
                    return Ok(Outcome::Stopped);
                }
            }
            runs.push((l, rate, sub_dir));
        }
    }
    post::gather_sweep(config, dir, &runs)?;
    Ok(Outcome::Finished)
}

fn absolute(path: &Path) -> Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("cannot resolve {}", path.display()))
}

/// Prepares the configured system into `dir` (`prepared.dem`, `prepared.data`,
/// `prepare.json`, `prepare.txt`), continuing from the preparation's checkpoints in
/// `dir` when there are any; `None` when it stopped (Ctrl-C, `stop_after` steps) with
/// a checkpoint. Fails when equilibrium was not reached (the state is then kept as
/// `prepared-unconverged.dem`). The preparation's checkpoints are removed once the
/// prepared state is written.
pub fn prepare_into(
    config: &Config,
    text: &str,
    dir: &Path,
    stop_after: Option<u64>,
) -> Result<Option<prep::PreparationReport>> {
    preflight_output_dir(dir)?;
    let (sim, outcome, wall) = match prep::run_protocol(config, text, Some(dir), stop_after) {
        Ok(prep::ProtocolEnd::Done(sim, outcome, wall)) => (sim, outcome, wall),
        Ok(prep::ProtocolEnd::Stopped) => return Ok(None),
        Err(e) => {
            return Err(match e.downcast::<BlowUp>() {
                Ok(b) => b.write_into(dir).into(),
                Err(e) => e,
            });
        }
    };
    let report = prep::report(config, &sim, &outcome, wall)?;
    prep::save(dir, text, &sim, Some(&report))?;
    print!("{}", report.text());
    let checkpoints = prep::checkpoint_dir(dir);
    if checkpoints.exists() {
        std::fs::remove_dir_all(&checkpoints)
            .with_context(|| format!("cannot remove {}", checkpoints.display()))?;
    }
    if !outcome.converged {
        let from = dir.join("prepared.dem");
        let to = dir.join("prepared-unconverged.dem");
        std::fs::rename(&from, &to).with_context(|| format!("cannot rename {}", from.display()))?;
        bail!(
            "preparation did not reach equilibrium within preparation.max_steps = {} ({}); the state is in {}; raise preparation.max_steps or loosen preparation.max_force_ratio / kinetic_energy_per_grain",
            config.preparation.max_steps,
            report.criterion,
            to.display()
        );
    }
    Ok(Some(report))
}

/// The series files of a run, truncated to a checkpoint's step on resume.
const SERIES: [&str; 4] = ["thermo.csv", "mixing.csv", "profiles.csv", "relax.csv"];

fn run_single(
    config: &Config,
    text: &str,
    base: &Path,
    dir: &Path,
    options: &RunOptions,
) -> Result<Outcome> {
    let rd = RunDir {
        root: dir.to_path_buf(),
    };
    if RunInfo::load(dir).is_some_and(|i| i.status == "finished") {
        println!(
            "{}: this run finished before; re-doing its analysis only",
            dir.display()
        );
        post::finish(config, dir)?;
        return Ok(Outcome::Finished);
    }
    let store = CheckpointStore::new(rd.checkpoints(), config.output.keep_checkpoints as usize)?;
    let resumed = match store.load_newest::<_, _>() {
        Ok(loaded) => {
            for (path, why) in &loaded.skipped {
                println!(
                    "warning: skipped checkpoint {} ({why}); falling back to an older one",
                    path.display()
                );
            }
            println!(
                "resuming from {} (stage {}, step {}, strain {:.4})",
                loaded.path.display(),
                loaded.checkpoint.state.stage,
                loaded.checkpoint.state.step,
                loaded.checkpoint.state.strain
            );
            Some(loaded.checkpoint)
        }
        Err(CheckpointError::NoneValid { skipped, .. }) => {
            for (path, why) in &skipped {
                println!("warning: checkpoint {} unusable: {why}", path.display());
            }
            if !skipped.is_empty() {
                println!(
                    "warning: no usable checkpoint; the shear starts over from the prepared state"
                );
            }
            None
        }
        Err(e) => return Err(e.into()),
    };
    let (sim, strain_at_stop) = match resumed {
        Some(ckpt) => {
            for name in SERIES {
                truncate_series(&rd.path(name), Some(ckpt.state.step))?;
            }
            prune_pvd(&rd.dumps().join("grains.pvd"), ckpt.state.time)?;
            let strain = ckpt.state.strain;
            (assemble::engine_from_checkpoint(config, &ckpt)?, strain)
        }
        None => {
            for name in SERIES {
                truncate_series(&rd.path(name), None)?;
            }
            let _ = std::fs::remove_file(rd.dumps().join("grains.pvd"));
            let prepared = rd.path("prepared.dem");
            if !prepared.exists() {
                if options.resuming && !prep::has_checkpoints(dir) {
                    println!(
                        "note: {} holds no checkpoint and no prepared state: the preparation starts from the beginning",
                        dir.display()
                    );
                }
                if config.preparation.from.is_empty() {
                    if prepare_into(config, text, dir, options.stop_after)?.is_none() {
                        let mut info = RunInfo::load(dir).unwrap_or_default();
                        info.status = "stopped".into();
                        info.stage = "preparation".into();
                        info.save(dir)?;
                        println!("continue with: dem resume {}", dir.display());
                        return Ok(Outcome::Stopped);
                    }
                } else {
                    let from = base.join(&config.preparation.from);
                    println!("preparation: starting from {}", from.display());
                    let ckpt = prep::load_state(&from)?;
                    let sim = prep::engine_for(config, &ckpt)?;
                    prep::save(dir, text, &sim, None)?;
                }
            }
            let ckpt: EngineCheckpoint = dem_io::checkpoint::read_file(&prepared)
                .with_context(|| format!("cannot read {}", prepared.display()))?;
            let mut sim = assemble::engine_from_checkpoint(config, &ckpt)?;
            sim.set_clock(0, 0.0);
            (sim, 0.0)
        }
    };
    let relax_only = options.relax_only || RunInfo::load(dir).is_some_and(|i| i.relax_only);
    let mut shear = Stage::new(config, text, &rd, sim, store, options, relax_only)?;
    shear.strain_at_stop = strain_at_stop;
    let outcome = shear.run()?;
    if outcome == Outcome::Finished {
        post::finish(config, dir)?;
    }
    Ok(outcome)
}

/// The shear and relaxation stages of one run, on one engine.
struct Stage<'a> {
    config: &'a Config,
    text: &'a str,
    rd: &'a RunDir,
    sim: Engine,
    store: CheckpointStore,
    options: &'a RunOptions,
    reorderer: Reorderer,
    info: RunInfo,
    shear_steps: u64,
    relax_steps: u64,
    sample_every: u64,
    strain_rate: f64,
    /// Strain at the end of the shear (the relaxation's strain).
    strain_at_stop: f64,
    last_checkpoint: Instant,
    last_checkpoint_step: u64,
}

impl<'a> Stage<'a> {
    fn new(
        config: &'a Config,
        text: &'a str,
        rd: &'a RunDir,
        mut sim: Engine,
        store: CheckpointStore,
        options: &'a RunOptions,
        relax_only: bool,
    ) -> Result<Self> {
        let height = sim.domain().lengths().z;
        if (height - config.cell.length).abs() > 1e-9 * height {
            println!(
                "note: the state's box height {height} differs from box.length = {}; v_aff = gamma_dot x {height}",
                config.cell.length
            );
        }
        let strain_rate = config.strain_rate();
        let shear_steps = if relax_only {
            0
        } else {
            config.steps_for_strain(config.shear.strain)
        };
        let relax_steps = if config.shear.relax || relax_only {
            config.shear.relax_steps
        } else {
            0
        };
        // the sampling asks for contacts every sample_every steps: they are evaluated
        // again then (to round-off) instead of keeping every pair's force
        sim.set_keep_pair_forces(false);
        let reorderer = Reorderer::new(config.engine.settings.reorder_every, &sim);
        let sim_step = sim.step_count();
        let mut info = RunInfo::load(&rd.root).unwrap_or_default();
        info.grains = sim.grains().len();
        info.box_length = height;
        info.strain_rate_tcol = config.shear.strain_rate_tcol;
        info.t_col = config.t_col();
        info.wall_speed = strain_rate * height;
        info.strain = if relax_only { 0.0 } else { config.shear.strain };
        info.relax_only = relax_only;
        info.shear_steps = shear_steps;
        info.relax_steps = relax_steps;
        info.time_step = config.engine.settings.time_step;
        info.sample_every = sample_every(config);
        info.threads = rayon::current_num_threads();
        info.status = "running".into();
        info.describe_scale();
        info.save(&rd.root)?;
        println!("{}", info.scale);
        Ok(Self {
            config,
            text,
            rd,
            sim,
            store,
            options,
            reorderer,
            sample_every: info.sample_every,
            info,
            shear_steps,
            relax_steps,
            strain_rate,
            strain_at_stop: 0.0,
            last_checkpoint: Instant::now(),
            last_checkpoint_step: sim_step,
        })
    }

    fn strain(&self) -> f64 {
        if self.sim.step_count() <= self.shear_steps {
            self.strain_rate * self.sim.time()
        } else {
            self.strain_at_stop
        }
    }

    fn stage_name(&self) -> &'static str {
        if self.sim.step_count() < self.shear_steps
            || (self.sim.step_count() == self.shear_steps && self.wall_moving())
        {
            "shear"
        } else {
            "relax"
        }
    }

    fn wall_moving(&self) -> bool {
        self.sim
            .domain()
            .wall(WallSide::Top)
            .is_some_and(|w| w.velocity.x != 0.0)
    }

    fn run(&mut self) -> Result<Outcome> {
        let n = self.sim.grains().len();
        // the shear
        if self.sim.step_count() < self.shear_steps {
            let v_aff = self.strain_rate * self.sim.domain().lengths().z;
            self.sim
                .set_wall_velocity(WallSide::Top, Vec3::new(v_aff, 0.0, 0.0));
            let mut writers = Writers::open(self.config, self.rd, false)?;
            if self.sim.step_count() == 0 {
                self.sample(&mut writers, false)?;
                self.dump()?;
            }
            let mut progress = Progress::new("shear", self.sim.step_count(), self.shear_steps, n);
            let start_step = self.sim.step_count();
            while self.sim.step_count() < self.shear_steps {
                if self.advance(&mut writers, false, self.shear_steps)? {
                    self.record_speed(&progress, start_step);
                    return self.stop();
                }
                if self.sim.step_count() % PROGRESS_EVERY == 0 {
                    progress.update(
                        self.sim.step_count(),
                        &format!("gamma = {:.4}", self.strain()),
                    );
                }
            }
            progress.finish(
                self.sim.step_count(),
                &format!("gamma = {:.4}", self.strain()),
            );
            self.record_speed(&progress, start_step);
            self.strain_at_stop = self.strain();
            self.reorderer.now(&mut self.sim)?;
            self.checkpoint()?;
        } else if self.stage_name() == "shear" {
            self.strain_at_stop = self.strain();
        }
        // the relaxation: wall stopped, P(t) recorded
        let end = self.shear_steps + self.relax_steps;
        if self.relax_steps > 0 && self.sim.step_count() < end {
            self.sim.set_wall_velocity(WallSide::Top, Vec3::zeros());
            let mut writers = Writers::open(self.config, self.rd, true)?;
            let every = self.sample_every.min((self.relax_steps / 100).max(1));
            let mut progress = Progress::new("relax", self.sim.step_count(), end, n);
            let start_step = self.sim.step_count();
            while self.sim.step_count() < end {
                let stop = self.advance_relax(&mut writers, every, end)?;
                if stop {
                    self.record_speed(&progress, start_step);
                    return self.stop();
                }
                if self.sim.step_count() % PROGRESS_EVERY == 0 {
                    progress.update(self.sim.step_count(), "wall stopped");
                }
            }
            progress.finish(self.sim.step_count(), "wall stopped");
            self.record_speed(&progress, start_step);
            self.reorderer.now(&mut self.sim)?;
            self.checkpoint()?;
        }
        self.info.status = "finished".into();
        self.info.step = self.sim.step_count();
        self.info.save(&self.rd.root)?;
        dem_io::plot::snapshot_figure(
            self.sim.grains(),
            self.sim.domain(),
            &self.rd.root.join("plots").join("snapshot.png"),
            &format!(
                "step {}, gamma = {:.3}",
                self.sim.step_count(),
                self.strain()
            ),
        )?;
        Ok(Outcome::Finished)
    }

    fn record_speed(&mut self, progress: &Progress, start_step: u64) {
        let steps = self.sim.step_count().saturating_sub(start_step);
        let t = progress.elapsed();
        if steps > 0 && t > 0.0 {
            self.info.steps_per_second = Some(steps as f64 / t);
            self.info.grain_steps_per_second =
                Some(progress.grain_steps_per_second(self.sim.step_count()));
            self.info.describe_scale();
        }
    }

    /// The next step after the current one where the loop acts: samples (every
    /// `sample_every` steps counted from `origin`), dumps, syncs, reports progress
    /// (every [`PROGRESS_EVERY`] steps) or ends (`end`). The engine runs the steps up
    /// to it in one call.
    fn next_event(&self, origin: u64, sample_every: u64, end: u64) -> u64 {
        let k = self.sim.step_count();
        let after = |first: u64, every: u64| match every {
            0 => u64::MAX,
            m => first + ((k.saturating_sub(first)) / m + 1) * m,
        };
        [
            end,
            after(origin, sample_every),
            after(0, self.config.output.dump_interval),
            after(0, sync_every(self.config)),
            after(0, PROGRESS_EVERY),
        ]
        .into_iter()
        .min()
        .unwrap_or(end)
        .max(k + 1)
    }

    /// The shear's steps up to the next event with its sampling, dumps and checkpoints;
    /// true to stop.
    fn advance(&mut self, writers: &mut Writers, relax: bool, end: u64) -> Result<bool> {
        let target = self.next_event(0, self.sample_every, end);
        self.step_engine(target)?;
        let k = self.sim.step_count();
        if k % self.sample_every == 0 || k == end {
            self.sample(writers, relax)?;
        }
        self.after_step_io(k)
    }

    /// The relaxation's steps up to the next event (samples every `every` steps),
    /// as [`advance`](Self::advance).
    fn advance_relax(&mut self, writers: &mut Writers, every: u64, end: u64) -> Result<bool> {
        let target = self.next_event(self.shear_steps, every, end);
        self.step_engine(target)?;
        let k = self.sim.step_count();
        if (k - self.shear_steps) % every == 0 || k == end {
            self.sample(writers, true)?;
        }
        self.after_step_io(k)
    }

    /// Engine steps up to step `target`, or fewer when a rebuild makes a re-ordering
    /// due (which follows); a blow-up becomes its report (written to the run folder,
    /// the run marked `blew-up`; no checkpoint is written, none deleted).
    fn step_engine(&mut self, target: u64) -> Result<()> {
        let steps = target.saturating_sub(self.sim.step_count());
        let start = self.sim.step_count();
        let result = self.sim.run_until_rebuilds(steps, self.reorderer.due_at());
        count_steps(self.sim.step_count() - start);
        let e = match result {
            Ok(_) => return self.reorderer.after_step(&mut self.sim),
            Err(e) => e,
        };
        let last_good = match self.store.list() {
            Ok(list) if !list.is_empty() => format!(
                "{} (step {}), kept; `dem resume {}` would continue from it with the same study (and blow up again)",
                list[0].1.display(),
                list[0].0,
                self.rd.root.display()
            ),
            _ => format!(
                "{} (the state the shear started from; no checkpoint of this stage was written yet)",
                self.rd.path("prepared.dem").display()
            ),
        };
        let stage = self.stage_name();
        let Some(blow_up) = BlowUp::from_error(
            &e,
            self.config,
            &self.sim,
            stage,
            self.config.engine.settings.time_step,
            &last_good,
        ) else {
            return Err(anyhow::Error::new(e).context("the engine failed"));
        };
        self.info.status = "blew-up".into();
        self.info.step = self.sim.step_count();
        self.info.save(&self.rd.root)?;
        Err(blow_up.write_into(&self.rd.root).into())
    }

    /// Dumps when due; at sync steps re-orders, then stops or checkpoints when due.
    fn after_step_io(&mut self, k: u64) -> Result<bool> {
        let out = &self.config.output;
        if out.dump_interval > 0 && k % out.dump_interval == 0 {
            self.dump()?;
        }
        if k % sync_every(self.config) != 0 {
            return Ok(false);
        }
        self.reorderer.now(&mut self.sim)?;
        let out = &self.config.output;
        let by_steps = out.checkpoint_interval_steps > 0
            && k >= self.last_checkpoint_step + out.checkpoint_interval_steps;
        let by_time = out.checkpoint_interval_minutes > 0.0
            && self.last_checkpoint.elapsed().as_secs_f64()
                >= 60.0 * out.checkpoint_interval_minutes;
        let stop = crate::signal::interrupted()
            || self
                .options
                .stop_after
                .is_some_and(|n| steps_this_process() >= n);
        if stop {
            return Ok(true);
        }
        if by_steps || by_time {
            self.checkpoint()?;
        }
        Ok(false)
    }

    fn sample(&mut self, writers: &mut Writers, relax: bool) -> Result<()> {
        let strain = self.strain();
        let sampling = &self.config.sampling;
        let thermo_settings = ThermoSettings {
            normal_stiffness: self.config.material.kn,
            layers: sampling.temperature_layers as usize,
        };
        let cube = CubeSettings {
            side: sampling.cube,
            weighting: weighting(self.config),
            with_coordination: true,
        };
        let layers = sampling.profile_layers as usize;
        let moving = self.wall_moving();
        let (thermo, planes, profile) = self.sim.with_snapshot(|s| {
            let thermo = ThermoRow::measure(s, &thermo_settings, strain);
            let planes = if relax {
                Ok(Vec::new())
            } else {
                plane_averages(s, &cube)
            };
            let profile = if moving && !relax {
                VelocityProfile { layers }.measure(s).map(Some)
            } else {
                Ok(None)
            };
            (thermo, planes, profile)
        });
        let thermo = thermo.context("cannot measure the thermo row")?;
        if relax {
            writers.thermo.write(&thermo)?;
            return Ok(());
        }
        writers.thermo.write(&thermo)?;
        let step = self.sim.step_count();
        for row in MixingRow::from_planes(
            step,
            strain,
            &planes.context("cannot measure the mixing cubes")?,
        ) {
            writers.mixing.as_mut().map(|w| w.write(&row)).transpose()?;
        }
        if let (Some(rows), Some(w)) = (
            profile.context("cannot measure the velocity profile")?,
            writers.profiles.as_mut(),
        ) {
            for r in rows {
                w.write(&post::ProfileSample {
                    step,
                    strain,
                    z_over_l: r.z_over_l,
                    vx_over_vaff: r.vx_over_vaff,
                    samples: r.samples,
                })?;
            }
        }
        Ok(())
    }

    fn dump(&self) -> Result<()> {
        let formats = &self.config.output.dump_format;
        if formats.is_empty() || self.config.output.dump_interval == 0 {
            return Ok(());
        }
        let dir = self.rd.dumps();
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let k = self.sim.step_count();
        if formats.contains(&DumpFormat::Lammps) {
            let path = dir.join(format!("dump.{k:012}.lammpstrj"));
            DumpWriter::create(&path)?
                .with_torque(true)
                .write_frame(k, self.sim.time(), self.sim.grains(), self.sim.domain())
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        if formats.contains(&DumpFormat::Vtu) {
            let name = format!("grains.{k:012}.vtu");
            vtu::write_vtu_file(dir.join(&name), self.sim.grains())?;
            let mut pvd = PvdWriter::resume(dir.join("grains.pvd"))?;
            pvd.add(self.sim.time(), name)?;
        }
        Ok(())
    }

    /// Writes a checkpoint of the current state (called at sync steps and stage ends,
    /// right after the re-ordering there).
    fn checkpoint(&mut self) -> Result<PathBuf> {
        let stage = self.stage_name();
        let ckpt = EngineCheckpoint::capture(
            &self.sim,
            self.strain(),
            Vec::new(),
            self.text.to_string(),
            stage,
        );
        let path = self
            .store
            .save(&ckpt)
            .context("cannot write a checkpoint")?;
        self.last_checkpoint = Instant::now();
        self.last_checkpoint_step = self.sim.step_count();
        self.info.stage = stage.to_string();
        self.info.step = self.sim.step_count();
        self.info.save(&self.rd.root)?;
        Ok(path)
    }

    fn stop(&mut self) -> Result<Outcome> {
        let path = self.checkpoint()?;
        self.info.status = "stopped".into();
        self.info.save(&self.rd.root)?;
        println!(
            "stopped at step {} (stage {}, gamma = {:.4}); checkpoint {}\ncontinue with: dem resume {}",
            self.sim.step_count(),
            self.stage_name(),
            self.strain(),
            path.display(),
            self.rd.root.display()
        );
        Ok(Outcome::Stopped)
    }
}

/// The analysis crate's weighting for the configured one.
pub fn weighting(config: &Config) -> dem_analysis::Weighting {
    match config.sampling.weighting {
        dem_io::config::Weighting::Mass => dem_analysis::Weighting::Mass,
        dem_io::config::Weighting::Number => dem_analysis::Weighting::Number,
    }
}

/// The open series files of a stage.
struct Writers {
    thermo: SeriesWriter<File>,
    mixing: Option<SeriesWriter<File>>,
    profiles: Option<SeriesWriter<File>>,
}

impl Writers {
    fn open(config: &Config, rd: &RunDir, relax: bool) -> Result<Self> {
        let w = weighting(config).name();
        let t_col = config.t_col();
        let thermo_preamble = [
            "dem thermo series: pressures and stresses over k_n (dimensionless), time in units m = d = 1".to_string(),
            format!("t_col = {t_col:e}; strain gamma = v_aff t / L counted from the shear start"),
            "sxz_kn is sigma_xz/k_n with SPEC's sign (negative under shear); the shear stress is tau = -sigma_xz".to_string(),
            format!("temperature with the streaming profile of {} z-layers removed; mixing weighting: {w}", config.sampling.temperature_layers),
        ];
        let refs: Vec<&str> = thermo_preamble.iter().map(String::as_str).collect();
        if relax {
            let thermo = SeriesWriter::append(rd.path("relax.csv"), &{
                let mut r = refs.clone();
                r.insert(
                    0,
                    "relaxation after the shear: top wall stopped, P(t) ~ exp(-t/tau_r)",
                );
                r
            })?;
            return Ok(Self {
                thermo,
                mixing: None,
                profiles: None,
            });
        }
        let thermo = SeriesWriter::append(rd.path("thermo.csv"), &refs)?;
        let mixing_preamble = [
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
        let refs: Vec<&str> = mixing_preamble.iter().map(String::as_str).collect();
        let mixing = SeriesWriter::append(rd.path("mixing.csv"), &refs)?;
        let profiles = SeriesWriter::append(
            rd.path("profiles.csv"),
            &["dem velocity profiles, one per sample: v_x / v_aff in equal z-layers against z / L"],
        )?;
        Ok(Self {
            thermo,
            mixing: Some(mixing),
            profiles: Some(profiles),
        })
    }
}

/// Keeps the comment lines, the header and the rows whose first column (the step) is
/// at most `step` (`None`: removes the file).
pub fn truncate_series(path: &Path, step: Option<u64>) -> Result<()> {
    let Some(step) = step else {
        if path.exists() {
            std::fs::remove_file(path)
                .with_context(|| format!("cannot remove {}", path.display()))?;
        }
        return Ok(());
    };
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(());
    };
    let mut out = String::with_capacity(text.len());
    let mut header: Option<usize> = None;
    // a last line without its newline was cut by a crash: dropped
    let complete = match text.rfind('\n') {
        Some(k) => &text[..=k],
        None => "",
    };
    for line in complete.lines() {
        let keep = if line.starts_with('#') {
            true
        } else if let Some(columns) = header {
            line.split(',').count() == columns
                && line
                    .split(',')
                    .next()
                    .and_then(|s| s.trim().parse::<u64>().ok())
                    .is_some_and(|s| s <= step)
        } else {
            header = Some(line.split(',').count());
            true
        };
        if keep {
            out.push_str(line);
            out.push('\n');
        }
    }
    if header.is_none() {
        // only the preamble (a crash before the first row): start the file afresh, so
        // that the writer puts preamble and header back
        return std::fs::remove_file(path)
            .with_context(|| format!("cannot remove {}", path.display()));
    }
    dem_io::atomic::write_atomically(path, out.as_bytes())
        .with_context(|| format!("cannot rewrite {}", path.display()))
}

fn prune_pvd(path: &Path, time: f64) -> Result<()> {
    if !path.exists() {
        return Ok(());
    }
    let entries = vtu::read_pvd(path)?;
    // built beside and renamed over: a process killed here leaves the old list or the
    // pruned one, never a partial one
    let tmp = path.with_file_name(".grains.pvd.prune.tmp");
    let _ = std::fs::remove_file(&tmp);
    let mut pvd = PvdWriter::new(&tmp);
    let mut any = false;
    for (t, file) in entries.into_iter().filter(|(t, _)| *t <= time) {
        pvd.add(t, file)?;
        any = true;
    }
    if any {
        std::fs::rename(&tmp, path)
            .with_context(|| format!("cannot replace {}", path.display()))?;
    } else {
        std::fs::remove_file(path).with_context(|| format!("cannot remove {}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::truncate_series;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("dem-cli-unit-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn truncation_drops_rows_after_the_step_and_a_line_cut_by_a_crash() {
        let dir = scratch("truncate");
        let path = dir.join("thermo.csv");
        // the last line "2" was cut while "2500,..." was written: a valid-looking step
        std::fs::write(&path, "# c\nstep,x\n0,1.0\n1000,2.0\n2000,3.0\n2").unwrap();
        truncate_series(&path, Some(1000)).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "# c\nstep,x\n0,1.0\n1000,2.0\n"
        );
        // a ragged row is dropped too
        std::fs::write(&path, "# c\nstep,x\n0,1.0\n5,\n7\n").unwrap();
        truncate_series(&path, Some(1000)).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "# c\nstep,x\n0,1.0\n5,\n"
        );
        // preamble only (killed before the first row): removed, so it is written again
        std::fs::write(&path, "# c\n# d\n").unwrap();
        truncate_series(&path, Some(1000)).unwrap();
        assert!(!path.exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
