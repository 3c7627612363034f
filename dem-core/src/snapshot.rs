//! A state snapshot for analysis: the grains, the box, and the contacts with their
//! branch vectors and forces. Analysis reads this and never reaches into the engine.

use crate::domain::{Domain, WallSide};
use crate::grains::Grains;
use crate::vector::Vec3;
use serde::{Deserialize, Serialize};

/// One touching pair at the sampled step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairContact {
    /// Index of grain `i`.
    pub i: u32,
    /// Index of grain `j`.
    pub j: u32,
    /// Branch vector `r_ij = r_i − r_j` (minimum image).
    pub branch: Vec3,
    /// Overlap `δ`.
    pub overlap: f64,
    /// Normal force on `i`.
    pub normal_force: Vec3,
    /// Tangential force on `i`.
    pub tangential_force: Vec3,
}

impl PairContact {
    /// Total force on `i` from `j`, `F_ij`.
    pub fn force(&self) -> Vec3 {
        self.normal_force + self.tangential_force
    }
}

/// One grain touching a wall at the sampled step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallContact {
    /// Index of the grain.
    pub grain: u32,
    /// Which wall.
    pub side: WallSide,
    /// Branch vector `r_iw = (z_i − z_w) ẑ`.
    pub branch: Vec3,
    /// Overlap `δ_w`.
    pub overlap: f64,
    /// Normal force on the grain.
    pub normal_force: Vec3,
    /// Tangential force on the grain.
    pub tangential_force: Vec3,
}

impl WallContact {
    /// Total force on the grain from the wall.
    pub fn force(&self) -> Vec3 {
        self.normal_force + self.tangential_force
    }
}

/// Every contact at one step.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactList {
    /// Touching pairs, each once.
    pub pairs: Vec<PairContact>,
    /// Grain–wall contacts.
    pub walls: Vec<WallContact>,
}

/// A borrowed view of one sampled state.
#[derive(Debug, Clone, Copy)]
pub struct Snapshot<'a> {
    /// Step number.
    pub step: u64,
    /// Simulated time.
    pub time: f64,
    /// The grains (positions wrapped into the box).
    pub grains: &'a Grains,
    /// The box and its walls.
    pub domain: &'a Domain,
    /// The contacts (empty when the source carried none, as a plain dump).
    pub contacts: &'a ContactList,
}

impl Snapshot<'_> {
    /// An FNV-1a hash of every contact in list order: the ids of its grains (pairs)
    /// or its grain and wall (walls), its overlap and both parts of its force, as bits.
    /// Two snapshots in the same canonical order (as
    /// [`Simulation::with_gathered_snapshot`](crate::Simulation::with_gathered_snapshot)
    /// gives) have the same hash only when every contact is bitwise the same.
    pub fn contact_checksum(&self) -> u64 {
        let mut hash = 0xcbf2_9ce4_8422_2325_u64;
        let mut mix = |bits: u64| hash = (hash ^ bits).wrapping_mul(0x0000_0100_0000_01b3);
        let ids = &self.grains.id;
        for c in &self.contacts.pairs {
            mix(ids[c.i as usize]);
            mix(ids[c.j as usize]);
            mix(c.overlap.to_bits());
            for x in c.normal_force.iter().chain(c.tangential_force.iter()) {
                mix(x.to_bits());
            }
        }
        for c in &self.contacts.walls {
            mix(ids[c.grain as usize]);
            mix(u64::from(c.side == WallSide::Top));
            mix(c.overlap.to_bits());
            for x in c.normal_force.iter().chain(c.tangential_force.iter()) {
                mix(x.to_bits());
            }
        }
        hash
    }
}

impl<'a> Snapshot<'a> {
    /// A snapshot of the given parts.
    pub fn new(
        step: u64,
        time: f64,
        grains: &'a Grains,
        domain: &'a Domain,
        contacts: &'a ContactList,
    ) -> Self {
        Self {
            step,
            time,
            grains,
            domain,
            contacts,
        }
    }
}
