//! Sweeps: a study with a `[sweep]` table runs each (box size, strain rate) point into
//! its own subfolder (one preparation per box size, shared by its rates), skips the
//! points that finished before, and gathers the steady table `steady.csv`, the Bagnold
//! fits and the rate-dependence figure.

use crate::control::Session;
use crate::engine::Study;
use crate::figures::{self, RatePoint};
use crate::output::weighting;
use crate::rundir::{RunInfo, write_json};
use crate::study::Outcome;
use crate::summary::RunSummary;
use anyhow::{Context, Result};
use dem_analysis::{PowerLawFit, bagnold_fit, power_law_prefactor_fit};
use dem_core::{Integrator, NeighborFinder, PairLaw, StepHook, WallLaw};
use dem_io::SeriesWriter;
use dem_io::config::Config;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Runs the points of a sweep study into their subfolders of `dir`, then gathers them.
pub(crate) fn run_sweep<P, W, N, I, H>(
    study: &Study<P, W, N, I, H>,
    config: &Config,
    base: &Path,
    dir: &Path,
    session: &Session<'_>,
) -> Result<Outcome>
where
    P: PairLaw + Clone,
    W: WallLaw + Clone,
    N: NeighborFinder,
    I: Integrator + Clone,
    H: StepHook + Clone + Send + Sync,
{
    let lengths = if config.sweep.box_lengths.is_empty() {
        vec![config.cell.length]
    } else {
        config.sweep.box_lengths.clone()
    };
    let rates = if config.sweep.strain_rates_tcol.is_empty() {
        vec![config.shear.strain_rate_tcol]
    } else {
        config.sweep.strain_rates_tcol.clone()
    };
    println!(
        "sweep: {} box size(s) x {} strain rate(s) into {}",
        lengths.len(),
        rates.len(),
        dir.display()
    );
    let mut runs = Vec::new();
    for &l in &lengths {
        let mut prepared_config = config.clone();
        prepared_config.sweep = Default::default();
        prepared_config.cell.length = l;
        let from = if config.preparation.from.is_empty() {
            let prep_dir = dir.join(format!("prepared-L{l}"));
            let path = prep_dir.join("prepared.dem");
            if !path.exists() {
                println!("sweep: preparing L = {l} in {}", prep_dir.display());
                let text = prepared_config.to_toml_string()?;
                if study
                    .prepare_into(&prepared_config, &text, &prep_dir, session)?
                    .is_none()
                {
                    println!("continue with: dem resume {}", dir.display());
                    return Ok(Outcome::Stopped);
                }
            }
            absolute(&path)?
        } else {
            absolute(&base.join(&config.preparation.from))?
        };
        for &rate in &rates {
            let mut sub = prepared_config.clone();
            sub.shear.strain_rate_tcol = rate;
            sub.preparation.from = from.display().to_string();
            let text = sub
                .to_toml_string()
                .context("cannot write the sweep point's study")?;
            let sub_dir = dir.join(format!("L{l}-rate{rate:e}"));
            if RunInfo::load(&sub_dir).is_some_and(|i| i.status == "finished") {
                println!("sweep: {} finished before, skipped", sub_dir.display());
            } else {
                println!(
                    "sweep: run L = {l}, gamma_dot t_col = {rate:e} in {}",
                    sub_dir.display()
                );
                if let Some(link) = session.options.ranks {
                    // split: the other ranks follow this run
                    link.announce(true);
                }
                if study.run_study(&text, base, &sub_dir, session)? == Outcome::Stopped {
                    return Ok(Outcome::Stopped);
                }
            }
            runs.push((l, rate, sub_dir));
        }
    }
    gather_sweep(config, dir, &runs)?;
    Ok(Outcome::Finished)
}

fn absolute(path: &Path) -> Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("cannot resolve {}", path.display()))
}

/// One row of a sweep's `steady.csv`.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SteadyRow {
    /// Box side `L`.
    pub box_length: f64,
    /// Number of grains.
    pub grains: usize,
    /// `γ̇ t_col`.
    pub strain_rate_tcol: f64,
    /// Steady `P/k_n`.
    pub P_kn: f64,
    /// Its error.
    pub P_kn_error: f64,
    /// Steady kinetic `P/k_n`.
    pub Pkin_kn: f64,
    /// Its error.
    pub Pkin_kn_error: f64,
    /// Steady `τ/k_n = −σ_xz/k_n`.
    pub tau_kn: f64,
    /// Its error.
    pub tau_kn_error: f64,
    /// Whether the run's final window passed the steady-state tests
    /// ([`dem_analysis::Steadiness`]); a fit over runs that are not steady tests nothing.
    #[serde(default)]
    pub steady: bool,
    /// The run folder.
    pub run: String,
}

/// `summary.json` of a sweep.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct SweepSummary {
    /// Weighting of the mixing index.
    pub weighting: String,
    /// Bagnold fit `P/k_n = A (γ̇ t_col)^b` per box size, over its rates.
    pub bagnold_pressure: Vec<(f64, PowerLawFit)>,
    /// Bagnold fit of `τ/k_n = −σ_xz/k_n` per box size.
    pub bagnold_shear_stress: Vec<(f64, PowerLawFit)>,
    /// Prefactor of `P/k_n` at `b = 2`, per box size.
    pub bagnold_pressure_fixed_exponent: Vec<(f64, dem_analysis::PrefactorFit)>,
    /// Prefactor of `τ/k_n` at `b = 2`, per box size.
    pub bagnold_shear_stress_fixed_exponent: Vec<(f64, dem_analysis::PrefactorFit)>,
    /// What could not be computed.
    pub notes: Vec<String>,
}

/// Gathers the steady table `steady.csv`, the Bagnold fits (`summary.json`) and the
/// rate figure of a sweep.
pub(crate) fn gather_sweep(
    config: &Config,
    dir: &Path,
    runs: &[(f64, f64, PathBuf)],
) -> Result<()> {
    let mut rows = Vec::new();
    let mut out = SweepSummary {
        weighting: weighting(config).name().into(),
        ..Default::default()
    };
    for (l, rate, sub) in runs {
        let path = sub.join("summary.json");
        let s: RunSummary = serde_json::from_str(
            &std::fs::read_to_string(&path)
                .with_context(|| format!("cannot read {}", path.display()))?,
        )
        .with_context(|| format!("cannot parse {}", path.display()))?;
        match &s.summary.steady_state {
            Some(st) => rows.push(SteadyRow {
                box_length: *l,
                grains: s.grains,
                strain_rate_tcol: *rate,
                P_kn: st.pressure_kn.mean,
                P_kn_error: st.pressure_kn.error,
                Pkin_kn: st.kinetic_pressure_kn.mean,
                Pkin_kn_error: st.kinetic_pressure_kn.error,
                tau_kn: st.shear_stress_kn.mean,
                tau_kn_error: st.shear_stress_kn.error,
                steady: st.steadiness.steady,
                run: sub.display().to_string(),
            }),
            None => out
                .notes
                .push(format!("{}: no steady state, left out", sub.display())),
        }
    }
    let mut w = SeriesWriter::create(
        dir.join("steady.csv"),
        &[
            "values of each sweep run averaged over its last window (steady = whether that window passed the steady-state tests); tau = -sigma_xz; values over k_n",
        ],
    )?;
    for r in &rows {
        w.write(r)?;
        if !r.steady {
            out.notes.push(format!(
                "{}: its final window is not a steady state (see its summary.json); the fits include it",
                r.run
            ));
        }
    }
    let mut lengths: Vec<f64> = rows.iter().map(|r| r.box_length).collect();
    lengths.sort_by(f64::total_cmp);
    lengths.dedup();
    for &l in &lengths {
        let pts: Vec<&SteadyRow> = rows.iter().filter(|r| r.box_length == l).collect();
        let x: Vec<f64> = pts.iter().map(|r| r.strain_rate_tcol).collect();
        for (name, y, e) in [
            (
                "P",
                pts.iter().map(|r| r.P_kn).collect::<Vec<_>>(),
                pts.iter().map(|r| r.P_kn_error).collect::<Vec<_>>(),
            ),
            (
                "tau",
                pts.iter().map(|r| r.tau_kn).collect(),
                pts.iter().map(|r| r.tau_kn_error).collect(),
            ),
        ] {
            let errors = e
                .iter()
                .all(|v| *v > 0.0 && v.is_finite())
                .then_some(e.as_slice());
            match bagnold_fit(&x, &y, errors) {
                Ok(f) => {
                    if name == "P" {
                        out.bagnold_pressure.push((l, f));
                    } else {
                        out.bagnold_shear_stress.push((l, f));
                    }
                }
                Err(err) => out
                    .notes
                    .push(format!("L = {l}: no Bagnold fit of {name}: {err}")),
            }
            match power_law_prefactor_fit(&x, &y, errors, 2.0) {
                Ok(f) => {
                    if name == "P" {
                        out.bagnold_pressure_fixed_exponent.push((l, f));
                    } else {
                        out.bagnold_shear_stress_fixed_exponent.push((l, f));
                    }
                }
                Err(err) => out
                    .notes
                    .push(format!("L = {l}: no b = 2 prefactor fit of {name}: {err}")),
            }
        }
    }
    write_json(&dir.join("summary.json"), &out)?;
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)?;
    rate_figure(&plots.join("rate_dependence.png"), &rows, &out)?;
    println!(
        "sweep: {} runs gathered into {} and {}",
        rows.len(),
        dir.join("steady.csv").display(),
        dir.join("plots/rate_dependence.png").display()
    );
    Ok(())
}

/// The rate figure of a sweep's rows and fits ([`figures::rate_figure`]); with no
/// positive steady value to draw, a note instead of the figure.
pub(crate) fn rate_figure(path: &Path, rows: &[SteadyRow], fits: &SweepSummary) -> Result<()> {
    let points: Vec<RatePoint> = rows
        .iter()
        .map(|r| RatePoint {
            strain_rate_tcol: r.strain_rate_tcol,
            pressure_kn: r.P_kn,
            shear_stress_kn: r.tau_kn,
        })
        .collect();
    match figures::rate_figure(
        path,
        &points,
        &fits.bagnold_pressure,
        &fits.bagnold_shear_stress,
    ) {
        Err(e) if e.is_no_data() => {
            eprintln!("note: {e}");
            Ok(())
        }
        r => Ok(r?),
    }
}
