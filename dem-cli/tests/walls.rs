//! Issue 23 through the binary: the `[walls]` table (a pressure-controlled top wall
//! holds its pressure, moves along z, and a run stopped and resumed is bitwise the run
//! that never stopped; a velocity-driven wall follows its table; bad tables are refused
//! by key) and the contact dumps.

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
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("dem-cli-walls-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The small test study (152 grains of types 1–6 in a box of side 12) with `extra`
/// appended and its shear, sampling and relaxation replaced by `shear`.
fn study(dir: &Path, shear: &str, extra: &str) -> PathBuf {
    let small = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/small.toml");
    let text = std::fs::read_to_string(small).unwrap();
    let start = text.find("[shear]").unwrap();
    let end = text.find("[output]").unwrap();
    let text = format!("{}{shear}\n{}\n{extra}\n", &text[..start], &text[end..]);
    let path = dir.join("study.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Rows of `walls.csv` for one wall: (step, z, vz, normal_kn).
fn wall_rows(dir: &Path, wall: &str) -> Vec<(u64, f64, f64, f64)> {
    let text = std::fs::read_to_string(dir.join("walls.csv")).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[2] == wall)
        .map(|r| {
            (
                r[0].parse().unwrap(),
                r[3].parse().unwrap(),
                r[6].parse().unwrap(),
                r[10].parse().unwrap(),
            )
        })
        .collect()
}

const PRESSURE_KN: f64 = 2.2e-3;

fn pressure_walls() -> String {
    format!("[walls]\ntop = \"pressure\"\npressure_kn = {PRESSURE_KN}\n")
}

/// The small packing (prepared at `P/k_n ≈ 2.2e-3`) under a wall that holds
/// `P/k_n = 3e-3`, sheared quasi-statically (`γ̇ t_col = 2.4e-6`, 30000 steps) with the
/// wall's dashpot at γ = 200 per time unit (about critical for the wall on this bed):
/// the wall compresses the packing, and its load averaged over the last two thirds of
/// the samples (every 20 steps) is the target within 1%. The block-averaging error of
/// that mean (10 blocks) is checked to lie well inside the bound, so that the bound
/// tests the control and not the noise.
#[test]
fn a_pressure_wall_holds_its_pressure() {
    let dir = scratch("pressure");
    let target = 3e-3;
    let shear = "[shear]\nstrain_rate_tcol = 2.4e-6\nstrain = 0.003\n\n[sampling]\ninterval_steps = 20\ncube = 6.0\nprofile_layers = 6\ntemperature_layers = 6\nsteady_window_strain = 0.001\n";
    let walls =
        format!("[walls]\ntop = \"pressure\"\npressure_kn = {target}\ndamping_rate = 200.0\n");
    let path = study(&dir, shear, &walls);
    let out = dir.join("run");
    ok(&["run", s(&path), "--out", s(&out)]);
    let top = wall_rows(&out, "top");
    let window: Vec<f64> = top[top.len() / 3..].iter().map(|r| r.3).collect();
    let mean_of = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let mean = mean_of(&window);
    let blocks: Vec<f64> = window
        .chunks(window.len() / 10)
        .take(10)
        .map(mean_of)
        .collect();
    let block_mean = mean_of(&blocks);
    let error =
        (blocks.iter().map(|b| (b - block_mean).powi(2)).sum::<f64>() / 9.0).sqrt() / 10f64.sqrt();
    assert!(
        3.0 * error < 0.01 * target,
        "the window must resolve 1%: block error {error}"
    );
    assert!(
        (mean - target).abs() < 0.01 * target,
        "<P_wall>/k_n = {mean}, target {target}"
    );
    let heights: Vec<f64> = top.iter().map(|r| r.1).collect();
    assert_eq!(heights[0], 12.0);
    assert!(
        heights.last().is_some_and(|&z| z < 12.0 - 1e-2),
        "the wall compresses the packing: {heights:?}"
    );
    // the box's height in the dumps follows the wall (a dump every 500 steps)
    let sample = top
        .iter()
        .rev()
        .find(|r| r.0 % 500 == 0)
        .expect("a sample at a dump step");
    let dump = out.join(format!("dumps/dump.{:012}.lammpstrj", sample.0));
    let text = std::fs::read_to_string(&dump).unwrap();
    let z_bounds = text
        .lines()
        .skip_while(|l| !l.starts_with("ITEM: BOX"))
        .nth(3);
    assert_eq!(z_bounds, Some(format!("0.0 {:?}", sample.1).as_str()));
}

/// Stopped at step 4000 (a sync step) and resumed, a pressure-controlled run writes the
/// same series, walls.csv included, as the run that never stopped: the wall's height,
/// velocity and load are in the checkpoint (format 7).
#[test]
fn a_pressure_run_resumes_bitwise() {
    let dir = scratch("resume");
    let shear = "[shear]\nstrain_rate_tcol = 2.4e-3\nstrain = 0.8\n\n[sampling]\ninterval_steps = 100\ncube = 6.0\nprofile_layers = 6\ntemperature_layers = 6\nsteady_window_strain = 0.4\n";
    let extra = format!("{}damping_rate = 20.0\n", pressure_walls());
    let path = study(&dir, shear, &extra);
    let (whole, parts) = (dir.join("whole"), dir.join("parts"));
    ok(&["run", s(&path), "--out", s(&whole)]);
    // preparation ~2800 steps, then the shear: stop inside the shear
    ok(&["run", s(&path), "--out", s(&parts), "--stop-after", "4000"]);
    ok(&["resume", s(&parts)]);
    for f in ["thermo.csv", "mixing.csv", "profiles.csv", "walls.csv"] {
        let a = std::fs::read(whole.join(f)).unwrap();
        let b = std::fs::read(parts.join(f)).unwrap();
        assert!(a == b, "{f} differs after the resume");
    }
    let top = wall_rows(&whole, "top");
    assert!(top.iter().any(|r| r.2 != 0.0), "the wall moved along z");
}

/// A velocity table moves the top wall by its integral: down at 1 d per time unit
/// for 0.05 time units from the shear's start, then still.
#[test]
fn a_velocity_table_drives_the_top_wall() {
    let dir = scratch("velocity");
    let shear = "[shear]\nstrain_rate_tcol = 2.4e-3\nstrain = 0.5\n\n[sampling]\ninterval_steps = 500\ncube = 6.0\nprofile_layers = 6\ntemperature_layers = 6\nsteady_window_strain = 0.2\n";
    let extra = "[walls]\ntop = \"velocity\"\nvelocity_table = [[0.0, -1.0], [0.05, -1.0], [0.0500001, 0.0]]\n";
    let path = study(&dir, shear, extra);
    let out = dir.join("run");
    ok(&["run", s(&path), "--out", s(&out)]);
    let top = wall_rows(&out, "top");
    let last = top.last().unwrap();
    // 0.05 at -1, and the ramp to 0 over 1e-7 takes 5e-8 more
    let expected = 12.0 - 0.05 - 0.5e-7;
    assert!(
        (last.1 - expected).abs() < 1e-9,
        "z = {}, expected {expected}",
        last.1
    );
    assert_eq!(last.2, 0.0);
}

/// A mode's keys given with another mode, and a table whose times go back, are refused
/// by key and line.
#[test]
fn bad_wall_tables_are_refused_by_key() {
    let dir = scratch("bad");
    for (extra, says) in [
        ("[walls]\npressure_kn = 1e-3\n", "walls.pressure_kn"),
        ("[walls]\ntop = \"pressure\"\n", "walls.pressure_kn"),
        (
            "[walls]\ntop = \"pressure\"\npressure_kn = 1e-3\nmass = -1.0\n",
            "walls.mass",
        ),
        ("[walls]\ntop = \"velocity\"\n", "walls.velocity_table"),
        (
            "[walls]\ntop = \"velocity\"\nvelocity_table = [[0.0, 1.0], [0.0, 2.0]]\n",
            "times must increase",
        ),
        ("[walls]\ntop = \"servo\"\n", "walls.top"),
    ] {
        let path = study(&dir, "[shear]\nstrain = 0.1\n", extra);
        let out = run(&["config", "check", s(&path)]);
        assert!(!out.status.success(), "{extra} must be refused");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{extra}: {err}");
    }
}

/// `output.dump_format = ["contacts"]` writes the contacts of every dump step in the
/// `dump local` form, which dem-io's reader takes back: as many entries as thermo.csv
/// counts pair and wall contacts at that step, between grains of the state.
#[test]
fn contact_dumps_hold_the_sampled_contacts() {
    let dir = scratch("contacts");
    let shear = "[shear]\nstrain_rate_tcol = 2.4e-3\nstrain = 0.1\n\n[sampling]\ninterval_steps = 500\ncube = 6.0\nprofile_layers = 6\ntemperature_layers = 6\nsteady_window_strain = 0.05\n";
    let path = study(&dir, shear, "");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("[output]", "[output]\ndump_format = [\"contacts\"]");
    std::fs::write(&path, text).unwrap();
    let out = dir.join("run");
    ok(&["run", s(&path), "--out", s(&out)]);
    let thermo = std::fs::read_to_string(out.join("thermo.csv")).unwrap();
    let row = thermo
        .lines()
        .filter(|l| !l.starts_with('#'))
        .find(|l| l.starts_with("500,"))
        .expect("a sample at step 500");
    let cells: Vec<&str> = row.split(',').collect();
    let (pairs, walls): (usize, usize) = (cells[11].parse().unwrap(), cells[12].parse().unwrap());
    let frames = dem_io::read_contact_dump(out.join("dumps/contacts.000000000500.dump")).unwrap();
    assert_eq!(frames.len(), 1);
    let frame = &frames[0];
    assert_eq!(frame.step, 500);
    assert_eq!(
        frame.len(),
        pairs + walls,
        "{pairs} pair and {walls} wall contacts"
    );
    let wall_column = frame.column("wall").unwrap();
    assert_eq!(wall_column.iter().filter(|&&w| w != 0.0).count(), walls);
    assert!(
        frame
            .ids
            .iter()
            .all(|[a, b]| *a >= 1 && *a <= 152 && *b <= 152)
    );
}
