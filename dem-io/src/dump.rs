//! LAMMPS `dump custom` text files: a writer (OVITO opens its output) and a reader of
//! any column order, frame by frame.
//!
//! Written frame:
//! ```text
//! ITEM: TIME
//! 0.001
//! ITEM: TIMESTEP
//! 100
//! ITEM: NUMBER OF ATOMS
//! 13147
//! ITEM: BOX BOUNDS pp pp ff
//! 0.0 54.241
//! 0.0 54.241
//! 0.0 54.241
//! ITEM: ATOMS id type radius mass x y z vx vy vz omegax omegay omegaz fx fy fz
//! ...
//! ```
//! The reader takes the columns from the `ITEM: ATOMS` header: `id` and one of
//! `x y z` / `xu yu zu` (unwrapped) / `xs ys zs` (scaled) are required; `type`,
//! `radius` or `diameter`, `mass`, `vx vy vz`, `omegax omegay omegaz`, `fx fy fz`,
//! `tqx tqy tqz` are optional (zeros when missing, flagged in [`DumpFrame::present`]);
//! other columns are ignored.
//!
//! The reader refuses, naming the line, the grain id and the column: a value that is
//! not a finite number (NaN, inf) in any column it reads, type 0, and an id seen twice
//! in a frame ([`DumpError::BadValue`], [`DumpError::DuplicateId`]); a missing required
//! column is [`DumpError::MissingColumn`]. [`DumpFrame::checked_state`] (and
//! [`read_last_state`], which adds the file's name) also needs `type`, `radius` or
//! `diameter` and `mass`, radii and masses > 0, and optionally types in `1..=n`.

use crate::state::{Boundary, State, fmt_f64, safe_capacity};
use dem_core::{Domain, Grains, Vec3};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::Path;
use thiserror::Error;

/// What can be wrong with a dump file.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DumpError {
    /// A line could not be read.
    #[error("line {line}: {message}")]
    Syntax {
        /// 1-based line number.
        line: usize,
        /// What was wrong and what is allowed.
        message: String,
    },
    /// The file ends inside a frame.
    #[error("line {line}: the file ends inside a frame: {message}")]
    Truncated {
        /// Last line read.
        line: usize,
        /// What was still expected.
        message: String,
    },
    /// The file has no frame.
    #[error("the dump holds no frame")]
    Empty,
    /// Reading or writing failed.
    #[error("{path}: {message}")]
    Io {
        /// The path (or `<stream>`).
        path: String,
        /// The system's message.
        message: String,
    },
    /// A contact to be written names a grain index outside the grains.
    #[error("contact {contact}: {message}")]
    Contact {
        /// 0-based position in the contact list (pairs first, then walls).
        contact: usize,
        /// What was wrong.
        message: String,
    },
    /// A grain's value is not allowed (not a number, not finite, a type out of range,
    /// a radius or mass the state cannot run with).
    #[error("line {line}: grain id {id}, column `{column}`: {message}")]
    BadValue {
        /// 1-based line number of the grain's line.
        line: usize,
        /// The grain's id.
        id: u64,
        /// The column (as named in `ITEM: ATOMS`).
        column: String,
        /// What was wrong and what is allowed.
        message: String,
    },
    /// A grain id appears twice in one frame.
    #[error(
        "line {line}: grain id {id} appears twice in the frame (first on line {first}); ids must be unique"
    )]
    DuplicateId {
        /// Line of the second occurrence.
        line: usize,
        /// The id.
        id: u64,
        /// Line of the first occurrence.
        first: usize,
    },
    /// `ITEM: ATOMS` lacks a column the reader or the state needs.
    #[error("line {line}: ITEM: ATOMS has no `{column}` column: {message}")]
    MissingColumn {
        /// Line of the `ITEM: ATOMS` header.
        line: usize,
        /// The missing column.
        column: String,
        /// Why it is needed, and what is accepted instead.
        message: String,
    },
    /// An error in a named file.
    #[error("{path}: {error}")]
    InFile {
        /// The path.
        path: String,
        /// The error.
        error: Box<DumpError>,
    },
}

pub(crate) fn missing(line: usize, column: &str, message: impl Into<String>) -> DumpError {
    DumpError::MissingColumn {
        line,
        column: column.into(),
        message: message.into(),
    }
}

fn bad_value(line: usize, id: u64, column: &str, message: impl Into<String>) -> DumpError {
    DumpError::BadValue {
        line,
        id,
        column: column.into(),
        message: message.into(),
    }
}

pub(crate) fn syntax(line: usize, message: impl Into<String>) -> DumpError {
    DumpError::Syntax {
        line,
        message: message.into(),
    }
}

/// Which optional quantities a frame held (missing ones are zero in the grains).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Present {
    /// `type`.
    pub grain_type: bool,
    /// `radius` or `diameter`.
    pub radius: bool,
    /// `mass`.
    pub mass: bool,
    /// `vx vy vz`.
    pub velocity: bool,
    /// `omegax omegay omegaz`.
    pub spin: bool,
    /// `fx fy fz`.
    pub force: bool,
    /// `tqx tqy tqz`.
    pub torque: bool,
}

/// One frame of a dump.
#[derive(Debug, Clone, PartialEq)]
pub struct DumpFrame {
    /// `ITEM: TIMESTEP`.
    pub step: u64,
    /// `ITEM: TIME`, when the file has it.
    pub time: Option<f64>,
    /// Lower box corner.
    pub lo: Vec3,
    /// Upper box corner.
    pub hi: Vec3,
    /// Boundary flags per axis as written (`pp`, `ff`, `fs`, `sm`, …).
    pub boundary: [String; 3],
    /// The column names of `ITEM: ATOMS`.
    pub columns: Vec<String>,
    /// The grains (force and torque filled when present; missing columns are zero,
    /// missing types are 1; the inverse inertia follows mass and radius).
    pub grains: Grains,
    /// Which optional columns were present.
    pub present: Present,
    /// Line number of the `ITEM: ATOMS` header (grain `k` is on the line `k + 1` below),
    /// for messages.
    pub atoms_line: usize,
}

impl DumpFrame {
    /// Whether each axis is periodic (`pp`).
    pub fn periodic(&self) -> [bool; 3] {
        [0, 1, 2].map(|k| self.boundary[k] == "pp")
    }

    /// The box: periodic where the flags say `pp`; walls at rest at the z bounds if
    /// `z_walls` and z is not periodic (a dump does not record walls).
    pub fn domain(&self, z_walls: bool) -> Domain {
        Boundary {
            periodic: self.periodic(),
            z_walls,
        }
        .domain(self.lo, self.hi)
    }

    /// The frame as a state (time 0 when the dump has none), as read: missing columns
    /// stay zero (types 1). For a state to run or analyse use [`Self::checked_state`].
    pub fn to_state(&self, z_walls: bool) -> State {
        State {
            grains: self.grains.clone(),
            domain: self.domain(z_walls),
            step: self.step,
            time: self.time.unwrap_or(0.0),
        }
    }
}

impl DumpFrame {
    /// The line of grain `k`, for messages.
    fn grain_line(&self, k: usize) -> usize {
        self.atoms_line + 1 + k
    }

    /// Refuses a grain type outside `1..=type_count`, naming the grain's line and id.
    pub fn check_types(&self, type_count: u32) -> Result<(), DumpError> {
        for (k, (&t, &id)) in self
            .grains
            .grain_type
            .iter()
            .zip(&self.grains.id)
            .enumerate()
        {
            if !(1..=type_count).contains(&t) {
                return Err(bad_value(
                    self.grain_line(k),
                    id,
                    "type",
                    format!("type {t} is outside the allowed types 1..={type_count}"),
                ));
            }
        }
        Ok(())
    }

    /// The frame as a state a run or an analysis can use: the dump must have the
    /// `type`, `radius` (or `diameter`) and `mass` columns (a missing one is named as
    /// missing), every radius and mass must be > 0, and with `type_count` every type in
    /// `1..=type_count`. The reader has already refused non-finite values, duplicate ids
    /// and type 0. Errors name the line, the grain id and the column; a file's name is
    /// added by [`read_last_state`].
    pub fn checked_state(
        &self,
        z_walls: bool,
        type_count: Option<u32>,
    ) -> Result<State, DumpError> {
        let line = self.atoms_line;
        if !self.present.grain_type {
            return Err(missing(
                line,
                "type",
                "the state needs each grain's type (for the mixing index and the laws)",
            ));
        }
        if !self.present.radius {
            return Err(missing(
                line,
                "radius",
                "the state needs each grain's size: give `radius` or `diameter`",
            ));
        }
        if !self.present.mass {
            return Err(missing(
                line,
                "mass",
                "the state needs each grain's mass (the dynamics and mass-weighted averages)",
            ));
        }
        if let Some(n) = type_count {
            self.check_types(n)?;
        }
        let radius_column = if self.columns.iter().any(|c| c == "radius") {
            "radius"
        } else {
            "diameter"
        };
        let g = &self.grains;
        for k in 0..g.len() {
            // a diameter column is named with the value it held, not the radius from it
            let size = if radius_column == "diameter" {
                2.0 * g.radius[k]
            } else {
                g.radius[k]
            };
            for (column, value) in [(radius_column, size), ("mass", g.mass[k])] {
                // the reader refused non-finite values, but a frame may be built in code
                if !value.is_finite() || value <= 0.0 {
                    return Err(bad_value(
                        self.grain_line(k),
                        g.id[k],
                        column,
                        format!(
                            "{value} is not allowed: a grain's {column} must be finite and > 0"
                        ),
                    ));
                }
            }
        }
        Ok(self.to_state(z_walls))
    }
}

/// The last frame of a dump file as a checked state ([`DumpFrame::checked_state`]);
/// errors name the file, the line, the grain id and the column.
pub fn read_last_state(
    path: impl AsRef<Path>,
    z_walls: bool,
    type_count: Option<u32>,
) -> Result<State, DumpError> {
    let path = path.as_ref();
    read_last_frame(path)?
        .checked_state(z_walls, type_count)
        .map_err(|e| DumpError::InFile {
            path: path.display().to_string(),
            error: Box::new(e),
        })
}

/// Writes frames in LAMMPS `dump custom` format, flushing after each frame.
pub struct DumpWriter<W: Write> {
    out: W,
    torque: bool,
    time: bool,
}

/// Columns written by [`DumpWriter`] (plus `tqx tqy tqz` with torques on).
pub const DUMP_COLUMNS: &str = "id type radius mass x y z vx vy vz omegax omegay omegaz fx fy fz";

impl DumpWriter<BufWriter<File>> {
    /// Creates (truncates) a dump file.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, DumpError> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|e| io_error(path, e))?;
        Ok(Self::new(BufWriter::new(file)))
    }

    /// Opens a dump file for appending frames (created if missing).
    pub fn append(path: impl AsRef<Path>) -> Result<Self, DumpError> {
        let path = path.as_ref();
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| io_error(path, e))?;
        Ok(Self::new(BufWriter::new(file)))
    }
}

pub(crate) fn io_error(path: &Path, e: std::io::Error) -> DumpError {
    DumpError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

impl<W: Write> DumpWriter<W> {
    /// A writer into `out` (columns [`DUMP_COLUMNS`], with `ITEM: TIME`).
    pub fn new(out: W) -> Self {
        Self {
            out,
            torque: false,
            time: true,
        }
    }

    /// Also write torques (`tqx tqy tqz`).
    pub fn with_torque(mut self, on: bool) -> Self {
        self.torque = on;
        self
    }

    /// Write `ITEM: TIME` before each frame (on by default).
    pub fn with_time(mut self, on: bool) -> Self {
        self.time = on;
        self
    }

    /// Writes one frame and flushes.
    pub fn write_frame(
        &mut self,
        step: u64,
        time: f64,
        grains: &Grains,
        domain: &Domain,
    ) -> Result<(), DumpError> {
        let mut s = String::with_capacity(256 + grains.len() * 320);
        if self.time {
            let _ = writeln!(s, "ITEM: TIME\n{}", fmt_f64(time));
        }
        let _ = writeln!(s, "ITEM: TIMESTEP\n{step}");
        let _ = writeln!(s, "ITEM: NUMBER OF ATOMS\n{}", grains.len());
        let flag = |k: usize| if domain.periodic[k] { "pp" } else { "ff" };
        let _ = writeln!(s, "ITEM: BOX BOUNDS {} {} {}", flag(0), flag(1), flag(2));
        for k in 0..3 {
            let _ = writeln!(s, "{} {}", fmt_f64(domain.lo[k]), fmt_f64(domain.hi[k]));
        }
        let _ = write!(s, "ITEM: ATOMS {DUMP_COLUMNS}");
        s.push_str(if self.torque { " tqx tqy tqz\n" } else { "\n" });
        let n = grains.len();
        let zero = Vec3::zeros();
        for i in 0..n {
            let v3 = |v: &[Vec3]| v.get(i).copied().unwrap_or(zero);
            let _ = write!(
                s,
                "{} {} {} {}",
                grains.id[i],
                grains.grain_type.get(i).copied().unwrap_or(1),
                fmt_f64(grains.radius.get(i).copied().unwrap_or(0.0)),
                fmt_f64(grains.mass.get(i).copied().unwrap_or(0.0)),
            );
            let mut vectors = vec![
                v3(&grains.position),
                v3(&grains.velocity),
                v3(&grains.spin),
                v3(&grains.force),
            ];
            if self.torque {
                vectors.push(v3(&grains.torque));
            }
            for v in vectors {
                let _ = write!(s, " {} {} {}", fmt_f64(v.x), fmt_f64(v.y), fmt_f64(v.z));
            }
            s.push('\n');
        }
        self.out
            .write_all(s.as_bytes())
            .and_then(|_| self.out.flush())
            .map_err(|e| DumpError::Io {
                path: "<stream>".into(),
                message: e.to_string(),
            })
    }

    /// The inner writer.
    pub fn into_inner(self) -> W {
        self.out
    }
}

/// Reads frames one at a time from any buffered reader.
pub struct DumpReader<R: BufRead> {
    input: R,
    line: usize,
    peeked: Option<String>,
    done: bool,
}

impl DumpReader<BufReader<File>> {
    /// Opens a dump file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, DumpError> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|e| io_error(path, e))?;
        Ok(Self::new(BufReader::new(file)))
    }
}

/// Reads every frame of a dump file.
pub fn read_dump_file(path: impl AsRef<Path>) -> Result<Vec<DumpFrame>, DumpError> {
    let path = path.as_ref();
    let wrap = |e: DumpError| match e {
        e @ DumpError::Io { .. } => e,
        e => DumpError::InFile {
            path: path.display().to_string(),
            error: Box::new(e),
        },
    };
    DumpReader::open(path)?
        .collect::<Result<Vec<_>, _>>()
        .map_err(wrap)
}

/// The last frame of a dump file.
pub fn read_last_frame(path: impl AsRef<Path>) -> Result<DumpFrame, DumpError> {
    let path = path.as_ref();
    let mut last = None;
    for frame in DumpReader::open(path)? {
        last = Some(frame.map_err(|e| DumpError::InFile {
            path: path.display().to_string(),
            error: Box::new(e),
        })?);
    }
    last.ok_or(DumpError::Empty)
}

/// Parses every frame of a dump held in a string.
pub fn parse_dump(text: &str) -> Result<Vec<DumpFrame>, DumpError> {
    DumpReader::new(text.as_bytes()).collect()
}

/// Where a position column set comes from.
#[derive(Clone, Copy, PartialEq)]
enum PositionKind {
    Plain,
    Unwrapped,
    Scaled,
}

struct ColumnMap {
    id: usize,
    grain_type: Option<usize>,
    radius: Option<usize>,
    diameter: Option<usize>,
    mass: Option<usize>,
    position: [usize; 3],
    position_kind: PositionKind,
    velocity: Option<[usize; 3]>,
    spin: Option<[usize; 3]>,
    force: Option<[usize; 3]>,
    torque: Option<[usize; 3]>,
}

impl ColumnMap {
    fn new(columns: &[String], line: usize) -> Result<Self, DumpError> {
        let find = |name: &str| columns.iter().position(|c| c == name);
        let triple = |a: &str, b: &str, c: &str| -> Result<Option<[usize; 3]>, DumpError> {
            match (find(a), find(b), find(c)) {
                (Some(x), Some(y), Some(z)) => Ok(Some([x, y, z])),
                (None, None, None) => Ok(None),
                (x, y, _) => {
                    let absent = if x.is_none() {
                        a
                    } else if y.is_none() {
                        b
                    } else {
                        c
                    };
                    Err(missing(
                        line,
                        absent,
                        format!("columns {a} {b} {c} must appear all three or none"),
                    ))
                }
            }
        };
        let id = find("id").ok_or_else(|| missing(line, "id", "every grain needs its id"))?;
        let (position, position_kind) = if let Some(p) = triple("x", "y", "z")? {
            (p, PositionKind::Plain)
        } else if let Some(p) = triple("xu", "yu", "zu")? {
            (p, PositionKind::Unwrapped)
        } else if let Some(p) = triple("xs", "ys", "zs")? {
            (p, PositionKind::Scaled)
        } else {
            return Err(missing(
                line,
                "x",
                "ITEM: ATOMS needs positions: `x y z`, `xu yu zu` or `xs ys zs`",
            ));
        };
        Ok(Self {
            id,
            grain_type: find("type"),
            radius: find("radius"),
            diameter: find("diameter"),
            mass: find("mass"),
            position,
            position_kind,
            velocity: triple("vx", "vy", "vz")?,
            spin: triple("omegax", "omegay", "omegaz")?,
            force: triple("fx", "fy", "fz")?,
            torque: triple("tqx", "tqy", "tqz")?,
        })
    }
}

impl<R: BufRead> DumpReader<R> {
    /// A reader of `input`.
    pub fn new(input: R) -> Self {
        Self {
            input,
            line: 0,
            peeked: None,
            done: false,
        }
    }

    /// The number of the last line read.
    pub fn line(&self) -> usize {
        self.line
    }

    fn next_line(&mut self) -> Result<Option<String>, DumpError> {
        if let Some(l) = self.peeked.take() {
            self.line += 1;
            return Ok(Some(l));
        }
        let mut buf = String::new();
        match self.input.read_line(&mut buf) {
            Ok(0) => Ok(None),
            Ok(_) => {
                self.line += 1;
                Ok(Some(buf.trim_end_matches(['\n', '\r']).to_string()))
            }
            Err(e) => Err(DumpError::Io {
                path: "<stream>".into(),
                message: format!("line {}: {e}", self.line + 1),
            }),
        }
    }

    fn expect_line(&mut self, what: &str) -> Result<String, DumpError> {
        self.next_line()?.ok_or_else(|| DumpError::Truncated {
            line: self.line,
            message: format!("expected {what}"),
        })
    }

    /// Reads the next frame; `Ok(None)` at the end of the input.
    pub fn next_frame(&mut self) -> Result<Option<DumpFrame>, DumpError> {
        // skip blank lines between frames
        let first = loop {
            match self.next_line()? {
                None => return Ok(None),
                Some(l) if l.trim().is_empty() => continue,
                Some(l) => break l,
            }
        };
        let mut item = first;
        let mut step: Option<u64> = None;
        let mut time: Option<f64> = None;
        let mut count: Option<u64> = None;
        let mut bounds: Option<([String; 3], Vec3, Vec3)> = None;
        loop {
            let line = self.line;
            let Some(name) = item.trim().strip_prefix("ITEM:").map(str::trim) else {
                return Err(syntax(
                    line,
                    format!("expected an `ITEM:` line, found `{}`", clip(&item)),
                ));
            };
            if name == "TIMESTEP" {
                let v = self.expect_line("the timestep")?;
                step = Some(parse_int(self.line, v.trim(), "timestep")?);
            } else if name == "TIME" {
                let v = self.expect_line("the time")?;
                time = Some(parse_float(self.line, v.trim(), "time")?);
            } else if name == "UNITS" {
                self.expect_line("the unit style")?;
            } else if name == "NUMBER OF ATOMS" {
                let v = self.expect_line("the number of atoms")?;
                count = Some(parse_int(self.line, v.trim(), "number of atoms")?);
            } else if let Some(flags) = name.strip_prefix("BOX BOUNDS") {
                let (flags, lo, hi) = read_box_bounds(line, flags, |what| {
                    let v = self.expect_line(what)?;
                    Ok((self.line, v))
                })?;
                bounds = Some((flags, lo, hi));
            } else if let Some(columns) = name.strip_prefix("ATOMS") {
                let columns: Vec<String> = columns.split_whitespace().map(String::from).collect();
                let Some(step) = step else {
                    return Err(syntax(line, "ITEM: ATOMS before ITEM: TIMESTEP"));
                };
                let Some(n) = count else {
                    return Err(syntax(line, "ITEM: ATOMS before ITEM: NUMBER OF ATOMS"));
                };
                let Some((boundary, lo, hi)) = bounds else {
                    return Err(syntax(line, "ITEM: ATOMS before ITEM: BOX BOUNDS"));
                };
                let map = ColumnMap::new(&columns, line)?;
                let grains = self.read_atoms(n, &columns, &map, lo, hi)?;
                let present = Present {
                    grain_type: map.grain_type.is_some(),
                    radius: map.radius.is_some() || map.diameter.is_some(),
                    mass: map.mass.is_some(),
                    velocity: map.velocity.is_some(),
                    spin: map.spin.is_some(),
                    force: map.force.is_some(),
                    torque: map.torque.is_some(),
                };
                return Ok(Some(DumpFrame {
                    step,
                    time,
                    lo,
                    hi,
                    boundary,
                    columns,
                    grains,
                    present,
                    atoms_line: line,
                }));
            } else {
                return Err(syntax(line, format!("unknown item `ITEM: {}`", clip(name))));
            }
            item = self.expect_line("the next ITEM")?;
        }
    }

    fn read_atoms(
        &mut self,
        n: u64,
        columns: &[String],
        map: &ColumnMap,
        lo: Vec3,
        hi: Vec3,
    ) -> Result<Grains, DumpError> {
        let cap = safe_capacity(n);
        let mut g = Grains::with_capacity(cap);
        let zero = Vec3::zeros();
        // the line each id was first seen on, to name both lines of a duplicate
        let mut seen: std::collections::HashMap<u64, usize> =
            std::collections::HashMap::with_capacity(cap);
        for _ in 0..n {
            let l = self.expect_line("an atom line")?;
            let line = self.line;
            let t: Vec<&str> = l.split_whitespace().collect();
            if t.len() != columns.len() {
                return Err(syntax(
                    line,
                    format!(
                        "{} values for the {} columns of ITEM: ATOMS",
                        t.len(),
                        columns.len()
                    ),
                ));
            }
            let id: u64 = parse_int(line, t[map.id], "id")?;
            if let Some(first) = seen.insert(id, line) {
                return Err(DumpError::DuplicateId { line, id, first });
            }
            // every value read must be a finite number: a NaN or an infinity in a state
            // would spread through every later step without an error
            let f = |k: usize| -> Result<f64, DumpError> {
                let x: f64 = t[k].parse().map_err(|_| {
                    bad_value(
                        line,
                        id,
                        &columns[k],
                        format!("cannot read `{}` as a number", clip(t[k])),
                    )
                })?;
                if x.is_finite() {
                    Ok(x)
                } else {
                    Err(bad_value(
                        line,
                        id,
                        &columns[k],
                        format!(
                            "`{}` is not finite (NaN and infinities are refused)",
                            clip(t[k])
                        ),
                    ))
                }
            };
            let v3 = |c: Option<[usize; 3]>| -> Result<Vec3, DumpError> {
                match c {
                    Some([a, b, c]) => Ok(Vec3::new(f(a)?, f(b)?, f(c)?)),
                    None => Ok(zero),
                }
            };
            g.id.push(id);
            g.grain_type.push(match map.grain_type {
                Some(k) => {
                    let ty: u32 = parse_int(line, t[k], "type").map_err(|_| {
                        bad_value(
                            line,
                            id,
                            "type",
                            format!("`{}` is not a grain type (an integer >= 1)", clip(t[k])),
                        )
                    })?;
                    // LAMMPS numbers types from 1; 0 would index no powder species
                    if ty == 0 {
                        return Err(bad_value(
                            line,
                            id,
                            "type",
                            "type 0 is not allowed: types start at 1",
                        ));
                    }
                    ty
                }
                None => 1,
            });
            g.radius.push(match (map.radius, map.diameter) {
                (Some(k), _) => f(k)?,
                (None, Some(k)) => 0.5 * f(k)?,
                (None, None) => 0.0,
            });
            g.mass.push(match map.mass {
                Some(k) => f(k)?,
                None => 0.0,
            });
            let mut p = v3(Some(map.position))?;
            if map.position_kind == PositionKind::Scaled {
                p = lo + (hi - lo).component_mul(&p);
            }
            g.position.push(p);
            g.velocity.push(v3(map.velocity)?);
            g.spin.push(v3(map.spin)?);
            g.force.push(v3(map.force)?);
            g.torque.push(v3(map.torque)?);
            g.inverse_inertia.push(0.0);
        }
        g.refresh_inertia();
        Ok(g)
    }
}

impl<R: BufRead> Iterator for DumpReader<R> {
    type Item = Result<DumpFrame, DumpError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_frame() {
            Ok(Some(f)) => Some(Ok(f)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

pub(crate) fn clip(s: &str) -> String {
    s.chars().take(60).collect()
}

pub(crate) fn parse_int<T: std::str::FromStr + TryFrom<u64>>(
    line: usize,
    token: &str,
    what: &str,
) -> Result<T, DumpError> {
    if let Ok(v) = token.parse::<T>() {
        return Ok(v);
    }
    // some tools write integers as floats: accept an integral value
    let bad = || {
        syntax(
            line,
            format!("{what}: `{}` is not a non-negative integer", clip(token)),
        )
    };
    let x: f64 = token.parse().map_err(|_| bad())?;
    if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x < 1.8e19 {
        T::try_from(x as u64).map_err(|_| bad())
    } else {
        Err(bad())
    }
}

pub(crate) fn parse_float(line: usize, token: &str, what: &str) -> Result<f64, DumpError> {
    token.parse::<f64>().map_err(|_| {
        syntax(
            line,
            format!("{what}: cannot read `{}` as a number", clip(token)),
        )
    })
}

/// The boundary flags and the box of an `ITEM: BOX BOUNDS <flags>` header at `line`,
/// its three bound lines read by `expect` (which gives each line's number and text):
/// the per-atom and the contact dump readers' one parser of it.
pub(crate) fn read_box_bounds(
    line: usize,
    flags: &str,
    mut expect: impl FnMut(&str) -> Result<(usize, String), DumpError>,
) -> Result<([String; 3], Vec3, Vec3), DumpError> {
    let flags: Vec<&str> = flags.split_whitespace().collect();
    if flags.iter().any(|f| matches!(*f, "xy" | "xz" | "yz")) {
        return Err(syntax(line, "triclinic boxes are not supported"));
    }
    let flags: [String; 3] = match flags.as_slice() {
        [a, b, c] => [a.to_string(), b.to_string(), c.to_string()],
        [] => ["pp".into(), "pp".into(), "pp".into()],
        _ => {
            return Err(syntax(
                line,
                "BOX BOUNDS takes three boundary flags, as `pp pp ff`",
            ));
        }
    };
    let mut lo = Vec3::zeros();
    let mut hi = Vec3::zeros();
    for k in 0..3 {
        let (at, v) = expect("a box bounds line")?;
        let t: Vec<&str> = v.split_whitespace().collect();
        if t.len() != 2 {
            return Err(syntax(
                at,
                format!("a box bounds line has 2 numbers `lo hi`, found {}", t.len()),
            ));
        }
        lo[k] = parse_float(at, t[0], "box lower bound")?;
        hi[k] = parse_float(at, t[1], "box upper bound")?;
        if !(lo[k].is_finite() && hi[k].is_finite() && hi[k] > lo[k]) {
            return Err(syntax(at, "box bounds must be finite with hi > lo"));
        }
    }
    Ok((flags, lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::Grain;

    const PAIR2: &str = include_str!("../tests/data/pair2_head.dump");

    fn sample() -> (Grains, Domain) {
        let mut g = Grains::new();
        for k in 0..5u64 {
            let mut grain = Grain::at_rest(
                10 + k,
                (k % 7) as u32 + 1,
                0.5 + 0.1 * k as f64,
                1.0 + k as f64 / 3.0,
                Vec3::new(k as f64 * 1.1, 2.0 / 3.0, 1e-9 * k as f64 + 5.0),
            );
            grain.velocity = Vec3::new(1e-300, -0.1, 7.0);
            grain.spin = Vec3::new(3.0, f64::MIN_POSITIVE, -1e22);
            g.push(grain);
            g.force[k as usize] = Vec3::new(0.1, 0.2, 0.3 * k as f64);
            g.torque[k as usize] = Vec3::new(-1.0, 1.0 / 7.0, 0.0);
        }
        (
            g,
            Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(30.0)),
        )
    }

    #[test]
    fn written_dump_reads_back_exactly() {
        let (g, d) = sample();
        let mut w = DumpWriter::new(Vec::new()).with_torque(true);
        w.write_frame(7, 0.25, &g, &d).unwrap();
        w.write_frame(8, 0.5, &g, &d).unwrap();
        let text = String::from_utf8(w.into_inner()).unwrap();
        let frames = parse_dump(&text).unwrap();
        assert_eq!(frames.len(), 2);
        let f = &frames[1];
        assert_eq!((f.step, f.time), (8, Some(0.5)));
        assert_eq!(f.grains, g);
        assert_eq!(f.boundary, ["pp", "pp", "ff"].map(String::from));
        assert_eq!(f.domain(true), d);
        assert!(f.present.force && f.present.torque && f.present.mass);
        // without torques: the rest still exact, torque zero and flagged missing
        let mut w = DumpWriter::new(Vec::new());
        w.write_frame(1, 0.0, &g, &d).unwrap();
        let f = &parse_dump(std::str::from_utf8(&w.into_inner()).unwrap()).unwrap()[0];
        assert!(!f.present.torque);
        assert_eq!(f.grains.force, g.force);
        assert!(f.grains.torque.iter().all(|t| *t == Vec3::zeros()));
    }

    /// The `f64` nearest to a decimal (as LAMMPS's `%.17g` text is meant).
    fn num(s: &str) -> f64 {
        s.parse().unwrap()
    }

    #[test]
    fn reads_lammps_reference_dump() {
        let frames = parse_dump(PAIR2).unwrap();
        assert_eq!(frames.len(), 3);
        let f = &frames[0];
        assert_eq!(f.step, 0);
        assert_eq!(f.time, None);
        assert_eq!(f.periodic(), [false; 3]);
        assert_eq!(f.hi, Vec3::repeat(20.0));
        assert_eq!(f.grains.len(), 2);
        assert_eq!(f.grains.radius[0], num("1.1060000000000001"));
        assert_eq!(f.grains.mass[1], num("4.1200000000000001"));
        assert_eq!(f.grains.position[1].x, num("11.473333333333301"));
        assert_eq!(f.grains.force[0].x, num("-895.33937494764098"));
        assert_eq!(f.grains.torque[0].z, num("172.39286959991534"));
        assert!(f.present.torque && f.present.force);
        assert_eq!(frames[2].step, 2);
        assert_eq!(frames[1].grains.spin[0].x, num("-0.00021420122091620538"));
    }

    #[test]
    fn reads_full_reference_dumps_when_present() {
        let dir =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/validation/lammps-pair2");
        for name in ["pair2_novisc.dump", "pair2_visc0.01.dump"] {
            let path = dir.join(name);
            if !path.exists() {
                continue;
            }
            let frames = read_dump_file(&path).unwrap();
            assert_eq!(frames.len(), 1001);
            assert_eq!(frames.last().unwrap().step, 1000);
            assert_eq!(read_last_frame(&path).unwrap(), frames[1000]);
        }
    }

    #[test]
    fn any_column_order_and_variants() {
        let text = "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n0 10\n0 10\n0 20\n\
                    ITEM: ATOMS zs ys xs diameter id extra\n0.5 0.5 0.25 2.0 3 foo\n0 0 0 1.0 4.0 bar\n";
        let f = &parse_dump(text).unwrap()[0];
        assert_eq!(f.grains.id, vec![3, 4]);
        assert_eq!(f.grains.position[0], Vec3::new(2.5, 5.0, 10.0));
        assert_eq!(f.grains.radius, vec![1.0, 0.5]);
        assert_eq!(f.grains.grain_type, vec![1, 1]);
        assert!(!f.present.mass && !f.present.velocity && f.present.radius);
    }

    #[test]
    fn errors_name_the_line() {
        let head = "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n0 10\n0 10\n0 20\n";
        let cases: &[(&str, &str)] = &[
            ("ITEM: ATOMS id x y z\n1 0 0 0\n2 0 0\n", "line 11:"),
            ("ITEM: ATOMS id x y z\n1 0 0 0\n2 0 zz 0\n", "line 11:"),
            ("ITEM: ATOMS id x y z\n1 0 0 0\n", "ends inside a frame"),
            ("ITEM: ATOMS id x y\n", "line 9:"),
            ("ITEM: ATOMS type x y z\n", "no `id`"),
            ("ITEM: ATOMS id x y z vx vy\n", "all three or none"),
            ("ITEM: FOO\n", "unknown item"),
            (
                "ITEM: ATOMS id x y z\n-1 0 0 0\n2 0 0 0\n",
                "non-negative integer",
            ),
        ];
        for (tail, expected) in cases {
            let e = parse_dump(&format!("{head}{tail}")).unwrap_err();
            assert!(e.to_string().contains(expected), "{tail}: {e}");
        }
        let e = parse_dump("ITEM: TIMESTEP\nabc\n").unwrap_err();
        assert!(e.to_string().starts_with("line 2:"), "{e}");
        let e = parse_dump(
            "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS xy xz yz pp pp pp\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("triclinic"), "{e}");
        let e = parse_dump("hello\n").unwrap_err();
        assert!(e.to_string().contains("line 1:"), "{e}");
        let e = parse_dump(
            "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n1 0\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("hi > lo"), "{e}");
    }

    #[test]
    fn file_helpers() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.dump");
        let (g, d) = sample();
        DumpWriter::create(&p)
            .unwrap()
            .write_frame(1, 0.1, &g, &d)
            .unwrap();
        DumpWriter::append(&p)
            .unwrap()
            .write_frame(2, 0.2, &g, &d)
            .unwrap();
        let frames = read_dump_file(&p).unwrap();
        assert_eq!(frames.len(), 2);
        assert_eq!(read_last_frame(&p).unwrap().step, 2);
        std::fs::write(&p, "").unwrap();
        assert_eq!(read_last_frame(&p).unwrap_err(), DumpError::Empty);
        std::fs::write(&p, "ITEM: TIMESTEP\nx\n").unwrap();
        assert!(
            read_dump_file(&p)
                .unwrap_err()
                .to_string()
                .contains("a.dump: line 2")
        );
    }
}
