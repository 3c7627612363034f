//! Invariants of every granular model, pair by pair, as property tests: each law is
//! driven along a random contact path (overlap, normal, velocities and spins drifting
//! step by step, the history carried along), and after every step
//! - momentum: the force on `j` is minus that on `i` by construction of `PairForce`, so
//!   what is checked is angular momentum: `r n̂ × F + τ_i + τ_j = 0` (the torques with
//!   their lever arms, about `j`'s centre);
//! - the Coulomb cap `|F_t| ≤ μ F_crit`, the rolling cap `|F_r| ≤ μ_r F_crit` and the
//!   twisting cap `|M| ≤ μ_tw F_crit` hold (to round-off of the rescaling, 1e-12).
//!
//! Separately, JKR's pull-off and the restitution of head-on collisions against
//! their formulas.

use dem_contact::DampingMode;
use dem_contact::granular::*;
use dem_core::{PairGeometry, PairLaw, StepInfo, Vec3};
use proptest::prelude::*;

const MATERIAL: Material = Material {
    youngs_modulus: 2.7e6,
    poisson_ratio: 0.3,
};

fn friction(stiffness: f64) -> TangentialParameters {
    TangentialParameters {
        stiffness,
        damping_ratio: 0.5,
        friction: 0.4,
    }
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

fn unit(v: Vec3) -> Vec3 {
    let n = v.norm();
    if n > 1e-6 { v / n } else { Vec3::x() }
}

/// A random contact path: per step, the geometry.
#[derive(Debug, Clone)]
struct Path {
    radius: (f64, f64),
    mass: (f64, f64),
    steps: Vec<(Vec3, f64, Vec3, Vec3, Vec3)>,
}

fn path() -> impl Strategy<Value = Path> {
    let vec =
        || (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| Vec3::new(x, y, z));
    (
        (0.3..1.5f64, 0.3..1.5f64),
        (0.2..5.0f64, 0.2..5.0f64),
        vec(),
        prop::collection::vec((vec(), 1e-5..3e-3f64, vec(), vec(), vec()), 50),
    )
        .prop_map(|(radius, mass, n0, raw)| {
            // the normal drifts slowly, so that the springs' frame update acts
            let mut n = unit(n0);
            let steps = raw
                .into_iter()
                .map(|(dn, overlap, v, wi, wj)| {
                    n = unit(n + dn * 0.02);
                    (n, overlap, v, wi * 5.0, wj * 5.0)
                })
                .collect();
            Path {
                radius,
                mass,
                steps,
            }
        })
}

/// Drives `law` along `path` and checks the invariants after every step; `critical`
/// gives `F_crit` from the step's geometry and force.
fn check_path<L: PairLaw>(
    law: &L,
    path: &Path,
    caps: (f64, f64, &TwistFriction),
    critical: impl Fn(&PairGeometry, f64) -> f64,
) -> Result<(), TestCaseError> {
    let (mu, mu_roll, mu_twist) = caps;
    let mut history = L::History::default();
    let step = StepInfo {
        dt: 1e-5,
        advance_history: true,
    };
    for &(n, overlap, v, wi, wj) in &path.steps {
        let (ri, rj) = path.radius;
        let g = PairGeometry {
            normal: n,
            distance: ri + rj - overlap,
            overlap,
            radius_i: ri,
            radius_j: rj,
            mass_i: path.mass.0,
            mass_j: path.mass.1,
            relative_velocity: v,
            spin_i: wi,
            spin_j: wj,
        };
        let f = law.force(&g, &mut history, &step);
        let total = f.on_i();
        // angular momentum about j's centre: r n̂ × F + τ_i + τ_j
        let residual = (n * g.distance).cross(&total) + f.torque_i + f.torque_j;
        let scale = total.norm() * g.distance + f.torque_i.norm() + f.torque_j.norm();
        // round-off of a few products of this size
        prop_assert!(
            residual.norm() <= 1e-13 * scale + 1e-300,
            "angular momentum {residual:?} of {scale}"
        );
        let f_crit = critical(&g, f.normal.dot(&n));
        // the caps rescale to the limit: equal to it up to round-off
        let slack = 1.0 + 1e-12;
        prop_assert!(
            f.tangential.norm() <= mu * f_crit * slack,
            "|F_t| {} > {}",
            f.tangential.norm(),
            mu * f_crit
        );
        let resistance = f.torque_i - f.tangential.cross(&n) * g.lever_i();
        let twist = resistance.dot(&n);
        let rolling = (resistance - n * twist).norm() / g.reduced_radius();
        prop_assert!(
            twist.abs() <= mu_twist(&g) * f_crit * slack + 1e-12 * resistance.norm(),
            "|M| {} > {}",
            twist.abs(),
            mu_twist(&g) * f_crit
        );
        prop_assert!(
            rolling <= mu_roll * f_crit * slack + 1e-12 * resistance.norm(),
            "|F_r| {rolling} > {}",
            mu_roll * f_crit
        );
    }
    Ok(())
}

/// The twisting friction `μ_tw` of a contact (a length).
type TwistFriction = dyn Fn(&PairGeometry) -> f64;

fn plain(_: &PairGeometry, normal: f64) -> f64 {
    normal.abs()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    #[test]
    fn hooke_linear_history_rolling_twisting_sds(p in path()) {
        let law = GranularLaw::new(
            Hooke { stiffness: 5e4 },
            VelocityDamping { coefficient: 20.0 },
            LinearHistory(friction(2.5e4)),
            ROLLING,
            TWISTING,
        ).unwrap();
        check_path(&law, &p, (0.4, 0.1, &|_| 0.05), plain)?;
    }

    #[test]
    fn hooke_mass_velocity_marshall(p in path()) {
        let law = GranularLaw::new(
            Hooke { stiffness: 5e4 },
            MassVelocityDamping { coefficient: 20.0 },
            LinearHistory(friction(2.5e4)),
            ROLLING,
            TwistingMarshall {},
        ).unwrap();
        // Marshall's μ_tw = 2/3 a μ, a = sqrt(R* δ)
        let marshall = |g: &PairGeometry| 2.0 / 3.0 * (g.reduced_radius() * g.overlap).sqrt() * 0.4;
        check_path(&law, &p, (0.4, 0.1, &marshall), plain)?;
    }

    #[test]
    fn hertz_material_tsuji_mindlin_rescale(p in path()) {
        let law = GranularLaw::new(
            HertzMaterial { material: MATERIAL },
            TsujiDamping::new(0.6, DampingMode::PaperPolynomial).unwrap(),
            MindlinRescale(friction(MATERIAL.mindlin_stiffness())),
            ROLLING,
            TWISTING,
        ).unwrap();
        check_path(&law, &p, (0.4, 0.1, &|_| 0.05), plain)?;
    }

    #[test]
    fn hertz_viscoelastic_mindlin(p in path()) {
        let law = GranularLaw::new(
            Hertz { stiffness: 2e6 },
            ViscoelasticDamping { coefficient: 200.0 },
            Mindlin(friction(1e6)),
            NoRolling {},
            NoTwisting {},
        ).unwrap();
        check_path(&law, &p, (0.4, 0.0, &|_| 0.0), plain)?;
    }

    #[test]
    fn dmt_and_jkr_caps_use_the_pull_off(p in path()) {
        let dmt = Dmt { material: MATERIAL, surface_energy: 5.0 };
        let law = GranularLaw::new(
            dmt,
            MassVelocityDamping { coefficient: 20.0 },
            Mindlin(friction(MATERIAL.mindlin_stiffness())),
            ROLLING,
            TWISTING,
        ).unwrap();
        check_path(&law, &p, (0.4, 0.1, &|_| 0.05), |g, _| {
            let r = g.reduced_radius();
            (dmt.response(g.overlap, r).force + 2.0 * dmt.pull_off_force(r)).abs()
        })?;
        let jkr = Jkr { material: MATERIAL, surface_energy: 20.0 };
        let law = GranularLaw::new(
            jkr,
            TsujiDamping::new(0.3, DampingMode::PaperPolynomial).unwrap(),
            Mindlin(friction(MATERIAL.mindlin_stiffness())),
            ROLLING,
            TWISTING,
        ).unwrap();
        check_path(&law, &p, (0.4, 0.1, &|_| 0.05), |g, _| {
            let r = g.reduced_radius();
            (jkr.response(g.overlap, r).force + 2.0 * jkr.pull_off_force(r)).abs()
        })?;
    }

    /// A JKR pair pulled apart holds with an attractive force down to the analytic
    /// pull-off overlap `δ_c = −((9/4)^{1/6}·2 − (9/4)^{2/3}) (π²γ²R*/E*²)^{1/3}`, where
    /// its force reaches the pull-off force `−3πγR*` at its minimum.
    #[test]
    fn jkr_pulls_off_at_the_analytic_overlap(
        e in 1e5..1e8f64, nu in 0.0..0.5f64, gamma in 0.1..50.0f64, r in 0.1..2.0f64,
    ) {
        let jkr = Jkr { material: Material { youngs_modulus: e, poisson_ratio: nu }, surface_energy: gamma };
        let e_star = effective_youngs_modulus(e, nu);
        let pi = std::f64::consts::PI;
        let c = 2.0 * 2.25_f64.powf(1.0 / 6.0) - 2.25_f64.powf(2.0 / 3.0);
        let analytic = -c * (pi * pi * gamma * gamma * r / (e_star * e_star)).cbrt();
        // two closed forms of the same number: round-off of cube roots and powers
        prop_assert!((jkr.pull_off_overlap(r) - analytic).abs() <= 1e-12 * analytic.abs());
        let pull_off = jkr.pull_off_force(r);
        let at = |delta: f64| jkr.response(delta, r).force;
        // the force minimum: flat, so its value is insensitive to the root's round-off
        prop_assert!((at(analytic) + pull_off).abs() <= 1e-8 * pull_off);
        // pulling apart from compression: attractive before δ_c, never below −3πγR*
        for k in 0..=100 {
            let delta = analytic * (1.0 - 1e-3) * f64::from(k) / 100.0;
            prop_assert!(at(delta) >= -pull_off * (1.0 + 1e-9));
        }
        prop_assert!(at(0.5 * analytic) < 0.0);
    }
}

/// Restitution of a head-on collision of two grains (R = 0.5, m = 1) at speed `v`,
/// integrated with velocity Verlet at 1/40000 of the contact time estimate (the damping
/// sees the half-step velocity, as in the engine: a first-order error of about β δt).
fn head_on<L: PairLaw>(law: &L, speed: f64, contact_time: f64) -> f64 {
    let dt = contact_time / 40000.0;
    let step = StepInfo {
        dt,
        advance_history: true,
    };
    let (r, m) = (0.5, 1.0);
    // relative coordinate: overlap δ, closing speed u; m* = m/2
    let (mut delta, mut u) = (0.0_f64, speed);
    let mut history = L::History::default();
    let force = |delta: f64, u: f64, h: &mut L::History| {
        let g = PairGeometry {
            normal: Vec3::x(),
            distance: 2.0 * r - delta,
            overlap: delta,
            radius_i: r,
            radius_j: r,
            mass_i: m,
            mass_j: m,
            // i moves towards j along −n̂ at the closing speed
            relative_velocity: Vec3::x() * -u,
            spin_i: Vec3::zeros(),
            spin_j: Vec3::zeros(),
        };
        law.force(&g, h, &step).normal.x
    };
    // the first step from δ = 0 (no force yet)
    delta += u * dt;
    let mut f = force(delta, u, &mut history);
    for _ in 0..1_000_000 {
        // closing acceleration = −F/m* (F on i along n̂ pushes the grains apart)
        let half = u - 0.5 * dt * f / (m / 2.0);
        delta += half * dt;
        if delta <= 0.0 {
            return -half / speed;
        }
        f = force(delta, half, &mut history);
        u = half - 0.5 * dt * f / (m / 2.0);
    }
    f64::NAN
}

#[test]
fn hooke_restitution_matches_the_damped_oscillator() {
    let (k, eta) = (5e4, 20.0);
    let law = GranularLaw::new(
        Hooke { stiffness: k },
        MassVelocityDamping { coefficient: eta },
        LinearHistory(friction(2.5e4)),
        NoRolling {},
        NoTwisting {},
    )
    .unwrap();
    // m* x'' + η m* x' + k x = 0: β = η/2, ω_d = sqrt(k/m* − β²), e = exp(−βπ/ω_d)
    let m_star = 0.5;
    let beta = eta / 2.0;
    let omega = (k / m_star - beta * beta).sqrt();
    let expected = (-beta * std::f64::consts::PI / omega).exp();
    let e = head_on(&law, 0.1, std::f64::consts::PI / omega);
    // 40000 steps per contact: error ~β δt ≈ 3e-6 here
    approx::assert_relative_eq!(e, expected, max_relative = 1e-4);
}

#[test]
fn hooke_tsuji_exact_alpha_gives_the_requested_restitution() {
    let k = 5e4;
    let alpha = hooke_alpha_for_restitution(0.5).unwrap();
    let law = GranularLaw::new(
        Hooke { stiffness: k },
        TsujiDamping::with_alpha(alpha),
        LinearHistory(friction(2.5e4)),
        NoRolling {},
        NoTwisting {},
    )
    .unwrap();
    let e = head_on(&law, 0.1, std::f64::consts::PI * (0.5 / k).sqrt());
    // 40000 steps per contact: error ~β δt ≈ 4e-5, plus the exact inversion
    approx::assert_relative_eq!(e, 0.5, max_relative = 1e-4);
}

#[test]
fn hertz_tsuji_restitution_matches_its_exact_alpha() {
    let law = GranularLaw::new(
        Hertz { stiffness: 2e6 },
        TsujiDamping::new(0.5, DampingMode::Exact).unwrap(),
        Mindlin(friction(1e6)),
        NoRolling {},
        NoTwisting {},
    )
    .unwrap();
    // contact time of the undamped Hertz contact, for the step size only
    let t = dem_contact::HertzMindlin {
        normal_stiffness: 2e6,
        ..dem_contact::HertzMindlin::paper()
    }
    .contact_time(0.25, 0.5, 0.1);
    let e = head_on(&law, 0.1, t);
    // α from the dimensionless equation to 1e-7; the stepping error ~β δt
    approx::assert_relative_eq!(e, 0.5, max_relative = 1e-3);
}

#[test]
fn validate_refuses_nonsense() {
    // Mindlin on the Hooke spring
    assert!(matches!(
        GranularLaw::new(
            Hooke { stiffness: 5e4 },
            VelocityDamping { coefficient: 1.0 },
            Mindlin(friction(1e6)),
            NoRolling {},
            NoTwisting {},
        ),
        Err(GranularError::Incompatible { .. })
    ));
    let bad_poisson = HertzMaterial {
        material: Material {
            youngs_modulus: 1e6,
            poisson_ratio: 0.7,
        },
    };
    assert!(
        GranularLaw::new(
            bad_poisson,
            VelocityDamping { coefficient: 1.0 },
            Mindlin(friction(1e6)),
            NoRolling {},
            NoTwisting {},
        )
        .is_err()
    );
    assert!(
        GranularLaw::new(
            Hooke { stiffness: 5e4 },
            VelocityDamping { coefficient: -1.0 },
            LinearHistory(friction(1e6)),
            NoRolling {},
            NoTwisting {},
        )
        .is_err()
    );
    assert!(
        GranularLaw::new(
            Hooke { stiffness: 5e4 },
            VelocityDamping { coefficient: 1.0 },
            LinearHistory(friction(1e6)),
            RollingSds {
                stiffness: 0.0,
                damping: 1.0,
                friction: 0.1
            },
            NoTwisting {},
        )
        .is_err()
    );
    let jkr_without_cohesion = Jkr {
        material: MATERIAL,
        surface_energy: 0.0,
    };
    assert!(jkr_without_cohesion.validate().is_err());
}

#[test]
fn laws_deserialize_and_refuse_unknown_fields() {
    type Law =
        GranularLaw<HertzMaterial, TsujiDamping, MindlinRescale, RollingSds, TwistingMarshall>;
    let text = r#"{
        "normal": {"material": {"youngs_modulus": 2.7e6, "poisson_ratio": 0.3}},
        "damping": {"restitution": 0.6},
        "tangential": {"stiffness": 2.4e6, "damping_ratio": 0.5, "friction": 0.5},
        "rolling": {"stiffness": 2e4, "damping": 10, "friction": 0.1},
        "twisting": {},
        "frame_update_tolerance": 1e-10
    }"#;
    let law: Law = serde_json::from_str(text).unwrap();
    law.validate().unwrap();
    let typo = text.replace("\"friction\": 0.1", "\"fricton\": 0.1");
    assert!(serde_json::from_str::<Law>(&typo).is_err());
}
