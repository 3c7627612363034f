//! # dem — the command line of the `dem` workspace
//!
//! A TOML study file in, a folder of results out: the Discrete Element Method
//! simulation of a polydisperse powder sheared between two frictional walls (the top
//! one moving), as in the paper SPEC.md reproduces. The binary is thin: it parses
//! arguments, chooses the concrete laws and neighbor finder (`dem-contact`,
//! `dem-neighbor`), shows progress and handles Ctrl-C, SIGTERM and SIGHUP; the protocol (stages, outputs,
//! checkpoints, resume, sweeps, summary, figures) is `dem-study`'s.
//!
//! Units everywhere: mass m = mass of the smallest grain, length d = its diameter,
//! time in the units where m = 1 and d = 1 (`t_col = sqrt(m/(d k_n)) ≈ 2.4254e-4`);
//! pressures and stresses as `P/k_n`; strain rates as `γ̇ t_col`.
//!
//! `dem run` with no argument runs the embedded default study (`default_study.toml`):
//! the paper's 13147 grains, unmixed, at `γ̇ t_col = 2.4e-3`, for a strain sized to
//! take about ten minutes on 2 cores.

mod assemble;
mod bench;
mod commands;
mod input;
mod progress;
mod ranks;
mod signal;

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;

/// The embedded default study.
pub const DEFAULT_STUDY: &str = include_str!("default_study.toml");

const UNITS: &str = "Units: lengths in d (diameter of the smallest grain), masses in m (its mass), \
time in units where m = 1 and d = 1 (t_col = sqrt(m/(d k_n)) ~ 2.4254e-4), \
pressures and stresses as P/k_n, strain rates as gamma_dot t_col.";

const EXIT_CODES: &str =
    "Units: lengths in d (diameter of the smallest grain), masses in m (its mass), \
time in units where m = 1 and d = 1 (t_col = sqrt(m/(d k_n)) ~ 2.4254e-4), \
pressures and stresses as P/k_n, strain rates as gamma_dot t_col.

Exit status: 0 done (or stopped by --stop-after with a checkpoint); 1 an error (bad \
study file, unusable output folder, I/O; the message names the key or path); 2 bad \
command-line arguments; 3 the run blew up (a value turned non-finite, a grain went \
through a wall, or an overlap exceeded engine.max_overlap_ratio): the report is printed and written to \
DIR/blowup.txt, the last good checkpoint is kept and none of the broken state is \
written; 130 interrupted by Ctrl-C, SIGTERM or SIGHUP (batch schedulers such as Slurm \
and PBS send SIGTERM before a kill): a checkpoint was written and `dem resume DIR` \
continues bitwise (a second interrupt quits at once, without a checkpoint, also with \
130). A run folder is locked (DIR/.lock) by the process writing into it: a second \
process into the same folder is refused with an error naming the holder's pid (status \
1).";

/// Discrete Element Method simulations of a polydisperse powder sheared between two
/// frictional walls: prepare, shear, relax, analyse and plot.
#[derive(Parser, Debug)]
#[command(name = "dem", version, about, after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// The most memory a run may take, as bytes or with a unit (`512M`, `2G`, `1.5GiB`).
    /// Default: what the machine has available. Never more than the address space the
    /// process may still map under its `ulimit -v` (RLIMIT_AS). A study estimated above
    /// it is refused before anything is allocated, with the estimate
    #[arg(long, global = true, value_parser = input::parse_bytes)]
    max_memory: Option<u64>,
}

/// Density weighting of the mixing index δΘ.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum WeightingArg {
    /// Densities by mass (the powder is specified by weight; the default).
    Mass,
    /// Densities by number of grains.
    Number,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a whole study: prepare (or load the state in preparation.from), shear at
    /// shear.strain_rate_tcol up to shear.strain, optionally relax, analyse, plot.
    ///
    /// Without STUDY it runs the embedded default: the paper's 13147-grain powder,
    /// unmixed start, gamma_dot t_col = 2.4e-3, for a strain that finishes in about ten
    /// minutes on 2 cores. A study with a `[sweep]` table runs each point into its own
    /// subfolder and gathers steady.csv and the rate-dependence figure. Running again
    /// into the same folder continues (finished runs are skipped). Ctrl-C, SIGTERM and
    /// SIGHUP write a checkpoint (at the next sync step, within 1000 steps) and exit
    /// with status 130; `dem resume DIR` continues bitwise as if never stopped.
    #[command(after_help = EXIT_CODES)]
    Run {
        /// The study file (TOML; `dem config default` prints every key). Default: the
        /// embedded default study.
        study: Option<PathBuf>,
        /// Output folder. Default: output.dir if the study sets it, else `runs/<study
        /// name>` (`runs/default` for the embedded study).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: engine.threads; 0 = all cores). More than the cores
        /// available are capped at them, with a warning, unless --oversubscribe; more
        /// than 255 (the engine's limit) is an error.
        #[arg(long)]
        threads: Option<u32>,
        /// Run more threads than the cores available (--threads or engine.threads);
        /// without it the count is capped at the cores.
        #[arg(long)]
        oversubscribe: bool,
        /// Stop with a checkpoint after this many steps of this process (as Ctrl-C
        /// does), e.g. to fit a batch-queue time limit. Stops happen at the next sync
        /// step (a multiple of min(1000, output.checkpoint_interval_steps)).
        #[arg(long, value_name = "STEPS")]
        stop_after: Option<u64>,
        /// Run even when engine.time_step exceeds the stability bound (the check of
        /// the study file then only warns). For tests of the blow-up guard: a run
        /// that blows up stops with exit status 3 and DIR/blowup.txt.
        #[arg(long)]
        allow_unstable: bool,
    },
    /// Continue a stopped run: reads DIR/study.toml and the newest good checkpoint in
    /// DIR/checkpoints (falling back to older ones, saying so).
    #[command(after_help = EXIT_CODES)]
    Resume {
        /// The run folder.
        dir: PathBuf,
        /// Worker threads (default: engine.threads; 0 = all cores). More than the cores
        /// available are capped at them, with a warning, unless --oversubscribe; more
        /// than 255 (the engine's limit) is an error.
        #[arg(long)]
        threads: Option<u32>,
        /// Run more threads than the cores available (--threads or engine.threads);
        /// without it the count is capped at the cores.
        #[arg(long)]
        oversubscribe: bool,
        /// Stop again with a checkpoint after this many steps of this process, at the
        /// next sync step (a multiple of min(1000, output.checkpoint_interval_steps)).
        #[arg(long, value_name = "STEPS")]
        stop_after: Option<u64>,
        /// Run even when engine.time_step exceeds the stability bound (the check of
        /// the study file then only warns). For tests of the blow-up guard: a run
        /// that blows up stops with exit status 3 and DIR/blowup.txt.
        #[arg(long)]
        allow_unstable: bool,
        /// Continue with DIR/study.toml's engine.time_step even when the checkpoint
        /// was written with another one (without it, resume takes the time step from
        /// the checkpoint and a study asking for another is an error naming both).
        #[arg(long)]
        time_step_override: bool,
    },
    /// Prepare a packing: place the powder (unmixed slabs or mixed), shrink the box
    /// along x to L with damped dynamics, relax with FIRE to mechanical equilibrium.
    /// Writes DIR/prepared.dem (checkpoint), DIR/prepared.data (LAMMPS data file) and a
    /// report (volume fraction, P/k_n, contacts per grain, largest overlap over R*, the
    /// criterion reached, wall time) to prepare.txt and prepare.json. Checkpoints go to
    /// DIR/checkpoints/preparation (output.checkpoint_interval_*; Ctrl-C and
    /// --stop-after write one and stop); the same command run again continues from the
    /// newest, bitwise as if never stopped.
    #[command(after_help = EXIT_CODES)]
    Prepare {
        /// The study file whose `[powder]`, `[box]`, `[material]`, `[engine]` and
        /// `[preparation]` are used (default: the embedded default study).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: engine.threads; 0 = all cores). More than the cores
        /// available are capped at them, with a warning, unless --oversubscribe; more
        /// than 255 (the engine's limit) is an error.
        #[arg(long)]
        threads: Option<u32>,
        /// Run more threads than the cores available (--threads or engine.threads);
        /// without it the count is capped at the cores.
        #[arg(long)]
        oversubscribe: bool,
        /// Stop with a checkpoint (in OUT/checkpoints/preparation) after this many
        /// steps of this process, as Ctrl-C does; the same command run again
        /// continues from it. Stops happen at the next sync step (a multiple of
        /// min(1000, output.checkpoint_interval_steps)), so that the continued run is
        /// bitwise the one never stopped.
        #[arg(long, value_name = "STEPS")]
        stop_after: Option<u64>,
        /// Run even when engine.time_step exceeds the stability bound (the check of
        /// the study file then only warns). For tests of the blow-up guard: a run
        /// that blows up stops with exit status 3 and DIR/blowup.txt.
        #[arg(long)]
        allow_unstable: bool,
    },
    /// Shear a given state (checkpoint .dem or LAMMPS data .data) at the study's rate
    /// and strain, with sampling, dumps, checkpoints, analysis and plots (no
    /// relaxation). The box comes from the state, walls at its z bounds.
    #[command(after_help = EXIT_CODES)]
    Shear {
        /// The state to shear.
        #[arg(long)]
        state: PathBuf,
        /// The study file (default: the embedded default study).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Strain rate gamma_dot t_col (overrides shear.strain_rate_tcol).
        #[arg(long)]
        rate: Option<f64>,
        /// Shear strain gamma to run (overrides shear.strain).
        #[arg(long)]
        strain: Option<f64>,
        /// Worker threads (default: engine.threads; 0 = all cores). More than the cores
        /// available are capped at them, with a warning, unless --oversubscribe; more
        /// than 255 (the engine's limit) is an error.
        #[arg(long)]
        threads: Option<u32>,
        /// Run more threads than the cores available (--threads or engine.threads);
        /// without it the count is capped at the cores.
        #[arg(long)]
        oversubscribe: bool,
        /// Stop with a checkpoint after this many steps of this process, at the next
        /// sync step (a multiple of min(1000, output.checkpoint_interval_steps)).
        #[arg(long, value_name = "STEPS")]
        stop_after: Option<u64>,
        /// Run even when engine.time_step exceeds the stability bound (the check of
        /// the study file then only warns). For tests of the blow-up guard: a run
        /// that blows up stops with exit status 3 and DIR/blowup.txt.
        #[arg(long)]
        allow_unstable: bool,
    },
    /// Relax a given state (typically a shear checkpoint): the top wall stops, P(t) is
    /// recorded in relax.csv and fitted as exp(-t/tau_r); summary.json holds t_col/tau_r.
    #[command(after_help = EXIT_CODES)]
    Relax {
        /// The state to relax (checkpoint .dem, contact histories kept; or .data).
        #[arg(long)]
        state: PathBuf,
        /// The study file (default: the embedded default study).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Steps of relaxation (overrides shear.relax_steps).
        #[arg(long)]
        steps: Option<u64>,
        /// Worker threads (default: engine.threads; 0 = all cores). More than the cores
        /// available are capped at them, with a warning, unless --oversubscribe; more
        /// than 255 (the engine's limit) is an error.
        #[arg(long)]
        threads: Option<u32>,
        /// Run more threads than the cores available (--threads or engine.threads);
        /// without it the count is capped at the cores.
        #[arg(long)]
        oversubscribe: bool,
        /// Run even when engine.time_step exceeds the stability bound (the check of
        /// the study file then only warns). For tests of the blow-up guard: a run
        /// that blows up stops with exit status 3 and DIR/blowup.txt.
        #[arg(long)]
        allow_unstable: bool,
    },
    /// Mixing analysis of a LAMMPS dump (any `dump custom` column order; its last
    /// frame): per z-plane of whole cubes of side a, the mixing index <delta_theta>,
    /// the local strain rate <gamma_dot_loc> (1/time) and the coordination (null: a
    /// dump holds no contacts).
    #[command(after_help = UNITS)]
    Analyze {
        /// The dump file.
        #[arg(long)]
        dump: PathBuf,
        /// Mixing cube side a in d.
        #[arg(long, default_value_t = 27.0)]
        cube: f64,
        /// Density weighting of delta_theta.
        #[arg(long, value_enum, default_value = "mass")]
        weighting: WeightingArg,
        /// Print JSON: {"weighting", "cube", "planes": [{"plane_z", "cubes",
        /// "delta_theta", "local_strain_rate", "coordination"}]}.
        #[arg(long)]
        json: bool,
    },
    /// Re-draw the figures of a run folder (or a sweep folder) from its CSV files.
    Plot {
        /// The run folder.
        dir: PathBuf,
    },
    /// Measure the engine: K steps of shear from a state after a short warm-up. Prints
    /// as its last lines `state checksum: H` (16 hex digits over the grains' ids,
    /// positions, velocities and spins in id order: equal on every thread count),
    /// `steps/s: X`, `grain-steps/s: X`, `bytes/grain: X`.
    #[command(after_help = UNITS)]
    Bench {
        /// The state (checkpoint .dem or LAMMPS data .data; box from the file, walls at
        /// its z bounds). Default: prepare the study's system first.
        #[arg(long)]
        state: Option<PathBuf>,
        /// The study file for the model and the rate (default: the embedded default
        /// study, gamma_dot t_col = 2.4e-3).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Steps to time (at least 1).
        #[arg(long, default_value_t = 1000)]
        steps: u64,
        /// Warm-up steps before timing.
        #[arg(long, default_value_t = 200)]
        warmup: u64,
        /// Worker threads (default: engine.threads; 0 = all cores). More than the cores
        /// available are capped at them, with a warning, unless --oversubscribe; more
        /// than 255 (the engine's limit) is an error.
        #[arg(long, conflicts_with = "compare_threads")]
        threads: Option<u32>,
        /// Run more threads than the cores available (--threads, engine.threads or a
        /// count of --compare-threads); without it --threads is capped at the cores
        /// and such a compared count is an error.
        #[arg(long)]
        oversubscribe: bool,
        /// Compare thread counts, e.g. `1,2`: ROUNDS rounds, each running STEPS steps
        /// on each count in turn, one trajectory (the same on every count, bit for
        /// bit), so that a shared machine's drifts in speed fall on all counts alike.
        /// Prints each count's median steps/s and phases, the speed-ups as ratios of
        /// medians and the median of the rounds' ratios; the last lines are the last
        /// count's medians. A count of 0 means all cores.
        #[arg(long, value_delimiter = ',', num_args = 1..)]
        compare_threads: Vec<u32>,
        /// Rounds of --compare-threads.
        #[arg(long, default_value_t = 10, requires = "compare_threads")]
        rounds: u32,
        /// Write the state after the timed steps as a checkpoint (`.dem`): the whole
        /// system, gathered from every MPI rank, which `dem bench --state` continues on
        /// any number of ranks, bitwise as if never stopped.
        #[arg(long, conflicts_with = "compare_threads")]
        save_state: Option<PathBuf>,
        /// Run even when engine.time_step exceeds the stability bound (the check of
        /// the study file then only warns). For tests of the blow-up guard: a run
        /// that blows up stops with exit status 3 and DIR/blowup.txt.
        #[arg(long)]
        allow_unstable: bool,
    },
    /// Convert a state between formats, chosen by extension: .data/.lmp (LAMMPS data),
    /// .dump/.lammpstrj (LAMMPS dump, last frame), .vtu (VTK; no box), .dem (checkpoint).
    Convert {
        /// Input file.
        input: PathBuf,
        /// Output file.
        output: PathBuf,
    },
    /// The study configuration: print the commented default, or check a file.
    Config {
        #[command(subcommand)]
        action: ConfigAction,
    },
}

#[derive(Subcommand, Debug)]
enum ConfigAction {
    /// Print the default study file with a comment (unit, SPEC symbol) on every key.
    Default,
    /// Check a study file: every error names the key, line and what is allowed.
    Check {
        /// The study file.
        file: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let _mpi = match ranks::start() {
        Ok(mpi) => mpi,
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::FAILURE;
        }
    };
    match commands::dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            let blow_up = e
                .chain()
                .find_map(|c| c.downcast_ref::<dem_study::StudyError>())
                .and_then(dem_study::StudyError::blow_up);
            if let Some(b) = blow_up {
                eprintln!("{b}");
                return ExitCode::from(dem_study::EXIT_BLOW_UP);
            }
            // every rank read the same input and failed the same way: one message
            if ranks::is_root() {
                eprintln!("error: {e:#}");
            }
            ExitCode::FAILURE
        }
    }
}
