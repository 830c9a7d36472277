//! `CoverageParams`: the "seen" criterion's thresholds, the surface sampling density, and the polyp and
//! patch rules, with their validation.

use serde::Serialize;

use crate::CoverageError;

/// Everything that decides what counts as seen and how the surface is sampled. [`Default`] gives the
/// values documented at the crate root.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CoverageParams {
    /// The most surface one pixel may cover where a point counts as seen, mm² per pixel: the minimum
    /// projected size. A point is resolved by a view when a surface patch of this area around it projects
    /// to at least one pixel of that view's image.
    pub max_footprint_mm2: f64,
    /// Surfaces less than this far in front of a point along its line of sight do not hide it, mm: the
    /// wall the point lies on (and its neighbouring triangles) never occludes the point itself.
    pub occlusion_tolerance_mm: f64,
    /// Target area of one surface sample, mm²: a triangle of area `A` gets `n²` samples with
    /// `n = ⌈√(A / sample_area_mm2)⌉`.
    pub sample_area_mm2: f64,
    /// A polyp's surface is the surface within `polyp_reach × radius` of its centre.
    pub polyp_reach: f64,
    /// Unseen patches of at least this area are flagged for review, mm² (the CTC literature's 300 mm²).
    pub flag_area_mm2: f64,
}

impl Default for CoverageParams {
    fn default() -> Self {
        Self {
            max_footprint_mm2: 1.0,
            occlusion_tolerance_mm: 0.25,
            sample_area_mm2: 0.5,
            polyp_reach: 1.2,
            flag_area_mm2: 300.0,
        }
    }
}

impl CoverageParams {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), CoverageError> {
        let fields = [
            ("max_footprint_mm2", self.max_footprint_mm2, 0.0, false, "must be finite and > 0"),
            ("occlusion_tolerance_mm", self.occlusion_tolerance_mm, 0.0, true, "must be finite and >= 0"),
            ("sample_area_mm2", self.sample_area_mm2, 0.0, false, "must be finite and > 0"),
            ("polyp_reach", self.polyp_reach, 1.0, true, "must be finite and >= 1"),
            ("flag_area_mm2", self.flag_area_mm2, 0.0, true, "must be finite and >= 0"),
        ];
        for (name, value, low, inclusive, reason) in fields {
            let above = if inclusive { value >= low } else { value > low };
            if !(value.is_finite() && above) {
                return Err(CoverageError::BadParameter { name, value, reason });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_each_bad_field_is_named() {
        CoverageParams::default().validate().expect("defaults are valid");
        let bad = [
            CoverageParams { max_footprint_mm2: 0.0, ..Default::default() },
            CoverageParams { occlusion_tolerance_mm: -1.0, ..Default::default() },
            CoverageParams { sample_area_mm2: f64::NAN, ..Default::default() },
            CoverageParams { polyp_reach: 0.9, ..Default::default() },
            CoverageParams { flag_area_mm2: f64::INFINITY, ..Default::default() },
        ];
        let names = [
            "max_footprint_mm2",
            "occlusion_tolerance_mm",
            "sample_area_mm2",
            "polyp_reach",
            "flag_area_mm2",
        ];
        for (p, name) in bad.iter().zip(names) {
            match p.validate() {
                Err(CoverageError::BadParameter { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{name}: {other:?}"),
            }
        }
    }
}
