//! `Camera`: a pinhole camera (position, unit look and up directions, vertical field of view), and what a
//! frame of a camera path shows.

use glam::DVec3;
use serde::Serialize;

use crate::CameraError;

/// A pinhole camera, mm and LPS: `up` is a unit vector perpendicular to the unit `look`, and the vertical
/// field of view lies strictly between 0° and 180°. Only constructible valid.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Camera {
    position: DVec3,
    look: DVec3,
    up: DVec3,
    fov_deg: f64,
}

impl Camera {
    /// A camera at `position` looking along `look` (any length but zero), with `up` made perpendicular to
    /// it (it must not be parallel to `look`), both normalised.
    pub fn new(position: DVec3, look: DVec3, up: DVec3, fov_deg: f64) -> Result<Self, CameraError> {
        check_fov(fov_deg)?;
        let finite = position.is_finite() && look.is_finite() && up.is_finite();
        let look_unit = look.try_normalize();
        let up_unit = look_unit.and_then(|l| (up - up.dot(l) * l).try_normalize());
        match (finite, look_unit, up_unit) {
            (true, Some(look), Some(up)) => Ok(Self { position, look, up, fov_deg }),
            _ => Err(CameraError::BadCamera {
                position: position.to_array(),
                look: look.to_array(),
                up: up.to_array(),
            }),
        }
    }

    /// Where the camera is, mm.
    pub fn position(&self) -> DVec3 {
        self.position
    }

    /// The unit viewing direction.
    pub fn look(&self) -> DVec3 {
        self.look
    }

    /// The unit up direction, perpendicular to [`Self::look`].
    pub fn up(&self) -> DVec3 {
        self.up
    }

    /// The vertical field of view, degrees.
    pub fn fov_deg(&self) -> f64 {
        self.fov_deg
    }

    /// The unit direction to the right of the image: `look × up`.
    pub fn right(&self) -> DVec3 {
        self.look.cross(self.up)
    }
}

/// How far a stored direction's length (or two directions' dot product) may stray from 1 (from 0): what
/// normalising in double precision leaves.
const UNIT_TOLERANCE: f64 = 1e-9;

/// Rebuilding a camera from stored parts (e.g. a pipeline's cache): the directions are taken as they are,
/// not normalised again, so a stored camera comes back bit for bit.
impl Camera {
    /// A camera from a finite position, unit `look`, unit `up` perpendicular to it, and a field of view in
    /// (0°, 180°).
    pub fn from_unit(position: DVec3, look: DVec3, up: DVec3, fov_deg: f64) -> Result<Self, CameraError> {
        check_fov(fov_deg)?;
        let unit = |v: DVec3| v.is_finite() && (v.length() - 1.0).abs() <= UNIT_TOLERANCE;
        if position.is_finite() && unit(look) && unit(up) && look.dot(up).abs() <= UNIT_TOLERANCE {
            Ok(Self { position, look, up, fov_deg })
        } else {
            Err(CameraError::BadCamera {
                position: position.to_array(),
                look: look.to_array(),
                up: up.to_array(),
            })
        }
    }
}

/// A field of view must be finite and strictly between 0° and 180°.
pub(crate) fn check_fov(fov_deg: f64) -> Result<(), CameraError> {
    if fov_deg.is_finite() && fov_deg > 0.0 && fov_deg < 180.0 {
        Ok(())
    } else {
        Err(CameraError::BadParameter { name: "fov_deg", value: fov_deg, reason: "must lie in (0°, 180°)" })
    }
}

/// Which way a fly-through travels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// From the rectum to the caecum, looking along `+t`.
    Antegrade,
    /// From the caecum to the rectum, looking along `−t`.
    Retrograde,
}

/// What a frame shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum View {
    /// A fly-over camera above one half (1 or 2), the other half removed.
    FlyOver {
        /// 1 or 2.
        half: u8,
    },
    /// A fly-through camera on the centerline.
    FlyThrough {
        /// The direction of travel.
        direction: Direction,
    },
}

/// One frame of a camera path.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Frame {
    /// The camera.
    pub camera: Camera,
    /// What it shows.
    pub view: View,
    /// The centerline point the camera belongs to.
    pub centerline_index: usize,
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn up_is_made_perpendicular_and_unit() {
        let c = Camera::new(DVec3::ONE, DVec3::new(0.0, 0.0, 2.0), DVec3::new(0.0, 3.0, 1.0), 60.0).unwrap();
        assert_eq!((c.look(), c.up(), c.right()), (DVec3::Z, DVec3::Y, DVec3::new(-1.0, 0.0, 0.0)));
    }

    #[test]
    fn bad_cameras_are_refused() {
        let ok = |look, up, fov| Camera::new(DVec3::ZERO, look, up, fov).is_ok();
        assert!(!ok(DVec3::ZERO, DVec3::Y, 90.0));
        assert!(!ok(DVec3::Z, DVec3::new(0.0, 0.0, -4.0), 90.0));
        assert!(!ok(DVec3::Z, DVec3::new(f64::NAN, 1.0, 0.0), 90.0));
        for fov in [0.0, 180.0, -10.0, f64::NAN] {
            assert!(!ok(DVec3::Z, DVec3::Y, fov), "{fov}");
        }
        assert!(ok(DVec3::Z, DVec3::Y, 179.0));
    }
}
