//! The scan both methods share: the samples a view resolves that no view has been seen to see yet, found
//! through the sample grid, and what a pass's views have seen so far (`Seen`).

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use glam::DVec3;

use crate::Surface;
use crate::camera::{Camera, Pixel};
use crate::grid::PointGrid;
use crate::pass::{NOT_IN_PASS, PassIndex};

/// What the views of a pass have seen so far, shared by the threads measuring them: one bit per surface
/// sample (sample `s` in bit `s % 64` of word `s / 64`), and one per cluster of the sample grid in which
/// every sample of the pass is seen. Seen samples stay seen, so a done cluster stays done, and its scan can
/// be skipped. Whatever order the threads set bits in, the bits in the end are the union of what each view
/// sees, since a view's decision about a sample depends on no other sample: a bit set early only spares
/// the views after it their work on that sample.
///
/// It also keeps, per sample (in the grid's order, as a scan meets them), a triangle last seen in front of
/// it ([`Seen::occluder`]): a hint that decides nothing by itself either, since a method only uses it
/// where it can prove with it that the sample is hidden.
pub(crate) struct Seen {
    samples: Vec<AtomicU64>,
    done_clusters: Vec<AtomicU64>,
    occluders: Vec<AtomicU32>,
}

/// No occluder known.
const NO_OCCLUDER: u32 = u32::MAX;

impl Seen {
    /// Nothing seen yet, and no occluder known.
    #[cfg(test)]
    pub(crate) fn new(surface: &Surface<'_>) -> Self {
        Self::after(surface, &vec![0; surface.sample_count().div_ceil(64)])
    }

    /// The samples set in `before` (sample `s` in bit `s % 64` of word `s / 64`) seen, no occluder known.
    pub(crate) fn after(surface: &Surface<'_>, before: &[u64]) -> Self {
        let occluders = (0..surface.sample_count()).map(|_| AtomicU32::new(NO_OCCLUDER)).collect();
        let done_clusters = (0..surface.grid().cluster_count().div_ceil(64)).map(|_| AtomicU64::new(0));
        Self {
            samples: before.iter().map(|&w| AtomicU64::new(w)).collect(),
            done_clusters: done_clusters.collect(),
            occluders,
        }
    }

    /// A triangle of the pass that some view found standing in front of the sample `r`, if any.
    pub(crate) fn occluder(&self, r: &Resolved) -> Option<u32> {
        let t = self.occluders[r.at as usize].load(Ordering::Relaxed);
        (t != NO_OCCLUDER).then_some(t)
    }

    /// Records `t` as a triangle of the pass found standing in front of the sample `r`.
    pub(crate) fn set_occluder(&self, r: &Resolved, t: u32) {
        self.occluders[r.at as usize].store(t, Ordering::Relaxed);
    }

    /// Whether sample `s` was seen.
    fn has(&self, s: u32) -> bool {
        is_set(&self.samples, s as usize)
    }

    /// Records sample `s` as seen.
    pub(crate) fn mark(&self, s: u32) {
        set(&self.samples, s as usize);
    }

    /// The samples' bits as they stand.
    #[cfg(test)]
    pub(crate) fn samples_now(&self) -> Vec<u64> {
        self.samples.iter().map(|w| w.load(Ordering::Relaxed)).collect()
    }

    /// The seen samples' bits.
    pub(crate) fn into_samples(self) -> Vec<u64> {
        self.samples.into_iter().map(AtomicU64::into_inner).collect()
    }
}

// Relaxed is enough: a bit read before another thread sets it only costs the reader the work the bit
// would have spared it, and no other memory is published through the bits.
fn is_set(bits: &[AtomicU64], i: usize) -> bool {
    bits[i / 64].load(Ordering::Relaxed) >> (i % 64) & 1 == 1
}

fn set(bits: &[AtomicU64], i: usize) {
    bits[i / 64].fetch_or(1 << (i % 64), Ordering::Relaxed);
}

/// A sample of a pass that a view resolves, as a scan finds it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Resolved {
    /// The sample.
    pub(crate) sample: u32,
    /// Its place in the sample grid's order, where the grid keeps its position and the pass index its
    /// normal: [`Resolved::position`], [`Resolved::normal`].
    pub(crate) at: u32,
    /// The pass triangle holding it.
    pub(crate) triangle: u32,
    /// The pixel it projects into.
    pub(crate) pixel: Pixel,
}

impl Resolved {
    /// The sample's position, mm.
    pub(crate) fn position(&self, surface: &Surface<'_>) -> DVec3 {
        surface.grid().position(self.at as usize)
    }

    /// The unit normal of its pass triangle.
    pub(crate) fn normal(&self, index: &PassIndex) -> DVec3 {
        index.normal_at(self.at as usize)
    }
}

/// Calls `candidate` for every sample of the pass not yet set in `seen` that `camera` resolves
/// ([`Camera::resolve`], with the unit normal of the pass triangle holding it), found through the sample
/// grid: every cluster of the cells that may hold a resolved point is scanned, except those `seen` has
/// done and those whose box and normals rule out any resolved point ([`Camera::may_resolve`]); a cluster
/// found with nothing of the pass left unseen is done. Both methods find their candidates so; they
/// differ only in how they decide occlusion. Returns how many samples it read.
pub(crate) fn for_each_resolved(
    index: &PassIndex,
    surface: &Surface<'_>,
    camera: &Camera,
    seen: &Seen,
    mut candidate: impl FnMut(Resolved),
) -> usize {
    let mut read = 0;
    let grid = surface.grid();
    let reach = camera.reach();
    let (lo, hi) = reach.bounds();
    for cell in PointGrid::cells(grid.cells_overlapping(lo, hi)) {
        // Most cells of a view's box are off the surface: the emptiness test is the cheaper one.
        if grid.is_empty(cell) {
            continue;
        }
        let (cell_lo, cell_hi) = grid.cell_box(cell);
        if !reach.may_hold(cell_lo, cell_hi) {
            continue;
        }
        for cluster in grid.clusters_in(cell) {
            let k = cluster.index;
            if is_set(&seen.done_clusters, k) {
                continue;
            }
            let Some(cone) = index.cone(k) else { continue };
            let (lo, hi) = (cluster.lo, cluster.hi);
            if !camera.may_resolve(cluster.ball(), lo, hi, cone) || !reach.may_hold(lo, hi) {
                continue;
            }
            let mut unseen = false;
            read += cluster.ids.len();
            for (g, (&s, &p)) in (cluster.first..).zip(cluster.ids.iter().zip(cluster.positions)) {
                // Cheapest first: the seen bits are the smallest array, the owners come next.
                if seen.has(s) {
                    continue;
                }
                let t = index.owner_at(g);
                if t == NOT_IN_PASS {
                    continue;
                }
                unseen = true;
                if let Some(pixel) = camera.resolve(p, || index.normal_at(g)) {
                    candidate(Resolved { sample: s, at: g as u32, triangle: t, pixel });
                }
            }
            if !unseen {
                set(&seen.done_clusters, k);
            }
        }
    }
    read
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::testing::{each_view, with_small_passes};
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
        each_view(surface, passes, params, |i, _, index, camera| {
            let mut scanned = Vec::new();
            let seen = Seen::new(surface);
            looked_at += for_each_resolved(index, surface, camera, &seen, |r| scanned.push(r));
            scanned.sort_unstable();
            let grid = surface.grid();
            let mut brute: Vec<Resolved> = (0..samples.len())
                .filter_map(|g| {
                    let (sample, triangle) = (grid.ids()[g], index.owner_at(g));
                    let p = samples.position(sample);
                    let at = g as u32;
                    (triangle != NOT_IN_PASS)
                        .then(|| camera.resolve(p, || index.normal_at(g)))?
                        .map(|pixel| Resolved { sample, at, triangle, pixel })
                })
                .collect();
            brute.sort_unstable();
            assert_eq!(scanned, brute, "pass {i}, view {:?}", camera.view());
            found += brute.len();
            every += samples.len();
        });
        eprintln!("{found} resolved; the scan looked at {looked_at} of {every} samples");
        assert!(found > 100_000, "{found}");
        assert!(looked_at * 4 < every, "{looked_at} of {every}");
        assert!(looked_at < found * 4, "{looked_at} looked at for {found} found");
    }
}
