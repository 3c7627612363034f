//! The integrator's first half as a pass over the grains, and the skin check's
//! measures of the drift.

use crate::domain::Domain;
use crate::grains::Grains;
use crate::integrator::{GrainLoad, Integrator, StepSize};
use crate::law::{PairLaw, WallLaw};
use crate::neighbor::NeighborFinder;
use crate::sim::force::pass::take_front;
use crate::sim::{GRAIN_CHUNK, Simulation, team_members};
use crate::team::part_len;
use crate::vector::Vec3;

/// The first half of a step as one pass over the grains, with what the pass needs
/// besides the grains: the integrator's kernel, the step size, the box (to wrap the
/// positions) and the reference positions of the skin check.
pub(crate) struct FirstHalfPass<'a, I> {
    pub(crate) integrator: &'a I,
    pub(crate) step: StepSize,
    pub(crate) domain: &'a Domain,
    /// Every grain's position at the last rebuild (none before the first, or when
    /// the grains changed since).
    pub(crate) reference: Option<&'a [Vec3]>,
}

impl<I> Clone for FirstHalfPass<'_, I> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<I> Copy for FirstHalfPass<'_, I> {}

/// The reference positions when there is one for each of `grains` grains.
pub(crate) fn references(reference: &[Vec3], grains: usize) -> Option<&[Vec3]> {
    (reference.len() == grains).then_some(reference)
}

impl<I: Integrator> FirstHalfPass<'_, I> {
    /// The integrator's first half of one grain with its load, the position wrapped
    /// into the box; returns the grain's squared speed.
    #[inline(always)]
    pub(crate) fn grain(&self, x: &mut Vec3, v: &mut Vec3, w: &mut Vec3, load: GrainLoad) -> f64 {
        // (on copies in registers: the compiler would otherwise load the stored
        // velocity back for its norm, a load that straddles two stores)
        let (mut position, velocity, spin) =
            self.integrator.first_half(self.step, *x, *v, *w, load);
        *v = velocity;
        *w = spin;
        self.domain.wrap(&mut position);
        *x = position;
        velocity.norm_squared()
    }

    /// Squared displacement of grain `i` at `x` from its reference position (infinity
    /// without references).
    #[inline(always)]
    pub(crate) fn displacement_sq(&self, x: &Vec3, i: usize) -> f64 {
        match self.reference {
            Some(r) => self.domain.minimum_image(*x - r[i]).norm_squared(),
            None => f64::INFINITY,
        }
    }

    /// The first half of a chunk of grains, the first at index `lo` (`loads`: their
    /// forces and torques, and every grain's masses and inverse inertias), measuring
    /// their displacements when `measure`; the chunk's part of a [`DriftMeasures`].
    #[inline(always)]
    pub(crate) fn chunk(
        self,
        lo: usize,
        (position, velocity, spin): (&mut [Vec3], &mut [Vec3], &mut [Vec3]),
        (force, torque, mass, inverse_inertia): (&[Vec3], &[Vec3], &[f64], &[f64]),
        measure: bool,
    ) -> DriftMeasures {
        let mut moved_sq: f64 = 0.0;
        let mut fastest_sq = Largest::default();
        let grains = position.iter_mut().zip(velocity).zip(spin);
        for (k, ((x, v), w)) in grains.enumerate() {
            let i = lo + k;
            let load = GrainLoad {
                force: force[k],
                torque: torque[k],
                mass: mass[i],
                inverse_inertia: inverse_inertia[i],
            };
            fastest_sq.add(self.grain(x, v, w, load));
            // (the same for every grain of the pass: a branch always predicted)
            if measure {
                moved_sq = moved_sq.max(self.displacement_sq(x, i));
            }
        }
        DriftMeasures {
            moved_sq,
            fastest_sq: fastest_sq.get(),
            measured: measure,
        }
    }
}

/// What a pass of first half kicks and drifts measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DriftMeasures {
    /// The largest squared displacement from the reference positions (0 when not
    /// `measured`).
    pub(crate) moved_sq: f64,
    /// The largest squared speed after the kick (NaN when some velocity is not
    /// finite).
    pub(crate) fastest_sq: f64,
    /// Whether the displacements were measured.
    pub(crate) measured: bool,
}

impl DriftMeasures {
    /// Nothing drifted yet (the identity of [`combine`](Self::combine)).
    pub(crate) fn none(measured: bool) -> Self {
        Self {
            moved_sq: 0.0,
            fastest_sq: 0.0,
            measured,
        }
    }

    /// Two parts of one pass together (exactly associative and commutative).
    pub(crate) fn combine(self, other: Self) -> Self {
        Self {
            moved_sq: self.moved_sq.max(other.moved_sq),
            fastest_sq: nan_max(self.fastest_sq, other.fastest_sq),
            measured: self.measured,
        }
    }
}

/// The largest of a stretch of values, NaN when one is NaN ([`nan_max`] folded): a
/// running maximum (one `max` instruction per value, the loop's only chain through a
/// float) beside a flag.
#[derive(Default, Clone, Copy)]
pub(crate) struct Largest {
    pub(crate) max: f64,
    pub(crate) nan: bool,
}

impl Largest {
    #[inline(always)]
    pub(crate) fn add(&mut self, x: f64) {
        self.max = if x > self.max { x } else { self.max };
        self.nan |= x.is_nan();
    }

    pub(crate) fn get(self) -> f64 {
        if self.nan { f64::NAN } else { self.max }
    }
}

/// The larger of two values, NaN when either is (exactly associative and commutative).
#[inline(always)]
pub(crate) fn nan_max(a: f64, b: f64) -> f64 {
    if a > b || a.is_nan() { a } else { b }
}

/// What the skin check of a step needs (see [`Simulation::skin_check`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct SkinCheck {
    /// The skin less what affine deformations took of it since the last rebuild.
    pub(crate) skin_left: f64,
    /// The largest displacement allowed since the last rebuild, half the skin left.
    pub(crate) limit: f64,
    /// Round-off of a position update and a wrap.
    pub(crate) slack: f64,
    /// Whether the drift measures every grain's displacement.
    pub(crate) measure: bool,
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> Simulation<P, W, N, I> {
    /// The skin check of the next step: the skin left, the largest displacement
    /// allowed, the round-off slack of a drift, and whether the drift must measure
    /// every grain's displacement. The check needs the displacements only once the
    /// bound on them, the fastest grain's drifts summed, could reach the limit (this
    /// step's drift is taken as at most twice the last one's; when it is not, a
    /// separate pass measures them), or when there are no reference positions to
    /// measure from (every displacement is then infinite).
    pub(crate) fn skin_check(&self) -> SkinCheck {
        let dt = self.settings.time_step;
        let skin_left =
            self.settings.skin - self.holding_gap - self.affine_strain * self.max_search_distance;
        let limit = 0.5 * skin_left;
        let slack = 8.0 * f64::EPSILON * self.coordinate_scale();
        let predicted = self.travel + 2.0 * self.last_speed * dt + slack;
        let unreferenced = self.reference_positions.len() != self.grains.len();
        SkinCheck {
            skin_left,
            limit,
            slack,
            measure: predicted >= limit || predicted.is_nan() || unreferenced,
        }
    }

    /// The integrator's first half in a pass of its own, measuring displacements for
    /// the skin check when `measure`.
    pub(crate) fn first_half(&mut self, measure: bool) -> DriftMeasures {
        self.ensure_team();
        let step = StepSize::new(self.settings.time_step);
        let domain = &self.domain;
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
        let (force, torque, mass, inverse_inertia) = (&*force, &*torque, &*mass, &*inverse_inertia);
        let pass = FirstHalfPass {
            integrator: &self.integrator,
            step,
            domain,
            reference: references(&self.reference_positions, position.len()),
        };
        // (a split run's ghosts take their owners' state instead)
        let n = self.split.as_ref().map_or(position.len(), |s| s.owned);
        let c = GRAIN_CHUNK;
        let items = n.div_ceil(c);
        let members = team_members(n);
        let (mut position, mut velocity, mut spin) =
            (&mut position[..n], &mut velocity[..n], &mut spin[..n]);
        let mut first = 0;
        let split_off = |part: usize, parts: usize| {
            let count = part_len(items, part, parts);
            let grains = count * c;
            let x = take_front(&mut position, grains);
            let v = take_front(&mut velocity, grains);
            let w = take_front(&mut spin, grains);
            let base = first;
            first += count;
            x.chunks_mut(c)
                .zip(v.chunks_mut(c))
                .zip(w.chunks_mut(c))
                .enumerate()
                .map(move |(k, item)| (base + k, item))
        };
        self.team.fold_parts(
            members,
            split_off,
            DriftMeasures::none(measure),
            |(b, ((position, velocity), spin))| {
                let (lo, hi) = (b * c, b * c + position.len());
                let loads = (
                    &force[lo..hi],
                    &torque[lo..hi],
                    &mass[..],
                    &inverse_inertia[..],
                );
                pass.chunk(lo, (position, velocity, spin), loads, measure)
            },
            DriftMeasures::combine,
        )
    }
}
