//! From a study configuration to the concrete engine: the paper's contact laws with
//! the configured parameters, the neighbor structure chosen by `engine.neighbor`
//! (boxed: `dyn` at the edge), the Morton re-ordering, and the thread pool.

use anyhow::{Context, Result};
use dem_contact::{HertzMindlin, HertzWall, TangentialDisplacement, WallDisplacement};
use dem_core::{Domain, Grains, NeighborFinder, Simulation};
use dem_io::config::{Config, NeighborKind};
use dem_io::{Checkpoint, SavedState};
use dem_neighbor::{BruteForce, CellList, HierarchicalGrid, MortonOrder};

/// The engine the CLI runs: the paper's laws, a neighbor structure picked at run time.
pub type Engine = Simulation<HertzMindlin, HertzWall, Box<dyn NeighborFinder>>;

/// A checkpoint of [`Engine`]: tangential displacements of pairs and walls.
pub type EngineCheckpoint = Checkpoint<TangentialDisplacement, WallDisplacement>;

/// The pair law of the configuration: Hertz–Mindlin–Tsuji with `α` from the
/// restitution by dem-contact's rule for the chosen damping mode.
pub fn pair_law(config: &Config) -> Result<HertzMindlin> {
    let m = &config.material;
    let mode = match m.damping_mode {
        dem_io::config::DampingMode::PaperPolynomial => dem_contact::DampingMode::PaperPolynomial,
        dem_io::config::DampingMode::Exact => dem_contact::DampingMode::Exact,
    };
    let base = HertzMindlin::with_restitution(m.restitution, mode)
        .context("material.restitution: cannot derive the Tsuji damping constant")?;
    // alpha(e) (and any engine-side setting) from dem-contact, the rest from [material]
    let law = HertzMindlin {
        normal_stiffness: m.kn,
        tangential_stiffness: m.kt,
        tangential_damping_ratio: m.tangential_damping_ratio,
        friction: m.friction,
        ..base
    };
    law.validate()
        .context("invalid [material] for the pair law")?;
    Ok(law)
}

/// The wall law of the configuration (no tangential damping, as in the paper).
pub fn wall_law(config: &Config) -> Result<HertzWall> {
    let m = &config.material;
    let law = HertzWall {
        normal_stiffness: m.kn,
        tangential_stiffness: m.kt,
        normal_damping: m.wall_normal_damping,
        tangential_damping: 0.0,
        friction: m.wall_friction,
    };
    law.validate()
        .context("invalid [material] for the wall law")?;
    Ok(law)
}

/// The neighbor structure named by `engine.neighbor`.
pub fn finder(kind: NeighborKind) -> Box<dyn NeighborFinder> {
    match kind {
        NeighborKind::Hierarchical => Box::new(HierarchicalGrid::new()),
        NeighborKind::Cells => Box::new(CellList::new()),
        NeighborKind::Brute => Box::new(BruteForce::new()),
    }
}

/// Builds the engine for `grains` in `domain` with the configuration's laws, neighbor
/// structure, settings and Morton re-ordering every `engine.reorder_every` rebuilds
/// (done by the engine itself; used for the preparation).
pub fn engine(config: &Config, grains: Grains, domain: Domain) -> Result<Engine> {
    let mut sim = Simulation::new(
        grains,
        domain,
        pair_law(config)?,
        wall_law(config)?,
        finder(config.engine.neighbor),
        config.engine_settings(),
    )
    .context("cannot build the simulation")?;
    if config.engine.settings.reorder_every > 0 {
        sim.set_spatial_order(Some(Box::new(MortonOrder)));
    }
    Ok(sim)
}

/// As [`engine`], but the engine does not re-order by itself: the run loop re-orders
/// on its own schedule ([`crate::run::Reorderer`]), which a checkpoint can restart
/// exactly (the engine's rebuild counter is not part of a checkpoint).
pub fn engine_loop_reordered(config: &Config, grains: Grains, domain: Domain) -> Result<Engine> {
    let mut sim = engine(config, grains, domain)?;
    let mut settings = *sim.settings();
    settings.reorder_every = 0;
    sim.set_settings(settings)?;
    sim.set_spatial_order(None);
    Ok(sim)
}

/// Builds the engine from a checkpoint and restores its clock and contact histories,
/// so that stepping continues exactly as if never interrupted (re-ordering by the run
/// loop, see [`engine_loop_reordered`]). The engine settings are the configuration's
/// (they equal the checkpoint's for a resumed run).
pub fn engine_from_checkpoint(config: &Config, ckpt: &EngineCheckpoint) -> Result<Engine> {
    let state: &SavedState = &ckpt.state;
    let mut sim = engine_loop_reordered(config, state.grains.clone(), state.domain.clone())?;
    ckpt.restore_into(&mut sim)
        .context("cannot restore the contact histories of the checkpoint")?;
    Ok(sim)
}

/// Sets up the global rayon pool: `threads` workers (0: one per core), the calling
/// thread being one of them, so that the engine's parallel loops start on a worker
/// instead of handing each one over to the pool and waiting (a futex wake-up and
/// sleep per loop, five loops a step: 8% of a 1-thread run's time, seen with perf).
/// Returns the number of threads in use.
pub fn thread_pool(threads: u32) -> Result<usize> {
    let mut builder = rayon::ThreadPoolBuilder::new().use_current_thread();
    if threads > 0 {
        builder = builder.num_threads(threads as usize);
    }
    // A second call in one process (a sweep) keeps the first pool.
    let _ = builder.build_global();
    Ok(rayon::current_num_threads())
}
