//! ns per pair contact of every granular model, scalar (`PairLaw::force`) and batched
//! (`PairLaw::force_batch`, `PAIR_LANES` lanes), in one table, with the paper's `HertzMindlin` as
//! the reference, and the laws a study file chooses by name (`chosen:`, the parts
//! dispatched at run time). The granular laws have no batched kernel of their own (their
//! batched column is the trait's lane-by-lane fallback). `-- --quick` measures fewer rounds.
//!
//! A plain timing harness (best of several rounds over 4096 contacts, histories
//! advancing): on a shared machine the figures are indicative only.

use dem_contact::granular::*;
use dem_contact::{DampingMode, HertzMindlin};
use dem_core::{PAIR_LANES, PairBatch, PairBatchForces, PairGeometry, PairLaw, StepInfo, Vec3};
use std::hint::black_box;
use std::time::Instant;

const CONTACTS: usize = 4096;

/// Contacts of grains of radius ~1 (overlaps up to 0.5% of R*), normals over the
/// sphere, velocities and spins up to 1 (sticking and sliding).
fn geometries() -> Vec<PairGeometry> {
    (0..CONTACTS)
        .map(|k| {
            let t = k as f64;
            let normal =
                Vec3::new((t * 0.37).sin(), (t * 0.73).cos(), (t * 0.11).sin()).normalize();
            let overlap = 1e-5 + 2.5e-3 * ((t * 0.91).sin().abs());
            let radius_j = 0.8 + 0.4 * ((t * 0.3).sin().abs());
            PairGeometry {
                normal,
                distance: 1.0 + radius_j - overlap,
                overlap,
                radius_i: 1.0,
                radius_j,
                mass_i: 4.0,
                mass_j: 2.0,
                relative_velocity: Vec3::new((t * 1.3).sin(), (t * 1.7).cos(), (t * 0.5).sin()),
                spin_i: Vec3::new((t * 0.2).cos(), 0.0, 0.3),
                spin_j: Vec3::new(0.0, -0.2, (t * 0.4).sin()),
            }
        })
        .collect()
}

/// Best ns per contact over `rounds` rounds of one pass over the contacts.
fn time_scalar<L: PairLaw>(law: &L, g: &[PairGeometry], rounds: usize) -> f64 {
    let mut histories = vec![L::History::default(); g.len()];
    let step = StepInfo {
        dt: 1e-5,
        advance_history: true,
    };
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let start = Instant::now();
        for (geometry, h) in g.iter().zip(histories.iter_mut()) {
            black_box(law.force(black_box(geometry), h, &step));
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    best * 1e9 / g.len() as f64
}

fn time_batched<L: PairLaw>(law: &L, g: &[PairGeometry], rounds: usize) -> f64 {
    let mut histories = vec![L::History::default(); g.len()];
    let step = StepInfo {
        dt: 1e-5,
        advance_history: true,
    };
    let batches: Vec<PairBatch> = g
        .chunks(PAIR_LANES)
        .map(|chunk| {
            let mut b = PairBatch::default();
            for geometry in chunk {
                b.push(geometry);
            }
            b
        })
        .collect();
    let mut out = PairBatchForces::default();
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let start = Instant::now();
        for (k, b) in batches.iter().enumerate() {
            let base = k * PAIR_LANES;
            let lanes = std::array::from_fn(|l| base + l);
            law.force_batch(black_box(b), &mut histories, &lanes, &step, &mut out);
            black_box(&out);
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    best * 1e9 / g.len() as f64
}

fn row<L: PairLaw>(name: &str, law: &L, g: &[PairGeometry], rounds: usize, own_batch: bool) {
    let scalar = time_scalar(law, g, rounds);
    let batched = time_batched(law, g, rounds);
    let kind = if own_batch { "own kernel" } else { "fallback" };
    println!("| {name} | {scalar:.1} | {batched:.1} ({kind}) |");
}

const MATERIAL: Material = Material {
    youngs_modulus: 2.7e6,
    poisson_ratio: 0.3,
};

fn friction(stiffness: f64) -> TangentialParameters {
    TangentialParameters {
        stiffness,
        damping_ratio: 0.5,
        friction: 0.5,
    }
}

const ROLLING: RollingSds = RollingSds {
    stiffness: 2e4,
    damping: 10.0,
    friction: 0.1,
};
const TWISTING: TwistingSds = TwistingSds {
    stiffness: 500.0,
    damping: 1.0,
    friction: 0.05,
};

fn main() -> Result<(), GranularError> {
    let quick = std::env::args().any(|a| a == "--quick");
    let rounds = if quick { 5 } else { 50 };
    let g = geometries();
    let tsuji = TsujiDamping::new(0.6, DampingMode::PaperPolynomial)?;
    let mindlin = Mindlin(friction(MATERIAL.mindlin_stiffness()));
    println!("| model | scalar ns/contact | batched ns/contact |");
    println!("|---|---|---|");
    row(
        "paper HertzMindlin",
        &HertzMindlin::paper(),
        &g,
        rounds,
        true,
    );
    row(
        "hooke + velocity + linear_history",
        &GranularLaw::new(
            Hooke { stiffness: 5e4 },
            VelocityDamping { coefficient: 20.0 },
            LinearHistory(friction(2.5e4)),
            NoRolling {},
            NoTwisting {},
        )?,
        &g,
        rounds,
        false,
    );
    row(
        "hertz + mass_velocity + mindlin",
        &GranularLaw::new(
            Hertz { stiffness: 2e6 },
            MassVelocityDamping { coefficient: 20.0 },
            Mindlin(friction(1e6)),
            NoRolling {},
            NoTwisting {},
        )?,
        &g,
        rounds,
        false,
    );
    row(
        "hertz/material + viscoelastic + mindlin",
        &GranularLaw::new(
            HertzMaterial { material: MATERIAL },
            ViscoelasticDamping { coefficient: 200.0 },
            mindlin,
            NoRolling {},
            NoTwisting {},
        )?,
        &g,
        rounds,
        false,
    );
    row(
        "hertz/material + tsuji + mindlin_rescale",
        &GranularLaw::new(
            HertzMaterial { material: MATERIAL },
            tsuji,
            MindlinRescale(friction(MATERIAL.mindlin_stiffness())),
            NoRolling {},
            NoTwisting {},
        )?,
        &g,
        rounds,
        false,
    );
    row(
        "dmt + viscoelastic + mindlin",
        &GranularLaw::new(
            Dmt {
                material: MATERIAL,
                surface_energy: 5.0,
            },
            ViscoelasticDamping { coefficient: 200.0 },
            mindlin,
            NoRolling {},
            NoTwisting {},
        )?,
        &g,
        rounds,
        false,
    );
    row(
        "jkr + tsuji + mindlin",
        &GranularLaw::new(
            Jkr {
                material: MATERIAL,
                surface_energy: 20.0,
            },
            tsuji,
            mindlin,
            NoRolling {},
            NoTwisting {},
        )?,
        &g,
        rounds,
        false,
    );
    row(
        "hertz/material + tsuji + mindlin + rolling sds + twisting sds",
        &GranularLaw::new(
            HertzMaterial { material: MATERIAL },
            tsuji,
            mindlin,
            ROLLING,
            TWISTING,
        )?,
        &g,
        rounds,
        false,
    );
    row(
        "hooke + mass_velocity + linear_history + rolling sds + twisting marshall",
        &GranularLaw::new(
            Hooke { stiffness: 5e4 },
            MassVelocityDamping { coefficient: 20.0 },
            LinearHistory(friction(2.5e4)),
            ROLLING,
            TwistingMarshall {},
        )?,
        &g,
        rounds,
        false,
    );
    // the same models chosen by name, as a study file does (parts dispatched at run time)
    let chosen = |normal, tangential, rolling, twisting| {
        ContactModel {
            normal,
            damping: DampingChoice::Tsuji(tsuji),
            tangential,
            rolling,
            twisting,
        }
        .law()
    };
    row(
        "chosen: hertz/material + tsuji + mindlin_rescale",
        &chosen(
            NormalChoice::HertzMaterial(HertzMaterial { material: MATERIAL }),
            TangentialChoice::MindlinRescale(MindlinRescale(friction(
                MATERIAL.mindlin_stiffness(),
            ))),
            RollingChoice::None,
            TwistingChoice::None,
        )?,
        &g,
        rounds,
        false,
    );
    row(
        "chosen: jkr + tsuji + mindlin",
        &chosen(
            NormalChoice::Jkr(Jkr {
                material: MATERIAL,
                surface_energy: 20.0,
            }),
            TangentialChoice::Mindlin(mindlin),
            RollingChoice::None,
            TwistingChoice::None,
        )?,
        &g,
        rounds,
        false,
    );
    row(
        "chosen: hertz/material + tsuji + mindlin + rolling sds + twisting sds",
        &chosen(
            NormalChoice::HertzMaterial(HertzMaterial { material: MATERIAL }),
            TangentialChoice::Mindlin(mindlin),
            RollingChoice::Sds(ROLLING),
            TwistingChoice::Sds(TWISTING),
        )?,
        &g,
        rounds,
        false,
    );
    Ok(())
}
