//! Tangential (friction) models with history (LAMMPS `tangential linear_history`,
//! `mindlin`, `mindlin_rescale`), and the capped spring they share with the rolling
//! resistance.

use super::{GranularError, check};
use crate::TangentialDisplacement;
use dem_core::{ContactHistory, StepInfo, Vec3};
use serde::{Deserialize, Serialize};

/// Advances a spring history `ξ` for one step (LAMMPS's order): when its component along
/// `n̂` is significant (`|ξ·n̂| k > tol · limit`) it is rotated into the tangent plane
/// keeping its length, then `ξ += rate δt`.
#[inline(always)]
pub(crate) fn advance_spring(
    spring: &mut Vec3,
    n: Vec3,
    rate: Vec3,
    stiffness: f64,
    limit: f64,
    tolerance: f64,
    dt: f64,
) {
    let along = spring.dot(&n);
    if along.abs() * stiffness > tolerance * limit {
        let length = spring.norm();
        *spring -= n * along;
        let projected = spring.norm();
        let scale = if projected > 0.0 {
            length / projected
        } else {
            0.0
        };
        *spring *= scale;
    }
    *spring += rate * dt;
}

/// The force of a spring-dashpot `F = −k ξ − η rate` capped at `limit`: above it, with a
/// stored spring, `F` is scaled to the limit and `ξ` reset to `−(F + η rate)/k` (for
/// `k > 0`), returning true (sliding); with an empty spring the force is dropped
/// (LAMMPS), returning false.
#[inline(always)]
pub(crate) fn capped_spring_force(
    spring: &mut Vec3,
    rate: Vec3,
    stiffness: f64,
    damping: f64,
    limit: f64,
) -> (Vec3, bool) {
    let mut force = -(*spring * stiffness) - rate * damping;
    let magnitude = force.norm();
    if magnitude > limit {
        if spring.norm_squared() == 0.0 {
            return (Vec3::zeros(), false);
        }
        force *= limit / magnitude;
        if stiffness > 0.0 {
            *spring = (force + rate * damping) * (-1.0 / stiffness);
        }
        return (force, true);
    }
    (force, false)
}

/// What a tangential model gives the torques and the twisting models.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentialResponse {
    /// Tangential force on `i`.
    pub force: Vec3,
    /// The spring's stiffness this step (`k_t`, or `k_t a` for Mindlin).
    pub stiffness: f64,
    /// The tangential damping `η_t = x_γt η`.
    pub damping: f64,
    /// Whether the Coulomb cap acted on a stored spring.
    pub sliding: bool,
}

/// A tangential model: a spring with history, a dashpot and a Coulomb cap
/// `|F_t| ≤ μ F_crit`.
pub trait TangentialModel: Copy + Send + Sync + std::fmt::Debug {
    /// The LAMMPS keyword of the model, for messages.
    const NAME: &'static str;
    /// Whether the model's spring scales with the Hertz contact radius (Mindlin).
    const NEEDS_HERTZ: bool;
    /// The per-contact history.
    type State: ContactHistory;

    /// Friction coefficient `μ`.
    fn friction(&self) -> f64;

    /// Ratio `x_γt = η_t/η` of the tangential dashpot to the normal one.
    fn damping_ratio(&self) -> f64;

    /// Tangential force at slip velocity `slip` (tangent to `n`), contact radius `a`,
    /// normal damping prefactor `η` and critical normal force `F_crit`, advancing
    /// `state` when `step.advance_history`.
    #[allow(clippy::too_many_arguments)]
    fn force(
        &self,
        state: &mut Self::State,
        n: Vec3,
        slip: Vec3,
        contact_radius: f64,
        normal_damping: f64,
        critical_force: f64,
        step: &StepInfo,
        tolerance: f64,
    ) -> TangentialResponse;

    /// Checks the parameters.
    fn validate(&self) -> Result<(), GranularError>;

    /// The model's keyword ([`NAME`](Self::NAME), or the chosen model's).
    fn name(&self) -> &'static str {
        Self::NAME
    }

    /// Whether this model needs a Hertz normal model ([`NEEDS_HERTZ`](Self::NEEDS_HERTZ),
    /// or the chosen model's).
    fn needs_hertz(&self) -> bool {
        Self::NEEDS_HERTZ
    }

    /// The energy of the spring in `state` at contact radius `contact_radius`, or
    /// `None` for a model that does not say.
    fn elastic_energy(&self, state: &Self::State, contact_radius: f64) -> Option<f64> {
        let _ = (state, contact_radius);
        None
    }
}

/// The parameters every tangential model shares.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TangentialParameters {
    /// Spring stiffness `k_t` (force per length for `linear_history`; for Mindlin
    /// pressure units, `8 G*` from the material by
    /// [`Material::mindlin_stiffness`](super::Material::mindlin_stiffness)).
    pub stiffness: f64,
    /// Ratio `x_γt = η_t/η` of the tangential to the normal damping.
    pub damping_ratio: f64,
    /// Friction coefficient `μ`.
    pub friction: f64,
}

impl TangentialParameters {
    fn validate(&self, model: &'static str) -> Result<(), GranularError> {
        check(
            model,
            "stiffness",
            self.stiffness,
            self.stiffness >= 0.0,
            ">= 0",
        )?;
        check(
            model,
            "damping_ratio",
            self.damping_ratio,
            self.damping_ratio >= 0.0,
            ">= 0",
        )?;
        check(
            model,
            "friction",
            self.friction,
            self.friction >= 0.0,
            ">= 0",
        )
    }
}

/// Linear spring with history, `F_t = −k_t ξ − η_t v_t` (LAMMPS `linear_history`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct LinearHistory(pub TangentialParameters);

/// Mindlin's spring `F_t = −k_t a ξ − η_t v_t` (LAMMPS `mindlin`; the paper's).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Mindlin(pub TangentialParameters);

/// Mindlin with rescaling (LAMMPS `mindlin_rescale`): when the contact radius shrinks
/// (unloading) the history is scaled by `a/a_prev` before the step, so that the
/// stored elastic force does not exceed what the smaller contact carries.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct MindlinRescale(pub TangentialParameters);

/// The history of [`MindlinRescale`]: `ξ` and the contact radius of the last step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RescaledDisplacement {
    /// Tangential displacement `ξ`.
    pub displacement: Vec3,
    /// Contact radius `a` at the last step that advanced the history (0: new).
    pub contact_radius: f64,
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn spring_force(
    p: &TangentialParameters,
    spring: &mut Vec3,
    stiffness: f64,
    n: Vec3,
    slip: Vec3,
    normal_damping: f64,
    critical_force: f64,
    step: &StepInfo,
    tolerance: f64,
) -> TangentialResponse {
    let limit = p.friction * critical_force;
    let damping = p.damping_ratio * normal_damping;
    if step.advance_history {
        advance_spring(spring, n, slip, stiffness, limit, tolerance, step.dt);
    }
    let (force, sliding) = capped_spring_force(spring, slip, stiffness, damping, limit);
    TangentialResponse {
        force,
        stiffness,
        damping,
        sliding,
    }
}

impl TangentialModel for LinearHistory {
    const NAME: &'static str = "linear_history";
    const NEEDS_HERTZ: bool = false;
    type State = TangentialDisplacement;

    fn friction(&self) -> f64 {
        self.0.friction
    }

    fn damping_ratio(&self) -> f64 {
        self.0.damping_ratio
    }

    #[inline(always)]
    fn force(
        &self,
        state: &mut TangentialDisplacement,
        n: Vec3,
        slip: Vec3,
        _a: f64,
        normal_damping: f64,
        critical_force: f64,
        step: &StepInfo,
        tolerance: f64,
    ) -> TangentialResponse {
        let k = self.0.stiffness;
        spring_force(
            &self.0,
            &mut state.0,
            k,
            n,
            slip,
            normal_damping,
            critical_force,
            step,
            tolerance,
        )
    }

    fn validate(&self) -> Result<(), GranularError> {
        self.0.validate(Self::NAME)
    }

    /// `½ k_t |ξ|²`.
    fn elastic_energy(&self, state: &TangentialDisplacement, _a: f64) -> Option<f64> {
        Some(0.5 * self.0.stiffness * state.0.norm_squared())
    }
}

impl TangentialModel for Mindlin {
    const NAME: &'static str = "mindlin";
    const NEEDS_HERTZ: bool = true;
    type State = TangentialDisplacement;

    fn friction(&self) -> f64 {
        self.0.friction
    }

    fn damping_ratio(&self) -> f64 {
        self.0.damping_ratio
    }

    #[inline(always)]
    fn force(
        &self,
        state: &mut TangentialDisplacement,
        n: Vec3,
        slip: Vec3,
        contact_radius: f64,
        normal_damping: f64,
        critical_force: f64,
        step: &StepInfo,
        tolerance: f64,
    ) -> TangentialResponse {
        let k = self.0.stiffness * contact_radius;
        spring_force(
            &self.0,
            &mut state.0,
            k,
            n,
            slip,
            normal_damping,
            critical_force,
            step,
            tolerance,
        )
    }

    fn validate(&self) -> Result<(), GranularError> {
        self.0.validate(Self::NAME)
    }

    /// `½ k_t a |ξ|²`.
    fn elastic_energy(&self, state: &TangentialDisplacement, contact_radius: f64) -> Option<f64> {
        Some(0.5 * self.0.stiffness * contact_radius * state.0.norm_squared())
    }
}

impl TangentialModel for MindlinRescale {
    const NAME: &'static str = "mindlin_rescale";
    const NEEDS_HERTZ: bool = true;
    type State = RescaledDisplacement;

    fn friction(&self) -> f64 {
        self.0.friction
    }

    fn damping_ratio(&self) -> f64 {
        self.0.damping_ratio
    }

    #[inline(always)]
    fn force(
        &self,
        state: &mut RescaledDisplacement,
        n: Vec3,
        slip: Vec3,
        contact_radius: f64,
        normal_damping: f64,
        critical_force: f64,
        step: &StepInfo,
        tolerance: f64,
    ) -> TangentialResponse {
        let k = self.0.stiffness * contact_radius;
        // on unloading, scale the stored displacement with the contact radius (LAMMPS
        // does this on every evaluation, before the frame update)
        if contact_radius < state.contact_radius {
            state.displacement *= contact_radius / state.contact_radius;
        }
        let r = spring_force(
            &self.0,
            &mut state.displacement,
            k,
            n,
            slip,
            normal_damping,
            critical_force,
            step,
            tolerance,
        );
        if step.advance_history {
            state.contact_radius = contact_radius;
        }
        r
    }

    fn validate(&self) -> Result<(), GranularError> {
        self.0.validate(Self::NAME)
    }
}
