//! Ghosts of a domain decomposition for the paper's powder (issue 21): for 2, 4 and 8
//! ranks on the automatic process grid, each rank's owned grains and ghost copies under
//! each rule of `dem_core::decomposition`, with the ghost fraction and the bytes a rank
//! receives per step for its ghosts' positions, velocities and spins (72 B each).
//!
//! States: the cached sheared 13147-grain benchmark state (`shear_bench` builds it), and
//! the paper's 131420-grain system as placed by the preparation's unmixed slabs, its x
//! coordinates scaled from the placement's elongated box to the cube (not relaxed: the
//! positions stand for the density, which is all the census reads).
//!
//! With `--lammps` the periodic images along unsplit axes are counted as ghosts too, as
//! LAMMPS holds them, so that the figures compare with LAMMPS's `Nghost`.
//!
//! `cargo run --release -p dem-contact --example ghost_census [--lammps]`

// (this example reads the cached state only, not the engine built from it)
#[allow(dead_code)]
mod bench_state;

use bench_state::Ckpt;
use dem_core::decomposition::{GhostRule, ProcessGrid, ghost_census};
use dem_core::{Domain, Grains, Powder, SlabPlacement, Vec3};
use dem_io::checkpoint::read_file;

/// The skin of the engine's default settings.
const SKIN: f64 = 0.4;

/// Bytes a rank receives per ghost and step: position, velocity and spin.
const GHOST_BYTES: f64 = 72.0;

fn placed_131420() -> Result<(Grains, Domain), Box<dyn std::error::Error>> {
    let l = 114.94;
    let powder = Powder::paper();
    let placed = SlabPlacement::default().place(&powder, &powder.counts(l, 0.6), l)?;
    let mut grains = placed.grains;
    let lx = placed.domain.lengths().x;
    for p in grains.position.iter_mut() {
        p.x *= l / lx;
    }
    Ok((grains, Domain::shear_cell(l, l, l, Vec3::zeros())))
}

fn table(name: &str, grains: &Grains, domain: &Domain, images: bool) {
    println!();
    println!(
        "{name}: {} grains, box {:.3} x {:.3} x {:.3}, skin {SKIN}{}",
        grains.len(),
        domain.lengths().x,
        domain.lengths().y,
        domain.lengths().z,
        if images {
            " (periodic images counted as ghosts, as LAMMPS)"
        } else {
            ""
        }
    );
    println!();
    println!(
        "| ranks (grid) | rule | ghosts per rank (mean, max) | ghosts / owned | received per step and rank (mean) |"
    );
    println!("|---|---|---|---|---|");
    for ranks in [2, 4, 8] {
        let Ok(grid) = ProcessGrid::automatic(ranks, domain) else {
            continue;
        };
        for (rule, label) in [
            (GhostRule::BySize, "by size (`reduce/multi`)"),
            (GhostRule::ToLargest, "to the largest (`multi`)"),
            (GhostRule::Uniform, "uniform (`bin`)"),
        ] {
            let census = ghost_census(grains, domain, &grid, SKIN, rule, images);
            let ghosts: Vec<usize> = census.iter().map(|r| r.ghosts).collect();
            let mean = ghosts.iter().sum::<usize>() as f64 / ranks as f64;
            let max = ghosts.iter().copied().max().unwrap_or(0);
            let owned = grains.len() as f64 / ranks as f64;
            println!(
                "| {ranks} ({}×{}×{}) | {label} | {mean:.0}, {max} | {:.3} | {:.1} kB |",
                grid.counts[0],
                grid.counts[1],
                grid.counts[2],
                mean / owned,
                mean * GHOST_BYTES * 1e-3
            );
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let images = std::env::args().any(|a| a == "--lammps");
    let ckpt: Ckpt = read_file(bench_state::path()).map_err(|e| {
        format!("no cached benchmark state ({e}): run the shear_bench example once")
    })?;
    table(
        "sheared 13147-grain benchmark state",
        &ckpt.state.grains,
        &ckpt.state.domain,
        images,
    );
    let (grains, domain) = placed_131420()?;
    table("131420-grain system (placed)", &grains, &domain, images);
    Ok(())
}
