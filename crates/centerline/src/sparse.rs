//! `LumenRows`: one value per lumen voxel, stored run by run along `i`, row by row.
//!
//! The lumen is a few per cent of its own bounding box, and a dense box of `f32` costs more in fresh
//! pages than the whole transform does in arithmetic; runs along `i` (the memory order) keep each row's
//! values contiguous and every lookup a short search within one row.

use std::ops::Range;

/// A run of lumen `first..end` along `i` in one row; its values start at `value` in [`LumenRows`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Run {
    pub(crate) first: u32,
    pub(crate) end: u32,
    pub(crate) value: u32,
}

impl Run {
    pub(crate) fn span(&self) -> Range<usize> {
        self.first as usize..self.end as usize
    }

    pub(crate) fn values(&self) -> Range<usize> {
        self.value as usize..(self.value + self.end - self.first) as usize
    }
}

/// One slice's rows, as built in parallel: runs per row, runs (values counted from the slice's first) and
/// values.
pub(crate) struct SliceRows {
    pub(crate) counts: Vec<usize>,
    pub(crate) runs: Vec<Run>,
    pub(crate) values: Vec<f32>,
}

/// Where the lumen is in a grid of `dims` (`i`, `j`, `k`): its runs, row by row.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct RowLayout {
    dims: [usize; 3],
    /// The runs of row `r = k · nj + j` are `runs[row_start[r]..row_start[r + 1]]`, in order of `i`, their
    /// values in order too, so each row's values are contiguous.
    row_start: Vec<usize>,
    runs: Vec<Run>,
}

impl RowLayout {
    pub(crate) fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The runs of row `(j, k)`.
    pub(crate) fn row(&self, j: usize, k: usize) -> &[Run] {
        let r = k * self.dims[1] + j;
        &self.runs[self.row_start[r]..self.row_start[r + 1]]
    }

    /// The values of row `(j, k)`, as a range of indices.
    pub(crate) fn row_values(&self, j: usize, k: usize) -> Range<usize> {
        let row = self.row(j, k);
        match (row.first(), row.last()) {
            (Some(first), Some(last)) => first.value as usize..last.values().end,
            _ => 0..0,
        }
    }

    /// Where the values of slice `k` end.
    fn slice_end(&self, k: usize) -> usize {
        self.runs[..self.row_start[(k + 1) * self.dims[1]]].last().map_or(0, |r| r.values().end)
    }
}

/// Values on the lumen voxels of a grid; everything else reads 0.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LumenRows {
    layout: RowLayout,
    values: Vec<f32>,
}

impl LumenRows {
    /// Joins slices `k = 0, 1, …` (all of them, in order).
    pub(crate) fn from_slices(dims: [usize; 3], slices: Vec<SliceRows>) -> Self {
        let mut row_start = Vec::with_capacity(dims[1] * dims[2] + 1);
        row_start.push(0);
        let mut runs = Vec::with_capacity(slices.iter().map(|s| s.runs.len()).sum());
        let mut values = Vec::with_capacity(slices.iter().map(|s| s.values.len()).sum());
        for slice in slices {
            for c in slice.counts {
                row_start.push(row_start[row_start.len() - 1] + c);
            }
            let base = values.len() as u32;
            runs.extend(slice.runs.iter().map(|r| Run { value: r.value + base, ..*r }));
            values.extend(slice.values);
        }
        Self { layout: RowLayout { dims, row_start, runs }, values }
    }

    pub(crate) fn layout(&self) -> &RowLayout {
        &self.layout
    }

    /// The value at `(i, j, k)`: 0 off the lumen, including outside the grid.
    pub(crate) fn get(&self, [i, j, k]: [usize; 3]) -> f32 {
        let dims = self.layout.dims;
        if j >= dims[1] || k >= dims[2] {
            return 0.0;
        }
        let row = self.layout.row(j, k);
        let at = row.partition_point(|r| (r.end as usize) <= i);
        match row.get(at) {
            Some(r) if r.first as usize <= i => self.values[r.value as usize + i - r.first as usize],
            _ => 0.0,
        }
    }

    /// Every value, row after row.
    pub(crate) fn values(&self) -> &[f32] {
        &self.values
    }

    /// The layout, and the values of each slice `k` as a separate mutable chunk with the index of its first
    /// value: slices can then be written in parallel.
    pub(crate) fn slices_mut(&mut self) -> (&RowLayout, Vec<(usize, &mut [f32])>) {
        let layout = &self.layout;
        let mut out = Vec::with_capacity(layout.dims[2]);
        let mut rest: &mut [f32] = &mut self.values;
        let mut start = 0;
        for k in 0..layout.dims[2] {
            let end = layout.slice_end(k);
            let (chunk, tail) = std::mem::take(&mut rest).split_at_mut(end - start);
            out.push((start, chunk));
            rest = tail;
            start = end;
        }
        (layout, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookups_and_slices() {
        // 6 × 2 × 2: row (0, 0) has runs 1..3 and 4..5, row (1, 1) has 0..2.
        let slices = vec![
            SliceRows {
                counts: vec![2, 0],
                runs: vec![Run { first: 1, end: 3, value: 0 }, Run { first: 4, end: 5, value: 2 }],
                values: vec![1.0, 2.0, 3.0],
            },
            SliceRows {
                counts: vec![0, 1],
                runs: vec![Run { first: 0, end: 2, value: 0 }],
                values: vec![4.0, 5.0],
            },
        ];
        let mut rows = LumenRows::from_slices([6, 2, 2], slices);
        let got: Vec<f32> = (0..6).map(|i| rows.get([i, 0, 0])).collect();
        assert_eq!(got, [0.0, 1.0, 2.0, 0.0, 3.0, 0.0]);
        assert_eq!((rows.get([1, 1, 1]), rows.get([2, 1, 1]), rows.get([0, 2, 0])), (5.0, 0.0, 0.0));
        assert_eq!(rows.layout().row(1, 1), &[Run { first: 0, end: 2, value: 3 }]);
        assert_eq!(rows.layout().row_values(0, 0), 0..3);
        let (_, chunks) = rows.slices_mut();
        assert_eq!(chunks.iter().map(|(s, c)| (*s, c.len())).collect::<Vec<_>>(), [(0, 3), (3, 2)]);
    }
}
