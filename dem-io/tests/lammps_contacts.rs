//! Our contact dump against LAMMPS's per-contact output on the same state
//! (`bench/lammps/validation/contacts`, made by `in.contacts` there from
//! `bench/lammps/shear_ref.data`: 219 grains of types 1–6 in a 14³ shear cell, random
//! velocities and spins, 452 touching pairs, 50 wall contacts).
//!
//! Our side goes the way a study's `contacts` output does (`dem-study/src/output.rs`):
//! the engine's snapshot (`Simulation::with_snapshot`, pair forces evaluated again as
//! the study sets it) into [`ContactDumpWriter::write_frame`], and the text read back
//! with [`parse_contact_dump`]. LAMMPS's side: `compute pair/local dist fx fy fz p1 p2
//! p3 p10 p11 p12` with `property/local patom1 patom2` in `dump local` form (read with
//! our reader too), and the per-atom contact arrays of the two `fix wall/gran … contacts`.
//!
//! Column meanings (LAMMPS 29 Sep 2021, `pair_granular.cpp` `single()`, and
//! `fix_wall_gran.cpp`):
//! - pair/local `fx fy fz` = `del · F_n/r` with `del = x_i − x_j`: the normal force
//!   (damping included) on `patom1`, our `fnx fny fnz` when our `id1` is `patom1`;
//! - `p1 p2 p3` = `fs1 fs2 fs3`, the tangential force on `patom1` (our `ftx fty ftz`);
//! - `p10 p11 p12` = `delx dely delz` = `x_i − x_j` (minimum image), our `bx by bz`;
//! - `dist` = `|x_i − x_j|`, our `|b|` (and `R_i + R_j − overlap`);
//! - wall fix array `[2..4]`: the wall's total force on the grain, our normal plus
//!   tangential force (`n̂ = ±ẑ`, so z is the normal part, x and y the tangential one);
//!   `[5..7]`: the contact point, so `x − [5..7]` is our branch `(z − z_w) ẑ`.
//!
//! Both sign conventions are SPEC's (force on the first grain, branch from the second
//! to the first): a pair that LAMMPS lists as (j, i) is compared with our branch and
//! forces negated.
//!
//! Two states: step 0 (`run 0`, no history yet, so each pair's tangential force is its
//! damping part), every column compared for pairs and walls; and step 10, where the wall
//! contacts carry a tangential spring (compared in full) while for pairs only the
//! branch: LAMMPS's pair/local evaluates the pair law again at the end of the step with
//! the end-of-step velocities, whereas the step's force (and our dump) used the
//! half-step ones, so the damping parts differ by `η Δv` (printed, not asserted).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use approx::relative_eq;
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{
    Domain, EngineSettings, Grains, NeighborError, NeighborFinder, PairList, Simulation, Vec3,
    WallSide,
};
use dem_io::contact_dump::{
    ContactDumpWriter, ContactEntry, ContactFrame, SlidingRule, parse_contact_dump,
    read_contact_dump,
};
use dem_io::{Boundary, LammpsData};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Relative tolerance for every compared vector, against its length (and for `dist`).
/// Both codes evaluate the same formulas on the same doubles (at step 0: the data file's
/// positions and velocities, read to the bit by both), differing only in the order of
/// a few dozen floating-point operations per contact, which gives ~1e-15 relative; after
/// ten steps the trajectories have drifted apart by the different order of the force
/// sums, ~1e-13 (`dem-contact/tests/lammps_shear.rs` measures 1e-11 over 400 steps).
/// 1e-9 leaves room for that rounding only, not for another formula, sign or column.
const TOLERANCE: f64 = 1e-9;
const BOX: f64 = 14.0;
const WALL_SPEED: f64 = 5.0;
/// Table I masses by type (1–6), set exactly in LAMMPS by `common.in`.
const MASSES: [f64; 6] = [1.0, 2.504, 5.161, 4.12, 41.85, 48.16];

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../bench/lammps/validation/contacts")
}

/// Every pair within `R_i + R_j + skin` (minimum image), testing all pairs: these tests
/// should not depend on dem-neighbor's schemes (and dem-io does not depend on it).
struct AllPairs;

impl NeighborFinder for AllPairs {
    fn rebuild(
        &mut self,
        positions: &[Vec3],
        radii: &[f64],
        domain: &Domain,
        skin: f64,
        pairs: &mut PairList,
    ) -> Result<(), NeighborError> {
        pairs.clear();
        let n = positions.len();
        for i in 0..n {
            for j in i + 1..n {
                let d = domain.minimum_image(positions[i] - positions[j]);
                let cut = radii[i] + radii[j] + skin;
                if d.norm_squared() < cut * cut {
                    pairs.pairs.push([i as u32, j as u32]);
                }
            }
        }
        Ok(())
    }

    fn name(&self) -> &'static str {
        "all-pairs"
    }
}

/// The engine on `shear_ref.data` as `in.contacts` sets LAMMPS up (common.in's model).
fn simulation() -> Simulation<HertzMindlin, HertzWall, AllPairs> {
    let data = LammpsData::read_file_in(dir().join("../../shear_ref.data"), Boundary::shear_cell())
        .unwrap();
    let mut grains: Grains = data.to_grains();
    // the density column rounds the Table I mass; LAMMPS sets it back with `set type`
    for (m, t) in grains.mass.iter_mut().zip(&grains.grain_type) {
        *m = MASSES[*t as usize - 1];
    }
    let domain = Domain::shear_cell(BOX, BOX, BOX, Vec3::new(WALL_SPEED, 0.0, 0.0));
    let settings = EngineSettings {
        time_step: 1e-5,
        global_damping: 0.01,
        skin: 0.4,
        reorder_every: 0,
        ..Default::default()
    };
    let mut sim = Simulation::new(
        grains,
        domain,
        HertzMindlin::paper(),
        HertzWall::paper(),
        AllPairs,
        settings,
    )
    .unwrap();
    // as a study's stage does: contacts are evaluated again when a dump asks for them
    sim.set_keep_pair_forces(false);
    sim.setup().unwrap();
    sim
}

/// Our contact dump of the engine's current step, written and read back, and its text.
fn our_entries(sim: &Simulation<HertzMindlin, HertzWall, AllPairs>) -> (Vec<ContactEntry>, String) {
    let rule = SlidingRule::new(0.5, 0.5);
    let mut writer = ContactDumpWriter::new(Vec::new());
    sim.with_snapshot(|s| {
        writer
            .write_frame(s.step, s.time, s.contacts, s.grains, s.domain, &rule)
            .unwrap()
    });
    let text = String::from_utf8(writer.into_inner()).unwrap();
    let frames = parse_contact_dump(&text).unwrap();
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].step, sim.step_count());
    (frames[0].entries().unwrap(), text)
}

/// `|a − b| / |b|` (0 when both vanish), the measure the tolerance applies to.
fn rel(a: &Vec3, b: &Vec3) -> f64 {
    let scale = a.norm().max(b.norm());
    if scale > 0.0 {
        (a - b).norm() / scale
    } else {
        0.0
    }
}

/// The frame of `step` in LAMMPS's pair dump.
fn lammps_pairs(file: &str, step: u64) -> ContactFrame {
    read_contact_dump(dir().join(file))
        .unwrap()
        .into_iter()
        .find(|f| f.step == step)
        .expect("the dump holds the step")
}

/// Worst relative deviations over the pairs: dist, branch, normal force, tangential
/// force; and the number of pairs compared.
fn compare_pairs(ours: &[ContactEntry], theirs: &ContactFrame, forces: bool) -> ([f64; 4], usize) {
    let col = |name: &str| theirs.column(name).unwrap();
    let (p1, p2) = (col("c_pr[1]"), col("c_pr[2]"));
    let dist = col("c_pl[1]");
    let v3 = |a: &str, b: &str, c: &str| -> Vec<Vec3> {
        let (x, y, z) = (col(a), col(b), col(c));
        (0..x.len()).map(|k| Vec3::new(x[k], y[k], z[k])).collect()
    };
    let fnorm = v3("c_pl[2]", "c_pl[3]", "c_pl[4]");
    let ftan = v3("c_pl[5]", "c_pl[6]", "c_pl[7]");
    let branch = v3("c_pl[8]", "c_pl[9]", "c_pl[10]");

    let pairs: HashMap<(u64, u64), &ContactEntry> = ours
        .iter()
        .filter(|e| e.wall.is_none())
        .map(|e| ((e.id1, e.id2), e))
        .collect();
    assert_eq!(
        pairs.len(),
        theirs.len(),
        "the same number of touching pairs as LAMMPS's pair/local (cutoff radius)"
    );
    let mut worst = [0.0_f64; 4];
    for k in 0..theirs.len() {
        let (a, b) = (p1[k] as u64, p2[k] as u64);
        // LAMMPS's i may be our j: its vectors are then ours negated
        let (e, sign) = match (pairs.get(&(a, b)), pairs.get(&(b, a))) {
            (Some(e), _) => (*e, 1.0),
            (None, Some(e)) => (*e, -1.0),
            _ => panic!("LAMMPS's pair ({a}, {b}) is not in our contact dump"),
        };
        let d = e.branch.norm();
        assert!(
            relative_eq!(d, dist[k], max_relative = TOLERANCE),
            "pair ({a}, {b}) dist: ours {d} LAMMPS {}",
            dist[k]
        );
        // our overlap is R_i + R_j − |b|: consistent with the branch we write
        assert!(e.overlap > 0.0);
        worst[0] = worst[0].max((d - dist[k]).abs() / dist[k]);
        let mut checks = vec![("branch", e.branch * sign, branch[k], 1)];
        if forces {
            checks.push(("normal force", e.normal_force * sign, fnorm[k], 2));
            checks.push(("tangential force", e.tangential_force * sign, ftan[k], 3));
        }
        for (name, ours, lammps, q) in checks {
            let r = rel(&ours, &lammps);
            worst[q] = worst[q].max(r);
            assert!(
                r <= TOLERANCE,
                "pair ({a}, {b}) {name}: ours {ours:?} LAMMPS {lammps:?} (rel {r:e})"
            );
        }
        // our normal is the unit branch, the direction of LAMMPS's normal force
        let n = e.normal * sign;
        assert!(rel(&n, &(branch[k] / dist[k])) <= TOLERANCE);
    }
    (worst, theirs.len())
}

/// One wall contact of LAMMPS's per-atom wall arrays.
struct LammpsWall {
    id: u64,
    side: WallSide,
    force: Vec3,
    branch: Vec3,
}

/// The wall contacts at `step` in `walls.N.dump` (`id radius x y z f_wbot[1..8]
/// f_wtop[1..8]`; `[1]` is 1 for a touching grain).
fn lammps_walls(file: &str, step: u64) -> Vec<LammpsWall> {
    let text = std::fs::read_to_string(dir().join(file)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        assert_eq!(lines[k], "ITEM: TIMESTEP");
        let this: u64 = lines[k + 1].trim().parse().unwrap();
        let n: usize = lines[k + 3].trim().parse().unwrap();
        assert!(lines[k + 8].starts_with("ITEM: ATOMS id radius x y z f_wbot[1]"));
        if this == step {
            for l in &lines[k + 9..k + 9 + n] {
                let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
                let x = Vec3::new(v[2], v[3], v[4]);
                for (side, at) in [(WallSide::Bottom, 5), (WallSide::Top, 13)] {
                    if v[at] == 1.0 {
                        out.push(LammpsWall {
                            id: v[0] as u64,
                            side,
                            force: Vec3::new(v[at + 1], v[at + 2], v[at + 3]),
                            branch: x - Vec3::new(v[at + 4], v[at + 5], v[at + 6]),
                        });
                    }
                }
            }
        }
        k += 9 + n;
    }
    out
}

/// Worst relative deviations over the wall contacts: branch, normal force (z),
/// tangential force (x, y; against the whole force's length, the tangential part being
/// zero at step 0); and the number compared.
fn compare_walls(ours: &[ContactEntry], theirs: &[LammpsWall]) -> ([f64; 3], usize) {
    let walls: HashMap<(u64, bool), &ContactEntry> = ours
        .iter()
        .filter_map(|e| e.wall.map(|w| ((e.id1, w == WallSide::Top), e)))
        .collect();
    assert_eq!(
        walls.len(),
        theirs.len(),
        "the same wall contacts as LAMMPS"
    );
    let mut worst = [0.0_f64; 3];
    for w in theirs {
        let e = walls
            .get(&(w.id, w.side == WallSide::Top))
            .unwrap_or_else(|| panic!("LAMMPS's wall contact {} {:?} is not ours", w.id, w.side));
        assert_eq!(e.id2, 0);
        let normal = match w.side {
            WallSide::Bottom => Vec3::z(),
            WallSide::Top => -Vec3::z(),
        };
        assert_eq!(e.normal, normal);
        // the normal and tangential parts are exactly along and across ẑ
        assert_eq!((e.normal_force.x, e.normal_force.y), (0.0, 0.0));
        assert_eq!(e.tangential_force.z, 0.0);
        let scale = w.force.norm();
        let f = e.normal_force + e.tangential_force;
        let parts = [
            rel(&e.branch, &w.branch),
            (f.z - w.force.z).abs() / scale,
            (f - w.force).xy().norm() / scale,
        ];
        for (q, r) in parts.into_iter().enumerate() {
            worst[q] = worst[q].max(r);
        }
        assert!(
            parts.iter().all(|r| *r <= TOLERANCE),
            "wall contact {} {:?}: ours branch {:?} force {f:?}, LAMMPS branch {:?} force {:?} \
             (rel {parts:?})",
            w.id,
            w.side,
            e.branch,
            w.branch,
            w.force
        );
    }
    (worst, theirs.len())
}

#[test]
fn contact_dump_matches_lammps_pair_local_at_setup() {
    let sim = simulation();
    let (ours, text) = our_entries(&sim);
    // kept for bench/lammps/validation/contacts/ovito_check.py (OVITO reads our file)
    let kept = Path::new(env!("CARGO_TARGET_TMPDIR")).join("lammps_contacts.0.dump");
    std::fs::write(&kept, text).unwrap();
    eprintln!(
        "lammps-contacts: our step-0 contact dump written to {}",
        kept.display()
    );
    let (pw, np) = compare_pairs(&ours, &lammps_pairs("pairs.0.dump", 0), true);
    let (ww, nw) = compare_walls(&ours, &lammps_walls("walls.0.dump", 0));
    // the state is meant to exercise every column: many pairs and both walls, and
    // tangential forces (damping, no history yet) on the pairs
    assert!(np > 400 && nw > 40, "{np} pairs, {nw} wall contacts");
    assert!(ours.iter().any(|e| e.wall == Some(WallSide::Top)));
    // most pairs have a tangential (damping) force; the others have a damping force
    // above mu|F_n| and no stored spring, which both codes set to zero
    let zero_ft = ours
        .iter()
        .filter(|e| e.wall.is_none() && e.tangential_force.norm() == 0.0)
        .count();
    assert!(
        zero_ft < np / 10,
        "{zero_ft} pairs without a tangential force"
    );
    eprintln!(
        "lammps-contacts step 0: {np} pairs ({zero_ft} with F_t = 0), {nw} wall contacts; worst \
         relative deviation: pair dist {:.3e}, branch {:.3e}, normal force {:.3e}, tangential force {:.3e}; \
         wall branch {:.3e}, normal force {:.3e}, tangential force {:.3e}",
        pw[0], pw[1], pw[2], pw[3], ww[0], ww[1], ww[2]
    );
}

#[test]
fn contact_dump_matches_lammps_after_ten_steps() {
    let mut sim = simulation();
    sim.run(10).unwrap();
    let (ours, _) = our_entries(&sim);
    let (pw, np) = compare_pairs(&ours, &lammps_pairs("pairs.10.dump", 10), false);
    let walls = lammps_walls("walls.10.dump", 10);
    let (ww, nw) = compare_walls(&ours, &walls);
    // the walls' tangential spring has built up: the check of the x, y columns bites
    assert!(walls.iter().all(|w| w.force.xy().norm() > 0.0));

    // pair forces: LAMMPS's pair/local re-evaluates with end-of-step velocities (see the
    // module docs); how far that is from the applied force is printed for the README
    let theirs = lammps_pairs("pairs.10.dump", 10);
    let col = |name: &str| theirs.column(name).unwrap();
    let (p1, p2) = (col("c_pr[1]"), col("c_pr[2]"));
    let force: HashMap<(u64, u64), Vec3> = ours
        .iter()
        .filter(|e| e.wall.is_none())
        .map(|e| ((e.id1, e.id2), e.normal_force + e.tangential_force))
        .collect();
    let mut worst_force = 0.0_f64;
    for k in 0..theirs.len() {
        let (a, b) = (p1[k] as u64, p2[k] as u64);
        let lammps = Vec3::new(col("c_pl[2]")[k], col("c_pl[3]")[k], col("c_pl[4]")[k])
            + Vec3::new(col("c_pl[5]")[k], col("c_pl[6]")[k], col("c_pl[7]")[k]);
        let ours = match (force.get(&(a, b)), force.get(&(b, a))) {
            (Some(f), _) => *f,
            (None, Some(f)) => -*f,
            _ => unreachable!("compare_pairs matched every pair"),
        };
        worst_force = worst_force.max(rel(&ours, &lammps));
    }
    eprintln!(
        "lammps-contacts step 10: {np} pairs, {nw} wall contacts; worst relative deviation: \
         pair dist {:.3e}, branch {:.3e}; wall branch {:.3e}, normal force {:.3e}, tangential \
         force {:.3e}; pair total force against pair/local's end-of-step evaluation {:.3e} \
         (not asserted)",
        pw[0], pw[1], ww[0], ww[1], ww[2], worst_force
    );
}
