//! Least-squares fits with standard errors: the Bagnold power law `A (γ̇ t_col)^b`
//! (log-log weighted linear least squares) and the relaxation `P(t) ~ exp(−t/τ_r)`
//! (Levenberg–Marquardt). Every linear solve goes through `faer`.

use crate::error::{AnalysisError, Result};
use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;
use faer::{Mat, Side};
use serde::{Deserialize, Serialize};

/// How the parameter covariance is scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorScaling {
    /// Standard errors of the data were given and taken as absolute: covariance
    /// `(JᵀWJ)⁻¹`, `W = diag(1/σ_i²)`.
    Absolute,
    /// No data errors were given: covariance `s² (JᵀJ)⁻¹` with the residual variance
    /// `s² = RSS/(n − p)`.
    ResidualVariance,
}

/// The solution of a weighted linear least-squares problem.
#[derive(Debug, Clone, PartialEq)]
struct LinearSolution {
    params: Vec<f64>,
    /// `(AᵀWA)⁻¹`, unscaled.
    normal_inverse: Mat<f64>,
    /// `Σ w_i (y_i − (A p)_i)²`.
    weighted_rss: f64,
}

/// Solves `min Σ w_i (y_i − Σ_j A_ij p_j)²` by a column-pivoted QR of the weighted
/// design matrix, with `(AᵀWA)⁻¹` from a Cholesky factorisation. `design(i, j)` gives
/// `A_ij`.
fn weighted_linear_least_squares(
    what: &'static str,
    n: usize,
    p: usize,
    design: impl Fn(usize, usize) -> f64,
    y: &[f64],
    weights: &[f64],
) -> Result<LinearSolution> {
    let sqrt_w: Vec<f64> = weights.iter().map(|w| w.sqrt()).collect();
    let a = Mat::from_fn(n, p, |i, j| sqrt_w[i] * design(i, j));
    let b = Mat::from_fn(n, 1, |i, _| sqrt_w[i] * y[i]);
    let qr = a.col_piv_qr();
    // Rank check on the triangular factor: a tiny trailing pivot means the columns are
    // (numerically) dependent.
    let r = qr.thin_R();
    let r00 = r[(0, 0)].abs();
    for k in 0..p {
        let rkk = r[(k, k)].abs();
        if !(rkk.is_finite() && rkk > 1e-12 * r00) || r00 == 0.0 {
            return Err(AnalysisError::SingularFit { what });
        }
    }
    let x = qr.solve_lstsq(&b);
    let normal = a.transpose() * &a;
    let llt = normal
        .llt(Side::Lower)
        .map_err(|_| AnalysisError::SingularFit { what })?;
    let normal_inverse = llt.inverse();
    let params: Vec<f64> = (0..p).map(|j| x[(j, 0)]).collect();
    let weighted_rss = (0..n)
        .map(|i| {
            let fit: f64 = (0..p).map(|j| design(i, j) * params[j]).sum();
            weights[i] * (y[i] - fit).powi(2)
        })
        .sum();
    if params.iter().any(|v| !v.is_finite()) {
        return Err(AnalysisError::SingularFit { what });
    }
    Ok(LinearSolution {
        params,
        normal_inverse,
        weighted_rss,
    })
}

fn check_series(what: &'static str, values: &[f64], positive: bool) -> Result<()> {
    for (index, &value) in values.iter().enumerate() {
        let ok = value.is_finite() && (!positive || value > 0.0);
        if !ok {
            return Err(AnalysisError::InvalidValue {
                what,
                index,
                value,
                allowed: if positive {
                    "finite values > 0 (a logarithm is taken)"
                } else {
                    "finite values"
                },
            });
        }
    }
    Ok(())
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<()> {
    if expected == found {
        Ok(())
    } else {
        Err(AnalysisError::LengthMismatch {
            what,
            expected,
            found,
        })
    }
}

/// A power-law fit `y = A x^b` with standard errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PowerLawFit {
    /// Prefactor `A`.
    pub prefactor: f64,
    /// Standard error of `A` by the delta method, `A · σ(ln A)` (the distribution of `A` is
    /// log-normal; [`PowerLawFit::ln_prefactor_error`] is the exact Gaussian one).
    pub prefactor_error: f64,
    /// `ln A`.
    pub ln_prefactor: f64,
    /// Standard error of `ln A`.
    pub ln_prefactor_error: f64,
    /// Exponent `b`.
    pub exponent: f64,
    /// Standard error of `b`.
    pub exponent_error: f64,
    /// Covariance of `(ln A, b)`.
    pub covariance_ln_prefactor_exponent: f64,
    /// `χ² = Σ w_i (ln y_i − ln A − b ln x_i)²` (with unit weights when no errors given).
    pub chi_square: f64,
    /// Degrees of freedom `n − 2`.
    pub degrees_of_freedom: usize,
    /// Number of points.
    pub points: usize,
    /// How the covariance was scaled.
    pub error_scaling: ErrorScaling,
}

impl PowerLawFit {
    /// The fitted `A x^b`.
    pub fn evaluate(&self, x: f64) -> f64 {
        self.prefactor * x.powf(self.exponent)
    }
}

/// Fits `y = A x^b` by weighted linear least squares on `ln y = ln A + b ln x`.
///
/// With `y_errors` (standard errors `σ_i` of `y_i`), the weights are `1/σ_ln,i²` with
/// `σ_ln,i = σ_i / y_i` and the covariance is absolute; without, the weights are equal and
/// the covariance is scaled by the residual variance (then at least 3 points are needed).
/// Every `x`, `y` and `σ` must be finite and positive.
pub fn power_law_fit(x: &[f64], y: &[f64], y_errors: Option<&[f64]>) -> Result<PowerLawFit> {
    const WHAT: &str = "power-law fit";
    let n = x.len();
    check_len("power-law fit: y against x", n, y.len())?;
    check_series("power-law fit: x", x, true)?;
    check_series("power-law fit: y", y, true)?;
    let (weights, scaling, needed) = match y_errors {
        Some(err) => {
            check_len("power-law fit: y errors against x", n, err.len())?;
            check_series("power-law fit: y errors", err, true)?;
            let w = err
                .iter()
                .zip(y)
                .map(|(s, y)| (y / s).powi(2))
                .collect::<Vec<_>>();
            (w, ErrorScaling::Absolute, 2)
        }
        None => (vec![1.0; n], ErrorScaling::ResidualVariance, 3),
    };
    if n < needed {
        return Err(AnalysisError::TooFewPoints {
            what: WHAT,
            needed,
            found: n,
        });
    }
    let ln_x: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ln_y: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    // Centre ln x for conditioning: ln y = c + b (ln x − m), ln A = c − b m.
    let m = ln_x.iter().sum::<f64>() / n as f64;
    let sol = weighted_linear_least_squares(
        WHAT,
        n,
        2,
        |i, j| if j == 0 { 1.0 } else { ln_x[i] - m },
        &ln_y,
        &weights,
    )?;
    let dof = n - 2;
    let scale = match scaling {
        ErrorScaling::Absolute => 1.0,
        ErrorScaling::ResidualVariance => sol.weighted_rss / dof as f64,
    };
    let cov = |a: usize, b: usize| scale * sol.normal_inverse[(a, b)];
    let (c, b) = (sol.params[0], sol.params[1]);
    let ln_a = c - b * m;
    // Var(c − b m) = Var c + m² Var b − 2 m Cov(c, b); Cov(ln A, b) = Cov(c, b) − m Var b.
    let var_ln_a = (cov(0, 0) + m * m * cov(1, 1) - 2.0 * m * cov(0, 1)).max(0.0);
    let cov_ln_a_b = cov(0, 1) - m * cov(1, 1);
    let prefactor = ln_a.exp();
    Ok(PowerLawFit {
        prefactor,
        prefactor_error: prefactor * var_ln_a.sqrt(),
        ln_prefactor: ln_a,
        ln_prefactor_error: var_ln_a.sqrt(),
        exponent: b,
        exponent_error: cov(1, 1).max(0.0).sqrt(),
        covariance_ln_prefactor_exponent: cov_ln_a_b,
        chi_square: sol.weighted_rss,
        degrees_of_freedom: dof,
        points: n,
        error_scaling: scaling,
    })
}

/// The Bagnold fit (SPEC "Bagnold scaling"): steady `P/k_n` or `τ/k_n` against
/// `γ̇ t_col` as `A (γ̇ t_col)^b` (the paper: `A ≈ 180` for P and 62 for τ, `b = 2`).
/// The same as [`power_law_fit`]; use the shear stress `τ = −σ_xz` (positive), not
/// `σ_xz`, and pass only the rates that belong to the regime being fitted.
pub fn bagnold_fit(
    strain_rate_tcol: &[f64],
    stress_kn: &[f64],
    stress_errors: Option<&[f64]>,
) -> Result<PowerLawFit> {
    power_law_fit(strain_rate_tcol, stress_kn, stress_errors)
}

/// A prefactor fit `y = A x^b` at a fixed exponent `b` (e.g. Bagnold's `b = 2`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PrefactorFit {
    /// Prefactor `A`.
    pub prefactor: f64,
    /// Standard error of `A` by the delta method, `A · σ(ln A)`.
    pub prefactor_error: f64,
    /// `ln A`.
    pub ln_prefactor: f64,
    /// Standard error of `ln A`.
    pub ln_prefactor_error: f64,
    /// The fixed exponent `b`.
    pub exponent: f64,
    /// `χ²` of the log residuals.
    pub chi_square: f64,
    /// Degrees of freedom `n − 1`.
    pub degrees_of_freedom: usize,
    /// Number of points.
    pub points: usize,
    /// How the covariance was scaled.
    pub error_scaling: ErrorScaling,
}

/// Fits the prefactor `A` of `y = A x^b` at a fixed exponent `b` by weighted least
/// squares on `ln y − b ln x = ln A` (the paper quotes `A ≈ 180` for P and 62 for τ at
/// `b = 2`). Errors and weights as in [`power_law_fit`]; without `y_errors` at least 2
/// points are needed, with them 1.
pub fn power_law_prefactor_fit(
    x: &[f64],
    y: &[f64],
    y_errors: Option<&[f64]>,
    exponent: f64,
) -> Result<PrefactorFit> {
    const WHAT: &str = "power-law prefactor fit";
    let n = x.len();
    check_len("power-law prefactor fit: y against x", n, y.len())?;
    check_series("power-law prefactor fit: x", x, true)?;
    check_series("power-law prefactor fit: y", y, true)?;
    if !exponent.is_finite() {
        return Err(AnalysisError::InvalidParameter {
            name: "exponent",
            value: exponent,
            allowed: "a finite exponent",
        });
    }
    let (weights, scaling, needed) = match y_errors {
        Some(err) => {
            check_len("power-law prefactor fit: y errors against x", n, err.len())?;
            check_series("power-law prefactor fit: y errors", err, true)?;
            let w = err.iter().zip(y).map(|(s, y)| (y / s).powi(2)).collect();
            (w, ErrorScaling::Absolute, 1)
        }
        None => (vec![1.0; n], ErrorScaling::ResidualVariance, 2),
    };
    if n < needed {
        return Err(AnalysisError::TooFewPoints {
            what: WHAT,
            needed,
            found: n,
        });
    }
    let target: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(x, y)| y.ln() - exponent * x.ln())
        .collect();
    let sol = weighted_linear_least_squares(WHAT, n, 1, |_, _| 1.0, &target, &weights)?;
    let dof = n - 1;
    let scale = match scaling {
        ErrorScaling::Absolute => 1.0,
        ErrorScaling::ResidualVariance => sol.weighted_rss / dof as f64,
    };
    let ln_a = sol.params[0];
    let ln_a_error = (scale * sol.normal_inverse[(0, 0)]).max(0.0).sqrt();
    let prefactor = ln_a.exp();
    Ok(PrefactorFit {
        prefactor,
        prefactor_error: prefactor * ln_a_error,
        ln_prefactor: ln_a,
        ln_prefactor_error: ln_a_error,
        exponent,
        chi_square: sol.weighted_rss,
        degrees_of_freedom: dof,
        points: n,
        error_scaling: scaling,
    })
}

/// The model of a relaxation fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RelaxationModel {
    /// `P(t) = A exp(−(t − t₀)/τ_r)`: SPEC's form, for a pressure that decays to zero
    /// once the shear is off (the paper: every macroscopic variable decays to zero).
    #[default]
    PureExponential,
    /// `P(t) = P∞ + A exp(−(t − t₀)/τ_r)`, for a decay to a non-zero plateau.
    WithOffset,
}

/// Settings of a relaxation fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RelaxationSettings {
    /// The model.
    pub model: RelaxationModel,
    /// Collision time `t_col` for the reported `t_col/τ_r` (default `sqrt(1/17e6)`), in
    /// the same unit as the times.
    pub collision_time: f64,
    /// Most Levenberg–Marquardt iterations.
    pub max_iterations: usize,
}

impl Default for RelaxationSettings {
    fn default() -> Self {
        Self {
            model: RelaxationModel::PureExponential,
            collision_time: crate::thermo::collision_time(crate::thermo::PAPER_NORMAL_STIFFNESS),
            max_iterations: 200,
        }
    }
}

/// An exponential relaxation fit with standard errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RelaxationFit {
    /// The model fitted.
    pub model: RelaxationModel,
    /// Time origin `t₀`: the first sample's time (the amplitude is the decaying part there).
    pub time_origin: f64,
    /// Amplitude `A`.
    pub amplitude: f64,
    /// Standard error of `A`.
    pub amplitude_error: f64,
    /// Relaxation time `τ_r`.
    pub relaxation_time: f64,
    /// Standard error of `τ_r`.
    pub relaxation_time_error: f64,
    /// Plateau `P∞` (only for [`RelaxationModel::WithOffset`]).
    pub offset: Option<f64>,
    /// Standard error of `P∞`.
    pub offset_error: Option<f64>,
    /// The collision time `t_col` used.
    pub collision_time: f64,
    /// `t_col/τ_r` (SPEC: the reported relaxation rate; the paper finds ≈ 2e-6).
    pub rate_tcol: f64,
    /// Standard error of `t_col/τ_r`.
    pub rate_tcol_error: f64,
    /// `χ²` (weighted residual sum of squares; unweighted when no errors given).
    pub chi_square: f64,
    /// Degrees of freedom `n − p`.
    pub degrees_of_freedom: usize,
    /// Levenberg–Marquardt iterations used.
    pub iterations: usize,
    /// How the covariance was scaled.
    pub error_scaling: ErrorScaling,
}

impl RelaxationFit {
    /// The fitted model at time `t`.
    pub fn evaluate(&self, t: f64) -> f64 {
        self.offset.unwrap_or(0.0)
            + self.amplitude * (-(t - self.time_origin) / self.relaxation_time).exp()
    }
}

/// The relaxation model in normalised units `s = (t − t₀)/T`, `f = y/Y`, with parameters
/// `[a, k]` or `[a, k, c]`: `f = c + a exp(−k s)`.
struct Normalised<'a> {
    s: &'a [f64],
    f: &'a [f64],
    w: &'a [f64],
    offset: bool,
}

impl Normalised<'_> {
    fn params(&self) -> usize {
        if self.offset { 3 } else { 2 }
    }

    fn value(&self, p: &[f64], s: f64) -> f64 {
        let c = if self.offset { p[2] } else { 0.0 };
        c + p[0] * (-p[1] * s).exp()
    }

    fn rss(&self, p: &[f64]) -> f64 {
        self.s
            .iter()
            .zip(self.f)
            .zip(self.w)
            .map(|((&s, &f), &w)| w * (f - self.value(p, s)).powi(2))
            .sum()
    }

    /// `JᵀWJ` and `JᵀW r` at `p`.
    fn normal_equations(&self, p: &[f64]) -> (Mat<f64>, Mat<f64>) {
        let np = self.params();
        let mut jtj = Mat::<f64>::zeros(np, np);
        let mut jtr = Mat::<f64>::zeros(np, 1);
        for ((&s, &f), &w) in self.s.iter().zip(self.f).zip(self.w) {
            let e = (-p[1] * s).exp();
            let grad = [e, -p[0] * s * e, 1.0];
            let r = f - self.value(p, s);
            for a in 0..np {
                jtr[(a, 0)] += w * grad[a] * r;
                for b in 0..np {
                    jtj[(a, b)] += w * grad[a] * grad[b];
                }
            }
        }
        (jtj, jtr)
    }

    /// Initial guess: for each rate `k` on a log grid (τ from 10⁻³ to 10² window lengths)
    /// the linear parameters are solved exactly; the best grid point wins.
    fn initial_guess(&self) -> Option<Vec<f64>> {
        let n = self.s.len();
        let mut best: Option<(f64, Vec<f64>)> = None;
        for g in 0..=100 {
            let k = 10f64.powf(-2.0 + 5.0 * g as f64 / 100.0);
            let basis: Vec<f64> = self.s.iter().map(|s| (-k * s).exp()).collect();
            let np = if self.offset { 2 } else { 1 };
            let Ok(sol) = weighted_linear_least_squares(
                "relaxation initial guess",
                n,
                np,
                |i, j| if j == 0 { basis[i] } else { 1.0 },
                self.f,
                self.w,
            ) else {
                continue;
            };
            let mut p = vec![sol.params[0], k];
            if self.offset {
                p.push(sol.params[1]);
            }
            let rss = self.rss(&p);
            if best.as_ref().is_none_or(|(b, _)| rss < *b) {
                best = Some((rss, p));
            }
        }
        best.map(|(_, p)| p)
    }
}

/// Fits `P(t) ~ exp(−t/τ_r)` (SPEC "Relaxation"), optionally with a plateau, by
/// Levenberg–Marquardt from a grid-search initial guess, and reports `t_col/τ_r`.
///
/// The times and values are normalised (`s = (t − t₀)/(t_max − t₀)`, `f = P/max|P|`)
/// for conditioning and the results transformed back. With `errors` (standard errors of
/// the values) the fit is weighted and the covariance absolute; without, unweighted and
/// scaled by the residual variance. Needs more points than parameters (3 or 4 at least),
/// strictly increasing times, and a non-zero signal.
pub fn relaxation_fit(
    times: &[f64],
    values: &[f64],
    errors: Option<&[f64]>,
    settings: &RelaxationSettings,
) -> Result<RelaxationFit> {
    const WHAT: &str = "relaxation fit";
    let n = times.len();
    check_len("relaxation fit: values against times", n, values.len())?;
    check_series("relaxation fit: times", times, false)?;
    check_series("relaxation fit: values", values, false)?;
    let tc = settings.collision_time;
    if !(tc.is_finite() && tc > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "collision_time",
            value: tc,
            allowed: "a finite value > 0",
        });
    }
    let offset = settings.model == RelaxationModel::WithOffset;
    let np = if offset { 3 } else { 2 };
    if n <= np {
        return Err(AnalysisError::TooFewPoints {
            what: WHAT,
            needed: np + 1,
            found: n,
        });
    }
    for k in 1..n {
        if times[k] <= times[k - 1] {
            return Err(AnalysisError::InvalidValue {
                what: "relaxation fit: times",
                index: k,
                value: times[k],
                allowed: "strictly increasing times",
            });
        }
    }
    let t0 = times[0];
    let span = times[n - 1] - t0;
    let scale_y = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(span > 0.0 && span.is_finite()) || scale_y == 0.0 {
        return Err(AnalysisError::SingularFit { what: WHAT });
    }
    let (w, scaling) = match errors {
        Some(err) => {
            check_len("relaxation fit: errors against times", n, err.len())?;
            check_series("relaxation fit: errors", err, true)?;
            let w: Vec<f64> = err.iter().map(|e| (scale_y / e).powi(2)).collect();
            (w, ErrorScaling::Absolute)
        }
        None => (vec![1.0; n], ErrorScaling::ResidualVariance),
    };
    let s: Vec<f64> = times.iter().map(|t| (t - t0) / span).collect();
    let f: Vec<f64> = values.iter().map(|v| v / scale_y).collect();
    let model = Normalised {
        s: &s,
        f: &f,
        w: &w,
        offset,
    };
    let mut p = model
        .initial_guess()
        .ok_or(AnalysisError::SingularFit { what: WHAT })?;
    let mut rss = model.rss(&p);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < settings.max_iterations {
        iterations += 1;
        let (jtj, jtr) = model.normal_equations(&p);
        let mut damped = jtj.clone();
        for a in 0..np {
            damped[(a, a)] += lambda * jtj[(a, a)].max(1e-300);
        }
        let step = match damped.llt(Side::Lower) {
            Ok(llt) => llt.solve(&jtr),
            Err(_) => {
                lambda *= 10.0;
                if lambda > 1e20 {
                    break;
                }
                continue;
            }
        };
        let trial: Vec<f64> = (0..np).map(|a| p[a] + step[(a, 0)]).collect();
        let trial_rss = model.rss(&trial);
        if trial[1] > 0.0 && trial_rss.is_finite() && trial_rss <= rss {
            let small_step = (0..np).all(|a| step[(a, 0)].abs() <= 1e-10 * (p[a].abs() + 1e-10));
            let small_gain = rss - trial_rss <= 1e-14 * rss.max(1e-300);
            p = trial;
            rss = trial_rss;
            lambda = (lambda / 10.0).max(1e-12);
            if small_step || small_gain {
                converged = true;
                break;
            }
        } else {
            lambda *= 10.0;
            // No step along the gradient lowers the sum any more: a minimum.
            if lambda > 1e12 {
                converged = true;
                break;
            }
        }
    }
    if !converged {
        return Err(AnalysisError::NoConvergence {
            what: WHAT,
            iterations,
        });
    }
    let (jtj, _) = model.normal_equations(&p);
    let inverse = jtj
        .llt(Side::Lower)
        .map_err(|_| AnalysisError::SingularFit { what: WHAT })?
        .inverse();
    let dof = n - np;
    let variance_scale = match scaling {
        ErrorScaling::Absolute => 1.0,
        ErrorScaling::ResidualVariance => rss / dof as f64,
    };
    let sd = |a: usize| (variance_scale * inverse[(a, a)]).max(0.0).sqrt();
    let (a, k) = (p[0], p[1]);
    let relaxation_time = span / k;
    let chi_square = match scaling {
        ErrorScaling::Absolute => rss,
        ErrorScaling::ResidualVariance => rss * scale_y * scale_y,
    };
    Ok(RelaxationFit {
        model: settings.model,
        time_origin: t0,
        amplitude: a * scale_y,
        amplitude_error: sd(0) * scale_y,
        relaxation_time,
        relaxation_time_error: span * sd(1) / (k * k),
        offset: offset.then(|| p[2] * scale_y),
        offset_error: offset.then(|| sd(2) * scale_y),
        collision_time: tc,
        rate_tcol: tc * k / span,
        rate_tcol_error: tc * sd(1) / span,
        chi_square,
        degrees_of_freedom: dof,
        iterations,
        error_scaling: scaling,
    })
}
