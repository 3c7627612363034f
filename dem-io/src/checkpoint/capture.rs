//! A checkpoint of a running engine and back: what `Simulation` holds (grains, box,
//! settings, clock, contact histories) captured, and restored into a new one.

use super::format::{Checkpoint, SavedState};
use dem_core::{CoreError, NeighborFinder, PairLaw, Simulation, WallLaw};

impl<H: dem_core::ContactHistory, W: dem_core::ContactHistory> Checkpoint<H, W> {
    /// Captures a simulation: grains (forces and torques included), box, settings,
    /// clock and contact histories, plus what the engine does not hold.
    pub fn capture<P, L, N>(
        sim: &Simulation<P, L, N>,
        strain: f64,
        rng_state: Vec<u8>,
        config_toml: String,
        stage: &str,
    ) -> Self
    where
        P: PairLaw<History = H>,
        L: WallLaw<History = W>,
        N: NeighborFinder,
    {
        Self {
            state: SavedState {
                grains: sim.grains().clone(),
                domain: sim.domain().clone(),
                settings: *sim.settings(),
                step: sim.step_count(),
                time: sim.time(),
                strain,
                rng_state,
                config_toml,
                stage: stage.to_string(),
                preparation: None,
            },
            pair_histories: sim.pair_histories(),
            wall_histories: sim.wall_histories(),
        }
    }

    /// Restores clock and contact histories into a simulation built from
    /// `self.state` (its grains, domain and settings, as `Simulation::new` takes
    /// them), so that stepping continues as if never interrupted.
    pub fn restore_into<P, L, N>(&self, sim: &mut Simulation<P, L, N>) -> Result<(), CoreError>
    where
        P: PairLaw<History = H>,
        L: WallLaw<History = W>,
        N: NeighborFinder,
    {
        sim.restore(
            self.state.step,
            self.state.time,
            self.pair_histories.clone(),
            self.wall_histories.clone(),
        )
    }
}
