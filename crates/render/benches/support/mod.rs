//! Shared by the render bench and the Embree comparison example: the clinical phantom's surface mesh and
//! fly-through views along its true centerline.

use flyover_mesh::{MeshParams, SurfaceMesh, extract_surface};
use flyover_phantom::{GroundTruth, PhantomParams, Preset, generate};
use flyover_render::View;
use flyover_volume::{SegmentParams, segment};
use glam::DVec3;

/// Field of view of the comparison cameras, degrees (vertical), as wide as a virtual endoscope's.
pub(crate) const FOV_DEG: f64 = 90.0;

/// The clinical phantom (default seed) and its lumen surface at the default iso level.
pub(crate) fn clinical_mesh() -> (GroundTruth, SurfaceMesh) {
    let phantom = generate(&PhantomParams::preset(Preset::Clinical)).expect("the clinical preset is valid");
    let lumen = segment(&phantom.scan, &SegmentParams::default()).expect("the phantom has a lumen");
    let mesh =
        extract_surface(&phantom.scan, &lumen, &MeshParams::default()).expect("the lumen has a surface");
    (phantom.truth, mesh)
}

/// `count` fly-through cameras evenly spaced along the true centerline (ends excluded), each looking along
/// the local tangent with up as close to superior (LPS +z) as the tangent allows.
pub(crate) fn centerline_views(truth: &GroundTruth, count: usize, width: u32, height: u32) -> Vec<View> {
    let points: Vec<DVec3> = truth.centerline.iter().map(|p| p.position_mm).collect();
    (1..=count)
        .map(|k| {
            let i = (k * (points.len() - 1) / (count + 1)).clamp(1, points.len() - 2);
            let tangent = points[i + 1] - points[i - 1];
            let up_hint = if tangent.normalize().z.abs() > 0.9 { DVec3::X } else { DVec3::Z };
            View::looking(points[i], tangent, up_hint, FOV_DEG, width, height)
                .expect("a centerline tangent and a non-parallel hint make a frame")
        })
        .collect()
}
