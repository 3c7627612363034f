//! Throughput of the engine on the paper's 13147-grain system under shear, with the
//! split of the step into phases.
//!
//! The benchmark state (issue 7): the unmixed system prepared by the protocol and
//! sheared at γ̇ t_col = 2.4e-3 to a strain of 1; built once and cached as a checkpoint
//! under `target/bench-state/`.
//!
//! `cargo run --release -p dem-contact --example shear_bench [steps] [threads]`

mod bench_state;

use bench_state::{Ckpt, Sim};
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{
    EngineSettings, Powder, PreparationSettings, Simulation, SlabPlacement, Vec3, WallSide, prepare,
};
use dem_io::checkpoint::{Checkpoint, read_file, write_file};
use dem_neighbor::{HierarchicalGrid, MortonOrder};
use std::time::Instant;

const L: f64 = 54.241;
const RATE_TCOL: f64 = 2.4e-3;

fn wall_speed() -> f64 {
    let t_col = (1.0 / 17e6_f64).sqrt();
    RATE_TCOL / t_col * L
}

fn build() -> Result<Sim, Box<dyn std::error::Error>> {
    let powder = Powder::paper();
    let placed = SlabPlacement::default().place(&powder, &powder.counts(L, 0.6), L)?;
    let mut sim = Simulation::new(
        placed.grains,
        placed.domain,
        HertzMindlin::paper(),
        HertzWall::paper(),
        HierarchicalGrid::new(),
        EngineSettings::default(),
    )?;
    sim.set_spatial_order(Some(Box::new(MortonOrder)));
    let t = Instant::now();
    let outcome = prepare(&mut sim, L, &PreparationSettings::default(), &mut |_| {})?;
    eprintln!(
        "prepared in {:.1} s: {outcome:?}",
        t.elapsed().as_secs_f64()
    );
    sim.set_wall_velocity(WallSide::Top, Vec3::new(wall_speed(), 0.0, 0.0));
    let steps = (1.0 / (RATE_TCOL / (1.0 / 17e6_f64).sqrt()) / 1e-5).ceil() as u64;
    let t = Instant::now();
    sim.run(steps)?;
    eprintln!(
        "sheared to strain 1 ({steps} steps) in {:.1} s",
        t.elapsed().as_secs_f64()
    );
    Ok(sim)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let steps: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(2000);
    let threads: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(2);
    let path = bench_state::path();
    let cached: Option<Ckpt> = read_file(&path).ok();
    let ckpt: Ckpt = if let Some(ckpt) = cached {
        ckpt
    } else {
        let sim = build()?;
        std::fs::create_dir_all(path.parent().ok_or("no parent")?)?;
        let ckpt = Checkpoint::capture(&sim, 1.0, Vec::new(), String::new(), "shear");
        write_file(&path, &ckpt)?;
        ckpt
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let mut sim = bench_state::engine(&ckpt, ckpt.state.settings).map_err(|e| e.to_string())?;
        let n = sim.grains().len() as f64;
        sim.run(200)?;
        sim.reset_phase_times();
        let rebuilds0 = sim.counters().rebuilds;
        let t = Instant::now();
        sim.run(steps)?;
        let wall = t.elapsed().as_secs_f64();
        let p = sim.phase_times();
        let contacts = sim.contacts();
        println!(
            "threads {threads}: {:.1} steps/s, {:.3e} grain-steps/s, {:.1} bytes/grain",
            steps as f64 / wall,
            steps as f64 * n / wall,
            sim.heap_bytes() as f64 / n
        );
        println!(
            "pairs/grain {:.2} ({:.1}% across force blocks of {}), contacts/grain {:.2}, wall contacts {}, rebuilds {}",
            sim.pair_list().len() as f64 / n,
            100.0 * sim.boundary_pairs() as f64 / sim.pair_list().len().max(1) as f64,
            sim.force_block(),
            contacts.pairs.len() as f64 / n,
            contacts.walls.len(),
            sim.counters().rebuilds - rebuilds0
        );
        // FNV-1a over the bits of every position and velocity: equal across thread
        // counts and instruction sets (the engine is bitwise deterministic)
        let mut hash = 0xcbf2_9ce4_8422_2325_u64;
        for v in sim.grains().position.iter().chain(&sim.grains().velocity) {
            for x in v.iter() {
                hash = (hash ^ x.to_bits()).wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
        println!("state checksum after {steps} steps: {hash:016x}");
        println!(
            "per step (us): integration {:.1}, neighbor {:.1}, pair {:.1} (of which walls {:.1}), gather {:.1}, total {:.1}",
            1e6 * p.integration / steps as f64,
            1e6 * p.neighbor / steps as f64,
            1e6 * p.pair / steps as f64,
            1e6 * p.wall / steps as f64,
            1e6 * p.gather / steps as f64,
            1e6 * wall / steps as f64
        );
        Ok(())
    })
    .map_err(|e| e.to_string().into())
}
