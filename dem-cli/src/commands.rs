//! One function per subcommand.

use crate::assemble::{self, start_threads};
use crate::input::read_study;
use crate::progress::Terminal;
use crate::signal::EXIT_INTERRUPTED;
use crate::{Cli, Command, ConfigAction, WeightingArg};
use anyhow::{Context, Result, bail};
use dem_analysis::{CubeSettings, Weighting, plane_averages};
use dem_core::team::MAX_THREADS;
use dem_core::{ContactList, Snapshot};
use dem_io::config::Config;
use dem_io::dump::{DumpError, DumpFrame, read_last_frame};
use dem_study::{Outcome, RunDirLock, RunOptions, Scales};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The options of a run from the command line: its stop, the blow-up guard, Ctrl-C
/// and the progress on this terminal.
fn options(
    stop_after: Option<u64>,
    allow_unstable: bool,
    max_memory: Option<u64>,
) -> RunOptions<'static> {
    RunOptions {
        stop_after,
        allow_unstable,
        max_memory,
        interrupt: Some(crate::signal::flag()),
        monitor: Some(&Terminal),
        ..RunOptions::default()
    }
}

/// The cores this process may use.
pub(crate) fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, usize::from)
}

/// The worker threads to run on: `requested` (the command line's `--threads`), else
/// `engine.threads`; 0 means all cores. More than the cores is capped at them with a
/// warning (threads sharing cores wait on each other at every step), unless
/// `oversubscribe`; more than the engine's team can hold is an error.
pub(crate) fn resolve_threads(
    requested: Option<u32>,
    config: &Config,
    oversubscribe: bool,
) -> Result<usize> {
    let (n, source) = match requested {
        Some(n) => (n, "--threads"),
        None => (config.engine.threads, "engine.threads ="),
    };
    let cores = cores();
    let n = usize::try_from(n).unwrap_or(usize::MAX);
    if n == 0 {
        return Ok(cores.min(MAX_THREADS));
    }
    if n > MAX_THREADS {
        bail!(
            "{source} {n}: at most {MAX_THREADS} threads are allowed (the engine's team limit); this machine has {cores} cores (0 means all of them)"
        );
    }
    if n > cores {
        if oversubscribe {
            eprintln!(
                "warning: {source} {n} with --oversubscribe: {n} threads on {cores} cores share them, which is usually slower than {cores}"
            );
        } else {
            eprintln!(
                "warning: {source} {n} is more than the {cores} cores available; running on {cores} threads (give --oversubscribe to run {n})"
            );
            return Ok(cores);
        }
    }
    Ok(n)
}

/// Sets up the thread pool for [`resolve_threads`]'s count; returns the threads in use.
pub(crate) fn set_threads(
    requested: Option<u32>,
    config: &Config,
    oversubscribe: bool,
) -> Result<usize> {
    let n = resolve_threads(requested, config, oversubscribe)?;
    // at most MAX_THREADS, so the conversion holds
    start_threads(Some(u32::try_from(n).unwrap_or(u32::MAX)), config)
}

/// Locks the run folder for this process (one writer per folder), saying which
/// temporary files of interrupted writes it removed.
fn lock(dir: &Path) -> Result<RunDirLock> {
    let lock = RunDirLock::acquire(dir)?;
    for p in lock.removed_temporaries() {
        println!(
            "note: removed {}, the temporary file of a write cut short by an earlier interrupt or kill",
            p.display()
        );
    }
    Ok(lock)
}

/// Runs the parsed command line.
pub fn dispatch(cli: Cli) -> Result<ExitCode> {
    let max_memory = cli.max_memory;
    let splits = matches!(
        cli.command,
        Command::Bench { .. }
            | Command::Run { .. }
            | Command::Resume { .. }
            | Command::Shear { .. }
            | Command::Relax { .. }
    );
    if crate::ranks::count() > 1 && !splits {
        bail!(
            "this command does not run split over MPI ranks (started on {} ranks): `dem run`, `resume`, `shear`, `relax` and `bench` do; run it as one process (with threads)",
            crate::ranks::count()
        );
    }
    match cli.command {
        Command::Run {
            study,
            out,
            threads,
            oversubscribe,
            stop_after,
            allow_unstable,
        } => {
            let study_file = read_study(study.as_deref())?;
            let (text, base, name) = (study_file.text, study_file.base, study_file.name);
            let config = parse_study(&text, &study_file.origin, allow_unstable)?;
            let dir = match out {
                Some(d) => d,
                None if config.output.dir != Config::default().output.dir => {
                    PathBuf::from(&config.output.dir)
                }
                None => Path::new("runs").join(&name),
            };
            set_threads(threads, &config, oversubscribe)?;
            let _lock = lock_on_root(&dir)?;
            if study.is_none() && crate::ranks::is_root() {
                println!(
                    "dem run: no study file given, running the embedded default study (`dem config default` shows every key) into {}",
                    dir.display()
                );
            }
            crate::signal::install();
            finish(
                run_or_follow(
                    &config,
                    (&text, &base, &dir),
                    options(stop_after, allow_unstable, max_memory),
                )?,
                &dir,
            )
        }
        Command::Resume {
            dir,
            threads,
            oversubscribe,
            stop_after,
            allow_unstable,
            time_step_override,
        } => {
            let study = dir.join("study.toml");
            if !study.is_file() {
                bail!("{} is not a run folder (no study.toml)", dir.display());
            }
            let text = std::fs::read_to_string(&study)
                .with_context(|| format!("cannot read {}", study.display()))?;
            let config = parse_study(&text, &study.display().to_string(), allow_unstable)?;
            set_threads(threads, &config, oversubscribe)?;
            let _lock = lock_on_root(&dir)?;
            crate::signal::install();
            finish(
                run_or_follow(
                    &config,
                    (&text, &dir, &dir),
                    RunOptions {
                        resuming: true,
                        time_step_override,
                        ..options(stop_after, allow_unstable, max_memory)
                    },
                )?,
                &dir,
            )
        }
        Command::Prepare {
            config,
            out,
            threads,
            oversubscribe,
            stop_after,
            allow_unstable,
        } => {
            let study_file = read_study(config.as_deref())?;
            let text = study_file.text;
            let config = parse_study(&text, &study_file.origin, allow_unstable)?;
            set_threads(threads, &config, oversubscribe)?;
            let _lock = lock(&out)?;
            crate::signal::install();
            let study = assemble::study(&config)?;
            if study
                .prepare(
                    &config,
                    &text,
                    &out,
                    &options(stop_after, allow_unstable, max_memory),
                )?
                .is_none()
            {
                println!(
                    "continue with the same command: it resumes from {}",
                    dem_study::preparation_checkpoints(&out).display()
                );
                return Ok(if crate::signal::interrupted() {
                    ExitCode::from(EXIT_INTERRUPTED)
                } else {
                    ExitCode::SUCCESS
                });
            }
            println!(
                "prepared state: {} and {}",
                out.join("prepared.dem").display(),
                out.join("prepared.data").display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Shear {
            state,
            config,
            out,
            rate,
            strain,
            threads,
            oversubscribe,
            stop_after,
            allow_unstable,
        } => {
            let study_file = read_study(config.as_deref())?;
            let text = study_file.text;
            let mut config = parse_study(&text, &study_file.origin, allow_unstable)?;
            config.preparation.from = std::path::absolute(&state)?.display().to_string();
            config.shear.relax = false;
            if let Some(r) = rate {
                config.shear.strain_rate_tcol = r;
            }
            if let Some(s) = strain {
                config.shear.strain = s;
                config.sampling.steady_window_strain = config.sampling.steady_window_strain.min(s);
                config.sampling.interval_strain = config.sampling.interval_strain.min(s);
            }
            config.sweep = Default::default();
            let text = checked_text(&config)?;
            set_threads(threads, &config, oversubscribe)?;
            // a bad state is refused before the output folder is touched
            dem_study::check_state_file(&state, &config)?;
            let _lock = lock_on_root(&out)?;
            crate::signal::install();
            finish(
                run_or_follow(
                    &config,
                    (&text, Path::new("."), &out),
                    options(stop_after, allow_unstable, max_memory),
                )?,
                &out,
            )
        }
        Command::Relax {
            state,
            config,
            out,
            steps,
            threads,
            oversubscribe,
            allow_unstable,
        } => {
            let study_file = read_study(config.as_deref())?;
            let text = study_file.text;
            let mut config = parse_study(&text, &study_file.origin, allow_unstable)?;
            config.preparation.from = std::path::absolute(&state)?.display().to_string();
            config.shear.relax = true;
            if let Some(n) = steps {
                config.shear.relax_steps = n;
            }
            config.sweep = Default::default();
            let text = checked_text(&config)?;
            set_threads(threads, &config, oversubscribe)?;
            // a bad state is refused before the output folder is touched
            dem_study::check_state_file(&state, &config)?;
            let _lock = lock_on_root(&out)?;
            crate::signal::install();
            finish(
                run_or_follow(
                    &config,
                    (&text, Path::new("."), &out),
                    RunOptions {
                        relax_only: true,
                        ..options(None, allow_unstable, max_memory)
                    },
                )?,
                &out,
            )
        }
        Command::Analyze {
            dump,
            cube,
            weighting,
            json,
        } => analyze(&dump, cube, weighting, json),
        Command::Plot { dir } => plot(&dir),
        Command::Bench {
            state,
            config,
            steps,
            warmup,
            threads,
            oversubscribe,
            compare_threads,
            rounds,
            save_state,
            allow_unstable,
        } => crate::bench::bench(
            state.as_deref(),
            config.as_deref(),
            crate::bench::BenchPlan {
                steps,
                warmup,
                threads,
                oversubscribe,
                compare: compare_threads,
                rounds,
                max_memory,
                save_state,
            },
            allow_unstable,
        ),
        Command::Convert { input, output } => {
            let state = dem_io::convert(&input, &output, &dem_io::ConvertOptions::default())
                .with_context(|| {
                    format!("cannot convert {} to {}", input.display(), output.display())
                })?;
            println!(
                "converted {} grains (step {}) from {} to {}",
                state.grains.len(),
                state.step,
                input.display(),
                output.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Config { action } => match action {
            ConfigAction::Default => {
                print!("{}", dem_io::default_toml());
                Ok(ExitCode::SUCCESS)
            }
            ConfigAction::Check { file } => {
                let parsed = Config::from_file_with(&file, dem_io::StabilityPolicy::Enforce)
                    .map_err(|e| anyhow::anyhow!("{e}"))
                    .with_context(|| format!("{} is not a valid study", file.display()))?;
                let c = parsed.config;
                let scales = Scales::of_config(&c);
                println!(
                    "{}: valid; {} grains in L = {}, gamma_dot t_col = {:e}, strain {} ({} steps of dt = {:e}), v_aff = {:.4e}",
                    file.display(),
                    c.grain_counts().iter().sum::<u64>(),
                    c.cell.length,
                    c.shear.strain_rate_tcol,
                    c.shear.strain,
                    scales.steps_for_strain(c.shear.strain),
                    c.engine.settings.time_step,
                    scales.wall_speed
                );
                Ok(ExitCode::SUCCESS)
            }
        },
    }
}

/// Parses a study text, its warnings printed by rank 0 only (every rank of a split run
/// reads the same file).
pub(crate) fn parse_study(text: &str, origin: &str, allow_unstable: bool) -> Result<Config> {
    Ok(dem_study::parse_warning_if(
        text,
        origin,
        allow_unstable,
        crate::ranks::is_root(),
    )?)
}

/// The run folder's lock, taken by the process that writes it (rank 0 of a split
/// run, or the only process).
fn lock_on_root(dir: &Path) -> Result<Option<dem_study::RunDirLock>> {
    if crate::ranks::is_root() {
        Ok(Some(lock(dir)?))
    } else {
        Ok(None)
    }
}

/// Runs the study (`text`, its base folder, the run folder), or, on a rank other than
/// 0 of a split run, follows rank 0's run. On several ranks an error ends them all.
fn run_or_follow(
    config: &Config,
    (text, base, dir): (&str, &Path, &Path),
    options: RunOptions<'static>,
) -> Result<Outcome> {
    let link = crate::ranks::link(config.engine.ranks);
    let mut config = config.clone();
    if link.is_some() {
        // the split run's summation (by partner unless set): so also an imported
        // state's first evaluation
        config.engine.summation = Some(config.engine.summation_for(true));
    }
    let study = assemble::study(&config)?;
    let result = match link {
        None => study.run(text, base, dir, &options),
        Some(link) if link.is_root() => study.run(
            text,
            base,
            dir,
            &RunOptions {
                ranks: Some(link),
                ..options
            },
        ),
        Some(link) => study.follow(
            text,
            &RunOptions {
                ranks: Some(link),
                monitor: None,
                ..options
            },
        ),
    };
    match (result, link) {
        (Ok(outcome), _) => Ok(outcome),
        (Err(e), None) => Err(e.into()),
        // every rank of a split run fails a blow-up at the same step: rank 0 reports
        // it (and writes DIR/blowup.txt), the others end quietly
        (Err(e), Some(link)) if e.blow_up().is_some() => {
            if link.is_root() {
                Err(e.into())
            } else {
                std::process::exit(i32::from(dem_study::EXIT_BLOW_UP))
            }
        }
        (Err(e), Some(link)) => {
            // the other ranks may wait for this one in an exchange: end them all
            let e = anyhow::Error::new(e);
            if link.is_root() {
                eprintln!("error: {e:#}");
            } else {
                eprintln!("error on rank {} of {}: {e:#}", link.rank(), link.ranks());
            }
            crate::ranks::abort(1)
        }
    }
}

fn finish(outcome: Outcome, dir: &Path) -> Result<ExitCode> {
    if !crate::ranks::is_root() {
        return Ok(ExitCode::SUCCESS);
    }
    Ok(match outcome {
        Outcome::Finished => {
            println!("done: results in {}", dir.display());
            ExitCode::SUCCESS
        }
        Outcome::Stopped if crate::signal::interrupted() => ExitCode::from(EXIT_INTERRUPTED),
        Outcome::Stopped => ExitCode::SUCCESS,
    })
}

/// A modified configuration as study text, validated again.
fn checked_text(config: &Config) -> Result<String> {
    config.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(config.to_toml_string()?)
}

#[derive(Serialize)]
struct PlaneJson {
    plane_z: f64,
    cubes: usize,
    delta_theta: Option<f64>,
    local_strain_rate: Option<f64>,
    coordination: Option<f64>,
}

#[derive(Serialize)]
struct AnalyzeJson {
    weighting: &'static str,
    cube: f64,
    step: u64,
    grains: usize,
    planes: Vec<PlaneJson>,
}

/// What the mixing analysis needs of a dump beyond what the reader checks: the `type`
/// column (without it every grain reads as type 1 and the mixing index is 0 whatever
/// the packing), and with mass weighting the `mass` column with masses > 0. Radii are
/// not used, so unlike [`DumpFrame::checked_state`] a dump without them is analysed.
fn check_for_analysis(frame: &DumpFrame, weighting: Weighting) -> Result<(), DumpError> {
    let line = frame.atoms_line;
    if !frame.present.grain_type {
        return Err(DumpError::MissingColumn {
            line,
            column: "type".into(),
            message: "the mixing index needs each grain's type".into(),
        });
    }
    if weighting == Weighting::Mass {
        if !frame.present.mass {
            return Err(DumpError::MissingColumn {
                line,
                column: "mass".into(),
                message: "mass weighting needs each grain's mass (give --weighting number to count grains instead)".into(),
            });
        }
        let g = &frame.grains;
        if let Some(k) = (0..g.len()).find(|&k| !(g.mass[k].is_finite() && g.mass[k] > 0.0)) {
            return Err(DumpError::BadValue {
                line: line + 1 + k,
                id: g.id[k],
                column: "mass".into(),
                message: format!(
                    "{} is not allowed: mass weighting needs masses > 0",
                    g.mass[k]
                ),
            });
        }
    }
    Ok(())
}

fn analyze(dump: &Path, cube: f64, weighting: WeightingArg, json: bool) -> Result<ExitCode> {
    if !(cube.is_finite() && cube > 0.0) {
        bail!("--cube {cube}: the cube side must be a finite number > 0 (in d)");
    }
    let weighting = match weighting {
        WeightingArg::Mass => Weighting::Mass,
        WeightingArg::Number => Weighting::Number,
    };
    // the reader has refused non-finite values, duplicate ids and type 0
    let frame = read_last_frame(dump)
        .with_context(|| format!("cannot read the dump {}", dump.display()))?;
    check_for_analysis(&frame, weighting)
        .map_err(|e| DumpError::InFile {
            path: dump.display().to_string(),
            error: Box::new(e),
        })
        .with_context(|| format!("cannot analyse the dump {}", dump.display()))?;
    // without velocities every grain reads as at rest: a local shear rate of 0 would be
    // a made-up figure, so none is given, and the note says why
    let velocities = frame.present.velocity;
    if !velocities {
        eprintln!(
            "note: {} has no `vx vy vz` columns (its ATOMS line {}): the local shear rate <gamma_dot_loc> is not computed (\"-\", null in --json); dump the velocities to get it",
            dump.display(),
            frame.atoms_line
        );
    }
    let state = frame.to_state(true);
    let contacts = ContactList::default();
    let snapshot = Snapshot::new(
        state.step,
        state.time,
        &state.grains,
        &state.domain,
        &contacts,
    );
    let planes = plane_averages(&snapshot, &CubeSettings::for_dump(cube, weighting))
        .with_context(|| format!("cannot analyse {}", dump.display()))?;
    let out = AnalyzeJson {
        weighting: weighting.name(),
        cube,
        step: state.step,
        grains: state.grains.len(),
        planes: planes
            .iter()
            .map(|p| PlaneJson {
                plane_z: p.plane_z,
                cubes: p.cubes,
                delta_theta: p.delta_theta,
                local_strain_rate: p.local_strain_rate.filter(|_| velocities),
                coordination: p.coordination,
            })
            .collect(),
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "{}: step {}, {} grains, cubes of side {cube}, {} weighting (coordination: none in a dump)",
            dump.display(),
            out.step,
            out.grains,
            out.weighting
        );
        println!(
            "{:>10} {:>6} {:>14} {:>18}",
            "plane_z", "cubes", "<delta_theta>", "<gamma_dot_loc>"
        );
        let f = |v: Option<f64>| v.map(|x| format!("{x:.6e}")).unwrap_or_else(|| "-".into());
        for p in &out.planes {
            println!(
                "{:>10} {:>6} {:>14} {:>18}",
                p.plane_z,
                p.cubes,
                f(p.delta_theta),
                f(p.local_strain_rate)
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn plot(dir: &Path) -> Result<ExitCode> {
    if !dir.is_dir() {
        bail!(
            "{} is not a folder (give a run or sweep folder)",
            dir.display()
        );
    }
    // the figures are rewritten: not while a run writes into the folder
    let _lock = lock(dir)?;
    dem_study::redraw(dir)?;
    println!("figures re-drawn in {}", dir.join("plots").display());
    Ok(ExitCode::SUCCESS)
}
