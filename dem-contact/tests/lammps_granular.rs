//! The engine replays LAMMPS 29Sep2021's trajectories of every `pair granular` and
//! `fix wall/gran granular` model of [`dem_contact::granular`]
//! (`bench/lammps/validation/`, README there): four grains in three pair contacts
//! (pressed and sliding with spins, separating with a twist, rolling), or three grains
//! on a flat wall (sliding and rolling, twisting and leaving, hitting it), 1000 steps
//! of δt = 1e-5, every step dumped to 17 digits. Every dumped step must agree in
//! positions, velocities, spins, forces and torques.
//!
//! Tolerance: 1e-9 relative to the magnitude of each 3-vector, the bar of
//! `lammps_pair2.rs` (room for a different order of floating-point operations only).

mod common;

use common::{AllPairs, read_dump};
use dem_contact::HertzWall;
use dem_contact::granular::*;
use dem_core::{
    Domain, EngineSettings, Grain, Grains, PairLaw, Simulation, Vec3, Wall, WallLaw, WallSide,
};

const TOLERANCE: f64 = 1e-9;

fn validation_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../bench/lammps/validation")
}

/// Replays `case.dump`; returns the worst relative deviation and the number of
/// contact-steps that slid.
fn replay<P: PairLaw, W: WallLaw>(
    case: &str,
    pair: P,
    wall: W,
    with_wall: bool,
    skip_grain: Option<u64>,
) -> f64 {
    let frames = read_dump(&validation_dir().join(format!("{case}.dump")));
    assert_eq!(frames.len(), 1001, "dump holds steps 0..=1000");
    let grains = Grains::from_grains(
        &frames[0]
            .rows
            .iter()
            .map(|r| Grain {
                id: r[0] as u64,
                grain_type: r[1] as u32,
                radius: r[2],
                mass: r[3],
                position: Vec3::new(r[4], r[5], r[6]),
                velocity: Vec3::new(r[7], r[8], r[9]),
                spin: Vec3::new(r[10], r[11], r[12]),
            })
            .collect::<Vec<_>>(),
    );
    let mut domain = Domain::open(Vec3::zeros(), Vec3::new(20.0, 20.0, 20.0));
    if with_wall {
        domain.walls.push(Wall::at_rest(WallSide::Bottom, 0.0));
    }
    let settings = EngineSettings {
        time_step: 1e-5,
        global_damping: 0.0,
        skin: 0.4,
        reorder_every: 0,
        ..Default::default()
    };
    let mut sim = Simulation::new(grains, domain, pair, wall, AllPairs, settings).unwrap();
    sim.set_record_details(true);
    sim.setup().unwrap();
    let mut worst = 0.0_f64;
    let mut failures = Vec::new();
    for frame in &frames {
        assert_eq!(frame.step, sim.step_count());
        let g = sim.grains();
        for (row, i) in frame.rows.iter().zip(0..) {
            assert_eq!(g.id[i], row[0] as u64);
            if skip_grain == Some(g.id[i]) {
                continue;
            }
            let checks = [
                ("force", g.force[i], 13),
                ("torque", g.torque[i], 16),
                ("position", g.position[i], 4),
                ("velocity", g.velocity[i], 7),
                ("spin", g.spin[i], 10),
            ];
            for (name, ours, col) in checks {
                let theirs = Vec3::new(row[col], row[col + 1], row[col + 2]);
                let scale = theirs.norm().max(ours.norm());
                let err = (ours - theirs).norm();
                let rel = if scale > 0.0 { err / scale } else { 0.0 };
                worst = worst.max(rel);
                if rel > TOLERANCE {
                    failures.push(format!(
                        "{case} step {} grain {} {name}: ours {ours:?} LAMMPS {theirs:?} (rel {rel:e})",
                        frame.step, row[0]
                    ));
                }
            }
        }
        assert!(failures.is_empty(), "{}", failures.join("\n"));
        if frame.step < 1000 {
            sim.step().unwrap();
        }
    }
    eprintln!("{case}: worst relative deviation {worst:e}");
    worst
}

fn pair_case<N, D, T, R, W>(case: &str, law: GranularLaw<N, D, T, R, W>)
where
    N: NormalModel,
    D: DampingModel,
    T: TangentialModel,
    R: RollingModel,
    W: TwistingModel,
{
    law.validate().unwrap();
    replay(case, law, HertzWall::paper(), false, None);
}

fn wall_case<N, D, T, R, W>(case: &str, law: GranularLaw<N, D, T, R, W>, skip_grain: Option<u64>)
where
    N: NormalModel,
    D: DampingModel,
    T: TangentialModel,
    R: RollingModel,
    W: TwistingModel,
{
    law.validate().unwrap();
    replay(case, law, GranularWall::like_lammps(law), true, skip_grain);
}

/// The material of the inputs: `E = 2.7e6`, `ν = 0.3`.
const MATERIAL: Material = Material {
    youngs_modulus: 2.7e6,
    poisson_ratio: 0.3,
};

fn friction(stiffness: f64) -> TangentialParameters {
    TangentialParameters {
        stiffness,
        damping_ratio: 0.5,
        friction: 0.5,
    }
}

fn tsuji(e: f64) -> TsujiDamping {
    TsujiDamping::new(e, dem_contact::DampingMode::PaperPolynomial).unwrap()
}

fn law<N, D, T, R, W>(n: N, d: D, t: T, r: R, w: W) -> GranularLaw<N, D, T, R, W>
where
    N: NormalModel,
    D: DampingModel,
    T: TangentialModel,
    R: RollingModel,
    W: TwistingModel,
{
    GranularLaw::new(n, d, t, r, w).unwrap()
}

const ROLLING: RollingSds = RollingSds {
    stiffness: 2e4,
    damping: 10.0,
    friction: 0.1,
};
const TWISTING: TwistingSds = TwistingSds {
    stiffness: 500.0,
    damping: 1.0,
    friction: 0.05,
};

fn hooke_law() -> GranularLaw<Hooke, VelocityDamping, LinearHistory> {
    law(
        Hooke { stiffness: 5e4 },
        VelocityDamping { coefficient: 20.0 },
        LinearHistory(friction(2.5e4)),
        NoRolling {},
        NoTwisting {},
    )
}

fn material_tsuji_rescale(kt: f64) -> GranularLaw<HertzMaterial, TsujiDamping, MindlinRescale> {
    law(
        HertzMaterial { material: MATERIAL },
        tsuji(0.6),
        MindlinRescale(friction(kt)),
        NoRolling {},
        NoTwisting {},
    )
}

fn jkr_law(kt: f64) -> GranularLaw<Jkr, TsujiDamping, Mindlin> {
    law(
        Jkr {
            material: MATERIAL,
            surface_energy: 20.0,
        },
        tsuji(0.3),
        Mindlin(friction(kt)),
        NoRolling {},
        NoTwisting {},
    )
}

fn marshall_law()
-> GranularLaw<Hooke, MassVelocityDamping, LinearHistory, RollingSds, TwistingMarshall> {
    law(
        Hooke { stiffness: 5e4 },
        MassVelocityDamping { coefficient: 20.0 },
        LinearHistory(friction(2.5e4)),
        ROLLING,
        TwistingMarshall {},
    )
}

#[test]
fn hooke_velocity_linear_history() {
    pair_case("hooke", hooke_law());
}

#[test]
fn hertz_mass_velocity_mindlin() {
    pair_case(
        "hertz_mass_velocity",
        law(
            Hertz { stiffness: 2e6 },
            MassVelocityDamping { coefficient: 20.0 },
            Mindlin(friction(1e6)),
            NoRolling {},
            NoTwisting {},
        ),
    );
}

#[test]
fn hertz_material_viscoelastic_mindlin() {
    pair_case(
        "material_viscoelastic",
        law(
            HertzMaterial { material: MATERIAL },
            ViscoelasticDamping { coefficient: 200.0 },
            Mindlin(friction(MATERIAL.mindlin_stiffness())),
            NoRolling {},
            NoTwisting {},
        ),
    );
}

#[test]
fn hertz_material_tsuji_mindlin_rescale() {
    pair_case(
        "material_tsuji_rescale",
        material_tsuji_rescale(MATERIAL.mindlin_stiffness()),
    );
}

#[test]
#[ignore = "LAMMPS 29Sep2021 caps DMT friction with an unassigned variable (README); dmt_sticking replays DMT without the cap"]
fn dmt_viscoelastic_mindlin() {
    pair_case(
        "dmt",
        law(
            Dmt {
                material: MATERIAL,
                surface_energy: 5.0,
            },
            ViscoelasticDamping { coefficient: 200.0 },
            Mindlin(friction(MATERIAL.mindlin_stiffness())),
            NoRolling {},
            NoTwisting {},
        ),
    );
}

/// DMT on a wall with a friction coefficient so large that no contact slides: LAMMPS's
/// cap, whose DMT limit reads a variable its loop never assigns for DMT (README), then
/// never acts, and every other part of the model is compared.
#[test]
fn wall_dmt_tsuji_mindlin_sticking() {
    wall_case(
        "wall_dmt_sticking",
        law(
            Dmt {
                material: MATERIAL,
                surface_energy: 5.0,
            },
            tsuji(0.6),
            Mindlin(TangentialParameters {
                friction: 1e4,
                ..friction(lammps_wall_mindlin_stiffness(&MATERIAL))
            }),
            NoRolling {},
            NoTwisting {},
        ),
        None,
    );
}

#[test]
fn jkr_tsuji_mindlin() {
    pair_case("jkr", jkr_law(MATERIAL.mindlin_stiffness()));
}

/// A JKR contact pulled apart breaks at LAMMPS's pull-off overlap `δ_c < 0`, not at
/// `δ = 0`; a pair within that gap but never touched stays apart until it touches.
#[test]
fn jkr_pull_off() {
    let law = jkr_law(MATERIAL.mindlin_stiffness());
    // 1-2: R* = 1 * 0.8 / 1.8; the dump's break lies between steps 143 and 144
    let gap = -law.normal.pull_off_overlap(0.8 / 1.8);
    assert!(gap > 5e-4 && gap < 5.4e-4, "pull-off gap {gap}");
    pair_case("jkr_pull_off", law);
}

#[test]
fn rolling_and_twisting_sds() {
    pair_case(
        "rolling_twisting_sds",
        law(
            HertzMaterial { material: MATERIAL },
            tsuji(0.6),
            Mindlin(friction(MATERIAL.mindlin_stiffness())),
            ROLLING,
            TWISTING,
        ),
    );
}

#[test]
fn rolling_sds_twisting_marshall() {
    pair_case("twisting_marshall", marshall_law());
}

#[test]
fn wall_hooke_velocity_linear_history() {
    wall_case("wall_hooke", hooke_law(), None);
}

#[test]
fn wall_hertz_material_tsuji_mindlin_rescale() {
    wall_case(
        "wall_material_tsuji_rescale",
        material_tsuji_rescale(lammps_wall_mindlin_stiffness(&MATERIAL)),
        None,
    );
}

#[test]
fn wall_hertz_viscoelastic_mindlin() {
    wall_case(
        "wall_hertz_viscoelastic",
        law(
            Hertz { stiffness: 2e6 },
            ViscoelasticDamping { coefficient: 200.0 },
            Mindlin(friction(1e6)),
            NoRolling {},
            NoTwisting {},
        ),
        None,
    );
}

#[test]
fn wall_jkr_tsuji_mindlin() {
    // LAMMPS 29Sep2021's wall never forms a new JKR contact: grain 3 passes into the
    // wall without a force (README); grains 1 and 2, touching from the start, are
    // replayed
    wall_case(
        "wall_jkr",
        jkr_law(lammps_wall_mindlin_stiffness(&MATERIAL)),
        Some(3),
    );
}

#[test]
#[ignore = "LAMMPS 29Sep2021 caps DMT friction with an unassigned variable (README); dmt_sticking replays DMT without the cap"]
fn wall_dmt_tsuji_mindlin() {
    wall_case(
        "wall_dmt",
        law(
            Dmt {
                material: MATERIAL,
                surface_energy: 5.0,
            },
            tsuji(0.6),
            Mindlin(friction(lammps_wall_mindlin_stiffness(&MATERIAL))),
            NoRolling {},
            NoTwisting {},
        ),
        None,
    );
}

#[test]
fn wall_rolling_and_twisting_sds() {
    wall_case(
        "wall_rolling_twisting_sds",
        law(
            HertzMaterial { material: MATERIAL },
            tsuji(0.6),
            Mindlin(friction(lammps_wall_mindlin_stiffness(&MATERIAL))),
            ROLLING,
            TWISTING,
        ),
        None,
    );
}

#[test]
fn wall_rolling_sds_twisting_marshall() {
    wall_case("wall_rolling_marshall", marshall_law(), None);
}

/// The laws a study file names ([`ContactModel`], parts chosen at run time) replay the
/// same dumps: the dispatch on the chosen models changes no operation.
mod chosen {
    use super::*;

    fn model(text: &str) -> ContactModel {
        toml::from_str(text).unwrap()
    }

    const JKR: &str = r#"
        normal = { model = "jkr", material = { youngs_modulus = 2.7e6, poisson_ratio = 0.3 }, surface_energy = 20.0 }
        damping = { model = "tsuji", restitution = 0.3 }
    "#;

    fn mindlin_null() -> String {
        format!(
            "tangential = {{ model = \"mindlin\", stiffness = {:e}, damping_ratio = 0.5, friction = 0.5 }}\n",
            MATERIAL.mindlin_stiffness()
        )
    }

    #[test]
    fn hooke_velocity_linear_history() {
        let m = model(
            r#"
            normal = { model = "hooke", stiffness = 5e4 }
            damping = { model = "velocity", coefficient = 20.0 }
            tangential = { model = "linear_history", stiffness = 2.5e4, damping_ratio = 0.5, friction = 0.5 }
            "#,
        );
        replay("hooke", m.law().unwrap(), HertzWall::paper(), false, None);
        replay(
            "wall_hooke",
            m.law().unwrap(),
            m.wall().unwrap(),
            true,
            None,
        );
    }

    #[test]
    fn jkr_and_its_pull_off() {
        let m = model(&format!("{JKR}{}", mindlin_null()));
        replay("jkr", m.law().unwrap(), HertzWall::paper(), false, None);
        replay(
            "jkr_pull_off",
            m.law().unwrap(),
            HertzWall::paper(),
            false,
            None,
        );
    }

    #[test]
    fn material_tsuji_rescale() {
        let m = model(&format!(
            r#"
            normal = {{ model = "hertz/material", material = {{ youngs_modulus = 2.7e6, poisson_ratio = 0.3 }} }}
            damping = {{ model = "tsuji", restitution = 0.6 }}
            tangential = {{ model = "mindlin_rescale", stiffness = {:e}, damping_ratio = 0.5, friction = 0.5 }}
            "#,
            MATERIAL.mindlin_stiffness()
        ));
        replay(
            "material_tsuji_rescale",
            m.law().unwrap(),
            HertzWall::paper(),
            false,
            None,
        );
    }

    #[test]
    fn rolling_and_twisting() {
        let m = model(&format!(
            r#"
            normal = {{ model = "hertz/material", material = {{ youngs_modulus = 2.7e6, poisson_ratio = 0.3 }} }}
            damping = {{ model = "tsuji", restitution = 0.6 }}
            {}
            rolling = {{ model = "sds", stiffness = 2e4, damping = 10.0, friction = 0.1 }}
            twisting = {{ model = "sds", stiffness = 500.0, damping = 1.0, friction = 0.05 }}
            "#,
            mindlin_null()
        ));
        replay(
            "rolling_twisting_sds",
            m.law().unwrap(),
            HertzWall::paper(),
            false,
            None,
        );
        let m = model(
            r#"
            normal = { model = "hooke", stiffness = 5e4 }
            damping = { model = "mass_velocity", coefficient = 20.0 }
            tangential = { model = "linear_history", stiffness = 2.5e4, damping_ratio = 0.5, friction = 0.5 }
            rolling = { model = "sds", stiffness = 2e4, damping = 10.0, friction = 0.1 }
            twisting = { model = "marshall" }
            "#,
        );
        replay(
            "twisting_marshall",
            m.law().unwrap(),
            HertzWall::paper(),
            false,
            None,
        );
        replay(
            "wall_rolling_marshall",
            m.law().unwrap(),
            m.wall().unwrap(),
            true,
            None,
        );
    }

    #[test]
    fn viscoelastic_on_a_wall() {
        let m = model(
            r#"
            normal = { model = "hertz", stiffness = 2e6 }
            damping = { model = "viscoelastic", coefficient = 200.0 }
            tangential = { model = "mindlin", stiffness = 1e6, damping_ratio = 0.5, friction = 0.5 }
            "#,
        );
        replay(
            "wall_hertz_viscoelastic",
            m.law().unwrap(),
            m.wall().unwrap(),
            true,
            None,
        );
    }
}
