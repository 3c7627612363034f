//! Re-ordering grains along a space-filling curve, for cache locality.

use dem_core::{Domain, SpatialOrder, Vec3};

/// Bits per axis of the Morton key (3 × 21 = 63 bits).
const BITS: u32 = 21;

/// Orders grains along the Morton (Z-order) curve of their cell on a `2²¹`-per-axis
/// grid over the box (over the grains' extent along open axes). Ties are broken by the
/// old index, so the order is deterministic.
///
/// Grains close in the new index order are close in space, so a pair list grouped by
/// the lower index touches memory almost sequentially.
#[derive(Debug, Clone, Copy, Default)]
pub struct MortonOrder;

/// Spreads the low 21 bits of `v` so that bit `k` lands at bit `3k`.
#[inline]
fn spread(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x1f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x1f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// The Morton key of a point given per-axis `lo` and `1 / extent`.
#[inline]
pub fn morton_key(p: &Vec3, lo: &[f64; 3], inv_extent: &[f64; 3]) -> u64 {
    let scale = f64::from(1u32 << BITS);
    let mut key = 0;
    for k in 0..3 {
        let t = ((p[k] - lo[k]) * inv_extent[k] * scale).floor();
        let c = if t.is_nan() || t <= 0.0 {
            0
        } else if t >= scale - 1.0 {
            (1u64 << BITS) - 1
        } else {
            t as u64
        };
        key |= spread(c) << k;
    }
    key
}

impl SpatialOrder for MortonOrder {
    fn order(&self, positions: &[Vec3], domain: &Domain) -> Vec<usize> {
        let mut lo = [0.0; 3];
        let mut inv = [0.0; 3];
        for k in 0..3 {
            let (l, h) = if domain.periodic[k] {
                (domain.lo[k], domain.hi[k])
            } else {
                positions
                    .iter()
                    .map(|p| p[k])
                    .filter(|x| x.is_finite())
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                        (a.min(x), b.max(x))
                    })
            };
            lo[k] = if l.is_finite() { l } else { 0.0 };
            inv[k] = if h > l && (h - l).is_finite() {
                1.0 / (h - l)
            } else {
                0.0
            };
        }
        let mut keyed: Vec<(u64, usize)> = positions
            .iter()
            .enumerate()
            .map(|(i, p)| (morton_key(p, &lo, &inv), i))
            .collect();
        keyed.sort_unstable();
        keyed.into_iter().map(|(_, i)| i).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_interleaves() {
        assert_eq!(spread(0b1), 0b1);
        assert_eq!(spread(0b11), 0b1001);
        assert_eq!(spread(0x1f_ffff).count_ones(), 21);
        let k = morton_key(&Vec3::new(0.99, 0.0, 0.0), &[0.0; 3], &[1.0; 3]);
        assert_eq!(k, spread((0.99f64 * 2097152.0).floor() as u64));
        let kz = morton_key(&Vec3::new(0.0, 0.0, 0.5), &[0.0; 3], &[1.0; 3]);
        assert_eq!(kz, spread(1 << 20) << 2);
    }

    #[test]
    fn order_is_a_permutation_and_local() {
        let d = Domain::fully_periodic(Vec3::zeros(), Vec3::new(8.0, 8.0, 8.0));
        let mut pos = Vec::new();
        for x in (0..8).rev() {
            for y in 0..8 {
                for z in 0..8 {
                    pos.push(Vec3::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5));
                }
            }
        }
        let order = MortonOrder.order(&pos, &d);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..512).collect::<Vec<_>>());
        // the first 8 of the new order form the 2×2×2 block at the origin
        for &k in &order[..8] {
            let p = pos[k];
            assert!(p.x < 2.0 && p.y < 2.0 && p.z < 2.0, "{p:?}");
        }
    }
}
