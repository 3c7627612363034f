//! A checkpoint of a running engine and back: what `Simulation` holds (grains, box,
//! settings, clock, re-ordering clock, contact histories, driven walls' loads, energy tally) captured, and restored into a
//! new one.

use super::format::{Checkpoint, SavedState};
use dem_core::{
    CoreError, Integrator, NeighborFinder, PairLaw, ReorderSchedule, Simulation, WallLaw,
};

impl<H: dem_core::ContactHistory, W: dem_core::ContactHistory> Checkpoint<H, W> {
    /// Captures a simulation: grains (forces and torques included), box, settings,
    /// clock, re-ordering clock and contact histories, plus what the engine does not
    /// hold.
    pub fn capture<P, L, N, I>(
        sim: &Simulation<P, L, N, I>,
        strain: f64,
        rng_state: Vec<u8>,
        config_toml: String,
        stage: &str,
    ) -> Self
    where
        P: PairLaw<History = H>,
        L: WallLaw<History = W>,
        N: NeighborFinder,
        I: Integrator,
    {
        Self {
            state: saved_state(
                sim,
                sim.grains().clone(),
                strain,
                rng_state,
                config_toml,
                stage,
            ),
            pair_histories: sim.pair_histories(),
            wall_histories: sim.wall_histories(),
        }
    }

    /// Captures a simulation split over ranks as one whole system at rank 0 (grains by
    /// id, every history once: [`Simulation::gather_grains`],
    /// [`Simulation::gather_histories`]), which a run on any number of ranks resumes
    /// ([`Simulation::split_over`] after the restore). Collective; `None` on the other
    /// ranks. For a run not split, [`capture`](Self::capture) with the grains in id
    /// order.
    pub fn capture_gathered<P, L, N, I>(
        sim: &mut Simulation<P, L, N, I>,
        strain: f64,
        config_toml: String,
        stage: &str,
    ) -> Option<Self>
    where
        P: PairLaw<History = H>,
        L: WallLaw<History = W>,
        N: NeighborFinder,
        I: Integrator,
    {
        let grains = sim.gather_grains();
        let histories = sim.gather_histories();
        let (grains, (pair_histories, wall_histories)) = (grains?, histories?);
        Some(Self {
            state: saved_state(sim, grains, strain, Vec::new(), config_toml, stage),
            pair_histories,
            wall_histories,
        })
    }

    /// Restores clock and contact histories into a simulation built from this
    /// checkpoint's grains, box and settings, and the re-ordering clock into one that
    /// re-orders between steps ([`ReorderSchedule::AfterStep`], as a study's engine);
    /// one that re-orders inside its rebuilds counts its own rebuilds, the restore's
    /// included.
    pub fn restore_into<P, L, N, I>(
        &self,
        sim: &mut Simulation<P, L, N, I>,
    ) -> Result<(), CoreError>
    where
        P: PairLaw<History = H>,
        L: WallLaw<History = W>,
        N: NeighborFinder,
        I: Integrator,
    {
        sim.restore(
            self.state.step,
            self.state.time,
            self.pair_histories.clone(),
            self.wall_histories.clone(),
        )?;
        if sim.reorder_schedule() == ReorderSchedule::AfterStep {
            // the restore's own list build is not one the saved engine counted
            sim.set_reorder_clock(self.state.reorder_clock);
        }
        sim.restore_wall_loads(&self.state.wall_loads);
        sim.restore_energy_tally(self.state.energy_tally.clone());
        Ok(())
    }
}

/// The state of `sim` with `grains` (its own, or every rank's gathered) and what the
/// engine does not hold.
fn saved_state<P: PairLaw, L: WallLaw, N: NeighborFinder, I: Integrator>(
    sim: &Simulation<P, L, N, I>,
    grains: dem_core::Grains,
    strain: f64,
    rng_state: Vec<u8>,
    config_toml: String,
    stage: &str,
) -> SavedState {
    SavedState {
        grains,
        domain: sim.domain().clone(),
        settings: *sim.settings(),
        step: sim.step_count(),
        time: sim.time(),
        strain,
        rng_state,
        config_toml,
        stage: stage.to_string(),
        preparation: None,
        reorder_clock: sim.reorder_clock(),
        wall_loads: sim.wall_loads(),
        wall_gap: 0.0,
        energy_tally: sim.energy_tally().cloned(),
    }
}
