//! Errors of the core crate.

use thiserror::Error;

/// What can go wrong when building or stepping a simulation.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CoreError {
    /// A per-grain property is not allowed (non-finite, zero or negative where it must be positive).
    #[error("grain {index} (id {id}): {field} = {value} is not allowed: {allowed}")]
    InvalidGrain {
        /// Index of the grain in the arrays.
        index: usize,
        /// Stable id of the grain.
        id: u64,
        /// Name of the property.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The grain arrays do not all have the same length.
    #[error("grain arrays have inconsistent lengths: {0}")]
    InconsistentLengths(String),
    /// Two grains share one stable id.
    #[error("grain id {id} is used twice (indices {first} and {second}); ids must be unique")]
    DuplicateId {
        /// The repeated id.
        id: u64,
        /// First index holding it.
        first: usize,
        /// Second index holding it.
        second: usize,
    },
    /// The box is not valid.
    #[error("invalid domain: {0}")]
    InvalidDomain(String),
    /// A grain lies outside the box along a bounded axis.
    #[error("grain {index} (id {id}) at {axis} = {value} lies outside the box [{lo}, {hi}]")]
    OutsideDomain {
        /// Index of the grain.
        index: usize,
        /// Stable id.
        id: u64,
        /// Axis name.
        axis: &'static str,
        /// The coordinate.
        value: f64,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// An integration setting is out of range.
    #[error("invalid setting {key} = {value}: {allowed}")]
    InvalidSetting {
        /// Name of the setting.
        key: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The neighbor finder could not build the pair list.
    #[error("neighbor search failed: {0}")]
    Neighbor(#[from] NeighborError),
    /// The simulation blew up: a non-finite value, a grain through a wall or an overlap
    /// beyond the guard.
    #[error("the run blew up at step {step}: {what}. Hint: {hint}")]
    BlowUp {
        /// The step that failed.
        step: u64,
        /// Which check tripped.
        cause: BlowUpCause,
        /// What was found, with the values involved.
        what: String,
        /// Ids of the grains involved.
        grains: Vec<u64>,
        /// What to check.
        hint: String,
    },
    /// A permutation given to reorder grains is not a permutation of `0..n`.
    #[error("invalid permutation: {0}")]
    InvalidPermutation(String),
}

/// What a neighbor finder can report instead of a pair list.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum NeighborError {
    /// A periodic axis is too short for the search radius (minimum image would be ambiguous).
    #[error(
        "periodic axis {axis} has length {length}, but pairs are searched up to {cutoff}; the length must exceed twice the largest search distance"
    )]
    PeriodicAxisTooShort {
        /// Axis name.
        axis: &'static str,
        /// Box length along it.
        length: f64,
        /// Largest pair search distance.
        cutoff: f64,
    },
    /// A grain position or radius is not finite.
    #[error("grain {index} has a non-finite position or radius")]
    NonFinite {
        /// Index of the grain.
        index: usize,
    },
    /// The structure would need more cells than it can hold.
    #[error("the grid would need {cells} cells, more than the limit {limit}")]
    TooManyCells {
        /// Cells requested.
        cells: u128,
        /// Limit.
        limit: u128,
    },
    /// Any other reason, in words.
    #[error("{0}")]
    Other(String),
}

/// Which check of the blow-up guard tripped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlowUpCause {
    /// A position, velocity, spin, force or torque turned non-finite.
    NonFinite,
    /// A grain's centre passed a wall plane (the wall law would push it out of the box).
    ThroughWall,
    /// A pair overlap exceeded `engine.max_overlap_ratio` R*.
    Overlap,
}
