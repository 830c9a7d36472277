//! `Sight`: whether the straight line from a centerline point to a surface point stays in the lumen, by
//! sphere tracing through the distance field. This is the guard against a nearest centerline point that
//! lies in another loop of the colon, behind a wall.

use flyover_centerline::DistanceField;
use glam::DVec3;

/// The line-of-sight test, with its tolerances in mm.
pub(crate) struct Sight<'a> {
    field: &'a DistanceField,
    spacing: DVec3,
    /// The stretch next to the surface point that is not checked: the surface (the CT iso level) lies a
    /// little outside the lumen mask (the air threshold), so the last bit of any line to it leaves the mask.
    margin_mm: f64,
    /// Half the diagonal of a voxel: a voxel whose centre is farther than `D + this` from a point cannot
    /// contain it.
    half_diagonal_mm: f64,
    /// The shortest step: at most half the smallest spacing, so no wall of two voxels or more is skipped.
    min_step_mm: f64,
}

impl<'a> Sight<'a> {
    /// A test on `field`, not checking the last `margin_voxels` (in units of the largest spacing) of a line.
    pub(crate) fn new(field: &'a DistanceField, margin_voxels: f64) -> Self {
        let spacing = field.geometry().spacing();
        Self {
            field,
            spacing,
            margin_mm: margin_voxels * spacing.max_element(),
            half_diagonal_mm: spacing.length() / 2.0,
            min_step_mm: spacing.min_element() / 2.0,
        }
    }

    /// Whether every point of the segment `from → to`, except its last [`Self::margin_mm`], lies in a lumen
    /// voxel (the voxel whose centre is nearest).
    ///
    /// Sphere tracing: at a point `x` in lumen voxel `v`, no non-lumen voxel reaches closer than
    /// `D(v) − |x − v| − half diagonal`, so the walk may jump that far; near the wall it creeps on in steps of
    /// half a voxel and stops at the first non-lumen voxel. The walk runs in continuous index coordinates,
    /// where the line is `a + s b` (`s` in mm), so each step costs one look-up.
    pub(crate) fn clear(&self, from: DVec3, to: DVec3) -> bool {
        let length = from.distance(to);
        let end = length - self.margin_mm;
        if end <= 0.0 {
            return true;
        }
        let geometry = self.field.geometry();
        let a = geometry.physical_to_index(from);
        let b = geometry.physical_to_index(from + (to - from) / length) - a;
        let dims = self.field.dims();
        let mut s = 0.0;
        while s < end {
            let x = a + s * b;
            let v = x.round();
            if v.min_element() < 0.0 || (0..3).any(|i| v[i] >= dims[i] as f64) {
                return false;
            }
            let d = self.field.distance_at_voxel([v.x as usize, v.y as usize, v.z as usize]).unwrap_or(0.0);
            if d <= 0.0 {
                return false;
            }
            // The direction is orthonormal, so index offsets scaled by the spacing are millimetres.
            let safe = d - ((x - v) * self.spacing).length() - self.half_diagonal_mm;
            s += safe.max(self.min_step_mm);
        }
        true
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use flyover_centerline::distance_field;
    use flyover_volume::{Connectivity, Geometry, LumenMask, Volume};

    /// Two parallel air slabs along x, 6 voxels thick, separated by 3 voxels of tissue.
    fn two_slabs() -> DistanceField {
        let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
        let mask = Volume::from_fn([30, 30, 20], g, |[i, j, k]| {
            let inside = (2..28).contains(&i) && (2..28).contains(&j);
            u8::from(inside && ((2..8).contains(&k) || (11..17).contains(&k)))
        })
        .unwrap();
        distance_field(&LumenMask::from_mask(&mask, Connectivity::Six).unwrap()).unwrap()
    }

    #[test]
    fn inside_one_slab_is_clear_across_the_wall_is_not() {
        let field = two_slabs();
        let sight = Sight::new(&field, 1.0);
        let a = DVec3::new(5.0, 5.0, 5.0);
        assert!(sight.clear(a, DVec3::new(25.0, 20.0, 4.0)));
        // To the far wall of the same slab, ending on the surface (the margin covers the last voxel).
        assert!(sight.clear(a, DVec3::new(5.0, 5.0, 8.0)));
        // To the other slab's centre, through three voxels of tissue.
        assert!(!sight.clear(a, DVec3::new(20.0, 20.0, 14.0)));
        // To the other slab's near surface: two voxels of tissue are still checked.
        assert!(!sight.clear(DVec3::new(5.0, 5.0, 13.0), DVec3::new(5.0, 5.0, 7.5)));
        // Leaving the grid is leaving the lumen.
        assert!(!sight.clear(a, DVec3::new(-50.0, 5.0, 5.0)));
    }

    #[test]
    fn a_short_line_inside_the_margin_is_clear() {
        let field = two_slabs();
        let sight = Sight::new(&field, 1.0);
        assert!(sight.clear(DVec3::new(5.0, 5.0, 8.5), DVec3::new(5.0, 5.0, 9.2)));
    }
}
