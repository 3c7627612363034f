//! Bias-removed kinetic temperature (with rotation) and the pressure.

use crate::Observable;
use crate::check;
use crate::error::{AnalysisError, Result};
use crate::stress::{StressTensor, stress_tensor};
use dem_core::Snapshot;
use serde::{Deserialize, Serialize};

/// The streaming profile `v̄_x(z)`: the mean `v_x` (plain mean over grains, no mass
/// weight) of each of `layers` equal z-layers spanning the box height; `None` for a layer
/// holding no grain centre. Grains outside `[lo_z, hi_z]` count in the nearest end layer.
pub fn streaming_profile(snapshot: &Snapshot<'_>, layers: usize) -> Result<Vec<Option<f64>>> {
    if layers == 0 {
        return Err(AnalysisError::NoLayers {
            what: "the streaming profile",
        });
    }
    check::grain_arrays(snapshot)?;
    let [_, _, height] = check::box_lengths(snapshot.domain)?;
    let lo = snapshot.domain.lo.z;
    let mut sum = vec![0.0; layers];
    let mut count = vec![0usize; layers];
    for (p, v) in snapshot
        .grains
        .position
        .iter()
        .zip(&snapshot.grains.velocity)
    {
        let k = check::layer_of(p.z, lo, height, layers);
        sum[k] += v.x;
        count[k] += 1;
    }
    Ok(sum
        .iter()
        .zip(&count)
        .map(|(&s, &n)| (n > 0).then(|| s / n as f64))
        .collect())
}

/// The kinetic temperature with the streaming bias removed, and its parts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Temperature {
    /// `T = (2/(6N)) [ ½ Σ m_i((v_ix − v̄_x(z_i))² + v_iy² + v_iz²) + Σ ½ I_i ω_i² ]`
    /// (SPEC; 0 for a snapshot with no grain).
    pub temperature: f64,
    /// The translational part with the bias removed,
    /// `½ Σ m_i((v_ix − v̄_x(z_i))² + v_iy² + v_iz²)`.
    pub fluctuating_kinetic_energy: f64,
    /// The rotational part `Σ ½ I_i ω_i²`, with `I = (2/5) m R²` (SPEC: the paper prints
    /// `¼ m R² ω²`; the code uses `½ I ω²`).
    pub rotational_kinetic_energy: f64,
    /// Number of grains `N`.
    pub grains: usize,
    /// Number of z-layers of the streaming profile.
    pub layers: usize,
}

/// Computes the bias-removed kinetic temperature `T` (SPEC "Kinetic temperature"), the
/// streaming profile taken in `layers` equal z-layers ([`streaming_profile`]).
pub fn kinetic_temperature(snapshot: &Snapshot<'_>, layers: usize) -> Result<Temperature> {
    let profile = streaming_profile(snapshot, layers)?;
    let [_, _, height] = check::box_lengths(snapshot.domain)?;
    let lo = snapshot.domain.lo.z;
    let g = snapshot.grains;
    let mut translational = 0.0;
    let mut rotational = 0.0;
    for i in 0..g.len() {
        let (p, v) = (g.position[i], g.velocity[i]);
        let k = check::layer_of(p.z, lo, height, layers);
        let bias = profile[k].unwrap_or(0.0);
        let dvx = v.x - bias;
        translational += 0.5 * g.mass[i] * (dvx * dvx + v.y * v.y + v.z * v.z);
        // ½ I ω² with I = 1 / inverse_inertia (solid sphere, 2/5 m R²).
        rotational += 0.5 * g.spin[i].norm_squared() / g.inverse_inertia[i];
    }
    let n = g.len();
    let temperature = if n == 0 {
        0.0
    } else {
        2.0 / (6.0 * n as f64) * (translational + rotational)
    };
    Ok(Temperature {
        temperature,
        fluctuating_kinetic_energy: translational,
        rotational_kinetic_energy: rotational,
        grains: n,
        layers,
    })
}

/// The bias-removed temperature as an [`Observable`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct KineticTemperature {
    /// Number of equal z-layers for the streaming profile `v̄_x(z)`.
    pub layers: usize,
}

impl Observable for KineticTemperature {
    type Output = Result<Temperature>;
    fn measure(&self, snapshot: &Snapshot<'_>) -> Self::Output {
        kinetic_temperature(snapshot, self.layers)
    }
}

/// The pressure and its parts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PressureMeasurement {
    /// `P = (N/V) T + (σ_xx + σ_yy + σ_zz)/3` (SPEC "Pressure").
    pub pressure: f64,
    /// The kinetic part alone, `(N/V) T`.
    pub kinetic_pressure: f64,
    /// The contact part alone, `tr σ / 3`.
    pub contact_pressure: f64,
    /// The temperature `T` used.
    pub temperature: Temperature,
    /// The stress tensor `σ` used.
    pub stress: StressTensor,
}

/// Computes the pressure `P = (N/V) T + tr σ / 3` (SPEC), `V` the box volume, `T` the
/// bias-removed temperature over `layers` z-layers.
pub fn pressure(snapshot: &Snapshot<'_>, layers: usize) -> Result<PressureMeasurement> {
    let temperature = kinetic_temperature(snapshot, layers)?;
    let stress = stress_tensor(snapshot)?;
    let volume = check::box_volume(snapshot.domain)?;
    let kinetic_pressure = temperature.grains as f64 / volume * temperature.temperature;
    let contact_pressure = stress.contact_pressure();
    Ok(PressureMeasurement {
        pressure: kinetic_pressure + contact_pressure,
        kinetic_pressure,
        contact_pressure,
        temperature,
        stress,
    })
}

/// The pressure as an [`Observable`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Pressure {
    /// Number of equal z-layers for the streaming profile of the temperature.
    pub layers: usize,
}

impl Observable for Pressure {
    type Output = Result<PressureMeasurement>;
    fn measure(&self, snapshot: &Snapshot<'_>) -> Self::Output {
        pressure(snapshot, self.layers)
    }
}
