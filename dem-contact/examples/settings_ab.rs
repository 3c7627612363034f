//! Two engine settings compared on the same state, finely interleaved: both engines
//! start from the cached benchmark state of `shear_bench` (the paper's 13147 grains
//! sheared to strain 1) and take turns of `chunk` steps, each turn timed, so that a
//! shared machine's drift in speed falls on both alike. Prints each one's median
//! time per step over the turns and their ratio, and checks that both reach the same
//! state bit for bit (the settings compared must not change the results).
//!
//! `cargo run --release -p dem-contact --example settings_ab -- KEY=VALUE KEY=VALUE
//! [turns] [chunk] [threads]` with KEY one of `inner_skin`, `skin`,
//! `force_block_grains` (A gets the first value, B the second), e.g.
//! `settings_ab inner_skin=0 inner_skin=0.1 40 100 2`.

mod bench_state;

use bench_state::Ckpt;
use dem_core::EngineSettings;
use dem_io::checkpoint::read_file;
use std::time::Instant;

/// The settings with `key=value` applied.
fn with(settings: EngineSettings, spec: &str) -> Result<EngineSettings, String> {
    let (key, value) = spec
        .split_once('=')
        .ok_or_else(|| format!("{spec:?}: expected KEY=VALUE"))?;
    let number: f64 = value
        .parse()
        .map_err(|e| format!("{spec:?}: {value:?} is not a number ({e})"))?;
    let mut s = settings;
    match key {
        "inner_skin" => s.inner_skin = number,
        "skin" => s.skin = number,
        "force_block_grains" => s.force_block_grains = number as usize,
        other => return Err(format!("unknown key {other:?}")),
    }
    s.validate().map_err(|e| e.to_string())?;
    Ok(s)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        return Err("usage: settings_ab KEY=A KEY=B [turns] [chunk] [threads]".into());
    }
    let number = |k: usize, default: usize| -> Result<usize, Box<dyn std::error::Error>> {
        Ok(args
            .get(k)
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(default))
    };
    let (turns, chunk, threads) = (number(2, 40)?, number(3, 100)?, number(4, 2)?);
    let path = bench_state::path();
    let ckpt: Ckpt = read_file(&path)
        .map_err(|e| format!("{}: {e} (run the shear_bench example once)", path.display()))?;
    let base = ckpt.state.settings;
    let (a, b) = (with(base, &args[0])?, with(base, &args[1])?);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| -> Result<(), String> {
        let mut sims = [
            bench_state::engine(&ckpt, a).map_err(|e| e.to_string())?,
            bench_state::engine(&ckpt, b).map_err(|e| e.to_string())?,
        ];
        let mut times = [Vec::new(), Vec::new()];
        for sim in sims.iter_mut() {
            sim.run(chunk as u64).map_err(|e| e.to_string())?;
        }
        for turn in 0..turns {
            // alternate which goes first, so that neither always follows the other
            for k in [turn % 2, 1 - turn % 2] {
                let t = Instant::now();
                sims[k].run(chunk as u64).map_err(|e| e.to_string())?;
                times[k].push(t.elapsed().as_secs_f64() / chunk as f64);
            }
        }
        let medians = [median(&mut times[0]), median(&mut times[1])];
        for (k, name) in ["A", "B"].iter().enumerate() {
            println!(
                "{name} {}: {:.1} us/step ({:.1} steps/s), {} rebuilds, {} inner lists",
                args[k],
                1e6 * medians[k],
                1.0 / medians[k],
                sims[k].counters().rebuilds,
                sims[k].counters().inner_lists
            );
        }
        println!(
            "B/A speed: {:.4} (medians over {turns} turns of {chunk} steps, {threads} threads)",
            medians[0] / medians[1]
        );
        let same = sims[0].grains() == sims[1].grains();
        println!("states bitwise equal: {same}");
        Ok(())
    })?;
    Ok(())
}
