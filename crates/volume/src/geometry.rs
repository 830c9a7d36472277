//! Where a voxel grid sits in the patient: origin, spacing and direction, in millimetres, LPS.
//!
//! Conventions (the same as ITK and DICOM):
//! - Continuous index `(i, j, k)`: `i` runs fastest in memory (the image's x/column axis), `k` slowest
//!   (slices). Voxel centres sit at integer indices.
//! - Physical point `p = origin + direction · (spacing ⊙ (i, j, k))`, in millimetres, in the patient's LPS
//!   frame (+x towards the patient's Left, +y Posterior, +z Superior).
//! - `direction` holds the unit direction of the `i`, `j`, `k` axes as its columns. It must be a rotation
//!   or a reflection (orthonormal), which we check, since a shear here silently distorts every distance.

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// How far `directionᵀ·direction` may stray from the identity; headers store cosines as `f32`.
const ORTHONORMAL_TOLERANCE: f64 = 1e-4;

/// The placement of a voxel grid in physical space. Only constructible valid (see [`Geometry::new`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawGeometry", into = "RawGeometry")]
pub struct Geometry {
    origin: DVec3,
    spacing: DVec3,
    direction: DMat3,
}

/// The problems a geometry can have.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryError {
    /// A spacing is zero, negative, NaN or infinite.
    #[error("voxel spacing must be finite and positive, got {0:?} mm")]
    BadSpacing([f64; 3]),
    /// The origin has a NaN or infinite coordinate.
    #[error("origin must be finite, got {0:?} mm")]
    BadOrigin([f64; 3]),
    /// The direction matrix is not a rotation or reflection.
    #[error("direction matrix is not orthonormal (columns {0:?})")]
    BadDirection([[f64; 3]; 3]),
}

impl Geometry {
    /// A validated geometry: spacing finite and > 0, origin finite, direction orthonormal.
    pub fn new(origin: DVec3, spacing: DVec3, direction: DMat3) -> Result<Self, GeometryError> {
        if !spacing.is_finite() || spacing.min_element() <= 0.0 {
            return Err(GeometryError::BadSpacing(spacing.to_array()));
        }
        if !origin.is_finite() {
            return Err(GeometryError::BadOrigin(origin.to_array()));
        }
        let gram = direction.transpose() * direction;
        if !direction.is_finite() || !gram.abs_diff_eq(DMat3::IDENTITY, ORTHONORMAL_TOLERANCE) {
            return Err(GeometryError::BadDirection(direction.to_cols_array_2d()));
        }
        Ok(Self { origin, spacing, direction })
    }

    /// A grid whose axes are the LPS axes.
    pub fn axis_aligned(origin: DVec3, spacing: DVec3) -> Result<Self, GeometryError> {
        Self::new(origin, spacing, DMat3::IDENTITY)
    }

    /// Physical position of voxel index `(0, 0, 0)`, mm.
    pub fn origin(&self) -> DVec3 {
        self.origin
    }

    /// Distance between voxel centres along `i`, `j`, `k`, mm.
    pub fn spacing(&self) -> DVec3 {
        self.spacing
    }

    /// Unit directions of the `i`, `j`, `k` axes (columns), LPS.
    pub fn direction(&self) -> DMat3 {
        self.direction
    }

    /// Volume of one voxel, mm³.
    pub fn voxel_volume_mm3(&self) -> f64 {
        self.spacing.x * self.spacing.y * self.spacing.z
    }

    /// Continuous index `(i, j, k)` → physical point, mm.
    pub fn index_to_physical(&self, ijk: DVec3) -> DVec3 {
        self.origin + self.direction * (self.spacing * ijk)
    }

    /// Physical point, mm → continuous index `(i, j, k)`. The inverse of [`Self::index_to_physical`].
    pub fn physical_to_index(&self, p: DVec3) -> DVec3 {
        // The direction is orthonormal, so its inverse is its transpose.
        (self.direction.transpose() * (p - self.origin)) / self.spacing
    }

    /// The same grid placement with a different spacing: for resampled or decimated grids.
    pub fn with_spacing(&self, spacing: DVec3) -> Result<Self, GeometryError> {
        Self::new(self.origin, spacing, self.direction)
    }
}

/// The serialised form, checked on the way in so a JSON file cannot smuggle in a bad geometry.
#[derive(Serialize, Deserialize)]
struct RawGeometry {
    origin_mm: [f64; 3],
    spacing_mm: [f64; 3],
    /// Columns: directions of the i, j, k axes.
    direction: [[f64; 3]; 3],
}

impl TryFrom<RawGeometry> for Geometry {
    type Error = GeometryError;
    fn try_from(raw: RawGeometry) -> Result<Self, Self::Error> {
        Geometry::new(
            DVec3::from(raw.origin_mm),
            DVec3::from(raw.spacing_mm),
            DMat3::from_cols_array_2d(&raw.direction),
        )
    }
}

impl From<Geometry> for RawGeometry {
    fn from(g: Geometry) -> Self {
        RawGeometry {
            origin_mm: g.origin.to_array(),
            spacing_mm: g.spacing.to_array(),
            direction: g.direction.to_cols_array_2d(),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn oblique() -> Geometry {
        let rot = DMat3::from_rotation_z(0.3) * DMat3::from_rotation_x(-0.2);
        Geometry::new(DVec3::new(-120.0, 35.5, 900.0), DVec3::new(0.74, 0.74, 2.5), rot).unwrap()
    }

    #[test]
    fn index_physical_round_trip() {
        let g = oblique();
        let ijk = DVec3::new(12.25, 400.0, 17.5);
        let back = g.physical_to_index(g.index_to_physical(ijk));
        assert!((back - ijk).length() < 1e-9, "{back:?}");
    }

    #[test]
    fn index_axis_steps_are_spacing_long() {
        let g = oblique();
        let step = g.index_to_physical(DVec3::Z) - g.index_to_physical(DVec3::ZERO);
        assert!((step.length() - 2.5).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_spacing_origin_direction() {
        let o = DVec3::ZERO;
        for s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = Geometry::axis_aligned(o, DVec3::new(1.0, s, 1.0)).unwrap_err();
            assert!(matches!(e, GeometryError::BadSpacing(_)), "{e}");
        }
        let e = Geometry::axis_aligned(DVec3::new(f64::NAN, 0.0, 0.0), DVec3::ONE).unwrap_err();
        assert!(matches!(e, GeometryError::BadOrigin(_)));
        let shear = DMat3::from_cols(DVec3::X, DVec3::new(0.5, 1.0, 0.0), DVec3::Z);
        let e = Geometry::new(o, DVec3::ONE, shear).unwrap_err();
        assert!(matches!(e, GeometryError::BadDirection(_)));
    }

    #[test]
    fn json_round_trip_and_validation() {
        let g = oblique();
        let text = serde_json::to_string(&g).unwrap();
        let back: Geometry = serde_json::from_str(&text).unwrap();
        assert_eq!(g, back);
        let bad = text.replace("0.74", "-0.74");
        assert!(serde_json::from_str::<Geometry>(&bad).is_err());
    }
}
