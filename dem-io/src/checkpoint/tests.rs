//! Tests of checkpoints: bitwise round trips, every corruption reported, rotation,
//! and a restored run that continues bitwise.
use super::*;
use crate::state::Boundary;
use dem_core::{
    Domain, EngineSettings, Grain, Grains, NeighborFinder, PairLaw, Simulation, Vec3, WallLaw,
};

type Ckpt = Checkpoint<[f64; 3], [f64; 3]>;

fn sample(step: u64) -> Ckpt {
    let mut grains = Grains::new();
    for k in 0..20u64 {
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
    let mut domain = Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(54.241));
    domain.walls[1].velocity = Vec3::new(536.7, 0.0, 0.0);
    Checkpoint {
        state: SavedState {
            grains,
            domain,
            settings: EngineSettings::default(),
            step,
            time: step as f64 * 1e-5,
            strain: 0.1 + step as f64,
            rng_state: (0..32).collect(),
            config_toml: crate::config::default_toml(),
            stage: "shear".into(),
            preparation: None,
            reorder_clock: 0,
            wall_loads: Vec::new(),
            wall_gap: 0.0,
            energy_tally: None,
        },
        pair_histories: vec![
            (1, 2, [1e-3, -0.0, 1.0 / 3.0]),
            (3, 9, [0.0, 2.0, f64::NAN]),
        ],
        wall_histories: (0..40)
            .map(|k| {
                (
                    k as u64 + 1,
                    dem_core::WallSide::Bottom,
                    [k as f64, 0.0, -1.0],
                )
            })
            .collect(),
    }
}

fn bitwise_eq(a: &Ckpt, b: &Ckpt) -> bool {
    // NaN != NaN, so compare the encodings (postcard stores f64 bits) and the parts
    encode(a).unwrap() == encode(b).unwrap()
        && a.state.grains == b.state.grains
        && a.pair_histories.len() == b.pair_histories.len()
        && a.pair_histories
            .iter()
            .zip(&b.pair_histories)
            .all(|(x, y)| {
                x.0 == y.0 && x.1 == y.1 && x.2.map(f64::to_bits) == y.2.map(f64::to_bits)
            })
}

#[test]
fn round_trip_is_bitwise() {
    let c = sample(123);
    let bytes = encode(&c).unwrap();
    let back: Ckpt = decode(&bytes).unwrap();
    assert!(bitwise_eq(&c, &back));
    assert_eq!(back.state, c.state);
    assert_eq!(
        back.state.grains.velocity[0].y.to_bits(),
        (-0.0f64).to_bits()
    );
    assert_eq!(decode_state(&bytes).unwrap(), c.state);
    // state only, with other history types
    assert_eq!(
        decode_state(
            &encode(&Checkpoint::<u8, ()> {
                state: c.state.clone(),
                pair_histories: vec![(1, 2, 7)],
                wall_histories: vec![(1, dem_core::WallSide::Top, ()); 3],
            })
            .unwrap()
        )
        .unwrap(),
        c.state
    );
}

#[test]
fn corrupt_truncated_and_wrong_version_are_reported() {
    let bytes = encode(&sample(5)).unwrap();
    for k in [HEADER_LEN, HEADER_LEN + 100, bytes.len() - 1] {
        let mut bad = bytes.clone();
        bad[k] ^= 0x40;
        assert!(
            matches!(
                decode::<[f64; 3], [f64; 3]>(&bad),
                Err(CheckpointError::Checksum { .. })
            ),
            "byte {k}"
        );
    }
    for len in [0, 3, 8, 20, HEADER_LEN, bytes.len() - 1] {
        assert!(
            matches!(
                decode::<[f64; 3], [f64; 3]>(&bytes[..len]),
                Err(CheckpointError::Truncated { .. })
            ),
            "len {len}"
        );
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert_eq!(
        decode::<[f64; 3], [f64; 3]>(&longer),
        Err(CheckpointError::TrailingBytes(1))
    );
    let mut v2 = bytes.clone();
    v2[8] = (FORMAT_VERSION + 1) as u8;
    assert_eq!(
        decode::<[f64; 3], [f64; 3]>(&v2),
        Err(CheckpointError::UnsupportedVersion {
            found: FORMAT_VERSION + 1,
            supported: FORMAT_VERSION
        })
    );
    let mut magic = bytes.clone();
    magic[0] = b'X';
    assert_eq!(
        decode::<[f64; 3], [f64; 3]>(&magic),
        Err(CheckpointError::BadMagic)
    );
    // valid checksum, wrong history type
    let e = decode::<[f64; 3], String>(&bytes).unwrap_err();
    assert!(matches!(e, CheckpointError::Decode(_)), "{e}");
    let msg = CheckpointError::Checksum {
        stored: 1,
        computed: 2,
    }
    .to_string();
    assert!(msg.contains("corrupt"));
}

#[test]
fn a_preparation_state_round_trips_and_versions_3_and_4_still_read() {
    let mut with = sample(7);
    with.state.preparation = Some(dem_core::PreparationState {
        stage: dem_core::PreparationStage::Relax,
        start_length_x: 70.0,
        final_length_x: 54.241,
        shrink_steps: 20_000,
        shrink_steps_done: 20_000,
        relax_steps_done: 1234,
        fire: dem_core::FireState {
            alpha: 0.0731,
            time_step: 1e-4 / 3.0,
            positive_steps: 17,
        },
        force_ratio: 0.25,
        kinetic_energy_per_grain: 1e-9,
        engine_time_step: 1e-5,
        wall_time_s: 3600.5,
    });
    // compared as bytes: the sample holds a NaN
    let bytes = encode(&with).unwrap();
    let back = decode::<[f64; 3], [f64; 3]>(&bytes).unwrap();
    assert_eq!(back.state.preparation, with.state.preparation);
    assert_eq!(encode(&back).unwrap(), bytes);
    // files of versions 3 to 7: the state without the trailing `energy_tally`
    // (version 7: `None` is one zero byte), `wall_gap` (version 6: postcard writes 0.0
    // as eight zero bytes), `wall_loads` (version 5: an empty list
    // is one zero byte), `reorder_clock` (version 4) and `preparation` (version 3; 0
    // and `None` are one zero byte each), then the histories
    let old = sample(7);
    let histories = postcard::to_stdvec(&(&old.pair_histories, &old.wall_histories)).unwrap();
    let file_of = |version: u32, trailing: usize| {
        let mut state = postcard::to_stdvec(&old.state).unwrap();
        for _ in 0..trailing {
            assert_eq!(state.pop(), Some(0));
        }
        state.extend_from_slice(&histories);
        let mut file = Vec::new();
        file.extend_from_slice(&MAGIC);
        file.extend_from_slice(&version.to_le_bytes());
        file.extend_from_slice(&(state.len() as u64).to_le_bytes());
        file.extend_from_slice(&crc32fast::hash(&state).to_le_bytes());
        file.extend_from_slice(&state);
        file
    };
    let v7 = file_of(7, 1);
    let v6 = file_of(6, 9);
    let v5 = file_of(5, 10);
    let v4 = file_of(4, 11);
    let v3 = file_of(3, 12);
    for file in [&v7, &v6, &v5, &v4, &v3] {
        let back = decode::<[f64; 3], [f64; 3]>(file).unwrap();
        assert_eq!(back.state.preparation, None);
        assert_eq!(back.state.reorder_clock, 0);
        assert_eq!(encode(&back).unwrap(), encode(&old).unwrap());
        assert_eq!(decode_state(file).unwrap(), old.state);
    }
    let mut v2 = v3.clone();
    v2[8] = 2;
    assert!(matches!(
        decode::<[f64; 3], [f64; 3]>(&v2),
        Err(CheckpointError::UnsupportedVersion { found: 2, .. })
    ));
}

#[test]
fn file_round_trip_is_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.dem");
    let c = sample(9);
    write_file(&p, &c).unwrap();
    let back: Ckpt = read_file(&p).unwrap();
    let q = dir.path().join("b.dem");
    write_file(&q, &back).unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), std::fs::read(&q).unwrap());
    assert_eq!(read_state(&q).unwrap(), c.state);
    std::fs::write(&q, b"garbage").unwrap();
    let e = read_file::<[f64; 3], [f64; 3]>(&q).unwrap_err();
    assert!(e.to_string().contains("b.dem"), "{e}");
}

#[test]
fn rotation_keeps_k_and_lists_newest_first() {
    let dir = tempfile::tempdir().unwrap();
    let store = CheckpointStore::new(dir.path().join("ckpt"), 3).unwrap();
    for step in [100, 200, 300, 400, 500] {
        store.save(&sample(step)).unwrap();
    }
    let list = store.list().unwrap();
    assert_eq!(
        list.iter().map(|(s, _)| *s).collect::<Vec<_>>(),
        vec![500, 400, 300]
    );
    assert!(list[0].1.ends_with("ckpt-000000000500.dem"));
    // other files are left alone and not listed
    std::fs::write(store.dir.join("notes.txt"), "x").unwrap();
    std::fs::write(store.dir.join("ckpt-12.dem"), "x").unwrap();
    assert_eq!(store.list().unwrap().len(), 3);
    assert_eq!(std::fs::read_dir(&store.dir).unwrap().count(), 5);
    assert_eq!(
        CheckpointStore::step_of("ckpt-000000123456.dem"),
        Some(123456)
    );
}

/// A spring law with a tangential history, to test that a restored run continues
/// bitwise as the uninterrupted one.
struct Sticky;
impl PairLaw for Sticky {
    type History = [f64; 3];
    fn force(
        &self,
        g: &dem_core::PairGeometry,
        h: &mut [f64; 3],
        s: &dem_core::StepInfo,
    ) -> dem_core::PairForce {
        let vt = g.relative_velocity - g.normal * g.relative_velocity.dot(&g.normal);
        if s.advance_history {
            for k in 0..3 {
                h[k] += vt[k] * s.dt;
            }
        }
        let xi = Vec3::new(h[0], h[1], h[2]);
        dem_core::PairForce {
            normal: g.normal * (1e4 * g.overlap),
            tangential: -xi * 1e3,
            ..dem_core::PairForce::ZERO
        }
    }
}
struct Floor;
impl WallLaw for Floor {
    type History = f64;
    fn force(
        &self,
        g: &dem_core::WallGeometry,
        h: &mut f64,
        s: &dem_core::StepInfo,
    ) -> dem_core::WallForce {
        if s.advance_history {
            *h += s.dt;
        }
        dem_core::WallForce {
            normal: g.normal * (1e4 * g.overlap),
            ..dem_core::WallForce::ZERO
        }
    }
}
struct All;
impl NeighborFinder for All {
    fn rebuild(
        &mut self,
        x: &[Vec3],
        _: &[f64],
        _: &Domain,
        _: f64,
        pairs: &mut dem_core::PairList,
    ) -> Result<(), dem_core::NeighborError> {
        pairs.clear();
        for i in 0..x.len() as u32 {
            for j in i + 1..x.len() as u32 {
                pairs.pairs.push([i, j]);
            }
        }
        Ok(())
    }
    fn name(&self) -> &'static str {
        "all"
    }
}

#[test]
fn restored_run_continues_bitwise() {
    let mut grains = Grains::new();
    for k in 0..6u64 {
        let mut g = Grain::at_rest(
            k + 1,
            1,
            0.5,
            1.0,
            Vec3::new(0.95 * k as f64 + 0.5, 0.5 + 0.1 * k as f64, 0.47),
        );
        g.velocity = Vec3::new(if k % 2 == 0 { 0.3 } else { -0.3 }, 0.05, -0.1);
        grains.push(g);
    }
    let domain = Boundary::shear_cell().domain(Vec3::zeros(), Vec3::new(6.0, 6.0, 3.0));
    let settings = EngineSettings {
        time_step: 1e-3,
        global_damping: 0.0,
        skin: 0.2,
        reorder_every: 0,
        ..Default::default()
    };
    let mut a = Simulation::new(grains, domain, Sticky, Floor, All, settings).unwrap();
    a.run(8).unwrap();
    let ckpt = Checkpoint::capture(&a, 0.0, vec![], String::new(), "test");
    assert!(
        !ckpt.pair_histories.is_empty(),
        "the test needs live histories"
    );
    let bytes = encode(&ckpt).unwrap();
    a.run(300).unwrap();
    let c: Checkpoint<[f64; 3], f64> = decode(&bytes).unwrap();
    let s = &c.state;
    let mut b = Simulation::new(
        s.grains.clone(),
        s.domain.clone(),
        Sticky,
        Floor,
        All,
        s.settings,
    )
    .unwrap();
    c.restore_into(&mut b).unwrap();
    b.run(300).unwrap();
    assert_eq!(b.step_count(), a.step_count());
    assert_eq!(b.grains(), a.grains());
    assert_eq!(b.pair_histories(), a.pair_histories());
}

#[test]
fn load_falls_back_past_corrupt_files() {
    let dir = tempfile::tempdir().unwrap();
    let store = CheckpointStore::new(dir.path(), 3).unwrap();
    for step in [1, 2, 3] {
        store.save(&sample(step)).unwrap();
    }
    let newest = store.dir.join(CheckpointStore::file_name(3));
    let middle = store.dir.join(CheckpointStore::file_name(2));
    let mut bytes = std::fs::read(&newest).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&newest, &bytes).unwrap();
    let bytes = std::fs::read(&middle).unwrap();
    std::fs::write(&middle, &bytes[..bytes.len() / 2]).unwrap();
    let loaded: Loaded<[f64; 3], [f64; 3]> = store.load_newest().unwrap();
    assert_eq!(loaded.checkpoint.state.step, 1);
    assert_eq!(loaded.skipped.len(), 2);
    assert!(
        matches!(&loaded.skipped[0].1, CheckpointError::InFile { error, .. } if matches!(**error, CheckpointError::Checksum { .. }))
    );
    assert!(
        matches!(&loaded.skipped[1].1, CheckpointError::InFile { error, .. } if matches!(**error, CheckpointError::Truncated { .. }))
    );
    std::fs::remove_file(store.dir.join(CheckpointStore::file_name(1))).unwrap();
    let e = store.load_newest::<[f64; 3], [f64; 3]>().unwrap_err();
    assert!(matches!(&e, CheckpointError::NoneValid { skipped, .. } if skipped.len() == 2));
    assert!(e.to_string().contains("skipped"), "{e}");
}

/// An error in a named file says its cause once: the message holds it, and it is not
/// also the error's `source` (an error chain printed whole would repeat it).
#[test]
fn an_error_in_a_file_says_its_cause_once() {
    use std::error::Error as _;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("future.dem");
    let mut bytes = encode(&sample(3)).unwrap();
    bytes[8] = 99;
    std::fs::write(&p, &bytes).unwrap();
    let e = read_file::<[f64; 3], [f64; 3]>(&p).unwrap_err();
    let text = e.to_string();
    assert_eq!(
        text.matches("checkpoint format version 99").count(),
        1,
        "{text}"
    );
    assert!(text.contains("future.dem"), "{text}");
    assert!(e.source().is_none(), "{text}");
}
