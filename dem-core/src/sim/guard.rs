//! The blow-up guard: non-finite values and overlaps beyond the limit.

use crate::error::{BlowUpCause, CoreError};
use crate::integrator::Integrator;
use crate::law::{PairLaw, WallLaw};
use crate::neighbor::NeighborFinder;
use crate::sim::Simulation;
use crate::vector::Vec3;

/// No touching pair (the neutral element of [`max_ratio`]).
pub(crate) const NO_CONTACT: (f64, usize) = (f64::NEG_INFINITY, usize::MAX);

/// Larger overlap ratio; ties go to the lower pair index (deterministic reduction).
pub(crate) fn max_ratio(a: (f64, usize), b: (f64, usize)) -> (f64, usize) {
    if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
        b
    } else {
        a
    }
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> Simulation<P, W, N, I> {
    /// The largest overlap relative to the reduced radius at the last evaluation, with
    /// the ids of its grains (`None` when nothing touches).
    pub fn worst_overlap(&self) -> Option<(f64, u64, u64)> {
        let (ratio, k) = self.worst_overlap;
        let pair = self.pairs.pairs.get(k)?;
        ratio.is_finite().then(|| {
            (
                ratio,
                self.grains.id[pair[0] as usize],
                self.grains.id[pair[1] as usize],
            )
        })
    }

    /// Fails with [`CoreError::BlowUp`] if the last evaluation found a non-finite
    /// value, a grain beyond a wall plane or an overlap beyond `max_overlap_ratio` R*.
    pub(crate) fn check_blow_up(&self) -> Result<(), CoreError> {
        let hint = "usual causes: a time step too large for the contact stiffness (see the stability bound of engine.time_step), a stiffness or strain rate out of range, or overlapping grains in the initial state";
        if self.first_non_finite != usize::MAX {
            // name first the grains whose own state went bad (position, velocity or
            // spin), then those that only received a bad force
            let g = &self.grains;
            let finite = |x: &Vec3| x.iter().all(|c| c.is_finite());
            let own: Vec<usize> = (0..g.len())
                .filter(|&i| {
                    !(finite(&g.position[i]) && finite(&g.velocity[i]) && finite(&g.spin[i]))
                })
                .collect();
            // (`own` is in increasing order: a grain in both is named once)
            let all: Vec<usize> = (0..g.len())
                .filter(|&i| !(finite(&g.force[i]) && finite(&g.torque[i])))
                .filter(|i| own.binary_search(i).is_err())
                .collect();
            let i = own
                .first()
                .or(all.first())
                .copied()
                .unwrap_or(self.first_non_finite);
            let mut ids: Vec<u64> = own.iter().chain(all.iter()).map(|&k| g.id[k]).collect();
            let count = ids.len();
            ids.truncate(16);
            return Err(CoreError::BlowUp {
                step: self.step,
                cause: BlowUpCause::NonFinite,
                what: format!(
                    "{count} grains have non-finite values; grain {} has position {:?}, velocity {:?}, spin {:?}, force {:?}",
                    g.id[i],
                    g.position[i].as_slice(),
                    g.velocity[i].as_slice(),
                    g.spin[i].as_slice(),
                    g.force[i].as_slice()
                ),
                grains: ids,
                hint: hint.into(),
            });
        }
        if self.first_crossed != usize::MAX {
            let i = self.first_crossed;
            let g = &self.grains;
            let z = g.position[i].z;
            // the wall it is beyond (the candidate lists hold it for one of them)
            let wall = self
                .domain
                .walls
                .iter()
                .find(|w| {
                    self.wall_extent
                        .is_through(w.signed_distance(z), g.radius[i])
                })
                .copied();
            let (side, z_w) = wall.map_or(("a", f64::NAN), |w| {
                let side = match w.side {
                    crate::domain::WallSide::Bottom => "the bottom",
                    crate::domain::WallSide::Top => "the top",
                };
                (side, w.z)
            });
            return Err(CoreError::BlowUp {
                step: self.step,
                cause: BlowUpCause::ThroughWall,
                what: format!(
                    "grain {} (type {}, radius {}, mass {}) went through {side} wall: its centre is at z = {z}, {:.6e} beyond the wall plane z = {z_w}, with velocity {:?}. {}",
                    g.id[i],
                    g.grain_type[i],
                    g.radius[i],
                    g.mass[i],
                    (z - z_w).abs(),
                    g.velocity[i].as_slice(),
                    match self.wall_extent {
                        crate::domain::WallExtent::Plane => "Beyond a plane wall the wall law (delta_w = R - |z - z_w|) pushes a grain outward, so it would leave the box for good (LAMMPS stops such a run with 'Lost atoms'); a wall that is a solid half-space (walls.extent = \"half-space\") pushes it back in",
                        crate::domain::WallExtent::HalfSpace => "it lies wholly inside the half-space wall, more than its radius beyond the plane",
                    },
                ),
                grains: vec![g.id[i]],
                hint: "a grain goes through a flat wall when it meets the wall (or is pressed into it by heavier grains) with more kinetic energy than the wall's repulsion takes up over one radius: an impact speed the strain rate sets, not the time step, unless the step is too long to resolve the impact".into(),
            });
        }
        let (ratio, k) = self.worst_overlap;
        if ratio > self.settings.max_overlap_ratio {
            let pair = self.pairs.pairs[k];
            let (i, j) = (pair[0] as usize, pair[1] as usize);
            let g = &self.grains;
            return Err(CoreError::BlowUp {
                step: self.step,
                cause: BlowUpCause::Overlap,
                what: format!(
                    "grains {} and {} (radii {}, {}) overlap by {:.3} of their reduced radius, above the limit {} (engine.max_overlap_ratio); relative velocity {:?}",
                    g.id[i],
                    g.id[j],
                    g.radius[i],
                    g.radius[j],
                    ratio,
                    self.settings.max_overlap_ratio,
                    (g.velocity[i] - g.velocity[j]).as_slice()
                ),
                grains: vec![g.id[i], g.id[j]],
                hint: hint.into(),
            });
        }
        Ok(())
    }
}
