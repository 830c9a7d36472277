//! What the pipeline's scan-based tests share: small synthetic HU scans (air in soft tissue) built from
//! tubes around polylines, small render and coverage settings, and a guarded run on a written file.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

use flyover_pipeline::{
    CoverageStageParams, Input, PipelineError, RenderStageParams, Run, StageParams, run_stages,
};
use flyover_volume::{Geometry, Volume, write_nifti, write_nrrd};
use glam::DVec3;

/// A run that takes longer than this is taken for a hang.
const TIME_LIMIT: Duration = Duration::from_secs(60);
const AIR: i16 = -1000;
const TISSUE: i16 = 40;
/// Every case's scan: 48³ voxels of 1 mm.
pub(crate) const SIDE: usize = 48;

/// A scan that is air where `air(p)` holds at the voxel centre `p` (mm from the first voxel).
pub(crate) fn scan(air: impl Fn(DVec3) -> bool) -> Volume<i16> {
    let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
    Volume::from_fn([SIDE; 3], geometry, |[i, j, k]| {
        if air(DVec3::new(i as f64, j as f64, k as f64)) { AIR } else { TISSUE }
    })
    .unwrap()
}

/// Distance from `p` to the segment `a`–`b`.
fn to_segment(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
    (p - (a + (b - a) * t)).length()
}

/// A tube of `radius` mm around the polyline `points`.
pub(crate) fn tube(points: &[DVec3], radius: f64) -> impl Fn(DVec3) -> bool + '_ {
    move |p| points.windows(2).any(|w| to_segment(p, w[0], w[1]) <= radius)
}

/// Small, fast render and coverage settings: every stage runs, on few pixels.
pub(crate) fn params() -> StageParams {
    let render = RenderStageParams {
        frame_side: 24,
        still_frames: 2,
        animation_frames: 2,
        animation_side: 16,
        ..RenderStageParams::default()
    };
    let coverage =
        CoverageStageParams { view_side: 24, agreement_stride: 25, ..CoverageStageParams::default() };
    StageParams { render: Some(render), coverage: Some(coverage), ..StageParams::default() }
}

/// Writes `vol` (NRRD, or NIfTI when `nifti`) to a fresh file and runs the pipeline on it in a thread,
/// failing the test if it panics or takes longer than [`TIME_LIMIT`].
// The pipeline's own error, passed on as `run_stages` returns it.
#[allow(clippy::result_large_err)]
pub(crate) fn run_case(
    case: &str,
    vol: Volume<i16>,
    nifti: bool,
    params: StageParams,
) -> Result<Run, PipelineError> {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("degenerate");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(if nifti { format!("{case}.nii.gz") } else { format!("{case}.nrrd") });
    if nifti {
        write_nifti(&vol, &path).unwrap()
    } else {
        write_nrrd(&vol, &path).unwrap()
    }
    let (send, receive) = mpsc::channel();
    let worker = std::thread::spawn(move || {
        // The receiver only hangs up after a timeout, which fails the test anyway.
        let _ = send.send(run_stages(&Input::File(path), &params));
    });
    match receive.recv_timeout(TIME_LIMIT) {
        Ok(result) => {
            worker.join().unwrap();
            result
        }
        Err(mpsc::RecvTimeoutError::Timeout) => panic!("{case}: no result within {TIME_LIMIT:?}"),
        // The sender was dropped without sending: the run panicked.
        Err(mpsc::RecvTimeoutError::Disconnected) => match worker.join() {
            Err(panic) => std::panic::resume_unwind(panic),
            Ok(()) => unreachable!("the worker sends before it ends"),
        },
    }
}
