//! The split on a straight tube: exactly two halves (area partition, one piece each, 40–60 % of every
//! ring), cut edges on the planes, the split angle turning the cut, determinism, export and errors.
#![allow(clippy::unwrap_used)]

#[path = "../../rings/tests/common/mod.rs"]
mod common;

use std::collections::HashMap;

use common::{Case, area, centroid, straight_tube};
use flyover_mesh::SurfaceMesh;
use flyover_rings::{RingParams, Rings, assign_rings};
use flyover_split::{
    HALF_COLORS, Halves, SplitError, SplitMode, SplitParams, split, summary, write_halves_glb,
};
use glam::DVec3;

fn rings_of(case: &Case) -> Rings {
    assign_rings(&case.mesh, &case.centerline, &case.field, &RingParams::default()).unwrap()
}

fn split_at(case: &Case, rings: &Rings, angle_deg: f64, mode: SplitMode) -> Halves {
    split(&case.mesh, &case.centerline, rings, &SplitParams { angle_deg, mode }).unwrap()
}

fn total_area(mesh: &SurfaceMesh) -> f64 {
    (0..mesh.triangle_count()).map(|t| area(mesh, t)).sum()
}

/// Edges used by one triangle only, with that triangle.
fn boundary_edges(mesh: &SurfaceMesh) -> Vec<([u32; 2], usize)> {
    let mut uses: HashMap<[u32; 2], (usize, usize)> = HashMap::new();
    for (t, tri) in mesh.triangles().iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (tri[e], tri[(e + 1) % 3]);
            uses.entry([a.min(b), a.max(b)]).or_insert((0, t)).0 += 1;
        }
    }
    let mut edges: Vec<_> =
        uses.into_iter().filter(|(_, (n, _))| *n == 1).map(|(e, (_, t))| (e, t)).collect();
    edges.sort_unstable();
    edges
}

/// How far the boundary vertices of each half lie from the planes of their triangles' rings, at most, mm.
fn boundary_off_plane_mm(halves: &Halves, rings: &Rings) -> f64 {
    let mut worst: f64 = 0.0;
    for half in halves.halves() {
        let mesh = half.mesh();
        for (edge, t) in boundary_edges(mesh) {
            let source = half.source_triangles()[t] as usize;
            let ring = rings.ring_index(rings.labels()[source]).unwrap();
            let plane = &halves.planes()[ring];
            for v in edge {
                worst = worst.max(plane.normal.dot(mesh.position(v) - plane.point_mm).abs());
            }
        }
    }
    worst
}

#[test]
fn a_straight_tube_splits_into_two_equal_one_piece_halves() {
    let tube = straight_tube(6.0, 60.0);
    let rings = rings_of(&tube);
    // At 0° the cut runs along grid lines, where marching cubes already put edges; 17° cuts across them.
    let halves = split_at(&tube, &rings, 17.0, SplitMode::Clip);
    let whole = total_area(&tube.mesh);
    let [a, b] = halves.areas_mm2();
    assert!(((a + b) - whole).abs() <= 1e-6 * whole, "{a} + {b} vs {whole}");
    // The per-ring figures are the halves' own areas.
    assert!((total_area(halves.half(0).unwrap().mesh()) - a).abs() < 1e-9 * whole);
    assert!((total_area(halves.half(1).unwrap().mesh()) - b).abs() < 1e-9 * whole);
    for (ring, share) in rings.rings().iter().zip(halves.ring_areas_mm2()) {
        let part = share[0] / (share[0] + share[1]);
        assert!((0.4..=0.6).contains(&part), "ring {}: half 1 holds {:.1} %", ring.label, 100.0 * part);
    }
    assert_eq!(halves.pieces(), [1, 1]);
    assert!(halves.clipped_triangles() > 0);
    // Clipping puts each half's edge on the cut: on a straight tube every ring's plane is the same plane.
    let off = boundary_off_plane_mm(&halves, &rings);
    assert!(off < 1e-3, "boundary {off} mm off the planes");
    // Half 1 lies on the side of t × n.
    let t = tube.centerline.points()[0].tangent;
    let side = t.cross(halves.normals()[0]);
    let mesh = halves.half(0).unwrap().mesh();
    let axis = tube.centerline.points()[0].position_mm;
    assert!((0..mesh.triangle_count()).all(|t| side.dot(centroid(mesh, t) - axis) > -1e-3));
}

#[test]
fn whole_triangles_by_centroid_partition_too_but_zigzag() {
    let tube = straight_tube(6.0, 60.0);
    let rings = rings_of(&tube);
    let halves = split_at(&tube, &rings, 17.0, SplitMode::Centroid);
    let whole = total_area(&tube.mesh);
    let [a, b] = halves.areas_mm2();
    assert!(((a + b) - whole).abs() <= 1e-9 * whole);
    assert_eq!(halves.clipped_triangles(), 0);
    assert_eq!(halves.cut_vertices(), 0);
    let triangles: usize = halves.halves().iter().map(|h| h.mesh().triangle_count()).sum();
    assert_eq!(triangles, tube.mesh.triangle_count());
    assert!((0.45..0.55).contains(&(a / whole)));
    assert_eq!(halves.pieces(), [1, 1]);
    assert!(boundary_off_plane_mm(&halves, &rings) > 0.1, "whole triangles leave a ragged edge");
}

/// The area-weighted mean direction of a half's triangles away from the axis (along x and y).
fn mean_direction(half: &SurfaceMesh, axis_point: DVec3) -> DVec3 {
    let mut sum = DVec3::ZERO;
    for t in 0..half.triangle_count() {
        let r = centroid(half, t) - axis_point;
        sum += area(half, t) * DVec3::new(r.x, r.y, 0.0);
    }
    sum.normalize()
}

#[test]
fn turning_the_first_normal_by_90_degrees_turns_the_cut_by_90_degrees() {
    let tube = straight_tube(6.0, 60.0);
    let rings = rings_of(&tube);
    let axis = tube.centerline.points()[0].position_mm;
    let t = tube.centerline.points()[0].tangent;
    let zero = split_at(&tube, &rings, 0.0, SplitMode::Clip);
    let quarter = split_at(&tube, &rings, 90.0, SplitMode::Clip);
    for h in 0..2 {
        let (a, b) = (
            mean_direction(zero.half(h).unwrap().mesh(), axis),
            mean_direction(quarter.half(h).unwrap().mesh(), axis),
        );
        let turned = a.cross(b).dot(t).atan2(a.dot(b)).to_degrees();
        assert!((turned - 90.0).abs() < 2.0, "half {}: turned {turned:.2}°", h + 1);
    }
    for (n0, n90) in zero.normals().iter().zip(quarter.normals()) {
        assert!((n0.angle_between(*n90).to_degrees() - 90.0).abs() < 1e-6);
    }
    assert_eq!(quarter.pieces(), [1, 1]);
}

#[test]
fn thread_count_does_not_change_the_halves() {
    let tube = straight_tube(5.0, 40.0);
    let rings = rings_of(&tube);
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| split_at(&tube, &rings, 30.0, SplitMode::Clip))
    };
    let (one, three) = (run(1), run(3));
    assert_eq!(one, three);
    assert_eq!(summary(&one), summary(&three));
    let text = summary(&one);
    for key in ["angle_deg = 30.000\n", "mode = clip\n", "pieces = 1 1\n"] {
        assert!(text.contains(key), "{key:?} missing from\n{text}");
    }
}

#[test]
fn halves_glb_holds_both_halves_in_their_colours() {
    let tube = straight_tube(5.0, 30.0);
    let rings = rings_of(&tube);
    let halves = split_at(&tube, &rings, 0.0, SplitMode::Clip);
    let dir = std::env::temp_dir().join(format!("flyover-split-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("halves.glb");
    write_halves_glb(&halves, &path).unwrap();
    let (doc, buffers, _) = gltf::import(&path).unwrap();
    let primitive = doc.meshes().next().unwrap().primitives().next().unwrap();
    let reader = primitive.reader(|b| Some(&buffers[b.index()]));
    let colors: Vec<[u8; 4]> = reader.read_colors(0).unwrap().into_rgba_u8().collect();
    let counts = halves.halves().each_ref().map(|h| h.mesh().triangle_count());
    assert_eq!(colors.len(), 3 * (counts[0] + counts[1]));
    assert_eq!(colors[0], HALF_COLORS[0]);
    assert_eq!(colors[colors.len() - 1], HALF_COLORS[1]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn mismatched_inputs_and_bad_angles_are_named() {
    let tube = straight_tube(5.0, 30.0);
    let other = straight_tube(4.0, 20.0);
    let rings = rings_of(&tube);
    let e = split(&other.mesh, &tube.centerline, &rings, &SplitParams::default()).unwrap_err();
    assert!(matches!(e, SplitError::MeshMismatch { .. }), "{e}");
    let e = split(&tube.mesh, &other.centerline, &rings, &SplitParams::default()).unwrap_err();
    assert!(matches!(e, SplitError::CenterlineMismatch { .. }), "{e}");
    let params = SplitParams { angle_deg: f64::INFINITY, ..SplitParams::default() };
    let e = split(&tube.mesh, &tube.centerline, &rings, &params).unwrap_err();
    assert!(e.to_string().contains("angle_deg"), "{e}");
}
