//! Ray casting, shading and output on small synthetic meshes: a marching-cubes ball and hand-built strips.
#![allow(clippy::unwrap_used)]

use flyover_mesh::{MeshParams, SurfaceMesh, extract_surface};
use flyover_render::{
    ExportError, IdBuffer, Image, NO_HIT, RenderError, Scene, ShadeParams, View, cast, cast_pixel,
    cast_views, cast_wanted, cast_within, render, shade, summary, write_gif, write_png, write_png_frames,
    write_views_json,
};
use flyover_volume::{Geometry, SegmentParams, Volume, segment};
use glam::DVec3;

const BALL_CENTRE: f64 = 12.0;
const BALL_RADIUS: f64 = 8.0;

/// The inner surface of an air ball of radius 8 mm centred at (12, 12, 12) mm, on a 1 mm grid.
fn ball() -> SurfaceMesh {
    let centre = DVec3::splat(BALL_CENTRE);
    let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
    let scan = Volume::from_fn([25, 25, 25], geometry, |[i, j, k]| {
        let r = (DVec3::new(i as f64, j as f64, k as f64) - centre).length();
        (-1000.0 + 1000.0 * (r - (BALL_RADIUS - 0.5)).clamp(0.0, 1.0)) as i16
    })
    .unwrap();
    let lumen = segment(&scan, &SegmentParams::default()).unwrap();
    extract_surface(&scan, &lumen, &MeshParams::default()).unwrap()
}

/// Ten 1 mm × 8 mm rectangles (two triangles each) side by side along x in the plane z = 10, facing −z
/// (towards a camera at the origin looking +z), listed in scrambled order: rectangle `k` (triangles `2k`,
/// `2k + 1`) covers x ∈ [slot(k) − 5, slot(k) − 4) mm with `slot(k) = 7k mod 10`, so mesh order is not
/// the spatial order the BVH sorts its primitives by.
fn scrambled_strip() -> SurfaceMesh {
    let slot = |k: u32| (7 * k) % 10;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for k in 0..10u32 {
        let x0 = slot(k) as f32 - 5.0;
        let base = positions.len() as u32;
        // Counter-clockwise seen from −z, so the face normal is −z.
        positions.extend([[x0 + 1.0, -4.0, 10.0], [x0, -4.0, 10.0], [x0, 4.0, 10.0], [x0 + 1.0, 4.0, 10.0]]);
        triangles.extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
    }
    let normals = vec![[0.0, 0.0, -1.0]; positions.len()];
    SurfaceMesh::new(positions, normals, triangles).unwrap()
}

fn centre_view(width: u32, height: u32) -> View {
    View::new(DVec3::splat(BALL_CENTRE), DVec3::Z, DVec3::Y, 90.0, width, height).unwrap()
}

/// Möller–Trumbore in f64: distance to triangle `t` along the ray, if it is hit in front.
fn distance_to(mesh: &SurfaceMesh, t: usize, origin: DVec3, dir: DVec3) -> Option<f64> {
    let [a, b, c] = mesh.corners(t);
    let (e1, e2) = (b - a, c - a);
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-12 {
        return None;
    }
    let s = origin - a;
    let u = s.dot(p) / det;
    let q = s.cross(e1);
    let v = dir.dot(q) / det;
    let d = e2.dot(q) / det;
    (u >= -1e-9 && v >= -1e-9 && u + v <= 1.0 + 1e-9 && d > 0.0).then_some(d)
}

#[test]
fn camera_inside_the_ball_sees_only_front_faces_at_the_radius() {
    let mesh = ball();
    let scene = Scene::new(&mesh).unwrap();
    // Off centre, so distances vary across the image: the analytic distance to a sphere along each ray.
    let eye = DVec3::splat(BALL_CENTRE) + DVec3::new(2.0, -1.0, 0.5);
    let view = View::looking(eye, DVec3::new(1.0, 0.3, 0.2), DVec3::Z, 100.0, 48, 40).unwrap();
    let ids = cast(&scene, &view);
    let mut worst: f64 = 0.0;
    for y in 0..view.height() {
        for x in 0..view.width() {
            let hit = ids.hit(x, y).expect("a closed ball leaves no pixel unhit");
            assert!(hit.front_facing, "pixel ({x}, {y}) hit a back face");
            let d = view.ray_direction(x, y);
            let oc = eye - DVec3::splat(BALL_CENTRE);
            let b = oc.dot(d);
            let analytic = -b + (b * b - oc.length_squared() + BALL_RADIUS * BALL_RADIUS).sqrt();
            worst = worst.max((f64::from(hit.depth_mm) - analytic).abs());
        }
    }
    assert!(worst < 1.0, "depth strays {worst} mm from the sphere, more than a voxel");
}

#[test]
fn ids_are_the_closest_triangles_by_brute_force() {
    let mesh = ball();
    let scene = Scene::new(&mesh).unwrap();
    let view = centre_view(40, 30);
    let ids = cast(&scene, &view);
    let mut same = 0;
    for y in 0..view.height() {
        for x in 0..view.width() {
            let (origin, dir) = (view.position(), view.ray_direction(x, y));
            let closest = (0..mesh.triangle_count())
                .filter_map(|t| distance_to(&mesh, t, origin, dir).map(|d| (d, t)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .unwrap();
            let hit = ids.hit(x, y).unwrap();
            // The reported triangle really is hit at the reported distance, which is the closest one; only
            // at a shared edge may the id differ from the brute-force pick.
            let own =
                distance_to(&mesh, hit.triangle as usize, origin, dir).expect("its triangle is on the ray");
            assert!((own - f64::from(hit.depth_mm)).abs() < 1e-3, "pixel ({x}, {y})");
            assert!((own - closest.0).abs() < 1e-3, "pixel ({x}, {y}): {own} vs closest {}", closest.0);
            same += usize::from(hit.triangle as usize == closest.1);
        }
    }
    assert!(same * 100 >= view.pixel_count() * 99, "only {same} of {} ids agree", view.pixel_count());
}

#[test]
fn packets_give_every_ray_the_single_ray_answer() {
    let mesh = ball();
    let scene = Scene::new(&mesh).unwrap();
    // Odd sizes leave partial tiles at the right and bottom; an off-centre camera mixes near and far walls.
    for view in [
        View::looking(DVec3::new(7.0, 14.0, 11.0), DVec3::new(1.0, -0.2, 0.4), DVec3::Z, 110.0, 37, 29),
        View::looking(DVec3::new(12.0, 12.0, -20.0), DVec3::Z, DVec3::Y, 40.0, 1, 13),
    ] {
        let view = view.unwrap();
        let ids = cast(&scene, &view);
        for y in 0..view.height() {
            for x in 0..view.width() {
                let single = scene.first_hit(view.position(), view.ray_direction(x, y));
                assert_eq!(ids.hit(x, y), single, "pixel ({x}, {y}) of {view:?}");
            }
        }
    }
    assert_eq!(scene.first_hit(DVec3::splat(12.0), DVec3::ZERO), None);
}

#[test]
fn a_far_plane_keeps_the_nearer_hits_and_drops_the_rest() {
    let mesh = ball();
    let scene = Scene::new(&mesh).unwrap();
    // Off centre, looking at the far wall 12 mm away with a wide field: depths along look fall towards
    // the image's edges, so a plane at 7 mm cuts the image.
    let view =
        View::looking(DVec3::new(16.0, 11.0, 12.5), DVec3::new(-1.0, 0.2, -0.1), DVec3::Z, 120.0, 37, 29)
            .unwrap();
    let full = cast(&scene, &view);
    let far = 7.0;
    let near = cast_within(&scene, &view, far);
    let (mut kept, mut dropped) = (0, 0);
    for y in 0..view.height() {
        for x in 0..view.width() {
            let hit = full.hit(x, y).expect("the ball is closed");
            assert_eq!(cast_pixel(&scene, &view, x, y), Some(hit), "pixel ({x}, {y}) alone");
            let z = f64::from(hit.depth_mm) * view.ray_direction(x, y).dot(view.look());
            let got = near.hit(x, y);
            if z < far * (1.0 - 1e-4) {
                assert_eq!(got, Some(hit), "pixel ({x}, {y}) at depth {z} before the plane");
                kept += 1;
            } else if z > far * (1.0 + 1e-4) {
                assert_eq!(got, None, "pixel ({x}, {y}) at depth {z} beyond the plane");
                dropped += 1;
            }
        }
    }
    assert!(kept > 100 && dropped > 100, "the plane cuts the image: {kept} kept, {dropped} dropped");
    assert_eq!(cast_within(&scene, &view, f64::INFINITY), full);
    for nothing in [0.0, -3.0, f64::NAN] {
        assert!(cast_within(&scene, &view, nothing).triangles().iter().all(|&t| t == NO_HIT), "{nothing}");
    }
    assert_eq!(cast_pixel(&scene, &view, view.width(), 0), None, "outside the image");
}

#[test]
fn short_single_rays_agree_with_the_unlimited_one_and_with_brute_force() {
    let mesh = ball();
    let scene = Scene::new(&mesh).unwrap();
    let origin = DVec3::new(14.0, 9.5, 13.0);
    let mut near_and_far = [0, 0];
    for i in 0..400 {
        let t = f64::from(i);
        let dir = DVec3::new((t * 0.61).sin(), (t * 0.37).cos(), (t * 0.23).sin() - 0.1);
        let hit = scene.first_hit(origin, dir).expect("inside a closed ball");
        let depth = f64::from(hit.depth_mm);
        let nearest = (0..mesh.triangle_count())
            .filter_map(|k| distance_to(&mesh, k, origin, dir.normalize()))
            .fold(f64::INFINITY, f64::min);
        assert!((nearest - depth).abs() < 1e-3, "ray {i}: {depth} vs brute force {nearest}");
        for max in [3.0, 6.0, 9.0, 12.0, 20.0] {
            let within = scene.first_hit_within(origin, dir * 2.5, max);
            let occluded = scene.occluded(origin, dir, max);
            assert_eq!(within.is_some(), occluded, "ray {i} within {max}");
            if depth < max * (1.0 - 1e-6) {
                assert_eq!(within, Some(hit), "ray {i}: a hit at {depth} is within {max}");
                near_and_far[0] += 1;
            } else if depth > max * (1.0 + 1e-6) {
                assert_eq!(within, None, "ray {i}: a hit at {depth} is beyond {max}");
                near_and_far[1] += 1;
            }
        }
        assert_eq!(scene.first_hit_within(origin, dir, f64::INFINITY), Some(hit));
        assert!(
            !scene.occluded(origin, dir, f64::NAN) && scene.first_hit_within(origin, dir, -1.0).is_none()
        );
    }
    assert!(near_and_far.iter().all(|&n| n > 300), "{near_and_far:?}");
    assert!(!scene.occluded(origin, DVec3::ZERO, 10.0));
}

#[test]
fn wanted_pixels_get_the_cast_answers_within_their_limits() {
    let mesh = ball();
    let scene = Scene::new(&mesh).unwrap();
    // Inside looking at near and far walls, a 170° view whose edge triangles straddle the camera plane,
    // the outside of the ball (back faces, misses around it), and odd sizes.
    let views = [
        View::looking(DVec3::new(7.0, 14.0, 11.0), DVec3::new(1.0, -0.2, 0.4), DVec3::Z, 110.0, 37, 29),
        View::looking(DVec3::new(16.0, 11.0, 12.5), DVec3::new(-1.0, 0.2, -0.1), DVec3::Z, 170.0, 64, 48),
        View::looking(DVec3::new(12.0, 12.0, -20.0), DVec3::Z, DVec3::Y, 40.0, 31, 13),
        View::looking(DVec3::new(12.5, 11.5, 12.2), DVec3::NEG_Y, DVec3::X, 90.0, 128, 128),
    ];
    // One buffer for every cast, as the coverage stage keeps one: a cast that set few pixels is undone
    // pixel by pixel before the next, one that set many (every pixel asked) is written over whole.
    let mut ids = IdBuffer::misses(1, 1);
    // Every pixel (whole tiles go as packets), every 7th (one ray each), a dense corner; limits of
    // nothing, the whole ray, and depths that cut some rays short.
    let patterns: [fn(usize) -> f32; 4] = [
        |_| f32::INFINITY,
        |i| if i % 7 == 0 { f32::INFINITY } else { 0.0 },
        |i| if i % 128 < 40 { 6.0 + (i % 11) as f32 } else { f32::NAN },
        |i| if i % 3 == 0 { 9.0 } else { -1.0 },
    ];
    let (mut kept, mut cut) = (0, 0);
    for view in views {
        let view = view.unwrap();
        let full = cast(&scene, &view);
        for limit_of in patterns {
            let limits: Vec<f32> = (0..view.pixel_count()).map(limit_of).collect();
            cast_wanted(&scene, &view, &limits, &mut ids);
            assert_eq!((ids.width(), ids.height()), (view.width(), view.height()));
            for (i, (got, all)) in ids.hits().zip(full.hits()).enumerate() {
                let limit = limits[i];
                let expected = all.filter(|h| limit > 0.0 && h.depth_mm <= limit);
                assert_eq!(got, expected, "pixel {i}, limit {limit}");
                kept += usize::from(expected.is_some());
                cut += usize::from(limit > 0.0 && all.is_some() && expected.is_none());
            }
        }
    }
    assert!(kept > 10_000 && cut > 1_000, "{kept} kept, {cut} cut short");
}

#[test]
fn ids_map_back_from_bvh_order_to_mesh_order() {
    let mesh = scrambled_strip();
    let scene = Scene::new(&mesh).unwrap();
    // 40 columns over the strip's 10 mm at 10 mm distance: fov chosen so the image spans x ∈ [−5, 5] mm.
    let fov = 2.0 * (0.5f64).atan().to_degrees();
    let view = View::new(DVec3::ZERO, DVec3::Z, DVec3::Y, fov, 40, 40).unwrap();
    let ids = cast(&scene, &view);
    for x in 0..40 {
        // right = look × up = −x: image column x looks at world x = 5 − 10 (x + ½) / 40.
        let world_x = 5.0 - 10.0 * (x as f64 + 0.5) / 40.0;
        let slot = (world_x + 5.0).floor() as u32;
        let rectangle = (0..10u32).find(|&k| (7 * k) % 10 == slot).unwrap();
        let hit = ids.hit(x, 20).unwrap();
        assert_eq!(hit.triangle / 2, rectangle, "column {x} at x = {world_x} mm");
        // Depth is the distance along the slanted ray to the plane z = 10.
        let along_ray = 10.0 / view.ray_direction(x, 20).z;
        assert!(hit.front_facing && (f64::from(hit.depth_mm) - along_ray).abs() < 1e-4, "{hit:?}");
    }
}

#[test]
fn rays_outside_miss_and_the_outside_of_the_wall_is_a_back_face() {
    let mesh = ball();
    let scene = Scene::new(&mesh).unwrap();
    let outside = DVec3::new(BALL_CENTRE, BALL_CENTRE, -30.0);
    let away = View::new(outside, DVec3::NEG_Z, DVec3::Y, 60.0, 16, 16).unwrap();
    assert!(cast(&scene, &away).triangles().iter().all(|&t| t == NO_HIT));
    let toward = View::new(outside, DVec3::Z, DVec3::Y, 20.0, 16, 16).unwrap();
    let ids = cast(&scene, &toward);
    let hits: Vec<_> = ids.hits().flatten().collect();
    assert!(!hits.is_empty() && hits.iter().all(|h| !h.front_facing));
    // The nearest point of the ball is 30 + 12 − 8 = 34 mm away, on the axis.
    assert!(hits.iter().all(|h| h.depth_mm > 33.0));
    let image = shade(&mesh, &toward, &ids, &ShadeParams::default(), None).unwrap();
    let centre = image.get_pixel(8, 8).0;
    assert!(centre[2] > centre[0], "back faces are drawn in the blue back_albedo: {centre:?}");
    assert_eq!(image.get_pixel(0, 0).0, [0, 0, 0], "a corner ray misses into the background");
}

#[test]
fn output_is_the_same_on_one_and_two_threads() {
    let mesh = ball();
    let scene = Scene::new(&mesh).unwrap();
    let view = View::looking(DVec3::new(10.0, 13.0, 12.0), DVec3::X, DVec3::Z, 75.0, 64, 48).unwrap();
    let on = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| render(&scene, &view, &ShadeParams::default(), None).unwrap())
    };
    let (one, two) = (on(1), on(2));
    assert_eq!(one.ids, two.ids);
    assert_eq!(one.image.as_raw(), two.image.as_raw());
    assert_eq!(summary(&one.ids), summary(&two.ids));
    assert_eq!(Scene::new(&mesh).map(|s| cast(&s, &view)).unwrap(), one.ids, "the BVH build is repeatable");
}

#[test]
fn per_triangle_colours_paint_front_faces() {
    let mesh = scrambled_strip();
    let scene = Scene::new(&mesh).unwrap();
    let view = View::new(DVec3::ZERO, DVec3::Z, DVec3::Y, 53.0, 20, 20).unwrap();
    let green: Vec<[u8; 3]> = vec![[0, 200, 0]; mesh.triangle_count()];
    let frame = render(&scene, &view, &ShadeParams::default(), Some(&green)).unwrap();
    let p = frame.image.get_pixel(10, 10).0;
    assert!(p[1] > 100 && p[0] == p[2], "lit green: {p:?}");
    let short = &green[1..];
    let err = render(&scene, &view, &ShadeParams::default(), Some(short)).unwrap_err();
    assert!(matches!(err, RenderError::ColorCount { expected: 20, given: 19 }), "{err}");
    let other = centre_view(20, 10);
    let err = shade(&mesh, &other, &frame.ids, &ShadeParams::default(), None).unwrap_err();
    assert!(matches!(err, RenderError::ViewMismatch { .. }), "{err}");
}

#[test]
fn shading_rejects_ids_of_another_mesh() {
    let ball = ball();
    let scene = Scene::new(&ball).unwrap();
    let view = centre_view(8, 8);
    let ids = cast(&scene, &view);
    let err = shade(&scrambled_strip(), &view, &ids, &ShadeParams::default(), None).unwrap_err();
    assert!(matches!(err, RenderError::TriangleOutOfRange { triangles: 20, .. }), "{err}");
}

#[test]
fn cast_views_counts_every_ray() {
    let mesh = ball();
    let scene = Scene::new(&mesh).unwrap();
    let views = [centre_view(10, 10), centre_view(20, 5)];
    let (buffers, stats) = cast_views(&scene, &views);
    assert_eq!(buffers.len(), 2);
    assert_eq!(buffers[1].triangles().len(), 100);
    assert_eq!(stats.rays, 200);
    assert!(stats.seconds > 0.0 && stats.rays_per_second > 0.0);
    let json = serde_json::to_value(stats).unwrap();
    assert_eq!(json["rays"], 200);
}

#[test]
fn degenerate_meshes_and_bad_buffers_are_rejected() {
    let flat = SurfaceMesh::new(vec![[1.0, 1.0, 1.0]; 3], vec![[0.0, 0.0, 1.0]; 3], vec![[0, 1, 2]]).unwrap();
    assert!(matches!(Scene::new(&flat).unwrap_err(), RenderError::DegenerateMesh { triangles: 1 }));
    // A single triangle is a scene: its one leaf is hit, from the front.
    let positions = vec![[-1.0, -1.0, 5.0], [-1.0, 1.0, 5.0], [1.0, 0.0, 5.0]];
    let one = SurfaceMesh::new(positions, vec![[0.0, 0.0, -1.0]; 3], vec![[0, 1, 2]]).unwrap();
    let hit = Scene::new(&one).unwrap().first_hit(DVec3::ZERO, DVec3::Z).unwrap();
    assert_eq!((hit.triangle, hit.depth_mm, hit.front_facing), (0, 5.0, true));
    let err = IdBuffer::new(2, 1, vec![0], vec![1.0], vec![true]).unwrap_err();
    assert!(matches!(err, RenderError::BufferLength { field: "triangles", given: 1, .. }), "{err}");
    let err = IdBuffer::new(1, 1, vec![NO_HIT], vec![1.0], vec![false]).unwrap_err();
    assert!(matches!(err, RenderError::InconsistentPixel { pixel: 0 }), "{err}");
    let err = IdBuffer::new(1, 1, vec![3], vec![f32::INFINITY], vec![true]).unwrap_err();
    assert!(matches!(err, RenderError::InconsistentPixel { pixel: 0 }), "{err}");
}

/// A fresh, empty folder under the system temp dir for one test.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("flyover-render-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn png_gif_and_cameras_are_written_and_read_back() {
    let mesh = ball();
    let scene = Scene::new(&mesh).unwrap();
    let frames: Vec<Image> = (0..3)
        .map(|k| {
            let look = DVec3::new(1.0, f64::from(k) * 0.3, 0.0);
            let view = View::looking(DVec3::splat(BALL_CENTRE), look, DVec3::Z, 80.0, 24, 16).unwrap();
            render(&scene, &view, &ShadeParams::default(), None).unwrap().image
        })
        .collect();
    let dir = scratch("io");

    let png = dir.join("frame.png");
    write_png(&png, &frames[0]).unwrap();
    assert_eq!(image::open(&png).unwrap().into_rgb8(), frames[0], "PNG is lossless");
    let paths = write_png_frames(&dir, "flyover", [(3, &frames[1]), (12, &frames[2])]).unwrap();
    assert_eq!(paths, [dir.join("flyover_00003.png"), dir.join("flyover_00012.png")]);
    assert_eq!(image::open(&paths[1]).unwrap().into_rgb8(), frames[2]);

    let gif = dir.join("flyover.gif");
    write_gif(&gif, &frames, 80).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&gif).unwrap());
    let decoder = image::codecs::gif::GifDecoder::new(file).unwrap();
    let decoded = image::AnimationDecoder::into_frames(decoder).collect_frames().unwrap();
    assert_eq!(decoded.len(), 3);
    assert_eq!(decoded[2].buffer().dimensions(), (24, 16));
    assert_eq!(decoded[1].delay().numer_denom_ms(), (80, 1));

    let cams = dir.join("cameras.json");
    let view = centre_view(4, 3);
    write_views_json(&cams, &[view]).unwrap();
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&cams).unwrap()).unwrap();
    assert_eq!(json[0]["look"], serde_json::json!([0.0, 0.0, 1.0]));
    assert_eq!(json[0]["fov_deg"], 90.0);

    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).collect();
    assert_eq!(leftovers.len(), 5, "no temporary files remain");
    assert!(matches!(write_gif(&gif, &[], 10).unwrap_err(), ExportError::NoFrames));
    let odd = [frames[0].clone(), Image::new(5, 5)];
    assert!(matches!(write_gif(&gif, &odd, 10).unwrap_err(), ExportError::FrameSize { index: 1, .. }));
    let missing = dir.join("no-such-dir").join("x.png");
    assert!(matches!(write_png(&missing, &frames[0]).unwrap_err(), ExportError::Io { .. }));
    std::fs::remove_dir_all(&dir).unwrap();
}
