//! The `Centerline` artifact, its parameters, and [`extract_centerline`], which builds it from a distance
//! field: endpoints, fast marching, back-trace, end-cap trim, orientation, smoothing and resampling.

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use crate::curve::{self, Sample};
use crate::grid::MarchGrid;
use crate::march::{self, Speed};
use crate::path;
use crate::{CenterlineError, DistanceField};

/// Where the centerline starts and ends.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Endpoints {
    /// Found by two farthest-point searches: the lumen voxel farthest (in face-neighbour hops) from the
    /// widest voxel is one extreme, the voxel farthest from that the other. Each is then moved to its end
    /// cap's centre (see [`CenterlineParams::trim_end_caps`]), and the end with the lower z (LPS: inferior)
    /// is taken as the rectum, as it is in CT colonography with the patient lying along the scanner's axis.
    #[default]
    Auto,
    /// Given, mm, LPS; each must lie in a lumen voxel. The centerline runs exactly from `rectum` to `caecum`.
    Given {
        /// Start (rectum).
        rectum: DVec3,
        /// End (caecum).
        caecum: DVec3,
    },
}

/// Parameters of [`extract_centerline`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CenterlineParams {
    /// Endpoints and orientation.
    pub endpoints: Endpoints,
    /// Power `p` of the front speed `F = (D / D_max)^p + floor`; higher keeps the path closer to the axis.
    pub speed_power: u32,
    /// The speed's floor, so voxels at the wall stay reachable (relative to the speed on the widest axis).
    pub speed_floor: f64,
    /// Standard deviation of the Gaussian that smooths the voxel path, mm (a ~5 mm wide kernel).
    pub smoothing_sigma_mm: f64,
    /// Target spacing of the output points, mm; the actual step is the length divided by the nearest whole
    /// number of steps, so the points are exactly equally spaced in arc length and both ends are kept.
    pub step_mm: f64,
    /// Length of a segment (Eq. 1: label = ⌊arc / segment length⌋), mm.
    pub segment_length_mm: f64,
    /// For automatic endpoints: move each from the extreme wall voxel to the centre of the largest inscribed
    /// ball that reaches it (a rounded end's centre of curvature), so the centerline ends on the axis rather
    /// than running on through the end cap to the wall.
    pub trim_end_caps: bool,
    /// Fast marching runs on blocks of as many whole voxels per axis as fit in this, mm (at least one voxel):
    /// 2 × 2 × 2 blocks on a 0.75 mm clinical grid, eight times fewer than voxels. The sub-voxel
    /// re-centring on the full-resolution field then sets the accuracy.
    pub march_spacing_mm: f64,
    /// Radii are `D(p)` minus this many times the smallest voxel spacing. `D` is measured to the nearest
    /// non-lumen voxel centre (see [`DistanceField`]); 0, the default, keeps that voxel-centre
    /// convention, which matches the phantom's true radii best, 0.5 gives the boundary-midpoint one.
    pub wall_offset_voxels: f64,
}

impl Default for CenterlineParams {
    fn default() -> Self {
        Self {
            endpoints: Endpoints::Auto,
            speed_power: 3,
            speed_floor: 1e-3,
            smoothing_sigma_mm: 2.0,
            step_mm: 1.0,
            segment_length_mm: 10.0,
            trim_end_caps: true,
            march_spacing_mm: 1.5,
            wall_offset_voxels: 0.0,
        }
    }
}

/// Beyond this the speed's range overflows what the arrival times can resolve.
const MAX_SPEED_POWER: u32 = 16;

impl CenterlineParams {
    fn validate(&self) -> Result<(), CenterlineError> {
        let checks = [
            ("speed_power", f64::from(self.speed_power), self.speed_power <= MAX_SPEED_POWER, "must be ≤ 16"),
            ("speed_floor", self.speed_floor, self.speed_floor > 0.0, "must be finite and > 0"),
            ("smoothing_sigma_mm", self.smoothing_sigma_mm, self.smoothing_sigma_mm >= 0.0, "must be ≥ 0"),
            ("step_mm", self.step_mm, self.step_mm > 0.0, "must be finite and > 0"),
            ("segment_length_mm", self.segment_length_mm, self.segment_length_mm > 0.0, "must be > 0"),
            ("march_spacing_mm", self.march_spacing_mm, self.march_spacing_mm >= 0.0, "must be ≥ 0"),
            ("wall_offset_voxels", self.wall_offset_voxels, self.wall_offset_voxels >= 0.0, "must be ≥ 0"),
        ];
        for (name, value, ok, reason) in checks {
            if !(ok && value.is_finite()) {
                return Err(CenterlineError::BadParameter { name, value, reason });
            }
        }
        if let Endpoints::Given { rectum, caecum } = self.endpoints
            && !(rectum.is_finite() && caecum.is_finite())
        {
            let value = if rectum.is_finite() { caecum } else { rectum }.max_element();
            return Err(CenterlineError::BadParameter { name: "endpoints", value, reason: "must be finite" });
        }
        Ok(())
    }
}

/// One point of a centerline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CenterlinePoint {
    /// Position, mm, LPS.
    pub position_mm: DVec3,
    /// Unit tangent, pointing towards the caecum.
    pub tangent: DVec3,
    /// Arc length from the rectum end, mm.
    pub arc_mm: f64,
    /// Distance to the wall `D(p)`, mm.
    pub radius_mm: f64,
    /// Segment label, `⌊arc / segment length⌋`.
    pub segment: u32,
}

/// The colon's centerline from rectum to caecum: ≥ 2 points, finite, arc strictly increasing, unit tangents,
/// segment labels consistent with the arc. Only constructible valid.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Centerline {
    points: Vec<CenterlinePoint>,
    segment_length_mm: f64,
}

/// How far a tangent's length may stray from 1.
const UNIT_TOLERANCE: f64 = 1e-6;

impl Centerline {
    /// Checks and wraps points (rectum first) labelled with segments of `segment_length_mm`.
    pub fn new(points: Vec<CenterlinePoint>, segment_length_mm: f64) -> Result<Self, CenterlineError> {
        let bad = |why: String| Err(CenterlineError::InvalidCenterline(why));
        if !(segment_length_mm.is_finite() && segment_length_mm > 0.0) {
            return bad(format!("segment length {segment_length_mm} mm is not finite and positive"));
        }
        if points.len() < 2 {
            return bad(format!("{} point(s), at least 2 needed", points.len()));
        }
        for (n, p) in points.iter().enumerate() {
            let finite = p.position_mm.is_finite() && p.tangent.is_finite() && p.arc_mm.is_finite();
            if !finite || !p.radius_mm.is_finite() {
                return bad(format!("point {n} has a non-finite value"));
            }
            if (p.tangent.length() - 1.0).abs() > UNIT_TOLERANCE {
                return bad(format!(
                    "point {n}: tangent of length {} is not a unit vector",
                    p.tangent.length()
                ));
            }
            if p.arc_mm < 0.0 || p.radius_mm < 0.0 {
                return bad(format!("point {n}: negative arc ({}) or radius ({})", p.arc_mm, p.radius_mm));
            }
            if n > 0 && p.arc_mm <= points[n - 1].arc_mm {
                return bad(format!("arc length does not increase at point {n}"));
            }
            if p.segment != segment_of(p.arc_mm, segment_length_mm) {
                return bad(format!("point {n}: segment {} does not match arc {} mm", p.segment, p.arc_mm));
            }
        }
        Ok(Self { points, segment_length_mm })
    }

    /// The points, rectum first.
    pub fn points(&self) -> &[CenterlinePoint] {
        &self.points
    }

    /// Number of points (≥ 2).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a centerline has at least two points. Here so `len` has its usual partner.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Arc length from the first point to the last, mm.
    pub fn length_mm(&self) -> f64 {
        self.last().arc_mm - self.first().arc_mm
    }

    /// Length of a segment, mm.
    pub fn segment_length_mm(&self) -> f64 {
        self.segment_length_mm
    }

    /// Number of segment labels from the first point's to the last's.
    pub fn segment_count(&self) -> u32 {
        self.last().segment - self.first().segment + 1
    }

    /// The rectum end, mm.
    pub fn rectum_mm(&self) -> DVec3 {
        self.first().position_mm
    }

    /// The caecum end, mm.
    pub fn caecum_mm(&self) -> DVec3 {
        self.last().position_mm
    }

    fn first(&self) -> &CenterlinePoint {
        &self.points[0]
    }

    fn last(&self) -> &CenterlinePoint {
        &self.points[self.points.len() - 1]
    }
}

fn segment_of(arc_mm: f64, segment_length_mm: f64) -> u32 {
    (arc_mm / segment_length_mm).floor() as u32
}

/// Extracts the centerline of the lumen whose distance field is `field`.
///
/// 1. Fast marching from one end with a speed that grows with the distance to the wall, restricted to
///    lumen voxels (6-neighbour updates; on blocks of voxels, see [`CenterlineParams::march_spacing_mm`]),
///    then steepest descent on the arrival times from the other end: the path of least time, which keeps
///    to the middle of the lumen and cannot cross a wall.
/// 2. A Gaussian in arc length smooths it; each step is resampled at the output spacing and moved, in its
///    normal plane, onto the sub-voxel ridge of the distance field; a second Gaussian smooths that.
///    Every move is checked along a straight line through the lumen, so no point leaves the lumen or
///    jumps a wall.
/// 3. Equal steps of arc length; each point gets its tangent, arc length, `D(p)` and segment label.
///
/// Runs on the 6-connected part of the lumen that holds its widest voxel (a `LumenMask` built with 6-
/// connectivity is one such part). Deterministic, whatever the number of threads.
pub fn extract_centerline(
    field: &DistanceField,
    params: &CenterlineParams,
) -> Result<Centerline, CenterlineError> {
    params.validate()?;
    let factor = march_factor(field, params.march_spacing_mm);
    let grid = MarchGrid::new(field, factor);
    // Blocks can lose a narrow passage, a tiny lumen or a given endpoint's voxel; the field's own voxels
    // then decide (and name the problem, if there is one).
    let (positions, grid) = match march_path(&grid, params) {
        Ok(positions) => (positions, grid),
        Err(_) if factor != [1, 1, 1] => {
            let fine = MarchGrid::new(field, [1, 1, 1]);
            (march_path(&fine, params)?, fine)
        }
        Err(e) => return Err(e),
    };
    let smoothed = smooth_inside(field, &positions, params);
    let search_mm = grid.spacing.iter().copied().fold(0.0, f64::max);
    build(field, &recentred(field, &smoothed, params, search_mm), params)
}

/// The grid [`extract_centerline`] marches on first for `field`: blocks per axis of as many whole voxels
/// as fit in [`CenterlineParams::march_spacing_mm`] (falling back to the voxels only when the blocks lose
/// the lumen's connectivity). The path's cost grows with this grid, not with the scan: a grid whose
/// spacing lies just below the march spacing marches on every voxel, one just above on blocks of two.
pub fn march_grid_dims(field: &DistanceField, params: &CenterlineParams) -> [usize; 3] {
    crate::grid::block_dims(field.dims(), march_factor(field, params.march_spacing_mm))
}

/// Voxels per block along each axis: as many whole voxels as fit in `march_spacing_mm`, at least one.
fn march_factor(field: &DistanceField, march_spacing_mm: f64) -> [usize; 3] {
    // A hair of tolerance so that 2 × 0.75 mm counts as fitting in 1.5 mm.
    field.geometry().spacing().to_array().map(|h| ((march_spacing_mm / h + 1e-9).floor() as usize).max(1))
}

/// The least-time voxel path between the endpoints on `grid`, mm, rectum first.
fn march_path(grid: &MarchGrid<'_>, params: &CenterlineParams) -> Result<Vec<DVec3>, CenterlineError> {
    let (source, target) = endpoint_voxels(grid, params)?;
    let speed = Speed {
        max_distance: grid.max_distance_mm(),
        power: params.speed_power as i32,
        floor: params.speed_floor,
    };
    let arrival = march::fast_march(grid, source, target, speed)?;
    let mut voxels = path::backtrace(grid, &arrival, target)?;
    voxels.reverse();
    let mut positions: Vec<DVec3> = voxels.iter().map(|&v| grid.voxel_to_mm(v)).collect();
    let last = positions.len() - 1;
    match params.endpoints {
        Endpoints::Auto => {
            if positions[0].z > positions[last].z {
                positions.reverse();
            }
        }
        Endpoints::Given { rectum, caecum } => {
            // A given point lies in the box of its nearest voxel, inside its (all-lumen) block, so the
            // stretch to the block's centre stays in the lumen.
            positions[0] = rectum;
            positions[last] = caecum;
        }
    }
    Ok(positions)
}

/// The fraction of lumen blocks that may lie outside the widest block's component before the block grid is
/// given up for the voxels: isolated blocks in narrow pockets, not a stretch of colon behind a narrow neck.
const MAX_STRANDED_BLOCKS: f64 = 1e-3;

/// Source and target voxel offsets of the front, per [`Endpoints`].
fn endpoint_voxels(
    grid: &MarchGrid<'_>,
    params: &CenterlineParams,
) -> Result<(usize, usize), CenterlineError> {
    let (source, target) = match params.endpoints {
        Endpoints::Auto => {
            let first = march::farthest_by_hops(grid, grid.max_voxel());
            let lumen_voxels = grid.lumen_voxels();
            // Blocks may cut a narrow neck and strand part of the lumen; more than a sliver stranded sends
            // the search back to the field's own voxels (see `extract_centerline`).
            let stranded = lumen_voxels - first.reached;
            if grid.factor() != [1, 1, 1] && stranded as f64 > MAX_STRANDED_BLOCKS * lumen_voxels as f64 {
                return Err(CenterlineError::Unreachable { reached: first.reached, lumen_voxels });
            }
            let a = first.farthest;
            let b = march::farthest_by_hops(grid, a).farthest;
            if params.trim_end_caps { (path::cap_centre(grid, a), path::cap_centre(grid, b)) } else { (a, b) }
        }
        Endpoints::Given { rectum, caecum } => {
            let voxel = |which, p: DVec3| {
                grid.lumen_voxel_at_mm(p)
                    .ok_or(CenterlineError::EndpointOutsideLumen { which, position_mm: p.to_array() })
            };
            (voxel("rectum", rectum)?, voxel("caecum", caecum)?)
        }
    };
    if source == target {
        return Err(CenterlineError::EndpointsCoincide {
            voxel: grid.voxel(source),
            lumen_voxels: grid.lumen_voxels(),
        });
    }
    Ok((source, target))
}

/// The voxel path resampled finely, smoothed, and kept in the lumen.
///
/// The fine samples lie on the voxel path, whose steps join face neighbours or cross all-lumen boxes, so
/// each one is in a lumen voxel and serves as the anchor its smoothed twin is pulled back towards.
fn smooth_inside(field: &DistanceField, positions: &[DVec3], params: &CenterlineParams) -> Vec<DVec3> {
    let fine_step = params.step_mm.min(field.geometry().spacing().min_element()) / 2.0;
    let fine = uniform(field, positions, fine_step, f64::ceil);
    let sigma_samples = params.smoothing_sigma_mm / step_of(&fine);
    let smoothed = curve::smooth_keeping_ends(&fine, sigma_samples);
    smoothed.iter().zip(&fine).map(|(&p, &anchor)| curve::pull_inside(field, p, anchor)).collect()
}

/// The smoothed path at the output step, each point moved onto the local distance ridge in its normal
/// plane (the ends stay), then smoothed again (the ridge is noisy at the voxel scale) and kept in the lumen.
fn recentred(
    field: &DistanceField,
    smoothed: &[DVec3],
    params: &CenterlineParams,
    search_mm: f64,
) -> Vec<DVec3> {
    let points = uniform(field, smoothed, params.step_mm, f64::round);
    let last = points.len() - 1;
    let tangents = curve::tangents(&points);
    // Each point moves on its own, so the parallel map gives the same result on any number of threads.
    let moved: Vec<DVec3> = (0..points.len())
        .into_par_iter()
        .map(|n| {
            let (p, t) = (points[n], tangents[n]);
            if n == 0 || n == last || t == DVec3::ZERO { p } else { curve::recentre(field, p, t, search_mm) }
        })
        .collect();
    let sigma_samples = params.smoothing_sigma_mm / step_of(&points);
    let again = curve::smooth_keeping_ends(&moved, sigma_samples);
    again.iter().zip(&moved).map(|(&p, &anchor)| curve::pull_inside(field, p, anchor)).collect()
}

/// Mean step of a polyline, mm.
fn step_of(points: &[DVec3]) -> f64 {
    curve::cumulative_arc(points)[points.len() - 1] / (points.len() - 1).max(1) as f64
}

/// A polyline whose vertices are in the lumen, resampled at equal arc steps near `step` (the count of
/// steps rounded by `count`), each point kept in the lumen.
///
/// A resampled point lies between two vertices in the lumen; at a corner of the wall the chord may clip a
/// wall voxel, so such a point is pulled towards the nearer of the two.
fn uniform(field: &DistanceField, polyline: &[DVec3], step: f64, count: fn(f64) -> f64) -> Vec<DVec3> {
    let length = curve::cumulative_arc(polyline)[polyline.len() - 1];
    let intervals = (count(length / step) as usize).max(1);
    curve::resample(polyline, intervals)
        .iter()
        .map(|&Sample { position, edge, fraction }| {
            let anchor = polyline[if fraction < 0.5 { edge } else { edge + 1 }];
            curve::pull_inside(field, position, anchor)
        })
        .collect()
}

/// Equal steps along the final polyline, with tangents, arc, radius and segment.
fn build(
    field: &DistanceField,
    polyline: &[DVec3],
    params: &CenterlineParams,
) -> Result<Centerline, CenterlineError> {
    let positions = uniform(field, polyline, params.step_mm, f64::round);
    // Arc lengths are the curve's, at the equal steps it was resampled at.
    let length = curve::cumulative_arc(polyline)[polyline.len() - 1];
    let intervals = positions.len() - 1;
    let offset_mm = params.wall_offset_voxels * field.geometry().spacing().min_element();
    let points = positions
        .iter()
        .zip(curve::tangents(&positions))
        .enumerate()
        .map(|(n, (&p, tangent))| {
            let arc_mm = length * n as f64 / intervals as f64;
            CenterlinePoint {
                position_mm: p,
                tangent,
                arc_mm,
                radius_mm: (field.wall_distance_at_mm(p) - offset_mm).max(0.0),
                segment: segment_of(arc_mm, params.segment_length_mm),
            }
        })
        .collect();
    Centerline::new(points, params.segment_length_mm)
}
