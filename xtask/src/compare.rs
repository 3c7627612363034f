//! `cargo xtask compare`: the paper's comparative figures from committed run folders
//! (issue 26): P/k_n and τ/k_n against γ for each run, ⟨δΘ⟩ against γ in the z-planes
//! 0 and 27, the velocity profile v_x/v_aff against z/L over each run's last window
//! and, for the longest constant-volume run, at strains 1, 10, 100, 1000 and its last
//! (the paper's Fig. configs, from `profiles.csv`),
//! and the window's P and τ against γ̇ t_col (log-log) with the paper's Bagnold lines
//! `180 (γ̇ t_col)²` and `62 (γ̇ t_col)²`; for a rate run in boxes of several sizes,
//! P/k_n against γ and the last window's profile per box (the paper's Fig. L, zvxL).
//! Each run is labelled by its folder, rate and state: "steady" or "not steady" (as
//! its `summary.json` calls its last window) once finished, else "paused", "running"
//! or "ended by a blow-up".

use crate::reconcile::read_series;
use anyhow::{Context, Result};
use dem_io::config::{Config, TopWallControl};
use dem_io::plot::{Series, line_chart};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

type Row = HashMap<String, f64>;

/// One run folder's series.
struct Run {
    label: String,
    rate: f64,
    /// Grains in the box.
    grains: u64,
    /// Whether the top wall held a pressure (such a run is left out of the rate figure,
    /// whose Bagnold lines are the paper's constant-volume ones).
    pressure_held: bool,
    thermo: Vec<Row>,
    mixing: Vec<Row>,
    profiles: Vec<Row>,
}

fn load(dir: &Path) -> Result<Run> {
    let info: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("run.json"))
            .with_context(|| format!("{}/run.json", dir.display()))?,
    )?;
    let rate = info["strain_rate_tcol"].as_f64().unwrap_or(f64::NAN);
    let name = dir.file_name().map_or_else(
        || dir.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let optional = |file: &str| -> Result<Vec<Row>> {
        let path = dir.join(file);
        if path.is_file() {
            read_series(&path)
        } else {
            Ok(Vec::new())
        }
    };
    let pressure_held = study_of(dir)?.walls.top == TopWallControl::Pressure;
    let steady = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|s| s["steady_state"]["steadiness"]["steady"].as_bool());
    let state = match (info["status"].as_str(), steady) {
        (Some("finished"), Some(true)) => "steady",
        (Some("finished"), _) => "not steady",
        (Some("blew-up"), _) => "ended by a blow-up",
        (Some("stopped"), _) => "paused",
        _ => "running",
    };
    Ok(Run {
        label: format!("{name} (γ̇ t_col = {rate:.1e}, {state})"),
        rate,
        grains: info["grains"].as_u64().unwrap_or(0),
        pressure_held,
        thermo: read_series(&dir.join("thermo.csv"))?,
        mixing: optional("mixing.csv")?,
        profiles: optional("profiles.csv")?,
    })
}

/// The study a run folder was run with (its `study.toml`).
pub(crate) fn study_of(dir: &Path) -> Result<Config> {
    let path = dir.join("study.toml");
    let text = std::fs::read_to_string(&path).with_context(|| format!("{}", path.display()))?;
    Config::from_toml_str(&text).with_context(|| format!("{}", path.display()))
}

/// The velocity profile `(v_x/v_aff, z/L)` of the samples with `from ≤ γ ≤ to`,
/// each layer's velocities weighted by its grain samples.
fn profile_between(profiles: &[Row], from: f64, to: f64) -> Vec<(f64, f64)> {
    let mut layers: Vec<(f64, f64, f64)> = Vec::new();
    for p in profiles
        .iter()
        .filter(|p| p["strain"] >= from && p["strain"] <= to)
    {
        let (z, v, n) = (p["z_over_L"], p["vx_over_vaff"], p["samples"]);
        match layers.iter_mut().find(|l| l.0 == z) {
            Some(l) => {
                l.1 += v * n;
                l.2 += n;
            }
            None => layers.push((z, v * n, n)),
        }
    }
    layers.sort_by(|a, b| a.0.total_cmp(&b.0));
    layers
        .into_iter()
        .filter(|l| l.2 > 0.0)
        .map(|(z, v, n)| (v / n, z))
        .collect()
}

fn last_strain(rows: &[Row]) -> f64 {
    rows.last().map_or(0.0, |r| r["strain"])
}

/// Runs the task.
pub fn run(args: &[String]) -> Result<()> {
    let mut dirs: Vec<PathBuf> = Vec::new();
    let mut out = PathBuf::from("studies/results/compare");
    let mut window: f64 = 100.0;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = it.next().context("--out takes a folder")?.into(),
            "--window" => {
                window = it
                    .next()
                    .context("--window takes a strain")?
                    .parse()
                    .context("--window takes a number")?
            }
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
            "studies/results/pressure-2.4e-3",
        ]
        .iter()
        .map(PathBuf::from)
        .filter(|d| d.join("thermo.csv").is_file())
        .collect();
    }
    let runs: Vec<Run> = dirs.iter().map(|d| load(d)).collect::<Result<_>>()?;
    std::fs::create_dir_all(&out)?;
    let pick = |rows: &[Row], x: &str, y: &str, scale: f64| -> Vec<(f64, f64)> {
        rows.iter().map(|r| (r[x], r[y] * scale)).collect()
    };
    let line = |name: String, points: Vec<(f64, f64)>| Series {
        name,
        points,
        markers: false,
    };
    let mut written = Vec::new();
    let mut chart = |file: &str, title: &str, x: &str, y: &str, series: &[Series]| -> Result<()> {
        let path = out.join(file);
        line_chart(&path, title, x, y, series)?;
        written.push(path);
        Ok(())
    };
    let pressure: Vec<Series> = runs
        .iter()
        .map(|r| line(r.label.clone(), pick(&r.thermo, "strain", "P_kn", 1.0)))
        .collect();
    chart(
        "pressure.png",
        "P/k_n against strain",
        "shear strain γ",
        "P / k_n",
        &pressure,
    )?;
    let shear: Vec<Series> = runs
        .iter()
        .map(|r| line(r.label.clone(), pick(&r.thermo, "strain", "sxz_kn", -1.0)))
        .collect();
    chart(
        "shear_stress.png",
        "τ/k_n = −σ_xz/k_n against strain",
        "shear strain γ",
        "τ / k_n",
        &shear,
    )?;
    for plane in [0.0, 27.0] {
        let series: Vec<Series> = runs
            .iter()
            .map(|r| {
                let rows: Vec<Row> = r
                    .mixing
                    .iter()
                    .filter(|m| m["plane_z"] == plane)
                    .cloned()
                    .collect();
                line(r.label.clone(), pick(&rows, "strain", "delta_theta", 1.0))
            })
            .collect();
        chart(
            &format!("mixing_z{plane}.png"),
            &format!("⟨δΘ⟩ in the z-plane {plane} against strain"),
            "shear strain γ",
            "⟨δΘ⟩",
            &series,
        )?;
    }
    // the velocity profile over each run's last window, weighted by grain samples
    let last_profile = |r: &Run, name: String| {
        let to = last_strain(&r.profiles);
        let from = to - window.min(0.5 * to);
        Series {
            name: format!("{name}, γ ≥ {from:.0}"),
            points: profile_between(&r.profiles, from, to),
            markers: true,
        }
    };
    let profiles: Vec<Series> = runs
        .iter()
        .map(|r| last_profile(r, r.label.clone()))
        .collect();
    chart(
        "profiles.png",
        "v_x/v_aff against z/L over each run's last window",
        "v_x / v_aff",
        "z / L",
        &profiles,
    )?;
    // the paper's Fig. configs: how the profile of the longest constant-volume run
    // develops, over windows of a tenth of a decade of strain ending at each mark
    if let Some(long) = runs
        .iter()
        .filter(|r| !r.pressure_held && !r.profiles.is_empty())
        .max_by(|a, b| last_strain(&a.profiles).total_cmp(&last_strain(&b.profiles)))
    {
        let last = last_strain(&long.profiles);
        let marks: Vec<f64> = [1.0, 10.0, 100.0, 1000.0]
            .into_iter()
            .filter(|&g| g < 0.8 * last)
            .chain([last])
            .collect();
        let series: Vec<Series> = marks
            .iter()
            .map(|&to| {
                let from = to * 10f64.powf(-0.1);
                Series {
                    name: format!("γ in [{from:.3}, {to:.3}]"),
                    points: profile_between(&long.profiles, from, to),
                    markers: true,
                }
            })
            .filter(|s| !s.points.is_empty())
            .collect();
        chart(
            "profiles_at_strains.png",
            &format!("v_x/v_aff against z/L as the shear goes on: {}", long.label),
            "v_x / v_aff",
            "z / L",
            &series,
        )?;
    }
    // the paper's Fig. L and zvxL: a rate run in boxes of several sizes
    let mut rates: Vec<f64> = runs.iter().map(|r| r.rate).collect();
    rates.sort_by(f64::total_cmp);
    rates.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs());
    for rate in rates {
        let mut sizes: Vec<&Run> = runs
            .iter()
            .filter(|r| (r.rate - rate).abs() <= 1e-9 * rate.abs() && !r.pressure_held)
            .collect();
        sizes.sort_by_key(|r| r.grains);
        sizes.dedup_by_key(|r| r.grains);
        if sizes.len() < 2 {
            continue;
        }
        let name = |r: &Run| format!("N = {}: {}", r.grains, r.label);
        let series: Vec<Series> = sizes
            .iter()
            .map(|r| line(name(r), pick(&r.thermo, "strain", "P_kn", 1.0)))
            .collect();
        chart(
            &format!("box_sizes_pressure_{rate:e}.png"),
            &format!("P/k_n against strain in boxes of several sizes, γ̇ t_col = {rate:.1e}"),
            "shear strain γ",
            "P / k_n",
            &series,
        )?;
        let series: Vec<Series> = sizes.iter().map(|r| last_profile(r, name(r))).collect();
        chart(
            &format!("box_sizes_profiles_{rate:e}.png"),
            &format!(
                "v_x/v_aff against z/L over the last window by box size, γ̇ t_col = {rate:.1e}"
            ),
            "v_x / v_aff",
            "z / L",
            &series,
        )?;
    }
    // the window's means against the rate, log10 axes, with the paper's lines
    let mean = |rows: &[Row], key: &str, scale: f64| {
        let last = last_strain(rows);
        let from = last - window.min(0.5 * last);
        let inside: Vec<f64> = rows
            .iter()
            .filter(|r| r["strain"] >= from)
            .map(|r| r[key] * scale)
            .collect();
        inside.iter().sum::<f64>() / inside.len().max(1) as f64
    };
    let points = |key: &str, scale: f64| -> Vec<(f64, f64)> {
        runs.iter()
            .filter(|r| !r.pressure_held)
            .map(|r| (r.rate.log10(), mean(&r.thermo, key, scale).log10()))
            .collect()
    };
    let (lo, hi) = runs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
            (a.min(r.rate.log10()), b.max(r.rate.log10()))
        });
    let bagnold = |a: f64| -> Vec<(f64, f64)> {
        (0..=20)
            .map(|i| {
                let x = lo - 0.3 + (hi - lo + 0.6) * f64::from(i) / 20.0;
                (x, a.log10() + 2.0 * x)
            })
            .collect()
    };
    chart(
        "rate_dependence.png",
        "Constant-volume window means against the rate, with the paper's lines (log10)",
        "log10 γ̇ t_col",
        "log10 (stress / k_n)",
        &[
            Series {
                name: "P/k_n (dem, last window)".into(),
                points: points("P_kn", 1.0),
                markers: true,
            },
            Series {
                name: "τ/k_n (dem, last window)".into(),
                points: points("sxz_kn", -1.0),
                markers: true,
            },
            line("paper: P/k_n = 180 (γ̇ t_col)²".into(), bagnold(180.0)),
            line("paper: τ/k_n = 62 (γ̇ t_col)²".into(), bagnold(62.0)),
        ],
    )?;
    for p in &written {
        println!("wrote {}", p.display());
    }
    Ok(())
}
