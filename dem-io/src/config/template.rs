//! The study file as text: the documentation of every key ([`KEY_DOCS`], in file order),
//! the commented default file ([`default_toml`]) and a configuration written back with
//! its sections and keys in that same order.

use super::Config;
use super::spans::schema;
use serde::ser::{Serialize, SerializeMap, Serializer};

/// Documentation of every key, in file order: `(section, key, comment)`.
pub const KEY_DOCS: &[(&str, &str, &str)] = &[
    (
        "material",
        "kn",
        "normal stiffness k_n, pressure units (force / d^2); Hertz F_ne = k_n sqrt(R* delta) delta",
    ),
    (
        "material",
        "kt",
        "tangential stiffness k_t, pressure units; Mindlin F_t = -k_t a xi - eta_t v_t",
    ),
    (
        "material",
        "restitution",
        "restitution coefficient e of the Tsuji damping, in (0, 1]",
    ),
    (
        "material",
        "damping_mode",
        "Tsuji alpha(e): \"paper-polynomial\" (the paper's fit, alpha(0.5) = 0.34074, rebounds with e ~ 0.616) or \"exact\" (solved numerically for e)",
    ),
    (
        "material",
        "tangential_damping_ratio",
        "eta_t / eta_n, dimensionless",
    ),
    (
        "material",
        "friction",
        "Coulomb friction mu between grains, dimensionless, >= 0",
    ),
    (
        "material",
        "wall_friction",
        "Coulomb friction mu between grains and walls, dimensionless, >= 0",
    ),
    (
        "material",
        "wall_normal_damping",
        "wall normal damping gamma_w, 1/time: force term -gamma_w m_i v_n",
    ),
    (
        "material",
        "contact",
        "a granular contact model in place of the paper's law (then the keys above must be left out; k_n for the scales comes from the model), LAMMPS pair granular's parts by name: normal = { model = \"hooke\" | \"hertz\" | \"hertz/material\" | \"dmt\" | \"jkr\", ... }, damping = { model = \"velocity\" | \"mass_velocity\" | \"viscoelastic\" | \"tsuji\", ... }, tangential = { model = \"linear_history\" | \"mindlin\" | \"mindlin_rescale\", stiffness, damping_ratio, friction }, optional rolling = { model = \"sds\", stiffness, damping, friction } and twisting = { model = \"sds\", ... } | { model = \"marshall\" }; walls get the same parts (fix wall/gran granular); see studies/cohesive-jkr-rolling.toml",
    ),
    (
        "powder",
        "types",
        "grain types, type 1 first: diameter d_s (unit d), mass m_s (unit m, given, not derived), weight_percent 100 w_s (sum 100 +- 0.5; Table I sums to 99.9)",
    ),
    (
        "powder",
        "volume_fraction",
        "solid volume fraction phi, in (0, 0.74]",
    ),
    (
        "box",
        "length",
        "cube side L (unit d); box [0,L)^2 x [0,L], periodic in x and y, walls at z = 0 and z = L; must exceed 2 (largest diameter + skin)",
    ),
    (
        "engine",
        "time_step",
        "time step delta_t (time unit; t_col = sqrt(m/(d k_n)) ~ 2.4254e-4)",
    ),
    (
        "engine",
        "global_damping",
        "global viscous damping c (mass/time): force -c v_i",
    ),
    (
        "engine",
        "skin",
        "Verlet skin (unit d): candidate pairs within R_i + R_j + skin",
    ),
    (
        "engine",
        "neighbor",
        "neighbor structure: \"hierarchical\", \"cells\" or \"brute\"",
    ),
    (
        "engine",
        "reorder_every",
        "re-order grains along a space-filling curve every this many neighbor rebuilds (0: never)",
    ),
    (
        "engine",
        "force_block_grains",
        "target grains per force block: larger blocks have fewer cross-block pairs (faster on few cores), more blocks share out among more threads; results are bitwise the same for any thread count at one value",
    ),
    (
        "engine",
        "inner_skin",
        "inner skin (unit d) of the screened list: between rebuilds only candidates within R_i + R_j + inner_skin are evaluated until grains could have closed that gap; bitwise the same results at any value; 0 or >= skin: off",
    ),
    ("engine", "threads", "worker threads (0: all cores)"),
    (
        "engine",
        "max_step_fraction",
        "stability bound: delta_t <= this fraction of min(t_col, Hertz contact time of the smallest pair at v_aff)",
    ),
    (
        "engine",
        "max_overlap_ratio",
        "blow-up guard: stop when an overlap exceeds this fraction of R* (or a value turns non-finite)",
    ),
    (
        "engine",
        "summation",
        "order of each grain's sum over its pairs: \"by_block\" (fastest; split over MPI ranks, the trajectory then differs from one rank count to another in the last bits, as LAMMPS's does) or \"by_partner\" (by the partners' ids: bitwise the same on any number of MPI ranks and threads); not set: by_block on one process, by_partner split over ranks",
    ),
    (
        "engine",
        "ranks",
        "process grid [px, py, pz] of a run split over MPI ranks (absent: chosen for the rank count)",
    ),
    (
        "preparation",
        "start",
        "start state: \"unmixed\" (one slab per type along x) or \"mixed\" (random placement)",
    ),
    (
        "preparation",
        "type_order",
        "order of the type slabs along x (permutation of 1..=number of types)",
    ),
    (
        "preparation",
        "elongation",
        "initial x length as a multiple of L (>= 1) for the mixed start; y and z stay L (unmixed slabs set their own length)",
    ),
    (
        "preparation",
        "shrink_steps",
        "steps over which x shrinks from elongation * L to L",
    ),
    ("preparation", "seed", "seed of the random generator"),
    (
        "preparation",
        "method",
        "relaxation to equilibrium: \"fire\" (FIRE minimizer) or \"damped\" (velocities scaled by exp(-shrink_damping_rate dt) each step)",
    ),
    (
        "preparation",
        "max_force_ratio",
        "equilibrium when max_i |F_i| / <|F_contact|> falls below this (dimensionless) ...",
    ),
    (
        "preparation",
        "kinetic_energy_per_grain",
        "... and the kinetic energy per grain below this (energy unit m d^2 / tau^2)",
    ),
    (
        "preparation",
        "max_steps",
        "give up relaxing after this many steps (an error)",
    ),
    (
        "preparation",
        "check_every",
        "check the equilibrium criteria every this many steps",
    ),
    (
        "preparation",
        "time_step",
        "time step of the preparation (time unit; softer than the shear's)",
    ),
    (
        "preparation",
        "shrink_damping_rate",
        "damping rate zeta of the shrink (1/time): v and omega scaled by exp(-zeta dt) each step",
    ),
    (
        "preparation",
        "fire_max_time_step_factor",
        "largest FIRE time step as a multiple of preparation.time_step",
    ),
    (
        "preparation",
        "from",
        "start from a prepared state instead: a checkpoint (.dem) or LAMMPS data file (.data), relative to the study file (\"\": prepare)",
    ),
    (
        "shear",
        "strain_rate_tcol",
        "dimensionless strain rate gamma_dot t_col; the top wall moves at v_aff = gamma_dot L along +x (the paper's size study: 2.4e-5)",
    ),
    (
        "shear",
        "strain",
        "total shear strain gamma = v_aff t / L to run",
    ),
    (
        "shear",
        "relax",
        "after the shear, switch it off and record the pressure relaxation P(t) ~ exp(-t/tau_r)",
    ),
    ("shear", "relax_steps", "steps of the relaxation run"),
    (
        "walls",
        "top",
        "how the top wall moves along z in the shear and the relaxation: \"height\" (holds z = L, the paper's constant volume), \"velocity\" (v_z(t) of velocity_table) or \"pressure\" (a massive wall under pressure_kn); along x it shears at v_aff",
    ),
    (
        "walls",
        "pressure_kn",
        "pressure control: target normal pressure P/k_n on the top wall, > 0 (only with top = \"pressure\")",
    ),
    (
        "walls",
        "mass",
        "pressure control: the wall's mass in units of m; 0: the grains' total mass (M dv_z/dt = F_grains - P A - gamma M v_z)",
    ),
    (
        "walls",
        "damping_rate",
        "pressure control: damping rate gamma of the wall's normal velocity, 1/time, >= 0 (0: none)",
    ),
    (
        "walls",
        "velocity_table",
        "velocity control: [[t, v_z], ...] points of a piecewise-linear v_z(t), t from the shear's start in time units, v_z in d per time unit, times increasing; constant beyond the ends (only with top = \"velocity\")",
    ),
    (
        "walls",
        "extent",
        "what a grain pressed past a wall's plane touches: \"plane\" (the paper's law delta_w = R - |z - z_w|, as LAMMPS's fix wall/gran: it is pushed on outward and lost, and the run stops) or \"half-space\" (a solid wall, delta_w = R - (signed distance): it is pushed back into the box; the run stops only if a grain lies wholly inside the wall)",
    ),
    (
        "sampling",
        "interval_steps",
        "sample observables every this many steps (0: use interval_strain)",
    ),
    (
        "sampling",
        "interval_strain",
        "sample every this much strain gamma (when interval_steps = 0)",
    ),
    (
        "sampling",
        "cube",
        "mixing cube side a (unit d); whole cubes tile the box from the origin",
    ),
    (
        "sampling",
        "weighting",
        "densities of the mixing index delta_Theta: \"mass\" or \"number\"",
    ),
    (
        "sampling",
        "profile_layers",
        "equal z-layers of the velocity profile v_x / v_aff against z / L",
    ),
    (
        "sampling",
        "temperature_layers",
        "z-layers of the streaming velocity v_x(z) removed from the temperature T",
    ),
    (
        "sampling",
        "steady_window_strain",
        "steady state: time averages over the last this much strain (the paper: 300)",
    ),
    (
        "sampling",
        "error_blocks",
        "blocks of the block-averaging error of steady means (>= 2)",
    ),
    (
        "sampling",
        "fields_every",
        "coarse-grained fields along z (fields.csv: volume fraction, stress tensor, temperature, velocity, concentrations) every this many samples; 0: none",
    ),
    (
        "sampling",
        "energy_every",
        "energy balance (energy.csv: kinetic and stored energies, the walls' work, dissipation by the normal and tangential dashpots, friction, the normal springs and global damping, the balance residual) every this many samples; 0: none. While on, every step tallies the work of every force, which makes the run about twice as slow",
    ),
    (
        "sampling",
        "field_spacing",
        "grid spacing of the coarse-grained fields along z, in d, > 0: the wall gap is cut into round(gap / field_spacing) equal cells",
    ),
    (
        "sampling",
        "field_kernel",
        "coarse-graining kernel along z: \"bins\", { gauss = { width = w, cutoff_widths = k } } (a Gaussian of standard deviation w truncated at k w, 1 <= k <= 10) or { lucy = { cutoff = c } } (MercuryCG's Lucy polynomial); lengths in d",
    ),
    ("output", "dir", "output directory (created if missing)"),
    (
        "output",
        "dump_interval",
        "dump the grains every this many steps (0: never)",
    ),
    (
        "output",
        "dump_format",
        "dump formats: any of \"lammps\" (dump custom, OVITO), \"vtu\" (ParaView, with a .pvd series) and \"contacts\" (the contacts as LAMMPS dump local, OVITO: dumps/contacts.<step>.dump)",
    ),
    (
        "output",
        "checkpoint_interval_steps",
        "checkpoint every this many steps (0: not by steps)",
    ),
    (
        "output",
        "checkpoint_interval_minutes",
        "checkpoint every this many wall-clock minutes (0: not by time)",
    ),
    (
        "output",
        "keep_checkpoints",
        "checkpoints kept; older ones are deleted (>= 1)",
    ),
    (
        "sweep",
        "strain_rates_tcol",
        "one run per value of gamma_dot t_col (empty: no sweep)",
    ),
    (
        "sweep",
        "box_lengths",
        "one run per box side L (empty: no sweep; the paper: 54.241, 114.94, 247.26)",
    ),
];

/// Section comments of the default file.
pub(super) const SECTION_DOCS: &[(&str, &str)] = &[
    (
        "material",
        "Contact law (SPEC \"Pair contact\", \"Wall contact\")",
    ),
    (
        "powder",
        "The powder (SPEC Table I) and its volume fraction",
    ),
    ("box", "The shear cell"),
    (
        "engine",
        "Integration (velocity Verlet) and neighbor search",
    ),
    (
        "preparation",
        "Preparation protocol: place, shrink x to L, relax to equilibrium",
    ),
    ("shear", "The shear run"),
    (
        "walls",
        "The walls: the bottom one fixed, the top one shearing along x and, along z, holding its height, a velocity or a pressure",
    ),
    ("sampling", "Observables"),
    ("output", "Files written"),
    ("sweep", "Optional sweeps"),
];

/// The default configuration (the paper's case) as a TOML file with a comment on every
/// key: the output of `dem config default`. Parsing it gives [`Config::default`].
pub fn default_toml() -> String {
    let root = schema();
    let mut out = String::from(
        "# dem study configuration. Every key is optional; the values below are the defaults\n\
         # (the paper's case). Units: mass m = mass of type 1, length d = diameter of type 1,\n\
         # pressure in units of the force per d^2 (so P/k_n is dimensionless).\n",
    );
    for &(section, section_doc) in SECTION_DOCS {
        out.push_str(&format!("\n# {section_doc}\n[{section}]\n"));
        let table = root.get(section).and_then(|v| v.as_table());
        for &(s, key, doc) in KEY_DOCS.iter().filter(|(s, _, _)| *s == section) {
            let value = table.and_then(|t| t.get(key));
            out.push_str(&format!("# {doc}\n"));
            match value {
                Some(toml::Value::Array(items)) if items.first().is_some_and(|v| v.is_table()) => {
                    out.push_str(&format!("{key} = [\n"));
                    for (k, item) in items.iter().enumerate() {
                        out.push_str(&format!("    {item}, # type {}\n", k + 1));
                    }
                    out.push_str("]\n");
                }
                Some(v) => out.push_str(&format!("{key} = {v}\n")),
                None => out.push_str(&format!("# {s}.{key}: not set by default\n")),
            }
        }
    }
    out
}

/// `config` as TOML, sections and keys in the order of the default file; a key the
/// documentation does not list (none, the tests check) would follow its section's.
///
/// The order is part of the format: a sweep's preparation checkpoint stores its study
/// written this way and is resumed only if the text is the same.
pub(super) fn to_toml_in_file_order(config: &Config) -> Result<String, String> {
    let root = match toml::Value::try_from(config) {
        Ok(toml::Value::Table(mut root)) => {
            // keys added later are left out at their defaults, so that the text of a
            // study written before they existed stays the same (sweeps compare it on
            // resume)
            if config.walls.is_default() {
                root.remove("walls");
            }
            // a chosen contact model replaces the paper's law, whose keys the study
            // check then refuses
            if config.material.contact.is_some()
                && let Some(toml::Value::Table(material)) = root.get_mut("material")
            {
                for key in super::validate::PAPER_LAW_KEYS {
                    material.remove(key);
                }
            }
            let defaults = super::SamplingConfig::default();
            if let Some(toml::Value::Table(sampling)) = root.get_mut("sampling") {
                let s = &config.sampling;
                if s.fields_every == defaults.fields_every {
                    sampling.remove("fields_every");
                }
                if s.energy_every == defaults.energy_every {
                    sampling.remove("energy_every");
                }
                if s.field_spacing == defaults.field_spacing {
                    sampling.remove("field_spacing");
                }
                if s.field_kernel == defaults.field_kernel {
                    sampling.remove("field_kernel");
                }
            }
            root
        }
        Ok(_) => return Err("the configuration is not a table".into()),
        Err(e) => return Err(e.to_string()),
    };
    toml::to_string(&InFileOrder {
        table: &root,
        section: None,
    })
    .map_err(|e| e.to_string())
}

/// A table serialized in file order: the root's sections as [`SECTION_DOCS`] lists
/// them, a section's keys as [`KEY_DOCS`] does.
struct InFileOrder<'a> {
    table: &'a toml::Table,
    /// The section this table is (None: the root).
    section: Option<&'a str>,
}

impl Serialize for InFileOrder<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let documented: Vec<&str> = match self.section {
            None => SECTION_DOCS.iter().map(|(s, _)| *s).collect(),
            Some(section) => KEY_DOCS
                .iter()
                .filter(|(s, _, _)| *s == section)
                .map(|(_, k, _)| *k)
                .collect(),
        };
        let keys = documented
            .iter()
            .copied()
            .filter(|k| self.table.contains_key(*k))
            .chain(
                self.table
                    .keys()
                    .map(String::as_str)
                    .filter(|k| !documented.contains(k)),
            );
        let mut map = serializer.serialize_map(Some(self.table.len()))?;
        for key in keys {
            let Some(value) = self.table.get(key) else {
                continue;
            };
            match (self.section, value) {
                (None, toml::Value::Table(table)) => map.serialize_entry(
                    key,
                    &InFileOrder {
                        table,
                        section: Some(key),
                    },
                )?,
                _ => map.serialize_entry(key, value)?,
            }
        }
        map.end()
    }
}
