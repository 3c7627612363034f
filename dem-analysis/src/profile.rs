//! Velocity profiles `v_x / v_aff` against `z / L` in equal z-layers.

use crate::Observable;
use crate::check;
use crate::error::{AnalysisError, Result};
use dem_core::{Snapshot, WallSide};
use serde::{Deserialize, Serialize};

/// One layer of a velocity profile (one row of the profile output file).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProfileRow {
    /// Height of the layer's centre over the box height, `z / L` (in `(0, 1)`).
    #[serde(rename = "z_over_L")]
    pub z_over_l: f64,
    /// Mean `v_x / v_aff` of the grains of the layer over every sample (plain mean per
    /// grain sample), `v_aff` the top wall speed; `None` for a layer never holding a grain.
    pub vx_over_vaff: Option<f64>,
    /// Number of grain samples averaged (grains × snapshots).
    pub samples: u64,
}

/// The top wall speed `v_aff` (the x component of its velocity, SPEC `v_w = v_aff x̂`),
/// checked finite and non-zero.
pub fn affine_speed(snapshot: &Snapshot<'_>) -> Result<f64> {
    let wall = snapshot
        .domain
        .wall(WallSide::Top)
        .ok_or(AnalysisError::NoTopWall)?;
    let v = wall.velocity.x;
    if v.is_finite() && v != 0.0 {
        Ok(v)
    } else {
        Err(AnalysisError::InvalidWallSpeed(v))
    }
}

/// Accumulates the velocity profile `v_x / v_aff` over many snapshots (SPEC "Velocity
/// profile": mean `v_x` in equal z-layers, reported against `z/L`).
///
/// Each grain sample adds `v_x,i / v_aff` (the snapshot's own `v_aff`) to the layer holding
/// its centre; layers are `layers` equal slices of the box height `L = hi_z − lo_z`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VelocityProfileAccumulator {
    layers: usize,
    sum: Vec<f64>,
    samples: Vec<u64>,
    snapshots: u64,
}

impl VelocityProfileAccumulator {
    /// An empty accumulator with `layers` equal z-layers (at least 1).
    pub fn new(layers: usize) -> Result<Self> {
        if layers == 0 {
            return Err(AnalysisError::NoLayers {
                what: "the velocity profile",
            });
        }
        Ok(Self {
            layers,
            sum: vec![0.0; layers],
            samples: vec![0; layers],
            snapshots: 0,
        })
    }

    /// Adds one snapshot. Fails (adding nothing) if the box has no moving top wall.
    pub fn add(&mut self, snapshot: &Snapshot<'_>) -> Result<()> {
        check::grain_arrays(snapshot)?;
        let v_aff = affine_speed(snapshot)?;
        let [_, _, height] = check::box_lengths(snapshot.domain)?;
        let lo = snapshot.domain.lo.z;
        for (p, v) in snapshot
            .grains
            .position
            .iter()
            .zip(&snapshot.grains.velocity)
        {
            let k = check::layer_of(p.z, lo, height, self.layers);
            self.sum[k] += v.x / v_aff;
            self.samples[k] += 1;
        }
        self.snapshots += 1;
        Ok(())
    }

    /// Number of snapshots added.
    pub fn snapshots(&self) -> u64 {
        self.snapshots
    }

    /// Number of layers.
    pub fn layers(&self) -> usize {
        self.layers
    }

    /// The profile so far, from the bottom layer up.
    pub fn rows(&self) -> Vec<ProfileRow> {
        let n = self.layers as f64;
        self.sum
            .iter()
            .zip(&self.samples)
            .enumerate()
            .map(|(k, (&s, &c))| ProfileRow {
                z_over_l: (k as f64 + 0.5) / n,
                vx_over_vaff: (c > 0).then(|| s / c as f64),
                samples: c,
            })
            .collect()
    }
}

/// The velocity profile of one snapshot as an [`Observable`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct VelocityProfile {
    /// Number of equal z-layers.
    pub layers: usize,
}

impl Observable for VelocityProfile {
    type Output = Result<Vec<ProfileRow>>;
    fn measure(&self, snapshot: &Snapshot<'_>) -> Self::Output {
        let mut acc = VelocityProfileAccumulator::new(self.layers)?;
        acc.add(snapshot)?;
        Ok(acc.rows())
    }
}
