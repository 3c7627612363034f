//! How the pairs are laid out for the force pass: force blocks of consecutive grains,
//! the slots of the pairs across blocks, each grain's incidence on them, and the
//! partition of the pair list by block.

use crate::integrator::Integrator;
use crate::law::{PairLaw, WallLaw};
use crate::neighbor::NeighborFinder;
use crate::sim::Simulation;
use crate::sim::Summation;
use crate::sim::lists::PARTITION_CHUNK;
use crate::vector::{Vec3, ZERO};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Grains per force block for `grains` grains and a target of `target` grains per
/// block: the grains split into an even number of blocks of at most about `target`
/// consecutive indices, all of one size (the last may be shorter). A pair whose two
/// grains lie in the same block is an interior pair, summed straight into its block's
/// grains by the task owning the block; the others are boundary pairs, whose forces
/// each grain gathers after, which costs more (a slot written, then read by both
/// grains). Larger blocks have fewer boundary pairs; more blocks share out among more threads (an even
/// count shares out evenly between two). A function of the grain count and the
/// setting only, never of the thread count, so every grain's sum has one order.
///
/// ```
/// use dem_core::force_block_size;
/// // the paper's 13147 grains: 4 blocks of 3287 (the last of 3286)
/// assert_eq!(force_block_size(13147, 4096), 3287);
/// // 1314942 grains: 322 blocks of 4084
/// assert_eq!(force_block_size(1314942, 4096), 4084);
/// // never fewer than two blocks for two grains or more
/// assert_eq!(force_block_size(100, 4096), 50);
/// ```
pub fn force_block_size(grains: usize, target: usize) -> usize {
    let blocks = 2 * grains.div_ceil(2 * target.max(1)).max(1);
    grains.div_ceil(blocks).max(1)
}

/// Incident pairs of every grain, in a fixed order (compressed rows).
#[derive(Debug, Clone, Default)]
pub(crate) struct Incidence {
    pub(crate) offsets: Vec<u32>,
    /// `[grain, pair_index << 1 | (1 if the grain is j)]`, grouped by grain (the
    /// grain stored too, so that the gather adds the entries of a stretch of grains in
    /// one flat loop, without a loop of random length per grain).
    pub(crate) entries: Vec<[u32; 2]>,
    pub(crate) cursor: Vec<u32>,
}

impl Incidence {
    pub(crate) fn build(&mut self, pairs: &[[u32; 2]], n: usize) {
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        for p in pairs {
            self.offsets[p[0] as usize + 1] += 1;
            self.offsets[p[1] as usize + 1] += 1;
        }
        for i in 0..n {
            self.offsets[i + 1] += self.offsets[i];
        }
        self.entries.clear();
        self.entries.resize(2 * pairs.len(), [0; 2]);
        self.cursor = self.offsets[..n].to_vec();
        for (k, p) in pairs.iter().enumerate() {
            let k = k as u32;
            let (a, b) = (p[0], p[1]);
            self.entries[self.cursor[a as usize] as usize] = [a, k << 1];
            self.cursor[a as usize] += 1;
            self.entries[self.cursor[b as usize] as usize] = [b, (k << 1) | 1];
            self.cursor[b as usize] += 1;
        }
        self.cursor = Vec::new();
    }

    /// Orders every grain's entries by the id of its partner in the pair (`pairs`
    /// oriented, `ids` the grains'), so that a grain's sum over its slots is in an order
    /// fixed by the contacts alone ([`Summation::ByPartner`]).
    pub(crate) fn order_by_partner(&mut self, pairs: &[[u32; 2]], ids: &[u64]) {
        let partner = |&[_, entry]: &[u32; 2]| {
            let pair = pairs[(entry >> 1) as usize];
            ids[pair[1 - (entry & 1) as usize] as usize]
        };
        let entries = &mut self.entries;
        let offsets = &self.offsets;
        let mut rest = &mut entries[..];
        let mut stretches = Vec::with_capacity(offsets.len().saturating_sub(1));
        for w in offsets.windows(2) {
            let (stretch, tail) = std::mem::take(&mut rest).split_at_mut((w[1] - w[0]) as usize);
            stretches.push(stretch);
            rest = tail;
        }
        stretches
            .into_par_iter()
            .with_min_len(1024)
            .for_each(|stretch| stretch.sort_unstable_by_key(partner));
    }

    pub(crate) fn heap_bytes(&self) -> usize {
        (self.offsets.capacity() + 2 * self.entries.capacity() + self.cursor.capacity())
            * std::mem::size_of::<u32>()
    }
}

/// What the gather needs of a boundary pair: the force on `i` and the two torques.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct PairSlot {
    pub(crate) force: Vec3,
    /// Torques on `i` (`[0]`) and on `j` (`[1]`).
    pub(crate) torque: [Vec3; 2],
}

impl PairSlot {
    pub(crate) const ZERO: Self = Self {
        force: ZERO,
        torque: [ZERO; 2],
    };
}

/// A grain close enough to a wall to touch it before the next neighbor rebuild.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WallCandidate {
    /// Grain index.
    pub grain: u32,
    /// Index of the wall in [`Domain::walls`](crate::Domain::walls).
    pub wall: u8,
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> Simulation<P, W, N, I> {
    /// Orients every pair (lower id first) and orders the pair list by force block: the
    /// interior pairs of block 0, of block 1, …, then the boundary pairs, each group in
    /// the finder's order; sets `block_offsets`. A counting sort over fixed chunks of
    /// the finder's list, in parallel: each chunk counts its pairs per group, and then
    /// writes them into its own stretch of each group (the stretches in chunk order), so
    /// the list is the serial sort's whatever the threads.
    pub(crate) fn partition_pairs(&mut self, n: usize) {
        let size = force_block_size(n, self.settings.force_block_grains);
        self.block_size = size;
        let blocks = n.div_ceil(size).max(1);
        let groups = blocks + 1;
        // each grain's block from a table filled block by block, not an integer
        // division for each grain of every pair in both passes (a load is cheaper)
        let mut block_of = vec![0u32; n];
        for (b, grains) in block_of.chunks_mut(size).enumerate() {
            grains.fill(b as u32);
        }
        // summed by partner, every pair goes through a slot: none is interior
        let by_partner = self.summation == Summation::ByPartner;
        let group = |p: &[u32; 2]| {
            let (a, b) = (block_of[p[0] as usize], block_of[p[1] as usize]);
            if a == b && !by_partner {
                a as usize
            } else {
                blocks
            }
        };
        let chunks: Vec<&[[u32; 2]]> = self.pairs.pairs.chunks(PARTITION_CHUNK).collect();
        let counts: Vec<Vec<u32>> = chunks
            .par_iter()
            .map(|chunk| {
                let mut count = vec![0u32; groups];
                for p in *chunk {
                    count[group(p)] += 1;
                }
                count
            })
            .collect();
        let mut offsets = std::mem::take(&mut self.block_offsets);
        offsets.clear();
        offsets.push(0);
        for g in 0..groups {
            let in_group: u32 = counts.iter().map(|count| count[g]).sum();
            offsets.push(offsets[g] + in_group);
        }
        // the stretches, group by group and in each group chunk by chunk, handed to
        // their chunks
        let mut sorted = vec![[0u32; 2]; self.pairs.len()];
        let mut stretches: Vec<Vec<&mut [[u32; 2]]>> =
            chunks.iter().map(|_| Vec::with_capacity(groups)).collect();
        let mut rest = &mut sorted[..];
        for g in 0..groups {
            for (c, count) in counts.iter().enumerate() {
                let (stretch, tail) = std::mem::take(&mut rest).split_at_mut(count[g] as usize);
                stretches[c].push(stretch);
                rest = tail;
            }
        }
        // each pair oriented (lower id first, as the histories are kept) on its way
        let ids = &self.grains.id;
        stretches
            .into_par_iter()
            .zip(chunks.par_iter())
            .for_each(|(mut stretch, chunk)| {
                let mut cursor = vec![0usize; groups];
                for &[a, b] in *chunk {
                    let g = group(&[a, b]);
                    let swap = ids[a as usize] > ids[b as usize];
                    stretch[g][cursor[g]] = if swap { [b, a] } else { [a, b] };
                    cursor[g] += 1;
                }
            });
        self.pairs.pairs = sorted;
        offsets.truncate(blocks + 1);
        self.block_offsets = offsets;
    }
}
