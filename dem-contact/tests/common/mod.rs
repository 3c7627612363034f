//! Helpers shared by the engine-level integration tests.
#![allow(dead_code)]

use dem_core::{Domain, NeighborError, NeighborFinder, PairList, Vec3};

/// Every pair within `R_i + R_j + skin` (minimum image), by testing all pairs: the
/// simplest correct finder, so these tests do not depend on dem-neighbor's schemes.
#[derive(Debug, Default)]
pub struct AllPairs;

impl NeighborFinder for AllPairs {
    fn rebuild(
        &mut self,
        positions: &[Vec3],
        radii: &[f64],
        domain: &Domain,
        skin: f64,
        pairs: &mut PairList,
    ) -> Result<(), NeighborError> {
        pairs.clear();
        let n = positions.len();
        for i in 0..n {
            for j in i + 1..n {
                let d = domain.minimum_image(positions[i] - positions[j]);
                let cut = radii[i] + radii[j] + skin;
                if d.norm_squared() < cut * cut {
                    pairs.pairs.push([i as u32, j as u32]);
                }
            }
        }
        Ok(())
    }

    fn name(&self) -> &'static str {
        "all-pairs"
    }
}

/// One frame of a LAMMPS dump with columns
/// `id type radius mass x y z vx vy vz omegax omegay omegaz fx fy fz tqx tqy tqz`.
#[derive(Debug, Clone)]
pub struct Frame {
    pub step: u64,
    /// Rows sorted by id; 19 numbers each.
    pub rows: Vec<[f64; 19]>,
}

pub fn read_dump(path: &std::path::Path) -> Vec<Frame> {
    let text = std::fs::read_to_string(path).expect("reference dump is readable");
    let mut lines = text.lines();
    let mut frames = Vec::new();
    while let Some(line) = lines.next() {
        if line.starts_with("ITEM: TIMESTEP") {
            let step: u64 = lines.next().unwrap().trim().parse().unwrap();
            assert!(lines.next().unwrap().starts_with("ITEM: NUMBER OF ATOMS"));
            let n: usize = lines.next().unwrap().trim().parse().unwrap();
            for _ in 0..4 {
                lines.next();
            }
            let header = lines.next().unwrap();
            assert!(header.starts_with("ITEM: ATOMS id type radius mass x y z vx vy vz"));
            let mut rows = Vec::with_capacity(n);
            for _ in 0..n {
                let values: Vec<f64> = lines
                    .next()
                    .unwrap()
                    .split_whitespace()
                    .map(|v| v.parse().unwrap())
                    .collect();
                let mut row = [0.0; 19];
                row.copy_from_slice(&values[..19]);
                rows.push(row);
            }
            rows.sort_by(|a, b| a[0].partial_cmp(&b[0]).unwrap());
            frames.push(Frame { step, rows });
        }
    }
    frames
}

pub fn data_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}
