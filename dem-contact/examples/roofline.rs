//! How far each phase of a step of the paper's 13147-grain system under shear is from
//! its own bound (issue 25's roofline), on one thread.
//!
//! 1. The machine's peaks, measured here: triad bandwidth `a = b + s c` with arrays that
//!    fit L2, L3 and only main memory; the throughput of `sqrt`, of division and of
//!    multiply-adds on arrays of `f64` as wide as the pair law's batches (`PAIR_LANES`), one thread.
//! 2. What one item of each phase costs, counted from the code (the constants below, with
//!    where they come from): for the pair pass per candidate (screening) and per contact
//!    (geometry, gather, law, scatter), for the gather and the drift per grain.
//! 3. The phases' measured time per item on the cached benchmark state (run
//!    `shear_bench` once to build it), beside the bound: the largest of the compute time
//!    (flops at the multiply-add peak, square roots and divisions at theirs) and the data
//!    time (bytes at the bandwidth of the cache level the grains' arrays live in).
//!
//! `cargo run --release -p dem-contact --example roofline [steps]`; prints a markdown
//! table. The figures are the machine's and the moment's: a shared machine gives noisy
//! peaks (the best of several rounds is kept for them).

mod bench_state;

use bench_state::Ckpt;
use dem_io::checkpoint::read_file;
use std::hint::black_box;
use std::time::Instant;

/// What one item of a phase costs, counted from the code.
struct Cost {
    /// Floating-point additions and multiplications (no fused multiply-adds: Rust keeps
    /// them apart).
    flops: f64,
    /// Square roots.
    sqrts: f64,
    /// Divisions.
    divisions: f64,
    /// Bytes read and written.
    bytes: f64,
}

/// One candidate pair screened (`PairInputs::run_keys`): the pair's two indices (8 B),
/// both positions (48 B) and radii (16 B) gathered; the minimum image (two periodic
/// axes: a multiply, a round, a multiply and a subtraction each), the separation (3),
/// its squared length (5), the radius sum and the comparison (2).
const CANDIDATE: Cost = Cost {
    flops: 18.0,
    sqrts: 0.0,
    divisions: 0.0,
    bytes: 72.0,
};

/// One contact through `PendingPairs::flush` and `HertzMindlin::force_batch`: the
/// geometry (distance: a square root; `1/(r R_i R_j)`: a division; the normal, the
/// overlap and its ratio: 11 flops), the law's stages (reduced radius and mass: 7 and a
/// division; Hertz, Tsuji and the slip: 55 and two square roots; the spring's frame
/// update: 30, a division and a square root; the trial force and its check: 19; the
/// torques: 19) and the sums into the grains (12). Data: masses, velocities and spins of
/// both grains gathered (112 B), the spring read and written (48 B), the forces and
/// torques of both grains read and written (192 B).
const CONTACT: Cost = Cost {
    flops: 153.0,
    sqrts: 4.0,
    divisions: 3.0,
    bytes: 352.0,
};

/// One grain through the gather, the second half kick and the next step's first half
/// kick and drift (fused): force and torque read (48 B), velocity, spin and position
/// read and written (144 B), mass and inverse inertia read (16 B), the reference
/// position read for the skin (24 B); the kicks, the global damping and the drift
/// (about 40 flops), no square root but the fastest grain's speed (one, per grain).
const GRAIN: Cost = Cost {
    flops: 40.0,
    sqrts: 1.0,
    divisions: 0.0,
    bytes: 232.0,
};

/// Best seconds of `rounds` runs of `f`.
fn best_of(rounds: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

/// Triad bandwidth in bytes per second over arrays of `len` doubles each.
fn triad(len: usize) -> f64 {
    let b = vec![1.0_f64; len];
    let c = vec![2.0_f64; len];
    let mut a = vec![0.0_f64; len];
    let repeats = (1 << 26) / len.max(1) + 1;
    let s = black_box(0.5);
    let t = best_of(5, || {
        for _ in 0..repeats {
            for ((a, b), c) in a.iter_mut().zip(&b).zip(&c) {
                *a = b + s * c;
            }
            black_box(&mut a);
        }
    });
    (24 * len * repeats) as f64 / t
}

/// Seconds per lane-operation of `op`, applied `depth` times in a row to each of 128
/// independent values (16 registers of 8 lanes in flight, so that the units' throughput,
/// not their latency, is measured).
fn lane_throughput(depth: usize, op: impl Fn(f64) -> f64 + Copy) -> f64 {
    const VALUES: usize = 128;
    const ROUNDS: usize = 20_000;
    let mut x = [0.0_f64; VALUES];
    for (k, v) in x.iter_mut().enumerate() {
        *v = 1.5 + k as f64 * 1e-3;
    }
    let t = best_of(5, || {
        for _ in 0..ROUNDS {
            for v in x.iter_mut() {
                let mut y = *v;
                for _ in 0..depth {
                    y = op(y);
                }
                *v = y;
            }
            black_box(&mut x);
        }
    });
    t / (ROUNDS * VALUES * depth) as f64
}

/// The machine's peaks on one thread.
struct Peaks {
    l2: f64,
    l3: f64,
    memory: f64,
    /// Seconds per lane-operation.
    sqrt: f64,
    division: f64,
    /// Seconds per flop (a multiply and an add per lane-operation measured).
    flop: f64,
}

fn peaks() -> Peaks {
    Peaks {
        // 3 arrays of 40 KiB, of 2.7 MiB and of 128 MiB
        l2: triad(5 * 1024),
        l3: triad(350 * 1024),
        memory: triad(16 * 1024 * 1024),
        // the operations are their own inverse's neighbours, so that values stay finite
        sqrt: lane_throughput(1, |v| v.sqrt() + 0.75),
        division: lane_throughput(1, |v| 1.0 / v + 0.75),
        flop: lane_throughput(8, |v| v * 0.999_999 + 1e-7) / 2.0,
    }
}

/// The bound of one item in seconds: compute or data, the larger, with the data at
/// `bandwidth`; and which one binds.
fn bound(cost: &Cost, p: &Peaks, bandwidth: f64) -> (f64, &'static str) {
    let compute = cost.flops * p.flop + cost.sqrts * p.sqrt + cost.divisions * p.division;
    let data = cost.bytes / bandwidth;
    if compute >= data {
        (compute, "compute")
    } else {
        (data, "data")
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let steps: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(2000);
    let ckpt: Ckpt = read_file(bench_state::path()).map_err(|e| {
        format!("no cached benchmark state ({e}): run the shear_bench example once")
    })?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    pool.install(|| -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let p = peaks();
        let mut sim = bench_state::engine(&ckpt, ckpt.state.settings).map_err(|e| e.to_string())?;
        sim.run(200)?;
        sim.reset_phase_times();
        let rebuilds = sim.counters().rebuilds;
        let t = Instant::now();
        sim.run(steps)?;
        let wall = t.elapsed().as_secs_f64();
        let phases = sim.phase_times();
        let n = sim.grains().len() as f64;
        let candidates = sim.pair_list().len() as f64;
        let contacts = sim.contacts().pairs.len() as f64;
        let rebuilds = sim.counters().rebuilds - rebuilds;
        let per_step = |s: f64| s / steps as f64;
        let ns = |s: f64| s * 1e9;
        println!(
            "machine (1 thread): triad {:.1} GB/s in L2, {:.1} GB/s in L3, {:.1} GB/s from memory; per lane: sqrt {:.3} ns, division {:.3} ns, flop {:.4} ns",
            p.l2 * 1e-9,
            p.l3 * 1e-9,
            p.memory * 1e-9,
            ns(p.sqrt),
            ns(p.division),
            ns(p.flop)
        );
        println!(
            "state: {n} grains, {candidates} candidate pairs, {contacts} contacts, {rebuilds} rebuilds in {steps} steps; {:.1} steps/s on 1 thread",
            steps as f64 / wall
        );
        // the grains' arrays (about 150 B per grain) and the pair arrays (pairs, springs,
        // slots: about 40 B per candidate) fit L3, not L2, at this size
        let working_set = 150.0 * n + 40.0 * candidates;
        let bandwidth = if working_set < 1.0e6 { p.l2 } else { p.l3 };
        println!("working set about {:.1} MB: data at the L3 bandwidth", working_set * 1e-6);
        println!();
        println!("| phase | items per step | measured ns/item | bound ns/item | bound by | measured / bound |");
        println!("|---|---|---|---|---|---|");
        // the pair pass: its time split over candidates and contacts by their bounds
        let pair = per_step(phases.pair - phases.wall);
        let (bc, _) = bound(&CANDIDATE, &p, bandwidth);
        let (bk, kind) = bound(&CONTACT, &p, bandwidth);
        let pair_bound = bc * candidates + bk * contacts;
        println!(
            "| pair pass (candidates + contacts) | {candidates} + {contacts} | {:.2} per contact | {:.2} per contact | {kind} | {:.2} |",
            ns(pair / contacts),
            ns(pair_bound / contacts),
            pair / pair_bound
        );
        println!(
            "| of which screening (bound) | {candidates} | | {:.2} per candidate | {} | |",
            ns(bc),
            bound(&CANDIDATE, &p, bandwidth).1
        );
        let gather = per_step(phases.gather);
        let (bg, kind) = bound(&GRAIN, &p, bandwidth);
        println!(
            "| gather, kicks, drift | {n} | {:.2} | {:.2} | {kind} | {:.2} |",
            ns(gather / n),
            ns(bg),
            gather / n / bg
        );
        let neighbor = phases.neighbor / (rebuilds.max(1) as f64);
        println!(
            "| neighbor (per rebuild, per grain) | {n} every {:.0} steps | {:.1} | (no bound counted) | | |",
            steps as f64 / rebuilds.max(1) as f64,
            ns(neighbor / n)
        );
        println!(
            "| walls (in the pair pass) | {:.0} | {:.1} per step | | | |",
            sim.contacts().walls.len(),
            ns(per_step(phases.wall))
        );
        println!(
            "| whole step | | {:.1} us | {:.1} us (pairs, gather) | | {:.2} |",
            per_step(wall) * 1e6,
            (pair_bound + bg * n) * 1e6,
            per_step(wall) / (pair_bound + bg * n)
        );
        Ok(())
    })
    .map_err(|e| e.to_string())?;
    Ok(())
}
