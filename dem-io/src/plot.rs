//! Figures as PNG files, drawn with plotters' pure-Rust bitmap backend and the shipped
//! DejaVu Sans font (no system font needed; license in `assets/DejaVuSans-LICENSE.txt`).
//!
//! - [`line_chart`]: any set of named `(x, y)` series on linear axes;
//! - [`run_figures`]: the figures of one run (stresses, mixing index, local strain rate
//!   and coordination per z-plane against strain, the steady velocity profile, the
//!   pressure relaxation) from dem-analysis's rows;
//! - [`rate_figure`]: steady `P/k_n` and `τ/k_n` against `γ̇ t_col` (log-log) with the
//!   fitted power laws;
//! - [`snapshot_figure`]: the configuration coloured by grain type, side and top view.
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
use dem_core::{Domain, Grains, Vec3};
use plotters::coord::Shift;
use plotters::prelude::*;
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

/// Width and height in pixels of [`snapshot_figure`].
pub const SNAPSHOT_SIZE: (u32, u32) = (1400, 760);

/// Largest radius in pixels of a grain's disc in [`snapshot_figure`] (a grain larger
/// than the panel is clipped, not rasterised at any size).
const MAX_DISC_PIXELS: f64 = 2000.0;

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

/// The configuration coloured by grain type, written to `path` as a PNG of
/// [`SNAPSHOT_SIZE`]: a side view (x–z, looking along y, with the static bottom wall
/// and the moving top wall) and a top view (x–y), the paper's snapshot figure.
///
/// Grains with a position or radius that is not finite are left out; no grain at all
/// gives the two empty panels. A box with an axis of zero or non-finite extent is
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
    let n = grains
        .len()
        .min(grains.position.len())
        .min(grains.radius.len())
        .min(grains.grain_type.len());
    let drawable = |i: &usize| {
        let p = grains.position[*i];
        p.iter().all(|c| c.is_finite()) && grains.radius[*i].is_finite()
    };
    let mut order: Vec<usize> = (0..n).filter(drawable).collect();
    render(path, SNAPSHOT_SIZE, |root| {
        root.fill(&WHITE)?;
        let root = root.titled(&format!("Grains coloured by type — {title}"), (FAMILY, 24))?;
        let (left, right) = root.split_horizontally(SNAPSHOT_SIZE.0 / 2);
        // side view: far grains (large y) first
        order.sort_by(|&a, &b| grains.position[b].y.total_cmp(&grains.position[a].y));
        panel(
            &left,
            grains,
            &order,
            &Panel {
                caption: "side view (x–z): bottom wall static, top wall moving +x",
                xr: (lo.x, hi.x),
                yr: (lo.z, hi.z),
                x_label: "x / d",
                y_label: "z / d",
                project: |p| (p.x, p.z),
                walls: true,
            },
        )?;
        // top view: low grains first
        order.sort_by(|&a, &b| grains.position[a].z.total_cmp(&grains.position[b].z));
        panel(
            &right,
            grains,
            &order,
            &Panel {
                caption: "top view (x–y)",
                xr: (lo.x, hi.x),
                yr: (lo.y, hi.y),
                x_label: "x / d",
                y_label: "y / d",
                project: |p| (p.x, p.y),
                walls: false,
            },
        )
    })
}

/// One view of [`snapshot_figure`].
struct Panel<'a> {
    caption: &'a str,
    xr: (f64, f64),
    yr: (f64, f64),
    x_label: &'a str,
    y_label: &'a str,
    project: fn(&Vec3) -> (f64, f64),
    walls: bool,
}

fn panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    grains: &Grains,
    order: &[usize],
    view: &Panel<'_>,
) -> Drawn {
    let (xr, yr) = (view.xr, view.yr);
    let pad = if view.walls {
        0.04 * (yr.1 - yr.0)
    } else {
        0.0
    };
    let mut chart = ChartBuilder::on(area)
        .caption(view.caption, (FAMILY, 17))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(xr.0..xr.1, (yr.0 - pad)..(yr.1 + pad))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(view.x_label)
        .y_desc(view.y_label)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .draw()?;
    let (px, _) = chart.plotting_area().get_pixel_range();
    let scale = f64::from(px.end - px.start) / (xr.1 - xr.0);
    let disc = |i: usize| (grains.radius[i] * scale).clamp(1.0, MAX_DISC_PIXELS) as u32;
    let project = view.project;
    chart.draw_series(order.iter().map(|&i| {
        let c = type_colour(grains.grain_type[i]);
        Circle::new(
            project(&grains.position[i]),
            disc(i),
            c.filled().stroke_width(0),
        )
    }))?;
    chart.draw_series(order.iter().map(|&i| {
        Circle::new(
            project(&grains.position[i]),
            disc(i),
            BLACK.mix(0.35).stroke_width(1),
        )
    }))?;
    if view.walls {
        for z in [yr.0, yr.1] {
            chart.draw_series(LineSeries::new(
                vec![(xr.0, z), (xr.1, z)],
                BLACK.stroke_width(4),
            ))?;
        }
    }
    let mut types: Vec<u32> = order.iter().map(|&i| grains.grain_type[i]).collect();
    types.sort_unstable();
    types.dedup();
    for t in types {
        let colour = type_colour(t);
        let d = order
            .iter()
            .find(|&&i| grains.grain_type[i] == t)
            .map_or(0.0, |&i| 2.0 * grains.radius[i]);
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
        snapshot_figure(&grains, &shear_box(12.0), &path, "step 0").unwrap();
        assert_png(&path, SNAPSHOT_SIZE);
        // a grain far larger than the box is clipped, not rasterised at any size
        let big = Grains::from_grains(&[Grain::at_rest(1, 1, 1e12, 1.0, Vec3::new(6.0, 6.0, 6.0))]);
        let path = dir.path().join("big.png");
        snapshot_figure(&big, &shear_box(12.0), &path, "big").unwrap();
        assert_png(&path, SNAPSHOT_SIZE);
    }

    #[test]
    fn snapshot_figure_of_no_grains_is_two_empty_panels() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.png");
        snapshot_figure(&Grains::new(), &shear_box(12.0), &path, "empty").unwrap();
        // axes, walls and title are drawn
        assert_png(&path, SNAPSHOT_SIZE);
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
}
