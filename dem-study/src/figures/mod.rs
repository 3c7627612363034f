//! The study's figure catalogue, drawn with dem-io's chart primitive
//! ([`dem_io::plot::line_chart`]) and plotters:
//!
//! - [`run_figures`]: the figures of one run (stresses, mixing index, local strain rate
//!   and coordination per z-plane against strain, the steady velocity profile, the
//!   pressure relaxation) from dem-analysis's rows;
//! - [`rate_figure`]: steady `P/k_n` and `τ/k_n` against `γ̇ t_col` (log-log) with the
//!   fitted power laws;
//! - [`snapshot_figure`]: the configuration coloured by grain type, cut through: a side
//!   view (x–z) and the planes next to the bottom and top walls (x–y), each grain cut
//!   by a panel's plane drawn as its cross-section ([`section_discs`]).
//!
//! A figure with nothing to draw is not written and gives [`PlotError::NoData`].

mod snapshot;

pub use snapshot::{
    SNAPSHOT_SIZE, SectionAxis, SectionDisc, SnapshotPlanes, section_discs, snapshot_figure,
    snapshot_planes, snapshot_size,
};

use dem_analysis::{MixingRow, PowerLawFit, ProfileRow, RelaxationFit, ThermoRow};
use dem_io::PlotError;
use dem_io::plot::{
    CHART_SIZE, FAMILY, SERIES_COLOURS, Series, draw_legend, line_chart, line_mark, render,
};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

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
    /// The walls series (load and height against strain; empty: none).
    pub walls: &'a [crate::output::WallSample],
    /// The energy balance (`energy.csv`; empty: not tallied).
    pub energy: &'a [crate::output::EnergyRow],
    /// The steady coarse-grained fields, with the shear band.
    pub fields: Option<&'a crate::steady_fields::SteadyFields>,
    /// The top wall's speed `v_aff` (the velocity profile's unit).
    pub wall_speed: f64,
    /// The imposed strain rate `γ̇` (1/time; the shear rate's unit).
    pub strain_rate: f64,
    /// The wall gap `L` the strain refers to (the heights' unit).
    pub gap: f64,
    /// The pressure a pressure-controlled top wall holds, over `k_n`.
    pub pressure_target_kn: Option<f64>,
    /// The collision time `t_col`, unit of the local strain rate and relaxation time.
    pub t_col: f64,
    /// Name of the mixing index's weighting, for the title.
    pub weighting: &'a str,
    /// Whether the final window passed the steady-state tests (the profile's title says
    /// "last window, not steady" otherwise).
    pub steady: bool,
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
/// `local_strain_rate.png`, `coordination.png`, `profile.png`, `wall_load.png` and
/// `wall_height.png` (from [`RunData::walls`]), `energy.png` (from
/// [`RunData::energy`]), `fields.png` (from [`RunData::fields`]) and, when [`RunData::relax`] has rows, `relaxation.png`.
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
            if data.steady {
                "Velocity profile over the steady window"
            } else {
                "Velocity profile over the last window (not steady)"
            },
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
    wall_figures(dir, data, &mut figures)?;
    energy_figure(dir, data, &mut figures)?;
    if let Some(fields) = data.fields {
        let path = dir.join("fields.png");
        let result = fields_figure(&path, fields, data);
        figures.record(path, result)?;
    }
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

/// `energy.png`: the walls' work and the energy dissipated by the normal and
/// tangential dashpots, by friction and by global damping since the shear's start,
/// with the stored and kinetic energies and the balance residual, against strain.
fn energy_figure(dir: &Path, data: &RunData<'_>, figures: &mut Figures) -> Result<(), PlotError> {
    use crate::output::EnergyRow;
    if data.energy.is_empty() {
        return Ok(());
    }
    let pick = |f: fn(&EnergyRow) -> f64| -> Vec<(f64, f64)> {
        data.energy
            .iter()
            .map(|r| (r.strain, f(r)))
            .filter(|p| p.1.is_finite())
            .collect()
    };
    let line = |name: &str, f: fn(&EnergyRow) -> f64| Series {
        name: name.into(),
        points: pick(f),
        markers: false,
    };
    let mut series = vec![
        line("work of the walls", |r| r.wall_work),
        line("dissipated, normal dashpots", |r| {
            r.dissipated_normal_damping
        }),
        line("dissipated, tangential dashpots", |r| {
            r.dissipated_tangential_damping
        }),
        line("dissipated, friction", |r| r.dissipated_friction),
        line("stored (springs)", |r| {
            r.elastic_normal + r.elastic_tangential
        }),
        line("kinetic", |r| {
            r.kinetic_translational + r.kinetic_rotational
        }),
        line("balance residual", |r| r.residual),
    ];
    if data
        .energy
        .iter()
        .any(|r| r.dissipated_global_damping != 0.0)
    {
        series.push(line("dissipated, global damping", |r| {
            r.dissipated_global_damping
        }));
    }
    let path = dir.join("energy.png");
    let result = line_chart(
        &path,
        "Energy balance since the shear's start",
        "shear strain γ",
        "energy (m d² / time²)",
        &series,
    );
    figures.record(path, result)
}

/// `wall_load.png` (each wall's normal load per area over `k_n` against strain, with
/// the target of a pressure-controlled wall) and `wall_height.png` (the top wall's
/// height over `L`).
fn wall_figures(dir: &Path, data: &RunData<'_>, figures: &mut Figures) -> Result<(), PlotError> {
    use crate::output::WallName;
    if data.walls.is_empty() {
        return Ok(());
    }
    let of = |wall: WallName, f: fn(&crate::output::WallSample) -> f64| -> Vec<(f64, f64)> {
        data.walls
            .iter()
            .filter(|w| w.wall == wall)
            .map(|w| (w.strain, f(w)))
            .collect()
    };
    let mut series = vec![
        Series {
            name: "bottom wall".into(),
            points: of(WallName::Bottom, |w| w.normal_kn),
            markers: false,
        },
        Series {
            name: "top wall".into(),
            points: of(WallName::Top, |w| w.normal_kn),
            markers: false,
        },
    ];
    if let Some(target) = data.pressure_target_kn {
        let strains = data.walls.iter().map(|w| w.strain);
        let (lo, hi) = strains.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
            (a.min(s), b.max(s))
        });
        series.push(Series {
            name: format!("target P/k_n = {target}"),
            points: vec![(lo, target), (hi, target)],
            markers: false,
        });
    }
    let path = dir.join("wall_load.png");
    let result = line_chart(
        &path,
        "Normal load on the walls against strain",
        "shear strain γ",
        "load per area / k_n",
        &series,
    );
    figures.record(path, result)?;
    let gap = data.gap;
    let path = dir.join("wall_height.png");
    let result = line_chart(
        &path,
        "Height of the top wall against strain",
        "shear strain γ",
        "z_top / L",
        &[Series {
            name: format!("top wall (L = {gap})"),
            points: of(WallName::Top, |w| w.z)
                .into_iter()
                .map(|(s, z)| (s, z / gap))
                .collect(),
            markers: false,
        }],
    );
    figures.record(path, result)
}

/// `fields.png`: the steady volume fraction, `v_x/v_aff` and `(dv_x/dz)/γ̇` against
/// `z/L`, with the measured shear band's edges.
fn fields_figure(
    path: &Path,
    fields: &crate::steady_fields::SteadyFields,
    data: &RunData<'_>,
) -> Result<(), PlotError> {
    let (Some(z), Some(phi), Some(vx), Some(rate)) = (
        fields.column("z"),
        fields.column("volume_fraction"),
        fields.column("vx"),
        fields.column("shear_rate"),
    ) else {
        return Err(PlotError::NoData {
            path: path.to_path_buf(),
            what: "fields-steady.csv lacks z, volume_fraction, vx or shear_rate".into(),
        });
    };
    let gap = data.gap;
    let curve = |values: &[Option<f64>], scale: f64| -> Vec<(f64, f64)> {
        z.iter()
            .zip(values)
            .filter_map(|(z, v)| Some((z.as_ref()? / gap, v.as_ref()? * scale)))
            .collect()
    };
    let mut series = vec![Series {
        name: "volume fraction φ".into(),
        points: curve(&phi, 1.0),
        markers: true,
    }];
    if data.wall_speed != 0.0 {
        series.push(Series {
            name: "v_x / v_aff".into(),
            points: curve(&vx, 1.0 / data.wall_speed),
            markers: true,
        });
    }
    if data.strain_rate != 0.0 {
        series.push(Series {
            name: "(dv_x/dz) / γ̇".into(),
            points: curve(&rate, 1.0 / data.strain_rate),
            markers: true,
        });
    }
    let mut title = format!(
        "Coarse-grained fields over γ ∈ [{:.3}, {:.3}] ({} profiles)",
        fields.window[0], fields.window[1], fields.samples
    );
    if let Some(b) = &fields.band {
        let top = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .filter(|v| v.is_finite())
            .fold(1.0, f64::max);
        for (name, edge) in [("band edges", b.lower), ("", b.upper)] {
            series.push(Series {
                name: if name.is_empty() {
                    format!("band width {:.3} L", b.width / gap)
                } else {
                    name.into()
                },
                points: vec![(edge / gap, 0.0), (edge / gap, top)],
                markers: false,
            });
        }
        title.push_str(&format!("; shear band {:.2} d wide", b.width));
    }
    line_chart(
        path,
        &title,
        "z / L",
        "φ,  v_x / v_aff,  (dv_x/dz) / γ̇",
        &series,
    )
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
                    .legend(line_mark(colour));
            }
        }
        draw_legend(&mut chart, 15, SeriesLabelPosition::UpperLeft)
    })
}

#[cfg(test)]
mod tests;
