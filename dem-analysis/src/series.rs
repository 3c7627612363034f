//! Time-series tools: block-averaging errors (Flyvbjerg–Petersen), steady-state averages
//! over a final strain window, and the MSER estimate of the steady-state onset.

use crate::error::{AnalysisError, Result};
use serde::{Deserialize, Serialize};

/// Fewest blocks a blocking level may have to be used for the error estimate.
pub const MIN_BLOCKS: usize = 8;

/// One level of the blocking transformation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlockingLevel {
    /// Samples per block, `2^level`.
    pub block_size: usize,
    /// Number of blocks `n'`.
    pub blocks: usize,
    /// Error estimate of the mean, `sqrt(c₀' / (n' − 1))`, `c₀'` the (biased) variance of
    /// the block means.
    pub error: f64,
    /// Its own standard error, `error / sqrt(2 (n' − 1))`.
    pub error_of_error: f64,
}

/// The mean of a correlated series with its block-averaging error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockAverage {
    /// The sample mean.
    pub mean: f64,
    /// The standard error of the mean, read at the chosen blocking level.
    pub error: f64,
    /// The standard error of `error`.
    pub error_of_error: f64,
    /// Number of samples.
    pub samples: usize,
    /// Block size of the chosen level.
    pub block_size: usize,
    /// Whether a plateau was found; if not, `error` is the largest estimate over the
    /// levels with at least [`MIN_BLOCKS`] blocks (a conservative bound) and more data
    /// are needed for a reliable error.
    pub converged: bool,
    /// Every blocking level, from block size 1 up.
    pub levels: Vec<BlockingLevel>,
}

fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(AnalysisError::InvalidValue {
            what,
            index,
            value: values[index],
            allowed: "finite values",
        }),
        None => Ok(()),
    }
}

/// The median of `values`: the middle value, or the mean of the middle two for an even
/// count; NaN for none (NaN values sort last).
///
/// ```
/// use dem_analysis::median;
/// assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
/// assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
/// assert!(median(&[]).is_nan());
/// ```
pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Block averaging after Flyvbjerg & Petersen (J. Chem. Phys. 91, 461 (1989)).
///
/// The series is repeatedly halved into block means (a trailing odd sample is dropped at
/// each level). At each level the error of the mean is estimated as `sqrt(c₀'/(n'−1))`
/// with uncertainty `error/sqrt(2(n'−1))`. The estimate grows with block size while the
/// blocks are correlated and then stays flat; the chosen level is the first one whose
/// successor (with at least [`MIN_BLOCKS`] blocks) agrees with it within the successor's
/// uncertainty, and the successor's estimate is reported. Needs at least 2 samples.
pub fn block_average(values: &[f64]) -> Result<BlockAverage> {
    if values.len() < 2 {
        return Err(AnalysisError::TooFewPoints {
            what: "block averaging",
            needed: 2,
            found: values.len(),
        });
    }
    check_finite("block averaging", values)?;
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let mut levels = Vec::new();
    let mut x: Vec<f64> = values.to_vec();
    let mut block_size = 1;
    while x.len() >= 2 {
        let m = x.len();
        let level_mean = x.iter().sum::<f64>() / m as f64;
        let c0 = x.iter().map(|v| (v - level_mean).powi(2)).sum::<f64>() / m as f64;
        let error = (c0 / (m - 1) as f64).sqrt();
        levels.push(BlockingLevel {
            block_size,
            blocks: m,
            error,
            error_of_error: error / (2.0 * (m - 1) as f64).sqrt(),
        });
        x = x.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
        block_size *= 2;
    }
    let usable: Vec<&BlockingLevel> = levels
        .iter()
        .enumerate()
        .filter(|(k, l)| *k == 0 || l.blocks >= MIN_BLOCKS)
        .map(|(_, l)| l)
        .collect();
    let plateau = usable
        .windows(2)
        .find(|w| w[1].error - w[0].error <= w[1].error_of_error)
        .map(|w| *w[1]);
    let (chosen, converged) = match plateau {
        Some(level) => (level, true),
        None => {
            let worst = usable
                .iter()
                .copied()
                .max_by(|a, b| a.error.total_cmp(&b.error))
                .copied()
                .unwrap_or(levels[0]);
            (worst, false)
        }
    };
    Ok(BlockAverage {
        mean,
        error: chosen.error,
        error_of_error: chosen.error_of_error,
        samples: n,
        block_size: chosen.block_size,
        converged,
        levels,
    })
}

/// A steady-state average over the final strain window of a time series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SteadyState {
    /// Time average over the window.
    pub mean: f64,
    /// Its block-averaging standard error.
    pub error: f64,
    /// Whether the blocking analysis found a plateau (see [`BlockAverage::converged`]).
    pub converged: bool,
    /// Number of samples in the window.
    pub samples: usize,
    /// Strain of the first sample in the window.
    pub strain_start: f64,
    /// Strain of the last sample.
    pub strain_end: f64,
    /// Block size of the error estimate.
    pub block_size: usize,
}

/// The steady-state average of `values` over the last `window` strain units (SPEC
/// "Steady state"; the paper uses the last 300): the samples with
/// `strain ≥ strain_max − window`, `strain_max` the largest strain, averaged with a
/// block-averaging error ([`block_average`]). Samples need not be equally spaced in
/// strain, but the error assumes equal spacing in time.
pub fn steady_state_average(strain: &[f64], values: &[f64], window: f64) -> Result<SteadyState> {
    if strain.len() != values.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "steady-state values against strain",
            expected: strain.len(),
            found: values.len(),
        });
    }
    if !(window.is_finite() && window > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "window",
            value: window,
            allowed: "a finite strain window > 0",
        });
    }
    check_finite("strain", strain)?;
    check_finite("steady-state values", values)?;
    let Some(strain_max) = strain.iter().copied().reduce(f64::max) else {
        return Err(AnalysisError::TooFewPoints {
            what: "steady-state average",
            needed: 2,
            found: 0,
        });
    };
    let from = strain_max - window;
    let (s, v): (Vec<f64>, Vec<f64>) = strain
        .iter()
        .zip(values)
        .filter(|(s, _)| **s >= from)
        .map(|(s, v)| (*s, *v))
        .unzip();
    let block = block_average(&v).map_err(|e| match e {
        AnalysisError::TooFewPoints { needed, found, .. } => AnalysisError::TooFewPoints {
            what: "steady-state average (samples in the strain window)",
            needed,
            found,
        },
        other => other,
    })?;
    Ok(SteadyState {
        mean: block.mean,
        error: block.error,
        converged: block.converged,
        samples: v.len(),
        strain_start: s.iter().copied().fold(f64::INFINITY, f64::min),
        strain_end: s.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        block_size: block.block_size,
    })
}

/// The MSER estimate of where a series' initial transient ends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MserOnset {
    /// Index of the first sample kept (the truncation point `d·b`).
    pub index: usize,
    /// Batch size `b` used (1: plain MSER; 5: MSER-5).
    pub batch_size: usize,
    /// The minimal statistic `MSER(d) = Σ_{j≥d} (Z_j − Z̄_d)² / (k − d)²` (batches `j` from 0).
    pub statistic: f64,
}

/// The Marginal Standard Error Rule (White 1997; MSER-b with batch means of `batch_size`
/// samples): the truncation `d` (in batches) minimising `Σ_{j≥d} (Z_j − Z̄_d)² / (k − d)²`
/// over `d ≤ k/2`, `Z_j` the `k = ⌊n/b⌋` batch means (a trailing partial batch is
/// ignored). Restricting `d` to the first half is the usual rule: a minimum deeper than
/// that means the series has not reached a steady state. Needs at least 4 batches.
pub fn mser_onset(values: &[f64], batch_size: usize) -> Result<MserOnset> {
    if batch_size == 0 {
        return Err(AnalysisError::InvalidParameter {
            name: "batch_size",
            value: 0.0,
            allowed: "at least 1 sample per batch",
        });
    }
    check_finite("MSER series", values)?;
    let batches: Vec<f64> = values
        .chunks_exact(batch_size)
        .map(|c| c.iter().sum::<f64>() / batch_size as f64)
        .collect();
    let k = batches.len();
    if k < 4 {
        return Err(AnalysisError::TooFewPoints {
            what: "MSER onset (batches)",
            needed: 4 * batch_size,
            found: values.len(),
        });
    }
    // Suffix sums give every MSER(d) in O(k); centring on the overall mean first keeps
    // `s2 − s1²/m` free of cancellation when the mean is large against the spread.
    let centre = batches.iter().sum::<f64>() / k as f64;
    let batches: Vec<f64> = batches.iter().map(|z| z - centre).collect();
    let mut best = (0usize, f64::INFINITY);
    let (mut s1, mut s2) = (0.0, 0.0);
    let mut stats = vec![f64::INFINITY; k];
    for d in (0..k).rev() {
        s1 += batches[d];
        s2 += batches[d] * batches[d];
        let m = (k - d) as f64;
        let ss = (s2 - s1 * s1 / m).max(0.0);
        stats[d] = ss / (m * m);
    }
    for (d, &st) in stats.iter().enumerate().take(k / 2 + 1) {
        if st < best.1 {
            best = (d, st);
        }
    }
    Ok(MserOnset {
        index: best.0 * batch_size,
        batch_size,
        statistic: best.1,
    })
}
