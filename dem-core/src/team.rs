//! A team of worker threads for the phases of a step: they wait for the next phase by
//! spinning for a short while instead of going to sleep.
//!
//! A step has three parallel phases (kick and drift, forces, gather), each short,
//! separated by a little serial work. A fork-join pool whose idle threads sleep pays a
//! wake-up at each phase and at each wait for a stolen task, which on small virtual
//! machines is a sizeable part of a phase (`dem bench` shows the phases). The team's
//! members wait actively while a new phase is likely
//! to come soon (a few microseconds of spin-loop hints, then yielding the core, which
//! costs nothing when no other thread wants it), and park after
//! [`SPIN_BEFORE_PARKING`] without work, so that they do not hold a core during
//! neighbor rebuilds (which use rayon), output or anything else between steps.
//!
//! Work is handed out item by item from one iterator per member (a member takes the
//! next item of its own part, then of the others'), so each item is processed by
//! exactly one member, in an order
//! that does not change what the item computes. Results that combine items use an
//! exactly associative and commutative `combine` (a maximum with a fixed tie-break, an
//! integer minimum): they do not depend on which member took which item, so the
//! engine stays bitwise deterministic across thread counts.
//!
//! ```
//! use dem_core::team::Team;
//! use dem_core::team::part_len;
//! let team = Team::new(2);
//! let data: Vec<u64> = (0..10_000).collect();
//! // ten chunks of 1000, cut into one contiguous part per member
//! let mut rest: &[u64] = &data;
//! let split_off = |part, parts| {
//!     let (mine, tail) = rest.split_at(1000 * part_len(10, part, parts));
//!     rest = tail;
//!     mine.chunks(1000)
//! };
//! let largest = team.fold_parts(2, split_off, 0, |c| c.iter().copied().max().unwrap_or(0), u64::max);
//! assert_eq!(largest, 9_999);
//! ```

// The one unsafe operation of the engine: a member calls the caller's closure through a
// pointer whose lifetime was erased. `Team::run` does not return, nor unwind, before
// every member has finished with the closure (see `Finish`, which exists before the
// pointer is published, and `Finished`, which counts a member's end however its call
// ends), so the closure outlives
// every use of the pointer — the argument of `std::thread::scope`, kept across calls so
// that no thread is spawned per phase.
#![allow(unsafe_code)]

use std::any::Any;
use std::cell::RefCell;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a member without work spins before it parks (long enough to cover the
/// serial work between the phases of a step, short enough not to hold a core through
/// a neighbor rebuild).
pub const SPIN_BEFORE_PARKING: Duration = Duration::from_micros(200);

/// How long a waiting thread spins on the CPU before it waits by yielding its core
/// (to whatever else is runnable on the machine: other processes, or other tests).
const SPIN_BEFORE_YIELDING: Duration = Duration::from_micros(10);

/// One round of waiting, `waited` into the wait: a spin-loop hint at first, then a
/// yield (which returns at once when nothing else wants the core, so the wait stays
/// short on a free machine and does not starve the others on a busy one).
#[inline]
fn pause(waited: Duration) {
    if waited < SPIN_BEFORE_YIELDING {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}

/// Low bits of the generation word: how many members the generation wants.
const MEMBER_BITS: u32 = 8;
const MEMBER_MASK: u64 = (1 << MEMBER_BITS) - 1;

/// Most members of a team (the count travels in the low 8 bits of the generation word).
pub const MAX_THREADS: usize = MEMBER_MASK as usize;

/// The job of one `run`: the caller's closure with its lifetime erased.
#[derive(Clone, Copy)]
struct Job(*const (dyn Fn(usize) + Sync + 'static));

// SAFETY: the pointee is `Sync` (a shared reference to it may be used from any
// thread), and it is only dereferenced while `Team::run` keeps it alive.
unsafe impl Send for Job {}

/// What the caller and the members share.
struct Shared {
    /// Bumped by every `run` (and by the drop, with `stop`).
    generation: AtomicU64,
    /// The job of the current generation.
    job: Mutex<Option<Job>>,
    /// Members (other than the caller) that finished the current generation.
    finished: AtomicUsize,
    /// The payload of the first member's panic in the current generation, kept (not
    /// dropped on the member's thread, where a payload that panics when dropped would
    /// kill the member) so that the caller raises it again.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
    /// Set when the team is dropped.
    stop: AtomicBool,
    /// Parked members, and the condition they wait on.
    parked: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
}

/// Locks a mutex whether or not a panicking thread poisoned it (the data guarded here
/// stays consistent: a job pointer, or nothing).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A fixed team of threads: the caller of [`run`](Self::run) and `threads − 1` workers.
pub struct Team {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    /// Held by a `run` for its whole length: two threads calling `run` on one team at
    /// once take turns (one job at a time is what makes the lifetime erasure sound).
    /// A job that calls `run` on its own team would wait for itself: it must not.
    running: Mutex<()>,
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Team")
            .field("threads", &self.threads())
            .finish()
    }
}

impl Team {
    /// A team of `threads` members (at least 1, at most [`MAX_THREADS`]; the caller of
    /// each `run` is member 0,
    /// so `threads − 1` worker threads are started). If a worker thread cannot be
    /// started, the team works with the members it has.
    pub fn new(threads: usize) -> Self {
        let shared = Arc::new(Shared {
            generation: AtomicU64::new(0),
            job: Mutex::new(None),
            finished: AtomicUsize::new(0),
            panic: Mutex::new(None),
            stop: AtomicBool::new(false),
            parked: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
        });
        let mut workers = Vec::new();
        for member in 1..threads.clamp(1, MAX_THREADS) {
            let s = Arc::clone(&shared);
            let spawned = std::thread::Builder::new()
                .name(format!("dem-team-{member}"))
                .spawn(move || work(&s, member));
            match spawned {
                Ok(handle) => workers.push(handle),
                Err(_) => break,
            }
        }
        Self {
            shared,
            workers,
            running: Mutex::new(()),
        }
    }

    /// Members, the caller included.
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Calls `job(member)` once on each of the first `members` members (at least 1, at
    /// most [`threads`](Self::threads); the caller is member 0) and returns when all
    /// calls have returned. The other members are not involved (a small job need not
    /// wait for a thread to be scheduled). A panic in any call is raised again here,
    /// with its own payload, after every member has finished with `job`.
    ///
    /// # Panics
    /// When called from inside a job of this same team (the members are busy with the
    /// outer job, so the inner one could never be run): a clear panic instead of a
    /// deadlock.
    pub fn run(&self, members: usize, job: &(dyn Fn(usize) + Sync)) {
        let id = team_id(&self.shared);
        assert!(
            !in_job_of(id),
            "Team::run called from inside a job of the same team: its members are busy with \
             the outer job (a job must not start another on its own team)"
        );
        let _inside = InJob::enter(id);
        let members = members.clamp(1, self.threads());
        if members == 1 {
            job(0);
            return;
        }
        let _running = lock(&self.running);
        let s = &*self.shared;
        // The guard exists before the job is visible to any member: whatever happens
        // from here on (a panic included), its drop waits for every member that was
        // handed the job and clears the pointer before this borrow of `job` ends.
        let mut finish = Finish {
            shared: s,
            members: 0,
        };
        s.finished.store(0, Ordering::SeqCst);
        // SAFETY: only the lifetime is changed. The pointer is used by the members
        // between the generation bump below and their `finished` increment, and
        // `finish` (dropped on return and on unwind) waits for every increment and
        // clears the job before this borrow of `job` ends.
        let erased: &'static (dyn Fn(usize) + Sync + 'static) = unsafe {
            std::mem::transmute::<&(dyn Fn(usize) + Sync), &'static (dyn Fn(usize) + Sync)>(job)
        };
        *lock(&s.job) = Some(Job(erased));
        // the next generation and how many members it wants, in one word (only the
        // caller of `run` writes it, one `run` at a time under `running`); from this
        // store on the members may call the job, so the guard waits for them
        let generation = (s.generation.load(Ordering::SeqCst) >> MEMBER_BITS) + 1;
        finish.members = members - 1;
        s.generation
            .store(generation << MEMBER_BITS | members as u64, Ordering::SeqCst);
        if s.parked.load(Ordering::SeqCst) > 0 {
            let _guard = lock(&s.lock);
            s.wake.notify_all();
        }
        job(0);
        drop(finish);
        if let Some(payload) = lock(&s.panic).take() {
            resume_unwind(payload);
        }
    }

    /// Processes items on the first `members` members (at most [`MAX_PARTS`]) and
    /// folds the results: the items are cut into one part per member —
    /// `split_off(part, parts)` is called for `part = 0, 1, …, parts − 1` in order
    /// and returns an iterator over that part's items (typically the next contiguous
    /// stretch of them). Each member takes the items of its own part one at a time,
    /// then helps with the others' (so a member keeps to the same items from one call
    /// to the next, and their data stays in its core's cache, while the load still
    /// balances). Each member folds its results with `combine` from `identity`, and
    /// the members' folds are combined: `combine` must be exactly associative and
    /// commutative (the result must not depend on which member took which item).
    pub fn fold_parts<T, R, I>(
        &self,
        members: usize,
        mut split_off: impl FnMut(usize, usize) -> I,
        identity: R,
        map: impl Fn(T) -> R + Sync,
        combine: impl Fn(R, R) -> R + Sync,
    ) -> R
    where
        I: Iterator<Item = T> + Send,
        R: Copy + Send + Sync,
    {
        let parts = members.clamp(1, self.threads()).min(MAX_PARTS);
        let slots: [Mutex<Option<I>>; MAX_PARTS] =
            std::array::from_fn(|p| Mutex::new((p < parts).then(|| split_off(p, parts))));
        let total = Mutex::new(identity);
        self.run(parts, &|member| {
            let mut local = identity;
            for k in 0..parts {
                let slot = &slots[(member + k) % parts];
                loop {
                    // the lock is released before the item is processed
                    let next = lock(slot).as_mut().and_then(Iterator::next);
                    match next {
                        Some(item) => local = combine(local, map(item)),
                        None => break,
                    }
                }
            }
            let mut t = lock(&total);
            *t = combine(*t, local);
        });
        total.into_inner().unwrap_or_else(|e| e.into_inner())
    }
}

/// The number of items of part `part` of `parts` when `items` items are cut into
/// nearly equal contiguous parts (the first parts get the smaller shares).
pub fn part_len(items: usize, part: usize, parts: usize) -> usize {
    items * (part + 1) / parts - items * part / parts
}

/// Most parts [`Team::fold_parts`] cuts the items into (members beyond it start on the
/// part of member `m mod MAX_PARTS`).
pub const MAX_PARTS: usize = 16;

/// Waits (on drop) for every member to finish the current job, then clears it.
struct Finish<'a> {
    shared: &'a Shared,
    members: usize,
}

impl Drop for Finish<'_> {
    fn drop(&mut self) {
        let s = self.shared;
        let start = Instant::now();
        while s.finished.load(Ordering::SeqCst) < self.members {
            pause(start.elapsed());
        }
        *lock(&s.job) = None;
        if std::thread::panicking() {
            // The caller's own panic is on its way up: a member's payload is not raised
            // (two panics at once abort), and is leaked rather than dropped here, since
            // its drop could panic during this unwind.
            if let Some(payload) = lock(&s.panic).take() {
                std::mem::forget(payload);
            }
        }
    }
}

/// Counts a member's part of a generation as finished when dropped, so the count is
/// advanced however the member's call ends.
struct Finished<'a>(&'a AtomicUsize);

impl Drop for Finished<'_> {
    fn drop(&mut self) {
        self.0.fetch_add(1, Ordering::SeqCst);
    }
}

thread_local! {
    /// The teams whose jobs this thread is running now (innermost last), to refuse a
    /// re-entrant `run` instead of waiting for itself.
    static JOBS: RefCell<Vec<usize>> = const { RefCell::new(Vec::new()) };
}

/// A team's identity for [`JOBS`]: the address of what its members share.
fn team_id(s: &Shared) -> usize {
    std::ptr::from_ref(s) as usize
}

/// Whether this thread is inside a job of the team `id`.
fn in_job_of(id: usize) -> bool {
    JOBS.with(|jobs| jobs.borrow().contains(&id))
}

/// Marks this thread as inside a job of a team while it lives.
struct InJob;

impl InJob {
    fn enter(id: usize) -> Self {
        JOBS.with(|jobs| jobs.borrow_mut().push(id));
        InJob
    }
}

impl Drop for InJob {
    fn drop(&mut self) {
        JOBS.with(|jobs| {
            jobs.borrow_mut().pop();
        });
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        let s = &*self.shared;
        s.stop.store(true, Ordering::SeqCst);
        s.generation.fetch_add(1 << MEMBER_BITS, Ordering::SeqCst);
        {
            let _guard = lock(&s.lock);
            s.wake.notify_all();
        }
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

/// A worker's loop: wait for a new generation (spinning, then parked), call the job,
/// report.
fn work(s: &Shared, member: usize) {
    let mut seen = 0;
    loop {
        let start = Instant::now();
        while s.generation.load(Ordering::SeqCst) == seen {
            let waited = start.elapsed();
            if waited >= SPIN_BEFORE_PARKING {
                break;
            }
            pause(waited);
        }
        if s.generation.load(Ordering::SeqCst) == seen {
            let mut guard = lock(&s.lock);
            s.parked.fetch_add(1, Ordering::SeqCst);
            while s.generation.load(Ordering::SeqCst) == seen {
                guard = s.wake.wait(guard).unwrap_or_else(|e| e.into_inner());
            }
            s.parked.fetch_sub(1, Ordering::SeqCst);
        }
        seen = s.generation.load(Ordering::SeqCst);
        if s.stop.load(Ordering::SeqCst) {
            return;
        }
        if member >= (seen & MEMBER_MASK) as usize {
            // not wanted this time: the caller does not wait for this member
            continue;
        }
        let _finished = Finished(&s.finished);
        let job = *lock(&s.job);
        if let Some(Job(f)) = job {
            // SAFETY: the caller's `Finish` keeps the closure alive until this member
            // has incremented `finished` (when `_finished` drops).
            let f = unsafe { &*f };
            let _inside = InJob::enter(team_id(s));
            if let Err(payload) = catch_unwind(AssertUnwindSafe(|| f(member))) {
                let mut first = lock(&s.panic);
                if first.is_none() {
                    *first = Some(payload);
                } else {
                    // a later member's panic: only the first is raised; this payload
                    // is leaked, since dropping it could panic on this thread
                    std::mem::forget(payload);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_member_runs_once_per_call() {
        for threads in 1..=4 {
            let team = Team::new(threads);
            for _ in 0..200 {
                let calls = AtomicUsize::new(0);
                let seen = Mutex::new(vec![false; threads]);
                team.run(team.threads(), &|m| {
                    calls.fetch_add(1, Ordering::SeqCst);
                    lock(&seen)[m] = true;
                });
                assert_eq!(calls.load(Ordering::SeqCst), team.threads());
                assert!(lock(&seen).iter().take(team.threads()).all(|&s| s));
            }
        }
    }

    #[test]
    fn only_the_wanted_members_run() {
        let team = Team::new(4);
        for round in 0..300 {
            let wanted = 1 + round % 4;
            let calls: Vec<AtomicUsize> = (0..4).map(|_| AtomicUsize::new(0)).collect();
            team.run(wanted, &|m| {
                calls[m].fetch_add(1, Ordering::SeqCst);
            });
            for (m, c) in calls.iter().enumerate() {
                assert_eq!(
                    c.load(Ordering::SeqCst),
                    usize::from(m < wanted),
                    "round {round}"
                );
            }
        }
    }

    #[test]
    fn callers_from_two_threads_take_turns() {
        let team = Team::new(2);
        let calls = AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for _ in 0..2 {
                scope.spawn(|| {
                    for _ in 0..500 {
                        let mine = AtomicUsize::new(0);
                        team.run(2, &|_| {
                            mine.fetch_add(1, Ordering::SeqCst);
                            calls.fetch_add(1, Ordering::SeqCst);
                        });
                        assert_eq!(mine.load(Ordering::SeqCst), 2);
                    }
                });
            }
        });
        assert_eq!(calls.load(Ordering::SeqCst), 2000);
    }

    #[test]
    fn fold_parts_takes_every_item_once() {
        for threads in [1, 2, 3, 5] {
            let team = Team::new(threads);
            let data: Vec<u64> = (0..1000).collect();
            for items in [0usize, 1, 2, 7, 100] {
                let chunk = data.len().div_ceil(items.max(1));
                let mut rest: &[u64] = if items == 0 { &[] } else { &data };
                let sum = team.fold_parts(
                    threads,
                    |p, parts| {
                        let count = items * (p + 1) / parts - items * p / parts;
                        let (part, tail) = rest.split_at((count * chunk).min(rest.len()));
                        rest = tail;
                        part.chunks(chunk)
                    },
                    0,
                    |c| c.iter().sum::<u64>(),
                    |a, b| a + b,
                );
                let expected = if items == 0 { 0 } else { 999 * 1000 / 2 };
                assert_eq!(sum, expected, "threads {threads}, items {items}");
            }
        }
    }

    #[test]
    fn members_wake_after_parking() {
        let team = Team::new(2);
        for _ in 0..3 {
            std::thread::sleep(SPIN_BEFORE_PARKING * 5);
            let calls = AtomicUsize::new(0);
            team.run(team.threads(), &|_| {
                calls.fetch_add(1, Ordering::SeqCst);
            });
            assert_eq!(calls.load(Ordering::SeqCst), 2);
        }
    }

    /// Runs `f` on a thread of its own and returns what it returned, or fails the test
    /// when it has not finished within `limit` (a hang is a failure, never a stuck test).
    fn within<T: Send + 'static>(
        limit: Duration,
        f: impl FnOnce() -> T + Send + 'static,
    ) -> std::thread::Result<T> {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(catch_unwind(AssertUnwindSafe(f)));
        });
        match rx.recv_timeout(limit) {
            Ok(result) => result,
            Err(_) => panic!("hung: not finished within {limit:?}"),
        }
    }

    /// The text of a panic payload (`panic!` with a literal or a formatted message).
    fn message(payload: &(dyn Any + Send)) -> String {
        payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_default()
    }

    const LIMIT: Duration = Duration::from_secs(20);

    #[test]
    fn a_members_panic_reaches_the_caller_with_its_payload() {
        let outcome = within(LIMIT, || {
            let team = Team::new(2);
            let caller_done = AtomicBool::new(false);
            let result = catch_unwind(AssertUnwindSafe(|| {
                team.run(2, &|m| {
                    if m == 1 {
                        panic!("member 1 fails at item 7");
                    }
                    caller_done.store(true, Ordering::SeqCst);
                })
            }));
            let payload = result.expect_err("the member's panic must be raised on the caller");
            assert_eq!(message(&*payload), "member 1 fails at item 7");
            assert!(caller_done.load(Ordering::SeqCst));
            // the team still works, every member once
            let calls = AtomicUsize::new(0);
            team.run(2, &|_| {
                calls.fetch_add(1, Ordering::SeqCst);
            });
            calls.load(Ordering::SeqCst)
        });
        assert_eq!(outcome.expect("no panic escapes the test body"), 2);
    }

    #[test]
    fn a_panicking_caller_waits_for_a_slow_member_reading_borrowed_data() {
        let outcome = within(LIMIT, || {
            let team = Team::new(2);
            let data: Vec<u64> = (0..1000).collect();
            let read_by_member = AtomicU64::new(0);
            let result = catch_unwind(AssertUnwindSafe(|| {
                team.run(2, &|m| {
                    if m == 0 {
                        panic!("the caller fails first");
                    }
                    std::thread::sleep(Duration::from_millis(50));
                    read_by_member.store(data.iter().sum(), Ordering::SeqCst);
                })
            }));
            // `run` unwound only after the member was done with `data` (its sum is there)
            let payload = result.expect_err("the caller's panic goes on");
            assert_eq!(message(&*payload), "the caller fails first");
            read_by_member.load(Ordering::SeqCst)
        });
        assert_eq!(outcome.expect("no other panic"), 999 * 1000 / 2);
    }

    /// A panic payload whose drop panics (rust-lang/rust#86027's hazard).
    struct PanicsWhenDropped;

    impl Drop for PanicsWhenDropped {
        fn drop(&mut self) {
            if !std::thread::panicking() {
                panic!("the payload panics when dropped");
            }
        }
    }

    #[test]
    fn a_payload_that_panics_when_dropped_neither_hangs_nor_kills_the_member() {
        let outcome = within(LIMIT, || {
            let team = Team::new(2);
            let result = catch_unwind(AssertUnwindSafe(|| {
                team.run(2, &|m| {
                    if m == 1 {
                        std::panic::panic_any(PanicsWhenDropped);
                    }
                })
            }));
            let payload = result.expect_err("the member's panic is raised on the caller");
            assert!(payload.is::<PanicsWhenDropped>(), "the original payload");
            std::mem::forget(payload);
            // member 1 survived: it still takes its part
            let calls: Vec<AtomicUsize> = (0..2).map(|_| AtomicUsize::new(0)).collect();
            team.run(2, &|m| {
                calls[m].fetch_add(1, Ordering::SeqCst);
            });
            calls
                .iter()
                .map(|c| c.load(Ordering::SeqCst))
                .collect::<Vec<_>>()
        });
        assert_eq!(outcome.expect("no other panic"), vec![1, 1]);
    }

    #[test]
    fn a_reentrant_run_panics_clearly_on_the_caller_and_on_a_member() {
        for inner_member in [0, 1] {
            let outcome = within(LIMIT, move || {
                let team = Team::new(2);
                let result = catch_unwind(AssertUnwindSafe(|| {
                    team.run(2, &|m| {
                        if m == inner_member {
                            team.run(2, &|_| {});
                        }
                    })
                }));
                let payload = result.expect_err("a re-entrant run must panic");
                let text = message(&*payload);
                // the team is still usable afterwards
                team.run(2, &|_| {});
                text
            });
            let text = outcome.expect("the panic is caught in the body");
            assert!(
                text.contains("inside a job of the same team"),
                "member {inner_member}: {text}"
            );
        }
    }

    #[test]
    fn a_team_with_parked_members_drops_promptly() {
        let outcome = within(LIMIT, || {
            let team = Team::new(3);
            team.run(3, &|_| {});
            std::thread::sleep(SPIN_BEFORE_PARKING * 20);
            let start = Instant::now();
            drop(team);
            start.elapsed()
        });
        assert!(outcome.expect("dropping does not panic") < LIMIT);
    }
}
