//! Cutting the surface into two halves along the rings' planes.
//!
//! Each vertex takes the plane of the lowest ring among its triangles, and its signed distance `s` to that
//! plane; `s` is linear along every edge, and the cut is where it is zero. Inside a ring that is exactly
//! the ring's plane; across the one row of triangles where two rings meet, a straight bridge from one
//! plane's cut to the next. Whole triangles go to their side; a triangle where `s` changes sign is clipped
//! into two polygons (corners with `s ≥ 0` and the cut points for half 1, `s ≤ 0` for half 2), each fanned
//! into triangles with the winding kept. A cut point belongs to its edge alone, so both triangles along the
//! edge share it: each half is welded, with no crack and no T-junction.

use std::collections::HashMap;

use flyover_mesh::{MeshError, SurfaceMesh};
use glam::DVec3;
use rayon::prelude::*;

use crate::CutPlane;

/// How a triangle is assigned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Assign {
    /// Straddling triangles are clipped along the plane.
    Clip,
    /// Each triangle goes whole to the side of its centroid.
    Centroid,
}

/// Where a triangle goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    /// Whole in half 1, the side the planes' normals point to.
    One,
    /// Whole in half 2.
    Two,
    /// Clipped into a piece for each half.
    Straddles,
}

/// A corner of an output triangle: a vertex of the input, or the cut point on an input edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Corner {
    Vertex(u32),
    /// On edge `(lo, hi)` (vertex indices, `lo < hi`).
    Cut {
        lo: u32,
        hi: u32,
    },
}

/// One half as built: a welded mesh and, per triangle, the input triangle it came from.
pub(crate) struct BuiltHalf {
    pub(crate) mesh: SurfaceMesh,
    pub(crate) source: Vec<u32>,
}

/// The two halves, the clipped triangle count, and each half's area per ring (mm²).
pub(crate) struct Built {
    pub(crate) halves: [BuiltHalf; 2],
    pub(crate) clipped_triangles: usize,
    pub(crate) cut_vertices: usize,
    pub(crate) ring_areas_mm2: Vec<[f64; 2]>,
}

/// Why a cut produced no pair of halves.
#[derive(Debug)]
pub(crate) enum CutFailure {
    /// Half 1 or 2 got no triangle.
    Empty(u8),
    /// A half's mesh is invalid.
    Mesh(MeshError),
}

/// Cuts `mesh` whose triangle `t` belongs to ring `ring_of(t)` (an index into `planes`).
pub(crate) fn cut(
    mesh: &SurfaceMesh,
    planes: &[CutPlane],
    ring_of: &[u32],
    assign: Assign,
) -> Result<Built, CutFailure> {
    let s = vertex_sides(mesh, planes, ring_of);
    let signed = |t: usize| mesh.triangles()[t].map(|v| s[v as usize]);
    let sides: Vec<Side> = (0..mesh.triangle_count())
        .into_par_iter()
        .map(|t| match assign {
            Assign::Centroid => {
                let plane = &planes[ring_of[t] as usize];
                let centroid = mesh.corners(t).into_iter().sum::<DVec3>() / 3.0;
                if plane.normal.dot(centroid - plane.point_mm) >= 0.0 { Side::One } else { Side::Two }
            }
            Assign::Clip => {
                let s = signed(t);
                if s.iter().all(|&d| d >= 0.0) {
                    Side::One
                } else if s.iter().all(|&d| d <= 0.0) {
                    Side::Two
                } else {
                    Side::Straddles
                }
            }
        })
        .collect();
    // Straddling triangles are a few per ring and plane: clipped one after the other, in order, so the
    // cut points are numbered the same way on every run.
    let mut cuts = CutPoints::default();
    let mut clipped: Vec<[Vec<[Corner; 3]>; 2]> = Vec::new();
    for (t, _) in sides.iter().enumerate().filter(|(_, s)| **s == Side::Straddles) {
        let split = clip(mesh.triangles()[t], signed(t));
        for corner in split.iter().flatten().flatten() {
            cuts.add(*corner, mesh, &s);
        }
        clipped.push(split);
    }
    let clipped_triangles = clipped.len();
    let cut_vertices = cuts.positions.len();
    let rings = planes.len();
    let build = |half: usize| {
        let input = Input { mesh, sides: &sides, clipped: &clipped, cuts: &cuts, ring_of };
        input.half(half, rings)
    };
    // The halves are independent: built side by side.
    let (one, two) = rayon::join(|| build(0), || build(1));
    let ((one, areas_one), (two, areas_two)) = (one?, two?);
    let ring_areas_mm2 = areas_one.iter().zip(&areas_two).map(|(&a, &b)| [a, b]).collect();
    Ok(Built { halves: [one, two], clipped_triangles, cut_vertices, ring_areas_mm2 })
}

/// Each vertex's signed distance to the plane of the lowest ring among its triangles, mm.
fn vertex_sides(mesh: &SurfaceMesh, planes: &[CutPlane], ring_of: &[u32]) -> Vec<f64> {
    let mut ring = vec![u32::MAX; mesh.vertex_count()];
    for (tri, &r) in mesh.triangles().iter().zip(ring_of) {
        for &v in tri {
            ring[v as usize] = ring[v as usize].min(r);
        }
    }
    ring.par_iter()
        .enumerate()
        .map(|(v, &r)| {
            // A vertex of no triangle is never a corner; any finite value does.
            planes.get(r as usize).map_or(0.0, |p| p.normal.dot(mesh.position(v as u32) - p.point_mm))
        })
        .collect()
}

/// The two polygons of a straddling triangle, fanned into triangles, winding kept: the corners with
/// `s ≥ 0` and the cut points for half 1, those with `s ≤ 0` and the cut points for half 2.
fn clip(tri: [u32; 3], s: [f64; 3]) -> [Vec<[Corner; 3]>; 2] {
    let polygon = |keep: fn(f64) -> bool| {
        let mut corners = Vec::with_capacity(4);
        for k in 0..3 {
            let (a, b) = (k, (k + 1) % 3);
            if keep(s[a]) {
                corners.push(Corner::Vertex(tri[a]));
            }
            if (s[a] > 0.0 && s[b] < 0.0) || (s[a] < 0.0 && s[b] > 0.0) {
                let (lo, hi) = (tri[a].min(tri[b]), tri[a].max(tri[b]));
                corners.push(Corner::Cut { lo, hi });
            }
        }
        (1..corners.len().saturating_sub(1)).map(|i| [corners[0], corners[i], corners[i + 1]]).collect()
    };
    [polygon(|d| d >= 0.0), polygon(|d| d <= 0.0)]
}

/// The cut points, numbered in order of first use, with their positions and normals.
#[derive(Default)]
struct CutPoints {
    id: HashMap<Corner, u32>,
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
}

impl CutPoints {
    fn add(&mut self, corner: Corner, mesh: &SurfaceMesh, s: &[f64]) {
        let Corner::Cut { lo, hi } = corner else { return };
        if self.id.contains_key(&corner) {
            return;
        }
        let (a, b) = (mesh.position(lo), mesh.position(hi));
        let (sa, sb) = (s[lo as usize], s[hi as usize]);
        let f = sa / (sa - sb);
        let normal = |v: u32| DVec3::from(mesh.normals()[v as usize].map(f64::from));
        let n = normal(lo).lerp(normal(hi), f).try_normalize().unwrap_or(normal(lo));
        self.id.insert(corner, self.positions.len() as u32);
        self.positions.push(a.lerp(b, f).as_vec3().to_array());
        self.normals.push(n.as_vec3().to_array());
    }
}

/// What both halves are built from.
struct Input<'a> {
    mesh: &'a SurfaceMesh,
    sides: &'a [Side],
    /// The pieces of each straddling triangle, in triangle order, per half.
    clipped: &'a [[Vec<[Corner; 3]>; 2]],
    cuts: &'a CutPoints,
    ring_of: &'a [u32],
}

impl Input<'_> {
    /// The triangles of half `half` (0 or 1) as corners, in input order, with their input triangles:
    /// whole triangles on its side and its pieces of the straddling ones.
    fn triangles(&self, half: usize) -> impl Iterator<Item = (u32, Triangle<'_>)> + '_ {
        let whole = if half == 0 { Side::One } else { Side::Two };
        let mut straddling = self.clipped.iter();
        self.sides.iter().enumerate().filter_map(move |(t, side)| match side {
            Side::Straddles => {
                let pieces = straddling.next().expect("one entry per straddling triangle");
                Some((t as u32, Triangle::Pieces(&pieces[half])))
            }
            s if *s == whole => Some((t as u32, Triangle::Whole(self.mesh.triangles()[t]))),
            _ => None,
        })
    }

    /// Half `half`: over the input vertices it uses (in input order) followed by every cut point; and its
    /// area per ring.
    fn half(&self, half: usize, rings: usize) -> Result<(BuiltHalf, Vec<f64>), CutFailure> {
        let mut local = vec![u32::MAX; self.mesh.vertex_count()];
        for (_, tri) in self.triangles(half) {
            match tri {
                Triangle::Whole(vertices) => vertices.iter().for_each(|&v| local[v as usize] = 0),
                Triangle::Pieces(pieces) => {
                    for corner in pieces.iter().flatten() {
                        if let Corner::Vertex(v) = corner {
                            local[*v as usize] = 0;
                        }
                    }
                }
            }
        }
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        for (v, id) in local.iter_mut().enumerate() {
            if *id == 0 {
                *id = positions.len() as u32;
                positions.push(self.mesh.positions()[v]);
                normals.push(self.mesh.normals()[v]);
            }
        }
        let first_cut = positions.len() as u32;
        positions.extend_from_slice(&self.cuts.positions);
        normals.extend_from_slice(&self.cuts.normals);
        let id = |c: &Corner| match c {
            Corner::Vertex(v) => local[*v as usize],
            Corner::Cut { .. } => first_cut + self.cuts.id[c],
        };
        let mut triangles = Vec::new();
        let mut source = Vec::new();
        for (t, tri) in self.triangles(half) {
            match tri {
                Triangle::Whole(vertices) => {
                    triangles.push(vertices.map(|v| local[v as usize]));
                    source.push(t);
                }
                Triangle::Pieces(pieces) => {
                    for piece in pieces {
                        triangles.push(piece.each_ref().map(id));
                        source.push(t);
                    }
                }
            }
        }
        if triangles.is_empty() {
            return Err(CutFailure::Empty(half as u8 + 1));
        }
        // Areas from the stored (f32) corners, summed in triangle order.
        let mut areas = vec![0.0; rings];
        let corner = |v: u32| DVec3::from(positions[v as usize].map(f64::from));
        for (tri, &t) in triangles.iter().zip(&source) {
            let [a, b, c] = tri.map(corner);
            areas[self.ring_of[t as usize] as usize] += (b - a).cross(c - a).length() / 2.0;
        }
        let mesh = SurfaceMesh::new(positions, normals, triangles).map_err(CutFailure::Mesh)?;
        Ok((BuiltHalf { mesh, source }, areas))
    }
}

/// An input triangle as one half sees it.
enum Triangle<'a> {
    Whole([u32; 3]),
    Pieces(&'a [[Corner; 3]]),
}
