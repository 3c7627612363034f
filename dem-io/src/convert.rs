//! Conversions between the state formats (for `dem convert IN OUT`): the format is
//! detected from the extension.
//!
//! | extension | format | reads | writes |
//! |---|---|---|---|
//! | `.data`, `.lmp` | LAMMPS data file | grains + box (boundary from [`ConvertOptions`]) | grains + box |
//! | `.dump`, `.lammpstrj` | LAMMPS dump | the last frame (periodicity from its flags) | one frame |
//! | `.vtu` | VTK unstructured grid | grains (needs [`ConvertOptions::domain`]) | grains |
//! | `.dem`, `.ckpt` | checkpoint | grains, box, clock (histories are not converted) | a checkpoint without histories |
//!
//! What each target cannot hold is lost: a data file keeps no forces, clock or wall
//! velocities; a dump no wall velocities; a VTU no box; a checkpoint written from
//! another format has empty histories and default engine settings.
//!
//! Every state read by [`read_state`] and every state written by [`write_state`] (and
//! so by [`convert`]) passes one check, [`check_state`]: finite values, unique ids,
//! radii and masses > 0, types ≥ 1, grain centres inside the box on its non-periodic
//! axes and between the walls. A dump is read through the checked path
//! ([`read_last_state`]: it must hold `type`, `radius` and `mass`), a data file with
//! its boundary ([`LammpsData::read_file_in`]: atoms outside a non-periodic axis are
//! named by line). So a state that the readers would refuse is never written, and a
//! refused state names the file and the grain.

use crate::checkpoint::{self, Checkpoint, CheckpointError, SavedState};
use crate::dump::{DumpError, DumpWriter, read_last_state};
use crate::lammps_data::{DataError, LammpsData};
use crate::state::{Boundary, State};
use crate::vtu::{VtuError, read_vtu_file, write_vtu_file};
use dem_core::{Domain, Vec3, WallSide};
use std::path::Path;
use thiserror::Error;

/// A state file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// LAMMPS data file (`atom_style sphere`).
    LammpsData,
    /// LAMMPS `dump custom` text.
    LammpsDump,
    /// VTK XML unstructured grid.
    Vtu,
    /// dem checkpoint.
    Checkpoint,
}

impl Format {
    /// The format of a path, from its extension.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, ConvertError> {
        let path = path.as_ref();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        match ext.as_str() {
            "data" | "lmp" => Ok(Self::LammpsData),
            "dump" | "lammpstrj" => Ok(Self::LammpsDump),
            "vtu" => Ok(Self::Vtu),
            "dem" | "ckpt" => Ok(Self::Checkpoint),
            _ => Err(ConvertError::UnknownFormat(path.display().to_string())),
        }
    }
}

/// What can go wrong converting.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConvertError {
    /// An extension no format has.
    #[error(
        "{0}: unknown format; use .data or .lmp (LAMMPS data), .dump or .lammpstrj (LAMMPS dump), .vtu (VTK), .dem or .ckpt (checkpoint)"
    )]
    UnknownFormat(String),
    /// The source format lacks something the conversion needs.
    #[error("{0}")]
    Missing(String),
    /// LAMMPS data file.
    #[error(transparent)]
    Data(#[from] DataError),
    /// LAMMPS dump.
    #[error(transparent)]
    Dump(#[from] DumpError),
    /// VTU.
    #[error(transparent)]
    Vtu(#[from] VtuError),
    /// Checkpoint.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// A state read from, or to be written to, `path` that a run cannot use.
    #[error("{path}: {error}")]
    Invalid {
        /// The file read or to be written.
        path: String,
        /// What was wrong.
        error: InvalidState,
    },
}

/// What [`check_state`] refuses in a state.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum InvalidState {
    /// A grain's value is not allowed.
    #[error("grain id {id} (grain {index} of {count}): {message}")]
    Grain {
        /// The grain's id.
        id: u64,
        /// Its 0-based position in the grains.
        index: usize,
        /// How many grains the state has.
        count: usize,
        /// The quantity, its value and what is allowed.
        message: String,
    },
    /// Two grains share an id.
    #[error("grain id {id} appears twice (grains {first} and {second}); ids must be unique")]
    DuplicateId {
        /// The id.
        id: u64,
        /// 0-based position of the first grain with it.
        first: usize,
        /// 0-based position of the second.
        second: usize,
    },
    /// Something of the whole state (box, walls, clock, array lengths).
    #[error("{0}")]
    State(String),
}

/// What a source format does not store.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvertOptions {
    /// Boundary conditions of a box from a data file (default: the shear cell).
    pub data_boundary: Boundary,
    /// Walls at the z bounds of a box from a dump whose z is not periodic.
    pub dump_z_walls: bool,
    /// The box for grains from a VTU file (a VTU carries none).
    pub domain: Option<Domain>,
    /// Stage name of a checkpoint written from another format.
    pub stage: String,
}

impl Default for ConvertOptions {
    fn default() -> Self {
        Self {
            data_boundary: Boundary::shear_cell(),
            dump_z_walls: true,
            domain: None,
            stage: "converted".into(),
        }
    }
}

/// Whether `x` lies in `[lo, hi]` (false for NaN).
fn within(x: f64, lo: f64, hi: f64) -> bool {
    lo <= x && x <= hi
}

/// Refuses a state that a run cannot use and that the readers would refuse: a value
/// that is not finite (positions, velocities, spins, forces, torques, radii, masses,
/// the clock, the box, the walls), an id seen twice, a radius or mass ≤ 0, type 0, a
/// grain centre outside `[lo, hi]` on a non-periodic axis or outside the walls' z range,
/// grain arrays of different lengths. Errors name the grain id, the quantity and its
/// value.
pub fn check_state(state: &State) -> Result<(), InvalidState> {
    let g = &state.grains;
    let d = &state.domain;
    let n = g.id.len();
    let lengths = [
        ("type", g.grain_type.len()),
        ("radius", g.radius.len()),
        ("mass", g.mass.len()),
        ("position", g.position.len()),
        ("velocity", g.velocity.len()),
        ("spin", g.spin.len()),
        ("force", g.force.len()),
        ("torque", g.torque.len()),
    ];
    // a state built in code may be inconsistent; the writers would silently pad it
    if let Some((name, len)) = lengths.iter().find(|(_, len)| *len != n) {
        return Err(InvalidState::State(format!(
            "{n} grain ids but {len} values of {name}; every grain array must have one value per grain"
        )));
    }
    if !state.time.is_finite() {
        return Err(InvalidState::State(format!(
            "time {} is not finite",
            state.time
        )));
    }
    for k in 0..3 {
        let (lo, hi) = (d.lo[k], d.hi[k]);
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(InvalidState::State(format!(
                "box bounds {lo} {hi} on axis {}: they must be finite with hi > lo",
                ["x", "y", "z"][k]
            )));
        }
    }
    let wall = |side: WallSide| d.walls.iter().find(|w| w.side == side).map(|w| w.z);
    for w in &d.walls {
        if !(w.z.is_finite() && w.velocity.iter().all(|v| v.is_finite())) {
            return Err(InvalidState::State(format!(
                "the {:?} wall at z = {} with velocity {:?} is not finite",
                w.side, w.z, w.velocity
            )));
        }
    }
    let (bottom, top) = (wall(WallSide::Bottom), wall(WallSide::Top));
    let mut seen: std::collections::HashMap<u64, usize> =
        std::collections::HashMap::with_capacity(n);
    for i in 0..n {
        let id = g.id[i];
        let bad = |message: String| InvalidState::Grain {
            id,
            index: i,
            count: n,
            message,
        };
        if let Some(first) = seen.insert(id, i) {
            return Err(InvalidState::DuplicateId {
                id,
                first,
                second: i,
            });
        }
        if g.grain_type[i] == 0 {
            return Err(bad("type 0 is not allowed: types start at 1".into()));
        }
        for (name, value) in [("radius", g.radius[i]), ("mass", g.mass[i])] {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(format!("{name} = {value}: it must be finite and > 0")));
            }
        }
        let vectors: [(&str, Vec3); 5] = [
            ("position", g.position[i]),
            ("velocity", g.velocity[i]),
            ("spin", g.spin[i]),
            ("force", g.force[i]),
            ("torque", g.torque[i]),
        ];
        for (name, v) in vectors {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(bad(format!(
                    "{name} = ({}, {}, {}) is not finite (NaN and infinities are refused)",
                    v.x, v.y, v.z
                )));
            }
        }
        let p = g.position[i];
        for k in 0..3 {
            // on a periodic axis the engine wraps a centre outside the box; elsewhere a
            // grain outside would never come back (and LAMMPS would lose the atom)
            if !d.periodic[k] && !within(p[k], d.lo[k], d.hi[k]) {
                let axis = ["x", "y", "z"][k];
                return Err(bad(format!(
                    "{axis} = {} is outside the box {axis} range [{}, {}] (the axis is not periodic)",
                    p[k], d.lo[k], d.hi[k]
                )));
            }
        }
        let (lo, hi) = (
            bottom.unwrap_or(f64::NEG_INFINITY),
            top.unwrap_or(f64::INFINITY),
        );
        if !within(p.z, lo, hi) {
            return Err(bad(format!(
                "z = {} is outside the walls' z range [{lo}, {hi}]",
                p.z
            )));
        }
    }
    Ok(())
}

/// [`check_state`], naming the file.
fn checked(path: &Path, state: State) -> Result<State, ConvertError> {
    match check_state(&state) {
        Ok(()) => Ok(state),
        Err(error) => Err(ConvertError::Invalid {
            path: path.display().to_string(),
            error,
        }),
    }
}

/// Reads a state from any supported file and checks it ([`check_state`]): a dump must
/// hold the `type`, `radius` (or `diameter`) and `mass` columns; a data file's atoms
/// must lie inside the box on its non-periodic axes (`options.data_boundary`).
pub fn read_state(path: impl AsRef<Path>, options: &ConvertOptions) -> Result<State, ConvertError> {
    let path = path.as_ref();
    let state = match Format::from_path(path)? {
        Format::LammpsData => {
            LammpsData::read_file_in(path, options.data_boundary)?.to_state(options.data_boundary)
        }
        Format::LammpsDump => read_last_state(path, options.dump_z_walls, None)?,
        Format::Vtu => {
            let domain = options.domain.clone().ok_or_else(|| {
                ConvertError::Missing(format!(
                    "{}: a VTU file carries no box, and the state cannot be rebuilt without one (no option of `dem convert` supplies it; in code: ConvertOptions::domain); convert the checkpoint (.dem), LAMMPS data file or dump written beside the VTU frame instead",
                    path.display()
                ))
            })?;
            State {
                grains: read_vtu_file(path)?,
                domain,
                step: 0,
                time: 0.0,
            }
        }
        Format::Checkpoint => checkpoint::read_state(path)?.to_state(),
    };
    checked(path, state)
}

/// Writes a state to any supported file, after [`check_state`]: a state the readers
/// would refuse is not written (the error names the file to be written and the grain).
pub fn write_state(
    path: impl AsRef<Path>,
    state: &State,
    options: &ConvertOptions,
) -> Result<(), ConvertError> {
    let path = path.as_ref();
    let format = Format::from_path(path)?;
    check_state(state).map_err(|error| ConvertError::Invalid {
        path: path.display().to_string(),
        error,
    })?;
    match format {
        Format::LammpsData => LammpsData::from_state(state)?.write_file(path)?,
        Format::LammpsDump => DumpWriter::create(path)?.with_torque(true).write_frame(
            state.step,
            state.time,
            &state.grains,
            &state.domain,
        )?,
        Format::Vtu => write_vtu_file(path, &state.grains)?,
        Format::Checkpoint => checkpoint::write_file(
            path,
            &Checkpoint::<(), ()> {
                state: SavedState::from_state(state, &options.stage),
                pair_histories: Vec::new(),
                wall_histories: Vec::new(),
            },
        )?,
    }
    Ok(())
}

/// Converts `input` to `output` (formats from the extensions). A checkpoint converted
/// to a checkpoint is copied whole (histories and all) after verification.
pub fn convert(
    input: impl AsRef<Path>,
    output: impl AsRef<Path>,
    options: &ConvertOptions,
) -> Result<State, ConvertError> {
    let (input, output) = (input.as_ref(), output.as_ref());
    let from = Format::from_path(input)?;
    let to = Format::from_path(output)?;
    if from == Format::Checkpoint && to == Format::Checkpoint {
        let bytes = std::fs::read(input).map_err(|e| CheckpointError::Io {
            path: input.display().to_string(),
            message: e.to_string(),
        })?;
        let state = checkpoint::decode_state(&bytes).map_err(|e| CheckpointError::InFile {
            path: input.display().to_string(),
            error: Box::new(e),
        })?;
        // a sound checkpoint file may still hold a state no run can use
        let state = checked(input, state.to_state())?;
        crate::atomic::write_atomically(output, &bytes).map_err(|e| CheckpointError::Io {
            path: output.display().to_string(),
            message: e.to_string(),
        })?;
        return Ok(state);
    }
    let state = read_state(input, options)?;
    write_state(output, &state, options)?;
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::{Grain, Grains, Vec3};

    fn state() -> State {
        let mut grains = Grains::new();
        for k in 0..6u64 {
            let mut g = Grain::at_rest(
                k + 1,
                (k % 3) as u32 + 1,
                0.5 + 0.25 * k as f64,
                1.0 + 1.0 / (k + 1) as f64,
                Vec3::new(k as f64 + 0.5, 1.0 / 3.0, 10.0),
            );
            g.velocity = Vec3::new(0.1, 0.2, -0.3 * k as f64);
            g.spin = Vec3::new(1.0, 0.0, 1e-9);
            grains.push(g);
        }
        State {
            grains,
            domain: Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(50.0)),
            step: 77,
            time: 7.7e-4,
        }
    }

    #[test]
    fn formats_from_extensions() {
        assert_eq!(Format::from_path("a.data").unwrap(), Format::LammpsData);
        assert_eq!(Format::from_path("a.LMP").unwrap(), Format::LammpsData);
        assert_eq!(
            Format::from_path("x/a.lammpstrj").unwrap(),
            Format::LammpsDump
        );
        assert_eq!(Format::from_path("a.vtu").unwrap(), Format::Vtu);
        assert_eq!(
            Format::from_path("ckpt-000000000001.dem").unwrap(),
            Format::Checkpoint
        );
        assert!(
            Format::from_path("a.txt")
                .unwrap_err()
                .to_string()
                .contains(".lammpstrj")
        );
    }

    #[test]
    fn conversions_keep_grains_and_box() {
        let dir = tempfile::tempdir().unwrap();
        let s = state();
        let o = ConvertOptions::default();
        let ckpt = dir.path().join("a.dem");
        write_state(&ckpt, &s, &o).unwrap();
        // checkpoint -> data -> dump -> checkpoint -> vtu
        let data = dir.path().join("b.data");
        let back = convert(&ckpt, &data, &o).unwrap();
        assert_eq!(back, s);
        let from_data = read_state(&data, &o).unwrap();
        assert_eq!(from_data.grains, s.grains);
        assert_eq!(from_data.domain, s.domain);
        let dump = dir.path().join("c.dump");
        convert(&data, &dump, &o).unwrap();
        let from_dump = read_state(&dump, &o).unwrap();
        assert_eq!(from_dump.grains, s.grains);
        assert_eq!(from_dump.domain, s.domain);
        let ckpt2 = dir.path().join("d.ckpt");
        convert(&dump, &ckpt2, &o).unwrap();
        assert_eq!(read_state(&ckpt2, &o).unwrap().grains, s.grains);
        let vtu = dir.path().join("e.vtu");
        convert(&ckpt2, &vtu, &o).unwrap();
        assert!(matches!(
            read_state(&vtu, &o),
            Err(ConvertError::Missing(_))
        ));
        let with_box = ConvertOptions {
            domain: Some(s.domain.clone()),
            ..ConvertOptions::default()
        };
        assert_eq!(read_state(&vtu, &with_box).unwrap().grains, s.grains);
        // checkpoint -> checkpoint copies the bytes
        let ckpt3 = dir.path().join("f.dem");
        convert(&ckpt, &ckpt3, &o).unwrap();
        assert_eq!(
            std::fs::read(&ckpt).unwrap(),
            std::fs::read(&ckpt3).unwrap()
        );
        // a dump keeps the clock (a data file does not)
        let dump2 = dir.path().join("g.dump");
        write_state(&dump2, &s, &o).unwrap();
        let from_dump = read_state(&dump2, &o).unwrap();
        assert_eq!((from_dump.step, from_dump.time), (s.step, s.time));
    }
}
