//! Distance field and centerline on analytic tubes whose true centerline is known exactly: a straight
//! oblique tube on anisotropic voxels, a curved tube along a circular arc, and a U of two tubes separated
//! by a one-voxel wall; plus the bad inputs and the exports.
#![allow(clippy::unwrap_used)]

use flyover_centerline::{
    CSV_HEADER, Centerline, CenterlineError, CenterlineParams, CenterlinePoint, Endpoints, MARKUPS_SCHEMA,
    distance_field, distance_summary, error_vs_truth, extract_centerline, march_grid_dims, save_csv,
    save_markups, summary, write_csv, write_markups,
};
use flyover_volume::{Connectivity, Geometry, LumenMask, Volume};
use glam::DVec3;

/// A lumen mask of `dims` voxels of `spacing` at the origin, lumen where `inside(p mm)`.
fn mask(dims: [usize; 3], spacing: DVec3, inside: impl Fn(DVec3) -> bool) -> LumenMask {
    let g = Geometry::axis_aligned(DVec3::ZERO, spacing).unwrap();
    let v = Volume::from_fn(dims, g, |[i, j, k]| {
        u8::from(inside(DVec3::new(i as f64, j as f64, k as f64) * spacing))
    })
    .unwrap();
    LumenMask::from_mask(&v, Connectivity::Six).unwrap()
}

/// Distance from `p` to the segment `a`–`b`.
fn to_segment(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
    p.distance(a + (b - a) * t)
}

/// Every point and every chord between neighbours, sampled every 0.1 mm, lies in a lumen voxel.
fn assert_inside(field: &flyover_centerline::DistanceField, c: &Centerline) {
    for w in c.points().windows(2) {
        let (a, b) = (w[0].position_mm, w[1].position_mm);
        let n = (a.distance(b) / 0.1).ceil() as usize;
        for s in 0..=n {
            let p = a.lerp(b, s as f64 / n as f64);
            assert!(field.lumen_voxel_at_mm(p).is_some(), "{p:?} between {a:?} and {b:?} is not lumen");
        }
    }
}

/// The invariants every centerline keeps.
fn assert_well_formed(c: &Centerline, params: &CenterlineParams) {
    let pts = c.points();
    assert_eq!(pts[0].arc_mm, 0.0);
    for w in pts.windows(2) {
        assert!(w[1].arc_mm > w[0].arc_mm);
        let step = w[1].arc_mm - w[0].arc_mm;
        assert!((step - params.step_mm).abs() < 0.05 * params.step_mm + 1e-9, "step {step}");
    }
    for p in pts {
        assert!((p.tangent.length() - 1.0).abs() < 1e-9);
        assert_eq!(p.segment, (p.arc_mm / params.segment_length_mm).floor() as u32);
    }
}

#[test]
fn straight_oblique_tube_on_anisotropic_voxels() {
    // Radius 4 mm from a to b with rounded ends; spacing 0.8 × 0.9 × 1.2 mm.
    let (a, b, r) = (DVec3::new(8.0, 9.0, 7.0), DVec3::new(30.0, 20.0, 60.0), 4.0);
    let lumen = mask([48, 36, 58], DVec3::new(0.8, 0.9, 1.2), |p| to_segment(p, a, b) < r);
    let field = distance_field(&lumen).unwrap();
    let params = CenterlineParams::default();
    let c = extract_centerline(&field, &params).unwrap();
    assert_well_formed(&c, &params);
    assert_inside(&field, &c);
    // Rectum: the lower end in z.
    assert!(c.rectum_mm().distance(a) < 2.0, "{:?}", c.rectum_mm());
    assert!(c.caecum_mm().distance(b) < 2.0, "{:?}", c.caecum_mm());
    assert!(c.points().iter().all(|p| p.tangent.dot((b - a).normalize()) > 0.95));
    let e = error_vs_truth(&c, &[a, b], &[r, r], r, &[]).unwrap();
    assert!(e.mean_mm < 0.3 && e.max_mm < 0.8, "{e:?}");
    assert!((e.length_ratio - 1.0).abs() < 0.04, "{e:?}");
    assert!(e.radius_rel_err_mean < 0.1, "{e:?}");
}

/// Nearest point of the arc of radius `rc` in the x-z plane around `centre`, between ±60°.
fn on_arc(p: DVec3, centre: DVec3, rc: f64) -> DVec3 {
    let d = p - centre;
    let limit = 60f64.to_radians();
    let phi = d.z.atan2(d.x).clamp(-limit, limit);
    centre + rc * DVec3::new(phi.cos(), 0.0, phi.sin())
}

#[test]
fn curved_tube_follows_its_arc_on_blocks_of_voxels() {
    // 0.6 mm voxels: fast marching runs on 2 × 2 × 2 blocks, the refinement on the voxels.
    let (centre, rc, r) = (DVec3::new(-4.0, 6.0, 28.0), 25.0, 5.0);
    let lumen = mask([56, 20, 94], DVec3::splat(0.6), |p| p.distance(on_arc(p, centre, rc)) < r);
    let field = distance_field(&lumen).unwrap();
    let params = CenterlineParams::default();
    let c = extract_centerline(&field, &params).unwrap();
    assert_well_formed(&c, &params);
    assert_inside(&field, &c);
    let truth: Vec<DVec3> = (-60..=60)
        .map(|deg| {
            centre
                + rc * DVec3::new(f64::from(deg).to_radians().cos(), 0.0, f64::from(deg).to_radians().sin())
        })
        .collect();
    let radius = vec![r; truth.len()];
    let e = error_vs_truth(&c, &truth, &radius, r, &[]).unwrap();
    assert!(e.mean_mm < 0.3 && e.max_mm < 1.0, "{e:?}");
    assert!((e.length_ratio - 1.0).abs() < 0.03, "{e:?}");
    assert!(e.radius_rel_err_mean < 0.1, "{e:?}");
    assert!(c.rectum_mm().z < c.caecum_mm().z);
}

/// Two tubes of square section along z, side by side with a one-voxel wall between them, joined by a
/// bridge over the wall's top: a U whose ends lie next to each other at the bottom.
fn u_shape(h: f64) -> LumenMask {
    let n = |mm: f64| (mm / h).round() as usize;
    let (w, wall) = (n(6.0), 1);
    let (x0, y0, z0) = (n(2.0), n(2.0), n(2.0));
    let (z_top, bridge) = (n(40.0), n(6.0));
    let nx = x0 + 2 * w + wall + n(2.0);
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::splat(h)).unwrap();
    let v = Volume::from_fn([nx, y0 + w + n(2.0), z_top + bridge + n(2.0)], g, |[i, j, k]| {
        let in_y = (y0..y0 + w).contains(&j);
        let left = (x0..x0 + w).contains(&i);
        let right = (x0 + w + wall..x0 + 2 * w + wall).contains(&i);
        let legs = (left || right) && (z0..z_top).contains(&k);
        let top = (x0..x0 + 2 * w + wall).contains(&i) && (z_top..z_top + bridge).contains(&k);
        u8::from(in_y && (legs || top))
    })
    .unwrap();
    LumenMask::from_mask(&v, Connectivity::Six).unwrap()
}

#[test]
fn the_path_goes_round_a_one_voxel_wall_between_touching_tubes() {
    for h in [1.0, 0.5] {
        let lumen = u_shape(h);
        let field = distance_field(&lumen).unwrap();
        let params = CenterlineParams::default();
        let c = extract_centerline(&field, &params).unwrap();
        assert_well_formed(&c, &params);
        assert_inside(&field, &c);
        // Down one leg and up the other, about 38 mm each, plus the turn: far more than the 7 mm straight
        // through the wall.
        assert!(c.length_mm() > 70.0, "h = {h}: {} mm", c.length_mm());
        assert!(c.points().iter().any(|p| p.position_mm.z > 40.0), "h = {h}: it never reaches the bridge");
    }
}

#[test]
fn given_endpoints_are_kept_and_checked() {
    let (a, b, r) = (DVec3::new(6.0, 6.0, 6.0), DVec3::new(6.0, 6.0, 40.0), 3.0);
    let lumen = mask([13, 13, 48], DVec3::ONE, |p| to_segment(p, a, b) < r);
    let field = distance_field(&lumen).unwrap();
    // Caecum below the rectum: the given order wins over the z rule.
    let (rectum, caecum) = (DVec3::new(6.3, 5.8, 35.0), DVec3::new(5.6, 6.2, 10.0));
    let params = CenterlineParams { endpoints: Endpoints::Given { rectum, caecum }, ..Default::default() };
    let c = extract_centerline(&field, &params).unwrap();
    assert_eq!(c.rectum_mm(), rectum);
    assert_eq!(c.caecum_mm(), caecum);
    assert!((c.length_mm() - 25.0).abs() < 1.0, "{}", c.length_mm());
    assert!(c.points()[5].tangent.z < -0.9);

    let outside = CenterlineParams {
        endpoints: Endpoints::Given { rectum, caecum: DVec3::new(0.0, 0.0, 20.0) },
        ..Default::default()
    };
    let e = extract_centerline(&field, &outside).unwrap_err();
    assert!(matches!(e, CenterlineError::EndpointOutsideLumen { which: "caecum", .. }), "{e}");
    assert!(e.to_string().contains("caecum endpoint (0.0, 0.0, 20.0) mm"), "{e}");

    let same = CenterlineParams {
        endpoints: Endpoints::Given { rectum, caecum: rectum + DVec3::splat(0.1) },
        ..Default::default()
    };
    assert!(matches!(extract_centerline(&field, &same), Err(CenterlineError::EndpointsCoincide { .. })));
}

#[test]
fn blobs_and_single_voxels_have_no_centerline() {
    let single = mask([5, 5, 5], DVec3::ONE, |p| p == DVec3::splat(2.0));
    let field = distance_field(&single).unwrap();
    assert_eq!(field.lumen_voxels(), 1);
    let e = extract_centerline(&field, &CenterlineParams::default()).unwrap_err();
    assert!(matches!(e, CenterlineError::EndpointsCoincide { lumen_voxels: 1, .. }), "{e}");

    // A sphere: both end caps are the whole sphere, centred on the same voxel.
    let ball = mask([21, 21, 21], DVec3::ONE, |p| p.distance(DVec3::splat(10.0)) < 8.0);
    let e = extract_centerline(&distance_field(&ball).unwrap(), &CenterlineParams::default()).unwrap_err();
    assert!(matches!(e, CenterlineError::EndpointsCoincide { .. }), "{e}");
}

#[test]
fn a_narrow_neck_that_blocks_cannot_pass_falls_back_to_voxels() {
    // 0.5 mm voxels (3 × 3 × 3 blocks) and a tube pinched to a one-voxel-wide neck halfway: blocks split
    // the lumen in two, the voxels do not.
    let (a, b) = (DVec3::new(6.0, 6.0, 5.0), DVec3::new(6.0, 6.0, 45.0));
    let lumen = mask([25, 25, 101], DVec3::splat(0.5), |p| {
        let neck = (p.z - 25.0).abs() < 1.0;
        if neck { (p.x - 6.0).abs() < 0.1 && (p.y - 6.0).abs() < 0.1 } else { to_segment(p, a, b) < 4.0 }
    });
    let field = distance_field(&lumen).unwrap();
    let c = extract_centerline(&field, &CenterlineParams::default()).unwrap();
    assert_inside(&field, &c);
    assert!(c.rectum_mm().z < 10.0 && c.caecum_mm().z > 40.0, "{:?} {:?}", c.rectum_mm(), c.caecum_mm());
}

#[test]
fn the_largest_component_is_the_one_followed() {
    // LumenMask keeps the largest component of a mask; a shorter, separate tube is dropped before us.
    let lumen = mask([30, 14, 50], DVec3::ONE, |p| {
        let long = to_segment(p, DVec3::new(7.0, 7.0, 5.0), DVec3::new(7.0, 7.0, 44.0)) < 3.0;
        let short = to_segment(p, DVec3::new(21.0, 7.0, 5.0), DVec3::new(21.0, 7.0, 20.0)) < 3.0;
        long || short
    });
    assert_eq!(lumen.stats().components.len(), 2);
    let field = distance_field(&lumen).unwrap();
    let c = extract_centerline(&field, &CenterlineParams::default()).unwrap();
    assert!(c.points().iter().all(|p| (p.position_mm.x - 7.0).abs() < 1.0));
    assert!((c.length_mm() - 39.0).abs() < 2.0, "{}", c.length_mm());
}

#[test]
fn bad_parameters_are_named() {
    let lumen =
        mask([9, 9, 20], DVec3::ONE, |p| to_segment(p, DVec3::splat(4.0), DVec3::new(4.0, 4.0, 15.0)) < 3.0);
    let field = distance_field(&lumen).unwrap();
    for (params, name) in [
        (CenterlineParams { step_mm: 0.0, ..Default::default() }, "step_mm"),
        (CenterlineParams { speed_floor: f64::NAN, ..Default::default() }, "speed_floor"),
        (CenterlineParams { segment_length_mm: -1.0, ..Default::default() }, "segment_length_mm"),
        (CenterlineParams { speed_power: 40, ..Default::default() }, "speed_power"),
        (
            CenterlineParams {
                endpoints: Endpoints::Given { rectum: DVec3::NAN, caecum: DVec3::ZERO },
                ..Default::default()
            },
            "endpoints",
        ),
    ] {
        let e = extract_centerline(&field, &params).unwrap_err();
        assert!(matches!(e, CenterlineError::BadParameter { name: n, .. } if n == name), "{e}");
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (centre, rc, r) = (DVec3::new(-4.0, 6.0, 28.0), 25.0, 5.0);
    let lumen = mask([56, 20, 94], DVec3::splat(0.6), |p| p.distance(on_arc(p, centre, rc)) < r);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let field = distance_field(&lumen).unwrap();
            let c = extract_centerline(&field, &CenterlineParams::default()).unwrap();
            (distance_summary(&field), summary(&c), c)
        })
    };
    let (one, two) = (run(1), run(3));
    assert_eq!(one.0, two.0);
    assert_eq!(one.1, two.1);
    assert_eq!(one.2, two.2);
}

fn point(arc_mm: f64, x: f64) -> CenterlinePoint {
    CenterlinePoint {
        position_mm: DVec3::new(x, 0.0, 0.0),
        tangent: DVec3::X,
        arc_mm,
        radius_mm: 2.0,
        segment: 0,
    }
}

#[test]
fn centerlines_are_only_constructible_valid() {
    assert!(Centerline::new(vec![point(0.0, 0.0), point(1.0, 1.0)], 10.0).is_ok());
    let bad = [
        (vec![point(0.0, 0.0)], "at least 2"),
        (vec![point(0.0, 0.0), point(0.0, 1.0)], "does not increase"),
        (vec![point(0.0, 0.0), CenterlinePoint { tangent: DVec3::ONE, ..point(1.0, 1.0) }], "unit"),
        (vec![point(0.0, 0.0), CenterlinePoint { radius_mm: f64::NAN, ..point(1.0, 1.0) }], "non-finite"),
        (vec![point(0.0, 0.0), point(12.0, 12.0)], "segment 0 does not match"),
    ];
    for (points, why) in bad {
        let e = Centerline::new(points, 10.0).unwrap_err();
        assert!(e.to_string().contains(why), "{e}");
    }
    assert!(Centerline::new(vec![point(0.0, 0.0), point(1.0, 1.0)], 0.0).is_err());
}

#[test]
fn truth_comparison_measures_offsets_lengths_and_radii() {
    // Points 1 mm off a 20 mm straight truth, radius 10 % high; the first and last 5 mm excluded.
    let points: Vec<CenterlinePoint> = (0..=20)
        .map(|n| CenterlinePoint {
            position_mm: DVec3::new(f64::from(n), 1.0, 0.0),
            tangent: DVec3::X,
            arc_mm: f64::from(n),
            radius_mm: 2.2,
            segment: n as u32 / 10,
        })
        .collect();
    let c = Centerline::new(points, 10.0).unwrap();
    let truth = [DVec3::ZERO, DVec3::new(10.0, 0.0, 0.0), DVec3::new(20.0, 0.0, 0.0)];
    let e = error_vs_truth(&c, &truth, &[2.0; 3], 5.0, &[12.0..=14.0]).unwrap();
    assert_eq!(e.points, 11);
    assert!((e.mean_mm - 1.0).abs() < 1e-12 && (e.max_mm - 1.0).abs() < 1e-12);
    assert!((e.length_ratio - 1.0).abs() < 1e-12);
    assert_eq!(e.radius_points, 8);
    assert!((e.radius_rel_err_mean - 0.1).abs() < 1e-9);
    assert!(matches!(
        error_vs_truth(&c, &truth[..1], &[2.0], 0.0, &[]),
        Err(CenterlineError::InvalidTruth(_))
    ));
    assert!(error_vs_truth(&c, &truth, &[2.0, 0.0, 2.0], 0.0, &[]).is_err());
}

#[test]
fn exports_write_csv_and_slicer_markups_atomically() {
    let (a, b) = (DVec3::new(6.0, 6.0, 5.0), DVec3::new(6.0, 6.0, 40.0));
    let lumen = mask([13, 13, 46], DVec3::ONE, |p| to_segment(p, a, b) < 3.5);
    let c = extract_centerline(&distance_field(&lumen).unwrap(), &CenterlineParams::default()).unwrap();

    let mut csv = Vec::new();
    write_csv(&c, &mut csv).unwrap();
    let csv = String::from_utf8(csv).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(CSV_HEADER));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), c.len());
    assert!(rows.iter().all(|r| r.len() == 9));
    assert!((rows[c.len() - 1][6] - c.length_mm()).abs() < 1e-3);

    let mut json = Vec::new();
    write_markups(&c, &mut json).unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&json).unwrap();
    assert_eq!(doc["@schema"], MARKUPS_SCHEMA);
    let curve = &doc["markups"][0];
    assert_eq!((curve["type"].as_str(), curve["coordinateSystem"].as_str()), (Some("Curve"), Some("LPS")));
    assert_eq!(curve["coordinateUnits"], "mm");
    let cps = curve["controlPoints"].as_array().unwrap();
    // One every 5 mm plus both ends.
    let expected = (c.length_mm() / 5.0).floor() as usize + 1 + usize::from(c.length_mm() % 5.0 > 0.5);
    assert!((cps.len() as i64 - expected as i64).abs() <= 1, "{} vs {expected}", cps.len());
    let last = cps[cps.len() - 1]["position"].as_array().unwrap();
    let last: Vec<f64> = last.iter().map(|x| x.as_f64().unwrap()).collect();
    assert!(DVec3::from_slice(&last).distance(c.caecum_mm()) < 1e-9);

    let dir = std::env::temp_dir().join(format!("flyover-centerline-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    save_csv(&c, &dir.join("centerline.csv")).unwrap();
    save_markups(&c, &dir.join("centerline.mrk.json")).unwrap();
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["centerline.csv", "centerline.mrk.json"]);
    assert_eq!(std::fs::read_to_string(dir.join("centerline.csv")).unwrap(), csv);
    let e = save_csv(&c, &dir.join("missing").join("x.csv")).unwrap_err();
    assert!(matches!(e, CenterlineError::Io { .. }) && e.to_string().contains("x.csv"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn summaries_are_key_value_lines() {
    let (a, b) = (DVec3::new(6.0, 6.0, 5.0), DVec3::new(6.0, 6.0, 40.0));
    let lumen = mask([13, 13, 46], DVec3::ONE, |p| to_segment(p, a, b) < 3.5);
    let field = distance_field(&lumen).unwrap();
    let c = extract_centerline(&field, &CenterlineParams::default()).unwrap();
    for text in [summary(&c), distance_summary(&field)] {
        assert!(text.lines().all(|l| l.split_once(" = ").is_some()), "{text}");
    }
    let s = summary(&c);
    assert!(s.contains(&format!("points = {}\n", c.len())), "{s}");
    assert!(s.contains(&format!("segments = {}\n", c.segment_count())), "{s}");
    assert!(distance_summary(&field).contains(&format!("lumen_voxels = {}\n", field.lumen_voxels())));
}

#[test]
fn the_march_grid_takes_whole_voxels_up_to_the_march_spacing() {
    // The same tube on 0.74 mm voxels (two fit in 1.5 mm) and on 0.99 mm voxels (one does), and with
    // the blocks turned off.
    let tube = |p: DVec3| to_segment(p, DVec3::new(6.0, 6.0, 4.0), DVec3::new(6.0, 6.0, 26.0)) < 3.0;
    let params = CenterlineParams::default();
    for (spacing, factor) in [(0.74, 2), (0.99, 1)] {
        let n = (30.0 / spacing) as usize;
        let field = distance_field(&mask([n, n, n], DVec3::splat(spacing), tube)).unwrap();
        let [i, j, k] = field.dims();
        let expected = [i.div_ceil(factor), j.div_ceil(factor), k.div_ceil(factor)];
        assert_eq!(march_grid_dims(&field, &params), expected, "spacing {spacing}");
        let voxels = CenterlineParams { march_spacing_mm: 0.0, ..params };
        assert_eq!(march_grid_dims(&field, &voxels), [i, j, k], "spacing {spacing}, no blocks");
    }
}
