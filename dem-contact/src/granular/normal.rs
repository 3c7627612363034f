//! Normal force models of the granular law (LAMMPS `pair granular`'s `hooke`, `hertz`,
//! `hertz/material`, `dmt`, `jkr`).
//!
//! Each model turns the overlap `δ` and the reduced radius `R*` into the elastic normal
//! force `F_ne` (positive: repulsive), the stiffness factor `k_fac` that the Tsuji
//! damping uses, the contact radius `a` that the viscoelastic damping and the Mindlin
//! springs use, and the force `F_crit` on which the friction caps act.

use super::{GranularError, check};
use serde::{Deserialize, Serialize};

/// What a normal model gives the damping, tangential, rolling and twisting parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalResponse {
    /// Elastic (and cohesive) normal force magnitude `F_ne`, positive when repulsive.
    pub force: f64,
    /// Stiffness factor `k_fac`: `k_n` (Hooke), `k_n a` (Hertz forms).
    pub stiffness: f64,
    /// Contact radius `a`: `sqrt(R* δ)` except for JKR, whose `a` solves its relation.
    pub contact_radius: f64,
}

/// A normal force model: the elastic part of the normal force and the force the
/// friction caps scale with.
pub trait NormalModel: Copy + Send + Sync + std::fmt::Debug {
    /// The LAMMPS keyword of the model, for messages.
    const NAME: &'static str;
    /// Whether the model's stiffness follows Hertz (grows with the contact radius),
    /// which the Mindlin tangential springs assume.
    const HERTZIAN: bool;

    /// Elastic normal response at overlap `overlap` (> 0; JKR also accepts the negative
    /// overlaps above its pull-off) of a contact of reduced radius `reduced_radius`.
    fn response(&self, overlap: f64, reduced_radius: f64) -> NormalResponse;

    /// The normal force `F_crit` that the Coulomb, rolling and twisting caps multiply:
    /// `|F_ne + F_damp|` without cohesion, `|F_ne + 2 F_pulloff|` with it.
    #[inline(always)]
    fn critical_force(&self, elastic: f64, total: f64, reduced_radius: f64) -> f64 {
        let _ = (elastic, reduced_radius);
        total.abs()
    }

    /// Whether a contact, once formed, holds after the grains part (JKR), out to
    /// [`holding_gap`](Self::holding_gap).
    const HOLDS_APART: bool = false;

    /// The gap `−δ_c ≥ 0` out to which a formed contact of reduced radius
    /// `reduced_radius` holds (0 for the models whose contacts break at `δ = 0`).
    fn holding_gap(&self, reduced_radius: f64) -> f64 {
        let _ = reduced_radius;
        0.0
    }

    /// Checks the parameters.
    fn validate(&self) -> Result<(), GranularError>;

    /// The model's keyword ([`NAME`](Self::NAME); a model chosen at run time says which).
    fn name(&self) -> &'static str {
        Self::NAME
    }

    /// Whether this model's stiffness follows Hertz ([`HERTZIAN`](Self::HERTZIAN), or
    /// the chosen model's).
    fn hertzian(&self) -> bool {
        Self::HERTZIAN
    }

    /// Whether this model's contacts hold apart ([`HOLDS_APART`](Self::HOLDS_APART),
    /// or the chosen model's).
    fn holds_apart(&self) -> bool {
        Self::HOLDS_APART
    }

    /// The potential of the elastic force at `overlap` (its integral from 0), or
    /// `None` for a model that does not say (the cohesive ones).
    fn elastic_energy(&self, overlap: f64, reduced_radius: f64) -> Option<f64> {
        let _ = (overlap, reduced_radius);
        None
    }

    /// The model as LAMMPS 29Sep2021's `fix wall/gran granular` applies it: for the
    /// models from the material, the wall's effective modulus is `E/(2(1 − ν))`
    /// (the pair's `E/(2(1 − ν²))` times `1 + ν`), that is Young's modulus times
    /// `1 + ν` here; the others unchanged.
    fn as_lammps_wall(self) -> Self {
        self
    }
}

/// Effective modulus `E* = 1/((1 − ν₁²)/E₁ + (1 − ν₂²)/E₂)` of two like materials
/// (LAMMPS's mixing of `hertz/material`, `dmt`, `jkr`).
pub fn effective_youngs_modulus(youngs_modulus: f64, poisson_ratio: f64) -> f64 {
    let compliance = (1.0 - poisson_ratio * poisson_ratio) / youngs_modulus;
    1.0 / (compliance + compliance)
}

/// Effective shear modulus `G* = 1/(2(2 − ν₁)(1 + ν₁)/E₁ + 2(2 − ν₂)(1 + ν₂)/E₂)` of two
/// like materials; the Mindlin springs' material stiffness is `8 G*` (LAMMPS's
/// `tangential mindlin NULL`).
pub fn effective_shear_modulus(youngs_modulus: f64, poisson_ratio: f64) -> f64 {
    let compliance = 2.0 * (2.0 - poisson_ratio) * (1.0 + poisson_ratio) / youngs_modulus;
    1.0 / (compliance + compliance)
}

/// Linear spring `F_ne = k_n δ` (LAMMPS `hooke k_n`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hooke {
    /// Normal stiffness `k_n` (force per length).
    pub stiffness: f64,
}

impl NormalModel for Hooke {
    const NAME: &'static str = "hooke";
    const HERTZIAN: bool = false;

    #[inline(always)]
    fn response(&self, overlap: f64, reduced_radius: f64) -> NormalResponse {
        NormalResponse {
            force: self.stiffness * overlap,
            stiffness: self.stiffness,
            contact_radius: (overlap * reduced_radius).sqrt(),
        }
    }

    /// `½ k_n δ²`.
    fn elastic_energy(&self, overlap: f64, _reduced_radius: f64) -> Option<f64> {
        Some(0.5 * self.stiffness * overlap * overlap)
    }

    fn validate(&self) -> Result<(), GranularError> {
        check(
            "hooke",
            "stiffness",
            self.stiffness,
            self.stiffness > 0.0,
            "> 0",
        )
    }
}

/// Hertz `F_ne = k_n a δ`, `a = sqrt(R* δ)` (LAMMPS `hertz k_n`; the paper's form).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hertz {
    /// Normal stiffness `k_n` (pressure units).
    pub stiffness: f64,
}

impl NormalModel for Hertz {
    const NAME: &'static str = "hertz";
    const HERTZIAN: bool = true;

    #[inline(always)]
    fn response(&self, overlap: f64, reduced_radius: f64) -> NormalResponse {
        hertz_response(self.stiffness, overlap, reduced_radius)
    }

    /// `(2/5) k_n a δ²`, `a = sqrt(R* δ)`.
    fn elastic_energy(&self, overlap: f64, reduced_radius: f64) -> Option<f64> {
        Some(hertz_energy(self.stiffness, overlap, reduced_radius))
    }

    fn validate(&self) -> Result<(), GranularError> {
        check(
            "hertz",
            "stiffness",
            self.stiffness,
            self.stiffness > 0.0,
            "> 0",
        )
    }
}

/// The potential of `k a δ`: `(2/5) k sqrt(R*) δ^{5/2}`.
fn hertz_energy(stiffness: f64, overlap: f64, reduced_radius: f64) -> f64 {
    0.4 * stiffness * (overlap * reduced_radius).sqrt() * overlap * overlap
}

#[inline(always)]
fn hertz_response(stiffness: f64, overlap: f64, reduced_radius: f64) -> NormalResponse {
    let a = (overlap * reduced_radius).sqrt();
    let k = stiffness * a;
    NormalResponse {
        force: k * overlap,
        stiffness: k,
        contact_radius: a,
    }
}

/// Elastic constants of the grains' material (all grains alike).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Young's modulus `E` (pressure units).
    pub youngs_modulus: f64,
    /// Poisson's ratio `ν`.
    pub poisson_ratio: f64,
}

impl Material {
    /// This material with `E` times `1 + ν` (see [`NormalModel::as_lammps_wall`]).
    pub fn as_lammps_wall(self) -> Self {
        Self {
            youngs_modulus: self.youngs_modulus * (1.0 + self.poisson_ratio),
            ..self
        }
    }

    /// The Hertz stiffness `k_n = 4/3 E*`.
    #[inline(always)]
    pub fn hertz_stiffness(&self) -> f64 {
        4.0 / 3.0 * effective_youngs_modulus(self.youngs_modulus, self.poisson_ratio)
    }

    /// The Mindlin springs' material stiffness `8 G*`.
    pub fn mindlin_stiffness(&self) -> f64 {
        8.0 * effective_shear_modulus(self.youngs_modulus, self.poisson_ratio)
    }

    fn validate(&self, model: &'static str) -> Result<(), GranularError> {
        check(
            model,
            "youngs_modulus",
            self.youngs_modulus,
            self.youngs_modulus > 0.0,
            "> 0",
        )?;
        // ν = 0.5 (incompressible) is allowed; ν ≤ −1 has no positive shear modulus
        check(
            model,
            "poisson_ratio",
            self.poisson_ratio,
            self.poisson_ratio > -1.0 && self.poisson_ratio <= 0.5,
            "-1 < nu <= 0.5",
        )
    }
}

/// Hertz from the material: `F_ne = 4/3 E* a δ` (LAMMPS `hertz/material E η ν`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HertzMaterial {
    /// The grains' elastic constants.
    pub material: Material,
}

impl NormalModel for HertzMaterial {
    fn as_lammps_wall(self) -> Self {
        Self {
            material: self.material.as_lammps_wall(),
        }
    }

    const NAME: &'static str = "hertz/material";
    const HERTZIAN: bool = true;

    #[inline(always)]
    fn response(&self, overlap: f64, reduced_radius: f64) -> NormalResponse {
        hertz_response(self.material.hertz_stiffness(), overlap, reduced_radius)
    }

    /// `(2/5) (4/3 E*) a δ²`.
    fn elastic_energy(&self, overlap: f64, reduced_radius: f64) -> Option<f64> {
        Some(hertz_energy(
            self.material.hertz_stiffness(),
            overlap,
            reduced_radius,
        ))
    }

    fn validate(&self) -> Result<(), GranularError> {
        self.material.validate(Self::NAME)
    }
}

/// Derjaguin–Muller–Toporov cohesion: Hertz from the material minus a constant pull,
/// `F_ne = 4/3 E* a δ − 4πγR*` (LAMMPS `dmt E η ν γ`). The contact forms and breaks at
/// `δ = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dmt {
    /// The grains' elastic constants.
    pub material: Material,
    /// Surface energy `γ` (energy per area).
    pub surface_energy: f64,
}

impl Dmt {
    /// Pull-off force `4πγR*`.
    #[inline(always)]
    pub fn pull_off_force(&self, reduced_radius: f64) -> f64 {
        4.0 * std::f64::consts::PI * self.surface_energy * reduced_radius
    }
}

impl NormalModel for Dmt {
    fn as_lammps_wall(self) -> Self {
        Self {
            material: self.material.as_lammps_wall(),
            ..self
        }
    }

    const NAME: &'static str = "dmt";
    const HERTZIAN: bool = true;

    #[inline(always)]
    fn response(&self, overlap: f64, reduced_radius: f64) -> NormalResponse {
        let mut r = hertz_response(self.material.hertz_stiffness(), overlap, reduced_radius);
        r.force -= self.pull_off_force(reduced_radius);
        r
    }

    /// `|F_ne + 2 F_pulloff|` (LAMMPS's documented form). LAMMPS 29Sep2021's replays
    /// show a different limit for DMT (see `bench/lammps/validation/README.md`).
    #[inline(always)]
    fn critical_force(&self, elastic: f64, _total: f64, reduced_radius: f64) -> f64 {
        (elastic + 2.0 * self.pull_off_force(reduced_radius)).abs()
    }

    fn validate(&self) -> Result<(), GranularError> {
        self.material.validate(Self::NAME)?;
        check(
            Self::NAME,
            "surface_energy",
            self.surface_energy,
            self.surface_energy >= 0.0,
            ">= 0",
        )
    }
}

/// Johnson–Kendall–Roberts cohesion (LAMMPS `jkr E η ν γ`): the contact radius `a`
/// solves `δ = a²/R* − 2 sqrt(πγa/E*)` and `F_ne = 4E* a³/(3R*) − 4 sqrt(πγE*) a^{3/2}`.
/// A contact forms at `δ = 0` and, once formed, holds until the pull-off overlap
/// [`pull_off_overlap`](Self::pull_off_overlap) `< 0` (where the force is at its
/// minimum `−3πγR*`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Jkr {
    /// The grains' elastic constants.
    pub material: Material,
    /// Surface energy `γ` (energy per area).
    pub surface_energy: f64,
}

impl Jkr {
    /// Pull-off force `3πγR*` (the largest pull the contact sustains).
    #[inline(always)]
    pub fn pull_off_force(&self, reduced_radius: f64) -> f64 {
        3.0 * std::f64::consts::PI * self.surface_energy * reduced_radius
    }

    /// The (negative) overlap at which a formed contact breaks: the overlap of the
    /// contact radius `a_c = (9πγR*²/(4E*))^{1/3}` at which the force is `−3πγR*`,
    /// `δ_c = a_c²/R* − 2 sqrt(πγa_c/E*)`.
    pub fn pull_off_overlap(&self, reduced_radius: f64) -> f64 {
        let e = effective_youngs_modulus(self.material.youngs_modulus, self.material.poisson_ratio);
        let gamma = self.surface_energy;
        let a = (9.0 * std::f64::consts::PI * gamma * reduced_radius * reduced_radius / (4.0 * e))
            .cbrt();
        a * a / reduced_radius - 2.0 * (std::f64::consts::PI * gamma * a / e).sqrt()
    }

    /// The contact radius at overlap `δ` (`δ` above [`Self::pull_off_overlap`]): with
    /// `s = sqrt(a)`, the relation is the quartic `s⁴ − c R* s − δ R* = 0`,
    /// `c = 2 sqrt(πγ/E*)`, convex for `s > 0`; Newton from an upper bound of its largest
    /// root descends monotonically onto it (stopped when a step no longer decreases `s`,
    /// that is at round-off).
    #[inline]
    pub fn contact_radius(&self, overlap: f64, reduced_radius: f64) -> f64 {
        let e = effective_youngs_modulus(self.material.youngs_modulus, self.material.poisson_ratio);
        let c = 2.0 * (std::f64::consts::PI * self.surface_energy / e).sqrt();
        let (cr, dr) = (c * reduced_radius, overlap * reduced_radius);
        // s ≥ (2cR)^{1/3} makes cRs ≤ s⁴/2 and s ≥ (2δR)^{1/4} makes δR ≤ s⁴/2
        let mut s = (2.0 * cr).cbrt().max((2.0 * dr.max(0.0)).sqrt().sqrt());
        if s == 0.0 {
            return 0.0;
        }
        for _ in 0..100 {
            let s3 = s * s * s;
            let next = s - (s3 * s - cr * s - dr) / (4.0 * s3 - cr);
            if next.is_nan() || next >= s {
                break;
            }
            s = next;
        }
        s * s
    }
}

impl NormalModel for Jkr {
    fn as_lammps_wall(self) -> Self {
        Self {
            material: self.material.as_lammps_wall(),
            ..self
        }
    }

    const NAME: &'static str = "jkr";
    const HERTZIAN: bool = true;
    const HOLDS_APART: bool = true;

    /// `−δ_c` ([`Jkr::pull_off_overlap`]), which grows as `R*^{1/3}`.
    fn holding_gap(&self, reduced_radius: f64) -> f64 {
        -self.pull_off_overlap(reduced_radius)
    }

    #[inline]
    fn response(&self, overlap: f64, reduced_radius: f64) -> NormalResponse {
        let e = effective_youngs_modulus(self.material.youngs_modulus, self.material.poisson_ratio);
        let a = self.contact_radius(overlap, reduced_radius);
        let k = self.material.hertz_stiffness() * a;
        let force = k * a * a / reduced_radius
            - 2.0
                * std::f64::consts::PI
                * a
                * a
                * (4.0 * self.surface_energy * e / (std::f64::consts::PI * a)).sqrt();
        NormalResponse {
            force,
            stiffness: k,
            contact_radius: a,
        }
    }

    #[inline(always)]
    fn critical_force(&self, elastic: f64, _total: f64, reduced_radius: f64) -> f64 {
        (elastic + 2.0 * self.pull_off_force(reduced_radius)).abs()
    }

    fn validate(&self) -> Result<(), GranularError> {
        self.material.validate(Self::NAME)?;
        check(
            Self::NAME,
            "surface_energy",
            self.surface_energy,
            self.surface_energy > 0.0,
            "> 0 (without cohesion use hertz/material)",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn jkr() -> Jkr {
        Jkr {
            material: Material {
                youngs_modulus: 2.7e6,
                poisson_ratio: 0.3,
            },
            surface_energy: 20.0,
        }
    }

    #[test]
    fn jkr_contact_radius_solves_its_relation() {
        let law = jkr();
        let e = effective_youngs_modulus(2.7e6, 0.3);
        let r = 0.5;
        for delta in [1e-2, 1e-3, 1e-5, 0.0, -1e-5, 0.9 * law.pull_off_overlap(r)] {
            let a = law.contact_radius(delta, r);
            let back = a * a / r - 2.0 * (std::f64::consts::PI * 20.0 * a / e).sqrt();
            // round-off of a²/R and the root's term, each about 1e-4 here
            assert_relative_eq!(back, delta, epsilon = 1e-15);
        }
    }

    #[test]
    fn jkr_force_at_pull_off_is_minus_three_pi_gamma_r() {
        let law = jkr();
        let r = 0.5;
        let f = law.response(law.pull_off_overlap(r), r).force;
        // the minimum of F(a), flat there: the Newton root's round-off barely shows
        assert_relative_eq!(f, -law.pull_off_force(r), max_relative = 1e-9);
    }
}
