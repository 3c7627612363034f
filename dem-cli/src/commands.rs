//! One function per subcommand.

use crate::assemble;
use crate::prep;
use crate::run::{self, Outcome, Reorderer, RunOptions};
use crate::{Cli, Command, ConfigAction, DEFAULT_STUDY, WeightingArg};
use anyhow::{Context, Result, bail};
use dem_analysis::{CubeSettings, Weighting, median, plane_averages};
use dem_core::{ContactList, Snapshot, Vec3, WallSide};
use dem_io::config::Config;
use dem_io::dump::read_last_frame;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Runs the parsed command line.
pub fn dispatch(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Run {
            study,
            out,
            threads,
            stop_after,
            allow_unstable,
        } => {
            let (text, base, name) = read_study(study.as_deref())?;
            let config = run::parse(&text, &name, allow_unstable)?;
            let dir = match out {
                Some(d) => d,
                None if config.output.dir != Config::default().output.dir => {
                    PathBuf::from(&config.output.dir)
                }
                None => Path::new("runs").join(&name),
            };
            start_threads(threads, &config)?;
            if study.is_none() {
                println!(
                    "dem run: no study file given, running the embedded default study (`dem config default` shows every key) into {}",
                    dir.display()
                );
            }
            crate::signal::install();
            finish(
                run::run_study(
                    &text,
                    &base,
                    &dir,
                    &RunOptions {
                        stop_after,
                        allow_unstable,
                        ..Default::default()
                    },
                )?,
                &dir,
            )
        }
        Command::Resume {
            dir,
            threads,
            stop_after,
            allow_unstable,
        } => {
            let study = dir.join("study.toml");
            if !study.is_file() {
                bail!("{} is not a run folder (no study.toml)", dir.display());
            }
            let text = std::fs::read_to_string(&study)
                .with_context(|| format!("cannot read {}", study.display()))?;
            let config = run::parse(&text, &study.display().to_string(), allow_unstable)?;
            start_threads(threads, &config)?;
            crate::signal::install();
            finish(
                run::run_study(
                    &text,
                    &dir,
                    &dir,
                    &RunOptions {
                        stop_after,
                        allow_unstable,
                        resuming: true,
                        ..Default::default()
                    },
                )?,
                &dir,
            )
        }
        Command::Prepare {
            config,
            out,
            threads,
            stop_after,
            allow_unstable,
        } => {
            let (text, _, name) = read_study(config.as_deref())?;
            let config = run::parse(&text, &name, allow_unstable)?;
            start_threads(threads, &config)?;
            crate::signal::install();
            if run::prepare_into(&config, &text, &out, stop_after)?.is_none() {
                println!(
                    "continue with the same command: it resumes from {}",
                    prep::checkpoint_dir(&out).display()
                );
                return Ok(ExitCode::SUCCESS);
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
            stop_after,
            allow_unstable,
        } => {
            let (text, _, name) = read_study(config.as_deref())?;
            let mut config = run::parse(&text, &name, allow_unstable)?;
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
            start_threads(threads, &config)?;
            crate::signal::install();
            finish(
                run::run_study(
                    &text,
                    Path::new("."),
                    &out,
                    &RunOptions {
                        stop_after,
                        allow_unstable,
                        ..Default::default()
                    },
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
            allow_unstable,
        } => {
            let (text, _, name) = read_study(config.as_deref())?;
            let mut config = run::parse(&text, &name, allow_unstable)?;
            config.preparation.from = std::path::absolute(&state)?.display().to_string();
            config.shear.relax = true;
            if let Some(n) = steps {
                config.shear.relax_steps = n;
            }
            config.sweep = Default::default();
            let text = checked_text(&config)?;
            start_threads(threads, &config)?;
            crate::signal::install();
            finish(
                run::run_study(
                    &text,
                    Path::new("."),
                    &out,
                    &RunOptions {
                        relax_only: true,
                        allow_unstable,
                        ..Default::default()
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
            compare_threads,
            rounds,
            allow_unstable,
        } => bench(
            state.as_deref(),
            config.as_deref(),
            BenchPlan {
                steps,
                warmup,
                threads,
                compare: compare_threads,
                rounds,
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
                println!(
                    "{}: valid; {} grains in L = {}, gamma_dot t_col = {:e}, strain {} ({} steps of dt = {:e}), v_aff = {:.4e}",
                    file.display(),
                    c.grain_counts().iter().sum::<u64>(),
                    c.cell.length,
                    c.shear.strain_rate_tcol,
                    c.shear.strain,
                    c.steps_for_strain(c.shear.strain),
                    c.engine.settings.time_step,
                    c.wall_speed()
                );
                Ok(ExitCode::SUCCESS)
            }
        },
    }
}

fn finish(outcome: Outcome, dir: &Path) -> Result<ExitCode> {
    Ok(match outcome {
        Outcome::Finished => {
            println!("done: results in {}", dir.display());
            ExitCode::SUCCESS
        }
        Outcome::Stopped if crate::signal::interrupted() => ExitCode::from(130),
        Outcome::Stopped => ExitCode::SUCCESS,
    })
}

/// The study text, the folder relative paths are taken from, and the study's name.
fn read_study(path: Option<&Path>) -> Result<(String, PathBuf, String)> {
    match path {
        None => Ok((
            DEFAULT_STUDY.to_string(),
            PathBuf::from("."),
            "default".into(),
        )),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read the study file {}", p.display()))?;
            let base = p
                .parent()
                .map(Path::to_path_buf)
                .filter(|b| !b.as_os_str().is_empty())
                .unwrap_or_else(|| PathBuf::from("."));
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "study".into());
            Ok((text, base, name))
        }
    }
}

/// A modified configuration as study text, validated again.
fn checked_text(config: &Config) -> Result<String> {
    config.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(config.to_toml_string()?)
}

fn start_threads(threads: Option<u32>, config: &Config) -> Result<usize> {
    assemble::thread_pool(threads.unwrap_or(config.engine.threads))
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

fn analyze(dump: &Path, cube: f64, weighting: WeightingArg, json: bool) -> Result<ExitCode> {
    if !(cube.is_finite() && cube > 0.0) {
        bail!("--cube {cube}: the cube side must be a finite number > 0 (in d)");
    }
    let frame = read_last_frame(dump)
        .with_context(|| format!("cannot read the dump {}", dump.display()))?;
    let state = frame.to_state(true);
    let weighting = match weighting {
        WeightingArg::Mass => Weighting::Mass,
        WeightingArg::Number => Weighting::Number,
    };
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
                local_strain_rate: p.local_strain_rate,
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
    let study = dir.join("study.toml");
    let text = std::fs::read_to_string(&study)
        .with_context(|| format!("{} is not a run folder (no study.toml)", dir.display()))?;
    let config = run::parse(&text, &study.display().to_string(), true)?;
    if dir.join("steady.csv").exists() {
        let rows: Vec<crate::post::SteadyRow> = crate::post::read_csv(&dir.join("steady.csv"))?;
        let fits: crate::post::SweepSummary = serde_json::from_str(
            &std::fs::read_to_string(dir.join("summary.json"))
                .context("cannot read the sweep's summary.json")?,
        )?;
        crate::post::rate_figure(&dir.join("plots").join("rate_dependence.png"), &rows, &fits)?;
    } else {
        let _ = std::fs::remove_file(dir.join("plots").join("snapshot.png"));
        crate::post::finish(&config, dir)?;
    }
    println!("figures re-drawn in {}", dir.join("plots").display());
    Ok(ExitCode::SUCCESS)
}

/// What `dem bench` times: `steps` steps after `warmup`, on `threads` threads, or
/// `rounds` rounds of `steps` steps on each of the `compare` thread counts in turn.
struct BenchPlan {
    steps: u64,
    warmup: u64,
    threads: Option<u32>,
    compare: Vec<u32>,
    rounds: u32,
}

/// Most threads `dem bench --compare-threads` accepts per count.
const MAX_COMPARED_THREADS: u32 = 1024;

impl BenchPlan {
    /// Checks the comparison's thread counts and rounds; returns the counts (0
    /// resolved to all cores).
    fn compared_counts(&self) -> Result<Vec<usize>> {
        let list = || {
            self.compare
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(",")
        };
        if self.compare.len() < 2 {
            bail!(
                "--compare-threads {}: give at least two thread counts to compare, e.g. 1,2",
                list()
            );
        }
        if self.rounds == 0 {
            bail!("--rounds 0: the comparison needs at least one round");
        }
        if self.steps == 0 {
            bail!("--steps 0: each round needs at least one step per thread count");
        }
        let cores = std::thread::available_parallelism().map_or(1, usize::from);
        self.compare
            .iter()
            .map(|&t| match t {
                0 => Ok(cores),
                t if t <= MAX_COMPARED_THREADS => Ok(t as usize),
                t => bail!(
                    "--compare-threads {}: {t} threads is above the most allowed, {MAX_COMPARED_THREADS} (0 means all cores)",
                    list()
                ),
            })
            .collect()
    }
}

fn bench(
    state: Option<&Path>,
    config: Option<&Path>,
    plan: BenchPlan,
    allow_unstable: bool,
) -> Result<ExitCode> {
    let BenchPlan { steps, warmup, .. } = plan;
    let compared = if plan.compare.is_empty() {
        None
    } else {
        Some(plan.compared_counts()?)
    };
    let (text, _, name) = read_study(config)?;
    let config = run::parse(&text, &name, allow_unstable)?;
    let threads = match &compared {
        Some(counts) => {
            let list: Vec<String> = counts.iter().map(usize::to_string).collect();
            format!("{} threads compared", list.join(", "))
        }
        None => format!("{} threads", start_threads(plan.threads, &config)?),
    };
    let mut sim = match state {
        Some(path) => {
            let ckpt = prep::load_state(path)?;
            prep::engine_for(&config, &ckpt)?
        }
        None => {
            println!("bench: no --state given; preparing the study's system first");
            let prep::ProtocolEnd::Done(sim, _, _) =
                prep::run_protocol(&config, &text, None, None)?
            else {
                bail!("the preparation stopped before its end");
            };
            let ckpt = assemble::EngineCheckpoint::capture(
                &sim,
                0.0,
                Vec::new(),
                text.clone(),
                prep::STAGE,
            );
            assemble::engine_from_checkpoint(&config, &ckpt)?
        }
    };
    // as in the shear stage of a run
    sim.set_keep_pair_forces(false);
    let height = sim.domain().lengths().z;
    let v_aff = config.strain_rate() * height;
    sim.set_wall_velocity(WallSide::Top, Vec3::new(v_aff, 0.0, 0.0));
    let n = sim.grains().len();
    println!(
        "bench: {n} grains, box {:?}, neighbor {}, {threads}, gamma_dot t_col = {:e} (v_aff = {v_aff:.4e}), {warmup} warm-up + {steps} timed steps",
        sim.domain().lengths().as_slice(),
        sim.finder().name(),
        config.shear.strain_rate_tcol
    );
    let mut reorderer = Reorderer::new(config.engine.settings.reorder_every, &sim);
    let blow_up = |sim: &assemble::Engine, e: dem_core::CoreError| -> anyhow::Error {
        match crate::blowup::BlowUp::from_error(
            &e,
            &config,
            sim,
            "bench",
            config.engine.settings.time_step,
            "none: bench writes no checkpoint",
        ) {
            Some(b) => anyhow::Error::new(b),
            None => anyhow::Error::new(e).context("the engine failed"),
        }
    };
    // the steps run as in `dem run`: the engine runs until a rebuild makes a
    // re-ordering due, which follows
    let run = |sim: &mut assemble::Engine, reorderer: &mut Reorderer, n: u64| -> Result<()> {
        let end = sim.step_count() + n;
        while sim.step_count() < end {
            let left = end - sim.step_count();
            if let Err(e) = sim.run_until_rebuilds(left, reorderer.due_at()) {
                return Err(blow_up(sim, e));
            }
            reorderer.after_step(sim)?;
        }
        Ok(())
    };
    if let Some(counts) = compared {
        return compare_threads(
            &mut sim,
            &mut reorderer,
            &run,
            &counts,
            plan.rounds,
            (steps, warmup),
        );
    }
    run(&mut sim, &mut reorderer, warmup)?;
    let rebuilds = sim.counters().rebuilds;
    let inner_lists = sim.counters().inner_lists;
    sim.reset_phase_times();
    let start = Instant::now();
    run(&mut sim, &mut reorderer, steps)?;
    let t = start.elapsed().as_secs_f64();
    let rate = steps as f64 / t.max(1e-12);
    println!(
        "timed {steps} steps in {t:.3} s, {} neighbor rebuilds, {} inner lists noted, {} candidate pairs ({} across force blocks), {} contacts",
        sim.counters().rebuilds - rebuilds,
        sim.counters().inner_lists - inner_lists,
        sim.pair_list().len(),
        sim.boundary_pairs(),
        sim.contacts().pairs.len()
    );
    let phases = sim.phase_times();
    let us = |seconds: f64| 1e6 * seconds / steps.max(1) as f64;
    println!(
        "per step (us): integration {:.1}, neighbor {:.1}, pair {:.1} (of which walls {:.1}, run beside the pairs), gather {:.1} (engine phases; integration is the first step of each run of steps, the others' kick and drift are in the gather; the rest is the loop's re-ordering)",
        us(phases.integration),
        us(phases.neighbor),
        us(phases.pair),
        us(phases.wall),
        us(phases.gather)
    );
    bench_totals(&sim, rate)
}

/// The last lines of `dem bench`, for a rate of `rate` steps/s: `steps/s`,
/// `grain-steps/s` and `bytes/grain`.
fn bench_totals(sim: &assemble::Engine, rate: f64) -> Result<ExitCode> {
    let n = sim.grains().len();
    println!("steps/s: {rate:.2}");
    println!("grain-steps/s: {:.4e}", rate * n as f64);
    println!(
        "bytes/grain: {:.1}",
        sim.heap_bytes() as f64 / n.max(1) as f64
    );
    Ok(ExitCode::SUCCESS)
}

/// `dem bench --compare-threads`: the warm-up on the first count, then `rounds`
/// rounds of `steps` steps on each count in turn, each on a thread pool of its own
/// (the engine's team follows the pool it runs in).
fn compare_threads(
    sim: &mut assemble::Engine,
    reorderer: &mut Reorderer,
    run: &(dyn Fn(&mut assemble::Engine, &mut Reorderer, u64) -> Result<()> + Sync),
    counts: &[usize],
    rounds: u32,
    (steps, warmup): (u64, u64),
) -> Result<ExitCode> {
    let pools = counts
        .iter()
        .map(|&t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .with_context(|| format!("cannot start a pool of {t} threads"))
        })
        .collect::<Result<Vec<_>>>()?;
    let list = counts
        .iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    println!(
        "compare threads: {rounds} rounds of {steps} steps on {list} threads in turn (one trajectory, bitwise the same on every count)"
    );
    pools[0].install(|| run(sim, reorderer, warmup))?;
    // per count: steps/s of each round, and the phases' µs per step
    let mut rates = vec![Vec::new(); counts.len()];
    let mut phases = vec![Vec::new(); counts.len()];
    let us = |seconds: f64| 1e6 * seconds / steps as f64;
    for round in 1..=rounds {
        let mut line = Vec::new();
        for (k, pool) in pools.iter().enumerate() {
            sim.reset_phase_times();
            let start = Instant::now();
            pool.install(|| run(sim, reorderer, steps))?;
            let rate = steps as f64 / start.elapsed().as_secs_f64().max(1e-12);
            let p = sim.phase_times();
            rates[k].push(rate);
            phases[k].push([p.neighbor, p.pair, p.wall, p.gather].map(us));
            line.push(format!("{rate:.1}"));
        }
        println!(
            "round {round}: steps/s {} on {list} threads",
            line.join(", ")
        );
    }
    let medians: Vec<f64> = rates.iter().map(|r| median(r)).collect();
    for (k, &t) in counts.iter().enumerate() {
        let r = &rates[k];
        let (lo, hi) = r.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
        let phase = |c: usize| median(&phases[k].iter().map(|p| p[c]).collect::<Vec<_>>());
        println!(
            "threads {t}: median {:.2} steps/s (range {lo:.2}-{hi:.2}); per step (us, medians): neighbor {:.1}, pair {:.1} (of which walls {:.1}), gather {:.1}",
            medians[k],
            phase(0),
            phase(1),
            phase(2),
            phase(3)
        );
    }
    for k in 1..counts.len() {
        let per_round: Vec<f64> = rates[k].iter().zip(&rates[0]).map(|(a, b)| a / b).collect();
        println!(
            "speed-up {} -> {} threads: {:.3} (ratio of medians); median of the rounds' ratios {:.3}",
            counts[0],
            counts[k],
            medians[k] / medians[0],
            median(&per_round)
        );
    }
    bench_totals(sim, medians[counts.len() - 1])
}
