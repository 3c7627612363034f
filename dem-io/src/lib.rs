//! # dem-io
//!
//! Input and output for the `dem` workspace of Discrete Element Method simulations:
//!
//! - [`config`]: the TOML study file: every parameter of SPEC with the paper's values
//!   as defaults, validated with errors that name the key, line and allowed range, and
//!   [`config::default_toml`], the commented default file (`dem config default`);
//! - [`lammps_data`]: LAMMPS data files (`atom_style sphere`), import and export;
//! - [`dump`]: LAMMPS `dump custom` text (OVITO), writer and any-column reader;
//! - [`contact_dump`]: the contacts of a step (pairs and walls, branch vectors,
//!   forces) as LAMMPS `dump local` text (OVITO), writer and any-column reader;
//! - [`vtu`]: VTK XML unstructured grids and `.pvd` series (ParaView);
//! - [`series`]: time-series CSV, one flushed row per sample;
//! - [`checkpoint`]: versioned, checksummed, atomically written and rotated checkpoints
//!   of the whole state, contact histories included;
//! - [`convert`](mod@convert): conversions between these formats by file extension;
//! - [`plot`]: line charts as PNG, and the canvas, font and colours the study's
//!   figures (in `dem-study`) are drawn with;
//! - [`state`]: the [`State`] the formats exchange and the [`Boundary`] a format may
//!   not store; [`atomic`]: atomic file replacement.
//!
//! No parser panics on any input (a proptest feeds random and mutated files to all).
//!
//! ```
//! use dem_core::{Grain, Grains, Vec3};
//! use dem_io::config::Config;
//! use dem_io::dump::{DumpWriter, parse_dump};
//! use dem_io::lammps_data::LammpsData;
//! use dem_io::{Boundary, State};
//!
//! // the paper's case, with one change
//! let config = Config::from_toml_str("[material]\nfriction = 0.4\n")?;
//! assert_eq!(config.grain_counts().iter().sum::<u64>(), 13147);
//!
//! // a state, written as a LAMMPS data file and read back exactly
//! let l = config.cell.length;
//! let grains = Grains::from_grains(&[
//!     Grain::at_rest(1, 4, 1.106, 4.12, Vec3::new(10.0, 10.0, 10.0)),
//!     Grain::at_rest(2, 7, 10.695, 13157.0, Vec3::new(30.0, 30.0, 27.0)),
//! ]);
//! let state = State {
//!     grains,
//!     domain: Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(l)),
//!     step: 0,
//!     time: 0.0,
//! };
//! let text = LammpsData::from_state(&state)?.to_text();
//! let back = LammpsData::parse(&text)?.to_state(Boundary::shear_cell());
//! assert_eq!(back, state);
//!
//! // a dump frame for OVITO, parsed back to the same numbers
//! let mut dump = DumpWriter::new(Vec::new());
//! dump.write_frame(0, 0.0, &state.grains, &state.domain)?;
//! let frames = parse_dump(std::str::from_utf8(&dump.into_inner())?)?;
//! assert_eq!(frames[0].grains, state.grains);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod atomic;
pub mod checkpoint;
pub mod config;
pub mod contact_dump;
pub mod convert;
pub mod dump;
pub mod lammps_data;
pub mod plot;
pub mod series;
pub mod state;
pub mod vtu;

pub use checkpoint::{Checkpoint, CheckpointError, CheckpointStore, SavedState};
pub use config::{Config, ConfigError, StabilityPolicy, StabilityWarning, default_toml};
pub use contact_dump::{
    ContactDumpReader, ContactDumpWriter, ContactEntry, ContactFrame, SlidingRule,
    read_contact_dump,
};
pub use convert::{ConvertError, ConvertOptions, Format, convert};
pub use dump::{DumpError, DumpFrame, DumpReader, DumpWriter};
pub use lammps_data::{DataError, LammpsData};
pub use plot::PlotError;
pub use series::{SeriesError, SeriesWriter};
pub use state::{Boundary, State};
pub use vtu::{PvdWriter, VtuError};
