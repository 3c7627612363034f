//! The trajectory of a small sheared polydisperse system (the prepared packing of
//! `common::prepared_small`, about 400 grains of types 1–6, top wall at 5) does not
//! depend on the neighbor scheme or on re-ordering: the hierarchical grid and the
//! uniform cell list, with Morton re-ordering on or off, agree with the all-pairs
//! oracle after 1000 steps.
//!
//! Tolerance 1e-11 per 3-vector (positions over the grain radius, velocities and spins
//! over their largest magnitude). Every scheme lists the same pairs, so the physics is
//! the same; only the order of each grain's force sum differs. In this jammed packing
//! (P/k_n ~ 2e-3) a grain's net force is about 1e-3 of its contact forces, so the
//! round-off of the sum, ~1e-16 of the contact forces, is ~1e-13 of the net force per
//! step; measured: 1.3e-12 to 2.3e-12 after 1000 steps. (For the loose clusters of
//! `invariants.rs` the rebuild-frequency test holds to 1e-12.)

mod common;

use common::*;
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{Domain, EngineSettings, Grains, NeighborFinder, Simulation, Vec3};
use dem_neighbor::{CellList, HierarchicalGrid, MortonOrder};

fn run<N: NeighborFinder>(prepared: &(Grains, Domain), finder: N, reorder: bool) -> Grains {
    let (grains, mut domain) = prepared.clone();
    // shear: the top wall moves at 5 along x
    for w in domain.walls.iter_mut() {
        if w.side == dem_core::WallSide::Top {
            w.velocity = Vec3::new(5.0, 0.0, 0.0);
        }
    }
    let settings = EngineSettings {
        reorder_every: if reorder { 2 } else { 0 },
        ..EngineSettings::default()
    };
    let mut sim = Simulation::new(
        grains,
        domain,
        HertzMindlin::paper(),
        HertzWall::paper(),
        finder,
        settings,
    )
    .unwrap();
    if reorder {
        sim.set_spatial_order(Some(Box::new(MortonOrder)));
    }
    sim.run(1000).unwrap();
    let touching = sim.contacts().pairs.len();
    assert!(
        touching > 50,
        "the system has contacts: {touching} of {} grains",
        sim.grains().len()
    );
    assert!(!sim.contacts().walls.is_empty(), "and wall contacts");
    if reorder {
        assert!(sim.counters().reorders > 0, "re-ordering happened");
    }
    sim.grains().clone()
}

#[test]
fn schemes_and_reordering_give_the_same_trajectory() {
    let prepared = prepared_small();
    let reference = run(&prepared, AllPairs, false);
    let cases = [
        (
            "hierarchical",
            run(&prepared, HierarchicalGrid::new(), false),
        ),
        (
            "hierarchical + Morton",
            run(&prepared, HierarchicalGrid::new(), true),
        ),
        ("cell list", run(&prepared, CellList::new(), false)),
        ("cell list + Morton", run(&prepared, CellList::new(), true)),
    ];
    for (name, grains) in cases {
        let d = max_state_deviation(&reference, &grains);
        eprintln!("{name}: largest deviation from the all-pairs run {d:e}");
        assert!(d <= 1e-11, "{name}: deviation {d:e} from the all-pairs run");
    }
}
