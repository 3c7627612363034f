//! The engine replays LAMMPS's two-grain trajectory (`tests/data/lammps-pair2`, a copy
//! of `shared/validation/lammps-pair2`): two type-4 grains pressed together, sticking
//! then sliding, 1000 steps, with and without global damping. Every dumped step must
//! agree in positions, velocities, spins, forces and torques.
//!
//! Tolerance: 1e-9 relative to the magnitude of each 3-vector (the bar; the
//! case was replicated independently to 3e-12, so 1e-9 leaves room only for the
//! different order of floating-point operations, not for a different physics).

mod common;

use common::{AllPairs, read_dump};
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{Domain, EngineSettings, Grain, Grains, Simulation, Vec3};

const TOLERANCE: f64 = 1e-9;

fn replay(file: &str, global_damping: f64) {
    let frames = read_dump(&common::data_dir().join("lammps-pair2").join(file));
    assert_eq!(frames.len(), 1001, "dump holds steps 0..=1000");
    let first = &frames[0];
    let grains = Grains::from_grains(
        &first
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
    let domain = Domain::open(Vec3::zeros(), Vec3::new(20.0, 20.0, 20.0));
    let settings = EngineSettings {
        time_step: 1e-5,
        global_damping,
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
    let mut worst = 0.0_f64;
    let mut sliding_steps = 0;
    for frame in &frames {
        assert_eq!(frame.step, sim.step_count());
        let g = sim.grains();
        for (row, i) in frame.rows.iter().zip(0..) {
            assert_eq!(g.id[i], row[0] as u64);
            let checks = [
                ("position", g.position[i], 4),
                ("velocity", g.velocity[i], 7),
                ("spin", g.spin[i], 10),
                ("force", g.force[i], 13),
                ("torque", g.torque[i], 16),
            ];
            for (name, ours, col) in checks {
                let theirs = Vec3::new(row[col], row[col + 1], row[col + 2]);
                let scale = theirs.norm().max(ours.norm());
                let err = (ours - theirs).norm();
                let rel = if scale > 0.0 { err / scale } else { 0.0 };
                worst = worst.max(rel);
                assert!(
                    rel <= TOLERANCE,
                    "{file} step {} grain {} {name}: ours {ours:?} LAMMPS {theirs:?} (rel {rel:e})",
                    frame.step,
                    row[0]
                );
            }
        }
        if sim.pair_forces().iter().any(|f| f.sliding) {
            sliding_steps += 1;
        }
        if frame.step < 1000 {
            sim.step().unwrap();
        }
    }
    // The README: the contact sticks for about 337 contact-steps, then slides (33).
    assert!(
        (25..=40).contains(&sliding_steps),
        "sliding steps {sliding_steps}"
    );
    eprintln!("{file}: worst relative deviation {worst:e}, sliding steps {sliding_steps}");
}

#[test]
fn replays_lammps_without_global_damping() {
    replay("pair2_novisc.dump", 0.0);
}

#[test]
fn replays_lammps_with_global_damping() {
    replay("pair2_visc0.01.dump", 0.01);
}
