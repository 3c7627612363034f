//! The contact virial of a static, force-balanced packing between the walls.
//!
//! Construction (exact, no contact law needed): vertical and tilted chains of spheres of
//! various radii span the gap between the walls at z = 0 and z = H. Along each chain every
//! contact (grain–grain and grain–wall) carries the same force `f u`, `u` the chain's unit
//! direction, so every grain feels `+f u` from below and `−f u` from above: the net force
//! on every grain is zero (the virial identity only needs force balance, not a particular
//! law, so the forces need not follow from the overlaps). The overlaps are chosen, and `H`
//! is set below the shortest chain's free length, so every contact overlaps.
//!
//! For one chain the virial sum is `Σ r^α F^β = f u^β Σ branches^α`, and the branches
//! (bottom wall, pairs, top wall, `r_iw = (z_i − z_w) ẑ`) add up along z to exactly `H`.
//! Hence `σ_zz = Σ_chains f u_z / A`, the normal force per area on each wall, and
//! `σ_zx = Σ_chains f u_x / A`, the shear traction the bottom wall exerts on the grains.
//! One tilted chain crosses the periodic x boundary, so its branches must be minimum images.

use approx::assert_relative_eq;
use dem_analysis::{pair_branch, stress_decomposition, stress_tensor, wall_loads};
use dem_core::{
    ContactList, Domain, Grain, Grains, PairContact, Snapshot, Vec3, WallContact, WallSide,
};

struct Chain {
    base: Vec3,
    /// Unit direction of the chain.
    u: Vec3,
    radii: Vec<f64>,
    force: f64,
}

struct Packing {
    grains: Grains,
    domain: Domain,
    contacts: ContactList,
    /// Sum over chains of `f u` (the force the bottom wall puts on the grains).
    bottom_force_on_grains: Vec3,
}

fn build(chains: &[Chain], l: f64) -> Packing {
    // Free length along z of each chain with the given pair and bottom-wall overlaps.
    let pair_overlap = |ri: f64, rj: f64| 0.01 * (ri + rj);
    let bottom_overlap = |r: f64| 0.02 * r;
    let free_top: Vec<f64> = chains
        .iter()
        .map(|c| {
            let mut s = (c.radii[0] - bottom_overlap(c.radii[0])) / c.u.z;
            for w in c.radii.windows(2) {
                s += w[0] + w[1] - pair_overlap(w[0], w[1]);
            }
            // height of the last grain's centre, then of its top
            s * c.u.z + c.radii[c.radii.len() - 1]
        })
        .collect();
    let h = free_top.iter().copied().fold(f64::INFINITY, f64::min) - 0.05;
    let domain = Domain::shear_cell(l, l, h, Vec3::zeros());
    let mut list = Vec::new();
    let mut contacts = ContactList::default();
    let mut total = Vec3::zeros();
    for c in chains {
        let f = c.u * c.force;
        total += f;
        let first = list.len() as u32;
        // distance along u from the bottom contact point, so that z_1 = R_1 − δ_w
        let mut s = (c.radii[0] - bottom_overlap(c.radii[0])) / c.u.z;
        let mut centres = vec![s];
        for w in c.radii.windows(2) {
            s += w[0] + w[1] - pair_overlap(w[0], w[1]);
            centres.push(s);
        }
        for (k, (&r, &s)) in c.radii.iter().zip(&centres).enumerate() {
            let mut p = c.base + c.u * s;
            domain.wrap(&mut p);
            let id = (first as usize + k) as u64;
            list.push(Grain::at_rest(id, 1 + k as u32 % 3, r, r.powi(3), p));
        }
        let last = list.len() as u32 - 1;
        let z_first = list[first as usize].position.z;
        let z_last = list[last as usize].position.z;
        let r_last = c.radii[c.radii.len() - 1];
        assert!(z_last + r_last > h, "every chain must touch the top wall");
        contacts.walls.push(WallContact {
            grain: first,
            side: WallSide::Bottom,
            branch: Vec3::new(0.0, 0.0, z_first),
            overlap: c.radii[0] - z_first,
            normal_force: Vec3::new(0.0, 0.0, f.z),
            tangential_force: Vec3::new(f.x, f.y, 0.0),
        });
        contacts.walls.push(WallContact {
            grain: last,
            side: WallSide::Top,
            branch: Vec3::new(0.0, 0.0, z_last - h),
            overlap: r_last - (h - z_last),
            normal_force: Vec3::new(0.0, 0.0, -f.z),
            tangential_force: Vec3::new(-f.x, -f.y, 0.0),
        });
        for k in first..last {
            let (i, j) = (k + 1, k); // i above j: force on i from j is +f u
            contacts.pairs.push(PairContact {
                i,
                j,
                branch: (centres[(i - first) as usize] - centres[(j - first) as usize]) * c.u,
                overlap: pair_overlap(c.radii[(i - first) as usize], c.radii[(j - first) as usize]),
                normal_force: f,
                tangential_force: Vec3::zeros(),
            });
        }
    }
    Packing {
        grains: Grains::from_grains(&list),
        domain,
        contacts,
        bottom_force_on_grains: total,
    }
}

fn chains() -> Vec<Chain> {
    vec![
        // vertical columns of equal and of mixed spheres
        Chain {
            base: Vec3::new(1.5, 1.5, 0.0),
            u: Vec3::z(),
            radii: vec![0.5; 10],
            force: 1.0e3,
        },
        Chain {
            base: Vec3::new(6.0, 2.0, 0.0),
            u: Vec3::z(),
            radii: vec![1.106, 0.5, 1.999, 0.615, 0.972, 1.106, 0.5, 2.1345],
            force: 2.5e3,
        },
        Chain {
            base: Vec3::new(3.0, 8.0, 0.0),
            u: Vec3::z(),
            radii: vec![
                0.972, 0.972, 1.106, 1.106, 1.106, 0.972, 0.972, 1.106, 0.972,
            ],
            force: 7.0e2,
        },
        // tilted chain leaning along +x, crossing the periodic x boundary
        Chain {
            base: Vec3::new(10.5, 6.0, 0.0),
            u: Vec3::new(0.3, 0.1, 1.0).normalize(),
            radii: vec![1.0; 9],
            force: 1.5e3,
        },
    ]
}

#[test]
fn contact_virial_equals_wall_force_per_area() {
    let p = build(&chains(), 12.0);
    let snapshot = Snapshot::new(0, 0.0, &p.grains, &p.domain, &p.contacts);

    // The construction is static: the net contact force on every grain vanishes.
    let mut net = vec![Vec3::zeros(); p.grains.len()];
    for c in &p.contacts.pairs {
        net[c.i as usize] += c.force();
        net[c.j as usize] -= c.force();
    }
    for c in &p.contacts.walls {
        net[c.grain as usize] += c.force();
    }
    for f in &net {
        // round-off of sums of O(1e3) forces
        assert!(f.norm() < 1e-9, "grain not in balance: {f}");
    }
    // The stored branches are minimum images of the wrapped positions.
    for c in &p.contacts.pairs {
        let b = pair_branch(&snapshot, c.i as usize, c.j as usize).unwrap();
        assert!(
            (b - c.branch).norm() < 1e-12,
            "branch {} vs {}",
            b,
            c.branch
        );
    }

    let sigma = stress_tensor(&snapshot).unwrap();
    let loads = wall_loads(&snapshot).unwrap();
    assert_eq!(loads.len(), 2);
    let mean_wall = 0.5 * (loads[0].normal_stress + loads[1].normal_stress);
    // The identity is exact; the brief asks for 1%, round-off allows far better. 1e-12
    // relative covers the summation of ~50 terms.
    assert_relative_eq!(sigma.zz(), mean_wall, max_relative = 1e-12);
    for load in &loads {
        assert_relative_eq!(sigma.zz(), load.normal_stress, max_relative = 1e-12);
    }
    let area = 12.0 * 12.0;
    assert_relative_eq!(
        sigma.zz(),
        p.bottom_force_on_grains.z / area,
        max_relative = 1e-12
    );
    assert!(sigma.zz() > 0.0, "compression is positive");
    // σ_zx (walls add to the z row) equals the tangential wall traction on the grains.
    assert_relative_eq!(
        sigma.zx(),
        p.bottom_force_on_grains.x / area,
        max_relative = 1e-12
    );
    assert_relative_eq!(sigma.zx(), -loads[0].traction.x, max_relative = 1e-12);
    // The walls hold the packing: equal and opposite forces on them.
    assert!((loads[0].force + loads[1].force).norm() < 1e-9);
    assert_eq!(loads[0].side, WallSide::Bottom);
    assert_eq!(loads[0].contacts, 4);

    // The walls contribute to the z row only.
    let parts = stress_decomposition(&snapshot).unwrap();
    for a in 0..2 {
        for b in 0..3 {
            assert_eq!(parts.walls.components[a][b], 0.0);
        }
    }
    assert_relative_eq!(parts.volume, area * p.domain.hi.z, max_relative = 1e-15);
}

#[test]
fn equal_columns_give_column_force_over_area() {
    // Nine identical columns of ten unit-diameter spheres, force F each: σ_zz = 9F/A.
    let mut cs = Vec::new();
    for a in 0..3 {
        for b in 0..3 {
            cs.push(Chain {
                base: Vec3::new(2.0 + 4.0 * a as f64, 2.0 + 4.0 * b as f64, 0.0),
                u: Vec3::z(),
                radii: vec![0.5; 10],
                force: 17.0,
            });
        }
    }
    let p = build(&cs, 12.0);
    let snapshot = Snapshot::new(0, 0.0, &p.grains, &p.domain, &p.contacts);
    let sigma = stress_tensor(&snapshot).unwrap();
    // exact identity, round-off only
    assert_relative_eq!(sigma.zz(), 9.0 * 17.0 / 144.0, max_relative = 1e-12);
    assert_relative_eq!(
        sigma.contact_pressure(),
        sigma.zz() / 3.0,
        max_relative = 1e-15
    );
    assert_eq!(sigma.xz(), 0.0);
    assert_eq!(sigma.shear_stress(), 0.0);
}
