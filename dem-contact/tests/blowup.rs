//! The engine's blow-up guard: a time step 100× too large, or a non-finite value, stops
//! the run within one step with a report naming the step, the grains and the values.

mod common;

use common::*;
use dem_core::{CoreError, Domain, Vec3};

fn open_box() -> Domain {
    Domain::open(
        Vec3::new(-100.0, -100.0, -100.0),
        Vec3::new(100.0, 100.0, 100.0),
    )
}

/// A jammed packing (the small prepared system of `prepare.rs`: ~400 grains of types
/// 1–6, P/k_n ~ 2e-3) stepped with δt = 1e-3, 100× the paper's.
#[test]
fn time_step_100_times_too_large_is_caught() {
    use dem_contact::{HertzMindlin, HertzWall};
    use dem_core::{
        EngineSettings, Powder, PreparationSettings, Simulation, SlabPlacement, prepare,
    };
    let mut powder = Powder::paper();
    powder.types.truncate(6);
    let l = 16.0;
    let counts = powder.counts(l, 0.6);
    let placement = SlabPlacement {
        type_order: (1..=6).collect(),
        ..Default::default()
    };
    let placed = placement.place(&powder, &counts, l).unwrap();
    let mut sim = Simulation::new(
        placed.grains,
        placed.domain,
        HertzMindlin::paper(),
        HertzWall::paper(),
        dem_neighbor::CellList::new(),
        EngineSettings::default(),
    )
    .unwrap();
    let settings = PreparationSettings {
        shrink_steps: 10_000,
        ..Default::default()
    };
    prepare(&mut sim, l, &settings, &mut |_| {}).unwrap();
    let prepared = sim.grains().clone();
    let domain = sim.domain().clone();
    let mut engine = *sim.settings();
    engine.time_step = 1e-3;
    sim.set_settings(engine).unwrap();
    let mut failure = None;
    for _ in 0..10_000 {
        if let Err(e) = sim.step() {
            failure = Some(e);
            break;
        }
    }
    let failure = failure.expect("the guard must stop a run with a 100x time step");
    match &failure {
        CoreError::BlowUp {
            step, grains, what, ..
        } => {
            assert!(*step >= 1);
            assert!(!grains.is_empty());
            assert!(
                what.contains("overlap") || what.contains("non-finite"),
                "{what}"
            );
        }
        other => panic!("unexpected error {other}"),
    }
    let message = failure.to_string();
    assert!(
        message.contains("time step"),
        "the hint names the time step: {message}"
    );
    // the paper's time step runs the same packing without complaint
    let mut fine = paper_sim(prepared, domain, EngineSettings::default());
    fine.run(2000).unwrap();
    let (ratio, _, _) = fine.worst_overlap().unwrap();
    assert!(ratio < fine.settings().max_overlap_ratio);
}

/// Ten quiet steps of a small cluster, then `corrupt` on grain `k`: the next step must
/// fail with a blow-up report that names grain `k`.
fn caught_within_one_step(k: usize, corrupt: impl FnOnce(&mut dem_core::Grains)) {
    let grains = dense_cluster(5, 30, 6, 0.01, 0.5, 0.5, Vec3::zeros());
    let mut sim = paper_sim(grains, open_box(), undamped_settings(0.4));
    sim.run(10).unwrap();
    let id = sim.grains().id[k];
    corrupt(sim.grains_mut());
    match sim.step() {
        Err(CoreError::BlowUp { grains, .. }) => assert!(grains.contains(&id), "{grains:?}"),
        other => panic!("expected a blow-up report, got {other:?}"),
    }
}

#[test]
fn non_finite_velocity_is_caught_within_one_step() {
    caught_within_one_step(7, |g| g.velocity[7].x = f64::NAN);
}

/// An infinite spin is caught too (the gather tests every component of the kicked
/// velocity and spin for an infinite value as for a NaN).
#[test]
fn infinite_spin_is_caught_within_one_step() {
    caught_within_one_step(11, |g| g.spin[11].z = f64::NEG_INFINITY);
}

/// A non-finite force alone (the grains' own state finite) is caught within one step:
/// a bottom wall moving at a NaN speed gives the grains touching it NaN wall forces,
/// which the gather sees through their kicked velocities.
#[test]
fn non_finite_force_is_caught_within_one_step() {
    use dem_core::WallSide;
    let (grains, domain) = prepared_small();
    let mut sim = paper_sim(grains, domain, dem_core::EngineSettings::default());
    sim.run(10).unwrap();
    let touching: Vec<u64> = sim
        .wall_forces()
        .iter()
        .zip(sim.wall_candidates())
        .filter(|(f, c)| {
            **f != dem_core::WallForce::ZERO
                && sim.domain().walls[c.wall as usize].side == WallSide::Bottom
        })
        .map(|(_, c)| sim.grains().id[c.grain as usize])
        .collect();
    assert!(!touching.is_empty(), "grains rest on the bottom wall");
    sim.set_wall_velocity(WallSide::Bottom, Vec3::new(f64::NAN, 0.0, 0.0));
    match sim.step() {
        Err(CoreError::BlowUp { grains, what, .. }) => {
            // exactly the grains on the bottom wall, each once (the report lists at
            // most 16)
            let count = format!("{} grains have non-finite values", touching.len());
            assert!(what.starts_with(&count), "{what}");
            assert!(!grains.is_empty());
            assert!(grains.iter().all(|id| touching.contains(id)), "{grains:?}");
        }
        other => panic!("expected a blow-up report, got {other:?}"),
    }
}

/// One type-2 grain (radius 0.615, mass 2.504) fired at the top wall of a shear cell
/// along +z at `speed`; the grain and the outcome of `steps` steps of the paper's model.
fn fired_at_the_top_wall(speed: f64, steps: usize) -> (dem_core::Grains, Result<(), CoreError>) {
    fired_at_a_wall_of(dem_core::WallExtent::Plane, speed, steps)
}

/// As [`fired_at_the_top_wall`], with walls of `extent`.
fn fired_at_a_wall_of(
    extent: dem_core::WallExtent,
    speed: f64,
    steps: usize,
) -> (dem_core::Grains, Result<(), CoreError>) {
    let l = 10.0;
    let domain = Domain::shear_cell(l, l, l, Vec3::zeros());
    let mut grain = dem_core::Grain::at_rest(7, 2, 0.615, 2.504, Vec3::new(5.0, 5.0, l - 0.7));
    grain.velocity = Vec3::new(0.0, 0.0, speed);
    let grains = dem_core::Grains::from_grains(&[grain]);
    let mut sim = paper_sim(grains, domain, dem_core::EngineSettings::default());
    sim.set_wall_extent(extent);
    let mut outcome = Ok(());
    for _ in 0..steps {
        if let Err(e) = sim.step() {
            outcome = Err(e);
            break;
        }
    }
    (sim.grains().clone(), outcome)
}

/// A grain that hits a flat wall with more kinetic energy than the wall's repulsion takes
/// up over one radius passes its plane, and the wall law (δ_w = R − |z − z_w|, as
/// LAMMPS's) then pushes it outward for good: the guard stops the run at the step its
/// centre crosses, naming the grain and the wall. A slower grain bounces back. The Hertz
/// wall's energy over one radius, (2/5) k_n R³ = 1.6e6 for this grain, is that of a
/// speed of about 1100; 300 and 20000 lie well on either side of it.
#[test]
fn a_grain_through_a_wall_is_caught_at_the_crossing() {
    let (bounced, outcome) = fired_at_the_top_wall(300.0, 400);
    outcome.expect("a grain at 300 bounces off the wall");
    assert!(
        bounced.velocity[0].z < 0.0,
        "it comes back: {:?}",
        bounced.velocity[0]
    );
    assert!(bounced.position[0].z < 10.0);
    let (lost, outcome) = fired_at_the_top_wall(20_000.0, 400);
    match outcome {
        Err(CoreError::BlowUp {
            grains,
            what,
            cause,
            ..
        }) => {
            assert_eq!(cause, dem_core::BlowUpCause::ThroughWall);
            assert_eq!(grains, vec![7]);
            assert!(what.contains("went through the top wall"), "{what}");
            // stopped at the crossing: the centre is beyond the plane by less than one
            // step's travel
            let beyond = lost.position[0].z - 10.0;
            assert!(beyond > 0.0 && beyond < 20_000.0 * 1e-5, "{beyond}");
        }
        other => panic!("expected the guard to stop the run, got {other:?}"),
    }
}

/// A half-space wall holds a grain that a plane wall loses. At 1500 the grain carries
/// 1.9× the plane wall's energy over one radius, so it passes the plane; a half-space
/// wall's repulsion over two radii, 2^2.5 = 5.7× that energy, still turns it back. At
/// 20000 it carries more than even that and ends wholly inside the wall, which stops the
/// run.
#[test]
fn a_half_space_wall_pushes_a_grain_past_its_plane_back_in() {
    use dem_core::WallExtent;
    let (_, outcome) = fired_at_a_wall_of(WallExtent::Plane, 1500.0, 400);
    assert!(
        matches!(
            outcome,
            Err(CoreError::BlowUp {
                cause: dem_core::BlowUpCause::ThroughWall,
                ..
            })
        ),
        "a plane wall loses it: {outcome:?}"
    );
    let (bounced, outcome) = fired_at_a_wall_of(WallExtent::HalfSpace, 1500.0, 400);
    outcome.expect("a half-space wall turns a grain at 1500 back");
    let v = bounced.velocity[0];
    assert!(v.z < 0.0, "it comes back: {v:?}");
    assert!(v.z.abs() <= 1500.0, "the wall gives no energy: {v:?}");
    assert!(
        bounced.position[0].z < 10.0 - 0.615,
        "clear of the wall: {:?}",
        bounced.position[0]
    );
    let (inside, outcome) = fired_at_a_wall_of(WallExtent::HalfSpace, 20_000.0, 400);
    match outcome {
        Err(CoreError::BlowUp { cause, what, .. }) => {
            assert_eq!(cause, dem_core::BlowUpCause::ThroughWall);
            assert!(what.contains("wholly inside"), "{what}");
            assert!(inside.position[0].z > 10.0 + 0.615);
        }
        other => panic!("expected the guard to stop the run, got {other:?}"),
    }
}
