//! Synthetic colons for the tests of rings, split and camera (split and camera include this file by path):
//! CT-like scans of air tubes in soft tissue with analytic centerlines, and the stages up to the mesh.

// Each test binary uses the part of this toolbox its tests need.
#![allow(dead_code)]

use flyover_centerline::{Centerline, CenterlinePoint, DistanceField, distance_field};
use flyover_mesh::{MeshParams, SurfaceMesh, extract_surface};
use flyover_volume::{Geometry, LumenMask, SegmentParams, Volume, segment};
use glam::DVec3;

/// Air and soft tissue, HU.
const AIR_HU: f64 = -1000.0;
const TISSUE_HU: f64 = 40.0;

/// Segment length of the test centerlines, mm.
pub(crate) const SEGMENT_MM: f64 = 10.0;

/// A scan and everything the stages before the rings make of it.
pub(crate) struct Case {
    pub(crate) lumen: LumenMask,
    pub(crate) field: DistanceField,
    pub(crate) mesh: SurfaceMesh,
    pub(crate) centerline: Centerline,
}

/// Distance from `p` to the segment `a → b`.
fn segment_distance(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
    p.distance(a + t * ab)
}

/// A capsule (a segment swept by a ball) as a signed distance, mm.
pub(crate) fn capsule(a: DVec3, b: DVec3, radius: f64) -> impl Fn(DVec3) -> f64 {
    move |p| segment_distance(p, a, b) - radius
}

/// The stages up to the mesh on the air region `sdf < 0` of a grid of `dims` voxels of `spacing` mm
/// (origin at 0), with a one-voxel partial-volume ramp across the surface, and the centerline `path`
/// (a polyline, rectum first) resampled every `step` mm with `D(p)` from the distance field.
pub(crate) fn case(
    dims: [usize; 3],
    spacing: f64,
    sdf: impl Fn(DVec3) -> f64,
    path: &[DVec3],
    step: f64,
) -> Case {
    let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::splat(spacing)).unwrap();
    let scan = Volume::from_fn(dims, geometry, |[i, j, k]| {
        let p = geometry.index_to_physical(DVec3::new(i as f64, j as f64, k as f64));
        let t = (sdf(p) / spacing + 0.5).clamp(0.0, 1.0);
        (AIR_HU + (TISSUE_HU - AIR_HU) * t).round() as i16
    })
    .unwrap();
    let lumen = segment(&scan, &SegmentParams::default()).unwrap();
    let field = distance_field(&lumen).unwrap();
    let mesh = extract_surface(&scan, &lumen, &MeshParams::default()).unwrap();
    let centerline = polyline_centerline(path, step, &field);
    Case { lumen, field, mesh, centerline }
}

/// A centerline along a polyline: points every `step` mm (exactly, the last one at the end), tangents along
/// the polyline's pieces, radii from the distance field, segments of [`SEGMENT_MM`].
pub(crate) fn polyline_centerline(path: &[DVec3], step: f64, field: &DistanceField) -> Centerline {
    let lengths: Vec<f64> = path.windows(2).map(|w| w[0].distance(w[1])).collect();
    let total: f64 = lengths.iter().sum();
    let n = (total / step).round() as usize;
    let points = (0..=n)
        .map(|i| {
            let arc = total * i as f64 / n as f64;
            let (mut piece, mut before) = (0, 0.0);
            while piece + 1 < lengths.len() && before + lengths[piece] < arc {
                before += lengths[piece];
                piece += 1;
            }
            let (a, b) = (path[piece], path[piece + 1]);
            let position_mm = a.lerp(b, ((arc - before) / lengths[piece]).clamp(0.0, 1.0));
            CenterlinePoint {
                position_mm,
                tangent: (b - a).normalize(),
                arc_mm: arc,
                radius_mm: field.wall_distance_at_mm(position_mm),
                segment: (arc / SEGMENT_MM).floor() as u32,
            }
        })
        .collect();
    Centerline::new(points, SEGMENT_MM).unwrap()
}

/// A straight tube of `radius` mm along +z, its centerline `length` mm long (from z = margin to
/// z = margin + length, in the middle of x and y), with hemispherical end caps, on a 0.75 mm grid.
pub(crate) fn straight_tube(radius: f64, length: f64) -> Case {
    let spacing = 0.75;
    let margin = radius + 3.0;
    let side = ((2.0 * margin) / spacing).ceil() as usize + 1;
    let height = ((2.0 * margin + length) / spacing).ceil() as usize + 1;
    let c = (side - 1) as f64 * spacing / 2.0;
    let (a, b) = (DVec3::new(c, c, margin), DVec3::new(c, c, margin + length));
    case([side, side, height], spacing, capsule(a, b, radius), &[a, b], 1.0)
}

/// Where the two legs of [`hairpin`] run: x of the wide and the narrow leg's axes.
pub(crate) const HAIRPIN_LEGS_X: [f64; 2] = [13.0, 30.0];

/// A hairpin: a wide leg (radius 10 mm) up along z and a narrow one (radius 4 mm) back down, joined at the
/// top, with 3 mm of tissue between them on a 1 mm grid. A wall point of the wide leg facing the narrow
/// one lies 7 mm from the narrow leg's axis but 10 mm from its own: the plain nearest point is behind
/// the wall.
pub(crate) fn hairpin() -> Case {
    let [xa, xb] = HAIRPIN_LEGS_X;
    let (y, z0, z1) = (13.0, 13.0, 63.0);
    let wide = capsule(DVec3::new(xa, y, z0), DVec3::new(xa, y, z1), 10.0);
    let narrow = capsule(DVec3::new(xb, y, z0), DVec3::new(xb, y, z1), 4.0);
    let bridge = capsule(DVec3::new(xa, y, z1), DVec3::new(xb, y, z1), 4.0);
    let sdf = move |p| wide(p).min(narrow(p)).min(bridge(p));
    let path = [DVec3::new(xa, y, z0), DVec3::new(xa, y, z1), DVec3::new(xb, y, z1), DVec3::new(xb, y, z0)];
    case([40, 27, 80], 1.0, sdf, &path, 1.0)
}

/// The centroid of triangle `t`.
pub(crate) fn centroid(mesh: &SurfaceMesh, t: usize) -> DVec3 {
    mesh.corners(t).into_iter().sum::<DVec3>() / 3.0
}

/// The area of triangle `t`.
pub(crate) fn area(mesh: &SurfaceMesh, t: usize) -> f64 {
    mesh.face_area_vector(t).length() / 2.0
}
