//! Output rows: the thermo time series and the mixing rows, ready for a CSV writer.

use crate::check;
use crate::cubes::PlaneAverages;
use crate::error::{AnalysisError, Result};
use crate::kinetic::pressure;
use dem_core::Snapshot;
use serde::{Deserialize, Serialize};

/// The paper's normal stiffness `k_n = 17e6` (SPEC parameter table), the pressure unit.
pub const PAPER_NORMAL_STIFFNESS: f64 = 17e6;

/// Default number of z-layers of the streaming profile removed from the temperature.
/// A choice (SPEC leaves it open): 10 layers are ≈ 2.5 diameters of the most common grain
/// (type 4) thick in the paper's smallest box (`L = 54.241`), fine enough to follow its
/// shear bands.
pub const DEFAULT_TEMPERATURE_LAYERS: usize = 10;

/// The collision time `t_col = sqrt(m / (d k_n))` (SPEC "Units") in the units `m = d = 1`,
/// i.e. `sqrt(1/k_n)` (≈ 2.4254e-4 for `k_n = 17e6`).
pub fn collision_time(normal_stiffness: f64) -> f64 {
    (1.0 / normal_stiffness).sqrt()
}

/// The shear strain `γ = v_aff t / L` (SPEC "Geometry") after shearing for `time`.
pub fn shear_strain(affine_speed: f64, time: f64, height: f64) -> f64 {
    affine_speed * time / height
}

/// Settings of a thermo row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThermoSettings {
    /// Normal stiffness `k_n`: pressures and stresses are reported as `P/k_n`, `σ/k_n`.
    pub normal_stiffness: f64,
    /// Number of z-layers of the streaming profile removed from the temperature.
    pub layers: usize,
}

impl Default for ThermoSettings {
    fn default() -> Self {
        Self {
            normal_stiffness: PAPER_NORMAL_STIFFNESS,
            layers: DEFAULT_TEMPERATURE_LAYERS,
        }
    }
}

/// One row of the thermo time series; field names are the output file's columns.
///
/// `sxz_kn` holds `σ_xz/k_n` with SPEC's sign (negative under shear); the paper's shear
/// stress is `τ/k_n = −sxz_kn` ([`ThermoRow::shear_stress_kn`]).
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThermoRow {
    /// Step number.
    pub step: u64,
    /// Simulated time.
    pub time: f64,
    /// Shear strain `γ`.
    pub strain: f64,
    /// Pressure `P/k_n`, `P = (N/V) T + tr σ/3`.
    pub P_kn: f64,
    /// Kinetic part of the pressure, `(N/V) T / k_n`.
    pub Pkin_kn: f64,
    /// `σ_xx/k_n`.
    pub sxx_kn: f64,
    /// `σ_yy/k_n`.
    pub syy_kn: f64,
    /// `σ_zz/k_n`.
    pub szz_kn: f64,
    /// `σ_xy/k_n`.
    pub sxy_kn: f64,
    /// `σ_xz/k_n` (SPEC sign: negative under shear; `τ = −σ_xz`).
    pub sxz_kn: f64,
    /// `σ_yz/k_n`.
    pub syz_kn: f64,
    /// Number of pair contacts.
    pub contacts: usize,
    /// Number of grain–wall contacts.
    pub wall_contacts: usize,
    /// Translational kinetic energy `Σ ½ m_i v_i²` (absolute velocities, streaming included).
    pub ke_trans: f64,
    /// Rotational kinetic energy `Σ ½ I_i ω_i²`.
    pub ke_rot: f64,
}

impl ThermoRow {
    /// Measures a row from a snapshot; `strain` is the shear strain `γ` at this snapshot
    /// (the engine knows when the shear started; see [`shear_strain`]).
    pub fn measure(
        snapshot: &Snapshot<'_>,
        settings: &ThermoSettings,
        strain: f64,
    ) -> Result<Self> {
        let kn = settings.normal_stiffness;
        if !(kn.is_finite() && kn > 0.0) {
            return Err(AnalysisError::InvalidParameter {
                name: "normal_stiffness",
                value: kn,
                allowed: "a finite value > 0",
            });
        }
        check::grain_arrays(snapshot)?;
        let p = pressure(snapshot, settings.layers)?;
        let s = p.stress.scaled(1.0 / kn);
        let g = snapshot.grains;
        Ok(Self {
            step: snapshot.step,
            time: snapshot.time,
            strain,
            P_kn: p.pressure / kn,
            Pkin_kn: p.kinetic_pressure / kn,
            sxx_kn: s.xx(),
            syy_kn: s.yy(),
            szz_kn: s.zz(),
            sxy_kn: s.xy(),
            sxz_kn: s.xz(),
            syz_kn: s.yz(),
            contacts: snapshot.contacts.pairs.len(),
            wall_contacts: snapshot.contacts.walls.len(),
            ke_trans: g.translational_kinetic_energy(),
            ke_rot: g.rotational_kinetic_energy(),
        })
    }

    /// The shear stress `τ/k_n = −σ_xz/k_n` (SPEC).
    pub fn shear_stress_kn(&self) -> f64 {
        -self.sxz_kn
    }
}

/// One row of the mixing output: the averages over one z-plane at one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MixingRow {
    /// Step number.
    pub step: u64,
    /// Shear strain `γ`.
    pub strain: f64,
    /// The plane's lower z.
    pub plane_z: f64,
    /// `⟨δΘ⟩` over the plane's non-empty cubes (the weighting goes in the file header).
    pub delta_theta: Option<f64>,
    /// `⟨γ̇_loc⟩` over the plane's cubes.
    pub local_strain_rate: Option<f64>,
    /// `⟨n_c⟩` over the plane's cubes (`None` without contacts).
    pub coordination: Option<f64>,
    /// Number of non-empty cubes averaged.
    pub cubes: usize,
}

impl MixingRow {
    /// One row per plane, from the plane averages of one snapshot.
    pub fn from_planes(step: u64, strain: f64, planes: &[PlaneAverages]) -> Vec<Self> {
        planes
            .iter()
            .map(|p| Self {
                step,
                strain,
                plane_z: p.plane_z,
                delta_theta: p.delta_theta,
                local_strain_rate: p.local_strain_rate,
                coordination: p.coordination,
                cubes: p.cubes,
            })
            .collect()
    }
}
