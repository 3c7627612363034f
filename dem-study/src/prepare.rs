//! The preparation stage: placement (unmixed slabs or mixed), dem-core's protocol
//! (damped shrink of x, FIRE relaxation) with checkpoints and exact continuation, and
//! the report of the prepared packing (volume fraction φ, `P/k_n`, coordination, the
//! largest `δ/R*`).

use crate::blowup::BlowUp;
use crate::control::{Progress, Session};
use crate::engine::{Engine, EngineCheckpoint, Study};
use crate::engine::{follow_reorder_schedule, sync_every, sync_lists};
use crate::rundir::{preflight_output_dir, write_json};
use crate::scales::Scales;
use anyhow::{Context, Result, bail};
use dem_analysis::{ThermoRow, ThermoSettings};
use dem_core::{
    FireSettings, Integrator, MixedPlacement, NeighborFinder, PairLaw, PreparationControl,
    PreparationEnd, PreparationOutcome, PreparationSettings, PreparationStage, PreparationState,
    SlabPlacement, StepHook, WallLaw, prepare_from,
};
use dem_io::checkpoint::CheckpointError;
use dem_io::config::{Config, StartState};
use dem_io::{CheckpointStore, LammpsData, State, checkpoint};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Stage name of a prepared state in its checkpoint.
pub const STAGE: &str = "preparation";

/// What `dem prepare` reports about the prepared packing.
#[derive(Debug, Clone, Serialize)]
pub struct PreparationReport {
    /// Number of grains.
    pub grains: usize,
    /// Box lengths (x, y, z) in d.
    pub box_lengths: [f64; 3],
    /// Start state (`unmixed` or `mixed`).
    pub start: String,
    /// Solid volume fraction φ.
    pub volume_fraction: f64,
    /// Pressure `P/k_n` of the packing.
    pub pressure_kn: f64,
    /// Pair contacts per grain (the coordination number is twice this).
    pub contacts_per_grain: f64,
    /// Mean coordination number `2 N_contacts / N`.
    pub coordination: f64,
    /// Grain–wall contacts.
    pub wall_contacts: usize,
    /// Largest pair overlap relative to the pair's reduced radius, `max δ/R*`.
    pub max_overlap_over_reduced_radius: f64,
    /// Whether the equilibrium criterion was met.
    pub converged: bool,
    /// The criterion, in words, with the values reached.
    pub criterion: String,
    /// Steps of the shrink.
    pub shrink_steps: u64,
    /// Steps of the relaxation.
    pub relax_steps: u64,
    /// Wall-clock seconds of the preparation.
    pub wall_time_s: f64,
    /// Worker threads.
    pub threads: usize,
}

/// dem-core's preparation settings from the `[preparation]` table.
pub fn settings(config: &Config) -> PreparationSettings {
    let p = &config.preparation;
    PreparationSettings {
        time_step: p.time_step,
        shrink_steps: p.shrink_steps,
        shrink_damping_rate: p.shrink_damping_rate,
        relaxation: p.method,
        max_relax_steps: p.max_steps,
        max_force_ratio: p.max_force_ratio,
        max_kinetic_energy_per_grain: p.kinetic_energy_per_grain,
        check_interval: p.check_every,
        fire: FireSettings {
            max_time_step_factor: p.fire_max_time_step_factor,
            ..FireSettings::default()
        },
    }
}

/// How the preparation ended in this process.
pub enum ProtocolEnd<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator> {
    /// The protocol ran to its end: the engine holding the packing (walls at rest),
    /// the outcome and the wall time in seconds over all the processes that ran it.
    Done(Box<Engine<P, W, N, I>>, PreparationOutcome, f64),
    /// Stopped (Ctrl-C, `--stop-after`) with a checkpoint written (its path printed).
    Stopped,
}

/// Where the checkpoints of a preparation into `dir` go (removed once `prepared.dem`
/// is written).
pub fn checkpoint_dir(dir: &Path) -> PathBuf {
    dir.join("checkpoints").join("preparation")
}

/// Whether a preparation into `dir` left checkpoints to continue from.
pub fn has_checkpoints(dir: &Path) -> bool {
    std::fs::read_dir(checkpoint_dir(dir)).is_ok_and(|entries| {
        entries.flatten().any(|e| {
            e.file_name()
                .to_str()
                .and_then(CheckpointStore::step_of)
                .is_some()
        })
    })
}

/// Stage name of the checkpoints written during a preparation.
pub const PREPARING: &str = "preparing";

impl<P, W, N, I, H> Study<P, W, N, I, H>
where
    P: PairLaw + Clone,
    W: WallLaw + Clone,
    N: NeighborFinder,
    I: Integrator + Clone,
    H: StepHook + Clone + Send + Sync,
{
    /// Places the configured powder and runs the protocol, or continues it from the newest
    /// readable checkpoint in [`checkpoint_dir`]`(dir)` (made with the same study text).
    /// With a folder, the loop re-orders and rebuilds at every sync step
    /// ([`crate::sync_every`]), checkpoints there when due
    /// (`output.checkpoint_interval_steps` / `_minutes`) and stops there on an interrupt or after
    /// `stop_after` steps of this process, with a checkpoint: continuing it is bitwise the
    /// preparation that never stopped. Without a folder nothing is saved (and no stop
    /// is checked).
    pub(crate) fn run_protocol(
        &self,
        config: &Config,
        text: &str,
        dir: Option<&Path>,
        session: &Session<'_>,
    ) -> Result<ProtocolEnd<P, W, N, I>> {
        let l = config.cell.length;
        let settings = settings(config);
        let store = dir
            .map(|d| {
                CheckpointStore::new(checkpoint_dir(d), config.output.keep_checkpoints as usize)
            })
            .transpose()
            .context("cannot create the preparation's checkpoint folder")?;
        let resumed = match store.as_ref().map(|s| s.load_newest::<_, _>()) {
            None => None,
            Some(Ok(loaded)) => {
                for (path, why) in &loaded.skipped {
                    println!(
                        "warning: skipped preparation checkpoint {} ({why}); falling back to an older one",
                        path.display()
                    );
                }
                Some(loaded)
            }
            Some(Err(CheckpointError::NoneValid { skipped, .. })) => {
                for (path, why) in &skipped {
                    println!(
                        "warning: preparation checkpoint {} unusable: {why}",
                        path.display()
                    );
                }
                if !skipped.is_empty() {
                    println!(
                        "warning: no usable preparation checkpoint; the preparation starts over"
                    );
                }
                None
            }
            Some(Err(e)) => return Err(e.into()),
        };
        let (mut sim, mut state): (Engine<P, W, N, I>, PreparationState) = match resumed {
            Some(loaded) => {
                let ckpt: EngineCheckpoint<P, W> = loaded.checkpoint;
                if ckpt.state.config_toml != text {
                    bail!(
                        "{} was written by a preparation of another study; remove {} to prepare this one from the start",
                        loaded.path.display(),
                        loaded.path.parent().unwrap_or(Path::new(".")).display()
                    );
                }
                // the powder's count rule gives the grains this study places
                let expected: u64 = config.grain_counts().iter().sum();
                if ckpt.state.grains.len() as u64 != expected {
                    bail!(
                        "{} holds {} grains, but this study places {expected}: it is not this preparation's; remove it to prepare this one from the start",
                        loaded.path.display(),
                        ckpt.state.grains.len()
                    );
                }
                let Some(state) = ckpt.state.preparation else {
                    bail!(
                        "{} holds no preparation state (stage {}); remove it to prepare from the start",
                        loaded.path.display(),
                        ckpt.state.stage
                    );
                };
                println!(
                    "preparation: resuming from {} (shrink {}/{} steps, relax {} steps, {:.1} s so far)",
                    loaded.path.display(),
                    state.shrink_steps_done,
                    state.shrink_steps,
                    state.relax_steps_done,
                    state.wall_time_s
                );
                (self.engine_from_checkpoint(config, &ckpt, None)?, state)
            }
            None => {
                let powder = config.powder();
                let counts = config.grain_counts();
                let p = &config.preparation;
                let placed = match p.start {
                    StartState::Unmixed => SlabPlacement {
                        type_order: p.type_order.clone(),
                        seed: p.seed,
                        ..SlabPlacement::default()
                    }
                    .place(&powder, &counts, l),
                    StartState::Mixed => MixedPlacement {
                        elongation: p.elongation,
                        seed: p.seed,
                        ..MixedPlacement::default()
                    }
                    .place(&powder, &counts, l),
                }
                .context("cannot place the grains (see [powder], [box] and [preparation])")?;
                println!(
                    "preparation: placed {} grains ({:?}) in {:.3} x {l} x {l} (phi {:.3}); shrinking x to {l}",
                    placed.grains.len(),
                    p.start,
                    placed.domain.lengths().x,
                    placed.volume_fraction()
                );
                let sim = self.engine_inner(config, placed.grains, placed.domain)?;
                let state = PreparationState::start(&sim, l, &settings)
                    .context("invalid [preparation] settings")?;
                (sim, state)
            }
        };
        let n = sim.grains().len();
        let start = Instant::now();
        let wall_before = state.wall_time_s;
        let sync = sync_every(config);
        let out = &config.output;
        if store.is_some() {
            // re-ordered between steps when due, counted from here, and at sync steps
            follow_reorder_schedule(&mut sim, config);
        } else {
            // without checkpoints nothing is synced, and the grains keep their order
            sim.set_spatial_order(None);
        }
        let mut shrink = (state.stage == PreparationStage::Shrink).then(|| {
            session
                .options
                .progress("shrink", state.shrink_steps_done, state.shrink_steps, n)
        });
        let mut relax: Option<Box<dyn Progress>> = None;
        let relax_start = state.relax_steps_done;
        let mut last_checkpoint = Instant::now();
        let mut last_checkpoint_step = state.steps_done();
        let mut failure: Option<anyhow::Error> = None;
        let mut stopped: Option<PathBuf> = None;
        let end = prepare_from(&mut sim, &mut state, &settings, &mut |sim, st, pr| {
            session.count_steps(1);
            if let Some(pr) = pr {
                let detail = format!(
                    "Lx {:.3}, max|F|/<F> {:.2e}, KE/grain {:.2e}",
                    pr.length_x, pr.force_ratio, pr.kinetic_energy_per_grain
                );
                match pr.stage {
                    PreparationStage::Shrink => {
                        if let Some(s) = shrink.as_mut() {
                            s.update(pr.step, &detail);
                        }
                    }
                    PreparationStage::Relax => {
                        relax
                            .get_or_insert_with(|| {
                                session
                                    .options
                                    .progress("relax (FIRE)", relax_start, pr.planned, n)
                            })
                            .update(pr.step, &detail);
                    }
                }
            }
            if st.stage == PreparationStage::Relax
                && let Some(mut s) = shrink.take()
            {
                s.finish(st.shrink_steps, "box at its final length");
            }
            let Some(store) = store.as_ref() else {
                return PreparationControl::Continue;
            };
            let mut at_sync = || -> Result<bool> {
                let k = st.steps_done();
                if k % sync != 0 {
                    return Ok(false);
                }
                sync_lists(sim, config)?;
                let stop = session.stop_due();
                let by_steps = out.checkpoint_interval_steps > 0
                    && k >= last_checkpoint_step + out.checkpoint_interval_steps;
                let by_time = out.checkpoint_interval_minutes > 0.0
                    && last_checkpoint.elapsed().as_secs_f64()
                        >= 60.0 * out.checkpoint_interval_minutes;
                if stop || by_steps || by_time {
                    let mut saved = *st;
                    saved.wall_time_s = wall_before + start.elapsed().as_secs_f64();
                    let mut ckpt = EngineCheckpoint::<P, W>::capture(
                        sim,
                        0.0,
                        Vec::new(),
                        text.to_string(),
                        PREPARING,
                    );
                    ckpt.state.preparation = Some(saved);
                    let path = store
                        .save(&ckpt)
                        .context("cannot write a preparation checkpoint")?;
                    last_checkpoint = Instant::now();
                    last_checkpoint_step = k;
                    if stop {
                        stopped = Some(path);
                        return Ok(true);
                    }
                }
                Ok(false)
            };
            match at_sync() {
                Ok(false) => PreparationControl::Continue,
                Ok(true) => PreparationControl::Stop,
                Err(e) => {
                    failure = Some(e);
                    PreparationControl::Stop
                }
            }
        });
        if let Some(e) = failure {
            return Err(e);
        }
        let outcome = match end {
            Ok(PreparationEnd::Done(o)) => o,
            Ok(PreparationEnd::Stopped) => {
                let path = stopped.context("the preparation stopped without a checkpoint")?;
                println!(
                    "preparation stopped after {} steps (shrink {}/{}, relax {}; stops fall on sync steps, every {sync}); checkpoint {}",
                    state.steps_done(),
                    state.shrink_steps_done,
                    state.shrink_steps,
                    state.relax_steps_done,
                    path.display()
                );
                return Ok(ProtocolEnd::Stopped);
            }
            Err(e) => {
                let last_good = match dir {
                    Some(d) => format!(
                        "the newest checkpoint in {}, if any (the preparation continues from it and would blow up again with the same study)",
                        checkpoint_dir(d).display()
                    ),
                    None => "none: nothing of this preparation was saved".to_string(),
                };
                return Err(
                    match BlowUp::from_error(
                        &e,
                        config,
                        (sim.time(), sim.grains()),
                        &Scales::of_config(config),
                        (STAGE, config.preparation.time_step),
                        &last_good,
                    ) {
                        Some(b) => b.into(),
                        None => anyhow::Error::new(e).context("preparation failed"),
                    },
                );
            }
        };
        if let Some(s) = relax.as_mut() {
            s.finish(outcome.relax_steps, "relaxed");
        }
        let wall = wall_before + start.elapsed().as_secs_f64();
        Ok(ProtocolEnd::Done(Box::new(sim), outcome, wall))
    }
}

/// Measures the report of a prepared packing.
pub(crate) fn report<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator>(
    config: &Config,
    sim: &Engine<P, W, N, I>,
    outcome: &PreparationOutcome,
    wall_time_s: f64,
) -> Result<PreparationReport> {
    let thermo = sim
        .with_snapshot(|s| {
            ThermoRow::measure(
                s,
                &ThermoSettings {
                    normal_stiffness: config.normal_stiffness(),
                    layers: config.sampling.temperature_layers as usize,
                },
                0.0,
            )
        })
        .context("cannot measure the prepared packing")?;
    let g = sim.grains();
    let n = g.len().max(1) as f64;
    let contacts = sim.contacts();
    let max_overlap = contacts
        .pairs
        .iter()
        .map(|c| {
            let (ri, rj) = (g.radius[c.i as usize], g.radius[c.j as usize]);
            c.overlap / (ri * rj / (ri + rj))
        })
        .fold(0.0, f64::max);
    let solid: f64 = g
        .radius
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    let lengths = sim.domain().lengths();
    Ok(PreparationReport {
        grains: g.len(),
        box_lengths: [lengths.x, lengths.y, lengths.z],
        start: format!("{:?}", config.preparation.start).to_lowercase(),
        volume_fraction: solid / sim.domain().volume(),
        pressure_kn: thermo.P_kn,
        contacts_per_grain: contacts.pairs.len() as f64 / n,
        coordination: 2.0 * contacts.pairs.len() as f64 / n,
        wall_contacts: contacts.walls.len(),
        max_overlap_over_reduced_radius: max_overlap,
        converged: outcome.converged,
        criterion: format!(
            "max|F_i|/<|F_contact|> = {:.3e} (limit {:.1e}) and kinetic energy per grain = {:.3e} (limit {:.1e}): {}",
            outcome.force_ratio,
            outcome.max_force_ratio,
            outcome.kinetic_energy_per_grain,
            outcome.max_kinetic_energy_per_grain,
            if outcome.converged {
                "met"
            } else {
                "NOT met within preparation.max_steps"
            }
        ),
        shrink_steps: outcome.shrink_steps,
        relax_steps: outcome.relax_steps,
        wall_time_s,
        threads: rayon::current_num_threads(),
    })
}

impl PreparationReport {
    /// The report as lines of text.
    pub fn text(&self) -> String {
        format!(
            "prepared packing: {} grains ({}), box {:.3} x {:.3} x {:.3}\n\
             volume fraction phi = {:.4}\n\
             pressure P/k_n = {:.4e}\n\
             contacts per grain = {:.3} (coordination {:.3}), wall contacts = {}\n\
             largest overlap max(delta/R*) = {:.3e}\n\
             equilibrium: {}\n\
             steps: shrink {}, relax {}; wall time {:.1} s on {} threads\n",
            self.grains,
            self.start,
            self.box_lengths[0],
            self.box_lengths[1],
            self.box_lengths[2],
            self.volume_fraction,
            self.pressure_kn,
            self.contacts_per_grain,
            self.coordination,
            self.wall_contacts,
            self.max_overlap_over_reduced_radius,
            self.criterion,
            self.shrink_steps,
            self.relax_steps,
            self.wall_time_s,
            self.threads
        )
    }
}

/// Writes a prepared engine into `dir`: `prepared.dem` (checkpoint, stage
/// `preparation`), `prepared.data` (LAMMPS data file) and, with a report,
/// `prepare.json` and `prepare.txt`.
pub(crate) fn save<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator>(
    dir: &Path,
    config_text: &str,
    sim: &Engine<P, W, N, I>,
    report: Option<&PreparationReport>,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // prepared.dem last (atomically): once it exists, the rest is there too, and a
    // process killed before it leaves a folder whose preparation starts over
    let data = LammpsData::from_state(&State {
        grains: sim.grains().clone(),
        domain: sim.domain().clone(),
        step: sim.step_count(),
        time: sim.time(),
    })
    .context("cannot write the prepared state as a LAMMPS data file")?;
    let path = dir.join("prepared.data");
    data.write_file(&path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    if let Some(r) = report {
        write_json(&dir.join("prepare.json"), r)?;
        let path = dir.join("prepare.txt");
        std::fs::write(&path, r.text())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let ckpt =
        EngineCheckpoint::<P, W>::capture(sim, 0.0, Vec::new(), config_text.to_string(), STAGE);
    let path = dir.join("prepared.dem");
    checkpoint::write_file(&path, &ckpt)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

impl<P, W, N, I, H> Study<P, W, N, I, H>
where
    P: PairLaw + Clone,
    W: WallLaw + Clone,
    N: NeighborFinder,
    I: Integrator + Clone,
    H: StepHook + Clone + Send + Sync,
{
    /// Prepares the configured system into `dir` (`prepared.dem`, `prepared.data`,
    /// `prepare.json`, `prepare.txt`), continuing from the preparation's checkpoints in
    /// `dir` when there are any; `None` when it stopped (interrupt, `stop_after` steps)
    /// with a checkpoint. Fails when equilibrium was not reached (the state is then
    /// kept as `prepared-unconverged.dem`). The preparation's checkpoints are removed
    /// once the prepared state is written.
    pub fn prepare(
        &self,
        config: &Config,
        text: &str,
        dir: &Path,
        options: &crate::RunOptions<'_>,
    ) -> crate::Result<Option<PreparationReport>> {
        crate::resources::check_memory(config, options.max_memory)?;
        Ok(self.prepare_into(config, text, dir, &Session::new(options))?)
    }

    pub(crate) fn prepare_into(
        &self,
        config: &Config,
        text: &str,
        dir: &Path,
        session: &Session<'_>,
    ) -> Result<Option<PreparationReport>> {
        preflight_output_dir(dir)?;
        let (sim, outcome, wall) = match self.run_protocol(config, text, Some(dir), session) {
            Ok(ProtocolEnd::Done(sim, outcome, wall)) => (sim, outcome, wall),
            Ok(ProtocolEnd::Stopped) => return Ok(None),
            Err(e) => {
                return Err(match e.downcast::<BlowUp>() {
                    Ok(b) => b.write_into(dir).into(),
                    Err(e) => e,
                });
            }
        };
        let report = report(config, &sim, &outcome, wall)?;
        save(dir, text, &sim, Some(&report))?;
        print!("{}", report.text());
        let checkpoints = checkpoint_dir(dir);
        if checkpoints.exists() {
            std::fs::remove_dir_all(&checkpoints)
                .with_context(|| format!("cannot remove {}", checkpoints.display()))?;
        }
        if !outcome.converged {
            let from = dir.join("prepared.dem");
            let to = dir.join("prepared-unconverged.dem");
            std::fs::rename(&from, &to)
                .with_context(|| format!("cannot rename {}", from.display()))?;
            bail!(
                "preparation did not reach equilibrium within preparation.max_steps = {} ({}); the state is in {}; raise preparation.max_steps or loosen preparation.max_force_ratio / kinetic_energy_per_grain",
                config.preparation.max_steps,
                report.criterion,
                to.display()
            );
        }
        Ok(Some(report))
    }

    /// Prepares the configured system in memory (nothing saved, no stop): the engine
    /// holding the packing, e.g. for a benchmark.
    pub fn prepare_in_memory(
        &self,
        config: &Config,
        text: &str,
    ) -> crate::Result<Engine<P, W, N, I>> {
        let session = Session::new(&crate::RunOptions::default());
        match self.run_protocol(config, text, None, &session)? {
            ProtocolEnd::Done(sim, _, _) => {
                // as a run does: the shear starts from an engine built from the
                // prepared state's checkpoint
                let ckpt = EngineCheckpoint::<P, W>::capture(
                    &*sim,
                    0.0,
                    Vec::new(),
                    text.to_string(),
                    STAGE,
                );
                Ok(self.engine_from_checkpoint(config, &ckpt, None)?)
            }
            ProtocolEnd::Stopped => {
                Err(anyhow::anyhow!("the preparation stopped before its end").into())
            }
        }
    }
}
