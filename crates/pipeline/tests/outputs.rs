//! End-to-end: the small phantom through every stage, outputs written, read back and checked.
#![allow(clippy::unwrap_used)]

use flyover_phantom::{PhantomParams, Preset};
use flyover_pipeline::{FramedNavigations, Input, RenderStageParams, StageParams, run, run_stages};

#[test]
fn small_phantom_outputs_read_back_aligned() {
    let dir = std::env::temp_dir().join(format!("flyover-pipeline-test-{}", std::process::id()));
    let input = Input::Phantom(PhantomParams::preset(Preset::Small));
    let result = run(&input, &StageParams::default(), &dir).unwrap();

    let mask = flyover_volume::read_nifti::<u8>(&dir.join("mask.nii.gz")).unwrap();
    assert_eq!(&mask, result.lumen.mask(), "the mask file holds the same voxels on the same grid");
    let scan = flyover_volume::read_nifti::<i16>(&dir.join("volume.nii.gz")).unwrap();
    assert_eq!(scan.geometry(), result.source.scan().geometry());

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let seg = &report["stages"]["segment"];
    assert_eq!(seg["voxels"].as_u64(), Some(result.lumen.stats().voxels));
    assert!(seg["volume_ml"].as_f64().unwrap() > 0.0);
    assert!(seg["components"].as_array().unwrap().len() >= 2, "lumen and the air around the body");
    assert_eq!(report["input"]["kind"], "phantom");
    assert_eq!(report["input"]["preset"], "small");

    let line = &report["stages"]["centerline"];
    assert_eq!(line["points"].as_u64(), Some(result.centerline.len() as u64));
    assert!(line["error_vs_truth_mm"]["mean"].as_f64().unwrap() < 1.0, "{line}");
    let mesh = &report["stages"]["mesh"];
    assert_eq!(mesh["boundary_edges"].as_u64(), Some(0), "the phantom's lumen surface is closed");
    assert_eq!(mesh["triangles"].as_u64(), Some(result.mesh.triangle_count() as u64));

    let csv = std::fs::read_to_string(dir.join("centerline.csv")).unwrap();
    assert_eq!(csv.lines().count(), result.centerline.len() + 1, "a header and one row per point");
    let markups: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("centerline.mrk.json")).unwrap()).unwrap();
    assert_eq!(markups["markups"][0]["coordinateSystem"], "LPS");
    for name in ["colon.glb", "colon.obj", "colon.stl"] {
        assert!(std::fs::metadata(dir.join(name)).unwrap().len() > 1000, "{name} holds a mesh");
    }

    // Coverage: exactly the keys (and `cached`, as every stage has), the paper's Table 1 shape,
    // and the files that show it.
    let coverage = &report["stages"]["coverage"];
    let mut keys: Vec<&str> = coverage.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort_unstable();
    let expected = [
        "cached",
        "flyover",
        "flyover_union_0_90",
        "flythrough",
        "methods_agree_pp",
        "polyps",
        "seconds",
        "unseen_patches",
    ];
    assert_eq!(keys, expected);
    for navigation in ["flyover", "flythrough"] {
        for direction in ["antegrade", "retrograde", "both"] {
            let percent = coverage[navigation][direction].as_f64().unwrap();
            assert!((0.0..=100.0).contains(&percent), "{navigation} {direction}: {percent}");
        }
    }
    let ft = &coverage["flythrough"];
    assert!(ft["both"].as_f64() > ft["antegrade"].as_f64(), "two ways see more than one: {ft}");
    assert!(coverage["flyover"]["both"].as_f64() > ft["antegrade"].as_f64(), "{coverage}");
    assert!(coverage["methods_agree_pp"].as_f64().unwrap() < 0.5, "{coverage}");
    let polyps = coverage["polyps"].as_array().unwrap();
    assert_eq!(polyps.len(), result.source.phantom().unwrap().truth.polyps.len());
    for name in ["coverage.glb", "coverage_flythrough.glb", "flyover.gif"] {
        assert!(std::fs::metadata(dir.join(name)).unwrap().len() > 1000, "{name} was written");
    }
    let along = std::fs::read_to_string(dir.join("coverage_along.csv")).unwrap();
    assert!(along.lines().any(|l| l.starts_with("flythrough_both,")), "{}", &along[..200]);
    let stills = std::fs::read_dir(dir.join("frames")).unwrap().count();
    assert_eq!(stills as u64, report["stages"]["render"]["stills"].as_u64().unwrap());
    let first = image::open(dir.join("frames/flyover_00000.png")).unwrap();
    let side = flyover_pipeline::RenderStageParams::default().frame_side;
    assert_eq!((first.width(), first.height()), (2 * side, side), "the two halves side by side");

    let truth = std::fs::read_to_string(dir.join("truth.json")).unwrap();
    let truth = flyover_phantom::GroundTruth::from_json_str(&truth).unwrap();
    assert_eq!(&truth, &result.source.phantom().unwrap().truth);
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "no temporary file is left behind: {leftovers:?}");

    // The written scan, read back as a user's NIfTI input, gives the same lumen and surface.
    let input = Input::File(dir.join("volume.nii.gz"));
    let again = flyover_pipeline::run_stages(&input, &StageParams::geometry_only()).unwrap();
    assert!(again.coverage.is_none() && again.report.stages.coverage.is_none());
    assert_eq!(again.lumen.mask(), result.lumen.mask());
    assert_eq!(again.mesh, result.mesh);
    assert_eq!(again.report.input.kind, "nifti");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn missing_scan_is_named_in_the_error() {
    let input = Input::File("no/such/scan.nii.gz".into());
    let err = flyover_pipeline::run_stages(&input, &StageParams::geometry_only()).err().unwrap();
    assert!(err.to_string().contains("no/such/scan.nii.gz"), "{err}");
}

#[test]
fn only_the_chosen_navigations_get_frames() {
    let input = Input::Phantom(PhantomParams::preset(Preset::Small));
    let frames_of = |navigations| {
        let render = RenderStageParams {
            frame_side: 16,
            still_frames: 2,
            animation_frames: 2,
            animation_side: 16,
            navigations,
            ..RenderStageParams::default()
        };
        let params = StageParams { render: Some(render), coverage: None, ..StageParams::default() };
        let rendered = run_stages(&input, &params).unwrap().rendered.unwrap();
        let names: Vec<&str> = rendered.stills.iter().map(|s| s.navigation).collect();
        (names, rendered.animation.len())
    };
    let none =
        FramedNavigations { flyover: false, flythrough_antegrade: false, flythrough_retrograde: false };
    assert_eq!(frames_of(FramedNavigations { flyover: true, ..none }), (vec!["flyover"; 2], 2));
    let backwards = FramedNavigations { flythrough_retrograde: true, ..none };
    assert_eq!(frames_of(backwards), (vec!["flythrough_retrograde"; 2], 0), "no fly-over, no animation");
    let (all, animation) = frames_of(FramedNavigations::default());
    assert_eq!((all.len(), animation), (6, 2));
}
