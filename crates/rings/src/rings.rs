//! The `Rings` artifact, its parameters and errors, and [`assign_rings`], which labels every triangle with
//! the segment of its nearest centerline point (Eq. 2), guarded against points behind a wall.

use std::ops::Range;

use flyover_centerline::{Centerline, DistanceField};
use flyover_mesh::{SurfaceMesh, connected_pieces};
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use crate::passages::{Passage, other_passages, passages};
use crate::sight::Sight;
use flyover_centerline::{Found, PointIndex};

/// Parameters of [`assign_rings`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RingParams {
    /// Guard against a nearest point behind a wall (`false`: the paper's plain Euclidean nearest point,
    /// for comparison). Where more than one passage of the colon comes within [`Self::search_reach_mm`]
    /// of a triangle's nearest distance, the triangle takes the nearest passage it can see.
    pub guard: bool,
    /// How far more than the nearest distance the guard looks for other passages of the colon, mm: at
    /// least the difference of two neighbouring loops' radii, so a wide loop's wall facing a narrow loop
    /// still finds its own centerline.
    pub search_reach_mm: f64,
    /// A passage counts as seen when a straight line from the centroid to its nearest point, or to a point
    /// at a quarter, half, three quarters or all of this much arc on either side, stays in the lumen, mm. A
    /// fold can hide the nearest point itself from a triangle on its flank while the centerline a few
    /// millimetres on is in plain view; a wall between loops hides the whole passage.
    pub sight_window_mm: f64,
    /// The part of a sight line next to the surface that is not checked, in units of the distance field's
    /// largest voxel spacing: the surface (the CT iso level) lies slightly outside the lumen mask.
    pub wall_margin_voxels: f64,
}

impl Default for RingParams {
    fn default() -> Self {
        Self { guard: true, search_reach_mm: 20.0, sight_window_mm: 20.0, wall_margin_voxels: 1.0 }
    }
}

impl RingParams {
    fn validate(&self) -> Result<(), RingsError> {
        let checks = [
            ("sight_window_mm", self.sight_window_mm),
            ("wall_margin_voxels", self.wall_margin_voxels),
            ("search_reach_mm", self.search_reach_mm),
        ];
        for (name, value) in checks {
            if !(value.is_finite() && value >= 0.0) {
                return Err(RingsError::BadParameter { name, value, reason: "must be finite and ≥ 0" });
            }
        }
        Ok(())
    }
}

/// Why rings could not be assigned or exported.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RingsError {
    /// A parameter is out of its range.
    #[error("ring parameter `{name}` = {value} is invalid: {reason}")]
    BadParameter {
        /// Field of [`RingParams`].
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// The centerline has more points than the 32-bit indices hold.
    #[error("centerline has {0} points; at most 2^32 - 1 are supported")]
    CenterlineTooLong(usize),
    /// Rings handed to an export belong to another mesh.
    #[error("rings label {rings} triangles but the mesh has {mesh}")]
    MeshMismatch {
        /// Triangles the rings label.
        rings: usize,
        /// Triangles of the mesh.
        mesh: usize,
    },
    /// Parts handed to [`Rings::from_points`] do not fit the mesh or the centerline.
    #[error("ring parts: {0}")]
    InvalidParts(String),
    /// Writing the export failed.
    #[error("ring export: {0}")]
    Export(#[from] flyover_mesh::ExportError),
}

/// One ring: the triangles labelled with one centerline segment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Ring {
    /// The segment label (Eq. 1).
    pub label: u32,
    /// The centerline points of the segment (indices, rectum first); the first is the ring's `q_j`.
    pub points: Range<usize>,
    /// Triangles labelled with it.
    pub triangles: usize,
    /// Their area, mm².
    pub area_mm2: f64,
    /// Edge-connected pieces the ring falls into: 1 for a proper band, 0 for a ring with no triangle.
    pub pieces: u32,
}

/// How the guard decided, counted over the triangles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct GuardCounts {
    /// Triangles near more than one passage of the colon, whose sight lines were traced.
    pub checked_triangles: usize,
    /// Triangles whose nearest passage was hidden behind a wall, given a farther visible one.
    pub rerouted_triangles: usize,
    /// Their area, mm².
    pub rerouted_area_mm2: f64,
    /// Triangles that see none of the passages and keep their nearest point.
    pub unresolved_triangles: usize,
    /// Their area, mm².
    pub unresolved_area_mm2: f64,
}

/// The ring labelling of a surface mesh: for every triangle the centerline point it was assigned to and
/// that point's segment label, and the table of rings. Only built by [`assign_rings`] (or rebuilt by [`Rings::from_points`]), so the labels always
/// match the mesh and the centerline they came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Rings {
    point: Vec<u32>,
    label: Vec<u32>,
    rings: Vec<Ring>,
    centerline_points: usize,
    segment_length_mm: f64,
    guard: Option<GuardCounts>,
}

impl Rings {
    /// Segment label of each triangle.
    pub fn labels(&self) -> &[u32] {
        &self.label
    }

    /// Index of the centerline point each triangle was assigned to.
    pub fn points(&self) -> &[u32] {
        &self.point
    }

    /// One ring per segment label that the centerline's points carry, rectum first.
    pub fn rings(&self) -> &[Ring] {
        &self.rings
    }

    /// The position in [`Self::rings`] of the ring with segment label `label`, if the centerline has it.
    pub fn ring_index(&self, label: u32) -> Option<usize> {
        self.rings.binary_search_by_key(&label, |r| r.label).ok()
    }

    /// Number of triangles labelled (the mesh's triangle count).
    pub fn triangle_count(&self) -> usize {
        self.label.len()
    }

    /// Number of points of the centerline the rings were assigned from.
    pub fn centerline_points(&self) -> usize {
        self.centerline_points
    }

    /// Segment length of that centerline, mm.
    pub fn segment_length_mm(&self) -> f64 {
        self.segment_length_mm
    }

    /// What the guard did; `None` when it was off.
    pub fn guard(&self) -> Option<GuardCounts> {
        self.guard
    }

    /// Rings that are not one connected band (two or more pieces), as `(label, pieces)`.
    pub fn broken(&self) -> Vec<(u32, u32)> {
        self.rings.iter().filter(|r| r.pieces > 1).map(|r| (r.label, r.pieces)).collect()
    }

    /// Labels of rings with no triangle.
    pub fn empty(&self) -> Vec<u32> {
        self.rings.iter().filter(|r| r.triangles == 0).map(|r| r.label).collect()
    }
}

/// What the guard decided for one triangle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Choice {
    /// The nearest point, with no other passage of the colon in reach (or no guard).
    Nearest(u32),
    /// The nearest point, its passage seen while another was in reach.
    Checked(u32),
    /// A farther visible point, the nearest being hidden.
    Rerouted(u32),
    /// Nothing visible: the nearest point.
    Unresolved(u32),
}

impl Choice {
    fn point(self) -> u32 {
        match self {
            Choice::Nearest(p) | Choice::Checked(p) | Choice::Rerouted(p) | Choice::Unresolved(p) => p,
        }
    }
}

/// Labels every triangle of `mesh` with the segment of the centerline point nearest to its centroid (Eq. 2).
///
/// The nearest points are exact, found through cubes of space that each list the centerline points that
/// can be nearest inside them (a bounding-box hierarchy over the points fills the lists). With
/// [`RingParams::guard`], where another passage of the colon comes within [`RingParams::search_reach_mm`]
/// of a triangle's nearest distance, the triangle takes the nearest passage it can see: a straight line
/// from its centroid to a point of the passage (within [`RingParams::sight_window_mm`] of arc of the
/// passage's nearest point) stays in the lumen of `field`, except the last
/// [`RingParams::wall_margin_voxels`] at the surface. Two loops side by side (sigmoid, flexures) otherwise
/// give the wall facing the other loop that loop's label. Every ring is then checked for being one
/// edge-connected band ([`Ring::pieces`]).
pub fn assign_rings(
    mesh: &SurfaceMesh,
    centerline: &Centerline,
    field: &DistanceField,
    params: &RingParams,
) -> Result<Rings, RingsError> {
    params.validate()?;
    let Some(index) = PointIndex::of(centerline) else {
        return Err(RingsError::CenterlineTooLong(centerline.len()));
    };
    let centroid = |t: usize| mesh.corners(t).into_iter().sum::<DVec3>() / 3.0;
    let nearest = index.nearest_to_each(mesh.triangle_count(), centroid);
    let choices: Vec<Choice> = if params.guard {
        guarded(mesh, centerline, field, &index, &nearest, params)
    } else {
        nearest.iter().map(|n| Choice::Nearest(n.point)).collect()
    };
    Ok(Rings::build(mesh, centerline, &choices, params.guard))
}

/// The guard's choice for every triangle, given its nearest point.
fn guarded(
    mesh: &SurfaceMesh,
    centerline: &Centerline,
    field: &DistanceField,
    index: &PointIndex,
    nearest: &[Found],
    params: &RingParams,
) -> Vec<Choice> {
    let reach = params.search_reach_mm;
    let guard = Guard {
        sight: Sight::new(field, params.wall_margin_voxels),
        centerline,
        index,
        window_mm: params.sight_window_mm,
        reach_mm: reach,
    };
    let other = other_passages(index, &farthest(nearest, centerline.len()), reach);
    (0..mesh.triangle_count())
        .into_par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(found, passages), t| {
                let n = nearest[t];
                let c = mesh.corners(t).into_iter().sum::<DVec3>() / 3.0;
                // Most triangles have no other passage of the colon near them (as seen from their nearest
                // point, listed once per point); only the others trace sight lines.
                let near = (n.distance2.sqrt() + reach).powi(2);
                let crowded =
                    other[n.point as usize].iter().any(|&q| index.position(q).distance_squared(c) <= near);
                if crowded { guard.choose(n, c, found, passages) } else { Choice::Nearest(n.point) }
            },
        )
        .collect()
}

/// The largest distance of a triangle to each centerline point it is nearest to (−∞ for none), mm.
fn farthest(nearest: &[Found], points: usize) -> Vec<f64> {
    let mut farthest = vec![f64::NEG_INFINITY; points];
    for n in nearest {
        let f = &mut farthest[n.point as usize];
        *f = f.max(n.distance2);
    }
    farthest.iter().map(|&d2| if d2 >= 0.0 { d2.sqrt() } else { d2 }).collect()
}

/// The wall guard: which passage of the colon a surface point can see.
struct Guard<'a> {
    sight: Sight<'a>,
    centerline: &'a Centerline,
    index: &'a PointIndex,
    window_mm: f64,
    reach_mm: f64,
}

impl Guard<'_> {
    /// The nearest point if its passage is the only one in reach or is seen; else the nearest point of
    /// the nearest passage that is seen; else (unresolved) the nearest point.
    fn choose(
        &self,
        nearest: Found,
        centroid: DVec3,
        found: &mut Vec<Found>,
        near: &mut Vec<Passage>,
    ) -> Choice {
        self.index.within(centroid, nearest.distance2.sqrt() + self.reach_mm, found);
        passages(found, near);
        if near.len() < 2 {
            return Choice::Nearest(nearest.point);
        }
        near.sort_by(|a, b| {
            a.nearest.distance2.total_cmp(&b.nearest.distance2).then(a.nearest.point.cmp(&b.nearest.point))
        });
        match near.iter().find(|p| self.sees(p, centroid)) {
            Some(p) if p.nearest.point == nearest.point => Choice::Checked(nearest.point),
            Some(p) => Choice::Rerouted(p.nearest.point),
            None => Choice::Unresolved(nearest.point),
        }
    }

    /// Whether the centroid sees a point of the passage within the arc window around its nearest point:
    /// the nearest point, then points every quarter window of arc on either side, nearer first (a fold
    /// hides a few millimetres of centerline at most, so a sparse look finds the open view).
    fn sees(&self, passage: &Passage, centroid: DVec3) -> bool {
        let points = self.centerline.points();
        let n = passage.nearest.point as usize;
        let arc = points[n].arc_mm;
        let range = passage.points.start as usize..passage.points.end as usize;
        // The point of the passage at an arc offset, if the passage reaches that far.
        let at = |offset: f64| {
            let target = arc + offset;
            let q = range.start + points[range.clone()].partition_point(|p| p.arc_mm < target);
            (q < range.end).then_some(q)
        };
        let step = self.window_mm / SIGHT_SAMPLES_PER_SIDE as f64;
        let offsets = (1..=SIGHT_SAMPLES_PER_SIDE).flat_map(|k| [-(k as f64) * step, k as f64 * step]);
        let mut tried = Vec::with_capacity(1 + 2 * SIGHT_SAMPLES_PER_SIDE);
        for q in std::iter::once(Some(n)).chain(offsets.map(at)).flatten() {
            if tried.contains(&q) {
                continue;
            }
            tried.push(q);
            if self.sight.clear(points[q].position_mm, centroid) {
                return true;
            }
        }
        false
    }
}

/// Sight lines tried on each side of a passage's nearest point.
const SIGHT_SAMPLES_PER_SIDE: usize = 4;

impl Rings {
    /// Labels, ring table and guard counts from each triangle's choice.
    fn build(mesh: &SurfaceMesh, centerline: &Centerline, choices: &[Choice], guarded: bool) -> Self {
        let point: Vec<u32> = choices.iter().map(|c| c.point()).collect();
        let area = triangle_areas(mesh);
        let guard = guarded.then(|| guard_counts(choices, &area));
        Self::assemble(mesh, centerline, point, &area, guard)
    }

    /// Labels and the ring table from each triangle's centerline point.
    fn assemble(
        mesh: &SurfaceMesh,
        centerline: &Centerline,
        point: Vec<u32>,
        area: &[f64],
        guard: Option<GuardCounts>,
    ) -> Self {
        let points = centerline.points();
        let (mut rings, ring_of_point) = ring_table(centerline);
        let label: Vec<u32> = point.iter().map(|&p| points[p as usize].segment).collect();
        // Sums in triangle order, in one thread: the same bits whatever the thread count.
        for (&p, &a) in point.iter().zip(area) {
            let ring = &mut rings[ring_of_point[p as usize] as usize];
            ring.triangles += 1;
            ring.area_mm2 += a;
        }
        let pieces = connected_pieces(mesh, |t| ring_of_point[point[t] as usize]);
        for (ring, count) in rings.iter_mut().zip(pieces.per_group(ring_of_point.len())) {
            ring.pieces = count;
        }
        Self {
            point,
            label,
            rings,
            centerline_points: points.len(),
            segment_length_mm: centerline.segment_length_mm(),
            guard,
        }
    }
}

/// Rebuilding rings from stored parts (e.g. a pipeline's cache): the labels, the ring table and its
/// areas and pieces are recomputed from the mesh and the centerline, exactly as [`assign_rings`] does.
impl Rings {
    /// The rings of `mesh` given each triangle's centerline point ([`Self::points`]) and what the guard did
    /// ([`Self::guard`]): one point per triangle, each a point of `centerline`, and guard counts that fit
    /// the mesh.
    pub fn from_points(
        mesh: &SurfaceMesh,
        centerline: &Centerline,
        point: Vec<u32>,
        guard: Option<GuardCounts>,
    ) -> Result<Self, RingsError> {
        if point.len() != mesh.triangle_count() {
            return Err(RingsError::MeshMismatch { rings: point.len(), mesh: mesh.triangle_count() });
        }
        if let Some(t) = point.iter().position(|&p| p as usize >= centerline.len()) {
            let why = format!(
                "triangle {t}'s point {} is not one of the {} centerline points",
                point[t],
                centerline.len()
            );
            return Err(RingsError::InvalidParts(why));
        }
        let area = triangle_areas(mesh);
        if let Some(g) = guard {
            let total: f64 = area.iter().sum();
            let counts_fit = g.rerouted_triangles + g.unresolved_triangles <= g.checked_triangles
                && g.checked_triangles <= point.len();
            let area_fits = |a: f64| a.is_finite() && (0.0..=total * (1.0 + 1e-9)).contains(&a);
            if !(counts_fit && area_fits(g.rerouted_area_mm2) && area_fits(g.unresolved_area_mm2)) {
                return Err(RingsError::InvalidParts(format!("guard counts {g:?} do not fit the mesh")));
            }
        }
        Ok(Self::assemble(mesh, centerline, point, &area, guard))
    }
}

/// Each triangle's area, mm².
fn triangle_areas(mesh: &SurfaceMesh) -> Vec<f64> {
    (0..mesh.triangle_count()).into_par_iter().map(|t| mesh.face_area_vector(t).length() / 2.0).collect()
}

/// What the guard decided, counted in triangle order (the same bits whatever the thread count).
fn guard_counts(choices: &[Choice], area: &[f64]) -> GuardCounts {
    let mut guard = GuardCounts::default();
    for (c, &a) in choices.iter().zip(area) {
        match c {
            Choice::Nearest(_) => {}
            Choice::Checked(_) => guard.checked_triangles += 1,
            Choice::Rerouted(_) => {
                guard.checked_triangles += 1;
                guard.rerouted_triangles += 1;
                guard.rerouted_area_mm2 += a;
            }
            Choice::Unresolved(_) => {
                guard.checked_triangles += 1;
                guard.unresolved_triangles += 1;
                guard.unresolved_area_mm2 += a;
            }
        }
    }
    guard
}

/// One empty ring per segment label on the centerline (labels never decrease along it, so each label's
/// points are one run), and the ring of each point.
fn ring_table(centerline: &Centerline) -> (Vec<Ring>, Vec<u32>) {
    let mut rings: Vec<Ring> = Vec::new();
    let mut ring_of_point = Vec::with_capacity(centerline.len());
    for (i, p) in centerline.points().iter().enumerate() {
        match rings.last_mut() {
            Some(r) if r.label == p.segment => r.points.end = i + 1,
            _ => rings.push(Ring {
                label: p.segment,
                points: i..i + 1,
                triangles: 0,
                area_mm2: 0.0,
                pieces: 0,
            }),
        }
        ring_of_point.push((rings.len() - 1) as u32);
    }
    (rings, ring_of_point)
}
