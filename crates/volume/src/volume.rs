//! `Volume<T>`: a 3D voxel grid that never travels without its physical geometry.

use glam::DVec3;
use ndarray::{Array3, ArrayView3, ArrayViewMut3};

use crate::Geometry;

/// A voxel grid plus where it sits in the patient.
///
/// The array is indexed `[k, j, i]` (slice, row, column) in standard (C) order, so `i` runs fastest in
/// memory, as in NIfTI, NRRD and DICOM pixel data. Everything that takes or returns an index triple as
/// `[usize; 3]` or [`DVec3`] means `(i, j, k)`; only the raw ndarray uses `[k, j, i]`.
///
/// The fields are private so the shape and the geometry can only change together: a transform gives back a
/// new `Volume` with the same geometry (or one it states), never a bare array.
#[derive(Clone, Debug, PartialEq)]
pub struct Volume<T> {
    data: Array3<T>,
    geometry: Geometry,
}

/// A voxel grid that cannot be a volume.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ShapeError {
    /// One of the dimensions is zero.
    #[error("volume has an empty dimension: {0:?} voxels (i, j, k)")]
    Empty([usize; 3]),
    /// The array handed in does not have the shape the caller said.
    #[error("array of {actual} voxels does not fill a grid of {dims:?} (i, j, k)")]
    Mismatch {
        /// Dimensions `(i, j, k)` asked for.
        dims: [usize; 3],
        /// Elements supplied.
        actual: usize,
    },
}

impl<T: Clone> Volume<T> {
    /// Wraps an array indexed `[k, j, i]`. Every dimension must be at least 1.
    pub fn new(data: Array3<T>, geometry: Geometry) -> Result<Self, ShapeError> {
        let (nk, nj, ni) = data.dim();
        if ni == 0 || nj == 0 || nk == 0 {
            return Err(ShapeError::Empty([ni, nj, nk]));
        }
        // Standard layout is what readers, writers and the run-length scans assume.
        let data = if data.is_standard_layout() { data } else { data.as_standard_layout().into_owned() };
        Ok(Self { data, geometry })
    }

    /// Builds a volume from voxels listed with `i` fastest, then `j`, then `k`.
    pub fn from_vec(dims: [usize; 3], voxels: Vec<T>, geometry: Geometry) -> Result<Self, ShapeError> {
        let [ni, nj, nk] = dims;
        let actual = voxels.len();
        let data = Array3::from_shape_vec((nk, nj, ni), voxels)
            .map_err(|_| ShapeError::Mismatch { dims, actual })?;
        Self::new(data, geometry)
    }

    /// Evaluates `f(i, j, k)` at every voxel.
    pub fn from_fn(
        dims: [usize; 3],
        geometry: Geometry,
        mut f: impl FnMut([usize; 3]) -> T,
    ) -> Result<Self, ShapeError> {
        let [ni, nj, nk] = dims;
        Self::new(Array3::from_shape_fn((nk, nj, ni), |(k, j, i)| f([i, j, k])), geometry)
    }

    /// The placement in physical space.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// Dimensions `(ni, nj, nk)`.
    pub fn dims(&self) -> [usize; 3] {
        let (nk, nj, ni) = self.data.dim();
        [ni, nj, nk]
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Always false: a volume has at least one voxel. Here so `len` has its usual partner.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The voxels, indexed `[k, j, i]`.
    pub fn data(&self) -> ArrayView3<'_, T> {
        self.data.view()
    }

    /// The voxels for writing in place, indexed `[k, j, i]`; the shape cannot change through it.
    pub fn data_mut(&mut self) -> ArrayViewMut3<'_, T> {
        self.data.view_mut()
    }

    /// The voxels in memory order (`i` fastest).
    pub fn as_slice(&self) -> &[T] {
        self.data.as_slice().expect("Volume keeps standard layout")
    }

    /// The voxels in memory order, for writing in place.
    pub fn as_slice_mut(&mut self) -> &mut [T] {
        self.data.as_slice_mut().expect("Volume keeps standard layout")
    }

    /// The voxel at `(i, j, k)`, if inside.
    pub fn get(&self, [i, j, k]: [usize; 3]) -> Option<&T> {
        self.data.get((k, j, i))
    }

    /// Offset of `(i, j, k)` in [`Self::as_slice`]; the caller guarantees it is inside.
    pub fn linear_index(&self, [i, j, k]: [usize; 3]) -> usize {
        let [ni, nj, _] = self.dims();
        (k * nj + j) * ni + i
    }

    /// `(i, j, k)` of an offset in [`Self::as_slice`].
    pub fn index_of_linear(&self, offset: usize) -> [usize; 3] {
        let [ni, nj, _] = self.dims();
        [offset % ni, (offset / ni) % nj, offset / (ni * nj)]
    }

    /// Physical position of a voxel centre, mm.
    pub fn voxel_to_physical(&self, [i, j, k]: [usize; 3]) -> DVec3 {
        self.geometry.index_to_physical(DVec3::new(i as f64, j as f64, k as f64))
    }

    /// The voxel whose centre is nearest to a physical point, or `None` if the point lies outside the grid.
    pub fn physical_to_voxel(&self, p: DVec3) -> Option<[usize; 3]> {
        let ijk = self.geometry.physical_to_index(p).round();
        let dims = self.dims();
        let inside = (0..3).all(|a| ijk[a] >= 0.0 && ijk[a] < dims[a] as f64);
        inside.then_some([ijk.x as usize, ijk.y as usize, ijk.z as usize])
    }

    /// A new volume on the same grid, one voxel at a time.
    pub fn map<U: Clone>(&self, f: impl FnMut(&T) -> U) -> Volume<U> {
        Volume { data: self.data.map(f), geometry: self.geometry }
    }

    /// A new volume on the same grid, built from a whole array of the same shape.
    pub fn with_data<U: Clone>(&self, data: Array3<U>) -> Result<Volume<U>, ShapeError> {
        if data.dim() != self.data.dim() {
            return Err(ShapeError::Mismatch { dims: self.dims(), actual: data.len() });
        }
        Volume::new(data, self.geometry)
    }

    /// Takes the volume apart; the caller now carries the geometry.
    pub fn into_parts(self) -> (Array3<T>, Geometry) {
        (self.data, self.geometry)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use glam::DMat3;

    fn grid() -> Geometry {
        Geometry::new(DVec3::new(10.0, -5.0, 2.0), DVec3::new(0.5, 1.0, 2.0), DMat3::from_rotation_z(0.5))
            .unwrap()
    }

    #[test]
    fn index_order_is_i_fastest() {
        let v = Volume::from_fn([4, 3, 2], grid(), |[i, j, k]| i + 10 * j + 100 * k).unwrap();
        assert_eq!(v.dims(), [4, 3, 2]);
        assert_eq!(&v.as_slice()[..5], &[0, 1, 2, 3, 10]);
        assert_eq!(v.get([3, 2, 1]), Some(&123));
        assert_eq!(v.linear_index([3, 2, 1]), 23);
        assert_eq!(v.index_of_linear(23), [3, 2, 1]);
        assert_eq!(v.get([4, 0, 0]), None);
    }

    #[test]
    fn physical_voxel_round_trip_and_outside() {
        let v = Volume::from_fn([4, 3, 2], grid(), |_| 0u8).unwrap();
        let p = v.voxel_to_physical([2, 1, 1]);
        assert_eq!(v.physical_to_voxel(p), Some([2, 1, 1]));
        assert_eq!(v.physical_to_voxel(p + DVec3::new(0.0, 0.0, 100.0)), None);
    }

    #[test]
    fn map_keeps_geometry_and_shape_checks() {
        let v = Volume::from_fn([4, 3, 2], grid(), |[i, ..]| i as i16).unwrap();
        let m = v.map(|&x| x > 1);
        assert_eq!(m.geometry(), v.geometry());
        assert_eq!(m.dims(), v.dims());
        assert!(v.with_data(Array3::<u8>::zeros((1, 1, 1))).is_err());
        assert!(Volume::from_vec([2, 2, 2], vec![0u8; 7], grid()).is_err());
        assert!(matches!(Volume::from_vec([0, 2, 2], Vec::<u8>::new(), grid()), Err(ShapeError::Empty(_))));
    }
}
