//! # dem-neighbor
//!
//! Neighbor search for the `dem` workspace, built for broad size distributions such as
//! the paper's powder (diameters 1 to 21.39). Every finder implements
//! [`dem_core::NeighborFinder`]: it fills a [`PairList`] with every pair `(i, j)`,
//! `i != j`, whose minimum-image centre distance is below `R_i + R_j + skin`, exactly
//! once, in a deterministic order (the same for any number of threads).
//!
//! - [`BruteForce`]: every pair checked, the test oracle;
//! - [`CellList`]: one uniform grid with cells of the largest search distance
//!   `2 R_max + skin`;
//! - [`HierarchicalGrid`]: grains sorted into levels by size, one grid per level, a
//!   cross-level search that finds each pair once; levels chosen from the size
//!   distribution by a cost model or set by hand;
//! - [`MortonOrder`]: a [`SpatialOrder`](dem_core::SpatialOrder) along the Morton
//!   curve, for cache locality;
//! - [`packing`]: random, geometrically relaxed dense states for tests and benches.
//!
//! The grid finders also implement [`TwoPhaseFinder`], which splits a rebuild into
//! binning and query so that the two can be timed apart.
//!
//! Periodic axes are handled for any length: pairs are defined by the minimum image,
//! as in the engine. When a periodic length is below `2 (R_i + R_j)`, a grain would
//! touch two images of another, which a single-image pair list cannot express; call
//! [`check_periodic_images`] to reject such boxes. Along open (bounded) axes the grids
//! span the grains' actual extent, so grains that left the box are still found.
//!
//! ```
//! use dem_core::{Domain, NeighborFinder, PairList, Vec3};
//! use dem_neighbor::{BruteForce, HierarchicalGrid};
//!
//! // a large grain among small ones, in a shear cell periodic in x and y
//! let domain = Domain::shear_cell(20.0, 20.0, 20.0, Vec3::zeros());
//! let mut positions = vec![Vec3::new(10.0, 10.0, 10.0)];
//! let mut radii = vec![5.0];
//! for k in 0..200 {
//!     let t = k as f64;
//!     positions.push(Vec3::new((t * 7.31) % 20.0, (t * 3.17) % 20.0, 1.0 + (t * 1.93) % 18.0));
//!     radii.push(0.5);
//! }
//! let skin = 0.4;
//! let mut grid = HierarchicalGrid::new();
//! let mut pairs = PairList::new();
//! grid.rebuild(&positions, &radii, &domain, skin, &mut pairs)?;
//! let mut oracle = PairList::new();
//! BruteForce::new().rebuild(&positions, &radii, &domain, skin, &mut oracle)?;
//! assert_eq!(pairs.canonical(), oracle.canonical());
//! assert_eq!(grid.levels().len(), 2); // small grains and the large one
//! # Ok::<(), dem_core::NeighborError>(())
//! ```

mod brute;
mod cell_list;
mod grid;
mod hierarchical;
mod order;
pub mod packing;

pub use brute::BruteForce;
pub use cell_list::CellList;
pub use dem_core::{NeighborError, NeighborFinder, PairList};
pub use grid::CrossLevelSearch;
pub use hierarchical::{
    HierarchicalGrid, LevelInfo, LevelPlan, LevelSpec, SizeBucket, size_buckets,
};
pub use order::{MortonOrder, morton_key};

use dem_core::{Domain, Vec3};

/// A finder whose rebuild is binning followed by a query, exposed apart so that each
/// can be timed. `bin` then `query` gives exactly what
/// [`NeighborFinder::rebuild`] gives.
pub trait TwoPhaseFinder: NeighborFinder {
    /// Sorts the grains into the structure (cells, levels).
    fn bin(
        &mut self,
        positions: &[Vec3],
        radii: &[f64],
        domain: &Domain,
        skin: f64,
    ) -> Result<(), NeighborError>;

    /// Produces the pair list from the last binning.
    fn query(&mut self, pairs: &mut PairList) -> Result<(), NeighborError>;
}

/// Checks that the skin is finite and not negative.
pub(crate) fn check_skin(skin: f64) -> Result<(), NeighborError> {
    if skin.is_finite() && skin >= 0.0 {
        Ok(())
    } else {
        Err(NeighborError::Other(format!(
            "skin = {skin}; a finite value >= 0 is needed"
        )))
    }
}

/// Returns [`NeighborError::PeriodicAxisTooShort`] if a periodic length is not more
/// than twice the largest search distance `2 R_max + skin`, that is where a grain could
/// be a candidate of two images of another (the pair list holds one image per pair).
pub fn check_periodic_images(
    domain: &Domain,
    radii: &[f64],
    skin: f64,
) -> Result<(), NeighborError> {
    let r_max = radii.iter().copied().fold(0.0, f64::max);
    let cutoff = 2.0 * r_max + skin;
    for k in 0..3 {
        let length = domain.hi[k] - domain.lo[k];
        if domain.periodic[k] && length <= 2.0 * cutoff {
            return Err(NeighborError::PeriodicAxisTooShort {
                axis: dem_core::domain::AXIS_NAMES[k],
                length,
                cutoff,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_image_check() {
        let d = Domain::shear_cell(10.0, 30.0, 10.0, Vec3::zeros());
        assert!(check_periodic_images(&d, &[1.0, 2.0], 0.4).is_ok());
        assert!(matches!(
            check_periodic_images(&d, &[1.0, 2.4], 0.4),
            Err(NeighborError::PeriodicAxisTooShort { axis: "x", .. })
        ));
    }
}
