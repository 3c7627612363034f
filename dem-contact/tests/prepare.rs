//! The preparation protocol (placement, shrink, FIRE) on a small system: the paper's
//! types 1–6 (the 21.39 grain would not fit a box this small) in a cube of side 16 at
//! φ = 0.6, about 400 grains, unmixed start.

mod common;

use dem_contact::{HertzMindlin, HertzWall};
use dem_core::setup::solid_volume;
use dem_core::{EngineSettings, PreparationSettings, Simulation, prepare};
use dem_neighbor::{HierarchicalGrid, MortonOrder};

type Sim = Simulation<HertzMindlin, HertzWall, HierarchicalGrid>;

/// The small powder (`common::powder_six_types`) placed in unmixed slabs for a cube of
/// side `l`, in the engine with the paper's laws and default settings.
fn placed_sim(l: f64) -> Sim {
    let placed = common::slabs_six_types(l, 0.6);
    Simulation::new(
        placed.grains,
        placed.domain,
        HertzMindlin::paper(),
        HertzWall::paper(),
        HierarchicalGrid::new(),
        EngineSettings::default(),
    )
    .unwrap()
}

#[test]
fn small_unmixed_system_reaches_equilibrium() {
    let l = 16.0;
    let mut sim = placed_sim(l);
    let n = sim.grains().len();
    assert!((300..600).contains(&n), "{n} grains");
    sim.set_spatial_order(Some(Box::new(MortonOrder)));
    let settings = PreparationSettings {
        shrink_steps: 10_000,
        ..Default::default()
    };
    let mut reports = 0;
    let outcome = prepare(&mut sim, l, &settings, &mut |_| reports += 1).unwrap();
    assert!(reports > 10, "progress reported");
    assert!(outcome.converged, "{outcome:?}");
    assert!(outcome.force_ratio < settings.max_force_ratio);
    assert!(outcome.kinetic_energy_per_grain < settings.max_kinetic_energy_per_grain);
    assert_eq!(sim.settings().time_step, 1e-5, "engine time step restored");
    // the box is the cube, at the requested volume fraction (exact up to the rounding
    // of the counts)
    approx::assert_relative_eq!(sim.domain().lengths().x, l, max_relative = 1e-12);
    let phi = solid_volume(sim.grains()) / sim.domain().volume();
    approx::assert_relative_eq!(phi, 0.6, max_relative = 0.01);
    // a packing at equilibrium under P/k_n ~ 2e-3: Hertz overlaps of a small grain
    // between large ones reach ~20–30% of R* at that pressure (k_n sqrt(R*) δ^{3/2} ~
    // P d²); the bound catches a blown-up packing, not the physics
    let worst = sim
        .contacts()
        .pairs
        .iter()
        .map(|c| {
            let (ri, rj) = (
                sim.grains().radius[c.i as usize],
                sim.grains().radius[c.j as usize],
            );
            c.overlap / (ri * rj / (ri + rj))
        })
        .fold(0.0, f64::max);
    let contacts = sim.contacts();
    let virial: f64 = contacts
        .pairs
        .iter()
        .map(|c| c.branch.dot(&c.force()))
        .sum::<f64>()
        + contacts
            .walls
            .iter()
            .map(|c| c.branch.dot(&c.force()))
            .sum::<f64>();
    let p_kn = virial / (3.0 * sim.domain().volume()) / 17e6;
    eprintln!(
        "P/k_n {p_kn:e}, contacts/grain {}, worst overlap/R* {worst}",
        contacts.pairs.len() as f64 / n as f64
    );
    assert!(worst < 0.5, "largest overlap / R* = {worst}");
    assert!(
        p_kn > 1e-5 && p_kn < 1e-2,
        "jammed, not blown up: P/k_n = {p_kn}"
    );
    // every grain still between the walls
    assert!(sim.grains().position.iter().all(|p| p.z > 0.0 && p.z < l));
}

/// `prepare_from` stopped by its callback (in the shrink, at the switch to FIRE and
/// inside FIRE) and called again with the state it left continues exactly: the same
/// packing, bit for bit, as `prepare` in one go.
#[test]
fn a_stopped_preparation_continues_exactly() {
    use dem_core::{PreparationControl, PreparationEnd, PreparationState, prepare_from};
    let l = 12.0;
    let build = || placed_sim(l);
    let settings = PreparationSettings {
        shrink_steps: 1000,
        max_relax_steps: 3000,
        check_interval: 100,
        max_kinetic_energy_per_grain: 1e-7,
        ..Default::default()
    };
    let mut whole = build();
    let one_go = prepare(&mut whole, l, &settings, &mut |_| {}).unwrap();
    let mut parts = build();
    let mut state = PreparationState::start(&parts, l, &settings).unwrap();
    let mut stops = 0;
    let outcome = loop {
        let at = [350, 1000, 1234][stops.min(2)];
        let end = prepare_from(&mut parts, &mut state, &settings, &mut |_, st, _| {
            if stops < 3 && st.steps_done() == at {
                PreparationControl::Stop
            } else {
                PreparationControl::Continue
            }
        })
        .unwrap();
        match end {
            PreparationEnd::Done(o) => break o,
            PreparationEnd::Stopped => {
                assert_eq!(state.steps_done(), at);
                stops += 1;
            }
        }
    };
    assert_eq!(stops, 3, "stopped in the shrink, at its end and in FIRE");
    assert!(one_go.converged && one_go.relax_steps > 300, "{one_go:?}");
    assert_eq!(outcome, one_go);
    assert_eq!(parts.grains(), whole.grains());
    assert_eq!(parts.settings(), whole.settings());
}

/// FIRE's power sum and velocity mixing run in parallel over fixed chunks of grains:
/// a preparation of more grains than one chunk (4096) gives the same packing, bit for
/// bit, on 1 and on 2 threads. (The power enters only through its sign, so a sum in a
/// thread-dependent order would rarely show here; the test guards the update as a
/// whole, and the engine's steps in it.)
#[test]
fn fire_does_not_depend_on_the_thread_count() {
    let l = 38.0;
    let settings = PreparationSettings {
        shrink_steps: 2000,
        max_relax_steps: 200,
        check_interval: 100,
        ..Default::default()
    };
    let run = |threads: usize| {
        common::on_threads(threads, || {
            let mut sim = placed_sim(l);
            prepare(&mut sim, l, &settings, &mut |_| {}).unwrap();
            sim.grains().clone()
        })
    };
    let (one, two) = (run(1), run(2));
    assert!(
        one.len() > 4096,
        "{} grains: more than one chunk",
        one.len()
    );
    assert_eq!(one.position, two.position);
    assert_eq!(one.velocity, two.velocity);
    assert_eq!(one.spin, two.spin);
}
