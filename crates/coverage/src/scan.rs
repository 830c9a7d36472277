//! The scan both methods share: the samples a view resolves that its worker has not seen yet, found
//! through the sample grid, and what a worker has seen so far (`WorkerSeen`).

use crate::Surface;
use crate::camera::{Camera, Pixel};
use crate::grid::PointGrid;
use crate::pass::{NOT_IN_PASS, PassIndex};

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
