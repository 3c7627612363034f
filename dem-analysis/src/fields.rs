//! Coarse-grained (CG) profiles along z: volume fraction, densities, mean velocity,
//! contact and kinetic stress (all nine components), granular temperature, concentration
//! per grain type, the local shear rate `dv_x/dz` and a measured shear-band width.
//!
//! # Definitions
//!
//! **Grid.** The wall gap `[lo_z, hi_z]` (the domain's z bounds, `L = hi_z − lo_z`) is cut
//! into `points` equal cells of width `Δ = L/points`; the profile is given at the cell
//! centres `z_k = lo_z + (k + ½)Δ`. Integrals over z are `Σ_k f_k Δ`
//! ([`FieldProfile::integral`]): exact for [`CgKernel::Bins`], and for the smooth kernels
//! the midpoint rule on a field whose odd derivatives vanish at the walls (see the wall
//! treatment), so its error falls off fast with `Δ`.
//!
//! **Kernels** `φ(r)` (per unit length, 1D: the profile is integrated over x and y and
//! divided by the area `A = L_x L_y`):
//! - [`CgKernel::Bins`]: a grain counts, whole, in the cell holding its centre, with
//!   weight `1/Δ`;
//! - [`CgKernel::Gauss`]: `φ(r) = exp(−r²/2w²) / (√(2π) w erf(k/√2))` for `|r| < k w`
//!   (`w` = `width`, `k` = `cutoff_widths`), zero beyond: a Gaussian truncated at `k`
//!   widths and normalised on the truncated support;
//! - [`CgKernel::Lucy`]: `φ(r) = (5/4c) (1 + 3u)(1 − u)³`, `u = |r|/c < 1` (`c` =
//!   `cutoff`), the 1D normalisation of MercuryCG's Lucy polynomial.
//!
//! **Walls.** Kernel weight that would fall below `lo_z` or above `hi_z` is reflected
//! about that wall (the method of images: a point at `a` also deposits at `2 lo_z − a` and
//! `2 hi_z − a`), so every grain and every contact keeps its full weight inside the gap;
//! this needs the kernel's support half-width to be at most `L`. Heights outside the gap
//! (a centre pressed into a wall) are taken at the wall.
//!
//! **Point grains.** Each grain's volume, mass and momentum are smeared from its centre
//! with the kernel (the point coarse-graining of MercuryCG), not spread over its own
//! extent: a grain much wider than the kernel (the powder's 21.39 d grain against a
//! kernel 1 d wide) shows as a local peak of the volume fraction, above 1 where its
//! volume falls into a few d of height. Read such peaks as the grain's position, or
//! take a kernel wider than the grains.
//!
//! **Fields** at height `z`, with `w_i(z)` the (reflected) kernel weight of grain `i`:
//! number density `n = Σ w_i / A`; mass density `ρ = Σ m_i w_i / A`; volume fraction
//! `φ = Σ (4/3)π R_i³ w_i / A`; concentration of type `s`, `φ_s / φ` (its share of the
//! local solid volume); mean velocity `v̄ = Σ m_i v_i w_i / (ρ A)` (momentum over mass).
//!
//! **Contact stress** (SPEC "Stress tensor", same sign and branch vectors as
//! [`crate::stress_tensor`]): `σ^c_αβ(z) = (1/A) Σ_contacts r^α F^β ∫₀¹ w(z; ζ(s)) ds`, the
//! weight spread evenly along the branch, `ζ(s)` running from `z_i − r^z` to `z_i`
//! (for a pair that is `z_j` to `z_i`; for a wall contact, the wall to the centre). For
//! bins the line integral is the fraction of the segment inside each cell (exact); for
//! the kernels it is the difference of the kernel's antiderivative at the two ends over
//! the segment length (`erf` for Gauss, the integrated polynomial for Lucy), and a
//! three-point Gauss–Legendre rule for segments shorter than a thousandth of the kernel
//! width, where that difference would lose digits. Either way each contact's weight
//! integrates to exactly one over the gap, so `A ∫ σ^c dz = V σ` of
//! [`crate::stress_decomposition`].
//!
//! **Kinetic stress**: `σ^k_αβ(z) = (1/A) Σ_i m_i δv_i^α δv_i^β w_i(z)`, with the
//! fluctuation `δv_i = v_i − v̄(z_i)` relative to the CG mean velocity at the grain's own
//! height ([`FieldProfile::mean_velocity_at`]: the value of the grain's cell for bins,
//! linear interpolation between the neighbouring grid points for the kernels). Since
//! each grain's weight integrates to one, `A ∫ σ^k dz = Σ_i m_i δv_i ⊗ δv_i`. This is not
//! the sum behind [`crate::kinetic_temperature`]: that one removes only the x stream, as
//! a plain (unweighted) layer mean, while here all three components of the mass-weighted
//! mean are removed; the two agree for equal masses whose y and z velocities average to
//! zero in each cell, with bins as many as its layers (a test checks this).
//!
//! **Granular temperature**: `T(z) = tr σ^k / (3 n)`, the translational part of SPEC's
//! `T` per grain (no rotation), with the CG fluctuation above.
//!
//! **Shear rate**: `γ̇_k = (v̄_x,k+1 − v̄_x,k−1)/(2Δ)` (central differences on the grid,
//! one-sided at the end points), `None` where a value it needs is `None`.
//!
//! **Shear-band width** ([`FieldProfile::shear_band`]): with `g(z)` the linear interpolant
//! of `|γ̇_k|` between neighbouring grid points that both have a shear rate, the band is
//! the set of `z ∈ [z_0, z_{n−1}]` where `g(z) ≥ ½ max_k |γ̇_k|`; its width is the total
//! length of that set, with the crossings interpolated linearly.
//!
//! # Example
//!
//! ```
//! use dem_analysis::{fields, CgKernel, FieldSettings};
//! use dem_core::{ContactList, Domain, Grain, Grains, PairContact, Snapshot, Vec3};
//!
//! // Two unit grains pressed together along z by a force 2.0, in a 10 × 10 × 8 cell.
//! let a = Grain::at_rest(1, 1, 0.5, 1.0, Vec3::new(5.0, 5.0, 4.45));
//! let b = Grain::at_rest(2, 1, 0.5, 1.0, Vec3::new(5.0, 5.0, 3.55));
//! let grains = Grains::from_grains(&[a, b]);
//! let domain = Domain::shear_cell(10.0, 10.0, 8.0, Vec3::new(1.0, 0.0, 0.0));
//! let contacts = ContactList {
//!     pairs: vec![PairContact {
//!         i: 0, j: 1,
//!         branch: Vec3::new(0.0, 0.0, 0.9),
//!         overlap: 0.1,
//!         normal_force: Vec3::new(0.0, 0.0, 2.0),
//!         tangential_force: Vec3::zeros(),
//!     }],
//!     walls: vec![],
//! };
//! let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
//!
//! let settings = FieldSettings { points: 400, kernel: CgKernel::Lucy { cutoff: 1.0 } };
//! let profile = fields(&snapshot, &settings)?;
//! assert_eq!(profile.rows.len(), 400);
//! // The CG contact stress integrates to the virial sum r^z F^z = 0.9 × 2.0 (up to the
//! // midpoint rule's error, of order (Δ/c)⁴ for Lucy) ...
//! let szz = profile.integral(|row| row.contact_stress.zz()) * profile.area;
//! assert!((szz - 1.8).abs() < 1e-6);
//! // ... and the solid volume to that of the two grains.
//! let volume = profile.integral(|row| row.volume_fraction) * profile.area;
//! assert!((volume - 2.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.125).abs() < 1e-6);
//! // The two grains are at rest: no mean velocity, no kinetic stress.
//! assert_eq!(profile.rows[200].velocity, Some([0.0; 3]));
//! assert_eq!(profile.rows[200].kinetic_stress.trace(), 0.0);
//! # Ok::<(), dem_analysis::AnalysisError>(())
//! ```

use crate::Observable;
use crate::check;
use crate::error::{AnalysisError, Result};
use crate::stress::StressTensor;
use dem_core::{Snapshot, Vec3};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_2_SQRT_PI, PI, SQRT_2};

/// Default number of grid points (cells) of a profile: fine enough to follow a shear band
/// a few grain diameters wide in the paper's smallest box, coarse enough that each cell
/// holds many grains.
pub const DEFAULT_FIELD_POINTS: usize = 50;

/// Largest number of grid points accepted, so that a typo cannot allocate without bound.
pub const MAX_FIELD_POINTS: usize = 1 << 20;

/// Largest `cutoff_widths` of [`CgKernel::Gauss`]: beyond it the truncation changes
/// nothing in double precision.
pub const MAX_GAUSS_CUTOFF_WIDTHS: f64 = 10.0;

/// Segments shorter than this fraction of the kernel width are integrated by quadrature
/// instead of by the antiderivative difference, which cancels there.
const SHORT_SEGMENT: f64 = 1e-3;

/// The coarse-graining kernel `φ(r)` in z (see the module docs for the formulas).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum CgKernel {
    /// Plain bins: each grain, whole, in the cell holding its centre (the default).
    #[default]
    Bins,
    /// A Gaussian of standard deviation `width`, truncated at `cutoff_widths` widths and
    /// normalised on the truncated support.
    Gauss {
        /// Standard deviation `w` (finite, > 0).
        width: f64,
        /// Truncation `k`, in widths (finite, in `[1, MAX_GAUSS_CUTOFF_WIDTHS]`).
        cutoff_widths: f64,
    },
    /// MercuryCG's Lucy polynomial with cutoff `c` (zero for `|r| ≥ c`).
    Lucy {
        /// Cutoff `c` (finite, > 0).
        cutoff: f64,
    },
}

impl CgKernel {
    /// Half-width of the kernel's support (`k w` for Gauss, `c` for Lucy); `None` for bins.
    pub fn support(&self) -> Option<f64> {
        match *self {
            Self::Bins => None,
            Self::Gauss {
                width,
                cutoff_widths,
            } => Some(width * cutoff_widths),
            Self::Lucy { cutoff } => Some(cutoff),
        }
    }

    /// Checks the kernel's own parameters (not against a box: see [`fields`]).
    pub fn validate(&self) -> Result<()> {
        match *self {
            Self::Bins => Ok(()),
            Self::Gauss {
                width,
                cutoff_widths,
            } => {
                positive("kernel.gauss.width", width)?;
                if !(cutoff_widths.is_finite()
                    && (1.0..=MAX_GAUSS_CUTOFF_WIDTHS).contains(&cutoff_widths))
                {
                    return Err(AnalysisError::InvalidParameter {
                        name: "kernel.gauss.cutoff_widths",
                        value: cutoff_widths,
                        allowed: "a finite number of widths in [1, 10]",
                    });
                }
                Ok(())
            }
            Self::Lucy { cutoff } => positive("kernel.lucy.cutoff", cutoff),
        }
    }

    /// The width below which a segment counts as short.
    fn scale(&self) -> f64 {
        match *self {
            Self::Bins => 0.0,
            Self::Gauss { width, .. } => width,
            Self::Lucy { cutoff } => cutoff,
        }
    }

    /// `φ(r)` per unit length (0 for bins, which are handled apart).
    fn density(&self, r: f64) -> f64 {
        match *self {
            Self::Bins => 0.0,
            Self::Gauss {
                width,
                cutoff_widths,
            } => {
                if r.abs() >= width * cutoff_widths {
                    0.0
                } else {
                    let norm = (2.0 * PI).sqrt() * width * erf(cutoff_widths / SQRT_2);
                    (-0.5 * (r / width).powi(2)).exp() / norm
                }
            }
            Self::Lucy { cutoff } => {
                let u = r.abs() / cutoff;
                if u >= 1.0 {
                    0.0
                } else {
                    1.25 / cutoff * (1.0 + 3.0 * u) * (1.0 - u).powi(3)
                }
            }
        }
    }

    /// The antiderivative `Φ(r) = ∫_{−∞}^r φ`, from 0 to 1 (0 for bins).
    fn cumulative(&self, r: f64) -> f64 {
        match *self {
            Self::Bins => 0.0,
            Self::Gauss {
                width,
                cutoff_widths,
            } => {
                let c = width * cutoff_widths;
                if r <= -c {
                    0.0
                } else if r >= c {
                    1.0
                } else {
                    0.5 * (1.0 + erf(r / (SQRT_2 * width)) / erf(cutoff_widths / SQRT_2))
                }
            }
            Self::Lucy { cutoff } => {
                let u = r.abs() / cutoff;
                if u >= 1.0 {
                    if r > 0.0 { 1.0 } else { 0.0 }
                } else {
                    // (5/4) ∫₀ᵘ (1 − 6t² + 8t³ − 3t⁴) dt, the polynomial expanded
                    let g = 1.25 * u * (1.0 + u * u * (-2.0 + u * (2.0 - 0.6 * u)));
                    if r >= 0.0 { 0.5 + g } else { 0.5 - g }
                }
            }
        }
    }
}

fn positive(name: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(AnalysisError::InvalidParameter {
            name,
            value,
            allowed: "a finite length > 0",
        })
    }
}

/// Settings of the coarse-grained profiles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldSettings {
    /// Number of grid points (equal cells over the wall gap), 1 to [`MAX_FIELD_POINTS`];
    /// default [`DEFAULT_FIELD_POINTS`].
    pub points: usize,
    /// The kernel; default [`CgKernel::Bins`] (valid in any box, unlike a kernel of fixed
    /// width, which must be wider than a cell and narrower than the gap).
    #[serde(default)]
    pub kernel: CgKernel,
}

impl Default for FieldSettings {
    fn default() -> Self {
        Self {
            points: DEFAULT_FIELD_POINTS,
            kernel: CgKernel::Bins,
        }
    }
}

impl FieldSettings {
    /// Checks the settings on their own: `points` in `1..=MAX_FIELD_POINTS`, kernel
    /// parameters finite and positive. The checks against a box (kernel support at most
    /// the gap `L` and wider than a cell `L/points`) are made by [`FieldSettings::check_box`].
    pub fn validate(&self) -> Result<()> {
        if self.points == 0 {
            return Err(AnalysisError::NoLayers {
                what: "the coarse-grained fields",
            });
        }
        if self.points > MAX_FIELD_POINTS {
            return Err(AnalysisError::InvalidParameter {
                name: "points",
                value: self.points as f64,
                allowed: "at most 1048576 grid points",
            });
        }
        self.kernel.validate()
    }

    /// Checks the settings against a wall gap of height `height`: the kernel's support
    /// half-width must be at most `height` (so the reflection at the walls keeps all of
    /// it) and larger than a cell `height/points` (so every grain reaches the grid points
    /// on either side of it, where its mean velocity is interpolated).
    pub fn check_box(&self, height: f64) -> Result<()> {
        self.validate()?;
        if let Some(support) = self.kernel.support() {
            if support > height {
                return Err(AnalysisError::KernelWiderThanBox { support, height });
            }
            let spacing = height / self.points as f64;
            if support <= spacing {
                return Err(AnalysisError::KernelNarrowerThanGrid { support, spacing });
            }
        }
        Ok(())
    }
}

/// One grid point of a profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldRow {
    /// Height `z_k` of the grid point (a cell centre).
    pub z: f64,
    /// Solid volume fraction `φ`.
    pub volume_fraction: f64,
    /// Number density `n` (grains per volume).
    pub number_density: f64,
    /// Mass density `ρ`.
    pub mass_density: f64,
    /// Mean velocity `v̄ = momentum / mass` (x, y, z); `None` where `ρ = 0`.
    pub velocity: Option<[f64; 3]>,
    /// Local shear rate `dv̄_x/dz` by central differences; `None` where a velocity it
    /// needs is `None` or the grid has one point.
    pub shear_rate: Option<f64>,
    /// Granular temperature `T = tr σ^k / (3n)`; `None` where `n = 0`.
    pub temperature: Option<f64>,
    /// Contact stress `σ^c` (SPEC sign: positive in compression).
    pub contact_stress: StressTensor,
    /// Kinetic stress `σ^k = (1/A) Σ m δv ⊗ δv w`.
    pub kinetic_stress: StressTensor,
    /// Concentration `φ_s/φ` of each type of [`FieldProfile::types`], in that order;
    /// `None` where `φ = 0`.
    pub concentration: Vec<Option<f64>>,
}

impl FieldRow {
    /// The row as numbers, in the order of [`FieldProfile::columns`] (`None` for an
    /// undefined value), for a CSV or table writer.
    pub fn values(&self) -> Vec<Option<f64>> {
        let mut out = vec![
            Some(self.z),
            Some(self.volume_fraction),
            Some(self.number_density),
            Some(self.mass_density),
        ];
        for a in 0..3 {
            out.push(self.velocity.map(|v| v[a]));
        }
        out.push(self.shear_rate);
        out.push(self.temperature);
        for tensor in [&self.contact_stress, &self.kinetic_stress] {
            for row in &tensor.components {
                out.extend(row.iter().map(|&c| Some(c)));
            }
        }
        out.extend(self.concentration.iter().copied());
        out
    }
}

/// A measured shear band ([`FieldProfile::shear_band`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShearBand {
    /// Total length of the z-set where `|γ̇| ≥ ½ max |γ̇|`.
    pub width: f64,
    /// Lowest height of that set.
    pub lower: f64,
    /// Highest height of that set.
    pub upper: f64,
    /// The shear rate `γ̇` (with its sign) at the grid point of largest `|γ̇|`.
    pub peak_rate: f64,
    /// Height of that grid point.
    pub peak_z: f64,
}

/// Coarse-grained profiles along z, one [`FieldRow`] per grid point from the bottom up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldProfile {
    /// The settings used.
    pub settings: FieldSettings,
    /// Bottom of the wall gap, `lo_z`.
    pub lo: f64,
    /// Top of the wall gap, `hi_z`.
    pub hi: f64,
    /// Grid spacing (cell width) `Δ = (hi − lo)/points`.
    pub spacing: f64,
    /// Area `A = L_x L_y` of the (last) box.
    pub area: f64,
    /// Grain types present, ascending: the order of [`FieldRow::concentration`].
    pub types: Vec<u32>,
    /// Number of snapshots averaged.
    pub snapshots: u64,
    /// The profile, one row per grid point.
    pub rows: Vec<FieldRow>,
}

impl FieldProfile {
    /// The grid heights `z_k`.
    pub fn z(&self) -> Vec<f64> {
        self.rows.iter().map(|r| r.z).collect()
    }

    /// `∫ f dz` over the gap as `Σ_k f(row_k) Δ` (exact for bins; the midpoint rule for
    /// the kernels, see the module docs).
    pub fn integral(&self, f: impl Fn(&FieldRow) -> f64) -> f64 {
        self.rows.iter().map(f).sum::<f64>() * self.spacing
    }

    /// Column names matching [`FieldRow::values`]: `z`, `volume_fraction`,
    /// `number_density`, `mass_density`, `vx`, `vy`, `vz`, `shear_rate`, `temperature`,
    /// `contact_sxx` … `contact_szz` and `kinetic_sxx` … `kinetic_szz` (row-major, row the
    /// branch component), then `concentration_type<s>` for each type.
    pub fn columns(&self) -> Vec<String> {
        let mut out: Vec<String> = [
            "z",
            "volume_fraction",
            "number_density",
            "mass_density",
            "vx",
            "vy",
            "vz",
            "shear_rate",
            "temperature",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let axes = ["x", "y", "z"];
        for part in ["contact", "kinetic"] {
            for a in axes {
                for b in axes {
                    out.push(format!("{part}_s{a}{b}"));
                }
            }
        }
        out.extend(self.types.iter().map(|t| format!("concentration_type{t}")));
        out
    }

    /// The mean velocity `v̄(z)` at any height, as the kinetic stress uses it: for bins
    /// the value of the cell holding `z`, for the kernels linear interpolation between
    /// the neighbouring grid points (the end value beyond the outer points). A missing
    /// neighbour gives way to the other; `None` if neither has a velocity.
    pub fn mean_velocity_at(&self, z: f64) -> Option<[f64; 3]> {
        let grid = Grid {
            lo: self.lo,
            hi: self.hi,
            points: self.rows.len(),
            spacing: self.spacing,
            kernel: self.settings.kernel,
        };
        grid.interpolate(self.rows.len(), |k| self.rows[k].velocity, z)
    }

    /// The shear band of the `v̄_x` profile (see the module docs for the definition);
    /// `None` if no grid point has a shear rate or all rates are zero.
    pub fn shear_band(&self) -> Option<ShearBand> {
        let z: Vec<f64> = self.rows.iter().map(|r| r.z).collect();
        let rates: Vec<Option<f64>> = self.rows.iter().map(|r| r.shear_rate).collect();
        shear_band_of(&z, &rates)
    }
}

/// The shear band of a shear-rate profile `rates` on the grid `z` (increasing), by the
/// definition of [`FieldProfile::shear_band`]: for a profile averaged over samples, or
/// read back from `fields.csv`. `None` if no point has a finite rate or all are zero.
pub fn shear_band_of(z: &[f64], rates: &[Option<f64>]) -> Option<ShearBand> {
    let n = z.len().min(rates.len());
    let rates = &rates[..n];
    let (peak_k, peak_rate) = rates
        .iter()
        .enumerate()
        .filter_map(|(k, r)| r.map(|r| (k, r)))
        .filter(|(_, r)| r.is_finite())
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))?;
    let half = 0.5 * peak_rate.abs();
    if half == 0.0 {
        return None;
    }
    let (mut width, mut lower, mut upper) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..n {
        if rates[k].is_some_and(|g| g.abs() >= half) {
            lower = lower.min(z[k]);
            upper = upper.max(z[k]);
        }
        let (Some(g0), Some(g1)) = (
            rates[k].map(f64::abs),
            rates.get(k + 1).copied().flatten().map(f64::abs),
        ) else {
            continue;
        };
        let (z0, z1) = (z[k], z[k + 1]);
        let inside = match (g0 >= half, g1 >= half) {
            (true, true) => z1 - z0,
            (false, false) => 0.0,
            (a_in, _) => {
                let t = (half - g0) / (g1 - g0);
                let crossing = z0 + t * (z1 - z0);
                lower = lower.min(crossing);
                upper = upper.max(crossing);
                if a_in { crossing - z0 } else { z1 - crossing }
            }
        };
        width += inside;
    }
    Some(ShearBand {
        width,
        lower,
        upper,
        peak_rate,
        peak_z: z[peak_k],
    })
}

/// The grid and kernel of one profile: where each grain and contact deposits weight.
#[derive(Debug, Clone, Copy)]
struct Grid {
    lo: f64,
    hi: f64,
    points: usize,
    spacing: f64,
    kernel: CgKernel,
}

impl Grid {
    fn new(lo: f64, hi: f64, settings: &FieldSettings) -> Result<Self> {
        let height = hi - lo;
        settings.check_box(height)?;
        Ok(Self {
            lo,
            hi,
            points: settings.points,
            spacing: height / settings.points as f64,
            kernel: settings.kernel,
        })
    }

    fn z(&self, k: usize) -> f64 {
        self.lo + (k as f64 + 0.5) * self.spacing
    }

    fn cell_of(&self, z: f64) -> usize {
        check::layer_of(z, self.lo, self.hi - self.lo, self.points)
    }

    /// Grid indices whose centres lie strictly within `(from, to)`.
    fn range(&self, from: f64, to: f64) -> std::ops::Range<usize> {
        let first = ((from - self.lo) / self.spacing - 0.5).floor() + 1.0;
        let last = ((to - self.lo) / self.spacing - 0.5).ceil();
        let clamp = |x: f64| x.clamp(0.0, self.points as f64) as usize;
        clamp(first)..clamp(last)
    }

    /// Mirror images of a height about the two walls, the height itself first.
    fn images(&self, a: f64) -> [f64; 3] {
        [a, 2.0 * self.lo - a, 2.0 * self.hi - a]
    }

    /// Calls `deposit(k, w)` with the weight per unit length `w` of a point at height `a`
    /// on grid point `k`; the weights integrate to one over the gap.
    fn point(&self, a: f64, deposit: &mut impl FnMut(usize, f64)) {
        let a = a.clamp(self.lo, self.hi);
        let Some(c) = self.kernel.support() else {
            deposit(self.cell_of(a), 1.0 / self.spacing);
            return;
        };
        for image in self.images(a) {
            for k in self.range(image - c, image + c) {
                let w = self.kernel.density(self.z(k) - image);
                if w != 0.0 {
                    deposit(k, w);
                }
            }
        }
    }

    /// As [`Grid::point`] for the weight spread evenly along the segment from `a` to `b`.
    fn segment(&self, a: f64, b: f64, deposit: &mut impl FnMut(usize, f64)) {
        let (a, b) = (a.clamp(self.lo, self.hi), b.clamp(self.lo, self.hi));
        let (low, high) = (a.min(b), a.max(b));
        let length = high - low;
        let Some(c) = self.kernel.support() else {
            if length == 0.0 {
                deposit(self.cell_of(a), 1.0 / self.spacing);
                return;
            }
            for k in self.cell_of(low)..=self.cell_of(high) {
                // the end cells reach past the walls, as cell_of sends outside heights there
                let from = if k == 0 {
                    f64::NEG_INFINITY
                } else {
                    self.lo + k as f64 * self.spacing
                };
                let to = if k + 1 == self.points {
                    f64::INFINITY
                } else {
                    self.lo + (k + 1) as f64 * self.spacing
                };
                let overlap = high.min(to) - low.max(from);
                if overlap > 0.0 {
                    deposit(k, overlap / length / self.spacing);
                }
            }
            return;
        };
        if length < SHORT_SEGMENT * self.kernel.scale() {
            // three-point Gauss–Legendre on [0, 1]: each node's weights integrate to one,
            // so the total does too
            let offset = 0.5 * (0.6f64).sqrt();
            for (s, weight) in [
                (0.5 - offset, 5.0 / 18.0),
                (0.5, 8.0 / 18.0),
                (0.5 + offset, 5.0 / 18.0),
            ] {
                self.point(a + s * (b - a), &mut |k, w| deposit(k, weight * w));
            }
            return;
        }
        for (ia, ib) in self.images(low).into_iter().zip(self.images(high)) {
            let (from, to) = (ia.min(ib), ia.max(ib));
            for k in self.range(from - c, to + c) {
                let z = self.z(k);
                // ∫_{from}^{to} φ(z − ζ) dζ / (to − from)
                let w =
                    (self.kernel.cumulative(z - from) - self.kernel.cumulative(z - to)) / length;
                if w != 0.0 {
                    deposit(k, w);
                }
            }
        }
    }

    /// `v̄(z)` from grid values (see [`FieldProfile::mean_velocity_at`]).
    fn interpolate(
        &self,
        len: usize,
        value: impl Fn(usize) -> Option<[f64; 3]>,
        z: f64,
    ) -> Option<[f64; 3]> {
        if len == 0 {
            return None;
        }
        if self.kernel.support().is_none() {
            return value(self.cell_of(z).min(len - 1));
        }
        let s = ((z - self.lo) / self.spacing - 0.5).clamp(0.0, (len - 1) as f64);
        let k = (s.floor() as usize).min(len - 1);
        let t = s - k as f64;
        let next = if k + 1 < len { value(k + 1) } else { None };
        match (value(k), next) {
            (Some(v0), Some(v1)) => Some(std::array::from_fn(|a| v0[a] + t * (v1[a] - v0[a]))),
            (Some(v), None) | (None, Some(v)) => Some(v),
            (None, None) => None,
        }
    }
}

/// Extensive per-point sums of one or many snapshots, already divided by the area.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
struct Sums {
    number: Vec<f64>,
    mass: Vec<f64>,
    volume: Vec<f64>,
    momentum: Vec<[f64; 3]>,
    contact: Vec<StressTensor>,
    kinetic: Vec<StressTensor>,
    /// Solid volume per type, `(type, per point)`, ascending by type.
    type_volume: Vec<(u32, Vec<f64>)>,
}

impl Sums {
    fn zeros(points: usize) -> Self {
        Self {
            number: vec![0.0; points],
            mass: vec![0.0; points],
            volume: vec![0.0; points],
            momentum: vec![[0.0; 3]; points],
            contact: vec![StressTensor::ZERO; points],
            kinetic: vec![StressTensor::ZERO; points],
            type_volume: Vec::new(),
        }
    }

    fn type_volume_mut(&mut self, grain_type: u32) -> &mut Vec<f64> {
        let points = self.number.len();
        let at = match self
            .type_volume
            .binary_search_by_key(&grain_type, |(t, _)| *t)
        {
            Ok(at) => at,
            Err(at) => {
                self.type_volume.insert(at, (grain_type, vec![0.0; points]));
                at
            }
        };
        &mut self.type_volume[at].1
    }

    fn velocities(&self) -> Vec<Option<[f64; 3]>> {
        self.mass
            .iter()
            .zip(&self.momentum)
            .map(|(&m, p)| (m > 0.0).then(|| p.map(|c| c / m)))
            .collect()
    }

    fn add(&mut self, other: &Self) {
        let add = |a: &mut Vec<f64>, b: &Vec<f64>| a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        add(&mut self.number, &other.number);
        add(&mut self.mass, &other.mass);
        add(&mut self.volume, &other.volume);
        for (p, q) in self.momentum.iter_mut().zip(&other.momentum) {
            for a in 0..3 {
                p[a] += q[a];
            }
        }
        for (s, o) in self.contact.iter_mut().zip(&other.contact) {
            *s = s.plus(o);
        }
        for (s, o) in self.kinetic.iter_mut().zip(&other.kinetic) {
            *s = s.plus(o);
        }
        for (t, v) in &other.type_volume {
            add(self.type_volume_mut(*t), v);
        }
    }
}

fn add_dyad(tensor: &mut StressTensor, u: &Vec3, v: &Vec3, weight: f64) {
    for a in 0..3 {
        for b in 0..3 {
            tensor.components[a][b] += weight * u[a] * v[b];
        }
    }
}

/// The sums of one snapshot on its grid.
fn snapshot_sums(snapshot: &Snapshot<'_>, settings: &FieldSettings) -> Result<(Grid, Sums, f64)> {
    check::grain_arrays(snapshot)?;
    check::contact_indices(snapshot)?;
    let domain = snapshot.domain;
    if domain.periodic[2] {
        return Err(AnalysisError::InvalidDomain(
            "z is periodic; coarse-grained z-profiles need a bounded gap between walls".into(),
        ));
    }
    let [lx, ly, _] = check::box_lengths(domain)?;
    let area = lx * ly;
    let inv_area = 1.0 / area;
    let grid = Grid::new(domain.lo.z, domain.hi.z, settings)?;
    let g = snapshot.grains;
    let mut sums = Sums::zeros(grid.points);

    for i in 0..g.len() {
        let (m, v) = (g.mass[i], g.velocity[i]);
        let volume = 4.0 / 3.0 * PI * g.radius[i].powi(3);
        let mut type_volume = std::mem::take(sums.type_volume_mut(g.grain_type[i]));
        grid.point(g.position[i].z, &mut |k, w| {
            let w = w * inv_area;
            sums.number[k] += w;
            sums.mass[k] += m * w;
            sums.volume[k] += volume * w;
            for a in 0..3 {
                sums.momentum[k][a] += m * v[a] * w;
            }
            type_volume[k] += volume * w;
        });
        *sums.type_volume_mut(g.grain_type[i]) = type_volume;
    }

    // The fluctuation is taken about this snapshot's own mean velocity.
    let velocities = sums.velocities();
    for i in 0..g.len() {
        let (m, v, z) = (g.mass[i], g.velocity[i], g.position[i].z);
        let mean = grid
            .interpolate(velocities.len(), |k| velocities[k], z)
            .map_or(v, |u| Vec3::new(u[0], u[1], u[2]));
        let dv = v - mean;
        grid.point(z, &mut |k, w| {
            add_dyad(&mut sums.kinetic[k], &dv, &dv, m * w * inv_area);
        });
    }

    let contacts = snapshot.contacts;
    let segments = contacts
        .pairs
        .iter()
        .map(|c| (c.i, c.branch, c.force()))
        .chain(
            contacts
                .walls
                .iter()
                .map(|c| (c.grain, c.branch, c.force())),
        );
    for (i, branch, force) in segments {
        let zi = g.position[i as usize].z;
        grid.segment(zi - branch.z, zi, &mut |k, w| {
            add_dyad(&mut sums.contact[k], &branch, &force, w * inv_area);
        });
    }
    Ok((grid, sums, area))
}

/// Averages coarse-grained profiles over many snapshots of the same wall gap.
///
/// The extensive fields (densities, volume fraction, stresses, momentum) are averaged
/// over the snapshots; the intensive ones are formed from those averages: `v̄` = mean
/// momentum over mean mass, `T = tr ⟨σ^k⟩ / (3⟨n⟩)`, concentrations `⟨φ_s⟩/⟨φ⟩`, and the
/// shear rate from the averaged `v̄_x`. Each snapshot's kinetic stress uses its own `v̄`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldAccumulator {
    settings: FieldSettings,
    gap: Option<(f64, f64)>,
    area: f64,
    sums: Sums,
    snapshots: u64,
}

impl FieldAccumulator {
    /// An empty accumulator (the settings are checked here on their own, and against
    /// the box at the first [`add`](Self::add)).
    pub fn new(settings: FieldSettings) -> Result<Self> {
        settings.validate()?;
        Ok(Self {
            settings,
            gap: None,
            area: 0.0,
            sums: Sums::zeros(settings.points),
            snapshots: 0,
        })
    }

    /// Adds one snapshot (nothing is added if it fails). Every snapshot must have the
    /// wall gap `[lo_z, hi_z]` of the first, bit for bit, so that the grids coincide.
    pub fn add(&mut self, snapshot: &Snapshot<'_>) -> Result<()> {
        let (lo, hi) = (snapshot.domain.lo.z, snapshot.domain.hi.z);
        if let Some((expected_lo, expected_hi)) = self.gap {
            if expected_lo != lo || expected_hi != hi {
                return Err(AnalysisError::FieldGridMismatch {
                    expected_lo,
                    expected_hi,
                    found_lo: lo,
                    found_hi: hi,
                });
            }
        }
        let (_, sums, area) = snapshot_sums(snapshot, &self.settings)?;
        self.sums.add(&sums);
        self.gap = Some((lo, hi));
        self.area = area;
        self.snapshots += 1;
        Ok(())
    }

    /// Number of snapshots added.
    pub fn snapshots(&self) -> u64 {
        self.snapshots
    }

    /// The settings.
    pub fn settings(&self) -> &FieldSettings {
        &self.settings
    }

    /// The averaged profile; `None` before the first snapshot.
    pub fn profile(&self) -> Option<FieldProfile> {
        let (lo, hi) = self.gap?;
        let grid = Grid {
            lo,
            hi,
            points: self.settings.points,
            spacing: (hi - lo) / self.settings.points as f64,
            kernel: self.settings.kernel,
        };
        let n = self.snapshots as f64;
        let s = &self.sums;
        let velocities = s.velocities();
        let points = grid.points;
        let shear_rate = |k: usize| -> Option<f64> {
            if points < 2 {
                return None;
            }
            let (below, above) = (k.saturating_sub(1), (k + 1).min(points - 1));
            let (v0, v1) = (velocities[below]?, velocities[above]?);
            Some((v1[0] - v0[0]) / ((above - below) as f64 * grid.spacing))
        };
        let rows = (0..points)
            .map(|k| {
                let kinetic = s.kinetic[k].scaled(1.0 / n);
                let number = s.number[k] / n;
                FieldRow {
                    z: grid.z(k),
                    volume_fraction: s.volume[k] / n,
                    number_density: number,
                    mass_density: s.mass[k] / n,
                    velocity: velocities[k],
                    shear_rate: shear_rate(k),
                    temperature: (number > 0.0).then(|| kinetic.trace() / (3.0 * number)),
                    contact_stress: s.contact[k].scaled(1.0 / n),
                    kinetic_stress: kinetic,
                    concentration: s
                        .type_volume
                        .iter()
                        .map(|(_, v)| (s.volume[k] > 0.0).then(|| v[k] / s.volume[k]))
                        .collect(),
                }
            })
            .collect();
        Some(FieldProfile {
            settings: self.settings,
            lo,
            hi,
            spacing: grid.spacing,
            area: self.area,
            types: s.type_volume.iter().map(|(t, _)| *t).collect(),
            snapshots: self.snapshots,
            rows,
        })
    }
}

/// The coarse-grained profiles of one snapshot (see the module docs for every
/// definition). Fails on bad settings ([`FieldSettings::check_box`]), a box periodic in
/// z or an inconsistent snapshot.
pub fn fields(snapshot: &Snapshot<'_>, settings: &FieldSettings) -> Result<FieldProfile> {
    let mut acc = FieldAccumulator::new(*settings)?;
    acc.add(snapshot)?;
    acc.profile().ok_or(AnalysisError::InconsistentSnapshot(
        "no profile after one snapshot".into(),
    ))
}

/// The coarse-grained profiles as an [`Observable`]: `Fields { settings }.measure(&s)`
/// gives [`fields`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fields {
    /// The settings.
    pub settings: FieldSettings,
}

impl Observable for Fields {
    type Output = Result<FieldProfile>;
    fn measure(&self, snapshot: &Snapshot<'_>) -> Self::Output {
        fields(snapshot, &self.settings)
    }
}

/// The error function, to about round-off: the Maclaurin series below 2 (few terms, little
/// cancellation there), Laplace's continued fraction for `erfc` above (it converges fast
/// for large arguments), and ±1 beyond 6 (where `erfc` is below the resolution of 1).
fn erf(x: f64) -> f64 {
    let ax = x.abs();
    let value = if ax.is_nan() {
        return f64::NAN;
    } else if ax < 2.0 {
        // erf x = (2/√π) Σ (−1)ⁿ x^(2n+1) / (n! (2n+1))
        let x2 = ax * ax;
        let (mut term, mut sum) = (ax, ax);
        let mut n = 0.0;
        loop {
            n += 1.0;
            term *= -x2 / n;
            let add = term / (2.0 * n + 1.0);
            sum += add;
            if add.abs() <= 1e-17 * sum.abs() {
                break;
            }
        }
        FRAC_2_SQRT_PI * sum
    } else if ax < 6.0 {
        1.0 - erfc_continued_fraction(ax)
    } else {
        1.0
    };
    value.copysign(x)
}

/// `erfc x = exp(−x²)/√π · 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + …))))` for `x ≥ 2`,
/// evaluated from the tail with a depth that is ample there.
fn erfc_continued_fraction(x: f64) -> f64 {
    let mut tail = x;
    for n in (1..=120).rev() {
        tail = x + 0.5 * n as f64 / tail;
    }
    (-x * x).exp() / (PI.sqrt() * tail)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_reference_values() {
        // reference values of erf to 16 digits (the C library's erf, as Python's math.erf gives them)
        let table = [
            (0.0, 0.0),
            (0.1, 0.1124629160182849),
            (0.5, 0.5204998778130465),
            (1.0, 0.8427007929497149),
            (1.5, 0.9661051464753108),
            (1.999, 0.9953015566513705),
            (2.0, 0.9953222650189527),
            (2.5, 0.999593047982555),
            (3.0, 0.9999779095030014),
            (4.0, 0.9999999845827421),
        ];
        for (x, e) in table {
            // a few ulps of the value
            assert!((erf(x) - e).abs() < 4e-16, "erf({x}) = {} vs {e}", erf(x));
            assert!((erf(-x) + e).abs() < 4e-16);
        }
        // erfc from the continued fraction, relative to its own small size
        let erfc3 = 2.209049699858544e-5;
        assert!((erfc_continued_fraction(3.0) - erfc3).abs() < 1e-14 * erfc3);
        assert_eq!(erf(7.0), 1.0);
    }

    #[test]
    fn kernels_are_normalised_and_their_antiderivatives_match() {
        for kernel in [
            CgKernel::Gauss {
                width: 0.7,
                cutoff_widths: 3.0,
            },
            CgKernel::Lucy { cutoff: 1.3 },
        ] {
            let c = kernel.support().unwrap();
            assert_eq!(kernel.cumulative(-c), 0.0);
            assert_eq!(kernel.cumulative(c), 1.0);
            assert!((kernel.cumulative(0.0) - 0.5).abs() < 1e-15);
            // Simpson on a fine grid: the antiderivative's difference is the integral
            let n = 2000;
            let (a, b) = (-0.4 * c, 0.9 * c);
            let h = (b - a) / n as f64;
            let mut s = kernel.density(a) + kernel.density(b);
            for k in 1..n {
                let f = kernel.density(a + k as f64 * h);
                s += if k % 2 == 1 { 4.0 * f } else { 2.0 * f };
            }
            let simpson = s * h / 3.0;
            let exact = kernel.cumulative(b) - kernel.cumulative(a);
            // Simpson's error on a smooth integrand at this step
            assert!((simpson - exact).abs() < 1e-10, "{kernel:?}");
        }
    }
}
