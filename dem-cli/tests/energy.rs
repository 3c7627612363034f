//! Issue 23 through the binary: `sampling.energy_every` writes `energy.csv` and
//! `plots/energy.png`; the balance closes; a run stopped and resumed writes the same
//! bytes as the run that never stopped (the tally is in the checkpoint, format 8); and
//! a study without the key writes no energy file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dem"))
        .args(args)
        .output()
        .expect("the dem binary runs")
}

fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "dem {args:?} failed ({:?})\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("dem-cli-energy-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The small test study (152 grains of types 1–6 in a box of side 12), sheared to
/// γ = 0.8 with a sample every 100 steps and `energy` added to `[sampling]`.
fn study(dir: &Path, energy: &str) -> PathBuf {
    let small = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/small.toml");
    let text = std::fs::read_to_string(small).unwrap();
    let start = text.find("[shear]").unwrap();
    let end = text.find("[output]").unwrap();
    let shear = format!(
        "[shear]\nstrain_rate_tcol = 2.4e-3\nstrain = 0.8\n\n[sampling]\ninterval_steps = 100\ncube = 6.0\nprofile_layers = 6\ntemperature_layers = 6\nsteady_window_strain = 0.4\n{energy}\n"
    );
    let text = format!("{}{shear}\n{}\n", &text[..start], &text[end..]);
    let path = dir.join("study.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// The columns of `energy.csv` by name, row by row.
fn energy_rows(dir: &Path) -> Vec<std::collections::HashMap<String, f64>> {
    let text = std::fs::read_to_string(dir.join("energy.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(|v| v.parse::<f64>().unwrap()))
                .collect()
        })
        .collect()
}

/// The energy balance of a sheared packing: a row every 2 samples from the shear's
/// start; the walls' work goes into dissipation (normal and tangential dashpots and
/// friction each > 0) and
/// into the packing's energies, with a residual below 1e-4 of the energy dissipated
/// (the integrator's O(δt²)); the figure is drawn.
/// Stopped at step 4000 (a sync step inside the shear) and resumed, the run writes the
/// same `energy.csv` bytes as the run that never stopped.
#[test]
fn the_energy_balance_closes_and_resumes_bitwise() {
    let dir = scratch("balance");
    let path = study(&dir, "energy_every = 2");
    let (whole, parts) = (dir.join("whole"), dir.join("parts"));
    ok(&["run", s(&path), "--out", s(&whole)]);
    let rows = energy_rows(&whole);
    assert!(rows.len() > 10, "{} rows", rows.len());
    let first = &rows[0];
    assert_eq!(first["step"], 0.0);
    assert_eq!(first["wall_work"], 0.0);
    assert_eq!(first["residual"], 0.0);
    let last = rows.last().unwrap();
    assert!(last["wall_work"] > 0.0, "{last:?}");
    for mechanism in [
        "dissipated_normal_damping",
        "dissipated_tangential_damping",
        "dissipated_friction",
    ] {
        assert!(last[mechanism] > 0.0, "{mechanism}: {last:?}");
    }
    assert!(last["residual_fraction"].abs() < 1e-4, "{last:?}");
    // the balance as the preamble states it, to the round-off of the columns
    let energy = |r: &std::collections::HashMap<String, f64>| {
        r["kinetic_translational"]
            + r["kinetic_rotational"]
            + r["elastic_normal"]
            + r["elastic_tangential"]
    };
    let closing = energy(last) - energy(first) - last["wall_work"]
        + last["dissipated_normal_damping"]
        + last["dissipated_tangential_damping"]
        + last["dissipated_friction"]
        + last["dissipated_normal_spring"]
        + last["dissipated_global_damping"]
        - last["residual"];
    assert!(
        closing.abs() < 1e-9 * last["wall_work"],
        "the columns do not balance: {closing:e}"
    );
    assert!(whole.join("plots/energy.png").is_file());
    // preparation ~2800 steps, then the shear: stop inside the shear
    ok(&["run", s(&path), "--out", s(&parts), "--stop-after", "4000"]);
    ok(&["resume", s(&parts)]);
    for f in ["energy.csv", "thermo.csv", "walls.csv"] {
        let a = std::fs::read(whole.join(f)).unwrap();
        let b = std::fs::read(parts.join(f)).unwrap();
        assert!(a == b, "{f} differs after the resume");
    }
}

/// Without `energy_every` no tally runs and no `energy.csv` is written.
#[test]
fn no_energy_file_by_default() {
    let dir = scratch("default");
    let path = study(&dir, "");
    let out = dir.join("run");
    ok(&["run", s(&path), "--out", s(&out)]);
    assert!(!out.join("energy.csv").exists());
    assert!(!out.join("plots/energy.png").exists());
}
