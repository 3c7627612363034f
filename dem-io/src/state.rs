//! The state moved between formats: grains, box, clock; and the boundary conditions a
//! file format does not carry.

use dem_core::{Domain, Grains, Vec3, Wall, WallSide};
use serde::{Deserialize, Serialize};

/// A system state as the file formats exchange it: grains (with forces and torques),
/// the box with its walls, the step and the simulated time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// The grains.
    pub grains: Grains,
    /// The box.
    pub domain: Domain,
    /// Step number.
    pub step: u64,
    /// Simulated time.
    pub time: f64,
}

/// Boundary conditions for a box read from a format that does not store them fully
/// (a LAMMPS data file stores none; a dump stores periodicity but not walls).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Boundary {
    /// Whether each axis is periodic.
    pub periodic: [bool; 3],
    /// Whether flat walls (at rest) sit at the z bounds; needs a non-periodic z.
    pub z_walls: bool,
}

impl Default for Boundary {
    fn default() -> Self {
        Self::shear_cell()
    }
}

impl Boundary {
    /// The paper's cell: periodic in x and y, walls at the z bounds (`pp pp ff`).
    pub fn shear_cell() -> Self {
        Self {
            periodic: [true, true, false],
            z_walls: true,
        }
    }

    /// No periodicity, no walls.
    pub fn open() -> Self {
        Self {
            periodic: [false; 3],
            z_walls: false,
        }
    }

    /// The box `[lo, hi]` with these conditions (walls at rest).
    pub fn domain(&self, lo: Vec3, hi: Vec3) -> Domain {
        let walls = if self.z_walls && !self.periodic[2] {
            vec![
                Wall::at_rest(WallSide::Bottom, lo.z),
                Wall::at_rest(WallSide::Top, hi.z),
            ]
        } else {
            Vec::new()
        };
        Domain {
            lo,
            hi,
            periodic: self.periodic,
            walls,
        }
    }

    /// The conditions of an existing box.
    pub fn of(domain: &Domain) -> Self {
        Self {
            periodic: domain.periodic,
            z_walls: !domain.walls.is_empty(),
        }
    }
}

/// Shortest text that parses back to the same `f64` (Rust's `{:?}`: `1.0`, `1e-5`,
/// `0.30000000000000004`). LAMMPS, OVITO and ParaView read every form it produces.
pub(crate) fn fmt_f64(x: f64) -> String {
    format!("{x:?}")
}

/// Capacity to reserve for a count read from a file (never trust it for memory).
pub(crate) fn safe_capacity(n: u64) -> usize {
    n.min(1 << 16) as usize
}
