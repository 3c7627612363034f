//! The report of a run that blew up (`CoreError::BlowUp`): returned as
//! [`StudyError::BlowUp`](crate::StudyError::BlowUp), written to `DIR/blowup.txt`; a
//! command line exits with [`EXIT_BLOW_UP`]. No checkpoint of the broken state is
//! written and no older checkpoint is deleted.

use crate::scales::Scales;
use dem_core::{BlowUpCause, CoreError, Grains};
use dem_io::config::Config;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Exit status of a run that blew up (documented in `dem --help`).
pub const EXIT_BLOW_UP: u8 = 3;

/// File name of the report in the run folder.
pub const REPORT_FILE: &str = "blowup.txt";

/// A blow-up, with its report.
#[derive(Debug, Clone)]
pub struct BlowUp {
    /// The whole report (several lines).
    pub report: String,
    /// Where the report was written, once written.
    pub path: Option<PathBuf>,
}

impl std::fmt::Display for BlowUp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.report.trim_end())?;
        if let Some(p) = &self.path {
            write!(f, "\nthis report is also in {}", p.display())?;
        }
        Ok(())
    }
}

impl std::error::Error for BlowUp {}

fn v(x: &dem_core::Vec3) -> String {
    format!("[{:.6e}, {:.6e}, {:.6e}]", x.x, x.y, x.z)
}

impl BlowUp {
    /// The report of `err` if it is a blow-up (`None` otherwise), for the engine at
    /// time `time` holding `grains`. `stage` names the stage (`preparation`, `shear`,
    /// `relax`, `bench`), `scales` the run's (the stability bound), `time_step` the
    /// time step it ran with, `last_good` the sentence on the last good state kept.
    pub fn from_error(
        err: &CoreError,
        config: &Config,
        (time, state): (f64, &Grains),
        scales: &Scales,
        (stage, time_step): (&str, f64),
        last_good: &str,
    ) -> Option<Self> {
        let CoreError::BlowUp {
            step,
            cause,
            what,
            grains,
            hint,
        } = err
        else {
            return None;
        };
        let mut r = String::new();
        let _ = writeln!(
            r,
            "BLOW-UP: the {stage} stage blew up at step {step} (time {time:.6e})"
        );
        let _ = writeln!(r, "what: {what}");
        let ids: Vec<String> = grains.iter().map(u64::to_string).collect();
        let _ = writeln!(r, "grains (ids): {}", ids.join(", "));
        let g = state;
        for id in grains.iter().take(16) {
            if let Some(i) = g.id.iter().position(|x| x == id) {
                let _ = writeln!(
                    r,
                    "  grain {id}: type {}, radius {}, mass {}, position {}, velocity {}, spin {}, force {}",
                    g.grain_type[i],
                    g.radius[i],
                    g.mass[i],
                    v(&g.position[i]),
                    v(&g.velocity[i]),
                    v(&g.spin[i]),
                    v(&g.force[i])
                );
            }
        }
        let (bound, t_col, t_hertz, speed) = (
            scales.time_step_bound,
            scales.t_col,
            scales.hertz_time,
            scales.wall_speed,
        );
        let _ = writeln!(
            r,
            "time step: {time_step:e} in this stage (engine.time_step = {:e}, preparation.time_step = {:e}); stability bound {bound:.6e} = engine.max_step_fraction {} x min(t_col = {t_col:.6e}, t_Hertz = {t_hertz:.6e} at v = {speed:.6e}); the time step is {:.1}x the bound",
            config.engine.settings.time_step,
            config.preparation.time_step,
            config.engine.max_step_fraction,
            time_step / bound
        );
        let _ = writeln!(
            r,
            "stiffness: material.kn = {:e}; blow-up guard engine.max_overlap_ratio = {}",
            config.normal_stiffness(),
            config.engine.settings.max_overlap_ratio
        );
        let _ = writeln!(r, "hint: {hint}");
        let _ = writeln!(r, "last good state: {last_good}");
        let _ = writeln!(
            r,
            "no checkpoint of the broken state was written and no older checkpoint was deleted"
        );
        if stage == crate::prepare::STAGE {
            let _ = writeln!(
                r,
                "next: lower preparation.time_step (the study check bounds only engine.time_step; {bound:.3e} is that bound) or check material.kn, then run the corrected study again"
            );
        } else if *cause == BlowUpCause::ThroughWall && time_step <= bound {
            let _ = writeln!(
                r,
                "next: the grain's kinetic energy at the wall exceeded the wall's repulsion over one radius; rerun with a quarter of the time step ({:.1e}) into a new folder: if grains go through a wall there too, the crossing is the model's at this strain rate, and a lower shear.strain_rate_tcol (or a stiffer material.kn) keeps the grains in the box",
                time_step / 4.0
            );
        } else {
            // within the bound the step is not too long for the stated speed scale, but
            // the grains' impacts are faster than it assumes: a bound is no advice then
            let next = if time_step <= bound {
                format!(
                    "the time step already meets the bound, so the impacts here are faster than the wall speed it assumes: rerun with a quarter of it ({:.1e}) into a new folder; if the same grains then overlap as deeply at the same time, the overlap is the model's, not the integration's, and a larger engine.max_overlap_ratio lets the run go on through it (or check material.kn and the strain rate)",
                    time_step / 4.0
                )
            } else {
                format!(
                    "lower engine.time_step (at most {bound:.3e}) or check material.kn and the strain rate, then run the corrected study into a new folder (or `dem shear --state <the last good checkpoint> --config <corrected study> --out <new folder>`)"
                )
            };
            let _ = writeln!(r, "next: {next}");
        }
        Some(Self {
            report: r,
            path: None,
        })
    }

    /// Writes the report into `dir` (best effort: a failure is added to the report).
    pub fn write_into(mut self, dir: &Path) -> Self {
        let path = dir.join(REPORT_FILE);
        match dem_io::atomic::write_atomically(&path, self.report.as_bytes()) {
            Ok(()) => self.path = Some(path),
            Err(e) => {
                let _ = writeln!(
                    self.report,
                    "(could not write the report to {}: {e})",
                    path.display()
                );
            }
        }
        self
    }
}

/// The blow-up in an error's chain, if any.
pub(crate) fn find(e: &anyhow::Error) -> Option<&BlowUp> {
    e.chain().find_map(|c| c.downcast_ref::<BlowUp>())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(time_step: f64) -> String {
        let config = Config::default();
        let scales = Scales::of_config(&config);
        let err = CoreError::BlowUp {
            step: 3120,
            cause: BlowUpCause::Overlap,
            what: "grains 1 and 2 overlap by 1.505 of their reduced radius".into(),
            grains: vec![],
            hint: "a time step too large".into(),
        };
        BlowUp::from_error(
            &err,
            &config,
            (0.0312, &Grains::new()),
            &scales,
            ("shear", time_step),
            "none",
        )
        .expect("a blow-up")
        .report
    }

    /// Above the stability bound the advice names the bound; within it (the campaign
    /// at the paper's fastest rate blew up at 0.4x the bound) naming the bound would
    /// tell the user to do what was done: the advice is a smaller step than the one run.
    #[test]
    fn the_advice_depends_on_whether_the_step_met_the_bound() {
        let bound = Scales::of_config(&Config::default()).time_step_bound;
        let above = report(2.0 * bound);
        assert!(
            above.contains(&format!("lower engine.time_step (at most {bound:.3e})")),
            "{above}"
        );
        let within = report(0.4 * bound);
        assert!(within.contains("already meets the bound"), "{within}");
        assert!(within.contains("engine.max_overlap_ratio"), "{within}");
        assert!(!within.contains("(at most"), "{within}");
    }
}
