//! The batched pair law (`force_batch`, lanes side by side) gives, lane by lane,
//! bitwise what the one-pair law (`force`) gives: for random contacts that stick,
//! slide, carry a tilted history (the frame update), or have no stored spring under a
//! damping force above the Coulomb limit (LAMMPS drops it), with histories advanced or
//! not, and for partial batches.

use dem_contact::{HertzMindlin, TangentialDisplacement};
use dem_core::{
    PAIR_LANES, PairBatch, PairBatchForces, PairForce, PairGeometry, PairLaw, StepInfo, Vec3,
};
use proptest::prelude::*;

/// One random touching pair and its history.
#[derive(Debug, Clone)]
struct Case {
    geometry: PairGeometry,
    history: TangentialDisplacement,
}

fn unit(v: Vec3) -> Vec3 {
    let n = v.norm();
    if n > 1e-6 { v / n } else { Vec3::x() }
}

fn vec3(range: f64) -> impl Strategy<Value = Vec3> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// Pairs of the paper's size range; `history_kind` picks no spring, a small in-plane
/// spring, a large one (sliding) or one tilted out of the tangent plane.
fn case() -> impl Strategy<Value = Case> {
    (
        vec3(1.0),
        0.5f64..10.5,
        0.5f64..10.5,
        1e-6f64..0.2,
        0.1f64..2000.0,
        0.1f64..2000.0,
        vec3(2.0),
        vec3(1.0),
        vec3(1.0),
        0usize..4,
        vec3(0.05),
    )
        .prop_map(|(dir, ri, rj, rel, mi, mj, v, wi, wj, kind, h)| {
            let normal = unit(dir);
            let radius_sum = ri + rj;
            let overlap = rel * ri * rj / radius_sum;
            let distance = radius_sum - overlap;
            let geometry = PairGeometry {
                normal,
                distance,
                overlap,
                radius_i: ri,
                radius_j: rj,
                mass_i: mi,
                mass_j: mj,
                relative_velocity: v,
                spin_i: wi,
                spin_j: wj,
            };
            let in_plane = h - normal * h.dot(&normal);
            let xi = match kind {
                0 => Vec3::zeros(),
                1 => in_plane * 1e-3,
                2 => in_plane * 10.0,
                _ => h + normal * 0.02,
            };
            Case {
                geometry,
                history: TangentialDisplacement(xi),
            }
        })
}

fn bits(f: &PairForce) -> Vec<u64> {
    let mut out = Vec::new();
    for v in [f.normal, f.tangential, f.torque_i, f.torque_j] {
        out.extend(v.iter().map(|x| x.to_bits()));
    }
    out.push(u64::from(f.sliding));
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, .. ProptestConfig::default() })]

    /// Bitwise equality (no tolerance: the batched law performs the same IEEE
    /// operations in the same order, so any difference is a bug).
    #[test]
    fn batch_matches_one_by_one(
        cases in prop::collection::vec(case(), 1..=PAIR_LANES),
        advance in any::<bool>(),
        dt in 1e-6f64..1e-4,
        places in Just((0..3 * PAIR_LANES).collect::<Vec<usize>>()).prop_shuffle(),
        others in vec3(0.05),
    ) {
        let law = HertzMindlin::paper();
        let step = StepInfo { dt, advance_history: advance };
        let mut batch = PairBatch::default();
        // the lanes' histories at scattered places of a longer list, among others
        // that the law must leave alone
        let mut histories = vec![TangentialDisplacement(others); 3 * PAIR_LANES];
        let mut lanes = [0; PAIR_LANES];
        lanes.copy_from_slice(&places[..PAIR_LANES]);
        for (l, c) in cases.iter().enumerate() {
            prop_assert_eq!(batch.push(&c.geometry), Some(l));
            histories[lanes[l]] = c.history;
        }
        let mut out = PairBatchForces::default();
        law.force_batch(&batch, &mut histories, &lanes, &step, &mut out);
        for (l, c) in cases.iter().enumerate() {
            let mut h = c.history;
            let expected = law.force(&c.geometry, &mut h, &step);
            prop_assert_eq!(bits(&out.get(l)), bits(&expected), "lane {} of {}", l, cases.len());
            let got: Vec<u64> = histories[lanes[l]].0.iter().map(|x| x.to_bits()).collect();
            let want: Vec<u64> = h.0.iter().map(|x| x.to_bits()).collect();
            prop_assert_eq!(got, want, "history of lane {}", l);
        }
        for (k, h) in histories.iter().enumerate() {
            if !lanes[..cases.len()].contains(&k) {
                prop_assert_eq!(h.0, others, "history {} is no lane's", k);
            }
        }
    }
}

/// The cases above do reach every branch: some lanes slide, some keep their spring,
/// and a tilted history is rotated (so the comparison is not vacuous).
#[test]
fn cases_cover_sticking_sliding_and_rotation() {
    let law = HertzMindlin::paper();
    let step = StepInfo {
        dt: 1e-5,
        advance_history: true,
    };
    let base = PairGeometry {
        normal: Vec3::z(),
        distance: 1.99,
        overlap: 0.01,
        radius_i: 1.0,
        radius_j: 1.0,
        mass_i: 1.0,
        mass_j: 1.0,
        relative_velocity: Vec3::new(0.1, 0.0, -0.01),
        spin_i: Vec3::zeros(),
        spin_j: Vec3::zeros(),
    };
    let mut slide = TangentialDisplacement(Vec3::new(1.0, 0.0, 0.0));
    assert!(law.force(&base, &mut slide, &step).sliding);
    let mut stick = TangentialDisplacement(Vec3::new(1e-7, 0.0, 0.0));
    assert!(!law.force(&base, &mut stick, &step).sliding);
    let mut tilted = TangentialDisplacement(Vec3::new(1e-4, 0.0, 1e-4));
    law.force(&base, &mut tilted, &step);
    assert!(
        tilted.0.z.abs() < 1e-12,
        "rotated into the plane: {:?}",
        tilted.0
    );
}
