//! The range checks of a study: every value against what SPEC allows, each failure a
//! [`ConfigError::Invalid`] at the key's place in the file, all reported together; and
//! the time step against the stability bound.

use super::error::{ConfigError, StabilityWarning, StepKey, collect};
use super::resources::{MAX_GRAINS, MAX_MIXING_CUBES, MAX_STEPS, Resources};
use super::spans::SpanIndex;
use super::{Config, TopWallControl};
use dem_contact::DampingMode;
use std::fmt;

/// The `[material]` keys of the paper's law, refused beside `material.contact`.
pub(super) const PAPER_LAW_KEYS: [&str; 8] = [
    "kn",
    "kt",
    "restitution",
    "damping_mode",
    "tangential_damping_ratio",
    "friction",
    "wall_friction",
    "wall_normal_damping",
];

/// Largest volume fraction accepted (close packing of equal spheres, ≈ 0.7405).
pub const MAX_VOLUME_FRACTION: f64 = 0.74;

/// Allowed deviation of the weight percents' sum from 100, in percentage points.
///
/// The paper's Table I sums to 99.9 (rounding), so the check cannot be tight. The
/// percents are used as given: SPEC's count rule is invariant under a common scale of
/// the weight fractions.
pub const WEIGHT_PERCENT_TOLERANCE: f64 = 0.5;

/// The preparation's largest time step, as a fraction of the contact time
/// ([`Config::contact_time`]: `t_col`, or less with a stiff tangential spring).
///
/// The preparation only has to stay stable, not to be accurate (FIRE and the damping
/// remove the energy anyway), so its bound is looser than the shear's
/// `engine.max_step_fraction` (0.1): velocity Verlet is stable for `ω δt < 2`, and at
/// `δt = t_col / 2` that holds for the normal Hertz spring of the smallest pair up to
/// overlaps far beyond any packing's. The default preparation (FIRE's largest step,
/// `preparation.time_step × fire_max_time_step_factor`) lies within it, which the
/// default study's check shows.
pub const PREPARATION_STEP_FRACTION: f64 = 0.5;

impl Config {
    /// Validates a configuration built in code (no file locations; stability not
    /// checked: see [`Config::check_stability`]).
    pub fn validate(&self) -> Result<(), ConfigError> {
        collect(self.check(&SpanIndex::empty()))
    }

    /// Checks `δt` against the bound of the box's [`Scales`](super::Scales)
    /// (`engine.max_step_fraction · min(contact_time, t_Hertz(v_aff))`), then the
    /// preparation's largest step against its own bound ([`Config::stability_warnings`]);
    /// the first failure.
    pub fn check_stability(&self) -> Result<(), StabilityWarning> {
        match self.stability_warnings().into_iter().next() {
            Some(w) => Err(w),
            None => Ok(()),
        }
    }

    /// Every time step above its stability bound:
    /// - `engine.time_step` against `engine.max_step_fraction · min(contact_time,
    ///   t_Hertz(v_aff))` ([`Scales`](super::Scales));
    /// - the preparation's largest step (`preparation.time_step`, times
    ///   `preparation.fire_max_time_step_factor` with FIRE, which grows its step up to
    ///   that) against [`PREPARATION_STEP_FRACTION`] `· contact_time`.
    pub fn stability_warnings(&self) -> Vec<StabilityWarning> {
        let s = super::Scales::of_config(self);
        let mut found = Vec::new();
        let warning = |key, time_step, factor, bound, t_hertz, fraction| StabilityWarning {
            key,
            time_step,
            factor,
            bound,
            t_col: s.t_col,
            t_hertz,
            speed: s.wall_speed,
            fraction,
            stiffness: (self.tangential_stiffness(), self.normal_stiffness()),
            contact_model: self.material.contact.is_some(),
            location: None,
        };
        // a NaN bound fails too
        let within = |step: f64, bound: f64| step <= bound;
        if !within(self.engine.settings.time_step, s.time_step_bound) {
            found.push(warning(
                StepKey::Engine,
                self.engine.settings.time_step,
                1.0,
                s.time_step_bound,
                s.hertz_time,
                self.engine.max_step_fraction,
            ));
        }
        let p = &self.preparation;
        let factor = match p.method {
            dem_core::RelaxationMethod::Fire => p.fire_max_time_step_factor.max(1.0),
            dem_core::RelaxationMethod::Damped => 1.0,
        };
        let largest = p.time_step * factor;
        let bound = PREPARATION_STEP_FRACTION * s.contact_time;
        if p.from.is_empty() && !within(largest, bound) {
            found.push(warning(
                StepKey::Preparation,
                p.time_step,
                factor,
                bound,
                f64::INFINITY,
                PREPARATION_STEP_FRACTION,
            ));
        }
        found
    }

    pub(super) fn check(&self, spans: &SpanIndex) -> Vec<ConfigError> {
        let mut c = Checker {
            spans,
            errors: Vec::new(),
        };
        const POS: &str = "must be a finite number > 0";
        const NONNEG: &str = "must be a finite number >= 0";
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;

        let m = &self.material;
        c.check("material.kn", pos(m.kn), m.kn, POS);
        c.check("material.kt", pos(m.kt), m.kt, POS);
        c.check(
            "material.restitution",
            m.restitution.is_finite() && m.restitution > 0.0 && m.restitution <= 1.0,
            m.restitution,
            "must lie in (0, 1]",
        );
        if m.damping_mode == DampingMode::Exact {
            c.check(
                "material.restitution",
                m.restitution < 1.0,
                m.restitution,
                "must be < 1 with damping_mode = \"exact\"",
            );
        }
        c.check(
            "material.tangential_damping_ratio",
            nonneg(m.tangential_damping_ratio),
            m.tangential_damping_ratio,
            NONNEG,
        );
        c.check("material.friction", nonneg(m.friction), m.friction, NONNEG);
        c.check(
            "material.wall_friction",
            nonneg(m.wall_friction),
            m.wall_friction,
            NONNEG,
        );
        c.check(
            "material.wall_normal_damping",
            nonneg(m.wall_normal_damping),
            m.wall_normal_damping,
            NONNEG,
        );
        if let Some(model) = &m.contact {
            // the paper's law's keys beside a chosen model would silently do nothing
            for key in PAPER_LAW_KEYS {
                let path = format!("material.{key}");
                if spans.locate(&path).is_some() {
                    c.invalid(
                        &path,
                        "set",
                        "belongs to the paper's Hertz-Mindlin law, which material.contact replaces: the contact model's parts set stiffness, damping and friction (for grains and walls alike); remove the key",
                    );
                }
            }
            match model.law() {
                Err(e) => c.invalid("material.contact", "this model", e.to_string()),
                Ok(law) => {
                    use dem_core::{PairLaw, WallLaw};
                    let d_max = self.powder.max_diameter();
                    // two of the largest grains (R* = d/4), and one on a wall (R* = d/2)
                    let gap = law
                        .holding_gap(0.25 * d_max)
                        .max(dem_contact::granular::GranularWall(law).holding_gap(0.5 * d_max));
                    let skin = self.engine.settings.skin;
                    if gap > 0.0 && d_max.is_finite() {
                        c.check(
                            "engine.skin",
                            skin > gap,
                            skin,
                            format!(
                                "must exceed the contact model's largest pull-off gap {gap:e} (the largest grains'), which a held cohesive contact may open to between neighbor rebuilds"
                            ),
                        );
                    }
                }
            }
        }

        let p = &self.powder;
        if p.types.is_empty() {
            c.invalid("powder.types", "[]", "must list at least one grain type");
        }
        let mut table_ok = true;
        for (k, t) in p.types.iter().enumerate() {
            let key = |f: &str| format!("powder.types[{k}].{f}");
            table_ok &= c.check(&key("diameter"), pos(t.diameter), t.diameter, POS);
            table_ok &= c.check(&key("mass"), pos(t.mass), t.mass, POS);
            table_ok &= c.check(
                &key("weight_percent"),
                nonneg(t.weight_percent) && t.weight_percent <= 100.0,
                t.weight_percent,
                "must lie in [0, 100]",
            );
        }
        if table_ok && !p.types.is_empty() {
            let sum: f64 = p.types.iter().map(|t| t.weight_percent).sum();
            c.check(
                "powder.types",
                (sum - 100.0).abs() <= WEIGHT_PERCENT_TOLERANCE,
                format!("weight percents summing to {sum}"),
                format!("the weight percents must sum to 100 (±{WEIGHT_PERCENT_TOLERANCE})"),
            );
        }
        c.check(
            "powder.volume_fraction",
            p.volume_fraction.is_finite()
                && p.volume_fraction > 0.0
                && p.volume_fraction <= MAX_VOLUME_FRACTION,
            p.volume_fraction,
            format!("must lie in (0, {MAX_VOLUME_FRACTION}]"),
        );

        let e = &self.engine.settings;
        c.check("engine.time_step", pos(e.time_step), e.time_step, POS);
        c.check(
            "engine.global_damping",
            nonneg(e.global_damping),
            e.global_damping,
            NONNEG,
        );
        c.check("engine.skin", nonneg(e.skin), e.skin, NONNEG);
        c.check(
            "engine.force_block_grains",
            e.force_block_grains >= 1,
            e.force_block_grains,
            "must be an integer >= 1",
        );
        c.check(
            "engine.inner_skin",
            nonneg(e.inner_skin),
            e.inner_skin,
            "must be a finite number >= 0 (0, or at least engine.skin, turns the inner list off)",
        );
        c.check(
            "engine.max_step_fraction",
            pos(self.engine.max_step_fraction),
            self.engine.max_step_fraction,
            POS,
        );
        c.check(
            "engine.max_overlap_ratio",
            e.max_overlap_ratio > 0.0,
            e.max_overlap_ratio,
            POS,
        );
        if let Some(ranks) = self.engine.ranks {
            c.check(
                "engine.ranks",
                !ranks.contains(&0),
                format!("{ranks:?}"),
                "must be three bricks counts [px, py, pz], each >= 1, whose product is the number of MPI ranks",
            );
        }

        let d_max = p.max_diameter();
        let min_length = |c: &mut Checker<'_>, key: &str, l: f64| {
            if c.check(key, pos(l), l, POS) && table_ok && d_max > 0.0 {
                let ok = c.check(
                    key,
                    l > d_max,
                    l,
                    format!("must exceed the largest diameter {d_max}"),
                );
                if ok && e.skin.is_finite() {
                    let search = d_max + e.skin.max(0.0);
                    c.check(
                        key,
                        l > 2.0 * search,
                        l,
                        format!(
                            "must exceed 2 × (largest diameter + skin) = {} so that the minimum image along x and y is unique",
                            2.0 * search
                        ),
                    );
                }
            }
        };
        min_length(&mut c, "box.length", self.cell.length);
        let phi = p.volume_fraction;
        let counts_ok = table_ok && !p.types.is_empty() && pos(phi) && phi <= MAX_VOLUME_FRACTION;
        let grains_fit = |c: &mut Checker<'_>, key: &str, l: f64| {
            if counts_ok && pos(l) {
                let grains = Resources::of_box(self, l).grains;
                c.check(
                    key,
                    grains <= MAX_GRAINS,
                    l,
                    format!(
                        "gives {grains:.3e} grains at powder.volume_fraction = {phi}; the engine holds at most {MAX_GRAINS} (32-bit grain indices)"
                    ),
                );
            }
        };
        grains_fit(&mut c, "box.length", self.cell.length);

        let pr = &self.preparation;
        let n_types = p.types.len() as u32;
        let mut sorted = pr.type_order.clone();
        sorted.sort_unstable();
        let expected: Vec<u32> = (1..=n_types).collect();
        c.check(
            "preparation.type_order",
            sorted == expected || n_types == 0,
            format!("{:?}", pr.type_order),
            format!("must be a permutation of 1..={n_types} (each type once)"),
        );
        c.check(
            "preparation.elongation",
            pr.elongation.is_finite() && pr.elongation >= 1.0,
            pr.elongation,
            "must be a finite number >= 1",
        );
        c.check(
            "preparation.shrink_steps",
            pr.shrink_steps > 0 && pr.shrink_steps as f64 <= MAX_STEPS,
            pr.shrink_steps,
            format!("must be > 0 and at most {MAX_STEPS:e}"),
        );
        c.check(
            "preparation.max_force_ratio",
            pos(pr.max_force_ratio),
            pr.max_force_ratio,
            POS,
        );
        c.check(
            "preparation.kinetic_energy_per_grain",
            pos(pr.kinetic_energy_per_grain),
            pr.kinetic_energy_per_grain,
            POS,
        );
        c.check(
            "preparation.max_steps",
            pr.max_steps > 0 && pr.max_steps as f64 <= MAX_STEPS,
            pr.max_steps,
            format!("must be > 0 and at most {MAX_STEPS:e}"),
        );
        c.check(
            "preparation.time_step",
            pos(pr.time_step),
            pr.time_step,
            POS,
        );
        c.check(
            "preparation.shrink_damping_rate",
            nonneg(pr.shrink_damping_rate),
            pr.shrink_damping_rate,
            NONNEG,
        );
        c.check(
            "preparation.fire_max_time_step_factor",
            pos(pr.fire_max_time_step_factor),
            pr.fire_max_time_step_factor,
            POS,
        );
        c.check(
            "preparation.check_every",
            pr.check_every > 0 && pr.check_every <= pr.max_steps.max(1),
            pr.check_every,
            "must be > 0 and <= preparation.max_steps",
        );

        let s = &self.shear;
        c.check(
            "shear.strain_rate_tcol",
            pos(s.strain_rate_tcol),
            s.strain_rate_tcol,
            POS,
        );
        c.check("shear.strain", pos(s.strain), s.strain, POS);
        let mut scales_ok = table_ok && !p.types.is_empty() && pos(self.normal_stiffness());
        if scales_ok {
            // a t_col that under- or overflows (extreme masses and k_n) leaves no time
            // scale for any bound; said here, where it comes from, not as a bound of 0
            let t_col = self.t_col();
            scales_ok = c.check(
                "material.kn",
                t_col.is_normal(),
                self.material.kn,
                format!(
                    "gives t_col = sqrt(m / (d k_n)) = {t_col:e} for the smallest grain: no time step can resolve it (check the masses, diameters and material.kn)"
                ),
            );
        }
        if scales_ok && pos(s.strain_rate_tcol) {
            let sc = super::Scales::of_config(self);
            c.check(
                "shear.strain_rate_tcol",
                sc.wall_speed.is_finite() && sc.hertz_time.is_finite() && sc.hertz_time > 0.0,
                s.strain_rate_tcol,
                format!(
                    "gives the top wall the speed v_aff = {:e}, whose Hertz contact time t_Hertz = {:e} is no usable time scale: no time step resolves it",
                    sc.wall_speed, sc.hertz_time
                ),
            );
        }
        if scales_ok && pos(s.strain) && pos(s.strain_rate_tcol) && pos(e.time_step) {
            let rate = super::Scales::of_config(self).strain_rate;
            let steps = s.strain / (rate * e.time_step);
            c.check(
                "shear.strain",
                steps <= MAX_STEPS,
                s.strain,
                format!(
                    "needs {steps:.3e} steps of engine.time_step = {:?} at shear.strain_rate_tcol = {:?}; a stage may plan at most {MAX_STEPS:e}",
                    e.time_step, s.strain_rate_tcol
                ),
            );
        }
        c.check(
            "shear.relax_steps",
            s.relax_steps as f64 <= MAX_STEPS,
            s.relax_steps,
            format!("a stage may plan at most {MAX_STEPS:e} steps"),
        );
        if s.relax {
            c.check(
                "shear.relax_steps",
                s.relax_steps > 0,
                s.relax_steps,
                "must be > 0 when shear.relax = true",
            );
        }

        let w = &self.walls;
        let pressure = w.top == TopWallControl::Pressure;
        let velocity = w.top == TopWallControl::Velocity;
        if pressure {
            c.check("walls.pressure_kn", pos(w.pressure_kn), w.pressure_kn, POS);
        } else {
            c.check(
                "walls.pressure_kn",
                w.pressure_kn == 0.0,
                w.pressure_kn,
                "applies only with walls.top = \"pressure\"",
            );
        }
        for (key, value) in [
            ("walls.mass", w.mass),
            ("walls.damping_rate", w.damping_rate),
        ] {
            if pressure {
                c.check(key, nonneg(value), value, NONNEG);
            } else {
                c.check(
                    key,
                    value == 0.0,
                    value,
                    "applies only with walls.top = \"pressure\"",
                );
            }
        }
        let table = &w.velocity_table;
        if velocity {
            c.check(
                "walls.velocity_table",
                !table.is_empty(),
                "[]",
                "must list at least one [t, v_z] point with walls.top = \"velocity\"",
            );
            for (k, point) in table.iter().enumerate() {
                c.check(
                    "walls.velocity_table",
                    point.iter().all(|x| x.is_finite()),
                    point,
                    format!("point {} must be two finite numbers [t, v_z]", k + 1),
                );
            }
            for (k, pair) in table.windows(2).enumerate() {
                c.check(
                    "walls.velocity_table",
                    pair[1][0] > pair[0][0],
                    pair[1],
                    format!(
                        "times must increase from point to point: point {} has t = {} after t = {}",
                        k + 2,
                        pair[1][0],
                        pair[0][0]
                    ),
                );
            }
        } else {
            c.check(
                "walls.velocity_table",
                table.is_empty(),
                table,
                "applies only with walls.top = \"velocity\"",
            );
        }

        let sa = &self.sampling;
        if sa.interval_steps == 0 {
            c.check(
                "sampling.interval_strain",
                pos(sa.interval_strain),
                sa.interval_strain,
                "must be a finite number > 0 (or set sampling.interval_steps > 0)",
            );
            if pos(sa.interval_strain) && pos(s.strain) {
                c.check(
                    "sampling.interval_strain",
                    sa.interval_strain <= s.strain,
                    sa.interval_strain,
                    format!("must not exceed shear.strain = {}", s.strain),
                );
            }
        }
        if c.check("sampling.cube", pos(sa.cube), sa.cube, POS) && pos(self.cell.length) {
            let whole = c.check(
                "sampling.cube",
                sa.cube <= self.cell.length,
                sa.cube,
                format!(
                    "must not exceed box.length = {} (only whole cubes are sampled)",
                    self.cell.length
                ),
            );
            let cubes = Resources::of(self).mixing_cubes;
            if whole {
                c.check(
                    "sampling.cube",
                    cubes <= MAX_MIXING_CUBES,
                    sa.cube,
                    format!(
                        "gives {cubes:.3e} mixing cubes in box.length = {}; at most {MAX_MIXING_CUBES} (a side of at least {:.4})",
                        self.cell.length,
                        self.cell.length / MAX_MIXING_CUBES.cbrt().floor()
                    ),
                );
            }
        }
        c.check(
            "sampling.profile_layers",
            sa.profile_layers > 0,
            sa.profile_layers,
            "must be > 0",
        );
        c.check(
            "sampling.temperature_layers",
            sa.temperature_layers > 0,
            sa.temperature_layers,
            "must be > 0",
        );
        if c.check(
            "sampling.steady_window_strain",
            pos(sa.steady_window_strain),
            sa.steady_window_strain,
            POS,
        ) && pos(s.strain)
        {
            c.check(
                "sampling.steady_window_strain",
                sa.steady_window_strain <= s.strain,
                sa.steady_window_strain,
                format!("must not exceed shear.strain = {}", s.strain),
            );
        }
        c.check(
            "sampling.error_blocks",
            sa.error_blocks >= 2,
            sa.error_blocks,
            "must be >= 2",
        );
        if sa.fields_every > 0 {
            // (a gap of more cells than the analysis allows is cut into that many)
            let cells_ok = pos(sa.field_spacing);
            c.check("sampling.field_spacing", cells_ok, sa.field_spacing, POS);
            if let Err(e) = sa.field_kernel.validate() {
                c.check(
                    "sampling.field_kernel",
                    false,
                    sa.field_kernel,
                    e.to_string(),
                );
            } else if cells_ok
                && pos(self.cell.length)
                && self.cell.length / sa.field_spacing <= dem_analysis::MAX_FIELD_POINTS as f64
            {
                let settings = sa.field_settings(self.cell.length);
                if let Err(e) = settings.check_box(self.cell.length) {
                    c.check(
                        "sampling.field_kernel",
                        false,
                        sa.field_kernel,
                        format!(
                            "{e} (box.length = {}, sampling.field_spacing = {})",
                            self.cell.length, sa.field_spacing
                        ),
                    );
                }
            }
        }

        let o = &self.output;
        c.check(
            "output.dir",
            !o.dir.trim().is_empty(),
            &o.dir,
            "must be a non-empty path",
        );
        let mut formats = o.dump_format.clone();
        formats.sort_unstable();
        formats.dedup();
        c.check(
            "output.dump_format",
            formats.len() == o.dump_format.len(),
            format!("{:?}", o.dump_format),
            "must list each format at most once",
        );
        c.check(
            "output.checkpoint_interval_minutes",
            nonneg(o.checkpoint_interval_minutes),
            o.checkpoint_interval_minutes,
            NONNEG,
        );
        c.check(
            "output.keep_checkpoints",
            o.keep_checkpoints >= 1,
            o.keep_checkpoints,
            "must be >= 1",
        );

        let sw = &self.sweep;
        for (k, &r) in sw.strain_rates_tcol.iter().enumerate() {
            c.check(&format!("sweep.strain_rates_tcol[{k}]"), pos(r), r, POS);
        }
        for (k, &l) in sw.box_lengths.iter().enumerate() {
            min_length(&mut c, &format!("sweep.box_lengths[{k}]"), l);
            grains_fit(&mut c, &format!("sweep.box_lengths[{k}]"), l);
        }
        c.errors
    }
}

struct Checker<'a> {
    spans: &'a SpanIndex,
    errors: Vec<ConfigError>,
}

impl Checker<'_> {
    /// Records an error for `key` unless `ok`; returns `ok`.
    fn check(
        &mut self,
        key: &str,
        ok: bool,
        value: impl fmt::Debug,
        allowed: impl Into<String>,
    ) -> bool {
        if !ok {
            // strings shown bare, unless blank: then quoted, so that the message shows
            // what was given
            let shown = format!("{value:?}");
            let bare = shown.trim_matches('"');
            let value = if bare.trim().is_empty() { &shown } else { bare }.to_string();
            self.invalid(key, &value, allowed);
        }
        ok
    }

    fn invalid(&mut self, key: &str, value: &str, allowed: impl Into<String>) {
        self.errors.push(ConfigError::Invalid {
            key: key.to_string(),
            location: self.spans.locate(key),
            value: value.to_string(),
            allowed: allowed.into(),
        });
    }
}
