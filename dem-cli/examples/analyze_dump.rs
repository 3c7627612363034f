//! The mixing analysis of a LAMMPS dump with the libraries alone (no CLI): read the
//! last frame (any `dump custom` column order), build a snapshot without contacts, and
//! print the z-plane averages of the mixing index and the local strain rate, by mass
//! and by number.
//!
//! `cargo run --release -p dem-cli --example analyze_dump -- FILE.lammpstrj [CUBE_SIDE]`

use dem_analysis::{CubeSettings, Weighting, plane_averages};
use dem_core::{ContactList, Snapshot};
use dem_io::dump::read_last_frame;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next() else {
        eprintln!("usage: analyze_dump FILE.lammpstrj [CUBE_SIDE (default 27)]");
        std::process::exit(2);
    };
    let side: f64 = match args.next() {
        Some(a) => a.parse()?,
        None => 27.0,
    };
    let frame = read_last_frame(&path)?;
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
    println!(
        "{path}: step {}, {} grains, cube side {side}",
        state.step,
        state.grains.len()
    );
    for weighting in [Weighting::Mass, Weighting::Number] {
        let planes = plane_averages(&snapshot, &CubeSettings::for_dump(side, weighting))?;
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
