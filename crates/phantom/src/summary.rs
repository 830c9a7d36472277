//! `summary(&Phantom)`: a deterministic `key = value` text of a phantom, for golden files.

use std::fmt::Write as _;

use crate::{AnatomicSegment, Phantom, PolypSite};

/// The HU bins counted in the summary: `[lower, upper)`.
const HU_BINS: [(i32, i32); 6] =
    [(-1024, -800), (-800, -400), (-400, -150), (-150, -50), (-50, 100), (100, 3072)];

/// Quantiles of the HU histogram reported, per cent.
const QUANTILES: [u32; 7] = [1, 5, 25, 50, 75, 95, 99];

/// A voxel is lumen air in the summary's count when below this, HU (the segmentation default).
const AIR_THRESHOLD_HU: i16 = -800;

/// Grid, curve, fold and polyp figures, HU histogram and quantiles, the FNV-1a hash of the voxels, and the
/// number of air voxels inside the body (the lumen).
pub fn summary(phantom: &Phantom) -> String {
    let scan = &phantom.scan;
    let truth = &phantom.truth;
    let g = scan.geometry();
    let mut out = String::new();
    let mut line = |key: &str, value: String| {
        writeln!(out, "{key} = {value}").expect("writing to a String cannot fail");
    };
    let triple = |v: [f64; 3]| format!("{:.3} {:.3} {:.3}", v[0], v[1], v[2]);
    let [ni, nj, nk] = scan.dims();
    line("preset", format!("{:?}", phantom.params.preset).to_lowercase());
    line("seed", phantom.params.seed.to_string());
    line("dims", format!("{ni} {nj} {nk}"));
    line("spacing_mm", triple(g.spacing().to_array()));
    line("origin_mm", triple(g.origin().to_array()));
    line("centerline_points", truth.centerline.len().to_string());
    line("centerline_length_mm", format!("{:.3}", truth.length_mm()));
    for segment in AnatomicSegment::ALL {
        line(&format!("length_mm.{}", segment.name()), format!("{:.3}", truth.segment_length_mm(segment)));
    }
    let radii = truth.centerline.iter().map(|p| p.radius_mm);
    line("radius_mm_min", format!("{:.3}", radii.clone().fold(f64::INFINITY, f64::min)));
    line("radius_mm_max", format!("{:.3}", radii.fold(0.0, f64::max)));
    let close = truth.closest_approach();
    line("closest_approach_mm", format!("{:.3}", close.gap_mm));
    line("closest_approach_arcs_mm", format!("{:.3} {:.3}", close.arc_mm[0], close.arc_mm[1]));
    line("folds", truth.folds.len().to_string());
    line("polyps", truth.polyps.len().to_string());
    for site in [PolypSite::Wall, PolypSite::FoldProximal, PolypSite::FoldDistal] {
        let count = truth.polyps.iter().filter(|p| p.site == site).count();
        line(&format!("polyps.{site:?}"), count.to_string());
    }
    line("lumen_volume_ml_analytic", format!("{:.3}", truth.lumen_volume_ml(0.0)));

    let voxels = scan.as_slice();
    let mut histogram = vec![0u64; 1 << 16];
    for &v in voxels {
        histogram[(i32::from(v) + 32768) as usize] += 1;
    }
    for (lo, hi) in HU_BINS {
        let count: u64 = (lo..hi).map(|v| histogram[(v + 32768) as usize]).sum();
        line(&format!("hu_count[{lo},{hi})"), count.to_string());
    }
    let quantiles: Vec<String> =
        QUANTILES.iter().map(|&q| quantile(&histogram, voxels.len() as u64, q).to_string()).collect();
    line("hu_quantiles_p1_p5_p25_p50_p75_p95_p99", quantiles.join(" "));
    line("voxels_fnv1a64", format!("{:016x}", fnv1a64(voxels.iter().flat_map(|v| v.to_le_bytes()))));
    line("lumen_voxels_below_-800", lumen_voxels(phantom).to_string());
    out
}

/// The smallest HU with at least `percent` % of the voxels at or below it.
fn quantile(histogram: &[u64], total: u64, percent: u32) -> i32 {
    let needed = (total * u64::from(percent)).div_ceil(100).max(1);
    let mut seen = 0;
    for (bin, &count) in histogram.iter().enumerate() {
        seen += count;
        if seen >= needed {
            return bin as i32 - 32768;
        }
    }
    i16::MAX.into()
}

/// FNV-1a, 64 bit.
pub(crate) fn fnv1a64(bytes: impl IntoIterator<Item = u8>) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in bytes {
        hash ^= u64::from(byte);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

/// Air voxels inside the body outline: all of them are lumen, since the body holds no other air.
fn lumen_voxels(phantom: &Phantom) -> u64 {
    let scan = &phantom.scan;
    let [ni, nj, _] = scan.dims();
    let inside: Vec<bool> = (0..ni * nj)
        .map(|n| phantom.truth.body.contains(scan.voxel_to_physical([n % ni, n / ni, 0])))
        .collect();
    scan.as_slice()
        .chunks(ni * nj)
        .map(|slab| {
            slab.iter().zip(&inside).filter(|&(&v, &body)| body && v < AIR_THRESHOLD_HU).count() as u64
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_the_published_vectors() {
        assert_eq!(fnv1a64([]), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(*b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(*b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn quantiles_walk_the_histogram() {
        let mut h = vec![0u64; 1 << 16];
        h[32768 - 1000] = 50;
        h[32768 + 40] = 50;
        assert_eq!(quantile(&h, 100, 1), -1000);
        assert_eq!(quantile(&h, 100, 50), -1000);
        assert_eq!(quantile(&h, 100, 51), 40);
        assert_eq!(quantile(&h, 100, 99), 40);
    }
}
