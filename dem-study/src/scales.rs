//! The scales of a run (`t_col`, `γ̇`, `v_aff`, steps for a strain, the time-step bound):
//! one definition, beside the study file they derive from ([`dem_io::config::Scales`]).

pub use dem_io::config::Scales;
