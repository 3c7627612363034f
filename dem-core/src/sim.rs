//! The stepping engine: velocity Verlet with rotation in LAMMPS's order, a parallel
//! force pass that is bitwise deterministic for any thread count, Verlet-skin neighbor
//! updates and contact histories carried by stable ids.
//!
//! One step (SPEC, LAMMPS `fix nve/sphere` + `fix viscous`):
//! 1. half kick: `v += (δt/2) F/m`, `ω += (δt/2) τ/I`;
//! 2. drift: `r += δt v`, wrapped along periodic axes;
//! 3. neighbor update if any grain moved more than half the skin since the last one;
//! 4. forces with the half-step velocities: pair law, wall law, global damping `−c v`;
//! 5. half kick.
//!
//! The very first force evaluation (before step 1) does not advance contact histories.

use crate::domain::{Domain, Wall};
use crate::error::CoreError;
use crate::grains::Grains;
use crate::history::PairHistoryStore;
use crate::law::{PairForce, PairGeometry, PairLaw, StepInfo, WallForce, WallGeometry, WallLaw};
use crate::neighbor::{NeighborFinder, PairList, SpatialOrder};
use crate::snapshot::{ContactList, PairContact, Snapshot, WallContact};
use crate::vector::{Vec3, ZERO};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Smallest number of items a parallel task takes (keeps small systems serial-ish).
const MIN_PARALLEL_LEN: usize = 512;

/// Settings of the stepping engine, with the paper's values as `Default`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EngineSettings {
    /// Time step `δt` (paper: 1e-5).
    pub time_step: f64,
    /// Global viscous damping `c`, force `−c v_i` (paper: 0.01).
    pub global_damping: f64,
    /// Verlet skin: pairs are candidates within `R_i + R_j + skin` (LAMMPS `neighbor 0.4`).
    pub skin: f64,
    /// Re-order grains along the spatial order every this many neighbor rebuilds
    /// (0: never). Needs a [`SpatialOrder`] set with [`Simulation::set_spatial_order`].
    pub reorder_every: u32,
}

impl Default for EngineSettings {
    fn default() -> Self {
        Self {
            time_step: 1e-5,
            global_damping: 0.01,
            skin: 0.4,
            reorder_every: 20,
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
        if !(self.skin.is_finite() && self.skin >= 0.0) {
            return Err(CoreError::InvalidSetting {
                key: "skin",
                value: self.skin,
                allowed: "a finite value >= 0",
            });
        }
        Ok(())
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
}

/// Incident pairs of every grain, in a fixed order (compressed rows).
#[derive(Debug, Clone, Default)]
struct Incidence {
    offsets: Vec<u32>,
    /// `pair_index << 1 | (1 if the grain is j)`.
    entries: Vec<u32>,
}

impl Incidence {
    fn build(&mut self, pairs: &PairList, n: usize) {
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        for p in &pairs.pairs {
            self.offsets[p[0] as usize + 1] += 1;
            self.offsets[p[1] as usize + 1] += 1;
        }
        for i in 0..n {
            self.offsets[i + 1] += self.offsets[i];
        }
        self.entries.clear();
        self.entries.resize(2 * pairs.len(), 0);
        let mut cursor: Vec<u32> = self.offsets[..n].to_vec();
        for (k, p) in pairs.pairs.iter().enumerate() {
            let k = k as u32;
            let a = p[0] as usize;
            let b = p[1] as usize;
            self.entries[cursor[a] as usize] = k << 1;
            cursor[a] += 1;
            self.entries[cursor[b] as usize] = (k << 1) | 1;
            cursor[b] += 1;
        }
    }

    fn heap_bytes(&self) -> usize {
        (self.offsets.capacity() + self.entries.capacity()) * std::mem::size_of::<u32>()
    }
}

/// A grain system stepped in time with a pair law `P`, a wall law `W` and a neighbor
/// finder `N`.
pub struct Simulation<P: PairLaw, W: WallLaw, N: NeighborFinder> {
    grains: Grains,
    domain: Domain,
    pair_law: P,
    wall_law: W,
    finder: N,
    settings: EngineSettings,
    spatial_order: Option<Box<dyn SpatialOrder>>,
    step: u64,
    time: f64,
    pairs: PairList,
    pair_history: PairHistoryStore<P::History>,
    pair_forces: Vec<PairForce>,
    pair_overlap: Vec<f64>,
    incidence: Incidence,
    wall_history: Vec<W::History>,
    wall_forces: Vec<WallForce>,
    reference_positions: Vec<Vec3>,
    needs_rebuild: bool,
    forces_current: bool,
    counters: EngineCounters,
    /// Largest relative change of a box length by [`Simulation::deform`] since the last
    /// rebuild (affine remaps change pair distances without moving grains relative to
    /// the reference positions).
    affine_strain: f64,
    /// Largest pair search distance `2 R_max + skin` at the last rebuild.
    max_search_distance: f64,
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder> Simulation<P, W, N> {
    /// Builds a simulation after validating the grains, the box and the settings.
    /// Positions along periodic axes are wrapped into the box.
    pub fn new(
        mut grains: Grains,
        domain: Domain,
        pair_law: P,
        wall_law: W,
        finder: N,
        settings: EngineSettings,
    ) -> Result<Self, CoreError> {
        grains.validate()?;
        domain.validate()?;
        settings.validate()?;
        for p in grains.position.iter_mut() {
            domain.wrap(p);
        }
        domain.check_inside(&grains.id, &grains.position)?;
        let n = grains.len();
        let nw = domain.walls.len();
        Ok(Self {
            grains,
            domain,
            pair_law,
            wall_law,
            finder,
            settings,
            spatial_order: None,
            step: 0,
            time: 0.0,
            pairs: PairList::new(),
            pair_history: PairHistoryStore::new(),
            pair_forces: Vec::new(),
            pair_overlap: Vec::new(),
            incidence: Incidence::default(),
            wall_history: vec![W::History::default(); n * nw],
            wall_forces: vec![WallForce::ZERO; n * nw],
            reference_positions: Vec::new(),
            needs_rebuild: true,
            forces_current: false,
            counters: EngineCounters::default(),
            affine_strain: 0.0,
            max_search_distance: 0.0,
        })
    }

    /// The grains.
    pub fn grains(&self) -> &Grains {
        &self.grains
    }

    /// Mutable access to the grains. Marks the neighbor list and the forces stale: the
    /// next step rebuilds and re-evaluates forces first (without advancing histories).
    pub fn grains_mut(&mut self) -> &mut Grains {
        self.needs_rebuild = true;
        self.forces_current = false;
        &mut self.grains
    }

    /// The box.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// Replaces the box (for example while compressing), after validation. Marks the
    /// neighbor list and forces stale. Wall histories are kept.
    pub fn set_domain(&mut self, domain: Domain) -> Result<(), CoreError> {
        domain.validate()?;
        if domain.walls.len() != self.domain.walls.len() {
            let n = self.grains.len() * domain.walls.len();
            self.wall_history = vec![W::History::default(); n];
            self.wall_forces = vec![WallForce::ZERO; n];
        }
        self.domain = domain;
        for p in self.grains.position.iter_mut() {
            self.domain.wrap(p);
        }
        self.needs_rebuild = true;
        self.forces_current = false;
        Ok(())
    }

    /// Sets the velocity of the wall on one side (no effect on geometry); forces are
    /// re-evaluated before the next step only if they depend on it, which they do.
    pub fn set_wall_velocity(&mut self, side: crate::domain::WallSide, velocity: Vec3) {
        for w in self.domain.walls.iter_mut().filter(|w| w.side == side) {
            w.velocity = velocity;
        }
    }

    /// The pair law.
    pub fn pair_law(&self) -> &P {
        &self.pair_law
    }

    /// The wall law.
    pub fn wall_law(&self) -> &W {
        &self.wall_law
    }

    /// The neighbor finder.
    pub fn finder(&self) -> &N {
        &self.finder
    }

    /// The engine settings.
    pub fn settings(&self) -> &EngineSettings {
        &self.settings
    }

    /// Changes the settings (validated). Marks the neighbor list stale when the skin
    /// changes.
    pub fn set_settings(&mut self, settings: EngineSettings) -> Result<(), CoreError> {
        settings.validate()?;
        if settings.skin != self.settings.skin {
            self.needs_rebuild = true;
        }
        self.settings = settings;
        Ok(())
    }

    /// Sets the ordering used for re-ordering grains every `reorder_every` rebuilds.
    pub fn set_spatial_order(&mut self, order: Option<Box<dyn SpatialOrder>>) {
        self.spatial_order = order;
    }

    /// Steps taken so far.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Simulated time so far.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Sets the step counter and time (for restoring a checkpoint).
    pub fn set_clock(&mut self, step: u64, time: f64) {
        self.step = step;
        self.time = time;
    }

    /// What the engine has done so far.
    pub fn counters(&self) -> EngineCounters {
        self.counters
    }

    /// The current candidate pair list.
    pub fn pair_list(&self) -> &PairList {
        &self.pairs
    }

    /// Whether forces and torques in the grains are those of the current state.
    pub fn forces_current(&self) -> bool {
        self.forces_current
    }

    /// Forces a neighbor rebuild before the next force evaluation.
    pub fn request_rebuild(&mut self) {
        self.needs_rebuild = true;
    }

    /// The first force evaluation of a run (LAMMPS's setup): rebuilds the neighbor list
    /// if needed and computes forces without advancing contact histories. Called by
    /// [`step`](Self::step) when forces are stale.
    pub fn setup(&mut self) -> Result<(), CoreError> {
        if self.needs_rebuild {
            self.rebuild()?;
        }
        self.compute_forces(false);
        self.forces_current = true;
        Ok(())
    }

    /// One velocity-Verlet step.
    pub fn step(&mut self) -> Result<(), CoreError> {
        if !self.forces_current {
            self.setup()?;
        }
        let dt = self.settings.time_step;
        self.half_kick();
        {
            let domain = &self.domain;
            self.grains
                .position
                .par_iter_mut()
                .zip(self.grains.velocity.par_iter())
                .with_min_len(MIN_PARALLEL_LEN)
                .for_each(|(x, v)| {
                    *x += v * dt;
                    domain.wrap(x);
                });
        }
        if self.needs_rebuild || self.moved_beyond_half_skin() {
            self.rebuild()?;
        }
        self.compute_forces(true);
        self.half_kick();
        self.step += 1;
        self.time += dt;
        Ok(())
    }

    /// `n` steps.
    pub fn run(&mut self, n: u64) -> Result<(), CoreError> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    fn half_kick(&mut self) {
        let half_dt = 0.5 * self.settings.time_step;
        let g = &mut self.grains;
        g.velocity
            .par_iter_mut()
            .zip(g.spin.par_iter_mut())
            .zip(g.force.par_iter())
            .zip(g.torque.par_iter())
            .zip(g.mass.par_iter())
            .zip(g.inverse_inertia.par_iter())
            .with_min_len(MIN_PARALLEL_LEN)
            .for_each(|(((((v, w), f), t), &m), &inv_i)| {
                *v += f * (half_dt / m);
                *w += t * (half_dt * inv_i);
            });
    }

    /// Velocities and spins, for thermostats and minimizers that act between steps.
    /// Unlike [`grains_mut`](Self::grains_mut) this keeps the neighbor list and forces
    /// (velocity-dependent forces are re-evaluated at the next step as usual).
    pub fn kinematics_mut(&mut self) -> (&mut [Vec3], &mut [Vec3]) {
        (&mut self.grains.velocity, &mut self.grains.spin)
    }

    /// Scales the box about its lower corner by `scale` per axis and remaps every
    /// position affinely (as LAMMPS `fix deform … remap x`); walls move with the z
    /// bounds. Velocities are not changed. The neighbor list is kept while the affine
    /// change of pair distances stays within the skin.
    pub fn deform(&mut self, scale: Vec3) -> Result<(), CoreError> {
        if scale.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(CoreError::InvalidSetting {
                key: "deform scale",
                value: scale.iter().copied().fold(f64::NAN, f64::min),
                allowed: "finite factors > 0",
            });
        }
        let lo = self.domain.lo;
        let mut domain = self.domain.clone();
        for k in 0..3 {
            domain.hi[k] = lo[k] + (self.domain.hi[k] - lo[k]) * scale[k];
        }
        for w in domain.walls.iter_mut() {
            w.z = lo.z + (w.z - lo.z) * scale.z;
        }
        domain.validate()?;
        let remap = |p: &mut Vec3| {
            for k in 0..3 {
                p[k] = lo[k] + (p[k] - lo[k]) * scale[k];
            }
        };
        for p in self.grains.position.iter_mut() {
            remap(p);
            domain.wrap(p);
        }
        for p in self.reference_positions.iter_mut() {
            remap(p);
            domain.wrap(p);
        }
        self.domain = domain;
        let strain = scale.iter().map(|s| (s - 1.0).abs()).fold(0.0, f64::max);
        self.affine_strain += strain;
        Ok(())
    }

    fn moved_beyond_half_skin(&self) -> bool {
        let skin_left = self.settings.skin - self.affine_strain * self.max_search_distance;
        if skin_left <= 0.0 {
            return true;
        }
        let limit = 0.5 * skin_left;
        let limit_sq = limit * limit;
        let domain = &self.domain;
        self.grains
            .position
            .par_iter()
            .zip(self.reference_positions.par_iter())
            .with_min_len(MIN_PARALLEL_LEN)
            .any(|(x, x0)| domain.minimum_image(x - x0).norm_squared() > limit_sq)
    }

    /// Rebuilds the candidate pair list (re-ordering grains first when due), carrying
    /// contact histories by ids.
    pub fn rebuild(&mut self) -> Result<(), CoreError> {
        self.pair_history.detach(&self.pairs, &self.grains.id);
        let reorder_due = self.settings.reorder_every > 0
            && self.counters.rebuilds % u64::from(self.settings.reorder_every) == 0;
        if reorder_due {
            if let Some(order) = &self.spatial_order {
                let perm = order.order(&self.grains.position, &self.domain);
                self.apply_permutation(&perm)?;
                self.counters.reorders += 1;
            }
        }
        self.rebuild_from_detached()
    }

    fn apply_permutation(&mut self, perm: &[usize]) -> Result<(), CoreError> {
        self.grains.permute(perm)?;
        let nw = self.domain.walls.len();
        if nw > 0 {
            let old_h = std::mem::take(&mut self.wall_history);
            let old_f = std::mem::take(&mut self.wall_forces);
            self.wall_history = perm
                .iter()
                .flat_map(|&k| old_h[k * nw..(k + 1) * nw].iter().copied())
                .collect();
            self.wall_forces = perm
                .iter()
                .flat_map(|&k| old_f[k * nw..(k + 1) * nw].iter().copied())
                .collect();
        }
        Ok(())
    }

    /// Re-orders the grains now (`order[k]` is the old index of new grain `k`), carrying
    /// ids and every history; the neighbor list is rebuilt.
    pub fn reorder(&mut self, order: &[usize]) -> Result<(), CoreError> {
        crate::grains::check_permutation(order, self.grains.len())?;
        self.pair_history.detach(&self.pairs, &self.grains.id);
        self.apply_permutation(order)?;
        self.counters.reorders += 1;
        self.rebuild_from_detached()
    }

    fn compute_forces(&mut self, advance_history: bool) {
        let info = StepInfo {
            dt: self.settings.time_step,
            advance_history,
        };
        let g = &self.grains;
        let domain = &self.domain;
        let pair_law = &self.pair_law;
        // 1. every candidate pair once, into the per-pair buffer
        self.pairs
            .pairs
            .par_iter()
            .zip(self.pair_history.values.par_iter_mut())
            .zip(self.pair_forces.par_iter_mut())
            .zip(self.pair_overlap.par_iter_mut())
            .with_min_len(MIN_PARALLEL_LEN)
            .for_each(|(((pair, history), out), overlap_out)| {
                let (i, j) = (pair[0] as usize, pair[1] as usize);
                let d = domain.minimum_image(g.position[i] - g.position[j]);
                let radius_sum = g.radius[i] + g.radius[j];
                let r_sq = d.norm_squared();
                if r_sq >= radius_sum * radius_sum {
                    *history = P::History::default();
                    *out = PairForce::ZERO;
                    *overlap_out = 0.0;
                    return;
                }
                let distance = r_sq.sqrt();
                let geometry = PairGeometry {
                    normal: d / distance,
                    distance,
                    overlap: radius_sum - distance,
                    radius_i: g.radius[i],
                    radius_j: g.radius[j],
                    mass_i: g.mass[i],
                    mass_j: g.mass[j],
                    relative_velocity: g.velocity[i] - g.velocity[j],
                    spin_i: g.spin[i],
                    spin_j: g.spin[j],
                };
                *out = pair_law.force(&geometry, history, &info);
                *overlap_out = geometry.overlap;
            });
        // 2. every (grain, wall) contact, into the per-grain wall buffer
        let walls: &[Wall] = &domain.walls;
        let nw = walls.len();
        if nw > 0 {
            let wall_law = &self.wall_law;
            self.wall_history
                .par_chunks_mut(nw)
                .zip(self.wall_forces.par_chunks_mut(nw))
                .enumerate()
                .with_min_len(MIN_PARALLEL_LEN)
                .for_each(|(i, (w_hist, w_force))| {
                    for ((wall, h), wf) in
                        walls.iter().zip(w_hist.iter_mut()).zip(w_force.iter_mut())
                    {
                        let distance = wall.signed_distance(g.position[i].z).abs();
                        let overlap = g.radius[i] - distance;
                        if overlap <= 0.0 {
                            *h = W::History::default();
                            *wf = WallForce::ZERO;
                            continue;
                        }
                        let geometry = WallGeometry {
                            normal: wall.normal(),
                            distance,
                            overlap,
                            radius: g.radius[i],
                            mass: g.mass[i],
                            relative_velocity: g.velocity[i] - wall.velocity,
                            spin: g.spin[i],
                        };
                        *wf = wall_law.force(&geometry, h, &info);
                    }
                });
        }
        // 3. every grain gathers its pairs in a fixed order, adds walls and damping
        let pair_forces = &self.pair_forces;
        let wall_forces = &self.wall_forces;
        let incidence = &self.incidence;
        let damping = self.settings.global_damping;
        let velocities = &self.grains.velocity;
        self.grains
            .force
            .par_iter_mut()
            .zip(self.grains.torque.par_iter_mut())
            .enumerate()
            .with_min_len(MIN_PARALLEL_LEN)
            .for_each(|(i, (force, torque))| {
                let mut f = ZERO;
                let mut t = ZERO;
                let start = incidence.offsets[i] as usize;
                let end = incidence.offsets[i + 1] as usize;
                for &entry in &incidence.entries[start..end] {
                    let pf = &pair_forces[(entry >> 1) as usize];
                    if entry & 1 == 0 {
                        f += pf.on_i();
                        t += pf.torque_i;
                    } else {
                        f -= pf.on_i();
                        t += pf.torque_j;
                    }
                }
                for wf in &wall_forces[i * nw..(i + 1) * nw] {
                    f += wf.total();
                    t += wf.torque;
                }
                if damping != 0.0 {
                    f -= velocities[i] * damping;
                }
                *force = f;
                *torque = t;
            });
    }

    /// The contacts of the last force evaluation, with branch vectors and forces.
    pub fn contacts(&self) -> ContactList {
        let g = &self.grains;
        let mut list = ContactList::default();
        for (k, pair) in self.pairs.pairs.iter().enumerate() {
            if self.pair_overlap.get(k).copied().unwrap_or(0.0) > 0.0 {
                let (i, j) = (pair[0] as usize, pair[1] as usize);
                let f = &self.pair_forces[k];
                list.pairs.push(PairContact {
                    i: pair[0],
                    j: pair[1],
                    branch: self.domain.minimum_image(g.position[i] - g.position[j]),
                    overlap: self.pair_overlap[k],
                    normal_force: f.normal,
                    tangential_force: f.tangential,
                });
            }
        }
        let nw = self.domain.walls.len();
        for i in 0..g.len() {
            for (w, wall) in self.domain.walls.iter().enumerate() {
                let distance = wall.signed_distance(g.position[i].z).abs();
                let overlap = g.radius[i] - distance;
                if overlap > 0.0 {
                    let wf = &self.wall_forces[i * nw + w];
                    list.walls.push(WallContact {
                        grain: i as u32,
                        side: wall.side,
                        branch: Vec3::new(0.0, 0.0, g.position[i].z - wall.z),
                        overlap,
                        normal_force: wf.normal,
                        tangential_force: wf.tangential,
                    });
                }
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

    /// The per-pair forces of the last evaluation, aligned with [`pair_list`](Self::pair_list).
    pub fn pair_forces(&self) -> &[PairForce] {
        &self.pair_forces
    }

    /// The per-(grain, wall) forces of the last evaluation: index `i * n_walls + w`.
    pub fn wall_forces(&self) -> &[WallForce] {
        &self.wall_forces
    }

    /// Non-default pair histories keyed by ordered ids, sorted (for checkpoints and
    /// comparisons).
    pub fn pair_histories(&self) -> Vec<(u64, u64, P::History)> {
        self.pair_history.keyed(&self.pairs, &self.grains.id)
    }

    /// Per-(grain, wall) histories: index `i * n_walls + w`.
    pub fn wall_histories(&self) -> &[W::History] {
        &self.wall_history
    }

    /// Restores contact histories, forces and the clock from a saved state (a
    /// checkpoint), so that stepping continues exactly as if never interrupted. The
    /// grains' forces and torques must be those saved with the state.
    pub fn restore(
        &mut self,
        step: u64,
        time: f64,
        pair_histories: Vec<(u64, u64, P::History)>,
        wall_histories: Vec<W::History>,
    ) -> Result<(), CoreError> {
        let expected = self.grains.len() * self.domain.walls.len();
        if wall_histories.len() != expected {
            return Err(CoreError::InconsistentLengths(format!(
                "{} wall histories for {} grains and {} walls",
                wall_histories.len(),
                self.grains.len(),
                self.domain.walls.len()
            )));
        }
        self.pairs.clear();
        self.pair_history.set_detached(pair_histories);
        // rebuild without detaching the restored list
        self.rebuild_from_detached()?;
        self.wall_history = wall_histories;
        self.step = step;
        self.time = time;
        self.recompute_contact_buffers();
        self.forces_current = true;
        Ok(())
    }

    fn rebuild_from_detached(&mut self) -> Result<(), CoreError> {
        self.finder.rebuild(
            &self.grains.position,
            &self.grains.radius,
            &self.domain,
            self.settings.skin,
            &mut self.pairs,
        )?;
        let ids = &self.grains.id;
        for p in self.pairs.pairs.iter_mut() {
            if ids[p[0] as usize] > ids[p[1] as usize] {
                p.swap(0, 1);
            }
        }
        let lost = self.pair_history.attach(&self.pairs, &self.grains.id);
        self.counters.histories_dropped += lost as u64;
        self.incidence.build(&self.pairs, self.grains.len());
        self.pair_forces.clear();
        self.pair_forces.resize(self.pairs.len(), PairForce::ZERO);
        self.pair_overlap.clear();
        self.pair_overlap.resize(self.pairs.len(), 0.0);
        self.reference_positions.clone_from(&self.grains.position);
        self.needs_rebuild = false;
        self.counters.rebuilds += 1;
        self.affine_strain = 0.0;
        self.max_search_distance = 2.0 * self.grains.max_radius() + self.settings.skin;
        Ok(())
    }

    fn recompute_contact_buffers(&mut self) {
        // Re-evaluate the per-contact buffers (for snapshots) from the restored state
        // without touching histories or the grains' forces.
        let saved_force = self.grains.force.clone();
        let saved_torque = self.grains.torque.clone();
        let saved_pair = self.pair_history.values.clone();
        let saved_wall = self.wall_history.clone();
        self.compute_forces(false);
        self.grains.force = saved_force;
        self.grains.torque = saved_torque;
        self.pair_history.values = saved_pair;
        self.wall_history = saved_wall;
    }

    /// Bytes held by the engine per grain: grains, neighbor structure, pair list,
    /// histories, force buffers and incidence.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.grains.heap_bytes()
            + self.finder.heap_bytes()
            + self.pairs.pairs.capacity() * size_of::<[u32; 2]>()
            + self.pair_history.heap_bytes()
            + self.pair_forces.capacity() * size_of::<PairForce>()
            + self.pair_overlap.capacity() * size_of::<f64>()
            + self.incidence.heap_bytes()
            + self.wall_history.capacity() * size_of::<W::History>()
            + self.wall_forces.capacity() * size_of::<WallForce>()
            + self.reference_positions.capacity() * size_of::<Vec3>()
    }
}
