//! `flyover-centerline`: the lumen's distance field and its centerline, rectum to caecum, with `D(p)`.
//!
//! Consumes: a [`flyover_volume::LumenMask`] (one connected air component; `LumenMask` keeps the largest
//! of the mask it was built from and lists the others in its stats, so disconnected pieces never reach
//! this stage).
//! Produces: [`DistanceField`] (exact Euclidean distance to the wall, mm, on the lumen's bounding box) via
//! [`distance_field`], and [`Centerline`] (equally spaced points with tangent, arc length, distance to the
//! wall and 1 cm segment label) via [`extract_centerline`]; [`PointIndex`], the nearest centerline point
//! to a place or to each of many (rings' labels, coverage's arc positions). Exports: [`save_csv`],
//! [`save_markups`] (3D Slicer curve); golden-file text: [`summary`], [`distance_summary`]; accuracy:
//! [`error_vs_truth`].
//!
//! ```
//! use flyover_centerline::{distance_field, extract_centerline, CenterlineParams};
//! use flyover_volume::{Connectivity, Geometry, LumenMask, Volume};
//! use glam::DVec3;
//!
//! // A straight tube of radius 4 mm along z, 60 mm long, with rounded (hemispherical) ends.
//! let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE)?;
//! let axis = |z: f64| DVec3::new(12.0, 12.0, z.clamp(14.0, 66.0));
//! let mask = Volume::from_fn([25, 25, 80], geometry, |[i, j, k]| {
//!     let p = DVec3::new(i as f64, j as f64, k as f64);
//!     u8::from(p.distance(axis(p.z)) < 4.0)
//! })?;
//! let lumen = LumenMask::from_mask(&mask, Connectivity::Six)?;
//!
//! let field = distance_field(&lumen)?;
//! let centerline = extract_centerline(&field, &CenterlineParams::default())?;
//!
//! // Rectum (lower z) first; the end caps are trimmed to about their centres at z = 14 and z = 66.
//! assert!(centerline.rectum_mm().z < centerline.caecum_mm().z);
//! assert!((centerline.length_mm() - 52.0).abs() < 3.0);
//! for p in centerline.points() {
//!     assert!(p.position_mm.truncate().distance(DVec3::new(12.0, 12.0, 0.0).truncate()) < 0.5);
//!     assert!(p.tangent.z > 0.9);
//! }
//! assert_eq!(centerline.points()[25].segment, 2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod cells;
mod centerline;
mod curve;
mod distance;
mod edt;
mod error;
mod export;
mod grid;
mod march;
mod nearest;
mod passes;
mod path;
mod radix;
mod report;
mod sparse;

pub use centerline::{
    Centerline, CenterlineParams, CenterlinePoint, Endpoints, extract_centerline, march_grid_dims,
};
pub use distance::{DistanceField, distance_field};
pub use error::CenterlineError;
pub use export::{
    CSV_HEADER, MARKUPS_CONTROL_POINT_SPACING_MM, MARKUPS_SCHEMA, save_csv, save_markups, write_csv,
    write_markups,
};
pub use nearest::{Found, PointIndex};
pub use report::{TruthComparison, distance_summary, error_vs_truth, summary};
