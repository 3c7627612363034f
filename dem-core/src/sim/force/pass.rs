//! The force pass: every work item handed to the team, then each grain's gather of its
//! forces with damping and the integrator's second half (and the next first half).

use crate::domain::Wall;
use crate::grains::Grains;
use crate::integrator::{GrainLoad, Integrator, StepSize};
use crate::law::{PairLaw, StepInfo, WallForce, WallGeometry, WallLaw};
use crate::neighbor::NeighborFinder;
use crate::sim::force::batch::{BoundarySlots, ItemScreen, PairInputs, PairOutputs, ScreenMode};
use crate::sim::force::layout::{PairSlot, WallCandidate};
use crate::sim::guard::{NO_CONTACT, max_ratio};
use crate::sim::integrate::{DriftMeasures, FirstHalfPass, references};
use crate::sim::lists::trim;
use crate::sim::{GRAIN_CHUNK, Simulation, team_members};
use crate::team::part_len;
use crate::vector::Vec3;
use std::time::Instant;

/// Wall candidates per work item of the force pass.
pub(crate) const WALL_CHUNK: usize = 512;

/// Candidate pairs per work item of the pass over boundary pairs (fixed, so that the
/// work split does not depend on the thread count).
pub(crate) const PAIR_CHUNK: usize = 1024;

/// One work item of the force pass.
pub(crate) enum Work<'a, H, WH> {
    /// The interior pairs of force block `block`, summed into its grains.
    Block {
        block: usize,
        pairs: &'a [[u32; 2]],
        screen: ItemScreen<'a>,
        out: PairOutputs<'a, H>,
        force: &'a mut [Vec3],
        torque: &'a mut [Vec3],
    },
    /// Boundary pairs `chunk · PAIR_CHUNK ..` (from the first boundary pair), into
    /// their slots.
    Boundary {
        chunk: usize,
        pairs: &'a [[u32; 2]],
        screen: ItemScreen<'a>,
        out: PairOutputs<'a, H>,
        slots: &'a mut [PairSlot],
    },
    /// Wall candidates, into their wall slots.
    Walls {
        candidates: &'a [WallCandidate],
        histories: &'a mut [WH],
        forces: &'a mut [WallForce],
    },
}

/// The work items of the force pass in a fixed order: the blocks (largest items
/// first), the boundary chunks, the wall chunks; each item owns its part of the
/// outputs.
pub(crate) struct WorkItems<'a, H, WH> {
    /// Grains per force block.
    pub(crate) block_size: usize,
    pub(crate) offsets: &'a [u32],
    pub(crate) block: usize,
    pub(crate) blocks: usize,
    pub(crate) interior_pairs: &'a [[u32; 2]],
    pub(crate) interior_out: Option<PairOutputs<'a, H>>,
    /// How the items pick their candidates, with the inner list's keys (aligned with
    /// the pairs) and the count of each block's and each boundary chunk's.
    pub(crate) mode: ScreenMode,
    pub(crate) interior_keys: &'a mut [u32],
    pub(crate) boundary_keys: &'a mut [u32],
    pub(crate) block_counts: &'a mut [u32],
    pub(crate) chunk_counts: &'a mut [u32],
    pub(crate) force: &'a mut [Vec3],
    pub(crate) torque: &'a mut [Vec3],
    pub(crate) chunk: usize,
    pub(crate) boundary_pairs: &'a [[u32; 2]],
    pub(crate) boundary_out: Option<PairOutputs<'a, H>>,
    pub(crate) slots: &'a mut [PairSlot],
    pub(crate) wall_candidates: &'a [WallCandidate],
    pub(crate) wall_history: &'a mut [WH],
    pub(crate) wall_forces: &'a mut [WallForce],
}

impl<'a, H, WH> WorkItems<'a, H, WH> {
    /// Splits off the front: the blocks up to `end_block`, the next `chunks` boundary
    /// chunks and the next `wall_chunks` wall chunks.
    pub(crate) fn split_front(
        &mut self,
        end_block: usize,
        chunks: usize,
        wall_chunks: usize,
    ) -> Self {
        let pairs = (self.offsets[end_block] - self.offsets[self.block]) as usize;
        let (interior_pairs, rest) = self.interior_pairs.split_at(pairs);
        self.interior_pairs = rest;
        let (interior_out, rest) = split_outputs(self.interior_out.take(), pairs);
        self.interior_out = rest;
        let interior_keys = take_front(&mut self.interior_keys, pairs);
        let block_counts = take_front(&mut self.block_counts, end_block - self.block);
        let grains = (end_block - self.block) * self.block_size;
        let force = take_front(&mut self.force, grains);
        let torque = take_front(&mut self.torque, grains);
        let len = (chunks * PAIR_CHUNK).min(self.boundary_pairs.len());
        let (boundary_pairs, rest) = self.boundary_pairs.split_at(len);
        self.boundary_pairs = rest;
        let (boundary_out, rest) = split_outputs(self.boundary_out.take(), len);
        self.boundary_out = rest;
        let boundary_keys = take_front(&mut self.boundary_keys, len);
        let chunk_counts = take_front(&mut self.chunk_counts, chunks);
        let slots = take_front(&mut self.slots, len);
        let len = (wall_chunks * WALL_CHUNK).min(self.wall_candidates.len());
        let (wall_candidates, rest) = self.wall_candidates.split_at(len);
        self.wall_candidates = rest;
        let wall_history = take_front(&mut self.wall_history, len);
        let wall_forces = take_front(&mut self.wall_forces, len);
        let front = Self {
            block_size: self.block_size,
            offsets: self.offsets,
            block: self.block,
            blocks: end_block,
            interior_pairs,
            interior_out,
            mode: self.mode,
            interior_keys,
            boundary_keys,
            block_counts,
            chunk_counts,
            force,
            torque,
            chunk: self.chunk,
            boundary_pairs,
            boundary_out,
            slots,
            wall_candidates,
            wall_history,
            wall_forces,
        };
        self.block = end_block;
        self.chunk += chunks;
        front
    }
}

/// The first `n` elements (at most all) of `rest`, split off its front.
pub(crate) fn take_front<'a, T>(rest: &mut &'a mut [T], n: usize) -> &'a mut [T] {
    let all = std::mem::take(rest);
    let (front, tail) = all.split_at_mut(n.min(all.len()));
    *rest = tail;
    front
}

/// Both parts of optional outputs split at `k`.
pub(crate) fn split_outputs<H>(
    out: Option<PairOutputs<'_, H>>,
    k: usize,
) -> (Option<PairOutputs<'_, H>>, Option<PairOutputs<'_, H>>) {
    match out {
        Some(out) => {
            let (a, b) = out.split_at(k);
            (Some(a), Some(b))
        }
        None => (None, None),
    }
}

impl<'a, H, WH> Iterator for WorkItems<'a, H, WH> {
    type Item = Work<'a, H, WH>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.block < self.blocks {
            let block = self.block;
            self.block += 1;
            let len = (self.offsets[block + 1] - self.offsets[block]) as usize;
            let (pairs, rest) = self.interior_pairs.split_at(len);
            self.interior_pairs = rest;
            let (out, rest) = self.interior_out.take()?.split_at(len);
            self.interior_out = Some(rest);
            let keys = take_front(&mut self.interior_keys, len);
            let count = take_front(&mut self.block_counts, 1).first_mut()?;
            let force = take_front(&mut self.force, self.block_size);
            let torque = take_front(&mut self.torque, self.block_size);
            return Some(Work::Block {
                block,
                pairs,
                screen: self.mode.screen(keys, count),
                out,
                force,
                torque,
            });
        }
        if !self.boundary_pairs.is_empty() {
            let chunk = self.chunk;
            self.chunk += 1;
            let len = self.boundary_pairs.len().min(PAIR_CHUNK);
            let (pairs, rest) = self.boundary_pairs.split_at(len);
            self.boundary_pairs = rest;
            let (out, rest) = self.boundary_out.take()?.split_at(len);
            self.boundary_out = Some(rest);
            let keys = take_front(&mut self.boundary_keys, len);
            let count = take_front(&mut self.chunk_counts, 1).first_mut()?;
            let slots = take_front(&mut self.slots, len);
            return Some(Work::Boundary {
                chunk,
                pairs,
                screen: self.mode.screen(keys, count),
                out,
                slots,
            });
        }
        if !self.wall_candidates.is_empty() {
            let len = self.wall_candidates.len().min(WALL_CHUNK);
            let (candidates, rest) = self.wall_candidates.split_at(len);
            self.wall_candidates = rest;
            let histories = take_front(&mut self.wall_history, len);
            let forces = take_front(&mut self.wall_forces, len);
            return Some(Work::Walls {
                candidates,
                histories,
                forces,
            });
        }
        None
    }
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> Simulation<P, W, N, I> {
    /// Pair forces (interior pairs summed into their block's grains, boundary pairs
    /// into their slots), wall forces into the wall slots, then every grain adds its
    /// boundary pairs and walls in a fixed order (plus global damping) and, when
    /// `kick`, takes the second half kick. With `then_drift` too (and the overlap
    /// guard not tripped), each grain then takes the next step's first half kick and
    /// drift (as [`first_half`](Self::first_half), measuring displacements
    /// when [`skin_check`](Self::skin_check) asks) and returns what it measured.
    pub(crate) fn compute_forces(
        &mut self,
        advance_history: bool,
        kick: bool,
        then_drift: bool,
    ) -> Option<DriftMeasures> {
        let info = StepInfo {
            dt: self.settings.time_step,
            advance_history,
        };
        self.ensure_team();
        let members = team_members(self.grains.len());
        let t0 = Instant::now();
        // the inner list: noted again (in this pass over every candidate) when the
        // grains may have closed its gap since the last notes
        let mode = if !self.inner_list_on() {
            ScreenMode::EveryCandidate
        } else if self.inner.holds(
            self.settings.inner_skin - self.holding_gap,
            self.coordinate_scale(),
        ) {
            ScreenMode::InnerListOnly
        } else {
            self.inner.keys.resize(self.pairs.len(), 0);
            trim(&mut self.inner.keys);
            ScreenMode::RecordInnerList(self.settings.inner_skin)
        };
        // the lists (blocks, incidence, slots) come from a rebuild for these grains
        debug_assert_eq!(
            self.block_offsets.len(),
            self.grains.len().div_ceil(self.block_size).max(1) + 1
        );
        // 1. every candidate pair once and every wall candidate once, as work items
        //    handed to the team's members as they become free: the force blocks'
        //    interior pairs summed into their grains (one item per block, in pair
        //    order), then the boundary pairs in fixed chunks into their slots, then
        //    the wall candidates in fixed chunks into their wall slots. No item
        //    depends on the thread count, nor does any sum. The largest overlap
        //    relative to R* is reduced with its pair index (ties broken by the lower
        //    index), which does not depend on the order of the items either.
        let Grains {
            position,
            velocity,
            spin,
            radius,
            mass,
            force,
            torque,
            ..
        } = &mut self.grains;
        let inputs = PairInputs {
            law: &self.pair_law,
            info,
            domain: &self.domain,
            position,
            velocity,
            spin,
            radius,
            mass,
        };
        let blocks = self.block_offsets.len() - 1;
        let boundary = self.block_offsets[blocks] as usize;
        let (interior_pairs, boundary_pairs) = self.pairs.pairs.split_at(boundary);
        let (interior_out, boundary_out) = PairOutputs {
            histories: &mut self.pair_history.values,
            forces: self.keep_pair_forces.then_some(&mut self.pair_force[..]),
            details: self.record_details.then_some(&mut self.details[..]),
        }
        .split_at(boundary);
        let block_size = self.block_size;
        let (interior_keys, boundary_keys) = if mode == ScreenMode::EveryCandidate {
            (&mut [][..], &mut [][..])
        } else {
            self.inner.keys.split_at_mut(boundary)
        };
        let (block_counts, chunk_counts) = self.inner.counts.split_at_mut(blocks);
        debug_assert_eq!(
            chunk_counts.len(),
            boundary_pairs.len().div_ceil(PAIR_CHUNK)
        );
        let items = WorkItems {
            block_size,
            offsets: &self.block_offsets,
            block: 0,
            blocks,
            interior_pairs,
            interior_out: Some(interior_out),
            mode,
            interior_keys,
            boundary_keys,
            block_counts,
            chunk_counts,
            force: &mut force[..],
            torque: &mut torque[..],
            chunk: 0,
            boundary_pairs,
            // (boundary pairs keep their forces in their slots)
            boundary_out: Some(PairOutputs {
                forces: None,
                ..boundary_out
            }),
            slots: &mut self.boundary_slots[..],
            wall_candidates: &self.wall_candidates,
            wall_history: &mut self.wall_history[..],
            wall_forces: &mut self.wall_forces[..],
        };
        let walls: &[Wall] = &self.domain.walls;
        let wall_law = &self.wall_law;
        let wall_extent = self.wall_extent;
        // one part per member: its share of the blocks (whose grains are about those
        // it kicks, drifts and gathers), of the boundary chunks and of the wall chunks
        let mut items = items;
        let boundary_chunks = boundary_pairs.len().div_ceil(PAIR_CHUNK);
        let wall_chunks = self.wall_candidates.len().div_ceil(WALL_CHUNK);
        let mut end_block = 0;
        let split_off = |part: usize, parts: usize| {
            end_block += part_len(blocks, part, parts);
            items.split_front(
                end_block,
                part_len(boundary_chunks, part, parts),
                part_len(wall_chunks, part, parts),
            )
        };
        let (worst, wall_seconds, first_crossed) = self.team.fold_parts(
            members,
            split_off,
            (NO_CONTACT, 0.0, usize::MAX),
            |item| match item {
                Work::Block {
                    block,
                    pairs,
                    screen,
                    out,
                    force,
                    torque,
                } => {
                    let pair_lo = self.block_offsets[block] as usize;
                    (
                        inputs.block(
                            pairs,
                            screen,
                            pair_lo,
                            out,
                            force,
                            torque,
                            block * block_size,
                        ),
                        0.0,
                        usize::MAX,
                    )
                }
                Work::Boundary {
                    chunk,
                    pairs,
                    screen,
                    out,
                    slots,
                } => {
                    let worst = inputs.run(
                        pairs,
                        screen,
                        boundary + chunk * PAIR_CHUNK,
                        out,
                        &mut BoundarySlots(slots),
                    );
                    (worst, 0.0, usize::MAX)
                }
                Work::Walls {
                    candidates,
                    histories,
                    forces,
                } => {
                    let start = Instant::now();
                    let mut first_crossed = usize::MAX;
                    for ((candidate, h), wf) in candidates.iter().zip(histories).zip(forces) {
                        let i = candidate.grain as usize;
                        let wall = &walls[candidate.wall as usize];
                        let signed = wall.signed_distance(inputs.position[i].z);
                        // a centre beyond a plane wall is pushed outward by the wall
                        // law (SPEC's |z_i − z_w|): the grain is lost, as LAMMPS's are
                        if wall_extent.is_through(signed, inputs.radius[i]) {
                            first_crossed = first_crossed.min(i);
                        }
                        let distance = wall_extent.distance(signed);
                        let overlap = inputs.radius[i] - distance;
                        let held = W::HOLDS_APART
                            && overlap > -wall_law.holding_gap(inputs.radius[i])
                            && *h != W::History::default();
                        if overlap <= 0.0 && !held {
                            *h = W::History::default();
                            *wf = WallForce::ZERO;
                            continue;
                        }
                        let geometry = WallGeometry {
                            normal: wall.normal(),
                            distance,
                            overlap,
                            radius: inputs.radius[i],
                            mass: inputs.mass[i],
                            relative_velocity: inputs.velocity[i] - wall.velocity,
                            spin: inputs.spin[i],
                        };
                        *wf = wall_law.force(&geometry, h, &info);
                    }
                    (NO_CONTACT, start.elapsed().as_secs_f64(), first_crossed)
                }
            },
            |a, b| (max_ratio(a.0, b.0), a.1 + b.1, a.2.min(b.2)),
        );
        self.worst_overlap = worst;
        self.first_crossed = first_crossed;
        self.times.wall += wall_seconds;
        if let ScreenMode::RecordInnerList(_) = mode {
            self.inner.travel = 0.0;
            self.counters.inner_lists += 1;
        }
        let t2 = Instant::now();
        // 3. every grain gathers its pairs and walls in a fixed order, adds damping,
        //    and takes the second half kick (then, fused, the next step's first half
        //    kick and drift: the same operations as the two passes, one pass)
        let then_drift = then_drift
            && self.worst_overlap.0 <= self.settings.max_overlap_ratio
            && first_crossed == usize::MAX;
        let measure = self.skin_check().measure;
        let boundary_slots = &self.boundary_slots;
        let wall_forces = &self.wall_forces;
        let wall_offsets = &self.wall_offsets;
        let wall_candidates = &self.wall_candidates;
        let incidence = &self.incidence;
        let damping = self.settings.global_damping;
        let step = StepSize::new(self.settings.time_step);
        let Grains {
            position,
            velocity,
            spin,
            force,
            torque,
            mass,
            inverse_inertia,
            ..
        } = &mut self.grains;
        let (mass, inverse_inertia) = (&*mass, &*inverse_inertia);
        let integrator = &self.integrator;
        let first_half = FirstHalfPass {
            integrator,
            step,
            domain: &self.domain,
            reference: references(&self.reference_positions, position.len()),
        };
        // (without a branch per component)
        let finite = |x: &Vec3| x.x.is_finite() & x.y.is_finite() & x.z.is_finite();
        // (a split run's ghosts are their owners' to gather and kick)
        let n = self.split.as_ref().map_or(force.len(), |s| s.owned);
        let c = GRAIN_CHUNK;
        let items = n.div_ceil(c);
        let members = team_members(n);
        let (mut force, mut torque) = (&mut force[..n], &mut torque[..n]);
        let (mut position, mut velocity, mut spin) =
            (&mut position[..n], &mut velocity[..n], &mut spin[..n]);
        let mut first = 0;
        let split_off = |part: usize, parts: usize| {
            let count = part_len(items, part, parts);
            let grains = count * c;
            let f = take_front(&mut force, grains);
            let t = take_front(&mut torque, grains);
            let x = take_front(&mut position, grains);
            let v = take_front(&mut velocity, grains);
            let w = take_front(&mut spin, grains);
            let base = first;
            first += count;
            f.chunks_mut(c)
                .zip(t.chunks_mut(c))
                .zip(x.chunks_mut(c))
                .zip(v.chunks_mut(c))
                .zip(w.chunks_mut(c))
                .enumerate()
                .map(move |(k, item)| (base + k, item))
        };
        let (first_non_finite, drifted) = self.team.fold_parts(
            members,
            split_off,
            (usize::MAX, DriftMeasures::none(measure)),
            |(b, ((((force, torque), position), velocity), spin))| {
                let mut first = usize::MAX;
                let lo = b * c;
                let hi = lo + force.len();
                // every grain's sum: its interior pairs' (in place), then its boundary
                // pairs in list order, then its walls. The entries of the chunk's
                // grains in one flat loop (grouped by grain, so each grain's in its
                // order), then its wall candidates (grouped by grain too)
                let entries = &incidence.entries
                    [incidence.offsets[lo] as usize..incidence.offsets[hi] as usize];
                for &[grain, entry] in entries {
                    // branch-free (the side is random): −F is F × (−1) exactly,
                    // and f + (−F) is f − F bit for bit
                    let g = grain as usize - lo;
                    let k = (entry >> 1) as usize;
                    let side = (entry & 1) as usize;
                    let sign = 1.0 - 2.0 * side as f64;
                    let slot = &boundary_slots[k];
                    force[g] += slot.force * sign;
                    torque[g] += slot.torque[side];
                }
                let walls = wall_offsets[lo] as usize..wall_offsets[hi] as usize;
                let wall_grains = wall_candidates[walls.clone()].iter();
                for (candidate, wf) in wall_grains.zip(&wall_forces[walls]) {
                    let g = candidate.grain as usize - lo;
                    force[g] += wf.total();
                    torque[g] += wf.torque;
                }
                let grains = force.iter_mut().zip(torque.iter_mut());
                let grains = grains.zip(velocity.iter_mut()).zip(spin.iter_mut());
                for (k, (((force, torque), v), w)) in grains.enumerate() {
                    let i = lo + k;
                    // (on copies in registers, stored once: a check that loaded the
                    // just-stored velocity back would straddle two stores)
                    let (mut f, t, mut velocity, mut omega) = (*force, *torque, *v, *w);
                    if damping != 0.0 {
                        f -= velocity * damping;
                    }
                    *force = f;
                    let all_finite = if kick {
                        let load = GrainLoad {
                            force: f,
                            torque: t,
                            mass: mass[i],
                            inverse_inertia: inverse_inertia[i],
                        };
                        (velocity, omega) = integrator.second_half(step, velocity, omega, load);
                        *v = velocity;
                        *w = omega;
                        // a non-finite force makes a kick inf or NaN whatever the
                        // factor, and v plus that is non-finite too (so for the
                        // torque): the kicked velocity and spin tell for all four
                        // (an integrator carries a non-finite load into them)
                        finite(&velocity) & finite(&omega)
                    } else {
                        finite(&f) & finite(&t) & finite(&velocity) & finite(&omega)
                    };
                    if !all_finite {
                        first = first.min(i);
                    }
                }
                // the next step's first half kick and drift, while the chunk's grains
                // are in this core's cache
                let drifted = if then_drift {
                    let loads = (&*force, &*torque, &mass[..], &inverse_inertia[..]);
                    first_half.chunk(lo, (position, velocity, spin), loads, measure)
                } else {
                    DriftMeasures::none(measure)
                };
                (first, drifted)
            },
            |a, b| (a.0.min(b.0), a.1.combine(b.1)),
        );
        self.first_non_finite = first_non_finite;
        let t3 = Instant::now();
        self.times.pair += (t2 - t0).as_secs_f64();
        self.times.gather += (t3 - t2).as_secs_f64();
        then_drift.then_some(drifted)
    }
}
