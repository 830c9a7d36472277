//! The payload of each stage's entry: sections of little-endian values, and the way back through each
//! artifact's validating constructor.
//!
//! segment: geometry, the mask as run lengths (alternately 0 and 1, in memory order), the component table,
//! the chosen component and the filled voxels. centerline: the distance field's values on the lumen
//! voxels (its layout follows from the mask), then the centerline's points. mesh: positions, normals,
//! triangles, dropped pieces. rings: each triangle's centerline point, the guard's counts. split: each
//! half's mesh and source triangles, the ring areas, the cut's counts (planes and normals follow from the
//! centerline). camera: the fly-over and both fly-through paths. render: the casting's figures, every still
//! (navigation, centerline point, ID-buffer summary, RGB pixels) and every animation frame. coverage: the
//! report's figures (its time excepted), both colourings as one palette index per triangle, the arc
//! profiles and the golden summaries.

use flyover_camera::{Camera, CameraPath, Direction, Frame, Navigation, View};
use flyover_centerline::{Centerline, CenterlinePoint, DistanceField};
use flyover_coverage::{
    ArcBin, CoverageReport, DirectionPercents, FLAGGED_COLOR, PatchReport, PolypFractions, PolypReport,
    SEEN_COLOR, UNSEEN_COLOR,
};
use flyover_mesh::{DroppedPieces, Extraction, SurfaceMesh};
use flyover_render::Image;
use flyover_rings::{GuardCounts, Rings};
use flyover_split::{Cut, Half, Halves};
use flyover_volume::{AirComponent, Geometry, IndexBox, LumenMask, Volume};
use glam::{DMat3, DVec3};

use super::bytes::{Reader, Writer};
use super::{DecodeLimits, EntryError};
use crate::coverage::PROFILE_NAVIGATIONS;
use crate::frames::STILL_NAVIGATIONS;
use crate::{ArcProfile, CoverageOutcome, RenderReport, Rendered, Still};

/// A stage's artifact, borrowed from a run to be stored.
pub(crate) enum Artifact<'a> {
    /// The lumen mask.
    Segment(&'a LumenMask),
    /// The distance field and the centerline.
    Centerline { distance: &'a DistanceField, centerline: &'a Centerline },
    /// The surface and what extraction dropped.
    Mesh { mesh: &'a SurfaceMesh, dropped: DroppedPieces },
    /// The ring labels.
    Rings(&'a Rings),
    /// The halves.
    Split(&'a Halves),
    /// The camera paths.
    Camera { fly_over: &'a CameraPath, fly_through: &'a [CameraPath; 2] },
    /// The frames.
    Render(&'a Rendered),
    /// What the coverage stage leaves.
    Coverage(&'a CoverageOutcome),
}

impl Artifact<'_> {
    /// The stage (and the entry's file name).
    pub(crate) fn stage(&self) -> &'static str {
        match self {
            Artifact::Segment(_) => "segment",
            Artifact::Centerline { .. } => "centerline",
            Artifact::Mesh { .. } => "mesh",
            Artifact::Rings(_) => "rings",
            Artifact::Split(_) => "split",
            Artifact::Camera { .. } => "camera",
            Artifact::Render(_) => "render",
            Artifact::Coverage(_) => "coverage",
        }
    }
}

/// A decoded entry's artifact. Those that only make sense with the artifacts upstream of them (the
/// distance field's layout is the mask's, the rings' and the halves' tables follow from the mesh and
/// the centerline) come as checked parts, for [`DistanceField::from_lumen_values`],
/// [`Rings::from_points`] and [`Halves::from_parts`].
#[derive(Debug)]
#[non_exhaustive]
pub enum Payload {
    /// `segment`: the lumen mask.
    Segment(LumenMask),
    /// `centerline`.
    Centerline {
        /// The distance field's values on the lumen voxels.
        distance_values: Vec<f32>,
        /// The centerline.
        centerline: Centerline,
    },
    /// `mesh`: the surface and what was dropped.
    Mesh(Extraction),
    /// `rings`.
    Rings {
        /// Each triangle's centerline point.
        points: Vec<u32>,
        /// What the guard did.
        guard: Option<GuardCounts>,
    },
    /// `split`: the cut.
    Split(Cut),
    /// `camera`.
    Camera {
        /// The fly-over.
        fly_over: CameraPath,
        /// The fly-throughs, antegrade then retrograde.
        fly_through: [CameraPath; 2],
    },
    /// `render`: the frames; the report's times are zero (the run that loads them sets them) and it is
    /// marked cached.
    Render(Rendered),
    /// `coverage`: the report (its time zero), the colourings, the profiles and the summaries; the
    /// colourings' length is checked against the mesh by the run.
    Coverage(CoverageOutcome),
}

pub(crate) fn encode_payload(artifact: &Artifact<'_>) -> Vec<u8> {
    let mut w = Writer::default();
    match artifact {
        Artifact::Segment(lumen) => put_lumen(&mut w, lumen),
        Artifact::Centerline { distance, centerline } => {
            w.section(|w| w.list(distance.lumen_values(), |w, v| w.f32(*v)));
            w.section(|w| put_centerline(w, centerline));
        }
        Artifact::Mesh { mesh, dropped } => {
            w.section(|w| put_mesh(w, mesh));
            w.section(|w| {
                w.usize(dropped.pieces);
                w.usize(dropped.triangles);
                w.f64(dropped.area_mm2);
            });
        }
        Artifact::Rings(rings) => {
            w.section(|w| w.list(rings.points(), |w, p| w.u32(*p)));
            w.section(|w| put_guard(w, rings.guard()));
        }
        Artifact::Split(halves) => {
            for half in halves.halves() {
                w.section(|w| {
                    put_mesh(w, half.mesh());
                    w.list(half.source_triangles(), |w, s| w.u32(*s));
                });
            }
            w.section(|w| {
                w.list(halves.ring_areas_mm2(), |w, a| w.f64s(a));
                w.usize(halves.clipped_triangles());
                w.usize(halves.cut_vertices());
            });
        }
        Artifact::Camera { fly_over, fly_through } => {
            for path in [*fly_over, &fly_through[0], &fly_through[1]] {
                w.section(|w| put_path(w, path));
            }
        }
        Artifact::Render(rendered) => put_rendered(&mut w, rendered),
        Artifact::Coverage(outcome) => put_coverage(&mut w, outcome),
    }
    w.into_bytes()
}

/// Decodes the payload of `stage`'s entry (what follows the checksum in [`decode_entry`](super::decode_entry)),
/// refusing any count over `limits` before allocating for it. Safe on arbitrary bytes: anything but a
/// complete, well-formed payload whose parts pass their constructors is an [`EntryError`]. The entry's
/// checksum keeps random bytes from ever reaching this, so it is public for fuzzing it directly.
pub fn decode_payload(stage: &str, bytes: &[u8], limits: &DecodeLimits) -> Result<Payload, EntryError> {
    let mut r = Reader::new(bytes);
    let payload = match stage {
        "segment" => Payload::Segment(get_lumen(&mut r, limits)?),
        "centerline" => {
            let mut s = r.section("distance values")?;
            let distance_values =
                s.list_at_most(limits.max_voxels, 4, "distance values", |r| r.f32("distance value"))?;
            s.finish("distance values")?;
            let mut s = r.section("centerline")?;
            let centerline = get_centerline(&mut s, limits)?;
            s.finish("centerline")?;
            Payload::Centerline { distance_values, centerline }
        }
        "mesh" => {
            let mut s = r.section("mesh")?;
            let mesh = get_mesh(&mut s, limits)?;
            s.finish("mesh")?;
            let mut s = r.section("dropped pieces")?;
            let dropped = DroppedPieces {
                pieces: s.usize("dropped pieces")?,
                triangles: s.usize("dropped triangles")?,
                area_mm2: s.f64("dropped area")?,
            };
            s.finish("dropped pieces")?;
            Payload::Mesh(Extraction { mesh, dropped })
        }
        "rings" => {
            let mut s = r.section("ring points")?;
            let points = s.list_at_most(limits.max_triangles, 4, "ring points", |r| r.u32("ring point"))?;
            s.finish("ring points")?;
            let mut s = r.section("guard")?;
            let guard = get_guard(&mut s)?;
            s.finish("guard")?;
            Payload::Rings { points, guard }
        }
        "split" => {
            let mut half = || -> Result<Half, EntryError> {
                let mut s = r.section("half")?;
                let mesh = get_mesh(&mut s, limits)?;
                let source = s.list_at_most(limits.max_triangles, 4, "source triangles", |r| {
                    r.u32("source triangle")
                })?;
                s.finish("half")?;
                Half::from_parts(mesh, source).map_err(|e| invalid("half", e))
            };
            let halves = [half()?, half()?];
            let mut s = r.section("cut")?;
            let ring_areas_mm2 =
                s.list_at_most(limits.max_points, 16, "ring areas", |r| r.f64s::<2>("ring area"))?;
            let clipped_triangles = s.usize("clipped triangles")?;
            let cut_vertices = s.usize("cut vertices")?;
            s.finish("cut")?;
            Payload::Split(Cut { halves, ring_areas_mm2, clipped_triangles, cut_vertices })
        }
        "camera" => {
            let mut path = || -> Result<CameraPath, EntryError> {
                let mut s = r.section("camera path")?;
                let path = get_path(&mut s, limits)?;
                s.finish("camera path")?;
                Ok(path)
            };
            let fly_over = path()?;
            let fly_through = [path()?, path()?];
            let navigations = [&fly_over, &fly_through[0], &fly_through[1]].map(CameraPath::navigation);
            let expected = [
                Navigation::FlyOver,
                Navigation::FlyThrough(Direction::Antegrade),
                Navigation::FlyThrough(Direction::Retrograde),
            ];
            if navigations != expected {
                let problem = format!("navigations {navigations:?}, expected {expected:?}");
                return Err(EntryError::Invalid { what: "camera paths", problem });
            }
            Payload::Camera { fly_over, fly_through }
        }
        "render" => Payload::Render(get_rendered(&mut r)?),
        "coverage" => Payload::Coverage(get_coverage(&mut r)?),
        other => return Err(EntryError::UnknownStage(other.to_owned())),
    };
    r.finish("the last section")?;
    Ok(payload)
}

fn invalid(what: &'static str, error: impl std::fmt::Display) -> EntryError {
    EntryError::Invalid { what, problem: error.to_string() }
}

fn put_lumen(w: &mut Writer, lumen: &LumenMask) {
    let mask = lumen.mask();
    w.section(|w| {
        mask.dims().iter().for_each(|&d| w.usize(d));
        let g = mask.geometry();
        w.f64s(&g.origin().to_array());
        w.f64s(&g.spacing().to_array());
        w.f64s(&g.direction().to_cols_array());
    });
    w.section(|w| w.list(&mask_runs(mask.as_slice()), |w, r| w.u32(*r)));
    let stats = lumen.stats();
    w.section(|w| {
        w.list(&stats.components, |w, c| {
            w.u64(c.voxels);
            w.f64(c.volume_ml);
            c.bbox.min.iter().chain(&c.bbox.max).for_each(|&v| w.usize(v));
            w.u8(u8::from(c.touches_border));
            w.u8(u8::from(c.inside_body));
        });
        w.usize(stats.chosen);
        w.u64(stats.filled_voxels);
    });
}

/// Run lengths of a 0/1 mask in memory order, starting with a run of 0s (perhaps empty); a run longer
/// than `u32::MAX` is split by an empty run of the other value.
fn mask_runs(voxels: &[u8]) -> Vec<u32> {
    let mut runs = Vec::new();
    let (mut value, mut length) = (0u8, 0u32);
    for &v in voxels {
        if v != value || length == u32::MAX {
            runs.push(length);
            if v == value {
                runs.push(0);
            }
            value = v;
            length = 0;
        }
        length += 1;
    }
    runs.push(length);
    runs
}

fn get_lumen(r: &mut Reader<'_>, limits: &DecodeLimits) -> Result<LumenMask, EntryError> {
    let mut s = r.section("grid")?;
    let dims = [s.usize("dims")?, s.usize("dims")?, s.usize("dims")?];
    let origin = DVec3::from_array(s.f64s("origin")?);
    let spacing = DVec3::from_array(s.f64s("spacing")?);
    let direction = DMat3::from_cols_array(&s.f64s("direction")?);
    s.finish("grid")?;
    let geometry = Geometry::new(origin, spacing, direction).map_err(|e| invalid("geometry", e))?;
    let voxels = dims.iter().try_fold(1u64, |n, &d| n.checked_mul(d as u64)).unwrap_or(u64::MAX);
    if voxels > limits.max_voxels {
        return Err(EntryError::OverLimit { what: "mask voxels", count: voxels, limit: limits.max_voxels });
    }
    let mut s = r.section("mask runs")?;
    // The runs' bytes bound their count; what they expand to is checked against the grid next.
    let runs = s.list(4, "mask runs", |r| r.u32("mask run"))?;
    s.finish("mask runs")?;
    let total = runs.iter().map(|&n| u64::from(n)).sum::<u64>();
    if total != voxels {
        let problem = format!("runs cover {total} voxels, the grid has {voxels}");
        return Err(EntryError::Invalid { what: "mask runs", problem });
    }
    // The runs sum to the grid, which is within the reader's voxel limit: this allocation is justified.
    let mut mask = Vec::with_capacity(voxels as usize);
    for (n, &length) in runs.iter().enumerate() {
        mask.resize(mask.len() + length as usize, (n % 2) as u8);
    }
    let mask = Volume::from_vec(dims, mask, geometry).map_err(|e| invalid("mask", e))?;
    let mut s = r.section("components")?;
    let components = s.list_at_most(limits.max_voxels, 66, "components", |r| {
        let voxels = r.u64("component voxels")?;
        let volume_ml = r.f64("component volume")?;
        let min = [r.usize("bbox")?, r.usize("bbox")?, r.usize("bbox")?];
        let max = [r.usize("bbox")?, r.usize("bbox")?, r.usize("bbox")?];
        let touches_border = get_bool(r, "touches border")?;
        let inside_body = get_bool(r, "inside body")?;
        Ok(AirComponent { voxels, volume_ml, bbox: IndexBox { min, max }, touches_border, inside_body })
    })?;
    let chosen = s.usize("chosen")?;
    let filled = s.u64("filled voxels")?;
    s.finish("components")?;
    LumenMask::from_parts(mask, components, chosen, filled).map_err(|e| invalid("lumen mask", e))
}

fn get_bool(r: &mut Reader<'_>, what: &'static str) -> Result<bool, EntryError> {
    match r.u8(what)? {
        0 => Ok(false),
        1 => Ok(true),
        other => Err(EntryError::Invalid { what, problem: format!("{other} is neither 0 nor 1") }),
    }
}

fn put_centerline(w: &mut Writer, centerline: &Centerline) {
    w.f64(centerline.segment_length_mm());
    w.list(centerline.points(), |w, p| {
        w.f64s(&p.position_mm.to_array());
        w.f64s(&p.tangent.to_array());
        w.f64(p.arc_mm);
        w.f64(p.radius_mm);
        w.u32(p.segment);
    });
}

fn get_centerline(r: &mut Reader<'_>, limits: &DecodeLimits) -> Result<Centerline, EntryError> {
    let segment_length_mm = r.f64("segment length")?;
    let points = r.list_at_most(limits.max_points, 68, "centerline points", |r| {
        Ok(CenterlinePoint {
            position_mm: DVec3::from_array(r.f64s("point position")?),
            tangent: DVec3::from_array(r.f64s("point tangent")?),
            arc_mm: r.f64("point arc")?,
            radius_mm: r.f64("point radius")?,
            segment: r.u32("point segment")?,
        })
    })?;
    Centerline::new(points, segment_length_mm).map_err(|e| invalid("centerline", e))
}

fn put_mesh(w: &mut Writer, mesh: &SurfaceMesh) {
    let put3f = |w: &mut Writer, v: &[f32; 3]| v.iter().for_each(|&c| w.f32(c));
    w.list(mesh.positions(), put3f);
    w.list(mesh.normals(), put3f);
    w.list(mesh.triangles(), |w, t| t.iter().for_each(|&v| w.u32(v)));
}

fn get_mesh(r: &mut Reader<'_>, limits: &DecodeLimits) -> Result<SurfaceMesh, EntryError> {
    let get3f = |r: &mut Reader<'_>| Ok([r.f32("vertex")?, r.f32("vertex")?, r.f32("vertex")?]);
    let positions = r.list_at_most(limits.max_points, 12, "positions", get3f)?;
    let normals = r.list_at_most(limits.max_points, 12, "normals", get3f)?;
    let triangle = |r: &mut Reader<'_>| Ok([r.u32("index")?, r.u32("index")?, r.u32("index")?]);
    let triangles = r.list_at_most(limits.max_triangles, 12, "triangles", triangle)?;
    SurfaceMesh::new(positions, normals, triangles).map_err(|e| invalid("mesh", e))
}

fn put_guard(w: &mut Writer, guard: Option<GuardCounts>) {
    w.u8(u8::from(guard.is_some()));
    if let Some(g) = guard {
        w.usize(g.checked_triangles);
        w.usize(g.rerouted_triangles);
        w.f64(g.rerouted_area_mm2);
        w.usize(g.unresolved_triangles);
        w.f64(g.unresolved_area_mm2);
    }
}

fn get_guard(r: &mut Reader<'_>) -> Result<Option<GuardCounts>, EntryError> {
    if !get_bool(r, "guard flag")? {
        return Ok(None);
    }
    Ok(Some(GuardCounts {
        checked_triangles: r.usize("checked triangles")?,
        rerouted_triangles: r.usize("rerouted triangles")?,
        rerouted_area_mm2: r.f64("rerouted area")?,
        unresolved_triangles: r.usize("unresolved triangles")?,
        unresolved_area_mm2: r.f64("unresolved area")?,
    }))
}

/// Navigation and view tags.
const FLY_OVER: u8 = 0;
const ANTEGRADE: u8 = 1;
const RETROGRADE: u8 = 2;
const HALF_1: u8 = 3;
const HALF_2: u8 = 4;

fn direction_tag(d: Direction) -> u8 {
    match d {
        Direction::Antegrade => ANTEGRADE,
        Direction::Retrograde => RETROGRADE,
    }
}

fn put_path(w: &mut Writer, path: &CameraPath) {
    w.u8(match path.navigation() {
        Navigation::FlyOver => FLY_OVER,
        Navigation::FlyThrough(d) => direction_tag(d),
    });
    w.usize(path.step());
    w.list(path.frames(), |w, f| {
        let c = &f.camera;
        [c.position(), c.look(), c.up()].iter().for_each(|v| w.f64s(&v.to_array()));
        w.f64(c.fov_deg());
        w.u8(match f.view {
            View::FlyOver { half: 1 } => HALF_1,
            View::FlyOver { .. } => HALF_2,
            View::FlyThrough { direction } => direction_tag(direction),
        });
        w.usize(f.centerline_index);
    });
    w.list(path.elevation_mm(), |w, h| w.f64(*h));
    w.list(path.raw_elevation_mm(), |w, h| w.f64(*h));
}

fn get_path(r: &mut Reader<'_>, limits: &DecodeLimits) -> Result<CameraPath, EntryError> {
    let navigation = match r.u8("navigation")? {
        FLY_OVER => Navigation::FlyOver,
        ANTEGRADE => Navigation::FlyThrough(Direction::Antegrade),
        RETROGRADE => Navigation::FlyThrough(Direction::Retrograde),
        other => {
            return Err(EntryError::Invalid { what: "navigation", problem: format!("unknown tag {other}") });
        }
    };
    let step = r.usize("step")?;
    let frames = r.list_at_most(limits.max_points, 89, "frames", |r| {
        let [position, look, up] =
            [r.f64s("camera")?, r.f64s("camera")?, r.f64s("camera")?].map(DVec3::from_array);
        let camera = Camera::from_unit(position, look, up, r.f64("field of view")?)
            .map_err(|e| invalid("camera", e))?;
        let view = match r.u8("view")? {
            HALF_1 => View::FlyOver { half: 1 },
            HALF_2 => View::FlyOver { half: 2 },
            ANTEGRADE => View::FlyThrough { direction: Direction::Antegrade },
            RETROGRADE => View::FlyThrough { direction: Direction::Retrograde },
            other => {
                return Err(EntryError::Invalid { what: "view", problem: format!("unknown tag {other}") });
            }
        };
        Ok(Frame { camera, view, centerline_index: r.usize("centerline index")? })
    })?;
    let elevation = r.list_at_most(limits.max_points, 8, "elevations", |r| r.f64("elevation"))?;
    let raw = r.list_at_most(limits.max_points, 8, "raw elevations", |r| r.f64("raw elevation"))?;
    CameraPath::from_parts(navigation, frames, step, elevation, raw).map_err(|e| invalid("camera path", e))
}

/// Bytes of any length: the length, then the bytes.
fn put_blob(w: &mut Writer, bytes: &[u8]) {
    w.usize(bytes.len());
    w.bytes(bytes);
}

fn get_blob<'a>(r: &mut Reader<'a>, what: &'static str) -> Result<&'a [u8], EntryError> {
    let len = r.usize(what)?;
    r.take(len, what)
}

fn get_text(r: &mut Reader<'_>, what: &'static str) -> Result<String, EntryError> {
    let bytes = get_blob(r, what)?;
    String::from_utf8(bytes.to_vec()).map_err(|e| invalid(what, e))
}

/// The index of `name` in `names` (a name the pipeline itself gave, so always there).
fn name_tag(names: &[&str], name: &str) -> u8 {
    let at = names.iter().position(|n| *n == name).expect("the pipeline names only these");
    u8::try_from(at).expect("the tables are short")
}

fn get_name(
    r: &mut Reader<'_>,
    names: &[&'static str],
    what: &'static str,
) -> Result<&'static str, EntryError> {
    let tag = r.u8(what)?;
    names.get(usize::from(tag)).copied().ok_or_else(|| invalid(what, format!("unknown tag {tag}")))
}

fn put_image(w: &mut Writer, image: &Image) {
    w.u32(image.width());
    w.u32(image.height());
    put_blob(w, image.as_raw());
}

fn get_image(r: &mut Reader<'_>) -> Result<Image, EntryError> {
    let (width, height) = (r.u32("image width")?, r.u32("image height")?);
    let rgb = get_blob(r, "image pixels")?.to_vec();
    flyover_render::image_from_rgb(width, height, rgb).map_err(|e| invalid("image", e))
}

fn put_rendered(w: &mut Writer, rendered: &Rendered) {
    w.section(|w| {
        w.u64(rendered.report.rays);
        w.f64(rendered.report.rays_per_second);
        w.u32(rendered.animation_delay_ms);
    });
    w.section(|w| {
        w.list(&rendered.stills, |w, still| {
            w.u8(name_tag(&STILL_NAVIGATIONS, still.navigation));
            w.usize(still.centerline_index);
            put_blob(w, still.ids_summary.as_bytes());
            put_image(w, &still.image);
        })
    });
    w.section(|w| w.list(&rendered.animation, put_image));
}

fn get_rendered(r: &mut Reader<'_>) -> Result<Rendered, EntryError> {
    let mut s = r.section("render figures")?;
    let (rays, rays_per_second) = (s.u64("rays")?, s.f64("rays per second")?);
    let animation_delay_ms = s.u32("animation delay")?;
    s.finish("render figures")?;
    if !(rays_per_second.is_finite() && rays_per_second >= 0.0) {
        return Err(invalid("rays per second", format!("{rays_per_second} is not a rate")));
    }
    let mut s = r.section("stills")?;
    let stills = s.list(33, "stills", |r| {
        Ok(Still {
            navigation: get_name(r, &STILL_NAVIGATIONS, "still navigation")?,
            centerline_index: r.usize("still centerline index")?,
            ids_summary: get_text(r, "still ID summary")?,
            image: get_image(r)?,
        })
    })?;
    s.finish("stills")?;
    let mut s = r.section("animation")?;
    let animation = s.list(16, "animation frames", get_image)?;
    s.finish("animation")?;
    let report = RenderReport {
        stills: stills.len(),
        animation_frames: animation.len(),
        rays,
        rays_per_second,
        seconds: 0.0,
        bvh_seconds: 0.0,
        cached: true,
    };
    Ok(Rendered { stills, animation, animation_delay_ms, report })
}

/// The colours of a coverage colouring, by palette index.
const COVERAGE_PALETTE: [[u8; 4]; 3] = [SEEN_COLOR, UNSEEN_COLOR, FLAGGED_COLOR];

fn put_colors(w: &mut Writer, colors: &[[u8; 4]]) {
    let tag = |c: &[u8; 4]| COVERAGE_PALETTE.iter().position(|p| p == c);
    let tags: Vec<u8> =
        colors.iter().map(|c| tag(c).expect("coverage_colors uses only its palette") as u8).collect();
    put_blob(w, &tags);
}

fn get_colors(r: &mut Reader<'_>) -> Result<Vec<[u8; 4]>, EntryError> {
    let tags = get_blob(r, "coverage colours")?;
    let color = |&t: &u8| COVERAGE_PALETTE.get(usize::from(t)).copied();
    tags.iter()
        .map(|t| color(t).ok_or_else(|| invalid("coverage colour", format!("unknown palette index {t}"))))
        .collect()
}

fn put_percents(w: &mut Writer, d: &DirectionPercents) {
    w.f64s(&[d.antegrade, d.retrograde, d.both]);
}

/// A value that must be finite and within `range`.
fn get_within(
    r: &mut Reader<'_>,
    range: std::ops::RangeInclusive<f64>,
    what: &'static str,
) -> Result<f64, EntryError> {
    let v = r.f64(what)?;
    if !range.contains(&v) {
        return Err(invalid(what, format!("{v} is outside {range:?}")));
    }
    Ok(v)
}

fn get_percents(r: &mut Reader<'_>, what: &'static str) -> Result<DirectionPercents, EntryError> {
    let mut percent = || get_within(r, 0.0..=100.0, what);
    Ok(DirectionPercents { antegrade: percent()?, retrograde: percent()?, both: percent()? })
}

/// A finite value (a position or an arc length).
fn get_finite(r: &mut Reader<'_>, what: &'static str) -> Result<f64, EntryError> {
    get_within(r, f64::MIN..=f64::MAX, what)
}

fn put_coverage(w: &mut Writer, outcome: &CoverageOutcome) {
    let report = &outcome.report;
    w.section(|w| {
        put_percents(w, &report.flyover);
        put_percents(w, &report.flythrough);
        w.f64(report.flyover_union_0_90);
        w.f64(report.methods_agree_pp);
        w.list(&report.unseen_patches, |w, p| {
            w.f64(p.area_mm2);
            w.f64s(&p.centroid);
            w.f64(p.arc_mm);
        });
        w.list(&report.polyps, |w, p| {
            w.u32(p.id);
            w.f64(p.radius_mm);
            let f = &p.seen_fraction;
            w.f64s(&[f.flyover, f.flythrough_antegrade, f.flythrough_retrograde]);
        });
    });
    w.section(|w| {
        put_colors(w, &outcome.flyover_colors);
        put_colors(w, &outcome.flythrough_colors);
    });
    w.section(|w| {
        w.list(&outcome.profiles, |w, profile| {
            w.u8(name_tag(&PROFILE_NAVIGATIONS, profile.navigation));
            w.list(&profile.bins, |w, b| {
                w.f64s(&[b.start_mm(), b.end_mm(), b.area_mm2(), b.seen_area_mm2()])
            });
        })
    });
    w.section(|w| outcome.summaries.iter().for_each(|text| put_blob(w, text.as_bytes())));
}

fn get_coverage(r: &mut Reader<'_>) -> Result<CoverageOutcome, EntryError> {
    let mut s = r.section("coverage report")?;
    let flyover = get_percents(&mut s, "fly-over coverage")?;
    let flythrough = get_percents(&mut s, "fly-through coverage")?;
    let flyover_union_0_90 = get_within(&mut s, 0.0..=100.0, "fly-over 0-90 union")?;
    let methods_agree_pp = get_within(&mut s, 0.0..=100.0, "methods' agreement")?;
    let unseen_patches = s.list(40, "unseen patches", |r| {
        Ok(PatchReport {
            area_mm2: get_within(r, 0.0..=f64::MAX, "patch area")?,
            centroid: [
                get_finite(r, "patch centroid")?,
                get_finite(r, "patch centroid")?,
                get_finite(r, "patch centroid")?,
            ],
            arc_mm: get_finite(r, "patch arc")?,
        })
    })?;
    let polyps = s.list(36, "polyps", |r| {
        let id = r.u32("polyp id")?;
        let radius_mm = get_within(r, 0.0..=f64::MAX, "polyp radius")?;
        let mut fraction = || get_within(r, 0.0..=1.0, "polyp seen fraction");
        let seen_fraction = PolypFractions {
            flyover: fraction()?,
            flythrough_antegrade: fraction()?,
            flythrough_retrograde: fraction()?,
        };
        Ok(PolypReport { id, radius_mm, seen_fraction })
    })?;
    s.finish("coverage report")?;
    let report = CoverageReport {
        flyover,
        flythrough,
        flyover_union_0_90,
        methods_agree_pp,
        unseen_patches,
        polyps,
        seconds: 0.0,
    };
    let mut s = r.section("coverage colours")?;
    let (flyover_colors, flythrough_colors) = (get_colors(&mut s)?, get_colors(&mut s)?);
    s.finish("coverage colours")?;
    let mut s = r.section("arc profiles")?;
    let profiles = s.list(9, "arc profiles", |r| {
        let navigation = get_name(r, &PROFILE_NAVIGATIONS, "profile navigation")?;
        let bins = r.list(32, "arc bins", |r| {
            let [start, end, area, seen] = r.f64s("arc bin")?;
            ArcBin::new(start, end, area, seen).map_err(|e| invalid("arc bin", e))
        })?;
        Ok(ArcProfile { navigation, bins })
    })?;
    s.finish("arc profiles")?;
    let mut s = r.section("coverage summaries")?;
    let summaries = [get_text(&mut s, "coverage summary")?, get_text(&mut s, "coverage summary")?];
    s.finish("coverage summaries")?;
    Ok(CoverageOutcome {
        report,
        flyover_colors,
        flythrough_colors,
        profiles,
        summaries,
        cross_check_seconds: 0.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mask_runs_alternate_from_zero() {
        assert_eq!(mask_runs(&[]), vec![0]);
        assert_eq!(mask_runs(&[1, 1, 0]), vec![0, 2, 1]);
        assert_eq!(mask_runs(&[0, 0, 1, 0, 1, 1]), vec![2, 1, 1, 2]);
    }
}
