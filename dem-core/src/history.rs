//! The contact-history store: one history per candidate pair, carried across neighbor
//! rebuilds and grain re-orderings by the pair's stable ids.
//!
//! The engine orients every pair so that `id_i < id_j`; a history therefore always
//! refers to the same (i, j) orientation (for Mindlin, `ξ` is the displacement of `i`
//! relative to `j`), whatever order a finder or a re-ordering produces.

use crate::law::ContactHistory;
use crate::neighbor::PairList;

/// Histories aligned with a [`PairList`], plus the keyed copy used across rebuilds.
#[derive(Debug, Clone, Default)]
pub struct PairHistoryStore<H> {
    /// `values[k]` is the history of pair `k` of the current list.
    pub values: Vec<H>,
    detached: Vec<(u64, u64, H)>,
    lost_last_attach: usize,
}

impl<H: ContactHistory> PairHistoryStore<H> {
    /// An empty store.
    pub fn new() -> Self {
        Self {
            values: Vec::new(),
            detached: Vec::new(),
            lost_last_attach: 0,
        }
    }

    /// Moves every non-default history out of the index-aligned array into a list keyed
    /// by the pair's ids, so that grains may be re-ordered and the pair list rebuilt.
    pub fn detach(&mut self, pairs: &PairList, ids: &[u64]) {
        self.detached.clear();
        let empty = H::default();
        for (pair, value) in pairs.pairs.iter().zip(&self.values) {
            if *value != empty {
                let (a, b) = (ids[pair[0] as usize], ids[pair[1] as usize]);
                self.detached.push((a.min(b), a.max(b), *value));
            }
        }
        self.detached.sort_unstable_by_key(|&(a, b, _)| (a, b));
        self.values.clear();
    }

    /// Rebuilds the index-aligned array for a new pair list: each pair gets the history
    /// detached under its ids, or `Default` for a new pair. Returns how many detached
    /// histories found no pair (these are dropped; a contact that was touching is always
    /// a candidate, so this counts only contacts that had separated beyond the skin).
    pub fn attach(&mut self, pairs: &PairList, ids: &[u64]) -> usize {
        self.values.clear();
        self.values.resize(pairs.len(), H::default());
        let mut found = 0;
        if !self.detached.is_empty() {
            for (pair, value) in pairs.pairs.iter().zip(self.values.iter_mut()) {
                let (a, b) = (ids[pair[0] as usize], ids[pair[1] as usize]);
                let key = (a.min(b), a.max(b));
                if let Ok(pos) = self
                    .detached
                    .binary_search_by_key(&key, |&(x, y, _)| (x, y))
                {
                    *value = self.detached[pos].2;
                    found += 1;
                }
            }
        }
        self.lost_last_attach = self.detached.len() - found;
        self.detached.clear();
        self.lost_last_attach
    }

    /// How many histories the last [`attach`](Self::attach) dropped.
    pub fn lost_last_attach(&self) -> usize {
        self.lost_last_attach
    }

    /// The non-default histories keyed by ordered ids `(id_i, id_j)`, sorted by key (for
    /// checkpoints and comparisons).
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

    /// Replaces the detached list (for restoring a checkpoint before the first rebuild).
    pub fn set_detached(&mut self, mut keyed: Vec<(u64, u64, H)>) {
        for entry in keyed.iter_mut() {
            if entry.0 > entry.1 {
                std::mem::swap(&mut entry.0, &mut entry.1);
            }
        }
        keyed.sort_unstable_by_key(|&(a, b, _)| (a, b));
        self.detached = keyed;
        self.values.clear();
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        self.values.capacity() * std::mem::size_of::<H>()
            + self.detached.capacity() * std::mem::size_of::<(u64, u64, H)>()
    }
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
        // grains re-ordered: 30, 10, 20; new list holds (20,10) and (30,10)
        let ids2 = [30u64, 10, 20];
        let pairs2 = PairList {
            pairs: vec![[0, 1], [1, 2]],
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
}
