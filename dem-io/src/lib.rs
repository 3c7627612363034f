//! # dem-io
//!
//! Input and output for the `dem` workspace.
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod config;
pub mod dump;
pub mod lammps_data;
pub mod state;
