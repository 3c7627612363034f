//! # dem-study
//!
//! The shear study of SPEC as a library, generic over the pair law, the wall law, the
//! neighbor finder, the integrator and a step hook: a TOML study (dem-io's [`Config`]) and a run folder in, the
//! whole protocol out.
//!
//! ```no_run
//! use dem_contact::{HertzMindlin, HertzWall};
//! use dem_io::config::Config;
//! use dem_neighbor::HierarchicalGrid;
//! use dem_study::{Outcome, RunOptions, Scales};
//!
//! // the paper's study on a small box, sheared briefly
//! let config = Config::from_toml_str("[box]\nlength = 12.0\n[shear]\nstrain = 0.05\n")?;
//! let scales = Scales::of_config(&config);
//! println!("v_aff = {:.4e}, {} steps", scales.wall_speed, scales.steps_for_strain(0.05));
//! let outcome = dem_study::run(
//!     &config,
//!     HertzMindlin::paper(),
//!     HertzWall::paper(),
//!     HierarchicalGrid::new,
//!     "runs/small".as_ref(),
//!     &RunOptions::default(),
//! )?;
//! assert_eq!(outcome, Outcome::Finished);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! What one call does ([`Study::run`], or [`run`] with a [`Config`]):
//! - [`prepare`]: places the powder (unmixed slabs or mixed), shrinks the box along x
//!   with damped dynamics and relaxes it (FIRE or damped) to mechanical equilibrium,
//!   with checkpoints and its report (φ, `P/k_n`, coordination, `max δ/R*`);
//! - [`stage`]: the shear at `γ̇ t_col` up to the study's strain, then the
//!   relaxation with the top wall stopped;
//! - [`output`]: thermo, mixing and profile series and dump / VTU frames, each
//!   registered with its own [`Schedule`]; checkpoints at sync steps;
//! - exact resume: running again into the folder continues from the newest good
//!   checkpoint, bitwise as if never stopped, with the checkpoint's time step;
//! - [`sweep`]: a `[sweep]` table runs each point into its own folder;
//! - [`summary`]: the steady state, the relaxation fit and the folder's README;
//!   [`figures`]: the figure catalogue;
//! - [`scales`]: one [`Scales`] value (`t_col`, `v_aff` from the wall gap, steps for a
//!   strain, the time-step bound) every part reads;
//! - [`blowup`]: the report of a step that blew up.
//!
//! [`Study::new`] runs velocity Verlet with no hook; [`Study::with_integrator`] gives
//! the study another [`dem_core::Integrator`], [`Study::with_hook`] a
//! [`dem_core::StepHook`] acting between the steps of the shear and relaxation (a
//! thermostat, say: `dem-cli/examples/langevin.rs`). The engines re-order their grains
//! between steps ([`follow_reorder_schedule`]), and every sync step ([`sync_every`])
//! re-orders them ([`sync_lists`]) as an engine restored from a checkpoint has them.
//!
//! A caller (the `dem` command line) picks the concrete laws and finder, shows
//! progress ([`Monitor`]) and raises the interrupt flag ([`RunOptions::interrupt`]).
//! The library prints its notes (resuming from, continuing in, the scale statement) on
//! standard output.

pub mod blowup;
mod control;
mod engine;
mod error;
pub mod figures;
pub mod output;
pub mod prepare;
mod ranks;
pub mod resources;
mod rundir;
pub mod scales;
pub mod stage;
pub mod steady_fields;
mod study;
pub mod summary;
pub mod sweep;

pub use blowup::{BlowUp, EXIT_BLOW_UP};
pub use control::{Monitor, PROGRESS_EVERY, Progress, RunOptions};
pub use engine::{
    Engine, EngineCheckpoint, Study, check_imported, check_state_file, follow_reorder_schedule,
    load_state, overlap_speed, sync_every, sync_lists, top_wall_drive,
};
pub use error::{Result, StudyError};
pub use output::{Output, Sample, Schedule};
pub use prepare::PreparationReport;
pub use ranks::RankLink;
pub use resources::check_memory;
pub use rundir::{LOCK_FILE, RunDir, RunDirLock, RunInfo};
pub use scales::Scales;
pub use study::{Outcome, parse, parse_warning_if, preparation_checkpoints};

use dem_core::{NeighborFinder, PairLaw, WallLaw};
use dem_io::config::Config;
use std::path::Path;

/// Runs the study `config` with these laws and finder into `dir`: preparation, shear,
/// relaxation, outputs, checkpoints, summary and figures. Called again on the same
/// folder with the same study, it continues from the newest checkpoint, bitwise as if
/// never stopped ([`RunOptions::stop_after`] stops with a checkpoint).
pub fn run<P, W, N>(
    config: &Config,
    pair: P,
    wall: W,
    finder: impl Fn() -> N + Send + Sync + 'static,
    dir: &Path,
    options: &RunOptions<'_>,
) -> Result<Outcome>
where
    P: PairLaw + Clone,
    W: WallLaw + Clone,
    N: NeighborFinder,
{
    let text = config
        .to_toml_string()
        .map_err(|e| StudyError::Failed(format!("cannot write the study as TOML: {e}")))?;
    Study::new(pair, wall, finder).run(&text, Path::new("."), dir, options)
}

/// Re-draws the figures of a run folder (or a sweep folder) from its CSV files, and
/// redoes a run's summary.
pub fn redraw(dir: &Path) -> Result<()> {
    Ok(redraw_inner(dir)?)
}

fn redraw_inner(dir: &Path) -> anyhow::Result<()> {
    use anyhow::Context;
    let study = dir.join("study.toml");
    let text = std::fs::read_to_string(&study)
        .with_context(|| format!("{} is not a run folder (no study.toml)", dir.display()))?;
    let config = parse(&text, &study.display().to_string(), true)?;
    if dir.join("steady.csv").exists() {
        let rows: Vec<sweep::SteadyRow> = rundir::read_csv(&dir.join("steady.csv"))?;
        let fits: sweep::SweepSummary = serde_json::from_str(
            &std::fs::read_to_string(dir.join("summary.json"))
                .context("cannot read the sweep's summary.json")?,
        )?;
        sweep::rate_figure(&dir.join("plots").join("rate_dependence.png"), &rows, &fits)?;
    } else {
        let _ = std::fs::remove_file(dir.join("plots").join("snapshot.png"));
        summary::finish(&config, dir)?;
    }
    Ok(())
}
