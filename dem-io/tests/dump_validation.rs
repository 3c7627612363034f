//! The per-atom dump reader's refusals: non-finite values, duplicate ids, types out of
//! range, missing columns; each named by line, grain id and column. Valid dumps read as
//! before.
#![allow(clippy::unwrap_used)]

mod bad_dumps;

use bad_dumps::{HEAD, REFUSED_AS_STATE, REFUSED_BY_READER, TYPE_COUNT};
use dem_core::{Grain, Grains, Vec3};
use dem_io::Boundary;
use dem_io::dump::{DumpError, DumpWriter, parse_dump, read_last_frame, read_last_state};

/// The full columns a checked state needs.
const COLUMNS: &str = "ITEM: ATOMS id type radius mass x y z vx vy vz\n";

fn assert_holds(what: &str, e: &DumpError, words: &[&str]) {
    let text = e.to_string();
    for w in words {
        assert!(text.contains(w), "{what}: `{w}` not in `{text}`");
    }
}

#[test]
fn the_reader_refuses_bad_values_duplicates_and_missing_columns() {
    for (what, tail, words) in REFUSED_BY_READER {
        let e = parse_dump(&format!("{HEAD}{tail}")).unwrap_err();
        assert_holds(what, &e, words);
    }
}

#[test]
fn refusals_have_their_own_kinds() {
    let kind = |tail: &str| parse_dump(&format!("{HEAD}{tail}")).unwrap_err();
    let by_name = |name: &str| {
        REFUSED_BY_READER
            .iter()
            .find(|(w, _, _)| *w == name)
            .map(|(_, t, _)| *t)
            .unwrap()
    };
    assert!(matches!(
        kind(by_name("NaN velocity")),
        DumpError::BadValue { line: 11, id: 2, ref column, .. } if column == "vy"
    ));
    assert_eq!(
        kind(by_name("duplicate id")),
        DumpError::DuplicateId {
            line: 11,
            id: 4,
            first: 10
        }
    );
    // a missing column is named as missing, not reported as a bad value
    for name in [
        "no id column",
        "no positions",
        "two of three velocity columns",
    ] {
        assert!(
            matches!(
                kind(by_name(name)),
                DumpError::MissingColumn { line: 9, .. }
            ),
            "{name}"
        );
    }
    let (_, tail, _) = REFUSED_AS_STATE[1];
    let frame = &parse_dump(&format!("{HEAD}{tail}")).unwrap()[0];
    assert!(matches!(
        frame.checked_state(true, None).unwrap_err(),
        DumpError::MissingColumn { line: 9, ref column, .. } if column == "radius"
    ));
}

#[test]
fn checked_states_refuse_what_a_run_cannot_use() {
    for (what, tail, words) in REFUSED_AS_STATE {
        let frames = parse_dump(&format!("{HEAD}{tail}")).unwrap();
        // as read, the frame still converts (the unchecked conversion is unchanged)
        let _ = frames[0].to_state(true);
        let e = frames[0].checked_state(true, Some(TYPE_COUNT)).unwrap_err();
        assert_holds(what, &e, words);
    }
    // the type range applies only when given
    let (_, tail, _) = REFUSED_AS_STATE[3];
    let frame = &parse_dump(&format!("{HEAD}{tail}")).unwrap()[0];
    assert!(frame.checked_state(true, None).is_ok());
    assert!(frame.check_types(8).is_ok());
    assert!(frame.check_types(7).is_err());
}

fn sample() -> (Grains, dem_core::Domain) {
    let mut g = Grains::new();
    for k in 0..4u64 {
        let mut grain = Grain::at_rest(
            k + 1,
            k as u32 % 7 + 1,
            0.5 + 0.1 * k as f64,
            1.0 / 3.0 + k as f64,
            Vec3::new(0.1 + k as f64, 2.0 / 3.0, 1e-9 * k as f64 + 5.0),
        );
        grain.velocity = Vec3::new(1e-300, -0.1, 7.0);
        grain.spin = Vec3::new(3.0, f64::MIN_POSITIVE, -1e22);
        g.push(grain);
    }
    (
        g,
        Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(30.0)),
    )
}

#[test]
fn valid_dumps_read_as_before() {
    let (g, d) = sample();
    let mut w = DumpWriter::new(Vec::new()).with_torque(true);
    w.write_frame(3, 0.5, &g, &d).unwrap();
    let text = String::from_utf8(w.into_inner()).unwrap();
    let frame = &parse_dump(&text).unwrap()[0];
    assert_eq!(frame.grains, g);
    assert_eq!(frame.atoms_line, 11);
    let state = frame.checked_state(true, Some(7)).unwrap();
    assert_eq!(state, frame.to_state(true));
    assert_eq!(state.grains, g);
    // the full columns of the bad cases, with good values, read and check too
    let good = format!("{HEAD}{COLUMNS}1 1 0.5 1 1 1 1 0 0 0\n2 7 0.5 1 2 2 2 0 0 0\n");
    assert!(
        parse_dump(&good).unwrap()[0]
            .checked_state(true, Some(7))
            .is_ok()
    );
}

#[test]
fn file_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.dump");
    let (g, d) = sample();
    DumpWriter::create(&p)
        .unwrap()
        .write_frame(1, 0.0, &g, &d)
        .unwrap();
    assert_eq!(read_last_state(&p, true, Some(7)).unwrap().grains, g);
    let (_, tail, _) = REFUSED_BY_READER[5];
    std::fs::write(&p, format!("{HEAD}{tail}")).unwrap();
    let e = read_last_frame(&p).unwrap_err().to_string();
    assert!(
        e.contains("bad.dump: line 11: grain id 4 appears twice"),
        "{e}"
    );
    let (_, tail, _) = REFUSED_AS_STATE[6];
    std::fs::write(&p, format!("{HEAD}{tail}")).unwrap();
    let e = read_last_state(&p, true, None).unwrap_err().to_string();
    assert!(
        e.contains("bad.dump: line 11: grain id 2, column `mass`: 0 is not allowed"),
        "{e}"
    );
}
