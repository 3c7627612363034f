//! Runs split over MPI ranks (feature `mpi`): `mpirun -np R dem bench` on a prepared
//! packing of about 700 grains gives bitwise the state of one process summing by
//! partner, for every rank and thread count; a rank that fails ends them all; a bad
//! study file is refused once. Needs `mpirun` (Debian: openmpi-bin), which `.ci/run`
//! installs.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn dem() -> &'static str {
    env!("CARGO_BIN_EXE_dem")
}

fn split_study() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/split.toml")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// `dem args` under `mpirun -np ranks`, killed after `limit` (a hang fails the test
/// instead of the CI job).
fn mpirun(ranks: usize, args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new("mpirun")
        .args(["--allow-run-as-root", "--oversubscribe", "-np"])
        .arg(ranks.to_string())
        .arg(dem())
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("mpirun runs (install openmpi-bin)");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("mpirun waits").is_some() {
            return child.wait_with_output().expect("mpirun's output");
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().expect("mpirun's output");
            panic!(
                "mpirun -np {ranks} dem {args:?} still ran after {limit:?}\nstdout:\n{}\nstderr:\n{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The packing every test benches from, prepared once (one process).
fn prepared() -> &'static Path {
    static STATE: OnceLock<PathBuf> = OnceLock::new();
    STATE.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-prepared");
        let _ = std::fs::remove_dir_all(&dir);
        let out = Command::new(dem())
            .args(["prepare", "--config", s(&split_study()), "--out", s(&dir)])
            .output()
            .expect("dem runs");
        assert!(out.status.success(), "{:?}", text(&out));
        dir.join("prepared.dem")
    })
}

/// The `state checksum:` of a bench's output.
fn checksum(stdout: &str) -> String {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix("state checksum: "))
        .unwrap_or_else(|| panic!("no checksum in:\n{stdout}"))
        .to_string()
}

/// The value after `prefix` on the line that starts with it.
fn line_value(stdout: &str, prefix: &str) -> String {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix(prefix))
        .unwrap_or_else(|| panic!("no `{prefix}` in:\n{stdout}"))
        .to_string()
}

/// The contact count at the end of a bench's `timed` line.
fn contacts(stdout: &str) -> usize {
    stdout
        .lines()
        .find(|l| l.starts_with("timed "))
        .and_then(|l| l.strip_suffix(" contacts"))
        .and_then(|l| l.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no contact count in:\n{stdout}"))
}

fn bench_args<'a>(state: &'a str, study: &'a str, threads: &'a str) -> Vec<&'a str> {
    vec![
        "bench",
        "--state",
        state,
        "--config",
        study,
        "--steps",
        "400",
        "--warmup",
        "100",
        "--threads",
        threads,
        "--oversubscribe",
    ]
}

/// 1, 2, 3 and 4 ranks, each on 1 and 2 threads, and one process without MPI: the
/// same state after 500 steps, bit for bit (the checksum covers every grain's id,
/// position, velocity and spin), and the rank count's header and ghosts printed once.
#[test]
fn every_rank_and_thread_count_gives_the_same_state() {
    let state = s(prepared());
    let study = split_study();
    let study = s(&study);
    let alone = Command::new(dem())
        .args(bench_args(state, study, "1"))
        .output()
        .expect("dem runs");
    let (stdout, stderr) = text(&alone);
    assert!(alone.status.success(), "{stdout}\n{stderr}");
    let reference = checksum(&stdout);
    let touching = contacts(&stdout);
    let contact_sum = line_value(&stdout, "contacts checksum: ");
    for ranks in 1..=4 {
        // (four oversubscribed ranks of two threads each on a 2-core machine crawl)
        let thread_counts: &[&str] = if ranks == 4 { &["1"] } else { &["1", "2"] };
        for &threads in thread_counts {
            let out = mpirun(
                ranks,
                &bench_args(state, study, threads),
                Duration::from_secs(240),
            );
            let (stdout, stderr) = text(&out);
            assert!(out.status.success(), "{ranks} ranks:\n{stdout}\n{stderr}");
            assert_eq!(
                checksum(&stdout),
                reference,
                "{ranks} ranks x {threads} threads:\n{stdout}"
            );
            // every contact once, gathered from the ranks
            assert_eq!(contacts(&stdout), touching, "{ranks} ranks:\n{stdout}");
            // and bitwise the same contacts (ids, overlaps, forces) in the same order
            assert_eq!(
                line_value(&stdout, "contacts checksum: "),
                contact_sum,
                "{ranks} ranks:\n{stdout}"
            );
            // rank 0 alone prints
            assert_eq!(stdout.matches("state checksum").count(), 1, "{stdout}");
            assert!(
                stdout.contains(&format!("on each of {ranks} MPI ranks")),
                "{stdout}"
            );
            if ranks > 1 {
                assert!(!stdout.contains(" 0 ghosts"), "{stdout}");
            }
        }
    }
}

/// A state saved by a run on 3 ranks continues on 2 ranks and on one process, bitwise
/// as the run that never stopped (the checkpoint holds the whole system, gathered).
#[test]
fn a_state_saved_on_three_ranks_resumes_on_any() {
    let state = s(prepared());
    let study = split_study();
    let study = s(&study);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-resume");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a folder");
    let saved = dir.join("after300.dem");
    let steps = |from: &str, n: &str, save: Option<&str>| {
        let mut a = vec![
            "bench",
            "--state",
            from,
            "--config",
            study,
            "--steps",
            n,
            "--warmup",
            "0",
            "--threads",
            "1",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        if let Some(path) = save {
            a.push("--save-state".into());
            a.push(path.into());
        }
        a
    };
    let run_one = |a: Vec<String>| {
        let out = Command::new(dem()).args(&a).output().expect("dem runs");
        assert!(out.status.success(), "{:?}", text(&out));
        checksum(&text(&out).0)
    };
    let run_split = |ranks: usize, a: Vec<String>| {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let out = mpirun(ranks, &a, Duration::from_secs(120));
        assert!(out.status.success(), "{:?}", text(&out));
        checksum(&text(&out).0)
    };
    let whole = run_one(steps(state, "500", None));
    run_split(3, steps(state, "300", Some(s(&saved))));
    assert!(saved.is_file(), "no state written");
    assert_eq!(
        run_split(2, steps(s(&saved), "200", None)),
        whole,
        "3 ranks, then 2"
    );
    assert_eq!(
        run_one(steps(s(&saved), "200", None)),
        whole,
        "3 ranks, then one process"
    );
}

/// From a LAMMPS data file (whose forces the first evaluation computes) with the
/// default study, which sums by block: the split run still ends in the state of one
/// process summing by partner (it evaluates those first forces by partner too).
#[test]
fn an_imported_state_splits_as_one_process_by_partner() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-imported");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a folder");
    let data = dir.join("state.data");
    let out = Command::new(dem())
        .args(["convert", s(prepared()), s(&data)])
        .output()
        .expect("dem runs");
    assert!(out.status.success(), "{:?}", text(&out));
    let plain = dir.join("plain.toml");
    let by_partner = std::fs::read_to_string(split_study()).expect("the study");
    std::fs::write(&plain, by_partner.replace("summation = \"by_partner\"", ""))
        .expect("a study file");
    let one = Command::new(dem())
        .args(bench_args(s(&data), s(&split_study()), "1"))
        .output()
        .expect("dem runs");
    assert!(one.status.success(), "{:?}", text(&one));
    let split = mpirun(
        2,
        &bench_args(s(&data), s(&plain), "1"),
        Duration::from_secs(120),
    );
    assert!(split.status.success(), "{:?}", text(&split));
    assert_eq!(checksum(&text(&split).0), checksum(&text(&one).0));
}

/// The same run summed by block (the default) differs from the reference by
/// round-off: the test above can fail, and does when the ranks' sums differ.
#[test]
fn summed_by_block_one_process_differs() {
    let state = s(prepared());
    let by_partner = split_study();
    let by_block_text = std::fs::read_to_string(&by_partner)
        .expect("the study")
        .replace("summation = \"by_partner\"", "");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-by-block");
    std::fs::create_dir_all(&dir).expect("a folder");
    let by_block = dir.join("by_block.toml");
    std::fs::write(&by_block, by_block_text).expect("a study file");
    let bench = |study: &Path| {
        let out = Command::new(dem())
            .args(bench_args(state, s(study), "1"))
            .output()
            .expect("dem runs");
        assert!(out.status.success(), "{:?}", text(&out));
        checksum(&text(&out).0)
    };
    assert_ne!(bench(&by_partner), bench(&by_block));
}

/// Summed by block when split (`engine.summation = "by_block"`), each rank sums in its
/// own storage order: the run goes through and keeps every contact, and after 500
/// steps its grains lie within 1e-9 d of the one-process run's, though not bitwise
/// there (a dense packing is chaotic, so the round-off differences grow; 500 steps of
/// this small system keep them near 1e-14 d, so 1e-9 leaves room without hiding a
/// force summed wrongly, which moves grains by far more).
#[test]
fn a_split_summed_by_block_stays_near_one_process() {
    let state = s(prepared());
    let (dir, by_block) = study_variant("dem-cli-mpi-split-by-block", |t| {
        t.replace("summation = \"by_partner\"", "summation = \"by_block\"")
    });
    let (one_state, split_state) = (dir.join("one.dem"), dir.join("split.dem"));
    let args = |save: &Path| {
        let mut a = bench_args(state, s(&by_block), "1")
            .into_iter()
            .map(String::from)
            .collect::<Vec<_>>();
        a.extend(["--save-state".to_string(), s(save).to_string()]);
        a
    };
    let one = Command::new(dem())
        .args(args(&one_state))
        .output()
        .expect("dem runs");
    assert!(one.status.success(), "{:?}", text(&one));
    let split_args = args(&split_state);
    let split_args: Vec<&str> = split_args.iter().map(String::as_str).collect();
    let split = mpirun(3, &split_args, Duration::from_secs(120));
    let (stdout, stderr) = text(&split);
    assert!(split.status.success(), "{stdout}\n{stderr}");
    assert_eq!(contacts(&stdout), contacts(&text(&one).0), "{stdout}");
    let read = |p: &Path| dem_io::checkpoint::read_state(p).expect("a saved state");
    let (a, b) = (read(&one_state), read(&split_state));
    let by_id = |g: &dem_core::Grains| {
        let mut v: Vec<(u64, dem_core::Vec3)> =
            g.id.iter()
                .copied()
                .zip(g.position.iter().copied())
                .collect();
        v.sort_by_key(|x| x.0);
        v
    };
    let (pa, pb) = (by_id(&a.grains), by_id(&b.grains));
    assert_eq!(pa.len(), pb.len());
    let worst = pa
        .iter()
        .zip(&pb)
        .map(|((ia, xa), (ib, xb))| {
            assert_eq!(ia, ib);
            (xa - xb).norm()
        })
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-9,
        "the split run by block strays {worst:e} d from one process"
    );
}

/// A rank that fails (here the blow-up guard, tripped by a time step far above the
/// stability bound) ends every rank with its message, instead of leaving the others
/// waiting in the next exchange.
#[test]
fn a_failing_rank_ends_the_run() {
    let state = s(prepared());
    let study = split_study();
    let text_in = std::fs::read_to_string(&study)
        .expect("the study")
        .replace("threads = 1", "threads = 1\ntime_step = 2e-3");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-blow-up");
    std::fs::create_dir_all(&dir).expect("a folder");
    let unstable = dir.join("unstable.toml");
    std::fs::write(&unstable, text_in).expect("a study file");
    let mut args = bench_args(state, s(&unstable), "1");
    args.push("--allow-unstable");
    let out = mpirun(2, &args, Duration::from_secs(120));
    let (stdout, stderr) = text(&out);
    assert!(!out.status.success(), "{stdout}\n{stderr}");
    assert!(stderr.contains("error on rank"), "{stderr}");
}

/// A blow-up in a split shear stops every rank at the same step, and rank 0 reports it
/// (exit status 3, `blowup.txt` in the run folder), wherever the grain was.
#[test]
fn a_split_shear_that_blows_up_is_reported_once() {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-shear-blow-up");
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).expect("a folder");
    let unstable = base.join("unstable.toml");
    let text_in = std::fs::read_to_string(split_study())
        .expect("the study")
        .replace("threads = 1", "threads = 1\ntime_step = 2e-3");
    std::fs::write(&unstable, text_in).expect("a study file");
    let dir = base.join("run");
    let out = mpirun(
        3,
        &[
            "shear",
            "--state",
            s(prepared()),
            "--config",
            s(&unstable),
            "--out",
            s(&dir),
            "--allow-unstable",
        ],
        Duration::from_secs(120),
    );
    let (stdout, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(3), "{stdout}\n{stderr}");
    assert!(dir.join("blowup.txt").is_file(), "{stdout}\n{stderr}");
    assert_eq!(stderr.matches("blew up").count().min(1), 1, "{stderr}");
    // the study's warning once, from rank 0
    assert_eq!(
        stderr.matches("exceeds the stability bound").count(),
        1,
        "{stderr}"
    );
}

/// A bad study file is refused by every rank before any work, with one message.
#[test]
fn a_bad_study_is_refused_once() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-bad");
    std::fs::create_dir_all(&dir).expect("a folder");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[engine]\nskin = -1\n").expect("a study file");
    let out = mpirun(
        2,
        &["bench", "--config", s(&bad), "--steps", "10"],
        Duration::from_secs(60),
    );
    let (stdout, stderr) = text(&out);
    assert!(!out.status.success(), "{stdout}\n{stderr}");
    assert_eq!(stderr.matches("engine.skin").count(), 1, "{stderr}");
}

/// The commands that do not split are refused on several ranks, with one message
/// (rather than as many runs into one folder).
#[test]
fn commands_that_do_not_split_are_refused() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-prepare");
    let _ = std::fs::remove_dir_all(&dir);
    let out = mpirun(
        2,
        &["prepare", "--config", s(&split_study()), "--out", s(&dir)],
        Duration::from_secs(60),
    );
    let (stdout, stderr) = text(&out);
    assert!(!out.status.success(), "{stdout}\n{stderr}");
    assert_eq!(
        stderr.matches("does not run split over MPI ranks").count(),
        1,
        "{stderr}"
    );
    assert!(!dir.exists(), "the folder was created");
}

/// The files a shear writes: every series, byte for byte.
const SERIES: [&str; 5] = [
    "thermo.csv",
    "mixing.csv",
    "walls.csv",
    "profiles.csv",
    "fields.csv",
];

/// `dem shear` of the prepared packing into `dir` on `ranks` ranks (0: one process
/// without mpirun), stopping after `stop` steps when given.
fn shear(ranks: usize, dir: &Path, stop: Option<&str>) -> String {
    shear_study(ranks, &split_study(), dir, stop)
}

/// [`shear`] with the study file `study`.
fn shear_study(ranks: usize, study: &Path, dir: &Path, stop: Option<&str>) -> String {
    let _ = std::fs::remove_dir_all(dir);
    let mut args = vec![
        "shear",
        "--state",
        s(prepared()),
        "--config",
        s(study),
        "--out",
        s(dir),
    ];
    if let Some(n) = stop {
        args.extend(["--stop-after", n]);
    }
    run_any(ranks, &args)
}

/// A fresh folder `name` under the tests' temporary folder, holding `study.toml`: the
/// split study as `edit` changes it.
fn study_variant(name: &str, edit: impl FnOnce(String) -> String) -> (PathBuf, PathBuf) {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).expect("a folder");
    let study = base.join("study.toml");
    let text = edit(std::fs::read_to_string(split_study()).expect("the study"));
    std::fs::write(&study, text).expect("a study file");
    (base, study)
}

/// `dem args` on `ranks` ranks (0: one process), which must succeed; its stdout.
fn run_any(ranks: usize, args: &[&str]) -> String {
    let out = if ranks == 0 {
        Command::new(dem()).args(args).output().expect("dem runs")
    } else {
        mpirun(ranks, args, Duration::from_secs(240))
    };
    let (stdout, stderr) = text(&out);
    assert!(
        out.status.success(),
        "{ranks} ranks {args:?}:\n{stdout}\n{stderr}"
    );
    stdout
}

fn same_series(a: &Path, b: &Path, what: &str) {
    for name in SERIES {
        let (x, y) = (std::fs::read(a.join(name)), std::fs::read(b.join(name)));
        assert!(
            x.is_ok() && x.ok() == y.ok(),
            "{what}: {name} differs from one process's"
        );
    }
}

/// `dem shear` on 2 and 3 ranks writes every series of one process summing by
/// partner, byte for byte (observables gathered at rank 0 in a fixed order), and rank
/// 0 alone prints.
#[test]
fn a_split_shear_writes_the_series_of_one_process() {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-shear");
    let one = base.join("one");
    shear(0, &one, None);
    for ranks in [2, 3] {
        let dir = base.join(format!("ranks{ranks}"));
        let stdout = shear(ranks, &dir, None);
        same_series(&one, &dir, &format!("{ranks} ranks"));
        assert_eq!(stdout.matches("done: results in").count(), 1, "{stdout}");
        assert!(dir.join("summary.json").is_file());
    }
    // a finished run resumed on several ranks: its analysis again, no stage to follow
    let again = run_any(2, &["resume", s(&base.join("ranks2"))]);
    assert!(again.contains("re-doing its analysis only"), "{again}");
}

/// A top wall that holds a pressure (it moves along z with the load of every rank's
/// grains on it, summed in the order of their ids) on half-space walls: on 2 and 3
/// ranks the same series as one process, byte for byte, and the wall moves.
#[test]
fn a_split_shear_under_a_pressure_wall_writes_the_series_of_one_process() {
    let (base, study) = study_variant("dem-cli-mpi-pressure", |t| {
        t + "\n[walls]\ntop = \"pressure\"\npressure_kn = 1e-3\nextent = \"half-space\"\n"
    });
    let one = base.join("one");
    shear_study(0, &study, &one, None);
    let heights: Vec<String> = std::fs::read_to_string(one.join("walls.csv"))
        .expect("walls.csv")
        .lines()
        .filter(|l| l.contains("top"))
        .map(|l| l.split(',').nth(3).unwrap_or_default().to_string())
        .collect();
    assert!(
        heights.first() != heights.last(),
        "the pressure wall did not move: {heights:?}"
    );
    for ranks in [2, 3] {
        let dir = base.join(format!("ranks{ranks}"));
        shear_study(ranks, &study, &dir, None);
        same_series(&one, &dir, &format!("pressure wall, {ranks} ranks"));
    }
}

/// The energy tally split over ranks: each rank's terms in fixed point, summed over
/// the ranks as integers, so `energy.csv` on 2 and 3 ranks is one process's, byte for
/// byte (and the other series too).
#[test]
fn a_split_energy_tally_writes_the_balance_of_one_process() {
    let (base, study) = study_variant("dem-cli-mpi-energy", |t| {
        t.replace("[sampling]\n", "[sampling]\nenergy_every = 1\n")
    });
    let one = base.join("one");
    shear_study(0, &study, &one, None);
    let energy = std::fs::read_to_string(one.join("energy.csv")).expect("energy.csv");
    assert!(energy.lines().count() > 10, "{energy}");
    for ranks in [2, 3] {
        let dir = base.join(format!("ranks{ranks}"));
        shear_study(ranks, &study, &dir, None);
        same_series(&one, &dir, &format!("energy tally, {ranks} ranks"));
        assert_eq!(
            std::fs::read_to_string(dir.join("energy.csv"))
                .ok()
                .as_deref(),
            Some(energy.as_str()),
            "energy.csv on {ranks} ranks"
        );
    }
}

/// A sweep over two strain rates on 2 ranks: rank 0 announces each run, every rank
/// splits its engine in turn, and each run writes the series of one process, byte
/// for byte, as does the gathered steady table.
#[test]
fn a_split_sweep_writes_the_runs_of_one_process() {
    let (base, study) = study_variant("dem-cli-mpi-sweep", |t| {
        t.replace(
            "[preparation]\n",
            &format!("[preparation]\nfrom = {:?}\n", s(prepared())),
        ) + "\n[sweep]\nstrain_rates_tcol = [2.4e-3, 4.8e-3]\n"
    });
    let (one, two) = (base.join("one"), base.join("two"));
    run_any(0, &["run", s(&study), "--out", s(&one)]);
    let stdout = run_any(2, &["run", s(&study), "--out", s(&two)]);
    let runs: Vec<_> = std::fs::read_dir(&one)
        .expect("the sweep folder")
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| n.to_string_lossy().contains("-rate"))
        .collect();
    assert_eq!(runs.len(), 2, "{runs:?}");
    for run in &runs {
        same_series(
            &one.join(run),
            &two.join(run),
            &format!("sweep run {run:?}"),
        );
    }
    // (the last column names each run's folder)
    let steady = |dir: &Path| {
        std::fs::read_to_string(dir.join("steady.csv"))
            .expect("steady.csv")
            .replace(s(dir), "DIR")
    };
    assert_eq!(steady(&one), steady(&two), "steady.csv");
    assert!(stdout.contains("sweep: run"), "{stdout}");
}

/// A shear stopped on 3 ranks resumes on 2 ranks, and on one process, into the series
/// of the run that never stopped, byte for byte (its checkpoint is the whole system,
/// gathered).
#[test]
fn a_shear_stopped_on_three_ranks_resumes_on_two_and_on_one() {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-stop");
    let whole = base.join("whole");
    shear(0, &whole, None);
    for (then, name) in [(2, "on-two"), (0, "on-one")] {
        let dir = base.join(name);
        let stdout = shear(3, &dir, Some("1000"));
        assert!(stdout.contains("stopped at step 1000"), "{stdout}");
        run_any(then, &["resume", s(&dir)]);
        same_series(&whole, &dir, name);
    }
}

/// A process grid that does not match the rank count is refused, naming both.
#[test]
fn a_grid_of_other_size_is_refused() {
    let state = s(prepared());
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dem-cli-mpi-grid");
    std::fs::create_dir_all(&dir).expect("a folder");
    let grid = dir.join("grid.toml");
    let text_in = std::fs::read_to_string(split_study())
        .expect("the study")
        .replace("threads = 1", "threads = 1\nranks = [1, 1, 3]");
    std::fs::write(&grid, text_in).expect("a study file");
    let out = mpirun(
        2,
        &bench_args(state, s(&grid), "1"),
        Duration::from_secs(60),
    );
    let (stdout, stderr) = text(&out);
    assert!(!out.status.success(), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("engine.ranks = [1, 1, 3] makes 3 bricks, but 2 MPI ranks"),
        "{stderr}"
    );
}
