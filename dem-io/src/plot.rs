//! Figures as PNG files, drawn with plotters' pure-Rust bitmap backend and the shipped
//! DejaVu Sans font (no system font needed; license in `assets/DejaVuSans-LICENSE.txt`).
//!
//! - [`line_chart`]: any set of named `(x, y)` series on linear axes;
//! - [`run_figures`]: the figures of one run (stresses, mixing index, local strain rate
//!   and coordination per z-plane against strain, the steady velocity profile, the
//!   pressure relaxation) from dem-analysis's rows;
//! - [`rate_figure`]: steady `P/k_n` and `τ/k_n` against `γ̇ t_col` (log-log) with the
//!   fitted power laws;
//! - [`snapshot_figure`]: the configuration coloured by grain type, cut through: a side
//!   view (x–z) and the planes next to the bottom and top walls (x–y), each grain cut
//!   by a panel's plane drawn as its cross-section ([`section_discs`]).
//!
//! Points that are not finite are left out. A figure with nothing left to draw is not
//! written and gives [`PlotError::NoData`]; a box that cannot be drawn gives
//! [`PlotError::InvalidInput`]; nothing here panics on the data it is given.
//!
//! ```
//! use dem_io::plot::{PlotError, Series, line_chart};
//!
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("parabola.png");
//! let series = [Series {
//!     name: "y = x²".into(),
//!     points: (0..=20).map(|i| (i as f64, (i * i) as f64)).collect(),
//!     markers: false,
//! }];
//! line_chart(&path, "A parabola", "x", "y", &series)?;
//! assert!(path.exists());
//!
//! // nothing finite to draw: a clear error, and no file
//! let empty = [Series { name: "NaN".into(), points: vec![(f64::NAN, 1.0)], markers: true }];
//! let err = line_chart(&dir.path().join("empty.png"), "Empty", "x", "y", &empty);
//! assert!(matches!(err, Err(PlotError::NoData { .. })));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use dem_analysis::{MixingRow, PowerLawFit, ProfileRow, RelaxationFit, ThermoRow};
use dem_core::{Domain, Grains, Vec3, WallSide};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};
use std::path::{Path, PathBuf};
use std::sync::Once;

/// DejaVu Sans (license in `assets/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static FONT_ONCE: Once = Once::new();

const FAMILY: &str = "sans-serif";

/// Width and height in pixels of the charts ([`line_chart`], [`run_figures`],
/// [`rate_figure`]).
pub const CHART_SIZE: (u32, u32) = (1000, 650);

/// Why a figure was not written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Nothing to draw: no finite point (on a log axis: no finite positive point).
    /// No file is written.
    #[error("{}: nothing to draw: {what}", path.display())]
    NoData {
        /// The figure that was not written.
        path: PathBuf,
        /// What was missing.
        what: String,
    },
    /// The data cannot be drawn (a box of zero or non-finite extent, values spanning
    /// more than a float can hold).
    #[error("{}: cannot draw {what}", path.display())]
    InvalidInput {
        /// The figure that was not written.
        path: PathBuf,
        /// What was wrong with the data.
        what: String,
    },
    /// The folder of the figure could not be created.
    #[error("cannot create the folder {} for figures: {source}", path.display())]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Drawing failed (font, backend).
    #[error("cannot draw {}: {source}", path.display())]
    Draw {
        /// The figure.
        path: PathBuf,
        /// The cause, from plotters.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The PNG file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The figure.
        path: PathBuf,
        /// The cause, from plotters' PNG encoder.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl PlotError {
    /// Whether the figure was left out for want of data ([`PlotError::NoData`]), as
    /// opposed to a failure to draw or write it.
    pub fn is_no_data(&self) -> bool {
        matches!(self, PlotError::NoData { .. })
    }

    /// The figure this error is about.
    pub fn path(&self) -> &Path {
        match self {
            PlotError::NoData { path, .. }
            | PlotError::InvalidInput { path, .. }
            | PlotError::CreateDir { path, .. }
            | PlotError::Draw { path, .. }
            | PlotError::Write { path, .. } => path,
        }
    }
}

/// What plotters' drawing calls return on the bitmap backend (its error type does not
/// depend on the backend's lifetime).
type Drawn = DrawResult<(), BitMapBackend<'static>>;

fn init_font() {
    FONT_ONCE.call_once(|| {
        // a failure shows as a font error on the first text drawn
        let _ = register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Creates the parent folder of `path`.
fn create_parent(path: &Path) -> Result<(), PlotError> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
                path: dir.to_path_buf(),
                source,
            })
        }
        _ => Ok(()),
    }
}

/// Opens a bitmap of `size` at `path`, draws into it with `draw` and writes the PNG.
fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Drawn,
) -> Result<(), PlotError> {
    init_font();
    create_parent(path)?;
    let root = BitMapBackend::new(path, size).into_drawing_area();
    draw(&root).map_err(|e| PlotError::Draw {
        path: path.to_path_buf(),
        source: Box::new(e),
    })?;
    root.present().map_err(|e| PlotError::Write {
        path: path.to_path_buf(),
        source: Box::new(e),
    })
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
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// The points `(x, y)`; those with a coordinate that is not finite are left out.
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of a line.
    pub markers: bool,
}

/// The padded range of the finite `values`: `Err(true)` when there is none, `Err(false)`
/// when their span is not finite.
fn range(values: impl Iterator<Item = f64>) -> Result<(f64, f64), bool> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return Err(true);
    }
    let span = hi - lo;
    if !span.is_finite() {
        return Err(false);
    }
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        0.5 * lo.abs().max(1e-12)
    };
    let (a, b) = (lo - pad, hi + pad);
    if a.is_finite() && b.is_finite() && b - a > 0.0 && (b - a).is_finite() {
        Ok((a, b))
    } else {
        Err(false)
    }
}

/// A line chart with linear axes, written to `path` as a PNG of [`CHART_SIZE`].
///
/// Points with a coordinate that is not finite are left out; with no point left in
/// any series the file is not written and the error is [`PlotError::NoData`].
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), PlotError> {
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let all = || {
        series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(finite)
    };
    let axis = |r: Result<(f64, f64), bool>, axis: &str| {
        r.map_err(|empty| {
            if empty {
                PlotError::NoData {
                    path: path.to_path_buf(),
                    what: format!("no finite point in any of {} series", series.len()),
                }
            } else {
                PlotError::InvalidInput {
                    path: path.to_path_buf(),
                    what: format!("{axis} values whose range is not finite"),
                }
            }
        })
    };
    let xr = axis(range(all().map(|p| p.0)), "x")?;
    let yr = axis(range(all().map(|p| p.1)), "y")?;
    render(path, CHART_SIZE, |root| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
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
            let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(finite).collect();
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
        Ok(())
    })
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

/// The rows of one run that [`run_figures`] draws.
#[derive(Debug, Clone, Copy)]
pub struct RunData<'a> {
    /// The thermo series of the shear (pressure, kinetic pressure, `σ_xz` against `γ`).
    pub thermo: &'a [ThermoRow],
    /// The per-plane mixing rows (`⟨δΘ⟩`, `⟨γ̇_loc⟩`, `⟨n_c⟩` against `γ`).
    pub mixing: &'a [MixingRow],
    /// The steady velocity profile.
    pub profile: &'a [ProfileRow],
    /// The thermo series of the relaxation after the shear stops (empty: none ran).
    pub relax: &'a [ThermoRow],
    /// The fit of the relaxation, drawn over its points.
    pub relaxation: Option<&'a RelaxationFit>,
    /// The collision time `t_col`, unit of the local strain rate and relaxation time.
    pub t_col: f64,
    /// Name of the mixing index's weighting, for the title.
    pub weighting: &'a str,
}

/// The figures [`run_figures`] wrote and those it left out for want of data.
#[derive(Debug, Default)]
pub struct Figures {
    /// The PNG files written.
    pub written: Vec<PathBuf>,
    /// The figures not written because they had nothing to draw (each a
    /// [`PlotError::NoData`] naming the file).
    pub skipped: Vec<PlotError>,
}

impl Figures {
    fn record(&mut self, path: PathBuf, result: Result<(), PlotError>) -> Result<(), PlotError> {
        match result {
            Ok(()) => self.written.push(path),
            Err(e) if e.is_no_data() => self.skipped.push(e),
            Err(e) => return Err(e),
        }
        Ok(())
    }
}

/// The figures of one run, into `dir`: `stress.png`, `mixing.png`,
/// `local_strain_rate.png`, `coordination.png`, `profile.png` and, when
/// [`RunData::relax`] has rows, `relaxation.png`.
///
/// A figure with nothing to draw is left out and listed in [`Figures::skipped`]; any
/// other failure is the error.
pub fn run_figures(dir: &Path, data: &RunData<'_>) -> Result<Figures, PlotError> {
    let mut figures = Figures::default();
    let pick = |f: fn(&ThermoRow) -> f64| {
        data.thermo
            .iter()
            .map(|r| (r.strain, f(r)))
            .collect::<Vec<_>>()
    };
    let path = dir.join("stress.png");
    let result = line_chart(
        &path,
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
    );
    figures.record(path, result)?;
    let mut planes: Vec<f64> = data
        .mixing
        .iter()
        .map(|r| r.plane_z)
        .filter(|z| z.is_finite())
        .collect();
    planes.sort_by(f64::total_cmp);
    planes.dedup();
    let per_plane = |f: fn(&MixingRow) -> Option<f64>, scale: f64| -> Vec<Series> {
        planes
            .iter()
            .map(|&z| Series {
                name: format!("plane z = {z}"),
                points: data
                    .mixing
                    .iter()
                    .filter(|r| r.plane_z == z)
                    .filter_map(|r| f(r).map(|v| (r.strain, v * scale)))
                    .collect(),
                markers: false,
            })
            .collect()
    };
    let planes_figures: [(&str, String, &str, Vec<Series>); 3] = [
        (
            "mixing.png",
            format!(
                "Mixing index per z-plane ({} weighting; 0 = ideal mixing)",
                data.weighting
            ),
            "⟨δΘ⟩",
            per_plane(|r| r.delta_theta, 1.0),
        ),
        (
            "local_strain_rate.png",
            "Local strain rate per z-plane".into(),
            "⟨γ_loc rate⟩ · t_col",
            per_plane(|r| r.local_strain_rate, data.t_col),
        ),
        (
            "coordination.png",
            "Coordination number per z-plane".into(),
            "⟨n_c⟩ (pair contacts per grain)",
            per_plane(|r| r.coordination, 1.0),
        ),
    ];
    for (file, title, y_label, series) in planes_figures {
        let path = dir.join(file);
        let result = line_chart(&path, &title, "shear strain γ", y_label, &series);
        figures.record(path, result)?;
    }
    let path = dir.join("profile.png");
    let simulation: Vec<(f64, f64)> = data
        .profile
        .iter()
        .filter_map(|r| r.vx_over_vaff.map(|v| (r.z_over_l, v)))
        .collect();
    // the affine line alone is no figure
    let result = if simulation
        .iter()
        .any(|p| p.0.is_finite() && p.1.is_finite())
    {
        line_chart(
            &path,
            "Velocity profile over the steady window",
            "z / L",
            "v_x / v_aff",
            &[
                Series {
                    name: "simulation".into(),
                    points: simulation,
                    markers: true,
                },
                Series {
                    name: "affine: z/L".into(),
                    points: vec![(0.0, 0.0), (1.0, 1.0)],
                    markers: false,
                },
            ],
        )
    } else {
        Err(PlotError::NoData {
            path: path.clone(),
            what: format!(
                "no layer with a finite v_x / v_aff among {} profile rows",
                data.profile.len()
            ),
        })
    };
    figures.record(path, result)?;
    if let Some(first) = data.relax.first() {
        let t0 = first.time;
        let t_col = data.t_col;
        let mut series = vec![Series {
            name: "P/k_n".into(),
            points: data
                .relax
                .iter()
                .map(|r| ((r.time - t0) / t_col, r.P_kn))
                .collect(),
            markers: true,
        }];
        if let Some(f) = data.relaxation {
            series.push(Series {
                name: format!("fit: t_col/τ_r = {:.3e}", f.rate_tcol),
                points: data
                    .relax
                    .iter()
                    .map(|r| ((r.time - t0) / t_col, f.evaluate(r.time)))
                    .collect(),
                markers: false,
            });
        }
        let path = dir.join("relaxation.png");
        let result = line_chart(
            &path,
            "Pressure relaxation after the shear stops",
            "t / t_col since the wall stopped",
            "P / k_n",
            &series,
        );
        figures.record(path, result)?;
    }
    Ok(figures)
}

/// One point of the rate figure: the steady stresses of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RatePoint {
    /// `γ̇ t_col` of the run.
    pub strain_rate_tcol: f64,
    /// Steady `P/k_n`.
    pub pressure_kn: f64,
    /// Steady `τ/k_n = −σ_xz/k_n`.
    pub shear_stress_kn: f64,
}

/// The rate dependence of a sweep, written to `path` as a PNG of [`CHART_SIZE`]:
/// steady `P/k_n` and `τ/k_n` against `γ̇ t_col` (log-log) as markers, with the
/// power-law fits `A (γ̇ t_col)^b` given per box size `L` as `(L, fit)`.
///
/// Only finite positive values can sit on the log axes; with none the file is not
/// written and the error is [`PlotError::NoData`].
pub fn rate_figure(
    path: &Path,
    points: &[RatePoint],
    pressure_fits: &[(f64, PowerLawFit)],
    shear_stress_fits: &[(f64, PowerLawFit)],
) -> Result<(), PlotError> {
    let pos = |v: f64| v.is_finite() && v > 0.0;
    let no_data = |what: &str| PlotError::NoData {
        path: path.to_path_buf(),
        what: format!("{what} among {} points (log axes)", points.len()),
    };
    let xs = points
        .iter()
        .map(|r| r.strain_rate_tcol)
        .filter(|v| pos(*v));
    let (Some(x0), Some(x1)) = (xs.clone().reduce(f64::min), xs.reduce(f64::max)) else {
        return Err(no_data("no finite positive γ̇ t_col"));
    };
    let ys = points
        .iter()
        .filter(|r| pos(r.strain_rate_tcol))
        .flat_map(|r| [r.pressure_kn, r.shear_stress_kn])
        .filter(|v| pos(*v));
    let (Some(y0), Some(y1)) = (ys.clone().reduce(f64::min), ys.reduce(f64::max)) else {
        return Err(no_data("no finite positive stress"));
    };
    let (xa, xb) = (x0 / 2.0, x1 * 2.0);
    let (ya, yb) = (y0 / 3.0, y1 * 3.0);
    if ![xa, xb, ya, yb].into_iter().all(pos) {
        return Err(PlotError::InvalidInput {
            path: path.to_path_buf(),
            what: "values too close to the limits of a float for log axes".into(),
        });
    }
    render(path, CHART_SIZE, |root| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(
                "Steady stresses against strain rate (Bagnold: A (γ̇ t_col)^b)",
                (FAMILY, 22),
            )
            .margin(20)
            .x_label_area_size(55)
            .y_label_area_size(95)
            .build_cartesian_2d((xa..xb).log_scale(), (ya..yb).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("γ̇ t_col")
            .y_desc("steady stress / k_n")
            .label_style((FAMILY, 16))
            .axis_desc_style((FAMILY, 18))
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        type Pick = fn(&RatePoint) -> f64;
        type Fits<'f> = &'f [(f64, PowerLawFit)];
        let sets: [(&str, Pick, Fits<'_>); 2] = [
            ("P/k_n", |r| r.pressure_kn, pressure_fits),
            (
                "τ/k_n = −σ_xz/k_n",
                |r| r.shear_stress_kn,
                shear_stress_fits,
            ),
        ];
        for (k, (name, f, fits)) in sets.into_iter().enumerate() {
            let colour = SERIES_COLOURS[k];
            let pts: Vec<(f64, f64)> = points
                .iter()
                .map(|r| (r.strain_rate_tcol, f(r)))
                .filter(|p| pos(p.0) && pos(p.1))
                .collect();
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 5, colour.filled())))?
                .label(name.to_string())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
            for (l, fit) in fits {
                let line: Vec<(f64, f64)> = (0..=50)
                    .map(|i| {
                        let x = xa * (xb / xa).powf(f64::from(i) / 50.0);
                        (x, fit.evaluate(x))
                    })
                    .filter(|p| pos(p.0) && pos(p.1))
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
        Ok(())
    })
}

/// The configuration coloured by grain type, the paper's snapshot figure, written to
/// `path` as a PNG of [`snapshot_size`]: three cuts through the packing, each grain
/// that a plane cuts drawn as its cross-section disc (radius `sqrt(R² − δ²)` at a
/// distance `δ` of its centre from the plane, periodic axes taken into account):
///
/// - a side view (x–z) cut by the plane `y = y_mid` through the middle of the box, with
///   the static bottom wall and the moving top wall;
/// - the bottom and top planes (x–y) at `z = z_bottom + c` and `z = z_top − c`, `c` the
///   smallest grain radius (so that every grain touching a wall is cut), see
///   [`snapshot_planes`].
///
/// The panels keep the box's aspect ratio and are laid out (in a row, stacked, or the
/// side view above the two planes) to draw the grains as large as the canvas allows;
/// the discs are clipped to their panel, periodic images included, and a legend maps
/// the colours to the grain types. Grains with a position or radius that is not
/// finite or a radius that is not positive are left out; no grain at all gives the
/// three empty panels. A box with an axis of zero or non-finite extent is
/// [`PlotError::InvalidInput`].
pub fn snapshot_figure(
    grains: &Grains,
    domain: &Domain,
    path: &Path,
    title: &str,
) -> Result<(), PlotError> {
    let (lo, hi) = (domain.lo, domain.hi);
    for (axis, a, b) in [("x", lo.x, hi.x), ("y", lo.y, hi.y), ("z", lo.z, hi.z)] {
        if !(a.is_finite() && b.is_finite() && b > a && (b - a).is_finite()) {
            return Err(PlotError::InvalidInput {
                path: path.to_path_buf(),
                what: format!("a box whose {axis} extent [{a}, {b}] is empty or not finite"),
            });
        }
    }
    let layout = snapshot_layout(domain.lengths());
    let planes = snapshot_planes(grains, domain);
    let (z_bottom, z_top) = wall_heights(domain);
    let sections = [
        (
            section_discs(grains, domain, SectionAxis::Y, planes.side_y),
            format!("side view (x–z), cut at y = {:.2}", planes.side_y),
            ("x / d", "z / d"),
            SectionAxis::Y,
        ),
        (
            section_discs(grains, domain, SectionAxis::Z, planes.bottom_z),
            format!(
                "bottom plane (x–y), z = {:.2} ({:.2} above the wall)",
                planes.bottom_z,
                planes.bottom_z - z_bottom
            ),
            ("x / d", "y / d"),
            SectionAxis::Z,
        ),
        (
            section_discs(grains, domain, SectionAxis::Z, planes.top_z),
            format!(
                "top plane (x–y), z = {:.2} ({:.2} below the wall)",
                planes.top_z,
                z_top - planes.top_z
            ),
            ("x / d", "y / d"),
            SectionAxis::Z,
        ),
    ];
    // one legend entry per type: its diameter (that of its first grain)
    let mut types: Vec<(u32, f64)> = Vec::new();
    for i in drawable_grains(grains) {
        let t = grains.grain_type[i];
        if !types.iter().any(|&(s, _)| s == t) {
            types.push((t, 2.0 * grains.radius[i]));
        }
    }
    types.sort_by_key(|&(t, _)| t);
    let total = drawable_grains(grains).count();
    render(path, layout.size, |root| {
        root.fill(&WHITE)?;
        let centre = |size| {
            TextStyle::from((FAMILY, size).into_font())
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Top))
        };
        let w = layout.size.0 as i32;
        root.draw_text(
            &format!("Grains coloured by type — {title}"),
            &centre(24),
            (w / 2, 8),
        )?;
        root.draw_text(
            &format!(
                "cuts through the packing ({total} grains): each grain cut by a panel's \
                 plane is drawn as its cross-section; bottom wall static, top wall moving +x"
            ),
            &centre(15),
            (w / 2, 38),
        )?;
        for ((discs, caption, labels, normal), rect) in sections.iter().zip(&layout.panels) {
            let (ua, va) = normal.in_plane();
            let walls = (*normal == SectionAxis::Y).then_some((z_bottom, z_top));
            section_panel(
                root,
                rect,
                &SectionPanel {
                    caption: &format!("{caption}: {} grains", discs.len()),
                    u: (lo[ua], hi[ua]),
                    v: (lo[va], hi[va]),
                    u_period: domain.periodic[ua].then_some(hi[ua] - lo[ua]),
                    v_period: domain.periodic[va].then_some(hi[va] - lo[va]),
                    labels: *labels,
                    walls,
                },
                discs,
            )?;
        }
        legend(root, &types, layout.size)
    })
}

/// The axis normal to a section plane of [`section_discs`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SectionAxis {
    /// A plane `x = const`, seen as (y, z).
    X,
    /// A plane `y = const`, seen as (x, z): the side view.
    Y,
    /// A plane `z = const`, seen as (x, y): the bottom and top planes.
    Z,
}

impl SectionAxis {
    /// The index of the axis (x = 0).
    pub fn index(self) -> usize {
        match self {
            SectionAxis::X => 0,
            SectionAxis::Y => 1,
            SectionAxis::Z => 2,
        }
    }

    /// The in-plane axes `(u, v)` of a section: (y, z), (x, z) or (x, y).
    pub fn in_plane(self) -> (usize, usize) {
        match self {
            SectionAxis::X => (1, 2),
            SectionAxis::Y => (0, 2),
            SectionAxis::Z => (0, 1),
        }
    }
}

/// A grain's cross-section by a plane (see [`section_discs`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionDisc {
    /// Index of the grain in [`Grains`].
    pub index: usize,
    /// Centre along the first in-plane axis ([`SectionAxis::in_plane`]), wrapped into
    /// the box along a periodic axis.
    pub u: f64,
    /// Centre along the second in-plane axis, wrapped likewise.
    pub v: f64,
    /// Radius of the cross-section, `sqrt(R² − δ²)`.
    pub radius: f64,
    /// The grain's type.
    pub grain_type: u32,
}

/// The indices of the grains with a finite position, a finite positive radius and a
/// type (all per-grain columns present).
fn drawable_grains(grains: &Grains) -> impl Iterator<Item = usize> + '_ {
    let n = grains
        .len()
        .min(grains.position.len())
        .min(grains.radius.len())
        .min(grains.grain_type.len());
    (0..n).filter(|&i| {
        let r = grains.radius[i];
        grains.position[i].iter().all(|c| c.is_finite()) && r.is_finite() && r > 0.0
    })
}

/// The period of axis `k` of `domain` when it is periodic with a usable length.
fn period(domain: &Domain, k: usize) -> Option<f64> {
    let l = domain.hi[k] - domain.lo[k];
    (domain.periodic[k] && l.is_finite() && l > 0.0).then_some(l)
}

/// The grains cut by the plane normal to `normal` at coordinate `at`, each as its
/// cross-section disc: a grain of radius `R` whose centre lies at a distance `δ < R`
/// from the plane (the minimum image along a periodic axis) gives a disc of radius
/// `sqrt(R² − δ²)`; grains not cut (`δ ≥ R`) and grains that cannot be drawn (a
/// position or radius not finite, a radius not positive) are left out. The disc
/// centres are wrapped into the box along periodic in-plane axes.
pub fn section_discs(
    grains: &Grains,
    domain: &Domain,
    normal: SectionAxis,
    at: f64,
) -> Vec<SectionDisc> {
    if !at.is_finite() {
        return Vec::new();
    }
    let k = normal.index();
    let (ua, va) = normal.in_plane();
    let wrap = |c: f64, axis: usize| match period(domain, axis) {
        Some(l) => {
            let lo = domain.lo[axis];
            let w = c - l * ((c - lo) / l).floor();
            if w.is_finite() { w } else { c }
        }
        None => c,
    };
    drawable_grains(grains)
        .filter_map(|i| {
            let p = grains.position[i];
            let r = grains.radius[i];
            let mut d = p[k] - at;
            if let Some(l) = period(domain, k) {
                d -= l * (d / l).round();
            }
            let d = d.abs();
            (d < r).then(|| SectionDisc {
                index: i,
                u: wrap(p[ua], ua),
                v: wrap(p[va], va),
                radius: ((r - d) * (r + d)).sqrt(),
                grain_type: grains.grain_type[i],
            })
        })
        .collect()
}

/// The three planes of [`snapshot_figure`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnapshotPlanes {
    /// The side view's plane `y = y_mid`, the middle of the box.
    pub side_y: f64,
    /// The bottom plane `z = z_bottom + c`.
    pub bottom_z: f64,
    /// The top plane `z = z_top − c`.
    pub top_z: f64,
}

/// The heights of the bottom and top walls (the box's z bounds where it has none).
fn wall_heights(domain: &Domain) -> (f64, f64) {
    let at = |side, default: f64| {
        domain
            .wall(side)
            .map(|w| w.z)
            .filter(|z| z.is_finite())
            .unwrap_or(default)
    };
    (
        at(WallSide::Bottom, domain.lo.z),
        at(WallSide::Top, domain.hi.z),
    )
}

/// The planes of [`snapshot_figure`]: `y_mid` the middle of the box along y, and the
/// planes at a distance `c` inside the bottom and top walls (the box's z bounds where
/// there is no wall), `c` the smallest radius of the grains (at most a quarter of the
/// wall gap; 0.5, the smallest grain's radius in the paper's units, when there are no
/// grains). A grain touching a wall is cut by its plane: a small grain through its
/// centre, a grain of radius `R` in a disc of radius `sqrt(2Rc − c²)`.
pub fn snapshot_planes(grains: &Grains, domain: &Domain) -> SnapshotPlanes {
    let (z_bottom, z_top) = wall_heights(domain);
    let smallest = drawable_grains(grains)
        .map(|i| grains.radius[i])
        .reduce(f64::min)
        .unwrap_or(0.5);
    let gap = z_top - z_bottom;
    let c = if gap.is_finite() && gap > 0.0 {
        smallest.min(0.25 * gap)
    } else {
        smallest
    };
    SnapshotPlanes {
        side_y: domain.lo.y + 0.5 * (domain.hi.y - domain.lo.y),
        bottom_z: z_bottom + c,
        top_z: z_top - c,
    }
}

/// Width of [`snapshot_figure`] and its largest height, in pixels; the height fits the
/// box ([`snapshot_size`]).
pub const SNAPSHOT_SIZE: (u32, u32) = (1600, 1200);

/// Smallest height of [`snapshot_figure`].
const SNAPSHOT_MIN_HEIGHT: u32 = 420;
/// Title and subtitle.
const TITLE_H: f64 = 62.0;
/// The legend strip at the bottom.
const LEGEND_H: f64 = 46.0;
/// Caption above a panel.
const CAPTION_H: f64 = 30.0;
/// Tick labels and axis description below a panel.
const AXIS_H: f64 = 52.0;
/// Tick labels and axis description left of a panel.
const AXIS_W: f64 = 62.0;
/// Space right of a panel.
const PAD_R: f64 = 26.0;
/// Left and right margins of the figure.
const OUTER: f64 = 10.0;

/// A panel's plotting area in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PixelRect {
    x: i32,
    y: i32,
    w: u32,
    h: u32,
}

/// Where [`snapshot_figure`] puts its panels.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SnapshotLayout {
    size: (u32, u32),
    /// Side view, bottom plane, top plane.
    panels: [PixelRect; 3],
}

/// The size of the PNG that [`snapshot_figure`] writes for `domain`: [`SNAPSHOT_SIZE`]'s
/// width and a height between 420 pixels and its height, fitted to the box (`None`: a
/// box that cannot be drawn).
pub fn snapshot_size(domain: &Domain) -> Option<(u32, u32)> {
    let l = domain.lengths();
    l.iter()
        .all(|c| c.is_finite() && *c > 0.0)
        .then(|| snapshot_layout(l).size)
}

/// The layout of the three panels (side x–z, bottom x–y, top x–y) at one scale for
/// the box of edge lengths `l`: among a row of three, a column of three, and the side
/// view above the two planes, the one that draws the box largest.
fn snapshot_layout(l: Vec3) -> SnapshotLayout {
    let (width, max_height) = (f64::from(SNAPSHOT_SIZE.0), f64::from(SNAPSHOT_SIZE.1));
    // data extents of the panels
    let extents = [(l.x, l.z), (l.x, l.y), (l.x, l.y)];
    let arrangements: [&[&[usize]]; 3] = [&[&[0, 1, 2]], &[&[0], &[1, 2]], &[&[0], &[1], &[2]]];
    let fit = |rows: &[&[usize]]| {
        let mut scale = f64::INFINITY;
        for row in rows {
            let fixed = 2.0 * OUTER + row.len() as f64 * (AXIS_W + PAD_R);
            let data: f64 = row.iter().map(|&p| extents[p].0).sum();
            scale = scale.min((width - fixed) / data);
        }
        let fixed = TITLE_H + LEGEND_H + rows.len() as f64 * (CAPTION_H + AXIS_H);
        let data: f64 = rows
            .iter()
            .map(|row| row.iter().map(|&p| extents[p].1).fold(0.0, f64::max))
            .sum();
        scale.min((max_height - fixed) / data)
    };
    let (rows, scale) = arrangements
        .iter()
        .map(|rows| (*rows, fit(rows)))
        .filter(|(_, s)| s.is_finite() && *s > 0.0)
        .fold((arrangements[0], 0.0), |best, next| {
            if next.1 > best.1 * (1.0 + 1e-9) {
                next
            } else {
                best
            }
        });
    let px = |v: f64| (v * scale).round().clamp(1.0, f64::from(SNAPSHOT_SIZE.0)) as u32;
    let row_heights: Vec<f64> = rows
        .iter()
        .map(|row| {
            CAPTION_H
                + AXIS_H
                + row
                    .iter()
                    .map(|&p| f64::from(px(extents[p].1)))
                    .fold(0.0, f64::max)
        })
        .collect();
    let needed = TITLE_H + LEGEND_H + row_heights.iter().sum::<f64>();
    let height = needed
        .ceil()
        .clamp(f64::from(SNAPSHOT_MIN_HEIGHT), max_height);
    let mut panels = [PixelRect {
        x: 0,
        y: 0,
        w: 1,
        h: 1,
    }; 3];
    let mut y = TITLE_H + ((height - needed) / 2.0).max(0.0);
    for (row, row_h) in rows.iter().zip(&row_heights) {
        let cells: Vec<f64> = row
            .iter()
            .map(|&p| AXIS_W + f64::from(px(extents[p].0)) + PAD_R)
            .collect();
        let mut x = ((width - cells.iter().sum::<f64>()) / 2.0).max(OUTER);
        for (&p, cell) in row.iter().zip(&cells) {
            panels[p] = PixelRect {
                x: (x + AXIS_W) as i32,
                y: (y + CAPTION_H) as i32,
                w: px(extents[p].0),
                h: px(extents[p].1),
            };
            x += cell;
        }
        y += row_h;
    }
    SnapshotLayout {
        size: (SNAPSHOT_SIZE.0, height as u32),
        panels,
    }
}

/// One panel of [`snapshot_figure`].
struct SectionPanel<'a> {
    caption: &'a str,
    /// Range of the horizontal axis.
    u: (f64, f64),
    /// Range of the vertical axis.
    v: (f64, f64),
    u_period: Option<f64>,
    v_period: Option<f64>,
    labels: (&'a str, &'a str),
    /// Heights of the bottom and top walls, drawn as bars (the side view).
    walls: Option<(f64, f64)>,
}

/// The shifts of a disc's periodic images that reach into `[lo, hi)` (0 first).
fn image_shifts(c: f64, r: f64, (lo, hi): (f64, f64), period: Option<f64>) -> Vec<f64> {
    let mut shifts = vec![0.0];
    if let Some(l) = period {
        if c - r < lo {
            shifts.push(l);
        }
        if c + r > hi {
            shifts.push(-l);
        }
    }
    shifts
}

/// Paints the disc of centre `(cx, cy)` and radius `r` (pixels) into the RGB image
/// `buf` of `w × h` pixels, anti-aliased, with a darker rim of one pixel when the disc
/// is large enough for one; only the pixels of the image are touched (the clipping).
/// Returns how many pixels it touched.
fn paint_disc(
    buf: &mut [u8],
    (w, h): (usize, usize),
    (cx, cy): (f64, f64),
    r: f64,
    colour: RGBColor,
) -> usize {
    if !(cx.is_finite() && cy.is_finite() && r.is_finite() && r > 0.0) || buf.len() < 3 * w * h {
        return 0;
    }
    let span = |c: f64, n: usize| {
        let a = (c - r - 1.0).floor().clamp(0.0, n as f64) as usize;
        let b = (c + r + 1.0).ceil().clamp(0.0, n as f64) as usize;
        a..b
    };
    let rim = if r >= 3.0 { 1.0 } else { 0.0 };
    let fill = [colour.0, colour.1, colour.2].map(f64::from);
    let edge = fill.map(|c| 0.55 * c);
    let mut touched = 0;
    for j in span(cy, h) {
        for i in span(cx, w) {
            let d = (i as f64 + 0.5 - cx).hypot(j as f64 + 0.5 - cy);
            let cover = (r + 0.5 - d).clamp(0.0, 1.0);
            if cover <= 0.0 {
                continue;
            }
            let inner = (r - rim + 0.5 - d).clamp(0.0, 1.0);
            let at = 3 * (j * w + i);
            for (c, px) in buf[at..at + 3].iter_mut().enumerate() {
                let paint = edge[c] + (fill[c] - edge[c]) * inner;
                *px = (f64::from(*px) + (paint - f64::from(*px)) * cover).round() as u8;
            }
            touched += 1;
        }
    }
    touched
}

/// Rasterises the discs of one panel into its own image (clipped to the panel) and
/// draws it with its axes, frame, walls and caption.
fn section_panel(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    rect: &PixelRect,
    view: &SectionPanel<'_>,
    discs: &[SectionDisc],
) -> Drawn {
    let (w, h) = (rect.w as usize, rect.h as usize);
    let (u, v) = (view.u, view.v);
    let sx = w as f64 / (u.1 - u.0);
    let sy = h as f64 / (v.1 - v.0);
    let mut image = vec![255u8; 3 * w * h];
    for d in discs {
        let colour = type_colour(d.grain_type);
        for du in image_shifts(d.u, d.radius, u, view.u_period) {
            for dv in image_shifts(d.v, d.radius, v, view.v_period) {
                let centre = ((d.u + du - u.0) * sx, (v.1 - (d.v + dv)) * sy);
                paint_disc(&mut image, (w, h), centre, d.radius * sx, colour);
            }
        }
    }
    if let Some(bitmap) =
        BitMapElement::with_owned_buffer((rect.x, rect.y), (rect.w, rect.h), image)
    {
        root.draw(&bitmap)?;
    }
    let (ax, ay) = (AXIS_W as i32, AXIS_H as i32);
    let area = root.clone().shrink(
        (rect.x - ax, rect.y),
        (rect.w + AXIS_W as u32, rect.h + AXIS_H as u32),
    );
    let mut chart = ChartBuilder::on(&area)
        .x_label_area_size(ay)
        .y_label_area_size(ax)
        .build_cartesian_2d(u.0..u.1, v.0..v.1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(view.labels.0)
        .y_desc(view.labels.1)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .draw()?;
    let (x0, y0) = (rect.x, rect.y);
    let (x1, y1) = (rect.x + rect.w as i32, rect.y + rect.h as i32);
    root.draw(&Rectangle::new(
        [(x0 - 1, y0 - 1), (x1, y1)],
        BLACK.mix(0.6).stroke_width(1),
    ))?;
    if let Some((bottom, top)) = view.walls {
        for z in [bottom, top] {
            let py = (f64::from(y0) + (v.1 - z) * sy).round();
            if py.is_finite() && py >= f64::from(y0 - 2) && py <= f64::from(y1 + 2) {
                let py = py as i32;
                root.draw(&Rectangle::new(
                    [(x0 - 1, py - 2), (x1, py + 2)],
                    BLACK.mix(0.8).filled(),
                ))?;
            }
        }
    }
    root.draw_text(
        view.caption,
        &TextStyle::from((FAMILY, 17).into_font()).color(&BLACK),
        (x0, y0 - CAPTION_H as i32 + 5),
    )?;
    Ok(())
}

/// The legend strip of [`snapshot_figure`]: one entry per grain type present (the
/// first seven; the colours repeat after seven types).
fn legend(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    types: &[(u32, f64)],
    size: (u32, u32),
) -> Drawn {
    const ENTRY_W: i32 = 190;
    let style = TextStyle::from((FAMILY, 16).into_font())
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let yc = size.1 as i32 - (LEGEND_H / 2.0) as i32;
    let shown = &types[..types.len().min(TYPE_COLOURS.len())];
    let head = if types.is_empty() {
        "no grains".to_string()
    } else if shown.len() < types.len() {
        format!(
            "colour = grain type ({} more, colours repeat):",
            types.len() - shown.len()
        )
    } else {
        "colour = grain type:".to_string()
    };
    let head_w = 8 * head.chars().count() as i32 + 20;
    let total = head_w + ENTRY_W * shown.len() as i32;
    let mut x = ((size.0 as i32 - total) / 2).max(OUTER as i32);
    root.draw_text(&head, &style, (x, yc))?;
    x += head_w;
    for &(t, d) in shown {
        let colour = type_colour(t);
        root.draw(&Circle::new((x + 9, yc), 9, colour.filled()))?;
        root.draw(&Circle::new(
            (x + 9, yc),
            9,
            RGBColor(colour.0 / 2, colour.1 / 2, colour.2 / 2).stroke_width(1),
        ))?;
        root.draw_text(&format!("type {t} (d = {d:.3})"), &style, (x + 24, yc))?;
        x += ENTRY_W;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Boundary;
    use dem_analysis::{RelaxationSettings, power_law_fit, relaxation_fit};
    use dem_core::Grain;

    /// Decodes the PNG at `path`: its size, and whether any pixel is not white.
    fn decode(path: &Path) -> ((u32, u32), bool) {
        let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut reader = png::Decoder::new(std::io::BufReader::new(file))
            .read_info()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        let drawn = buf[..info.buffer_size()].iter().any(|&b| b != 255);
        ((info.width, info.height), drawn)
    }

    /// Asserts a decodable, non-blank PNG of `size` at `path`.
    fn assert_png(path: &Path, size: (u32, u32)) {
        let (got, drawn) = decode(path);
        assert_eq!(got, size, "{}", path.display());
        assert!(drawn, "{} is blank", path.display());
    }

    fn series(name: &str, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
            markers: false,
        }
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
    fn line_chart_writes_a_png_of_the_chart_size() {
        let dir = tempfile::tempdir().unwrap();
        // into a folder that does not exist yet
        let path = dir.path().join("new").join("sine.png");
        let points = (0..100).map(|i| (i as f64 * 0.1, (i as f64 * 0.1).sin()));
        let mut markers = series("markers", points.clone().step_by(10).collect());
        markers.markers = true;
        line_chart(
            &path,
            "sine",
            "x",
            "y",
            &[series("sin x", points.collect()), markers],
        )
        .unwrap();
        assert_png(&path, CHART_SIZE);
    }

    #[test]
    fn empty_or_nan_series_are_no_data_and_write_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.png");
        let cases: [&[Series]; 4] = [
            &[],
            &[Series {
                name: "none".into(),
                points: vec![],
                markers: true,
            }],
            &[series("nan", vec![(f64::NAN, 1.0), (2.0, f64::NAN)])],
            &[series(
                "inf",
                vec![(f64::INFINITY, 1.0), (1.0, f64::NEG_INFINITY)],
            )],
        ];
        for case in cases {
            let err = line_chart(&path, "t", "x", "y", case).unwrap_err();
            assert!(err.is_no_data(), "{err}");
            assert_eq!(err.path(), path);
            assert!(err.to_string().contains("empty.png"), "{err}");
            assert!(err.to_string().contains("nothing to draw"), "{err}");
            assert!(!path.exists());
        }
    }

    #[test]
    fn degenerate_and_partly_nan_series_still_draw() {
        let dir = tempfile::tempdir().unwrap();
        // one point: a zero-width range is padded
        let one = dir.path().join("one.png");
        line_chart(&one, "t", "x", "y", &[series("p", vec![(1.0, 2.0)])]).unwrap();
        assert_png(&one, CHART_SIZE);
        // NaN points are left out, the rest is drawn
        let partly = dir.path().join("partly.png");
        let pts = vec![(0.0, 0.0), (f64::NAN, 1.0), (1.0, f64::NAN), (2.0, 1.0)];
        line_chart(&partly, "t", "x", "y", &[series("p", pts)]).unwrap();
        assert_png(&partly, CHART_SIZE);
        // all zeros
        let zeros = dir.path().join("zeros.png");
        line_chart(&zeros, "t", "x", "y", &[series("0", vec![(0.0, 0.0); 3])]).unwrap();
        assert_png(&zeros, CHART_SIZE);
    }

    #[test]
    fn values_spanning_more_than_a_float_are_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("huge.png");
        let pts = vec![(0.0, -f64::MAX), (1.0, f64::MAX)];
        let err = line_chart(&path, "t", "x", "y", &[series("p", pts)]).unwrap_err();
        assert!(matches!(err, PlotError::InvalidInput { .. }), "{err}");
        assert!(!path.exists());
    }

    #[test]
    fn an_unwritable_path_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        // the path is a folder: the PNG cannot be written there
        let path = dir.path().join("taken");
        std::fs::create_dir(&path).unwrap();
        let err = line_chart(&path, "t", "x", "y", &[series("p", vec![(0.0, 1.0)])]).unwrap_err();
        assert!(matches!(err, PlotError::Write { .. }), "{err:?}");
        assert!(err.to_string().contains("taken"), "{err}");
        // a parent that is a file cannot be created
        let file = dir.path().join("file");
        std::fs::write(&file, "x").unwrap();
        let err = line_chart(
            &file.join("a.png"),
            "t",
            "x",
            "y",
            &[series("p", vec![(0.0, 1.0)])],
        )
        .unwrap_err();
        assert!(matches!(err, PlotError::CreateDir { .. }), "{err:?}");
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
                relaxation: Some(&fit),
                t_col,
                weighting: "mass",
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
                relaxation: None,
                t_col: 1.0,
                weighting: "number",
            },
        )
        .unwrap();
        assert!(figures.written.is_empty(), "{:?}", figures.written);
        // stress, three per-plane figures, profile; no relaxation was run
        assert_eq!(figures.skipped.len(), 5, "{:?}", figures.skipped);
        assert!(figures.skipped.iter().all(PlotError::is_no_data));
        assert!(
            figures.skipped.iter().any(|e| e.path().ends_with("profile.png")
                && e.to_string().contains("v_x / v_aff")),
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

    fn shear_box(l: f64) -> Domain {
        Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(l))
    }

    #[test]
    fn snapshot_figure_draws_the_grains_by_type() {
        let dir = tempfile::tempdir().unwrap();
        let grains = Grains::from_grains(&[
            Grain::at_rest(1, 1, 0.5, 1.0, Vec3::new(2.0, 3.0, 2.0)),
            Grain::at_rest(2, 4, 1.106, 4.12, Vec3::new(6.0, 6.0, 6.0)),
            Grain::at_rest(3, 7, 2.0, 40.0, Vec3::new(9.0, 8.0, 9.0)),
            // left out, not a panic
            Grain::at_rest(4, 2, 0.6, 2.5, Vec3::new(f64::NAN, 1.0, 1.0)),
            Grain::at_rest(5, 2, f64::INFINITY, 2.5, Vec3::new(1.0, 1.0, 1.0)),
        ]);
        let path = dir.path().join("plots").join("snapshot.png");
        let size = snapshot_size(&shear_box(12.0)).unwrap();
        snapshot_figure(&grains, &shear_box(12.0), &path, "step 0").unwrap();
        assert_png(&path, size);
        // a grain far larger than the box is clipped, not rasterised at any size
        let big = Grains::from_grains(&[Grain::at_rest(1, 1, 1e12, 1.0, Vec3::new(6.0, 6.0, 6.0))]);
        let path = dir.path().join("big.png");
        snapshot_figure(&big, &shear_box(12.0), &path, "big").unwrap();
        assert_png(&path, size);
    }

    #[test]
    fn snapshot_figure_of_no_grains_is_three_empty_panels() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.png");
        snapshot_figure(&Grains::new(), &shear_box(12.0), &path, "empty").unwrap();
        // axes, walls, title and legend are drawn
        assert_png(&path, snapshot_size(&shear_box(12.0)).unwrap());
    }

    #[test]
    fn snapshot_figure_of_a_flat_or_broken_box_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("flat.png");
        let grains = Grains::from_grains(&[Grain::at_rest(1, 1, 0.5, 1.0, Vec3::zeros())]);
        for hi in [
            Vec3::new(12.0, 12.0, 0.0),
            Vec3::new(f64::NAN, 12.0, 12.0),
            Vec3::new(12.0, f64::INFINITY, 12.0),
        ] {
            let domain = Boundary::shear_cell().domain(Vec3::zeros(), hi);
            let err = snapshot_figure(&grains, &domain, &path, "flat").unwrap_err();
            assert!(matches!(err, PlotError::InvalidInput { .. }), "{err}");
            assert!(err.to_string().contains("extent"), "{err}");
        }
        assert!(!path.exists());
    }

    /// Decodes the PNG at `path` into its size and RGB pixels.
    fn decode_rgb(path: &Path) -> ((u32, u32), Vec<u8>) {
        let file = std::fs::File::open(path).unwrap();
        let mut reader = png::Decoder::new(std::io::BufReader::new(file))
            .read_info()
            .unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        buf.truncate(info.buffer_size());
        ((info.width, info.height), buf)
    }

    fn pixel(image: &((u32, u32), Vec<u8>), x: i32, y: i32) -> [u8; 3] {
        let at = 3 * (y as usize * image.0.0 as usize + x as usize);
        [image.1[at], image.1[at + 1], image.1[at + 2]]
    }

    fn grain(id: u64, t: u32, r: f64, p: (f64, f64, f64)) -> Grain {
        Grain::at_rest(id, t, r, 1.0, Vec3::new(p.0, p.1, p.2))
    }

    #[test]
    fn the_side_cut_picks_the_grains_cut_by_the_mid_plane_as_sections() {
        let domain = shear_box(12.0);
        let planes = snapshot_planes(&Grains::new(), &domain);
        assert_eq!(planes.side_y, 6.0);
        let grains = Grains::from_grains(&[
            // centre on the plane: its full radius
            grain(1, 1, 1.0, (2.0, 6.0, 3.0)),
            // 0.6 from the plane: sqrt(1 − 0.36) = 0.8
            grain(2, 2, 1.0, (4.0, 6.6, 5.0)),
            // 0.6 on the other side
            grain(3, 3, 1.0, (5.0, 5.4, 7.0)),
            // 1.5 away: not cut
            grain(4, 4, 1.0, (6.0, 7.5, 5.0)),
            // touching the plane: not cut
            grain(5, 5, 1.0, (7.0, 5.0, 5.0)),
            // a large grain 3 away is cut: sqrt(16 − 9)
            grain(6, 7, 4.0, (8.0, 9.0, 6.0)),
            // far away
            grain(7, 1, 0.5, (1.0, 0.5, 1.0)),
            // not drawable: left out
            grain(8, 1, 0.5, (f64::NAN, 6.0, 1.0)),
            grain(9, 1, f64::INFINITY, (1.0, 6.0, 1.0)),
            grain(10, 1, 0.0, (1.0, 6.0, 1.0)),
            grain(11, 1, -1.0, (1.0, 6.0, 1.0)),
        ]);
        let discs = section_discs(&grains, &domain, SectionAxis::Y, planes.side_y);
        let picked: Vec<usize> = discs.iter().map(|d| d.index).collect();
        assert_eq!(picked, [0, 1, 2, 5]);
        let radii: Vec<f64> = discs.iter().map(|d| d.radius).collect();
        for (got, want) in radii.iter().zip([1.0, 0.8, 0.8, 7f64.sqrt()]) {
            assert!((got - want).abs() < 1e-12, "{radii:?}");
        }
        // drawn in the x–z plane, with their types
        assert_eq!((discs[1].u, discs[1].v, discs[1].grain_type), (4.0, 5.0, 2));
        assert_eq!((discs[3].u, discs[3].v, discs[3].grain_type), (8.0, 6.0, 7));
        // a plane that is not finite cuts nothing
        assert!(section_discs(&grains, &domain, SectionAxis::Y, f64::NAN).is_empty());
    }

    #[test]
    fn sections_wrap_around_periodic_axes() {
        let periodic = shear_box(12.0);
        let open = Boundary::open().domain(Vec3::zeros(), Vec3::repeat(12.0));
        // the plane at y = 0.2 cuts a grain at y = 11.9 through the periodic boundary
        let grains = Grains::from_grains(&[
            grain(1, 1, 0.5, (3.0, 11.9, 4.0)),
            grain(2, 2, 0.5, (-0.5, 0.1, 4.0)),
        ]);
        let discs = section_discs(&grains, &periodic, SectionAxis::Y, 0.2);
        assert_eq!(discs.len(), 2);
        assert!((discs[0].radius - 0.4).abs() < 1e-12, "{discs:?}");
        assert!(
            (discs[1].radius - 0.24f64.sqrt()).abs() < 1e-12,
            "{discs:?}"
        );
        // an unwrapped x is wrapped into the box (periodic x)
        assert!((discs[1].u - 11.5).abs() < 1e-12, "{discs:?}");
        // without periodicity the far grain is not cut and x stays as it is
        let discs = section_discs(&grains, &open, SectionAxis::Y, 0.2);
        assert_eq!(discs.len(), 1);
        assert_eq!((discs[0].index, discs[0].u), (1, -0.5));
        // a z-plane: seen as (x, y), y wrapped
        let grains = Grains::from_grains(&[grain(1, 3, 0.5, (3.0, 12.25, 0.5))]);
        let discs = section_discs(&grains, &periodic, SectionAxis::Z, 0.5);
        assert_eq!(discs.len(), 1);
        assert!((discs[0].u - 3.0).abs() < 1e-12 && (discs[0].v - 0.25).abs() < 1e-12);
        // z is not periodic in the shear cell: a plane at the top cuts nothing at the bottom
        assert!(section_discs(&grains, &periodic, SectionAxis::Z, 11.9).is_empty());
    }

    #[test]
    fn the_wall_planes_cut_every_grain_touching_a_wall() {
        // walls inside the box bounds
        let mut domain = shear_box(12.0);
        for w in &mut domain.walls {
            w.z = match w.side {
                WallSide::Bottom => 1.0,
                WallSide::Top => 11.0,
            };
        }
        let grains = Grains::from_grains(&[
            grain(1, 1, 0.5, (2.0, 2.0, 1.5)),
            grain(2, 7, 3.0, (6.0, 6.0, 4.0)),
            grain(3, 4, 1.0, (9.0, 9.0, 10.0)),
        ]);
        let planes = snapshot_planes(&grains, &domain);
        assert_eq!(
            planes,
            SnapshotPlanes {
                side_y: 6.0,
                bottom_z: 1.5,
                top_z: 10.5
            }
        );
        let bottom = section_discs(&grains, &domain, SectionAxis::Z, planes.bottom_z);
        assert_eq!(bottom.iter().map(|d| d.index).collect::<Vec<_>>(), [0, 1]);
        // the small grain through its centre, the large one in sqrt(2Rc − c²)
        assert!((bottom[0].radius - 0.5).abs() < 1e-12);
        assert!((bottom[1].radius - (2.0f64 * 3.0 * 0.5 - 0.25).sqrt()).abs() < 1e-12);
        let top = section_discs(&grains, &domain, SectionAxis::Z, planes.top_z);
        assert_eq!(top.iter().map(|d| d.index).collect::<Vec<_>>(), [2]);
        // no grains: half the smallest diameter of the paper's units, at the box bounds
        // when there are no walls
        let open = Boundary::open().domain(Vec3::zeros(), Vec3::repeat(12.0));
        let planes = snapshot_planes(&Grains::new(), &open);
        assert_eq!((planes.bottom_z, planes.top_z), (0.5, 11.5));
        // radii larger than the gap: the planes stay inside it
        let huge = Grains::from_grains(&[grain(1, 1, 100.0, (6.0, 6.0, 6.0))]);
        let planes = snapshot_planes(&huge, &shear_box(12.0));
        assert_eq!((planes.bottom_z, planes.top_z), (3.0, 9.0));
    }

    /// Checks a layout: every panel inside the canvas, clear of the title and the
    /// legend and of the others, one scale, the box's aspect ratio.
    fn check_layout(l: Vec3, aspect: bool) -> SnapshotLayout {
        let layout = snapshot_layout(l);
        let (w, h) = layout.size;
        assert_eq!(w, SNAPSHOT_SIZE.0);
        assert!(
            (SNAPSHOT_MIN_HEIGHT..=SNAPSHOT_SIZE.1).contains(&h),
            "{layout:?}"
        );
        let extents = [(l.x, l.z), (l.x, l.y), (l.x, l.y)];
        let cells: Vec<(f64, f64, f64, f64)> = layout
            .panels
            .iter()
            .map(|p| {
                (
                    f64::from(p.x) - AXIS_W,
                    f64::from(p.y) - CAPTION_H,
                    f64::from(p.x) + f64::from(p.w) + PAD_R,
                    f64::from(p.y) + f64::from(p.h) + AXIS_H,
                )
            })
            .collect();
        for (k, (p, c)) in layout.panels.iter().zip(&cells).enumerate() {
            assert!(c.0 >= 0.0 && c.2 <= f64::from(w), "{k}: {layout:?}");
            assert!(
                c.1 >= TITLE_H && c.3 <= f64::from(h) - LEGEND_H,
                "{k}: {layout:?}"
            );
            // aspect ratio: within a pixel of rounding
            let (a, b) = extents[k];
            let want = a / b;
            let got = f64::from(p.w) / f64::from(p.h);
            let slack = 2.0 * want / f64::from(p.w.min(p.h));
            let shaped = (got - want).abs() <= slack;
            assert!(shaped || !aspect, "{k}: {got} vs {want}: {layout:?}");
            // one scale for all panels
            let s0 = f64::from(layout.panels[0].w) / l.x;
            assert!(
                (f64::from(p.w) / a - s0).abs() * a <= 1.0 || !aspect,
                "{layout:?}"
            );
            for (j, d) in cells.iter().enumerate().skip(k + 1) {
                let apart = c.2 <= d.0 || d.2 <= c.0 || c.3 <= d.1 || d.3 <= c.1;
                assert!(apart, "panels {k} and {j} overlap: {layout:?}");
            }
        }
        layout
    }

    #[test]
    fn the_snapshot_layout_keeps_the_box_shape_and_fits_the_canvas() {
        let l = 54.241;
        // the 13147-grain cube: a row of three square panels, grains of d = 1 readable
        let cube = check_layout(Vec3::repeat(l), true);
        assert!(f64::from(cube.panels[0].w) / l >= 8.0, "{cube:?}");
        // the elongated stacking box (x several times z): stacked full-width panels
        let long = check_layout(Vec3::new(5.0 * l, l, l), true);
        let p = long.panels;
        assert!(p[0].y < p[1].y && p[1].y < p[2].y, "{long:?}");
        assert!(p[0].w > SNAPSHOT_SIZE.0 * 3 / 4, "{long:?}");
        assert!(f64::from(p[0].w) / (5.0 * l) >= 5.0, "{long:?}");
        // the largest of the paper's boxes, a flat box, a tall one, a thin slice
        for l in [
            Vec3::repeat(247.26),
            Vec3::new(l, l, l / 10.0),
            Vec3::new(l, l, 5.0 * l),
            Vec3::new(l, l / 20.0, l),
        ] {
            check_layout(l, true);
        }
        // a box too thin for a pixel: a panel of one pixel, still inside the canvas
        let thin = check_layout(Vec3::new(1e-6, 1.0, 1e6), false);
        assert_eq!(thin.panels[1].h, 1);
    }

    #[test]
    fn discs_are_painted_clipped_to_their_image() {
        let (w, h) = (40, 30);
        let mut buf = vec![255u8; 3 * w * h];
        let red = RGBColor(200, 0, 0);
        let n = paint_disc(&mut buf, (w, h), (20.0, 15.0), 8.0, red);
        let area = std::f64::consts::PI * 64.0;
        assert!(
            (n as f64) > area && (n as f64) < std::f64::consts::PI * 81.0,
            "{n}"
        );
        // the centre is the fill colour, a rim pixel darker, a corner untouched
        let at = |x: usize, y: usize| &buf[3 * (y * w + x)..3 * (y * w + x) + 3];
        assert_eq!(at(20, 15), [200, 0, 0]);
        assert!(at(20, 22)[0] < 200, "{:?}", at(20, 22));
        assert_eq!(at(0, 0), [255, 255, 255]);
        // half outside: only the pixels inside are painted
        let mut buf = vec![255u8; 3 * w * h];
        let n = paint_disc(&mut buf, (w, h), (0.0, 15.0), 8.0, red);
        assert!((n as f64) < 0.5 * std::f64::consts::PI * 81.0 + 20.0, "{n}");
        // huge or far or broken discs: no panic, nothing beyond the image
        for (c, r) in [
            ((20.0, 15.0), 1e300),
            ((-1e300, 1e300), 1e300),
            ((1e9, 1e9), 3.0),
            ((f64::NAN, 1.0), 3.0),
            ((1.0, 1.0), f64::INFINITY),
            ((1.0, 1.0), -2.0),
        ] {
            let mut buf = vec![255u8; 3 * w * h];
            assert!(paint_disc(&mut buf, (w, h), c, r, red) <= w * h);
        }
    }

    #[test]
    fn snapshot_discs_stay_inside_their_panels() {
        let dir = tempfile::tempdir().unwrap();
        let domain = shear_box(12.0);
        // a grain larger than the box cut by every plane, and grains across the edges
        let grains = Grains::from_grains(&[
            grain(1, 5, 50.0, (6.0, 6.0, 6.0)),
            grain(2, 1, 2.0, (11.9, 6.0, 0.5)),
        ]);
        let path = dir.path().join("clip.png");
        snapshot_figure(&grains, &domain, &path, "clip").unwrap();
        let image = decode_rgb(&path);
        let layout = snapshot_layout(domain.lengths());
        assert_eq!(image.0, layout.size);
        let blue = type_colour(5);
        for p in layout.panels {
            let (cx, cy) = (p.x + p.w as i32 / 2, p.y + p.h as i32 / 2);
            assert_eq!(pixel(&image, cx, cy), [blue.0, blue.1, blue.2], "{p:?}");
            // right of the panel, beside it: white (the disc is clipped there)
            for y in [p.y + 10, cy, p.y + p.h as i32 - 10] {
                let x = p.x + p.w as i32 + PAD_R as i32 / 2;
                assert_eq!(pixel(&image, x, y), [255, 255, 255], "{p:?} at {x}, {y}");
            }
            // above the caption: white
            assert_eq!(pixel(&image, cx, p.y - CAPTION_H as i32 - 2), [255; 3]);
        }
    }

    #[test]
    fn a_snapshot_of_an_elongated_box_has_the_fitted_size() {
        let dir = tempfile::tempdir().unwrap();
        let domain = Boundary::shear_cell().domain(Vec3::zeros(), Vec3::new(120.0, 12.0, 12.0));
        let grains = Grains::from_grains(
            &(0..120)
                .map(|i| grain(i, 1 + i as u32 % 7, 0.5, (i as f64, 6.0, 6.0)))
                .collect::<Vec<_>>(),
        );
        let path = dir.path().join("long.png");
        snapshot_figure(&grains, &domain, &path, "long").unwrap();
        let size = snapshot_size(&domain).unwrap();
        assert_eq!(size.0, SNAPSHOT_SIZE.0);
        assert!(size.1 < SNAPSHOT_SIZE.1, "{size:?}");
        assert_png(&path, size);
        // a box that cannot be drawn has no size
        let flat = Boundary::shear_cell().domain(Vec3::zeros(), Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(snapshot_size(&flat), None);
    }
}
