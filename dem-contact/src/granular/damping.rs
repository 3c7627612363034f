//! Normal damping models (LAMMPS `pair granular`'s `damping velocity`, `mass_velocity`,
//! `viscoelastic`, `tsuji`): the damping force is `F_damp = −η v_n` with the
//! prefactor `η` below; the tangential damping is `η_t = x_γt η` (the tangential
//! model's ratio).

use super::{GranularError, check};
use crate::tsuji::DampingMode;
use serde::{Deserialize, Serialize};

/// A normal damping model: the prefactor `η` of `F_damp = −η v_n`.
pub trait DampingModel: Copy + Send + Sync + std::fmt::Debug {
    /// The LAMMPS keyword of the model, for messages.
    const NAME: &'static str;

    /// `η` for reduced mass `m*`, normal stiffness factor `k_fac` and contact radius `a`.
    fn prefactor(&self, reduced_mass: f64, stiffness: f64, contact_radius: f64) -> f64;

    /// Checks the parameters.
    fn validate(&self) -> Result<(), GranularError>;
}

/// `η = η_n0` (LAMMPS `damping velocity`; `η_n0` in force per velocity).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityDamping {
    /// `η_n0`.
    pub coefficient: f64,
}

/// `η = η_n0 m*` (LAMMPS `damping mass_velocity`; `η_n0` in 1/time).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassVelocityDamping {
    /// `η_n0`.
    pub coefficient: f64,
}

/// `η = η_n0 a m*` (LAMMPS `damping viscoelastic`, the default of `pair granular`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViscoelasticDamping {
    /// `η_n0` (1/(time·length)).
    pub coefficient: f64,
}

/// Tsuji's `η = α sqrt(m* k_fac)` (LAMMPS `damping tsuji`, whose coefficient is the
/// restitution `e` and `α` Tsuji's polynomial of it). Deserialized from
/// `{ restitution, mode }`: `mode = "paper-polynomial"` (LAMMPS's, the default) or
/// `"exact"` (the `α` for which a head-on Hertz collision rebounds with `e`; for the
/// Hooke spring see [`hooke_alpha_for_restitution`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TsujiParameters", into = "TsujiParameters")]
pub struct TsujiDamping {
    restitution: f64,
    mode: DampingMode,
    alpha: f64,
}

/// The configuration form of [`TsujiDamping`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TsujiParameters {
    /// Requested restitution `e` (0 < e ≤ 1).
    pub restitution: f64,
    /// How `α` follows from `e`.
    #[serde(default)]
    pub mode: DampingMode,
}

impl TryFrom<TsujiParameters> for TsujiDamping {
    type Error = GranularError;
    fn try_from(p: TsujiParameters) -> Result<Self, GranularError> {
        Self::new(p.restitution, p.mode)
    }
}

impl From<TsujiDamping> for TsujiParameters {
    fn from(d: TsujiDamping) -> Self {
        Self {
            restitution: d.restitution,
            mode: d.mode,
        }
    }
}

impl TsujiDamping {
    /// Tsuji damping for restitution `e`, `α` by `mode`.
    pub fn new(restitution: f64, mode: DampingMode) -> Result<Self, GranularError> {
        let alpha = mode.alpha(restitution).map_err(GranularError::from)?;
        Ok(Self {
            restitution,
            mode,
            alpha,
        })
    }

    /// Tsuji damping with a given `α` (its restitution recorded as NaN: unknown).
    pub fn with_alpha(alpha: f64) -> Self {
        Self {
            restitution: f64::NAN,
            mode: DampingMode::PaperPolynomial,
            alpha,
        }
    }

    /// The damping constant `α`.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }
}

/// The Tsuji `α` for which a head-on collision of the Hooke spring (`η = α sqrt(m* k_n)`,
/// a damped harmonic oscillator, `ζ = α/2`) rebounds with restitution `e`:
/// `e = exp(−πζ/sqrt(1 − ζ²))`, so `α = −2 ln e / sqrt(π² + ln² e)`.
pub fn hooke_alpha_for_restitution(restitution: f64) -> Result<f64, GranularError> {
    check(
        "tsuji",
        "restitution",
        restitution,
        restitution > 0.0 && restitution <= 1.0,
        "0 < e <= 1",
    )?;
    let l = restitution.ln();
    Ok(-2.0 * l / (std::f64::consts::PI.powi(2) + l * l).sqrt())
}

impl DampingModel for VelocityDamping {
    const NAME: &'static str = "velocity";
    #[inline(always)]
    fn prefactor(&self, _m: f64, _k: f64, _a: f64) -> f64 {
        self.coefficient
    }
    fn validate(&self) -> Result<(), GranularError> {
        check(
            Self::NAME,
            "coefficient",
            self.coefficient,
            self.coefficient >= 0.0,
            ">= 0",
        )
    }
}

impl DampingModel for MassVelocityDamping {
    const NAME: &'static str = "mass_velocity";
    #[inline(always)]
    fn prefactor(&self, reduced_mass: f64, _k: f64, _a: f64) -> f64 {
        self.coefficient * reduced_mass
    }
    fn validate(&self) -> Result<(), GranularError> {
        check(
            Self::NAME,
            "coefficient",
            self.coefficient,
            self.coefficient >= 0.0,
            ">= 0",
        )
    }
}

impl DampingModel for ViscoelasticDamping {
    const NAME: &'static str = "viscoelastic";
    #[inline(always)]
    fn prefactor(&self, reduced_mass: f64, _k: f64, contact_radius: f64) -> f64 {
        self.coefficient * (contact_radius * reduced_mass)
    }
    fn validate(&self) -> Result<(), GranularError> {
        check(
            Self::NAME,
            "coefficient",
            self.coefficient,
            self.coefficient >= 0.0,
            ">= 0",
        )
    }
}

impl DampingModel for TsujiDamping {
    const NAME: &'static str = "tsuji";
    #[inline(always)]
    fn prefactor(&self, reduced_mass: f64, stiffness: f64, _a: f64) -> f64 {
        self.alpha * (reduced_mass * stiffness).sqrt()
    }
    fn validate(&self) -> Result<(), GranularError> {
        check(Self::NAME, "alpha", self.alpha, self.alpha >= 0.0, ">= 0")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn hooke_alpha_inverts_the_oscillator() {
        let alpha = hooke_alpha_for_restitution(0.5).unwrap();
        let zeta = alpha / 2.0;
        let e = (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        // closed forms both ways: round-off only
        assert_relative_eq!(e, 0.5, max_relative = 1e-14);
        assert!(hooke_alpha_for_restitution(0.0).is_err());
    }

    #[test]
    fn tsuji_parameters_deserialize_and_refuse_unknown_fields() {
        let d: TsujiDamping = serde_json::from_str(r#"{"restitution": 0.5}"#).unwrap();
        assert_relative_eq!(
            d.alpha(),
            crate::tsuji_polynomial_alpha(0.5),
            max_relative = 1e-15
        );
        assert!(serde_json::from_str::<TsujiDamping>(r#"{"restitution": 0.5, "e": 1}"#).is_err());
        assert!(serde_json::from_str::<TsujiDamping>(r#"{"restitution": 1.5}"#).is_err());
    }
}
