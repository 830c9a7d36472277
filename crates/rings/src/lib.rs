//! `flyover-rings`: every surface triangle labelled with the 1 cm centerline segment it belongs to.
//!
//! Consumes: the lumen surface ([`flyover_mesh::SurfaceMesh`]), its centerline
//! ([`flyover_centerline::Centerline`], whose points carry the segment labels of Eq. 1) and the lumen's
//! [`flyover_centerline::DistanceField`]. Produces: [`Rings`] via [`assign_rings`]: for each triangle the
//! centerline point nearest to its centroid (Eq. 2; exact, through per-cube candidate lists over a
//! bounding-box hierarchy of the points, [`flyover_centerline::PointIndex`], instead of the paper's scan
//! over all of them) and that point's segment label, plus a table of rings (centerline points, triangles,
//! area, and whether each is one connected band).
//!
//! Where two passages of the colon come close (loops side by side in the sigmoid, the legs of a
//! flexure), the nearest point can lie in the other passage, behind the wall. The guard ([`RingParams`])
//! then gives the triangle the nearest passage that its centroid can see through the lumen, tracing
//! straight sight lines through the distance field. Also: [`stats`] for `report.json`, [`summary`] for
//! golden files, [`write_rings_glb`] (the paper's Fig. 3a) and [`ring_color`]. Ring bands are counted
//! with [`flyover_mesh::connected_pieces`] over the mesh's own adjacency.
//!
//! ```
//! use flyover_centerline::{distance_field, extract_centerline, CenterlineParams};
//! use flyover_mesh::{extract_surface, MeshParams};
//! use flyover_rings::{assign_rings, RingParams};
//! use flyover_volume::{segment, Geometry, SegmentParams, Volume};
//! use glam::DVec3;
//!
//! // A straight air tube of radius 5 mm along z with rounded ends, in soft tissue (+40 HU).
//! let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE)?;
//! let axis = |p: DVec3| DVec3::new(12.0, 12.0, p.z.clamp(12.0, 68.0));
//! let scan = Volume::from_fn([25, 25, 81], geometry, |[i, j, k]| {
//!     let p = DVec3::new(i as f64, j as f64, k as f64);
//!     (-1000.0 + 1040.0 * (p.distance(axis(p)) - 4.5).clamp(0.0, 1.0)) as i16
//! })?;
//! let lumen = segment(&scan, &SegmentParams::default())?;
//! let field = distance_field(&lumen)?;
//! let centerline = extract_centerline(&field, &CenterlineParams::default())?;
//! let mesh = extract_surface(&scan, &lumen, &MeshParams::default())?;
//!
//! let rings = assign_rings(&mesh, &centerline, &field, &RingParams::default())?;
//! // One ring per centimetre of centerline, each one band around the tube.
//! assert_eq!(rings.rings().len() as u32, centerline.segment_count());
//! assert!(rings.broken().is_empty() && rings.empty().is_empty());
//! // A middle ring's triangles lie around its stretch of the centerline.
//! let ring = &rings.rings()[2];
//! let z = |i: usize| centerline.points()[i].position_mm.z;
//! for t in (0..mesh.triangle_count()).filter(|&t| rings.labels()[t] == ring.label) {
//!     let centroid_z = mesh.corners(t).iter().map(|c| c.z).sum::<f64>() / 3.0;
//!     assert!(centroid_z > z(ring.points.start) - 1.0 && centroid_z < z(ring.points.end - 1) + 1.0);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod export;
mod passages;
mod report;
mod rings;
mod sight;

pub use export::{ring_color, write_rings_glb, write_rings_glb_to};
pub use report::{BrokenRing, RingStats, stats, summary};
pub use rings::{GuardCounts, Ring, RingParams, Rings, RingsError, assign_rings};
