//! The ray–triangle test, split for rays that share an origin: what depends only on the triangle and the
//! origin is computed once per triangle, what depends on the direction once per ray.
//!
//! It is Möller–Trumbore rewritten with scalar triple products. With `s = o − v0`:
//! `det = d·(e2 × e1)`, `u = d·(e2 × s) / det`, `v = d·(s × e1) / det`, `t = e2·(s × e1) / det`,
//! so for a fixed origin three dot products and a division per ray decide the hit. Working from the
//! edges keeps the rounding proportional to the triangle's size (a test from the corners relative to the
//! origin would be watertight by construction, but in `f32` its error grows with the square of the
//! distance and gives false hits on small far triangles); cracks along shared edges are closed instead by
//! counting hits up to [`EDGE_MARGIN`] outside the triangle.

/// How far outside a triangle, in barycentric units, a ray still hits it. The barycentric coordinates of
/// a ray near a shared edge come out of `f32` with errors of about 1e-5 at the distances in a colon (tens
/// of mm to triangles of about 1 mm), enough for a ray to miss both neighbours; 1e-4 of a triangle
/// (0.1 µm) is far below anything a pixel resolves, and on a closed surface the ray then hits one of the
/// two neighbours at the same depth.
pub(crate) const EDGE_MARGIN: f32 = 1e-4;

/// Relative slack of every culling test (frusta, distances), which must never discard a triangle the
/// kernel would hit: rays are rounded to `f32` after the frusta are built from them in `f64`, and the
/// kernel's distances carry rounding errors of about 1e-6 of the distance.
pub(crate) const CULL_SLACK: f32 = 1e-5;

/// A triangle as the kernel stores it (mm, `f32`): a corner, the two edges from it, and `e2 × e1`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct KernelTriangle {
    v0: [f32; 3],
    e1: [f32; 3],
    e2: [f32; 3],
    /// `e2 × e1`: minus the lumen-side (counter-clockwise) normal, scaled by twice the area.
    n: [f32; 3],
}

/// Planes tested together by [`KernelTriangle::outside_each`].
pub(crate) const PLANES: usize = 16;

/// [`PLANES`] planes through a common origin by their unit normals, structure-of-arrays.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Planes {
    pub(crate) x: [f32; PLANES],
    pub(crate) y: [f32; PLANES],
    pub(crate) z: [f32; PLANES],
}

/// A triangle seen from one ray origin: the direction-independent part of the test.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SeenFrom {
    n: [f32; 3],
    a: [f32; 3],
    b: [f32; 3],
    t_num: f32,
}

impl KernelTriangle {
    /// The triangle with corners `v0, v1, v2` (counter-clockwise seen from the lumen).
    pub(crate) fn new(v0: [f32; 3], v1: [f32; 3], v2: [f32; 3]) -> Self {
        let (e1, e2) = (sub(v1, v0), sub(v2, v0));
        Self { v0, e1, e2, n: cross(e2, e1) }
    }

    /// Whether the triangle has no area (its corners coincide or are collinear in `f32`).
    pub(crate) fn is_degenerate(&self) -> bool {
        self.n == [0.0; 3]
    }

    /// The direction-independent part of the test for rays from `origin`.
    #[inline(always)]
    pub(crate) fn seen_from(&self, origin: [f32; 3]) -> SeenFrom {
        let s = sub(origin, self.v0);
        let b = cross(s, self.e1);
        SeenFrom { n: self.n, a: cross(self.e2, s), b, t_num: dot(self.e2, b) }
    }

    /// For each of `planes` (unit normals of planes through `origin`): whether the whole triangle, grown
    /// by the kernel's [`EDGE_MARGIN`], lies on its negative side by more than [`CULL_SLACK`] of its
    /// corners' extent from the origin; then no ray on the plane's positive side can hit it. Every plane
    /// at once, branch-free, so that it compiles to SIMD.
    #[inline(always)]
    pub(crate) fn outside_each(&self, origin: [f32; 3], planes: &Planes) -> [bool; PLANES] {
        let a = sub(self.v0, origin);
        let edges = norm1(self.e1) + norm1(self.e2);
        let extent = CULL_SLACK * (norm1(a) + edges) + 2.0 * EDGE_MARGIN * edges;
        let along = |v: [f32; 3], l: usize| planes.x[l] * v[0] + planes.y[l] * v[1] + planes.z[l] * v[2];
        std::array::from_fn(|l| {
            let at_a = along(a, l);
            let (at_1, at_2) = (at_a + along(self.e1, l), at_a + along(self.e2, l));
            let far = if at_1 > at_a { at_1 } else { at_a };
            let far = if at_2 > far { at_2 } else { far };
            far < -extent
        })
    }

    /// Whether the lumen side faces a ray running along `direction`.
    pub(crate) fn faces(&self, direction: [f32; 3]) -> bool {
        dot(self.n, direction) > 0.0
    }
}

impl SeenFrom {
    /// Distance along `direction` to the hit, or infinity for none. Hits reach [`EDGE_MARGIN`] past the
    /// edges; a ray in the triangle's plane gives `det = 0` and non-finite ratios, which every comparison
    /// rejects.
    #[inline(always)]
    pub(crate) fn distance(&self, direction: [f32; 3]) -> f32 {
        self.crossing(direction).distance()
    }

    /// Where the ray along `direction` meets the triangle's plane.
    #[inline(always)]
    pub(crate) fn crossing(&self, direction: [f32; 3]) -> Crossing {
        let inv_det = 1.0 / dot(direction, self.n);
        let u = dot(direction, self.a) * inv_det;
        let v = dot(direction, self.b) * inv_det;
        Crossing { u, v, t: self.t_num * inv_det }
    }
}

/// Where a ray meets a triangle's plane: barycentric `u` (the weight of `v1`), `v` (of `v2`), and the
/// distance `t` along the ray; non-finite for a ray in the plane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Crossing {
    pub(crate) u: f32,
    pub(crate) v: f32,
    pub(crate) t: f32,
}

impl Crossing {
    /// The distance to the hit, or infinity when the crossing is behind the origin or more than
    /// [`EDGE_MARGIN`] outside the triangle (or not finite).
    #[inline(always)]
    pub(crate) fn distance(&self) -> f32 {
        let Self { u, v, t } = *self;
        let inside = (u >= -EDGE_MARGIN) & (v >= -EDGE_MARGIN) & (u + v <= 1.0 + EDGE_MARGIN);
        if inside & (t > 0.0) { t } else { f32::INFINITY }
    }

    /// The triangle's edge beyond which the crossing lies farthest, as the index `e` of the edge
    /// `(v_e, v_{e+1})`: the one opposite the corner of least weight.
    pub(crate) fn edge_beyond(&self) -> usize {
        let w = 1.0 - self.u - self.v;
        if self.v <= self.u && self.v <= w {
            0
        } else if w <= self.u {
            1
        } else {
            2
        }
    }
}

/// Whether a candidate hit `(t, slot)` beats the best so far `(best_t, best_slot)`: nearer wins, and at an
/// exact tie (a ray through a shared edge) the lower BVH slot does, so the answer is a function of the ray
/// alone and not of the order in which a traversal happens to meet the triangles.
#[inline(always)]
pub(crate) fn closer(t: f32, slot: u32, best_t: f32, best_slot: u32) -> bool {
    (t < best_t) | ((t == best_t) & (t < f32::INFINITY) & (slot < best_slot))
}

#[inline(always)]
pub(crate) fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The L1 norm `|x| + |y| + |z|`.
#[inline(always)]
pub(crate) fn norm1(a: [f32; 3]) -> f32 {
    a[0].abs() + a[1].abs() + a[2].abs()
}

#[inline(always)]
pub(crate) fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_inside_and_on_edges_and_misses_outside() {
        let t = KernelTriangle::new([0.0, 0.0, 5.0], [1.0, 0.0, 5.0], [0.0, 1.0, 5.0]);
        let at_corner = t.seen_from([0.0, 0.0, 0.0]).distance([0.0, 0.0, 1.0]);
        assert_eq!(at_corner, 5.0, "on a corner");
        let just_outside = t.seen_from([-0.5 * EDGE_MARGIN, 0.5, 0.0]).distance([0.0, 0.0, 1.0]);
        assert_eq!(just_outside, 5.0, "within the margin");
        assert_eq!(t.seen_from([-2.0 * EDGE_MARGIN, 0.5, 0.0]).distance([0.0, 0.0, 1.0]), f32::INFINITY);
        let down = [0.0, 0.0, 1.0];
        let from = |x: f32, y: f32, z: f32| t.seen_from([x, y, z]);
        assert_eq!(from(0.25, 0.25, 0.0).distance(down), 5.0);
        assert_eq!(from(0.5, 0.5, 0.0).distance(down), 5.0, "on the hypotenuse");
        assert_eq!(from(0.0, 0.5, 0.0).distance(down), 5.0, "on a leg");
        assert_eq!(from(0.75, 0.75, 0.0).distance(down), f32::INFINITY);
        assert_eq!(from(0.25, 0.25, 6.0).distance(down), f32::INFINITY, "behind");
        assert_eq!(from(0.25, 0.25, 0.0).distance([1.0, 0.0, 0.0]), f32::INFINITY, "parallel");
        // Counter-clockwise seen from +z: the front faces a ray coming down from +z, not one from below.
        assert!(t.faces([0.0, 0.0, -1.0]) && !t.faces(down));
        assert!(!t.is_degenerate() && KernelTriangle::new([1.0; 3], [2.0; 3], [3.0; 3]).is_degenerate());
    }

    #[test]
    fn a_ray_near_a_shared_edge_hits_one_of_the_two_triangles() {
        // Two long thin triangles sharing the edge (0,0,60)–(0.5,0.3,60.2), seen from far away at grazing
        // offsets around the edge: each ray must hit exactly one, or both when on the edge itself.
        let (p, q) = ([0.0f32, 0.0, 60.0], [0.5f32, 0.3, 60.2]);
        let left = KernelTriangle::new(p, q, [-0.3, 0.4, 60.1]);
        let right = KernelTriangle::new(q, p, [0.6, -0.2, 59.9]);
        let origin = [0.01, -0.02, 0.0];
        let (l, r) = (left.seen_from(origin), right.seen_from(origin));
        // Away from the shared corners, where the two triangles do not surround the edge.
        for k in 100..1900 {
            let s = k as f32 / 2000.0;
            let on_edge = [p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1]), p[2] + s * (q[2] - p[2])];
            for nudge in [-1e-6f32, -1e-7, 0.0, 1e-7, 1e-6] {
                let target = [on_edge[0] + nudge, on_edge[1] - nudge, on_edge[2]];
                let d = sub(target, origin);
                let hits = u8::from(l.distance(d) < f32::INFINITY) + u8::from(r.distance(d) < f32::INFINITY);
                assert!(hits >= 1, "ray {k} nudged {nudge} slips between the triangles");
            }
        }
    }

    #[test]
    fn ties_go_to_the_lower_slot_and_misses_never_win() {
        assert!(closer(1.0, 9, 2.0, 0));
        assert!(closer(2.0, 3, 2.0, 5) && !closer(2.0, 5, 2.0, 3));
        assert!(!closer(f32::INFINITY, 0, f32::INFINITY, u32::MAX));
    }
}
