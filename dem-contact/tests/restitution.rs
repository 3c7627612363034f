//! Restitution of head-on collisions through the whole engine, for every pair of the
//! paper's seven grain types, global damping off.
//!
//! With Tsuji's polynomial α(0.5) = 0.34074 in SPEC's Hertz form, LAMMPS rebounds with
//! e ≈ 0.616 (not 0.5); the default must reproduce that (± 0.005). The opt-in exact
//! damping must give the requested e (± 0.005) for e in {0.3, 0.5, 0.7, 0.9}.

mod common;

use common::*;
use dem_contact::{DampingMode, HertzMindlin, HertzWall};
use dem_core::{Domain, Grain, Grains, Powder, Simulation, Vec3};

/// Head-on collision of a type-`a` and a type-`b` grain approaching at `speed`; returns
/// the measured restitution (separation speed / approach speed).
fn collide(law: HertzMindlin, a: u32, b: u32, speed: f64) -> f64 {
    let powder = Powder::paper();
    let (ta, tb) = (powder.by_id(a).unwrap(), powder.by_id(b).unwrap());
    let gap = 1e-4;
    let mut ga = Grain::at_rest(1, a, ta.radius(), ta.mass, Vec3::zeros());
    let mut gb = Grain::at_rest(
        2,
        b,
        tb.radius(),
        tb.mass,
        Vec3::new(ta.radius() + tb.radius() + gap, 0.0, 0.0),
    );
    // centre-of-mass frame
    let total = ta.mass + tb.mass;
    ga.velocity = Vec3::new(speed * tb.mass / total, 0.0, 0.0);
    gb.velocity = Vec3::new(-speed * ta.mass / total, 0.0, 0.0);
    let domain = Domain::open(Vec3::new(-50.0, -50.0, -50.0), Vec3::new(50.0, 50.0, 50.0));
    let mut sim = Simulation::new(
        Grains::from_grains(&[ga, gb]),
        domain,
        law,
        HertzWall::paper(),
        AllPairs,
        undamped_settings(0.4),
    )
    .unwrap();
    sim.set_record_details(true);
    let mut touched = false;
    for _ in 0..2_000_000 {
        sim.step().unwrap();
        let in_contact = sim.pair_forces().iter().any(|f| f.normal.norm() > 0.0);
        touched |= in_contact;
        if touched && !in_contact {
            break;
        }
    }
    assert!(touched, "grains {a}-{b} never touched");
    let g = sim.grains();
    let separation = g.velocity[1].x - g.velocity[0].x;
    separation / speed
}

#[test]
fn paper_damping_rebounds_like_lammps_for_all_type_pairs() {
    let law = HertzMindlin::paper();
    let mut report = Vec::new();
    for a in 1..=7 {
        for b in a..=7 {
            let e = collide(law, a, b, 0.5);
            report.push(format!("{a}-{b}: {e:.4}"));
            assert!((e - 0.616).abs() <= 0.005, "types {a}-{b}: e = {e}");
        }
    }
    eprintln!("paper alpha, e measured: {}", report.join(", "));
}

#[test]
fn exact_damping_gives_requested_restitution() {
    for target in [0.3, 0.5, 0.7, 0.9] {
        let law = HertzMindlin::with_restitution(target, DampingMode::Exact).unwrap();
        let mut worst: f64 = 0.0;
        for a in 1..=7 {
            for b in a..=7 {
                let e = collide(law, a, b, 0.5);
                worst = worst.max((e - target).abs());
                assert!(
                    (e - target).abs() <= 0.005,
                    "e = {target}, types {a}-{b}: {e}"
                );
            }
        }
        eprintln!(
            "exact alpha {:.5} for e = {target}: worst |e - target| = {worst:.5}",
            law.damping_alpha
        );
    }
}

#[test]
fn restitution_does_not_depend_on_speed() {
    let law = HertzMindlin::paper();
    let slow = collide(law, 4, 4, 0.05);
    let fast = collide(law, 4, 4, 2.0);
    assert!((slow - fast).abs() < 0.005, "{slow} vs {fast}");
}
