//! What the caller controls in a run beyond the study file: stops (after a number of
//! steps, or when an interrupt flag is raised), the time-step override on resume, and
//! where progress goes.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Steps between progress reports of the stages' loops.
pub const PROGRESS_EVERY: u64 = 64;

/// Progress of one stage, as a caller shows it (a bar, lines, nothing).
pub trait Progress {
    /// The stage reached step `step`; `detail` is e.g. `gamma = 0.52`.
    fn update(&mut self, step: u64, detail: &str);
    /// The stage ended at step `step`.
    fn finish(&mut self, step: u64, detail: &str);
}

/// Where the progress of a run's stages goes.
pub trait Monitor: Sync {
    /// A stage starts: `stage` (`shrink`, `relax (FIRE)`, `shear`, `relax`) from step
    /// `start_step` to step `total`, on `grains` grains.
    fn start(&self, stage: &str, start_step: u64, total: u64, grains: usize) -> Box<dyn Progress>;
}

/// Progress nobody shows.
struct Silent;

impl Progress for Silent {
    fn update(&mut self, _: u64, _: &str) {}
    fn finish(&mut self, _: u64, _: &str) {}
}

/// Options of a run that are not part of the study.
#[derive(Default, Clone, Copy)]
pub struct RunOptions<'a> {
    /// Stop (with a checkpoint, as on an interrupt) after this many steps of this call
    /// (preparation, shear and relaxation steps together). Stops fall on sync steps.
    pub stop_after: Option<u64>,
    /// No shear: only the relaxation of the given state (`dem relax`).
    pub relax_only: bool,
    /// Run even when `engine.time_step` exceeds the stability bound (the bound is then
    /// a warning).
    pub allow_unstable: bool,
    /// Continuing a stopped run: say so when the run has to start over.
    pub resuming: bool,
    /// On resume, continue with the study's `engine.time_step` even when the
    /// checkpoint was written with another one (otherwise an error naming both).
    pub time_step_override: bool,
    /// Raised (e.g. by a Ctrl-C handler) to stop at the next sync step with a
    /// checkpoint.
    pub interrupt: Option<&'a AtomicBool>,
    /// Where progress goes (none: nowhere).
    pub monitor: Option<&'a dyn Monitor>,
    /// The most heap bytes the run may take (`--max-memory`); `None`: what the machine
    /// has available ([`crate::resources::memory_limit`]). A study estimated above it
    /// is refused before anything is allocated.
    pub max_memory: Option<u64>,
    /// The MPI ranks the run is split over (none: one process). Rank 0 runs the study
    /// with this; the others [`follow`](crate::Study::follow) it.
    pub ranks: Option<&'a crate::ranks::RankLink>,
}

impl std::fmt::Debug for RunOptions<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("stop_after", &self.stop_after)
            .field("relax_only", &self.relax_only)
            .field("allow_unstable", &self.allow_unstable)
            .field("resuming", &self.resuming)
            .field("time_step_override", &self.time_step_override)
            .field("max_memory", &self.max_memory)
            .field("interrupted", &self.interrupted())
            .finish_non_exhaustive()
    }
}

impl RunOptions<'_> {
    /// Whether the interrupt flag is raised.
    pub fn interrupted(&self) -> bool {
        self.interrupt.is_some_and(|f| f.load(Ordering::SeqCst))
    }

    /// The progress of a stage, shown by the monitor if any.
    pub(crate) fn progress(
        &self,
        stage: &str,
        start_step: u64,
        total: u64,
        grains: usize,
    ) -> Box<dyn Progress> {
        match self.monitor {
            Some(m) => m.start(stage, start_step, total, grains),
            None => Box::new(Silent),
        }
    }
}

/// One call into the runner: its options and the engine steps it ran (for
/// [`RunOptions::stop_after`]).
pub(crate) struct Session<'a> {
    /// The caller's options.
    pub options: RunOptions<'a>,
    steps: AtomicU64,
}

impl<'a> Session<'a> {
    /// A session with no steps run yet.
    pub fn new(options: &RunOptions<'a>) -> Self {
        Self {
            options: *options,
            steps: AtomicU64::new(0),
        }
    }

    /// Counts `n` engine steps.
    pub fn count_steps(&self, n: u64) {
        self.steps.fetch_add(n, Ordering::Relaxed);
    }

    /// Whether the run stops at this sync step: interrupted, or `stop_after` steps run.
    pub fn stop_due(&self) -> bool {
        self.options.interrupted()
            || self
                .options
                .stop_after
                .is_some_and(|n| self.steps.load(Ordering::Relaxed) >= n)
    }
}
