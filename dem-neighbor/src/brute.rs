//! The brute-force finder: every pair checked, `O(N²)`. The oracle the other finders
//! are tested against; fine for a few thousand grains.

use crate::grid::{closer_than, pack_positions};
use dem_core::{Domain, NeighborError, NeighborFinder, PairList, Vec3};

/// Checks every pair `(i, j)`, `i < j`, with the minimum image along periodic axes.
///
/// Pairs come out as `[i, j]` with `i < j`, grouped by `i` in index order, `j`
/// ascending.
#[derive(Debug, Clone, Default)]
pub struct BruteForce {
    packed: Vec<[f64; 4]>,
}

impl BruteForce {
    /// A new finder.
    pub fn new() -> Self {
        Self::default()
    }
}

impl NeighborFinder for BruteForce {
    fn rebuild(
        &mut self,
        positions: &[Vec3],
        radii: &[f64],
        domain: &Domain,
        skin: f64,
        pairs: &mut PairList,
    ) -> Result<(), NeighborError> {
        crate::check_skin(skin)?;
        pack_positions(positions, radii, domain, &mut self.packed)?;
        pairs.clear();
        let n = self.packed.len();
        for i in 0..n {
            let p = self.packed[i];
            for j in i + 1..n {
                let q = self.packed[j];
                let d = domain.minimum_image(Vec3::new(p[0] - q[0], p[1] - q[1], p[2] - q[2]));
                if closer_than(d.x, d.y, d.z, p[3] + q[3] + skin) {
                    pairs.pairs.push([i as u32, j as u32]);
                }
            }
        }
        Ok(())
    }

    fn name(&self) -> &'static str {
        "brute force"
    }

    fn heap_bytes(&self) -> usize {
        self.packed.capacity() * std::mem::size_of::<[f64; 4]>()
    }
}
