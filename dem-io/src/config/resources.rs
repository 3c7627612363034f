//! What a study asks of the machine, estimated from the study file alone before
//! anything is allocated: grains, mixing cubes, steps and bytes of memory. The
//! validation refuses what no machine can run ([`MAX_GRAINS`], [`MAX_MIXING_CUBES`],
//! [`MAX_STEPS`]); a runner compares [`Resources::bytes`] with the memory it has.

use super::Config;

/// The most grains the engine holds: it indexes grains with 32-bit integers in its
/// pair lists.
pub const MAX_GRAINS: f64 = u32::MAX as f64;

/// The most mixing cubes a sample may have (the analysis's own limit).
pub const MAX_MIXING_CUBES: f64 = dem_analysis::cubes::MAX_CUBES;

/// The most steps one stage may plan (about 2000 times the paper's longest run).
pub const MAX_STEPS: f64 = 1e13;

/// Heap bytes per grain a run may take at its peak: the engine's arrays, neighbor and
/// contact lists, plus a checkpoint's copy of the grains and the output buffers (an
/// upper estimate: `dem bench` reports the engine's own share as `bytes/grain`).
pub const BYTES_PER_GRAIN: f64 = 1024.0;

/// Heap bytes per mixing cube and grain type of a sample (per-type densities, counts,
/// masses and rates of each cube).
pub const BYTES_PER_CUBE_AND_TYPE: f64 = 48.0;

/// The estimate of what a study needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resources {
    /// Grains of the powder in the box (SPEC's count rule), as a float so that absurd
    /// boxes do not overflow.
    pub grains: f64,
    /// Mixing cubes of side `sampling.cube` in the box.
    pub mixing_cubes: f64,
    /// Heap bytes at the peak: grains times [`BYTES_PER_GRAIN`] plus the cubes' arrays.
    pub bytes: f64,
}

impl Resources {
    /// The estimate for `config` (its box; a sweep's largest box is checked by the
    /// validation point by point).
    pub fn of(config: &Config) -> Self {
        Self::of_box(config, config.cell.length)
    }

    /// The estimate for `config` in a box of side `length`.
    pub fn of_box(config: &Config, length: f64) -> Self {
        let grains: f64 = config
            .powder()
            .counts(length, config.powder.volume_fraction)
            .iter()
            .map(|&n| n as f64)
            .sum();
        let per_axis = (length / config.sampling.cube).floor().max(1.0);
        let mixing_cubes = per_axis.powi(3);
        let types = config.powder.types.len().max(1) as f64;
        Self {
            grains,
            mixing_cubes,
            bytes: grains * BYTES_PER_GRAIN + mixing_cubes * types * BYTES_PER_CUBE_AND_TYPE,
        }
    }
}

/// Bytes in words: `1.5 GiB`, `340 MiB`.
pub fn human_bytes(bytes: f64) -> String {
    const UNITS: [&str; 6] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut value = bytes;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit + 1 == UNITS.len() && value >= 1024.0 {
        return format!("{bytes:.2e} B");
    }
    format!("{value:.3} {}", UNITS[unit])
}
