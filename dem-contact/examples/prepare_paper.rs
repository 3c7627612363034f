//! Prepares the paper's unmixed system (L = 54.241 by default, 13147 grains) with the
//! library alone and prints the protocol's progress and timing.
//!
//! `cargo run --release -p dem-contact --example prepare_paper [L]`

use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{EngineSettings, Powder, PreparationSettings, Simulation, SlabPlacement, prepare};
use dem_neighbor::{HierarchicalGrid, MortonOrder};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let l: f64 = match std::env::args().nth(1) {
        Some(arg) => arg.parse()?,
        None => 54.241,
    };
    let powder = Powder::paper();
    let counts = powder.counts(l, 0.6);
    let placed = SlabPlacement::default().place(&powder, &counts, l)?;
    println!(
        "placed {} grains in {:.3} x {l} x {l} (phi {:.3})",
        placed.grains.len(),
        placed.domain.lengths().x,
        placed.volume_fraction()
    );
    let mut sim = Simulation::new(
        placed.grains,
        placed.domain,
        HertzMindlin::paper(),
        HertzWall::paper(),
        HierarchicalGrid::new(),
        EngineSettings::default(),
    )?;
    sim.set_spatial_order(Some(Box::new(MortonOrder)));
    let mut settings = PreparationSettings::default();
    if let Some(f) = std::env::args().nth(2) {
        settings.fire.max_time_step_factor = f.parse()?;
    }
    if let Some(dt) = std::env::args().nth(3) {
        settings.time_step = dt.parse()?;
    }
    let start = std::time::Instant::now();
    let outcome = prepare(&mut sim, l, &settings, &mut |p| {
        if p.step % 2000 == 0 {
            println!(
                "{:?} {:>7} Lx {:8.3} force ratio {:10.3e} KE/grain {:10.3e} contacts/grain {:.3} [{:.1} s]",
                p.stage,
                p.step,
                p.length_x,
                p.force_ratio,
                p.kinetic_energy_per_grain,
                p.contacts as f64 / sim_len(l),
                start.elapsed().as_secs_f64()
            );
        }
    })?;
    println!("{outcome:?}");
    println!(
        "wall time {:.1} s, rebuilds {}",
        start.elapsed().as_secs_f64(),
        sim.counters().rebuilds
    );
    Ok(())
}

fn sim_len(l: f64) -> f64 {
    Powder::paper().counts(l, 0.6).iter().sum::<u64>() as f64
}
