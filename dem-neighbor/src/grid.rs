//! The grid engine shared by [`CellList`](crate::CellList) and
//! [`HierarchicalGrid`](crate::HierarchicalGrid): one or more *levels*, each a regular
//! grid of cells holding the grains of one size class, binned by counting sort
//! (cell start offsets + a cell-sorted index array + cell-sorted packed positions).
//!
//! A grain `i` searches a level `b` over the axis-aligned box
//! `r_i ± (R_i + R_max,b + skin)`. Along x the cells of one (y, z) row are contiguous
//! in the sorted arrays, so a box costs one slice per row rather than one per cell.
//! Along a periodic axis the box is split into at most three segments, each with the
//! image offset (0 or ∓L) that is added to `x_i − x_j`; the result is bitwise the
//! minimum image that [`Domain::minimum_image`] gives, so every finder agrees with the
//! brute-force oracle exactly. When a box spans a whole periodic axis (a short box or a
//! large grain), every cell of that axis is visited once and the minimum image is taken
//! per candidate instead.
//!
//! Cell sizes only affect speed, never the result: any positive cell size is correct.

use dem_core::{Domain, NeighborError, Vec3};
use rayon::prelude::*;

/// Grains per query chunk. Chunks are fixed by grain count, never by thread count, and
/// their pair lists are concatenated in chunk order: the output does not depend on the
/// number of threads.
pub(crate) const QUERY_CHUNK: usize = 1024;

/// A level never holds more cells than this many per grain of the whole system (plus
/// [`MIN_CELL_CAP`]); beyond it the cells are enlarged (which stays correct).
const CELLS_PER_GRAIN_CAP: usize = 16;
/// Smallest cell cap of a level.
const MIN_CELL_CAP: usize = 4096;

/// Whether `d = (dx, dy, dz)` is closer than `cutoff`, the one comparison every finder
/// of this crate uses (so that all of them agree bitwise with the oracle).
#[inline(always)]
pub(crate) fn closer_than(dx: f64, dy: f64, dz: f64, cutoff: f64) -> bool {
    dx * dx + dy * dy + dz * dz < cutoff * cutoff
}

/// The minimum image of one component along a periodic axis of length `length`, the
/// same arithmetic as [`Domain::minimum_image`].
#[inline(always)]
pub(crate) fn min_image_1d(d: f64, length: f64) -> f64 {
    let half = 0.5 * length;
    if d > half {
        d - length
    } else if d < -half {
        d + length
    } else {
        d
    }
}

/// Copies positions (wrapped along periodic axes) and radii into `packed` as
/// `[x, y, z, R]`, checking finiteness, and returns per-axis `[min, max]` of the
/// wrapped positions (for bounds along open axes) and the largest radius.
pub(crate) fn pack_positions(
    positions: &[Vec3],
    radii: &[f64],
    domain: &Domain,
    packed: &mut Vec<[f64; 4]>,
) -> Result<PackSummary, NeighborError> {
    if positions.len() != radii.len() {
        return Err(NeighborError::Other(format!(
            "{} positions but {} radii; one radius per grain is needed",
            positions.len(),
            radii.len()
        )));
    }
    if positions.len() > u32::MAX as usize {
        return Err(NeighborError::Other(format!(
            "{} grains; at most {} are supported (u32 indices)",
            positions.len(),
            u32::MAX
        )));
    }
    packed.clear();
    packed.reserve(positions.len());
    let mut summary = PackSummary {
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
        max_radius: 0.0,
        min_radius: f64::INFINITY,
        radius_sum: 0.0,
    };
    for (index, (p, &r)) in positions.iter().zip(radii).enumerate() {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite() && r.is_finite() && r >= 0.0) {
            return Err(NeighborError::NonFinite { index });
        }
        let mut w = *p;
        domain.wrap(&mut w);
        for k in 0..3 {
            summary.min[k] = summary.min[k].min(w[k]);
            summary.max[k] = summary.max[k].max(w[k]);
        }
        summary.max_radius = summary.max_radius.max(r);
        summary.min_radius = summary.min_radius.min(r);
        summary.radius_sum += r;
        packed.push([w.x, w.y, w.z, r]);
    }
    Ok(summary)
}

/// What [`pack_positions`] learned in its pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PackSummary {
    /// Per-axis smallest wrapped coordinate.
    pub min: [f64; 3],
    /// Per-axis largest wrapped coordinate.
    pub max: [f64; 3],
    /// Largest radius.
    pub max_radius: f64,
    /// Smallest radius.
    pub min_radius: f64,
    /// Sum of radii (a fingerprint of the size distribution).
    pub radius_sum: f64,
}

/// Extent of the region the grids must cover along each axis: the periodic length, or
/// the spread of the positions along an open axis.
pub(crate) fn extents(domain: &Domain, summary: &PackSummary) -> [(f64, f64); 3] {
    let mut out = [(0.0, 0.0); 3];
    for (k, e) in out.iter_mut().enumerate() {
        *e = if domain.periodic[k] {
            (domain.lo[k], domain.hi[k] - domain.lo[k])
        } else if summary.min[k].is_finite() {
            (summary.min[k], (summary.max[k] - summary.min[k]).max(0.0))
        } else {
            (0.0, 0.0)
        };
    }
    out
}

/// One axis of a level's grid.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct AxisGrid {
    /// Lower bound of cell 0.
    pub lo: f64,
    /// Cells per unit length (`n / extent`; 0 for a single degenerate cell).
    pub inv_h: f64,
    /// Number of cells.
    pub n: u32,
    /// Whether the axis is periodic.
    pub periodic: bool,
    /// Periodic length (unused along open axes).
    pub length: f64,
}

/// A run of cells `first..=last` along one axis with the image offset added to
/// `x_i − x_j` for grains binned there.
#[derive(Debug, Clone, Copy, Default)]
struct Segment {
    first: u32,
    last: u32,
    offset: f64,
}

/// The cells a search box covers along one axis, as unwrapped cell coordinates.
#[derive(Debug, Clone, Copy, Default)]
struct Span {
    first: i64,
    last: i64,
    /// The box covers the whole periodic axis: every cell once, minimum image per
    /// candidate.
    min_image: bool,
}

impl AxisGrid {
    /// Sets up an axis of at least cell size `h` over `extent` from `lo`.
    fn new(lo: f64, extent: f64, h: f64, periodic: bool, max_n: u32) -> Self {
        let n = if extent > 0.0 && h > 0.0 {
            let raw = (extent / h).floor();
            if raw.is_finite() {
                (raw as u64).clamp(1, u64::from(max_n.max(1))) as u32
            } else {
                1
            }
        } else {
            1
        };
        let inv_h = if extent > 0.0 {
            f64::from(n) / extent
        } else {
            0.0
        };
        Self {
            lo,
            inv_h,
            n,
            periodic,
            length: extent,
        }
    }

    /// The cell of coordinate `x` (clamped into the grid: open axes extend their edge
    /// cells to infinity, which keeps every search correct).
    #[inline(always)]
    fn cell(&self, x: f64) -> u32 {
        let c = ((x - self.lo) * self.inv_h).floor();
        if c <= 0.0 {
            0
        } else if c >= f64::from(self.n - 1) {
            self.n - 1
        } else {
            c as u32
        }
    }

    /// Unclamped cell coordinate of `x`, as an integer (saturating).
    #[inline(always)]
    fn raw_cell(&self, x: f64) -> i64 {
        ((x - self.lo) * self.inv_h).floor() as i64
    }

    /// The cells within `reach` of `x`.
    #[inline]
    fn span(&self, x: f64, reach: f64) -> Span {
        if !self.periodic {
            return Span {
                first: i64::from(self.cell(x - reach)),
                last: i64::from(self.cell(x + reach)),
                min_image: false,
            };
        }
        let n = i64::from(self.n);
        let first = self.raw_cell(x - reach);
        let last = self.raw_cell(x + reach);
        if last - first + 1 >= n {
            Span {
                first: 0,
                last: n - 1,
                min_image: true,
            }
        } else {
            Span {
                first,
                last,
                min_image: false,
            }
        }
    }

    /// The wrapped cell of unwrapped cell `u` and the image offset of its grains.
    #[inline(always)]
    fn wrapped(&self, u: i64) -> (usize, f64) {
        if self.periodic {
            let k = u.div_euclid(i64::from(self.n));
            (
                (u - k * i64::from(self.n)) as usize,
                -(k as f64) * self.length,
            )
        } else {
            (u as usize, 0.0)
        }
    }

    /// Unwrapped cells `first..=last` (fewer than `n`, or an open axis) as runs of
    /// wrapped cells with their offsets.
    #[inline]
    fn segments(&self, first: i64, last: i64, out: &mut [Segment; 3]) -> usize {
        if first > last {
            return 0;
        }
        if !self.periodic {
            out[0] = Segment {
                first: first as u32,
                last: last as u32,
                offset: 0.0,
            };
            return 1;
        }
        let n = i64::from(self.n);
        let k0 = first.div_euclid(n);
        let k1 = last.div_euclid(n);
        let mut count = 0;
        for k in k0..=k1 {
            if count == 3 {
                break;
            }
            out[count] = Segment {
                first: (first.max(k * n) - k * n) as u32,
                last: (last.min(k * n + n - 1) - k * n) as u32,
                offset: -(k as f64) * self.length,
            };
            count += 1;
        }
        count
    }
}

/// One size class: its grains binned into a regular grid.
#[derive(Debug, Clone, Default)]
pub(crate) struct Level {
    /// Largest radius among the level's grains at the last binning.
    pub max_radius: f64,
    /// Cell size asked for (the actual cells are at least this large).
    pub cell_size: f64,
    /// The three axes.
    pub axes: [AxisGrid; 3],
    /// `cell_start[c]..cell_start[c + 1]` are the sorted slots of cell `c`.
    pub cell_start: Vec<u32>,
    /// Grain index of each sorted slot (ascending within a cell).
    pub members: Vec<u32>,
    /// `[x, y, z, R]` of each sorted slot.
    pub packed: Vec<[f64; 4]>,
    /// Scratch: the cell of each member, in member order before sorting.
    cell_of: Vec<u32>,
    /// Scratch: the level's grains in index order.
    pub(crate) unsorted: Vec<u32>,
    /// Whether same-level searches use the forward half neighbourhood.
    half: bool,
}

impl Level {
    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.axes.iter().map(|a| a.n as usize).product()
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        (self.cell_start.capacity()
            + self.members.capacity()
            + self.cell_of.capacity()
            + self.unsorted.capacity())
            * size_of::<u32>()
            + self.packed.capacity() * size_of::<[f64; 4]>()
    }

    /// Frees the level's arrays.
    fn release(&mut self) {
        self.cell_start = Vec::new();
        self.members = Vec::new();
        self.packed = Vec::new();
        self.cell_of = Vec::new();
        self.unsorted = Vec::new();
    }

    /// Bins the grains listed in `self.unsorted` (ascending indices) with cells of at
    /// least `cell_size`, over `extents`.
    fn bin(
        &mut self,
        all: &[[f64; 4]],
        extents: &[(f64, f64); 3],
        domain: &Domain,
        cell_cap: usize,
        skin: f64,
        slot_of: &mut [u32],
    ) {
        let mut h = self.cell_size.max(f64::MIN_POSITIVE);
        loop {
            for (k, &(lo, extent)) in extents.iter().enumerate() {
                self.axes[k] = AxisGrid::new(lo, extent, h, domain.periodic[k], u32::MAX / 4);
            }
            let cells: f64 = self.axes.iter().map(|a| f64::from(a.n)).product();
            if cells <= cell_cap as f64 {
                break;
            }
            h *= (cells / cell_cap as f64).cbrt() * 1.01;
        }
        let n_cells = self.cell_count();
        self.cell_start.clear();
        self.cell_start.resize(n_cells + 1, 0);
        self.cell_of.clear();
        // (one allocation after a release, not a doubling series)
        self.cell_of.reserve(self.unsorted.len());
        let [ax, ay, az] = self.axes;
        let (nx, ny) = (ax.n as usize, ay.n as usize);
        for &i in &self.unsorted {
            let p = &all[i as usize];
            let c = (az.cell(p[2]) as usize * ny + ay.cell(p[1]) as usize) * nx
                + ax.cell(p[0]) as usize;
            self.cell_of.push(c as u32);
            self.cell_start[c + 1] += 1;
        }
        for c in 0..n_cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        let m = self.unsorted.len();
        self.members.clear();
        self.members.resize(m, 0);
        self.packed.clear();
        self.packed.resize(m, [0.0; 4]);
        // scatter with cell_start[c] as the cursor, then shift the offsets back
        for (&i, &c) in self.unsorted.iter().zip(&self.cell_of) {
            let slot = self.cell_start[c as usize] as usize;
            self.cell_start[c as usize] += 1;
            self.members[slot] = i;
            self.packed[slot] = all[i as usize];
            slot_of[i as usize] = slot as u32;
        }
        for c in (1..=n_cells).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
        self.half = self.half_neighbourhood_ok(skin);
    }

    /// Whether every same-level search of this level stays below a whole periodic
    /// axis, so that the half neighbourhood (forward cells only) finds each pair once.
    fn half_neighbourhood_ok(&self, skin: f64) -> bool {
        let reach = 2.0 * self.max_radius + skin;
        let reach = reach + 1e-9 * (reach + 1.0);
        self.axes
            .iter()
            .all(|a| !a.periodic || ((2.0 * reach * a.inv_h).floor() + 2.0) < f64::from(a.n))
    }

    /// Appends `[i, j]` for every grain `j` of this level with
    /// `|r_i − r_j| < R_i + R_j + skin` (minimum image). With `own_slot` (the searcher
    /// belongs to this level), each pair of the level is found once: by the grain for
    /// which the other lies in a forward cell (lexicographic in z, y, x) or later in
    /// the same cell, or, where the box wraps a whole periodic axis, by the lower
    /// index.
    #[inline]
    pub fn collect(
        &self,
        i: u32,
        p: &[f64; 4],
        skin: f64,
        own_slot: Option<u32>,
        scratch: &mut Vec<u32>,
        out: &mut Vec<[u32; 2]>,
    ) {
        if self.members.is_empty() {
            return;
        }
        let reach = p[3] + self.max_radius + skin;
        // a tiny pad so that no rounding in the cell arithmetic can drop a pair
        let reach = reach + 1e-9 * (reach + 1.0);
        let [ax, ay, az] = self.axes;
        let spans = [
            ax.span(p[0], reach),
            ay.span(p[1], reach),
            az.span(p[2], reach),
        ];
        let mut kept = 0usize;
        if spans.iter().any(|s| s.min_image) {
            let mi = [0, 1, 2].map(|k| spans[k].min_image.then_some(self.axes[k].length));
            self.scan_box::<true>(
                i,
                p,
                skin,
                own_slot.is_some(),
                &spans,
                mi,
                scratch,
                &mut kept,
            );
        } else if let (Some(slot), true) = (own_slot, self.half) {
            self.scan_half(i, p, skin, slot, &spans, scratch, &mut kept);
        } else {
            self.scan_box::<false>(
                i,
                p,
                skin,
                own_slot.is_some(),
                &spans,
                [None; 3],
                scratch,
                &mut kept,
            );
        }
        out.extend(scratch[..kept].iter().map(|&j| [i, j]));
    }

    /// Candidates in sorted slots `s0..s1` with image offsets `offset`: written to
    /// `scratch` unconditionally, kept by advancing `kept` (no data-dependent branch).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn scan_slots<const MIN_IMAGE: bool>(
        &self,
        i: u32,
        p: &[f64; 4],
        skin: f64,
        only_higher: bool,
        (s0, s1): (usize, usize),
        offset: [f64; 3],
        mi: [Option<f64>; 3],
        scratch: &mut Vec<u32>,
        kept: &mut usize,
    ) {
        let members = &self.members[s0..s1];
        let packed = &self.packed[s0..s1];
        if scratch.len() < *kept + members.len() {
            scratch.resize(*kept + members.len(), 0);
        }
        let (xi, yi, zi, ri) = (p[0], p[1], p[2], p[3]);
        let mut k = *kept;
        for (&j, q) in members.iter().zip(packed) {
            let mut dx = (xi - q[0]) + offset[0];
            let mut dy = (yi - q[1]) + offset[1];
            let mut dz = (zi - q[2]) + offset[2];
            if MIN_IMAGE {
                if let Some(l) = mi[0] {
                    dx = min_image_1d(dx, l);
                }
                if let Some(l) = mi[1] {
                    dy = min_image_1d(dy, l);
                }
                if let Some(l) = mi[2] {
                    dz = min_image_1d(dz, l);
                }
            }
            // (R_i + R_j) + skin, the oracle's order of addition
            let cutoff = ri + q[3] + skin;
            let keep = closer_than(dx, dy, dz, cutoff) & (!only_higher | (j > i));
            scratch[k] = j;
            k += usize::from(keep);
        }
        *kept = k;
    }

    /// The whole box.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn scan_box<const MIN_IMAGE: bool>(
        &self,
        i: u32,
        p: &[f64; 4],
        skin: f64,
        only_higher: bool,
        spans: &[Span; 3],
        mi: [Option<f64>; 3],
        scratch: &mut Vec<u32>,
        kept: &mut usize,
    ) {
        let [ax, ay, az] = self.axes;
        let (nx, ny) = (ax.n as usize, ay.n as usize);
        let mut xs = [Segment::default(); 3];
        let nxs = ax.segments(spans[0].first, spans[0].last, &mut xs);
        for uz in spans[2].first..=spans[2].last {
            let (cz, oz) = az.wrapped(uz);
            for uy in spans[1].first..=spans[1].last {
                let (cy, oy) = ay.wrapped(uy);
                let row = (cz * ny + cy) * nx;
                for seg in &xs[..nxs] {
                    let s0 = self.cell_start[row + seg.first as usize] as usize;
                    let s1 = self.cell_start[row + seg.last as usize + 1] as usize;
                    self.scan_slots::<MIN_IMAGE>(
                        i,
                        p,
                        skin,
                        only_higher,
                        (s0, s1),
                        [seg.offset, oy, oz],
                        mi,
                        scratch,
                        kept,
                    );
                }
            }
        }
    }

    /// The forward half of the box: rows after the searcher's (z, y) row, the cells
    /// after its own in its row, and the slots after its own in its cell.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn scan_half(
        &self,
        i: u32,
        p: &[f64; 4],
        skin: f64,
        own_slot: u32,
        spans: &[Span; 3],
        scratch: &mut Vec<u32>,
        kept: &mut usize,
    ) {
        let [ax, ay, az] = self.axes;
        let (nx, ny) = (ax.n as usize, ay.n as usize);
        let own = [ax.cell(p[0]), ay.cell(p[1]), az.cell(p[2])].map(i64::from);
        let mut full = [Segment::default(); 3];
        let n_full = ax.segments(spans[0].first, spans[0].last, &mut full);
        let mut tail = [Segment::default(); 3];
        let n_tail = ax.segments(own[0] + 1, spans[0].last, &mut tail);
        for uz in own[2]..=spans[2].last {
            let (cz, oz) = az.wrapped(uz);
            let first_y = if uz == own[2] { own[1] } else { spans[1].first };
            for uy in first_y..=spans[1].last {
                let (cy, oy) = ay.wrapped(uy);
                let row = (cz * ny + cy) * nx;
                let own_row = uz == own[2] && uy == own[1];
                let segs = if own_row {
                    // later slots of the searcher's own cell
                    let cell = row + own[0] as usize;
                    let s1 = self.cell_start[cell + 1] as usize;
                    self.scan_slots::<false>(
                        i,
                        p,
                        skin,
                        false,
                        (own_slot as usize + 1, s1),
                        [0.0; 3],
                        [None; 3],
                        scratch,
                        kept,
                    );
                    &tail[..n_tail]
                } else {
                    &full[..n_full]
                };
                for seg in segs {
                    let s0 = self.cell_start[row + seg.first as usize] as usize;
                    let s1 = self.cell_start[row + seg.last as usize + 1] as usize;
                    self.scan_slots::<false>(
                        i,
                        p,
                        skin,
                        false,
                        (s0, s1),
                        [seg.offset, oy, oz],
                        [None; 3],
                        scratch,
                        kept,
                    );
                }
            }
        }
    }
}

/// Which grain of a cross-level pair searches for the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CrossLevelSearch {
    /// The grain of the coarser level searches the finer levels over its own reach
    /// (`R_i + R_max,b + skin`), so a large grain visits a box only somewhat larger
    /// than itself (Ogarko & Luding 2012). Pairs are grouped by the searching grain.
    #[default]
    FromLarger,
    /// The grain of the finer level searches the coarser levels. Each small grain then
    /// visits a box of side about `3 × cell` of the coarse level; this is the direction
    /// that keeps every pair grouped by its smaller grain, and it is measured as a
    /// comparison (it is slower for broad distributions).
    FromSmaller,
}

/// A request for one level: the grains with radius up to `upper_radius` (and above the
/// previous level's), binned in cells of `cell_size`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LevelRequest {
    pub upper_radius: f64,
    /// Cell size; `None`: `cell_factor × (2 R_max + skin)` of the level's grains.
    pub cell_size: Option<f64>,
    pub cell_factor: f64,
}

/// Levels, binning and the chunked, parallel, deterministic query.
#[derive(Debug, Clone, Default)]
pub(crate) struct MultiGrid {
    pub levels: Vec<Level>,
    /// Level of each grain.
    pub level_of: Vec<u8>,
    /// Sorted slot of each grain within its level.
    pub slot_of: Vec<u32>,
    /// `[x, y, z, R]` of each grain (wrapped), in index order.
    pub packed: Vec<[f64; 4]>,
    /// Per-chunk pair buffers and candidate scratch, reused across rebuilds.
    chunks: Vec<(Vec<[u32; 2]>, Vec<u32>)>,
    /// Each chunk's pair count and scratch length at the last query: after a
    /// [`release`](Self::release) the next query sizes its buffers from them (one
    /// allocation each, not a doubling series).
    chunk_sizes: Vec<(usize, usize)>,
    pub skin: f64,
    pub direction: CrossLevelSearch,
    /// Whether [`bin`](Self::bin) has run since the last change of input.
    pub binned: bool,
}

impl MultiGrid {
    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.levels.iter().map(Level::heap_bytes).sum::<usize>()
            + self.levels.capacity() * size_of::<Level>()
            + self.level_of.capacity()
            + self.slot_of.capacity() * size_of::<u32>()
            + self.packed.capacity() * size_of::<[f64; 4]>()
            + self.chunk_sizes.capacity() * size_of::<(usize, usize)>()
            + self
                .chunks
                .iter()
                .map(|c| c.0.capacity() * size_of::<[u32; 2]>() + c.1.capacity() * size_of::<u32>())
                .sum::<usize>()
    }

    /// Frees every binned array and buffer (the next [`bin`](Self::bin) allocates
    /// again); the grid must be binned before the next query.
    pub fn release(&mut self) {
        for level in &mut self.levels {
            level.release();
        }
        self.level_of = Vec::new();
        self.slot_of = Vec::new();
        self.packed = Vec::new();
        self.chunks = Vec::new();
        self.binned = false;
    }

    /// Sorts the (already packed) grains into levels and bins every level.
    pub fn bin(
        &mut self,
        requests: &[LevelRequest],
        extents: &[(f64, f64); 3],
        domain: &Domain,
        skin: f64,
    ) {
        self.skin = skin;
        let n_levels = requests.len().clamp(1, 255);
        self.levels.resize_with(n_levels, Level::default);
        self.levels.truncate(n_levels);
        for level in &mut self.levels {
            level.unsorted.clear();
            level.max_radius = 0.0;
        }
        // each grain's level, then each level's grains (its list sized first: one
        // allocation per level after a release, not a doubling series)
        self.level_of.clear();
        self.level_of.reserve(self.packed.len());
        let mut counts = [0usize; 256];
        for p in &self.packed {
            let r = p[3];
            let l = requests[..n_levels - 1]
                .iter()
                .position(|q| r <= q.upper_radius)
                .unwrap_or(n_levels - 1);
            self.level_of.push(l as u8);
            counts[l] += 1;
        }
        for (level, &count) in self.levels.iter_mut().zip(&counts) {
            level.unsorted.reserve(count);
        }
        for (i, (p, &l)) in self.packed.iter().zip(&self.level_of).enumerate() {
            let level = &mut self.levels[l as usize];
            level.unsorted.push(i as u32);
            level.max_radius = level.max_radius.max(p[3]);
        }
        let cell_cap = CELLS_PER_GRAIN_CAP * self.packed.len() + MIN_CELL_CAP;
        let packed = &self.packed;
        self.slot_of.clear();
        self.slot_of.resize(packed.len(), 0);
        for (level, q) in self.levels.iter_mut().zip(requests) {
            level.cell_size = match q.cell_size {
                Some(h) if h > 0.0 && h.is_finite() => h,
                _ => q.cell_factor.max(1e-3) * (2.0 * level.max_radius + skin),
            };
            level.bin(packed, extents, domain, cell_cap, skin, &mut self.slot_of);
        }
        self.binned = true;
    }

    /// [`query`](Self::query) into a pair list, refusing a grid that was never binned.
    pub fn query_binned(
        &mut self,
        pairs: &mut dem_core::PairList,
    ) -> Result<(), dem_core::NeighborError> {
        if !self.binned {
            return Err(dem_core::NeighborError::Other(
                "query before bin: call bin first".into(),
            ));
        }
        self.query(&mut pairs.pairs);
        Ok(())
    }

    /// Collects every candidate pair into `pairs`, grouped by the searching grain in
    /// index order.
    pub fn query(&mut self, pairs: &mut Vec<[u32; 2]>) {
        let n = self.packed.len();
        let n_chunks = n.div_ceil(QUERY_CHUNK);
        self.chunks
            .resize_with(n_chunks.max(self.chunks.len()), Default::default);
        let levels = &self.levels;
        let level_of = &self.level_of;
        let slot_of = &self.slot_of;
        let packed = &self.packed;
        let skin = self.skin;
        let direction = self.direction;
        let n_levels = levels.len();
        self.chunk_sizes.resize(n_chunks, (0, 0));
        let sizes = &self.chunk_sizes;
        self.chunks[..n_chunks]
            .par_iter_mut()
            .enumerate()
            .for_each(|(c, (out, scratch))| {
                out.clear();
                // (an eighth above the last query's, for the drift between rebuilds)
                let (pairs, candidates) = sizes[c];
                out.reserve(pairs + pairs / 8);
                scratch.reserve(candidates + candidates / 8);
                let start = c * QUERY_CHUNK;
                let end = (start + QUERY_CHUNK).min(n);
                for i in start..end {
                    let a = level_of[i] as usize;
                    let p = &packed[i];
                    let i = i as u32;
                    let searched = match direction {
                        CrossLevelSearch::FromLarger => 0..a + 1,
                        CrossLevelSearch::FromSmaller => a..n_levels,
                    };
                    for b in searched {
                        let own_slot = (a == b).then(|| slot_of[i as usize]);
                        levels[b].collect(i, p, skin, own_slot, scratch, out);
                    }
                }
            });
        for (size, (out, scratch)) in self.chunk_sizes.iter_mut().zip(&self.chunks) {
            *size = (out.len(), scratch.len());
        }
        pairs.clear();
        let total: usize = self.chunks[..n_chunks].iter().map(|c| c.0.len()).sum();
        pairs.reserve(total);
        for (chunk, _) in &self.chunks[..n_chunks] {
            pairs.extend_from_slice(chunk);
        }
    }
}
