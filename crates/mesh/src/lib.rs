//! `flyover-mesh`: the surface of the colon lumen as a triangle mesh, by marching cubes.
//!
//! Consumes: the CT scan ([`flyover_volume::Volume<i16>`], HU) and its segmented
//! [`flyover_volume::LumenMask`]. Produces: a [`SurfaceMesh`] of the lumen's inner wall in mm (LPS), from
//! the CT intensities at an iso level (default −500 HU) with sub-voxel (linearly interpolated) vertices,
//! restricted to the lumen and its one-voxel shell so only the colon's inside comes out. Vertices are
//! welded (one per cut grid edge), the surface is closed and manifold where the lumen stays off the scan's
//! border, and normals and winding face into the lumen. [`stats`]/[`summary`] describe it, and
//! [`write_glb`], [`write_obj`] and [`write_stl`] export it (all in mm, LPS; the `.glb` root node scales
//! to glTF's metres and turns superior to glTF's +Y up, leaving the vertex data in mm).
//!
//! ```
//! use flyover_mesh::{extract_surface, stats, MeshParams};
//! use flyover_volume::{segment, Geometry, SegmentParams, Volume};
//! use glam::DVec3;
//!
//! // An air ball of radius 8 mm in soft tissue, with a one-voxel partial-volume rim.
//! let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE)?;
//! let centre = DVec3::splat(12.0);
//! let scan = Volume::from_fn([25, 25, 25], geometry, |[i, j, k]| {
//!     let r = (DVec3::new(i as f64, j as f64, k as f64) - centre).length();
//!     (-1000.0 + 1000.0 * (r - 7.5).clamp(0.0, 1.0)) as i16
//! })?;
//! let lumen = segment(&scan, &SegmentParams::default())?;
//! let mesh = extract_surface(&scan, &lumen, &MeshParams::default())?;
//! let s = stats(&mesh);
//! assert_eq!((s.boundary_edges, s.nonmanifold_edges, s.euler), (0, 0, 2));
//! let ball = 4.0 / 3.0 * std::f64::consts::PI * 8f64.powi(3);
//! assert!((s.enclosed_volume_mm3 / ball - 1.0).abs() < 0.02, "{}", s.enclosed_volume_mm3);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod cases;
mod export;
mod extract;
mod field;
mod march;
mod smooth;
mod stats;
mod surface;
#[cfg(test)]
mod testing;
mod topology;

pub use export::{
    Colors, ExportError, write_glb, write_glb_to, write_obj, write_obj_to, write_stl, write_stl_to,
};
pub use extract::{
    DroppedPieces, Extraction, HARD_TRIANGLE_LIMIT, MeshError, MeshParams, extract, extract_surface,
};
pub use stats::{MeshStats, stats, summary};
pub use surface::{MeshParts, SurfaceMesh};
pub use topology::{Adjacency, NO_NEIGHBOUR, Pieces, connected_pieces};
