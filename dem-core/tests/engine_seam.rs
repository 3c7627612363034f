//! The integrator seam, step hooks and the engine's own re-ordering schedule: the
//! default integrator gives the bits of velocity Verlet written out by hand, a hook
//! that does nothing gives the bits of `run`, and the engine's `AfterStep` schedule
//! gives the trajectory of a loop of single steps that re-orders from outside.

use dem_core::{
    Domain, EngineSettings, Grain, GrainLoad, Grains, Integrator, NeighborError, NeighborFinder,
    NoHook, PairForce, PairGeometry, PairLaw, PairList, ReorderSchedule, Simulation, SpatialOrder,
    StepContext, StepHook, StepInfo, StepSize, Vec3, VelocityVerlet, WallForce, WallGeometry,
    WallLaw,
};
use proptest::prelude::*;

/// A linear repulsive spring with a normal dashpot (velocity-dependent, so that the
/// half-step velocities matter).
struct Spring {
    stiffness: f64,
    damping: f64,
}

impl PairLaw for Spring {
    type History = ();
    fn force(&self, g: &PairGeometry, _: &mut (), _: &StepInfo) -> PairForce {
        let normal_speed = g.relative_velocity.dot(&g.normal);
        PairForce {
            normal: g.normal * (self.stiffness * g.overlap - self.damping * normal_speed),
            ..PairForce::ZERO
        }
    }
}

struct NoWall;

impl WallLaw for NoWall {
    type History = ();
    fn force(&self, _: &WallGeometry, _: &mut (), _: &StepInfo) -> WallForce {
        WallForce::ZERO
    }
}

/// Every pair within reach is a candidate (fine for a few dozen grains).
struct AllPairs;

impl NeighborFinder for AllPairs {
    fn rebuild(
        &mut self,
        x: &[Vec3],
        radius: &[f64],
        domain: &Domain,
        skin: f64,
        pairs: &mut PairList,
    ) -> Result<(), NeighborError> {
        pairs.clear();
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                let reach = radius[i] + radius[j] + skin;
                if domain.minimum_image(x[i] - x[j]).norm_squared() < reach * reach {
                    pairs.pairs.push([i as u32, j as u32]);
                }
            }
        }
        Ok(())
    }
    fn name(&self) -> &'static str {
        "all pairs"
    }
}

/// Grains sorted by their x coordinate (then by index), a stand-in for a space-filling
/// curve.
struct AlongX;

impl SpatialOrder for AlongX {
    fn order(&self, positions: &[Vec3], _: &Domain) -> Vec<usize> {
        let mut order: Vec<usize> = (0..positions.len()).collect();
        order.sort_by(|&a, &b| positions[a].x.total_cmp(&positions[b].x).then(a.cmp(&b)));
        order
    }
}

/// A deterministic pseudo-random value in [-1, 1) from `seed` and `k`.
fn noise(seed: u64, k: u64) -> f64 {
    let mut x = seed
        .wrapping_mul(0x9e37_79b9_7f4a_7c15)
        .wrapping_add(k.wrapping_mul(0xbf58_476d_1ce4_e5b9));
    x ^= x >> 31;
    x = x.wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^= x >> 29;
    (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// A gas of `side³` grains on a lattice in a periodic box, with random velocities of
/// size about `speed` and random spins.
fn gas(side: usize, speed: f64, seed: u64) -> (Grains, Domain) {
    let spacing = 1.1;
    let mut list = Vec::new();
    for k in 0..side * side * side {
        let (a, b, c) = (k % side, (k / side) % side, k / (side * side));
        let at = Vec3::new(a as f64, b as f64, c as f64) * spacing + Vec3::repeat(0.55);
        let radius = 0.5 + 0.02 * noise(seed, 7 * k as u64);
        let mut g = Grain::at_rest(k as u64 + 1, 1, radius, radius.powi(3), at);
        let r = |m: u64| noise(seed, 7 * k as u64 + m);
        g.velocity = Vec3::new(r(1), r(2), r(3)) * speed;
        g.spin = Vec3::new(r(4), r(5), r(6));
        list.push(g);
    }
    let l = spacing * side as f64;
    (
        Grains::from_grains(&list),
        Domain::fully_periodic(Vec3::zeros(), Vec3::repeat(l)),
    )
}

fn settings() -> EngineSettings {
    EngineSettings {
        time_step: 2e-3,
        global_damping: 0.05,
        skin: 0.1,
        reorder_every: 2,
        force_block_grains: 16,
        ..Default::default()
    }
}

fn spring() -> Spring {
    Spring {
        stiffness: 2e3,
        damping: 0.5,
    }
}

type Engine<I = VelocityVerlet> = Simulation<Spring, NoWall, AllPairs, I>;

fn engine(grains: Grains, domain: Domain, settings: EngineSettings) -> Engine {
    Simulation::new(grains, domain, spring(), NoWall, AllPairs, settings).unwrap()
}

/// Every bit of the positions, velocities, spins and forces, with the ids.
fn bits<I: Integrator>(sim: &Engine<I>) -> Vec<u64> {
    let g = sim.grains();
    let vectors = g
        .position
        .iter()
        .chain(&g.velocity)
        .chain(&g.spin)
        .chain(&g.force);
    g.id.iter()
        .copied()
        .chain(vectors.flat_map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>()))
        .collect()
}

/// Velocity Verlet written out in the test, the same expressions as the engine's
/// default (a custom integrator through the seam).
struct HandVerlet;

impl Integrator for HandVerlet {
    #[inline(always)]
    fn first_half(
        &self,
        step: StepSize,
        position: Vec3,
        velocity: Vec3,
        spin: Vec3,
        load: GrainLoad,
    ) -> (Vec3, Vec3, Vec3) {
        let v = velocity + load.force * (step.half_dt / load.mass);
        let w = spin + load.torque * (step.half_dt * load.inverse_inertia);
        (position + v * step.dt, v, w)
    }

    #[inline(always)]
    fn second_half(
        &self,
        step: StepSize,
        velocity: Vec3,
        spin: Vec3,
        load: GrainLoad,
    ) -> (Vec3, Vec3) {
        (
            velocity + load.force * (step.half_dt / load.mass),
            spin + load.torque * (step.half_dt * load.inverse_inertia),
        )
    }

    #[inline(always)]
    fn before_second_half(
        &self,
        step: StepSize,
        velocity: Vec3,
        spin: Vec3,
        load: GrainLoad,
    ) -> (Vec3, Vec3) {
        (
            velocity - load.force * (step.half_dt / load.mass),
            spin - load.torque * (step.half_dt * load.inverse_inertia),
        )
    }
}

/// Two grains in head-on collision, stepped by the engine and by velocity Verlet in
/// LAMMPS's order written out here (half kick, drift, force with the half-step
/// velocities, damping, half kick): the same bits at every step.
#[test]
fn velocity_verlet_is_the_hand_written_step() {
    let mut a = Grain::at_rest(1, 1, 0.5, 1.0, Vec3::new(0.0, 0.0, 0.0));
    a.velocity = Vec3::new(1.0, 0.1, 0.0);
    let b = Grain::at_rest(2, 1, 0.5, 2.0, Vec3::new(1.02, 0.0, 0.0));
    let domain = Domain::open(Vec3::repeat(-10.0), Vec3::repeat(10.0));
    let settings = EngineSettings {
        time_step: 1e-3,
        global_damping: 0.01,
        ..Default::default()
    };
    let grains = Grains::from_grains(&[a, b]);
    let mut sim = engine(grains.clone(), domain, settings);
    let law = spring();
    let (dt, half_dt, c) = (settings.time_step, 0.5 * settings.time_step, 0.01);
    let (mut x, mut v, m) = (
        grains.position.clone(),
        grains.velocity.clone(),
        grains.mass,
    );
    let force_on = |x: &[Vec3], v: &[Vec3]| -> [Vec3; 2] {
        let d = x[0] - x[1];
        let distance = d.norm();
        let overlap = 1.0 - distance;
        let mut f = [Vec3::zeros(); 2];
        if overlap > 0.0 {
            // (the engine's normal: d times 1/r, computed as R_i R_j / (r R_i R_j))
            let product = 0.5 * 0.5;
            let normal = d * (product * (1.0 / (distance * product)));
            let g = PairGeometry {
                normal,
                distance,
                overlap,
                radius_i: 0.5,
                radius_j: 0.5,
                mass_i: m[0],
                mass_j: m[1],
                relative_velocity: v[0] - v[1],
                spin_i: Vec3::zeros(),
                spin_j: Vec3::zeros(),
            };
            let info = StepInfo {
                dt,
                advance_history: true,
            };
            let pf = law.force(&g, &mut (), &info);
            let total = pf.normal + pf.tangential;
            f[0] = Vec3::zeros() + total;
            f[1] = Vec3::zeros() + total * -1.0;
        }
        for k in 0..2 {
            f[k] -= v[k] * c;
        }
        f
    };
    let mut f = force_on(&x, &v);
    for step in 0..300 {
        for k in 0..2 {
            v[k] += f[k] * (half_dt / m[k]);
            x[k] += v[k] * dt;
        }
        f = force_on(&x, &v);
        for k in 0..2 {
            v[k] += f[k] * (half_dt / m[k]);
        }
        sim.step().unwrap();
        let g = sim.grains();
        for k in 0..2 {
            assert_eq!(g.position[k], x[k], "position of grain {k} at step {step}");
            assert_eq!(g.velocity[k], v[k], "velocity of grain {k} at step {step}");
        }
    }
    // the grains met and parted
    assert!(sim.grains().velocity[0].x < 0.0);
}

/// Multiplies every velocity and spin by `factor` after each step, counting its calls.
struct Rescale {
    factor: f64,
    calls: u64,
}

impl StepHook for Rescale {
    fn after_step(&mut self, c: &mut StepContext<'_>) -> Result<(), dem_core::CoreError> {
        c.velocity.iter_mut().for_each(|v| *v *= self.factor);
        c.spin.iter_mut().for_each(|w| *w *= self.factor);
        self.calls += 1;
        Ok(())
    }
}

/// A hook that acts (each step on its own) and changes nothing.
struct Idle;

impl StepHook for Idle {}

/// A hook acts after every step: one run of 40 hooked steps is 40 runs of one hooked
/// step, and each rescales; the no-op hook and a hook that changes nothing give `run`'s
/// bits.
#[test]
fn hooks_act_between_steps() {
    let (grains, domain) = gas(3, 2.0, 5);
    let mut hooked = engine(grains.clone(), domain.clone(), settings());
    let mut by_hand = engine(grains.clone(), domain.clone(), settings());
    let mut hook = Rescale {
        factor: 0.99,
        calls: 0,
    };
    hooked.run_with(40, &mut hook).unwrap();
    let mut one_by_one = Rescale {
        factor: 0.99,
        calls: 0,
    };
    for _ in 0..40 {
        by_hand.run_with(1, &mut one_by_one).unwrap();
    }
    assert_eq!(hook.calls, 40);
    assert_eq!(one_by_one.calls, 40);
    assert_eq!(hooked.step_count(), 40);
    assert!(
        hooked.counters().rebuilds > 2,
        "the gas must rebuild its lists"
    );
    assert_eq!(bits(&hooked), bits(&by_hand));
    let mut unhooked = engine(grains.clone(), domain.clone(), settings());
    unhooked.run(40).unwrap();
    let kinetic = |sim: &Engine| -> f64 {
        let g = sim.grains();
        (0..g.len())
            .map(|i| g.mass[i] * g.velocity[i].norm_squared())
            .sum()
    };
    assert!(
        kinetic(&hooked) < 0.9 * kinetic(&unhooked),
        "the rescale must take the kinetic energy down"
    );

    let mut plain = engine(grains.clone(), domain.clone(), settings());
    let mut none = engine(grains.clone(), domain.clone(), settings());
    let mut idle = engine(grains, domain, settings());
    plain.run(60).unwrap();
    none.run_with(60, &mut NoHook).unwrap();
    idle.run_with(60, &mut Idle).unwrap();
    assert!(
        plain.counters().rebuilds > 2,
        "the gas must rebuild its lists"
    );
    assert_eq!(bits(&plain), bits(&none));
    assert_eq!(bits(&plain), bits(&idle));
}

/// The time step set by a hook is the engine's: the clock advances by it.
#[test]
fn a_hook_sets_the_time_step() {
    struct Halve;
    impl StepHook for Halve {
        fn after_step(&mut self, c: &mut StepContext<'_>) -> Result<(), dem_core::CoreError> {
            let dt = c.time_step();
            c.set_time_step(0.5 * dt)
        }
    }
    let (grains, domain) = gas(2, 1.0, 3);
    let mut sim = engine(grains, domain, settings());
    sim.run_with(3, &mut Halve).unwrap();
    let dt = settings().time_step;
    assert_eq!(sim.time_step(), dt / 8.0);
    assert_eq!(sim.settings().time_step, dt / 8.0);
    assert_eq!(sim.time(), dt + dt / 2.0 + dt / 4.0);
    assert!(sim.set_time_step(f64::NAN).is_err());
    assert!(sim.run_with(1, &mut Invalid).is_err());
    struct Invalid;
    impl StepHook for Invalid {
        fn after_step(&mut self, c: &mut StepContext<'_>) -> Result<(), dem_core::CoreError> {
            c.set_time_step(-1.0)
        }
    }
}

/// A caller's loop of single steps (each bitwise a step of `run`) that re-orders from
/// outside after the step whose rebuild is the `every`-th since the last re-ordering,
/// counting from the rebuilds after it.
fn reorderer_loop(sim: &mut Engine, every: u64, steps: u64, baseline: &mut u64) {
    for _ in 0..steps {
        sim.step().unwrap();
        if sim.counters().rebuilds - *baseline >= every {
            let order = AlongX.order(&sim.grains().position, sim.domain());
            sim.reorder(&order).unwrap();
            *baseline = sim.counters().rebuilds;
        }
    }
}

/// The engine's `AfterStep` schedule re-orders at the steps the loop does: the same
/// bits, ids in the same order, as many re-orderings.
#[test]
fn after_step_schedule_is_the_reorderer_loop() {
    for every in [1, 2, 3] {
        let (grains, domain) = gas(4, 3.0, 11);
        let s = EngineSettings {
            reorder_every: 0,
            ..settings()
        };
        let mut looped = engine(grains.clone(), domain.clone(), s);
        let mut baseline = looped.counters().rebuilds;
        let mut own = engine(
            grains,
            domain,
            EngineSettings {
                reorder_every: every as u32,
                ..settings()
            },
        );
        own.set_spatial_order(Some(Box::new(AlongX)));
        own.set_reorder_schedule(ReorderSchedule::AfterStep);
        for steps in [1, 7, 30, 50] {
            reorderer_loop(&mut looped, every, steps, &mut baseline);
            own.run(steps).unwrap();
            assert_eq!(bits(&looped), bits(&own), "every {every}");
            assert_eq!(own.reorder_clock(), looped.counters().rebuilds - baseline);
        }
        assert!(
            own.counters().reorders > 3,
            "every {every}: re-orderings happen"
        );
        assert_eq!(own.counters().reorders, looped.counters().reorders);
    }
}

/// A restored engine continues the schedule: a checkpoint-like copy of the state
/// (grains, histories, clock and re-ordering clock) steps on with the same bits.
#[test]
fn a_restored_engine_continues_the_schedule() {
    let (grains, domain) = gas(4, 3.0, 13);
    let s = EngineSettings {
        reorder_every: 3,
        ..settings()
    };
    let mut first = engine(grains, domain.clone(), s);
    first.set_spatial_order(Some(Box::new(AlongX)));
    first.set_reorder_schedule(ReorderSchedule::AfterStep);
    first.run(37).unwrap();
    // the state a restored engine has: a fresh neighbor list
    first.rebuild().unwrap();
    let mut second = engine(first.grains().clone(), domain, s);
    second.set_spatial_order(Some(Box::new(AlongX)));
    second.set_reorder_schedule(ReorderSchedule::AfterStep);
    second
        .restore(
            first.step_count(),
            first.time(),
            first.pair_histories(),
            first.wall_histories(),
        )
        .unwrap();
    second.set_reorder_clock(first.reorder_clock());
    let reorders = first.counters().reorders;
    first.run(80).unwrap();
    second.run(80).unwrap();
    assert!(first.counters().reorders > reorders + 3);
    assert_eq!(bits(&first), bits(&second));
}

/// The default schedule re-orders inside the rebuilds whose clock is a multiple of
/// `reorder_every`, the first included.
#[test]
fn at_rebuild_schedule_reorders_at_multiples() {
    let (grains, domain) = gas(3, 3.0, 17);
    let mut sim = engine(grains, domain, settings());
    sim.set_spatial_order(Some(Box::new(AlongX)));
    assert_eq!(sim.reorder_schedule(), ReorderSchedule::AtRebuild);
    sim.run(60).unwrap();
    let rebuilds = sim.counters().rebuilds;
    assert!(rebuilds > 4);
    assert_eq!(sim.reorder_clock(), rebuilds);
    assert_eq!(sim.counters().reorders, rebuilds.div_ceil(2));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// Through the seam, a hand-written velocity Verlet gives the default integrator's
    /// bits, fused (`run`) or step by step.
    #[test]
    fn custom_verlet_gives_the_default_bits(
        seed in 0u64..1000,
        speed in 0.1f64..4.0,
        steps in 1u64..60,
    ) {
        let (grains, domain) = gas(3, speed, seed);
        let mut default = engine(grains.clone(), domain.clone(), settings());
        let mut custom: Engine<HandVerlet> = Simulation::with_integrator(
            grains.clone(), domain.clone(), spring(), NoWall, AllPairs, settings(), HandVerlet,
        ).unwrap();
        let mut stepped = engine(grains, domain, settings());
        default.run(steps).unwrap();
        custom.run(steps).unwrap();
        for _ in 0..steps {
            stepped.step().unwrap();
        }
        prop_assert_eq!(bits(&default), bits(&custom));
        prop_assert_eq!(bits(&default), bits(&stepped));
        // contacts evaluated again from the state go through the integrator too
        default.set_keep_pair_forces(false);
        custom.set_keep_pair_forces(false);
        let a = default.contacts();
        let b = custom.contacts();
        prop_assert_eq!(a.pairs.len(), b.pairs.len());
        for (p, q) in a.pairs.iter().zip(&b.pairs) {
            prop_assert_eq!(p.normal_force, q.normal_force);
        }
    }
}
