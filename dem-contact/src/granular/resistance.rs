//! Rolling resistance (LAMMPS `rolling sds`) and twisting resistance (`twisting sds`,
//! `twisting marshall`), each with its history in the contact's history.
//!
//! With the relative spin `ω_r = ω_i − ω_j`:
//! - rolling velocity `v_roll = R* ω_r × n̂`; the rolling spring `ξ_r` advances as the
//!   tangential one (rotated into the tangent plane keeping its length, then
//!   `ξ_r += v_roll δt`); `F_r = −k_r ξ_r − γ_r v_roll` capped at `μ_r F_crit` the way
//!   the Coulomb cap acts; torque `τ_i = R* n̂ × F_r = −τ_j`;
//! - twist rate `Ω = ω_r·n̂`; the twist angle `θ += Ω δt`; `M = −k_tw θ − γ_tw Ω`
//!   capped at `μ_tw F_crit` (then `θ = (μ_tw F_crit sgn Ω − γ_tw Ω)/k_tw`, `M =
//!   −μ_tw F_crit sgn Ω`, LAMMPS's form); torque `τ_i = M n̂ = −τ_j`.

use super::tangential::{TangentialResponse, advance_spring, capped_spring_force};
use super::{GranularError, check};
use dem_core::{ContactHistory, StepInfo, Vec3};
use serde::{Deserialize, Serialize};

/// A rolling resistance model.
pub trait RollingModel: Copy + Send + Sync + std::fmt::Debug {
    /// Whether the model acts (false for [`NoRolling`], which costs nothing).
    const ACTIVE: bool;
    /// The per-contact history.
    type State: ContactHistory;

    /// The rolling force `F_r` at rolling velocity `v_roll`, advancing `state` when
    /// `step.advance_history`.
    fn force(
        &self,
        state: &mut Self::State,
        n: Vec3,
        rolling_velocity: Vec3,
        critical_force: f64,
        step: &StepInfo,
        tolerance: f64,
    ) -> Vec3;

    /// Checks the parameters.
    fn validate(&self) -> Result<(), GranularError>;

    /// Whether this model acts ([`ACTIVE`](Self::ACTIVE), or the chosen model's).
    fn active(&self) -> bool {
        Self::ACTIVE
    }
}

/// A twisting resistance model.
pub trait TwistingModel: Copy + Send + Sync + std::fmt::Debug {
    /// Whether the model acts (false for [`NoTwisting`]).
    const ACTIVE: bool;
    /// The per-contact history.
    type State: ContactHistory;

    /// The twisting moment `M` (about `n̂`, on `i`) at twist rate `Ω`, advancing
    /// `state` when `step.advance_history`; `tangential` is this step's tangential
    /// response, `friction` the tangential `μ`.
    #[allow(clippy::too_many_arguments)]
    fn moment(
        &self,
        state: &mut Self::State,
        twist_rate: f64,
        tangential: &TangentialResponse,
        friction: f64,
        contact_radius: f64,
        critical_force: f64,
        step: &StepInfo,
    ) -> f64;

    /// Checks the parameters.
    fn validate(&self) -> Result<(), GranularError>;

    /// Whether this model acts ([`ACTIVE`](Self::ACTIVE), or the chosen model's).
    fn active(&self) -> bool {
        Self::ACTIVE
    }
}

/// No rolling resistance.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoRolling {}

/// No twisting resistance.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoTwisting {}

impl RollingModel for NoRolling {
    const ACTIVE: bool = false;
    type State = ();
    #[inline(always)]
    fn force(&self, _: &mut (), _: Vec3, _: Vec3, _: f64, _: &StepInfo, _: f64) -> Vec3 {
        Vec3::zeros()
    }
    fn validate(&self) -> Result<(), GranularError> {
        Ok(())
    }
}

impl TwistingModel for NoTwisting {
    const ACTIVE: bool = false;
    type State = ();
    #[inline(always)]
    fn moment(
        &self,
        _: &mut (),
        _: f64,
        _: &TangentialResponse,
        _: f64,
        _: f64,
        _: f64,
        _: &StepInfo,
    ) -> f64 {
        0.0
    }
    fn validate(&self) -> Result<(), GranularError> {
        Ok(())
    }
}

/// Rolling spring-dashpot-slider (LAMMPS `rolling sds k_r γ_r μ_r`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RollingSds {
    /// Rolling stiffness `k_r` (force per length).
    pub stiffness: f64,
    /// Rolling damping `γ_r` (force per velocity).
    pub damping: f64,
    /// Rolling friction coefficient `μ_r`: `|F_r| ≤ μ_r F_crit`.
    pub friction: f64,
}

/// The rolling history: the rolling displacement `ξ_r`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RollingDisplacement(pub Vec3);

impl RollingModel for RollingSds {
    const ACTIVE: bool = true;
    type State = RollingDisplacement;

    #[inline(always)]
    fn force(
        &self,
        state: &mut RollingDisplacement,
        n: Vec3,
        rolling_velocity: Vec3,
        critical_force: f64,
        step: &StepInfo,
        tolerance: f64,
    ) -> Vec3 {
        let limit = self.friction * critical_force;
        if step.advance_history {
            advance_spring(
                &mut state.0,
                n,
                rolling_velocity,
                self.stiffness,
                limit,
                tolerance,
                step.dt,
            );
        }
        capped_spring_force(
            &mut state.0,
            rolling_velocity,
            self.stiffness,
            self.damping,
            limit,
        )
        .0
    }

    fn validate(&self) -> Result<(), GranularError> {
        // the cap resets ξ_r = −(F_r + γ_r v)/k_r: a zero stiffness has no spring to reset
        check(
            "rolling sds",
            "stiffness",
            self.stiffness,
            self.stiffness > 0.0,
            "> 0",
        )?;
        check(
            "rolling sds",
            "damping",
            self.damping,
            self.damping >= 0.0,
            ">= 0",
        )?;
        check(
            "rolling sds",
            "friction",
            self.friction,
            self.friction >= 0.0,
            ">= 0",
        )
    }
}

/// The twisting history: the twist angle `θ`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistAngle(pub f64);

/// Twisting spring-dashpot-slider (LAMMPS `twisting sds k_tw γ_tw μ_tw`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwistingSds {
    /// Twisting stiffness `k_tw` (torque per angle).
    pub stiffness: f64,
    /// Twisting damping `γ_tw` (torque per angular velocity).
    pub damping: f64,
    /// Twisting friction `μ_tw` (a length): `|M| ≤ μ_tw F_crit`.
    pub friction: f64,
}

/// Marshall's twisting (LAMMPS `twisting marshall`), from the tangential model:
/// `k_tw = k_t a²/2`, `γ_tw = η_t a²/2`, `μ_tw = 2/3 a μ`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwistingMarshall {}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn twist_moment(
    angle: &mut f64,
    twist_rate: f64,
    stiffness: f64,
    damping: f64,
    friction: f64,
    critical_force: f64,
    step: &StepInfo,
) -> f64 {
    if step.advance_history {
        *angle += twist_rate * step.dt;
    }
    let moment = -stiffness * *angle - damping * twist_rate;
    let limit = friction * critical_force;
    if moment.abs() > limit {
        let sign = if twist_rate > 0.0 {
            1.0
        } else if twist_rate < 0.0 {
            -1.0
        } else {
            0.0
        };
        if stiffness > 0.0 {
            *angle = (limit * sign - damping * twist_rate) / stiffness;
        }
        return -limit * sign;
    }
    moment
}

impl TwistingModel for TwistingSds {
    const ACTIVE: bool = true;
    type State = TwistAngle;

    #[inline(always)]
    fn moment(
        &self,
        state: &mut TwistAngle,
        twist_rate: f64,
        _tangential: &TangentialResponse,
        _friction: f64,
        _contact_radius: f64,
        critical_force: f64,
        step: &StepInfo,
    ) -> f64 {
        twist_moment(
            &mut state.0,
            twist_rate,
            self.stiffness,
            self.damping,
            self.friction,
            critical_force,
            step,
        )
    }

    fn validate(&self) -> Result<(), GranularError> {
        check(
            "twisting sds",
            "stiffness",
            self.stiffness,
            self.stiffness > 0.0,
            "> 0",
        )?;
        check(
            "twisting sds",
            "damping",
            self.damping,
            self.damping >= 0.0,
            ">= 0",
        )?;
        check(
            "twisting sds",
            "friction",
            self.friction,
            self.friction >= 0.0,
            ">= 0",
        )
    }
}

impl TwistingModel for TwistingMarshall {
    const ACTIVE: bool = true;
    type State = TwistAngle;

    #[inline(always)]
    fn moment(
        &self,
        state: &mut TwistAngle,
        twist_rate: f64,
        tangential: &TangentialResponse,
        friction: f64,
        contact_radius: f64,
        critical_force: f64,
        step: &StepInfo,
    ) -> f64 {
        let a2 = contact_radius * contact_radius;
        twist_moment(
            &mut state.0,
            twist_rate,
            0.5 * tangential.stiffness * a2,
            0.5 * tangential.damping * a2,
            2.0 / 3.0 * contact_radius * friction,
            critical_force,
            step,
        )
    }

    fn validate(&self) -> Result<(), GranularError> {
        Ok(())
    }
}
