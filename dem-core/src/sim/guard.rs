//! The blow-up guard: non-finite values and overlaps beyond the limit.

use crate::error::CoreError;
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
    /// value or an overlap beyond `max_overlap_ratio` R*.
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
        let (ratio, k) = self.worst_overlap;
        if ratio > self.settings.max_overlap_ratio {
            let pair = self.pairs.pairs[k];
            let (i, j) = (pair[0] as usize, pair[1] as usize);
            let g = &self.grains;
            return Err(CoreError::BlowUp {
                step: self.step,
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
