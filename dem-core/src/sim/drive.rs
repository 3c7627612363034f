//! Walls that move along their normal: a prescribed velocity, or a pressure held by a
//! massive wall (issue 23). A wall's height and velocity are engine state (they are in
//! the [`Domain`](crate::Domain), so checkpoints carry them); how it is driven is a
//! setting, [`WallDrive`].
//!
//! A pressure-driven wall of mass `M` obeys `M dv/dt = G + P A n̂ − c v` along z, with
//! `G` the force of the grains on it (minus the sum of its contacts' forces on the
//! grains), `P A n̂` the external load (area `A = L_x L_y`, `n̂` the wall's normal into
//! the box) and `c = M γ` a dashpot. It is stepped with the grains as velocity Verlet:
//! a half kick `v ← e^{−γδt/2} v + (1 − e^{−γδt/2}) a/γ` (`dv/dt = a − γv` solved
//! over the half step with the load `a = (G + P A n̂)/M` held; `v + (δt/2) a` without
//! damping) before the drift `z ← z + δt v` and again after the forces, so that the state after a step is
//! a function of the positions, velocities and the forces of the state before it (a
//! resumed run recomputes those forces bitwise and needs nothing more).

use crate::domain::WallSide;
use crate::error::CoreError;
use crate::integrator::Integrator;
use crate::law::{PairLaw, WallLaw};
use crate::neighbor::NeighborFinder;
use crate::sim::Simulation;
use serde::{Deserialize, Serialize};

/// How a wall moves along its normal (z). Along its plane a wall moves with the
/// velocity set by [`Simulation::set_wall_shear_velocity`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub enum WallDrive {
    /// The wall holds its height (the paper's walls).
    #[default]
    Fixed,
    /// The wall moves with a prescribed normal velocity.
    Velocity(VelocityTable),
    /// The wall holds a normal pressure.
    Pressure(PressureControl),
}

/// A velocity `v_z(t)`, piecewise linear between its points and constant beyond its
/// ends (time `t` is the engine's time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VelocityTable {
    /// `(t, v_z)` points with strictly increasing `t`.
    pub points: Vec<(f64, f64)>,
}

impl VelocityTable {
    /// The velocity at time `t`.
    pub fn at(&self, t: f64) -> f64 {
        let p = &self.points;
        let Some(&(t0, v0)) = p.first() else {
            return 0.0;
        };
        if t <= t0 {
            return v0;
        }
        for w in p.windows(2) {
            let ((ta, va), (tb, vb)) = (w[0], w[1]);
            if t <= tb {
                return va + (vb - va) * (t - ta) / (tb - ta);
            }
        }
        p.last().map_or(v0, |&(_, v)| v)
    }

    /// The displacement `∫ v_z dt` from `t` to `t + dt`, exact for the piecewise-linear
    /// velocity (the trapezoid rule on every piece the interval meets).
    pub fn displacement(&self, t: f64, dt: f64) -> f64 {
        let end = t + dt;
        let mut knots: Vec<f64> = vec![t];
        knots.extend(
            self.points
                .iter()
                .map(|p| p.0)
                .filter(|&k| k > t && k < end),
        );
        knots.push(end);
        knots
            .windows(2)
            .map(|w| 0.5 * (self.at(w[0]) + self.at(w[1])) * (w[1] - w[0]))
            .sum()
    }
}

/// A wall of mass `M` under an external normal pressure, with a dashpot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PressureControl {
    /// Target normal pressure `P` (force per area, positive: pushing the wall into the
    /// box).
    pub pressure: f64,
    /// Wall mass `M`.
    pub mass: f64,
    /// Damping rate `γ = c / M` of the wall's normal velocity (1/time; 0: none).
    pub damping_rate: f64,
}

impl WallDrive {
    /// Checks the drive's parameters.
    pub fn validate(&self) -> Result<(), CoreError> {
        let bad = |key: &'static str, value: f64, allowed: &'static str| {
            Err(CoreError::InvalidSetting {
                key,
                value,
                allowed,
            })
        };
        match self {
            Self::Fixed => Ok(()),
            Self::Velocity(table) => {
                if table.points.is_empty() {
                    return bad("velocity table", 0.0, "at least one (t, v_z) point");
                }
                for &(t, v) in &table.points {
                    if !t.is_finite() {
                        return bad("velocity table time", t, "finite times");
                    }
                    if !v.is_finite() {
                        return bad("velocity table velocity", v, "finite velocities");
                    }
                }
                for w in table.points.windows(2) {
                    if w[1].0 <= w[0].0 {
                        return bad(
                            "velocity table time",
                            w[1].0,
                            "times strictly increasing from point to point",
                        );
                    }
                }
                Ok(())
            }
            Self::Pressure(c) => {
                if !(c.pressure.is_finite() && c.pressure >= 0.0) {
                    return bad("wall pressure", c.pressure, "a finite value >= 0");
                }
                if !(c.mass.is_finite() && c.mass > 0.0) {
                    return bad("wall mass", c.mass, "a finite value > 0");
                }
                if !(c.damping_rate.is_finite() && c.damping_rate >= 0.0) {
                    return bad("wall damping rate", c.damping_rate, "a finite value >= 0");
                }
                Ok(())
            }
        }
    }
}

/// The driven state of one wall of the engine.
#[derive(Debug, Clone, Default)]
pub(crate) struct DrivenWall {
    pub(crate) drive: WallDrive,
    /// Force of the grains on the wall along z at the last evaluation.
    pub(crate) load: f64,
    /// Whether `load` is that of the current forces (measured, or restored with them).
    pub(crate) load_known: bool,
    /// Height at the last neighbor rebuild.
    pub(crate) reference_z: f64,
}

impl<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> Simulation<P, W, N, I> {
    /// Sets how the wall on `side` moves along z (every wall on that side; none: no
    /// effect). A wall switched to [`WallDrive::Fixed`] stops moving along z.
    pub fn set_wall_drive(&mut self, side: WallSide, drive: WallDrive) -> Result<(), CoreError> {
        drive.validate()?;
        let n = self.domain.walls.len();
        self.driven.resize(n, DrivenWall::default());
        let mut unknown = false;
        for (w, d) in self.domain.walls.iter_mut().zip(self.driven.iter_mut()) {
            if w.side == side {
                if drive == WallDrive::Fixed {
                    w.velocity.z = 0.0;
                }
                unknown |= drive != WallDrive::Fixed && !d.load_known;
                d.drive = drive.clone();
                d.reference_z = w.z;
            }
        }
        // a pressure wall kicks with the load of the current forces: unless it is
        // known (measured by a step, or restored from a checkpoint, where setting the
        // drive again must change nothing), the forces are evaluated anew first
        if unknown {
            self.forces_current = false;
        }
        Ok(())
    }

    /// How the wall on `side` moves along z.
    pub fn wall_drive(&self, side: WallSide) -> WallDrive {
        self.domain
            .walls
            .iter()
            .zip(&self.driven)
            .find(|(w, _)| w.side == side)
            .map(|(_, d)| d.drive.clone())
            .unwrap_or_default()
    }

    /// Sets the velocity of the wall on `side` along its plane, keeping its normal
    /// velocity (which its [`WallDrive`] sets).
    pub fn set_wall_shear_velocity(&mut self, side: WallSide, vx: f64, vy: f64) {
        for w in self.domain.walls.iter_mut().filter(|w| w.side == side) {
            w.velocity.x = vx;
            w.velocity.y = vy;
        }
    }

    /// The mass of the whole system, every grain's summed in the order of their ids
    /// (so the same on any storage order and, split over ranks, on every rank and any
    /// rank count; collective when split).
    pub fn total_mass(&mut self) -> f64 {
        let owned = self.owned();
        let g = &self.grains;
        let mine: Vec<(u64, f64)> = g.id[..owned]
            .iter()
            .copied()
            .zip(g.mass[..owned].iter().copied())
            .collect();
        let mut by_id = match self.split.as_mut() {
            Some(split) => split.share_by_id(&mine),
            None => mine,
        };
        by_id.sort_unstable_by_key(|g| g.0);
        by_id.iter().map(|g| g.1).sum()
    }

    /// Whether any wall moves along z.
    pub(crate) fn walls_driven(&self) -> bool {
        self.driven.iter().any(|d| d.drive != WallDrive::Fixed)
    }

    /// The force of the grains on each driven wall along z, from the wall forces of
    /// the last evaluation, summed in the order of the grains' ids. Split over ranks
    /// (collective), every rank sums the terms of every rank's grains in that order, so
    /// the load is the same on every rank and on any rank count.
    pub(crate) fn measure_wall_loads(&mut self) {
        if !self.walls_driven() {
            return;
        }
        // summed in the order of the grains' ids, so that the sum does not depend on
        // the grains' order in memory (a resumed run re-orders them) nor on the ranks
        // (into a buffer kept between steps: this runs every step of a driven wall)
        let mut terms = std::mem::take(&mut self.load_terms);
        terms.clear();
        let owned = self.owned();
        terms.extend(
            self.wall_candidates
                .iter()
                .zip(&self.wall_forces)
                .filter(|(c, _)| (c.grain as usize) < owned)
                .map(|(c, wf)| {
                    (
                        c.wall,
                        self.grains.id[c.grain as usize],
                        wf.normal.z + wf.tangential.z,
                    )
                })
                .filter(|t| t.2 != 0.0),
        );
        if let Some(split) = self.split.as_mut() {
            split.share_load_terms(&mut terms);
        }
        terms.sort_unstable_by_key(|t| (t.0, t.1));
        for d in &mut self.driven {
            d.load = 0.0;
            d.load_known = true;
        }
        for &(w, _, f) in &terms {
            if let Some(d) = self.driven.get_mut(w as usize) {
                d.load -= f;
            }
        }
        self.load_terms = terms;
    }

    /// The loads of the driven walls at the last evaluation, for a checkpoint: the force
    /// of the grains on each along z (walls that do not move along z are left out).
    pub fn wall_loads(&self) -> Vec<(WallSide, f64)> {
        self.domain
            .walls
            .iter()
            .zip(&self.driven)
            .filter(|(_, d)| d.drive != WallDrive::Fixed && d.load_known)
            .map(|(w, d)| (w.side, d.load))
            .collect()
    }

    /// Restores the loads [`wall_loads`](Self::wall_loads) saved with the state just
    /// restored, so that a wall driven again kicks as the saved run would have.
    pub fn restore_wall_loads(&mut self, loads: &[(WallSide, f64)]) {
        let n = self.domain.walls.len();
        self.driven.resize(n, DrivenWall::default());
        for &(side, load) in loads {
            for (w, d) in self.domain.walls.iter().zip(self.driven.iter_mut()) {
                if w.side == side {
                    d.load = load;
                    d.load_known = true;
                }
            }
        }
    }

    /// The half kick of the pressure walls' velocities with the last loads.
    pub(crate) fn kick_walls(&mut self) {
        let dt = self.settings.time_step;
        let area = {
            let l = self.domain.lengths();
            l.x * l.y
        };
        for (w, d) in self.domain.walls.iter_mut().zip(&self.driven) {
            if let WallDrive::Pressure(c) = &d.drive {
                let push = c.pressure * area * w.normal().z;
                let acceleration = (d.load + push) / c.mass;
                let gamma = c.damping_rate;
                w.velocity.z = if gamma > 0.0 {
                    // dv/dt = a − γ v solved over the half step with the load held
                    let decay = (-0.5 * gamma * dt).exp();
                    decay * w.velocity.z + (1.0 - decay) * acceleration / gamma
                } else {
                    w.velocity.z + 0.5 * dt * acceleration
                };
            }
        }
    }

    /// The drift of the driven walls over the step from time `t`; the box's z bounds
    /// follow the walls (the stress volume and the dumps' box with them).
    pub(crate) fn drift_walls(&mut self, t: f64) {
        let dt = self.settings.time_step;
        for (w, d) in self.domain.walls.iter_mut().zip(&self.driven) {
            match &d.drive {
                WallDrive::Fixed => {}
                WallDrive::Velocity(table) => {
                    w.z += table.displacement(t, dt);
                    w.velocity.z = table.at(t + dt);
                }
                WallDrive::Pressure(_) => w.z += dt * w.velocity.z,
            }
        }
        for w in &self.domain.walls {
            match w.side {
                WallSide::Bottom => self.domain.lo.z = w.z,
                WallSide::Top => self.domain.hi.z = w.z,
            }
        }
    }

    /// The largest distance a driven wall moved since the last rebuild.
    pub(crate) fn wall_travel(&self) -> f64 {
        self.domain
            .walls
            .iter()
            .zip(&self.driven)
            .filter(|(_, d)| d.drive != WallDrive::Fixed)
            .map(|(w, d)| (w.z - d.reference_z).abs())
            .fold(0.0, f64::max)
    }

    /// Marks the walls' loads unknown (the forces went stale).
    pub(crate) fn forget_wall_loads(&mut self) {
        for d in &mut self.driven {
            d.load_known = false;
        }
    }

    /// Notes the driven walls' heights at a rebuild.
    pub(crate) fn note_wall_heights(&mut self) {
        for (w, d) in self.domain.walls.iter().zip(self.driven.iter_mut()) {
            d.reference_z = w.z;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::VelocityTable;

    /// The displacement is the exact integral of the piecewise-linear velocity, across
    /// a knot and beyond the table's ends.
    #[test]
    fn a_table_integrates_exactly_across_its_knots() {
        let table = VelocityTable {
            points: vec![(0.0, 0.0), (1.0, 2.0), (3.0, 2.0)],
        };
        assert_eq!(table.at(-1.0), 0.0);
        assert_eq!(table.at(0.5), 1.0);
        assert_eq!(table.at(10.0), 2.0);
        // from 0.5 to 1.5: 0.75 (the ramp from 1 to 2) + 1.0 (flat at 2)
        assert!((table.displacement(0.5, 1.0) - 1.75).abs() < 1e-15);
        assert!((table.displacement(2.5, 1.0) - 2.0).abs() < 1e-15);
        assert!((table.displacement(-1.0, 0.5) - 0.0).abs() < 1e-15);
    }
}
