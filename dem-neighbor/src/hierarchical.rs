//! The hierarchical multi-level grid for broad size distributions (after Ogarko &
//! Luding 2012 and Krijgsman, Ogarko & Luding 2014).
//!
//! Grains are sorted into levels by radius; each level has its own grid with cells
//! sized for its own largest grain (`2 R_max,ℓ + skin` by default). Pairs within a level
//! are found as in a cell list (`j > i`); a pair across levels is found once, by the
//! grain of the coarser level searching the finer level's grid over the box
//! `r_i ± (R_i + R_max,b + skin)` (or, as a comparison, the other way round, see
//! [`CrossLevelSearch`]).
//!
//! The levels are chosen automatically from the size distribution ([`LevelPlan::Auto`])
//! by minimising a cost model of the search (cells, rows and distance checks visited
//! per grain, plus binning), or set by hand ([`LevelPlan::Manual`]).

use crate::TwoPhaseFinder;
use crate::grid::{
    CrossLevelSearch, LevelRequest, MultiGrid, PackSummary, extents, pack_positions,
};
use dem_core::{Domain, NeighborError, NeighborFinder, PairList, Vec3};

/// One level asked for by hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelSpec {
    /// The level holds the grains with radius up to this (and above the previous
    /// level's bound); the last level takes every larger grain whatever its bound.
    pub upper_radius: f64,
    /// Cell size; `None` for `cell_factor × (2 R_max + skin)` of the level's grains.
    pub cell_size: Option<f64>,
}

/// How the levels are chosen.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum LevelPlan {
    /// From the size distribution, by minimising the cost model; recomputed whenever
    /// the radii, the skin or the periodic lengths change.
    #[default]
    Auto,
    /// These levels, in increasing `upper_radius`.
    Manual(Vec<LevelSpec>),
}

/// What one level of the last binning looks like (for reports and tuning).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelInfo {
    /// Grains in the level.
    pub grains: usize,
    /// Largest radius in it.
    pub max_radius: f64,
    /// Upper radius bound of the level (infinite for the last).
    pub upper_radius: f64,
    /// Cell size asked for.
    pub cell_size: f64,
    /// Cells per axis actually used (cells are at least `cell_size` wide).
    pub cells: [u32; 3],
}

/// Hierarchical multi-level grid: grains sorted into levels by radius, one cell grid per
/// level, and each pair across levels found once (by default from the coarser level).
#[derive(Debug, Clone)]
pub struct HierarchicalGrid {
    grid: MultiGrid,
    plan: LevelPlan,
    /// Cell size of automatic levels as a multiple of `2 R_max,ℓ + skin`.
    cell_factor: f64,
    /// At most this many automatic levels.
    max_levels: usize,
    chosen: Vec<LevelRequest>,
    fingerprint: Option<Fingerprint>,
    scratch_radii: Vec<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Fingerprint {
    n: usize,
    summary_radii: (f64, f64, f64),
    skin: f64,
    lengths: [f64; 3],
}

impl Default for HierarchicalGrid {
    fn default() -> Self {
        Self::new()
    }
}

impl HierarchicalGrid {
    /// Automatic levels, cells of `2 R_max,ℓ + skin`, coarse grains search fine levels.
    pub fn new() -> Self {
        Self {
            grid: MultiGrid::default(),
            plan: LevelPlan::Auto,
            cell_factor: 1.0,
            max_levels: 8,
            chosen: Vec::new(),
            fingerprint: None,
            scratch_radii: Vec::new(),
        }
    }

    /// Levels set by hand. Bounds must be finite, positive and increasing, and cell
    /// sizes (where given) finite and positive.
    pub fn with_levels(levels: Vec<LevelSpec>) -> Result<Self, NeighborError> {
        if levels.is_empty() || levels.len() > 255 {
            return Err(NeighborError::Other(format!(
                "{} levels asked for; between 1 and 255 are allowed",
                levels.len()
            )));
        }
        for (k, l) in levels.iter().enumerate() {
            if !(l.upper_radius.is_finite() && l.upper_radius > 0.0) {
                return Err(NeighborError::Other(format!(
                    "level {k}: upper_radius = {} must be finite and > 0",
                    l.upper_radius
                )));
            }
            if k > 0 && l.upper_radius <= levels[k - 1].upper_radius {
                return Err(NeighborError::Other(format!(
                    "level {k}: upper_radius = {} must exceed level {}'s {}",
                    l.upper_radius,
                    k - 1,
                    levels[k - 1].upper_radius
                )));
            }
            if let Some(h) = l.cell_size {
                if !(h.is_finite() && h > 0.0) {
                    return Err(NeighborError::Other(format!(
                        "level {k}: cell_size = {h} must be finite and > 0"
                    )));
                }
            }
        }
        let mut g = Self::new();
        g.plan = LevelPlan::Manual(levels);
        Ok(g)
    }

    /// Sets which grain of a cross-level pair searches (default
    /// [`CrossLevelSearch::FromLarger`]).
    pub fn with_cross_level_search(mut self, direction: CrossLevelSearch) -> Self {
        self.grid.direction = direction;
        self
    }

    /// Sets the cell size factor of automatic levels (cells of
    /// `factor × (2 R_max,ℓ + skin)`); must be finite and > 0.
    pub fn with_cell_factor(mut self, factor: f64) -> Result<Self, NeighborError> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(NeighborError::Other(format!(
                "cell factor {factor} must be finite and > 0"
            )));
        }
        self.cell_factor = factor;
        self.fingerprint = None;
        Ok(self)
    }

    /// Caps the number of automatic levels (1 gives a uniform cell list).
    pub fn with_max_levels(mut self, max_levels: usize) -> Self {
        self.max_levels = max_levels.clamp(1, 255);
        self.fingerprint = None;
        self
    }

    /// The levels of the last binning, finest first.
    pub fn levels(&self) -> Vec<LevelInfo> {
        self.grid
            .levels
            .iter()
            .zip(&self.chosen)
            .map(|(l, q)| LevelInfo {
                grains: l.members.len(),
                max_radius: l.max_radius,
                upper_radius: q.upper_radius,
                cell_size: l.cell_size,
                cells: [l.axes[0].n, l.axes[1].n, l.axes[2].n],
            })
            .collect()
    }

    fn choose_levels(
        &mut self,
        summary: &PackSummary,
        ext: &[(f64, f64); 3],
        periodic: [bool; 3],
        skin: f64,
    ) {
        match &self.plan {
            LevelPlan::Manual(specs) => {
                self.chosen.clear();
                for (k, s) in specs.iter().enumerate() {
                    self.chosen.push(LevelRequest {
                        upper_radius: if k + 1 == specs.len() {
                            f64::INFINITY
                        } else {
                            s.upper_radius
                        },
                        cell_size: s.cell_size,
                        cell_factor: self.cell_factor,
                    });
                }
            }
            LevelPlan::Auto => {
                let fp = Fingerprint {
                    n: self.grid.packed.len(),
                    summary_radii: (summary.min_radius, summary.max_radius, summary.radius_sum),
                    skin,
                    // open axes change extent every rebuild: only radii, skin and the
                    // periodic lengths decide whether to plan again
                    lengths: [0, 1, 2].map(|k| if periodic[k] { ext[k].1 } else { 0.0 }),
                };
                if self.fingerprint == Some(fp) && !self.chosen.is_empty() {
                    return;
                }
                self.scratch_radii.clear();
                self.scratch_radii
                    .extend(self.grid.packed.iter().map(|p| p[3]));
                let buckets = size_buckets(&mut self.scratch_radii);
                let model = CostModel {
                    extents: ext.map(|e| e.1),
                    skin,
                    cell_factor: self.cell_factor,
                    direction: self.grid.direction,
                };
                let cuts = model.best_partition(&buckets, self.max_levels);
                self.chosen.clear();
                for (k, &end) in cuts.iter().enumerate() {
                    let upper = if k + 1 == cuts.len() {
                        f64::INFINITY
                    } else {
                        buckets[end - 1].max_radius
                    };
                    self.chosen.push(LevelRequest {
                        upper_radius: upper,
                        cell_size: None,
                        cell_factor: self.cell_factor,
                    });
                }
                self.fingerprint = Some(fp);
            }
        }
    }
}

impl TwoPhaseFinder for HierarchicalGrid {
    fn bin(
        &mut self,
        positions: &[Vec3],
        radii: &[f64],
        domain: &Domain,
        skin: f64,
    ) -> Result<(), NeighborError> {
        crate::check_skin(skin)?;
        let summary = pack_positions(positions, radii, domain, &mut self.grid.packed)?;
        let ext = extents(domain, &summary);
        self.choose_levels(&summary, &ext, domain.periodic, skin);
        self.grid.bin(&self.chosen, &ext, domain, skin);
        Ok(())
    }

    fn query(&mut self, pairs: &mut PairList) -> Result<(), NeighborError> {
        self.grid.query_binned(pairs)
    }
}

impl NeighborFinder for HierarchicalGrid {
    fn rebuild(
        &mut self,
        positions: &[Vec3],
        radii: &[f64],
        domain: &Domain,
        skin: f64,
        pairs: &mut PairList,
    ) -> Result<(), NeighborError> {
        self.bin(positions, radii, domain, skin)?;
        self.query(pairs)
    }

    fn name(&self) -> &'static str {
        match self.grid.direction {
            CrossLevelSearch::FromLarger => "hierarchical grid",
            CrossLevelSearch::FromSmaller => "hierarchical grid (small searches large)",
        }
    }

    fn heap_bytes(&self) -> usize {
        self.grid.heap_bytes()
            + self.scratch_radii.capacity() * std::mem::size_of::<f64>()
            + self.chosen.capacity() * std::mem::size_of::<LevelRequest>()
    }

    fn release_memory(&mut self) {
        self.grid.release();
        self.scratch_radii = Vec::new();
    }
}

/// A group of grains of about one size (the unit the level planner partitions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizeBucket {
    /// Grains in the bucket.
    pub count: usize,
    /// Largest radius in it.
    pub max_radius: f64,
}

/// Distinct radii (up to 24 of them) or geometric bins of ratio 1.15, in increasing
/// radius. Sorts `radii` in place.
pub fn size_buckets(radii: &mut [f64]) -> Vec<SizeBucket> {
    radii.sort_unstable_by(f64::total_cmp);
    let mut distinct: Vec<SizeBucket> = Vec::new();
    for &r in radii.iter() {
        match distinct.last_mut() {
            Some(b) if b.max_radius == r => b.count += 1,
            _ => distinct.push(SizeBucket {
                count: 1,
                max_radius: r,
            }),
        }
        if distinct.len() > 24 {
            break;
        }
    }
    if distinct.len() <= 24 {
        return distinct;
    }
    let r_max = radii.last().copied().unwrap_or(0.0);
    let r_min = radii
        .first()
        .copied()
        .unwrap_or(0.0)
        .max(r_max * 1e-6)
        .max(f64::MIN_POSITIVE);
    let ratio: f64 = 1.15;
    let mut bins: Vec<SizeBucket> = Vec::new();
    let mut bound = r_min * ratio;
    for &r in radii.iter() {
        while r > bound {
            bound *= ratio;
            if bins.last().is_some_and(|b| b.count > 0) {
                bins.push(SizeBucket {
                    count: 0,
                    max_radius: 0.0,
                });
            }
        }
        if bins.is_empty() {
            bins.push(SizeBucket {
                count: 0,
                max_radius: 0.0,
            });
        }
        if let Some(b) = bins.last_mut() {
            b.count += 1;
            b.max_radius = r;
        }
    }
    bins.retain(|b| b.count > 0);
    bins
}

/// The cost model of a level plan (arbitrary units, about nanoseconds on one core).
#[derive(Debug, Clone, Copy)]
struct CostModel {
    extents: [f64; 3],
    skin: f64,
    cell_factor: f64,
    direction: CrossLevelSearch,
}

/// Cost of one candidate distance check.
const COST_CHECK: f64 = 1.0;
/// Cost of one row (one slice of x-contiguous cells).
const COST_ROW: f64 = 3.0;
/// Cost of setting up one level's search box for one grain.
const COST_SEARCH: f64 = 15.0;
/// Cost of binning one grain.
const COST_BIN: f64 = 6.0;
/// Cost per cell of a grid (prefix sum, memory).
const COST_CELL: f64 = 1.0;

#[derive(Debug, Clone, Copy)]
struct LevelShape {
    count: usize,
    max_radius: f64,
    h: [f64; 3],
    n: [f64; 3],
    density: f64,
}

impl CostModel {
    fn shape(&self, buckets: &[SizeBucket]) -> LevelShape {
        let count: usize = buckets.iter().map(|b| b.count).sum();
        let max_radius = buckets.iter().map(|b| b.max_radius).fold(0.0, f64::max);
        let h0 = self.cell_factor * (2.0 * max_radius + self.skin);
        let mut h = [h0; 3];
        let mut n = [1.0; 3];
        let mut volume = 1.0;
        for k in 0..3 {
            let e = self.extents[k];
            if e > h0 && h0 > 0.0 {
                n[k] = (e / h0).floor();
                h[k] = e / n[k];
            } else {
                h[k] = e.max(h0).max(1e-300);
            }
            volume *= e.max(h0).max(1e-300);
        }
        LevelShape {
            count,
            max_radius,
            h,
            n,
            density: count as f64 / volume,
        }
    }

    /// Cost of grains of radius `radius` (`count` of them) searching level `b`.
    fn search_cost(&self, count: usize, radius: f64, b: &LevelShape, same: bool) -> f64 {
        if b.count == 0 {
            return 0.0;
        }
        let reach = radius + b.max_radius + self.skin;
        let mut volume = 1.0;
        let cells = [0, 1, 2].map(|k| (2.0 * reach / b.h[k] + 1.0).min(b.n[k]));
        for (c, h) in cells.iter().zip(&b.h) {
            volume *= c * h;
        }
        let checks = b.density * volume * if same { 0.5 } else { 1.0 };
        count as f64 * (COST_SEARCH + COST_ROW * cells[1] * cells[2] + COST_CHECK * checks)
    }

    /// Cost of the levels made of `buckets` cut at `cuts` (exclusive ends).
    fn cost(&self, buckets: &[SizeBucket], cuts: &[usize]) -> f64 {
        let mut shapes = Vec::with_capacity(cuts.len());
        let mut start = 0;
        for &end in cuts {
            shapes.push((start, end, self.shape(&buckets[start..end])));
            start = end;
        }
        let mut total = 0.0;
        for (a, &(s, e, ref shape)) in shapes.iter().enumerate() {
            total += COST_BIN * shape.count as f64 + COST_CELL * shape.n.iter().product::<f64>();
            let searched = match self.direction {
                CrossLevelSearch::FromLarger => 0..a + 1,
                CrossLevelSearch::FromSmaller => a..shapes.len(),
            };
            for b in searched {
                for bucket in &buckets[s..e] {
                    total +=
                        self.search_cost(bucket.count, bucket.max_radius, &shapes[b].2, a == b);
                }
            }
        }
        total
    }

    /// The cheapest contiguous partition of the buckets into at most `max_levels`
    /// levels, as exclusive end indices: exhaustive for up to 13 buckets, else greedy
    /// merging of neighbouring levels.
    fn best_partition(&self, buckets: &[SizeBucket], max_levels: usize) -> Vec<usize> {
        let b = buckets.len();
        if b <= 1 {
            return vec![b.max(1)];
        }
        if b <= 13 {
            let mut best = (f64::INFINITY, vec![b]);
            for mask in 0u32..(1 << (b - 1)) {
                if mask.count_ones() as usize + 1 > max_levels {
                    continue;
                }
                let mut cuts: Vec<usize> = (0..b - 1)
                    .filter(|k| mask & (1 << k) != 0)
                    .map(|k| k + 1)
                    .collect();
                cuts.push(b);
                let c = self.cost(buckets, &cuts);
                if c < best.0 {
                    best = (c, cuts);
                }
            }
            return best.1;
        }
        let mut cuts: Vec<usize> = (1..=b).collect();
        loop {
            let current = self.cost(buckets, &cuts);
            let mut best: Option<(f64, usize)> = None;
            for k in 0..cuts.len() - 1 {
                let mut trial = cuts.clone();
                trial.remove(k);
                let c = self.cost(buckets, &trial);
                if best.is_none_or(|(bc, _)| c < bc) {
                    best = Some((c, k));
                }
            }
            match best {
                Some((c, k)) if c < current || cuts.len() > max_levels => {
                    cuts.remove(k);
                }
                _ => break,
            }
        }
        cuts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_of_distinct_and_continuous_radii() {
        let mut r = vec![1.0, 0.5, 1.0, 2.0, 0.5, 0.5];
        let b = size_buckets(&mut r);
        assert_eq!(
            b,
            vec![
                SizeBucket {
                    count: 3,
                    max_radius: 0.5
                },
                SizeBucket {
                    count: 2,
                    max_radius: 1.0
                },
                SizeBucket {
                    count: 1,
                    max_radius: 2.0
                }
            ]
        );
        let mut r: Vec<f64> = (0..1000).map(|k| 0.5 + 0.01 * k as f64).collect();
        let b = size_buckets(&mut r);
        assert!(b.len() > 10 && b.len() < 40, "{}", b.len());
        assert_eq!(b.iter().map(|b| b.count).sum::<usize>(), 1000);
        assert!(b.windows(2).all(|w| w[0].max_radius < w[1].max_radius));
    }

    #[test]
    fn planner_separates_the_paper_giant() {
        // 10962 type-4 grains and one d = 21.39 grain in L = 54.241
        let buckets = [
            SizeBucket {
                count: 10962,
                max_radius: 1.106,
            },
            SizeBucket {
                count: 1,
                max_radius: 10.695,
            },
        ];
        let model = CostModel {
            extents: [54.241; 3],
            skin: 0.4,
            cell_factor: 1.0,
            direction: CrossLevelSearch::FromLarger,
        };
        assert_eq!(model.best_partition(&buckets, 8), vec![1, 2]);
        assert_eq!(model.best_partition(&buckets, 1), vec![2]);
        // a monodisperse powder stays one level
        assert_eq!(model.best_partition(&buckets[..1], 8), vec![1]);
    }
}
