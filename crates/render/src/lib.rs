//! `flyover-render`: CPU ray casting of the colon surface — ID buffers, shaded frames, fly-over composition.
//!
//! Consumes: a [`flyover_mesh::SurfaceMesh`] (the whole lumen surface for a fly-through, or one half for a
//! fly-over), made once into a [`Scene`] (obvhs's compressed 8-wide BVH; a half cast at only a few pixels
//! can instead be made on the whole surface's tree, [`SceneBuilder::build_part`]), and pinhole [`View`]s (one per
//! camera frame; [`views_of`] makes them from `flyover-camera`'s frames at an image size). Produces, per
//! view: an [`IdBuffer`] ([`cast`]: per pixel the mesh triangle id its primary ray
//! hits first, the distance in mm and whether the hit is front-facing; [`cast_within`] stops the rays at a
//! far plane, [`cast_pixel`] gives one pixel's answer alone, [`cast_wanted`] the answers at a chosen few
//! pixels, each ray only as deep as asked, as coverage needs them) and a shaded [`Image`] ([`shade`] /
//! [`render`]: headlight Phong, optionally coloured per triangle by ring, half or coverage), with
//! [`RenderStats`] (rays cast, seconds, rays per second). [`side_by_side`] composes the two halves of a
//! fly-over as the paper's Fig. 5; [`write_png`], [`write_png_frames`] and [`write_gif`] write frames and
//! animations, [`write_views_json`] the cameras for the Embree peer; [`summary`] describes an ID buffer.
//!
//! Rays go through pixel centres as `peers.py rays` generates them (see [`View::ray_direction`]), so
//! throughput is compared with Embree on the same rays. Camera rays are cast in packets of 8 × 8 pixels
//! that share culling and triangle set-up; every ray still gets exactly the answer that the one-ray query
//! [`Scene::first_hit`] gives for it (the nearest hit, ties broken by BVH slot), and the output is the same
//! on any number of threads. Single rays can also be cut short: [`Scene::first_hit_within`] looks no
//! farther than a distance, [`Scene::occluded`] only asks whether anything lies that near
//! ([`Scene::occluder`] names a triangle that does, and [`Scene::walk_to_occluder`] proves it by a walk
//! across the mesh).
//!
//! ```
//! use flyover_mesh::{extract_surface, MeshParams};
//! use flyover_render::{render, side_by_side, summary, write_png_to, Scene, ShadeParams, View};
//! use flyover_volume::{segment, Geometry, SegmentParams, Volume};
//! use glam::DVec3;
//!
//! // An air ball of radius 8 mm in soft tissue; its inner surface is the scene.
//! let centre = DVec3::splat(12.0);
//! let scan = Volume::from_fn([25, 25, 25], Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE)?, |[i, j, k]| {
//!     let r = (DVec3::new(i as f64, j as f64, k as f64) - centre).length();
//!     (-1000.0 + 1000.0 * (r - 7.5).clamp(0.0, 1.0)) as i16
//! })?;
//! let mesh = extract_surface(&scan, &segment(&scan, &SegmentParams::default())?, &MeshParams::default())?;
//! let scene = Scene::new(&mesh)?;
//!
//! // A camera at the centre sees the wall 8 mm away in every pixel, always from the lumen side.
//! let view = View::new(centre, DVec3::Z, DVec3::Y, 90.0, 32, 24)?;
//! let frame = render(&scene, &view, &ShadeParams::default(), None)?;
//! assert!(frame.ids.hits().all(|h| h.is_some_and(|h| h.front_facing && (h.depth_mm - 8.0).abs() < 0.5)));
//! assert!(summary(&frame.ids).contains("hits = 768"));
//! assert_eq!(frame.stats.rays, 768);
//!
//! // Two views side by side, as a fly-over frame shows its two halves, encoded as PNG.
//! let both = side_by_side(&frame.image, &frame.image);
//! assert_eq!(both.dimensions(), (64, 24));
//! let mut png = Vec::new();
//! write_png_to(&mut png, &both)?;
//! assert!(png.starts_with(b"\x89PNG"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod cast;
mod collapse;
mod compose;
mod error;
mod export;
mod frames;
mod kernel;
mod packet;
mod scene;
mod shade;
mod stats;
mod summary;
mod view;

pub use cast::{Hit, IdBuffer, NO_HIT, cast, cast_pixel, cast_views, cast_wanted, cast_within};
pub use compose::{Image, image_from_rgb, side_by_side};
pub use error::RenderError;
pub use export::{
    ExportError, write_gif, write_gif_to, write_png, write_png_frames, write_png_to, write_views_json,
};
pub use frames::{view_of, views_of};
pub use scene::{Scene, SceneBuilder};
pub use shade::{Rendering, ShadeParams, render, shade};
pub use stats::RenderStats;
pub use summary::summary;
pub use view::{MAX_VIEW_SIDE, PixelRays, View, ViewError};
