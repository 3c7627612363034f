//! `cargo xtask reproduce [--quick] [--out DIR] [--strain S] [--no-large] [--campaign]`: the paper's
//! figure set at a scale this machine can do, and `report.md` with what this run found
//! for each of the paper's claims.
//!
//! It writes two study files and runs them with the `dem` binary (built first), each
//! resumable (`dem run` skips finished sweep points; run the task again after an
//! interruption):
//! - `rates`: the 13147-grain system at five rates γ̇ t_col = 2.4e-2 … 2.4e-4 (two
//!   decades at the high end of the paper's sweep), sheared to `--strain` (default 5);
//! - `large`: the 131420-grain system at 2.4e-3 for a short strain (0.5).
//!
//! `--campaign` instead runs (or resumes) the long campaigns of `studies/` (issue 26)
//! one after the other, at low priority (`nice -n 19`), each in its committed results
//! folder: a finished run is skipped, one that blew up is reported and skipped (the
//! model's limit, see its README), one with a checkpoint is resumed, and a relaxation
//! starts (`dem relax`) from the last state of the run it relaxes once that run has
//! finished, and waits for it before. Ctrl-C pauses the
//! running one with a checkpoint; the same command continues. At the end it redraws
//! `studies/results/compare/` and `studies/results/reconciliation.md`.
//!
//! `--quick` runs the same pipeline on a 150-grain system (types 1–6, L = 12, three
//! rates, γ = 0.2) in about a minute: a check of the pipeline, not of the physics.
//! The report reads each run's `thermo.csv`, `mixing.csv`, `profile.csv` and the sweep's
//! `steady.csv` and `summary.json`, and states for every claim the numbers it rests on.

use anyhow::{Context, Result, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

struct Options {
    quick: bool,
    campaign: bool,
    out: PathBuf,
    strain: f64,
    large: bool,
}

fn parse(args: &[String]) -> Result<Options> {
    let mut o = Options {
        quick: false,
        campaign: false,
        out: PathBuf::from("runs/reproduce"),
        strain: 5.0,
        large: true,
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--quick" => o.quick = true,
            "--campaign" => o.campaign = true,
            "--no-large" => o.large = false,
            "--out" => o.out = PathBuf::from(it.next().context("--out needs a folder")?),
            "--strain" => {
                o.strain = it
                    .next()
                    .context("--strain needs a value")?
                    .parse()
                    .context("--strain takes a number > 0")?;
                if !(o.strain.is_finite() && o.strain > 0.0) {
                    bail!("--strain takes a number > 0");
                }
            }
            other => bail!(
                "reproduce: unknown option {other:?}; allowed: --quick, --out DIR, --strain S, --no-large, --campaign"
            ),
        }
    }
    if o.quick {
        o.large = false;
        o.strain = o.strain.min(0.2);
    }
    Ok(o)
}

const QUICK_POWDER: &str = r#"[powder]
volume_fraction = 0.6
types = [
    { diameter = 1.0, mass = 1.0, weight_percent = 0.3009 },
    { diameter = 1.23, mass = 2.504, weight_percent = 1.5045 },
    { diameter = 1.944, mass = 5.161, weight_percent = 4.7141 },
    { diameter = 2.212, mass = 4.12, weight_percent = 55.5667 },
    { diameter = 3.998, mass = 41.85, weight_percent = 27.0812 },
    { diameter = 4.269, mass = 48.16, weight_percent = 10.8326 },
]

[box]
length = 12.0

[preparation]
type_order = [1, 2, 3, 4, 5, 6]
shrink_steps = 2000
max_steps = 40000
check_every = 200
kinetic_energy_per_grain = 1e-7

[sampling]
interval_steps = 200
cube = 6.0
profile_layers = 6
temperature_layers = 6
"#;

fn rates_study(o: &Options) -> String {
    let (rates, body) = if o.quick {
        ("[2.4e-2, 2.4e-3, 2.4e-4]", QUICK_POWDER.to_string())
    } else {
        (
            "[2.4e-2, 7.6e-3, 2.4e-3, 7.6e-4, 2.4e-4]",
            "[sampling]\ninterval_strain = 0.02\n".to_string(),
        )
    };
    format!(
        "# cargo xtask reproduce: the rate sweep\n{body}\n[shear]\nstrain = {}\n\n[output]\ndump_interval = 0\ncheckpoint_interval_minutes = 10.0\n\n[sweep]\nstrain_rates_tcol = {rates}\n",
        o.strain
    )
    .replace(
        "[sampling]\n",
        &format!(
            "[sampling]\nsteady_window_strain = {}\n",
            0.4 * o.strain
        ),
    )
}

/// The 131420-grain system. Its FIRE relaxation meets the force criterion
/// (max|F|/⟨F⟩ < 1e-3) after ~40k steps but then keeps restarting with the kinetic
/// energy per grain between 1e-7 and 1e-4 (seen over 100k steps, 65 min): the
/// kinetic criterion is set to 1e-5 here (sheared at 2.4e-3, the velocity fluctuations
/// alone carry ~1e3 per grain, from the kinetic pressure).
fn large_study() -> String {
    "# cargo xtask reproduce: the 131420-grain system, short strain\n[box]\nlength = 114.94\n\n[preparation]\nkinetic_energy_per_grain = 1e-5\n\n[shear]\nstrain = 0.5\n\n[sampling]\ninterval_strain = 0.01\nsteady_window_strain = 0.2\n\n[output]\ndump_interval = 0\ncheckpoint_interval_minutes = 10.0\n".to_string()
}

/// A CSV file with `#` comment lines: header and numeric rows (NaN where not a number).
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let mut lines = text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
        let header: Vec<String> = lines
            .next()
            .with_context(|| format!("{} has no header", path.display()))?
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        let rows = lines
            .map(|l| {
                l.split(',')
                    .map(|v| v.trim().parse().unwrap_or(f64::NAN))
                    .collect()
            })
            .collect();
        Ok(Self { header, rows })
    }

    fn column(&self, name: &str) -> Result<Vec<f64>> {
        let k = self
            .header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("no column {name}"))?;
        Ok(self
            .rows
            .iter()
            .map(|r| r.get(k).copied().unwrap_or(f64::NAN))
            .collect())
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// A campaign of `studies/`: its study file, its results folder and, for a relaxation,
/// the run whose last state it relaxes (`dem relax`, once that run has finished).
pub(crate) struct Campaign {
    pub(crate) study: &'static str,
    pub(crate) dir: &'static str,
    pub(crate) relaxes: Option<&'static str>,
}

/// A shear campaign.
const fn shear(study: &'static str, dir: &'static str) -> Campaign {
    Campaign {
        study,
        dir,
        relaxes: None,
    }
}

/// The campaigns of `studies/` with their results folders, in the order they run.
pub(crate) const CAMPAIGNS: [Campaign; 8] = [
    shear(
        "studies/campaign-2.4e-3.toml",
        "studies/results/rate-2.4e-3",
    ),
    // the relaxation of the 2.4e-3 steady state (the paper's t_col/tau_r)
    Campaign {
        study: "studies/relax-2.4e-3.toml",
        dir: "studies/results/relax-2.4e-3",
        relaxes: Some("studies/results/rate-2.4e-3"),
    },
    shear(
        "studies/campaign-7.6e-3.toml",
        "studies/results/rate-7.6e-3",
    ),
    shear(
        "studies/campaign-2.4e-2.toml",
        "studies/results/rate-2.4e-2",
    ),
    // the two rates that lose a grain through a plane wall, with half-space walls
    shear(
        "studies/campaign-2.4e-2-half-space.toml",
        "studies/results/rate-2.4e-2-half-space",
    ),
    shear(
        "studies/campaign-7.6e-3-half-space.toml",
        "studies/results/rate-7.6e-3-half-space",
    ),
    // the relaxation of the highest rate's state at gamma = 3000
    Campaign {
        study: "studies/relax-2.4e-2-half-space.toml",
        dir: "studies/results/relax-2.4e-2-half-space",
        relaxes: Some("studies/results/rate-2.4e-2-half-space"),
    },
    // the box-size comparison at the fastest rate (it prepares its 131420 grains first)
    shear(
        "studies/campaign-131420-2.4e-2-half-space.toml",
        "studies/results/rate-2.4e-2-131420-half-space",
    ),
];

/// A run folder's status (`run.json`), if it has one.
fn run_status(dir: &Path) -> Option<String> {
    std::fs::read_to_string(dir.join("run.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["status"].as_str().map(String::from))
}

/// The last state of a finished run: its newest checkpoint (a finished run keeps the
/// one of its last step).
fn final_state(dir: &Path) -> Option<PathBuf> {
    if run_status(dir).as_deref() != Some("finished") {
        return None;
    }
    let mut states: Vec<PathBuf> = std::fs::read_dir(dir.join("checkpoints"))
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "dem"))
        .collect();
    // (the names carry the step zero-padded, so the last in order is the newest)
    states.sort();
    states.pop()
}

/// Runs or resumes every campaign (see the module docs), then redraws the comparison.
fn campaigns(root: &Path, dem: &Path) -> Result<()> {
    // (the comparison's default folders are relative to the workspace root)
    std::env::set_current_dir(root).with_context(|| format!("cannot enter {}", root.display()))?;
    for campaign in &CAMPAIGNS {
        let (study, dir) = (root.join(campaign.study), root.join(campaign.dir));
        let status = run_status(&dir);
        let resumable = std::fs::read_dir(dir.join("checkpoints"))
            .map(|mut d| d.next().is_some())
            .unwrap_or(false);
        // (a folder whose run was withdrawn keeps only its blow-up reports)
        let reported = std::fs::read_dir(&dir)
            .map(|d| {
                d.flatten()
                    .any(|e| e.file_name().to_string_lossy().starts_with("blowup"))
            })
            .unwrap_or(false);
        let status = if reported && status.is_none() {
            Some("blew-up".to_string())
        } else {
            status
        };
        match status.as_deref() {
            Some("finished") => {
                println!("{}: finished, skipped", dir.display());
                continue;
            }
            Some("blew-up") => {
                println!(
                    "{}: blew up (see its blowup.txt and README), skipped",
                    dir.display()
                );
                continue;
            }
            _ => {}
        }
        let mut command = Command::new("nice");
        command.args(["-n", "19"]).arg(dem);
        if resumable {
            command.arg("resume").arg(&dir);
        } else if let Some(source) = campaign.relaxes {
            let Some(state) = final_state(&root.join(source)) else {
                println!(
                    "{}: waits for {source} to finish (it relaxes that run's last state)",
                    dir.display()
                );
                continue;
            };
            command
                .arg("relax")
                .arg("--state")
                .arg(&state)
                .arg("--config")
                .arg(&study)
                .arg("--out")
                .arg(&dir);
        } else {
            command.arg("run").arg(&study).arg("--out").arg(&dir);
        }
        println!("{}: {:?}", dir.display(), command);
        let status = command
            .current_dir(root)
            .status()
            .with_context(|| format!("cannot start {}", dem.display()))?;
        match status.code() {
            Some(0) => {}
            Some(130) => {
                println!(
                    "paused with a checkpoint; run `cargo xtask reproduce --campaign` again to continue"
                );
                return Ok(());
            }
            _ => bail!(
                "{} stopped ({status}); see its run.json and blowup.txt",
                dir.display()
            ),
        }
    }
    let results = root.join("studies/results");
    crate::compare::run(&[
        "--out".into(),
        results.join("compare").display().to_string(),
    ])?;
    crate::reconcile::run(&[
        "--out".into(),
        results.join("reconciliation.md").display().to_string(),
    ])
}

/// Runs `dem run STUDY --out DIR`.
fn run_dem(dem: &Path, study: &Path, out: &Path) -> Result<()> {
    let status = Command::new(dem)
        .args(["run"])
        .arg(study)
        .arg("--out")
        .arg(out)
        .status()
        .with_context(|| format!("cannot start {}", dem.display()))?;
    if !status.success() {
        bail!(
            "dem run {} failed ({status}); run the task again to resume",
            study.display()
        );
    }
    Ok(())
}

/// Runs the task.
pub fn run(args: &[String]) -> Result<()> {
    let o = parse(args)?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(["build", "--release", "-p", "dem-cli"])
        .current_dir(&root)
        .status()
        .context("cannot run cargo build")?;
    if !status.success() {
        bail!("building the dem binary failed");
    }
    let dem = crate::release_dem(&root);
    if o.campaign {
        return campaigns(&root, &dem);
    }
    std::fs::create_dir_all(&o.out)
        .with_context(|| format!("cannot create {}", o.out.display()))?;
    let rates_toml = o.out.join("rates.toml");
    std::fs::write(&rates_toml, rates_study(&o))?;
    let rates_dir = o.out.join("rates");
    run_dem(&dem, &rates_toml, &rates_dir)?;
    let large_dir = o.out.join("large");
    if o.large {
        let large_toml = o.out.join("large.toml");
        std::fs::write(&large_toml, large_study())?;
        run_dem(&dem, &large_toml, &large_dir)?;
    }
    let report = report(&o, &rates_dir, o.large.then_some(large_dir.as_path()))?;
    let path = o.out.join("report.md");
    std::fs::write(&path, &report)?;
    println!("{report}\nwritten to {}", path.display());
    Ok(())
}

/// The sweep's run folders, by rate (from `steady.csv`).
fn sweep_runs(dir: &Path) -> Result<Vec<(f64, PathBuf, Table)>> {
    let steady = Table::read(&dir.join("steady.csv"))?;
    let rates = steady.column("strain_rate_tcol")?;
    let mut runs = Vec::new();
    for rate in rates {
        let name = std::fs::read_dir(dir)?
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .find(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.ends_with(&format!("-rate{rate:e}")))
            })
            .with_context(|| format!("no run folder for rate {rate:e}"))?;
        let thermo = Table::read(&name.join("thermo.csv"))?;
        runs.push((rate, name, thermo));
    }
    Ok(runs)
}

fn report(o: &Options, rates_dir: &Path, large_dir: Option<&Path>) -> Result<String> {
    let mut r = String::new();
    writeln!(
        r,
        "# Reproduction report ({})\n",
        if o.quick {
            "quick pipeline check on 150 grains"
        } else {
            "13147 grains, five rates; 131420 grains, short strain"
        }
    )?;
    writeln!(
        r,
        "Scale: sheared to γ = {} (the paper: γ up to 6000 at γ̇ t_col = 2.4e-5, ~10⁹–10¹⁰ steps, out of reach here); steady values are averages over the last 40% of the strain. Figures: `{}/*/plots/`, `{}/plots/rate_dependence.png`.\n",
        o.strain,
        rates_dir.display(),
        rates_dir.display()
    )?;
    let runs = sweep_runs(rates_dir)?;
    let steady = Table::read(&rates_dir.join("steady.csv"))?;
    // 1. pressure drop at the onset of flow
    writeln!(r, "## 1. Pressure drop at the onset of flow\n")?;
    writeln!(
        r,
        "| γ̇ t_col | P/k_n at γ = 0 | max P/k_n, γ < 0.2 γ_end | min P/k_n | steady P/k_n | drop |"
    )?;
    writeln!(r, "|---|---|---|---|---|---|")?;
    for (rate, _, thermo) in &runs {
        let strain = thermo.column("strain")?;
        let p = thermo.column("P_kn")?;
        let end = strain.last().copied().unwrap_or(0.0);
        let early: Vec<f64> = strain
            .iter()
            .zip(&p)
            .filter(|(s, _)| **s < 0.2 * end)
            .map(|(_, v)| *v)
            .collect();
        let late: Vec<f64> = strain
            .iter()
            .zip(&p)
            .filter(|(s, _)| **s >= 0.6 * end)
            .map(|(_, v)| *v)
            .collect();
        let p0 = p.first().copied().unwrap_or(f64::NAN);
        let early_max = early.iter().copied().fold(f64::NAN, f64::max);
        let min = p.iter().copied().fold(f64::NAN, f64::min);
        let steady_p = mean(&late);
        writeln!(
            r,
            "| {rate:.1e} | {p0:.3e} | {early_max:.3e} | {min:.3e} | {steady_p:.3e} | {} |",
            if p0.max(early_max) > 1.2 * steady_p {
                "yes"
            } else {
                "no"
            }
        )?;
    }
    // 2. mixing first near the walls
    writeln!(r, "\n## 2. Mixing, plane by plane\n")?;
    writeln!(
        r,
        "Per z-plane (labelled by its lower z), ⟨δΘ⟩ at the first sample and at the end, and the strain at which it first falls below half its first value (mass weighting).\n"
    )?;
    for (rate, dir, _) in &runs {
        let mixing = Table::read(&dir.join("mixing.csv"))?;
        let strain = mixing.column("strain")?;
        let plane = mixing.column("plane_z")?;
        let dtheta = mixing.column("delta_theta")?;
        let mut planes: Vec<f64> = plane.clone();
        planes.sort_by(f64::total_cmp);
        planes.dedup();
        write!(r, "- γ̇ t_col = {rate:.1e}:")?;
        for z in planes {
            let series: Vec<(f64, f64)> = strain
                .iter()
                .zip(&plane)
                .zip(&dtheta)
                .filter(|((_, p), d)| **p == z && d.is_finite())
                .map(|((s, _), d)| (*s, *d))
                .collect();
            let (Some(first), Some(last)) = (series.first(), series.last()) else {
                continue;
            };
            let half = series
                .iter()
                .find(|(_, d)| *d < 0.5 * first.1)
                .map(|(s, _)| format!("{s:.3}"))
                .unwrap_or_else(|| "not reached".into());
            write!(
                r,
                " plane {z}: {:.3} → {:.3} (half at γ = {half});",
                first.1, last.1
            )?;
        }
        writeln!(r)?;
    }
    // 3. shear bands
    writeln!(r, "\n## 3. Shear bands in the velocity profile\n")?;
    writeln!(
        r,
        "| γ̇ t_col | max over layers of abs(v_x/v_aff − z/L) | share of v_aff gained in the top 20% of z |"
    )?;
    writeln!(r, "|---|---|---|")?;
    for (rate, dir, _) in &runs {
        let profile = Table::read(&dir.join("profile.csv"))?;
        let z = profile.column("z_over_L")?;
        let v = profile.column("vx_over_vaff")?;
        let dev = z
            .iter()
            .zip(&v)
            .filter(|(_, v)| v.is_finite())
            .map(|(z, v)| (v - z).abs())
            .fold(0.0, f64::max);
        let below: Vec<f64> = z
            .iter()
            .zip(&v)
            .filter(|(z, v)| **z <= 0.8 && v.is_finite())
            .map(|(_, v)| *v)
            .collect();
        let top_share = 1.0 - below.last().copied().unwrap_or(f64::NAN);
        writeln!(r, "| {rate:.1e} | {dev:.3} | {top_share:.2} |")?;
    }
    // 4. Bagnold
    writeln!(r, "\n## 4. Bagnold scaling of the steady state\n")?;
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rates_dir.join("summary.json"))?)?;
    for (key, label) in [
        ("bagnold_pressure", "P/k_n"),
        ("bagnold_shear_stress", "τ/k_n"),
    ] {
        if let Some(list) = summary.get(key).and_then(|v| v.as_array()) {
            for entry in list {
                let fit = &entry[1];
                writeln!(
                    r,
                    "- {label} = A (γ̇ t_col)^b at L = {}: b = {:.3} ± {:.3}, A = {:.3e} ± {:.2e} ({} rates; the paper: b = 2, A ≈ 180 for P and 62 for τ)",
                    entry[0],
                    fit["exponent"].as_f64().unwrap_or(f64::NAN),
                    fit["exponent_error"].as_f64().unwrap_or(f64::NAN),
                    fit["prefactor"].as_f64().unwrap_or(f64::NAN),
                    fit["prefactor_error"].as_f64().unwrap_or(f64::NAN),
                    fit["points"].as_u64().unwrap_or(0)
                )?;
            }
        }
    }
    // 5. kinetic pressure
    writeln!(r, "\n## 5. Kinetic pressure\n")?;
    let rates = steady.column("strain_rate_tcol")?;
    let p = steady.column("P_kn")?;
    let pkin = steady.column("Pkin_kn")?;
    for ((rate, p), pk) in rates.iter().zip(&p).zip(&pkin) {
        writeln!(r, "- γ̇ t_col = {rate:.1e}: steady P_kin/P = {:.2e}", pk / p)?;
    }
    if let Some(dir) = large_dir {
        writeln!(r, "\n## The 131420-grain system (short strain)\n")?;
        let thermo = Table::read(&dir.join("thermo.csv"))?;
        let p = thermo.column("P_kn")?;
        let strain = thermo.column("strain")?;
        writeln!(
            r,
            "P/k_n from {:.3e} at γ = 0 to {:.3e} at γ = {:.2}; plots in `{}/plots/`.",
            p.first().copied().unwrap_or(f64::NAN),
            p.last().copied().unwrap_or(f64::NAN),
            strain.last().copied().unwrap_or(f64::NAN),
            dir.display()
        )?;
    }
    Ok(r)
}
