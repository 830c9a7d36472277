//! Coverage of synthetic scenes whose visibility is known in closed form: a tube seen from its axis, a
//! fold-like ring's shadow, two occluders' shadows as patches, a far speck; and the two methods agreeing.
#![allow(clippy::unwrap_used)]

mod common;

use std::f64::consts::{PI, TAU};

use common::{Builder, ring, square, straight_centerline, tube};
use flyover_coverage::{
    Coverage, CoverageError, CoverageParams, Directions, Method, Pass, PolypSpec, ReportInputs, Surface,
    UNSEEN_COLOR, agreement_pp, coverage_colors, coverage_report, measure_coverage, summary,
    write_coverage_glb_to,
};
use flyover_mesh::SurfaceMesh;
use flyover_render::{Scene, View};
use glam::DVec3;

const RADIUS: f64 = 10.0;
const LENGTH: f64 = 120.0;
/// Where the axial camera stands, mm along the tube.
const CAMERA_Z: f64 = 10.0;
const SIDE: u32 = 128;

fn closed_tube(length: f64, with_ring: bool) -> SurfaceMesh {
    let mut b = Builder::default();
    tube(&mut b, RADIUS, length, 128, 1.0, true);
    if with_ring {
        // Front face at 15 mm in front of the camera, 2 mm thick, open down to radius 6.
        ring(&mut b, CAMERA_Z + 15.0, 2.0, 6.0, RADIUS, 128);
    }
    b.build()
}

fn axis_centerline() -> flyover_centerline::Centerline {
    straight_centerline(DVec3::ZERO, DVec3::new(0.0, 0.0, LENGTH))
}

fn axial_view() -> View {
    View::new(DVec3::new(0.0, 0.0, CAMERA_Z), DVec3::Z, DVec3::Y, 90.0, SIDE, SIDE).unwrap()
}

fn both(surface: &Surface<'_>, scene: &Scene<'_>, views: &[View]) -> [f64; 2] {
    [Method::IdBuffer, Method::Rays]
        .map(|m| measure_coverage(surface, &[Pass::whole(scene, views)], m).unwrap().seen_area_mm2())
}

/// Share of a circle of radius `rho` (in units of the half side) inside a centred square: 1 up to the
/// side, then four arcs cut off on each of two axes, nothing beyond the corners.
fn circle_in_square(rho: f64) -> f64 {
    if rho <= 1.0 {
        1.0
    } else if rho >= 2f64.sqrt() {
        0.0
    } else {
        1.0 - 4.0 * (1.0 / rho).acos() / PI
    }
}

/// The wall a 90° square camera on the axis sees of an open-ended tube from `from` to `to` mm in front
/// of it (nothing hides it), where the footprint `s² ζ³ / R` stays within `footprint` mm².
fn analytic_wall_seen(from: f64, to: f64, footprint: f64) -> f64 {
    let s = 2.0 / f64::from(SIDE);
    let reach = (footprint * RADIUS / (s * s)).cbrt();
    let to = to.min(reach);
    let steps = 200_000;
    let dz = (to - from) / steps as f64;
    (0..steps).map(|i| circle_in_square(RADIUS / (from + (i as f64 + 0.5) * dz))).sum::<f64>()
        * dz
        * TAU
        * RADIUS
}

#[test]
fn tube_seen_from_its_axis_matches_the_analytic_area() {
    let mesh = closed_tube(LENGTH, false);
    let surface = Surface::new(&mesh, &axis_centerline(), &CoverageParams::default()).unwrap();
    let scene = Scene::new(&mesh).unwrap();
    let expected = analytic_wall_seen(0.0, LENGTH - CAMERA_Z, 1.0);
    let total = TAU * RADIUS * LENGTH + 2.0 * PI * RADIUS * RADIUS;
    for (method, seen) in
        [Method::IdBuffer, Method::Rays].into_iter().zip(both(&surface, &scene, &[axial_view()]))
    {
        let (got, want) = (100.0 * seen / surface.area_mm2(), 100.0 * expected / total);
        eprintln!("{method:?}: seen {seen:.1} mm² = {got:.3} %, analytic {expected:.1} mm² = {want:.3} %");
        assert!((got - want).abs() < 0.3, "{method:?}: {got} % vs {want} %");
    }
    // The far cap is beyond the footprint's reach (ζ = 110 mm) and the wall beyond ~34.5 mm: all unseen.
    let c = measure_coverage(&surface, &[Pass::whole(&scene, &[axial_view()])], Method::IdBuffer).unwrap();
    assert!(c.percent() > 10.0 && c.percent() < 30.0, "{}", c.percent());
}

#[test]
fn a_fold_like_ring_hides_the_wall_in_its_shadow() {
    // Long enough for the camera's reach (34.5 mm): the far cap stays out of it.
    let (plain, folded) = (closed_tube(60.0, false), closed_tube(60.0, true));
    let centerline = axis_centerline();
    // Fine samples (9 a wall triangle), so the shadow's edges are resolved to a tenth of a mm or so.
    let params = CoverageParams { sample_area_mm2: 0.05, ..Default::default() };
    let (s0, s1) = (
        Surface::new(&plain, &centerline, &params).unwrap(),
        Surface::new(&folded, &centerline, &params).unwrap(),
    );
    let (scene0, scene1) = (Scene::new(&plain).unwrap(), Scene::new(&folded).unwrap());
    let views = [axial_view()];
    let (without, with) = (both(&s0, &scene0, &views), both(&s1, &scene1, &views));
    // The ring's front face (15 mm ahead) and inner band are seen, its back is not. The wall is hidden
    // from where the front face stands more than the tolerance δ in front of it — ζ = 15 / (1 − δ / R),
    // the ray to the wall there crossing the face at R − δ — to where the ray past the back inner edge
    // lands again, ζ = 17 · R / 6.
    let delta = params.occlusion_tolerance_mm;
    let hidden_wall = TAU * RADIUS * (17.0 * RADIUS / 6.0 - 15.0 / (1.0 - delta / RADIUS));
    let ring_seen = PI * (RADIUS * RADIUS - 36.0) + TAU * 6.0 * 2.0;
    let expected = ring_seen - hidden_wall;
    let changes = [with[0] - without[0], with[1] - without[1]];
    eprintln!("seen area changes by {changes:.1?} mm² (id buffer, rays), expected {expected:.1} mm²");
    // The rays decide the tolerance band at the ring's foot exactly; the ID buffer's pixels, half a pixel
    // wide there, only roughly.
    assert!((changes[1] - expected).abs() < 5.0, "rays: {} vs {expected}", changes[1]);
    assert!((changes[0] - expected).abs() < 15.0, "id buffer: {} vs {expected}", changes[0]);
}

/// A plane at z = 0 facing +z, 60 mm square, with two 6 mm square occluders 10 mm above it at x = ±15
/// (front faces only), seen from 40 mm above the centre.
fn plane_with_two_occluders() -> SurfaceMesh {
    let mut b = Builder::default();
    square(&mut b, DVec3::ZERO, 60.0, 120, DVec3::Z);
    for x in [-15.0, 15.0] {
        square(&mut b, DVec3::new(x, 0.0, 10.0), 6.0, 6, DVec3::Z);
    }
    b.build()
}

fn overhead_view() -> View {
    View::new(DVec3::new(0.0, 0.0, 40.0), -DVec3::Z, DVec3::Y, 90.0, 256, 256).unwrap()
}

#[test]
fn two_shadows_make_two_patches_of_the_projected_area() {
    let mesh = plane_with_two_occluders();
    let centerline = straight_centerline(DVec3::new(-30.0, 0.0, 5.0), DVec3::new(30.0, 0.0, 5.0));
    let params = CoverageParams { flag_area_mm2: 50.0, ..Default::default() };
    let surface = Surface::new(&mesh, &centerline, &params).unwrap();
    let scene = Scene::new(&mesh).unwrap();
    let views = [overhead_view()];
    for method in [Method::IdBuffer, Method::Rays] {
        let c = measure_coverage(&surface, &[Pass::whole(&scene, &views)], method).unwrap();
        // Each shadow is the occluder scaled by 40 / (40 − 10) about the camera's foot: 8 × 8 mm at x = ±20.
        let patches = c.patches();
        assert_eq!(patches.len(), 2, "{method:?}: {}", summary(&c));
        let mut by_x: Vec<_> = patches.iter().collect();
        by_x.sort_by(|a, b| a.centroid_mm().x.total_cmp(&b.centroid_mm().x));
        for (p, x) in by_x.iter().zip([-20.0, 20.0]) {
            eprintln!(
                "{method:?}: patch {:.2} mm² at {} arc {:.2}",
                p.area_mm2(),
                p.centroid_mm(),
                p.arc_mm()
            );
            assert!((p.area_mm2() - 64.0).abs() < 3.0, "{method:?}: {}", p.area_mm2());
            assert!(p.centroid_mm().distance(DVec3::new(x, 0.0, 0.0)) < 0.3, "{}", p.centroid_mm());
            assert!((p.arc_mm() - (x + 30.0)).abs() < 1.0, "{}", p.arc_mm());
            assert!(p.flagged());
        }
        assert!((c.area_mm2() - c.seen_area_mm2() - 128.0).abs() < 6.0);
    }
}

#[test]
fn patches_are_flagged_only_from_the_threshold() {
    let mesh = plane_with_two_occluders();
    let centerline = straight_centerline(DVec3::new(-30.0, 0.0, 5.0), DVec3::new(30.0, 0.0, 5.0));
    let surface = Surface::new(&mesh, &centerline, &CoverageParams::default()).unwrap();
    let scene = Scene::new(&mesh).unwrap();
    let c = measure_coverage(&surface, &[Pass::whole(&scene, &[overhead_view()])], Method::IdBuffer).unwrap();
    assert_eq!((c.patches().len(), c.flagged_patches().count()), (2, 0), "300 mm² is far above 64 mm²");
    let colors = coverage_colors(&c);
    let unseen = colors.iter().filter(|&&k| k == UNSEEN_COLOR).count();
    let patch_triangles: usize = c.patches().iter().map(|p| p.triangles().len()).sum();
    assert_eq!(unseen, patch_triangles);
    let mut glb = Vec::new();
    write_coverage_glb_to(&c, &mut glb).unwrap();
    assert!(glb.starts_with(b"glTF"));
}

/// One small triangle of `area` mm² facing the camera `distance` mm away.
fn speck(distance: f64, area: f64) -> SurfaceMesh {
    let mut b = Builder::default();
    let side = (2.0 * area).sqrt();
    let c = DVec3::new(0.0, 0.0, distance);
    b.triangle(c, c + DVec3::X * side, c + DVec3::Y * side, -DVec3::Z);
    b.build()
}

#[test]
fn a_far_speck_is_not_resolved_and_a_near_one_is() {
    let view = [View::new(DVec3::ZERO, DVec3::Z, DVec3::Y, 60.0, 64, 64).unwrap()];
    let centerline = straight_centerline(DVec3::ZERO, DVec3::new(0.0, 0.0, 300.0));
    // At 64 px over 60°, a facing pixel covers (2 tan 30° / 64)² z² mm²: 0.13 mm² at 20 mm, 13 at 200.
    for (distance, expected) in [(20.0, 100.0), (200.0, 0.0)] {
        let mesh = speck(distance, 0.5);
        let surface = Surface::new(&mesh, &centerline, &CoverageParams::default()).unwrap();
        let scene = Scene::new(&mesh).unwrap();
        for method in [Method::IdBuffer, Method::Rays] {
            let c = measure_coverage(&surface, &[Pass::whole(&scene, &view)], method).unwrap();
            assert!((c.percent() - expected).abs() < 1e-9, "{method:?} at {distance} mm: {}", c.percent());
        }
    }
}

/// The tube with three rings, and cameras every 5 mm along its axis looking down it, both ways.
fn folded_tube_and_cameras() -> (SurfaceMesh, [Vec<View>; 2]) {
    let mut b = Builder::default();
    tube(&mut b, RADIUS, LENGTH, 96, 1.0, true);
    for (z, inner) in [(30.0, 6.5), (60.0, 5.0), (85.0, 7.0)] {
        ring(&mut b, z, 2.5, inner, RADIUS, 96);
    }
    let mesh = b.build();
    let along = |z: f64, d: DVec3| {
        // Slightly off the axis and tilted, as a real camera path is, so no symmetry hides an error.
        let p = DVec3::new(1.5 * (z * 0.1).sin(), 1.0 * (z * 0.07).cos(), z);
        View::looking(p, d + DVec3::new(0.05, -0.03, 0.0), DVec3::Y, 90.0, 64, 64).unwrap()
    };
    let forward = (1..23).map(|i| along(5.0 * i as f64, DVec3::Z)).collect();
    let backward = (1..23).rev().map(|i| along(5.0 * i as f64, -DVec3::Z)).collect();
    (mesh, [forward, backward])
}

#[test]
fn the_two_methods_agree_on_a_folded_tube_and_unions_behave() {
    let (mesh, [forward, backward]) = folded_tube_and_cameras();
    let surface = Surface::new(&mesh, &axis_centerline(), &CoverageParams::default()).unwrap();
    let scene = Scene::new(&mesh).unwrap();
    let measure = |views: &[View], m| measure_coverage(&surface, &[Pass::whole(&scene, views)], m).unwrap();
    let mut by_method: Vec<[Coverage<'_>; 3]> = Vec::new();
    for m in [Method::IdBuffer, Method::Rays] {
        let (f, b) = (measure(&forward, m), measure(&backward, m));
        let u = f.union(&b).unwrap();
        assert!(u.percent() >= f.percent().max(b.percent()));
        assert!(u.percent() <= f.percent() + b.percent() + 1e-9);
        for c in [&f, &b, &u] {
            assert!((0.0..=100.0).contains(&c.percent()));
        }
        by_method.push([f, b, u]);
    }
    for (name, i) in [("forward", 0), ("backward", 1), ("both", 2)] {
        let (a, b) = (&by_method[0][i], &by_method[1][i]);
        let pp = agreement_pp(a, b).unwrap();
        eprintln!("{name}: id buffer {:.3} %, rays {:.3} %, {pp:.3} pp apart", a.percent(), b.percent());
        assert!(pp < 0.5, "{name}: {pp} pp");
    }
    // The rings' faces looking back towards the start are only seen going forwards: one-way < both.
    assert!(by_method[0][2].percent() > by_method[0][0].percent() + 2.0);
    // Along the centerline the bins add up to the totals.
    let bins = by_method[0][2].along_centerline(10.0).unwrap();
    assert_eq!(bins.len(), 12);
    let area: f64 = bins.iter().map(|b| b.area_mm2()).sum();
    let seen: f64 = bins.iter().map(|b| b.seen_area_mm2()).sum();
    assert!(
        (area - surface.area_mm2()).abs() < 1e-6 * area
            && (seen - by_method[0][2].seen_area_mm2()).abs() < 1e-6 * area
    );
    assert!(bins.iter().all(|b| b.percent().is_some_and(|p| (0.0..=100.0 + 1e-9).contains(&p))));
    // Mixing methods, or surfaces, is refused.
    assert!(matches!(by_method[0][0].union(&by_method[1][1]), Err(CoverageError::Incompatible(_))));
}

#[test]
fn the_result_does_not_depend_on_the_thread_count() {
    let (mesh, [forward, _]) = folded_tube_and_cameras();
    let surface = Surface::new(&mesh, &axis_centerline(), &CoverageParams::default()).unwrap();
    let scene = Scene::new(&mesh).unwrap();
    let run = |threads: usize, m: Method| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            summary(&measure_coverage(&surface, &[Pass::whole(&scene, &forward[..8])], m).unwrap())
        })
    };
    for m in [Method::IdBuffer, Method::Rays] {
        assert_eq!(run(1, m), run(3, m), "{m:?}");
    }
}

/// The mesh's triangles whose centroid satisfies `keep`, as a part with its map to the whole.
fn part(mesh: &SurfaceMesh, keep: impl Fn(DVec3) -> bool) -> (SurfaceMesh, Vec<u32>) {
    let mut b = Builder::default();
    let mut map = Vec::new();
    for t in 0..mesh.triangle_count() {
        let [p, q, r] = mesh.corners(t);
        if keep((p + q + r) / 3.0) {
            b.triangle(p, q, r, mesh.face_area_vector(t));
            map.push(t as u32);
        }
    }
    (b.build(), map)
}

#[test]
fn halves_see_only_themselves_and_an_identity_part_is_the_whole() {
    let (mesh, [forward, _]) = folded_tube_and_cameras();
    let surface = Surface::new(&mesh, &axis_centerline(), &CoverageParams::default()).unwrap();
    let scene = Scene::new(&mesh).unwrap();
    let whole = measure_coverage(&surface, &[Pass::whole(&scene, &forward)], Method::IdBuffer).unwrap();
    let (copy, identity) = part(&mesh, |_| true);
    let copy_scene = Scene::new(&copy).unwrap();
    let as_part =
        measure_coverage(&surface, &[Pass::part(&copy_scene, &identity, &forward)], Method::IdBuffer)
            .unwrap();
    assert_eq!(summary(&whole).replace("views = 22", ""), summary(&as_part).replace("views = 22", ""));

    // Two halves by the sign of y, each seen by its own cameras looking across from the other side: a
    // crude fly-over. Each half's views see nothing of the other half, so neither hides the other.
    let halves = [part(&mesh, |c| c.y >= 0.0), part(&mesh, |c| c.y < 0.0)];
    let scenes: Vec<Scene<'_>> = halves.iter().map(|(m, _)| Scene::new(m).unwrap()).collect();
    let views: Vec<Vec<View>> = [1.0, -1.0]
        .map(|side: f64| {
            (1..12)
                .map(|i| {
                    let p = DVec3::new(0.0, -side * 25.0, 10.0 * i as f64);
                    View::looking(p, DVec3::new(0.0, side, 0.0), DVec3::Z, 90.0, 96, 96).unwrap()
                })
                .collect()
        })
        .to_vec();
    let passes: Vec<Pass<'_>> = (0..2).map(|h| Pass::part(&scenes[h], &halves[h].1, &views[h])).collect();
    let [a, b] = [Method::IdBuffer, Method::Rays].map(|m| measure_coverage(&surface, &passes, m).unwrap());
    eprintln!("fly-over-like: id buffer {:.3} %, rays {:.3} %", a.percent(), b.percent());
    assert!(agreement_pp(&a, &b).unwrap() < 0.5);
    assert!(a.percent() > whole.percent(), "opened up, the tube shows more than from inside");
}

#[test]
fn polyps_are_seen_in_the_open_and_not_in_a_shadow() {
    let (plain, folded) = (closed_tube(LENGTH, false), closed_tube(LENGTH, true));
    let centerline = axis_centerline();
    let params = CoverageParams::default();
    let views = [axial_view()];
    // A "polyp" on the wall 20 mm ahead: in the open without the ring, in its shadow with it.
    let polyp = PolypSpec { id: 3, center_mm: DVec3::new(RADIUS, 0.0, CAMERA_Z + 20.0), radius_mm: 2.0 };
    for (mesh, seen) in [(&plain, true), (&folded, false)] {
        let surface = Surface::new(mesh, &centerline, &params).unwrap();
        let scene = Scene::new(mesh).unwrap();
        let c = measure_coverage(&surface, &[Pass::whole(&scene, &views)], Method::IdBuffer).unwrap();
        let v = c.polyp(&polyp).unwrap();
        // The wall within 2.4 mm of a centre on it: a disc of about π 2.4² mm².
        assert!((v.surface_mm2() - PI * 2.4 * 2.4).abs() < 1.5, "{}", v.surface_mm2());
        assert_eq!(v.is_seen(), seen, "{}", v.seen_fraction());
        assert_eq!(v.id(), 3);
    }
    let surface = Surface::new(&plain, &centerline, &params).unwrap();
    let scene = Scene::new(&plain).unwrap();
    let c = measure_coverage(&surface, &[Pass::whole(&scene, &views)], Method::IdBuffer).unwrap();
    let bad = PolypSpec { radius_mm: -1.0, ..polyp };
    assert!(matches!(c.polyp(&bad), Err(CoverageError::BadPolyp { id: 3, .. })));
}

#[test]
fn bad_passes_are_refused_with_their_index() {
    let (mesh, [forward, _]) = folded_tube_and_cameras();
    let surface = Surface::new(&mesh, &axis_centerline(), &CoverageParams::default()).unwrap();
    let scene = Scene::new(&mesh).unwrap();
    let other = closed_tube(LENGTH, false);
    let other_scene = Scene::new(&other).unwrap();
    let err = |passes: &[Pass<'_>]| measure_coverage(&surface, passes, Method::IdBuffer).unwrap_err();
    assert!(matches!(err(&[]), CoverageError::NoViews { passes: 0 }));
    assert!(matches!(err(&[Pass::whole(&scene, &[])]), CoverageError::NoViews { passes: 1 }));
    let e = err(&[Pass::whole(&scene, &forward), Pass::whole(&other_scene, &forward)]);
    assert!(matches!(e, CoverageError::NotTheWholeSurface { pass: 1, .. }), "{e}");
    let short = vec![0u32; 3];
    assert!(matches!(
        err(&[Pass::part(&other_scene, &short, &forward)]),
        CoverageError::MapLength { pass: 0, .. }
    ));
    let beyond = vec![u32::MAX; other.triangle_count()];
    assert!(matches!(
        err(&[Pass::part(&other_scene, &beyond, &forward)]),
        CoverageError::MapOutOfRange { pass: 0, .. }
    ));
    let bad = CoverageParams { max_footprint_mm2: -1.0, ..Default::default() };
    assert!(matches!(Surface::new(&mesh, &axis_centerline(), &bad), Err(CoverageError::BadParameter { .. })));
    // Coverages of different surfaces do not combine.
    let surface2 = Surface::new(&other, &axis_centerline(), &CoverageParams::default()).unwrap();
    let a = measure_coverage(&surface, &[Pass::whole(&scene, &forward)], Method::IdBuffer).unwrap();
    let b = measure_coverage(&surface2, &[Pass::whole(&other_scene, &forward)], Method::IdBuffer).unwrap();
    assert!(matches!(a.union(&b), Err(CoverageError::Incompatible(_))));
    assert!(matches!(agreement_pp(&a, &b), Err(CoverageError::Incompatible(_))));
}

/// A surface given each triangle's centerline point takes its arc positions from those points, and
/// given the nearest points is the surface that finds them; points that do not fit are refused.
#[test]
fn triangle_points_give_the_arcs_and_bad_ones_are_refused() {
    let mesh = closed_tube(LENGTH, false);
    let centerline = axis_centerline();
    let params = CoverageParams::default();
    let points = centerline.points();
    let centroid = |t: usize| mesh.corners(t).into_iter().sum::<DVec3>() / 3.0;
    let distance = |t: usize, p: u32| points[p as usize].position_mm.distance(centroid(t));
    let nearest: Vec<u32> = (0..mesh.triangle_count())
        .map(|t| (0..points.len() as u32).min_by(|&a, &b| distance(t, a).total_cmp(&distance(t, b))).unwrap())
        .collect();
    let found = Surface::new(&mesh, &centerline, &params).unwrap();
    let given = Surface::with_triangle_points(&mesh, &centerline, &nearest, &params).unwrap();
    assert_eq!((given.sample_count(), given.area_mm2()), (found.sample_count(), found.area_mm2()));
    for (t, &p) in nearest.iter().enumerate() {
        let (a, b) = (given.triangle_arc_mm(t), found.triangle_arc_mm(t));
        // Where two points are equally near, either may be the nearest.
        let tie = (0..points.len() as u32)
            .any(|q| points[q as usize].arc_mm == b && distance(t, q) == distance(t, p));
        assert!(a == b || tie, "triangle {t}: arc {a} given, {b} found");
    }
    // Any points: their own arcs.
    let last = points.len() as u32 - 1;
    let farther: Vec<u32> = nearest.iter().map(|&p| (p + 7).min(last)).collect();
    let moved = Surface::with_triangle_points(&mesh, &centerline, &farther, &params).unwrap();
    assert!(farther.iter().enumerate().all(|(t, &p)| moved.triangle_arc_mm(t) == points[p as usize].arc_mm));
    assert!(
        (0..mesh.triangle_count()).filter(|&t| moved.triangle_arc_mm(t) != found.triangle_arc_mm(t)).count()
            > 1000
    );
    let err =
        |points: &[u32]| Surface::with_triangle_points(&mesh, &centerline, points, &params).unwrap_err();
    let e = err(&nearest[1..]);
    assert!(
        matches!(e, CoverageError::TrianglePointsLength { given, triangles } if given + 1 == triangles),
        "{e}"
    );
    let mut beyond = nearest.clone();
    beyond[5] = last + 1;
    let e = err(&beyond);
    assert!(matches!(e, CoverageError::TrianglePointOutOfRange { triangle: 5, .. }), "{e}");
}

#[test]
fn the_report_has_exactly_the_issue_keys_and_unions_for_both() {
    let (mesh, [forward, backward]) = folded_tube_and_cameras();
    let surface = Surface::new(&mesh, &axis_centerline(), &CoverageParams::default()).unwrap();
    let scene = Scene::new(&mesh).unwrap();
    let measure =
        |views: &[View]| measure_coverage(&surface, &[Pass::whole(&scene, views)], Method::IdBuffer).unwrap();
    let (f, b) = (measure(&forward), measure(&backward));
    // Every other view stands in for a second split orientation: a coverage of the same surface.
    let (f2, b2) = (measure(&forward[1..]), measure(&backward[1..]));
    let polyps = [PolypSpec { id: 7, center_mm: DVec3::new(RADIUS, 0.0, 50.0), radius_mm: 2.0 }];
    let (fb, turned) = (f.union(&b).unwrap(), f2.union(&b2).unwrap());
    let union_0_90 = fb.union(&turned).unwrap();
    let inputs = ReportInputs {
        flyover: Directions { antegrade: &f, retrograde: &b, both: &fb },
        flyover_union_0_90: &union_0_90,
        flythrough: Directions { antegrade: &f, retrograde: &b, both: &fb },
        patches_of: &f,
        polyps: &polyps,
        methods_agree_pp: 0.2,
        seconds: 1.5,
    };
    let report = coverage_report(&inputs).unwrap();
    let both = f.union(&b).unwrap().percent();
    assert_eq!(report.flythrough.both, both);
    assert_eq!((report.flyover.antegrade, report.flyover.retrograde), (f.percent(), b.percent()));
    assert!(report.flyover_union_0_90 >= both);
    assert_eq!(report.unseen_patches.len(), f.flagged_patches().count());
    let json = serde_json::to_value(&report).unwrap();
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    let mut top = keys(&json);
    top.sort();
    assert_eq!(
        top,
        [
            "flyover",
            "flyover_union_0_90",
            "flythrough",
            "methods_agree_pp",
            "polyps",
            "seconds",
            "unseen_patches"
        ]
    );
    for nav in ["flyover", "flythrough"] {
        let mut k = keys(&json[nav]);
        k.sort();
        assert_eq!(k, ["antegrade", "both", "retrograde"]);
    }
    let polyp = &json["polyps"][0];
    assert_eq!((polyp["id"].as_u64(), polyp["radius_mm"].as_f64()), (Some(7), Some(2.0)));
    let mut k = keys(&polyp["seen_fraction"]);
    k.sort();
    assert_eq!(k, ["flyover", "flythrough_antegrade", "flythrough_retrograde"]);
    if let Some(patch) = json["unseen_patches"].get(0) {
        let mut k = keys(patch);
        k.sort();
        assert_eq!(k, ["arc_mm", "area_mm2", "centroid"]);
    }
    let bad = ReportInputs { seconds: f64::NAN, ..inputs };
    assert!(matches!(coverage_report(&bad), Err(CoverageError::BadParameter { name: "seconds", .. })));
    let by_rays = measure_coverage(&surface, &[Pass::whole(&scene, &forward)], Method::Rays).unwrap();
    let mixed = ReportInputs { flyover_union_0_90: &by_rays, ..inputs };
    assert!(matches!(coverage_report(&mixed), Err(CoverageError::Incompatible(_))), "methods mixed");
}

#[test]
fn summary_lists_the_golden_keys() {
    let mesh = plane_with_two_occluders();
    let centerline = straight_centerline(DVec3::new(-30.0, 0.0, 5.0), DVec3::new(30.0, 0.0, 5.0));
    let surface = Surface::new(&mesh, &centerline, &CoverageParams::default()).unwrap();
    let scene = Scene::new(&mesh).unwrap();
    let c = measure_coverage(&surface, &[Pass::whole(&scene, &[overhead_view()])], Method::Rays).unwrap();
    let s = summary(&c);
    for line in
        ["method = rays", "views = 1", "patches = 2", "flagged_patches = 0", "flagged_area_mm2 = 0.000"]
    {
        assert!(s.lines().any(|l| l == line), "{line} missing from\n{s}");
    }
    for key in ["area_mm2", "seen_area_mm2", "coverage_percent", "seen_fnv1a64", "seen_samples", "patch"] {
        assert!(s.lines().any(|l| l.starts_with(&format!("{key} = "))), "{key} missing from\n{s}");
    }
}
