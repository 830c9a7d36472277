//! Rasterised ID buffers: per pixel the answer its primary ray gives, found triangle by triangle with a
//! depth buffer over the triangles in the view's frustum. Cheaper than casting when a view has far more
//! pixels than the near part of the scene has triangles, as coverage's many small views down a tube do.

use glam::DVec3;

use crate::cast::IdBuffer;
use crate::kernel::CULL_SLACK;
use crate::scene::NO_SLOT;
use crate::{Scene, View};

/// How close to the camera plane a corner may come before the triangle's outline is clipped there, mm.
/// Only the pixel range to scan depends on it; which pixels a triangle covers does not.
const NEAR_MM: f64 = 1e-6;

/// Reusable buffers for rasterising views one after another (one per worker): the depth buffer, the
/// winning slot per pixel, the triangles in the frustum, and the ID buffer handed out.
#[derive(Debug, Default)]
pub struct Rasterizer {
    /// Per pixel, `1 / z` of the nearest hit so far (`z` the depth along `look`): larger is nearer.
    inverse_depth: Vec<f64>,
    slot: Vec<u32>,
    slots: Vec<u32>,
    stack: Vec<u32>,
    ids: Option<IdBuffer>,
    drawn: usize,
}

/// One triangle set up for a view: its edge functions and inverse depth as affine functions of the
/// pixel index, `f(x, y) = f₀ + fₓ·x + f_y·y`, signed so that a pixel centre is covered when all three
/// edges are `≥ 0`.
#[derive(Clone, Copy, Debug)]
struct Setup {
    edges: [[f64; 3]; 3],
    inverse_depth: [f64; 3],
}

impl Rasterizer {
    /// Empty buffers; they grow to the largest view rasterised.
    pub fn new() -> Self {
        Self::default()
    }

    /// What [`crate::cast_within`] gives for `view` against `scene` with the far plane `far_mm` along
    /// `look`: per pixel the nearest triangle its primary ray meets no farther than the plane, its
    /// distance along the ray and its facing, ties broken by BVH slot. The buffer is valid until the next
    /// call.
    ///
    /// A pixel is covered when its ray passes through the triangle (a test on the signs of the triple
    /// products of the ray with the corners seen from the camera, in `f64`, so shared edges leave no
    /// cracks and triangles straddling the camera plane need no clipping), and the depth compared is
    /// `1/z`, which is affine in the pixel index. The answers differ from the ray kernel's only by
    /// rounding: where a ray passes within about 1e-4 of a triangle's size from an edge (the kernel
    /// counts hits that far outside), or two surfaces meet it at depths equal to `f32` precision.
    pub fn ids_within(&mut self, scene: &Scene<'_>, view: &View, far_mm: f64) -> &IdBuffer {
        let (width, height) = (view.width(), view.height());
        let pixels = view.pixel_count();
        let rays = view.rays();
        let [look, right, up] = rays.axes();
        let ([a0, a1], [b0, b1]) = rays.offset_lines();
        let origin = view.position();
        // NaN becomes 0, as in the cast.
        let far = far_mm.max(0.0);
        // A hit is kept when z ≤ far, widened by the slack as the cast's stops are.
        let nearest_allowed = 1.0 / (far * (1.0 + f64::from(CULL_SLACK)));
        self.inverse_depth.clear();
        self.inverse_depth.resize(pixels, nearest_allowed);
        self.slot.clear();
        self.slot.resize(pixels, NO_SLOT);
        self.slots.clear();
        self.drawn = 0;
        if far <= 0.0 {
            // A far plane at the camera: nothing can be hit.
            return self.finish(scene, view);
        }
        let region = frustum(look, right, up, [a0, a1], [b0, b1], width, height, far);
        let lattice = Lattice::new([a0, a1], [b0, b1], width, height, far);
        scene.slots_in(origin.as_vec3().to_array(), &region, &mut self.slots, &mut self.stack);
        let to_camera = |c: [f32; 3]| {
            let p = DVec3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2])) - origin;
            DVec3::new(p.dot(right), p.dot(up), p.dot(look))
        };
        for &slot in &self.slots {
            let [c0, c1, c2] = scene.kernel_triangle(slot).corners();
            let corners = [to_camera(c0), to_camera(c1), to_camera(c2)];
            // Most triangles of a view are far and smaller than a pixel, and span no pixel centre:
            // the range test is what most of them get.
            let Some([x0, x1, y0, y1]) = lattice.pixel_range(corners) else {
                continue;
            };
            let Some(setup) = Setup::new(corners, [a0, a1], [b0, b1]) else { continue };
            self.drawn += 1;
            for y in y0..=y1 {
                let [e0, e1, e2, w0] = setup.at_row(y);
                let [s0, s1, s2] = setup.edges.map(|e| e[1]);
                let row = y as usize * width as usize;
                for x in x0..=x1 {
                    let x_ = f64::from(x);
                    if e0 + s0 * x_ >= 0.0 && e1 + s1 * x_ >= 0.0 && e2 + s2 * x_ >= 0.0 {
                        let w = w0 + setup.inverse_depth[1] * x_;
                        let i = row + x as usize;
                        if w > self.inverse_depth[i] || (w == self.inverse_depth[i] && slot < self.slot[i]) {
                            (self.inverse_depth[i], self.slot[i]) = (w, slot);
                        }
                    }
                }
            }
        }
        self.finish(scene, view)
    }

    /// Triangles the last view rasterised (those in its frustum whose outline spans a pixel centre).
    pub fn triangles_drawn(&self) -> usize {
        self.drawn
    }

    /// Turns the winning slots into the ID buffer: mesh ids, distances along the rays, facing.
    fn finish(&mut self, scene: &Scene<'_>, view: &View) -> &IdBuffer {
        let (width, height) = (view.width(), view.height());
        let pixels = view.pixel_count();
        let rays = view.rays();
        let mut ids = self.ids.take().unwrap_or_else(|| IdBuffer::misses(width, height));
        ids.reset(width, height);
        for i in 0..pixels {
            let slot = self.slot[i];
            if slot == NO_SLOT {
                continue;
            }
            let (x, y) = ((i % width as usize) as u32, (i / width as usize) as u32);
            let direction = rays.direction(x, y);
            // z = 1/w along look; the ray's unit direction has direction · look of z over the distance.
            let distance = 1.0 / (self.inverse_depth[i] * direction.dot(view.look()));
            let hit = scene.hit(slot, distance as f32, direction.as_vec3().to_array());
            ids.set(i, hit);
        }
        self.ids.insert(ids)
    }
}

impl Setup {
    /// The triangle with corners `q` in camera coordinates (`x` right, `y` up, `z` along look), for the
    /// offsets `a(x) = a₀ + a₁·x`, `b(y) = b₀ + b₁·y` of the pixel rays `(a, b, 1)`. `None` when its plane
    /// passes through the camera (every ray meets it edge-on).
    fn new(q: [DVec3; 3], [a0, a1]: [f64; 2], [b0, b1]: [f64; 2]) -> Option<Self> {
        let det = q[0].dot(q[1].cross(q[2]));
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let sign = det.signum();
        // In pixel-index form: c·(a, b, 1) = c.z + c.x·a₀ + c.y·b₀ + c.x·a₁·x + c.y·b₁·y.
        let affine =
            |c: DVec3, scale: f64| [(c.z + c.x * a0 + c.y * b0) * scale, c.x * a1 * scale, c.y * b1 * scale];
        let edges = [0, 1, 2].map(|i| affine(q[i].cross(q[(i + 1) % 3]), sign));
        // On the plane n · p = det, the ray t·(a, b, 1) lies at t = z = det / (n · (a, b, 1)).
        let normal = (q[1] - q[0]).cross(q[2] - q[0]);
        Some(Self { edges, inverse_depth: affine(normal, 1.0 / det) })
    }

    /// The edge functions and the inverse depth at pixel `(0, y)`.
    fn at_row(&self, y: u32) -> [f64; 4] {
        let y = f64::from(y);
        let [e0, e1, e2] = self.edges.map(|e| e[0] + e[2] * y);
        [e0, e1, e2, self.inverse_depth[0] + self.inverse_depth[2] * y]
    }
}

/// A view's pixel lattice as the range test needs it: pixel `x` sits at the column offset `a₀ + a₁·x`
/// (`a₁ > 0`), pixel `y` at the row offset `b₀ + b₁·y` (`b₁ < 0`), and nothing beyond `far_z` along
/// `look` counts. The reciprocals turn the per-triangle divisions into products; their rounding (a few
/// ulps) is far inside the hair the range is grown by.
#[derive(Clone, Copy, Debug)]
struct Lattice {
    a0: f64,
    b0: f64,
    per_a: f64,
    per_b: f64,
    last: [f64; 2],
    far_z: f64,
}

impl Lattice {
    fn new([a0, a1]: [f64; 2], [b0, b1]: [f64; 2], width: u32, height: u32, far: f64) -> Self {
        let last = [f64::from(width - 1), f64::from(height - 1)];
        Self { a0, b0, per_a: 1.0 / a1, per_b: 1.0 / b1, last, far_z: far * (1.0 + f64::from(CULL_SLACK)) }
    }

    /// The pixel index range `[x₀, x₁, y₀, y₁]` whose centres the outline of the triangle with
    /// camera-space corners `q` may cover: its projection, clipped to `z ≥ NEAR_MM`, grown by a hair for
    /// rounding and cut to the image. `None` when nothing of it lies in front of the camera, all of it
    /// lies beyond the far plane, or the range holds no pixel centre.
    ///
    /// Most triangles of a view are far and smaller than a pixel and span no pixel centre, so this is
    /// all most of them get: the common case (every corner in front) takes three reciprocals and plain
    /// comparisons.
    #[inline(always)]
    fn pixel_range(&self, q: [DVec3; 3]) -> Option<[u32; 4]> {
        if q[0].z > self.far_z && q[1].z > self.far_z && q[2].z > self.far_z {
            return None;
        }
        let ([a_lo, b_lo], [a_hi, b_hi]) = if q[0].z >= NEAR_MM && q[1].z >= NEAR_MM && q[2].z >= NEAR_MM {
            projected(q)
        } else {
            clipped(q)?
        };
        let (x0, x1) = span((a_lo - self.a0) * self.per_a, (a_hi - self.a0) * self.per_a, self.last[0])?;
        // b₁ < 0: the highest offset is the lowest row.
        let (y0, y1) = span((b_hi - self.b0) * self.per_b, (b_lo - self.b0) * self.per_b, self.last[1])?;
        Some([x0, x1, y0, y1])
    }
}

/// The bounding box `([a, b] low, [a, b] high)` of the projections `(x/z, y/z)` of corners all in front.
#[inline(always)]
fn projected(q: [DVec3; 3]) -> ([f64; 2], [f64; 2]) {
    let at = |p: DVec3| {
        let w = 1.0 / p.z;
        [p.x * w, p.y * w]
    };
    let [p, r, s] = [at(q[0]), at(q[1]), at(q[2])];
    let low = |i: usize| lesser(lesser(p[i], r[i]), s[i]);
    let high = |i: usize| greater(greater(p[i], r[i]), s[i]);
    ([low(0), low(1)], [high(0), high(1)])
}

/// [`projected`] for a triangle reaching behind `z = NEAR_MM`: the box of the part in front, `None`
/// when no part is.
#[cold]
fn clipped(q: [DVec3; 3]) -> Option<([f64; 2], [f64; 2])> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let mut take = |p: DVec3| {
        let (a, b) = (p.x / p.z, p.y / p.z);
        (lo, hi) = ([lesser(lo[0], a), lesser(lo[1], b)], [greater(hi[0], a), greater(hi[1], b)]);
    };
    for i in 0..3 {
        let (p, r) = (q[i], q[(i + 1) % 3]);
        if p.z >= NEAR_MM {
            take(p);
        }
        if (p.z < NEAR_MM) != (r.z < NEAR_MM) {
            take(p + (r - p) * ((NEAR_MM - p.z) / (r.z - p.z)));
        }
    }
    (lo[0] <= hi[0]).then_some((lo, hi))
}

/// The pixel indices `first ..= last` in `[0, last_index]` whose centres lie in `[from, to]` (pixel
/// units) grown by a relative hair; `None` when there are none.
#[inline(always)]
fn span(from: f64, to: f64, last_index: f64) -> Option<(u32, u32)> {
    let hair = 1e-9 * (1.0 + greater(from.abs(), to.abs()));
    // Cut to the image first, so the integer conversions below are exact floors.
    let (from, to) = (greater(from - hair, -1.0), lesser(to + hair, last_index + 1.0));
    let first = floor(from) + i64::from(floor_f(from) < from);
    let last = lesser(floor_f(to), last_index) as i64;
    (first.max(0) <= last).then_some((first.max(0) as u32, last as u32))
}

/// The lesser of two numbers that are not NaN, as one instruction (`f64::min` also orders NaNs, which
/// costs a compare and blends on every call).
#[inline(always)]
fn lesser(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// The greater of two numbers that are not NaN (see [`lesser`]).
#[inline(always)]
fn greater(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// The region a view's pixel centres can see up to `far` along `look`, as half-spaces `n · x ≥ c`
/// relative to the camera: the four sides of the pyramid through the rays one pixel outside the image's
/// corner pixels (a pixel of room for rounding), the camera plane and the far plane (slackened as the
/// cast's stops are).
#[allow(clippy::too_many_arguments)]
fn frustum(
    look: DVec3,
    right: DVec3,
    up: DVec3,
    [a0, a1]: [f64; 2],
    [b0, b1]: [f64; 2],
    width: u32,
    height: u32,
    far: f64,
) -> [([f32; 3], f32); 6] {
    let (left, right_edge) = (a0 - a1, a0 + a1 * f64::from(width));
    let (top, bottom) = (b0 - b1, b0 + b1 * f64::from(height));
    let ray = |a: f64, b: f64| look + right * a + up * b;
    let corners = [ray(left, top), ray(right_edge, top), ray(right_edge, bottom), ray(left, bottom)];
    let side = |i: usize| {
        let n = corners[i].cross(corners[(i + 1) % 4]);
        let n = if n.dot(look) < 0.0 { -n } else { n };
        (n.normalize_or_zero().as_vec3().to_array(), 0.0)
    };
    let look32 = look.as_vec3().to_array();
    let beyond = (-far * (1.0 + f64::from(CULL_SLACK))) as f32;
    [side(0), side(1), side(2), side(3), (look32, 0.0), (look32.map(|c| -c), beyond)]
}

/// `⌊v⌋` for `v` in `[-1, 2³²]`, by truncation: `f64::floor` is a library call on the baseline x86-64
/// target, and this runs four times a triangle.
#[inline(always)]
fn floor(v: f64) -> i64 {
    let t = v as i64;
    t - i64::from((t as f64) > v)
}

/// [`floor`] as a float.
#[inline(always)]
fn floor_f(v: f64) -> f64 {
    floor(v) as f64
}
