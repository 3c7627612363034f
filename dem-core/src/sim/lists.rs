//! Neighbor lists: rebuilds with histories carried, the inner list, re-ordering and
//! its schedule.

use crate::error::CoreError;
use crate::grains::check_permutation;
use crate::integrator::Integrator;
use crate::law::{PairForce, PairLaw, WallForce, WallLaw};
use crate::neighbor::{NeighborFinder, PairList};
use crate::sim::Simulation;
use crate::sim::force::layout::{PairSlot, WallCandidate};
use crate::sim::force::pass::PAIR_CHUNK;
use crate::vector::ZERO;
use serde::{Deserialize, Serialize};

/// When the engine re-orders the grains along its spatial order
/// ([`Simulation::set_spatial_order`]), every [`crate::EngineSettings::reorder_every`]
/// neighbor rebuilds (0: never), counted by [`Simulation::reorder_clock`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ReorderSchedule {
    /// Inside the rebuild of a step, before the new list is built, at the rebuilds
    /// whose clock (every list build counted, the re-ordering's too) is a multiple of
    /// `reorder_every`: the first rebuild re-orders. The default.
    #[default]
    AtRebuild,
    /// Between steps: after the step whose rebuild is the `reorder_every`-th since the
    /// last re-ordering (the clock restarts at 0 after it, its own rebuild not counted),
    /// the grains are re-ordered with [`Simulation::reorder`]. A study re-orders this
    /// way: the re-ordering falls between steps, where a checkpoint can be taken, and
    /// the clock is part of the checkpointed state.
    AfterStep,
}

/// Candidate pairs per chunk of the rebuild's parallel partition by force block.
pub(crate) const PARTITION_CHUNK: usize = 8192;

/// The inner list: which candidates of each force block and boundary chunk lie within
/// `R_i + R_j + inner_skin` ([`EngineSettings::inner_skin`]), noted by a pair pass
/// over every candidate, and how far the fastest grain may have travelled since.
#[derive(Debug, Clone)]
pub(crate) struct InnerList {
    /// The noted candidates of each item, from the item's first pair (indices in the
    /// item, increasing), aligned with the pair list.
    pub(crate) keys: Vec<u32>,
    /// How many each block, then each boundary chunk, noted.
    pub(crate) counts: Vec<u32>,
    /// Upper bound on any grain's displacement since the notes: the sum over the
    /// steps since of the fastest grain's drift, plus round-off (infinity when the
    /// notes are not of the current pair list and positions, NaN when some velocity
    /// was not finite).
    pub(crate) travel: f64,
}

impl Default for InnerList {
    fn default() -> Self {
        Self {
            keys: Vec::new(),
            counts: Vec::new(),
            travel: f64::INFINITY,
        }
    }
}

impl InnerList {
    /// Whether the notes still hold: no two grains can have closed a gap of the inner
    /// skin (each travelled less than half of it), with room for round-off in the
    /// positions of a box of coordinates up to `scale`.
    pub(crate) fn holds(&self, inner_skin: f64, scale: f64) -> bool {
        2.0 * self.travel + 64.0 * f64::EPSILON * scale < inner_skin
    }

    pub(crate) fn heap_bytes(&self) -> usize {
        (self.keys.capacity() + self.counts.capacity()) * std::mem::size_of::<u32>()
    }
}

/// Gives back spare capacity when a vector holds more than 1/16 above its length
/// (the pair count drifts between rebuilds, and a vector grown by doubling would keep
/// up to twice it); keeps 1/32 of room. One reallocation per rebuild at most.
pub(crate) fn trim<T>(v: &mut Vec<T>) {
    let len = v.len();
    if v.capacity() > len + len / 16 + 256 {
        v.shrink_to(len + len / 32);
    }
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> Simulation<P, W, N, I> {
    /// Moves every live history out of the index-aligned arrays (before a re-ordering
    /// or a new list).
    pub(crate) fn detach_all(&mut self) {
        self.pair_history.detach(&self.pairs, &self.grains.id);
        self.detach_walls();
    }

    /// Moves the live wall histories out, keyed by grain and wall.
    pub(crate) fn detach_walls(&mut self) {
        self.wall_detached.clear();
        let empty = W::History::default();
        for (c, h) in self.wall_candidates.iter().zip(&self.wall_history) {
            if *h != empty {
                self.wall_detached.push((c.grain, c.wall, *h));
            }
        }
    }

    /// Rebuilds the candidate pair list (re-ordering grains first when due), carrying
    /// contact histories. The pair forces of the last evaluation are evaluated again
    /// for the new list, so [`contacts`](Self::contacts) still describes it (grain
    /// forces, torques and histories are kept as they were).
    pub fn rebuild(&mut self) -> Result<(), CoreError> {
        self.rebuild_now()?;
        self.refresh_pair_forces();
        Ok(())
    }

    /// The rebuild inside a step (the forces are computed right after).
    pub(crate) fn rebuild_now(&mut self) -> Result<(), CoreError> {
        if self.split.is_some() {
            // (the rank orders its grains itself, at every rebuild)
            return self.rebuild_split();
        }
        let every = u64::from(self.settings.reorder_every);
        let reorder_due = self.reorder_schedule == ReorderSchedule::AtRebuild
            && every > 0
            && self.reorder_clock % every == 0;
        if reorder_due {
            if let Some(order) = &self.spatial_order {
                let perm = order.order(&self.grains.position, &self.domain);
                self.detach_all();
                self.apply_permutation(&perm)?;
                self.counters.reorders += 1;
                return self.rebuild_lists();
            }
        }
        // the grains keep their order: the histories are detached and sorted into
        // their buckets while the finder builds the new list (neither reads what the
        // other writes), so the serial detach overlaps the finder's serial binning
        self.detach_walls();
        let n = self.grains.len();
        let mut fresh = PairList::default();
        let Simulation {
            finder,
            grains,
            domain,
            settings,
            pairs,
            pair_history,
            ..
        } = &mut *self;
        let (found, ()) = rayon::join(
            || {
                finder.rebuild(
                    &grains.position,
                    &grains.radius,
                    domain,
                    settings.skin,
                    &mut fresh,
                )
            },
            || {
                pair_history.detach(pairs, &grains.id);
                pair_history.bucket(n);
            },
        );
        found?;
        self.pairs = fresh;
        self.finish_lists()
    }

    /// Re-orders the grains now (`order[k]` is the old index of new grain `k`), carrying
    /// ids and every history; the neighbor list is rebuilt.
    pub fn reorder(&mut self, order: &[usize]) -> Result<(), CoreError> {
        if self.split.is_some() {
            return Err(CoreError::InvalidSetting {
                key: "reorder",
                value: order.len() as f64,
                allowed: "no re-ordering by hand in a run split over ranks (each rank orders its grains along the spatial order at every rebuild)",
            });
        }
        check_permutation(order, self.grains.len())?;
        self.detach_all();
        self.apply_permutation(order)?;
        self.counters.reorders += 1;
        self.rebuild_lists()?;
        self.refresh_pair_forces();
        if self.reorder_schedule == ReorderSchedule::AfterStep {
            self.reorder_clock = 0;
        }
        Ok(())
    }

    /// Re-orders the grains now along the spatial order
    /// ([`set_spatial_order`](Self::set_spatial_order)), as [`reorder`](Self::reorder);
    /// returns whether there is a spatial order to follow (without one, nothing
    /// changes).
    pub fn reorder_along_spatial_order(&mut self) -> Result<bool, CoreError> {
        let Some(order) = &self.spatial_order else {
            return Ok(false);
        };
        if self.split.is_some() {
            // (a rank orders its grains at every rebuild of a split run)
            self.rebuild()?;
            return Ok(true);
        }
        let perm = order.order(&self.grains.position, &self.domain);
        self.reorder(&perm)?;
        Ok(true)
    }

    /// Whether the step just taken ends with a re-ordering
    /// ([`ReorderSchedule::AfterStep`]).
    pub(crate) fn reorder_due_after_step(&self) -> bool {
        if self.split.is_some() {
            return false;
        }
        let every = u64::from(self.settings.reorder_every);
        self.reorder_schedule == ReorderSchedule::AfterStep
            && every > 0
            && self.spatial_order.is_some()
            && self.reorder_clock >= every
    }

    /// When the engine re-orders the grains.
    pub fn reorder_schedule(&self) -> ReorderSchedule {
        self.reorder_schedule
    }

    /// Sets when the engine re-orders the grains, and starts its count: from now for
    /// [`ReorderSchedule::AfterStep`] (the clock at 0), from the rebuilds so far for
    /// [`ReorderSchedule::AtRebuild`] (the clock at [`crate::EngineCounters::rebuilds`]).
    pub fn set_reorder_schedule(&mut self, schedule: ReorderSchedule) {
        self.reorder_schedule = schedule;
        self.reorder_clock = match schedule {
            ReorderSchedule::AtRebuild => self.counters.rebuilds,
            ReorderSchedule::AfterStep => 0,
        };
    }

    /// The neighbor rebuilds the re-ordering schedule counts (see
    /// [`ReorderSchedule`]): with the grains, part of the state that a checkpoint
    /// keeps so that a restored engine re-orders at the same steps.
    pub fn reorder_clock(&self) -> u64 {
        self.reorder_clock
    }

    /// Sets the count of [`reorder_clock`](Self::reorder_clock) (restoring a
    /// checkpoint: call after [`restore`](Self::restore), whose own rebuild it
    /// replaces).
    pub fn set_reorder_clock(&mut self, clock: u64) {
        self.reorder_clock = clock;
    }

    /// Permutes the grains and remaps the detached histories (call after `detach_all`).
    pub(crate) fn apply_permutation(&mut self, perm: &[usize]) -> Result<(), CoreError> {
        self.grains.permute(perm)?;
        let mut inverse = vec![0u32; perm.len()];
        for (new, &old) in perm.iter().enumerate() {
            inverse[old] = new as u32;
        }
        self.pair_history.remap(&inverse);
        for entry in self.wall_detached.iter_mut() {
            entry.0 = inverse[entry.0 as usize];
        }
        self.wall_detached.sort_unstable_by_key(|&(g, w, _)| (g, w));
        if self.reference_positions.len() == perm.len() {
            let old = std::mem::take(&mut self.reference_positions);
            self.reference_positions = perm.iter().map(|&k| old[k]).collect();
        }
        Ok(())
    }

    /// Builds the pair list, wall candidates, incidence and buffers from the current
    /// positions, attaching the detached histories.
    pub(crate) fn rebuild_lists(&mut self) -> Result<(), CoreError> {
        self.finder.rebuild(
            &self.grains.position,
            &self.grains.radius,
            &self.domain,
            self.settings.skin,
            &mut self.pairs,
        )?;
        self.finish_lists()
    }

    /// Everything a rebuild derives from the finder's new pair list: orientation and
    /// force blocks, histories attached, incidence, slots, wall candidates, references.
    pub(crate) fn finish_lists(&mut self) -> Result<(), CoreError> {
        self.finder.release_memory();
        let n = self.grains.len();
        self.partition_pairs(n);
        let lost = self.pair_history.attach(&self.pairs, &self.grains.id);
        self.counters.histories_dropped += lost as u64;
        let boundary = self.interior_pairs();
        self.incidence.build(&self.pairs.pairs[boundary..], n);
        if self.summation == crate::sim::Summation::ByPartner {
            self.incidence
                .order_by_partner(&self.pairs.pairs[boundary..], &self.grains.id);
        }
        self.pair_force.clear();
        if self.keep_pair_forces {
            self.pair_force.resize(boundary, ZERO);
        }
        self.boundary_slots.clear();
        self.boundary_slots
            .resize(self.pairs.len() - boundary, PairSlot::ZERO);
        let items =
            self.block_offsets.len() - 1 + (self.pairs.len() - boundary).div_ceil(PAIR_CHUNK);
        self.inner.counts.clear();
        self.inner.counts.resize(items, 0);
        if !self.inner_list_on() {
            self.inner.keys = Vec::new();
        }
        // (the keys are sized by the next pass, which notes them)
        self.inner.travel = f64::INFINITY;
        trim(&mut self.pairs.pairs);
        trim(&mut self.pair_force);
        trim(&mut self.boundary_slots);
        trim(&mut self.pair_history.values);
        trim(&mut self.incidence.entries);
        if self.record_details {
            self.details.clear();
            self.details.resize(self.pairs.len(), PairForce::ZERO);
        }
        // walls: candidates in grain order, histories merged by (grain, wall)
        let reach = self.settings.skin;
        self.wall_candidates.clear();
        self.wall_offsets.clear();
        self.wall_offsets.reserve(n + 1);
        self.wall_offsets.push(0);
        // (a ghost's walls are its owner's to compute)
        let owned = self.owned();
        for i in 0..n {
            if i >= owned {
                self.wall_offsets.push(self.wall_candidates.len() as u32);
                continue;
            }
            let z = self.grains.position[i].z;
            let r = self.grains.radius[i];
            for (w, wall) in self.domain.walls.iter().enumerate() {
                if wall.signed_distance(z) < r + reach {
                    self.wall_candidates.push(WallCandidate {
                        grain: i as u32,
                        wall: w as u8,
                    });
                }
            }
            self.wall_offsets.push(self.wall_candidates.len() as u32);
        }
        self.wall_history.clear();
        self.wall_history
            .resize(self.wall_candidates.len(), W::History::default());
        let mut cursor = 0;
        for &(g, w, h) in &self.wall_detached {
            while cursor < self.wall_candidates.len()
                && (
                    self.wall_candidates[cursor].grain,
                    self.wall_candidates[cursor].wall,
                ) < (g, w)
            {
                cursor += 1;
            }
            if cursor < self.wall_candidates.len()
                && self.wall_candidates[cursor].grain == g
                && self.wall_candidates[cursor].wall == w
            {
                self.wall_history[cursor] = h;
            } else {
                self.counters.histories_dropped += 1;
            }
        }
        self.wall_detached.clear();
        self.wall_forces.clear();
        self.wall_forces
            .resize(self.wall_candidates.len(), WallForce::ZERO);
        self.reference_positions.clone_from(&self.grains.position);
        self.note_wall_heights();
        self.travel = 0.0;
        self.needs_rebuild = false;
        self.counters.rebuilds += 1;
        self.reorder_clock = self.reorder_clock.saturating_add(1);
        self.affine_strain = 0.0;
        self.max_search_distance = 2.0 * self.largest_radius() + self.settings.skin;
        self.holding_gap = self.largest_holding_gap();
        if self.holding_gap >= self.settings.skin {
            return Err(CoreError::InvalidSetting {
                key: "skin",
                value: self.settings.skin,
                allowed: "above the contact law's largest holding gap (the pull-off distance of the largest grains), which a held contact must stay within between rebuilds",
            });
        }
        Ok(())
    }

    /// The largest squared displacement of a grain from its reference position
    /// (infinity without reference positions).
    pub(crate) fn largest_displacement_sq(&self) -> f64 {
        let reference = &self.reference_positions;
        if reference.len() != self.grains.len() {
            return f64::INFINITY;
        }
        self.grains
            .position
            .iter()
            .zip(reference)
            .map(|(x, r)| self.domain.minimum_image(*x - *r).norm_squared())
            .fold(0.0, f64::max)
    }

    /// The largest gap at which a contact may hold apart: the pair law's for two of
    /// the largest grains, the wall law's for one (0 for laws that break at `δ = 0`).
    pub(crate) fn largest_holding_gap(&self) -> f64 {
        let r = self.largest_radius();
        let pair = if P::HOLDS_APART {
            self.pair_law.holding_gap(0.5 * r)
        } else {
            0.0
        };
        let wall = if W::HOLDS_APART {
            self.wall_law.holding_gap(r)
        } else {
            0.0
        };
        pair.max(wall)
    }

    /// The largest radius of the system: of every rank's grains when split.
    pub(crate) fn largest_radius(&self) -> f64 {
        self.split
            .as_ref()
            .map_or_else(|| self.grains.max_radius(), |s| s.largest_radius)
    }

    /// Whether the inner list is in use (an inner skin above 0 and below the skin).
    pub(crate) fn inner_list_on(&self) -> bool {
        let s = &self.settings;
        s.inner_skin > 0.0 && s.inner_skin < s.skin
    }
}
