//! Method (b), by rays: for each view, the samples in the region it can resolve are tested directly — the
//! criterion's analytic parts, then one occlusion ray from the camera to the sample.

use flyover_render::Scene;
use glam::DVec3;

use crate::Surface;
use crate::camera::{Camera, Pixel};
use crate::grid::PointGrid;
use crate::pass::{NOT_IN_PASS, PassIndex};

/// How far past a sample, relative to its distance, its occlusion ray looks.
pub(crate) const BEYOND_SAMPLE: f64 = 1e-4;

/// Marks in `seen` (the worker's seen samples) the samples the camera sees, found through the sample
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
    seen: &mut WorkerSeen,
) {
    let samples = surface.samples();
    let mut sees = Vec::new();
    for_each_resolved(index, surface, camera, seen, |s, t, _| sees.push((s, t)));
    for (s, t) in sees {
        if unoccluded(scene, camera.position(), samples.position(s), index.normal(t), tolerance_mm, beyond) {
            seen.mark(s);
        }
    }
}

/// What one worker has seen of a pass so far: one bit per surface sample (sample `s` in bit `s % 64` of
/// word `s / 64`), and one per cell of the sample grid in which it has seen every sample of the pass.
/// Seen samples stay seen, so a done cell stays done, and its scan can be skipped.
pub(crate) struct WorkerSeen {
    samples: Vec<u64>,
    done_cells: Vec<u64>,
}

impl WorkerSeen {
    /// Nothing seen yet.
    pub(crate) fn new(surface: &Surface<'_>) -> Self {
        Self {
            samples: vec![0; surface.sample_count().div_ceil(64)],
            done_cells: vec![0; surface.grid().cell_count().div_ceil(64)],
        }
    }

    /// Whether sample `s` was seen.
    fn has(&self, s: u32) -> bool {
        self.samples[s as usize / 64] >> (s % 64) & 1 == 1
    }

    /// Records sample `s` as seen.
    pub(crate) fn mark(&mut self, s: u32) {
        self.samples[s as usize / 64] |= 1 << (s % 64);
    }

    /// The seen samples' bits.
    pub(crate) fn into_samples(self) -> Vec<u64> {
        self.samples
    }
}

/// Calls `candidate(s, t, pixel)` for every sample `s` of the pass not yet set in `seen` that `camera`
/// resolves ([`Camera::resolve`], with the unit normal of pass triangle `t` holding it; `pixel` the one
/// it projects into), found through the sample grid: every cell that may hold a resolved point is
/// scanned, except those `seen` has done, and a cell found with nothing of the pass left unseen is done.
/// Both methods find their candidates so; they differ only in how they decide occlusion.
pub(crate) fn for_each_resolved(
    index: &PassIndex,
    surface: &Surface<'_>,
    camera: &Camera,
    seen: &mut WorkerSeen,
    mut candidate: impl FnMut(u32, u32, Pixel),
) {
    let grid = surface.grid();
    let reach = camera.reach();
    let (lo, hi) = reach.bounds();
    for cell in PointGrid::cells(grid.cells_overlapping(lo, hi)) {
        let c = grid.flat(cell);
        if seen.done_cells[c / 64] >> (c % 64) & 1 == 1 {
            continue;
        }
        let (cell_lo, cell_hi) = grid.cell_box(cell);
        if !reach.may_hold(cell_lo, cell_hi) {
            continue;
        }
        let mut unseen = false;
        let (ids, positions) = grid.points_with_positions(cell);
        for (&s, &p) in ids.iter().zip(positions) {
            // Cheapest first: the seen bits are the smallest array, the owners come next.
            if seen.has(s) {
                continue;
            }
            let t = index.owner(s);
            if t == NOT_IN_PASS {
                continue;
            }
            unseen = true;
            if let Some(px) = camera.resolve(p, || index.normal(t)) {
                candidate(s, t, px);
            }
        }
        if !unseen {
            seen.done_cells[c / 64] |= 1 << (c % 64);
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
    use crate::testing::with_small_passes;

    /// Stopping the occlusion rays just past their samples decides nothing: on every 24th view of the
    /// small phantom's fly-through (whole surface) and fly-over (each half), every view sees exactly the
    /// same samples as with unlimited rays.
    #[test]
    fn occlusion_rays_stopped_past_their_samples_decide_as_unlimited_ones() {
        let params = CoverageParams::default();
        with_small_passes(24, &params, |surface, passes| {
            let mut seen = 0;
            for (i, pass) in passes.iter().enumerate() {
                let index = PassIndex::new(surface, pass, i).unwrap();
                for view in pass.views() {
                    let camera = Camera::new(view, params.max_footprint_mm2);
                    let by_rays = |beyond| {
                        let mut seen = WorkerSeen::new(surface);
                        let tolerance = params.occlusion_tolerance_mm;
                        seen_by_view(pass.scene(), &index, surface, &camera, tolerance, beyond, &mut seen);
                        seen.into_samples()
                    };
                    let limited = by_rays(BEYOND_SAMPLE);
                    assert_eq!(limited, by_rays(f64::INFINITY), "pass {i}, view {view:?}");
                    seen += limited.iter().map(|w| w.count_ones()).sum::<u32>();
                }
            }
            assert!(seen > 5_000, "{seen} samples seen");
        });
    }
}
