//! The scales of a run, computed once: the collision time `t_col`, the strain rate
//! `γ̇`, the top wall speed `v_aff = γ̇ L` from the wall gap of the state actually
//! sheared, the steps a strain takes and the stability bound of the time step (SPEC,
//! "Units" and "Time step"). The study file's check (the time-step bound), every stage,
//! output and report read them from here: each formula is written once.

use super::Config;
use dem_core::Domain;

/// The scales of one run of a study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    /// Collision time `t_col = sqrt(m / (d k_n))` of the smallest grain type.
    pub t_col: f64,
    /// Imposed `γ̇ t_col`.
    pub strain_rate_tcol: f64,
    /// Strain rate `γ̇ = (γ̇ t_col) / t_col` (1/time).
    pub strain_rate: f64,
    /// Gap `L` between the walls (the box height along z) the strain is measured over.
    pub wall_gap: f64,
    /// Top wall speed `v_aff = γ̇ L`.
    pub wall_speed: f64,
    /// Time step `δt` of the shear.
    pub time_step: f64,
    /// Hertz contact duration of the smallest pair at the speed `v_aff`.
    pub hertz_time: f64,
    /// The oscillation time scale of a contact: `t_col`, shortened by the tangential
    /// spring where it is stiffer than the normal one
    /// ([`Config::tangential_stiffening`]); `t_col` itself for the paper's values.
    pub contact_time: f64,
    /// Stability bound of the time step:
    /// `engine.max_step_fraction · min(contact_time, t_Hertz)`.
    pub time_step_bound: f64,
}

impl Scales {
    /// The scales of `config` for a state whose walls are `wall_gap` apart.
    pub fn new(config: &Config, wall_gap: f64) -> Self {
        let t_col = config.t_col();
        let strain_rate = config.shear.strain_rate_tcol / t_col;
        let wall_speed = strain_rate * wall_gap;
        let hertz_time = if wall_speed > 0.0 {
            config.hertz_contact_time(wall_speed)
        } else {
            f64::INFINITY
        };
        let contact_time = config.contact_time();
        Self {
            t_col,
            strain_rate_tcol: config.shear.strain_rate_tcol,
            strain_rate,
            wall_gap,
            wall_speed,
            time_step: config.engine.settings.time_step,
            hertz_time,
            contact_time,
            time_step_bound: config.engine.max_step_fraction * contact_time.min(hertz_time),
        }
    }

    /// The scales of `config` for the box it describes (`box.length` between the walls).
    pub fn of_config(config: &Config) -> Self {
        Self::new(config, config.cell.length)
    }

    /// The scales of `config` for the state in `domain` (its height between the walls).
    pub fn of_domain(config: &Config, domain: &Domain) -> Self {
        Self::new(config, domain.lengths().z)
    }

    /// Strain per step `γ̇ δt`.
    pub fn strain_per_step(&self) -> f64 {
        self.strain_rate * self.time_step
    }

    /// Steps to reach strain `gamma`: `ceil(γ / (γ̇ δt))` (0 for a strain or rate that
    /// gives no step).
    pub fn steps_for_strain(&self, gamma: f64) -> u64 {
        let per_step = self.strain_per_step();
        if per_step > 0.0 && gamma.is_finite() && gamma > 0.0 {
            (gamma / per_step).ceil() as u64
        } else {
            0
        }
    }

    /// The strain reached after `time` of shear: `γ = γ̇ t`.
    pub fn strain_at(&self, time: f64) -> f64 {
        self.strain_rate * time
    }

    /// Steps between samples: `sampling.interval_steps`, or `sampling.interval_strain`
    /// in steps (at least 1).
    pub fn sample_every(&self, config: &Config) -> u64 {
        if config.sampling.interval_steps > 0 {
            config.sampling.interval_steps
        } else {
            ((config.sampling.interval_strain / self.strain_per_step()).round() as u64).max(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Config, Scales};
    use approx::assert_relative_eq;

    #[test]
    fn the_scales_of_the_default_study() {
        let config = Config::default();
        let s = Scales::of_config(&config);
        // t_col = sqrt(1/17e6) (SPEC units); v_aff = (γ̇ t_col / t_col) L
        assert_relative_eq!(s.t_col, (1.0 / 17e6_f64).sqrt(), max_relative = 1e-15);
        let rate = config.shear.strain_rate_tcol / s.t_col;
        assert_eq!(s.strain_rate, rate);
        assert_eq!(s.wall_speed, rate * config.cell.length);
        let per_step = rate * config.engine.settings.time_step;
        assert_eq!(
            s.steps_for_strain(config.shear.strain),
            (config.shear.strain / per_step).ceil() as u64
        );
        assert_eq!(
            s.time_step_bound,
            config.engine.max_step_fraction * s.t_col.min(s.hertz_time)
        );
        // the paper's k_t (6.5e6 < 3 k_n / 7): t_col binds, bit for bit
        assert_eq!(config.tangential_stiffening(), 1.0);
        assert_eq!(s.contact_time.to_bits(), s.t_col.to_bits());
    }

    #[test]
    fn a_tangential_spring_stiffer_than_the_normal_one_shortens_the_bound() {
        let mut config = Config::default();
        config.material.kt = 1e12;
        let s = Scales::of_config(&config);
        // sqrt(7 k_t / (3 k_n)) = sqrt(7e12 / 51e6) ≈ 370.5
        let factor = (7.0 * 1e12 / (3.0 * 17e6_f64)).sqrt();
        assert_relative_eq!(config.tangential_stiffening(), factor, max_relative = 1e-15);
        assert_relative_eq!(s.contact_time, s.t_col / factor, max_relative = 1e-15);
        assert!(s.time_step_bound < 1e-7, "{}", s.time_step_bound);
    }

    #[test]
    fn the_wall_speed_follows_the_wall_gap() {
        let config = Config::default();
        let a = Scales::new(&config, 10.0);
        let b = Scales::new(&config, 20.0);
        // v_aff = γ̇ L: doubling the gap doubles the speed (to round-off of one product)
        assert_relative_eq!(b.wall_speed, 2.0 * a.wall_speed, max_relative = 1e-15);
        assert_eq!(a.strain_rate, b.strain_rate);
        assert_eq!(a.steps_for_strain(0.0), 0);
        assert_eq!(a.steps_for_strain(f64::NAN), 0);
    }
}
