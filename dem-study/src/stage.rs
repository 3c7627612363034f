//! The shear and relaxation stages of one run, on one engine: the top wall moves at
//! `v_aff` for the shear's steps, then stops for the relaxation's; the registered
//! outputs ([`crate::output`]) write on their schedules; at every sync step
//! ([`crate::sync_every`]) the grains are re-ordered and the neighbor list rebuilt as
//! an engine restored from a checkpoint has them, and only there the stage
//! checkpoints or stops. So a run stopped and resumed in a new process is bitwise the
//! run that never stopped.

use crate::blowup::BlowUp;
use crate::control::{PROGRESS_EVERY, Progress, Session};
use crate::engine::{Engine, EngineCheckpoint, follow_reorder_schedule, sync_every, sync_lists};
use crate::output::{
    Energy, FieldSeries, Frames, Mixing, Output, Profiles, Sample, Schedule, Thermo, Walls,
};
use crate::rundir::{RunDir, RunInfo};
use crate::scales::Scales;
use crate::study::Outcome;
use anyhow::{Context, Result};
use dem_core::{
    ContactList, Integrator, NeighborFinder, PairLaw, Snapshot, StepHook, Summation, WallLaw,
    WallSide,
};
use dem_io::CheckpointStore;
use dem_io::config::Config;
use std::path::PathBuf;
use std::time::Instant;

/// The shear and relaxation stages of one run, on one engine.
pub(crate) struct Stage<'a, P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator, H: StepHook> {
    config: &'a Config,
    text: &'a str,
    rd: &'a RunDir,
    sim: Engine<P, W, N, I>,
    /// The checkpoints (rank 0's; none on the other ranks of a split run).
    store: Option<CheckpointStore>,
    session: &'a Session<'a>,
    hook: H,
    info: RunInfo,
    scales: Scales,
    shear_steps: u64,
    relax_steps: u64,
    sample_every: u64,
    /// Strain at the end of the shear (the relaxation's strain).
    pub strain_at_stop: f64,
    last_checkpoint: Instant,
    last_checkpoint_step: u64,
    /// Whether this process writes (rank 0, or the only process).
    io: bool,
    /// Grains of the whole system (of every rank's, when split).
    grains: usize,
}

impl<'a, P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator, H: StepHook>
    Stage<'a, P, W, N, I, H>
{
    /// The stages of `config` for the engine `sim` (prepared, or restored from a
    /// checkpoint); `relax_only`: no shear; `wall_gap`: the gap the stage's scales
    /// were set from, for a resumed stage (its checkpoint's, when recorded).
    pub fn new(
        (config, text): (&'a Config, &'a str),
        rd: &'a RunDir,
        mut sim: Engine<P, W, N, I>,
        store: Option<CheckpointStore>,
        session: &'a Session<'a>,
        (relax_only, hook): (bool, H),
        wall_gap: Option<f64>,
    ) -> Result<Self> {
        // a resumed stage keeps the gap its scales were set from (a wall driven along
        // z has left it); a fresh one takes the state's
        let scales = match wall_gap {
            Some(gap) => Scales::new(config, gap),
            None => Scales::of_domain(config, sim.domain()),
        };
        let height = scales.wall_gap;
        let io = store.is_some();
        if io && (height - config.cell.length).abs() > 1e-9 * height {
            println!(
                "note: the state's box height {height} differs from box.length = {}; v_aff = gamma_dot x {height}",
                config.cell.length
            );
        }
        let shear_steps = if relax_only {
            0
        } else {
            scales.steps_for_strain(config.shear.strain)
        };
        let relax_steps = if config.shear.relax || relax_only {
            config.shear.relax_steps
        } else {
            0
        };
        // the sampling asks for contacts every sample_every steps: they are evaluated
        // again then (to round-off) instead of keeping every pair's force
        sim.set_keep_pair_forces(false);
        // the stage counts re-orderings from its start, a sync step (where the clock of
        // an engine restored from a checkpoint is 0 too)
        follow_reorder_schedule(&mut sim, config);
        let sim_step = sim.step_count();
        let mut counts = [sim.owned() as u64];
        sim.sum_over_ranks(&mut counts);
        let grains = counts[0] as usize;
        let mut info = if io {
            RunInfo::load(&rd.root).unwrap_or_default()
        } else {
            RunInfo::default()
        };
        info.grains = grains;
        info.box_length = height;
        info.strain_rate_tcol = config.shear.strain_rate_tcol;
        info.t_col = scales.t_col;
        info.wall_speed = scales.wall_speed;
        info.strain = if relax_only { 0.0 } else { config.shear.strain };
        info.relax_only = relax_only;
        info.shear_steps = shear_steps;
        info.relax_steps = relax_steps;
        info.time_step = config.engine.settings.time_step;
        info.sample_every = scales.sample_every(config);
        info.threads = rayon::current_num_threads();
        info.status = "running".into();
        info.describe_scale();
        if io {
            info.save(&rd.root)?;
            println!("{}", info.scale);
        }
        Ok(Self {
            config,
            text,
            rd,
            sim,
            store,
            session,
            hook,
            sample_every: info.sample_every,
            info,
            scales,
            shear_steps,
            relax_steps,
            strain_at_stop: 0.0,
            last_checkpoint: Instant::now(),
            last_checkpoint_step: sim_step,
            io,
            grains,
        })
    }

    /// Saves `run.json` (rank 0 only).
    fn save_info(&self) -> Result<()> {
        if self.io {
            self.info.save(&self.rd.root)?;
        }
        Ok(())
    }

    fn strain(&self) -> f64 {
        if self.sim.step_count() <= self.shear_steps {
            self.scales.strain_at(self.sim.time())
        } else {
            self.strain_at_stop
        }
    }

    fn stage_name(&self) -> &'static str {
        if self.sim.step_count() < self.shear_steps
            || (self.sim.step_count() == self.shear_steps && self.wall_moving())
        {
            "shear"
        } else {
            "relax"
        }
    }

    fn wall_moving(&self) -> bool {
        self.sim
            .domain()
            .wall(WallSide::Top)
            .is_some_and(|w| w.velocity.x != 0.0)
    }

    /// The shear's outputs: thermo, mixing and profiles every `sample_every` steps and
    /// at the end, frames on their own interval.
    fn shear_outputs(&self) -> Vec<Box<dyn Output>> {
        let samples = Schedule {
            every: self.sample_every,
            origin: 0,
            at_end: true,
        };
        let mut outputs: Vec<Box<dyn Output>> = vec![
            Box::new(Thermo::shear(self.config, &self.scales, samples)),
            Box::new(Mixing::series(self.config, &self.scales, samples)),
            Box::new(Profiles::series(self.config, samples)),
            Box::new(Walls::series(self.config, samples)),
        ];
        if let Some(fields) = FieldSeries::configured(self.config, samples, self.scales.wall_gap) {
            outputs.push(Box::new(fields));
        }
        if let Some(energy) = Energy::configured(self.config, samples) {
            outputs.push(Box::new(energy));
        }
        for f in Frames::configured(self.config) {
            outputs.push(Box::new(f));
        }
        outputs
    }

    /// The relaxation's outputs: its thermo series every `every` steps counted from the
    /// shear's end and at the end, frames on their own interval.
    fn relax_outputs(&self, every: u64) -> Vec<Box<dyn Output>> {
        let samples = Schedule {
            every,
            origin: self.shear_steps,
            at_end: true,
        };
        let mut outputs: Vec<Box<dyn Output>> = vec![Box::new(Thermo::relaxation(
            self.config,
            &self.scales,
            samples,
        ))];
        for f in Frames::configured(self.config) {
            outputs.push(Box::new(f));
        }
        outputs
    }

    /// Runs the stages to their end (or to a stop).
    pub fn run(&mut self) -> Result<Outcome> {
        // the top wall along z, in the shear and the relaxation ([walls])
        // only a pressure wall of walls.mass = 0 weighs the system (collective when split:
        // every rank has the same study, so all take part or none)
        let w = &self.config.walls;
        let total_mass = if w.top == dem_io::config::TopWallControl::Pressure && w.mass <= 0.0 {
            self.sim.total_mass()
        } else {
            0.0
        };
        let drive = crate::engine::top_wall_drive(self.config, total_mass);
        self.sim
            .set_wall_drive(WallSide::Top, drive)
            .map_err(|e| crate::StudyError::Failed(format!("invalid [walls]: {e}")))?;
        // the shear
        if self.sim.step_count() < self.shear_steps {
            let v_aff = self.scales.wall_speed;
            self.sim.set_wall_shear_velocity(WallSide::Top, v_aff, 0.0);
            // the energy tally counts from the shear's start (a resumed run's comes
            // back with its checkpoint)
            if self.config.sampling.energy_every > 0
                && self.sim.step_count() == 0
                && self.sim.energy_tally().is_none()
            {
                self.sim
                    .start_energy_tally()
                    .map_err(|e| anyhow::anyhow!("cannot start the energy tally: {e}"))?;
            }
            let mut outputs = self.shear_outputs();
            let shear_gamma = |s: &Self| format!("gamma = {:.4}", s.strain());
            if self.phase(("shear", true), &mut outputs, self.shear_steps, shear_gamma)? {
                return self.stop();
            }
            self.strain_at_stop = self.strain();
            sync_lists(&mut self.sim, self.config)?;
            self.checkpoint()?;
        } else if self.stage_name() == "shear" {
            self.strain_at_stop = self.strain();
        }
        // the relaxation: wall stopped, P(t) recorded
        let end = self.shear_steps + self.relax_steps;
        if self.relax_steps > 0 && self.sim.step_count() < end {
            self.sim.set_wall_shear_velocity(WallSide::Top, 0.0, 0.0);
            let every = self.sample_every.min((self.relax_steps / 100).max(1));
            let mut outputs = self.relax_outputs(every);
            if self.phase(("relax", false), &mut outputs, end, |_| {
                "wall stopped".into()
            })? {
                return self.stop();
            }
            sync_lists(&mut self.sim, self.config)?;
            self.checkpoint()?;
        }
        self.info.status = "finished".into();
        self.info.step = self.sim.step_count();
        self.save_info()?;
        let title = format!(
            "step {}, gamma = {:.3}",
            self.sim.step_count(),
            self.strain()
        );
        let path = self.rd.root.join("plots").join("snapshot.png");
        // (the whole system, gathered at rank 0 when split)
        let figure = if self.sim.is_split() {
            self.sim.with_gathered_snapshot(|s| {
                crate::figures::snapshot_figure(s.grains, s.domain, &path, &title)
            })
        } else {
            Some(crate::figures::snapshot_figure(
                self.sim.grains(),
                self.sim.domain(),
                &path,
                &title,
            ))
        };
        if let Some(result) = figure {
            result?;
        }
        Ok(Outcome::Finished)
    }

    /// Runs one stage up to step `end` with its outputs (set up here, written at step
    /// 0 of a fresh run when `initial`, finished at the end) and its progress (`detail`
    /// of the current state); true when it stopped at a sync step.
    fn phase(
        &mut self,
        (name, initial): (&str, bool),
        outputs: &mut [Box<dyn Output>],
        end: u64,
        detail: impl Fn(&Self) -> String,
    ) -> Result<bool> {
        if self.io {
            for o in outputs.iter_mut() {
                o.setup(self.rd)?;
            }
        }
        if initial && self.sim.step_count() == 0 {
            self.write_due(outputs, end)?;
        }
        let n = self.grains;
        let mut progress: Box<dyn Progress> =
            self.session
                .options
                .progress(name, self.sim.step_count(), end, n);
        let timer = (Instant::now(), self.sim.step_count());
        while self.sim.step_count() < end {
            if self.advance(outputs, end)? {
                self.record_speed(timer);
                return Ok(true);
            }
            if self.sim.step_count() % PROGRESS_EVERY == 0 {
                progress.update(self.sim.step_count(), &detail(self));
            }
        }
        progress.finish(self.sim.step_count(), &detail(self));
        self.record_speed(timer);
        if self.io {
            for o in outputs.iter_mut() {
                o.finish()?;
            }
        }
        Ok(false)
    }

    /// Records the speed of the stage since `(start, start_step)` in `run.json`.
    fn record_speed(&mut self, (start, start_step): (Instant, u64)) {
        let steps = self.sim.step_count().saturating_sub(start_step);
        let t = start.elapsed().as_secs_f64();
        if steps > 0 && t > 0.0 {
            self.info.steps_per_second = Some(steps as f64 / t);
            self.info.grain_steps_per_second = Some(steps as f64 * self.grains as f64 / t);
            self.info.describe_scale();
        }
    }

    /// The next step after the current one where the loop acts: an output is due,
    /// frames fall due (every `output.dump_interval` steps), a sync step, a progress
    /// report (every [`PROGRESS_EVERY`] steps) or the end. The engine runs the steps up
    /// to it in one call.
    fn next_event(&self, outputs: &[Box<dyn Output>], end: u64) -> u64 {
        let k = self.sim.step_count();
        let every = |m: u64| Schedule {
            every: m,
            origin: 0,
            at_end: false,
        };
        outputs
            .iter()
            .map(|o| o.schedule().next_after(k))
            .chain([
                end,
                every(self.config.output.dump_interval).next_after(k),
                every(sync_every(self.config)).next_after(k),
                every(PROGRESS_EVERY).next_after(k),
            ])
            .min()
            .unwrap_or(end)
            .max(k + 1)
    }

    /// The steps up to the next event, the outputs due there, and at a sync step the
    /// re-ordering, a checkpoint when due or the stop; true to stop.
    fn advance(&mut self, outputs: &mut [Box<dyn Output>], end: u64) -> Result<bool> {
        let target = self.next_event(outputs, end);
        self.step_engine(target)?;
        self.write_due(outputs, end)?;
        self.at_sync()
    }

    /// Writes the outputs due at the current step, from one snapshot (with contacts
    /// only when one of them reads them).
    fn write_due(&mut self, outputs: &mut [Box<dyn Output>], end: u64) -> Result<()> {
        let k = self.sim.step_count();
        let due: Vec<usize> = (0..outputs.len())
            .filter(|&i| outputs[i].schedule().due(k, end))
            .collect();
        if due.is_empty() {
            return Ok(());
        }
        let strain = self.strain();
        let with_contacts = due.iter().any(|&i| outputs[i].needs_contacts());
        let energy = self.sim.energy_book();
        let mut write = |s: &Snapshot<'_>| -> crate::Result<()> {
            let sample = Sample {
                snapshot: s,
                strain,
                energy: energy.as_ref(),
            };
            for &i in &due {
                outputs[i].write(&sample)?;
            }
            Ok(())
        };
        let canonical = self.sim.is_split() || self.sim.summation() == Summation::ByPartner;
        let written = if canonical {
            // the whole system in a fixed order (gathered at rank 0 when split; the
            // other ranks write nothing)
            self.sim.with_gathered_snapshot(write).unwrap_or(Ok(()))
        } else if with_contacts {
            self.sim.with_snapshot(write)
        } else {
            let none = ContactList::default();
            let s = Snapshot::new(
                k,
                self.sim.time(),
                self.sim.grains(),
                self.sim.domain(),
                &none,
            );
            write(&s)
        };
        written.map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// Engine steps up to step `target`, the hook acting between them (the engine
    /// re-orders the grains between steps when due); a blow-up becomes its report (written to the run folder,
    /// the run marked `blew-up`; no checkpoint is written, none deleted).
    fn step_engine(&mut self, target: u64) -> Result<()> {
        let steps = target.saturating_sub(self.sim.step_count());
        let start = self.sim.step_count();
        let result = self.sim.run_with(steps, &mut self.hook);
        self.session.count_steps(self.sim.step_count() - start);
        let e = match result {
            Ok(()) => return Ok(()),
            Err(e) => e,
        };
        let Some(store) = self.store.as_ref() else {
            // another rank of a split run: every rank fails a blow-up at this step and
            // rank 0 writes the report; this one reports the blow-up without writing
            let stage = self.stage_name();
            return Err(
                match BlowUp::from_error(
                    &e,
                    self.config,
                    (self.sim.time(), self.sim.grains()),
                    &self.scales,
                    (stage, self.config.engine.settings.time_step),
                    "(rank 0's)",
                ) {
                    Some(b) => b.into(),
                    None => anyhow::Error::new(e).context("the engine failed"),
                },
            );
        };
        let last_good = match store.list() {
            Ok(list) if !list.is_empty() => format!(
                "{} (step {}), kept; `dem resume {}` would continue from it with the same study (and blow up again)",
                list[0].1.display(),
                list[0].0,
                self.rd.root.display()
            ),
            _ => format!(
                "{} (the state the shear started from; no checkpoint of this stage was written yet)",
                self.rd.path("prepared.dem").display()
            ),
        };
        let stage = self.stage_name();
        let Some(blow_up) = BlowUp::from_error(
            &e,
            self.config,
            (self.sim.time(), self.sim.grains()),
            &self.scales,
            (stage, self.config.engine.settings.time_step),
            &last_good,
        ) else {
            return Err(anyhow::Error::new(e).context("the engine failed"));
        };
        self.info.status = "blew-up".into();
        // (the stage is set at checkpoints, and a run can blow up before its first)
        self.info.stage = stage.to_string();
        self.info.step = self.sim.step_count();
        self.save_info()?;
        Err(blow_up.write_into(&self.rd.root).into())
    }

    /// At sync steps: re-orders, then stops or checkpoints when due.
    fn at_sync(&mut self) -> Result<bool> {
        let k = self.sim.step_count();
        if k % sync_every(self.config) != 0 {
            return Ok(false);
        }
        sync_lists(&mut self.sim, self.config)?;
        let out = &self.config.output;
        let by_steps = out.checkpoint_interval_steps > 0
            && k >= self.last_checkpoint_step + out.checkpoint_interval_steps;
        let by_time = out.checkpoint_interval_minutes > 0.0
            && self.last_checkpoint.elapsed().as_secs_f64()
                >= 60.0 * out.checkpoint_interval_minutes;
        // (every rank of a split run decides alike: a stop or a clock on any rank)
        let stop = self.session.stop_due();
        let stop = if self.sim.is_split() {
            self.sim.on_any_rank(stop)
        } else {
            stop
        };
        if stop {
            return Ok(true);
        }
        let due = by_steps || by_time;
        let due = if self.sim.is_split() {
            self.sim.on_any_rank(due)
        } else {
            due
        };
        if due {
            self.checkpoint()?;
        }
        Ok(false)
    }

    /// Writes a checkpoint of the current state (called at sync steps and stage ends,
    /// right after the re-ordering there).
    fn checkpoint(&mut self) -> Result<PathBuf> {
        let stage = self.stage_name();
        let strain = self.strain();
        let captured: Option<EngineCheckpoint<P, W>> = if self.sim.is_split() {
            // the whole system gathered at rank 0: any number of ranks resumes it
            EngineCheckpoint::<P, W>::capture_gathered(
                &mut self.sim,
                strain,
                self.text.to_string(),
                stage,
            )
        } else {
            Some(EngineCheckpoint::<P, W>::capture(
                &self.sim,
                strain,
                Vec::new(),
                self.text.to_string(),
                stage,
            ))
        };
        let (Some(mut ckpt), Some(store)) = (captured, self.store.as_ref()) else {
            self.last_checkpoint = Instant::now();
            self.last_checkpoint_step = self.sim.step_count();
            return Ok(PathBuf::new());
        };
        ckpt.state.wall_gap = self.scales.wall_gap;
        // the series' lengths first: a checkpoint never exists without them
        crate::rundir::record_series(self.rd, self.sim.step_count())?;
        let path = store.save(&ckpt).context("cannot write a checkpoint")?;
        // the rotation has deleted the oldest checkpoints: their manifests go with them
        crate::rundir::prune_manifests(self.rd, None)?;
        self.last_checkpoint = Instant::now();
        self.last_checkpoint_step = self.sim.step_count();
        self.info.stage = stage.to_string();
        self.info.step = self.sim.step_count();
        self.save_info()?;
        Ok(path)
    }

    fn stop(&mut self) -> Result<Outcome> {
        let path = self.checkpoint()?;
        if !self.io {
            return Ok(Outcome::Stopped);
        }
        self.info.status = "stopped".into();
        self.save_info()?;
        println!(
            "stopped at step {} (stage {}, gamma = {:.4}); checkpoint {}\ncontinue with: dem resume {}",
            self.sim.step_count(),
            self.stage_name(),
            self.strain(),
            path.display(),
            self.rd.root.display()
        );
        Ok(Outcome::Stopped)
    }
}
