//! Property tests: symmetry of the stress for central forces, invariance of the
//! observables under a permutation of the grains, translation invariance in x/y of the
//! stress with periodic images.

use dem_analysis::{
    CubeSettings, StressTensor, Weighting, cube_analysis, kinetic_temperature, pair_branch,
    stress_tensor,
};
use dem_core::{
    ContactList, Domain, Grain, Grains, PairContact, Snapshot, Vec3, WallContact, WallSide,
};
use proptest::prelude::*;

const L: f64 = 30.0;
const A: f64 = 10.0;

fn vec3(range: std::ops::Range<f64>) -> impl Strategy<Value = Vec3> {
    (range.clone(), range.clone(), range).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// Random grains in the 30³ shear cell: position, velocity, spin, type 1..=4.
fn grains_strategy() -> impl Strategy<Value = Vec<Grain>> {
    prop::collection::vec(
        (vec3(0.0..L), vec3(-1.0..1.0), vec3(-1.0..1.0), 1u32..5),
        2..60,
    )
    .prop_map(|raw| {
        raw.into_iter()
            .enumerate()
            .map(|(k, (mut p, v, w, t))| {
                p.z = p.z.clamp(0.5, L - 0.5);
                let r = 0.4 + 0.2 * t as f64;
                let mut g = Grain::at_rest(k as u64, t, r, (2 * t) as f64, p);
                g.velocity = v;
                g.spin = w;
                g
            })
            .collect()
    })
}

/// Random contacts between random pairs (indices taken modulo the grain count), with
/// minimum-image branches from the positions and arbitrary forces.
fn contacts_for(
    grains: &Grains,
    domain: &Domain,
    raw: &[(usize, usize, Vec3, f64)],
    central: bool,
) -> ContactList {
    let n = grains.len();
    let snapshot_contacts = ContactList::default();
    let s = Snapshot::new(0, 0.0, grains, domain, &snapshot_contacts);
    let mut list = ContactList::default();
    for &(a, b, f, scale) in raw {
        let (i, j) = (a % n, b % n);
        if i == j {
            continue;
        }
        let Some(branch) = pair_branch(&s, i, j) else {
            continue;
        };
        // keep clear of |d| = L/2, where the minimum image is ambiguous
        if branch.x.abs() > 0.45 * L || branch.y.abs() > 0.45 * L {
            continue;
        }
        let (normal, tangential) = if central {
            (branch * scale, Vec3::zeros())
        } else {
            (branch * scale, f)
        };
        list.pairs.push(PairContact {
            i: i as u32,
            j: j as u32,
            branch,
            overlap: 0.01,
            normal_force: normal,
            tangential_force: tangential,
        });
    }
    list
}

fn close(a: &StressTensor, b: &StressTensor) -> bool {
    // sums of up to ~100 products reordered: relative round-off well below 1e-10
    a.max_abs_difference(b) <= 1e-10 * (a.max_abs() + 1e-300)
}

fn raw_contacts() -> impl Strategy<Value = Vec<(usize, usize, Vec3, f64)>> {
    prop::collection::vec(
        (0usize..1000, 0usize..1000, vec3(-5.0..5.0), -3.0..3.0),
        0..80,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn central_forces_give_a_symmetric_stress(list in grains_strategy(), raw in raw_contacts()) {
        let grains = Grains::from_grains(&list);
        let domain = Domain::shear_cell(L, L, L, Vec3::new(1.0, 0.0, 0.0));
        let contacts = contacts_for(&grains, &domain, &raw, true);
        let s = stress_tensor(&Snapshot::new(0, 0.0, &grains, &domain, &contacts)).unwrap();
        prop_assert!(close(&s, &s.transpose()), "{:?}", s);
    }

    #[test]
    fn stress_is_translation_invariant_in_x_and_y(
        list in grains_strategy(),
        raw in raw_contacts(),
        shift in (-2.0 * L..2.0 * L, -2.0 * L..2.0 * L),
    ) {
        let grains = Grains::from_grains(&list);
        let domain = Domain::shear_cell(L, L, L, Vec3::new(1.0, 0.0, 0.0));
        let mut contacts = contacts_for(&grains, &domain, &raw, false);
        // wall contacts too: their branch is along z and does not move
        for (k, g) in list.iter().enumerate().take(3) {
            contacts.walls.push(WallContact {
                grain: k as u32,
                side: WallSide::Bottom,
                branch: Vec3::new(0.0, 0.0, g.position.z),
                overlap: 0.0,
                normal_force: Vec3::new(0.0, 0.0, 2.0),
                tangential_force: Vec3::new(0.3, -0.1, 0.0),
            });
        }
        let before = stress_tensor(&Snapshot::new(0, 0.0, &grains, &domain, &contacts)).unwrap();

        let mut moved = grains.clone();
        for p in &mut moved.position {
            *p += Vec3::new(shift.0, shift.1, 0.0);
            domain.wrap(p);
        }
        // rebuild the branches from the wrapped, translated positions
        let s = ContactList::default();
        let snap = Snapshot::new(0, 0.0, &moved, &domain, &s);
        let mut moved_contacts = contacts.clone();
        for c in &mut moved_contacts.pairs {
            c.branch = pair_branch(&snap, c.i as usize, c.j as usize).unwrap();
        }
        let after = stress_tensor(&Snapshot::new(0, 0.0, &moved, &domain, &moved_contacts)).unwrap();
        prop_assert!(close(&before, &after), "{:?} vs {:?}", before, after);
    }

    #[test]
    fn observables_are_invariant_under_a_permutation_of_grains(
        list in grains_strategy(),
        raw in raw_contacts(),
        seed in any::<u64>(),
    ) {
        let grains = Grains::from_grains(&list);
        let domain = Domain::shear_cell(L, L, L, Vec3::new(1.0, 0.0, 0.0));
        let contacts = contacts_for(&grains, &domain, &raw, false);
        // a permutation from the seed (Fisher–Yates with a small LCG)
        let n = grains.len();
        let mut order: Vec<usize> = (0..n).collect();
        let mut state = seed | 1;
        for k in (1..n).rev() {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            order.swap(k, (state >> 33) as usize % (k + 1));
        }
        let mut permuted = grains.clone();
        permuted.permute(&order).unwrap();
        let mut new_of_old = vec![0u32; n];
        for (new, &old) in order.iter().enumerate() {
            new_of_old[old] = new as u32;
        }
        let mut permuted_contacts = contacts.clone();
        for c in &mut permuted_contacts.pairs {
            c.i = new_of_old[c.i as usize];
            c.j = new_of_old[c.j as usize];
        }
        let s0 = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
        let s1 = Snapshot::new(0, 0.0, &permuted, &domain, &permuted_contacts);
        for weighting in [Weighting::Mass, Weighting::Number] {
            let settings = CubeSettings { side: A, weighting, with_coordination: true };
            let a = cube_analysis(&s0, &settings).unwrap();
            let b = cube_analysis(&s1, &settings).unwrap();
            prop_assert_eq!(a.cubes.len(), 27);
            for (ca, cb) in a.cubes.iter().zip(&b.cubes) {
                prop_assert_eq!(ca.grains, cb.grains);
                prop_assert_eq!(ca.coordination, cb.coordination);
                match (ca.mixing_index, cb.mixing_index) {
                    // per-type sums in another order: round-off of O(1) fractions
                    (Some(x), Some(y)) => prop_assert!((x - y).abs() < 1e-12),
                    (x, y) => prop_assert_eq!(x, y),
                }
                match (ca.local_strain_rate, cb.local_strain_rate) {
                    (Some(x), Some(y)) => prop_assert!((x - y).abs() <= 1e-12 * (1.0 + x.abs())),
                    (x, y) => prop_assert_eq!(x, y),
                }
            }
        }
        prop_assert!(close(&stress_tensor(&s0).unwrap(), &stress_tensor(&s1).unwrap()));
        let (t0, t1) = (kinetic_temperature(&s0, 4).unwrap(), kinetic_temperature(&s1, 4).unwrap());
        prop_assert!((t0.temperature - t1.temperature).abs() <= 1e-12 * t0.temperature.abs());
    }
}
