//! Errors of the analysis crate: everything a user can cause with its inputs.

use thiserror::Error;

/// What can go wrong when measuring an observable or fitting a time series.
///
/// Every variant says what was wrong and what is allowed; no function of this crate
/// panics on user input.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AnalysisError {
    /// The mixing cube side `a` is not a finite positive number.
    #[error("mixing cube side a = {0} is not allowed: it must be finite and > 0")]
    InvalidCubeSide(f64),
    /// The mixing cube side `a` is longer than an edge of the box, so not one whole cube fits.
    #[error(
        "mixing cube side a = {side} is larger than the box along {axis} (length {length}); \
         a must be at most the shortest box edge"
    )]
    CubeLargerThanBox {
        /// The cube side `a`.
        side: f64,
        /// The axis that is too short.
        axis: &'static str,
        /// The box length along that axis.
        length: f64,
    },
    /// The mixing cube side `a` gives more cubes than [`crate::cubes::MAX_CUBES`].
    #[error(
        "mixing cube side a = {side} gives {cubes:.3e} cubes in the box, more than the {} allowed; a must be at least about {smallest_side:.4}",
        crate::cubes::MAX_CUBES
    )]
    TooManyCubes {
        /// The cube side `a`.
        side: f64,
        /// Cubes it gives.
        cubes: f64,
        /// About the smallest side allowed in this box.
        smallest_side: f64,
    },
    /// A number of z-layers of zero was asked for.
    #[error("the number of z-layers for {what} is 0; it must be at least 1")]
    NoLayers {
        /// Which observable asked.
        what: &'static str,
    },
    /// The box has no top wall, so `v_aff` (its speed) is undefined.
    #[error("the box has no top wall, so v_aff (the top wall speed) is undefined")]
    NoTopWall,
    /// The top wall speed `v_aff` is zero or not finite, so `v_x / v_aff` is undefined.
    #[error(
        "top wall speed v_aff = {0}: it must be finite and non-zero to scale a velocity profile"
    )]
    InvalidWallSpeed(f64),
    /// The box is not usable (non-finite or non-positive edge lengths).
    #[error("invalid box: {0}")]
    InvalidDomain(String),
    /// The snapshot is internally inconsistent (array lengths, contact indices).
    #[error("inconsistent snapshot: {0}")]
    InconsistentSnapshot(String),
    /// Two input series that must have the same length do not.
    #[error("{what}: {expected} values expected (as in the first series), but {found} given")]
    LengthMismatch {
        /// Which input.
        what: &'static str,
        /// The length of the reference series.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// Too few data points for the requested estimate or fit.
    #[error("{what}: needs at least {needed} data points, got {found}")]
    TooFewPoints {
        /// Which estimate or fit.
        what: &'static str,
        /// The minimum number of points.
        needed: usize,
        /// The number given.
        found: usize,
    },
    /// A data value is not allowed (non-finite, or non-positive where a logarithm is taken).
    #[error("{what}: value {value} at index {index} is not allowed: {allowed}")]
    InvalidValue {
        /// Which input series.
        what: &'static str,
        /// Index of the value in the series.
        index: usize,
        /// The value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A parameter is not allowed.
    #[error("parameter {name} = {value} is not allowed: {allowed}")]
    InvalidParameter {
        /// Name of the parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A coarse-graining kernel reaches farther than the wall gap, so its reflection at
    /// the walls would not keep all of its weight inside.
    #[error(
        "the coarse-graining kernel's support half-width {support} is larger than the wall \
         gap {height}; it must be at most the gap"
    )]
    KernelWiderThanBox {
        /// The kernel's support half-width (`k w` for Gauss, `c` for Lucy).
        support: f64,
        /// The wall gap `L`.
        height: f64,
    },
    /// A coarse-graining kernel is not wider than one grid cell, so a grain may miss the
    /// grid points around it.
    #[error(
        "the coarse-graining kernel's support half-width {support} is not larger than the \
         grid spacing {spacing}; use a wider kernel or more grid points"
    )]
    KernelNarrowerThanGrid {
        /// The kernel's support half-width.
        support: f64,
        /// The grid spacing `L/points`.
        spacing: f64,
    },
    /// A snapshot added to a field accumulator has another wall gap than the first.
    #[error(
        "the wall gap [{found_lo}, {found_hi}] differs from the accumulator's \
         [{expected_lo}, {expected_hi}]; profiles can only be averaged on one grid"
    )]
    FieldGridMismatch {
        /// Bottom of the first snapshot's gap.
        expected_lo: f64,
        /// Top of the first snapshot's gap.
        expected_hi: f64,
        /// Bottom of this snapshot's gap.
        found_lo: f64,
        /// Top of this snapshot's gap.
        found_hi: f64,
    },
    /// The least-squares problem has no unique solution (e.g. all abscissae equal).
    #[error(
        "{what}: the least-squares problem is singular (the data do not determine every parameter)"
    )]
    SingularFit {
        /// Which fit.
        what: &'static str,
    },
    /// The nonlinear fit did not converge.
    #[error("{what}: Levenberg–Marquardt did not converge in {iterations} iterations")]
    NoConvergence {
        /// Which fit.
        what: &'static str,
        /// Iterations done.
        iterations: usize,
    },
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, AnalysisError>;
