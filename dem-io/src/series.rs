//! Time-series CSV: a header once, then one row per sample from any `Serialize`
//! struct, flushed after every row so that a crash loses no written sample.
//!
//! Optional preamble lines start with `#` (SPEC: the mixing-index weighting is written
//! in every output header); read them with e.g. pandas' `comment='#'`.
//!
//! ```
//! use dem_io::series::SeriesWriter;
//! #[derive(serde::Serialize)]
//! struct Row { step: u64, strain: f64, pressure_over_kn: f64 }
//! let mut w = SeriesWriter::new(Vec::new(), &["weighting = mass"]).unwrap();
//! w.write(&Row { step: 10, strain: 0.1, pressure_over_kn: 2.5e-6 }).unwrap();
//! let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
//! assert_eq!(text, "# weighting = mass\nstep,strain,pressure_over_kn\n10,0.1,2.5e-6\n");
//! ```

use serde::Serialize;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;
use thiserror::Error;

/// What can go wrong writing a series.
#[derive(Debug, Error)]
pub enum SeriesError {
    /// The file could not be opened or written.
    #[error("{path}: {message}")]
    Io {
        /// The path (or `<stream>`).
        path: String,
        /// The system's message.
        message: String,
    },
    /// A row could not be written as CSV (e.g. a nested type in a column).
    #[error("{path}: cannot write a CSV row: {message}")]
    Csv {
        /// The path (or `<stream>`).
        path: String,
        /// The csv crate's message.
        message: String,
    },
}

/// Appends CSV rows, writing the header (from the first row's field names) once.
pub struct SeriesWriter<W: Write> {
    writer: csv::Writer<W>,
    name: String,
}

impl SeriesWriter<File> {
    /// Creates (truncates) `path`, writing the preamble lines as `# ...` comments.
    pub fn create(path: impl AsRef<Path>, preamble: &[&str]) -> Result<Self, SeriesError> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|e| io(path, e))?;
        let mut w = Self::new(file, preamble).map_err(|e| rename(e, path))?;
        w.name = path.display().to_string();
        Ok(w)
    }

    /// Continues `path`: a new or empty file gets the preamble and header, an existing
    /// one only rows (for a run resumed from a checkpoint).
    pub fn append(path: impl AsRef<Path>, preamble: &[&str]) -> Result<Self, SeriesError> {
        let path = path.as_ref();
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| io(path, e))?;
        let empty = file.metadata().map(|m| m.len() == 0).unwrap_or(true);
        let mut w = if empty {
            Self::new(file, preamble)
        } else {
            Ok(Self::without_header(file))
        }
        .map_err(|e| rename(e, path))?;
        w.name = path.display().to_string();
        Ok(w)
    }
}

fn io(path: &Path, e: std::io::Error) -> SeriesError {
    SeriesError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn rename(e: SeriesError, path: &Path) -> SeriesError {
    let p = path.display().to_string();
    match e {
        SeriesError::Io { message, .. } => SeriesError::Io { path: p, message },
        SeriesError::Csv { message, .. } => SeriesError::Csv { path: p, message },
    }
}

impl<W: Write> SeriesWriter<W> {
    /// A writer into `out`: preamble comments now, the header with the first row.
    pub fn new(mut out: W, preamble: &[&str]) -> Result<Self, SeriesError> {
        for line in preamble {
            for l in line.lines() {
                writeln!(out, "# {l}").map_err(|e| SeriesError::Io {
                    path: "<stream>".into(),
                    message: e.to_string(),
                })?;
            }
        }
        Ok(Self {
            writer: csv::WriterBuilder::new().has_headers(true).from_writer(out),
            name: "<stream>".into(),
        })
    }

    /// A writer that writes rows only (the header is already there).
    pub fn without_header(out: W) -> Self {
        Self {
            writer: csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(out),
            name: "<stream>".into(),
        }
    }

    /// Writes one row and flushes it to the operating system.
    pub fn write<T: Serialize>(&mut self, row: &T) -> Result<(), SeriesError> {
        self.writer.serialize(row).map_err(|e| SeriesError::Csv {
            path: self.name.clone(),
            message: e.to_string(),
        })?;
        self.writer.flush().map_err(|e| SeriesError::Io {
            path: self.name.clone(),
            message: e.to_string(),
        })
    }

    /// The inner writer (after a flush).
    pub fn into_inner(self) -> Result<W, SeriesError> {
        let name = self.name;
        self.writer.into_inner().map_err(|e| SeriesError::Io {
            path: name,
            message: e.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Row {
        step: u64,
        strain: f64,
        label: &'static str,
    }

    #[test]
    fn rows_survive_without_close_and_append_skips_header() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("series.csv");
        let mut w = SeriesWriter::create(&p, &["weighting = mass", "tau = -sigma_xz"]).unwrap();
        w.write(&Row {
            step: 1,
            strain: 0.5,
            label: "a",
        })
        .unwrap();
        // read while the writer is still open: the row is there
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(
            text,
            "# weighting = mass\n# tau = -sigma_xz\nstep,strain,label\n1,0.5,a\n"
        );
        std::mem::forget(w); // as if the process died
        let mut w = SeriesWriter::append(&p, &["ignored"]).unwrap();
        w.write(&Row {
            step: 2,
            strain: 1.0,
            label: "b,c",
        })
        .unwrap();
        drop(w);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.ends_with("1,0.5,a\n2,1.0,\"b,c\"\n"), "{text}");
        // append to a new file writes the header
        let q = dir.path().join("new.csv");
        let mut w = SeriesWriter::append(&q, &[]).unwrap();
        w.write(&Row {
            step: 3,
            strain: 0.0,
            label: "",
        })
        .unwrap();
        assert!(
            std::fs::read_to_string(&q)
                .unwrap()
                .starts_with("step,strain,label\n")
        );
    }

    #[test]
    fn bad_rows_and_paths_are_errors() {
        let mut w = SeriesWriter::new(Vec::new(), &[]).unwrap();
        #[derive(Serialize)]
        struct Nested {
            v: std::collections::BTreeMap<String, u32>,
        }
        let mut m = std::collections::BTreeMap::new();
        m.insert("a".to_string(), 1);
        assert!(matches!(
            w.write(&Nested { v: m }),
            Err(SeriesError::Csv { .. })
        ));
        assert!(SeriesWriter::create("/nonexistent/x.csv", &[]).is_err());
    }
}
