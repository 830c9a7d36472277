//! Figures about a mesh (size, area, enclosed volume, topology) and the golden-file text summary.

use std::fmt::Write as _;

use glam::DVec3;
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

/// Computes the figures. The edges are counted from the mesh's [`Adjacency`](crate::Adjacency) (found
/// here on first use, in parallel, and kept with the mesh for the stages after): no list of all edges is
/// sorted, which took three times as long as finding the adjacency. The serial sums run beside it (they
/// add up in triangle order, so they do not depend on the thread count).
pub fn stats(mesh: &SurfaceMesh) -> MeshStats {
    let (edges, ((lo, hi), referenced, (area_mm2, enclosed_volume_mm3), components)) = rayon::join(
        || mesh.adjacency().edge_counts(mesh.triangles()),
        || {
            let (lo, hi) = bounds(mesh);
            let sums = area_and_volume(mesh, (lo + hi) / 2.0);
            let components = vertex_pieces(mesh.triangles(), mesh.vertex_count()).count();
            ((lo, hi), referenced_vertices(mesh), sums, components)
        },
    );
    MeshStats {
        vertices: mesh.vertex_count(),
        triangles: mesh.triangle_count(),
        edges: edges.edges,
        area_mm2,
        enclosed_volume_mm3,
        euler: referenced as i64 - edges.edges as i64 + mesh.triangle_count() as i64,
        boundary_edges: edges.boundary,
        nonmanifold_edges: edges.nonmanifold,
        misoriented_edges: edges.misoriented,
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

/// The surface's area and the volume it encloses, summed in triangle order in one thread (so they do not
/// depend on the thread count), in one loop over the triangles. The volume by the divergence theorem
/// about a reference point near the mesh (which keeps the triple products small and accurate), its sign
/// flipped because the normals point into the enclosed lumen.
fn area_and_volume(mesh: &SurfaceMesh, reference: DVec3) -> (f64, f64) {
    let (mut area, mut signed) = (0.0, 0.0);
    for t in 0..mesh.triangle_count() {
        area += mesh.face_area_vector(t).length() / 2.0;
        let [a, b, c] = mesh.corners(t).map(|p| p - reference);
        signed += a.dot(b.cross(c)) / 6.0;
    }
    (area, -signed)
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
    use crate::testing::{random_triangles, side_counts};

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

    /// The edge counts found with the adjacency are those of every side counted by its ends and direction:
    /// on random triangles over 60 vertices: edges of one, two and more triangles, running either way.
    #[test]
    fn edges_are_counted_by_their_triangles_and_directions() {
        let triangles: Vec<[u32; 3]> = random_triangles(11, 60)
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[2] != t[0])
            .take(900)
            .collect();
        let uses = side_counts(&triangles);
        let positions: Vec<[f32; 3]> = (0..60).map(|v| [v as f32, (v * v) as f32, 1.0]).collect();
        let mesh = SurfaceMesh::new(positions, vec![[0.0, 0.0, 1.0]; 60], triangles).unwrap();
        let s = stats(&mesh);
        let count = |keep: fn(&(u32, u32)) -> bool| uses.values().filter(|u| keep(u)).count();
        assert_eq!(s.edges, uses.len());
        assert_eq!(s.boundary_edges, count(|u| u.0 == 1));
        assert_eq!(s.nonmanifold_edges, count(|u| u.0 > 2));
        assert_eq!(s.misoriented_edges, count(|u| u.0 == 2 && u.1 != 1));
        assert!(s.boundary_edges > 0 && s.nonmanifold_edges > 0 && s.misoriented_edges > 0, "{s:?}");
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
