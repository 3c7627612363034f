//! Invariants of the engine with the paper's laws, as property tests on random dense
//! clusters of the paper's grain types: momentum, angular momentum, the Coulomb cap,
//! history across rebuilds, determinism across thread counts.

mod common;

use common::*;
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{Domain, Simulation, Vec3};
use dem_neighbor::CellList;

/// The paper's laws on a cell list.
type CellSim = Simulation<HertzMindlin, HertzWall, CellList>;
use proptest::prelude::*;

fn open_box() -> Domain {
    Domain::open(
        Vec3::new(-200.0, -200.0, -200.0),
        Vec3::new(200.0, 200.0, 200.0),
    )
}

/// The paper's laws on a cell list in the open box, without damping, skin 0.4.
fn cell_list_sim(grains: dem_core::Grains) -> CellSim {
    Simulation::new(
        grains,
        open_box(),
        HertzMindlin::paper(),
        HertzWall::paper(),
        CellList::new(),
        // small force blocks, so that a few thousand grains make several blocks
        dem_core::EngineSettings {
            force_block_grains: 1024,
            ..undamped_settings(0.4)
        },
    )
    .unwrap()
}

/// Sum of |m v| over grains: the scale momentum errors are measured against.
fn momentum_scale(sim: &PaperSim) -> f64 {
    let g = sim.grains();
    g.mass
        .iter()
        .zip(&g.velocity)
        .map(|(m, v)| m * v.norm())
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]

    /// Linear momentum is conserved to 1e-12 relative over 500 steps (no walls, no
    /// global damping), in an open box and in a fully periodic one. The tolerance is
    /// round-off: each step the gathered forces cancel only to ~1e-16 of their size.
    #[test]
    fn linear_momentum_is_conserved(seed in 0u64..1_000_000, n in 8usize..40, periodic in any::<bool>()) {
        let grains = dense_cluster(seed, n, 6, 0.01, 0.5, 2.0, Vec3::new(30.0, 30.0, 30.0));
        let domain = if periodic {
            Domain::fully_periodic(Vec3::zeros(), Vec3::new(60.0, 60.0, 60.0))
        } else {
            open_box()
        };
        let mut sim = paper_sim(grains, domain, undamped_settings(0.4));
        let p0 = sim.grains().linear_momentum();
        let scale = momentum_scale(&sim);
        sim.run(500).unwrap();
        let p1 = sim.grains().linear_momentum();
        prop_assert!((p1 - p0).norm() <= 1e-12 * scale, "dp = {:e}, scale {scale}", (p1 - p0).norm());
    }

    /// Angular momentum, orbital plus spin, about a fixed point is conserved to 1e-10
    /// relative in an open box: pair torques act at one contact point for both grains.
    #[test]
    fn angular_momentum_is_conserved(seed in 0u64..1_000_000, n in 8usize..40) {
        let grains = dense_cluster(seed, n, 6, 0.01, 0.5, 2.0, Vec3::new(3.0, -2.0, 1.0));
        let mut sim = paper_sim(grains, open_box(), undamped_settings(0.4));
        let origin = Vec3::zeros();
        let l0 = sim.grains().angular_momentum(&origin);
        let g = sim.grains();
        let scale: f64 = (0..g.len()).map(|i| {
            (g.position[i] - origin).cross(&(g.velocity[i] * g.mass[i])).norm()
                + g.spin[i].norm() / g.inverse_inertia[i]
        }).sum();
        sim.run(500).unwrap();
        let l1 = sim.grains().angular_momentum(&origin);
        prop_assert!((l1 - l0).norm() <= 1e-10 * scale, "dL = {:e}, scale {scale}", (l1 - l0).norm());
    }

    /// After every step every contact has |F_t| ≤ μ|F_n| (to 1e-12 relative, round-off
    /// of the rescale), and contacts that slid sit on the limit to 1e-12.
    #[test]
    fn coulomb_cap_holds(seed in 0u64..1_000_000, n in 8usize..40) {
        let grains = dense_cluster(seed, n, 6, 0.01, 1.0, 5.0, Vec3::new(0.0, 0.0, 0.0));
        let mut sim = paper_sim(grains, open_box(), undamped_settings(0.4));
        let mu = sim.pair_law().friction;
        let mut sliding_seen = 0;
        for _ in 0..300 {
            sim.step().unwrap();
            for f in sim.pair_forces() {
                let limit = mu * f.normal.norm();
                let ft = f.tangential.norm();
                prop_assert!(ft <= limit * (1.0 + 1e-12), "|F_t| {ft} > mu|F_n| {limit}");
                if f.sliding {
                    sliding_seen += 1;
                    prop_assert!((ft - limit).abs() <= 1e-12 * limit, "sliding |F_t| {ft} vs {limit}");
                }
            }
        }
        prop_assert!(sliding_seen > 0 || n < 10, "no sliding contact seen: the test exercised nothing");
    }

    /// Histories survive neighbor rebuilds: the trajectory does not depend on how often
    /// the list is rebuilt (a tiny skin rebuilds almost every step, a large one rarely,
    /// and a forced rebuild every step), to 1e-12. The all-pairs finder keeps the
    /// relative order of touching pairs, so the results should in fact be identical.
    #[test]
    fn trajectory_independent_of_rebuilds(seed in 0u64..1_000_000, n in 8usize..30) {
        let grains = dense_cluster(seed, n, 6, 0.01, 0.5, 2.0, Vec3::zeros());
        let mut rare = paper_sim(grains.clone(), open_box(), undamped_settings(3.0));
        let mut often = paper_sim(grains.clone(), open_box(), undamped_settings(0.001));
        let mut always = paper_sim(grains, open_box(), undamped_settings(0.4));
        for _ in 0..500 {
            rare.step().unwrap();
            often.step().unwrap();
            always.request_rebuild();
            always.step().unwrap();
        }
        prop_assert!(often.counters().rebuilds > 5 * rare.counters().rebuilds.max(1));
        let d1 = max_state_deviation(rare.grains(), often.grains());
        let d2 = max_state_deviation(rare.grains(), always.grains());
        prop_assert!(d1 <= 1e-12 && d2 <= 1e-12, "deviations {d1:e} {d2:e}");
        prop_assert_eq!(rare.pair_histories().len(), often.pair_histories().len());
    }

    /// Re-ordering the grains mid-run carries ids and histories: the trajectory matches
    /// the one without re-ordering (matched by id) to 1e-12 (sums run in another order).
    #[test]
    fn reordering_carries_histories(seed in 0u64..1_000_000, n in 8usize..30) {
        let grains = dense_cluster(seed, n, 6, 0.01, 0.5, 2.0, Vec3::zeros());
        let mut plain = paper_sim(grains.clone(), open_box(), undamped_settings(0.4));
        let mut shuffled = paper_sim(grains, open_box(), undamped_settings(0.4));
        plain.run(200).unwrap();
        shuffled.run(200).unwrap();
        let histories_before = shuffled.pair_histories();
        let mut order: Vec<usize> = (0..n.min(shuffled.grains().len())).rev().collect();
        let shift = seed as usize % order.len().max(1);
        order.rotate_left(shift);
        shuffled.reorder(&order).unwrap();
        prop_assert_eq!(shuffled.pair_histories(), histories_before);
        plain.run(300).unwrap();
        shuffled.run(300).unwrap();
        let d = max_state_deviation(plain.grains(), shuffled.grains());
        prop_assert!(d <= 1e-12, "deviation {d:e}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, .. ProptestConfig::default() })]

    /// The inner list is invisible: with any inner skin the trajectory, every contact
    /// history and every force are bitwise those of evaluating every candidate each
    /// step (inner skin 0), on clusters in several force blocks with fast grains,
    /// through an affine deformation midway. The inner list must also have been used:
    /// noted again on fewer steps than were run.
    #[test]
    fn inner_list_changes_nothing(
        seed in 0u64..1_000_000,
        n in 300usize..1200,
        inner in 0.02f64..0.39,
        speed in 1.0f64..100.0,
    ) {
        let grains = dense_cluster(seed, n, 6, 0.01, speed, 2.0, Vec3::zeros());
        let build = |inner_skin: f64| {
            let mut sim = cell_list_sim(grains.clone());
            sim.set_settings(dem_core::EngineSettings {
                force_block_grains: 256,
                inner_skin,
                ..*sim.settings()
            })
            .unwrap();
            sim
        };
        let mut every = build(0.0);
        let mut screened = build(inner);
        for step in 0..400 {
            if step == 200 {
                let scale = Vec3::new(1.0 + 1e-3, 1.0 - 2e-3, 1.0);
                every.deform(scale).unwrap();
                screened.deform(scale).unwrap();
            }
            every.step().unwrap();
            screened.step().unwrap();
        }
        prop_assert!(every.grains() == screened.grains(), "states differ");
        prop_assert!(every.pair_histories() == screened.pair_histories(), "histories differ");
        prop_assert!(every.pair_forces() == screened.pair_forces(), "pair forces differ");
        prop_assert_eq!(every.counters().inner_lists, 0);
        let noted = screened.counters().inner_lists;
        prop_assert!(noted >= every.counters().rebuilds, "{noted} notes");
        prop_assert!(noted < 400, "noted on every step: the list was never used");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10, .. ProptestConfig::default() })]

    /// The neighbor list is rebuilt exactly at the steps where some grain has moved
    /// more than half the skin from where it was at the last rebuild (minimum image in
    /// a periodic box), measured here from the positions after each step: the engine
    /// measures displacements only once a bound on them (the fastest grain's drifts)
    /// could reach the limit, and must still decide as if it always measured. Fast
    /// clusters that collide (speeds change sharply from step to step) in a box small
    /// enough that grains cross its faces.
    #[test]
    fn rebuilds_exactly_when_a_grain_moved_half_the_skin(
        seed in 0u64..1_000_000,
        n in 20usize..200,
        skin in 0.02f64..0.4,
        speed in 30.0f64..200.0,
    ) {
        let grains = dense_cluster(seed, n, 6, 0.01, speed, 2.0, Vec3::new(1.0, 1.0, 1.0));
        let domain = Domain::fully_periodic(Vec3::zeros(), Vec3::new(60.0, 60.0, 60.0));
        let mut sim = paper_sim(grains, domain, undamped_settings(skin));
        sim.setup().unwrap();
        let mut reference = sim.grains().position.clone();
        let mut rebuilds = sim.counters().rebuilds;
        let mut seen = 0;
        for step in 0..1000 {
            sim.step().unwrap();
            let moved = sim
                .grains()
                .position
                .iter()
                .zip(&reference)
                .map(|(x, r)| sim.domain().minimum_image(*x - *r).norm())
                .fold(0.0, f64::max);
            let rebuilt = sim.counters().rebuilds > rebuilds;
            prop_assert_eq!(
                rebuilt,
                moved > 0.5 * skin,
                "step {}: moved {} of half skin {}",
                step,
                moved,
                0.5 * skin
            );
            if rebuilt {
                seen += 1;
                reference = sim.grains().position.clone();
                rebuilds = sim.counters().rebuilds;
            }
        }
        prop_assert!(seen > 0, "no rebuild: the test exercised nothing");
    }
}

/// On the small prepared shear cell (periodic along x and y, walls, the top one moving
/// at the paper's rate: grains wrap across the periodic faces and slide along walls),
/// the default inner list gives bitwise the states and histories of evaluating every
/// candidate, over 3000 steps of several neighbor rebuilds, and is noted again only
/// every few steps.
#[test]
fn inner_list_is_exact_in_the_shear_cell() {
    use dem_core::WallSide;
    let (grains, domain) = prepared_small();
    let speed = 2.4e-3 * 17e6_f64.sqrt() * domain.lengths().z;
    let build = |inner_skin: f64| {
        let mut sim = paper_sim(
            grains.clone(),
            domain.clone(),
            dem_core::EngineSettings {
                inner_skin,
                ..Default::default()
            },
        );
        sim.set_wall_velocity(WallSide::Top, Vec3::new(speed, 0.0, 0.0));
        sim
    };
    let mut every = build(0.0);
    let mut screened = build(dem_core::EngineSettings::default().inner_skin);
    every.run(3000).unwrap();
    screened.run(3000).unwrap();
    assert!(every.grains() == screened.grains(), "states differ");
    assert!(every.pair_histories() == screened.pair_histories());
    assert!(every.wall_histories() == screened.wall_histories());
    let (rebuilds, noted) = (
        screened.counters().rebuilds,
        screened.counters().inner_lists,
    );
    assert!(
        rebuilds >= 3,
        "{rebuilds} rebuilds: the test exercised little"
    );
    assert!(
        noted > rebuilds && noted < 3000 / 3,
        "{noted} notes, {rebuilds} rebuilds"
    );
}

/// A contact's history is erased when it breaks: two grains touch, slide past each
/// other and separate while still neighbor candidates; no history remains.
#[test]
fn history_erased_when_contact_breaks() {
    use dem_core::{Grain, Grains};
    let mut a = Grain::at_rest(1, 4, 1.106, 4.12, Vec3::new(0.0, 0.0, 0.0));
    let mut b = Grain::at_rest(2, 4, 1.106, 4.12, Vec3::new(2.21, 0.0, 0.0));
    a.velocity = Vec3::new(0.0, 0.5, 0.0);
    b.velocity = Vec3::new(0.05, -0.5, 0.0);
    let mut sim = paper_sim(
        Grains::from_grains(&[a, b]),
        open_box(),
        undamped_settings(5.0),
    );
    sim.run(20).unwrap();
    assert_eq!(
        sim.pair_histories().len(),
        1,
        "touching pair carries a history"
    );
    sim.run(20_000).unwrap();
    assert_eq!(sim.pair_list().len(), 1, "still a candidate");
    assert!(
        sim.pair_histories().is_empty(),
        "history erased after separation"
    );
}

/// A pair across force blocks (two grains: one block each) that collides head-on and
/// separates exerts no force once apart, with the inner list off and on: its slot,
/// which the gather adds to both grains, is written zero when the pair is evaluated
/// apart, and left zero while the inner list passes over it. Once apart the grains
/// drift at constant velocity (no damping, no walls): exact equality, since a stale
/// force would change the velocity at the first step after separation.
#[test]
fn boundary_pair_apart_exerts_no_force() {
    use dem_core::{Grain, Grains};
    for inner_skin in [0.0, 0.1] {
        let mut a = Grain::at_rest(1, 4, 1.106, 4.12, Vec3::new(0.0, 0.0, 0.0));
        let mut b = Grain::at_rest(2, 4, 1.106, 4.12, Vec3::new(2.3, 0.0, 0.0));
        a.velocity = Vec3::new(0.5, 0.0, 0.0);
        b.velocity = Vec3::new(-0.5, 0.0, 0.0);
        let mut sim = paper_sim(
            Grains::from_grains(&[a, b]),
            open_box(),
            dem_core::EngineSettings {
                inner_skin,
                ..undamped_settings(5.0)
            },
        );
        sim.setup().unwrap();
        assert_eq!(sim.boundary_pairs(), 1, "the pair must cross force blocks");
        let mut touched = false;
        let mut apart_steps = 0;
        for _ in 0..40_000 {
            let before = sim.grains().velocity.clone();
            sim.step().unwrap();
            let g = sim.grains();
            let gap = (g.position[1] - g.position[0]).norm() - g.radius[0] - g.radius[1];
            if gap < 0.0 {
                touched = true;
            } else if touched {
                apart_steps += 1;
                assert_eq!(
                    g.force[0],
                    Vec3::zeros(),
                    "inner skin {inner_skin}: force on a"
                );
                assert_eq!(
                    g.force[1],
                    Vec3::zeros(),
                    "inner skin {inner_skin}: force on b"
                );
                if apart_steps > 1 {
                    assert_eq!(
                        g.velocity, before,
                        "inner skin {inner_skin}: velocity changed"
                    );
                }
            }
        }
        assert!(touched, "inner skin {inner_skin}: the grains never touched");
        assert!(
            apart_steps > 100,
            "inner skin {inner_skin}: {apart_steps} steps apart"
        );
        assert_eq!(sim.counters().rebuilds, 1, "the pair must stay a candidate");
    }
}

/// 1, 2 and 3 threads give bitwise identical states after 500 steps, on a system large
/// enough (about 4500 grains: four force blocks of 1125, with cross-block pairs; the
/// step's team uses up to three members for it) that the work really splits.
#[test]
fn thread_count_does_not_change_results() {
    let grains = dense_cluster(7, 4500, 6, 0.01, 0.5, 2.0, Vec3::zeros());
    assert!(grains.len() > 4200, "{} grains", grains.len());
    let run = |threads: usize| {
        on_threads(threads, || {
            let mut sim = cell_list_sim(grains.clone());
            sim.run(500).unwrap();
            (sim.grains().clone(), sim.pair_histories())
        })
    };
    let one = run(1);
    let two = run(2);
    assert!(one.0 == two.0, "states differ between 1 and 2 threads");
    assert!(one.1 == two.1, "histories differ between 1 and 2 threads");
    // three members: three parts of the items, none of them a half
    let three = run(3);
    assert!(one.0 == three.0, "states differ between 1 and 3 threads");
    assert!(one.1 == three.1, "histories differ between 1 and 3 threads");
}

/// On a system of several force blocks (about 3000 grains in an unordered cluster, so
/// most pairs join grains of different blocks), every grain's force and torque equal a
/// plain serial sum of the law over the candidate pairs: the interior pairs summed by
/// their block's task and the boundary pairs gathered per grain each count once, with
/// both signs and both torques. Tolerance 1e-12 of the sum of the magnitudes that
/// meet at the grain: the two sums differ only in their order (round-off).
#[test]
fn block_sums_equal_a_serial_sum_over_pairs() {
    use dem_core::{PairGeometry, PairLaw, StepInfo};
    let grains = dense_cluster(11, 3000, 6, 0.01, 0.5, 2.0, Vec3::zeros());
    assert!(grains.len() > 2500, "{} grains", grains.len());
    let mut sim = cell_list_sim(grains);
    sim.setup().unwrap();
    let g = sim.grains();
    let n = g.len();
    let law = HertzMindlin::paper();
    let info = StepInfo {
        dt: sim.settings().time_step,
        advance_history: false,
    };
    let mut force = vec![Vec3::zeros(); n];
    let mut torque = vec![Vec3::zeros(); n];
    let mut scale_f = vec![0.0; n];
    let mut scale_t = vec![0.0; n];
    let mut touching = 0;
    let mut cross_block = 0;
    for p in &sim.pair_list().pairs {
        let (i, j) = (p[0] as usize, p[1] as usize);
        let d = g.position[i] - g.position[j];
        let r = d.norm();
        let sum = g.radius[i] + g.radius[j];
        if r >= sum {
            continue;
        }
        touching += 1;
        cross_block += usize::from(i / sim.force_block() != j / sim.force_block());
        let geometry = PairGeometry {
            normal: d * (1.0 / r),
            distance: r,
            overlap: sum - r,
            radius_i: g.radius[i],
            radius_j: g.radius[j],
            mass_i: g.mass[i],
            mass_j: g.mass[j],
            relative_velocity: g.velocity[i] - g.velocity[j],
            spin_i: g.spin[i],
            spin_j: g.spin[j],
        };
        let mut history = Default::default();
        let pf = law.force(&geometry, &mut history, &info);
        let f = pf.normal + pf.tangential;
        force[i] += f;
        force[j] -= f;
        torque[i] += pf.torque_i;
        torque[j] += pf.torque_j;
        for k in [i, j] {
            scale_f[k] += f.norm();
        }
        scale_t[i] += pf.torque_i.norm();
        scale_t[j] += pf.torque_j.norm();
    }
    assert!(touching > n / 2, "{touching} contacts");
    assert!(
        cross_block > touching / 4,
        "{cross_block} of {touching} cross blocks"
    );
    for i in 0..n {
        let df = (g.force[i] - force[i]).norm();
        let dt = (g.torque[i] - torque[i]).norm();
        assert!(df <= 1e-12 * scale_f[i], "grain {i}: force off by {df:e}");
        assert!(dt <= 1e-12 * scale_t[i], "grain {i}: torque off by {dt:e}");
    }
}

/// A rebuild or a re-ordering between steps (the run loop does both at its sync
/// steps, before sampling) keeps the contacts of the last evaluation: the same pairs by
/// id, with forces equal to 1e-9 of the largest (they are evaluated again on the new
/// lists with the half-step velocities taken back from the kicked ones: round-off,
/// amplified by the Coulomb cap's division for sliding contacts). Before the fix the
/// new lists' forces read as zero.
#[test]
fn contacts_survive_rebuilds_and_reorderings_between_steps() {
    use dem_core::SpatialOrder;
    use dem_neighbor::MortonOrder;
    let grains = dense_cluster(5, 1500, 6, 0.01, 0.5, 2.0, Vec3::zeros());
    let mut sim = cell_list_sim(grains);
    sim.run(300).unwrap();
    let keyed = |sim: &CellSim| {
        let ids = &sim.grains().id;
        let mut v: Vec<((u64, u64), Vec3)> = sim
            .contacts()
            .pairs
            .iter()
            .map(|c| ((ids[c.i as usize], ids[c.j as usize]), c.force()))
            .collect();
        v.sort_by_key(|a| a.0);
        v
    };
    let before = keyed(&sim);
    assert!(before.len() > 500, "{} contacts", before.len());
    let scale = before.iter().map(|c| c.1.norm()).fold(0.0, f64::max);
    let state = sim.grains().clone();
    let order = MortonOrder.order(&sim.grains().position, sim.domain());
    sim.reorder(&order).unwrap();
    let after_reorder = keyed(&sim);
    sim.rebuild().unwrap();
    let after_rebuild = keyed(&sim);
    for after in [&after_reorder, &after_rebuild] {
        assert_eq!(after.len(), before.len());
        for (a, b) in before.iter().zip(after.iter()) {
            assert_eq!(a.0, b.0);
            assert!(
                (a.1 - b.1).norm() <= 1e-9 * scale,
                "pair {:?}: {:?} vs {:?}",
                a.0,
                a.1,
                b.1
            );
        }
    }
    // the state itself is untouched (the grains only re-ordered)
    let mut by_id: Vec<usize> = (0..state.len()).collect();
    by_id.sort_by_key(|&k| sim.grains().id[k]);
    for (k, &m) in by_id.iter().enumerate() {
        assert_eq!(sim.grains().velocity[m], state.velocity[k]);
        assert_eq!(sim.grains().force[m], state.force[k]);
    }
}

/// Without kept pair forces the trajectory is the same bit for bit, and the contacts,
/// evaluated again from the state when asked, equal the kept ones to 1e-9 of the
/// largest force (round-off of the half-step velocities taken back from the kicked
/// ones, amplified by the Coulomb cap's division for sliding contacts), after steps,
/// a re-ordering and a rebuild.
#[test]
fn contacts_without_kept_forces_equal_the_kept_ones() {
    use dem_core::SpatialOrder;
    use dem_neighbor::MortonOrder;
    let grains = dense_cluster(9, 2500, 6, 0.01, 0.5, 2.0, Vec3::zeros());
    let build = || cell_list_sim(grains.clone());
    let mut kept = build();
    let mut lean = build();
    lean.set_keep_pair_forces(false);
    let compare = |a: &CellSim, b: &CellSim| {
        assert!(a.grains() == b.grains(), "trajectories differ");
        let (ca, cb) = (a.contacts(), b.contacts());
        assert_eq!(ca.pairs.len(), cb.pairs.len());
        assert!(ca.pairs.len() > 1000, "{} contacts", ca.pairs.len());
        let scale = ca
            .pairs
            .iter()
            .map(|c| c.force().norm())
            .fold(0.0, f64::max);
        for (x, y) in ca.pairs.iter().zip(&cb.pairs) {
            assert_eq!((x.i, x.j), (y.i, y.j));
            for (u, v) in [
                (x.normal_force, y.normal_force),
                (x.tangential_force, y.tangential_force),
            ] {
                assert!((u - v).norm() <= 1e-9 * scale, "{u:?} vs {v:?}");
            }
        }
    };
    for _ in 0..3 {
        kept.run(100).unwrap();
        lean.run(100).unwrap();
        compare(&kept, &lean);
    }
    let order = MortonOrder.order(&kept.grains().position, kept.domain());
    kept.reorder(&order).unwrap();
    lean.reorder(&order).unwrap();
    compare(&kept, &lean);
    kept.rebuild().unwrap();
    lean.rebuild().unwrap();
    compare(&kept, &lean);
    assert!(lean.heap_bytes() < kept.heap_bytes());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10, .. ProptestConfig::default() })]

    /// `run(n)` fuses each step's gather with the next step's first half kick and drift;
    /// runs of random lengths give bitwise the states, histories and forces of as many
    /// single steps, on fast colliding clusters in a small periodic box (grains cross its
    /// faces, the list is rebuilt, the skin check measures displacements on some steps
    /// and not others).
    #[test]
    fn runs_are_bitwise_single_steps(
        seed in 0u64..1_000_000,
        n in 20usize..300,
        skin in 0.02f64..0.4,
        speed in 1.0f64..200.0,
        lengths in proptest::collection::vec(1u64..60, 1..12),
    ) {
        let grains = dense_cluster(seed, n, 6, 0.01, speed, 2.0, Vec3::new(1.0, 1.0, 1.0));
        let domain = Domain::fully_periodic(Vec3::zeros(), Vec3::new(60.0, 60.0, 60.0));
        let mut stepped = paper_sim(grains.clone(), domain.clone(), undamped_settings(skin));
        let mut run = paper_sim(grains, domain, undamped_settings(skin));
        for &k in &lengths {
            run.run(k).unwrap();
            for _ in 0..k {
                stepped.step().unwrap();
            }
            prop_assert!(run.grains() == stepped.grains(), "states differ");
            prop_assert_eq!(run.step_count(), stepped.step_count());
        }
        prop_assert!(run.pair_histories() == stepped.pair_histories(), "histories differ");
        prop_assert!(run.pair_forces() == stepped.pair_forces(), "pair forces differ");
        prop_assert_eq!(run.counters().rebuilds, stepped.counters().rebuilds);
    }
}

/// On the small prepared shear cell (walls, the top one moving), `run` gives bitwise
/// the states and histories of single steps over 1000 steps with rebuilds.
#[test]
fn runs_are_bitwise_single_steps_in_the_shear_cell() {
    use dem_core::WallSide;
    let (grains, domain) = prepared_small();
    let speed = 2.4e-3 * 17e6_f64.sqrt() * domain.lengths().z;
    let build = || {
        let mut sim = paper_sim(grains.clone(), domain.clone(), Default::default());
        sim.set_wall_velocity(WallSide::Top, Vec3::new(speed, 0.0, 0.0));
        sim
    };
    let (mut run, mut stepped) = (build(), build());
    run.run(1000).unwrap();
    for _ in 0..1000 {
        stepped.step().unwrap();
    }
    assert!(run.grains() == stepped.grains(), "states differ");
    assert!(run.pair_histories() == stepped.pair_histories());
    assert!(run.wall_histories() == stepped.wall_histories());
    assert!(
        run.counters().rebuilds > 0,
        "no rebuild: the test exercised little"
    );
}
