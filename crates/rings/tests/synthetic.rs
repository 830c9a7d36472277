//! Rings on synthetic tubes with analytic centerlines: bands on a straight tube, the wall guard on a
//! hairpin whose narrow leg is nearer than the wide leg's own axis, determinism, export and errors.
#![allow(clippy::unwrap_used)]

mod common;

use common::{HAIRPIN_LEGS_X, area, centroid, hairpin, straight_tube};
use flyover_rings::{RingParams, RingsError, assign_rings, ring_color, summary, write_rings_glb};

#[test]
fn a_straight_tube_falls_into_one_band_per_centimetre() {
    let tube = straight_tube(6.0, 60.0);
    let rings = assign_rings(&tube.mesh, &tube.centerline, &tube.field, &RingParams::default()).unwrap();
    assert_eq!(rings.rings().len(), 7, "60 mm: labels 0..=6, the last holding only the end point");
    assert!(rings.broken().is_empty(), "{:?}", rings.broken());
    assert!(rings.empty().is_empty());
    let guard = rings.guard().unwrap();
    assert_eq!((guard.rerouted_triangles, guard.unresolved_triangles), (0, 0));
    // Each triangle's point is the centerline point nearest to it along z (the axis), within half a step
    // plus the marching-cubes noise; the caps go to the end points.
    let points = tube.centerline.points();
    let (z0, z1) = (points[0].position_mm.z, points[points.len() - 1].position_mm.z);
    for t in 0..tube.mesh.triangle_count() {
        let z = centroid(&tube.mesh, t).z.clamp(z0, z1);
        let chosen = points[rings.points()[t] as usize].position_mm.z;
        assert!((chosen - z).abs() <= 0.5 + 1e-9, "triangle {t}: centroid z {z}, point z {chosen}");
    }
    // The middle rings are 10 mm long bands of circumference 2π · 6 mm (the surface lies a little
    // outside the radius where the ramp crosses the iso level).
    for ring in &rings.rings()[1..5] {
        let band = 2.0 * std::f64::consts::PI * 6.0 * 10.0;
        assert!((ring.area_mm2 / band - 1.0).abs() < 0.06, "ring {}: {} mm²", ring.label, ring.area_mm2);
    }
    let total: f64 = rings.rings().iter().map(|r| r.area_mm2).sum();
    let mesh_area: f64 = (0..tube.mesh.triangle_count()).map(|t| area(&tube.mesh, t)).sum();
    assert!((total - mesh_area).abs() < 1e-9 * mesh_area);
}

#[test]
fn the_guard_keeps_the_wide_leg_off_the_narrow_leg_behind_the_wall() {
    let pin = hairpin();
    let [xa, xb] = HAIRPIN_LEGS_X;
    // The tissue between the legs runs from the wide leg's wall (x = xa + 10) to the narrow one's.
    let middle = (xa + 10.0 + xb - 4.0) / 2.0;
    let points = pin.centerline.points();
    // On the straight parts of the legs (away from the bridge at the top), a triangle's point must be
    // on its own leg.
    let misplaced = |rings: &flyover_rings::Rings| -> (usize, usize) {
        let mut counted = (0, 0);
        for t in 0..pin.mesh.triangle_count() {
            let c = centroid(&pin.mesh, t);
            if !(20.0..50.0).contains(&c.z) {
                continue;
            }
            let p = points[rings.points()[t] as usize].position_mm;
            counted.0 += 1;
            counted.1 += usize::from((c.x < middle) != (p.x < middle));
        }
        counted
    };
    let plain = RingParams { guard: false, ..RingParams::default() };
    let unguarded = assign_rings(&pin.mesh, &pin.centerline, &pin.field, &plain).unwrap();
    let guarded = assign_rings(&pin.mesh, &pin.centerline, &pin.field, &RingParams::default()).unwrap();
    let (counted, wrong_plain) = misplaced(&unguarded);
    let (_, wrong_guarded) = misplaced(&guarded);
    assert!(wrong_plain > counted / 20, "the hairpin should fool the plain nearest point: {wrong_plain}");
    assert_eq!(wrong_guarded, 0, "{wrong_guarded} of {counted} triangles across the wall");
    let guard = guarded.guard().unwrap();
    assert!(guard.rerouted_triangles >= wrong_plain, "{guard:?}");
    assert_eq!(guard.unresolved_triangles, 0);
    assert!(unguarded.guard().is_none());
    assert!(summary(&unguarded).contains("guard = off\n"));
}

#[test]
fn thread_count_does_not_change_the_rings() {
    let pin = hairpin();
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| assign_rings(&pin.mesh, &pin.centerline, &pin.field, &RingParams::default()).unwrap())
    };
    let (one, three) = (run(1), run(3));
    assert_eq!(one, three);
    assert_eq!(summary(&one), summary(&three));
}

#[test]
fn summary_lists_counts_guard_and_hashes() {
    let tube = straight_tube(5.0, 30.0);
    let rings = assign_rings(&tube.mesh, &tube.centerline, &tube.field, &RingParams::default()).unwrap();
    let text = summary(&rings);
    for key in
        ["rings = 4\n", "labels = 0 3\n", "guard = on\n", "broken_rings = none\n", "empty_rings = none\n"]
    {
        assert!(text.contains(key), "{key:?} missing from\n{text}");
    }
    assert!(text.contains(&format!("triangles = {}\n", tube.mesh.triangle_count())));
    assert!(text.lines().all(|l| l.split_once(" = ").is_some()), "{text}");
    let hashes: Vec<&str> = text.lines().filter(|l| l.contains("_fnv1a64 = ")).collect();
    assert_eq!(hashes.len(), 3, "{text}");
    assert!(hashes.iter().all(|l| l.rsplit(' ').next().is_some_and(|h| h.len() == 16)), "{text}");
}

#[test]
fn ring_glb_carries_one_colour_per_triangle() {
    let tube = straight_tube(5.0, 30.0);
    let rings = assign_rings(&tube.mesh, &tube.centerline, &tube.field, &RingParams::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("flyover-rings-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rings.glb");
    write_rings_glb(&tube.mesh, &rings, &path).unwrap();
    let (doc, buffers, _) = gltf::import(&path).unwrap();
    let primitive = doc.meshes().next().unwrap().primitives().next().unwrap();
    let reader = primitive.reader(|b| Some(&buffers[b.index()]));
    let colors: Vec<[u8; 4]> = reader.read_colors(0).unwrap().into_rgba_u8().collect();
    assert_eq!(colors.len(), 3 * tube.mesh.triangle_count());
    for (t, &label) in rings.labels().iter().enumerate() {
        assert_eq!(colors[3 * t], ring_color(label));
    }
    std::fs::remove_dir_all(&dir).unwrap();

    let other = straight_tube(4.0, 20.0);
    let e = write_rings_glb(&other.mesh, &rings, &path).unwrap_err();
    assert!(matches!(e, RingsError::MeshMismatch { .. }), "{e}");
}

#[test]
fn bad_parameters_are_named() {
    let tube = straight_tube(4.0, 20.0);
    for params in [
        RingParams { wall_margin_voxels: -1.0, ..RingParams::default() },
        RingParams { search_reach_mm: f64::NAN, ..RingParams::default() },
    ] {
        let e = assign_rings(&tube.mesh, &tube.centerline, &tube.field, &params).unwrap_err();
        assert!(matches!(e, RingsError::BadParameter { .. }), "{e}");
        assert!(e.to_string().contains("ring parameter"), "{e}");
    }
}
