//! The three examples in `examples/`, run (not only compiled) on small systems: each
//! example's `main` delegates to a public function that these tests call through the
//! example's own source file.

#[allow(dead_code)]
#[path = "../examples/custom_law.rs"]
mod custom_law;

#[allow(dead_code)]
#[path = "../examples/analyze_dump.rs"]
mod analyze_dump;

#[allow(dead_code)]
#[path = "../examples/langevin.rs"]
mod langevin;

use approx::assert_relative_eq;
use dem_analysis::Weighting;
use dem_core::{Grain, Grains, PairGeometry, PairLaw, StepInfo, Vec3};
use dem_io::Boundary;
use dem_io::dump::DumpWriter;
use std::path::{Path, PathBuf};

/// A fresh folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("dem-cli-examples-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Two unit grains touching along `normal` with overlap `overlap`, `v_ij` as given.
fn contact(normal: Vec3, overlap: f64, relative_velocity: Vec3) -> PairGeometry {
    PairGeometry {
        normal,
        distance: 1.0 - overlap,
        overlap,
        radius_i: 0.5,
        radius_j: 0.5,
        mass_i: 1.0,
        mass_j: 1.0,
        relative_velocity,
        spin_i: Vec3::zeros(),
        spin_j: Vec3::zeros(),
    }
}

#[test]
fn custom_law_is_a_spring_dashpot_with_a_coulomb_cap() {
    let law = custom_law::LinearSpringDashpot::example();
    let n = Vec3::z();
    let step = StepInfo {
        dt: 1e-5,
        advance_history: true,
    };
    // at rest: F_n = k δ n̂, repulsive (along n̂, from j to i), no tangential force
    let mut xi = custom_law::Spring::default();
    let f = law.force(&contact(n, 1e-3, Vec3::zeros()), &mut xi, &step);
    assert_relative_eq!(f.normal, n * law.stiffness * 1e-3, max_relative = 1e-12);
    assert_eq!(f.tangential, Vec3::zeros());
    assert!(!f.sliding);
    // approaching (v_n < 0) pushes harder: the dashpot opposes the motion
    let f = law.force(&contact(n, 1e-3, -n * 0.1), &mut xi, &step);
    assert_relative_eq!(
        f.normal.z,
        law.stiffness * 1e-3 + law.damping * 0.1,
        max_relative = 1e-12
    );
    // sliding along x: the spring grows against the motion until μ |F_n| caps it
    let mut xi = custom_law::Spring::default();
    let slide = contact(n, 1e-3, Vec3::x() * 1.0);
    let mut last = law.force(&slide, &mut xi, &step);
    assert!(last.tangential.x < 0.0, "{:?}", last.tangential);
    for _ in 0..200 {
        last = law.force(&slide, &mut xi, &step);
        assert!(last.tangential.norm() <= law.friction * last.normal.norm() * (1.0 + 1e-12));
    }
    assert!(last.sliding, "200 steps of 1e-5 at v_t = 1 exceed the cap");
    assert_relative_eq!(
        last.tangential.norm(),
        law.friction * last.normal.norm(),
        max_relative = 1e-12
    );
    // the torques of a tangential force act on both grains the same way (equal radii)
    assert_relative_eq!(last.torque_i, last.torque_j, max_relative = 1e-12);
}

/// The rows of a series file (comment lines skipped).
fn read_rows<T: serde::de::DeserializeOwned>(path: &Path) -> Vec<T> {
    csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_path(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .deserialize()
        .collect::<Result<Vec<T>, _>>()
        .unwrap()
}

#[test]
fn custom_law_example_prepares_shears_and_resumes_bitwise() {
    let dir = scratch("custom-law");
    let config = custom_law::study(10.0).unwrap();
    let whole = dir.join("whole");
    let start = std::time::Instant::now();
    let outcome = custom_law::run(&config, &whole, &dem_study::RunOptions::default()).unwrap();
    assert_eq!(outcome, dem_study::Outcome::Finished);
    eprintln!("custom_law: {:.1} s", start.elapsed().as_secs_f64());

    // the same study stopped three times (in the preparation, the shear and the
    // relaxation: stops fall on the sync steps, multiples of 250) and resumed each time
    let parts = dir.join("parts");
    let mut stops = 0;
    loop {
        let options = dem_study::RunOptions {
            stop_after: Some(1000),
            ..Default::default()
        };
        match custom_law::run(&config, &parts, &options).unwrap() {
            dem_study::Outcome::Stopped => stops += 1,
            dem_study::Outcome::Finished => break,
        }
        assert!(stops < 50, "the run does not progress");
    }
    assert!(stops >= 2, "{stops} stops");
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(parts.join("run.json")).unwrap()).unwrap();
    let last = info["shear_steps"].as_u64().unwrap() + info["relax_steps"].as_u64().unwrap();
    for f in [
        "prepared.dem",
        "thermo.csv",
        "mixing.csv",
        "profiles.csv",
        "relax.csv",
        &format!("checkpoints/ckpt-{last:012}.dem"),
    ] {
        let a = std::fs::read(whole.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        let b = std::fs::read(parts.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(
            a == b,
            "{f} differs between the run in one go and the resumed run"
        );
    }

    // the physics of the linear law's run
    let prep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("prepare.json")).unwrap())
            .unwrap();
    assert_eq!(prep["converged"], true, "{prep}");
    let grains = prep["grains"].as_u64().unwrap() as usize;
    assert!(grains > 20, "{grains} grains");
    let rows: Vec<dem_analysis::ThermoRow> = read_rows(&whole.join("thermo.csv"));
    assert!(rows.len() >= 3, "{} rows", rows.len());
    let scales = dem_study::Scales::of_config(&config);
    let (first, last) = (&rows[0], &rows[rows.len() - 1]);
    // the strain follows the wall: γ = γ̇ t (to the round-off of one product)
    assert_relative_eq!(
        last.strain,
        scales.strain_rate * last.time,
        max_relative = 1e-12
    );
    // the shear ran its ceil(γ / (γ̇ δt)) steps (the clock sums δt: a few ulps)
    assert!(
        last.strain >= config.shear.strain * (1.0 - 1e-9),
        "{last:?}"
    );
    for r in &rows {
        // a jammed packing under the walls: compressive, in contact, finite
        assert!(r.P_kn.is_finite() && r.P_kn > 0.0, "{r:?}");
        assert!(r.contacts > grains / 2, "{r:?}");
        assert!(r.wall_contacts > 0, "{r:?}");
        assert!(r.ke_trans.is_finite() && r.ke_rot.is_finite(), "{r:?}");
    }
    // once sheared, the top wall drags the material along +x: τ = −σ_xz > 0, and it
    // exceeds what was left over from the preparation
    assert!(last.shear_stress_kn() > 0.0, "{last:?}");
    assert!(
        last.shear_stress_kn() > first.shear_stress_kn().abs(),
        "{first:?}\n{last:?}"
    );
    assert!(whole.join("summary.json").is_file());
    assert!(whole.join("plots/stress.png").is_file());
}

/// A cubic lattice of `k³` grains of radius 0.4 with spacing `l / k` in a shear cell of
/// side `l`, in simple shear `v_x = rate · z`; `type_of(ix, iy, iz)` is 1 or 2, of
/// masses 1 and 3.
fn lattice(l: f64, k: usize, rate: f64, type_of: impl Fn(usize, usize, usize) -> u32) -> Grains {
    let a = l / k as f64;
    let mut list = Vec::new();
    for ix in 0..k {
        for iy in 0..k {
            for iz in 0..k {
                let t = type_of(ix, iy, iz);
                let p = Vec3::new(ix as f64 + 0.5, iy as f64 + 0.5, iz as f64 + 0.5) * a;
                let mut g = Grain::at_rest(
                    list.len() as u64 + 1,
                    t,
                    0.4,
                    if t == 1 { 1.0 } else { 3.0 },
                    p,
                );
                g.velocity = Vec3::new(rate * p.z, 0.0, 0.0);
                list.push(g);
            }
        }
    }
    Grains::from_grains(&list)
}

/// Writes `grains` as a two-frame dump (the first frame scrambled, to check that the
/// last is read) and returns its path.
fn write_dump(dir: &Path, grains: &Grains, l: f64) -> PathBuf {
    let domain = Boundary::shear_cell().domain(Vec3::zeros(), Vec3::repeat(l));
    let mut first = grains.clone();
    for v in &mut first.velocity {
        *v = Vec3::zeros();
    }
    let mut dump = DumpWriter::new(Vec::new());
    dump.write_frame(0, 0.0, &first, &domain).unwrap();
    dump.write_frame(100, 0.5, grains, &domain).unwrap();
    let path = dir.join("dump.lammpstrj");
    std::fs::write(&path, dump.into_inner()).unwrap();
    path
}

#[test]
fn analyze_dump_example_measures_mixing_and_local_strain_rate() {
    let dir = scratch("analyze");
    let (l, k, rate) = (12.0, 8, 0.05);
    // segregated: type 1 in the bottom half, type 2 (three times heavier) in the top
    let segregated = lattice(l, k, rate, |_, _, iz| if iz < k / 2 { 1 } else { 2 });
    let path = write_dump(&dir, &segregated, l);
    let out = analyze_dump::analyze(&path, 6.0).unwrap();
    assert_eq!(out.step, 100, "the last frame");
    assert_eq!(out.grains, k * k * k);
    assert_eq!(out.cube_side, 6.0);
    let weightings: Vec<Weighting> = out.planes.iter().map(|(w, _)| *w).collect();
    assert_eq!(weightings, [Weighting::Mass, Weighting::Number]);
    for (weighting, planes) in &out.planes {
        // two planes of 2 × 2 cubes, each cube holding 4³ grains
        let z: Vec<f64> = planes.iter().map(|p| p.plane_z).collect();
        assert_eq!(z, [0.0, 6.0], "{weighting:?}");
        for p in planes {
            assert_eq!((p.cubes, p.empty_cubes), (4, 0), "{p:?}");
            // v_x = γ̇ z: every grain's v_x / z is γ̇
            assert_relative_eq!(p.local_strain_rate.unwrap(), rate, max_relative = 1e-12);
            // a dump has no contacts
            assert_eq!(p.coordination, None);
        }
        // δΘ = (1/N_type) Σ_s |ρ_loc,s/ρ_loc − ρ_s/ρ| with one type per plane:
        // by number the global fractions are 1/2, 1/2; by mass 1/4, 3/4
        let expected = match weighting {
            Weighting::Mass => [0.75, 0.25],
            Weighting::Number => [0.5, 0.5],
        };
        for (p, e) in planes.iter().zip(expected) {
            assert_relative_eq!(p.delta_theta.unwrap(), e, max_relative = 1e-12);
        }
    }

    // mixed: a checkerboard of the two types gives every cube the global composition
    let mixed = lattice(l, k, rate, |ix, iy, iz| 1 + ((ix + iy + iz) % 2) as u32);
    let path = write_dump(&dir, &mixed, l);
    let out = analyze_dump::analyze(&path, 6.0).unwrap();
    for (_, planes) in &out.planes {
        for p in planes {
            assert!(p.delta_theta.unwrap().abs() < 1e-12, "{p:?}");
        }
    }

    // a cube longer than the box is an error, not a panic
    assert!(analyze_dump::analyze(&path, 13.0).is_err());
    // and so is a missing file, naming it
    let missing = dir.join("missing.lammpstrj");
    let err = analyze_dump::analyze(&missing, 6.0).unwrap_err();
    assert!(err.to_string().contains("missing.lammpstrj"), "{err}");
}

/// The Langevin hook alone, on a gas whose grains never touch in a periodic box: after
/// many relaxation times each velocity is a sample of the bath, `⟨m v_α²⟩ = k_B T`
/// (3000 samples: a relative spread of `sqrt(2/3000)` ≈ 2.6%, so 10% is four of
/// them), with no mean flow; and the random numbers follow the grains' ids, not their
/// order.
#[test]
fn langevin_hook_holds_a_gas_at_the_bath_temperature() {
    use dem_contact::{HertzMindlin, HertzWall};
    use dem_core::{Domain, EngineSettings, Simulation};
    use dem_neighbor::HierarchicalGrid;
    let k = 10;
    let spacing = 5.0;
    let mut grains = Grains::new();
    for i in 0..k * k * k {
        let p = Vec3::new((i % k) as f64, ((i / k) % k) as f64, (i / (k * k)) as f64);
        let mass = 1.0 + (i % 3) as f64;
        grains.push(Grain::at_rest(
            i as u64 + 1,
            1,
            0.5,
            mass,
            (p + Vec3::repeat(0.5)) * spacing,
        ));
    }
    let domain = Domain::fully_periodic(Vec3::zeros(), Vec3::repeat(k as f64 * spacing));
    let settings = EngineSettings::default();
    let bath = langevin::ShearLangevin {
        temperature: 1e-3,
        friction_rate: 1.0 / (50.0 * settings.time_step),
        strain_rate: 0.0,
        bottom: 0.0,
        shear_steps: 0,
        seed: 7,
    };
    let engine = |grains: Grains| {
        Simulation::new(
            grains,
            domain.clone(),
            HertzMindlin::paper(),
            HertzWall::paper(),
            HierarchicalGrid::new(),
            settings,
        )
        .unwrap()
    };
    let mut sim = engine(grains.clone());
    let mut hook = bath;
    sim.run_with(1000, &mut hook).unwrap();
    assert_eq!(
        sim.contacts().pairs.len(),
        0,
        "the gas must stay collisionless"
    );
    let g = sim.grains();
    let n = g.len() as f64;
    let mut sum = Vec3::zeros();
    let mut momentum = Vec3::zeros();
    for i in 0..g.len() {
        sum += g.velocity[i].component_mul(&g.velocity[i]) * g.mass[i];
        momentum += g.velocity[i] * g.mass[i].sqrt();
    }
    let per_component = sum / n;
    for a in 0..3 {
        assert_relative_eq!(per_component[a], bath.temperature, max_relative = 0.1);
        // the mean of sqrt(m) v is 0 with a spread of sqrt(T / n)
        assert!(
            momentum[a].abs() / n < 4.0 * (bath.temperature / n).sqrt(),
            "{momentum:?}"
        );
    }
    // the same gas with its grains in reverse order draws the same numbers per grain
    let order: Vec<usize> = (0..grains.len()).rev().collect();
    let mut reversed = grains.clone();
    reversed.permute(&order).unwrap();
    let mut other = engine(reversed);
    let mut hook = bath;
    other.run_with(1000, &mut hook).unwrap();
    let by_id = |sim: &Simulation<HertzMindlin, HertzWall, HierarchicalGrid>| {
        let g = sim.grains();
        let mut v: Vec<(u64, [u64; 3])> = (0..g.len())
            .map(|i| (g.id[i], [0, 1, 2].map(|a| g.velocity[i][a].to_bits())))
            .collect();
        v.sort();
        v
    };
    assert_eq!(by_id(&sim), by_id(&other));
}

/// The Langevin example through the whole study: stopped and resumed, it writes the
/// files of the run in one go, bit for bit (the hook keeps no state). After nine
/// relaxation times of the bath the relaxed packing's kinetic energy per grain is of
/// the bath's order: below equipartition's `3/2 k_B T` (the contacts dissipate too;
/// one snapshot of the small study's grains is a noisy sample), above a quarter of it, where the bath's
/// friction alone (no noise) would leave e^-18 of the shear's 1e3 per grain.
#[test]
fn langevin_example_shears_and_resumes_bitwise() {
    let dir = scratch("langevin");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/small.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut config = dem_study::parse(&text, "small.toml", false).unwrap();
    config.shear.strain = 0.02;
    config.sampling.steady_window_strain = 0.01;
    config.shear.relax_steps = 3000;
    config.output.dump_interval = 0;
    // a bath far below the shear's kinetic energy (about 1e3 per grain at v_aff ≈ 120),
    // relaxing in 333 steps: the 3000 steps of the relaxation are 9 relaxation times
    let temperature = 10.0;
    let bath = langevin::ShearLangevin::for_study(
        &config,
        temperature,
        3e-3 / config.engine.settings.time_step,
        1,
    );
    let whole = dir.join("whole");
    let options = dem_study::RunOptions::default();
    let outcome = langevin::run(&config, bath, &whole, &options).unwrap();
    assert_eq!(outcome, dem_study::Outcome::Finished);
    let parts = dir.join("parts");
    let mut stops = 0;
    loop {
        let options = dem_study::RunOptions {
            stop_after: Some(1500),
            ..Default::default()
        };
        match langevin::run(&config, bath, &parts, &options).unwrap() {
            dem_study::Outcome::Stopped => stops += 1,
            dem_study::Outcome::Finished => break,
        }
        assert!(stops < 80, "the run does not progress");
    }
    assert!(stops >= 2, "{stops} stops");
    for f in ["thermo.csv", "mixing.csv", "relax.csv"] {
        let a = std::fs::read(whole.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        let b = std::fs::read(parts.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(
            a == b,
            "{f} differs between the run in one go and the resumed run"
        );
    }
    let prepared =
        dem_io::checkpoint::decode_state(&std::fs::read(whole.join("prepared.dem")).unwrap())
            .unwrap();
    assert_eq!(
        prepared.domain.lo.z, bath.bottom,
        "the bath's stream starts at the bottom wall"
    );
    let n = prepared.grains.len() as f64;
    let rows: Vec<dem_analysis::ThermoRow> = read_rows(&whole.join("relax.csv"));
    let last = rows.last().unwrap();
    let per_grain = last.ke_trans / n;
    eprintln!(
        "langevin: kinetic energy per grain {per_grain:e}, 3/2 k_B T = {:e}",
        1.5 * temperature
    );
    assert!(
        per_grain > 0.25 * 1.5 * temperature && per_grain < 1.5 * temperature * 1.2,
        "kinetic energy per grain {per_grain:e} for a bath at k_B T = {temperature:e}"
    );
}
