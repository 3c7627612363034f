//! A bad-input corpus for the CLI: study files derived from `tests/data/small.toml` by
//! one edit each, random mutations of it at the library level, and bad state files
//! (`tests/bad_inputs/`). Every one must be refused with exit status 1 (never a panic,
//! status 101), with a message naming the key and line (or the file), and without
//! writing into the run folder.

use dem_io::Config;
use proptest::prelude::*;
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
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("dem-bad-inputs-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn small_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/small.toml"))
        .unwrap()
}

fn corpus(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/bad_inputs")
        .join(name)
}

/// Exit status 1 (an error, not a panic: 101), and every word in stderr.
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

/// Files under `dir`, recursively (folders themselves not counted).
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return found;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            found.extend(files_under(&p));
        } else {
            found.push(p);
        }
    }
    found
}

/// `(what, text of small.toml to replace, its replacement, key, line)`: the message must
/// name the key, and the line as `:line:` where the key is in the file (0: it is not,
/// the message then says it is a default). Lines are small.toml's after the edit.
const BAD_STUDIES: &[(&str, &str, &str, &str, usize)] = &[
    (
        "a wrong type",
        "length = 12.0",
        "length = \"twelve\"",
        "box.length",
        15,
    ),
    (
        "a map for a number",
        "length = 12.0",
        "length = { a = 1 }",
        "box.length",
        15,
    ),
    (
        "an out-of-range volume fraction",
        "volume_fraction = 0.6",
        "volume_fraction = 1.5",
        "powder.volume_fraction",
        4,
    ),
    (
        "an unknown key",
        "threads = 2",
        "threads = 2\nthreadz = 3",
        "engine.threadz",
        19,
    ),
    (
        "a misspelt section",
        "[sampling]",
        "[samplng]",
        "samplng",
        33,
    ),
    (
        "a negative count",
        "shrink_steps = 2000",
        "shrink_steps = -2000",
        "preparation.shrink_steps",
        22,
    ),
    (
        "a negative thread count",
        "threads = 2",
        "threads = -1",
        "engine.threads",
        18,
    ),
    (
        "NaN as `nan`",
        "strain = 0.1979",
        "strain = nan",
        "shear.strain",
        29,
    ),
    (
        "an infinite rate",
        "strain_rate_tcol = 2.4e-3",
        "strain_rate_tcol = inf",
        "shear.strain_rate_tcol",
        28,
    ),
    (
        "NaN minutes",
        "checkpoint_interval_minutes = 0.0",
        "checkpoint_interval_minutes = nan",
        "output.checkpoint_interval_minutes",
        43,
    ),
    (
        "a huge integer",
        "max_steps = 40000",
        "max_steps = 99999999999999999999999",
        "preparation.max_steps",
        23,
    ),
    (
        "a huge float for a count",
        "max_steps = 40000",
        "max_steps = 1e300",
        "preparation.max_steps",
        23,
    ),
    (
        "a negative strain",
        "strain = 0.1979",
        "strain = -0.1",
        "shear.strain",
        29,
    ),
    (
        "a string for a boolean",
        "relax = true",
        "relax = \"yes\"",
        "shear.relax",
        30,
    ),
    (
        "a box smaller than the largest grain",
        "length = 12.0",
        "length = 3.0",
        "box.length",
        15,
    ),
    (
        "a zero diameter",
        "{ diameter = 1.0,",
        "{ diameter = 0.0,",
        "powder.types[0].diameter",
        6,
    ),
    (
        "a negative mass",
        "mass = 1.0,",
        "mass = -1.0,",
        "powder.types[0].mass",
        6,
    ),
    (
        "a negative weight percent",
        "weight_percent = 0.3009",
        "weight_percent = -0.3009",
        "powder.types[0].weight_percent",
        6,
    ),
    (
        "a type order naming a type the powder lacks",
        "type_order = [1, 2, 3, 4, 5, 6]",
        "type_order = [1, 2, 3, 4, 5, 9]",
        "preparation.type_order",
        21,
    ),
    (
        "a type order naming a type twice",
        "type_order = [1, 2, 3, 4, 5, 6]",
        "type_order = [1, 1, 3, 4, 5, 6]",
        "preparation.type_order",
        21,
    ),
    (
        "a zero cube",
        "cube = 6.0",
        "cube = 0.0",
        "sampling.cube",
        35,
    ),
    (
        "a cube larger than the box",
        "cube = 6.0",
        "cube = 60.0",
        "sampling.cube",
        35,
    ),
    (
        "zero profile layers",
        "profile_layers = 6",
        "profile_layers = 0",
        "sampling.profile_layers",
        36,
    ),
    (
        "a negative dump interval",
        "dump_interval = 500",
        "dump_interval = -5",
        "output.dump_interval",
        41,
    ),
    (
        "a NaN kinetic energy",
        "kinetic_energy_per_grain = 1e-7",
        "kinetic_energy_per_grain = nan",
        "preparation.kinetic_energy_per_grain",
        25,
    ),
    (
        "an unknown top wall control",
        "[engine]",
        "[walls]\ntop = \"sideways\"\n\n[engine]",
        "walls.top",
        18,
    ),
    (
        // the key is not in the file: named, with no line
        "a pressure wall without pressure_kn",
        "[engine]",
        "[walls]\ntop = \"pressure\"\n\n[engine]",
        "walls.pressure_kn",
        0,
    ),
    (
        "a negative pressure",
        "[engine]",
        "[walls]\ntop = \"pressure\"\npressure_kn = -1e-3\n\n[engine]",
        "walls.pressure_kn",
        19,
    ),
    (
        "a velocity wall without a table",
        "[engine]",
        "[walls]\ntop = \"velocity\"\n\n[engine]",
        "walls.velocity_table",
        0,
    ),
    (
        "pressure_kn with a height wall",
        "[engine]",
        "[walls]\npressure_kn = 1e-3\n\n[engine]",
        "walls.pressure_kn",
        18,
    ),
    (
        // issue 24: 2e298 steps, once saturated at 2^64 - 1
        "a time step that saturates the step count",
        "threads = 2",
        "threads = 2\ntime_step = 1e-300",
        "shear.strain",
        30,
    ),
    (
        "a strain that saturates the step count",
        "strain = 0.1979",
        "strain = 1e300",
        "shear.strain",
        29,
    ),
    (
        "a rate that saturates the step count",
        "strain_rate_tcol = 2.4e-3",
        "strain_rate_tcol = 1e-50",
        "shear.strain",
        29,
    ),
    (
        // v_aff = 5e304: its t_Hertz overflowed to inf, and the study passed in 1 step
        "a rate whose wall speed no time step resolves",
        "strain_rate_tcol = 2.4e-3",
        "strain_rate_tcol = 1e300",
        "shear.strain_rate_tcol",
        28,
    ),
    (
        // k_t = 1e12 oscillates 370 times faster than t_col: FIRE headed for its
        // five million steps
        "a tangential spring far stiffer than the normal one",
        "[engine]",
        "[material]\nkt = 1e12\n\n[engine]",
        "material.kt",
        0,
    ),
    (
        "a preparation time step above its stability bound",
        "check_every = 200",
        "check_every = 200\ntime_step = 2e-4",
        "preparation.time_step",
        25,
    ),
    (
        "an unclosed section header",
        "[box]",
        "[box",
        "TOML syntax error",
        14,
    ),
    (
        // the TOML parser names the line; the message adds the dotted key
        "a duplicate key",
        "threads = 2",
        "threads = 2\nthreads = 3",
        "duplicate key `engine.threads`",
        19,
    ),
    (
        "a section twice",
        "[engine]\nthreads = 2",
        "[engine]\nthreads = 2\n\n[engine]\nthreads = 1",
        "duplicate key",
        20,
    ),
];

/// The empty powder table: every `{ ... }` line of `types` removed.
fn empty_powder(small: &str) -> String {
    let start = small.find("types = [").unwrap();
    let end = start + small[start..].find("\n]").unwrap() + 2;
    format!("{}types = []{}", &small[..start], &small[end..])
}

#[test]
fn bad_studies_are_refused_naming_key_and_line() {
    let dir = scratch("studies");
    let small = small_text();
    let mut studies: Vec<(String, String, &str, usize)> = BAD_STUDIES
        .iter()
        .map(|(what, from, to, key, line)| {
            assert!(small.contains(from), "{what}: small.toml has no `{from}`");
            (what.to_string(), small.replacen(from, to, 1), *key, *line)
        })
        .collect();
    studies.push((
        "an empty powder table".into(),
        empty_powder(&small),
        "powder.types",
        5,
    ));
    assert!(studies.len() >= 20);
    for (k, (what, text, key, line)) in studies.iter().enumerate() {
        let file = dir.join(format!("bad{k:02}.toml"));
        std::fs::write(&file, text).unwrap();
        let mut words = vec![key.to_string()];
        if *line > 0 {
            words.push(format!(":{line}:"));
        }
        let words: Vec<&str> = words.iter().map(String::as_str).collect();
        let out = run(&["config", "check", s(&file)]);
        refused(&format!("config check, {what}"), &out, &words);
        assert!(stderr(&out).contains(&format!("bad{k:02}.toml")), "{what}");
        let out_dir = dir.join(format!("run{k:02}"));
        let out = run(&["run", s(&file), "--out", s(&out_dir)]);
        refused(&format!("run, {what}"), &out, &words);
        let written = files_under(&out_dir);
        assert!(written.is_empty(), "run, {what}: wrote {written:?}");
    }
}

/// One random edit of a study text.
#[derive(Debug, Clone)]
enum Mutation {
    /// Delete line `n` (modulo the line count).
    DeleteLine(usize),
    /// Write line `n` twice.
    DuplicateLine(usize),
    /// Replace the `n`-th number with a value.
    ReplaceNumber(usize, String),
    /// Cut the text at byte `n` (modulo its length).
    Truncate(usize),
}

/// Values a number may become: any float or integer, a string, NaN, infinities, values
/// too large for any integer type or float.
fn replacement() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|x| format!("{x:?}")),
        any::<i64>().prop_map(|x| x.to_string()),
        (-3.0..3.0f64).prop_map(|x| format!("{x}")),
        Just("nan".to_string()),
        Just("-inf".to_string()),
        Just("1e999".to_string()),
        Just("99999999999999999999999999".to_string()),
        Just("1e300".to_string()),
        Just("0".to_string()),
        Just("-0.0".to_string()),
        "[a-z]{0,6}".prop_map(|s| format!("\"{s}\"")),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), replacement()).prop_map(|(n, v)| Mutation::ReplaceNumber(n, v)),
        any::<usize>().prop_map(Mutation::Truncate),
    ]
}

/// Byte ranges of the numbers in `text` (a digit run with `.`, exponents and signs, not
/// inside a word).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut found = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
        if starts {
            let mut j = i;
            while j < b.len()
                && (b[j].is_ascii_digit()
                    || b[j] == b'.'
                    || b[j] == b'e'
                    || ((b[j] == b'-' || b[j] == b'+') && b[j - 1] == b'e'))
            {
                j += 1;
            }
            found.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    found
}

fn apply(text: &str, m: &Mutation) -> String {
    let lines: Vec<&str> = text.lines().collect();
    // (an earlier mutation may have left no line or no number to work on)
    let nothing = match m {
        Mutation::DeleteLine(_) | Mutation::DuplicateLine(_) => lines.is_empty(),
        Mutation::ReplaceNumber(..) => numbers(text).is_empty(),
        Mutation::Truncate(_) => false,
    };
    if nothing {
        return text.to_string();
    }
    match m {
        Mutation::DeleteLine(n) => {
            let k = n % lines.len();
            let mut l = lines.clone();
            l.remove(k);
            l.join("\n")
        }
        Mutation::DuplicateLine(n) => {
            let k = n % lines.len();
            let mut l = lines.clone();
            l.insert(k, lines[k]);
            l.join("\n")
        }
        Mutation::ReplaceNumber(n, value) => {
            let spans = numbers(text);
            let (a, b) = spans[n % spans.len()];
            format!("{}{value}{}", &text[..a], &text[b..])
        }
        Mutation::Truncate(n) => {
            let mut k = n % (text.len() + 1);
            while !text.is_char_boundary(k) {
                k -= 1;
            }
            text[..k].to_string()
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// A mutated study never panics the parser; it parses, or its error names a key
    /// (in backquotes) or a line (`<config>:line:column`).
    #[test]
    fn mutated_studies_parse_or_name_key_or_line(
        mutations in proptest::collection::vec(mutation(), 1..3)
    ) {
        let mut text = small_text();
        for m in &mutations {
            text = apply(&text, m);
        }
        if let Err(e) = Config::from_toml_str(&text) {
            let message = e.to_string();
            let names_key = e.all().iter().all(|e| e.key().is_some()) || message.contains('`');
            let names_line = message.contains("<config>:");
            prop_assert!(
                names_key || names_line,
                "neither key nor line in `{}` for {:?}",
                message,
                mutations
            );
        }
    }
}

#[test]
fn the_mutations_do_what_they_say() {
    let text = "a = 1\nb = 2.5e-3\nc_2 = [10, 20]\n";
    assert_eq!(numbers(text).len(), 4, "the 2 of c_2 is not a number");
    assert_eq!(
        apply(text, &Mutation::ReplaceNumber(1, "nan".into())),
        "a = 1\nb = nan\nc_2 = [10, 20]\n"
    );
    assert_eq!(
        apply(text, &Mutation::DeleteLine(0)),
        "b = 2.5e-3\nc_2 = [10, 20]"
    );
    assert_eq!(apply(text, &Mutation::Truncate(3)), "a =");
    assert!(apply(text, &Mutation::DuplicateLine(4)).starts_with("a = 1\nb = 2.5e-3\nb = "));
    // the unmutated study parses (so a refusal comes from the mutation)
    assert!(Config::from_toml_str(&small_text()).is_ok());
}

/// A valid checkpoint of two grains in a 12³ shear cell, written through dem-io.
fn valid_checkpoint(path: &Path) -> Vec<u8> {
    use dem_core::{Grain, Grains, Vec3};
    let mut grains = Grains::new();
    grains.push(Grain::at_rest(1, 1, 0.5, 1.0, Vec3::new(1.0, 1.0, 1.0)));
    grains.push(Grain::at_rest(2, 2, 0.615, 2.504, Vec3::new(7.0, 7.0, 7.0)));
    let state = dem_io::State {
        grains,
        domain: dem_io::Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(12.0)),
        step: 0,
        time: 0.0,
    };
    dem_io::convert::write_state(path, &state, &dem_io::ConvertOptions::default()).unwrap();
    std::fs::read(path).unwrap()
}

#[test]
fn bad_state_files_are_refused_by_shear_and_convert() {
    let dir = scratch("states");
    let good = dir.join("good.dem");
    let bytes = valid_checkpoint(&good);
    let truncated = dir.join("truncated.dem");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let flipped = dir.join("flipped.dem");
    let mut b = bytes.clone();
    let middle = b.len() / 2;
    b[middle] ^= 0x10;
    std::fs::write(&flipped, &b).unwrap();
    let cases: Vec<(&str, PathBuf, &[&str])> = vec![
        ("a truncated checkpoint", truncated, &["truncated.dem"]),
        (
            "a checkpoint with a flipped byte",
            flipped,
            &["flipped.dem"],
        ),
        (
            "a dump with NaN",
            corpus("nan_velocity.dump"),
            &["nan_velocity.dump", "line 11:", "grain id 2", "`vy`"],
        ),
        (
            "a data file with a duplicate id",
            corpus("duplicate_id.data"),
            &["duplicate_id.data", "line 13:", "atom id 1 appears twice"],
        ),
    ];
    let small = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/small.toml");
    for (k, (what, file, words)) in cases.iter().enumerate() {
        let out_dir = dir.join(format!("shear{k}"));
        let out = run(&[
            "shear",
            "--state",
            s(file),
            "--config",
            s(&small),
            "--out",
            s(&out_dir),
        ]);
        refused(&format!("shear, {what}"), &out, words);
        // a refused state is refused before the run folder is made: nothing at all
        let written: Vec<PathBuf> = if out_dir.exists() {
            files_under(&out_dir)
        } else {
            Vec::new()
        };
        assert!(
            !out_dir.exists(),
            "shear, {what}: made {}",
            out_dir.display()
        );
        assert!(written.is_empty(), "shear, {what}: wrote {written:?}");
        for target in ["out.data", "out.dump", "out.vtu", "out.dem"] {
            let output = dir.join(target);
            let out = run(&["convert", s(file), s(&output)]);
            refused(&format!("convert to {target}, {what}"), &out, words);
            assert!(!output.exists(), "convert, {what}: {target} written");
        }
    }
    // the checkpoint they were made from is accepted by convert
    let out = run(&["convert", s(&good), s(&dir.join("good.data"))]);
    assert!(out.status.success(), "{}", stderr(&out));
}

/// States every reader accepts but no run can use (`tests/bad_inputs/README.md`): a box
/// too short along a periodic axis, a grain faster than the stated bound. `dem shear
/// --state` and `dem relax` refuse them before the run folder is made, a study's
/// `preparation.from` before the shear starts; `dem convert` passes them on (they
/// are valid files, only not runnable by this study).
#[test]
fn imported_states_no_run_can_use_are_refused_by_every_way_in() {
    let dir = scratch("imported");
    let small = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/small.toml");
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "a box too short along x",
            "small_box.data",
            &[
                "small_box.data",
                "periodic axis x",
                "2 (d_max + engine.skin) = 2 (1 + 0.4) = 2.8",
            ],
        ),
        (
            "a grain at 1e5",
            "fast_grain.dump",
            &["fast_grain.dump", "grain 2", "|v| = 1e5", "v_wall + v_R"],
        ),
    ];
    for (k, (what, name, words)) in cases.iter().enumerate() {
        let file = corpus(name);
        for command in ["shear", "relax"] {
            let out_dir = dir.join(format!("{command}{k}"));
            let out = run(&[
                command,
                "--state",
                s(&file),
                "--config",
                s(&small),
                "--out",
                s(&out_dir),
            ]);
            refused(&format!("{command}, {what}"), &out, words);
            assert!(!out_dir.exists(), "{command}, {what}: made the folder");
        }
        let study = dir.join(format!("from{k}.toml"));
        std::fs::write(
            &study,
            small_text().replace(
                "[preparation]",
                &format!("[preparation]\nfrom = {:?}", s(&file)),
            ),
        )
        .unwrap();
        let out_dir = dir.join(format!("from{k}"));
        let out = run(&["run", s(&study), "--out", s(&out_dir)]);
        refused(&format!("preparation.from, {what}"), &out, words);
        assert!(!out_dir.join("prepared.dem").exists(), "{what}");
        let converted = dir.join(format!("converted{k}.dem"));
        let out = run(&["convert", s(&file), s(&converted)]);
        assert!(out.status.success(), "convert, {what}: {}", stderr(&out));
    }
}

/// Issue 24's messages: each refusal gives its figure (steps, bounds, factors) in a
/// short form, never a number printed to hundreds of digits or a bound of 0 compared
/// with as if it meant something.
#[test]
fn refusals_give_their_figures_in_short_form() {
    let dir = scratch("figures");
    let small = small_text();
    let one_type = "[powder]\ntypes = [{ diameter = 1.0, mass = 1e-300, weight_percent = 100.0 }]\n\n[material]\nkn = 1e308\n\n[preparation]\ntype_order = [1]\n";
    let cases: Vec<(&str, String, &[&str])> = vec![
        (
            "a time step of 1e-300",
            small.replace("threads = 2", "threads = 2\ntime_step = 1e-300"),
            &[
                "needs 2.000e298 steps",
                "engine.time_step = 1e-300",
                "at most 1e13",
            ],
        ),
        (
            "max_steps = 1e300",
            small.replace("max_steps = 40000", "max_steps = 1e300"),
            &["preparation.max_steps", "floating point `1e300`"],
        ),
        (
            "k_t = 1e12",
            small.replace("[engine]", "[material]\nkt = 1e12\n\n[engine]"),
            &[
                "`engine.time_step` = 1e-5 exceeds the stability bound 6.546537e-8",
                "sqrt(7 k_t / (3 k_n)) = 370.4793",
                "material.kt to at most 3 k_n / 7",
                "`preparation.time_step` = 5e-5, times preparation.fire_max_time_step_factor = 2.0",
            ],
        ),
        (
            "a preparation step of 2e-4",
            small.replace("check_every = 200", "check_every = 200\ntime_step = 2e-4"),
            &[
                ":25:",
                "= 0.0004, exceeds the stability bound 1.212678e-4 = 0.5 × min(t_col = 2.425356e-4)",
            ],
        ),
        (
            "t_col underflowing to 0",
            one_type.to_string(),
            &["material.kn", "gives t_col = sqrt(m / (d k_n)) = 0e0"],
        ),
    ];
    for (k, (what, text, words)) in cases.iter().enumerate() {
        let file = dir.join(format!("figure{k}.toml"));
        std::fs::write(&file, text).unwrap();
        let out = run(&["config", "check", s(&file)]);
        refused(what, &out, words);
        let err = stderr(&out);
        assert!(
            !err.contains("00000000000"),
            "{what}: a long number in\n{err}"
        );
        assert!(!err.contains("bound 0"), "{what}: a bound of 0 in\n{err}");
    }
}
