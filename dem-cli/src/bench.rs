//! `dem bench`: times the engine in the shear of the study's system.

use crate::assemble::{self, AnyStudy};
use crate::commands::{cores, set_threads};
use crate::input::read_study;
use crate::ranks::{self, say};
use anyhow::{Context, Result, bail};
use dem_analysis::median;
use dem_core::team::MAX_THREADS;
use dem_core::{NeighborFinder, PairLaw, WallLaw};
use dem_core::{Vec3, WallSide};
use dem_io::config::Config;
use dem_study::{BlowUp, Scales, follow_reorder_schedule};
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

/// The engine `dem bench` times: the study's laws, the neighbor structure it names.
type Engine<P, W> = dem_study::Engine<P, W, Box<dyn NeighborFinder>>;

/// What runs `n` steps of the engine, with the blow-up report on failure.
type StepsRunner<'a, P, W> = dyn Fn(&mut Engine<P, W>, u64) -> Result<()> + Sync + 'a;

/// The study `dem bench` runs.
type Study<P, W> = dem_study::Study<P, W, Box<dyn NeighborFinder>>;

/// What `dem bench` times: `steps` steps after `warmup`, on `threads` threads, or
/// `rounds` rounds of `steps` steps on each of the `compare` thread counts in turn.
pub struct BenchPlan {
    /// Steps timed.
    pub steps: u64,
    /// Warm-up steps before.
    pub warmup: u64,
    /// Worker threads.
    pub threads: Option<u32>,
    /// Allow more threads than cores.
    pub oversubscribe: bool,
    /// Thread counts to compare.
    pub compare: Vec<u32>,
    /// Rounds of the comparison.
    pub rounds: u32,
    /// The most memory the preparation may take (`--max-memory`).
    pub max_memory: Option<u64>,
    /// Where to write the state after the timed steps (`--save-state`).
    pub save_state: Option<std::path::PathBuf>,
}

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
        let cores = cores();
        self.compare
            .iter()
            .map(|&t| {
                let t = usize::try_from(t).unwrap_or(usize::MAX);
                match t {
                    0 => Ok(cores.min(MAX_THREADS)),
                    t if t > MAX_THREADS => bail!(
                        "--compare-threads {}: {t} threads is above the most allowed, {MAX_THREADS} (the engine's team limit; 0 means all cores)",
                        list()
                    ),
                    // capping would compare a count with itself: refused instead
                    t if t > cores && !self.oversubscribe => bail!(
                        "--compare-threads {}: {t} threads is more than the {cores} cores available; give --oversubscribe to compare it anyway",
                        list()
                    ),
                    t => Ok(t),
                }
            })
            .collect()
    }
}

/// Runs `dem bench`.
pub fn bench(
    state: Option<&Path>,
    config: Option<&Path>,
    plan: BenchPlan,
    allow_unstable: bool,
) -> Result<ExitCode> {
    if plan.steps == 0 {
        bail!("--steps 0: bench times at least one step; give --steps N with N >= 1");
    }
    let compared = if plan.compare.is_empty() {
        None
    } else {
        Some(plan.compared_counts()?)
    };
    let study_file = read_study(config)?;
    let text = study_file.text;
    let mut config = crate::commands::parse_study(&text, &study_file.origin, allow_unstable)?;
    if ranks::started() {
        // the split run's summation (by partner unless set): so also the forces of an
        // imported state's first evaluation, before the split (as one process with
        // this setting has them)
        config.engine.summation = Some(config.engine.summation_for(true));
    }
    match assemble::study(&config)? {
        AnyStudy::Paper(study) => bench_study(study, state, &config, &text, plan, compared),
        AnyStudy::Granular(study) => bench_study(*study, state, &config, &text, plan, compared),
    }
}

/// `dem bench` with the study's laws.
fn bench_study<P, W>(
    study: Study<P, W>,
    state: Option<&Path>,
    config: &Config,
    text: &str,
    plan: BenchPlan,
    compared: Option<Vec<usize>>,
) -> Result<ExitCode>
where
    P: PairLaw + Clone + Send,
    W: WallLaw + Clone + Send,
{
    let BenchPlan { steps, warmup, .. } = plan;
    let save_state = plan.save_state.clone();
    let threads = match &compared {
        Some(counts) => {
            let list: Vec<String> = counts.iter().map(usize::to_string).collect();
            format!("{} threads compared", list.join(", "))
        }
        None => format!(
            "{} threads",
            set_threads(plan.threads, config, plan.oversubscribe)?
        ),
    };
    let mut sim = match state {
        Some(path) => {
            let ckpt = dem_study::load_state::<P, W>(path)?;
            study.engine_for(config, &ckpt)?
        }
        None => {
            say!("bench: no --state given; preparing the study's system first");
            dem_study::check_memory(config, plan.max_memory)?;
            study.prepare_in_memory(config, text)?
        }
    };
    // as in the shear stage of a run
    sim.set_keep_pair_forces(false);
    let scales = Scales::of_domain(config, sim.domain());
    let v_aff = scales.wall_speed;
    sim.set_wall_velocity(WallSide::Top, Vec3::new(v_aff, 0.0, 0.0));
    let n = sim.grains().len();
    // re-ordered between steps as in the shear stage of a run, counted from here
    follow_reorder_schedule(&mut sim, config);
    let split = split_over_ranks(&mut sim, config, compared.is_some())?;
    say!(
        "bench: {n} grains, box {:?}, neighbor {}, {threads}{split}, gamma_dot t_col = {:e} (v_aff = {v_aff:.4e}), {warmup} warm-up + {steps} timed steps",
        sim.domain().lengths().as_slice(),
        sim.finder().name(),
        config.shear.strain_rate_tcol
    );
    let blow_up = |sim: &Engine<P, W>, e: dem_core::CoreError| -> anyhow::Error {
        match BlowUp::from_error(
            &e,
            config,
            (sim.time(), sim.grains()),
            &scales,
            ("bench", config.engine.settings.time_step),
            "none: bench writes no checkpoint",
        ) {
            Some(b) => anyhow::Error::new(b),
            None => anyhow::Error::new(e).context("the engine failed"),
        }
    };
    let run = |sim: &mut Engine<P, W>, n: u64| -> Result<()> {
        sim.run(n).map_err(|e| {
            let e = blow_up(sim, e);
            if sim.is_split() {
                // the other ranks wait in the next step's exchange: end them all
                let (rank, ranks) = sim.rank();
                eprintln!("error on rank {rank} of {ranks}: {e:#}");
                sim.abort(3)
            }
            e
        })
    };
    if let Some(counts) = compared {
        return compare_threads(&mut sim, &run, &counts, plan.rounds, (steps, warmup));
    }
    run(&mut sim, warmup)?;
    let rebuilds = sim.counters().rebuilds;
    let inner_lists = sim.counters().inner_lists;
    let traffic = sim.traffic();
    sim.reset_phase_times();
    let start = Instant::now();
    run(&mut sim, steps)?;
    let t = start.elapsed().as_secs_f64();
    let rate = steps as f64 / t.max(1e-12);
    if sim.is_split() {
        // the candidate pairs across ranks are counted on both ranks of their grains
        let mut counts = [
            sim.owned() as u64,
            sim.ghosts() as u64,
            sim.pair_list().len() as u64,
        ];
        sim.sum_over_ranks(&mut counts);
        // (every contact once, gathered at rank 0)
        let (contacts, contact_sum) = sim
            .with_gathered_snapshot(|s| (s.contacts.pairs.len(), s.contact_checksum()))
            .unwrap_or((0, 0));
        say!("contacts checksum: {contact_sum:016x}");
        say!(
            "timed {steps} steps in {t:.3} s, {} neighbor rebuilds, {} inner lists noted, {} grains and {} ghosts on {} ranks (ghosts {:.1}% of the grains), {} candidate pairs on the ranks (each pair across two ranks on both), {contacts} contacts",
            sim.counters().rebuilds - rebuilds,
            sim.counters().inner_lists - inner_lists,
            counts[0],
            counts[1],
            sim.rank().1,
            100.0 * counts[1] as f64 / counts[0].max(1) as f64,
            counts[2]
        );
        // per rank and step, summed over the ranks then shared out
        let now = sim.traffic();
        let mut sent = [
            now.refresh_bytes - traffic.refresh_bytes,
            now.refresh_messages - traffic.refresh_messages,
            now.rebuild_bytes - traffic.rebuild_bytes,
            now.rebuild_messages - traffic.rebuild_messages,
        ];
        sim.sum_over_ranks(&mut sent);
        let ranks = sim.rank().1 as f64;
        let per = |x: u64| x as f64 / ranks / steps as f64;
        let rebuilt = (now.rebuilds - traffic.rebuilds).max(1) as f64;
        say!(
            "sent per rank and step: ghost refresh {:.0} bytes in {:.2} messages; at each rebuild {:.0} bytes in {:.2} messages per rank ({:.0} bytes per rank and step)",
            per(sent[0]),
            per(sent[1]),
            sent[2] as f64 / ranks / rebuilt,
            sent[3] as f64 / ranks / rebuilt,
            per(sent[2])
        );
    } else {
        if sim.summation() == dem_core::Summation::ByPartner {
            // the contacts in the order a split run gathers them, for comparing
            if let Some(sum) = sim.with_gathered_snapshot(|s| s.contact_checksum()) {
                println!("contacts checksum: {sum:016x}");
            }
        }
        println!(
            "timed {steps} steps in {t:.3} s, {} neighbor rebuilds, {} inner lists noted, {} candidate pairs ({} across force blocks), {} contacts",
            sim.counters().rebuilds - rebuilds,
            sim.counters().inner_lists - inner_lists,
            sim.pair_list().len(),
            sim.boundary_pairs(),
            sim.contacts().pairs.len()
        );
    }
    let phases = sim.phase_times();
    let us = |seconds: f64| 1e6 * seconds / steps as f64;
    say!(
        "per step (us): integration {:.1}, neighbor {:.1}, pair {:.1} (of which walls {:.1}, run beside the pairs), gather {:.1} (engine phases; integration is the first half of the steps that follow a re-ordering, the others' kick and drift are in the gather; the rest is the re-ordering between steps)",
        us(phases.integration),
        us(phases.neighbor),
        us(phases.pair),
        us(phases.wall),
        us(phases.gather)
    );
    if let Some(path) = &save_state {
        save_bench_state(&mut sim, path, text)?;
    }
    bench_totals(&mut sim, rate)
}

/// Writes the bench's state as a checkpoint at `path`, gathered from every rank
/// (written by rank 0).
fn save_bench_state<P: PairLaw, W: WallLaw>(
    sim: &mut Engine<P, W>,
    path: &Path,
    text: &str,
) -> Result<()> {
    let ckpt =
        dem_io::checkpoint::Checkpoint::capture_gathered(sim, 0.0, text.to_string(), "bench");
    if let Some(ckpt) = ckpt {
        dem_io::checkpoint::write_file(path, &ckpt)
            .with_context(|| format!("cannot write the state to {}", path.display()))?;
        say!("state written to {}", path.display());
    }
    Ok(())
}

/// The last lines of `dem bench`, for a rate of `rate` steps/s: the state checksum
/// ([`dem_core::Grains::state_checksum`]), then `steps/s`, `grain-steps/s` and
/// `bytes/grain`.
fn bench_totals<P: PairLaw, W: WallLaw>(sim: &mut Engine<P, W>, rate: f64) -> Result<ExitCode> {
    // (every rank's grains and bytes: the grains gathered at rank 0 in id order)
    let mut totals = [sim.owned() as u64, sim.heap_bytes() as u64];
    sim.sum_over_ranks(&mut totals);
    let [n, bytes] = totals;
    let checksum = sim.gather_grains().map(|g| g.state_checksum());
    // the state after the timed steps, so that runs on other thread counts, rank
    // counts or machines can be compared bit for bit
    if let Some(checksum) = checksum {
        say!("state checksum: {checksum:016x}");
    }
    say!("steps/s: {rate:.2}");
    say!("grain-steps/s: {:.4e}", rate * n as f64);
    say!("bytes/grain: {:.1}", bytes as f64 / n.max(1) as f64);
    Ok(ExitCode::SUCCESS)
}

/// Splits the bench over the MPI ranks when there are any (a process grid from
/// `engine.ranks` or chosen for the rank count); returns the words for the header.
fn split_over_ranks<P: PairLaw, W: WallLaw>(
    sim: &mut Engine<P, W>,
    config: &Config,
    comparing: bool,
) -> Result<String> {
    let Some(link) = ranks::take() else {
        return Ok(String::new());
    };
    if comparing {
        bail!("--compare-threads compares thread counts on one process: not under mpirun");
    }
    let ranks = link.ranks();
    let grid = match config.engine.ranks {
        Some(counts) => {
            let grid = dem_core::decomposition::ProcessGrid::new(counts)?;
            if grid.ranks() != ranks {
                bail!(
                    "engine.ranks = {counts:?} makes {} bricks, but {ranks} MPI ranks were started: give mpirun -np {} or change engine.ranks",
                    grid.ranks(),
                    grid.ranks()
                );
            }
            grid
        }
        None => dem_core::decomposition::ProcessGrid::automatic(ranks, sim.domain())?,
    };
    sim.split_over(link, grid)
        .context("cannot split the run over the MPI ranks")?;
    let [px, py, pz] = grid.counts;
    Ok(format!(
        " on each of {ranks} MPI ranks (bricks {px} x {py} x {pz}, forces summed by partner)"
    ))
}

/// `dem bench --compare-threads`: the warm-up on the first count, then `rounds`
/// rounds of `steps` steps on each count in turn, each on a thread pool of its own
/// (the engine's team follows the pool it runs in).
fn compare_threads<P: PairLaw + Send, W: WallLaw + Send>(
    sim: &mut Engine<P, W>,
    run: &StepsRunner<'_, P, W>,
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
    pools[0].install(|| run(sim, warmup))?;
    // per count: steps/s of each round, and the phases' µs per step
    let mut rates = vec![Vec::new(); counts.len()];
    let mut phases = vec![Vec::new(); counts.len()];
    let us = |seconds: f64| 1e6 * seconds / steps as f64;
    for round in 1..=rounds {
        let mut line = Vec::new();
        for (k, pool) in pools.iter().enumerate() {
            sim.reset_phase_times();
            let start = Instant::now();
            pool.install(|| run(sim, steps))?;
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
