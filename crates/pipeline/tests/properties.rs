//! Property tests of the geometric core on random but valid colons: a tube around a random smooth
//! polyline, run through every stage. Whatever the tube: the split's rotation-minimising normals and
//! every camera frame stay orthonormal, the two halves partition the surface (every triangle in a half,
//! only clipped ones in both, areas adding up), and every coverage figure lies in [0, 100].
#![allow(clippy::unwrap_used)]

mod support;

use std::collections::BTreeSet;

use flyover_mesh::SurfaceMesh;
use flyover_pipeline::Run;
use glam::DVec3;
use proptest::prelude::*;
use support::{SIDE, params, run_case, scan, tube};

/// Orthonormality tolerance: frames are built in f64 from unit vectors.
const UNIT: f64 = 1e-9;

/// Control points running from x = 8 to x = 40 mm with random y and z inside the scan's middle, and a
/// radius: a bent tube that stays clear of the border.
fn colon() -> impl Strategy<Value = (Vec<DVec3>, f64, f64)> {
    let middle = (SIDE / 2) as f64;
    let offsets = prop::collection::vec((-8.0..8.0f64, -8.0..8.0f64), 4);
    (offsets, 3.0..5.5f64, 0.0..180.0f64).prop_map(move |(offsets, radius, angle)| {
        let points = offsets
            .iter()
            .enumerate()
            .map(|(at, (y, z))| DVec3::new(8.0 + at as f64 * 32.0 / 3.0, middle + y, middle + z))
            .collect();
        (points, radius, angle)
    })
}

fn area_mm2(mesh: &SurfaceMesh) -> f64 {
    let p = |v: u32| DVec3::from(mesh.positions()[v as usize].map(f64::from));
    mesh.triangles().iter().map(|&[a, b, c]| (p(b) - p(a)).cross(p(c) - p(a)).length() / 2.0).sum()
}

fn check_frames(run: &Run) -> Result<(), TestCaseError> {
    for (point, normal) in run.centerline.points().iter().zip(run.halves.normals()) {
        prop_assert!((normal.length() - 1.0).abs() < UNIT, "split normal {normal} is not unit");
        prop_assert!(normal.dot(point.tangent).abs() < 1e-6, "split normal {normal} not ⟂ {}", point.tangent);
    }
    for path in [&run.fly_over, &run.fly_through[0], &run.fly_through[1]] {
        for frame in path.frames() {
            let c = &frame.camera;
            let (look, up, right) = (c.look(), c.up(), c.right());
            for v in [look, up, right] {
                prop_assert!((v.length() - 1.0).abs() < UNIT, "camera axis {v} is not unit");
            }
            prop_assert!(
                look.dot(up).abs() < UNIT && look.dot(right).abs() < UNIT && up.dot(right).abs() < UNIT
            );
        }
    }
    Ok(())
}

fn check_partition(run: &Run) -> Result<(), TestCaseError> {
    let [h1, h2] = run.halves.halves();
    let sources = |h: &flyover_split::Half| h.source_triangles().iter().copied().collect::<BTreeSet<u32>>();
    let (s1, s2) = (sources(h1), sources(h2));
    let all: BTreeSet<u32> = (0..run.mesh.triangle_count() as u32).collect();
    prop_assert_eq!(s1.union(&s2).copied().collect::<BTreeSet<u32>>(), all, "a triangle is in neither half");
    // Only a triangle a cutting plane crosses is shared, as a piece on each side.
    let shared = s1.intersection(&s2).count();
    prop_assert!(
        shared <= run.halves.clipped_triangles(),
        "{shared} shared, {} clipped",
        run.halves.clipped_triangles()
    );
    let (whole, halves) = (area_mm2(&run.mesh), area_mm2(h1.mesh()) + area_mm2(h2.mesh()));
    prop_assert!((whole - halves).abs() <= 1e-4 * whole, "halves {halves} mm² vs the whole {whole} mm²");
    Ok(())
}

fn check_coverage(run: &Run) -> Result<(), TestCaseError> {
    let report = run.report.stages.coverage.as_ref().unwrap();
    let percents = [report.flyover, report.flythrough]
        .into_iter()
        .flat_map(|d| [d.antegrade, d.retrograde, d.both])
        .chain([report.flyover_union_0_90]);
    for percent in percents {
        prop_assert!((0.0..=100.0).contains(&percent), "coverage {percent} %");
    }
    Ok(())
}

proptest! {
    // Each case runs the whole pipeline on a 48³ scan (about a tenth of a second): 24 keep it quick.
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn frames_orthonormal_halves_partition_coverage_bounded((points, radius, angle) in colon()) {
        let mut p = params();
        p.split.angle_deg = angle;
        let run = run_case("property", scan(tube(&points, radius)), false, p).unwrap();
        check_frames(&run)?;
        check_partition(&run)?;
        check_coverage(&run)?;
    }
}
