//! Issue 22 through the binary: a study that names a granular contact model in
//! `[material.contact]` runs with it (JKR cohesion with rolling resistance here), its
//! run stopped and resumed writes the same bytes as the run that never stopped (the
//! models' histories are in the checkpoint), `dem bench` times it, and a study whose
//! models make no sense together is refused before any work, naming the key.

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
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("dem-cli-contact-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// JKR with Tsuji damping, Mindlin friction and rolling resistance; `E` gives the
/// paper's `k_n = 4/3 E* = 17e6`, so the small study's time step and scales hold.
const JKR_ROLLING: &str = r#"
[material.contact]
normal = { model = "jkr", material = { youngs_modulus = 2.3205e7, poisson_ratio = 0.3 }, surface_energy = 500.0 }
damping = { model = "tsuji", restitution = 0.5 }
tangential = { model = "mindlin", stiffness = 6.5e6, damping_ratio = 0.9, friction = 0.5 }
rolling = { model = "sds", stiffness = 2e5, damping = 100.0, friction = 0.1 }
"#;

/// The small test study (152 grains of types 1–6 in a box of side 12) with `extra`
/// appended, without its relaxation.
fn study(dir: &Path, extra: &str) -> PathBuf {
    let small = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/small.toml");
    let text = std::fs::read_to_string(small)
        .unwrap()
        .replace("relax = true", "relax = false");
    let path = dir.join("study.toml");
    std::fs::write(&path, format!("{text}\n{extra}")).unwrap();
    path
}

/// The pressure column of `thermo.csv`, row by row.
fn pressures(dir: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("thermo.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = header.iter().position(|h| *h == "P_kn").unwrap();
    lines
        .map(|l| l.split(',').nth(column).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn a_cohesive_study_runs_resumes_bitwise_and_differs_from_the_papers_law() {
    let dir = scratch("jkr");
    let path = study(&dir, JKR_ROLLING);
    let whole = dir.join("whole");
    ok(&["run", s(&path), "--out", s(&whole)]);
    let parts = dir.join("parts");
    ok(&["run", s(&path), "--out", s(&parts), "--stop-after", "3000"]);
    ok(&["resume", s(&parts)]);
    for f in ["thermo.csv", "walls.csv", "mixing.csv"] {
        let a = std::fs::read(whole.join(f)).unwrap();
        let b = std::fs::read(parts.join(f)).unwrap();
        assert!(a == b, "{f} differs after the resume");
    }
    // the study as run keeps the model, and not the paper's law's keys
    let kept = std::fs::read_to_string(whole.join("study.toml")).unwrap();
    assert!(kept.contains("jkr") && kept.contains("sds"), "{kept}");
    // the paper's law on the same study gives another run
    let paper_dir = dir.join("paper");
    ok(&["run", s(&study(&dir, "")), "--out", s(&paper_dir)]);
    let (jkr, paper) = (pressures(&whole), pressures(&paper_dir));
    assert_eq!(jkr.len(), paper.len());
    assert!(jkr.iter().zip(&paper).any(|(a, b)| a != b));
    assert!(jkr.iter().all(|p| p.is_finite()));
}

#[test]
fn bench_times_a_chosen_model() {
    let dir = scratch("bench");
    let path = study(&dir, JKR_ROLLING);
    let out = ok(&["bench", "--config", s(&path), "--steps", "200"]);
    assert!(out.contains("steps/s: "), "{out}");
    assert!(out.contains("grain-steps/s: "), "{out}");
}

#[test]
fn nonsense_combinations_are_refused_before_any_work() {
    let dir = scratch("refused");
    let cases = [
        // Mindlin's spring on the linear normal spring
        (
            JKR_ROLLING.replace(
                "normal = { model = \"jkr\", material = { youngs_modulus = 2.3205e7, poisson_ratio = 0.3 }, surface_energy = 500.0 }",
                "normal = { model = \"hooke\", stiffness = 1.7e7 }",
            ),
            "material.contact",
        ),
        // the paper's law's friction beside a chosen model
        (format!("[material]\nfriction = 0.3\n{JKR_ROLLING}"), "material.friction"),
        // cohesion on a model that has none
        (JKR_ROLLING.replace("\"jkr\"", "\"hertz/material\""), "surface_energy"),
    ];
    for (k, (extra, key)) in cases.iter().enumerate() {
        let path = study(&dir, extra);
        let out_dir = dir.join(format!("run-{k}"));
        let out = run(&["run", s(&path), "--out", s(&out_dir)]);
        assert_eq!(out.status.code(), Some(1), "case {k}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains(key),
            "case {k}: `{key}` not named in {stderr}"
        );
        assert!(!out_dir.exists(), "case {k}: the output folder was touched");
    }
}
