//! The runner: a study text into a run folder (a single run or a sweep), from
//! preparation to analysis, continuing a folder that already holds the same study.
//!
//! Exact resume: the shear starts from `prepared.dem` (also right after preparing in
//! the same call); checkpoints and stops happen only at sync steps
//! ([`crate::sync_every`]), so a run stopped and resumed in a new process is bitwise
//! the run that never stopped. A process killed at any moment leaves a folder that
//! resumes: series rows after the checkpoint (or cut by the kill) are dropped, and
//! `prepared.dem` is written last. The time step of a resumed stage is the
//! checkpoint's ([`RunOptions::time_step_override`] to change it).

use crate::control::{RunOptions, Session};
use crate::engine::{EngineCheckpoint, Study};
use crate::prepare::{self, checkpoint_dir, has_checkpoints};
use crate::ranks::{Handshake, RankLink};
use crate::rundir::{
    RunDir, RunInfo, SERIES, SeriesAtCheckpoint, preflight_output_dir, prune_manifests, prune_pvd,
    restore_series, series_at_checkpoint, truncate_series,
};
use crate::stage::Stage;
use crate::{summary, sweep};
use anyhow::{Context, Result, bail};
use dem_core::{Integrator, NeighborFinder, PairLaw, StepHook, WallLaw};
use dem_io::CheckpointStore;
use dem_io::checkpoint::CheckpointError;
use dem_io::config::Config;
use std::path::Path;

/// A checkpoint to resume from, with the engine built from it.
type Resumed<P, W, N, I> = (crate::engine::Engine<P, W, N, I>, EngineCheckpoint<P, W>);

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every stage done and analysed.
    Finished,
    /// Stopped at a checkpoint (interrupt or `stop_after`); running again continues.
    Stopped,
}

/// Parses a study text. The stability bound of `engine.time_step` is enforced unless
/// `allow_unstable` (`--allow-unstable`), which prints it as a warning instead.
pub fn parse(text: &str, origin: &str, allow_unstable: bool) -> crate::Result<Config> {
    Ok(parse_inner(text, origin, allow_unstable, true)?)
}

/// [`parse`], printing its warnings only when `warn` (a rank other than 0 of a split
/// run reads the same study as rank 0, which prints them once).
pub fn parse_warning_if(
    text: &str,
    origin: &str,
    allow_unstable: bool,
    warn: bool,
) -> crate::Result<Config> {
    Ok(parse_inner(text, origin, allow_unstable, warn)?)
}

/// [`parse`] without printing the warning again (the study was parsed before).
fn parse_quiet(text: &str, origin: &str, allow_unstable: bool) -> Result<Config> {
    parse_inner(text, origin, allow_unstable, false)
}

fn parse_inner(text: &str, origin: &str, allow_unstable: bool, warn: bool) -> Result<Config> {
    let policy = if allow_unstable {
        dem_io::StabilityPolicy::Warn
    } else {
        dem_io::StabilityPolicy::Enforce
    };
    let parsed = Config::parse_with(text, origin, policy).map_err(|e| {
        let unstable = e
            .all()
            .iter()
            .any(|e| matches!(e, dem_io::config::ConfigError::Unstable(_)));
        let hint = if unstable {
            " (to run it anyway, as a test of the blow-up guard, pass --allow-unstable)"
        } else {
            ""
        };
        anyhow::anyhow!("{e}{hint}")
    });
    let parsed = parsed.with_context(|| format!("invalid study {origin}"))?;
    if warn {
        for w in &parsed.warnings {
            eprintln!("warning: {w}; running anyway (--allow-unstable)");
        }
    }
    Ok(parsed.config)
}

impl<P, W, N, I, H> Study<P, W, N, I, H>
where
    P: PairLaw + Clone,
    W: WallLaw + Clone,
    N: NeighborFinder,
    I: Integrator + Clone,
    H: StepHook + Clone + Send + Sync,
{
    /// Runs a study (a single run or a sweep) into `dir`; `base` is the folder relative
    /// paths of the study (`preparation.from`) are taken from. A folder that already
    /// holds this study is continued (from its newest good checkpoint, bitwise); one
    /// holding another study is an error.
    pub fn run(
        &self,
        text: &str,
        base: &Path,
        dir: &Path,
        options: &RunOptions<'_>,
    ) -> crate::Result<Outcome> {
        Ok(self.run_study(text, base, dir, &Session::new(options))?)
    }

    /// The side of a rank other than 0 in a split study ([`RunOptions::ranks`]): it
    /// waits for rank 0's engine state, then steps the stages' engine split with
    /// it, writing nothing (rank 0 writes). Returns when rank 0 has no stage to run.
    /// A sweep is followed run by run, as rank 0 announces them.
    pub fn follow(&self, text: &str, options: &RunOptions<'_>) -> crate::Result<Outcome> {
        let config = parse_quiet(text, "study.toml", options.allow_unstable)?;
        let Some(link) = options.ranks else {
            return Err(anyhow::anyhow!("follow: no MPI ranks to follow").into());
        };
        if config.sweep.strain_rates_tcol.is_empty() && config.sweep.box_lengths.is_empty() {
            return Ok(self.follow_inner(Some(text), options)?);
        }
        let mut outcome = Outcome::Finished;
        while link.next_run() {
            // (each run's own study, which rank 0 hands over with its state)
            outcome = self.follow_inner(None, options)?;
        }
        Ok(outcome)
    }

    /// Follows one run: of the study `text`, or (`None`) of the study the state
    /// handed over was written with (a sweep's run).
    fn follow_inner(&self, text: Option<&str>, options: &RunOptions<'_>) -> Result<Outcome> {
        let Some(link) = options.ranks else {
            bail!("follow: no MPI ranks to follow");
        };
        let mut transport = link.take()?;
        let mut bytes = Vec::new();
        transport.broadcast_bytes(&mut bytes);
        if bytes.is_empty() {
            return Ok(Outcome::Finished);
        }
        let handshake: Handshake<P, W> = postcard::from_bytes(&bytes)
            .map_err(|e| anyhow::anyhow!("the hand-over from rank 0 does not decode: {e}"))?;
        let ckpt = handshake.checkpoint()?;
        let text = text.unwrap_or(&ckpt.state.config_toml).to_string();
        let text = text.as_str();
        let config = parse_quiet(text, "study.toml", options.allow_unstable)?;
        let mut sim = self.engine_from_checkpoint(&config, &ckpt, None)?;
        sim.set_summation(config.engine.summation_for(true));
        let grid = link.grid(sim.domain())?;
        sim.split_over(transport, grid)
            .context("cannot split the run over the MPI ranks")?;
        let session = Session::new(options);
        // (never written: this rank writes nothing)
        let rd = RunDir {
            root: std::path::PathBuf::new(),
        };
        let mut stages = Stage::new(
            (&config, text),
            &rd,
            sim,
            None,
            &session,
            (handshake.relax_only, self.hook().clone()),
            handshake.wall_gap,
        )?;
        stages.strain_at_stop = handshake.strain_at_stop;
        stages.run()
    }

    pub(crate) fn run_study(
        &self,
        text: &str,
        base: &Path,
        dir: &Path,
        session: &Session<'_>,
    ) -> Result<Outcome> {
        let config = parse_quiet(text, "study.toml", session.options.allow_unstable)?;
        crate::resources::check_memory(&config, session.options.max_memory)?;
        preflight_output_dir(dir)?;
        let study = dir.join("study.toml");
        if study.exists() {
            let existing = std::fs::read_to_string(&study)
                .with_context(|| format!("cannot read {}", study.display()))?;
            if existing != text {
                bail!(
                    "{} holds another study (its study.toml differs); give another --out folder, or `dem resume {}` to continue that one",
                    dir.display(),
                    dir.display()
                );
            }
            println!("continuing the run in {}", dir.display());
        } else {
            std::fs::write(&study, text)
                .with_context(|| format!("cannot write {}", study.display()))?;
        }
        if config.sweep.strain_rates_tcol.is_empty() && config.sweep.box_lengths.is_empty() {
            let outcome = self.run_single(&config, text, base, dir, session);
            if let Some(link) = session.options.ranks {
                // the other ranks wait for the stages: none to follow
                release(link);
            }
            outcome
        } else {
            let outcome = sweep::run_sweep(self, &config, base, dir, session);
            if let Some(link) = session.options.ranks {
                // finished or stopped: the other ranks wait for no further run
                link.announce(false);
            }
            outcome
        }
    }

    /// The newest good checkpoint of the shear and relaxation, if any, saying which
    /// were skipped.
    fn newest_checkpoint(
        store: &CheckpointStore,
    ) -> Result<Option<(std::path::PathBuf, EngineCheckpoint<P, W>)>> {
        match store.load_newest::<_, _>() {
            Ok(loaded) => {
                for (path, why) in &loaded.skipped {
                    println!(
                        "warning: skipped checkpoint {} ({why}); falling back to an older one",
                        path.display()
                    );
                }
                println!(
                    "resuming from {} (stage {}, step {}, strain {:.4})",
                    loaded.path.display(),
                    loaded.checkpoint.state.stage,
                    loaded.checkpoint.state.step,
                    loaded.checkpoint.state.strain
                );
                Ok(Some((loaded.path, loaded.checkpoint)))
            }
            Err(CheckpointError::NoneValid { skipped, .. }) => {
                for (path, why) in &skipped {
                    println!("warning: checkpoint {} unusable: {why}", path.display());
                }
                if !skipped.is_empty() {
                    println!(
                        "warning: no usable checkpoint; the shear starts over from the prepared state"
                    );
                }
                Ok(None)
            }
            Err(e) => Err(e.into()),
        }
    }

    /// The newest checkpoint to resume from, with its engine, once it is known to be
    /// this run's ([`check_identity`], [`check_grains`]: refused otherwise) and the
    /// series are cut back to it. A checkpoint the series no longer reach (a file
    /// deleted, cut or missing rows up to its step) is passed over, saying so, for the
    /// newest older one they reach; `None` when none is left: the shear then starts
    /// over from the prepared state. Either way the rows after the point resumed from
    /// are computed again, bitwise as the run that never stopped computed them.
    fn resumable_checkpoint(
        &self,
        config: &Config,
        text: &str,
        rd: &RunDir,
        store: &CheckpointStore,
        session: &Session<'_>,
    ) -> Result<Option<Resumed<P, W, N, I>>> {
        let over = session.options.time_step_override;
        let Some((mut path, mut ckpt)) = Self::newest_checkpoint(store)? else {
            return Ok(None);
        };
        loop {
            // the time step is checked before anything in the folder changes
            let sim = self.engine_from_checkpoint(config, &ckpt, Some((&path, over)))?;
            check_identity(&path, &ckpt.state, text, over)?;
            check_grains(&path, &ckpt.state.grains, &rd.root)?;
            let why = match series_at_checkpoint(rd, &path)? {
                SeriesAtCheckpoint::Whole(manifest) => {
                    // the folder changes only once the checkpoint is known to be its own
                    prune_manifests(rd, None)?;
                    restore_series(rd, &manifest)?;
                    return Ok(Some((sim, ckpt)));
                }
                SeriesAtCheckpoint::Unrecorded => {
                    prune_manifests(rd, None)?;
                    for name in SERIES {
                        truncate_series(&rd.path(name), Some(ckpt.state.step))?;
                    }
                    return Ok(Some((sim, ckpt)));
                }
                SeriesAtCheckpoint::Broken(why) => why,
            };
            let step = ckpt.state.step;
            let older = store
                .list()?
                .into_iter()
                .filter(|(s, _)| *s < step)
                .find_map(|(_, p)| {
                    dem_io::checkpoint::read_file::<_, _>(&p)
                        .ok()
                        .map(|c: EngineCheckpoint<P, W>| (p, c))
                });
            let then = match &older {
                Some((p, c)) => format!(
                    "resuming from the older checkpoint {} (step {}) instead",
                    p.display(),
                    c.state.step
                ),
                None => "no older checkpoint is left: the run starts over from its prepared state"
                    .to_string(),
            };
            println!(
                "warning: the series do not reach the checkpoint {} (step {step}): {}; {then}, and the rows after it are computed again (repaired: the same rows as a run that never stopped)",
                path.display(),
                why.join("; ")
            );
            match older {
                Some((p, c)) => (path, ckpt) = (p, c),
                None => return Ok(None),
            }
        }
    }

    fn run_single(
        &self,
        config: &Config,
        text: &str,
        base: &Path,
        dir: &Path,
        session: &Session<'_>,
    ) -> Result<Outcome> {
        let rd = RunDir {
            root: dir.to_path_buf(),
        };
        if RunInfo::load(dir).is_some_and(|i| i.status == "finished") {
            println!(
                "{}: this run finished before; re-doing its analysis only",
                dir.display()
            );
            summary::finish(config, dir)?;
            return Ok(Outcome::Finished);
        }
        let store =
            CheckpointStore::new(rd.checkpoints(), config.output.keep_checkpoints as usize)?;
        let (sim, strain_at_stop, wall_gap) = match self
            .resumable_checkpoint(config, text, &rd, &store, session)?
        {
            Some((sim, ckpt)) => {
                prune_pvd(&rd.dumps().join("grains.pvd"), ckpt.state.time)?;
                let gap = ckpt.state.wall_gap;
                (sim, ckpt.state.strain, (gap > 0.0).then_some(gap))
            }
            None => {
                for name in SERIES {
                    truncate_series(&rd.path(name), None)?;
                }
                let _ = std::fs::remove_file(rd.dumps().join("grains.pvd"));
                let prepared = rd.path("prepared.dem");
                if !prepared.exists() {
                    if session.options.resuming && !has_checkpoints(dir) {
                        println!(
                            "note: {} holds no checkpoint and no prepared state: the preparation starts from the beginning",
                            dir.display()
                        );
                    }
                    if config.preparation.from.is_empty() {
                        if self.prepare_into(config, text, dir, session)?.is_none() {
                            let mut info = RunInfo::load(dir).unwrap_or_default();
                            info.status = "stopped".into();
                            info.stage = "preparation".into();
                            info.save(dir)?;
                            println!("continue with: dem resume {}", dir.display());
                            return Ok(Outcome::Stopped);
                        }
                    } else {
                        let from = base.join(&config.preparation.from);
                        println!("preparation: starting from {}", from.display());
                        let ckpt = crate::engine::load_state_inner::<P, W>(&from)?;
                        let sim = self
                            .engine_for_inner(config, &ckpt)
                            .with_context(|| format!("cannot start from {}", from.display()))?;
                        prepare::save(dir, text, &sim, None)?;
                    }
                }
                let ckpt: EngineCheckpoint<P, W> = dem_io::checkpoint::read_file(&prepared)
                    .with_context(|| format!("cannot read {}", prepared.display()))?;
                let mut sim = self.engine_from_checkpoint(config, &ckpt, None)?;
                sim.set_clock(0, 0.0);
                (sim, 0.0, None)
            }
        };
        let relax_only =
            session.options.relax_only || RunInfo::load(dir).is_some_and(|i| i.relax_only);
        let sim = match session.options.ranks {
            Some(link) => hand_over(
                link,
                sim,
                config,
                text,
                (strain_at_stop, wall_gap, relax_only),
            )?,
            None => sim,
        };
        let mut stages = Stage::new(
            (config, text),
            &rd,
            sim,
            Some(store),
            session,
            (relax_only, self.hook().clone()),
            wall_gap,
        )?;
        stages.strain_at_stop = strain_at_stop;
        let outcome = stages.run()?;
        if outcome == Outcome::Finished {
            summary::finish(config, dir)?;
        }
        Ok(outcome)
    }
}

/// Rank 0's side of a split run: checks that the study can split, hands the engine's
/// state and the stage's parameters to every rank, and splits the engine.
fn hand_over<P: PairLaw, W: WallLaw, N: NeighborFinder, I: Integrator>(
    link: &RankLink,
    mut sim: crate::engine::Engine<P, W, N, I>,
    config: &Config,
    text: &str,
    (strain_at_stop, wall_gap, relax_only): (f64, Option<f64>, bool),
) -> Result<crate::engine::Engine<P, W, N, I>> {
    let ckpt = EngineCheckpoint::<P, W>::capture(
        &sim,
        strain_at_stop,
        Vec::new(),
        text.to_string(),
        "stages",
    );
    let handshake = Handshake::<P, W>::new(&ckpt, strain_at_stop, wall_gap, relax_only)?;
    let mut bytes = postcard::to_stdvec(&handshake)
        .map_err(|e| anyhow::anyhow!("cannot encode the hand-over to the ranks: {e}"))?;
    let mut transport = link.take()?;
    transport.broadcast_bytes(&mut bytes);
    sim.set_summation(config.engine.summation_for(true));
    let grid = link.grid(sim.domain())?;
    sim.split_over(transport, grid)
        .context("cannot split the run over the MPI ranks")?;
    Ok(sim)
}

/// Rank 0 tells the other ranks that no stage follows (the run finished before, or
/// stopped in its preparation), when it has not handed them an engine.
fn release(link: &RankLink) {
    if let Ok(mut transport) = link.take() {
        transport.broadcast_bytes(&mut Vec::new());
    }
}

/// Refuses a checkpoint that is not this run's, before anything in the folder changes:
/// one whose file name and contents disagree on the step, or one written by another
/// study than the folder's (the keys that differ named; only `engine.time_step` may
/// differ, with the time-step override). A study text that differs in comments or
/// layout alone is the same study.
fn check_identity(
    path: &Path,
    state: &dem_io::SavedState,
    text: &str,
    time_step_override: bool,
) -> Result<()> {
    let named = path
        .file_stem()
        .and_then(|s| s.to_str())
        .and_then(|s| s.strip_prefix("ckpt-"))
        .and_then(|s| s.parse::<u64>().ok());
    if let Some(step) = named
        && step != state.step
    {
        anyhow::bail!(
            "the checkpoint {} is named for step {step} but holds step {}: it is not this run's (copied or renamed); remove it to resume from an older one",
            path.display(),
            state.step
        );
    }
    if state.config_toml.is_empty() || state.config_toml == text {
        return Ok(());
    }
    let changed = changed_keys(&state.config_toml, text);
    let allowed = time_step_override && changed.iter().all(|k| k == "engine.time_step");
    if !changed.is_empty() && !allowed {
        let shown: Vec<&str> = changed.iter().take(8).map(String::as_str).collect();
        anyhow::bail!(
            "the checkpoint {} was written by another study than this run's study.toml: {} differ{} ({}); resume with the study it was written by, or run the changed study into a new folder",
            path.display(),
            if changed.len() == 1 {
                "one key"
            } else {
                "keys"
            },
            if changed.len() == 1 { "s" } else { "" },
            shown.join(", ")
        );
    }
    Ok(())
}

/// Refuses a checkpoint whose grains are not the run's, before anything in the folder
/// changes: their count and set of ids must be those of the folder's prepared state
/// (`prepared.dem`, which every shear and relaxation starts from), or, without a
/// readable one, the count `run.json` recorded. The message names the difference.
fn check_grains(path: &Path, grains: &dem_core::Grains, dir: &Path) -> Result<()> {
    let prepared = dir.join("prepared.dem");
    let reference = dem_io::checkpoint::read_state(&prepared).ok();
    let refuse = |what: String| {
        anyhow::anyhow!(
            "the checkpoint {} is not this run's: {what}; remove it (or restore the folder's own) to resume from an older checkpoint",
            path.display()
        )
    };
    let Some(reference) = reference else {
        return match RunInfo::load(dir) {
            Some(info) if info.grains > 0 && info.grains != grains.len() => Err(refuse(format!(
                "it holds {} grains, the run ({}) recorded {}",
                grains.len(),
                dir.join("run.json").display(),
                info.grains
            ))),
            _ => Ok(()),
        };
    };
    let theirs = &reference.grains.id;
    if theirs.len() != grains.len() {
        return Err(refuse(format!(
            "it holds {} grains, the run's prepared state {} holds {}",
            grains.len(),
            prepared.display(),
            theirs.len()
        )));
    }
    let mut ours = grains.id.clone();
    let mut theirs = theirs.clone();
    ours.sort_unstable();
    theirs.sort_unstable();
    if ours != theirs {
        let only_ours: Vec<u64> = ours
            .iter()
            .filter(|id| theirs.binary_search(id).is_err())
            .take(5)
            .copied()
            .collect();
        let only_theirs: Vec<u64> = theirs
            .iter()
            .filter(|id| ours.binary_search(id).is_err())
            .take(5)
            .copied()
            .collect();
        return Err(refuse(format!(
            "it holds {} grains as the run's prepared state {} does, but other ids (in the checkpoint only: {only_ours:?}{}; in the prepared state only: {only_theirs:?}{})",
            grains.len(),
            prepared.display(),
            if only_ours.len() == 5 { " …" } else { "" },
            if only_theirs.len() == 5 { " …" } else { "" },
        )));
    }
    Ok(())
}

/// The keys (`section.key`, or `study text` when either does not parse) whose values
/// differ between two study texts, in file order of the first.
fn changed_keys(a: &str, b: &str) -> Vec<String> {
    fn flat(text: &str) -> Option<Vec<(String, toml::Value)>> {
        let table: toml::Table = text.parse().ok()?;
        let mut out = Vec::new();
        for (section, value) in table {
            match value {
                toml::Value::Table(keys) => {
                    out.extend(keys.into_iter().map(|(k, v)| (format!("{section}.{k}"), v)));
                }
                v => out.push((section, v)),
            }
        }
        Some(out)
    }
    let (Some(a), Some(b)) = (flat(a), flat(b)) else {
        return vec!["study text".into()];
    };
    let value_in = |list: &[(String, toml::Value)], key: &str| {
        list.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone())
    };
    let mut keys: Vec<String> = a.iter().map(|(k, _)| k.clone()).collect();
    keys.extend(
        b.iter()
            .map(|(k, _)| k.clone())
            .filter(|k| value_in(&a, k).is_none()),
    );
    keys.into_iter()
        .filter(|k| value_in(&a, k) != value_in(&b, k))
        .collect()
}

/// Where a preparation into `dir` keeps its checkpoints (removed once `prepared.dem`
/// is written): the folder a stopped preparation continues from.
pub fn preparation_checkpoints(dir: &Path) -> std::path::PathBuf {
    checkpoint_dir(dir)
}
