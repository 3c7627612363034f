//! Every parser returns `Ok` or `Err` on any input, never panics: random bytes and
//! random mutations of valid files (data, dump, contact dump, TOML, checkpoint, VTU, PVD).
#![allow(clippy::unwrap_used)]

mod bad_dumps;

use dem_core::{Grain, Grains, Vec3};
use dem_io::checkpoint::{self, Checkpoint, SavedState};
use dem_io::config::{Config, StabilityPolicy, default_toml};
use dem_io::contact_dump::{ContactDumpWriter, SlidingRule, parse_contact_dump};
use dem_io::dump::{DumpWriter, parse_dump};
use dem_io::lammps_data::LammpsData;
use dem_io::state::{Boundary, State};
use dem_io::vtu::{parse_pvd, pvd_text, read_vtu, write_vtu};
use proptest::prelude::*;
use std::sync::OnceLock;

fn state() -> State {
    let mut grains = Grains::new();
    for k in 0..4u64 {
        let mut g = Grain::at_rest(
            k + 1,
            k as u32 % 7 + 1,
            0.5 + 0.1 * k as f64,
            1.0 + k as f64,
            Vec3::new(k as f64, 1.5, 2.5),
        );
        g.velocity = Vec3::new(0.1, -0.2, 0.3);
        grains.push(g);
        grains.force[k as usize] = Vec3::new(1.0, 2.0, 3.0);
    }
    State {
        grains,
        domain: Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(10.0)),
        step: 3,
        time: 3e-5,
    }
}

/// Two pairs and a wall contact among the grains of [`state`].
fn contact_list() -> dem_core::ContactList {
    let pair = dem_core::PairContact {
        i: 0,
        j: 1,
        branch: Vec3::new(-1.0, 0.0, 0.0),
        overlap: 0.1,
        normal_force: Vec3::new(-2.0, 0.0, 0.0),
        tangential_force: Vec3::new(0.0, 1.0, 0.0),
    };
    dem_core::ContactList {
        pairs: vec![pair, dem_core::PairContact { i: 2, j: 3, ..pair }],
        walls: vec![dem_core::WallContact {
            grain: 3,
            side: dem_core::WallSide::Top,
            branch: Vec3::new(0.0, 0.0, -0.7),
            overlap: 0.1,
            normal_force: Vec3::new(0.0, 0.0, -1.0),
            tangential_force: Vec3::new(0.1, 0.0, 0.0),
        }],
    }
}

struct Samples {
    data: Vec<u8>,
    dump: Vec<u8>,
    contacts: Vec<u8>,
    toml: Vec<u8>,
    ckpt: Vec<u8>,
    vtu: Vec<u8>,
    pvd: Vec<u8>,
}

fn samples() -> &'static Samples {
    static S: OnceLock<Samples> = OnceLock::new();
    S.get_or_init(|| {
        let s = state();
        let data = LammpsData::from_state(&s).unwrap().to_text().into_bytes();
        let mut w = DumpWriter::new(Vec::new()).with_torque(true);
        w.write_frame(1, 0.1, &s.grains, &s.domain).unwrap();
        w.write_frame(2, 0.2, &s.grains, &s.domain).unwrap();
        let dump = w.into_inner();
        let list = contact_list();
        let rule = SlidingRule::new(0.5, 0.5);
        let mut w = ContactDumpWriter::new(Vec::new()).with_time(true);
        w.write_frame(1, 0.1, &list, &s.grains, &s.domain, &rule)
            .unwrap();
        w.write_frame(2, 0.2, &list, &s.grains, &s.domain, &rule)
            .unwrap();
        let contacts = w.into_inner();
        let ckpt = checkpoint::encode(&Checkpoint::<[f64; 3], [f64; 3]> {
            state: SavedState::from_state(&s, "fuzz"),
            pair_histories: vec![(1, 2, [0.1, 0.2, 0.3])],
            wall_histories: vec![(1, dem_core::WallSide::Bottom, [0.0; 3]); 8],
        })
        .unwrap();
        let mut vtu = Vec::new();
        write_vtu(&mut vtu, &s.grains).unwrap();
        let pvd = pvd_text(&[(0.0, "a.vtu".into()), (1.5, "b.vtu".into())]).into_bytes();
        Samples {
            data,
            dump,
            contacts,
            toml: default_toml().into_bytes(),
            ckpt,
            vtu,
            pvd,
        }
    })
}

/// Feeds `bytes` to every parser; each must return without panicking.
fn feed(bytes: &[u8]) {
    let text = String::from_utf8_lossy(bytes);
    let _ = Config::parse_with(&text, "<fuzz>", StabilityPolicy::Warn);
    if let Ok(d) = LammpsData::parse(&text) {
        let _ = d.to_text();
        let _ = d.to_state(Boundary::shear_cell());
    }
    if let Ok(frames) = parse_dump(&text) {
        for f in frames {
            let _ = f.to_state(true);
            let _ = f.checked_state(true, Some(bad_dumps::TYPE_COUNT));
            let _ = f.check_types(0);
        }
    }
    if let Ok(frames) = parse_contact_dump(&text) {
        for f in frames {
            let _ = f.column("overlap");
            let _ = f.entry(f.len().saturating_sub(1));
            let _ = f.to_contact_list(&state().grains);
        }
    }
    let _ = dem_io::contact_dump::ContactDumpReader::new(bytes).count();
    // the dump reader on raw (possibly invalid UTF-8) bytes
    let _ = dem_io::dump::DumpReader::new(bytes).count();
    let _ = checkpoint::decode::<[f64; 3], [f64; 3]>(bytes);
    let _ = checkpoint::decode::<u8, String>(bytes);
    let _ = checkpoint::decode_state(bytes);
    let _ = read_vtu(bytes);
    let _ = parse_pvd(&text);
}

#[derive(Debug, Clone)]
enum Mutation {
    Replace(usize, u8),
    Insert(usize, u8),
    Delete(usize),
    Truncate(usize),
    DuplicateRange(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let interesting = prop_oneof![
        any::<u8>(),
        Just(b'\n'),
        Just(b' '),
        Just(b'#'),
        Just(b'-'),
        Just(b'9'),
        Just(b'e'),
        Just(b'.'),
        Just(b'['),
        Just(b'"'),
        Just(b'='),
        Just(0xff),
    ];
    prop_oneof![
        (any::<usize>(), interesting.clone()).prop_map(|(i, b)| Mutation::Replace(i, b)),
        (any::<usize>(), interesting).prop_map(|(i, b)| Mutation::Insert(i, b)),
        any::<usize>().prop_map(Mutation::Delete),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 0usize..64).prop_map(|(i, n)| Mutation::DuplicateRange(i, n)),
    ]
}

fn mutate(base: &[u8], mutations: &[Mutation]) -> Vec<u8> {
    let mut v = base.to_vec();
    for m in mutations {
        let n = v.len().max(1);
        match *m {
            Mutation::Replace(i, b) => {
                if !v.is_empty() {
                    v[i % n] = b;
                }
            }
            Mutation::Insert(i, b) => v.insert(i % (v.len() + 1), b),
            Mutation::Delete(i) => {
                if !v.is_empty() {
                    v.remove(i % n);
                }
            }
            Mutation::Truncate(i) => v.truncate(i % (v.len() + 1)),
            Mutation::DuplicateRange(i, len) => {
                let start = i % (v.len() + 1);
                let end = (start + len).min(v.len());
                let copy = v[start..end].to_vec();
                v.splice(start..start, copy);
            }
        }
    }
    v
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 256,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..1024)) {
        feed(&bytes);
    }

    #[test]
    fn mutated_data_files_never_panic(m in proptest::collection::vec(mutation(), 1..6)) {
        feed(&mutate(&samples().data, &m));
    }

    #[test]
    fn mutated_dumps_never_panic(m in proptest::collection::vec(mutation(), 1..6)) {
        feed(&mutate(&samples().dump, &m));
    }

    /// The dumps the reader or the state check refuses, mutated: still no panic.
    #[test]
    fn mutated_refused_dumps_never_panic(
        k in 0..bad_dumps::REFUSED_BY_READER.len() + bad_dumps::REFUSED_AS_STATE.len(),
        m in proptest::collection::vec(mutation(), 1..6),
    ) {
        let all = bad_dumps::REFUSED_BY_READER.iter().chain(bad_dumps::REFUSED_AS_STATE);
        let (_, tail, _) = all.clone().nth(k).unwrap();
        let base = format!("{}{tail}", bad_dumps::HEAD).into_bytes();
        feed(&base);
        feed(&mutate(&base, &m));
    }

    #[test]
    fn mutated_contact_dumps_never_panic(m in proptest::collection::vec(mutation(), 1..6)) {
        feed(&mutate(&samples().contacts, &m));
    }

    #[test]
    fn mutated_toml_never_panics(m in proptest::collection::vec(mutation(), 1..6)) {
        feed(&mutate(&samples().toml, &m));
    }

    #[test]
    fn mutated_checkpoints_never_panic(m in proptest::collection::vec(mutation(), 1..6)) {
        let bytes = mutate(&samples().ckpt, &m);
        // a checkpoint that still decodes must be the original (the CRC guards it)
        if let Ok(c) = checkpoint::decode::<[f64; 3], [f64; 3]>(&bytes) {
            prop_assert_eq!(checkpoint::encode(&c).unwrap(), samples().ckpt.clone());
        }
        feed(&bytes);
    }

    #[test]
    fn mutated_vtu_and_pvd_never_panic(m in proptest::collection::vec(mutation(), 1..6)) {
        feed(&mutate(&samples().vtu, &m));
        feed(&mutate(&samples().pvd, &m));
    }
}

#[test]
fn samples_are_valid() {
    let s = samples();
    assert!(LammpsData::parse(std::str::from_utf8(&s.data).unwrap()).is_ok());
    assert_eq!(
        parse_dump(std::str::from_utf8(&s.dump).unwrap())
            .unwrap()
            .len(),
        2
    );
    let contacts = parse_contact_dump(std::str::from_utf8(&s.contacts).unwrap()).unwrap();
    assert_eq!(contacts.len(), 2);
    assert_eq!(
        contacts[1].to_contact_list(&state().grains).unwrap(),
        contact_list()
    );
    assert!(Config::from_toml_str(std::str::from_utf8(&s.toml).unwrap()).is_ok());
    assert!(checkpoint::decode::<[f64; 3], [f64; 3]>(&s.ckpt).is_ok());
    assert_eq!(read_vtu(s.vtu.as_slice()).unwrap(), state().grains);
    assert_eq!(
        parse_pvd(std::str::from_utf8(&s.pvd).unwrap())
            .unwrap()
            .len(),
        2
    );
}
