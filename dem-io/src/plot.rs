//! Figures as PNG files, drawn with plotters' pure-Rust bitmap backend and the shipped
//! DejaVu Sans font (no system font needed; license in `assets/DejaVuSans-LICENSE.txt`).
//!
//! - [`line_chart`]: any set of named `(x, y)` series on linear axes;
//! - [`render`]: a PNG canvas with the font registered, for figures drawn with
//!   plotters directly, with the shared [`FAMILY`], [`SERIES_COLOURS`] and
//!   [`type_colour`].
//!
//! The study's own figures (run figures, rate dependence, snapshot) are in
//! `dem-study`'s `figures` module, built on these.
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

use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::path::{Path, PathBuf};
use std::sync::Once;

/// DejaVu Sans (license in `assets/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static FONT_ONCE: Once = Once::new();

/// The font family every figure's text uses (the shipped font).
pub const FAMILY: &str = "sans-serif";

/// Width and height in pixels of the charts ([`line_chart`] and the study's charts).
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
    #[error("cannot create the folder {} for figures: {cause}", path.display())]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// Drawing failed (font, backend).
    #[error("cannot draw {}: {cause}", path.display())]
    Draw {
        /// The figure.
        path: PathBuf,
        /// The cause, from plotters.
        cause: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The PNG file could not be written.
    #[error("cannot write {}: {cause}", path.display())]
    Write {
        /// The figure.
        path: PathBuf,
        /// The cause, from plotters' PNG encoder.
        cause: Box<dyn std::error::Error + Send + Sync>,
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
pub type Drawn = DrawResult<(), BitMapBackend<'static>>;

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
            std::fs::create_dir_all(dir).map_err(|cause| PlotError::CreateDir {
                path: dir.to_path_buf(),
                cause,
            })
        }
        _ => Ok(()),
    }
}

/// Opens a bitmap of `size` at `path` (its folder created, the font registered),
/// draws into it with `draw` and writes the PNG.
pub fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Drawn,
) -> Result<(), PlotError> {
    init_font();
    create_parent(path)?;
    let root = BitMapBackend::new(path, size).into_drawing_area();
    draw(&root).map_err(|e| PlotError::Draw {
        path: path.to_path_buf(),
        cause: Box::new(e),
    })?;
    root.present().map_err(|e| PlotError::Write {
        path: path.to_path_buf(),
        cause: Box::new(e),
    })
}

/// Colours of the grain types 1..=7 (then repeating).
pub const TYPE_COLOURS: [RGBColor; 7] = [
    RGBColor(230, 25, 75),
    RGBColor(245, 130, 48),
    RGBColor(255, 205, 0),
    RGBColor(60, 180, 75),
    RGBColor(0, 130, 200),
    RGBColor(145, 30, 180),
    RGBColor(90, 90, 90),
];

/// Colours of series, in the order of their series.
pub const SERIES_COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// The colour of grain type `t` ([`TYPE_COLOURS`], type 1 first, then repeating).
pub fn type_colour(t: u32) -> RGBColor {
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
                    .legend(line_mark(colour));
            }
        }
        draw_legend(&mut chart, 16, SeriesLabelPosition::UpperRight)
    })
}

/// Draws the legend of `chart`'s labelled series: on white, framed, in the font at
/// size `font`, at `position`.
pub fn draw_legend<'a, 'b: 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, BitMapBackend<'b>, CT>,
    font: u32,
    position: SeriesLabelPosition,
) -> Drawn {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, font))
        .position(position)
        .draw()
}

/// The legend mark of a line series in `colour`: a short stroke.
pub fn line_mark(colour: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
