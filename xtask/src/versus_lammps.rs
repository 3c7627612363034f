//! `cargo xtask versus-lammps`: `dem` and LAMMPS side by side on the same state, the
//! same model and the same skin, in alternated rounds, so that a shared machine's
//! drifts in speed fall on both alike; prints the table of steps/s and the ratios.
//!
//! LAMMPS is run at its best for this model: first a tuning pass times
//! `bench/lammps/in.shear_bench` (the model of `bench/lammps/common.in`) on each rank
//! count with `neighbor multi` and `comm_modify mode multi vel yes reduce/multi`, and
//! with `neighbor bin`, at several skins (and `multi` without `reduce/multi` at the
//! default skin, for reference), each twice, and keeps the fastest configuration per
//! rank count (`--no-tune`: `multi`, `reduce/multi`, skin 0.4). Each round then runs
//! LAMMPS in that configuration on every rank count and `dem bench` on every thread
//! count, for the same warm-up and timed steps from the same data file (walls at its z
//! bounds, the top one moving at γ̇ t_col = 2.4e-3); odd rounds start with LAMMPS,
//! even rounds with `dem`. The state defaults to the 13147-grain benchmark
//! state of issue 7 (`target/bench-state/sheared13147.ckpt`, built by the
//! `shear_bench` example when missing), exported with `dem convert`.
//!
//! Figures: per count, the median steps/s of each code with its range; the ratio of
//! the medians (dem over LAMMPS) and the median of the rounds' ratios; each code's
//! speed-up from the first count to the last; grain-steps/s per core; `dem`'s
//! bytes/grain; the tuning table. `--out FILE` replaces this task's section of the
//! results file (see [`crate::results`]).

use anyhow::{Context, Result, bail, ensure};
use dem_analysis::median;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The task's options.
#[derive(Debug, Clone, PartialEq)]
struct Options {
    state: Option<PathBuf>,
    rounds: usize,
    steps: u64,
    warmup: u64,
    counts: Vec<usize>,
    lmp: String,
    out: Option<PathBuf>,
    tune: bool,
    skins: Vec<f64>,
    tune_steps: u64,
    /// `--ranks`: `dem` split over MPI ranks beside one process on as many threads.
    ranks: bool,
}

/// How LAMMPS is run: its neighbor style, skin and (with `multi`) whether ghosts are
/// reduced per size collection.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LammpsConfig {
    /// `multi` (true) or `bin`.
    multi: bool,
    skin: f64,
    /// `comm_modify … reduce/multi` (only with `multi`).
    reduce: bool,
}

impl LammpsConfig {
    /// The configuration `--no-tune` uses, and the input's defaults.
    const DEFAULT: Self = Self {
        multi: true,
        skin: 0.4,
        reduce: true,
    };

    /// The configurations the tuning pass times: `multi` with `reduce/multi` and `bin`
    /// at every skin, and `multi` without `reduce/multi` at the default skin.
    fn candidates(skins: &[f64]) -> Vec<Self> {
        let mut all = Vec::new();
        for &skin in skins {
            all.push(Self {
                multi: true,
                skin,
                reduce: true,
            });
            all.push(Self {
                multi: false,
                skin,
                reduce: false,
            });
        }
        all.push(Self {
            reduce: false,
            ..Self::DEFAULT
        });
        all
    }

    /// The `-var` arguments of `in.shear_bench`.
    fn vars(&self) -> [String; 9] {
        let v = |s: &str| s.to_string();
        [
            v("-var"),
            v("nstyle"),
            v(if self.multi { "multi" } else { "bin" }),
            v("-var"),
            v("skin"),
            self.skin.to_string(),
            v("-var"),
            v("reduce"),
            v(if self.reduce { "yes" } else { "no" }),
        ]
    }
}

impl std::fmt::Display for LammpsConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let style = if self.multi { "multi" } else { "bin" };
        write!(f, "`neighbor {} {style}`", self.skin)?;
        if self.multi {
            let reduce = if self.reduce { " reduce/multi" } else { "" };
            write!(f, " + `comm_modify mode multi vel yes{reduce}`")?;
        }
        Ok(())
    }
}

impl Default for Options {
    fn default() -> Self {
        Self {
            state: None,
            rounds: 9,
            steps: 3000,
            warmup: 300,
            counts: vec![1, 2],
            lmp: "lmp".into(),
            out: None,
            tune: true,
            skins: vec![0.3, 0.4, 0.6, 0.8, 1.0],
            tune_steps: 1000,
            ranks: false,
        }
    }
}

/// The shear rate γ̇ t_col both codes run at: `dem bench`'s, from the embedded default
/// study (checked against what it prints), handed to LAMMPS's input.
const RATE_TCOL: &str = "2.4e-3";

const USAGE: &str = "usage: cargo xtask versus-lammps [--state FILE.data|FILE.dem] [--rounds R (9)] [--steps N (3000)] [--warmup W (300)] [--counts 1,2] [--lmp PATH (lmp)] [--out RESULTS.md] [--no-tune] [--skins 0.3,0.4,0.6,0.8,1.0] [--tune-steps N (1000)] [--ranks]";

fn value<'a>(it: &mut impl Iterator<Item = &'a String>, flag: &str) -> Result<&'a String> {
    it.next()
        .with_context(|| format!("{flag} needs a value\n{USAGE}"))
}

fn positive<T: std::str::FromStr + PartialOrd + Default>(text: &str, flag: &str) -> Result<T> {
    let v: T = text
        .parse()
        .ok()
        .with_context(|| format!("{flag}: {text:?} is not a positive integer"))?;
    ensure!(
        v > T::default(),
        "{flag}: {text:?}; allowed: a positive integer"
    );
    Ok(v)
}

fn parse_options(args: &[String]) -> Result<Options> {
    let mut o = Options::default();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--state" => o.state = Some(value(&mut it, a)?.into()),
            "--rounds" => o.rounds = positive(value(&mut it, a)?, a)?,
            "--steps" => o.steps = positive(value(&mut it, a)?, a)?,
            "--warmup" => {
                o.warmup = value(&mut it, a)?.parse().with_context(|| {
                    format!("--warmup takes a number of steps (0 or more)\n{USAGE}")
                })?
            }
            "--counts" => {
                let text = value(&mut it, a)?;
                o.counts = text
                    .split(',')
                    .map(|c| positive::<usize>(c.trim(), "--counts"))
                    .collect::<Result<_>>()?;
                ensure!(
                    o.counts.iter().all(|&c| c <= 1024),
                    "--counts {text:?}: at most 1024 ranks or threads"
                );
            }
            "--lmp" => o.lmp = value(&mut it, a)?.clone(),
            "--out" => o.out = Some(value(&mut it, a)?.into()),
            "--no-tune" => o.tune = false,
            "--ranks" => o.ranks = true,
            "--tune-steps" => o.tune_steps = positive(value(&mut it, a)?, a)?,
            "--skins" => {
                let text = value(&mut it, a)?;
                o.skins = text
                    .split(',')
                    .map(|c| {
                        c.trim()
                            .parse::<f64>()
                            .ok()
                            .filter(|s| s.is_finite() && *s > 0.0 && *s <= 5.0)
                            .with_context(|| {
                                format!("--skins {text:?}: {c:?}; allowed: numbers in (0, 5]")
                            })
                    })
                    .collect::<Result<_>>()?;
                ensure!(!o.skins.is_empty(), "--skins: at least one skin");
            }
            other => bail!("versus-lammps: unknown option {other:?}\n{USAGE}"),
        }
    }
    ensure!(!o.counts.is_empty(), "--counts: at least one count");
    if o.ranks {
        ensure!(
            o.counts.iter().all(|&c| c > 1),
            "--ranks compares runs split over P ranks: give --counts of 2 or more (e.g. --counts 2)"
        );
    }
    Ok(o)
}

/// The timed loop of a LAMMPS log: its last `Loop time of S on P procs for K steps
/// with N atoms` line, as (seconds, steps, atoms).
fn lammps_loop(log: &str) -> Option<(f64, u64, u64)> {
    let line = log.lines().rev().find(|l| l.starts_with("Loop time of"))?;
    let w: Vec<&str> = line.split_whitespace().collect();
    // Loop time of S on P procs for K steps with N atoms
    let seconds = w.get(3)?.parse().ok()?;
    let steps = w.get(8)?.parse().ok()?;
    let atoms = w.get(11)?.parse().ok()?;
    Some((seconds, steps, atoms))
}

/// The value of `dem bench`'s last line `name: X`.
fn bench_line(output: &str, name: &str) -> Option<f64> {
    let prefix = format!("{name}: ");
    output
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix(&prefix))
        .and_then(|v| v.trim().parse().ok())
}

/// The shear rate `dem bench` reports in its first line (`gamma_dot t_col = X (...)`).
fn bench_rate_tcol(output: &str) -> Option<f64> {
    output
        .split("gamma_dot t_col = ")
        .nth(1)
        .and_then(|t| t.split([' ', ',', '(']).next())
        .and_then(|t| t.parse().ok())
}

/// One round's figures: steps/s of LAMMPS and of `dem`, one per count.
#[derive(Debug, Clone, PartialEq)]
struct Round {
    lammps: Vec<f64>,
    dem: Vec<f64>,
}

/// The smallest and the largest of `values`.
fn range(values: &[f64]) -> (f64, f64) {
    values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

/// The table and its summary, as Markdown.
fn report(
    o: &Options,
    grains: u64,
    rounds: &[Round],
    bytes_per_grain: f64,
    configs: &[LammpsConfig],
) -> String {
    let mut s = String::new();
    let counts = &o.counts;
    let _ = writeln!(
        s,
        "{grains} grains, {} alternated rounds of {} timed steps after {} warm-up steps; LAMMPS on P ranks, dem on P threads\n",
        rounds.len(),
        o.steps,
        o.warmup
    );
    for (c, config) in counts.iter().zip(configs) {
        let _ = writeln!(s, "- LAMMPS on {c}: {config}");
    }
    s.push('\n');
    let mut header = String::from("| round |");
    let mut rule = String::from("|---|");
    for c in counts {
        let _ = write!(header, " LAMMPS {c} |");
        rule.push_str("---|");
    }
    for c in counts {
        let _ = write!(header, " dem {c} |");
        rule.push_str("---|");
    }
    let _ = writeln!(s, "{header}\n{rule}");
    for (r, round) in rounds.iter().enumerate() {
        let _ = write!(s, "| {} |", r + 1);
        for v in round.lammps.iter().chain(&round.dem) {
            let _ = write!(s, " {v:.1} |");
        }
        s.push('\n');
    }
    // per count, each code's steps/s over the rounds
    let columns = |pick: fn(&Round) -> &Vec<f64>| -> Vec<Vec<f64>> {
        (0..counts.len())
            .map(|k| rounds.iter().map(|r| pick(r)[k]).collect())
            .collect()
    };
    let (lammps, dem) = (columns(|r| &r.lammps), columns(|r| &r.dem));
    let _ = write!(s, "| median |");
    for v in lammps.iter().chain(&dem) {
        let _ = write!(s, " {:.1} |", median(v));
    }
    s.push_str("\n\n");
    // (median over the rounds of a / b, round by round)
    let ratios =
        |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x / y).collect() };
    for (k, c) in counts.iter().enumerate() {
        let (l, d) = (median(&lammps[k]), median(&dem[k]));
        let per_round = ratios(&dem[k], &lammps[k]);
        let ((dl, dh), (ll, lh), (lo, hi)) = (range(&dem[k]), range(&lammps[k]), range(&per_round));
        let per_core = |rate: f64| rate * grains as f64 / *c as f64;
        let _ = writeln!(
            s,
            "- {c} {}: dem {d:.1} steps/s (range {dl:.1}-{dh:.1}), LAMMPS {l:.1} ({ll:.1}-{lh:.1}): **{:.2}x** as a ratio of medians, rounds' ratios {lo:.2}-{hi:.2} (median {:.2}); grain-steps/s per core {:.3e} against {:.3e}",
            if *c == 1 { "core" } else { "cores" },
            d / l,
            median(&per_round),
            per_core(d),
            per_core(l),
        );
    }
    if counts.len() > 1 {
        let last = counts.len() - 1;
        let speed_up = |v: &[Vec<f64>]| {
            (
                median(&v[last]) / median(&v[0]),
                median(&ratios(&v[last], &v[0])),
            )
        };
        let ((d, dr), (l, lr)) = (speed_up(&dem), speed_up(&lammps));
        let _ = writeln!(
            s,
            "- speed-up from {} to {}: dem {d:.2}x (rounds' median {dr:.2}), LAMMPS {l:.2}x ({lr:.2})",
            counts[0], counts[last]
        );
    }
    let _ = writeln!(s, "- dem bytes/grain: {bytes_per_grain:.1}");
    s
}

/// The workspace's root (this crate's parent).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

fn run_checked(cmd: &mut Command, what: &str) -> Result<String> {
    let out = cmd
        .output()
        .with_context(|| format!("could not start {what} ({cmd:?})"))?;
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        let tail: Vec<&str> = text.lines().rev().take(15).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        bail!("{what} failed ({}):\n{}", out.status, tail.join("\n"));
    }
    Ok(text)
}

/// The data file both codes read: `--state` when it is one, else the state exported
/// with `dem convert` (the benchmark state built first when missing).
fn data_file(o: &Options, dem: &Path, work: &Path) -> Result<PathBuf> {
    let state = match &o.state {
        Some(p) => p.clone(),
        None => {
            let p = root().join("target/bench-state/sheared13147.ckpt");
            if !p.is_file() {
                eprintln!(
                    "versus-lammps: building the benchmark state {} (the shear_bench example: preparation and a strain of 1, some minutes)",
                    p.display()
                );
                run_checked(
                    cargo().current_dir(root()).args([
                        "run",
                        "--release",
                        "-p",
                        "dem-contact",
                        "--example",
                        "shear_bench",
                        "--",
                        "1",
                    ]),
                    "the shear_bench example",
                )?;
            }
            p
        }
    };
    let is_data = matches!(
        state.extension().and_then(|e| e.to_str()),
        Some("data" | "lmp")
    );
    if is_data {
        return Ok(state.canonicalize()?);
    }
    let data = work.join("state.data");
    run_checked(
        Command::new(dem).arg("convert").arg(&state).arg(&data),
        "dem convert",
    )?;
    Ok(data)
}

/// The tuning table: every configuration's best steps/s per rank count (Markdown), the
/// fastest of each count in bold.
fn tuning_table(counts: &[usize], candidates: &[LammpsConfig], best: &[Vec<f64>]) -> String {
    let mut s = String::from("| LAMMPS configuration |");
    let mut rule = String::from("|---|");
    for c in counts {
        let _ = write!(s, " {c} rank{} |", if *c == 1 { "" } else { "s" });
        rule.push_str("---|");
    }
    let _ = writeln!(s, "\n{rule}");
    let fastest: Vec<usize> = (0..counts.len())
        .map(|k| argmax(candidates.iter().enumerate().map(|(i, _)| best[i][k])))
        .collect();
    for (i, config) in candidates.iter().enumerate() {
        let _ = write!(s, "| {config} |");
        for (k, f) in fastest.iter().enumerate() {
            if *f == i {
                let _ = write!(s, " **{:.1}** |", best[i][k]);
            } else {
                let _ = write!(s, " {:.1} |", best[i][k]);
            }
        }
        s.push('\n');
    }
    s
}

/// The index of the largest value (the first of equal ones; 0 when empty).
fn argmax(values: impl Iterator<Item = f64>) -> usize {
    values
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |(bi, bv), (i, v)| {
            if v > bv { (i, v) } else { (bi, bv) }
        })
        .0
}

/// LAMMPS's steps/s on `ranks` ranks in `config` for `steps` timed steps, and its atom
/// count.
fn lammps_rate(
    o: &Options,
    data: &Path,
    ranks: usize,
    config: LammpsConfig,
    steps: u64,
    log: &Path,
) -> Result<(f64, u64)> {
    let dir = root().join("bench/lammps");
    let mut cmd = if ranks == 1 {
        Command::new(&o.lmp)
    } else {
        let mut c = Command::new("mpirun");
        c.args(["--allow-run-as-root", "--oversubscribe", "-np"])
            .arg(ranks.to_string())
            .arg(&o.lmp);
        c
    };
    cmd.current_dir(&dir)
        .env("OMP_NUM_THREADS", "1")
        .args(["-in", "in.shear_bench", "-screen", "none", "-log"])
        .arg(log)
        .arg("-var")
        .arg("data")
        .arg(data)
        .args(config.vars())
        .args(["-var", "rate", RATE_TCOL])
        .args(["-var", "warmup", &o.warmup.to_string()])
        .args(["-var", "nsteps", &steps.to_string()]);
    run_checked(&mut cmd, &format!("LAMMPS on {ranks} ranks"))?;
    let text = std::fs::read_to_string(log)
        .with_context(|| format!("LAMMPS wrote no log at {}", log.display()))?;
    let (seconds, ran, atoms) = lammps_loop(&text)
        .with_context(|| format!("no `Loop time of` line in {}", log.display()))?;
    ensure!(
        ran == steps && seconds > 0.0,
        "{}: the timed loop ran {ran} steps in {seconds} s, expected {steps} steps",
        log.display(),
    );
    Ok((ran as f64 / seconds, atoms))
}

/// `dem bench`'s steps/s and bytes/grain on `threads` threads.
fn dem_rate(o: &Options, dem: &Path, data: &Path, threads: usize) -> Result<(f64, f64)> {
    let (rate, bytes, _) = dem_bench(o, dem, data, DemRun::Threads(threads, None))?;
    Ok((rate, bytes))
}

/// How `dem bench` runs: one process on a number of threads, or split over a number
/// of MPI ranks of one thread each; either with a study file (for the order of
/// summation).
#[derive(Debug, Clone, Copy)]
enum DemRun<'a> {
    Threads(usize, Option<&'a Path>),
    Ranks(usize, Option<&'a Path>),
}

/// `dem bench`'s steps/s, bytes/grain and state checksum.
fn dem_bench(o: &Options, dem: &Path, data: &Path, how: DemRun<'_>) -> Result<(f64, f64, String)> {
    let mut cmd = match how {
        DemRun::Threads(..) => Command::new(dem),
        DemRun::Ranks(ranks, _) => {
            let mut c = Command::new("mpirun");
            c.args(["--allow-run-as-root", "--oversubscribe", "-np"])
                .arg(ranks.to_string())
                .arg(dem);
            c
        }
    };
    let threads = match how {
        DemRun::Threads(t, _) => t,
        DemRun::Ranks(..) => 1,
    };
    cmd.arg("bench")
        .arg("--state")
        .arg(data)
        .args(["--steps", &o.steps.to_string()])
        .args(["--warmup", &o.warmup.to_string()])
        .args(["--threads", &threads.to_string()]);
    if let DemRun::Threads(_, Some(study)) | DemRun::Ranks(_, Some(study)) = how {
        cmd.arg("--config").arg(study);
    }
    let text = run_checked(&mut cmd, &format!("dem bench ({how:?})"))?;
    let checksum = text
        .lines()
        .find_map(|l| l.strip_prefix("state checksum: "))
        .unwrap_or("none")
        .to_string();
    let rate_tcol = bench_rate_tcol(&text);
    ensure!(
        rate_tcol == RATE_TCOL.parse().ok(),
        "dem bench ran at gamma_dot t_col = {rate_tcol:?}, LAMMPS at {RATE_TCOL}: the default study's rate changed, update RATE_TCOL"
    );
    let rate = bench_line(&text, "steps/s").context("dem bench printed no `steps/s:` line")?;
    let bytes =
        bench_line(&text, "bytes/grain").context("dem bench printed no `bytes/grain:` line")?;
    Ok((rate, bytes, checksum))
}

/// `--ranks`: per rank count P, alternated rounds of LAMMPS on P ranks, `dem` as one
/// process on P threads (summed by block, the default, and by partner) and `dem` split
/// over P ranks of one thread, summed by partner (the split default: bitwise the state
/// of the by-partner process run, and the checksums are compared every round) and by
/// block. Returns the Markdown report.
fn ranks_mode(
    o: &Options,
    dem: &Path,
    data: &Path,
    work: &Path,
    configs: &[LammpsConfig],
) -> Result<String> {
    let partner = work.join("by_partner.toml");
    std::fs::write(&partner, "[engine]\nsummation = \"by_partner\"\n")?;
    let block = work.join("by_block.toml");
    std::fs::write(&block, "[engine]\nsummation = \"by_block\"\n")?;
    // per count: LAMMPS, dem by block, dem by partner, dem split by partner, dem split
    // by block
    let mut rates = vec![std::array::from_fn::<Vec<f64>, 5, _>(|_| Vec::new()); o.counts.len()];
    let mut grains = 0;
    for r in 0..o.rounds {
        for (k, &c) in o.counts.iter().enumerate() {
            let mut order = [0usize, 1, 2, 3, 4];
            order.rotate_left(r % 5);
            let mut sums = (String::new(), String::new());
            let mut line = [0.0f64; 5];
            for which in order {
                line[which] = match which {
                    0 => {
                        let log = work.join(format!("ranks_round{}_np{c}.log", r + 1));
                        let (rate, atoms) = lammps_rate(o, data, c, configs[k], o.steps, &log)?;
                        grains = atoms;
                        rate
                    }
                    1 => dem_bench(o, dem, data, DemRun::Threads(c, None))?.0,
                    2 => {
                        let (rate, _, sum) =
                            dem_bench(o, dem, data, DemRun::Threads(c, Some(&partner)))?;
                        sums.0 = sum;
                        rate
                    }
                    3 => {
                        let (rate, _, sum) = dem_bench(o, dem, data, DemRun::Ranks(c, None))?;
                        sums.1 = sum;
                        rate
                    }
                    _ => dem_bench(o, dem, data, DemRun::Ranks(c, Some(&block)))?.0,
                };
            }
            ensure!(
                sums.0 == sums.1,
                "round {}: dem on {c} ranks ended in state {} but one process summing by partner in {}: the split run is not bitwise the same",
                r + 1,
                sums.1,
                sums.0
            );
            println!(
                "round {}/{}, P = {c}: steps/s LAMMPS {:.1}, dem 1x{c} by block {:.1}, by partner {:.1}, dem {c}x1 ranks by partner {:.1} (checksum {} on both), by block {:.1}",
                r + 1,
                o.rounds,
                line[0],
                line[1],
                line[2],
                line[3],
                sums.1,
                line[4]
            );
            for (v, x) in rates[k].iter_mut().zip(line) {
                v.push(x);
            }
        }
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{grains} grains, {} rounds of {} timed steps after {} warm-up steps, the five runs of each round in a rotating order; dem split over P ranks of 1 thread each (MPI; forces summed by partner, the split default, bitwise the same on any rank count, or by block, as `engine.summation = \"by_block\"` sets) beside one process on P threads\n",
        o.rounds, o.steps, o.warmup
    );
    let _ = writeln!(
        s,
        "| P | LAMMPS P ranks | dem 1 x P threads (by block) | dem 1 x P threads (by partner) | dem P ranks x 1 thread (by partner) | dem P ranks x 1 thread (by block) | split by partner / 1 x P by block | split by partner / 1 x P by partner | split by block / 1 x P by block | split by partner / LAMMPS | split by block / LAMMPS |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for (k, &c) in o.counts.iter().enumerate() {
        let m: Vec<f64> = rates[k].iter().map(|v| median(v)).collect();
        let _ = writeln!(
            s,
            "| {c} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.3} | {:.3} | {:.3} | {:.2} | {:.2} |",
            m[0],
            m[1],
            m[2],
            m[3],
            m[4],
            m[3] / m[1],
            m[3] / m[2],
            m[4] / m[1],
            m[3] / m[0],
            m[4] / m[0]
        );
    }
    let _ = writeln!(
        s,
        "\nMedians over the rounds (steps/s); the ratios are ratios of medians. LAMMPS in its configuration of the tuning pass: {}. The split run's state checksum (by partner) equalled the by-partner process run's in every round.",
        o.counts
            .iter()
            .zip(configs)
            .map(|(c, cfg)| format!("{c} ranks {cfg}"))
            .collect::<Vec<_>>()
            .join("; ")
    );
    Ok(s)
}

/// Runs the task.
pub fn run(args: &[String]) -> Result<()> {
    let o = parse_options(args)?;
    // LAMMPS first: a missing LAMMPS is reported before anything is built
    let version = Command::new(&o.lmp).arg("-h").output();
    let version = match version {
        Ok(out) if out.status.success() => String::from_utf8_lossy(&out.stdout)
            .lines()
            .find(|l| l.starts_with("Large-scale"))
            .unwrap_or("LAMMPS")
            .trim()
            .to_string(),
        _ => bail!(
            "LAMMPS not found as {:?} (--lmp PATH); on Debian or Ubuntu: apt-get install -y lammps openmpi-bin",
            o.lmp
        ),
    };
    if o.counts.iter().any(|&c| c > 1) {
        ensure!(
            Command::new("mpirun").arg("--version").output().is_ok(),
            "mpirun not found (needed for more than one LAMMPS rank): apt-get install -y openmpi-bin"
        );
    }
    if let Some(p) = &o.state {
        ensure!(p.is_file(), "--state {}: no such file", p.display());
    }
    eprintln!("versus-lammps: building dem (release)");
    let mut build = cargo();
    build
        .current_dir(root())
        .args(["build", "--release", "-p", "dem-cli"]);
    if o.ranks {
        // (the same binary runs as one process when not started by mpirun)
        build.args(["--features", "mpi"]);
    }
    run_checked(&mut build, "cargo build -p dem-cli")?;
    let dem = crate::release_dem(&root());
    let work = root().join("target/versus-lammps");
    std::fs::create_dir_all(&work)?;
    let data = data_file(&o, &dem, &work)?;
    println!("LAMMPS: {version}; state: {}", data.display());
    let (configs, tuning) = if o.tune {
        let candidates = LammpsConfig::candidates(&o.skins);
        let mut best = vec![vec![0.0_f64; o.counts.len()]; candidates.len()];
        for pass in 0..2 {
            for (k, &c) in o.counts.iter().enumerate() {
                // the second pass in the reverse order, so that a drift of the machine's
                // speed does not favour the configurations timed first
                let order: Vec<usize> = if pass == 0 {
                    (0..candidates.len()).collect()
                } else {
                    (0..candidates.len()).rev().collect()
                };
                for i in order {
                    let log = work.join(format!("tune{pass}_np{c}_{i}.log"));
                    let (rate, _) = lammps_rate(&o, &data, c, candidates[i], o.tune_steps, &log)?;
                    best[i][k] = best[i][k].max(rate);
                    println!(
                        "tune {}/2, {c} rank(s): {} {rate:.1} steps/s",
                        pass + 1,
                        candidates[i]
                    );
                }
            }
        }
        let table = tuning_table(&o.counts, &candidates, &best);
        let chosen: Vec<LammpsConfig> = (0..o.counts.len())
            .map(|k| candidates[argmax(best.iter().map(|b| b[k]))])
            .collect();
        println!(
            "\nLAMMPS tuning (best of 2 runs of {} steps, steps/s):\n{table}",
            o.tune_steps
        );
        let largest = o.skins.iter().copied().fold(0.0_f64, f64::max);
        let smallest = o.skins.iter().copied().fold(f64::INFINITY, f64::min);
        let mut table = table;
        for (k, c) in chosen.iter().enumerate() {
            // a best skin at an end of the range tried may not be LAMMPS's best
            let edge = if c.skin >= largest && largest > smallest {
                Some(("largest", "larger"))
            } else if c.skin <= smallest && largest > smallest {
                Some(("smallest", "smaller"))
            } else {
                None
            };
            if let Some((end, beyond)) = edge {
                let line = format!(
                    "\nNote: on {} rank(s) the fastest skin is the {end} tried ({}); a {beyond} one (--skins) may be faster still.\n",
                    o.counts[k], c.skin
                );
                eprint!("{line}");
                table.push_str(&line);
            }
        }
        (chosen, Some(table))
    } else {
        (vec![LammpsConfig::DEFAULT; o.counts.len()], None)
    };
    if o.ranks {
        let table = ranks_mode(&o, &dem, &data, &work, &configs)?;
        println!("\n{table}");
        if let Some(out) = &o.out {
            let mut body = format!(
                "## dem split over MPI ranks against one process and LAMMPS (`cargo xtask versus-lammps --ranks`)\n\n{}, {}; LAMMPS: {version}; state: {}\n\n{table}",
                machine(),
                today(),
                data.file_name().map_or("?".into(), |n| n.to_string_lossy())
            );
            if let Some(t) = tuning {
                let _ = write!(
                    body,
                    "\nLAMMPS tuning on this state (best of 2 runs of {} steps each, steps/s):\n\n{t}",
                    o.tune_steps
                );
            }
            let section = format!(
                "versus-lammps-ranks-{grains_tag}",
                grains_tag = state_tag(&data)
            );
            crate::results::write_section(out, &section, &body)?;
            println!("written to {} (section {section})", out.display());
        }
        return Ok(());
    }
    let mut rounds = Vec::with_capacity(o.rounds);
    let (mut grains, mut bytes) = (0, 0.0);
    for r in 0..o.rounds {
        let mut round = Round {
            lammps: vec![0.0; o.counts.len()],
            dem: vec![0.0; o.counts.len()],
        };
        for code in 0..2 {
            // odd rounds (1, 3, ...) LAMMPS first, even ones dem first
            let lammps_now = (code == 0) == (r % 2 == 0);
            for (k, &c) in o.counts.iter().enumerate() {
                if lammps_now {
                    let log = work.join(format!("round{}_np{c}.log", r + 1));
                    let (rate, atoms) = lammps_rate(&o, &data, c, configs[k], o.steps, &log)?;
                    (round.lammps[k], grains) = (rate, atoms);
                } else {
                    (round.dem[k], bytes) = dem_rate(&o, &dem, &data, c)?;
                }
            }
        }
        let cells: Vec<String> = o
            .counts
            .iter()
            .enumerate()
            .map(|(k, c)| {
                format!(
                    "{c}: LAMMPS {:.1}, dem {:.1}",
                    round.lammps[k], round.dem[k]
                )
            })
            .collect();
        println!("round {}/{}: steps/s {}", r + 1, o.rounds, cells.join("; "));
        rounds.push(round);
    }
    let table = report(&o, grains, &rounds, bytes, &configs);
    println!("\n{table}");
    if let Some(out) = &o.out {
        let mut body = format!(
            "## dem against LAMMPS (`cargo xtask versus-lammps`)\n\n{}, {}; LAMMPS: {version}\n\n{table}",
            machine(),
            today()
        );
        if let Some(t) = tuning {
            let _ = write!(
                body,
                "\nLAMMPS tuning on this state (best of 2 runs of {} steps each, steps/s; the fastest per rank count, in bold, is the one timed above):\n\n{t}",
                o.tune_steps
            );
        }
        crate::results::write_section(out, "versus-lammps", &body)?;
        println!("written to {} (section versus-lammps)", out.display());
    }
    Ok(())
}

/// A short name of the state for a results section: the grains of its data file
/// (its `N atoms` line), else its file name.
fn state_tag(data: &Path) -> String {
    std::fs::read_to_string(data)
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.trim_end().ends_with(" atoms"))
                .and_then(|l| l.split_whitespace().next().map(str::to_string))
        })
        .unwrap_or_else(|| {
            data.file_stem()
                .map_or("state".into(), |n| n.to_string_lossy().into_owned())
        })
}

/// The machine, for the results file: CPU model and core count.
fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, usize::from);
    format!("{cores} cores of {model}")
}

/// Today's date (UTC, from `date`), or `unknown date`.
fn today() -> String {
    Command::new("date")
        .args(["-u", "+%Y-%m-%d"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .filter(|d| !d.is_empty())
        .unwrap_or_else(|| "unknown date".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn options_and_their_errors() {
        assert_eq!(parse_options(&[]).unwrap(), Options::default());
        let o = parse_options(&args("--rounds 3 --steps 500 --warmup 0 --counts 1,2,4")).unwrap();
        assert_eq!((o.rounds, o.steps, o.warmup), (3, 500, 0));
        assert_eq!(o.counts, vec![1, 2, 4]);
        for (bad, says) in [
            ("--rounds 0", "positive integer"),
            ("--steps x", "not a positive integer"),
            ("--counts 1,0", "positive integer"),
            ("--counts 1,2000", "at most 1024"),
            ("--rounds", "needs a value"),
            ("--threads 2", "unknown option"),
            ("--skins 0.4,-1", "allowed: numbers in (0, 5]"),
            ("--tune-steps 0", "positive integer"),
        ] {
            let e = parse_options(&args(bad)).unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn reads_lammps_loop_and_bench_lines() {
        let log = "Loop time of 1.5 on 1 procs for 300 steps with 13147 atoms\n\nstuff\nLoop time of 10.25 on 2 procs for 3000 steps with 13147 atoms\n\n88.1% CPU use";
        assert_eq!(lammps_loop(log), Some((10.25, 3000, 13147)));
        assert_eq!(lammps_loop("no loop here"), None);
        let bench =
            "timed 3000 steps\nsteps/s: 812.5\ngrain-steps/s: 1.0682e7\nbytes/grain: 391.6\n";
        assert_eq!(bench_line(bench, "steps/s"), Some(812.5));
        assert_eq!(bench_line(bench, "bytes/grain"), Some(391.6));
        assert_eq!(bench_line(bench, "missing"), None);
        let head = "bench: 13147 grains, box [54.241, 54.241, 54.241], neighbor hierarchical grid, 2 threads, gamma_dot t_col = 2.4e-3 (v_aff = 5.3674e2), 200 warm-up";
        assert_eq!(bench_rate_tcol(head), Some(2.4e-3));
        assert_eq!(bench_rate_tcol(head), RATE_TCOL.parse().ok());
        assert_eq!(bench_rate_tcol("no rate"), None);
    }

    #[test]
    fn report_gives_ratios_of_medians() {
        let o = Options {
            rounds: 3,
            ..Options::default()
        };
        let rounds = [
            Round {
                lammps: vec![100.0, 150.0],
                dem: vec![300.0, 600.0],
            },
            Round {
                lammps: vec![200.0, 300.0],
                dem: vec![500.0, 900.0],
            },
            Round {
                lammps: vec![150.0, 250.0],
                dem: vec![400.0, 800.0],
            },
        ];
        let s = report(&o, 1000, &rounds, 391.6, &[LammpsConfig::DEFAULT; 2]);
        assert!(
            s.contains(
                "LAMMPS on 2: `neighbor 0.4 multi` + `comm_modify mode multi vel yes reduce/multi`"
            ),
            "{s}"
        );
        // 1 core: medians 400 / 150 = 2.67; rounds' ratios 3, 2.5, 2.67 (median 2.67)
        assert!(s.contains("**2.67x**"), "{s}");
        assert!(s.contains("rounds' ratios 2.50-3.00 (median 2.67)"), "{s}");
        // 2 cores: 800 / 250 = 3.20; speed-ups 800/400 = 2.00 and 250/150 = 1.67
        assert!(s.contains("**3.20x**"), "{s}");
        assert!(s.contains("dem 2.00x"), "{s}");
        assert!(s.contains("LAMMPS 1.67x"), "{s}");
        // per core on 2 cores: 800 * 1000 / 2
        assert!(s.contains("4.000e5"), "{s}");
        assert!(
            s.contains("| median | 150.0 | 250.0 | 400.0 | 800.0 |"),
            "{s}"
        );
        assert!(s.contains("bytes/grain: 391.6"), "{s}");
    }

    #[test]
    fn tuning_covers_both_styles_and_marks_the_fastest() {
        let c = LammpsConfig::candidates(&[0.3, 0.4]);
        assert_eq!(c.len(), 5);
        assert!(c.iter().any(|x| !x.multi && x.skin == 0.3));
        assert!(c.iter().any(|x| x.multi && !x.reduce && x.skin == 0.4));
        assert_eq!(
            LammpsConfig::DEFAULT.vars().join(" "),
            "-var nstyle multi -var skin 0.4 -var reduce yes"
        );
        let best = vec![
            vec![100.0, 300.0],
            vec![120.0, 200.0],
            vec![90.0, 310.0],
            vec![80.0, 100.0],
            vec![95.0, 250.0],
        ];
        let t = tuning_table(&[1, 2], &c, &best);
        assert!(
            t.contains("| `neighbor 0.3 bin` | **120.0** | 200.0 |"),
            "{t}"
        );
        assert!(t.contains("| 90.0 | **310.0** |"), "{t}");
        assert_eq!(argmax([1.0, 3.0, 3.0, 2.0].into_iter()), 1);
    }
}
