//! A study split over ranks: rank 0 runs the study as one process would (its folder,
//! checks, preparation, resume, outputs, checkpoints, summary), and when the shear or
//! relaxation starts hands the engine's state to every rank; from then on all ranks
//! step one engine split over them ([`dem_core::Simulation::split_over`]), rank 0
//! writing the outputs from the snapshot gathered in a fixed order and the checkpoints
//! gathered whole, which any number of ranks resumes.

use crate::engine::EngineCheckpoint;
use dem_core::decomposition::{ProcessGrid, Transport};
use dem_core::{Domain, PairLaw, WallLaw};
use serde::{Deserialize, Serialize};
use std::sync::Mutex;

/// The ranks a study runs on, with the transport the engine takes at the split.
pub struct RankLink {
    /// The transport of this run's engine (taken once per run).
    transport: Mutex<Option<Box<dyn Transport>>>,
    /// A handle kept for the announcements between a sweep's runs.
    spare: Mutex<Box<dyn Transport>>,
    rank: usize,
    ranks: usize,
    grid: Option<[usize; 3]>,
}

impl std::fmt::Debug for RankLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RankLink")
            .field("rank", &self.rank)
            .field("ranks", &self.ranks)
            .field("grid", &self.grid)
            .finish_non_exhaustive()
    }
}

impl RankLink {
    /// The ranks of `transport`, split on the process grid `grid` (`engine.ranks`)
    /// or on the one chosen for the rank count.
    pub fn new(transport: Box<dyn Transport>, grid: Option<[usize; 3]>) -> Self {
        Self {
            rank: transport.rank(),
            ranks: transport.ranks(),
            spare: Mutex::new(transport.duplicate()),
            transport: Mutex::new(Some(transport)),
            grid,
        }
    }

    /// This rank.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// How many ranks.
    pub fn ranks(&self) -> usize {
        self.ranks
    }

    /// Whether this is rank 0, the one that writes.
    pub fn is_root(&self) -> bool {
        self.rank == 0
    }

    /// The transport of this run (once: its engine keeps it; a sweep's next run gets
    /// another with [`announce`](Self::announce) and [`next_run`](Self::next_run)).
    pub(crate) fn take(&self) -> crate::Result<Box<dyn Transport>> {
        self.transport
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take()
            .ok_or_else(|| {
                crate::StudyError::Failed(
                    "the MPI ranks were already handed to this run's engine".into(),
                )
            })
    }

    /// Rank 0 tells the others whether another run of a sweep follows (`true`) or
    /// the sweep ended (collective: each other rank waits in
    /// [`next_run`](Self::next_run)); a run that follows gets its transport.
    pub(crate) fn announce(&self, another: bool) {
        self.broadcast_flag(&mut vec![u8::from(another)]);
    }

    /// The other side of [`announce`](Self::announce): whether another run follows.
    pub(crate) fn next_run(&self) -> bool {
        let mut flag = Vec::new();
        self.broadcast_flag(&mut flag);
        flag.first() == Some(&1)
    }

    fn broadcast_flag(&self, flag: &mut Vec<u8>) {
        let spare = self.spare.lock().unwrap_or_else(|e| e.into_inner());
        let mut handle = spare.duplicate();
        handle.broadcast_bytes(flag);
        *self.transport.lock().unwrap_or_else(|e| e.into_inner()) = Some(spare.duplicate());
    }

    /// The process grid for `domain`: `engine.ranks` checked against the rank count,
    /// else the automatic one.
    pub(crate) fn grid(&self, domain: &Domain) -> crate::Result<ProcessGrid> {
        let failed = |e: dem_core::CoreError| crate::StudyError::Failed(e.to_string());
        match self.grid {
            Some(counts) => {
                let grid = ProcessGrid::new(counts).map_err(failed)?;
                if grid.ranks() != self.ranks {
                    return Err(crate::StudyError::Failed(format!(
                        "engine.ranks = {counts:?} makes {} bricks, but {} MPI ranks were started: give mpirun -np {} or change engine.ranks",
                        grid.ranks(),
                        self.ranks,
                        grid.ranks()
                    )));
                }
                Ok(grid)
            }
            None => ProcessGrid::automatic(self.ranks, domain).map_err(failed),
        }
    }
}

/// What rank 0 hands every rank when the stages start: the engine's state as a
/// checkpoint, and what the stages were started with.
#[derive(Serialize, Deserialize)]
#[serde(bound = "")]
pub(crate) struct Handshake<P: PairLaw, W: WallLaw> {
    /// The engine's state (postcard bytes of an [`EngineCheckpoint`]).
    pub state: Vec<u8>,
    /// Strain at the end of the shear (a resumed relaxation's).
    pub strain_at_stop: f64,
    /// The gap the stage's scales were set from, for a resumed stage.
    pub wall_gap: Option<f64>,
    /// No shear, only the relaxation.
    pub relax_only: bool,
    #[serde(skip)]
    laws: std::marker::PhantomData<(P, W)>,
}

impl<P: PairLaw, W: WallLaw> Handshake<P, W> {
    /// The handshake of `state` with the stage's parameters.
    pub fn new(
        state: &EngineCheckpoint<P, W>,
        strain_at_stop: f64,
        wall_gap: Option<f64>,
        relax_only: bool,
    ) -> crate::Result<Self> {
        let state = dem_io::checkpoint::encode(state).map_err(|e| {
            crate::StudyError::Failed(format!("cannot encode the state for the ranks: {e}"))
        })?;
        Ok(Self {
            state,
            strain_at_stop,
            wall_gap,
            relax_only,
            laws: std::marker::PhantomData,
        })
    }

    /// The checkpoint it carries.
    pub fn checkpoint(&self) -> crate::Result<EngineCheckpoint<P, W>> {
        dem_io::checkpoint::decode(&self.state).map_err(|e| {
            crate::StudyError::Failed(format!("the state from rank 0 does not decode: {e}"))
        })
    }
}
