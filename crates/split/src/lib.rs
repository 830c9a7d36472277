//! `flyover-split`: the ringed colon surface cut into exactly two halves along the centerline.
//!
//! Consumes: the lumen surface ([`flyover_mesh::SurfaceMesh`]), its centerline
//! ([`flyover_centerline::Centerline`]) and the rings ([`flyover_rings::Rings`], a segment per triangle).
//! Produces: [`Halves`] via [`split`]: the normals along the centerline (Eq. 4, then aligned by Eq. 5 into a
//! rotation-minimising frame by double reflection), one cutting plane per ring (Eq. 3, through the ring's
//! first centerline point, containing its normal and the chord to the next ring), and the two half
//! surfaces, each a welded mesh whose triangles remember their input triangle. Triangles straddling their
//! ring's plane are clipped exactly along it ([`SplitMode::Clip`]) or given whole to their centroid's side
//! ([`SplitMode::Centroid`]). Half 1 lies on the side of `t × n`, the fly-over camera's first look
//! direction. Also: [`stats`] for `report.json`, [`summary`] for golden files, [`write_halves_glb`] (the
//! paper's Fig. 3d).
//!
//! ```
//! use flyover_centerline::{distance_field, extract_centerline, CenterlineParams};
//! use flyover_mesh::{extract_surface, MeshParams};
//! use flyover_rings::{assign_rings, RingParams};
//! use flyover_split::{split, SplitParams};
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
//! let rings = assign_rings(&mesh, &centerline, &field, &RingParams::default())?;
//!
//! let halves = split(&mesh, &centerline, &rings, &SplitParams::default())?;
//! // Every bit of the surface is in exactly one half, and the halves are about equal.
//! let whole: f64 = (0..mesh.triangle_count()).map(|t| mesh.face_area_vector(t).length() / 2.0).sum();
//! let [a, b] = halves.areas_mm2();
//! assert!(((a + b) / whole - 1.0).abs() < 1e-6);
//! assert!((a / (a + b) - 0.5).abs() < 0.05);
//! assert_eq!(halves.pieces(), [1, 1]);
//! // Aligned normals turn smoothly along the straight tube.
//! assert!(halves.max_normal_turn_deg().1 < 5.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod cut;
mod export;
mod frames;
mod halves;
mod report;

pub use export::{HALF_COLORS, write_halves_glb, write_halves_glb_to};
pub use halves::{Cut, CutPlane, Half, Halves, SplitError, SplitMode, SplitParams, split};
pub use report::{NormalTurn, SplitStats, stats, summary};
