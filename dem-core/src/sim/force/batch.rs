//! One work item of the pair pass: its candidates screened (every one, or the inner
//! list's), the touching ones in lanes for the law, and where their forces go.

use crate::domain::Domain;
use crate::law::{
    ContactHistory, PAIR_LANES, PairBatch, PairBatchForces, PairForce, PairLaw, StepInfo,
};
use crate::sim::force::layout::PairSlot;
use crate::sim::guard::{NO_CONTACT, max_ratio};
use crate::vector::{Vec3, ZERO};

/// Where the pair pass puts what it computed for each candidate of a work item.
pub(crate) trait PairSink {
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
pub(crate) struct PendingPairs {
    /// Each lane's pair (index in the work item) and grains.
    pub(crate) pair: [usize; PAIR_LANES],
    pub(crate) grain_i: [usize; PAIR_LANES],
    pub(crate) grain_j: [usize; PAIR_LANES],
    /// Minimum-image separations `r_i − r_j` and their squared lengths (the radii are
    /// in the batch).
    pub(crate) separation: [[f64; PAIR_LANES]; 3],
    pub(crate) distance_sq: [f64; PAIR_LANES],
    /// Candidates apart (indices in the work item), whose histories are reset.
    pub(crate) apart: [usize; APART],
    pub(crate) batch: PairBatch,
    pub(crate) out: PairBatchForces,
}

/// Candidates apart that wait for their histories' reset (see [`PendingPairs`]).
pub(crate) const APART: usize = 16;

impl PendingPairs {
    pub(crate) fn new() -> Self {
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
    pub(crate) fn offer(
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
    pub(crate) fn reset_apart<H: ContactHistory>(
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
    pub(crate) fn clear_free_lane(&mut self, l: usize) {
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
    pub(crate) fn flush<H: ContactHistory, P: PairLaw<History = H>>(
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
pub(crate) struct PairOutputs<'a, H> {
    pub(crate) histories: &'a mut [H],
    /// Total force on `i` (normal plus tangential), when kept.
    pub(crate) forces: Option<&'a mut [Vec3]>,
    pub(crate) details: Option<&'a mut [PairForce]>,
}

impl<H> PairOutputs<'_, H> {
    pub(crate) fn reborrow(&mut self) -> PairOutputs<'_, H> {
        PairOutputs {
            histories: self.histories,
            forces: self.forces.as_deref_mut(),
            details: self.details.as_deref_mut(),
        }
    }

    /// Splits at pair `k`.
    pub(crate) fn split_at(self, k: usize) -> (Self, Self) {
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
pub(crate) fn split_option<T>(
    v: Option<&mut [T]>,
    k: usize,
) -> (Option<&mut [T]>, Option<&mut [T]>) {
    match v {
        Some(v) => {
            let (a, b) = v.split_at_mut(k);
            (Some(a), Some(b))
        }
        None => (None, None),
    }
}

/// What the pair pass reads: the laws' inputs per grain and the box.
pub(crate) struct PairInputs<'a, P> {
    pub(crate) law: &'a P,
    pub(crate) info: StepInfo,
    pub(crate) domain: &'a Domain,
    pub(crate) position: &'a [Vec3],
    pub(crate) velocity: &'a [Vec3],
    pub(crate) spin: &'a [Vec3],
    pub(crate) radius: &'a [f64],
    pub(crate) mass: &'a [f64],
}

/// How a work item of the pair pass picks the candidates it evaluates (see
/// [`EngineSettings::inner_skin`]).
pub(crate) enum ItemScreen<'s> {
    /// Every candidate (the inner list is off).
    EveryCandidate,
    /// Every candidate, noting in `keys[..*count]` (indices in the item, increasing)
    /// those within `R_i + R_j + reach`, and those with a non-finite separation.
    RecordInnerList {
        keys: &'s mut [u32],
        count: &'s mut u32,
        reach: f64,
    },
    /// Only the candidates noted last (the others are apart, with reset histories and
    /// zero forces, since then).
    InnerListOnly(&'s [u32]),
}

/// How every work item of one pair pass picks its candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ScreenMode {
    /// Every candidate (the inner list is off).
    EveryCandidate,
    /// Every candidate, recording the inner list of inner skin `.0`.
    RecordInnerList(f64),
    /// The inner list's candidates only.
    InnerListOnly,
}

impl ScreenMode {
    /// The screen of one item, with its keys (as many as its pairs when the inner
    /// list is on) and its count.
    pub(crate) fn screen<'s>(self, keys: &'s mut [u32], count: &'s mut u32) -> ItemScreen<'s> {
        match self {
            ScreenMode::EveryCandidate => ItemScreen::EveryCandidate,
            ScreenMode::RecordInnerList(reach) => {
                ItemScreen::RecordInnerList { keys, count, reach }
            }
            ScreenMode::InnerListOnly => ItemScreen::InnerListOnly(&keys[..*count as usize]),
        }
    }
}

/// Records the candidates of the inner list while the candidate loop passes them.
pub(crate) trait InnerListRecorder {
    /// Candidate `k` at squared distance `r_sq`, radii summing to `radius_sum`.
    fn record(&mut self, k: usize, r_sq: f64, radius_sum: f64);
}

/// Records nothing (the inner list is off, or only its candidates are visited).
pub(crate) struct RecordNothing;

impl InnerListRecorder for RecordNothing {
    #[inline(always)]
    fn record(&mut self, _: usize, _: f64, _: f64) {}
}

/// Records the candidates within `R_i + R_j + reach` (branch-free: every candidate is
/// written at the next place, which advances only for a noted one).
pub(crate) struct InnerListRecord<'s> {
    pub(crate) keys: &'s mut [u32],
    pub(crate) count: usize,
    pub(crate) reach: f64,
}

impl InnerListRecorder for InnerListRecord<'_> {
    #[inline(always)]
    fn record(&mut self, k: usize, r_sq: f64, radius_sum: f64) {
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
    pub(crate) fn run(
        &self,
        pairs: &[[u32; 2]],
        screen: ItemScreen<'_>,
        base: usize,
        out: PairOutputs<'_, P::History>,
        sink: &mut impl PairSink,
    ) -> (f64, usize) {
        match screen {
            ItemScreen::EveryCandidate => {
                self.run_keys(pairs, 0..pairs.len(), &mut RecordNothing, base, out, sink)
            }
            ItemScreen::RecordInnerList { keys, count, reach } => {
                let mut record = InnerListRecord {
                    keys: &mut keys[..pairs.len()],
                    count: 0,
                    reach,
                };
                let worst = self.run_keys(pairs, 0..pairs.len(), &mut record, base, out, sink);
                *count = record.count as u32;
                worst
            }
            ItemScreen::InnerListOnly(keys) => {
                let keys = keys.iter().map(|&k| k as usize);
                self.run_keys(pairs, keys, &mut RecordNothing, base, out, sink)
            }
        }
    }

    /// [`run`](Self::run) over the candidates `keys` (increasing), passing each to
    /// `recorder`.
    pub(crate) fn run_keys(
        &self,
        pairs: &[[u32; 2]],
        keys: impl Iterator<Item = usize>,
        recorder: &mut impl InnerListRecorder,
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
            recorder.record(k, r_sq, radius_sum);
            // false for a non-finite separation
            let mut touching = r_sq < radius_sum * radius_sum;
            if P::HOLDS_APART && !touching {
                // a contact formed earlier (a live history) holds out to the law's gap
                let reach = radius_sum + self.law.holding_gap(radius_i * radius_j / radius_sum);
                touching = r_sq < reach * reach && out.histories[k] != P::History::default();
            }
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
    pub(crate) fn block(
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
pub(crate) struct BlockSums<'a> {
    pub(crate) pairs: &'a [[u32; 2]],
    /// The block's first grain.
    pub(crate) grain_lo: usize,
    pub(crate) force: &'a mut [Vec3],
    pub(crate) torque: &'a mut [Vec3],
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
pub(crate) struct BoundarySlots<'a>(pub(crate) &'a mut [PairSlot]);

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
