//! Polyline operations in millimetres: arc length, uniform resampling, Gaussian smoothing that keeps both
//! ends, and pulling a point back into the lumen.

use glam::DVec3;

use crate::DistanceField;

/// Cumulative arc length at each vertex, starting at 0.
pub(crate) fn cumulative_arc(points: &[DVec3]) -> Vec<f64> {
    let mut arc = Vec::with_capacity(points.len());
    let mut total = 0.0;
    arc.push(0.0);
    for w in points.windows(2) {
        total += w[0].distance(w[1]);
        arc.push(total);
    }
    arc
}

/// A point of a resampled polyline and where it came from: on the edge `edge..=edge + 1`, at `fraction`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sample {
    pub(crate) position: DVec3,
    pub(crate) edge: usize,
    pub(crate) fraction: f64,
}

/// `intervals + 1` points at equal arc-length steps from the first vertex to the last (both kept).
pub(crate) fn resample(points: &[DVec3], intervals: usize) -> Vec<Sample> {
    let arc = cumulative_arc(points);
    let total = arc[arc.len() - 1];
    let last_edge = points.len().saturating_sub(2);
    let mut edge = 0;
    (0..=intervals)
        .map(|m| {
            let s = total * m as f64 / intervals as f64;
            while edge < last_edge && arc[edge + 1] < s {
                edge += 1;
            }
            let len = arc[edge + 1] - arc[edge];
            let fraction = if len > 0.0 { ((s - arc[edge]) / len).clamp(0.0, 1.0) } else { 0.0 };
            // The last point is the last vertex exactly, not a rounded interpolation towards it.
            let position = if m == intervals {
                points[points.len() - 1]
            } else {
                points[edge].lerp(points[edge + 1], fraction)
            };
            Sample { position, edge, fraction }
        })
        .collect()
}

/// Gaussian smoothing over the point index (`sigma` in samples) that keeps both end points fixed.
///
/// Beyond each end the polyline is continued by point reflection through the end point (`2 p₀ - p_k`), which
/// makes every symmetric pair of weights average to the end point there, and continues a straight run
/// straight, so the ends neither move nor curl.
pub(crate) fn smooth_keeping_ends(points: &[DVec3], sigma: f64) -> Vec<DVec3> {
    let n = points.len();
    let radius = ((3.0 * sigma).ceil() as usize).min(n - 1);
    if radius == 0 {
        return points.to_vec();
    }
    let weights: Vec<f64> = (0..=radius).map(|k| (-((k * k) as f64) / (2.0 * sigma * sigma)).exp()).collect();
    let norm = weights[0] + 2.0 * weights[1..].iter().sum::<f64>();
    let (first, last) = (points[0], points[n - 1]);
    // `radius < n`, so a reflected index always lands inside the polyline.
    let extended = |j: isize| -> DVec3 {
        if j < 0 {
            2.0 * first - points[j.unsigned_abs()]
        } else if j as usize >= n {
            2.0 * last - points[2 * (n - 1) - j as usize]
        } else {
            points[j as usize]
        }
    };
    let mut out: Vec<DVec3> = (0..n as isize)
        .map(|i| {
            let mut sum = weights[0] * points[i as usize];
            for (k, &w) in weights.iter().enumerate().skip(1) {
                sum += w * (extended(i - k as isize) + extended(i + k as isize));
            }
            sum / norm
        })
        .collect();
    // The sums above equal the end points up to rounding; keep them exact.
    out[0] = first;
    out[n - 1] = last;
    out
}

/// How finely a straight move is checked for staying in the lumen, in voxels (the smallest spacing).
const CHECK_STEP_VOXELS: f64 = 0.25;

/// How far one can go from `anchor` (in the lumen) towards `p` along the straight line without leaving the
/// lumen: `p` itself when the whole segment is lumen, else the last lumen sample before the first wall
/// voxel. So a point smoothed across a wall, even a one-voxel wall into a neighbouring loop, comes back to
/// the anchor's side.
pub(crate) fn pull_inside(field: &DistanceField, p: DVec3, anchor: DVec3) -> DVec3 {
    let step = CHECK_STEP_VOXELS * field.geometry().spacing().min_element();
    let samples = (anchor.distance(p) / step).ceil() as usize;
    let mut reached = anchor;
    for s in 1..=samples {
        let q = anchor.lerp(p, s as f64 / samples as f64);
        if field.lumen_voxel_at_mm(q).is_none() {
            return reached;
        }
        reached = q;
    }
    reached
}

/// Steps each side of a point in each round of [`recentre`]'s search.
const RECENTRE_STEPS: i32 = 4;

/// Moves `p` within the plane normal to `tangent` (unit), by at most `search_mm` along each in-plane axis,
/// to where the wall is farthest ([`DistanceField::wall_distance_at_mm`], which keeps the sub-voxel apex
/// of the distance's ridge). Only points joined to `p` by a straight line through the lumen count, so it
/// never crosses a wall; `p` stays unless the wall is strictly farther elsewhere.
///
/// A voxel path lies on voxel (or block) centres, up to half a voxel off an axis that runs between them;
/// smoothing cannot remove such a steady offset, but the distance values on either side of the axis locate
/// it. Two rounds: a square of ±`search_mm` in quarter steps, then a square a quarter that size around its
/// best point.
pub(crate) fn recentre(field: &DistanceField, p: DVec3, tangent: DVec3, search_mm: f64) -> DVec3 {
    let (e1, e2) = tangent.any_orthonormal_pair();
    let mut best = (field.wall_distance_at_mm(p), p);
    let mut step = search_mm / f64::from(RECENTRE_STEPS);
    for _round in 0..2 {
        let centre = best.1;
        for a in -RECENTRE_STEPS..=RECENTRE_STEPS {
            for b in -RECENTRE_STEPS..=RECENTRE_STEPS {
                let q = centre + (f64::from(a) * e1 + f64::from(b) * e2) * step;
                let d = field.wall_distance_at_mm(q);
                if d > best.0 && pull_inside(field, q, p) == q {
                    best = (d, q);
                }
            }
        }
        step /= f64::from(RECENTRE_STEPS);
    }
    best.1
}

/// Unit tangents of a polyline by central differences (one-sided at the ends); zero where it stalls.
pub(crate) fn tangents(points: &[DVec3]) -> Vec<DVec3> {
    let last = points.len() - 1;
    (0..points.len())
        .map(|n| (points[(n + 1).min(last)] - points[n.saturating_sub(1)]).normalize_or_zero())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_is_uniform_and_keeps_the_ends() {
        let pts = [DVec3::ZERO, DVec3::new(1.0, 0.0, 0.0), DVec3::new(1.0, 3.0, 0.0)];
        let s = resample(&pts, 8);
        assert_eq!(s.len(), 9);
        assert_eq!(s[0].position, pts[0]);
        assert!((s[8].position - pts[2]).length() < 1e-12);
        assert!((s[2].position - DVec3::new(1.0, 0.0, 0.0)).length() < 1e-12);
        assert_eq!((s[3].edge, s[3].fraction), (1, 0.5 / 3.0));
    }

    #[test]
    fn smoothing_keeps_ends_and_straight_lines_and_flattens_zigzags() {
        let line: Vec<DVec3> = (0..10).map(|i| DVec3::new(i as f64, 2.0 * i as f64, 0.0)).collect();
        let s = smooth_keeping_ends(&line, 2.0);
        for (a, b) in line.iter().zip(&s) {
            assert!((*a - *b).length() < 1e-12);
        }
        let zigzag: Vec<DVec3> = (0..40).map(|i| DVec3::new(i as f64, (i % 2) as f64, 0.0)).collect();
        let s = smooth_keeping_ends(&zigzag, 2.0);
        assert_eq!(s[0], zigzag[0]);
        assert_eq!(s[39], zigzag[39]);
        assert!(s[10..30].iter().all(|p| (p.y - 0.5).abs() < 0.01));
        assert_eq!(smooth_keeping_ends(&zigzag[..1], 2.0), vec![zigzag[0]]);
    }
}
