//! The stepping engine: a time integrator ([`Integrator`], velocity Verlet with
//! rotation in LAMMPS's order by default), a parallel force pass that is bitwise
//! deterministic for any thread count, Verlet-skin neighbor updates and contact
//! histories carried by stable ids.
//!
//! One step (SPEC, LAMMPS `fix nve/sphere` + `fix viscous`; see
//! [`integrator`](crate::integrator)):
//! 1. the integrator's first half: half kick `v += (δt/2) F/m`, `ω += (δt/2) τ/I`,
//!    drift `r += δt v`, wrapped along periodic axes;
//! 2. neighbor update if any grain moved more than half the skin since the last one;
//! 3. forces with the half-step velocities: pair law, wall law, global damping `−c v`;
//! 4. the integrator's second half: half kick.
//!
//! The engine's files: `settings` and `counters` (what a caller sets and reads),
//! `force` (`layout`: force blocks, slots and incidence; `batch`: a work item's
//! candidates in lanes for the law; `pass`: the force pass and the gather), `integrate`
//! (the integrator's passes and the skin check's measures), `lists` (rebuilds,
//! partition, inner list, re-ordering), `guard` (blow-up checks), `state` (contacts,
//! histories, snapshots, restore).
//!
//! The very first force evaluation (before step 1) does not advance contact histories.
//!
//! The force pass splits the grains into an even number of equal blocks of consecutive
//! indices ([`force_block_size`]; grains are kept in space-filling-curve order, so a
//! block is a compact region). A pair inside one block is summed straight into its two
//! grains by the task that owns the block, in pair order; a pair across blocks (a
//! minority, fewer with larger blocks) leaves its force and torques in a slot, which each grain adds afterwards in a fixed order with its walls.
//! Neither the blocks nor any order of summation depends on the number of threads.
//!
//! Between neighbor rebuilds an inner list ([`EngineSettings::inner_skin`]) keeps the
//! pair pass to the candidates within a small gap of touching: a pass over every
//! candidate notes them, and the following steps evaluate only those until the
//! fastest grain's drift since could have closed that gap. Pairs are still visited in
//! list order, so forces, histories and sums are bitwise those without it.

mod counters;
mod drive;
mod energy;
mod force;
mod guard;
mod integrate;
mod lists;
mod settings;
mod split;
mod state;

pub use counters::{EngineCounters, PhaseTimes};
pub use drive::{PressureControl, VelocityTable, WallDrive};
pub use energy::{Dissipation, EnergyBook, EnergyLevels, EnergyTally, ExactSum, WorkTerms};
pub use force::layout::{WallCandidate, force_block_size};
pub use settings::{EngineSettings, Summation};
pub use split::Traffic;

use crate::domain::{Domain, WallSide};
use crate::error::CoreError;
use crate::grains::Grains;
use crate::history::PairHistoryStore;
use crate::integrator::{
    Integrator, NoHook, StepContext, StepHook, VelocityVerlet, check_time_step,
};
use crate::law::{PairForce, PairLaw, WallForce, WallLaw};
use crate::neighbor::{NeighborFinder, PairList, SpatialOrder};
use crate::team::Team;
use crate::vector::{Vec3, ZERO};
use force::layout::{Incidence, PairSlot};
use integrate::{DriftMeasures, SkinCheck};
use lists::InnerList;
pub use lists::ReorderSchedule;
use std::time::Instant;

/// Grains per work item of the kick-and-drift and gather passes (small enough that the
/// members finish together, large enough that handing out items costs nothing).
const GRAIN_CHUNK: usize = 512;
/// Grains per member of the step's team: smaller systems use fewer members (their
/// phases are too short to gain from a thread that first has to be scheduled).
const MIN_GRAINS_PER_MEMBER: usize = 2048;

/// How many team members a phase over `grains` grains asks for.
fn team_members(grains: usize) -> usize {
    grains.div_ceil(MIN_GRAINS_PER_MEMBER)
}

/// A grain system stepped in time with a pair law `P`, a wall law `W` and a neighbor
/// finder `N`.
///
/// Memory is proportional to the grains and to the candidate pairs: per pair, the
/// indices, the history and (unless [`set_keep_pair_forces`](Self::set_keep_pair_forces)
/// is off) the total force; per boundary pair (grains in different force blocks) a slot
/// with its force and two torques and two incidence entries; per grain near a wall,
/// one wall slot. Full per-pair force details
/// ([`PairForce`], normal and tangential apart) are kept only when asked for with
/// [`set_record_details`](Self::set_record_details).
pub struct Simulation<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator = VelocityVerlet> {
    grains: Grains,
    domain: Domain,
    pair_law: P,
    wall_law: W,
    finder: N,
    integrator: I,
    /// The settings; `settings.time_step` is the engine's one time step.
    settings: EngineSettings,
    spatial_order: Option<Box<dyn SpatialOrder>>,
    step: u64,
    time: f64,
    pairs: PairList,
    pair_history: PairHistoryStore<P::History>,
    /// Total force on `i` of every interior pair at the last evaluation (aligned with
    /// `pairs`), when kept (boundary pairs keep theirs in their slots).
    pair_force: Vec<Vec3>,
    keep_pair_forces: bool,
    /// `block_offsets[b]..block_offsets[b + 1]` are the interior pairs of force block
    /// `b`; the boundary pairs follow, from `block_offsets[blocks]`.
    block_offsets: Vec<u32>,
    /// Force and torques of every boundary pair.
    boundary_slots: Vec<PairSlot>,
    record_details: bool,
    details: Vec<PairForce>,
    /// The energy tally, while on (boxed: the engine's hot fields stay together).
    energy: Option<Box<energy::EnergyTally>>,
    /// Incident boundary pairs of every grain.
    incidence: Incidence,
    /// The inner list ([`EngineSettings::inner_skin`]).
    inner: InnerList,
    wall_candidates: Vec<WallCandidate>,
    wall_history: Vec<W::History>,
    wall_forces: Vec<WallForce>,
    /// `wall_offsets[i]..wall_offsets[i+1]` are grain `i`'s wall candidates.
    wall_offsets: Vec<u32>,
    wall_detached: Vec<(u32, u8, W::History)>,
    reference_positions: Vec<Vec3>,
    /// Upper bound on any grain's displacement from its reference position: the
    /// fastest grain's drifts since the last rebuild summed, plus round-off (infinity
    /// when not known, NaN after a non-finite velocity).
    travel: f64,
    /// Speed of the fastest grain at the last drift.
    last_speed: f64,
    needs_rebuild: bool,
    forces_current: bool,
    /// Whether the second half kick followed the last force evaluation.
    kicked: bool,
    counters: EngineCounters,
    /// When the engine re-orders the grains along the spatial order.
    reorder_schedule: ReorderSchedule,
    /// Neighbor rebuilds counted by the re-ordering schedule ([`ReorderSchedule`]):
    /// part of the state a checkpoint keeps.
    reorder_clock: u64,
    /// Largest relative change of a box length by [`Simulation::deform`] since the last
    /// rebuild (affine remaps change pair distances without moving grains relative to
    /// the reference positions).
    affine_strain: f64,
    /// Largest pair search distance `2 R_max + skin` at the last rebuild.
    max_search_distance: f64,
    /// The largest gap a contact holds apart at ([`PairLaw::holding_gap`]), at the last
    /// rebuild: the part of the skins a held contact may use, which grains' travel may
    /// not.
    holding_gap: f64,
    /// Grains per force block of the current lists.
    block_size: usize,
    times: PhaseTimes,
    /// Largest overlap over R* at the last evaluation, with its pair index.
    worst_overlap: (f64, usize),
    /// Lowest index of a grain with a non-finite force, torque, velocity or spin at the
    /// last evaluation (`usize::MAX`: none).
    first_non_finite: usize,
    /// Lowest index of a grain whose centre lay beyond a wall plane at the last
    /// evaluation (`usize::MAX`: none).
    first_crossed: usize,
    /// How each wall (by index) moves along z, with its load.
    driven: Vec<drive::DrivenWall>,
    /// The driven walls' load terms `(wall, grain id, force z)` of the last evaluation.
    load_terms: Vec<(u8, u64, f64)>,
    /// The threads of the step's phases (as many as the rayon pool the simulation is
    /// stepped in).
    team: Team,
    /// The ranks of a run split over several ([`split_over`](Self::split_over); boxed:
    /// the engine's hot fields stay together).
    split: Option<Box<split::Split>>,
    /// The order of each grain's sum over its pairs.
    summation: Summation,
    /// What a grain past a wall's plane touches.
    wall_extent: crate::domain::WallExtent,
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder> Simulation<P, W, N> {
    /// Builds a simulation stepped by velocity Verlet after validating the grains, the
    /// box and the settings. Positions along periodic axes are wrapped into the box.
    pub fn new(
        grains: Grains,
        domain: Domain,
        pair_law: P,
        wall_law: W,
        finder: N,
        settings: EngineSettings,
    ) -> Result<Self, CoreError> {
        Self::with_integrator(
            grains,
            domain,
            pair_law,
            wall_law,
            finder,
            settings,
            VelocityVerlet,
        )
    }
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> Simulation<P, W, N, I> {
    /// Builds a simulation stepped by `integrator` (as [`new`](Simulation::new)).
    pub fn with_integrator(
        mut grains: Grains,
        domain: Domain,
        pair_law: P,
        wall_law: W,
        finder: N,
        settings: EngineSettings,
        integrator: I,
    ) -> Result<Self, CoreError> {
        grains.validate()?;
        grains.shrink_to_fit();
        domain.validate()?;
        settings.validate()?;
        if domain.walls.len() > usize::from(u8::MAX) {
            return Err(CoreError::InvalidDomain("more than 255 walls".into()));
        }
        for p in grains.position.iter_mut() {
            domain.wrap(p);
        }
        domain.check_inside(&grains.id, &grains.position)?;
        Ok(Self {
            grains,
            domain,
            pair_law,
            wall_law,
            finder,
            integrator,
            settings,
            spatial_order: None,
            step: 0,
            time: 0.0,
            pairs: PairList::new(),
            pair_history: PairHistoryStore::new(),
            pair_force: Vec::new(),
            keep_pair_forces: true,
            block_offsets: Vec::new(),
            boundary_slots: Vec::new(),
            record_details: false,
            details: Vec::new(),
            energy: None,
            incidence: Incidence::default(),
            inner: InnerList::default(),
            wall_candidates: Vec::new(),
            wall_history: Vec::new(),
            wall_forces: Vec::new(),
            wall_offsets: Vec::new(),
            wall_detached: Vec::new(),
            reference_positions: Vec::new(),
            travel: f64::INFINITY,
            last_speed: 0.0,
            needs_rebuild: true,
            forces_current: false,
            kicked: false,
            counters: EngineCounters::default(),
            reorder_schedule: ReorderSchedule::AtRebuild,
            reorder_clock: 0,
            affine_strain: 0.0,
            max_search_distance: 0.0,
            holding_gap: 0.0,
            block_size: 1,
            times: PhaseTimes::default(),
            worst_overlap: (f64::NEG_INFINITY, usize::MAX),
            first_non_finite: usize::MAX,
            first_crossed: usize::MAX,
            driven: Vec::new(),
            load_terms: Vec::new(),
            team: Team::new(rayon::current_num_threads()),
            split: None,
            summation: Summation::ByBlock,
            wall_extent: crate::domain::WallExtent::Plane,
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
        self.forget_wall_loads();
        &mut self.grains
    }

    /// The box.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// Replaces the box (for example to change walls), after validation. Marks the
    /// neighbor list and forces stale. Wall histories are kept for walls on the same
    /// side.
    pub fn set_domain(&mut self, domain: Domain) -> Result<(), CoreError> {
        domain.validate()?;
        self.detach_all();
        self.forget_wall_loads();
        // keep wall histories by side
        let old_sides: Vec<WallSide> = self.domain.walls.iter().map(|w| w.side).collect();
        let new_index = |side: WallSide| domain.walls.iter().position(|w| w.side == side);
        self.wall_detached = self
            .wall_detached
            .iter()
            .filter_map(|&(g, w, h)| new_index(old_sides[w as usize]).map(|k| (g, k as u8, h)))
            .collect();
        self.wall_detached.sort_unstable_by_key(|&(g, w, _)| (g, w));
        self.domain = domain;
        for p in self.grains.position.iter_mut() {
            self.domain.wrap(p);
        }
        self.rebuild_lists()?;
        self.forces_current = false;
        Ok(())
    }

    /// Sets the velocity of the wall on one side (no effect on geometry).
    pub fn set_wall_velocity(&mut self, side: WallSide, velocity: Vec3) {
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
        if settings.inner_skin != self.settings.inner_skin {
            self.inner.travel = f64::INFINITY;
        }
        self.settings = settings;
        Ok(())
    }

    /// Sets the ordering used for re-ordering grains every `reorder_every` rebuilds
    /// ([`ReorderSchedule`]).
    pub fn set_spatial_order(&mut self, order: Option<Box<dyn SpatialOrder>>) {
        self.spatial_order = order;
    }

    /// Keeps (on, the default) or stops keeping the total force of every pair at each
    /// evaluation. Off, only pairs across force blocks keep theirs (in the slots the
    /// gather reads), which saves 24 bytes per candidate pair, and
    /// [`contacts`](Self::contacts) evaluates the contact forces again from the state
    /// when asked (exact to round-off after a step; see there).
    pub fn set_keep_pair_forces(&mut self, on: bool) {
        if on == self.keep_pair_forces {
            return;
        }
        self.keep_pair_forces = on;
        if on {
            self.pair_force.resize(self.interior_pairs(), ZERO);
            self.refresh_pair_forces();
        } else {
            self.pair_force = Vec::new();
        }
    }

    /// Keeps (or stops keeping) the full [`PairForce`] of every candidate pair at each
    /// force evaluation, for [`pair_forces`](Self::pair_forces). Off by default: it
    /// costs memory and bandwidth.
    pub fn set_record_details(&mut self, on: bool) {
        if on == self.record_details {
            return;
        }
        self.record_details = on;
        if !on {
            self.details = Vec::new();
        } else {
            self.details.resize(self.pairs.len(), PairForce::ZERO);
            self.refresh_pair_forces();
        }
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

    /// Seconds spent per phase so far.
    pub fn phase_times(&self) -> PhaseTimes {
        self.times
    }

    /// Resets the phase timers.
    pub fn reset_phase_times(&mut self) {
        self.times = PhaseTimes::default();
    }

    /// The current candidate pair list (oriented: `id[p[0]] < id[p[1]]`).
    pub fn pair_list(&self) -> &PairList {
        &self.pairs
    }

    /// Candidate pairs whose grains lie in different force blocks
    /// ([`force_block`](Self::force_block) consecutive grains: their forces are
    /// gathered per grain after the pair pass; the others are summed by the task owning
    /// their block).
    pub fn boundary_pairs(&self) -> usize {
        self.pairs.len() - self.interior_pairs()
    }

    /// Grains per force block of the current lists ([`force_block_size`] of the grain
    /// count and `force_block_grains` at the last rebuild).
    pub fn force_block(&self) -> usize {
        self.block_size
    }

    /// Pairs inside one force block: they come first in the pair list.
    fn interior_pairs(&self) -> usize {
        self.block_offsets.last().map_or(0, |&b| b as usize)
    }

    /// The current wall candidates (grains within `R + skin` of a wall).
    pub fn wall_candidates(&self) -> &[WallCandidate] {
        &self.wall_candidates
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
            self.rebuild_now()?;
        } else {
            self.refresh_ghosts();
        }
        self.compute_forces(false, false, false);
        self.measure_wall_loads();
        self.forces_current = true;
        self.kicked = false;
        self.check_blow_up_everywhere()
    }

    /// One step of the integrator. Fails with [`CoreError::BlowUp`] (the state is then
    /// not usable) when a value turns non-finite or an overlap exceeds the guard.
    pub fn step(&mut self) -> Result<(), CoreError> {
        self.run_steps(1, &mut NoHook)
    }

    /// One step; `drifted`: the first half already taken (by the last step's gather,
    /// with what it measured). With `more` steps to come and no re-ordering due after
    /// this step, this step's gather also takes the next step's first half and returns what
    /// it measured (unless the overlap guard trips).
    fn advance(
        &mut self,
        drifted: Option<DriftMeasures>,
        more: bool,
    ) -> Result<Option<DriftMeasures>, CoreError> {
        if drifted.is_none() && !self.forces_current {
            self.setup()?;
        }
        let t0 = Instant::now();
        let dt = self.settings.time_step;
        let SkinCheck {
            skin_left,
            limit,
            slack,
            measure,
        } = self.skin_check();
        let driven = self.walls_driven();
        let mut drifted = match drifted {
            Some(d) => d,
            None => {
                let d = self.first_half(measure);
                if driven {
                    self.kick_walls();
                    self.drift_walls(self.time);
                }
                d
            }
        };
        if self.split.is_some() {
            // the ghosts where their owners drifted them, and the skin check's measures
            // over every rank, so that all rebuild at this step or none does
            self.refresh_ghosts();
            let mut measures = [
                drifted.fastest_sq,
                drifted.moved_sq,
                f64::from(u8::from(self.needs_rebuild)),
            ];
            self.max_over_ranks(&mut measures);
            drifted.fastest_sq = measures[0];
            drifted.moved_sq = measures[1];
            self.needs_rebuild = measures[2] > 0.0;
        }
        let t1 = Instant::now();
        self.times.integration += (t1 - t0).as_secs_f64();
        // no grain moved farther than the fastest one's drift (plus the round-off of a
        // position update and a wrap)
        self.last_speed = drifted.fastest_sq.sqrt();
        let drift = self.last_speed * dt + slack;
        self.inner.travel += drift;
        self.travel += drift;
        let moved_too_far = if self.travel < limit {
            false
        } else if drifted.measured {
            drifted.moved_sq > limit * limit
        } else {
            let mut moved = [self.largest_displacement_sq()];
            self.max_over_ranks(&mut moved);
            moved[0] > limit * limit
        };
        // a wall candidate is within the skin of its wall at a rebuild: half of it
        // for the grain's travel, half for the wall's
        let wall_moved_too_far = driven && self.wall_travel() > limit;
        if self.needs_rebuild || skin_left <= 0.0 || moved_too_far || wall_moved_too_far {
            self.rebuild_now()?;
        }
        self.times.neighbor += t1.elapsed().as_secs_f64();
        // the energy tally reads this step's forces at the full-step velocities, which a
        // fused gather would already have kicked on
        let fuse = more && !self.reorder_due_after_step() && self.energy.is_none();
        let next = self.compute_forces(true, true, fuse);
        if driven {
            self.measure_wall_loads();
            self.kick_walls();
            if next.is_some() {
                // the next step's first half, as the grains' was fused into the gather
                self.kick_walls();
                self.drift_walls(self.time + dt);
            }
        }
        self.kicked = true;
        self.step += 1;
        self.time += self.settings.time_step;
        self.tally_step();
        self.check_blow_up_everywhere()?;
        Ok(next)
    }

    /// `n` steps (the same state, bit for bit, as `n` calls of [`step`](Self::step);
    /// faster, since each step's gather also takes the next step's first half, one
    /// pass over the grains instead of two).
    pub fn run(&mut self, n: u64) -> Result<(), CoreError> {
        self.run_steps(n, &mut NoHook)
    }

    /// `n` steps as [`run`](Self::run), with `hook` called before and after each
    /// (see [`StepHook`]): the same as `n` times the hook's
    /// [`before_step`](StepHook::before_step), a [`step`](Self::step) and its
    /// [`after_step`](StepHook::after_step). With [`NoHook`] this is `run`, fused.
    pub fn run_with<H: StepHook>(&mut self, n: u64, hook: &mut H) -> Result<(), CoreError> {
        self.run_steps(n, hook)
    }

    /// The loop of [`run_with`](Self::run_with). A step that is not fused
    /// with the next (the last, one before a re-ordering, every step of a hook that
    /// acts) ends with the hook's `after_step` and a re-ordering when due.
    fn run_steps<H: StepHook>(&mut self, n: u64, hook: &mut H) -> Result<(), CoreError> {
        let mut drifted = None;
        for done in 1..=n {
            if H::ACTS {
                hook.before_step(&mut self.step_context())?;
            }
            let more = done < n && !H::ACTS;
            drifted = self.advance(drifted, more)?;
            if drifted.is_none() {
                if H::ACTS {
                    hook.after_step(&mut self.step_context())?;
                }
                if self.reorder_due_after_step() {
                    self.reorder_along_spatial_order()?;
                }
            }
        }
        Ok(())
    }

    /// What a hook may read and change between steps.
    fn step_context(&mut self) -> StepContext<'_> {
        let g = &mut self.grains;
        StepContext {
            step: self.step,
            time: self.time,
            id: &g.id,
            position: &g.position,
            velocity: &mut g.velocity,
            spin: &mut g.spin,
            force: &g.force,
            torque: &g.torque,
            mass: &g.mass,
            inverse_inertia: &g.inverse_inertia,
            time_step: &mut self.settings.time_step,
        }
    }

    /// In which order each grain sums the forces of its pairs.
    pub fn summation(&self) -> Summation {
        self.summation
    }

    /// Sets the order of each grain's sum over its pairs from the next rebuild on
    /// (one is requested; the forces of the current state stay as they are). A run
    /// split over ranks sums by partner, always.
    pub fn set_summation(&mut self, summation: Summation) {
        if self.split.is_none() && summation != self.summation {
            self.summation = summation;
            self.needs_rebuild = true;
        }
    }

    /// How far the walls extend beyond their planes.
    pub fn wall_extent(&self) -> crate::domain::WallExtent {
        self.wall_extent
    }

    /// Sets how far the walls extend beyond their planes, from the next force
    /// evaluation on (the forces of the current state stay as they are).
    pub fn set_wall_extent(&mut self, extent: crate::domain::WallExtent) {
        self.wall_extent = extent;
    }

    /// The time step (the engine's one: [`EngineSettings::time_step`]).
    pub fn time_step(&self) -> f64 {
        self.settings.time_step
    }

    /// Changes the time step from the next step on (validated), without touching the
    /// other settings.
    pub fn set_time_step(&mut self, dt: f64) -> Result<(), CoreError> {
        check_time_step(dt)?;
        self.settings.time_step = dt;
        Ok(())
    }

    /// The integrator.
    pub fn integrator(&self) -> &I {
        &self.integrator
    }

    /// Makes the team as large as the rayon pool the simulation is used in now (the
    /// thread count is set by the caller's pool, e.g. `dem --threads`).
    fn ensure_team(&mut self) {
        let threads = rayon::current_num_threads();
        if self.team.threads() != threads {
            self.team = Team::new(threads);
        }
    }

    /// Scales the box about its lower corner by `scale` per axis and remaps every
    /// position affinely (as LAMMPS `fix deform … remap x`); walls move with the z
    /// bounds. Velocities are not changed. The neighbor list is kept while the affine
    /// change of pair distances stays within the skin (a change along z rebuilds).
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
        // gaps changed by the remap: the inner list is noted again, and displacements
        // from the (remapped) reference positions are measured until the next rebuild
        self.inner.travel = f64::INFINITY;
        self.travel = f64::INFINITY;
        if scale.z != 1.0 {
            self.needs_rebuild = true;
        }
        Ok(())
    }

    /// The largest magnitude of a coordinate in the box (the scale of the round-off
    /// of a position).
    fn coordinate_scale(&self) -> f64 {
        let (lo, hi) = (self.domain.lo, self.domain.hi);
        (0..3).fold(0.0, |m: f64, k| m.max(lo[k].abs()).max(hi[k].abs()))
    }
}
