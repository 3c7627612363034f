//! Energy bookkeeping (issue 23): the work each kind of force does, the energies the
//! contacts store, and the balance residual `ΔK − ΣW`.
//!
//! - With a conservative model (Hooke normal, linear tangential spring, no damping,
//!   friction too high to slide, elastic walls, no global damping) nothing is
//!   dissipated but the springs erased when contacts break, and the residual is the
//!   integrator's: it stays bounded over 10⁴ steps and is second order in `δt`.
//! - With the paper's model, sheared, the residual and the Hertz springs' loss stay a
//!   small fraction of the energy dissipated, and the dashpots (normal, tangential)
//!   and friction each dissipate.
//! - The tally is the same on 1 and 2 threads.

mod common;

use common::*;
use dem_contact::granular::{
    GranularLaw, Hooke, LinearHistory, NoRolling, NoTwisting, TangentialParameters, VelocityDamping,
};
use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{Domain, EngineSettings, Grains, Simulation, Vec3, WallSide};

type Conservative = GranularLaw<Hooke, VelocityDamping, LinearHistory, NoRolling, NoTwisting>;

/// Hooke normal spring and a linear tangential spring, with no damping and a friction
/// coefficient no contact reaches.
fn conservative_law() -> Conservative {
    GranularLaw::new(
        Hooke { stiffness: 2e5 },
        VelocityDamping { coefficient: 0.0 },
        LinearHistory(TangentialParameters {
            stiffness: 1e5,
            damping_ratio: 0.0,
            friction: 1e6,
        }),
        NoRolling {},
        NoTwisting {},
    )
    .expect("a valid law")
}

/// A wall that only pushes: no normal damping, no tangential spring or friction.
fn elastic_wall() -> HertzWall {
    HertzWall {
        normal_damping: 0.0,
        tangential_stiffness: 0.0,
        tangential_damping: 0.0,
        friction: 0.0,
        ..HertzWall::paper()
    }
}

/// The small relaxed packing of the paper's types 1–6, with random velocities of
/// scale `speed` (so that contacts form, load and break).
fn stirred_packing(speed: f64) -> (Grains, Domain) {
    let (mut grains, domain) = prepared_small();
    let mut rng = SplitMix(7);
    for v in grains.velocity.iter_mut() {
        *v = Vec3::new(
            rng.range(-speed, speed),
            rng.range(-speed, speed),
            rng.range(-speed, speed),
        );
    }
    (grains, domain)
}

/// The residual, the normal springs' loss and the friction (springs erased when their
/// contacts break) after `steps` steps of
/// `δt` with the conservative model, relative to the energy at the start (kinetic
/// plus stored), and the largest change of the kinetic energy on the way (relative
/// too), to show that energy is traded.
fn conservative_run(dt: f64, steps: u64) -> (f64, f64, f64, f64) {
    let (grains, domain) = stirred_packing(2.0);
    let settings = EngineSettings {
        time_step: dt,
        ..undamped_settings(0.3)
    };
    let mut sim = Simulation::new(
        grains,
        domain,
        conservative_law(),
        elastic_wall(),
        dem_neighbor::CellList::new(),
        settings,
    )
    .expect("valid system");
    sim.start_energy_tally().expect("tally");
    let start = sim.energy_book().expect("on").initial;
    let scale = start.total();
    let kinetic = |l: &dem_core::EnergyLevels| l.kinetic_translational + l.kinetic_rotational;
    let mut traded = 0.0_f64;
    for _ in 0..20 {
        sim.run(steps / 20).expect("stable");
        let book = sim.energy_book().expect("on");
        traded = traded.max((kinetic(&book.now) - kinetic(&start)).abs() / scale);
    }
    let book = sim.energy_book().expect("on");
    let d = book.dissipation().expect("the laws store energy");
    assert_eq!(book.work.wall_drive, 0.0, "the walls stand still");
    assert_eq!(d.global_damping, 0.0);
    assert_eq!(d.normal_damping, 0.0, "no dashpots");
    assert_eq!(d.tangential_damping, 0.0, "no dashpots");
    (
        book.residual() / scale,
        d.normal_spring / scale,
        d.friction / scale,
        traded,
    )
}

/// The conservative model over 10⁴ steps: the residual and the normal dissipation
/// at the integrator's level (bound 5e-4 of the energy at the start at δt = 2e-5,
/// where ω δt ≈ 0.03 for the stiffest contact, a bound several times what velocity
/// Verlet leaves there) and second order in δt (halving δt divides both by more than
/// 3, the exact factor being 4), while the system trades more than a tenth of its
/// energy between kinetic and stored (the test prints the figures). The tangential dissipation
/// is that of springs erased when their contacts break: ≥ 0 up to the same level.
#[test]
fn a_conservative_model_balances_to_the_integrators_order() {
    let (r1, n1, t1, traded) = conservative_run(2e-5, 10_000);
    let (r2, n2, _, _) = conservative_run(1e-5, 20_000);
    println!(
        "dt 2e-5: residual {r1:.3e}, normal {n1:.3e}, tangential {t1:.3e}, traded {traded:.3}; dt 1e-5: residual {r2:.3e}, normal {n2:.3e}"
    );
    assert!(traded > 0.1, "the run must trade energy: {traded}");
    assert!(r1.abs() < 5e-4, "residual {r1:e}");
    assert!(n1.abs() < 5e-4, "normal dissipation {n1:e}");
    assert!(t1 > -5e-4, "tangential dissipation {t1:e}");
    assert!(
        r2.abs() < r1.abs() / 3.0,
        "second order: {r1:e} at 2e-5, {r2:e} at 1e-5"
    );
    assert!(
        n2.abs() < n1.abs() / 3.0,
        "second order: {n1:e} at 2e-5, {n2:e} at 1e-5"
    );
}

/// The paper's model sheared by the top wall, tallied from a relaxed packing.
fn sheared_paper(threads: usize, steps: u64) -> dem_core::EnergyBook {
    on_threads(threads, || {
        sheared(HertzMindlin::paper(), HertzWall::paper(), steps)
    })
}

/// The relaxed packing sheared by the top wall with `pair` and `wall`, tallied for
/// `steps` steps.
fn sheared<P: dem_core::PairLaw, W: dem_core::WallLaw>(
    pair: P,
    wall: W,
    steps: u64,
) -> dem_core::EnergyBook {
    let (grains, mut domain) = prepared_small();
    if let Some(w) = domain.walls.iter_mut().find(|w| w.side == WallSide::Top) {
        w.velocity = Vec3::new(40.0, 0.0, 0.0);
    }
    let settings = EngineSettings {
        time_step: 1e-5,
        global_damping: 0.0,
        ..Default::default()
    };
    let mut sim = Simulation::new(
        grains,
        domain,
        pair,
        wall,
        dem_neighbor::CellList::new(),
        settings,
    )
    .expect("valid system");
    sim.start_energy_tally().expect("tally");
    sim.run(steps).expect("stable");
    sim.energy_book().expect("on")
}

/// The paper's model under shear: the walls' work goes into dissipation (dashpots and
/// friction each > 0; the elastic Hertz springs' loss, like the residual, small) and the residual stays
/// below 1e-4 of the energy dissipated (the residual is the integrator's O(δt²),
/// largest at the jammed packing's stiffest contacts; the test prints it).
#[test]
fn the_paper_model_under_shear_accounts_for_the_walls_work() {
    let book = sheared_paper(1, 4000);
    let d = book.dissipation().expect("the paper's laws store energy");
    println!(
        "wall work {:.6e}; dissipated: normal dashpots {:.6e}, tangential dashpots {:.6e}, friction {:.6e}, normal springs {:.3e}; sliding contacts' work {:.6e}; residual {:.3e}",
        book.work.wall_drive,
        d.normal_damping,
        d.tangential_damping,
        d.friction,
        d.normal_spring,
        -book.work.sliding,
        book.residual()
    );
    assert!(book.work.wall_drive > 0.0, "the moving wall does work");
    assert!(
        d.normal_damping > 0.0 && d.tangential_damping > 0.0 && d.friction > 0.0,
        "{d:?}"
    );
    // Hertz's spring is elastic: its loss is the integrator's, like the residual
    assert!(
        d.normal_spring.abs() < 1e-4 * d.total(),
        "normal springs {:e} of {:e}",
        d.normal_spring,
        d.total()
    );
    assert!(
        book.residual().abs() < 1e-4 * d.total(),
        "residual {:e} of {:e} dissipated",
        book.residual(),
        d.total()
    );
}

/// A granular model (Hertz from the material, Tsuji damping, Mindlin friction, on the
/// pairs and the walls) under the same shear: its dashpots are counted as such
/// (`damping_forces`), its springs' energy is stored on pairs and walls, and the
/// balance closes as the paper's does (residual and Hertz springs' loss below 1e-4 of
/// the energy dissipated; the test prints the figures).
#[test]
fn a_granular_model_under_shear_accounts_for_the_walls_work() {
    use dem_contact::granular::{GranularWall, HertzMaterial, Material, Mindlin, TsujiDamping};
    let law = GranularLaw::new(
        // 4/3 E* = 17e6, the paper's k_n
        HertzMaterial {
            material: Material {
                youngs_modulus: 2.3205e7,
                poisson_ratio: 0.3,
            },
        },
        TsujiDamping::new(0.5, dem_contact::DampingMode::PaperPolynomial).unwrap(),
        Mindlin(TangentialParameters {
            stiffness: 6.5e6,
            damping_ratio: 0.9,
            friction: 0.5,
        }),
        NoRolling {},
        NoTwisting {},
    )
    .unwrap();
    let book = sheared(law, GranularWall(law), 4000);
    let d = book.dissipation().expect("the granular laws store energy");
    println!(
        "wall work {:.6e}; dissipated: normal dashpots {:.6e}, tangential dashpots {:.6e}, friction {:.6e}, normal springs {:.3e}; residual {:.3e}",
        book.work.wall_drive,
        d.normal_damping,
        d.tangential_damping,
        d.friction,
        d.normal_spring,
        book.residual()
    );
    assert!(book.work.wall_drive > 0.0, "the moving wall does work");
    assert!(
        d.normal_damping > 0.0 && d.tangential_damping > 0.0 && d.friction > 0.0,
        "{d:?}"
    );
    assert!(
        d.normal_spring.abs() < 1e-4 * d.total(),
        "normal springs {:e} of {:e}",
        d.normal_spring,
        d.total()
    );
    assert!(
        book.residual().abs() < 1e-4 * d.total(),
        "residual {:e} of {:e} dissipated",
        book.residual(),
        d.total()
    );
}

/// The tally is a fixed-point sum: the same bits on 1 and 2 threads. (That it
/// continues bitwise across a checkpoint is shown on whole runs, in dem-cli's
/// `tests/energy.rs`: a bare restore outside a sync step does not re-order as the
/// uninterrupted engine does.)
#[test]
fn the_tally_is_the_same_on_any_thread_count() {
    let one = sheared_paper(1, 1500);
    let two = sheared_paper(2, 1500);
    assert_eq!(one, two);
}
