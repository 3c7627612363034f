//! The [`Transport`] of MPI (feature `mpi`, through the `mpi` crate, rsmpi): every
//! collective of a split run is one MPI collective on the world communicator.
//!
//! ```no_run
//! use dem_core::decomposition::mpi::MpiTransport;
//! use dem_core::decomposition::Transport;
//! // initialized once per process; the universe finalizes MPI when dropped
//! let (universe, transport) = MpiTransport::initialize().expect("MPI starts");
//! println!("rank {} of {}", transport.rank(), transport.ranks());
//! drop(universe);
//! ```

// The one unsafe line of this module: a communicator handle is a plain pointer, which
// Rust does not let cross threads; MPI is initialized here with
// `Threading::Serialized`, under which any thread may call it, one at a time, and the
// engine makes its calls from one thread at a time (between the team's phases).
#![allow(unsafe_code)]

use super::Transport;
use mpi::Count;
use mpi::collective::SystemOperation;
use mpi::datatype::{Equivalence, Partition, PartitionMut};
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

/// MPI's world communicator as a [`Transport`].
pub struct MpiTransport {
    world: SimpleCommunicator,
    rank: usize,
    ranks: usize,
}

// SAFETY: see the module's note: MPI is initialized for calls from any thread, one at
// a time, and a transport is used by one thread at a time (it is not `Sync`).
unsafe impl Send for MpiTransport {}

impl std::fmt::Debug for MpiTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "MpiTransport {{ rank: {}, ranks: {} }}",
            self.rank, self.ranks
        )
    }
}

impl MpiTransport {
    /// Initializes MPI (once per process) for calls from any thread one at a time, and
    /// returns the universe (keep it: dropping it finalizes MPI) with the world's
    /// transport. `None` when MPI was initialized already or cannot give that
    /// threading level.
    pub fn initialize() -> Option<(Universe, Self)> {
        let (universe, level) = mpi::initialize_with_threading(mpi::Threading::Serialized)?;
        if level < mpi::Threading::Serialized {
            return None;
        }
        let world = universe.world();
        let transport = Self::new(world);
        Some((universe, transport))
    }

    /// The transport of a communicator.
    pub fn new(world: SimpleCommunicator) -> Self {
        let rank = world.rank() as usize;
        let ranks = world.size() as usize;
        Self { world, rank, ranks }
    }

    /// One `MPI_Alltoallv`: `outgoing[r]` to rank `r`, `incoming_counts[r]` values
    /// from rank `r`, received end to end in rank order.
    fn all_to_all<T: Equivalence + Copy + Default>(
        &self,
        outgoing: &[Vec<T>],
        counts: &[Count],
        incoming_counts: &[Count],
    ) -> Vec<T> {
        // (never empty: two empty buffers share Rust's dangling address, which MPI
        // takes for a send buffer aliasing the receive buffer)
        let mut flat: Vec<T> = outgoing.concat();
        flat.push(T::default());
        let displs = Self::displacements(counts);
        let incoming_displs = Self::displacements(incoming_counts);
        let total: usize = incoming_counts.iter().map(|&c| c as usize).sum();
        let mut received = vec![T::default(); total + 1];
        {
            let send = Partition::new(&flat[..], counts, &displs[..]);
            let mut receive =
                PartitionMut::new(&mut received[..], incoming_counts, &incoming_displs[..]);
            self.world.all_to_all_varcount_into(&send, &mut receive);
        }
        received.truncate(total);
        received
    }

    /// Displacements of consecutive blocks of `counts`.
    fn displacements(counts: &[Count]) -> Vec<Count> {
        counts
            .iter()
            .scan(0, |at, &c| {
                let d = *at;
                *at += c;
                Some(d)
            })
            .collect()
    }
}

/// A length as MPI's count (messages over 2 GiB are not sent: the engine's are far
/// below).
fn count(len: usize) -> Count {
    Count::try_from(len).expect("an MPI message under 2^31 elements")
}

impl Transport for MpiTransport {
    fn rank(&self) -> usize {
        self.rank
    }

    fn ranks(&self) -> usize {
        self.ranks
    }

    fn max_all(&mut self, values: &mut [f64]) {
        let mine = values.to_vec();
        self.world
            .all_reduce_into(&mine[..], values, SystemOperation::max());
    }

    fn sum_all(&mut self, values: &mut [u64]) {
        let mine = values.to_vec();
        self.world
            .all_reduce_into(&mine[..], values, SystemOperation::sum());
    }

    fn exchange_bytes(&mut self, outgoing: &[Vec<u8>]) -> Vec<Vec<u8>> {
        let counts: Vec<Count> = outgoing.iter().map(|o| count(o.len())).collect();
        let mut incoming_counts = vec![0 as Count; self.ranks];
        self.world
            .all_to_all_into(&counts[..], &mut incoming_counts[..]);
        let received = self.all_to_all(outgoing, &counts, &incoming_counts);
        Self::displacements(&incoming_counts)
            .iter()
            .zip(&incoming_counts)
            .map(|(&d, &c)| received[d as usize..(d + c) as usize].to_vec())
            .collect()
    }

    fn exchange_values(&mut self, outgoing: &[Vec<f64>], incoming: &mut [Vec<f64>]) {
        let counts: Vec<Count> = outgoing.iter().map(|o| count(o.len())).collect();
        let incoming_counts: Vec<Count> = incoming.iter().map(|i| count(i.len())).collect();
        let received = self.all_to_all(outgoing, &counts, &incoming_counts);
        let mut at = 0;
        for i in incoming.iter_mut() {
            let n = i.len();
            i.copy_from_slice(&received[at..at + n]);
            at += n;
        }
    }

    fn gather_bytes(&mut self, mine: &[u8]) -> Vec<Vec<u8>> {
        let root = self.world.process_at_rank(0);
        let n = count(mine.len());
        if self.rank == 0 {
            let mut counts = vec![0 as Count; self.ranks];
            root.gather_into_root(&n, &mut counts[..]);
            let displs = Self::displacements(&counts);
            let total: usize = counts.iter().map(|&c| c as usize).sum();
            let mut all = vec![0u8; total + 1];
            {
                let mut receive = PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
                root.gather_varcount_into_root(mine, &mut receive);
            }
            displs
                .iter()
                .zip(&counts)
                .map(|(&d, &c)| all[d as usize..(d + c) as usize].to_vec())
                .collect()
        } else {
            root.gather_into(&n);
            root.gather_varcount_into(mine);
            Vec::new()
        }
    }

    fn broadcast_bytes(&mut self, bytes: &mut Vec<u8>) {
        let root = self.world.process_at_rank(0);
        let mut n = bytes.len() as u64;
        root.broadcast_into(&mut n);
        bytes.resize(n as usize, 0);
        // (every rank knows the length now: an empty message needs no second call,
        // whose buffer would be Rust's dangling address, refused by MPI)
        if n > 0 {
            root.broadcast_into(&mut bytes[..]);
        }
    }

    fn abort(&self, code: i32) -> ! {
        self.world.abort(code)
    }

    fn duplicate(&self) -> Box<dyn Transport> {
        // (the world communicator again: engines of one process use it one after
        // another, never at once)
        Box::new(Self::new(SimpleCommunicator::world()))
    }
}
