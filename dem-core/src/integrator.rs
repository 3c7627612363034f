//! The integrator seam: what the stepping engine asks of a time integrator, and the
//! hooks a thermostat or a minimizer uses between steps.
//!
//! The engine ([`Simulation`](crate::Simulation)) runs every step in its own fused,
//! parallel passes over the grains and calls the integrator's per-grain kernels inside
//! them, monomorphized (no `dyn`, no pass of its own). One step, in LAMMPS's order
//! (SPEC, `fix nve/sphere` + `fix viscous`):
//!
//! 1. [`Integrator::first_half`]: `v += (δt/2) F/m`, `ω += (δt/2) τ/I`, `r += δt v`
//!    (the engine wraps `r` into the box and measures the drift for the skin check);
//! 2. the engine updates the neighbor lists when a grain may have moved more than half
//!    the skin;
//! 3. the engine evaluates the forces with the half-step velocities (pair law, wall
//!    law, global damping `−c v`);
//! 4. [`Integrator::second_half`]: `v += (δt/2) F/m`, `ω += (δt/2) τ/I`, in the same
//!    pass over the grains as each grain's gather of its forces (and, within a
//!    [`run`](crate::Simulation::run), beside the next step's first half).
//!
//! The time step has one source of truth, the engine's
//! [`EngineSettings::time_step`](crate::EngineSettings::time_step): the engine hands it
//! to the kernels as a [`StepSize`], and a hook changes it through
//! [`StepContext::set_time_step`] (or a caller through
//! [`Simulation::set_time_step`](crate::Simulation::set_time_step)).
//!
//! A [`StepHook`] acts between steps on what a thermostat or a minimizer may change
//! (velocities and spins, the time step), with the forces, masses and clock to read:
//! FIRE's velocity mixing and the damped relaxation of [`prepare`](crate::prepare()) are
//! hooks. [`NoHook`] does nothing and costs nothing: [`run`](crate::Simulation::run)
//! is [`run_with`](crate::Simulation::run_with) with it.

use crate::error::CoreError;
use crate::vector::Vec3;

/// The time step of a pass and its half, computed once per pass (so that every kernel
/// of the pass uses the same bits).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSize {
    /// The time step `δt`.
    pub dt: f64,
    /// The half kick's `δt/2`.
    pub half_dt: f64,
}

impl StepSize {
    /// The step size of a time step `dt`.
    #[inline(always)]
    pub fn new(dt: f64) -> Self {
        Self {
            dt,
            half_dt: 0.5 * dt,
        }
    }
}

/// What a kick reads of one grain: the force and torque on it, its mass and its
/// inverse moment of inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrainLoad {
    /// Total force on the grain (damping included).
    pub force: Vec3,
    /// Total torque on the grain.
    pub torque: Vec3,
    /// Mass.
    pub mass: f64,
    /// Inverse moment of inertia `1/I`.
    pub inverse_inertia: f64,
}

/// A time integrator: the per-grain kernels the engine calls inside its fused passes.
///
/// The kernels take and return values (no references into the engine's arrays), so
/// that the engine keeps each grain's state in registers and stores it once; they
/// must be `#[inline(always)]` for the passes to stay one loop. The blow-up guard
/// checks the velocities and spins after [`second_half`](Self::second_half) for
/// non-finite values: a kernel must carry a non-finite force into them (as any kick
/// does).
pub trait Integrator: Send + Sync {
    /// The first half of a step of one grain, before the forces: returns its new
    /// position (not yet wrapped into the box), velocity and spin.
    fn first_half(
        &self,
        step: StepSize,
        position: Vec3,
        velocity: Vec3,
        spin: Vec3,
        load: GrainLoad,
    ) -> (Vec3, Vec3, Vec3);

    /// The second half of a step of one grain, after the forces: returns its new
    /// velocity and spin.
    fn second_half(
        &self,
        step: StepSize,
        velocity: Vec3,
        spin: Vec3,
        load: GrainLoad,
    ) -> (Vec3, Vec3);

    /// The velocity and spin the last force evaluation saw, from those after
    /// [`second_half`](Self::second_half) with the same load (exact to round-off), for
    /// contacts evaluated again from the state.
    fn before_second_half(
        &self,
        step: StepSize,
        velocity: Vec3,
        spin: Vec3,
        load: GrainLoad,
    ) -> (Vec3, Vec3);
}

/// Velocity Verlet with rotation in LAMMPS's order (`fix nve/sphere`): the engine's
/// default integrator.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct VelocityVerlet;

/// The velocity change of a half kick, `(δt/2) F/m` (one expression everywhere, so
/// that taking a kick back is exact to round-off).
#[inline(always)]
fn velocity_kick(force: Vec3, half_dt: f64, mass: f64) -> Vec3 {
    force * (half_dt / mass)
}

/// The spin change of a half kick, `(δt/2) τ/I`.
#[inline(always)]
fn spin_kick(torque: Vec3, half_dt: f64, inverse_inertia: f64) -> Vec3 {
    torque * (half_dt * inverse_inertia)
}

impl Integrator for VelocityVerlet {
    #[inline(always)]
    fn first_half(
        &self,
        step: StepSize,
        position: Vec3,
        velocity: Vec3,
        spin: Vec3,
        load: GrainLoad,
    ) -> (Vec3, Vec3, Vec3) {
        let velocity = velocity + velocity_kick(load.force, step.half_dt, load.mass);
        let spin = spin + spin_kick(load.torque, step.half_dt, load.inverse_inertia);
        (position + velocity * step.dt, velocity, spin)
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
            velocity + velocity_kick(load.force, step.half_dt, load.mass),
            spin + spin_kick(load.torque, step.half_dt, load.inverse_inertia),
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
            velocity - velocity_kick(load.force, step.half_dt, load.mass),
            spin - spin_kick(load.torque, step.half_dt, load.inverse_inertia),
        )
    }
}

/// What a [`StepHook`] may read and change between steps.
pub struct StepContext<'a> {
    /// Steps taken so far.
    pub step: u64,
    /// Simulated time so far.
    pub time: f64,
    /// Grain ids (the grains' order changes when the engine re-orders them; a hook that
    /// keeps per-grain state or draws per-grain random numbers keys them by id).
    pub id: &'a [u64],
    /// Positions (wrapped into the box).
    pub position: &'a [Vec3],
    /// Velocities (to change).
    pub velocity: &'a mut [Vec3],
    /// Spins (to change).
    pub spin: &'a mut [Vec3],
    /// Forces of the last evaluation (damping included).
    pub force: &'a [Vec3],
    /// Torques of the last evaluation.
    pub torque: &'a [Vec3],
    /// Masses.
    pub mass: &'a [f64],
    /// Inverse moments of inertia.
    pub inverse_inertia: &'a [f64],
    /// The engine's time step (its one source of truth).
    pub(crate) time_step: &'a mut f64,
}

impl StepContext<'_> {
    /// The engine's time step.
    pub fn time_step(&self) -> f64 {
        *self.time_step
    }

    /// Changes the engine's time step from the next step on.
    pub fn set_time_step(&mut self, dt: f64) -> Result<(), CoreError> {
        check_time_step(dt)?;
        *self.time_step = dt;
        Ok(())
    }
}

/// Fails unless `dt` is a valid time step (finite, above 0).
pub(crate) fn check_time_step(dt: f64) -> Result<(), CoreError> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(CoreError::InvalidSetting {
            key: "time_step",
            value: dt,
            allowed: "a finite value > 0",
        })
    }
}

/// Actions between the steps of a [`run_with`](crate::Simulation::run_with), with
/// no-op defaults (a thermostat, a minimizer).
pub trait StepHook {
    /// Whether the hook acts at all. A hook that acts makes each step take its passes
    /// on its own (its first half is not fused into the last step's gather), so that
    /// the hook sees every step's end; only [`NoHook`] says no.
    const ACTS: bool = true;

    /// Before the step's first half.
    fn before_step(&mut self, _context: &mut StepContext<'_>) -> Result<(), CoreError> {
        Ok(())
    }

    /// After the step's second half (before a re-ordering that falls due after it).
    fn after_step(&mut self, _context: &mut StepContext<'_>) -> Result<(), CoreError> {
        Ok(())
    }
}

/// The hook that does nothing: [`run`](crate::Simulation::run) runs with it, its
/// steps fused.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NoHook;

impl StepHook for NoHook {
    const ACTS: bool = false;
}

impl<H: StepHook> StepHook for &mut H {
    const ACTS: bool = H::ACTS;

    fn before_step(&mut self, context: &mut StepContext<'_>) -> Result<(), CoreError> {
        (**self).before_step(context)
    }

    fn after_step(&mut self, context: &mut StepContext<'_>) -> Result<(), CoreError> {
        (**self).after_step(context)
    }
}
