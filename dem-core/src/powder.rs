//! The powder of the paper's Table I and SPEC's rule for the grain counts of a box.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// One grain type of a powder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GrainType {
    /// Type number (1-based, as in LAMMPS).
    pub id: u32,
    /// Diameter `d_s`.
    pub diameter: f64,
    /// Mass `m_s` (given, not derived from a density).
    pub mass: f64,
    /// Weight fraction `w_s` (Table I gives percent; here as a fraction of 1).
    pub weight_fraction: f64,
}

impl GrainType {
    /// Radius `d_s / 2`.
    pub fn radius(&self) -> f64 {
        0.5 * self.diameter
    }

    /// Sphere volume `v_s = π d_s³ / 6`.
    pub fn volume(&self) -> f64 {
        PI * self.diameter.powi(3) / 6.0
    }
}

/// A powder: a list of grain types with their weight fractions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Powder {
    /// The types, in type-number order.
    pub types: Vec<GrainType>,
}

impl Powder {
    /// The paper's Table I: seven types, diameters 1 to 21.39.
    pub fn paper() -> Self {
        let table = [
            (1.0, 1.0, 0.3),
            (1.23, 2.504, 1.5),
            (1.944, 5.161, 4.7),
            (2.212, 4.12, 55.4),
            (3.998, 41.85, 27.0),
            (4.269, 48.16, 10.8),
            (21.39, 13157.0, 0.2),
        ];
        Self {
            types: table
                .iter()
                .enumerate()
                .map(|(k, &(diameter, mass, percent))| GrainType {
                    id: k as u32 + 1,
                    diameter,
                    mass,
                    weight_fraction: percent / 100.0,
                })
                .collect(),
        }
    }

    /// The type with number `id`.
    pub fn by_id(&self, id: u32) -> Option<&GrainType> {
        self.types.iter().find(|t| t.id == id)
    }

    /// Largest diameter.
    pub fn max_diameter(&self) -> f64 {
        self.types.iter().map(|t| t.diameter).fold(0.0, f64::max)
    }

    /// Grain counts per type for a cube of side `l` at volume fraction `phi` (SPEC):
    /// `W = φL³ / Σ_s (w_s/m_s) v_s`; the largest type (the last one) gets
    /// `max(1, round(W w/m))`; the remaining solid volume is split over the other types
    /// by the same rule, each count rounded.
    pub fn counts(&self, l: f64, phi: f64) -> Vec<u64> {
        self.counts_for_volume(l * l * l, phi)
    }

    /// As [`counts`](Self::counts), for a box of any shape with volume `box_volume`.
    pub fn counts_for_volume(&self, box_volume: f64, phi: f64) -> Vec<u64> {
        let solid = phi * box_volume;
        let n = self.types.len();
        if n == 0 {
            return Vec::new();
        }
        let per_weight = |types: &[GrainType]| -> f64 {
            types
                .iter()
                .map(|t| t.weight_fraction / t.mass * t.volume())
                .sum()
        };
        let total_weight = solid / per_weight(&self.types);
        let largest = &self.types[n - 1];
        let n_largest =
            ((total_weight * largest.weight_fraction / largest.mass).round() as u64).max(1);
        let remaining = solid - n_largest as f64 * largest.volume();
        let rest = &self.types[..n - 1];
        let rest_weight = remaining / per_weight(rest);
        let mut counts: Vec<u64> = rest
            .iter()
            .map(|t| (rest_weight * t.weight_fraction / t.mass).round().max(0.0) as u64)
            .collect();
        counts.push(n_largest);
        counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_reproduce_spec_table() {
        let p = Powder::paper();
        let cases: [(f64, [u64; 7]); 4] = [
            (28.728, [25, 49, 75, 1101, 53, 18, 1]),
            (54.241, [245, 488, 742, 10962, 526, 183, 1]),
            (114.94, [2445, 4882, 7422, 109584, 5258, 1828, 1]),
            (247.26, [24463, 48848, 74259, 1096477, 52608, 18286, 1]),
        ];
        for (l, expected) in cases {
            assert_eq!(p.counts(l, 0.6), expected.to_vec(), "L = {l}");
        }
        assert_eq!(p.counts(54.241, 0.6).iter().sum::<u64>(), 13147);
    }
}
