//! A run split over ranks ([`Simulation::split_over`]): each rank steps the grains of
//! its brick of a [`ProcessGrid`] ("owned") with copies of the grains of other ranks
//! that its grains may touch before the next rebuild ("ghosts").
//!
//! - **Ghosts.** At a rebuild a grain is sent to every other rank whose brick lies
//!   within its own reach `2 R_i + skin` (the by-size rule of LAMMPS's `reduce/multi`):
//!   so every rank holds, of each of its grains, every partner at least as large. The
//!   smaller partners of a large grain owned elsewhere are then found by the rank that
//!   owns them (it holds the large grain as a ghost) and sent to the large grain's rank
//!   in a second round. Every pair with an owned grain therefore meets on the rank of
//!   each of its grains, and is computed there (on both ranks when they differ): no
//!   force travels back, and a pair's history is advanced on each of its ranks, from
//!   the same values to the same bits.
//! - **Each step.** After the first half of a step every ghost takes its owner's
//!   position, velocity and spin; the skin check's measures are the maxima over all
//!   ranks, so every rank rebuilds at the same steps.
//! - **Rebuilds.** Grains move to the rank of the brick they are in, with their wall
//!   histories; a pair history goes to the ranks of both its grains; then the ghosts
//!   are sent anew.
//! - **Bits.** Summed by partner ([`Summation::ByPartner`], set before the split), a
//!   grain's force depends only on its contacts: the trajectory is bitwise the same on
//!   any number of ranks and threads. Summed by block, each rank sums its grains' pairs
//!   in its own storage order, which depends on the rank count: the trajectory then
//!   differs between rank counts in the last bits (and, a dense flow being chaotic,
//!   more as it goes on), as LAMMPS's does.

use crate::decomposition::{ProcessGrid, Transport, distance_to_brick};
use crate::domain::WallSide;
use crate::error::{BlowUpCause, CoreError};
use crate::grains::Grains;
use crate::history::id_index;
use crate::integrator::Integrator;
use crate::law::{PairLaw, WallLaw};
use crate::neighbor::{NeighborFinder, PairList};
use crate::sim::{Simulation, Summation};
use crate::snapshot::{ContactList, PairContact, Snapshot, WallContact};
use crate::vector::Vec3;
use serde::{Deserialize, Serialize};

/// Values of a ghost refreshed at every step: position, velocity, spin.
const REFRESHED: usize = 9;

/// What a rank of a split run keeps besides its grains.
pub(crate) struct Split {
    pub(crate) link: Box<dyn Transport>,
    pub(crate) grid: ProcessGrid,
    /// Grains `0..owned` are this rank's; the others are ghosts.
    pub(crate) owned: usize,
    /// Per rank: the owned grains sent to it as ghosts, in the order it stores them.
    send: Vec<Vec<u32>>,
    /// Per rank: the ghosts it sends here, in its order of `send`.
    receive: Vec<Vec<u32>>,
    /// The largest radius of the whole system (every rank's skin check uses it).
    pub(crate) largest_radius: f64,
    outgoing: Vec<Vec<f64>>,
    incoming: Vec<Vec<f64>>,
    /// What this rank sent so far.
    pub(crate) sent: Traffic,
}

impl Split {
    /// Every rank's `mine`, by rank, on every rank (an all-gather; collective),
    /// counted with the per-step traffic.
    fn all_gather(&mut self, mine: Vec<u8>) -> Vec<Vec<u8>> {
        let me = self.link.rank();
        let outgoing: Vec<Vec<u8>> = (0..self.link.ranks())
            .map(|r| if r == me { Vec::new() } else { mine.clone() })
            .collect();
        for out in outgoing.iter().filter(|o| !o.is_empty()) {
            self.sent.refresh_bytes += out.len() as u64;
            self.sent.refresh_messages += 1;
        }
        let mut all = self.link.exchange_bytes(&outgoing);
        all[me] = mine;
        all
    }

    /// Every rank's wall load terms `(wall, grain id, force z)` in place of this
    /// rank's `terms`, on every rank (collective).
    pub(crate) fn share_load_terms(&mut self, terms: &mut Vec<(u8, u64, f64)>) {
        let mut mine = Vec::with_capacity(terms.len() * 17);
        for &(wall, id, f) in terms.iter() {
            mine.push(wall);
            mine.extend_from_slice(&id.to_le_bytes());
            mine.extend_from_slice(&f.to_bits().to_le_bytes());
        }
        terms.clear();
        for bytes in self.all_gather(mine) {
            for t in bytes.chunks_exact(17) {
                terms.push((t[0], word(&t[1..9]), f64::from_bits(word(&t[9..17]))));
            }
        }
    }

    /// Every rank's owned `(id, value)` pairs, on every rank (collective).
    pub(crate) fn share_by_id(&mut self, mine: &[(u64, f64)]) -> Vec<(u64, f64)> {
        let mut bytes = Vec::with_capacity(mine.len() * 16);
        for &(id, v) in mine {
            bytes.extend_from_slice(&id.to_le_bytes());
            bytes.extend_from_slice(&v.to_bits().to_le_bytes());
        }
        self.all_gather(bytes)
            .iter()
            .flat_map(|b| b.chunks_exact(16))
            .map(|t| (word(&t[..8]), f64::from_bits(word(&t[8..]))))
            .collect()
    }
}

/// A little-endian `u64` from 8 bytes.
fn word(b: &[u8]) -> u64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(b);
    u64::from_le_bytes(w)
}

/// What a rank of a split run sent to the others so far: bytes and messages that
/// carried any (a rank sends nothing to the ranks whose bricks are beyond its grains'
/// reach), at each step's ghost refresh and at the rebuilds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Traffic {
    /// Ghost refreshes (one per step).
    pub refreshes: u64,
    /// Bytes of the refreshes.
    pub refresh_bytes: u64,
    /// Non-empty messages of the refreshes.
    pub refresh_messages: u64,
    /// Rebuilds.
    pub rebuilds: u64,
    /// Bytes of the rebuilds (grains moving, histories, both rounds of ghosts).
    pub rebuild_bytes: u64,
    /// Non-empty messages of the rebuilds.
    pub rebuild_messages: u64,
}

impl std::fmt::Debug for Split {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Split")
            .field("rank", &self.link.rank())
            .field("grid", &self.grid)
            .field("owned", &self.owned)
            .finish_non_exhaustive()
    }
}

/// One grain as it travels between ranks (forces are not sent: a rebuild is followed
/// by a force evaluation).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct GrainRecord {
    id: u64,
    grain_type: u32,
    radius: f64,
    mass: f64,
    inverse_inertia: f64,
    position: Vec3,
    velocity: Vec3,
    spin: Vec3,
    force: Vec3,
    torque: Vec3,
}

impl GrainRecord {
    fn of(g: &Grains, i: usize) -> Self {
        Self {
            id: g.id[i],
            grain_type: g.grain_type[i],
            radius: g.radius[i],
            mass: g.mass[i],
            inverse_inertia: g.inverse_inertia[i],
            position: g.position[i],
            velocity: g.velocity[i],
            spin: g.spin[i],
            force: g.force[i],
            torque: g.torque[i],
        }
    }

    fn push_to(&self, g: &mut Grains) {
        g.id.push(self.id);
        g.grain_type.push(self.grain_type);
        g.radius.push(self.radius);
        g.mass.push(self.mass);
        g.inverse_inertia.push(self.inverse_inertia);
        g.position.push(self.position);
        g.velocity.push(self.velocity);
        g.spin.push(self.spin);
        g.force.push(self.force);
        g.torque.push(self.torque);
    }
}

/// A pair contact as it travels to rank 0: the grains' ids instead of indices.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct PairRecord {
    i: u64,
    j: u64,
    branch: Vec3,
    overlap: f64,
    normal_force: Vec3,
    tangential_force: Vec3,
}

/// A wall contact as it travels to rank 0.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct WallRecord {
    grain: u64,
    side: WallSide,
    branch: Vec3,
    overlap: f64,
    normal_force: Vec3,
    tangential_force: Vec3,
}

/// A blow-up report as it travels between ranks: the cause (as its index), what was
/// found, the grains' ids and the hint.
type BlowUpReport = (u8, String, Vec<u64>, String);

/// What one rank sends another at a rebuild: grains that move there, and histories.
#[derive(Debug, Serialize, Deserialize)]
#[serde(bound = "")]
struct Parcel<H: crate::law::ContactHistory, WH: crate::law::ContactHistory> {
    grains: Vec<GrainRecord>,
    pairs: Vec<(u64, u64, H)>,
    walls: Vec<(u64, u8, WH)>,
}

impl<H: crate::law::ContactHistory, WH: crate::law::ContactHistory> Default for Parcel<H, WH> {
    fn default() -> Self {
        Self {
            grains: Vec::new(),
            pairs: Vec::new(),
            walls: Vec::new(),
        }
    }
}

fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    postcard::to_stdvec(value).expect("an engine record serializes")
}

fn decode<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<T, CoreError> {
    postcard::from_bytes(bytes)
        .map_err(|e| CoreError::InconsistentLengths(format!("a message between ranks: {e}")))
}

/// The grains `keep` of `g`, in that order.
fn select(g: &Grains, keep: &[usize]) -> Grains {
    let mut out = Grains::with_capacity(keep.len());
    for &i in keep {
        GrainRecord::of(g, i).push_to(&mut out);
    }
    out
}

fn find(index: &[(u64, u32)], id: u64) -> Option<usize> {
    index
        .binary_search_by_key(&id, |&(x, _)| x)
        .ok()
        .map(|k| index[k].1 as usize)
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> Simulation<P, W, N, I> {
    /// Splits the run over the ranks of `link`, one brick of `grid` each: every rank
    /// calls this with the same whole system (read from the same study or checkpoint),
    /// keeps the grains of its brick and fetches its ghosts. From then on every rank
    /// steps together (each step is collective) in the engine's order of summation:
    /// set [`Summation::ByPartner`] first and the trajectory is bitwise that of one
    /// rank summing by partner, on any rank count; by block it is faster, and differs
    /// between rank counts in the last bits. The engine's own re-ordering is replaced
    /// by the rank's (its grains in the spatial order at every rebuild, when one is
    /// set).
    ///
    /// Refused: a grid of another size than the ranks. An energy tally is summed over
    /// the ranks in fixed point (the same bits on any rank count). A wall
    /// driven by a load has its load summed over every rank's grains in the order of
    /// their ids, so it moves alike on every rank.
    pub fn split_over(
        &mut self,
        link: Box<dyn Transport>,
        grid: ProcessGrid,
    ) -> Result<(), CoreError> {
        if grid.ranks() != link.ranks() {
            return Err(CoreError::InvalidSetting {
                key: "ranks",
                value: grid.ranks() as f64,
                allowed: "a process grid of as many bricks as there are MPI ranks",
            });
        }
        if self.split.is_some() {
            return Err(CoreError::InvalidSetting {
                key: "ranks",
                value: link.ranks() as f64,
                allowed: "one split per run (this one is split already)",
            });
        }
        if self.needs_rebuild || self.reference_positions.len() != self.grains.len() {
            self.rebuild_now()?;
        }
        let pairs = self.pair_history.keyed(&self.pairs, &self.grains.id);
        let walls = self.keyed_wall_histories(self.grains.len());
        let me = link.rank();
        let largest_radius = self.grains.max_radius();
        let keep: Vec<usize> = (0..self.grains.len())
            .filter(|&i| grid.rank_of(self.grains.position[i], &self.domain) == me)
            .collect();
        let owned = select(&self.grains, &keep);
        let ranks = link.ranks();
        self.split = Some(Box::new(Split {
            link,
            grid,
            owned: owned.len(),
            send: vec![Vec::new(); ranks],
            receive: vec![Vec::new(); ranks],
            largest_radius,
            outgoing: vec![Vec::new(); ranks],
            incoming: vec![Vec::new(); ranks],
            sent: Traffic::default(),
        }));
        let ids = id_index(&owned.id);
        let pairs = pairs
            .into_iter()
            .filter(|&(a, b, _)| find(&ids, a).is_some() || find(&ids, b).is_some())
            .collect();
        let walls = walls
            .into_iter()
            .filter(|&(id, _, _)| find(&ids, id).is_some())
            .collect();
        self.settle(owned, pairs, walls)?;
        // the contacts of the last evaluation on the new lists (the wall forces too),
        // as a restored engine has them; grain forces and histories stay as they are
        if self.forces_current {
            self.evaluate_again();
        }
        Ok(())
    }

    /// Whether the run is split over ranks.
    pub fn is_split(&self) -> bool {
        self.split.is_some()
    }

    /// This rank and the number of ranks (`(0, 1)` for a run not split).
    pub fn rank(&self) -> (usize, usize) {
        self.split
            .as_ref()
            .map_or((0, 1), |s| (s.link.rank(), s.link.ranks()))
    }

    /// How many of [`grains`](Self::grains) this rank owns: the first ones (all of
    /// them unless split; the rest are ghosts).
    pub fn owned(&self) -> usize {
        self.split.as_ref().map_or(self.grains.len(), |s| s.owned)
    }

    /// What this rank sent to the others so far (nothing unless split).
    pub fn traffic(&self) -> Traffic {
        self.split
            .as_ref()
            .map_or_else(Traffic::default, |s| s.sent)
    }

    /// Ghosts this rank holds (0 unless split).
    pub fn ghosts(&self) -> usize {
        self.grains.len() - self.owned()
    }

    /// Every rank's owned grains, sorted by id, at rank 0 (`None` on the others; the
    /// grains themselves when not split). Collective.
    pub fn gather_grains(&mut self) -> Option<Grains> {
        let Some(split) = self.split.as_mut() else {
            return Some(self.grains.clone());
        };
        let mine: Vec<GrainRecord> = (0..split.owned)
            .map(|i| GrainRecord::of(&self.grains, i))
            .collect();
        let parts = split.link.gather_bytes(&encode(&mine));
        if split.link.rank() != 0 {
            return None;
        }
        let mut all: Vec<GrainRecord> = Vec::with_capacity(parts.len());
        for part in parts {
            let records: Vec<GrainRecord> = decode(&part).ok()?;
            all.extend(records);
        }
        all.sort_unstable_by_key(|r| r.id);
        let mut g = Grains::with_capacity(all.len());
        for r in &all {
            r.push_to(&mut g);
        }
        Some(g)
    }

    /// Calls `f` at rank 0 with a snapshot of the whole system in a fixed order: every
    /// rank's owned grains sorted by id, and every contact once (a pair with the grain
    /// of the lower id listed first, the pairs sorted by their ids, the wall contacts
    /// by grain and wall), so that whatever `f` sums it sums in the same order on any
    /// number of ranks. Collective; `None` on the other ranks. A run not split gives
    /// the same canonical snapshot when it sums by partner (and the engine's own,
    /// [`with_snapshot`](Self::with_snapshot), when it sums by block).
    pub fn with_gathered_snapshot<T>(&mut self, f: impl FnOnce(&Snapshot<'_>) -> T) -> Option<T> {
        if self.split.is_none() && self.summation == Summation::ByBlock {
            return Some(self.with_snapshot(f));
        }
        let ghost_half_step = self.ghost_half_step();
        let contacts = self.contacts_with(ghost_half_step.as_deref());
        let owned = self.owned();
        let ids = &self.grains.id;
        // a pair on two ranks is sent by the rank of its lower id's grain
        let pairs: Vec<PairRecord> = contacts
            .pairs
            .iter()
            .filter(|c| (c.i as usize) < owned)
            .map(|c| PairRecord {
                i: ids[c.i as usize],
                j: ids[c.j as usize],
                branch: c.branch,
                overlap: c.overlap,
                normal_force: c.normal_force,
                tangential_force: c.tangential_force,
            })
            .collect();
        let walls: Vec<WallRecord> = contacts
            .walls
            .iter()
            .map(|c| WallRecord {
                grain: ids[c.grain as usize],
                side: c.side,
                branch: c.branch,
                overlap: c.overlap,
                normal_force: c.normal_force,
                tangential_force: c.tangential_force,
            })
            .collect();
        let (grains, mut pairs, mut walls) = if self.split.is_some() {
            let grains = self.gather_grains();
            let split = self.split.as_mut()?;
            let parts = split.link.gather_bytes(&encode(&(pairs, walls)));
            let grains = grains?;
            let (mut all_pairs, mut all_walls) = (Vec::new(), Vec::new());
            for part in parts {
                let (p, w): (Vec<PairRecord>, Vec<WallRecord>) = decode(&part).ok()?;
                all_pairs.extend(p);
                all_walls.extend(w);
            }
            (grains, all_pairs, all_walls)
        } else {
            let mut order: Vec<usize> = (0..self.grains.len()).collect();
            order.sort_unstable_by_key(|&k| self.grains.id[k]);
            let mut grains = self.grains.clone();
            grains.permute(&order).ok()?;
            (grains, pairs, walls)
        };
        pairs.sort_unstable_by_key(|c| (c.i, c.j));
        walls.sort_unstable_by_key(|c| (c.grain, c.side == WallSide::Top));
        // (the grains are sorted by id: an id's index by binary search)
        let index = |id: u64| grains.id.binary_search(&id).ok().map(|k| k as u32);
        let mut list = ContactList::default();
        for c in &pairs {
            list.pairs.push(PairContact {
                i: index(c.i)?,
                j: index(c.j)?,
                branch: c.branch,
                overlap: c.overlap,
                normal_force: c.normal_force,
                tangential_force: c.tangential_force,
            });
        }
        for c in &walls {
            list.walls.push(WallContact {
                grain: index(c.grain)?,
                side: c.side,
                branch: c.branch,
                overlap: c.overlap,
                normal_force: c.normal_force,
                tangential_force: c.tangential_force,
            });
        }
        let snapshot = Snapshot::new(self.step, self.time, &grains, &self.domain, &list);
        Some(f(&snapshot))
    }

    /// The blow-up guard on every rank alike: when any rank's trips, every rank fails
    /// at this step, rank 0 with the report of the first rank that tripped (so that it
    /// writes it), the others with their own or a pointer to it. One maximum over the
    /// ranks per step; the reports travel only on a failure. Collective.
    pub(crate) fn check_blow_up_everywhere(&mut self) -> Result<(), CoreError> {
        let local = self.check_blow_up();
        if self.split.is_none() || !self.on_any_rank(local.is_err()) {
            return local;
        }
        let step = self.step;
        let Some(split) = self.split.as_mut() else {
            return local;
        };
        // (the report as its parts: cause, what, grains, hint)
        let mine = match &local {
            Err(CoreError::BlowUp {
                cause,
                what,
                grains,
                hint,
                ..
            }) => encode(&(*cause as u8, what.clone(), grains.clone(), hint.clone())),
            _ => Vec::new(),
        };
        let parts = split.link.gather_bytes(&mine);
        let mut first = parts
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_empty())
            .map(|(r, p)| {
                let mut bytes = encode(&(r as u64));
                bytes.extend_from_slice(p);
                bytes
            })
            .unwrap_or_default();
        split.link.broadcast_bytes(&mut first);
        let me = split.link.rank();
        let report: Option<(u64, BlowUpReport)> = postcard::take_from_bytes::<u64>(&first)
            .ok()
            .and_then(|(rank, rest)| decode(rest).ok().map(|r| (rank, r)));
        match report {
            Some((rank, _)) if rank as usize == me => local,
            Some((rank, (cause, what, grains, hint))) => Err(CoreError::BlowUp {
                step,
                cause: match cause {
                    0 => BlowUpCause::NonFinite,
                    1 => BlowUpCause::ThroughWall,
                    _ => BlowUpCause::Overlap,
                },
                what: format!("on rank {rank}: {what}"),
                grains,
                hint,
            }),
            None => local,
        }
    }

    /// Whether `flag` holds on any rank (collective; `flag` itself when not split): a
    /// decision every rank must take alike, such as stopping at a sync step.
    pub fn on_any_rank(&mut self, flag: bool) -> bool {
        let mut v = [f64::from(u8::from(flag))];
        self.max_over_ranks(&mut v);
        v[0] > 0.0
    }

    /// Rank 0's `bytes` on every rank (collective; unchanged when not split).
    pub fn broadcast_from_root(&mut self, bytes: &mut Vec<u8>) {
        if let Some(split) = self.split.as_mut() {
            split.link.broadcast_bytes(bytes);
        }
    }

    /// `values` replaced by their sums over the ranks (collective; unchanged when not
    /// split): counts of grains, ghosts, pairs or bytes of the whole run.
    pub fn sum_over_ranks(&mut self, values: &mut [u64]) {
        if let Some(split) = self.split.as_mut() {
            split.link.sum_all(values);
        }
    }

    /// Every contact history of the whole system at rank 0, keyed and sorted as
    /// [`pair_histories`](Self::pair_histories) and
    /// [`wall_histories`](Self::wall_histories) give them (a pair on two ranks once,
    /// from the rank of its lower id's grain), for a checkpoint that any number of
    /// ranks resumes. Collective; `None` on the other ranks.
    #[allow(clippy::type_complexity)]
    pub fn gather_histories(
        &mut self,
    ) -> Option<(
        Vec<(u64, u64, P::History)>,
        Vec<(u64, WallSide, W::History)>,
    )> {
        let mut pairs = self.pair_histories();
        let walls = self.wall_histories();
        let Some(split) = self.split.as_mut() else {
            return Some((pairs, walls));
        };
        let index = id_index(&self.grains.id[..split.owned]);
        pairs.retain(|&(a, _, _)| find(&index, a).is_some());
        let parts = split.link.gather_bytes(&encode(&(pairs, walls)));
        if split.link.rank() != 0 {
            return None;
        }
        let (mut all_pairs, mut all_walls) = (Vec::new(), Vec::new());
        for part in parts {
            let (p, w): (
                Vec<(u64, u64, P::History)>,
                Vec<(u64, WallSide, W::History)>,
            ) = decode(&part).ok()?;
            all_pairs.extend(p);
            all_walls.extend(w);
        }
        all_pairs.sort_unstable_by_key(|&(a, b, _)| (a, b));
        all_walls.sort_unstable_by_key(|&(id, side, _)| (id, side == WallSide::Top));
        Some((all_pairs, all_walls))
    }

    /// Ends every rank of a split run at once with `code` (after an error only this
    /// rank saw); a run not split exits.
    pub fn abort(&self, code: i32) -> ! {
        match &self.split {
            Some(s) => s.link.abort(code),
            None => std::process::exit(code),
        }
    }

    /// The live wall histories of grains `0..n`, keyed by id and wall index.
    fn keyed_wall_histories(&self, n: usize) -> Vec<(u64, u8, W::History)> {
        let empty = W::History::default();
        self.wall_candidates
            .iter()
            .zip(&self.wall_history)
            .filter(|(c, h)| **h != empty && (c.grain as usize) < n)
            .map(|(c, h)| (self.grains.id[c.grain as usize], c.wall, *h))
            .collect()
    }

    /// Every ghost's position, velocity and spin from its owner (collective; after a
    /// step's first half).
    pub(crate) fn refresh_ghosts(&mut self) {
        let Some(split) = self.split.as_mut() else {
            return;
        };
        let g = &mut self.grains;
        for (out, send) in split.outgoing.iter_mut().zip(&split.send) {
            out.clear();
            for &i in send {
                let i = i as usize;
                let (x, v, w) = (g.position[i], g.velocity[i], g.spin[i]);
                out.extend_from_slice(&[x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z]);
            }
        }
        for (inc, receive) in split.incoming.iter_mut().zip(&split.receive) {
            inc.resize(REFRESHED * receive.len(), 0.0);
        }
        split.sent.refreshes += 1;
        for out in split.outgoing.iter().filter(|o| !o.is_empty()) {
            split.sent.refresh_bytes += (out.len() * std::mem::size_of::<f64>()) as u64;
            split.sent.refresh_messages += 1;
        }
        split
            .link
            .exchange_values(&split.outgoing, &mut split.incoming);
        for (inc, receive) in split.incoming.iter().zip(&split.receive) {
            for (values, &i) in inc.chunks_exact(REFRESHED).zip(receive) {
                let i = i as usize;
                g.position[i] = Vec3::new(values[0], values[1], values[2]);
                g.velocity[i] = Vec3::new(values[3], values[4], values[5]);
                g.spin[i] = Vec3::new(values[6], values[7], values[8]);
            }
        }
    }

    /// Every ghost's half-step velocity and spin as its owner takes them back from its
    /// kicked ones ([`contacts`](Self::contacts)), so that a contact evaluated on the
    /// rank of either grain has the same bits (collective; `None` when not split).
    pub(crate) fn ghost_half_step(&mut self) -> Option<Vec<(Vec3, Vec3)>> {
        let step = self.take_back_step();
        let split = self.split.as_mut()?;
        let g = &self.grains;
        let outgoing: Vec<Vec<f64>> = split
            .send
            .iter()
            .map(|send| {
                let mut out = Vec::with_capacity(6 * send.len());
                for &i in send {
                    let i = i as usize;
                    let (v, w) = self.integrator.before_second_half(
                        step,
                        g.velocity[i],
                        g.spin[i],
                        g.load(i),
                    );
                    out.extend_from_slice(&[v.x, v.y, v.z, w.x, w.y, w.z]);
                }
                out
            })
            .collect();
        let mut incoming: Vec<Vec<f64>> = split
            .receive
            .iter()
            .map(|r| vec![0.0; 6 * r.len()])
            .collect();
        split.link.exchange_values(&outgoing, &mut incoming);
        let owned = split.owned;
        let mut half_step = vec![(Vec3::zeros(), Vec3::zeros()); g.len() - owned];
        for (inc, receive) in incoming.iter().zip(&split.receive) {
            for (x, &i) in inc.chunks_exact(6).zip(receive) {
                half_step[i as usize - owned] =
                    (Vec3::new(x[0], x[1], x[2]), Vec3::new(x[3], x[4], x[5]));
            }
        }
        Some(half_step)
    }

    /// `values` replaced by their maxima over the ranks (collective; nothing when not
    /// split). NaN is carried as +∞ (MPI's maximum does not define NaN).
    pub(crate) fn max_over_ranks(&mut self, values: &mut [f64]) {
        if let Some(split) = self.split.as_mut() {
            for v in values.iter_mut() {
                if v.is_nan() {
                    *v = f64::INFINITY;
                }
            }
            split.link.max_all(values);
        }
    }

    /// The rebuild of a split run: grains to the rank of their brick, histories to the
    /// ranks of their grains, new ghosts, new lists.
    pub(crate) fn rebuild_split(&mut self) -> Result<(), CoreError> {
        let pairs = self.pair_history.keyed(&self.pairs, &self.grains.id);
        let owned = self.owned();
        let walls = self.keyed_wall_histories(owned);
        let Some(split) = self.split.as_mut() else {
            return Ok(());
        };
        let me = split.link.rank();
        let ranks = split.link.ranks();
        let g = &self.grains;
        let owner: Vec<usize> = g
            .position
            .iter()
            .map(|&p| split.grid.rank_of(p, &self.domain))
            .collect();
        let index = id_index(&g.id);
        let mut parcels: Vec<Parcel<P::History, W::History>> =
            (0..ranks).map(|_| Parcel::default()).collect();
        let mut keep = Vec::with_capacity(owned);
        for i in 0..owned {
            if owner[i] == me {
                keep.push(i);
            } else {
                parcels[owner[i]].grains.push(GrainRecord::of(g, i));
            }
        }
        let mut kept_pairs = Vec::with_capacity(pairs.len());
        for (a, b, h) in pairs {
            // (every pair of the list joins grains this rank holds)
            let (Some(ia), Some(ib)) = (find(&index, a), find(&index, b)) else {
                continue;
            };
            let (oa, ob) = (owner[ia], owner[ib]);
            let dests = if oa == ob { [oa, usize::MAX] } else { [oa, ob] };
            for dest in dests {
                if dest == me {
                    kept_pairs.push((a, b, h));
                } else if dest < ranks {
                    parcels[dest].pairs.push((a, b, h));
                }
            }
        }
        let mut kept_walls = Vec::with_capacity(walls.len());
        for (id, w, h) in walls {
            let Some(i) = find(&index, id) else { continue };
            if owner[i] == me {
                kept_walls.push((id, w, h));
            } else {
                parcels[owner[i]].walls.push((id, w, h));
            }
        }
        let outgoing: Vec<Vec<u8>> = parcels
            .iter()
            .enumerate()
            .map(|(r, p)| if r == me { Vec::new() } else { encode(p) })
            .collect();
        split.sent.rebuilds += 1;
        count_sent(&mut split.sent, &outgoing);
        let incoming = split.link.exchange_bytes(&outgoing);
        let mut grains = select(g, &keep);
        for (r, bytes) in incoming.iter().enumerate() {
            if r == me {
                continue;
            }
            let parcel: Parcel<P::History, W::History> = decode(bytes)?;
            for record in &parcel.grains {
                record.push_to(&mut grains);
            }
            kept_pairs.extend(parcel.pairs);
            kept_walls.extend(parcel.walls);
        }
        // a history held by both old ranks of its grains arrives twice, the same bits
        kept_pairs.sort_unstable_by_key(|&(a, b, _)| (a, b));
        kept_pairs.dedup_by_key(|&mut (a, b, _)| (a, b));
        self.settle(grains, kept_pairs, kept_walls)
    }

    /// Takes `grains` as this rank's own (ordered along the spatial order when one is
    /// set), fetches the ghosts in two rounds, and builds the lists with the
    /// histories.
    fn settle(
        &mut self,
        mut grains: Grains,
        pairs: Vec<(u64, u64, P::History)>,
        walls: Vec<(u64, u8, W::History)>,
    ) -> Result<(), CoreError> {
        if let Some(order) = &self.spatial_order {
            let perm = order.order(&grains.position, &self.domain);
            grains.permute(&perm)?;
        }
        let skin = self.settings.skin;
        let Some(split) = self.split.as_mut() else {
            return Ok(());
        };
        let me = split.link.rank();
        let ranks = split.link.ranks();
        let owned = grains.len();
        let bricks: Vec<(Vec3, Vec3)> = (0..ranks)
            .map(|r| split.grid.brick(r, &self.domain))
            .collect();
        // round 1: each grain to the ranks within its own reach
        let mut send: Vec<Vec<u32>> = vec![Vec::new(); ranks];
        for i in 0..owned {
            let reach = 2.0 * grains.radius[i] + skin;
            for (r, brick) in bricks.iter().enumerate() {
                if r != me && distance_to_brick(grains.position[i], *brick, &self.domain) < reach {
                    send[r].push(i as u32);
                }
            }
        }
        let mut receive: Vec<Vec<u32>> = vec![Vec::new(); ranks];
        ghost_round(split, &mut grains, &send, &mut receive, me)?;
        // round 2: the smaller partners of the larger ghosts, to the ghosts' ranks
        let mut round = PairList::default();
        self.finder.rebuild(
            &grains.position,
            &grains.radius,
            &self.domain,
            skin,
            &mut round,
        )?;
        let mut ghost_rank = vec![usize::MAX; grains.len()];
        for (r, list) in receive.iter().enumerate() {
            for &k in list {
                ghost_rank[k as usize] = r;
            }
        }
        let mut marked: Vec<Vec<bool>> = vec![vec![false; owned]; ranks];
        for (r, list) in send.iter().enumerate() {
            for &i in list {
                marked[r][i as usize] = true;
            }
        }
        let mut second: Vec<Vec<u32>> = vec![Vec::new(); ranks];
        for &[a, b] in &round.pairs {
            let (a, b) = (a as usize, b as usize);
            let (mine, ghost) = match (a < owned, b < owned) {
                (true, false) => (a, b),
                (false, true) => (b, a),
                _ => continue,
            };
            let r = ghost_rank[ghost];
            if r < ranks && !marked[r][mine] {
                marked[r][mine] = true;
                second[r].push(mine as u32);
            }
        }
        for list in second.iter_mut() {
            list.sort_unstable();
        }
        ghost_round(split, &mut grains, &second, &mut receive, me)?;
        for (s, extra) in send.iter_mut().zip(second) {
            s.extend(extra);
        }
        split.owned = owned;
        split.send = send;
        split.receive = receive;
        // the lists over the owned grains and the ghosts, with the histories
        self.grains = grains;
        let unknown = self
            .pair_history
            .set_detached_keyed(&pairs, &self.grains.id);
        self.counters.histories_dropped += unknown as u64;
        let index = id_index(&self.grains.id[..owned]);
        self.wall_detached.clear();
        for (id, w, h) in walls {
            match find(&index, id) {
                Some(i) => self.wall_detached.push((i as u32, w, h)),
                None => self.counters.histories_dropped += 1,
            }
        }
        self.wall_detached.sort_unstable_by_key(|&(g, w, _)| (g, w));
        self.pairs.clear();
        self.wall_candidates.clear();
        self.wall_history.clear();
        self.finder.rebuild(
            &self.grains.position,
            &self.grains.radius,
            &self.domain,
            skin,
            &mut self.pairs,
        )?;
        // a pair of two ghosts is computed on the ranks that own them
        let owned = owned as u32;
        self.pairs.pairs.retain(|p| p[0] < owned || p[1] < owned);
        self.finish_lists()
    }
}

/// Counts the messages of a rebuild that carry anything (an encoded empty list is
/// one byte).
fn count_sent(sent: &mut Traffic, outgoing: &[Vec<u8>]) {
    for out in outgoing.iter().filter(|o| o.len() > 1) {
        sent.rebuild_bytes += out.len() as u64;
        sent.rebuild_messages += 1;
    }
}

/// One round of ghosts: `send[r]` (owned indices) to rank `r`; what arrives is
/// appended to `grains`, its indices added to `receive[r]` in the sender's order.
fn ghost_round(
    split: &mut Split,
    grains: &mut Grains,
    send: &[Vec<u32>],
    receive: &mut [Vec<u32>],
    me: usize,
) -> Result<(), CoreError> {
    let outgoing: Vec<Vec<u8>> = send
        .iter()
        .map(|list| {
            let records: Vec<GrainRecord> = list
                .iter()
                .map(|&i| GrainRecord::of(grains, i as usize))
                .collect();
            encode(&records)
        })
        .collect();
    count_sent(&mut split.sent, &outgoing);
    let incoming = split.link.exchange_bytes(&outgoing);
    for (r, bytes) in incoming.iter().enumerate() {
        if r == me || bytes.is_empty() {
            continue;
        }
        let records: Vec<GrainRecord> = decode(bytes)?;
        for record in &records {
            receive[r].push(grains.len() as u32);
            record.push_to(grains);
        }
    }
    Ok(())
}
