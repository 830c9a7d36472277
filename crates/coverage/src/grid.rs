//! `PointGrid`: a uniform grid of cells over a point set, each cell's points in small spatially compact
//! clusters, for the views' scans and the polyps' ball queries.

use glam::DVec3;
use rayon::prelude::*;

/// The smallest cell side, mm: finer cells only cost memory for the point sets here.
const MIN_CELL_MM: f64 = 2.0;
/// At most this many cells per point (on average), so a sparse set in a big box stays small.
const CELLS_PER_POINT: f64 = 2.0;
/// Points of a cluster, at most: few enough that a cluster of surface samples is a patch of a few mm,
/// whose box and normals bound what a view can make of it, many enough that testing those bounds costs
/// little beside its points.
const CLUSTER_POINTS: usize = 32;
/// Sub-cells per cell side that order a cell's points: 4 gives 2 mm ones in the 8 mm cells of samples.
const SUB_CELLS: f64 = 4.0;

/// Points bucketed into cubic cells. Within a cell the points are ordered by sub-cell along a Z-order
/// curve (increasing ids within a sub-cell), and cut in that order into clusters of at most
/// [`CLUSTER_POINTS`], each with its bounding box: clusters are compact, numbered cell after cell.
#[derive(Clone, Debug)]
pub(crate) struct PointGrid {
    origin: DVec3,
    cell: f64,
    dims: [usize; 3],
    /// Points of cell `c` are `ids[start[c] .. start[c + 1]]`.
    start: Vec<u32>,
    ids: Vec<u32>,
    /// The points themselves in the order of `ids`: a scan of a cell reads them in sequence.
    positions: Vec<DVec3>,
    /// Clusters of cell `c` are `cluster_start[c] .. cluster_start[c + 1]`.
    cluster_start: Vec<u32>,
    /// Cluster `k`'s points are `ids[cluster_end[k - 1] .. cluster_end[k]]` (from 0 for the first).
    cluster_end: Vec<u32>,
    /// Cluster `k`'s bounding box, `(lo, hi)`.
    cluster_box: Vec<(DVec3, DVec3)>,
}

/// A cluster of a [`PointGrid`]: its points and their positions, and their bounding box.
pub(crate) struct Cluster<'g> {
    /// Where its points start in the grid's order of all points ([`PointGrid::ids`]).
    pub(crate) first: usize,
    pub(crate) ids: &'g [u32],
    pub(crate) positions: &'g [DVec3],
    pub(crate) lo: DVec3,
    pub(crate) hi: DVec3,
}

impl Cluster<'_> {
    /// The ball around its box: the box's centre and half its diagonal.
    pub(crate) fn ball(&self) -> (DVec3, f64) {
        ((self.lo + self.hi) * 0.5, (self.hi - self.lo).length() * 0.5)
    }
}

/// An inclusive range of cells along each axis.
pub(crate) type CellRange = [[usize; 2]; 3];

impl PointGrid {
    /// Buckets `points` (finite, at most `u32::MAX`) into cells of side at least `cell_mm`.
    pub(crate) fn new(points: &[DVec3], cell_mm: f64) -> Self {
        let (lo, hi) =
            points.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        let (lo, hi) = if points.is_empty() { (DVec3::ZERO, DVec3::ZERO) } else { (lo, hi) };
        let extent = hi - lo;
        let budget = CELLS_PER_POINT * points.len().max(1) as f64;
        // Grow the cell until the grid fits the budget: a volume bound alone fails for flat sets.
        let mut cell = cell_mm.max(MIN_CELL_MM);
        let cells_of = |cell: f64| extent.to_array().map(|e| (e / cell).floor() as usize + 1);
        while cells_of(cell).iter().map(|&n| n as f64).product::<f64>() > budget {
            cell *= 1.25;
        }
        let dims = cells_of(cell);
        let mut grid = Self {
            origin: lo,
            cell,
            dims,
            start: Vec::new(),
            ids: Vec::new(),
            positions: Vec::new(),
            cluster_start: Vec::new(),
            cluster_end: Vec::new(),
            cluster_box: Vec::new(),
        };
        // Each point's cell and sub-cell, worked out once and in parallel: computed in the sort's keys
        // instead, they took three quarters of the grid's time.
        let placed: Vec<(usize, u8)> = points
            .par_iter()
            .map(|&p| {
                let cell = grid.cell_of(p);
                (grid.flat(cell), grid.sub_cell_order(cell, p))
            })
            .collect();
        let mut start = vec![0u32; dims.iter().product::<usize>() + 1];
        for &(c, _) in &placed {
            start[c + 1] += 1;
        }
        for c in 1..start.len() {
            start[c] += start[c - 1];
        }
        let mut next = start.clone();
        let mut ids = vec![0u32; points.len()];
        for (id, &(c, _)) in placed.iter().enumerate() {
            ids[next[c] as usize] = id as u32;
            next[c] += 1;
        }
        // Cell by cell (each a run of equal cells in `ids`), in parallel.
        ids.par_chunk_by_mut(|&a, &b| placed[a as usize].0 == placed[b as usize].0)
            .for_each(|cell_ids| cell_ids.sort_unstable_by_key(|&id| (placed[id as usize].1, id)));
        grid.positions = ids.par_iter().map(|&id| points[id as usize]).collect();
        (grid.start, grid.ids) = (start, ids);
        grid.cut_clusters();
        grid
    }

    /// Position of the sub-cell holding `p` along the Z-order curve through the sub-cells of `cell`, the
    /// cell holding it (clamped into the grid).
    fn sub_cell_order(&self, cell: [usize; 3], p: DVec3) -> u8 {
        let (lo, _) = self.cell_box(cell);
        let sub = [0, 1, 2].map(|a| (((p[a] - lo[a]) / self.cell * SUB_CELLS).max(0.0) as u8).min(3));
        // Interleave the two bits of each axis: x in bits 0 and 3, y in 1 and 4, z in 2 and 5.
        (0..2).map(|bit| (0..3).map(|a| (sub[a] >> bit & 1) << (3 * bit + a)).sum::<u8>()).sum()
    }

    /// Cuts every cell's points, in order, into clusters of at most [`CLUSTER_POINTS`] and boxes them.
    fn cut_clusters(&mut self) {
        let mut cluster_start = Vec::with_capacity(self.start.len());
        cluster_start.push(0);
        for c in 0..self.start.len() - 1 {
            let (first, end) = (self.start[c] as usize, self.start[c + 1] as usize);
            for from in (first..end).step_by(CLUSTER_POINTS) {
                let to = (from + CLUSTER_POINTS).min(end);
                let bounds = self.positions[from..to]
                    .iter()
                    .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
                self.cluster_end.push(to as u32);
                self.cluster_box.push(bounds);
            }
            cluster_start.push(self.cluster_end.len() as u32);
        }
        self.cluster_start = cluster_start;
    }

    /// The cell holding `p`, clamped into the grid.
    fn cell_of(&self, p: DVec3) -> [usize; 3] {
        let rel = (p - self.origin) / self.cell;
        [0, 1, 2].map(|a| (rel[a].floor().max(0.0) as usize).min(self.dims[a] - 1))
    }

    /// Index of a cell, from 0 to the number of cells.
    pub(crate) fn flat(&self, [i, j, k]: [usize; 3]) -> usize {
        (k * self.dims[1] + j) * self.dims[0] + i
    }

    /// The cells overlapping the box `[lo, hi]` (clamped into the grid).
    pub(crate) fn cells_overlapping(&self, lo: DVec3, hi: DVec3) -> CellRange {
        let (a, b) = (self.cell_of(lo), self.cell_of(hi));
        [0, 1, 2].map(|d| [a[d], b[d]])
    }

    /// The box of cell `(i, j, k)`, mm.
    pub(crate) fn cell_box(&self, cell: [usize; 3]) -> (DVec3, DVec3) {
        let lo = self.origin + DVec3::new(cell[0] as f64, cell[1] as f64, cell[2] as f64) * self.cell;
        (lo, lo + DVec3::splat(self.cell))
    }

    /// Every cell of `range`, i fastest.
    pub(crate) fn cells(range: CellRange) -> impl Iterator<Item = [usize; 3]> {
        let [[i0, i1], [j0, j1], [k0, k1]] = range;
        (k0..=k1).flat_map(move |k| (j0..=j1).flat_map(move |j| (i0..=i1).map(move |i| [i, j, k])))
    }

    /// The points of one cell.
    pub(crate) fn points_in(&self, cell: [usize; 3]) -> &[u32] {
        &self.ids[self.range(cell)]
    }

    /// The position of the point at `g` of the grid's order.
    pub(crate) fn position(&self, g: usize) -> DVec3 {
        self.positions[g]
    }

    /// Every point's id, cell after cell and cluster after cluster.
    pub(crate) fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// Number of clusters.
    pub(crate) fn cluster_count(&self) -> usize {
        self.cluster_end.len()
    }

    /// Number of cells.
    pub(crate) fn cell_count(&self) -> usize {
        self.cluster_start.len() - 1
    }

    /// The numbers of the clusters of the cell whose [`PointGrid::flat`] index is `c` (none for a cell
    /// without points).
    pub(crate) fn cluster_range(&self, c: usize) -> std::ops::Range<usize> {
        self.cluster_start[c] as usize..self.cluster_start[c + 1] as usize
    }

    /// The points of cluster `k`, as positions in the grid's order ([`PointGrid::ids`]).
    pub(crate) fn cluster_points(&self, k: usize) -> std::ops::Range<usize> {
        let first = if k == 0 { 0 } else { self.cluster_end[k - 1] as usize };
        first..self.cluster_end[k] as usize
    }

    /// Cluster `k`.
    pub(crate) fn cluster(&self, k: usize) -> Cluster<'_> {
        let range = self.cluster_points(k);
        let first = range.start;
        let (lo, hi) = self.cluster_box[k];
        let (ids, positions) = (&self.ids[range.clone()], &self.positions[range]);
        Cluster { first, ids, positions, lo, hi }
    }

    /// Where the points of `cell` lie in `ids`.
    fn range(&self, cell: [usize; 3]) -> std::ops::Range<usize> {
        let c = self.flat(cell);
        self.start[c] as usize..self.start[c + 1] as usize
    }

    /// The ids of the points within `radius` of `center` (of `points`, the set the grid was built from),
    /// increasing.
    pub(crate) fn within(&self, points: &[DVec3], center: DVec3, radius: f64) -> Vec<u32> {
        let range = self.cells_overlapping(center - DVec3::splat(radius), center + DVec3::splat(radius));
        let mut found: Vec<u32> = Self::cells(range)
            .flat_map(|c| self.points_in(c))
            .copied()
            .filter(|&id| points[id as usize].distance_squared(center) <= radius * radius)
            .collect();
        found.sort_unstable();
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scattered() -> Vec<DVec3> {
        // A deterministic scatter along a curve with some spread, like a centerline or a sampled wall.
        (0..500)
            .map(|i| {
                let t = i as f64 * 0.37;
                DVec3::new(30.0 * t.sin(), 20.0 * (0.7 * t).cos(), 2.0 * t) + DVec3::splat((i % 7) as f64)
            })
            .collect()
    }

    #[test]
    fn within_matches_brute_force() {
        let points = scattered();
        let grid = PointGrid::new(&points, 3.0);
        let center = points[123] + DVec3::new(1.0, -2.0, 0.5);
        let brute: Vec<u32> =
            (0..points.len() as u32).filter(|&i| points[i as usize].distance(center) <= 12.0).collect();
        assert!(brute.len() > 3);
        assert_eq!(grid.within(&points, center, 12.0), brute);
    }

    #[test]
    fn clusters_partition_each_cell_into_small_boxed_runs() {
        let points = scattered();
        let grid = PointGrid::new(&points, 3.0);
        let mut seen = vec![0u32; points.len()];
        let mut clusters = 0;
        for cell in PointGrid::cells(grid.dims.map(|n| [0, n - 1])) {
            let numbers = grid.cluster_range(grid.flat(cell));
            assert_eq!(numbers.start, clusters, "clusters are numbered cell after cell");
            let mut in_cell: Vec<u32> = numbers.clone().flat_map(|k| grid.cluster(k).ids.to_vec()).collect();
            assert_eq!(in_cell, grid.points_in(cell), "a cell's clusters are its points, in order");
            for cluster in numbers.map(|k| grid.cluster(k)) {
                clusters += 1;
                assert!(!cluster.ids.is_empty() && cluster.ids.len() <= CLUSTER_POINTS);
                for (&id, &p) in cluster.ids.iter().zip(cluster.positions) {
                    assert_eq!(p, points[id as usize]);
                    assert!(p.cmpge(cluster.lo).all() && p.cmple(cluster.hi).all());
                    seen[id as usize] += 1;
                }
            }
            in_cell.sort_unstable();
            assert!(in_cell.windows(2).all(|w| w[0] < w[1]));
        }
        assert_eq!(clusters, grid.cluster_count());
        assert!(seen.iter().all(|&n| n == 1), "every point in exactly one cluster");
        assert!(grid.cluster_count() > points.len() / CLUSTER_POINTS);
    }

    #[test]
    fn grid_size_is_bounded_for_sparse_sets() {
        let points = vec![DVec3::ZERO, DVec3::splat(10_000.0)];
        let grid = PointGrid::new(&points, 2.0);
        assert!(grid.dims.iter().product::<usize>() <= 4, "{:?}", grid.dims);
        assert_eq!(grid.within(&points, DVec3::splat(9_000.0), 1_800.0), vec![1]);
    }
}
