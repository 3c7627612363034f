//! LAMMPS data files for `atom_style sphere`: import and export, so that a state
//! prepared here opens in LAMMPS (`read_data`) and a state prepared by LAMMPS runs here.
//!
//! Layout written (and read, with LAMMPS's freedoms: comments, blank lines, optional
//! image flags, optional Velocities, any atom order):
//! ```text
//! LAMMPS data file (atom_style sphere) written by dem-io, step 0
//!
//! 2 atoms
//! 7 atom types
//!
//! 0.0 54.241 xlo xhi
//! 0.0 54.241 ylo yhi
//! 0.0 54.241 zlo zhi
//!
//! Atoms # sphere
//!
//! id type diameter density x y z ix iy iz
//!
//! Velocities
//!
//! id vx vy vz wx wy wz
//! ```
//! Masses are per grain here and per type in SPEC; the file carries a density,
//! `ρ = m / V` with LAMMPS's own volume `V = (4π/3)·r·r·r` evaluated in its order, and
//! the reader recovers `m = ρ·V` exactly as LAMMPS does. The writer picks, among the
//! few `f64` next to `m/V`, a `ρ` with `ρ·V == m` bitwise; for the few masses no
//! density reaches, it appends `# mass M` to the atom line (LAMMPS ignores comments;
//! it then gets the mass within one ulp). So a state written here is read back with
//! bitwise the same masses, and a file written here is reproduced byte for byte by
//! read → state → write. For a foreign file, positions, velocities, spins, ids, types
//! and diameters round-trip exactly and the masses are LAMMPS's; the density may
//! change in its last digit where two densities give the same mass.

use crate::state::{Boundary, State, fmt_f64, safe_capacity};
use dem_core::{Domain, Grain, Grains, Vec3};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;
use thiserror::Error;

/// What can be wrong with a LAMMPS data file.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DataError {
    /// A line could not be read.
    #[error("line {line}: {message}")]
    Syntax {
        /// 1-based line number.
        line: usize,
        /// What was wrong and what is allowed.
        message: String,
    },
    /// A required header entry is missing.
    #[error("the header has no `{0}` line")]
    MissingHeader(&'static str),
    /// A section holds a different number of lines than the header says.
    #[error("section {section}: {found} lines, but the header says {expected} atoms")]
    Count {
        /// The section.
        section: &'static str,
        /// Atoms in the header.
        expected: u64,
        /// Lines found.
        found: u64,
    },
    /// The state cannot be written as a LAMMPS data file.
    #[error("cannot write a LAMMPS data file: {0}")]
    Export(String),
    /// Reading or writing the file failed.
    #[error("{path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// The system's message.
        message: String,
    },
    /// An error in a named file.
    #[error("{path}: {error}")]
    InFile {
        /// The path.
        path: String,
        /// The error. (Not named `source`: thiserror would then report it as the
        /// cause as well, and `anyhow`'s `{:#}` would print the message twice.)
        error: Box<DataError>,
    },
}

/// One atom of a data file, as written there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DataAtom {
    /// Atom id (LAMMPS tag, ≥ 1).
    pub id: u64,
    /// Atom type (1..=atom types).
    pub atom_type: u32,
    /// Diameter.
    pub diameter: f64,
    /// Density (mass / volume).
    pub density: f64,
    /// Position.
    pub position: Vec3,
    /// Image flags (periodic images crossed).
    pub image: [i32; 3],
    /// Velocity (zero when the file has no Velocities section).
    pub velocity: Vec3,
    /// Angular velocity.
    pub spin: Vec3,
    /// The exact mass where `density · V` cannot reproduce it (some masses cannot be:
    /// `f64` products skip some values); written as a trailing comment `# mass M`,
    /// which LAMMPS ignores, and used by [`LammpsData::to_grains`] when it agrees with
    /// `density · V` to 1e-12.
    pub mass: Option<f64>,
}

/// The content of a LAMMPS data file for `atom_style sphere`.
#[derive(Debug, Clone, PartialEq)]
pub struct LammpsData {
    /// First line of the file.
    pub title: String,
    /// Number of atom types.
    pub atom_types: u32,
    /// Lower box corner (`xlo ylo zlo`).
    pub lo: Vec3,
    /// Upper box corner (`xhi yhi zhi`).
    pub hi: Vec3,
    /// The atoms, in file order.
    pub atoms: Vec<DataAtom>,
}

/// LAMMPS's sphere volume, `4.0*MY_PI/3.0 * r*r*r` in its evaluation order
/// (`atom_vec_sphere.cpp`), so masses agree with LAMMPS bitwise.
pub fn lammps_sphere_volume(radius: f64) -> f64 {
    4.0 * PI / 3.0 * radius * radius * radius
}

/// Density for mass `m` and radius `r`, chosen so that `ρ · V(r) == m` where possible.
pub fn density_for_mass(mass: f64, radius: f64) -> f64 {
    let volume = lammps_sphere_volume(radius);
    let rho = mass / volume;
    if !(rho.is_finite() && rho > 0.0) || rho * volume == mass {
        return rho;
    }
    let bits = rho.to_bits();
    for k in 1..=4u64 {
        for candidate in [bits.checked_add(k), bits.checked_sub(k)]
            .into_iter()
            .flatten()
        {
            let c = f64::from_bits(candidate);
            if c * volume == mass {
                return c;
            }
        }
    }
    rho
}

fn syntax(line: usize, message: impl Into<String>) -> DataError {
    DataError::Syntax {
        line,
        message: message.into(),
    }
}

fn field<T: std::str::FromStr>(line: usize, token: &str, what: &str) -> Result<T, DataError> {
    token
        .parse::<T>()
        .map_err(|_| syntax(line, format!("{what}: cannot read `{token}`")))
}

fn float(line: usize, token: &str, what: &str) -> Result<f64, DataError> {
    let x: f64 = field(line, token, what)?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(syntax(line, format!("{what} = {token} must be finite")))
    }
}

/// Section names LAMMPS knows, to recognize where the header ends.
const SECTIONS: &[&str] = &[
    "Atoms",
    "Velocities",
    "Masses",
    "Ellipsoids",
    "Lines",
    "Triangles",
    "Bodies",
    "Bonds",
    "Angles",
    "Dihedrals",
    "Impropers",
    "Pair Coeffs",
    "PairIJ Coeffs",
    "Bond Coeffs",
    "Angle Coeffs",
    "Dihedral Coeffs",
    "Improper Coeffs",
];

fn strip_comment(line: &str) -> &str {
    match line.find('#') {
        Some(i) => &line[..i],
        None => line,
    }
    .trim()
}

impl LammpsData {
    /// Parses the text of a data file. Values must be finite, ids unique and ≥ 1,
    /// types in `1..=atom types`, diameters and densities > 0, each refused by line.
    /// The box's boundary is not in the file, so atoms outside it are not refused here:
    /// [`Self::parse_in`] does that.
    pub fn parse(text: &str) -> Result<Self, DataError> {
        Self::parse_with_lines(text).map(|(data, _)| data)
    }

    /// [`Self::parse`], and refuses an atom whose centre lies outside `[lo, hi]` on an
    /// axis that `boundary` makes non-periodic, naming its line (LAMMPS's `read_data`
    /// loses such an atom; here it would sit beyond a wall). On periodic axes a centre
    /// outside the box is allowed: it is wrapped.
    pub fn parse_in(text: &str, boundary: Boundary) -> Result<Self, DataError> {
        let (data, lines) = Self::parse_with_lines(text)?;
        for (a, &line) in data.atoms.iter().zip(&lines) {
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                let (lo, hi, p) = (data.lo[k], data.hi[k], a.position[k]);
                let inside = lo <= p && p <= hi;
                if !boundary.periodic[k] && !inside {
                    return Err(syntax(
                        line,
                        format!(
                            "atom id {}: {axis} = {p} is outside the box {axis}lo {axis}hi = [{lo}, {hi}], and {axis} is not periodic",
                            a.id
                        ),
                    ));
                }
            }
        }
        Ok(data)
    }

    /// Parses, returning the line of each atom as well.
    fn parse_with_lines(text: &str) -> Result<(Self, Vec<usize>), DataError> {
        let lines: Vec<&str> = text.lines().collect();
        let title = lines
            .first()
            .map(|s| s.trim().to_string())
            .unwrap_or_default();
        let mut atoms_count: Option<u64> = None;
        let mut atom_types: Option<u32> = None;
        let mut bounds: [Option<(f64, f64)>; 3] = [None; 3];
        let mut k = 1;
        // header
        while k < lines.len() {
            let raw = lines[k];
            let line = strip_comment(raw);
            let n = k + 1;
            if line.is_empty() {
                k += 1;
                continue;
            }
            if SECTIONS.contains(&line) {
                break;
            }
            let tokens: Vec<&str> = line.split_whitespace().collect();
            match tokens.as_slice() {
                [count, "atoms"] => atoms_count = Some(field(n, count, "atom count")?),
                [count, "atom", "types"] => atom_types = Some(field(n, count, "atom types")?),
                [lo, hi, lo_name, hi_name]
                    if lo_name.len() == 3 && lo_name.ends_with("lo") && hi_name.ends_with("hi") =>
                {
                    let axis = match *lo_name {
                        "xlo" => 0,
                        "ylo" => 1,
                        "zlo" => 2,
                        _ => return Err(syntax(n, format!("unknown bound `{lo_name}`"))),
                    };
                    let (lo, hi) = (float(n, lo, lo_name)?, float(n, hi, hi_name)?);
                    if hi <= lo {
                        return Err(syntax(
                            n,
                            format!("{hi_name} = {hi} must exceed {lo_name} = {lo}"),
                        ));
                    }
                    bounds[axis] = Some((lo, hi));
                }
                [xy, xz, yz, "xy", "xz", "yz"] => {
                    for (t, name) in [(xy, "xy"), (xz, "xz"), (yz, "yz")] {
                        if float(n, t, name)? != 0.0 {
                            return Err(syntax(
                                n,
                                "triclinic boxes are not supported (tilts must be 0)",
                            ));
                        }
                    }
                }
                [count, ..] if count.parse::<u64>().is_ok() => {
                    // bonds, angles, ellipsoids, extra ... : fine when zero
                    if field::<u64>(n, count, "count")? != 0 {
                        return Err(syntax(
                            n,
                            format!("`{line}`: only atoms are supported (atom_style sphere)"),
                        ));
                    }
                }
                _ => return Err(syntax(n, format!("unknown header line `{line}`"))),
            }
            k += 1;
        }
        let n_atoms = atoms_count.ok_or(DataError::MissingHeader("N atoms"))?;
        let atom_types = atom_types.ok_or(DataError::MissingHeader("N atom types"))?;
        let [Some(x), Some(y), Some(z)] = bounds else {
            return Err(DataError::MissingHeader(match bounds {
                [None, _, _] => "xlo xhi",
                [_, None, _] => "ylo yhi",
                _ => "zlo zhi",
            }));
        };
        let mut atoms: Vec<DataAtom> = Vec::with_capacity(safe_capacity(n_atoms));
        let mut velocities: Vec<(usize, u64, Vec3, Vec3)> = Vec::new();
        let mut atom_lines: Vec<usize> = Vec::new();
        let mut seen_atoms = false;
        let mut seen_velocities = false;
        // sections
        while k < lines.len() {
            let line = strip_comment(lines[k]);
            let header_line = k + 1;
            k += 1;
            if line.is_empty() {
                continue;
            }
            let section = line;
            let style = lines[k - 1].split_once('#').map(|(_, c)| c.trim());
            // body: lines up to the next section name
            let start = k;
            while k < lines.len() && !SECTIONS.contains(&strip_comment(lines[k])) {
                k += 1;
            }
            let body = (start..k).filter_map(|i| {
                let l = strip_comment(lines[i]);
                (!l.is_empty()).then_some((i + 1, l))
            });
            match section {
                "Atoms" => {
                    if seen_atoms {
                        return Err(syntax(header_line, "a second Atoms section"));
                    }
                    seen_atoms = true;
                    if let Some(style) = style
                        && !style.is_empty()
                        && style != "sphere"
                    {
                        return Err(syntax(
                            header_line,
                            format!("Atoms # {style}: only atom_style sphere is supported"),
                        ));
                    }
                    for (n, l) in body {
                        let mut atom = parse_atom(n, l, atom_types)?;
                        atom.mass = mass_comment(lines.get(n - 1).copied().unwrap_or(""));
                        atoms.push(atom);
                        atom_lines.push(n);
                    }
                    if atoms.len() as u64 != n_atoms {
                        return Err(DataError::Count {
                            section: "Atoms",
                            expected: n_atoms,
                            found: atoms.len() as u64,
                        });
                    }
                }
                "Velocities" => {
                    if seen_velocities {
                        return Err(syntax(header_line, "a second Velocities section"));
                    }
                    seen_velocities = true;
                    for (n, l) in body {
                        let t: Vec<&str> = l.split_whitespace().collect();
                        if t.len() != 7 {
                            return Err(syntax(
                                n,
                                format!(
                                    "a Velocities line has 7 fields `id vx vy vz wx wy wz`, found {}",
                                    t.len()
                                ),
                            ));
                        }
                        let id: u64 = field(n, t[0], "id")?;
                        let v = Vec3::new(
                            float(n, t[1], "vx")?,
                            float(n, t[2], "vy")?,
                            float(n, t[3], "vz")?,
                        );
                        let w = Vec3::new(
                            float(n, t[4], "wx")?,
                            float(n, t[5], "wy")?,
                            float(n, t[6], "wz")?,
                        );
                        velocities.push((n, id, v, w));
                    }
                    if velocities.len() as u64 != n_atoms {
                        return Err(DataError::Count {
                            section: "Velocities",
                            expected: n_atoms,
                            found: velocities.len() as u64,
                        });
                    }
                }
                "Masses" => {} // per-type masses are not used by atom_style sphere
                other => {
                    return Err(syntax(
                        header_line,
                        if SECTIONS.contains(&other) {
                            format!(
                                "section `{other}` is not supported (atom_style sphere: Atoms, Velocities)"
                            )
                        } else {
                            format!("unknown section `{other}`")
                        },
                    ));
                }
            }
        }
        if !seen_atoms && n_atoms > 0 {
            return Err(DataError::Count {
                section: "Atoms",
                expected: n_atoms,
                found: 0,
            });
        }
        let mut index: HashMap<u64, usize> = HashMap::with_capacity(atoms.len());
        for (i, a) in atoms.iter().enumerate() {
            if index.insert(a.id, i).is_some() {
                return Err(syntax(
                    atom_lines.get(i).copied().unwrap_or(0),
                    format!(
                        "atom id {} appears twice in Atoms; ids must be unique",
                        a.id
                    ),
                ));
            }
        }
        let mut has_velocity = vec![false; atoms.len()];
        for (n, id, v, w) in velocities {
            let Some(&i) = index.get(&id) else {
                return Err(syntax(
                    n,
                    format!("Velocities: atom id {id} is not in Atoms"),
                ));
            };
            if std::mem::replace(&mut has_velocity[i], true) {
                return Err(syntax(n, format!("Velocities: atom id {id} appears twice")));
            }
            atoms[i].velocity = v;
            atoms[i].spin = w;
        }
        Ok((
            Self {
                title,
                atom_types,
                lo: Vec3::new(x.0, y.0, z.0),
                hi: Vec3::new(x.1, y.1, z.1),
                atoms,
            },
            atom_lines,
        ))
    }

    /// The file's text. Floats are written in their shortest round-trip form.
    pub fn to_text(&self) -> String {
        let mut s = String::with_capacity(128 + self.atoms.len() * 200);
        let title = self.title.lines().next().unwrap_or("");
        let _ = writeln!(s, "{title}\n");
        let _ = writeln!(s, "{} atoms", self.atoms.len());
        let _ = writeln!(s, "{} atom types\n", self.atom_types);
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            let _ = writeln!(
                s,
                "{} {} {name}lo {name}hi",
                fmt_f64(self.lo[k]),
                fmt_f64(self.hi[k])
            );
        }
        let _ = writeln!(s, "\nAtoms # sphere\n");
        for a in &self.atoms {
            let _ = write!(
                s,
                "{} {} {} {} {} {} {} {} {} {}",
                a.id,
                a.atom_type,
                fmt_f64(a.diameter),
                fmt_f64(a.density),
                fmt_f64(a.position.x),
                fmt_f64(a.position.y),
                fmt_f64(a.position.z),
                a.image[0],
                a.image[1],
                a.image[2]
            );
            match a.mass {
                Some(m) => {
                    let _ = writeln!(s, " # mass {}", fmt_f64(m));
                }
                None => s.push('\n'),
            }
        }
        let _ = writeln!(s, "\nVelocities\n");
        for a in &self.atoms {
            let _ = writeln!(
                s,
                "{} {} {} {} {} {} {}",
                a.id,
                fmt_f64(a.velocity.x),
                fmt_f64(a.velocity.y),
                fmt_f64(a.velocity.z),
                fmt_f64(a.spin.x),
                fmt_f64(a.spin.y),
                fmt_f64(a.spin.z)
            );
        }
        s
    }

    /// A data file of the grains and box (image flags 0). `atom_types` defaults to the
    /// largest type present. Fails for ids of 0 or types of 0 (LAMMPS needs ≥ 1).
    pub fn from_grains(
        grains: &Grains,
        domain: &Domain,
        atom_types: Option<u32>,
        title: &str,
    ) -> Result<Self, DataError> {
        let max_type = grains.grain_type.iter().copied().max().unwrap_or(1);
        let atom_types = atom_types.unwrap_or(max_type).max(1);
        if max_type > atom_types {
            return Err(DataError::Export(format!(
                "grain type {max_type} exceeds the {atom_types} atom types"
            )));
        }
        let n = grains.len();
        let consistent = [
            grains.grain_type.len(),
            grains.radius.len(),
            grains.mass.len(),
            grains.position.len(),
            grains.velocity.len(),
            grains.spin.len(),
        ]
        .iter()
        .all(|&l| l == n);
        if !consistent {
            return Err(DataError::Export(
                "grain arrays have different lengths".into(),
            ));
        }
        let mut atoms = Vec::with_capacity(n);
        for i in 0..n {
            let g = grains.get(i);
            if g.id == 0 || g.grain_type == 0 {
                return Err(DataError::Export(format!(
                    "grain {i} has id {} and type {}; LAMMPS needs ids and types >= 1",
                    g.id, g.grain_type
                )));
            }
            let density = density_for_mass(g.mass, g.radius);
            atoms.push(DataAtom {
                mass: (density * lammps_sphere_volume(g.radius) != g.mass).then_some(g.mass),
                id: g.id,
                atom_type: g.grain_type,
                diameter: 2.0 * g.radius,
                density,
                position: g.position,
                image: [0; 3],
                velocity: g.velocity,
                spin: g.spin,
            });
        }
        Ok(Self {
            title: title.to_string(),
            atom_types,
            lo: domain.lo,
            hi: domain.hi,
            atoms,
        })
    }

    /// A data file of a state; the title records the step.
    pub fn from_state(state: &State) -> Result<Self, DataError> {
        Self::from_grains(
            &state.grains,
            &state.domain,
            None,
            &format!(
                "LAMMPS data file (atom_style sphere) written by dem-io, step {}",
                state.step
            ),
        )
    }

    /// The grains (`R = d/2`, `m = ρ V` as LAMMPS computes it; forces zero). Image
    /// flags are dropped: positions are kept as written (the engine wraps them).
    pub fn to_grains(&self) -> Grains {
        let mut grains = Grains::with_capacity(self.atoms.len());
        for a in &self.atoms {
            let radius = 0.5 * a.diameter;
            let lammps_mass = a.density * lammps_sphere_volume(radius);
            let mass = match a.mass {
                Some(m) if (m - lammps_mass).abs() <= 1e-12 * lammps_mass => m,
                _ => lammps_mass,
            };
            grains.push(Grain {
                id: a.id,
                grain_type: a.atom_type,
                radius,
                mass,
                position: a.position,
                velocity: a.velocity,
                spin: a.spin,
            });
        }
        grains
    }

    /// The box with the given boundary conditions (a data file stores none; LAMMPS
    /// takes them from the input script).
    pub fn to_domain(&self, boundary: Boundary) -> Domain {
        boundary.domain(self.lo, self.hi)
    }

    /// The state (step 0, time 0).
    pub fn to_state(&self, boundary: Boundary) -> State {
        State {
            grains: self.to_grains(),
            domain: self.to_domain(boundary),
            step: 0,
            time: 0.0,
        }
    }

    /// Reads and parses a file.
    pub fn read_file(path: impl AsRef<Path>) -> Result<Self, DataError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| DataError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::parse(&text).map_err(|e| DataError::InFile {
            path: path.display().to_string(),
            error: Box::new(e),
        })
    }

    /// Reads and parses a file with its boundary ([`Self::parse_in`]: atoms outside a
    /// non-periodic axis are refused by line); errors name the file.
    pub fn read_file_in(path: impl AsRef<Path>, boundary: Boundary) -> Result<Self, DataError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| DataError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::parse_in(&text, boundary).map_err(|e| DataError::InFile {
            path: path.display().to_string(),
            error: Box::new(e),
        })
    }

    /// Writes the file.
    pub fn write_file(&self, path: impl AsRef<Path>) -> Result<(), DataError> {
        let path = path.as_ref();
        std::fs::write(path, self.to_text()).map_err(|e| DataError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

fn parse_atom(n: usize, line: &str, atom_types: u32) -> Result<DataAtom, DataError> {
    let t: Vec<&str> = line.split_whitespace().collect();
    if t.len() != 7 && t.len() != 10 {
        return Err(syntax(
            n,
            format!(
                "an Atoms line (atom_style sphere) has 7 or 10 fields `id type diameter density x y z [ix iy iz]`, found {}",
                t.len()
            ),
        ));
    }
    let id: u64 = field(n, t[0], "id")?;
    if id == 0 {
        return Err(syntax(n, "atom id 0: ids must be >= 1"));
    }
    let atom_type: u32 = field(n, t[1], "type")?;
    if atom_type == 0 || atom_type > atom_types {
        return Err(syntax(
            n,
            format!("atom type {atom_type} is not in 1..={atom_types}"),
        ));
    }
    let diameter = float(n, t[2], "diameter")?;
    let density = float(n, t[3], "density")?;
    if diameter <= 0.0 {
        return Err(syntax(
            n,
            format!("diameter {diameter} must be > 0 (point particles are not supported)"),
        ));
    }
    if density <= 0.0 {
        return Err(syntax(n, format!("density {density} must be > 0")));
    }
    let position = Vec3::new(
        float(n, t[4], "x")?,
        float(n, t[5], "y")?,
        float(n, t[6], "z")?,
    );
    let mut image = [0i32; 3];
    if t.len() == 10 {
        for (k, name) in ["ix", "iy", "iz"].iter().enumerate() {
            image[k] = field(n, t[7 + k], name)?;
        }
    }
    Ok(DataAtom {
        id,
        atom_type,
        diameter,
        density,
        position,
        image,
        velocity: Vec3::zeros(),
        spin: Vec3::zeros(),
        mass: None,
    })
}

/// The mass of a trailing `# mass M` comment, if any.
fn mass_comment(raw: &str) -> Option<f64> {
    let (_, comment) = raw.split_once('#')?;
    let mut t = comment.split_whitespace();
    match (t.next(), t.next(), t.next()) {
        (Some("mass"), Some(m), None) => {
            m.parse::<f64>().ok().filter(|m| m.is_finite() && *m > 0.0)
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_state() -> State {
        let mut grains = Grains::new();
        let powder = dem_core::Powder::paper();
        for (k, t) in powder.types.iter().enumerate() {
            let mut g = Grain::at_rest(
                k as u64 + 1,
                t.id,
                t.radius(),
                t.mass,
                Vec3::new(1.0 + k as f64 * 3.1, 0.1 * k as f64 + 1.0 / 3.0, 25.0),
            );
            g.velocity = Vec3::new(0.1 * k as f64, -1e-7, 2.0 / 3.0);
            g.spin = Vec3::new(1e-20, 3.5, -(k as f64));
            grains.push(g);
        }
        State {
            grains,
            domain: Boundary::shear_cell().domain(Vec3::zeros(), Vec3::new(54.241, 54.241, 54.241)),
            step: 12,
            time: 1.2e-4,
        }
    }

    #[test]
    fn state_data_state_is_exact() {
        let state = sample_state();
        let data = LammpsData::from_state(&state).unwrap();
        let text = data.to_text();
        let back = LammpsData::parse(&text).unwrap();
        assert_eq!(back, data);
        let grains = back.to_grains();
        assert_eq!(
            grains, state.grains,
            "masses and everything else bitwise equal"
        );
        assert_eq!(back.to_domain(Boundary::shear_cell()), state.domain);
        // data -> state -> data is byte-identical
        let again = LammpsData::from_grains(&grains, &state.domain, None, &back.title).unwrap();
        assert_eq!(again.to_text(), text);
    }

    #[test]
    fn foreign_file_round_trips() {
        let text = "LAMMPS data file via write_data\n\n  3 atoms\n  7 atom types\n 0 bonds\n\n\
            0 20 xlo xhi\n0 20 ylo yhi\n0.0 20.0 zlo zhi\n0.0 0.0 0.0 xy xz yz\n\n\
            Masses\n\n1 1.0\n\n\
            Atoms # sphere\n\n\
            3 4 2.212 0.7262981 10 10 10 0 0 0\n\
            1 1 1 1.9098593171027443 1.5 2.5 3.5  # a comment\n\
            2 7 21.39 2.5677 5 5 12 1 -1 0\n\n\
            Velocities\n\n1 0.1 0.2 0.3 0 0 1\n3 -1 -2 -3 4 5 6\n2 0 0 0 0 0 0\n";
        let data = LammpsData::parse(text).unwrap();
        assert_eq!(data.atoms.len(), 3);
        assert_eq!(data.atoms[2].image, [1, -1, 0]);
        assert_eq!(data.atoms[1].velocity, Vec3::new(0.1, 0.2, 0.3));
        assert_eq!(data.atoms[0].spin, Vec3::new(4.0, 5.0, 6.0));
        let grains = data.to_grains();
        approx::assert_relative_eq!(grains.mass[1], 1.0, max_relative = 1e-15);
        let domain = data.to_domain(Boundary::shear_cell());
        let out = LammpsData::from_grains(&grains, &domain, Some(7), "t").unwrap();
        for (a, b) in out.atoms.iter().zip(&data.atoms) {
            assert_eq!(
                (a.id, a.atom_type, a.diameter, a.position),
                (b.id, b.atom_type, b.diameter, b.position)
            );
            assert_eq!((a.velocity, a.spin), (b.velocity, b.spin));
            // masses reproduced exactly on re-reading
            assert_eq!(
                a.density * lammps_sphere_volume(0.5 * a.diameter),
                b.density * lammps_sphere_volume(0.5 * b.diameter)
            );
        }
    }

    #[test]
    fn density_recovers_mass_bitwise() {
        let mut grains = Grains::new();
        let mut misses = 0;
        for k in 1..2000u64 {
            let m = 0.37 * k as f64 + 1.0 / k as f64;
            let r = 0.5 + 0.013 * k as f64;
            let rho = density_for_mass(m, r);
            if rho * lammps_sphere_volume(r) != m {
                misses += 1;
            }
            grains.push(Grain::at_rest(k, 1, r, m, Vec3::zeros()));
        }
        // some masses are unreachable from any density: the comment carries them
        assert!(misses > 0 && misses < 400, "{misses}");
        let domain = Boundary::open().domain(Vec3::repeat(-1.0), Vec3::repeat(1.0));
        let data = LammpsData::from_grains(&grains, &domain, None, "t").unwrap();
        let text = data.to_text();
        assert_eq!(text.matches("# mass").count(), misses);
        assert_eq!(
            LammpsData::parse(&text).unwrap().to_grains().mass,
            grains.mass
        );
    }

    fn err(text: &str) -> DataError {
        LammpsData::parse(text).unwrap_err()
    }

    const HEAD: &str = "title\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n0 1 zlo zhi\n";

    #[test]
    fn errors_name_the_line() {
        let e = err(&format!("{HEAD}\nAtoms\n\n1 1 1.0 x 0 0 0\n"));
        assert_eq!(e, syntax(10, "density: cannot read `x`"));
        assert!(e.to_string().starts_with("line 10:"));
        let e = err(&format!("{HEAD}\nAtoms\n\n1 2 1.0 1.0 0 0 0\n"));
        assert!(e.to_string().contains("type 2 is not in 1..=1"), "{e}");
        let e = err(&format!("{HEAD}\nAtoms\n\n1 1 1.0 1.0 0 0\n"));
        assert!(e.to_string().contains("7 or 10 fields"), "{e}");
        let e = err(&format!("{HEAD}\nAtoms\n\n1 1 0.0 1.0 0 0 0\n"));
        assert!(e.to_string().contains("diameter"), "{e}");
        let e = err(&format!(
            "{HEAD}\nAtoms\n\n1 1 1.0 1.0 0 0 0\n2 1 1.0 1.0 0 0 0\n"
        ));
        assert!(matches!(e, DataError::Count { found: 2, .. }), "{e}");
        let e = err(&format!("{HEAD}\nAtoms # atomic\n\n1 1 1.0 1.0 0 0 0\n"));
        assert!(e.to_string().contains("atom_style sphere"), "{e}");
        let e = err(&format!(
            "{HEAD}\nAtoms\n\n1 1 1.0 1.0 0 0 0\n\nVelocities\n\n5 0 0 0 0 0 0\n"
        ));
        assert!(e.to_string().contains("id 5 is not in Atoms"), "{e}");
        let e = err(&format!(
            "{HEAD}\nAtoms\n\n1 1 1.0 1.0 0 0 0\n\nBonds\n\n1 1 1 2\n"
        ));
        assert!(e.to_string().contains("not supported"), "{e}");
        let e = err("title\n1 atoms\n0 1 xlo xhi\n");
        assert_eq!(e, DataError::MissingHeader("N atom types"));
        let e = err("title\n1 atoms\n1 atom types\n0 1 xlo xhi\n0 1 ylo yhi\n");
        assert_eq!(e, DataError::MissingHeader("zlo zhi"));
        let e = err("title\n1 atoms\n1 atom types\n1 0 xlo xhi\n");
        assert!(e.to_string().starts_with("line 4:"), "{e}");
        let e = err("title\n1 atoms\nfoo bar\n");
        assert!(e.to_string().contains("unknown header line"), "{e}");
        let e = err("title\n2 bonds\n");
        assert!(e.to_string().contains("only atoms"), "{e}");
        let e = err(&format!("{HEAD}\n"));
        assert!(matches!(e, DataError::Count { found: 0, .. }), "{e}");
    }

    #[test]
    fn export_rejects_id_zero() {
        let mut s = sample_state();
        s.grains.id[0] = 0;
        assert!(matches!(
            LammpsData::from_state(&s),
            Err(DataError::Export(_))
        ));
    }

    #[test]
    fn file_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.data");
        std::fs::write(&p, "t\nfoo\n").unwrap();
        let e = LammpsData::read_file(&p).unwrap_err();
        assert!(e.to_string().contains("bad.data: line 2"), "{e}");
        let s = sample_state();
        let q = dir.path().join("ok.data");
        LammpsData::from_state(&s).unwrap().write_file(&q).unwrap();
        assert_eq!(LammpsData::read_file(&q).unwrap().to_grains(), s.grains);
    }
}
