//! Consistency checks on a snapshot, so that indexing never panics on bad input.

use crate::error::{AnalysisError, Result};
use dem_core::{Domain, Snapshot};

/// Checks that every per-grain array the analysis reads has one entry per grain.
pub(crate) fn grain_arrays(snapshot: &Snapshot<'_>) -> Result<()> {
    let g = snapshot.grains;
    let n = g.len();
    let lens = [
        ("grain_type", g.grain_type.len()),
        ("radius", g.radius.len()),
        ("mass", g.mass.len()),
        ("inverse_inertia", g.inverse_inertia.len()),
        ("position", g.position.len()),
        ("velocity", g.velocity.len()),
        ("spin", g.spin.len()),
    ];
    for (name, len) in lens {
        if len != n {
            return Err(AnalysisError::InconsistentSnapshot(format!(
                "{n} grain ids but {len} entries in {name}"
            )));
        }
    }
    Ok(())
}

/// Checks that every pair contact names grains that exist.
pub(crate) fn contact_indices(snapshot: &Snapshot<'_>) -> Result<()> {
    let n = snapshot.grains.len();
    for (k, c) in snapshot.contacts.pairs.iter().enumerate() {
        for g in [c.i, c.j] {
            if g as usize >= n {
                return Err(AnalysisError::InconsistentSnapshot(format!(
                    "pair contact {k} names grain {g}, but the snapshot holds {n} grains"
                )));
            }
        }
    }
    for (k, c) in snapshot.contacts.walls.iter().enumerate() {
        if c.grain as usize >= n {
            return Err(AnalysisError::InconsistentSnapshot(format!(
                "wall contact {k} names grain {}, but the snapshot holds {n} grains",
                c.grain
            )));
        }
    }
    Ok(())
}

/// The box edge lengths, checked finite and positive.
pub(crate) fn box_lengths(domain: &Domain) -> Result<[f64; 3]> {
    let l = domain.lengths();
    let lengths = [l.x, l.y, l.z];
    for (k, &len) in lengths.iter().enumerate() {
        if !(len.is_finite() && len > 0.0) {
            return Err(AnalysisError::InvalidDomain(format!(
                "edge length along {} is {len}; it must be finite and > 0",
                dem_core::domain::AXIS_NAMES[k]
            )));
        }
    }
    Ok(lengths)
}

/// The box volume `V` (SPEC: `V = L³` for the cubic cell), checked positive.
pub(crate) fn box_volume(domain: &Domain) -> Result<f64> {
    let [lx, ly, lz] = box_lengths(domain)?;
    Ok(lx * ly * lz)
}

/// Index of the equal z-layer (of `layers` over the box height) holding height `z`;
/// heights outside the box (a grain overlapping a wall) go to the nearest end layer.
pub(crate) fn layer_of(z: f64, lo: f64, height: f64, layers: usize) -> usize {
    let s = ((z - lo) / height * layers as f64).floor();
    if s.is_nan() || s < 0.0 {
        0
    } else {
        (s as usize).min(layers - 1)
    }
}
