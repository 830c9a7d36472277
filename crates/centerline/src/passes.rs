//! The three passes of the separable EDT over the lumen's runs: along `i` straight from the mask, then
//! along `j` and along `k` column by column, each touching only lumen voxels.

use flyover_volume::Volume;
use rayon::prelude::*;

use crate::edt::{self, Envelope};
use crate::sparse::{LumenRows, Run, SliceRows};

/// The lumen of the crop, with the squared distance along `i` (the first pass) as its values.
///
/// Cropped voxel `c` is mask voxel `c + bbox_min - 1`; only the interior rows hold lumen, and their
/// interior spans lie inside the mask's bounding box, hence inside the scan. Every run is bounded by wall
/// on both sides (the margin at worst), so its distance along `i` is to the nearer end.
pub(crate) fn along_i(mask: &Volume<u8>, bbox_min: [usize; 3], dims: [usize; 3], h2: f64) -> LumenRows {
    let [ni, nj, nk] = dims;
    let slices = (0..nk)
        .into_par_iter()
        .map(|k| {
            let mut slice = SliceRows { counts: vec![0; nj], runs: Vec::new(), values: Vec::new() };
            if !(1..nk - 1).contains(&k) {
                return slice;
            }
            for j in 1..nj - 1 {
                let start = mask.linear_index([bbox_min[0], j + bbox_min[1] - 1, k + bbox_min[2] - 1]);
                let src = &mask.as_slice()[start..start + ni - 2];
                for run in edt::runs(src.iter().map(|&m| m != 0)) {
                    let value = slice.values.len() as u32;
                    slice.runs.push(Run { first: run.start as u32 + 1, end: run.end as u32 + 1, value });
                    slice.values.resize(value as usize + run.len(), 0.0);
                    edt::run_squared_distance(&mut slice.values[value as usize..], h2);
                    slice.counts[j] += 1;
                }
            }
            slice
        })
        .collect();
    LumenRows::from_slices(dims, slices)
}

/// Per-task scratch for transforming the columns of one plane.
struct Plane {
    rows: usize,
    envelope: Envelope,
    /// Row where each column's current run began (meaningful while it is open).
    open_since: Vec<u32>,
    /// Runs along the columns, `(i, first row, end row)`.
    column_runs: Vec<(u32, u32, u32)>,
    /// The plane transposed, column `i` at `i · rows`: only its lumen entries are ever written or read.
    transposed: Vec<f32>,
}

/// Calls `f` on each part of `a`'s spans not covered by `b`'s (both sorted and disjoint).
fn uncovered(a: &[Run], b: &[Run], mut f: impl FnMut(std::ops::Range<usize>)) {
    let mut rest = b.iter().peekable();
    for run in a {
        let mut from = run.span().start;
        let end = run.span().end;
        while from < end {
            // Skip `b`'s spans that end before `from`.
            while rest.peek().is_some_and(|c| c.span().end <= from) {
                rest.next();
            }
            match rest.peek().map(|c| c.span()) {
                Some(c) if c.start < end => {
                    if c.start > from {
                        f(from..c.start);
                    }
                    from = c.end;
                }
                _ => {
                    f(from..end);
                    from = end;
                }
            }
        }
    }
}

impl Plane {
    fn new(ni: usize, rows: usize) -> Self {
        Self {
            rows,
            envelope: Envelope::with_capacity(rows + 2),
            open_since: vec![0; ni],
            column_runs: Vec::new(),
            transposed: vec![0.0; ni * rows],
        }
    }

    /// Transforms the plane whose row `r` has the runs `row(r)`, reading values through `value`, along its
    /// columns; leaves `finish`ed results in `transposed`.
    ///
    /// A column's run opens where a row covers it and the row before does not, and closes where the next
    /// row leaves it uncovered: comparing neighbouring rows' runs finds both, so only lumen voxels are
    /// touched. Rows are read (and later written) whole, where memory is contiguous, and each column run,
    /// contiguous in the transposed copy, goes through the lower envelope on its own: nothing beyond its
    /// two walls can be nearer. The plane's first and last rows are margin, so every run closes.
    fn transform<'r>(
        &mut self,
        row: impl Fn(usize) -> &'r [Run],
        value: impl Fn(usize) -> f32,
        h2: f64,
        finish: impl Fn(f32) -> f32,
    ) {
        let rows = self.rows;
        self.column_runs.clear();
        let mut previous: &[Run] = &[];
        for r in 0..rows {
            let current = row(r);
            for run in current {
                for (i, v) in run.span().zip(run.values()) {
                    self.transposed[i * rows + r] = value(v);
                }
            }
            let (open_since, column_runs) = (&mut self.open_since, &mut self.column_runs);
            uncovered(current, previous, |opened| opened.for_each(|i| open_since[i] = r as u32));
            uncovered(previous, current, |closed| {
                column_runs.extend(closed.map(|i| (i as u32, open_since[i], r as u32)));
            });
            previous = current;
        }
        for &(i, first, end) in &self.column_runs {
            let column = &mut self.transposed[i as usize * rows..][first as usize..end as usize];
            // The run between its two walls (0).
            let samples = std::iter::once(0.0).chain(column.iter().copied()).chain(std::iter::once(0.0));
            self.envelope.transform(samples, h2);
            for (q, d) in column.iter_mut().enumerate() {
                *d = finish(self.envelope.value_at(q + 1));
            }
        }
    }

    fn result(&self, r: usize, i: usize) -> f32 {
        self.transposed[i * self.rows + r]
    }
}

/// The second pass, along `j`: each slice `k` is a plane with rows along `j`, and owns its values.
pub(crate) fn along_j(lumen: &mut LumenRows, h2: f64) {
    let (layout, slices) = lumen.slices_mut();
    let [ni, nj, _] = layout.dims();
    slices.into_par_iter().enumerate().for_each_init(
        || Plane::new(ni, nj),
        |plane, (k, (start, values))| {
            plane.transform(|j| layout.row(j, k), |v| values[v - start], h2, |d| d);
            for j in 0..nj {
                for run in layout.row(j, k) {
                    for (i, v) in run.span().zip(run.values()) {
                        values[v - start] = plane.result(j, i);
                    }
                }
            }
        },
    );
}

/// The last pass, along `k`, with `finish` (the square root) applied: each `j` is a plane with rows along
/// `k`. A plane's rows lie in every slice, so planes write their results to buffers of their own, copied
/// back slice by slice. Returns the lumen voxels and the offset `(k · nj + j) · ni + i` of the largest
/// value (the first on ties), independent of the thread count.
pub(crate) fn along_k(lumen: &mut LumenRows, h2: f64, finish: impl Fn(f32) -> f32 + Sync) -> MaxStats {
    let shared = &*lumen;
    let layout = shared.layout();
    let [ni, nj, nk] = layout.dims();
    let planes: Vec<(Vec<f32>, Vec<usize>, MaxStats)> = (0..nj)
        .into_par_iter()
        .map_init(
            || Plane::new(ni, nk),
            |plane, j| {
                plane.transform(|k| layout.row(j, k), |v| shared.values()[v], h2, &finish);
                // The plane's results in slice order, row (j, k) from `starts[k]` on.
                let (mut out, mut starts) = (Vec::new(), Vec::with_capacity(nk + 1));
                let mut stats = MaxStats::EMPTY;
                for k in 0..nk {
                    starts.push(out.len());
                    for run in layout.row(j, k) {
                        for i in run.span() {
                            let d = plane.result(k, i);
                            out.push(d);
                            stats.add(d, (k * nj + j) * ni + i);
                        }
                    }
                }
                starts.push(out.len());
                (out, starts, stats)
            },
        )
        .collect();
    let stats = planes.iter().fold(MaxStats::EMPTY, |a, p| MaxStats::merge(a, p.2));
    let (layout, slices) = lumen.slices_mut();
    slices.into_par_iter().enumerate().for_each(|(k, (start, values))| {
        for (j, (out, starts, _)) in planes.iter().enumerate() {
            let row = layout.row_values(j, k);
            if !row.is_empty() {
                values[row.start - start..row.end - start].copy_from_slice(&out[starts[k]..starts[k + 1]]);
            }
        }
    });
    stats
}

/// A count and the largest value with its offset.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MaxStats {
    pub(crate) count: u64,
    pub(crate) max: f32,
    pub(crate) offset: usize,
}

impl MaxStats {
    const EMPTY: Self = Self { count: 0, max: 0.0, offset: usize::MAX };

    fn add(&mut self, d: f32, offset: usize) {
        self.count += 1;
        if d > self.max || (d == self.max && offset < self.offset) {
            self.max = d;
            self.offset = offset;
        }
    }

    /// Associative and commutative (a sum; the larger value, the smaller offset on ties).
    fn merge(a: Self, b: Self) -> Self {
        let mut out = a;
        out.count += b.count;
        if b.max > a.max || (b.max == a.max && b.offset < a.offset) {
            out.max = b.max;
            out.offset = b.offset;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uncovered_parts_of_runs() {
        let run = |first, end| Run { first, end, value: 0 };
        let mut got = Vec::new();
        uncovered(&[run(0, 10), run(12, 15)], &[run(2, 4), run(6, 13)], |r| got.push(r));
        assert_eq!(got, vec![0..2, 4..6, 13..15]);
        got.clear();
        uncovered(&[run(3, 5)], &[], |r| got.push(r));
        uncovered(&[], &[run(3, 5)], |r| got.push(r));
        uncovered(&[run(3, 5)], &[run(0, 9)], |r| got.push(r));
        assert_eq!(got, vec![3..5]);
    }
}
