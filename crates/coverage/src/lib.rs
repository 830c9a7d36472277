//! `flyover-coverage`: how much of the colon surface a navigation shows — surface visibility coverage of
//! fly-over and fly-through, the unseen surface in patches, and the share of each polyp seen.
//!
//! Consumes: the whole lumen surface ([`flyover_mesh::SurfaceMesh`]) and its centerline
//! ([`flyover_centerline::Centerline`]), prepared once into a [`Surface`]; per navigation, its [`Pass`]es —
//! the [`flyover_render::View`]s of one camera sequence and the [`flyover_render::Scene`] they are cast
//! against: the whole surface for a fly-through, or one half for each of a fly-over's two passes, with the
//! map from the half's triangles to the whole surface's. Produces: a [`Coverage`] per navigation
//! ([`measure_coverage`]) — per sample and per triangle what was seen, the coverage in percent, the unseen
//! surface as connected [`Patch`]es (edge adjacency) with area, centroid and arc position, patches of at
//! least 300 mm² flagged — combined by [`Coverage::union`] (both directions, both split orientations),
//! broken down [`Coverage::along_centerline`] and per polyp ([`Coverage::polyp`]). [`coverage_report`]
//! builds `report.json`'s `stages.coverage`; [`summary`] describes a coverage for golden files;
//! [`write_coverage_glb`] writes the surface with its unseen patches in a contrasting colour.
//!
//! # What "seen" means
//!
//! A point `p` of the surface, on a triangle with unit normal `n` (into the lumen), is *seen by a view*
//! (camera centre `c`, unit `look`, vertical field of view `φ`, `width × height` pixels) when:
//!
//! 1. **in the frustum**: `p` lies in front of the camera and projects inside the image, `0 ≤ x < width`,
//!    `0 ≤ y < height` in continuous pixel coordinates (pixel centres at `+½`, the rays of
//!    [`flyover_render::View::ray_direction`]);
//! 2. **front-facing**: `n · (c − p) > 0` — the lumen side faces the camera. Back faces never count: a
//!    wall seen from behind (through a fly-over half's cut edge, or a hole) is not mucosa inspected;
//! 3. **resolved** (the minimum projected size): one pixel covers at most
//!    [`CoverageParams::max_footprint_mm2`] (default 1 mm²) of surface at `p`, i.e.
//!    `s² z³ / (n · (c − p)) ≤ F` with `s = 2 tan(φ/2) / height` and `z = (p − c) · look` — a surface
//!    patch of `F` mm² around `p` projects to at least one pixel of that view's own resolution. A far or
//!    grazing speck does not count however bare its line of sight;
//! 4. **not occluded**: the line of sight from `c` to `p` meets no surface of the mesh the view is cast
//!    against that stands more than [`CoverageParams::occlusion_tolerance_mm`] (default 0.25 mm) in front
//!    of the plane of `p`'s triangle. Measured off that plane rather than along the ray, so that `p`'s own
//!    surface and its neighbouring triangles never hide it, however grazing the view; points of the
//!    segment stand the farther in front the nearer they are to `c`, so the first surface it meets
//!    decides.
//!
//! A point is *seen by a navigation* when at least one of its views sees it. The criterion is the same for
//! every navigation; a fly-over view is cast against its half only, so the other half neither shows nor
//! hides anything. Coverage is the seen area over the area of the whole surface.
//!
//! Area is measured on samples: triangle by triangle, `n²` stratified points (centroids of its subdivision
//! into `n²` congruent triangles, `n = ⌈√(A / a)⌉` for the target [`CoverageParams::sample_area_mm2`]
//! `a`, default 0.5 mm²), each worth `A / n²`. Both methods decide the same criterion for the same
//! samples; parts 1–3 are the same closed-form test in both, they differ in how they decide part 4:
//!
//! - [`Method::IdBuffer`] (a) uses each view's ID buffer (per pixel centre the triangle its primary
//!   ray meets first, at the view's resolution) and takes the line of sight to be the ray of the pixel `p`
//!   projects into: `p` is unoccluded when what that pixel shows stands no more than the tolerance in
//!   front of `p`'s plane (its own triangle, the surface around it, or nothing), and lies about as far
//!   from `p` as that ray meets `p`'s plane. It differs from (b) only where a pixel straddles a
//!   silhouette, by less than a pixel on either side. The buffer is cast only at the pixels the view's
//!   candidates (the samples passing 1–3 that no view measured before it saw) project into, and
//!   each such ray only as far as a hit could still decide one of them
//!   ([`flyover_render::cast_wanted`]; a ray that meets nothing so near is cast again in full): no other
//!   pixel and no farther hit can change a decision, so every decision is the one the full buffer gives
//!   (a test checks this view by view). A view down the colon has most of its pixels on surface the
//!   views before it already saw, so this casts about a tenth of its pixels. Cost: the samples of the
//!   region the view can resolve that it might resolve (they are scanned by clusters, patches of up to 32
//!   samples, and a cluster whose box and cone of normals rule out any resolved sample is passed over,
//!   which cuts the samples a view of the clinical phantom's fly-through looks at by about 60 %), plus
//!   one ray per pixel its candidates fall in (rays of a tile with many go as one packet). A candidate
//!   needs no ray when a triangle standing more than the tolerance in front of its plane lies on its
//!   pixel's ray: the pixel's first hit then stands at least as high. Each sample keeps the triangle that
//!   the last view to find it hidden saw in front of it, and a walk of a few triangles from there
//!   ([`flyover_render::Scene::walk_pixel`]) finds the occluding fold on the new pixel's ray; in the
//!   clinical phantom's fly-through, where four in five of a view's candidates are hidden, that spares
//!   about 93 % of those a ray (a test checks every decision against the full buffer). The order the
//!   views are measured in decides how many candidates there are, not what is seen: every 16th view
//!   first, then the others, each round last first, so that a sample is met first by a view likely to
//!   see it — from overhead in a fly-over, from near in a fly-through — and the views after it skip it.
//!   A worker takes the views of a round in blocks of eight consecutive ones, scanned once for all of
//!   them: each sample is followed through the block's views in order, as if they were measured one at a
//!   time, so its data and the occluders that prove it hidden are read once a block instead of once a
//!   view (a test checks that a block sees what its views see alone).
//! - [`Method::Rays`] (b) scans the samples in the region the view can resolve (its pyramid, cut at the
//!   depth beyond which nothing is resolved) and casts one occlusion ray from the camera to each that
//!   passes 1–3, only along the stretch of its line of sight that stands more than the tolerance in
//!   front of the sample's plane, stopping at the first triangle met there. Exact, and slower (a ray per
//!   sample rather than per pixel, and single rays rather than packets): the reference (a) is checked
//!   against.
//!
//! A triangle's seen share is the share of its samples seen. Unseen patches are the triangles less than
//! half seen, connected through shared edges; a patch's area is its triangles' unseen area. Arc positions
//! are those of the centerline point nearest to a triangle's (or a patch's) centroid.
//!
//! ```
//! use flyover_centerline::{Centerline, CenterlinePoint};
//! use flyover_coverage::{measure_coverage, CoverageParams, Method, Pass, Surface};
//! use flyover_mesh::{extract_surface, MeshParams};
//! use flyover_render::{Scene, View};
//! use flyover_volume::{segment, Geometry, SegmentParams, Volume};
//! use glam::DVec3;
//!
//! // An air ball of radius 8 mm in soft tissue; its inner wall is the surface.
//! let centre = DVec3::splat(12.0);
//! let scan = Volume::from_fn([25, 25, 25], Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE)?, |[i, j, k]| {
//!     let r = (DVec3::new(i as f64, j as f64, k as f64) - centre).length();
//!     (-1000.0 + 1000.0 * (r - 7.5).clamp(0.0, 1.0)) as i16
//! })?;
//! let mesh = extract_surface(&scan, &segment(&scan, &SegmentParams::default())?, &MeshParams::default())?;
//! // A two-point "centerline" through the ball gives the arc positions.
//! let point = |z: f64| CenterlinePoint {
//!     position_mm: DVec3::new(12.0, 12.0, z), tangent: DVec3::Z, arc_mm: z - 4.0, radius_mm: 8.0, segment: 0,
//! };
//! let centerline = Centerline::new(vec![point(4.0), point(20.0)], 20.0)?;
//! let surface = Surface::new(&mesh, &centerline, &CoverageParams::default())?;
//! let scene = Scene::new(&mesh)?;
//!
//! // A 90° square view from (near) the centre sees one cube face's worth of the sphere: a sixth.
//! let eye = centre + DVec3::new(0.3, -0.2, 0.1);
//! let ahead = [View::new(eye, DVec3::Z, DVec3::Y, 90.0, 64, 64)?];
//! let one = measure_coverage(&surface, &[Pass::whole(&scene, &ahead)], Method::IdBuffer)?;
//! assert!((one.percent() - 100.0 / 6.0).abs() < 1.0, "{}", one.percent());
//!
//! // Six such views, one per cube face, see it all; both methods agree.
//! let axes = [DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y, DVec3::Z, DVec3::NEG_Z];
//! let up = |d: DVec3| DVec3::new(d.y, d.z, d.x); // perpendicular to each axis
//! let six: Vec<View> = axes.iter().map(|&d| View::looking(eye, d, up(d), 90.0, 64, 64)).collect::<Result<_, _>>()?;
//! let by_ids = measure_coverage(&surface, &[Pass::whole(&scene, &six)], Method::IdBuffer)?;
//! let by_rays = measure_coverage(&surface, &[Pass::whole(&scene, &six)], Method::Rays)?;
//! assert!(by_ids.percent() > 99.9 && by_rays.percent() > 99.9, "{} {}", by_ids.percent(), by_rays.percent());
//! assert!(by_ids.patches().is_empty());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod camera;
mod coverage;
mod error;
mod export;
mod grid;
mod idbuffer;
mod params;
mod pass;
mod patches;
mod polyps;
mod rays;
mod report;
mod samples;
mod scan;
mod surface;
#[cfg(test)]
mod testing;

pub use coverage::{ArcBin, Coverage, Method, agreement_pp, measure_coverage};
pub use error::CoverageError;
pub use export::{
    FLAGGED_COLOR, SEEN_COLOR, UNSEEN_COLOR, coverage_colors, write_coverage_glb, write_coverage_glb_to,
};
pub use params::CoverageParams;
pub use pass::Pass;
pub use patches::Patch;
pub use polyps::{POLYP_SEEN_FRACTION, PolypSpec, PolypVisibility};
pub use report::{
    CoverageReport, DirectionPercents, Directions, PatchReport, PolypFractions, PolypReport, ReportInputs,
    coverage_report, summary,
};
pub use surface::Surface;
