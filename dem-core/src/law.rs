//! What a contact law sees and returns: the geometry of one contact (computed once by
//! the engine), the contact's history, and the forces and torques it produces.
//!
//! Sign conventions (SPEC): for a pair `(i, j)`, `n̂ = (r_i − r_j)/|r_i − r_j|` points
//! from `j` to `i`, `δ = R_i + R_j − r_ij > 0` is the overlap, and every force reported
//! is the force **on i** (on `j` it is the opposite). For a wall, `n̂` points into the
//! box and `δ_w = R_i − |z_i − z_w|`.

use crate::vector::{Vec3, ZERO};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// What the engine tells a law about the current force evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Time step `δt`.
    pub dt: f64,
    /// Whether contact histories advance in this evaluation. False for the first force
    /// evaluation of a run (LAMMPS's setup), true for every step after.
    pub advance_history: bool,
}

/// State a contact carries from step to step (for Mindlin: the tangential displacement
/// `ξ`). `Default` is the state of a contact that has just formed.
pub trait ContactHistory:
    Copy + Default + PartialEq + Send + Sync + std::fmt::Debug + Serialize + DeserializeOwned + 'static
{
}

impl<T> ContactHistory for T where
    T: Copy
        + Default
        + PartialEq
        + Send
        + Sync
        + std::fmt::Debug
        + Serialize
        + DeserializeOwned
        + 'static
{
}

/// Geometry and kinematics of one touching pair, computed once by the engine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairGeometry {
    /// Unit normal `n̂`, from `j` to `i`.
    pub normal: Vec3,
    /// Centre distance `r_ij` (minimum image).
    pub distance: f64,
    /// Overlap `δ = R_i + R_j − r_ij` (positive: the law is called only for contacts).
    pub overlap: f64,
    /// Radius `R_i`.
    pub radius_i: f64,
    /// Radius `R_j`.
    pub radius_j: f64,
    /// Mass `m_i`.
    pub mass_i: f64,
    /// Mass `m_j`.
    pub mass_j: f64,
    /// Relative velocity of the centres `v_ij = v_i − v_j`.
    pub relative_velocity: Vec3,
    /// Angular velocity `ω_i`.
    pub spin_i: Vec3,
    /// Angular velocity `ω_j`.
    pub spin_j: Vec3,
}

impl PairGeometry {
    /// Reduced radius `R* = R_i R_j / (R_i + R_j)`.
    #[inline]
    pub fn reduced_radius(&self) -> f64 {
        self.radius_i * self.radius_j / (self.radius_i + self.radius_j)
    }

    /// Reduced mass `m* = m_i m_j / (m_i + m_j)`.
    #[inline]
    pub fn reduced_mass(&self) -> f64 {
        self.mass_i * self.mass_j / (self.mass_i + self.mass_j)
    }

    /// Lever arm of the contact point from `i`'s centre, `R_i − δ/2`.
    #[inline]
    pub fn lever_i(&self) -> f64 {
        self.radius_i - 0.5 * self.overlap
    }

    /// Lever arm of the contact point from `j`'s centre, `R_j − δ/2`.
    #[inline]
    pub fn lever_j(&self) -> f64 {
        self.radius_j - 0.5 * self.overlap
    }
}

/// Force and torques of one pair contact.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairForce {
    /// Normal force on `i`, `F_n` (elastic plus damping).
    pub normal: Vec3,
    /// Tangential force on `i`, `F_t`.
    pub tangential: Vec3,
    /// Torque on `i`.
    pub torque_i: Vec3,
    /// Torque on `j`.
    pub torque_j: Vec3,
    /// Whether the contact slid (the Coulomb cap was applied) in this evaluation.
    pub sliding: bool,
}

impl PairForce {
    /// No force.
    pub const ZERO: Self = Self {
        normal: ZERO,
        tangential: ZERO,
        torque_i: ZERO,
        torque_j: ZERO,
        sliding: false,
    };

    /// Total force on `i`, `F_n + F_t`.
    #[inline]
    pub fn on_i(&self) -> Vec3 {
        self.normal + self.tangential
    }
}

/// Number of lanes of a [`PairBatch`]: the engine hands touching pairs to a law this
/// many at a time, so that a law may evaluate them side by side (SIMD). Many more
/// lanes than one register holds, so that the core overlaps the long square roots and
/// divisions of several registers and the batch's fixed costs are shared by more pairs;
/// a batch's arrays still fit in L1.
pub const PAIR_LANES: usize = 64;

/// The geometry of up to [`PAIR_LANES`] touching pairs, one pair per lane, as a
/// structure of arrays (`normal[0][l]` is the x component of lane `l`'s normal).
///
/// Lanes `len..PAIR_LANES` hold leftovers (of earlier batches, or of candidate pairs
/// that do not touch): any values, non-finite ones included. A law may compute them
/// (side by side with the lanes in use), but their results are discarded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairBatch {
    /// Lanes in use, `0..=PAIR_LANES`.
    pub len: usize,
    /// Unit normals `n̂` (from `j` to `i`), by component.
    pub normal: [[f64; PAIR_LANES]; 3],
    /// Centre distances `r_ij`.
    pub distance: [f64; PAIR_LANES],
    /// Overlaps `δ`.
    pub overlap: [f64; PAIR_LANES],
    /// Radii `R_i`.
    pub radius_i: [f64; PAIR_LANES],
    /// Radii `R_j`.
    pub radius_j: [f64; PAIR_LANES],
    /// Masses `m_i`.
    pub mass_i: [f64; PAIR_LANES],
    /// Masses `m_j`.
    pub mass_j: [f64; PAIR_LANES],
    /// Relative velocities `v_i − v_j`, by component.
    pub relative_velocity: [[f64; PAIR_LANES]; 3],
    /// Angular velocities `ω_i`, by component.
    pub spin_i: [[f64; PAIR_LANES]; 3],
    /// Angular velocities `ω_j`, by component.
    pub spin_j: [[f64; PAIR_LANES]; 3],
}

impl Default for PairBatch {
    fn default() -> Self {
        let zero = [0.0; PAIR_LANES];
        Self {
            len: 0,
            normal: [zero; 3],
            distance: zero,
            overlap: zero,
            radius_i: zero,
            radius_j: zero,
            mass_i: zero,
            mass_j: zero,
            relative_velocity: [zero; 3],
            spin_i: [zero; 3],
            spin_j: [zero; 3],
        }
    }
}

impl PairBatch {
    /// Whether every lane is in use.
    #[inline]
    pub fn is_full(&self) -> bool {
        self.len == PAIR_LANES
    }

    /// Puts `geometry` into the next free lane and returns that lane, or `None` when the
    /// batch is full.
    #[inline]
    pub fn push(&mut self, g: &PairGeometry) -> Option<usize> {
        let l = self.len;
        if l == PAIR_LANES {
            return None;
        }
        for k in 0..3 {
            self.normal[k][l] = g.normal[k];
            self.relative_velocity[k][l] = g.relative_velocity[k];
            self.spin_i[k][l] = g.spin_i[k];
            self.spin_j[k][l] = g.spin_j[k];
        }
        self.distance[l] = g.distance;
        self.overlap[l] = g.overlap;
        self.radius_i[l] = g.radius_i;
        self.radius_j[l] = g.radius_j;
        self.mass_i[l] = g.mass_i;
        self.mass_j[l] = g.mass_j;
        self.len = l + 1;
        Some(l)
    }

    /// The geometry of lane `l`.
    #[inline]
    pub fn geometry(&self, l: usize) -> PairGeometry {
        let v = |a: &[[f64; PAIR_LANES]; 3]| Vec3::new(a[0][l], a[1][l], a[2][l]);
        PairGeometry {
            normal: v(&self.normal),
            distance: self.distance[l],
            overlap: self.overlap[l],
            radius_i: self.radius_i[l],
            radius_j: self.radius_j[l],
            mass_i: self.mass_i[l],
            mass_j: self.mass_j[l],
            relative_velocity: v(&self.relative_velocity),
            spin_i: v(&self.spin_i),
            spin_j: v(&self.spin_j),
        }
    }
}

/// Forces and torques of a [`PairBatch`], lane by lane (structure of arrays).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairBatchForces {
    /// Normal forces on `i`, by component.
    pub normal: [[f64; PAIR_LANES]; 3],
    /// Tangential forces on `i`, by component.
    pub tangential: [[f64; PAIR_LANES]; 3],
    /// Torques on `i`, by component.
    pub torque_i: [[f64; PAIR_LANES]; 3],
    /// Torques on `j`, by component.
    pub torque_j: [[f64; PAIR_LANES]; 3],
    /// Whether each lane's contact slid.
    pub sliding: [bool; PAIR_LANES],
}

impl Default for PairBatchForces {
    fn default() -> Self {
        let zero = [[0.0; PAIR_LANES]; 3];
        Self {
            normal: zero,
            tangential: zero,
            torque_i: zero,
            torque_j: zero,
            sliding: [false; PAIR_LANES],
        }
    }
}

impl PairBatchForces {
    /// Stores `f` in lane `l`.
    #[inline]
    pub fn set(&mut self, l: usize, f: &PairForce) {
        for k in 0..3 {
            self.normal[k][l] = f.normal[k];
            self.tangential[k][l] = f.tangential[k];
            self.torque_i[k][l] = f.torque_i[k];
            self.torque_j[k][l] = f.torque_j[k];
        }
        self.sliding[l] = f.sliding;
    }

    /// The force of lane `l`.
    #[inline]
    pub fn get(&self, l: usize) -> PairForce {
        let v = |a: &[[f64; PAIR_LANES]; 3]| Vec3::new(a[0][l], a[1][l], a[2][l]);
        PairForce {
            normal: v(&self.normal),
            tangential: v(&self.tangential),
            torque_i: v(&self.torque_i),
            torque_j: v(&self.torque_j),
            sliding: self.sliding[l],
        }
    }
}

/// The elastic energy a contact stores (the potential of its conservative forces), by
/// part: normal (for Hertz `(2/5) k_n sqrt(R*) δ^{5/2}`) and tangential (the spring's
/// `½ k_t a |ξ|²`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, serde::Deserialize)]
pub struct StoredEnergy {
    /// Energy of the normal spring.
    pub normal: f64,
    /// Energy of the tangential spring (and of rolling or twisting springs, where a
    /// law has them).
    pub tangential: f64,
}

impl StoredEnergy {
    /// Both parts summed.
    pub fn total(&self) -> f64 {
        self.normal + self.tangential
    }
}

/// The damping parts of a contact's forces (on `i`, or on the grain for a wall): the
/// energy bookkeeping counts their work as damping, the rest of the forces' work as
/// the springs' and friction's.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DampingForces {
    /// The normal dashpot's force.
    pub normal: Vec3,
    /// The tangential dashpot's force.
    pub tangential: Vec3,
}

/// A contact law between two grains.
pub trait PairLaw: Sync {
    /// Per-contact state carried from step to step.
    type History: ContactHistory;

    /// Force and torques on a touching pair, advancing `history` when
    /// `step.advance_history`. Called for `overlap > 0` (and for a held contact of a
    /// law that [holds contacts apart](Self::HOLDS_APART)); the engine resets the
    /// history to `Default` when a contact breaks.
    fn force(
        &self,
        geometry: &PairGeometry,
        history: &mut Self::History,
        step: &StepInfo,
    ) -> PairForce;

    /// The forces of the lanes `0..batch.len` of a batch of touching pairs into `out`,
    /// lane `l` with its history `histories[lanes[l]]` (the lanes' indices are
    /// distinct; the engine passes the histories of the pairs it is evaluating, in
    /// place, so that a history is not copied into a lane and back). The engine calls
    /// this, not [`force`](Self::force); the default evaluates the lanes one by one with
    /// `force`. A law that overrides it (to evaluate lanes side by side) must give,
    /// lane by lane, exactly what `force` gives, and leave the other histories alone.
    ///
    /// # Panics
    /// When an index of a lane in use is out of `histories`' bounds.
    fn force_batch(
        &self,
        batch: &PairBatch,
        histories: &mut [Self::History],
        lanes: &[usize; PAIR_LANES],
        step: &StepInfo,
        out: &mut PairBatchForces,
    ) {
        for (l, &h) in lanes.iter().enumerate().take(batch.len) {
            out.set(l, &self.force(&batch.geometry(l), &mut histories[h], step));
        }
    }

    /// Whether a contact this law formed may hold after its grains part (`δ ≤ 0`), as
    /// a cohesive contact does until it is pulled off. `false` (the default) keeps the
    /// engine's test `δ > 0` alone, with no cost in its candidate loop.
    const HOLDS_APART: bool = false;

    /// How far apart (a gap `−δ ≥ 0`) two grains of reduced radius `reduced_radius`
    /// may be pulled before a contact this law formed earlier breaks; read only when
    /// [`HOLDS_APART`](Self::HOLDS_APART). It must not decrease with the reduced radius
    /// (the engine bounds every pair's gap by the largest grains'). A held contact is
    /// one whose history is not `Default`: a law that holds contacts apart keeps a
    /// non-default history while in contact, and is then called with `overlap ≤ 0`.
    /// A contact forms only at `δ > 0`.
    fn holding_gap(&self, _reduced_radius: f64) -> f64 {
        0.0
    }

    /// The elastic energy a touching pair stores with `history` (the energy
    /// bookkeeping's potential), or `None` for a law that does not say (the default):
    /// then the bookkeeping reports works but no stored energy and no dissipation.
    fn stored_energy(
        &self,
        _geometry: &PairGeometry,
        _history: &Self::History,
    ) -> Option<StoredEnergy> {
        None
    }

    /// The damping parts of `force`, the force this law gave for `geometry`, or `None`
    /// for a law that does not say (the default): then the bookkeeping counts no
    /// damping, and all the tangential forces' losses as friction.
    fn damping_forces(
        &self,
        _geometry: &PairGeometry,
        _force: &PairForce,
    ) -> Option<DampingForces> {
        None
    }
}

/// Geometry and kinematics of one grain touching a flat wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallGeometry {
    /// Unit wall normal pointing into the box.
    pub normal: Vec3,
    /// Distance `|z_i − z_w|` of the centre from the wall plane.
    pub distance: f64,
    /// Overlap `δ_w = R_i − |z_i − z_w|` (positive).
    pub overlap: f64,
    /// Radius `R_i`.
    pub radius: f64,
    /// Mass `m_i`.
    pub mass: f64,
    /// Velocity relative to the wall, `v_i − v_w`.
    pub relative_velocity: Vec3,
    /// Angular velocity `ω_i`.
    pub spin: Vec3,
}

/// Force and torque of one wall contact.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WallForce {
    /// Normal force on the grain.
    pub normal: Vec3,
    /// Tangential force on the grain.
    pub tangential: Vec3,
    /// Torque on the grain.
    pub torque: Vec3,
    /// Whether the contact slid in this evaluation.
    pub sliding: bool,
}

impl WallForce {
    /// No force.
    pub const ZERO: Self = Self {
        normal: ZERO,
        tangential: ZERO,
        torque: ZERO,
        sliding: false,
    };

    /// Total force on the grain.
    #[inline]
    pub fn total(&self) -> Vec3 {
        self.normal + self.tangential
    }
}

/// A contact law between a grain and a flat wall.
pub trait WallLaw: Sync {
    /// Per-(grain, wall) state carried from step to step.
    type History: ContactHistory;

    /// Force and torque on a grain touching a wall (`overlap > 0`), advancing `history`
    /// when `step.advance_history`. The engine resets the history when the contact
    /// breaks.
    fn force(
        &self,
        geometry: &WallGeometry,
        history: &mut Self::History,
        step: &StepInfo,
    ) -> WallForce;

    /// Whether a grain's contact with a wall may hold after it leaves the wall, as
    /// [`PairLaw::HOLDS_APART`].
    const HOLDS_APART: bool = false;

    /// How far from the wall (a gap `−δ ≥ 0`) a grain of radius `radius` may be pulled
    /// before its contact breaks, as [`PairLaw::holding_gap`] (not decreasing with the
    /// radius).
    fn holding_gap(&self, _radius: f64) -> f64 {
        0.0
    }

    /// The elastic energy a grain on a wall stores with `history`, or `None` for a law
    /// that does not say (the default), as [`PairLaw::stored_energy`].
    fn stored_energy(
        &self,
        _geometry: &WallGeometry,
        _history: &Self::History,
    ) -> Option<StoredEnergy> {
        None
    }

    /// The damping parts of `force`, as [`PairLaw::damping_forces`].
    fn damping_forces(
        &self,
        _geometry: &WallGeometry,
        _force: &WallForce,
    ) -> Option<DampingForces> {
        None
    }
}
