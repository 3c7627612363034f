//! Developer tasks for the `dem` workspace, run as `cargo xtask <task> [options]`
//! (the alias in `.cargo/config.toml` builds this crate in release).
//!
//! Tasks register themselves in [`TASKS`]; each gets the arguments after its name.

mod bench_neighbors;
mod compare;
mod reconcile;
mod reproduce;
mod results;
mod step_scaling;
mod versus_lammps;

use anyhow::{Result, bail};

/// A developer task: its name, a one-line summary, and the function that runs it.
struct Task {
    name: &'static str,
    summary: &'static str,
    run: fn(&[String]) -> Result<()>,
}

/// Every task, in the order `cargo xtask help` lists them.
const TASKS: &[Task] = &[
    Task {
        name: "bench-neighbors",
        summary: "neighbor schemes x systems table: build/query ns per grain, pairs, contacts, bytes (--quick, --reps N, --large)",
        run: bench_neighbors::run,
    },
    Task {
        name: "compare",
        summary: "the paper's comparative figures from run folders: P, tau and mixing against strain, profiles, window means against the rate with the paper's lines (--out DIR, --window S, DIR...)",
        run: compare::run,
    },
    Task {
        name: "reconcile",
        summary: "the paper's steady P and tau against committed run folders, one hypothesis per column (--window S, --out FILE, DIR...)",
        run: reconcile::run,
    },
    Task {
        name: "reproduce",
        summary: "the paper's figure set at this machine's scale and report.md (--quick, --out DIR, --strain S, --no-large); --campaign runs or resumes the long campaigns of studies/ at low priority",
        run: reproduce::run,
    },
    Task {
        name: "step-scaling",
        summary: "engine cost per grain-step on relaxed packings of N = 13147, 131420 (and 1314942 with --large) under shear",
        run: step_scaling::run,
    },
    Task {
        name: "versus-lammps",
        summary: "dem and LAMMPS at its tuned best side by side on the same state in alternated rounds: steps/s table and ratios (--rounds R, --steps N, --counts 1,2, --state F, --no-tune, --out bench/RESULTS.md)",
        run: versus_lammps::run,
    },
];

/// The release `dem` binary of the workspace at `root`, where cargo put it:
/// `CARGO_TARGET_DIR` when set, else the workspace's `target/`.
pub(crate) fn release_dem(root: &std::path::Path) -> std::path::PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| root.join("target"))
        .join("release/dem")
}

fn usage() -> String {
    let mut s = String::from("usage: cargo xtask <task> [options]\n\ntasks:\n");
    for t in TASKS {
        s.push_str(&format!("  {:<18} {}\n", t.name, t.summary));
    }
    s
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(name) = args.first() else {
        eprint!("{}", usage());
        bail!("no task given");
    };
    if name == "help" || name == "--help" || name == "-h" {
        print!("{}", usage());
        return Ok(());
    }
    match TASKS.iter().find(|t| t.name == name) {
        Some(task) => (task.run)(&args[1..]),
        None => {
            eprint!("{}", usage());
            bail!("unknown task {name:?}")
        }
    }
}
