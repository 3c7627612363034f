//! The study file a command reads: a path, or the embedded default study.

use crate::DEFAULT_STUDY;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The study file at `path`, or the embedded default study.
pub fn read_study(path: Option<&Path>) -> Result<Study> {
    match path {
        None => Ok(Study {
            text: DEFAULT_STUDY.to_string(),
            base: PathBuf::from("."),
            name: "default".into(),
            origin: "default".into(),
        }),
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
            Ok(Study {
                text,
                base,
                name,
                origin: p.display().to_string(),
            })
        }
    }
}

/// A study file read from the command line.
pub struct Study {
    /// Its text.
    pub text: String,
    /// The folder its relative paths start from.
    pub base: PathBuf,
    /// Its name (the file stem; `default` for the embedded study): the default run folder.
    pub name: String,
    /// Where its messages say it is: the path as given (`default` for the embedded one).
    pub origin: String,
}

/// A size in bytes from the command line: a number with an optional unit, `K`, `M`,
/// `G`, `T` (powers of 1024, with or without `iB`/`B`), e.g. `512M`, `2G`, `1.5GiB`.
pub fn parse_bytes(text: &str) -> std::result::Result<u64, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == 'E' || c == '+'))
        .unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let value: f64 = number.parse().map_err(|_| {
        format!("{text:?}: not a size; give bytes or a number with K, M, G or T (e.g. 2G)")
    })?;
    let scale = match unit.trim().trim_end_matches('B').trim_end_matches('i') {
        "" => 1.0,
        "K" | "k" => 1024.0,
        "M" | "m" => 1024.0 * 1024.0,
        "G" | "g" => 1024.0 * 1024.0 * 1024.0,
        "T" | "t" => 1024.0_f64.powi(4),
        other => {
            return Err(format!(
                "{text:?}: unknown unit {other:?}; allowed: K, M, G, T (powers of 1024)"
            ));
        }
    };
    let bytes = value * scale;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!("{text:?}: must be at least 1 byte and finite"));
    }
    Ok(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::parse_bytes;

    #[test]
    fn sizes_read_with_their_units_and_bad_ones_say_why() {
        assert_eq!(parse_bytes("4096"), Ok(4096));
        assert_eq!(parse_bytes("512M"), Ok(512 << 20));
        assert_eq!(parse_bytes("2G"), Ok(2 << 30));
        assert_eq!(parse_bytes("1.5GiB"), Ok(3 << 29));
        assert_eq!(parse_bytes("1kB"), Ok(1024));
        assert!(parse_bytes("two").unwrap_err().contains("not a size"));
        assert!(parse_bytes("3X").unwrap_err().contains("unknown unit"));
        assert!(parse_bytes("0").unwrap_err().contains("at least 1 byte"));
    }
}
