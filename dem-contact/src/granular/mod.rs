//! The granular contact laws of LAMMPS `pair granular` and `fix wall/gran granular`,
//! composed from parts: a [`GranularLaw`]`<N, D, T, R, W>` is a normal model `N`
//! ([`Hooke`], [`Hertz`], [`HertzMaterial`], [`Dmt`], [`Jkr`]), a damping `D`
//! ([`VelocityDamping`], [`MassVelocityDamping`], [`ViscoelasticDamping`],
//! [`TsujiDamping`]), a tangential model `T` ([`LinearHistory`], [`Mindlin`],
//! [`MindlinRescale`]), a rolling resistance `R` ([`NoRolling`], [`RollingSds`]) and a
//! twisting resistance `W` ([`NoTwisting`], [`TwistingSds`], [`TwistingMarshall`]).
//! Each combination is its own monomorphized type: the "none" parts are zero-sized and
//! their code is removed at compile time, and the contact history
//! [`GranularHistory`] holds exactly the parts' histories (tangential `ξ`, rolling
//! `ξ_r`, twist angle `θ`), so it lives in the engine's per-contact store like the
//! paper's `ξ` (rebuilds, re-orderings, checkpoints, migration).
//!
//! One evaluation follows LAMMPS 29Sep2021's order (SPEC "Pair contact" for the
//! paper's parts):
//! 1. `N` gives `F_ne`, `k_fac`, `a`; `D` gives `η`; `F_n = F_ne − η v_n`;
//!    `F_crit = |F_n|` (cohesive models: `|F_ne + 2F_pulloff|`);
//! 2. `T`: slip `v_t = v_ij − (v_ij·n̂)n̂ − (R_i ω_i + R_j ω_j) × n̂`, spring, dashpot
//!    `η_t = x_γt η`, cap `μ F_crit`;
//! 3. `R`, `W` from the relative spin `ω_i − ω_j` (see [`resistance`]);
//! 4. torques: `τ_i = (R_i − δ/2) F_t × n̂ + M n̂ + R* n̂ × F_r`,
//!    `τ_j = (R_j − δ/2) F_t × n̂ − M n̂ − R* n̂ × F_r`.
//!
//! Energy bookkeeping: pairs and walls report their springs' energy
//! ([`PairLaw::stored_energy`]; the cohesive normal models and the rolling and twisting
//! springs do not say) and their dashpots' forces ([`PairLaw::damping_forces`]: the
//! normal `−η v_n n̂`, and `−x_γt η v_t` at a contact that sticks).
//!
//! Batched kernels: none of these laws overrides
//! [`PairLaw::force_batch`] yet; they use its default,
//! which evaluates the lanes one by one with the scalar path (the paper's
//! [`HertzMindlin`](crate::HertzMindlin) keeps its batched kernel).
//!
//! JKR: a contact forms at `δ > 0` and holds, once formed, until the grains are pulled
//! apart beyond the pull-off overlap [`Jkr::pull_off_overlap`] `δ_c < 0`, as LAMMPS's
//! `jkr` holds it: the law says so through [`PairLaw::HOLDS_APART`] and
//! [`PairLaw::holding_gap`], and marks a formed contact in its history
//! ([`GranularHistory::touching`]).
//!
//! Replays: `bench/lammps/validation/` holds LAMMPS 29Sep2021 trajectories of these
//! laws; all replay within 1e-9 except DMT, whose friction limit in that LAMMPS
//! version is not the documented `μ|F_ne + 2F_pulloff|` used here (see its README).

mod choice;
mod damping;
mod normal;
pub mod resistance;
mod tangential;
mod wall;

pub use choice::{
    ChosenLaw, ChosenWall, ContactModel, DampingChoice, NormalChoice, RollingChoice,
    TangentialChoice, TwistingChoice,
};
pub use damping::{
    DampingModel, MassVelocityDamping, TsujiDamping, TsujiParameters, VelocityDamping,
    ViscoelasticDamping, hooke_alpha_for_restitution,
};
pub use normal::{
    Dmt, Hertz, HertzMaterial, Hooke, Jkr, Material, NormalModel, NormalResponse,
    effective_shear_modulus, effective_youngs_modulus,
};
pub use resistance::{
    NoRolling, NoTwisting, RollingDisplacement, RollingModel, RollingSds, TwistAngle,
    TwistingMarshall, TwistingModel, TwistingSds,
};
pub use tangential::{
    LinearHistory, Mindlin, MindlinRescale, RescaledDisplacement, TangentialModel,
    TangentialParameters, TangentialResponse,
};
pub use wall::{GranularWall, lammps_wall_mindlin_stiffness};

use dem_core::{DampingForces, PairForce, PairGeometry, PairLaw, StepInfo, StoredEnergy, Vec3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A granular-law parameter out of range, or parts that do not fit together.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GranularError {
    /// A parameter outside its allowed range.
    #[error("{model} parameter {name} = {value} is not allowed: {allowed}")]
    InvalidParameter {
        /// The model (LAMMPS keyword).
        model: &'static str,
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// Two parts that make no physical sense together.
    #[error("{first} cannot be combined with {second}: {why}")]
    Incompatible {
        /// One part (LAMMPS keyword).
        first: &'static str,
        /// The other.
        second: &'static str,
        /// Why.
        why: &'static str,
    },
    /// A restitution that no damping constant reaches.
    #[error(transparent)]
    Contact(#[from] crate::ContactError),
}

pub(crate) fn check(
    model: &'static str,
    name: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<(), GranularError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(GranularError::InvalidParameter {
            model,
            name,
            value,
            allowed,
        })
    }
}

/// The per-contact history of a [`GranularLaw`]: one field per part with a history
/// (`()` for the parts without).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GranularHistory<T, R, W> {
    /// The tangential spring.
    pub tangential: T,
    /// The rolling spring.
    pub rolling: R,
    /// The twist angle.
    pub twisting: W,
    /// Whether the contact is formed, for a normal model whose contacts hold after the
    /// grains part (JKR): it keeps the history live (not `Default`) while in contact,
    /// which is how the engine tells a held contact from a pair that never touched.
    /// Always `false` for the other models.
    #[serde(default)]
    pub touching: bool,
}

/// A granular pair law composed of parts (see the [module](self) docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GranularLaw<N, D, T, R = NoRolling, W = NoTwisting> {
    /// Normal force model.
    pub normal: N,
    /// Normal damping model.
    pub damping: D,
    /// Tangential model.
    pub tangential: T,
    /// Rolling resistance (`{}` for none).
    pub rolling: R,
    /// Twisting resistance (`{}` for none).
    pub twisting: W,
    /// The springs are rotated into the tangent plane only when their normal part is
    /// significant, `|ξ·n̂| k > tol · limit` (LAMMPS's test, tol = 1e-10).
    #[serde(default = "default_frame_update_tolerance")]
    pub frame_update_tolerance: f64,
}

fn default_frame_update_tolerance() -> f64 {
    1e-10
}

/// The contact of a pair as the parts see it.
fn pair_contact(g: &PairGeometry) -> Contact {
    Contact {
        normal: g.normal,
        overlap: g.overlap,
        reduced_radius: g.reduced_radius(),
        reduced_mass: g.reduced_mass(),
        relative_velocity: g.relative_velocity,
        surface_spin: g.spin_i * g.radius_i + g.spin_j * g.radius_j,
        relative_spin: g.spin_i - g.spin_j,
    }
}

/// The contact seen by the law's parts (pair or wall).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Contact {
    pub normal: Vec3,
    pub overlap: f64,
    pub reduced_radius: f64,
    pub reduced_mass: f64,
    pub relative_velocity: Vec3,
    /// `R_i ω_i + R_j ω_j` (for a wall `R_i ω_i`).
    pub surface_spin: Vec3,
    /// `ω_i − ω_j` (for a wall `ω_i`).
    pub relative_spin: Vec3,
}

/// What the parts give, before the levers.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Response {
    pub normal: Vec3,
    pub tangential: Vec3,
    /// `M n̂ + R* n̂ × F_r`, the torque on `i` besides the friction's.
    pub resistance_torque: Vec3,
    pub sliding: bool,
}

impl<N, D, T, R, W> GranularLaw<N, D, T, R, W>
where
    N: NormalModel,
    D: DampingModel,
    T: TangentialModel,
    R: RollingModel,
    W: TwistingModel,
{
    /// A law from its parts, checked by [`validate`](Self::validate).
    pub fn new(
        normal: N,
        damping: D,
        tangential: T,
        rolling: R,
        twisting: W,
    ) -> Result<Self, GranularError> {
        let law = Self {
            normal,
            damping,
            tangential,
            rolling,
            twisting,
            frame_update_tolerance: default_frame_update_tolerance(),
        };
        law.validate()?;
        Ok(law)
    }

    /// Checks every part, and refuses a Mindlin tangential spring (whose stiffness
    /// grows with the Hertz contact radius) on the Hooke spring.
    pub fn validate(&self) -> Result<(), GranularError> {
        self.normal.validate()?;
        self.damping.validate()?;
        self.tangential.validate()?;
        self.rolling.validate()?;
        self.twisting.validate()?;
        if self.tangential.needs_hertz() && !self.normal.hertzian() {
            return Err(GranularError::Incompatible {
                first: self.tangential.name(),
                second: self.normal.name(),
                why: "Mindlin's stiffness k_t a follows Hertz's contact radius; use linear_history with hooke",
            });
        }
        check(
            "granular",
            "frame_update_tolerance",
            self.frame_update_tolerance,
            self.frame_update_tolerance >= 0.0,
            ">= 0",
        )
    }

    /// The dashpots' forces of a contact that gave `sliding`: the normal `−η v_n n̂`
    /// and, while it sticks, the tangential `−x_γt η v_t` (at a sliding contact the
    /// tangential force counts as friction, whole, as for the paper's law).
    pub(crate) fn dashpots(&self, c: &Contact, sliding: bool, tangential: Vec3) -> DampingForces {
        let n = c.normal;
        let elastic = self.normal.response(c.overlap, c.reduced_radius);
        let eta = self
            .damping
            .prefactor(c.reduced_mass, elastic.stiffness, elastic.contact_radius);
        let normal_speed = c.relative_velocity.dot(&n);
        let slip = c.relative_velocity - n * normal_speed - c.surface_spin.cross(&n);
        let tangential = if sliding || tangential == Vec3::zeros() {
            Vec3::zeros()
        } else {
            -(slip * (self.tangential.damping_ratio() * eta))
        };
        DampingForces {
            normal: n * (-eta * normal_speed),
            tangential,
        }
    }

    /// Every part's force for one contact.
    #[inline(always)]
    pub(crate) fn respond(
        &self,
        c: &Contact,
        history: &mut GranularHistory<T::State, R::State, W::State>,
        step: &StepInfo,
    ) -> Response {
        let n = c.normal;
        if N::HOLDS_APART && self.normal.holds_apart() {
            history.touching = true;
        }
        let elastic = self.normal.response(c.overlap, c.reduced_radius);
        let eta = self
            .damping
            .prefactor(c.reduced_mass, elastic.stiffness, elastic.contact_radius);
        let normal_speed = c.relative_velocity.dot(&n);
        let total = elastic.force - eta * normal_speed;
        let critical = self
            .normal
            .critical_force(elastic.force, total, c.reduced_radius);

        let slip = c.relative_velocity - n * normal_speed - c.surface_spin.cross(&n);
        let tangential = self.tangential.force(
            &mut history.tangential,
            n,
            slip,
            elastic.contact_radius,
            eta,
            critical,
            step,
            self.frame_update_tolerance,
        );

        let mut resistance_torque = Vec3::zeros();
        if R::ACTIVE && self.rolling.active() {
            let rolling_velocity = c.relative_spin.cross(&n) * c.reduced_radius;
            let f = self.rolling.force(
                &mut history.rolling,
                n,
                rolling_velocity,
                critical,
                step,
                self.frame_update_tolerance,
            );
            resistance_torque += n.cross(&f) * c.reduced_radius;
        }
        if W::ACTIVE && self.twisting.active() {
            let m = self.twisting.moment(
                &mut history.twisting,
                c.relative_spin.dot(&n),
                &tangential,
                self.tangential.friction(),
                elastic.contact_radius,
                critical,
                step,
            );
            resistance_torque += n * m;
        }
        Response {
            normal: n * total,
            tangential: tangential.force,
            resistance_torque,
            sliding: tangential.sliding,
        }
    }
}

impl<N, D, T, R, W> PairLaw for GranularLaw<N, D, T, R, W>
where
    N: NormalModel,
    D: DampingModel,
    T: TangentialModel,
    R: RollingModel,
    W: TwistingModel,
{
    type History = GranularHistory<T::State, R::State, W::State>;

    const HOLDS_APART: bool = N::HOLDS_APART;

    fn holding_gap(&self, reduced_radius: f64) -> f64 {
        self.normal.holding_gap(reduced_radius)
    }

    fn damping_forces(&self, g: &PairGeometry, force: &PairForce) -> Option<DampingForces> {
        Some(self.dashpots(&pair_contact(g), force.sliding, force.tangential))
    }

    #[inline]
    fn force(&self, g: &PairGeometry, history: &mut Self::History, step: &StepInfo) -> PairForce {
        let r = self.respond(&pair_contact(g), history, step);
        let friction_torque = r.tangential.cross(&g.normal);
        PairForce {
            normal: r.normal,
            tangential: r.tangential,
            torque_i: friction_torque * g.lever_i() + r.resistance_torque,
            torque_j: friction_torque * g.lever_j() - r.resistance_torque,
            sliding: r.sliding,
        }
    }

    /// The normal model's potential and the tangential spring's energy, for laws
    /// without rolling or twisting springs (whose energies are not counted: `None`).
    fn stored_energy(&self, g: &PairGeometry, history: &Self::History) -> Option<StoredEnergy> {
        if self.rolling.active() || self.twisting.active() {
            return None;
        }
        let reduced_radius = g.reduced_radius();
        let contact_radius = (g.overlap * reduced_radius).sqrt();
        Some(StoredEnergy {
            normal: self.normal.elastic_energy(g.overlap, reduced_radius)?,
            tangential: self
                .tangential
                .elastic_energy(&history.tangential, contact_radius)?,
        })
    }
}
