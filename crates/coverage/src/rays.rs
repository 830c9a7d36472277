//! Method (b), by rays: for each view, the samples in the region it can resolve are tested directly — the
//! criterion's analytic parts, then one occlusion ray from the camera to the sample.

use flyover_render::Scene;
use glam::DVec3;
use multiversion::multiversion;

use crate::Surface;
use crate::camera::Camera;
use crate::idbuffer::WALK_STEPS;
use crate::pass::PassIndex;
use crate::scan::{Seen, for_each_resolved};

/// Marks in `seen` (what the pass's views have seen) the samples the camera sees: each sample of the pass
/// that the shared scan finds resolved ([`for_each_resolved`]) is kept when nothing on its line of sight
/// stands more than `tolerance_mm` in front of its triangle's plane ([`occluder`]). Samples already set
/// cost no ray: a thread runs its views one after the other, and each sees much of what the one before saw.
/// A triangle found in front of a sample is kept for the views after: a walk from it mostly finds the one
/// in front in the next view too, and proves the sample hidden without a traversal.
///
/// Compiled for AVX2 too, as [`crate::idbuffer::seen_by_views`] is.
#[multiversion(targets("x86_64+avx2"))]
pub(crate) fn seen_by_view(
    scene: &Scene<'_>,
    index: &PassIndex,
    surface: &Surface<'_>,
    camera: &Camera,
    tolerance_mm: f64,
    seen: &Seen,
) {
    let mut sees = Vec::new();
    for_each_resolved(index, surface, camera, seen, |r| sees.push(r));
    for r in sees {
        let (p, normal) = (r.position(surface), r.normal(index));
        match occluder(scene, camera.position(), (p, normal), tolerance_mm, seen.occluder(&r)) {
            None => seen.mark(r.sample),
            Some(found) => seen.set_occluder(&r, found),
        }
    }
}

/// A triangle on the line of sight from the camera to `p` (unit normal `normal`) standing more than
/// `tolerance_mm` in front of `p`'s plane, or `None` when there is none. A point of the segment stands the
/// farther in front the nearer it is to the camera (when the camera is in front of the plane, as for
/// every resolved sample), so those that stand more than the tolerance in front are exactly the first
/// stretch of it, up to [`occluding_stretch_mm`]: an occlusion query along that stretch, which stops at
/// the first triangle it meets, decides. A walk from the triangle `known` in front of the sample before
/// ([`Scene::walk_to_occluder`]) asks the same question first, and answers it when it finds one. Cast
/// from the camera, so the ray never starts on the surface it asks about.
fn occluder(
    scene: &Scene<'_>,
    camera: DVec3,
    (p, normal): (DVec3, DVec3),
    tolerance_mm: f64,
    known: Option<u32>,
) -> Option<u32> {
    let (towards, stretch) = (p - camera, occluding_stretch_mm(camera, p, normal, tolerance_mm));
    known
        .and_then(|start| scene.walk_to_occluder(camera, towards, stretch, start, WALK_STEPS))
        .or_else(|| scene.occluder(camera, towards, stretch))
}

/// How far from the camera, along its line of sight to `p`, reach the points standing more than
/// `tolerance_mm` in front of `p`'s plane: the height above the plane falls linearly from the camera's to
/// 0 at `p`, so at distance d of the sight's length L it is height · (1 − d / L). 0 when the camera stands
/// no more than the tolerance in front of the plane (or behind it): then no point of the segment does.
fn occluding_stretch_mm(camera: DVec3, p: DVec3, normal: DVec3, tolerance_mm: f64) -> f64 {
    let height = normal.dot(camera - p);
    if height <= tolerance_mm {
        return 0.0;
    }
    camera.distance(p) * (1.0 - tolerance_mm / height)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::CoverageParams;
    use crate::testing::{each_view, with_small_passes};

    /// The occlusion query along the occluding stretch decides as the first hit on the whole line of sight
    /// does (the plain statement of the rule): on every 24th view of the small phantom's fly-through (whole
    /// surface) and fly-over (each half), every view sees exactly the same samples.
    #[test]
    fn the_occluding_stretch_decides_as_the_first_hit() {
        let params = CoverageParams::default();
        let tolerance = params.occlusion_tolerance_mm;
        with_small_passes(24, &params, |surface, passes| {
            let (mut seen, mut hidden) = (0, 0);
            each_view(surface, passes, &params, |i, pass, index, camera| {
                let by_stretch = Seen::new(surface);
                seen_by_view(pass.scene(), index, surface, camera, tolerance, &by_stretch);
                let (by_first_hit, mut resolved) = (Seen::new(surface), Vec::new());
                for_each_resolved(index, surface, camera, &by_first_hit, |r| resolved.push(r));
                let o = camera.position();
                for r in &resolved {
                    let (p, normal) = (r.position(surface), r.normal(index));
                    let shown = pass.scene().first_hit(o, p - o).is_none_or(|hit| {
                        let first = o + (p - o).normalize() * f64::from(hit.depth_mm);
                        normal.dot(first - p) <= tolerance
                    });
                    if shown {
                        by_first_hit.mark(r.sample);
                    }
                }
                let (a, b) = (by_stretch.into_samples(), by_first_hit.into_samples());
                assert_eq!(a, b, "pass {i}, view {:?}", camera.view());
                let count = a.iter().map(|w| w.count_ones()).sum::<u32>();
                (seen, hidden) = (seen + count, hidden + resolved.len() - count as usize);
            });
            eprintln!("{seen} samples seen, {hidden} hidden");
            assert!(seen > 5_000 && hidden > 1_000, "{seen} samples seen, {hidden} hidden");
        });
    }
}
