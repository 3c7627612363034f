//! # dem-analysis
//!
//! Observables of granular shear flow for the `dem` workspace, each a pure function of a
//! [`dem_core::Snapshot`] (grains, box, contacts with branch vectors and forces), and the
//! time-series tools to turn their samples into results. Every formula is SPEC.md's
//! ("Observables"), with its symbols:
//!
//! - [`stress_tensor`] — `σ_αβ = (1/V)[Σ_pairs r_ij^α F_ij^β + Σ_walls r_iw^α F_iw^β]`,
//!   all nine components, positive in compression; the shear stress is
//!   [`StressTensor::shear_stress`] `τ = −σ_xz`; [`wall_loads`] gives the force on each wall;
//! - [`kinetic_temperature`] — `T` with the z-layer streaming profile removed and the
//!   rotation `½ I ω²` included; [`pressure`] — `P = (N/V) T + tr σ/3` and its kinetic part;
//! - [`cube_analysis`] — per mixing cube of side `a` the mixing index `δΘ` (mass or number
//!   weighting), the local strain rate `γ̇_loc` and the coordination `n_c`, and their
//!   z-plane averages [`PlaneAverages`];
//! - [`VelocityProfileAccumulator`] — `v_x/v_aff` against `z/L` over many snapshots;
//! - [`fields()`] and [`FieldAccumulator`] — coarse-grained z-profiles (bins, Gauss or Lucy
//!   kernel) of volume fraction, densities, mean velocity, contact and kinetic stress,
//!   granular temperature, concentration per type, shear rate and shear-band width;
//! - [`block_average`], [`steady_state_average`], [`mser_onset`] — steady-state values
//!   with Flyvbjerg–Petersen errors and the MSER onset;
//! - [`relaxation_fit`] (`P ~ exp(−t/τ_r)`, Levenberg–Marquardt) and [`bagnold_fit`]
//!   (`A (γ̇ t_col)^b`, log-log least squares), with standard errors, solved with `faer`;
//! - output rows [`ThermoRow`], [`MixingRow`], [`ProfileRow`] and [`Summary`], all
//!   `serde::Serialize`, field names as the output columns.
//!
//! Small "compute" types implement [`Observable`] ([`Stress`], [`WallForces`],
//! [`KineticTemperature`], [`Pressure`], [`MixingCubes`], [`VelocityProfile`], [`Fields`]).
//!
//! ```
//! use dem_analysis::{Observable, Stress, ThermoRow, ThermoSettings, CubeSettings, plane_averages};
//! use dem_core::{ContactList, Domain, Grain, Grains, PairContact, Snapshot, Vec3};
//!
//! // Two unit grains pressed together along z by a force 2.0, in a 54³ shear cell.
//! let a = Grain::at_rest(1, 1, 0.5, 1.0, Vec3::new(10.0, 10.0, 10.45));
//! let b = Grain::at_rest(2, 1, 0.5, 1.0, Vec3::new(10.0, 10.0, 9.55));
//! let grains = Grains::from_grains(&[a, b]);
//! let domain = Domain::shear_cell(54.0, 54.0, 54.0, Vec3::new(1.0, 0.0, 0.0));
//! let contacts = ContactList {
//!     pairs: vec![PairContact {
//!         i: 0, j: 1,
//!         branch: Vec3::new(0.0, 0.0, 0.9),           // r_i − r_j
//!         overlap: 0.1,
//!         normal_force: Vec3::new(0.0, 0.0, 2.0),     // on i, repulsive
//!         tangential_force: Vec3::zeros(),
//!     }],
//!     walls: vec![],
//! };
//! let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
//!
//! let sigma = Stress.measure(&snapshot)?;
//! assert!((sigma.zz() - 0.9 * 2.0 / 54f64.powi(3)).abs() < 1e-15);   // compression > 0
//!
//! let row = ThermoRow::measure(&snapshot, &ThermoSettings::default(), 0.0)?;
//! assert_eq!(row.contacts, 1);
//!
//! let planes = plane_averages(&snapshot, &CubeSettings::default())?;   // a = 27: 2 planes
//! assert_eq!(planes.len(), 2);
//! assert_eq!(planes[0].coordination, Some(1.0));
//! # Ok::<(), dem_analysis::AnalysisError>(())
//! ```

mod check;
pub mod cubes;
pub mod error;
pub mod fields;
pub mod fit;
pub mod kinetic;
pub mod profile;
pub mod series;
pub mod stress;
pub mod summary;
pub mod thermo;

pub use cubes::{
    CubeAnalysis, CubeGrid, CubeObservation, CubeSettings, DEFAULT_CUBE_SIDE, MixingCubes,
    PlaneAverages, Weighting, cube_analysis, mixing_index, plane_averages,
};
pub use error::{AnalysisError, Result};
pub use fields::{
    CgKernel, DEFAULT_FIELD_POINTS, FieldAccumulator, FieldProfile, FieldRow, FieldSettings,
    Fields, MAX_FIELD_POINTS, MAX_GAUSS_CUTOFF_WIDTHS, ShearBand, fields, shear_band_of,
};
pub use fit::{
    ErrorScaling, PowerLawFit, PrefactorFit, RelaxationFit, RelaxationModel, RelaxationSettings,
    bagnold_fit, power_law_fit, power_law_prefactor_fit, relaxation_fit,
};
pub use kinetic::{
    KineticTemperature, Pressure, PressureMeasurement, Temperature, kinetic_temperature, pressure,
    streaming_profile,
};
pub use profile::{ProfileRow, VelocityProfile, VelocityProfileAccumulator, affine_speed};
pub use series::{
    BlockAverage, BlockingLevel, MserOnset, SteadyState, block_average, median, mser_onset,
    steady_state_average,
};
pub use stress::{
    Stress, StressDecomposition, StressTensor, WallForces, WallLoad, pair_branch,
    stress_decomposition, stress_tensor, wall_loads,
};
pub use summary::{Steadiness, SteadyStateSummary, Summary};
pub use thermo::{
    DEFAULT_TEMPERATURE_LAYERS, MixingRow, PAPER_NORMAL_STIFFNESS, ThermoRow, ThermoSettings,
    collision_time, shear_strain,
};

use dem_core::Snapshot;

/// One observable: a pure function of a state snapshot (DESIGN "dem-analysis").
///
/// Implementors are small settings types (e.g. [`KineticTemperature`] holds its number
/// of layers); fallible observables have `Output = Result<…>`.
pub trait Observable {
    /// What one measurement gives.
    type Output;
    /// Measures the observable on one snapshot.
    fn measure(&self, snapshot: &Snapshot<'_>) -> Self::Output;
}
