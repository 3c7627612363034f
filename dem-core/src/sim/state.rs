//! The state as callers read and restore it: contacts, histories, snapshots,
//! checkpoint restore, memory.

use crate::domain::WallSide;
use crate::error::CoreError;
use crate::integrator::{Integrator, StepSize};
use crate::law::{PairForce, PairGeometry, PairLaw, StepInfo, WallForce, WallGeometry, WallLaw};
use crate::neighbor::NeighborFinder;
use crate::sim::Simulation;
use crate::sim::force::layout::{PairSlot, WallCandidate};
use crate::snapshot::{ContactList, PairContact, Snapshot, WallContact};
use crate::vector::Vec3;

impl<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> Simulation<P, W, N, I> {
    /// After a rebuild outside a step: evaluates the pair and wall forces of the new
    /// lists again (the state is the one the last evaluation saw), keeping grain
    /// forces, torques and every history, so the contacts stay those of the last
    /// evaluation. Nothing to do before the first evaluation.
    ///
    /// The evaluation saw the half-step velocities; when the second half kick has been
    /// applied since, they are taken back (`v − (δt/2) F/m`, `ω − (δt/2) τ/I`, exact to
    /// round-off) for the re-evaluation, then the current ones restored.
    pub(crate) fn refresh_pair_forces(&mut self) {
        // without kept forces, contacts are evaluated from the state when asked
        if !self.forces_current || !(self.keep_pair_forces || self.record_details) {
            return;
        }
        self.evaluate_again();
    }

    /// The evaluation of [`refresh_pair_forces`](Self::refresh_pair_forces), whatever
    /// is kept (the wall forces are always): on a split run, the ghosts at their
    /// owners' half-step velocities (collective).
    pub(crate) fn evaluate_again(&mut self) {
        let ghost_half_step = if self.kicked {
            self.ghost_half_step()
        } else {
            None
        };
        let saved_force = self.grains.force.clone();
        let saved_torque = self.grains.torque.clone();
        let saved_pair = self.pair_history.values.clone();
        let saved_wall = self.wall_history.clone();
        let owned = self.owned();
        let saved_kinematics = self.kicked.then(|| {
            let g = &mut self.grains;
            let kept = (g.velocity.clone(), g.spin.clone());
            let step = StepSize::new(self.settings.time_step);
            // (a split run's ghosts hold their owners' half-step velocities already)
            for i in 0..owned {
                (g.velocity[i], g.spin[i]) =
                    self.integrator
                        .before_second_half(step, g.velocity[i], g.spin[i], g.load(i));
            }
            for (k, &(v, w)) in ghost_half_step.iter().flatten().enumerate() {
                (g.velocity[owned + k], g.spin[owned + k]) = (v, w);
            }
            kept
        });
        self.compute_forces(false, false, false);
        self.grains.force = saved_force;
        self.grains.torque = saved_torque;
        self.pair_history.values = saved_pair;
        self.wall_history = saved_wall;
        if let Some((v, w)) = saved_kinematics {
            self.grains.velocity = v;
            self.grains.spin = w;
        }
    }

    /// The contacts of the last force evaluation, with branch vectors and forces. The
    /// force of each pair is split into its normal and tangential parts along the
    /// branch (exact when details are recorded, to round-off otherwise). When pair
    /// forces are not kept ([`set_keep_pair_forces`](Self::set_keep_pair_forces)),
    /// each contact's force is evaluated again from the state: the law with the
    /// contact's history, without advancing it, and the half-step velocities taken back
    /// from the kicked ones, which gives the evaluation's force to round-off for a law
    /// that computes the force from the history it has just updated (as LAMMPS and
    /// [`PairLaw`]s of `dem-contact` do), unless the velocities were changed after the
    /// step (as FIRE does).
    ///
    /// On a rank of a split run, the contacts of its grains with their ghosts as well
    /// (each such pair also on the ghost's rank), a ghost's half-step velocity being
    /// the one it received (to round-off that of its owner's take-back:
    /// [`with_gathered_snapshot`](Self::with_gathered_snapshot) has the owners' bits).
    pub fn contacts(&self) -> ContactList {
        self.contacts_with(None)
    }

    /// The step size whose half kick [`contacts`](Self::contacts) takes back: none
    /// before a second half (the half-step velocities are the current ones then).
    pub(crate) fn take_back_step(&self) -> StepSize {
        if self.kicked {
            StepSize::new(self.settings.time_step)
        } else {
            StepSize {
                dt: self.settings.time_step,
                half_dt: 0.0,
            }
        }
    }

    /// [`contacts`](Self::contacts), the half-step velocity and spin of each ghost
    /// (grain `owned + k` at `k`) given when known (their owners' take-back).
    pub(crate) fn contacts_with(&self, ghost_half_step: Option<&[(Vec3, Vec3)]>) -> ContactList {
        let g = &self.grains;
        let mut list = ContactList::default();
        let boundary = self.interior_pairs();
        let step = self.take_back_step();
        // (a split run's ghosts hold their owners' half-step velocities, never kicked)
        let owned = self.owned();
        let force_time = |i: usize| {
            if i >= owned {
                return ghost_half_step
                    .and_then(|h| h.get(i - owned).copied())
                    .unwrap_or((g.velocity[i], g.spin[i]));
            }
            self.integrator
                .before_second_half(step, g.velocity[i], g.spin[i], g.load(i))
        };
        let info = StepInfo {
            dt: self.settings.time_step,
            advance_history: false,
        };
        for (k, pair) in self.pairs.pairs.iter().enumerate() {
            let (i, j) = (pair[0] as usize, pair[1] as usize);
            let branch = self.domain.minimum_image(g.position[i] - g.position[j]);
            let distance = branch.norm();
            let overlap = g.radius[i] + g.radius[j] - distance;
            let held = P::HOLDS_APART && self.pair_history.values[k] != P::History::default();
            if overlap <= 0.0 && !held {
                continue;
            }
            let split = |f: Vec3| {
                let n = branch / distance;
                let normal = n * f.dot(&n);
                (normal, f - normal)
            };
            let (normal_force, tangential_force) = if self.record_details {
                (self.details[k].normal, self.details[k].tangential)
            } else if !self.keep_pair_forces {
                let Some(geometry) =
                    pair_geometry(&self.domain, g, (i, j), force_time(i), force_time(j), held)
                else {
                    continue;
                };
                let mut history = self.pair_history.values[k];
                let f = self.pair_law.force(&geometry, &mut history, &info);
                (f.normal, f.tangential)
            } else if k >= boundary {
                split(self.boundary_slots[k - boundary].force)
            } else {
                split(self.pair_force[k])
            };
            list.pairs.push(PairContact {
                i: pair[0],
                j: pair[1],
                branch,
                overlap,
                normal_force,
                tangential_force,
            });
        }
        for ((c, wf), h) in self
            .wall_candidates
            .iter()
            .zip(&self.wall_forces)
            .zip(&self.wall_history)
        {
            let i = c.grain as usize;
            let wall = &self.domain.walls[c.wall as usize];
            let distance = self
                .wall_extent
                .distance(wall.signed_distance(g.position[i].z));
            let overlap = g.radius[i] - distance;
            let held = W::HOLDS_APART && *h != W::History::default();
            if overlap > 0.0 || held {
                list.walls.push(WallContact {
                    grain: c.grain,
                    side: wall.side,
                    branch: Vec3::new(0.0, 0.0, g.position[i].z - wall.z),
                    overlap,
                    normal_force: wf.normal,
                    tangential_force: wf.tangential,
                });
            }
        }
        list
    }

    /// Calls `f` with a snapshot of the current state (contacts of the last force
    /// evaluation).
    pub fn with_snapshot<T>(&self, f: impl FnOnce(&Snapshot<'_>) -> T) -> T {
        let contacts = self.contacts();
        let snapshot = Snapshot::new(self.step, self.time, &self.grains, &self.domain, &contacts);
        f(&snapshot)
    }

    /// The full force of every candidate pair at the last evaluation, aligned with
    /// [`pair_list`](Self::pair_list); empty unless
    /// [`set_record_details`](Self::set_record_details) is on.
    pub fn pair_forces(&self) -> &[PairForce] {
        &self.details
    }

    /// The force of every wall candidate at the last evaluation, aligned with
    /// [`wall_candidates`](Self::wall_candidates).
    pub fn wall_forces(&self) -> &[WallForce] {
        &self.wall_forces
    }

    /// Non-default pair histories keyed by ordered ids `(id_i, id_j)`, sorted (for
    /// checkpoints and comparisons).
    pub fn pair_histories(&self) -> Vec<(u64, u64, P::History)> {
        self.pair_history.keyed(&self.pairs, &self.grains.id)
    }

    /// Non-default wall histories keyed by grain id and wall side, sorted.
    pub fn wall_histories(&self) -> Vec<(u64, WallSide, W::History)> {
        let empty = W::History::default();
        let mut v: Vec<(u64, WallSide, W::History)> = self
            .wall_candidates
            .iter()
            .zip(&self.wall_history)
            .filter(|(_, h)| **h != empty)
            .map(|(c, h)| {
                (
                    self.grains.id[c.grain as usize],
                    self.domain.walls[c.wall as usize].side,
                    *h,
                )
            })
            .collect();
        v.sort_unstable_by_key(|&(id, side, _)| (id, side == WallSide::Top));
        v
    }

    /// Restores contact histories and the clock from a saved state (a checkpoint), so
    /// that stepping continues exactly as if never interrupted. The grains' forces and
    /// torques must be those saved with the state. The contact forces seen by
    /// [`contacts`](Self::contacts) right after a restore are re-evaluated without
    /// advancing histories, with the half-step velocities taken back from the saved
    /// ones (a saved state is taken after a step's second half kick): they match the
    /// saved step to round-off, unless the velocities were changed after that step (as
    /// FIRE does). The next step is exact.
    pub fn restore(
        &mut self,
        step: u64,
        time: f64,
        pair_histories: Vec<(u64, u64, P::History)>,
        wall_histories: Vec<(u64, WallSide, W::History)>,
    ) -> Result<(), CoreError> {
        self.pairs.clear();
        self.wall_candidates.clear();
        self.wall_history.clear();
        let unknown = self
            .pair_history
            .set_detached_keyed(&pair_histories, &self.grains.id);
        let mut index: Vec<(u64, u32)> = self
            .grains
            .id
            .iter()
            .enumerate()
            .map(|(k, &id)| (id, k as u32))
            .collect();
        index.sort_unstable();
        self.wall_detached.clear();
        let mut unknown_walls = 0;
        for (id, side, h) in wall_histories {
            let grain = index
                .binary_search_by_key(&id, |&(x, _)| x)
                .ok()
                .map(|pos| index[pos].1);
            let wall = self.domain.walls.iter().position(|w| w.side == side);
            match (grain, wall) {
                (Some(g), Some(w)) => self.wall_detached.push((g, w as u8, h)),
                _ => unknown_walls += 1,
            }
        }
        if unknown + unknown_walls > 0 {
            return Err(CoreError::InconsistentLengths(format!(
                "{unknown} pair and {unknown_walls} wall histories name grains or walls not in the state"
            )));
        }
        self.wall_detached.sort_unstable_by_key(|&(g, w, _)| (g, w));
        self.rebuild_lists()?;
        self.step = step;
        self.time = time;
        // re-evaluate the pair forces for snapshots, keeping grain forces and histories
        self.forces_current = true;
        self.kicked = true;
        self.refresh_pair_forces();
        Ok(())
    }

    /// Heap bytes held by the engine: grains, neighbor structure, pair list,
    /// histories, pair forces, boundary torques, incidence, wall candidates and
    /// reference positions.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.grains.heap_bytes()
            + self.finder.heap_bytes()
            + self.pairs.pairs.capacity() * size_of::<[u32; 2]>()
            + self.pair_history.heap_bytes()
            + self.pair_force.capacity() * size_of::<Vec3>()
            + self.boundary_slots.capacity() * size_of::<PairSlot>()
            + self.block_offsets.capacity() * size_of::<u32>()
            + self.details.capacity() * size_of::<PairForce>()
            + self.incidence.heap_bytes()
            + self.inner.heap_bytes()
            + self.wall_candidates.capacity() * size_of::<WallCandidate>()
            + self.wall_history.capacity() * size_of::<W::History>()
            + self.wall_forces.capacity() * size_of::<WallForce>()
            + self.wall_offsets.capacity() * size_of::<u32>()
            + self.wall_detached.capacity() * size_of::<(u32, u8, W::History)>()
            + self.reference_positions.capacity() * size_of::<Vec3>()
    }
}

/// The geometry of the pair `(i, j)` at the grains' positions, with `(velocity, spin)`
/// of each as given (the force evaluation's half-step ones, or the current ones), as
/// the force pass computes it to round-off; `None` when the grains do not touch and
/// the contact is not `held` (a contact the law holds apart).
pub(crate) fn pair_geometry(
    domain: &crate::domain::Domain,
    g: &crate::grains::Grains,
    (i, j): (usize, usize),
    (velocity_i, spin_i): (Vec3, Vec3),
    (velocity_j, spin_j): (Vec3, Vec3),
    held: bool,
) -> Option<PairGeometry> {
    let branch = domain.minimum_image(g.position[i] - g.position[j]);
    let distance = branch.norm();
    let overlap = g.radius[i] + g.radius[j] - distance;
    (overlap > 0.0 || held).then(|| PairGeometry {
        normal: branch * (1.0 / distance),
        distance,
        overlap,
        radius_i: g.radius[i],
        radius_j: g.radius[j],
        mass_i: g.mass[i],
        mass_j: g.mass[j],
        relative_velocity: velocity_i - velocity_j,
        spin_i,
        spin_j,
    })
}

/// The geometry of grain `i` on `wall` with its `(velocity, spin)` as given, as the
/// force pass computes it; `None` when it does not touch and is not `held`.
pub(crate) fn wall_geometry(
    (wall, extent): (&crate::domain::Wall, crate::domain::WallExtent),
    g: &crate::grains::Grains,
    i: usize,
    (velocity, spin): (Vec3, Vec3),
    held: bool,
) -> Option<WallGeometry> {
    let distance = extent.distance(wall.signed_distance(g.position[i].z));
    let overlap = g.radius[i] - distance;
    (overlap > 0.0 || held).then(|| WallGeometry {
        normal: wall.normal(),
        distance,
        overlap,
        radius: g.radius[i],
        mass: g.mass[i],
        relative_velocity: velocity - wall.velocity,
        spin,
    })
}
