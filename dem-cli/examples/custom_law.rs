//! A contact law of your own, plugged into the engine: a linear spring-dashpot with a
//! Coulomb-capped tangential spring (Cundall–Strack), implemented here against
//! `dem_core::PairLaw`, used with the paper's wall law, a hierarchical grid and a small
//! random packing sheared for a few hundred steps.
//!
//! `cargo run --release -p dem-cli --example custom_law`
//!
//! `main` runs [`run`] with [`Settings::default`]; `dem-cli/tests/examples.rs` runs the
//! same [`run`] on a smaller box and checks the physics.

use dem_analysis::{ThermoRow, ThermoSettings};
use dem_contact::HertzWall;
use dem_core::{
    EngineSettings, MixedPlacement, PairForce, PairGeometry, PairLaw, Powder, PreparationOutcome,
    PreparationSettings, Simulation, StepInfo, Vec3, WallSide, prepare,
};
use dem_neighbor::HierarchicalGrid;
use std::error::Error;

/// Linear spring-dashpot: `F_n = (k δ − η v_n) n̂`, tangential spring `−k_t ξ` capped at
/// `μ |F_n|`.
pub struct LinearSpringDashpot {
    /// Normal stiffness `k` (force per length).
    pub stiffness: f64,
    /// Normal damping `η` (mass per time).
    pub damping: f64,
    /// Tangential stiffness `k_t`.
    pub tangential_stiffness: f64,
    /// Friction `μ`.
    pub friction: f64,
}

impl LinearSpringDashpot {
    /// The values this example uses.
    pub fn example() -> Self {
        Self {
            stiffness: 2e5,
            damping: 20.0,
            tangential_stiffness: 1e5,
            friction: 0.5,
        }
    }
}

/// The tangential spring `ξ` of a contact (its history).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Spring(pub Vec3);

impl PairLaw for LinearSpringDashpot {
    type History = Spring;

    fn force(&self, g: &PairGeometry, xi: &mut Spring, step: &StepInfo) -> PairForce {
        let n = g.normal;
        let v = g.relative_velocity;
        let vn = v.dot(&n);
        let normal = n * (self.stiffness * g.overlap - self.damping * vn);
        // contact-point velocity in the tangent plane
        let vt = v - n * vn - (g.spin_i * g.lever_i() + g.spin_j * g.lever_j()).cross(&n);
        if step.advance_history {
            xi.0 -= n * xi.0.dot(&n);
            xi.0 += vt * step.dt;
        }
        let mut tangential = -xi.0 * self.tangential_stiffness;
        let cap = self.friction * normal.norm();
        let sliding = tangential.norm() > cap;
        if sliding {
            tangential *= cap / tangential.norm();
            xi.0 = -tangential / self.tangential_stiffness;
        }
        let torque = (-n).cross(&tangential);
        PairForce {
            normal,
            tangential,
            torque_i: torque * g.lever_i(),
            torque_j: torque * g.lever_j(),
            sliding,
        }
    }
}

/// The size of the example's run.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Box side `L` (in `d`).
    pub box_length: f64,
    /// Steps of the preparation's shrink.
    pub shrink_steps: u64,
    /// Most steps of the preparation's relaxation.
    pub max_relax_steps: u64,
    /// Samples of the shear after the first (at strain 0).
    pub samples: usize,
    /// Steps between samples.
    pub steps_per_sample: u64,
    /// `γ̇ t_col` of the shear.
    pub strain_rate_tcol: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            box_length: 14.0,
            shrink_steps: 3000,
            max_relax_steps: 20_000,
            samples: 4,
            steps_per_sample: 250,
            strain_rate_tcol: 2.4e-3,
        }
    }
}

/// What the run found.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Number of grains.
    pub grains: usize,
    /// The preparation's report (equilibrium reached, force ratio, kinetic energy).
    pub preparation: PreparationOutcome,
    /// Speed of the top wall `v_aff = γ̇ L` along +x.
    pub wall_speed: f64,
    /// The thermo rows of the shear, at strain 0 then every `steps_per_sample` steps.
    pub rows: Vec<ThermoRow>,
}

/// A small random packing of the paper's types 1–6 prepared with the linear law and
/// sheared at `settings.strain_rate_tcol`.
pub fn run(settings: &Settings) -> Result<Outcome, Box<dyn Error>> {
    // a small box of the paper's types 1-6 (type 7 would not fit), placed at random
    let mut powder = Powder::paper();
    powder.types.truncate(6);
    let l = settings.box_length;
    let counts = powder.counts(l, 0.6);
    let placed = MixedPlacement::default().place(&powder, &counts, l)?;
    let mut sim = Simulation::new(
        placed.grains,
        placed.domain,
        LinearSpringDashpot::example(),
        HertzWall::paper(),
        HierarchicalGrid::new(),
        EngineSettings::default(),
    )?;
    let preparation = prepare(
        &mut sim,
        l,
        &PreparationSettings {
            shrink_steps: settings.shrink_steps,
            max_relax_steps: settings.max_relax_steps,
            max_kinetic_energy_per_grain: 1e-6,
            ..PreparationSettings::default()
        },
        &mut |_| {},
    )?;
    // shear: top wall at v_aff = (γ̇ t_col / t_col) L
    let t_col = (1.0 / 17e6f64).sqrt();
    let v_aff = settings.strain_rate_tcol / t_col * l;
    sim.set_wall_velocity(WallSide::Top, Vec3::new(v_aff, 0.0, 0.0));
    sim.set_clock(0, 0.0);
    let mut rows = Vec::with_capacity(settings.samples + 1);
    for k in 0..=settings.samples {
        if k > 0 {
            sim.run(settings.steps_per_sample)?;
        }
        let strain = v_aff * sim.time() / l;
        rows.push(
            sim.with_snapshot(|s| ThermoRow::measure(s, &ThermoSettings::default(), strain))?,
        );
    }
    Ok(Outcome {
        grains: sim.grains().len(),
        preparation,
        wall_speed: v_aff,
        rows,
    })
}

fn main() -> Result<(), Box<dyn Error>> {
    let out = run(&Settings::default())?;
    println!(
        "prepared {} grains with the linear law: converged {}, max|F|/<F> {:.2e}",
        out.grains, out.preparation.converged, out.preparation.force_ratio
    );
    for row in &out.rows {
        println!(
            "step {:4}  gamma {:.4}  P/k_n {:.4e}  tau/k_n {:.4e}  contacts {}",
            row.step,
            row.strain,
            row.P_kn,
            row.shear_stress_kn(),
            row.contacts
        );
    }
    Ok(())
}
