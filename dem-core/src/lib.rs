//! # dem-core
//!
//! The vocabulary and the stepping engine of the `dem` workspace for Discrete Element
//! Method simulations of granular matter:
//!
//! - [`Grains`]: every per-grain quantity as a structure of arrays;
//! - [`Domain`]: the box, periodic or bounded per axis, with flat walls normal to z;
//! - the traits a contact law implements ([`PairLaw`], [`WallLaw`]) and a neighbor
//!   structure implements ([`NeighborFinder`]);
//! - [`Simulation`]: velocity Verlet with rotation in LAMMPS's order, global damping,
//!   contact histories carried by stable ids, a parallel force pass that gives bitwise
//!   the same result for any number of threads;
//! - [`Integrator`] and [`StepHook`]: the integrator seam ([`VelocityVerlet`] by
//!   default, its kernels called inside the engine's fused passes) and actions between
//!   steps (thermostats, minimizers: FIRE in [`prepare()`] is one);
//! - [`Snapshot`]: what analysis reads (grains, box, contacts with branch vectors and
//!   forces);
//! - [`Powder`]: the paper's Table I and the count rule;
//! - [`team::Team`]: the threads of a step's parallel phases (as many as the rayon pool
//!   the simulation is stepped in), which wait for the next phase actively for a short
//!   while instead of sleeping.
//!
//! Concrete contact laws live in `dem-contact`, neighbor structures in `dem-neighbor`.
//!
//! ```
//! use dem_core::{
//!     Domain, EngineSettings, Grain, Grains, NeighborError, NeighborFinder, PairForce,
//!     PairGeometry, PairLaw, PairList, Simulation, StepInfo, Vec3, WallForce,
//!     WallGeometry, WallLaw,
//! };
//!
//! /// A linear repulsive spring, to show the shape of a law.
//! struct Spring { stiffness: f64 }
//! impl PairLaw for Spring {
//!     type History = ();
//!     fn force(&self, g: &PairGeometry, _: &mut (), _: &StepInfo) -> PairForce {
//!         PairForce { normal: g.normal * (self.stiffness * g.overlap), ..PairForce::ZERO }
//!     }
//! }
//! struct NoWall;
//! impl WallLaw for NoWall {
//!     type History = ();
//!     fn force(&self, _: &WallGeometry, _: &mut (), _: &StepInfo) -> WallForce { WallForce::ZERO }
//! }
//! /// Every pair is a candidate (fine for two grains).
//! struct AllPairs;
//! impl NeighborFinder for AllPairs {
//!     fn rebuild(&mut self, x: &[Vec3], _: &[f64], _: &Domain, _: f64, pairs: &mut PairList)
//!         -> Result<(), NeighborError> {
//!         pairs.clear();
//!         for i in 0..x.len() as u32 { for j in i + 1..x.len() as u32 { pairs.pairs.push([i, j]); } }
//!         Ok(())
//!     }
//!     fn name(&self) -> &'static str { "all pairs" }
//! }
//!
//! let mut a = Grain::at_rest(1, 1, 0.5, 1.0, Vec3::new(0.0, 0.0, 0.0));
//! a.velocity = Vec3::new(1.0, 0.0, 0.0);
//! let b = Grain::at_rest(2, 1, 0.5, 1.0, Vec3::new(1.05, 0.0, 0.0));
//! let domain = Domain::open(Vec3::new(-10.0, -10.0, -10.0), Vec3::new(10.0, 10.0, 10.0));
//! let settings = EngineSettings { time_step: 1e-3, global_damping: 0.0, ..Default::default() };
//! let mut sim = Simulation::new(Grains::from_grains(&[a, b]), domain, Spring { stiffness: 1e4 },
//!                               NoWall, AllPairs, settings).unwrap();
//! let p0 = sim.grains().linear_momentum();
//! sim.run(200).unwrap();
//! // the collision reversed the velocities and kept the momentum
//! assert!(sim.grains().velocity[0].x < 0.0);
//! assert!((sim.grains().linear_momentum() - p0).norm() < 1e-12);
//! ```

#![warn(clippy::unwrap_used)]

pub mod decomposition;
pub mod domain;
pub mod error;
pub mod grains;
pub mod history;
pub mod integrator;
pub mod law;
pub mod neighbor;
pub mod powder;
pub mod prepare;
pub mod setup;
pub mod sim;
pub mod snapshot;
pub mod team;
pub mod vector;

pub use domain::{Domain, MinimumImage, Wall, WallExtent, WallSide};
pub use error::{BlowUpCause, CoreError, NeighborError};
pub use grains::{Grain, Grains};
pub use history::PairHistoryStore;
pub use integrator::{
    GrainLoad, Integrator, NoHook, StepContext, StepHook, StepSize, VelocityVerlet,
};
pub use law::{
    ContactHistory, DampingForces, PAIR_LANES, PairBatch, PairBatchForces, PairForce, PairGeometry,
    PairLaw, StepInfo, StoredEnergy, WallForce, WallGeometry, WallLaw,
};
pub use neighbor::{NeighborFinder, PairList, SpatialOrder};
pub use powder::{GrainType, Powder};
pub use prepare::{
    FireSettings, FireState, PreparationCallback, PreparationControl, PreparationEnd,
    PreparationOutcome, PreparationProgress, PreparationSettings, PreparationStage,
    PreparationState, RelaxationMethod, prepare, prepare_from,
};
pub use setup::{MixedPlacement, Placement, SetupError, Slab, SlabPlacement};
pub use sim::{
    Dissipation, EnergyBook, EnergyLevels, EnergyTally, EngineCounters, EngineSettings, ExactSum,
    PhaseTimes, PressureControl, ReorderSchedule, Simulation, Summation, Traffic, VelocityTable,
    WallDrive, WorkTerms, force_block_size,
};
pub use snapshot::{ContactList, PairContact, Snapshot, WallContact};
pub use vector::Vec3;
