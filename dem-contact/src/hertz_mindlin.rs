//! The paper's pair law: Hertz normal force, Tsuji normal damping, Mindlin tangential
//! spring with history and a Coulomb cap (LAMMPS `pair granular hertz … tangential
//! mindlin … damping tsuji`).

use crate::error::{ContactError, check};
use crate::tsuji::DampingMode;
use dem_core::{
    DampingForces, PAIR_LANES, PairBatch, PairBatchForces, PairForce, PairGeometry, PairLaw,
    StepInfo, StoredEnergy, Vec3,
};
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
    /// reduced mass `m*` at normal speed `v` ([`hertz_contact_time`] with this law's
    /// `k_n`).
    pub fn contact_time(&self, reduced_radius: f64, reduced_mass: f64, speed: f64) -> f64 {
        hertz_contact_time(self.normal_stiffness, reduced_radius, reduced_mass, speed)
    }
}

/// Duration factor of an undamped Hertz half-oscillation,
/// `2 ∫₀¹ (1 − x^{5/2})^{−1/2} dx = (4/5) √π Γ(2/5) / Γ(9/10)`, to the nearest `f64`.
pub const HERTZ_DURATION_FACTOR: f64 = 2.943_275_184_324_705;

/// Hertz contact time of an undamped head-on collision of reduced radius `R*` and
/// reduced mass `m*` at normal speed `v`, for the force `k_n sqrt(R*) δ^{3/2}`:
/// `t_c = HERTZ_DURATION_FACTOR δ_max / v` with
/// `δ_max = (5 m* v² / (4 k_n sqrt(R*)))^{2/5}`.
pub fn hertz_contact_time(
    normal_stiffness: f64,
    reduced_radius: f64,
    reduced_mass: f64,
    speed: f64,
) -> f64 {
    // energy balance: (2/5) k δ_max^{5/2} = m* v² / 2
    let k = normal_stiffness * reduced_radius.sqrt();
    let delta_max = (1.25 * reduced_mass * speed * speed / k).powf(0.4);
    HERTZ_DURATION_FACTOR * delta_max / speed
}

/// Reduced radius `R* = R_i R_j/(R_i + R_j)` and mass `m* = m_i m_j/(m_i + m_j)` with
/// one division: `x = 1/((R_i + R_j)(m_i + m_j))`, `R* = R_i R_j (m_i + m_j) x`,
/// `m* = m_i m_j (R_i + R_j) x` (each within a few ulps of its own quotient; a division
/// costs as much as several multiplications). The scalar and batched laws both use it,
/// so they agree bit for bit.
#[inline(always)]
fn reduced_radius_and_mass(ri: f64, rj: f64, mi: f64, mj: f64) -> (f64, f64) {
    let (radius_sum, mass_sum) = (ri + rj, mi + mj);
    let x = 1.0 / (radius_sum * mass_sum);
    (ri * rj * (mass_sum * x), mi * mj * (radius_sum * x))
}

/// Sliding lanes of a batch from which the Coulomb cap is computed on all lanes side by
/// side rather than lane by lane.
const VECTOR_CAP_LANES: u32 = 2;

// the lanes' sliding mask is one u64
const _: () = assert!(PAIR_LANES <= 64);

/// The Coulomb cap of a trial tangential force `F_t = −k_t a ξ − η_t v_t` above the
/// limit (`|F_t|² = magnitude_sq > limit²`), shared by the scalar and the batched law:
/// with a stored spring, `F_t` scaled to the limit and (for `k_t a > 0`) `ξ` reset to
/// LAMMPS's `ξ = (−1/k_t a)(F_t + η_t v_t)`, returning true (sliding); without one
/// (LAMMPS) the damping force is dropped, returning false.
#[inline(always)]
fn coulomb_cap(
    tangential: &mut Vec3,
    xi: &mut Vec3,
    slip: Vec3,
    magnitude_sq: f64,
    limit: f64,
    stiffness: f64,
    damping: f64,
) -> bool {
    if xi.norm_squared() == 0.0 {
        *tangential = Vec3::zeros();
        return false;
    }
    *tangential *= limit / magnitude_sq.sqrt();
    if stiffness > 0.0 {
        *xi = (*tangential + slip * damping) * (-1.0 / stiffness);
    }
    true
}

impl PairLaw for HertzMindlin {
    type History = TangentialDisplacement;

    /// Hertz's potential `(2/5) k_n a δ²` (the integral of `k_n sqrt(R*) δ^{3/2}`) and
    /// the Mindlin spring's `½ k_t a |ξ|²`, `a = sqrt(R* δ)`.
    fn stored_energy(
        &self,
        g: &PairGeometry,
        history: &TangentialDisplacement,
    ) -> Option<StoredEnergy> {
        let a = (g.reduced_radius() * g.overlap).sqrt();
        Some(StoredEnergy {
            normal: 0.4 * self.normal_stiffness * a * g.overlap * g.overlap,
            tangential: 0.5 * self.tangential_stiffness * a * history.0.norm_squared(),
        })
    }

    /// `F_nd = −η_n (v_ij·n̂) n̂`, and `F_td = −η_t v_t` at a sticking contact. At a
    /// sliding one the tangential force is the Coulomb cap `μ|F_n|` against the slip,
    /// and its work is friction's, whole (LAMMPS resets the spring to make up the cap
    /// with the dashpot's force, which at a fast slip exceeds the cap: counting that
    /// force as the dashpot's would book spring energy the reset creates as negative
    /// friction).
    fn damping_forces(&self, g: &PairGeometry, force: &PairForce) -> Option<DampingForces> {
        let n = g.normal;
        let (reduced_radius, reduced_mass) =
            reduced_radius_and_mass(g.radius_i, g.radius_j, g.mass_i, g.mass_j);
        let normal_stiffness = self.normal_stiffness * (reduced_radius * g.overlap).sqrt();
        let eta_n = self.damping_alpha * (reduced_mass * normal_stiffness).sqrt();
        let normal_speed = g.relative_velocity.dot(&n);
        let rolling = g.spin_i * g.radius_i + g.spin_j * g.radius_j;
        let slip = g.relative_velocity - n * normal_speed - rolling.cross(&n);
        let tangential = if force.sliding || force.tangential == Vec3::zeros() {
            Vec3::zeros()
        } else {
            -(slip * (self.tangential_damping_ratio * eta_n))
        };
        Some(DampingForces {
            normal: n * (-eta_n * normal_speed),
            tangential,
        })
    }

    #[inline]
    fn force(
        &self,
        g: &PairGeometry,
        history: &mut TangentialDisplacement,
        step: &StepInfo,
    ) -> PairForce {
        let n = g.normal;
        let delta = g.overlap;
        let (reduced_radius, reduced_mass) =
            reduced_radius_and_mass(g.radius_i, g.radius_j, g.mass_i, g.mass_j);
        let contact_radius = (reduced_radius * delta).sqrt();
        let normal_stiffness = self.normal_stiffness * contact_radius;
        let elastic = normal_stiffness * delta;
        let normal_speed = g.relative_velocity.dot(&n);
        let eta_n = self.damping_alpha * (reduced_mass * normal_stiffness).sqrt();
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
                let length_sq = xi.norm_squared();
                *xi -= n * xi_normal;
                let projected_sq = xi.norm_squared();
                // |ξ|/|ξ − (ξ·n̂)n̂| as one square root of the squares' quotient
                let scale = if projected_sq > 0.0 {
                    (length_sq / projected_sq).sqrt()
                } else {
                    0.0
                };
                *xi *= scale;
            }
            *xi += slip_velocity * step.dt;
        }
        let mut tangential = -(*xi * tangential_stiffness) - slip_velocity * eta_t;
        // |F_t| > μ|F_n| compared squared: the square root only for a sliding contact
        let magnitude_sq = tangential.norm_squared();
        let sliding = magnitude_sq > coulomb_limit * coulomb_limit
            && coulomb_cap(
                &mut tangential,
                xi,
                slip_velocity,
                magnitude_sq,
                coulomb_limit,
                tangential_stiffness,
                eta_t,
            );
        let torque_direction = tangential.cross(&n);
        PairForce {
            normal,
            tangential,
            torque_i: torque_direction * g.lever_i(),
            torque_j: torque_direction * g.lever_j(),
            sliding,
        }
    }

    /// The lanes side by side, in stages over all lanes (normal force and slip; frame
    /// update of `ξ`; trial tangential force; torques), each branch of
    /// [`force`](Self::force) computed on both sides and one selected, so the compiler
    /// keeps the lanes in vector registers; the Coulomb cap lane by lane for the lanes
    /// above the limit only. Each lane performs the operations of
    /// [`force`](Self::force) in the same order: lane by lane the result is bitwise that
    /// of `force` (tested in `tests/batch.rs`).
    fn force_batch(
        &self,
        b: &PairBatch,
        histories: &mut [TangentialDisplacement],
        lanes: &[usize; PAIR_LANES],
        step: &StepInfo,
        out: &mut PairBatchForces,
    ) {
        const L: usize = PAIR_LANES;
        let used = b.len.min(L);
        // (the lanes not in use compute on a zero spring, harmlessly)
        let mut xi = [[0.0; L]; 3];
        for (l, &h) in lanes.iter().enumerate().take(used) {
            let spring = histories[h].0;
            for (k, x) in xi.iter_mut().enumerate() {
                x[l] = spring[k];
            }
        }
        let (kn, kt) = (self.normal_stiffness, self.tangential_stiffness);
        let (alpha, ratio, mu) = (
            self.damping_alpha,
            self.tangential_damping_ratio,
            self.friction,
        );
        let tol = self.frame_update_tolerance;
        let (advance, dt) = (step.advance_history, step.dt);
        let mut slip = [[0.0; L]; 3];
        let mut limit = [0.0; L];
        let mut stiffness_t = [0.0; L];
        let mut damping_t = [0.0; L];
        let mut rotate = [false; L];
        // stage 1: normal force, slip velocity, whether ξ needs the frame update
        for l in 0..L {
            let (nx, ny, nz) = (b.normal[0][l], b.normal[1][l], b.normal[2][l]);
            let (vx, vy, vz) = (
                b.relative_velocity[0][l],
                b.relative_velocity[1][l],
                b.relative_velocity[2][l],
            );
            let (ri, rj) = (b.radius_i[l], b.radius_j[l]);
            let (mi, mj) = (b.mass_i[l], b.mass_j[l]);
            let delta = b.overlap[l];
            let (reduced_radius, reduced_mass) = reduced_radius_and_mass(ri, rj, mi, mj);
            let contact_radius = (reduced_radius * delta).sqrt();
            let normal_stiffness = kn * contact_radius;
            let elastic = normal_stiffness * delta;
            let normal_speed = vx * nx + vy * ny + vz * nz;
            let eta_n = alpha * (reduced_mass * normal_stiffness).sqrt();
            let normal_magnitude = elastic - eta_n * normal_speed;
            out.normal[0][l] = nx * normal_magnitude;
            out.normal[1][l] = ny * normal_magnitude;
            out.normal[2][l] = nz * normal_magnitude;
            let rx = b.spin_i[0][l] * ri + b.spin_j[0][l] * rj;
            let ry = b.spin_i[1][l] * ri + b.spin_j[1][l] * rj;
            let rz = b.spin_i[2][l] * ri + b.spin_j[2][l] * rj;
            // v − n (v·n) − rolling × n
            slip[0][l] = vx - nx * normal_speed - (ry * nz - rz * ny);
            slip[1][l] = vy - ny * normal_speed - (rz * nx - rx * nz);
            slip[2][l] = vz - nz * normal_speed - (rx * ny - ry * nx);
            limit[l] = mu * normal_magnitude.abs();
            stiffness_t[l] = kt * contact_radius;
            damping_t[l] = ratio * eta_n;
            let xi_normal = xi[0][l] * nx + xi[1][l] * ny + xi[2][l] * nz;
            rotate[l] = xi_normal.abs() * stiffness_t[l] > tol * limit[l];
        }
        if advance {
            // stage 2: rotate a tilted ξ into the tangent plane keeping its length (both
            // sides computed, one selected), then ξ += v_t δt
            for l in 0..L {
                let (nx, ny, nz) = (b.normal[0][l], b.normal[1][l], b.normal[2][l]);
                let (x, y, z) = (xi[0][l], xi[1][l], xi[2][l]);
                let xi_normal = x * nx + y * ny + z * nz;
                let length_sq = x * x + y * y + z * z;
                let (px, py, pz) = (x - nx * xi_normal, y - ny * xi_normal, z - nz * xi_normal);
                let projected_sq = px * px + py * py + pz * pz;
                let quotient = (length_sq / projected_sq).sqrt();
                let scale = if projected_sq > 0.0 { quotient } else { 0.0 };
                let r = rotate[l];
                xi[0][l] = if r { px * scale } else { x } + slip[0][l] * dt;
                xi[1][l] = if r { py * scale } else { y } + slip[1][l] * dt;
                xi[2][l] = if r { pz * scale } else { z } + slip[2][l] * dt;
            }
        }
        // stage 3: the trial tangential force and whether it exceeds the Coulomb limit
        // (compared squared)
        let mut magnitude_sq = [0.0; L];
        for l in 0..L {
            let tx = -(xi[0][l] * stiffness_t[l]) - slip[0][l] * damping_t[l];
            let ty = -(xi[1][l] * stiffness_t[l]) - slip[1][l] * damping_t[l];
            let tz = -(xi[2][l] * stiffness_t[l]) - slip[2][l] * damping_t[l];
            out.tangential[0][l] = tx;
            out.tangential[1][l] = ty;
            out.tangential[2][l] = tz;
            magnitude_sq[l] = tx * tx + ty * ty + tz * tz;
        }
        // stage 4: the Coulomb cap for the lanes in use above the limit: lane by lane
        // when one slides (all lanes' square roots and divisions would cost more),
        // all lanes side by side from VECTOR_CAP_LANES on
        // (all lanes compared, then the unused ones masked off: one vector compare and
        // its mask, where a loop to `used` extracts the lanes one by one)
        let mut over = 0u64;
        for l in 0..L {
            over |= ((magnitude_sq[l] > limit[l] * limit[l]) as u64) << l;
        }
        over &= u64::MAX.checked_shr((64 - used) as u32).unwrap_or(0);
        out.sliding = [false; L];
        if over.count_ones() >= VECTOR_CAP_LANES {
            // several lanes slide: the cap on all lanes side by side, kept for those above
            // the limit (each lane the operations of `coulomb_cap`, in its order)
            let mut scale = [0.0; L];
            let mut reset = [0.0; L];
            for l in 0..L {
                scale[l] = limit[l] / magnitude_sq[l].sqrt();
                reset[l] = -1.0 / stiffness_t[l];
            }
            for l in 0..L {
                if over & (1 << l) == 0 {
                    continue;
                }
                let stored = xi[0][l] * xi[0][l] + xi[1][l] * xi[1][l] + xi[2][l] * xi[2][l];
                if stored == 0.0 {
                    for a in 0..3 {
                        out.tangential[a][l] = 0.0;
                    }
                    continue;
                }
                out.sliding[l] = true;
                for a in 0..3 {
                    out.tangential[a][l] *= scale[l];
                }
                if stiffness_t[l] > 0.0 {
                    for a in 0..3 {
                        xi[a][l] = (out.tangential[a][l] + slip[a][l] * damping_t[l]) * reset[l];
                    }
                }
            }
            over = 0;
        }
        let lane = |v: &[[f64; L]; 3], l: usize| Vec3::new(v[0][l], v[1][l], v[2][l]);
        while over != 0 {
            let l = over.trailing_zeros() as usize;
            over &= over - 1;
            let (mut tangential, mut spring) = (lane(&out.tangential, l), lane(&xi, l));
            out.sliding[l] = coulomb_cap(
                &mut tangential,
                &mut spring,
                lane(&slip, l),
                magnitude_sq[l],
                limit[l],
                stiffness_t[l],
                damping_t[l],
            );
            for a in 0..3 {
                out.tangential[a][l] = tangential[a];
                xi[a][l] = spring[a];
            }
        }
        // stage 5: torques (F_t × n̂) times the levers
        for l in 0..L {
            let (nx, ny, nz) = (b.normal[0][l], b.normal[1][l], b.normal[2][l]);
            let (tx, ty, tz) = (
                out.tangential[0][l],
                out.tangential[1][l],
                out.tangential[2][l],
            );
            let (dx, dy, dz) = (ty * nz - tz * ny, tz * nx - tx * nz, tx * ny - ty * nx);
            let lever_i = b.radius_i[l] - 0.5 * b.overlap[l];
            let lever_j = b.radius_j[l] - 0.5 * b.overlap[l];
            out.torque_i[0][l] = dx * lever_i;
            out.torque_i[1][l] = dy * lever_i;
            out.torque_i[2][l] = dz * lever_i;
            out.torque_j[0][l] = dx * lever_j;
            out.torque_j[1][l] = dy * lever_j;
            out.torque_j[2][l] = dz * lever_j;
        }
        for (l, &h) in lanes.iter().enumerate().take(used) {
            histories[h].0 = Vec3::new(xi[0][l], xi[1][l], xi[2][l]);
        }
    }
}
