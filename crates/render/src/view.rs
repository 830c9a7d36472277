//! `View`: a validated pinhole camera (position, orthonormal look/up, vertical field of view, pixel size) and
//! the primary ray through each pixel centre.

use glam::DVec3;
use serde::Serialize;

/// The largest image side accepted, pixels: keeps one view's buffers (12 bytes a pixel) far below memory.
pub const MAX_VIEW_SIDE: u32 = 16_384;

/// How far `look` and `up` may stray from unit length, and from perpendicular (as a cosine).
const ORTHONORMAL_TOLERANCE: f64 = 1e-6;

/// Why a view could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ViewError {
    /// A vector has a NaN or infinite component.
    #[error("view {field} must be finite, got {value:?}")]
    NonFinite {
        /// Which vector: "position", "look" or "up".
        field: &'static str,
        /// The value given.
        value: [f64; 3],
    },
    /// `look` or `up` is not of unit length.
    #[error("view {field} must be a unit vector, its length is {length}")]
    NotUnit {
        /// Which vector: "look" or "up".
        field: &'static str,
        /// Its length.
        length: f64,
    },
    /// `up` is not perpendicular to `look`.
    #[error("view up must be perpendicular to look, their dot product is {dot}")]
    NotPerpendicular {
        /// `look · up`.
        dot: f64,
    },
    /// A direction to build a frame from is zero or parallel to the up hint.
    #[error("view direction {direction:?} is zero or parallel to the up hint {up_hint:?}: no frame")]
    NoFrame {
        /// The viewing direction given.
        direction: [f64; 3],
        /// The up hint given.
        up_hint: [f64; 3],
    },
    /// The vertical field of view is outside (0°, 180°).
    #[error("view fov_deg must lie strictly between 0 and 180 degrees, got {fov_deg}")]
    FieldOfView {
        /// The value given.
        fov_deg: f64,
    },
    /// A side of the image is zero or above [`MAX_VIEW_SIDE`].
    #[error("view size must be 1..={MAX_VIEW_SIDE} pixels a side, got {width} x {height}")]
    Size {
        /// Width given.
        width: u32,
        /// Height given.
        height: u32,
    },
}

/// A pinhole camera in mm (LPS): where it is, where it looks, which way is up in the image, its vertical
/// field of view and its image size. Only constructible valid: finite, `look` and `up` orthonormal,
/// `0 < fov_deg < 180`, each side `1..=MAX_VIEW_SIDE`.
///
/// Image axes: pixel `(x, y)` with `x` to the right (along `look × up`) and `y` downwards (against `up`),
/// the convention of image files. Serialises with the keys `position`, `look`, `up`, `fov_deg`, `width`,
/// `height`, which the Embree peer (`peers.py rays`) reads as its camera list.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct View {
    position: DVec3,
    look: DVec3,
    up: DVec3,
    fov_deg: f64,
    width: u32,
    height: u32,
}

impl View {
    /// Checks and wraps a camera: `look` and `up` must already be unit vectors, perpendicular to each other.
    pub fn new(
        position: DVec3,
        look: DVec3,
        up: DVec3,
        fov_deg: f64,
        width: u32,
        height: u32,
    ) -> Result<Self, ViewError> {
        for (field, v) in [("position", position), ("look", look), ("up", up)] {
            if !v.is_finite() {
                return Err(ViewError::NonFinite { field, value: v.to_array() });
            }
        }
        for (field, v) in [("look", look), ("up", up)] {
            if (v.length() - 1.0).abs() > ORTHONORMAL_TOLERANCE {
                return Err(ViewError::NotUnit { field, length: v.length() });
            }
        }
        let dot = look.dot(up);
        if dot.abs() > ORTHONORMAL_TOLERANCE {
            return Err(ViewError::NotPerpendicular { dot });
        }
        // `!(a < x && x < b)` also rejects NaN.
        if !(fov_deg > 0.0 && fov_deg < 180.0) {
            return Err(ViewError::FieldOfView { fov_deg });
        }
        if !(1..=MAX_VIEW_SIDE).contains(&width) || !(1..=MAX_VIEW_SIDE).contains(&height) {
            return Err(ViewError::Size { width, height });
        }
        Ok(Self { position, look, up, fov_deg, width, height })
    }

    /// A camera looking along `direction` (any length) with `up` taken as the part of `up_hint`
    /// perpendicular to it (Gram–Schmidt): how a path tangent plus a rough "superior" becomes a view.
    pub fn looking(
        position: DVec3,
        direction: DVec3,
        up_hint: DVec3,
        fov_deg: f64,
        width: u32,
        height: u32,
    ) -> Result<Self, ViewError> {
        let no_frame = || ViewError::NoFrame { direction: direction.to_array(), up_hint: up_hint.to_array() };
        let look = direction.try_normalize().ok_or_else(no_frame)?;
        let up = (up_hint - look * look.dot(up_hint)).try_normalize().ok_or_else(no_frame)?;
        Self::new(position, look, up, fov_deg, width, height)
    }

    /// The same camera at another image size (the field of view stays vertical, so the width is what widens).
    pub fn with_size(&self, width: u32, height: u32) -> Result<Self, ViewError> {
        Self::new(self.position, self.look, self.up, self.fov_deg, width, height)
    }

    /// Camera centre, mm.
    pub fn position(&self) -> DVec3 {
        self.position
    }

    /// Unit viewing direction (the image centre).
    pub fn look(&self) -> DVec3 {
        self.look
    }

    /// Unit up direction of the image, perpendicular to `look`.
    pub fn up(&self) -> DVec3 {
        self.up
    }

    /// Vertical field of view, degrees.
    pub fn fov_deg(&self) -> f64 {
        self.fov_deg
    }

    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Number of pixels, which is the number of primary rays.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The view's pixel rays, with what they share worked out once: the rays every cast of the view
    /// casts, bit for bit, and cheaper per pixel than [`View::ray_direction`].
    pub fn rays(&self) -> PixelRays {
        PixelRays::new(self)
    }

    /// The unit direction of the primary ray through the centre of pixel `(x, y)` (pixels beyond the
    /// image continue its grid).
    ///
    /// The convention is that of `peers.py`'s `camera_rays`, so both cast the same rays (to the last bits
    /// of `f64` arithmetic):
    /// `u = 2 (x + ½) / w − 1`, `v = 1 − 2 (y + ½) / h`, `t = tan(fov/2)`,
    /// `d = normalize(look + u·t·(w/h)·right + v·t·up')` with `right = normalize(look × up)` and
    /// `up' = right × look`.
    pub fn ray_direction(&self, x: u32, y: u32) -> DVec3 {
        let frame = Frame::new(self);
        DVec3::from(frame.direction_at(frame.column(x), frame.row(y)))
    }
}

/// A view's camera frame and the pixel-to-offset maps of its rays.
#[derive(Clone, Copy, Debug)]
struct Frame {
    origin: DVec3,
    look: DVec3,
    right: DVec3,
    up: DVec3,
    /// `tan(fov/2)`.
    t: f64,
    width: f64,
    height: f64,
}

impl Frame {
    fn new(view: &View) -> Self {
        let right = view.look.cross(view.up).normalize();
        Self {
            origin: view.position,
            look: view.look,
            right,
            up: right.cross(view.look),
            t: (view.fov_deg.to_radians() / 2.0).tan(),
            width: f64::from(view.width),
            height: f64::from(view.height),
        }
    }

    /// The horizontal offset `u·t·w/h` of column `x`.
    fn column(&self, x: u32) -> f64 {
        (2.0 * (f64::from(x) + 0.5) / self.width - 1.0) * self.t * self.width / self.height
    }

    /// The vertical offset `v·t` of row `y`.
    fn row(&self, y: u32) -> f64 {
        (1.0 - 2.0 * (f64::from(y) + 0.5) / self.height) * self.t
    }

    /// Unit direction `normalize(look + a·right + b·up)` for a column offset `a` and a row offset `b`.
    /// Plain arithmetic on arrays, so a loop of them runs in SIMD lanes and gives the same bits as one call.
    #[inline(always)]
    fn direction_at(&self, a: f64, b: f64) -> [f64; 3] {
        let (f, r, u) = (self.look, self.right, self.up);
        let d = [f.x + a * r.x + b * u.x, f.y + a * r.y + b * u.y, f.z + a * r.z + b * u.z];
        let inv_len = 1.0 / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        d.map(|c| c * inv_len)
    }
}

/// The per-view constants of ray generation, computed once per view rather than once per pixel: the
/// camera frame and the offset of every image column and row ([`View::rays`]).
#[derive(Clone, Debug)]
pub struct PixelRays {
    frame: Frame,
    columns: Vec<f64>,
    rows: Vec<f64>,
}

impl PixelRays {
    fn new(view: &View) -> Self {
        let frame = Frame::new(view);
        let columns = (0..view.width).map(|x| frame.column(x)).collect();
        let rows = (0..view.height).map(|y| frame.row(y)).collect();
        Self { frame, columns, rows }
    }

    /// The camera centre every ray starts from, mm.
    pub fn origin(&self) -> DVec3 {
        self.frame.origin
    }

    /// The horizontal offset of column `x`.
    pub(crate) fn column(&self, x: u32) -> f64 {
        self.columns[x as usize]
    }

    /// The vertical offset of row `y`.
    pub(crate) fn row(&self, y: u32) -> f64 {
        self.rows[y as usize]
    }

    /// Unit direction through the centre of pixel `(x, y)`, bit for bit [`View::ray_direction`]'s.
    ///
    /// # Panics
    /// If the pixel is outside the image.
    pub fn direction(&self, x: u32, y: u32) -> DVec3 {
        DVec3::from(self.direction_at(self.column(x), self.row(y)))
    }

    /// [`PixelRays::direction`], `None` for a pixel outside the image.
    pub(crate) fn direction_of(&self, x: u32, y: u32) -> Option<DVec3> {
        let (a, b) = (self.columns.get(x as usize)?, self.rows.get(y as usize)?);
        Some(DVec3::from(self.direction_at(*a, *b)))
    }

    /// Unit direction for a column offset `a` and a row offset `b` (see [`PixelRays::column`], [`PixelRays::row`]).
    #[inline(always)]
    pub(crate) fn direction_at(&self, a: f64, b: f64) -> [f64; 3] {
        self.frame.direction_at(a, b)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn ray_direction_matches_a_hand_computed_one() {
        // look +z, up +y: right = (0,0,1) × (0,1,0) = (−1,0,0), up' = right × look = (0,1,0); t = tan 45° = 1.
        let view = View::new(DVec3::ZERO, DVec3::Z, DVec3::Y, 90.0, 4, 2).unwrap();
        // Pixel (0, 0): u = 2·0.5/4 − 1 = −0.75, v = 1 − 2·0.5/2 = 0.5;
        // d ∝ (0,0,1) + (−0.75·1·2)(−1,0,0) + 0.5(0,1,0) = (1.5, 0.5, 1).
        let expected = DVec3::new(1.5, 0.5, 1.0) / 3.5f64.sqrt();
        assert!((view.ray_direction(0, 0) - expected).length() < 1e-15);
        // Pixel (3, 1), the opposite corner: u = 0.75, v = −0.5.
        let expected = DVec3::new(-1.5, -0.5, 1.0) / 3.5f64.sqrt();
        assert!((view.ray_direction(3, 1) - expected).length() < 1e-15);
    }

    #[test]
    fn looking_builds_an_orthonormal_frame() {
        let view =
            View::looking(DVec3::ONE, DVec3::new(0.0, 0.0, 5.0), DVec3::new(0.0, 1.0, 1.0), 60.0, 8, 8);
        let view = view.unwrap();
        assert_eq!((view.look(), view.up()), (DVec3::Z, DVec3::Y));
        let square = view.with_size(3, 5).unwrap();
        assert_eq!((square.width(), square.height(), square.pixel_count()), (3, 5, 15));
    }

    #[test]
    fn rejects_each_kind_of_bad_camera() {
        let err = |p: DVec3, l: DVec3, u: DVec3, fov: f64, w: u32, h: u32| {
            View::new(p, l, u, fov, w, h).expect_err("invalid")
        };
        let (p, l, u) = (DVec3::ZERO, DVec3::Z, DVec3::Y);
        assert!(matches!(err(DVec3::NAN, l, u, 60.0, 4, 4), ViewError::NonFinite { field: "position", .. }));
        assert!(matches!(err(p, l * 2.0, u, 60.0, 4, 4), ViewError::NotUnit { field: "look", .. }));
        assert!(matches!(err(p, l, DVec3::Z, 60.0, 4, 4), ViewError::NotPerpendicular { .. }));
        for fov in [0.0, 180.0, f64::NAN, -5.0] {
            assert!(matches!(err(p, l, u, fov, 4, 4), ViewError::FieldOfView { .. }), "{fov}");
        }
        assert!(matches!(err(p, l, u, 60.0, 0, 4), ViewError::Size { .. }));
        assert!(matches!(err(p, l, u, 60.0, 4, MAX_VIEW_SIDE + 1), ViewError::Size { .. }));
        let e = View::looking(p, DVec3::Z, DVec3::Z * 3.0, 60.0, 4, 4).expect_err("parallel");
        assert!(matches!(e, ViewError::NoFrame { .. }), "{e}");
        assert!(View::looking(p, DVec3::ZERO, u, 60.0, 4, 4).is_err());
    }
}
