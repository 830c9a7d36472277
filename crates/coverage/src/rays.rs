//! Method (b), by rays: for each view, the samples in the region it can resolve are tested directly — the
//! criterion's analytic parts, then one occlusion ray from the camera to the sample.

use flyover_render::Scene;
use glam::DVec3;

use crate::Surface;
use crate::camera::Camera;
use crate::grid::PointGrid;
use crate::pass::{NOT_IN_PASS, PassIndex};

/// How far past a sample, relative to its distance, its occlusion ray looks.
pub(crate) const BEYOND_SAMPLE: f64 = 1e-4;

/// Sets in `seen` (one bit per surface sample) the samples the camera sees, found through the sample
/// grid: every cell that may hold a resolved point is scanned, and each of the pass's samples in it is
/// kept when it passes [`Camera::resolve`] and nothing on its line of sight stands more than
/// `tolerance_mm` in front of its triangle's plane. The occlusion rays look `beyond` (relative to the
/// sample's distance; [`BEYOND_SAMPLE`] suffices) past their samples. Samples already set cost no ray:
/// a worker runs its views in camera order, and each sees much of what the one before saw.
pub(crate) fn seen_by_view(
    scene: &Scene<'_>,
    index: &PassIndex,
    surface: &Surface<'_>,
    camera: &Camera,
    tolerance_mm: f64,
    beyond: f64,
    seen: &mut [u64],
) {
    let (samples, grid) = (surface.samples(), surface.grid());
    let reach = camera.reach();
    let (lo, hi) = reach.bounds();
    for cell in PointGrid::cells(grid.cells_overlapping(lo, hi)) {
        let (cell_lo, cell_hi) = grid.cell_box(cell);
        if !reach.may_hold(cell_lo, cell_hi) {
            continue;
        }
        for &s in grid.points_in(cell) {
            let t = index.owner(s);
            let (word, mask) = (s as usize / 64, 1u64 << (s % 64));
            if t == NOT_IN_PASS || seen[word] & mask != 0 {
                continue;
            }
            let p = samples.position(s);
            let normal = index.normal(t);
            if camera.resolve(p, normal).is_some()
                && unoccluded(scene, camera.position(), p, normal, tolerance_mm, beyond)
            {
                seen[word] |= mask;
            }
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
