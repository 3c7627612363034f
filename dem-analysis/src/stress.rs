//! The contact stress tensor (virial with the walls' part) and the forces on the walls.

use crate::Observable;
use crate::check;
use crate::error::Result;
use dem_core::{Snapshot, Vec3, WallSide};
use serde::{Deserialize, Serialize};

/// A 3×3 stress tensor `σ_αβ` (SPEC "Stress tensor"), row `α` the branch component,
/// column `β` the force component, positive in compression.
///
/// All nine components are kept: the walls add to the z row only (`r_iw = (z_i − z_w) ẑ`),
/// so `σ_zx ≠ σ_xz` in general. The paper's shear stress is [`StressTensor::shear_stress`],
/// `τ = −σ_xz`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StressTensor {
    /// `components[α][β] = σ_αβ`, with α, β ∈ {x, y, z} = {0, 1, 2}.
    pub components: [[f64; 3]; 3],
}

impl StressTensor {
    /// The zero tensor.
    pub const ZERO: Self = Self {
        components: [[0.0; 3]; 3],
    };

    /// Component `σ_αβ` (`alpha`, `beta` in 0..3; out-of-range indices give 0).
    pub fn get(&self, alpha: usize, beta: usize) -> f64 {
        self.components
            .get(alpha)
            .and_then(|row| row.get(beta))
            .copied()
            .unwrap_or(0.0)
    }

    /// `σ_xx`.
    pub fn xx(&self) -> f64 {
        self.components[0][0]
    }
    /// `σ_yy`.
    pub fn yy(&self) -> f64 {
        self.components[1][1]
    }
    /// `σ_zz`.
    pub fn zz(&self) -> f64 {
        self.components[2][2]
    }
    /// `σ_xy` (branch x, force y).
    pub fn xy(&self) -> f64 {
        self.components[0][1]
    }
    /// `σ_xz` (branch x, force z): pairs only, the walls do not add to it.
    pub fn xz(&self) -> f64 {
        self.components[0][2]
    }
    /// `σ_yz` (branch y, force z).
    pub fn yz(&self) -> f64 {
        self.components[1][2]
    }
    /// `σ_zx` (branch z, force x): pairs plus the walls' tangential forces.
    pub fn zx(&self) -> f64 {
        self.components[2][0]
    }

    /// The trace `σ_xx + σ_yy + σ_zz`.
    pub fn trace(&self) -> f64 {
        self.xx() + self.yy() + self.zz()
    }

    /// The contact part of the pressure, `(σ_xx + σ_yy + σ_zz)/3` (SPEC "Pressure").
    pub fn contact_pressure(&self) -> f64 {
        self.trace() / 3.0
    }

    /// The shear stress `τ = −σ_xz` (SPEC): positive when the top wall drags the
    /// material along +x.
    pub fn shear_stress(&self) -> f64 {
        -self.xz()
    }

    /// The tensor times a number (e.g. `1/k_n` for the reported `σ/k_n`).
    pub fn scaled(&self, factor: f64) -> Self {
        let mut out = *self;
        for row in &mut out.components {
            for c in row {
                *c *= factor;
            }
        }
        out
    }

    /// The sum of two tensors.
    pub fn plus(&self, other: &Self) -> Self {
        let mut out = *self;
        for (row, orow) in out.components.iter_mut().zip(&other.components) {
            for (c, o) in row.iter_mut().zip(orow) {
                *c += o;
            }
        }
        out
    }

    /// The transpose `σ_βα`.
    pub fn transpose(&self) -> Self {
        let mut out = Self::ZERO;
        for a in 0..3 {
            for b in 0..3 {
                out.components[a][b] = self.components[b][a];
            }
        }
        out
    }

    /// Largest absolute component difference to another tensor.
    pub fn max_abs_difference(&self, other: &Self) -> f64 {
        let mut m: f64 = 0.0;
        for a in 0..3 {
            for b in 0..3 {
                m = m.max((self.components[a][b] - other.components[a][b]).abs());
            }
        }
        m
    }

    /// Largest absolute component.
    pub fn max_abs(&self) -> f64 {
        self.max_abs_difference(&Self::ZERO)
    }

    fn add_dyad(&mut self, branch: &Vec3, force: &Vec3) {
        for a in 0..3 {
            for b in 0..3 {
                self.components[a][b] += branch[a] * force[b];
            }
        }
    }
}

/// The stress split into the pair and the wall sums (SPEC "Stress tensor"):
/// `σ = σ_pairs + σ_walls`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StressDecomposition {
    /// `(1/V) Σ_pairs r_ij^α F_ij^β`, each pair once.
    pub pairs: StressTensor,
    /// `(1/V) Σ_wall contacts r_iw^α F_iw^β`, non-zero in the z row only.
    pub walls: StressTensor,
    /// The volume `V` used (the box volume).
    pub volume: f64,
}

impl StressDecomposition {
    /// `σ = σ_pairs + σ_walls`.
    pub fn total(&self) -> StressTensor {
        self.pairs.plus(&self.walls)
    }
}

/// Computes the stress tensor of a snapshot, split into its pair and wall parts.
///
/// SPEC: `σ_αβ = (1/V)[ Σ_pairs r_ij^α F_ij^β + Σ_wall contacts r_iw^α F_iw^β ]`, with
/// `r_ij` the stored minimum-image branch `r_i − r_j`, `F_ij` the total force on `i`
/// (normal plus tangential), `r_iw = (z_i − z_w) ẑ` and `V` the box volume. With these
/// signs a compressed packing gives positive diagonal components.
pub fn stress_decomposition(snapshot: &Snapshot<'_>) -> Result<StressDecomposition> {
    let volume = check::box_volume(snapshot.domain)?;
    let mut pairs = StressTensor::ZERO;
    for c in &snapshot.contacts.pairs {
        pairs.add_dyad(&c.branch, &c.force());
    }
    let mut walls = StressTensor::ZERO;
    for c in &snapshot.contacts.walls {
        walls.add_dyad(&c.branch, &c.force());
    }
    let inv = 1.0 / volume;
    Ok(StressDecomposition {
        pairs: pairs.scaled(inv),
        walls: walls.scaled(inv),
        volume,
    })
}

/// The stress tensor `σ` of a snapshot (SPEC "Stress tensor"); see
/// [`stress_decomposition`] for the formula.
pub fn stress_tensor(snapshot: &Snapshot<'_>) -> Result<StressTensor> {
    Ok(stress_decomposition(snapshot)?.total())
}

/// The minimum-image branch vector `r_ij = r_i − r_j` of two grains of a snapshot, as the
/// engine stores it in a [`dem_core::PairContact`] (`None` if an index is out of range).
pub fn pair_branch(snapshot: &Snapshot<'_>, i: usize, j: usize) -> Option<Vec3> {
    let p = &snapshot.grains.position;
    Some(snapshot.domain.minimum_image(p.get(i)? - p.get(j)?))
}

/// The stress tensor as an [`Observable`]: `Stress.measure(&snapshot)` gives
/// [`stress_tensor`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stress;

impl Observable for Stress {
    type Output = Result<StressTensor>;
    fn measure(&self, snapshot: &Snapshot<'_>) -> Self::Output {
        stress_tensor(snapshot)
    }
}

/// The load the grains put on one wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallLoad {
    /// Which wall.
    pub side: WallSide,
    /// Total force on the wall from the grains, `−Σ_i F_iw` (Newton's third law on the
    /// wall contacts' forces on the grains).
    pub force: Vec3,
    /// The wall area `A = L_x L_y`.
    pub area: f64,
    /// Force per area on the wall, `force / A`.
    pub traction: Vec3,
    /// Normal stress on the wall, positive in compression: `Σ_i F_iw · n̂ / A` with `n̂`
    /// the wall normal into the box. In a static packing it equals `σ_zz`.
    pub normal_stress: f64,
    /// Number of grains touching the wall.
    pub contacts: usize,
}

/// Loads on the walls of a snapshot, one entry per wall of the box in the order
/// bottom, top (walls absent from the box are left out).
pub fn wall_loads(snapshot: &Snapshot<'_>) -> Result<Vec<WallLoad>> {
    let [lx, ly, _] = check::box_lengths(snapshot.domain)?;
    let area = lx * ly;
    let mut out = Vec::with_capacity(2);
    for side in [WallSide::Bottom, WallSide::Top] {
        let Some(wall) = snapshot.domain.wall(side) else {
            continue;
        };
        let mut on_grains = Vec3::zeros();
        let mut contacts = 0;
        for c in snapshot.contacts.walls.iter().filter(|c| c.side == side) {
            on_grains += c.force();
            contacts += 1;
        }
        let force = -on_grains;
        out.push(WallLoad {
            side,
            force,
            area,
            traction: force / area,
            normal_stress: on_grains.dot(&wall.normal()) / area,
            contacts,
        });
    }
    Ok(out)
}

/// Wall loads as an [`Observable`]: `WallForces.measure(&snapshot)` gives [`wall_loads`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WallForces;

impl Observable for WallForces {
    type Output = Result<Vec<WallLoad>>;
    fn measure(&self, snapshot: &Snapshot<'_>) -> Self::Output {
        wall_loads(snapshot)
    }
}
