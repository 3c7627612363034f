//! `dem analyze` and `dem convert` refuse imported states a run or an analysis cannot
//! use (NaN, duplicate ids, type 0, missing columns, grains outside the walls), naming
//! the file, and write nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dem"))
        .args(args)
        .output()
        .expect("the dem binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A fresh folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("dem-imported-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Exit status 1 (an error, not a panic), and every word in the message.
fn refused(what: &str, out: &Output, words: &[&str]) {
    let err = stderr(out);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{what}: {:?}\n{err}",
        out.status
    );
    assert!(!err.contains("panicked"), "{what}: {err}");
    for w in words {
        assert!(err.contains(w), "{what}: `{w}` not in\n{err}");
    }
}

/// The frame head: a 12³ shear cell, two grains on lines 10 and 11.
const HEAD: &str =
    "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n0 12\n0 12\n0 12\n";

/// Dumps `dem analyze` must refuse (with mass weighting), and the words of the message.
const NOT_ANALYSED: &[(&str, &str, &[&str])] = &[
    (
        "NaN velocity",
        "ITEM: ATOMS id type radius mass x y z vx vy vz\n1 1 0.5 1 1 1 1 0 0 0\n2 2 0.5 1 7 7 7 nan 0 0\n",
        &["line 11:", "grain id 2", "column `vx`", "not finite"],
    ),
    (
        "duplicate id",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 1\n1 2 0.5 1 7 7 7\n",
        &["line 11:", "grain id 1 appears twice"],
    ),
    (
        "type 0",
        "ITEM: ATOMS id type radius mass x y z\n1 0 0.5 1 1 1 1\n2 2 0.5 1 7 7 7\n",
        &["line 10:", "type 0"],
    ),
    (
        "no type column",
        "ITEM: ATOMS id radius mass x y z vx vy vz\n1 0.5 1 1 1 1 0 0 0\n2 0.5 1 7 7 7 0 0 0\n",
        &["line 9:", "no `type` column", "mixing index"],
    ),
    (
        "no mass column, mass weighting",
        "ITEM: ATOMS id type radius x y z\n1 1 0.5 1 1 1\n2 2 0.5 7 7 7\n",
        &["line 9:", "no `mass` column", "--weighting number"],
    ),
    (
        "zero mass, mass weighting",
        "ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 1\n2 2 0.5 0 7 7 7\n",
        &["line 11:", "grain id 2", "column `mass`"],
    ),
];

#[test]
fn analyze_refuses_dumps_it_cannot_analyse() {
    let dir = scratch("analyze");
    for (what, tail, words) in NOT_ANALYSED {
        let path = dir.join("bad.dump");
        std::fs::write(&path, format!("{HEAD}{tail}")).unwrap();
        let out = run(&["analyze", "--dump", s(&path), "--cube", "6", "--json"]);
        refused(what, &out, words);
        refused(what, &out, &["bad.dump"]);
        assert!(out.stdout.is_empty(), "{what}: printed a result");
    }
}

#[test]
fn analyze_needs_no_radius_and_no_mass_with_number_weighting() {
    let dir = scratch("analyze-ok");
    let path = dir.join("partial.dump");
    // no radius, no mass: number weighting needs neither
    std::fs::write(
        &path,
        format!("{HEAD}ITEM: ATOMS id type x y z vx vy vz\n1 1 1 1 1 0 0 0\n2 2 7 7 7 0.1 0 0\n"),
    )
    .unwrap();
    let out = run(&[
        "analyze",
        "--dump",
        s(&path),
        "--cube",
        "6",
        "--weighting",
        "number",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["grains"], 2);
    // and with masses, mass weighting runs without radii
    std::fs::write(
        &path,
        format!("{HEAD}ITEM: ATOMS id type mass x y z\n1 1 1 1 1 1\n2 2 2 7 7 7\n"),
    )
    .unwrap();
    let out = run(&["analyze", "--dump", s(&path), "--cube", "6", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn convert_refuses_states_it_cannot_pass_on() {
    let dir = scratch("convert");
    let cases: &[(&str, &str, String, &[&str])] = &[
        (
            "dump without mass",
            "in.dump",
            format!("{HEAD}ITEM: ATOMS id type radius x y z\n1 1 0.5 1 1 1\n2 2 0.5 7 7 7\n"),
            &["in.dump", "line 9:", "no `mass` column"],
        ),
        (
            "dump with a grain above the top wall",
            "in.dump",
            format!(
                "{HEAD}ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 1\n2 2 0.5 1 7 7 13\n"
            ),
            &["in.dump", "grain id 2", "z = 13", "outside"],
        ),
        (
            "data file with an atom below the box",
            "in.data",
            "t\n\n2 atoms\n2 atom types\n\n0 12 xlo xhi\n0 12 ylo yhi\n0 12 zlo zhi\n\nAtoms # sphere\n\n\
             1 1 1 1 1 1 -2\n2 2 1 1 7 7 7\n"
                .to_string(),
            &["in.data", "line 12:", "atom id 1", "z = -2", "outside the box"],
        ),
    ];
    for (what, name, text, words) in cases {
        let input = dir.join(name);
        std::fs::write(&input, text).unwrap();
        for target in ["out.dem", "out.vtu", "out.lammpstrj", "out.lmp"] {
            let output = dir.join(target);
            let out = run(&["convert", s(&input), s(&output)]);
            refused(what, &out, words);
            // the message once: a data file's error was once printed twice (its
            // wrapper also reported it as its cause)
            assert_eq!(stderr(&out).matches(words[1]).count(), 1, "{what}");
            assert!(!output.exists(), "{what}: {target} was written");
        }
    }
}

/// A dump without velocities gives no local shear rate (not a made-up 0), and says
/// why on stderr; with them the rate is there.
#[test]
fn analyze_without_velocity_columns_says_the_shear_rate_is_missing() {
    let dir = scratch("analyze-no-velocity");
    let path = dir.join("still.dump");
    std::fs::write(
        &path,
        format!("{HEAD}ITEM: ATOMS id type radius mass x y z\n1 1 0.5 1 1 1 1\n2 2 0.5 1 7 7 7\n"),
    )
    .unwrap();
    let out = run(&["analyze", "--dump", s(&path), "--cube", "6", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("no `vx vy vz` columns") && err.contains("still.dump"),
        "{err}"
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let planes = json["planes"].as_array().unwrap();
    assert!(!planes.is_empty());
    for p in planes {
        assert!(p["local_strain_rate"].is_null(), "{p}");
    }
    let table = run(&["analyze", "--dump", s(&path), "--cube", "6"]);
    assert!(table.status.success());
    assert!(!String::from_utf8_lossy(&table.stdout).contains("0.000000e0"));
}

/// A VTU frame holds no box, and `dem convert` has no option to give one: the
/// refusal says what to convert instead, not to give a box.
#[test]
fn convert_from_vtu_names_what_to_convert_instead() {
    let dir = scratch("vtu");
    let data = dir.join("two.data");
    std::fs::write(
        &data,
        "t\n\n2 atoms\n2 atom types\n\n0 12 xlo xhi\n0 12 ylo yhi\n0 12 zlo zhi\n\nAtoms # sphere\n\n\
         1 1 1 1 1 1 1\n2 2 1 1 7 7 7\n",
    )
    .unwrap();
    let vtu = dir.join("two.vtu");
    let out = run(&["convert", s(&data), s(&vtu)]);
    assert!(out.status.success(), "{}", stderr(&out));
    let back = dir.join("back.data");
    let out = run(&["convert", s(&vtu), s(&back)]);
    refused(
        "convert from VTU",
        &out,
        &[
            "two.vtu",
            "carries no box",
            "no option of `dem convert`",
            "checkpoint (.dem)",
        ],
    );
    assert!(!stderr(&out).contains("give the box"), "{}", stderr(&out));
    assert!(!back.exists());
}
