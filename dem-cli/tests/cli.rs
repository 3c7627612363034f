//! Integration tests of the `dem` binary on a small system (152 grains, seconds).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn run(args: &[&str]) -> Output {
    dem().args(args).output().expect("the dem binary runs")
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

/// Runs `dem` expecting failure; returns stderr.
fn fails(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        !out.status.success(),
        "dem {args:?} succeeded\nstdout:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn small_study() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/small.toml")
}

/// A fresh folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("dem-cli-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Header (first non-comment line) and data rows of a CSV file.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect::<Vec<_>>())
        .collect();
    for r in &rows {
        assert_eq!(
            r.len(),
            header.len(),
            "{}: ragged row {r:?}",
            path.display()
        );
    }
    (header, rows)
}

fn assert_columns(path: &Path, expected: &[&str]) -> Vec<Vec<String>> {
    let (header, rows) = csv(path);
    for c in expected {
        assert!(
            header.iter().any(|h| h == c),
            "{}: no column {c} in {header:?}",
            path.display()
        );
    }
    assert!(!rows.is_empty(), "{}: no rows", path.display());
    rows
}

fn assert_png(path: &Path) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert!(
        info.width >= 400 && info.height >= 300,
        "{}",
        path.display()
    );
    // not a blank image
    assert!(buf.iter().any(|&b| b != 255), "{} is blank", path.display());
}

#[test]
fn every_subcommand_has_help() {
    let top = ok(&["--help"]);
    for sub in [
        "run", "resume", "prepare", "shear", "relax", "analyze", "plot", "bench", "convert",
        "config",
    ] {
        assert!(top.contains(sub), "{sub} missing from dem --help");
        let help = ok(&[sub, "--help"]);
        assert!(help.contains("Usage"), "dem {sub} --help:\n{help}");
    }
    for sub in ["default", "check"] {
        ok(&["config", sub, "--help"]);
    }
    assert!(
        ok(&["run", "--help"]).contains("t_col"),
        "units in the help"
    );
}

#[test]
fn bad_flag_is_a_clear_error() {
    let out = run(&["run", "--bogus-flag"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--bogus-flag"), "{err}");
    let out = run(&["analyze"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--dump"));
    let out = run(&["analyze", "--dump", "/nonexistent/file.dump", "--json"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/file.dump"));
}

#[test]
fn bad_config_key_names_the_key() {
    let dir = scratch("bad-key");
    let file = dir.join("bad.toml");
    std::fs::write(&file, "[material]\nkn = 17e6\nfrction = 0.3\n").unwrap();
    for args in [
        vec!["config", "check", s(&file)],
        vec!["run", s(&file), "--out", s(&dir.join("out"))],
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("material.frction"), "{err}");
        assert!(err.contains("material.friction"), "suggestion: {err}");
        assert!(err.contains(":3:"), "line: {err}");
    }
    let file = dir.join("range.toml");
    std::fs::write(&file, "[shear]\nstrain_rate_tcol = -1.0\n").unwrap();
    let out = run(&["config", "check", s(&file)]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("shear.strain_rate_tcol"));
}

#[test]
fn config_default_parses_and_checks() {
    let dir = scratch("config");
    let text = ok(&["config", "default"]);
    assert!(text.contains("[material]") && text.contains("strain_rate_tcol"));
    let file = dir.join("default.toml");
    std::fs::write(&file, &text).unwrap();
    let out = ok(&["config", "check", s(&file)]);
    assert!(out.contains("13147 grains"), "{out}");
    ok(&["config", "check", s(&small_study())]);
}

#[test]
fn run_writes_every_output() {
    let dir = scratch("run");
    let out_dir = dir.join("small");
    let stdout = ok(&["run", s(&small_study()), "--out", s(&out_dir)]);
    assert!(
        stdout.contains("The paper shears to gamma ~ 6000"),
        "scale stated:\n{stdout}"
    );
    for f in [
        "study.toml",
        "run.json",
        "README.txt",
        "prepared.dem",
        "prepared.data",
        "prepare.json",
        "prepare.txt",
        "thermo.csv",
        "mixing.csv",
        "profiles.csv",
        "walls.csv",
        "fields.csv",
        "fields-steady.csv",
        "profile.csv",
        "relax.csv",
        "summary.json",
        "dumps/grains.pvd",
    ] {
        assert!(out_dir.join(f).is_file(), "{f} missing");
    }
    let thermo = assert_columns(
        &out_dir.join("thermo.csv"),
        &[
            "step",
            "time",
            "strain",
            "P_kn",
            "Pkin_kn",
            "sxx_kn",
            "syy_kn",
            "szz_kn",
            "sxy_kn",
            "sxz_kn",
            "syz_kn",
            "contacts",
            "wall_contacts",
            "ke_trans",
            "ke_rot",
        ],
    );
    assert_eq!(thermo.len(), 21, "samples at steps 0, 100, ..., 2000");
    let walls = assert_columns(
        &out_dir.join("walls.csv"),
        &[
            "step",
            "strain",
            "wall",
            "z",
            "vx",
            "vy",
            "vz",
            "fx",
            "fy",
            "fz",
            "normal_kn",
            "shear_x_kn",
            "shear_y_kn",
            "contacts",
        ],
    );
    assert_eq!(walls.len(), 42, "two walls at each of the 21 samples");
    // sigma_zz holds the wall contacts' virial: averaged over the samples it equals the
    // walls' mean normal load per area (the grains' momentum flux meets the walls);
    // the tolerance is three standard errors of the top wall's load over 21 samples
    let value = |r: &Vec<String>, k: usize| r[k].parse::<f64>().unwrap();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let szz: Vec<f64> = thermo.iter().map(|r| value(r, 7)).collect();
    let load: Vec<f64> = walls.iter().map(|r| value(r, 10)).collect();
    let top: Vec<f64> = walls
        .iter()
        .filter(|r| r[2] == "top")
        .map(|r| value(r, 10))
        .collect();
    let spread =
        (top.iter().map(|x| (x - mean(&top)).powi(2)).sum::<f64>() / (top.len() - 1) as f64).sqrt();
    let error = spread / (top.len() as f64).sqrt();
    assert!(
        (mean(&szz) - mean(&load)).abs() < 3.0 * error,
        "<sigma_zz>/k_n = {}, <wall load>/k_n = {}, standard error {error}",
        mean(&szz),
        mean(&load)
    );
    assert!(walls.iter().all(|r| r[2] == "bottom" || r[2] == "top"));
    assert!(
        walls
            .iter()
            .filter(|r| r[2] == "top")
            .all(|r| value(r, 3) == 12.0 && value(r, 4) > 0.0),
        "the top wall at z = L moving along +x"
    );
    let header = std::fs::read_to_string(out_dir.join("thermo.csv")).unwrap();
    assert!(header.contains("tau = -sigma_xz") && header.contains("weighting: mass"));
    let mixing = assert_columns(
        &out_dir.join("mixing.csv"),
        &[
            "step",
            "strain",
            "plane_z",
            "delta_theta",
            "local_strain_rate",
            "coordination",
        ],
    );
    assert!(
        mixing.iter().all(|r| r[2] == "0.0" || r[2] == "6.0"),
        "planes at z = 0 and 6"
    );
    assert!(
        std::fs::read_to_string(out_dir.join("mixing.csv"))
            .unwrap()
            .contains("weighting: mass")
    );
    let profile = assert_columns(
        &out_dir.join("profile.csv"),
        &["z_over_L", "vx_over_vaff", "samples"],
    );
    assert_eq!(profile.len(), 6);
    assert_columns(&out_dir.join("relax.csv"), &["step", "time", "P_kn"]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["weighting"], "mass");
    let p = summary["steady_state"]["pressure_kn"]["mean"]
        .as_f64()
        .unwrap();
    assert!(p > 0.0 && p < 0.1, "P/k_n = {p}");
    assert!(
        summary["steady_state"]["shear_stress_kn"]["mean"]
            .as_f64()
            .unwrap()
            > 0.0,
        "tau > 0"
    );
    assert!(summary["relaxation"]["rate_tcol"].as_f64().is_some());
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["status"], "finished");
    assert!(run["scale"].as_str().unwrap().contains("1e9-1e10"));
    let prep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("prepare.json")).unwrap())
            .unwrap();
    assert_eq!(prep["converged"], true);
    assert!((prep["volume_fraction"].as_f64().unwrap() - 0.6).abs() < 0.02);
    for png in [
        "stress",
        "mixing",
        "local_strain_rate",
        "coordination",
        "profile",
        "relaxation",
        "snapshot",
        "wall_load",
        "wall_height",
        "fields",
    ] {
        assert_png(&out_dir.join("plots").join(format!("{png}.png")));
    }
    let dumps: Vec<_> = std::fs::read_dir(out_dir.join("dumps"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(
        dumps
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "lammpstrj"))
            .count()
            >= 5
    );
    assert!(
        dumps
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "vtu"))
            .count()
            >= 5
    );

    // analyze a dump written by the run
    let dump = out_dir.join("dumps/dump.000000002000.lammpstrj");
    let json: serde_json::Value = serde_json::from_str(&ok(&[
        "analyze",
        "--dump",
        s(&dump),
        "--cube",
        "6",
        "--json",
    ]))
    .unwrap();
    assert_eq!(json["weighting"], "mass");
    assert_eq!(json["cube"], 6.0);
    let planes = json["planes"].as_array().unwrap();
    let z: Vec<f64> = planes
        .iter()
        .map(|p| p["plane_z"].as_f64().unwrap())
        .collect();
    assert_eq!(z, vec![0.0, 6.0]);
    for p in planes {
        assert_eq!(p["cubes"], 4);
        assert!(p["delta_theta"].as_f64().unwrap() >= 0.0);
        assert!(p["local_strain_rate"].is_f64());
        assert!(p["coordination"].is_null(), "a dump has no contacts");
    }
    let json: serde_json::Value = serde_json::from_str(&ok(&[
        "analyze",
        "--dump",
        s(&dump),
        "--cube",
        "6",
        "--weighting",
        "number",
        "--json",
    ]))
    .unwrap();
    assert_eq!(json["weighting"], "number");

    // bench from the prepared state and from the LAMMPS data file
    for state in ["prepared.dem", "prepared.data"] {
        let text = ok(&[
            "bench",
            "--state",
            s(&out_dir.join(state)),
            "--config",
            s(&small_study()),
            "--steps",
            "50",
            "--warmup",
            "10",
            "--threads",
            "1",
        ]);
        let last: Vec<&str> = text.lines().rev().take(4).collect();
        assert!(last[3].starts_with("state checksum: "), "{text}");
        assert!(last[2].starts_with("steps/s: "), "{text}");
        assert!(last[1].starts_with("grain-steps/s: "), "{text}");
        assert!(last[0].starts_with("bytes/grain: "), "{text}");
        for l in &last[..3] {
            let v: f64 = l.split(": ").nth(1).unwrap().parse().unwrap();
            assert!(v > 0.0, "{l}");
        }
    }
    // the same steps from the same state on 1 and 2 threads: the same state, bit for bit
    let checksum = |threads: &str| {
        let text = ok(&[
            "bench",
            "--state",
            s(&out_dir.join("prepared.dem")),
            "--config",
            s(&small_study()),
            "--steps",
            "50",
            "--warmup",
            "10",
            "--threads",
            threads,
        ]);
        let line = text
            .lines()
            .find_map(|l| l.strip_prefix("state checksum: "))
            .unwrap_or_else(|| panic!("no checksum:\n{text}"))
            .to_string();
        assert_eq!(line.len(), 16, "{line}");
        line
    };
    assert_eq!(checksum("1"), checksum("2"));

    // bench comparing thread counts: one line per round, each count's medians, the
    // speed-up, and the last count's medians as the last lines
    let text = ok(&[
        "bench",
        "--state",
        s(&out_dir.join("prepared.dem")),
        "--config",
        s(&small_study()),
        "--steps",
        "20",
        "--warmup",
        "5",
        "--compare-threads",
        "1,2",
        "--rounds",
        "3",
    ]);
    assert_eq!(text.matches("\nround ").count(), 3, "{text}");
    for t in ["threads 1: median ", "threads 2: median "] {
        assert!(text.contains(t), "{text}");
    }
    let speed_up = text
        .lines()
        .find_map(|l| l.strip_prefix("speed-up 1 -> 2 threads: "))
        .unwrap_or_else(|| panic!("no speed-up line:\n{text}"));
    let ratio: f64 = speed_up.split(' ').next().unwrap().parse().unwrap();
    assert!(ratio.is_finite() && ratio > 0.0, "{speed_up}");
    let last: Vec<&str> = text.lines().rev().take(3).collect();
    assert!(last[2].starts_with("steps/s: "), "{text}");
    assert!(last[0].starts_with("bytes/grain: "), "{text}");
    let prepared = out_dir.join("prepared.dem");
    for (args, says) in [
        (
            &["--compare-threads", "2"][..],
            "at least two thread counts",
        ),
        (
            &["--compare-threads", "1,2", "--rounds", "0"][..],
            "--rounds 0",
        ),
        (
            &["--compare-threads", "1,2", "--steps", "0"][..],
            "--steps 0",
        ),
        (
            &["--compare-threads", "1,4096"][..],
            "above the most allowed",
        ),
        (
            &["--compare-threads", "1,2", "--threads", "2"][..],
            "cannot be used with",
        ),
        (&["--rounds", "3"][..], "--compare-threads"),
    ] {
        let mut all = vec!["bench", "--state", s(&prepared)];
        all.extend_from_slice(args);
        let err = fails(&all);
        assert!(err.contains(says), "dem {all:?}: {err}");
    }

    // re-plot, convert
    std::fs::remove_file(out_dir.join("plots/stress.png")).unwrap();
    ok(&["plot", s(&out_dir)]);
    assert_png(&out_dir.join("plots/stress.png"));
    let data = dir.join("final.data");
    ok(&[
        "convert",
        s(&out_dir.join("checkpoints/ckpt-000000002600.dem")),
        s(&data),
    ]);
    assert!(
        std::fs::read_to_string(&data)
            .unwrap()
            .contains("152 atoms")
    );
    // running again into the same folder finds it finished
    let again = ok(&["run", s(&small_study()), "--out", s(&out_dir)]);
    assert!(again.contains("finished before"), "{again}");
}

#[test]
fn resume_is_bitwise_exact() {
    let dir = scratch("resume");
    let whole = dir.join("whole");
    let parts = dir.join("parts");
    ok(&["run", s(&small_study()), "--out", s(&whole)]);
    let stage = |dir: &Path| {
        let run: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
        (
            run["status"].as_str().map(String::from),
            run["stage"].as_str().map(String::from),
        )
    };
    // the preparation (2000 shrink + 800 FIRE steps) stops at step 1000, a sync step
    // (multiples of 500 here), with a checkpoint of its own
    let first = ok(&[
        "run",
        s(&small_study()),
        "--out",
        s(&parts),
        "--stop-after",
        "1000",
    ]);
    assert!(first.contains("dem resume"), "{first}");
    assert_eq!(
        stage(&parts),
        (Some("stopped".into()), Some("preparation".into()))
    );
    assert!(
        parts
            .join("checkpoints/preparation/ckpt-000000001000.dem")
            .is_file()
    );
    assert!(!parts.join("prepared.dem").exists());
    // 2300 more: 1800 to finish the preparation, then the shear stops at its step
    // 500 (its clock starts at 0)
    let second = ok(&["resume", s(&parts), "--stop-after", "2300"]);
    assert!(second.contains("preparation: resuming from"), "{second}");
    assert!(!parts.join("checkpoints/preparation").exists());
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(parts.join("run.json")).unwrap()).unwrap();
    assert_eq!(
        (run["step"].as_u64(), run["stage"].as_str()),
        (Some(500), Some("shear"))
    );
    // 2000 more: the stop comes at 2500, inside the relaxation; then the rest
    let third = ok(&["resume", s(&parts), "--stop-after", "2000"]);
    assert!(third.contains("resuming from"), "{third}");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(parts.join("run.json")).unwrap()).unwrap();
    assert_eq!(
        (run["step"].as_u64(), run["stage"].as_str()),
        (Some(2500), Some("relax"))
    );
    ok(&["resume", s(&parts)]);
    for f in [
        "prepared.dem",
        "prepared.data",
        "checkpoints/ckpt-000000002600.dem",
        "checkpoints/ckpt-000000002000.dem",
        "thermo.csv",
        "mixing.csv",
        "profiles.csv",
        "walls.csv",
        "fields.csv",
        "relax.csv",
        "dumps/dump.000000002000.lammpstrj",
        "dumps/grains.pvd",
    ] {
        let a = std::fs::read(whole.join(f)).unwrap();
        let b = std::fs::read(parts.join(f)).unwrap();
        assert!(
            a == b,
            "{f} differs between the run in one go and the resumed run"
        );
    }
}

#[test]
fn a_stopped_preparation_continues_bitwise_and_refuses_another_study() {
    let dir = scratch("prepare-resume");
    let whole = dir.join("whole");
    let parts = dir.join("parts");
    ok(&["prepare", "--config", s(&small_study()), "--out", s(&whole)]);
    // stops in the shrink, then in the relaxation (shrink 2000 steps, sync every 500)
    for (k, stop) in [(1, "700"), (2, "1500")] {
        let out = ok(&[
            "prepare",
            "--config",
            s(&small_study()),
            "--out",
            s(&parts),
            "--stop-after",
            stop,
        ]);
        assert!(out.contains("preparation stopped after"), "{k}: {out}");
        assert_eq!(out.contains("resuming from"), k == 2, "{k}: {out}");
    }
    assert!(
        parts
            .join("checkpoints/preparation/ckpt-000000002500.dem")
            .is_file()
    );
    // another study into the same folder: refused, the checkpoints kept
    let other = dir.join("other.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(small_study())
            .unwrap()
            .replace("shrink_steps = 2000", "shrink_steps = 2100"),
    )
    .unwrap();
    let refused = fails(&["prepare", "--config", s(&other), "--out", s(&parts)]);
    assert!(refused.contains("another study"), "{refused}");
    assert!(parts.join("checkpoints/preparation").is_dir());
    let last = ok(&["prepare", "--config", s(&small_study()), "--out", s(&parts)]);
    assert!(
        last.contains("shrink 2000/2000 steps, relax 500 steps"),
        "{last}"
    );
    assert!(!parts.join("checkpoints/preparation").exists());
    for f in ["prepared.dem", "prepared.data"] {
        assert!(
            std::fs::read(whole.join(f)).unwrap() == std::fs::read(parts.join(f)).unwrap(),
            "{f} differs between the preparation in one go and the resumed one"
        );
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(parts.join("prepare.json")).unwrap())
            .unwrap();
    assert!(report["wall_time_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn resume_falls_back_past_a_corrupt_checkpoint() {
    let dir = scratch("fallback");
    let parts = dir.join("parts");
    ok(&[
        "run",
        s(&small_study()),
        "--out",
        s(&parts),
        "--stop-after",
        "4300",
    ]);
    // 2800 preparation steps, then the shear: checkpoints at 500 and 1000 (scheduled)
    // and 1500 (stop); corrupt the newest
    let newest = parts.join("checkpoints/ckpt-000000001500.dem");
    let mut bytes = std::fs::read(&newest).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 0xff;
    std::fs::write(&newest, bytes).unwrap();
    let out = ok(&["resume", s(&parts)]);
    assert!(
        out.contains("skipped checkpoint") && out.contains("step 1000"),
        "{out}"
    );
    let out = run(&["resume", s(&dir.join("nothing-here"))]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a run folder"));
}

#[test]
fn sweep_gathers_the_steady_table() {
    let dir = scratch("sweep");
    let base = std::fs::read_to_string(small_study()).unwrap();
    let study = base
        .replace("strain = 0.1979", "strain = 0.04")
        .replace("relax = true", "relax = false")
        .replace(
            "interval_steps = 100",
            "interval_steps = 0\ninterval_strain = 0.002",
        )
        .replace("steady_window_strain = 0.1", "steady_window_strain = 0.02")
        + "\n[sweep]\nstrain_rates_tcol = [2.4e-3, 4.8e-3, 9.6e-3]\n";
    let file = dir.join("sweep.toml");
    std::fs::write(&file, study).unwrap();
    let out_dir = dir.join("out");
    ok(&["run", s(&file), "--out", s(&out_dir)]);
    let rows = assert_columns(
        &out_dir.join("steady.csv"),
        &["strain_rate_tcol", "P_kn", "tau_kn", "P_kn_error"],
    );
    assert_eq!(rows.len(), 3);
    assert_png(&out_dir.join("plots/rate_dependence.png"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert!(
        summary["bagnold_pressure"]
            .as_array()
            .is_some_and(|a| a.len() == 1),
        "{summary}"
    );
    // again: every point is skipped
    let again = ok(&["run", s(&file), "--out", s(&out_dir)]);
    assert_eq!(again.matches("skipped").count(), 3, "{again}");
}

#[test]
fn the_shipped_studies_are_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../studies");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = ok(&["config", "check", s(&path)]);
            assert!(out.contains("valid"), "{}: {out}", path.display());
            checked += 1;
        }
    }
    assert!(checked > 0, "no study in {}", dir.display());
}
