//! `cargo xtask bench-neighbors`: one table comparing neighbor schemes on the paper's
//! powder and on a monodisperse powder of type-4 grains, at φ = 0.6.

use anyhow::{Context, Result, bail};
use dem_analysis::median;
use dem_core::{Domain, NeighborFinder, PairList, Powder, SpatialOrder, Vec3};
use dem_neighbor::packing::{Packing, relaxed_random_packing};
use dem_neighbor::{
    BruteForce, CellList, CrossLevelSearch, HierarchicalGrid, MortonOrder, TwoPhaseFinder,
};
use std::time::Instant;

/// The Verlet skin of the paper's runs (LAMMPS `neighbor 0.4`).
const SKIN: f64 = 0.4;
/// Volume fraction of the paper's systems.
const PHI: f64 = 0.6;

struct Options {
    cell_factor: f64,
    cache: bool,
    quick: bool,
    reps: usize,
    large: bool,
}

fn parse(args: &[String]) -> Result<Options> {
    let mut o = Options {
        cell_factor: 1.0,
        cache: true,
        quick: false,
        reps: 7,
        large: true,
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--quick" => {
                o.quick = true;
                o.reps = 3;
                o.large = false;
            }
            "--large" => o.large = true,
            "--no-cache" => o.cache = false,
            "--cell-factor" => {
                let v = it.next().context("--cell-factor needs a number")?;
                o.cell_factor = v
                    .parse::<f64>()
                    .ok()
                    .filter(|&f| f.is_finite() && f > 0.0)
                    .with_context(|| format!("--cell-factor {v}: a number > 0 is needed"))?;
            }
            "--reps" => {
                let v = it.next().context("--reps needs a number")?;
                o.reps = v
                    .parse::<usize>()
                    .ok()
                    .filter(|&r| r > 0)
                    .with_context(|| format!("--reps {v}: a positive integer is needed"))?;
            }
            other => bail!(
                "bench-neighbors: unknown option {other:?}; allowed: --quick, --reps N, --large, --cell-factor F, --no-cache"
            ),
        }
    }
    Ok(o)
}

/// A packed system to bench on.
pub(crate) struct System {
    pub(crate) name: String,
    pub(crate) packing: Packing,
    pub(crate) domain: Domain,
}

/// Where packings are cached between runs (they take most of a first run's time).
fn cache_path(name: &str, counts: &[u64], l: f64, seed: u64) -> std::path::PathBuf {
    let key: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let total: u64 = counts.iter().sum();
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../target/xtask-cache")
        .join(format!("packing-v1-{key}-{total}-{l}-{seed}.bin"))
}

fn save_packing(path: &std::path::Path, p: &Packing) -> Result<()> {
    let mut bytes = Vec::new();
    bytes.extend_from_slice(&(p.radii.len() as u64).to_le_bytes());
    for (x, r) in p.positions.iter().zip(&p.radii) {
        for v in [x.x, x.y, x.z, *r] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    for t in &p.grain_types {
        bytes.extend_from_slice(&t.to_le_bytes());
    }
    bytes.extend_from_slice(&p.max_overlap_ratio.to_le_bytes());
    bytes.extend_from_slice(&(p.sweeps as u64).to_le_bytes());
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(path, bytes)?;
    Ok(())
}

fn load_packing(path: &std::path::Path) -> Option<Packing> {
    let bytes = std::fs::read(path).ok()?;
    let mut at = 0usize;
    let mut take = |k: usize| -> Option<&[u8]> {
        let s = bytes.get(at..at + k)?;
        at += k;
        Some(s)
    };
    let word = |s: &[u8]| -> Option<[u8; 8]> { s.try_into().ok() };
    let n = u64::from_le_bytes(word(take(8)?)?) as usize;
    let mut packing = Packing {
        positions: Vec::with_capacity(n),
        radii: Vec::with_capacity(n),
        grain_types: Vec::with_capacity(n),
        max_overlap_ratio: 0.0,
        sweeps: 0,
    };
    for _ in 0..n {
        let mut v = [0.0; 4];
        for c in &mut v {
            *c = f64::from_le_bytes(word(take(8)?)?);
        }
        packing.positions.push(Vec3::new(v[0], v[1], v[2]));
        packing.radii.push(v[3]);
    }
    for _ in 0..n {
        packing
            .grain_types
            .push(u32::from_le_bytes(take(4)?.try_into().ok()?));
    }
    packing.max_overlap_ratio = f64::from_le_bytes(word(take(8)?)?);
    packing.sweeps = u64::from_le_bytes(word(take(8)?)?) as usize;
    Some(packing)
}

pub(crate) fn system(
    name: &str,
    powder: &Powder,
    counts: &[u64],
    l: f64,
    seed: u64,
    use_cache: bool,
) -> Result<System> {
    let domain = Domain::shear_cell(l, l, l, Vec3::zeros());
    let t = Instant::now();
    let path = cache_path(name, counts, l, seed);
    let cached = if use_cache { load_packing(&path) } else { None };
    let from_cache = cached.is_some();
    let mut packing = match cached {
        Some(p) => p,
        None => {
            let p = relaxed_random_packing(powder, counts, &domain, seed)
                .with_context(|| format!("packing {name}"))?;
            if use_cache {
                if let Err(e) = save_packing(&path, &p) {
                    eprintln!("could not cache the packing at {}: {e}", path.display());
                }
            }
            p
        }
    };
    // the engine re-orders grains along a space-filling curve; bench in that order
    let order = MortonOrder.order(&packing.positions, &domain);
    packing.positions = order.iter().map(|&k| packing.positions[k]).collect();
    packing.radii = order.iter().map(|&k| packing.radii[k]).collect();
    packing.grain_types = order.iter().map(|&k| packing.grain_types[k]).collect();
    eprintln!(
        "packed {name}: N = {}, L = {l:.3}, {} sweeps, max overlap {:.4} R_min, {:.1} s{}",
        packing.radii.len(),
        packing.sweeps,
        packing.max_overlap_ratio,
        t.elapsed().as_secs_f64(),
        if from_cache { " (cached)" } else { "" }
    );
    Ok(System {
        name: name.to_string(),
        packing,
        domain,
    })
}

/// One row of the table.
struct Row {
    scheme: String,
    system: String,
    build: Option<f64>,
    query: Option<f64>,
    rebuild: f64,
    rebuild_min: f64,
    pairs: f64,
    contacts: f64,
    bytes: f64,
}

fn contacts(s: &System, pairs: &PairList) -> usize {
    let (x, r) = (&s.packing.positions, &s.packing.radii);
    pairs
        .pairs
        .iter()
        .filter(|&&[i, j]| {
            let (i, j) = (i as usize, j as usize);
            let d = s.domain.minimum_image(x[i] - x[j]);
            d.norm() < r[i] + r[j]
        })
        .count()
}

fn bench_two_phase<F: TwoPhaseFinder>(
    scheme: &str,
    mut make: impl FnMut() -> F,
    s: &System,
    reps: usize,
) -> Result<Row> {
    let (x, r, d) = (&s.packing.positions, &s.packing.radii, &s.domain);
    let n = r.len() as f64;
    let mut finder = make();
    let mut pairs = PairList::new();
    finder.rebuild(x, r, d, SKIN, &mut pairs)?; // warm up buffers (and plan levels)
    let (mut build, mut query, mut rebuild) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..reps {
        let t = Instant::now();
        finder.bin(x, r, d, SKIN)?;
        let t_bin = t.elapsed().as_secs_f64();
        let t = Instant::now();
        finder.query(&mut pairs)?;
        let t_query = t.elapsed().as_secs_f64();
        let t = Instant::now();
        finder.rebuild(x, r, d, SKIN, &mut pairs)?;
        let t_rebuild = t.elapsed().as_secs_f64();
        build.push(t_bin * 1e9 / n);
        query.push(t_query * 1e9 / n);
        rebuild.push(t_rebuild * 1e9 / n);
    }
    Ok(Row {
        scheme: scheme.to_string(),
        system: s.name.clone(),
        build: Some(median(&build)),
        query: Some(median(&query)),
        rebuild_min: rebuild.iter().copied().fold(f64::INFINITY, f64::min),
        rebuild: median(&rebuild),
        pairs: pairs.len() as f64 / n,
        contacts: contacts(s, &pairs) as f64 / n,
        bytes: finder.heap_bytes() as f64 / n,
    })
}

fn bench_brute(s: &System, reps: usize) -> Result<Row> {
    let (x, r, d) = (&s.packing.positions, &s.packing.radii, &s.domain);
    let n = r.len() as f64;
    let mut finder = BruteForce::new();
    let mut pairs = PairList::new();
    let mut rebuild = Vec::new();
    for _ in 0..reps {
        let t = Instant::now();
        finder.rebuild(x, r, d, SKIN, &mut pairs)?;
        rebuild.push(t.elapsed().as_secs_f64() * 1e9 / n);
    }
    Ok(Row {
        scheme: "brute force".into(),
        system: s.name.clone(),
        build: None,
        query: None,
        rebuild_min: rebuild.iter().copied().fold(f64::INFINITY, f64::min),
        rebuild: median(&rebuild),
        pairs: pairs.len() as f64 / n,
        contacts: contacts(s, &pairs) as f64 / n,
        bytes: finder.heap_bytes() as f64 / n,
    })
}

/// Runs the task.
pub fn run(args: &[String]) -> Result<()> {
    let o = parse(args)?;
    let paper = Powder::paper();
    let type4 = paper.by_id(4).context("type 4 in Table I")?;
    let mono = Powder {
        types: vec![dem_core::GrainType {
            weight_fraction: 1.0,
            ..*type4
        }],
    };
    let mut sizes = vec![(13147u64, 54.241)];
    if o.large {
        sizes.push((131420, 114.94));
    }
    let mut systems = Vec::new();
    for &(n, l) in &sizes {
        let counts = paper.counts(l, PHI);
        let total: u64 = counts.iter().sum();
        systems.push(system(
            &format!("paper N={total}"),
            &paper,
            &counts,
            l,
            1,
            o.cache,
        )?);
        // monodisperse type 4 at the same N and φ: L³ = N v₄ / φ
        let l_mono = (n as f64 * type4.volume() / PHI).cbrt();
        systems.push(system(
            &format!("mono d=2.212 N={n}"),
            &mono,
            &[n],
            l_mono,
            2,
            o.cache,
        )?);
    }
    let threads = rayon::current_num_threads();
    let mut rows = Vec::new();
    for s in &systems {
        let n = s.packing.radii.len();
        let reps = if n > 50_000 {
            o.reps.div_ceil(2).max(3)
        } else {
            o.reps
        };
        rows.push(bench_two_phase(
            "uniform cell list",
            CellList::new,
            s,
            reps.min(if n > 50_000 { 3 } else { reps }),
        )?);
        let factor = o.cell_factor;
        let hier = move || {
            HierarchicalGrid::new()
                .with_cell_factor(factor)
                .unwrap_or_default()
        };
        rows.push(bench_two_phase("hierarchical grid", hier, s, reps)?);
        rows.push(bench_two_phase(
            "hier. (small searches large)",
            || HierarchicalGrid::new().with_cross_level_search(CrossLevelSearch::FromSmaller),
            s,
            reps,
        )?);
        if n <= 20_000 && !o.quick {
            rows.push(bench_brute(s, 3)?);
        }
        let mut h = hier();
        let mut pairs = PairList::new();
        h.rebuild(
            &s.packing.positions,
            &s.packing.radii,
            &s.domain,
            SKIN,
            &mut pairs,
        )?;
        for (k, l) in h.levels().iter().enumerate() {
            eprintln!(
                "  {}: level {k}: {} grains, R_max {:.3}, cell {:.3}, cells {:?}",
                s.name, l.grains, l.max_radius, l.cell_size, l.cells
            );
        }
    }
    println!(
        "neighbor schemes, φ = {PHI}, skin = {SKIN}, {threads} threads, Morton-ordered relaxed packings; medians of {} reps (ns per grain)",
        o.reps
    );
    println!(
        "{:<30} {:<20} {:>8} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "scheme",
        "system",
        "build",
        "query",
        "rebuild",
        "(min)",
        "pairs/gr",
        "contacts",
        "bytes/gr"
    );
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
    for r in &rows {
        println!(
            "{:<30} {:<20} {:>8} {:>8} {:>9.1} {:>9.1} {:>9.3} {:>9.3} {:>9.1}",
            r.scheme,
            r.system,
            fmt(r.build),
            fmt(r.query),
            r.rebuild,
            r.rebuild_min,
            r.pairs,
            r.contacts,
            r.bytes
        );
    }
    // the targets, on the median rebuild (build + query) cost per grain
    let find = |scheme: &str, system: &str| {
        rows.iter()
            .find(|r| r.scheme == scheme && r.system.starts_with(system))
            .map(|r| r.rebuild)
    };
    for &(n, _) in &sizes {
        let paper_name = systems
            .iter()
            .find(|s| {
                s.name.starts_with("paper") && s.packing.radii.len().abs_diff(n as usize) < 100
            })
            .map(|s| s.name.clone())
            .unwrap_or_default();
        let mono_name = format!("mono d=2.212 N={n}");
        if let (Some(h), Some(u_mono), Some(u_paper)) = (
            find("hierarchical grid", &paper_name),
            find("uniform cell list", &mono_name),
            find("uniform cell list", &paper_name),
        ) {
            println!(
                "target N≈{n}: hierarchical(paper) / uniform(mono) = {:.2} (want <= 1.5); uniform(paper) / hierarchical(paper) = {:.1} (want >= 10)",
                h / u_mono,
                u_paper / h
            );
        }
    }
    Ok(())
}
