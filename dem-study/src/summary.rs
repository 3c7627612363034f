//! After a run: the steady-state summary, the steady velocity profile, the relaxation
//! fit, the figures and the folder's README, all from the folder's CSV files (so they
//! can be redone, [`crate::redraw`]).

use crate::figures::{self, RunData};
use crate::output::weighting;
use crate::rundir::{RunInfo, read_csv, write_json};
use crate::scales::Scales;
use anyhow::{Context, Result};
use dem_analysis::{
    MixingRow, ProfileRow, RelaxationFit, RelaxationSettings, SteadyStateSummary, Summary,
    ThermoRow, relaxation_fit,
};
use dem_io::SeriesWriter;
use dem_io::config::Config;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One layer of one sampled velocity profile (a row of `profiles.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProfileSample {
    /// Step of the sample.
    pub step: u64,
    /// Shear strain `γ` of the sample.
    pub strain: f64,
    /// Layer centre over the box height.
    #[serde(rename = "z_over_L")]
    pub z_over_l: f64,
    /// Mean `v_x / v_aff` of the layer in this sample (empty: no grain).
    pub vx_over_vaff: Option<f64>,
    /// Grains in the layer in this sample.
    pub samples: u64,
}

/// `summary.json` of a run.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RunSummary {
    /// Steady state, fits and the weighting (dem-analysis's summary).
    #[serde(flatten)]
    pub summary: Summary,
    /// Which shear stress the values hold.
    pub shear_stress_definition: String,
    /// Number of grains.
    pub grains: usize,
    /// Box height `L`.
    pub box_length: f64,
    /// Strain window of the steady profile `profile.csv`.
    pub profile_window: Option<[f64; 2]>,
    /// The shear band of the steady coarse-grained fields (`fields-steady.csv`).
    #[serde(default)]
    pub shear_band: Option<dem_analysis::ShearBand>,
    /// What could not be computed, and why.
    pub notes: Vec<String>,
}

fn read_optional<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>> {
    if path.exists() {
        read_csv(path)
    } else {
        Ok(Vec::new())
    }
}

/// The steady-state window: the last `window` strain units, no more than the strain
/// reached.
fn steady_window(config: &Config, max_strain: f64) -> f64 {
    config
        .sampling
        .steady_window_strain
        .min(max_strain)
        .max(f64::MIN_POSITIVE)
}

/// Analyses a run folder: `summary.json`, `profile.csv`, `plots/*.png`, `README.txt`.
pub(crate) fn finish(config: &Config, dir: &Path) -> Result<RunSummary> {
    let thermo: Vec<ThermoRow> = read_optional(&dir.join("thermo.csv"))?;
    let mixing: Vec<MixingRow> = read_optional(&dir.join("mixing.csv"))?;
    let samples: Vec<ProfileSample> = read_optional(&dir.join("profiles.csv"))?;
    let walls: Vec<crate::output::WallSample> = read_optional(&dir.join("walls.csv"))?;
    let energy: Vec<crate::output::EnergyRow> =
        read_optional(&dir.join(crate::output::ENERGY_FILE))?;
    let relax: Vec<ThermoRow> = read_optional(&dir.join("relax.csv"))?;
    let info: Option<RunInfo> = std::fs::read_to_string(dir.join("run.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let mut notes = Vec::new();
    let max_strain = thermo.iter().map(|r| r.strain).fold(0.0, f64::max);
    let window = steady_window(config, max_strain);
    let steady = match SteadyStateSummary::from_thermo(&thermo, window) {
        Ok(s) => {
            if !s.steadiness.steady {
                notes.push(format!(
                    "not steady: {}; the averages are of the last window only",
                    s.steadiness.reasons.join("; ")
                ));
            }
            Some(s)
        }
        Err(e) => {
            notes.push(format!("no steady-state average: {e}"));
            None
        }
    };
    // the steady profile: the samples in the window, weighted by grain samples
    let from = max_strain - window;
    let layers: Vec<f64> = {
        let mut z: Vec<f64> = samples.iter().map(|s| s.z_over_l).collect();
        z.sort_by(f64::total_cmp);
        z.dedup();
        z
    };
    let profile: Vec<ProfileRow> = layers
        .iter()
        .map(|&z| {
            let (sum, count) = samples
                .iter()
                .filter(|s| s.z_over_l == z && s.strain >= from)
                .fold((0.0, 0u64), |(sum, n), s| {
                    (
                        sum + s.vx_over_vaff.unwrap_or(0.0) * s.samples as f64,
                        n + s.samples,
                    )
                });
            ProfileRow {
                z_over_l: z,
                vx_over_vaff: (count > 0).then(|| sum / count as f64),
                samples: count,
            }
        })
        .collect();
    if !profile.is_empty() {
        let path = dir.join("profile.csv");
        let mut w = SeriesWriter::create(
            &path,
            &[&format!(
                "steady velocity profile v_x / v_aff against z / L, averaged over the strain window [{from:.4}, {max_strain:.4}] (samples = grain samples)"
            )],
        )?;
        for row in &profile {
            w.write(row)?;
        }
    }
    let fields = crate::steady_fields::read_steady(&dir.join(crate::output::FIELDS_FILE), from)?;
    if let Some(f) = &fields {
        crate::steady_fields::write_steady(dir, f)?;
    }
    let t_col = Scales::of_config(config).t_col;
    let relaxation: Option<RelaxationFit> = if relax.len() >= 4 {
        let times: Vec<f64> = relax.iter().map(|r| r.time).collect();
        let p: Vec<f64> = relax.iter().map(|r| r.P_kn).collect();
        match relaxation_fit(
            &times,
            &p,
            None,
            &RelaxationSettings {
                collision_time: t_col,
                ..RelaxationSettings::default()
            },
        ) {
            Ok(f) => Some(f),
            Err(e) => {
                notes.push(format!("no relaxation fit: {e}"));
                None
            }
        }
    } else {
        if config.shear.relax {
            notes.push("no relaxation fit: fewer than 4 relaxation samples".into());
        }
        None
    };
    let summary = RunSummary {
        summary: Summary {
            weighting: weighting(config),
            strain_rate_tcol: Some(config.shear.strain_rate_tcol),
            steady_state: steady,
            relaxation: relaxation.clone(),
            ..Summary::default()
        },
        shear_stress_definition: "shear_stress_kn is tau/k_n with tau = -sigma_xz (positive when the top wall drags the material along +x); thermo.csv's sxz_kn holds sigma_xz/k_n".into(),
        grains: info.as_ref().map(|i| i.grains).unwrap_or(0),
        box_length: info.as_ref().map(|i| i.box_length).unwrap_or(config.cell.length),
        profile_window: (!profile.is_empty()).then_some([from, max_strain]),
        shear_band: fields.as_ref().and_then(|f| f.band),
        notes,
    };
    write_json(&dir.join("summary.json"), &summary)?;
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)?;
    let figures = figures::run_figures(
        &plots,
        &RunData {
            thermo: &thermo,
            mixing: &mixing,
            profile: &profile,
            relax: &relax,
            relaxation: relaxation.as_ref(),
            walls: &walls,
            energy: &energy,
            fields: fields.as_ref(),
            wall_speed: info.as_ref().map_or(0.0, |i| i.wall_speed),
            strain_rate: config.shear.strain_rate_tcol / t_col,
            gap: info.as_ref().map_or(config.cell.length, |i| i.box_length),
            pressure_target_kn: (config.walls.top == dem_io::config::TopWallControl::Pressure)
                .then_some(config.walls.pressure_kn),
            t_col,
            weighting: weighting(config).name(),
            steady: summary
                .summary
                .steady_state
                .as_ref()
                .is_some_and(|s| s.steadiness.steady),
        },
    )?;
    for skipped in &figures.skipped {
        eprintln!("note: {skipped}");
    }
    if !plots.join("snapshot.png").exists()
        && let Some(state) = newest_state(dir)
    {
        figures::snapshot_figure(
            &state.grains,
            &state.domain,
            &plots.join("snapshot.png"),
            &format!("step {}", state.step),
        )?;
    }
    write_readme(dir, info.as_ref(), &summary, config.walls.extent)?;
    Ok(summary)
}

/// The newest state of a run folder: its newest checkpoint, else the prepared state.
pub(crate) fn newest_state(dir: &Path) -> Option<dem_io::State> {
    let store = dem_io::CheckpointStore {
        dir: dir.join("checkpoints"),
        keep: 1,
    };
    let mut candidates: Vec<PathBuf> = store
        .list()
        .map(|l| l.into_iter().map(|(_, p)| p).collect())
        .unwrap_or_default();
    candidates.push(dir.join("prepared.dem"));
    candidates
        .iter()
        .find_map(|p| dem_io::checkpoint::read_state(p).ok())
        .map(|s| s.to_state())
}

fn write_readme(
    dir: &Path,
    info: Option<&RunInfo>,
    summary: &RunSummary,
    extent: dem_core::WallExtent,
) -> Result<()> {
    let mut text = String::from("dem run folder\n==============\n\n");
    if extent == dem_core::WallExtent::HalfSpace {
        text.push_str(
            "Walls: solid half-spaces (walls.extent = \"half-space\"), not the paper's planes: a grain pressed past a wall's plane overlaps it by R - (signed distance) and is pushed back into the box; on the box's side of the planes the wall law is the paper's.\n\n",
        );
    }
    if let Some(i) = info {
        text.push_str(&format!(
            "Scale of this run\n-----------------\n{}\n\n",
            i.scale
        ));
        if let (Some(s), Some(g)) = (i.steps_per_second, i.grain_steps_per_second) {
            text.push_str(&format!(
                "Measured speed: {s:.1} steps/s, {g:.3e} grain-steps/s on {} threads.\n\n",
                i.threads
            ));
        }
    }
    if let Some(s) = &summary.summary.steady_state {
        let heading = if s.steadiness.steady {
            "Steady state".to_string()
        } else {
            format!(
                "NOT a steady state ({}); averages",
                s.steadiness.reasons.join("; ")
            )
        };
        text.push_str(&format!(
            "{heading} over the last {:.3} strain units (gamma in [{:.3}, {:.3}]):\n  P/k_n = {:.4e} +- {:.1e}\n  P_kin/k_n = {:.4e} +- {:.1e}\n  tau/k_n = -sigma_xz/k_n = {:.4e} +- {:.1e}\n\n",
            s.window,
            s.pressure_kn.strain_start,
            s.pressure_kn.strain_end,
            s.pressure_kn.mean,
            s.pressure_kn.error,
            s.kinetic_pressure_kn.mean,
            s.kinetic_pressure_kn.error,
            s.shear_stress_kn.mean,
            s.shear_stress_kn.error,
        ));
    }
    if let Some(r) = &summary.summary.relaxation {
        text.push_str(&format!(
            "Relaxation: t_col/tau_r = {:.3e} +- {:.1e}\n\n",
            r.rate_tcol, r.rate_tcol_error
        ));
    }
    text.push_str(
        "Files\n-----\n\
         study.toml        the study as run (dem resume reads it)\n\
         run.json          status, plan, measured speed, scale statement\n\
         prepared.dem/.data the prepared packing (checkpoint / LAMMPS data), prepare.json/.txt its report\n\
         thermo.csv        step, time, strain, P/k_n, kinetic P/k_n, sigma/k_n (sxz_kn = sigma_xz/k_n; tau = -sigma_xz), contacts, energies\n\
         mixing.csv        per z-plane: <delta_theta>, <gamma_dot_loc>, <n_c> against strain (weighting in its header)\n\
         profiles.csv      velocity profile of every sample; profile.csv: averaged over the steady window\n\
         walls.csv         per wall and sample: height, velocity, force of the grains on it, load per area/k_n\n\
         fields.csv        coarse-grained profiles along z (volume fraction, stress, temperature, velocity, concentrations); fields-steady.csv: averaged over the steady window, with the shear band\n\
         relax.csv         P(t) after the shear is switched off (when shear.relax = true)\n\
         summary.json      steady values with errors, fits, weighting\n\
         plots/*.png       figures (dem plot DIR re-draws them)\n\
         dumps/            LAMMPS dump frames (OVITO: dump.*.lammpstrj), VTU frames (ParaView: grains.pvd)\n\
         checkpoints/      rotated checkpoints (dem resume DIR continues from the newest good one)\n",
    );
    std::fs::write(dir.join("README.txt"), text).context("cannot write README.txt")
}
