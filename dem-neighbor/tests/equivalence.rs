//! Every finder returns exactly the brute-force set of candidate pairs, each once.

use dem_core::{Domain, NeighborFinder, PairList, Vec3};
use dem_neighbor::{
    BruteForce, CellList, CrossLevelSearch, HierarchicalGrid, LevelSpec, TwoPhaseFinder,
};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// A random polydisperse configuration.
#[derive(Debug, Clone)]
struct Config {
    positions: Vec<Vec3>,
    radii: Vec<f64>,
    domain: Domain,
    skin: f64,
}

/// Box kinds: 0 shear cell (periodic x/y, walls in z), 1 open box (grains may be
/// outside it), 2 fully periodic.
fn make_config(
    seed: u64,
    n: usize,
    size_ratio: f64,
    kind: u8,
    box_scale: f64,
    skin: f64,
) -> Config {
    let mut rng = Pcg64::seed_from_u64(seed);
    let r_min = 0.5;
    let r_big = r_min * size_ratio;
    // a few grains at the largest size, the rest log-uniform or from a few types
    let discrete = rng.random_bool(0.5);
    let types: Vec<f64> = (0..rng.random_range(1..6))
        .map(|_| r_min * size_ratio.powf(rng.random::<f64>()))
        .collect();
    let mut radii = Vec::with_capacity(n);
    for k in 0..n {
        let r = if k < 1 + n / 500 {
            r_big
        } else if discrete {
            types[rng.random_range(0..types.len())]
        } else {
            r_min * size_ratio.powf(rng.random::<f64>().powi(3))
        };
        radii.push(r);
    }
    // side from the solid volume (roughly φ ≈ 0.3 / box_scale³), at least a bit more
    // than the big grain; in short periodic boxes many pairs see several images
    let solid: f64 = radii.iter().map(|r| 4.19 * r * r * r).sum();
    let side = ((solid / 0.3).cbrt() * box_scale).max(1.2 * r_big);
    let lengths = Vec3::new(
        side,
        side * rng.random_range(0.6..1.4),
        side * rng.random_range(0.6..1.4),
    );
    let domain = match kind {
        0 => Domain::shear_cell(lengths.x, lengths.y, lengths.z, Vec3::new(1.0, 0.0, 0.0)),
        1 => Domain::open(
            Vec3::new(-1.0, 2.0, 0.0),
            Vec3::new(-1.0, 2.0, 0.0) + lengths,
        ),
        _ => Domain::fully_periodic(
            Vec3::new(-3.0, 0.0, 5.0),
            Vec3::new(-3.0, 0.0, 5.0) + lengths,
        ),
    };
    let mut positions = Vec::with_capacity(n);
    for _ in 0..n {
        let mut p = Vec3::zeros();
        for k in 0..3 {
            let u: f64 = rng.random();
            p[k] = domain.lo[k] + u * lengths[k];
            if kind == 1 && rng.random_bool(0.05) {
                // escaped from the open box
                p[k] += rng.random_range(-2.0..2.0) * lengths[k];
            }
            if domain.periodic[k] && rng.random_bool(0.01) {
                // exactly on the lower bound, or just below the upper one
                p[k] = if rng.random_bool(0.5) {
                    domain.lo[k]
                } else {
                    domain.hi[k] - 1e-12
                };
            }
        }
        positions.push(p);
    }
    // a few grains exactly at the same place or touching exactly
    if n > 4 {
        positions[n - 1] = positions[n - 2];
        positions[n - 3] =
            positions[n - 4] + Vec3::new(radii[n - 3] + radii[n - 4] + skin, 0.0, 0.0);
        domain.wrap(&mut positions[n - 3]);
    }
    Config {
        positions,
        radii,
        domain,
        skin,
    }
}

fn run(finder: &mut dyn NeighborFinder, c: &Config) -> PairList {
    let mut pairs = PairList::new();
    finder
        .rebuild(&c.positions, &c.radii, &c.domain, c.skin, &mut pairs)
        .expect("rebuild");
    pairs
}

fn assert_same_as_oracle(c: &Config) {
    let oracle = run(&mut BruteForce::new(), c).canonical();
    let mut finders: Vec<Box<dyn NeighborFinder>> = vec![
        Box::new(CellList::new()),
        Box::new(HierarchicalGrid::new()),
        Box::new(HierarchicalGrid::new().with_cross_level_search(CrossLevelSearch::FromSmaller)),
        Box::new(HierarchicalGrid::new().with_max_levels(1)),
        Box::new(
            HierarchicalGrid::new()
                .with_cell_factor(0.37)
                .expect("factor"),
        ),
        Box::new(
            HierarchicalGrid::with_levels(vec![
                LevelSpec {
                    upper_radius: 0.7,
                    cell_size: Some(0.3),
                },
                LevelSpec {
                    upper_radius: 2.0,
                    cell_size: None,
                },
                LevelSpec {
                    upper_radius: 9.0,
                    cell_size: Some(50.0),
                },
                LevelSpec {
                    upper_radius: 10.0,
                    cell_size: None,
                },
            ])
            .expect("levels"),
        ),
    ];
    for f in finders.iter_mut() {
        let pairs = run(f.as_mut(), c);
        for &[i, j] in &pairs.pairs {
            assert_ne!(i, j, "{}: self pair", f.name());
        }
        let canonical = pairs.canonical();
        let mut dedup = canonical.clone();
        dedup.dedup();
        assert_eq!(
            dedup.len(),
            canonical.len(),
            "{}: a pair appears twice",
            f.name()
        );
        assert_eq!(canonical.len(), pairs.len());
        assert!(
            canonical == oracle,
            "{}: {} pairs, oracle {}",
            f.name(),
            canonical.len(),
            oracle.len()
        );
        // a second rebuild into reused buffers gives the same list
        let again = run(f.as_mut(), c);
        assert_eq!(again, pairs, "{}: not deterministic", f.name());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn every_scheme_matches_brute_force(
        seed in any::<u64>(),
        n in 1usize..700,
        size_ratio in 1.0f64..50.0,
        kind in 0u8..3,
        box_scale in 0.6f64..2.5,
        skin in prop_oneof![Just(0.0), 0.0f64..1.0],
    ) {
        assert_same_as_oracle(&make_config(seed, n, size_ratio, kind, box_scale, skin));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    #[test]
    fn every_scheme_matches_brute_force_at_a_few_thousand(
        seed in any::<u64>(),
        n in 1500usize..3500,
        size_ratio in prop_oneof![Just(1.0), Just(21.39), 1.0f64..50.0],
        kind in 0u8..3,
    ) {
        assert_same_as_oracle(&make_config(seed, n, size_ratio, kind, 1.0, 0.4));
    }
}

#[test]
fn monodisperse_and_tiny_systems() {
    for n in [0, 1, 2, 3, 10] {
        for kind in 0..3 {
            assert_same_as_oracle(&make_config(n as u64, n, 1.0, kind, 1.0, 0.4));
        }
    }
}

#[test]
fn a_finder_can_fail_the_oracle() {
    // the comparison is able to fail: drop one pair and it must differ
    let c = make_config(7, 400, 10.0, 0, 1.0, 0.4);
    let oracle = run(&mut BruteForce::new(), &c).canonical();
    let mut pairs = run(&mut HierarchicalGrid::new(), &c);
    assert!(!pairs.is_empty());
    pairs.pairs.pop();
    assert_ne!(pairs.canonical(), oracle);
}

#[test]
fn bin_then_query_equals_rebuild_and_buffers_are_reused() {
    let a = make_config(1, 2000, 21.39, 0, 1.0, 0.4);
    let b = make_config(2, 1500, 5.0, 1, 1.0, 0.4);
    let mut grid = HierarchicalGrid::new();
    let first_b = run(&mut grid, &b);
    let _ = run(&mut grid, &a);
    let second_b = run(&mut grid, &b);
    assert_eq!(first_b, second_b);
    let mut pairs = PairList::new();
    grid.bin(&a.positions, &a.radii, &a.domain, a.skin)
        .expect("bin");
    grid.query(&mut pairs).expect("query");
    assert_eq!(pairs, run(&mut HierarchicalGrid::new(), &a));
    assert!(
        CellList::new().query(&mut pairs).is_err(),
        "query before bin is an error"
    );
}

#[test]
fn same_pair_list_for_one_and_two_threads() {
    let c = make_config(11, 3000, 21.39, 0, 1.0, 0.4);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("pool");
    let finders: [fn() -> Box<dyn NeighborFinder>; 2] = [
        || Box::new(CellList::new()),
        || Box::new(HierarchicalGrid::new()),
    ];
    for make in finders {
        let p1 = one.install(|| run(make().as_mut(), &c));
        let p2 = two.install(|| run(make().as_mut(), &c));
        assert!(p1.len() > 1000);
        assert_eq!(p1, p2);
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let c = make_config(3, 50, 3.0, 0, 1.0, 0.4);
    let mut pos = c.positions.clone();
    pos[7].y = f64::NAN;
    let mut pairs = PairList::new();
    for f in [
        &mut CellList::new() as &mut dyn NeighborFinder,
        &mut HierarchicalGrid::new(),
        &mut BruteForce::new(),
    ] {
        assert!(matches!(
            f.rebuild(&pos, &c.radii, &c.domain, c.skin, &mut pairs),
            Err(dem_core::NeighborError::NonFinite { index: 7 })
        ));
        assert!(
            f.rebuild(&c.positions, &c.radii[1..], &c.domain, c.skin, &mut pairs)
                .is_err()
        );
        assert!(
            f.rebuild(&c.positions, &c.radii, &c.domain, -1.0, &mut pairs)
                .is_err()
        );
    }
}
