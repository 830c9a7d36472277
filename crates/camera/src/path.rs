//! The `CameraPath` artifact, its parameters and errors, and the two navigations: [`fly_over`] (Eqs. 6–9)
//! and [`fly_through`].

use flyover_centerline::Centerline;
use flyover_rings::Rings;
use flyover_split::{Half, Halves};
use glam::DVec3;
use rayon::prelude::*;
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
    /// Standard deviation of the Gaussian (in arc length) that smooths the elevation along the path, mm
    /// (0: no smoothing). Keeps the camera from bobbing over every haustral fold.
    pub smoothing_mm: f64,
    /// What sets the elevation: the paper's inscribed radius, or the kept half's own width.
    pub elevation: Elevation,
}

impl Default for FlyOverParams {
    fn default() -> Self {
        Self { fov_deg: 90.0, step: 1, smoothing_mm: 10.0, elevation: Elevation::default() }
    }
}

/// How far from its centerline point `p` a fly-over camera stands.
///
/// The paper's Eq. 9 sets `h = D(p) / tan(θ/2)` with `D(p)` the distance from `p` to the wall: the
/// inscribed radius, which at a haustral fold is the distance to the fold's rim. The view at the centerline
/// then spans `2 D`, but the haustral wall between folds lies farther out: a point of the kept half at
/// angle φ from the half's bottom and distance `R` from `p` is in the view only if
/// `R sin φ ≤ (h + R cos φ) tan(θ/2)`, so with `R > D` the wall along the cut line (φ near 90°) is never
/// shown. The paper leaves `D` to the reader ("the distance from p to the colon surface"); spanning the
/// half is the reading under which a fly-over shows the whole half.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Elevation {
    /// `h = D(p) / tan(θ/2)` with `D` the centerline's (inscribed) radius, smoothed along the path.
    Inscribed,
    /// The least `h` whose view spans the kept half's cross-section at `p` across the colon: the largest
    /// `|r · n| / tan(θ/2) − r · look` over the vertices of the triangles the rings assign to `p`, in
    /// either half (`r` a vertex's offset from `p`), and never below [`Elevation::Inscribed`]. Each point's
    /// need is held over the smoothing Gaussian's reach (three deviations, a running maximum) before it is
    /// smoothed, so the smoothed elevation is never below any point's need: the widest haustra are not
    /// shaved.
    #[default]
    SpanHalf,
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
    /// The rings label another mesh or were assigned from another centerline than the halves'.
    #[error(
        "the rings label {triangles} triangles from {points} centerline points, but the halves come from a \
         mesh with triangle {max_source} and a centerline of {centerline} points"
    )]
    RingsMismatch {
        /// Triangles the rings label.
        triangles: usize,
        /// Centerline points the rings were assigned from.
        points: usize,
        /// The largest source triangle index of the halves.
        max_source: usize,
        /// Points of the centerline.
        centerline: usize,
    },
    /// The halves were split along another centerline.
    #[error("the halves carry {normals} centerline normals, the centerline has {points} points")]
    CenterlineMismatch {
        /// Normals of the halves.
        normals: usize,
        /// Points of the centerline.
        points: usize,
    },
    /// Parts handed to [`CameraPath::from_parts`] do not make a path.
    #[error("invalid camera path: {0}")]
    InvalidPath(String),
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

/// A sequence of camera frames along the colon. Only built by [`fly_over`] and [`fly_through`] (or rebuilt
/// by [`CameraPath::from_parts`]).
#[derive(Clone, Debug, PartialEq)]
pub struct CameraPath {
    navigation: Navigation,
    frames: Vec<Frame>,
    step: usize,
    /// Distance from each frame's camera to its centerline point, mm.
    elevation_mm: Vec<f64>,
    /// Fly-over only: the elevation of each step before smoothing, mm.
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

    /// Fly-over: the elevation each step would have had without smoothing, mm (empty for a fly-through).
    pub fn raw_elevation_mm(&self) -> &[f64] {
        &self.raw_elevation_mm
    }
}

/// Rebuilding a path from stored parts (e.g. a pipeline's cache).
impl CameraPath {
    /// A path of `navigation` from its frames, step and elevations ([`Self::frames`], [`Self::step`],
    /// [`Self::elevation_mm`], [`Self::raw_elevation_mm`]): at least one frame, a step of at least 1, one
    /// finite, non-negative elevation per frame; a fly-over's frames in pairs (half 1, then half 2 at the
    /// same centerline point) with one raw elevation per pair, a fly-through's all of its direction, on the
    /// centerline (elevation 0) and without raw elevations.
    pub fn from_parts(
        navigation: Navigation,
        frames: Vec<Frame>,
        step: usize,
        elevation_mm: Vec<f64>,
        raw_elevation_mm: Vec<f64>,
    ) -> Result<Self, CameraError> {
        let bad = |why: String| Err(CameraError::InvalidPath(why));
        check_step(step)?;
        if frames.is_empty() || elevation_mm.len() != frames.len() {
            return bad(format!("{} frames and {} elevations", frames.len(), elevation_mm.len()));
        }
        if elevation_mm.iter().chain(&raw_elevation_mm).any(|h| !(h.is_finite() && *h >= 0.0)) {
            return bad("an elevation is negative or not finite".to_owned());
        }
        match navigation {
            Navigation::FlyOver => {
                let paired = frames.len().is_multiple_of(2)
                    && frames.chunks_exact(2).all(|pair| {
                        pair[0].view == View::FlyOver { half: 1 }
                            && pair[1].view == View::FlyOver { half: 2 }
                            && pair[0].centerline_index == pair[1].centerline_index
                    });
                if !paired || raw_elevation_mm.len() != frames.len() / 2 {
                    return bad(
                        "fly-over frames must come in pairs, half 1 then half 2, one raw elevation each"
                            .to_owned(),
                    );
                }
            }
            Navigation::FlyThrough(direction) => {
                let along = frames.iter().all(|f| f.view == View::FlyThrough { direction });
                if !along || elevation_mm.iter().any(|&h| h != 0.0) || !raw_elevation_mm.is_empty() {
                    return bad(format!(
                        "fly-through {direction:?} frames must all be {direction:?}, on the centerline"
                    ));
                }
            }
        }
        Ok(Self { navigation, frames, step, elevation_mm, raw_elevation_mm })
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
/// along the colon) and field of view θ. The camera sits at `p − h · look`, on the side of the removed
/// half, looking through the centerline at the kept half's inner wall; `h` is set by
/// [`FlyOverParams::elevation`] and smoothed along the path ([`Elevation::Inscribed`]: `h = D(p) / tan(θ/2)`,
/// far enough for the view at the centerline to span the lumen width `2 D`; [`Elevation::SpanHalf`], the
/// default: far enough to span the half's own cross-section, which `rings` assign). (Half 1 lies on the
/// side of `t × n`, see `flyover_split`, so each camera faces its own half.)
pub fn fly_over(
    centerline: &Centerline,
    halves: &Halves,
    rings: &Rings,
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
    check_rings(centerline, halves, rings)?;
    let points = centerline.points();
    let per_radius = 1.0 / (params.fov_deg.to_radians() / 2.0).tan();
    let inscribed: Vec<f64> = points.iter().map(|p| p.radius_mm * per_radius).collect();
    let (raw, smoothed) = match params.elevation {
        Elevation::Inscribed => {
            (inscribed.clone(), smoothed_along(centerline, &inscribed, params.smoothing_mm))
        }
        Elevation::SpanHalf => {
            let need = half_span_need(centerline, halves, rings, per_radius);
            let raw: Vec<f64> = need.iter().zip(&inscribed).map(|(n, d)| n.max(*d)).collect();
            // Held over the Gaussian's whole reach, so the smoothed elevation never falls below any point's need.
            let held = running_max(centerline, &raw, 3.0 * params.smoothing_mm);
            (raw, smoothed_along(centerline, &held, params.smoothing_mm))
        }
    };
    let mut frames = Vec::with_capacity(2 * points.len().div_ceil(params.step));
    let mut elevation_mm = Vec::with_capacity(frames.capacity());
    let mut raw_elevation_mm = Vec::with_capacity(points.len().div_ceil(params.step));
    for i in (0..points.len()).step_by(params.step) {
        let (p, t, n) = (points[i].position_mm, points[i].tangent, halves.normals()[i]);
        let look = t.cross(n);
        let h = smoothed[i];
        raw_elevation_mm.push(raw[i]);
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

fn check_rings(centerline: &Centerline, halves: &Halves, rings: &Rings) -> Result<(), CameraError> {
    let max_source =
        halves.halves().iter().flat_map(|h| h.source_triangles()).copied().max().unwrap_or(0) as usize;
    if max_source < rings.triangle_count() && rings.centerline_points() == centerline.len() {
        Ok(())
    } else {
        Err(CameraError::RingsMismatch {
            triangles: rings.triangle_count(),
            points: rings.centerline_points(),
            max_source,
            centerline: centerline.len(),
        })
    }
}

/// Per centerline point, the least elevation at which both halves' views span their cross-sections there:
/// over the corners `v` of every half triangle the rings assign to the point, `|r · n| / tan(θ/2) − r · look`
/// with `r = v − p` (0 where no triangle is assigned).
///
/// Each half's triangles in parallel, each task keeping its own maxima: a maximum is the same in any
/// grouping.
fn half_span_need(centerline: &Centerline, halves: &Halves, rings: &Rings, per_radius: f64) -> Vec<f64> {
    let points = centerline.points();
    let zeros = || vec![0.0_f64; points.len()];
    let of_half = |half: &Half, sign: f64| {
        let mesh = half.mesh();
        let sources = half.source_triangles();
        (0..sources.len())
            .into_par_iter()
            .fold(zeros, |mut need, k| {
                let i = rings.points()[sources[k] as usize] as usize;
                let (p, t, n) = (points[i].position_mm, points[i].tangent, halves.normals()[i]);
                let look = sign * t.cross(n);
                for v in mesh.corners(k) {
                    let r = v - p;
                    need[i] = need[i].max(r.dot(n).abs() * per_radius - r.dot(look));
                }
                need
            })
            .reduce(zeros, larger_of)
    };
    let [one, two] = halves.halves();
    larger_of(of_half(one, 1.0), of_half(two, -1.0))
}

/// Element by element, the larger of `a` and `b`.
fn larger_of(mut a: Vec<f64>, b: Vec<f64>) -> Vec<f64> {
    a.iter_mut().zip(b).for_each(|(x, y)| *x = x.max(y));
    a
}

/// The largest of `values` within `reach_mm` of arc length of each point.
fn running_max(centerline: &Centerline, values: &[f64], reach_mm: f64) -> Vec<f64> {
    let points = centerline.points();
    (0..points.len())
        .map(|i| {
            let arc = points[i].arc_mm;
            let lo = points.partition_point(|p| p.arc_mm < arc - reach_mm);
            let hi = points.partition_point(|p| p.arc_mm <= arc + reach_mm);
            values[lo..hi].iter().copied().fold(f64::NEG_INFINITY, f64::max)
        })
        .collect()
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

/// `values` (one per centerline point) smoothed by a Gaussian of standard deviation `sigma_mm` in arc
/// length, truncated at three deviations and renormalised where it runs off either end.
fn smoothed_along(centerline: &Centerline, values: &[f64], sigma_mm: f64) -> Vec<f64> {
    let points = centerline.points();
    if sigma_mm == 0.0 {
        return values.to_vec();
    }
    let reach = 3.0 * sigma_mm;
    (0..points.len())
        .map(|i| {
            let arc = points[i].arc_mm;
            let lo = points.partition_point(|p| p.arc_mm < arc - reach);
            let hi = points.partition_point(|p| p.arc_mm <= arc + reach);
            let (mut sum, mut weight) = (0.0, 0.0);
            for (p, v) in points[lo..hi].iter().zip(&values[lo..hi]) {
                let w = (-0.5 * ((p.arc_mm - arc) / sigma_mm).powi(2)).exp();
                sum += w * v;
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
