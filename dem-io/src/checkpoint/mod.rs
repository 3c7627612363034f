//! Checkpoints: the whole state of a run in a versioned, checksummed binary file,
//! written atomically and rotated.
//!
//! File layout (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `DEMCKPT\0` |
//! | 4 | format version ([`FORMAT_VERSION`]) |
//! | 8 | payload length |
//! | 4 | CRC-32 (IEEE) of the payload |
//! | … | payload: postcard of [`SavedState`], then postcard of the pair and wall histories |
//!
//! The state comes first and the histories last, so [`read_state`] reads grains, box
//! and clock without knowing the history types (for `dem convert`). Every `f64` is
//! stored as its bits: a checkpoint round-trips bitwise.
//!
//! ```
//! use dem_io::checkpoint::{Checkpoint, SavedState, decode, encode};
//! let ckpt: Checkpoint<[f64; 3], [f64; 3]> = Checkpoint {
//!     state: SavedState { step: 42, stage: "shear".into(), ..SavedState::default() },
//!     pair_histories: vec![(1, 2, [0.5, 0.0, -1e-9])],
//!     wall_histories: vec![],
//! };
//! let bytes = encode(&ckpt).unwrap();
//! assert_eq!(decode::<[f64; 3], [f64; 3]>(&bytes).unwrap(), ckpt);
//! ```

mod capture;
mod format;
mod store;

pub use format::{
    Checkpoint, FORMAT_VERSION, HEADER_LEN, MAGIC, OLDEST_READABLE_VERSION, SavedState, decode,
    decode_state, encode,
};
pub use store::{CheckpointStore, EXTENSION, Loaded, read_file, read_state, write_file};

use std::path::PathBuf;
use thiserror::Error;

/// What can be wrong with a checkpoint.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CheckpointError {
    /// The file does not start with the magic bytes.
    #[error("not a dem checkpoint (bad magic bytes)")]
    BadMagic,
    /// A format version this build does not read.
    #[error(
        "checkpoint format version {found}; this build reads versions {OLDEST_READABLE_VERSION} to {supported}"
    )]
    UnsupportedVersion {
        /// Version in the file.
        found: u32,
        /// Newest version supported.
        supported: u32,
    },
    /// The file is shorter than its header says.
    #[error("truncated checkpoint: {found} bytes, the header says {expected}")]
    Truncated {
        /// Bytes expected.
        expected: u64,
        /// Bytes found.
        found: u64,
    },
    /// Bytes after the payload.
    #[error("checkpoint has {0} unexpected bytes after its payload")]
    TrailingBytes(u64),
    /// The payload's checksum does not match.
    #[error(
        "checkpoint checksum mismatch (stored {stored:#010x}, computed {computed:#010x}): the file is corrupt"
    )]
    Checksum {
        /// CRC in the header.
        stored: u32,
        /// CRC of the payload.
        computed: u32,
    },
    /// The checksum matched but the payload does not decode (other history types?).
    #[error("checkpoint payload does not decode: {0} (were the history types different?)")]
    Decode(String),
    /// The state could not be encoded.
    #[error("cannot encode the checkpoint: {0}")]
    Encode(String),
    /// Reading, writing or listing failed.
    #[error("{path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// The system's message.
        message: String,
    },
    /// An error in a named file.
    #[error("{path}: {error}")]
    InFile {
        /// The path.
        path: String,
        /// The error.
        error: Box<CheckpointError>,
    },
    /// No checkpoint in the directory could be loaded.
    #[error("no valid checkpoint in {dir}{}", skipped_text(.skipped))]
    NoneValid {
        /// The directory.
        dir: String,
        /// Files tried and why each failed.
        skipped: Vec<(PathBuf, CheckpointError)>,
    },
}

fn skipped_text(skipped: &[(PathBuf, CheckpointError)]) -> String {
    skipped
        .iter()
        .map(|(p, e)| format!("\n  skipped {}: {e}", p.display()))
        .collect()
}

#[cfg(test)]
mod tests;
