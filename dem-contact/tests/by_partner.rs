//! Summation by partner ([`Summation::ByPartner`]): a grain's force depends on nothing
//! but its contacts, so the trajectory is bitwise the same whatever the grains' storage
//! order, the force blocks, the rebuild steps, the inner list or the threads. This is
//! what a run split over ranks rests on (each rank holds another subset, in another
//! order), so every comparison here is exact.

mod common;

use common::*;
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{Domain, EngineSettings, Grains, ReorderSchedule, Simulation, Summation, Vec3};
use dem_neighbor::{CellList, MortonOrder};
use proptest::prelude::*;

type CellSim = Simulation<HertzMindlin, HertzWall, CellList>;

/// A periodic box around a cluster at the origin (pairs across its faces included).
fn cell() -> Domain {
    Domain::fully_periodic(Vec3::new(-20.0, -20.0, -20.0), Vec3::new(20.0, 20.0, 20.0))
}

/// The paper's laws summed by partner, with `settings` beside.
fn sim(grains: Grains, settings: EngineSettings) -> CellSim {
    let mut sim = Simulation::new(
        grains,
        cell(),
        HertzMindlin::paper(),
        HertzWall::paper(),
        CellList::new(),
        settings,
    )
    .expect("valid test system");
    sim.set_summation(Summation::ByPartner);
    sim
}

/// The state sorted by id, as bits (positions, velocities, spins): equal only when
/// every value is.
fn bits(g: &Grains) -> Vec<(u64, [u64; 9])> {
    let mut rows: Vec<(u64, [u64; 9])> = (0..g.len())
        .map(|i| {
            let (x, v, w) = (g.position[i], g.velocity[i], g.spin[i]);
            let b = [x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z].map(f64::to_bits);
            (g.id[i], b)
        })
        .collect();
    rows.sort_unstable_by_key(|r| r.0);
    rows
}

/// The grains stored in another order (`seed` picks a rotation of the reversed order).
fn shuffled(g: &Grains, seed: u64) -> Grains {
    let mut order: Vec<usize> = (0..g.len()).rev().collect();
    let shift = seed as usize % order.len().max(1);
    order.rotate_left(shift);
    let mut out = g.clone();
    out.permute(&order).expect("a permutation");
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]

    /// The same cluster stored in two orders, with other force blocks, another skin
    /// (other candidates), no inner list, re-ordered along a Morton curve at every
    /// rebuild and on two threads: bitwise the same state after 400 steps.
    #[test]
    fn trajectory_depends_on_nothing_but_the_contacts(seed in 0u64..1_000_000, n in 40usize..300) {
        let grains = dense_cluster(seed, n, 5, 0.01, 0.5, 2.0, Vec3::zeros());
        let base = EngineSettings { reorder_every: 0, ..EngineSettings::default() };
        let mut plain = sim(grains.clone(), base);
        plain.run(400).unwrap();
        let reference = bits(plain.grains());

        let mut other = sim(
            shuffled(&grains, seed),
            EngineSettings { force_block_grains: 7, skin: 0.15, inner_skin: 0.0, reorder_every: 1, ..base },
        );
        other.set_spatial_order(Some(Box::new(MortonOrder)));
        other.set_reorder_schedule(ReorderSchedule::AtRebuild);
        on_threads(2, || other.run(400)).unwrap();
        prop_assert!(other.pair_list().len() < plain.pair_list().len(), "the skins should make other candidate lists");
        prop_assert!(bits(other.grains()) == reference, "the states differ");

        // the same again with a rebuild forced at every step, one step at a time
        let mut always = sim(shuffled(&grains, seed + 1), base);
        for _ in 0..400 {
            always.request_rebuild();
            always.step().unwrap();
        }
        prop_assert!(bits(always.grains()) == reference, "the states differ with rebuilds at every step");
    }
}

/// A run split over one rank (the split path without MPI: ownership, the ghost rounds,
/// the rebuilds with migration, the gather) is the run summed by partner, bit for bit,
/// in a shear cell whose walls and periodic faces the cluster touches.
#[test]
fn a_run_split_over_one_rank_is_the_run_by_partner() {
    use dem_core::decomposition::{ProcessGrid, Solo};
    let domain = Domain::shear_cell(30.0, 30.0, 12.0, Vec3::new(0.5, 0.0, 0.0));
    let grains = dense_cluster(17, 200, 4, 0.01, 2.0, 2.0, Vec3::new(15.0, 15.0, 4.0));
    let mut kept = grains.clone();
    // only the grains inside the cell (the cluster may reach past its walls)
    let inside: Vec<usize> = (0..grains.len())
        .filter(|&i| {
            let z = grains.position[i].z;
            z > grains.radius[i] && z < 12.0 - grains.radius[i]
        })
        .collect();
    kept = {
        let mut g = Grains::new();
        for &i in &inside {
            g.push(kept.get(i));
        }
        g
    };
    // the lowest grains pressed onto the bottom wall, so that wall contacts and their
    // histories take part
    for i in 0..kept.len() {
        if kept.position[i].z < kept.radius[i] + 0.6 {
            kept.position[i].z = 0.995 * kept.radius[i];
        }
    }
    let settings = EngineSettings {
        skin: 0.01,
        ..EngineSettings::default()
    };
    let build = |g: Grains| {
        let mut s = Simulation::new(
            g,
            domain.clone(),
            HertzMindlin::paper(),
            HertzWall::paper(),
            CellList::new(),
            settings,
        )
        .unwrap();
        s.set_summation(Summation::ByPartner);
        s
    };
    let mut plain = build(kept.clone());
    let mut split = build(shuffled(&kept, 5));
    split
        .split_over(Box::new(Solo), ProcessGrid::new([1, 1, 1]).unwrap())
        .unwrap();
    assert!(split.is_split());
    plain.run(1).unwrap();
    split.run(1).unwrap();
    assert!(
        !split.wall_candidates().is_empty(),
        "the test should touch a wall"
    );
    plain.run(1999).unwrap();
    split.run(1999).unwrap();
    assert!(
        split.counters().rebuilds > 2,
        "the test should cross rebuilds"
    );
    let gathered = split.gather_grains().expect("rank 0 gathers");
    assert!(bits(&gathered) == bits(plain.grains()), "the states differ");
    assert_eq!(split.ghosts(), 0);
    // one refresh per step, and one before the first evaluation of forces
    assert_eq!(split.traffic().refreshes, 2001);
}

/// The test above can fail: summed by block, the same cluster in another order ends in
/// another state (by round-off), which is why a split run needs the order by partner.
#[test]
fn summed_by_block_the_storage_order_shows() {
    let grains = dense_cluster(11, 300, 5, 0.01, 0.5, 2.0, Vec3::zeros());
    let by_block = |g: Grains| {
        let mut s = Simulation::new(
            g,
            cell(),
            HertzMindlin::paper(),
            HertzWall::paper(),
            CellList::new(),
            EngineSettings {
                force_block_grains: 64,
                reorder_every: 0,
                ..EngineSettings::default()
            },
        )
        .unwrap();
        s.run(400).unwrap();
        bits(s.grains())
    };
    assert!(by_block(grains.clone()) != by_block(shuffled(&grains, 3)));
}

/// Summed by partner or by block, the same physics: the states agree to round-off
/// (1e-9 of the grain radius and of the largest speed and spin after 400 steps of a
/// dense cluster; the two orders of summation are the only difference).
#[test]
fn summed_by_partner_is_the_same_physics() {
    let grains = dense_cluster(5, 300, 5, 0.01, 0.5, 2.0, Vec3::zeros());
    let mut block = Simulation::new(
        grains.clone(),
        cell(),
        HertzMindlin::paper(),
        HertzWall::paper(),
        CellList::new(),
        EngineSettings::default(),
    )
    .unwrap();
    let mut partner = sim(grains, EngineSettings::default());
    block.run(400).unwrap();
    partner.run(400).unwrap();
    let d = max_state_deviation(block.grains(), partner.grains());
    assert!(d < 1e-9, "deviation {d:e}");
    assert!(d > 0.0, "the two orders should differ by round-off");
}
