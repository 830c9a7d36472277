//! Deterministic text summaries for golden files, and the comparison of a centerline with a true one.

use std::ops::RangeInclusive;

use glam::DVec3;
use serde::Serialize;

use crate::{Centerline, CenterlineError, DistanceField};

/// FNV-1a, 64 bits: a stable hash for integer data in the summaries.
struct Fnv1a(u64);

impl Fnv1a {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// The `q`-quantile (nearest rank) of sorted values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn quantile_line(key: &str, mut values: Vec<f64>) -> String {
    values.sort_by(f64::total_cmp);
    let q = [0.0, 0.05, 0.5, 0.95, 1.0].map(|q| format!("{:.3}", quantile(&values, q)));
    format!("{key} = {}", q.join(" "))
}

fn vec3(p: DVec3) -> String {
    format!("{:.2} {:.2} {:.2}", p.x, p.y, p.z)
}

fn lines(lines: &[String]) -> String {
    lines.iter().map(|l| format!("{l}\n")).collect()
}

/// `key = value` lines about a centerline: counts, length, radius quantiles (min p5 p50 p95 max), ends,
/// and a hash of the positions at 0.01 mm and the labels.
pub fn summary(centerline: &Centerline) -> String {
    let points = centerline.points();
    let mut hash = Fnv1a::new();
    for p in points {
        for c in p.position_mm.to_array() {
            hash.write(&((c * 100.0).round() as i64).to_le_bytes());
        }
        hash.write(&p.segment.to_le_bytes());
    }
    let step = centerline.length_mm() / (points.len() - 1) as f64;
    lines(&[
        format!("points = {}", points.len()),
        format!("length_mm = {:.3}", centerline.length_mm()),
        format!("step_mm = {step:.4}"),
        format!("segment_length_mm = {:.3}", centerline.segment_length_mm()),
        format!("segments = {}", centerline.segment_count()),
        quantile_line("radius_mm_quantiles", points.iter().map(|p| p.radius_mm).collect()),
        format!("rectum_mm = {}", vec3(centerline.rectum_mm())),
        format!("caecum_mm = {}", vec3(centerline.caecum_mm())),
        format!("positions_fnv1a = {:016x}", hash.0),
    ])
}

/// `key = value` lines about a distance field: grid, lumen voxels, distance quantiles (min p5 p50 p95 max),
/// and a hash of where the lumen is and of its distances.
pub fn distance_summary(field: &DistanceField) -> String {
    let mut hash = Fnv1a::new();
    let [_, nj, nk] = field.dims();
    for k in 0..nk {
        for j in 0..nj {
            for run in field.layout().row(j, k) {
                for x in [j as u32, k as u32, run.first, run.end] {
                    hash.write(&x.to_le_bytes());
                }
            }
        }
    }
    for d in field.lumen_values() {
        hash.write(&d.to_bits().to_le_bytes());
    }
    let lumen: Vec<f64> = field.lumen_values().iter().map(|&d| f64::from(d)).collect();
    lines(&[
        format!("dims = {:?}", field.dims()),
        format!("source_offset = {:?}", field.source_offset()),
        format!("lumen_voxels = {}", field.lumen_voxels()),
        format!("max_voxel = {:?}", field.max_voxel()),
        format!("max_distance_mm = {:.3}", field.max_distance_mm()),
        quantile_line("distance_mm_quantiles", lumen),
        format!("distance_fnv1a = {:016x}", hash.0),
    ])
}

/// How a centerline compares with a true one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TruthComparison {
    /// Centerline points compared (those whose nearest true point is away from the true ends).
    pub points: usize,
    /// Mean distance from those points to the true polyline, mm.
    pub mean_mm: f64,
    /// Largest such distance, mm.
    pub max_mm: f64,
    /// Centerline length over true length.
    pub length_ratio: f64,
    /// Mean of `|radius − true radius| / true radius` over the compared points outside the radius
    /// exclusions; NaN when none is left.
    pub radius_rel_err_mean: f64,
    /// Points that entered the radius error.
    pub radius_points: usize,
}

/// Compares `centerline` with a true centerline given as a polyline with a radius per vertex.
///
/// Each centerline point is projected onto the nearest edge of the true polyline; points whose projection
/// lies within `exclude_end_mm` of either true end are left out (the ends of an extracted centerline depend
/// on the end caps, not on its accuracy). The radius error also skips points whose projection falls in any
/// of `radius_exclusions_mm`, ranges of true arc length, mm (e.g. around folds and polyps, where the lumen is
/// narrower than the tube's radius).
pub fn error_vs_truth(
    centerline: &Centerline,
    truth_points: &[DVec3],
    truth_radius: &[f64],
    exclude_end_mm: f64,
    radius_exclusions_mm: &[RangeInclusive<f64>],
) -> Result<TruthComparison, CenterlineError> {
    if truth_points.len() < 2 || truth_points.len() != truth_radius.len() {
        return Err(CenterlineError::InvalidTruth(format!(
            "{} points and {} radii: need at least 2 points and one radius each",
            truth_points.len(),
            truth_radius.len()
        )));
    }
    if !truth_points.iter().all(|p| p.is_finite()) || !truth_radius.iter().all(|r| r.is_finite() && *r > 0.0)
    {
        return Err(CenterlineError::InvalidTruth("non-finite point or non-positive radius".into()));
    }
    let arc = crate::curve::cumulative_arc(truth_points);
    let truth_length = arc[arc.len() - 1];
    let (mut n, mut sum, mut max) = (0usize, 0.0, 0.0f64);
    let (mut n_radius, mut radius_sum) = (0usize, 0.0);
    for p in centerline.points() {
        let hit = nearest_on_polyline(truth_points, p.position_mm);
        let truth_arc = arc[hit.edge] + hit.fraction * (arc[hit.edge + 1] - arc[hit.edge]);
        if truth_arc < exclude_end_mm || truth_arc > truth_length - exclude_end_mm {
            continue;
        }
        n += 1;
        sum += hit.distance;
        max = max.max(hit.distance);
        if !radius_exclusions_mm.iter().any(|r| r.contains(&truth_arc)) {
            let r =
                truth_radius[hit.edge] + hit.fraction * (truth_radius[hit.edge + 1] - truth_radius[hit.edge]);
            n_radius += 1;
            radius_sum += (p.radius_mm - r).abs() / r;
        }
    }
    Ok(TruthComparison {
        points: n,
        mean_mm: sum / n as f64,
        max_mm: max,
        length_ratio: centerline.length_mm() / truth_length,
        radius_rel_err_mean: radius_sum / n_radius as f64,
        radius_points: n_radius,
    })
}

struct Projection {
    edge: usize,
    fraction: f64,
    distance: f64,
}

/// The nearest point to `p` on the polyline (the first edge on ties).
fn nearest_on_polyline(points: &[DVec3], p: DVec3) -> Projection {
    let mut best = Projection { edge: 0, fraction: 0.0, distance: f64::INFINITY };
    for (edge, w) in points.windows(2).enumerate() {
        let d = w[1] - w[0];
        let len2 = d.length_squared();
        let fraction = if len2 > 0.0 { ((p - w[0]).dot(d) / len2).clamp(0.0, 1.0) } else { 0.0 };
        let distance = p.distance(w[0] + d * fraction);
        if distance < best.distance {
            best = Projection { edge, fraction, distance };
        }
    }
    best
}
