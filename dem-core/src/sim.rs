//! The stepping engine: velocity Verlet with rotation in LAMMPS's order, a parallel
//! force pass that is bitwise deterministic for any thread count, Verlet-skin neighbor
//! updates and contact histories carried by stable ids.
//!
//! One step (SPEC, LAMMPS `fix nve/sphere` + `fix viscous`):
//! 1. half kick: `v += (δt/2) F/m`, `ω += (δt/2) τ/I`;
//! 2. drift: `r += δt v`, wrapped along periodic axes;
//! 3. neighbor update if any grain moved more than half the skin since the last one;
//! 4. forces with the half-step velocities: pair law, wall law, global damping `−c v`;
//! 5. half kick.
//!
//! The very first force evaluation (before step 1) does not advance contact histories.
//!
//! The force pass splits the grains into an even number of equal blocks of consecutive
//! indices ([`force_block_size`]; grains are kept in space-filling-curve order, so a
//! block is a compact region). A pair inside one block is summed straight into its two
//! grains by the task that owns the block, in pair order; a pair across blocks (8% on
//! the paper's sheared packing in 4 blocks, 18% in blocks of 1024) leaves its force and
//! torques in a slot, which each grain adds afterwards in a fixed order with its walls.
//! Neither the blocks nor any order of summation depends on the number of threads.
//!
//! Between neighbor rebuilds an inner list ([`EngineSettings::inner_skin`]) keeps the
//! pair pass to the candidates within a small gap of touching: a pass over every
//! candidate notes them, and the following steps evaluate only those until the
//! fastest grain's drift since could have closed that gap. Pairs are still visited in
//! list order, so forces, histories and sums are bitwise those without it.

use crate::domain::{Domain, Wall, WallSide};
use crate::error::CoreError;
use crate::grains::{Grains, check_permutation};
use crate::history::PairHistoryStore;
use crate::law::{
    ContactHistory, PAIR_LANES, PairBatch, PairBatchForces, PairForce, PairGeometry, PairLaw,
    StepInfo, WallForce, WallGeometry, WallLaw,
};
use crate::neighbor::{NeighborFinder, PairList, SpatialOrder};
use crate::snapshot::{ContactList, PairContact, Snapshot, WallContact};
use crate::team::{Team, part_len};
use crate::vector::{Vec3, ZERO};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Candidate pairs per chunk of the rebuild's parallel partition by force block.
const PARTITION_CHUNK: usize = 8192;
/// Wall candidates per work item of the force pass.
const WALL_CHUNK: usize = 512;
/// Candidate pairs per work item of the pass over boundary pairs (fixed, so that the
/// work split does not depend on the thread count).
const PAIR_CHUNK: usize = 1024;
/// Grains per work item of the kick-and-drift and gather passes (small enough that the
/// members finish together, large enough that handing out items costs nothing).
const GRAIN_CHUNK: usize = 512;
/// Grains per member of the step's team: smaller systems use fewer members (their
/// phases are too short to gain from a thread that first has to be scheduled).
const MIN_GRAINS_PER_MEMBER: usize = 2048;

/// How many team members a phase over `grains` grains asks for.
fn team_members(grains: usize) -> usize {
    grains.div_ceil(MIN_GRAINS_PER_MEMBER)
}
/// Grains per force block for `grains` grains and a target of `target` grains per
/// block: the grains split into an even number of blocks of at most about `target`
/// consecutive indices, all of one size (the last may be shorter). A pair whose two
/// grains lie in the same block is an interior pair, summed straight into its block's
/// grains by the task owning the block; the others are boundary pairs, whose forces
/// each grain gathers after, which costs more (a slot written, then read by both
/// grains; on the paper's system the gather took about 14 ns per boundary pair, the
/// pair pass about 21 ns per candidate). Larger blocks
/// have fewer boundary pairs; more blocks share out among more threads (an even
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

/// Settings of the stepping engine, with the paper's values as `Default` (also for the
/// fields a serialized map leaves out: a study file's `[engine]` section).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EngineSettings {
    /// Time step `δt` (paper: 1e-5).
    pub time_step: f64,
    /// Global viscous damping `c`, force `−c v_i` (paper: 0.01).
    pub global_damping: f64,
    /// Verlet skin: pairs are candidates within `R_i + R_j + skin` (LAMMPS `neighbor 0.4`).
    pub skin: f64,
    /// Re-order grains along the spatial order every this many neighbor rebuilds
    /// (0: never). Needs a [`SpatialOrder`] set with [`Simulation::set_spatial_order`].
    pub reorder_every: u32,
    /// Target grains per force block ([`force_block_size`]; default 4096: the paper's
    /// 13147 grains in 4 blocks). Results are bitwise the same for every thread count
    /// at a given value; another value sums forces in another order (the same to
    /// round-off).
    #[serde(default = "default_force_block_grains")]
    pub force_block_grains: usize,
    /// Inner skin of the screened list (length unit d; 0 turns it off): between neighbor
    /// rebuilds, every few steps the candidates within `R_i + R_j + inner_skin` are
    /// noted, and the steps until the grains could have closed that gap (half the
    /// inner skin travelled by the fastest grain) evaluate only those. The others
    /// cannot touch before then, so the forces, histories and every sum are bitwise
    /// those of evaluating every candidate. A value at or above `skin` turns it off
    /// too. Default 0.1: on the paper's sheared packing 41 of its 56 thousand
    /// candidates at skin 0.4.
    #[serde(default = "default_inner_skin")]
    pub inner_skin: f64,
    /// Blow-up guard: a step fails with [`CoreError::BlowUp`] when a pair overlap
    /// exceeds this fraction of its reduced radius `R*`, or when any force, velocity or
    /// position is not finite. A packing at the paper's pressures stays below ~0.3; a
    /// head-on Hertz impact at speed `v` reaches `δ/R*` ≈ 0.8 at v ≈ 850 (the top wall's
    /// speed at γ̇ t_col = 2.4e-2 is 5400), so the default 1.5 leaves such legitimate
    /// high-rate collisions alone and stops a run whose overlaps grow without bound.
    #[serde(default = "default_max_overlap_ratio")]
    pub max_overlap_ratio: f64,
}

fn default_max_overlap_ratio() -> f64 {
    1.5
}

fn default_force_block_grains() -> usize {
    4096
}

fn default_inner_skin() -> f64 {
    0.1
}

impl Default for EngineSettings {
    fn default() -> Self {
        Self {
            time_step: 1e-5,
            global_damping: 0.01,
            skin: 0.4,
            reorder_every: 20,
            force_block_grains: default_force_block_grains(),
            inner_skin: default_inner_skin(),
            max_overlap_ratio: default_max_overlap_ratio(),
        }
    }
}

impl EngineSettings {
    /// Checks that every setting is in range.
    pub fn validate(&self) -> Result<(), CoreError> {
        if !(self.time_step.is_finite() && self.time_step > 0.0) {
            return Err(CoreError::InvalidSetting {
                key: "time_step",
                value: self.time_step,
                allowed: "a finite value > 0",
            });
        }
        if !(self.global_damping.is_finite() && self.global_damping >= 0.0) {
            return Err(CoreError::InvalidSetting {
                key: "global_damping",
                value: self.global_damping,
                allowed: "a finite value >= 0",
            });
        }
        if self.max_overlap_ratio.is_nan() || self.max_overlap_ratio <= 0.0 {
            return Err(CoreError::InvalidSetting {
                key: "max_overlap_ratio",
                value: self.max_overlap_ratio,
                allowed: "a value > 0 (infinity disables the overlap guard)",
            });
        }
        if self.force_block_grains == 0 {
            return Err(CoreError::InvalidSetting {
                key: "force_block_grains",
                value: 0.0,
                allowed: "an integer >= 1",
            });
        }
        if !(self.skin.is_finite() && self.skin >= 0.0) {
            return Err(CoreError::InvalidSetting {
                key: "skin",
                value: self.skin,
                allowed: "a finite value >= 0",
            });
        }
        if !(self.inner_skin.is_finite() && self.inner_skin >= 0.0) {
            return Err(CoreError::InvalidSetting {
                key: "inner_skin",
                value: self.inner_skin,
                allowed: "a finite value >= 0 (0, or at least the skin, turns it off)",
            });
        }
        Ok(())
    }
}

/// Wall-clock seconds spent in each phase of the step, accumulated since the
/// simulation was built (for profiles: `dem bench` prints them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseTimes {
    /// The first half kick and drift of a step that takes them in a pass of their own:
    /// single [`step`](Simulation::step)s and the first step of each
    /// [`run`](Simulation::run) (the run's other steps take them in the last step's
    /// gather, and their time is in [`gather`](Self::gather)).
    pub integration: f64,
    /// Skin checks, neighbor rebuilds, re-ordering, history carry-over.
    pub neighbor: f64,
    /// Pair forces (interior pairs summed into their blocks' grains, boundary pairs
    /// into their slots) and, beside them in the same parallel pass, wall forces.
    pub pair: f64,
    /// Time spent on wall forces, within the pair phase (run beside the pairs, so not
    /// added again by [`total`](Self::total)).
    pub wall: f64,
    /// Per grain: its boundary pairs and walls, global damping, second half kick (and,
    /// within a [`run`](Simulation::run), the next step's first half kick and drift).
    pub gather: f64,
}

impl PhaseTimes {
    /// Sum of the phases (the wall time is part of the pair phase).
    pub fn total(&self) -> f64 {
        self.integration + self.neighbor + self.pair + self.gather
    }
}

/// Counters of what the engine did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EngineCounters {
    /// Neighbor rebuilds so far.
    pub rebuilds: u64,
    /// Re-orderings so far.
    pub reorders: u64,
    /// Histories dropped at rebuilds because their pair was no longer a candidate.
    pub histories_dropped: u64,
    /// Force evaluations that noted the inner list again
    /// ([`EngineSettings::inner_skin`]), rebuilds included.
    #[serde(default)]
    pub inner_lists: u64,
}

/// Incident pairs of every grain, in a fixed order (compressed rows).
#[derive(Debug, Clone, Default)]
struct Incidence {
    offsets: Vec<u32>,
    /// `[grain, pair_index << 1 | (1 if the grain is j)]`, grouped by grain (the
    /// grain stored too, so that the gather adds the entries of a stretch of grains in
    /// one flat loop, without a loop of random length per grain).
    entries: Vec<[u32; 2]>,
    cursor: Vec<u32>,
}

impl Incidence {
    fn build(&mut self, pairs: &[[u32; 2]], n: usize) {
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

    fn heap_bytes(&self) -> usize {
        (self.offsets.capacity() + 2 * self.entries.capacity() + self.cursor.capacity())
            * std::mem::size_of::<u32>()
    }
}

/// The inner list: which candidates of each force block and boundary chunk lie within
/// `R_i + R_j + inner_skin` ([`EngineSettings::inner_skin`]), noted by a pair pass
/// over every candidate, and how far the fastest grain may have travelled since.
#[derive(Debug, Clone)]
struct InnerList {
    /// The noted candidates of each item, from the item's first pair (indices in the
    /// item, increasing), aligned with the pair list.
    keys: Vec<u32>,
    /// How many each block, then each boundary chunk, noted.
    counts: Vec<u32>,
    /// Upper bound on any grain's displacement since the notes: the sum over the
    /// steps since of the fastest grain's drift, plus round-off (infinity when the
    /// notes are not of the current pair list and positions, NaN when some velocity
    /// was not finite).
    travel: f64,
}

impl Default for InnerList {
    fn default() -> Self {
        Self {
            keys: Vec::new(),
            counts: Vec::new(),
            travel: f64::INFINITY,
        }
    }
}

impl InnerList {
    /// Whether the notes still hold: no two grains can have closed a gap of the inner
    /// skin (each travelled less than half of it), with room for round-off in the
    /// positions of a box of coordinates up to `scale`.
    fn holds(&self, inner_skin: f64, scale: f64) -> bool {
        2.0 * self.travel + 64.0 * f64::EPSILON * scale < inner_skin
    }

    fn heap_bytes(&self) -> usize {
        (self.keys.capacity() + self.counts.capacity()) * std::mem::size_of::<u32>()
    }
}

/// What the gather needs of a boundary pair: the force on `i` and the two torques.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct PairSlot {
    force: Vec3,
    /// Torques on `i` (`[0]`) and on `j` (`[1]`).
    torque: [Vec3; 2],
}

impl PairSlot {
    const ZERO: Self = Self {
        force: ZERO,
        torque: [ZERO; 2],
    };
}

/// Where the pair pass puts what it computed for each candidate of a work item.
trait PairSink {
    /// Touching candidate `k` (index in the item): its force on `i` and its torques on
    /// `i` and `j`, handed over in pair order.
    fn touching(&mut self, k: usize, force: Vec3, torque_i: Vec3, torque_j: Vec3);
    /// Candidate `k` is apart this step (no force).
    fn apart(&mut self, k: usize);
}

/// Candidate pairs of one work item waiting for the law, up to [`PAIR_LANES`] touching
/// ones, and candidates apart waiting for their histories' reset, up to [`APART`].
/// The candidate loop writes every candidate into the next free lane and into the next
/// free place of the apart ones, and counts the lane as used only when the pair
/// touches, the place only when it does not (no branch on the contact test, which is
/// about as often true as false); the flush then computes the lanes' geometry side by
/// side, gathers their kinematics and calls the law on their histories in place.
///
/// The counts in use are the candidate loop's (passed to `offer` and `flush`).
struct PendingPairs {
    /// Each lane's pair (index in the work item) and grains.
    pair: [usize; PAIR_LANES],
    grain_i: [usize; PAIR_LANES],
    grain_j: [usize; PAIR_LANES],
    /// Minimum-image separations `r_i − r_j` and their squared lengths (the radii are
    /// in the batch).
    separation: [[f64; PAIR_LANES]; 3],
    distance_sq: [f64; PAIR_LANES],
    /// Candidates apart (indices in the work item), whose histories are reset.
    apart: [usize; APART],
    batch: PairBatch,
    out: PairBatchForces,
}

/// Candidates apart that wait for their histories' reset (see [`PendingPairs`]).
const APART: usize = 16;

impl PendingPairs {
    fn new() -> Self {
        Self {
            pair: [0; PAIR_LANES],
            grain_i: [0; PAIR_LANES],
            grain_j: [0; PAIR_LANES],
            // a harmless separation in the lanes never written (finite geometry)
            separation: [[1.0; PAIR_LANES], [0.0; PAIR_LANES], [0.0; PAIR_LANES]],
            distance_sq: [1.0; PAIR_LANES],
            apart: [0; APART],
            batch: PairBatch::default(),
            out: PairBatchForces::default(),
        }
    }

    /// Writes candidate `k` into lane `l`, the next free one of the `l` in use, and into
    /// place `m` of the apart ones, the next free one of the `m` in use (call only while
    /// a lane and a place are free); returns the lanes and places in use after, `l + 1`
    /// when `touching`, `m + 1` otherwise.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn offer(
        &mut self,
        (l, m): (usize, usize),
        k: usize,
        (i, j): (usize, usize),
        d: Vec3,
        distance_sq: f64,
        (radius_i, radius_j): (f64, f64),
        touching: bool,
    ) -> (usize, usize) {
        self.pair[l] = k;
        self.grain_i[l] = i;
        self.grain_j[l] = j;
        for a in 0..3 {
            self.separation[a][l] = d[a];
        }
        self.distance_sq[l] = distance_sq;
        self.batch.radius_i[l] = radius_i;
        self.batch.radius_j[l] = radius_j;
        self.apart[m] = k;
        (l + touching as usize, m + !touching as usize)
    }

    /// Resets the histories of the `m` candidates apart in waiting and hands them to
    /// `sink`.
    #[inline]
    fn reset_apart<H: ContactHistory>(
        &self,
        m: usize,
        histories: &mut [H],
        sink: &mut impl PairSink,
    ) {
        for &k in &self.apart[..m] {
            histories[k] = H::default();
            sink.apart(k);
        }
    }

    /// Makes lane `l`, the next free one, harmless again (after a non-finite candidate
    /// was written there), so that every lane's geometry stays finite.
    #[cold]
    fn clear_free_lane(&mut self, l: usize) {
        if l < PAIR_LANES {
            self.separation[0][l] = 1.0;
            self.separation[1][l] = 0.0;
            self.separation[2][l] = 0.0;
            self.distance_sq[l] = 1.0;
        }
    }

    /// Evaluates the `used` pending lanes (the law advances their histories in
    /// `out_pairs` in place), writes (when kept) their total forces on `i` and (when
    /// recorded) details, and hands each lane's pair, force and torques to `sink` in lane
    /// order; returns the largest overlap relative to R* among them with its pair index
    /// (from `base`).
    // (lanes are indexed across several structure-of-arrays fields at once)
    #[allow(clippy::needless_range_loop)]
    fn flush<H: ContactHistory, P: PairLaw<History = H>>(
        &mut self,
        used: usize,
        inputs: &PairInputs<'_, P>,
        base: usize,
        out_pairs: PairOutputs<'_, H>,
        sink: &mut impl PairSink,
    ) -> (f64, usize) {
        if used == 0 {
            return NO_CONTACT;
        }
        // the geometry of every lane side by side (n̂ = d (1/r), as LAMMPS)
        let b = &mut self.batch;
        let mut ratio = [0.0; PAIR_LANES];
        for l in 0..PAIR_LANES {
            let distance = self.distance_sq[l].sqrt();
            // one division for 1/r and 1/(R_i R_j): x = 1/(r R_i R_j)
            let radius_product = b.radius_i[l] * b.radius_j[l];
            let x = 1.0 / (distance * radius_product);
            let inverse = radius_product * x;
            for a in 0..3 {
                b.normal[a][l] = self.separation[a][l] * inverse;
            }
            let radius_sum = b.radius_i[l] + b.radius_j[l];
            let overlap = radius_sum - distance;
            b.distance[l] = distance;
            b.overlap[l] = overlap;
            // δ/R* = δ (R_i + R_j) / (R_i R_j)
            ratio[l] = overlap * (radius_sum * (distance * x));
        }
        // the kinematics of the lanes in use
        for l in 0..used {
            let (i, j) = (self.grain_i[l], self.grain_j[l]);
            b.mass_i[l] = inputs.mass[i];
            b.mass_j[l] = inputs.mass[j];
            let v = inputs.velocity[i] - inputs.velocity[j];
            let (wi, wj) = (inputs.spin[i], inputs.spin[j]);
            for a in 0..3 {
                b.relative_velocity[a][l] = v[a];
                b.spin_i[a][l] = wi[a];
                b.spin_j[a][l] = wj[a];
            }
        }
        b.len = used;
        let PairOutputs {
            histories,
            mut forces,
            mut details,
        } = out_pairs;
        inputs
            .law
            .force_batch(b, histories, &self.pair, &inputs.info, &mut self.out);
        let out = &self.out;
        // the largest ratio of the batch (NaN ratios, of coincident grains, are passed
        // over as by `max_ratio`), then its first lane: lanes are in increasing pair
        // order, so that is the lowest index among ties
        let mut largest = f64::NEG_INFINITY;
        for &r in &ratio[..used] {
            largest = if r > largest { r } else { largest };
        }
        let worst = match ratio[..used].iter().position(|&r| r == largest) {
            Some(l) => (largest, base + self.pair[l]),
            None => NO_CONTACT,
        };
        for l in 0..used {
            let k = self.pair[l];
            let mut f = ZERO;
            let mut ti = ZERO;
            let mut tj = ZERO;
            for a in 0..3 {
                f[a] = out.normal[a][l] + out.tangential[a][l];
                ti[a] = out.torque_i[a][l];
                tj[a] = out.torque_j[a][l];
            }
            if let Some(forces) = forces.as_deref_mut() {
                forces[k] = f;
            }
            if let Some(d) = details.as_deref_mut() {
                d[k] = out.get(l);
            }
            sink.touching(k, f, ti, tj);
        }
        worst
    }
}

/// The per-pair outputs of one work item of the pair pass, aligned with its pairs.
struct PairOutputs<'a, H> {
    histories: &'a mut [H],
    /// Total force on `i` (normal plus tangential), when kept.
    forces: Option<&'a mut [Vec3]>,
    details: Option<&'a mut [PairForce]>,
}

impl<H> PairOutputs<'_, H> {
    fn reborrow(&mut self) -> PairOutputs<'_, H> {
        PairOutputs {
            histories: self.histories,
            forces: self.forces.as_deref_mut(),
            details: self.details.as_deref_mut(),
        }
    }

    /// Splits at pair `k`.
    fn split_at(self, k: usize) -> (Self, Self) {
        let (h0, h1) = self.histories.split_at_mut(k);
        let (f0, f1) = split_option(self.forces, k);
        let (d0, d1) = split_option(self.details, k);
        (
            PairOutputs {
                histories: h0,
                forces: f0,
                details: d0,
            },
            PairOutputs {
                histories: h1,
                forces: f1,
                details: d1,
            },
        )
    }
}

/// Both parts of an optional slice split at `k`.
fn split_option<T>(v: Option<&mut [T]>, k: usize) -> (Option<&mut [T]>, Option<&mut [T]>) {
    match v {
        Some(v) => {
            let (a, b) = v.split_at_mut(k);
            (Some(a), Some(b))
        }
        None => (None, None),
    }
}

/// What the pair pass reads: the laws' inputs per grain and the box.
struct PairInputs<'a, P> {
    law: &'a P,
    info: StepInfo,
    domain: &'a Domain,
    position: &'a [Vec3],
    velocity: &'a [Vec3],
    spin: &'a [Vec3],
    radius: &'a [f64],
    mass: &'a [f64],
}

/// How a work item of the pair pass picks the candidates it evaluates (see
/// [`EngineSettings::inner_skin`]).
enum ItemScreen<'s> {
    /// Every candidate (the inner list is off).
    All,
    /// Every candidate, noting in `keys[..*count]` (indices in the item, increasing)
    /// those within `R_i + R_j + reach`, and those with a non-finite separation.
    Note {
        keys: &'s mut [u32],
        count: &'s mut u32,
        reach: f64,
    },
    /// Only the candidates noted last (the others are apart, with reset histories and
    /// zero forces, since then).
    Noted(&'s [u32]),
}

/// How every work item of one pair pass picks its candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ScreenMode {
    /// Every candidate (the inner list is off).
    All,
    /// Every candidate, noting the inner list of inner skin `.0`.
    Note(f64),
    /// The inner list's candidates only.
    Noted,
}

impl ScreenMode {
    /// The screen of one item, with its keys (as many as its pairs when the inner
    /// list is on) and its count.
    fn screen<'s>(self, keys: &'s mut [u32], count: &'s mut u32) -> ItemScreen<'s> {
        match self {
            ScreenMode::All => ItemScreen::All,
            ScreenMode::Note(reach) => ItemScreen::Note { keys, count, reach },
            ScreenMode::Noted => ItemScreen::Noted(&keys[..*count as usize]),
        }
    }
}

/// Notes the candidates of the inner list while the candidate loop passes them.
trait Noter {
    /// Candidate `k` at squared distance `r_sq`, radii summing to `radius_sum`.
    fn note(&mut self, k: usize, r_sq: f64, radius_sum: f64);
}

/// Notes nothing.
struct NoNotes;

impl Noter for NoNotes {
    #[inline(always)]
    fn note(&mut self, _: usize, _: f64, _: f64) {}
}

/// Notes the candidates within `R_i + R_j + reach` (branch-free: every candidate is
/// written at the next place, which advances only for a noted one).
struct Notes<'s> {
    keys: &'s mut [u32],
    count: usize,
    reach: f64,
}

impl Noter for Notes<'_> {
    #[inline(always)]
    fn note(&mut self, k: usize, r_sq: f64, radius_sum: f64) {
        let reach = radius_sum + self.reach;
        self.keys[self.count] = k as u32;
        // true for a non-finite separation too, so that the pass still sees it
        let noted = r_sq < reach * reach || r_sq.is_nan();
        self.count += noted as usize;
    }
}

impl<P: PairLaw> PairInputs<'_, P> {
    /// The pairs of `pairs` (global pair indices from `base`) that `screen` picks, each
    /// once: pairs apart get a zero force and a reset history; touching pairs go to the
    /// law in batches of [`PAIR_LANES`] (lanes are independent, so a pair's force does
    /// not depend on its batch) and then to `sink` in pair order. Returns the largest
    /// overlap relative to R* with its pair index (ties to the lower index).
    fn run(
        &self,
        pairs: &[[u32; 2]],
        screen: ItemScreen<'_>,
        base: usize,
        out: PairOutputs<'_, P::History>,
        sink: &mut impl PairSink,
    ) -> (f64, usize) {
        match screen {
            ItemScreen::All => self.run_keys(pairs, 0..pairs.len(), &mut NoNotes, base, out, sink),
            ItemScreen::Note { keys, count, reach } => {
                let mut notes = Notes {
                    keys: &mut keys[..pairs.len()],
                    count: 0,
                    reach,
                };
                let worst = self.run_keys(pairs, 0..pairs.len(), &mut notes, base, out, sink);
                *count = notes.count as u32;
                worst
            }
            ItemScreen::Noted(keys) => {
                let keys = keys.iter().map(|&k| k as usize);
                self.run_keys(pairs, keys, &mut NoNotes, base, out, sink)
            }
        }
    }

    /// [`run`](Self::run) over the candidates `keys` (increasing), passing each to
    /// `noter`.
    fn run_keys(
        &self,
        pairs: &[[u32; 2]],
        keys: impl Iterator<Item = usize>,
        noter: &mut impl Noter,
        base: usize,
        mut out: PairOutputs<'_, P::History>,
        sink: &mut impl PairSink,
    ) -> (f64, usize) {
        let mut worst = NO_CONTACT;
        let mut pending = PendingPairs::new();
        let (mut used, mut apart) = (0, 0);
        // (locals the loop keeps in registers; the radii cut to the positions' length,
        // so that one bounds check covers both)
        let image = self.domain.minimum_image_rule();
        let position = self.position;
        let radius = &self.radius[..position.len()];
        for k in keys {
            let pair = pairs[k];
            let (i, j) = (pair[0] as usize, pair[1] as usize);
            let d = image.apply(position[i] - position[j]);
            let (radius_i, radius_j) = (radius[i], radius[j]);
            let radius_sum = radius_i + radius_j;
            let r_sq = d.norm_squared();
            noter.note(k, r_sq, radius_sum);
            // false for a non-finite separation
            let touching = r_sq < radius_sum * radius_sum;
            // every candidate starts apart (no force); a touching pair's lane goes to
            // the law with its history, a pair apart has its history reset
            if let Some(f) = out.forces.as_deref_mut() {
                f[k] = ZERO;
            }
            if let Some(dt) = out.details.as_deref_mut() {
                dt[k] = PairForce::ZERO;
            }
            (used, apart) = pending.offer(
                (used, apart),
                k,
                (i, j),
                d,
                r_sq,
                (radius_i, radius_j),
                touching,
            );
            if r_sq.is_nan() {
                // a non-finite separation is reported as an infinite overlap
                worst = max_ratio(worst, (f64::INFINITY, base + k));
                pending.clear_free_lane(used);
            }
            if used == PAIR_LANES {
                let batch = pending.flush(used, self, base, out.reborrow(), sink);
                worst = max_ratio(worst, batch);
                used = 0;
            }
            if apart == APART {
                pending.reset_apart(apart, out.histories, sink);
                apart = 0;
            }
        }
        pending.reset_apart(apart, out.histories, sink);
        max_ratio(worst, pending.flush(used, self, base, out.reborrow(), sink))
    }

    /// The interior pairs of one force block (global pair indices from `pair_lo`),
    /// summed in pair order into the block's grains (the first at `grain_lo`), which
    /// start from zero.
    #[allow(clippy::too_many_arguments)]
    fn block(
        &self,
        pairs: &[[u32; 2]],
        screen: ItemScreen<'_>,
        pair_lo: usize,
        out: PairOutputs<'_, P::History>,
        force: &mut [Vec3],
        torque: &mut [Vec3],
        grain_lo: usize,
    ) -> (f64, usize) {
        force.fill(ZERO);
        torque.fill(ZERO);
        let mut sums = BlockSums {
            pairs,
            grain_lo,
            force,
            torque,
        };
        self.run(pairs, screen, pair_lo, out, &mut sums)
    }
}

/// The sums of a force block's grains, to which its interior pairs add their forces
/// and torques in pair order.
struct BlockSums<'a> {
    pairs: &'a [[u32; 2]],
    /// The block's first grain.
    grain_lo: usize,
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
}

impl PairSink for BlockSums<'_> {
    #[inline(always)]
    fn touching(&mut self, k: usize, f: Vec3, ti: Vec3, tj: Vec3) {
        let (i, j) = (
            self.pairs[k][0] as usize - self.grain_lo,
            self.pairs[k][1] as usize - self.grain_lo,
        );
        self.force[i] += f;
        self.force[j] -= f;
        self.torque[i] += ti;
        self.torque[j] += tj;
    }

    #[inline(always)]
    fn apart(&mut self, _: usize) {}
}

/// The slots of a chunk of boundary pairs, one per candidate: the force and torques of
/// a touching one, zero for one apart. Each candidate's slot is written whenever the
/// pass evaluates it; a candidate the inner list passes over was apart (so written
/// zero) when the list was noted, and still is: no slot needs clearing beforehand.
struct BoundarySlots<'a>(&'a mut [PairSlot]);

impl PairSink for BoundarySlots<'_> {
    #[inline(always)]
    fn touching(&mut self, k: usize, force: Vec3, ti: Vec3, tj: Vec3) {
        self.0[k] = PairSlot {
            force,
            torque: [ti, tj],
        };
    }

    #[inline(always)]
    fn apart(&mut self, k: usize) {
        self.0[k] = PairSlot::ZERO;
    }
}

/// One work item of the force pass.
enum Work<'a, H, WH> {
    /// The interior pairs of force block `block`, summed into its grains.
    Block {
        block: usize,
        pairs: &'a [[u32; 2]],
        screen: ItemScreen<'a>,
        out: PairOutputs<'a, H>,
        force: &'a mut [Vec3],
        torque: &'a mut [Vec3],
    },
    /// Boundary pairs `chunk · PAIR_CHUNK ..` (from the first boundary pair), into
    /// their slots.
    Boundary {
        chunk: usize,
        pairs: &'a [[u32; 2]],
        screen: ItemScreen<'a>,
        out: PairOutputs<'a, H>,
        slots: &'a mut [PairSlot],
    },
    /// Wall candidates, into their wall slots.
    Walls {
        candidates: &'a [WallCandidate],
        histories: &'a mut [WH],
        forces: &'a mut [WallForce],
    },
}

/// The work items of the force pass in a fixed order: the blocks (largest items
/// first), the boundary chunks, the wall chunks; each item owns its part of the
/// outputs.
struct WorkItems<'a, H, WH> {
    /// Grains per force block.
    block_size: usize,
    offsets: &'a [u32],
    block: usize,
    blocks: usize,
    interior_pairs: &'a [[u32; 2]],
    interior_out: Option<PairOutputs<'a, H>>,
    /// How the items pick their candidates, with the inner list's keys (aligned with
    /// the pairs) and the count of each block's and each boundary chunk's.
    mode: ScreenMode,
    interior_keys: &'a mut [u32],
    boundary_keys: &'a mut [u32],
    block_counts: &'a mut [u32],
    chunk_counts: &'a mut [u32],
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
    chunk: usize,
    boundary_pairs: &'a [[u32; 2]],
    boundary_out: Option<PairOutputs<'a, H>>,
    slots: &'a mut [PairSlot],
    wall_candidates: &'a [WallCandidate],
    wall_history: &'a mut [WH],
    wall_forces: &'a mut [WallForce],
}

impl<'a, H, WH> WorkItems<'a, H, WH> {
    /// Splits off the front: the blocks up to `end_block`, the next `chunks` boundary
    /// chunks and the next `wall_chunks` wall chunks.
    fn split_front(&mut self, end_block: usize, chunks: usize, wall_chunks: usize) -> Self {
        let pairs = (self.offsets[end_block] - self.offsets[self.block]) as usize;
        let (interior_pairs, rest) = self.interior_pairs.split_at(pairs);
        self.interior_pairs = rest;
        let (interior_out, rest) = split_outputs(self.interior_out.take(), pairs);
        self.interior_out = rest;
        let interior_keys = take_front(&mut self.interior_keys, pairs);
        let block_counts = take_front(&mut self.block_counts, end_block - self.block);
        let grains = (end_block - self.block) * self.block_size;
        let force = take_front(&mut self.force, grains);
        let torque = take_front(&mut self.torque, grains);
        let len = (chunks * PAIR_CHUNK).min(self.boundary_pairs.len());
        let (boundary_pairs, rest) = self.boundary_pairs.split_at(len);
        self.boundary_pairs = rest;
        let (boundary_out, rest) = split_outputs(self.boundary_out.take(), len);
        self.boundary_out = rest;
        let boundary_keys = take_front(&mut self.boundary_keys, len);
        let chunk_counts = take_front(&mut self.chunk_counts, chunks);
        let slots = take_front(&mut self.slots, len);
        let len = (wall_chunks * WALL_CHUNK).min(self.wall_candidates.len());
        let (wall_candidates, rest) = self.wall_candidates.split_at(len);
        self.wall_candidates = rest;
        let wall_history = take_front(&mut self.wall_history, len);
        let wall_forces = take_front(&mut self.wall_forces, len);
        let front = Self {
            block_size: self.block_size,
            offsets: self.offsets,
            block: self.block,
            blocks: end_block,
            interior_pairs,
            interior_out,
            mode: self.mode,
            interior_keys,
            boundary_keys,
            block_counts,
            chunk_counts,
            force,
            torque,
            chunk: self.chunk,
            boundary_pairs,
            boundary_out,
            slots,
            wall_candidates,
            wall_history,
            wall_forces,
        };
        self.block = end_block;
        self.chunk += chunks;
        front
    }
}

/// The first `n` elements (at most all) of `rest`, split off its front.
fn take_front<'a, T>(rest: &mut &'a mut [T], n: usize) -> &'a mut [T] {
    let all = std::mem::take(rest);
    let (front, tail) = all.split_at_mut(n.min(all.len()));
    *rest = tail;
    front
}

/// Both parts of optional outputs split at `k`.
fn split_outputs<H>(
    out: Option<PairOutputs<'_, H>>,
    k: usize,
) -> (Option<PairOutputs<'_, H>>, Option<PairOutputs<'_, H>>) {
    match out {
        Some(out) => {
            let (a, b) = out.split_at(k);
            (Some(a), Some(b))
        }
        None => (None, None),
    }
}

impl<'a, H, WH> Iterator for WorkItems<'a, H, WH> {
    type Item = Work<'a, H, WH>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.block < self.blocks {
            let block = self.block;
            self.block += 1;
            let len = (self.offsets[block + 1] - self.offsets[block]) as usize;
            let (pairs, rest) = self.interior_pairs.split_at(len);
            self.interior_pairs = rest;
            let (out, rest) = self.interior_out.take()?.split_at(len);
            self.interior_out = Some(rest);
            let keys = take_front(&mut self.interior_keys, len);
            let count = take_front(&mut self.block_counts, 1).first_mut()?;
            let force = take_front(&mut self.force, self.block_size);
            let torque = take_front(&mut self.torque, self.block_size);
            return Some(Work::Block {
                block,
                pairs,
                screen: self.mode.screen(keys, count),
                out,
                force,
                torque,
            });
        }
        if !self.boundary_pairs.is_empty() {
            let chunk = self.chunk;
            self.chunk += 1;
            let len = self.boundary_pairs.len().min(PAIR_CHUNK);
            let (pairs, rest) = self.boundary_pairs.split_at(len);
            self.boundary_pairs = rest;
            let (out, rest) = self.boundary_out.take()?.split_at(len);
            self.boundary_out = Some(rest);
            let keys = take_front(&mut self.boundary_keys, len);
            let count = take_front(&mut self.chunk_counts, 1).first_mut()?;
            let slots = take_front(&mut self.slots, len);
            return Some(Work::Boundary {
                chunk,
                pairs,
                screen: self.mode.screen(keys, count),
                out,
                slots,
            });
        }
        if !self.wall_candidates.is_empty() {
            let len = self.wall_candidates.len().min(WALL_CHUNK);
            let (candidates, rest) = self.wall_candidates.split_at(len);
            self.wall_candidates = rest;
            let histories = take_front(&mut self.wall_history, len);
            let forces = take_front(&mut self.wall_forces, len);
            return Some(Work::Walls {
                candidates,
                histories,
                forces,
            });
        }
        None
    }
}

/// The first half of a velocity-Verlet step, grain by grain: kick, drift, and the
/// skin check's displacement measure.
#[derive(Clone, Copy)]
struct Drift<'a> {
    dt: f64,
    half_dt: f64,
    domain: &'a Domain,
    /// Every grain's position at the last rebuild (none before the first, or when
    /// the grains changed since).
    reference: Option<&'a [Vec3]>,
}

impl<'a> Drift<'a> {
    /// The reference positions when there is one for each of `grains` grains.
    fn references(reference: &'a [Vec3], grains: usize) -> Option<&'a [Vec3]> {
        (reference.len() == grains).then_some(reference)
    }

    /// The half kick by `(force, torque, mass, inverse_inertia)` and the drift of one
    /// grain (position wrapped into the box); returns its squared speed.
    #[inline(always)]
    fn kick_and_drift(
        &self,
        x: &mut Vec3,
        v: &mut Vec3,
        w: &mut Vec3,
        (force, torque, mass, inverse_inertia): (Vec3, Vec3, f64, f64),
    ) -> f64 {
        // (on copies in registers: the compiler would otherwise load the stored
        // velocity back for its norm, a load that straddles two stores)
        let velocity = *v + velocity_kick(force, self.half_dt, mass);
        *v = velocity;
        *w += spin_kick(torque, self.half_dt, inverse_inertia);
        let mut position = *x + velocity * self.dt;
        self.domain.wrap(&mut position);
        *x = position;
        velocity.norm_squared()
    }

    /// Squared displacement of grain `i` at `x` from its reference position (infinity
    /// without references).
    #[inline(always)]
    fn displacement_sq(&self, x: &Vec3, i: usize) -> f64 {
        match self.reference {
            Some(r) => self.domain.minimum_image(*x - r[i]).norm_squared(),
            None => f64::INFINITY,
        }
    }

    /// The half kick and drift of a chunk of grains, the first at index `lo`
    /// (`kicks`: their forces, torques, masses and inverse inertias), measuring their
    /// displacements when `measure`; the chunk's part of a [`Drifted`].
    #[inline(always)]
    fn chunk(
        self,
        lo: usize,
        (position, velocity, spin): (&mut [Vec3], &mut [Vec3], &mut [Vec3]),
        (force, torque, mass, inverse_inertia): (&[Vec3], &[Vec3], &[f64], &[f64]),
        measure: bool,
    ) -> Drifted {
        let mut moved_sq: f64 = 0.0;
        let mut fastest_sq = Largest::default();
        let grains = position.iter_mut().zip(velocity).zip(spin);
        for (k, ((x, v), w)) in grains.enumerate() {
            let i = lo + k;
            let kick = (force[k], torque[k], mass[i], inverse_inertia[i]);
            fastest_sq.add(self.kick_and_drift(x, v, w, kick));
            // (the same for every grain of the pass: a branch always predicted)
            if measure {
                moved_sq = moved_sq.max(self.displacement_sq(x, i));
            }
        }
        Drifted {
            moved_sq,
            fastest_sq: fastest_sq.get(),
            measured: measure,
        }
    }
}

/// What a pass of first half kicks and drifts measured.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Drifted {
    /// The largest squared displacement from the reference positions (0 when not
    /// `measured`).
    moved_sq: f64,
    /// The largest squared speed after the kick (NaN when some velocity is not
    /// finite).
    fastest_sq: f64,
    /// Whether the displacements were measured.
    measured: bool,
}

impl Drifted {
    /// Nothing drifted yet (the identity of [`combine`](Self::combine)).
    fn none(measured: bool) -> Self {
        Self {
            moved_sq: 0.0,
            fastest_sq: 0.0,
            measured,
        }
    }

    /// Two parts of one pass together (exactly associative and commutative).
    fn combine(self, other: Self) -> Self {
        Self {
            moved_sq: self.moved_sq.max(other.moved_sq),
            fastest_sq: nan_max(self.fastest_sq, other.fastest_sq),
            measured: self.measured,
        }
    }
}

/// The velocity change of a half kick, `(δt/2) F/m` (one expression everywhere, so
/// that taking a kick back is exact to round-off).
#[inline(always)]
fn velocity_kick(force: Vec3, half_dt: f64, mass: f64) -> Vec3 {
    force * (half_dt / mass)
}

/// The spin change of a half kick, `(δt/2) τ/I`.
#[inline(always)]
fn spin_kick(torque: Vec3, half_dt: f64, inverse_inertia: f64) -> Vec3 {
    torque * (half_dt * inverse_inertia)
}

/// No touching pair (the neutral element of [`max_ratio`]).
const NO_CONTACT: (f64, usize) = (f64::NEG_INFINITY, usize::MAX);

/// A grain close enough to a wall to touch it before the next neighbor rebuild.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WallCandidate {
    /// Grain index.
    pub grain: u32,
    /// Index of the wall in [`Domain::walls`].
    pub wall: u8,
}

/// A grain system stepped in time with a pair law `P`, a wall law `W` and a neighbor
/// finder `N`.
///
/// Memory is proportional to the grains and to the candidate pairs: per pair, the
/// indices, the history and (unless [`set_keep_pair_forces`](Self::set_keep_pair_forces)
/// is off) the total force; per boundary pair (grains in different force blocks) a slot
/// with its force and two torques and two incidence entries; per grain near a wall,
/// one wall slot. Full per-pair force details
/// ([`PairForce`], normal and tangential apart) are kept only when asked for with
/// [`set_record_details`](Self::set_record_details).
pub struct Simulation<P: PairLaw, W: WallLaw, N: NeighborFinder> {
    grains: Grains,
    domain: Domain,
    pair_law: P,
    wall_law: W,
    finder: N,
    settings: EngineSettings,
    spatial_order: Option<Box<dyn SpatialOrder>>,
    step: u64,
    time: f64,
    pairs: PairList,
    pair_history: PairHistoryStore<P::History>,
    /// Total force on `i` of every interior pair at the last evaluation (aligned with
    /// `pairs`), when kept (boundary pairs keep theirs in their slots).
    pair_force: Vec<Vec3>,
    keep_pair_forces: bool,
    /// `block_offsets[b]..block_offsets[b + 1]` are the interior pairs of force block
    /// `b`; the boundary pairs follow, from `block_offsets[blocks]`.
    block_offsets: Vec<u32>,
    /// Force and torques of every boundary pair.
    boundary_slots: Vec<PairSlot>,
    record_details: bool,
    details: Vec<PairForce>,
    /// Incident boundary pairs of every grain.
    incidence: Incidence,
    /// The inner list ([`EngineSettings::inner_skin`]).
    inner: InnerList,
    wall_candidates: Vec<WallCandidate>,
    wall_history: Vec<W::History>,
    wall_forces: Vec<WallForce>,
    /// `wall_offsets[i]..wall_offsets[i+1]` are grain `i`'s wall candidates.
    wall_offsets: Vec<u32>,
    wall_detached: Vec<(u32, u8, W::History)>,
    reference_positions: Vec<Vec3>,
    /// Upper bound on any grain's displacement from its reference position: the
    /// fastest grain's drifts since the last rebuild summed, plus round-off (infinity
    /// when not known, NaN after a non-finite velocity).
    travel: f64,
    /// Speed of the fastest grain at the last drift.
    last_speed: f64,
    needs_rebuild: bool,
    forces_current: bool,
    /// Whether the second half kick followed the last force evaluation.
    kicked: bool,
    counters: EngineCounters,
    /// Largest relative change of a box length by [`Simulation::deform`] since the last
    /// rebuild (affine remaps change pair distances without moving grains relative to
    /// the reference positions).
    affine_strain: f64,
    /// Largest pair search distance `2 R_max + skin` at the last rebuild.
    max_search_distance: f64,
    /// Grains per force block of the current lists.
    block_size: usize,
    times: PhaseTimes,
    /// Largest overlap over R* at the last evaluation, with its pair index.
    worst_overlap: (f64, usize),
    /// Lowest index of a grain with a non-finite force, torque, velocity or spin at the
    /// last evaluation (`usize::MAX`: none).
    first_non_finite: usize,
    /// The threads of the step's phases (as many as the rayon pool the simulation is
    /// stepped in).
    team: Team,
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder> Simulation<P, W, N> {
    /// Builds a simulation after validating the grains, the box and the settings.
    /// Positions along periodic axes are wrapped into the box.
    pub fn new(
        mut grains: Grains,
        domain: Domain,
        pair_law: P,
        wall_law: W,
        finder: N,
        settings: EngineSettings,
    ) -> Result<Self, CoreError> {
        grains.validate()?;
        grains.shrink_to_fit();
        domain.validate()?;
        settings.validate()?;
        if domain.walls.len() > usize::from(u8::MAX) {
            return Err(CoreError::InvalidDomain("more than 255 walls".into()));
        }
        for p in grains.position.iter_mut() {
            domain.wrap(p);
        }
        domain.check_inside(&grains.id, &grains.position)?;
        Ok(Self {
            grains,
            domain,
            pair_law,
            wall_law,
            finder,
            settings,
            spatial_order: None,
            step: 0,
            time: 0.0,
            pairs: PairList::new(),
            pair_history: PairHistoryStore::new(),
            pair_force: Vec::new(),
            keep_pair_forces: true,
            block_offsets: Vec::new(),
            boundary_slots: Vec::new(),
            record_details: false,
            details: Vec::new(),
            incidence: Incidence::default(),
            inner: InnerList::default(),
            wall_candidates: Vec::new(),
            wall_history: Vec::new(),
            wall_forces: Vec::new(),
            wall_offsets: Vec::new(),
            wall_detached: Vec::new(),
            reference_positions: Vec::new(),
            travel: f64::INFINITY,
            last_speed: 0.0,
            needs_rebuild: true,
            forces_current: false,
            kicked: false,
            counters: EngineCounters::default(),
            affine_strain: 0.0,
            max_search_distance: 0.0,
            block_size: 1,
            times: PhaseTimes::default(),
            worst_overlap: (f64::NEG_INFINITY, usize::MAX),
            first_non_finite: usize::MAX,
            team: Team::new(rayon::current_num_threads()),
        })
    }

    /// The grains.
    pub fn grains(&self) -> &Grains {
        &self.grains
    }

    /// Mutable access to the grains. Marks the neighbor list and the forces stale: the
    /// next step rebuilds and re-evaluates forces first (without advancing histories).
    pub fn grains_mut(&mut self) -> &mut Grains {
        self.needs_rebuild = true;
        self.forces_current = false;
        &mut self.grains
    }

    /// The box.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// Replaces the box (for example to change walls), after validation. Marks the
    /// neighbor list and forces stale. Wall histories are kept for walls on the same
    /// side.
    pub fn set_domain(&mut self, domain: Domain) -> Result<(), CoreError> {
        domain.validate()?;
        self.detach_all();
        // keep wall histories by side
        let old_sides: Vec<WallSide> = self.domain.walls.iter().map(|w| w.side).collect();
        let new_index = |side: WallSide| domain.walls.iter().position(|w| w.side == side);
        self.wall_detached = self
            .wall_detached
            .iter()
            .filter_map(|&(g, w, h)| new_index(old_sides[w as usize]).map(|k| (g, k as u8, h)))
            .collect();
        self.wall_detached.sort_unstable_by_key(|&(g, w, _)| (g, w));
        self.domain = domain;
        for p in self.grains.position.iter_mut() {
            self.domain.wrap(p);
        }
        self.rebuild_lists()?;
        self.forces_current = false;
        Ok(())
    }

    /// Sets the velocity of the wall on one side (no effect on geometry).
    pub fn set_wall_velocity(&mut self, side: WallSide, velocity: Vec3) {
        for w in self.domain.walls.iter_mut().filter(|w| w.side == side) {
            w.velocity = velocity;
        }
    }

    /// The pair law.
    pub fn pair_law(&self) -> &P {
        &self.pair_law
    }

    /// The wall law.
    pub fn wall_law(&self) -> &W {
        &self.wall_law
    }

    /// The neighbor finder.
    pub fn finder(&self) -> &N {
        &self.finder
    }

    /// The engine settings.
    pub fn settings(&self) -> &EngineSettings {
        &self.settings
    }

    /// Changes the settings (validated). Marks the neighbor list stale when the skin
    /// changes.
    pub fn set_settings(&mut self, settings: EngineSettings) -> Result<(), CoreError> {
        settings.validate()?;
        if settings.skin != self.settings.skin {
            self.needs_rebuild = true;
        }
        if settings.inner_skin != self.settings.inner_skin {
            self.inner.travel = f64::INFINITY;
        }
        self.settings = settings;
        Ok(())
    }

    /// Sets the ordering used for re-ordering grains every `reorder_every` rebuilds.
    pub fn set_spatial_order(&mut self, order: Option<Box<dyn SpatialOrder>>) {
        self.spatial_order = order;
    }

    /// Keeps (on, the default) or stops keeping the total force of every pair at each
    /// evaluation. Off, only pairs across force blocks keep theirs (in the slots the
    /// gather reads), which saves 24 bytes per candidate pair, and
    /// [`contacts`](Self::contacts) evaluates the contact forces again from the state
    /// when asked (exact to round-off after a step; see there).
    pub fn set_keep_pair_forces(&mut self, on: bool) {
        if on == self.keep_pair_forces {
            return;
        }
        self.keep_pair_forces = on;
        if on {
            self.pair_force.resize(self.interior_pairs(), ZERO);
            self.refresh_pair_forces();
        } else {
            self.pair_force = Vec::new();
        }
    }

    /// Keeps (or stops keeping) the full [`PairForce`] of every candidate pair at each
    /// force evaluation, for [`pair_forces`](Self::pair_forces). Off by default: it
    /// costs memory and bandwidth.
    pub fn set_record_details(&mut self, on: bool) {
        if on == self.record_details {
            return;
        }
        self.record_details = on;
        if !on {
            self.details = Vec::new();
        } else {
            self.details.resize(self.pairs.len(), PairForce::ZERO);
            self.refresh_pair_forces();
        }
    }

    /// Steps taken so far.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Simulated time so far.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Sets the step counter and time (for restoring a checkpoint).
    pub fn set_clock(&mut self, step: u64, time: f64) {
        self.step = step;
        self.time = time;
    }

    /// What the engine has done so far.
    pub fn counters(&self) -> EngineCounters {
        self.counters
    }

    /// Seconds spent per phase so far.
    pub fn phase_times(&self) -> PhaseTimes {
        self.times
    }

    /// Resets the phase timers.
    pub fn reset_phase_times(&mut self) {
        self.times = PhaseTimes::default();
    }

    /// The current candidate pair list (oriented: `id[p[0]] < id[p[1]]`).
    pub fn pair_list(&self) -> &PairList {
        &self.pairs
    }

    /// Candidate pairs whose grains lie in different force blocks
    /// ([`force_block`](Self::force_block) consecutive grains: their forces are
    /// gathered per grain after the pair pass; the others are summed by the task owning
    /// their block).
    pub fn boundary_pairs(&self) -> usize {
        self.pairs.len() - self.interior_pairs()
    }

    /// Grains per force block of the current lists ([`force_block_size`] of the grain
    /// count and `force_block_grains` at the last rebuild).
    pub fn force_block(&self) -> usize {
        self.block_size
    }

    /// Pairs inside one force block: they come first in the pair list.
    fn interior_pairs(&self) -> usize {
        self.block_offsets.last().map_or(0, |&b| b as usize)
    }

    /// The current wall candidates (grains within `R + skin` of a wall).
    pub fn wall_candidates(&self) -> &[WallCandidate] {
        &self.wall_candidates
    }

    /// Whether forces and torques in the grains are those of the current state.
    pub fn forces_current(&self) -> bool {
        self.forces_current
    }

    /// Forces a neighbor rebuild before the next force evaluation.
    pub fn request_rebuild(&mut self) {
        self.needs_rebuild = true;
    }

    /// The first force evaluation of a run (LAMMPS's setup): rebuilds the neighbor list
    /// if needed and computes forces without advancing contact histories. Called by
    /// [`step`](Self::step) when forces are stale.
    pub fn setup(&mut self) -> Result<(), CoreError> {
        if self.needs_rebuild {
            self.rebuild_now()?;
        }
        self.compute_forces(false, false, false);
        self.forces_current = true;
        self.kicked = false;
        self.check_blow_up()
    }

    /// One velocity-Verlet step. Fails with [`CoreError::BlowUp`] (the state is then
    /// not usable) when a value turns non-finite or an overlap exceeds the guard.
    pub fn step(&mut self) -> Result<(), CoreError> {
        self.run_until_rebuilds(1, u64::MAX).map(|_| ())
    }

    /// Whether the next drift must measure every grain's displacement for the skin
    /// check, the skin left and the round-off slack of a drift: the check needs the
    /// displacements only once the bound on them, the fastest grain's drifts summed,
    /// could reach the limit (this step's drift is taken as at most twice the last
    /// one's; when it is not, a separate pass measures them), or when there are no
    /// reference positions to measure from (every displacement is then infinite).
    fn drift_check(&self) -> (bool, f64, f64) {
        let dt = self.settings.time_step;
        let skin_left = self.settings.skin - self.affine_strain * self.max_search_distance;
        let limit = 0.5 * skin_left;
        let slack = 8.0 * f64::EPSILON * self.coordinate_scale();
        let predicted = self.travel + 2.0 * self.last_speed * dt + slack;
        let unreferenced = self.reference_positions.len() != self.grains.len();
        let measure = predicted >= limit || predicted.is_nan() || unreferenced;
        (measure, skin_left, slack)
    }

    /// One step; `drifted`: the first half kick and drift already taken (by the last
    /// step's gather, with what it measured). With `more` steps to come and the
    /// rebuild counter below `rebuilds` after this step's rebuild check, this step's
    /// gather also takes the next step's first half kick and drift and returns what it
    /// measured (unless the overlap guard trips).
    fn advance(
        &mut self,
        drifted: Option<Drifted>,
        more: bool,
        rebuilds: u64,
    ) -> Result<Option<Drifted>, CoreError> {
        if drifted.is_none() && !self.forces_current {
            self.setup()?;
        }
        let t0 = Instant::now();
        let dt = self.settings.time_step;
        let (planned, skin_left, slack) = self.drift_check();
        let limit = 0.5 * skin_left;
        let drifted = match drifted {
            Some(d) => d,
            None => self.kick_and_drift(planned),
        };
        let t1 = Instant::now();
        self.times.integration += (t1 - t0).as_secs_f64();
        // no grain moved farther than the fastest one's drift (plus the round-off of a
        // position update and a wrap)
        self.last_speed = drifted.fastest_sq.sqrt();
        let drift = self.last_speed * dt + slack;
        self.inner.travel += drift;
        self.travel += drift;
        let moved_too_far = if self.travel < limit {
            false
        } else if drifted.measured {
            drifted.moved_sq > limit * limit
        } else {
            self.largest_displacement_sq() > limit * limit
        };
        if self.needs_rebuild || skin_left <= 0.0 || moved_too_far {
            self.rebuild_now()?;
        }
        self.times.neighbor += t1.elapsed().as_secs_f64();
        let fuse = more && self.counters.rebuilds < rebuilds;
        let next = self.compute_forces(true, true, fuse);
        self.kicked = true;
        self.step += 1;
        self.time += self.settings.time_step;
        self.check_blow_up()?;
        Ok(next)
    }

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
    fn check_blow_up(&self) -> Result<(), CoreError> {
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

    /// `n` steps (the same state, bit for bit, as `n` calls of [`step`](Self::step);
    /// faster, since each step's gather also takes the next step's first half kick
    /// and drift, one pass over the grains instead of two).
    pub fn run(&mut self, n: u64) -> Result<(), CoreError> {
        self.run_until_rebuilds(n, u64::MAX).map(|_| ())
    }

    /// Up to `n` steps as [`run`](Self::run), stopping early after the step whose
    /// neighbor rebuild brings [`EngineCounters::rebuilds`] to `rebuilds` (for a
    /// caller that acts between steps after some rebuilds, as re-ordering the grains);
    /// returns the steps taken. On an error the steps taken are in
    /// [`step_count`](Self::step_count); after a [`CoreError::BlowUp`] the state is
    /// not usable (its failed step may be followed by the next one's half kick and
    /// drift).
    pub fn run_until_rebuilds(&mut self, n: u64, rebuilds: u64) -> Result<u64, CoreError> {
        let mut drifted = None;
        for done in 1..=n {
            drifted = self.advance(drifted, done < n, rebuilds)?;
            if drifted.is_none() && (done == n || self.counters.rebuilds >= rebuilds) {
                return Ok(done);
            }
        }
        Ok(n)
    }

    /// Makes the team as large as the rayon pool the simulation is used in now (the
    /// thread count is set by the caller's pool, e.g. `dem --threads`).
    fn ensure_team(&mut self) {
        let threads = rayon::current_num_threads();
        if self.team.threads() != threads {
            self.team = Team::new(threads);
        }
    }

    /// First half kick and drift in a pass of their own, measuring displacements for
    /// the skin check when `measure`.
    fn kick_and_drift(&mut self, measure: bool) -> Drifted {
        self.ensure_team();
        let dt = self.settings.time_step;
        let half_dt = 0.5 * dt;
        let domain = &self.domain;
        let Grains {
            position,
            velocity,
            spin,
            force,
            torque,
            mass,
            inverse_inertia,
            ..
        } = &mut self.grains;
        let (force, torque, mass, inverse_inertia) = (&*force, &*torque, &*mass, &*inverse_inertia);
        let drift = Drift {
            dt,
            half_dt,
            domain,
            reference: Drift::references(&self.reference_positions, position.len()),
        };
        let c = GRAIN_CHUNK;
        let items = position.len().div_ceil(c);
        let members = team_members(position.len());
        let (mut position, mut velocity, mut spin) =
            (&mut position[..], &mut velocity[..], &mut spin[..]);
        let mut first = 0;
        let split_off = |part: usize, parts: usize| {
            let count = part_len(items, part, parts);
            let grains = count * c;
            let x = take_front(&mut position, grains);
            let v = take_front(&mut velocity, grains);
            let w = take_front(&mut spin, grains);
            let base = first;
            first += count;
            x.chunks_mut(c)
                .zip(v.chunks_mut(c))
                .zip(w.chunks_mut(c))
                .enumerate()
                .map(move |(k, item)| (base + k, item))
        };
        self.team.fold_parts(
            members,
            split_off,
            Drifted::none(measure),
            |(b, ((position, velocity), spin))| {
                let (lo, hi) = (b * c, b * c + position.len());
                let kicks = (
                    &force[lo..hi],
                    &torque[lo..hi],
                    &mass[..],
                    &inverse_inertia[..],
                );
                drift.chunk(lo, (position, velocity, spin), kicks, measure)
            },
            Drifted::combine,
        )
    }

    /// Velocities and spins, for thermostats and minimizers that act between steps.
    /// Unlike [`grains_mut`](Self::grains_mut) this keeps the neighbor list and forces
    /// (velocity-dependent forces are re-evaluated at the next step as usual).
    pub fn kinematics_mut(&mut self) -> (&mut [Vec3], &mut [Vec3]) {
        (&mut self.grains.velocity, &mut self.grains.spin)
    }

    /// Forces and torques of the last evaluation with the velocities and spins to
    /// change, for minimizers that steer the velocities by the forces between steps
    /// (as [`kinematics_mut`](Self::kinematics_mut), without copying the forces).
    pub fn forces_and_kinematics_mut(&mut self) -> (&[Vec3], &[Vec3], &mut [Vec3], &mut [Vec3]) {
        let g = &mut self.grains;
        (&g.force, &g.torque, &mut g.velocity, &mut g.spin)
    }

    /// Scales the box about its lower corner by `scale` per axis and remaps every
    /// position affinely (as LAMMPS `fix deform … remap x`); walls move with the z
    /// bounds. Velocities are not changed. The neighbor list is kept while the affine
    /// change of pair distances stays within the skin (a change along z rebuilds).
    pub fn deform(&mut self, scale: Vec3) -> Result<(), CoreError> {
        if scale.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(CoreError::InvalidSetting {
                key: "deform scale",
                value: scale.iter().copied().fold(f64::NAN, f64::min),
                allowed: "finite factors > 0",
            });
        }
        let lo = self.domain.lo;
        let mut domain = self.domain.clone();
        for k in 0..3 {
            domain.hi[k] = lo[k] + (self.domain.hi[k] - lo[k]) * scale[k];
        }
        for w in domain.walls.iter_mut() {
            w.z = lo.z + (w.z - lo.z) * scale.z;
        }
        domain.validate()?;
        let remap = |p: &mut Vec3| {
            for k in 0..3 {
                p[k] = lo[k] + (p[k] - lo[k]) * scale[k];
            }
        };
        for p in self.grains.position.iter_mut() {
            remap(p);
            domain.wrap(p);
        }
        for p in self.reference_positions.iter_mut() {
            remap(p);
            domain.wrap(p);
        }
        self.domain = domain;
        let strain = scale.iter().map(|s| (s - 1.0).abs()).fold(0.0, f64::max);
        self.affine_strain += strain;
        // gaps changed by the remap: the inner list is noted again, and displacements
        // from the (remapped) reference positions are measured until the next rebuild
        self.inner.travel = f64::INFINITY;
        self.travel = f64::INFINITY;
        if scale.z != 1.0 {
            self.needs_rebuild = true;
        }
        Ok(())
    }

    /// Moves every live history out of the index-aligned arrays (before a re-ordering
    /// or a new list).
    fn detach_all(&mut self) {
        self.pair_history.detach(&self.pairs, &self.grains.id);
        self.detach_walls();
    }

    /// Moves the live wall histories out, keyed by grain and wall.
    fn detach_walls(&mut self) {
        self.wall_detached.clear();
        let empty = W::History::default();
        for (c, h) in self.wall_candidates.iter().zip(&self.wall_history) {
            if *h != empty {
                self.wall_detached.push((c.grain, c.wall, *h));
            }
        }
    }

    /// Rebuilds the candidate pair list (re-ordering grains first when due), carrying
    /// contact histories. The pair forces of the last evaluation are evaluated again
    /// for the new list, so [`contacts`](Self::contacts) still describes it (grain
    /// forces, torques and histories are kept as they were).
    pub fn rebuild(&mut self) -> Result<(), CoreError> {
        self.rebuild_now()?;
        self.refresh_pair_forces();
        Ok(())
    }

    /// The rebuild inside a step (the forces are computed right after).
    fn rebuild_now(&mut self) -> Result<(), CoreError> {
        let reorder_due = self.settings.reorder_every > 0
            && self.counters.rebuilds % u64::from(self.settings.reorder_every) == 0;
        if reorder_due {
            if let Some(order) = &self.spatial_order {
                let perm = order.order(&self.grains.position, &self.domain);
                self.detach_all();
                self.apply_permutation(&perm)?;
                self.counters.reorders += 1;
                return self.rebuild_lists();
            }
        }
        // the grains keep their order: the histories are detached and sorted into
        // their buckets while the finder builds the new list (neither reads what the
        // other writes), so the serial detach overlaps the finder's serial binning
        self.detach_walls();
        let n = self.grains.len();
        let mut fresh = PairList::default();
        let Simulation {
            finder,
            grains,
            domain,
            settings,
            pairs,
            pair_history,
            ..
        } = &mut *self;
        let (found, ()) = rayon::join(
            || {
                finder.rebuild(
                    &grains.position,
                    &grains.radius,
                    domain,
                    settings.skin,
                    &mut fresh,
                )
            },
            || {
                pair_history.detach(pairs, &grains.id);
                pair_history.bucket(n);
            },
        );
        found?;
        self.pairs = fresh;
        self.finish_lists()
    }

    /// Re-orders the grains now (`order[k]` is the old index of new grain `k`), carrying
    /// ids and every history; the neighbor list is rebuilt.
    pub fn reorder(&mut self, order: &[usize]) -> Result<(), CoreError> {
        check_permutation(order, self.grains.len())?;
        self.detach_all();
        self.apply_permutation(order)?;
        self.counters.reorders += 1;
        self.rebuild_lists()?;
        self.refresh_pair_forces();
        Ok(())
    }

    /// After a rebuild outside a step: evaluates the pair and wall forces of the new
    /// lists again (the state is the one the last evaluation saw), keeping grain
    /// forces, torques and every history, so the contacts stay those of the last
    /// evaluation. Nothing to do before the first evaluation.
    ///
    /// The evaluation saw the half-step velocities; when the second half kick has been
    /// applied since, they are taken back (`v − (δt/2) F/m`, `ω − (δt/2) τ/I`, exact to
    /// round-off) for the re-evaluation, then the current ones restored.
    fn refresh_pair_forces(&mut self) {
        // without kept forces, contacts are evaluated from the state when asked
        if !self.forces_current || !(self.keep_pair_forces || self.record_details) {
            return;
        }
        let saved_force = self.grains.force.clone();
        let saved_torque = self.grains.torque.clone();
        let saved_pair = self.pair_history.values.clone();
        let saved_wall = self.wall_history.clone();
        let saved_kinematics = self.kicked.then(|| {
            let g = &mut self.grains;
            let kept = (g.velocity.clone(), g.spin.clone());
            let half_dt = 0.5 * self.settings.time_step;
            for i in 0..g.len() {
                g.velocity[i] -= velocity_kick(g.force[i], half_dt, g.mass[i]);
                g.spin[i] -= spin_kick(g.torque[i], half_dt, g.inverse_inertia[i]);
            }
            kept
        });
        self.compute_forces(false, false, false);
        self.grains.force = saved_force;
        self.grains.torque = saved_torque;
        self.pair_history.values = saved_pair;
        self.wall_history = saved_wall;
        if let Some((v, w)) = saved_kinematics {
            self.grains.velocity = v;
            self.grains.spin = w;
        }
    }

    /// Permutes the grains and remaps the detached histories (call after `detach_all`).
    fn apply_permutation(&mut self, perm: &[usize]) -> Result<(), CoreError> {
        self.grains.permute(perm)?;
        let mut inverse = vec![0u32; perm.len()];
        for (new, &old) in perm.iter().enumerate() {
            inverse[old] = new as u32;
        }
        self.pair_history.remap(&inverse);
        for entry in self.wall_detached.iter_mut() {
            entry.0 = inverse[entry.0 as usize];
        }
        self.wall_detached.sort_unstable_by_key(|&(g, w, _)| (g, w));
        if self.reference_positions.len() == perm.len() {
            let old = std::mem::take(&mut self.reference_positions);
            self.reference_positions = perm.iter().map(|&k| old[k]).collect();
        }
        Ok(())
    }

    /// Orients every pair (lower id first) and orders the pair list by force block: the
    /// interior pairs of block 0, of block 1, …, then the boundary pairs, each group in
    /// the finder's order; sets `block_offsets`. A counting sort over fixed chunks of
    /// the finder's list, in parallel: each chunk counts its pairs per group, and then
    /// writes them into its own stretch of each group (the stretches in chunk order), so
    /// the list is the serial sort's whatever the threads.
    fn partition_pairs(&mut self, n: usize) {
        let size = force_block_size(n, self.settings.force_block_grains);
        self.block_size = size;
        let blocks = n.div_ceil(size).max(1);
        let groups = blocks + 1;
        // each grain's block from a table filled block by block, not an integer
        // division for each grain of every pair in both passes (on the paper's system
        // the partition took 0.41 ms instead of 0.55)
        let mut block_of = vec![0u32; n];
        for (b, grains) in block_of.chunks_mut(size).enumerate() {
            grains.fill(b as u32);
        }
        let group = |p: &[u32; 2]| {
            let (a, b) = (block_of[p[0] as usize], block_of[p[1] as usize]);
            if a == b { a as usize } else { blocks }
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

    /// Builds the pair list, wall candidates, incidence and buffers from the current
    /// positions, attaching the detached histories.
    fn rebuild_lists(&mut self) -> Result<(), CoreError> {
        self.finder.rebuild(
            &self.grains.position,
            &self.grains.radius,
            &self.domain,
            self.settings.skin,
            &mut self.pairs,
        )?;
        self.finish_lists()
    }

    /// Everything a rebuild derives from the finder's new pair list: orientation and
    /// force blocks, histories attached, incidence, slots, wall candidates, references.
    fn finish_lists(&mut self) -> Result<(), CoreError> {
        self.finder.release_memory();
        let n = self.grains.len();
        self.partition_pairs(n);
        let lost = self.pair_history.attach(&self.pairs, &self.grains.id);
        self.counters.histories_dropped += lost as u64;
        let boundary = self.interior_pairs();
        self.incidence.build(&self.pairs.pairs[boundary..], n);
        self.pair_force.clear();
        if self.keep_pair_forces {
            self.pair_force.resize(boundary, ZERO);
        }
        self.boundary_slots.clear();
        self.boundary_slots
            .resize(self.pairs.len() - boundary, PairSlot::ZERO);
        let items =
            self.block_offsets.len() - 1 + (self.pairs.len() - boundary).div_ceil(PAIR_CHUNK);
        self.inner.counts.clear();
        self.inner.counts.resize(items, 0);
        if !self.inner_list_on() {
            self.inner.keys = Vec::new();
        }
        // (the keys are sized by the next pass, which notes them)
        self.inner.travel = f64::INFINITY;
        trim(&mut self.pairs.pairs);
        trim(&mut self.pair_force);
        trim(&mut self.boundary_slots);
        trim(&mut self.pair_history.values);
        trim(&mut self.incidence.entries);
        if self.record_details {
            self.details.clear();
            self.details.resize(self.pairs.len(), PairForce::ZERO);
        }
        // walls: candidates in grain order, histories merged by (grain, wall)
        let reach = self.settings.skin;
        self.wall_candidates.clear();
        self.wall_offsets.clear();
        self.wall_offsets.reserve(n + 1);
        self.wall_offsets.push(0);
        for i in 0..n {
            let z = self.grains.position[i].z;
            let r = self.grains.radius[i];
            for (w, wall) in self.domain.walls.iter().enumerate() {
                if wall.signed_distance(z) < r + reach {
                    self.wall_candidates.push(WallCandidate {
                        grain: i as u32,
                        wall: w as u8,
                    });
                }
            }
            self.wall_offsets.push(self.wall_candidates.len() as u32);
        }
        self.wall_history.clear();
        self.wall_history
            .resize(self.wall_candidates.len(), W::History::default());
        let mut cursor = 0;
        for &(g, w, h) in &self.wall_detached {
            while cursor < self.wall_candidates.len()
                && (
                    self.wall_candidates[cursor].grain,
                    self.wall_candidates[cursor].wall,
                ) < (g, w)
            {
                cursor += 1;
            }
            if cursor < self.wall_candidates.len()
                && self.wall_candidates[cursor].grain == g
                && self.wall_candidates[cursor].wall == w
            {
                self.wall_history[cursor] = h;
            } else {
                self.counters.histories_dropped += 1;
            }
        }
        self.wall_detached.clear();
        self.wall_forces.clear();
        self.wall_forces
            .resize(self.wall_candidates.len(), WallForce::ZERO);
        self.reference_positions.clone_from(&self.grains.position);
        self.travel = 0.0;
        self.needs_rebuild = false;
        self.counters.rebuilds += 1;
        self.affine_strain = 0.0;
        self.max_search_distance = 2.0 * self.grains.max_radius() + self.settings.skin;
        Ok(())
    }

    /// Pair forces (interior pairs summed into their block's grains, boundary pairs
    /// into their slots), wall forces into the wall slots, then every grain adds its
    /// boundary pairs and walls in a fixed order (plus global damping) and, when
    /// `kick`, takes the second half kick. With `then_drift` too (and the overlap
    /// guard not tripped), each grain then takes the next step's first half kick and
    /// drift (as [`kick_and_drift`](Self::kick_and_drift), measuring displacements
    /// when [`drift_check`](Self::drift_check) asks) and returns what it measured.
    fn compute_forces(
        &mut self,
        advance_history: bool,
        kick: bool,
        then_drift: bool,
    ) -> Option<Drifted> {
        let info = StepInfo {
            dt: self.settings.time_step,
            advance_history,
        };
        self.ensure_team();
        let members = team_members(self.grains.len());
        let t0 = Instant::now();
        // the inner list: noted again (in this pass over every candidate) when the
        // grains may have closed its gap since the last notes
        let mode = if !self.inner_list_on() {
            ScreenMode::All
        } else if self
            .inner
            .holds(self.settings.inner_skin, self.coordinate_scale())
        {
            ScreenMode::Noted
        } else {
            self.inner.keys.resize(self.pairs.len(), 0);
            trim(&mut self.inner.keys);
            ScreenMode::Note(self.settings.inner_skin)
        };
        // the lists (blocks, incidence, slots) come from a rebuild for these grains
        debug_assert_eq!(
            self.block_offsets.len(),
            self.grains.len().div_ceil(self.block_size).max(1) + 1
        );
        // 1. every candidate pair once and every wall candidate once, as work items
        //    handed to the team's members as they become free: the force blocks'
        //    interior pairs summed into their grains (one item per block, in pair
        //    order), then the boundary pairs in fixed chunks into their slots, then
        //    the wall candidates in fixed chunks into their wall slots. No item
        //    depends on the thread count, nor does any sum. The largest overlap
        //    relative to R* is reduced with its pair index (ties broken by the lower
        //    index), which does not depend on the order of the items either.
        let Grains {
            position,
            velocity,
            spin,
            radius,
            mass,
            force,
            torque,
            ..
        } = &mut self.grains;
        let inputs = PairInputs {
            law: &self.pair_law,
            info,
            domain: &self.domain,
            position,
            velocity,
            spin,
            radius,
            mass,
        };
        let blocks = self.block_offsets.len() - 1;
        let boundary = self.block_offsets[blocks] as usize;
        let (interior_pairs, boundary_pairs) = self.pairs.pairs.split_at(boundary);
        let (interior_out, boundary_out) = PairOutputs {
            histories: &mut self.pair_history.values,
            forces: self.keep_pair_forces.then_some(&mut self.pair_force[..]),
            details: self.record_details.then_some(&mut self.details[..]),
        }
        .split_at(boundary);
        let block_size = self.block_size;
        let (interior_keys, boundary_keys) = if mode == ScreenMode::All {
            (&mut [][..], &mut [][..])
        } else {
            self.inner.keys.split_at_mut(boundary)
        };
        let (block_counts, chunk_counts) = self.inner.counts.split_at_mut(blocks);
        debug_assert_eq!(
            chunk_counts.len(),
            boundary_pairs.len().div_ceil(PAIR_CHUNK)
        );
        let items = WorkItems {
            block_size,
            offsets: &self.block_offsets,
            block: 0,
            blocks,
            interior_pairs,
            interior_out: Some(interior_out),
            mode,
            interior_keys,
            boundary_keys,
            block_counts,
            chunk_counts,
            force: &mut force[..],
            torque: &mut torque[..],
            chunk: 0,
            boundary_pairs,
            // (boundary pairs keep their forces in their slots)
            boundary_out: Some(PairOutputs {
                forces: None,
                ..boundary_out
            }),
            slots: &mut self.boundary_slots[..],
            wall_candidates: &self.wall_candidates,
            wall_history: &mut self.wall_history[..],
            wall_forces: &mut self.wall_forces[..],
        };
        let walls: &[Wall] = &self.domain.walls;
        let wall_law = &self.wall_law;
        // one part per member: its share of the blocks (whose grains are about those
        // it kicks, drifts and gathers), of the boundary chunks and of the wall chunks
        let mut items = items;
        let boundary_chunks = boundary_pairs.len().div_ceil(PAIR_CHUNK);
        let wall_chunks = self.wall_candidates.len().div_ceil(WALL_CHUNK);
        let mut end_block = 0;
        let split_off = |part: usize, parts: usize| {
            end_block += part_len(blocks, part, parts);
            items.split_front(
                end_block,
                part_len(boundary_chunks, part, parts),
                part_len(wall_chunks, part, parts),
            )
        };
        let (worst, wall_seconds) = self.team.fold_parts(
            members,
            split_off,
            (NO_CONTACT, 0.0),
            |item| match item {
                Work::Block {
                    block,
                    pairs,
                    screen,
                    out,
                    force,
                    torque,
                } => {
                    let pair_lo = self.block_offsets[block] as usize;
                    (
                        inputs.block(
                            pairs,
                            screen,
                            pair_lo,
                            out,
                            force,
                            torque,
                            block * block_size,
                        ),
                        0.0,
                    )
                }
                Work::Boundary {
                    chunk,
                    pairs,
                    screen,
                    out,
                    slots,
                } => {
                    let worst = inputs.run(
                        pairs,
                        screen,
                        boundary + chunk * PAIR_CHUNK,
                        out,
                        &mut BoundarySlots(slots),
                    );
                    (worst, 0.0)
                }
                Work::Walls {
                    candidates,
                    histories,
                    forces,
                } => {
                    let start = Instant::now();
                    for ((candidate, h), wf) in candidates.iter().zip(histories).zip(forces) {
                        let i = candidate.grain as usize;
                        let wall = &walls[candidate.wall as usize];
                        let distance = wall.signed_distance(inputs.position[i].z).abs();
                        let overlap = inputs.radius[i] - distance;
                        if overlap <= 0.0 {
                            *h = W::History::default();
                            *wf = WallForce::ZERO;
                            continue;
                        }
                        let geometry = WallGeometry {
                            normal: wall.normal(),
                            distance,
                            overlap,
                            radius: inputs.radius[i],
                            mass: inputs.mass[i],
                            relative_velocity: inputs.velocity[i] - wall.velocity,
                            spin: inputs.spin[i],
                        };
                        *wf = wall_law.force(&geometry, h, &info);
                    }
                    (NO_CONTACT, start.elapsed().as_secs_f64())
                }
            },
            |a, b| (max_ratio(a.0, b.0), a.1 + b.1),
        );
        self.worst_overlap = worst;
        self.times.wall += wall_seconds;
        if let ScreenMode::Note(_) = mode {
            self.inner.travel = 0.0;
            self.counters.inner_lists += 1;
        }
        let t2 = Instant::now();
        // 3. every grain gathers its pairs and walls in a fixed order, adds damping,
        //    and takes the second half kick (then, fused, the next step's first half
        //    kick and drift: the same operations as the two passes, one pass)
        let then_drift = then_drift && self.worst_overlap.0 <= self.settings.max_overlap_ratio;
        let measure = self.drift_check().0;
        let boundary_slots = &self.boundary_slots;
        let wall_forces = &self.wall_forces;
        let wall_offsets = &self.wall_offsets;
        let wall_candidates = &self.wall_candidates;
        let incidence = &self.incidence;
        let damping = self.settings.global_damping;
        let dt = self.settings.time_step;
        let half_dt = 0.5 * dt;
        let Grains {
            position,
            velocity,
            spin,
            force,
            torque,
            mass,
            inverse_inertia,
            ..
        } = &mut self.grains;
        let (mass, inverse_inertia) = (&*mass, &*inverse_inertia);
        let drift = Drift {
            dt,
            half_dt,
            domain: &self.domain,
            reference: Drift::references(&self.reference_positions, position.len()),
        };
        // (without a branch per component)
        let finite = |x: &Vec3| x.x.is_finite() & x.y.is_finite() & x.z.is_finite();
        let c = GRAIN_CHUNK;
        let items = force.len().div_ceil(c);
        let members = team_members(force.len());
        let (mut force, mut torque) = (&mut force[..], &mut torque[..]);
        let (mut position, mut velocity, mut spin) =
            (&mut position[..], &mut velocity[..], &mut spin[..]);
        let mut first = 0;
        let split_off = |part: usize, parts: usize| {
            let count = part_len(items, part, parts);
            let grains = count * c;
            let f = take_front(&mut force, grains);
            let t = take_front(&mut torque, grains);
            let x = take_front(&mut position, grains);
            let v = take_front(&mut velocity, grains);
            let w = take_front(&mut spin, grains);
            let base = first;
            first += count;
            f.chunks_mut(c)
                .zip(t.chunks_mut(c))
                .zip(x.chunks_mut(c))
                .zip(v.chunks_mut(c))
                .zip(w.chunks_mut(c))
                .enumerate()
                .map(move |(k, item)| (base + k, item))
        };
        let (first_non_finite, drifted) = self.team.fold_parts(
            members,
            split_off,
            (usize::MAX, Drifted::none(measure)),
            |(b, ((((force, torque), position), velocity), spin))| {
                let mut first = usize::MAX;
                let lo = b * c;
                let hi = lo + force.len();
                // every grain's sum: its interior pairs' (in place), then its boundary
                // pairs in list order, then its walls. The entries of the chunk's
                // grains in one flat loop (grouped by grain, so each grain's in its
                // order), then its wall candidates (grouped by grain too)
                let entries = &incidence.entries
                    [incidence.offsets[lo] as usize..incidence.offsets[hi] as usize];
                for &[grain, entry] in entries {
                    // branch-free (the side is random): −F is F × (−1) exactly,
                    // and f + (−F) is f − F bit for bit
                    let g = grain as usize - lo;
                    let k = (entry >> 1) as usize;
                    let side = (entry & 1) as usize;
                    let sign = 1.0 - 2.0 * side as f64;
                    let slot = &boundary_slots[k];
                    force[g] += slot.force * sign;
                    torque[g] += slot.torque[side];
                }
                let walls = wall_offsets[lo] as usize..wall_offsets[hi] as usize;
                let wall_grains = wall_candidates[walls.clone()].iter();
                for (candidate, wf) in wall_grains.zip(&wall_forces[walls]) {
                    let g = candidate.grain as usize - lo;
                    force[g] += wf.total();
                    torque[g] += wf.torque;
                }
                let grains = force.iter_mut().zip(torque.iter_mut());
                let grains = grains.zip(velocity.iter_mut()).zip(spin.iter_mut());
                for (k, (((force, torque), v), w)) in grains.enumerate() {
                    let i = lo + k;
                    // (on copies in registers, stored once: a check that loaded the
                    // just-stored velocity back would straddle two stores)
                    let (mut f, t, mut velocity, mut omega) = (*force, *torque, *v, *w);
                    if damping != 0.0 {
                        f -= velocity * damping;
                    }
                    *force = f;
                    let all_finite = if kick {
                        velocity += velocity_kick(f, half_dt, mass[i]);
                        omega += spin_kick(t, half_dt, inverse_inertia[i]);
                        *v = velocity;
                        *w = omega;
                        // a non-finite force makes f·(δt/2m) inf or NaN whatever the
                        // factor, and v plus that is non-finite too (so for the
                        // torque): the kicked velocity and spin tell for all four
                        finite(&velocity) & finite(&omega)
                    } else {
                        finite(&f) & finite(&t) & finite(&velocity) & finite(&omega)
                    };
                    if !all_finite {
                        first = first.min(i);
                    }
                }
                // the next step's first half kick and drift, while the chunk's grains
                // are in this core's cache
                let drifted = if then_drift {
                    let kicks = (&*force, &*torque, &mass[..], &inverse_inertia[..]);
                    drift.chunk(lo, (position, velocity, spin), kicks, measure)
                } else {
                    Drifted::none(measure)
                };
                (first, drifted)
            },
            |a, b| (a.0.min(b.0), a.1.combine(b.1)),
        );
        self.first_non_finite = first_non_finite;
        let t3 = Instant::now();
        self.times.pair += (t2 - t0).as_secs_f64();
        self.times.gather += (t3 - t2).as_secs_f64();
        then_drift.then_some(drifted)
    }

    /// The contacts of the last force evaluation, with branch vectors and forces. The
    /// force of each pair is split into its normal and tangential parts along the
    /// branch (exact when details are recorded, to round-off otherwise). When pair
    /// forces are not kept ([`set_keep_pair_forces`](Self::set_keep_pair_forces)),
    /// each contact's force is evaluated again from the state: the law with the
    /// contact's history, without advancing it, and the half-step velocities taken back
    /// from the kicked ones, which gives the evaluation's force to round-off for a law
    /// that computes the force from the history it has just updated (as LAMMPS and
    /// [`PairLaw`]s of `dem-contact` do), unless the velocities were changed after the
    /// step (as FIRE does).
    pub fn contacts(&self) -> ContactList {
        let g = &self.grains;
        let mut list = ContactList::default();
        let boundary = self.interior_pairs();
        let half_dt = if self.kicked {
            0.5 * self.settings.time_step
        } else {
            0.0
        };
        let info = StepInfo {
            dt: self.settings.time_step,
            advance_history: false,
        };
        for (k, pair) in self.pairs.pairs.iter().enumerate() {
            let (i, j) = (pair[0] as usize, pair[1] as usize);
            let branch = self.domain.minimum_image(g.position[i] - g.position[j]);
            let distance = branch.norm();
            let overlap = g.radius[i] + g.radius[j] - distance;
            if overlap <= 0.0 {
                continue;
            }
            let split = |f: Vec3| {
                let n = branch / distance;
                let normal = n * f.dot(&n);
                (normal, f - normal)
            };
            let (normal_force, tangential_force) = if self.record_details {
                (self.details[k].normal, self.details[k].tangential)
            } else if !self.keep_pair_forces {
                let geometry = PairGeometry {
                    normal: branch * (1.0 / distance),
                    distance,
                    overlap,
                    radius_i: g.radius[i],
                    radius_j: g.radius[j],
                    mass_i: g.mass[i],
                    mass_j: g.mass[j],
                    relative_velocity: (g.velocity[i]
                        - velocity_kick(g.force[i], half_dt, g.mass[i]))
                        - (g.velocity[j] - velocity_kick(g.force[j], half_dt, g.mass[j])),
                    spin_i: g.spin[i] - spin_kick(g.torque[i], half_dt, g.inverse_inertia[i]),
                    spin_j: g.spin[j] - spin_kick(g.torque[j], half_dt, g.inverse_inertia[j]),
                };
                let mut history = self.pair_history.values[k];
                let f = self.pair_law.force(&geometry, &mut history, &info);
                (f.normal, f.tangential)
            } else if k >= boundary {
                split(self.boundary_slots[k - boundary].force)
            } else {
                split(self.pair_force[k])
            };
            list.pairs.push(PairContact {
                i: pair[0],
                j: pair[1],
                branch,
                overlap,
                normal_force,
                tangential_force,
            });
        }
        for (c, wf) in self.wall_candidates.iter().zip(&self.wall_forces) {
            let i = c.grain as usize;
            let wall = &self.domain.walls[c.wall as usize];
            let distance = wall.signed_distance(g.position[i].z).abs();
            let overlap = g.radius[i] - distance;
            if overlap > 0.0 {
                list.walls.push(WallContact {
                    grain: c.grain,
                    side: wall.side,
                    branch: Vec3::new(0.0, 0.0, g.position[i].z - wall.z),
                    overlap,
                    normal_force: wf.normal,
                    tangential_force: wf.tangential,
                });
            }
        }
        list
    }

    /// Calls `f` with a snapshot of the current state (contacts of the last force
    /// evaluation).
    pub fn with_snapshot<T>(&self, f: impl FnOnce(&Snapshot<'_>) -> T) -> T {
        let contacts = self.contacts();
        let snapshot = Snapshot::new(self.step, self.time, &self.grains, &self.domain, &contacts);
        f(&snapshot)
    }

    /// The full force of every candidate pair at the last evaluation, aligned with
    /// [`pair_list`](Self::pair_list); empty unless
    /// [`set_record_details`](Self::set_record_details) is on.
    pub fn pair_forces(&self) -> &[PairForce] {
        &self.details
    }

    /// The force of every wall candidate at the last evaluation, aligned with
    /// [`wall_candidates`](Self::wall_candidates).
    pub fn wall_forces(&self) -> &[WallForce] {
        &self.wall_forces
    }

    /// Non-default pair histories keyed by ordered ids `(id_i, id_j)`, sorted (for
    /// checkpoints and comparisons).
    pub fn pair_histories(&self) -> Vec<(u64, u64, P::History)> {
        self.pair_history.keyed(&self.pairs, &self.grains.id)
    }

    /// Non-default wall histories keyed by grain id and wall side, sorted.
    pub fn wall_histories(&self) -> Vec<(u64, WallSide, W::History)> {
        let empty = W::History::default();
        let mut v: Vec<(u64, WallSide, W::History)> = self
            .wall_candidates
            .iter()
            .zip(&self.wall_history)
            .filter(|(_, h)| **h != empty)
            .map(|(c, h)| {
                (
                    self.grains.id[c.grain as usize],
                    self.domain.walls[c.wall as usize].side,
                    *h,
                )
            })
            .collect();
        v.sort_unstable_by_key(|&(id, side, _)| (id, side == WallSide::Top));
        v
    }

    /// Restores contact histories and the clock from a saved state (a checkpoint), so
    /// that stepping continues exactly as if never interrupted. The grains' forces and
    /// torques must be those saved with the state. The contact forces seen by
    /// [`contacts`](Self::contacts) right after a restore are re-evaluated without
    /// advancing histories, with the half-step velocities taken back from the saved
    /// ones (a saved state is taken after a step's second half kick): they match the
    /// saved step to round-off, unless the velocities were changed after that step (as
    /// FIRE does). The next step is exact.
    pub fn restore(
        &mut self,
        step: u64,
        time: f64,
        pair_histories: Vec<(u64, u64, P::History)>,
        wall_histories: Vec<(u64, WallSide, W::History)>,
    ) -> Result<(), CoreError> {
        self.pairs.clear();
        self.wall_candidates.clear();
        self.wall_history.clear();
        let unknown = self
            .pair_history
            .set_detached_keyed(&pair_histories, &self.grains.id);
        let mut index: Vec<(u64, u32)> = self
            .grains
            .id
            .iter()
            .enumerate()
            .map(|(k, &id)| (id, k as u32))
            .collect();
        index.sort_unstable();
        self.wall_detached.clear();
        let mut unknown_walls = 0;
        for (id, side, h) in wall_histories {
            let grain = index
                .binary_search_by_key(&id, |&(x, _)| x)
                .ok()
                .map(|pos| index[pos].1);
            let wall = self.domain.walls.iter().position(|w| w.side == side);
            match (grain, wall) {
                (Some(g), Some(w)) => self.wall_detached.push((g, w as u8, h)),
                _ => unknown_walls += 1,
            }
        }
        if unknown + unknown_walls > 0 {
            return Err(CoreError::InconsistentLengths(format!(
                "{unknown} pair and {unknown_walls} wall histories name grains or walls not in the state"
            )));
        }
        self.wall_detached.sort_unstable_by_key(|&(g, w, _)| (g, w));
        self.rebuild_lists()?;
        self.step = step;
        self.time = time;
        // re-evaluate the pair forces for snapshots, keeping grain forces and histories
        self.forces_current = true;
        self.kicked = true;
        self.refresh_pair_forces();
        Ok(())
    }

    /// The largest squared displacement of a grain from its reference position
    /// (infinity without reference positions).
    fn largest_displacement_sq(&self) -> f64 {
        let reference = &self.reference_positions;
        if reference.len() != self.grains.len() {
            return f64::INFINITY;
        }
        self.grains
            .position
            .iter()
            .zip(reference)
            .map(|(x, r)| self.domain.minimum_image(*x - *r).norm_squared())
            .fold(0.0, f64::max)
    }

    /// Whether the inner list is in use (an inner skin above 0 and below the skin).
    fn inner_list_on(&self) -> bool {
        let s = &self.settings;
        s.inner_skin > 0.0 && s.inner_skin < s.skin
    }

    /// The largest magnitude of a coordinate in the box (the scale of the round-off
    /// of a position).
    fn coordinate_scale(&self) -> f64 {
        let (lo, hi) = (self.domain.lo, self.domain.hi);
        (0..3).fold(0.0, |m: f64, k| m.max(lo[k].abs()).max(hi[k].abs()))
    }

    /// Heap bytes held by the engine: grains, neighbor structure, pair list,
    /// histories, pair forces, boundary torques, incidence, wall candidates and
    /// reference positions.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.grains.heap_bytes()
            + self.finder.heap_bytes()
            + self.pairs.pairs.capacity() * size_of::<[u32; 2]>()
            + self.pair_history.heap_bytes()
            + self.pair_force.capacity() * size_of::<Vec3>()
            + self.boundary_slots.capacity() * size_of::<PairSlot>()
            + self.block_offsets.capacity() * size_of::<u32>()
            + self.details.capacity() * size_of::<PairForce>()
            + self.incidence.heap_bytes()
            + self.inner.heap_bytes()
            + self.wall_candidates.capacity() * size_of::<WallCandidate>()
            + self.wall_history.capacity() * size_of::<W::History>()
            + self.wall_forces.capacity() * size_of::<WallForce>()
            + self.wall_offsets.capacity() * size_of::<u32>()
            + self.wall_detached.capacity() * size_of::<(u32, u8, W::History)>()
            + self.reference_positions.capacity() * size_of::<Vec3>()
    }
}

/// Gives back spare capacity when a vector holds more than 1/16 above its length
/// (the pair count drifts between rebuilds, and a vector grown by doubling would keep
/// up to twice it); keeps 1/32 of room. One reallocation per rebuild at most.
fn trim<T>(v: &mut Vec<T>) {
    let len = v.len();
    if v.capacity() > len + len / 16 + 256 {
        v.shrink_to(len + len / 32);
    }
}

/// The largest of a stretch of values, NaN when one is NaN ([`nan_max`] folded): a
/// running maximum (one `max` instruction per value, the loop's only chain through a
/// float) beside a flag.
#[derive(Default, Clone, Copy)]
struct Largest {
    max: f64,
    nan: bool,
}

impl Largest {
    #[inline(always)]
    fn add(&mut self, x: f64) {
        self.max = if x > self.max { x } else { self.max };
        self.nan |= x.is_nan();
    }

    fn get(self) -> f64 {
        if self.nan { f64::NAN } else { self.max }
    }
}

/// The larger of two values, NaN when either is (exactly associative and commutative).
#[inline(always)]
fn nan_max(a: f64, b: f64) -> f64 {
    if a > b || a.is_nan() { a } else { b }
}

/// Larger overlap ratio; ties go to the lower pair index (deterministic reduction).
fn max_ratio(a: (f64, usize), b: (f64, usize)) -> (f64, usize) {
    if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
        b
    } else {
        a
    }
}
