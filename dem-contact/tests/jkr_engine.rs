//! JKR contacts in the engine: a pair (or a grain on a wall) pressed together and
//! pulled apart holds with its cohesive force past touching and breaks exactly where
//! the distance reaches the analytic pull-off gap `−δ_c` ([`Jkr::pull_off_overlap`]),
//! never before; once broken, or for a pair that never touched, a force acts only at
//! `δ > 0`. Property tests over the grains' sizes, the surface energy and the pull.

mod common;

use common::AllPairs;
use dem_contact::granular::*;
use dem_core::{Domain, EngineSettings, Grain, Grains, Simulation, Vec3, Wall, WallSide};
use proptest::prelude::*;

const MATERIAL: Material = Material {
    youngs_modulus: 2.7e6,
    poisson_ratio: 0.3,
};

fn jkr_law(surface_energy: f64) -> GranularLaw<Jkr, TsujiDamping, Mindlin> {
    GranularLaw::new(
        Jkr {
            material: MATERIAL,
            surface_energy,
        },
        TsujiDamping::new(0.5, dem_contact::DampingMode::PaperPolynomial).unwrap(),
        Mindlin(TangentialParameters {
            stiffness: MATERIAL.mindlin_stiffness(),
            damping_ratio: 0.5,
            friction: 0.5,
        }),
        NoRolling {},
        NoTwisting {},
    )
    .unwrap()
}

fn grain(id: u64, radius: f64, position: Vec3, velocity: Vec3) -> Grain {
    Grain {
        id,
        grain_type: 1,
        radius,
        // density 1/(4/3 π) per unit volume: m = R³
        mass: radius * radius * radius,
        position,
        velocity,
        spin: Vec3::new(0.3, -0.2, 1.0),
    }
}

fn settings() -> EngineSettings {
    EngineSettings {
        time_step: 1e-5,
        global_damping: 0.0,
        skin: 0.1,
        reorder_every: 0,
        ..Default::default()
    }
}

/// What the engine must do at one step, given whether the contact was held before it
/// and the squared distance against the touching and the pull-off distances; `None`
/// where the distance lies within round-off of a threshold (either answer is right).
fn expected(held: bool, r_sq: f64, touch: f64, pull_off: f64) -> Option<bool> {
    let near = |x: f64| (r_sq - x * x).abs() <= 1e-13 * x * x;
    if held {
        if near(pull_off) {
            None
        } else {
            Some(r_sq < pull_off * pull_off)
        }
    } else if near(touch) {
        None
    } else {
        Some(r_sq < touch * touch)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Two grains pressed by `δ_0` and pulled apart along `n̂` at `speed` (with a
    /// sliding part and spins): the force stays on (attractive past touching) until
    /// the distance reaches `R_i + R_j − δ_c`, and is zero from then on while apart.
    #[test]
    fn a_pair_breaks_at_the_pull_off_gap(
        (ri, rj) in (0.3..1.5f64, 0.3..1.5f64),
        gamma in 2.0..40.0f64,
        speed in 0.05..3.0f64,
        start in 1e-4..2e-3f64,
        (nx, ny, nz) in (-1.0..1.0f64, -1.0..1.0f64, 0.2..1.0f64),
    ) {
        let law = jkr_law(gamma);
        let n = Vec3::new(nx, ny, nz).normalize();
        let centre = Vec3::new(5.0, 5.0, 5.0);
        let touch = ri + rj;
        let grains = Grains::from_grains(&[
            grain(1, ri, centre, -n * (0.5 * speed) + Vec3::new(0.0, 0.05, 0.0)),
            grain(2, rj, centre + n * (touch - start), n * (0.5 * speed)),
        ]);
        let domain = Domain::open(Vec3::zeros(), Vec3::new(10.0, 10.0, 10.0));
        let mut sim = Simulation::new(grains, domain, law, GranularWall(law), AllPairs, settings()).unwrap();
        sim.setup().unwrap();
        let reduced = ri * rj / touch;
        let pull_off = touch - law.normal.pull_off_overlap(reduced);
        let (mut held, mut broke_apart) = (true, false);
        for _ in 0..4000 {
            sim.step().unwrap();
            let g = sim.grains();
            let (a, b) = if g.id[0] == 1 { (0, 1) } else { (1, 0) };
            let r_sq = (g.position[a] - g.position[b]).norm_squared();
            let on = g.force[a].norm() > 0.0;
            if let Some(want) = expected(held, r_sq, touch, pull_off) {
                prop_assert_eq!(on, want, "held {} r - (R_i + R_j) = {:e}, pull-off gap {:e}",
                    held, r_sq.sqrt() - touch, pull_off - touch);
            }
            if held && on && r_sq > touch * touch {
                broke_apart = true;
                // the held contact is a contact for the observables too (stress, dumps)
                let contacts = sim.contacts();
                prop_assert_eq!(contacts.pairs.len(), 1);
                prop_assert!(contacts.pairs[0].overlap < 0.0);
                // (the force split into its parts and summed again: round-off only)
                let listed = contacts.pairs[0].normal_force + contacts.pairs[0].tangential_force;
                prop_assert!((listed - g.force[a]).norm() <= 1e-12 * g.force[a].norm());
            }
            held = on;
        }
        // a pull strong enough to break it does so past touching, not at δ = 0
        if !held {
            prop_assert!(broke_apart, "the contact broke without holding past touching");
        }
    }

    /// A grain pressed on a bottom wall and pulled off: the same rule with `R* = R`.
    #[test]
    fn a_wall_contact_breaks_at_the_pull_off_gap(
        r in 0.3..1.5f64,
        gamma in 2.0..40.0f64,
        speed in 0.05..3.0f64,
        start in 1e-4..2e-3f64,
    ) {
        let law = jkr_law(gamma);
        let wall = GranularWall(law);
        let grains = Grains::from_grains(&[grain(
            1,
            r,
            Vec3::new(5.0, 5.0, r - start),
            Vec3::new(0.05, 0.0, speed),
        )]);
        let mut domain = Domain::open(Vec3::zeros(), Vec3::new(10.0, 10.0, 10.0));
        domain.walls.push(Wall::at_rest(WallSide::Bottom, 0.0));
        let mut sim = Simulation::new(grains, domain, law, wall, AllPairs, settings()).unwrap();
        sim.setup().unwrap();
        let pull_off = r - law.normal.pull_off_overlap(r);
        let mut held = true;
        for _ in 0..4000 {
            sim.step().unwrap();
            let z = sim.grains().position[0].z;
            let on = sim.grains().force[0].norm() > 0.0;
            let near = |x: f64| (z - x).abs() <= 1e-13 * x;
            let want = if held {
                (!near(pull_off)).then_some(z < pull_off)
            } else {
                (!near(r)).then_some(z < r)
            };
            if let Some(want) = want {
                prop_assert_eq!(on, want, "held {} z - R = {:e}, pull-off gap {:e}", held, z - r, pull_off - r);
            }
            held = on;
        }
    }
}

/// A skin narrower than the pull-off gap of the largest grains is refused: a held
/// contact could leave the neighbor list between rebuilds.
#[test]
fn a_skin_below_the_pull_off_gap_is_refused() {
    let law = jkr_law(40.0);
    let gap = -law.normal.pull_off_overlap(0.5);
    let grains = Grains::from_grains(&[
        grain(1, 1.0, Vec3::new(3.0, 3.0, 3.0), Vec3::zeros()),
        grain(2, 1.0, Vec3::new(6.0, 3.0, 3.0), Vec3::zeros()),
    ]);
    let domain = Domain::open(Vec3::zeros(), Vec3::new(10.0, 10.0, 10.0));
    let narrow = EngineSettings {
        skin: 0.5 * gap,
        ..settings()
    };
    let mut sim =
        Simulation::new(grains, domain, law, GranularWall(law), AllPairs, narrow).unwrap();
    let err = sim.setup().unwrap_err().to_string();
    assert!(err.contains("skin") && err.contains("holding gap"), "{err}");
}
