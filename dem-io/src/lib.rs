//! # dem-io
//!
//! Input and output for the `dem` workspace.
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod atomic;
pub mod checkpoint;
pub mod config;
pub mod convert;
pub mod dump;
pub mod lammps_data;
pub mod series;
pub mod state;
pub mod vtu;
