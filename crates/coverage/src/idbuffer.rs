//! Method (a), by ID buffers: each view is cast into an ID buffer at its own resolution, and a sample
//! that meets the criterion's analytic parts is seen when the pixel it projects into shows its surface.

use flyover_render::{IdBuffer, NO_HIT, Scene, View, cast};
use glam::DVec3;

use crate::camera::{Camera, Pixel};
use crate::pass::PassIndex;

/// Per-worker scratch: generation stamps over the pass's triangles, so a view's distinct hit triangles and
/// their neighbours are listed without sorting a buffer's worth of ids.
pub(crate) struct Scratch {
    generation: u32,
    hit: Vec<u32>,
    listed: Vec<u32>,
}

impl Scratch {
    pub(crate) fn new(triangles: usize) -> Self {
        Self { generation: 0, hit: vec![0; triangles], listed: vec![0; triangles] }
    }
}

/// The samples `view` sees by its ID buffer: those of the triangles sharing a vertex with a triangle some
/// pixel shows (a seen sample's pixel shows its own surface, so its triangle is such a neighbour), kept
/// when they pass [`Camera::resolve`] and the pixel they project into [`shows`] them.
pub(crate) fn seen_by_view(
    scene: &Scene<'_>,
    index: &PassIndex,
    view: &View,
    camera: &Camera,
    tolerance_mm: f64,
    scratch: &mut Scratch,
) -> Vec<u32> {
    let ids = cast(scene, view);
    let candidates = candidates(&ids, scene.mesh().triangles(), index, scratch);
    let mut seen = Vec::new();
    for t in candidates {
        let normal = index.normal(t);
        let (held, positions) = index.held(t);
        for (&s, &p) in held.iter().zip(positions) {
            if camera.resolve(p, normal).is_some_and(|px| shows(&ids, camera, px, t, p, normal, tolerance_mm))
            {
                seen.push(s);
            }
        }
    }
    seen
}

/// The triangles sharing a vertex with a triangle some pixel of `ids` shows, each once, increasing.
fn candidates(ids: &IdBuffer, triangles: &[[u32; 3]], index: &PassIndex, scratch: &mut Scratch) -> Vec<u32> {
    scratch.generation += 1;
    let generation = scratch.generation;
    let mut hits = Vec::new();
    for &t in ids.triangles() {
        if t != NO_HIT && scratch.hit[t as usize] != generation {
            scratch.hit[t as usize] = generation;
            hits.push(t);
        }
    }
    // In id order, the neighbours and samples looked up next lie mostly in increasing memory order.
    hits.sort_unstable();
    let mut candidates = Vec::new();
    for t in hits {
        for &v in &triangles[t as usize] {
            for &u in index.vertex_triangles(v) {
                if scratch.listed[u as usize] != generation {
                    scratch.listed[u as usize] = generation;
                    candidates.push(u);
                }
            }
        }
    }
    candidates.sort_unstable();
    candidates
}

/// Whether pixel `px` of `ids` shows the point `p` of triangle `t` (unit normal `normal`): it shows `t`
/// itself; or nothing at all (`p` is on the mesh's outline); or the surface around `p` with nothing
/// standing in front — a hit no more than `tolerance_mm` in front of `t`'s plane, and about as far from `p`
/// as the pixel's ray meets that plane (twice as far, plus the tolerance, for the surface's curvature).
/// The distance test rejects a pixel whose ray slips past an occluder's edge and lands on some far
/// surface — even one in `t`'s plane — while `p`'s own line of sight is blocked.
fn shows(
    ids: &IdBuffer,
    camera: &Camera,
    px: Pixel,
    t: u32,
    p: DVec3,
    normal: DVec3,
    tolerance_mm: f64,
) -> bool {
    let i = px.1 as usize * camera.width() as usize + px.0 as usize;
    if ids.triangles()[i] == t {
        return true;
    }
    let depth = ids.depth_mm()[i];
    if depth == f32::INFINITY {
        return true;
    }
    let ray = camera.pixel_ray(px);
    let towards = normal.dot(ray);
    // A ray meeting the plane from behind (at grazing incidence) cannot vouch for the point.
    if towards >= 0.0 {
        return false;
    }
    let origin = camera.position();
    let on_plane = origin + ray * (normal.dot(p - origin) / towards);
    let hit = origin + ray * f64::from(depth);
    normal.dot(hit - p) <= tolerance_mm && hit.distance(p) <= 2.0 * on_plane.distance(p) + tolerance_mm
}
