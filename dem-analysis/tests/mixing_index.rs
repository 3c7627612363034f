//! Mixing index `δΘ` on hand-built arrangements with known per-cube compositions, and the
//! coordination number per cube.

use approx::assert_relative_eq;
use dem_analysis::{
    AnalysisError, CubeSettings, MixingRow, Weighting, cube_analysis, mixing_index, plane_averages,
};
use dem_core::{ContactList, Domain, Grain, Grains, PairContact, Snapshot, Vec3};

/// Masses of the three types of the hand-built powder.
fn mass_of(t: u32) -> f64 {
    match t {
        1 => 1.0,
        2 => 3.0,
        _ => 2.0,
    }
}

fn grain(id: u64, t: u32, p: Vec3) -> Grain {
    Grain::at_rest(id, t, 0.5, mass_of(t), p)
}

/// Box 60³ (two whole cubes of 27 per axis, a 6-thick remainder slab):
/// cube (0,0,0): 3 × type 1, 1 × type 2; cube (1,0,0): 1 × type 1, 3 × type 2;
/// cube (0,1,1): 2 × type 3; the remainder (z = 57): 2 × type 3 (not sampled).
fn arrangement() -> (Grains, Domain) {
    let mut list = Vec::new();
    let mut put = |t: u32, p: Vec3| {
        let id = list.len() as u64;
        list.push(grain(id, t, p));
    };
    for k in 0..3 {
        put(1, Vec3::new(5.0 + k as f64, 5.0, 5.0));
    }
    put(2, Vec3::new(20.0, 20.0, 20.0));
    put(1, Vec3::new(30.0, 1.0, 1.0));
    for k in 0..3 {
        put(2, Vec3::new(40.0 + k as f64, 10.0, 26.0));
    }
    put(3, Vec3::new(1.0, 27.0, 27.0)); // on the lower faces: cube (0,1,1)
    put(3, Vec3::new(26.9, 53.9, 53.9));
    put(3, Vec3::new(10.0, 10.0, 57.0));
    put(3, Vec3::new(50.0, 50.0, 57.0));
    let domain = Domain::shear_cell(60.0, 60.0, 60.0, Vec3::new(1.0, 0.0, 0.0));
    (Grains::from_grains(&list), domain)
}

#[test]
fn hand_computed_mixing_index_both_weightings() {
    let (grains, domain) = arrangement();
    let contacts = ContactList::default();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    // Global: counts 4, 4, 4 (1/3 each); masses 4, 12, 8 of 24 (1/6, 1/2, 1/3). N_type = 3.
    // By number: cube A (3/4, 1/4, 0): (5/12 + 1/12 + 4/12)/3 = 5/18; cube B the same;
    //            cube C (0, 0, 1): (1/3 + 1/3 + 2/3)/3 = 4/9.
    // By mass:   cube A (1/2, 1/2, 0): (1/3 + 0 + 1/3)/3 = 2/9;
    //            cube B (1/10, 9/10, 0): (1/15 + 2/5 + 1/3)/3 = 4/15; cube C: 4/9.
    let expected = [
        (Weighting::Number, 5.0 / 18.0, 5.0 / 18.0, 4.0 / 9.0),
        (Weighting::Mass, 2.0 / 9.0, 4.0 / 15.0, 4.0 / 9.0),
    ];
    for (weighting, a, b, c) in expected {
        let settings = CubeSettings {
            weighting,
            ..CubeSettings::default()
        };
        let analysis = cube_analysis(&snapshot, &settings).unwrap();
        assert_eq!(analysis.grid.counts, [2, 2, 2]);
        assert_eq!(analysis.type_count(), 3);
        assert_eq!(analysis.unsampled_grains, 2);
        let at = |i, j, k| &analysis.cubes[analysis.grid.index(i, j, k)];
        // a few divisions and sums of O(1) fractions: 1e-14 relative
        assert_relative_eq!(at(0, 0, 0).mixing_index.unwrap(), a, max_relative = 1e-14);
        assert_relative_eq!(at(1, 0, 0).mixing_index.unwrap(), b, max_relative = 1e-14);
        assert_relative_eq!(at(0, 1, 1).mixing_index.unwrap(), c, max_relative = 1e-14);
        assert_eq!(at(0, 0, 0).grains, 4);
        assert_eq!(at(0, 1, 1).grains, 2);
        // empty cubes have no mixing index and are left out of the plane averages
        assert_eq!(at(1, 1, 1).mixing_index, None);
        let planes = analysis.plane_averages();
        assert_eq!(planes.len(), 2);
        assert_eq!(planes[0].plane_z, 0.0);
        assert_eq!(planes[1].plane_z, 27.0);
        assert_eq!((planes[0].cubes, planes[0].empty_cubes), (2, 2));
        assert_eq!((planes[1].cubes, planes[1].empty_cubes), (1, 3));
        assert_relative_eq!(
            planes[0].delta_theta.unwrap(),
            0.5 * (a + b),
            max_relative = 1e-14
        );
        assert_relative_eq!(planes[1].delta_theta.unwrap(), c, max_relative = 1e-14);
    }
}

#[test]
fn global_proportions_everywhere_give_zero() {
    // Every one of the 8 cubes holds 2 × type 1, 1 × type 2, 3 × type 3: δΘ = 0.
    let mut list = Vec::new();
    for c in 0..8 {
        let corner = Vec3::new((c & 1) as f64, ((c >> 1) & 1) as f64, (c >> 2) as f64) * 27.0;
        for (k, t) in [1, 1, 2, 3, 3, 3].into_iter().enumerate() {
            let id = list.len() as u64;
            list.push(grain(
                id,
                t,
                corner + Vec3::new(3.0 + 3.0 * k as f64, 13.0, 13.0),
            ));
        }
    }
    let grains = Grains::from_grains(&list);
    let domain = Domain::shear_cell(54.0, 54.0, 54.0, Vec3::new(1.0, 0.0, 0.0));
    let contacts = ContactList::default();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    for weighting in [Weighting::Mass, Weighting::Number] {
        let settings = CubeSettings {
            weighting,
            ..CubeSettings::default()
        };
        for plane in plane_averages(&snapshot, &settings).unwrap() {
            // the local and global fractions are the same ratios: round-off only
            assert!(plane.delta_theta.unwrap().abs() < 1e-15);
            assert_eq!(plane.cubes, 4);
        }
    }
}

#[test]
fn mixing_index_function() {
    // two types, global 1:1, local 3:1 → (1/4 + 1/4)/2
    assert_relative_eq!(
        mixing_index(&[3.0, 1.0], &[4.0, 4.0]).unwrap(),
        0.25,
        max_relative = 1e-15
    );
    assert_eq!(mixing_index(&[0.0, 0.0], &[4.0, 4.0]), None);
    assert_eq!(mixing_index(&[1.0], &[4.0, 4.0]), None);
    // fully segregated cube of one of N equally abundant types: 2 (N−1)/N²
    let n = 7;
    let mut local = vec![0.0; n];
    local[3] = 5.0;
    assert_relative_eq!(
        mixing_index(&local, &vec![1.0; n]).unwrap(),
        2.0 * (n as f64 - 1.0) / (n * n) as f64,
        max_relative = 1e-14
    );
}

#[test]
fn coordination_per_cube_and_for_dumps() {
    let (grains, domain) = arrangement();
    // grains 0..3 in cube A, 4..7 in cube B
    let pair = |i: u32, j: u32| PairContact {
        i,
        j,
        branch: Vec3::zeros(),
        overlap: 0.0,
        normal_force: Vec3::zeros(),
        tangential_force: Vec3::zeros(),
    };
    let contacts = ContactList {
        pairs: vec![pair(0, 1), pair(1, 2), pair(3, 4)],
        walls: vec![],
    };
    let snapshot = Snapshot::new(7, 0.5, &grains, &domain, &contacts);
    let analysis = cube_analysis(&snapshot, &CubeSettings::default()).unwrap();
    let at = |i, j, k| &analysis.cubes[analysis.grid.index(i, j, k)];
    // cube A: contacts per grain 1, 2, 1, 1 → 5/4; cube B: 1, 0, 0, 0 → 1/4; cube C: 0
    assert_eq!(at(0, 0, 0).coordination, Some(1.25));
    assert_eq!(at(1, 0, 0).coordination, Some(0.25));
    assert_eq!(at(0, 1, 1).coordination, Some(0.0));
    assert_eq!(at(1, 1, 1).coordination, None);
    let planes = analysis.plane_averages();
    assert_eq!(planes[0].coordination, Some(0.75));
    let rows = MixingRow::from_planes(7, 1.5, &planes);
    assert_eq!(rows.len(), 2);
    assert_eq!((rows[1].step, rows[1].plane_z, rows[1].cubes), (7, 27.0, 1));

    // A dump carries no contacts: coordination is None, the rest is unchanged.
    let dump = CubeSettings::for_dump(27.0, Weighting::Mass);
    let planes_dump = plane_averages(&snapshot, &dump).unwrap();
    assert!(planes_dump.iter().all(|p| p.coordination.is_none()));
    assert_eq!(planes_dump[0].delta_theta, planes[0].delta_theta);

    // A contact naming a missing grain is reported, not a panic.
    let bad = ContactList {
        pairs: vec![pair(0, 99)],
        walls: vec![],
    };
    let snapshot = Snapshot::new(7, 0.5, &grains, &domain, &bad);
    assert!(matches!(
        cube_analysis(&snapshot, &CubeSettings::default()),
        Err(AnalysisError::InconsistentSnapshot(_))
    ));
}

#[test]
fn cube_larger_than_box_is_an_error() {
    let (grains, _) = arrangement();
    let domain = Domain::shear_cell(60.0, 20.0, 60.0, Vec3::zeros());
    let contacts = ContactList::default();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    let err = cube_analysis(&snapshot, &CubeSettings::default()).unwrap_err();
    assert_eq!(
        err,
        AnalysisError::CubeLargerThanBox {
            side: 27.0,
            axis: "y",
            length: 20.0
        }
    );
    assert!(err.to_string().contains("larger than the box along y"));
    for side in [0.0, -1.0, f64::NAN] {
        let s = CubeSettings {
            side,
            ..CubeSettings::default()
        };
        assert!(matches!(
            cube_analysis(&snapshot, &s),
            Err(AnalysisError::InvalidCubeSide(_))
        ));
    }
}

/// Cubes far below a grain's size are refused before their arrays are allocated (a
/// side of 1e-3 in a box of 60 would be 1.3e14 cubes), naming the smallest side allowed.
#[test]
fn too_many_cubes_is_an_error_not_an_allocation() {
    let (grains, _) = arrangement();
    let domain = Domain::shear_cell(60.0, 60.0, 60.0, Vec3::zeros());
    let contacts = ContactList::default();
    let snapshot = Snapshot::new(0, 0.0, &grains, &domain, &contacts);
    for side in [1e-3, 0.1] {
        let s = CubeSettings {
            side,
            ..CubeSettings::default()
        };
        let err = cube_analysis(&snapshot, &s).unwrap_err();
        assert!(
            matches!(err, AnalysisError::TooManyCubes { cubes, .. } if cubes > dem_analysis::cubes::MAX_CUBES),
            "{err}"
        );
        assert!(
            err.to_string().contains("must be at least about 0.234"),
            "{err}"
        );
    }
    // just inside the limit: 256 cubes per edge
    let s = CubeSettings {
        side: 60.0 / 256.0,
        ..CubeSettings::default()
    };
    assert!(cube_analysis(&snapshot, &s).is_ok());
}
