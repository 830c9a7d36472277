//! The scan both methods share: the samples a view resolves that its worker has not seen yet, found
//! through the sample grid, and what a worker has seen so far (`WorkerSeen`).

use crate::Surface;
use crate::camera::{Camera, Pixel};
use crate::grid::PointGrid;
use crate::pass::{NOT_IN_PASS, PassIndex};

/// What one worker has seen of a pass so far: one bit per surface sample (sample `s` in bit `s % 64` of
/// word `s / 64`), and one per cluster of the sample grid in which it has seen every sample of the pass.
/// Seen samples stay seen, so a done cluster stays done, and its scan can be skipped.
pub(crate) struct WorkerSeen {
    samples: Vec<u64>,
    done_clusters: Vec<u64>,
}

impl WorkerSeen {
    /// Nothing seen yet.
    pub(crate) fn new(surface: &Surface<'_>) -> Self {
        Self {
            samples: vec![0; surface.sample_count().div_ceil(64)],
            done_clusters: vec![0; surface.grid().cluster_count().div_ceil(64)],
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
/// it projects into), found through the sample grid: every cluster of the cells that may hold a resolved
/// point is scanned, except those `seen` has done and those whose box and normals rule out any resolved
/// point ([`Camera::may_resolve`]); a cluster found with nothing of the pass left unseen is done. Both
/// methods find their candidates so; they differ only in how they decide occlusion. Returns how many
/// samples it read.
pub(crate) fn for_each_resolved(
    index: &PassIndex,
    surface: &Surface<'_>,
    camera: &Camera,
    seen: &mut WorkerSeen,
    mut candidate: impl FnMut(u32, u32, Pixel),
) -> usize {
    let mut read = 0;
    let grid = surface.grid();
    let reach = camera.reach();
    let (lo, hi) = reach.bounds();
    for cell in PointGrid::cells(grid.cells_overlapping(lo, hi)) {
        let (cell_lo, cell_hi) = grid.cell_box(cell);
        if !reach.may_hold(cell_lo, cell_hi) {
            continue;
        }
        for cluster in grid.clusters_in(cell) {
            let k = cluster.index;
            if seen.done_clusters[k / 64] >> (k % 64) & 1 == 1 {
                continue;
            }
            let Some(cone) = index.cone(k) else { continue };
            let (lo, hi) = (cluster.lo, cluster.hi);
            if !camera.may_resolve(cluster.ball, lo, hi, cone) || !reach.may_hold(lo, hi) {
                continue;
            }
            let mut unseen = false;
            read += cluster.ids.len();
            for (&s, &p) in cluster.ids.iter().zip(cluster.positions) {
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
                seen.done_clusters[k / 64] |= 1 << (k % 64);
            }
        }
    }
    read
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::testing::with_small_passes;
    use crate::{CoverageParams, Pass};

    /// The scan finds exactly what testing every sample of the pass finds — the cells and clusters it
    /// passes over hold nothing the view resolves — while it looks at a small part of the samples.
    #[test]
    fn the_scan_finds_every_resolved_sample_and_looks_at_few() {
        let params = CoverageParams::default();
        with_small_passes(5, &params, |surface, passes| check_scan(surface, passes, &params));
    }

    fn check_scan(surface: &Surface<'_>, passes: &[Pass<'_>], params: &CoverageParams) {
        let samples = surface.samples();
        let (mut found, mut looked_at, mut every) = (0usize, 0usize, 0usize);
        for (i, pass) in passes.iter().enumerate() {
            let index = PassIndex::new(surface, pass, i).unwrap();
            for view in pass.views() {
                let camera = Camera::new(view, params.max_footprint_mm2);
                let mut scanned = Vec::new();
                looked_at +=
                    for_each_resolved(&index, surface, &camera, &mut WorkerSeen::new(surface), |s, t, px| {
                        scanned.push((s, t, px));
                    });
                scanned.sort_unstable();
                let brute: Vec<(u32, u32, Pixel)> = (0..samples.len() as u32)
                    .filter_map(|s| {
                        let t = index.owner(s);
                        (t != NOT_IN_PASS)
                            .then(|| camera.resolve(samples.position(s), || index.normal(t)))?
                            .map(|px| (s, t, px))
                    })
                    .collect();
                assert_eq!(scanned, brute, "pass {i}, view {view:?}");
                found += brute.len();
                every += samples.len();
            }
        }
        eprintln!("{found} resolved; the scan looked at {looked_at} of {every} samples");
        assert!(found > 100_000, "{found}");
        assert!(looked_at * 4 < every, "{looked_at} of {every}");
        assert!(looked_at < found * 4, "{looked_at} looked at for {found} found");
    }
}
