//! Dense, non-overlapping starting states for tests and benchmarks: random placement
//! followed by a geometric relaxation (not dynamics).

use crate::{HierarchicalGrid, NeighborFinder};
use dem_core::{Domain, Grain, Grains, NeighborError, PairList, Powder, Vec3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;
use thiserror::Error;

/// What can go wrong while packing.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PackingError {
    /// The counts do not match the powder's types.
    #[error("{counts} counts for a powder of {types} types; give one count per type")]
    CountsMismatch {
        /// Counts given.
        counts: usize,
        /// Types in the powder.
        types: usize,
    },
    /// A grain does not fit between the bounds of a bounded axis.
    #[error("a grain of diameter {diameter} does not fit along axis {axis} of length {length}")]
    GrainTooLarge {
        /// Its diameter.
        diameter: f64,
        /// The axis.
        axis: &'static str,
        /// The box length along it.
        length: f64,
    },
    /// The relaxation did not bring the largest overlap below the tolerance.
    #[error(
        "after {sweeps} sweeps the largest overlap is {max_overlap_ratio} of the smaller radius, above the tolerance {tolerance}"
    )]
    NotConverged {
        /// Sweeps done.
        sweeps: usize,
        /// Largest overlap over the smaller radius, at the end.
        max_overlap_ratio: f64,
        /// The tolerance asked for.
        tolerance: f64,
    },
    /// A grain's type is not in the powder.
    #[error("grain type {0} is not in the powder")]
    UnknownType(u32),
    /// A setting is out of range.
    #[error("invalid packing setting {key} = {value}: {allowed}")]
    InvalidSetting {
        /// Name.
        key: &'static str,
        /// Value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The neighbor search failed.
    #[error(transparent)]
    Neighbor(#[from] NeighborError),
}

/// Settings of [`relaxed_random_packing_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackingSettings {
    /// Stop when every pair overlap `δ` is below `tolerance × min(R_i, R_j)`.
    pub tolerance: f64,
    /// Give up after this many sweeps.
    pub max_sweeps: usize,
    /// Fraction of each overlap removed per sweep (split between the two grains in
    /// inverse proportion to their volumes).
    pub relaxation: f64,
}

impl Default for PackingSettings {
    fn default() -> Self {
        Self {
            tolerance: 0.01,
            max_sweeps: 20_000,
            relaxation: 0.6,
        }
    }
}

/// A packed state.
#[derive(Debug, Clone, PartialEq)]
pub struct Packing {
    /// Centres `r_i`, wrapped along periodic axes.
    pub positions: Vec<Vec3>,
    /// Radii `R_i`.
    pub radii: Vec<f64>,
    /// Type number of each grain (the powder's `GrainType::id`).
    pub grain_types: Vec<u32>,
    /// Largest `δ / min(R_i, R_j)` left.
    pub max_overlap_ratio: f64,
    /// Relaxation sweeps done.
    pub sweeps: usize,
}

impl Packing {
    /// The packing as grains at rest: ids `1..=N` in packing order, masses from the
    /// powder's types.
    pub fn grains(&self, powder: &Powder) -> Result<Grains, PackingError> {
        let mut grains = Grains::with_capacity(self.radii.len());
        for (k, (&x, (&r, &t))) in self
            .positions
            .iter()
            .zip(self.radii.iter().zip(&self.grain_types))
            .enumerate()
        {
            let mass = powder.by_id(t).ok_or(PackingError::UnknownType(t))?.mass;
            grains.push(Grain::at_rest(k as u64 + 1, t, r, mass, x));
        }
        Ok(grains)
    }
}

/// [`relaxed_random_packing_with`] with the default settings (overlaps below 1 % of the
/// smaller radius).
///
/// `counts[s]` grains of type `powder.types[s]` are placed uniformly at random in the
/// box (centres at least `R` from the bounds of bounded axes, so off the walls), the
/// largest type first, each of the others rejected (up to 1000 tries) where it would
/// overlap a grain of the largest type; the other types are interleaved at random. Then
/// overlaps are removed by iterated pairwise push-apart: every sweep moves the two
/// grains of each overlapping pair apart along their centre line by `relaxation × δ`
/// in total, the smaller grain more (weights `R_j³ / (R_i³ + R_j³)`), all
/// displacements of a sweep applied at once (Jacobi), then wraps periodic axes and
/// keeps grains off the bounds of bounded axes. Deterministic for a `seed`.
///
/// The grains come out in placement order (the largest type first).
pub fn relaxed_random_packing(
    powder: &Powder,
    counts: &[u64],
    domain: &Domain,
    seed: u64,
) -> Result<Packing, PackingError> {
    relaxed_random_packing_with(powder, counts, domain, seed, &PackingSettings::default())
}

/// See [`relaxed_random_packing`].
pub fn relaxed_random_packing_with(
    powder: &Powder,
    counts: &[u64],
    domain: &Domain,
    seed: u64,
    settings: &PackingSettings,
) -> Result<Packing, PackingError> {
    if counts.len() != powder.types.len() {
        return Err(PackingError::CountsMismatch {
            counts: counts.len(),
            types: powder.types.len(),
        });
    }
    if !(settings.tolerance.is_finite() && settings.tolerance > 0.0) {
        return Err(PackingError::InvalidSetting {
            key: "tolerance",
            value: settings.tolerance,
            allowed: "a finite value > 0",
        });
    }
    if !(settings.relaxation > 0.0 && settings.relaxation <= 1.0) {
        return Err(PackingError::InvalidSetting {
            key: "relaxation",
            value: settings.relaxation,
            allowed: "a value in (0, 1]",
        });
    }
    let lengths = domain.lengths();
    for t in &powder.types {
        for k in 0..3 {
            if !domain.periodic[k] && t.diameter > lengths[k] {
                return Err(PackingError::GrainTooLarge {
                    diameter: t.diameter,
                    axis: dem_core::domain::AXIS_NAMES[k],
                    length: lengths[k],
                });
            }
        }
    }
    let mut rng = Pcg64::seed_from_u64(seed);
    // types in decreasing size; the largest placed first, the others shuffled
    let mut by_size: Vec<usize> = (0..powder.types.len()).collect();
    by_size.sort_by(|&a, &b| {
        powder.types[b]
            .diameter
            .total_cmp(&powder.types[a].diameter)
    });
    let mut order: Vec<usize> = Vec::new();
    let mut rest: Vec<usize> = Vec::new();
    for (rank, &s) in by_size.iter().enumerate() {
        let target = if rank == 0 { &mut order } else { &mut rest };
        target.extend(std::iter::repeat_n(s, counts[s] as usize));
    }
    for k in (1..rest.len()).rev() {
        let m = rng.random_range(0..=k);
        rest.swap(k, m);
    }
    let n_large = order.len();
    order.extend(rest);
    let n = order.len();
    let mut positions: Vec<Vec3> = Vec::with_capacity(n);
    let mut radii: Vec<f64> = Vec::with_capacity(n);
    let mut grain_types: Vec<u32> = Vec::with_capacity(n);
    let random_point = |rng: &mut Pcg64, r: f64| {
        let mut p = Vec3::zeros();
        for k in 0..3 {
            let u: f64 = rng.random();
            p[k] = if domain.periodic[k] {
                domain.lo[k] + u * lengths[k]
            } else {
                domain.lo[k] + r + u * (lengths[k] - 2.0 * r)
            };
        }
        p
    };
    for (idx, &s) in order.iter().enumerate() {
        let t = &powder.types[s];
        let r = t.radius();
        let mut p = random_point(&mut rng, r);
        if idx >= n_large {
            for _ in 0..1000 {
                let clear = positions[..n_large].iter().zip(&radii).all(|(q, &rq)| {
                    domain.minimum_image(p - q).norm_squared() >= (r + rq) * (r + rq)
                });
                if clear {
                    break;
                }
                p = random_point(&mut rng, r);
            }
        }
        domain.wrap(&mut p);
        positions.push(p);
        radii.push(r);
        grain_types.push(t.id);
    }
    let r_min = radii.iter().copied().fold(f64::INFINITY, f64::min);
    let skin = if r_min.is_finite() { 0.5 * r_min } else { 0.0 };
    let mut finder = HierarchicalGrid::new();
    let mut pairs = PairList::new();
    let mut reference = positions.clone();
    finder.rebuild(&positions, &radii, domain, skin, &mut pairs)?;
    let mut displacement = vec![Vec3::zeros(); n];
    let mut sweeps = 0;
    let mut max_ratio;
    loop {
        max_ratio = 0.0f64;
        displacement.iter_mut().for_each(|d| *d = Vec3::zeros());
        for &[i, j] in &pairs.pairs {
            let (i, j) = (i as usize, j as usize);
            let d = domain.minimum_image(positions[i] - positions[j]);
            let (ri, rj) = (radii[i], radii[j]);
            let dist = d.norm();
            let overlap = ri + rj - dist;
            if overlap <= 0.0 {
                continue;
            }
            max_ratio = max_ratio.max(overlap / ri.min(rj));
            let normal = if dist > 0.0 {
                d / dist
            } else {
                // coincident centres: a fixed, index-dependent direction
                let a = (i * 7919 + j) as f64;
                Vec3::new(a.cos(), a.sin(), 0.5).normalize()
            };
            let (vi, vj) = (ri * ri * ri, rj * rj * rj);
            let push = settings.relaxation * overlap;
            displacement[i] += normal * (push * vj / (vi + vj));
            displacement[j] -= normal * (push * vi / (vi + vj));
        }
        if max_ratio < settings.tolerance {
            break;
        }
        if sweeps >= settings.max_sweeps {
            return Err(PackingError::NotConverged {
                sweeps,
                max_overlap_ratio: max_ratio,
                tolerance: settings.tolerance,
            });
        }
        sweeps += 1;
        let mut moved_far = false;
        for i in 0..n {
            let mut p = positions[i] + displacement[i];
            for k in 0..3 {
                if !domain.periodic[k] {
                    p[k] = p[k].clamp(domain.lo[k] + radii[i], domain.hi[k] - radii[i]);
                }
            }
            domain.wrap(&mut p);
            positions[i] = p;
            if domain.minimum_image(p - reference[i]).norm_squared() > 0.25 * skin * skin {
                moved_far = true;
            }
        }
        if moved_far {
            finder.rebuild(&positions, &radii, domain, skin, &mut pairs)?;
            reference.clone_from(&positions);
        }
    }
    Ok(Packing {
        positions,
        radii,
        grain_types,
        max_overlap_ratio: max_ratio,
        sweeps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grains_take_ids_in_order_and_masses_from_the_powder() {
        let powder = Powder::paper();
        let packing = Packing {
            positions: vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.0)],
            radii: vec![0.5, 1.106],
            grain_types: vec![1, 4],
            max_overlap_ratio: 0.0,
            sweeps: 0,
        };
        let g = packing.grains(&powder).unwrap();
        assert_eq!(g.id, vec![1, 2]);
        assert_eq!(g.grain_type, vec![1, 4]);
        assert_eq!(g.mass, vec![1.0, 4.12]);
        assert_eq!(g.position[1], Vec3::new(4.0, 5.0, 6.0));
        assert!(g.velocity.iter().all(|v| *v == Vec3::zeros()));
        let unknown = Packing {
            grain_types: vec![1, 9],
            ..packing
        };
        assert!(matches!(
            unknown.grains(&powder),
            Err(PackingError::UnknownType(9))
        ));
    }
}
