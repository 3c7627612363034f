//! The error of the study's public functions.

use crate::blowup::BlowUp;
use std::path::PathBuf;

/// Why a study (or one of its steps) did not run to its end.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A step blew up: the report (also written to `DIR/blowup.txt` when the run has a
    /// folder).
    #[error("{0}")]
    BlowUp(Box<BlowUp>),
    /// A resumed run's study file asks for another time step than the checkpoint's.
    #[error(
        "{}: the checkpoint was written with time step {checkpoint:e}, but the study asks for engine.time_step = {study:e}; resume takes the time step from the checkpoint: put engine.time_step = {checkpoint:e} back, or give the explicit override (dem resume --time-step-override) to continue with {study:e}",
        path.display()
    )]
    TimeStepMismatch {
        /// The checkpoint.
        path: PathBuf,
        /// Its time step.
        checkpoint: f64,
        /// The study's `engine.time_step`.
        study: f64,
    },
    /// The study needs more memory than the run may take (estimated from the study file
    /// before anything is allocated).
    #[error(
        "the study needs about {} ({grains:.3e} grains, {cubes:.3e} mixing cubes), more than the {} {source_of_limit}; make box.length (or sweep.box_lengths) smaller or sampling.cube larger, or allow more with --max-memory",
        dem_io::config::resources::human_bytes(*needed),
        dem_io::config::resources::human_bytes(*limit)
    )]
    TooLarge {
        /// Estimated peak heap bytes.
        needed: f64,
        /// Grains of the largest box.
        grains: f64,
        /// Mixing cubes of the largest box.
        cubes: f64,
        /// The bytes allowed.
        limit: f64,
        /// Where the limit comes from (`available on this machine (MemAvailable)`, or
        /// `allowed by --max-memory`).
        source_of_limit: String,
    },
    /// Anything else (a bad study file, an unusable folder, I/O, a failed step): the
    /// message names the key, path or value, with its causes after `: `.
    #[error("{0}")]
    Failed(String),
}

impl StudyError {
    /// The blow-up report, when this is one.
    pub fn blow_up(&self) -> Option<&BlowUp> {
        match self {
            StudyError::BlowUp(b) => Some(b),
            _ => None,
        }
    }
}

impl From<anyhow::Error> for StudyError {
    fn from(e: anyhow::Error) -> Self {
        if let Some(b) = crate::blowup::find(&e) {
            return StudyError::BlowUp(Box::new(b.clone()));
        }
        if let Some(m) = e.chain().find_map(|c| c.downcast_ref::<TimeStepMismatch>()) {
            return m.clone().into();
        }
        StudyError::Failed(format!("{e:#}"))
    }
}

/// [`StudyError::TimeStepMismatch`] as it travels inside the runner's errors.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{}", StudyError::from(self.clone()))]
pub(crate) struct TimeStepMismatch {
    pub path: PathBuf,
    pub checkpoint: f64,
    pub study: f64,
}

impl From<TimeStepMismatch> for StudyError {
    fn from(m: TimeStepMismatch) -> Self {
        StudyError::TimeStepMismatch {
            path: m.path,
            checkpoint: m.checkpoint,
            study: m.study,
        }
    }
}

/// Results of the study's public functions.
pub type Result<T> = std::result::Result<T, StudyError>;
