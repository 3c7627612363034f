//! Granular laws chosen at run time, by name: each part is an enum of the models of its
//! kind ([`NormalChoice`], [`DampingChoice`], [`TangentialChoice`], [`RollingChoice`],
//! [`TwistingChoice`]) that implements the part's trait by dispatching on its variant,
//! so that one type, [`ChosenLaw`], runs any combination a study file names
//! ([`ContactModel`]). A study picks its models once; the branch on the variant is the
//! same for every contact and predicted.
//!
//! The form in a study file (keys as the parts' fields, `model` the LAMMPS keyword):
//!
//! ```
//! use dem_contact::granular::ContactModel;
//!
//! let model: ContactModel = toml::from_str(r#"
//!     normal = { model = "jkr", material = { youngs_modulus = 2.7e6, poisson_ratio = 0.3 }, surface_energy = 20.0 }
//!     damping = { model = "tsuji", restitution = 0.5 }
//!     tangential = { model = "mindlin", stiffness = 4.2e6, damping_ratio = 0.5, friction = 0.5 }
//!     rolling = { model = "sds", stiffness = 2e4, damping = 10.0, friction = 0.1 }
//!     twisting = { model = "marshall" }
//! "#).unwrap();
//! let law = model.law().unwrap();
//! assert_eq!(dem_core::PairLaw::holding_gap(&law, 0.5) > 0.0, true);
//!
//! // a cohesion parameter on a model without cohesion is refused by name
//! let err = toml::from_str::<ContactModel>(r#"
//!     normal = { model = "hertz", stiffness = 1e6, surface_energy = 20.0 }
//!     damping = { model = "tsuji", restitution = 0.5 }
//!     tangential = { model = "mindlin", stiffness = 1e6, damping_ratio = 0.5, friction = 0.5 }
//! "#).unwrap_err();
//! assert!(err.to_string().contains("surface_energy"));
//! ```

use super::{
    DampingModel, Dmt, GranularError, GranularLaw, GranularWall, Hertz, HertzMaterial, Hooke, Jkr,
    LinearHistory, MassVelocityDamping, Mindlin, MindlinRescale, NoRolling, NoTwisting,
    NormalModel, NormalResponse, RescaledDisplacement, RollingDisplacement, RollingModel,
    RollingSds, TangentialModel, TangentialResponse, TsujiDamping, TwistAngle, TwistingMarshall,
    TwistingModel, TwistingSds, VelocityDamping, ViscoelasticDamping,
};
use crate::TangentialDisplacement;
use dem_core::{StepInfo, Vec3};
use serde::{Deserialize, Serialize};

/// The normal model, by its LAMMPS keyword.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model")]
pub enum NormalChoice {
    /// `hooke`: [`Hooke`].
    #[serde(rename = "hooke")]
    Hooke(Hooke),
    /// `hertz`: [`Hertz`].
    #[serde(rename = "hertz")]
    Hertz(Hertz),
    /// `hertz/material`: [`HertzMaterial`].
    #[serde(rename = "hertz/material")]
    HertzMaterial(HertzMaterial),
    /// `dmt`: [`Dmt`].
    #[serde(rename = "dmt")]
    Dmt(Dmt),
    /// `jkr`: [`Jkr`].
    #[serde(rename = "jkr")]
    Jkr(Jkr),
}

macro_rules! each_normal {
    ($self:expr, $m:ident => $body:expr) => {
        match $self {
            NormalChoice::Hooke($m) => $body,
            NormalChoice::Hertz($m) => $body,
            NormalChoice::HertzMaterial($m) => $body,
            NormalChoice::Dmt($m) => $body,
            NormalChoice::Jkr($m) => $body,
        }
    };
}

impl NormalChoice {
    /// The normal stiffness in the paper's pressure units (`F = k a δ` at the contact
    /// radius `a`), which sets the study's scales (`t_col`, `P/k_n`, the time step's
    /// bound): `k_n` for `hertz`, `4/3 E*` for the models from the material, and for
    /// the linear `hooke` spring its stiffness per length of `diameter` (so that
    /// `t_col = sqrt(m / k)` is the spring's own period scale).
    pub fn stiffness_scale(&self, diameter: f64) -> f64 {
        match self {
            NormalChoice::Hooke(m) => m.stiffness / diameter,
            NormalChoice::Hertz(m) => m.stiffness,
            NormalChoice::HertzMaterial(m) => m.material.hertz_stiffness(),
            NormalChoice::Dmt(m) => m.material.hertz_stiffness(),
            NormalChoice::Jkr(m) => m.material.hertz_stiffness(),
        }
    }
}

impl NormalModel for NormalChoice {
    const NAME: &'static str = "normal";
    const HERTZIAN: bool = true;
    const HOLDS_APART: bool = true;

    #[inline]
    fn response(&self, overlap: f64, reduced_radius: f64) -> NormalResponse {
        each_normal!(self, m => m.response(overlap, reduced_radius))
    }

    #[inline]
    fn critical_force(&self, elastic: f64, total: f64, reduced_radius: f64) -> f64 {
        each_normal!(self, m => m.critical_force(elastic, total, reduced_radius))
    }

    fn holding_gap(&self, reduced_radius: f64) -> f64 {
        each_normal!(self, m => m.holding_gap(reduced_radius))
    }

    fn validate(&self) -> Result<(), GranularError> {
        each_normal!(self, m => m.validate())
    }

    fn name(&self) -> &'static str {
        each_normal!(self, m => m.name())
    }

    fn hertzian(&self) -> bool {
        each_normal!(self, m => m.hertzian())
    }

    fn holds_apart(&self) -> bool {
        each_normal!(self, m => m.holds_apart())
    }

    fn elastic_energy(&self, overlap: f64, reduced_radius: f64) -> Option<f64> {
        each_normal!(self, m => m.elastic_energy(overlap, reduced_radius))
    }

    fn as_lammps_wall(self) -> Self {
        match self {
            NormalChoice::Hooke(m) => NormalChoice::Hooke(m.as_lammps_wall()),
            NormalChoice::Hertz(m) => NormalChoice::Hertz(m.as_lammps_wall()),
            NormalChoice::HertzMaterial(m) => NormalChoice::HertzMaterial(m.as_lammps_wall()),
            NormalChoice::Dmt(m) => NormalChoice::Dmt(m.as_lammps_wall()),
            NormalChoice::Jkr(m) => NormalChoice::Jkr(m.as_lammps_wall()),
        }
    }
}

/// The normal damping, by its LAMMPS keyword.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model")]
pub enum DampingChoice {
    /// `velocity`: [`VelocityDamping`].
    #[serde(rename = "velocity")]
    Velocity(VelocityDamping),
    /// `mass_velocity`: [`MassVelocityDamping`].
    #[serde(rename = "mass_velocity")]
    MassVelocity(MassVelocityDamping),
    /// `viscoelastic`: [`ViscoelasticDamping`].
    #[serde(rename = "viscoelastic")]
    Viscoelastic(ViscoelasticDamping),
    /// `tsuji`: [`TsujiDamping`] (`restitution`, optional `mode`).
    #[serde(rename = "tsuji")]
    Tsuji(TsujiDamping),
}

macro_rules! each_damping {
    ($self:expr, $m:ident => $body:expr) => {
        match $self {
            DampingChoice::Velocity($m) => $body,
            DampingChoice::MassVelocity($m) => $body,
            DampingChoice::Viscoelastic($m) => $body,
            DampingChoice::Tsuji($m) => $body,
        }
    };
}

impl DampingModel for DampingChoice {
    const NAME: &'static str = "damping";

    #[inline]
    fn prefactor(&self, reduced_mass: f64, stiffness: f64, contact_radius: f64) -> f64 {
        each_damping!(self, m => m.prefactor(reduced_mass, stiffness, contact_radius))
    }

    fn validate(&self) -> Result<(), GranularError> {
        each_damping!(self, m => m.validate())
    }
}

/// The tangential model, by its LAMMPS keyword. Its history is the widest of the
/// three, [`RescaledDisplacement`] (the displacement, and the last contact radius that
/// only `mindlin_rescale` reads).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model")]
pub enum TangentialChoice {
    /// `linear_history`: [`LinearHistory`].
    #[serde(rename = "linear_history")]
    LinearHistory(LinearHistory),
    /// `mindlin`: [`Mindlin`].
    #[serde(rename = "mindlin")]
    Mindlin(Mindlin),
    /// `mindlin_rescale`: [`MindlinRescale`].
    #[serde(rename = "mindlin_rescale")]
    MindlinRescale(MindlinRescale),
}

impl TangentialChoice {
    /// The tangential stiffness in the paper's pressure units (as
    /// [`NormalChoice::stiffness_scale`]): `k_t` for the Mindlin springs, `k_t` per
    /// length of `diameter` for the linear spring.
    pub fn stiffness_scale(&self, diameter: f64) -> f64 {
        match self {
            TangentialChoice::LinearHistory(m) => m.0.stiffness / diameter,
            TangentialChoice::Mindlin(m) => m.0.stiffness,
            TangentialChoice::MindlinRescale(m) => m.0.stiffness,
        }
    }
}

macro_rules! each_tangential {
    ($self:expr, $m:ident => $body:expr) => {
        match $self {
            TangentialChoice::LinearHistory($m) => $body,
            TangentialChoice::Mindlin($m) => $body,
            TangentialChoice::MindlinRescale($m) => $body,
        }
    };
}

impl TangentialModel for TangentialChoice {
    const NAME: &'static str = "tangential";
    const NEEDS_HERTZ: bool = false;
    type State = RescaledDisplacement;

    fn friction(&self) -> f64 {
        each_tangential!(self, m => m.friction())
    }

    fn damping_ratio(&self) -> f64 {
        each_tangential!(self, m => m.damping_ratio())
    }

    #[inline]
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
        // the plain springs keep only the displacement of the wider history
        let mut spring = TangentialDisplacement(state.displacement);
        let response = match self {
            TangentialChoice::LinearHistory(m) => m.force(
                &mut spring,
                n,
                slip,
                contact_radius,
                normal_damping,
                critical_force,
                step,
                tolerance,
            ),
            TangentialChoice::Mindlin(m) => m.force(
                &mut spring,
                n,
                slip,
                contact_radius,
                normal_damping,
                critical_force,
                step,
                tolerance,
            ),
            TangentialChoice::MindlinRescale(m) => {
                return m.force(
                    state,
                    n,
                    slip,
                    contact_radius,
                    normal_damping,
                    critical_force,
                    step,
                    tolerance,
                );
            }
        };
        state.displacement = spring.0;
        response
    }

    fn validate(&self) -> Result<(), GranularError> {
        each_tangential!(self, m => m.validate())
    }

    fn name(&self) -> &'static str {
        each_tangential!(self, m => m.name())
    }

    fn needs_hertz(&self) -> bool {
        each_tangential!(self, m => m.needs_hertz())
    }

    fn elastic_energy(&self, state: &RescaledDisplacement, contact_radius: f64) -> Option<f64> {
        let spring = TangentialDisplacement(state.displacement);
        match self {
            TangentialChoice::LinearHistory(m) => m.elastic_energy(&spring, contact_radius),
            TangentialChoice::Mindlin(m) => m.elastic_energy(&spring, contact_radius),
            TangentialChoice::MindlinRescale(m) => m.elastic_energy(state, contact_radius),
        }
    }
}

/// The rolling resistance, by its LAMMPS keyword (`none` by default).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "model")]
pub enum RollingChoice {
    /// No rolling resistance.
    #[default]
    #[serde(rename = "none")]
    None,
    /// `sds`: [`RollingSds`].
    #[serde(rename = "sds")]
    Sds(RollingSds),
}

impl RollingModel for RollingChoice {
    const ACTIVE: bool = true;
    type State = RollingDisplacement;

    #[inline]
    fn force(
        &self,
        state: &mut RollingDisplacement,
        n: Vec3,
        rolling_velocity: Vec3,
        critical_force: f64,
        step: &StepInfo,
        tolerance: f64,
    ) -> Vec3 {
        match self {
            RollingChoice::None => Vec3::zeros(),
            RollingChoice::Sds(m) => {
                m.force(state, n, rolling_velocity, critical_force, step, tolerance)
            }
        }
    }

    fn validate(&self) -> Result<(), GranularError> {
        match self {
            RollingChoice::None => NoRolling {}.validate(),
            RollingChoice::Sds(m) => m.validate(),
        }
    }

    fn active(&self) -> bool {
        !matches!(self, RollingChoice::None)
    }
}

/// The twisting resistance, by its LAMMPS keyword (`none` by default).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "model")]
pub enum TwistingChoice {
    /// No twisting resistance.
    #[default]
    #[serde(rename = "none")]
    None,
    /// `sds`: [`TwistingSds`].
    #[serde(rename = "sds")]
    Sds(TwistingSds),
    /// `marshall`: [`TwistingMarshall`], from the tangential model.
    #[serde(rename = "marshall")]
    Marshall,
}

impl TwistingModel for TwistingChoice {
    const ACTIVE: bool = true;
    type State = TwistAngle;

    #[inline]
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
        match self {
            TwistingChoice::None => 0.0,
            TwistingChoice::Sds(m) => m.moment(
                state,
                twist_rate,
                tangential,
                friction,
                contact_radius,
                critical_force,
                step,
            ),
            TwistingChoice::Marshall => TwistingMarshall {}.moment(
                state,
                twist_rate,
                tangential,
                friction,
                contact_radius,
                critical_force,
                step,
            ),
        }
    }

    fn validate(&self) -> Result<(), GranularError> {
        match self {
            TwistingChoice::None => NoTwisting {}.validate(),
            TwistingChoice::Sds(m) => m.validate(),
            TwistingChoice::Marshall => TwistingMarshall {}.validate(),
        }
    }

    fn active(&self) -> bool {
        !matches!(self, TwistingChoice::None)
    }
}

/// A granular law whose parts are chosen at run time.
pub type ChosenLaw =
    GranularLaw<NormalChoice, DampingChoice, TangentialChoice, RollingChoice, TwistingChoice>;

/// The wall law of a [`ChosenLaw`].
pub type ChosenWall =
    GranularWall<NormalChoice, DampingChoice, TangentialChoice, RollingChoice, TwistingChoice>;

/// A contact model as a study file names it: the five parts, rolling and twisting
/// `none` unless given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactModel {
    /// The normal model.
    pub normal: NormalChoice,
    /// The normal damping.
    pub damping: DampingChoice,
    /// The tangential model.
    pub tangential: TangentialChoice,
    /// The rolling resistance.
    #[serde(default)]
    pub rolling: RollingChoice,
    /// The twisting resistance.
    #[serde(default)]
    pub twisting: TwistingChoice,
}

impl ContactModel {
    /// The pair law, checked ([`GranularLaw::validate`]).
    pub fn law(&self) -> Result<ChosenLaw, GranularError> {
        GranularLaw::new(
            self.normal,
            self.damping,
            self.tangential,
            self.rolling,
            self.twisting,
        )
    }

    /// The wall law: the pair law's parts on a flat wall as LAMMPS's
    /// `fix wall/gran granular` applies them ([`GranularWall::like_lammps`]).
    pub fn wall(&self) -> Result<ChosenWall, GranularError> {
        Ok(GranularWall::like_lammps(self.law()?))
    }

    /// The friction coefficient `μ` of the tangential model.
    pub fn friction(&self) -> f64 {
        self.tangential.friction()
    }
}
