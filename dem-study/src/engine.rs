//! The runner's choice of engine: the pair law, the wall law and the neighbor finder a
//! caller picks, and how the study builds engines from them (fresh, from a checkpoint,
//! from a state file).

use crate::error::TimeStepMismatch;
use anyhow::{Context, Result, bail};
use dem_core::{Domain, Grains, NeighborFinder, PairLaw, Simulation, WallLaw};
use dem_io::config::Config;
use dem_io::convert::{ConvertOptions, Format, read_state};
use dem_io::{Checkpoint, checkpoint};
use dem_neighbor::MortonOrder;
use std::path::Path;

/// The engine of a study with pair law `P`, wall law `W` and neighbor finder `N`.
///
/// The integrator is dem-core's velocity Verlet; when dem-core's engine takes an
/// integrator parameter, it becomes the fourth parameter here and of [`Study`].
pub type Engine<P, W, N> = Simulation<P, W, N>;

/// A checkpoint of an engine with pair law `P` and wall law `W`: their contact
/// histories.
pub type EngineCheckpoint<P, W> = Checkpoint<<P as PairLaw>::History, <W as WallLaw>::History>;

/// The study's protocol run with a caller's pair law, wall law and neighbor finder.
///
/// The laws are cloned into every engine the study builds (after preparing, on resume,
/// for each sweep point); the finder is made afresh by `finder` for each.
pub struct Study<P, W, N> {
    pair: P,
    wall: W,
    finder: Box<dyn Fn() -> N + Send + Sync>,
}

impl<P, W, N> std::fmt::Debug for Study<P, W, N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Study")
            .field("pair", &std::any::type_name::<P>())
            .field("wall", &std::any::type_name::<W>())
            .field("finder", &std::any::type_name::<N>())
            .finish()
    }
}

impl<P, W, N> Study<P, W, N>
where
    P: PairLaw + Clone,
    W: WallLaw + Clone,
    N: NeighborFinder,
{
    /// A study with these laws; `finder` makes the neighbor finder of each engine.
    pub fn new(pair: P, wall: W, finder: impl Fn() -> N + Send + Sync + 'static) -> Self {
        Self {
            pair,
            wall,
            finder: Box::new(finder),
        }
    }

    /// The pair law.
    pub fn pair_law(&self) -> &P {
        &self.pair
    }

    /// Builds the engine for `grains` in `domain` with the study's laws, the
    /// configuration's engine settings and Morton re-ordering every
    /// `engine.reorder_every` rebuilds done by the engine itself.
    pub fn engine(
        &self,
        config: &Config,
        grains: Grains,
        domain: Domain,
    ) -> crate::Result<Engine<P, W, N>> {
        Ok(self.engine_inner(config, grains, domain)?)
    }

    fn engine_inner(
        &self,
        config: &Config,
        grains: Grains,
        domain: Domain,
    ) -> Result<Engine<P, W, N>> {
        let mut sim = Simulation::new(
            grains,
            domain,
            self.pair.clone(),
            self.wall.clone(),
            (self.finder)(),
            config.engine_settings(),
        )
        .context("cannot build the simulation")?;
        if config.engine.settings.reorder_every > 0 {
            sim.set_spatial_order(Some(Box::new(MortonOrder)));
        }
        Ok(sim)
    }

    /// As [`engine`](Self::engine), but the engine does not re-order by itself: the run
    /// loop re-orders on its own schedule ([`crate::Reorderer`]), which a checkpoint can
    /// restart exactly (the engine's rebuild counter is not part of a checkpoint).
    pub(crate) fn engine_loop_reordered(
        &self,
        config: &Config,
        grains: Grains,
        domain: Domain,
    ) -> Result<Engine<P, W, N>> {
        let mut sim = self.engine_inner(config, grains, domain)?;
        let mut settings = *sim.settings();
        settings.reorder_every = 0;
        sim.set_settings(settings)?;
        sim.set_spatial_order(None);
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
    ) -> Result<Engine<P, W, N>> {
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
        let mut sim =
            self.engine_loop_reordered(config, state.grains.clone(), state.domain.clone())?;
        ckpt.restore_into(&mut sim)
            .context("cannot restore the contact histories of the checkpoint")?;
        Ok(sim)
    }

    /// An engine for a state loaded by [`load_state`]: a checkpoint continues exactly;
    /// a state without histories gets fresh forces (first evaluation without history
    /// advance).
    pub fn engine_for(
        &self,
        config: &Config,
        ckpt: &EngineCheckpoint<P, W>,
    ) -> crate::Result<Engine<P, W, N>> {
        Ok(self.engine_for_inner(config, ckpt)?)
    }

    pub(crate) fn engine_for_inner(
        &self,
        config: &Config,
        ckpt: &EngineCheckpoint<P, W>,
    ) -> Result<Engine<P, W, N>> {
        if ckpt.state.stage == IMPORTED {
            let mut sim = self.engine_loop_reordered(
                config,
                ckpt.state.grains.clone(),
                ckpt.state.domain.clone(),
            )?;
            sim.setup()
                .context("cannot evaluate the forces of the imported state")?;
            Ok(sim)
        } else {
            self.engine_from_checkpoint(config, ckpt, None)
        }
    }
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
        return checkpoint::read_file(path)
            .with_context(|| format!("cannot read the checkpoint {}", path.display()));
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
