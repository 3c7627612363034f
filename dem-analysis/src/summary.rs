//! The run summary: steady-state values with errors, the onset estimate, and the fits.

use crate::cubes::Weighting;
use crate::error::Result;
use crate::fit::{PowerLawFit, PrefactorFit, RelaxationFit};
use crate::series::{MserOnset, SteadyState, mser_onset, steady_state_average};
use crate::thermo::ThermoRow;
use serde::{Deserialize, Serialize};

/// Batch size of the MSER onset estimate in [`SteadyStateSummary::from_thermo`] (MSER-5,
/// the usual choice).
pub const MSER_BATCH: usize = 5;

/// Steady-state averages of a thermo series over its final strain window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SteadyStateSummary {
    /// The strain window (the last `window` strain units are averaged).
    pub window: f64,
    /// Steady `P/k_n`.
    pub pressure_kn: SteadyState,
    /// Steady kinetic part `(N/V) T / k_n`.
    pub kinetic_pressure_kn: SteadyState,
    /// Steady shear stress `τ/k_n = −σ_xz/k_n` (positive under shear).
    pub shear_stress_kn: SteadyState,
    /// Steady `σ_zz/k_n`.
    pub szz_kn: SteadyState,
    /// MSER-5 estimate of where the transient of `P/k_n` ends (`None` with too few rows).
    pub onset: Option<MserOnset>,
    /// The strain at that onset.
    pub onset_strain: Option<f64>,
    /// Whether the averaging window starts at or after the onset (`None` without onset):
    /// `false` warns that the window still holds part of the transient.
    pub window_after_onset: Option<bool>,
}

impl SteadyStateSummary {
    /// Averages a thermo series over its last `window` strain units
    /// ([`steady_state_average`]) and estimates the onset of `P/k_n` by MSER-5.
    pub fn from_thermo(rows: &[ThermoRow], window: f64) -> Result<Self> {
        let strain: Vec<f64> = rows.iter().map(|r| r.strain).collect();
        let series = |f: fn(&ThermoRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
        let p = series(|r| r.P_kn);
        let pressure_kn = steady_state_average(&strain, &p, window)?;
        let kinetic_pressure_kn = steady_state_average(&strain, &series(|r| r.Pkin_kn), window)?;
        let shear_stress_kn =
            steady_state_average(&strain, &series(|r| r.shear_stress_kn()), window)?;
        let szz_kn = steady_state_average(&strain, &series(|r| r.szz_kn), window)?;
        let onset = mser_onset(&p, MSER_BATCH).ok();
        let onset_strain = onset.and_then(|o| strain.get(o.index).copied());
        let window_after_onset = onset_strain.map(|s| pressure_kn.strain_start >= s);
        Ok(Self {
            window,
            pressure_kn,
            kinetic_pressure_kn,
            shear_stress_kn,
            szz_kn,
            onset,
            onset_strain,
            window_after_onset,
        })
    }
}

/// The summary of a run or a sweep, for the summary output file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Summary {
    /// The weighting of the mixing index in the run's mixing output.
    pub weighting: Weighting,
    /// The imposed strain rate `γ̇ t_col`, if one run.
    pub strain_rate_tcol: Option<f64>,
    /// Steady-state values with errors.
    pub steady_state: Option<SteadyStateSummary>,
    /// The relaxation fit after the shear is switched off.
    pub relaxation: Option<RelaxationFit>,
    /// Bagnold fit of steady `P/k_n` against `γ̇ t_col`.
    pub bagnold_pressure: Option<PowerLawFit>,
    /// Bagnold fit of steady `τ/k_n` against `γ̇ t_col`.
    pub bagnold_shear_stress: Option<PowerLawFit>,
    /// Prefactor of steady `P/k_n` at the fixed Bagnold exponent `b = 2`.
    pub bagnold_pressure_fixed_exponent: Option<PrefactorFit>,
    /// Prefactor of steady `τ/k_n` at the fixed Bagnold exponent `b = 2`.
    pub bagnold_shear_stress_fixed_exponent: Option<PrefactorFit>,
}
