//! The bytes this crate writes are pinned: a checkpoint, a VTU file and a study written
//! back as TOML, each built from fixed inputs, must equal the files under `tests/data/`
//! that an earlier build wrote (so that a refactoring cannot change a stored format
//! unnoticed, and files written before it still read back the same).
//!
//! `DEM_IO_WRITE_FIXTURES=1 cargo test -p dem-io --test stored_formats` rewrites the
//! fixtures (only when a format changes on purpose, with a new version number).
#![allow(clippy::unwrap_used)]

use dem_core::{Grain, Grains, Vec3, WallSide};
use dem_io::checkpoint::{self, Checkpoint, SavedState};
use dem_io::config::{Config, DampingMode, DumpFormat, NeighborKind, RelaxationMethod, Weighting};
use dem_io::state::Boundary;
use dem_io::vtu::{read_vtu, write_vtu};
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Compares `bytes` with the fixture `name`, or writes it when asked to.
fn check_fixture(name: &str, bytes: &[u8]) {
    let path = fixture(name);
    if std::env::var_os("DEM_IO_WRITE_FIXTURES").is_some() {
        std::fs::write(&path, bytes).unwrap();
    }
    let stored = std::fs::read(&path).unwrap();
    assert!(
        stored == bytes,
        "{} differs from what this build writes ({} bytes stored, {} written)",
        path.display(),
        stored.len(),
        bytes.len()
    );
}

/// A study that sets a value other than the default in every section.
fn study() -> Config {
    let mut c = Config::default();
    c.material.friction = 0.3;
    c.material.damping_mode = DampingMode::Exact;
    c.powder.volume_fraction = 0.55;
    c.powder.types[3].mass = 4.25;
    c.cell.length = 114.94;
    c.engine.neighbor = NeighborKind::Cells;
    c.engine.threads = 3;
    c.preparation.method = RelaxationMethod::Damped;
    c.preparation.seed = 17;
    c.shear.relax = true;
    c.sampling.weighting = Weighting::Number;
    c.output.dump_format = vec![DumpFormat::Vtu];
    c.sweep.strain_rates_tcol = vec![2.4e-3, 2.4e-4];
    c.sweep.box_lengths = vec![54.241, 114.94];
    c
}

fn grains() -> Grains {
    let mut grains = Grains::new();
    for k in 0..12u64 {
        let mut g = Grain::at_rest(
            k + 1,
            (k % 7) as u32 + 1,
            0.5 + k as f64 / 7.0,
            1.0 + (k as f64).sqrt(),
            Vec3::new(k as f64 / 3.0, 0.1 * k as f64, 1.0 + 1e-13 * k as f64),
        );
        g.velocity = Vec3::new(f64::MIN_POSITIVE, -0.0, 1.0 / 3.0);
        g.spin = Vec3::new(5e-324, 1e300, -(k as f64));
        grains.push(g);
        grains.force[k as usize] = Vec3::new(1.0 / 11.0, -2.0, k as f64);
        grains.torque[k as usize] = Vec3::new(0.1, 0.2, 0.3);
    }
    grains
}

fn checkpoint() -> Checkpoint<[f64; 3], [f64; 3]> {
    let mut domain = Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(54.241));
    domain.walls[1].velocity = Vec3::new(536.7, 0.0, 0.0);
    Checkpoint {
        state: SavedState {
            grains: grains(),
            domain,
            settings: study().engine_settings(),
            step: 123_456,
            time: 1.234_56,
            strain: 0.75,
            rng_state: (0..32).collect(),
            config_toml: study().to_toml_string().unwrap(),
            stage: "shear".into(),
            preparation: None,
            reorder_clock: 7,
            wall_loads: vec![(WallSide::Top, -1.0 / 3.0)],
            wall_gap: 54.241,
            energy_tally: None,
        },
        pair_histories: vec![(1, 2, [1e-3, -0.0, 1.0 / 3.0]), (3, 9, [0.0, 2.0, 1e-300])],
        wall_histories: (0..5)
            .map(|k| (k as u64 + 1, WallSide::Bottom, [k as f64, 0.0, -1.0]))
            .collect(),
    }
}

#[test]
fn study_text_is_unchanged() {
    let text = study().to_toml_string().unwrap();
    check_fixture("study.toml", text.as_bytes());
    assert_eq!(Config::from_toml_str(&text).unwrap(), study());
    check_fixture(
        "default-study.toml",
        Config::default().to_toml_string().unwrap().as_bytes(),
    );
}

#[test]
fn checkpoint_bytes_are_unchanged_and_read_back() {
    let ckpt = checkpoint();
    let bytes = checkpoint::encode(&ckpt).unwrap();
    check_fixture("checkpoint-v8.dem", &bytes);
    let stored = std::fs::read(fixture("checkpoint-v8.dem")).unwrap();
    let back: Checkpoint<[f64; 3], [f64; 3]> = checkpoint::decode(&stored).unwrap();
    assert_eq!(back, ckpt);
    assert_eq!(checkpoint::encode(&back).unwrap(), stored);
    assert_eq!(checkpoint::decode_state(&stored).unwrap(), ckpt.state);
}

/// A checkpoint of format version 7 (no energy tally, written by an earlier build)
/// still reads: the same state, with no tally.
#[test]
fn a_version_7_checkpoint_reads_back() {
    let ckpt = checkpoint();
    let stored = std::fs::read(fixture("checkpoint-v7.dem")).unwrap();
    assert_eq!(u32::from_le_bytes(stored[8..12].try_into().unwrap()), 7);
    let back: Checkpoint<[f64; 3], [f64; 3]> = checkpoint::decode(&stored).unwrap();
    assert_eq!(back, ckpt);
    assert_eq!(checkpoint::decode_state(&stored).unwrap(), ckpt.state);
}

/// A checkpoint of format version 5 (no wall loads, written by an earlier build) still
/// reads: the same state, with no wall loads.
#[test]
fn a_version_5_checkpoint_reads_back() {
    let mut ckpt = checkpoint();
    ckpt.state.wall_loads.clear();
    ckpt.state.wall_gap = 0.0;
    let stored = std::fs::read(fixture("checkpoint-v5.dem")).unwrap();
    assert_eq!(u32::from_le_bytes(stored[8..12].try_into().unwrap()), 5);
    let back: Checkpoint<[f64; 3], [f64; 3]> = checkpoint::decode(&stored).unwrap();
    assert_eq!(back, ckpt);
    assert_eq!(checkpoint::decode_state(&stored).unwrap(), ckpt.state);
}

/// A checkpoint of format version 4 (no re-ordering clock, written by an earlier
/// build) still reads: the same state, its re-ordering clock 0.
#[test]
fn a_version_4_checkpoint_reads_back() {
    let mut ckpt = checkpoint();
    ckpt.state.reorder_clock = 0;
    ckpt.state.wall_loads.clear();
    ckpt.state.wall_gap = 0.0;
    let stored = std::fs::read(fixture("checkpoint-v4.dem")).unwrap();
    assert_eq!(u32::from_le_bytes(stored[8..12].try_into().unwrap()), 4);
    let back: Checkpoint<[f64; 3], [f64; 3]> = checkpoint::decode(&stored).unwrap();
    assert_eq!(back, ckpt);
    assert_eq!(checkpoint::decode_state(&stored).unwrap(), ckpt.state);
}

#[test]
fn vtu_bytes_are_unchanged_and_read_back() {
    let mut bytes = Vec::new();
    write_vtu(&mut bytes, &grains()).unwrap();
    check_fixture("grains.vtu", &bytes);
    let stored = std::fs::read(fixture("grains.vtu")).unwrap();
    assert_eq!(read_vtu(stored.as_slice()).unwrap(), grains());
    let mut bytes = Vec::new();
    write_vtu(&mut bytes, &Grains::new()).unwrap();
    check_fixture("empty.vtu", &bytes);
    assert_eq!(read_vtu(bytes.as_slice()).unwrap(), Grains::new());
}
