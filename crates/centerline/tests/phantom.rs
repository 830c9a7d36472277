//! Accuracy against the phantom's ground truth: the small preset in the suite, the clinical one on demand
//! (`cargo test --release -p flyover-centerline --test phantom -- --ignored --nocapture`).
#![allow(clippy::unwrap_used)]

use flyover_centerline::{
    CenterlineParams, TruthComparison, distance_field, error_vs_truth, extract_centerline,
};
use flyover_phantom::{PhantomParams, Preset, generate};
use flyover_volume::{SegmentParams, segment};
use glam::DVec3;

/// Ends excluded from the comparison, mm of true arc: the automatic endpoints sit at the end caps'
/// centres, within about a voxel of the true ends, and the smoothing is one-sided there.
const EXCLUDE_END_MM: f64 = 20.0;

/// How far around a fold (its mid-plane) and a polyp the radius is not compared, mm beyond their own size:
/// the inscribed ball shrinks there, while the truth gives the tube's radius.
const FOLD_MARGIN_MM: f64 = 10.0;

fn compare(preset: Preset) -> TruthComparison {
    let phantom = generate(&PhantomParams::preset(preset)).unwrap();
    let lumen = segment(&phantom.scan, &SegmentParams::default()).unwrap();
    let field = distance_field(&lumen).unwrap();
    let centerline = extract_centerline(&field, &CenterlineParams::default()).unwrap();
    let truth = &phantom.truth;
    let points: Vec<DVec3> = truth.centerline.iter().map(|p| p.position_mm).collect();
    let radius: Vec<f64> = truth.centerline.iter().map(|p| p.radius_mm).collect();
    // The rectum is the true centerline's first point.
    assert!(centerline.rectum_mm().distance(points[0]) < 5.0, "rectum end at {:?}", centerline.rectum_mm());
    assert!(centerline.caecum_mm().distance(points[points.len() - 1]) < 5.0);
    let exclusions = truth.arcs_near_features(FOLD_MARGIN_MM);
    let e = error_vs_truth(&centerline, &points, &radius, EXCLUDE_END_MM, &exclusions).unwrap();
    eprintln!("{preset:?}: {} points, {:.1} mm; {e:?}", centerline.len(), centerline.length_mm());
    e
}

fn assert_targets(e: &TruthComparison) {
    assert!(e.mean_mm <= 1.0, "mean distance to the true centerline {:.3} mm", e.mean_mm);
    assert!(e.max_mm <= 4.0, "max distance to the true centerline {:.3} mm", e.max_mm);
    assert!((e.length_ratio - 1.0).abs() <= 0.02, "length ratio {:.4}", e.length_ratio);
    assert!(e.radius_rel_err_mean <= 0.15, "mean relative radius error {:.3}", e.radius_rel_err_mean);
    assert!(e.radius_points > e.points / 4, "too few points away from folds: {e:?}");
}

#[test]
fn small_phantom_meets_the_accuracy_targets() {
    assert_targets(&compare(Preset::Small));
}

#[test]
#[ignore = "clinical preset: seconds in release, minutes in debug"]
fn clinical_phantom_meets_the_accuracy_targets() {
    assert_targets(&compare(Preset::Clinical));
}
