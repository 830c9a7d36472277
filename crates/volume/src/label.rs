//! Connected components of a voxel predicate, labelled run by run rather than voxel by voxel.
//!
//! Each image row (fixed `j`, `k`) is reduced to its runs of voxels where the predicate holds; runs are then
//! joined with a union–find wherever they touch a run in an earlier neighbouring row. A CT row of 512 voxels
//! holds a handful of air runs, so the union–find sees about a hundredth of the voxels, and the only
//! full-volume pass is the predicate scan itself, which runs in parallel over slices.

use rayon::prelude::*;

use crate::Connectivity;

/// A half-open span `[start, end)` of `i` within one row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Run {
    pub(crate) start: u32,
    pub(crate) end: u32,
}

/// The runs of a predicate over a whole grid, row by row.
pub(crate) struct RunGrid {
    pub(crate) dims: [usize; 3],
    /// `row_start[r]..row_start[r + 1]` are the runs of row `r = k * nj + j`.
    pub(crate) row_start: Vec<usize>,
    pub(crate) runs: Vec<Run>,
}

impl RunGrid {
    /// Scans `voxels` (memory order, `i` fastest) for runs where `pred` holds, in parallel over slices.
    pub(crate) fn scan<T: Sync>(dims: [usize; 3], voxels: &[T], pred: impl Fn(&T) -> bool + Sync) -> Self {
        let [ni, nj, _] = dims;
        let per_slice: Vec<(Vec<usize>, Vec<Run>)> = voxels
            .par_chunks(ni * nj)
            .map(|slice| {
                let mut counts = Vec::with_capacity(nj);
                let mut runs = Vec::new();
                for row in slice.chunks_exact(ni) {
                    let before = runs.len();
                    push_runs(row, &pred, &mut runs);
                    counts.push(runs.len() - before);
                }
                (counts, runs)
            })
            .collect();
        let total_rows = per_slice.iter().map(|(c, _)| c.len()).sum::<usize>();
        let mut row_start = Vec::with_capacity(total_rows + 1);
        let mut runs = Vec::with_capacity(per_slice.iter().map(|(_, r)| r.len()).sum());
        row_start.push(0);
        for (counts, slice_runs) in per_slice {
            for c in counts {
                row_start.push(row_start.last().copied().unwrap_or(0) + c);
            }
            runs.extend(slice_runs);
        }
        Self { dims, row_start, runs }
    }

    pub(crate) fn row(&self, j: usize, k: usize) -> std::ops::Range<usize> {
        let r = k * self.dims[1] + j;
        self.row_start[r]..self.row_start[r + 1]
    }

    /// Number of voxels covered by all runs.
    pub(crate) fn voxel_count(&self) -> u64 {
        self.runs.iter().map(|r| u64::from(r.end - r.start)).sum()
    }
}

fn push_runs<T>(row: &[T], pred: &impl Fn(&T) -> bool, out: &mut Vec<Run>) {
    let mut i = 0;
    while i < row.len() {
        if pred(&row[i]) {
            let start = i;
            while i < row.len() && pred(&row[i]) {
                i += 1;
            }
            out.push(Run { start: start as u32, end: i as u32 });
        } else {
            i += 1;
        }
    }
}

/// What one connected component covers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct ComponentExtent {
    pub(crate) voxels: u64,
    /// Inclusive index bounds `(i, j, k)`.
    pub(crate) min: [usize; 3],
    pub(crate) max: [usize; 3],
}

impl ComponentExtent {
    pub(crate) fn touches_border(&self, dims: [usize; 3]) -> bool {
        (0..3).any(|a| self.min[a] == 0 || self.max[a] + 1 == dims[a])
    }
}

/// The components of a [`RunGrid`]: a label per run and an extent per label, largest component first.
pub(crate) struct Components {
    pub(crate) run_label: Vec<u32>,
    pub(crate) extents: Vec<ComponentExtent>,
}

/// Rows that can touch row `(j, k)` among those already visited, as `(dj, dk, widen)`: runs in that row
/// touch when their `i` spans overlap after widening by `widen` (diagonal contact in the row direction).
fn earlier_neighbour_rows(connectivity: Connectivity) -> &'static [(isize, isize, u32)] {
    match connectivity {
        Connectivity::Six => &[(-1, 0, 0), (0, -1, 0)],
        Connectivity::Eighteen => &[(-1, 0, 1), (0, -1, 1), (-1, -1, 0), (1, -1, 0)],
        Connectivity::TwentySix => &[(-1, 0, 1), (0, -1, 1), (-1, -1, 1), (1, -1, 1)],
    }
}

/// Labels the runs into connected components.
pub(crate) fn components(grid: &RunGrid, connectivity: Connectivity) -> Components {
    let [_, nj, nk] = grid.dims;
    let mut sets = DisjointSets::new(grid.runs.len());
    let neighbours = earlier_neighbour_rows(connectivity);
    for k in 0..nk {
        for j in 0..nj {
            let here = grid.row(j, k);
            if here.is_empty() {
                continue;
            }
            for &(dj, dk, widen) in neighbours {
                let (Some(nj2), Some(nk2)) = (j.checked_add_signed(dj), k.checked_add_signed(dk)) else {
                    continue;
                };
                if nj2 >= nj {
                    continue;
                }
                join_touching(grid, here.clone(), grid.row(nj2, nk2), widen, &mut sets);
            }
        }
    }
    label_sets(grid, &mut sets)
}

/// Unions every pair of runs from two rows whose widened spans overlap, in one merge-like sweep.
fn join_touching(
    grid: &RunGrid,
    a: std::ops::Range<usize>,
    b: std::ops::Range<usize>,
    widen: u32,
    sets: &mut DisjointSets,
) {
    let (mut x, mut y) = (a.start, b.start);
    while x < a.end && y < b.end {
        let (ra, rb) = (grid.runs[x], grid.runs[y]);
        if ra.start < rb.end + widen && rb.start < ra.end + widen {
            sets.union(x, y);
        }
        // Advance whichever run ends first; it cannot touch anything further along the other row.
        if ra.end < rb.end {
            x += 1;
        } else {
            y += 1;
        }
    }
}

fn label_sets(grid: &RunGrid, sets: &mut DisjointSets) -> Components {
    let [_, nj, nk] = grid.dims;
    let mut root_label = vec![u32::MAX; grid.runs.len()];
    let mut run_label = vec![0u32; grid.runs.len()];
    let mut extents: Vec<ComponentExtent> = Vec::new();
    for k in 0..nk {
        for j in 0..nj {
            for r in grid.row(j, k) {
                let root = sets.find(r);
                if root_label[root] == u32::MAX {
                    root_label[root] = extents.len() as u32;
                    extents.push(ComponentExtent { voxels: 0, min: [usize::MAX; 3], max: [0; 3] });
                }
                let label = root_label[root];
                run_label[r] = label;
                let run = grid.runs[r];
                let e = &mut extents[label as usize];
                e.voxels += u64::from(run.end - run.start);
                let (lo, hi) = ([run.start as usize, j, k], [run.end as usize - 1, j, k]);
                for a in 0..3 {
                    e.min[a] = e.min[a].min(lo[a]);
                    e.max[a] = e.max[a].max(hi[a]);
                }
            }
        }
    }
    sort_largest_first(run_label, extents)
}

/// Renumbers labels so component 0 is the largest; ties keep scan order, so the result is deterministic.
fn sort_largest_first(mut run_label: Vec<u32>, extents: Vec<ComponentExtent>) -> Components {
    let mut order: Vec<usize> = (0..extents.len()).collect();
    order.sort_by(|&a, &b| extents[b].voxels.cmp(&extents[a].voxels).then(a.cmp(&b)));
    let mut new_of_old = vec![0u32; extents.len()];
    for (new, &old) in order.iter().enumerate() {
        new_of_old[old] = new as u32;
    }
    for l in &mut run_label {
        *l = new_of_old[*l as usize];
    }
    let extents = order.into_iter().map(|old| extents[old].clone()).collect();
    Components { run_label, extents }
}

/// Union–find with path halving and union by size.
struct DisjointSets {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl DisjointSets {
    fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect(), size: vec![1; n] }
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] as usize != x {
            let grand = self.parent[self.parent[x] as usize];
            self.parent[x] = grand;
            x = grand as usize;
        }
        x
    }

    fn union(&mut self, a: usize, b: usize) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra] < self.size[rb] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb] = ra as u32;
        self.size[ra] += self.size[rb];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two voxels that touch only along an edge (18-) or a corner (26-connectivity).
    fn pair(second: [usize; 3]) -> (RunGrid, [usize; 3]) {
        let dims = [3, 3, 3];
        let mut v = vec![false; 27];
        v[0] = true;
        v[second[0] + 3 * second[1] + 9 * second[2]] = true;
        (RunGrid::scan(dims, &v, |&x| x), dims)
    }

    #[test]
    fn connectivity_decides_edge_and_corner_contact() {
        let count = |second, c| components(&pair(second).0, c).extents.len();
        assert_eq!(count([1, 0, 0], Connectivity::Six), 1);
        assert_eq!(count([1, 1, 0], Connectivity::Six), 2);
        assert_eq!(count([1, 1, 0], Connectivity::Eighteen), 1);
        assert_eq!(count([0, 1, 1], Connectivity::Eighteen), 1);
        assert_eq!(count([1, 1, 1], Connectivity::Eighteen), 2);
        assert_eq!(count([1, 1, 1], Connectivity::TwentySix), 1);
        assert_eq!(count([2, 2, 2], Connectivity::TwentySix), 2);
    }

    #[test]
    fn u_shape_joins_through_a_later_row_and_sorts_by_size() {
        // Slice 0: a U whose arms only meet in row 2; plus a lone voxel in the middle slice.
        let dims = [5, 3, 3];
        let mut v = vec![false; 45];
        for (i, j) in [(0, 0), (4, 0), (0, 1), (4, 1), (0, 2), (1, 2), (2, 2), (3, 2), (4, 2)] {
            v[i + 5 * j] = true;
        }
        v[2 + 5 + 15] = true; // (2, 1, 1): the only voxel clear of every face
        let grid = RunGrid::scan(dims, &v, |&x| x);
        let c = components(&grid, Connectivity::Six);
        assert_eq!(c.extents.len(), 2);
        assert_eq!(c.extents[0].voxels, 9);
        assert_eq!(c.extents[0].min, [0, 0, 0]);
        assert_eq!(c.extents[0].max, [4, 2, 0]);
        assert_eq!(c.extents[1].voxels, 1);
        assert!(c.extents[0].touches_border(dims));
        assert!(!c.extents[1].touches_border(dims));
        assert_eq!(grid.voxel_count(), 10);
    }
}
