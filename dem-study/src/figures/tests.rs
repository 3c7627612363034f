//! Tests of the run and rate figures; the PNG helpers are shared with the snapshot's
//! tests.

use super::*;
use dem_analysis::{RelaxationSettings, power_law_fit, relaxation_fit};

/// Decodes the PNG at `path` into its size and RGB pixels.
pub(super) fn decode_rgb(path: &Path) -> ((u32, u32), Vec<u8>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut png = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut rgb = vec![0; png.output_buffer_size()];
    let frame = png.next_frame(&mut rgb).unwrap();
    let format = (frame.color_type, frame.bit_depth);
    assert_eq!(format, (png::ColorType::Rgb, png::BitDepth::Eight));
    rgb.truncate(frame.buffer_size());
    ((frame.width, frame.height), rgb)
}

/// Asserts a decodable PNG of `size` at `path` with at least one pixel not white.
pub(super) fn assert_png(path: &Path, size: (u32, u32)) {
    let (got, pixels) = decode_rgb(path);
    assert_eq!(got, size, "{}", path.display());
    assert!(
        pixels.iter().any(|&b| b != 255),
        "{} is blank",
        path.display()
    );
}

fn thermo(step: u64, time: f64, strain: f64, p: f64) -> ThermoRow {
    ThermoRow {
        step,
        time,
        strain,
        P_kn: p,
        Pkin_kn: 1e-3 * p,
        sxx_kn: p,
        syy_kn: p,
        szz_kn: p,
        sxy_kn: 0.0,
        sxz_kn: -0.3 * p,
        syz_kn: 0.0,
        contacts: 100,
        wall_contacts: 10,
        ke_trans: 1.0,
        ke_rot: 0.1,
    }
}

#[test]
fn run_figures_writes_every_figure() {
    let dir = tempfile::tempdir().unwrap();
    let t_col = 2.4254e-4;
    let thermo_rows: Vec<ThermoRow> = (0..40)
        .map(|i| {
            let g = i as f64 * 0.01;
            thermo(i * 10, i as f64 * 0.1, g, 1e-3 * (1.0 + (-g * 20.0).exp()))
        })
        .collect();
    let mixing: Vec<MixingRow> = (0..40)
        .flat_map(|i| {
            [6.0, 12.0].map(|z| MixingRow {
                step: i * 10,
                strain: i as f64 * 0.01,
                plane_z: z,
                delta_theta: Some(1.0 / (1.0 + i as f64)),
                local_strain_rate: Some(10.0 + z),
                coordination: (i % 7 != 3).then_some(4.0 + z / 12.0),
                cubes: 4,
            })
        })
        .collect();
    let profile: Vec<ProfileRow> = (0..6)
        .map(|k| ProfileRow {
            z_over_l: (k as f64 + 0.5) / 6.0,
            vx_over_vaff: (k != 2).then_some((k as f64 + 0.5) / 6.0),
            samples: 100,
        })
        .collect();
    let relax: Vec<ThermoRow> = (0..20)
        .map(|i| {
            let t = 10.0 + i as f64 * 10.0 * t_col;
            thermo(1000 + i, t, 0.4, 1e-3 * (1.0 + (-(i as f64) / 5.0).exp()))
        })
        .collect();
    let times: Vec<f64> = relax.iter().map(|r| r.time).collect();
    let p: Vec<f64> = relax.iter().map(|r| r.P_kn).collect();
    let settings = RelaxationSettings {
        collision_time: t_col,
        model: dem_analysis::RelaxationModel::WithOffset,
        ..RelaxationSettings::default()
    };
    let fit = relaxation_fit(&times, &p, None, &settings).unwrap();
    let figures = run_figures(
        dir.path(),
        &RunData {
            thermo: &thermo_rows,
            mixing: &mixing,
            profile: &profile,
            relax: &relax,
            energy: &[],
            walls: &[],
            fields: None,
            wall_speed: 1.0,
            strain_rate: 1.0,
            gap: 1.0,
            pressure_target_kn: None,
            relaxation: Some(&fit),
            t_col,
            weighting: "mass",
            steady: true,
        },
    )
    .unwrap();
    assert!(figures.skipped.is_empty(), "{:?}", figures.skipped);
    let names = [
        "stress",
        "mixing",
        "local_strain_rate",
        "coordination",
        "profile",
        "relaxation",
    ];
    assert_eq!(figures.written.len(), names.len());
    for name in names {
        let path = dir.path().join(format!("{name}.png"));
        assert!(figures.written.contains(&path), "{name} not listed");
        assert_png(&path, CHART_SIZE);
    }
}

#[test]
fn run_figures_without_data_skips_with_reasons() {
    let dir = tempfile::tempdir().unwrap();
    // a profile with no finite layer, NaN stresses, nothing else
    let profile = [ProfileRow {
        z_over_l: 0.5,
        vx_over_vaff: None,
        samples: 0,
    }];
    let thermo_rows = [thermo(0, 0.0, f64::NAN, f64::NAN)];
    let figures = run_figures(
        dir.path(),
        &RunData {
            thermo: &thermo_rows,
            mixing: &[],
            profile: &profile,
            relax: &[],
            energy: &[],
            walls: &[],
            fields: None,
            wall_speed: 1.0,
            strain_rate: 1.0,
            gap: 1.0,
            pressure_target_kn: None,
            relaxation: None,
            t_col: 1.0,
            weighting: "number",
            steady: false,
        },
    )
    .unwrap();
    assert!(figures.written.is_empty(), "{:?}", figures.written);
    // stress, three per-plane figures, profile; no relaxation was run
    assert_eq!(figures.skipped.len(), 5, "{:?}", figures.skipped);
    assert!(figures.skipped.iter().all(PlotError::is_no_data));
    assert!(
        figures
            .skipped
            .iter()
            .any(|e| e.path().ends_with("profile.png") && e.to_string().contains("v_x / v_aff")),
        "{:?}",
        figures.skipped
    );
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn rate_figure_draws_points_and_fits() {
    let dir = tempfile::tempdir().unwrap();
    let rates = [1e-3, 3e-3, 1e-2, 3e-2];
    let points: Vec<RatePoint> = rates
        .iter()
        .map(|&r| RatePoint {
            strain_rate_tcol: r,
            pressure_kn: 2.0 * r * r,
            shear_stress_kn: 0.5 * r * r,
        })
        .collect();
    let fit = |f: fn(&RatePoint) -> f64| {
        let y: Vec<f64> = points.iter().map(f).collect();
        power_law_fit(&rates, &y, None).unwrap()
    };
    let p = fit(|r| r.pressure_kn);
    assert!((p.exponent - 2.0).abs() < 1e-9);
    let path = dir.path().join("rate.png");
    rate_figure(
        &path,
        &points,
        &[(12.0, p)],
        &[(12.0, fit(|r| r.shear_stress_kn))],
    )
    .unwrap();
    assert_png(&path, CHART_SIZE);
    // a point below zero or NaN is left out, not an error
    let mut odd = points.clone();
    odd.push(RatePoint {
        strain_rate_tcol: f64::NAN,
        pressure_kn: -1.0,
        shear_stress_kn: 0.0,
    });
    let path = dir.path().join("odd.png");
    rate_figure(&path, &odd, &[], &[]).unwrap();
    assert_png(&path, CHART_SIZE);
}

#[test]
fn rate_figure_without_positive_values_is_no_data() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rate.png");
    let err = rate_figure(&path, &[], &[], &[]).unwrap_err();
    assert!(err.is_no_data(), "{err}");
    let negative = [RatePoint {
        strain_rate_tcol: 1e-3,
        pressure_kn: -1.0,
        shear_stress_kn: f64::NAN,
    }];
    let err = rate_figure(&path, &negative, &[], &[]).unwrap_err();
    assert!(err.is_no_data(), "{err}");
    assert!(err.to_string().contains("stress"), "{err}");
    assert!(!path.exists());
}
