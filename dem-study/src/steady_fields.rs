//! The steady coarse-grained fields of a run: the profiles of `fields.csv` in the
//! steady window averaged point by point into `fields-steady.csv`, with the shear band
//! measured on the averaged shear rate ([`dem_analysis::shear_band_of`]).

use anyhow::{Context, Result, bail};
use dem_analysis::ShearBand;
use std::path::Path;

/// Name of the steady fields file in the run folder.
pub const STEADY_FIELDS_FILE: &str = "fields-steady.csv";

/// The fields of `fields.csv` averaged over the samples of a strain window.
#[derive(Debug, Clone, PartialEq)]
pub struct SteadyFields {
    /// The columns (those of `fields.csv` after `step` and `strain`).
    pub columns: Vec<String>,
    /// One row per grid point: each column's mean over the samples where it is
    /// defined (`None`: defined in none).
    pub rows: Vec<Vec<Option<f64>>>,
    /// Profiles averaged.
    pub samples: usize,
    /// The strain window `[from, to]` of the samples averaged.
    pub window: [f64; 2],
    /// The shear band of the averaged shear rate.
    pub band: Option<ShearBand>,
}

impl SteadyFields {
    /// The values of column `name` at every grid point.
    pub fn column(&self, name: &str) -> Option<Vec<Option<f64>>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

/// Reads `path` (`fields.csv`) and averages its profiles with strain `≥ from`; `None`
/// if the file is absent or holds no such profile.
pub(crate) fn read_steady(path: &Path, from: f64) -> Result<Option<SteadyFields>> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(None);
    };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#') && !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Ok(None);
    };
    let header: Vec<&str> = header.split(',').collect();
    if header.len() < 3 || header[0] != "step" || header[1] != "strain" {
        bail!(
            "{}: the header must begin with step,strain: {}",
            path.display(),
            header.join(",")
        );
    }
    let columns: Vec<String> = header[2..].iter().map(|c| c.to_string()).collect();
    let width = columns.len();
    let mut sums: Vec<Vec<(f64, u64)>> = Vec::new();
    let (mut samples, mut point, mut current) = (0usize, 0usize, None::<u64>);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (number, line) in lines {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != width + 2 {
            bail!(
                "{} line {}: {} values, the header has {}",
                path.display(),
                number + 1,
                cells.len(),
                width + 2
            );
        }
        let at = |what: &str| format!("{} line {}: {what}", path.display(), number + 1);
        let step: u64 = cells[0].parse().with_context(|| at("bad step"))?;
        let strain: f64 = cells[1].parse().with_context(|| at("bad strain"))?;
        if strain < from {
            continue;
        }
        if current != Some(step) {
            current = Some(step);
            samples += 1;
            point = 0;
            lo = lo.min(strain);
            hi = hi.max(strain);
        }
        if sums.len() <= point {
            sums.push(vec![(0.0, 0); width]);
        }
        for (k, cell) in cells[2..].iter().enumerate() {
            if cell.is_empty() {
                continue;
            }
            let v: f64 = cell
                .parse()
                .with_context(|| at(&format!("bad value in column {}", columns[k])))?;
            sums[point][k].0 += v;
            sums[point][k].1 += 1;
        }
        point += 1;
    }
    if samples == 0 {
        return Ok(None);
    }
    let rows: Vec<Vec<Option<f64>>> = sums
        .iter()
        .map(|r| {
            r.iter()
                .map(|&(s, n)| (n > 0).then(|| s / n as f64))
                .collect()
        })
        .collect();
    let mut fields = SteadyFields {
        columns,
        rows,
        samples,
        window: [lo, hi],
        band: None,
    };
    if let (Some(z), Some(rates)) = (fields.column("z"), fields.column("shear_rate")) {
        let z: Vec<f64> = z.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect();
        fields.band = dem_analysis::shear_band_of(&z, &rates);
    }
    Ok(Some(fields))
}

/// Writes the averaged fields as `fields-steady.csv` in `dir`.
pub(crate) fn write_steady(dir: &Path, fields: &SteadyFields) -> Result<()> {
    let mut text = format!(
        "# dem coarse-grained fields along z averaged point by point over {} profiles in the strain window [{:.4}, {:.4}] (the columns of fields.csv)\n",
        fields.samples, fields.window[0], fields.window[1]
    );
    if let Some(b) = &fields.band {
        text.push_str(&format!(
            "# shear band (|d vx/dz| >= half its peak {:.6e} at z = {:.4}): width {:.4} between z = {:.4} and {:.4}\n",
            b.peak_rate, b.peak_z, b.width, b.lower, b.upper
        ));
    }
    text.push_str(&fields.columns.join(","));
    text.push('\n');
    for row in &fields.rows {
        let cells: Vec<String> = row
            .iter()
            .map(|v| v.map(|v| format!("{v:?}")).unwrap_or_default())
            .collect();
        text.push_str(&cells.join(","));
        text.push('\n');
    }
    let path = dir.join(STEADY_FIELDS_FILE);
    dem_io::atomic::write_atomically(&path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two profiles in the window and one before it: the mean of the two, a column
    /// missing in one sample averaged over the other, and the band of the mean rate.
    #[test]
    fn profiles_in_the_window_are_averaged_point_by_point() {
        let dir = std::env::temp_dir().join(format!("dem-steady-fields-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("fields.csv");
        std::fs::write(
            &path,
            "# preamble\nstep,strain,z,vx,shear_rate\n\
             0,0.0,0.5,100.0,100.0\n0,0.0,1.5,100.0,100.0\n0,0.0,2.5,100.0,100.0\n\
             10,1.0,0.5,0.0,0.0\n10,1.0,1.5,1.0,2.0\n10,1.0,2.5,2.0,0.0\n\
             20,2.0,0.5,,0.0\n20,2.0,1.5,3.0,4.0\n20,2.0,2.5,4.0,0.0\n",
        )
        .unwrap();
        let f = read_steady(&path, 0.5)
            .unwrap()
            .expect("profiles in the window");
        assert_eq!(f.samples, 2);
        assert_eq!(f.window, [1.0, 2.0]);
        assert_eq!(
            f.column("vx").unwrap(),
            vec![Some(0.0), Some(2.0), Some(3.0)]
        );
        let band = f.band.expect("a band");
        // the rate is 3 at z = 1.5 and 0 at 0.5 and 2.5: half of it is crossed at 1.0
        // and 2.0
        assert!((band.width - 1.0).abs() < 1e-12, "{band:?}");
        assert!((band.lower - 1.0).abs() < 1e-12 && (band.upper - 2.0).abs() < 1e-12);
        write_steady(&dir, &f).unwrap();
        let text = std::fs::read_to_string(dir.join(STEADY_FIELDS_FILE)).unwrap();
        assert!(text.contains("z,vx,shear_rate\n0.5,0.0,0.0\n"), "{text}");
        assert!(
            read_steady(&path, 5.0).unwrap().is_none(),
            "no profile that late"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
