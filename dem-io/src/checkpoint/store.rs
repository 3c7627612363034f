//! Checkpoint files: written atomically, and a folder of them rotated, loaded newest
//! first with a fall-back past files that do not read.

use super::CheckpointError;
use super::format::{Checkpoint, SavedState, decode, decode_state, encode};
use crate::atomic::write_atomically;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// File extension of checkpoints.
pub const EXTENSION: &str = "dem";

fn io(path: &Path, e: std::io::Error) -> CheckpointError {
    CheckpointError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn in_file(path: &Path) -> impl Fn(CheckpointError) -> CheckpointError + '_ {
    move |e| match e {
        e @ CheckpointError::Io { .. } => e,
        e => CheckpointError::InFile {
            path: path.display().to_string(),
            error: Box::new(e),
        },
    }
}

/// Writes a checkpoint file atomically (temporary file, fsync, rename, fsync dir).
pub fn write_file<H: Serialize, W: Serialize>(
    path: impl AsRef<Path>,
    ckpt: &Checkpoint<H, W>,
) -> Result<(), CheckpointError> {
    let path = path.as_ref();
    let bytes = encode(ckpt)?;
    write_atomically(path, &bytes).map_err(|e| io(path, e))
}

/// Reads a checkpoint file.
pub fn read_file<H: DeserializeOwned, W: DeserializeOwned>(
    path: impl AsRef<Path>,
) -> Result<Checkpoint<H, W>, CheckpointError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
    decode(&bytes).map_err(in_file(path))
}

/// Reads the state part of a checkpoint file (no history types needed).
pub fn read_state(path: impl AsRef<Path>) -> Result<SavedState, CheckpointError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
    decode_state(&bytes).map_err(in_file(path))
}

/// A checkpoint loaded from a directory, with the newer files that had to be skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct Loaded<H, W> {
    /// The checkpoint.
    pub checkpoint: Checkpoint<H, W>,
    /// Its file.
    pub path: PathBuf,
    /// Newer files that failed to load, and why.
    pub skipped: Vec<(PathBuf, CheckpointError)>,
}

/// A directory of rotated checkpoints `ckpt-<step, 12 digits>.dem`, keeping the last
/// `keep`.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointStore {
    /// The directory.
    pub dir: PathBuf,
    /// How many checkpoints to keep (≥ 1).
    pub keep: usize,
}

impl CheckpointStore {
    /// A store in `dir` (created if missing) keeping the last `keep` (at least 1).
    pub fn new(dir: impl AsRef<Path>, keep: usize) -> Result<Self, CheckpointError> {
        let dir = dir.as_ref().to_path_buf();
        std::fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
        Ok(Self {
            dir,
            keep: keep.max(1),
        })
    }

    /// The file name of the checkpoint of `step`.
    pub fn file_name(step: u64) -> String {
        format!("ckpt-{step:012}.{EXTENSION}")
    }

    /// The step of a checkpoint file name, if it is one.
    pub fn step_of(name: &str) -> Option<u64> {
        let digits = name
            .strip_prefix("ckpt-")?
            .strip_suffix(&format!(".{EXTENSION}"))?;
        if digits.len() >= 12 && digits.bytes().all(|b| b.is_ascii_digit()) {
            digits.parse().ok()
        } else {
            None
        }
    }

    /// Writes the checkpoint of `ckpt.state.step` atomically, then deletes all but the
    /// newest `keep`. Returns its path.
    pub fn save<H: Serialize, W: Serialize>(
        &self,
        ckpt: &Checkpoint<H, W>,
    ) -> Result<PathBuf, CheckpointError> {
        let path = self.dir.join(Self::file_name(ckpt.state.step));
        write_file(&path, ckpt)?;
        for (_, old) in self.list()?.into_iter().skip(self.keep) {
            std::fs::remove_file(&old).map_err(|e| io(&old, e))?;
        }
        Ok(path)
    }

    /// The checkpoints `(step, path)`, newest (largest step) first.
    pub fn list(&self) -> Result<Vec<(u64, PathBuf)>, CheckpointError> {
        let entries = std::fs::read_dir(&self.dir).map_err(|e| io(&self.dir, e))?;
        let mut out = Vec::new();
        for entry in entries {
            let entry = entry.map_err(|e| io(&self.dir, e))?;
            let name = entry.file_name();
            if let Some(step) = name.to_str().and_then(Self::step_of) {
                out.push((step, entry.path()));
            }
        }
        out.sort_by_key(|a| std::cmp::Reverse(a.0));
        Ok(out)
    }

    /// Loads the newest checkpoint that reads, falling back to older ones; reports
    /// which newer files were skipped and why.
    pub fn load_newest<H: DeserializeOwned, W: DeserializeOwned>(
        &self,
    ) -> Result<Loaded<H, W>, CheckpointError> {
        let mut skipped = Vec::new();
        for (_, path) in self.list()? {
            match read_file(&path) {
                Ok(checkpoint) => {
                    return Ok(Loaded {
                        checkpoint,
                        path,
                        skipped,
                    });
                }
                Err(e) => skipped.push((path, e)),
            }
        }
        Err(CheckpointError::NoneValid {
            dir: self.dir.display().to_string(),
            skipped,
        })
    }
}
