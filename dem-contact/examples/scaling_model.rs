//! A scaling model of a run split over MPI ranks (issue 21), written from measured
//! inputs, with the assumptions it needs stated:
//!
//! `s/step = t_g · (n + κ · n_ghost) + t_comm`, per rank, where
//! - `t_g` is the engine's time per grain-step on one thread, summed by partner
//!   (measured here on the cached sheared 13147-grain state);
//! - `n = N / R` is a rank's owned grains and `n_ghost` its ghosts, counted by the
//!   engine's rule (a grain to every other rank whose brick lies within its own reach
//!   `2 R_i + skin`) on the paper's systems placed at their density;
//! - `κ` is what a ghost costs relative to an owned grain (its pairs with the owned
//!   grains are computed on both ranks, and it is searched twice at a rebuild),
//!   calibrated from a measured split run (`--calibrate STEPS_PER_S,OWNED,GHOSTS`:
//!   `mpirun -np 2 dem bench`'s steps/s and per-rank owned grains and ghosts);
//! - `t_comm = m · α + b / β + 2 ⌈log2 R⌉ α` per step: `m` messages of the ghost
//!   refresh (the ranks whose bricks lie within reach), `b = 72 B · n_ghost` bytes (a
//!   ghost's position, velocity and spin), an all-reduce of the skin check; the
//!   latency `α` and bandwidth `β` are assumptions (`--latency-us`, `--bandwidth-gbs`).
//!
//! The ghost count of a system too large to place here (1e8 grains) follows from the
//! shell width that the counts of the largest placed system give: ghosts per rank
//! = number density × inner face area of a brick × effective width.
//!
//! `cargo run --release -p dem-contact --example scaling_model -- [--calibrate S,N,G]
//! [--latency-us 2] [--bandwidth-gbs 5]`

// (this example reads the cached state and steps it)
mod bench_state;

use dem_core::decomposition::{ProcessGrid, distance_to_brick};
use dem_core::{Domain, EngineSettings, Grains, Powder, SlabPlacement, Summation, Vec3};
use dem_io::checkpoint::read_file;
use std::time::Instant;

/// The skin of the engine's default settings.
const SKIN: f64 = 0.4;
/// Bytes of a ghost's refresh: position, velocity and spin.
const GHOST_BYTES: f64 = 72.0;

/// The paper's powder placed at φ = 0.6 in a cube of side `l` (unmixed slabs scaled
/// into the cube: the positions stand for the density, which is all a census reads).
fn placed(l: f64) -> Result<(Grains, Domain), Box<dyn std::error::Error>> {
    let powder = Powder::paper();
    let placed = SlabPlacement::default().place(&powder, &powder.counts(l, 0.6), l)?;
    let mut grains = placed.grains;
    let lx = placed.domain.lengths().x;
    for p in grains.position.iter_mut() {
        p.x *= l / lx;
    }
    Ok((grains, Domain::shear_cell(l, l, l, Vec3::zeros())))
}

/// Per rank: ghosts by the engine's first round, and the ranks it sends to.
struct Census {
    ghosts: Vec<usize>,
    messages: Vec<usize>,
}

fn census(grains: &Grains, domain: &Domain, grid: &ProcessGrid) -> Census {
    let ranks = grid.ranks();
    let bricks: Vec<_> = (0..ranks).map(|r| grid.brick(r, domain)).collect();
    let mut ghosts = vec![0usize; ranks];
    let mut links = vec![vec![false; ranks]; ranks];
    for (i, &p) in grains.position.iter().enumerate() {
        let owner = grid.rank_of(p, domain);
        let reach = 2.0 * grains.radius[i] + SKIN;
        for (r, brick) in bricks.iter().enumerate() {
            if r != owner && distance_to_brick(p, *brick, domain) < reach {
                ghosts[r] += 1;
                links[owner][r] = true;
            }
        }
    }
    let messages = links
        .iter()
        .map(|l| l.iter().filter(|&&x| x).count())
        .collect();
    Census { ghosts, messages }
}

fn mean(v: &[usize]) -> f64 {
    v.iter().sum::<usize>() as f64 / v.len().max(1) as f64
}

/// The inner face area of an average brick of `grid` over `domain` (faces between
/// bricks, each counted for both, walls excluded).
fn inner_face_area(grid: &ProcessGrid, domain: &Domain) -> f64 {
    let l = domain.lengths();
    let b = [
        l.x / grid.counts[0] as f64,
        l.y / grid.counts[1] as f64,
        l.z / grid.counts[2] as f64,
    ];
    let faces = |a: usize| {
        let n = grid.counts[a] as f64;
        // periodic axes: two faces per brick once split; z: n − 1 planes over n bricks
        if domain.periodic[a] {
            if n > 1.0 { 2.0 } else { 0.0 }
        } else {
            2.0 * (n - 1.0) / n
        }
    };
    faces(0) * b[1] * b[2] + faces(1) * b[0] * b[2] + faces(2) * b[0] * b[1]
}

struct Model {
    t_grain: f64,
    kappa: f64,
    latency: f64,
    bandwidth: f64,
}

impl Model {
    /// Seconds per step of a rank with `owned` grains, `ghosts` ghosts and `messages`
    /// messages per refresh, on `ranks` ranks: compute and communication.
    fn step(&self, owned: f64, ghosts: f64, messages: f64, ranks: usize) -> (f64, f64) {
        let compute = self.t_grain * (owned + self.kappa * ghosts);
        let reduce = 2.0 * (ranks as f64).log2().ceil().max(0.0) * self.latency;
        let comm = messages * self.latency + GHOST_BYTES * ghosts / self.bandwidth + reduce;
        (compute, comm)
    }
}

fn option(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|k| args.get(k + 1).cloned())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let latency = option(&args, "--latency-us").map_or(Ok(2.0), |s| s.parse())? * 1e-6;
    let bandwidth = option(&args, "--bandwidth-gbs").map_or(Ok(5.0), |s| s.parse())? * 1e9;
    // t_g: one thread, summed by partner, on the sheared benchmark state
    let ckpt: bench_state::Ckpt = read_file(bench_state::path()).map_err(|e| {
        format!("no cached benchmark state ({e}): run the shear_bench example once")
    })?;
    let n = ckpt.state.grains.len();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let mut sim = bench_state::engine(&ckpt, EngineSettings::default())?;
    sim.set_summation(Summation::ByPartner);
    let t_grain = pool.install(|| -> Result<f64, String> {
        sim.run(300).map_err(|e| e.to_string())?;
        let mut rates = Vec::new();
        for _ in 0..3 {
            let start = Instant::now();
            sim.run(1000).map_err(|e| e.to_string())?;
            rates.push(start.elapsed().as_secs_f64() / (1000.0 * n as f64));
        }
        rates.sort_by(f64::total_cmp);
        Ok(rates[1])
    })?;
    println!(
        "measured t_g = {:.1} ns per grain-step (1 thread, by partner, {n} grains, median of 3 runs of 1000 steps)",
        t_grain * 1e9
    );
    // κ from a measured split run, else 1
    let (kappa, calibration) = match option(&args, "--calibrate") {
        Some(text) => {
            let v: Vec<f64> = text
                .split(',')
                .map(|x| x.trim().parse())
                .collect::<Result<_, _>>()?;
            let [rate, owned, ghosts] = v[..] else {
                return Err("--calibrate STEPS_PER_S,OWNED,GHOSTS (per rank)".into());
            };
            let comm = latency + GHOST_BYTES * ghosts / bandwidth + 2.0 * latency;
            let kappa = ((1.0 / rate - comm) / t_grain - owned) / ghosts;
            (
                kappa,
                format!(
                    "calibrated from a split run of {rate} steps/s with {owned} owned grains and {ghosts} ghosts per rank"
                ),
            )
        }
        None => (1.0, "assumed (no --calibrate)".to_string()),
    };
    println!("kappa = {kappa:.2} ({calibration})");
    println!(
        "assumed: latency alpha = {:.1} us per message, bandwidth beta = {:.1} GB/s per rank",
        latency * 1e6,
        bandwidth * 1e-9
    );
    let model = Model {
        t_grain,
        kappa,
        latency,
        bandwidth,
    };
    println!();
    println!(
        "| system | ranks (grid) | owned per rank | ghosts per rank (mean, max) | messages per refresh | compute (ms/step) | communication (ms/step) | predicted s/step |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut width = 0.0;
    for (l, rank_counts) in [
        (54.241, vec![1, 2, 3, 4, 8]),
        (114.94, vec![2, 4, 8]),
        (247.26, vec![120]),
    ] {
        let (grains, domain) = placed(l)?;
        let density = grains.len() as f64 / domain.volume();
        for ranks in rank_counts {
            let grid = ProcessGrid::automatic(ranks, &domain)?;
            let c = census(&grains, &domain, &grid);
            let owned = grains.len() as f64 / ranks as f64;
            let ghosts = mean(&c.ghosts);
            let max = c.ghosts.iter().copied().max().unwrap_or(0);
            let messages = mean(&c.messages);
            // the worst rank sets the pace
            let (compute, comm) = model.step(owned, max as f64, messages, ranks);
            let area = inner_face_area(&grid, &domain);
            if area > 0.0 {
                width = ghosts / (density * area);
            }
            let [px, py, pz] = grid.counts;
            println!(
                "| {} grains, L = {l} | {ranks} ({px}×{py}×{pz}) | {owned:.0} | {ghosts:.0}, {max} | {messages:.1} | {:.3} | {:.3} | {:.5} |",
                grains.len(),
                compute * 1e3,
                comm * 1e3,
                compute + comm
            );
        }
    }
    // 1e8 grains on 1000 ranks: the shell width of the last census
    let big = 1e8_f64;
    let l = 247.26 * (big / 1314942.0).cbrt();
    let domain = Domain::shear_cell(l, l, l, Vec3::zeros());
    let grid = ProcessGrid::automatic(1000, &domain)?;
    let density = big / domain.volume();
    let ghosts = density * inner_face_area(&grid, &domain) * width;
    let owned = big / 1000.0;
    let (compute, comm) = model.step(owned, ghosts, 26.0, 1000);
    let [px, py, pz] = grid.counts;
    println!(
        "| 1e8 grains, L = {l:.1} (ghosts from the shell width {width:.2} of the last census) | 1000 ({px}×{py}×{pz}) | {owned:.0} | {ghosts:.0} | 26 (assumed) | {:.3} | {:.3} | {:.5} |",
        compute * 1e3,
        comm * 1e3,
        compute + comm
    );
    Ok(())
}
