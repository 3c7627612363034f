//! Mixing cubes: per-cube mixing index `δΘ`, local strain rate `γ̇_loc` and coordination
//! number `n_c`, and their z-plane averages.
//!
//! Conventions (SPEC "Mixing cubes", made exact here):
//! - cubes of side `a` tile the box from its lower corner `lo`; only whole cubes are used,
//!   so along each axis there are `⌊L/a⌋` cubes (with a relative tolerance of 1e-9, so that
//!   `L = 54` and `a = 27` give two cubes even after round-off) and the remainder slab at
//!   the far faces is not sampled;
//! - a grain belongs to the cube holding its centre (positions are wrapped along the
//!   periodic axes first); a cube is the half-open box `[lo + i a, lo + (i+1) a)`;
//! - `N_type` is the number of grain types present in the whole snapshot (7 for the
//!   paper's powder), and the global proportions `ρ_s/ρ` are taken over every grain of the
//!   snapshot, sampled or not (they are the powder's composition);
//! - an empty cube has no local composition: its `δΘ`, `γ̇_loc` and `n_c` are `None`,
//!   and it is left out of the z-plane averages (which count the cubes they average).

use crate::Observable;
use crate::check;
use crate::error::{AnalysisError, Result};
use dem_core::{Domain, Snapshot, Vec3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The paper's mixing cube side `a = 27` (SPEC parameter table).
pub const DEFAULT_CUBE_SIDE: f64 = 27.0;

/// Relative tolerance on `L/a` when counting whole cubes.
const WHOLE_CUBE_TOLERANCE: f64 = 1e-9;

/// The most cubes a grid may have: cubes much smaller than a grain hold nothing, and
/// beyond this count the per-cube arrays alone take gigabytes.
pub const MAX_CUBES: f64 = (1u64 << 24) as f64;

/// How the densities `ρ_loc,s`, `ρ_s` of the mixing index are weighted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Weighting {
    /// Mass densities (SPEC default: the powder is specified by weight).
    #[default]
    Mass,
    /// Number densities.
    Number,
}

impl Weighting {
    /// The name written in output headers: `"mass"` or `"number"`.
    pub fn name(&self) -> &'static str {
        match self {
            Weighting::Mass => "mass",
            Weighting::Number => "number",
        }
    }
}

/// Settings of the cube analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CubeSettings {
    /// Cube side `a` (SPEC default 27).
    pub side: f64,
    /// Density weighting of the mixing index `δΘ`.
    pub weighting: Weighting,
    /// Whether the snapshot's contact list is meaningful. A snapshot read from a plain
    /// dump carries no contacts: set `false` and the coordination numbers are `None`
    /// (an empty contact list cannot tell "no contacts" from "contacts not recorded").
    pub with_coordination: bool,
}

impl Default for CubeSettings {
    fn default() -> Self {
        Self {
            side: DEFAULT_CUBE_SIDE,
            weighting: Weighting::Mass,
            with_coordination: true,
        }
    }
}

impl CubeSettings {
    /// Settings for a snapshot built from a dump: no contacts, so no coordination.
    pub fn for_dump(side: f64, weighting: Weighting) -> Self {
        Self {
            side,
            weighting,
            with_coordination: false,
        }
    }
}

/// The tiling of the box by whole cubes of side `a`, from the box's lower corner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CubeGrid {
    /// Cube side `a`.
    pub side: f64,
    /// Lower corner of cube (0, 0, 0): the box's lower corner.
    pub origin: Vec3,
    /// Number of whole cubes along x, y, z: `⌊L_k / a⌋`.
    pub counts: [usize; 3],
}

impl CubeGrid {
    /// The whole cubes of side `side` in `domain`; fails if `side` is not finite and
    /// positive, or longer than an edge of the box.
    pub fn new(domain: &Domain, side: f64) -> Result<Self> {
        if !(side.is_finite() && side > 0.0) {
            return Err(AnalysisError::InvalidCubeSide(side));
        }
        let lengths = check::box_lengths(domain)?;
        let mut counts = [0usize; 3];
        for k in 0..3 {
            let n = (lengths[k] / side * (1.0 + WHOLE_CUBE_TOLERANCE)).floor();
            if n < 1.0 {
                return Err(AnalysisError::CubeLargerThanBox {
                    side,
                    axis: dem_core::domain::AXIS_NAMES[k],
                    length: lengths[k],
                });
            }
            counts[k] = n as usize;
        }
        let cubes: f64 = counts.iter().map(|&n| n as f64).product();
        if cubes > MAX_CUBES {
            return Err(AnalysisError::TooManyCubes {
                side,
                cubes,
                smallest_side: lengths.iter().copied().fold(f64::INFINITY, f64::min)
                    / MAX_CUBES.cbrt().floor(),
            });
        }
        Ok(Self {
            side,
            origin: domain.lo,
            counts,
        })
    }

    /// Number of cubes.
    pub fn len(&self) -> usize {
        self.counts[0] * self.counts[1] * self.counts[2]
    }

    /// Whether the grid has no cube (never, for a grid built by [`CubeGrid::new`]).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Linear index of cube `(ix, iy, iz)`: `ix + n_x (iy + n_y iz)` (z-planes are
    /// contiguous blocks of `n_x n_y` cubes).
    pub fn index(&self, ix: usize, iy: usize, iz: usize) -> usize {
        ix + self.counts[0] * (iy + self.counts[1] * iz)
    }

    /// The `(ix, iy, iz)` of linear index `k`.
    pub fn coordinates(&self, k: usize) -> [usize; 3] {
        let (nx, ny) = (self.counts[0].max(1), self.counts[1].max(1));
        [k % nx, (k / nx) % ny, k / (nx * ny)]
    }

    /// Lower corner of cube `k`.
    pub fn lower_corner(&self, k: usize) -> Vec3 {
        let [ix, iy, iz] = self.coordinates(k);
        self.origin + Vec3::new(ix as f64, iy as f64, iz as f64) * self.side
    }

    /// Label of z-plane `iz`: its lower z, `lo_z + iz·a` (0, 27, 54, … in the paper's box).
    pub fn plane_z(&self, iz: usize) -> f64 {
        self.origin.z + iz as f64 * self.side
    }

    /// The cube holding a grain centre at `position` (wrapped first along the periodic
    /// axes of `domain`), or `None` in the unsampled remainder or outside the box.
    pub fn cube_of(&self, position: &Vec3, domain: &Domain) -> Option<usize> {
        let mut p = *position;
        domain.wrap(&mut p);
        let mut ijk = [0usize; 3];
        for k in 0..3 {
            let s = ((p[k] - self.origin[k]) / self.side).floor();
            if !(s >= 0.0 && s < self.counts[k] as f64) {
                return None;
            }
            ijk[k] = s as usize;
        }
        Some(self.index(ijk[0], ijk[1], ijk[2]))
    }
}

/// The mixing index of one cube, `δΘ = (1/N_type) Σ_s | ρ_loc,s/ρ_loc − ρ_s/ρ |` (SPEC),
/// from the per-type weights (masses or counts) of the cube and of the whole system,
/// aligned by type. `N_type` is `global.len()`. `None` when the cube is empty (or the
/// system is, or the slices differ in length).
///
/// The volumes cancel: `ρ_loc,s/ρ_loc = w_loc,s / Σ_s w_loc,s`.
pub fn mixing_index(local: &[f64], global: &[f64]) -> Option<f64> {
    if local.len() != global.len() || global.is_empty() {
        return None;
    }
    let local_total: f64 = local.iter().sum();
    let global_total: f64 = global.iter().sum();
    if !(local_total > 0.0 && global_total > 0.0) {
        return None;
    }
    let sum: f64 = local
        .iter()
        .zip(global)
        .map(|(l, g)| (l / local_total - g / global_total).abs())
        .sum();
    Some(sum / global.len() as f64)
}

/// What one cube holds and its local observables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CubeObservation {
    /// Cube coordinates `(ix, iy, iz)`.
    pub index: [usize; 3],
    /// Lower corner of the cube.
    pub lower_corner: Vec3,
    /// Number of grains `N_loc` whose centre lies in the cube.
    pub grains: usize,
    /// Their total mass.
    pub mass: f64,
    /// Mixing index `δΘ` with the analysis's weighting; `None` for an empty cube.
    pub mixing_index: Option<f64>,
    /// Local strain rate `γ̇_loc = (1/N_loc) Σ_i v_x,i / z_i` (SPEC), `z_i` the height
    /// above the box floor `lo_z`; grains with `z_i ≤ 0` (centre on or below the floor,
    /// where `v_x/z` is undefined) are left out of both the sum and `N_loc`. `None` when
    /// no grain is left.
    pub local_strain_rate: Option<f64>,
    /// Coordination number `n_c`: mean number of pair contacts of the cube's grains
    /// (wall contacts not counted); `None` for an empty cube or without contacts.
    pub coordination: Option<f64>,
}

/// The cube analysis of one snapshot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CubeAnalysis {
    /// The tiling used.
    pub grid: CubeGrid,
    /// The weighting of `δΘ`.
    pub weighting: Weighting,
    /// The grain types present in the snapshot, in increasing order; `N_type` is their number.
    pub types: Vec<u32>,
    /// Global proportions `ρ_s/ρ` of these types with the weighting, over every grain.
    pub global_fractions: Vec<f64>,
    /// One entry per cube, in the grid's linear order.
    pub cubes: Vec<CubeObservation>,
    /// Grains whose centre lies in no whole cube (the remainder slabs).
    pub unsampled_grains: usize,
}

/// Averages over the cubes of one z-plane (SPEC: `⟨δΘ⟩`, `⟨γ̇_loc⟩`, `⟨n_c⟩`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlaneAverages {
    /// Label of the plane: its lower z (0, 27, 54, … in the paper's box).
    pub plane_z: f64,
    /// `⟨δΘ⟩` over the plane's non-empty cubes.
    pub delta_theta: Option<f64>,
    /// `⟨γ̇_loc⟩` over the plane's cubes that have a local strain rate.
    pub local_strain_rate: Option<f64>,
    /// `⟨n_c⟩` over the plane's non-empty cubes; `None` when the snapshot has no contacts
    /// (a dump) or every cube of the plane is empty.
    pub coordination: Option<f64>,
    /// Number of non-empty cubes averaged.
    pub cubes: usize,
    /// Number of empty cubes of the plane (left out of the averages).
    pub empty_cubes: usize,
}

fn mean_of(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let (sum, n) = values
        .flatten()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

impl CubeAnalysis {
    /// `N_type`, the number of grain types present in the snapshot.
    pub fn type_count(&self) -> usize {
        self.types.len()
    }

    /// The averages over each z-plane of cubes, from the bottom plane up.
    pub fn plane_averages(&self) -> Vec<PlaneAverages> {
        let per_plane = self.grid.counts[0] * self.grid.counts[1];
        (0..self.grid.counts[2])
            .map(|iz| {
                let plane = &self.cubes[iz * per_plane..(iz + 1) * per_plane];
                let filled: Vec<&CubeObservation> = plane.iter().filter(|c| c.grains > 0).collect();
                PlaneAverages {
                    plane_z: self.grid.plane_z(iz),
                    delta_theta: mean_of(filled.iter().map(|c| c.mixing_index)),
                    local_strain_rate: mean_of(filled.iter().map(|c| c.local_strain_rate)),
                    coordination: mean_of(filled.iter().map(|c| c.coordination)),
                    cubes: filled.len(),
                    empty_cubes: plane.len() - filled.len(),
                }
            })
            .collect()
    }
}

/// Runs the cube analysis of a snapshot (see the module docs for the conventions).
pub fn cube_analysis(snapshot: &Snapshot<'_>, settings: &CubeSettings) -> Result<CubeAnalysis> {
    check::grain_arrays(snapshot)?;
    if settings.with_coordination {
        check::contact_indices(snapshot)?;
    }
    let grid = CubeGrid::new(snapshot.domain, settings.side)?;
    let g = snapshot.grains;

    let type_slot: BTreeMap<u32, usize> = {
        let mut m: BTreeMap<u32, usize> = g.grain_type.iter().map(|&t| (t, 0)).collect();
        for (slot, v) in m.values_mut().enumerate() {
            *v = slot;
        }
        m
    };
    let types: Vec<u32> = type_slot.keys().copied().collect();
    let nt = types.len();
    let weight = |i: usize| match settings.weighting {
        Weighting::Mass => g.mass[i],
        Weighting::Number => 1.0,
    };

    let mut global = vec![0.0; nt];
    let nc = grid.len();
    let mut local = vec![0.0; nc * nt];
    let mut grains = vec![0usize; nc];
    let mut mass = vec![0.0; nc];
    let mut rate_sum = vec![0.0; nc];
    let mut rate_n = vec![0usize; nc];
    let mut contact_sum = vec![0u64; nc];
    let mut unsampled = 0;

    let mut contacts_of = vec![0u32; g.len()];
    if settings.with_coordination {
        for c in &snapshot.contacts.pairs {
            contacts_of[c.i as usize] += 1;
            contacts_of[c.j as usize] += 1;
        }
    }
    let floor = snapshot.domain.lo.z;
    for (i, &contacts) in contacts_of.iter().enumerate() {
        let slot = type_slot.get(&g.grain_type[i]).copied().unwrap_or(0);
        global[slot] += weight(i);
        let Some(k) = grid.cube_of(&g.position[i], snapshot.domain) else {
            unsampled += 1;
            continue;
        };
        local[k * nt + slot] += weight(i);
        grains[k] += 1;
        mass[k] += g.mass[i];
        let height = g.position[i].z - floor;
        if height > 0.0 {
            rate_sum[k] += g.velocity[i].x / height;
            rate_n[k] += 1;
        }
        contact_sum[k] += u64::from(contacts);
    }

    let global_total: f64 = global.iter().sum();
    let global_fractions = global
        .iter()
        .map(|w| {
            if global_total > 0.0 {
                w / global_total
            } else {
                0.0
            }
        })
        .collect();
    let cubes = (0..nc)
        .map(|k| {
            let n = grains[k];
            CubeObservation {
                index: grid.coordinates(k),
                lower_corner: grid.lower_corner(k),
                grains: n,
                mass: mass[k],
                mixing_index: mixing_index(&local[k * nt..(k + 1) * nt], &global),
                local_strain_rate: (rate_n[k] > 0).then(|| rate_sum[k] / rate_n[k] as f64),
                coordination: (settings.with_coordination && n > 0)
                    .then(|| contact_sum[k] as f64 / n as f64),
            }
        })
        .collect();
    Ok(CubeAnalysis {
        grid,
        weighting: settings.weighting,
        types,
        global_fractions,
        cubes,
        unsampled_grains: unsampled,
    })
}

/// The z-plane averages of a snapshot's cube analysis ([`cube_analysis`] then
/// [`CubeAnalysis::plane_averages`]). For a dump, use [`CubeSettings::for_dump`].
pub fn plane_averages(
    snapshot: &Snapshot<'_>,
    settings: &CubeSettings,
) -> Result<Vec<PlaneAverages>> {
    Ok(cube_analysis(snapshot, settings)?.plane_averages())
}

/// The cube analysis as an [`Observable`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MixingCubes {
    /// The settings.
    pub settings: CubeSettings,
}

impl Observable for MixingCubes {
    type Output = Result<CubeAnalysis>;
    fn measure(&self, snapshot: &Snapshot<'_>) -> Self::Output {
        cube_analysis(snapshot, &self.settings)
    }
}
