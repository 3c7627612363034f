//! From a powder to grains in a box: the unmixed slab placement of the preparation
//! protocol (SPEC step 1) and the random mixed alternative (step 4).
//!
//! Both place grains without overlaps in a box elongated along x (y and z kept at `L`,
//! periodic x/y, walls at z = 0 and z = L), seeded and reproducible.

use crate::domain::Domain;
use crate::grains::{Grain, Grains};
use crate::powder::Powder;
use crate::vector::{Vec3, ZERO};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// What can go wrong in placement.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SetupError {
    /// A setting is out of range.
    #[error("invalid placement setting {key} = {value}: {allowed}")]
    InvalidSetting {
        /// Setting name.
        key: &'static str,
        /// Its value, in words.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The grains do not fit the box.
    #[error("cannot place {count} grains of type {grain_type} (diameter {diameter}): {reason}")]
    DoesNotFit {
        /// Grain type.
        grain_type: u32,
        /// How many.
        count: u64,
        /// Its diameter.
        diameter: f64,
        /// Why.
        reason: String,
    },
}

/// Where each type's slab lies along x in the unmixed placement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Slab {
    /// Grain type.
    pub grain_type: u32,
    /// Lower x of the slab.
    pub x_lo: f64,
    /// Upper x of the slab.
    pub x_hi: f64,
    /// Grains placed in it.
    pub count: u64,
}

/// A placed system: the grains, the elongated box, and (unmixed) the slabs.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// The grains, ids 1..=N in placement order.
    pub grains: Grains,
    /// The elongated box (periodic x/y, static walls at z = 0 and z = L).
    pub domain: Domain,
    /// The slabs along x (empty for a mixed placement).
    pub slabs: Vec<Slab>,
}

impl Placement {
    /// Volume fraction of the grains in the box.
    pub fn volume_fraction(&self) -> f64 {
        solid_volume(&self.grains) / self.domain.volume()
    }
}

/// Total sphere volume of the grains.
pub fn solid_volume(grains: &Grains) -> f64 {
    grains
        .radius
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
        .sum()
}

/// Settings of the unmixed slab placement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlabPlacement {
    /// Order of the types along x (default 1..=7).
    pub type_order: Vec<u32>,
    /// Free play between lattice sites, as a fraction of the type's diameter
    /// (default 0.02): sites are `d (1 + gap)` apart at least.
    pub gap: f64,
    /// Fraction of each site's free play used for random jitter (default 0.9).
    pub jitter: f64,
    /// Random seed.
    pub seed: u64,
}

impl Default for SlabPlacement {
    fn default() -> Self {
        Self {
            type_order: (1..=7).collect(),
            gap: 0.02,
            jitter: 0.9,
            seed: 2022,
        }
    }
}

fn lattice_count(length: f64, spacing: f64) -> usize {
    (length / spacing).floor() as usize
}

impl SlabPlacement {
    /// Places `counts[k]` grains of `powder.types[k]` (counts aligned with the powder's
    /// types) in slabs along x, one type per slab in `type_order`, each slab a jittered
    /// simple-cubic lattice of its type (spacing `d(1+gap)` in x; `L/n ≥ d(1+gap)` in y
    /// and z, so no grain touches a wall). The box length along x is the sum of the slab
    /// widths: the elongated box of SPEC step 1.
    pub fn place(&self, powder: &Powder, counts: &[u64], l: f64) -> Result<Placement, SetupError> {
        self.validate(powder, counts, l)?;
        let mut rng = Pcg64::seed_from_u64(self.seed);
        let mut grains = Grains::with_capacity(counts.iter().sum::<u64>() as usize);
        let mut slabs = Vec::new();
        let mut x0 = 0.0;
        let mut next_id = 1u64;
        for &type_id in &self.type_order {
            let k = powder
                .types
                .iter()
                .position(|t| t.id == type_id)
                .ok_or_else(|| SetupError::InvalidSetting {
                    key: "type_order",
                    value: type_id.to_string(),
                    allowed: "type ids of the powder".into(),
                })?;
            let ty = powder.types[k];
            let count = counts[k];
            if count == 0 {
                continue;
            }
            let spacing = ty.diameter * (1.0 + self.gap);
            let ny = lattice_count(l, spacing);
            let nz = ny;
            if ny == 0 {
                return Err(SetupError::DoesNotFit {
                    grain_type: ty.id,
                    count,
                    diameter: ty.diameter,
                    reason: format!("the box side {l} is smaller than a lattice site {spacing}"),
                });
            }
            let (sy, sz) = (l / ny as f64, l / nz as f64);
            let per_column = (ny * nz) as u64;
            let nx = count.div_ceil(per_column) as usize;
            let mut sites: Vec<usize> = (0..nx * ny * nz).collect();
            shuffle(&mut sites, &mut rng);
            let mut chosen: Vec<usize> = sites[..count as usize].to_vec();
            chosen.sort_unstable();
            let free = |s: f64| 0.5 * (s - ty.diameter) * self.jitter;
            let (jx, jy, jz) = (free(spacing), free(sy), free(sz));
            for site in chosen {
                let ix = site / (ny * nz);
                let iy = (site / nz) % ny;
                let iz = site % nz;
                let jitter = |rng: &mut Pcg64, j: f64| j * (2.0 * rng.random::<f64>() - 1.0);
                let position = Vec3::new(
                    x0 + (ix as f64 + 0.5) * spacing + jitter(&mut rng, jx),
                    (iy as f64 + 0.5) * sy + jitter(&mut rng, jy),
                    (iz as f64 + 0.5) * sz + jitter(&mut rng, jz),
                );
                grains.push(Grain::at_rest(
                    next_id,
                    ty.id,
                    ty.radius(),
                    ty.mass,
                    position,
                ));
                next_id += 1;
            }
            let width = nx as f64 * spacing;
            slabs.push(Slab {
                grain_type: ty.id,
                x_lo: x0,
                x_hi: x0 + width,
                count,
            });
            x0 += width;
        }
        let domain = Domain::shear_cell(x0, l, l, ZERO);
        Ok(Placement {
            grains,
            domain,
            slabs,
        })
    }

    fn validate(&self, powder: &Powder, counts: &[u64], l: f64) -> Result<(), SetupError> {
        if counts.len() != powder.types.len() {
            return Err(SetupError::InvalidSetting {
                key: "counts",
                value: format!("{} entries", counts.len()),
                allowed: format!("one count per powder type ({})", powder.types.len()),
            });
        }
        if !(l.is_finite() && l > 0.0) {
            return Err(SetupError::InvalidSetting {
                key: "box.length",
                value: l.to_string(),
                allowed: "a finite value > 0".into(),
            });
        }
        if !(self.gap.is_finite() && self.gap >= 0.0) {
            return Err(SetupError::InvalidSetting {
                key: "gap",
                value: self.gap.to_string(),
                allowed: ">= 0".into(),
            });
        }
        if !(self.jitter.is_finite() && (0.0..=1.0).contains(&self.jitter)) {
            return Err(SetupError::InvalidSetting {
                key: "jitter",
                value: self.jitter.to_string(),
                allowed: "between 0 and 1".into(),
            });
        }
        let mut seen: Vec<u32> = self.type_order.clone();
        seen.sort_unstable();
        let mut ids: Vec<u32> = powder.types.iter().map(|t| t.id).collect();
        ids.sort_unstable();
        if seen != ids {
            return Err(SetupError::InvalidSetting {
                key: "type_order",
                value: format!("{:?}", self.type_order),
                allowed: format!("a permutation of the powder's types {ids:?}"),
            });
        }
        Ok(())
    }
}

/// Settings of the random mixed placement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MixedPlacement {
    /// Length of the box along x (the elongated box), in units of `L`.
    pub elongation: f64,
    /// Random seed.
    pub seed: u64,
    /// Attempts per grain before giving up.
    pub max_attempts_per_grain: u32,
}

impl Default for MixedPlacement {
    fn default() -> Self {
        Self {
            elongation: 2.0,
            seed: 2022,
            max_attempts_per_grain: 10_000,
        }
    }
}

impl MixedPlacement {
    /// Places the grains at random without overlaps (random sequential addition,
    /// largest types first) in the box `[0, εL) × [0, L) × [0, L]`, none touching a wall.
    pub fn place(&self, powder: &Powder, counts: &[u64], l: f64) -> Result<Placement, SetupError> {
        if counts.len() != powder.types.len() {
            return Err(SetupError::InvalidSetting {
                key: "counts",
                value: format!("{} entries", counts.len()),
                allowed: format!("one count per powder type ({})", powder.types.len()),
            });
        }
        if !(self.elongation.is_finite() && self.elongation >= 1.0) {
            return Err(SetupError::InvalidSetting {
                key: "elongation",
                value: self.elongation.to_string(),
                allowed: ">= 1".into(),
            });
        }
        let lx = self.elongation * l;
        let domain = Domain::shear_cell(lx, l, l, ZERO);
        let mut rng = Pcg64::seed_from_u64(self.seed);
        let mut order: Vec<usize> = (0..powder.types.len()).collect();
        order.sort_by(|&a, &b| {
            powder.types[b]
                .diameter
                .total_cmp(&powder.types[a].diameter)
        });
        // The largest type is checked against by brute force; the rest with a grid of
        // cells as large as the second-largest diameter.
        let cell = order
            .iter()
            .skip(1)
            .map(|&k| powder.types[k].diameter)
            .fold(0.0, f64::max)
            .max(1e-9);
        let dims = [
            ((lx / cell).floor() as usize).max(1),
            ((l / cell).floor() as usize).max(1),
            ((l / cell).floor() as usize).max(1),
        ];
        let mut grid: Vec<Vec<u32>> = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
        let cell_of = |p: &Vec3| -> [usize; 3] {
            [
                ((p.x / lx * dims[0] as f64) as usize).min(dims[0] - 1),
                ((p.y / l * dims[1] as f64) as usize).min(dims[1] - 1),
                ((p.z / l * dims[2] as f64) as usize).min(dims[2] - 1),
            ]
        };
        let mut grains = Grains::with_capacity(counts.iter().sum::<u64>() as usize);
        let mut big: Vec<usize> = Vec::new();
        let largest = order[0];
        let mut next_id = 1;
        for &k in &order {
            let ty = powder.types[k];
            let r = ty.radius();
            for _ in 0..counts[k] {
                let mut placed = false;
                for _ in 0..self.max_attempts_per_grain {
                    let p = Vec3::new(
                        rng.random::<f64>() * lx,
                        rng.random::<f64>() * l,
                        r + rng.random::<f64>() * (l - 2.0 * r).max(0.0),
                    );
                    if l < 2.0 * r {
                        break;
                    }
                    let overlaps = |j: usize| {
                        let d = domain.minimum_image(p - grains.position[j]);
                        d.norm() < r + grains.radius[j]
                    };
                    if big.iter().any(|&j| overlaps(j)) {
                        continue;
                    }
                    let c = cell_of(&p);
                    let reach = ((r + 0.5 * cell) / cell).ceil() as isize + 1;
                    let mut clash = false;
                    'search: for dx in -reach..=reach {
                        for dy in -reach..=reach {
                            for dz in -reach..=reach {
                                let ix = (c[0] as isize + dx).rem_euclid(dims[0] as isize) as usize;
                                let iy = (c[1] as isize + dy).rem_euclid(dims[1] as isize) as usize;
                                let iz = c[2] as isize + dz;
                                if iz < 0 || iz >= dims[2] as isize {
                                    continue;
                                }
                                let cell_index = (ix * dims[1] + iy) * dims[2] + iz as usize;
                                if grid[cell_index].iter().any(|&j| overlaps(j as usize)) {
                                    clash = true;
                                    break 'search;
                                }
                            }
                        }
                    }
                    if clash {
                        continue;
                    }
                    let index = grains.len();
                    grains.push(Grain::at_rest(next_id, ty.id, r, ty.mass, p));
                    next_id += 1;
                    if k == largest {
                        big.push(index);
                    } else {
                        let c = cell_of(&p);
                        grid[(c[0] * dims[1] + c[1]) * dims[2] + c[2]].push(index as u32);
                    }
                    placed = true;
                    break;
                }
                if !placed {
                    return Err(SetupError::DoesNotFit {
                        grain_type: ty.id,
                        count: counts[k],
                        diameter: ty.diameter,
                        reason: format!(
                            "no free spot found after {} attempts; increase the elongation",
                            self.max_attempts_per_grain
                        ),
                    });
                }
            }
        }
        Ok(Placement {
            grains,
            domain,
            slabs: Vec::new(),
        })
    }
}

fn shuffle<T>(items: &mut [T], rng: &mut Pcg64) {
    for i in (1..items.len()).rev() {
        let j = rng.random_range(0..=i);
        items.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_overlap(p: &Placement) -> f64 {
        let g = &p.grains;
        let mut worst = f64::NEG_INFINITY;
        for i in 0..g.len() {
            for j in i + 1..g.len() {
                let d = p.domain.minimum_image(g.position[i] - g.position[j]).norm();
                worst = worst.max(g.radius[i] + g.radius[j] - d);
            }
            worst = worst.max(g.radius[i] - g.position[i].z);
            worst = worst.max(g.radius[i] - (p.domain.hi.z - g.position[i].z));
        }
        worst
    }

    #[test]
    fn unmixed_slabs_have_no_overlaps_and_one_type_each() {
        let powder = Powder::paper();
        let l = 28.728;
        let counts = powder.counts(l, 0.6);
        let p = SlabPlacement::default().place(&powder, &counts, l).unwrap();
        assert_eq!(p.grains.len() as u64, counts.iter().sum::<u64>());
        assert!(max_overlap(&p) < 0.0, "overlap {}", max_overlap(&p));
        for (i, x) in p.grains.position.iter().enumerate() {
            let slab = p
                .slabs
                .iter()
                .find(|s| x.x >= s.x_lo && x.x < s.x_hi)
                .unwrap();
            assert_eq!(
                slab.grain_type, p.grains.grain_type[i],
                "grain {i} outside its slab"
            );
        }
        assert_eq!(
            p.slabs.iter().map(|s| s.grain_type).collect::<Vec<_>>(),
            (1..=7).collect::<Vec<_>>()
        );
        let again = SlabPlacement::default().place(&powder, &counts, l).unwrap();
        assert_eq!(p, again, "same seed, same placement");
        p.grains.validate().unwrap();
    }

    #[test]
    fn type_order_is_respected_and_checked() {
        let powder = Powder::paper();
        let counts = powder.counts(28.728, 0.6);
        let s = SlabPlacement {
            type_order: vec![7, 6, 5, 4, 3, 2, 1],
            ..Default::default()
        };
        let p = s.place(&powder, &counts, 28.728).unwrap();
        assert_eq!(p.slabs[0].grain_type, 7);
        let bad = SlabPlacement {
            type_order: vec![1, 2, 3],
            ..Default::default()
        };
        assert!(matches!(
            bad.place(&powder, &counts, 28.728),
            Err(SetupError::InvalidSetting {
                key: "type_order",
                ..
            })
        ));
    }

    #[test]
    fn mixed_placement_has_no_overlaps() {
        let powder = Powder::paper();
        let l = 28.728;
        let counts = powder.counts(l, 0.6);
        let p = MixedPlacement::default()
            .place(&powder, &counts, l)
            .unwrap();
        assert_eq!(p.grains.len() as u64, counts.iter().sum::<u64>());
        assert!(max_overlap(&p) < 0.0);
        approx::assert_relative_eq!(p.volume_fraction(), 0.3, epsilon = 0.01);
    }
}
