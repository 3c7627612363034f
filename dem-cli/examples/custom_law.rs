//! A contact law of your own, plugged into the engine: a linear spring-dashpot with a
//! Coulomb-capped tangential spring (Cundall–Strack), implemented here against
//! `dem_core::PairLaw`, used with the paper's wall law, a hierarchical grid and a small
//! random packing sheared for a few hundred steps.
//!
//! `cargo run --release -p dem-cli --example custom_law`

use dem_analysis::{ThermoRow, ThermoSettings};
use dem_contact::HertzWall;
use dem_core::{
    EngineSettings, MixedPlacement, PairForce, PairGeometry, PairLaw, Powder, PreparationSettings,
    Simulation, StepInfo, Vec3, WallSide, prepare,
};
use dem_neighbor::HierarchicalGrid;

/// Linear spring-dashpot: `F_n = (k δ − η v_n) n̂`, tangential spring `−k_t ξ` capped at
/// `μ |F_n|`.
struct LinearSpringDashpot {
    /// Normal stiffness `k` (force per length).
    stiffness: f64,
    /// Normal damping `η` (mass per time).
    damping: f64,
    /// Tangential stiffness `k_t`.
    tangential_stiffness: f64,
    /// Friction `μ`.
    friction: f64,
}

/// The tangential spring `ξ` of a contact (its history).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
struct Spring(Vec3);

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

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // a small box of the paper's types 1-6 (type 7 would not fit), placed at random
    let mut powder = Powder::paper();
    powder.types.truncate(6);
    let l = 14.0;
    let counts = powder.counts(l, 0.6);
    let placed = MixedPlacement::default().place(&powder, &counts, l)?;
    let law = LinearSpringDashpot {
        stiffness: 2e5,
        damping: 20.0,
        tangential_stiffness: 1e5,
        friction: 0.5,
    };
    let mut sim = Simulation::new(
        placed.grains,
        placed.domain,
        law,
        HertzWall::paper(),
        HierarchicalGrid::new(),
        EngineSettings::default(),
    )?;
    let outcome = prepare(
        &mut sim,
        l,
        &PreparationSettings {
            shrink_steps: 3000,
            max_relax_steps: 20_000,
            max_kinetic_energy_per_grain: 1e-6,
            ..PreparationSettings::default()
        },
        &mut |_| {},
    )?;
    println!(
        "prepared {} grains with the linear law: converged {}, max|F|/<F> {:.2e}",
        sim.grains().len(),
        outcome.converged,
        outcome.force_ratio
    );
    // shear: top wall at v_aff = (γ̇ t_col / t_col) L
    let t_col = (1.0 / 17e6f64).sqrt();
    let v_aff = 2.4e-3 / t_col * l;
    sim.set_wall_velocity(WallSide::Top, Vec3::new(v_aff, 0.0, 0.0));
    sim.set_clock(0, 0.0);
    for k in 0..=4 {
        if k > 0 {
            sim.run(250)?;
        }
        let strain = v_aff * sim.time() / l;
        let row =
            sim.with_snapshot(|s| ThermoRow::measure(s, &ThermoSettings::default(), strain))?;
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
