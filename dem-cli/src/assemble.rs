//! The concrete types the command line runs the study with: the paper's contact laws
//! with the configured parameters, or the granular model that `material.contact`
//! names; the neighbor structure chosen by `engine.neighbor` (boxed: `dyn` at the
//! edge); and the thread pool.

use anyhow::{Context, Result};
use dem_contact::granular::{ChosenLaw, ChosenWall};
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::NeighborFinder;
use dem_io::config::{Config, NeighborKind};
use dem_neighbor::{BruteForce, CellList, HierarchicalGrid};
use dem_study::{Outcome, PreparationReport, RunOptions};
use std::path::Path;

/// The study of the paper's laws, a neighbor structure picked at run time.
pub type PaperStudy = dem_study::Study<HertzMindlin, HertzWall, Box<dyn NeighborFinder>>;

/// The study of a granular model named in `material.contact`.
pub type GranularStudy = dem_study::Study<ChosenLaw, ChosenWall, Box<dyn NeighborFinder>>;

/// The study the CLI runs: the paper's laws (with their batched kernel) unless the
/// study file chooses a granular model. Each is its own monomorphized engine.
pub enum AnyStudy {
    /// The paper's Hertz–Mindlin law and wall.
    Paper(PaperStudy),
    /// The granular model of `material.contact` (boxed: its parts' parameters make
    /// it the larger).
    Granular(Box<GranularStudy>),
}

impl AnyStudy {
    /// [`dem_study::Study::run`] with the study's laws.
    pub fn run(
        &self,
        text: &str,
        base: &Path,
        dir: &Path,
        options: &RunOptions<'_>,
    ) -> dem_study::Result<Outcome> {
        match self {
            AnyStudy::Paper(s) => s.run(text, base, dir, options),
            AnyStudy::Granular(s) => s.run(text, base, dir, options),
        }
    }

    /// [`dem_study::Study::follow`] with the study's laws: a rank other than 0 of a
    /// split run.
    pub fn follow(&self, text: &str, options: &RunOptions<'_>) -> dem_study::Result<Outcome> {
        match self {
            AnyStudy::Paper(s) => s.follow(text, options),
            AnyStudy::Granular(s) => s.follow(text, options),
        }
    }

    /// [`dem_study::Study::prepare`] with the study's laws.
    pub fn prepare(
        &self,
        config: &Config,
        text: &str,
        dir: &Path,
        options: &RunOptions<'_>,
    ) -> dem_study::Result<Option<PreparationReport>> {
        match self {
            AnyStudy::Paper(s) => s.prepare(config, text, dir, options),
            AnyStudy::Granular(s) => s.prepare(config, text, dir, options),
        }
    }
}

/// The pair law of the configuration: Hertz–Mindlin–Tsuji with `α` from the
/// restitution by dem-contact's rule for the chosen damping mode.
pub fn pair_law(config: &Config) -> Result<HertzMindlin> {
    let m = &config.material;
    let base = HertzMindlin::with_restitution(m.restitution, m.damping_mode)
        .context("material.restitution: cannot derive the Tsuji damping constant")?;
    // alpha(e) (and any engine-side setting) from dem-contact, the rest from [material]
    let law = HertzMindlin {
        normal_stiffness: m.kn,
        tangential_stiffness: m.kt,
        tangential_damping_ratio: m.tangential_damping_ratio,
        friction: m.friction,
        ..base
    };
    law.validate()
        .context("invalid [material] for the pair law")?;
    Ok(law)
}

/// The wall law of the configuration (no tangential damping, as in the paper).
pub fn wall_law(config: &Config) -> Result<HertzWall> {
    let m = &config.material;
    let law = HertzWall {
        normal_stiffness: m.kn,
        tangential_stiffness: m.kt,
        normal_damping: m.wall_normal_damping,
        tangential_damping: 0.0,
        friction: m.wall_friction,
    };
    law.validate()
        .context("invalid [material] for the wall law")?;
    Ok(law)
}

/// The neighbor structure named by `engine.neighbor`.
pub fn finder(kind: NeighborKind) -> Box<dyn NeighborFinder> {
    match kind {
        NeighborKind::Hierarchical => Box::new(HierarchicalGrid::new()),
        NeighborKind::Cells => Box::new(CellList::new()),
        NeighborKind::Brute => Box::new(BruteForce::new()),
    }
}

/// The study of `config`: its laws and its neighbor structure.
pub fn study(config: &Config) -> Result<AnyStudy> {
    let kind = config.engine.neighbor;
    Ok(match &config.material.contact {
        None => AnyStudy::Paper(dem_study::Study::new(
            pair_law(config)?,
            wall_law(config)?,
            move || finder(kind),
        )),
        Some(model) => AnyStudy::Granular(Box::new(dem_study::Study::new(
            model
                .law()
                .context("invalid material.contact for the pair law")?,
            model
                .wall()
                .context("invalid material.contact for the wall law")?,
            move || finder(kind),
        ))),
    })
}

/// Sets up the global rayon pool: `threads` workers (0: one per core), the calling
/// thread being one of them, so that the engine's parallel loops start on a worker
/// instead of handing each one over to the pool and waiting (a wake-up and sleep per
/// loop).
/// Returns the number of threads in use.
pub fn thread_pool(threads: u32) -> Result<usize> {
    let mut builder = rayon::ThreadPoolBuilder::new().use_current_thread();
    if threads > 0 {
        builder = builder.num_threads(threads as usize);
    }
    // A second call in one process (a sweep) keeps the first pool.
    let _ = builder.build_global();
    Ok(rayon::current_num_threads())
}

/// Sets up the pool for `threads` (the command line's), else `engine.threads`.
pub fn start_threads(threads: Option<u32>, config: &Config) -> Result<usize> {
    thread_pool(threads.unwrap_or(config.engine.threads))
}
