//! The runner's choice of engine: the pair law, the wall law and the neighbor finder a
//! caller picks, and how the study builds engines from them (fresh, from a checkpoint,
//! from a state file).

use crate::error::{StudyError, TimeStepMismatch};
use anyhow::{Context, Result, bail};
use dem_core::{
    Domain, Grains, Integrator, NeighborFinder, NoHook, PairLaw, PressureControl, ReorderSchedule,
    Simulation, StepHook, VelocityTable, VelocityVerlet, WallDrive, WallLaw,
};
use dem_io::config::{Config, TopWallControl};
use dem_io::convert::{ConvertOptions, Format, read_state};
use dem_io::{Checkpoint, checkpoint};
use dem_neighbor::MortonOrder;
use std::path::Path;

/// The engine of a study with pair law `P`, wall law `W`, neighbor finder `N` and
/// integrator `I` (dem-core's velocity Verlet unless the study is given another).
pub type Engine<P, W, N, I = VelocityVerlet> = Simulation<P, W, N, I>;

/// A checkpoint of an engine with pair law `P` and wall law `W`: their contact
/// histories.
pub type EngineCheckpoint<P, W> = Checkpoint<<P as PairLaw>::History, <W as WallLaw>::History>;

/// The study's protocol run with a caller's pair law, wall law, neighbor finder,
/// integrator and step hook.
///
/// The laws, the integrator and the hook are cloned into every engine and stage the
/// study builds (after preparing, on resume, for each sweep point); the finder is made
/// afresh by `finder` for each. The hook ([`StepHook`]) acts between the steps of the
/// shear and relaxation stages (the preparation steers the grains with its own hooks).
/// A hook that keeps state across steps must not, for exact resume: a checkpoint saves
/// the engine, not the hook (draw random numbers from the step and the grain id).
pub struct Study<P, W, N, I = VelocityVerlet, H = NoHook> {
    pair: P,
    wall: W,
    finder: Box<dyn Fn() -> N + Send + Sync>,
    integrator: I,
    hook: H,
}

impl<P, W, N, I, H> std::fmt::Debug for Study<P, W, N, I, H> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Study")
            .field("pair", &std::any::type_name::<P>())
            .field("wall", &std::any::type_name::<W>())
            .field("finder", &std::any::type_name::<N>())
            .field("integrator", &std::any::type_name::<I>())
            .field("hook", &std::any::type_name::<H>())
            .finish()
    }
}

impl<P, W, N> Study<P, W, N>
where
    P: PairLaw + Clone,
    W: WallLaw + Clone,
    N: NeighborFinder,
{
    /// A study with these laws, velocity Verlet and no step hook; `finder` makes the
    /// neighbor finder of each engine.
    pub fn new(pair: P, wall: W, finder: impl Fn() -> N + Send + Sync + 'static) -> Self {
        Self {
            pair,
            wall,
            finder: Box::new(finder),
            integrator: VelocityVerlet,
            hook: NoHook,
        }
    }
}

impl<P, W, N, I, H> Study<P, W, N, I, H>
where
    P: PairLaw + Clone,
    W: WallLaw + Clone,
    N: NeighborFinder,
    I: Integrator + Clone,
    H: StepHook + Clone + Send + Sync,
{
    /// The same study stepped by `integrator`.
    pub fn with_integrator<J: Integrator + Clone>(self, integrator: J) -> Study<P, W, N, J, H> {
        Study {
            pair: self.pair,
            wall: self.wall,
            finder: self.finder,
            integrator,
            hook: self.hook,
        }
    }

    /// The same study with `hook` acting between the steps of its shear and
    /// relaxation stages.
    pub fn with_hook<G: StepHook + Clone + Send + Sync>(self, hook: G) -> Study<P, W, N, I, G> {
        Study {
            pair: self.pair,
            wall: self.wall,
            finder: self.finder,
            integrator: self.integrator,
            hook,
        }
    }

    /// The pair law.
    pub fn pair_law(&self) -> &P {
        &self.pair
    }

    /// The step hook of the shear and relaxation stages.
    pub(crate) fn hook(&self) -> &H {
        &self.hook
    }

    /// Builds the engine for `grains` in `domain` with the study's laws and
    /// integrator, the configuration's engine settings, and Morton re-ordering every
    /// `engine.reorder_every` rebuilds between steps ([`follow_reorder_schedule`]).
    pub fn engine(
        &self,
        config: &Config,
        grains: Grains,
        domain: Domain,
    ) -> crate::Result<Engine<P, W, N, I>> {
        Ok(self.engine_inner(config, grains, domain)?)
    }

    pub(crate) fn engine_inner(
        &self,
        config: &Config,
        grains: Grains,
        domain: Domain,
    ) -> Result<Engine<P, W, N, I>> {
        let mut sim = Simulation::with_integrator(
            grains,
            domain,
            self.pair.clone(),
            self.wall.clone(),
            (self.finder)(),
            config.engine_settings(),
            self.integrator.clone(),
        )
        .context("cannot build the simulation")?;
        sim.set_summation(config.engine.summation_for(false));
        sim.set_wall_extent(config.walls.extent);
        follow_reorder_schedule(&mut sim, config);
        Ok(sim)
    }

    /// Builds the engine from a checkpoint and restores its clock and contact
    /// histories, so that stepping continues exactly as if never interrupted. The
    /// engine settings are the configuration's: for a stage that continues (`resumed`
    /// with the checkpoint at `path`), the time step is the checkpoint's, and a study
    /// asking for another one is an error naming both unless `time_step_override`.
    pub(crate) fn engine_from_checkpoint(
        &self,
        config: &Config,
        ckpt: &EngineCheckpoint<P, W>,
        resumed: Option<(&Path, bool)>,
    ) -> Result<Engine<P, W, N, I>> {
        let state = &ckpt.state;
        if let Some((path, time_step_override)) = resumed {
            let (saved, asked) = (state.settings.time_step, config.engine.settings.time_step);
            if saved.to_bits() != asked.to_bits() && !time_step_override {
                return Err(TimeStepMismatch {
                    path: path.to_path_buf(),
                    checkpoint: saved,
                    study: asked,
                }
                .into());
            }
        }
        let mut sim = self.engine_inner(config, state.grains.clone(), state.domain.clone())?;
        ckpt.restore_into(&mut sim)
            .context("cannot restore the contact histories of the checkpoint")?;
        Ok(sim)
    }

    /// An engine for a state loaded by [`load_state`]: a checkpoint continues exactly;
    /// a state without histories gets fresh forces (first evaluation without history
    /// advance). A state this study cannot run ([`check_imported`]) is refused.
    pub fn engine_for(
        &self,
        config: &Config,
        ckpt: &EngineCheckpoint<P, W>,
    ) -> crate::Result<Engine<P, W, N, I>> {
        Ok(self.engine_for_inner(config, ckpt)?)
    }

    pub(crate) fn engine_for_inner(
        &self,
        config: &Config,
        ckpt: &EngineCheckpoint<P, W>,
    ) -> Result<Engine<P, W, N, I>> {
        check_imported(config, &ckpt.state.grains, &ckpt.state.domain)?;
        if ckpt.state.stage == IMPORTED {
            let mut sim =
                self.engine_inner(config, ckpt.state.grains.clone(), ckpt.state.domain.clone())?;
            sim.setup()
                .context("cannot evaluate the forces of the imported state")?;
            Ok(sim)
        } else {
            self.engine_from_checkpoint(config, ckpt, None)
        }
    }
}

/// Makes `sim` re-order its grains as a study does: along the Morton curve every
/// `engine.reorder_every` neighbor rebuilds (none when 0), between steps
/// ([`ReorderSchedule::AfterStep`]), counting from now.
pub fn follow_reorder_schedule<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator>(
    sim: &mut Engine<P, W, N, I>,
    config: &Config,
) {
    if config.engine.settings.reorder_every > 0 {
        sim.set_spatial_order(Some(Box::new(MortonOrder)));
    } else {
        sim.set_spatial_order(None);
    }
    sim.set_reorder_schedule(ReorderSchedule::AfterStep);
}

/// Re-orders the grains now along the Morton curve (or, with re-ordering off, rebuilds
/// the neighbor list now), so that the engine's state is that of an engine restored
/// from a checkpoint taken here; the re-ordering clock restarts. Studies do this at
/// every sync step ([`crate::sync_every`]).
pub fn sync_lists<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator>(
    sim: &mut Engine<P, W, N, I>,
    config: &Config,
) -> crate::Result<()> {
    // the engine's own spatial order (Morton, set by follow_reorder_schedule)
    let reordered = config.engine.settings.reorder_every > 0
        && sim
            .reorder_along_spatial_order()
            .map_err(|e| StudyError::Failed(format!("re-ordering failed: {e}")))?;
    if !reordered {
        sim.rebuild()
            .map_err(|e| StudyError::Failed(format!("neighbor rebuild failed: {e}")))?;
    }
    sim.set_reorder_clock(0);
    Ok(())
}

/// How `config`'s `[walls]` drives the top wall along z, for a system of grains of
/// total mass `total_mass` (a pressure wall of `walls.mass = 0` weighs as much as all
/// of them: [`Simulation::total_mass`](dem_core::Simulation::total_mass), summed in the
/// order of their ids so that a re-ordered or split state gives the same mass).
pub fn top_wall_drive(config: &Config, total_mass: f64) -> WallDrive {
    let w = &config.walls;
    match w.top {
        TopWallControl::Height => WallDrive::Fixed,
        TopWallControl::Velocity => WallDrive::Velocity(VelocityTable {
            points: w.velocity_table.iter().map(|p| (p[0], p[1])).collect(),
        }),
        TopWallControl::Pressure => {
            let mass = if w.mass > 0.0 { w.mass } else { total_mass };
            WallDrive::Pressure(PressureControl {
                pressure: w.pressure_kn * config.normal_stiffness(),
                mass,
                damping_rate: w.damping_rate,
            })
        }
    }
}

/// Steps between sync points: multiples of this (and the ends of the stages) are where
/// the loop re-orders the grains and rebuilds the neighbor list in every run
/// ([`sync_lists`]), and the only steps where it checkpoints or stops. A run that stops
/// there and resumes in a new process is then bitwise the run that never stopped.
/// `min(1000, output.checkpoint_interval_steps)` (1000 without step checkpoints): an
/// interrupt takes effect within that many steps.
pub fn sync_every(config: &Config) -> u64 {
    match config.output.checkpoint_interval_steps {
        0 => 1000,
        n => n.min(1000),
    }
}

/// Reads the state file at `path` as [`load_state`] would and checks it, for `config`
/// too ([`check_imported`]), without keeping it: for a command that must refuse a bad
/// state before it writes anything.
pub fn check_state_file(path: &Path, config: &Config) -> crate::Result<()> {
    let check = || -> Result<()> {
        let state = if Format::from_path(path)? == Format::Checkpoint {
            let saved = checkpoint::read_state(path)
                .with_context(|| format!("cannot read the checkpoint {}", path.display()))?;
            let state = saved.to_state();
            dem_io::convert::check_state(&state).with_context(|| {
                format!("the checkpoint {} holds an invalid state", path.display())
            })?;
            state
        } else if Format::from_path(path)? == Format::Vtu {
            bail!(
                "{}: a VTU file holds no box; give a checkpoint (.dem) or a LAMMPS data file (.data)",
                path.display()
            );
        } else {
            read_state(path, &ConvertOptions::default())
                .with_context(|| format!("cannot read the state {}", path.display()))?
        };
        check_imported(config, &state.grains, &state.domain)
            .with_context(|| format!("the state {} cannot be run", path.display()))?;
        Ok(())
    };
    Ok(check()?)
}

/// The speed `v_R` at which a head-on collision of two grains of radius `r` and mass
/// `m` would press them together by a whole radius: the undamped Hertz contact
/// (`F = k_n sqrt(R*) δ^{3/2}`, `R* = r/2`, `m* = m/2`) stores
/// `(2/5) k_n sqrt(R*) δ^{5/2}` at overlap `δ`, so `½ m* v_R² = (2/5) k_n sqrt(R*) r^{5/2}`.
/// About 1550 d/τ for the paper's type 1.
pub fn overlap_speed(kn: f64, r: f64, m: f64) -> f64 {
    let (reduced_radius, reduced_mass) = (0.5 * r, 0.5 * m);
    (0.8 * kn * reduced_radius.sqrt() * r.powf(2.5) / reduced_mass).sqrt()
}

/// Checks a state from outside the run (a data file, a dump, a checkpoint given as
/// `preparation.from`, `dem shear --state`, `dem relax`, `dem bench --state`) against
/// what `config` can run, beyond what every reader checks
/// ([`dem_io::convert::check_state`]):
/// - each periodic axis longer than `2 (d_max + engine.skin)` (the state's largest
///   diameter), so that a pair's minimum image is unique (the rule `box.length` obeys);
/// - no grain faster than `v_wall + v_R`: the fastest wall (the state's, or the study's
///   `v_aff = γ̇ L` for the state's wall gap) plus [`overlap_speed`] of the state's
///   smallest grain. A grain faster than that relative to every wall would, in one
///   collision, press into a grain like itself by more than its radius: no packing
///   or shear flow holds such speeds, only a state in other units or a broken one.
pub fn check_imported(config: &Config, grains: &Grains, domain: &Domain) -> Result<()> {
    let d_max = 2.0 * grains.radius.iter().copied().fold(0.0, f64::max);
    let skin = config.engine.settings.skin;
    let lengths = domain.lengths();
    for k in 0..3 {
        let need = 2.0 * (d_max + skin);
        if domain.periodic[k] && lengths[k].partial_cmp(&need) != Some(std::cmp::Ordering::Greater)
        {
            let axis = ["x", "y", "z"][k];
            bail!(
                "its box is {} long along the periodic axis {axis}, not more than 2 (d_max + engine.skin) = 2 ({d_max} + {skin}) = {need}: a pair's minimum image would not be unique; give a larger box (or a smaller engine.skin)",
                lengths[k]
            );
        }
    }
    let Some(smallest) =
        (0..grains.len()).min_by(|&a, &b| grains.radius[a].total_cmp(&grains.radius[b]))
    else {
        return Ok(());
    };
    let v_r = overlap_speed(
        config.normal_stiffness(),
        grains.radius[smallest],
        grains.mass[smallest],
    );
    let study_wall = crate::Scales::of_domain(config, domain).wall_speed;
    let state_wall = domain
        .walls
        .iter()
        .map(|w| w.velocity.norm())
        .fold(0.0, f64::max);
    let v_wall = study_wall.max(state_wall);
    let bound = v_wall + v_r;
    let within = |speed: f64| speed <= bound;
    if let Some(i) = (0..grains.len()).find(|&i| !within(grains.velocity[i].norm())) {
        bail!(
            "grain {} moves at |v| = {:e}, above the bound v_wall + v_R = {v_wall:e} + {v_r:e} = {bound:e} (the fastest wall, plus the speed at which a head-on collision of the smallest grains, r = {}, would press them together by a whole radius under material.kn = {:e}); is the state in other units, or broken?",
            grains.id[i],
            grains.velocity[i].norm(),
            grains.radius[smallest],
            config.normal_stiffness()
        );
    }
    Ok(())
}

/// Stage name of a state imported from a file without contact histories.
const IMPORTED: &str = "imported";

/// Loads a prepared state: a checkpoint (contact histories included) or any state file
/// dem-io reads (LAMMPS data file: walls at the z bounds; dump: its last frame).
pub fn load_state<P: PairLaw, W: WallLaw>(path: &Path) -> crate::Result<EngineCheckpoint<P, W>> {
    Ok(load_state_inner::<P, W>(path)?)
}

pub(crate) fn load_state_inner<P: PairLaw, W: WallLaw>(
    path: &Path,
) -> Result<EngineCheckpoint<P, W>> {
    let format = Format::from_path(path)?;
    if format == Format::Checkpoint {
        let ckpt: EngineCheckpoint<P, W> = checkpoint::read_file(path)
            .with_context(|| format!("cannot read the checkpoint {}", path.display()))?;
        // a checkpoint whose checksum holds may still carry a state no run could
        // have written (written by other code): checked as any imported state
        dem_io::convert::check_state(&ckpt.state.to_state())
            .with_context(|| format!("the checkpoint {} holds an invalid state", path.display()))?;
        return Ok(ckpt);
    }
    if format == Format::Vtu {
        bail!(
            "{}: a VTU file holds no box; give a checkpoint (.dem) or a LAMMPS data file (.data)",
            path.display()
        );
    }
    let state = read_state(path, &ConvertOptions::default())
        .with_context(|| format!("cannot read the state {}", path.display()))?;
    Ok(Checkpoint {
        state: dem_io::SavedState::from_state(&state, IMPORTED),
        pair_histories: Vec::new(),
        wall_histories: Vec::new(),
    })
}
