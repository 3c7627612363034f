//! Contact dumps (`dump local` form): written contacts read back bit for bit, a file in
//! LAMMPS's own form parses, and malformed files give errors that name the line.
#![allow(clippy::unwrap_used)]

use dem_core::{ContactList, Domain, Grain, Grains, PairContact, Vec3, WallContact, WallSide};
use dem_io::Boundary;
use dem_io::contact_dump::{
    CONTACT_COLUMNS, ContactDumpWriter, ContactEntry, SlidingRule, contact_entries,
    parse_contact_dump, read_contact_dump,
};
use proptest::prelude::*;

fn domain() -> Domain {
    Boundary::shear_cell().domain(Vec3::zeros(), Vec3::new(54.241, 54.241, 30.5))
}

fn grains(ids: &[u64]) -> Grains {
    let list: Vec<Grain> = ids
        .iter()
        .enumerate()
        .map(|(k, &id)| Grain::at_rest(id, 1, 0.5, 1.0, Vec3::new(k as f64, 1.0, 2.0)))
        .collect();
    Grains::from_grains(&list)
}

/// Debug text tells -0.0 from 0.0 and prints every bit of an `f64` back: equal text is
/// equal bits (NaN aside, which the strategies do not make).
fn bits<T: std::fmt::Debug>(x: &T) -> String {
    format!("{x:?}")
}

fn float() -> impl Strategy<Value = f64> {
    use proptest::num::f64::{INFINITE, NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO | INFINITE
}

fn vec3() -> impl Strategy<Value = Vec3> {
    (float(), float(), float()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn case() -> impl Strategy<Value = (Vec<u64>, ContactList)> {
    proptest::collection::hash_set(any::<u64>(), 1..12).prop_flat_map(|ids| {
        let ids: Vec<u64> = ids.into_iter().collect();
        let n = ids.len() as u32;
        let pair = (0..n, 0..n, vec3(), float(), vec3(), vec3()).prop_map(
            |(i, j, branch, overlap, normal_force, tangential_force)| PairContact {
                i,
                j,
                branch,
                overlap,
                normal_force,
                tangential_force,
            },
        );
        let wall = (0..n, any::<bool>(), vec3(), float(), vec3(), vec3()).prop_map(
            |(grain, top, branch, overlap, normal_force, tangential_force)| WallContact {
                grain,
                side: if top { WallSide::Top } else { WallSide::Bottom },
                branch,
                overlap,
                normal_force,
                tangential_force,
            },
        );
        (
            Just(ids),
            proptest::collection::vec(pair, 0..10),
            proptest::collection::vec(wall, 0..6),
        )
            .prop_map(|(ids, pairs, walls)| (ids, ContactList { pairs, walls }))
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn written_contacts_read_back_bit_for_bit((ids, contacts) in case(), mu in 0.0f64..1.0) {
        let g = grains(&ids);
        let d = domain();
        let rule = SlidingRule::new(mu, 0.5 * mu);
        let mut w = ContactDumpWriter::new(Vec::new());
        w.write_frame(7, 0.0, &contacts, &g, &d, &rule).unwrap();
        w.write_frame(u64::MAX, 0.0, &ContactList::default(), &g, &d, &rule).unwrap();
        let text = String::from_utf8(w.into_inner()).unwrap();
        let frames = parse_contact_dump(&text).unwrap();
        prop_assert_eq!(frames.len(), 2);
        let f = &frames[0];
        prop_assert_eq!(f.step, 7);
        prop_assert_eq!((f.lo, f.hi), (d.lo, d.hi));
        prop_assert_eq!(f.len(), contacts.pairs.len() + contacts.walls.len());
        let expected = contact_entries(&contacts, &g, &rule).unwrap();
        prop_assert_eq!(bits(&f.entries().unwrap()), bits(&expected));
        prop_assert_eq!(bits(&f.to_contact_list(&g).unwrap()), bits(&contacts));
        prop_assert_eq!(frames[1].step, u64::MAX);
        prop_assert!(frames[1].is_empty() && frames[1].entries().unwrap().is_empty());
    }
}

#[test]
fn header_is_lammps_dump_local() {
    let g = grains(&[3, 8]);
    let contacts = ContactList {
        pairs: vec![PairContact {
            i: 0,
            j: 1,
            branch: Vec3::new(0.9, 0.0, 0.0),
            overlap: 0.1,
            normal_force: Vec3::new(2.0, 0.0, 0.0),
            tangential_force: Vec3::new(0.0, 1.0, 0.0),
        }],
        walls: vec![WallContact {
            grain: 1,
            side: WallSide::Top,
            branch: Vec3::new(0.0, 0.0, -0.45),
            overlap: 0.05,
            normal_force: Vec3::new(0.0, 0.0, -3.0),
            tangential_force: Vec3::new(1.5, 0.0, 0.0),
        }],
    };
    let mut w = ContactDumpWriter::new(Vec::new());
    // μ = 0.5 puts the pair exactly on its limit (|F_t| = 1 = 0.5 · 2), the wall below
    // (1.5 < 0.6 · 3 = 1.8)
    let rule = SlidingRule::new(0.5, 0.6);
    w.write_frame(100, 0.0, &contacts, &g, &domain(), &rule)
        .unwrap();
    let text = String::from_utf8(w.into_inner()).unwrap();
    let expected = format!(
        "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ENTRIES\n2\nITEM: BOX BOUNDS pp pp ff\n\
         0.0 54.241\n0.0 54.241\n0.0 30.5\nITEM: ENTRIES {CONTACT_COLUMNS}\n\
         3 8 0 0.9 0.0 0.0 1.0 0.0 0.0 2.0 0.0 0.0 0.0 1.0 0.0 0.1 1\n\
         8 0 2 0.0 0.0 -0.45 -0.0 -0.0 -1.0 0.0 0.0 -3.0 1.5 0.0 0.0 0.05 0\n"
    );
    assert_eq!(text, expected);
    // with time, as `dump_modify time yes` writes it (before the timestep)
    let mut w = ContactDumpWriter::new(Vec::new()).with_time(true);
    w.write_entries(1, 0.25, &[], &domain()).unwrap();
    let text = String::from_utf8(w.into_inner()).unwrap();
    assert!(
        text.starts_with("ITEM: TIME\n0.25\nITEM: TIMESTEP\n1\n"),
        "{text}"
    );
    assert_eq!(parse_contact_dump(&text).unwrap()[0].time, Some(0.25));
}

/// A frame made by hand in the form LAMMPS's `dump local` writes (`%g` numbers,
/// `%-1.16e` bounds, `c_ID[k]` names), six columns of one compute.
const LAMMPS_LOCAL: &str = "ITEM: TIMESTEP
1000
ITEM: NUMBER OF ENTRIES
3
ITEM: BOX BOUNDS pp pp ff
0.0000000000000000e+00 1.0000000000000000e+01
0.0000000000000000e+00 1.0000000000000000e+01
-5.0000000000000000e-01 1.0500000000000000e+01
ITEM: ENTRIES c_pl[1] c_pl[2] c_pl[3] c_pl[4] c_pl[5] c_pl[6]
0.98 -0.98 0 0 120.5 1e-05
0.99 0 0.99 0 88.25 -2.5e-17
0.995 0 0 -0.995 3.5 0
";

#[test]
fn reads_a_lammps_dump_local_by_column_name() {
    let frames = parse_contact_dump(LAMMPS_LOCAL).unwrap();
    assert_eq!(frames.len(), 1);
    let f = &frames[0];
    assert_eq!(f.step, 1000);
    assert_eq!(f.time, None);
    assert_eq!(f.boundary, ["pp", "pp", "ff"].map(String::from));
    assert_eq!(f.lo, Vec3::new(0.0, 0.0, -0.5));
    assert_eq!(f.hi.z, 10.5);
    assert_eq!(f.len(), 3);
    assert_eq!(f.column("c_pl[1]").unwrap(), vec![0.98, 0.99, 0.995]);
    assert_eq!(f.column("c_pl[6]").unwrap(), vec![1e-5, -2.5e-17, 0.0]);
    assert_eq!(f.entry(1).unwrap()[4], 88.25);
    assert!(f.column("fnx").is_none() && f.entry(3).is_none());
    assert!(f.ids.is_empty());
    // not our columns: asking for contacts names the missing one
    let e = f.entries().unwrap_err().to_string();
    assert!(
        e.contains("line 9:") && e.contains("no `id1` column"),
        "{e}"
    );
}

#[test]
fn reads_our_columns_in_any_order_with_extra_ones() {
    let text = "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ENTRIES\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n\
        ITEM: ENTRIES sliding overlap extra ftz fty ftx fnz fny fnx nz ny nx bz by bx wall id2 id1\n\
        1 0.25 7 3 2 1 6 5 4 0 0 1 0 0 0.75 0 9 4\n";
    let f = &parse_contact_dump(text).unwrap()[0];
    let e = f.entries().unwrap();
    assert_eq!(
        e,
        vec![ContactEntry {
            id1: 4,
            id2: 9,
            wall: None,
            branch: Vec3::new(0.75, 0.0, 0.0),
            normal: Vec3::new(1.0, 0.0, 0.0),
            normal_force: Vec3::new(4.0, 5.0, 6.0),
            tangential_force: Vec3::new(1.0, 2.0, 3.0),
            overlap: 0.25,
            sliding: true,
        }]
    );
    let list = f.to_contact_list(&grains(&[9, 4])).unwrap();
    assert_eq!((list.pairs[0].i, list.pairs[0].j), (1, 0));
    let err = f.to_contact_list(&grains(&[9])).unwrap_err().to_string();
    assert!(
        err.contains("line 10:") && err.contains("id1: no grain has the id 4"),
        "{err}"
    );
}

fn written() -> String {
    let g = grains(&[1, 2, 3]);
    let contacts = ContactList {
        pairs: vec![
            PairContact {
                i: 0,
                j: 1,
                branch: Vec3::new(1.0, 0.0, 0.0),
                overlap: 0.01,
                normal_force: Vec3::new(1.0, 0.0, 0.0),
                tangential_force: Vec3::zeros(),
            };
            2
        ],
        walls: vec![WallContact {
            grain: 2,
            side: WallSide::Bottom,
            branch: Vec3::new(0.0, 0.0, 0.49),
            overlap: 0.01,
            normal_force: Vec3::new(0.0, 0.0, 1.0),
            tangential_force: Vec3::zeros(),
        }],
    };
    let mut w = ContactDumpWriter::new(Vec::new());
    w.write_frame(
        1,
        0.0,
        &contacts,
        &g,
        &domain(),
        &SlidingRule::new(0.5, 0.5),
    )
    .unwrap();
    String::from_utf8(w.into_inner()).unwrap()
}

#[test]
fn malformed_files_give_errors_naming_the_line() {
    let good = written();
    assert_eq!(parse_contact_dump(&good).unwrap()[0].len(), 3);
    let lines: Vec<&str> = good.lines().collect();
    // truncated after every line but the last: always an error, never a panic
    for k in 1..lines.len() {
        let cut = lines[..k].join("\n");
        assert!(parse_contact_dump(&cut).is_err(), "cut after line {k}");
    }
    let replace = |line: usize, with: &str| {
        let mut l = lines.clone();
        l[line - 1] = with;
        l.join("\n") + "\n"
    };
    let row = "1 2 0 1.0 0.0 0.0 1.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 0.0 0.01";
    let cases: Vec<(String, &str)> = vec![
        (replace(4, "4"), "line 12: the file ends inside a frame"),
        (replace(4, "2"), "line 12: expected an `ITEM:` line"),
        (
            replace(4, "three"),
            "line 4: number of entries: `three` is not",
        ),
        (replace(2, "-1"), "line 2: timestep"),
        (
            replace(10, &format!("{row} x")),
            "line 10: sliding: cannot read `x`",
        ),
        (replace(10, row), "line 10: 16 values for the 17 columns"),
        (
            replace(11, &format!("{row} 0").replacen("1 2 0", "1 -2 0", 1)),
            "line 11: id2",
        ),
        (
            replace(11, &format!("{row} 0").replacen("1 2 0", "1.5 2 0", 1)),
            "line 11: id1",
        ),
        (
            replace(7, "0 -1"),
            "line 7: box bounds must be finite with hi > lo",
        ),
        (
            replace(7, "0 1 2"),
            "line 7: a box bounds line has 2 numbers",
        ),
        (
            replace(5, "ITEM: BOX BOUNDS pp pp"),
            "line 5: BOX BOUNDS takes three",
        ),
        (
            replace(5, "ITEM: BOX BOUNDS xy xz yz pp pp ff"),
            "triclinic",
        ),
        (
            replace(9, "ITEM: ENTRIES"),
            "line 9: ITEM: ENTRIES names no column",
        ),
        (
            replace(9, "ITEM: ATOMS id x y z"),
            "line 9: unknown item `ITEM: ATOMS",
        ),
        (replace(1, "TIMESTEP"), "line 1: expected an `ITEM:` line"),
        (
            format!("ITEM: TIME\nsoon\n{good}"),
            "line 2: time: cannot read `soon`",
        ),
    ];
    for (text, expected) in &cases {
        let e = parse_contact_dump(text).unwrap_err().to_string();
        assert!(e.contains(expected), "expected `{expected}`, got `{e}`");
    }
    // items out of order
    let e = parse_contact_dump("ITEM: TIMESTEP\n1\nITEM: ENTRIES a\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 3: ITEM: ENTRIES before ITEM: NUMBER OF ENTRIES"),
        "{e}"
    );
    // values that read as numbers but are not allowed for contacts
    let bad_wall = replace(12, &lines[11].replacen("3 0 1", "3 0 3", 1));
    let f = &parse_contact_dump(&bad_wall).unwrap()[0];
    let e = f.entries().unwrap_err().to_string();
    assert!(
        e.contains("line 12: wall: `3` is not 0 (pair), 1 (bottom) or 2 (top)"),
        "{e}"
    );
    let bad_id2 = replace(12, &lines[11].replacen("3 0 1", "3 5 1", 1));
    let e = parse_contact_dump(&bad_id2).unwrap()[0]
        .entries()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 12: id2: a wall contact has id2 = 0, found 5"),
        "{e}"
    );
    let bad_sliding = replace(10, &format!("{row} 2"));
    let e = parse_contact_dump(&bad_sliding).unwrap()[0]
        .entries()
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 10: sliding: `2` is not 0 or 1"), "{e}");
}

#[test]
fn writer_refuses_a_contact_outside_the_grains() {
    let contacts = ContactList {
        pairs: vec![],
        walls: vec![WallContact {
            grain: 5,
            side: WallSide::Top,
            branch: Vec3::zeros(),
            overlap: 0.0,
            normal_force: Vec3::zeros(),
            tangential_force: Vec3::zeros(),
        }],
    };
    let mut w = ContactDumpWriter::new(Vec::new());
    let e = w
        .write_frame(
            1,
            0.0,
            &contacts,
            &grains(&[1]),
            &domain(),
            &SlidingRule::new(0.5, 0.5),
        )
        .unwrap_err()
        .to_string();
    assert_eq!(e, "contact 0: grain index 5 is outside the 1 grains");
    assert!(
        w.into_inner().is_empty(),
        "nothing written for a refused frame"
    );
}

#[test]
fn file_helpers_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("contacts.dump");
    let text = written();
    let f = &parse_contact_dump(&text).unwrap()[0];
    let rows = f.entries().unwrap();
    ContactDumpWriter::create(&p)
        .unwrap()
        .write_entries(1, 0.0, &rows, &domain())
        .unwrap();
    ContactDumpWriter::append(&p)
        .unwrap()
        .write_entries(2, 0.0, &rows, &domain())
        .unwrap();
    let frames = read_contact_dump(&p).unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[1].step, 2);
    assert_eq!(frames[1].entries().unwrap(), rows);
    let second = text.replacen("TIMESTEP\n1\n", "TIMESTEP\n2\n", 1);
    assert_eq!(std::fs::read_to_string(&p).unwrap(), text.clone() + &second);
    std::fs::write(&p, "ITEM: TIMESTEP\nx\n").unwrap();
    let e = read_contact_dump(&p).unwrap_err().to_string();
    assert!(e.contains("contacts.dump: line 2: timestep"), "{e}");
    let e = read_contact_dump(dir.path().join("missing.dump"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.dump"), "{e}");
}

/// Files LAMMPS (29 Sep 2021) wrote from `data/contact-local/in.contacts`: four touching
/// spheres of diameter 1, pairs (1,2) and (2,3) overlapping by 0.01 along x, (2,4) by
/// 0.02 along z; Hertz `F = k_n sqrt(R* δ) δ` with `k_n = 17e6`, `R* = 1/4`.
#[test]
fn reads_files_lammps_wrote() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/contact-local");
    let hertz = |overlap: f64| 17e6 * (0.25 * overlap).sqrt() * overlap;

    // default `dump local`: `%g` numbers, trailing blanks, LAMMPS's column names
    let frames = read_contact_dump(dir.join("contacts.dump")).unwrap();
    assert_eq!(frames.len(), 1);
    let f = &frames[0];
    assert_eq!((f.step, f.time, f.len()), (0, None, 3));
    assert_eq!(f.boundary, ["pp", "pp", "ff"].map(String::from));
    assert_eq!((f.lo, f.hi), (Vec3::zeros(), Vec3::repeat(10.0)));
    assert_eq!(f.columns.len(), 7);
    assert_eq!(f.column("c_pr[1]").unwrap(), vec![1.0, 2.0, 2.0]);
    assert_eq!(f.column("c_pr[2]").unwrap(), vec![2.0, 3.0, 4.0]);
    assert_eq!(f.column("c_pl[1]").unwrap(), vec![0.99, 0.99, 0.98]);
    let force = f.column("c_pl[2]").unwrap();
    let overlaps = [0.01, 0.01, 0.02];
    for (got, overlap) in force.iter().zip(overlaps) {
        // `%g` keeps 6 significant digits
        approx::assert_relative_eq!(*got, hertz(overlap), max_relative = 1e-5);
    }
    // `fx fy fz` is the force on patom1 (1 sits at lower x than 2: pushed along −x)
    assert_eq!(f.entry(0).unwrap()[4..7], [-8500.0, 0.0, 0.0]);
    assert_eq!(f.entry(2).unwrap()[4..7], [0.0, 0.0, -24041.6]);

    // with `dump_modify time yes units yes format float %.17g`: UNITS and TIME come first
    let frames = read_contact_dump(dir.join("contacts_time_units.dump")).unwrap();
    let f = &frames[0];
    assert_eq!((f.step, f.time, f.len()), (0, Some(0.0), 3));
    assert_eq!(f.column("index").unwrap(), vec![1.0, 2.0, 3.0]);
    let fz = f.column("c_pl[5]").unwrap();
    assert_eq!(fz[2], -24041.630560341848);
    // the positions' decimals make δ = 0.02 only to round-off (5.98 − 5.0)
    approx::assert_relative_eq!(-fz[2], hertz(0.02), max_relative = 1e-12);
    // not our columns: contacts cannot be made of it, and the error says why
    let e = f.entries().unwrap_err().to_string();
    assert!(e.contains("no `id1` column"), "{e}");
}
