//! The scan both methods share: the samples a view resolves that no view has been seen to see yet, found
//! through the sample grid, and what a pass's views have seen so far (`Seen`).

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use glam::DVec3;
use rayon::prelude::*;

use crate::Surface;
use crate::camera::{Camera, Pixel, Reach};
use crate::coverage::bit;
use crate::pass::{NOT_IN_PASS, PassIndex};

/// What the views of a pass have seen so far, shared by the threads measuring them: one bit per surface
/// sample (sample `s` in bit `s % 64` of word `s / 64`), one per cluster of the sample grid in which
/// every sample of the pass is seen, and one per cell of the grid all of whose clusters are so. Seen
/// samples stay seen, so a done cluster or cell stays done, and its scan can be skipped. Whatever order
/// the threads set bits in, the bits in the end are the union of what each view sees, since a view's
/// decision about a sample depends on no other sample: a bit set early only spares the views after it
/// their work on that sample.
///
/// It also keeps, per sample (in the grid's order, as a scan meets them), a triangle last seen in front of
/// it ([`Seen::occluder`]): a hint that decides nothing by itself either, since a method only uses it
/// where it can prove with it that the sample is hidden.
pub(crate) struct Seen {
    samples: Vec<AtomicU64>,
    done_clusters: Vec<AtomicU64>,
    done_cells: Vec<AtomicU64>,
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

    /// The samples set in `before` (sample `s` in bit `s % 64` of word `s / 64`) seen, no occluder known;
    /// the clusters and cells whose samples `before` holds every one of done from the start. A pass
    /// measured on top of another that saw nearly everything (the fly-over's 90° repeat) then scans
    /// only the few cells with something left to see.
    pub(crate) fn after(surface: &Surface<'_>, before: &[u64]) -> Self {
        let grid = surface.grid();
        let occluders = (0..surface.sample_count()).map(|_| AtomicU32::new(NO_OCCLUDER)).collect();
        // A fresh pass (nothing seen before) stops at each cluster's first sample.
        let all_seen = |k: usize| grid.cluster_points(k).all(|g| bit(before, grid.ids()[g]));
        let done_clusters = bits_where(grid.cluster_count(), all_seen);
        let done_cells = bits_where(grid.cell_count(), |c| {
            let mut clusters = grid.cluster_range(c);
            !clusters.is_empty() && clusters.all(|k| bit(&done_clusters, k as u32))
        });
        let atomic = |bits: Vec<u64>| bits.into_iter().map(AtomicU64::new).collect();
        Self {
            samples: before.iter().map(|&w| AtomicU64::new(w)).collect(),
            done_clusters: atomic(done_clusters),
            done_cells: atomic(done_cells),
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
    pub(crate) fn has(&self, s: u32) -> bool {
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

/// `count` bits, bit `i` set where `pick(i)`, 64 to a word; the words made in parallel.
fn bits_where(count: usize, pick: impl Fn(usize) -> bool + Sync) -> Vec<u64> {
    (0..count.div_ceil(64))
        .into_par_iter()
        .map(|w| {
            (w * 64..count.min(w * 64 + 64)).filter(|&i| pick(i)).fold(0, |word, i| word | 1 << (i % 64))
        })
        .collect()
}

/// A sample of a pass that a view resolves, as a scan finds it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Resolved {
    /// The sample.
    pub(crate) sample: u32,
    /// Its place in the sample grid's order, where the grid keeps its position: [`Resolved::position`].
    pub(crate) at: u32,
    /// The pass triangle holding it. The slot below names it too, but looking it up where it is needed
    /// instead compiled the scan to 1.6 % more instructions for the whole small-phantom run.
    pub(crate) triangle: u32,
    /// That triangle's slot in the pass index, which keeps its normal: [`Resolved::normal`].
    pub(crate) slot: u32,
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
        index.normal_of(self.slot)
    }
}

/// A sample of a pass that no view had been seen to see when a scan read it: a [`Resolved`] before a
/// view resolves it into a pixel.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Unseen {
    pub(crate) sample: u32,
    pub(crate) at: u32,
    pub(crate) slot: u32,
    /// Its position, mm, as the grid keeps it.
    pub(crate) position: DVec3,
}

impl Unseen {
    /// The pixel `camera` resolves the sample into, if it does ([`Camera::resolve`], with the unit normal
    /// of the pass triangle holding it), as a [`Resolved`].
    #[inline(always)]
    pub(crate) fn resolve(&self, index: &PassIndex, camera: &Camera) -> Option<Resolved> {
        let pixel = camera.resolve(self.position, || index.normal_of(self.slot))?;
        let Self { sample, at, slot, .. } = *self;
        Some(Resolved { sample, at, triangle: index.triangle_of(slot), slot, pixel })
    }
}

impl Resolved {
    /// The sample, its pixel set aside.
    pub(crate) fn unseen(&self, surface: &Surface<'_>) -> Unseen {
        let Self { sample, at, slot, .. } = *self;
        Unseen { sample, at, slot, position: self.position(surface) }
    }
}

/// The most cameras one scan serves ([`for_each_unseen`]): one bit each in a `u32`.
pub(crate) const MAX_CAMERAS: usize = 32;

/// Calls `candidate` for every sample of the pass not yet set in `seen` that `camera` resolves: the
/// samples [`for_each_unseen`] finds for `camera` alone that it resolves ([`Unseen::resolve`]). Both
/// methods find their candidates so; they differ only in how they decide occlusion. Returns how many
/// samples it read. Inlined, as [`for_each_unseen`] is.
#[inline(always)]
pub(crate) fn for_each_resolved(
    index: &PassIndex,
    surface: &Surface<'_>,
    camera: &Camera,
    seen: &Seen,
    mut candidate: impl FnMut(Resolved),
) -> usize {
    for_each_unseen(index, surface, std::slice::from_ref(camera), seen, |u, _| {
        if let Some(r) = u.resolve(index, camera) {
            candidate(r);
        }
    })
}

/// Calls `visit` for every sample of the pass not yet set in `seen` that one of `cameras` (at most
/// [`MAX_CAMERAS`]) may resolve, with the cameras that may (bit `j` for `cameras[j]`), found through
/// the sample grid: every cluster of the cells that may hold a point some camera resolves is scanned,
/// except those `seen` has done, and a camera is named for a cluster unless the cluster's box and
/// normals rule out any point it resolves ([`Camera::may_resolve`]); a cluster found with nothing of the
/// pass left unseen is done. One scan for several views reads each sample once for all of them.
/// Returns how many samples it read.
///
/// Inlined, with the functions it calls, so that the method that scans is compiled for the CPU it
/// picked (both methods' scans have AVX2 clones).
#[inline(always)]
pub(crate) fn for_each_unseen(
    index: &PassIndex,
    surface: &Surface<'_>,
    cameras: &[Camera],
    seen: &Seen,
    mut visit: impl FnMut(Unseen, u32),
) -> usize {
    assert!(cameras.len() <= MAX_CAMERAS, "{} cameras for one scan", cameras.len());
    let grid = surface.grid();
    let reaches: Vec<Reach> = cameras.iter().map(Camera::reach).collect();
    let Some((lo, hi)) = reaches.iter().map(Reach::bounds).reduce(|(lo, hi), (l, h)| (lo.min(l), hi.max(h)))
    else {
        return 0;
    };
    let [[i0, i1], [j0, j1], [k0, k1]] = grid.cells_overlapping(lo, hi);
    let mut read = 0;
    for k in k0..=k1 {
        for j in j0..=j1 {
            for i in i0..=i1 {
                read += scan_cell(index, surface, (cameras, &reaches), seen, [i, j, k], &mut visit);
            }
        }
    }
    read
}

/// The set bits of `bits`, lowest first.
pub(crate) fn each_bit(mut bits: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        let j = bits.trailing_zeros() as usize;
        bits &= bits.checked_sub(1)?;
        Some(j)
    })
}

/// The bits `j` of `of` for which `pick(j)` holds.
#[inline(always)]
fn bits_where_of(of: u32, mut pick: impl FnMut(usize) -> bool) -> u32 {
    each_bit(of).filter(|&j| pick(j)).fold(0, |bits, j| bits | 1 << j)
}

/// [`for_each_unseen`] in one cell of the sample grid, for `cameras` and their reaches; marks the cell
/// done when every cluster in it is. Returns how many samples it read.
#[inline(always)]
fn scan_cell(
    index: &PassIndex,
    surface: &Surface<'_>,
    (cameras, reaches): (&[Camera], &[Reach]),
    seen: &Seen,
    cell: [usize; 3],
    visit: &mut impl FnMut(Unseen, u32),
) -> usize {
    let grid = surface.grid();
    let c = grid.flat(cell);
    // Most cells of a view's box are off the surface, or done: the cheapest tests first.
    let clusters = grid.cluster_range(c);
    if clusters.is_empty() || is_set(&seen.done_cells, c) {
        return 0;
    }
    let (cell_lo, cell_hi) = grid.cell_box(cell);
    let all = u32::MAX >> (MAX_CAMERAS - cameras.len());
    let in_cell = bits_where_of(all, |j| reaches[j].may_hold(cell_lo, cell_hi));
    if in_cell == 0 {
        return 0;
    }
    let (mut read, mut cell_done) = (0, true);
    for k in clusters {
        if is_set(&seen.done_clusters, k) {
            continue;
        }
        // A cluster with no sample in the pass has nothing left to see either.
        let Some(cone) = index.cone(k) else { continue };
        let cluster = grid.cluster(k);
        let (lo, hi) = (cluster.lo, cluster.hi);
        let may = bits_where_of(in_cell, |j| {
            cameras[j].may_resolve(cluster.ball(), lo, hi, cone) && reaches[j].may_hold(lo, hi)
        });
        if may == 0 {
            cell_done = false;
            continue;
        }
        let mut unseen = false;
        read += cluster.ids.len();
        for (g, (&s, &p)) in (cluster.first..).zip(cluster.ids.iter().zip(cluster.positions)) {
            // Cheapest first: the seen bits are the smallest array, the slots come next.
            if seen.has(s) {
                continue;
            }
            let slot = index.slot_at(g);
            if slot == NOT_IN_PASS {
                continue;
            }
            unseen = true;
            visit(Unseen { sample: s, at: g as u32, slot, position: p }, may);
        }
        if unseen {
            cell_done = false;
        } else {
            set(&seen.done_clusters, k);
        }
    }
    if cell_done {
        set(&seen.done_cells, c);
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

    /// Clusters and cells whose samples were all seen before a pass are done from its start, and only
    /// those: on the small phantom's surface, every sample of every other cell seen before but one.
    #[test]
    fn what_was_seen_before_a_pass_is_done_from_its_start() {
        let params = CoverageParams::default();
        with_small_passes(1000, &params, |surface, _| {
            let grid = surface.grid();
            let cells: Vec<usize> =
                (0..grid.cell_count()).filter(|&c| !grid.cluster_range(c).is_empty()).collect();
            let picked: Vec<usize> = cells.iter().copied().step_by(2).collect();
            let mut before = vec![0u64; surface.sample_count().div_ceil(64)];
            for k in picked.iter().flat_map(|&c| grid.cluster_range(c)) {
                for g in grid.cluster_points(k) {
                    let s = grid.ids()[g] as usize;
                    before[s / 64] |= 1 << (s % 64);
                }
            }
            // One sample of the first picked cell's first cluster is left unseen.
            let (left_cell, left_cluster) = (picked[0], grid.cluster_range(picked[0]).start);
            let s = grid.ids()[grid.cluster_points(left_cluster).start] as usize;
            before[s / 64] &= !(1 << (s % 64));
            let seen = Seen::after(surface, &before);
            let (mut done_cells, mut done_clusters) = (0, 0);
            for &c in &cells {
                let was_picked = picked.binary_search(&c).is_ok();
                assert_eq!(is_set(&seen.done_cells, c), was_picked && c != left_cell, "cell {c}");
                done_cells += usize::from(is_set(&seen.done_cells, c));
                for k in grid.cluster_range(c) {
                    assert_eq!(
                        is_set(&seen.done_clusters, k),
                        was_picked && k != left_cluster,
                        "cluster {k}"
                    );
                    done_clusters += usize::from(is_set(&seen.done_clusters, k));
                }
            }
            assert!(
                done_cells > 100 && done_clusters > done_cells,
                "{done_cells} cells, {done_clusters} clusters"
            );
            let nothing = Seen::after(surface, &vec![0; before.len()]);
            assert!((0..grid.cell_count()).all(|c| !is_set(&nothing.done_cells, c)));
        });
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
                    let (sample, slot) = (grid.ids()[g], index.slot_at(g));
                    let p = samples.position(sample);
                    let at = g as u32;
                    (slot != NOT_IN_PASS)
                        .then(|| camera.resolve(p, || index.normal_of(slot)))?
                        .map(|pixel| Resolved { sample, at, triangle: index.triangle_of(slot), slot, pixel })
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
