//! Deterministic text summary of an ID buffer for golden files.

use std::collections::BTreeSet;
use std::fmt::Write;

use flyover_volume::fnv1a64;

use crate::{IdBuffer, NO_HIT};

/// Size, hit counts by facing, distinct triangles seen, depth quantiles (mm, nearest rank) and FNV-1a
/// hashes of the triangle ids and facing flags, one `key = value` per line.
pub fn summary(ids: &IdBuffer) -> String {
    let hit_ids = ids.triangles().iter().filter(|&&t| t != NO_HIT);
    let hits = hit_ids.clone().count();
    let front = ids.front_facing().iter().filter(|&&f| f).count();
    let distinct: BTreeSet<u32> = hit_ids.copied().collect();
    let mut depths: Vec<f32> = ids.depth_mm().iter().copied().filter(|d| d.is_finite()).collect();
    depths.sort_by(f32::total_cmp);
    let mut s = String::new();
    let _ = writeln!(s, "size = {} {}", ids.width(), ids.height());
    let _ = writeln!(s, "hits = {hits}");
    let _ = writeln!(s, "front_hits = {front}");
    let _ = writeln!(s, "back_hits = {}", hits - front);
    let _ = writeln!(s, "misses = {}", ids.triangles().len() - hits);
    let _ = writeln!(s, "distinct_triangles = {}", distinct.len());
    for (name, q) in [("min", 0.0), ("p10", 0.1), ("p50", 0.5), ("p90", 0.9), ("max", 1.0)] {
        let value = nearest_rank(&depths, q).map_or_else(|| "none".to_string(), |d| format!("{d:.3}"));
        let _ = writeln!(s, "depth_mm_{name} = {value}");
    }
    let _ =
        writeln!(s, "ids_fnv1a64 = {:016x}", fnv1a64(ids.triangles().iter().flat_map(|t| t.to_le_bytes())));
    let _ = writeln!(s, "front_fnv1a64 = {:016x}", fnv1a64(ids.front_facing().iter().map(|&f| u8::from(f))));
    s
}

/// The `q`-quantile of sorted values by nearest rank; `None` for no values.
fn nearest_rank(sorted: &[f32], q: f64) -> Option<f32> {
    let last = sorted.len().checked_sub(1)?;
    Some(sorted[((q * last as f64).round() as usize).min(last)])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn counts_hits_and_quantiles() {
        let ids = IdBuffer::new(
            2,
            2,
            vec![7, NO_HIT, 7, 3],
            vec![1.0, f32::INFINITY, 2.0, 4.0],
            vec![true, false, false, true],
        )
        .unwrap();
        let s = summary(&ids);
        for line in [
            "size = 2 2",
            "hits = 3",
            "front_hits = 2",
            "back_hits = 1",
            "misses = 1",
            "distinct_triangles = 2",
            "depth_mm_min = 1.000",
            "depth_mm_p50 = 2.000",
            "depth_mm_max = 4.000",
        ] {
            assert!(s.lines().any(|l| l == line), "{line} missing from\n{s}");
        }
        assert_eq!(nearest_rank(&[], 0.5), None);
    }
}
