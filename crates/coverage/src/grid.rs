//! `PointGrid`: a uniform grid of cells over a point set, for the box, ball and nearest-point queries of
//! the ray method, the polyps and the arc positions.

use glam::DVec3;

/// The smallest cell side, mm: finer cells only cost memory for the point sets here.
const MIN_CELL_MM: f64 = 2.0;
/// At most this many cells per point (on average), so a sparse set in a big box stays small.
const CELLS_PER_POINT: f64 = 2.0;

/// Points bucketed into cubic cells; each cell's points are listed in increasing id order.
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
        let mut grid =
            Self { origin: lo, cell, dims, start: Vec::new(), ids: Vec::new(), positions: Vec::new() };
        let cell_of: Vec<usize> = points.iter().map(|&p| grid.flat(grid.cell_of(p))).collect();
        let mut start = vec![0u32; dims.iter().product::<usize>() + 1];
        for &c in &cell_of {
            start[c + 1] += 1;
        }
        for c in 1..start.len() {
            start[c] += start[c - 1];
        }
        let mut next = start.clone();
        let mut ids = vec![0u32; points.len()];
        for (id, &c) in cell_of.iter().enumerate() {
            ids[next[c] as usize] = id as u32;
            next[c] += 1;
        }
        grid.positions = ids.iter().map(|&id| points[id as usize]).collect();
        (grid.start, grid.ids) = (start, ids);
        grid
    }

    /// The cell holding `p`, clamped into the grid.
    fn cell_of(&self, p: DVec3) -> [usize; 3] {
        let rel = (p - self.origin) / self.cell;
        [0, 1, 2].map(|a| (rel[a].floor().max(0.0) as usize).min(self.dims[a] - 1))
    }

    /// Number of cells.
    pub(crate) fn cell_count(&self) -> usize {
        self.dims.iter().product()
    }

    /// Index of a cell, `0 .. cell_count()`.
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

    /// The points of one cell, increasing ids.
    pub(crate) fn points_in(&self, cell: [usize; 3]) -> &[u32] {
        &self.ids[self.range(cell)]
    }

    /// The points of one cell, increasing ids, with their positions.
    pub(crate) fn points_with_positions(&self, cell: [usize; 3]) -> (&[u32], &[DVec3]) {
        let range = self.range(cell);
        (&self.ids[range.clone()], &self.positions[range])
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

    /// The id of the point of `points` (the set the grid was built from, not empty) nearest to `query`;
    /// the lowest id among equally near ones.
    pub(crate) fn nearest(&self, points: &[DVec3], query: DVec3) -> u32 {
        let home = self.cell_of(query);
        let mut best = (f64::INFINITY, u32::MAX);
        let widest = self.dims.iter().copied().max().unwrap_or(1);
        for ring in 0..widest {
            for cell in self.ring(home, ring) {
                for &id in self.points_in(cell) {
                    let d = points[id as usize].distance_squared(query);
                    if (d, id) < best {
                        best = (d, id);
                    }
                }
            }
            // Points in cells beyond this ring are at least `ring` cells away from the query's (clamped)
            // cell, which the query lies in or beyond on the far side.
            let beyond = ring as f64 * self.cell;
            if best.1 != u32::MAX && best.0 <= beyond * beyond {
                break;
            }
        }
        best.1
    }

    /// The cells at Chebyshev distance exactly `ring` from `home`, inside the grid.
    fn ring(&self, home: [usize; 3], ring: usize) -> impl Iterator<Item = [usize; 3]> + '_ {
        let span = |a: usize| [home[a].saturating_sub(ring), (home[a] + ring).min(self.dims[a] - 1)];
        Self::cells([span(0), span(1), span(2)])
            .filter(move |c| (0..3).map(|a| c[a].abs_diff(home[a])).max().unwrap_or(0) == ring)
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
    fn nearest_matches_brute_force_inside_and_outside_the_grid() {
        let points = scattered();
        let grid = PointGrid::new(&points, 3.0);
        for q in 0..300 {
            let t = q as f64 * 0.91;
            let query = DVec3::new(60.0 * (1.3 * t).cos(), 45.0 * t.sin(), 3.5 * t - 40.0);
            let brute = (0..points.len() as u32)
                .min_by(|&a, &b| {
                    let (da, db) = (points[a as usize].distance(query), points[b as usize].distance(query));
                    da.total_cmp(&db).then(a.cmp(&b))
                })
                .expect("points");
            assert_eq!(grid.nearest(&points, query), brute, "query {query}");
        }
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
    fn grid_size_is_bounded_for_sparse_sets() {
        let points = vec![DVec3::ZERO, DVec3::splat(10_000.0)];
        let grid = PointGrid::new(&points, 2.0);
        assert!(grid.dims.iter().product::<usize>() <= 4, "{:?}", grid.dims);
        assert_eq!(grid.nearest(&points, DVec3::splat(9_000.0)), 1);
    }
}
