//! Criterion benches: binning ("build"), query and whole rebuild, per grain, for the
//! paper's powder and a monodisperse type-4 powder at φ = 0.6, N = 13147 and 131420,
//! on Morton-ordered relaxed packings. Set `DEM_BENCH_SMALL_ONLY=1` to skip N = 131420.
//!
//! Throughput is reported in grains, so criterion's "elem/s" is the inverse of the
//! cost per grain.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dem_core::{Domain, GrainType, NeighborFinder, PairList, Powder, SpatialOrder, Vec3};
use dem_neighbor::packing::relaxed_random_packing;
use dem_neighbor::{BruteForce, CellList, HierarchicalGrid, MortonOrder, TwoPhaseFinder};
use std::hint::black_box;
use std::time::Duration;

const SKIN: f64 = 0.4;
const PHI: f64 = 0.6;

struct System {
    name: String,
    positions: Vec<Vec3>,
    radii: Vec<f64>,
    domain: Domain,
}

fn system(name: &str, powder: &Powder, counts: &[u64], l: f64, seed: u64) -> System {
    let domain = Domain::shear_cell(l, l, l, Vec3::zeros());
    let p = relaxed_random_packing(powder, counts, &domain, seed).expect("packing");
    let order = MortonOrder.order(&p.positions, &domain);
    System {
        name: format!("{name} N={}", p.radii.len()),
        positions: order.iter().map(|&k| p.positions[k]).collect(),
        radii: order.iter().map(|&k| p.radii[k]).collect(),
        domain,
    }
}

fn systems() -> Vec<System> {
    let paper = Powder::paper();
    let type4 = *paper.by_id(4).expect("type 4");
    let mono = Powder {
        types: vec![GrainType {
            weight_fraction: 1.0,
            ..type4
        }],
    };
    let mut sizes = vec![(13147u64, 54.241)];
    if std::env::var_os("DEM_BENCH_SMALL_ONLY").is_none() {
        sizes.push((131420, 114.94));
    }
    let mut out = Vec::new();
    for (n, l) in sizes {
        out.push(system("paper", &paper, &paper.counts(l, PHI), l, 1));
        let l_mono = (n as f64 * type4.volume() / PHI).cbrt();
        out.push(system("mono", &mono, &[n], l_mono, 2));
    }
    out
}

fn two_phase<F: TwoPhaseFinder>(c: &mut Criterion, scheme: &str, make: impl Fn() -> F, s: &System) {
    let n = s.radii.len();
    let mut group = c.benchmark_group(format!("{scheme}/{}", s.name));
    group.throughput(Throughput::Elements(n as u64));
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(300));
    group.measurement_time(Duration::from_secs(if n > 50_000 { 4 } else { 2 }));
    let mut finder = make();
    let mut pairs = PairList::new();
    finder
        .rebuild(&s.positions, &s.radii, &s.domain, SKIN, &mut pairs)
        .expect("rebuild");
    group.bench_function("build", |b| {
        b.iter(|| {
            finder
                .bin(&s.positions, &s.radii, &s.domain, SKIN)
                .expect("bin")
        })
    });
    group.bench_function("query", |b| {
        b.iter(|| {
            finder.query(&mut pairs).expect("query");
            black_box(pairs.len())
        })
    });
    group.bench_function("rebuild", |b| {
        b.iter(|| {
            finder
                .rebuild(&s.positions, &s.radii, &s.domain, SKIN, &mut pairs)
                .expect("rebuild");
            black_box(pairs.len())
        })
    });
    group.finish();
}

fn neighbors(c: &mut Criterion) {
    for s in systems() {
        two_phase(c, "hierarchical", HierarchicalGrid::new, &s);
        two_phase(c, "uniform", CellList::new, &s);
        if s.radii.len() <= 20_000 {
            let mut group = c.benchmark_group(format!("brute/{}", s.name));
            group.throughput(Throughput::Elements(s.radii.len() as u64));
            group.sample_size(10);
            let mut finder = BruteForce::new();
            let mut pairs = PairList::new();
            group.bench_function(BenchmarkId::from_parameter("rebuild"), |b| {
                b.iter(|| {
                    finder
                        .rebuild(&s.positions, &s.radii, &s.domain, SKIN, &mut pairs)
                        .expect("rebuild");
                    black_box(pairs.len())
                })
            });
            group.finish();
        }
    }
}

criterion_group!(benches, neighbors);
criterion_main!(benches);
