//! What the engine counts and times as it steps.

use serde::{Deserialize, Serialize};

/// Wall-clock seconds spent in each phase of the step, accumulated since the
/// simulation was built (for profiles: `dem bench` prints them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseTimes {
    /// The first half kick and drift of a step that takes them in a pass of their own:
    /// single [`step`](crate::Simulation::step)s and the first step of each
    /// [`run`](crate::Simulation::run) (the run's other steps take them in the last step's
    /// gather, and their time is in [`gather`](Self::gather)).
    pub integration: f64,
    /// Skin checks, neighbor rebuilds, re-ordering, history carry-over.
    pub neighbor: f64,
    /// Pair forces (interior pairs summed into their blocks' grains, boundary pairs
    /// into their slots) and, beside them in the same parallel pass, wall forces.
    pub pair: f64,
    /// Time spent on wall forces, within the pair phase (run beside the pairs, so not
    /// added again by [`total`](Self::total)).
    pub wall: f64,
    /// Per grain: its boundary pairs and walls, global damping, second half kick (and,
    /// within a [`run`](crate::Simulation::run), the next step's first half kick and drift).
    pub gather: f64,
}

impl PhaseTimes {
    /// Sum of the phases (the wall time is part of the pair phase).
    pub fn total(&self) -> f64 {
        self.integration + self.neighbor + self.pair + self.gather
    }
}

/// Counters of what the engine did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EngineCounters {
    /// Neighbor rebuilds so far.
    pub rebuilds: u64,
    /// Re-orderings so far.
    pub reorders: u64,
    /// Histories dropped at rebuilds because their pair was no longer a candidate.
    pub histories_dropped: u64,
    /// Force evaluations that noted the inner list again
    /// ([`EngineSettings::inner_skin`](crate::EngineSettings::inner_skin)), rebuilds included.
    #[serde(default)]
    pub inner_lists: u64,
}
