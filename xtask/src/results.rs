//! The one results file of the benchmarks (`bench/RESULTS.md` by default): each task
//! owns a section between two markers and replaces only its own, so that the file
//! always holds the latest figures of every task and the README can link one place.

use anyhow::{Context, Result};
use std::path::Path;

/// What the file starts with when a task creates it.
const HEADER: &str = "# Benchmark results\n\nWritten by `cargo xtask` tasks (each replaces its own section when run with `--out`); the machine and the date are in each section.\n";

/// `text` with the section `name` set to `body` (appended when it is not there yet).
pub fn with_section(text: &str, name: &str, body: &str) -> String {
    let begin = format!("<!-- {name}: begin -->");
    let end = format!("<!-- {name}: end -->");
    let section = format!("{begin}\n{}\n{end}", body.trim_end());
    match (text.find(&begin), text.find(&end)) {
        (Some(b), Some(e)) if e > b => {
            format!("{}{section}{}", &text[..b], &text[e + end.len()..])
        }
        _ => {
            let base = if text.trim().is_empty() {
                HEADER.to_string()
            } else {
                text.trim_end().to_string() + "\n"
            };
            format!("{base}\n{section}\n")
        }
    }
}

/// Replaces (or adds) the section `name` of the results file at `path` with `body`.
pub fn write_section(path: &Path, name: &str, body: &str) -> Result<()> {
    let old = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(e).with_context(|| format!("could not read {}", path.display())),
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("could not create {}", dir.display()))?;
    }
    std::fs::write(path, with_section(&old, name, body))
        .with_context(|| format!("could not write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_section_is_added_then_replaced_alone() {
        let one = with_section("", "a", "first");
        assert!(one.starts_with("# Benchmark results"));
        assert!(one.contains("<!-- a: begin -->\nfirst\n<!-- a: end -->"));
        let two = with_section(&one, "b", "other");
        let three = with_section(&two, "a", "second\n");
        assert!(three.contains("<!-- a: begin -->\nsecond\n<!-- a: end -->"));
        assert!(!three.contains("first"));
        assert!(three.contains("<!-- b: begin -->\nother\n<!-- b: end -->"));
        // the section keeps its place
        assert!(three.find("a: begin") < three.find("b: begin"));
    }
}
