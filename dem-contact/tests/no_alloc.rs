//! The step loop allocates nothing: between neighbor rebuilds a step (pair pass,
//! inner-list notes, walls, gather, kick and drift, on a team of two threads) makes no
//! heap allocation at all, and a rebuild only a bounded number (the neighbor finder's
//! arrays, released after each rebuild, and lists that grew past their capacity or
//! gave back spare room).
//!
//! The test counts every allocation and reallocation of the process (a counting global
//! allocator wrapping the system one), so it runs in its own test binary, one test only
//! (a second test running beside it would be counted too).

mod common;

use common::{SplitMix, on_threads, slabs_six_types};
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{EngineSettings, Simulation, Vec3, WallSide};
use dem_neighbor::{HierarchicalGrid, MortonOrder};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

/// The system allocator, counting the allocations and reallocations made through it.
struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator, which upholds
// `GlobalAlloc`'s contract; the counter has no effect on the memory handed out.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded with the caller's layout (non-zero size by contract)
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as `alloc`
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: `ptr` was allocated by this allocator (hence by `System`) with `layout`
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by this allocator (hence by `System`) with `layout`
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.load(Ordering::Relaxed)
}

#[test]
fn steps_between_rebuilds_allocate_nothing() {
    // about 4600 grains of the paper's types 1–6 (two team members: the engine gives a
    // member 2048 grains at least), unmixed slabs in a shear cell at φ = 0.5, flying at
    // up to 40 in each component (they collide, touch the walls, and cross the skin's
    // half within a few hundred steps, so that the neighbor lists are rebuilt)
    let mut placed = slabs_six_types(40.0, 0.5);
    let n = placed.grains.len();
    assert!(n > 2 * 2048, "two team members at least: {n} grains");
    let mut rng = SplitMix(11);
    for v in placed.grains.velocity.iter_mut() {
        *v = Vec3::new(
            rng.range(-40.0, 40.0),
            rng.range(-40.0, 40.0),
            rng.range(-40.0, 40.0),
        );
    }
    on_threads(2, || {
        let mut sim = Simulation::new(
            placed.grains,
            placed.domain,
            HertzMindlin::paper(),
            HertzWall::paper(),
            HierarchicalGrid::new(),
            EngineSettings {
                reorder_every: 4,
                ..EngineSettings::default()
            },
        )
        .expect("valid system");
        sim.set_wall_velocity(WallSide::Top, Vec3::new(5.0, 0.0, 0.0));
        sim.set_spatial_order(Some(Box::new(MortonOrder)));
        // as `dem run` and `dem bench`: contacts evaluated when asked
        sim.set_keep_pair_forces(false);
        // warm-up: the team started, every list sized once
        sim.run(200).expect("warm-up");
        let mut quiet_steps = 0u64;
        let mut inner_lists = 0u64;
        // allocations of each rebuild, without and with a re-ordering
        let (mut plain, mut reordering) = (Vec::new(), Vec::new());
        for step in 0..1500 {
            let before = (allocations(), sim.counters());
            sim.step().expect("a step");
            let (after, counters) = (allocations(), sim.counters());
            let made = after - before.0;
            if counters.rebuilds == before.1.rebuilds {
                assert_eq!(made, 0, "step {step} (no rebuild) made {made} allocations");
                quiet_steps += 1;
                inner_lists += counters.inner_lists - before.1.inner_lists;
            } else if counters.reorders == before.1.reorders {
                plain.push(made);
            } else {
                reordering.push(made);
            }
        }
        println!(
            "{n} grains: {quiet_steps} steps without a rebuild, 0 allocations (inner list noted {inner_lists} times); allocations of the rebuilds {plain:?}, of those that re-ordered {reordering:?}"
        );
        assert!(plain.len() >= 3, "the lists were rebuilt: {plain:?}");
        assert!(!reordering.is_empty(), "and re-ordered: {reordering:?}");
        assert!(
            inner_lists >= 3,
            "the inner list was noted again: {inner_lists} times"
        );
        assert!(quiet_steps >= 1000, "{quiet_steps} steps without a rebuild");
        assert!(
            !sim.contacts().pairs.is_empty(),
            "the grains touched each other"
        );
        // a rebuild allocates the finder's binned arrays again (about five per level)
        // and its query buffers (two per chunk of 1024 grains), each once, sized: the
        // engine releases them after every rebuild to keep the bytes per grain low
        // (`NeighborFinder::release_memory`); plus the few engine lists that grew or
        // were trimmed. Measured: 40 to 50 per rebuild (up to 138 before the grid
        // sized its lists instead of growing them by doubling); a re-ordering adds
        // about 90 (the permuted copies of the grains' arrays and histories)
        let most = |v: &[u64]| v.iter().copied().max().unwrap_or(0);
        assert!(
            most(&plain) <= 64,
            "a rebuild made {} allocations",
            most(&plain)
        );
        assert!(
            most(&reordering) <= 192,
            "a re-ordering rebuild made {} allocations",
            most(&reordering)
        );
    });
}
