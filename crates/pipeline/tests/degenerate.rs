//! Degenerate geometry through the whole pipeline: small synthetic scans (air -1000 HU in tissue at
//! 40 HU) written with our own NRRD and NIfTI writers and run by `run_stages`. Each case must end in a
//! typed error or a run whose report and artifacts hold only finite numbers — never a panic and never a
//! hang (each runs in a thread under a time limit). `docs/degenerate.md` tabulates what each case gives.
#![allow(clippy::unwrap_used)]

mod support;

use flyover_pipeline::{CoverageStageParams, PipelineError, Run};
use flyover_volume::{Seed, Volume};
use glam::DVec3;
use serde_json::Value;
use support::{SIDE, params, run_case, scan, tube};

/// A straight tube along x from `from` to `to` mm, centred in y and z.
fn straight(from: f64, to: f64, radius: f64) -> Volume<i16> {
    let c = (SIDE / 2) as f64;
    let points = [DVec3::new(from, c, c), DVec3::new(to, c, c)];
    scan(tube(&points, radius))
}

/// Every number in the report is finite (serde_json writes NaN and infinities as `null`) and every
/// `null` is an optional section that this run left out, not a lost number.
fn assert_report_finite(case: &str, run: &Run) {
    fn walk(case: &str, at: &str, v: &Value) {
        match v {
            Value::Null => {
                // The optional sections and figures a file input without ground truth leaves empty.
                let optional = ["truth", "error", "phantom", "path"];
                assert!(
                    optional.iter().any(|o| at.ends_with(o)),
                    "{case}: null at {at} (a NaN or infinity?)"
                );
            }
            Value::Number(n) => assert!(n.as_f64().is_some_and(f64::is_finite), "{case}: {at} = {n}"),
            Value::Object(map) => map.iter().for_each(|(k, v)| walk(case, &format!("{at}.{k}"), v)),
            Value::Array(items) => {
                items.iter().enumerate().for_each(|(i, v)| walk(case, &format!("{at}[{i}]"), v))
            }
            Value::Bool(_) | Value::String(_) => {}
        }
    }
    walk(case, "report", &serde_json::to_value(&run.report).unwrap());
}

/// The artifacts hold only finite positions and directions, and coverage lies in [0, 100].
fn assert_artifacts_finite(case: &str, run: &Run) {
    let finite3 = |p: &[f32; 3]| p.iter().all(|c| c.is_finite());
    assert!(run.mesh.positions().iter().all(finite3), "{case}: mesh positions");
    assert!(run.mesh.normals().iter().all(finite3), "{case}: mesh normals");
    for half in run.halves.halves() {
        assert!(half.mesh().positions().iter().all(finite3), "{case}: half positions");
    }
    for p in run.centerline.points() {
        let finite = p.position_mm.is_finite() && p.tangent.is_finite() && p.arc_mm.is_finite();
        assert!(finite && p.radius_mm.is_finite(), "{case}: centerline point {p:?}");
    }
    for path in [&run.fly_over, &run.fly_through[0], &run.fly_through[1]] {
        for frame in path.frames() {
            let c = &frame.camera;
            assert!(c.position().is_finite() && c.look().is_finite() && c.up().is_finite(), "{case}: {c:?}");
        }
    }
    if let Some(coverage) = &run.report.stages.coverage {
        let json = serde_json::to_value(coverage).unwrap();
        for (navigation, key) in [("flyover", "both"), ("flythrough", "antegrade"), ("flythrough", "both")] {
            let percent = json[navigation][key].as_f64().unwrap();
            assert!((0.0..=100.0).contains(&percent), "{case}: {navigation}.{key} = {percent}");
        }
    }
}

/// A run that succeeded must be finite everywhere; either way the outcome is printed (for
/// `docs/degenerate.md`, with `--nocapture`).
fn assert_finite_run(case: &str, result: &Result<Run, PipelineError>) {
    match result {
        Ok(run) => {
            assert_report_finite(case, run);
            assert_artifacts_finite(case, run);
            let coverage = run.report.stages.coverage.as_ref().map(|c| serde_json::to_value(c).unwrap());
            eprintln!(
                "{case}: ok: centerline {:.1} mm, {} triangles, halves {:?}, frames {}/{}/{}, fly-over coverage {:?}",
                run.centerline.length_mm(),
                run.mesh.triangle_count(),
                run.halves.halves().each_ref().map(|h| h.mesh().triangle_count()),
                run.fly_over.frames().len(),
                run.fly_through[0].frames().len(),
                run.fly_through[1].frames().len(),
                coverage.map(|c| c["flyover"]["both"].clone()),
            );
        }
        Err(err) => eprintln!("{case}: error: {err}"),
    }
}

#[test]
fn empty_mask_no_air_is_a_segment_error() {
    let result = run_case("empty", scan(|_| false), false, params());
    assert!(matches!(result, Err(PipelineError::Segment(_))), "{:?}", result.err());
}

#[test]
fn one_voxel_of_air() {
    let c = (SIDE / 2) as f64;
    let result = run_case("one-voxel", scan(|p| p == DVec3::splat(c)), true, params());
    assert!(matches!(result, Err(PipelineError::Centerline(_))), "{:?}", result.err());
}

#[test]
fn lumen_touching_the_border() {
    // Open at both ends: the air runs out of the scan on either side.
    let vol = straight(0.0, (SIDE - 1) as f64, 6.0);
    let result = run_case("border", vol.clone(), false, params());
    // Air that reaches the sides looks like the air around a body: automatic seeding refuses it.
    assert!(matches!(result, Err(PipelineError::Segment(_))), "{:?}", result.err());
    // Seeded inside it, the open tube runs through: its surface is open at both ends of the scan.
    let mut seeded = params();
    seeded.segment.seed = Seed::Voxel([SIDE / 2; 3]);
    let result = run_case("border-seeded", vol, false, seeded);
    assert_finite_run("border-seeded", &result);
}

#[test]
fn straight_tube_runs_through() {
    let result = run_case("straight", straight(8.0, 40.0, 6.0), true, params());
    assert_finite_run("straight", &result);
    let run = result.unwrap();
    assert!((run.centerline.length_mm() - 32.0).abs() < 12.0, "{}", run.centerline.length_mm());
}

#[test]
fn very_short_colon() {
    let result = run_case("short", straight(22.0, 26.0, 4.0), false, params());
    assert_finite_run("short", &result);
}

/// Fly-over coverage of a run, percent.
fn fly_over_percent(run: &Run) -> f64 {
    let coverage = serde_json::to_value(run.report.stages.coverage.as_ref().unwrap()).unwrap();
    coverage["flyover"]["both"].as_f64().unwrap()
}

/// The deepest a point can lie along a view's axis and still count as seen, mm: one pixel of a square
/// view of `side` pixels at `fov_deg` must cover at most `max_footprint_mm2` there, and a pixel's
/// footprint grows with the depth squared, least fast for a surface facing the camera at the image's
/// corners (`Camera::max_depth` in `crates/coverage/src/camera.rs`).
fn deepest_resolved_mm(side: u32, fov_deg: f64, max_footprint_mm2: f64) -> f64 {
    let tan_half = (fov_deg.to_radians() / 2.0).tan();
    let pixel = 2.0 * tan_half / f64::from(side);
    let corner = tan_half * 2f64.sqrt();
    let cos_corner = 1.0 / (1.0 + corner * corner).sqrt();
    (max_footprint_mm2 / cos_corner).sqrt() / pixel
}

#[test]
fn self_touching_loop() {
    // Most of a circle whose two ends meet: the lumen closes on itself into a ring.
    let c = DVec3::splat((SIDE / 2) as f64);
    let points: Vec<DVec3> = (0..=40)
        .map(|s| {
            let a = std::f64::consts::TAU * s as f64 / 40.0 * 0.97;
            c + DVec3::new(a.cos(), a.sin(), 0.0) * 14.0
        })
        .collect();
    let result = run_case("loop", scan(tube(&points, 4.5)), true, params());
    assert_finite_run("loop", &result);
    let run = result.unwrap();

    // A centerline is a shortest path between two points of the lumen, and no shortest path on a ring
    // is longer than half of it (π · 14 mm ≈ 44 mm): the other half is beyond both ends.
    let length = run.centerline.length_mm();
    assert!(length < std::f64::consts::PI * 14.0 + 2.0, "{length} mm");
    let ends = [0, run.centerline.len() - 1];
    let at_ends = run.rings.points().iter().filter(|&&p| ends.contains(&(p as usize))).count();
    assert!(
        at_ends * 5 > run.mesh.triangle_count() * 2,
        "the end points own the far half: {at_ends} of {} triangles",
        run.mesh.triangle_count()
    );
    // So `Elevation::SpanHalf` lifts the end cameras until their views span the far half, and holds
    // that over three smoothing deviations (30 mm), which is the whole path.
    let raw = run.fly_over.raw_elevation_mm();
    let middle = raw[raw.len() / 2];
    assert!(raw[0] > 3.0 * middle && raw[raw.len() - 1] > 3.0 * middle, "raw elevations {raw:?}");
    let lowest = run.fly_over.elevation_mm().iter().copied().fold(f64::INFINITY, f64::min);

    // Every cut plane is the ring's own plane, so every point of a half lies at least the elevation
    // deep in its cameras' views: past what the test's 24-pixel views resolve, hence 0 % exactly.
    let coverage = params().coverage.unwrap();
    let fov = run.fly_over.frames()[0].camera.fov_deg();
    let deepest = deepest_resolved_mm(coverage.view_side, fov, coverage.coverage.max_footprint_mm2);
    assert!(lowest > deepest, "cameras at {lowest} mm, {deepest} mm resolved");
    assert_eq!(fly_over_percent(&run), 0.0);

    // The default views (128 pixels) resolve that deep: the same cameras cover almost all of the ring.
    let mut sharp = params();
    sharp.coverage =
        Some(CoverageStageParams { view_side: CoverageStageParams::default().view_side, ..coverage });
    let run = run_case("loop-128", scan(tube(&points, 4.5)), true, sharp).unwrap();
    assert!(fly_over_percent(&run) > 90.0, "{}", fly_over_percent(&run));
}

#[test]
fn lumen_split_in_two_takes_the_larger() {
    let c = (SIDE / 2) as f64;
    let long = [DVec3::new(6.0, c - 8.0, c), DVec3::new(42.0, c - 8.0, c)];
    let short = [DVec3::new(10.0, c + 10.0, c), DVec3::new(24.0, c + 10.0, c)];
    let result = run_case("split", scan(|p| tube(&long, 4.0)(p) || tube(&short, 4.0)(p)), false, params());
    assert_finite_run("split", &result);
    let run = result.unwrap();
    let segment = &run.report.stages.segment;
    assert!(segment.components.len() >= 2, "both pieces are reported: {:?}", segment.components);
    let chosen = &segment.components[segment.chosen];
    assert!(segment.components.iter().all(|c| c.volume_ml <= chosen.volume_ml));
}

#[test]
fn field_of_view_of_1_and_179_degrees() {
    for fov_deg in [1.0, 179.0] {
        let mut p = params();
        p.fly_over.fov_deg = fov_deg;
        p.fly_through.fov_deg = fov_deg;
        let case = format!("fov-{fov_deg}");
        let result = run_case(&case, straight(8.0, 40.0, 6.0), true, p);
        assert_finite_run(&case, &result);
    }
}

#[test]
fn frame_step_larger_than_the_colon() {
    let mut p = params();
    p.fly_over.step = 10_000;
    p.fly_through.step = 10_000;
    let result = run_case("step", straight(8.0, 40.0, 6.0), false, p);
    assert_finite_run("step", &result);
}
