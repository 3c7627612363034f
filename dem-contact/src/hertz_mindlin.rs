//! The paper's pair law: Hertz normal force, Tsuji normal damping, Mindlin tangential
//! spring with history and a Coulomb cap (LAMMPS `pair granular hertz … tangential
//! mindlin … damping tsuji`).

use crate::error::{ContactError, check};
use crate::tsuji::DampingMode;
use dem_core::{PairForce, PairGeometry, PairLaw, StepInfo, Vec3};
use serde::{Deserialize, Serialize};

/// The tangential displacement `ξ` of a pair contact (its history). Zero when the
/// contact forms; erased (by the engine) when it breaks.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TangentialDisplacement(pub Vec3);

/// Hertz–Mindlin pair law with Tsuji damping and Coulomb friction (SPEC "Pair contact").
///
/// - `F_ne = k_n a δ n̂`, `a = sqrt(R* δ)`;
/// - `F_nd = −η_n (v_ij·n̂) n̂`, `η_n = α sqrt(m* k_n a)`;
/// - `v_t = v_ij − (v_ij·n̂)n̂ − (R_i ω_i + R_j ω_j) × n̂`;
/// - `ξ`: rotated into the tangent plane keeping its length (when its normal part is
///   significant, see [`frame_update_tolerance`](Self::frame_update_tolerance)), then
///   `ξ += v_t δt`;
/// - `F_t = −k_t a ξ − η_t v_t`, `η_t = (η_t/η_n) η_n`, capped at `μ|F_n|` with
///   `ξ = −(F_t + η_t v_t)/(k_t a)` on sliding;
/// - torques `τ_i = (R_i − δ/2) F_t × n̂`, `τ_j = (R_j − δ/2) F_t × n̂`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HertzMindlin {
    /// Normal stiffness `k_n` (pressure units; paper 17e6).
    pub normal_stiffness: f64,
    /// Tangential stiffness `k_t` (paper 6.5e6).
    pub tangential_stiffness: f64,
    /// Tsuji damping constant `α` (paper: the polynomial at e = 0.5, 0.34074).
    pub damping_alpha: f64,
    /// Ratio `η_t/η_n` (paper 0.9).
    pub tangential_damping_ratio: f64,
    /// Friction coefficient `μ` (paper 0.5).
    pub friction: f64,
    /// `ξ` is rotated into the tangent plane only when its normal part is significant:
    /// `|ξ·n̂| k_t a > tol · μ|F_n|` (LAMMPS `pair granular`'s frame-update test,
    /// tol = 1e-10). Below it the rotation would change `ξ` by less than round-off of
    /// the force; following LAMMPS keeps both codes within 1e-11 of each other.
    pub frame_update_tolerance: f64,
}

impl Default for HertzMindlin {
    fn default() -> Self {
        Self::paper()
    }
}

impl HertzMindlin {
    /// The paper's values (SPEC Table): `k_n = 17e6`, `k_t = 6.5e6`, `α = α_Tsuji(0.5)`,
    /// `η_t/η_n = 0.9`, `μ = 0.5`.
    pub fn paper() -> Self {
        Self {
            normal_stiffness: 17e6,
            tangential_stiffness: 6.5e6,
            damping_alpha: crate::tsuji::tsuji_polynomial_alpha(0.5),
            tangential_damping_ratio: 0.9,
            friction: 0.5,
            frame_update_tolerance: 1e-10,
        }
    }

    /// The paper's law with the damping set for restitution `e` by `mode`.
    pub fn with_restitution(restitution: f64, mode: DampingMode) -> Result<Self, ContactError> {
        Ok(Self {
            damping_alpha: mode.alpha(restitution)?,
            ..Self::paper()
        })
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), ContactError> {
        check(
            "normal_stiffness",
            self.normal_stiffness,
            self.normal_stiffness > 0.0,
            "> 0",
        )?;
        check(
            "tangential_stiffness",
            self.tangential_stiffness,
            self.tangential_stiffness >= 0.0,
            ">= 0",
        )?;
        check(
            "damping_alpha",
            self.damping_alpha,
            self.damping_alpha >= 0.0,
            ">= 0",
        )?;
        check(
            "tangential_damping_ratio",
            self.tangential_damping_ratio,
            self.tangential_damping_ratio >= 0.0,
            ">= 0",
        )?;
        check("friction", self.friction, self.friction >= 0.0, ">= 0")?;
        check(
            "frame_update_tolerance",
            self.frame_update_tolerance,
            self.frame_update_tolerance >= 0.0,
            ">= 0",
        )
    }

    /// Hertz contact time of an undamped head-on collision of reduced radius `R*` and
    /// reduced mass `m*` at normal speed `v`, for the force `k_n sqrt(R*) δ^{3/2}`:
    /// `t_c = 2.9433 δ_max / v` with `δ_max = (5 m* v² / (4 k_n sqrt(R*)))^{2/5}`
    /// (2.9433 = 2 ∫₀¹ (1 − x^{5/2})^{−1/2} dx).
    pub fn contact_time(&self, reduced_radius: f64, reduced_mass: f64, speed: f64) -> f64 {
        // energy balance: (2/5) k δ_max^{5/2} = m* v² / 2
        let k = self.normal_stiffness * reduced_radius.sqrt();
        let delta_max = (1.25 * reduced_mass * speed * speed / k).powf(0.4);
        2.943_275 * delta_max / speed
    }
}

impl PairLaw for HertzMindlin {
    type History = TangentialDisplacement;

    #[inline]
    fn force(
        &self,
        g: &PairGeometry,
        history: &mut TangentialDisplacement,
        step: &StepInfo,
    ) -> PairForce {
        let n = g.normal;
        let delta = g.overlap;
        let contact_radius = (g.reduced_radius() * delta).sqrt();
        let normal_stiffness = self.normal_stiffness * contact_radius;
        let elastic = normal_stiffness * delta;
        let normal_speed = g.relative_velocity.dot(&n);
        let eta_n = self.damping_alpha * (g.reduced_mass() * normal_stiffness).sqrt();
        let normal_magnitude = elastic - eta_n * normal_speed;
        let normal = n * normal_magnitude;

        let rolling = g.spin_i * g.radius_i + g.spin_j * g.radius_j;
        let slip_velocity = g.relative_velocity - n * normal_speed - rolling.cross(&n);
        let coulomb_limit = self.friction * normal_magnitude.abs();
        let tangential_stiffness = self.tangential_stiffness * contact_radius;
        let eta_t = self.tangential_damping_ratio * eta_n;

        let xi = &mut history.0;
        if step.advance_history {
            let xi_normal = xi.dot(&n);
            if xi_normal.abs() * tangential_stiffness > self.frame_update_tolerance * coulomb_limit
            {
                let length = xi.norm();
                *xi -= n * xi_normal;
                let projected = xi.norm();
                let scale = if projected > 0.0 {
                    length / projected
                } else {
                    0.0
                };
                *xi *= scale;
            }
            *xi += slip_velocity * step.dt;
        }
        let mut tangential = -(*xi * tangential_stiffness) - slip_velocity * eta_t;
        let magnitude = tangential.norm();
        let mut sliding = false;
        if magnitude > coulomb_limit {
            if xi.norm_squared() != 0.0 {
                let scale = coulomb_limit / magnitude;
                tangential *= scale;
                if tangential_stiffness > 0.0 {
                    *xi = -(tangential + slip_velocity * eta_t) / tangential_stiffness;
                }
                sliding = true;
            } else {
                // LAMMPS: with no stored spring, a damping force above the limit is dropped.
                tangential = Vec3::zeros();
            }
        }
        let torque_direction = tangential.cross(&n);
        PairForce {
            normal,
            tangential,
            torque_i: torque_direction * g.lever_i(),
            torque_j: torque_direction * g.lever_j(),
            sliding,
        }
    }
}
