//! Helpers shared by the engine-level integration tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use dem_core::{Domain, NeighborError, NeighborFinder, PairList, Vec3};

/// Every pair within `R_i + R_j + skin` (minimum image), by testing all pairs: the
/// simplest correct finder, so these tests do not depend on dem-neighbor's schemes.
#[derive(Debug, Default)]
pub struct AllPairs;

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

/// One frame of a LAMMPS dump with columns
/// `id type radius mass x y z vx vy vz omegax omegay omegaz fx fy fz tqx tqy tqz`.
#[derive(Debug, Clone)]
pub struct Frame {
    pub step: u64,
    /// Rows sorted by id; 19 numbers each.
    pub rows: Vec<[f64; 19]>,
}

pub fn read_dump(path: &std::path::Path) -> Vec<Frame> {
    let text = std::fs::read_to_string(path).expect("reference dump is readable");
    let mut lines = text.lines();
    let mut frames = Vec::new();
    while let Some(line) = lines.next() {
        if line.starts_with("ITEM: TIMESTEP") {
            let step: u64 = lines.next().unwrap().trim().parse().unwrap();
            assert!(lines.next().unwrap().starts_with("ITEM: NUMBER OF ATOMS"));
            let n: usize = lines.next().unwrap().trim().parse().unwrap();
            for _ in 0..4 {
                lines.next();
            }
            let header = lines.next().unwrap();
            assert!(header.starts_with("ITEM: ATOMS id type radius mass x y z vx vy vz"));
            let mut rows = Vec::with_capacity(n);
            for _ in 0..n {
                let values: Vec<f64> = lines
                    .next()
                    .unwrap()
                    .split_whitespace()
                    .map(|v| v.parse().unwrap())
                    .collect();
                let mut row = [0.0; 19];
                row.copy_from_slice(&values[..19]);
                rows.push(row);
            }
            rows.sort_by(|a, b| a[0].partial_cmp(&b[0]).unwrap());
            frames.push(Frame { step, rows });
        }
    }
    frames
}

pub fn data_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{EngineSettings, Grain, Grains, Powder, Simulation};

/// The engine with the paper's laws and the all-pairs finder.
pub type PaperSim = Simulation<HertzMindlin, HertzWall, AllPairs>;

/// A small deterministic generator (SplitMix64), so clusters depend only on the seed.
pub struct SplitMix(pub u64);

impl SplitMix {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    pub fn unit_vector(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            );
            let n = v.norm();
            if n > 1e-3 && n <= 1.0 {
                return v / n;
            }
        }
    }
}

/// A dense cluster of `n` grains of the paper's types `1..=max_type`: each new grain is
/// placed touching a random earlier one with an overlap up to `max_overlap` times the
/// smaller radius, and rejected if it overlaps any other grain by more than that.
/// Velocities uniform in `[−speed, speed]³`, spins in `[−spin, spin]³`.
pub fn dense_cluster(
    seed: u64,
    n: usize,
    max_type: u32,
    max_overlap: f64,
    speed: f64,
    spin: f64,
    centre: Vec3,
) -> Grains {
    let powder = Powder::paper();
    let mut rng = SplitMix(seed);
    let mut list: Vec<Grain> = Vec::with_capacity(n);
    let mut attempts = 0;
    while list.len() < n && attempts < 200 * n {
        attempts += 1;
        let t = 1 + (rng.next_u64() % u64::from(max_type)) as u32;
        let ty = powder.by_id(t).expect("type exists");
        let radius = ty.radius();
        let position = if list.is_empty() {
            centre
        } else {
            let anchor = list[(rng.next_u64() % list.len() as u64) as usize];
            let overlap = rng.uniform() * max_overlap * radius.min(anchor.radius);
            anchor.position + rng.unit_vector() * (anchor.radius + radius - overlap)
        };
        let ok = list.iter().all(|o| {
            let limit = max_overlap * radius.min(o.radius);
            (o.position - position).norm() > o.radius + radius - limit
        });
        if !ok {
            continue;
        }
        let velocity = Vec3::new(
            rng.range(-speed, speed),
            rng.range(-speed, speed),
            rng.range(-speed, speed),
        );
        let spin_v = Vec3::new(
            rng.range(-spin, spin),
            rng.range(-spin, spin),
            rng.range(-spin, spin),
        );
        list.push(Grain {
            id: list.len() as u64 + 1,
            grain_type: t,
            radius,
            mass: ty.mass,
            position,
            velocity,
            spin: spin_v,
        });
    }
    Grains::from_grains(&list)
}

/// The paper's laws with no global damping (for conservation tests).
pub fn undamped_settings(skin: f64) -> EngineSettings {
    EngineSettings {
        time_step: 1e-5,
        global_damping: 0.0,
        skin,
        reorder_every: 0,
        ..Default::default()
    }
}

/// The engine with the paper's laws, recording full pair-force details (the tests
/// inspect normal and tangential parts and the sliding flag).
pub fn paper_sim(grains: Grains, domain: Domain, settings: EngineSettings) -> PaperSim {
    let mut sim = Simulation::new(
        grains,
        domain,
        HertzMindlin::paper(),
        HertzWall::paper(),
        AllPairs,
        settings,
    )
    .expect("valid test system");
    sim.set_record_details(true);
    sim
}

/// Largest relative deviation between two grain states matched by id, per 3-vector,
/// relative to `scale` (a typical magnitude of that quantity).
pub fn max_state_deviation(a: &Grains, b: &Grains) -> f64 {
    let index_b: std::collections::HashMap<u64, usize> =
        b.id.iter().enumerate().map(|(k, &id)| (id, k)).collect();
    let mut worst = 0.0_f64;
    let vel_scale = a.velocity.iter().map(|v| v.norm()).fold(1e-300, f64::max);
    let spin_scale = a.spin.iter().map(|v| v.norm()).fold(1e-300, f64::max);
    for i in 0..a.len() {
        let j = index_b[&a.id[i]];
        let dx = (a.position[i] - b.position[j]).norm() / a.radius[i];
        let dv = (a.velocity[i] - b.velocity[j]).norm() / vel_scale;
        let dw = (a.spin[i] - b.spin[j]).norm() / spin_scale;
        worst = worst.max(dx).max(dv).max(dw);
    }
    worst
}

/// The paper's powder cut to its types 1–6, weight fractions renormalised (small test
/// systems: type 7, of diameter 21, needs a box of several times that).
pub fn powder_six_types() -> Powder {
    let mut powder = Powder::paper();
    powder.types.truncate(6);
    let total: f64 = powder.types.iter().map(|t| t.weight_fraction).sum();
    for t in powder.types.iter_mut() {
        t.weight_fraction /= total;
    }
    powder
}

/// The grains of [`powder_six_types`] for a shear cell of side `l` at volume fraction
/// `phi`, placed in unmixed slabs of types 1–6 along x (not relaxed).
pub fn slabs_six_types(l: f64, phi: f64) -> dem_core::Placement {
    let powder = powder_six_types();
    let placement = dem_core::SlabPlacement {
        type_order: (1..=6).collect(),
        ..Default::default()
    };
    placement
        .place(&powder, &powder.counts(l, phi), l)
        .expect("placement")
}

/// The small prepared packing used by several tests: the paper's types 1–6 (weights
/// renormalised) in a shear cell of side 16 at φ = 0.6 (about 400 grains), unmixed
/// slabs, shrunk and relaxed by the preparation protocol (jammed, P/k_n ~ 2e-3).
pub fn prepared_small() -> (Grains, Domain) {
    use dem_core::{PreparationSettings, prepare};
    let l = 16.0;
    let placed = slabs_six_types(l, 0.6);
    let mut sim = Simulation::new(
        placed.grains,
        placed.domain,
        HertzMindlin::paper(),
        HertzWall::paper(),
        dem_neighbor::CellList::new(),
        EngineSettings::default(),
    )
    .expect("valid system");
    let settings = PreparationSettings {
        shrink_steps: 10_000,
        ..Default::default()
    };
    prepare(&mut sim, l, &settings, &mut |_| {}).expect("preparation");
    (sim.grains().clone(), sim.domain().clone())
}

/// `f` run on a rayon pool of `threads` threads (the engine's team takes its size from
/// the pool it is stepped in).
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
        .install(f)
}
