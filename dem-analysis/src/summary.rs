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
    /// Whether the window is a steady state by the tests above, and why not.
    #[serde(default)]
    pub steadiness: Steadiness,
}

/// The verdict on an averaging window: steady only when the MSER onset of `P/k_n` lies
/// inside the series (not at the limit of its search, half the series), the window
/// starts after it, and the block-averaging errors of `P/k_n` and `τ/k_n` converged.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Steadiness {
    /// Every test passed.
    pub steady: bool,
    /// Why not, one sentence per failed test (empty when steady).
    pub reasons: Vec<String>,
}

impl Steadiness {
    /// The verdict for `samples` samples of `P/k_n` with these results.
    pub fn judge(
        samples: usize,
        onset: Option<MserOnset>,
        window_after_onset: Option<bool>,
        pressure: &SteadyState,
        shear_stress: &SteadyState,
    ) -> Self {
        let mut reasons = Vec::new();
        match onset {
            None => reasons.push(format!(
                "too few samples ({samples}) for the MSER-{MSER_BATCH} onset test (at least {})",
                4 * MSER_BATCH
            )),
            Some(o) => {
                let batches = samples / o.batch_size.max(1);
                if o.index / o.batch_size.max(1) >= batches / 2 {
                    reasons.push(
                        "the MSER onset of P lies at the limit of its search (half the series): P is still drifting"
                            .to_string(),
                    );
                } else if window_after_onset == Some(false) {
                    reasons.push(
                        "the averaging window starts before the MSER onset of P: it holds part of the transient"
                            .to_string(),
                    );
                }
            }
        }
        for (name, s) in [("P", pressure), ("tau", shear_stress)] {
            if !s.converged {
                reasons.push(format!(
                    "the block-averaging error of {name} did not converge (too few independent blocks in the window)"
                ));
            }
        }
        Self {
            steady: reasons.is_empty(),
            reasons,
        }
    }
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
        let steadiness = Steadiness::judge(
            p.len(),
            onset,
            window_after_onset,
            &pressure_kn,
            &shear_stress_kn,
        );
        Ok(Self {
            window,
            pressure_kn,
            kinetic_pressure_kn,
            shear_stress_kn,
            szz_kn,
            onset,
            onset_strain,
            window_after_onset,
            steadiness,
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
