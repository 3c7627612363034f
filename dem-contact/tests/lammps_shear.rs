//! The engine replays LAMMPS's trajectory of a small sheared polydisperse cell
//! (`tests/data/lammps-shear`, made by `bench/lammps/in.shear_ref` from
//! `bench/lammps/shear_ref.data`): 219 grains of types 1–6 in a 14³ shear cell (periodic
//! x, y; walls at z = 0 and z = 14, the top one moving at 5 along x), dense
//! (φ ≈ 0.55) with small overlaps, random velocities and spins, global damping 0.01,
//! δt = 1e-5, 400 steps dumped every 20.
//!
//! Every dumped step must agree for every grain in position (minimum image of the
//! difference: LAMMPS wraps only when it re-neighbors, we wrap every step), velocity,
//! spin, force and torque, and the number of pair and wall contacts must equal
//! LAMMPS's thermo output (`shear_ref.log`).
//!
//! Tolerance: 1e-9 relative to the magnitude of each 3-vector (as in `lammps_pair2.rs`).
//! LAMMPS against itself with another neighbor style (`bin` vs `multi`, which changes
//! the order of the force sums) differs by up to 1.4e-11 in this measure over the same
//! 400 steps (forces; velocities 1.4e-12), so 1e-9 leaves room only for the order of
//! floating-point operations, not for a different physics.

mod common;

use common::{AllPairs, read_dump};
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{Domain, EngineSettings, Grain, Grains, Simulation, Vec3, WallSide};

const TOLERANCE: f64 = 1e-9;
const BOX: f64 = 14.0;
const WALL_SPEED: f64 = 5.0;

/// LAMMPS's thermo table: step → (pair contacts, bottom-wall contacts, top-wall contacts).
fn lammps_contacts() -> Vec<(u64, usize, usize, usize)> {
    let path = common::data_dir().join("lammps-shear/shear_ref.log");
    let text = std::fs::read_to_string(path).expect("LAMMPS log is readable");
    let mut rows = Vec::new();
    let mut in_table = false;
    for line in text.lines() {
        if line.starts_with("Step KinEng v_pairs c_nbot c_ntop") {
            in_table = true;
            continue;
        }
        if in_table {
            if line.starts_with("Loop time") {
                break;
            }
            let v: Vec<&str> = line.split_whitespace().collect();
            let int = |s: &str| s.parse::<f64>().expect("a number") as usize;
            rows.push((
                v[0].parse().expect("a step"),
                int(v[2]),
                int(v[3]),
                int(v[4]),
            ));
        }
    }
    rows
}

#[test]
fn replays_lammps_shear_cell() {
    let frames = read_dump(&common::data_dir().join("lammps-shear/shear_ref.dump"));
    assert_eq!(frames.len(), 21, "dump holds steps 0, 20, ..., 400");
    let contacts = lammps_contacts();
    assert_eq!(
        contacts.len(),
        frames.len(),
        "one thermo row per dumped step"
    );
    let grains = Grains::from_grains(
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
    );
    let domain = Domain::shear_cell(BOX, BOX, BOX, Vec3::new(WALL_SPEED, 0.0, 0.0));
    let settings = EngineSettings {
        time_step: 1e-5,
        global_damping: 0.01,
        skin: 0.4,
        reorder_every: 0,
        ..Default::default()
    };
    let mut sim = Simulation::new(
        grains,
        domain,
        HertzMindlin::paper(),
        HertzWall::paper(),
        AllPairs,
        settings,
    )
    .unwrap();
    sim.set_record_details(true);
    sim.setup().unwrap();

    let names = ["position", "velocity", "spin", "force", "torque"];
    let mut worst = [0.0_f64; 5];
    let (mut pair_sliding, mut wall_sliding) = (0usize, 0usize);
    for (frame, &(c_step, c_pairs, c_bottom, c_top)) in frames.iter().zip(&contacts) {
        while sim.step_count() < frame.step {
            sim.step().unwrap();
            pair_sliding += sim.pair_forces().iter().filter(|f| f.sliding).count();
            wall_sliding += sim.wall_forces().iter().filter(|f| f.sliding).count();
        }
        assert_eq!(frame.step, sim.step_count());
        let g = sim.grains();
        let domain = sim.domain();
        for (row, i) in frame.rows.iter().zip(0..) {
            assert_eq!(g.id[i], row[0] as u64);
            let checks = [
                (g.position[i], 4),
                (g.velocity[i], 7),
                (g.spin[i], 10),
                (g.force[i], 13),
                (g.torque[i], 16),
            ];
            for (q, (ours, col)) in checks.into_iter().enumerate() {
                let theirs = Vec3::new(row[col], row[col + 1], row[col + 2]);
                let diff = if q == 0 {
                    // periodic images: LAMMPS's positions may lie a box length away
                    domain.minimum_image_any(ours - theirs)
                } else {
                    ours - theirs
                };
                let scale = theirs.norm().max(ours.norm());
                let rel = if scale > 0.0 {
                    diff.norm() / scale
                } else {
                    0.0
                };
                worst[q] = worst[q].max(rel);
                assert!(
                    rel <= TOLERANCE,
                    "step {} grain {} {}: ours {ours:?} LAMMPS {theirs:?} (rel {rel:e})",
                    frame.step,
                    row[0],
                    names[q]
                );
            }
        }
        // contact counts against LAMMPS's (compute contact/atom, fix wall/gran contacts)
        assert_eq!(c_step, frame.step);
        let list = sim.contacts();
        let bottom = list
            .walls
            .iter()
            .filter(|w| w.side == WallSide::Bottom)
            .count();
        let top = list.walls.len() - bottom;
        assert_eq!(
            (list.pairs.len(), bottom, top),
            (c_pairs, c_bottom, c_top),
            "step {}: contacts (pairs, bottom, top) differ from LAMMPS",
            frame.step
        );
    }
    // the case exercises what it is meant to: touching grains and walls, and sliding
    let (pairs0, bottom0, top0) = (contacts[0].1, contacts[0].2, contacts[0].3);
    assert!(pairs0 > 400 && bottom0 > 20 && top0 > 20);
    assert!(pair_sliding > 0, "some pair contact slides");
    assert!(wall_sliding > 0, "some wall contact slides");
    eprintln!(
        "lammps-shear: worst relative deviation per 3-vector: {}",
        names
            .iter()
            .zip(worst)
            .map(|(n, w)| format!("{n} {w:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    eprintln!(
        "lammps-shear: contacts at step 0: {pairs0} pairs, {bottom0} bottom wall, {top0} top wall; \
         sliding contact-steps: {pair_sliding} pair, {wall_sliding} wall"
    );
}
