//! What the examples that step the cached benchmark state share: its engine types, where
//! `shear_bench` caches it, and an engine built from it.

use dem_contact::{HertzMindlin, HertzWall, TangentialDisplacement, WallDisplacement};
use dem_core::{EngineSettings, Simulation};
use dem_io::checkpoint::Checkpoint;
use dem_neighbor::{HierarchicalGrid, MortonOrder};

/// The paper's laws on the hierarchical grid.
pub type Sim = Simulation<HertzMindlin, HertzWall, HierarchicalGrid>;
/// A checkpoint of [`Sim`].
pub type Ckpt = Checkpoint<TangentialDisplacement, WallDisplacement>;

/// Where `shear_bench` caches the sheared 13147-grain state.
pub fn path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench-state/sheared13147.ckpt")
}

/// An engine on the checkpoint's state with `settings`, as the shear stage of `dem run`
/// builds it: grains re-ordered along the Morton curve, contacts evaluated when asked.
/// The checkpoint's walls carry the top wall's velocity of the shear.
pub fn engine(ckpt: &Ckpt, settings: EngineSettings) -> Result<Sim, Box<dyn std::error::Error>> {
    let mut sim = Simulation::new(
        ckpt.state.grains.clone(),
        ckpt.state.domain.clone(),
        HertzMindlin::paper(),
        HertzWall::paper(),
        HierarchicalGrid::new(),
        settings,
    )?;
    sim.set_spatial_order(Some(Box::new(MortonOrder)));
    ckpt.restore_into(&mut sim)?;
    sim.set_keep_pair_forces(false);
    Ok(sim)
}
