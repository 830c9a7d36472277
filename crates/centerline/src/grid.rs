//! `MarchGrid`: the lattice the fronts run on, the distance field's own voxels or blocks of them.
//!
//! A clinical scan's voxels (0.7 mm) are far finer than a centerline needs before its sub-voxel
//! refinement, and the fronts' cost grows with the voxel count, so they may run on blocks of `f_a` voxels
//! per axis. A block is lumen only when every voxel in it is, with the smallest `D` of them: two blocks that
//! touch then join through lumen voxels alone, so the coarse lumen never bridges a wall, and the straight
//! line between two touching block centres stays inside their (all-lumen) blocks.

use flyover_volume::Geometry;
use glam::DVec3;
use rayon::prelude::*;

use crate::DistanceField;

/// One bit per voxel.
pub(crate) struct BitSet(Vec<u64>);

impl BitSet {
    pub(crate) fn new(len: usize) -> Self {
        Self(vec![0; len.div_ceil(64)])
    }

    /// Bits where `values` is positive.
    fn positive(values: &[f32]) -> Self {
        Self(
            values
                .par_chunks(64)
                .map(|chunk| chunk.iter().enumerate().fold(0u64, |w, (b, &d)| w | u64::from(d > 0.0) << b))
                .collect(),
        )
    }

    pub(crate) fn get(&self, i: usize) -> bool {
        self.0[i / 64] >> (i % 64) & 1 == 1
    }

    pub(crate) fn set(&mut self, i: usize) {
        self.0[i / 64] |= 1 << (i % 64);
    }
}

/// Blocks per axis of `factor` voxels each over a grid of `fine` voxels (a partial block at the end).
pub(crate) fn block_dims(fine: [usize; 3], factor: [usize; 3]) -> [usize; 3] {
    std::array::from_fn(|a| fine[a].div_ceil(factor[a]))
}

/// Lumen voxels (or blocks) as a graph: linear offsets, face-neighbour strides, spacing, `D`.
pub(crate) struct MarchGrid<'a> {
    field: &'a DistanceField,
    factor: [usize; 3],
    dims: [usize; 3],
    geometry: Geometry,
    pub(crate) distance: Vec<f32>,
    /// `D > 0`, one bit a voxel: the searches test it far more often than they read `D`, and the bits of a
    /// whole colon fit in cache.
    lumen: BitSet,
    lumen_voxels: u64,
    max_voxel: usize,
    /// Offset between face neighbours along `i`, `j`, `k`.
    pub(crate) strides: [usize; 3],
    pub(crate) spacing: [f64; 3],
}

impl<'a> MarchGrid<'a> {
    /// Blocks of `factor` voxels per axis (`[1, 1, 1]`: the field's own voxels).
    pub(crate) fn new(field: &'a DistanceField, factor: [usize; 3]) -> Self {
        let fine = field.dims();
        let dims = block_dims(fine, factor);
        let distance =
            if factor == [1, 1, 1] { field.dense_values() } else { block_minima(field, factor, dims) };
        let lumen = BitSet::positive(&distance);
        let lumen_voxels = lumen.0.iter().map(|w| u64::from(w.count_ones())).sum();
        let g = field.geometry();
        // Block centres: fine index f·B + (f - 1)/2 along each axis.
        let half = DVec3::from_array(factor.map(|f| (f as f64 - 1.0) / 2.0));
        let spacing = g.spacing() * DVec3::from_array(factor.map(|f| f as f64));
        let geometry = Geometry::new(g.index_to_physical(half), spacing, g.direction())
            .expect("scaling a valid spacing by whole factors keeps it valid");
        let max_voxel = if factor == [1, 1, 1] {
            let [i, j, k] = field.max_voxel();
            (k * fine[1] + j) * fine[0] + i
        } else {
            // The first largest, scanning in memory order.
            distance.iter().enumerate().fold((0.0f32, 0), |b, (o, &d)| if d > b.0 { (d, o) } else { b }).1
        };
        Self {
            field,
            factor,
            dims,
            geometry,
            distance,
            lumen,
            lumen_voxels,
            max_voxel,
            strides: [1, dims[0], dims[0] * dims[1]],
            spacing: spacing.to_array(),
        }
    }

    /// Voxels per block along `i`, `j`, `k`.
    pub(crate) fn factor(&self) -> [usize; 3] {
        self.factor
    }

    pub(crate) fn len(&self) -> usize {
        self.distance.len()
    }

    pub(crate) fn lumen_voxels(&self) -> u64 {
        self.lumen_voxels
    }

    pub(crate) fn is_lumen(&self, offset: usize) -> bool {
        self.lumen.get(offset)
    }

    /// The six face neighbours of a lumen voxel. Lumen voxels never lie on the grid's border (the field's
    /// margin is wall, and so is every block holding it), so all six exist.
    pub(crate) fn face_neighbours(&self, offset: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..3).flat_map(move |axis| {
            let s = self.strides[axis];
            [(offset - s, axis), (offset + s, axis)]
        })
    }

    /// `(i, j, k)` of an offset.
    pub(crate) fn voxel(&self, offset: usize) -> [usize; 3] {
        let [ni, nj, _] = self.dims;
        [offset % ni, (offset / ni) % nj, offset / (ni * nj)]
    }

    fn offset(&self, [i, j, k]: [usize; 3]) -> usize {
        (k * self.dims[1] + j) * self.dims[0] + i
    }

    /// Centre of a voxel (block), mm.
    pub(crate) fn voxel_to_mm(&self, offset: usize) -> DVec3 {
        let [i, j, k] = self.voxel(offset);
        self.geometry.index_to_physical(DVec3::new(i as f64, j as f64, k as f64))
    }

    /// The lumen voxel (block) holding the field's lumen voxel nearest to `p`, if both are lumen.
    pub(crate) fn lumen_voxel_at_mm(&self, p: DVec3) -> Option<usize> {
        let fine = self.field.lumen_voxel_at_mm(p)?;
        let offset = self.offset(std::array::from_fn(|a| fine[a] / self.factor[a]));
        self.is_lumen(offset).then_some(offset)
    }

    /// The lumen voxel farthest from the wall (the first on ties).
    pub(crate) fn max_voxel(&self) -> usize {
        self.max_voxel
    }

    /// The largest `D` on the grid, mm.
    pub(crate) fn max_distance_mm(&self) -> f64 {
        f64::from(self.distance[self.max_voxel()])
    }
}

/// Each block's smallest `D`, or 0 when any of its voxels is wall or lies beyond the field. Visits only
/// the lumen's runs: a block is lumen when all of its voxels were seen.
fn block_minima(field: &DistanceField, factor: [usize; 3], dims: [usize; 3]) -> Vec<f32> {
    let fine = field.dims();
    let (layout, values) = (field.layout(), field.lumen_values());
    let [ni, nj, _] = dims;
    let full = (factor[0] * factor[1] * factor[2]) as u32;
    let mut out = vec![0.0f32; dims.iter().product()];
    out.par_chunks_mut(ni * nj).enumerate().for_each_init(
        || (Vec::new(), Vec::new()),
        |(seen, min): &mut (Vec<u32>, Vec<f32>), (bk, slice)| {
            seen.clear();
            seen.resize(ni * nj, 0);
            min.clear();
            min.resize(ni * nj, f32::INFINITY);
            for k in bk * factor[2]..((bk + 1) * factor[2]).min(fine[2]) {
                for j in 0..fine[1] {
                    for run in layout.row(j, k) {
                        for (i, v) in run.span().zip(run.values()) {
                            let cell = (j / factor[1]) * ni + i / factor[0];
                            seen[cell] += 1;
                            min[cell] = min[cell].min(values[v]);
                        }
                    }
                }
            }
            for ((cell, &n), &d) in slice.iter_mut().zip(seen.iter()).zip(min.iter()) {
                if n == full {
                    *cell = d;
                }
            }
        },
    );
    out
}
