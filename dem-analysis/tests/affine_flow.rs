//! An affine shear field `v_x = γ̇ z`: no temperature once the streaming profile is
//! removed, and every cube's local strain rate is `γ̇`.

use approx::assert_relative_eq;
use dem_analysis::{
    CubeSettings, KineticTemperature, Observable, VelocityProfileAccumulator, cube_analysis,
    kinetic_temperature, pressure,
};
use dem_core::{ContactList, Domain, Grain, Grains, Snapshot, Vec3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

const L: f64 = 54.0;
const SPACING: f64 = 3.0;
const PLANES: usize = 18; // L / SPACING

/// A simple cubic lattice of grains with spacing 3, lattice planes at z = 1.5, 4.5, …,
/// one plane per z-layer when the box is cut in 18 layers, moving with `v_x = γ̇ z`.
fn lattice(rate: f64) -> Grains {
    let mut list = Vec::new();
    for i in 0..PLANES {
        for j in 0..PLANES {
            for k in 0..PLANES {
                let p = Vec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * SPACING;
                let t = 1 + ((i + j + k) % 4) as u32;
                let r = 0.5 + 0.25 * t as f64;
                let mut g = Grain::at_rest(list.len() as u64, t, r, r.powi(3), p);
                g.velocity = Vec3::new(rate * p.z, 0.0, 0.0);
                list.push(g);
            }
        }
    }
    Grains::from_grains(&list)
}

#[test]
fn affine_field_has_no_temperature() {
    let rate = 2.4e-5 / 2.4254e-4;
    let grains = lattice(rate);
    let domain = Domain::shear_cell(L, L, L, Vec3::new(rate * L, 0.0, 0.0));
    let contacts = ContactList::default();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    let t = KineticTemperature { layers: PLANES }
        .measure(&snapshot)
        .unwrap();
    // Each layer holds one lattice plane, whose grains share v_x: the bias removal leaves
    // only the round-off of the layer mean, |δv| ≲ 1e-16 v_aff, so T ≲ m (1e-16 v_aff)².
    let v_aff = rate * L;
    assert!(
        t.temperature.abs() <= 1e-28 * v_aff * v_aff,
        "T = {}",
        t.temperature
    );
    assert_eq!(t.rotational_kinetic_energy, 0.0);
    assert!(
        grains.translational_kinetic_energy() > 1.0,
        "the flow itself has energy"
    );
    // and the kinetic pressure vanishes with it
    let p = pressure(&snapshot, PLANES).unwrap();
    assert!(p.kinetic_pressure.abs() <= 1e-28 * v_aff * v_aff);
}

#[test]
fn rotation_counts_half_i_omega_squared() {
    let mut grains = lattice(0.0);
    let w = Vec3::new(0.3, -0.2, 0.7);
    for s in &mut grains.spin {
        *s = w;
    }
    let domain = Domain::shear_cell(L, L, L, Vec3::new(1.0, 0.0, 0.0));
    let contacts = ContactList::default();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    let t = kinetic_temperature(&snapshot, 5).unwrap();
    let n = grains.len() as f64;
    let erot: f64 = (0..grains.len())
        .map(|i| 0.5 * 0.4 * grains.mass[i] * grains.radius[i].powi(2) * w.norm_squared())
        .sum();
    // T = (2/(6N)) Σ ½ I ω², I = 2/5 m R²; relative round-off of the sums
    assert_relative_eq!(t.temperature, erot / (3.0 * n), max_relative = 1e-12);
}

#[test]
fn local_strain_rate_is_the_imposed_rate_in_every_cube() {
    // Random positions (the local strain rate needs no lattice): v_x / z = γ̇ for every grain.
    let rate = 0.37;
    let mut rng = Pcg64::seed_from_u64(11);
    let list: Vec<Grain> = (0..4000)
        .map(|k| {
            let p = Vec3::new(
                rng.random::<f64>() * L,
                rng.random::<f64>() * L,
                0.5 + rng.random::<f64>() * (L - 1.0),
            );
            let mut g = Grain::at_rest(k, 1 + (k % 7) as u32, 0.5, 1.0, p);
            g.velocity = Vec3::new(rate * p.z, 0.0, 0.0);
            g
        })
        .collect();
    let grains = Grains::from_grains(&list);
    let domain = Domain::shear_cell(L, L, L, Vec3::new(rate * L, 0.0, 0.0));
    let contacts = ContactList::default();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    let analysis = cube_analysis(&snapshot, &CubeSettings::default()).unwrap();
    assert_eq!(analysis.cubes.len(), 8);
    for cube in &analysis.cubes {
        // each term is γ̇ to one rounding of (γ̇ z)/z; the mean keeps that
        assert_relative_eq!(cube.local_strain_rate.unwrap(), rate, max_relative = 1e-14);
    }
    for plane in analysis.plane_averages() {
        assert_relative_eq!(plane.local_strain_rate.unwrap(), rate, max_relative = 1e-14);
        assert_eq!(plane.cubes, 4);
    }
}

#[test]
fn affine_profile_is_z_over_l() {
    // Profile accumulated over snapshots at different rates: v_x/v_aff = z/L each time.
    let mut acc = VelocityProfileAccumulator::new(PLANES).unwrap();
    let contacts = ContactList::default();
    for rate in [0.1, 0.5, 2.0] {
        let grains = lattice(rate);
        let domain = Domain::shear_cell(L, L, L, Vec3::new(rate * L, 0.0, 0.0));
        acc.add(&Snapshot::new(0, 0.0, &grains, &domain, &contacts))
            .unwrap();
    }
    assert_eq!(acc.snapshots(), 3);
    let rows = acc.rows();
    assert_eq!(rows.len(), PLANES);
    for row in rows {
        // lattice planes sit at the layer centres: exact up to round-off
        assert_relative_eq!(
            row.vx_over_vaff.unwrap(),
            row.z_over_l,
            max_relative = 1e-12
        );
        assert_eq!(row.samples, 3 * (PLANES * PLANES) as u64);
    }
}
