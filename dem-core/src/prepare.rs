//! The preparation protocol (SPEC steps 2–3): shrink the elongated box along x to its
//! final length with the walls in place (damped dynamics with an affine remap of x),
//! then bring the packing to mechanical equilibrium with FIRE (default) or damped
//! dynamics (Bitzek et al. 2006: velocity Verlet plus velocity mixing
//! toward the force and a quench whenever the power `Σ F·v + τ·ω` turns negative).
//!
//! Equilibrium criterion, checked every `check_interval` steps: the largest net force
//! on a grain relative to the mean normal contact force is below `max_force_ratio`,
//! and the kinetic energy per grain (translation plus rotation) is below
//! `max_kinetic_energy_per_grain`.

use crate::error::CoreError;
use crate::integrator::{Integrator, StepContext, StepHook, VelocityVerlet};
use crate::law::{PairLaw, WallLaw};
use crate::neighbor::NeighborFinder;
use crate::sim::Simulation;
use crate::vector::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Grains per chunk of FIRE's parallel update: the power is summed chunk by chunk and
/// the chunks' sums in chunk order, the same for every thread count.
const FIRE_CHUNK: usize = 4096;

/// Settings of the FIRE minimizer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FireSettings {
    /// Largest time step FIRE may grow to, in units of the preparation time step.
    pub max_time_step_factor: f64,
    /// Initial mixing `α₀` (0.1).
    pub alpha_start: f64,
    /// Mixing decay `f_α` (0.99).
    pub alpha_decay: f64,
    /// Time-step growth `f_inc` (1.1).
    pub time_step_increase: f64,
    /// Time-step cut at a quench `f_dec` (0.5).
    pub time_step_decrease: f64,
    /// Steps of positive power before the time step may grow `N_min` (5).
    pub min_steps_before_increase: u32,
}

impl Default for FireSettings {
    fn default() -> Self {
        Self {
            max_time_step_factor: 2.0,
            alpha_start: 0.1,
            alpha_decay: 0.99,
            time_step_increase: 1.1,
            time_step_decrease: 0.5,
            min_steps_before_increase: 5,
        }
    }
}

/// How the packing is brought to mechanical equilibrium after the shrink.
///
/// A study file names it `"damped"` or `"fire"` (in this order in its error messages).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RelaxationMethod {
    /// Damped dynamics: velocities and spins scaled by `exp(−ζ δt)` each step, with
    /// `ζ = shrink_damping_rate`.
    Damped,
    /// The FIRE minimizer (velocity mixing toward the force, quench on negative power).
    #[default]
    Fire,
}

/// Settings of the preparation protocol.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PreparationSettings {
    /// Time step during preparation (the Hertz contacts at small overlaps are much
    /// softer than `t_col` suggests; default 5e-5).
    pub time_step: f64,
    /// Steps over which the box shrinks along x to its final length (geometric
    /// progression of the length, so the compression rate is constant).
    pub shrink_steps: u64,
    /// Viscous damping rate `ζ` applied to every grain during the shrink (velocities
    /// and spins scaled by `exp(−ζ δt)` each step, the same relative damping for every
    /// mass). FIRE is not used while the box moves: with a driven box its global power
    /// rarely turns negative and kinetic energy would pile up.
    pub shrink_damping_rate: f64,
    /// How equilibrium is reached after the shrink.
    pub relaxation: RelaxationMethod,
    /// Largest number of relaxation steps after the shrink.
    pub max_relax_steps: u64,
    /// Equilibrium: largest net force over mean normal contact force.
    pub max_force_ratio: f64,
    /// Equilibrium: kinetic energy per grain (units `m d² / t²`).
    pub max_kinetic_energy_per_grain: f64,
    /// Steps between checks of the criterion (and progress reports).
    pub check_interval: u64,
    /// The minimizer.
    pub fire: FireSettings,
}

impl Default for PreparationSettings {
    fn default() -> Self {
        Self {
            time_step: 5e-5,
            shrink_steps: 20_000,
            shrink_damping_rate: 50.0,
            relaxation: RelaxationMethod::Fire,
            max_relax_steps: 200_000,
            max_force_ratio: 1e-3,
            max_kinetic_energy_per_grain: 1e-10,
            check_interval: 200,
            fire: FireSettings::default(),
        }
    }
}

impl PreparationSettings {
    /// Checks every setting.
    pub fn validate(&self) -> Result<(), CoreError> {
        let positive = |key: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(CoreError::InvalidSetting {
                    key,
                    value: v,
                    allowed: "a finite value > 0",
                })
            }
        };
        positive("preparation.time_step", self.time_step)?;
        if !(self.shrink_damping_rate.is_finite() && self.shrink_damping_rate >= 0.0) {
            return Err(CoreError::InvalidSetting {
                key: "preparation.shrink_damping_rate",
                value: self.shrink_damping_rate,
                allowed: "a finite value >= 0",
            });
        }
        positive("preparation.max_force_ratio", self.max_force_ratio)?;
        positive(
            "preparation.max_kinetic_energy_per_grain",
            self.max_kinetic_energy_per_grain,
        )?;
        positive(
            "preparation.fire.max_time_step_factor",
            self.fire.max_time_step_factor,
        )?;
        if self.check_interval == 0 {
            return Err(CoreError::InvalidSetting {
                key: "preparation.check_interval",
                value: 0.0,
                allowed: "at least 1",
            });
        }
        Ok(())
    }
}

/// Which stage the protocol is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PreparationStage {
    /// Shrinking the box along x.
    Shrink,
    /// Relaxing to equilibrium.
    Relax,
}

/// Where the protocol stands (passed to the progress callback).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PreparationProgress {
    /// Stage.
    pub stage: PreparationStage,
    /// Steps done in this stage.
    pub step: u64,
    /// Steps planned for this stage (the maximum, for relaxation).
    pub planned: u64,
    /// Current box length along x.
    pub length_x: f64,
    /// Largest net force over mean normal contact force.
    pub force_ratio: f64,
    /// Kinetic energy per grain.
    pub kinetic_energy_per_grain: f64,
    /// Touching pairs.
    pub contacts: usize,
}

/// How the protocol ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PreparationOutcome {
    /// Steps of the shrink.
    pub shrink_steps: u64,
    /// Steps of the relaxation.
    pub relax_steps: u64,
    /// Whether the equilibrium criterion was met.
    pub converged: bool,
    /// Largest net force over mean normal contact force at the end.
    pub force_ratio: f64,
    /// Kinetic energy per grain at the end.
    pub kinetic_energy_per_grain: f64,
    /// The thresholds used.
    pub max_force_ratio: f64,
    /// The threshold used for the kinetic energy.
    pub max_kinetic_energy_per_grain: f64,
}

/// Largest net force over mean normal contact force, kinetic energy per grain, and
/// the number of touching pairs.
pub fn equilibrium_measures<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator>(
    sim: &Simulation<P, W, N, I>,
) -> (f64, f64, usize) {
    let g = sim.grains();
    let list = sim.contacts();
    let contacts = list.pairs.len();
    let sum: f64 = list.pairs.iter().map(|c| c.normal_force.norm()).sum();
    let max_force = g.force.iter().map(|f| f.norm()).fold(0.0, f64::max);
    let ratio = if contacts > 0 {
        max_force / (sum / contacts as f64)
    } else {
        0.0
    };
    let n = g.len().max(1) as f64;
    let kinetic = (g.translational_kinetic_energy() + g.rotational_kinetic_energy()) / n;
    (ratio, kinetic, contacts)
}

/// The minimizer's own state (kept in a [`PreparationState`], so checkpoints carry it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FireState {
    /// Current mixing `α`.
    pub alpha: f64,
    /// Current time step.
    pub time_step: f64,
    /// Consecutive steps of positive power.
    pub positive_steps: u32,
}

/// FIRE's velocity mixing as a step hook: after each step, the power decides between
/// mixing the velocities toward the forces (and, after enough such steps, a longer
/// time step) and a quench (velocities to zero, a shorter time step).
struct FireHook<'a> {
    settings: &'a FireSettings,
    state: &'a mut FireState,
    max_time_step: f64,
}

impl StepHook for FireHook<'_> {
    fn after_step(&mut self, context: &mut StepContext<'_>) -> Result<(), CoreError> {
        let dt = self.update(
            context.force,
            context.torque,
            context.velocity,
            context.spin,
        );
        context.set_time_step(dt)
    }
}

impl FireHook<'_> {
    /// One FIRE velocity update after a step; returns the time step for the next one.
    fn update(
        &mut self,
        force: &[Vec3],
        torque: &[Vec3],
        velocity: &mut [Vec3],
        spin: &mut [Vec3],
    ) -> f64 {
        // P = Σ F·v + Σ τ·ω, each sum chunk by chunk (parallel) and then over the
        // chunks in order (deterministic)
        let chunk_sums = |a: &[Vec3], b: &[Vec3]| -> f64 {
            let sums: Vec<f64> = a
                .par_chunks(FIRE_CHUNK)
                .zip(b.par_chunks(FIRE_CHUNK))
                .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x.dot(y)).sum::<f64>())
                .collect();
            sums.iter().sum()
        };
        let power = chunk_sums(force, velocity) + chunk_sums(torque, spin);
        let state = &mut *self.state;
        if power > 0.0 {
            let a = state.alpha;
            let mix = |v: &mut Vec3, f: &Vec3| {
                let fn_ = f.norm();
                if fn_ > 0.0 {
                    *v = *v * (1.0 - a) + f * (a * v.norm() / fn_);
                }
            };
            velocity
                .par_chunks_mut(FIRE_CHUNK)
                .zip(force.par_chunks(FIRE_CHUNK))
                .for_each(|(v, f)| v.iter_mut().zip(f).for_each(|(v, f)| mix(v, f)));
            spin.par_chunks_mut(FIRE_CHUNK)
                .zip(torque.par_chunks(FIRE_CHUNK))
                .for_each(|(w, t)| w.iter_mut().zip(t).for_each(|(w, t)| mix(w, t)));
            state.positive_steps += 1;
            if state.positive_steps > self.settings.min_steps_before_increase {
                state.time_step =
                    (state.time_step * self.settings.time_step_increase).min(self.max_time_step);
                state.alpha *= self.settings.alpha_decay;
            }
        } else {
            velocity.par_iter_mut().for_each(|v| *v = Vec3::zeros());
            spin.par_iter_mut().for_each(|w| *w = Vec3::zeros());
            state.time_step *= self.settings.time_step_decrease;
            state.alpha = self.settings.alpha_start;
            state.positive_steps = 0;
        }
        state.time_step
    }
}

/// Damped dynamics as a step hook: after each step, velocities and spins scaled by
/// `keep` (`exp(−ζ δt)`).
struct DampingHook {
    keep: f64,
}

impl StepHook for DampingHook {
    fn after_step(&mut self, context: &mut StepContext<'_>) -> Result<(), CoreError> {
        let keep = self.keep;
        context.velocity.iter_mut().for_each(|x| *x *= keep);
        context.spin.iter_mut().for_each(|x| *x *= keep);
        Ok(())
    }
}

/// Where a preparation stands: with the engine's state (grains, box, histories, time
/// step), enough to continue it exactly. Checkpoints of a preparation carry it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PreparationState {
    /// The stage the next step belongs to.
    pub stage: PreparationStage,
    /// Box length along x when the shrink started.
    pub start_length_x: f64,
    /// Box length along x at the end of the shrink.
    pub final_length_x: f64,
    /// Steps the shrink takes.
    pub shrink_steps: u64,
    /// Shrink steps done.
    pub shrink_steps_done: u64,
    /// Relaxation steps done.
    pub relax_steps_done: u64,
    /// The minimizer's state.
    pub fire: FireState,
    /// Largest net force over mean normal contact force at the last check.
    pub force_ratio: f64,
    /// Kinetic energy per grain at the last check.
    pub kinetic_energy_per_grain: f64,
    /// The engine's own time step, restored at the end of the protocol.
    pub engine_time_step: f64,
    /// Wall-clock seconds the protocol has run so far, over all the processes that
    /// continued it (kept by the caller: the protocol does not time itself).
    pub wall_time_s: f64,
}

impl PreparationState {
    /// The state before the first step: the box of `sim` shrinks along x to
    /// `final_length_x` over `settings.shrink_steps`.
    pub fn start<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator>(
        sim: &Simulation<P, W, N, I>,
        final_length_x: f64,
        settings: &PreparationSettings,
    ) -> Result<Self, CoreError> {
        settings.validate()?;
        let start_length_x = sim.domain().lengths().x;
        if !(final_length_x.is_finite() && final_length_x > 0.0 && final_length_x <= start_length_x)
        {
            return Err(CoreError::InvalidSetting {
                key: "final box length along x",
                value: final_length_x,
                allowed: "a finite value > 0, not larger than the placed box",
            });
        }
        Ok(Self {
            stage: PreparationStage::Shrink,
            start_length_x,
            final_length_x,
            shrink_steps: settings.shrink_steps.max(1),
            shrink_steps_done: 0,
            relax_steps_done: 0,
            fire: FireState {
                alpha: settings.fire.alpha_start,
                time_step: settings.time_step,
                positive_steps: 0,
            },
            force_ratio: f64::NAN,
            kinetic_energy_per_grain: f64::NAN,
            engine_time_step: sim.settings().time_step,
            wall_time_s: 0.0,
        })
    }

    /// Steps done in both stages.
    pub fn steps_done(&self) -> u64 {
        self.shrink_steps_done + self.relax_steps_done
    }
}

/// What the callback of [`prepare_from`] asks for after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PreparationControl {
    /// Go on.
    Continue,
    /// Stop now (the state passed to the callback is where a later call continues).
    Stop,
}

/// The callback of [`prepare_from`]: after every step, the engine, the updated state
/// and (at checks) the progress; returns whether to go on.
pub type PreparationCallback<'a, P, W, N, I = VelocityVerlet> = dyn FnMut(
        &mut Simulation<P, W, N, I>,
        &PreparationState,
        Option<&PreparationProgress>,
    ) -> PreparationControl
    + 'a;

/// How [`prepare_from`] ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PreparationEnd {
    /// The protocol ran to its end (converged or out of relaxation steps); the engine's
    /// time step is restored ([`PreparationState::engine_time_step`]).
    Done(PreparationOutcome),
    /// The callback asked to stop; the engine holds the preparation's time step.
    Stopped,
}

/// Runs the protocol on a simulation holding the placed grains in the elongated box:
/// shrinks x to `final_length_x`, then relaxes with FIRE until the criterion is met
/// or `max_relax_steps` have passed. The engine's time step is restored at the end.
/// `progress` is called every `check_interval` steps.
pub fn prepare<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator>(
    sim: &mut Simulation<P, W, N, I>,
    final_length_x: f64,
    settings: &PreparationSettings,
    progress: &mut dyn FnMut(&PreparationProgress),
) -> Result<PreparationOutcome, CoreError> {
    let mut state = PreparationState::start(sim, final_length_x, settings)?;
    match prepare_from(sim, &mut state, settings, &mut |_, _, p| {
        if let Some(p) = p {
            progress(p);
        }
        PreparationControl::Continue
    })? {
        PreparationEnd::Done(outcome) => Ok(outcome),
        PreparationEnd::Stopped => unreachable!("the callback never stops"),
    }
}

/// Runs (or continues) the protocol from `state`. After every step `control` gets the
/// engine, the updated state and, every `check_interval` steps of a stage (and at the
/// end of the shrink), the progress; it may re-order the grains or rebuild the
/// neighbor list (as at a checkpoint) and may stop the protocol. A simulation saved at
/// such a point and restored, with the saved state, continues bitwise as if never
/// stopped when the engine's neighbor list and grain order are those a restored engine
/// has (the caller re-orders before saving).
pub fn prepare_from<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator>(
    sim: &mut Simulation<P, W, N, I>,
    state: &mut PreparationState,
    settings: &PreparationSettings,
    control: &mut PreparationCallback<'_, P, W, N, I>,
) -> Result<PreparationEnd, CoreError> {
    settings.validate()?;
    let mut damping = DampingHook {
        keep: (-settings.shrink_damping_rate * settings.time_step).exp(),
    };
    let steps = state.shrink_steps;
    if state.stage == PreparationStage::Shrink {
        sim.set_time_step(settings.time_step)?;
        let factor = (state.final_length_x / state.start_length_x).powf(1.0 / steps as f64);
        while state.shrink_steps_done < steps {
            let step = state.shrink_steps_done + 1;
            let target = if step == steps {
                state.final_length_x / sim.domain().lengths().x
            } else {
                factor
            };
            sim.deform(Vec3::new(target, 1.0, 1.0))?;
            sim.run_with(1, &mut damping)?;
            state.shrink_steps_done = step;
            let mut report = None;
            if step % settings.check_interval == 0 || step == steps {
                let (force_ratio, kinetic, contacts) = equilibrium_measures(sim);
                state.force_ratio = force_ratio;
                state.kinetic_energy_per_grain = kinetic;
                report = Some(PreparationProgress {
                    stage: PreparationStage::Shrink,
                    step,
                    planned: steps,
                    length_x: sim.domain().lengths().x,
                    force_ratio,
                    kinetic_energy_per_grain: kinetic,
                    contacts,
                });
            }
            if step == steps {
                state.stage = PreparationStage::Relax;
            }
            if control(sim, state, report.as_ref()) == PreparationControl::Stop {
                return Ok(PreparationEnd::Stopped);
            }
        }
    }
    match settings.relaxation {
        RelaxationMethod::Fire => sim.set_time_step(state.fire.time_step)?,
        RelaxationMethod::Damped => sim.set_time_step(settings.time_step)?,
    }
    let max_time_step = settings.time_step * settings.fire.max_time_step_factor;
    let mut converged = false;
    while state.relax_steps_done < settings.max_relax_steps {
        match settings.relaxation {
            RelaxationMethod::Fire => sim.run_with(
                1,
                &mut FireHook {
                    settings: &settings.fire,
                    state: &mut state.fire,
                    max_time_step,
                },
            )?,
            RelaxationMethod::Damped => sim.run_with(1, &mut damping)?,
        }
        state.relax_steps_done += 1;
        let mut report = None;
        if state.relax_steps_done % settings.check_interval == 0 {
            let (ratio, ke, contacts) = equilibrium_measures(sim);
            state.force_ratio = ratio;
            state.kinetic_energy_per_grain = ke;
            report = Some(PreparationProgress {
                stage: PreparationStage::Relax,
                step: state.relax_steps_done,
                planned: settings.max_relax_steps,
                length_x: sim.domain().lengths().x,
                force_ratio: ratio,
                kinetic_energy_per_grain: ke,
                contacts,
            });
            converged =
                ratio < settings.max_force_ratio && ke < settings.max_kinetic_energy_per_grain;
        }
        let asked = control(sim, state, report.as_ref());
        if converged {
            break;
        }
        if asked == PreparationControl::Stop {
            return Ok(PreparationEnd::Stopped);
        }
    }
    if state.force_ratio.is_nan() {
        let (ratio, ke, _) = equilibrium_measures(sim);
        state.force_ratio = ratio;
        state.kinetic_energy_per_grain = ke;
    }
    sim.set_time_step(state.engine_time_step)?;
    Ok(PreparationEnd::Done(PreparationOutcome {
        shrink_steps: steps,
        relax_steps: state.relax_steps_done,
        converged,
        force_ratio: state.force_ratio,
        kinetic_energy_per_grain: state.kinetic_energy_per_grain,
        max_force_ratio: settings.max_force_ratio,
        max_kinetic_energy_per_grain: settings.max_kinetic_energy_per_grain,
    }))
}
