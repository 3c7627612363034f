//! Nothing lost, nothing silent: bad input, blow-ups and crashes, on the small system
//! of `cli.rs` (152 grains, types 1-6, L = 12).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn run(args: &[&str]) -> Output {
    dem().args(args).output().expect("the dem binary runs")
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ok(args: &[&str]) -> String {
    let out = run(args);
    let (stdout, stderr) = text(&out);
    assert!(
        out.status.success(),
        "dem {args:?} failed ({:?})\nstdout:\n{stdout}\nstderr:\n{stderr}",
        out.status
    );
    stdout
}

fn small_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/small.toml"))
        .unwrap()
}

/// The small study with `from` replaced by `to` (which must occur).
fn edited(edits: &[(&str, &str)]) -> String {
    let mut t = small_text();
    for (from, to) in edits {
        assert!(t.contains(from), "{from} not in the small study");
        t = t.replacen(from, to, 1);
    }
    t
}

/// A fresh folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("dem-robust-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Checkpoint steps in `dir/checkpoints`, ascending.
fn checkpoint_steps(dir: &Path) -> Vec<u64> {
    let mut steps: Vec<u64> = std::fs::read_dir(dir.join("checkpoints"))
        .map(|rd| {
            rd.filter_map(|e| {
                let name = e.ok()?.file_name().into_string().ok()?;
                name.strip_prefix("ckpt-")?
                    .strip_suffix(".dem")?
                    .parse()
                    .ok()
            })
            .collect()
        })
        .unwrap_or_default();
    steps.sort_unstable();
    steps
}

/// A time step 100x the paper's (1e-3 instead of 1e-5), checkpoints at every step.
fn unstable_study() -> String {
    edited(&[
        ("[engine]\n", "[engine]\ntime_step = 1e-3\n"),
        (
            "checkpoint_interval_steps = 500",
            "checkpoint_interval_steps = 1\nkeep_checkpoints = 2",
        ),
    ])
}

#[test]
fn unstable_time_step_is_refused_then_blows_up_with_a_report() {
    let dir = scratch("blowup");
    let file = dir.join("unstable.toml");
    std::fs::write(&file, unstable_study()).unwrap();
    let out_dir = dir.join("out");

    // refused by the study check, before anything is computed or written
    let out = run(&["run", s(&file), "--out", s(&out_dir)]);
    let (stdout, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(stderr.contains("`engine.time_step` = 0.001"), "{stderr}");
    assert!(
        stderr.contains("exceeds the stability bound 2.425356e-5"),
        "{stderr}"
    );
    assert!(stderr.contains("--allow-unstable"), "{stderr}");
    assert!(!out_dir.exists(), "nothing written for a refused study");
    let out = run(&["config", "check", s(&file)]);
    assert_eq!(out.status.code(), Some(1));

    // allowed explicitly: it runs, blows up, reports, keeps the last good checkpoint
    let out = run(&["run", s(&file), "--out", s(&out_dir), "--allow-unstable"]);
    let (stdout, stderr) = text(&out);
    assert_eq!(
        out.status.code(),
        Some(3),
        "exit status 3 for a blow-up\n{stdout}\n{stderr}"
    );
    assert!(
        stderr.contains("warning: ") && stderr.contains("running anyway"),
        "{stderr}"
    );
    let report = std::fs::read_to_string(out_dir.join("blowup.txt")).expect("blowup.txt");
    assert!(stderr.contains(report.trim_end()), "the report is printed");
    let step: u64 = report
        .split("blew up at step ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no step in\n{report}"));
    assert!(step >= 2, "a step after at least one checkpoint: {report}");
    // a step 41x the bound lets grains overlap deeply or jump through a wall within one
    // step: the report names whichever the guard met first, with its hint
    let overlap = report.contains("what: grains ");
    let through = report.contains("went through the top wall")
        || report.contains("went through the bottom wall");
    assert!(overlap || through, "an overlap or a crossing:\n{report}");
    let hint = if overlap {
        "hint: usual causes: a time step too large for the contact stiffness"
    } else {
        "hint: a grain goes through a flat wall"
    };
    assert!(report.contains(hint), "{hint:?} missing from\n{report}");
    for needle in [
        "BLOW-UP: the shear stage blew up at step",
        "engine.max_overlap_ratio",
        "grains (ids): ",
        "position [",
        "velocity [",
        "engine.time_step = 1e-3",
        "stability bound 2.425356e-5",
        "material.kn = 1.7e7",
        "next: lower engine.time_step (at most 2.425e-5)",
        "no checkpoint of the broken state was written and no older checkpoint was deleted",
    ] {
        assert!(report.contains(needle), "{needle:?} missing from\n{report}");
    }
    // checkpoints at every step before the blow-up, rotated to 2; none of the broken
    // step; the report names the newest
    let steps = checkpoint_steps(&out_dir);
    assert_eq!(steps, vec![step - 2, step - 1], "{report}");
    let newest = out_dir
        .join("checkpoints")
        .join(format!("ckpt-{:012}.dem", step - 1));
    assert!(
        report.contains(&format!(
            "last good state: {} (step {})",
            newest.display(),
            step - 1
        )),
        "{report}"
    );
    ok(&["convert", s(&newest), s(&dir.join("last-good.data"))]);
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["status"], "blew-up");
    assert_eq!(info["stage"], "shear", "the stage that blew up");
    assert!(
        !out_dir.join("summary.json").exists(),
        "no analysis of a broken run"
    );

    // resuming continues from the kept checkpoint and blows up at the same step
    let out = run(&["resume", s(&out_dir)]);
    assert_eq!(out.status.code(), Some(1), "resume enforces the bound too");
    assert!(text(&out).1.contains("--allow-unstable"));
    let out = run(&["resume", s(&out_dir), "--allow-unstable"]);
    let (stdout, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(3), "{stdout}\n{stderr}");
    assert!(
        stdout.contains(&format!("resuming from {}", newest.display())),
        "{stdout}"
    );
    assert!(
        stderr.contains(&format!("blew up at step {step} ")),
        "{stderr}"
    );
    assert_eq!(checkpoint_steps(&out_dir), vec![step - 2, step - 1]);

    // dem shear and dem relax of the prepared state blow up the same way
    for (cmd, stage) in [("shear", "shear"), ("relax", "relax")] {
        let sub = dir.join(cmd);
        let out = run(&[
            cmd,
            "--state",
            s(&out_dir.join("prepared.dem")),
            "--config",
            s(&file),
            "--out",
            s(&sub),
            "--allow-unstable",
        ]);
        let (stdout, stderr) = text(&out);
        assert_eq!(out.status.code(), Some(3), "{cmd}\n{stdout}\n{stderr}");
        let report = std::fs::read_to_string(sub.join("blowup.txt")).expect("blowup.txt");
        assert!(
            report.contains(&format!("BLOW-UP: the {stage} stage blew up at step")),
            "{report}"
        );
    }

    // the exit status is documented
    let help = ok(&["run", "--help"]);
    assert!(help.contains("3 the run blew up"), "{help}");
    assert!(help.contains("--allow-unstable"), "{help}");
    assert!(ok(&["--help"]).contains("3 the run blew up"));
}

#[test]
fn blow_up_in_the_preparation_is_reported() {
    let dir = scratch("blowup-prep");
    let file = dir.join("prep.toml");
    // preparation.time_step 40x its default (5e-5)
    std::fs::write(
        &file,
        edited(&[(
            "shrink_steps = 2000",
            "shrink_steps = 2000\ntime_step = 2e-3",
        )]),
    )
    .unwrap();
    let out_dir = dir.join("out");
    // above the preparation's stability bound: refused by the study check, run as a
    // test of the blow-up guard only when allowed
    let out = run(&["run", s(&file), "--out", s(&out_dir)]);
    let (stdout, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("`preparation.time_step` = 0.002") && stderr.contains("--allow-unstable"),
        "{stderr}"
    );
    let out = run(&["run", s(&file), "--out", s(&out_dir), "--allow-unstable"]);
    let (stdout, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(3), "{stdout}\n{stderr}");
    let report = std::fs::read_to_string(out_dir.join("blowup.txt")).expect("blowup.txt");
    assert!(
        report.contains("BLOW-UP: the preparation stage blew up at step"),
        "{report}"
    );
    assert!(report.contains("2e-3 in this stage"), "{report}");
    assert!(
        report.contains("the newest checkpoint in") && report.contains("checkpoints/preparation"),
        "{report}"
    );
    assert!(report.contains("lower preparation.time_step"), "{report}");
    assert!(!out_dir.join("prepared.dem").exists());
    assert!(checkpoint_steps(&out_dir).is_empty());
}

#[test]
fn output_folder_preflight() {
    let dir = scratch("preflight");
    let study = dir.join("small.toml");
    std::fs::write(&study, small_text()).unwrap();

    // missing, several levels deep: created
    let deep = dir.join("a/b/c");
    ok(&["prepare", "--config", s(&study), "--out", s(&deep)]);
    assert!(deep.join("prepared.dem").is_file());

    // a file where the folder should be, a path under a regular file, a file where a
    // sub-folder goes: each a clear error before any computation
    let file = dir.join("a-file");
    std::fs::write(&file, "not a folder\n").unwrap();
    let under = file.join("sub");
    let blocked = dir.join("blocked");
    std::fs::create_dir_all(&blocked).unwrap();
    std::fs::write(blocked.join("checkpoints"), "in the way\n").unwrap();
    let cases: [(&Path, String); 3] = [
        (
            &file,
            format!(
                "the output folder {} is a file, not a folder",
                file.display()
            ),
        ),
        (
            &under,
            format!(
                "cannot create the output folder {}: {} is a file, not a folder",
                under.display(),
                file.display()
            ),
        ),
        (
            &blocked,
            format!(
                "{} is a file, but the run writes a folder there",
                blocked.join("checkpoints").display()
            ),
        ),
    ];
    for (out_dir, message) in &cases {
        for args in [
            vec!["run", s(&study), "--out", s(out_dir)],
            vec!["prepare", "--config", s(&study), "--out", s(out_dir)],
        ] {
            let out = run(&args);
            let (stdout, stderr) = text(&out);
            assert_eq!(out.status.code(), Some(1), "{args:?}\n{stdout}\n{stderr}");
            assert!(stderr.contains(message.as_str()), "{args:?}: {stderr}");
            assert!(
                !stdout.contains("preparation: placed"),
                "{args:?}: computed before failing:\n{stdout}"
            );
        }
    }
    assert_eq!(
        std::fs::read_to_string(&file).unwrap(),
        "not a folder\n",
        "the file is left alone"
    );

    // read-only: only where permissions bind (not as root, which the tests may run as)
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let ro = dir.join("read-only");
        std::fs::create_dir_all(&ro).unwrap();
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
        let binds = std::fs::write(ro.join("probe"), "x").is_err();
        if binds {
            let out = run(&["run", s(&study), "--out", s(&ro)]);
            assert_eq!(out.status.code(), Some(1));
            let (stdout, stderr) = text(&out);
            assert!(stderr.contains("is not writable"), "{stderr}");
            assert!(!stdout.contains("preparation: placed"));
        } else {
            eprintln!(
                "note: running as root, a read-only folder is writable; that case is not tested here"
            );
        }
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
}

#[test]
fn physical_preflight_names_the_key() {
    let dir = scratch("physical");
    let cases = [
        // box smaller than the largest grain (diameter 4.269)
        (("length = 12.0", "length = 3.0"), "box.length"),
        (
            (
                "diameter = 1.23, mass = 2.504",
                "diameter = 0.0, mass = 2.504",
            ),
            "powder.types[1].diameter",
        ),
        (
            (
                "diameter = 1.944, mass = 5.161",
                "diameter = 1.944, mass = -5.161",
            ),
            "powder.types[2].mass",
        ),
        (
            ("diameter = 1.0, mass = 1.0", "diameter = 1.0, mass = 0.0"),
            "powder.types[0].mass",
        ),
        (
            ("volume_fraction = 0.6", "volume_fraction = 0.8"),
            "powder.volume_fraction",
        ),
        (
            ("volume_fraction = 0.6", "volume_fraction = 0.0"),
            "powder.volume_fraction",
        ),
        // plans no machine can run: more grains than the engine indexes, cubes far
        // below a grain, step counts beyond any run (refused before any allocation)
        (("length = 12.0", "length = 1e7"), "box.length"),
        (("cube = 6.0", "cube = 0.01"), "sampling.cube"),
        (("strain = 0.1979", "strain = 1e300"), "shear.strain"),
    ];
    for (k, ((from, to), key)) in cases.iter().enumerate() {
        let file = dir.join(format!("case{k}.toml"));
        std::fs::write(&file, edited(&[(from, to)])).unwrap();
        let out_dir = dir.join(format!("out{k}"));
        let out = run(&["run", s(&file), "--out", s(&out_dir)]);
        let (stdout, stderr) = text(&out);
        assert_eq!(out.status.code(), Some(1), "{key}: {stdout}\n{stderr}");
        assert!(stderr.contains(&format!("`{key}`")), "{key}: {stderr}");
        assert!(!out_dir.exists(), "{key}: nothing computed or written");
    }
}

/// A small deterministic generator (SplitMix64) for the kill moments.
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Starts `dem args`, kills it with SIGKILL after `after` (or lets it finish first).
/// Returns whether it was killed.
fn kill_after(args: &[&str], after: Duration) -> bool {
    let mut child = dem()
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(status.success(), "dem {args:?} failed: {status:?}");
            return false;
        }
        if start.elapsed() >= after {
            child.kill().unwrap();
            child.wait().unwrap();
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Every file of a run folder that must not depend on interruptions (relative
/// paths; the wall-clock ones, run.json, prepare.*, README.txt and plots/, left out).
fn comparable_files(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for sub in ["", "checkpoints", "dumps"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let e = e.unwrap();
            let name = e.file_name().into_string().unwrap();
            if !e.file_type().unwrap().is_file() || name.starts_with('.') {
                continue;
            }
            if [
                "run.json",
                "README.txt",
                "prepare.json",
                "prepare.txt",
                "study.toml",
            ]
            .contains(&name.as_str())
            {
                continue;
            }
            out.push(if sub.is_empty() {
                name
            } else {
                format!("{sub}/{name}")
            });
        }
    }
    out.sort();
    out
}

#[test]
fn killed_runs_resume_to_the_same_bits() {
    let dir = scratch("crash");
    // longer than cli.rs's run (shrink 10000 steps, shear 20000, relaxation 600) so
    // that kills land at random places; checkpoints every 200 steps
    let study_text = edited(&[
        ("shrink_steps = 2000", "shrink_steps = 10000"),
        ("strain = 0.1979", "strain = 1.979"),
        (
            "checkpoint_interval_steps = 500",
            "checkpoint_interval_steps = 200",
        ),
    ]);
    let study = dir.join("crash.toml");
    std::fs::write(&study, &study_text).unwrap();

    // the uninterrupted run, timing its preparation (until prepared.dem appears)
    let whole = dir.join("whole");
    let start = Instant::now();
    let mut child = dem()
        .args(["run", s(&study), "--out", s(&whole)])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut t_prep = None;
    let status = loop {
        if t_prep.is_none() && whole.join("prepared.dem").exists() {
            t_prep = Some(start.elapsed());
        }
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    assert!(status.success());
    let t_total = start.elapsed().as_secs_f64();
    let t_prep = t_prep.expect("prepared.dem appeared").as_secs_f64();
    eprintln!("uninterrupted: {t_total:.2} s, preparation {t_prep:.2} s");

    let parts = dir.join("parts");
    let mut rng = Rng(0x5eed_0008);
    // kill 1: inside the preparation (it checkpoints every 500 steps in this study)
    let at = Duration::from_secs_f64(t_prep * (0.15 + 0.35 * rng.unit()));
    assert!(kill_after(&["run", s(&study), "--out", s(&parts)], at));
    let prep_killed = !parts.join("prepared.dem").exists();
    eprintln!("kill 1 after {at:?}: during the preparation: {prep_killed}");
    assert!(
        prep_killed,
        "the first kill was meant to land in the preparation ({at:?} of {t_prep:.2} s)"
    );
    assert!(checkpoint_steps(&parts).is_empty());
    let prep_checkpoints = parts.join("checkpoints/preparation");
    let resumable = std::fs::read_dir(&prep_checkpoints).is_ok_and(|d| {
        d.flatten()
            .any(|e| e.file_name().to_string_lossy().ends_with(".dem"))
    });
    eprintln!("preparation checkpoints after kill 1: {resumable}");
    // the first resume says where the preparation continues from (its newest
    // checkpoint, or the beginning); killed during the shear or relaxation, at random
    // moments
    let mut first = true;
    let mut landed = 0;
    for k in 0..3 {
        // each resumed process runs for 10-30% of the uninterrupted run's time
        let at = Duration::from_secs_f64(t_total * (0.1 + 0.2 * rng.unit()));
        if first {
            // see the message, then kill a fresh resume
            let mut child = dem()
                .args(["resume", s(&parts)])
                .stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            let mut reader = std::io::BufReader::new(child.stdout.take().unwrap());
            let mut line = String::new();
            for _ in 0..10 {
                line.clear();
                if std::io::BufRead::read_line(&mut reader, &mut line).unwrap() == 0
                    || line.contains("no checkpoint")
                    || line.contains("preparation: resuming from")
                {
                    break;
                }
            }
            child.kill().unwrap();
            child.wait().unwrap();
            if resumable {
                assert!(line.contains("preparation: resuming from"), "{line}");
            } else {
                assert!(
                    line.contains("no checkpoint and no prepared state")
                        && line.contains("starts from the beginning"),
                    "{line}"
                );
            }
            first = false;
        }
        let killed = kill_after(&["resume", s(&parts)], at);
        if killed && !checkpoint_steps(&parts).is_empty() {
            landed += 1;
        }
        eprintln!(
            "kill {} after {at:?}: killed {killed}, checkpoints {:?}",
            k + 2,
            checkpoint_steps(&parts)
        );
    }
    // (timings vary with the machine's load: at least two of the three must have
    // landed after the preparation, while the shear or relaxation ran)
    assert!(
        landed >= 2,
        "only {landed} kills landed in the shear or relaxation"
    );
    let last = ok(&["resume", s(&parts)]);
    assert!(
        last.contains("done:") || last.contains("finished before"),
        "{last}"
    );
    let a = comparable_files(&whole);
    let b = comparable_files(&parts);
    assert_eq!(a, b, "the same files");
    for f in ["thermo.csv", "mixing.csv", "relax.csv", "summary.json"] {
        assert!(a.contains(&f.to_string()), "{f} missing");
    }
    assert!(a.iter().any(|f| f == "checkpoints/ckpt-000000020600.dem"));
    for f in &a {
        assert!(
            std::fs::read(whole.join(f)).unwrap() == std::fs::read(parts.join(f)).unwrap(),
            "{f} differs between the uninterrupted and the killed-and-resumed run"
        );
    }
}

#[test]
fn resume_takes_the_time_step_from_the_checkpoint() {
    let dir = scratch("resume-dt");
    let out_dir = dir.join("run");
    let study = dir.join("small.toml");
    std::fs::write(&study, small_text()).unwrap();
    // 2800 steps of preparation, then the shear stops at its step 500 (a sync step)
    let first = ok(&[
        "run",
        s(&study),
        "--out",
        s(&out_dir),
        "--stop-after",
        "3300",
    ]);
    assert!(first.contains("dem resume"), "{first}");
    assert!(out_dir.join("checkpoints/ckpt-000000000500.dem").is_file());
    // the run folder's study now asks for another time step than the checkpoint's
    let in_folder = out_dir.join("study.toml");
    let changed = small_text().replacen("threads = 2", "threads = 2\ntime_step = 8e-6", 1);
    assert_ne!(changed, small_text());
    std::fs::write(&in_folder, &changed).unwrap();
    let before = std::fs::read(out_dir.join("thermo.csv")).unwrap();
    let out = run(&["resume", s(&out_dir)]);
    let (stdout, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{stderr}");
    // the error names both values and the way out
    for needle in [
        "1e-5",
        "8e-6",
        "--time-step-override",
        "ckpt-000000000500.dem",
    ] {
        assert!(stderr.contains(needle), "{needle} missing:\n{stderr}");
    }
    // and nothing in the folder changed
    assert_eq!(std::fs::read(out_dir.join("thermo.csv")).unwrap(), before);
    // with the explicit override the run continues with the study's time step
    let out = ok(&["resume", s(&out_dir), "--time-step-override"]);
    assert!(out.contains("done: results in"), "{out}");
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["status"], "finished");
    assert_eq!(info["time_step"].as_f64(), Some(8e-6));
}

/// A study estimated above the memory allowed is refused before anything is allocated,
/// naming the estimate and the limit; the same study within the limit's reach passes
/// this check (here: its preparation starts).
#[test]
fn a_study_too_large_for_the_memory_allowed_is_refused_with_its_estimate() {
    let dir = scratch("max-memory");
    let file = dir.join("large.toml");
    std::fs::write(&file, edited(&[("length = 12.0", "length = 1000.0")])).unwrap();
    let out_dir = dir.join("out");
    let out = run(&["run", s(&file), "--out", s(&out_dir), "--max-memory", "1G"]);
    let (stdout, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(stderr.contains("the study needs about"), "{stderr}");
    assert!(
        stderr.contains("more than the 1.000 GiB allowed by --max-memory"),
        "{stderr}"
    );
    assert!(!out_dir.join("checkpoints").exists(), "nothing computed");
    let out = run(&[
        "run",
        s(&file),
        "--out",
        s(&out_dir),
        "--max-memory",
        "lots",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).1.contains("not a size"));
    let small = dir.join("small.toml");
    std::fs::write(&small, small_text()).unwrap();
    let out = run(&[
        "prepare",
        "--config",
        s(&small),
        "--out",
        s(&dir.join("prepared")),
        "--max-memory",
        "1K",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out).1.contains("allowed by --max-memory"));
}
