//! Coarse-grained z-profiles: the integral identities (contact stress, solid volume,
//! kinetic stress) for bins and both kernels on random packings, the shear rate of a
//! uniform shear and the width of a shear band, the averaging over snapshots, and the
//! errors on bad settings.

use approx::assert_relative_eq;
use dem_analysis::{
    AnalysisError, CgKernel, FieldAccumulator, FieldProfile, FieldSettings, Fields, Observable,
    StressTensor, fields, kinetic_temperature, stress_decomposition,
};
use dem_core::{
    ContactList, Domain, Grain, Grains, PairContact, Snapshot, Vec3, WallContact, WallSide,
};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;
use std::f64::consts::PI;

const LX: f64 = 12.0;
const LY: f64 = 10.0;
const LZ: f64 = 16.0;

struct Packing {
    grains: Grains,
    domain: Domain,
    contacts: ContactList,
}

impl Packing {
    fn snapshot(&self) -> Snapshot<'_> {
        Snapshot::new(0, 0.0, &self.grains, &self.domain, &self.contacts)
    }
}

fn unit(rng: &mut Pcg64) -> f64 {
    2.0 * rng.random::<f64>() - 1.0
}

fn random_vec(rng: &mut Pcg64, scale: f64) -> Vec3 {
    Vec3::new(unit(rng), unit(rng), unit(rng)) * scale
}

/// `n` random grains in the 12 × 10 × 16 shear cell, some pressed into the walls, with a
/// contact (arbitrary force) for every pair closer than their radii plus 0.3 and for
/// every grain closer to a wall than its radius. The identities tested hold for any
/// forces, so the contacts need not balance.
fn random_packing(seed: u64, n: usize) -> Packing {
    let mut rng = Pcg64::seed_from_u64(seed);
    let domain = Domain::shear_cell(LX, LY, LZ, Vec3::new(1.0, 0.0, 0.0));
    let mut list = Vec::with_capacity(n);
    for k in 0..n {
        let t = 1 + (k % 4) as u32;
        let r = 0.3 + 0.7 * rng.random::<f64>();
        // 0.9 R from a wall at the closest: some grains overlap the walls
        let z = 0.9 * r + rng.random::<f64>() * (LZ - 1.8 * r);
        let p = Vec3::new(rng.random::<f64>() * LX, rng.random::<f64>() * LY, z);
        let mut g = Grain::at_rest(k as u64, t, r, 2.0 * r.powi(3), p);
        g.velocity = random_vec(&mut rng, 1.0) + Vec3::new(0.1 * z, 0.0, 0.0);
        list.push(g);
    }
    let grains = Grains::from_grains(&list);
    let mut contacts = ContactList::default();
    for i in 0..n {
        for j in 0..i {
            let branch = domain.minimum_image(grains.position[i] - grains.position[j]);
            if branch.norm() < grains.radius[i] + grains.radius[j] + 0.3 {
                contacts.pairs.push(PairContact {
                    i: i as u32,
                    j: j as u32,
                    branch,
                    overlap: 0.01,
                    normal_force: branch.normalize() * 50.0 * rng.random::<f64>(),
                    tangential_force: random_vec(&mut rng, 10.0),
                });
            }
        }
        let (z, r) = (grains.position[i].z, grains.radius[i]);
        for (side, zw) in [(WallSide::Bottom, 0.0), (WallSide::Top, LZ)] {
            if (z - zw).abs() < r {
                let normal = if zw == 0.0 { 1.0 } else { -1.0 };
                contacts.walls.push(WallContact {
                    grain: i as u32,
                    side,
                    branch: Vec3::new(0.0, 0.0, z - zw),
                    overlap: r - (z - zw).abs(),
                    normal_force: Vec3::new(0.0, 0.0, normal * 40.0 * rng.random::<f64>()),
                    tangential_force: Vec3::new(unit(&mut rng), unit(&mut rng), 0.0) * 5.0,
                });
            }
        }
    }
    Packing {
        grains,
        domain,
        contacts,
    }
}

/// The tensor `A ∫ σ dz` of a profile column.
fn integrated(
    profile: &FieldProfile,
    part: impl Fn(&dem_analysis::FieldRow) -> StressTensor,
) -> StressTensor {
    let mut out = StressTensor::ZERO;
    for a in 0..3 {
        for b in 0..3 {
            out.components[a][b] =
                profile.integral(|row| part(row).components[a][b]) * profile.area;
        }
    }
    out
}

/// `Σ max_αβ |r^α F^β|` over the contacts: the size of the terms summed, against which
/// round-off is measured (the result itself may cancel to near zero).
fn virial_scale(contacts: &ContactList) -> f64 {
    let dyad = |r: &Vec3, f: &Vec3| r.amax() * f.amax();
    contacts
        .pairs
        .iter()
        .map(|c| dyad(&c.branch, &c.force()))
        .chain(contacts.walls.iter().map(|c| dyad(&c.branch, &c.force())))
        .sum()
}

/// The three discretisations of the integral tests, each with its tolerance relative to
/// the size of the summed terms and the reason for it.
fn discretisations() -> Vec<(FieldSettings, f64)> {
    vec![
        // bins: each contribution is split into fractions that sum to one, so only
        // round-off of a few operations per term remains
        (
            FieldSettings {
                points: 64,
                kernel: CgKernel::Bins,
            },
            1e-12,
        ),
        // Gauss truncated at 10 widths (the jump at the cutoff is far below round-off):
        // the reflected field is smooth with vanishing odd derivatives at the walls, so
        // the midpoint rule is exact to round-off
        (
            FieldSettings {
                points: 400,
                kernel: CgKernel::Gauss {
                    width: 0.6,
                    cutoff_widths: 10.0,
                },
            },
            1e-12,
        ),
        // Lucy: its third derivative jumps at the kernel centre, which leaves a
        // midpoint-rule error of order (Δ/c)⁴ per grain
        (
            FieldSettings {
                points: 800,
                kernel: CgKernel::Lucy { cutoff: 1.0 },
            },
            (LZ / 800.0 / 1.0f64).powi(4),
        ),
    ]
}

fn check_identities(p: &Packing) -> std::result::Result<(), TestCaseError> {
    let snapshot = p.snapshot();
    let parts = stress_decomposition(&snapshot).unwrap();
    let virial = parts.total().scaled(parts.volume);
    let scale = virial_scale(&p.contacts);
    let volume: f64 = p
        .grains
        .radius
        .iter()
        .map(|r| 4.0 / 3.0 * PI * r.powi(3))
        .sum();
    for (settings, tol) in discretisations() {
        let profile = fields(&snapshot, &settings).unwrap();
        let cg = integrated(&profile, |row| row.contact_stress);
        let diff = cg.max_abs_difference(&virial);
        prop_assert!(
            diff <= tol * scale,
            "{settings:?}: contact virial off by {diff} (scale {scale})"
        );

        let cg_volume = profile.integral(|row| row.volume_fraction) * profile.area;
        prop_assert!(
            (cg_volume - volume).abs() <= tol * volume,
            "{settings:?}: solid volume {cg_volume} vs {volume}"
        );
        let number = profile.integral(|row| row.number_density) * profile.area;
        prop_assert!((number - p.grains.len() as f64).abs() <= tol * p.grains.len() as f64);

        // The kinetic stress integrates to Σ m δv ⊗ δv with the documented fluctuation.
        let mut expected = StressTensor::ZERO;
        let mut kinetic_scale = 0.0;
        for i in 0..p.grains.len() {
            let v = p.grains.velocity[i];
            let mean = profile.mean_velocity_at(p.grains.position[i].z).unwrap();
            let dv = v - Vec3::new(mean[0], mean[1], mean[2]);
            let m = p.grains.mass[i];
            kinetic_scale += m * dv.norm_squared();
            for a in 0..3 {
                for b in 0..3 {
                    expected.components[a][b] += m * dv[a] * dv[b];
                }
            }
        }
        let kinetic = integrated(&profile, |row| row.kinetic_stress);
        let diff = kinetic.max_abs_difference(&expected);
        prop_assert!(
            diff <= tol * kinetic_scale,
            "{settings:?}: kinetic off by {diff}"
        );

        // Concentrations are shares of the local solid volume.
        for row in &profile.rows {
            if row.volume_fraction > 0.0 {
                let total: f64 = row.concentration.iter().map(|c| c.unwrap()).sum();
                // a sum of four shares of one total
                prop_assert!((total - 1.0).abs() < 1e-12);
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    #[test]
    fn integrals_give_the_global_virial_volume_and_kinetic_sum(seed in any::<u64>(), n in 150usize..300) {
        check_identities(&random_packing(seed, n))?;
    }
}

#[test]
fn truncated_gauss_integral_error_is_within_its_bound() {
    // At 3 widths the kernel jumps by φ(3w) at its cutoff, so the midpoint rule may miss
    // up to φ(3w) Δ of each contribution's unit weight (two jumps per image, at most
    // half a cell each).
    let p = random_packing(7, 250);
    let snapshot = p.snapshot();
    let (width, points) = (0.6, 400);
    let settings = FieldSettings {
        points,
        kernel: CgKernel::Gauss {
            width,
            cutoff_widths: 3.0,
        },
    };
    let profile = fields(&snapshot, &settings).unwrap();
    let jump = (-4.5f64).exp() / ((2.0 * PI).sqrt() * width);
    let bound = 2.0 * jump * profile.spacing;
    let parts = stress_decomposition(&snapshot).unwrap();
    let virial = parts.total().scaled(parts.volume);
    let cg = integrated(&profile, |row| row.contact_stress);
    assert!(cg.max_abs_difference(&virial) <= bound * virial_scale(&p.contacts));
    let volume: f64 = p
        .grains
        .radius
        .iter()
        .map(|r| 4.0 / 3.0 * PI * r.powi(3))
        .sum();
    let cg_volume = profile.integral(|row| row.volume_fraction) * profile.area;
    assert!((cg_volume - volume).abs() <= bound * volume);
}

#[test]
fn bins_kinetic_stress_matches_the_global_temperature_sum() {
    // Equal masses, and grains in pairs at one height with opposite y and z velocities:
    // then the plain layer mean of v_x (kinetic.rs) is the mass-weighted one, the y and z
    // means vanish, and the two fluctuation definitions coincide.
    let mut rng = Pcg64::seed_from_u64(3);
    let mut list = Vec::new();
    for k in 0..150 {
        let z = 0.5 + rng.random::<f64>() * (LZ - 1.0);
        let (vx1, vx2) = (unit(&mut rng) + 0.2 * z, unit(&mut rng) + 0.2 * z);
        let (vy, vz) = (unit(&mut rng), unit(&mut rng));
        for (s, vx) in [(1.0, vx1), (-1.0, vx2)] {
            let p = Vec3::new(rng.random::<f64>() * LX, rng.random::<f64>() * LY, z);
            let mut g = Grain::at_rest(2 * k + (s > 0.0) as u64, 1, 0.5, 1.0, p);
            g.velocity = Vec3::new(vx, s * vy, s * vz);
            list.push(g);
        }
    }
    let grains = Grains::from_grains(&list);
    let domain = Domain::shear_cell(LX, LY, LZ, Vec3::new(1.0, 0.0, 0.0));
    let contacts = ContactList::default();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    let layers = 10;
    let global = kinetic_temperature(&snapshot, layers).unwrap();
    let profile = fields(
        &snapshot,
        &FieldSettings {
            points: layers,
            kernel: CgKernel::Bins,
        },
    )
    .unwrap();
    let energy = 0.5 * profile.integral(|row| row.kinetic_stress.trace()) * profile.area;
    // the same sum of 300 squares, in another order, with round-off in the means
    assert_relative_eq!(
        energy,
        global.fluctuating_kinetic_energy,
        max_relative = 1e-12
    );
}

/// Grains on a regular z-lattice of spacing `h` (one per height), `v_x = f(z)`.
fn lattice_flow(h: f64, f: impl Fn(f64) -> f64) -> (Grains, Domain, ContactList) {
    let mut list = Vec::new();
    let mut z = 0.5 * h;
    let mut k = 0u64;
    while z < LZ {
        let p = Vec3::new(
            (k as f64 * 0.618).fract() * LX,
            (k as f64 * 0.382).fract() * LY,
            z,
        );
        let mut g = Grain::at_rest(k, 1 + (k % 2) as u32, 0.1, 1.0, p);
        g.velocity = Vec3::new(f(z), 0.0, 0.0);
        list.push(g);
        k += 1;
        z += h;
    }
    let domain = Domain::shear_cell(LX, LY, LZ, Vec3::new(f(LZ), 0.0, 0.0));
    (Grains::from_grains(&list), domain, ContactList::default())
}

#[test]
fn uniform_shear_gives_its_shear_rate_away_from_the_walls() {
    let rate = 0.3;
    // a lattice spacing not commensurate with any grid, so that nothing is exact by symmetry
    let h = 0.037;
    let (grains, domain, contacts) = lattice_flow(h, |z| rate * z);
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    let cases = [
        // bins: the mean height of a cell's lattice points is off its centre by at most
        // h/2, so the central difference over 2Δ is off by at most h/(2Δ) relative
        (
            FieldSettings {
                points: 16,
                kernel: CgKernel::Bins,
            },
            h / 2.0,
        ),
        // kernels: a kernel average of a linear function over a regular lattice, with the
        // lattice's aliasing error of a smooth kernel many lattice spacings wide (the
        // Gauss truncated at 5 widths, so that its jump at the cutoff stays below that)
        (
            FieldSettings {
                points: 32,
                kernel: CgKernel::Lucy { cutoff: 2.0 },
            },
            1e-4,
        ),
        (
            FieldSettings {
                points: 32,
                kernel: CgKernel::Gauss {
                    width: 0.8,
                    cutoff_widths: 5.0,
                },
            },
            1e-4,
        ),
    ];
    for (settings, tol) in cases {
        let profile = fields(&snapshot, &settings).unwrap();
        let reach = settings.kernel.support().unwrap_or(0.0) + profile.spacing;
        let mut checked = 0;
        for row in &profile.rows {
            if row.z > reach && row.z < LZ - reach {
                let measured = row.shear_rate.unwrap();
                assert!(
                    (measured - rate).abs() <= tol * rate,
                    "{settings:?} at z = {}: {measured}",
                    row.z
                );
                checked += 1;
            }
        }
        assert!(checked >= 8, "{settings:?}: only {checked} points checked");
        // A uniform rate is one band over the whole grid span.
        let band = profile.shear_band().unwrap();
        assert!(band.width >= LZ - 2.0 * reach - profile.spacing);
    }
}

#[test]
fn a_shear_band_has_its_slab_width() {
    // v_x = 0 below z = 6, rises linearly across the slab [6, 10], constant above.
    let (start, width, steep) = (6.0, 4.0, 0.5);
    let flow = |z: f64| steep * (z - start).clamp(0.0, width);
    let (grains, domain, contacts) = lattice_flow(0.037, flow);
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    for settings in [
        FieldSettings {
            points: 32,
            kernel: CgKernel::Bins,
        },
        FieldSettings {
            points: 64,
            kernel: CgKernel::Lucy { cutoff: 1.0 },
        },
        FieldSettings {
            points: 64,
            kernel: CgKernel::Gauss {
                width: 0.4,
                cutoff_widths: 3.0,
            },
        },
    ] {
        let profile = fields(&snapshot, &settings).unwrap();
        let band = profile.shear_band().unwrap();
        // the issue's requirement: the slab width within one grid spacing
        assert!(
            (band.width - width).abs() <= profile.spacing,
            "{settings:?}: width {} vs {width}",
            band.width
        );
        // a central difference of a ramp is symmetric about its kink, so the half-maximum
        // crossings sit at the slab edges up to the smoothing of the kink; a one-sided
        // difference would shift both by half a cell
        assert!(
            (band.lower - start).abs() <= 0.25 * profile.spacing,
            "{band:?}"
        );
        assert!(
            (band.upper - (start + width)).abs() <= 0.25 * profile.spacing,
            "{band:?}"
        );
        assert!(band.peak_z > start && band.peak_z < start + width);
        assert_relative_eq!(band.peak_rate, steep, max_relative = 0.05);
    }
}

#[test]
fn accumulator_averages_extensive_fields_and_counts_snapshots() {
    let (a, b) = (random_packing(11, 120), random_packing(12, 160));
    let settings = FieldSettings {
        points: 20,
        kernel: CgKernel::Lucy { cutoff: 1.5 },
    };
    let mut acc = FieldAccumulator::new(settings).unwrap();
    assert!(acc.profile().is_none());
    acc.add(&a.snapshot()).unwrap();
    acc.add(&b.snapshot()).unwrap();
    assert_eq!(acc.snapshots(), 2);
    let mean = acc.profile().unwrap();
    assert_eq!(mean.snapshots, 2);
    let (pa, pb) = (
        fields(&a.snapshot(), &settings).unwrap(),
        fields(&b.snapshot(), &settings).unwrap(),
    );
    for ((m, x), y) in mean.rows.iter().zip(&pa.rows).zip(&pb.rows) {
        // a mean of two sums
        assert_relative_eq!(
            m.volume_fraction,
            0.5 * (x.volume_fraction + y.volume_fraction),
            max_relative = 1e-12
        );
        assert!(
            m.contact_stress
                .max_abs_difference(&x.contact_stress.plus(&y.contact_stress).scaled(0.5))
                <= 1e-12 * (x.contact_stress.max_abs() + y.contact_stress.max_abs())
        );
        // v̄ is total momentum over total mass, not the mean of the two velocities
        let v = m.velocity.unwrap()[0];
        let momentum =
            x.mass_density * x.velocity.unwrap()[0] + y.mass_density * y.velocity.unwrap()[0];
        assert_relative_eq!(
            v,
            momentum / (x.mass_density + y.mass_density),
            max_relative = 1e-12
        );
    }
    // The Observable gives the single-snapshot profile.
    assert_eq!(Fields { settings }.measure(&a.snapshot()).unwrap(), pa);
    // Columns and values line up, one concentration per type.
    assert_eq!(mean.types, vec![1, 2, 3, 4]);
    assert_eq!(mean.columns().len(), mean.rows[0].values().len());
    assert_eq!(mean.columns().len(), 9 + 18 + 4);

    // Another wall gap cannot be averaged in.
    let mut other = random_packing(13, 50);
    other.domain.hi.z = LZ + 1.0;
    let err = acc.add(&other.snapshot()).unwrap_err();
    assert!(
        matches!(err, AnalysisError::FieldGridMismatch { .. }),
        "{err}"
    );
    assert_eq!(acc.snapshots(), 2);
}

#[test]
fn bad_settings_give_the_documented_errors() {
    let p = random_packing(1, 40);
    let s = p.snapshot();
    let run = |points, kernel| fields(&s, &FieldSettings { points, kernel }).unwrap_err();

    assert!(matches!(
        run(0, CgKernel::Bins),
        AnalysisError::NoLayers { .. }
    ));
    assert!(matches!(
        run(usize::MAX, CgKernel::Bins),
        AnalysisError::InvalidParameter { name: "points", .. }
    ));
    for width in [f64::NAN, f64::INFINITY, 0.0, -1.0] {
        let err = run(
            20,
            CgKernel::Gauss {
                width,
                cutoff_widths: 3.0,
            },
        );
        assert!(
            matches!(
                err,
                AnalysisError::InvalidParameter {
                    name: "kernel.gauss.width",
                    ..
                }
            ),
            "{err}"
        );
        let err = run(20, CgKernel::Lucy { cutoff: width });
        assert!(
            matches!(
                err,
                AnalysisError::InvalidParameter {
                    name: "kernel.lucy.cutoff",
                    ..
                }
            ),
            "{err}"
        );
    }
    for cutoff_widths in [f64::NAN, 0.5, 11.0] {
        let err = run(
            20,
            CgKernel::Gauss {
                width: 1.0,
                cutoff_widths,
            },
        );
        assert!(
            matches!(
                err,
                AnalysisError::InvalidParameter {
                    name: "kernel.gauss.cutoff_widths",
                    ..
                }
            ),
            "{err}"
        );
    }
    // wider than the gap (16)
    let err = run(20, CgKernel::Lucy { cutoff: 17.0 });
    assert_eq!(
        err,
        AnalysisError::KernelWiderThanBox {
            support: 17.0,
            height: LZ
        }
    );
    // Gauss support 3 × 0.2 = 0.6 is below the cell 16/20 = 0.8
    let err = run(
        20,
        CgKernel::Gauss {
            width: 0.2,
            cutoff_widths: 3.0,
        },
    );
    assert!(
        matches!(err, AnalysisError::KernelNarrowerThanGrid { .. }),
        "{err}"
    );
    assert!(err.to_string().contains("grid spacing 0.8"), "{err}");

    // A box periodic in z has no walls to reflect at.
    let mut periodic = p.domain.clone();
    periodic.periodic[2] = true;
    let s2 = Snapshot::new(0, 0.0, &p.grains, &periodic, &p.contacts);
    assert!(matches!(
        fields(&s2, &FieldSettings::default()).unwrap_err(),
        AnalysisError::InvalidDomain(_)
    ));

    // Settings deserialize strictly.
    let good: FieldSettings =
        serde_json::from_str(r#"{"points": 30, "kernel": {"lucy": {"cutoff": 1.5}}}"#).unwrap();
    assert_eq!(good.kernel, CgKernel::Lucy { cutoff: 1.5 });
    let bins: FieldSettings = serde_json::from_str(r#"{"points": 30}"#).unwrap();
    assert_eq!(bins.kernel, CgKernel::Bins);
    assert!(serde_json::from_str::<FieldSettings>(r#"{"points": 30, "layers": 3}"#).is_err());
    assert!(
        serde_json::from_str::<FieldSettings>(
            r#"{"points": 30, "kernel": {"lucy": {"cutoff": 1.5, "width": 1}}}"#
        )
        .is_err()
    );
    assert_eq!(
        FieldSettings::default().points,
        dem_analysis::DEFAULT_FIELD_POINTS
    );
}

#[test]
fn contact_stress_spreads_evenly_along_the_branch() {
    // One vertical pair, centres at z = 2 and z = 5 (branch 3 ẑ, force 4 ẑ on the upper
    // grain), and a wall contact of the lower grain (branch 2 ẑ from the bottom wall).
    let a = Grain::at_rest(0, 1, 1.5, 1.0, Vec3::new(3.0, 3.0, 5.0));
    let b = Grain::at_rest(1, 1, 2.0, 1.0, Vec3::new(3.0, 3.0, 2.0));
    let grains = Grains::from_grains(&[a, b]);
    let domain = Domain::shear_cell(LX, LY, LZ, Vec3::zeros());
    let contacts = ContactList {
        pairs: vec![PairContact {
            i: 0,
            j: 1,
            branch: Vec3::new(0.0, 0.0, 3.0),
            overlap: 0.5,
            normal_force: Vec3::new(0.0, 0.0, 4.0),
            tangential_force: Vec3::zeros(),
        }],
        walls: vec![WallContact {
            grain: 1,
            side: WallSide::Bottom,
            branch: Vec3::new(0.0, 0.0, 2.0),
            overlap: 0.0,
            normal_force: Vec3::new(0.0, 0.0, 4.0),
            tangential_force: Vec3::zeros(),
        }],
    };
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    let area = LX * LY;
    // Bins of width 1: the pair's r F = 12 is split in thirds over cells 2, 3, 4, the
    // wall contact's r F = 8 in halves over cells 0 and 1; either way 4/A per cell.
    let bins = fields(
        &snapshot,
        &FieldSettings {
            points: 16,
            kernel: CgKernel::Bins,
        },
    )
    .unwrap();
    for (k, row) in bins.rows.iter().enumerate() {
        let expected = if k < 5 { 4.0 / area } else { 0.0 };
        // a few operations on exact binary fractions
        assert_relative_eq!(row.contact_stress.zz(), expected, max_relative = 1e-14);
        assert_eq!(row.contact_stress.xz(), 0.0);
    }
    // A kernel: farther than c from both ends of the segments, the line-integrated
    // kernel is flat, so σ_zz = r F /(length A) = 4/A in the chain and 0 above it.
    let lucy = fields(
        &snapshot,
        &FieldSettings {
            points: 64,
            kernel: CgKernel::Lucy { cutoff: 0.5 },
        },
    )
    .unwrap();
    for row in &lucy.rows {
        let inside = (0.5..1.5).contains(&row.z) || (2.5..4.5).contains(&row.z);
        if inside {
            // the antiderivative's difference at its plateau, exact up to round-off
            assert_relative_eq!(row.contact_stress.zz(), 4.0 / area, max_relative = 1e-12);
        } else if row.z > 5.5 {
            assert_eq!(row.contact_stress.zz(), 0.0);
        }
    }
}
