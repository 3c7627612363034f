//! The run folder's lock, SIGTERM, the thread cap and the messages of issue 24, on the
//! small test system (152 grains).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn run(args: &[&str]) -> Output {
    dem().args(args).output().expect("the dem binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn ok(args: &[&str]) -> Output {
    let out = run(args);
    assert!(
        out.status.success(),
        "dem {args:?} failed ({:?})\nstdout:\n{}\nstderr:\n{}",
        out.status,
        text(&out.stdout),
        text(&out.stderr)
    );
    out
}

/// A fresh folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("dem-hardening-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn small_study() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/small.toml")
}

/// The small study sheared to `strain` (no relaxation): long enough for a second
/// process or a signal to arrive while it shears.
fn long_study(dir: &Path, strain: f64) -> PathBuf {
    let small = std::fs::read_to_string(small_study()).unwrap();
    let text = small
        .replace("strain = 0.1979", &format!("strain = {strain}"))
        .replace("relax = true", "relax = false")
        .replace(
            "checkpoint_interval_steps = 500",
            "checkpoint_interval_steps = 5000",
        );
    assert_ne!(text, small, "the small study's keys moved");
    let path = dir.join("long.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn spawn(args: &[&str]) -> Child {
    dem()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the dem binary starts")
}

/// Data rows of a CSV file (lines neither comments nor the header).
fn rows(path: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(String::from)
        .collect()
}

/// Waits (at most two minutes) until the shear of the run in `dir` wrote rows, failing
/// if the process ends first.
fn wait_for_shear(child: &mut Child, dir: &Path) {
    let start = Instant::now();
    while rows(&dir.join("thermo.csv")).len() < 2 {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before its shear wrote rows");
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no thermo.csv rows after two minutes"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn run_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap()
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, usize::from)
}

#[test]
fn a_second_process_into_a_live_run_folder_is_refused_and_the_first_finishes_whole() {
    let dir = scratch("lock");
    let study = long_study(&dir, 10.0);
    let out = dir.join("run");
    let mut first = spawn(&["run", s(&study), "--out", s(&out)]);
    wait_for_shear(&mut first, &out);
    let pid = first.id().to_string();
    let before = std::fs::read(out.join("study.toml")).unwrap();
    for args in [
        vec!["run", s(&study), "--out", s(&out)],
        vec!["resume", s(&out)],
        vec!["plot", s(&out)],
    ] {
        let second = run(&args);
        let err = text(&second.stderr);
        assert_eq!(second.status.code(), Some(1), "dem {args:?}: {err}");
        assert!(err.contains(&format!("pid {pid}")), "dem {args:?}: {err}");
        assert!(err.contains(s(&out)), "dem {args:?}: {err}");
        assert!(err.contains("in use by another dem process"), "{err}");
    }
    // the refusals came while the first still ran (else they prove nothing)
    assert!(
        first.try_wait().unwrap().is_none(),
        "the first run ended before the second process was refused; lengthen the study"
    );
    assert_eq!(std::fs::read(out.join("study.toml")).unwrap(), before);
    let done = first.wait_with_output().unwrap();
    assert!(
        done.status.success(),
        "the first run failed ({:?}):\n{}",
        done.status,
        text(&done.stderr)
    );
    assert!(text(&done.stdout).contains("done: results in"));
    assert!(out.join("summary.json").is_file());
    let info = run_json(&out);
    assert_eq!(info["status"].as_str(), Some("finished"));
    let last_step = info["shear_steps"].as_u64().unwrap();
    let last_row = rows(&out.join("thermo.csv")).pop().unwrap();
    assert_eq!(
        last_row.split(',').next().unwrap().parse::<u64>().unwrap(),
        last_step,
        "thermo.csv is cut: its last row is {last_row}"
    );
    // the lock went with the process: the folder is free again
    let again = ok(&["run", s(&study), "--out", s(&out)]);
    assert!(text(&again.stdout).contains("finished before"));
}

#[test]
fn sigterm_mid_shear_checkpoints_exits_130_and_resumes_bitwise() {
    let dir = scratch("sigterm");
    let study = long_study(&dir, 4.0);
    let whole = dir.join("whole");
    let parts = dir.join("parts");
    ok(&["run", s(&study), "--out", s(&whole)]);

    let mut child = spawn(&["run", s(&study), "--out", s(&parts)]);
    wait_for_shear(&mut child, &parts);
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(kill.success());
    let stopped = child.wait_with_output().unwrap();
    let err = text(&stopped.stderr);
    assert_eq!(
        stopped.status.code(),
        Some(130),
        "SIGTERM: {:?}\n{err}",
        stopped.status
    );
    assert!(err.contains("writing a checkpoint"), "{err}");
    let info = run_json(&parts);
    assert_eq!(info["status"].as_str(), Some("stopped"), "{info}");
    assert_eq!(info["stage"].as_str(), Some("shear"), "{info}");
    let step = info["step"].as_u64().unwrap();
    let total = run_json(&whole)["shear_steps"].as_u64().unwrap();
    assert!(
        step > 0 && step < total,
        "stopped at step {step} of {total}"
    );
    let checkpoint = parts.join(format!("checkpoints/ckpt-{step:012}.dem"));
    assert!(checkpoint.is_file(), "no {}", checkpoint.display());

    // temporary files of writes a kill cut short: removed by the next start
    let stale = [
        parts.join(".run.json.4242.0.tmp"),
        parts.join(format!("checkpoints/.ckpt-{step:012}.dem.4242.1.tmp")),
    ];
    for p in &stale {
        std::fs::write(p, b"cut short").unwrap();
    }
    let resumed = ok(&["resume", s(&parts)]);
    let said = text(&resumed.stdout);
    for p in &stale {
        assert!(!p.exists(), "{} left", p.display());
        assert!(
            said.contains(&format!("note: removed {}", p.display())),
            "{said}"
        );
    }
    assert!(said.contains("resuming from"), "{said}");
    let mut compared = 0;
    for f in [
        "prepared.dem",
        "thermo.csv",
        "mixing.csv",
        "profiles.csv",
        "profile.csv",
    ]
    .into_iter()
    .map(String::from)
    .chain([format!("checkpoints/ckpt-{total:012}.dem")])
    {
        let a = std::fs::read(whole.join(&f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        let b = std::fs::read(parts.join(&f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(
            a == b,
            "{f} differs between the run in one go and the one stopped by SIGTERM and resumed"
        );
        compared += 1;
    }
    assert_eq!(compared, 6);
}

#[test]
fn thread_counts_above_the_cores_are_capped_unless_allowed_and_above_the_limit_refused() {
    let dir = scratch("threads");
    let small = small_study();
    // far above the engine's team limit: an error naming the bound, before any work
    for extra in [&[][..], &["--oversubscribe"][..]] {
        let out = dir.join("huge");
        let mut args = vec!["run", s(&small), "--out", s(&out), "--threads", "100000"];
        args.extend_from_slice(extra);
        let r = run(&args);
        let err = text(&r.stderr);
        assert_eq!(r.status.code(), Some(1), "{err}");
        assert!(err.contains("--threads 100000"), "{err}");
        assert!(err.contains("at most 255"), "{err}");
        assert!(!out.exists(), "a refused run created its folder");
    }
    let r = run(&["bench", "--compare-threads", "1,100000", "--steps", "1"]);
    assert_eq!(r.status.code(), Some(1));
    assert!(text(&r.stderr).contains("255"), "{}", text(&r.stderr));

    let cores = cores();
    let more = (cores + 1).to_string();
    if cores + 1 > 255 {
        return;
    }
    // one more than the cores: capped, with a warning (bench names the threads it
    // runs on)
    let bench = |extra: &[&str]| {
        let mut args = vec![
            "bench",
            "--config",
            s(&small),
            "--warmup",
            "0",
            "--steps",
            "1",
            "--threads",
            &more,
        ];
        args.extend_from_slice(extra);
        let r = ok(&args);
        (text(&r.stdout), text(&r.stderr))
    };
    let (said, err) = bench(&[]);
    assert!(
        err.contains(&format!("more than the {cores} cores")) && err.contains("--oversubscribe"),
        "{err}"
    );
    assert!(said.contains(&format!(", {cores} threads,")), "{said}");
    // allowed explicitly: run as asked, still with a warning
    let (said, err) = bench(&["--oversubscribe"]);
    assert!(err.contains("warning"), "{err}");
    assert!(said.contains(&format!(", {more} threads,")), "{said}");
    // a compared count above the cores would be capped onto another: refused
    let r = run(&[
        "bench",
        "--compare-threads",
        &format!("1,{more}"),
        "--steps",
        "1",
    ]);
    assert_eq!(r.status.code(), Some(1));
    assert!(
        text(&r.stderr).contains("--oversubscribe"),
        "{}",
        text(&r.stderr)
    );
}

#[test]
fn bench_without_steps_and_an_empty_output_dir_are_clean_errors() {
    let r = run(&["bench", "--steps", "0"]);
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("--steps 0") && err.contains("N >= 1"), "{err}");
    assert!(!text(&r.stdout).contains("steps/s"), "a speed was printed");

    let dir = scratch("empty-dir");
    let study = dir.join("empty.toml");
    std::fs::write(&study, "[output]\ndir = \"\"\n").unwrap();
    for args in [vec!["config", "check", s(&study)], vec!["run", s(&study)]] {
        let r = run(&args);
        let err = text(&r.stderr);
        assert_eq!(r.status.code(), Some(1), "{err}");
        assert!(err.contains("`output.dir` = \"\" is not allowed"), "{err}");
        assert!(!err.contains('\\'), "a broken quote: {err}");
    }
}

#[test]
fn the_help_documents_the_exit_codes_and_the_lock() {
    let help = text(&ok(&["run", "--help"]).stdout);
    for needle in ["130", "SIGTERM", "SIGHUP", ".lock", "--oversubscribe"] {
        assert!(
            help.contains(needle),
            "{needle} missing from dem run --help"
        );
    }
}

/// A checkpoint carries its run's identity: resuming is refused, before anything in the
/// folder changes, when the folder's study.toml was edited (the changed key named) or
/// when the newest checkpoint is named for another step than it holds (copied in or
/// renamed); with the study restored and the stray file gone, the run resumes.
#[test]
fn resume_refuses_a_checkpoint_of_another_study_or_step() {
    let dir = scratch("identity");
    let out = dir.join("run");
    // the preparation (~2800 steps) and 1200 steps of shear: a shear checkpoint at 1500
    ok(&[
        "run",
        s(&small_study()),
        "--out",
        s(&out),
        "--stop-after",
        "4000",
    ]);
    let study = out.join("study.toml");
    let original = std::fs::read_to_string(&study).unwrap();
    let thermo_before = std::fs::read(out.join("thermo.csv")).unwrap();
    std::fs::write(
        &study,
        original.replace("[shear]", "[material]\nfriction = 0.3\n\n[shear]"),
    )
    .unwrap();
    let refused = run(&["resume", s(&out)]);
    assert_eq!(refused.status.code(), Some(1), "{}", text(&refused.stderr));
    let err = text(&refused.stderr);
    assert!(
        err.contains("another study") && err.contains("material.friction"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(out.join("thermo.csv")).unwrap(),
        thermo_before,
        "nothing in the folder changed"
    );
    // only a comment changed: the same study
    std::fs::write(&study, format!("# a note\n{original}")).unwrap();
    let checkpoints = out.join("checkpoints");
    let newest = std::fs::read_dir(&checkpoints)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "dem"))
        .max()
        .unwrap();
    // a copy named for a later step than it holds
    let stray = checkpoints.join("ckpt-000000009000.dem");
    std::fs::copy(&newest, &stray).unwrap();
    let refused = run(&["resume", s(&out)]);
    let err = text(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{err}");
    assert!(err.contains("named for step 9000 but holds step"), "{err}");
    std::fs::remove_file(&stray).unwrap();
    ok(&["resume", s(&out)]);
    assert_eq!(run_json(&out)["status"], "finished");
}

/// Every checkpoint of the run in `dir`, oldest first.
fn checkpoints_of(dir: &Path) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "dem"))
        .collect();
    found.sort();
    found
}

/// Writes the state of the checkpoint at `from`, changed by `edit`, as the checkpoint
/// of a later step (named for the step it holds, so that only its grains differ), and
/// returns its path.
fn doctored_checkpoint(from: &Path, edit: impl FnOnce(&mut dem_core::Grains)) -> PathBuf {
    let bytes = std::fs::read(from).unwrap();
    let mut state = dem_io::checkpoint::decode_state(&bytes).unwrap();
    edit(&mut state.grains);
    state.step += 7000;
    let ckpt: dem_io::Checkpoint<[f64; 3], [f64; 3]> = dem_io::Checkpoint {
        state,
        pair_histories: Vec::new(),
        wall_histories: Vec::new(),
    };
    let path = from.with_file_name(dem_io::CheckpointStore::file_name(ckpt.state.step));
    std::fs::write(&path, dem_io::checkpoint::encode(&ckpt).unwrap()).unwrap();
    path
}

/// The files of `dir` by name and contents (the lock file and the checkpoints' folder
/// left out).
fn series_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut found: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "csv"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    found.sort();
    found
}

/// Issue 24's run identity and series integrity: a checkpoint holding other grains
/// than the run's (another count, or the same count with other ids) is refused by
/// name before the folder changes; series deleted or torn before the checkpoint's step
/// are repaired by resuming from an older checkpoint they still reach, or from the
/// prepared state, said so, and end bitwise as the run that never stopped.
#[test]
fn resume_refuses_other_grains_and_repairs_deleted_or_torn_series() {
    let dir = scratch("series");
    let whole = dir.join("whole");
    let parts = dir.join("parts");
    ok(&["run", s(&small_study()), "--out", s(&whole)]);
    // the rotation takes a checkpoint's series record with it: one record per checkpoint
    let stems = |ext: &str| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(whole.join("checkpoints"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == ext))
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert!(!stems("dem").is_empty());
    assert_eq!(stems("dem"), stems("series"));
    ok(&[
        "run",
        s(&small_study()),
        "--out",
        s(&parts),
        "--stop-after",
        "4000",
    ]);
    let newest = checkpoints_of(&parts).pop().unwrap();
    let before = series_files(&parts);
    assert!(before.iter().any(|(n, _)| n == "thermo.csv"), "{before:?}");

    // another run's checkpoint of two grains, and one with a grain renumbered
    let two = doctored_checkpoint(&newest, |g| {
        *g = dem_core::Grains::from_grains(&[g.get(0), g.get(1)]);
    });
    let refused = run(&["resume", s(&parts)]);
    let err = text(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{err}");
    assert!(
        err.contains("not this run's") && err.contains("holds 2 grains") && err.contains("152"),
        "{err}"
    );
    assert!(err.contains(s(&two)), "{err}");
    std::fs::remove_file(&two).unwrap();
    let renumbered = doctored_checkpoint(&newest, |g| g.id[0] = 999_999);
    let refused = run(&["resume", s(&parts)]);
    let err = text(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{err}");
    assert!(err.contains("other ids") && err.contains("999999"), "{err}");
    std::fs::remove_file(&renumbered).unwrap();
    assert_eq!(
        series_files(&parts),
        before,
        "a refused resume changed the series"
    );

    // thermo.csv torn mid-row before the newest checkpoint's step: an older checkpoint
    // it still reaches is resumed from
    let thermo = parts.join("thermo.csv");
    let full = std::fs::read(&thermo).unwrap();
    // mid-row in the row of step 800: the checkpoint of step 500 is still reached
    let row = full
        .windows(5)
        .position(|w| w == b"\n800,")
        .expect("a thermo row at step 800");
    let cut = row + 4;
    std::fs::write(&thermo, &full[..cut]).unwrap();
    let resumed = ok(&["resume", s(&parts), "--stop-after", "500"]);
    let said = text(&resumed.stdout);
    assert!(
        said.contains("warning: the series do not reach the checkpoint")
            && said.contains("thermo.csv holds")
            && said.contains("resuming from the older checkpoint")
            && said.contains("repaired"),
        "{said}"
    );

    // mixing.csv deleted: no checkpoint is reached any more, the run starts over
    std::fs::remove_file(parts.join("mixing.csv")).unwrap();
    let resumed = ok(&["resume", s(&parts)]);
    let said = text(&resumed.stdout);
    assert!(
        said.contains("mixing.csv is missing")
            && said.contains("starts over from its prepared state"),
        "{said}"
    );
    assert_eq!(run_json(&parts)["status"], "finished");
    let (a, b) = (series_files(&whole), series_files(&parts));
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{name} differs from the run that never stopped");
    }
}

/// `ulimit -v` (RLIMIT_AS) bounds what a run may take, whatever `--max-memory` says:
/// a study estimated far above it is refused before any allocation, naming the
/// estimate and the limit.
#[test]
fn a_study_beyond_the_address_space_limit_is_refused_naming_the_estimate() {
    let dir = scratch("ulimit");
    let small = std::fs::read_to_string(small_study()).unwrap();
    let study = dir.join("huge.toml");
    // about 9e7 grains (~86 GiB): within the engine's 32-bit grain indices, unlike the
    // default powder at length 5000 (1e10 grains, refused by the study check itself)
    std::fs::write(&study, small.replace("length = 12.0", "length = 1000.0")).unwrap();
    let out = dir.join("run");
    // --max-memory far above: the address-space limit is what refuses it
    let script = "ulimit -v 2000000 && exec \"$0\" run \"$1\" --out \"$2\" --max-memory 100T";
    let r = Command::new("bash")
        .args(["-c", script, env!("CARGO_BIN_EXE_dem"), s(&study), s(&out)])
        .output()
        .unwrap();
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("memory allocation"),
        "{err}"
    );
    assert!(
        err.contains("the study needs about") && err.contains("GiB") && err.contains("grains"),
        "{err}"
    );
    assert!(
        err.contains("RLIMIT_AS") && err.contains("ulimit -v"),
        "{err}"
    );
    assert!(!out.join("prepared.dem").exists());
}

/// FIRE stopped by `preparation.max_steps` says so: the report, `prepare.json` and the
/// error on stderr all state that the criterion was not met, and the run fails.
#[test]
fn a_preparation_at_its_step_limit_reports_that_it_did_not_converge() {
    let dir = scratch("unconverged");
    let small = std::fs::read_to_string(small_study()).unwrap();
    let study = dir.join("short.toml");
    std::fs::write(
        &study,
        small.replace("max_steps = 40000", "max_steps = 200"),
    )
    .unwrap();
    let out = dir.join("run");
    let r = run(&["run", s(&study), "--out", s(&out)]);
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("did not reach equilibrium within preparation.max_steps = 200"),
        "{err}"
    );
    assert!(text(&r.stdout).contains("NOT met"), "{}", text(&r.stdout));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("prepare.json")).unwrap()).unwrap();
    assert_eq!(report["converged"], false, "{report}");
    assert_eq!(report["relax_steps"], 200, "{report}");
    assert!(out.join("prepared-unconverged.dem").is_file());
    assert!(!out.join("prepared.dem").exists());
}
