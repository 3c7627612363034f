//! The grains: a structure of arrays holding every per-grain quantity.

use crate::error::CoreError;
use crate::vector::{Vec3, ZERO};
use serde::{Deserialize, Serialize};

/// Ratio `I / (m R²)` of a solid sphere (SPEC: `I = (2/5) m R²`).
pub const SOLID_SPHERE_INERTIA_FACTOR: f64 = 0.4;

/// One grain's properties, used to add a grain to [`Grains`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grain {
    /// Stable id, unique, kept across re-orderings and checkpoints.
    pub id: u64,
    /// Grain type (1..=7 for the paper's powder).
    pub grain_type: u32,
    /// Radius `R`.
    pub radius: f64,
    /// Mass `m` (given per type, not derived from a density).
    pub mass: f64,
    /// Centre position `r`.
    pub position: Vec3,
    /// Translational velocity `v`.
    pub velocity: Vec3,
    /// Angular velocity `ω`.
    pub spin: Vec3,
}

impl Grain {
    /// A grain at rest.
    pub fn at_rest(id: u64, grain_type: u32, radius: f64, mass: f64, position: Vec3) -> Self {
        Self {
            id,
            grain_type,
            radius,
            mass,
            position,
            velocity: ZERO,
            spin: ZERO,
        }
    }
}

/// Every grain of a system, as a structure of arrays (index `i` is the same grain in
/// every array).
///
/// The inverse moment of inertia is derived from mass and radius for solid spheres
/// (`1 / (0.4 m R²)`) by [`Grains::push`]; keep it consistent if you edit `mass` or
/// `radius` directly (call [`Grains::refresh_inertia`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Grains {
    /// Stable ids.
    pub id: Vec<u64>,
    /// Grain types.
    pub grain_type: Vec<u32>,
    /// Radii `R_i`.
    pub radius: Vec<f64>,
    /// Masses `m_i`.
    pub mass: Vec<f64>,
    /// Inverse moments of inertia `1/I_i`.
    pub inverse_inertia: Vec<f64>,
    /// Positions `r_i`.
    pub position: Vec<Vec3>,
    /// Velocities `v_i`.
    pub velocity: Vec<Vec3>,
    /// Angular velocities `ω_i`.
    pub spin: Vec<Vec3>,
    /// Total forces `F_i` from the last force evaluation.
    pub force: Vec<Vec3>,
    /// Total torques `τ_i` from the last force evaluation.
    pub torque: Vec<Vec3>,
}

impl Grains {
    /// No grains.
    pub fn new() -> Self {
        Self::default()
    }

    /// No grains, with room for `n`.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            id: Vec::with_capacity(n),
            grain_type: Vec::with_capacity(n),
            radius: Vec::with_capacity(n),
            mass: Vec::with_capacity(n),
            inverse_inertia: Vec::with_capacity(n),
            position: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
            spin: Vec::with_capacity(n),
            force: Vec::with_capacity(n),
            torque: Vec::with_capacity(n),
        }
    }

    /// Builds the arrays from a list of grains.
    pub fn from_grains(list: &[Grain]) -> Self {
        let mut grains = Self::with_capacity(list.len());
        for g in list {
            grains.push(*g);
        }
        grains
    }

    /// Adds a grain (force and torque start at zero).
    pub fn push(&mut self, g: Grain) {
        self.id.push(g.id);
        self.grain_type.push(g.grain_type);
        self.radius.push(g.radius);
        self.mass.push(g.mass);
        self.inverse_inertia
            .push(solid_sphere_inverse_inertia(g.mass, g.radius));
        self.position.push(g.position);
        self.velocity.push(g.velocity);
        self.spin.push(g.spin);
        self.force.push(ZERO);
        self.torque.push(ZERO);
    }

    /// The grain at index `i`, as a value.
    pub fn get(&self, i: usize) -> Grain {
        Grain {
            id: self.id[i],
            grain_type: self.grain_type[i],
            radius: self.radius[i],
            mass: self.mass[i],
            position: self.position[i],
            velocity: self.velocity[i],
            spin: self.spin[i],
        }
    }

    /// Number of grains.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether there are no grains.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Recomputes `inverse_inertia` from `mass` and `radius` (solid spheres).
    pub fn refresh_inertia(&mut self) {
        for ((inv, &m), &r) in self
            .inverse_inertia
            .iter_mut()
            .zip(&self.mass)
            .zip(&self.radius)
        {
            *inv = solid_sphere_inverse_inertia(m, r);
        }
    }

    /// Checks lengths, finiteness, positive radii and masses, and unique ids.
    pub fn validate(&self) -> Result<(), CoreError> {
        let n = self.len();
        let lens = [
            ("grain_type", self.grain_type.len()),
            ("radius", self.radius.len()),
            ("mass", self.mass.len()),
            ("inverse_inertia", self.inverse_inertia.len()),
            ("position", self.position.len()),
            ("velocity", self.velocity.len()),
            ("spin", self.spin.len()),
            ("force", self.force.len()),
            ("torque", self.torque.len()),
        ];
        for (name, len) in lens {
            if len != n {
                return Err(CoreError::InconsistentLengths(format!(
                    "{n} ids but {len} entries in {name}"
                )));
            }
        }
        for i in 0..n {
            let id = self.id[i];
            let positive = |field: &'static str, value: f64| {
                if value.is_finite() && value > 0.0 {
                    Ok(())
                } else {
                    Err(CoreError::InvalidGrain {
                        index: i,
                        id,
                        field,
                        value,
                        allowed: "a finite value > 0",
                    })
                }
            };
            positive("radius", self.radius[i])?;
            positive("mass", self.mass[i])?;
            let vectors = [
                ("position", self.position[i]),
                ("velocity", self.velocity[i]),
                ("spin", self.spin[i]),
            ];
            for (field, v) in vectors {
                if let Some(bad) = v.iter().copied().find(|c| !c.is_finite()) {
                    return Err(CoreError::InvalidGrain {
                        index: i,
                        id,
                        field,
                        value: bad,
                        allowed: "finite components",
                    });
                }
            }
        }
        let mut ids: Vec<(u64, usize)> = self.id.iter().copied().zip(0..n).collect();
        ids.sort_unstable();
        for w in ids.windows(2) {
            if w[0].0 == w[1].0 {
                return Err(CoreError::DuplicateId {
                    id: w[0].0,
                    first: w[0].1.min(w[1].1),
                    second: w[0].1.max(w[1].1),
                });
            }
        }
        Ok(())
    }

    /// Re-orders the grains: afterwards grain `k` is the grain that was at `order[k]`.
    pub fn permute(&mut self, order: &[usize]) -> Result<(), CoreError> {
        check_permutation(order, self.len())?;
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
            let permuted: Vec<T> = order.iter().map(|&k| v[k]).collect();
            *v = permuted;
        }
        apply(&mut self.id, order);
        apply(&mut self.grain_type, order);
        apply(&mut self.radius, order);
        apply(&mut self.mass, order);
        apply(&mut self.inverse_inertia, order);
        apply(&mut self.position, order);
        apply(&mut self.velocity, order);
        apply(&mut self.spin, order);
        apply(&mut self.force, order);
        apply(&mut self.torque, order);
        Ok(())
    }

    /// Total linear momentum `Σ m_i v_i`.
    pub fn linear_momentum(&self) -> Vec3 {
        self.mass
            .iter()
            .zip(&self.velocity)
            .fold(ZERO, |acc, (&m, v)| acc + v * m)
    }

    /// Total angular momentum about `origin`, orbital plus spin:
    /// `Σ (r_i − o) × m_i v_i + I_i ω_i`.
    pub fn angular_momentum(&self, origin: &Vec3) -> Vec3 {
        (0..self.len()).fold(ZERO, |acc, i| {
            let r = self.position[i] - origin;
            acc + r.cross(&(self.velocity[i] * self.mass[i]))
                + self.spin[i] / self.inverse_inertia[i]
        })
    }

    /// Translational kinetic energy `Σ ½ m_i v_i²`.
    pub fn translational_kinetic_energy(&self) -> f64 {
        self.mass
            .iter()
            .zip(&self.velocity)
            .map(|(&m, v)| 0.5 * m * v.norm_squared())
            .sum()
    }

    /// Rotational kinetic energy `Σ ½ I_i ω_i²`.
    pub fn rotational_kinetic_energy(&self) -> f64 {
        self.inverse_inertia
            .iter()
            .zip(&self.spin)
            .map(|(&inv, w)| 0.5 * w.norm_squared() / inv)
            .sum()
    }

    /// A checksum of the dynamic state: FNV-1a over the bits of every grain's id,
    /// position, velocity and spin, the grains taken in id order, so that it does not
    /// depend on how the engine ordered (or, across processes, distributed) them. Equal
    /// checksums mean bitwise equal states, up to FNV's collisions.
    pub fn state_checksum(&self) -> u64 {
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_unstable_by_key(|&i| self.id[i]);
        let mut hash = 0xcbf2_9ce4_8422_2325_u64;
        let mut mix = |bits: u64| hash = (hash ^ bits).wrapping_mul(0x0000_0100_0000_01b3);
        for i in order {
            mix(self.id[i]);
            for v in [self.position[i], self.velocity[i], self.spin[i]] {
                for x in v.iter() {
                    mix(x.to_bits());
                }
            }
        }
        hash
    }

    /// Largest radius, or 0 for no grains.
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }

    /// Frees spare capacity of every array (after loading, where arrays grew by
    /// doubling).
    pub fn shrink_to_fit(&mut self) {
        self.id.shrink_to_fit();
        self.grain_type.shrink_to_fit();
        self.radius.shrink_to_fit();
        self.mass.shrink_to_fit();
        self.inverse_inertia.shrink_to_fit();
        self.position.shrink_to_fit();
        self.velocity.shrink_to_fit();
        self.spin.shrink_to_fit();
        self.force.shrink_to_fit();
        self.torque.shrink_to_fit();
    }

    /// What a kick reads of grain `i`: its force, torque, mass and inverse inertia.
    #[inline(always)]
    pub fn load(&self, i: usize) -> crate::integrator::GrainLoad {
        crate::integrator::GrainLoad {
            force: self.force[i],
            torque: self.torque[i],
            mass: self.mass[i],
            inverse_inertia: self.inverse_inertia[i],
        }
    }

    /// Bytes held by the arrays (capacity, not length).
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.id.capacity() * size_of::<u64>()
            + self.grain_type.capacity() * size_of::<u32>()
            + (self.radius.capacity() + self.mass.capacity() + self.inverse_inertia.capacity())
                * size_of::<f64>()
            + (self.position.capacity()
                + self.velocity.capacity()
                + self.spin.capacity()
                + self.force.capacity()
                + self.torque.capacity())
                * size_of::<Vec3>()
    }
}

/// `1 / I` of a solid sphere of mass `m` and radius `r`.
pub fn solid_sphere_inverse_inertia(mass: f64, radius: f64) -> f64 {
    1.0 / (SOLID_SPHERE_INERTIA_FACTOR * mass * radius * radius)
}

/// Checks that `order` is a permutation of `0..n`.
pub fn check_permutation(order: &[usize], n: usize) -> Result<(), CoreError> {
    if order.len() != n {
        return Err(CoreError::InvalidPermutation(format!(
            "length {} for {n} grains",
            order.len()
        )));
    }
    let mut seen = vec![false; n];
    for &k in order {
        if k >= n || seen[k] {
            return Err(CoreError::InvalidPermutation(format!(
                "index {k} out of range or repeated"
            )));
        }
        seen[k] = true;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two() -> Grains {
        Grains::from_grains(&[
            Grain::at_rest(7, 1, 0.5, 1.0, Vec3::new(0.0, 0.0, 0.0)),
            Grain::at_rest(3, 4, 1.106, 4.12, Vec3::new(1.0, 2.0, 3.0)),
        ])
    }

    #[test]
    fn permute_moves_every_array() {
        let mut g = two();
        g.velocity[1] = Vec3::new(1.0, 0.0, 0.0);
        g.permute(&[1, 0]).unwrap();
        assert_eq!(g.id, vec![3, 7]);
        assert_eq!(g.velocity[0], Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(g.grain_type, vec![4, 1]);
        assert!(g.permute(&[0, 0]).is_err());
    }

    #[test]
    fn validate_rejects_bad_values() {
        let mut g = two();
        assert!(g.validate().is_ok());
        g.radius[0] = 0.0;
        assert!(matches!(
            g.validate(),
            Err(CoreError::InvalidGrain {
                field: "radius",
                ..
            })
        ));
        let mut g = two();
        g.id[1] = 7;
        assert!(matches!(
            g.validate(),
            Err(CoreError::DuplicateId { id: 7, .. })
        ));
    }

    #[test]
    fn inertia_is_solid_sphere() {
        let g = two();
        approx::assert_relative_eq!(
            1.0 / g.inverse_inertia[1],
            0.4 * 4.12 * 1.106 * 1.106,
            max_relative = 1e-15
        );
    }
}
