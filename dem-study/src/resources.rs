//! The study's memory estimate against what the run may take, checked before anything
//! is allocated: a study too large for the machine is refused with its figures, not
//! killed by the kernel (or aborted by the allocator) halfway through.

use crate::error::{Result, StudyError};
use dem_io::config::{Config, Resources};

/// The memory a run may take: `max_memory` bytes when given (`--max-memory`), else
/// what the machine has available now (Linux's `MemAvailable`; `None` where unknown).
pub fn memory_limit(max_memory: Option<u64>) -> Option<(f64, String)> {
    if let Some(bytes) = max_memory {
        return Some((bytes as f64, "allowed by --max-memory".to_string()));
    }
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kib: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("MemAvailable:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some((
        kib * 1024.0,
        "available on this machine (MemAvailable)".to_string(),
    ))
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
