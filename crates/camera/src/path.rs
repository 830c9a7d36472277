//! The `CameraPath` artifact, its parameters and errors, and the two navigations: [`fly_over`] (Eqs. 6–9)
//! and [`fly_through`].

use flyover_centerline::Centerline;
use flyover_split::Halves;
use glam::DVec3;
use serde::Serialize;

use crate::camera::check_fov;
use crate::{Camera, Direction, Frame, View};

/// Parameters of [`fly_over`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlyOverParams {
    /// Vertical field of view θ, degrees, in (0°, 180°).
    pub fov_deg: f64,
    /// A camera pair every this many centerline points (1: every point).
    pub step: usize,
    /// Standard deviation of the Gaussian (in arc length) that smooths `D(p)` before it sets the
    /// elevation, mm (0: no smoothing). Keeps the camera from bobbing over every haustral fold.
    pub smoothing_mm: f64,
}

impl Default for FlyOverParams {
    fn default() -> Self {
        Self { fov_deg: 90.0, step: 1, smoothing_mm: 10.0 }
    }
}

/// Parameters of [`fly_through`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlyThroughParams {
    /// Vertical field of view, degrees, in (0°, 180°).
    pub fov_deg: f64,
    /// A camera every this many centerline points (1: every point).
    pub step: usize,
    /// Antegrade (rectum → caecum) or retrograde.
    pub direction: Direction,
}

impl Default for FlyThroughParams {
    fn default() -> Self {
        Self { fov_deg: 90.0, step: 1, direction: Direction::Antegrade }
    }
}

/// Why a camera or a camera path could not be made or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    /// A parameter is out of its range.
    #[error("camera parameter `{name}` = {value} is invalid: {reason}")]
    BadParameter {
        /// The parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A camera's directions are not usable.
    #[error(
        "camera at {position:?} mm: look {look:?} must be finite and non-zero, and up {up:?} finite and \
         not parallel to it"
    )]
    BadCamera {
        /// The position given.
        position: [f64; 3],
        /// The look direction given.
        look: [f64; 3],
        /// The up direction given.
        up: [f64; 3],
    },
    /// The halves were split along another centerline.
    #[error("the halves carry {normals} centerline normals, the centerline has {points} points")]
    CenterlineMismatch {
        /// Normals of the halves.
        normals: usize,
        /// Points of the centerline.
        points: usize,
    },
    /// Writing the JSON export failed.
    #[error("cannot write cameras to {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// The navigation a path belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Navigation {
    /// Fly-over: a camera pair per step, one above each half.
    FlyOver,
    /// Fly-through along the centerline.
    FlyThrough(Direction),
}

/// A sequence of camera frames along the colon. Only built by [`fly_over`] and [`fly_through`].
#[derive(Clone, Debug, PartialEq)]
pub struct CameraPath {
    navigation: Navigation,
    frames: Vec<Frame>,
    step: usize,
    /// Distance from each frame's camera to its centerline point, mm.
    elevation_mm: Vec<f64>,
    /// Fly-over only: the elevation of each step from the unsmoothed `D`, mm.
    raw_elevation_mm: Vec<f64>,
}

impl CameraPath {
    /// The navigation.
    pub fn navigation(&self) -> Navigation {
        self.navigation
    }

    /// The frames in order of travel (fly-over: half 1 then half 2 at each step).
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// Centerline points between successive camera positions.
    pub fn step(&self) -> usize {
        self.step
    }

    /// Distance from each frame's camera to its centerline point (`h`), mm: 0 for a fly-through.
    pub fn elevation_mm(&self) -> &[f64] {
        &self.elevation_mm
    }

    /// Fly-over: the elevation each step would have had from the unsmoothed `D(p)`, mm (empty for a
    /// fly-through).
    pub fn raw_elevation_mm(&self) -> &[f64] {
        &self.raw_elevation_mm
    }
}

fn check_step(step: usize) -> Result<(), CameraError> {
    if step >= 1 {
        Ok(())
    } else {
        Err(CameraError::BadParameter { name: "step", value: step as f64, reason: "must be at least 1" })
    }
}

fn check_normals(centerline: &Centerline, halves: &Halves) -> Result<(), CameraError> {
    let (normals, points) = (halves.normals().len(), centerline.len());
    if normals == points { Ok(()) } else { Err(CameraError::CenterlineMismatch { normals, points }) }
}

/// Fly-over cameras (the paper's Eqs. 6–9): at every `step`-th centerline point `p`, with tangent `t` and
/// the split's normal `n`, one camera per half.
///
/// Half 1 gets `look₁ = t × n` and half 2 `look₂ = −look₁`, both with `up = t` (the image's vertical runs
/// along the colon) and field of view θ. The camera sits at `p − h · look`, `h = D(p) / tan(θ/2)` with `D`
/// smoothed along the path: on the side of the removed half, looking through the centerline at the kept
/// half's inner wall, far enough for the view at the centerline to span the whole lumen width `2 D`.
/// (Half 1 lies on the side of `t × n`, see `flyover_split`, so each camera faces its own half.)
pub fn fly_over(
    centerline: &Centerline,
    halves: &Halves,
    params: &FlyOverParams,
) -> Result<CameraPath, CameraError> {
    check_fov(params.fov_deg)?;
    check_step(params.step)?;
    if !(params.smoothing_mm.is_finite() && params.smoothing_mm >= 0.0) {
        let value = params.smoothing_mm;
        return Err(CameraError::BadParameter {
            name: "smoothing_mm",
            value,
            reason: "must be finite and ≥ 0",
        });
    }
    check_normals(centerline, halves)?;
    let points = centerline.points();
    let smoothed = smoothed_radius(centerline, params.smoothing_mm);
    let per_radius = 1.0 / (params.fov_deg.to_radians() / 2.0).tan();
    let mut frames = Vec::with_capacity(2 * points.len().div_ceil(params.step));
    let mut elevation_mm = Vec::with_capacity(frames.capacity());
    let mut raw_elevation_mm = Vec::with_capacity(points.len().div_ceil(params.step));
    for i in (0..points.len()).step_by(params.step) {
        let (p, t, n) = (points[i].position_mm, points[i].tangent, halves.normals()[i]);
        let look = t.cross(n);
        let h = smoothed[i] * per_radius;
        raw_elevation_mm.push(points[i].radius_mm * per_radius);
        for (half, look) in [(1, look), (2, -look)] {
            let camera = Camera::new(p - h * look, look, t, params.fov_deg)?;
            frames.push(Frame { camera, view: View::FlyOver { half }, centerline_index: i });
            elevation_mm.push(h);
        }
    }
    Ok(CameraPath {
        navigation: Navigation::FlyOver,
        frames,
        step: params.step,
        elevation_mm,
        raw_elevation_mm,
    })
}

/// Fly-through cameras: on the centerline at every `step`-th point, looking along `+t` (antegrade, rectum
/// first) or `−t` (retrograde, caecum first), with the split's normal `n` as up.
pub fn fly_through(
    centerline: &Centerline,
    halves: &Halves,
    params: &FlyThroughParams,
) -> Result<CameraPath, CameraError> {
    check_fov(params.fov_deg)?;
    check_step(params.step)?;
    check_normals(centerline, halves)?;
    let points = centerline.points();
    let mut indices: Vec<usize> = (0..points.len()).step_by(params.step).collect();
    let sign = match params.direction {
        Direction::Antegrade => 1.0,
        Direction::Retrograde => {
            indices.reverse();
            -1.0
        }
    };
    let frames = indices
        .into_iter()
        .map(|i| {
            let p = &points[i];
            let camera = Camera::new(p.position_mm, sign * p.tangent, halves.normals()[i], params.fov_deg)?;
            Ok(Frame { camera, view: View::FlyThrough { direction: params.direction }, centerline_index: i })
        })
        .collect::<Result<Vec<_>, CameraError>>()?;
    Ok(CameraPath {
        navigation: Navigation::FlyThrough(params.direction),
        elevation_mm: vec![0.0; frames.len()],
        frames,
        step: params.step,
        raw_elevation_mm: Vec::new(),
    })
}

/// `D(p)` (the centerline's radii) smoothed by a Gaussian of standard deviation `sigma_mm` in arc length,
/// truncated at three deviations and renormalised where it runs off either end.
fn smoothed_radius(centerline: &Centerline, sigma_mm: f64) -> Vec<f64> {
    let points = centerline.points();
    if sigma_mm == 0.0 {
        return points.iter().map(|p| p.radius_mm).collect();
    }
    let reach = 3.0 * sigma_mm;
    (0..points.len())
        .map(|i| {
            let arc = points[i].arc_mm;
            let lo = points.partition_point(|p| p.arc_mm < arc - reach);
            let hi = points.partition_point(|p| p.arc_mm <= arc + reach);
            let (mut sum, mut weight) = (0.0, 0.0);
            for p in &points[lo..hi] {
                let w = (-0.5 * ((p.arc_mm - arc) / sigma_mm).powi(2)).exp();
                sum += w * p.radius_mm;
                weight += w;
            }
            sum / weight
        })
        .collect()
}

/// The unit vector `a` turned into `b` measures, degrees (for the path's smoothness figures).
pub(crate) fn turn_deg(a: DVec3, b: DVec3) -> f64 {
    a.angle_between(b).to_degrees()
}
