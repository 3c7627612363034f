//! The engine's settings and their validation.

use crate::error::CoreError;
use serde::{Deserialize, Serialize};

/// Settings of the stepping engine, with the paper's values as `Default` (also for the
/// fields a serialized map leaves out: a study file's `[engine]` section).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EngineSettings {
    /// Time step `δt` (paper: 1e-5). The engine's one time step: a running engine
    /// changes it with [`Simulation::set_time_step`](crate::Simulation::set_time_step)
    /// (or a hook with [`StepContext::set_time_step`](crate::StepContext::set_time_step)).
    pub time_step: f64,
    /// Global viscous damping `c`, force `−c v_i` (paper: 0.01).
    pub global_damping: f64,
    /// Verlet skin: pairs are candidates within `R_i + R_j + skin` (LAMMPS `neighbor 0.4`).
    pub skin: f64,
    /// Re-order grains along the spatial order every this many neighbor rebuilds
    /// (0: never), at the steps the engine's
    /// [`ReorderSchedule`](crate::ReorderSchedule) says. Needs a
    /// [`SpatialOrder`](crate::SpatialOrder) set with
    /// [`Simulation::set_spatial_order`](crate::Simulation::set_spatial_order).
    pub reorder_every: u32,
    /// Target grains per force block ([`force_block_size`](crate::sim::force_block_size); default 4096: the paper's
    /// 13147 grains in 4 blocks). Results are bitwise the same for every thread count
    /// at a given value; another value sums forces in another order (the same to
    /// round-off).
    #[serde(default = "default_force_block_grains")]
    pub force_block_grains: usize,
    /// Inner skin of the screened list (length unit d; 0 turns it off): between neighbor
    /// rebuilds, every few steps the candidates within `R_i + R_j + inner_skin` are
    /// noted, and the steps until the grains could have closed that gap (half the
    /// inner skin travelled by the fastest grain) evaluate only those. The others
    /// cannot touch before then, so the forces, histories and every sum are bitwise
    /// those of evaluating every candidate. A value at or above `skin` turns it off
    /// too. Default 0.1, well inside the default skin 0.4, so that most candidates of a
    /// dense packing are passed over between notes.
    #[serde(default = "default_inner_skin")]
    pub inner_skin: f64,
    /// Blow-up guard: a step fails with [`CoreError::BlowUp`] when a pair overlap
    /// exceeds this fraction of its reduced radius `R*`, or when any force, velocity or
    /// position is not finite. A packing at the paper's pressures stays below ~0.3; a
    /// head-on Hertz impact at speed `v` reaches `δ/R*` ≈ 0.8 at v ≈ 850 (the top wall's
    /// speed at γ̇ t_col = 2.4e-2 is 5400), so the default 1.5 leaves such legitimate
    /// high-rate collisions alone and stops a run whose overlaps grow without bound.
    #[serde(default = "default_max_overlap_ratio")]
    pub max_overlap_ratio: f64,
}

/// In which order each grain sums the forces and torques of its pairs. Both orders are
/// bitwise the same for every thread count; they differ from each other by round-off.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Summation {
    /// Pairs inside a force block summed in list order by the block's task, the others
    /// gathered after ([`force_block_size`](crate::sim::force_block_size)): the order
    /// depends on how the grains are stored, which the engine fixes.
    #[default]
    ByBlock,
    /// Every pair into a slot, and every grain adds its slots in the order of its
    /// partners' ids: the sum of a grain depends on nothing but the grain and its
    /// contacts, not on the storage order, the force blocks, the rebuild steps, nor on
    /// which other grains are present. This is what makes a run split over ranks
    /// ([`decomposition`](crate::decomposition)) bitwise the same as on one; it costs a
    /// slot per pair.
    ByPartner,
}

pub(crate) fn default_max_overlap_ratio() -> f64 {
    1.5
}

pub(crate) fn default_force_block_grains() -> usize {
    4096
}

pub(crate) fn default_inner_skin() -> f64 {
    0.1
}

impl Default for EngineSettings {
    fn default() -> Self {
        Self {
            time_step: 1e-5,
            global_damping: 0.01,
            skin: 0.4,
            reorder_every: 20,
            force_block_grains: default_force_block_grains(),
            inner_skin: default_inner_skin(),
            max_overlap_ratio: default_max_overlap_ratio(),
        }
    }
}

impl EngineSettings {
    /// Checks that every setting is in range.
    pub fn validate(&self) -> Result<(), CoreError> {
        if !(self.time_step.is_finite() && self.time_step > 0.0) {
            return Err(CoreError::InvalidSetting {
                key: "time_step",
                value: self.time_step,
                allowed: "a finite value > 0",
            });
        }
        if !(self.global_damping.is_finite() && self.global_damping >= 0.0) {
            return Err(CoreError::InvalidSetting {
                key: "global_damping",
                value: self.global_damping,
                allowed: "a finite value >= 0",
            });
        }
        if self.max_overlap_ratio.is_nan() || self.max_overlap_ratio <= 0.0 {
            return Err(CoreError::InvalidSetting {
                key: "max_overlap_ratio",
                value: self.max_overlap_ratio,
                allowed: "a value > 0 (infinity disables the overlap guard)",
            });
        }
        if self.force_block_grains == 0 {
            return Err(CoreError::InvalidSetting {
                key: "force_block_grains",
                value: 0.0,
                allowed: "an integer >= 1",
            });
        }
        if !(self.skin.is_finite() && self.skin >= 0.0) {
            return Err(CoreError::InvalidSetting {
                key: "skin",
                value: self.skin,
                allowed: "a finite value >= 0",
            });
        }
        if !(self.inner_skin.is_finite() && self.inner_skin >= 0.0) {
            return Err(CoreError::InvalidSetting {
                key: "inner_skin",
                value: self.inner_skin,
                allowed: "a finite value >= 0 (0, or at least the skin, turns it off)",
            });
        }
        Ok(())
    }
}
