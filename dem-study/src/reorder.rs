//! The loop's re-ordering of the grains along the Morton curve, on a schedule a
//! checkpoint can restart, and the sync steps where every run re-orders.

use crate::error::{Result, StudyError};
use dem_core::{NeighborFinder, PairLaw, Simulation, SpatialOrder, WallLaw};
use dem_io::config::Config;
use dem_neighbor::MortonOrder;

/// Re-orders grains along the Morton curve every `every` neighbor rebuilds, counted
/// from its own baseline (restartable, unlike the engine's internal counter).
#[derive(Debug, Clone, Copy)]
pub struct Reorderer {
    every: u32,
    baseline: u64,
}

impl Reorderer {
    /// A schedule starting now.
    pub fn new<P: PairLaw, W: WallLaw, N: NeighborFinder>(
        every: u32,
        sim: &Simulation<P, W, N>,
    ) -> Self {
        Self {
            every,
            baseline: sim.counters().rebuilds,
        }
    }

    /// The neighbor rebuild count at which a re-ordering falls due (`u64::MAX` when
    /// re-ordering is off): the engine may run until then
    /// ([`Simulation::run_until_rebuilds`]).
    pub fn due_at(&self) -> u64 {
        match self.every {
            0 => u64::MAX,
            n => self.baseline + u64::from(n),
        }
    }

    /// Re-orders when due (call after each step, or after each run of steps that
    /// stopped at [`due_at`](Self::due_at)).
    pub fn after_step<P: PairLaw, W: WallLaw, N: NeighborFinder>(
        &mut self,
        sim: &mut Simulation<P, W, N>,
    ) -> Result<()> {
        if self.every > 0 && sim.counters().rebuilds - self.baseline >= u64::from(self.every) {
            self.now(sim)?;
        }
        Ok(())
    }

    /// Re-orders now (or, with re-ordering off, rebuilds the neighbor list now), so
    /// that the engine's state equals that of an engine restored from a checkpoint.
    pub fn now<P: PairLaw, W: WallLaw, N: NeighborFinder>(
        &mut self,
        sim: &mut Simulation<P, W, N>,
    ) -> Result<()> {
        if self.every > 0 {
            let order = MortonOrder.order(&sim.grains().position, sim.domain());
            sim.reorder(&order)
                .map_err(|e| StudyError::Failed(format!("re-ordering failed: {e}")))?;
        } else {
            sim.rebuild()
                .map_err(|e| StudyError::Failed(format!("neighbor rebuild failed: {e}")))?;
        }
        self.baseline = sim.counters().rebuilds;
        Ok(())
    }
}

/// Steps between sync points: multiples of this (and the ends of the stages) are where
/// the loop re-orders the grains and rebuilds the neighbor list in every run, and the
/// only steps where it checkpoints or stops. A run that stops there and resumes in a
/// new process is then bitwise the run that never stopped. `min(1000,
/// output.checkpoint_interval_steps)` (1000 without step checkpoints): an interrupt
/// takes effect within that many steps.
pub fn sync_every(config: &Config) -> u64 {
    match config.output.checkpoint_interval_steps {
        0 => 1000,
        n => n.min(1000),
    }
}
