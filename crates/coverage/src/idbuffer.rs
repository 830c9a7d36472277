//! Method (a), by ID buffers: each view is rasterised into an ID buffer at its own resolution, and a sample
//! that meets the criterion's analytic parts is seen when the pixel it projects into shows its surface.

use flyover_render::{IdBuffer, NO_HIT, Rasterizer, Scene, cast_pixel};
use glam::DVec3;

use crate::camera::{Camera, Pixel};
use crate::pass::PassIndex;

/// Per-worker scratch: the rasteriser's buffers, and two bitsets over the pass's triangles — a view's hit
/// triangles, and the triangles sharing a vertex with them — clear between views. Read word by word, a
/// bitset lists its triangles in increasing order (in which the neighbours and samples looked up lie
/// mostly in increasing memory order) without sorting a buffer's worth of ids.
pub(crate) struct Scratch {
    raster: Rasterizer,
    hit: Vec<u64>,
    listed: Vec<u64>,
}

impl Scratch {
    pub(crate) fn new(triangles: usize) -> Self {
        let words = triangles.div_ceil(64);
        Self { raster: Rasterizer::new(), hit: vec![0; words], listed: vec![0; words] }
    }
}

/// Sets in `seen` (one bit per surface sample) the samples `camera`'s view sees by its ID buffer: those of
/// the triangles sharing a vertex with a triangle some pixel shows (a seen sample's pixel shows its own
/// surface, so its triangle is such a neighbour), kept when they pass [`Camera::resolve`] and the pixel
/// they project into [`shows`] them. Samples already set are not looked at again: a worker runs its
/// views in camera order, and each sees mostly what the one before saw.
///
/// The buffer is rasterised only up to `far_mm` along `look` ([`far_plane_mm`] is as deep as it can
/// matter); a pixel it leaves empty that a resolved sample projects into is cast in full, so every
/// decision is the one the full buffer gives.
pub(crate) fn seen_by_view(
    scene: &Scene<'_>,
    index: &PassIndex,
    camera: &Camera,
    tolerance_mm: f64,
    far_mm: f64,
    scratch: &mut Scratch,
    seen: &mut [u64],
) {
    let view = camera.view();
    let Scratch { raster, hit, listed } = scratch;
    let ids = raster.ids_within(scene, view, far_mm);
    mark_candidates(ids, scene.mesh().triangles(), index, [hit, listed]);
    let shown = |(x, y): Pixel| {
        let i = y as usize * camera.width() as usize + x as usize;
        match ids.triangles()[i] {
            NO_HIT => cast_pixel(scene, view, x, y).map(|h| (h.triangle, h.depth_mm)),
            t => Some((t, ids.depth_mm()[i])),
        }
    };
    drain(listed, |t| {
        let normal = index.normal(t);
        let (held, positions) = index.held(t);
        for (&s, &p) in held.iter().zip(positions) {
            let (word, mask) = (s as usize / 64, 1u64 << (s % 64));
            if seen[word] & mask == 0
                && camera
                    .resolve(p, normal)
                    .is_some_and(|px| shows(shown(px), camera, px, t, p, normal, tolerance_mm))
            {
                seen[word] |= mask;
            }
        }
    });
}

/// How deep (along `look`) the ID buffer of `camera`'s view must reach for the pass of `index`. A
/// resolved point lies at most [`Camera::max_depth`] deep. Whether a triangle is a candidate depends on
/// the hits on the triangles sharing a vertex with it, all within two of the pass's longest edges of
/// any of its points; so hits beyond the sum never make a candidate of a triangle with a resolved
/// sample. (How the pixel a sample projects into decides it is kept exact by casting the pixels left
/// empty again.) A relative 1e-6 covers the rounding of the depth test.
pub(crate) fn far_plane_mm(camera: &Camera, index: &PassIndex) -> f64 {
    camera.max_depth() * (1.0 + 1e-6) + 2.0 * index.longest_edge_mm()
}

/// Sets in `listed` the triangles sharing a vertex with a triangle some pixel of `ids` shows. Leaves
/// `hit` clear.
fn mark_candidates(
    ids: &IdBuffer,
    triangles: &[[u32; 3]],
    index: &PassIndex,
    [hit, listed]: [&mut Vec<u64>; 2],
) {
    for &t in ids.triangles() {
        if t != NO_HIT {
            hit[t as usize / 64] |= 1 << (t % 64);
        }
    }
    drain(hit, |t| {
        for &v in &triangles[t as usize] {
            for &u in index.vertex_triangles(v) {
                listed[u as usize / 64] |= 1 << (u % 64);
            }
        }
    });
}

/// Calls `each` with every bit set in `bits`, increasing, and clears them.
fn drain(bits: &mut [u64], mut each: impl FnMut(u32)) {
    for (w, word) in bits.iter_mut().enumerate() {
        let mut rest = std::mem::take(word);
        while rest != 0 {
            each(w as u32 * 64 + rest.trailing_zeros());
            rest &= rest - 1;
        }
    }
}

/// Whether a pixel `px` showing `shown` (the triangle and depth its ray hits first, `None` for nothing)
/// shows the point `p` of triangle `t` (unit normal `normal`): it shows `t` itself; or nothing at all (`p`
/// is on the mesh's outline); or the surface around `p` with nothing standing in front — a hit no more
/// than `tolerance_mm` in front of `t`'s plane, and about as far from `p` as the pixel's ray meets that
/// plane (twice as far, plus the tolerance, for the surface's curvature). The distance test rejects a
/// pixel whose ray slips past an occluder's edge and lands on some far surface — even one in `t`'s plane
/// — while `p`'s own line of sight is blocked.
fn shows(
    shown: Option<(u32, f32)>,
    camera: &Camera,
    px: Pixel,
    t: u32,
    p: DVec3,
    normal: DVec3,
    tolerance_mm: f64,
) -> bool {
    let Some((triangle, depth)) = shown else {
        return true;
    };
    if triangle == t {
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
