//! # dem-contact
//!
//! Contact laws for the `dem` workspace, behind `dem-core`'s [`PairLaw`](dem_core::PairLaw)
//! and [`WallLaw`](dem_core::WallLaw) traits:
//!
//! - [`HertzMindlin`]: Hertz normal force, Tsuji normal damping, Mindlin tangential
//!   spring with history and Coulomb cap, torques with lever `R − δ/2` (the paper's
//!   model, LAMMPS `pair granular hertz … tangential mindlin … damping tsuji`);
//! - [`HertzWall`]: the granular flat wall of LAMMPS `fix wall/gran hertz/history`;
//! - [`granular`]: the models of LAMMPS `pair granular` and `fix wall/gran granular`
//!   (Hooke, Hertz, Hertz from the material, DMT, JKR; velocity, mass-velocity,
//!   viscoelastic, Tsuji damping; linear, Mindlin, rescaled Mindlin friction; rolling and
//!   twisting resistance), composed as [`GranularLaw`](granular::GranularLaw);
//! - [`tsuji`]: Tsuji's damping polynomial and the exact damping for a requested
//!   restitution.
//!
//! Every parameter arrives through the law's struct, with the paper's values from
//! `::paper()`.
//!
//! ```
//! use dem_contact::{HertzMindlin, TangentialDisplacement};
//! use dem_core::{PairGeometry, PairLaw, StepInfo, Vec3};
//!
//! let law = HertzMindlin::paper();
//! // two type-4 grains (R = 1.106, m = 4.12) overlapping by 0.002 along x
//! let geometry = PairGeometry {
//!     normal: Vec3::x(), distance: 2.21, overlap: 0.002,
//!     radius_i: 1.106, radius_j: 1.106, mass_i: 4.12, mass_j: 4.12,
//!     relative_velocity: Vec3::zeros(), spin_i: Vec3::zeros(), spin_j: Vec3::zeros(),
//! };
//! let mut xi = TangentialDisplacement::default();
//! let f = law.force(&geometry, &mut xi, &StepInfo { dt: 1e-5, advance_history: true });
//! // Hertz: k_n sqrt(R*) δ^{3/2}
//! let expected = 17e6 * (1.106_f64 / 2.0).sqrt() * 0.002_f64.powf(1.5);
//! assert!((f.normal.x - expected).abs() < 1e-9 * expected);
//! ```

#![warn(clippy::unwrap_used)]

pub mod error;
pub mod granular;
pub mod hertz_mindlin;
pub mod tsuji;
pub mod wall;

pub use error::ContactError;
pub use hertz_mindlin::{HertzMindlin, TangentialDisplacement};
pub use tsuji::{
    DampingMode, alpha_for_restitution, restitution_for_alpha, tsuji_polynomial_alpha,
};
pub use wall::{HertzWall, WallDisplacement};
