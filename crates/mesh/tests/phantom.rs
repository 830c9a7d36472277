//! The lumen surface of the small phantom: closed, manifold, and enclosing the segmented volume.
#![allow(clippy::unwrap_used)]

use flyover_mesh::{MeshParams, SurfaceMesh, extract_surface, stats};
use flyover_phantom::{PhantomParams, Preset, generate};
use flyover_volume::{SegmentParams, segment};
use glam::DVec3;

/// Vertices whose gradient normal points away from the area-weighted normal of their triangles.
fn normals_against_faces(mesh: &SurfaceMesh) -> usize {
    let mut sum = vec![DVec3::ZERO; mesh.vertex_count()];
    for (t, tri) in mesh.triangles().iter().enumerate() {
        for &v in tri {
            sum[v as usize] += mesh.face_area_vector(t);
        }
    }
    let n = |v: usize| DVec3::from(mesh.normals()[v].map(f64::from));
    (0..mesh.vertex_count()).filter(|&v| n(v).dot(sum[v]) <= 0.0).count()
}

#[test]
fn small_phantom_surface_is_closed_and_holds_the_mask_volume() {
    let phantom = generate(&PhantomParams::preset(Preset::Small)).unwrap();
    let segmentation = SegmentParams::default();
    let lumen = segment(&phantom.scan, &segmentation).unwrap();
    let params = MeshParams::default();
    let mesh = extract_surface(&phantom.scan, &lumen, &params).unwrap();
    let s = stats(&mesh);
    eprintln!("{s:?}");
    assert_eq!((s.boundary_edges, s.nonmanifold_edges, s.misoriented_edges), (0, 0, 0), "{s:?}");
    assert_eq!(s.components, 1, "{s:?}");
    let disagreeing = normals_against_faces(&mesh);
    eprintln!("vertex normals against their faces: {disagreeing} of {}", mesh.vertex_count());
    assert!(disagreeing * 1000 <= mesh.vertex_count(), "{disagreeing} normals point into the wall");

    // The mask holds the voxels below -800 HU, the surface lies at -500 HU, further out along the
    // partial-volume ramp; the phantom's analytic lumen volumes at the two levels give the expected growth.
    let truth_mm3 =
        |hu| 1000.0 * phantom.truth.lumen_volume_ml(phantom.params.threshold_inset_mm(hu).unwrap());
    let growth = truth_mm3(params.iso_hu) / truth_mm3(segmentation.threshold_hu);
    let mask_mm3 = lumen.stats().voxels as f64 * phantom.scan.geometry().voxel_volume_mm3();
    let ratio = s.enclosed_volume_mm3 / (mask_mm3 * growth);
    eprintln!(
        "surface {:.0} mm³, mask {mask_mm3:.0} mm³ × growth {growth:.4}: ratio {ratio:.4}; analytic at iso {:.0} mm³",
        s.enclosed_volume_mm3,
        truth_mm3(params.iso_hu)
    );
    assert!((ratio - 1.0).abs() < 0.02, "ratio {ratio}");
    let analytic = s.enclosed_volume_mm3 / truth_mm3(params.iso_hu);
    assert!((analytic - 1.0).abs() < 0.02, "surface / analytic volume {analytic}");
}

/// At the paper's 0.74 × 0.74 × 0.75 mm voxels the −500 HU surface and the −800 HU mask lie a fraction of a
/// voxel apart, so the plain criterion holds: enclosed volume within 2 % of the mask's volume.
#[test]
fn clinical_phantom_surface_encloses_the_mask_volume_within_two_percent() {
    let phantom = generate(&PhantomParams::preset(Preset::Clinical)).unwrap();
    let lumen = segment(&phantom.scan, &SegmentParams::default()).unwrap();
    let mesh = extract_surface(&phantom.scan, &lumen, &MeshParams::default()).unwrap();
    let s = stats(&mesh);
    assert_eq!(s.boundary_edges, 0);
    let mask_mm3 = lumen.stats().volume_ml * 1000.0;
    let ratio = s.enclosed_volume_mm3 / mask_mm3;
    assert!(
        (ratio - 1.0).abs() <= 0.02,
        "enclosed {:.0} mm³ vs mask {mask_mm3:.0} mm³",
        s.enclosed_volume_mm3
    );
}
