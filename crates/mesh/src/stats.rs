//! Figures about a mesh (size, area, enclosed volume, topology) and the golden-file text summary.

use std::fmt::Write as _;

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use crate::SurfaceMesh;
use crate::topology::vertex_pieces;

/// Figures about a [`SurfaceMesh`], for `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeshStats {
    /// Vertex count.
    pub vertices: usize,
    /// Triangle count.
    pub triangles: usize,
    /// Undirected edge count.
    pub edges: usize,
    /// Total triangle area, mm².
    pub area_mm2: f64,
    /// Volume enclosed by the surface, mm³, by the divergence theorem; positive for a closed lumen surface
    /// (whose normals point inwards). Only meaningful when `boundary_edges` is zero.
    pub enclosed_volume_mm3: f64,
    /// Euler characteristic V − E + F (2 per closed sphere-like component, 0 per torus).
    pub euler: i64,
    /// Edges with one triangle: zero for a closed surface.
    pub boundary_edges: usize,
    /// Edges with more than two triangles: zero for a manifold.
    pub nonmanifold_edges: usize,
    /// Two-triangle edges whose triangles run along them in the same direction (inconsistent winding).
    pub misoriented_edges: usize,
    /// Connected components (triangles joined through shared vertices).
    pub components: usize,
    /// Axis-aligned bounds of the vertices, mm, LPS.
    pub bbox_min_mm: [f64; 3],
    /// See `bbox_min_mm`.
    pub bbox_max_mm: [f64; 3],
}

/// How an undirected edge is used by the triangles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct EdgeUse {
    /// Smaller and larger vertex index.
    pub(crate) ends: (u32, u32),
    /// Triangles along the edge.
    pub(crate) triangles: u32,
    /// Of those, how many run from the smaller to the larger index.
    pub(crate) forward: u32,
}

/// Every undirected edge of the triangles, sorted by its ends.
///
/// The triangles' sides are split by direction (from the smaller vertex to the larger, or back) into two
/// lists of edge keys (`smaller << 32 | larger`), each sorted as plain integers, and merged: a third of
/// the time of sorting the sides as tuples with their direction, and the same on any number of threads.
pub(crate) fn edge_uses(triangles: &[[u32; 3]]) -> Vec<EdgeUse> {
    let sides = || triangles.par_iter().flat_map_iter(|t| (0..3).map(move |n| (t[n], t[(n + 1) % 3])));
    let key = |(a, b): (u32, u32)| u64::from(a.min(b)) << 32 | u64::from(a.max(b));
    let sorted = |forward: bool| {
        let mut keys: Vec<u64> = sides().filter(|&(a, b)| (a < b) == forward).map(key).collect();
        keys.par_sort_unstable();
        keys
    };
    let (forward, backward) = rayon::join(|| sorted(true), || sorted(false));
    let mut uses: Vec<EdgeUse> = Vec::with_capacity(forward.len().max(backward.len()) + 1);
    let (mut f, mut b) = (forward.iter().peekable(), backward.iter().peekable());
    loop {
        // The next key in either list, taken from the forward one on a tie.
        let is_forward = match (f.peek(), b.peek()) {
            (Some(x), Some(y)) => x <= y,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => break,
        };
        let k = *if is_forward { &mut f } else { &mut b }.next().expect("the list was just peeked at");
        let ends = ((k >> 32) as u32, k as u32);
        match uses.last_mut() {
            Some(u) if u.ends == ends => {
                u.triangles += 1;
                u.forward += u32::from(is_forward);
            }
            _ => uses.push(EdgeUse { ends, triangles: 1, forward: u32::from(is_forward) }),
        }
    }
    uses
}

/// Computes the figures. The edges' sorts run in parallel, and the serial sums and the components beside
/// them (they add up in triangle order, so they do not depend on the thread count).
pub fn stats(mesh: &SurfaceMesh) -> MeshStats {
    let (uses, ((lo, hi), referenced, area_mm2, enclosed_volume_mm3, components)) = rayon::join(
        || edge_uses(mesh.triangles()),
        || {
            let (lo, hi) = bounds(mesh);
            let volume = enclosed_volume(mesh, (lo + hi) / 2.0);
            let components = vertex_pieces(mesh.triangles(), mesh.vertex_count()).count();
            ((lo, hi), referenced_vertices(mesh), area(mesh), volume, components)
        },
    );
    MeshStats {
        vertices: mesh.vertex_count(),
        triangles: mesh.triangle_count(),
        edges: uses.len(),
        area_mm2,
        enclosed_volume_mm3,
        euler: referenced as i64 - uses.len() as i64 + mesh.triangle_count() as i64,
        boundary_edges: uses.iter().filter(|u| u.triangles == 1).count(),
        nonmanifold_edges: uses.iter().filter(|u| u.triangles > 2).count(),
        misoriented_edges: uses.iter().filter(|u| u.triangles == 2 && u.forward != 1).count(),
        components,
        bbox_min_mm: lo.to_array(),
        bbox_max_mm: hi.to_array(),
    }
}

fn bounds(mesh: &SurfaceMesh) -> (DVec3, DVec3) {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for v in 0..mesh.vertex_count() {
        let p = mesh.position(v as u32);
        lo = lo.min(p);
        hi = hi.max(p);
    }
    (lo, hi)
}

fn referenced_vertices(mesh: &SurfaceMesh) -> usize {
    let mut used = vec![false; mesh.vertex_count()];
    for &v in mesh.triangles().iter().flatten() {
        used[v as usize] = true;
    }
    used.iter().filter(|&&u| u).count()
}

/// Sums in triangle order, in one thread, so the result does not depend on the thread count.
fn area(mesh: &SurfaceMesh) -> f64 {
    (0..mesh.triangle_count()).map(|t| mesh.face_area_vector(t).length() / 2.0).sum()
}

/// Divergence theorem about a reference point near the mesh (which keeps the triple products small and
/// accurate); the sign is flipped because the normals point into the enclosed lumen.
fn enclosed_volume(mesh: &SurfaceMesh, reference: DVec3) -> f64 {
    let signed: f64 = (0..mesh.triangle_count())
        .map(|t| {
            let [a, b, c] = mesh.corners(t).map(|p| p - reference);
            a.dot(b.cross(c)) / 6.0
        })
        .sum();
    -signed
}

/// FNV-1a, 64 bits, for hashing integer data into golden files.
fn fnv1a(bytes: impl Iterator<Item = u8>) -> u64 {
    bytes.fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// A deterministic `key = value` summary for golden files.
pub fn summary(mesh: &SurfaceMesh) -> String {
    let s = stats(mesh);
    let vec3 = |v: [f64; 3]| format!("[{:.3}, {:.3}, {:.3}]", v[0], v[1], v[2]);
    let mut out = String::new();
    let mut line = |key: &str, value: String| {
        writeln!(out, "{key} = {value}").expect("writing to a String cannot fail");
    };
    line("vertices", s.vertices.to_string());
    line("triangles", s.triangles.to_string());
    line("edges", s.edges.to_string());
    line("area_mm2", format!("{:.3}", s.area_mm2));
    line("enclosed_volume_mm3", format!("{:.3}", s.enclosed_volume_mm3));
    line("euler", s.euler.to_string());
    line("boundary_edges", s.boundary_edges.to_string());
    line("nonmanifold_edges", s.nonmanifold_edges.to_string());
    line("misoriented_edges", s.misoriented_edges.to_string());
    line("components", s.components.to_string());
    line("bbox_min_mm", vec3(s.bbox_min_mm));
    line("bbox_max_mm", vec3(s.bbox_max_mm));
    let triangle_bytes = mesh.triangles().iter().flatten().flat_map(|v| v.to_le_bytes());
    line("triangles_fnv1a", format!("{:016x}", fnv1a(triangle_bytes)));
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A unit tetrahedron wound with normals pointing inwards, as the lumen surface is.
    fn tetra() -> SurfaceMesh {
        let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let n = vec![[1.0, 0.0, 0.0]; 4];
        SurfaceMesh::new(p, n, vec![[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]).unwrap()
    }

    #[test]
    fn closed_tetrahedron_figures() {
        let s = stats(&tetra());
        assert_eq!((s.vertices, s.edges, s.triangles, s.euler), (4, 6, 4, 2));
        assert_eq!((s.boundary_edges, s.nonmanifold_edges, s.misoriented_edges, s.components), (0, 0, 0, 1));
        assert!((s.enclosed_volume_mm3 - 1.0 / 6.0).abs() < 1e-12, "{}", s.enclosed_volume_mm3);
        let area = 1.5 + 3f64.sqrt() / 2.0;
        assert!((s.area_mm2 - area).abs() < 1e-6);
        assert_eq!(s.bbox_max_mm, [1.0; 3]);
    }

    /// The merged sorted key lists give what a plain count of every side gives, on a soup of random
    /// triangles over few vertices: edges of one, two and many triangles, either way round, and sides
    /// from a vertex to itself.
    #[test]
    fn edge_uses_count_every_side_by_its_direction() {
        let mut state = 7u64;
        let mut vertex = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) as u32 % 40
        };
        let triangles: Vec<[u32; 3]> = (0..3000).map(|_| [vertex(), vertex(), vertex()]).collect();
        let mut expected = std::collections::BTreeMap::<(u32, u32), (u32, u32)>::new();
        for t in &triangles {
            for n in 0..3 {
                let (a, b) = (t[n], t[(n + 1) % 3]);
                let count = expected.entry((a.min(b), a.max(b))).or_default();
                *count = (count.0 + 1, count.1 + u32::from(a < b));
            }
        }
        let uses = edge_uses(&triangles);
        let got: Vec<_> = uses.iter().map(|u| (u.ends, (u.triangles, u.forward))).collect();
        assert_eq!(got, expected.into_iter().collect::<Vec<_>>());
        assert!(uses.iter().any(|u| u.ends.0 == u.ends.1) && uses.iter().any(|u| u.triangles > 2));
    }

    #[test]
    fn open_flipped_and_split_meshes_are_counted() {
        let (p, n, mut t) = tetra().into_parts();
        t[3] = [1, 2, 3]; // flipped: three edges now run the same way twice
        let s = stats(&SurfaceMesh::new(p.clone(), n.clone(), t.clone()).unwrap());
        assert_eq!(s.misoriented_edges, 3);
        t.pop();
        let s = stats(&SurfaceMesh::new(p.clone(), n.clone(), t).unwrap());
        assert_eq!((s.boundary_edges, s.euler), (3, 1));
        let mut p2 = p.clone();
        p2.extend(p.iter().map(|q| [q[0] + 5.0, q[1], q[2]]));
        let tris = tetra().triangles().to_vec();
        let both: Vec<[u32; 3]> = tris.iter().copied().chain(tris.iter().map(|t| t.map(|v| v + 4))).collect();
        let s = stats(&SurfaceMesh::new(p2, [n.clone(), n].concat(), both).unwrap());
        assert_eq!((s.components, s.euler), (2, 4));
    }

    #[test]
    fn summary_is_stable_text() {
        let text = summary(&tetra());
        assert!(text.starts_with("vertices = 4\ntriangles = 4\n"), "{text}");
        assert!(text.contains("enclosed_volume_mm3 = 0.167\n"));
        assert_eq!(text, summary(&tetra()));
        assert_eq!(text.lines().count(), 13);
    }
}
