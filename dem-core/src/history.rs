//! The contact-history store: one history per candidate pair, carried across neighbor
//! rebuilds and grain re-orderings by the pairs' grains.
//!
//! The engine orients every pair so that `id_i < id_j`; a history therefore always
//! refers to the same (i, j) orientation (for Mindlin, `ξ` is the displacement of `i`
//! relative to `j`), whatever order a finder or a re-ordering produces. Across a
//! rebuild, each live history is kept under (index of its lower-id grain, id of the
//! other grain); a re-ordering remaps the index. Attaching to the new pair list is a
//! bucket lookup per pair, O(pairs), with no hashing and no sort.

use crate::law::ContactHistory;
use crate::neighbor::PairList;
use rayon::prelude::*;

/// Pairs per parallel work item of detaching and attaching (below it, one thread).
const MIN_PARALLEL_PAIRS: usize = 4096;

/// Histories aligned with a [`PairList`], plus the detached copy used across rebuilds.
#[derive(Debug, Clone, Default)]
pub struct PairHistoryStore<H> {
    /// `values[k]` is the history of pair `k` of the current list.
    pub values: Vec<H>,
    /// Live histories while detached: (index of the lower-id grain, id of the other, h).
    detached: Vec<(u32, u64, H)>,
    /// Buckets of `detached` by grain index (compressed rows), built by `bucket` (or
    /// by `attach`), which moves the histories out of `detached` into them.
    bucket_offsets: Vec<u32>,
    bucket_entries: Vec<(u64, H)>,
    lost_last_attach: usize,
}

impl<H: ContactHistory> PairHistoryStore<H> {
    /// An empty store.
    pub fn new() -> Self {
        Self {
            values: Vec::new(),
            detached: Vec::new(),
            bucket_offsets: Vec::new(),
            bucket_entries: Vec::new(),
            lost_last_attach: 0,
        }
    }

    /// Moves every non-default history out of the index-aligned array, keyed by its
    /// grains, so that grains may be re-ordered and the pair list rebuilt. `pairs` must
    /// be oriented (`ids[p[0]] < ids[p[1]]`), as the engine keeps them.
    pub fn detach(&mut self, pairs: &PairList, ids: &[u64]) {
        let empty = H::default();
        // in pair order, one serial pass (a parallel filter-and-collect gathers its
        // pieces in lists and copies them once more, which costs more than it saves)
        self.discard_buckets();
        self.detached.clear();
        self.detached.reserve_exact(pairs.len());
        for (pair, value) in pairs.pairs.iter().zip(&self.values) {
            if *value != empty {
                self.detached.push((pair[0], ids[pair[1] as usize], *value));
            }
        }
        self.values.clear();
    }

    /// After the grains were re-ordered: `inverse[old index] = new index` (before
    /// [`bucket`](Self::bucket)).
    pub fn remap(&mut self, inverse: &[u32]) {
        debug_assert!(
            self.bucket_offsets.is_empty(),
            "remap after bucket: the buckets are by the old indices"
        );
        for entry in self.detached.iter_mut() {
            entry.0 = inverse[entry.0 as usize];
        }
    }

    /// Sorts the detached histories into buckets by the index of their lower-id grain
    /// (`grains` grains), ready for [`attach`](Self::attach), which does it itself when
    /// this was not called. Needs only the detached histories, so a caller may do it
    /// while the new pair list is being built.
    pub fn bucket(&mut self, grains: usize) {
        let n = grains;
        self.bucket_offsets.clear();
        self.bucket_offsets.resize(n + 1, 0);
        for &(a, _, _) in &self.detached {
            self.bucket_offsets[a as usize + 1] += 1;
        }
        for i in 0..n {
            self.bucket_offsets[i + 1] += self.bucket_offsets[i];
        }
        self.bucket_entries.clear();
        self.bucket_entries.reserve_exact(self.detached.len());
        self.bucket_entries
            .resize(self.detached.len(), (u64::MAX, H::default()));
        // fill each bucket in detached order (a cursor per bucket, reusing offsets)
        for &(a, partner, h) in &self.detached {
            let slot = &mut self.bucket_offsets[a as usize];
            self.bucket_entries[*slot as usize] = (partner, h);
            *slot += 1;
        }
        // offsets now hold bucket ends; shift back to starts
        for i in (1..=n).rev() {
            self.bucket_offsets[i] = self.bucket_offsets[i - 1];
        }
        self.bucket_offsets[0] = 0;
        self.detached = Vec::new();
    }

    /// Rebuilds the index-aligned array for a new (oriented) pair list: each pair gets
    /// the history detached under its grains, or `Default` for a new pair. Returns how
    /// many detached histories found no pair (these are dropped; a contact that was
    /// touching is always a candidate, so this counts only contacts that had
    /// separated beyond the skin).
    pub fn attach(&mut self, pairs: &PairList, ids: &[u64]) -> usize {
        let n = ids.len();
        // (buckets for these grains unless `bucket` was called for them)
        if self.bucket_offsets.len() != n + 1 {
            self.bucket(n);
        }
        // every detached history is in a bucket
        let detached = self.bucket_entries.len();
        // (the list reset in parallel too)
        self.values.clear();
        self.values.par_extend(
            rayon::iter::repeat_n(H::default(), pairs.len()).with_min_len(MIN_PARALLEL_PAIRS),
        );
        if detached == 0 {
            self.lost_last_attach = 0;
            self.release_scratch();
            return 0;
        }
        let (offsets, entries) = (&self.bucket_offsets, &self.bucket_entries);
        let found: usize = pairs
            .pairs
            .par_iter()
            .zip(self.values.par_iter_mut())
            .with_min_len(MIN_PARALLEL_PAIRS)
            .map(|(pair, value)| {
                let a = pair[0] as usize;
                let partner = ids[pair[1] as usize];
                let (start, end) = (offsets[a] as usize, offsets[a + 1] as usize);
                match entries[start..end].iter().find(|(p, _)| *p == partner) {
                    Some(entry) => {
                        *value = entry.1;
                        1
                    }
                    None => 0,
                }
            })
            .sum();
        self.lost_last_attach = detached - found;
        self.release_scratch();
        self.lost_last_attach
    }

    /// Frees the buffers used only between `detach` and `attach` (between rebuilds the
    /// store holds just the aligned histories; the buffers are allocated again, at
    /// their exact size, at the next rebuild).
    fn release_scratch(&mut self) {
        self.detached = Vec::new();
        self.discard_buckets();
    }

    /// Drops the buckets of an earlier [`bucket`](Self::bucket).
    fn discard_buckets(&mut self) {
        self.bucket_offsets = Vec::new();
        self.bucket_entries = Vec::new();
    }

    /// How many histories the last [`attach`](Self::attach) dropped.
    pub fn lost_last_attach(&self) -> usize {
        self.lost_last_attach
    }

    /// The non-default histories keyed by ordered ids `(id_i, id_j)`, `id_i < id_j`,
    /// sorted by key (for checkpoints and comparisons).
    pub fn keyed(&self, pairs: &PairList, ids: &[u64]) -> Vec<(u64, u64, H)> {
        let empty = H::default();
        let mut v: Vec<(u64, u64, H)> = pairs
            .pairs
            .iter()
            .zip(&self.values)
            .filter(|(_, h)| **h != empty)
            .map(|(p, h)| (ids[p[0] as usize], ids[p[1] as usize], *h))
            .collect();
        v.sort_unstable_by_key(|&(a, b, _)| (a, b));
        v
    }

    /// Replaces the detached list with histories keyed by ids (for restoring a
    /// checkpoint before the first rebuild). Entries naming an unknown id are dropped
    /// and counted in the return value; empty (default) histories are passed over.
    pub fn set_detached_keyed(&mut self, keyed: &[(u64, u64, H)], ids: &[u64]) -> usize {
        let index = id_index(ids);
        let find = |id: u64| {
            index
                .binary_search_by_key(&id, |&(x, _)| x)
                .ok()
                .map(|pos| index[pos].1)
        };
        self.discard_buckets();
        self.detached.clear();
        let mut unknown = 0;
        // (an empty history carries nothing: it is not kept, as `detach` keeps none)
        for &(a, b, h) in keyed.iter().filter(|entry| entry.2 != H::default()) {
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            match (find(lo), find(hi)) {
                (Some(i), Some(_)) => self.detached.push((i, hi, h)),
                _ => unknown += 1,
            }
        }
        self.values.clear();
        unknown
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        self.values.capacity() * std::mem::size_of::<H>()
            + self.detached.capacity() * std::mem::size_of::<(u32, u64, H)>()
            + self.bucket_offsets.capacity() * std::mem::size_of::<u32>()
            + self.bucket_entries.capacity() * std::mem::size_of::<(u64, H)>()
    }
}

/// `(id, index)` of every grain of `ids`, sorted by id (for lookups by binary search).
pub(crate) fn id_index(ids: &[u64]) -> Vec<(u64, u32)> {
    let mut index: Vec<(u64, u32)> = ids
        .iter()
        .enumerate()
        .map(|(k, &id)| (id, k as u32))
        .collect();
    index.sort_unstable();
    index
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histories_follow_ids_across_reordering() {
        let ids = [10u64, 20, 30];
        let pairs = PairList {
            pairs: vec![[0, 1], [1, 2]],
        };
        let mut store = PairHistoryStore::<f64>::new();
        store.attach(&pairs, &ids);
        store.values[0] = 1.5;
        store.values[1] = 0.0;
        store.detach(&pairs, &ids);
        // grains re-ordered: new order is old [2, 0, 1] (ids 30, 10, 20)
        store.remap(&[1, 2, 0]);
        let ids2 = [30u64, 10, 20];
        // oriented new list: (10,20) and (10,30)
        let pairs2 = PairList {
            pairs: vec![[1, 0], [1, 2]],
        };
        let lost = store.attach(&pairs2, &ids2);
        assert_eq!(lost, 0);
        assert_eq!(store.values, vec![0.0, 1.5]);
    }

    #[test]
    fn dropped_histories_are_counted() {
        let ids = [1u64, 2];
        let pairs = PairList {
            pairs: vec![[0, 1]],
        };
        let mut store = PairHistoryStore::<f64>::new();
        store.attach(&pairs, &ids);
        store.values[0] = 2.0;
        store.detach(&pairs, &ids);
        assert_eq!(store.attach(&PairList::new(), &ids), 1);
    }

    #[test]
    fn keyed_restore_finds_pairs() {
        let ids = [5u64, 9, 7];
        let mut store = PairHistoryStore::<f64>::new();
        assert_eq!(
            store.set_detached_keyed(&[(9, 5, 3.0), (1, 2, 4.0)], &ids),
            1
        );
        let pairs = PairList {
            pairs: vec![[0, 2], [0, 1]],
        };
        assert_eq!(store.attach(&pairs, &ids), 0);
        assert_eq!(store.values, vec![0.0, 3.0]);
    }

    /// Bucketing before the new list exists (as the engine does while its finder runs)
    /// attaches the same histories and drops the same ones as letting `attach` bucket,
    /// and a second detach discards buckets of an earlier one.
    #[test]
    fn bucketing_early_attaches_the_same() {
        let ids = [4u64, 8, 15, 16, 23, 42];
        let old = PairList {
            pairs: vec![[0, 1], [0, 2], [1, 3], [2, 5], [3, 4], [4, 5]],
        };
        let new = PairList {
            pairs: vec![[4, 5], [0, 2], [0, 3], [1, 3], [2, 5]],
        };
        let values = vec![1.0, 2.0, 0.0, 4.0, 5.0, 6.0];
        let run = |early: bool| {
            let mut store = PairHistoryStore::<f64>::new();
            store.attach(&old, &ids);
            store.values = vec![9.0; old.len()];
            store.detach(&old, &ids);
            store.bucket(ids.len());
            store.values = values.clone();
            store.detach(&old, &ids);
            if early {
                store.bucket(ids.len());
            }
            let lost = store.attach(&new, &ids);
            (lost, store.values.clone())
        };
        assert_eq!(run(true), run(false));
        assert_eq!(run(true), (2, vec![6.0, 2.0, 0.0, 0.0, 4.0]));
    }
}
