//! A contact law of your own, run through the whole study: a linear spring-dashpot
//! with a Coulomb-capped tangential spring (Cundall–Strack), implemented here against
//! `dem_core::PairLaw`, used with the paper's wall law and a hierarchical grid. One
//! call into `dem-study` prepares a small random packing, shears it, relaxes it and
//! writes the series, checkpoints, summary and figures; called again on a stopped
//! folder it continues from the newest checkpoint, bitwise as if never stopped.
//!
//! `cargo run --release -p dem-cli --example custom_law -- [DIR]`
//!
//! `dem-cli/tests/examples.rs` runs the same [`run`] on a smaller box, stops and
//! resumes it, and checks the physics.

use dem_contact::HertzWall;
use dem_core::{PairForce, PairGeometry, PairLaw, StepInfo, Vec3};
use dem_io::config::Config;
use dem_neighbor::HierarchicalGrid;
use dem_study::{Outcome, RunOptions, StudyError};
use std::path::Path;

/// Linear spring-dashpot: `F_n = (k δ − η v_n) n̂`, tangential spring `−k_t ξ` capped at
/// `μ |F_n|`.
#[derive(Debug, Clone, Copy)]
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

/// The example's study: types 1–6 of the paper's powder (weight percents renormalized
/// without type 7) placed at random in a box of side `box_length`, a short preparation,
/// a shear at `γ̇ t_col = 2.4e-3` and a short relaxation.
pub fn study(box_length: f64) -> Result<Config, dem_io::ConfigError> {
    Config::from_toml_str(&format!(
        r#"
[powder]
volume_fraction = 0.6
types = [
    {{ diameter = 1.0, mass = 1.0, weight_percent = 0.3009 }},
    {{ diameter = 1.23, mass = 2.504, weight_percent = 1.5045 }},
    {{ diameter = 1.944, mass = 5.161, weight_percent = 4.7141 }},
    {{ diameter = 2.212, mass = 4.12, weight_percent = 55.5667 }},
    {{ diameter = 3.998, mass = 41.85, weight_percent = 27.0812 }},
    {{ diameter = 4.269, mass = 48.16, weight_percent = 10.8326 }},
]

[box]
length = {box_length}

[preparation]
start = "mixed"
type_order = [1, 2, 3, 4, 5, 6]
kinetic_energy_per_grain = 1e-6
check_every = 250
shrink_steps = 1500
max_steps = 8000

[shear]
strain_rate_tcol = 2.4e-3
strain = 0.05
relax = true
relax_steps = 300

[sampling]
interval_steps = 150
cube = 5.0
profile_layers = 5
temperature_layers = 5
steady_window_strain = 0.025

[output]
dump_interval = 0
checkpoint_interval_steps = 250
checkpoint_interval_minutes = 0.0
"#
    ))
}

/// Runs `config` with the linear law into `dir` (continuing what a stopped run left
/// there).
pub fn run(config: &Config, dir: &Path, options: &RunOptions<'_>) -> Result<Outcome, StudyError> {
    dem_study::run(
        config,
        LinearSpringDashpot::example(),
        HertzWall::paper(),
        HierarchicalGrid::new,
        dir,
        options,
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "runs/custom_law".into());
    let outcome = run(&study(14.0)?, Path::new(&dir), &RunOptions::default())?;
    println!("{outcome:?}: thermo.csv, summary.json and plots/ in {dir}");
    Ok(())
}
