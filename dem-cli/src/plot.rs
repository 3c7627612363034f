//! Figures as PNG files, drawn with plotters' pure-Rust bitmap backend and the shipped
//! DejaVu Sans font (no system font needed). DESIGN puts plots in dem-io; they live
//! here until dem-io's owner takes them.

use crate::post::{SteadyRow, SweepSummary};
use anyhow::{Context, Result};
use dem_analysis::{MixingRow, ProfileRow, RelaxationFit, ThermoRow};
use dem_core::{Domain, Grains};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::path::Path;
use std::sync::Once;

/// DejaVu Sans (license in `assets/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static FONT_ONCE: Once = Once::new();

const FAMILY: &str = "sans-serif";
const SIZE: (u32, u32) = (1000, 650);

fn init_font() {
    FONT_ONCE.call_once(|| {
        let _ = register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Colours of the grain types 1..=7 (then repeating).
const TYPE_COLOURS: [RGBColor; 7] = [
    RGBColor(230, 25, 75),
    RGBColor(245, 130, 48),
    RGBColor(255, 205, 0),
    RGBColor(60, 180, 75),
    RGBColor(0, 130, 200),
    RGBColor(145, 30, 180),
    RGBColor(90, 90, 90),
];

/// Colours of series.
const SERIES_COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn type_colour(t: u32) -> RGBColor {
    TYPE_COLOURS[(t.max(1) as usize - 1) % TYPE_COLOURS.len()]
}

/// A named series of points.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// The points.
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of a line.
    pub markers: bool,
}

fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return None;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1e-12)
    };
    Some((lo - pad, hi + pad))
}

/// A line chart with linear axes; nothing is drawn without points.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<bool> {
    init_font();
    let all = || series.iter().flat_map(|s| s.points.iter().copied());
    let (Some(xr), Some(yr)) = (range(all().map(|p| p.0)), range(all().map(|p| p.1))) else {
        return Ok(false);
    };
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FAMILY, 24))
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(95)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style((FAMILY, 16))
        .axis_desc_style((FAMILY, 18))
        .y_label_formatter(&|v| format_tick(*v))
        .x_label_formatter(&|v| format_tick(*v))
        .draw()?;
    for (k, s) in series.iter().enumerate() {
        let colour = SERIES_COLOURS[k % SERIES_COLOURS.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        if s.markers {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, colour.filled())))?
                .label(s.name.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
        } else {
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))?
                .label(s.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, 16))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(true)
}

fn format_tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
    }
}

/// The figures of one run, into `dir`: `stress.png`, `mixing.png`,
/// `local_strain_rate.png`, `coordination.png`, `profile.png`, `relaxation.png`.
#[allow(clippy::too_many_arguments)]
pub fn run_figures(
    dir: &Path,
    thermo: &[ThermoRow],
    mixing: &[MixingRow],
    profile: &[ProfileRow],
    relax: &[ThermoRow],
    relaxation: Option<&RelaxationFit>,
    t_col: f64,
    weighting: &str,
) -> Result<()> {
    let pick =
        |f: fn(&ThermoRow) -> f64| thermo.iter().map(|r| (r.strain, f(r))).collect::<Vec<_>>();
    line_chart(
        &dir.join("stress.png"),
        "Pressure and shear stress against strain",
        "shear strain γ",
        "stress / k_n",
        &[
            Series {
                name: "P/k_n".into(),
                points: pick(|r| r.P_kn),
                markers: false,
            },
            Series {
                name: "kinetic P/k_n".into(),
                points: pick(|r| r.Pkin_kn),
                markers: false,
            },
            Series {
                name: "τ/k_n = −σ_xz/k_n".into(),
                points: pick(|r| -r.sxz_kn),
                markers: false,
            },
        ],
    )?;
    let mut planes: Vec<f64> = mixing.iter().map(|r| r.plane_z).collect();
    planes.sort_by(f64::total_cmp);
    planes.dedup();
    let per_plane = |f: fn(&MixingRow) -> Option<f64>, scale: f64| -> Vec<Series> {
        planes
            .iter()
            .map(|&z| Series {
                name: format!("plane z = {z}"),
                points: mixing
                    .iter()
                    .filter(|r| r.plane_z == z)
                    .filter_map(|r| f(r).map(|v| (r.strain, v * scale)))
                    .collect(),
                markers: false,
            })
            .collect()
    };
    line_chart(
        &dir.join("mixing.png"),
        &format!("Mixing index per z-plane ({weighting} weighting; 0 = ideal mixing)"),
        "shear strain γ",
        "⟨δΘ⟩",
        &per_plane(|r| r.delta_theta, 1.0),
    )?;
    line_chart(
        &dir.join("local_strain_rate.png"),
        "Local strain rate per z-plane",
        "shear strain γ",
        "⟨γ_loc rate⟩ · t_col",
        &per_plane(|r| r.local_strain_rate, t_col),
    )?;
    line_chart(
        &dir.join("coordination.png"),
        "Coordination number per z-plane",
        "shear strain γ",
        "⟨n_c⟩ (pair contacts per grain)",
        &per_plane(|r| r.coordination, 1.0),
    )?;
    line_chart(
        &dir.join("profile.png"),
        "Velocity profile over the steady window",
        "z / L",
        "v_x / v_aff",
        &[
            Series {
                name: "simulation".into(),
                points: profile
                    .iter()
                    .filter_map(|r| r.vx_over_vaff.map(|v| (r.z_over_l, v)))
                    .collect(),
                markers: true,
            },
            Series {
                name: "affine: z/L".into(),
                points: vec![(0.0, 0.0), (1.0, 1.0)],
                markers: false,
            },
        ],
    )?;
    if !relax.is_empty() {
        let t0 = relax[0].time;
        let mut series = vec![Series {
            name: "P/k_n".into(),
            points: relax
                .iter()
                .map(|r| ((r.time - t0) / t_col, r.P_kn))
                .collect(),
            markers: true,
        }];
        if let Some(f) = relaxation {
            series.push(Series {
                name: format!("fit: t_col/τ_r = {:.3e}", f.rate_tcol),
                points: relax
                    .iter()
                    .map(|r| ((r.time - t0) / t_col, f.evaluate(r.time)))
                    .collect(),
                markers: false,
            });
        }
        line_chart(
            &dir.join("relaxation.png"),
            "Pressure relaxation after the shear stops",
            "t / t_col since the wall stopped",
            "P / k_n",
            &series,
        )?;
    }
    Ok(())
}

/// One data set of the rate figure: name, value of a row, its fits per box size.
type RateSet<'a> = (
    &'a str,
    fn(&SteadyRow) -> f64,
    &'a Vec<(f64, dem_analysis::PowerLawFit)>,
);

/// The rate dependence of a sweep: steady `P/k_n` and `τ/k_n` against `γ̇ t_col`
/// (log-log) with the fitted power laws.
pub fn rate_figure(path: &Path, rows: &[SteadyRow], fits: &SweepSummary) -> Result<bool> {
    init_font();
    let pos = |v: f64| v.is_finite() && v > 0.0;
    let xs: Vec<f64> = rows
        .iter()
        .map(|r| r.strain_rate_tcol)
        .filter(|v| pos(*v))
        .collect();
    let ys: Vec<f64> = rows
        .iter()
        .flat_map(|r| [r.P_kn, r.tau_kn])
        .filter(|v| pos(*v))
        .collect();
    let (Some(x0), Some(x1)) = (
        xs.iter().copied().reduce(f64::min),
        xs.iter().copied().reduce(f64::max),
    ) else {
        return Ok(false);
    };
    let (Some(y0), Some(y1)) = (
        ys.iter().copied().reduce(f64::min),
        ys.iter().copied().reduce(f64::max),
    ) else {
        return Ok(false);
    };
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Steady stresses against strain rate (Bagnold: A (γ̇ t_col)^b)",
            (FAMILY, 22),
        )
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(95)
        .build_cartesian_2d(
            (x0 / 2.0..x1 * 2.0).log_scale(),
            (y0 / 3.0..y1 * 3.0).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("γ̇ t_col")
        .y_desc("steady stress / k_n")
        .label_style((FAMILY, 16))
        .axis_desc_style((FAMILY, 18))
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;
    let sets: [RateSet<'_>; 2] = [
        ("P/k_n", |r| r.P_kn, &fits.bagnold_pressure),
        (
            "τ/k_n = −σ_xz/k_n",
            |r| r.tau_kn,
            &fits.bagnold_shear_stress,
        ),
    ];
    for (k, (name, f, fit)) in sets.into_iter().enumerate() {
        let colour = SERIES_COLOURS[k];
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| (r.strain_rate_tcol, f(r)))
            .filter(|p| pos(p.0) && pos(p.1))
            .collect();
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 5, colour.filled())))?
            .label(name.to_string())
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
        for (l, fit) in fit {
            let line: Vec<(f64, f64)> = (0..=50)
                .map(|i| {
                    let x = (x0 / 2.0) * (4.0 * x1 / x0).powf(i as f64 / 50.0);
                    (x, fit.evaluate(x))
                })
                .collect();
            chart
                .draw_series(LineSeries::new(line, colour.stroke_width(2)))?
                .label(format!(
                    "fit L = {l}: A = {:.3e}, b = {:.2} ± {:.2}",
                    fit.prefactor, fit.exponent, fit.exponent_error
                ))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, 15))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    root.present()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(true)
}

/// The configuration coloured by grain type: a side view (x–z, looking along y, with
/// the static bottom wall and the moving top wall) and a top view (x–y).
pub fn snapshot_figure(grains: &Grains, domain: &Domain, path: &Path, title: &str) -> Result<()> {
    init_font();
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let root = BitMapBackend::new(path, (1400, 760)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(&format!("Grains coloured by type — {title}"), (FAMILY, 24))?;
    let (left, right) = root.split_horizontally(700);
    let (lo, hi) = (domain.lo, domain.hi);
    // side view: far grains (large y) first
    let mut order: Vec<usize> = (0..grains.len()).collect();
    order.sort_by(|&a, &b| grains.position[b].y.total_cmp(&grains.position[a].y));
    panel(
        &left,
        grains,
        &order,
        "side view (x–z): bottom wall static, top wall moving +x",
        (lo.x, hi.x),
        (lo.z, hi.z),
        "x / d",
        "z / d",
        |p| (p.x, p.z),
        true,
    )?;
    // top view: low grains first
    order.sort_by(|&a, &b| grains.position[a].z.total_cmp(&grains.position[b].z));
    panel(
        &right,
        grains,
        &order,
        "top view (x–y)",
        (lo.x, hi.x),
        (lo.y, hi.y),
        "x / d",
        "y / d",
        |p| (p.x, p.y),
        false,
    )?;
    root.present()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    grains: &Grains,
    order: &[usize],
    caption: &str,
    xr: (f64, f64),
    yr: (f64, f64),
    x_label: &str,
    y_label: &str,
    project: impl Fn(&dem_core::Vec3) -> (f64, f64),
    walls: bool,
) -> Result<()> {
    let pad = if walls { 0.04 * (yr.1 - yr.0) } else { 0.0 };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 17))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(xr.0..xr.1, (yr.0 - pad)..(yr.1 + pad))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .draw()?;
    let (px, _) = chart.plotting_area().get_pixel_range();
    let scale = (px.end - px.start) as f64 / (xr.1 - xr.0);
    chart.draw_series(order.iter().map(|&i| {
        let r = (grains.radius[i] * scale).max(1.0) as u32;
        let c = type_colour(grains.grain_type[i]);
        Circle::new(project(&grains.position[i]), r, c.filled().stroke_width(0))
    }))?;
    chart.draw_series(order.iter().map(|&i| {
        let r = (grains.radius[i] * scale).max(1.0) as u32;
        Circle::new(
            project(&grains.position[i]),
            r,
            BLACK.mix(0.35).stroke_width(1),
        )
    }))?;
    if walls {
        for z in [yr.0, yr.1] {
            chart.draw_series(LineSeries::new(
                vec![(xr.0, z), (xr.1, z)],
                BLACK.stroke_width(4),
            ))?;
        }
    }
    let mut types: Vec<u32> = grains.grain_type.clone();
    types.sort_unstable();
    types.dedup();
    for t in types {
        let colour = type_colour(t);
        let d = grains
            .grain_type
            .iter()
            .position(|&g| g == t)
            .map(|i| 2.0 * grains.radius[i])
            .unwrap_or(0.0);
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())?
            .label(format!("type {t} (d = {d:.3})"))
            .legend(move |(x, y)| Circle::new((x + 8, y), 6, colour.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, 13))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}
