//! Tests of the study file: parsing, every error with its key and line, defaults.
use super::spans::{OPTIONAL_TABLES, schema};
use super::template::SECTION_DOCS;
use super::*;
use std::collections::BTreeSet;

fn err(text: &str) -> ConfigError {
    match Config::from_toml_str(text) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e,
    }
}

/// The single error names `key` and, if `line` is given, that line.
fn assert_names(e: &ConfigError, key: &str, line: Option<usize>) {
    let text = e.to_string();
    assert!(text.contains(key), "`{key}` not named in: {text}");
    assert_eq!(e.key(), Some(key), "{text}");
    if let Some(line) = line {
        assert!(
            text.contains(&format!("<config>:{line}:")),
            "line {line} not named in: {text}"
        );
    }
}

#[test]
fn engine_ranks_and_summation_are_read() {
    let c =
        Config::from_toml_str("[engine]\nranks = [2, 1, 3]\nsummation = \"by_partner\"\n").unwrap();
    assert_eq!(c.engine.ranks, Some([2, 1, 3]));
    assert_eq!(c.engine.summation, Some(dem_core::Summation::ByPartner));
    let block = Config::from_toml_str("[engine]\nsummation = \"by_block\"\n").unwrap();
    // set, it holds on one process and split alike
    for split in [false, true] {
        assert_eq!(
            c.engine.summation_for(split),
            dem_core::Summation::ByPartner
        );
        assert_eq!(
            block.engine.summation_for(split),
            dem_core::Summation::ByBlock
        );
    }
    // a wrong shape or name is refused at its key
    for (text, key) in [
        ("[engine]\nranks = [1, 2]", "engine.ranks"),
        ("[engine]\nsummation = \"by_partners\"", "engine.summation"),
    ] {
        let e = err(text).all()[0].clone();
        assert_names(&e, key, Some(2));
    }
    // absent: chosen for the rank count, summed by block on one process and by
    // partner when split
    let d = Config::default();
    assert_eq!((d.engine.ranks, d.engine.summation), (None, None));
    assert_eq!(d.engine.summation_for(false), dem_core::Summation::ByBlock);
    assert_eq!(d.engine.summation_for(true), dem_core::Summation::ByPartner);
}

#[test]
fn walls_extent_is_read_and_written_only_when_set() {
    let c = Config::from_toml_str("[walls]\nextent = \"half-space\"\n").unwrap();
    assert_eq!(c.walls.extent, dem_core::WallExtent::HalfSpace);
    let e = err("[walls]\nextent = \"halfspace\"").all()[0].clone();
    assert_names(&e, "walls.extent", Some(2));
    assert_eq!(Config::default().walls.extent, dem_core::WallExtent::Plane);
    // the paper's plane wall leaves a study's text as it was; a half-space one is
    // written and read back
    assert!(
        !Config::default()
            .to_toml_string()
            .unwrap()
            .contains("extent")
    );
    let text = c.to_toml_string().unwrap();
    assert!(text.contains("extent = \"half-space\""), "{text}");
    assert_eq!(Config::from_toml_str(&text).unwrap(), c);
}

#[test]
fn default_text_parses_to_default() {
    let text = default_toml();
    let parsed = Config::from_toml_str(&text).unwrap();
    assert_eq!(parsed, Config::default());
}

#[test]
fn default_text_documents_every_key() {
    let root = schema();
    let mut in_schema = BTreeSet::new();
    for (section, value) in &root {
        for key in value.as_table().unwrap().keys() {
            in_schema.insert(format!("{section}.{key}"));
        }
    }
    let documented: BTreeSet<String> = KEY_DOCS
        .iter()
        .map(|(s, k, _)| format!("{s}.{k}"))
        .collect();
    // the tables the default leaves out are documented too
    in_schema.extend(OPTIONAL_TABLES.iter().map(|k| k.to_string()));
    assert_eq!(in_schema, documented);
    let sections: BTreeSet<&str> = SECTION_DOCS.iter().map(|(s, _)| *s).collect();
    assert_eq!(sections, root.keys().map(|k| k.as_str()).collect());
    // every key appears as an assignment in the text (the optional ones as a comment)
    let text = default_toml();
    for (s, k, _) in KEY_DOCS {
        if OPTIONAL_TABLES.contains(&format!("{s}.{k}").as_str()) {
            assert!(text.contains(&format!("# {s}.{k}: not set")), "{k} missing");
        } else {
            assert!(text.contains(&format!("\n{k} = ")), "{k} missing");
        }
    }
}

#[test]
fn default_is_paper_case() {
    let c = Config::default();
    assert_eq!(c.material.kn, 17e6);
    assert_eq!(c.powder.types.len(), 7);
    assert_eq!(c.powder.types[6].mass, 13157.0);
    assert_eq!(c.grain_counts().iter().sum::<u64>(), 13147);
    approx::assert_relative_eq!(c.t_col(), 2.4254e-4, max_relative = 1e-4);
    assert!(c.validate().is_ok());
    assert!(c.check_stability().is_ok());
    assert_eq!(c.engine_settings(), EngineSettings::default());
    assert_eq!(c.powder(), Powder::paper());
}

#[test]
fn partial_file_keeps_defaults() {
    let c = Config::from_toml_str(
        "[material]\nfriction = 0.3\n[engine]\nneighbor = \"cells\"\n[box]\nlength = 114.94\n",
    )
    .unwrap();
    assert_eq!(c.material.friction, 0.3);
    assert_eq!(c.material.kn, 17e6);
    assert_eq!(c.engine.neighbor, NeighborKind::Cells);
    assert_eq!(c.cell.length, 114.94);
    // integers are accepted for floats
    let c = Config::from_toml_str("[material]\nkn = 17000000\n").unwrap();
    assert_eq!(c.material.kn, 17e6);
    // dotted keys
    let c = Config::from_toml_str("material.friction = 0.25\n").unwrap();
    assert_eq!(c.material.friction, 0.25);
    // [engine]: dem-core's keys and the study's, mixed, the others EngineSettings' defaults
    let c = Config::from_toml_str(
        "[engine]\nthreads = 2\nskin = 1\nmax_step_fraction = 1\nreorder_every = 0\n",
    )
    .unwrap();
    assert_eq!(c.engine.threads, 2);
    assert_eq!(c.engine.max_step_fraction, 1.0);
    assert_eq!(
        c.engine.settings,
        EngineSettings {
            skin: 1.0,
            reorder_every: 0,
            ..EngineSettings::default()
        }
    );
}

#[test]
fn syntax_error_has_line_and_column() {
    let e = err("[material]\nkn = = 3\n");
    match &e {
        ConfigError::Syntax { location, .. } => assert_eq!(location.line, 2),
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("<config>:2:"));
}

#[test]
fn unknown_key_suggests_closest() {
    let e = err("[material]\nkn = 1e7\nfrction = 0.3\n");
    assert!(
        matches!(&e, ConfigError::UnknownKey { suggestion: Some(s), .. } if s == "material.friction"),
        "{e}"
    );
    assert!(e.to_string().contains("<config>:3:1"), "{e}");
    assert!(e.to_string().contains("material.frction"), "{e}");
    // unknown section
    let e = err("[materal]\nkn = 1e7\n");
    assert!(
        matches!(&e, ConfigError::UnknownKey { suggestion: Some(s), .. } if s == "material"),
        "{e}"
    );
    // right key, wrong section
    let e = err("[material]\ntime_step = 1e-6\n");
    assert!(
        matches!(&e, ConfigError::UnknownKey { suggestion: Some(s), .. } if s == "engine.time_step"),
        "{e}"
    );
    // far from anything: no suggestion
    let e = err("[shear]\nxyzzy_plugh = 1\n");
    assert!(
        matches!(
            &e,
            ConfigError::UnknownKey {
                suggestion: None,
                ..
            }
        ),
        "{e}"
    );
    // inside an array of tables
    let e = err("[powder]\ntypes = [{diameter = 1.0, mass = 1.0, weight_pct = 100.0}]\n");
    assert!(
        matches!(&e, ConfigError::UnknownKey { key, suggestion: Some(s), .. }
        if key == "powder.types[0].weight_pct" && s == "powder.types[0].weight_percent"),
        "{e}"
    );
}

#[test]
fn type_errors_name_the_key() {
    let e = err("[material]\nfriction = \"high\"\n");
    assert!(matches!(e, ConfigError::Type { .. }), "{e}");
    assert_names(&e, "material.friction", Some(2));
    let e = err("\n[engine]\nneighbor = \"celss\"\n");
    assert_names(&e, "engine.neighbor", Some(3));
    assert!(e.to_string().contains("did you mean `cells`"), "{e}");
    let e = err("[powder]\ntypes = [{diameter = 1.0, weight_percent = 100.0}]\n");
    assert!(e.to_string().contains("mass"), "{e}");
    assert_eq!(e.key(), Some("powder.types[0]"));
    let e = err("[output]\nkeep_checkpoints = -1\n");
    assert_names(&e, "output.keep_checkpoints", Some(2));
    let e = err("[material]\nkn = 1e7\n[engine]\nskin = [1]\n");
    assert_names(&e, "engine.skin", Some(4));
}

/// Each range check, with the key it must name.
#[test]
fn every_range_check_names_its_key() {
    let cases: &[(&str, &str)] = &[
        ("[material]\nkn = 0.0", "material.kn"),
        ("[material]\nkt = -1.0", "material.kt"),
        ("[material]\nrestitution = 1.5", "material.restitution"),
        (
            "[material]\nrestitution = 1.0\ndamping_mode = \"exact\"",
            "material.restitution",
        ),
        (
            "[material]\ntangential_damping_ratio = -0.1",
            "material.tangential_damping_ratio",
        ),
        ("[material]\nfriction = -0.5", "material.friction"),
        ("[material]\nfriction = nan", "material.friction"),
        ("[material]\nwall_friction = -1", "material.wall_friction"),
        (
            "[material]\nwall_normal_damping = inf",
            "material.wall_normal_damping",
        ),
        ("[powder]\nvolume_fraction = 0.8", "powder.volume_fraction"),
        ("[powder]\nvolume_fraction = 0", "powder.volume_fraction"),
        ("[powder]\ntypes = []", "powder.types"),
        (
            "[powder]\ntypes = [{diameter = 1.0, mass = 1.0, weight_percent = 99.0}]\n[preparation]\ntype_order = [1]",
            "powder.types",
        ),
        (
            "[powder]\ntypes = [{diameter = -1.0, mass = 1.0, weight_percent = 100.0}]\n[preparation]\ntype_order = [1]",
            "powder.types[0].diameter",
        ),
        (
            "[powder]\ntypes = [{diameter = 1.0, mass = 0.0, weight_percent = 100.0}]\n[preparation]\ntype_order = [1]",
            "powder.types[0].mass",
        ),
        (
            "[powder]\ntypes = [{diameter = 1.0, mass = 1.0, weight_percent = 101.0}]\n[preparation]\ntype_order = [1]",
            "powder.types[0].weight_percent",
        ),
        ("[box]\nlength = 20.0", "box.length"),
        ("[box]\nlength = 28.728", "box.length"),
        ("[box]\nlength = -3", "box.length"),
        ("[engine]\ntime_step = 0.0", "engine.time_step"),
        ("[engine]\nglobal_damping = -0.01", "engine.global_damping"),
        ("[engine]\nskin = -0.4", "engine.skin"),
        ("[engine]\ninner_skin = -0.1", "engine.inner_skin"),
        ("[engine]\nranks = [0, 1, 2]", "engine.ranks"),
        (
            "[engine]\nmax_step_fraction = 0",
            "engine.max_step_fraction",
        ),
        (
            "[preparation]\ntype_order = [1, 2, 3]",
            "preparation.type_order",
        ),
        (
            "[preparation]\ntype_order = [1, 1, 2, 3, 4, 5, 6]",
            "preparation.type_order",
        ),
        ("[preparation]\nelongation = 0.5", "preparation.elongation"),
        (
            "[preparation]\nshrink_steps = 0",
            "preparation.shrink_steps",
        ),
        (
            "[preparation]\nmax_force_ratio = 0.0",
            "preparation.max_force_ratio",
        ),
        (
            "[preparation]\nkinetic_energy_per_grain = -1.0",
            "preparation.kinetic_energy_per_grain",
        ),
        ("[preparation]\nmax_steps = 0", "preparation.max_steps"),
        ("[preparation]\ncheck_every = 0", "preparation.check_every"),
        ("[preparation]\ntime_step = 0.0", "preparation.time_step"),
        (
            "[preparation]\nshrink_damping_rate = -1.0",
            "preparation.shrink_damping_rate",
        ),
        (
            "[preparation]\nfire_max_time_step_factor = 0.0",
            "preparation.fire_max_time_step_factor",
        ),
        ("[shear]\nstrain_rate_tcol = 0.0", "shear.strain_rate_tcol"),
        ("[shear]\nstrain = -1.0", "shear.strain"),
        (
            "[shear]\nrelax_steps = 0\nrelax = true",
            "shear.relax_steps",
        ),
        (
            "[sampling]\ninterval_strain = 0.0",
            "sampling.interval_strain",
        ),
        (
            "[sampling]\ninterval_strain = 50.0",
            "sampling.interval_strain",
        ),
        ("[sampling]\ncube = 0.0", "sampling.cube"),
        ("[sampling]\ncube = 60.0", "sampling.cube"),
        ("[sampling]\nprofile_layers = 0", "sampling.profile_layers"),
        (
            "[sampling]\ntemperature_layers = 0",
            "sampling.temperature_layers",
        ),
        (
            "[sampling]\nsteady_window_strain = 0.0",
            "sampling.steady_window_strain",
        ),
        (
            "[sampling]\nsteady_window_strain = 30.0",
            "sampling.steady_window_strain",
        ),
        ("[sampling]\nerror_blocks = 1", "sampling.error_blocks"),
        ("[output]\ndir = \" \"", "output.dir"),
        (
            "[output]\ndump_format = [\"vtu\", \"vtu\"]",
            "output.dump_format",
        ),
        (
            "[output]\ncheckpoint_interval_minutes = -5.0",
            "output.checkpoint_interval_minutes",
        ),
        ("[output]\nkeep_checkpoints = 0", "output.keep_checkpoints"),
        (
            "[sweep]\nstrain_rates_tcol = [1e-3, 0.0]",
            "sweep.strain_rates_tcol[1]",
        ),
        (
            "[sweep]\nbox_lengths = [54.241, 10.0]",
            "sweep.box_lengths[1]",
        ),
    ];
    for (text, key) in cases {
        // a value may break a second rule elsewhere (a short box also fails the
        // default cube); the first error is the one about the key
        let e = err(text).all()[0].clone();
        assert!(matches!(e, ConfigError::Invalid { .. }), "{text}: {e}");
        assert_names(&e, key, Some(2));
        let msg = e.to_string();
        assert!(msg.contains("is not allowed"), "{msg}");
    }
}

#[test]
fn derived_check_without_location_says_default() {
    // the default steady window (10) exceeds the strain set on line 2: the window's
    // error has no line
    let e = err("[shear]\nstrain = 5.0\n");
    assert_names(&e, "sampling.steady_window_strain", None);
    assert!(e.to_string().contains("default or derived"), "{e}");
}

#[test]
fn several_errors_are_all_reported() {
    let e = err("[material]\nkn = -1.0\nfriction = -1.0\n");
    let all = e.all();
    assert_eq!(all.len(), 2);
    assert_names(all[0], "material.kn", Some(2));
    assert_names(all[1], "material.friction", Some(3));
    assert!(e.to_string().starts_with("2 problems"));
}

#[test]
fn unstable_time_step_is_an_overridable_error() {
    let text = "[engine]\ntime_step = 1e-4\n";
    let e = err(text);
    assert!(matches!(e, ConfigError::Unstable(_)), "{e}");
    assert_names(&e, "engine.time_step", Some(2));
    let parsed = Config::parse_with(text, "<config>", StabilityPolicy::Warn).unwrap();
    assert_eq!(parsed.warnings.len(), 1);
    assert_eq!(parsed.config.engine.settings.time_step, 1e-4);
    // raising the fraction accepts it
    assert!(Config::from_toml_str("[engine]\ntime_step = 1e-4\nmax_step_fraction = 0.5\n").is_ok());
    // at a high wall speed the Hertz time limits
    let c = Config {
        shear: ShearConfig {
            strain_rate_tcol: 10.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let s = Scales::of_config(&c);
    assert!(s.hertz_time < s.t_col);
}

#[test]
fn hertz_time_matches_integration() {
    // integrate m* x'' = -k x^{3/2} with tiny steps
    let c = Config::default();
    let v = 1.0;
    let (m, k) = (0.5, 17e6 * 0.25f64.sqrt());
    let (mut x, mut u, mut t, dt) = (0.0f64, v, 0.0, 1e-8);
    while x >= 0.0 {
        let a = -k * x.max(0.0).powf(1.5) / m;
        u += a * dt;
        x += u * dt;
        t += dt;
    }
    approx::assert_relative_eq!(c.hertz_contact_time(v), t, max_relative = 1e-3);
}

#[test]
fn io_error_names_the_path() {
    let e = Config::from_file("/nonexistent/dir/study.toml").unwrap_err();
    assert!(e.to_string().contains("/nonexistent/dir/study.toml"));
}

#[test]
fn to_toml_round_trips() {
    let mut c = Config::default();
    c.sweep.box_lengths = vec![54.241, 114.94];
    c.output.dump_format = vec![DumpFormat::Vtu];
    let text = c.to_toml_string().unwrap();
    assert_eq!(Config::from_toml_str(&text).unwrap(), c);
}

#[test]
fn hertz_duration_factor_is_the_integral() {
    // 2 ∫₀¹ (1 − x^{5/2})^{−1/2} dx with x = 1 − u² (smooth integrand, limit 2/√2.5 at
    // u = 0), by Simpson's rule; 10⁴ intervals are exact to far below the tolerance
    let f = |u: f64| {
        if u == 0.0 {
            2.0 / 2.5f64.sqrt()
        } else {
            2.0 * u / (1.0 - (1.0 - u * u).powf(2.5)).sqrt()
        }
    };
    let n = 10_000;
    let h = 1.0 / n as f64;
    let sum: f64 = (0..=n)
        .map(|k| {
            let w = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            w * f(k as f64 * h)
        })
        .sum();
    let integral = 2.0 * sum * h / 3.0;
    approx::assert_relative_eq!(HERTZ_DURATION_FACTOR, integral, max_relative = 1e-12);
}

#[test]
fn plans_beyond_any_machine_are_refused_by_key() {
    // 3e19 grains: more than the engine's 32-bit indices
    let e = err("[box]\nlength = 1e7\n[sampling]\ncube = 1e6\n");
    assert_names(&e, "box.length", Some(2));
    assert!(
        e.to_string()
            .contains("the engine holds at most 4294967295"),
        "{e}"
    );
    // cubes far below a grain
    let e = err("[sampling]\ncube = 0.01\n");
    assert_names(&e, "sampling.cube", Some(2));
    assert!(e.to_string().contains("mixing cubes"), "{e}");
    // a strain that needs more steps than any run
    let e = err("[shear]\nstrain = 1e300\n");
    assert_names(&e, "shear.strain", Some(2));
    assert!(
        e.to_string().contains("a stage may plan at most 1e13"),
        "{e}"
    );
    let e = err("[preparation]\nmax_steps = 100000000000000\n");
    assert_names(&e, "preparation.max_steps", Some(2));
    // a sweep's box is checked as the study's
    let e = err("[sweep]\nbox_lengths = [54.241, 1e7]\n");
    assert_names(&e, "sweep.box_lengths[1]", Some(2));
    // the default study's estimate: 13147 grains, well under a gigabyte
    let r = Resources::of(&Config::default());
    assert!((13_000.0..13_300.0).contains(&r.grains), "{r:?}");
    assert!(r.bytes < 1e9, "{r:?}");
}

const JKR_CONTACT: &str = r#"
[material.contact]
normal = { model = "jkr", material = { youngs_modulus = 2.32e7, poisson_ratio = 0.3 }, surface_energy = 500.0 }
damping = { model = "tsuji", restitution = 0.5 }
tangential = { model = "mindlin", stiffness = 6.5e6, damping_ratio = 0.9, friction = 0.5 }
rolling = { model = "sds", stiffness = 2e5, damping = 100.0, friction = 0.1 }
"#;

#[test]
fn a_contact_model_is_chosen_by_name_and_sets_the_scales() {
    let c = Config::from_toml_str(JKR_CONTACT).unwrap();
    let model = c.material.contact.unwrap();
    assert!(matches!(
        model.normal,
        dem_contact::granular::NormalChoice::Jkr(_)
    ));
    assert!(matches!(
        model.twisting,
        dem_contact::granular::TwistingChoice::None
    ));
    // k_n = 4/3 E*, E* = E / (2 (1 - nu^2)): within round-off of the paper's 17e6
    let kn = 4.0 / 3.0 * 2.32e7 / (2.0 * (1.0 - 0.09));
    assert_eq!(c.normal_stiffness(), kn);
    assert_eq!(c.tangential_stiffness(), 6.5e6);
    assert_eq!(c.friction_coefficients(), (0.5, 0.5));
    // written back and read again: the same model
    let again = Config::from_toml_str(&c.to_toml_string().unwrap()).unwrap();
    assert_eq!(again, c);
    // without it the text of the default study is unchanged
    assert!(
        !Config::default()
            .to_toml_string()
            .unwrap()
            .contains("contact")
    );
}

#[test]
fn contact_models_that_make_no_sense_are_refused_by_name() {
    let cases = [
        // the paper's law's keys beside a chosen model
        (format!("[material]\nkn = 1e6\n{JKR_CONTACT}"), "material.kn"),
        (
            format!("[material]\nwall_friction = 0.3\n{JKR_CONTACT}"),
            "material.wall_friction",
        ),
        // Mindlin's spring on the linear normal spring
        (
            "[material.contact]\nnormal = { model = \"hooke\", stiffness = 1e6 }\ndamping = { model = \"velocity\", coefficient = 1.0 }\ntangential = { model = \"mindlin\", stiffness = 1e6, damping_ratio = 0.5, friction = 0.5 }\n".to_string(),
            "material.contact",
        ),
        // a rolling friction without a rolling stiffness
        (
            JKR_CONTACT.replace("stiffness = 2e5, ", ""),
            "material.contact.rolling",
        ),
        // a zero rolling stiffness
        (
            JKR_CONTACT.replace("stiffness = 2e5", "stiffness = 0.0"),
            "material.contact",
        ),
        // cohesion on a model without it
        (
            JKR_CONTACT.replace("model = \"jkr\"", "model = \"hertz/material\""),
            "material.contact.normal",
        ),
        // a model that does not exist
        (
            JKR_CONTACT.replace("model = \"jkr\"", "model = \"jrk\""),
            "material.contact.normal",
        ),
        // a pull-off gap wider than the skin
        (
            format!("[engine]\nskin = 1e-4\n{JKR_CONTACT}"),
            "engine.skin",
        ),
        // a tangential spring too stiff for the time step: the model's stiffness named
        (
            JKR_CONTACT.replace("stiffness = 6.5e6", "stiffness = 6.5e10"),
            "the tangential stiffness of material.contact",
        ),
    ];
    for (text, key) in cases {
        let e = err(&text);
        let message = e.to_string();
        assert!(message.contains(key), "`{key}` not named in: {message}");
    }
}
