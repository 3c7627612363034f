//! The mixing analysis of a LAMMPS dump with the libraries alone (no CLI): read the
//! last frame (any `dump custom` column order), build a snapshot without contacts, and
//! print the z-plane averages of the mixing index and the local strain rate, by mass
//! and by number.
//!
//! `cargo run --release -p dem-cli --example analyze_dump -- FILE.lammpstrj [CUBE_SIDE]`
//!
//! `main` parses the arguments and prints what [`analyze`] returns;
//! `dem-cli/tests/examples.rs` runs the same [`analyze`] on dumps it writes.

use dem_analysis::{CubeSettings, PlaneAverages, Weighting, plane_averages};
use dem_core::{ContactList, Snapshot};
use dem_io::dump::read_last_frame;
use std::error::Error;
use std::path::Path;

/// The paper's cube side, used without a second argument.
pub const DEFAULT_CUBE_SIDE: f64 = 27.0;

/// The analysis of a dump's last frame.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// Step of the frame.
    pub step: u64,
    /// Number of grains in the frame.
    pub grains: usize,
    /// Cube side used.
    pub cube_side: f64,
    /// The z-plane averages, by mass then by number.
    pub planes: Vec<(Weighting, Vec<PlaneAverages>)>,
}

/// Reads the last frame of the dump at `path` and averages the mixing index and the
/// local strain rate over the z-planes of cubes of side `cube_side`, by mass and by
/// number. The frame's z bounds are taken as the walls (the paper's cell).
pub fn analyze(path: &Path, cube_side: f64) -> Result<Analysis, Box<dyn Error>> {
    let frame = read_last_frame(path)?;
    // a dump stores periodicity; walls sit at the z bounds of the paper's cell
    let state = frame.to_state(true);
    let contacts = ContactList::default();
    let snapshot = Snapshot::new(
        state.step,
        state.time,
        &state.grains,
        &state.domain,
        &contacts,
    );
    let mut planes = Vec::new();
    for weighting in [Weighting::Mass, Weighting::Number] {
        let averages = plane_averages(&snapshot, &CubeSettings::for_dump(cube_side, weighting))?;
        planes.push((weighting, averages));
    }
    Ok(Analysis {
        step: state.step,
        grains: state.grains.len(),
        cube_side,
        planes,
    })
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next() else {
        eprintln!("usage: analyze_dump FILE.lammpstrj [CUBE_SIDE (default {DEFAULT_CUBE_SIDE})]");
        std::process::exit(2);
    };
    let side: f64 = match args.next() {
        Some(a) => a.parse()?,
        None => DEFAULT_CUBE_SIDE,
    };
    let analysis = analyze(Path::new(&path), side)?;
    println!(
        "{path}: step {}, {} grains, cube side {side}",
        analysis.step, analysis.grains
    );
    for (weighting, planes) in &analysis.planes {
        println!("weighting {}:", weighting.name());
        for p in planes {
            println!(
                "  plane z = {:>6}: {} cubes, <delta_theta> = {:?}, <gamma_dot_loc> = {:?}",
                p.plane_z, p.cubes, p.delta_theta, p.local_strain_rate
            );
        }
    }
    Ok(())
}
