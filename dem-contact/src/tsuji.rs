//! Tsuji's normal damping for the Hertz law and the coefficient of restitution it gives.
//!
//! With `F_n = k_n a δ − α sqrt(m* k_n a) v_n`, `a = sqrt(R* δ)`, a head-on collision
//! rebounds with a restitution `e` that depends on `α` alone (not on sizes, masses or
//! speed). Tsuji's polynomial `α(e)` (SPEC) gives `α(0.5) = 0.34074`, which rebounds with
//! `e ≈ 0.616` in this Hertz form (LAMMPS gives the same). [`alpha_for_restitution`]
//! finds instead the `α` for which the measured `e` equals the requested one.

use crate::error::{ContactError, check};

/// Tsuji's polynomial `α(e) = 1.2728 − 4.2783e + 11.087e² − 22.348e³ + 27.467e⁴ −
/// 18.022e⁵ + 4.8218e⁶` (the paper's and LAMMPS's `damping tsuji`).
pub fn tsuji_polynomial_alpha(restitution: f64) -> f64 {
    let e = restitution;
    let coefficients = [1.2728, -4.2783, 11.087, -22.348, 27.467, -18.022, 4.8218];
    coefficients.iter().rev().fold(0.0, |acc, &c| acc * e + c)
}

/// How the damping constant `α` is derived from the requested restitution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DampingMode {
    /// Tsuji's polynomial (the paper's runs; rebounds with `e ≈ 0.616` for `e = 0.5`).
    #[default]
    PaperPolynomial,
    /// `α` found numerically so that the head-on restitution equals the requested `e`.
    Exact,
}

impl DampingMode {
    /// The `α` for a requested restitution.
    pub fn alpha(self, restitution: f64) -> Result<f64, ContactError> {
        check(
            "restitution",
            restitution,
            restitution > 0.0 && restitution <= 1.0,
            "0 < e <= 1",
        )?;
        match self {
            DampingMode::PaperPolynomial => Ok(tsuji_polynomial_alpha(restitution)),
            DampingMode::Exact => alpha_for_restitution(restitution),
        }
    }
}

/// Restitution of a head-on Hertz–Tsuji collision with damping constant `α`, from the
/// dimensionless equation `x'' = −x^{3/2} − α x^{1/4} x'`, `x(0) = 0`, `x'(0) = 1`
/// (overlap `x`), integrated with classical Runge–Kutta until the overlap returns to
/// zero. The normal force is not clamped when it turns attractive (as in SPEC and
/// LAMMPS). Returns `e = −x'` at separation (0 if the grains never separate).
pub fn restitution_for_alpha(alpha: f64) -> f64 {
    // The contact lasts about 3.2 time units for alpha = 0; steps of 2e-5 resolve the
    // x^{1/4} onset to ~1e-6 in e (checked against halving the step).
    let h = 2e-5;
    let accel = |x: f64, v: f64| {
        let xp = x.max(0.0);
        -xp * xp.sqrt() - alpha * xp.sqrt().sqrt() * v
    };
    let (mut x, mut v) = (0.0_f64, 1.0_f64);
    for _ in 0..5_000_000 {
        let (k1x, k1v) = (v, accel(x, v));
        let (k2x, k2v) = (
            v + 0.5 * h * k1v,
            accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v),
        );
        let (k3x, k3v) = (
            v + 0.5 * h * k2v,
            accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v),
        );
        let (k4x, k4v) = (v + h * k3v, accel(x + h * k3x, v + h * k3v));
        let x_new = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let v_new = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if x_new <= 0.0 && v_new < 0.0 {
            // linear interpolation of v at the crossing
            let s = x / (x - x_new);
            return -(v + s * (v_new - v));
        }
        x = x_new;
        v = v_new;
        if v >= 0.0 && x > 0.0 && v.abs() < 1e-14 {
            return 0.0;
        }
    }
    0.0
}

/// The damping constant `α` for which a head-on Hertz–Tsuji collision rebounds with
/// restitution `e` (bisection on [`restitution_for_alpha`], monotone decreasing in `α`).
/// About 0.4817 for `e = 0.5`.
pub fn alpha_for_restitution(restitution: f64) -> Result<f64, ContactError> {
    check(
        "restitution",
        restitution,
        restitution > 0.0 && restitution <= 1.0,
        "0 < e <= 1",
    )?;
    if restitution >= 1.0 {
        return Ok(0.0);
    }
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    while restitution_for_alpha(hi) > restitution {
        hi *= 2.0;
        if hi > 1e3 {
            return Err(ContactError::InvalidParameter {
                name: "restitution",
                value: restitution,
                allowed: "a restitution reachable with alpha <= 1000",
            });
        }
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if restitution_for_alpha(mid) > restitution {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-10 {
            break;
        }
    }
    Ok(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn polynomial_at_half() {
        // SPEC: alpha(0.5) = 0.34074 (five digits)
        assert_relative_eq!(tsuji_polynomial_alpha(0.5), 0.34074, epsilon = 5e-5);
    }

    #[test]
    fn paper_alpha_rebounds_at_0616() {
        let e = restitution_for_alpha(tsuji_polynomial_alpha(0.5));
        assert!((e - 0.616).abs() < 0.003, "e = {e}");
        assert_relative_eq!(restitution_for_alpha(0.0), 1.0, epsilon = 1e-6);
    }

    #[test]
    fn exact_alpha_inverts() {
        let a = alpha_for_restitution(0.5).unwrap();
        assert!((a - 0.4817).abs() < 5e-4, "alpha = {a}");
        assert_relative_eq!(restitution_for_alpha(a), 0.5, epsilon = 1e-7);
        assert!(alpha_for_restitution(0.0).is_err());
        assert!(alpha_for_restitution(1.5).is_err());
    }
}
