//! A step hook of your own, run through the whole study: a Langevin thermostat on the
//! grains' motion relative to the shear flow, written here against `dem_core::StepHook`
//! and handed to `dem_study::Study::with_hook`. The study prepares the packing as
//! usual; in the shear and relaxation stages the hook acts after every step, and
//! checkpoints and exact resume work as for any study.
//!
//! After each step of length `δt` each grain's velocity relative to the stream
//! `u(z) = γ̇ (z − z_bottom) x̂` (zero once the shear has ended) relaxes towards the bath
//! (an exact Ornstein–Uhlenbeck step):
//! `v ← u + (v − u) e^{−Γ δt} + sqrt(k_B T / m · (1 − e^{−2Γ δt})) ξ`,
//! with `ξ` three standard normal numbers drawn from the step number and the grain's
//! id (not from a generator's running state), so that a resumed run draws the same
//! numbers as the run that never stopped.
//!
//! `cargo run --release -p dem-cli --example langevin -- [STUDY.toml] [DIR]`
//!
//! `dem-cli/tests/examples.rs` runs [`run`] on the small test study, stops and resumes
//! it, and checks the bath's temperature on a gas.

use dem_contact::{HertzMindlin, HertzWall};
use dem_core::{CoreError, StepContext, StepHook, Vec3};
use dem_io::config::Config;
use dem_neighbor::HierarchicalGrid;
use dem_study::{Outcome, RunOptions, Scales, Study, StudyError};
use std::path::Path;

/// A Langevin bath on the grains' velocities relative to the affine shear flow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShearLangevin {
    /// The bath's temperature `k_B T` (energy units).
    pub temperature: f64,
    /// The friction rate `Γ` (per time unit) with which velocities relax to the bath.
    pub friction_rate: f64,
    /// The shear rate `γ̇` of the stream during the shear.
    pub strain_rate: f64,
    /// The height of the bottom wall, where the stream is at rest.
    pub bottom: f64,
    /// Steps of the shear: from this step on the stream is at rest (the relaxation).
    pub shear_steps: u64,
    /// Seed of the random numbers.
    pub seed: u64,
}

impl ShearLangevin {
    /// A bath at `temperature` with friction rate `friction_rate` for the study
    /// `config`: its shear rate and shear steps, the bottom wall at `z = 0` (where
    /// the study places its box).
    pub fn for_study(config: &Config, temperature: f64, friction_rate: f64, seed: u64) -> Self {
        let scales = Scales::of_config(config);
        Self {
            temperature,
            friction_rate,
            strain_rate: scales.strain_rate,
            bottom: 0.0,
            shear_steps: scales.steps_for_strain(config.shear.strain),
            seed,
        }
    }

    /// The stream velocity at height `z` after `step` steps.
    fn stream(&self, step: u64, z: f64) -> Vec3 {
        if step <= self.shear_steps {
            Vec3::new(self.strain_rate * (z - self.bottom), 0.0, 0.0)
        } else {
            Vec3::zeros()
        }
    }
}

impl StepHook for ShearLangevin {
    fn after_step(&mut self, c: &mut StepContext<'_>) -> Result<(), CoreError> {
        let keep = (-self.friction_rate * c.time_step()).exp();
        let spread = (1.0 - keep * keep).sqrt();
        for i in 0..c.velocity.len() {
            let u = self.stream(c.step, c.position[i].z);
            let sigma = (self.temperature / c.mass[i]).sqrt();
            let xi = normal3(self.seed, c.step, c.id[i]);
            c.velocity[i] = u + (c.velocity[i] - u) * keep + xi * (sigma * spread);
        }
        Ok(())
    }
}

/// SplitMix64's finalizer: a well-mixed 64-bit hash of `x`.
fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// A uniform number in (0, 1] from 53 bits of `x`.
fn unit(x: u64) -> f64 {
    ((x >> 11) + 1) as f64 / (1u64 << 53) as f64
}

/// Three independent standard normal numbers for grain `id` at step `step`
/// (Box–Muller on counter-based uniforms).
pub fn normal3(seed: u64, step: u64, id: u64) -> Vec3 {
    let base = mix(seed ^ mix(step ^ mix(id)));
    let mut z = [0.0; 4];
    for pair in 0..2 {
        let u1 = unit(mix(base.wrapping_add(2 * pair)));
        let u2 = unit(mix(base.wrapping_add(2 * pair + 1)));
        let r = (-2.0 * u1.ln()).sqrt();
        let phi = std::f64::consts::TAU * u2;
        z[2 * pair as usize] = r * phi.cos();
        z[2 * pair as usize + 1] = r * phi.sin();
    }
    Vec3::new(z[0], z[1], z[2])
}

/// Runs `config` with the paper's laws, a hierarchical grid and `bath` into `dir`
/// (continuing what a stopped run left there).
pub fn run(
    config: &Config,
    bath: ShearLangevin,
    dir: &Path,
    options: &RunOptions<'_>,
) -> Result<Outcome, StudyError> {
    let text = config
        .to_toml_string()
        .map_err(|e| StudyError::Failed(format!("cannot write the study as TOML: {e}")))?;
    Study::new(
        HertzMindlin::paper(),
        HertzWall::paper(),
        HierarchicalGrid::new,
    )
    .with_hook(bath)
    .run(&text, Path::new("."), dir, options)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let study = args.next().unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/small.toml").to_string()
    });
    let dir = args.next().unwrap_or_else(|| "runs/langevin".into());
    let text = std::fs::read_to_string(&study)?;
    let config = dem_study::parse(&text, &study, false)?;
    // a bath well above the shear's own granular temperature, relaxing in ~1000 steps
    let bath = ShearLangevin::for_study(&config, 1e-4, 1e-3 / config.engine.settings.time_step, 1);
    let outcome = run(&config, bath, Path::new(&dir), &RunOptions::default())?;
    println!("{outcome:?}: thermo.csv, summary.json and plots/ in {dir}");
    Ok(())
}
