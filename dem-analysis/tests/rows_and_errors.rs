//! Output rows (values and column names) and the errors a user can cause.

use approx::assert_relative_eq;
use dem_analysis::{
    AnalysisError, CubeGrid, CubeSettings, KineticTemperature, MixingRow, Observable, Pressure,
    ProfileRow, SteadyStateSummary, Summary, ThermoRow, ThermoSettings, VelocityProfile,
    VelocityProfileAccumulator, Weighting, affine_speed, plane_averages, pressure,
    streaming_profile,
};
use dem_core::{
    ContactList, Domain, Grain, Grains, PairContact, Snapshot, Vec3, WallContact, WallSide,
};

fn two_grains() -> (Grains, Domain, ContactList) {
    let mut a = Grain::at_rest(1, 1, 0.5, 1.0, Vec3::new(1.0, 1.0, 1.45));
    a.velocity = Vec3::new(1.0, 2.0, 0.0);
    a.spin = Vec3::new(0.0, 0.0, 4.0);
    let mut b = Grain::at_rest(2, 4, 1.106, 4.12, Vec3::new(1.0, 1.0, 0.5));
    b.velocity = Vec3::new(-1.0, 0.0, 0.5);
    let grains = Grains::from_grains(&[a, b]);
    let domain = Domain::shear_cell(10.0, 10.0, 10.0, Vec3::new(2.0, 0.0, 0.0));
    let contacts = ContactList {
        pairs: vec![PairContact {
            i: 0,
            j: 1,
            branch: Vec3::new(0.0, 0.0, 0.95),
            overlap: 0.656,
            normal_force: Vec3::new(0.0, 0.0, 3.0),
            tangential_force: Vec3::new(-0.5, 0.0, 0.0),
        }],
        walls: vec![WallContact {
            grain: 1,
            side: WallSide::Bottom,
            branch: Vec3::new(0.0, 0.0, 0.5),
            overlap: 0.606,
            normal_force: Vec3::new(0.0, 0.0, 3.0),
            tangential_force: Vec3::new(0.5, 0.0, 0.0),
        }],
    };
    (grains, domain, contacts)
}

#[test]
fn thermo_row_by_hand() {
    let (grains, domain, contacts) = two_grains();
    let snapshot = Snapshot::new(12, 0.125, &grains, &domain, &contacts);
    let kn = 17e6;
    let settings = ThermoSettings {
        normal_stiffness: kn,
        layers: 1,
    };
    let row = ThermoRow::measure(&snapshot, &settings, 0.025).unwrap();
    let v = 1000.0;
    // σ_xx = 0, σ_zz = (0.95·3 + 0.5·3)/V, σ_xz = 0 (pair branch has no x), σ_zx from both.
    let szz = (0.95 * 3.0 + 0.5 * 3.0) / v;
    // one layer: v̄_x = 0; ½Σm v'² = ½(1·(1+4) + 4.12·(1+0.25)); ½Iω² = ½·0.4·1·0.25·16
    let e = 0.5 * (5.0 + 4.12 * 1.25) + 0.5 * 0.4 * 0.25 * 16.0;
    let t = e / (3.0 * 2.0);
    let pkin = 2.0 / v * t;
    // sums of a few O(1) products: 1e-14 relative
    assert_relative_eq!(row.szz_kn, szz / kn, max_relative = 1e-14);
    assert_relative_eq!(row.Pkin_kn, pkin / kn, max_relative = 1e-14);
    assert_relative_eq!(row.P_kn, (pkin + szz / 3.0) / kn, max_relative = 1e-14);
    assert_eq!(
        (row.sxx_kn, row.sxz_kn, row.sxy_kn, row.syz_kn),
        (0.0, 0.0, 0.0, 0.0)
    );
    assert_eq!((row.step, row.time, row.strain), (12, 0.125, 0.025));
    assert_eq!((row.contacts, row.wall_contacts), (1, 1));
    assert_relative_eq!(row.ke_rot, 0.5 * 0.4 * 0.25 * 16.0, max_relative = 1e-14);
    assert_relative_eq!(
        row.ke_trans,
        0.5 * (5.0 + 4.12 * 1.25),
        max_relative = 1e-14
    );
    assert_eq!(row.shear_stress_kn(), -row.sxz_kn);

    // The column names of the output file.
    let json = serde_json::to_value(row).unwrap();
    let keys: Vec<&str> = json
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    for k in [
        "step",
        "time",
        "strain",
        "P_kn",
        "Pkin_kn",
        "sxx_kn",
        "syy_kn",
        "szz_kn",
        "sxy_kn",
        "sxz_kn",
        "syz_kn",
        "contacts",
        "wall_contacts",
        "ke_trans",
        "ke_rot",
    ] {
        assert!(keys.contains(&k), "missing column {k}");
    }
    assert_eq!(keys.len(), 15);

    let p = Pressure { layers: 1 }.measure(&snapshot).unwrap();
    assert_relative_eq!(p.pressure, row.P_kn * kn, max_relative = 1e-14);
    assert_relative_eq!(
        p.stress.zx(),
        (0.95 * -0.5 + 0.5 * 0.5) / v,
        max_relative = 1e-14
    );
}

#[test]
fn profile_and_mixing_rows_serialize_with_their_column_names() {
    let row = ProfileRow {
        z_over_l: 0.25,
        vx_over_vaff: Some(0.1),
        samples: 3,
    };
    let json = serde_json::to_string(&row).unwrap();
    assert_eq!(json, r#"{"z_over_L":0.25,"vx_over_vaff":0.1,"samples":3}"#);
    let (grains, domain, contacts) = two_grains();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    let planes = plane_averages(
        &snapshot,
        &CubeSettings {
            side: 5.0,
            ..Default::default()
        },
    )
    .unwrap();
    let rows = MixingRow::from_planes(0, 0.0, &planes);
    // serde writes the fields in declaration order: the file's column order
    let json = serde_json::to_string(&rows[0]).unwrap();
    let columns = [
        "step",
        "strain",
        "plane_z",
        "delta_theta",
        "local_strain_rate",
        "coordination",
        "cubes",
    ];
    let positions: Vec<usize> = columns
        .iter()
        .map(|c| json.find(&format!("\"{c}\":")).unwrap())
        .collect();
    assert!(positions.windows(2).all(|w| w[0] < w[1]), "{json}");
    assert_eq!(serde_json::to_string(&Weighting::Mass).unwrap(), "\"mass\"");
    let summary = Summary::default();
    assert!(
        serde_json::to_string(&summary)
            .unwrap()
            .contains("\"weighting\":\"mass\"")
    );
}

#[test]
fn streaming_profile_and_velocity_profile() {
    let (grains, domain, contacts) = two_grains();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    // two layers of 5: both grains in the lower one
    assert_eq!(
        streaming_profile(&snapshot, 2).unwrap(),
        vec![Some(0.0), None]
    );
    let t2 = KineticTemperature { layers: 2 }.measure(&snapshot).unwrap();
    let t1 = KineticTemperature { layers: 1 }.measure(&snapshot).unwrap();
    assert_eq!((t1.layers, t2.layers), (1, 2));
    assert_eq!(t2.temperature, t1.temperature);
    assert_eq!(affine_speed(&snapshot).unwrap(), 2.0);
    let rows = VelocityProfile { layers: 2 }.measure(&snapshot).unwrap();
    assert_eq!(rows[0].vx_over_vaff, Some(0.0));
    assert_eq!(rows[0].samples, 2);
    assert_eq!(rows[1].vx_over_vaff, None);
    assert_eq!(rows[1].samples, 0);
}

#[test]
fn user_errors_are_reported() {
    let (grains, domain, contacts) = two_grains();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    assert!(matches!(
        pressure(&snapshot, 0),
        Err(AnalysisError::NoLayers { .. })
    ));
    assert!(matches!(
        VelocityProfileAccumulator::new(0),
        Err(AnalysisError::NoLayers { .. })
    ));
    let still = Domain::shear_cell(10.0, 10.0, 10.0, Vec3::zeros());
    let s = Snapshot::new(0, 0.0, &grains, &still, &contacts);
    assert_eq!(affine_speed(&s), Err(AnalysisError::InvalidWallSpeed(0.0)));
    let open = Domain::fully_periodic(Vec3::zeros(), Vec3::new(10.0, 10.0, 10.0));
    let s = Snapshot::new(0, 0.0, &grains, &open, &contacts);
    assert_eq!(affine_speed(&s), Err(AnalysisError::NoTopWall));
    let mut acc = VelocityProfileAccumulator::new(3).unwrap();
    assert!(acc.add(&s).is_err());
    assert_eq!(acc.snapshots(), 0);

    let mut broken = grains.clone();
    broken.velocity.pop();
    let s = Snapshot::new(0, 0.0, &broken, &domain, &contacts);
    assert!(matches!(
        pressure(&s, 2),
        Err(AnalysisError::InconsistentSnapshot(_))
    ));
    let flat = Domain::shear_cell(10.0, 0.0, 10.0, Vec3::zeros());
    let s = Snapshot::new(0, 0.0, &grains, &flat, &contacts);
    assert!(matches!(
        dem_analysis::stress_tensor(&s),
        Err(AnalysisError::InvalidDomain(_))
    ));
    let bad_kn = ThermoSettings {
        normal_stiffness: 0.0,
        layers: 2,
    };
    assert!(ThermoRow::measure(&snapshot, &bad_kn, 0.0).is_err());
}

#[test]
fn whole_cubes_with_round_off() {
    // L = 54 − 1e-12 still holds two cubes of 27; L = 80.9 holds two, not three.
    let d = Domain::shear_cell(54.0 - 1e-12, 80.9, 27.0, Vec3::zeros());
    let grid = CubeGrid::new(&d, 27.0).unwrap();
    assert_eq!(grid.counts, [2, 2, 1]);
    assert_eq!(grid.len(), 4);
    assert_eq!(grid.coordinates(grid.index(1, 1, 0)), [1, 1, 0]);
    assert_eq!(
        grid.lower_corner(grid.index(1, 0, 0)),
        Vec3::new(27.0, 0.0, 0.0)
    );
    // a position outside x (periodic) is wrapped first
    assert_eq!(
        grid.cube_of(&Vec3::new(-1.0, 1.0, 1.0), &d),
        Some(grid.index(1, 0, 0))
    );
    // the remainder slab along y is not sampled
    assert_eq!(grid.cube_of(&Vec3::new(1.0, 80.0, 1.0), &d), None);
}

#[test]
fn steady_state_summary_of_a_thermo_series() {
    // P/k_n relaxes from 3e-4 to 1e-4 over strain ~20, with a small alternation as noise;
    // shear stress τ = −σ_xz = 4e-5.
    let rows: Vec<ThermoRow> = (0..2000)
        .map(|k| {
            let strain = 0.5 * k as f64;
            let wiggle = if k % 2 == 0 { 1e-7 } else { -1e-7 };
            ThermoRow {
                step: k,
                time: k as f64,
                strain,
                P_kn: 1e-4 + 2e-4 * (-strain / 20.0).exp() + wiggle,
                Pkin_kn: 1e-6,
                sxx_kn: 0.0,
                syy_kn: 0.0,
                szz_kn: 1e-4,
                sxy_kn: 0.0,
                sxz_kn: -4e-5 + wiggle,
                syz_kn: 0.0,
                contacts: 10,
                wall_contacts: 2,
                ke_trans: 0.0,
                ke_rot: 0.0,
            }
        })
        .collect();
    let s = SteadyStateSummary::from_thermo(&rows, 300.0).unwrap();
    assert_eq!(s.pressure_kn.samples, 601);
    // the transient is e^-35 of the window; 601 samples leave one unpaired wiggle of 1e-7,
    // 1e-7/601 ≈ 2e-6 relative to the mean
    assert_relative_eq!(s.pressure_kn.mean, 1e-4, max_relative = 1e-5);
    assert_relative_eq!(s.shear_stress_kn.mean, 4e-5, max_relative = 1e-5);
    assert!(s.shear_stress_kn.error < 1e-8);
    assert_eq!(s.window_after_onset, Some(true));
    assert!(s.onset_strain.unwrap() < 699.5);
}

/// A thermo row at `strain` with pressure `p` and shear stress `tau` (over k_n).
fn thermo_row(k: u64, strain: f64, p: f64, tau: f64) -> ThermoRow {
    ThermoRow {
        step: k,
        time: k as f64,
        strain,
        P_kn: p,
        Pkin_kn: 1e-6,
        sxx_kn: 0.0,
        syy_kn: 0.0,
        szz_kn: p,
        sxy_kn: 0.0,
        sxz_kn: -tau,
        syz_kn: 0.0,
        contacts: 10,
        wall_contacts: 2,
        ke_trans: 0.0,
        ke_rot: 0.0,
    }
}

/// Uncorrelated noise in [-1, 1] (SplitMix64), so that the block errors can converge.
fn noise(k: u64) -> f64 {
    let mut z = k.wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
}

/// The verdict: a stationary series after a short transient is steady; one still
/// falling through its whole length (as a run stopped in its transient) is "not
/// steady", saying that the MSER onset is at its limit.
#[test]
fn steadiness_tells_a_stationary_series_from_a_falling_one() {
    let stationary: Vec<ThermoRow> = (0..3000u64)
        .map(|k| {
            let g = 0.1 * k as f64;
            let p = 1e-4 * (1.0 + 2.0 * (-g / 5.0).exp() + 0.02 * noise(k));
            thermo_row(k, g, p, 4e-5 * (1.0 + 0.02 * noise(k + 7_000)))
        })
        .collect();
    let s = SteadyStateSummary::from_thermo(&stationary, 100.0).unwrap();
    assert!(s.steadiness.steady, "{:?}", s.steadiness);
    assert!(s.steadiness.reasons.is_empty());

    let falling: Vec<ThermoRow> = (0..3000u64)
        .map(|k| {
            let g = 0.1 * k as f64;
            let p = 1e-4 * (3.0 * (-g / 200.0).exp() + 0.02 * noise(k));
            thermo_row(k, g, p, 4e-5 * (-g / 200.0).exp())
        })
        .collect();
    let s = SteadyStateSummary::from_thermo(&falling, 100.0).unwrap();
    assert!(!s.steadiness.steady, "{s:?}");
    assert!(
        s.steadiness
            .reasons
            .iter()
            .any(|r| r.contains("limit of its search")),
        "{:?}",
        s.steadiness.reasons
    );

    // too short for the onset test
    let short: Vec<ThermoRow> = (0..10u64)
        .map(|k| thermo_row(k, k as f64, 1e-4, 4e-5))
        .collect();
    let s = SteadyStateSummary::from_thermo(&short, 5.0).unwrap();
    assert!(!s.steadiness.steady);
    assert!(
        s.steadiness.reasons[0].contains("too few samples"),
        "{:?}",
        s.steadiness
    );
}
