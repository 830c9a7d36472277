//! `Camera`: a [`View`] prepared for the "seen" criterion — projection of a surface point to its pixel,
//! the pixel footprint, the pixel-centre rays (render's convention), and the region a resolved point can
//! lie in.

use flyover_render::{PixelRays, View};
use glam::DVec3;

use crate::pass::NormalCone;

/// Widening of [`Camera::may_resolve`]'s bound on the facing term, relative to the distances it comes
/// from: far above the rounding of that bound and of the test in [`Camera::resolve`].
const FACING_SLACK: f64 = 1e-9;

/// A pixel of a view's image, `x` to the right, `y` downwards.
pub(crate) type Pixel = (u32, u32);

/// The per-view constants of the criterion.
#[derive(Clone, Debug)]
pub(crate) struct Camera {
    view: View,
    /// The view's pixel rays, as render casts them.
    rays: PixelRays,
    position: DVec3,
    look: DVec3,
    /// `normalize(look × up)`, as render builds it.
    right: DVec3,
    /// `right × look`.
    up: DVec3,
    /// `tan(fov / 2)`.
    tan_half: f64,
    aspect: f64,
    width: u32,
    height: u32,
    /// Side of one (square) pixel on the image plane at unit distance.
    pixel: f64,
    max_footprint_mm2: f64,
}

impl Camera {
    pub(crate) fn new(view: &View, max_footprint_mm2: f64) -> Self {
        let right = view.look().cross(view.up()).normalize();
        let tan_half = (view.fov_deg().to_radians() / 2.0).tan();
        Self {
            view: *view,
            rays: view.rays(),
            position: view.position(),
            look: view.look(),
            right,
            up: right.cross(view.look()),
            tan_half,
            aspect: f64::from(view.width()) / f64::from(view.height()),
            width: view.width(),
            height: view.height(),
            pixel: 2.0 * tan_half / f64::from(view.height()),
            max_footprint_mm2,
        }
    }

    /// The view this is the camera of.
    pub(crate) fn view(&self) -> &View {
        &self.view
    }

    /// Camera centre, mm.
    pub(crate) fn position(&self) -> DVec3 {
        self.position
    }

    /// The criterion without occlusion: the pixel that point `p` of a surface with unit normal `normal`
    /// (into the lumen) projects into, if `p` lies in front of the camera and inside the image, the
    /// surface faces the camera, and one pixel covers at most the allowed area of surface there.
    ///
    /// With `z` the depth along `look` and `f = normal · (camera − p)`, one pixel (side `s` at unit
    /// distance) covers `s² z³ / f` mm² of surface at `p`: the solid angle of a pixel off-axis and the
    /// foreshortening of the surface, in one expression.
    ///
    /// The tests run in the order that rejects soonest what the scans meet: in one run of the clinical
    /// phantom's coverage stage, of the samples not yet seen that the scans read, 11.4 M face away from
    /// the camera, 6.1 M are too far for the footprint and only 3.9 M fall outside the image, so the
    /// facing and footprint tests come before the projection and its two divisions (the normal is
    /// fetched only for a point in front of the camera).
    #[inline(always)]
    pub(crate) fn resolve(&self, p: DVec3, normal: impl FnOnce() -> DVec3) -> Option<Pixel> {
        let rel = p - self.position;
        let z = rel.dot(self.look);
        if z <= 0.0 {
            return None;
        }
        let facing = -normal().dot(rel);
        if facing <= 0.0 || self.pixel * self.pixel * z * z * z > self.max_footprint_mm2 * facing {
            return None;
        }
        let x = (rel.dot(self.right) / (z * self.tan_half * self.aspect) + 1.0) * 0.5 * f64::from(self.width);
        let y = (1.0 - rel.dot(self.up) / (z * self.tan_half)) * 0.5 * f64::from(self.height);
        if !(x >= 0.0 && x < f64::from(self.width) && y >= 0.0 && y < f64::from(self.height)) {
            return None;
        }
        Some((x as u32, y as u32))
    }

    /// Whether some point of the box `[lo, hi]` with a unit normal in `cone` may pass [`Camera::resolve`]
    /// (`ball`, centre `m` and radius `ρ`, holds the box). False only when none can face the camera with
    /// one pixel covering at most the allowed area.
    ///
    /// For `p` in the ball and `n` in the cone, the facing term `n · (c − p)` is at most
    /// `n · (c − m) + ρ`, and `n · (c − m)` at most `|c − m| cos(φ − β)` for `φ` the angle from the
    /// cone's axis to `c − m`, once `φ > β` (`|c − m|` before). The footprint `s² z³` is at least that of
    /// the box's nearest depth `z`, when that is in front of the camera.
    #[inline]
    pub(crate) fn may_resolve(&self, ball: (DVec3, f64), lo: DVec3, hi: DVec3, cone: NormalCone) -> bool {
        let (m, rho) = ball;
        let to_camera = self.position - m;
        let distance = to_camera.length();
        let cos_phi = cone.axis.dot(to_camera) / distance.max(f64::MIN_POSITIVE);
        let towards = if cos_phi >= cone.cos_half {
            1.0
        } else {
            let sin_phi = (1.0 - cos_phi * cos_phi).max(0.0).sqrt();
            cos_phi * cone.cos_half + sin_phi * cone.sin_half
        };
        let facing = distance * towards + rho + FACING_SLACK * (distance + rho);
        if facing <= 0.0 {
            return false;
        }
        // The nearest depth of the box along `look`: its corner farthest against it.
        let near = DVec3::select(self.look.cmpge(DVec3::ZERO), lo, hi);
        let z = (near - self.position).dot(self.look);
        z <= 0.0 || self.pixel * self.pixel * z * z * z <= self.max_footprint_mm2 * facing
    }

    /// Unit direction of the ray through the centre of pixel `(x, y)`: the one the ID buffers are cast
    /// with, bit for bit.
    pub(crate) fn pixel_ray(&self, (x, y): Pixel) -> DVec3 {
        self.rays.direction(x, y)
    }

    /// The view's pixel rays.
    pub(crate) fn rays(&self) -> &PixelRays {
        &self.rays
    }

    /// The deepest a resolved point can be along `look`, mm. A resolved point has `s² z³ ≤ F f` with
    /// `f ≤ r = z / cos α`, so `z² ≤ F / (s² cos α)`, largest at the image corners.
    pub(crate) fn max_depth(&self) -> f64 {
        let corner = self.tan_half * (self.aspect * self.aspect + 1.0).sqrt();
        let cos_corner = 1.0 / (1.0 + corner * corner).sqrt();
        (self.max_footprint_mm2 / cos_corner).sqrt() / self.pixel
    }

    /// The four edges of the view pyramid from the camera centre, reaching the deepest resolved depth.
    fn corner_rays(&self) -> [DVec3; 4] {
        let (h, v) = (self.right * (self.tan_half * self.aspect), self.up * self.tan_half);
        let depth = self.max_depth();
        [h + v, h - v, -h - v, -h + v].map(|c| (self.look + c) * depth)
    }

    /// The region a resolved point can lie in: the view pyramid cut at the deepest resolved depth.
    pub(crate) fn reach(&self) -> Reach {
        let corners = self.corner_rays();
        let (lo, hi) = corners.iter().fold((self.position, self.position), |(lo, hi), &c| {
            (lo.min(self.position + c), hi.max(self.position + c))
        });
        let mut planes = [(DVec3::ZERO, 0.0); 6];
        for (i, plane) in planes.iter_mut().take(4).enumerate() {
            let n = corners[i].cross(corners[(i + 1) % 4]);
            let n = if n.dot(self.look) < 0.0 { -n } else { n };
            *plane = (n, n.dot(self.position));
        }
        planes[4] = (self.look, self.look.dot(self.position));
        planes[5] = (-self.look, -self.look.dot(self.position) - self.max_depth());
        Reach { lo, hi, planes }
    }
}

/// The region of space a view can resolve a point in: its bounding box and its bounding planes (the four
/// sides of the view pyramid, the camera's image side and the deepest resolved depth), normals inwards.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Reach {
    lo: DVec3,
    hi: DVec3,
    planes: [(DVec3, f64); 6],
}

impl Reach {
    /// The bounding box, mm.
    pub(crate) fn bounds(&self) -> (DVec3, DVec3) {
        (self.lo, self.hi)
    }

    /// Whether the box `[lo, hi]` may hold a resolved point: false only when it lies wholly outside one
    /// of the bounding planes.
    #[inline]
    pub(crate) fn may_hold(&self, lo: DVec3, hi: DVec3) -> bool {
        self.planes.iter().all(|&(n, offset)| {
            // The box corner farthest along the plane's inward normal.
            let far = DVec3::select(n.cmpge(DVec3::ZERO), hi, lo);
            n.dot(far) >= offset
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn view(w: u32, h: u32) -> View {
        let look = DVec3::new(0.3, -0.2, 1.0).normalize();
        View::looking(DVec3::new(1.0, 2.0, 3.0), look, DVec3::Y, 70.0, w, h).unwrap()
    }

    #[test]
    fn pixel_rays_are_renders_and_points_on_them_project_back_to_their_pixel() {
        let v = view(40, 30);
        let camera = Camera::new(&v, f64::INFINITY);
        for (x, y) in [(0, 0), (39, 29), (17, 4), (20, 15)] {
            let d = camera.pixel_ray((x, y));
            assert_eq!(d, v.ray_direction(x, y), "{x} {y}");
            // A surface facing the camera, 25 mm down that ray.
            let p = v.position() + d * 25.0;
            assert_eq!(camera.resolve(p, || -d), Some((x, y)));
            assert_eq!(camera.resolve(p, || d), None, "back-facing");
        }
        assert_eq!(camera.resolve(v.position() - v.look() * 5.0, || v.look()), None, "behind the camera");
    }

    #[test]
    fn footprint_limits_depth_and_grazing() {
        let v = View::new(DVec3::ZERO, DVec3::Z, DVec3::Y, 90.0, 100, 100).unwrap();
        // s = 2/100: a pixel on the axis covers s² z² mm² of a facing surface; 1 mm² at z = 50 mm.
        let camera = Camera::new(&v, 1.0);
        assert!(camera.resolve(DVec3::new(0.0, 0.0, 49.9), || -DVec3::Z).is_some());
        assert!(camera.resolve(DVec3::new(0.0, 0.0, 50.1), || -DVec3::Z).is_none());
        // Tilted by 60°: twice the footprint, so half the area per pixel is reached at z = 50 / √2.
        let tilted = DVec3::new(0.0, 60f64.to_radians().sin(), -60f64.to_radians().cos());
        assert!(camera.resolve(DVec3::new(0.0, 0.0, 35.3), || tilted).is_some());
        assert!(camera.resolve(DVec3::new(0.0, 0.0, 35.5), || tilted).is_none());
    }

    #[test]
    fn a_cluster_ruled_out_holds_no_resolved_point() {
        // Patches of 4 × 4 points, each point with its own normal, scattered around a camera: wherever
        // one point resolves, the patch's ball, box and normal cone must not be ruled out.
        let v = view(64, 48);
        let camera = Camera::new(&v, 0.5);
        let (mut ruled_out, mut resolving) = (0, 0);
        for i in 0..4000 {
            let t = f64::from(i);
            let centre = v.position()
                + DVec3::new((t * 0.37).sin(), (t * 0.71).cos(), (t * 0.13).sin() + 0.6) * (5.0 + t * 0.012);
            let facing = DVec3::new((t * 1.3).sin(), (t * 0.9).cos(), (t * 2.1).sin()).normalize();
            let spread = 0.05 + (t * 0.17).sin().abs() * 0.6;
            let (mut points, mut normals) = (Vec::new(), Vec::new());
            for k in 0..16 {
                let (a, b) = (f64::from(k % 4) - 1.5, f64::from(k / 4) - 1.5);
                points.push(centre + DVec3::new(a, b, 0.3 * a * b) * (0.5 + (t * 0.3).cos().abs()));
                normals.push((facing + DVec3::new(a, b, -a) * spread).normalize());
            }
            let (lo, hi) = points
                .iter()
                .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
            let ball = ((lo + hi) * 0.5, (hi - lo).length() * 0.5);
            let cone = NormalCone::around(normals.iter().copied()).unwrap();
            let resolves = points.iter().zip(&normals).any(|(&p, &n)| camera.resolve(p, || n).is_some());
            let may = camera.may_resolve(ball, lo, hi, cone);
            assert!(may || !resolves, "patch {i} ruled out but it resolves");
            ruled_out += usize::from(!may);
            resolving += usize::from(resolves);
        }
        assert!(ruled_out > 1000 && resolving > 200, "{ruled_out} ruled out, {resolving} resolving");
    }

    #[test]
    fn reach_region_holds_every_resolved_point() {
        let v = view(32, 24);
        let camera = Camera::new(&v, 0.5);
        let reach = camera.reach();
        let (lo, hi) = reach.bounds();
        let mut resolved = 0;
        for i in 0..20_000 {
            let t = f64::from(i);
            let p = v.position()
                + DVec3::new((t * 0.37).sin(), (t * 0.71).cos(), (t * 0.13).sin() + 0.5) * (t * 0.006);
            let n = (v.position() - p).normalize_or_zero();
            if camera.resolve(p, || n).is_some() {
                resolved += 1;
                assert!(p.cmpge(lo).all() && p.cmple(hi).all(), "{p}");
                let cell = 0.5;
                assert!(reach.may_hold(p - DVec3::splat(cell), p + DVec3::splat(cell)), "{p}");
            }
        }
        assert!(resolved > 300, "{resolved}");
        assert!(!reach.may_hold(v.position() - v.look() * 10.0 - DVec3::ONE, v.position() - v.look() * 9.0));
    }
}
