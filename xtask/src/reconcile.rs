//! `cargo xtask reconcile`: the paper's steady values `P ≈ 180 (γ̇ t_col)²` and
//! `σ_xz ≈ 62 (γ̇ t_col)²` against the committed runs, one hypothesis per column
//! (issue 26): (a) the paper's P has the streaming kinetic term of the total velocity;
//! (b) its t_col is another grain type's; (c) its volume fraction is the bulk's,
//! between the walls' depleted layers; (d) only larger strains reach its values. Each
//! is an analysis of a run folder's `thermo.csv`, `fields.csv` and `run.json`; nothing
//! is run.

use anyhow::{Context, Result, bail};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The paper's relaxation rate `t_col/τ_r` (SPEC "Relaxation").
const PAPER_RELAXATION_RATE: f64 = 2e-6;

/// The paper's Bagnold prefactors for `P/k_n` and `τ/k_n` (SPEC "Bagnold scaling").
const PAPER_PRESSURE: f64 = 180.0;
const PAPER_SHEAR: f64 = 62.0;

/// One run's window means.
struct Window {
    name: String,
    rate: f64,
    from: f64,
    to: f64,
    pressure: f64,
    kinetic: f64,
    streaming: f64,
    shear: f64,
    first_half: f64,
    second_half: f64,
    /// Volume fraction of the middle half of the gap and of the layers within
    /// [`WALL_LAYER`] of the walls, from `fields.csv` over the window (None without it).
    bulk: Option<(f64, f64)>,
}

/// The thickness of the layers along the walls whose volume fraction (c) reports.
const WALL_LAYER: f64 = 3.0;

/// The nominal volume fraction of every run here (the paper's).
const NOMINAL_PHI: f64 = 0.6;

/// The mean coarse-grained volume fraction over the window `[from, ∞)` of the profiles
/// in `fields.csv`: of the middle half of the gap, and within [`WALL_LAYER`] of the walls.
fn bulk_fraction(dir: &Path, from: f64, gap: f64) -> Result<Option<(f64, f64)>> {
    let path = dir.join("fields.csv");
    if !path.is_file() {
        return Ok(None);
    }
    let rows = read_series(&path)?;
    let inside = rows.iter().filter(|r| r["strain"] >= from);
    let (mut bulk, mut nb, mut wall, mut nw) = (0.0, 0usize, 0.0, 0usize);
    for r in inside {
        let (z, phi) = (r["z"], r["volume_fraction"]);
        if (0.25 * gap..=0.75 * gap).contains(&z) {
            bulk += phi;
            nb += 1;
        } else if z < WALL_LAYER || z > gap - WALL_LAYER {
            wall += phi;
            nw += 1;
        }
    }
    Ok((nb > 0 && nw > 0).then(|| (bulk / nb as f64, wall / nw as f64)))
}

/// The columns of a series file by name (also for `compare`), rows of numbers (comment lines skipped).
pub(crate) fn read_series(path: &Path) -> Result<Vec<HashMap<String, f64>>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines
        .next()
        .with_context(|| format!("{}: no header", path.display()))?
        .split(',')
        .map(String::from)
        .collect();
    Ok(lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(|v| v.parse::<f64>().unwrap_or(f64::NAN)))
                .collect()
        })
        .collect())
}

/// The mean of `f` over `rows`.
fn mean(rows: &[&HashMap<String, f64>], f: impl Fn(&HashMap<String, f64>) -> f64) -> f64 {
    rows.iter().map(|r| f(r)).sum::<f64>() / rows.len().max(1) as f64
}

/// The window means of the last `window` strain units of run folder `dir`.
fn window_of(dir: &Path, window: f64) -> Result<Window> {
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).context("run.json")?)?;
    let number = |key: &str| {
        info[key]
            .as_f64()
            .with_context(|| format!("{}: run.json has no {key}", dir.display()))
    };
    let rate = number("strain_rate_tcol")?;
    let length = number("box_length")?;
    let kn = crate::compare::study_of(dir)?.normal_stiffness();
    let rows = read_series(&dir.join("thermo.csv"))?;
    let Some(last) = rows.last().map(|r| r["strain"]) else {
        bail!("{}: thermo.csv has no rows", dir.display());
    };
    let from = (last - window).max(last / 2.0);
    let inside: Vec<&HashMap<String, f64>> = rows.iter().filter(|r| r["strain"] >= from).collect();
    let middle = 0.5 * (from + last);
    let halves = |upper: bool| -> Vec<&HashMap<String, f64>> {
        inside
            .iter()
            .copied()
            .filter(|r| (r["strain"] >= middle) == upper)
            .collect()
    };
    let volume = length.powi(3);
    let bulk = bulk_fraction(dir, from, length)?;
    Ok(Window {
        name: name_of(dir),
        rate,
        from,
        to: last,
        pressure: mean(&inside, |r| r["P_kn"]),
        kinetic: mean(&inside, |r| r["Pkin_kn"]),
        // (2/3) K / V with the total velocities, as LAMMPS's default pressure counts it
        streaming: mean(&inside, |r| 2.0 * r["ke_trans"] / (3.0 * volume * kn)),
        shear: mean(&inside, |r| -r["sxz_kn"]),
        first_half: mean(&halves(false), |r| r["P_kn"]),
        second_half: mean(&halves(true), |r| r["P_kn"]),
        bulk,
    })
}

/// The paper's grain type (SPEC Table I) whose t_col, `sqrt(m/(d k_n))` in units of
/// type 1's, is closest to `ratio`, with that t_col.
fn nearest_type(ratio: f64) -> (u32, f64) {
    dem_core::Powder::paper()
        .types
        .iter()
        .map(|t| (t.id, (t.mass / t.diameter).sqrt()))
        .min_by(|a, b| (a.1 - ratio).abs().total_cmp(&(b.1 - ratio).abs()))
        .unwrap_or((1, 1.0))
}

/// Runs the task.
pub fn run(args: &[String]) -> Result<()> {
    let mut dirs: Vec<PathBuf> = Vec::new();
    let mut window = 100.0;
    let mut out: Option<PathBuf> = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--window" => {
                window = it
                    .next()
                    .context("--window takes a strain")?
                    .parse()
                    .context("--window takes a number")?
            }
            "--out" => out = Some(it.next().context("--out takes a file")?.into()),
            _ => dirs.push(a.into()),
        }
    }
    if dirs.is_empty() {
        dirs = [
            "studies/results/rate-2.4e-2-half-space",
            "studies/results/rate-2.4e-2-131420-half-space",
            "studies/results/rate-7.6e-3-half-space",
            "studies/results/rate-7.6e-3",
            "studies/results/rate-2.4e-3",
            "studies/results/volume-2.4e-3",
        ]
        .iter()
        .map(PathBuf::from)
        .filter(|d| d.join("thermo.csv").is_file())
        .collect();
    }
    let windows: Vec<Window> = dirs
        .iter()
        .map(|d| window_of(d, window))
        .collect::<Result<_>>()?;
    let mut md = String::new();
    writeln!(
        md,
        "# The paper's steady values against the committed runs (`cargo xtask reconcile`)\n"
    )?;
    writeln!(
        md,
        "The paper: `P/k_n = {PAPER_PRESSURE} (γ̇ t_col)²`, `τ/k_n = {PAPER_SHEAR} (γ̇ t_col)²` (τ/P = {:.2}). Means over the last {window} strain units of each run (at most its second half); P is dem's (contacts plus the peculiar kinetic part).\n",
        PAPER_SHEAR / PAPER_PRESSURE
    )?;
    writeln!(
        md,
        "| run | γ̇ t_col | γ window | P/k_n | τ/k_n | τ/P | P / paper | τ / paper | (a) P + streaming | (a) / paper | (a) τ/P | (b) t_col ratio for P | nearest type | (c) φ bulk, near walls | (c) nominal φ for a bulk 0.6 | (d) P, 1st → 2nd half |"
    )?;
    writeln!(
        md,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    )?;
    for w in &windows {
        let x2 = w.rate * w.rate;
        let with_streaming = w.pressure - w.kinetic + w.streaming;
        // a paper t_col of f times type 1's labels this physical rate f X, where the
        // paper has P = A (f X)²: the f that would make the two agree
        let ratio = (w.pressure / (PAPER_PRESSURE * x2)).sqrt();
        let nearest = if ratio < 1.0 {
            "none (f < 1)".to_string()
        } else {
            let (ty, type_ratio) = nearest_type(ratio);
            format!("{ty} ({type_ratio:.2})")
        };
        let (bulk, nominal) = match w.bulk {
            Some((b, near)) => (
                format!("{b:.3}, {near:.3}"),
                format!("{:.3}", NOMINAL_PHI * NOMINAL_PHI / b),
            ),
            None => ("(no fields.csv)".to_string(), "—".to_string()),
        };
        writeln!(
            md,
            "| {} | {:.1e} | {:.0}–{:.0} | {:.3e} | {:.3e} | {:.3} | {:.3} | {:.3} | {:.3e} | {:.3} | {:.3} | {:.2} | {nearest} | {bulk} | {nominal} | {:.3e} → {:.3e} |",
            w.name,
            w.rate,
            w.from,
            w.to,
            w.pressure,
            w.shear,
            w.shear / w.pressure,
            w.pressure / (PAPER_PRESSURE * x2),
            w.shear / (PAPER_SHEAR * x2),
            with_streaming,
            with_streaming / (PAPER_PRESSURE * x2),
            w.shear / with_streaming,
            ratio,
            w.first_half,
            w.second_half,
        )?;
    }
    writeln!(
        md,
        "\nColumns: (a) adds the kinetic pressure of the total velocities, `(2/3) K_trans / V` (LAMMPS's default `press`), in place of the peculiar one; it adds nothing to τ. (b) is the factor f that the paper's t_col would have to be of type 1's for `P = 180 (f γ̇ t_col)²` to hold, and the grain type whose `sqrt(m/d)` is nearest (every type's is ≥ 1, so an f below 1 has none; a t_col of another type also leaves τ/P as it is). (c) is the coarse-grained volume fraction (`fields.csv`, the window's profiles) of the middle half of the gap and of the layers within 3 d of the walls, where grain centres cannot reach: the bulk is denser than the nominal 0.6 (N V / L³), so the reading that the paper's 0.6 is the bulk's puts its nominal fraction at the value given, below 0.6, and a looser packing has a lower pressure at a given rate; this reading moves P away from the paper's, not toward it. (d) compares the two halves of the window: a P that still rises toward the paper's value would favour longer runs."
    )?;
    relaxations(&mut md)?;
    print!("{md}");
    if let Some(path) = out {
        std::fs::write(&path, &md).with_context(|| format!("{}", path.display()))?;
        println!("written to {}", path.display());
    }
    Ok(())
}

/// The relaxations' fits (`summary.json` of each relaxation campaign of `cargo xtask
/// reproduce --campaign` that has one; a relaxation still running is listed with its status) against the paper's
/// `t_col/τ_r ≈ 2e-6`.
fn relaxations(md: &mut String) -> Result<()> {
    writeln!(
        md,
        "\n## Relaxation: the shear switched off from a steady state\n\nThe paper: `P(t) ~ exp(−t/τ_r)` with `t_col/τ_r ≈ {PAPER_RELAXATION_RATE:.0e}`, which it reads as the critical strain rate below which the flow is quasistatic and the pressure zero.\n"
    )?;
    writeln!(
        md,
        "| relaxation | of | steps | P/k_n at the first sample → last | t_col/τ_r (fit) | / paper | status |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|")?;
    let relaxations = crate::reproduce::CAMPAIGNS
        .iter()
        .filter_map(|c| Some((c.dir, c.relaxes?)));
    for (dir, of) in relaxations {
        let (dir, of) = (Path::new(dir), name_of(Path::new(of)));
        let Ok(run) = std::fs::read_to_string(dir.join("run.json")) else {
            writeln!(
                md,
                "| {} | {of} | — | — | — | — | not started |",
                name_of(dir)
            )?;
            continue;
        };
        let run: serde_json::Value =
            serde_json::from_str(&run).with_context(|| format!("{}: run.json", dir.display()))?;
        let status = run["status"].as_str().unwrap_or("?").to_string();
        let steps = run["step"].as_u64().unwrap_or(0);
        let series = read_series(&dir.join("relax.csv")).unwrap_or_default();
        let first_last = match (series.first(), series.last()) {
            (Some(a), Some(b)) => format!(
                "{:.3e} → {:.3e}",
                a.get("P_kn").copied().unwrap_or(f64::NAN),
                b.get("P_kn").copied().unwrap_or(f64::NAN)
            ),
            _ => "—".to_string(),
        };
        let fit = std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| {
                let r = &v["relaxation"];
                Some((r["rate_tcol"].as_f64()?, r["rate_tcol_error"].as_f64()?))
            });
        let (rate, ratio) = match fit {
            Some((k, e)) => (
                format!("{k:.3e} ± {e:.1e}"),
                format!("{:.0}", k / PAPER_RELAXATION_RATE),
            ),
            None => ("(no fit yet)".to_string(), "—".to_string()),
        };
        writeln!(
            md,
            "| {} | {of} | {steps} | {first_last} | {rate} | {ratio} | {status} |",
            name_of(dir)
        )?;
    }
    writeln!(
        md,
        "\nThe fit is over the whole series from the first sample; the first few hundred t_col hold a faster drop (the collisional part of P), so the exponential is a compromise there."
    )?;
    Ok(())
}

/// A run folder's name (its path when it has none).
fn name_of(dir: &Path) -> String {
    dir.file_name().map_or_else(
        || dir.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}
