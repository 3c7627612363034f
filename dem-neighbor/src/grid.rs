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
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite() && r.is_finite() && r >= 0.0)
        {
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

/// The cells a search box covers along one axis.
#[derive(Debug, Clone, Copy, Default)]
struct Span {
    segments: [Segment; 3],
    count: usize,
    /// The box covers the whole periodic axis: take the minimum image per candidate.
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
        let mut span = Span::default();
        if !self.periodic {
            span.segments[0] = Segment {
                first: self.cell(x - reach),
                last: self.cell(x + reach),
                offset: 0.0,
            };
            span.count = 1;
            return span;
        }
        let n = i64::from(self.n);
        let c0 = self.raw_cell(x - reach);
        let c1 = self.raw_cell(x + reach);
        if c1 - c0 + 1 >= n {
            span.segments[0] = Segment {
                first: 0,
                last: self.n - 1,
                offset: 0.0,
            };
            span.count = 1;
            span.min_image = true;
            return span;
        }
        // fewer than n cells: each wrapped cell appears once, with its image offset
        let k0 = c0.div_euclid(n);
        let k1 = c1.div_euclid(n);
        for k in k0..=k1 {
            let first = c0.max(k * n) - k * n;
            let last = c1.min(k * n + n - 1) - k * n;
            span.segments[span.count] = Segment {
                first: first as u32,
                last: last as u32,
                offset: -(k as f64) * self.length,
            };
            span.count += 1;
        }
        span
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

    /// Bins the grains listed in `self.unsorted` (ascending indices) with cells of at
    /// least `cell_size`, over `extents`.
    fn bin(
        &mut self,
        all: &[[f64; 4]],
        extents: &[(f64, f64); 3],
        domain: &Domain,
        cell_cap: usize,
    ) {
        let mut h = self.cell_size.max(f64::MIN_POSITIVE);
        loop {
            for k in 0..3 {
                let (lo, extent) = extents[k];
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
        }
        for c in (1..=n_cells).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
    }

    /// Appends `[i, j]` for every grain `j` of this level with
    /// `|r_i − r_j| < R_i + R_j + skin` (minimum image); with `only_higher`, only
    /// `j > i`.
    #[inline]
    pub fn collect(
        &self,
        i: u32,
        p: &[f64; 4],
        skin: f64,
        only_higher: bool,
        out: &mut Vec<[u32; 2]>,
    ) {
        if self.members.is_empty() {
            return;
        }
        let reach = p[3] + self.max_radius + skin;
        // a tiny pad so that no rounding in the cell arithmetic can drop a pair
        let reach = reach + 1e-9 * (reach + 1.0);
        let [ax, ay, az] = self.axes;
        let sx = ax.span(p[0], reach);
        let sy = ay.span(p[1], reach);
        let sz = az.span(p[2], reach);
        if sx.min_image || sy.min_image || sz.min_image {
            let mi = [
                sx.min_image.then_some(ax.length),
                sy.min_image.then_some(ay.length),
                sz.min_image.then_some(az.length),
            ];
            self.collect_spans::<true>(i, p, skin, only_higher, [&sx, &sy, &sz], mi, out);
        } else {
            self.collect_spans::<false>(i, p, skin, only_higher, [&sx, &sy, &sz], [None; 3], out);
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn collect_spans<const MIN_IMAGE: bool>(
        &self,
        i: u32,
        p: &[f64; 4],
        skin: f64,
        only_higher: bool,
        [sx, sy, sz]: [&Span; 3],
        mi: [Option<f64>; 3],
        out: &mut Vec<[u32; 2]>,
    ) {
        let nx = self.axes[0].n as usize;
        let ny = self.axes[1].n as usize;
        let (xi, yi, zi, ri) = (p[0], p[1], p[2], p[3]);
        for seg_z in &sz.segments[..sz.count] {
            for cz in seg_z.first..=seg_z.last {
                for seg_y in &sy.segments[..sy.count] {
                    for cy in seg_y.first..=seg_y.last {
                        let row = (cz as usize * ny + cy as usize) * nx;
                        for seg_x in &sx.segments[..sx.count] {
                            let s0 = self.cell_start[row + seg_x.first as usize] as usize;
                            let s1 = self.cell_start[row + seg_x.last as usize + 1] as usize;
                            let members = &self.members[s0..s1];
                            let packed = &self.packed[s0..s1];
                            for (&j, q) in members.iter().zip(packed) {
                                if only_higher && j <= i {
                                    continue;
                                }
                                let mut dx = (xi - q[0]) + seg_x.offset;
                                let mut dy = (yi - q[1]) + seg_y.offset;
                                let mut dz = (zi - q[2]) + seg_z.offset;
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
                                if closer_than(dx, dy, dz, cutoff) {
                                    out.push([i, j]);
                                }
                            }
                        }
                    }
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
    /// `[x, y, z, R]` of each grain (wrapped), in index order.
    pub packed: Vec<[f64; 4]>,
    /// Per-chunk pair buffers, reused across rebuilds.
    chunks: Vec<Vec<[u32; 2]>>,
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
            + self.packed.capacity() * size_of::<[f64; 4]>()
            + self
                .chunks
                .iter()
                .map(|c| c.capacity() * size_of::<[u32; 2]>())
                .sum::<usize>()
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
        self.level_of.clear();
        self.level_of.reserve(self.packed.len());
        for (i, p) in self.packed.iter().enumerate() {
            let r = p[3];
            let l = requests[..n_levels - 1]
                .iter()
                .position(|q| r <= q.upper_radius)
                .unwrap_or(n_levels - 1);
            self.level_of.push(l as u8);
            let level = &mut self.levels[l];
            level.unsorted.push(i as u32);
            level.max_radius = level.max_radius.max(r);
        }
        let cell_cap = CELLS_PER_GRAIN_CAP * self.packed.len() + MIN_CELL_CAP;
        let packed = &self.packed;
        for (level, q) in self.levels.iter_mut().zip(requests) {
            level.cell_size = match q.cell_size {
                Some(h) if h > 0.0 && h.is_finite() => h,
                _ => q.cell_factor.max(1e-3) * (2.0 * level.max_radius + skin),
            };
            level.bin(packed, extents, domain, cell_cap);
        }
        self.binned = true;
    }

    /// Collects every candidate pair into `pairs`, grouped by the searching grain in
    /// index order.
    pub fn query(&mut self, pairs: &mut Vec<[u32; 2]>) {
        let n = self.packed.len();
        let n_chunks = n.div_ceil(QUERY_CHUNK);
        self.chunks.resize_with(n_chunks.max(self.chunks.len()), Vec::new);
        let levels = &self.levels;
        let level_of = &self.level_of;
        let packed = &self.packed;
        let skin = self.skin;
        let direction = self.direction;
        let n_levels = levels.len();
        self.chunks[..n_chunks]
            .par_iter_mut()
            .enumerate()
            .for_each(|(c, out)| {
                out.clear();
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
                        levels[b].collect(i, p, skin, a == b, out);
                    }
                }
            });
        pairs.clear();
        let total: usize = self.chunks[..n_chunks].iter().map(Vec::len).sum();
        pairs.reserve(total);
        for chunk in &self.chunks[..n_chunks] {
            pairs.extend_from_slice(chunk);
        }
    }
}
