//! Spatial domain decomposition, the geometry a distributed engine runs on: a process
//! grid of equal bricks over the box ([`ProcessGrid`]), the rank that owns each grain,
//! and which grains each rank must hold as ghosts ([`ghost_census`]).
//!
//! Ghosts for a broad size distribution ([`GhostRule::BySize`]): a grain is sent as a
//! ghost only as far as it can reach a grain of its own size or a smaller one,
//! `2 R_i + skin`, and a pair of unequal grains is computed where the smaller one lives,
//! so every pair within its search distance `R_i + R_j + skin` still meets on one rank.
//! This is the idea of LAMMPS's `comm_modify mode multi reduce/multi`; the
//! alternative, [`GhostRule::Uniform`], sends every grain out to the largest grains'
//! reach `2 R_max + skin`, as LAMMPS does without it.
//!
//! ```
//! use dem_core::decomposition::{GhostRule, ProcessGrid, ghost_census};
//! use dem_core::{Domain, Grain, Grains, Vec3};
//!
//! let domain = Domain::shear_cell(10.0, 10.0, 10.0, Vec3::zeros());
//! let grid = ProcessGrid::automatic(2, &domain).unwrap();
//! // the first of the surface-minimizing factorizations, as LAMMPS picks for a cube
//! assert_eq!(grid.counts, [1, 1, 2]);
//! let grains = Grains::from_grains(&[
//!     Grain { id: 1, grain_type: 1, radius: 0.5, mass: 1.0, position: Vec3::new(5.0, 5.0, 4.8), velocity: Vec3::zeros(), spin: Vec3::zeros() },
//!     Grain { id: 2, grain_type: 1, radius: 0.5, mass: 1.0, position: Vec3::new(5.0, 5.0, 1.0), velocity: Vec3::zeros(), spin: Vec3::zeros() },
//! ]);
//! let census = ghost_census(&grains, &domain, &grid, 0.4, GhostRule::BySize, false);
//! // grain 1 lies 0.2 below the split plane z = 5, within its reach 1.4: one ghost
//! assert_eq!(census.iter().map(|r| r.ghosts).sum::<usize>(), 1);
//! ```

use crate::domain::Domain;
use crate::error::CoreError;
use crate::grains::Grains;
use crate::vector::Vec3;

/// A grid of `counts[0] × counts[1] × counts[2]` equal bricks over the box; rank
/// `r = x + counts[0] (y + counts[1] z)` holds brick `(x, y, z)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcessGrid {
    /// Bricks along x, y and z (each at least 1).
    pub counts: [usize; 3],
}

impl ProcessGrid {
    /// The grid of `counts`, each at least 1.
    pub fn new(counts: [usize; 3]) -> Result<Self, CoreError> {
        if counts.contains(&0) {
            return Err(CoreError::InvalidSetting {
                key: "ranks",
                value: 0.0,
                allowed: "at least 1 brick along each axis",
            });
        }
        Ok(Self { counts })
    }

    /// The grid of `ranks` bricks whose inner faces have the smallest total area for
    /// the box of `domain` (the ghosts' shells lie along them); among equal areas the
    /// first in the order of increasing x then y count (LAMMPS's choice).
    pub fn automatic(ranks: usize, domain: &Domain) -> Result<Self, CoreError> {
        if ranks == 0 {
            return Err(CoreError::InvalidSetting {
                key: "ranks",
                value: 0.0,
                allowed: "at least 1",
            });
        }
        let l = domain.lengths();
        let mut best: Option<(f64, [usize; 3])> = None;
        for px in 1..=ranks {
            if ranks % px != 0 {
                continue;
            }
            for py in 1..=ranks / px {
                if (ranks / px) % py != 0 {
                    continue;
                }
                let pz = ranks / px / py;
                // each brick's faces, counted once per pair of neighbours
                let (bx, by, bz) = (l.x / px as f64, l.y / py as f64, l.z / pz as f64);
                let area = by * bz + bx * bz + bx * by;
                if best.is_none_or(|(a, _)| area < a) {
                    best = Some((area, [px, py, pz]));
                }
            }
        }
        Self::new(best.map_or([1, 1, ranks], |(_, c)| c))
    }

    /// The number of ranks.
    pub fn ranks(&self) -> usize {
        self.counts.iter().product()
    }

    /// The brick index along each axis of a position (clamped into the box).
    fn cell_of(&self, position: Vec3, domain: &Domain) -> [usize; 3] {
        let l = domain.lengths();
        std::array::from_fn(|a| {
            let f = (position[a] - domain.lo[a]) / l[a];
            ((f * self.counts[a] as f64).floor().max(0.0) as usize).min(self.counts[a] - 1)
        })
    }

    /// The rank owning a grain at `position`.
    pub fn rank_of(&self, position: Vec3, domain: &Domain) -> usize {
        let c = self.cell_of(position, domain);
        c[0] + self.counts[0] * (c[1] + self.counts[1] * c[2])
    }

    /// The brick `(lo, hi)` of `rank`.
    pub fn brick(&self, rank: usize, domain: &Domain) -> (Vec3, Vec3) {
        let c = [
            rank % self.counts[0],
            (rank / self.counts[0]) % self.counts[1],
            rank / (self.counts[0] * self.counts[1]),
        ];
        let l = domain.lengths();
        let lo = Vec3::from_fn(|a, _| domain.lo[a] + l[a] * c[a] as f64 / self.counts[a] as f64);
        let hi =
            Vec3::from_fn(|a, _| domain.lo[a] + l[a] * (c[a] + 1) as f64 / self.counts[a] as f64);
        (lo, hi)
    }
}

/// How far a grain is sent as a ghost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GhostRule {
    /// Every grain to the largest grains' reach, `2 R_max + skin` (one cutoff for all,
    /// as LAMMPS's `neighbor bin`).
    Uniform,
    /// Each grain as far as it can reach the largest grain, `R_i + R_max + skin`, so
    /// that every pair meets wherever either lives (LAMMPS's `comm_modify mode multi`
    /// without `reduce/multi`).
    ToLargest,
    /// Each grain to its own reach, `2 R_i + skin` (the pairs of unequal grains are
    /// computed where the smaller lives).
    BySize,
}

/// One rank's share of a decomposition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RankCensus {
    /// Grains the rank owns.
    pub owned: usize,
    /// Ghost copies it holds (a grain may be held more than once, as different
    /// periodic images).
    pub ghosts: usize,
}

/// The distance from `x` to the interval `[lo, hi]` (0 inside).
fn gap(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo - x
    } else if x > hi {
        x - hi
    } else {
        0.0
    }
}

/// Every rank's owned grains and ghosts under `rule` with `skin`. A ghost is a copy of
/// a grain, at a periodic image or not, within the grain's reach of a rank's brick
/// other than as itself in its own brick. Along a periodic axis split into one brick,
/// a rank finds the images by the minimum image convention and needs no ghosts of
/// them, unless `images_as_ghosts` (LAMMPS keeps them as ghost atoms, which makes its
/// ghost counts comparable to these).
pub fn ghost_census(
    grains: &Grains,
    domain: &Domain,
    grid: &ProcessGrid,
    skin: f64,
    rule: GhostRule,
    images_as_ghosts: bool,
) -> Vec<RankCensus> {
    let mut census = vec![RankCensus::default(); grid.ranks()];
    let l = domain.lengths();
    let largest = grains.max_radius();
    let bricks: Vec<(Vec3, Vec3)> = (0..grid.ranks()).map(|r| grid.brick(r, domain)).collect();
    // the image shifts along each axis: periodic ones when split (or counted anyway)
    let shifts: [Vec<f64>; 3] = std::array::from_fn(|a| {
        if domain.periodic[a] && (grid.counts[a] > 1 || images_as_ghosts) {
            vec![-l[a], 0.0, l[a]]
        } else {
            vec![0.0]
        }
    });
    for (i, &p) in grains.position.iter().enumerate() {
        let owner = grid.rank_of(p, domain);
        census[owner].owned += 1;
        let reach = match rule {
            GhostRule::Uniform => 2.0 * largest + skin,
            GhostRule::ToLargest => grains.radius[i] + largest + skin,
            GhostRule::BySize => 2.0 * grains.radius[i] + skin,
        };
        for &sx in &shifts[0] {
            for &sy in &shifts[1] {
                for &sz in &shifts[2] {
                    let image = p + Vec3::new(sx, sy, sz);
                    let itself = sx == 0.0 && sy == 0.0 && sz == 0.0;
                    for (rank, (lo, hi)) in bricks.iter().enumerate() {
                        if itself && rank == owner {
                            continue;
                        }
                        // LAMMPS's shell: within `reach` of the brick along each axis
                        let within = (0..3).all(|a| gap(image[a], lo[a], hi[a]) < reach);
                        if within {
                            census[rank].ghosts += 1;
                        }
                    }
                }
            }
        }
    }
    census
}

/// Euclidean distance from `p` to the brick `(lo, hi)`, each axis at the nearest
/// periodic image along the periodic axes of `domain` (0 inside).
pub fn distance_to_brick(p: Vec3, (lo, hi): (Vec3, Vec3), domain: &Domain) -> f64 {
    let l = domain.lengths();
    let mut sq = 0.0;
    for a in 0..3 {
        let d = if domain.periodic[a] {
            gap(p[a], lo[a], hi[a])
                .min(gap(p[a] - l[a], lo[a], hi[a]))
                .min(gap(p[a] + l[a], lo[a], hi[a]))
        } else {
            gap(p[a], lo[a], hi[a])
        };
        sq += d * d;
    }
    sq.sqrt()
}

/// What a run split over ranks needs of a message layer: the ranks, an exact maximum
/// over them, and exchanges of bytes and of values. [`Solo`] is the one rank of a run
/// that is not split; `MpiTransport` (feature `mpi`) is MPI's.
///
/// Every rank calls each method at the same point of the run (they are collective).
pub trait Transport: Send {
    /// This rank, `0..ranks()`.
    fn rank(&self) -> usize;
    /// How many ranks share the run.
    fn ranks(&self) -> usize;
    /// Each element replaced by its maximum over the ranks (exact: a maximum does not
    /// depend on the order it is taken in).
    fn max_all(&mut self, values: &mut [f64]);
    /// Each element replaced by its sum over the ranks (integers: exact).
    fn sum_all(&mut self, values: &mut [u64]);
    /// Sends `outgoing[r]` to rank `r` (an empty one for this rank itself); returns what
    /// every rank sent to this one, by sender.
    fn exchange_bytes(&mut self, outgoing: &[Vec<u8>]) -> Vec<Vec<u8>>;
    /// Sends `outgoing[r]` to rank `r` and receives into `incoming[r]` what rank `r`
    /// sends, whose lengths both sides already know.
    fn exchange_values(&mut self, outgoing: &[Vec<f64>], incoming: &mut [Vec<f64>]);
    /// Every rank's `mine` at rank 0, by rank (empty elsewhere).
    fn gather_bytes(&mut self, mine: &[u8]) -> Vec<Vec<u8>>;
    /// Rank 0's `bytes` on every rank.
    fn broadcast_bytes(&mut self, bytes: &mut Vec<u8>);
    /// Ends the whole run at once, every rank, with `code` (after an error on this rank
    /// that the others cannot know of: they would otherwise wait for it for ever).
    fn abort(&self, code: i32) -> !;
    /// Another handle on the same ranks, for a later engine of the same process (a
    /// sweep splits one engine per run, one after another, over the same ranks).
    fn duplicate(&self) -> Box<dyn Transport>;
}

/// The one rank of a run that is not split: every collective returns its own input.
#[derive(Debug, Clone, Copy, Default)]
pub struct Solo;

impl Transport for Solo {
    fn rank(&self) -> usize {
        0
    }
    fn ranks(&self) -> usize {
        1
    }
    fn max_all(&mut self, _values: &mut [f64]) {}
    fn sum_all(&mut self, _values: &mut [u64]) {}
    fn exchange_bytes(&mut self, outgoing: &[Vec<u8>]) -> Vec<Vec<u8>> {
        outgoing.to_vec()
    }
    fn exchange_values(&mut self, outgoing: &[Vec<f64>], incoming: &mut [Vec<f64>]) {
        for (i, o) in incoming.iter_mut().zip(outgoing) {
            i.copy_from_slice(o);
        }
    }
    fn gather_bytes(&mut self, mine: &[u8]) -> Vec<Vec<u8>> {
        vec![mine.to_vec()]
    }
    fn broadcast_bytes(&mut self, _bytes: &mut Vec<u8>) {}
    fn abort(&self, code: i32) -> ! {
        std::process::exit(code)
    }
    fn duplicate(&self) -> Box<dyn Transport> {
        Box::new(Solo)
    }
}

#[cfg(feature = "mpi")]
pub mod mpi;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grains::Grain;

    fn grain(id: u64, radius: f64, position: Vec3) -> Grain {
        Grain {
            id,
            grain_type: 1,
            radius,
            mass: 1.0,
            position,
            velocity: Vec3::zeros(),
            spin: Vec3::zeros(),
        }
    }

    #[test]
    fn distance_to_a_brick_takes_the_nearest_periodic_image() {
        // periodic along x and y, walls along z
        let domain = Domain::shear_cell(10.0, 10.0, 10.0, Vec3::zeros());
        let brick = (Vec3::new(5.0, 0.0, 0.0), Vec3::new(10.0, 10.0, 5.0));
        // inside
        assert_eq!(
            distance_to_brick(Vec3::new(7.0, 3.0, 2.0), brick, &domain),
            0.0
        );
        // 0.5 below x = 5 directly, and 0.5 past x = 10 through the periodic face
        let a = distance_to_brick(Vec3::new(4.5, 3.0, 2.0), brick, &domain);
        let b = distance_to_brick(Vec3::new(0.5, 3.0, 2.0), brick, &domain);
        assert!(
            (a - 0.5).abs() < 1e-12 && (b - 0.5).abs() < 1e-12,
            "{a} {b}"
        );
        // along z there is no image: 5.5 is 0.5 above, 9.9 is 4.9 above
        let c = distance_to_brick(Vec3::new(7.0, 3.0, 9.9), brick, &domain);
        assert!((c - 4.9).abs() < 1e-12, "{c}");
        // two axes at once: Euclidean
        let d = distance_to_brick(Vec3::new(4.0, 3.0, 8.0), brick, &domain);
        assert!((d - (1.0f64 + 9.0).sqrt()).abs() < 1e-12, "{d}");
    }

    #[test]
    fn every_grain_has_one_owner_and_the_bricks_tile_the_box() {
        let domain = Domain::shear_cell(12.0, 9.0, 6.0, Vec3::zeros());
        let grid = ProcessGrid::new([3, 2, 2]).unwrap();
        let mut volume = 0.0;
        for r in 0..grid.ranks() {
            let (lo, hi) = grid.brick(r, &domain);
            volume += (hi - lo).iter().product::<f64>();
            // the brick's centre belongs to it
            assert_eq!(grid.rank_of((lo + hi) * 0.5, &domain), r);
        }
        assert!((volume - domain.volume()).abs() < 1e-9 * domain.volume());
        // the upper faces belong to the box's last bricks (clamped)
        assert_eq!(grid.rank_of(domain.hi, &domain), grid.ranks() - 1);
    }

    #[test]
    fn the_automatic_grid_follows_the_box_shape() {
        let flat = Domain::shear_cell(40.0, 40.0, 10.0, Vec3::zeros());
        assert_eq!(ProcessGrid::automatic(4, &flat).unwrap().counts, [2, 2, 1]);
        let tall = Domain::shear_cell(10.0, 10.0, 80.0, Vec3::zeros());
        assert_eq!(ProcessGrid::automatic(8, &tall).unwrap().counts, [1, 1, 8]);
        assert!(ProcessGrid::automatic(0, &flat).is_err());
        assert!(ProcessGrid::new([1, 0, 1]).is_err());
    }

    #[test]
    fn a_large_grain_reaches_further_than_a_small_one() {
        let domain = Domain::shear_cell(40.0, 40.0, 40.0, Vec3::zeros());
        let grid = ProcessGrid::new([1, 1, 2]).unwrap();
        // both 3 below the split plane z = 20
        let grains = Grains::from_grains(&[
            grain(1, 0.5, Vec3::new(10.0, 10.0, 17.0)),
            grain(2, 2.0, Vec3::new(30.0, 30.0, 17.0)),
        ]);
        let by_size = ghost_census(&grains, &domain, &grid, 0.4, GhostRule::BySize, false);
        // the small grain's reach 1.4 stops short of the plane, the large one's 4.4 not
        assert_eq!(
            by_size[0],
            RankCensus {
                owned: 2,
                ghosts: 0
            }
        );
        assert_eq!(
            by_size[1],
            RankCensus {
                owned: 0,
                ghosts: 1
            }
        );
        let uniform = ghost_census(&grains, &domain, &grid, 0.4, GhostRule::Uniform, false);
        assert_eq!(uniform[1].ghosts, 2);
    }

    #[test]
    fn periodic_images_are_ghosts_only_across_split_axes_unless_asked() {
        let domain = Domain::shear_cell(10.0, 10.0, 10.0, Vec3::zeros());
        let one = ProcessGrid::new([1, 1, 1]).unwrap();
        // near the x = 0 face: its image at x + 10 lies within the reach of the brick
        let grains = Grains::from_grains(&[grain(1, 0.5, Vec3::new(0.3, 5.0, 5.0))]);
        let none = ghost_census(&grains, &domain, &one, 0.4, GhostRule::BySize, false);
        assert_eq!(none[0].ghosts, 0);
        let lammps = ghost_census(&grains, &domain, &one, 0.4, GhostRule::BySize, true);
        assert_eq!(lammps[0].ghosts, 1);
        // split along x into [0, 5] and [5, 10]: the image at x = 10.3 lies 0.3 beyond
        // the second brick's upper face, a ghost there; the grain itself is 4.7 from it
        let two = ProcessGrid::new([2, 1, 1]).unwrap();
        let split = ghost_census(&grains, &domain, &two, 0.4, GhostRule::BySize, false);
        assert_eq!(split[1].ghosts, 1);
        assert_eq!(split[0].ghosts, 0);
    }
}
