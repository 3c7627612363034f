//! MPI ranks of the command line (feature `mpi`): under `mpirun` every rank runs the
//! same command, rank 0 prints and writes, the others compute.
//!
//! Without the feature, or when the process was not started by an MPI launcher, there
//! is one rank and nothing here does anything.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Whether this process is rank 0 (or not split at all): the one that prints.
static ROOT: AtomicBool = AtomicBool::new(true);

/// How many MPI ranks run the command (1 without MPI).
static RANKS: AtomicUsize = AtomicUsize::new(1);

/// Whether MPI started (the command runs on MPI ranks, one or more).
pub fn started() -> bool {
    STARTED.load(Ordering::Relaxed)
}

/// Whether MPI started.
static STARTED: AtomicBool = AtomicBool::new(false);

/// How many MPI ranks run the command (1 without MPI).
pub fn count() -> usize {
    RANKS.load(Ordering::Relaxed)
}

/// Whether this process prints (rank 0, or the only process).
pub fn is_root() -> bool {
    ROOT.load(Ordering::Relaxed)
}

/// Whether an MPI launcher started this process (`mpirun`, `srun`, `mpiexec`: they
/// set these variables in each rank's environment).
pub fn launched_by_mpi() -> bool {
    [
        "OMPI_COMM_WORLD_SIZE",
        "PMI_SIZE",
        "PMIX_RANK",
        "MPI_LOCALNRANKS",
    ]
    .iter()
    .any(|v| std::env::var_os(v).is_some())
}

#[cfg(feature = "mpi")]
mod with_mpi {
    use dem_core::decomposition::Transport;
    use dem_core::decomposition::mpi::MpiTransport;
    use std::sync::Mutex;

    /// The world's transport, until a command takes it.
    static TRANSPORT: Mutex<Option<MpiTransport>> = Mutex::new(None);

    /// MPI while the command runs (finalized when dropped, at the end of `main`).
    pub struct Mpi {
        _universe: mpi::environment::Universe,
    }

    /// Starts MPI when an MPI launcher started the process.
    pub fn start() -> anyhow::Result<Option<Mpi>> {
        if !super::launched_by_mpi() {
            return Ok(None);
        }
        let Some((universe, transport)) = MpiTransport::initialize() else {
            anyhow::bail!(
                "MPI could not start with calls from any thread one at a time (MPI_THREAD_SERIALIZED), which dem needs"
            );
        };
        super::ROOT.store(transport.rank() == 0, std::sync::atomic::Ordering::Relaxed);
        super::RANKS.store(transport.ranks(), std::sync::atomic::Ordering::Relaxed);
        super::STARTED.store(true, std::sync::atomic::Ordering::Relaxed);
        *TRANSPORT.lock().unwrap_or_else(|e| e.into_inner()) = Some(transport);
        Ok(Some(Mpi {
            _universe: universe,
        }))
    }

    /// Ends every rank at once with `code` (`MPI_Abort` on the world).
    pub fn abort(code: i32) -> ! {
        use mpi::traits::Communicator;
        mpi::topology::SimpleCommunicator::world().abort(code)
    }

    /// The world's transport (once), when MPI started.
    pub fn take() -> Option<Box<dyn Transport>> {
        TRANSPORT
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take()
            .map(|t| Box::new(t) as Box<dyn Transport>)
    }
}

#[cfg(feature = "mpi")]
pub use with_mpi::{abort, start, take};

/// The ranks of a split study (once per process: the engine takes the transport), with
/// the process grid `engine.ranks` when set; `None` without MPI.
pub fn link(grid: Option<[usize; 3]>) -> Option<&'static dem_study::RankLink> {
    static LINK: std::sync::OnceLock<Option<dem_study::RankLink>> = std::sync::OnceLock::new();
    LINK.get_or_init(|| take().map(|t| dem_study::RankLink::new(t, grid)))
        .as_ref()
}

/// MPI while the command runs (none in a build without the `mpi` feature).
#[cfg(not(feature = "mpi"))]
pub struct Mpi;

/// Starts MPI when an MPI launcher started the process: in a build without the `mpi`
/// feature, a clear error instead of as many unsplit runs as ranks.
#[cfg(not(feature = "mpi"))]
pub fn start() -> anyhow::Result<Option<Mpi>> {
    if launched_by_mpi() && mpi_size_above_one() {
        anyhow::bail!(
            "started by an MPI launcher with several ranks, but this dem was built without MPI: build it with `cargo build --release -p dem-cli --features mpi` (needs libopenmpi-dev and libclang-dev)"
        );
    }
    Ok(None)
}

/// Whether the launcher's environment names more than one rank.
#[cfg(not(feature = "mpi"))]
fn mpi_size_above_one() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .filter_map(|v| std::env::var(v).ok())
        .any(|s| s.trim().parse::<usize>().is_ok_and(|n| n > 1))
}

/// Ends the process with `code` (without MPI there is no other rank to end).
#[cfg(not(feature = "mpi"))]
pub fn abort(code: i32) -> ! {
    std::process::exit(code)
}

/// The world's transport (never, without the `mpi` feature).
#[cfg(not(feature = "mpi"))]
pub fn take() -> Option<Box<dyn dem_core::decomposition::Transport>> {
    None
}

/// `println!` on rank 0 only (every rank of a split run runs the same command).
macro_rules! say {
    ($($arg:tt)*) => {
        if $crate::ranks::is_root() {
            println!($($arg)*);
        }
    };
}
pub(crate) use say;
