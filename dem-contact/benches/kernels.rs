//! Criterion benches of the contact kernels: ns per pair contact (Hertz–Mindlin–Tsuji
//! with history, about one contact in five sliding, near the share of the sheared
//! benchmark state), one by one and in batches of `PAIR_LANES` lanes, and per wall contact.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use dem_contact::{HertzMindlin, HertzWall, TangentialDisplacement, WallDisplacement};
use dem_core::{
    PAIR_LANES, PairBatch, PairBatchForces, PairGeometry, PairLaw, StepInfo, Vec3, WallGeometry,
    WallLaw,
};
use std::hint::black_box;

/// A spread of contact geometries of the paper's type-4 grains: normals over the
/// sphere, overlaps up to 1% of R*, relative velocities up to 1 (sticking and sliding).
fn pair_geometries(n: usize) -> Vec<PairGeometry> {
    (0..n)
        .map(|k| {
            let t = k as f64;
            let normal =
                Vec3::new((t * 0.37).sin(), (t * 0.73).cos(), (t * 0.11).sin()).normalize();
            let overlap = 1e-4 + 5e-3 * ((t * 0.91).sin().abs());
            PairGeometry {
                normal,
                distance: 2.212 - overlap,
                overlap,
                radius_i: 1.106,
                radius_j: 1.106 + 0.5 * ((t * 0.3).sin().abs()),
                mass_i: 4.12,
                mass_j: 4.12,
                relative_velocity: Vec3::new((t * 1.3).sin(), (t * 1.7).cos(), (t * 0.5).sin()),
                spin_i: Vec3::new(0.1 * (t * 0.2).cos(), 0.0, 0.3),
                spin_j: Vec3::new(0.0, -0.2, 0.1 * (t * 0.4).sin()),
            }
        })
        .collect()
}

/// Largest spring force of [`histories_like_shear`] over the Coulomb limit.
const U_MAX: f64 = 0.9;

/// Tangential displacements for `geometries` such that about one contact in five
/// slides (about the share of sliding contacts in the sheared benchmark state): `ξ` in the
/// tangent plane with `k_t a |ξ| = u μ|F_n|`, `u` spread evenly over `[0, U_MAX)`
/// (the damping force adds to the spring's, so some with `u < 1` slide too).
fn histories_like_shear(
    law: &HertzMindlin,
    geometries: &[PairGeometry],
) -> Vec<TangentialDisplacement> {
    let probe = StepInfo {
        dt: 0.0,
        advance_history: false,
    };
    geometries
        .iter()
        .enumerate()
        .map(|(k, g)| {
            let normal_force = law
                .force(g, &mut TangentialDisplacement::default(), &probe)
                .normal
                .norm();
            let a = (g.reduced_radius() * g.overlap).sqrt();
            let u = U_MAX * ((k as f64 * 0.618_034) % 1.0);
            let any = if g.normal.x.abs() < 0.9 {
                Vec3::x()
            } else {
                Vec3::y()
            };
            let tangent = g.normal.cross(&any).normalize();
            TangentialDisplacement(
                tangent * (u * law.friction * normal_force / (law.tangential_stiffness * a)),
            )
        })
        .collect()
}

/// The fraction of the contacts that slide in one evaluation from `histories`.
fn sliding_fraction(
    law: &HertzMindlin,
    geometries: &[PairGeometry],
    histories: &[TangentialDisplacement],
    info: &StepInfo,
) -> f64 {
    let sliding = geometries
        .iter()
        .zip(histories)
        .filter(|(g, h)| law.force(g, &mut (**h).clone(), info).sliding)
        .count();
    sliding as f64 / geometries.len() as f64
}

/// Each iteration starts from the same histories (copied outside the timing), so
/// that the sliding fraction stays that of the sheared state.
fn bench_pair(c: &mut Criterion) {
    let law = HertzMindlin::paper();
    let geometries = pair_geometries(4096);
    let start = histories_like_shear(&law, &geometries);
    let info = StepInfo {
        dt: 1e-5,
        advance_history: true,
    };
    eprintln!(
        "pair kernel benches: {:.1}% of the contacts slide",
        100.0 * sliding_fraction(&law, &geometries, &start, &info)
    );
    c.bench_function("pair kernel: 4096 contacts (Hertz-Mindlin-Tsuji)", |b| {
        b.iter_batched_ref(
            || start.clone(),
            |histories| {
                let mut sum = Vec3::zeros();
                for (g, h) in geometries.iter().zip(histories.iter_mut()) {
                    let f = law.force(black_box(g), h, &info);
                    sum += f.normal + f.tangential;
                }
                black_box(sum)
            },
            BatchSize::SmallInput,
        )
    });
}

/// The same contacts through the batched law (`PAIR_LANES` lanes side by side), as the engine
/// calls it.
fn bench_pair_batch(c: &mut Criterion) {
    let law = HertzMindlin::paper();
    let geometries = pair_geometries(4096);
    let start = histories_like_shear(&law, &geometries);
    let batches: Vec<PairBatch> = geometries
        .chunks(PAIR_LANES)
        .map(|chunk| {
            let mut batch = PairBatch::default();
            for g in chunk {
                batch.push(g);
            }
            batch
        })
        .collect();
    // each batch's histories in place in the one list, lane l of batch b at 8 b + l
    let lanes: [usize; PAIR_LANES] = std::array::from_fn(|l| l);
    let info = StepInfo {
        dt: 1e-5,
        advance_history: true,
    };
    let mut out = PairBatchForces::default();
    c.bench_function(
        "pair kernel, batched: 4096 contacts in batches of 8 (Hertz-Mindlin-Tsuji)",
        |b| {
            b.iter_batched_ref(
                || start.clone(),
                |histories| {
                    let mut sum = 0.0;
                    for (batch, h) in batches.iter().zip(histories.chunks_mut(PAIR_LANES)) {
                        law.force_batch(black_box(batch), h, &lanes, &info, &mut out);
                        sum += out.normal[2][0] + out.tangential[0][1];
                    }
                    black_box(sum)
                },
                BatchSize::SmallInput,
            )
        },
    );
}

fn bench_wall(c: &mut Criterion) {
    let law = HertzWall::paper();
    let geometries: Vec<WallGeometry> = pair_geometries(4096)
        .iter()
        .map(|g| WallGeometry {
            normal: Vec3::z(),
            distance: 1.106 - g.overlap,
            overlap: g.overlap,
            radius: 1.106,
            mass: 4.12,
            relative_velocity: g.relative_velocity,
            spin: g.spin_i,
        })
        .collect();
    let mut histories = vec![WallDisplacement::default(); geometries.len()];
    let info = StepInfo {
        dt: 1e-5,
        advance_history: true,
    };
    c.bench_function("wall kernel: 4096 contacts (Hertz wall)", |b| {
        b.iter(|| {
            let mut sum = Vec3::zeros();
            for (g, h) in geometries.iter().zip(histories.iter_mut()) {
                let f = law.force(black_box(g), h, &info);
                sum += f.normal + f.tangential;
            }
            black_box(sum)
        })
    });
}

criterion_group!(benches, bench_pair, bench_pair_batch, bench_wall);
criterion_main!(benches);
