//! The granular laws on a flat wall (LAMMPS `fix wall/gran granular`): the pair law's
//! parts with the wall as a grain of infinite radius and mass, `R* = R_i`, `m* = m_i`,
//! the wall neither spinning nor rolling.

use super::{
    Contact, DampingModel, GranularHistory, GranularLaw, Material, NormalModel, RollingModel,
    TangentialModel, TwistingModel,
};
use dem_core::{DampingForces, StepInfo, StoredEnergy, WallForce, WallGeometry, WallLaw};
use serde::{Deserialize, Serialize};

/// A [`GranularLaw`] acting between a grain and a flat wall: torque
/// `τ = R_i F_t × n̂ + M n̂ + R_i n̂ × F_r` (LAMMPS's wall lever is the radius, not
/// the pair law's `R_i − δ/2`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct GranularWall<N, D, T, R, W>(pub GranularLaw<N, D, T, R, W>);

/// The Mindlin stiffness LAMMPS 29Sep2021's `fix wall/gran granular` takes for
/// `tangential mindlin NULL`: `E (2 − ν)(1 + ν)/4` (found from its replays), not the
/// pair's `8 G*` ([`Material::mindlin_stiffness`]).
pub fn lammps_wall_mindlin_stiffness(material: &Material) -> f64 {
    material.youngs_modulus * (2.0 - material.poisson_ratio) * (1.0 + material.poisson_ratio) / 4.0
}

impl<N: NormalModel, D, T, R, W> GranularWall<N, D, T, R, W> {
    /// The wall law as LAMMPS 29Sep2021's `fix wall/gran granular` computes it with the
    /// pair's parameters: its effective modulus for the models from the material is
    /// `E/(2(1 − ν))` rather than the pair's `E/(2(1 − ν²))`
    /// ([`NormalModel::as_lammps_wall`]); the other parts unchanged.
    pub fn like_lammps(law: GranularLaw<N, D, T, R, W>) -> Self {
        Self(GranularLaw {
            normal: law.normal.as_lammps_wall(),
            ..law
        })
    }
}

/// The contact of a grain on a wall as the parts see it: the wall a grain of infinite
/// radius and mass.
fn wall_contact(g: &WallGeometry) -> Contact {
    Contact {
        normal: g.normal,
        overlap: g.overlap,
        reduced_radius: g.radius,
        reduced_mass: g.mass,
        relative_velocity: g.relative_velocity,
        surface_spin: g.spin * g.radius,
        relative_spin: g.spin,
    }
}

impl<N, D, T, R, W> WallLaw for GranularWall<N, D, T, R, W>
where
    N: NormalModel,
    D: DampingModel,
    T: TangentialModel,
    R: RollingModel,
    W: TwistingModel,
{
    type History = GranularHistory<T::State, R::State, W::State>;

    const HOLDS_APART: bool = N::HOLDS_APART;

    /// The normal model's gap with `R* = R_i`.
    fn holding_gap(&self, radius: f64) -> f64 {
        self.0.normal.holding_gap(radius)
    }

    /// The normal model's potential and the tangential spring's energy with
    /// `R* = R_i`, as the pair law's (`None` with rolling or twisting springs).
    fn stored_energy(&self, g: &WallGeometry, history: &Self::History) -> Option<StoredEnergy> {
        if self.0.rolling.active() || self.0.twisting.active() {
            return None;
        }
        let contact_radius = (g.overlap * g.radius).sqrt();
        Some(StoredEnergy {
            normal: self.0.normal.elastic_energy(g.overlap, g.radius)?,
            tangential: self
                .0
                .tangential
                .elastic_energy(&history.tangential, contact_radius)?,
        })
    }

    fn damping_forces(&self, g: &WallGeometry, force: &WallForce) -> Option<DampingForces> {
        Some(
            self.0
                .dashpots(&wall_contact(g), force.sliding, force.tangential),
        )
    }

    #[inline]
    fn force(&self, g: &WallGeometry, history: &mut Self::History, step: &StepInfo) -> WallForce {
        let r = self.0.respond(&wall_contact(g), history, step);
        WallForce {
            normal: r.normal,
            tangential: r.tangential,
            torque: r.tangential.cross(&g.normal) * g.radius + r.resistance_torque,
            sliding: r.sliding,
        }
    }
}
