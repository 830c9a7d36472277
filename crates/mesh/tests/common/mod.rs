//! Analytic test shapes: CT-like volumes whose air region is a solid with a known surface.

use flyover_volume::{Geometry, LumenMask, SegmentParams, Volume, segment};
use glam::DVec3;

/// Air and soft-tissue values of the synthetic scans, HU.
const AIR_HU: f64 = -1000.0;
const TISSUE_HU: f64 = 40.0;

/// HU at signed distance `d` from the surface (mm, negative in the air), blending linearly from air to
/// tissue across a partial-volume band `width` mm wide centred on the surface.
pub(crate) fn ramp_hu(d: f64, width: f64) -> i16 {
    let t = (d / width + 0.5).clamp(0.0, 1.0);
    (AIR_HU + (TISSUE_HU - AIR_HU) * t).round() as i16
}

/// The signed distance at which [`ramp_hu`] crosses `iso`: the offset of the expected iso-surface.
pub(crate) fn iso_offset(iso: f64, width: f64) -> f64 {
    width * ((iso - AIR_HU) / (TISSUE_HU - AIR_HU) - 0.5)
}

/// The physical centre of a grid.
pub(crate) fn centre(dims: [usize; 3], geometry: &Geometry) -> DVec3 {
    geometry.index_to_physical(DVec3::from(dims.map(|n| (n as f64 - 1.0) / 2.0)))
}

/// A scan of the solid `sdf < 0` (signed distance in mm, physical coordinates), ramp `width` mm.
pub(crate) fn scan_of(
    dims: [usize; 3],
    geometry: Geometry,
    width: f64,
    sdf: impl Fn(DVec3) -> f64,
) -> Volume<i16> {
    Volume::from_fn(dims, geometry, |[i, j, k]| {
        ramp_hu(sdf(geometry.index_to_physical(DVec3::new(i as f64, j as f64, k as f64))), width)
    })
    .expect("dims are non-zero")
}

/// The lumen as the pipeline segments it.
pub(crate) fn lumen_of(scan: &Volume<i16>) -> LumenMask {
    segment(scan, &SegmentParams::default()).expect("the shape is enclosed air")
}

/// Signed distance to a ball.
pub(crate) fn ball(centre: DVec3, radius: f64) -> impl Fn(DVec3) -> f64 {
    move |p| (p - centre).length() - radius
}
