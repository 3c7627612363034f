//! The paper's wall law (LAMMPS `fix wall/gran hertz/history`).

use crate::error::{ContactError, check};
use dem_core::{DampingForces, StepInfo, StoredEnergy, Vec3, WallForce, WallGeometry, WallLaw};
use serde::{Deserialize, Serialize};

/// The tangential displacement `ξ` of a grain on a wall (its history).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WallDisplacement(pub Vec3);

/// Hertzian granular wall (SPEC "Wall contact"):
///
/// - `F_nw = [k_n δ_w − γ_w m_i (v_rel·n̂)] sqrt(R_i δ_w) n̂`;
/// - `v_t = v_rel − (v_rel·n̂)n̂ − R_i ω_i × n̂`; each step `ξ += v_t δt`, then `ξ` is
///   projected onto the wall plane (no length rescale, LAMMPS's order);
/// - `F_t = −sqrt(R_i δ_w) (k_t ξ + γ_t m_i v_t)` capped at `μ|F_nw|`; on sliding
///   the spring is rescaled so that it matches the capped force;
/// - torque `τ_i = R_i F_t × n̂`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HertzWall {
    /// Normal stiffness `k_n` (paper 17e6).
    pub normal_stiffness: f64,
    /// Tangential stiffness `k_t` (paper 6.5e6).
    pub tangential_stiffness: f64,
    /// Normal damping `γ_w` (paper 50; force term `−γ_w m_i v_n`).
    pub normal_damping: f64,
    /// Tangential damping `γ_t` (paper: none, 0).
    pub tangential_damping: f64,
    /// Friction coefficient `μ` (paper 0.5).
    pub friction: f64,
}

impl Default for HertzWall {
    fn default() -> Self {
        Self::paper()
    }
}

impl HertzWall {
    /// The paper's values: `k_n = 17e6`, `k_t = 6.5e6`, `γ_w = 50`, no tangential
    /// damping, `μ = 0.5`.
    pub fn paper() -> Self {
        Self {
            normal_stiffness: 17e6,
            tangential_stiffness: 6.5e6,
            normal_damping: 50.0,
            tangential_damping: 0.0,
            friction: 0.5,
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), ContactError> {
        check(
            "wall.normal_stiffness",
            self.normal_stiffness,
            self.normal_stiffness > 0.0,
            "> 0",
        )?;
        check(
            "wall.tangential_stiffness",
            self.tangential_stiffness,
            self.tangential_stiffness >= 0.0,
            ">= 0",
        )?;
        check(
            "wall.normal_damping",
            self.normal_damping,
            self.normal_damping >= 0.0,
            ">= 0",
        )?;
        check(
            "wall.tangential_damping",
            self.tangential_damping,
            self.tangential_damping >= 0.0,
            ">= 0",
        )?;
        check("wall.friction", self.friction, self.friction >= 0.0, ">= 0")
    }
}

impl WallLaw for HertzWall {
    type History = WallDisplacement;

    /// Hertz's potential `(2/5) k_n a δ_w²` and the spring's `½ k_t a |ξ|²`, with
    /// `a = sqrt(R_i δ_w)` (the wall as a grain of infinite radius).
    fn stored_energy(&self, g: &WallGeometry, history: &WallDisplacement) -> Option<StoredEnergy> {
        let a = (g.radius * g.overlap).sqrt();
        Some(StoredEnergy {
            normal: 0.4 * self.normal_stiffness * a * g.overlap * g.overlap,
            tangential: 0.5 * self.tangential_stiffness * a * history.0.norm_squared(),
        })
    }

    /// `F_nd = −γ_w m_i (v_rel·n̂) sqrt(R_i δ_w) n̂`, and `F_td = −γ_t m_i v_t sqrt(R_i δ_w)`
    /// at a sticking contact (at a sliding one the tangential force is the Coulomb
    /// cap, friction's whole, as for [`HertzMindlin`](crate::HertzMindlin)).
    fn damping_forces(&self, g: &WallGeometry, force: &WallForce) -> Option<DampingForces> {
        let n = g.normal;
        let hertz_factor = (g.radius * g.overlap).sqrt();
        let normal_speed = g.relative_velocity.dot(&n);
        let slip = g.relative_velocity - n * normal_speed - (g.spin * g.radius).cross(&n);
        let tangential = if force.sliding || force.tangential == Vec3::zeros() {
            Vec3::zeros()
        } else {
            -(slip * (g.mass * self.tangential_damping * hertz_factor))
        };
        Some(DampingForces {
            normal: n * (-self.normal_damping * g.mass * normal_speed * hertz_factor),
            tangential,
        })
    }

    #[inline]
    fn force(
        &self,
        g: &WallGeometry,
        history: &mut WallDisplacement,
        step: &StepInfo,
    ) -> WallForce {
        let n = g.normal;
        let delta = g.overlap;
        let hertz_factor = (g.radius * delta).sqrt();
        let normal_speed = g.relative_velocity.dot(&n);
        let normal_magnitude = (self.normal_stiffness * delta
            - self.normal_damping * g.mass * normal_speed)
            * hertz_factor;
        let normal = n * normal_magnitude;

        let slip_velocity = g.relative_velocity - n * normal_speed - (g.spin * g.radius).cross(&n);
        let xi = &mut history.0;
        if step.advance_history {
            *xi += slip_velocity * step.dt;
        }
        let stored = xi.norm();
        if step.advance_history {
            *xi -= n * xi.dot(&n);
        }
        let damping_term = slip_velocity * (g.mass * self.tangential_damping);
        let mut tangential = -(*xi * self.tangential_stiffness + damping_term) * hertz_factor;
        let magnitude = tangential.norm();
        let limit = self.friction * normal_magnitude.abs();
        let mut sliding = false;
        if magnitude > limit {
            if stored != 0.0 {
                let scale = limit / magnitude;
                if self.tangential_stiffness > 0.0 {
                    let offset = damping_term / self.tangential_stiffness;
                    *xi = (*xi + offset) * scale - offset;
                }
                tangential *= scale;
                sliding = true;
            } else {
                tangential = Vec3::zeros();
            }
        }
        WallForce {
            normal,
            tangential,
            torque: tangential.cross(&n) * g.radius,
            sliding,
        }
    }
}
