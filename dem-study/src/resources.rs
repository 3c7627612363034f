//! The study's memory estimate against what the run may take, checked before anything
//! is allocated: a study too large for the machine is refused with its figures, not
//! killed by the kernel (or aborted by the allocator) halfway through.

use crate::error::{Result, StudyError};
use dem_io::config::{Config, Resources};

/// The memory a run may take: the smallest of `max_memory` bytes when given
/// (`--max-memory`), what the machine has available now (Linux's `MemAvailable`, when
/// `--max-memory` is not given) and the address space the process may still map (its
/// `RLIMIT_AS`, e.g. `ulimit -v`, less what it maps already: an allocation beyond it
/// fails whatever `--max-memory` says). `None` where none is known.
pub fn memory_limit(max_memory: Option<u64>) -> Option<(f64, String)> {
    let asked = match max_memory {
        Some(bytes) => Some((bytes as f64, "allowed by --max-memory".to_string())),
        None => {
            mem_available().map(|b| (b, "available on this machine (MemAvailable)".to_string()))
        }
    };
    let address_space = address_space_left().map(|(left, limit)| {
        (
            left,
            format!(
                "of address space left to this process under its limit of {} (RLIMIT_AS: raise it with ulimit -v)",
                dem_io::config::resources::human_bytes(limit)
            ),
        )
    });
    match (asked, address_space) {
        (Some(a), Some(b)) => Some(if b.0 < a.0 { b } else { a }),
        (a, b) => a.or(b),
    }
}

/// Linux's `MemAvailable` in bytes.
fn mem_available() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kib: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("MemAvailable:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kib * 1024.0)
}

/// The soft `RLIMIT_AS` of this process in bytes (`None`: unlimited or unknown), read
/// from `/proc/self/limits` (the workspace has no `libc` dependency and no `unsafe`).
fn address_space_limit() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    parse_address_space_limit(&text)
}

/// The soft limit of the `Max address space` line of a `/proc/PID/limits` text.
fn parse_address_space_limit(text: &str) -> Option<f64> {
    let rest = text
        .lines()
        .find_map(|l| l.strip_prefix("Max address space"))?;
    let soft = rest.split_whitespace().next()?;
    soft.parse::<f64>().ok()
}

/// The address space this process may still map, and its limit, in bytes: the soft
/// `RLIMIT_AS` less the current `VmSize` (`None` without a limit).
fn address_space_left() -> Option<(f64, f64)> {
    let limit = address_space_limit()?;
    let mapped = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|t| {
            t.lines()
                .find_map(|l| l.strip_prefix("VmSize:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        })
        .map_or(0.0, |kib| kib * 1024.0);
    Some(((limit - mapped).max(0.0), limit))
}

/// The estimate of the study's largest run: its box, or the largest of its sweep.
pub fn largest_run(config: &Config) -> Resources {
    std::iter::once(config.cell.length)
        .chain(config.sweep.box_lengths.iter().copied())
        .map(|l| Resources::of_box(config, l))
        .fold(
            Resources::of(config),
            |a, b| if b.bytes > a.bytes { b } else { a },
        )
}

/// Refuses a study whose estimate exceeds the memory limit ([`memory_limit`]).
pub fn check_memory(config: &Config, max_memory: Option<u64>) -> Result<()> {
    let Some((limit, source_of_limit)) = memory_limit(max_memory) else {
        return Ok(());
    };
    let need = largest_run(config);
    if need.bytes > limit {
        return Err(StudyError::TooLarge {
            needed: need.bytes,
            grains: need.grains,
            cubes: need.mixing_cubes,
            limit,
            source_of_limit,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_address_space_limit_is_read_from_proc_limits() {
        let limited = "Limit                     Soft Limit           Hard Limit           Units\n\
                       Max cpu time              unlimited            unlimited            seconds\n\
                       Max address space         2048000000           unlimited            bytes\n";
        assert_eq!(parse_address_space_limit(limited), Some(2_048_000_000.0));
        let unlimited =
            "Max address space         unlimited            unlimited            bytes\n";
        assert_eq!(parse_address_space_limit(unlimited), None);
        assert_eq!(parse_address_space_limit(""), None);
    }

    #[test]
    fn the_default_study_fits_and_a_huge_box_is_refused_with_its_figures() {
        let config = Config::default();
        let need = largest_run(&config);
        // 13147 grains at about a kilobyte each: well under a gigabyte
        assert!((13_000.0..13_300.0).contains(&need.grains), "{need:?}");
        assert!(check_memory(&config, Some(1 << 30)).is_ok());
        let mut big = config.clone();
        big.cell.length = 2000.0;
        let e = check_memory(&big, Some(1 << 30)).unwrap_err().to_string();
        assert!(
            e.contains("more than the 1.000 GiB allowed by --max-memory"),
            "{e}"
        );
        assert!(e.contains("grains"), "{e}");
        // a sweep's largest box counts
        let mut sweep = Config::default();
        sweep.sweep.box_lengths = vec![54.241, 2000.0];
        assert!(check_memory(&sweep, Some(1 << 30)).is_err());
    }
}
