//! The `Halves` artifact, its parameters and errors, and [`split`]: normals, cut planes, and the cut.

use flyover_centerline::Centerline;
use flyover_mesh::{MeshError, SurfaceMesh, connected_pieces};
use flyover_rings::Rings;
use glam::DVec3;
use serde::Serialize;

use crate::cut::{Assign, CutFailure, cut};
use crate::frames::{eq4_normals, max_turn_deg, rotation_minimizing};

/// How triangles that straddle their ring's plane are treated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub enum SplitMode {
    /// Clipped along the plane into a piece for each half, so each half's edge lies on the cut.
    #[default]
    Clip,
    /// Given whole to the side of their centroid (the cut edge then zigzags), for comparison.
    Centroid,
}

/// Parameters of [`split`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SplitParams {
    /// Split orientation: the first normal `n_1` is turned by this angle about the first tangent `t_1`
    /// (right-handed), degrees; every later normal, plane and camera follows.
    pub angle_deg: f64,
    /// Clip straddling triangles, or assign them whole by centroid.
    pub mode: SplitMode,
}

/// Why a surface could not be split.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SplitError {
    /// A parameter is out of its range.
    #[error("split parameter `{name}` = {value} is invalid: {reason}")]
    BadParameter {
        /// Field of [`SplitParams`].
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// The rings label another mesh.
    #[error("rings label {rings} triangles but the mesh has {mesh}: not the rings of this mesh")]
    MeshMismatch {
        /// Triangles the rings label.
        rings: usize,
        /// Triangles of the mesh.
        mesh: usize,
    },
    /// The rings were assigned from another centerline.
    #[error("rings were assigned from a centerline of {rings} points, this one has {centerline}")]
    CenterlineMismatch {
        /// Points of the rings' centerline.
        rings: usize,
        /// Points of this centerline.
        centerline: usize,
    },
    /// All of the surface fell on one side of the planes.
    #[error("half {half} of the split is empty: every triangle lies on the other side of its ring's plane")]
    EmptyHalf {
        /// 1 or 2.
        half: u8,
    },
    /// Parts handed to [`Halves::from_parts`] or [`Half::from_parts`] do not fit the mesh.
    #[error("split parts: {0}")]
    InvalidParts(String),
    /// A half's mesh came out invalid (a bug, not bad input).
    #[error("half mesh: {0}")]
    Mesh(#[from] MeshError),
}

/// The plane that cuts one ring (Eq. 3): through the ring's first centerline point `q_j`, with unit normal
/// `u_j ∝ (q_{j+1} − q_j) × n_j`. Half 1 is the side `u_j` points to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CutPlane {
    /// The ring's segment label.
    pub label: u32,
    /// `q_j`, mm.
    pub point_mm: DVec3,
    /// `u_j`, unit.
    pub normal: DVec3,
}

/// One half of the surface.
#[derive(Clone, Debug, PartialEq)]
pub struct Half {
    mesh: SurfaceMesh,
    source: Vec<u32>,
}

impl Half {
    /// The half's surface: whole input triangles and pieces of clipped ones, welded, normals into the lumen.
    pub fn mesh(&self) -> &SurfaceMesh {
        &self.mesh
    }

    /// For each of its triangles, the input triangle it is (part of).
    pub fn source_triangles(&self) -> &[u32] {
        &self.source
    }
}

/// The surface split into exactly two halves. Only built by [`split`] (or rebuilt by [`Halves::from_parts`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Halves {
    halves: [Half; 2],
    planes: Vec<CutPlane>,
    normals: Vec<DVec3>,
    eq4_max_turn_deg: f64,
    aligned_max_turn_deg: f64,
    ring_areas_mm2: Vec<[f64; 2]>,
    clipped_triangles: usize,
    cut_vertices: usize,
    params: SplitParams,
}

impl Halves {
    /// Half 1 (index 0) or half 2 (index 1).
    pub fn half(&self, index: usize) -> Option<&Half> {
        self.halves.get(index)
    }

    /// Both halves, half 1 first.
    pub fn halves(&self) -> &[Half; 2] {
        &self.halves
    }

    /// One cutting plane per ring, in the rings' order.
    pub fn planes(&self) -> &[CutPlane] {
        &self.planes
    }

    /// The aligned (rotation-minimising, turned by the split angle) unit normal at each centerline point.
    pub fn normals(&self) -> &[DVec3] {
        &self.normals
    }

    /// The largest angle between successive normals, degrees: Eq. 4 alone, and after alignment (Eq. 5).
    pub fn max_normal_turn_deg(&self) -> (f64, f64) {
        (self.eq4_max_turn_deg, self.aligned_max_turn_deg)
    }

    /// Area of half 1 and half 2 in each ring (the rings' order), mm².
    pub fn ring_areas_mm2(&self) -> &[[f64; 2]] {
        &self.ring_areas_mm2
    }

    /// Area of half 1 and half 2, mm².
    pub fn areas_mm2(&self) -> [f64; 2] {
        let sum = |h: usize| self.ring_areas_mm2.iter().map(|a| a[h]).sum();
        [sum(0), sum(1)]
    }

    /// Input triangles clipped along a plane.
    pub fn clipped_triangles(&self) -> usize {
        self.clipped_triangles
    }

    /// Cut points made (each shared by both halves).
    pub fn cut_vertices(&self) -> usize {
        self.cut_vertices
    }

    /// The parameters the split was made with.
    pub fn params(&self) -> SplitParams {
        self.params
    }

    /// Edge-connected pieces of each half (1 and 1 for a proper split of a one-piece surface).
    pub fn pieces(&self) -> [usize; 2] {
        self.halves.each_ref().map(|h| connected_pieces(&h.mesh, |_| 0).count())
    }
}

/// Splits `mesh` into two halves (the paper's Section 2, Eqs. 3–5).
///
/// Normals along `centerline` by Eq. 4, aligned into a rotation-minimising frame (Eq. 5, double
/// reflection) from the first normal turned by [`SplitParams::angle_deg`]. Ring `j` of `rings` is cut by
/// the plane through its first centerline point `q_j` with normal `(q_{j+1} − q_j) × n_j`, `q_{j+1}` being
/// the next ring's first point; the last ring uses the centerline's last point instead (or, if it is the
/// ring's only point, the tangent there). Half 1 is the side the plane normals point to, which is the side
/// of `t × n`. Each half-ring joins its neighbours into the two halves: a vertex where rings meet takes the
/// plane of the lower ring, and the cut runs straight across the triangles between two rings' planes, so
/// the cut is one continuous curve on each side and each half stays welded.
pub fn split(
    mesh: &SurfaceMesh,
    centerline: &Centerline,
    rings: &Rings,
    params: &SplitParams,
) -> Result<Halves, SplitError> {
    let frame = Frame::new(mesh, centerline, rings, params)?;
    let ring_of_point = ring_of_point(rings, centerline.len());
    let ring_of: Vec<u32> = rings.points().iter().map(|&p| ring_of_point[p as usize]).collect();
    let assign = match params.mode {
        SplitMode::Clip => Assign::Clip,
        SplitMode::Centroid => Assign::Centroid,
    };
    let built = cut(mesh, &frame.planes, &ring_of, assign).map_err(|e| match e {
        CutFailure::Empty(half) => SplitError::EmptyHalf { half },
        CutFailure::Mesh(e) => SplitError::Mesh(e),
    })?;
    let [one, two] = built.halves;
    let halves = [Half { mesh: one.mesh, source: one.source }, Half { mesh: two.mesh, source: two.source }];
    let cut = Cut {
        halves,
        ring_areas_mm2: built.ring_areas_mm2,
        clipped_triangles: built.clipped_triangles,
        cut_vertices: built.cut_vertices,
    };
    Ok(frame.with(cut, *params))
}

/// The normals and planes a split cuts along: what follows from the centerline, the rings and the
/// parameters alone.
struct Frame {
    planes: Vec<CutPlane>,
    normals: Vec<DVec3>,
    eq4_max_turn_deg: f64,
    aligned_max_turn_deg: f64,
}

impl Frame {
    fn new(
        mesh: &SurfaceMesh,
        centerline: &Centerline,
        rings: &Rings,
        params: &SplitParams,
    ) -> Result<Self, SplitError> {
        if !params.angle_deg.is_finite() {
            let value = params.angle_deg;
            return Err(SplitError::BadParameter { name: "angle_deg", value, reason: "must be finite" });
        }
        if rings.triangle_count() != mesh.triangle_count() {
            return Err(SplitError::MeshMismatch {
                rings: rings.triangle_count(),
                mesh: mesh.triangle_count(),
            });
        }
        if rings.centerline_points() != centerline.len() {
            return Err(SplitError::CenterlineMismatch {
                rings: rings.centerline_points(),
                centerline: centerline.len(),
            });
        }
        let eq4 = eq4_normals(centerline);
        let normals = rotation_minimizing(centerline, eq4[0], params.angle_deg.to_radians());
        Ok(Self {
            planes: cut_planes(centerline, rings, &normals),
            eq4_max_turn_deg: max_turn_deg(&eq4),
            aligned_max_turn_deg: max_turn_deg(&normals),
            normals,
        })
    }

    fn with(self, cut: Cut, params: SplitParams) -> Halves {
        Halves {
            halves: cut.halves,
            planes: self.planes,
            normals: self.normals,
            eq4_max_turn_deg: self.eq4_max_turn_deg,
            aligned_max_turn_deg: self.aligned_max_turn_deg,
            ring_areas_mm2: cut.ring_areas_mm2,
            clipped_triangles: cut.clipped_triangles,
            cut_vertices: cut.cut_vertices,
            params,
        }
    }
}

/// What cutting the surface made: the two halves and its counts.
#[derive(Clone, Debug, PartialEq)]
pub struct Cut {
    /// Half 1 and half 2.
    pub halves: [Half; 2],
    /// Area of half 1 and half 2 in each ring (the rings' order), mm².
    pub ring_areas_mm2: Vec<[f64; 2]>,
    /// Input triangles clipped along a plane.
    pub clipped_triangles: usize,
    /// Cut points made.
    pub cut_vertices: usize,
}

/// Rebuilding halves from stored parts (e.g. a pipeline's cache): the normals and planes are recomputed
/// from the centerline, the rings and the parameters; the cut itself is checked against the mesh.
impl Half {
    /// A half from its mesh and, per triangle, the input triangle it is (part of).
    pub fn from_parts(mesh: SurfaceMesh, source: Vec<u32>) -> Result<Self, SplitError> {
        if source.len() != mesh.triangle_count() {
            let why = format!("{} source triangles for {} triangles", source.len(), mesh.triangle_count());
            return Err(SplitError::InvalidParts(why));
        }
        Ok(Self { mesh, source })
    }
}

impl Halves {
    /// The split of `mesh` along `centerline` and `rings` with `params`, given the cut it made: every
    /// source triangle must be a triangle of `mesh`, one pair of finite, non-negative areas per ring, and
    /// no more clipped triangles than the mesh has.
    pub fn from_parts(
        mesh: &SurfaceMesh,
        centerline: &Centerline,
        rings: &Rings,
        params: &SplitParams,
        cut: Cut,
    ) -> Result<Self, SplitError> {
        let bad = |why: String| Err(SplitError::InvalidParts(why));
        let frame = Frame::new(mesh, centerline, rings, params)?;
        for (h, half) in cut.halves.iter().enumerate() {
            if let Some(t) = half.source.iter().position(|&s| s as usize >= mesh.triangle_count()) {
                return bad(format!(
                    "half {}: triangle {t} comes from triangle {}, beyond the mesh",
                    h + 1,
                    half.source[t]
                ));
            }
        }
        if cut.ring_areas_mm2.len() != frame.planes.len() {
            return bad(format!("{} ring areas for {} rings", cut.ring_areas_mm2.len(), frame.planes.len()));
        }
        if cut.ring_areas_mm2.iter().flatten().any(|a| !(a.is_finite() && *a >= 0.0)) {
            return bad("a ring area is negative or not finite".to_owned());
        }
        if cut.clipped_triangles > mesh.triangle_count() {
            return bad(format!("{} clipped triangles of {}", cut.clipped_triangles, mesh.triangle_count()));
        }
        Ok(frame.with(cut, *params))
    }
}

/// Eq. 3's plane for each ring (see [`split`]).
fn cut_planes(centerline: &Centerline, rings: &Rings, normals: &[DVec3]) -> Vec<CutPlane> {
    let points = centerline.points();
    let table = rings.rings();
    table
        .iter()
        .enumerate()
        .map(|(j, ring)| {
            let q = ring.points.start;
            let next = table.get(j + 1).map_or(points.len() - 1, |r| r.points.start);
            let chord = points[next].position_mm - points[q].position_mm;
            let along = if next > q && chord.length() > 0.0 { chord } else { points[q].tangent };
            // The normal is perpendicular to the tangent, and a chord of a centimetre of colon stays within
            // a right angle of it, so the cross product cannot vanish; the tangent is the fallback anyway.
            let normal = along
                .cross(normals[q])
                .try_normalize()
                .unwrap_or_else(|| points[q].tangent.cross(normals[q]).normalize());
            CutPlane { label: ring.label, point_mm: points[q].position_mm, normal }
        })
        .collect()
}

/// The ring (index into the rings' table) of each centerline point.
fn ring_of_point(rings: &Rings, points: usize) -> Vec<u32> {
    let mut ring_of = vec![0u32; points];
    for (j, ring) in rings.rings().iter().enumerate() {
        ring_of[ring.points.clone()].fill(j as u32);
    }
    ring_of
}
