//! Contact dumps: the contacts of a step as LAMMPS `dump local` text (OVITO reads it,
//! see below), a writer from the engine's [`ContactList`] and a reader of any column set.
//!
//! Written frame (the header is the one LAMMPS's `dump local` writes):
//! ```text
//! ITEM: TIMESTEP
//! 100
//! ITEM: NUMBER OF ENTRIES
//! 2
//! ITEM: BOX BOUNDS pp pp ff
//! 0.0 54.241
//! 0.0 54.241
//! 0.0 54.241
//! ITEM: ENTRIES id1 id2 wall bx by bz nx ny nz fnx fny fnz ftx fty ftz overlap sliding
//! 3 8 0 0.9 0.1 0.0 0.9938837346736189 0.11043152607484655 0.0 9.0 1.0 0.0 0.0 0.0 -0.1 0.05 0
//! 5 0 1 0.0 0.0 0.98 0.0 0.0 1.0 0.0 0.0 3.1 0.2 0.0 0.0 0.02 0
//! ```
//! One entry per contact, pairs first (each pair once), then wall contacts, in the
//! order of the [`ContactList`]. The columns ([`CONTACT_COLUMNS`]), lengths in d and
//! forces in the workspace's units (m d / t²):
//! - `id1 id2`: stable grain ids (`Grains::id`) of grains i and j; for a wall contact
//!   `id1` is the grain and `id2` is 0;
//! - `wall`: 0 for a pair, 1 for the bottom wall (z = lo), 2 for the top wall (z = hi);
//! - `bx by bz`: the branch vector, for a pair `r_ij = r_i − r_j` (minimum image), for a
//!   wall `r_iw = (z_i − z_w) ẑ` (grain centre minus its foot on the wall plane);
//! - `nx ny nz`: the unit normal, for a pair `n̂ = r_ij/|r_ij|` (from j to i, SPEC's
//!   sign; zeros if the centres coincide), for a wall the wall's normal into the box
//!   (`+ẑ` bottom, `−ẑ` top);
//! - `fnx fny fnz`: the normal force on grain `id1` (damping included; repulsive when
//!   along `n̂`);
//! - `ftx fty ftz`: the tangential force on grain `id1` (on `id2` the opposite);
//! - `overlap`: δ (or δ_w), in d, > 0 for a touching contact;
//! - `sliding`: 1 when the contact sits on its Coulomb limit, `|F_t| ≥ μ|F_n|` within
//!   the relative tolerance of [`SlidingRule`] (the contact list carries no flag), else 0.
//!
//! The columns' meaning and signs are LAMMPS's where LAMMPS has the quantity:
//! `compute pair/local fx fy fz` (normal force on `patom1`), `p1 p2 p3` of `pair
//! granular` (tangential force on `patom1`) and `p10 p11 p12` (`x_i − x_j`) are our
//! `fn*`, `ft*` and `b*` with `id1 = patom1`; `dem-io/tests/lammps_contacts.rs` checks
//! this on a state LAMMPS wrote (`bench/lammps/validation/contacts`).
//!
//! OVITO (3.17) reads the file with its "LAMMPS dump local" reader, `id1 id2` mapped to
//! the bond property `Particle Identifiers.1/.2`: alone, as a table of every entry
//! (walls included); as bonds of the grains (a particle file and a Load trajectory
//! modifier) only without the wall rows, whose `id2 = 0` names no particle and makes
//! OVITO refuse the frame (`bench/lammps/validation/contacts/ovito_check.py` shows both).
//!
//! Numbers are written as Rust's shortest round-trip text, so the reader gets every
//! bit back. The reader takes any column names (LAMMPS's `c_1[1] c_1[2] …` too, as
//! `compute pair/local` writes them) and gives columns by name; [`ContactFrame::entries`]
//! and [`ContactFrame::to_contact_list`] turn a frame with the columns above back into
//! contacts.

use crate::dump::{DumpError, clip, io_error, parse_float, parse_int, syntax};
use crate::state::{fmt_f64, safe_capacity};
use dem_core::{ContactList, Domain, Grains, PairContact, Vec3, WallContact, WallSide};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::Path;

/// Columns written by [`ContactDumpWriter`], in order (see the module docs).
pub const CONTACT_COLUMNS: &str =
    "id1 id2 wall bx by bz nx ny nz fnx fny fnz ftx fty ftz overlap sliding";

/// How the writer decides the `sliding` column: a contact slides when
/// `|F_t| > 0` and `|F_t| ≥ μ|F_n| (1 − tolerance)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingRule {
    /// Coulomb friction μ between grains.
    pub friction: f64,
    /// Coulomb friction μ between a grain and a wall.
    pub wall_friction: f64,
    /// Relative tolerance (the law's rescaling to `μ|F_n|` is exact only to round-off).
    pub tolerance: f64,
}

impl SlidingRule {
    /// The rule for friction `friction` (pairs) and `wall_friction` (walls), with a
    /// relative tolerance of 1e-9.
    pub fn new(friction: f64, wall_friction: f64) -> Self {
        Self {
            friction,
            wall_friction,
            tolerance: 1e-9,
        }
    }

    /// Whether forces `normal`, `tangential` sit on the Coulomb limit of friction `mu`.
    pub fn is_sliding(&self, mu: f64, normal: &Vec3, tangential: &Vec3) -> bool {
        let ft = tangential.norm();
        ft > 0.0 && ft >= mu * normal.norm() * (1.0 - self.tolerance)
    }
}

/// One row of a contact dump: a pair (`wall` is `None`) or a grain–wall contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactEntry {
    /// Id of grain i (the grain, for a wall contact).
    pub id1: u64,
    /// Id of grain j; 0 for a wall contact.
    pub id2: u64,
    /// The wall touched, `None` for a pair.
    pub wall: Option<WallSide>,
    /// Branch vector: `r_i − r_j` (minimum image) or `(z_i − z_w) ẑ`.
    pub branch: Vec3,
    /// Unit normal: `r_ij/|r_ij|`, or the wall's normal into the box.
    pub normal: Vec3,
    /// Normal force on grain `id1`.
    pub normal_force: Vec3,
    /// Tangential force on grain `id1`.
    pub tangential_force: Vec3,
    /// Overlap δ.
    pub overlap: f64,
    /// Whether the contact sits on its Coulomb limit.
    pub sliding: bool,
}

fn wall_code(wall: Option<WallSide>) -> u8 {
    match wall {
        None => 0,
        Some(WallSide::Bottom) => 1,
        Some(WallSide::Top) => 2,
    }
}

/// The pair normal `r/|r|`, zeros where the centres coincide (no direction exists).
fn unit_or_zero(r: &Vec3) -> Vec3 {
    let n = r.norm();
    if n > 0.0 { r / n } else { Vec3::zeros() }
}

impl ContactEntry {
    /// The row of a pair contact; `None` if an index is outside `grains`.
    pub fn from_pair(c: &PairContact, grains: &Grains, rule: &SlidingRule) -> Option<Self> {
        Some(Self {
            id1: *grains.id.get(c.i as usize)?,
            id2: *grains.id.get(c.j as usize)?,
            wall: None,
            branch: c.branch,
            normal: unit_or_zero(&c.branch),
            normal_force: c.normal_force,
            tangential_force: c.tangential_force,
            overlap: c.overlap,
            sliding: rule.is_sliding(rule.friction, &c.normal_force, &c.tangential_force),
        })
    }

    /// The row of a wall contact; `None` if the index is outside `grains`.
    pub fn from_wall(c: &WallContact, grains: &Grains, rule: &SlidingRule) -> Option<Self> {
        let normal = match c.side {
            WallSide::Bottom => Vec3::z(),
            WallSide::Top => -Vec3::z(),
        };
        Some(Self {
            id1: *grains.id.get(c.grain as usize)?,
            id2: 0,
            wall: Some(c.side),
            branch: c.branch,
            normal,
            normal_force: c.normal_force,
            tangential_force: c.tangential_force,
            overlap: c.overlap,
            sliding: rule.is_sliding(rule.wall_friction, &c.normal_force, &c.tangential_force),
        })
    }
}

/// The rows of every contact in `contacts` (pairs first, then walls), or an error
/// naming the first grain index outside `grains`.
pub fn contact_entries(
    contacts: &ContactList,
    grains: &Grains,
    rule: &SlidingRule,
) -> Result<Vec<ContactEntry>, DumpError> {
    let n = grains.len();
    let bad = |contact: usize, index: u32| DumpError::Contact {
        contact,
        message: format!("grain index {index} is outside the {n} grains"),
    };
    let mut rows = Vec::with_capacity(contacts.pairs.len() + contacts.walls.len());
    for (k, c) in contacts.pairs.iter().enumerate() {
        let row = ContactEntry::from_pair(c, grains, rule).ok_or_else(|| bad(k, c.i.max(c.j)))?;
        rows.push(row);
    }
    let np = contacts.pairs.len();
    for (k, c) in contacts.walls.iter().enumerate() {
        let row = ContactEntry::from_wall(c, grains, rule).ok_or_else(|| bad(np + k, c.grain))?;
        rows.push(row);
    }
    Ok(rows)
}

/// Writes contact frames in LAMMPS `dump local` form, flushing after each frame.
pub struct ContactDumpWriter<W: Write> {
    out: W,
    time: bool,
}

impl ContactDumpWriter<BufWriter<File>> {
    /// Creates (truncates) a contact dump file.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, DumpError> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|e| io_error(path, e))?;
        Ok(Self::new(BufWriter::new(file)))
    }

    /// Opens a contact dump file for appending frames (created if missing).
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

impl<W: Write> ContactDumpWriter<W> {
    /// A writer into `out` (columns [`CONTACT_COLUMNS`], no `ITEM: TIME`).
    pub fn new(out: W) -> Self {
        Self { out, time: false }
    }

    /// Write `ITEM: TIME` before each frame, as LAMMPS does with `dump_modify time yes`
    /// (off by default, as in LAMMPS).
    pub fn with_time(mut self, on: bool) -> Self {
        self.time = on;
        self
    }

    /// Writes the contacts of one step and flushes; `rule` decides the `sliding` column.
    /// Fails if a contact names a grain index outside `grains`.
    pub fn write_frame(
        &mut self,
        step: u64,
        time: f64,
        contacts: &ContactList,
        grains: &Grains,
        domain: &Domain,
        rule: &SlidingRule,
    ) -> Result<(), DumpError> {
        let rows = contact_entries(contacts, grains, rule)?;
        self.write_entries(step, time, &rows, domain)
    }

    /// Writes prepared rows as one frame and flushes.
    pub fn write_entries(
        &mut self,
        step: u64,
        time: f64,
        rows: &[ContactEntry],
        domain: &Domain,
    ) -> Result<(), DumpError> {
        let mut s = String::with_capacity(256 + rows.len() * 340);
        if self.time {
            let _ = writeln!(s, "ITEM: TIME\n{}", fmt_f64(time));
        }
        let _ = writeln!(s, "ITEM: TIMESTEP\n{step}");
        let _ = writeln!(s, "ITEM: NUMBER OF ENTRIES\n{}", rows.len());
        let flag = |k: usize| if domain.periodic[k] { "pp" } else { "ff" };
        let _ = writeln!(s, "ITEM: BOX BOUNDS {} {} {}", flag(0), flag(1), flag(2));
        for k in 0..3 {
            let _ = writeln!(s, "{} {}", fmt_f64(domain.lo[k]), fmt_f64(domain.hi[k]));
        }
        let _ = writeln!(s, "ITEM: ENTRIES {CONTACT_COLUMNS}");
        for r in rows {
            let _ = write!(s, "{} {} {}", r.id1, r.id2, wall_code(r.wall));
            for v in [r.branch, r.normal, r.normal_force, r.tangential_force] {
                let _ = write!(s, " {} {} {}", fmt_f64(v.x), fmt_f64(v.y), fmt_f64(v.z));
            }
            let _ = writeln!(s, " {} {}", fmt_f64(r.overlap), u8::from(r.sliding));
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

/// One frame of a contact (`dump local`) file, columns of any names.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactFrame {
    /// `ITEM: TIMESTEP`.
    pub step: u64,
    /// `ITEM: TIME`, when the file has it.
    pub time: Option<f64>,
    /// Lower box corner.
    pub lo: Vec3,
    /// Upper box corner.
    pub hi: Vec3,
    /// Boundary flags per axis as written (`pp`, `ff`, …).
    pub boundary: [String; 3],
    /// The column names of `ITEM: ENTRIES`.
    pub columns: Vec<String>,
    /// Every value as a number, row by row: entry `k`, column `c` at
    /// `values[k * columns.len() + c]`.
    pub values: Vec<f64>,
    /// The `id1 id2` columns read as exact integers, one pair per entry (empty when the
    /// header lacks either).
    pub ids: Vec<[u64; 2]>,
    /// Line number of the `ITEM: ENTRIES` header (entry `k` is on the line `k + 1`
    /// below), for messages.
    pub header_line: usize,
}

impl ContactFrame {
    /// Number of entries.
    pub fn len(&self) -> usize {
        self.values
            .len()
            .checked_div(self.columns.len())
            .unwrap_or(0)
    }

    /// Whether the frame holds no entry.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Index of the column named `name`.
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The values of the column named `name`, one per entry.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let c = self.column_index(name)?;
        let w = self.columns.len();
        Some(self.values.chunks_exact(w).map(|row| row[c]).collect())
    }

    /// The values of entry `k`, in column order.
    pub fn entry(&self, k: usize) -> Option<&[f64]> {
        let w = self.columns.len();
        self.values.get(k * w..(k + 1) * w)
    }

    /// The rows as contacts; needs every column of [`CONTACT_COLUMNS`] (any order).
    /// Errors name the line and column of a value that is not allowed.
    pub fn entries(&self) -> Result<Vec<ContactEntry>, DumpError> {
        let names: Vec<&str> = CONTACT_COLUMNS.split(' ').collect();
        let mut at = Vec::with_capacity(names.len());
        for name in &names {
            at.push(self.column_index(name).ok_or_else(|| {
                syntax(
                    self.header_line,
                    format!(
                        "ITEM: ENTRIES has no `{name}` column (contacts need {CONTACT_COLUMNS})"
                    ),
                )
            })?);
        }
        let w = self.columns.len();
        let mut out = Vec::with_capacity(self.len());
        for (k, row) in self.values.chunks_exact(w).enumerate() {
            let line = self.header_line + 1 + k;
            let v = |c: usize| row[at[c]];
            let v3 = |c: usize| Vec3::new(v(c), v(c + 1), v(c + 2));
            let [id1, id2] = self.ids.get(k).copied().unwrap_or_default();
            let wall = match v(2) {
                0.0 => None,
                1.0 => Some(WallSide::Bottom),
                2.0 => Some(WallSide::Top),
                x => {
                    return Err(syntax(
                        line,
                        format!("wall: `{x}` is not 0 (pair), 1 (bottom) or 2 (top)"),
                    ));
                }
            };
            if wall.is_some() && id2 != 0 {
                return Err(syntax(
                    line,
                    format!("id2: a wall contact has id2 = 0, found {id2}"),
                ));
            }
            let sliding = match v(16) {
                0.0 => false,
                1.0 => true,
                x => return Err(syntax(line, format!("sliding: `{x}` is not 0 or 1"))),
            };
            out.push(ContactEntry {
                id1,
                id2,
                wall,
                branch: v3(3),
                normal: v3(6),
                normal_force: v3(9),
                tangential_force: v3(12),
                overlap: v(15),
                sliding,
            });
        }
        Ok(out)
    }

    /// The rows as the engine's contact list, grain indices found from the ids in
    /// `grains` (the normal and the sliding flag are dropped: the list derives them).
    /// Errors name the line of an id that `grains` does not hold.
    pub fn to_contact_list(&self, grains: &Grains) -> Result<ContactList, DumpError> {
        let index: HashMap<u64, u32> = grains
            .id
            .iter()
            .enumerate()
            .filter_map(|(i, id)| u32::try_from(i).ok().map(|i| (*id, i)))
            .collect();
        let mut list = ContactList::default();
        for (k, e) in self.entries()?.into_iter().enumerate() {
            let line = self.header_line + 1 + k;
            let find = |name: &str, id: u64| {
                index
                    .get(&id)
                    .copied()
                    .ok_or_else(|| syntax(line, format!("{name}: no grain has the id {id}")))
            };
            let i = find("id1", e.id1)?;
            match e.wall {
                None => list.pairs.push(PairContact {
                    i,
                    j: find("id2", e.id2)?,
                    branch: e.branch,
                    overlap: e.overlap,
                    normal_force: e.normal_force,
                    tangential_force: e.tangential_force,
                }),
                Some(side) => list.walls.push(WallContact {
                    grain: i,
                    side,
                    branch: e.branch,
                    overlap: e.overlap,
                    normal_force: e.normal_force,
                    tangential_force: e.tangential_force,
                }),
            }
        }
        Ok(list)
    }
}

/// Reads contact frames one at a time from any buffered reader.
pub struct ContactDumpReader<R: BufRead> {
    input: R,
    line: usize,
    done: bool,
}

impl ContactDumpReader<BufReader<File>> {
    /// Opens a contact dump file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, DumpError> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|e| io_error(path, e))?;
        Ok(Self::new(BufReader::new(file)))
    }
}

/// Reads every frame of a contact dump file; errors name the file and line.
pub fn read_contact_dump(path: impl AsRef<Path>) -> Result<Vec<ContactFrame>, DumpError> {
    let path = path.as_ref();
    let wrap = |e: DumpError| match e {
        e @ DumpError::Io { .. } => e,
        e => DumpError::InFile {
            path: path.display().to_string(),
            error: Box::new(e),
        },
    };
    ContactDumpReader::open(path)?
        .collect::<Result<Vec<_>, _>>()
        .map_err(wrap)
}

/// Parses every frame of a contact dump held in a string.
pub fn parse_contact_dump(text: &str) -> Result<Vec<ContactFrame>, DumpError> {
    ContactDumpReader::new(text.as_bytes()).collect()
}

impl<R: BufRead> ContactDumpReader<R> {
    /// A reader of `input`.
    pub fn new(input: R) -> Self {
        Self {
            input,
            line: 0,
            done: false,
        }
    }

    /// The number of the last line read.
    pub fn line(&self) -> usize {
        self.line
    }

    fn next_line(&mut self) -> Result<Option<String>, DumpError> {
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
    pub fn next_frame(&mut self) -> Result<Option<ContactFrame>, DumpError> {
        // blank lines between frames are allowed, as in the per-atom reader
        let mut item = loop {
            match self.next_line()? {
                None => return Ok(None),
                Some(l) if l.trim().is_empty() => continue,
                Some(l) => break l,
            }
        };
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
            } else if name == "NUMBER OF ENTRIES" {
                let v = self.expect_line("the number of entries")?;
                count = Some(parse_int(self.line, v.trim(), "number of entries")?);
            } else if let Some(flags) = name.strip_prefix("BOX BOUNDS") {
                bounds = Some(self.read_bounds(line, flags)?);
            } else if let Some(columns) = name.strip_prefix("ENTRIES") {
                let columns: Vec<String> = columns.split_whitespace().map(String::from).collect();
                if columns.is_empty() {
                    return Err(syntax(line, "ITEM: ENTRIES names no column"));
                }
                let Some(step) = step else {
                    return Err(syntax(line, "ITEM: ENTRIES before ITEM: TIMESTEP"));
                };
                let Some(n) = count else {
                    return Err(syntax(line, "ITEM: ENTRIES before ITEM: NUMBER OF ENTRIES"));
                };
                let Some((boundary, lo, hi)) = bounds else {
                    return Err(syntax(line, "ITEM: ENTRIES before ITEM: BOX BOUNDS"));
                };
                let (values, ids) = self.read_entries(n, &columns)?;
                return Ok(Some(ContactFrame {
                    step,
                    time,
                    lo,
                    hi,
                    boundary,
                    columns,
                    values,
                    ids,
                    header_line: line,
                }));
            } else {
                return Err(syntax(
                    line,
                    format!(
                        "unknown item `ITEM: {}` (a contact dump has TIMESTEP, TIME, UNITS, \
                         NUMBER OF ENTRIES, BOX BOUNDS, ENTRIES)",
                        clip(name)
                    ),
                ));
            }
            item = self.expect_line("the next ITEM")?;
        }
    }

    fn read_bounds(
        &mut self,
        line: usize,
        flags: &str,
    ) -> Result<([String; 3], Vec3, Vec3), DumpError> {
        crate::dump::read_box_bounds(line, flags, |what| {
            let v = self.expect_line(what)?;
            Ok((self.line, v))
        })
    }

    fn read_entries(
        &mut self,
        n: u64,
        columns: &[String],
    ) -> Result<(Vec<f64>, Vec<[u64; 2]>), DumpError> {
        let w = columns.len();
        let id_columns = match (
            columns.iter().position(|c| c == "id1"),
            columns.iter().position(|c| c == "id2"),
        ) {
            (Some(a), Some(b)) => Some((a, b)),
            _ => None,
        };
        let cap = safe_capacity(n);
        let mut values = Vec::with_capacity(cap.saturating_mul(w).min(1 << 20));
        let mut ids = Vec::with_capacity(if id_columns.is_some() { cap } else { 0 });
        for _ in 0..n {
            let l = self.expect_line("an entry line")?;
            let line = self.line;
            let t: Vec<&str> = l.split_whitespace().collect();
            if t.len() != w {
                return Err(syntax(
                    line,
                    format!("{} values for the {w} columns of ITEM: ENTRIES", t.len()),
                ));
            }
            for (token, name) in t.iter().zip(columns) {
                values.push(parse_float(line, token, name)?);
            }
            if let Some((a, b)) = id_columns {
                let id1: u64 = parse_int(line, t[a], "id1")?;
                let id2: u64 = parse_int(line, t[b], "id2")?;
                ids.push([id1, id2]);
            }
        }
        Ok((values, ids))
    }
}

impl<R: BufRead> Iterator for ContactDumpReader<R> {
    type Item = Result<ContactFrame, DumpError>;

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
