//! Energy bookkeeping: the work each kind of force does on the grains, tallied every
//! step, beside the kinetic and stored energies read from the state.
//!
//! A step's work is `P δt` with the power `P = Σ F·v + τ·ω` of the step's forces at
//! the step's full velocities (`v_n = v_{n−½} + (δt/2) F_n/m`). Velocity Verlet's kinetic
//! energy then changes by exactly the trapezoid sum of these works (the first and the
//! last evaluation with weight ½) plus `δt²/8m (|F_end|² − |F_start|²)`, a term that does
//! not grow with the run: the balance residual stays at the integrator's O(δt²).
//!
//! Powers by kind (`F` on grain `i`, `τ_i`, `τ_j` its pair's torques):
//! - normal: `F_n·(v_i − v_j)`; tangential: `F_t·(v_i − v_j) + τ_i·ω_i + τ_j·ω_j`; wall
//!   contacts likewise with `v_i − v_w` (the wall's frame);
//! - of these, the dashpots' parts, with the damping forces the laws report
//!   ([`PairLaw::damping_forces`], [`WallLaw::damping_forces`]) for the geometry they
//!   saw (the half-step velocities), and the part at contacts that slid;
//! - the walls' own work (their motion, e.g. the shearing top wall) `F·v_w`;
//! - global damping: `−γ v_{n−½}·v_n` per grain.
//!
//! Sums are kept in fixed point ([`ExactSum`]), so that they are the same whatever the
//! order of their terms: across thread counts, re-orderings and resumes, bit for bit.

use crate::integrator::{Integrator, StepSize};
use crate::law::{PairLaw, StoredEnergy, WallLaw};
use crate::neighbor::NeighborFinder;
use crate::sim::force::pass::{PAIR_CHUNK, WALL_CHUNK};
use crate::sim::state::{pair_geometry, wall_geometry};
use crate::sim::{GRAIN_CHUNK, Simulation, team_members};
use crate::team::part_len;
use crate::vector::{Vec3, ZERO};
use serde::{Deserialize, Serialize};

/// Units of an [`ExactSum`]: `2^-60` (about 8.7e-19); its range is about ±1.5e20.
const FIXED_UNITS: f64 = (1u64 << 60) as f64;

/// A sum of `f64` terms kept as an integer count of `2^-60`, so that adding is
/// associative: the sum does not depend on the order of its terms. Each term is
/// rounded to the nearest unit (an error below 4.4e-19 per term).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExactSum(i128);

impl ExactSum {
    /// Adds `x` (saturating at the range's ends; a NaN adds nothing, the blow-up guard
    /// reports it).
    #[inline]
    pub fn add(&mut self, x: f64) {
        self.0 = self.0.saturating_add((x * FIXED_UNITS).round() as i128);
    }

    /// The sum of two sums.
    #[inline]
    pub fn plus(self, other: Self) -> Self {
        Self(self.0.saturating_add(other.0))
    }

    /// The difference of two sums.
    #[inline]
    pub fn minus(self, other: Self) -> Self {
        Self(self.0.saturating_sub(other.0))
    }

    /// The sum as a float.
    #[inline]
    pub fn value(self) -> f64 {
        self.0 as f64 / FIXED_UNITS
    }
}

/// One value per kind of force doing work on the grains (a power, a work, or their
/// fixed-point sums). The damping parts are those the laws report
/// ([`PairLaw::damping_forces`]); they are also part of the totals.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WorkTerms<T> {
    /// Normal forces of grain pairs and of wall contacts (the latter in the wall's
    /// frame).
    pub normal: T,
    /// Their dashpots' part.
    pub normal_damping: T,
    /// Tangential forces and their torques, of grain pairs and wall contacts.
    pub tangential: T,
    /// Their dashpots' part.
    pub tangential_damping: T,
    /// The part of [`tangential`](Self::tangential) at contacts that slid in their
    /// step.
    pub sliding: T,
    /// The walls' motion: `F·v_w` of every wall contact force.
    pub wall_drive: T,
    /// Global damping, `−γ v`.
    pub global_damping: T,
}

impl WorkTerms<ExactSum> {
    fn zip(self, other: Self, f: impl Fn(ExactSum, ExactSum) -> ExactSum) -> Self {
        Self {
            normal: f(self.normal, other.normal),
            normal_damping: f(self.normal_damping, other.normal_damping),
            tangential: f(self.tangential, other.tangential),
            tangential_damping: f(self.tangential_damping, other.tangential_damping),
            sliding: f(self.sliding, other.sliding),
            wall_drive: f(self.wall_drive, other.wall_drive),
            global_damping: f(self.global_damping, other.global_damping),
        }
    }

    /// Each sum as a float, scaled by `factor`.
    fn values(self, factor: f64) -> WorkTerms<f64> {
        WorkTerms {
            normal: self.normal.value() * factor,
            normal_damping: self.normal_damping.value() * factor,
            tangential: self.tangential.value() * factor,
            tangential_damping: self.tangential_damping.value() * factor,
            sliding: self.sliding.value() * factor,
            wall_drive: self.wall_drive.value() * factor,
            global_damping: self.global_damping.value() * factor,
        }
    }
}

impl WorkTerms<f64> {
    /// The work of every force (the damping and sliding parts are inside the totals).
    pub fn total(&self) -> f64 {
        self.normal + self.tangential + self.wall_drive + self.global_damping
    }
}

/// The energies read from a state: kinetic (translational, rotational) and stored in
/// the contacts (`None` when a law does not say).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EnergyLevels {
    /// `Σ ½ m v²`.
    pub kinetic_translational: f64,
    /// `Σ ½ I ω²`.
    pub kinetic_rotational: f64,
    /// Elastic energy of every pair and wall contact.
    pub stored: Option<StoredEnergy>,
}

impl EnergyLevels {
    /// Kinetic plus stored energy (the stored part counted as 0 when unknown).
    pub fn total(&self) -> f64 {
        self.kinetic_translational
            + self.kinetic_rotational
            + self.stored.map_or(0.0, |s| s.total())
    }
}

/// The engine's running energy tally, kept while on ([`Simulation::start_energy_tally`])
/// and saved in checkpoints.
///
/// A step's work is `P δt`, with the power `P = Σ F·v + τ·ω` of the step's forces at the
/// step's full velocities; summed by the trapezoid rule, that is exactly velocity
/// Verlet's change of the kinetic energy, up to a boundary term `δt²/8m (|F_end|² −
/// |F_start|²)` that does not grow with the run. The works are kept by kind
/// ([`WorkTerms`]): normal and tangential contact forces (pairs; walls in the wall's
/// frame), their dashpots' parts (the forces the laws report with
/// [`PairLaw::damping_forces`] and [`WallLaw::damping_forces`], at the geometry they saw),
/// the part at sliding contacts, the walls' motion `F·v_w`, and global damping. Sums are
/// fixed point ([`ExactSum`]): the same bits on any thread count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnergyTally {
    /// `Σ P δt` over the evaluations since the start, the start's included.
    sum: WorkTerms<ExactSum>,
    /// `P δt` of the first evaluation (weight ½ in the trapezoid).
    first: WorkTerms<ExactSum>,
    /// `P δt` of the last evaluation (weight ½ in the trapezoid).
    last: WorkTerms<ExactSum>,
    /// The energies at the start.
    initial: EnergyLevels,
    /// Steps tallied.
    steps: u64,
}

impl EnergyTally {
    /// The work done by each kind of force since the start (trapezoid rule).
    pub fn work(&self) -> WorkTerms<f64> {
        let ends = self.first.zip(self.last, ExactSum::plus);
        // Σ − ½(first + last), formed in fixed point and halved once
        let twice = self
            .sum
            .zip(self.sum, ExactSum::plus)
            .zip(ends, ExactSum::minus);
        twice.values(0.5)
    }

    /// The energies when the tally started.
    pub fn initial(&self) -> EnergyLevels {
        self.initial
    }

    /// Steps tallied since the start.
    pub fn steps(&self) -> u64 {
        self.steps
    }
}

/// The energy balance at one step: the levels now and at the start, and the works done
/// since, from which the dissipation by mechanism and the residual follow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyBook {
    /// The energies now.
    pub now: EnergyLevels,
    /// The energies at the tally's start.
    pub initial: EnergyLevels,
    /// The work of each kind of force since the start.
    pub work: WorkTerms<f64>,
}

/// Energy dissipated since the tally's start, by mechanism (positive when taken out of
/// the grains).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dissipation {
    /// By the normal dashpots: `−W_nd`.
    pub normal_damping: f64,
    /// By the normal springs: `−(W_n − W_nd) − ΔE_n`, zero up to the integrator's
    /// O(δt²) for a conservative spring (Hooke, Hertz).
    pub normal_spring: f64,
    /// By the tangential dashpots of sticking contacts: `−W_td` (a law reports no
    /// dashpot force at a contact that slides: its force is the Coulomb cap).
    pub tangential_damping: f64,
    /// By friction: `−(W_t − W_td) − ΔE_t`, the work of sliding contacts and what the
    /// tangential springs do not give back (springs rescaled at the cap, erased when
    /// their contacts break; a Mindlin spring's stiffness changing with the overlap).
    pub friction: f64,
    /// By the global damping: `−W_damping`.
    pub global_damping: f64,
}

impl Dissipation {
    /// All mechanisms summed.
    pub fn total(&self) -> f64 {
        self.normal_damping
            + self.normal_spring
            + self.tangential_damping
            + self.friction
            + self.global_damping
    }
}

impl EnergyBook {
    /// The dissipation by mechanism, when the laws say what they store.
    pub fn dissipation(&self) -> Option<Dissipation> {
        let (now, start) = (self.now.stored?, self.initial.stored?);
        let w = &self.work;
        Some(Dissipation {
            normal_damping: -w.normal_damping,
            normal_spring: -(w.normal - w.normal_damping) - (now.normal - start.normal),
            tangential_damping: -w.tangential_damping,
            friction: -(w.tangential - w.tangential_damping) - (now.tangential - start.tangential),
            global_damping: -w.global_damping,
        })
    }

    /// The balance residual: the kinetic energy's change less the work of every force,
    /// `ΔK − ΣW` (the integrator's error; hooks that change velocities between steps,
    /// such as FIRE or a thermostat, show here too).
    pub fn residual(&self) -> f64 {
        let kinetic = |l: &EnergyLevels| l.kinetic_translational + l.kinetic_rotational;
        kinetic(&self.now) - kinetic(&self.initial) - self.work.total()
    }
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> Simulation<P, W, N, I> {
    /// Starts (or starts again) the energy tally from the current state: from now on
    /// every step tallies the work of each kind of force. Per-pair force details are
    /// recorded while it is on ([`set_record_details`](Self::set_record_details)), and
    /// a step's gather is no longer fused with the next step's first half, so stepping
    /// is slower.
    pub fn start_energy_tally(&mut self) -> Result<(), crate::CoreError> {
        self.set_record_details(true);
        if !self.forces_current {
            self.setup()?;
        }
        let initial = self.energy_levels();
        let power = self.work_over_ranks();
        self.energy = Some(Box::new(EnergyTally {
            sum: power,
            first: power,
            last: power,
            initial,
            steps: 0,
        }));
        Ok(())
    }

    /// Stops the energy tally (the per-pair details stay recorded until
    /// [`set_record_details`](Self::set_record_details)`(false)`).
    pub fn stop_energy_tally(&mut self) {
        self.energy = None;
    }

    /// The energy tally, when on.
    pub fn energy_tally(&self) -> Option<&EnergyTally> {
        self.energy.as_deref()
    }

    /// Restores a tally saved with the state just restored (a checkpoint), so that it
    /// continues as if never interrupted.
    pub fn restore_energy_tally(&mut self, tally: Option<EnergyTally>) {
        if tally.is_some() {
            self.set_record_details(true);
        }
        self.energy = tally.map(Box::new);
    }

    /// The energy balance now, when the tally is on (collective when split: every rank
    /// calls it, and every rank gets the whole system's).
    pub fn energy_book(&mut self) -> Option<EnergyBook> {
        let (initial, work) = {
            let tally = self.energy.as_ref()?;
            (tally.initial, tally.work())
        };
        Some(EnergyBook {
            now: self.energy_levels(),
            initial,
            work,
        })
    }

    /// The step's work by kind over the whole system: split over ranks, each rank's
    /// terms (ghosts at their owners' full-step and half-step velocities) summed over
    /// the ranks in fixed point, so the same bits on any rank count (collective).
    fn work_over_ranks(&mut self) -> WorkTerms<ExactSum> {
        if self.split.is_none() {
            return self.step_work(None);
        }
        self.refresh_ghosts();
        let ghosts = self.ghost_half_step();
        let w = self.step_work(ghosts.as_deref());
        let mut sums = w.to_array();
        self.sum_exact_over_ranks(&mut sums);
        WorkTerms::from_array(sums)
    }

    /// Fixed-point sums replaced by their sums over the ranks: integers, so exact and
    /// in any order (collective; nothing when not split).
    fn sum_exact_over_ranks(&mut self, sums: &mut [ExactSum]) {
        let Some(split) = self.split.as_mut() else {
            return;
        };
        // four 32-bit limbs of each two's-complement sum, added as integers (no limb
        // overflows for fewer than 2^32 ranks), then carried back together modulo 2^128
        let mut limbs: Vec<u64> = sums
            .iter()
            .flat_map(|s| {
                let u = s.0 as u128;
                (0..4).map(move |k| ((u >> (32 * k)) & 0xffff_ffff) as u64)
            })
            .collect();
        split.link.sum_all(&mut limbs);
        for (s, l) in sums.iter_mut().zip(limbs.chunks_exact(4)) {
            let u = l.iter().enumerate().fold(0u128, |u, (k, &x)| {
                u.wrapping_add(u128::from(x) << (32 * k))
            });
            s.0 = u as i128;
        }
    }

    /// The kinetic energies of the grains and the elastic energy of their contacts
    /// (from the state, the contact histories of the last evaluation): of the whole
    /// system, summed over the ranks when split (collective).
    pub fn energy_levels(&mut self) -> EnergyLevels {
        let g = &self.grains;
        let (mut translational, mut rotational) = (ExactSum::default(), ExactSum::default());
        for i in 0..self.owned() {
            translational.add(0.5 * g.mass[i] * g.velocity[i].norm_squared());
            let w = g.spin[i];
            // I ω² with I = 1/inverse_inertia (a grain of zero inverse inertia does not spin)
            if g.inverse_inertia[i] > 0.0 {
                rotational.add(0.5 * w.norm_squared() / g.inverse_inertia[i]);
            }
        }
        let mut kinetic = [translational, rotational];
        self.sum_exact_over_ranks(&mut kinetic);
        EnergyLevels {
            kinetic_translational: kinetic[0].value(),
            kinetic_rotational: kinetic[1].value(),
            stored: self.stored_energy(),
        }
    }

    /// The elastic energy of every touching pair and wall contact, or `None` when a
    /// law does not say (of the whole system, summed over the ranks when split;
    /// collective).
    pub fn stored_energy(&mut self) -> Option<StoredEnergy> {
        let local = self.local_stored_energy();
        let mut unknown = [f64::from(u8::from(local.is_none()))];
        self.max_over_ranks(&mut unknown);
        let [normal, tangential] = local.unwrap_or_default();
        let mut sums = [normal, tangential];
        self.sum_exact_over_ranks(&mut sums);
        (unknown[0] == 0.0).then(|| StoredEnergy {
            normal: sums[0].value(),
            tangential: sums[1].value(),
        })
    }

    /// The fixed-point stored energies (normal, tangential) of this rank's contacts: a
    /// pair on the rank owning its grain of the lower id, a wall contact on its grain's.
    fn local_stored_energy(&self) -> Option<[ExactSum; 2]> {
        let g = &self.grains;
        let owned = self.owned();
        let (mut normal, mut tangential) = (ExactSum::default(), ExactSum::default());
        let current = |i: usize| (g.velocity[i], g.spin[i]);
        for (k, pair) in self.pairs.pairs.iter().enumerate() {
            let (i, j) = (pair[0] as usize, pair[1] as usize);
            if i >= owned {
                continue;
            }
            let held = P::HOLDS_APART && self.pair_history.values[k] != P::History::default();
            let Some(geometry) =
                pair_geometry(&self.domain, g, (i, j), current(i), current(j), held)
            else {
                continue;
            };
            let e = self
                .pair_law
                .stored_energy(&geometry, &self.pair_history.values[k])?;
            normal.add(e.normal);
            tangential.add(e.tangential);
        }
        for (c, h) in self.wall_candidates.iter().zip(&self.wall_history) {
            let i = c.grain as usize;
            if i >= owned {
                continue;
            }
            let wall = &self.domain.walls[c.wall as usize];
            let held = W::HOLDS_APART && *h != W::History::default();
            let Some(geometry) = wall_geometry((wall, self.wall_extent), g, i, current(i), held)
            else {
                continue;
            };
            let e = self.wall_law.stored_energy(&geometry, h)?;
            normal.add(e.normal);
            tangential.add(e.tangential);
        }
        Some([normal, tangential])
    }

    /// Tallies the step just taken (forces of this evaluation, full-step velocities).
    #[inline]
    pub(crate) fn tally_step(&mut self) {
        if self.energy.is_some() {
            self.tally_step_on();
        }
    }

    /// [`tally_step`](Self::tally_step) while the tally is on.
    #[cold]
    #[inline(never)]
    fn tally_step_on(&mut self) {
        let power = self.work_over_ranks();
        if let Some(t) = self.energy.as_mut() {
            t.sum = t.sum.plus_terms(power);
            t.last = power;
            t.steps += 1;
        }
    }

    /// `P δt` of the current forces at the current velocities, by kind, in fixed point:
    /// the pairs, wall candidates and grains in fixed chunks handed to the team (the
    /// fixed-point sums do not depend on which member took which chunk).
    fn step_work(&self, ghost_half_step: Option<&[(Vec3, Vec3)]>) -> WorkTerms<ExactSum> {
        let dt = self.settings.time_step;
        let g = &self.grains;
        // split over ranks: a pair counted on the rank owning its grain of the lower id
        // (listed first), a wall contact and a grain on their owner's
        let owned = self.owned();
        let (velocity, spin) = (&g.velocity[..], &g.spin[..]);
        let (details, pairs) = (&self.details[..], &self.pairs.pairs[..]);
        let (candidates, wall_forces) = (&self.wall_candidates[..], &self.wall_forces[..]);
        let walls = &self.domain.walls;
        let extent = self.wall_extent;
        let damping = self.settings.global_damping;
        // the damping force −γ v_{n−½} used the half-step velocity, taken back from the
        // kicked one (exactly before a second half: a step of no length)
        let step = if self.kicked {
            StepSize::new(dt)
        } else {
            StepSize { dt, half_dt: 0.0 }
        };
        let integrator = &self.integrator;
        let radius = &g.radius[..];
        let domain = &self.domain;
        let (pair_law, wall_law) = (&self.pair_law, &self.wall_law);
        // (a ghost's half-step velocities are its owner's, taken back there)
        let half_step = |i: usize| match ghost_half_step {
            Some(ghosts) if i >= owned => ghosts[i - owned],
            _ => integrator.before_second_half(step, velocity[i], spin[i], g.load(i)),
        };
        let pair_chunks = details.len().min(pairs.len()).div_ceil(PAIR_CHUNK);
        let wall_chunks = candidates.len().min(wall_forces.len()).div_ceil(WALL_CHUNK);
        let grain_chunks = if damping != 0.0 {
            owned.div_ceil(GRAIN_CHUNK)
        } else {
            0
        };
        let items = pair_chunks + wall_chunks + grain_chunks;
        let mut first = 0;
        let split_off = |part: usize, parts: usize| {
            let lo = first;
            first += part_len(items, part, parts);
            lo..first
        };
        let chunk = |c: usize, size: usize, len: usize| c * size..((c + 1) * size).min(len);
        let work_of = |k: usize| {
            let mut w = WorkTerms::<ExactSum>::default();
            if k < pair_chunks {
                let range = chunk(k, PAIR_CHUNK, details.len().min(pairs.len()));
                for (d, pair) in details[range.clone()].iter().zip(&pairs[range]) {
                    if (d.normal == ZERO && d.tangential == ZERO) || pair[0] as usize >= owned {
                        continue;
                    }
                    let (i, j) = (pair[0] as usize, pair[1] as usize);
                    let v = velocity[i] - velocity[j];
                    let t =
                        d.tangential.dot(&v) + d.torque_i.dot(&spin[i]) + d.torque_j.dot(&spin[j]);
                    w.normal.add(d.normal.dot(&v) * dt);
                    w.tangential.add(t * dt);
                    if d.sliding {
                        w.sliding.add(t * dt);
                    }
                    // the dashpots' forces at the geometry the law saw (the
                    // half-step velocities)
                    let Some(geometry) = pair_geometry(
                        domain,
                        g,
                        (i, j),
                        half_step(i),
                        half_step(j),
                        P::HOLDS_APART,
                    ) else {
                        continue;
                    };
                    if let Some(damping) = pair_law.damping_forces(&geometry, d) {
                        w.normal_damping.add(damping.normal.dot(&v) * dt);
                        // (a dashpot on the slip: its torques are those of the
                        // tangential force, in proportion)
                        let lever = |f: Vec3| {
                            let direction = f.cross(&geometry.normal);
                            f.dot(&v)
                                + (direction * geometry.lever_i()).dot(&spin[i])
                                + (direction * geometry.lever_j()).dot(&spin[j])
                        };
                        w.tangential_damping.add(lever(damping.tangential) * dt);
                    }
                }
            } else if k < pair_chunks + wall_chunks {
                let len = candidates.len().min(wall_forces.len());
                let range = chunk(k - pair_chunks, WALL_CHUNK, len);
                for (c, f) in candidates[range.clone()].iter().zip(&wall_forces[range]) {
                    if (f.normal == ZERO && f.tangential == ZERO) || c.grain as usize >= owned {
                        continue;
                    }
                    let i = c.grain as usize;
                    let wall = &walls[c.wall as usize];
                    let v = velocity[i] - wall.velocity;
                    let t = f.tangential.dot(&v) + f.torque.dot(&spin[i]);
                    w.normal.add(f.normal.dot(&v) * dt);
                    w.tangential.add(t * dt);
                    if f.sliding {
                        w.sliding.add(t * dt);
                    }
                    w.wall_drive.add(f.total().dot(&wall.velocity) * dt);
                    let Some(geometry) =
                        wall_geometry((wall, extent), g, i, half_step(i), W::HOLDS_APART)
                    else {
                        continue;
                    };
                    if let Some(damping) = wall_law.damping_forces(&geometry, f) {
                        w.normal_damping.add(damping.normal.dot(&v) * dt);
                        // the torque of a wall contact is R_i F_t × n̂
                        let torque = damping.tangential.cross(&geometry.normal) * radius[i];
                        w.tangential_damping
                            .add((damping.tangential.dot(&v) + torque.dot(&spin[i])) * dt);
                    }
                }
            } else {
                let range = chunk(k - pair_chunks - wall_chunks, GRAIN_CHUNK, owned);
                for i in range {
                    let half: Vec3 = half_step(i).0;
                    w.global_damping.add(-damping * half.dot(&velocity[i]) * dt);
                }
            }
            w
        };
        self.team.fold_parts(
            team_members(g.len()),
            split_off,
            WorkTerms::default(),
            work_of,
            WorkTerms::plus_terms,
        )
    }
}

impl WorkTerms<ExactSum> {
    /// The terms in their declared order.
    fn to_array(self) -> [ExactSum; 7] {
        [
            self.normal,
            self.normal_damping,
            self.tangential,
            self.tangential_damping,
            self.sliding,
            self.wall_drive,
            self.global_damping,
        ]
    }

    /// The terms from [`to_array`](Self::to_array)'s order.
    fn from_array(a: [ExactSum; 7]) -> Self {
        Self {
            normal: a[0],
            normal_damping: a[1],
            tangential: a[2],
            tangential_damping: a[3],
            sliding: a[4],
            wall_drive: a[5],
            global_damping: a[6],
        }
    }

    /// Term-by-term sum.
    fn plus_terms(self, other: Self) -> Self {
        self.zip(other, ExactSum::plus)
    }
}
