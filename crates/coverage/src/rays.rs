//! Method (b), by rays: for each view, the samples in the region it can resolve are tested directly — the
//! criterion's analytic parts, then one occlusion ray from the camera to the sample.

use flyover_render::Scene;
use glam::DVec3;

use crate::camera::Camera;
use crate::grid::PointGrid;
use crate::pass::{NOT_IN_PASS, PassIndex};
use crate::samples::Samples;

/// The samples the camera sees, found through the sample grid: every cell that may hold a resolved point
/// is scanned, and each of the pass's samples in it is kept when it passes [`Camera::resolve`] and
/// nothing on its line of sight stands more than `tolerance_mm` in front of its triangle's plane.
pub(crate) fn seen_by_view(
    scene: &Scene<'_>,
    index: &PassIndex,
    samples: &Samples,
    grid: &PointGrid,
    camera: &Camera,
    tolerance_mm: f64,
) -> Vec<u32> {
    let reach = camera.reach();
    let (lo, hi) = reach.bounds();
    let mut seen = Vec::new();
    for cell in PointGrid::cells(grid.cells_overlapping(lo, hi)) {
        let (cell_lo, cell_hi) = grid.cell_box(cell);
        if !reach.may_hold(cell_lo, cell_hi) {
            continue;
        }
        for &s in grid.points_in(cell) {
            let t = index.owner(s);
            if t == NOT_IN_PASS {
                continue;
            }
            let p = samples.position(s);
            let normal = index.normal(t);
            if camera.resolve(p, normal).is_some()
                && unoccluded(scene, camera.position(), p, normal, tolerance_mm)
            {
                seen.push(s);
            }
        }
    }
    seen
}

/// Whether the first surface met from the camera towards `p` (unit normal `normal`) stands no more than
/// `tolerance_mm` in front of `p`'s plane. Points on the segment stand the farther in front the nearer they
/// are to the camera, so the first hit decides for the whole line of sight. Cast from the camera, so the
/// ray never starts on the surface it asks about.
fn unoccluded(scene: &Scene<'_>, camera: DVec3, p: DVec3, normal: DVec3, tolerance_mm: f64) -> bool {
    let towards = p - camera;
    scene.first_hit(camera, towards).is_none_or(|hit| {
        let first = camera + towards.normalize() * f64::from(hit.depth_mm);
        normal.dot(first - p) <= tolerance_mm
    })
}
