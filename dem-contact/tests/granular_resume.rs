//! The granular laws' histories (tangential, rolling and twisting springs) live in the
//! engine's per-contact store: a run checkpointed (dem-io's format, encoded to bytes
//! and back) and resumed continues bitwise as the uninterrupted run, with the grains
//! re-ordered every 50 steps, pair and wall contacts alike.

mod common;

use common::{AllPairs, read_dump};
use dem_contact::DampingMode;
use dem_contact::granular::*;
use dem_core::{Domain, EngineSettings, Grain, Grains, Simulation, Vec3, Wall, WallSide};
use dem_io::checkpoint::{Checkpoint, decode, encode};

type Law = GranularLaw<HertzMaterial, TsujiDamping, MindlinRescale, RollingSds, TwistingSds>;
/// The pair and wall laws' history.
type History = GranularHistory<RescaledDisplacement, RollingDisplacement, TwistAngle>;

fn law() -> Law {
    let material = Material {
        youngs_modulus: 2.7e6,
        poisson_ratio: 0.3,
    };
    GranularLaw::new(
        HertzMaterial { material },
        TsujiDamping::new(0.6, DampingMode::PaperPolynomial).unwrap(),
        MindlinRescale(TangentialParameters {
            stiffness: material.mindlin_stiffness(),
            damping_ratio: 0.5,
            friction: 0.5,
        }),
        RollingSds {
            stiffness: 2e4,
            damping: 10.0,
            friction: 0.1,
        },
        TwistingSds {
            stiffness: 500.0,
            damping: 1.0,
            friction: 0.05,
        },
    )
    .unwrap()
}

/// The grains of a validation case's first frame.
fn grains(case: &str) -> Grains {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../bench/lammps/validation");
    let frames = read_dump(&dir.join(format!("{case}.dump")));
    Grains::from_grains(
        &frames[0]
            .rows
            .iter()
            .map(|r| Grain {
                id: r[0] as u64,
                grain_type: r[1] as u32,
                radius: r[2],
                mass: r[3],
                position: Vec3::new(r[4], r[5], r[6]),
                velocity: Vec3::new(r[7], r[8], r[9]),
                spin: Vec3::new(r[10], r[11], r[12]),
            })
            .collect::<Vec<_>>(),
    )
}

fn resume_is_bitwise(case: &str, with_wall: bool) {
    let mut domain = Domain::open(Vec3::zeros(), Vec3::new(20.0, 20.0, 20.0));
    if with_wall {
        domain.walls.push(Wall::at_rest(WallSide::Bottom, 0.0));
    }
    let settings = EngineSettings {
        time_step: 1e-5,
        global_damping: 0.0,
        skin: 0.4,
        reorder_every: 50,
        ..Default::default()
    };
    let wall = GranularWall::like_lammps(law());
    let mut a = Simulation::new(grains(case), domain, law(), wall, AllPairs, settings).unwrap();
    a.setup().unwrap();
    a.run(300).unwrap();
    let ckpt = Checkpoint::capture(&a, 0.0, vec![], String::new(), "test");
    assert!(!ckpt.pair_histories.is_empty() || !ckpt.wall_histories.is_empty());
    let bytes = encode(&ckpt).unwrap();
    a.run(500).unwrap();
    let c: Checkpoint<History, History> = decode(&bytes).unwrap();
    let s = &c.state;
    let mut b = Simulation::new(
        s.grains.clone(),
        s.domain.clone(),
        law(),
        wall,
        AllPairs,
        s.settings,
    )
    .unwrap();
    c.restore_into(&mut b).unwrap();
    b.run(500).unwrap();
    assert_eq!(b.step_count(), a.step_count());
    assert_eq!(b.grains(), a.grains());
    assert_eq!(b.pair_histories(), a.pair_histories());
    assert_eq!(b.wall_histories(), a.wall_histories());
}

#[test]
fn pair_histories_survive_a_checkpoint() {
    resume_is_bitwise("rolling_twisting_sds", false);
}

#[test]
fn wall_histories_survive_a_checkpoint() {
    resume_is_bitwise("wall_rolling_twisting_sds", true);
}
