//! One validation layer for imported and exported states: `read_state` reads dumps
//! through the checked path and data files with their boundary, and `write_state` /
//! `convert` never write a state the readers would refuse. Each case names the check
//! it guards, so removing a check fails its case.
#![allow(clippy::unwrap_used)]

use dem_core::{Grain, Grains, Vec3};
use dem_io::checkpoint::{self, Checkpoint, SavedState};
use dem_io::convert::{
    ConvertError, ConvertOptions, InvalidState, check_state, convert, read_state, write_state,
};
use dem_io::lammps_data::LammpsData;
use dem_io::{Boundary, State};
use std::path::Path;

/// Four grains in the shear cell `[0, 10]² × [0, 20]` (walls at z = 0 and 20).
fn state() -> State {
    let mut grains = Grains::new();
    for k in 0..4u64 {
        let mut g = Grain::at_rest(
            k + 1,
            (k % 2) as u32 + 1,
            0.5,
            1.0 + k as f64,
            Vec3::new(1.0 + 2.0 * k as f64, 5.0, 2.0 + 3.0 * k as f64),
        );
        g.velocity = Vec3::new(0.1, 0.0, -0.1);
        grains.push(g);
    }
    State {
        grains,
        domain: Boundary::shear_cell().domain(Vec3::zeros(), Vec3::new(10.0, 10.0, 20.0)),
        step: 3,
        time: 0.5,
    }
}

fn holds(what: &str, text: &str, words: &[&str]) {
    for w in words {
        assert!(text.contains(w), "{what}: `{w}` not in `{text}`");
    }
}

const DUMP_HEAD: &str =
    "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n0 10\n0 10\n0 20\n";

/// Dumps `read_state` must refuse, with the words its error must hold (besides the
/// file's name).
const BAD_DUMPS: &[(&str, &str, &[&str])] = &[
    (
        "NaN position",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 nan\n2 1 0.5 1 2 2 2\n",
        &["line 10:", "grain id 1", "column `z`", "not finite"],
    ),
    (
        "duplicate id",
        "ITEM: ATOMS id type radius mass x y z\n3 1 0.5 1 1 1 1\n3 1 0.5 1 2 2 2\n",
        &["line 11:", "grain id 3 appears twice"],
    ),
    (
        "type 0",
        "ITEM: ATOMS id type radius mass x y z\n1 0 0.5 1 1 1 1\n2 1 0.5 1 2 2 2\n",
        &["line 10:", "column `type`", "type 0"],
    ),
    (
        "no type column",
        "ITEM: ATOMS id radius mass x y z\n1 0.5 1 1 1 1\n2 0.5 1 2 2 2\n",
        &["line 9:", "no `type` column"],
    ),
    (
        "no radius column",
        "ITEM: ATOMS id type mass x y z\n1 1 1 1 1 1\n2 1 1 2 2 2\n",
        &["line 9:", "no `radius` column"],
    ),
    (
        "no mass column",
        "ITEM: ATOMS id type radius x y z\n1 1 0.5 1 1 1\n2 1 0.5 2 2 2\n",
        &["line 9:", "no `mass` column"],
    ),
    (
        "negative mass",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0.5 -1 1 1 1\n2 1 0.5 1 2 2 2\n",
        &["line 10:", "grain id 1", "column `mass`"],
    ),
    (
        // the dump reader does not look at positions: the state check does
        "grain below the bottom wall",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 -3\n2 1 0.5 1 2 2 2\n",
        &["grain id 1", "z = -3", "outside"],
    ),
];

#[test]
fn read_state_refuses_bad_dumps_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = ConvertOptions::default();
    for (what, tail, words) in BAD_DUMPS {
        let path = dir.path().join("bad.dump");
        std::fs::write(&path, format!("{DUMP_HEAD}{tail}")).unwrap();
        let e = read_state(&path, &o).unwrap_err().to_string();
        holds(what, &e, words);
        holds(what, &e, &["bad.dump"]);
        // and convert writes nothing
        let out = dir.path().join("out.data");
        assert!(convert(&path, &out, &o).is_err(), "{what}");
        assert!(!out.exists(), "{what}: convert wrote {}", out.display());
    }
    // the valid dump these were derived from reads
    let path = dir.path().join("good.dump");
    std::fs::write(
        &path,
        format!(
            "{DUMP_HEAD}ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 1\n2 1 0.5 1 2 2 2\n"
        ),
    )
    .unwrap();
    assert_eq!(read_state(&path, &o).unwrap().grains.len(), 2);
}

const DATA_HEAD: &str = "title\n\n2 atoms\n2 atom types\n\n0 10 xlo xhi\n0 10 ylo yhi\n0 20 zlo zhi\n\nAtoms # sphere\n\n";

/// Atom lines (line 12 and 13) of data files `read_state` must refuse.
const BAD_DATA: &[(&str, &str, &[&str])] = &[
    (
        "NaN x",
        "1 1 1 1 nan 1 1\n2 1 1 1 2 2 2\n",
        &["line 12:", "x = nan", "finite"],
    ),
    (
        "infinite density",
        "1 1 1 1 1 1 1\n2 1 1 inf 2 2 2\n",
        &["line 13:", "density", "finite"],
    ),
    (
        "duplicate id",
        "1 1 1 1 1 1 1\n1 2 1 1 2 2 2\n",
        &["line 13:", "atom id 1 appears twice"],
    ),
    (
        "zero diameter",
        "1 1 0 1 1 1 1\n2 1 1 1 2 2 2\n",
        &["line 12:", "diameter 0"],
    ),
    (
        "negative density",
        "1 1 1 1 1 1 1\n2 1 1 -2 2 2 2\n",
        &["line 13:", "density -2"],
    ),
    (
        "atom above the box in z (walls there)",
        "1 1 1 1 1 1 1\n2 1 1 1 2 2 25\n",
        &[
            "line 13:",
            "atom id 2",
            "z = 25",
            "outside the box zlo zhi = [0, 20]",
        ],
    ),
    (
        "atom below the box in z",
        "1 1 1 1 1 1 -0.5\n2 1 1 1 2 2 2\n",
        &["line 12:", "atom id 1", "z = -0.5", "outside"],
    ),
];

#[test]
fn read_state_refuses_bad_data_files_by_line() {
    let dir = tempfile::tempdir().unwrap();
    let o = ConvertOptions::default();
    for (what, atoms, words) in BAD_DATA {
        let path = dir.path().join("bad.data");
        std::fs::write(&path, format!("{DATA_HEAD}{atoms}")).unwrap();
        let e = read_state(&path, &o).unwrap_err().to_string();
        holds(what, &e, words);
        holds(what, &e, &["bad.data"]);
    }
}

#[test]
fn data_atoms_outside_periodic_axes_are_wrapped_not_refused() {
    // x = 12 and y = -1 lie outside the box, but x and y are periodic in the shear cell
    let text = format!("{DATA_HEAD}1 1 1 1 12 -1 1\n2 1 1 1 2 2 2\n");
    let data = LammpsData::parse_in(&text, Boundary::shear_cell()).unwrap();
    assert_eq!(data, LammpsData::parse(&text).unwrap());
    // the same file in an open box is refused, naming x
    let e = LammpsData::parse_in(&text, Boundary::open())
        .unwrap_err()
        .to_string();
    holds("open box", &e, &["line 12:", "x = 12", "not periodic"]);
    // z beyond the box: the unchecked parse still reads it (it knows no boundary)
    let text = format!("{DATA_HEAD}1 1 1 1 1 1 30\n2 1 1 1 2 2 2\n");
    assert!(LammpsData::parse(&text).is_ok());
    assert!(LammpsData::parse_in(&text, Boundary::shear_cell()).is_err());
}

/// One edit each to a valid state, and the words the refusal must hold.
type Edit = fn(&mut State);
const BAD_STATES: &[(&str, Edit, &[&str])] = &[
    (
        "NaN velocity",
        |s| s.grains.velocity[1].y = f64::NAN,
        &["grain id 2", "velocity = (0.1, NaN, -0.1)", "not finite"],
    ),
    (
        "infinite position",
        |s| s.grains.position[0].x = f64::INFINITY,
        &["grain id 1", "position = (inf, 5, 2)", "not finite"],
    ),
    (
        "NaN spin",
        |s| s.grains.spin[3].z = f64::NAN,
        &["grain id 4", "spin", "not finite"],
    ),
    (
        "infinite force",
        |s| s.grains.force[2].x = f64::NEG_INFINITY,
        &["grain id 3", "force", "not finite"],
    ),
    (
        "NaN torque",
        |s| s.grains.torque[2].x = f64::NAN,
        &["grain id 3", "torque", "not finite"],
    ),
    (
        "duplicate id",
        |s| s.grains.id[3] = 2,
        &["grain id 2 appears twice", "grains 1 and 3"],
    ),
    (
        "grain above the top wall",
        |s| s.grains.position[3].z = 20.5,
        &["grain id 4", "z = 20.5", "outside the box z range [0, 20]"],
    ),
    (
        "grain below the bottom wall, box lowered",
        |s| {
            // the box reaches below the wall: only the wall's range refuses it
            s.domain.lo.z = -5.0;
            s.grains.position[0].z = -1.0;
        },
        &["grain id 1", "z = -1", "outside the walls' z range [0, 20]"],
    ),
    (
        "zero radius",
        |s| s.grains.radius[1] = 0.0,
        &["grain id 2", "radius = 0", "> 0"],
    ),
    (
        "negative mass",
        |s| s.grains.mass[2] = -1.0,
        &["grain id 3", "mass = -1", "> 0"],
    ),
    (
        "NaN mass",
        |s| s.grains.mass[0] = f64::NAN,
        &["grain id 1", "mass = NaN"],
    ),
    (
        "type 0",
        |s| s.grains.grain_type[0] = 0,
        &["grain id 1", "type 0"],
    ),
    (
        "NaN time",
        |s| s.time = f64::NAN,
        &["time NaN is not finite"],
    ),
    (
        "NaN wall",
        |s| s.domain.walls[1].z = f64::NAN,
        &["Top wall", "not finite"],
    ),
    (
        "box inverted",
        |s| s.domain.hi.x = -1.0,
        &["box bounds 0 -1 on axis x"],
    ),
    (
        "a missing mass",
        |s| {
            s.grains.mass.pop();
        },
        &["4 grain ids but 3 values of mass"],
    ),
];

#[test]
fn writing_refuses_states_the_readers_would_refuse() {
    let dir = tempfile::tempdir().unwrap();
    let o = ConvertOptions::default();
    assert_eq!(check_state(&state()), Ok(()));
    for (what, edit, words) in BAD_STATES {
        let mut s = state();
        edit(&mut s);
        let e = check_state(&s).unwrap_err();
        holds(what, &e.to_string(), words);
        for name in ["out.data", "out.dump", "out.vtu", "out.dem"] {
            let path = dir.path().join(name);
            let e = write_state(&path, &s, &o).unwrap_err();
            assert!(
                matches!(e, ConvertError::Invalid { .. }),
                "{what} -> {name}: {e}"
            );
            holds(what, &e.to_string(), &[name]);
            holds(what, &e.to_string(), words);
            assert!(!path.exists(), "{what}: {name} was written");
        }
    }
}

#[test]
fn a_duplicate_id_is_its_own_kind() {
    let mut s = state();
    s.grains.id[2] = 1;
    assert_eq!(
        check_state(&s),
        Err(InvalidState::DuplicateId {
            id: 1,
            first: 0,
            second: 2
        })
    );
}

/// A checkpoint written directly (bypassing `write_state`), holding a state no run can
/// use: the checkpoint layer accepts it, `convert` must not pass it on.
fn raw_checkpoint(path: &Path, s: &State) {
    checkpoint::write_file(
        path,
        &Checkpoint::<(), ()> {
            state: SavedState::from_state(s, "test"),
            pair_histories: Vec::new(),
            wall_histories: Vec::new(),
        },
    )
    .unwrap();
}

#[test]
fn convert_refuses_a_bad_checkpoint_even_when_copying_it() {
    let dir = tempfile::tempdir().unwrap();
    let o = ConvertOptions::default();
    let mut s = state();
    s.grains.position[1].z = 50.0;
    let input = dir.path().join("in.dem");
    raw_checkpoint(&input, &s);
    for name in ["copy.dem", "out.data", "out.dump"] {
        let out = dir.path().join(name);
        let e = convert(&input, &out, &o).unwrap_err().to_string();
        holds(name, &e, &["in.dem", "grain id 2", "z = 50"]);
        assert!(!out.exists(), "{name} was written");
    }
    // the valid state converts both ways
    raw_checkpoint(&input, &state());
    let data = dir.path().join("ok.data");
    assert_eq!(convert(&input, &data, &o).unwrap(), state());
    let copy = dir.path().join("ok.dem");
    assert_eq!(convert(&input, &copy, &o).unwrap(), state());
}

#[test]
fn grains_touching_the_walls_are_allowed() {
    // centres exactly on the walls are the limit a state may hold
    let mut s = state();
    s.grains.position[0].z = 0.0;
    s.grains.position[3].z = 20.0;
    assert_eq!(check_state(&s), Ok(()));
    let dir = tempfile::tempdir().unwrap();
    let o = ConvertOptions::default();
    for name in ["a.data", "a.dump", "a.dem"] {
        let path = dir.path().join(name);
        write_state(&path, &s, &o).unwrap();
        assert_eq!(
            read_state(&path, &o).unwrap().grains.position,
            s.grains.position
        );
    }
}
