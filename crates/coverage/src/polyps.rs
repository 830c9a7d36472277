//! Polyp visibility: the share of a polyp's surface a navigation saw.

use glam::DVec3;
use serde::Serialize;

use crate::{Coverage, CoverageError};

/// A polyp to check, as the phantom's ground truth gives it: an id, the centre and radius of its sphere.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PolypSpec {
    /// Its id.
    pub id: u32,
    /// Centre of the sphere, mm, LPS.
    pub center_mm: DVec3,
    /// Radius of the sphere, mm.
    pub radius_mm: f64,
}

/// How much of one polyp a navigation saw.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PolypVisibility {
    id: u32,
    radius_mm: f64,
    surface_mm2: f64,
    seen_fraction: f64,
}

/// A polyp counts as seen when at least this share of its surface was seen.
pub const POLYP_SEEN_FRACTION: f64 = 0.5;

impl PolypVisibility {
    /// The polyp's id.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// Its radius, mm.
    pub fn radius_mm(&self) -> f64 {
        self.radius_mm
    }

    /// Area of the surface counted as the polyp's, mm² (0 when the mesh has none near it).
    pub fn surface_mm2(&self) -> f64 {
        self.surface_mm2
    }

    /// Share of that surface seen, 0 to 1 (0 when there is none).
    pub fn seen_fraction(&self) -> f64 {
        self.seen_fraction
    }

    /// Whether the polyp counts as seen: at least [`POLYP_SEEN_FRACTION`] of its surface seen.
    pub fn is_seen(&self) -> bool {
        self.surface_mm2 > 0.0 && self.seen_fraction >= POLYP_SEEN_FRACTION
    }
}

impl Coverage<'_> {
    /// How much of `polyp` this navigation saw. The polyp's surface is the surface within
    /// [`crate::CoverageParams::polyp_reach`] × its radius of its centre: its cap, and the rim of wall it
    /// stands on, which the iso-surface blurs into it.
    pub fn polyp(&self, polyp: &PolypSpec) -> Result<PolypVisibility, CoverageError> {
        if !(polyp.center_mm.is_finite() && polyp.radius_mm.is_finite() && polyp.radius_mm > 0.0) {
            return Err(CoverageError::BadPolyp {
                id: polyp.id,
                center_mm: polyp.center_mm.to_array(),
                radius_mm: polyp.radius_mm,
            });
        }
        let surface = self.surface();
        let samples = surface.samples();
        let reach = surface.params().polyp_reach * polyp.radius_mm;
        let (mut area, mut seen) = (0.0, 0.0);
        for s in surface.grid().within(samples.positions(), polyp.center_mm, reach) {
            let t = samples.triangle_of(s);
            let weight = surface.triangle_area_mm2(t) / f64::from(samples.count(t));
            area += weight;
            if self.sample_seen(s) {
                seen += weight;
            }
        }
        let seen_fraction = if area > 0.0 { seen / area } else { 0.0 };
        Ok(PolypVisibility { id: polyp.id, radius_mm: polyp.radius_mm, surface_mm2: area, seen_fraction })
    }
}
