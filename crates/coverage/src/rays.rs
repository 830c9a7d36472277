//! Method (b), by rays: for each view, the samples in the region it can resolve are tested directly — the
//! criterion's analytic parts, then one occlusion ray from the camera to the sample.

use flyover_render::Scene;
use glam::DVec3;

use crate::Surface;
use crate::camera::Camera;
use crate::pass::PassIndex;
use crate::scan::{Seen, for_each_resolved};

/// How far past a sample, relative to its distance, its occlusion ray looks.
pub(crate) const BEYOND_SAMPLE: f64 = 1e-4;

/// Marks in `seen` (what the pass's views have seen) the samples the camera sees: each sample of the pass that
/// the shared scan finds resolved ([`for_each_resolved`]) is kept when nothing on its line of sight
/// stands more than `tolerance_mm` in front of its triangle's plane. The occlusion rays look `beyond` (relative to the
/// sample's distance; [`BEYOND_SAMPLE`] suffices) past their samples. Samples already set cost no ray:
/// a thread runs its views in camera order, and each sees much of what the one before saw.
pub(crate) fn seen_by_view(
    scene: &Scene<'_>,
    index: &PassIndex,
    surface: &Surface<'_>,
    camera: &Camera,
    tolerance_mm: f64,
    beyond: f64,
    seen: &Seen,
) {
    let mut sees = Vec::new();
    for_each_resolved(index, surface, camera, seen, |r| sees.push(r));
    for r in sees {
        let (p, normal) = (r.position(surface), r.normal(index));
        if unoccluded(scene, camera.position(), p, normal, tolerance_mm, beyond) {
            seen.mark(r.sample);
        }
    }
}

/// Whether the first surface met from the camera towards `p` (unit normal `normal`) stands no more than
/// `tolerance_mm` in front of `p`'s plane. Points on the segment stand the farther in front the nearer they
/// are to the camera, so the first hit decides for the whole line of sight. Cast from the camera, so the
/// ray never starts on the surface it asks about.
///
/// The ray stops a relative `beyond` past `p`: a surface farther lies behind `p`'s plane (by at least
/// `beyond` times the camera's height above that plane, far above rounding for [`BEYOND_SAMPLE`]), so it
/// would not hide `p` either.
fn unoccluded(
    scene: &Scene<'_>,
    camera: DVec3,
    p: DVec3,
    normal: DVec3,
    tolerance_mm: f64,
    beyond: f64,
) -> bool {
    let towards = p - camera;
    let reach = towards.length() * (1.0 + beyond);
    scene.first_hit_within(camera, towards, reach).is_none_or(|hit| {
        let first = camera + towards.normalize() * f64::from(hit.depth_mm);
        normal.dot(first - p) <= tolerance_mm
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::CoverageParams;
    use crate::testing::{each_view, with_small_passes};

    /// Stopping the occlusion rays just past their samples decides nothing: on every 24th view of the
    /// small phantom's fly-through (whole surface) and fly-over (each half), every view sees exactly the
    /// same samples as with unlimited rays.
    #[test]
    fn occlusion_rays_stopped_past_their_samples_decide_as_unlimited_ones() {
        let params = CoverageParams::default();
        with_small_passes(24, &params, |surface, passes| {
            let mut seen = 0;
            each_view(surface, passes, &params, |i, pass, index, camera| {
                let by_rays = |beyond| {
                    let seen = Seen::new(surface);
                    let tolerance = params.occlusion_tolerance_mm;
                    seen_by_view(pass.scene(), index, surface, camera, tolerance, beyond, &seen);
                    seen.into_samples()
                };
                let limited = by_rays(BEYOND_SAMPLE);
                assert_eq!(limited, by_rays(f64::INFINITY), "pass {i}, view {:?}", camera.view());
                seen += limited.iter().map(|w| w.count_ones()).sum::<u32>();
            });
            assert!(seen > 5_000, "{seen} samples seen");
        });
    }
}
