//! `flyover-volume`: CT volumes in physical space, scan input/output, and lumen segmentation.
//!
//! Consumes: a CT scan ([`read_volume`]: a NIfTI, NRRD or MetaImage file, or a DICOM series folder; or a
//! [`Volume`] built in memory, e.g. by `flyover-phantom`).
//! Produces: [`Volume<T>`] (voxels plus [`Geometry`], mm, LPS) and [`LumenMask`] (the air lumen grown from a
//! seed, with its [`LumenStats`]), which the centerline and mesh stages take.
//!
//! ```
//! use flyover_volume::{segment, Geometry, SegmentParams, Volume};
//! use glam::DVec3;
//!
//! // A 10 mm cube of air sealed inside soft tissue, inside air: the outside air touches the border,
//! // so automatic seeding picks the sealed cube.
//! let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::splat(0.5))?;
//! let scan = Volume::from_fn([40, 40, 40], geometry, |[i, j, k]| {
//!     let body = [i, j, k].iter().all(|&x| (4..36).contains(&x));
//!     let cavity = [i, j, k].iter().all(|&x| (10..30).contains(&x));
//!     if body && !cavity { 40i16 } else { -1000 }
//! })?;
//! let lumen = segment(&scan, &SegmentParams::default())?;
//! assert_eq!(lumen.stats().voxels, 20 * 20 * 20);
//! assert!((lumen.stats().volume_ml - 1.0).abs() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod atomic;
mod dicom;
mod dicom_lengths;
mod element;
mod geometry;
mod gzip;
mod label;
mod metaimage;
mod nifti;
mod nrrd;
mod rawimage;
mod read;
mod segment;
mod summary;
mod volume;
mod voxel;

pub use atomic::{remove_stale_temporaries, write_atomically};
pub use dicom::{
    DicomError, DicomOptions, read_dicom_series, read_dicom_series_from, read_dicom_series_with,
};
pub use geometry::{Geometry, GeometryError};
pub use metaimage::{read_metaimage, read_metaimage_detached_from, read_metaimage_from, read_metaimage_with};
pub use nifti::{
    GZIP_LEVEL, MAX_VOXELS, NiftiError, NiftiTransform, ReadLimits, read_nifti, read_nifti_from,
    read_nifti_with, write_nifti, write_nifti_to,
};
pub use nrrd::{
    read_nrrd, read_nrrd_detached_from, read_nrrd_from, read_nrrd_with, write_nrrd, write_nrrd_to,
};
pub use rawimage::{MAX_HEADER_BYTES, RawImageError};
pub use read::{ReadError, ReadOptions, VolumeFormat, read_volume, read_volume_with};
pub use segment::{
    AirComponent, Connectivity, IndexBox, LumenMask, LumenStats, Seed, SegmentError, SegmentParams, segment,
};
pub use summary::{fnv1a64, geometry_summary, summary};
pub use volume::{ShapeError, Volume};
pub use voxel::Voxel;
