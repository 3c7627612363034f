//! The study file a command reads: a path, or the embedded default study.

use crate::DEFAULT_STUDY;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The study text, the folder relative paths are taken from, and the study's name.
pub fn read_study(path: Option<&Path>) -> Result<(String, PathBuf, String)> {
    match path {
        None => Ok((
            DEFAULT_STUDY.to_string(),
            PathBuf::from("."),
            "default".into(),
        )),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read the study file {}", p.display()))?;
            let base = p
                .parent()
                .map(Path::to_path_buf)
                .filter(|b| !b.as_os_str().is_empty())
                .unwrap_or_else(|| PathBuf::from("."));
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "study".into());
            Ok((text, base, name))
        }
    }
}
