//! The files of one run folder (`DIR`):
//! - `study.toml` (the study as given), `run.json` (status, scale, speed), `README.txt`;
//! - `prepared.dem`, `prepared.data`, `prepare.json`, `prepare.txt`: the prepared state;
//! - `thermo.csv`, `mixing.csv`, `profiles.csv` (one profile per sample), `walls.csv`
//!   (per wall and sample: position, velocity, the grains' force on it), `relax.csv`;
//! - `profile.csv` (steady window), `summary.json`, `plots/*.png`;
//! - `dumps/` (LAMMPS dump frames, VTU frames with `grains.pvd`), `checkpoints/`;
//! - `blowup.txt` when a step blew up ([`crate::blowup`]: the last good checkpoint
//!   kept, none of the broken state written).
//!
//! Before any computation the output folder is checked ([`preflight_output_dir`]) and
//! locked ([`RunDirLock`]: one writing process per folder). Checkpoints, `run.json` and
//! rewritten series are replaced atomically; the temporary files of a write cut by a
//! kill are removed when the folder is next locked. Each checkpoint has beside it the
//! lengths of the series files when it was written ([`record_series`]); on resume the
//! series are checked against them ([`series_at_checkpoint`]: a series deleted, cut or
//! missing rows up to the checkpoint is found) and cut back to them
//! ([`restore_series`]), dropping the rows after the checkpoint and a row cut by a
//! kill.

use anyhow::{Context, Result, bail};
use dem_io::vtu::{self, PvdWriter};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `run.json`: what a run folder holds and how far it got.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RunInfo {
    /// `running`, `stopped` or `finished`.
    pub status: String,
    /// Stage of the last checkpoint (`preparation`, `shear`, `relax`).
    pub stage: String,
    /// Last step reached.
    pub step: u64,
    /// Number of grains.
    pub grains: usize,
    /// Box height `L` (d).
    pub box_length: f64,
    /// Imposed `γ̇ t_col`.
    pub strain_rate_tcol: f64,
    /// Collision time `t_col`.
    pub t_col: f64,
    /// Top wall speed `v_aff = γ̇ L`.
    pub wall_speed: f64,
    /// Shear strain `γ` of the run.
    pub strain: f64,
    /// Steps of the shear.
    pub shear_steps: u64,
    /// Steps of the relaxation (0: none).
    pub relax_steps: u64,
    /// Time step.
    pub time_step: f64,
    /// Steps between samples.
    pub sample_every: u64,
    /// Worker threads.
    pub threads: usize,
    /// Measured speed of the last shear or relax stage, steps per second.
    pub steps_per_second: Option<f64>,
    /// The same, grain-steps per second.
    pub grain_steps_per_second: Option<f64>,
    /// Steps the paper's longest run takes (γ = 6000 at γ̇ t_col = 2.4e-5).
    pub paper_steps: f64,
    /// Which scale this run is, and why (the paper's strains are out of reach).
    pub scale: String,
    /// A relaxation-only run (`dem relax`): no shear stage.
    #[serde(default)]
    pub relax_only: bool,
}

/// The paper's longest shear strain (SPEC: γ up to 6000 at γ̇ t_col = 2.4e-5).
pub const PAPER_STRAIN: f64 = 6000.0;
/// The paper's strain rate of its size study.
pub const PAPER_RATE_TCOL: f64 = 2.4e-5;

impl RunInfo {
    /// The `run.json` of `dir`, if it holds a readable one.
    pub fn load(dir: &Path) -> Option<RunInfo> {
        let text = std::fs::read_to_string(dir.join("run.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    pub(crate) fn save(&self, dir: &Path) -> Result<()> {
        let path = dir.join("run.json");
        let text = serde_json::to_string_pretty(self)? + "\n";
        dem_io::atomic::write_atomically(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }

    /// Fills the scale statement from the plan and the measured speed.
    pub fn describe_scale(&mut self) {
        let paper_steps = PAPER_STRAIN / (PAPER_RATE_TCOL / self.t_col * self.time_step);
        self.paper_steps = paper_steps;
        let speed = self.steps_per_second.unwrap_or(0.0);
        let years = if speed > 0.0 {
            let seconds = paper_steps / speed;
            let (value, unit) = if seconds >= 3.156e7 {
                (seconds / 3.156e7, "years")
            } else if seconds >= 86400.0 {
                (seconds / 86400.0, "days")
            } else {
                (seconds / 3600.0, "hours")
            };
            format!(
                "{value:.1} {unit} at the {speed:.0} steps/s measured here on {} grains",
                self.grains
            )
        } else {
            "months on one machine for N = 13147 (at ~500 steps/s: ~140 days)".to_string()
        };
        self.scale = format!(
            "This run: {} grains, gamma_dot t_col = {:.3e}, shear strain gamma = {} ({} steps of dt = {:e}). \
             The paper shears to gamma ~ {PAPER_STRAIN} at gamma_dot t_col = {PAPER_RATE_TCOL:e}, about {:.1e} steps \
             (SPEC: 1e9-1e10), which would take {years}; so this run covers a much shorter strain at a higher \
             rate. Its steady values belong to the high-rate end of the paper's rate sweep, and the mixing \
             curves show only the start of the paper's.",
            self.grains,
            self.strain_rate_tcol,
            self.strain,
            self.shear_steps,
            self.time_step,
            paper_steps,
        );
    }
}

/// The files of one run folder.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// The folder.
    pub root: PathBuf,
}

impl RunDir {
    /// A path inside the folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }
    /// The shear's and relaxation's checkpoints.
    pub fn checkpoints(&self) -> PathBuf {
        self.root.join("checkpoints")
    }
    /// The dump and VTU frames.
    pub fn dumps(&self) -> PathBuf {
        self.root.join("dumps")
    }
}

/// The lock file of a run folder: `flock`ed by the process writing into the folder,
/// with its pid inside (for the message of a second process).
pub const LOCK_FILE: &str = ".lock";

/// The sub-folders of a run folder where atomic writes leave temporary files.
const TEMPORARY_HOMES: [&str; 4] = ["", "checkpoints", "checkpoints/preparation", "dumps"];

/// The exclusive right to write into a run folder, held until dropped (the operating
/// system releases it when the process ends, however it ends).
///
/// The `.lock` file itself stays: deleting it on release would let two later processes
/// lock two different files of the same name.
#[derive(Debug)]
pub struct RunDirLock {
    /// The locked folder.
    dir: PathBuf,
    /// The open lock file; the lock lives as long as it.
    _file: std::fs::File,
    /// Temporary files of interrupted writes removed when the lock was taken.
    removed: Vec<PathBuf>,
}

impl RunDirLock {
    /// Checks the folder (creating it when missing), locks it
    /// and removes the temporary files interrupted atomic writes left in it. A folder
    /// locked by another process is an error naming the folder and that process's pid,
    /// and nothing in the folder is touched.
    pub fn acquire(dir: &Path) -> crate::Result<RunDirLock> {
        Ok(Self::acquire_inner(dir)?)
    }

    // File::try_lock is stable since Rust 1.89: in the toolchain this workspace builds
    // with, above its declared rust-version
    #[allow(clippy::incompatible_msrv)]
    fn acquire_inner(dir: &Path) -> Result<RunDirLock> {
        use std::io::{Read, Seek, Write};
        // a folder that is missing (or a file) cannot be locked, nor held by anyone:
        // checked and created first; an existing one is only checked once locked, so
        // that a refused process leaves no trace in it (not even the write test)
        if !dir.is_dir() {
            preflight_output_dir(dir)?;
        }
        let path = dir.join(LOCK_FILE);
        let opened = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path);
        let mut file = match opened {
            Ok(file) => file,
            Err(e) => {
                // the pre-flight's message says why (e.g. not writable), if it finds it
                preflight_output_dir(dir)?;
                return Err(e)
                    .with_context(|| format!("cannot open the lock file {}", path.display()));
            }
        };
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                let holder = match text.trim().parse::<u32>() {
                    Ok(pid) => format!("pid {pid}"),
                    Err(_) => "pid unknown: it is just starting".to_string(),
                };
                bail!(
                    "the run folder {} is in use by another dem process ({holder}; lock file {}); wait for it to end or stop it, or give another output folder",
                    dir.display(),
                    path.display()
                );
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(e).with_context(|| {
                    format!(
                        "cannot lock the run folder {} (lock file {})",
                        dir.display(),
                        path.display()
                    )
                });
            }
        }
        let pid = format!("{}\n", std::process::id());
        (|| -> std::io::Result<()> {
            file.set_len(0)?;
            file.rewind()?;
            file.write_all(pid.as_bytes())?;
            file.flush()
        })()
        .with_context(|| format!("cannot write the pid into {}", path.display()))?;
        preflight_output_dir(dir)?;
        let removed = remove_temporaries(dir)?;
        Ok(RunDirLock {
            dir: dir.to_path_buf(),
            _file: file,
            removed,
        })
    }

    /// The locked folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The temporary files of interrupted writes removed when the lock was taken.
    pub fn removed_temporaries(&self) -> &[PathBuf] {
        &self.removed
    }
}

/// Removes the temporary files (`.NAME….tmp`) that atomic writes cut by a kill left in
/// the run folder and in the runs inside it (a sweep's points and preparations: the
/// sub-folders holding a `study.toml`, a `prepared.dem` or a `checkpoints` folder);
/// only called with the folder locked, so that none is a live write's.
fn remove_temporaries(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut removed = remove_temporaries_of_run(dir)?;
    if let Ok(entries) = std::fs::read_dir(dir) {
        for entry in entries.flatten() {
            let sub = entry.path();
            let is_run = ["study.toml", "prepared.dem", "checkpoints"]
                .iter()
                .any(|f| sub.join(f).exists());
            if entry.file_type().is_ok_and(|t| t.is_dir()) && is_run {
                removed.extend(remove_temporaries_of_run(&sub)?);
            }
        }
    }
    removed.sort();
    Ok(removed)
}

/// [`remove_temporaries`] in one run's folder (not its sub-folders' runs).
fn remove_temporaries_of_run(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut removed = Vec::new();
    for home in TEMPORARY_HOMES {
        let folder = dir.join(home);
        let Ok(entries) = std::fs::read_dir(&folder) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            let is_file = entry.file_type().is_ok_and(|t| t.is_file());
            if is_file && name.starts_with('.') && name.ends_with(".tmp") {
                let path = entry.path();
                std::fs::remove_file(&path).with_context(|| {
                    format!(
                        "cannot remove {}, the temporary file of an interrupted write",
                        path.display()
                    )
                })?;
                removed.push(path);
            }
        }
    }
    Ok(removed)
}

/// The series files of a run, truncated to a checkpoint's step on resume.
pub(crate) const SERIES: [&str; 7] = [
    "thermo.csv",
    "mixing.csv",
    "profiles.csv",
    "walls.csv",
    "fields.csv",
    "energy.csv",
    "relax.csv",
];

/// Pre-flight checks of an output folder before any computation: creates it when
/// missing, and fails with a clear message when a file stands where it (or one of its
/// sub-folders) should be, when a parent is a regular file, or when it is not
/// writable.
pub(crate) fn preflight_output_dir(dir: &Path) -> Result<()> {
    if dir.as_os_str().is_empty() {
        bail!("the output folder is an empty path; give --out DIR");
    }
    if dir.exists() && !dir.is_dir() {
        bail!(
            "the output folder {} is a file, not a folder; give another --out folder or move the file",
            dir.display()
        );
    }
    // a regular file among the parents: name it
    for parent in dir.ancestors().skip(1) {
        if parent.as_os_str().is_empty() {
            break;
        }
        if parent.exists() {
            if !parent.is_dir() {
                bail!(
                    "cannot create the output folder {}: {} is a file, not a folder",
                    dir.display(),
                    parent.display()
                );
            }
            break;
        }
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    for sub in ["checkpoints", "dumps", "plots"] {
        let p = dir.join(sub);
        if p.exists() && !p.is_dir() {
            bail!(
                "{} is a file, but the run writes a folder there; move it away",
                p.display()
            );
        }
    }
    let probe = dir.join(format!(".dem-write-test.{}", std::process::id()));
    std::fs::write(&probe, b"dem: pre-flight write test\n").with_context(|| {
        format!(
            "the output folder {} is not writable (a test file could not be written)",
            dir.display()
        )
    })?;
    std::fs::remove_file(&probe)
        .with_context(|| format!("cannot remove the test file {}", probe.display()))?;
    Ok(())
}

/// Keeps the comment lines, the header and the rows whose first column (the step) is
/// at most `step` (`None`: removes the file).
pub(crate) fn truncate_series(path: &Path, step: Option<u64>) -> Result<()> {
    let Some(step) = step else {
        if path.exists() {
            std::fs::remove_file(path)
                .with_context(|| format!("cannot remove {}", path.display()))?;
        }
        return Ok(());
    };
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(());
    };
    let mut out = String::with_capacity(text.len());
    let mut header: Option<usize> = None;
    // a last line without its newline was cut by a crash: dropped
    let complete = match text.rfind('\n') {
        Some(k) => &text[..=k],
        None => "",
    };
    for line in complete.lines() {
        let keep = if line.starts_with('#') {
            true
        } else if let Some(columns) = header {
            line.split(',').count() == columns
                && line
                    .split(',')
                    .next()
                    .and_then(|s| s.trim().parse::<u64>().ok())
                    .is_some_and(|s| s <= step)
        } else {
            header = Some(line.split(',').count());
            true
        };
        if keep {
            out.push_str(line);
            out.push('\n');
        }
    }
    if header.is_none() {
        // only the preamble (a crash before the first row): start the file afresh, so
        // that the writer puts preamble and header back
        return std::fs::remove_file(path)
            .with_context(|| format!("cannot remove {}", path.display()));
    }
    dem_io::atomic::write_atomically(path, out.as_bytes())
        .with_context(|| format!("cannot rewrite {}", path.display()))
}

/// What the series files held when a checkpoint was written: `ckpt-….series` beside
/// the checkpoint, written before it. On resume it tells whether the series still reach
/// the checkpoint, whole ([`series_at_checkpoint`]).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct SeriesManifest {
    /// The step of the checkpoint.
    pub step: u64,
    /// The series files that existed then.
    pub files: Vec<SeriesLength>,
}

/// One series file at a checkpoint.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct SeriesLength {
    /// File name in the run folder (one of [`SERIES`]).
    pub name: String,
    /// Its length in bytes.
    pub bytes: u64,
    /// Its last line (without the newline), to recognise the same rows.
    pub last_line: String,
}

/// The manifest file of the checkpoint at `checkpoint`.
pub(crate) fn manifest_path(checkpoint: &Path) -> PathBuf {
    checkpoint.with_extension("series")
}

/// The last line of the first `bytes` bytes of `path` (at most 64 KiB back), without
/// its newline; `None` when unreadable or not text.
fn last_line_before(path: &Path, bytes: u64) -> Option<String> {
    use std::io::{Read, Seek, SeekFrom};
    let mut file = std::fs::File::open(path).ok()?;
    let from = bytes.saturating_sub(64 * 1024);
    file.seek(SeekFrom::Start(from)).ok()?;
    let mut buf = vec![0u8; (bytes - from) as usize];
    file.read_exact(&mut buf).ok()?;
    let text = String::from_utf8(buf).ok()?;
    let body = text.strip_suffix('\n').unwrap_or(&text);
    Some(body.rsplit('\n').next().unwrap_or("").to_string())
}

/// Records the series files of `rd` as they are now, for the checkpoint of `step`
/// about to be written (every row is flushed as it is written, so the files on disk
/// are the rows up to this step), and removes the manifests of checkpoints that are
/// gone (rotated away).
pub(crate) fn record_series(rd: &RunDir, step: u64) -> Result<()> {
    let mut files = Vec::new();
    for name in SERIES {
        let path = rd.path(name);
        let Ok(meta) = std::fs::metadata(&path) else {
            continue;
        };
        let bytes = meta.len();
        files.push(SeriesLength {
            name: name.to_string(),
            bytes,
            last_line: last_line_before(&path, bytes).unwrap_or_default(),
        });
    }
    let checkpoints = rd.checkpoints();
    std::fs::create_dir_all(&checkpoints)
        .with_context(|| format!("cannot create {}", checkpoints.display()))?;
    let checkpoint = checkpoints.join(dem_io::CheckpointStore::file_name(step));
    let path = manifest_path(&checkpoint);
    let text = serde_json::to_string_pretty(&SeriesManifest { step, files })? + "\n";
    dem_io::atomic::write_atomically(&path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    prune_manifests(rd, Some(&path))
}

/// Removes the manifests whose checkpoint is gone (`keep`: one just written for a
/// checkpoint about to be).
pub(crate) fn prune_manifests(rd: &RunDir, keep: Option<&Path>) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(rd.checkpoints()) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let is_manifest = path.extension().is_some_and(|e| e == "series")
            && path
                .file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("ckpt-"));
        if is_manifest
            && Some(path.as_path()) != keep
            && !path.with_extension(dem_io::checkpoint::EXTENSION).exists()
        {
            std::fs::remove_file(&path)
                .with_context(|| format!("cannot remove {}", path.display()))?;
        }
    }
    Ok(())
}

/// Whether the series files still reach the checkpoint at `checkpoint`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum SeriesAtCheckpoint {
    /// Every series the checkpoint's manifest names is there, whole up to its length.
    Whole(SeriesManifest),
    /// The checkpoint has no manifest (written by an older build): the rows are
    /// checked by their step only ([`truncate_series`]).
    Unrecorded,
    /// What is missing or cut, one sentence per file.
    Broken(Vec<String>),
}

/// Checks the series of `rd` against the manifest of the checkpoint at `checkpoint`,
/// changing nothing: each file it names must exist, hold at least its recorded bytes
/// and end them with its recorded last line (a file deleted, cut mid-row, or missing
/// rows before the checkpoint's step fails).
pub(crate) fn series_at_checkpoint(rd: &RunDir, checkpoint: &Path) -> Result<SeriesAtCheckpoint> {
    let path = manifest_path(checkpoint);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(SeriesAtCheckpoint::Unrecorded);
    };
    let Ok(manifest) = serde_json::from_str::<SeriesManifest>(&text) else {
        return Ok(SeriesAtCheckpoint::Broken(vec![format!(
            "its series record {} does not parse",
            path.display()
        )]));
    };
    let mut broken = Vec::new();
    for f in &manifest.files {
        let file = rd.path(&f.name);
        let Ok(meta) = std::fs::metadata(&file) else {
            broken.push(format!("{} is missing", f.name));
            continue;
        };
        if meta.len() < f.bytes {
            broken.push(format!(
                "{} holds {} bytes, fewer than the {} it held at the checkpoint (cut, or rows missing)",
                f.name,
                meta.len(),
                f.bytes
            ));
        } else if last_line_before(&file, f.bytes).as_deref() != Some(f.last_line.as_str()) {
            broken.push(format!(
                "{} no longer holds the rows it held at the checkpoint (its first {} bytes changed)",
                f.name, f.bytes
            ));
        }
    }
    Ok(if broken.is_empty() {
        SeriesAtCheckpoint::Whole(manifest)
    } else {
        SeriesAtCheckpoint::Broken(broken)
    })
}

/// Cuts the series of `rd` back to a checkpoint's manifest: each file it names to its
/// recorded length (dropping the rows after the checkpoint, and any row a kill cut
/// short), the others removed (started after the checkpoint; the writers start them
/// afresh, preamble and header included).
pub(crate) fn restore_series(rd: &RunDir, manifest: &SeriesManifest) -> Result<()> {
    for name in SERIES {
        let path = rd.path(name);
        match manifest.files.iter().find(|f| f.name == name) {
            Some(f) => {
                let len = std::fs::metadata(&path)
                    .with_context(|| format!("cannot read {}", path.display()))?
                    .len();
                if len != f.bytes {
                    let file = std::fs::OpenOptions::new()
                        .write(true)
                        .open(&path)
                        .with_context(|| format!("cannot open {}", path.display()))?;
                    file.set_len(f.bytes)
                        .and_then(|()| file.sync_all())
                        .with_context(|| format!("cannot truncate {}", path.display()))?;
                }
            }
            None => truncate_series(&path, None)?,
        }
    }
    Ok(())
}

/// Drops the frames after `time` from the VTU series list at `path` (removed when
/// none is left).
pub(crate) fn prune_pvd(path: &Path, time: f64) -> Result<()> {
    if !path.exists() {
        return Ok(());
    }
    let entries = vtu::read_pvd(path)?;
    // built beside and renamed over: a process killed here leaves the old list or the
    // pruned one, never a partial one
    let tmp = path.with_file_name(".grains.pvd.prune.tmp");
    let _ = std::fs::remove_file(&tmp);
    let mut pvd = PvdWriter::new(&tmp);
    let mut any = false;
    for (t, file) in entries.into_iter().filter(|(t, _)| *t <= time) {
        pvd.add(t, file)?;
        any = true;
    }
    if any {
        std::fs::rename(&tmp, path)
            .with_context(|| format!("cannot replace {}", path.display()))?;
    } else {
        std::fs::remove_file(path).with_context(|| format!("cannot remove {}", path.display()))?;
    }
    Ok(())
}

/// Writes a value as pretty JSON.
pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("cannot write {}", path.display()))
}

/// Reads a CSV file with `#` comment lines into rows.
pub(crate) fn read_csv<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>> {
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_path(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    reader
        .deserialize()
        .collect::<Result<Vec<T>, _>>()
        .with_context(|| format!("cannot parse {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::{LOCK_FILE, RunDirLock, truncate_series};

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("dem-cli-unit-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn truncation_drops_rows_after_the_step_and_a_line_cut_by_a_crash() {
        let dir = scratch("truncate");
        let path = dir.join("thermo.csv");
        // the last line "2" was cut while "2500,..." was written: a valid-looking step
        std::fs::write(&path, "# c\nstep,x\n0,1.0\n1000,2.0\n2000,3.0\n2").unwrap();
        truncate_series(&path, Some(1000)).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "# c\nstep,x\n0,1.0\n1000,2.0\n"
        );
        // a ragged row is dropped too
        std::fs::write(&path, "# c\nstep,x\n0,1.0\n5,\n7\n").unwrap();
        truncate_series(&path, Some(1000)).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "# c\nstep,x\n0,1.0\n5,\n"
        );
        // preamble only (killed before the first row): removed, so it is written again
        std::fs::write(&path, "# c\n# d\n").unwrap();
        truncate_series(&path, Some(1000)).unwrap();
        assert!(!path.exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_locked_folder_is_refused_with_the_pid_and_left_untouched() {
        let dir = scratch("lock");
        let first = RunDirLock::acquire(&dir).unwrap();
        let pid = std::process::id().to_string();
        assert_eq!(
            std::fs::read_to_string(dir.join(LOCK_FILE)).unwrap().trim(),
            pid
        );
        // a temporary file a live write could own: the refused locker must leave it
        let tmp = dir.join(".run.json.1.0.tmp");
        std::fs::write(&tmp, b"partial").unwrap();
        // flock locks belong to the open file, so a second open in this process is
        // refused as another process would be
        let err = RunDirLock::acquire(&dir).unwrap_err().to_string();
        assert!(err.contains(&format!("pid {pid}")), "{err}");
        assert!(err.contains(&dir.display().to_string()), "{err}");
        assert!(tmp.exists());
        drop(first);
        let again = RunDirLock::acquire(&dir).unwrap();
        assert_eq!(again.removed_temporaries(), std::slice::from_ref(&tmp));
        assert!(!tmp.exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn stale_temporaries_are_removed_in_every_folder_of_the_run_and_nothing_else() {
        let dir = scratch("temporaries");
        let prep = dir.join("checkpoints/preparation");
        std::fs::create_dir_all(&prep).unwrap();
        std::fs::create_dir_all(dir.join("dumps")).unwrap();
        std::fs::create_dir_all(dir.join("L12-rate2.4e-3/checkpoints")).unwrap();
        std::fs::create_dir_all(dir.join("notes")).unwrap();
        let stale = [
            dir.join(".thermo.csv.7.3.tmp"),
            dir.join("checkpoints/.ckpt-000000001000.dem.7.1.tmp"),
            prep.join(".ckpt-000000000500.dem.7.0.tmp"),
            dir.join("dumps/.grains.pvd.prune.tmp"),
            dir.join("L12-rate2.4e-3/checkpoints/.ckpt-000000000500.dem.7.2.tmp"),
            dir.join("L12-rate2.4e-3/.mixing.csv.7.4.tmp"),
        ];
        let kept = [
            dir.join("thermo.csv"),
            dir.join("checkpoints/ckpt-000000001000.dem"),
            dir.join("notes.tmp"),
            dir.join("notes/.draft.tmp"),
        ];
        for p in stale.iter().chain(&kept) {
            std::fs::write(p, b"x").unwrap();
        }
        let lock = RunDirLock::acquire(&dir).unwrap();
        let mut expected = stale.to_vec();
        expected.sort();
        assert_eq!(lock.removed_temporaries(), expected.as_slice());
        assert!(stale.iter().all(|p| !p.exists()));
        assert!(kept.iter().all(|p| p.exists()));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
