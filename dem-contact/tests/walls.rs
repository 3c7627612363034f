//! The wall law through the engine: sliding at the Coulomb limit, and drag and spin-up
//! by the moving top wall.

mod common;

use common::*;
use dem_core::{Domain, Grain, Grains, Vec3, WallSide};

/// A type-4 grain squeezed between two static walls (overlap 0.001 on each) and pushed
/// sideways at speed 1: both wall contacts slide at |F_t| = μ|F_n| while it slips, the
/// wall torques cancel, and it decelerates at 2μ|F_n|/m.
#[test]
fn squeezed_grain_slides_at_the_coulomb_limit() {
    let (radius, mass, overlap) = (1.106, 4.12, 0.001);
    let height = 2.0 * (radius - overlap);
    let mut g = Grain::at_rest(1, 4, radius, mass, Vec3::new(5.0, 5.0, 0.5 * height));
    g.velocity = Vec3::new(1.0, 0.0, 0.0);
    let domain = Domain::shear_cell(10.0, 10.0, height, Vec3::zeros());
    let mut sim = paper_sim(Grains::from_grains(&[g]), domain, undamped_settings(0.4));
    let mu = sim.wall_law().friction;
    let check_cap = |sim: &PaperSim| -> usize {
        let mut sliding = 0;
        for f in sim.wall_forces() {
            let limit = mu * f.normal.norm();
            assert!(f.tangential.norm() <= limit * (1.0 + 1e-12));
            if f.sliding {
                approx::assert_relative_eq!(f.tangential.norm(), limit, max_relative = 1e-12);
                sliding += 1;
            }
        }
        // torques of the two walls cancel: no spin-up
        assert!(sim.grains().spin[0].norm() < 1e-9);
        sliding
    };
    // the tangential springs load for ~130 steps (k_t sqrt(R δ) v δt per step)
    for _ in 0..200 {
        sim.step().unwrap();
        check_cap(&sim);
    }
    assert_eq!(check_cap(&sim), 2, "both contacts slide after loading");
    let v1 = sim.grains().velocity[0].x;
    let steps = 200;
    let mut impulse = 0.0;
    for _ in 0..steps {
        sim.step().unwrap();
        assert_eq!(check_cap(&sim), 2, "both contacts keep sliding");
        impulse += 2.0 * mu * sim.wall_forces()[0].normal.norm() * 1e-5;
    }
    let dv = v1 - sim.grains().velocity[0].x;
    // the deceleration is the Coulomb force 2 mu |F_n| / m; 1e-3 covers the half-step
    // offset between the force samples and the kicks
    approx::assert_relative_eq!(dv, impulse / mass, max_relative = 1e-3);
    assert!(sim.grains().velocity[0].x > 0.0);
}

/// A grain squeezed between the static bottom wall and the top wall moving at +x is
/// dragged along +x and spun up with ω_y > 0 (its top point moves with the wall), and
/// settles near rolling: v_x ≈ v_w/2, ω_y R ≈ v_w/2.
#[test]
fn moving_top_wall_drags_and_spins_the_grain() {
    let (radius, mass, overlap) = (1.106, 4.12, 0.001);
    let height = 2.0 * (radius - overlap);
    let g = Grain::at_rest(1, 4, radius, mass, Vec3::new(5.0, 5.0, 0.5 * height));
    let wall_speed = 0.2;
    let domain = Domain::shear_cell(10.0, 10.0, height, Vec3::new(wall_speed, 0.0, 0.0));
    let mut sim = paper_sim(Grains::from_grains(&[g]), domain, undamped_settings(0.4));
    sim.run(100).unwrap();
    let early = sim.grains().get(0);
    assert!(
        early.velocity.x > 0.0,
        "dragged along +x: {:?}",
        early.velocity
    );
    assert!(
        early.spin.y > 0.0,
        "spun up with omega_y > 0: {:?}",
        early.spin
    );
    assert!(sim.domain().wall(WallSide::Top).is_some());
    // average over the last part of the run: the tangential springs oscillate
    let (mut vx, mut wy, mut samples) = (0.0, 0.0, 0.0);
    for k in 0..20_000 {
        sim.step().unwrap();
        if k >= 10_000 {
            let s = sim.grains().get(0);
            vx += s.velocity.x;
            wy += s.spin.y;
            samples += 1.0;
        }
    }
    let (vx, wy) = (vx / samples, wy / samples);
    // 10%: residual elastic oscillation of the undamped tangential springs
    approx::assert_relative_eq!(vx, 0.5 * wall_speed, max_relative = 0.1);
    approx::assert_relative_eq!(wy * radius, 0.5 * wall_speed, max_relative = 0.1);
}

/// The state's bits: every grain's position, velocity and spin.
fn state_bits(g: &Grains) -> Vec<u64> {
    (0..g.len())
        .flat_map(|i| {
            let (x, v, w) = (g.position[i], g.velocity[i], g.spin[i]);
            [x, v, w]
                .into_iter()
                .flat_map(|a| a.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
        })
        .collect()
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

    /// On the box's side of the planes a half-space wall is the paper's plane wall, bit
    /// for bit: grains pressed a little into both walls (at most 5% of their radius),
    /// sliding, spinning and moving too slowly to pass a plane, follow the same
    /// trajectory for 200 steps under either extent.
    #[test]
    fn a_half_space_wall_is_the_plane_wall_on_the_box_side(
        seeds in proptest::collection::vec((0.0f64..0.05, -20.0f64..20.0, -20.0f64..20.0, -50.0f64..50.0), 2..8)
    ) {
        let (l, radius, mass) = (12.0, 0.615, 2.504);
        let mut grains = Vec::new();
        for (k, &(press, vx, vz, spin)) in seeds.iter().enumerate() {
            // alternately on the bottom and the top wall, on a grid 2.5 d apart (they
            // travel less than 0.05 d in the 200 steps, so never meet)
            let z = if k % 2 == 0 { radius * (1.0 - press) } else { l - radius * (1.0 - press) };
            let position = Vec3::new(1.5 + 2.5 * (k % 4) as f64, 1.5 + 2.5 * (k / 4) as f64, z);
            let mut g = Grain::at_rest(k as u64 + 1, 2, radius, mass, position);
            g.velocity = Vec3::new(vx, 0.0, vz);
            g.spin = Vec3::new(0.0, spin, 0.0);
            grains.push(g);
        }
        let domain = Domain::shear_cell(l, l, l, Vec3::new(30.0, 0.0, 0.0));
        let run = |extent: dem_core::WallExtent| {
            let mut sim = paper_sim(Grains::from_grains(&grains), domain.clone(), undamped_settings(0.4));
            sim.set_wall_extent(extent);
            sim.run(200).expect("no grain passes a plane at these speeds");
            state_bits(sim.grains())
        };
        proptest::prop_assert_eq!(run(dem_core::WallExtent::Plane), run(dem_core::WallExtent::HalfSpace));
    }
}
