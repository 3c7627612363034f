//! Progress of a long stage: an indicatif bar on a terminal, plain lines otherwise
//! (every tenth of the stage or every minute, whichever comes first).

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Reports the progress of one stage (preparation, shear, relaxation, bench).
pub struct StageProgress {
    stage: String,
    total: u64,
    grains: usize,
    start: Instant,
    start_step: u64,
    bar: Option<ProgressBar>,
    last_line: Instant,
    next_fraction: f64,
}

impl StageProgress {
    /// Starts reporting `stage`, planned to reach step `total`, from step `start_step`,
    /// on `grains` grains.
    pub fn new(stage: &str, start_step: u64, total: u64, grains: usize) -> Self {
        let bar = std::io::stdout().is_terminal().then(|| {
            let bar = ProgressBar::new(total);
            let style = ProgressStyle::with_template(
                "{prefix:>12} [{bar:30}] {pos}/{len} steps  {msg}  ETA {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
            bar.set_style(style);
            bar.set_prefix(stage.to_string());
            bar.set_position(start_step);
            bar.reset_eta();
            bar
        });
        let progress = Self {
            stage: stage.to_string(),
            total,
            grains,
            start: Instant::now(),
            start_step,
            bar,
            last_line: Instant::now(),
            next_fraction: 0.1,
        };
        if progress.bar.is_none() {
            println!(
                "{}: from step {start_step} to {total} ({grains} grains)",
                progress.stage
            );
        }
        progress
    }

    /// Grain-steps per second since the stage started (in this process).
    fn grain_steps_per_second(&self, step: u64) -> f64 {
        let dt = self.start.elapsed().as_secs_f64();
        if dt > 0.0 {
            (step.saturating_sub(self.start_step)) as f64 * self.grains as f64 / dt
        } else {
            0.0
        }
    }

    /// Seconds since the stage started.
    fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Reports step `step`; `detail` is e.g. `γ = 0.52`.
    pub fn update(&mut self, step: u64, detail: &str) {
        let rate = self.grain_steps_per_second(step);
        let msg = format!("{detail}  {rate:.3e} grain-steps/s");
        if let Some(bar) = &self.bar {
            bar.set_position(step);
            bar.set_message(msg);
            return;
        }
        let span = self.total.saturating_sub(self.start_step);
        let fraction = if span > 0 {
            step.saturating_sub(self.start_step) as f64 / span as f64
        } else {
            1.0
        };
        if fraction >= self.next_fraction || self.last_line.elapsed() >= Duration::from_secs(60) {
            while self.next_fraction <= fraction {
                self.next_fraction += 0.1;
            }
            self.last_line = Instant::now();
            let done = step.saturating_sub(self.start_step) as f64;
            let left = self.total.saturating_sub(step) as f64;
            let eta = if done > 0.0 {
                self.elapsed() * left / done
            } else {
                f64::NAN
            };
            println!(
                "{}: step {step}/{} ({:.0}%), {msg}, ETA {eta:.0} s",
                self.stage,
                self.total,
                100.0 * fraction
            );
        }
    }

    /// Ends the stage with a closing line.
    pub fn finish(&self, step: u64, detail: &str) {
        let rate = self.grain_steps_per_second(step);
        if let Some(bar) = &self.bar {
            bar.set_position(step);
            bar.finish_and_clear();
        }
        println!(
            "{}: done at step {step}, {detail}, {:.1} s, {rate:.3e} grain-steps/s",
            self.stage,
            self.elapsed()
        );
    }
}

/// The progress of the study's stages on this terminal (a bar) or in plain lines.
pub struct Terminal;

impl dem_study::Monitor for Terminal {
    fn start(
        &self,
        stage: &str,
        start_step: u64,
        total: u64,
        grains: usize,
    ) -> Box<dyn dem_study::Progress> {
        Box::new(StageProgress::new(stage, start_step, total, grains))
    }
}

impl dem_study::Progress for StageProgress {
    fn update(&mut self, step: u64, detail: &str) {
        StageProgress::update(self, step, detail);
    }
    fn finish(&mut self, step: u64, detail: &str) {
        StageProgress::finish(self, step, detail);
    }
}
