//! Walls driven along their normal (issue 23): a pressure-controlled top wall of mass M
//! against the analytic solutions it has (free fall under the pressure, the rest height
//! on one grain, energy conservation without dissipation), a prescribed velocity table,
//! and bitwise sameness of stepped and fused runs.

mod common;

use common::*;
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{
    Domain, EngineSettings, Grain, Grains, PressureControl, Simulation, Vec3, VelocityTable,
    WallDrive, WallSide,
};

const L: f64 = 2.0;
const HEIGHT: f64 = 3.0;

/// One grain of radius 0.5 and mass 1 at height `z` in an `L × L × HEIGHT` shear cell.
fn one_grain(z: f64, wall_damping: f64, settings: EngineSettings) -> PaperSimAll {
    let domain = Domain::shear_cell(L, L, HEIGHT, Vec3::zeros());
    let grains = Grains::from_grains(&[Grain::at_rest(1, 1, 0.5, 1.0, Vec3::new(1.0, 1.0, z))]);
    let wall = HertzWall {
        normal_damping: wall_damping,
        ..HertzWall::paper()
    };
    Simulation::new(
        grains,
        domain,
        HertzMindlin::paper(),
        wall,
        AllPairs,
        settings,
    )
    .expect("valid system")
}

type PaperSimAll = Simulation<HertzMindlin, HertzWall, AllPairs>;

fn top(sim: &PaperSimAll) -> dem_core::Wall {
    *sim.domain().wall(WallSide::Top).expect("a top wall")
}

fn pressure(pressure: f64, mass: f64, damping_rate: f64) -> WallDrive {
    WallDrive::Pressure(PressureControl {
        pressure,
        mass,
        damping_rate,
    })
}

/// With nothing touching it the wall falls under the constant load `P A` alone, and
/// velocity Verlet integrates a constant force exactly: `z = z_0 − (P A / 2M) t²` to
/// round-off (the tolerance: a few ulps of the height per step, 1e-12 relative).
#[test]
fn a_free_wall_falls_as_the_pressure_says() {
    let mut sim = one_grain(0.5, 50.0, EngineSettings::default());
    let (p, m) = (2.0e3, 10.0);
    sim.set_wall_drive(WallSide::Top, pressure(p, m, 0.0))
        .unwrap();
    let steps = 2000;
    sim.run(steps).unwrap();
    let t = steps as f64 * sim.settings().time_step;
    let a = p * L * L / m;
    let expected = HEIGHT - 0.5 * a * t * t;
    let wall = top(&sim);
    assert!(
        (wall.z - expected).abs() < 1e-12 * HEIGHT,
        "z = {}, expected {expected}",
        wall.z
    );
    assert!((wall.velocity.z + a * t).abs() < 1e-10 * a * t);
    // the box follows the wall
    assert_eq!(sim.domain().hi.z, wall.z);
    // and a damped wall tends to its terminal speed −P A / (M γ)
    let mut damped = one_grain(0.5, 50.0, EngineSettings::default());
    let gamma = 2000.0;
    damped
        .set_wall_drive(WallSide::Top, pressure(p, m, gamma))
        .unwrap();
    damped.run(2000).unwrap();
    let terminal = -a / gamma;
    let v = top(&damped).velocity.z;
    // after 40 relaxation times the transient is e^-40, and the half kicks solve the
    // damped motion under a constant load exactly: the terminal speed to round-off
    assert!(
        (v - terminal).abs() < 1e-12 * terminal.abs(),
        "{v} vs {terminal}"
    );
}

/// One grain between the fixed bottom wall and a pressure wall comes to rest where
/// both Hertz wall contacts carry `F = P A`: `F = k_n sqrt(R) δ^{3/2}`, so the wall
/// rests at `z = 2R − 2δ` with `δ = (F / (k_n sqrt R))^{2/3}`. Checked to 1e-9 of R:
/// the damped approach has decayed far below that after the run. (The grain's own
/// vibration between the walls is damped by the wall contacts' γ_w alone: with the
/// paper's 50 it decays over tens of time units, so this test damps it with 5000.)
#[test]
fn a_pressure_wall_rests_on_one_grain_at_the_hertz_height() {
    let mut sim = one_grain(0.5, 5000.0, EngineSettings::default());
    let (r, kn): (f64, f64) = (0.5, 17e6);
    // the wall starts just touching the grain
    let mut domain = sim.domain().clone();
    domain.hi.z = 1.0;
    domain.walls[1].z = 1.0;
    sim.set_domain(domain).unwrap();
    let force = 400.0;
    let p = force / (L * L);
    sim.set_wall_drive(WallSide::Top, pressure(p, 10.0, 300.0))
        .unwrap();
    sim.run(60_000).unwrap();
    let delta = (force / (kn * r.sqrt())).powf(2.0 / 3.0);
    let expected = 2.0 * r - 2.0 * delta;
    let wall = top(&sim);
    assert!(
        (wall.z - expected).abs() < 1e-9 * r,
        "wall at {}, Hertz {expected} (delta = {delta})",
        wall.z
    );
    let g = sim.grains();
    assert!((g.position[0].z - (r - delta)).abs() < 1e-9 * r);
}

/// Without any dissipation (no wall damping, no global damping, no wall dashpot) the
/// wall, the grain and the load conserve `E = ½Mv_w² + ½mv² + U_bottom + U_top + P A z_w`
/// (`U = (2/5) k_n sqrt(R) δ^{5/2}` per Hertz wall contact): velocity Verlet keeps it
/// within O(δt²), so halving δt quarters the largest error (between 3 and 5 times
/// smaller, for the round-off on top), and at δt = 1e-5 it stays below 1e-5 of the
/// energy exchanged.
#[test]
fn a_pressure_wall_on_an_elastic_grain_conserves_energy() {
    let worst_error = |time_step: f64| {
        let settings = EngineSettings {
            global_damping: 0.0,
            time_step,
            ..EngineSettings::default()
        };
        let mut sim = one_grain(0.5, 0.0, settings);
        let mut domain = sim.domain().clone();
        domain.hi.z = 1.0;
        domain.walls[1].z = 1.0;
        sim.set_domain(domain).unwrap();
        let (r, kn, m, p): (f64, f64, f64, f64) = (0.5, 17e6, 10.0, 100.0);
        sim.set_wall_drive(WallSide::Top, pressure(p, m, 0.0))
            .unwrap();
        let energy = |sim: &PaperSimAll| {
            let w = top(sim);
            let g = sim.grains();
            let z = g.position[0].z;
            let u = |delta: f64| {
                if delta > 0.0 {
                    0.4 * kn * r.sqrt() * delta.powf(2.5)
                } else {
                    0.0
                }
            };
            0.5 * m * w.velocity.z.powi(2)
                + 0.5 * g.mass[0] * g.velocity[0].norm_squared()
                + u(r - z)
                + u(r - (w.z - z))
                + p * L * L * w.z
        };
        let e0 = energy(&sim);
        let (mut worst, mut exchanged): (f64, f64) = (0.0, 0.0);
        let every = (1e-3 / time_step).round() as u64;
        for _ in 0..100 {
            sim.run(every).unwrap();
            worst = worst.max((energy(&sim) - e0).abs());
            exchanged = exchanged.max(0.5 * m * top(&sim).velocity.z.powi(2));
        }
        assert!(exchanged > 1e-3, "the wall must move: {exchanged}");
        worst / exchanged
    };
    let coarse = worst_error(1e-5);
    let fine = worst_error(5e-6);
    assert!(coarse < 1e-5, "relative energy error {coarse}");
    let ratio = coarse / fine;
    assert!(
        (3.0..5.0).contains(&ratio),
        "error ratio {ratio} ({coarse} / {fine})"
    );
}

/// A velocity table moves the wall by the exact integral of its piecewise-linear
/// velocity, and the wall's velocity is the table's at the engine's time.
#[test]
fn a_velocity_table_moves_the_wall_by_its_integral() {
    let mut sim = one_grain(0.5, 50.0, EngineSettings::default());
    let table = VelocityTable {
        points: vec![(0.0, 0.0), (0.01, -10.0), (0.02, -10.0)],
    };
    sim.set_wall_drive(WallSide::Top, WallDrive::Velocity(table.clone()))
        .unwrap();
    sim.run(3000).unwrap();
    // 0.05 over the ramp, 0.1 flat, then 0.01 at -10 beyond the table's end
    let expected = HEIGHT - 0.05 - 0.1 - 0.1;
    let wall = top(&sim);
    assert!(
        (wall.z - expected).abs() < 1e-12,
        "{} vs {expected}",
        wall.z
    );
    assert_eq!(wall.velocity.z, -10.0);
}

/// A pressure wall on a small packing: the stepped and the fused runs, and runs on 1
/// and 2 threads, give the same state bit for bit; bad drives are refused.
#[test]
fn a_pressure_wall_is_deterministic_and_checked() {
    let (grains, domain) = prepared_small();
    let lengths = domain.lengths();
    let run = |threads: usize, fused: bool| {
        on_threads(threads, || {
            let mut sim = paper_sim(grains.clone(), domain.clone(), EngineSettings::default());
            sim.set_wall_drive(WallSide::Top, pressure(2e-3 * 17e6, 100.0, 10.0))
                .unwrap();
            sim.set_wall_shear_velocity(WallSide::Top, 50.0, 0.0);
            if fused {
                sim.run(1500).unwrap();
            } else {
                for _ in 0..1500 {
                    sim.step().unwrap();
                }
            }
            (
                sim.grains().clone(),
                *sim.domain().wall(WallSide::Top).unwrap(),
            )
        })
    };
    let (a, wa) = run(1, true);
    let (b, wb) = run(2, true);
    let (c, wc) = run(1, false);
    assert_eq!(max_state_deviation(&a, &b), 0.0);
    assert_eq!(max_state_deviation(&a, &c), 0.0);
    assert_eq!(wa, wb);
    assert_eq!(wa, wc);
    assert!(wa.z != lengths.z, "the wall moved");
    let mut sim = paper_sim(grains, domain, EngineSettings::default());
    for bad in [
        pressure(-1.0, 1.0, 0.0),
        pressure(1.0, 0.0, 0.0),
        pressure(1.0, 1.0, f64::NAN),
        WallDrive::Velocity(VelocityTable { points: vec![] }),
        WallDrive::Velocity(VelocityTable {
            points: vec![(1.0, 0.0), (0.5, 1.0)],
        }),
    ] {
        assert!(
            sim.set_wall_drive(WallSide::Top, bad.clone()).is_err(),
            "{bad:?} must be refused"
        );
    }
}

/// The walls' loads balance the grains' momentum: velocity Verlet changes the total
/// momentum over a step by `(δt/2)(F_n + F_{n+1})` summed over the grains, and the
/// pair forces cancel in that sum (Newton's third law, to round-off), so over a window
/// of a sheared packing `ΔP = Σ (δt/2)(W_n + W_{n+1} + D_n + D_{n+1})`, with `W` the
/// wall contacts' forces on the grains (minus the loads on the walls) and `D = −c Σ v`
/// the global damping. Checked over 2000 steps to 1e-9 of the momentum the walls
/// exchange (the round-off of the per-step sums), for a fixed and a pressure wall.
#[test]
fn the_wall_loads_balance_the_grains_momentum() {
    for drive in [WallDrive::Fixed, pressure(2e-3 * 17e6, 100.0, 10.0)] {
        let (grains, domain) = prepared_small();
        let mut sim = paper_sim(grains, domain, EngineSettings::default());
        sim.set_wall_drive(WallSide::Top, drive.clone()).unwrap();
        sim.set_wall_shear_velocity(WallSide::Top, 100.0, 0.0);
        sim.run(10).unwrap();
        let c = sim.settings().global_damping;
        let dt = sim.settings().time_step;
        // external force on the grains at the last evaluation: wall contacts plus the
        // global damping on the velocities that evaluation saw (the half-step ones,
        // v − (δt/2) F/m after the kick)
        let external = |sim: &PaperSim| {
            let g = sim.grains();
            let walls: Vec3 = sim.contacts().walls.iter().map(|w| w.force()).sum();
            let damping: Vec3 = (0..g.len())
                .map(|i| (g.velocity[i] - g.force[i] * (0.5 * dt / g.mass[i])) * (-c))
                .sum();
            (walls, damping)
        };
        let p0 = sim.grains().linear_momentum();
        let (mut walls, mut damping) = external(&sim);
        let (mut impulse, mut exchanged) = (Vec3::zeros(), 0.0);
        for _ in 0..2000 {
            sim.step().unwrap();
            let (w, d) = external(&sim);
            impulse += (walls + w + damping + d) * (0.5 * dt);
            exchanged += (walls + w).norm() * 0.5 * dt;
            (walls, damping) = (w, d);
        }
        let change = sim.grains().linear_momentum() - p0;
        assert!(
            (change - impulse).norm() < 1e-9 * exchanged,
            "{drive:?}: momentum change {change:?}, wall and damping impulse {impulse:?}"
        );
        assert!(exchanged > 0.0);
    }
}
