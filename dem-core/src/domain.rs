//! The box: per-axis periodic or bounded, with flat walls normal to z.

use crate::error::CoreError;
use crate::vector::{Vec3, ZERO};
use serde::{Deserialize, Serialize};

/// Axis names, for messages.
pub const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// Which face of the box a wall sits on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum WallSide {
    /// The wall at the lower z bound; its normal into the box is `+ẑ`.
    Bottom,
    /// The wall at the upper z bound; its normal into the box is `−ẑ`.
    Top,
}

/// How far a flat wall extends beyond its plane: what a grain whose centre has passed
/// the plane touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallExtent {
    /// A plane that repels from both of its sides, `δ_w = R − |z − z_w|` (SPEC, as
    /// LAMMPS's `fix wall/gran`): a centre pushed past the plane is pushed on outward,
    /// so the grain is lost and the engine stops with a blow-up report.
    #[default]
    Plane,
    /// A solid half-space behind the plane, `δ_w = R − s` with `s = n̂·(r − r_w)` the
    /// signed distance of the centre (as MercuryDPM's infinite walls): a grain pressed
    /// past the plane overlaps the wall by more than its radius and is pushed back into
    /// the box. A grain wholly inside the wall (`s < −R`) stops the run.
    HalfSpace,
}

impl WallExtent {
    /// The distance of a centre from the wall, as the overlap `δ_w = R − distance`
    /// takes it, from its signed distance `s` (positive on the box's side).
    #[inline(always)]
    pub fn distance(self, signed: f64) -> f64 {
        match self {
            WallExtent::Plane => signed.abs(),
            WallExtent::HalfSpace => signed,
        }
    }

    /// Whether a grain of radius `radius` at signed distance `signed` has left the box
    /// for good through the wall.
    #[inline(always)]
    pub fn is_through(self, signed: f64, radius: f64) -> bool {
        match self {
            WallExtent::Plane => signed < 0.0,
            WallExtent::HalfSpace => signed < -radius,
        }
    }
}

/// A flat wall normal to z, moving in its own plane (SPEC: the top wall moves with
/// `v_w = v_aff x̂`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Which face.
    pub side: WallSide,
    /// Height `z_w` of the wall plane.
    pub z: f64,
    /// Wall velocity `v_w` (its z component is non-zero only while a
    /// [`WallDrive`](crate::WallDrive) moves the wall along its normal).
    pub velocity: Vec3,
}

impl Wall {
    /// A wall at rest.
    pub fn at_rest(side: WallSide, z: f64) -> Self {
        Self {
            side,
            z,
            velocity: ZERO,
        }
    }

    /// Unit normal pointing into the box: `+ẑ` at the bottom, `−ẑ` at the top.
    pub fn normal(&self) -> Vec3 {
        match self.side {
            WallSide::Bottom => Vec3::new(0.0, 0.0, 1.0),
            WallSide::Top => Vec3::new(0.0, 0.0, -1.0),
        }
    }

    /// Signed distance of a point at height `z` from the wall, positive inside the box.
    pub fn signed_distance(&self, z: f64) -> f64 {
        match self.side {
            WallSide::Bottom => z - self.z,
            WallSide::Top => self.z - z,
        }
    }
}

/// The minimum-image rule of a [`Domain`] ([`Domain::minimum_image_rule`]): per axis,
/// the box length and half of it (an axis that is not periodic has half-length
/// infinity, so nothing is ever shifted along it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinimumImage {
    length: [f64; 3],
    half: [f64; 3],
}

impl MinimumImage {
    /// Minimum-image form of a separation `d` less than one box length from it along
    /// each periodic axis (as [`Domain::minimum_image`], with selects instead of
    /// branches).
    #[inline(always)]
    pub fn apply(&self, mut d: Vec3) -> Vec3 {
        for k in 0..3 {
            let (l, half, x) = (self.length[k], self.half[k], d[k]);
            let shifted = if x > half { x - l } else { x + l };
            d[k] = if x > half || x < -half { shifted } else { x };
        }
        d
    }
}

/// The simulation box `[lo, hi)`, periodic or bounded per axis, with walls normal to z.
///
/// Pair vectors use the minimum image along periodic axes ([`Domain::minimum_image`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Domain {
    /// Lower corner.
    pub lo: Vec3,
    /// Upper corner.
    pub hi: Vec3,
    /// Whether each axis is periodic.
    pub periodic: [bool; 3],
    /// Walls (at most one per side of z).
    pub walls: Vec<Wall>,
}

impl Domain {
    /// An open box: nothing periodic, no walls (grains may leave it; used for tests and
    /// free collisions).
    pub fn open(lo: Vec3, hi: Vec3) -> Self {
        Self {
            lo,
            hi,
            periodic: [false; 3],
            walls: Vec::new(),
        }
    }

    /// A box periodic along every axis, no walls.
    pub fn fully_periodic(lo: Vec3, hi: Vec3) -> Self {
        Self {
            lo,
            hi,
            periodic: [true; 3],
            walls: Vec::new(),
        }
    }

    /// The paper's shear cell `[0,lx)×[0,ly)×[0,lz]`: periodic in x and y, a static wall
    /// at z = 0 and a wall at z = lz moving with `top_velocity`.
    pub fn shear_cell(lx: f64, ly: f64, lz: f64, top_velocity: Vec3) -> Self {
        Self {
            lo: ZERO,
            hi: Vec3::new(lx, ly, lz),
            periodic: [true, true, false],
            walls: vec![
                Wall::at_rest(WallSide::Bottom, 0.0),
                Wall {
                    side: WallSide::Top,
                    z: lz,
                    velocity: top_velocity,
                },
            ],
        }
    }

    /// Edge lengths `hi − lo`.
    pub fn lengths(&self) -> Vec3 {
        self.hi - self.lo
    }

    /// Volume of the box.
    pub fn volume(&self) -> f64 {
        let l = self.lengths();
        l.x * l.y * l.z
    }

    /// The wall on `side`, if any.
    pub fn wall(&self, side: WallSide) -> Option<&Wall> {
        self.walls.iter().find(|w| w.side == side)
    }

    /// Minimum-image form of a separation vector `d = r_i − r_j` of two wrapped
    /// positions: along each periodic axis, `d` is brought into `[−L/2, L/2]`.
    #[inline]
    pub fn minimum_image(&self, mut d: Vec3) -> Vec3 {
        for k in 0..3 {
            if self.periodic[k] {
                let l = self.hi[k] - self.lo[k];
                let half = 0.5 * l;
                if d[k] > half {
                    d[k] -= l;
                } else if d[k] < -half {
                    d[k] += l;
                }
            }
        }
        d
    }

    /// The minimum-image rule of this box as a small value for a hot loop: the same
    /// result as [`minimum_image`](Self::minimum_image), bit for bit, without reading
    /// the box again for every pair.
    pub fn minimum_image_rule(&self) -> MinimumImage {
        let mut rule = MinimumImage {
            length: [0.0; 3],
            half: [f64::INFINITY; 3],
        };
        for k in 0..3 {
            if self.periodic[k] {
                let l = self.hi[k] - self.lo[k];
                rule.length[k] = l;
                rule.half[k] = 0.5 * l;
            }
        }
        rule
    }

    /// Minimum-image form of any separation vector, however many box lengths apart.
    pub fn minimum_image_any(&self, mut d: Vec3) -> Vec3 {
        for k in 0..3 {
            if self.periodic[k] {
                let l = self.hi[k] - self.lo[k];
                d[k] -= l * (d[k] / l).round();
            }
        }
        d
    }

    /// Wraps a position into `[lo, hi)` along the periodic axes.
    #[inline]
    pub fn wrap(&self, p: &mut Vec3) {
        for k in 0..3 {
            if self.periodic[k] {
                let (lo, hi) = (self.lo[k], self.hi[k]);
                if p[k] < lo || p[k] >= hi {
                    let l = hi - lo;
                    p[k] -= l * ((p[k] - lo) / l).floor();
                    if p[k] >= hi || p[k] < lo {
                        p[k] = lo;
                    }
                }
            }
        }
    }

    /// Checks the box: finite, `hi > lo`, walls only along a bounded z, at most one
    /// wall per side, walls moving only in their plane.
    pub fn validate(&self) -> Result<(), CoreError> {
        for (k, axis) in AXIS_NAMES.iter().enumerate() {
            let (lo, hi) = (self.lo[k], self.hi[k]);
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(CoreError::InvalidDomain(format!(
                    "axis {axis}: bounds [{lo}, {hi}] must be finite with hi > lo"
                )));
            }
        }
        if !self.walls.is_empty() && self.periodic[2] {
            return Err(CoreError::InvalidDomain(
                "walls need a bounded z axis, but z is periodic".into(),
            ));
        }
        for side in [WallSide::Bottom, WallSide::Top] {
            if self.walls.iter().filter(|w| w.side == side).count() > 1 {
                return Err(CoreError::InvalidDomain(format!(
                    "more than one {side:?} wall; at most one per side"
                )));
            }
        }
        for w in &self.walls {
            if !w.z.is_finite() || w.velocity.iter().any(|c| !c.is_finite()) {
                return Err(CoreError::InvalidDomain(format!(
                    "{:?} wall has a non-finite height or velocity",
                    w.side
                )));
            }
        }
        Ok(())
    }

    /// Checks that every centre lies between the walls (when there are walls; an open
    /// box lets grains leave, and periodic axes are wrapped by the engine).
    pub fn check_inside(&self, ids: &[u64], positions: &[Vec3]) -> Result<(), CoreError> {
        if self.walls.is_empty() {
            return Ok(());
        }
        let (lo, hi) = (self.lo.z, self.hi.z);
        for (index, p) in positions.iter().enumerate() {
            if !(p.z >= lo && p.z <= hi) {
                return Err(CoreError::OutsideDomain {
                    index,
                    id: ids.get(index).copied().unwrap_or(index as u64),
                    axis: "z",
                    value: p.z,
                    lo,
                    hi,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_and_wrap() {
        let d = Domain::shear_cell(10.0, 10.0, 10.0, ZERO);
        let m = d.minimum_image(Vec3::new(9.0, -6.0, 9.0));
        assert_eq!(m, Vec3::new(-1.0, 4.0, 9.0));
        let mut p = Vec3::new(-0.5, 10.25, 3.0);
        d.wrap(&mut p);
        assert_eq!(p, Vec3::new(9.5, 0.25, 3.0));
        let mut tiny = Vec3::new(-1e-17, 0.0, 0.0);
        d.wrap(&mut tiny);
        assert!(tiny.x >= 0.0 && tiny.x < 10.0);
        assert_eq!(
            d.minimum_image_any(Vec3::new(25.0, 0.0, 0.0)),
            Vec3::new(-5.0, 0.0, 0.0)
        );
    }

    #[test]
    fn minimum_image_rule_is_minimum_image() {
        let boxes = [
            Domain::shear_cell(10.0, 7.5, 8.0, ZERO),
            Domain::fully_periodic(Vec3::new(-1.0, 0.5, 2.0), Vec3::new(3.0, 9.0, 4.5)),
            Domain::open(Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 1.0)),
        ];
        for domain in &boxes {
            let rule = domain.minimum_image_rule();
            for k in 0..2000 {
                let t = k as f64;
                // separations within one box length, the half-lengths themselves, NaN
                let d = Vec3::new(
                    9.9 * (t * 0.37).sin(),
                    7.4 * (t * 0.71).cos(),
                    8.0 * (t * 0.13).sin(),
                );
                assert_eq!(rule.apply(d), domain.minimum_image(d));
            }
            let half = (domain.hi - domain.lo) * 0.5;
            for d in [half, -half, Vec3::new(f64::NAN, 0.0, f64::INFINITY)] {
                let (a, b) = (rule.apply(d), domain.minimum_image(d));
                for k in 0..3 {
                    assert!(a[k] == b[k] || (a[k].is_nan() && b[k].is_nan()), "{d:?}");
                }
            }
        }
    }

    #[test]
    fn walls_normals_point_inside() {
        let d = Domain::shear_cell(10.0, 10.0, 8.0, Vec3::new(1.0, 0.0, 0.0));
        let bottom = d.wall(WallSide::Bottom).unwrap();
        let top = d.wall(WallSide::Top).unwrap();
        assert_eq!(bottom.normal().z, 1.0);
        assert_eq!(top.normal().z, -1.0);
        assert_eq!(top.signed_distance(7.0), 1.0);
        assert!(d.validate().is_ok());
        let mut bad = d.clone();
        bad.periodic[2] = true;
        assert!(bad.validate().is_err());
    }
}
